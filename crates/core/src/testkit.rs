//! Test support shared by every model's tests: directions, the χ² test of a
//! sampler against its pdf, and the sweep of degenerate inputs every model
//! must survive. Public (and hidden from the docs) so that every crate's
//! tests use the same code; not part of the API lamina promises.

use crate::bsdf::{Bsdf, Context};
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3};
use rand::{Rng, SeedableRng};
use std::f64::consts::TAU;

/// The unit direction at polar angle `theta_deg` and azimuth `phi_deg`.
pub fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
}

/// ∫ g(w) dω over the upper hemisphere by the midpoint rule in (cos θ, φ)
/// on `n_mu` × `n_phi` cells (equal solid angle), accumulated in f64.
pub fn hemisphere(n_mu: usize, n_phi: usize, mut g: impl FnMut(Vec3) -> f64) -> f64 {
    let mut sum = 0.0;
    for i in 0..n_mu {
        let mu = (i as f64 + 0.5) / n_mu as f64;
        let st = (1.0 - mu * mu).sqrt();
        for j in 0..n_phi {
            let phi = TAU * (j as f64 + 0.5) / n_phi as f64;
            sum += g(Vec3::new((st * phi.cos()) as f32, (st * phi.sin()) as f32, mu as f32));
        }
    }
    sum * TAU / (n_mu * n_phi) as f64
}

/// Row `i` of `k` of the midpoint rule over a cap of half-angle `deg` about
/// the unit vector `c` (k × k points of equal solid angle, k rows in cos θ
/// about c): the sum of `f` over the row's points above the horizon.
/// [`cap_mean`] sums the rows; callers that spread the rows over threads
/// call this per row and sum them in order, for the same value.
pub fn cap_row(f: impl Fn(Vec3) -> Spectrum, c: Vec3, deg: f32, k: usize, i: usize) -> Spectrum {
    let t = if c.z.abs() < 0.99 { Vec3::Z.cross(c).normalize() } else { Vec3::X };
    let b = c.cross(t);
    let ca = deg.to_radians().cos();
    let mut acc = Spectrum::ZERO;
    for j in 0..k {
        let z = 1.0 - (1.0 - ca) * (i as f32 + 0.5) / k as f32;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = std::f32::consts::TAU * (j as f32 + 0.5) / k as f32;
        let w = (c * z + t * (r * phi.cos()) + b * (r * phi.sin())).normalize();
        if w.z > 0.0 {
            acc += f(w);
        }
    }
    acc
}

/// The mean of `f` over the cap of [`cap_row`] (a lobe value when `f` is
/// f·cos: points below the horizon count as zero).
pub fn cap_mean(f: impl Fn(Vec3) -> Spectrum, c: Vec3, deg: f32, k: usize) -> Spectrum {
    (0..k).fold(Spectrum::ZERO, |a, i| a + cap_row(&f, c, deg, k, i)) / (k * k) as f32
}

/// The histogram of a χ² test: `n_mu` × `n_phi` equal-area cells over the
/// upper hemisphere (cos θ, φ), the pdf integrated per cell on a `sub` × `sub`
/// midpoint grid, `samples` samples from a PCG64 stream seeded with `seed`.
#[derive(Clone, Copy, Debug)]
pub struct Chi2Grid {
    pub n_mu: usize,
    pub n_phi: usize,
    pub sub: usize,
    pub samples: usize,
    pub seed: u64,
}

/// A χ² statistic and its degrees of freedom.
#[derive(Clone, Copy, Debug)]
pub struct Chi2 {
    pub stat: f64,
    pub dof: usize,
}

impl Chi2 {
    /// dof + 5 √(2 dof): five standard deviations above the statistic's mean
    /// (its variance is 2 dof), so a correct sampler fails about once in 10⁶
    /// runs (Wilson–Hilferty), and a visibly wrong one always does.
    pub fn limit(&self) -> f64 {
        self.dof as f64 + 5.0 * (2.0 * self.dof as f64).sqrt()
    }
    pub fn passes(&self) -> bool {
        self.stat < self.limit()
    }
}

