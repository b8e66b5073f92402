//! Microfacet distributions as small `Copy` types: normal distribution `D`,
//! Smith masking `G1`, and sampling of all normals or of visible normals.
//!
//! The forms follow the literature Mitsuba 3 and pbrt-v4 implement:
//! - Beckmann: D = exp(-tan²θ (cos²φ/αu² + sin²φ/αv²)) / (π αu αv cos⁴θ);
//!   Smith G1 by Walter et al. 2007's rational approximation (error < 0.35 %,
//!   used by Mitsuba, hence needed to match `roughconductor`); visible normals
//!   by Jakob 2014's numerical inversion of the slope CDF.
//! - GGX (Trowbridge–Reitz): D = 1 / (π αu αv (x²/αu² + y²/αv² + z²)²);
//!   G1 = 2 / (1 + sqrt(1 + α² tan²θ)); visible normals by Heitz 2018 in the
//!   slope-space form.
//! - Anisotropy by stretching (Heitz 2014): αu along x, αv along y.
//!
//! Roughness is clamped below at 1e-4 as in Mitsuba; alpha = 0 is a smooth
//! (delta) interface and is handled by the models, not here.

use crate::frame::sincos_phi;
use crate::warp::square_to_disk_concentric;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Smallest roughness a distribution represents.
pub const MIN_ALPHA: f32 = 1e-4;

const INV_SQRT_PI: f32 = 0.564_189_6;

/// What every microfacet distribution provides.
pub trait Distribution: Copy + Send + Sync {
    fn new(alpha_u: f32, alpha_v: f32) -> Self;
    fn alpha_u(&self) -> f32;
    fn alpha_v(&self) -> f32;
    /// Normal distribution D(m) (per unit projected area; integrates D cos θm = 1).
    fn d(&self, m: Vec3) -> f32;
    /// Smith G1 of `v` given the tangent-space term α² tan²θ of `v`.
    fn g1_from_tan2(a2tan2: f32) -> f32;
    /// Slopes of a visible normal for the standard (α = 1) configuration seen
    /// from an incident direction at cosine `cos_theta_i` with φ = 0.
    fn sample_visible_11(cos_theta_i: f32, u: Vec2) -> Vec2;
    /// cos θ of a normal sampled ∝ D cos θ, for the squared roughness
    /// `alpha2` in the sampled azimuth.
    fn sample_theta(alpha2: f32, u: f32) -> f32;
    /// Some(true) for GGX, Some(false) for Beckmann, None for other
    /// distributions: which family the physical coat form may widen.
    fn family_ggx() -> Option<bool> {
        None
    }

