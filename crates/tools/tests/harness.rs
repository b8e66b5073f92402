//! The harness is itself tested: it passes Mitsuba's built-ins and every
//! lamina plugin over a parameter table, and it rejects deliberately broken
//! BSDFs (negative controls). A harness that passes a broken BSDF is a
//! failing test.

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material};
use lamina_tools::harness::{self, check, MaterialSubject, MitsubaSubject, Options, SampleRec, Status, Subject};
use lamina_tools::host::MitsubaBsdf;

fn material(json: &str) -> MaterialSubject {
    MaterialSubject(Material::from_json(json, ColorMode::Rgb).unwrap())
}

fn mitsuba(variant: &str, xml: &str) -> MitsubaSubject {
    MitsubaSubject(MitsubaBsdf::load(variant, xml).unwrap_or_else(|e| panic!("{xml}: {e}")))
}

fn opts(wi: &[f32]) -> Options {
    Options { wi_deg: wi.to_vec(), expect_reciprocal: true, ..Options::default() }
}

fn assert_passes(s: &dyn Subject, o: &Options, what: &str) {
    let r = check(s, o);
    assert!(r.passed(), "{what} failed the harness:\n{}", r.table());
}

fn failing_checks(s: &dyn Subject, o: &Options) -> Vec<String> {
    check(s, o).results.into_iter().filter(|r| r.status == Status::Fail).map(|r| r.check).collect()
}

