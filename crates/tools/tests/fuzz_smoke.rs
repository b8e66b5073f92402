//! Stable-Rust smoke runner of the fuzz target (`fuzz/`, which needs
//! cargo-fuzz): feeds `lamina_core::fuzz::parse_eval` a seeded stream of inputs
//! for a few seconds — valid descriptions of every model family (the
//! stability sweep's generator), byte-level mutations of them (bit flips,
//! insertions of awkward tokens, deletions, truncations, splices) and
//! structured-generator inputs — and fails on the first panic, printing the
//! input. `LAMINA_FUZZ_SECONDS` (default 5) and `LAMINA_FUZZ_SEED` (default 1)
//! make longer or other runs.

use lamina_tools::stability::{families, random_material};
use rand::{Rng, SeedableRng};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

const TOKENS: &[&str] = &[
    "{",
    "}",
    "[",
    "]",
    ",",
    ":",
    "\"",
    "-",
    "1e39",
    "-1e-45",
    "NaN",
    "null",
    "true",
    "\"slot\":",
    "{\"slot\":63}",
    "\"base\":",
    "{\"type\":\"lambert\"}",
    "\"wavelengths\":[400,400]",
    "0.0",
    "1e300",
    "\u{0}",
    "\u{ffff}",
];

fn env(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn mutate(rng: &mut impl Rng, mut b: Vec<u8>, corpus: &[Vec<u8>]) -> Vec<u8> {
    for _ in 0..rng.random_range(1..=4) {
        let n = b.len().max(1);
        match rng.random_range(0..6) {
            0 if !b.is_empty() => {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
            1 => {
                let i = rng.random_range(0..n.min(b.len() + 1));
                let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
                b.splice(i..i, t.iter().copied());
            }
            2 if !b.is_empty() => {
                let i = rng.random_range(0..b.len());
                let j = (i + rng.random_range(1..8)).min(b.len());
                b.drain(i..j);
            }
            3 => b.truncate(rng.random_range(0..n)),
            4 => {
                let other = &corpus[rng.random_range(0..corpus.len())];
                let i = rng.random_range(0..n.min(b.len() + 1));
                let j = rng.random_range(0..other.len().max(1));
                b.truncate(i);
                b.extend_from_slice(&other[j.min(other.len())..]);
            }
            _ => {
                let i = rng.random_range(0..n.min(b.len() + 1));
                b.insert(i, rng.random());
            }
        }
    }
    b
}

/// `LAMINA_FUZZ_REPLAY=<file or folder>` runs those inputs (e.g. a
/// cargo-fuzz artifact) instead of the seeded stream.
fn replay() -> bool {
    let Some(path) = std::env::var_os("LAMINA_FUZZ_REPLAY") else {
        return false;
    };
    let path = std::path::PathBuf::from(path);
    let files =
        if path.is_dir() { std::fs::read_dir(&path).unwrap().map(|e| e.unwrap().path()).collect() } else { vec![path] };
    for f in files {
        eprintln!("replaying {}", f.display());
        lamina_core::fuzz::parse_eval(&std::fs::read(&f).unwrap());
    }
    true
}

#[test]
fn fuzz_target_survives_a_seeded_corpus() {
    if replay() {
        return;
    }
    let seconds = env("LAMINA_FUZZ_SECONDS", 5);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(env("LAMINA_FUZZ_SEED", 1));
    let query_bytes = |rng: &mut rand_pcg::Pcg64| (0..256).map(|_| rng.random::<u8>()).collect::<Vec<u8>>();
    // Raw-text inputs: form byte (even: text; bit 1: spectral), JSON, NUL, query bytes.
    let mut corpus: Vec<Vec<u8>> = Vec::new();
    for family in families() {
        for _ in 0..4 {
            let json = random_material(family, &mut rng);
            let mut b = vec![rng.random::<u8>() & !1];
            b.extend_from_slice(json.as_bytes());
            b.push(0);
            b.extend(query_bytes(&mut rng));
            corpus.push(b);
        }
    }
    let start = Instant::now();
    let (mut runs, mut mutated, mut structured) = (0u64, 0u64, 0u64);
    while start.elapsed() < Duration::from_secs(seconds) {
        let input = match runs % 4 {
            0 => {
                structured += 1;
                let mut b = vec![rng.random::<u8>() | 1];
                b.extend((0..rng.random_range(1..600)).map(|_| rng.random::<u8>()));
                b
            }
            1 => corpus[rng.random_range(0..corpus.len())].clone(),
            _ => {
                mutated += 1;
                let seed = corpus[rng.random_range(0..corpus.len())].clone();
                mutate(&mut rng, seed, &corpus)
            }
        };
        if let Err(e) = catch_unwind(AssertUnwindSafe(|| lamina_core::fuzz::parse_eval(&input))) {
            let msg = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
            panic!(
                "finding after {runs} runs: {}\ninput (lossy): {}\ninput (hex): {}",
                msg.unwrap_or_default(),
                String::from_utf8_lossy(&input),
                input.iter().map(|b| format!("{b:02x}")).collect::<String>()
            );
        }
        runs += 1;
    }
    eprintln!("fuzz smoke: {runs} executions in {seconds} s ({mutated} mutated, {structured} structured), no finding");
    assert!(runs > 100, "only {runs} executions");
}

/// Inputs the fuzz target once failed on (`fuzz/regressions/`, one file
/// each, named after the finding) stay clean.
#[test]
fn fuzz_regressions_stay_fixed() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/regressions");
    let mut n = 0;
    for f in std::fs::read_dir(&dir).unwrap() {
        let f = f.unwrap().path();
        let r = catch_unwind(|| lamina_core::fuzz::parse_eval(&std::fs::read(&f).unwrap()));
        assert!(r.is_ok(), "{} fails again", f.display());
        n += 1;
    }
    assert!(n >= 1);
}

/// The first finding of the fuzz target: a textured (slot) spectrum whose
/// value at the shading point is negative or NaN — a bitmap may hold
/// anything — gave a negative eval (lambert's reflectance, torrancesparrow's
/// and ward's scale factors were used unclamped). Slot spectra are now
/// clamped at 0 as the parameters' ranges say.
#[test]
fn textured_spectra_with_negative_or_nan_values_give_no_negative_values() {
    use glam::{Vec2, Vec3, Vec4};
    use lamina_core::bsdf::Context;
    use lamina_core::material::{ColorMode, Material, Query};
    let descriptions = [
        r#"{"type": "lambert", "reflectance": {"slot": 0}}"#,
        r#"{"type": "torrancesparrow", "alpha": 0.3, "specular_reflectance": {"slot": 0}}"#,
        r#"{"type": "ward", "diffuse_reflectance": {"slot": 0}, "specular_reflectance": {"slot": 1}}"#,
        r#"{"type": "roughcoating", "sigma_a": {"slot": 1}, "base": {"type": "lambert", "reflectance": {"slot": 0}}}"#,
    ];
    let slots = [-1e29, f32::NAN, -0.5, 0.5, -1.0, f32::NEG_INFINITY, -0.0, 0.25];
    let q = Query { wavelengths: Vec4::ZERO, slots: &slots, user: std::ptr::null(), n_channels: 3 };
    let (wi, wo) = (Vec3::new(0.6, 0.0, 0.8), Vec3::new(-0.48, 0.36, 0.8));
    for d in descriptions {
        let m = Material::from_json(d, ColorMode::Rgb).unwrap();
        let (v, p) = m.eval_pdf(&Context::default(), &q, wi, wo);
        assert!(v.truncate().min_element() >= 0.0 && p >= 0.0, "{d}: {v} {p}");
        for i in 0..16 {
            let u = Vec2::new((i as f32 + 0.5) / 16.0, (i * 7 % 16) as f32 / 16.0);
            if let Some(s) = m.sample(&Context::default(), &q, wi, (i as f32 + 0.3) / 16.0, u) {
                assert!(s.weight.truncate().min_element() >= 0.0, "{d}: weight {}", s.weight);
            }
        }
    }
}