    /// Smith masking of direction `v` by microfacets of normal `m`; zero when
    /// `v` sees the back of `m` relative to the macro-surface. Always
    /// inlined: the lobes' eval calls it per query with their registers live.
    #[inline(always)]
    fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy = (self.alpha_u() * v.x).powi(2) + (self.alpha_v() * v.y).powi(2);
        if xy == 0.0 {
            return 1.0;
        }
        Self::g1_from_tan2(xy / (v.z * v.z))
    }

    /// The value of the default [`Self::g1`] for every `m` that `v` sees
    /// the front of (`v·m v.z > 0`; the same operations as its body after
    /// the test): it depends on `v` alone, so a caller with several normals
    /// for one `v` computes it once. Only for the distributions that keep
    /// the default `g1` (those with a [`Self::family_ggx`]). Written out
    /// again rather than called from `g1`: called, the coats' lobes (which
    /// inline `g1`) cost about 100 instructions more a path vertex.
    #[inline(always)]
    fn g1_front(&self, v: Vec3) -> f32 {
        let xy = (self.alpha_u() * v.x).powi(2) + (self.alpha_v() * v.y).powi(2);
        if xy == 0.0 {
            return 1.0;
        }
        Self::g1_from_tan2(xy / (v.z * v.z))
    }

    /// Separable Smith shadowing-masking.
    #[inline]
    fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.g1(wi, m) * self.g1(wo, m)
    }

    /// Density of visible normals from `wi`: D(m) G1(wi, m) |wi·m| / cos θi.
    #[inline]
    fn pdf_visible(&self, wi: Vec3, m: Vec3) -> f32 {
        self.d(m) * self.g1(wi, m) * wi.dot(m).abs() / wi.z
    }

    /// Density of all normals: D(m) cos θm.
    #[inline]
    fn pdf_all(&self, m: Vec3) -> f32 {
        self.d(m) * m.z
    }

    /// Sample a visible normal from `wi` (wi.z > 0). Returns (m, pdf).
    #[inline]
    fn sample_visible(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        let m = visible_normal(self, wi, u);
        (m, self.pdf_visible(wi, m))
    }

    /// The normal of [`Self::sample_visible`] alone, for callers that do not
    /// read its density (D and G1 of wi are then not computed: the call is
    /// not inlined, so they were).
    #[inline]
    fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        self.sample_visible(wi, u).0
    }

    /// Sample a normal ∝ D(m) cos θm. Returns (m, pdf).
    #[inline]
    fn sample_all(&self, u: Vec2) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u(), self.alpha_v());
        let (sin_phi, cos_phi, alpha2) = if au == av {
            let (s, c) = (2.0 * PI * u.y).sin_cos();
            (s, c, au * au)
        } else {
            let ratio = av / au;
            let tmp = ratio * (2.0 * PI * u.y).tan();
            let mut cos_phi = (tmp * tmp + 1.0).sqrt().recip();
            cos_phi = cos_phi.copysign((u.y - 0.5).abs() - 0.25);
            let sin_phi = cos_phi * tmp;
            let alpha2 = 1.0 / ((cos_phi / au).powi(2) + (sin_phi / av).powi(2));
            (sin_phi, cos_phi, alpha2)
        };
        let cos_theta = Self::sample_theta(alpha2, u.x);
        let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
        let m = Vec3::new(cos_phi * sin_theta, sin_phi * sin_theta, cos_theta);
        (m, self.pdf_all(m))
    }
}

/// A visible normal from `wi` by the slopes of the standard configuration
/// (`sample_visible_11`), stretched (Heitz 2014): the sampler of the
/// distributions of this file, with or without its density.
#[inline]
fn visible_normal<D: Distribution>(d: &D, wi: Vec3, u: Vec2) -> Vec3 {
    let (au, av) = (d.alpha_u(), d.alpha_v());
    let wi_s = Vec3::new(au * wi.x, av * wi.y, wi.z).normalize();
    let (sin_phi, cos_phi) = sincos_phi(wi_s);
    let s = D::sample_visible_11(wi_s.z, u);
    let slope = Vec2::new((cos_phi * s.x - sin_phi * s.y) * au, (sin_phi * s.x + cos_phi * s.y) * av);
    Vec3::new(-slope.x, -slope.y, 1.0).normalize()
}

/// Beckmann–Spizzichino distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beckmann {
    au: f32,
    av: f32,
}

impl Distribution for Beckmann {
    #[inline]
    fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        visible_normal(self, wi, u)
    }
    fn family_ggx() -> Option<bool> {
        Some(false)
    }
    #[inline]
    fn new(alpha_u: f32, alpha_v: f32) -> Self {
        Self { au: alpha_u.max(MIN_ALPHA), av: alpha_v.max(MIN_ALPHA) }
    }
    #[inline]
    fn alpha_u(&self) -> f32 {
        self.au
    }
    #[inline]
    fn alpha_v(&self) -> f32 {
        self.av
    }
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        let c2 = m.z * m.z;
        let r = (-((m.x / self.au).powi(2) + (m.y / self.av).powi(2)) / c2).exp() / (PI * self.au * self.av * c2 * c2);
        // r ≥ 0 or NaN, and NaN fails the first test: finite is below
        // infinity, one comparison (`is_finite` compiled to a
        // classification of the bits).
        if r * m.z > 1e-20 && r < f32::INFINITY {
            r
        } else {
            0.0
        }
    }
    #[inline]
    fn g1_from_tan2(a2tan2: f32) -> f32 {
        let a = a2tan2.sqrt().recip();
        if a >= 1.6 {
            return 1.0;
        }
        let a2 = a * a;
        (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2)
    }
    fn sample_visible_11(cos_theta_i: f32, u: Vec2) -> Vec2 {
        beckmann_visible_11::<false>(cos_theta_i, u)
    }
    #[inline]
    fn sample_theta(alpha2: f32, u: f32) -> f32 {
        (1.0 - alpha2 * (1.0 - u).ln()).sqrt().recip()
    }
}

