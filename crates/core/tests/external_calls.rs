//! How often one query of a coat calls its external (host) base, with which
//! context, and whether a replay of the query gives the query: what the
//! Mitsuba shim's LLVM variants rely on.
//!
//! In `llvm_ad_*` a nested Mitsuba BSDF is a Dr.Jit BSDF that cannot be
//! called from inside the native packet call, so the shim replays each query
//! over a fixed number of rounds; each round answers the calls earlier
//! rounds recorded and records the first other eval_pdf and the first other
//! sample (crates/mitsuba/plugins.cpp, `external_rounds`, `Replay`;
//! docs/llvm.md#nested-mitsuba-bsdfs).
//!
//! The first test counts the calls: eval, pdf and eval_pdf at most 1;
//! sample at most 2 over any number of layers (the base's sample, then the
//! whole stack's eval_pdf at the sampled direction, for the weight: a stack
//! weights its sample once, at the top); eval_pdf_sample at most 3 (1 and
//! 2 without a layer). It also checks the context of
//! every call against the one the shim evaluates the base with: the
//! coat's, the component index shifted by one per layer (`inner_context`
//! of coating.rs), L counted as the shim does, from the components. The
//! per-query albedo (`HostBsdf::albedo`) is answered without a round (it
//! does not depend on the directions) and is not counted.
//!
//! The second runs the shim's algorithm itself in Rust: each query replayed
//! over its rounds (eval_pdf 1; sample and eval_pdf_sample 2, 1 without a
//! layer: the eval part's call and the base's sample share the first round) must miss no
//! call in the last run and give bit for bit what the query calling its
//! base directly gives — lamina's computation depends on nothing but its
//! inputs and those answers — and the rounds must be reached. A change to
//! the coat's code that calls its base more often, in another order or with
//! another context fails here before it makes the LLVM variants wrong.
//!
//! The random walk (`mode = "reference"`) calls its base per scattering
//! event, without a bound; the shim rejects it over a nested Mitsuba BSDF in
//! the LLVM variants, and the last test shows why.

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::{flags, Context, Sample, TransportMode};
use lamina_core::material::{ColorMode, Material, Query};
use lamina_core::models::external::{External, HostBsdf, HostQuery};
use lamina_core::spectrum::Spectrum;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

/// What kind of lobe the host's BSDF has.
#[derive(Clone, Copy, Debug)]
enum Lobe {
    Diffuse,
    Glossy,
    Mirror,
}

/// A host BSDF that counts its calls and records their contexts.
#[derive(Debug)]
struct Counting {
    lobe: Lobe,
    calls: AtomicU32,
    contexts: Mutex<Vec<Context>>,
    per_query_albedo: bool,
}

impl Counting {
    fn note(&self, ctx: &Context) {
        self.calls.fetch_add(1, Ordering::Relaxed);
        self.contexts.lock().unwrap().push(*ctx);
    }
    fn take(&self) -> (u32, Vec<Context>) {
        (self.calls.swap(0, Ordering::Relaxed), std::mem::take(&mut *self.contexts.lock().unwrap()))
    }
}

fn glossy_value(wi: Vec3, wo: Vec3) -> f32 {
    let r = Vec3::new(-wi.x, -wi.y, wi.z);
    let c = r.dot(wo).max(0.0);
    6.0 / std::f32::consts::TAU * c.powi(5) * wo.z.max(0.0) * 0.8
}

impl HostBsdf for Counting {
    fn eval_pdf(&self, _q: &HostQuery, ctx: &Context, wi: Vec3, wo: Vec3) -> Option<(Spectrum, f32)> {
        self.note(ctx);
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Some((Vec4::ZERO, 0.0));
        }
        match self.lobe {
            Lobe::Diffuse => Some((Vec4::splat(0.7 * wo.z / std::f32::consts::PI), wo.z / std::f32::consts::PI)),
            Lobe::Glossy => {
                let v = glossy_value(wi, wo);
                Some((Vec4::splat(v), v / 0.8))
            }
            Lobe::Mirror => Some((Vec4::ZERO, 0.0)),
        }
    }

    fn sample(&self, _q: &HostQuery, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        self.note(ctx);
        if wi.z <= 0.0 || u1 > 0.97 {
            return None; // some failures, as a real BSDF has
        }
        let (wo, kind) = match self.lobe {
            Lobe::Mirror => (Vec3::new(-wi.x, -wi.y, wi.z), flags::DELTA_REFLECTION),
            _ => {
                let r = u2.x.sqrt();
                let phi = std::f32::consts::TAU * u2.y;
                let wo = Vec3::new(r * phi.cos(), r * phi.sin(), (1.0 - u2.x).max(0.0).sqrt());
                (
                    wo,
                    if matches!(self.lobe, Lobe::Diffuse) {
                        flags::DIFFUSE_REFLECTION
                    } else {
                        flags::GLOSSY_REFLECTION
                    },
                )
            }
        };
        let pdf = if kind == flags::DELTA_REFLECTION { 1.0 } else { wo.z / std::f32::consts::PI };
        if pdf <= 0.0 {
            return None;
        }
        Some(Sample { wo, pdf, eta: 1.0, weight: Vec4::splat(0.7), sampled_type: kind, sampled_component: 0 })
    }

    fn albedo(&self, _q: &HostQuery, _ctx: &Context) -> Option<Spectrum> {
        self.per_query_albedo.then_some(Vec4::splat(0.7))
    }
}

