//! The `roughcoating` / `coating` Mitsuba plugins: over lamina bases and over
//! Mitsuba's own BSDFs, against `roughplastic`, through the harness, and with
//! bad input.

use glam::{Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_tools::harness::{check, MitsubaSubject, Options, Status};
use lamina_tools::host::MitsubaBsdf;

const WL: Vec4 = Vec4::new(450.0, 520.0, 590.0, 660.0);

fn load(variant: &str, xml: &str) -> MitsubaBsdf {
    MitsubaBsdf::load(variant, xml).unwrap_or_else(|e| panic!("{xml}: {e}"))
}

fn dirs() -> Vec<Vec3> {
    let mut v = Vec::new();
    for t in [0.0f32, 20.0, 40.0, 60.0, 75.0, 85.0] {
        for p in [0.0f32, 70.0, 160.0, 250.0] {
            let (t, p) = (t.to_radians(), p.to_radians());
            v.push(Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()));
        }
    }
    v
}

/// Largest relative difference of eval over a direction grid, with values
/// below 1 % of the largest compared absolutely.
fn max_rel_diff(a: &MitsubaBsdf, b: &MitsubaBsdf, ctx: &Context) -> f32 {
    let grid = dirs();
    let mut peak = 0.0f32;
    let mut vals = Vec::new();
    for &wi in &grid {
        for &wo in &grid {
            let (x, y) = (a.eval(ctx, wi, wo, WL).unwrap(), b.eval(ctx, wi, wo, WL).unwrap());
            peak = peak.max(y.max_element());
            vals.push((x, y));
        }
    }
    let n = a.channels() as usize;
    vals.iter()
        .map(|(x, y)| (0..n).map(|c| (x[c] - y[c]).abs() / y[c].abs().max(0.01 * peak)).fold(0.0, f32::max))
        .fold(0.0, f32::max)
}

/// A rough coat over Lambert has the form of Mitsuba's roughplastic with
/// nonlinear = true: the same specular lobe (bit for bit for GGX; for
/// Beckmann within the 0.35 % per G1 of the rational G1 Mitsuba uses where
/// lamina's coats use the exact one) and a diffuse term
/// ρ T(θi) T(θo) / (π η² (1 − ρ r̄)) in which both take the internal
/// reflectance r̄ from the interface's inside reflection lobe, so both lose
/// the light a single-scattering interface masks, as the geometric slab
/// does (`lamina slab`). (lamina 0.1's lossless form returned it, 1.6 % to
/// 53 % brighter.) What is left is quadrature: Mitsuba's r̄ is a mean over 64
/// equally spaced cosines of a reflectance with a kink at the critical angle,
/// its T a table of its own. Asserted: the ratio within [0.99, 1.02] over the
/// direction grid and constant to 1.5 %. Measured for ρ = 0.8
/// (`cargo test --release --test coating_plugin -- --nocapture`): 0.999 to
/// 1.014 over Beckmann and GGX at alpha 0.05 / 0.2 / 0.5.
#[test]
fn coat_over_lambert_versus_roughplastic_nonlinear() {
    for dist in ["beckmann", "ggx"] {
        for alpha in ["0.05", "0.2", "0.5"] {
            let common = format!(
                r#"<string name="distribution" value="{dist}"/><float name="alpha" value="{alpha}"/><float name="int_ior" value="1.5"/>"#
            );
            let ours = format!(
                r#"<bsdf type="roughcoating">{common}<bsdf type="lambert"><float name="reflectance" value="0.8"/></bsdf></bsdf>"#
            );
            let theirs = format!(
                r#"<bsdf type="roughplastic">{common}<boolean name="nonlinear" value="true"/><float name="diffuse_reflectance" value="0.8"/></bsdf>"#
            );
            for variant in ["scalar_rgb", "scalar_spectral"] {
                let (a, b) = (load(variant, &ours), load(variant, &theirs));
                // GGX: bit for bit. Beckmann: lamina's coats use the exact
                // Smith G1 (their pdf then matches their sampler), Mitsuba the
                // rational approximation, within its stated 0.35 % per G1.
                let spec = max_rel_diff(&a, &b, &Context::component(0));
                let tol = if dist == "ggx" { 1e-5 } else { 7e-3 };
                assert!(spec < tol, "{dist} {alpha} {variant}: specular lobes differ by {spec}");
                let diffuse = Context::component(1);
                let (mut lo, mut hi) = (f32::MAX, f32::MIN);
                for &wi in &dirs() {
                    for &wo in &dirs() {
                        let (x, y) = (a.eval(&diffuse, wi, wo, WL).unwrap().x, b.eval(&diffuse, wi, wo, WL).unwrap().x);
                        if y > 1e-3 {
                            lo = lo.min(x / y);
                            hi = hi.max(x / y);
                        }
                    }
                }
                eprintln!("{dist} alpha {alpha} {variant}: diffuse ratio lamina/roughplastic {lo:.4} .. {hi:.4}");
                assert!(hi / lo < 1.015, "{dist} {alpha} {variant}: ratio varies {lo} .. {hi}");
                assert!(lo >= 0.99 && hi <= 1.02, "{dist} {alpha} {variant}: ratio {lo} .. {hi}");
            }
        }
    }
}

