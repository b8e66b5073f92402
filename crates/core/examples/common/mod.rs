//! What the glossy examples (glossy_azimuth, glossy_cost, glossy_cross,
//! glossy_depth, glossy_grid, glossy_plane, glossy_probe, glossy_rings) share; each includes it with `mod common;`.
use glam::{Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use lamina_core::testkit;
use rayon::prelude::*;

/// Mean f·cos per channel over a cap of half-angle `deg` around `c`
/// (`testkit::cap_row`'s midpoint rule, k × k points), rows in parallel,
/// summed in order.
#[allow(dead_code)] // not every example measures caps
pub fn cap(mat: &Material, wi: Vec3, c: Vec3, deg: f32, k: usize) -> Vec4 {
    let f = |w| mat.eval(&Context::default(), &Query::RGB, wi, w);
    let rows: Vec<Vec4> = (0..k).into_par_iter().map(|i| testkit::cap_row(f, c, deg, k, i)).collect();
    rows.iter().fold(Vec4::ZERO, |a, b| a + *b) / (k * k) as f32
}

/// The material of `json` in RGB (panics with the JSON on bad input).
#[allow(dead_code)] // not every example builds its materials from JSON here
pub fn m(json: &str) -> Material {
    // For every example: GLOSSY_SHIFT=c, the share of the refraction shift
    // under a Beckmann coat, and under a GGX coat over a mirror (faded out
    // over the base's roughness; `glossy_coat::SHIFT_FORCED`; 0: Snell's
    // directions); GLOSSY_MIX=w, the Beckmann share of a mirror's lobe
    // under a Beckmann coat (`glossy_coat::MIX_FORCED`).
    if let Some(w) = std::env::var("GLOSSY_SHIFT").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::SHIFT_FORCED.store(w.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    if let Some(w) = std::env::var("GLOSSY_MIX").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::MIX_FORCED.store(w.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    // GLOSSY_KAPPA=k: κ0 of every glossy base's compensation
    // (`glossy_coat::KAPPA_FORCED`).
    if let Some(w) = std::env::var("GLOSSY_KAPPA").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::KAPPA_FORCED.store(w.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    // GLOSSY_RING=0: a mirror under a Beckmann coat without its ring table
    // (`glossy_coat::RING_FORCED`).
    if let Some(w) = std::env::var("GLOSSY_RING").ok().and_then(|s| s.parse::<f32>().ok()) {
        lamina_core::models::glossy_coat::RING_FORCED.store(w.to_bits(), std::sync::atomic::Ordering::Relaxed);
    }
    Material::from_json(json, ColorMode::Rgb).unwrap_or_else(|e| panic!("{json}: {e}"))
}

/// The direction at `deg` from the normal in the x–z plane.
#[allow(dead_code)]
pub fn dir(deg: f32) -> Vec3 {
    let t = deg.to_radians();
    Vec3::new(t.sin(), 0.0, t.cos())
}

/// The random walk (`mode = "reference"`) of the stack `json`: `walks`
/// walks per evaluation, at most `max_depth` vertices.
#[allow(dead_code)]
pub fn walk(json: &str, walks: u32, max_depth: u32) -> Material {
    m(&json.replacen('{', &format!(r#"{{"mode": "reference", "nsamples": {walks}, "max_depth": {max_depth}, "#), 1))
}
