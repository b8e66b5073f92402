//! `lamina bench`: what accuracy costs in time.
//!
//! Four measurements, each printed as a table:
//!
//! 1. **The accuracy ladder** of each stack of [`STACKS`]: the lecture's
//!    closed form as published, lamina 0.1's lossless closed form, the
//!    physical closed form (the default), and the random-walk
//!    reference (`mode = "reference"`) at N = 1, 4, 16, 64, 256 walks per
//!    evaluation. Each rung's error is measured against a converged reference
//!    (the same random walk at N = `n_ref`, as two independent halves of
//!    different seeds, computed on every core): the relative RMS of f·cos over
//!    a fixed direction grid, and the directional-albedo error. Each rung's
//!    cost is measured single-threaded, all rungs side by side in one run
//!    (interleaved rounds, median over the rounds): ns per `eval` and per
//!    `sample`, and the material's memory (bytes, tables included). The plot
//!    (SVG) shows error against eval time, log-log, with each stack's Pareto
//!    front.
//! 2. **Effects**: what absorption, the internal-reflection (TIR) series, one
//!    more layer, textured parameters and spectral mode add to the default
//!    closed form, and that a stack without an effect costs what the simpler
//!    stack costs (the specialisations).
//! 3. **Cost inside Mitsuba**: render times of the bench scenes
//!    (`scenes/bench_*.xml`, the material on every surface) with
//!    `roughcoating` over `lambert` against `roughplastic` and
//!    `torrancesparrow` against `roughconductor`, same variant, spp and seed,
//!    alternating A/B; and error × time (mean squared error against a high-spp
//!    reference times render time) of the local and global sampling modes
//!    against roughplastic.
//! 4. **Instructions inside Mitsuba**: the same pairs (and the coat in its
//!    physical form) rendered once each under valgrind's callgrind, one
//!    thread, on a small scene; the inclusive instruction count of
//!    `SamplingIntegrator::render_block` of A against B, a cost that does not
//!    swing with the machine's load ([`callgrind`] reads the profiles). The
//!    speed goals judge by it where valgrind is installed.
//!
//! Definitions (used by the tables, docs/bench.md and tests/bench.rs):
//! - direction grid: per incident angle θi of the stack (φi = 0), outgoing
//!   directions at θo = (j + ½)·90°/nθ, φo = (k + ½)·180°/nφ (the other half
//!   of the hemisphere is its mirror image for these isotropic stacks);
//! - relative RMS: sqrt(Σ |v − r|² / Σ |r|²) over the grid and the RGB
//!   channels, v the rung's f·cos, r the reference's;
//! - directional albedo at θi: the mean of the sample weights f·cos/pdf of
//!   fixed stratified random numbers through the closed form's sampler (which
//!   every rung shares: reference mode keeps the closed form's pdf and
//!   sampling), RGB mean; the albedo error is the largest |a − a_ref| / a_ref
//!   over the stack's incident angles;
//! - reference noise: the same two figures between the reference's two
//!   halves, divided by 2 (the standard error of their mean).

use crate::render;
use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use rayon::prelude::*;
use serde_json::Value;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::hint::black_box;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A stack of the benchmark and the incident angles it is measured at.
#[derive(Clone, Copy, Debug)]
pub struct BenchStack {
    pub id: &'static str,
    pub title: &'static str,
    /// JSON of the stack; the outermost coating's `form` and `mode` are set per rung.
    pub json: &'static str,
    /// Incident zenith angles of the direction grid, degrees.
    pub wi_deg: &'static [f32],
}

const VIEWS: &[f32] = &[0.0, 30.0, 60.0, 80.0];
const GRAZING: &[f32] = &[75.0, 80.0, 85.0, 88.0];

const PLASTIC: &str = r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.5,
    "base": {"type": "lambert", "reflectance": [0.2, 0.45, 0.8]}}"#;

/// The documented set of stacks.
pub const STACKS: &[BenchStack] = &[
    BenchStack {
        id: "plastic",
        title: "plastic-like: GGX 0.2 coat, IOR 1.5, over Lambert (0.2, 0.45, 0.8)",
        json: PLASTIC,
        wi_deg: VIEWS,
    },
    BenchStack {
        id: "coated-conductor",
        title: "coated conductor: GGX 0.05 clear coat, IOR 1.5, over GGX 0.25 gold",
        json: r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.05, "int_ior": 1.5,
            "base": {"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.25,
                     "eta": [0.143, 0.374, 1.442], "k": [3.983, 2.385, 1.603]}}"#,
        wi_deg: VIEWS,
    },
    BenchStack {
        id: "tinted-two-layer",
        title: "tinted two-layer: Beckmann 0.05 clear coat (1.5) over a GGX 0.2 tinted coat (1.7, σa·d (0.6, 0.15, 0.05)) over Lambert 0.8",
        json: r#"{"type": "roughcoating", "alpha": 0.05, "int_ior": 1.5,
            "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.7, "ext_ior": 1.5,
                     "sigma_a": [1.2, 0.3, 0.1], "thickness": 0.5,
                     "base": {"type": "lambert", "reflectance": 0.8}}}"#,
        wi_deg: VIEWS,
    },
    BenchStack {
        id: "rough-over-rough",
        title: "rough over rough: Beckmann 0.5 coat, IOR 1.5, over Beckmann 0.5 copper",
        json: r#"{"type": "roughcoating", "alpha": 0.5, "int_ior": 1.5,
            "base": {"type": "torrancesparrow", "alpha": 0.5,
                     "eta": [0.200, 0.924, 1.102], "k": [3.912, 2.452, 2.142]}}"#,
        wi_deg: VIEWS,
    },
    BenchStack {
        id: "grazing",
        title: "grazing-dominated view: the plastic-like stack seen at 75-88°",
        json: PLASTIC,
        wi_deg: GRAZING,
    },
];

/// One rung of the accuracy ladder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rung {
    /// The lecture's closed form as published.
    Published,
    /// lamina 0.1's corrected closed form (`form = "lossless"`).
    Lossless,
    /// The physical closed form (the default).
    Physical,
    /// The random walk with this many walks per evaluation.
    Reference(u32),
}

impl Rung {
    pub fn label(&self) -> String {
        match self {
            Rung::Published => "published".into(),
            Rung::Lossless => "lossless".into(),
            Rung::Physical => "physical".into(),
            Rung::Reference(n) => format!("walk N={n}"),
        }
    }

    fn short(&self) -> String {
        match self {
            Rung::Published => "pub".into(),
            Rung::Lossless => "loss".into(),
            Rung::Physical => "phys".into(),
            Rung::Reference(n) => format!("{n}"),
        }
    }
}

/// The stack's material for one rung.
pub fn rung_material(stack: &BenchStack, rung: Rung) -> Material {
    let mut v: Value = serde_json::from_str(stack.json).expect("bench stack JSON");
    let o = v.as_object_mut().expect("a stack is an object");
    match rung {
        Rung::Published => {
            o.insert("form".into(), "published".into());
        }
        Rung::Lossless => {
            o.insert("form".into(), "lossless".into());
        }
        Rung::Physical => {}
        Rung::Reference(n) => {
            o.insert("mode".into(), "reference".into());
            o.insert("nsamples".into(), n.into());
            o.insert("max_depth".into(), 64.into());
        }
    }
    Material::from_value(&v, ColorMode::Rgb).unwrap_or_else(|e| panic!("bench stack {}: {e}", stack.id))
}

/// What a run measures and how long it may take.
#[derive(Clone, Debug)]
pub struct Options {
    /// Walks per evaluation of the rungs.
    pub rungs: Vec<u32>,
    /// Walks per evaluation of the converged reference (two halves of n_ref / 2).
    pub n_ref: u32,
    /// Outgoing directions per incident angle: n_theta × n_phi.
    pub n_theta: usize,
    pub n_phi: usize,
    /// Sampled directions per incident angle for the directional albedo.
    pub albedo_samples: usize,
    /// Duration of one timing measurement, and the number of interleaved rounds.
    pub time_per_measurement: Duration,
    pub rounds: usize,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            rungs: vec![1, 4, 16, 64, 256],
            n_ref: 8192,
            n_theta: 8,
            n_phi: 12,
            albedo_samples: 128,
            time_per_measurement: Duration::from_millis(5),
            rounds: 9,
        }
    }
}

/// The measured figures of one rung.
#[derive(Clone, Debug)]
pub struct RungResult {
    pub rung: Rung,
    /// Relative RMS of f·cos against the reference over the grid.
    pub rms: f64,
    /// Largest |a − a_ref| / a_ref over the incident angles (signed value of that angle).
    pub albedo_error: f64,
    pub ns_eval: f64,
    pub ns_sample: f64,
    /// size_of::<Material>() + heap bytes (tables, layers, base).
    pub bytes: usize,
}

/// The ladder of one stack.
#[derive(Clone, Debug)]
pub struct Ladder {
    pub stack: BenchStack,
    pub rungs: Vec<RungResult>,
    pub n_ref: u32,
    /// The reference's own relative RMS noise and albedo noise.
    pub ref_noise_rms: f64,
    pub ref_noise_albedo: f64,
    /// The reference's directional albedo per incident angle (RGB mean).
    pub ref_albedo: Vec<f64>,
    /// Wall time of the reference computation, seconds.
    pub ref_seconds: f64,
}

impl Ladder {
    pub fn rung(&self, r: Rung) -> Option<&RungResult> {
        self.rungs.iter().find(|x| x.rung == r)
    }
}

/// The fixed queries of a stack: grid pairs and sampling inputs.
struct Queries {
    pairs: Vec<(Vec3, Vec3)>,
    /// (wi, u1, u2), `albedo_samples` per incident angle, grouped by angle.
    samples: Vec<(Vec3, f32, Vec2)>,
    n_wi: usize,
}

fn direction(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// Van der Corput radical inverse in base 2.
fn radical_inverse(i: u32) -> f32 {
    (i.reverse_bits() as f64 / 4_294_967_296.0) as f32
}

fn queries(stack: &BenchStack, o: &Options) -> Queries {
    let mut pairs = Vec::new();
    let mut samples = Vec::new();
    for &ti in stack.wi_deg {
        let wi = direction(ti, 0.0);
        for j in 0..o.n_theta {
            for k in 0..o.n_phi {
                let t = (j as f32 + 0.5) * 90.0 / o.n_theta as f32;
                let p = (k as f32 + 0.5) * 180.0 / o.n_phi as f32;
                pairs.push((wi, direction(t, p)));
            }
        }
        // Hammersley points for the direction, a golden-ratio sequence for the lobe choice.
        let n = o.albedo_samples;
        for i in 0..n {
            let u2 = Vec2::new((i as f32 + 0.5) / n as f32, radical_inverse(i as u32));
            let u1 = ((i as f64 * 0.618_033_988_749_895 + 0.5) % 1.0) as f32;
            samples.push((wi, u1, u2));
        }
    }
    Queries { pairs, samples, n_wi: stack.wi_deg.len() }
}

fn weight(m: &Material, q: &Query, (wi, u1, u2): (Vec3, f32, Vec2)) -> Vec4 {
    m.sample(&Context::default(), q, wi, u1, u2).map_or(Vec4::ZERO, |s| s.weight)
}

fn rgb(v: Vec4) -> [f64; 3] {
    [v.x as f64, v.y as f64, v.z as f64]
}

/// Values of a material over the queries: f·cos per pair, albedo per incident angle.
struct Values {
    f: Vec<Vec4>,
    albedo: Vec<f64>,
}

fn values(m: &Material, qs: &Queries) -> Values {
    let f: Vec<Vec4> = qs.pairs.par_iter().map(|&(wi, wo)| m.eval(&Context::default(), &Query::RGB, wi, wo)).collect();
    let w: Vec<Vec4> = qs.samples.par_iter().map(|&s| weight(m, &Query::RGB, s)).collect();
    let per = qs.samples.len() / qs.n_wi.max(1);
    let albedo = w
        .chunks(per.max(1))
        .map(|c| c.iter().map(|v| rgb(*v).iter().sum::<f64>() / 3.0).sum::<f64>() / c.len() as f64)
        .collect();
    Values { f, albedo }
}

/// sqrt(Σ |a − b|² / Σ |r|²) over the RGB channels.
fn relative_rms(a: &[Vec4], b: &[Vec4], r: &[Vec4]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for ((a, b), r) in a.iter().zip(b).zip(r) {
        for ((x, y), z) in rgb(*a).iter().zip(rgb(*b)).zip(rgb(*r)) {
            num += (x - y) * (x - y);
            den += z * z;
        }
    }
    (num / den.max(1e-300)).sqrt()
}

/// The albedo error with the largest magnitude over the incident angles (signed).
fn albedo_error(a: &[f64], r: &[f64]) -> f64 {
    a.iter().zip(r).map(|(a, r)| (a - r) / r.max(1e-12)).fold(0.0, |m, e| if e.abs() > m.abs() { e } else { m })
}

/// Time `calls` calls of `call(0..calls)`: ns per call.
fn time_calls(calls: usize, call: &mut dyn FnMut(usize)) -> f64 {
    let t = Instant::now();
    for i in 0..calls {
        call(i);
    }
    t.elapsed().as_nanos() as f64 / calls as f64
}

/// One thing to time: a closure over the index of its query, and the number
/// of its queries (calls cycle through them).
pub struct Job<'a> {
    pub call: Box<dyn FnMut(usize) + 'a>,
    pub queries: usize,
}

