//! `lamina bench` on a very reduced ladder: what can be asserted honestly
//! about accuracy (never about timings, which depend on the machine).

use lamina_core::material::{ColorMode, Material};
use lamina_tools::bench::{self, ladder, ladder_table, pareto_front, write_plot, Options, Rung, STACKS};
use std::time::Duration;

fn reduced() -> Options {
    Options {
        rungs: vec![4, 256],
        n_ref: 1024,
        n_theta: 4,
        n_phi: 6,
        albedo_samples: 32,
        time_per_measurement: Duration::from_millis(1),
        rounds: 1,
    }
}

/// The plastic-like stack: the random walk's error falls with N (RMS
/// ∝ N^(−1/2): a factor 8 from N = 4 to 256, asserted ≥ 4 with the reference's
/// own noise at N = 1024 included), and the physical closed form (the
/// default) is closer to the reference than the lossless and the published
/// ones, in f·cos and in albedo. The table names every rung and the plot is
/// written.
#[test]
fn reduced_ladder_plastic() {
    let plastic = STACKS.iter().find(|s| s.id == "plastic").unwrap();
    let l = ladder(plastic, &reduced());
    let rms = |r: Rung| l.rung(r).unwrap().rms;
    let albedo = |r: Rung| l.rung(r).unwrap().albedo_error.abs();
    assert!(
        rms(Rung::Reference(256)) * 4.0 < rms(Rung::Reference(4)),
        "walk N=256 {} vs N=4 {}",
        rms(Rung::Reference(256)),
        rms(Rung::Reference(4))
    );
    for worse in [Rung::Lossless, Rung::Published] {
        assert!(rms(Rung::Physical) < rms(worse), "physical {} vs {worse:?} {}", rms(Rung::Physical), rms(worse));
        assert!(
            albedo(Rung::Physical) < albedo(worse),
            "physical {} vs {worse:?} {}",
            albedo(Rung::Physical),
            albedo(worse)
        );
    }
    // The reference (4 × the walks of the best rung) is less noisy than the
    // rungs it judges: expected ratio sqrt(1/1024) / sqrt(1/256 + 1/1024) = 0.45.
    assert!(
        l.ref_noise_rms < rms(Rung::Reference(256)),
        "reference noise {} vs walk N=256 {}",
        l.ref_noise_rms,
        rms(Rung::Reference(256))
    );
    for r in &l.rungs {
        assert!(r.rms.is_finite() && r.ns_eval > 0.0 && r.ns_sample > 0.0 && r.bytes > 0, "{r:?}");
    }

    let table = ladder_table(std::slice::from_ref(&l));
    for label in ["published", "lossless", "physical", "walk N=4", "walk N=256"] {
        assert!(table.contains(label), "{table}");
    }
    let dir = std::env::temp_dir().join(format!("lamina-bench-test-{}", std::process::id()));
    let plot = dir.join("bench.svg");
    write_plot(std::slice::from_ref(&l), &plot).unwrap();
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.len() > 1000 && svg.contains("<svg"), "{} bytes", svg.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Pareto front keeps exactly the rungs no other rung beats in both
/// time and error.
#[test]
fn pareto_front_of_a_ladder() {
    // (time, error): a slow accurate point, a fast inaccurate one, one
    // dominated by the first, one in between.
    let pts = [(100.0, 0.1), (10.0, 0.5), (200.0, 0.2), (50.0, 0.3)];
    assert_eq!(pareto_front(&pts), vec![1, 3, 0]);
}

/// A coat's memory includes its interface tables; independent walk seeds
/// give different estimates of the same value.
#[test]
fn memory_and_walk_seeds() {
    let lambert = Material::from_json(r#"{"type": "lambert"}"#, ColorMode::Rgb).unwrap();
    let coat = Material::from_json(r#"{"type": "roughcoating", "base": {"type": "lambert"}}"#, ColorMode::Rgb).unwrap();
    let table_bytes = std::mem::size_of::<lamina_core::models::coating::Tables>();
    assert!(bench::material_bytes(&coat) >= bench::material_bytes(&lambert) + table_bytes);

    let walk = r#"{"type": "roughcoating", "mode": "reference", "nsamples": 4, "base": {"type": "lambert"}}"#;
    let a = Material::from_json(walk, ColorMode::Rgb).unwrap();
    let b = a.clone().with_walk_seed(1);
    let (wi, wo) = (glam::Vec3::new(0.6, 0.0, 0.8), glam::Vec3::new(-0.3, 0.2, 0.932_737_9));
    let q = lamina_core::material::Query::RGB;
    let ctx = lamina_core::bsdf::Context::default();
    assert_eq!(a.eval(&ctx, &q, wi, wo), a.eval(&ctx, &q, wi, wo), "deterministic per seed");
    assert_ne!(a.eval(&ctx, &q, wi, wo), b.eval(&ctx, &q, wi, wo), "independent seeds");
}

// ---------------------------------------------------------------------------
// The instruction-count part (callgrind): its parsing, its scenes, and the
// path where valgrind is missing. None of these runs valgrind.

use lamina_tools::bench::callgrind;
use lamina_tools::bench::{InstructionOptions, Parts};

/// A callgrind profile in the form callgrind 3.19 writes (name and file
/// compression, relative and repeated positions, an inlined-file switch, a
/// change of object, a trailing event column left out, a recursive call
/// written as `'2` under the default --separate-recs), small enough to sum
/// by hand: main (self 10) calls render_block twice (inclusive 700) and
/// load_scene once (200); render_block's own lines are 50 + 25 + 5, it calls
/// the path tracer (600) and itself once more (render_block'2, self 20).
const PROFILE: &str = "# callgrind format
version: 1
creator: callgrind-3.19.0
pid: 4242
cmd:  ./mitsuba -m scalar_rgb -t 1 scene.xml
part: 1

desc: I1 cache: 
desc: Timerange: Basic block 0 - 1234
desc: Trigger: Program termination

positions: line
events: Ir Dr
summary: 910 333


ob=(1) /wheel/mitsuba
fl=(1) ???
fn=(1) main
0 10 3
cob=(2) /wheel/libmitsuba.so
cfi=(1)
cfn=(2) mitsuba::SamplingIntegrator<float, mitsuba::Color<float, 3ul> >::render_block(mitsuba::Scene<float, mitsuba::Color<float, 3ul> > const*, unsigned int) const
calls=2 0 
0 700 300
cfn=(3) mitsuba::xml::load_file(std::string const&)
calls=1 0 
0 200 20

ob=(2)
fl=(1)
fn=(2)
0 50 1
+1 25
fi=(2) /usr/include/c++/12/bits/stl_vector.h
* 5 2
fe=(1)
cob=(3) /wheel/plugins/path.so
cfl=(1)
cfn=(4) mitsuba::PathIntegrator<float, mitsuba::Color<float, 3ul> >::sample(int) const
calls=100 0 
-1 600 290
cfn=(5) mitsuba::SamplingIntegrator<float, mitsuba::Color<float, 3ul> >::render_block(mitsuba::Scene<float, mitsuba::Color<float, 3ul> > const*, unsigned int) const'2
calls=1 0 
0 20 7

fn=(5)
0 20 7

fn=(3)
0 200 20

ob=(3)
fn=(4)
0 600 290

totals: 910 333
";

fn render_block(name: &str) -> bool {
    bench::is_render_loop(name)
}

/// The inclusive count of render_block is its own lines plus its calls,
/// its call to itself counted once: 80 + 600 + 20 = 700, what main's call
/// line says; two calls from outside; the whole profile 910. The second
/// event column is read where asked for.
#[test]
fn callgrind_inclusive_count_of_the_render_loop() {
    let p = callgrind::inclusive(PROFILE, Some("Ir"), &render_block).unwrap();
    assert_eq!(p.event, "Ir");
    assert_eq!(p.inclusive, 700, "{p:?}");
    assert_eq!(p.calls, 2, "{p:?}");
    assert_eq!(p.total, 910, "{p:?}");
    assert_eq!(p.functions.len(), 2, "render_block and its recursion: {p:?}");
    assert!(p.functions[1].ends_with("'2"), "{p:?}");
    // Its own lines: 50 + 25 + 5 and its recursion's 20.
    assert_eq!(p.own, 100, "{p:?}");
    // The first event by default; the Dr column, trailing zeros left out (+1 25).
    assert_eq!(callgrind::inclusive(PROFILE, None, &render_block).unwrap().inclusive, 700);
    let dr = callgrind::inclusive(PROFILE, Some("Dr"), &render_block).unwrap();
    assert_eq!((dr.inclusive, dr.total), (1 + 2 + 290 + 7, 333), "{dr:?}");
    // A leaf and a caller: the path tracer is its own 600; main is everything.
    let sample = callgrind::inclusive(PROFILE, None, &|n: &str| n.contains("PathIntegrator")).unwrap();
    assert_eq!((sample.inclusive, sample.calls), (600, 100));
    assert_eq!(callgrind::inclusive(PROFILE, None, &|n: &str| n == "main").unwrap().inclusive, 910);
    // What is not there is an error, not a zero.
    assert!(callgrind::inclusive(PROFILE, None, &|n: &str| n.contains("render_film")).is_err());
    assert!(callgrind::inclusive(PROFILE, Some("Bc"), &render_block).is_err());
    assert!(callgrind::inclusive("Rendering finished.\n", None, &render_block).is_err());
}

/// A render's BSDF calls, by hand: the base class's eval_pdf_sample (own
/// lines 200 over 4 calls) calls roughplastic's sample (4 calls, 400, of
/// which its eval 100) and eval_pdf (4 calls, 300); lamina's adapter
/// implements eval_pdf_sample (3 calls, 3000).
const CALLS_PROFILE: &str = "events: Ir
fn=(1) mitsuba::SamplingIntegrator<float, mitsuba::Color<float, 3ul> >::render_block(int) const
0 5
cfn=(2) mitsuba::BSDF<float, mitsuba::Color<float, 3ul> >::eval_pdf_sample(mitsuba::BSDFContext const&) const
calls=4 0
0 900
cfn=(3) mitsuba::LaminaBSDF<float, mitsuba::Color<float, 3ul> >::eval_pdf_sample(mitsuba::BSDFContext const&) const
calls=3 0
0 3000

fn=(2)
0 200
cfn=(4) mitsuba::RoughPlastic<float, mitsuba::Color<float, 3ul> >::sample(mitsuba::BSDFContext const&) const
calls=4 0
0 400
cfn=(5) mitsuba::RoughPlastic<float, mitsuba::Color<float, 3ul> >::eval_pdf(mitsuba::BSDFContext const&) const
calls=4 0
0 300

fn=(4)
0 300
cfn=(6) mitsuba::RoughPlastic<float, mitsuba::Color<float, 3ul> >::eval(mitsuba::BSDFContext const&) const
calls=4 0
0 100

fn=(6)
0 100
fn=(5)
0 300
fn=(3)
0 3000
";

/// Instructions per BSDF call and per path vertex from a profile: a method
/// is told from one whose name it begins (eval from eval_pdf), lamina's
/// adapter from Mitsuba's base class, and a built-in's vertex is the base
/// class's own lines per call plus its sample and eval_pdf.
#[test]
fn callgrind_bsdf_calls_per_vertex() {
    let rp = bench::bsdf_calls(CALLS_PROFILE, "RoughPlastic");
    let get = |class: &str, m: &str| rp.iter().find(|c| c.class == class && c.method == m).cloned();
    let sample = get("RoughPlastic", "sample").unwrap();
    assert_eq!((sample.calls, sample.ir, sample.own), (4, 400, 300), "{rp:?}");
    assert_eq!(get("RoughPlastic", "eval").unwrap().per_call(), 25.0);
    assert_eq!(get("RoughPlastic", "eval_pdf").unwrap().per_call(), 75.0);
    assert!(get("RoughPlastic", "pdf").is_none() && get("RoughPlastic", "eval_pdf_sample").is_none(), "{rp:?}");
    let base = get("BSDF", "eval_pdf_sample").unwrap();
    assert_eq!((base.calls, base.ir, base.own_per_call()), (4, 900, 50.0), "{rp:?}");
    let (v, parts) = bench::per_vertex(&rp, "RoughPlastic").unwrap();
    assert_eq!((v, parts.len()), (50.0 + 100.0 + 75.0, 3), "{parts:?}");
    let lamina = bench::bsdf_calls(CALLS_PROFILE, "LaminaBSDF");
    assert_eq!(bench::per_vertex(&lamina, "LaminaBSDF"), Some((1000.0, vec![])), "{lamina:?}");
    assert!(bench::bsdf_calls(CALLS_PROFILE, "RoughConductor").iter().all(|c| c.class == "BSDF"));
    assert!(bench::per_vertex(&[], "LaminaBSDF").is_none());
    assert_eq!(bench::bsdf_class(&bench::PLASTIC_MI), "RoughPlastic");
    assert_eq!(bench::bsdf_class(&bench::TS), "LaminaBSDF");
}

/// Where valgrind is missing, the part prints why and how to install it,
/// and the bench run goes on (no error).
#[test]
fn missing_valgrind_gives_the_message() {
    let missing = std::path::PathBuf::from("/nonexistent/lamina-test/valgrind");
    let e = callgrind::valgrind_version(&missing).unwrap_err();
    assert!(e.contains("valgrind not found") && e.contains("apt-get install valgrind"), "{e}");
    let o = InstructionOptions { valgrind: missing, progress: false, ..InstructionOptions::default() };
    let (text, counts) = bench::instructions_part(&o).expect("a missing valgrind is not an error");
    assert!(counts.is_none());
    assert!(text.contains("instruction counts skipped") && text.contains("scripts/install-valgrind.sh"), "{text}");
    let parts = Parts { ladder: false, effects: false, mitsuba: false, slab: false, instructions: true, llvm: false };
    let dir = std::env::temp_dir().join(format!("lamina-bench-novalgrind-{}", std::process::id()));
    let out = bench::run(&[], &reduced(), &dir.join("bench.svg"), parts, &bench::MitsubaOptions::default(), &o)
        .expect("the bench runs on without valgrind");
    assert!(out.contains("valgrind not found"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The counted scenes are the bench scenes with the material on the sphere
/// only (a diffuse floor), path depth 6, int_ior 1.49 for the coat and
/// roughplastic, PFM output.
#[test]
fn instruction_scenes() {
    let o = InstructionOptions::default();
    for c in [bench::COAT_LOCAL, bench::PLASTIC_MI, bench::TS] {
        let s = bench::instruction_scene(&c, &o).unwrap();
        assert!(s.contains(r#"<integer name="max_depth" value="6"/>"#), "{s}");
        assert_eq!(s.matches(r#"<ref id="material"/>"#).count(), 1, "{s}");
        assert_eq!(s.matches(r#"<bsdf type="diffuse">"#).count(), 1, "{s}");
        assert!(s.contains(r#"<string name="file_format" value="pfm"/>"#), "{s}");
        let has_ior = c.scene != "bench_conductor.xml";
        assert_eq!(s.contains(r#"<float name="int_ior" value="1.49"/>"#), has_ior, "{s}");
        assert!(!s.contains(r#"value="1.5""#), "{s}");
    }
}

/// The layer-count part: its stacks have the coats they claim (each coat's
/// own lobe and the base's: none is index-matched away), the table runs on
/// a real timing and judges its targets by the rows it is given (two coats
/// ≤ 2× one; the cost per coat from 5 to 8 coats ≤ 1.5× that from 2 to 5).
#[test]
fn layer_count_stacks_and_verdicts() {
    for n in 1..=bench::MAX_LAYERS {
        let m = Material::from_json(&bench::layered_json(n), ColorMode::Rgb).unwrap();
        assert_eq!(m.components().len(), n + 1, "{n} coats");
    }
    let rows = bench::layer_costs(&reduced());
    assert_eq!(rows.len(), bench::MAX_LAYERS + 1);
    assert!(rows.iter().all(|r| r.1 > 0.0 && r.2 > 0.0), "{rows:?}");
    let linear: Vec<(usize, f64, f64)> = [(1, 100.0, 100.0), (1, 50.0, 80.0), (2, 95.0, 150.0)]
        .into_iter()
        .chain((3..=8).map(|n| (n, 95.0 + 40.0 * (n - 2) as f64, 150.0 + 60.0 * (n - 2) as f64)))
        .collect();
    let t = bench::layer_table(&linear);
    assert!(t.contains("two coats / one: eval 1.90 (met), sample 1.88 (met)"), "{t}");
    assert!(t.contains("eval +40.0 ns per coat from 2 to 5 coats, +40.0 from 5 to 8 (1.00×, met)"), "{t}");
    let mut quadratic = linear.clone();
    quadratic[2] = (2, 120.0, 200.0);
    for (i, r) in quadratic.iter_mut().enumerate().skip(3) {
        r.1 = 120.0 + 10.0 * (i * i) as f64;
    }
    let t = bench::layer_table(&quadratic);
    assert!(t.contains("two coats / one: eval 2.40 (not met), sample 2.50 (not met)"), "{t}");
    assert!(t.contains("eval +83.3 ns per coat from 2 to 5 coats, +130.0 from 5 to 8 (1.56×, not met)"), "{t}");
}

/// A render that logged invalid samples under valgrind is marked in the
/// instruction table and gets no instruction verdict (its count includes
/// Mitsuba's logging): Mitsuba's roughplastic with Beckmann in scalar_rgb
/// did so under valgrind on an AMD EPYC (372 M instructions against about
/// 164 M) and not natively.
#[test]
fn invalid_samples_under_valgrind_make_a_pair_not_comparable() {
    let log = "INFO  Starting render job\nWARN  [ImageBlock] Invalid sample value: [nan, nan, nan, 1]\n\
               WARN  [ImageBlock] Invalid sample value: [nan, nan, nan, 1]\nINFO  Rendering finished.\n";
    assert_eq!(bench::invalid_samples(log), 2);
    assert_eq!(bench::invalid_samples("INFO  Rendering finished.\n"), 0);
    let (a, b, _) = bench::INSTRUCTION_PAIRS[0];
    let pair = |b_invalid| bench::InstructionCount {
        a,
        b,
        variant: "scalar_rgb",
        distribution: "ggx",
        alpha: 0.2,
        a_ir: 160_000_000,
        b_ir: 372_000_000,
        a_calls: vec![],
        b_calls: vec![],
        a_invalid: 0,
        b_invalid,
    };
    let o = InstructionOptions::default();
    let bad = [pair(2304)];
    let table = bench::instructions_table(&bad, &o, "valgrind-test");
    assert!(table.contains("B: 2304 invalid samples logged under valgrind, not comparable"), "{table}");
    let goals = bench::speed_goals(None, Some(&bad));
    assert!(goals.contains("no verdict") && !goals.contains(": met"), "{goals}");
    let clean = [pair(0)];
    assert!(!bench::instructions_table(&clean, &o, "valgrind-test").contains("not comparable"));
    assert!(bench::speed_goals(None, Some(&clean)).contains("(no more instructions: met)"));
}

/// Error × instructions: the coat's MSE ÷ roughplastic's at each α and view
/// times the instruction ratio of the pair at the same GGX α (scalar_rgb);
/// rows without a comparable count are left out, and no count at all gives
/// no table.
#[test]
fn error_times_instructions_multiplies_the_two_ratios() {
    let (local, plastic, _) = bench::INSTRUCTION_PAIRS[0];
    let eff = |config, alpha, view, mse| bench::Efficiency {
        config,
        alpha,
        view,
        mse,
        mse_se: 0.0,
        seconds: 1.0,
        ref_mean: 0.3,
    };
    let es = [
        eff(local, 0.2, "normal", 1.2e-3),
        eff(plastic, 0.2, "normal", 1.0e-3),
        eff(local, 0.5, "normal", 0.9e-3),
        eff(plastic, 0.5, "normal", 1.0e-3),
    ];
    let count = |alpha, a_ir, b_invalid| bench::InstructionCount {
        a: local,
        b: plastic,
        variant: "scalar_rgb",
        distribution: "ggx",
        alpha,
        a_ir,
        b_ir: 100_000_000,
        a_calls: vec![],
        b_calls: vec![],
        a_invalid: 0,
        b_invalid,
    };
    let t = bench::efficiency_by_instructions(&es, &[count(0.2, 99_000_000, 0), count(0.5, 101_000_000, 7)]);
    // 1.2 × 0.99 = 1.188 at α 0.2; α 0.5's count logged invalid samples.
    assert!(t.contains("α 0.2 normal: 1.188 ± 0.000 (not met)"), "{t}");
    assert!(!t.contains("α 0.5"), "{t}");
    let t = bench::efficiency_by_instructions(&es, &[count(0.5, 101_000_000, 0)]);
    assert!(t.contains("α 0.5 normal: 0.909 ± 0.000 (met)"), "{t}");
    assert!(bench::efficiency_by_instructions(&es, &[]).is_empty());
    // With seeds' noise: MSE 1.2e-3 ± 0.12e-3 against 1.0e-3 ± 0.05e-3 is a
    // ratio of 1.2 ± 1.2 sqrt(0.1² + 0.05²) = 1.2 ± 0.134; × 0.99: 1.188 ±
    // 0.133, within 2 se of 1.
    let mut noisy = es.clone();
    noisy[0].mse_se = 0.12e-3;
    noisy[1].mse_se = 0.05e-3;
    let (r, se) = noisy[0].mse_ratio(&noisy[1]);
    assert!((r - 1.2).abs() < 1e-9 && (se - 1.2 * (0.01f64 + 0.0025).sqrt()).abs() < 1e-9);
    let t = bench::efficiency_by_instructions(&noisy, &[count(0.2, 99_000_000, 0)]);
    assert!(t.contains("α 0.2 normal: 1.188 ± 0.133 (within 2 se of 1)"), "{t}");
}

/// The per-call instruction table's verdicts follow issue #15's targets:
/// the coat's eval_pdf within 1.2× roughplastic's in RGB and 1.5× in
/// spectral, torrancesparrow's within 1.0× roughconductor's. And the
/// workload the bench counts under callgrind (`lamina call-loop`) runs
/// natively on both pairs and rejects a pair it does not have.
#[test]
fn per_call_instruction_verdicts_and_the_call_loop() {
    let row =
        |variant, a, b, e: (f64, f64)| bench::CallInstructions { variant, a, b, eval_pdf: e, sample: (500.0, 600.0) };
    let rows = [
        row("scalar_rgb", "roughcoating/lambert (local)", "roughplastic", (370.0, 313.0)),
        row("scalar_rgb", "torrancesparrow", "roughconductor", (280.0, 278.0)),
        row("scalar_spectral", "roughcoating/lambert (local)", "roughplastic", (520.0, 348.0)),
    ];
    let t = bench::call_instructions_table(&rows);
    // 370 / 313 = 1.182; 280 / 278 = 1.007; 520 / 348 = 1.494.
    assert!(t.contains("roughcoating/lambert (local) / roughplastic: eval_pdf 1.182 (target ≤ 1.2: met)"), "{t}");
    assert!(t.contains("torrancesparrow / roughconductor: eval_pdf 1.007 (target ≤ 1: not met)"), "{t}");
    assert!(t.contains("eval_pdf 1.494 (target ≤ 1.5: met)"), "{t}");
    assert!(t.contains("0.833"), "sample ratio 500 / 600: {t}");
    for pair in 0..bench::CALL_PAIRS.len() {
        bench::call_loop("scalar_rgb", pair).expect("the call loop runs");
    }
    let e = bench::call_loop("scalar_rgb", bench::CALL_PAIRS.len()).unwrap_err();
    assert!(e.contains("no call pair"), "{e}");
}