/// Pearson's χ² of `m`'s samples from `wi` against its pdf. Failed samples
/// and samples below the horizon fall into one more cell, whose expectation
/// is the probability the pdf leaves outside the upper hemisphere; cells
/// expecting fewer than 5 samples are pooled (and where the pool itself
/// expects fewer than 5, at most 20 samples may land in it).
pub fn chi_square<B: Bsdf + ?Sized>(m: &B, ctx: &Context, wi: Vec3, g: &Chi2Grid) -> Chi2 {
    let (nmu, nphi) = (g.n_mu, g.n_phi);
    let cells = nmu * nphi;
    let mut observed = vec![0.0f64; cells + 1];
    let mut rng = rand_pcg::Pcg64::seed_from_u64(g.seed);
    for _ in 0..g.samples {
        match m.sample(ctx, wi, rng.random(), Vec2::new(rng.random(), rng.random())) {
            Some(s) if s.wo.z > 0.0 => {
                let i = ((s.wo.z * nmu as f32) as usize).min(nmu - 1);
                let phi = s.wo.y.atan2(s.wo.x).rem_euclid(std::f32::consts::TAU);
                let j = ((phi / std::f32::consts::TAU * nphi as f32) as usize).min(nphi - 1);
                observed[i * nphi + j] += 1.0;
            }
            _ => observed[cells] += 1.0,
        }
    }
    let mut expected = vec![0.0f64; cells + 1];
    let sub = g.sub;
    for i in 0..nmu {
        for j in 0..nphi {
            let mut acc = 0.0;
            for a in 0..sub {
                let mu = (i as f64 + (a as f64 + 0.5) / sub as f64) / nmu as f64;
                let st = (1.0 - mu * mu).max(0.0).sqrt();
                for b in 0..sub {
                    let phi = TAU * (j as f64 + (b as f64 + 0.5) / sub as f64) / nphi as f64;
                    let wo = Vec3::new((st * phi.cos()) as f32, (st * phi.sin()) as f32, mu as f32);
                    acc += m.pdf(ctx, wi, wo) as f64;
                }
            }
            expected[i * nphi + j] = acc / (sub * sub) as f64 * (TAU / cells as f64) * g.samples as f64;
        }
    }
    let covered: f64 = expected[..cells].iter().sum();
    expected[cells] = (g.samples as f64 - covered).max(0.0);
    let (mut stat, mut bins, mut pool_o, mut pool_e) = (0.0, 0usize, 0.0, 0.0);
    for (o, e) in observed.iter().zip(&expected) {
        if *e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            stat += (o - e) * (o - e) / e;
            bins += 1;
        }
    }
    if pool_e >= 5.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
        bins += 1;
    } else {
        assert!(pool_o <= 20.0, "{pool_o} samples where the pdf expects {pool_e}");
    }
    Chi2 { stat, dof: bins.max(2) - 1 }
}

/// Lobe-selection numbers of the degenerate sweep (0, ½ and the largest
/// floats below 1).
pub const DEGENERATE_U1: [f32; 6] = [0.0, 0.3, 0.5, 0.999_999, 0.999_999_9, 1.0 - f32::EPSILON];
/// Direction numbers of the degenerate sweep: the corners and edges of the
/// unit square and its centre.
pub const DEGENERATE_U2: [Vec2; 9] = [
    Vec2::ZERO,
    Vec2::new(0.5, 0.5),
    Vec2::new(0.0, 0.25),
    Vec2::new(0.0, 1.0),
    Vec2::new(0.999_999, 0.0),
    Vec2::new(0.999_999_9, 0.0),
    Vec2::new(0.999_999, 0.999_999),
    Vec2::new(0.999_999_9, 0.999_999_9),
    Vec2::new(1.0 - f32::EPSILON, 1.0 - f32::EPSILON),
];

/// What the degenerate sweep asserts beyond every model's invariants.
#[derive(Clone, Copy, Debug, Default)]
pub struct Expect {
    /// The model only reflects: every sampled `wo` lies above the horizon.
    pub reflection_only: bool,
}

/// The invariants every model meets on any input: for every `wi` of `dirs`
/// and every `wo` of `dirs` plus `wi`, `−wi` and `wi` mirrored about the
/// normal, in every context of `contexts`, eval, pdf and eval_pdf are finite
/// and non-negative; every sample that succeeds (for the lobe and direction
/// numbers above) has a finite non-negative weight, a finite positive pdf, a
/// finite direction and, where `wi` is a unit vector, a unit `wo` (to 1e-4).
pub fn assert_safe_everywhere<B: Bsdf + ?Sized>(
    m: &B,
    contexts: &[Context],
    dirs: &[Vec3],
    expect: Expect,
    label: &str,
) {
    for ctx in contexts {
        for &wi in dirs {
            let extra = [wi, -wi, Vec3::new(-wi.x, -wi.y, wi.z)];
            for &wo in dirs.iter().chain(&extra) {
                let v = m.eval(ctx, wi, wo);
                let p = m.pdf(ctx, wi, wo);
                let (ve, pe) = m.eval_pdf(ctx, wi, wo);
                assert!(
                    v.is_finite() && v.min_element() >= 0.0 && p.is_finite() && p >= 0.0,
                    "{label} {ctx:?} wi={wi} wo={wo}: eval {v}, pdf {p}"
                );
                assert!(
                    ve.is_finite() && ve.min_element() >= 0.0 && pe.is_finite() && pe >= 0.0,
                    "{label} {ctx:?} wi={wi} wo={wo}: eval_pdf ({ve}, {pe})"
                );
            }
            for u1 in DEGENERATE_U1 {
                for u2 in DEGENERATE_U2 {
                    let Some(s) = m.sample(ctx, wi, u1, u2) else { continue };
                    assert!(
                        s.weight.is_finite() && s.weight.min_element() >= 0.0,
                        "{label} {ctx:?} wi={wi} u=({u1}, {u2}): {s:?}"
                    );
                    assert!(
                        s.pdf.is_finite() && s.pdf > 0.0 && s.wo.is_finite(),
                        "{label} {ctx:?} wi={wi} u=({u1}, {u2}): {s:?}"
                    );
                    if expect.reflection_only {
                        assert!(s.wo.z > 0.0, "{label} {ctx:?} wi={wi} u=({u1}, {u2}): {s:?}");
                    }
                    if (wi.length() - 1.0).abs() < 1e-6 {
                        assert!((s.wo.length() - 1.0).abs() < 1e-4, "{label} {ctx:?} wi={wi} u=({u1}, {u2}): {s:?}");
                    }
                }
            }
        }
    }
}
