//! Property tests of the core invariants over random parameters and
//! directions (proptest, 256 cases each): eval finite and ≥ 0, pdf finite and
//! ≥ 0, reciprocity where the model is reciprocal (lambert, torrancesparrow
//! with Smith masking: |f(wi,wo) − f(wo,wi)| ≤ 1e-3 relative, f32 rounding),
//! and directional albedo ≤ 1 for the energy-conserving coatings (the default, physical form)
//! (estimated from 4000 importance samples: ≤ 1 + 5 standard errors).

use glam::{Vec2, Vec3};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use proptest::prelude::*;

fn dir() -> impl Strategy<Value = Vec3> {
    (0.0f32..1.0, 0.0f32..std::f32::consts::TAU).prop_map(|(z, phi)| {
        let z = z.max(1e-4);
        let r = (1.0 - z * z).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    })
}

fn torrance_sparrow() -> impl Strategy<Value = String> {
    (prop::bool::ANY, 1e-3f32..1.5, 1e-3f32..1.5, 0.0f32..3.0, 0.0f32..5.0, prop::bool::ANY).prop_map(
        |(ggx, au, av, eta, k, visible)| {
            format!(
                r#"{{"type": "torrancesparrow", "distribution": "{}", "alpha_u": {au}, "alpha_v": {av}, "eta": {eta}, "k": {k}, "sample_visible": {visible}}}"#,
                if ggx { "ggx" } else { "beckmann" }
            )
        },
    )
}

fn coating() -> impl Strategy<Value = String> {
    (0.0f32..0.8, 1.05f32..2.5, 0.0f32..3.0, 0.0f32..1.0, prop::bool::ANY).prop_map(|(alpha, ior, sigma, rho, global)| {
        format!(
            r#"{{"type": "roughcoating", "alpha": {alpha}, "distribution": "ggx", "int_ior": {ior}, "sigma_a": {sigma}, "sampling": "{}", "base": {{"type": "lambert", "reflectance": {rho}}}}}"#,
            if global { "global" } else { "local" }
        )
    })
}

fn m(json: &str) -> Material {
    Material::from_json(json, ColorMode::Rgb).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn values_are_finite_and_nonnegative(json in prop_oneof![torrance_sparrow(), coating()], wi in dir(), wo in dir()) {
        let mat = m(&json);
        let (v, p) = mat.eval_pdf(&Context::default(), &Query::RGB, wi, wo);
        prop_assert!(v.is_finite() && v.min_element() >= 0.0, "{json}: {v}");
        prop_assert!(p.is_finite() && p >= 0.0, "{json}: {p}");
    }

    #[test]
    fn smith_torrance_sparrow_is_reciprocal(json in torrance_sparrow(), wi in dir(), wo in dir()) {
        let mat = m(&json);
        let c = Context::default();
        let a = mat.eval(&c, &Query::RGB, wi, wo).x / wo.z;
        let b = mat.eval(&c, &Query::RGB, wo, wi).x / wi.z;
        prop_assert!((a - b).abs() <= 1e-3 * a.abs().max(b.abs()).max(1e-3), "{json}: {a} vs {b}");
    }

    #[test]
    fn coatings_conserve_energy(json in coating(), wi in dir()) {
        let mat = m(&json);
        let n = 4000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for i in 0..n {
            let u = Vec2::new((i as f32 + 0.5) / n as f32, ((i * 7919) % n) as f32 / n as f32);
            let w = mat.sample(&Context::default(), &Query::RGB, wi, ((i * 104729) % n) as f32 / n as f32, u).map_or(0.0, |s| s.weight.x as f64);
            sum += w;
            sum2 += w * w;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
        prop_assert!(mean <= 1.0 + 5.0 * se + 1e-3, "{json} at {wi}: albedo {mean} ± {se}");
    }
}