/// ns per call of each job, measured single-threaded side by side: `rounds`
/// rounds, each running every job once over whole passes through its
/// queries (as many passes as take about `target`, at least one, so every
/// query weighs the same in every rung), the order rotating from round to
/// round. The figure is the fastest round: other processes on the machine
/// only ever add time.
pub fn time_side_by_side(jobs: &mut [Job], target: Duration, rounds: usize) -> Vec<f64> {
    let calls: Vec<usize> = jobs
        .iter_mut()
        .map(|j| {
            let n = j.queries.max(1);
            let per_pass = time_calls(n, &mut j.call) * n as f64 * 1e-9;
            let passes = (target.as_secs_f64() / per_pass.max(1e-9)).ceil().clamp(1.0, 1e6) as usize;
            passes * n
        })
        .collect();
    let mut samples = vec![Vec::new(); jobs.len()];
    for r in 0..rounds.max(1) {
        for k in 0..jobs.len() {
            let i = (k + r) % jobs.len();
            samples[i].push(time_calls(calls[i], &mut jobs[i].call));
        }
    }
    samples.into_iter().map(|v| v.into_iter().fold(f64::INFINITY, f64::min)).collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// A fixed shuffle (consecutive queries differ, as in a renderer).
fn shuffled<T: Copy>(v: &[T]) -> Vec<T> {
    use rand::seq::SliceRandom;
    use rand::SeedableRng;
    let mut out = v.to_vec();
    out.shuffle(&mut rand_pcg::Pcg64::seed_from_u64(7));
    out
}

/// eval and sample jobs of a material over fixed queries.
fn eval_job<'a>(m: &'a Material, q: &'a Query<'a>, pairs: &'a [(Vec3, Vec3)]) -> Job<'a> {
    let ctx = Context::default();
    Job {
        call: Box::new(move |i| {
            let (wi, wo) = pairs[i % pairs.len()];
            black_box(m.eval(&ctx, q, black_box(wi), black_box(wo)));
        }),
        queries: pairs.len(),
    }
}

fn sample_job<'a>(m: &'a Material, q: &'a Query<'a>, samples: &'a [(Vec3, f32, Vec2)]) -> Job<'a> {
    let ctx = Context::default();
    Job {
        call: Box::new(move |i| {
            let (wi, u1, u2) = samples[i % samples.len()];
            black_box(m.sample(&ctx, q, black_box(wi), black_box(u1), black_box(u2)));
        }),
        queries: samples.len(),
    }
}

/// Memory of a material: its size and what it owns on the heap.
pub fn material_bytes(m: &Material) -> usize {
    std::mem::size_of::<Material>() + m.heap_bytes()
}

/// Measure the ladder of one stack.
pub fn ladder(stack: &BenchStack, o: &Options) -> Ladder {
    let qs = queries(stack, o);
    let t = Instant::now();
    let half = (o.n_ref / 2).max(1);
    let ref_a = values(&rung_material(stack, Rung::Reference(half)).with_walk_seed(1), &qs);
    let ref_b = values(&rung_material(stack, Rung::Reference(half)).with_walk_seed(2), &qs);
    let ref_seconds = t.elapsed().as_secs_f64();
    let r_f: Vec<Vec4> = ref_a.f.iter().zip(&ref_b.f).map(|(a, b)| 0.5 * (*a + *b)).collect();
    let r_albedo: Vec<f64> = ref_a.albedo.iter().zip(&ref_b.albedo).map(|(a, b)| 0.5 * (a + b)).collect();
    let ref_noise_rms = 0.5 * relative_rms(&ref_a.f, &ref_b.f, &r_f);
    let ref_noise_albedo = 0.5 * albedo_error(&ref_a.albedo, &ref_b.albedo).abs();

    let mut rungs = vec![Rung::Published, Rung::Lossless, Rung::Physical];
    rungs.extend(o.rungs.iter().map(|&n| Rung::Reference(n)));
    let materials: Vec<Material> = rungs.iter().map(|&r| rung_material(stack, r)).collect();
    let accuracy: Vec<(f64, f64)> = materials
        .iter()
        .map(|m| {
            let v = values(m, &qs);
            (relative_rms(&v.f, &r_f, &r_f), albedo_error(&v.albedo, &r_albedo))
        })
        .collect();

    let pairs = shuffled(&qs.pairs);
    let samples = shuffled(&qs.samples);
    let q = Query::RGB;
    let mut jobs: Vec<Job> = Vec::new();
    for m in &materials {
        jobs.push(eval_job(m, &q, &pairs));
        jobs.push(sample_job(m, &q, &samples));
    }
    let ns = time_side_by_side(&mut jobs, o.time_per_measurement, o.rounds);
    drop(jobs);
    let rungs = rungs
        .iter()
        .zip(&materials)
        .zip(accuracy)
        .enumerate()
        .map(|(i, ((&rung, m), (rms, albedo_error)))| RungResult {
            rung,
            rms,
            albedo_error,
            ns_eval: ns[2 * i],
            ns_sample: ns[2 * i + 1],
            bytes: material_bytes(m),
        })
        .collect();
    Ladder { stack: *stack, rungs, n_ref: 2 * half, ref_noise_rms, ref_noise_albedo, ref_albedo: r_albedo, ref_seconds }
}

/// The ladder table (plain text, an excerpt of it pasted into docs/bench.md).
pub fn ladder_table(ladders: &[Ladder]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<18} {:<11} {:>9} {:>10} {:>10} {:>7} {:>11} {:>7} {:>7}",
        "stack", "rung", "rel. RMS", "albedo", "ns/eval", "×phys", "ns/sample", "×phys", "bytes"
    );
    for l in ladders {
        let corr = l.rung(Rung::Physical);
        for r in &l.rungs {
            let (ce, cs) = corr.map_or((f64::NAN, f64::NAN), |c| (c.ns_eval, c.ns_sample));
            let _ = writeln!(
                s,
                "{:<18} {:<11} {:>9.4} {:>+9.2}% {:>10} {:>7} {:>11} {:>7} {:>7}",
                l.stack.id,
                r.rung.label(),
                r.rms,
                100.0 * r.albedo_error,
                fmt_ns(r.ns_eval),
                fmt_ratio(r.ns_eval / ce),
                fmt_ns(r.ns_sample),
                fmt_ratio(r.ns_sample / cs),
                r.bytes
            );
        }
        let _ = writeln!(
            s,
            "{:<18} reference: walk N={} (two seeds), noise rel. RMS {:.4}, albedo {:.2}%; {:.1} s on {} threads",
            "",
            l.n_ref,
            l.ref_noise_rms,
            100.0 * l.ref_noise_albedo,
            l.ref_seconds,
            rayon::current_num_threads()
        );
    }
    s
}

fn fmt_ns(ns: f64) -> String {
    if ns >= 1e6 {
        format!("{:.2}e6", ns / 1e6)
    } else if ns >= 1e4 {
        format!("{:.0}", ns)
    } else {
        format!("{:.1}", ns)
    }
}

fn fmt_ratio(r: f64) -> String {
    if r >= 100.0 {
        format!("{r:.0}")
    } else if r >= 10.0 {
        format!("{r:.1}")
    } else {
        format!("{r:.2}")
    }
}

/// Indices of the Pareto-optimal rungs (no other rung is both faster and
/// more accurate), in order of increasing time.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..points.len()).collect();
    idx.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in idx {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}

/// Write the log-log plot of error (relative RMS) against ns per eval, one
/// colour per stack, the Pareto front of each stack drawn as a line through
/// filled markers (rungs off the front are hollow).
pub fn write_plot(ladders: &[Ladder], path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let pts: Vec<(f64, f64)> = ladders.iter().flat_map(|l| l.rungs.iter().map(|r| (r.ns_eval, r.rms))).collect();
    let finite = |v: f64| v.is_finite() && v > 0.0;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for &(x, y) in pts.iter().filter(|(x, y)| finite(*x) && finite(*y)) {
        (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
    }
    if !(x0 < x1 && y0 < y1) {
        (x0, x1, y0, y1) = (1.0, 10.0, 0.01, 1.0);
    }
    let (x0, x1, y0, y1) = (x0 / 2.0, x1 * 2.0, y0 / 1.5, y1 * 1.5);
    let root = SVGBackend::new(path, (900, 650)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("lamina bench: error against time per eval (Pareto fronts drawn)", ("sans-serif", 20))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(65)
        .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("ns per eval (one thread)")
        .y_desc("relative RMS error of f·cos")
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|x| e(&x))?;
    let colours = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
    ];
    for (li, l) in ladders.iter().enumerate() {
        let c = colours[li % colours.len()];
        let pts: Vec<(f64, f64)> = l.rungs.iter().map(|r| (r.ns_eval, r.rms)).collect();
        let front = pareto_front(&pts);
        let line: Vec<(f64, f64)> = front.iter().map(|&i| pts[i]).collect();
        chart
            .draw_series(LineSeries::new(line, c.stroke_width(2)))
            .map_err(|x| e(&x))?
            .label(l.stack.id)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        for (i, &(x, y)) in pts.iter().enumerate() {
            if !(finite(x) && finite(y)) {
                continue;
            }
            let on_front = front.contains(&i);
            let style = if on_front { c.filled() } else { c.stroke_width(1) };
            match l.rungs[i].rung {
                Rung::Published => {
                    let tri = vec![(0, -6), (6, 5), (-6, 5)];
                    if on_front {
                        let shape = EmptyElement::at((x, y)) + Polygon::new(tri, c.filled());
                        chart.draw_series(std::iter::once(shape)).map_err(|x| e(&x))?;
                    } else {
                        let mut closed = tri.clone();
                        closed.push(tri[0]);
                        let shape = EmptyElement::at((x, y)) + PathElement::new(closed, c.stroke_width(1));
                        chart.draw_series(std::iter::once(shape)).map_err(|x| e(&x))?;
                    }
                }
                Rung::Lossless => {
                    let w = if on_front { 3 } else { 1 };
                    chart.draw_series(std::iter::once(Cross::new((x, y), 6, c.stroke_width(w)))).map_err(|x| e(&x))?;
                }
                Rung::Physical => {
                    let d = vec![(0, -7), (7, 0), (0, 7), (-7, 0), (0, -7)];
                    let shape =
                        EmptyElement::at((x, y)) + PathElement::new(d, c.stroke_width(if on_front { 3 } else { 1 }));
                    chart.draw_series(std::iter::once(shape)).map_err(|x| e(&x))?;
                }
                Rung::Reference(_) => {
                    chart.draw_series(std::iter::once(Circle::new((x, y), 4, style))).map_err(|x| e(&x))?;
                }
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    l.rungs[i].rung.short(),
                    (x * 1.08, y * 1.04),
                    ("sans-serif", 11).into_font().color(&c),
                )))
                .map_err(|x| e(&x))?;
        }
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(&x))?;
    root.draw(&Text::new(
        "triangle: published closed form; cross: lossless (0.1) closed form; diamond: physical closed form (default); circle: random walk with N walks per eval; filled or bold: on the Pareto front",
        (70, 628),
        ("sans-serif", 12),
    ))
    .map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

// ---------------------------------------------------------------------------
// Effects: what each addition costs in the default closed form.

/// One side of an effect row: a material and the query it is evaluated with.
struct Variant {
    material: Material,
    slots: Vec<f32>,
    spectral: bool,
}

impl Variant {
    fn rgb(json: &str) -> Self {
        Self::new(json, ColorMode::Rgb, &[])
    }
    fn new(json: &str, color: ColorMode, slots: &[f32]) -> Self {
        let material = Material::from_json(json, color).unwrap_or_else(|e| panic!("{json}: {e}"));
        Self { material, slots: slots.to_vec(), spectral: color == ColorMode::Spectral }
    }
    fn query(&self) -> Query<'_> {
        Query {
            wavelengths: if self.spectral { Vec4::new(450.0, 520.0, 600.0, 680.0) } else { Vec4::ZERO },
            slots: &self.slots,
            user: std::ptr::null(),
            n_channels: if self.spectral { 4 } else { 3 },
        }
    }
}

