//! lamina's plugins in Mitsuba's LLVM variants (llvm_ad_rgb, llvm_ad_spectral),
//! which record one native call per SIMD packet into Dr.Jit's kernels
//! (crates/mitsuba/packet_call.h):
//! - per query (tests/llvm/queries.py): `lambert` equals `diffuse` to 1e-6 and
//!   `torrancesparrow` equals `roughconductor` to 1e-4, as in the scalar
//!   variants (tests/builtin.rs); every plugin of the harness's table (and a
//!   textured coat) gives in the LLVM variants what it gives in the scalar
//!   ones to 1e-5;
//! - a coat over nested Mitsuba BSDFs (tests/llvm/nested.py; replayed over
//!   rounds that Dr.Jit answers, docs/llvm.md#nested-mitsuba-bsdfs) gives in
//!   the LLVM variants what it gives in the scalar ones, per query and in a
//!   render;
//! - renders: the report's comparison scenes, ours beside the built-in in
//!   llvm_ad_rgb, in Mitsuba's default symbolic mode and in evaluated mode
//!   (the statistics of tests/scenes.rs), a coat over Lambert in llvm_ad_rgb
//!   against scalar_rgb (independent random numbers: the seed-independent
//!   statistics) and symbolic against evaluated (the same random numbers:
//!   same-seed error below 1 % of the noise);
//! - Mitsuba's own chi-square test (`mi.chi2.ChiSquareTest` with
//!   `mi.chi2.BSDFAdapter`, tests/llvm/chi2.py) on every plugin of the
//!   harness's table but the random walk (left to `lamina check`: see
//!   `chi2_cases`) and on the built-ins lamina's models equal: a lamina
//!   plugin must pass wherever its built-in twin does (docs/llvm.md lists
//!   where Mitsuba's test rejects both, and why).