#[test]
fn mitsuba_builtins_pass() {
    let grazing = [0.0, 30.0, 60.0, 85.0];
    // Beckmann below 70 degrees: see `beckmann_rational_g1_is_detected_at_grazing`.
    let moderate = [0.0, 30.0, 60.0];
    let cases: &[(&str, &[f32])] = &[
        (r#"<bsdf type="diffuse"/>"#, &grazing),
        (r#"<bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.3, 0.1"/></bsdf>"#, &grazing),
        (
            r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/></bsdf>"#,
            &grazing,
        ),
        (
            r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.6"/><string name="material" value="Au"/></bsdf>"#,
            &grazing,
        ),
        (
            r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.3"/></bsdf>"#,
            &grazing,
        ),
        (r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>"#, &moderate),
        (
            r#"<bsdf type="roughconductor"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.25"/></bsdf>"#,
            &moderate,
        ),
    ];
    for (xml, wi) in cases {
        for variant in ["scalar_rgb", "scalar_spectral"] {
            let s = mitsuba(variant, xml);
            let o = Options { expect_reciprocal: harness::expects_reciprocity(&s, xml), ..opts(wi) };
            assert_passes(&s, &o, &format!("{variant} {xml}"));
        }
    }
}

/// A finding, kept as a test: Mitsuba's Beckmann roughconductor samples the
/// exact Smith visible-normal distribution but its pdf() uses Walter et al.'s
/// rational G1, which is 0.2 % low at 85 degrees for alpha 0.2. With 1e6
/// samples the chi-square test sees the mismatch, and the pdf integrates to
/// 0.9744 while 0.9768 of the samples succeed. lamina's torrancesparrow equals roughconductor, so it
/// shares this; the harness reports it rather than hiding it.
#[test]
fn beckmann_rational_g1_is_detected_at_grazing() {
    let s = mitsuba("scalar_rgb", r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>"#);
    let failing = failing_checks(&s, &opts(&[85.0]));
    assert_eq!(failing, vec!["chi2 all, wi 85 deg".to_string(), "pdf integral, wi 85 deg".to_string()]);
}

/// The physically implausible models are reported as such, and only the
/// energy check fails (sampling, consistency and hygiene still pass):
/// classic Phong with k_s = 1 and n = 1 reflects 2π/3 ≈ 2.09 at normal
/// incidence (`phong.rs`, `albedo_curves`), and Dür's Ward normalisation
/// grows without bound at grazing incidence (1.33 at 85° for α = 0.5,
/// `ward.rs`). Coats use the exact Beckmann G1 (see `BeckmannExact`), so the
/// rational-G1 finding above does not reach them.
#[test]
fn energy_gain_of_empirical_models_is_detected() {
    for xml in [
        r#"<bsdf type="phong"><float name="exponent" value="1"/><float name="specular_reflectance" value="1"/><float name="diffuse_reflectance" value="0"/></bsdf>"#,
        r#"<bsdf type="ward"><float name="alpha" value="0.5"/><string name="normalization" value="duer"/><float name="specular_reflectance" value="1"/><float name="diffuse_reflectance" value="0"/></bsdf>"#,
    ] {
        let failing = failing_checks(&mitsuba("scalar_rgb", xml), &opts(&[0.0, 60.0]));
        assert_eq!(failing, vec!["energy: max directional albedo".to_string()], "{xml}");
    }
}

/// Entries of the plugin table judged at 4e6 samples per chi-square test
/// instead of 1e6. A rough coat over a smooth gold mirror (glossy in the
/// physical form) rejects at 85° with 1e6 samples and the fixed seeds
/// (p = 6.0e-4 against the Sidak threshold 8.4e-4, in both variants, whose
/// seeds coincide); six other seeds give p = 0.18 to 0.90 at that angle and
/// 4e6 samples at the same seeds p = 0.17 (`lamina check --seed N`,
/// `--samples 4000000`): a false rejection within the family-wise 1 % the
/// threshold allows, not a pdf error (which more samples would expose, not
/// hide).
const MORE_SAMPLES: &[&str] = &[
    r#"<bsdf type="roughcoating"><float name="alpha" value="0.3"/><bsdf type="smoothconductor"><string name="material" value="Au"/></bsdf></bsdf>"#,
];

/// Every lamina plugin passes over its parameter table, in both variants.
#[test]
fn lamina_plugins_pass() {
    for xml in MORE_SAMPLES {
        assert!(harness::PLUGIN_TABLE.iter().any(|(x, _)| x == xml), "not in the plugin table: {xml}");
    }
    for (xml, wi) in harness::PLUGIN_TABLE {
        for variant in ["scalar_rgb", "scalar_spectral"] {
            let s = mitsuba(variant, xml);
            let mut o = Options { expect_reciprocal: harness::expects_reciprocity(&s, xml), ..opts(wi) };
            if MORE_SAMPLES.contains(xml) {
                o.samples *= 4;
            }
            assert_passes(&s, &o, &format!("{variant} {xml}"));
        }
    }
}

/// The same checks on Rust models directly, without Mitsuba.
#[test]
fn rust_models_pass_directly() {
    assert_passes(
        &material(r#"{"type": "lambert", "reflectance": [0.3, 0.6, 0.9]}"#),
        &opts(&[0.0, 45.0, 85.0]),
        "lambert",
    );
    assert_passes(
        &material(r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha_u": 0.1, "alpha_v": 0.4}"#),
        &opts(&[0.0, 45.0, 85.0]),
        "torrancesparrow",
    );
}

/// Samples from one BSDF, evaluates another: a sampler whose pdf uses a
/// slightly different roughness.
struct Mismatched {
    sampler: MaterialSubject,
    evaluator: MaterialSubject,
}

impl Subject for Mismatched {
    fn describe(&self) -> String {
        "negative control: sample alpha 0.20, pdf alpha 0.22".into()
    }
    fn channels(&self) -> usize {
        3
    }
    fn flags(&self) -> u32 {
        self.evaluator.flags()
    }
    fn component_flags(&self) -> Vec<u32> {
        self.evaluator.component_flags()
    }
    fn eval(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<Vec4, String> {
        self.evaluator.eval(c, wi, wo)
    }
    fn pdf(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<f32, String> {
        self.evaluator.pdf(c, wi, wo)
    }
    fn eval_pdf(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<(Vec4, f32), String> {
        self.evaluator.eval_pdf(c, wi, wo)
    }
    fn sample(&self, c: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Result<Option<SampleRec>, String> {
        // Report the evaluator's pdf and weight, so only the distribution of
        // directions is wrong.
        Ok(self.sampler.sample(c, wi, u1, u2)?.map(|mut r| {
            let (e, p) = self.evaluator.eval_pdf(c, wi, r.wo).unwrap();
            r.pdf = p;
            r.weight = if p > 0.0 { e / p } else { Vec4::ZERO };
            r
        }))
    }
}

/// Wraps a correct BSDF and breaks one thing.
struct Broken {
    inner: MaterialSubject,
    /// Weight without the cosine: f / pdf instead of f cos / pdf.
    drop_cosine: bool,
    /// pdf() and the sampled pdf scaled by this factor.
    pdf_scale: f32,
}

impl Subject for Broken {
    fn describe(&self) -> String {
        format!("negative control: drop_cosine {} pdf_scale {}", self.drop_cosine, self.pdf_scale)
    }
    fn channels(&self) -> usize {
        3
    }
    fn flags(&self) -> u32 {
        self.inner.flags()
    }
    fn component_flags(&self) -> Vec<u32> {
        self.inner.component_flags()
    }
    fn eval(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<Vec4, String> {
        self.inner.eval(c, wi, wo)
    }
    fn pdf(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<f32, String> {
        Ok(self.inner.pdf(c, wi, wo)? * self.pdf_scale)
    }
    fn eval_pdf(&self, c: &Context, wi: Vec3, wo: Vec3) -> Result<(Vec4, f32), String> {
        let (e, p) = self.inner.eval_pdf(c, wi, wo)?;
        Ok((e, p * self.pdf_scale))
    }
    fn sample(&self, c: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Result<Option<SampleRec>, String> {
        Ok(self.inner.sample(c, wi, u1, u2)?.map(|mut r| {
            r.pdf *= self.pdf_scale;
            r.weight /= self.pdf_scale;
            if self.drop_cosine {
                r.weight /= r.wo.z.max(1e-4);
            }
            r
        }))
    }
}

const GGX: &str = r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2}"#;

#[test]
fn rejects_pdf_with_a_different_roughness() {
    let s = Mismatched {
        sampler: material(GGX),
        evaluator: material(r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.22}"#),
    };
    let failing = failing_checks(&s, &opts(&[0.0, 45.0]));
    assert!(failing.iter().any(|c| c.starts_with("chi2")), "roughness mismatch not detected: {failing:?}");
}

#[test]
fn rejects_weight_without_cosine() {
    // Albedo 0.8: without the cosine the estimated albedo is 0.8 E[1/cos] = 1.6.
    let s = Broken { inner: material(r#"{"type": "lambert", "reflectance": 0.8}"#), drop_cosine: true, pdf_scale: 1.0 };
    let failing = failing_checks(&s, &opts(&[0.0, 45.0]));
    assert!(failing.iter().any(|c| c.starts_with("sample/eval/pdf")), "missing cosine not detected: {failing:?}");
    assert!(failing.iter().any(|c| c.starts_with("energy")), "albedo > 1 not detected: {failing:?}");
}

#[test]
fn rejects_pdf_off_by_a_constant() {
    let s = Broken { inner: material(GGX), drop_cosine: false, pdf_scale: 1.03 };
    let failing = failing_checks(&s, &opts(&[0.0, 45.0]));
    assert!(failing.iter().any(|c| c.starts_with("pdf integral")), "pdf > 1 not detected: {failing:?}");
    assert!(failing.iter().any(|c| c.starts_with("chi2")), "chi2 missed a 3 % pdf error: {failing:?}");
}

#[test]
fn chi2_statistic_pools_small_cells() {
    // Cells with expected < 5 (the last two and the empty failed-sample
    // cell) are pooled: observed 3, expected 4. The pool's expectation is
    // still below 5, but it holds samples, so it stays in as one term:
    // (12-10)^2/10 + (8-10)^2/10 + (3-4)^2/4, with 3 terms and 2 dof.
    let (stat, dof) = harness::chi2_statistic(&[12.0, 8.0, 1.0, 2.0], &[10.0, 10.0, 2.0, 2.0], 0.0, 0.0);
    assert!((stat - 0.8 - 1.0 / 4.0).abs() < 1e-12, "{stat}");
    assert_eq!(dof, 2);
    // The survival function: P(X >= 2 dof mean) for 2 dof is exp(-1).
    assert!((harness::chi2_survival(2.0, 2) - (-1.0f64).exp()).abs() < 1e-12);
}

#[test]
fn cli_exit_codes() {
    let bin = env!("CARGO_BIN_EXE_lamina");
    let run = |args: &[&str]| {
        std::process::Command::new(bin)
            .args(args)
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
            .output()
            .unwrap()
    };
    let ok = run(&["check", r#"<bsdf type="diffuse"/>"#, "--samples", "1000000", "--wi", "0,45"]);
    assert_eq!(ok.status.code(), Some(0), "{}", String::from_utf8_lossy(&ok.stdout));
    let table = String::from_utf8_lossy(&ok.stdout);
    assert!(table.contains("chi2 all, wi 45 deg") && table.contains("PASS"), "{table}");
    for bad in [
        vec!["check", r#"<bsdf type="nonexistent_plugin"/>"#],
        vec!["check", "<bsdf type="],
        vec!["check", r#"<texture type="checkerboard"/>"#],
        vec!["check", "/no/such/file.xml"],
        vec!["check", r#"<bsdf type="diffuse"/>"#, "--wi", "NaN"],
        // Variants the host does not load (CUDA, mono): the reason names the supported ones.
        vec!["check", r#"<bsdf type="diffuse"/>"#, "--variant", "cuda_ad_rgb"],
        vec!["check", r#"<bsdf type="diffuse"/>"#, "--variant", "llvm_ad_mono"],
        vec!["check", r#"<bsdf type="diffuse"/>"#, "--samples", "lots"],
    ] {
        let o = run(&bad);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{bad:?}: {}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!o.stderr.is_empty(), "{bad:?} gave no reason");
        if bad.contains(&"--variant") {
            let e = String::from_utf8_lossy(&o.stderr);
            assert!(e.contains("scalar_rgb, scalar_spectral, llvm_ad_rgb, llvm_ad_spectral"), "{bad:?}: {e}");
        }
    }
    // A failing check: exit 1, JSON written.
    let json = std::env::temp_dir().join(format!("lamina-check-{}.json", std::process::id()));
    let fail = run(&[
        "check",
        r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>"#,
        "--wi",
        "85",
        "--json",
        json.to_str().unwrap(),
        "--images",
        std::env::temp_dir().to_str().unwrap(),
    ]);
    assert_eq!(fail.status.code(), Some(1), "{}", String::from_utf8_lossy(&fail.stdout));
    let report: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(report["passed"], false);
    assert!(String::from_utf8_lossy(&fail.stdout).contains("_histogram.png"));
    let _ = std::fs::remove_file(json);
}

/// Renderer-level checks pass for rough BSDFs of Mitsuba's and ours.
#[test]
fn render_checks_pass() {
    let dir = std::env::temp_dir().join(format!("lamina-render-checks-{}", std::process::id()));
    for xml in [
        r#"<bsdf type="diffuse"/>"#,
        r#"<bsdf type="lambert"><rgb name="reflectance" value="0.9, 0.5, 0.2"/></bsdf>"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Au"/></bsdf>"#,
    ] {
        for r in harness::render_checks(xml, "scalar_rgb", false, &dir) {
            assert_eq!(r.status, Status::Pass, "{xml}: {} {} ({})", r.check, r.measured, r.criterion);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- Mitsuba's LLVM variants (the host's batched queries, docs/harness.md).

fn cli(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_lamina"));
    cmd.args(args).current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

const COAT_OVER_LAMBERT: &str = r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.1"/><rgb name="sigma_a" value="0.1, 0.4, 0.8"/><bsdf type="lambert"/></bsdf>"#;

/// `lamina check --variant llvm_ad_rgb`, renders included (they run in the
/// same variant), passes Mitsuba's `diffuse`, a lamina `torrancesparrow` (GGX
/// 0.3) and a lamina coat (GGX 0.5) over `lambert`. 2e5 samples at 0 and 60
/// degrees keep it short (about 15 s each, most of it the 36 renders); the
/// criteria are the harness's own (p >= Sidak-corrected 0.01, and so on).
/// The coat is GGX 0.5 because at 0.1 the render check `emitter vs BSDF
/// sampling` fails in llvm_ad_rgb for Mitsuba's own `roughplastic` (GGX 0.1)
/// exactly as for the coat: one 8 x 8 block at the sphere's silhouette whose
/// emitter-sampling estimate is 3 % low (z 9.4 and 9.1; z 2.8 in scalar_rgb;
/// docs/harness.md). That block gives z 5.2 of the allowed 6 at GGX 0.3 and
/// 3.2 at GGX 0.5.
#[test]
fn llvm_check_passes_builtin_and_lamina_bsdfs() {
    for xml in [
        r#"<bsdf type="diffuse"/>"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/></bsdf>"#,
        r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.5"/><rgb name="sigma_a" value="0.1, 0.4, 0.8"/><bsdf type="lambert"/></bsdf>"#,
    ] {
        let o = cli(&["check", xml, "--variant", "llvm_ad_rgb", "--samples", "200000", "--wi", "0,60"], &[]);
        let table = String::from_utf8_lossy(&o.stdout);
        assert_eq!(o.status.code(), Some(0), "{xml}:\n{table}{}", String::from_utf8_lossy(&o.stderr));
        for check in ["chi2 all, wi 60 deg", "energy: max directional albedo", "render: white furnace"] {
            assert!(
                table.lines().any(|l| l.starts_with(check) && l.ends_with("PASS")),
                "{xml}: no {check} PASS:\n{table}"
            );
        }
        assert!(table.contains("(llvm_ad_rgb)") && table.contains("llvm_ad_rgb: "), "{table}");
    }
}

/// Known-wrong BSDFs fail in llvm_ad_rgb exactly as in scalar_rgb (the
/// negative controls of `beckmann_rational_g1_is_detected_at_grazing` and
/// `energy_gain_of_empirical_models_is_detected`, same samples and angles):
/// Beckmann `roughconductor`'s rational-G1 pdf at 85 degrees (chi-square and
/// pdf integral), and the energy gain of classic Phong (lamina's plugin).
#[test]
fn llvm_check_rejects_what_scalar_rejects() {
    let beckmann = mitsuba("llvm_ad_rgb", r#"<bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf>"#);
    assert_eq!(
        failing_checks(&beckmann, &opts(&[85.0])),
        vec!["chi2 all, wi 85 deg".to_string(), "pdf integral, wi 85 deg".to_string()]
    );
    let phong = r#"<bsdf type="phong"><float name="exponent" value="1"/><float name="specular_reflectance" value="1"/><float name="diffuse_reflectance" value="0"/></bsdf>"#;
    assert_eq!(
        failing_checks(&mitsuba("llvm_ad_rgb", phong), &opts(&[0.0, 60.0])),
        vec!["energy: max directional albedo".to_string()]
    );
}

/// The LLVM variants' figures agree with the scalar ones' on the same BSDF:
/// the harness draws the same random numbers in both, so a figure differs
/// only by the rounding of the two builds of the BSDF. A lamina coat over
/// Lambert (the same Rust code behind both variants' plugins; measured: equal
/// to the last bit) in RGB and in spectral, and Mitsuba's `roughconductor`
/// (GGX 0.3, Au; its LLVM kernel and its scalar C++ round differently:
/// measured 8e-8 relative in albedo and pdf integral, 3e-5 in the chi-square
/// statistic). Tolerances: directional albedo per angle and
/// channel and the pdf's integral 1e-5 relative (means of 1e5 and 2e5 terms
/// each within 1e-6); the chi-square statistic 1 % (a sample that rounds
/// across a cell border moves one count of ~2e5); both runs pass.
#[test]
fn llvm_figures_agree_with_scalar() {
    let conductor = r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Au"/></bsdf>"#;
    let cases: &[(&str, &str, &str, &[f32])] = &[
        (COAT_OVER_LAMBERT, "scalar_rgb", "llvm_ad_rgb", &[0.0, 60.0]),
        (COAT_OVER_LAMBERT, "scalar_spectral", "llvm_ad_spectral", &[60.0]),
        (conductor, "scalar_rgb", "llvm_ad_rgb", &[0.0, 60.0]),
    ];
    for &(xml, scalar, llvm, wi) in cases {
        let o = Options { samples: 200_000, ..opts(wi) };
        let t = std::time::Instant::now();
        let a = check(&mitsuba(scalar, xml), &o);
        let ta = t.elapsed();
        let b = check(&mitsuba(llvm, xml), &o);
        eprintln!("{scalar} {:.1} s, {llvm} {:.1} s: {xml}", ta.as_secs_f64(), (t.elapsed() - ta).as_secs_f64());
        assert!(a.passed() && b.passed(), "{}\n{}", a.table(), b.table());
        let rel = |x: f64, y: f64| (x - y).abs() / x.abs().max(1e-6);
        let mut worst = 0f64;
        assert_eq!(a.albedo_curve.len(), b.albedo_curve.len());
        for ((t, x, _), (_, y, _)) in a.albedo_curve.iter().zip(&b.albedo_curve) {
            assert_eq!(x.len(), y.len());
            for (x, y) in x.iter().zip(y) {
                assert!(rel(*x, *y) <= 1e-5, "{llvm} albedo at {t} deg: {y} vs {scalar} {x}");
                worst = worst.max(rel(*x, *y));
            }
        }
        let value = |r: &harness::Report, check: &str, key: &str| {
            let c = r.results.iter().find(|c| c.check == check).unwrap_or_else(|| panic!("no {check}"));
            c.values.iter().find(|(k, _)| k == key).unwrap_or_else(|| panic!("no {key} in {check}")).1
        };
        let mut chi2 = 0f64;
        for deg in wi {
            let (check, key) = (format!("pdf integral, wi {deg} deg"), "pdf_integral");
            let (x, y) = (value(&a, &check, key), value(&b, &check, key));
            assert!(rel(x, y) <= 1e-5, "{llvm} pdf integral at {deg}: {y} vs {x}");
            worst = worst.max(rel(x, y));
            let check = format!("chi2 all, wi {deg} deg");
            let (x, y) = (value(&a, &check, "statistic"), value(&b, &check, "statistic"));
            assert!(rel(x, y) <= 1e-2, "{llvm} chi-square statistic at {deg}: {y} vs {x}");
            chi2 = chi2.max(rel(x, y));
        }
        eprintln!("{llvm}: albedo and pdf integral within {worst:.1e} of {scalar}, chi-square statistic {chi2:.1e}");
    }
}

/// Without a usable libLLVM the LLVM variants are a clear error (exit 2)
/// naming DRJIT_LIBLLVM_PATH, not a crash.
#[test]
fn llvm_without_libllvm_is_a_clear_error() {
    let o = cli(
        &["check", r#"<bsdf type="diffuse"/>"#, "--variant", "llvm_ad_rgb"],
        &[("DRJIT_LIBLLVM_PATH", "/no/such/libLLVM.so")],
    );
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("DRJIT_LIBLLVM_PATH"), "{e}");
}
