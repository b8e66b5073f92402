//! The compensation's κ0 each glossy built-in slab stack asks for: the
//! closed form's albedo at κ0 = 0 and at κ0 = KAPPA (linear in κ0) against
//! the slab's albedo from a `lamina slab --json` file; then the least-squares
//! fit of `glossy_coat::KAPPA_GGX` over the stacks with one coat over a GGX
//! base or a smooth conductor (every view one equation).
//! `cargo run --release --example glossy_kappa -- slab.json [material json ...]`
//! (docs/layered.md has the command that measures the stacks it was fitted to).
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
    // (α_coat, α_base, κ0 needed) over GGX bases and mirrors.
    let mut ggx_rows: Vec<(f32, f32, f32)> = Vec::new();
    for s in stacks {
        let coat_base = ggx_coat_base(&s.json);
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
            if let Some((c, b)) = coat_base {
                // A row that asks for κ0 < 0 is too bright without any
                // compensation: not the compensation's to fix, left out.
                if need.is_finite() && need >= 0.0 {
                    ggx_rows.push((c, b, need));
                }
            }
            println!(
                "{:<22} {v:>3}: slab {slab:.4}  κ0=0 {a0:.4} ({:+5.1} %)  κ0={k} {a1:.4} ({:+5.1} %)  needs κ0 {need:.3}  white E {w:.3}",
                s.id,
                100.0 * (a0 / slab - 1.0),
                100.0 * (a1 / slab - 1.0)
            );
        }
    }
    if ggx_rows.len() >= 4 {
        let f = |c: f32, b: f32| [1.0, b * c, -b * b, -c];
        let k = least_squares(&ggx_rows.iter().map(|&(c, b, n)| (f(c.min(0.6), b.min(0.5)), n)).collect::<Vec<_>>());
        let worst = ggx_rows
            .iter()
            .map(|&(c, b, n)| (f(c.min(0.6), b.min(0.5)).iter().zip(&k).map(|(x, y)| x * y).sum::<f32>() - n).abs())
            .fold(0.0f32, f32::max);
        println!(
            "KAPPA_GGX over {} GGX-base rows (κ0 = K0 + K1 α_b α_c − K2 α_b² − K3 α_c): [{:.3}, {:.3}, {:.3}, {:.3}], worst residual {worst:.3}",
            ggx_rows.len(),
            k[0],
            k[1],
            k[2],
            k[3]
        );
    }
}

/// (coat α, base α) of one rough coat over a GGX `torrancesparrow` or a
/// `smoothconductor` (α 0); None for other stacks.
fn ggx_coat_base(json: &str) -> Option<(f32, f32)> {
    let v: serde_json::Value = serde_json::from_str(json).ok()?;
    if v["type"] != "roughcoating" {
        return None;
    }
    let coat = v.get("alpha").and_then(|a| a.as_f64()).unwrap_or(0.1) as f32;
    let b = &v["base"];
    match b["type"].as_str()? {
        "smoothconductor" => Some((coat, 0.0)),
        // A Beckmann base under a GGX coat takes the GGX bases' κ0 too.
        "torrancesparrow" if b["distribution"] == "ggx" || v["distribution"] == "ggx" => {
            Some((coat, b["alpha"].as_f64()? as f32))
        }
        _ => None,
    }
}

/// The least-squares solution of rows (x, y) ≈ x · k, by the normal equations.
fn least_squares(rows: &[([f32; 4], f32)]) -> [f32; 4] {
    let mut m = [[0.0f64; 5]; 4];
    for (x, y) in rows {
        for i in 0..4 {
            for j in 0..4 {
                m[i][j] += (x[i] * x[j]) as f64;
            }
            m[i][4] += (x[i] * y) as f64;
        }
    }
    for i in 0..4 {
        let p = (i..4).max_by(|&a, &b| m[a][i].abs().total_cmp(&m[b][i].abs())).unwrap();
        m.swap(i, p);
        for r in 0..4 {
            if r != i {
                let (f, pivot) = (m[r][i] / m[i][i], m[i]);
                for (x, p) in m[r].iter_mut().zip(pivot) {
                    *x -= f * p;
                }
            }
        }
    }
    std::array::from_fn(|i| (m[i][4] / m[i][i]) as f32)
}
