//! f·cos of the closed form against the random walk along the plane of
//! incidence (mean over 5° caps every 10°, negative angles on the mirror
//! side), for one material and view.
//! `cargo run --release --example glossy_plane -- '<json>' <view deg> [walks]`
mod common;
use glam::Vec3;
use lamina_core::material::Material;

/// Mean f·cos (over the three channels) over a cap of half-angle `deg` around `c`.
fn cap(mat: &Material, wi: Vec3, c: Vec3, deg: f32, k: usize) -> f32 {
    let s = common::cap(mat, wi, c, deg, k);
    (s.x + s.y + s.z) / 3.0
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let json = &args[1];
    let view: f32 = args[2].parse().unwrap();
    let walks: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(32);
    // KAPPA0=<value>: the compensation's κ0 pinned (0: the direct lobe alone).
    if let Some(k) = std::env::var("KAPPA0").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::KAPPA_FORCED.store(k.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    let m = common::m;
    let closed = m(json);
    // PLANE_DEPTH=d: the walk cut after d vertices (glossy_depth.rs).
    let depth = std::env::var("PLANE_DEPTH").ok().and_then(|s| s.parse().ok()).unwrap_or(256);
    let walk = common::walk(json, walks, depth);
    let wi = Vec3::new(view.to_radians().sin(), 0.0, view.to_radians().cos());
    for d in (-8..=8).map(|k| 10.0 * k as f32) {
        let t = d.to_radians();
        // d < 0: towards the mirror side (x < 0).
        let c = Vec3::new(t.sin(), 0.0, t.cos());
        let (a, b) = (cap(&closed, wi, c, 5.0, 20), cap(&walk, wi, c, 5.0, 20));
        println!("θo {d:+4}: closed {a:.4} walk {b:.4} {:+6.1} %", 100.0 * (a / b - 1.0));
    }
}