/// One row of the effects table: the stack with the effect and the simpler
/// stack without it, timed side by side.
#[derive(Clone, Debug)]
pub struct EffectRow {
    pub label: &'static str,
    /// True where the effect is absent in fact, so the two should cost the same.
    pub specialisation: bool,
    /// ns per eval and per sample: (with, without).
    pub eval: (f64, f64),
    pub sample: (f64, f64),
}

fn with_fields(json: &str, path: &[&str], fields: &[(&str, Value)]) -> String {
    let mut v: Value = serde_json::from_str(json).expect("bench JSON");
    let mut o = &mut v;
    for p in path {
        o = o.get_mut(*p).expect("bench JSON path");
    }
    for (k, x) in fields {
        o.as_object_mut().unwrap().insert(k.to_string(), x.clone());
    }
    v.to_string()
}

fn effect_variants() -> Vec<(&'static str, bool, Variant, Variant)> {
    use serde_json::json;
    let p = PLASTIC;
    let absorbing = with_fields(p, &[], &[("sigma_a", json!([1.2, 0.3, 0.1])), ("thickness", json!(0.5))]);
    let absorbing_zero = with_fields(p, &[], &[("sigma_a", json!([1.2, 0.3, 0.1])), ("thickness", json!(0.0))]);
    let inner = with_fields(p, &[], &[("int_ior", json!(1.7)), ("ext_ior", json!(1.5))]);
    let two =
        format!(r#"{{"type": "roughcoating", "distribution": "ggx", "alpha": 0.05, "int_ior": 1.5, "base": {inner}}}"#);
    let matched = format!(r#"{{"type": "roughcoating", "alpha": 0.05, "int_ior": 1.5, "ext_ior": 1.5, "base": {p}}}"#);
    let tex_alpha = with_fields(p, &[], &[("alpha", json!({"slot": 0}))]);
    let tex_refl = with_fields(p, &["base"], &[("reflectance", json!({"slot": 0}))]);
    let grey = with_fields(p, &["base"], &[("reflectance", json!(0.5))]);
    let tabulated = with_fields(
        p,
        &["base"],
        &[("reflectance", json!({"wavelengths": [400, 500, 600, 700], "values": [0.8, 0.45, 0.3, 0.2]}))],
    );
    let s = ColorMode::Spectral;
    vec![
        ("absorption (σa (1.2, 0.3, 0.1), d 0.5)", false, Variant::rgb(&absorbing), Variant::rgb(p)),
        ("one more layer (GGX 0.05 clear coat on top)", false, Variant::rgb(&two), Variant::rgb(p)),
        (
            "textured alpha (slot, 20 tables)",
            false,
            Variant::new(&tex_alpha, ColorMode::Rgb, &[0.2, 0.0, 0.0, 0.0]),
            Variant::rgb(p),
        ),
        (
            "textured base reflectance (slot)",
            false,
            Variant::new(&tex_refl, ColorMode::Rgb, &[0.2, 0.45, 0.8, 0.0]),
            Variant::rgb(p),
        ),
        ("spectral, tabulated reflectance (4 λ)", false, Variant::new(&tabulated, s, &[]), Variant::rgb(&grey)),
        ("absorbing layer of thickness 0", true, Variant::rgb(&absorbing_zero), Variant::rgb(p)),
        ("extra index-matched clear layer", true, Variant::rgb(&matched), Variant::rgb(p)),
        ("spectral mode, constant spectra", true, Variant::new(&grey, s, &[]), Variant::rgb(&grey)),
    ]
}

/// Time every effect row (all rows side by side in one run) over the
/// plastic-like stack's queries.
pub fn effects(o: &Options) -> Vec<EffectRow> {
    let qs = queries(&STACKS[0], o);
    let pairs = shuffled(&qs.pairs);
    let samples = shuffled(&qs.samples);
    let rows = effect_variants();
    let queries: Vec<(Query, Query)> = rows.iter().map(|(_, _, a, b)| (a.query(), b.query())).collect();
    let mut jobs: Vec<Job> = Vec::new();
    for ((_, _, a, b), (qa, qb)) in rows.iter().zip(&queries) {
        jobs.push(eval_job(&a.material, qa, &pairs));
        jobs.push(eval_job(&b.material, qb, &pairs));
        jobs.push(sample_job(&a.material, qa, &samples));
        jobs.push(sample_job(&b.material, qb, &samples));
    }
    let ns = time_side_by_side(&mut jobs, o.time_per_measurement, o.rounds);
    rows.iter()
        .enumerate()
        .map(|(i, (label, specialisation, _, _))| EffectRow {
            label,
            specialisation: *specialisation,
            eval: (ns[4 * i], ns[4 * i + 1]),
            sample: (ns[4 * i + 2], ns[4 * i + 3]),
        })
        .collect()
}

/// The JSON of `n` rough coats (GGX 0.2) over the plastic-like stack's
/// Lambert base, outermost first: indices alternate 1.5 / 1.7 (each coat's
/// `ext_ior` the `int_ior` of the one above), so no layer is index-matched
/// away.
pub fn layered_json(n: usize) -> String {
    let ior = |i: usize| if i.is_multiple_of(2) { 1.5 } else { 1.7 };
    let mut json = r#"{"type": "lambert", "reflectance": [0.2, 0.45, 0.8]}"#.to_string();
    for i in (0..n).rev() {
        let ext = if i == 0 { 1.0 } else { ior(i - 1) };
        json = format!(
            r#"{{"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": {}, "ext_ior": {ext}, "base": {json}}}"#,
            ior(i)
        );
    }
    json
}

/// The largest layer count of [`layer_costs`].
pub const MAX_LAYERS: usize = 8;

/// Cost against layer count: ns per eval and per sample of 1 ..=
/// [`MAX_LAYERS`] coats ([`layered_json`]), all timed side by side in one
/// run over the plastic-like stack's queries; row 0 is the single coat
/// through the general stack (without its coat-over-Lambert kernel), rows
/// 1.. the materials as created (one coat: the kernel). Returns (layers,
/// eval ns, sample ns).
pub fn layer_costs(o: &Options) -> Vec<(usize, f64, f64)> {
    let qs = queries(&STACKS[0], o);
    let pairs = shuffled(&qs.pairs);
    let samples = shuffled(&qs.samples);
    let mut mats = vec![Variant::rgb(&layered_json(1))];
    mats[0].material = mats[0].material.clone().without_prebinding();
    mats.extend((1..=MAX_LAYERS).map(|n| Variant::rgb(&layered_json(n))));
    let queries: Vec<Query> = mats.iter().map(|v| v.query()).collect();
    let mut jobs: Vec<Job> = Vec::new();
    for (v, q) in mats.iter().zip(&queries) {
        jobs.push(eval_job(&v.material, q, &pairs));
        jobs.push(sample_job(&v.material, q, &samples));
    }
    let ns = time_side_by_side(&mut jobs, o.time_per_measurement, o.rounds);
    (0..mats.len()).map(|i| (i.max(1), ns[2 * i], ns[2 * i + 1])).collect()
}

/// The table of [`layer_costs`], with the issue's two targets: two coats
/// cost at most 2× one, and each further coat adds about the same (the cost
/// per coat from 5 to 8 coats at most 1.5× that from 2 to 5).
pub fn layer_table(rows: &[(usize, f64, f64)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "cost against layer count (GGX 0.2 coats, η alternating 1.5 / 1.7, over Lambert; ns per call, side by side):"
    );
    let _ = writeln!(
        s,
        "{:<34} {:>9} {:>7} {:>8}   {:>9} {:>7} {:>8}",
        "coats", "ns/eval", "×1", "+layer", "ns/sample", "×1", "+layer"
    );
    // The single coat as users get it (row 1: the kernel).
    let Some(&one) = rows.get(1).or(rows.first()) else {
        return s;
    };
    for (i, &(n, e, smp)) in rows.iter().enumerate() {
        let label = if i == 0 { "1 (general stack, no kernel)".to_string() } else { n.to_string() };
        let (de, ds) = if i >= 2 { (e - rows[i - 1].1, smp - rows[i - 1].2) } else { (f64::NAN, f64::NAN) };
        let inc = |d: f64| if d.is_nan() { "—".to_string() } else { format!("{d:+.1}") };
        let _ = writeln!(
            s,
            "  {:<32} {:>9.1} {:>7.2} {:>8}   {:>9.1} {:>7.2} {:>8}",
            label,
            e,
            e / one.1,
            inc(de),
            smp,
            smp / one.2,
            inc(ds)
        );
    }
    if let Some(two) = rows.iter().skip(1).find(|r| r.0 == 2) {
        let (re, rs) = (two.1 / one.1, two.2 / one.2);
        let met = |r: f64| if r <= 2.0 { "met" } else { "not met" };
        let _ = writeln!(s, "  two coats / one: eval {re:.2} ({}), sample {rs:.2} ({}); target ≤ 2", met(re), met(rs));
    }
    // Linear growth: the cost per coat from 5 to 8 coats against that from
    // 2 to 5 (spans of three coats average out the timing noise of single
    // increments; a quadratic cost gives a ratio near 2).
    let cost = |n: usize, col: usize| rows.iter().skip(1).find(|r| r.0 == n).map(|r| if col == 1 { r.1 } else { r.2 });
    let per_coat = |col: usize| -> Option<(f64, f64)> {
        let (c2, c5, c8) = (cost(2, col)?, cost(5, col)?, cost(8, col)?);
        Some(((c5 - c2) / 3.0, (c8 - c5) / 3.0))
    };
    if let (Some((e1, e2)), Some((s1, s2))) = (per_coat(1), per_coat(2)) {
        let met = |a: f64, b: f64| if b <= 1.5 * a { "met" } else { "not met" };
        let _ = writeln!(
            s,
            "  each further coat: eval +{e1:.1} ns per coat from 2 to 5 coats, +{e2:.1} from 5 to 8 ({:.2}×, {}); sample +{s1:.1}, +{s2:.1} ({:.2}×, {}); target: linear (the second ≤ 1.5× the first)",
            e2 / e1,
            met(e1, e2),
            s2 / s1,
            met(s1, s2)
        );
    }
    s
}

/// The internal-reflection series S (the TIR term: light the interface sends
/// back down, total internal reflection included) timed alone beside the
/// whole eval of the same bound stack, over a Lambert base (S's diffuse
/// branch) and over a glossy conductor (its directional branch).
/// Returns (label, ns of S, ns of the stack's eval).
pub fn tir_term(o: &Options) -> Vec<(&'static str, f64, f64)> {
    use lamina_core::microfacet::{Distribution, Ggx};
    use lamina_core::models::coating::{
        AlbedoEstimate, Diffuse, Form, Interface, Layer, Sampling, Stack, TableRef, Tables,
    };
    use lamina_core::models::{FresnelTerm, Lambert, Masking, TorranceSparrow};
    let qs = queries(&STACKS[0], o);
    let pairs = shuffled(&qs.pairs);
    let interface = Interface::Ggx(Ggx::new(0.2, 0.2));
    let tables = Tables::new(interface, 1.5);
    let layer = [Layer {
        interface,
        eta: 1.5,
        sigma_d: Vec4::ZERO,
        specular: Vec4::ONE,
        tables: Some(TableRef::fixed(&tables)),
    }];
    let inside: Vec<(Vec3, Vec3, Vec3, Vec3)> =
        pairs.iter().filter_map(|&(wi, wo)| Some((wi, wo, layer[0].inside(wi)?, layer[0].inside(wo)?))).collect();
    let lambert = Lambert { reflectance: Vec4::new(0.2, 0.45, 0.8, 0.0) };
    let gold = TorranceSparrow {
        distribution: Ggx::new(0.25, 0.25),
        fresnel: FresnelTerm::conductor(Vec4::new(0.143, 0.374, 1.442, 1.0), Vec4::new(3.983, 2.385, 1.603, 1.0)),
        masking: Masking::Smith,
        sample_visible: true,
        specular: Vec4::ONE,
    };
    fn jobs<'a, B: lamina_core::bsdf::Bsdf + AlbedoEstimate>(
        s: &'a Stack<'a, B>,
        inside: &'a [(Vec3, Vec3, Vec3, Vec3)],
    ) -> [Job<'a>; 2] {
        let ctx = Context::default();
        [
            Job {
                call: Box::new(move |i| {
                    let (wi, wo, a, b) = inside[i % inside.len()];
                    black_box(s.series(black_box(wi), black_box(wo), black_box(a), black_box(b)));
                }),
                queries: inside.len(),
            },
            Job {
                call: Box::new(move |i| {
                    let (wi, wo, _, _) = inside[i % inside.len()];
                    black_box(lamina_core::bsdf::Bsdf::eval(s, &ctx, black_box(wi), black_box(wo)));
                }),
                queries: inside.len(),
            },
        ]
    }
    let over_lambert = Stack {
        layers: &layer,
        base: &lambert,
        sampling: Sampling::Local,
        form: Form::Lossless,
        diffuse: Diffuse::Closed,
        albedos: &[],
        blur: 0.0,
        above: None,
    };
    let over_gold = Stack {
        layers: &layer,
        base: &gold,
        sampling: Sampling::Local,
        form: Form::Lossless,
        diffuse: Diffuse::Closed,
        albedos: &[],
        blur: 0.0,
        above: None,
    };
    let mut all: Vec<Job> = Vec::new();
    all.extend(jobs(&over_lambert, &inside));
    all.extend(jobs(&over_gold, &inside));
    let ns = time_side_by_side(&mut all, o.time_per_measurement, o.rounds);
    vec![("over Lambert (diffuse branch)", ns[0], ns[1]), ("over GGX 0.25 gold (directional branch)", ns[2], ns[3])]
}

pub fn effects_table(rows: &[EffectRow], tir: &[(&str, f64, f64)]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<46} {:>9} {:>9} {:>7}   {:>9} {:>9} {:>7}",
        "effect (default closed form, plastic-like stack)",
        "eval with",
        "without",
        "ratio",
        "sample w.",
        "without",
        "ratio"
    );
    for (title, spec) in
        [("what an effect adds:", false), ("specialisations (absent effects must cost nothing):", true)]
    {
        let _ = writeln!(s, "{title}");
        for r in rows.iter().filter(|r| r.specialisation == spec) {
            let _ = writeln!(
                s,
                "  {:<44} {:>9.1} {:>9.1} {:>7.2}   {:>9.1} {:>9.1} {:>7.2}",
                r.label,
                r.eval.0,
                r.eval.1,
                r.eval.0 / r.eval.1,
                r.sample.0,
                r.sample.1,
                r.sample.0 / r.sample.1
            );
        }
    }
    let _ = writeln!(s, "the TIR term (internal-reflection series S) timed alone, ns, against the bound stack's eval:");
    for (label, series, eval) in tir {
        let _ = writeln!(s, "  {:<44} S {:>6.1} of eval {:>6.1} ({:.0} %)", label, series, eval, 100.0 * series / eval);
    }
    s
}

