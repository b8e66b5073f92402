//! f32 against f64 (`lamina_tools::precision`): on the well-conditioned grid every
//! formula agrees with its f64 reference to (64 + κ) ε32 relative, κ the
//! condition number at the point (the reason for that tolerance is in the
//! module's documentation); on the ill-conditioned grid the divergence is
//! printed, and only NaN, Inf or negative f32 values fail. The references
//! themselves are checked against closed forms first, so an agreement is
//! not two copies of one mistake.

use lamina_tools::precision::{self, Grid};
use std::f64::consts::PI;

#[test]
fn f32_agrees_with_f64_on_well_conditioned_inputs() {
    let rows = precision::run();
    eprintln!("{}", precision::table(&rows));
    assert!(rows.len() >= 30, "{} rows", rows.len());
    for r in &rows {
        assert_eq!(r.bad, 0, "{}: NaN, Inf or negative f32 values", r.formula);
        if r.grid == Grid::Well {
            assert!(r.points >= 30, "{}: only {} well-conditioned points", r.formula, r.points);
            assert_eq!(r.over_tol, 0, "{}: {:.3e} at {} exceeds {:.3e}", r.formula, r.max_err, r.at, r.tol_at);
        }
    }
}

#[test]
fn fresnel_references_match_closed_forms() {
    // ((n − 1)/(n + 1))² at normal incidence; 1 at grazing; TIR beyond the
    // critical angle; the complex form reduces to the real one for k = 0;
    // a perfect mirror (eta 0, k 1) reflects everything.
    assert!((precision::dielectric64(1.0, 1.5) - 0.04).abs() < 1e-15);
    assert!((precision::dielectric64(0.0, 1.5) - 1.0).abs() < 1e-15);
    assert_eq!(precision::dielectric64(-0.5, 1.5), 1.0);
    for c in [0.05, 0.3, 0.7, 1.0] {
        for eta in [0.2, 1.33, 2.4] {
            let (a, b) = (precision::fresnel64(c, eta, 0.0), precision::dielectric64(c, eta));
            assert!((a - b).abs() < 1e-14, "{c} {eta}: {a} {b}");
        }
        assert!((precision::fresnel64(c, 0.0, 1.0) - 1.0).abs() < 1e-14);
    }
    // Normal incidence on a conductor: ((n−1)² + k²) / ((n+1)² + k²).
    let (n, k) = (0.2, 3.9);
    let f0 = ((n - 1.0f64).powi(2) + k * k) / ((n + 1.0f64).powi(2) + k * k);
    assert!((precision::fresnel64(1.0, n, k) - f0).abs() < 1e-14);
}

/// ∫ D(m) cos θm dω = 1 (midpoint quadrature in θ, φ).
#[test]
fn distribution_references_are_normalised() {
    for (au, av) in [(0.1, 0.1), (0.3, 0.6), (1.0, 0.5)] {
        for ggx in [false, true] {
            let (nt, np) = (4000, 64);
            let mut s = 0.0;
            for i in 0..nt {
                let t = (i as f64 + 0.5) / nt as f64 * 0.5 * PI;
                for j in 0..np {
                    let p = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                    let m = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
                    let d = if ggx { precision::ggx_d64(m, au, av) } else { precision::beckmann_d64(m, au, av) };
                    s += d * t.cos() * t.sin();
                }
            }
            s *= 0.5 * PI / nt as f64 * 2.0 * PI / np as f64;
            assert!((s - 1.0).abs() < 2e-3, "ggx {ggx} ({au}, {av}): {s}");
        }
    }
    // Walter's rational G1 is within 0.35 % of the exact one (his stated bound).
    for c in [0.05, 0.2, 0.5, 0.9] {
        let v = [(1.0f64 - c * c).sqrt(), 0.0, c];
        let (a, b) = (precision::beckmann_g1_rational64(v, 0.5, 0.5), precision::beckmann_g1_exact64(v, 0.5, 0.5));
        assert!((a - b).abs() / b < 3.5e-3, "{c}: {a} {b}");
    }
}

/// The coat's reference over a white Lambert base at normal incidence
/// reflects everything: its diffuse albedo T(1) plus the delta reflection
/// F(1) (μ = 1 is a table node, where the table is exact) is 1.
#[test]
fn smooth_coat_reference_is_white_over_white() {
    for eta in [1.3, 1.5, 2.0] {
        let wi = [0.0, 0.0, 1.0];
        let (nt, np) = (2000, 8);
        let mut albedo = 0.0;
        for i in 0..nt {
            let t = (i as f64 + 0.5) / nt as f64 * 0.5 * PI;
            for j in 0..np {
                let p = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                let wo = [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
                albedo += precision::smooth_coat_lambert64(1.0, eta, 0.0, wi, wo) * t.sin();
            }
        }
        albedo *= 0.5 * PI / nt as f64 * 2.0 * PI / np as f64;
        let total = albedo + precision::dielectric64(1.0, eta);
        assert!((total - 1.0).abs() < 1e-4, "eta {eta}: {albedo} + F = {total}");
    }
}
