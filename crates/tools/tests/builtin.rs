//! lamina's plugins, loaded in Mitsuba through the harness host, against
//! Mitsuba's own built-ins where the models coincide:
//! - `lambert` equals `diffuse` to 1e-6 relative (same maths, same warp);
//! - `torrancesparrow` with Smith masking and conductor Fresnel equals
//!   `roughconductor` to 1e-4 relative (same formulas in f32; the residual is
//!   rounding in erf/erfinv/sin/cos implementations).
//!
//! - `smoothconductor` and `smoothdielectric` equal `conductor` and
//!   `dielectric` to 1e-5 (the same Fresnel formulas; delta lobes are
//!   compared through their samples: direction, probability, weight, eta).
//!
//! Both in scalar_rgb and scalar_spectral, for eval, pdf, eval_pdf and sample.

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::{flags, Context};
use lamina_tools::host::{sample_wo, MitsubaBsdf};

const WAVELENGTHS: Vec4 = Vec4::new(420.0, 515.0, 600.0, 690.0);

fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// Incident and outgoing directions from normal to 85 degrees, all azimuths,
/// plus a few below the horizon.
fn direction_grid() -> Vec<Vec3> {
    let mut v = Vec::new();
    for t in [0.0, 10.0, 30.0, 45.0, 60.0, 75.0, 85.0] {
        for p in [0.0, 40.0, 135.0, 210.0, 300.0] {
            v.push(dir(t, p));
        }
    }
    v.push(dir(120.0, 30.0));
    v.push(dir(95.0, 200.0));
    v
}

/// Relative difference with an absolute floor: values below `floor` are
/// compared absolutely (near-zero tails make relative error meaningless).
fn rel(a: f32, b: f32, floor: f32) -> f32 {
    (a - b).abs() / b.abs().max(floor)
}

fn compare(ours_xml: &str, theirs_xml: &str, tol: f32) {
    for variant in ["scalar_rgb", "scalar_spectral"] {
        let ours = MitsubaBsdf::load(variant, ours_xml).unwrap_or_else(|e| panic!("{ours_xml}: {e}"));
        let theirs = MitsubaBsdf::load(variant, theirs_xml).unwrap_or_else(|e| panic!("{theirs_xml}: {e}"));
        assert_eq!(ours.flags(), theirs.flags(), "flags of {ours_xml}");
        assert_eq!(ours.component_count(), theirs.component_count());
        let ctx = Context::default();
        let n = ours.channels() as usize;
        let grid = direction_grid();
        let mut worst = 0.0f32;
        for &wi in &grid {
            for &wo in &grid {
                let (a, pa) = ours.eval_pdf(&ctx, wi, wo, WAVELENGTHS).unwrap();
                let (b, pb) = theirs.eval_pdf(&ctx, wi, wo, WAVELENGTHS).unwrap();
                let ea = ours.eval(&ctx, wi, wo, WAVELENGTHS).unwrap();
                let p1 = ours.pdf(&ctx, wi, wo, WAVELENGTHS).unwrap();
                let floor = 1e-3 * b.max_element().max(1e-6);
                for c in 0..n {
                    worst = worst.max(rel(a[c], b[c], floor)).max(rel(ea[c], b[c], floor));
                }
                worst = worst.max(rel(pa, pb, 1e-3 * pb.max(1e-6))).max(rel(p1, pb, 1e-3 * pb.max(1e-6)));
                assert!(worst <= tol, "{variant} {ours_xml} wi={wi} wo={wo}: ours ({a}, {pa}) vs ({b}, {pb})");
            }
            for i in 0..16 {
                let u = Vec2::new((i as f32 + 0.37) / 16.0, ((i * 7) % 16) as f32 / 16.0 + 0.03);
                let u1 = (i as f32 + 0.5) / 16.0;
                let sa = ours.sample(&ctx, wi, u1, u, WAVELENGTHS).unwrap();
                let sb = theirs.sample(&ctx, wi, u1, u, WAVELENGTHS).unwrap();
                if sb.pdf == 0.0 || Vec4::from_array(sb.weight.v).max_element() == 0.0 {
                    // A failed sample: ours must fail too (pdf 0 or zero weight).
                    assert!(
                        sa.pdf == 0.0 || Vec4::from_array(sa.weight.v).max_element() == 0.0,
                        "{variant} {ours_xml}: ours sampled where Mitsuba failed"
                    );
                    continue;
                }
                let d = (sample_wo(&sa) - sample_wo(&sb)).length();
                assert!(d <= tol, "{variant} {ours_xml} wi={wi} u={u}: wo {:?} vs {:?}", sa.wo, sb.wo);
                // The pdf of a sharp lobe is ill-conditioned in wo (at alpha 0.02 a
                // 1e-6 change of wo moves it by ~1e-4), so the sampled pdf is
                // compared with Mitsuba's pdf at *our* direction: the sample's
                // own consistency, while `d` above checks the mapping u -> wo.
                // A delta lobe has no density: its pdf is the lobe's probability.
                let pb_at_ours = if sb.sampled_type & flags::DELTA != 0 {
                    sb.pdf
                } else {
                    theirs.pdf(&ctx, wi, sample_wo(&sa), WAVELENGTHS).unwrap()
                };
                assert!(
                    rel(sa.pdf, pb_at_ours, 1e-6) <= tol,
                    "{variant} sample pdf {} vs {} (Mitsuba at its own wo: {}, |dwo| = {d:e})",
                    sa.pdf,
                    pb_at_ours,
                    sb.pdf
                );
                for c in 0..n {
                    assert!(
                        rel(sa.weight.v[c], sb.weight.v[c], 1e-6) <= tol,
                        "{variant} weight {:?} vs {:?}",
                        sa.weight,
                        sb.weight
                    );
                }
                assert_eq!(
                    (sa.sampled_type, sa.sampled_component, sa.eta),
                    (sb.sampled_type, sb.sampled_component, sb.eta)
                );
            }
        }
        eprintln!("{variant}: {ours_xml}: worst relative difference {worst:.2e} (tolerance {tol:.0e})");
    }
}

