//! f·cos of the closed form against the random walk along the plane of
//! incidence (mean over 5° caps every 10°, negative angles on the mirror
//! side), for one material and view.
//! `cargo run --release --example glossy_plane -- '<json>' <view deg> [walks]`
use glam::{Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use rayon::prelude::*;

fn cap(mat: &Material, wi: Vec3, c: Vec3, deg: f32, k: usize) -> f32 {
    let ctx = Context::default();
    let t = if c.z.abs() < 0.99 { Vec3::Z.cross(c).normalize() } else { Vec3::X };
    let b = c.cross(t);
    let ca = deg.to_radians().cos();
    let rows: Vec<Vec4> = (0..k)
        .into_par_iter()
        .map(|i| {
            let mut acc = Vec4::ZERO;
            for j in 0..k {
                let z = 1.0 - (1.0 - ca) * (i as f32 + 0.5) / k as f32;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = std::f32::consts::TAU * (j as f32 + 0.5) / k as f32;
                let w = (c * z + t * (r * phi.cos()) + b * (r * phi.sin())).normalize();
                if w.z > 0.0 {
                    acc += mat.eval(&ctx, &Query::RGB, wi, w);
                }
            }
            acc
        })
        .collect();
    let s = rows.iter().fold(Vec4::ZERO, |a, b| a + *b) / (k * k) as f32;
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
    let m = |j: &str| Material::from_json(j, ColorMode::Rgb).unwrap();
    let closed = m(json);
    let walk = m(&json.replacen('{', &format!(r#"{{"mode": "reference", "nsamples": {walks}, "max_depth": 256, "#), 1));
    let wi = Vec3::new(view.to_radians().sin(), 0.0, view.to_radians().cos());
    for d in (-8..=8).map(|k| 10.0 * k as f32) {
        let t = d.to_radians();
        // d < 0: towards the mirror side (x < 0).
        let c = Vec3::new(t.sin(), 0.0, t.cos());
        let (a, b) = (cap(&closed, wi, c, 5.0, 20), cap(&walk, wi, c, 5.0, 20));
        println!("θo {d:+4}: closed {a:.4} walk {b:.4} {:+6.1} %", 100.0 * (a / b - 1.0));
    }
}