// ---------------------------------------------------------------------------
// Cost inside Mitsuba.

/// How the Mitsuba part renders.
#[derive(Clone, Debug)]
pub struct MitsubaOptions {
    pub variants: Vec<&'static str>,
    /// Timing renders: resolution, samples per pixel, A/B repetitions.
    pub res: u32,
    pub spp: u32,
    pub reps: usize,
    /// Error × time: resolution, spp of the measured renders and of the
    /// references, and how many measured renders (seeds) per mode.
    pub mse_res: u32,
    pub mse_spp: u32,
    pub ref_spp: u32,
    pub mse_reps: usize,
    /// Scratch folder for the EXR files.
    pub dir: PathBuf,
}

impl Default for MitsubaOptions {
    fn default() -> Self {
        Self {
            variants: vec!["scalar_rgb", "scalar_spectral"],
            res: 256,
            spp: 32,
            reps: 7,
            mse_res: 64,
            mse_spp: 16,
            ref_spp: 2048,
            mse_reps: 6,
            dir: PathBuf::from("target/bench"),
        }
    }
}

/// A scene configuration: bench scene and its -D parameters.
#[derive(Clone, Copy, Debug)]
pub struct Config {
    pub label: &'static str,
    pub scene: &'static str,
    pub params: &'static [(&'static str, &'static str)],
}

pub const COAT_LOCAL: Config =
    Config { label: "roughcoating/lambert (local)", scene: "bench_coating.xml", params: &[("sampling", "local")] };
pub const COAT_GLOBAL: Config =
    Config { label: "roughcoating/lambert (global)", scene: "bench_coating.xml", params: &[("sampling", "global")] };
pub const PLASTIC_MI: Config = Config { label: "roughplastic", scene: "bench_plastic.xml", params: &[] };
pub const TS: Config =
    Config { label: "torrancesparrow", scene: "bench_conductor.xml", params: &[("type", "torrancesparrow")] };
pub const RC: Config =
    Config { label: "roughconductor", scene: "bench_conductor.xml", params: &[("type", "roughconductor")] };

/// The A/B timing pairs (A: lamina, B: Mitsuba's built-in) and the variants
/// each is timed in (where the run's variants include them).
pub const PAIRS: &[(Config, Config, &[&str])] = &[
    (COAT_LOCAL, PLASTIC_MI, &["scalar_rgb", "scalar_spectral"]),
    (COAT_GLOBAL, PLASTIC_MI, &["scalar_rgb"]),
    (TS, RC, &["scalar_rgb", "scalar_spectral"]),
];

/// The coat over Lambert in lamina 0.1's lossless form, for comparison (the
/// bench scene's default form is the physical one, which the timing pairs
/// measure), local sampling.
pub const COAT_LOSSLESS: Config = Config {
    label: "roughcoating/lambert (lossless)",
    scene: "bench_coating.xml",
    params: &[("sampling", "local"), ("form", "lossless")],
};

/// The pairs whose instructions are counted: every timing pair of [`PAIRS`]
/// and the coat in lamina 0.1's lossless form.
pub const INSTRUCTION_PAIRS: &[(Config, Config, &[&str])] = &[
    (COAT_LOCAL, PLASTIC_MI, &["scalar_rgb", "scalar_spectral"]),
    (COAT_GLOBAL, PLASTIC_MI, &["scalar_rgb"]),
    (COAT_LOSSLESS, PLASTIC_MI, &["scalar_rgb", "scalar_spectral"]),
    (TS, RC, &["scalar_rgb", "scalar_spectral"]),
];

fn render_config(
    c: &Config,
    variant: &str,
    res: u32,
    spp: u32,
    seed: u32,
    dir: &Path,
) -> Result<(render::Image, render::RenderTime), String> {
    render_config_with(c, &[], variant, res, spp, seed, dir)
}

/// [`render_config`] with more scene parameters (`extra`, after the
/// configuration's own).
fn render_config_with(
    c: &Config,
    extra: &[(&str, String)],
    variant: &str,
    res: u32,
    spp: u32,
    seed: u32,
    dir: &Path,
) -> Result<(render::Image, render::RenderTime), String> {
    let mut d: Vec<(&str, String)> = c.params.iter().map(|&(k, v)| (k, v.to_string())).collect();
    d.extend(extra.iter().cloned());
    d.push(("res", res.to_string()));
    d.push(("spp", spp.to_string()));
    d.push(("seed", render::independent_seed(seed)));
    let name = extra.iter().fold(c.label.to_string(), |n, (k, v)| format!("{n}_{k}_{v}"));
    let tag: String = name.chars().map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' }).collect();
    let out = dir.join(format!("{tag}_{variant}_{res}_{spp}_{seed}.exr"));
    render::render_timed(&render::scene(c.scene), variant, &d, &out)
}

/// Render times of one pair, alternating A/B.
#[derive(Clone, Debug)]
pub struct PairTiming {
    pub a: Config,
    pub b: Config,
    pub variant: &'static str,
    /// CPU seconds of the render (the process's user + system time, all
    /// threads, less that of the same scene at 8×8 px and 1 spp: start-up,
    /// loading, writing), per repetition.
    pub a_cpu: Vec<f64>,
    pub b_cpu: Vec<f64>,
    /// Wall seconds of the render job as Mitsuba reports it, per repetition.
    pub a_wall: Vec<f64>,
    pub b_wall: Vec<f64>,
}

fn ratios(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(a, b)| a / b).collect()
}

impl PairTiming {
    /// Median over the repetitions of the CPU-time ratio A/B.
    pub fn cpu_ratio(&self) -> f64 {
        median(ratios(&self.a_cpu, &self.b_cpu))
    }
    /// Median over the repetitions of the wall-time ratio A/B.
    pub fn wall_ratio(&self) -> f64 {
        median(ratios(&self.a_wall, &self.b_wall))
    }
}

fn cpu_seconds(t: &render::RenderTime) -> Result<f64, String> {
    t.cpu.map(|d| d.as_secs_f64()).ok_or_else(|| "this platform reports no CPU time of child processes".into())
}

/// Time every pair: `reps` repetitions, A then B in even repetitions and B
/// then A in odd ones; same variant, resolution, spp and seed within a
/// repetition. The start-up CPU time of each configuration (the scene at
/// 8×8 px, 1 spp; the least of two) is subtracted.
pub fn mitsuba_timings(o: &MitsubaOptions) -> Result<Vec<PairTiming>, String> {
    let mut out = Vec::new();
    for (a, b, variants) in PAIRS {
        for &variant in variants.iter().filter(|v| o.variants.contains(v)) {
            let mut start_up = [f64::INFINITY; 2];
            for _ in 0..2 {
                for (k, c) in [a, b].iter().enumerate() {
                    let (_, t) = render_config(c, variant, 8, 1, 0, &o.dir)?;
                    start_up[k] = start_up[k].min(cpu_seconds(&t)?);
                }
            }
            let mut t = PairTiming {
                a: *a,
                b: *b,
                variant,
                a_cpu: Vec::new(),
                b_cpu: Vec::new(),
                a_wall: Vec::new(),
                b_wall: Vec::new(),
            };
            for rep in 0..o.reps {
                let seed = rep as u32;
                let mut times = [(0.0, 0.0); 2];
                let order = if rep % 2 == 0 { [0, 1] } else { [1, 0] };
                for k in order {
                    let (_, rt) = render_config([a, b][k], variant, o.res, o.spp, seed, &o.dir)?;
                    times[k] = (cpu_seconds(&rt)? - start_up[k], rt.render.as_secs_f64());
                }
                t.a_cpu.push(times[0].0);
                t.b_cpu.push(times[1].0);
                t.a_wall.push(times[0].1);
                t.b_wall.push(times[1].1);
            }
            out.push(t);
        }
    }
    Ok(out)
}

pub fn timings_table(ts: &[PairTiming], o: &MitsubaOptions) -> String {
    let mut s = format!(
        "render cost, {}×{} px, {} spp, path tracer depth 5, the material on every surface, {} repetitions alternating A/B, Mitsuba's default thread count; CPU: user + system seconds less start-up; wall: Mitsuba's render time; ratios: median over the repetitions (range):\n",
        o.res, o.res, o.spp, o.reps
    );
    let _ = writeln!(
        s,
        "{:<16} {:<30} {:<15} {:>7} {:>7} {:>19} {:>7} {:>7} {:>19}",
        "variant", "A (lamina)", "B (Mitsuba)", "A cpu", "B cpu", "A/B cpu", "A wall", "B wall", "A/B wall"
    );
    let range = |r: Vec<f64>| {
        let (lo, hi) = r.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &x| (l.min(x), h.max(x)));
        format!("({lo:.2}-{hi:.2})")
    };
    for t in ts {
        let _ = writeln!(
            s,
            "{:<16} {:<30} {:<15} {:>7.3} {:>7.3} {:>7.3} {:>11} {:>7.3} {:>7.3} {:>7.3} {:>11}",
            t.variant,
            t.a.label,
            t.b.label,
            median(t.a_cpu.clone()),
            median(t.b_cpu.clone()),
            t.cpu_ratio(),
            range(ratios(&t.a_cpu, &t.b_cpu)),
            median(t.a_wall.clone()),
            median(t.b_wall.clone()),
            t.wall_ratio(),
            range(ratios(&t.a_wall, &t.b_wall)),
        );
    }
    s
}

/// The BSDFs of [`PAIRS`] as Mitsuba XML, for per-call timing.
pub const CALL_PAIRS: &[(&str, &str, &str, &str)] = &[
    (
        "roughcoating/lambert (local)",
        r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><float name="int_ior" value="1.5"/><bsdf type="lambert"><rgb name="reflectance" value="0.2, 0.45, 0.8"/></bsdf></bsdf>"#,
        "roughplastic",
        r#"<bsdf type="roughplastic"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><float name="int_ior" value="1.5"/><boolean name="nonlinear" value="true"/><rgb name="diffuse_reflectance" value="0.2, 0.45, 0.8"/></bsdf>"#,
    ),
    (
        "torrancesparrow",
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><string name="material" value="Au"/></bsdf>"#,
        "roughconductor",
        r#"<bsdf type="roughconductor"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><string name="material" value="Au"/></bsdf>"#,
    ),
];

