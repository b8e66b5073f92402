//! Scene tests: every comparison of `lamina_tools::report::COMPARISONS` rendered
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

use lamina_tools::render::{self, Comparison};
use lamina_tools::report::{run_comparison, COMPARISONS, VARIANTS};

#[test]
fn plugins_render_like_the_builtins() {
    let dir = std::env::temp_dir().join(format!("lamina-scenes-{}", std::process::id()));
    for c in COMPARISONS {
        for variant in VARIANTS {
            let r = run_comparison(c, variant, 32, &dir).unwrap_or_else(|e| panic!("{}: {e}", c.id));
            let f = &r.figures;
            eprintln!("{} {variant}: {f:?}", c.id);
            f.check_identical(&format!("{} {variant}", c.id)).unwrap_or_else(|e| panic!("{e}"));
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
        let d = [("type", ty.to_string()), ("reflectance", refl.to_string()), ("seed", seed.to_string())];
        render::render(&scene, "scalar_rgb", &d, &dir.join(name)).unwrap()
    };
    let theirs0 = r("diffuse", "0.2, 0.45, 0.8", 0, "t0.exr");
    let theirs1 = r("diffuse", "0.2, 0.45, 0.8", 1, "t1.exr");
    let wrong0 = r("lambert", "0.206, 0.4635, 0.824", 0, "w0.exr");
    let wrong1 = r("lambert", "0.206, 0.4635, 0.824", 1, "w1.exr");
    let f = Comparison::new(&wrong0, &wrong1, &theirs0, &theirs1);
    assert!(!f.passes_identical(), "a 3 % brighter Lambert passed: {f:?}");
    let wrong0 = r("lambert", "0.23, 0.5175, 0.92", 0, "x0.exr");
    let wrong1 = r("lambert", "0.23, 0.5175, 0.92", 1, "x1.exr");
    let f = Comparison::new(&wrong0, &wrong1, &theirs0, &theirs1);
    assert!(!f.passes(), "a 15 % brighter Lambert passed the seed-independent test: {f:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Loading from Python: `mi.file_resolver().append(<plugin folder>)`.
#[test]
fn python_loads_the_plugins() {
    let plugins = lamina_tools::host::plugin_dir().unwrap();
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
    let out = std::process::Command::new(lamina_tools::host::mitsuba_python()).arg("-c").arg(&script).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("ok scalar_spectral"), "{stdout}");
}

/// roughcoating over lambert: the local and global sampling modes converge
/// to the same image (same statistics as the built-in comparisons: bias
/// within 4 standard errors, noise ratio ≤ 1.25), and the image beside
/// roughplastic(nonlinear) differs in its mean by less than 4 %: the
/// diffuse terms agree to the factor of tests/coating_plugin.rs (0.999 to
/// 1.014, both forms losing the masked light).
#[test]
fn coating_scenes() {
    use lamina_tools::report::{mean_ratio, COATING_COMPARISONS};
    let dir = std::env::temp_dir().join(format!("lamina-coating-scenes-{}", std::process::id()));
    let coat = render::scene("compare_coating.xml");
    let plastic = render::scene("compare_plastic.xml");
    for c in COATING_COMPARISONS {
        let r = |scene: &std::path::Path, sampling: Option<&str>, seed: u32, name: &str| {
            let mut d = vec![
                ("distribution", c.distribution.to_string()),
                ("alpha", c.alpha.to_string()),
                ("origin", c.origin.to_string()),
                ("seed", render::independent_seed(seed)),
                ("spp", "32".to_string()),
            ];
            if let Some(s) = sampling {
                d.push(("sampling", s.to_string()));
            }
            render::render(scene, "scalar_rgb", &d, &dir.join(name)).unwrap()
        };
        let (l0, l1) = (r(&coat, Some("local"), 0, "l0.exr"), r(&coat, Some("local"), 1, "l1.exr"));
        let (g0, g1) = (r(&coat, Some("global"), 2, "g0.exr"), r(&coat, Some("global"), 3, "g1.exr"));
        let modes = Comparison::new(&g0, &g1, &l0, &l1);
        assert!(modes.passes(), "{} {}: local vs global sampling differ: {modes:?}", c.distribution, c.alpha);
        let p = r(&plastic, None, 0, "p.exr");
        let md = mean_ratio(&l0, &p);
        eprintln!(
            "{} {} from ({}): mean difference to roughplastic {:+.2} %",
            c.distribution,
            c.alpha,
            c.origin,
            100.0 * md
        );
        assert!(md.abs() < 0.04, "{} {}: {md}", c.distribution, c.alpha);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The showcase scenes load and render (coated gold, varnish over a texture,
/// a three-layer stack, a coat over Mitsuba's roughconductor, a smooth coat)
/// without NaN or Inf. In scalar_spectral a pixel's sRGB may dip slightly
/// below zero: at 8 spp a saturated colour's few wavelength samples convert
/// to out-of-gamut sRGB, by an amount that grows with the sample's radiance
/// (the gallery's mirror and glass spheres see the directional light); so RGB
/// must be ≥ 0 and spectral ≥ −0.05 × max(1, the brightest value) on fewer
/// than 1 % of the values. That the BSDFs themselves never return negative
/// values is checked by `showcase_bsdfs_are_clean` (tests/coating_plugin.rs).
#[test]
fn showcase_scenes_render_finite() {
    let dir = std::env::temp_dir().join(format!("lamina-showcase-{}", std::process::id()));
    for scene in ["showcase_layers.xml", "showcase_strip.xml", "gallery.xml"] {
        for variant in ["scalar_rgb", "scalar_spectral"] {
            let img = render::render(&render::scene(scene), variant, &[("spp", "8".to_string())], &dir.join("s.exr"))
                .unwrap();
            assert!(img.data.iter().all(|v| v.is_finite()), "{scene} {variant}: NaN or Inf");
            let neg = img.data.iter().filter(|v| **v < 0.0).count();
            let min = img.data.iter().cloned().fold(f32::MAX, f32::min);
            let max = img.data.iter().cloned().fold(1.0, f32::max);
            if variant == "scalar_rgb" {
                assert_eq!(neg, 0, "{scene} {variant}: negative pixels");
            } else {
                assert!(
                    min >= -0.05 * max && neg * 100 < img.data.len(),
                    "{scene} {variant}: min {min} (max {max}), {neg} negative"
                );
            }
            assert!(img.mean() > 0.05, "{scene} {variant}: black image");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A coat over lamina's torrancesparrow (one Rust evaluation) and over
/// Mitsuba's roughconductor (external callbacks) render alike: the bases are
/// equal (tests/builtin.rs); the coats differ only through the albedo
/// estimate of the base in the internal-reflection series (Fresnel at
/// cos 0.6 for the lamina base, a sampled 45-degree albedo for the Mitsuba
/// one). Bound: image means within 2 %, and the seed-independent statistics
/// of a comparison (noise ratio ≤ 1.25).
#[test]
fn coat_over_lamina_and_mitsuba_conductors() {
    let dir = std::env::temp_dir().join(format!("lamina-coated-conductor-{}", std::process::id()));
    let scene = render::scene("compare_coated_conductor.xml");
    let r = |base: &str, seed: u32, name: &str| {
        let d = [("base", base.to_string()), ("seed", render::independent_seed(seed)), ("spp", "32".to_string())];
        render::render(&scene, "scalar_rgb", &d, &dir.join(name)).unwrap()
    };
    let (a0, a1) = (r("torrancesparrow", 0, "a0.exr"), r("torrancesparrow", 1, "a1.exr"));
    let (b0, b1) = (r("roughconductor", 2, "b0.exr"), r("roughconductor", 3, "b1.exr"));
    let f = Comparison::new(&a0, &a1, &b0, &b1);
    let md = lamina_tools::report::mean_ratio(&a0, &b0);
    eprintln!("coat over torrancesparrow vs over roughconductor: mean difference {:+.2} %, {f:?}", 100.0 * md);
    assert!(md.abs() < 0.02 && f.noise_ratio <= Comparison::MAX_NOISE_RATIO, "{md} {f:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The gallery shows every model: each BSDF of `report::GALLERY` is in
/// scenes/gallery.xml, and every lamina model (but the C ABI's `external` and
/// the coating forms, which appear as `roughcoating`) is among them.
#[test]
fn gallery_has_every_model() {
    let scene = std::fs::read_to_string(render::scene("gallery.xml")).unwrap();
    for (name, xml) in lamina_tools::report::GALLERY {
        assert!(scene.contains(xml), "{name}: its BSDF is not in scenes/gallery.xml");
    }
    for m in lamina_core::material::MODELS.iter().filter(|m| !["external", "coating"].contains(&m.name)) {
        let tag = format!("<bsdf type=\"{}\"", m.name);
        assert!(
            lamina_tools::report::GALLERY.iter().any(|(_, x)| x.starts_with(&tag)),
            "{} is not in the gallery",
            m.name
        );
    }
}

/// The albedo curves the gallery plots: a white Lambert is flat at its
/// reflectance (a closed form; 1e5 samples give a standard error of 0 since
/// every weight is exactly ρ), and classic Phong with k_s = 1, n = 1 starts
/// at 2π/3 (its measured energy gain, phong.rs) within 1 %.
#[test]
fn albedo_curves_match_closed_forms() {
    let lambert =
        lamina_tools::report::albedo_curve(r#"<bsdf type="lambert"><float name="reflectance" value="0.75"/></bsdf>"#)
            .unwrap();
    assert!(lambert.iter().all(|(_, a)| (a - 0.75).abs() < 1e-5), "{lambert:?}");
    let phong = lamina_tools::report::albedo_curve(
        r#"<bsdf type="phong"><float name="exponent" value="1"/><float name="specular_reflectance" value="1"/><float name="diffuse_reflectance" value="0"/></bsdf>"#,
    )
    .unwrap();
    let expected = 2.0 * std::f64::consts::PI / 3.0;
    assert!((phong[0].1 - expected).abs() < 0.01 * expected, "{phong:?}");
}