#[test]
fn lambert_equals_diffuse() {
    for refl in [r#"<float name="reflectance" value="0.5"/>"#, r#"<rgb name="reflectance" value="0.2, 0.6, 0.9"/>"#, ""]
    {
        compare(
            &format!(r#"<bsdf type="lambert">{refl}</bsdf>"#),
            &format!(r#"<bsdf type="diffuse">{refl}</bsdf>"#),
            1e-6,
        );
    }
}

#[test]
fn lambert_textured_equals_diffuse() {
    let tex = r#"<texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.1, 0.2, 0.3"/><rgb name="color1" value="0.8, 0.7, 0.6"/></texture>"#;
    compare(&format!(r#"<bsdf type="lambert">{tex}</bsdf>"#), &format!(r#"<bsdf type="diffuse">{tex}</bsdf>"#), 1e-6);
}

#[test]
fn torrancesparrow_equals_roughconductor() {
    let cases = [
        r#"<string name="distribution" value="beckmann"/><float name="alpha" value="0.1"/><string name="material" value="Au"/>"#,
        r#"<string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Au"/>"#,
        r#"<string name="distribution" value="ggx"/><float name="alpha" value="0.02"/><string name="material" value="Cu"/>"#,
        r#"<string name="distribution" value="beckmann"/><float name="alpha" value="0.8"/><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/>"#,
        r#"<string name="distribution" value="ggx"/><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.4"/><string name="material" value="Al"/>"#,
        r#"<string name="distribution" value="beckmann"/><float name="alpha_u" value="0.5"/><float name="alpha_v" value="0.15"/><float name="eta" value="1.3"/><float name="k" value="2.1"/>"#,
        r#"<string name="distribution" value="ggx"/><float name="alpha" value="0.25"/><boolean name="sample_visible" value="false"/><string name="material" value="Ag"/>"#,
        r#"<string name="distribution" value="beckmann"/><float name="alpha" value="0.25"/><boolean name="sample_visible" value="false"/><string name="material" value="Ag"/>"#,
        r#"<float name="alpha" value="0.2"/><rgb name="specular_reflectance" value="0.5, 0.8, 1.0"/>"#,
        "",
    ];
    for p in cases {
        compare(
            &format!(r#"<bsdf type="torrancesparrow">{p}</bsdf>"#),
            &format!(r#"<bsdf type="roughconductor">{p}</bsdf>"#),
            1e-4,
        );
    }
}

#[test]
fn smooth_models_equal_mitsubas_conductor_and_dielectric() {
    for p in [
        "",
        r#"<string name="material" value="Au"/>"#,
        r#"<rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/><float name="specular_reflectance" value="0.7"/>"#,
    ] {
        compare(
            &format!(r#"<bsdf type="smoothconductor">{p}</bsdf>"#),
            &format!(r#"<bsdf type="conductor">{p}</bsdf>"#),
            1e-5,
        );
    }
    for p in [
        "",
        r#"<float name="int_ior" value="1.33"/>"#,
        r#"<string name="int_ior" value="diamond"/><float name="ext_ior" value="1.2"/><rgb name="specular_transmittance" value="0.5, 0.8, 1.0"/>"#,
        r#"<float name="int_ior" value="1.0"/><float name="ext_ior" value="1.5"/>"#,
    ] {
        compare(
            &format!(r#"<bsdf type="smoothdielectric">{p}</bsdf>"#),
            &format!(r#"<bsdf type="dielectric">{p}</bsdf>"#),
            1e-5,
        );
    }
}

/// Every lamina plugin has a name of its own (Mitsuba would otherwise load
/// whichever it finds first), and every one is built and registered.
#[test]
fn plugin_names_are_lamina_s_own() {
    let theirs = lamina_tools::host::mitsuba_dir().join("plugins");
    let ours = lamina_tools::host::plugin_dir().expect("lamina plugin folder").join("plugins");
    for m in lamina_core::material::MODELS.iter().filter(|m| m.name != "external") {
        let so = format!("{}.so", m.name);
        assert!(!theirs.join(&so).exists(), "'{}' clashes with a Mitsuba built-in", m.name);
        assert!(ours.join(&so).exists(), "'{}' has no plugin in {}", m.name, ours.display());
    }
}

#[test]
fn bad_input_is_a_clear_mitsuba_error() {
    let cases = [
        (r#"<bsdf type="torrancesparrow"><float name="alpha" value="-0.1"/></bsdf>"#, "alpha"),
        (r#"<bsdf type="torrancesparrow"><string name="distribution" value="phong"/></bsdf>"#, "distribution"),
        (r#"<bsdf type="torrancesparrow"><float name="int_ior" value="-1.5"/></bsdf>"#, "int_ior"),
        (
            r#"<bsdf type="torrancesparrow"><float name="int_ior" value="1.5"/><float name="ext_ior" value="0"/></bsdf>"#,
            "ext_ior",
        ),
        (r#"<bsdf type="torrancesparrow"><string name="masking" value="ashikhmin"/></bsdf>"#, "masking"),
        (r#"<bsdf type="torrancesparrow"><string name="material" value="Unobtainium"/></bsdf>"#, "Unobtainium"),
        (r#"<bsdf type="torrancesparrow"><float name="eta" value="-1"/></bsdf>"#, "eta"),
        (r#"<bsdf type="torrancesparrow"><float name="alpha_u" value="0.1"/></bsdf>"#, "alpha_v"),
        (r#"<bsdf type="lambert"><float name="reflectance" value="-0.5"/></bsdf>"#, "reflectance"),
        (r#"<bsdf type="lambert"><float name="roughness" value="0.5"/></bsdf>"#, "roughness"),
        (
            r#"<bsdf type="lambert"><texture type="checkerboard" name="reflectance"/><float name="alpha" value="1"/></bsdf>"#,
            "alpha",
        ),
        (r#"<bsdf type="torrancesparrow"><texture type="checkerboard" name="distribution"/></bsdf>"#, "distribution"),
    ];
    for (xml, needle) in cases {
        let e = MitsubaBsdf::rejection("scalar_rgb", xml)
            .unwrap_or_else(|| panic!("{xml} loaded but should have been rejected"));
        assert!(e.contains(needle), "error for {xml} does not name '{needle}': {e}");
    }
    // The process is still alive and the host still works.
    assert!(MitsubaBsdf::load("scalar_rgb", r#"<bsdf type="lambert"/>"#).is_ok());
}

#[test]
fn unsupported_variant_names_the_supported_ones() {
    let e = MitsubaBsdf::load("cuda_ad_rgb", r#"<bsdf type="lambert"/>"#).err().unwrap();
    for v in ["scalar_rgb", "scalar_spectral", "llvm_ad_rgb", "llvm_ad_spectral"] {
        assert!(e.contains(v), "{e}");
    }
}

#[test]
fn plugin_describes_itself() {
    let b = MitsubaBsdf::load(
        "scalar_spectral",
        r#"<bsdf type="torrancesparrow"><string name="material" value="Au"/></bsdf>"#,
    )
    .unwrap();
    let s = b.describe();
    assert!(s.contains("torrancesparrow") && s.contains("eta"), "{s}");
}