/// Beckmann with the exact Smith G1, Λ(a) = (erf(a) − 1)/2 + e^{−a²}/(2a√π),
/// a = 1/(α tan θ). The visible-normal sampler draws this exact law, so a
/// pdf built on it is exact; [`Beckmann`] keeps Walter's rational G1 to
/// equal Mitsuba's `roughconductor`, whose pdf and sampler then disagree at
/// grazing angles (up to 0.25 % of the lobe's mass at 85°, which a
/// chi-square test detects). The coatings use this one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeckmannExact(Beckmann);

impl Distribution for BeckmannExact {
    #[inline]
    fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        visible_normal(self, wi, u)
    }
    fn family_ggx() -> Option<bool> {
        Some(false)
    }
    #[inline]
    fn new(alpha_u: f32, alpha_v: f32) -> Self {
        Self(Beckmann::new(alpha_u, alpha_v))
    }
    #[inline]
    fn alpha_u(&self) -> f32 {
        self.0.au
    }
    #[inline]
    fn alpha_v(&self) -> f32 {
        self.0.av
    }
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        self.0.d(m)
    }
    /// Λ(a) with erf(a) = 1 − P(t) e^{−a²}, t = 1 / (1 + p a) (Abramowitz
    /// and Stegun 7.1.26, |error| ≤ 1.5e-7): both terms share e^{−a²}, so
    /// Λ = e^{−a²} (1/(a√π) − P(t)) / 2, one exponential and no erf call
    /// (libm's `erff` and the exponential were about 150 instructions a
    /// call, three calls a path vertex of a Beckmann coat over Lambert;
    /// docs/bench.md). G1's error is at most 7.5e-8 (half erf's), about
    /// one unit in the last place of a G1 near 1 (a test against f64).
    #[inline]
    fn g1_from_tan2(a2tan2: f32) -> f32 {
        let a = a2tan2.sqrt().recip();
        if a >= 4.0 {
            return 1.0; // Λ < 1e-8
        }
        beckmann_exact_g1(a)
    }
    fn sample_visible_11(cos_theta_i: f32, u: Vec2) -> Vec2 {
        beckmann_visible_11::<true>(cos_theta_i, u)
    }
    #[inline]
    fn sample_theta(alpha2: f32, u: f32) -> f32 {
        Beckmann::sample_theta(alpha2, u)
    }
}

/// Beckmann's visible slopes at cos θi = `cos_theta_i` from `u` (Jakob's
/// inversion, as Mitsuba's `roughconductor`: an initial guess from
/// erf(√(−ln u)) refined by three Newton steps on the slopes' CDF, which
/// holds erf(cot θ)). In the coats ([`BeckmannExact`], `FAST`) both erfs
/// are Abramowitz and Stegun 7.1.26 (|error| ≤ 1.5e-7, 4e-7 in f32) with
/// the exponentials the sampler has anyway (e^{−cot²θ}, and e^{ln u} = u):
/// libm's `erff` was about 120 instructions a call (docs/bench.md). Where
/// the sample must equal Mitsuba's ([`Beckmann`]) both stay libm's: three
/// Newton steps do not take a grazing sample from 7.1.26's guess to the
/// same root, and its weight moved by 1e-4 relative (`builtin.rs`).
fn beckmann_visible_11<const FAST: bool>(cos_theta_i: f32, u: Vec2) -> Vec2 {
    let tan_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt() / cos_theta_i;
    let cot_i = tan_i.recip();
    let e_cot = (-cot_i * cot_i).exp();
    let maxval = if FAST { 1.0 - erfc_factor(cot_i) * e_cot } else { libm::erff(cot_i) };
    let u = u.clamp(Vec2::splat(1e-6), Vec2::splat(1.0 - 1e-6));
    let a = (-u.x.ln()).sqrt();
    let erf_a = if FAST { 1.0 - erfc_factor(a) * u.x } else { libm::erff(a) };
    let mut x = maxval - (maxval + 1.0) * erf_a;
    let ux = u.x * (1.0 + maxval + INV_SQRT_PI * tan_i * e_cot);
    for _ in 0..3 {
        let slope = erfinv(x);
        let value = 1.0 + x + INV_SQRT_PI * tan_i * (-slope * slope).exp() - ux;
        let derivative = 1.0 - slope * tan_i;
        x -= value / derivative;
    }
    Vec2::new(erfinv(x), erfinv(2.0 * u.y - 1.0))
}

