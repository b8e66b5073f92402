//! Where a glossy stack's light leaves, closed form against the random
//! walk: per 10° ring of θo, ∫ f·cos dω over the ring, and the parts of it
//! within 5° of azimuth of the mirror direction's half-plane and of the
//! plane across it; and the directional albedo (their sum).
//! `cargo run --release --example glossy_rings -p lamina-core -- '<json>' <view deg> [walks] [depth]`
//! (under a second at 64 walks). `depth` cuts the walk after that many
//! vertices (`PLANE_DEPTH` of glossy_plane; 3: the single scattering
//! through the interface), so that the light trapped inside is the full
//! walk's less the cut one's.
//!
//! It showed (stop 29) that the traced trapped light's colour, the base's
//! Fresnel to the power of the mean bounce count, was too dim: under GGX 0.1
//! / η 1.5 over the copper mirror at 80° the closed albedo was 0.4752
//! against the walk's 0.5015 (−5.2 %, 64 walks), over a white mirror (η 1,
//! k 1000, where the colour is 1) 0.7891 against 0.8046 (−1.9 %); with the
//! colour the mean of the powers, 0.5055 over copper (+0.8 %; the slab:
//! −4.8 → +1.3 %).
mod common;
use glam::Vec3;
use lamina_core::bsdf::Context;
use lamina_core::material::{Material, Query};
use rayon::prelude::*;

/// ∫ f·cos dω over θo in [t0, t1] (radians), all azimuths; and its parts
/// within 5° of azimuth of the mirror side of the plane and of the plane
/// across it (midpoint rule, nt × np points over θ and half the circle).
fn ring(m: &Material, wi: Vec3, t0: f32, t1: f32, nt: usize, np: usize) -> [f32; 3] {
    let rows: Vec<[f32; 3]> = (0..nt)
        .into_par_iter()
        .map(|a| {
            let t = t0 + (t1 - t0) * (a as f32 + 0.5) / nt as f32;
            let mut acc = [0.0f32; 3];
            for b in 0..np {
                // φ′ from the mirror direction (−x).
                let ph = std::f32::consts::PI * (b as f32 + 0.5) / np as f32;
                let wo = Vec3::new(-t.sin() * ph.cos(), t.sin() * ph.sin(), t.cos());
                let f = m.eval(&Context::default(), &Query::RGB, wi, wo);
                let f = (f.x + f.y + f.z) / 3.0 * t.sin();
                acc[0] += f;
                if ph < 5f32.to_radians() {
                    acc[1] += f;
                }
                if (ph - std::f32::consts::FRAC_PI_2).abs() < 5f32.to_radians() {
                    acc[2] += f;
                }
            }
            acc
        })
        .collect();
    // dω = sin θ dθ dφ over both halves of the circle.
    let w = 2.0 * (t1 - t0) / nt as f32 * std::f32::consts::PI / np as f32;
    rows.iter().fold([0.0; 3], |a, r| [a[0] + r[0] * w, a[1] + r[1] * w, a[2] + r[2] * w])
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let json = &args[1];
    let view: f32 = args[2].parse().unwrap();
    let walks: u32 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(64);
    let depth: u32 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(256);
    // RINGS_CLOSED='<json>': the closed form of another material against
    // this one's walk (e.g. the layers below widened by hand).
    let closed = common::m(&std::env::var("RINGS_CLOSED").unwrap_or_else(|_| json.clone()));
    let walk = common::walk(json, walks, depth);
    let wi = common::dir(view);
    let (mut tc, mut tw) = (0.0, 0.0);
    for k in 0..9 {
        let (t0, t1) = ((k * 10) as f32, (k * 10 + 10) as f32);
        let c = ring(&closed, wi, t0.to_radians(), t1.to_radians(), 10, 180);
        // The same points for both (the bands are whole bins of 1°).
        let w = ring(&walk, wi, t0.to_radians(), t1.to_radians(), 10, 180);
        tc += c[0];
        tw += w[0];
        println!(
            "θo {t0:>2}–{t1:<2}°: ring closed {:.4} walk {:.4} | mirror side {:.4} {:.4} | across {:.5} {:.5}",
            c[0], w[0], c[1], w[1], c[2], w[2]
        );
    }
    println!("albedo closed {tc:.4} walk {tw:.4} ({:+.1} %)", 100.0 * (tc / tw - 1.0));
    // The slab's caps: 10° about the mirror direction and 30° off it in
    // the plane, towards the normal (and beyond it), as `lamina slab`'s.
    let mirror = glam::Vec3::new(-wi.x, -wi.y, wi.z);
    let off = common::dir(view - 30.0);
    let off = glam::Vec3::new(-off.x, off.y, off.z);
    for (name, c) in [("mirror", mirror), ("off", off)] {
        let (a, b) = (common::cap(&closed, wi, c, 10.0, 48), common::cap(&walk, wi, c, 10.0, 48));
        let (a, b) = ((a.x + a.y + a.z) / 3.0, (b.x + b.y + b.z) / 3.0);
        println!("cap {name}: closed {a:.5} walk {b:.5} ({:+.1} %)", 100.0 * (a / b - 1.0));
    }
}