fn host(lobe: Lobe, per_query_albedo: bool) -> (Arc<Counting>, External) {
    let h = Arc::new(Counting { lobe, calls: AtomicU32::new(0), contexts: Mutex::new(Vec::new()), per_query_albedo });
    let (components, diffuse_fraction) = match lobe {
        Lobe::Diffuse => (vec![flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE], 1.0),
        Lobe::Glossy => (vec![flags::GLOSSY_REFLECTION | flags::FRONT_SIDE], 0.0),
        Lobe::Mirror => (vec![flags::DELTA_REFLECTION | flags::FRONT_SIDE], 0.0),
    };
    let e = External { host: h.clone(), components, albedo: Vec4::splat(0.7), diffuse_fraction };
    (h, e)
}

/// The coats: one layer of each kind, then stacks of two and three.
fn coats() -> Vec<String> {
    let mut layers = Vec::new();
    for alpha in ["0.02", "0.1", "0.4"] {
        for dist in ["beckmann", "ggx"] {
            layers.push(format!(r#""type":"roughcoating","distribution":"{dist}","alpha":{alpha}"#));
        }
    }
    layers.push(r#""type":"coating""#.to_string());
    layers.push(r#""type":"roughcoating","alpha":0.2,"sigma_a":0.4,"thickness":2"#.to_string());
    layers.push(r#""type":"coating","int_ior":1.0,"ext_ior":1.0,"sigma_a":0.3"#.to_string()); // index-matched
    layers.push(r#""type":"roughcoating","alpha":0.3,"int_ior":1.2,"ext_ior":1.6"#.to_string()); // eta < 1
    let mut out = Vec::new();
    for l in &layers {
        for opts in [
            "",
            r#","sampling":"global""#,
            r#","form":"lossless""#,
            r#","form":"published""#,
            r#","specular_reflectance":0.5"#,
        ] {
            out.push(format!("{{{l}{opts},\"base\":{{\"type\":\"external\",\"index\":0}}}}"));
        }
    }
    let inner =
        r#"{"type":"roughcoating","alpha":0.15,"int_ior":1.8,"ext_ior":1.5,"base":{"type":"external","index":0}}"#;
    out.push(format!(r#"{{"type":"roughcoating","alpha":0.1,"base":{inner}}}"#));
    out.push(format!(r#"{{"type":"coating","base":{inner}}}"#));
    out.push(format!(r#"{{"type":"coating","form":"lossless","base":{inner}}}"#));
    // An index-matched coat without absorption vanishes from the stack.
    out.push(format!(r#"{{"type":"coating","int_ior":1.0,"ext_ior":1.0,"base":{inner}}}"#));
    out.push(r#"{"type":"coating","int_ior":1.0,"ext_ior":1.0,"base":{"type":"external","index":0}}"#.to_string());
    out.push(format!(
        r#"{{"type":"roughcoating","alpha":0.05,"base":{{"type":"coating","int_ior":1.3,"base":{inner}}}}}"#
    ));
    out
}

/// The context the shim gives the base of a coat of `layers` layers queried
/// with `ctx` (coating.rs's inner_context applied once per layer).
fn base_context(ctx: &Context, layers: usize) -> Context {
    let mut c = *ctx;
    for _ in 0..layers {
        c.component = match c.component {
            u32::MAX => u32::MAX,
            0 => u32::MAX - 1,
            k => k - 1,
        };
    }
    c
}

fn directions() -> Vec<Vec3> {
    let mut out = Vec::new();
    for t in [0.0f32, 15.0, 40.0, 60.0, 75.0, 85.0, 89.5, 95.0, 130.0] {
        for p in [0.0f32, 200.0] {
            let (t, p) = (t.to_radians(), p.to_radians());
            out.push(Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()));
        }
    }
    out
}

/// The most calls of one query of each kind over every coat, base, context
/// and direction pair or sample (checking each call's context).
#[test]
fn a_coat_calls_its_external_base_once_per_eval_and_at_most_twice_per_sample() {
    let dirs = directions();
    // Per number of layers (0: a vanished coat, the base alone): eval_pdf
    // (and eval, pdf), sample, eval_pdf_sample.
    let mut most = [[0u32; 3]; 4];
    let mut queries = 0usize;
    for json in coats() {
        for lobe in [Lobe::Diffuse, Lobe::Glossy, Lobe::Mirror] {
            for per_query_albedo in [false, true] {
                let (h, e) = host(lobe, per_query_albedo);
                for color in [ColorMode::Rgb, ColorMode::Spectral] {
                    let m = Material::from_json_with_externals(&json, color, std::slice::from_ref(&e))
                        .unwrap_or_else(|err| panic!("{json}: {err:?}"));
                    let layers = m.layer_count();
                    // The shim counts the layers this way (plugins.cpp, rebuild).
                    assert_eq!(m.components().len(), layers + e.components.len(), "{json}: components");
                    let q = match color {
                        ColorMode::Rgb => Query::RGB,
                        ColorMode::Spectral => {
                            Query { wavelengths: Vec4::new(420.0, 515.0, 600.0, 690.0), n_channels: 4, ..Query::RGB }
                        }
                    };
                    let mut contexts =
                        vec![Context::default(), Context { mode: TransportMode::Importance, ..Context::default() }];
                    for c in 0..=(m.components().len() as u32) {
                        contexts.push(Context::component(c));
                    }
                    for mask in [
                        flags::DIFFUSE_REFLECTION,
                        flags::GLOSSY_REFLECTION,
                        flags::DELTA_REFLECTION,
                        flags::GLOSSY_REFLECTION | flags::DELTA_REFLECTION,
                    ] {
                        contexts.push(Context { type_mask: mask, ..Context::default() });
                    }
                    for ctx in &contexts {
                        let want = base_context(ctx, layers);
                        let mut check = |kind: usize, what: &str, n: (u32, Vec<Context>)| {
                            for c in &n.1 {
                                assert_eq!(
                                    *c, want,
                                    "{json}: {what} called the base with {c:?}, not {want:?} (ctx {ctx:?})"
                                );
                            }
                            most[layers][kind] = most[layers][kind].max(n.0);
                            queries += 1;
                        };
                        for &wi in &dirs {
                            for &wo in &dirs {
                                m.eval(ctx, &q, wi, wo);
                                check(0, "eval", h.take());
                                m.pdf(ctx, &q, wi, wo);
                                check(0, "pdf", h.take());
                                m.eval_pdf(ctx, &q, wi, wo);
                                check(0, "eval_pdf", h.take());
                            }
                            for i in 0..24 {
                                let u1 = (i as f32 + 0.5) / 24.0;
                                let u2 = Vec2::new(
                                    ((i * 7) % 24) as f32 / 24.0 + 0.01,
                                    ((i * 11) % 24) as f32 / 24.0 + 0.02,
                                );
                                m.sample(ctx, &q, wi, u1, u2);
                                check(1, "sample", h.take());
                                let wo = dirs[i % dirs.len()];
                                m.eval_pdf_sample(ctx, &q, wi, wo, u1, u2);
                                check(2, "eval_pdf_sample", h.take());
                            }
                        }
                    }
                }
            }
        }
    }
    eprintln!("{queries} queries; most calls per layer count (eval_pdf, sample, eval_pdf_sample): {most:?}");
    for (layers, m) in most.iter().enumerate() {
        // The shim's rounds (plugins.cpp, external_rounds): exact only within these ...
        let over = layers.min(1) as u32;
        let bound = [1, 1 + over, 2 + over];
        assert!(
            m.iter().zip(&bound).all(|(a, b)| a <= b),
            "{layers} layers: more external calls than the LLVM shim replays: {m:?} > {bound:?}"
        );
        // ... and reached (the test exercises the calls it bounds).
        assert_eq!(*m, bound, "{layers} layers: the test no longer reaches the bound it checks");
    }
}

/// The random walk calls its base once per scattering event inside the
/// stack: far more than any fixed number of rounds (hence the shim's error).
#[test]
fn the_random_walk_calls_its_base_without_a_fixed_bound() {
    let (h, e) = host(Lobe::Diffuse, false);
    let json =
        r#"{"type":"roughcoating","alpha":0.2,"mode":"reference","nsamples":16,"base":{"type":"external","index":0}}"#;
    let m = Material::from_json_with_externals(json, ColorMode::Rgb, std::slice::from_ref(&e)).unwrap();
    let wi = Vec3::new(0.3, 0.0, 0.954);
    let wo = Vec3::new(-0.5, 0.1, 0.86);
    m.eval(&Context::default(), &Query::RGB, wi.normalize(), wo.normalize());
    let (n, _) = h.take();
    assert!(n > 3, "the walk made {n} external calls");
}

/// A call of the base, as the shim records it.
#[derive(Clone, Copy, Debug)]
enum Request {
    Eval(HostQuery, Context, Vec3, Vec3),
    Sample(HostQuery, Context, Vec3, f32, Vec2),
}

impl Request {
    /// The bits the shim compares (plugins.cpp, Replay::next): the kind and
    /// the six floats (the context is checked apart).
    fn key(&self) -> (u8, [u32; 6]) {
        let b = |v: [f32; 6]| v.map(f32::to_bits);
        match *self {
            Request::Eval(_, _, wi, wo) => (1, b([wi.x, wi.y, wi.z, wo.x, wo.y, wo.z])),
            Request::Sample(_, _, wi, u1, u2) => (2, b([wi.x, wi.y, wi.z, u1, u2.x, u2.y])),
        }
    }
}

/// What the base answered (the shim's Dr.Jit evaluation between rounds).
#[derive(Clone, Copy, Debug)]
enum Answer {
    Eval(Option<(Spectrum, f32)>),
    Sample(Option<Sample>),
}

#[derive(Debug, Default)]
struct ReplayState {
    replaying: bool,
    /// The requests of the earlier rounds and their answers.
    answered: Vec<(Request, Answer)>,
    /// This round's first unanswered eval_pdf and sample.
    eval: Option<Request>,
    sample: Option<Request>,
    missed: bool,
}

/// The shim's record and replay (plugins.cpp, `Replay`) in Rust, over the
/// counting host: a call whose request an earlier round recorded gets that
/// round's answer; the first other eval_pdf and the first other sample of
/// a round are recorded; every unanswered call fails.
#[derive(Debug)]
struct Replaying {
    inner: Counting,
    state: Mutex<ReplayState>,
}

// SAFETY: the only raw pointers are the recorded HostQuery's `user`, null
// here (Query::RGB) and never dereferenced.
unsafe impl Send for ReplayState {}

impl Replaying {
    fn next(&self, request: Request) -> Result<Option<Answer>, ()> {
        let mut s = self.state.lock().unwrap();
        if !s.replaying {
            return Err(());
        }
        if let Some((_, a)) = s.answered.iter().find(|(r, _)| r.key() == request.key()) {
            return Ok(Some(*a));
        }
        s.missed = true;
        let slot = match request {
            Request::Eval(..) => &mut s.eval,
            Request::Sample(..) => &mut s.sample,
        };
        slot.get_or_insert(request);
        Ok(None)
    }

    fn answer(&self, r: Request) -> Answer {
        match r {
            Request::Eval(q, c, wi, wo) => Answer::Eval(self.inner.eval_pdf(&q, &c, wi, wo)),
            Request::Sample(q, c, wi, u1, u2) => Answer::Sample(self.inner.sample(&q, &c, wi, u1, u2)),
        }
    }
}

impl HostBsdf for Replaying {
    fn eval_pdf(&self, q: &HostQuery, ctx: &Context, wi: Vec3, wo: Vec3) -> Option<(Spectrum, f32)> {
        match self.next(Request::Eval(*q, *ctx, wi, wo)) {
            Err(()) => self.inner.eval_pdf(q, ctx, wi, wo),
            Ok(Some(Answer::Eval(a))) => a,
            Ok(_) => None,
        }
    }
    fn sample(&self, q: &HostQuery, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        match self.next(Request::Sample(*q, *ctx, wi, u1, u2)) {
            Err(()) => self.inner.sample(q, ctx, wi, u1, u2),
            Ok(Some(Answer::Sample(a))) => a,
            Ok(_) => None,
        }
    }
    fn albedo(&self, q: &HostQuery, ctx: &Context) -> Option<Spectrum> {
        self.inner.albedo(q, ctx)
    }
}

impl Replaying {
    /// `query` directly, and replayed over `rounds` rounds and a last run:
    /// the last run must miss no call and give bit for bit what the direct
    /// query gives, whatever the failed calls of the earlier rounds changed
    /// on the way. Returns the rounds the query needed.
    fn check<T: PartialEq + std::fmt::Debug>(&self, rounds: usize, what: &str, query: impl Fn() -> T) -> usize {
        *self.state.lock().unwrap() = ReplayState::default();
        let direct = query();
        let mut answered = Vec::new();
        let mut needed = 0;
        for round in 0..=rounds {
            *self.state.lock().unwrap() =
                ReplayState { replaying: true, answered: answered.clone(), ..Default::default() };
            let replayed = query();
            let s = std::mem::take(&mut *self.state.lock().unwrap());
            if !s.missed && needed == 0 {
                needed = round;
                assert_eq!(replayed, direct, "{what}: replayed over {round} rounds");
            }
            if round == rounds {
                assert!(!s.missed, "{what}: calls left unanswered after {rounds} rounds");
                assert_eq!(replayed, direct, "{what}: replayed over {rounds} rounds");
            }
            for r in [s.eval, s.sample].into_iter().flatten() {
                answered.push((r, self.answer(r)));
            }
        }
        needed
    }
}

/// What the shim's LLVM variants compute (a query replayed over its rounds)
/// is what the scalar variants compute (the same query calling the base
/// directly), bit for bit, over every coat and base of the first test; the
/// rounds (plugins.cpp, external_rounds: eval_pdf 1, sample and
/// eval_pdf_sample 2, 1 without a layer) suffice and are needed.
#[test]
fn a_query_replayed_over_its_rounds_is_the_direct_query() {
    let dirs: Vec<Vec3> = directions().into_iter().step_by(2).collect();
    let mut checked = 0usize;
    // The most rounds a query needed, per number of layers: eval_pdf,
    // sample, eval_pdf_sample.
    let mut most = [[0usize; 3]; 4];
    for json in coats() {
        for lobe in [Lobe::Diffuse, Lobe::Glossy, Lobe::Mirror] {
            let inner =
                Counting { lobe, calls: AtomicU32::new(0), contexts: Mutex::new(Vec::new()), per_query_albedo: true };
            let h = Arc::new(Replaying { inner, state: Mutex::new(ReplayState::default()) });
            let (_, template) = host(lobe, true);
            let e = External { host: h.clone(), ..template };
            let m = Material::from_json_with_externals(&json, ColorMode::Rgb, std::slice::from_ref(&e)).unwrap();
            let l = m.layer_count();
            let q = Query::RGB;
            let mut note = |k: usize, n: usize| most[l][k] = most[l][k].max(n);
            for ctx in [
                Context::default(),
                Context::component(l as u32),
                Context { type_mask: flags::GLOSSY_REFLECTION, ..Context::default() },
            ] {
                for &wi in &dirs {
                    for &wo in &dirs {
                        note(0, h.check(1, &format!("{json} eval_pdf {wi} {wo}"), || m.eval_pdf(&ctx, &q, wi, wo)));
                    }
                    for i in 0..12 {
                        let u1 = (i as f32 + 0.5) / 12.0;
                        let u2 = Vec2::new(((i * 7) % 12) as f32 / 12.0 + 0.01, ((i * 5) % 12) as f32 / 12.0 + 0.02);
                        let rounds = 1 + l.min(1);
                        note(
                            1,
                            h.check(rounds, &format!("{json} sample {wi} {u1}"), || m.sample(&ctx, &q, wi, u1, u2)),
                        );
                        let wo = dirs[i % dirs.len()];
                        note(
                            2,
                            h.check(rounds, &format!("{json} eval_pdf_sample {wi} {u1}"), || {
                                m.eval_pdf_sample(&ctx, &q, wi, wo, u1, u2)
                            }),
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    eprintln!("{checked} sample queries (and their eval_pdf) replayed; most rounds needed per layer count: {most:?}");
    for (l, m) in most.iter().enumerate() {
        // (check() asserted that the rounds suffice; they are also reached.)
        assert!(m[0] == 1 && m[1] <= 1 + l.min(1) && m[2] == 1 + l.min(1), "{l} layers: rounds needed {m:?}");
    }
}
