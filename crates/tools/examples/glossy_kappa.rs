//! The compensation's κ0 each glossy built-in slab stack asks for: the
//! closed form's albedo at κ0 = 0 and at κ0 = KAPPA (linear in κ0) against
//! the slab's albedo from a `lamina slab --json` file.
//! `cargo run --release --example glossy_kappa -- slab.json [material json ...]`
use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};

/// lamina's RGB constants of the metals the built-in stacks name (as
/// examples/glossy_probe.rs; the C ABI takes no names).
const METALS: [(&str, [f32; 3], [f32; 3]); 4] = [
    ("Au", [0.143, 0.374, 1.442], [3.983, 2.386, 1.603]),
    ("Cu", [0.200, 0.924, 1.102], [3.912, 2.452, 2.142]),
    ("Ag", [0.155, 0.117, 0.138], [4.828, 3.122, 2.147]),
    ("Al", [1.657, 0.880, 0.521], [9.224, 6.270, 4.837]),
];

fn material(json: &str, kappa: f32) -> Material {
    let mut json = json.to_string();
    for (name, e, k) in METALS {
        json = json.replace(
            &format!(r#""material":"{name}""#),
            &format!(r#""eta":[{},{},{}],"k":[{},{},{}]"#, e[0], e[1], e[2], k[0], k[1], k[2]),
        );
    }
    lamina_core::models::glossy_coat::KAPPA_FORCED.store(kappa.to_bits(), std::sync::atomic::Ordering::Relaxed);
    Material::from_json(&json, ColorMode::Rgb).unwrap_or_else(|e| panic!("{json}: {e:?}"))
}

/// The same stack over a white base (F = 1: η 0, k 1).
fn white(json: &str) -> String {
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap();
    let mut b = &mut v;
    while b.get("base").is_some() {
        b = b.get_mut("base").unwrap();
    }
    let o = b.as_object_mut().unwrap();
    o.remove("material");
    o.insert("eta".into(), 0.0.into());
    o.insert("k".into(), 1.0.into());
    v.to_string()
}

fn albedo(mat: &Material, deg: f32) -> f32 {
    let wi = Vec3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
    let n = 1 << 17;
    let mut acc = Vec4::ZERO;
    for k in 0..n {
        let k = k as f64 + 0.5;
        let u = Vec2::new(((k * 0.7548776662466927) % 1.0) as f32, ((k * 0.5698402909980532) % 1.0) as f32);
        let u1 = ((k * 0.8191725133961645) % 1.0) as f32;
        if let Some(s) = mat.sample(&Context::default(), &Query::RGB, wi, u1, u) {
            acc += s.weight;
        }
    }
    (acc.x + acc.y + acc.z) / (3.0 * n as f32)
}

fn main() {
    let path = std::env::args().nth(1).expect("slab json");
    let d: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let k = lamina_core::models::glossy_coat::KAPPA;
    // Stacks measured with `lamina slab --material ...` follow the file's
    // name: their JSON as the further arguments, in the same order.
    let extra: Vec<String> = std::env::args().skip(2).collect();
    let mut stacks = lamina_tools::slab::builtin();
    for (k, m) in extra.iter().enumerate() {
        let id = if extra.len() == 1 { "custom".to_string() } else { format!("custom{}", k + 1) };
        stacks.push(lamina_tools::slab::StackSpec::new(&id, m, m));
    }
    for s in stacks {
        let mut mats = None;
        for r in d["rows"].as_array().unwrap() {
            if r["stack"] != s.id.as_str() || r["measure"] != "albedo" || r["base"] == "lambert" {
                continue;
            }
            let v = r["view"].as_f64().unwrap() as f32;
            let slab = r["slab"]["mean"].as_f64().unwrap() as f32;
            let (m0, m1) = mats.get_or_insert_with(|| (material(&s.json, 0.0), material(&s.json, k)));
            let (a0, a1) = (albedo(m0, v), albedo(m1, v));
            let need = k * (slab - a0) / (a1 - a0);
            let w = albedo(&material(&white(&s.json), 0.0), v);
            println!(
                "{:<22} {v:>3}: slab {slab:.4}  κ0=0 {a0:.4} ({:+5.1} %)  κ0={k} {a1:.4} ({:+5.1} %)  needs κ0 {need:.3}  white E {w:.3}",
                s.id,
                100.0 * (a0 / slab - 1.0),
                100.0 * (a1 / slab - 1.0)
            );
        }
    }
}