/// ns per call of a lamina plugin and a Mitsuba built-in, called through
/// Mitsuba's BSDF interface in this process (lamina::host), single-threaded,
/// side by side (or, as [`CallInstructions`], instructions per call).
#[derive(Clone, Debug, PartialEq)]
pub struct CallTiming {
    pub a: &'static str,
    pub b: &'static str,
    pub variant: &'static str,
    /// (A, B) ns (instructions) per eval_pdf and per sample.
    pub eval_pdf: (f64, f64),
    pub sample: (f64, f64),
}

/// Time eval_pdf and sample of each pair of [`CALL_PAIRS`] in each variant
/// over the plastic-like stack's queries.
pub fn mitsuba_calls(o: &Options, variants: &[&'static str]) -> Result<Vec<CallTiming>, String> {
    use crate::host::MitsubaBsdf;
    let qs = queries(&STACKS[0], o);
    let pairs = shuffled(&qs.pairs);
    let samples = shuffled(&qs.samples);
    let mut out = Vec::new();
    for &variant in variants {
        let wl = if variant.contains("spectral") { Vec4::new(450.0, 520.0, 600.0, 680.0) } else { Vec4::ZERO };
        for &(a, ax, b, bx) in CALL_PAIRS {
            let bsdfs = [MitsubaBsdf::load(variant, ax)?, MitsubaBsdf::load(variant, bx)?];
            let ctx = Context::default();
            let mut jobs: Vec<Job> = Vec::new();
            for m in &bsdfs {
                let (pairs, ctx) = (&pairs, ctx);
                jobs.push(Job {
                    call: Box::new(move |i| {
                        let (wi, wo) = pairs[i % pairs.len()];
                        let _ = black_box(m.eval_pdf(&ctx, black_box(wi), black_box(wo), wl));
                    }),
                    queries: pairs.len(),
                });
            }
            for m in &bsdfs {
                let (samples, ctx) = (&samples, ctx);
                jobs.push(Job {
                    call: Box::new(move |i| {
                        let (wi, u1, u2) = samples[i % samples.len()];
                        let _ = black_box(m.sample(&ctx, black_box(wi), u1, u2, wl));
                    }),
                    queries: samples.len(),
                });
            }
            let ns = time_side_by_side(&mut jobs, o.time_per_measurement, o.rounds);
            out.push(CallTiming { a, b, variant, eval_pdf: (ns[0], ns[1]), sample: (ns[2], ns[3]) });
        }
    }
    Ok(out)
}

pub fn calls_table(ts: &[CallTiming]) -> String {
    call_rows(
        "cost per call through Mitsuba's BSDF interface (this process, one thread, side by side, fastest of the rounds), ns:",
        ts,
    )
}

/// `title`, then a row per pair of [`CALL_PAIRS`]: A, B and A/B of eval_pdf
/// and of sample, and of both (ns or instructions per call).
fn call_rows(title: &str, ts: &[CallTiming]) -> String {
    let mut s = format!("{title}\n");
    let _ = writeln!(
        s,
        "{:<16} {:<30} {:<15} {:>9} {:>9} {:>6}   {:>9} {:>9} {:>6}   {:>6}",
        "variant", "A (lamina)", "B (Mitsuba)", "eval_pdf A", "B", "A/B", "sample A", "B", "A/B", "both"
    );
    for t in ts {
        let both = (t.eval_pdf.0 + t.sample.0) / (t.eval_pdf.1 + t.sample.1);
        let _ = writeln!(
            s,
            "{:<16} {:<30} {:<15} {:>9.1} {:>9.1} {:>6.3}   {:>9.1} {:>9.1} {:>6.3}   {:>6.3}",
            t.variant,
            t.a,
            t.b,
            t.eval_pdf.0,
            t.eval_pdf.1,
            t.eval_pdf.0 / t.eval_pdf.1,
            t.sample.0,
            t.sample.1,
            t.sample.0 / t.sample.1,
            both
        );
    }
    s
}

/// Error × time of one sampling mode.
#[derive(Clone, Debug)]
pub struct Efficiency {
    pub config: Config,
    /// The roughness of the coat and of roughplastic (GGX).
    pub alpha: f32,
    /// The camera ([`CAMERAS`]).
    pub view: &'static str,
    /// Mean squared error against the reference, over pixels and channels
    /// (the mean over the seeds' renders).
    pub mse: f64,
    /// Its standard error over the seeds (0 for one seed).
    pub mse_se: f64,
    /// Median render time, seconds.
    pub seconds: f64,
    /// Mean of the reference image.
    pub ref_mean: f64,
}

impl Efficiency {
    pub fn mse_time(&self) -> f64 {
        self.mse * self.seconds
    }

    /// This MSE ÷ `other`'s and the ratio's standard error (first order,
    /// the two independent).
    pub fn mse_ratio(&self, other: &Efficiency) -> (f64, f64) {
        let r = self.mse / other.mse;
        let rel = ((self.mse_se / self.mse).powi(2) + (other.mse_se / other.mse).powi(2)).sqrt();
        (r, r * rel)
    }
}

fn mse(a: &render::Image, b: &render::Image) -> f64 {
    let d = a.diff(b);
    d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64
}

/// MSE against a high-spp reference times render time, for the coat's two
/// sampling modes and roughplastic (scalar_rgb). The coat's reference is
/// rendered in local mode (both modes estimate the same image). The time is
/// the CPU time per sample of the same configuration in `timings` (the
/// longer timing renders, less disturbed), times the samples of the measured
/// renders; MSE × time is then the variance-times-cost figure of merit,
/// independent of the spp.
/// The roughnesses of the error × time part.
pub const EFFICIENCY_ALPHAS: [f32; 3] = [0.05, 0.2, 0.5];

/// The cameras of the error × time part: the bench scenes' own (the floor
/// seen at about 30–60° from its normal) and one 0.3 above the floor, which
/// sees it at 80–87° (the sphere at every angle in both).
pub const CAMERAS: [(&str, &str); 2] = [("normal", "0, 1.6, 3.4"), ("grazing", "0, 0.3, 3.4")];

/// Mean squared error at equal samples, against each material's own
/// reference, for the coat (both samplings) and roughplastic at each
/// roughness of [`EFFICIENCY_ALPHAS`] and each view of [`CAMERAS`]; times are
/// the CPU seconds per sample of the timing renders (GGX 0.2, the bench's
/// camera; the instruction counts differ by under 1 % across α).
pub fn mitsuba_efficiency(o: &MitsubaOptions, timings: &[PairTiming]) -> Result<Vec<Efficiency>, String> {
    let v = "scalar_rgb";
    let cpu_per_sample = |c: &Config| -> Option<f64> {
        let t = timings.iter().filter(|t| t.variant == v).find_map(|t| {
            if t.a.label == c.label {
                Some(median(t.a_cpu.clone()))
            } else if t.b.label == c.label {
                Some(median(t.b_cpu.clone()))
            } else {
                None
            }
        })?;
        Some(t / (o.res as f64 * o.res as f64 * o.spp as f64))
    };
    let samples = o.mse_res as f64 * o.mse_res as f64 * o.mse_spp as f64;
    let mut out = Vec::new();
    for alpha in EFFICIENCY_ALPHAS {
        for (view, origin) in CAMERAS {
            let extra = [("alpha", alpha.to_string()), ("origin", origin.to_string())];
            let reference = |c: &Config| render_config_with(c, &extra, v, o.mse_res, o.ref_spp, 200, &o.dir);
            let coat_ref = reference(&COAT_LOCAL)?.0;
            let plastic_ref = reference(&PLASTIC_MI)?.0;
            for (c, r) in [(COAT_LOCAL, &coat_ref), (COAT_GLOBAL, &coat_ref), (PLASTIC_MI, &plastic_ref)] {
                let mut errs = Vec::new();
                for k in 0..o.mse_reps {
                    let (img, _) = render_config_with(&c, &extra, v, o.mse_res, o.mse_spp, 1 + k as u32, &o.dir)?;
                    errs.push(mse(&img, r));
                }
                let (mean, se) = crate::slab::mean_se(&errs);
                out.push(Efficiency {
                    config: c,
                    alpha,
                    view,
                    mse: mean,
                    mse_se: if errs.len() > 1 { se } else { 0.0 },
                    seconds: cpu_per_sample(&c).map_or(f64::NAN, |t| t * samples),
                    ref_mean: r.mean(),
                });
            }
        }
    }
    Ok(out)
}

/// roughplastic's row at `e`'s α and view.
fn plastic_of<'a>(es: &'a [Efficiency], e: &Efficiency) -> Option<&'a Efficiency> {
    es.iter().find(|p| p.config.label == PLASTIC_MI.label && p.alpha == e.alpha && p.view == e.view)
}

pub fn efficiency_table(es: &[Efficiency], o: &MitsubaOptions) -> String {
    let mut s = format!(
        "error × time, scalar_rgb, {}×{} px, {} spp (MSE: mean of {} seeds, against {} spp references of the same material; time: CPU seconds per sample of the timing renders above × the samples); target: the coat (local) ≤ 1.0× roughplastic at every α and view:\n",
        o.mse_res, o.mse_res, o.mse_spp, o.mse_reps, o.ref_spp
    );
    let _ = writeln!(
        s,
        "{:<30} {:>5} {:<8} {:>20} {:>9} {:>12} {:>14} {:>10}",
        "mode", "alpha", "view", "MSE ± se", "CPU [s]", "MSE × time", "÷ roughplastic", "ref. mean"
    );
    let mut verdicts = Vec::new();
    for e in es {
        let ratio = plastic_of(es, e).map_or(f64::NAN, |p| e.mse_time() / p.mse_time());
        let _ = writeln!(
            s,
            "{:<30} {:>5} {:<8} {:>20} {:>9.3} {:>12.3e} {:>14.3} {:>10.4}",
            e.config.label,
            e.alpha,
            e.view,
            format!("{:.3e} ± {:.1e}", e.mse, e.mse_se),
            e.seconds,
            e.mse_time(),
            ratio,
            e.ref_mean
        );
        if e.config.label == COAT_LOCAL.label {
            verdicts.push(format!(
                "α {} {}: {:.3} ({})",
                e.alpha,
                e.view,
                ratio,
                if ratio <= 1.0 { "met" } else { "not met" }
            ));
        }
    }
    let _ = writeln!(s, "  MSE × time of the coat (local) ÷ roughplastic's: {}", verdicts.join(", "));
    s
}

/// Error × cost with the cost counted in instructions, where the same run
/// counted them: per α and view, the coat's MSE ÷ roughplastic's (the
/// efficiency renders) times the render_block instruction ratio of the same
/// pair at the same GGX α in scalar_rgb ([`InstructionCount`], counted from
/// the bench's camera only). The CPU seconds of [`efficiency_table`] swing
/// by ±15 % from run to run on a shared machine (two runs of the same main
/// put the coat's α 0.05 figure at 1.124 and 1.293); the instruction ratio
/// repeats to about 1e-6. Pairs without a comparable count are left out.
pub fn efficiency_by_instructions(es: &[Efficiency], counts: &[InstructionCount]) -> String {
    let mut s = String::from(
        "error × instructions, scalar_rgb (MSE ÷ roughplastic's from the table above, at equal samples; × the render_block instruction ratio of the pair at the same GGX α); target: the coat (local) ≤ 1.0:\n",
    );
    let _ = writeln!(
        s,
        "{:<30} {:>5} {:<8} {:>15} {:>14} {:>16}",
        "mode", "alpha", "view", "MSE ratio ± se", "instr. ratio", "product ± se"
    );
    let mut verdicts = Vec::new();
    for e in es.iter().filter(|e| e.config.label != PLASTIC_MI.label) {
        let Some(p) = plastic_of(es, e) else {
            continue;
        };
        let Some(c) = counts.iter().find(|c| {
            c.variant == "scalar_rgb"
                && c.a.label == e.config.label
                && c.b.label == PLASTIC_MI.label
                && c.distribution == "ggx"
                && c.alpha == e.alpha
                && c.comparable()
        }) else {
            continue;
        };
        let ((m, se), i) = (e.mse_ratio(p), c.ratio());
        let _ = writeln!(
            s,
            "{:<30} {:>5} {:<8} {:>15} {:>14.4} {:>16}",
            e.config.label,
            e.alpha,
            e.view,
            format!("{m:.3} ± {se:.3}"),
            i,
            format!("{:.3} ± {:.3}", m * i, se * i)
        );
        if e.config.label == COAT_LOCAL.label {
            // Not met only beyond twice the standard error of the seeds.
            let verdict = if m * i <= 1.0 {
                "met"
            } else if m * i - 2.0 * se * i <= 1.0 {
                "within 2 se of 1"
            } else {
                "not met"
            };
            verdicts.push(format!("α {} {}: {:.3} ± {:.3} ({verdict})", e.alpha, e.view, m * i, se * i));
        }
    }
    if verdicts.is_empty() {
        return String::new();
    }
    let _ = writeln!(s, "  MSE × instructions of the coat (local) ÷ roughplastic's: {}", verdicts.join(", "));
    s
}

