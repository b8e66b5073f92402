//! What a glossy layer's tables cost a material: the build time of
//! `Material::from_json` (three builds, each alone; the first pays the page
//! faults; then one beside a live material alike, which shares its tables) and
//! the eval time in RGB (best of five passes over 200 000 fixed direction
//! pairs, θ up to 85°, one thread). With GLOSSY_RING=0 the traced bases are
//! not traced (`glossy_coat::RING_FORCED`), for the before and after.
//! `cargo run --release --example glossy_cost -p lamina-core -- '<json>'`
//! (Wall-clock: run it on an idle machine, and compare within one run.)
//! GLOSSY_COST_EVAL=1 builds once and times the eval alone, for an
//! instruction count of the eval (`valgrind --tool=callgrind
//! --toggle-collect='*eval_pass*'`, 1 000 000 evals).
mod common;
use glam::Vec3;
use lamina_core::bsdf::Context;
use lamina_core::material::Query;

fn main() {
    let Some(json) = std::env::args().nth(1) else {
        eprintln!("usage: glossy_cost '<material json>'");
        std::process::exit(2);
    };
    let eval_only = std::env::var("GLOSSY_COST_EVAL").is_ok_and(|v| v == "1");
    for _ in 0..if eval_only { 0 } else { 3 } {
        let t = std::time::Instant::now();
        let m = common::m(&json);
        println!("build {:.3} s ({} heap bytes)", t.elapsed().as_secs_f64(), m.heap_bytes());
    }
    let m = common::m(&json);
    // A second material alike while the first lives shares its glossy
    // tables (`glossy_coat::shared_inner`).
    if !eval_only {
        let t = std::time::Instant::now();
        let twin = common::m(&json);
        println!("build {:.3} s beside a live one alike", t.elapsed().as_secs_f64());
        drop(twin);
    }
    let n = 200_000;
    // Weyl sequences over (θi, θo, φo): the same pairs every run.
    let dirs: Vec<(Vec3, Vec3)> = (0..n)
        .map(|k| {
            let a = (k as f32 * 0.618_034).fract();
            let b = (k as f32 * 0.754_877_6).fract();
            let c = (k as f32 * 0.569_840_3).fract();
            let (ti, to, p) = ((a * 85.0).to_radians(), (b * 85.0).to_radians(), c * std::f32::consts::TAU);
            (Vec3::new(ti.sin(), 0.0, ti.cos()), Vec3::new(to.sin() * p.cos(), to.sin() * p.sin(), to.cos()))
        })
        .collect();
    let mut best = f64::MAX;
    let mut sum = 0.0f32;
    for _ in 0..5 {
        let t = std::time::Instant::now();
        sum += eval_pass(&m, &dirs);
        best = best.min(t.elapsed().as_secs_f64());
    }
    // (The sum keeps the evals from being optimised away.)
    println!("eval {:.1} ns (sum {sum:.1})", best / n as f64 * 1e9);
}

/// One pass of evals over `dirs` (a function of its own, for callgrind).
#[inline(never)]
fn eval_pass(m: &lamina_core::material::Material, dirs: &[(Vec3, Vec3)]) -> f32 {
    dirs.iter().map(|(wi, wo)| m.eval(&Context::default(), &Query::RGB, *wi, *wo).x).sum()
}
