//! The Weidlich–Wilkie layered model (`roughcoating`, `coating`) on the Rust
//! side: closed forms, the corrections of the published form, and the
//! harness in both sampling modes.

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::{flags, Context};
use lamina_core::material::{ColorMode, Material, Query};
use lamina_tools::harness::{check, incident, MaterialSubject, Options, Status};
use rand::{Rng, SeedableRng};

fn m(json: &str) -> Material {
    Material::from_json(json, ColorMode::Rgb).unwrap_or_else(|e| panic!("{json}: {e}"))
}

/// Directional albedo of the smooth (non-delta) lobes by quadrature over the
/// upper hemisphere: midpoint rule in (s = sqrt(1 - cos θ), φ), 400 × 800.
fn smooth_albedo(mat: &Material, wi: Vec3) -> Vec4 {
    let (ns, np) = (400, 800);
    let ctx = Context::default();
    let mut acc = Vec4::ZERO;
    for a in 0..ns {
        let s = (a as f32 + 0.5) / ns as f32;
        let z = 1.0 - s * s;
        let r = (1.0 - z * z).max(0.0).sqrt();
        for b in 0..np {
            let phi = (b as f32 + 0.5) / np as f32 * std::f32::consts::TAU;
            let wo = Vec3::new(r * phi.cos(), r * phi.sin(), z);
            acc += mat.eval(&ctx, &Query::RGB, wi, wo) * (2.0 * s);
        }
    }
    acc * (std::f32::consts::TAU / (ns * np) as f32)
}

fn dir(deg: f32) -> Vec3 {
    let t = deg.to_radians();
    Vec3::new(t.sin(), 0.0, t.cos())
}

/// An index-matched coat (int_ior = ext_ior) without absorption has no
/// interface: it must vanish exactly, leaving the base's values bit for bit.
#[test]
fn index_matched_coat_vanishes() {
    let base = r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.3, "eta": 0.2, "k": 3.9}"#;
    let coated = m(&format!(r#"{{"type": "roughcoating", "int_ior": 1.4, "ext_ior": 1.4, "base": {base}}}"#));
    let plain = m(base);
    assert_eq!(coated, plain);
    assert_eq!(coated.layer_count(), 0);
}

/// A smooth coat over a white Lambert base conserves energy exactly: the
/// directional albedo is F(θ) + (1 − F)·ρ(1 − F_int)/(1 − ρ F_int), which is
/// 1 for ρ = 1. The published form has neither the series nor the η²
/// compression: its albedo is off 1 by more than 3 %.
/// Tolerance 1 %: F_int and the transmittance are tabulated (64 entries,
/// 32-point quadrature) and the albedo integral is a 400 × 800 midpoint rule.
#[test]
fn smooth_coat_over_white_lambert_is_white() {
    for eta in [1.33f32, 1.5, 2.0] {
        let corrected = m(&format!(
            r#"{{"type": "coating", "int_ior": {eta}, "ext_ior": 1.0, "base": {{"type": "lambert", "reflectance": 1.0}}}}"#
        ));
        let published = m(&format!(
            r#"{{"type": "coating", "int_ior": {eta}, "ext_ior": 1.0, "form": "published", "base": {{"type": "lambert", "reflectance": 1.0}}}}"#
        ));
        for deg in [0.0f32, 30.0, 60.0, 80.0] {
            let wi = dir(deg);
            let f = lamina_core::fresnel::dielectric(wi.z, eta).0;
            let total = f + smooth_albedo(&corrected, wi).x;
            assert!((total - 1.0).abs() < 0.01, "eta {eta}, {deg} deg: albedo {total}");
            let total_pub = f + smooth_albedo(&published, wi).x;
            assert!((total_pub - 1.0).abs() > 0.03, "eta {eta}, {deg} deg: published albedo {total_pub}");
        }
    }
}

/// The published form has no radiance compression: over a glossy base whose
/// lobe fits inside the escape cone it returns η² as much light as enters —
/// more than arrives. The corrected form stays below 1.
#[test]
fn published_form_gains_energy_over_a_glossy_base() {
    let base = r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.05}"#;
    let published = m(&format!(
        r#"{{"type": "roughcoating", "alpha": 0.05, "distribution": "ggx", "int_ior": 1.5, "form": "published", "base": {base}}}"#
    ));
    let corrected = m(&format!(
        r#"{{"type": "roughcoating", "alpha": 0.05, "distribution": "ggx", "int_ior": 1.5, "base": {base}}}"#
    ));
    let wi = dir(0.0);
    let gain = smooth_albedo(&published, wi).x;
    let kept = smooth_albedo(&corrected, wi).x;
    assert!(gain > 1.5, "published albedo {gain} (expected about eta^2 * 0.96 = 2.2)");
    assert!(kept <= 1.0 && kept > 0.8, "corrected albedo {kept}");
}