// ---------------------------------------------------------------------------
// Instruction counts inside Mitsuba (valgrind's callgrind).

#[path = "callgrind.rs"]
pub mod callgrind;

/// How the instruction-count part renders: the bench scenes of [`INSTRUCTION_PAIRS`]
/// (same camera, lights and materials as the timing renders) at a small
/// size under callgrind, one render per configuration (the counts repeat
/// to about 1e-6 from run to run, so one is enough).
#[derive(Clone, Debug)]
pub struct InstructionOptions {
    /// The valgrind program ([`callgrind::valgrind_program`]).
    pub valgrind: PathBuf,
    pub variants: Vec<&'static str>,
    /// Microfacet distributions and roughnesses of every pair.
    pub distributions: Vec<&'static str>,
    pub alphas: Vec<f32>,
    /// Interior index of refraction of the coat and of roughplastic.
    pub eta: f32,
    pub res: u32,
    pub spp: u32,
    /// The path tracer's max_depth.
    pub max_depth: u32,
    /// Progress lines on stderr, one per render.
    pub progress: bool,
    /// Scratch folder for the scenes, images and callgrind profiles.
    pub dir: PathBuf,
    /// The `lamina` program whose hidden `call-loop` command the per-call
    /// counts run ([`call_loop`]).
    pub lamina: PathBuf,
    /// Count the per-call instructions too ([`call_instructions`]).
    pub per_call: bool,
}

impl Default for InstructionOptions {
    fn default() -> Self {
        Self {
            valgrind: callgrind::valgrind_program(),
            variants: vec!["scalar_rgb", "scalar_spectral"],
            distributions: vec!["ggx", "beckmann"],
            alphas: vec![0.05, 0.2, 0.5],
            eta: 1.49,
            res: 48,
            spp: 16,
            max_depth: 6,
            progress: true,
            dir: PathBuf::from("target/bench/callgrind"),
            lamina: std::env::current_exe().unwrap_or_else(|_| PathBuf::from("lamina")),
            per_call: true,
        }
    }
}

/// The function whose inclusive instruction count is a render's cost:
/// `SamplingIntegrator<…>::render_block`, which renders one image block (the
/// path tracer's samples, the sampler, the film's splats) and nothing of
/// start-up, scene loading, the materials' construction (the coat's tables)
/// or writing the image. Its callers add 0.1 % (the block loop, the thread
/// pool's task).
pub fn is_render_loop(name: &str) -> bool {
    name.contains("SamplingIntegrator<") && name.contains(">::render_block(")
}

/// Replace the value of every `name="<name>" value="…"` attribute pair of
/// `text`; an error unless there are `min..=max` of them.
fn set_value(text: &str, name: &str, value: &str, min: usize, max: usize) -> Result<String, String> {
    let key = format!(r#"name="{name}" value=""#);
    let n = text.matches(&key).count();
    if n < min || n > max {
        return Err(format!("the bench scene has {n} {name} values, expected {min} to {max}"));
    }
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find(&key) {
        let start = i + key.len();
        let end = start + rest[start..].find('"').ok_or("unterminated value in the bench scene")?;
        out.push_str(&rest[..start]);
        out.push_str(value);
        rest = &rest[end..];
    }
    out.push_str(rest);
    Ok(out)
}

/// The scene a configuration's instructions are counted in: its bench scene
/// (`scenes/bench_*.xml`) rewritten so that the material is on the sphere
/// only, on a floor of Mitsuba's `diffuse` (reflectance 0.5), the path
/// tracer's depth is `max_depth`, the coat's and roughplastic's `int_ior` is
/// `eta`, and the film writes PFM (Mitsuba 3.9.1's renderer hangs writing
/// EXR when given `-t`: OpenEXR's thread pool waits on a semaphore). An
/// error when the bench scene no longer has what this rewrites.
pub fn instruction_scene(c: &Config, o: &InstructionOptions) -> Result<String, String> {
    let path = render::scene(c.scene);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let text = set_value(&text, "max_depth", &o.max_depth.to_string(), 1, 1)?;
    let text = set_value(&text, "int_ior", &o.eta.to_string(), 0, 1)?;
    let film = r#"<string name="pixel_format" value="rgb"/>"#;
    if text.matches(film).count() != 1 {
        return Err(format!("{}: no single `{film}` to add the PFM format after", path.display()));
    }
    let text = text.replacen(film, &format!("{film}\n            <string name=\"file_format\" value=\"pfm\"/>"), 1);
    let floor = text.find(r#"<shape type="rectangle">"#).ok_or_else(|| format!("{}: no floor", path.display()))?;
    let reference = r#"<ref id="material"/>"#;
    let at = floor
        + text[floor..].find(reference).ok_or_else(|| format!("{}: the floor has no material", path.display()))?;
    Ok(format!(
        "{}<bsdf type=\"diffuse\"><rgb name=\"reflectance\" value=\"0.5\"/></bsdf>{}",
        &text[..at],
        &text[at + reference.len()..]
    ))
}

/// The renderer run under valgrind: the wheel's `mitsuba` executable (C++;
/// under valgrind the Python launcher of [`render::mitsuba_command`] would
/// also count the interpreter's start-up, though not inside render_block).
pub fn renderer_binary() -> PathBuf {
    let exe = crate::host::mitsuba_dir().join("mitsuba");
    if exe.is_file() {
        exe
    } else {
        render::mitsuba_command()
    }
}

/// The instruction counts of one pair in one variant, distribution and alpha.
#[derive(Clone, Debug)]
pub struct InstructionCount {
    pub a: Config,
    pub b: Config,
    pub variant: &'static str,
    pub distribution: &'static str,
    pub alpha: f32,
    /// Inclusive Ir of render_block, A and B.
    pub a_ir: u64,
    pub b_ir: u64,
    /// The sphere's BSDF calls in the same renders ([`bsdf_calls`]), A and B.
    pub a_calls: Vec<CallCost>,
    pub b_calls: Vec<CallCost>,
    /// Samples the render under valgrind logged as invalid (NaN or
    /// negative: Mitsuba's `Invalid sample value` warnings), A and B. Where
    /// either is non-zero the count includes Mitsuba's logging of them and
    /// the pair is not comparable ([`invalid_samples`]).
    pub a_invalid: usize,
    pub b_invalid: usize,
}

/// The `Invalid sample value` warnings in a render's log. Under valgrind on
/// an AMD EPYC, Mitsuba's own roughplastic with Beckmann in scalar_rgb
/// logged one for most samples (render_block 372 M instructions against
/// about 164 M, 215 M of them in `ImageBlock::put`'s logging) where the
/// same render natively logs none: valgrind's emulation of its table
/// construction's vector maths, not the material.
pub fn invalid_samples(log: &str) -> usize {
    log.matches("Invalid sample value").count()
}

impl InstructionCount {
    /// Whether both renders were clean (no invalid samples logged).
    pub fn comparable(&self) -> bool {
        self.a_invalid == 0 && self.b_invalid == 0
    }
}

/// One BSDF method's calls in a render's profile.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CallCost {
    /// The class whose method it is (`LaminaBSDF`, `RoughPlastic`, and
    /// `BSDF`: Mitsuba's base class, whose default `eval_pdf_sample` a
    /// built-in inherits).
    pub class: &'static str,
    pub method: &'static str,
    /// Calls from outside the method.
    pub calls: u64,
    /// Inclusive Ir of those calls and the method's own lines alone.
    pub ir: u64,
    pub own: u64,
}

impl CallCost {
    pub fn per_call(&self) -> f64 {
        self.ir as f64 / self.calls.max(1) as f64
    }
    pub fn own_per_call(&self) -> f64 {
        self.own as f64 / self.calls.max(1) as f64
    }
}

/// The BSDF methods a render's per-call figures are read for.
pub const BSDF_METHODS: [&str; 5] = ["eval_pdf_sample", "eval_pdf", "sample", "eval", "pdf"];

/// The Mitsuba class of a configuration's BSDF: lamina's adapter, or the
/// built-in's class.
pub fn bsdf_class(c: &Config) -> &'static str {
    match c.label {
        "roughplastic" => "RoughPlastic",
        "roughconductor" => "RoughConductor",
        _ => "LaminaBSDF",
    }
}

/// Instructions per call of each method of [`BSDF_METHODS`] of `class`
/// that the profile `text` calls (inclusive Ir ÷ calls), and of the base
/// class's `eval_pdf_sample` (`BSDF`; in a render of a built-in it is the
/// sphere's per-vertex call and the floor's, in a render of lamina the
/// floor's alone).
pub fn bsdf_calls(text: &str, class: &'static str) -> Vec<CallCost> {
    let mut out = Vec::new();
    let wanted = BSDF_METHODS.iter().map(|m| (class, *m)).chain([("BSDF", "eval_pdf_sample")]);
    for (class, method) in wanted {
        let (c, m) = (format!("::{class}<"), format!(">::{method}("));
        if let Ok(p) = callgrind::inclusive(text, Some("Ir"), &|n: &str| n.contains(&c) && n.contains(&m)) {
            if p.calls > 0 {
                out.push(CallCost { class, method, calls: p.calls, ir: p.inclusive, own: p.own });
            }
        }
    }
    out
}

/// Instructions per vertex of a render: the one `eval_pdf_sample` call
/// Mitsuba's path tracer makes per vertex. lamina's adapter implements it;
/// a built-in inherits BSDF's, whose own lines (per call, the floor's calls
/// included) call its `sample` and `eval_pdf`. With the parts: (total,
/// [(name, per call)]).
pub fn per_vertex(calls: &[CallCost], class: &str) -> Option<(f64, Vec<(String, f64)>)> {
    let find = |cl: &str, m: &str| calls.iter().find(|c| c.class == cl && c.method == m);
    if let Some(c) = find(class, "eval_pdf_sample") {
        return Some((c.per_call(), vec![]));
    }
    let (w, s, e) = (find("BSDF", "eval_pdf_sample")?, find(class, "sample")?, find(class, "eval_pdf")?);
    let parts = vec![
        ("BSDF::eval_pdf_sample's own".to_string(), w.own_per_call()),
        (format!("{class}::sample"), s.per_call()),
        (format!("{class}::eval_pdf"), e.per_call()),
    ];
    Some((parts.iter().map(|p| p.1).sum(), parts))
}

/// The per-call table: for each counted material (GGX 0.2), instructions
/// per path vertex in the render and what they are made of.
pub fn instruction_calls_table(counts: &[InstructionCount]) -> String {
    let mut s = String::from(
        "instructions per BSDF call in the same renders (inclusive Ir ÷ calls of the sphere's BSDF methods, GGX 0.2): per path vertex, the path tracer's one eval_pdf_sample call, which lamina's adapter implements and a built-in inherits from BSDF (its own lines, the floor's calls included, then the built-in's sample and eval_pdf):\n",
    );
    let _ = writeln!(s, "{:<16} {:<32} {:>9} {:>10}   made of", "variant", "material", "vertices", "Ir/vertex");
    let mut seen: Vec<(&str, &str)> = Vec::new();
    for c in counts.iter().filter(|c| c.distribution == "ggx" && c.alpha == 0.2) {
        for (cfg, calls) in [(&c.a, &c.a_calls), (&c.b, &c.b_calls)] {
            if seen.contains(&(cfg.label, c.variant)) {
                continue;
            }
            seen.push((cfg.label, c.variant));
            let class = bsdf_class(cfg);
            let Some((vertex, parts)) = per_vertex(calls, class) else {
                let _ = writeln!(
                    s,
                    "{:<16} {:<32} {:>9} {:>10}   (no eval_pdf_sample in the profile)",
                    c.variant, cfg.label, "—", "—"
                );
                continue;
            };
            let find = |m: &str| calls.iter().find(|x| x.class == class && x.method == m);
            let n = find("eval_pdf_sample").or_else(|| find("sample")).map_or(0, |x| x.calls);
            let made_of = if parts.is_empty() {
                format!("{class}::eval_pdf_sample")
            } else {
                parts.iter().map(|(k, v)| format!("{k} {v:.1}")).collect::<Vec<_>>().join(" + ")
            };
            let _ = writeln!(s, "{:<16} {:<32} {:>9} {:>10.1}   {made_of}", c.variant, cfg.label, n, vertex);
        }
    }
    s
}

