//! Closed form against the random walk on glossy stacks: directional albedo
//! and the mean of f·cos over a 5° cap at the mirror direction, per view.
//! `cargo run --release --example glossy_probe -- [form] [walks]`
mod common;
use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{Material, Query};
use rayon::prelude::*;

pub const METALS: [(&str, [f32; 3], [f32; 3]); 4] = [
    ("Au", [0.143, 0.374, 1.442], [3.983, 2.386, 1.603]),
    ("Cu", [0.200, 0.924, 1.102], [3.912, 2.452, 2.142]),
    ("Ag", [0.155, 0.117, 0.138], [4.828, 3.122, 2.147]),
    ("Al", [1.657, 0.880, 0.521], [9.224, 6.270, 4.837]),
];

use common::{dir, m};
fn albedo(mat: &Material, wi: Vec3, n: usize, seed: u64) -> Vec4 {
    let k = (n as f32).sqrt() as usize;
    let ctx = Context::default();
    let chunks: Vec<Vec4> = (0..k)
        .into_par_iter()
        .map(|a| {
            let mut acc = Vec4::ZERO;
            let mut h = seed.wrapping_mul(0x9E3779B97F4A7C15) ^ (a as u64);
            let mut rnd = || {
                h ^= h << 13;
                h ^= h >> 7;
                h ^= h << 17;
                (h >> 40) as f32 / (1u64 << 24) as f32
            };
            for b in 0..k {
                let u = Vec2::new((a as f32 + rnd()) / k as f32, (b as f32 + rnd()) / k as f32);
                if let Some(s) = mat.sample(&ctx, &Query::RGB, wi, rnd(), u) {
                    acc += s.weight;
                }
            }
            acc
        })
        .collect();
    chunks.iter().fold(Vec4::ZERO, |a, b| a + *b) / (k * k) as f32
}
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let form = args.get(1).cloned().unwrap_or("physical".into());
    let walks: u32 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(64);
    let only: Option<String> = args.get(3).cloned();
    let mut stacks: Vec<(String, String)> = vec![];
    let ts = |d: &str, a: f32, metal: usize| {
        let (_, e, k) = METALS[metal];
        format!(
            r#"{{"type": "torrancesparrow", "distribution": "{d}", "alpha": {a}, "eta": [{}, {}, {}], "k": [{}, {}, {}]}}"#,
            e[0], e[1], e[2], k[0], k[1], k[2]
        )
    };
    let sc = |metal: usize| {
        let (_, e, k) = METALS[metal];
        format!(
            r#"{{"type": "smoothconductor", "eta": [{}, {}, {}], "k": [{}, {}, {}]}}"#,
            e[0], e[1], e[2], k[0], k[1], k[2]
        )
    };
    let coat = |d: &str, a: f32, eta: f32, base: &str| {
        format!(
            r#"{{"type": "roughcoating", "distribution": "{d}", "alpha": {a}, "int_ior": {eta}, "ext_ior": 1.0, "base": {base}}}"#
        )
    };
    stacks.push(("ggx0.3/1.5 over ggx0.1 Cu".into(), coat("ggx", 0.3, 1.5, &ts("ggx", 0.1, 1))));
    stacks.push(("ggx0.05/1.5 over ggx0.3 Au".into(), coat("ggx", 0.05, 1.5, &ts("ggx", 0.3, 0))));
    stacks.push(("ggx0.2/1.5 over ggx0.05 Ag".into(), coat("ggx", 0.2, 1.5, &ts("ggx", 0.05, 2))));
    stacks.push(("beck0.4/1.3 over beck0.2 Al".into(), coat("beckmann", 0.4, 1.3, &ts("beckmann", 0.2, 3))));
    stacks.push(("ggx0.6/2.0 over ggx0.5 Au".into(), coat("ggx", 0.6, 2.0, &ts("ggx", 0.5, 0))));
    stacks.push(("ggx0.1/1.5 over ggx0.1 Cu".into(), coat("ggx", 0.1, 1.5, &ts("ggx", 0.1, 1))));
    stacks.push(("beck0.2/1.8 over ggx0.3 Ag".into(), coat("beckmann", 0.2, 1.8, &ts("ggx", 0.3, 2))));
    stacks.push(("ggx0.3/1.5 over smooth Au".into(), coat("ggx", 0.3, 1.5, &sc(0))));
    stacks.push(("beck0.1/1.5 over smooth Al".into(), coat("beckmann", 0.1, 1.5, &sc(3))));
    stacks.push(("beck0.5/1.5 over beck0.5 Cu".into(), coat("beckmann", 0.5, 1.5, &ts("beckmann", 0.5, 1))));
    stacks.push(("beck0.5/1.5 over beck0.7 Cu".into(), coat("beckmann", 0.5, 1.5, &ts("beckmann", 0.7, 1))));
    stacks.push(("ggx0.5/1.5 over smooth Au".into(), coat("ggx", 0.5, 1.5, &sc(0))));
    stacks.push(("beck0.4/1.3 over smooth Al".into(), coat("beckmann", 0.4, 1.3, &sc(3))));
    let views = [0.0f32, 45.0, 70.0, 80.0];
    println!("form {form}, walks/point {walks}; rel. error of the closed form vs the walk (mean of RGB), [walk's own seed-to-seed diff]");
    for (name, json) in &stacks {
        if let Some(o) = &only {
            if !name.contains(o.as_str()) {
                continue;
            }
        }
        let closed = m(&json.replacen('{', &format!(r#"{{"form": "{form}", "#), 1));
        let walk = |seed: u64| common::walk(json, walks, 256).with_walk_seed(seed);
        let (w1, w2) = (walk(1), walk(2));
        let mut line_a = String::new();
        let mut line_c = String::new();
        for &v in &views {
            let wi = dir(v);
            let mirror = Vec3::new(-wi.x, -wi.y, wi.z);
            let skip = std::env::var("NOALB").is_ok();
            let ac = if skip { Vec4::ONE } else { albedo(&closed, wi, 90_000, 7) };
            let aw1 = if skip { Vec4::ONE } else { albedo(&w1, wi, 10_000, 11) };
            let aw2 = if skip { Vec4::ONE } else { albedo(&w2, wi, 10_000, 13) };
            let aw = (aw1 + aw2) * 0.5;
            let cc = common::cap(&closed, wi, mirror, 5.0, 24);
            let cw1 = common::cap(&w1, wi, mirror, 5.0, 24);
            let cw2 = common::cap(&w2, wi, mirror, 5.0, 24);
            let cw = (cw1 + cw2) * 0.5;
            let rel = |a: Vec4, b: Vec4| ((a.x + a.y + a.z) / (b.x + b.y + b.z) - 1.0) * 100.0;
            line_a += &format!(
                " {v:>2}°: {:+6.1}% [{:4.1}] ({:.3})",
                rel(ac, aw),
                rel(aw1, aw2).abs() / 2.0,
                (aw.x + aw.y + aw.z) / 3.0
            );
            line_c += &format!(
                " {v:>2}°: {:+6.1}% [{:4.1}] ({:.3})",
                rel(cc, cw),
                rel(cw1, cw2).abs() / 2.0,
                (cw.x + cw.y + cw.z) / 3.0
            );
        }
        println!("{name:<28} albedo{line_a}\n{:<28} cap   {line_c}", "");
    }
}