/// Absorption follows Beer–Lambert along the refracted path: doubling σa·d
/// squares the attenuation of the base term at normal incidence, where the
/// path is 2 d (down and up).
#[test]
fn absorption_is_beer_lambert() {
    let make = |sigma: f32| {
        m(&format!(
            r#"{{"type": "coating", "int_ior": 1.5, "sigma_a": [{sigma}, 0, 0], "thickness": 1, "base": {{"type": "lambert", "reflectance": 0.8}}}}"#
        ))
    };
    let (clear, once) = (make(0.0), make(0.5));
    let ctx = Context::default();
    let (a0, a1) = (clear.eval(&ctx, &Query::RGB, Vec3::Z, Vec3::Z), once.eval(&ctx, &Query::RGB, Vec3::Z, Vec3::Z));
    // exp(-0.5 * 2) on the base term, times the change of the series.
    let ratio = a1.x / a0.x;
    assert!(ratio < (-1.0f32).exp() && ratio > (-1.0f32).exp() * 0.5, "{ratio}");
    assert_eq!(a1.y, a0.y, "unabsorbed channel unchanged");
    // Underflow: a thick absorber gives a finite zero, never NaN.
    let dark = make(1e3);
    let v = dark.eval(&ctx, &Query::RGB, dir(89.0), dir(89.5));
    assert!(v.is_finite() && v.x == 0.0, "{v}");
}

