//! Where the light of a glossy stack's lobe comes from: the walk cut at 1, 2,
//! 3 and 5 scattering vertices (1: the single scattering through the
//! interface) and the closed form, each as a fraction of the full walk, over
//! the slab's two 10° caps (mirror, 30° off), per view.
//! `cargo run --release --example glossy_depth -p lamina-core -- [walks]`
//! (3 s). `DEPTH_STACKS='json;json'` replaces the stacks (GGX 0.3 over
//! Beckmann and over GGX 0.2 copper), `DEPTH_SCALE=x` multiplies the
//! widening (`glossy_coat::FIT_SCALE`), `GLOSSY_MIX=w` and `GLOSSY_SHIFT=c`
//! (every example, `common::m`) force the Beckmann share of a mirror's
//! lobe and the refraction shift under a Beckmann coat, `DEPTH_KAPPA=k`
//! adds the closed form
//! with κ0 forced to k (0: without its compensation).
//!
//! It showed that the slab's 18–26 % miss of GGX 0.3 over Beckmann 0.2
//! copper was the widening, not light scattered more than once: the walk
//! cut at one vertex holds 90–98 % of the mirror cap, and the closed form
//! met it at half the widening.
mod common;
use glam::Vec3;
use lamina_core::material::Material;

use common::{dir, m};
fn main() {
    let walks: u32 = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(64);
    let cu = r#""eta": [0.200, 0.924, 1.102], "k": [3.912, 2.452, 2.142]"#;
    let dflt = format!(
        r#"{{"type": "roughcoating", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.5, "base": {{"type": "torrancesparrow", "distribution": "beckmann", "alpha": 0.2, {cu}}}}};{{"type": "roughcoating", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.5, "base": {{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2, {cu}}}}}"#
    );
    let stacks = std::env::var("DEPTH_STACKS").unwrap_or(dflt);
    let sum = |v: glam::Vec4| v.x + v.y + v.z;
    for json in stacks.split(';') {
        println!("{json}");
        if let Ok(x) = std::env::var("DEPTH_SCALE") {
            let x: f32 = x.parse().unwrap();
            lamina_core::models::glossy_coat::FIT_SCALE.store(x.to_bits(), std::sync::atomic::Ordering::Relaxed);
        }
        let closed = m(json);
        // DEPTH_KAPPA=0: the closed form without its compensation (κ0 0).
        let direct = std::env::var("DEPTH_KAPPA").ok().map(|k| {
            let k: f32 = k.parse().unwrap();
            lamina_core::models::glossy_coat::KAPPA_FORCED.store(k.to_bits(), std::sync::atomic::Ordering::Relaxed);
            let d = m(json);
            lamina_core::models::glossy_coat::KAPPA_FORCED
                .store((-1f32).to_bits(), std::sync::atomic::Ordering::Relaxed);
            d
        });
        let walk = |d: u32| common::walk(json, walks, d);
        let depths = [1u32, 2, 3, 5];
        let full = walk(256);
        let cut: Vec<Material> = depths.iter().map(|&d| walk(d)).collect();
        for v in [0.0f32, 45.0, 70.0] {
            let wi = dir(v);
            let mirror = Vec3::new(-wi.x, -wi.y, wi.z);
            let off = dir(v - 30.0);
            let off = Vec3::new(-off.x, -off.y, off.z);
            for (name, c) in [("mirror", mirror), ("off", off)] {
                let f = sum(common::cap(&full, wi, c, 10.0, 16));
                let mut line = format!("  {v:>2}° {name:<6} walk {f:.5}  depth");
                for (d, w) in depths.iter().zip(&cut) {
                    line += &format!(" {d}:{:.3}", sum(common::cap(w, wi, c, 10.0, 16)) / f);
                }
                line += &format!("  closed {:.3}", sum(common::cap(&closed, wi, c, 10.0, 16)) / f);
                if let Some(d) = &direct {
                    line += &format!(" forced-κ {:.3}", sum(common::cap(d, wi, c, 10.0, 16)) / f);
                }
                println!("{line}");
            }
        }
    }
}
