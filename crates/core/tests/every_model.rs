//! The invariants every model meets, written once (`lamina_core::testkit`)
//! and run over every model of the material table `MODELS`, so a model added
//! there is covered without a line here: at its defaults and at one
//! parameter set of each kind that stresses it, on degenerate directions
//! (grazing, exactly horizontal, below the horizon, NaN, infinite, not
//! normalised) eval, pdf and eval_pdf are finite and ≥ 0 and every sample is
//! finite with a positive pdf; and where the model has a non-delta lobe its
//! sampler passes a χ² test against its own pdf at 30° and 70° incidence
//! (Chi2::limit, a 5σ bound: a correct sampler fails about once in 10⁶).

use glam::{Vec2, Vec3};
use lamina_core::bsdf::{flags, Bsdf, Context, Sample, TransportMode};
use lamina_core::material::{ColorMode, Material, Query, MODELS};
use lamina_core::spectrum::Spectrum;
use lamina_core::testkit::{self, dir, Chi2Grid, Expect};

/// A material with the RGB query: the `Bsdf` the test kit drives.
struct Bound(Material);

impl Bsdf for Bound {
    fn flags(&self) -> u32 {
        self.0.flags()
    }
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        self.0.eval_pdf(ctx, &Query::RGB, wi, wo)
    }
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        self.0.eval(ctx, &Query::RGB, wi, wo)
    }
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.0.pdf(ctx, &Query::RGB, wi, wo)
    }
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        self.0.sample(ctx, &Query::RGB, wi, u1, u2)
    }
}