use lamina_tools::harness::PLUGIN_TABLE;
use lamina_tools::host;
use lamina_tools::render::{self, Comparison, EVALUATED};
use lamina_tools::report::{run_comparison, COMPARISONS};
use std::path::PathBuf;
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("lamina-llvm-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run a script of tests/llvm with the plugin folder and a JSON file.
fn python(script: &str, json: &serde_json::Value, dir: &std::path::Path) -> String {
    let input = dir.join("input.json");
    std::fs::write(&input, json.to_string()).unwrap();
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/llvm").join(script);
    let llvm = host::libllvm().unwrap_or_else(|e| panic!("{e}"));
    let out = Command::new(host::mitsuba_python())
        .arg(&path)
        .arg(host::plugin_dir().expect("plugin folder (build first)"))
        .arg(&input)
        .env("DRJIT_LIBLLVM_PATH", llvm)
        // mi.chi2 writes chi2_data.py into the working folder on a rejection.
        .current_dir(dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{script} failed ({}):\n{stdout}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
}

#[test]
fn queries_equal_the_builtins_and_the_scalar_variants() {
    let dir = scratch("queries");
    let table: Vec<&str> = PLUGIN_TABLE.iter().map(|(xml, _)| *xml).collect();
    let out = python("queries.py", &serde_json::json!(table), &dir);
    eprintln!("{out}");
    // Every twin in both variants and every table entry in both pairs of variants.
    assert_eq!(out.lines().filter(|l| l.starts_with("twin ")).count(), 10, "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("same ")).count(), 2 * (table.len() + 3), "{out}");
    assert!(out.lines().last() == Some("ok"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mitsuba BSDFs nested under the coats of tests/llvm/nested.py: a glossy
/// conductor, textured diffuse bases (a checkerboard and a bitmap that
/// nested.py writes; their per-point albedo is passed in), a plastic
/// (diffuse and glossy), smooth delta lobes in reflection and in
/// transmission (nested.py puts the first and the fourth under two coats).
const NESTED: [&str; 6] = [
    r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><string name="material" value="Au"/></bsdf>"#,
    r#"<bsdf type="diffuse"><texture type="checkerboard" name="reflectance"><rgb name="color0" value="0.1, 0.2, 0.3"/><rgb name="color1" value="0.8, 0.7, 0.6"/></texture></bsdf>"#,
    r#"<bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="{BITMAP}"/></texture></bsdf>"#,
    r#"<bsdf type="roughplastic"><string name="distribution" value="beckmann"/><float name="alpha" value="0.1"/><rgb name="diffuse_reflectance" value="0.5, 0.2, 0.1"/></bsdf>"#,
    r#"<bsdf type="conductor"><string name="material" value="Cu"/></bsdf>"#,
    r#"<bsdf type="dielectric"/>"#,
];

#[test]
fn a_coat_over_a_nested_mitsuba_bsdf_queries_in_llvm_as_in_scalar() {
    let dir = scratch("nested");
    let out = python("nested.py", &serde_json::json!(NESTED), &dir);
    eprintln!("{out}");
    // Every nested BSDF under two coats and two of them under a stack of
    // two, in both pairs of variants; five lobe selections and importance,
    // two through a coat that vanishes from lamina's stack.
    assert_eq!(out.lines().filter(|l| l.starts_with("same ")).count(), 2 * (2 * NESTED.len() + 2), "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("selected ")).count(), 8, "{out}");
    assert_eq!(out.lines().filter(|l| l.starts_with("walk: ")).count(), 2, "{out}");
    assert!(out.lines().last() == Some("ok"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn comparison_scenes_render_like_the_builtins_in_both_modes() {
    let dir = scratch("scenes");
    for c in COMPARISONS {
        for variant in ["llvm_ad_rgb", "llvm_ad_rgb/evaluated"] {
            let r = run_comparison(c, variant, 32, &dir).unwrap_or_else(|e| panic!("{} {variant}: {e}", c.id));
            let f = &r.figures;
            eprintln!("{} {variant}: {f:?}", c.id);
            f.check_identical(&format!("{} {variant}", c.id)).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_coat_renders_in_llvm_as_in_scalar() {
    let dir = scratch("coat");
    let scene = render::scene("compare_coating.xml");
    let r = |variant: &str, seed: u32, tag: &str| {
        let d = [
            ("distribution", "ggx".to_string()),
            ("alpha", "0.2".to_string()),
            ("seed", render::independent_seed(seed)),
            ("spp", "32".to_string()),
        ];
        render::render(&scene, variant, &d, &dir.join(format!("{tag}.exr")))
            .unwrap_or_else(|e| panic!("{variant}: {e}"))
    };
    let (s0, s1) = (r("scalar_rgb", 0, "s0"), r("scalar_rgb", 1, "s1"));
    let (l0, l1) = (r("llvm_ad_rgb", 0, "l0"), r("llvm_ad_rgb", 1, "l1"));
    let (e0, e1) = (r(&format!("llvm_ad_rgb{EVALUATED}"), 0, "e0"), r(&format!("llvm_ad_rgb{EVALUATED}"), 1, "e1"));
    // The variants draw different random numbers: seed-independent statistics.
    let f = Comparison::new(&l0, &l1, &s0, &s1);
    eprintln!("llvm vs scalar: {f:?}");
    assert!(f.passes(), "the coat in llvm_ad_rgb differs from scalar_rgb: {f:?}");
    // Symbolic and evaluated mode draw the same numbers: the same image.
    let g = Comparison::new(&e0, &e1, &l0, &l1);
    eprintln!("evaluated vs symbolic: {g:?}");
    assert!(g.passes_identical(), "evaluated and symbolic mode differ: {g:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A coat over Mitsuba's own roughconductor (a nested BSDF, replayed over
/// rounds of Dr.Jit's evaluation in the LLVM variants): as
/// `a_coat_renders_in_llvm_as_in_scalar`, llvm_ad_rgb against scalar_rgb and
/// llvm_ad_spectral against scalar_spectral (independent random numbers: the
/// seed-independent statistics), evaluated against symbolic mode (the same
/// numbers: same-seed error below 1 % of the noise).
#[test]
fn a_coat_over_a_nested_mitsuba_bsdf_renders_in_llvm_as_in_scalar() {
    let dir = scratch("coat-nested");
    let scene = render::scene("compare_coated_conductor.xml");
    let r = |variant: &str, seed: u32, tag: &str| {
        let d = [
            ("base", "roughconductor".to_string()),
            ("seed", render::independent_seed(seed)),
            ("spp", "32".to_string()),
        ];
        render::render(&scene, variant, &d, &dir.join(format!("{tag}.exr")))
            .unwrap_or_else(|e| panic!("{variant}: {e}"))
    };
    for (scalar, llvm) in [("scalar_rgb", "llvm_ad_rgb"), ("scalar_spectral", "llvm_ad_spectral")] {
        let (s0, s1) = (r(scalar, 0, "s0"), r(scalar, 1, "s1"));
        let (l0, l1) = (r(llvm, 0, "l0"), r(llvm, 1, "l1"));
        let evaluated = format!("{llvm}{EVALUATED}");
        let (e0, e1) = (r(&evaluated, 0, "e0"), r(&evaluated, 1, "e1"));
        let f = Comparison::new(&l0, &l1, &s0, &s1);
        eprintln!("{llvm} vs {scalar}: {f:?}");
        assert!(f.passes(), "the coat over roughconductor in {llvm} differs from {scalar}: {f:?}");
        let g = Comparison::new(&e0, &e1, &l0, &l1);
        eprintln!("{llvm} evaluated vs symbolic: {g:?}");
        g.check_identical(&format!("the coat over roughconductor in {llvm}, evaluated vs symbolic"))
            .unwrap_or_else(|e| panic!("{e}"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The built-in that a table entry equals, if any: `lambert` is `diffuse`;
/// `torrancesparrow` with Smith masking and conductor Fresnel is
/// `roughconductor` (same parameters).
fn twin(xml: &str) -> Option<String> {
    if xml.starts_with(r#"<bsdf type="lambert""#) {
        return Some(xml.replacen("lambert", "diffuse", 1));
    }
    let builtin_options = !xml.contains("vcavity") && !xml.contains("int_ior") && !xml.contains(r#"value="gaussian""#);
    if xml.starts_with(r#"<bsdf type="torrancesparrow""#) && builtin_options {
        return Some(xml.replacen("torrancesparrow", "roughconductor", 1));
    }
    None
}

/// The harness's table less the random walk (`mode="reference"`), whose pdf
/// is an estimate that costs a walk per point: Mitsuba's test integrates
/// 101 × 202 × 16 points (2.5 minutes per angle at ires 4); `lamina check`
/// covers it (tests/harness.rs).
fn chi2_cases() -> Vec<(String, Vec<f32>)> {
    let mut cases: Vec<(String, Vec<f32>)> = Vec::new();
    for (xml, angles) in PLUGIN_TABLE.iter().filter(|(xml, _)| !xml.contains(r#"value="reference""#)) {
        cases.push((xml.to_string(), angles.to_vec()));
        if let Some(t) = twin(xml) {
            cases.push((t, angles.to_vec()));
        }
    }
    cases
}

/// Negative controls (Python BSDFs of tests/llvm/chi2.py): Mitsuba's test
/// must reject them at every quadrature it is given.
const WRONG: [&str; 2] = [
    r#"<bsdf type="lamina_test_mismatched"><string name="kind" value="pdf_high"/></bsdf>"#,
    r#"<bsdf type="lamina_test_mismatched"><string name="kind" value="roughness"/></bsdf>"#,
];

#[test]
fn mitsubas_chi_square_passes_every_plugin_where_its_twin_passes() {
    let dir = scratch("chi2");
    let mut cases = chi2_cases();
    for w in WRONG {
        cases.push((w.to_string(), vec![30.0]));
    }
    let out = python("chi2.py", &serde_json::json!(cases), &dir);
    let results: Vec<serde_json::Value> =
        out.lines().filter(|l| l.starts_with('{')).map(|l| serde_json::from_str(l).unwrap()).collect();
    // The quadrature (ires) at which a case passed, None where every one
    // rejects it (Some(0): only delta lobes, nothing for the test to do).
    let verdicts = |xml: &str, angle: f64| -> Vec<(serde_json::Value, Option<u64>)> {
        let v: Vec<_> = results
            .iter()
            .filter(|r| r["xml"] == xml && (r["angle"].as_f64().unwrap() - angle).abs() < 1e-3)
            .map(|r| {
                if r["delta_only"].as_bool() == Some(true) {
                    return (r["component"].clone(), Some(0));
                }
                let tiers = r["tiers"].as_array().unwrap();
                let passed = tiers.iter().find(|t| t[1].as_bool().unwrap()).map(|t| t[0].as_u64().unwrap());
                (r["component"].clone(), passed)
            })
            .collect();
        assert!(!v.is_empty(), "no result for {xml} at {angle}:\n{out}");
        v
    };
    let mut failures = Vec::new();
    let mut summary = String::new();
    for (xml, angles) in PLUGIN_TABLE.iter().filter(|(xml, _)| !xml.contains(r#"value="reference""#)) {
        for &a in angles.iter() {
            let a = f64::from(a);
            for (component, passed) in verdicts(xml, a) {
                let theirs = twin(xml).map(|t| {
                    verdicts(&t, a).into_iter().find(|(c, _)| *c == component).map(|(_, p)| p).unwrap_or(None)
                });
                summary += &format!("{a:>4}° component {component}: ires {passed:?} (twin: {theirs:?}) {xml}\n");
                match (passed, theirs) {
                    (Some(_), _) => {}
                    (None, Some(None)) => {}
                    (None, Some(Some(t))) => {
                        failures.push(format!("{xml} at {a}°: rejected, its twin passes at ires {t}"))
                    }
                    (None, None) => failures.push(format!("{xml} at {a}°: rejected at every quadrature (no twin)")),
                }
            }
        }
    }
    eprintln!("{summary}");
    for w in WRONG {
        for (_, passed) in verdicts(w, 30.0) {
            assert!(passed.is_none(), "Mitsuba's test accepted a wrong BSDF ({w}) at ires {passed:?}");
        }
    }
    assert!(failures.is_empty(), "Mitsuba's chi-square test:\n{}", failures.join("\n"));
    let _ = std::fs::remove_dir_all(&dir);
}