impl InstructionCount {
    pub fn ratio(&self) -> f64 {
        self.a_ir as f64 / self.b_ir as f64
    }
}

/// Count one configuration: render it once under callgrind, one thread.
pub fn count_config(
    c: &Config,
    variant: &str,
    distribution: &str,
    alpha: f32,
    o: &InstructionOptions,
) -> Result<(callgrind::Run, Vec<CallCost>), String> {
    let plugins = crate::host::plugin_dir().ok_or("lamina plugin folder not found (build first)")?;
    std::fs::create_dir_all(&o.dir).map_err(|e| format!("{}: {e}", o.dir.display()))?;
    let scene = o.dir.join(format!("instructions_{}", c.scene));
    std::fs::write(&scene, instruction_scene(c, o)?).map_err(|e| format!("{}: {e}", scene.display()))?;
    let tag: String = format!("{}_{variant}_{distribution}_{alpha}", c.label)
        .chars()
        .map(|ch| if ch.is_ascii_alphanumeric() || ch == '.' { ch } else { '_' })
        .collect();
    let mut args: Vec<std::ffi::OsString> = ["-m", variant, "-t", "1", "-a"].iter().map(Into::into).collect();
    args.push(plugins.into());
    args.push("-o".into());
    args.push(o.dir.join(format!("{tag}.pfm")).into());
    let mut d: Vec<(&str, String)> = c.params.iter().map(|&(k, v)| (k, v.to_string())).collect();
    d.push(("distribution", distribution.to_string()));
    d.push(("alpha", alpha.to_string()));
    d.push(("res", o.res.to_string()));
    d.push(("spp", o.spp.to_string()));
    d.push(("seed", "0".to_string()));
    for (k, v) in d {
        args.push("-D".into());
        args.push(format!("{k}={v}").into());
    }
    args.push(scene.into());
    let profile = o.dir.join(format!("{tag}.callgrind"));
    let run = callgrind::run(&o.valgrind, &renderer_binary(), &args, &profile, &is_render_loop)?;
    if run.profile.calls == 0 || !run.log.contains("Rendering finished") {
        return Err(format!("{}: no render_block call under callgrind:\n{}", c.label, run.log));
    }
    let text = std::fs::read_to_string(&profile).map_err(|e| format!("{}: {e}", profile.display()))?;
    Ok((run, bsdf_calls(&text, bsdf_class(c))))
}

/// Count every pair of [`INSTRUCTION_PAIRS`] in the options' variants,
/// distributions and alphas (each configuration rendered once;
/// roughplastic's count is shared by the coat's three configurations).
pub fn mitsuba_instructions(o: &InstructionOptions) -> Result<Vec<InstructionCount>, String> {
    type Counted = (u64, Vec<CallCost>, usize);
    let mut cache: HashMap<String, Counted> = HashMap::new();
    let mut count = |c: &Config, variant: &str, dist: &str, alpha: f32| -> Result<Counted, String> {
        let key = format!("{}|{variant}|{dist}|{alpha}", c.label);
        if let Some(hit) = cache.get(&key) {
            return Ok(hit.clone());
        }
        let (run, calls) = count_config(c, variant, dist, alpha, o)?;
        if o.progress {
            eprintln!(
                "callgrind: {variant} {} {dist} {alpha}: {} Ir in render_block ({} calls; {} Ir in all), {:.1} s",
                c.label, run.profile.inclusive, run.profile.calls, run.profile.total, run.seconds
            );
        }
        let invalid = invalid_samples(&run.log);
        cache.insert(key, (run.profile.inclusive, calls.clone(), invalid));
        Ok((run.profile.inclusive, calls, invalid))
    };
    let mut out = Vec::new();
    for (a, b, variants) in INSTRUCTION_PAIRS {
        for &variant in variants.iter().filter(|v| o.variants.contains(v)) {
            for &distribution in &o.distributions {
                for &alpha in &o.alphas {
                    let (a_ir, a_calls, a_invalid) = count(a, variant, distribution, alpha)?;
                    let (b_ir, b_calls, b_invalid) = count(b, variant, distribution, alpha)?;
                    out.push(InstructionCount {
                        a: *a,
                        b: *b,
                        variant,
                        distribution,
                        alpha,
                        a_ir,
                        b_ir,
                        a_calls,
                        b_calls,
                        a_invalid,
                        b_invalid,
                    });
                }
            }
        }
    }
    Ok(out)
}

pub fn instructions_table(counts: &[InstructionCount], o: &InstructionOptions, version: &str) -> String {
    let mut s = format!(
        "instructions inside Mitsuba ({version} callgrind; inclusive instruction count (Ir) of SamplingIntegrator::render_block: the render loop without start-up, scene loading, material construction or writing the image), {}×{} px, {} spp, path tracer depth {}, one thread (-t 1), the material on the sphere over a diffuse floor, constant and directional light, int_ior {}, seed 0; one render each (counts repeat to about 1e-6):\n",
        o.res, o.res, o.spp, o.max_depth, o.eta
    );
    let _ = writeln!(
        s,
        "{:<16} {:<32} {:<15} {:<9} {:>5} {:>12} {:>12} {:>7}",
        "variant", "A (lamina)", "B (Mitsuba)", "distrib.", "alpha", "A Ir [M]", "B Ir [M]", "A/B"
    );
    for c in counts {
        let mut note = String::new();
        for (side, n) in [("A", c.a_invalid), ("B", c.b_invalid)] {
            if n > 0 {
                note += &format!("  {side}: {n} invalid samples logged under valgrind, not comparable");
            }
        }
        let _ = writeln!(
            s,
            "{:<16} {:<32} {:<15} {:<9} {:>5} {:>12.3} {:>12.3} {:>7.4}{note}",
            c.variant,
            c.a.label,
            c.b.label,
            c.distribution,
            c.alpha,
            c.a_ir as f64 * 1e-6,
            c.b_ir as f64 * 1e-6,
            c.ratio()
        );
    }
    if counts.iter().any(|c| !c.comparable()) {
        s += "(a render that logs invalid samples under valgrind, NaN or negative, pays for Mitsuba's logging of each inside render_block: where the same render natively logs none it is valgrind's emulation, not the material; lamina bench --parts mitsuba times the native renders)\n";
    }
    s
}

/// The instruction-count part: the table, or, where valgrind is missing,
/// the message saying so and how to install it (not an error: the rest of
/// the bench runs). Also returns the counts, when measured.
pub fn instructions_part(o: &InstructionOptions) -> Result<(String, Option<Vec<InstructionCount>>), String> {
    let version = match callgrind::valgrind_version(&o.valgrind) {
        Ok(v) => v,
        Err(e) => return Ok((format!("instruction counts skipped: {e}\n"), None)),
    };
    let t = Instant::now();
    let counts = mitsuba_instructions(o)?;
    let mut s = instructions_table(&counts, o, &version);
    let _ = writeln!(s, "({} pairs counted in {:.0} s)\n", counts.len(), t.elapsed().as_secs_f64());
    s += &instruction_calls_table(&counts);
    if o.per_call {
        s += "\n";
        s += &call_instructions_table(&call_instructions(o)?);
    }
    Ok((s, Some(counts)))
}

/// How many times [`call_loop`] repeats its queries: about 2,300 calls of
/// each method per BSDF (288 direction pairs and 384 samples a pass).
pub const CALL_LOOP_PASSES: usize = 6;

/// The per-call workload counted under callgrind, run in a process of its
/// own (`lamina call-loop VARIANT PAIR`, hidden): both BSDFs of
/// [`CALL_PAIRS`]`[pair]` loaded in `variant`, then each one's `eval_pdf`
/// over the per-call timing's direction pairs and its `sample` over its
/// samples, [`CALL_LOOP_PASSES`] times, the same queries as the timed
/// per-call table.
pub fn call_loop(variant: &str, pair: usize) -> Result<(), String> {
    use crate::host::MitsubaBsdf;
    let &(_, ax, _, bx) = CALL_PAIRS.get(pair).ok_or_else(|| format!("no call pair {pair}"))?;
    let qs = queries(&STACKS[0], &Options::default());
    let wl = if variant.contains("spectral") { Vec4::new(450.0, 520.0, 600.0, 680.0) } else { Vec4::ZERO };
    let ctx = Context::default();
    for xml in [ax, bx] {
        let m = MitsubaBsdf::load(variant, xml)?;
        for _ in 0..CALL_LOOP_PASSES {
            for &(wi, wo) in &qs.pairs {
                let _ = black_box(m.eval_pdf(&ctx, black_box(wi), black_box(wo), wl));
            }
            for &(wi, u1, u2) in &qs.samples {
                let _ = black_box(m.sample(&ctx, black_box(wi), u1, u2, wl));
            }
        }
    }
    Ok(())
}

/// Instructions per call through Mitsuba's BSDF interface of one pair of
/// [`CALL_PAIRS`] in one variant: inclusive Ir ÷ calls of each BSDF's
/// `eval_pdf` and `sample` (lamina's adapter `LaminaBSDF`, the built-in's
/// class), counted in one [`call_loop`] process; a [`CallTiming`] whose
/// figures are instructions, not ns.
pub type CallInstructions = CallTiming;

impl CallTiming {
    /// Issue #15's per-call target of the eval_pdf ratio: the coat 1.2× roughplastic's
    /// in RGB and 1.5× in spectral, torrancesparrow 1.0× roughconductor's.
    pub fn eval_pdf_target(&self) -> f64 {
        match (self.b, self.variant.contains("spectral")) {
            ("roughplastic", false) => 1.2,
            ("roughplastic", true) => 1.5,
            _ => 1.0,
        }
    }
}

/// The Mitsuba class of a [`CALL_PAIRS`] BSDF by its label.
fn call_class(label: &str) -> &'static str {
    match label {
        "roughplastic" => "RoughPlastic",
        "roughconductor" => "RoughConductor",
        _ => "LaminaBSDF",
    }
}

/// Count every pair of [`CALL_PAIRS`] in the options' variants: one
/// [`call_loop`] process of `lamina` (the program `o.lamina`) each under callgrind.
pub fn call_instructions(o: &InstructionOptions) -> Result<Vec<CallInstructions>, String> {
    let mut out = Vec::new();
    for &variant in &o.variants {
        for (i, &(a, _, b, _)) in CALL_PAIRS.iter().enumerate() {
            let tag: String = format!("calls_{variant}_{a}")
                .chars()
                .map(|ch| if ch.is_ascii_alphanumeric() { ch } else { '_' })
                .collect();
            let profile = o.dir.join(format!("{tag}.callgrind"));
            let args: Vec<std::ffi::OsString> = vec!["call-loop".into(), variant.into(), i.to_string().into()];
            let (ca, cb) = (call_class(a), call_class(b));
            let (sa, sb) = (format!("::{ca}<"), format!("::{cb}<"));
            let selected = |n: &str| n.contains(&sa) || n.contains(&sb);
            let run = callgrind::run(&o.valgrind, &o.lamina, &args, &profile, &selected)?;
            let text = std::fs::read_to_string(&profile).map_err(|e| format!("{}: {e}", profile.display()))?;
            let per = |class: &'static str, method: &str| -> Result<f64, String> {
                bsdf_calls(&text, class)
                    .iter()
                    .find(|c| c.class == class && c.method == method)
                    .map(CallCost::per_call)
                    .ok_or_else(|| format!("{variant} {class}::{method}: not called in the call loop"))
            };
            if o.progress {
                eprintln!("callgrind: {variant} per call, {a} and {b}: {:.1} s", run.seconds);
            }
            out.push(CallInstructions {
                variant,
                a,
                b,
                eval_pdf: (per(ca, "eval_pdf")?, per(cb, "eval_pdf")?),
                sample: (per(ca, "sample")?, per(cb, "sample")?),
            });
        }
    }
    Ok(out)
}

/// The per-call instruction table, with issue #15's eval_pdf targets.
pub fn call_instructions_table(cs: &[CallInstructions]) -> String {
    let mut s = call_rows(
        &format!("instructions per call through Mitsuba's BSDF interface (callgrind, inclusive Ir ÷ calls of each BSDF's method; the per-call timing's queries, {CALL_LOOP_PASSES} passes, GGX 0.2):"),
        cs,
    );
    for c in cs {
        let r = c.eval_pdf.0 / c.eval_pdf.1;
        let t = c.eval_pdf_target();
        let verdict = if r <= t { "met" } else { "not met" };
        let _ = writeln!(s, "  {:<16} {} / {}: eval_pdf {r:.3} (target ≤ {t}: {verdict})", c.variant, c.a, c.b);
    }
    s
}