/// A lamina base and the equivalent Mitsuba base (reached through the
/// external-BSDF callbacks) give the same coated values.
#[test]
fn lamina_and_mitsuba_bases_coat_alike() {
    for variant in ["scalar_rgb", "scalar_spectral"] {
        let a = load(
            variant,
            r#"<bsdf type="roughcoating"><float name="alpha" value="0.2"/><bsdf type="lambert"><rgb name="reflectance" value="0.7, 0.5, 0.2"/></bsdf></bsdf>"#,
        );
        let b = load(
            variant,
            r#"<bsdf type="roughcoating"><float name="alpha" value="0.2"/><bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.5, 0.2"/></bsdf></bsdf>"#,
        );
        // A diffuse Mitsuba base reports its albedo per point and wavelength
        // (eval_diffuse_reflectance), so the values are the same.
        let tol = 1e-5;
        let d = max_rel_diff(&a, &b, &Context::default());
        assert!(d < tol, "{variant}: lambert vs diffuse base differ by {d}");
        // Glossy bases, in the lossless form: the physical form widens a
        // lamina microfacet base under a rough coat (glossy_coat.rs), which
        // it cannot do for an opaque Mitsuba base (evaluated at the refracted
        // directions as in the lossless form).
        let a = load(
            variant,
            r#"<bsdf type="roughcoating"><float name="alpha" value="0.1"/><string name="form" value="lossless"/><bsdf type="torrancesparrow"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf></bsdf>"#,
        );
        let b = load(
            variant,
            r#"<bsdf type="roughcoating"><float name="alpha" value="0.1"/><string name="form" value="lossless"/><bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf></bsdf>"#,
        );
        // The series uses the albedo estimate (lamina: Fresnel at cos 0.6;
        // Mitsuba base: sampled at 45 degrees), a few percent apart.
        let d = max_rel_diff(&a, &b, &Context::default());
        assert!(d < 0.05, "{variant}: torrancesparrow vs roughconductor base differ by {d}");
    }
}

/// An index-matched coat without absorption vanishes: the plugin equals its
/// base exactly.
#[test]
fn index_matched_coat_vanishes_in_mitsuba() {
    let base = r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Cu"/></bsdf>"#;
    for variant in ["scalar_rgb", "scalar_spectral"] {
        let coated = load(
            variant,
            &format!(
                r#"<bsdf type="roughcoating"><float name="int_ior" value="1.3"/><float name="ext_ior" value="1.3"/>{base}</bsdf>"#
            ),
        );
        let plain = load(variant, base);
        assert_eq!(max_rel_diff(&coated, &plain, &Context::default()), 0.0);
        assert_eq!(coated.flags(), plain.flags());
    }
}