/// [`BeckmannExact`]'s G1 at a = 1 / (α tan θ) < 4, out of line: inlined
/// into the coat's lobe it cost the smooth coats, whose G1 is mostly 1
/// (a ≥ 4), 33 instructions a path vertex (docs/bench.md).
#[inline(never)]
fn beckmann_exact_g1(a: f32) -> f32 {
    // Λ ≥ 0; the approximation's error may take a tiny Λ below it.
    let lambda = (0.5 * (-a * a).exp() * (INV_SQRT_PI / a - erfc_factor(a))).max(0.0);
    (1.0 + lambda).recip()
}

/// Abramowitz and Stegun 7.1.26: erfc(a) = P(t) e^{−a²} for a ≥ 0, with
/// t = 1 / (1 + p a) and |erf's error| ≤ 1.5e-7; this returns P(t) (0 at
/// a = ∞), the caller supplying e^{−a²}, which it often has already.
#[inline]
fn erfc_factor(a: f32) -> f32 {
    let t = 1.0 / (1.0 + 0.327_591_1 * a);
    t * (0.254_829_6 + t * (-0.284_496_74 + t * (1.421_413_8 + t * (-1.453_152 + t * 1.061_405_4))))
}

/// GGX / Trowbridge–Reitz distribution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ggx {
    au: f32,
    av: f32,
}

impl Distribution for Ggx {
    #[inline]
    fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        visible_normal(self, wi, u)
    }
    fn family_ggx() -> Option<bool> {
        Some(true)
    }
    #[inline]
    fn new(alpha_u: f32, alpha_v: f32) -> Self {
        Self { au: alpha_u.max(MIN_ALPHA), av: alpha_v.max(MIN_ALPHA) }
    }
    #[inline]
    fn alpha_u(&self) -> f32 {
        self.au
    }
    #[inline]
    fn alpha_v(&self) -> f32 {
        self.av
    }
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        let t = (m.x / self.au).powi(2) + (m.y / self.av).powi(2) + m.z * m.z;
        let r = 1.0 / (PI * self.au * self.av * t * t);
        // r ≥ 0 or NaN, and NaN fails the first test: finite is below
        // infinity, one comparison (`is_finite` compiled to a
        // classification of the bits).
        if r * m.z > 1e-20 && r < f32::INFINITY {
            r
        } else {
            0.0
        }
    }
    #[inline]
    fn g1_from_tan2(a2tan2: f32) -> f32 {
        2.0 / (1.0 + (1.0 + a2tan2).sqrt())
    }
    fn sample_visible_11(cos_theta_i: f32, u: Vec2) -> Vec2 {
        let mut p = square_to_disk_concentric(u);
        let s = 0.5 * (1.0 + cos_theta_i);
        let a = (1.0 - p.x * p.x).max(0.0).sqrt();
        p.y = a * (1.0 - s) + p.y * s;
        let z = (1.0 - p.length_squared()).max(0.0).sqrt();
        let sin_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt();
        let norm = 1.0 / (sin_i * p.y + cos_theta_i * z);
        Vec2::new(cos_theta_i * p.y - sin_i * z, p.x) * norm
    }
    #[inline]
    fn sample_theta(alpha2: f32, u: f32) -> f32 {
        let tan2 = alpha2 * u / (1.0 - u);
        (1.0 + tan2).sqrt().recip()
    }
}

