//! Directional albedo of the closed form against the random walk (16 walks
//! per evaluation), over copper bases of GGX and Beckmann roughness 0.1–0.5,
//! at 0, 45 and 70°: the mean sample weight of 2^14 (closed) and 2^12
//! (walk) stratified samples, the same sampler for both (the walk's pdf
//! and sampling are the closed form's). Each cell: closed ÷ walk − 1
//! (closed / walk albedo). How the energy deficit of GGX coats below
//! `TRACE_GGX` over Beckmann bases was found (−12 % at Beckmann 0.4 under
//! GGX 0.1, the slab −12.0 %; docs/layered.md).
//! `cargo run --release --example glossy_albedo -p lamina-core -- ggx:0.1:1.5 [beckmann:0.5:1.5 …]`
//! (coat distribution:α:η; METAL='"eta": …, "k": …' replaces copper).
mod common;
use glam::{Vec2, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{Material, Query};
use rayon::prelude::*;
/// Mean sample weight (over the three channels) at view `v`, `n` strata.
fn albedo(mat: &Material, v: f32, n: usize) -> f32 {
    let wi = common::dir(v);
    let k = (n as f32).sqrt() as usize;
    let s: Vec4 = (0..k)
        .into_par_iter()
        .map(|a| {
            let mut acc = Vec4::ZERO;
            for b in 0..k {
                let u = Vec2::new((a as f32 + 0.5) / k as f32, (b as f32 + 0.37) / k as f32);
                let u1 = ((a * 7919 + b * 104729) % 1000) as f32 / 1000.0;
                if let Some(s) = mat.sample(&Context::default(), &Query::RGB, wi, u1, u) {
                    acc += s.weight;
                }
            }
            acc
        })
        .reduce(|| Vec4::ZERO, |a, b| a + b)
        / (k * k) as f32;
    (s.x + s.y + s.z) / 3.0
}
fn main() {
    let cu = std::env::var("METAL").unwrap_or(r#""eta": [0.200, 0.924, 1.102], "k": [3.912, 2.452, 2.142]"#.into());
    let coats: Vec<String> = std::env::args().skip(1).collect();
    for coat in &coats {
        let c: Vec<&str> = coat.split(':').collect();
        if c.len() != 3 || c[1].parse::<f32>().is_err() || c[2].parse::<f32>().is_err() {
            eprintln!("glossy_albedo: coat {coat:?} is not distribution:alpha:eta (e.g. ggx:0.1:1.5)");
            std::process::exit(2);
        }
        for bd in ["beckmann", "ggx"] {
            for ba in [0.1f32, 0.2, 0.3, 0.4, 0.5] {
                let json = format!(
                    r#"{{"type": "roughcoating", "distribution": "{}", "alpha": {}, "int_ior": {}, "base": {{"type": "torrancesparrow", "distribution": "{bd}", "alpha": {ba}, {cu}}}}}"#,
                    c[0], c[1], c[2]
                );
                let closed = common::m(&json);
                let walk = common::walk(&json, 16, 256);
                let mut line = format!("{coat} over {bd} {ba}:");
                for v in [0.0f32, 45.0, 70.0] {
                    let a = albedo(&closed, v, 1 << 14);
                    let w = albedo(&walk, v, 1 << 12);
                    line += &format!("  {v}° {:+.1}% ({a:.3}/{w:.3})", (a / w - 1.0) * 100.0);
                }
                println!("{line}");
            }
        }
    }
}
