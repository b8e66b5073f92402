//! The forward bias β of the glossy coat's trapped-light compensation
//! (`glossy_coat::Compensation::value`) against the random walk: for each
//! stack and view, f·cos over the slab's in-plane 10° caps (the mirror
//! direction, 30° off it towards the normal, and their reflections about
//! the normal, behind) for the walk and for the closed form at several
//! β, and the β whose relative error over those caps is least (squares).
//! `cargo run --release --example glossy_azimuth -p lamina-core -- [walks] [filter]`
mod common;
use glam::Vec3;
use lamina_core::material::{ColorMode, Material};
use lamina_core::models::glossy_coat::BETA_FORCED;
use std::sync::atomic::Ordering;

const METALS: [(&str, [f32; 3], [f32; 3]); 4] = [
    ("Au", [0.143, 0.374, 1.442], [3.983, 2.386, 1.603]),
    ("Cu", [0.200, 0.924, 1.102], [3.912, 2.452, 2.142]),
    ("Ag", [0.155, 0.117, 0.138], [4.828, 3.122, 2.147]),
    ("Al", [1.657, 0.880, 0.521], [9.224, 6.270, 4.837]),
];

/// Mean f·cos (over the three channels) over a cap of half-angle `deg` around `c`.
fn cap(mat: &Material, wi: Vec3, c: Vec3, deg: f32, k: usize) -> f32 {
    let s = common::cap(mat, wi, c, deg, k);
    (s.x + s.y + s.z) / 3.0
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let walks: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(32);
    let only = args.get(2).cloned();
    let metal = |d: &str, a: f32, m: usize| {
        let (_, e, k) = METALS[m];
        if a == 0.0 {
            format!(r#"{{"type": "smoothconductor", "eta": {e:?}, "k": {k:?}}}"#)
        } else {
            format!(r#"{{"type": "torrancesparrow", "distribution": "{d}", "alpha": {a}, "eta": {e:?}, "k": {k:?}}}"#)
        }
    };
    let coat = |d: &str, a: f32, eta: f32, base: String| {
        format!(r#"{{"type": "roughcoating", "distribution": "{d}", "alpha": {a}, "int_ior": {eta}, "base": {base}}}"#)
    };
    // Six of the slab's glossy stacks (the fit of BETA below), then
    // the misses beyond them.
    let stacks = [
        ("coated-conductor", coat("ggx", 0.05, 1.5, metal("ggx", 0.25, 0))),
        ("rough-over-rough", coat("beckmann", 0.5, 1.5, metal("beckmann", 0.5, 1))),
        ("ggx0.1-gold0.3", coat("ggx", 0.1, 1.5, metal("ggx", 0.3, 0))),
        ("ggx0.1-silver0.3", coat("ggx", 0.1, 1.5, metal("ggx", 0.3, 2))),
        ("ggx0.3-copper0.1", coat("ggx", 0.3, 1.5, metal("ggx", 0.1, 1))),
        ("ggx0.5-mirror", coat("ggx", 0.5, 1.5, metal("ggx", 0.0, 0))),
        ("ggx0.5-copper0.5", coat("ggx", 0.5, 1.5, metal("ggx", 0.5, 1))),
        ("beck0.3-copper0.3", coat("beckmann", 0.3, 1.5, metal("beckmann", 0.3, 1))),
        ("beck0.5-copper0.2", coat("beckmann", 0.5, 1.5, metal("beckmann", 0.2, 1))),
        ("beck0.2-copper0.5", coat("beckmann", 0.2, 1.5, metal("beckmann", 0.5, 1))),
    ];
    let betas: Vec<f32> = std::env::var("BETAS")
        .map_or(vec![-1.0, 0.0, 0.5, 1.0, 1.5], |v| v.split(',').map(|x| x.parse().unwrap()).collect());
    // β < 0: the model's own (glossy_coat::beta).
    let m = |j: &str| Material::from_json(j, ColorMode::Rgb).unwrap();
    // Per (stack, view) of the fit: the caps' zeniths' walk values and sqrt(α_c α_b).
    let mut fit_rows: Vec<(String, f32, Vec<f32>, f32)> = Vec::new();
    for (n, (id, json)) in stacks.iter().enumerate() {
        if only.as_ref().is_some_and(|o| !id.contains(o.as_str())) {
            continue;
        }
        let walk = common::walk(json, walks, 256);
        for view in [45.0f32, 70.0] {
            let wi = Vec3::new(view.to_radians().sin(), 0.0, view.to_radians().cos());
            // Zeniths of the caps, negative on the mirror side: mirror, off, behind.
            let zeniths = [-view, -(view - 30.0), view - 30.0, view];
            let caps: Vec<Vec3> = zeniths
                .iter()
                .map(|d: &f32| {
                    let t = d.to_radians();
                    Vec3::new(t.sin(), 0.0, t.cos())
                })
                .collect();
            let w: Vec<f32> = caps.iter().map(|&c| cap(&walk, wi, c, 10.0, 16)).collect();
            let mut best = (f32::INFINITY, 0.0);
            let mut line = format!("{id:<20} {view:>2}°  walk {:.4} {:.4} {:.4} {:.4} |", w[0], w[1], w[2], w[3]);
            for &b in &betas {
                BETA_FORCED.store(b.to_bits(), Ordering::Relaxed);
                let closed = m(json);
                let c: Vec<f32> = caps.iter().map(|&c| cap(&closed, wi, c, 10.0, 16)).collect();
                let err: Vec<f32> = c.iter().zip(&w).map(|(a, b)| 100.0 * (a / b - 1.0)).collect();
                // The two caps the slab measures count; those behind, half.
                let sq = err[0] * err[0] + err[1] * err[1] + 0.25 * (err[2] * err[2] + err[3] * err[3]);
                if sq < best.0 {
                    best = (sq, b);
                }
                line += &format!(" β{b}: {:+.1} {:+.1} {:+.1} {:+.1} |", err[0], err[1], err[2], err[3]);
            }
            BETA_FORCED.store((-1.0f32).to_bits(), Ordering::Relaxed);
            println!("{line} best β {}", best.1);
            if n < 6 {
                fit_rows.push((json.clone(), view, w, roughness_product(json).sqrt()));
            }
        }
    }
    // BETA in β = BETA sqrt(α_c α_b): the value on a grid of 0.25 whose
    // summed squared error over the four caps, in units of the walk's
    // mirror cap, is least (relative errors would let the dim caps behind
    // outweigh the rest).
    let mut best = (f32::INFINITY, 0.0);
    for k in 0..=16 {
        let b = 0.25 * k as f32;
        let mut sq = 0.0;
        for (json, view, w, r) in &fit_rows {
            BETA_FORCED.store((b * r).to_bits(), Ordering::Relaxed);
            let closed = m(json);
            let wi = Vec3::new(view.to_radians().sin(), 0.0, view.to_radians().cos());
            for (i, d) in [-view, -(view - 30.0), view - 30.0, *view].iter().enumerate() {
                let t = d.to_radians();
                let e = 100.0 * (cap(&closed, wi, Vec3::new(t.sin(), 0.0, t.cos()), 10.0, 16) - w[i]) / w[0];
                sq += e * e;
            }
        }
        if sq < best.0 {
            best = (sq, b);
        }
    }
    BETA_FORCED.store((-1.0f32).to_bits(), Ordering::Relaxed);
    if !fit_rows.is_empty() {
        println!(
            "BETA over {} rows (six glossy slab stacks at 45° and 70°, four caps each): {}",
            fit_rows.len(),
            best.1
        );
    }
}

/// α_c α_b of a stack's JSON (one coat over a `torrancesparrow` or 0).
fn roughness_product(json: &str) -> f32 {
    let v: serde_json::Value = serde_json::from_str(json).unwrap();
    let a = |v: &serde_json::Value| v.get("alpha").and_then(|a| a.as_f64()).unwrap_or(0.0) as f32;
    a(&v) * a(&v["base"])
}