/// Stressing parameters per model, beyond its defaults (models not listed
/// are run at their defaults only). Those marked `narrow` have lobes finer
/// than the χ² grid resolves (a cell's 32 × 32 midpoints are 0.35° apart in φ) and
/// join the degenerate sweep only.
fn variants(name: &str) -> Vec<(String, bool)> {
    let v: &[&str] = match name {
        "torrancesparrow" => &[
            r#"{"distribution": "beckmann", "alpha_u": 0.001, "alpha_v": 1.5, "masking": "vcavity", "narrow": 1}"#,
            r#"{"distribution": "beckmann", "alpha_u": 0.1, "alpha_v": 0.8, "masking": "vcavity"}"#,
            r#"{"distribution": "gaussian", "alpha": 0.05, "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603]}"#,
        ],
        "roughcoating" => &[
            r#"{"alpha": 0.6, "int_ior": 1.3, "sigma_a": 2.0, "base": {"type": "torrancesparrow", "alpha": 0.05, "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]}}"#,
            r#"{"alpha": 0.3, "int_ior": 0.8, "base": {"type": "roughcoating", "alpha": 0.1, "base": {"type": "smoothconductor"}}}"#,
            // GGX over GGX over a mirror: the innermost coat's widening by
            // the coat above, with its angular shape (`glossy_coat::Above`),
            // and the trapped light.
            r#"{"distribution": "ggx", "alpha": 0.2, "int_ior": 1.5, "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.1, "int_ior": 1.8, "ext_ior": 1.5, "base": {"type": "smoothconductor", "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]}}}"#,
        ],
        "coating" => &[r#"{"thickness": 1, "sigma_a": [0.5, 1, 2], "base": {"type": "lambert", "reflectance": 0.9}}"#],
        "ward" => &[r#"{"alpha_u": 0.01, "alpha_v": 0.8, "normalization": "duer"}"#],
        "orennayar" => &[r#"{"sigma": 1.5, "form": "full"}"#],
        "phong" | "blinnphong" => &[r#"{"exponent": 5000, "narrow": 1}"#, r#"{"exponent": 0.5, "normalized": true}"#],
        "strauss" => &[r#"{"smoothness": 1, "metalness": 1, "transparency": 0.5}"#],
        _ => &[],
    };
    // "narrow" is this test's marker, not a field: it is taken out again.
    v.iter().map(|s| (s.replace(r#", "narrow": 1"#, ""), s.contains(r#""narrow""#))).collect()
}

fn materials() -> Vec<(String, Bound, bool)> {
    let mut out = Vec::new();
    for model in MODELS.iter().filter(|m| m.name != "external") {
        // At its defaults; a model that needs a base (a coating) gets a Lambert one.
        let needs_base = model.fields.iter().any(|f| f.name == "base");
        let base = if needs_base { r#", "base": {"type": "lambert"}"# } else { "" };
        let mut jsons = vec![(format!(r#"{{"type": "{}"{base}}}"#, model.name), false)];
        for (extra, narrow) in variants(model.name) {
            jsons.push((format!(r#"{{"type": "{}", {}"#, model.name, &extra[1..]), narrow));
        }
        for (json, narrow) in jsons {
            match Material::from_json(&json, ColorMode::Rgb) {
                Ok(m) => out.push((json, Bound(m), narrow)),
                Err(e) => panic!("{json}: {e}"),
            }
        }
    }
    assert!(out.len() >= MODELS.len(), "{} materials from {} models", out.len(), MODELS.len());
    out
}

#[test]
fn degenerate_inputs_are_safe_for_every_model() {
    let g = 1e-7f32;
    let gr = (1.0 - g * g).sqrt();
    let dirs = [
        Vec3::Z,
        -Vec3::Z,
        Vec3::X,
        -Vec3::Y,
        Vec3::new(gr, 0.0, g),
        Vec3::new(0.0, -gr, -g),
        dir(45.0, 45.0),
        dir(89.9, 300.0),
        -dir(30.0, 0.0),
        Vec3::new(0.6, 0.0, -0.8),
        Vec3::new(1e-30, 1e-30, 1e-38),
        Vec3::new(0.0, 1.0, 1e-7),
        Vec3::new(3.0, 0.0, 4.0),
        Vec3::new(f32::NAN, 0.0, 1.0),
        Vec3::new(0.0, f32::INFINITY, 1.0),
    ];
    let contexts = [
        Context::default(),
        Context::component(0),
        Context::component(1),
        Context { mode: TransportMode::Importance, ..Context::default() },
    ];
    for (json, m, _) in materials() {
        testkit::assert_safe_everywhere(&m, &contexts, &dirs, Expect::default(), &json);
    }
}

#[test]
fn every_sampler_matches_its_pdf() {
    // Delta lobes have no density: the test samples the others only.
    let smooth_lobes = Context { type_mask: flags::ALL_LOBES & !flags::DELTA & !flags::NULL, ..Context::default() };
    for (k, (json, m, narrow)) in materials().into_iter().enumerate() {
        if narrow || m.flags() & smooth_lobes.type_mask == 0 {
            continue;
        }
        for theta in [30.0, 70.0] {
            let grid = Chi2Grid { n_mu: 16, n_phi: 32, sub: 32, samples: 200_000, seed: 0xc41 + k as u64 };
            let c = testkit::chi_square(&m, &smooth_lobes, dir(theta, 20.0), &grid);
            println!("{json} at {theta}°: χ² {:.1}, dof {}, limit {:.1}", c.stat, c.dof, c.limit());
            assert!(c.passes(), "{json} at {theta}°: χ² {:.1} > {:.1} (dof {})", c.stat, c.limit(), c.dof);
        }
    }
}

/// The documented defaults are the parser's: for every field whose
/// documented default is a JSON value (a number, a bool or a quoted name),
/// the material given that value explicitly evaluates bit for bit like the
/// material without it, at directions that see every lobe (fields that only
/// one mode uses, rejected by name in the other, are skipped).
#[test]
fn documented_defaults_are_the_parsers() {
    let dirs =
        [(dir(30.0, 0.0), dir(30.0, 180.0)), (dir(60.0, 20.0), dir(10.0, 250.0)), (dir(80.0, 90.0), dir(45.0, 300.0))];
    let mut checked = 0;
    for model in MODELS.iter().filter(|m| m.is_plugin()) {
        let needs_base = model.fields.iter().any(|f| f.name == "base");
        let base = if needs_base { r#", "base": {"type": "lambert"}"# } else { "" };
        let plain = format!(r#"{{"type": "{}"{base}}}"#, model.name);
        let implicit = Bound(Material::from_json(&plain, ColorMode::Rgb).unwrap());
        for f in model.fields {
            let Ok(value) = serde_json::from_str::<serde_json::Value>(f.default) else { continue };
            let json = format!(r#"{{"type": "{}"{base}, "{}": {value}}}"#, model.name, f.name);
            let explicit = match Material::from_json(&json, ColorMode::Rgb) {
                Ok(m) => Bound(m),
                // Fields of one mode only (the walk's nsamples, max_depth) are
                // rejected in the other, by name: nothing to compare.
                Err(e) if e.to_string().contains("only used with") => continue,
                Err(e) => panic!("{json}: the documented default does not parse: {e}"),
            };
            for (wi, wo) in dirs {
                let c = Context::default();
                let (a, b) = (implicit.eval_pdf(&c, wi, wo), explicit.eval_pdf(&c, wi, wo));
                assert!(
                    a.0.to_array().map(f32::to_bits) == b.0.to_array().map(f32::to_bits)
                        && a.1.to_bits() == b.1.to_bits(),
                    "{json}: documented default differs from the parser's: {b:?} against {a:?}"
                );
                let u = Vec2::new(0.3, 0.7);
                let (sa, sb) = (implicit.sample(&c, wi, 0.4, u), explicit.sample(&c, wi, 0.4, u));
                assert_eq!(sa, sb, "{json}: sampling differs");
            }
            checked += 1;
        }
    }
    assert!(checked >= 40, "only {checked} documented defaults checked");
}
