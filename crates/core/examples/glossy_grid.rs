//! Closed form against the random walk over a grid of rough coats over
//! glossy bases: mean f·cos over 10° caps at the mirror direction and 30°
//! from it towards the normal (the slab's two lobe measures), per view.
//! `cargo run --release --example glossy_grid -p lamina-core -- [walks] [filter]`
//! (64 walks: 30 s on two cores). `GRID_COATS=ggx:0.3:1.5,…` and
//! `GRID_BASES=ggx:0.2,beckmann:0.4,…` (α 0: a smooth conductor) replace the
//! grid; `GRID_VS=base` compares with the bare base instead of the walk
//! (for coats that nearly vanish). Each cell: the closed form's difference
//! in % [half the difference of two walk seeds].
//!
//! Issue #12's figures (the base-roughness correction `glossy_fit::BASE`)
//! come from this command.
mod common;
use glam::Vec3;

use common::{dir, m};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let walks: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(32);
    let only: Option<String> = args.get(2).cloned();
    let cu = r#""eta": [0.200, 0.924, 1.102], "k": [3.912, 2.452, 2.142]"#;
    let mut stacks = vec![];
    // GRID_COATS="ggx:0.3:1.5,…" and GRID_BASES="ggx:0.2,…" replace the grid.
    let env = |k: &str, d: &str| std::env::var(k).unwrap_or(d.into());
    let coats = env("GRID_COATS", "ggx:0.1:1.5,ggx:0.3:1.5,ggx:0.5:1.5,beckmann:0.4:1.3,ggx:0.5:2");
    let bases = env("GRID_BASES", "ggx:0,ggx:0.05,ggx:0.1,ggx:0.2,ggx:0.3,ggx:0.5,beckmann:0.2");
    for coat in coats.split(',') {
        let c: Vec<&str> = coat.split(':').collect();
        let (cd, ca, eta) = (c[0], c[1], c[2]);
        for base in bases.split(',') {
            let (bd, ba) = base.split_once(':').unwrap();
            let ba: f32 = ba.parse().unwrap();
            let base = if ba == 0.0 {
                format!(r#"{{"type": "smoothconductor", {cu}}}"#)
            } else {
                format!(r#"{{"type": "torrancesparrow", "distribution": "{bd}", "alpha": {ba}, {cu}}}"#)
            };
            let name = format!("{cd}{ca}/{eta} over {bd}{ba} Cu");
            let json = format!(
                r#"{{"type": "roughcoating", "distribution": "{cd}", "alpha": {ca}, "int_ior": {eta}, "ext_ior": 1.0, "base": {base}}}"#
            );
            // GRID_VS=base: the reference is the bare base (for coats that vanish).
            let json = if std::env::var("GRID_VS").as_deref() == Ok("base") { format!("{json}|{base}") } else { json };
            stacks.push((name, json));
        }
    }
    let views = [0.0f32, 45.0, 70.0, 80.0];
    println!("walks/point {walks}; closed vs walk, mirror cap / off cap (10°), % [walk seed diff/2]");
    for (name, json) in &stacks {
        if let Some(o) = &only {
            if !name.contains(o.as_str()) {
                continue;
            }
        }
        let (json, bare) = json.split_once('|').map_or((json.as_str(), None), |(a, b)| (a, Some(b)));
        let closed = m(json);
        let walk = |seed: u64| {
            if let Some(b) = bare {
                return m(b);
            }
            common::walk(json, walks, 256).with_walk_seed(seed)
        };
        let (w1, w2) = (walk(1), walk(2));
        let mut line = String::new();
        for &v in &views {
            let wi = dir(v);
            let mirror = Vec3::new(-wi.x, -wi.y, wi.z);
            let off = dir(v - 30.0);
            let off = Vec3::new(-off.x, -off.y, off.z);
            let rel = |a: glam::Vec4, b: glam::Vec4| ((a.x + a.y + a.z) / (b.x + b.y + b.z) - 1.0) * 100.0;
            let mut cell = format!(" {v:>2}°:");
            for c in [mirror, off] {
                let cc = common::cap(&closed, wi, c, 10.0, 16);
                let a = common::cap(&w1, wi, c, 10.0, 16);
                let b = common::cap(&w2, wi, c, 10.0, 16);
                cell += &format!(" {:+6.1}[{:3.1}]", rel(cc, (a + b) * 0.5), rel(a, b).abs() / 2.0);
            }
            line += &cell;
        }
        println!("{name:<28}{line}");
    }
}
