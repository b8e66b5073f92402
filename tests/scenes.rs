//! Scene tests: every comparison of `lamina::report::COMPARISONS` rendered
//! with Mitsuba's command-line renderer (`mitsuba -a target/release/mitsuba`),
//! ours beside the built-in, in both variants.
//!
//! Tolerance, derived from the render noise (see `render::Comparison`):
//! the reference is rendered at two seeds, whose difference measures the
//! noise; ours must (a) have an image mean within 4 standard errors of the
//! reference's, and (b) differ from the reference per pixel by at most 1.25 ×
//! the reference's own seed-to-seed difference. Because the models coincide
//! and draw the same directions from the same random numbers, the same-seed
//! difference is also checked to be far below the noise (1 % of it).

use lamina::render::{self, Comparison};
use lamina::report::{run_comparison, COMPARISONS, VARIANTS};

#[test]
fn plugins_render_like_the_builtins() {
    let dir = std::env::temp_dir().join(format!("lamina-scenes-{}", std::process::id()));
    for c in COMPARISONS {
        for variant in VARIANTS {
            let r =
                run_comparison(c, variant, 32, &dir).unwrap_or_else(|e| panic!("{}: {e}", c.id));
            let f = &r.figures;
            eprintln!("{} {variant}: {f:?}", c.id);
            assert!(
                f.bias_z <= Comparison::MAX_BIAS_Z,
                "{} {variant}: mean differs by {:.2} standard errors",
                c.id,
                f.bias_z
            );
            assert!(
                f.noise_ratio <= Comparison::MAX_NOISE_RATIO,
                "{} {variant}: noise ratio {:.3}",
                c.id,
                f.noise_ratio
            );
            assert!(
                f.passes_identical(),
                "{} {variant}: same-seed error {:.2e} vs noise {:.2e}",
                c.id,
                f.relative_error,
                f.relative_noise
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The comparison itself must be able to fail: a Lambert whose albedo is 3 %
/// higher than the reference's is rejected by the same-seed criterion, and
/// one 15 % higher by the seed-independent statistics alone.
#[test]
fn comparison_rejects_a_different_material() {
    let dir = std::env::temp_dir().join(format!("lamina-scenes-neg-{}", std::process::id()));
    let scene = render::scene("compare_diffuse.xml");
    let r = |ty: &str, refl: &str, seed: u32, name: &str| {
        let d = [
            ("type", ty.to_string()),
            ("reflectance", refl.to_string()),
            ("seed", seed.to_string()),
        ];
        render::render(&scene, "scalar_rgb", &d, &dir.join(name)).unwrap()
    };
    let theirs0 = r("diffuse", "0.2, 0.45, 0.8", 0, "t0.exr");
    let theirs1 = r("diffuse", "0.2, 0.45, 0.8", 1, "t1.exr");
    let wrong0 = r("lambert", "0.206, 0.4635, 0.824", 0, "w0.exr");
    let wrong1 = r("lambert", "0.206, 0.4635, 0.824", 1, "w1.exr");
    let f = Comparison::new(&wrong0, &wrong1, &theirs0, &theirs1);
    assert!(
        !f.passes_identical(),
        "a 3 % brighter Lambert passed: {f:?}"
    );
    let wrong0 = r("lambert", "0.23, 0.5175, 0.92", 0, "x0.exr");
    let wrong1 = r("lambert", "0.23, 0.5175, 0.92", 1, "x1.exr");
    let f = Comparison::new(&wrong0, &wrong1, &theirs0, &theirs1);
    assert!(
        !f.passes(),
        "a 15 % brighter Lambert passed the seed-independent test: {f:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Loading from Python: `mi.file_resolver().append(<plugin folder>)`.
#[test]
fn python_loads_the_plugins() {
    let plugins = lamina::host::plugin_dir().unwrap();
    let script = format!(
        r#"
import mitsuba as mi
for variant in ["scalar_rgb", "scalar_spectral"]:
    mi.set_variant(variant)
    mi.file_resolver().append({plugins:?})
    ours = mi.load_dict({{"type": "lambert", "reflectance": {{"type": "rgb", "value": [0.2, 0.4, 0.6]}}}})
    ref = mi.load_dict({{"type": "diffuse", "reflectance": {{"type": "rgb", "value": [0.2, 0.4, 0.6]}}}})
    si = mi.SurfaceInteraction3f()
    si.wi = mi.Vector3f(0, 0, 1)
    wo = mi.Vector3f(0.6, 0, 0.8)
    a = ours.eval(mi.BSDFContext(), si, wo)
    b = ref.eval(mi.BSDFContext(), si, wo)
    assert all(abs(a[i] - b[i]) <= 1e-6 * abs(b[i]) for i in range(len(b))), (a, b)
    ts = mi.load_dict({{"type": "torrancesparrow", "material": "Au", "alpha": 0.3}})
    params = mi.traverse(ts)
    assert "alpha.value" in params, params
    before = ts.eval(mi.BSDFContext(), si, wo)
    params["alpha.value"] = 0.05
    params.update()
    after = ts.eval(mi.BSDFContext(), si, wo)
    assert after[0] < before[0], (before, after)
    print("ok", variant)
"#
    );
    let out = std::process::Command::new(lamina::host::mitsuba_python())
        .arg("-c")
        .arg(&script)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("ok scalar_spectral"), "{stdout}");
}