/// Inverse error function in single precision (Giles 2010, "Approximating
/// the erfinv function", GPU Computing Gems): relative error 1.25e-7 over
/// (−1, 1) in exact arithmetic, about one unit in the last place of an
/// f32, what Dr.Jit's `erfinv` uses. (A Newton step against `libm::erff`
/// refined it until 2026: it gained nothing at f32 precision and was about
/// 150 instructions of each of the Beckmann sampler's five calls; tests:
/// `erfinv_inverts_erf`, `erfinv_against_f64`.)
pub fn erfinv(x: f32) -> f32 {
    if x <= -1.0 {
        return f32::NEG_INFINITY;
    }
    if x >= 1.0 {
        return f32::INFINITY;
    }
    let mut w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 {
        w -= 2.5;
        let mut p = 2.810_226_4e-8_f32;
        p = 3.432_739_4e-7 + p * w;
        p = -3.523_387_7e-6 + p * w;
        p = -4.391_506_5e-6 + p * w;
        p = 0.000_218_580_87 + p * w;
        p = -0.001_253_725 + p * w;
        p = -0.004_177_681_6 + p * w;
        p = 0.246_640_72 + p * w;
        1.501_409_4 + p * w
    } else {
        w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_26_f32;
        p = 0.000_100_950_56 + p * w;
        p = 0.001_349_343_2 + p * w;
        p = -0.003_673_428_4 + p * w;
        p = 0.005_739_507_7 + p * w;
        p = -0.007_622_461 + p * w;
        p = 0.009_438_870_5 + p * w;
        p = 1.001_674 + p * w;
        2.832_976_8 + p * w
    };
    p * x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact and the rational Smith G1 of Beckmann agree to Walter et
    /// al.'s stated 0.35 % (so the coats' switch to the exact form changes
    /// values by no more), and the exact one is G1 = 1 / (1 + Λ) at a
    /// hand-computed point: a = 1 gives Λ = (erf 1 − 1)/2 + e⁻¹/(2√π)
    /// = −0.0786496 + 0.1037769 = 0.0251273.
    /// The exact G1's erf approximation (Abramowitz and Stegun 7.1.26)
    /// against Λ in f64 with libm's erf: within 2e-7 of G1 (its bound is
    /// 7.5e-8, plus the f32 rounding of the operations), and never above 1.
    #[test]
    fn beckmann_exact_g1_against_f64() {
        let mut worst = 0.0f64;
        for k in 0..=4000 {
            let a2tan2 = 10f32.powf(-3.0 + 6.0 * k as f32 / 4000.0);
            let a = 1.0 / (a2tan2 as f64).sqrt();
            let lambda = 0.5 * (libm::erf(a) - 1.0) + 0.5 * (-a * a).exp() / (a * std::f64::consts::PI.sqrt());
            let exact = 1.0 / (1.0 + lambda);
            let g = BeckmannExact::g1_from_tan2(a2tan2);
            assert!(g <= 1.0, "a2tan2 {a2tan2}: G1 {g}");
            worst = worst.max((g as f64 - exact).abs());
        }
        assert!(worst <= 2e-7, "worst |G1 − G1(f64)| {worst}");
    }

    #[test]
    fn beckmann_exact_g1() {
        assert!((BeckmannExact::g1_from_tan2(1.0) - 1.0 / 1.025_127_3).abs() < 2e-6);
        for k in 1..400 {
            let t2 = (k as f32 / 40.0).powi(2);
            let (e, r) = (BeckmannExact::g1_from_tan2(t2), Beckmann::g1_from_tan2(t2));
            assert!((e - r).abs() <= 0.0035 * e, "a2tan2 {t2}: exact {e}, rational {r}");
        }
    }
    use crate::warp::square_to_uniform_sphere;
    use rand::{Rng, SeedableRng};

    fn projected_area<D: Distribution>(d: D, wi: Vec3) -> f64 {
        // ∫ D(m) max(0, wi·m) dm over the sphere, estimated with a fixed seed.
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let n = 400_000;
        let mut acc = 0.0f64;
        for _ in 0..n {
            let m = square_to_uniform_sphere(Vec2::new(rng.random(), rng.random()));
            if m.z > 0.0 {
                acc += (d.d(m) * wi.dot(m).max(0.0)) as f64;
            }
        }
        acc * 4.0 * std::f64::consts::PI / n as f64
    }

    #[test]
    fn d_normalised_projected_area() {
        // ∫ D(m) cos θm dm = 1; 400k uniform samples at alpha 0.5 have a
        // relative standard error below 0.5 %, so 2 % is a 4-sigma bound.
        for d in [Ggx::new(0.5, 0.5), Ggx::new(0.3, 0.7)] {
            let a = projected_area(d, Vec3::Z);
            assert!((a - 1.0).abs() < 0.02, "GGX {a}");
        }
        for d in [Beckmann::new(0.5, 0.5), Beckmann::new(0.4, 0.6)] {
            let a = projected_area(d, Vec3::Z);
            assert!((a - 1.0).abs() < 0.02, "Beckmann {a}");
        }
    }

    /// Against the inverse of f64's erf (Newton's method to convergence):
    /// within 4e-7 relative (the polynomial's 1.25e-7 and f32 rounding).
    #[test]
    fn erfinv_against_f64() {
        let mut worst = 0.0f64;
        for i in -9999..10000 {
            let x = i as f32 / 10000.0;
            let mut t = erfinv(x) as f64;
            for _ in 0..4 {
                t -= (libm::erf(t) - x as f64) / (2.0 / std::f64::consts::PI.sqrt() * (-t * t).exp());
            }
            if t != 0.0 {
                worst = worst.max(((erfinv(x) as f64 - t) / t).abs());
            }
        }
        assert!(worst <= 4e-7, "worst relative error {worst}");
    }

    /// 7.1.26 as the sampler uses it, against f64's erf: within 5e-7
    /// absolute over a ∈ [0, 6] (the formula's 1.5e-7 and f32's rounding
    /// of its coefficients and steps; 4.1e-7 measured, at a = 0.251), and
    /// 1 at ∞. The sampler's Newton steps solve for the slope against this
    /// erf, so the error moves a sample's CDF by about that much.
    #[test]
    fn erf_7_1_26_against_f64() {
        let mut worst = (0.0f64, 0.0);
        for i in 0..=6000 {
            let a = i as f32 / 1000.0;
            let e = 1.0 - erfc_factor(a) * (-a * a).exp();
            let d = (e as f64 - libm::erf(a as f64)).abs();
            if d > worst.0 {
                worst = (d, a);
            }
        }
        assert!(worst.0 <= 5e-7, "worst error {worst:?}");
        assert_eq!(1.0 - erfc_factor(f32::INFINITY) * 0.0, 1.0);
    }

    #[test]
    fn erfinv_inverts_erf() {
        for i in -99..100 {
            let x = i as f32 / 100.0;
            let y = erfinv(x);
            assert!((libm::erff(y) - x).abs() < 2e-6, "{x}");
        }
    }

    #[test]
    fn visible_normal_pdf_integrates_to_one() {
        // The visible-normal density over m integrates to 1 for each wi
        // (GGX's G1 is exact for its distribution). Same bound as above.
        let d = Ggx::new(0.4, 0.4);
        let wi = Vec3::new(0.6, 0.0, 0.8);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let n = 400_000;
        let mut acc = 0.0f64;
        for _ in 0..n {
            let m = square_to_uniform_sphere(Vec2::new(rng.random(), rng.random()));
            if m.z > 0.0 {
                acc += d.pdf_visible(wi, m) as f64;
            }
        }
        let total = acc * 4.0 * std::f64::consts::PI / n as f64;
        assert!((total - 1.0).abs() < 0.02, "{total}");
    }

    #[test]
    fn sampled_normals_are_visible() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let wi = Vec3::new(0.9, 0.1, 0.2).normalize();
        let b = Beckmann::new(0.3, 0.3);
        let g = Ggx::new(0.3, 0.6);
        for _ in 0..10_000 {
            let u = Vec2::new(rng.random(), rng.random());
            for (m, pdf) in [b.sample_visible(wi, u), g.sample_visible(wi, u)] {
                assert!(m.is_finite() && pdf >= 0.0);
                assert!(wi.dot(m) >= -1e-4, "{m:?}");
            }
        }
    }
}