/// The speed goals (lamina no costlier than Mitsuba's built-in) of every
/// pair at GGX 0.2 (the timing renders' material): the median CPU- and
/// wall-time ratios of the timing renders where measured, and the
/// instruction-count ratio where counted; the verdict follows the
/// instruction count when there is one (the time ratios swing by ±15 % on a
/// shared machine), else the CPU time.
pub fn speed_goals(timings: Option<&[PairTiming]>, counts: Option<&[InstructionCount]>) -> String {
    let mut rows: Vec<(&'static str, Config, Config)> = Vec::new();
    for (a, b, variants) in INSTRUCTION_PAIRS {
        for &v in variants.iter() {
            let timed = timings.is_some_and(|t| t.iter().any(|t| t.variant == v && t.a.label == a.label));
            let counted = counts.is_some_and(|c| c.iter().any(|c| c.variant == v && c.a.label == a.label));
            if (timed && a.label != COAT_GLOBAL.label) || counted {
                rows.push((v, *a, *b));
            }
        }
    }
    let basis = if counts.is_some() { "instruction counts" } else { "median of the per-repetition CPU-time ratios" };
    let mut s = format!("\nspeed goals (same run; verdict by the {basis}):\n");
    for (v, a, b) in rows {
        let mut figures = Vec::new();
        let timing = timings.and_then(|t| t.iter().find(|t| t.variant == v && t.a.label == a.label));
        if let Some(t) = timing {
            figures.push(format!("CPU {:.3}, wall {:.3}", t.cpu_ratio(), t.wall_ratio()));
        }
        let count = counts.and_then(|c| {
            c.iter().find(|c| c.variant == v && c.a.label == a.label && c.distribution == "ggx" && c.alpha == 0.2)
        });
        if let Some(c) = count {
            figures.push(format!("instructions {:.4} (GGX 0.2)", c.ratio()));
        }
        // A pair that logged invalid samples under valgrind is judged by
        // the CPU time, as where valgrind is missing.
        let counted = count.is_some();
        let count = count.filter(|c| c.comparable());
        let verdict = match (count, timing) {
            (Some(c), _) => {
                if c.ratio() <= 1.0 {
                    "no more instructions: met"
                } else {
                    "more instructions: not met"
                }
            }
            (None, Some(t)) => {
                if t.cpu_ratio() <= 1.0 {
                    "no slower: met"
                } else {
                    "slower: not met"
                }
            }
            (None, None) if counted => "invalid samples under valgrind: no verdict",
            (None, None) => continue,
        };
        let _ = writeln!(s, "  {:<16} {} / {}: {} ({verdict})", v, a.label, b.label, figures.join(", "));
    }
    s
}

// ---------------------------------------------------------------------------
// The LLVM variants.

/// One row of the LLVM part: a lamina material and its built-in twin, each
/// in a scalar variant and the matching LLVM one.
#[derive(Clone, Debug)]
pub struct LlvmTiming {
    pub a: Config,
    pub b: Config,
    pub scalar: &'static str,
    pub llvm: &'static str,
    /// Median render seconds (Mitsuba's own "Rendering finished" figure):
    /// A in the scalar variant, A and B in the LLVM variant's symbolic
    /// (default) mode and in its evaluated mode.
    pub a_scalar: f64,
    pub a_llvm: f64,
    pub b_llvm: f64,
    pub a_evaluated: f64,
    pub b_evaluated: f64,
}

/// Render times in Mitsuba's LLVM variants beside the scalar ones: each
/// pair of [`PAIRS`] with a default-mode row, in `o.res`² at `o.spp`,
/// `o.reps` repetitions (the configurations interleaved), after one warm-up
/// render of each that fills Dr.Jit's kernel cache, so that the figures are
/// the render and not the compilation of its kernels.
pub fn llvm_timings(o: &MitsubaOptions) -> Result<Vec<LlvmTiming>, String> {
    use render::EVALUATED;
    let mut out = Vec::new();
    let pairs = [(COAT_LOCAL, PLASTIC_MI), (TS, RC)];
    for (a, b) in pairs {
        for (scalar, llvm) in [("scalar_rgb", "llvm_ad_rgb"), ("scalar_spectral", "llvm_ad_spectral")] {
            if !o.variants.contains(&scalar) {
                continue;
            }
            let evaluated = format!("{llvm}{EVALUATED}");
            let runs: [(&Config, &str); 5] =
                [(&a, scalar), (&a, llvm), (&b, llvm), (&a, evaluated.as_str()), (&b, evaluated.as_str())];
            let mut times: Vec<Vec<f64>> = vec![Vec::new(); runs.len()];
            // Warm-up at the measured size: Dr.Jit's kernels depend on it.
            for (c, v) in runs {
                render_config(c, v, o.res, o.spp, 0, &o.dir)?;
            }
            for rep in 0..o.reps {
                for (k, (c, v)) in runs.iter().enumerate() {
                    let (_, t) = render_config(c, v, o.res, o.spp, rep as u32, &o.dir)?;
                    times[k].push(t.render.as_secs_f64());
                }
            }
            let m: Vec<f64> = times.into_iter().map(median).collect();
            out.push(LlvmTiming {
                a,
                b,
                scalar,
                llvm,
                a_scalar: m[0],
                a_llvm: m[1],
                b_llvm: m[2],
                a_evaluated: m[3],
                b_evaluated: m[4],
            });
        }
    }
    Ok(out)
}

pub fn llvm_table(ts: &[LlvmTiming], o: &MitsubaOptions) -> String {
    let mut s = format!(
        "LLVM variants, {}×{} px, {} spp, path tracer depth 5, median render seconds over {} repetitions after a warm-up \
         render (kernels cached); symbolic: Mitsuba's default mode, evaluated: `mitsuba -W -W`; targets: lamina in the \
         LLVM variant's default mode no slower than in the scalar one, and within 2× of the built-in in the same mode:\n",
        o.res, o.res, o.spp, o.reps
    );
    let _ = writeln!(
        s,
        "{:<18} {:<32} {:<15} {:>8} {:>8} {:>8} {:>9} {:>9} {:>10} {:>10} {:>12}",
        "variant",
        "A (lamina)",
        "B (Mitsuba)",
        "A scalar",
        "A llvm",
        "B llvm",
        "A eval.",
        "B eval.",
        "llvm/scal.",
        "A/B llvm",
        "A/B eval."
    );
    for t in ts {
        let (r1, r2) = (t.a_llvm / t.a_scalar, t.a_llvm / t.b_llvm);
        let verdict = |x: f64, bound: f64| if x <= bound { "met" } else { "MISSED" };
        let _ = writeln!(
            s,
            "{:<18} {:<32} {:<15} {:>8.3} {:>8.3} {:>8.3} {:>9.3} {:>9.3} {:>5.2} {:<4} {:>5.2} {:<6} {:>7.2}",
            t.llvm,
            t.a.label,
            t.b.label,
            t.a_scalar,
            t.a_llvm,
            t.b_llvm,
            t.a_evaluated,
            t.b_evaluated,
            r1,
            verdict(r1, 1.0),
            r2,
            verdict(r2, 2.0),
            t.a_evaluated / t.b_evaluated
        );
    }
    s
}

// ---------------------------------------------------------------------------
// The whole run.

/// Run everything, printing as it goes; returns the full text printed.
/// Which parts of the benchmark to run.
#[derive(Clone, Copy, Debug)]
pub struct Parts {
    pub ladder: bool,
    pub effects: bool,
    pub mitsuba: bool,
    /// The ladder's closed forms and the walk against the geometric slab
    /// (`lamina slab`) on the same stacks and incident angles.
    pub slab: bool,
    /// Instruction counts of the Mitsuba pairs under callgrind.
    pub instructions: bool,
    /// Render times in Mitsuba's LLVM variants (issue #14).
    pub llvm: bool,
}

/// The slab part: every closed-form rung and the walk (N = 16) measured
/// against the slab built from Mitsuba's geometry, at the stacks' incident
/// angles, in albedo and in the two caps (src/slab.rs). Returns the slab's
/// table and a summary: per stack and rung the largest |d| in albedo and in
/// lobe values, and how many rows miss the issue's targets (a miss: |d| − 2
/// se beyond the target).
pub fn slab_part(stacks: &[BenchStack], spp: u32) -> Result<String, String> {
    use crate::slab::{self, StackSpec};
    let specs: Vec<StackSpec> = stacks
        .iter()
        .map(|s| StackSpec { views: Some(s.wi_deg.to_vec()), ..StackSpec::new(s.id, s.title, s.json) })
        .collect();
    let o = slab::Options { spp, progress: true, ..slab::Options::default() };
    let rows = slab::measure(&specs, &o)?;
    let mut out = slab::table(&rows);
    let _ = writeln!(
        out,
        "\nagainst the slab (largest |d| over the stack's angles; misses: rows beyond the target by 2 se):"
    );
    let _ = writeln!(out, "{:<18} {:<11} {:>12} {:>12} {:>8}", "stack", "rung", "albedo |d|", "lobe |d|", "misses");
    for s in stacks {
        for renderer in ["published", "lossless", "physical", "walk"] {
            let mine: Vec<_> =
                rows.iter().filter(|r| r.stack == s.id).filter_map(|r| r.diff(renderer).map(|d| (r, d))).collect();
            let worst = |albedo: bool| {
                mine.iter()
                    .filter(|(r, d)| (r.measure == "albedo") == albedo && d.rel.is_finite())
                    .map(|(_, d)| d.rel.abs())
                    .fold(0.0f64, f64::max)
            };
            let misses = mine.iter().filter(|(_, d)| d.miss).count();
            let label = if renderer == "walk" { format!("walk N={}", o.nsamples) } else { renderer.to_string() };
            let _ = writeln!(
                out,
                "{:<18} {:<11} {:>11.2}% {:>11.2}% {:>4} / {}",
                s.id,
                label,
                100.0 * worst(true),
                100.0 * worst(false),
                misses,
                mine.len()
            );
        }
    }
    Ok(out)
}

pub fn run(
    stacks: &[BenchStack],
    o: &Options,
    plot: &Path,
    parts: Parts,
    mitsuba: &MitsubaOptions,
    instructions: &InstructionOptions,
) -> Result<String, String> {
    let mut text = String::new();
    let mut say = |s: &str| {
        print!("{s}");
        text.push_str(s);
    };
    let start = Instant::now();
    say(&format!(
        "lamina bench: {} stacks; grid {} incident angles × {}×{} outgoing directions, {} sampled directions per angle for the albedo; rungs timed single-threaded, side by side, fastest of {} rounds of {} ms each\n\n",
        stacks.len(),
        stacks.first().map_or(0, |s| s.wi_deg.len()),
        o.n_theta,
        o.n_phi,
        o.albedo_samples,
        o.rounds,
        o.time_per_measurement.as_millis()
    ));
    if parts.ladder {
        let mut ladders = Vec::new();
        for s in stacks {
            say(&format!("{}: {}; θi = {:?}°\n", s.id, s.title, s.wi_deg));
            ladders.push(ladder(s, o));
        }
        say("\n");
        say(&ladder_table(&ladders));
        write_plot(&ladders, plot)?;
        say(&format!("wrote {}\n\n", plot.display()));
    }
    if parts.slab {
        say(&slab_part(stacks, 2048)?);
        say("\n");
    }
    if parts.effects {
        let rows = effects(o);
        let tir = tir_term(o);
        say(&effects_table(&rows, &tir));
        say("\n");
        say(&layer_table(&layer_costs(o)));
    }
    let mut timings = None;
    let mut efficiencies = None;
    if parts.mitsuba {
        let m = mitsuba;
        say("\n");
        say(&calls_table(&mitsuba_calls(o, &m.variants)?));
        say("\n");
        let t = mitsuba_timings(m)?;
        say(&timings_table(&t, m));
        let e = mitsuba_efficiency(m, &t)?;
        say("\n");
        say(&efficiency_table(&e, m));
        timings = Some(t);
        efficiencies = Some(e);
    }
    if parts.llvm {
        say("\n");
        say(&llvm_table(&llvm_timings(mitsuba)?, mitsuba));
    }
    let mut counts = None;
    if parts.instructions {
        let (text, c) = instructions_part(instructions)?;
        say("\n");
        say(&text);
        counts = c;
    }
    if let (Some(e), Some(c)) = (&efficiencies, &counts) {
        let t = efficiency_by_instructions(e, c);
        if !t.is_empty() {
            say("\n");
            say(&t);
        }
    }
    if timings.is_some() || counts.is_some() {
        say(&speed_goals(timings.as_deref(), counts.as_deref()));
    }
    say(&format!("\ntotal {:.0} s\n", start.elapsed().as_secs_f64()));
    Ok(text)
}