/// roughcoating passes the harness over every lamina base and over Mitsuba's
/// roughconductor and diffuse, in both sampling modes.
#[test]
fn coatings_pass_the_harness() {
    let bases = [
        r#"<bsdf type="lambert"><rgb name="reflectance" value="0.8, 0.5, 0.2"/></bsdf>"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><string name="material" value="Au"/></bsdf>"#,
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.3"/><float name="int_ior" value="1.7"/><float name="ext_ior" value="1.5"/><rgb name="sigma_a" value="0.2, 0.5, 0.9"/><bsdf type="lambert"/></bsdf>"#,
        r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.25"/><string name="material" value="Cu"/></bsdf>"#,
        r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.6, 0.9"/></bsdf>"#,
    ];
    for base in bases {
        for sampling in ["local", "global"] {
            let xml = format!(
                r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.1"/><string name="sampling" value="{sampling}"/>{base}</bsdf>"#
            );
            let s = MitsubaSubject(load("scalar_rgb", &xml));
            let r = check(&s, &Options { wi_deg: vec![0.0, 45.0, 80.0], samples: 1_000_000, ..Options::default() });
            assert!(r.passed(), "{xml}:\n{}", r.table());
        }
    }
    // The smooth coat (delta reflection) in spectral.
    let s = MitsubaSubject(load("scalar_spectral", r#"<bsdf type="coating"><bsdf type="lambert"/></bsdf>"#));
    let r = check(&s, &Options { wi_deg: vec![0.0, 60.0], ..Options::default() });
    assert!(r.passed(), "coating:\n{}", r.table());
}

#[test]
fn bad_coating_input_names_the_parameter() {
    let cases = [
        (r#"<bsdf type="roughcoating"/>"#, "nested BSDF"),
        (r#"<bsdf type="roughcoating"><bsdf type="lambert"/><bsdf type="diffuse"/></bsdf>"#, "exactly one nested BSDF"),
        (r#"<bsdf type="roughcoating"><float name="alpha" value="-0.1"/><bsdf type="lambert"/></bsdf>"#, "alpha"),
        (r#"<bsdf type="roughcoating"><float name="int_ior" value="-1.5"/><bsdf type="lambert"/></bsdf>"#, "int_ior"),
        (r#"<bsdf type="roughcoating"><float name="thickness" value="-1"/><bsdf type="lambert"/></bsdf>"#, "thickness"),
        (r#"<bsdf type="roughcoating"><float name="sigma_a" value="-2"/><bsdf type="lambert"/></bsdf>"#, "sigma_a"),
        (
            r#"<bsdf type="roughcoating"><string name="sampling" value="random"/><bsdf type="lambert"/></bsdf>"#,
            "sampling",
        ),
        (r#"<bsdf type="roughcoating"><texture type="checkerboard" name="base"/></bsdf>"#, "nested BSDF"),
    ];
    for (xml, needle) in cases {
        let e = MitsubaBsdf::rejection("scalar_rgb", xml)
            .unwrap_or_else(|| panic!("{xml} loaded but should have been rejected"));
        assert!(e.contains(needle), "error for {xml} does not name '{needle}': {e}");
    }
}

/// NaN and below-horizon directions give zero through the plugin.
#[test]
fn coating_hygiene() {
    let b = load("scalar_rgb", r#"<bsdf type="roughcoating"><bsdf type="roughconductor"/></bsdf>"#);
    let s = MitsubaSubject(b);
    let r = lamina_tools::harness::hygiene(&s);
    assert_eq!(r.status, Status::Pass, "{}", r.measured);
    let c = Context::default();
    let v = s.0.eval(&c, Vec3::new(f32::NAN, 0.0, 1.0), Vec3::Z, WL).unwrap();
    assert_eq!(v, Vec4::ZERO);
    let v = s.0.eval(&c, Vec3::Z, Vec3::new(0.0, 0.6, -0.8), WL).unwrap();
    assert_eq!(v, Vec4::ZERO);
}

/// The showcase materials (scenes/showcase_layers.xml) return no NaN, Inf or
/// negative value over the hygiene grid, in both variants.
#[test]
fn showcase_bsdfs_are_clean() {
    let text = std::fs::read_to_string(lamina_tools::render::scene("showcase_layers.xml")).unwrap();
    let mut fragments = Vec::new();
    let mut rest = text.as_str();
    // Each sphere holds one top-level <bsdf ...> ... </bsdf> block.
    while let Some(i) = rest.find("<float name=\"radius\"") {
        rest = &rest[i..];
        let start = rest.find("<bsdf").unwrap();
        let end = rest.find("</shape>").unwrap();
        fragments.push(rest[start..end].trim().to_string());
        rest = &rest[end..];
    }
    assert_eq!(fragments.len(), 5);
    for f in &fragments {
        for variant in ["scalar_rgb", "scalar_spectral"] {
            let s = MitsubaSubject(load(variant, f));
            let r = lamina_tools::harness::hygiene(&s);
            assert_eq!(r.status, Status::Pass, "{variant} {f}: {}", r.measured);
        }
    }
}

/// A Mitsuba 0.6 scene's roughcoating (camelCase names, version 0.6.0) is
/// upgraded by Mitsuba's own parser and loads with the same values as the
/// 3.x spelling.
#[test]
fn mitsuba_0_6_roughcoating_loads() {
    let old = r#"<bsdf version="0.6.0" type="roughcoating"><float name="intIOR" value="1.6"/><float name="extIOR" value="1.0"/><spectrum name="sigmaA" value="0.3"/><float name="thickness" value="2"/><float name="alpha" value="0.15"/><bsdf type="diffuse"/></bsdf>"#;
    let new = r#"<bsdf type="roughcoating"><float name="int_ior" value="1.6"/><float name="ext_ior" value="1.0"/><float name="sigma_a" value="0.3"/><float name="thickness" value="2"/><float name="alpha" value="0.15"/><bsdf type="diffuse"/></bsdf>"#;
    for variant in ["scalar_rgb", "scalar_spectral"] {
        let (a, b) = (load(variant, old), load(variant, new));
        assert_eq!(max_rel_diff(&a, &b, &Context::default()), 0.0, "{variant}");
    }
}

/// A textured coat roughness: the interface tables are tabulated over alpha
/// and interpolated per query. The plugin loads with a checkerboard alpha and
/// stays clean; the interpolated values are checked on the Rust side
/// (tests/coating.rs, `textured_alpha_matches_constant`).
#[test]
fn textured_coat_alpha_loads() {
    let xml = r#"<bsdf type="roughcoating"><texture type="checkerboard" name="alpha"><float name="color0" value="0.05"/><float name="color1" value="0.4"/></texture><bsdf type="lambert"/></bsdf>"#;
    for variant in ["scalar_rgb", "scalar_spectral"] {
        let s = MitsubaSubject(load(variant, xml));
        let r = lamina_tools::harness::hygiene(&s);
        assert_eq!(r.status, Status::Pass, "{variant}: {}", r.measured);
        assert!(s.0.describe().contains("\"alpha\":{\"slot\""), "{}", s.0.describe());
    }
}

/// `lamina check` passes for a rough coat over every lamina base, over
/// Mitsuba's roughconductor (reached through the external callbacks) and
/// over another coat, in both sampling modes: chi-square, pdf integral,
/// consistency, energy, hygiene and flags (reciprocity judged where the
/// base is reciprocal). scalar_rgb, 2e5 samples per chi-square test (the
/// plugin table runs the full 1e6 on a selection), incident angles 0, 40
/// and 75 degrees.
#[test]
fn coat_over_every_base_passes_in_both_sampling_modes() {
    let bases = [
        r#"<bsdf type="lambert"><rgb name="reflectance" value="0.7, 0.4, 0.2"/></bsdf>"#,
        r#"<bsdf type="torrancesparrow"><float name="alpha" value="0.3"/><string name="material" value="Cu"/></bsdf>"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="gaussian"/><float name="alpha" value="0.2"/></bsdf>"#,
        r#"<bsdf type="phong"><float name="exponent" value="20"/></bsdf>"#,
        r#"<bsdf type="blinnphong"><boolean name="normalized" value="true"/></bsdf>"#,
        r#"<bsdf type="ward"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.25"/></bsdf>"#,
        r#"<bsdf type="lafortune"/>"#,
        r#"<bsdf type="strauss"/>"#,
        r#"<bsdf type="orennayar"><float name="alpha" value="0.5"/></bsdf>"#,
        r#"<bsdf type="smoothconductor"><string name="material" value="Au"/></bsdf>"#,
        r#"<bsdf type="smoothdielectric"/>"#,
        r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/><string name="material" value="Al"/></bsdf>"#,
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.3"/><float name="int_ior" value="1.7"/><rgb name="sigma_a" value="0.3, 0.1, 0.05"/><bsdf type="lambert"/></bsdf>"#,
    ];
    for base in bases {
        for sampling in ["local", "global"] {
            let xml = format!(
                r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.15"/><string name="sampling" value="{sampling}"/>{base}</bsdf>"#
            );
            let s = MitsubaSubject(load("scalar_rgb", &xml));
            let opts = Options {
                wi_deg: vec![0.0, 40.0, 75.0],
                samples: 200_000,
                expect_reciprocal: lamina_tools::harness::expects_reciprocity(&s, &xml),
                ..Options::default()
            };
            let r = check(&s, &opts);
            assert!(r.passed(), "{xml} failed the harness:\n{}", r.table());
        }
    }
}