/// η < 1 (a coat of lower index than the medium above): beyond the critical
/// angle from outside nothing enters, so only the interface reflects.
#[test]
fn lower_index_coat_reflects_totally_beyond_critical() {
    let mat =
        m(r#"{"type": "coating", "int_ior": 1.0, "ext_ior": 1.5, "base": {"type": "lambert", "reflectance": 1.0}}"#);
    // sin θc = 1/1.5: 41.8 degrees. At 60 degrees all light is reflected.
    let a = smooth_albedo(&mat, dir(60.0)).x;
    assert_eq!(a, 0.0, "no light reaches the base beyond the critical angle");
    assert!(smooth_albedo(&mat, dir(20.0)).x > 0.5);
}

#[test]
fn stacks_flatten_and_report_their_lobes() {
    let three = m(r#"{"type": "roughcoating", "alpha": 0.05, "base":
        {"type": "roughcoating", "alpha": 0.3, "int_ior": 1.7, "ext_ior": 1.5, "sigma_a": [0.1, 0.5, 0.9], "base":
        {"type": "torrancesparrow", "alpha": 0.2, "eta": 0.2, "k": 3.9}}}"#);
    assert_eq!(three.layer_count(), 2);
    assert_eq!(three.components().len(), 3);
    assert_eq!(three.flags() & flags::ALL_LOBES, flags::GLOSSY_REFLECTION);
    let smooth = m(r#"{"type": "coating", "base": {"type": "lambert"}}"#);
    assert_eq!(smooth.flags() & flags::ALL_LOBES, flags::DELTA_REFLECTION | flags::DIFFUSE_REFLECTION);
    // Errors name the nested field.
    let e = Material::from_json(
        r#"{"type": "roughcoating", "base": {"type": "lambert", "reflectance": -1}}"#,
        ColorMode::Rgb,
    )
    .unwrap_err();
    assert_eq!(e.field, "base.reflectance");
    let e = Material::from_json(r#"{"type": "roughcoating", "alpha": 0.1}"#, ColorMode::Rgb).unwrap_err();
    assert_eq!(e.field, "base");
    let e = Material::from_json(
        r#"{"type": "roughcoating", "thickness": -1, "base": {"type": "lambert"}}"#,
        ColorMode::Rgb,
    )
    .unwrap_err();
    assert_eq!(e.field, "thickness");
    let e =
        Material::from_json(r#"{"type": "roughcoating", "int_ior": -1, "base": {"type": "lambert"}}"#, ColorMode::Rgb)
            .unwrap_err();
    assert_eq!(e.field, "int_ior");
    // A smooth coat under a rough one keeps its delta lobe.
    let inner_smooth = m(r#"{"type": "roughcoating", "base": {"type": "coating", "base": {"type": "lambert"}}}"#);
    assert_eq!(
        inner_smooth.flags() & flags::ALL_LOBES,
        flags::GLOSSY_REFLECTION | flags::DELTA_REFLECTION | flags::DIFFUSE_REFLECTION
    );
}

const STACKS: &[&str] = &[
    r#"{"type": "roughcoating", "alpha": 0.1, "base": {"type": "lambert", "reflectance": [0.8, 0.4, 0.1]}}"#,
    r#"{"type": "roughcoating", "alpha": 0.3, "distribution": "ggx", "sigma_a": [0.2, 0.6, 1.0], "base": {"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2, "eta": 0.2, "k": 3.9}}"#,
    r#"{"type": "roughcoating", "alpha": 0.05, "distribution": "ggx", "base": {"type": "roughcoating", "alpha": 0.4, "int_ior": 1.8, "ext_ior": 1.5, "sigma_a": 0.3, "base": {"type": "lambert"}}}"#,
    r#"{"type": "coating", "int_ior": 1.6, "base": {"type": "lambert", "reflectance": 0.9}}"#,
    r#"{"type": "roughcoating", "alpha": 0.2, "int_ior": 1.0, "ext_ior": 1.33, "base": {"type": "lambert", "reflectance": 0.7}}"#,
    // Three layers, a smooth one between two rough ones: a delta lobe
    // carried through the layer above, smooth lobes drawn two levels down.
    r#"{"type": "roughcoating", "alpha": 0.2, "int_ior": 1.5, "base": {"type": "coating", "int_ior": 1.7, "ext_ior": 1.5, "base": {"type": "roughcoating", "alpha": 0.3, "int_ior": 1.4, "ext_ior": 1.7, "base": {"type": "lambert", "reflectance": 0.6}}}}"#,
];

/// Every stack passes the harness in both sampling modes (1e6 samples per
/// chi-square test): the pdf is exact for each, and energy stays ≤ 1.
#[test]
fn stacks_pass_the_harness_in_both_modes() {
    for json in STACKS {
        for sampling in ["local", "global"] {
            let text = json.replacen('{', &format!(r#"{{"sampling": "{sampling}", "#), 1);
            let s = MaterialSubject(m(&text));
            let r = check(&s, &Options { wi_deg: vec![0.0, 45.0, 80.0], ..Options::default() });
            let failed: Vec<_> = r.results.iter().filter(|c| c.status == Status::Fail).collect();
            assert!(failed.is_empty(), "{text}:\n{}", r.table());
        }
    }
}

/// Both sampling modes estimate the same albedo (they sample one BSDF).
#[test]
fn sampling_modes_agree() {
    for json in STACKS {
        let est = |sampling: &str| {
            let mat = m(&json.replacen('{', &format!(r#"{{"sampling": "{sampling}", "#), 1));
            let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
            let (mut sum, mut sum2, n) = (0.0f64, 0.0f64, 400_000);
            for _ in 0..n {
                let w = mat
                    .sample(
                        &Context::default(),
                        &Query::RGB,
                        incident(40.0),
                        rng.random(),
                        Vec2::new(rng.random(), rng.random()),
                    )
                    .map_or(0.0, |s| s.weight.x as f64);
                sum += w;
                sum2 += w * w;
            }
            let mean = sum / n as f64;
            (mean, ((sum2 / n as f64 - mean * mean) / n as f64).sqrt())
        };
        let (a, sa) = est("local");
        let (b, sb) = est("global");
        assert!(
            (a - b).abs() <= 4.0 * (sa * sa + sb * sb).sqrt() + 1e-6,
            "{json}: local {a} ± {sa}, global {b} ± {sb}"
        );
    }
}

/// A textured (slot) coat roughness uses tables tabulated at 20 roughnesses
/// and interpolated in log alpha: within 1.5 % of the constant-roughness coat
/// (whose tables are computed at exactly that alpha) over a direction grid.
#[test]
fn textured_alpha_matches_constant() {
    for alpha in [0.03f32, 0.2, 0.7] {
        let slot = m(
            r#"{"type": "roughcoating", "alpha": {"slot": 0}, "distribution": "ggx", "base": {"type": "lambert", "reflectance": 0.6}}"#,
        );
        let fixed = m(&format!(
            r#"{{"type": "roughcoating", "alpha": {alpha}, "distribution": "ggx", "base": {{"type": "lambert", "reflectance": 0.6}}}}"#
        ));
        let slots = [alpha, 0.0, 0.0, 0.0];
        let q = Query { wavelengths: Vec4::ZERO, slots: &slots, user: std::ptr::null(), n_channels: 3 };
        let ctx = Context::default();
        let mut worst = 0.0f32;
        for ti in [0.0f32, 30.0, 60.0, 80.0] {
            for to in [0.0f32, 20.0, 45.0, 70.0, 85.0] {
                let (wi, wo) = (dir(ti), Vec3::new(-dir(to).x, 0.0, dir(to).z));
                let a = slot.eval(&ctx, &q, wi, wo).x;
                let b = fixed.eval(&ctx, &Query::RGB, wi, wo).x;
                worst = worst.max((a - b).abs() / b.max(1e-3));
            }
        }
        assert!(worst < 0.015, "alpha {alpha}: {worst}");
    }
}

/// The directions at which the kernels are compared with the general stack:
/// θ 0–89.9°, four azimuths.
fn kernel_dirs() -> Vec<Vec3> {
    [0.0f32, 20.0, 45.0, 70.0, 85.0, 89.9]
        .iter()
        .flat_map(|&t| [0.0f32, 60.0, 150.0, 240.0].map(move |p| (t.to_radians(), p.to_radians())))
        .map(|(t, p)| Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()))
        .collect()
}

/// Equal to 1e-6 of the larger channel of b (the kernels' tolerance).
fn close(a: Vec4, b: Vec4) -> bool {
    (a - b).abs().max_element() <= 1e-6 * b.abs().max_element().max(1e-30)
}
/// The specialised kernel of one rough coat over Lambert (constant coat
/// parameters: `models/coat_lambert.rs`) gives the general stack's values:
/// the same material without its prebound kernel (so the general stack
/// evaluates it) returns the same eval and sample weights to 1e-6 relative
/// (the kernel's base term skips a refraction that cancels), the same pdfs
/// and the same sampled directions exactly, over a grid of directions and
/// random numbers; and so does the kernel reading its base's reflectance
/// from a slot (textures, and the spectral modes' per-wavelength values).
#[test]
fn coat_over_lambert_kernel_equals_the_stack() {
    let coats = [
        r#""distribution": "ggx", "alpha": 0.2, "int_ior": 1.5"#,
        r#""alpha": 0.05, "int_ior": 1.33, "sampling": "global""#,
        r#""alpha": 0.5, "int_ior": 2.0, "sigma_a": [0.4, 0.1, 1.3], "thickness": 0.7, "specular_reflectance": [1, 0.8, 0.6]"#,
        r#""distribution": "ggx", "alpha": 0.01, "int_ior": 1.7, "ext_ior": 1.2, "sigma_a": 2, "sampling": "global""#,
        // The lossless series and exit weight (the slotted kernel derives
        // the local sampling weight from them per query).
        r#""alpha": 0.3, "int_ior": 1.5, "form": "lossless", "sampling": "local""#,
        r#""alpha": 0.1, "int_ior": 1.6, "form": "corrected", "sigma_a": [0.2, 0.5, 0.9], "sampling": "local""#,
    ];
    let rho = [0.2f32, 0.45, 0.8];
    let slots = [rho[0], rho[1], rho[2], 0.0];
    let q = Query { wavelengths: Vec4::ZERO, slots: &slots, user: std::ptr::null(), n_channels: 3 };
    let ctx = Context::default();
    let dirs = kernel_dirs();
    for coat in coats {
        let base = format!("[{}, {}, {}]", rho[0], rho[1], rho[2]);
        let kernel =
            m(&format!(r#"{{"type": "roughcoating", {coat}, "base": {{"type": "lambert", "reflectance": {base}}}}}"#));
        // The general stack: the same material without its prebound kernel,
        // its base's reflectance in a slot (which the kernel also reads).
        let stack = m(&format!(
            r#"{{"type": "roughcoating", {coat}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}"#
        ))
        .without_prebinding();
        let slotted = m(&format!(
            r#"{{"type": "roughcoating", {coat}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}"#
        ));
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for &wi in &dirs {
            for &wo in &dirs {
                let (e, p) = kernel.eval_pdf(&ctx, &Query::RGB, wi, wo);
                let (e2, p2) = stack.eval_pdf(&ctx, &q, wi, wo);
                assert!(close(e, e2), "{coat}: eval_pdf {wi} {wo}: {e} vs {e2}");
                let (e3, p3) = slotted.eval_pdf(&ctx, &q, wi, wo);
                assert!(close(e3, e2) && p3 == p2, "{coat}: slotted kernel {wi} {wo}: ({e3}, {p3}) vs ({e2}, {p2})");
                assert_eq!(p, p2, "{coat}: pdf {wi} {wo}");
                assert_eq!(kernel.eval(&ctx, &Query::RGB, wi, wo), e, "{coat}: eval");
                assert_eq!(kernel.pdf(&ctx, &Query::RGB, wi, wo), p, "{coat}: pdf");
                assert!(close(stack.eval(&ctx, &q, wi, wo), e2), "{coat}: stack eval");
                assert_eq!(stack.pdf(&ctx, &q, wi, wo), p2, "{coat}: stack pdf");
            }
            for _ in 0..200 {
                let (u1, u2) = (rng.random::<f32>(), Vec2::new(rng.random(), rng.random()));
                let (sk, ss) = (kernel.sample(&ctx, &Query::RGB, wi, u1, u2), slotted.sample(&ctx, &q, wi, u1, u2));
                assert_eq!(sk.map(|s| (s.wo, s.pdf)), ss.map(|s| (s.wo, s.pdf)), "{coat}: slotted kernel sample");
                match (kernel.sample(&ctx, &Query::RGB, wi, u1, u2), stack.sample(&ctx, &q, wi, u1, u2)) {
                    (None, None) => {}
                    (Some(a), Some(b)) => {
                        let (ka, kb) = ((a.wo, a.pdf, a.sampled_type), (b.wo, b.pdf, b.sampled_type));
                        assert_eq!(ka, kb, "{coat}: sample");
                        assert_eq!(a.sampled_component, b.sampled_component, "{coat}: sample");
                        assert!(close(a.weight, b.weight), "{coat}: sample weight {} vs {}", a.weight, b.weight);
                    }
                    (a, b) => panic!("{coat}: sample {a:?} vs {b:?}"),
                }
            }
        }
    }
}

/// The kernel of two rough coats over Lambert (constant coat parameters,
/// physical form: `models/coat2_lambert.rs`) gives the general stack's
/// values, as the one-coat kernel does: against the same material without
/// its prebound kernel (its base's reflectance in a slot), the same eval
/// and sample weights to 1e-6 relative, the same pdfs and sampled
/// directions (with their lobe and component) exactly, over a grid of
/// directions and random numbers, for the constant base, a slotted one and
/// the spectral mode (a base reflectance per wavelength). Stacks: the
/// bench's GGX 0.2 coats (η 1.5 over 1.7), Beckmann coats absorbing in
/// both layers with a tinted specular scale and global sampling, an inner
/// coat of lower index (η1 < 1: the base's light is proposed inside it),
/// an outer coat of lower index than the medium above (η0 < 1: total
/// reflection from outside) and near-smooth coats. And the stacks the
/// kernel does not take (a smooth coat, a textured roughness, the lossless
/// form, four coats, a glossy base) fall back to the general stack.
#[test]
fn two_coats_over_lambert_kernel_equals_the_stack() {
    let two = |outer: &str, inner: &str, base: &str| {
        format!(r#"{{"type": "roughcoating", {outer}, "base": {{"type": "roughcoating", {inner}, "base": {base}}}}}"#)
    };
    let stacks = [
        (
            r#""distribution": "ggx", "alpha": 0.2, "int_ior": 1.5"#,
            r#""distribution": "ggx", "alpha": 0.2, "int_ior": 1.7, "ext_ior": 1.5"#,
        ),
        (
            r#""alpha": 0.4, "int_ior": 1.6, "sigma_a": [0.4, 0.1, 1.3], "thickness": 0.7, "specular_reflectance": [1, 0.8, 0.6], "sampling": "global""#,
            r#""alpha": 0.1, "int_ior": 2.0, "ext_ior": 1.6, "sigma_a": [1.2, 0.3, 0.1], "thickness": 0.5"#,
        ),
        (
            r#""distribution": "ggx", "alpha": 0.3, "int_ior": 1.7, "sigma_a": 0.3"#,
            r#""distribution": "ggx", "alpha": 0.3, "int_ior": 1.3, "ext_ior": 1.7"#,
        ),
        (
            r#""distribution": "ggx", "alpha": 0.25, "int_ior": 1.2, "ext_ior": 1.5"#,
            r#""alpha": 0.3, "int_ior": 1.6, "ext_ior": 1.2, "sampling": "global""#,
        ),
        (
            r#""distribution": "ggx", "alpha": 0.01, "int_ior": 1.33"#,
            r#""alpha": 0.02, "int_ior": 1.5, "ext_ior": 1.33, "sigma_a": [0.5, 0.2, 0.0]"#,
        ),
    ];
    let rho = [0.2f32, 0.45, 0.8];
    let slots = [rho[0], rho[1], rho[2], 0.0];
    let q = Query { wavelengths: Vec4::ZERO, slots: &slots, user: std::ptr::null(), n_channels: 3 };
    let spectral_q =
        Query { wavelengths: Vec4::new(450.0, 520.0, 600.0, 680.0), slots: &[], user: std::ptr::null(), n_channels: 4 };
    let ctx = Context::default();
    let dirs = kernel_dirs();
    // Whether a material's queries run a prebound kernel (it owns its heap
    // bytes; both clones, whose vectors have the same capacities).
    let prebound = |mat: &Material| mat.clone().heap_bytes() > mat.clone().without_prebinding().heap_bytes();
    let base = format!(r#"{{"type": "lambert", "reflectance": [{}, {}, {}]}}"#, rho[0], rho[1], rho[2]);
    let slot = r#"{"type": "lambert", "reflectance": {"slot": 0}}"#;
    let spectrum = r#"{"type": "lambert", "reflectance": {"wavelengths": [400, 550, 700], "values": [0.2, 0.5, 0.8]}}"#;
    let mut spectral_stacks = 0;
    // The kernel against the general stack: (kernel, its query, stack, its query).
    let agree = |name: &str, kernel: &Material, kq: &Query, stack: &Material, sq: &Query| {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut kinds = [0usize; 3];
        for &wi in &dirs {
            for &wo in &dirs {
                let (e, p) = kernel.eval_pdf(&ctx, kq, wi, wo);
                let (e2, p2) = stack.eval_pdf(&ctx, sq, wi, wo);
                assert!(close(e, e2), "{name}: eval_pdf {wi} {wo}: {e} vs {e2}");
                assert_eq!(p, p2, "{name}: pdf {wi} {wo}");
                assert_eq!(kernel.eval(&ctx, kq, wi, wo), e, "{name}: eval");
                assert_eq!(kernel.pdf(&ctx, kq, wi, wo), p, "{name}: pdf");
            }
            for _ in 0..300 {
                let (u1, u2) = (rng.random::<f32>(), Vec2::new(rng.random(), rng.random()));
                match (kernel.sample(&ctx, kq, wi, u1, u2), stack.sample(&ctx, sq, wi, u1, u2)) {
                    (None, None) => {}
                    (Some(a), Some(b)) => {
                        let (ka, kb) = ((a.wo, a.pdf, a.sampled_type), (b.wo, b.pdf, b.sampled_type));
                        assert_eq!(ka, kb, "{name}: sample {wi} {u1} {u2}");
                        assert_eq!(a.sampled_component, b.sampled_component, "{name}: sample");
                        assert!(close(a.weight, b.weight), "{name}: sample weight {} vs {}", a.weight, b.weight);
                        kinds[a.sampled_component as usize] += 1;
                    }
                    (a, b) => panic!("{name}: sample {wi} {u1} {u2}: {a:?} vs {b:?}"),
                }
            }
        }
        // Every lobe was drawn: the test compares all three paths.
        assert!(kinds.iter().all(|&n| n > 0), "{name}: lobes drawn {kinds:?}");
    };
    for (i, (outer, inner)) in stacks.iter().enumerate() {
        let kernel = m(&two(outer, inner, &base));
        let slotted = m(&two(outer, inner, slot));
        let stack = slotted.clone().without_prebinding();
        assert!(prebound(&kernel) && prebound(&slotted), "stack {i}: no kernel");
        agree(&format!("stack {i}"), &kernel, &Query::RGB, &stack, &q);
        agree(&format!("stack {i}, slotted"), &slotted, &q, &stack, &q);
        // (RGB absorption needs the RGB mode.)
        if let Ok(spectral) = Material::from_json(&two(outer, inner, spectrum), ColorMode::Spectral) {
            assert!(prebound(&spectral), "stack {i}, spectral: no kernel");
            let general = spectral.clone().without_prebinding();
            agree(&format!("stack {i}, spectral"), &spectral, &spectral_q, &general, &spectral_q);
            spectral_stacks += 1;
        }
    }
    assert!(spectral_stacks >= 3, "{spectral_stacks} stacks in the spectral mode");
    let (outer, inner) = stacks[0];
    let others = [
        two(r#""alpha": 0, "int_ior": 1.5"#, inner, &base),
        two(r#""distribution": "ggx", "alpha": {"slot": 1}, "int_ior": 1.5"#, inner, &base),
        two(&format!(r#"{outer}, "form": "lossless""#), inner, &base),
        two(
            outer,
            inner,
            &two(
                r#""alpha": 0.3, "int_ior": 1.3, "ext_ior": 1.7"#,
                r#""alpha": 0.3, "int_ior": 1.6, "ext_ior": 1.3"#,
                &base,
            ),
        ),
        two(outer, inner, r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2}"#),
    ];
    let slots2 = [0.2f32, 0.2, 0.0, 0.0];
    let q2 = Query { wavelengths: Vec4::ZERO, slots: &slots2, user: std::ptr::null(), n_channels: 3 };
    for json in &others {
        let mat = m(json);
        assert!(!prebound(&mat), "{json}: a kernel");
        let general = mat.clone().without_prebinding();
        for &wi in &dirs {
            for &wo in &dirs {
                assert_eq!(mat.eval_pdf(&ctx, &q2, wi, wo), general.eval_pdf(&ctx, &q2, wi, wo), "{json}");
            }
        }
    }
}

/// Directional albedo by the material's own sampler: the mean sample weight
/// over `n` samples of a fixed seed (unbiased for the closed form and the walk,
/// which shares its sampler), RGB.
fn sampled_albedo(mat: &Material, wi: Vec3, n: usize) -> Vec4 {
    let ctx = Context::default();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut acc = Vec4::ZERO;
    for _ in 0..n {
        if let Some(s) = mat.sample(&ctx, &Query::RGB, wi, rng.random(), Vec2::new(rng.random(), rng.random())) {
            acc += s.weight;
        }
    }
    acc / n as f32
}

/// The physical form over Lambert against the random walk through the same
/// stack (a second opinion beside the slab of tests/slab.rs): one coat (GGX
/// 0.2, 0.5 and Beckmann 0.3, with and without absorption) and two coats
/// (the bench's tinted stack, and a coat of lower index under a rough one),
/// and one coat of lower index than the medium above (η 0.8, whose base's
/// light leaves outside the macro-normal's refraction cone), at 0°, 60° and
/// 80°: the closed form's albedo by quadrature of its eval (400 × 800), the
/// walk's by its sampler. Tolerance 1 % per channel: half the issue's 2 %
/// target; the walk's albedo over 60000 samples of 4 walks has a standard
/// error of about 0.15 % (more for η 0.8, whose base's light outside the
/// refraction cone only the coat's lobe proposes), the closed form's tables
/// about 0.3 %. The lossless form
/// misses by +10 % or more on the first two stacks (asserted, so the test
/// tells the forms apart).
#[test]
fn physical_form_equals_the_walk_over_lambert() {
    let stacks = [
        r#""distribution": "ggx", "alpha": 0.2, "int_ior": 1.5, "ext_ior": 1.0, "base": {"type": "lambert", "reflectance": 0.8}"#,
        r#""distribution": "ggx", "alpha": 0.5, "int_ior": 1.5, "ext_ior": 1.0, "base": {"type": "lambert", "reflectance": 0.8}"#,
        r#""alpha": 0.3, "int_ior": 1.5, "ext_ior": 1.0, "sigma_a": [0.2, 0.5, 1.5], "base": {"type": "lambert", "reflectance": [0.9, 0.6, 0.3]}"#,
        r#""alpha": 0.05, "int_ior": 1.5, "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.7, "ext_ior": 1.5, "sigma_a": [1.2, 0.3, 0.1], "thickness": 0.5, "base": {"type": "lambert", "reflectance": 0.8}}"#,
        r#""alpha": 0.3, "int_ior": 1.5, "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.3, "ext_ior": 1.5, "base": {"type": "lambert", "reflectance": 0.8}}"#,
        r#""distribution": "ggx", "alpha": 0.3, "int_ior": 1.2, "ext_ior": 1.5, "base": {"type": "lambert", "reflectance": 0.8}"#,
    ];
    for (k, st) in stacks.iter().enumerate() {
        let physical = m(&format!(r#"{{"type": "roughcoating", {st}}}"#));
        let lossless = m(&format!(r#"{{"type": "roughcoating", "form": "lossless", {st}}}"#));
        let walk = m(&format!(r#"{{"type": "roughcoating", "mode": "reference", "nsamples": 4, {st}}}"#));
        for deg in [0.0f32, 60.0, 80.0] {
            let (p, w) = (smooth_albedo(&physical, dir(deg)), sampled_albedo(&walk, dir(deg), 60_000));
            let rel = (p / w - Vec4::ONE).truncate();
            println!(
                "stack {k}, {deg}°: physical {:.4} walk {:.4} ({:+.2} %)",
                p.truncate(),
                w.truncate(),
                100.0 * rel
            );
            // η 0.8 (the last stack): 1.5 %, the walk's noise there is larger.
            let tol = if k == stacks.len() - 1 { 0.015 } else { 0.01 };
            assert!(rel.abs().max_element() < tol, "stack {k} at {deg}°: physical {p} vs walk {w}");
            if k < 2 {
                let l = sampled_albedo(&lossless, dir(deg), 50_000);
                assert!(l.x > 1.1 * w.x, "stack {k} at {deg}°: lossless {l} vs walk {w}");
            }
        }
    }
}

/// `Material::eval_pdf_sample` (one call per path vertex, where models may
/// share the work that depends on wi alone: the coat-over-Lambert kernel
/// reads its lobe probability and T(θi) once) returns exactly what
/// `eval_pdf` and `sample` return, bit for bit, for the kernels of one and
/// two coats (constant and slotted base), the general stack and single
/// models; and each half alone where the other's input is invalid.
#[test]
fn eval_pdf_sample_equals_the_two_calls() {
    let coat = r#""type": "roughcoating", "alpha": 0.3, "int_ior": 1.6, "sigma_a": [0.4, 0.1, 1.3], "thickness": 0.5"#;
    let inner = r#""type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.8, "ext_ior": 1.6"#;
    let materials = [
        m(&format!(r#"{{{coat}, "base": {{"type": "lambert", "reflectance": [0.2, 0.5, 0.8]}}}}"#)),
        m(&format!(r#"{{{coat}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}"#)),
        m(&format!(r#"{{{coat}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}"#)).without_prebinding(),
        // Two coats: their kernel (constant and slotted base) and the general stack.
        m(&format!(
            r#"{{{coat}, "base": {{{inner}, "base": {{"type": "lambert", "reflectance": [0.2, 0.5, 0.8]}}}}}}"#
        )),
        m(&format!(r#"{{{coat}, "base": {{{inner}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}}}"#)),
        m(&format!(r#"{{{coat}, "base": {{{inner}, "base": {{"type": "lambert", "reflectance": {{"slot": 0}}}}}}}}"#))
            .without_prebinding(),
        m(&format!(
            r#"{{{coat}, "base": {{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2, "eta": [0.2, 0.4, 1.4], "k": [3.6, 2.4, 1.8]}}}}"#
        )),
        m(r#"{"type": "torrancesparrow", "distribution": "beckmann", "alpha": 0.3}"#),
        m(r#"{"type": "lambert"}"#),
    ];
    let slots = [0.3f32, 0.6, 0.9, 0.0];
    let q = Query { wavelengths: Vec4::ZERO, slots: &slots, user: std::ptr::null(), n_channels: 3 };
    let ctx = Context::default();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut dir = || {
        let (z, phi) = (rng.random_range(-0.2f32..1.0), rng.random_range(0.0..std::f32::consts::TAU));
        let r = (1.0 - z * z).sqrt();
        Vec3::new(r * phi.cos(), r * phi.sin(), z)
    };
    let mut rng2 = rand_pcg::Pcg64::seed_from_u64(12);
    for (i, mat) in materials.iter().enumerate() {
        for _ in 0..4000 {
            let (wi, wo) = (dir(), dir());
            let (u1, u2) = (rng2.random::<f32>(), Vec2::new(rng2.random(), rng2.random()));
            let both = mat.eval_pdf_sample(&ctx, &q, wi, wo, u1, u2);
            assert_eq!(both, (mat.eval_pdf(&ctx, &q, wi, wo), mat.sample(&ctx, &q, wi, u1, u2)), "material {i}");
            let bad_wo = mat.eval_pdf_sample(&ctx, &q, wi, Vec3::ZERO, u1, u2);
            assert_eq!(bad_wo, ((Vec4::ZERO, 0.0), mat.sample(&ctx, &q, wi, u1, u2)), "material {i}");
            let bad_u = mat.eval_pdf_sample(&ctx, &q, wi, wo, f32::NAN, u2);
            assert_eq!(bad_u, (mat.eval_pdf(&ctx, &q, wi, wo), None), "material {i}");
        }
    }
}
