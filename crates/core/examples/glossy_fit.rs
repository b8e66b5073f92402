//! Regenerates `crates/core/src/models/glossy_fit.rs`, the widening correction of the
//! physical glossy coat form: for each coat (GGX, Beckmann; the roughness
//! and IOR nodes) over a white mirror and each view node, the multiplier on
//! the current correction that makes the closed form's lobe value (mean
//! f·cos over a 5° cap at the mirror direction) equal the random walk's
//! (576 cap points × 64 walks), by bisection in the logarithm.
//! `cargo run --release --example glossy_fit > crates/core/src/models/glossy_fit.rs`
//! (about 4 min on two cores); `-- base` keeps both g tables and fits h
//! alone (2 min), `-- beckmann` keeps the GGX table of g.
use glam::Vec3;
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use lamina_core::models::glossy_coat::{
    correction_mu, correction_row, BASE_ALPHA, CORR_ALPHA, CORR_ETA, CORR_MU, FIT_SCALE,
};
use lamina_core::models::glossy_fit::BASE;
use lamina_core::testkit;
use rayon::prelude::*;
use std::sync::atomic::Ordering;

/// Mean f·cos (first channel) over a cap of half-angle `deg` at the mirror direction.
fn cap(mat: &Material, wi: Vec3, deg: f32, k: usize) -> f32 {
    let f = |w| mat.eval(&Context::default(), &Query::RGB, wi, w);
    testkit::cap_mean(f, Vec3::new(-wi.x, -wi.y, wi.z), deg, k).x
}

