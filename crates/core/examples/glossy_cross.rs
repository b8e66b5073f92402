//! f·cos of the closed form against the random walk about the mirror
//! direction, in 3° caps: across the plane of incidence (towards +y), and in
//! it towards the normal and towards the horizon, 0–40° from the mirror
//! direction. (How the traced mirror's azimuthal fit was judged: with the
//! mean cosine alone, Beckmann 0.6 / η 1.5 over gold at 70° was +25 % at
//! the mirror direction and −30 % 20–30° across it; docs/layered.md.)
//! `cargo run --release --example glossy_cross -p lamina-core -- '<json>' <view deg> [walks]`
//! (PLANE_DEPTH=d cuts the walk after d vertices, as in glossy_plane.)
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
    let (Some(json), Some(view)) = (args.get(1), args.get(2).and_then(|s| s.parse::<f32>().ok())) else {
        eprintln!("usage: glossy_cross '<json>' <view deg> [walks]");
        std::process::exit(2);
    };
    let walks: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(32);
    let depth = std::env::var("PLANE_DEPTH").ok().and_then(|s| s.parse().ok()).unwrap_or(256);
    let closed = common::m(json);
    let walk = common::walk(json, walks, depth);
    let v = view.to_radians();
    let wi = Vec3::new(v.sin(), 0.0, v.cos());
    let mirror = Vec3::new(-v.sin(), 0.0, v.cos());
    // In the plane, perpendicular to the mirror direction, towards the normal.
    let up = Vec3::new(mirror.z, 0.0, -mirror.x);
    let row = |c: Vec3| {
        if c.z > 0.02 {
            let (a, b) = (cap(&closed, wi, c, 3.0, 20), cap(&walk, wi, c, 3.0, 20));
            format!("{a:.4} {b:.4} {:+6.1} %", 100.0 * (a / b - 1.0))
        } else {
            format!("{:>22}", "below the horizon")
        }
    };
    println!("off   across: closed walk         | in plane, to the normal   | in plane, to the horizon");
    for d in [0.0f32, 4.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0, 40.0] {
        let (s, c) = d.to_radians().sin_cos();
        println!(
            "{d:3}°  {} | {} | {}",
            row(mirror * c + Vec3::Y * s),
            row(mirror * c + up * s),
            row(mirror * c - up * s)
        );
    }
}