fn main() {
    if let Some(w) = std::env::var("GLOSSY_SHIFT").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::SHIFT_FORCED.store(w.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    let json = |d: &str, a: f32, eta: f32, extra: &str| {
        format!(
            r#"{{"type": "roughcoating", "distribution": "{d}", "alpha": {a}, "int_ior": {eta}, "ext_ior": 1.0, {extra} "base": {{"type": "smoothconductor", "eta": 0, "k": 1}}}}"#
        )
    };
    // `base`: keep the compiled g and fit h alone.
    let base_only = std::env::args().nth(1).as_deref() == Some("base");
    // `beckmann`: keep the compiled GGX g, fit the Beckmann g and h.
    let beckmann_only = std::env::args().nth(1).as_deref() == Some("beckmann");
    let mut out = String::new();
    for (name, d, ggx) in [("GGX", "ggx", true), ("BECKMANN", "beckmann", false)] {
        let points: Vec<(usize, usize, usize)> = (0..CORR_ETA.len())
            .flat_map(|e| (0..CORR_ALPHA.len()).flat_map(move |i| (0..CORR_MU).map(move |j| (e, i, j))))
            .collect();
        // This family's g stays as compiled.
        let keep = base_only || (beckmann_only && ggx);
        let walk: Vec<f32> = points
            .par_iter()
            .filter(|_| !keep)
            .map(|&(e, i, j)| {
                let mu = correction_mu(j);
                let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
                let m = Material::from_json(
                    &json(d, CORR_ALPHA[i], CORR_ETA[e], r#""mode": "reference", "nsamples": 64, "max_depth": 256,"#),
                    ColorMode::Rgb,
                )
                .unwrap();
                cap(&m, wi, 5.0, 24)
            })
            .collect();
        let mut g = vec![vec![[0.0f32; CORR_MU]; CORR_ALPHA.len()]; CORR_ETA.len()];
        for (n, &(e, i, j)) in points.iter().enumerate() {
            if keep {
                // Keep the compiled table (fit h alone).
                let table = if ggx {
                    &lamina_core::models::glossy_fit::GGX
                } else {
                    &lamina_core::models::glossy_fit::BECKMANN
                };
                g[e][i][j] = table[e][i][j];
                continue;
            }
            let target = walk[n];
            let mu = correction_mu(j);
            let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let closed = Material::from_json(&json(d, CORR_ALPHA[i], CORR_ETA[e], ""), ColorMode::Rgb).unwrap();
            let m = scale_for(0.25, 4.0, 16, target, |scale| {
                FIT_SCALE.store(scale.to_bits(), Ordering::Relaxed);
                cap(&closed, wi, 5.0, 24)
            });
            FIT_SCALE.store(1f32.to_bits(), Ordering::Relaxed);
            let current = correction_row(ggx, CORR_ALPHA[i], CORR_ETA[e])[j];
            // At a bound the cap does not see the width (a lobe narrower than
            // the cap): no information; filled from the row's neighbours below.
            g[e][i][j] = if (m - 0.25f32.ln()).abs() < 0.01 || (m - 4f32.ln()).abs() < 0.01 {
                f32::NAN
            } else {
                current * m.exp()
            };
            eprintln!(
                "{name} eta {} alpha {} cos {mu:.2}: walk {target:.4}, g {:.3}",
                CORR_ETA[e], CORR_ALPHA[i], g[e][i][j]
            );
        }
        for row in g.iter_mut().flatten() {
            for j in 0..CORR_MU {
                if row[j].is_nan() {
                    let near = (1..CORR_MU).flat_map(|d| [j.checked_sub(d), Some(j + d)]).flatten();
                    row[j] = near.filter(|&k| k < CORR_MU).map(|k| row[k]).find(|v| v.is_finite()).unwrap_or(1.0);
                }
            }
        }
        out += &format!(
            "/// {} coats: [η {:?}][α_c {:?}][cos θ 0.1 + 0.18 j].\npub const {name}: [[[f32; {CORR_MU}]; {}]; {}] = [\n",
            if ggx { "GGX" } else { "Beckmann" },
            CORR_ETA,
            CORR_ALPHA,
            CORR_ALPHA.len(),
            CORR_ETA.len()
        );
        for table in &g {
            out += "    [\n";
            for row in table {
                out +=
                    &format!("        [{}],\n", row.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", "));
            }
            out += "    ],\n";
        }
        out += "];\n";
    }
    out += &base_table();
    print!(
        "//! The widening correction of the physical glossy coat form\n//! (`glossy_coat.rs`), fitted to the random walk: g[IOR node][roughness node][cos node]\n//! multiplies the first-order widening so that the lobe value (mean f·cos\n//! over a 5° cap at the mirror direction) of a coat of that roughness and IOR\n//! over a white mirror equals the walk's (576 cap points × 64 walks). Regenerate with\n//! `cargo run --release --example glossy_fit > crates/core/src/models/glossy_fit.rs`.\n\n{out}"
    );
}

/// The logarithm of the widening scale in [lo, hi] at which `cap_at(scale)`
/// equals `target`, by `steps` bisections in the logarithm (a wider lobe,
/// a larger scale, is dimmer at the mirror); at a bound when the target lies
/// beyond it.
fn scale_for(lo: f32, hi: f32, steps: usize, target: f32, cap_at: impl Fn(f32) -> f32) -> f32 {
    let (mut lo, mut hi) = (lo.ln(), hi.ln());
    for _ in 0..steps {
        let mid = 0.5 * (lo + hi);
        if cap_at(mid.exp()) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The base-roughness correction h: for each coat (GGX, Beckmann; the
/// roughness nodes, η 1.5) over a rough grey base (GGX, Beckmann; the
/// base-roughness nodes; F = 0.8, the range of the slab's metals) and each
/// view node, the multiplier on the current h that makes the closed form's
/// mean f·cos over a 10° cap at the mirror direction (the slab's lobe
/// measure) equal the walk's (256 cap points × 64 walks), searched over
/// 1/16–4 of the current value. The coat's own reflection is switched off
/// (it is the same in both and only hides the lobe). Over a white base the
/// light scattered several times under the coat weighs more: there, GGX
/// coats over Beckmann 0.2–0.5 bases asked for less than 1/16 of the
/// widening (the closed form's series and compensation do not put that
/// light near the lobe), and h fitted there left GGX 0.3 over Beckmann 0.2
/// copper 18–26 % too dim in the slab's mirror cap. It multiplies g (above,
/// the mirror's), so run the example again after g changed: a converged
/// table reproduces itself to the walk's noise.
fn base_table() -> String {
    let json = |coat: &str, a: f32, base: &str, b: f32, extra: &str| {
        format!(
            r#"{{"type": "roughcoating", "distribution": "{coat}", "alpha": {a}, "int_ior": 1.5, "ext_ior": 1.0, "specular_reflectance": 0, {extra} "base": {{"type": "torrancesparrow", "distribution": "{base}", "alpha": {b}, "eta": 0, "k": 1, "specular_reflectance": 0.8}}}}"#
        )
    };
    let fams = [("ggx", true), ("beckmann", false)];
    let points: Vec<(usize, usize, usize, usize, usize)> = (0..2)
        .flat_map(|c| {
            (0..2).flat_map(move |b| {
                (0..CORR_ALPHA.len()).flat_map(move |i| {
                    (0..BASE_ALPHA.len()).flat_map(move |k| (0..CORR_MU).map(move |j| (c, b, i, k, j)))
                })
            })
        })
        .collect();
    let view = |j: usize| {
        let mu = correction_mu(j);
        Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu)
    };
    let walk: Vec<f32> = points
        .par_iter()
        .map(|&(c, b, i, k, j)| {
            let extra = r#""mode": "reference", "nsamples": 64, "max_depth": 256,"#;
            let m =
                Material::from_json(&json(fams[c].0, CORR_ALPHA[i], fams[b].0, BASE_ALPHA[k], extra), ColorMode::Rgb)
                    .unwrap();
            cap(&m, view(j), 10.0, 16)
        })
        .collect();
    let mut h = [[[[[1.0f32; CORR_MU]; BASE_ALPHA.len()]; CORR_ALPHA.len()]; 2]; 2];
    for (&(c, b, i, k, j), &target) in points.iter().zip(&walk) {
        let closed =
            Material::from_json(&json(fams[c].0, CORR_ALPHA[i], fams[b].0, BASE_ALPHA[k], ""), ColorMode::Rgb).unwrap();
        let at = |scale: f32| {
            FIT_SCALE.store(scale.to_bits(), Ordering::Relaxed);
            cap(&closed, view(j), 10.0, 16)
        };
        // Where the coat's widening is small beside the base's roughness
        // the cap hardly sees it: h stays 1 unless halving or doubling the
        // widening moves the cap by 10 % of the walk's value.
        let (narrow, wide) = (at(0.5), at(2.0));
        FIT_SCALE.store(1f32.to_bits(), Ordering::Relaxed);
        let current = BASE[c][b][i][k][j];
        if (narrow - wide).abs() < 0.1 * target {
            h[c][b][i][k][j] = f32::NAN;
            eprintln!("base: kept at {c} {b} {i} {k} {j}: narrow {narrow:.4}, wide {wide:.4}, walk {target:.4}");
            continue;
        }
        // The walk may ask for more than halving (a GGX coat over a
        // Beckmann base: the heavy-tailed kernel hardly lowers a Gaussian
        // lobe's peak) or doubling: the search spans 1/16–4 of the current
        // value and ends at its bound when the walk lies beyond.
        let m = scale_for(0.0625, 4.0, 14, target, at);
        FIT_SCALE.store(1f32.to_bits(), Ordering::Relaxed);
        h[c][b][i][k][j] = current * m.exp();
        eprintln!(
            "base {} over {} alpha {} over {} cos {:.2}: walk {target:.4}, h {:.3}",
            fams[c].0,
            fams[b].0,
            CORR_ALPHA[i],
            BASE_ALPHA[k],
            correction_mu(j),
            h[c][b][i][k][j]
        );
    }
    // A node the cap does not see takes its nearest fitted neighbour over
    // cos θ (1 when the whole row is unseen: no correction).
    for row in h.iter_mut().flatten().flatten().flatten() {
        let fitted = *row;
        for j in 0..CORR_MU {
            if fitted[j].is_nan() {
                let near = (1..CORR_MU).flat_map(|d| [j.checked_sub(d), Some(j + d)]).flatten();
                row[j] = near.filter(|&k| k < CORR_MU).map(|k| fitted[k]).find(|v| v.is_finite()).unwrap_or(1.0);
            }
        }
    }
    let mut out = format!(
        "\n/// The base-roughness correction h: [coat GGX, Beckmann][base GGX, Beckmann][α_c {CORR_ALPHA:?}][α_b {BASE_ALPHA:?}][cos θ 0.1 + 0.18 j].\npub const BASE: [[[[[f32; {CORR_MU}]; {}]; {}]; 2]; 2] = [\n",
        BASE_ALPHA.len(),
        CORR_ALPHA.len()
    );
    for coat in &h {
        out += "    [\n";
        for base in coat {
            out += "        [\n";
            for a in base {
                out += "            [\n";
                for row in a {
                    out += &format!(
                        "                [{}],\n",
                        row.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", ")
                    );
                }
                out += "            ],\n";
            }
            out += "        ],\n";
        }
        out += "    ],\n";
    }
    out + "];\n"
}
