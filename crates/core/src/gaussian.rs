//! Gaussian (in angle) microfacet distribution, for the Torrance–Sparrow model.
//!
//! D(m) = c · exp(−(θm/σ)²), θm = angle between m and n, σ = `alpha` in radians (Torrance & Sparrow
//! 1967; Blinn 1977, "Models of light reflection for computer synthesized pictures"; Cook & Torrance
//! 1982; lecture: "D – distribution term: Gaussian, Beckmann, etc."). D(m) = 0 for θm ≥ π/2.
//!
//! - Normalisation ∫ D cos θm dω = 1 over the hemisphere: c = 1 / (π I(σ)), I(σ) = ∫₀^{π/2}
//!   e^{−θ²/σ²} sin 2θ dθ (no elementary form). σ < 0.45: I = σ F(σ) + e^{−(π/2σ)²} σ⁴ / (2 (π/2)²),
//!   F = Dawson's integral by its Taylor series (∫₀^∞ e^{−θ²/σ²} sin 2θ dθ = σ F(σ), less the tail past
//!   π/2 to leading asymptotic order); σ ≥ 0.45: 10-point Gauss–Legendre (constant nodes, 10 exps).
//!   Measured: I within 3.7e-8 relative over σ ∈ [1e-4, 1e4] (`tests::normalisation_constant`);
//!   ∫ D cos dω = 1 ± 8.3e-8 with the f32 `d` for σ ∈ {1e-4, 0.01, 0.1, 0.3, 0.45, 0.7, 1.5, 2, 10, 1e4}
//!   (`tests::normalised_projected_area`); `new` costs ≈ 45–55 ns (`tests::constructor_and_g1_cost`).
//! - For small σ D ≈ Beckmann(α = σ): D_gauss/D_beckmann at θ = 0, σ, 2σ, 3σ is 1.000067, 0.999933,
//!   1.000335, 1.003678 at σ = 0.01 and 1.0067, 0.9934, 1.0359, 1.481 at σ = 0.1 (ln ratio ≈
//!   σ²(2/3 − 2k² + 2k⁴/3) at θ = kσ; `tests::d_matches_beckmann_for_small_sigma`).
//! - Masking: the exact Smith G1 = cos θv / A(v), A(v) = ∫ D(m) max(0, v·m) dω (projected area). The
//!   φ integral is elementary, leaving A = cos θv + 2∫_{π/2−θv}^{π/2} D(θ) sin θ (r − a·atan(r/a)) dθ,
//!   a = cos θv cos θ, r = √(sin²θv sin²θ − a²). G1 / t is tabulated once per process (lazily on the
//!   first `g1`; 64×64 f32 plus ghost borders, a 17 KB static, ≈ 8 ms to build) over q = σ/(1+σ) and
//!   t = cos θv / (q sin θv + cos θv), both in [0, 1]; row q = 0 is Beckmann's exact Smith G1 (the σ → 0
//!   limit), q = 1 is σ = ∞ (D = 1/π). Bicubic Catmull–Rom lookup, ≈ 25–45 ns (Beckmann's rational
//!   G1: 5 ns). Measured error ≤ 2.1e-5 absolute and relative (random σ ∈ [1e-3, 10] incl. grazing, and
//!   dense sweeps for σ ∈ [1e-4, 1e3]) against an independent 2-D quadrature; the 1-D formula itself
//!   agrees to 5e-8 (`tests::g1_table_accuracy`). G1 ∈ [0, 1], = 1 at the normal, non-increasing in θv
//!   (`tests::g1_range_and_limits`). Beckmann's G1 at α = σ, the cheap alternative, errs by up to
//!   0.17 %, 1.5 %, 7.5 %, 7.7 % at σ = 0.1, 0.3, 0.7, 1.5 (same test), so it is not used.
//! - Sampling, both exact by rejection (each pdf returned is the density of what is drawn):
//!   all normals ∝ D cos θm from the truncated Rayleigh θ = σ √(−ln(1 − u (1 − e^{−(π/2σ)²}))),
//!   accepted with probability sin 2θ / 2θ; visible normals ∝ D(m) max(0, wi·m) from the envelope
//!   cos θi · θ e^{−θ²/σ²} + sin θi · B θ e^{−θ²/2σ²} max(0, cos φ) (B = max of θ e^{−θ²/2σ²} on
//!   [0, π/2]; φ relative to wi), which bounds sin θ max(0, wi·m) e^{−θ²/σ²} in (θ, φ); both parts are
//!   truncated Rayleigh laws with closed-form masses. Lowest acceptance 32 % over σ ∈ [1e-3, 100] and
//!   all θi (`tests::rejection_acceptance_rates`). The first attempt uses `u` itself; the accept coin
//!   and retries come from a SplitMix64 stream seeded with the bits of `u`. After 64 failed attempts
//!   (probability ≤ 1.3e-11) a sample returns pdf 0. `pdf_all` = D cos θm exactly; `pdf_visible` =
//!   D G1 (wi·m) / cos θi, exact up to the G1 table error (the sampler is normalised by the true A(wi));
//!   its integral over m is 1 ± 1.8e-5 (`tests::visible_pdf_integrates_to_one`). Histograms of both
//!   samplers pass a chi-square test against the pdfs (`tests::sampling_histograms`).
//!
//! Parameters: `Gaussian::new(alpha_u, alpha_v)`. Isotropic only: anisotropy is NOT supported, and
//! unequal values are replaced by their mean σ = (alpha_u + alpha_v)/2; `alpha_u()` and `alpha_v()` both
//! return σ. σ is clamped to [1e-4, 1e4] (NaN → 1e-4; σ = 0 is not a smooth surface here).
//!
//! `TorranceSparrow<Gaussian>`: every (masking, sample_visible) pair is valid (Smith or V-cavity,
//! visible or all normals): weight = eval/pdf and sample pdf = pdf() to ≤ 2e-5, wo histograms pass a
//! chi-square test, σ ∈ {0.05, 0.3, 1}, θi ∈ {0°, 45°, 80°} (`tests::torrance_sparrow_consistency`).
//! Reciprocal (D, G1·G1 and the V-cavity G are symmetric in wi, wo). Energy with F = 1 (conductor
//! η = 0, k = 1): max directional albedo 1 + 1e-7 (normal incidence, σ ≤ 0.1, where G ≈ 1 and the
//! albedo is ∫ D cos to f32 rounding); e.g. Smith 0.998 / 0.964 / 0.900 at σ = 0.3, θi = 0° / 45° /
//! 75°, and 0.412 at σ = 1.5, θi = 0° (`tests::torrance_sparrow_albedo`, which prints the grid).
//! Finite, non-negative results for degenerate directions and σ ∈ {0, 1e-9, 1e-4, 2, 10, 1e4, 1e9, ∞,
//! NaN} (`tests::degenerate_inputs_finite`).
//! The trait's stretch-based hooks (`g1_from_tan2`, `sample_visible_11`, `sample_theta`) get their
//! σ = 1 (α = 1) meaning; the overridden `d`, `g1`, `pdf_visible`, `pdf_all`, `sample_visible` and
//! `sample_all` do not use them.

use crate::frame::sincos_phi;
use crate::microfacet::{Distribution, MIN_ALPHA};
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_PI_2, PI};
use std::sync::OnceLock;

/// Largest σ represented (beyond it D is flat to f32 precision: D = 1/π).
pub const MAX_SIGMA: f32 = 1e4;

/// Rejection attempts before a sample gives up (returns pdf 0).
const MAX_TRIES: u32 = 64;

/// Gaussian-in-angle microfacet distribution (isotropic).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    sigma: f32,
    inv_s2: f32,
    /// D(n) = c, so that ∫ D cos θ dω = 1.
    c: f32,
    /// q = σ / (1 + σ), the table's roughness coordinate.
    q: f32,
    /// Lower table row and the interpolation weight of the next one.
    row: u32,
    fq: f32,
}

impl Gaussian {
    /// The effective σ (the common value of `alpha_u`, `alpha_v`).
    #[inline]
    pub fn sigma(&self) -> f32 {
        self.sigma
    }

    /// D as a function of θm.
    #[inline]
    pub fn d_theta(&self, theta: f32) -> f32 {
        let r = self.c * (-theta * theta * self.inv_s2).exp();
        if r.is_finite() {
            r
        } else {
            0.0
        }
    }

    /// Smith G1 of a direction with cos θ = `cos_t`, sin θ = `sin_t` (any common positive scale).
    #[inline]
    fn g1_cs(&self, cos_t: f32, sin_t: f32) -> f32 {
        if sin_t <= 0.0 {
            return 1.0;
        }
        let t = cos_t / (self.q * sin_t + cos_t);
        if t.is_nan() || t <= 0.0 {
            return 0.0;
        }
        let t = t.min(1.0);
        let tab = g1_table();
        let x = t * (NT - 1) as f32;
        let j = (x as usize).min(NT - 2);
        let ft = x - j as f32;
        let i = (self.row as usize).min(NQ - 2);
        // Padded rows i..i+3 and columns j..j+3 are the table's i−1..i+2, j−1..j+2.
        let row = |r: &[f32; NT + 2]| catmull_rom(r[j], r[j + 1], r[j + 2], r[j + 3], ft);
        let h = catmull_rom(row(&tab[i]), row(&tab[i + 1]), row(&tab[i + 2]), row(&tab[i + 3]), self.fq);
        (t * h).clamp(0.0, 1.0)
    }

    /// θ drawn ∝ D(θ) cos θ sin θ on [0, π/2] (exact by rejection), or None after MAX_TRIES.
    fn sample_theta_all(inv_s2: f32, u0: f32, rng: &mut Stream) -> Option<f32> {
        let s2 = inv_s2.recip();
        let k = -(-(FRAC_PI_2 * FRAC_PI_2) * inv_s2).exp_m1();
        let mut u = u0;
        for _ in 0..MAX_TRIES {
            let theta = truncated_rayleigh(s2, k, u);
            // Target / envelope = sin θ cos θ / θ = sin 2θ / 2θ ≤ 1.
            if theta <= 0.0 || rng.next() * (2.0 * theta) < (2.0 * theta).sin() {
                return Some(theta);
            }
            u = rng.next();
        }
        None
    }
}

impl Distribution for Gaussian {
    /// σ = mean of `alpha_u`, `alpha_v` (isotropic only), clamped to [1e-4, 1e4].
    #[inline]
    fn new(alpha_u: f32, alpha_v: f32) -> Self {
        let raw = if alpha_u == alpha_v { alpha_u } else { 0.5 * (alpha_u + alpha_v) };
        let sigma = if raw.is_nan() { MIN_ALPHA } else { raw.clamp(MIN_ALPHA, MAX_SIGMA) };
        let c = (1.0 / (std::f64::consts::PI * norm_integral(sigma as f64))) as f32;
        let q = sigma / (1.0 + sigma);
        let x = q * (NQ - 1) as f32;
        let row = (x as u32).min(NQ as u32 - 2);
        Self { sigma, inv_s2: 1.0 / (sigma * sigma), c, q, row, fq: x - row as f32 }
    }
    #[inline]
    fn alpha_u(&self) -> f32 {
        self.sigma
    }
    #[inline]
    fn alpha_v(&self) -> f32 {
        self.sigma
    }

    /// c · exp(−θm²/σ²); θm from atan2 so that tiny σ keep their precision near the pole.
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        if m.z.is_nan() || m.z <= 0.0 {
            return 0.0;
        }
        let theta = (m.x * m.x + m.y * m.y).sqrt().atan2(m.z);
        self.d_theta(theta)
    }

    /// Smith G1 at σ = 1 of a direction with tan²θ = `a2tan2` (the trait's α = 1 configuration).
    fn g1_from_tan2(a2tan2: f32) -> f32 {
        if a2tan2.is_nan() || a2tan2 <= 0.0 {
            return 1.0;
        }
        Gaussian::new(1.0, 1.0).g1_cs(1.0, a2tan2.sqrt())
    }

    /// Slopes of a visible normal of the σ = 1 distribution seen at φ = 0 (the trait's α = 1
    /// configuration; the angle-Gaussian is not stretch-invariant, so no other σ derives from it).
    fn sample_visible_11(cos_theta_i: f32, u: Vec2) -> Vec2 {
        let c = cos_theta_i.clamp(1e-6, 1.0);
        let wi = Vec3::new((1.0 - c * c).max(0.0).sqrt(), 0.0, c);
        let (m, _) = Gaussian::new(1.0, 1.0).sample_visible(wi, u);
        if m.z > 0.0 {
            Vec2::new(-m.x / m.z, -m.y / m.z)
        } else {
            Vec2::ZERO
        }
    }

    /// cos θ of a normal drawn ∝ D cos θ for σ² = `alpha2` (exact, by rejection; 1 on failure).
    fn sample_theta(alpha2: f32, u: f32) -> f32 {
        let a2 = if alpha2.is_nan() {
            MIN_ALPHA * MIN_ALPHA
        } else {
            alpha2.clamp(MIN_ALPHA * MIN_ALPHA, MAX_SIGMA * MAX_SIGMA)
        };
        let inv_s2 = 1.0 / a2;
        let mut rng = Stream::new(u.to_bits() as u64 ^ ((alpha2.to_bits() as u64) << 32));
        Self::sample_theta_all(inv_s2, u, &mut rng).map_or(1.0, |t| t.cos())
    }

    /// Smith G1 = cos θv / A(v) from the table; 0 when `v` sees the back of `m`, 1 at the normal.
    #[inline]
    fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        let side = v.dot(m) * v.z;
        if side.is_nan() || side <= 0.0 {
            return 0.0;
        }
        self.g1_cs(v.z.abs(), (v.x * v.x + v.y * v.y).sqrt())
    }

    /// D(m) G1(wi) max(0, wi·m) / cos θi; 0 unless wi and m are on the front side.
    #[inline]
    fn pdf_visible(&self, wi: Vec3, m: Vec3) -> f32 {
        let dot = wi.dot(m);
        if !(wi.z > 0.0 && m.z > 0.0 && dot > 0.0) {
            return 0.0;
        }
        let p = self.d(m) * self.g1(wi, m) * dot / wi.z;
        if p.is_finite() {
            p
        } else {
            0.0
        }
    }

    /// D(m) cos θm.
    #[inline]
    fn pdf_all(&self, m: Vec3) -> f32 {
        if m.z.is_nan() || m.z <= 0.0 {
            return 0.0;
        }
        self.d(m) * m.z
    }

    /// Visible normal from `wi` (wi.z > 0), exact by rejection against the two-part envelope of the
    /// header. Returns (m, pdf_visible(wi, m)); (n, 0) when wi is below the horizon or all attempts fail.
    fn sample_visible(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        if !wi.is_finite() || wi.z <= 0.0 {
            return (Vec3::Z, 0.0);
        }
        let len = wi.length();
        let cos_i = (wi.z / len).min(1.0);
        let sin_i = ((wi.x * wi.x + wi.y * wi.y).sqrt() / len).min(1.0);
        let (sin_phi_i, cos_phi_i) = sincos_phi(wi);
        let (s, inv_s2) = (self.sigma, self.inv_s2);
        let t2 = FRAC_PI_2 * FRAC_PI_2;
        // Part 1: θ e^{−θ²/σ²} (uniform φ), mass cos θi · 2π R(σ); R(s) = s²/2 (1 − e^{−T²/s²}).
        let k1 = -(-t2 * inv_s2).exp_m1();
        let w1 = cos_i * 2.0 * PI * (0.5 * s * s * k1);
        // Part 2: B θ e^{−θ²/2σ²} max(0, cos φ), mass sin θi · B · 2 R(√2 σ).
        let k2 = -(-0.5 * t2 * inv_s2).exp_m1();
        let b = if s <= FRAC_PI_2 { s * (-0.5f32).exp() } else { FRAC_PI_2 * (-0.5 * t2 * inv_s2).exp() };
        let w2 = sin_i * b * 2.0 * (s * s * k2);
        let p1 = w1 / (w1 + w2);
        if !p1.is_finite() {
            return (Vec3::Z, 0.0);
        }
        let mut rng = Stream::new(((u.x.to_bits() as u64) << 32) | u.y.to_bits() as u64);
        let (mut uc, mut ut, mut up) = (u.x, u.x, u.y);
        let mut first = true;
        for _ in 0..MAX_TRIES {
            let part1 = uc < p1;
            if first {
                // Reuse u.x for both the part choice and θ (rescaled within the chosen part).
                ut = if part1 { uc / p1 } else { (uc - p1) / (1.0 - p1) };
                ut = ut.clamp(0.0, 1.0 - f32::EPSILON);
                first = false;
            }
            let (theta, phi) = if part1 {
                (truncated_rayleigh(s * s, k1, ut), 2.0 * PI * up)
            } else {
                (truncated_rayleigh(2.0 * s * s, k2, ut), (2.0 * up - 1.0).clamp(-1.0, 1.0).asin())
            };
            let (sin_t, cos_t) = theta.sin_cos();
            let (sin_p, cos_p) = phi.sin_cos();
            let dot = cos_i * cos_t + sin_i * sin_t * cos_p;
            // Envelope and target, both divided by e^{−θ²/σ²}.
            let env = cos_i * theta + sin_i * b * theta * (0.5 * theta * theta * inv_s2).exp() * cos_p.max(0.0);
            let target = sin_t * dot.max(0.0);
            let accept = rng.next();
            if dot > 0.0 && cos_t > 0.0 && accept * env < target {
                let (mx, my) = (sin_t * cos_p, sin_t * sin_p);
                let m = Vec3::new(cos_phi_i * mx - sin_phi_i * my, sin_phi_i * mx + cos_phi_i * my, cos_t);
                let pdf = self.pdf_visible(wi, m);
                return if pdf > 0.0 { (m, pdf) } else { (Vec3::Z, 0.0) };
            }
            uc = rng.next();
            ut = rng.next();
            up = rng.next();
        }
        (Vec3::Z, 0.0)
    }

    /// Normal drawn ∝ D(m) cos θm (exact, by rejection); returns (m, pdf_all(m)), (n, 0) on failure.
    fn sample_all(&self, u: Vec2) -> (Vec3, f32) {
        let mut rng = Stream::new(((u.x.to_bits() as u64) << 32) | u.y.to_bits() as u64);
        let Some(theta) = Self::sample_theta_all(self.inv_s2, u.x, &mut rng) else {
            return (Vec3::Z, 0.0);
        };
        let (sin_t, cos_t) = theta.sin_cos();
        let (sin_p, cos_p) = (2.0 * PI * u.y).sin_cos();
        let m = Vec3::new(sin_t * cos_p, sin_t * sin_p, cos_t);
        let pdf = self.pdf_all(m);
        if pdf > 0.0 && pdf.is_finite() {
            (m, pdf)
        } else {
            (Vec3::Z, 0.0)
        }
    }
}

/// Catmull–Rom spline through p0..p3 at p1 + f (p2 − p1).
#[inline]
fn catmull_rom(p0: f32, p1: f32, p2: f32, p3: f32, f: f32) -> f32 {
    p1 + 0.5 * f * (p2 - p0 + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)))
}

/// θ ∈ [0, π/2] with density ∝ θ e^{−θ²/s²} there, by inversion; `k` = 1 − e^{−(π/2)²/s²}.
#[inline]
fn truncated_rayleigh(s2: f32, k: f32, u: f32) -> f32 {
    (s2 * -(-u * k).ln_1p()).max(0.0).sqrt().min(FRAC_PI_2)
}

/// SplitMix64 (Steele, Lea & Flood 2014): the accept coins and retries of the rejection samplers.
struct Stream(u64);

impl Stream {
    #[inline]
    fn new(seed: u64) -> Self {
        Self(seed ^ 0x6A09_E667_F3BC_C909)
    }
    #[inline]
    fn next(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 40) as f32 * (1.0 / 16_777_216.0)
    }
}

/// Switch from the Dawson series to Gauss–Legendre for I(σ).
const SIGMA_SPLIT: f64 = 0.45;

/// 10-point Gauss–Legendre on [0, π/2] for I(σ): (θk², wk · sin 2θk).
const GL10: [(f64, f64); 10] = [
    (2.4034380344123147, 0.002145651696459357),
    (2.1456898478185993, 0.02469350393883896),
    (1.7397746926560433, 0.08303517818750705),
    (1.2673943654047, 0.1643390861013877),
    (0.8141882324861044, 0.22578658007580693),
    (0.44685552468051054, 0.22578658007580693),
    (0.1980340930772311, 0.1643390861013877),
    (0.06339877629947518, 0.08303517818750705),
    (0.011231545044904577, 0.024693503938838946),
    (0.0004199943866308324, 0.0021456516964593504),
];

/// I(σ) = ∫₀^{π/2} e^{−θ²/σ²} sin 2θ dθ, so that c = 1 / (π I).
fn norm_integral(sigma: f64) -> f64 {
    let inv_s2 = 1.0 / (sigma * sigma);
    if sigma < SIGMA_SPLIT {
        // Dawson F(σ) = Σ (−2σ²)ⁿ σ / (2n+1)!!; 10 terms reach 1e-13 at σ = 0.45.
        let (mut term, mut f) = (sigma, 0.0);
        for n in 0..10 {
            f += term;
            term *= -2.0 * sigma * sigma / (2 * n + 3) as f64;
        }
        let t2 = std::f64::consts::FRAC_PI_2 * std::f64::consts::FRAC_PI_2;
        sigma * f + (-t2 * inv_s2).exp() * sigma.powi(4) / (2.0 * t2)
    } else {
        GL10.iter().map(|&(t2, w)| w * (-t2 * inv_s2).exp()).sum()
    }
}

// ---------------------------------------------------------------------------------------------
// The G1 table.

const NQ: usize = 64;
const NT: usize = 64;

/// H = G1 / t on the NQ × NT grid, padded by one linearly extrapolated ghost row and column on
/// each side (so the bicubic Catmull–Rom lookup needs no branches).
type Table = [[f32; NT + 2]; NQ + 2];

fn g1_table() -> &'static Table {
    static TABLE: OnceLock<Table> = OnceLock::new();
    TABLE.get_or_init(build_table)
}

fn build_table() -> Table {
    let gl = gauss_legendre::<24>();
    let mut tab = [[0f32; NT + 2]; NQ + 2];
    for i in 0..NQ {
        let q = i as f64 / (NQ - 1) as f64;
        for j in 0..NT {
            let t = j as f64 / (NT - 1) as f64;
            tab[i + 1][j + 1] = table_entry(q, t, &gl) as f32;
        }
        let r = &mut tab[i + 1];
        r[0] = 2.0 * r[1] - r[2];
        r[NT + 1] = 2.0 * r[NT] - r[NT - 1];
    }
    let ghost = |a: [f32; NT + 2], b: [f32; NT + 2]| std::array::from_fn(|j| 2.0 * a[j] - b[j]);
    tab[0] = ghost(tab[1], tab[2]);
    tab[NQ + 1] = ghost(tab[NQ], tab[NQ - 1]);
    tab
}

/// Table value H = G1 / t at (q, t), with σ = q / (1 − q), cot θv = q t / (1 − t). H = (q sin θv +
/// cos θv) / A(v) is smooth and finite on the whole square (H = q / A(π/2) at grazing), so the
/// bilinear lookup of G1 = t H keeps its relative accuracy down to grazing.
fn table_entry(q: f64, t: f64, gl: &[(f64, f64)]) -> f64 {
    if t >= 1.0 {
        return 1.0;
    }
    let a = t / (1.0 - t);
    if q <= 0.0 {
        // σ → 0: Beckmann, G1 = 1/(1 + Λ(a)); H = G1 (1 + a) / a → 2√π as a → 0.
        return if a <= 0.0 { 2.0 * std::f64::consts::PI.sqrt() } else { beckmann_g1_exact(a) * (1.0 + a) / a };
    }
    let sigma = if q >= 1.0 { f64::INFINITY } else { q / (1.0 - q) };
    let theta_v = 1f64.atan2(q * a);
    let (sin_v, cos_v) = theta_v.sin_cos();
    (q * sin_v + cos_v) / projected_area_f64(sigma, theta_v, gl)
}

/// Beckmann's exact Smith G1 = 1 / (1 + Λ), Λ = (e^{−a²}/(a√π) − erfc a) / 2, a = cot θ / α.
pub fn beckmann_g1_exact(a: f64) -> f64 {
    if a <= 0.0 {
        return 0.0;
    }
    let lambda = 0.5 * ((-a * a).exp() / (a * std::f64::consts::PI.sqrt()) - libm::erfc(a));
    1.0 / (1.0 + lambda.max(0.0))
}

/// Smith G1 of the angle-Gaussian in f64 (σ may be ∞); the reference of the tests.
#[cfg(test)]
fn smith_g1_f64(sigma: f64, theta_v: f64, gl: &[(f64, f64)]) -> f64 {
    let cos_v = theta_v.cos().max(0.0);
    cos_v / projected_area_f64(sigma, theta_v, gl)
}

/// Projected area A(v) = ∫ D max(0, v·m) dω by the 1-D integral of the header, in f64.
fn projected_area_f64(sigma: f64, theta_v: f64, gl: &[(f64, f64)]) -> f64 {
    use std::f64::consts::FRAC_PI_2 as T;
    let cos_v = theta_v.cos().max(0.0);
    let (c, inv_s2) = if sigma.is_finite() {
        (1.0 / (std::f64::consts::PI * norm_integral(sigma)), 1.0 / (sigma * sigma))
    } else {
        (std::f64::consts::FRAC_1_PI, 0.0)
    };
    let theta_c = T - theta_v;
    // D is negligible (< e^{−36} of its value at θc) beyond θ² = θc² + 36 σ².
    let hi = if inv_s2 > 0.0 { T.min((theta_c * theta_c + 36.0 / inv_s2).sqrt()) } else { T };
    let len = hi - theta_c;
    if len <= 0.0 {
        return cos_v;
    }
    // θ = θc + len s², s ∈ [0, 1] in two panels; the integrand starts as (θ − θc)^{3/2}.
    let mut extra = 0.0;
    for panel in 0..2 {
        for &(x, w) in gl {
            let s = 0.25 * (1.0 + x) + 0.5 * panel as f64;
            let delta = len * s * s;
            let theta = theta_c + delta;
            let a = cos_v * theta.cos();
            let r = (delta.sin() * (theta - theta_v).cos()).max(0.0).sqrt();
            let bracket = if a <= 0.0 {
                r
            } else {
                let x = r / a;
                if x < 0.05 {
                    let x2 = x * x;
                    a * x * x2 * (1.0 / 3.0 - x2 * (1.0 / 5.0 - x2 * (1.0 / 7.0 - x2 / 9.0)))
                } else {
                    r - a * x.atan()
                }
            };
            let d = c * (-theta * theta * inv_s2).exp();
            extra += 0.25 * w * 2.0 * len * s * d * theta.sin() * 2.0 * bracket;
        }
    }
    cos_v + extra
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on the Legendre recurrence).
fn gauss_legendre<const N: usize>() -> [(f64, f64); N] {
    let mut out = [(0.0, 0.0); N];
    for (i, o) in out.iter_mut().enumerate() {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (N as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=N {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            dp = N as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-15 {
                break;
            }
        }
        *o = (x, 2.0 / ((1.0 - x * x) * dp * dp));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::{Bsdf, Context};
    use crate::microfacet::Beckmann;
    use crate::models::torrance_sparrow::{FresnelTerm, Masking, TorranceSparrow};
    use crate::spectrum::Spectrum;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::{FRAC_PI_2 as T64, PI as PI64};
    use std::hint::black_box;
    use std::time::Instant;

    /// Composite Gauss–Legendre of `f` over [a, b].
    fn quad(f: &dyn Fn(f64) -> f64, a: f64, b: f64, panels: usize, gl: &[(f64, f64)]) -> f64 {
        let h = (b - a) / panels as f64;
        let mut s = 0.0;
        for p in 0..panels {
            let (lo, hi) = (a + p as f64 * h, a + (p + 1) as f64 * h);
            for &(x, w) in gl {
                s += w * 0.5 * (hi - lo) * f(0.5 * (hi + lo) + 0.5 * (hi - lo) * x);
            }
        }
        s
    }

    fn d_f64(sigma: f64, theta: f64) -> f64 {
        (-theta * theta / (sigma * sigma)).exp() / (PI64 * norm_integral(sigma))
    }

    fn dir(theta: f64, phi: f64) -> Vec3 {
        Vec3::new((theta.sin() * phi.cos()) as f32, (theta.sin() * phi.sin()) as f32, theta.cos() as f32)
    }

    /// Independent reference for Smith G1: A(v) = ∫∫ D max(0, v·m) sin θ dφ dθ by brute-force 2-D
    /// quadrature (φ split at the kink of max(0, ·), so each piece is smooth), G1 = cos θv / A.
    fn g1_reference(sigma: f64, theta_v: f64) -> f64 {
        let gl8 = gauss_legendre::<8>();
        let gl16 = gauss_legendre::<16>();
        let (sv, cv) = theta_v.sin_cos();
        let hi = (12.0 * sigma).min(T64);
        let f = |th: f64| {
            let (st, ct) = th.sin_cos();
            let (a, b) = (cv * ct, sv * st);
            let phi0 = if b <= a { PI64 } else { (-a / b).acos() };
            let g = quad(&|p: f64| a + b * p.cos(), 0.0, phi0, 1, &gl16);
            d_f64(sigma, th) * st * 2.0 * g
        };
        cv / quad(&f, 0.0, hi, 400, &gl8)
    }

    #[test]
    fn normalisation_constant() {
        // I(σ) against 400 panels of 20-point Gauss–Legendre in f64 (converged to 1e-15).
        let gl = gauss_legendre::<20>();
        let mut worst = 0f64;
        for k in 0..=200 {
            let sigma = 10f64.powf(-4.0 + 8.0 * k as f64 / 200.0);
            let hi = (12.0 * sigma).min(T64);
            let r = quad(&|t: f64| (-(t * t) / (sigma * sigma)).exp() * (2.0 * t).sin(), 0.0, hi, 400, &gl);
            worst = worst.max((norm_integral(sigma) - r).abs() / r);
        }
        println!("normalisation integral I(sigma): max rel error {worst:.2e} over sigma in [1e-4, 1e4]");
        assert!(worst < 2e-7);
    }

    #[test]
    fn normalised_projected_area() {
        // ∫ D cos θ dω = 2π ∫ D(θ) cos θ sin θ dθ with the f32 `d` itself; D is negligible past 12σ.
        let gl = gauss_legendre::<16>();
        let mut worst = 0f64;
        for sigma in [1e-4f32, 0.01, 0.1, 0.3, 0.45, 0.7, 1.5, 2.0, 10.0, 1e4] {
            let g = Gaussian::new(sigma, sigma);
            let hi = (12.0 * sigma as f64).min(T64);
            let f = |t: f64| g.d(dir(t, 0.3)) as f64 * t.cos() * t.sin() * 2.0 * PI64;
            let v = quad(&f, 0.0, hi, 200, &gl);
            println!("sigma {sigma}: integral D cos = {v:.8}");
            worst = worst.max((v - 1.0).abs());
        }
        println!("max |integral - 1| = {worst:.2e}");
        assert!(worst < 1e-5, "{worst}");
    }

    #[test]
    fn constructor_and_g1_cost() {
        let n = 1_000_000;
        let t0 = Instant::now();
        let mut acc = 0.0;
        for i in 0..n {
            let s = 0.01 + (i % 1000) as f32 * 2e-3;
            acc += black_box(Gaussian::new(black_box(s), black_box(s))).c;
        }
        let ctor = t0.elapsed().as_nanos() as f64 / n as f64;
        let g = Gaussian::new(0.3, 0.3);
        let t0 = Instant::now();
        for i in 0..n {
            let z = 0.05 + (i % 1000) as f32 * 9e-4;
            acc += g.g1(black_box(Vec3::new((1.0 - z * z).sqrt(), 0.0, z)), Vec3::Z);
        }
        let g1 = t0.elapsed().as_nanos() as f64 / n as f64;
        let b = Beckmann::new(0.3, 0.3);
        let t0 = Instant::now();
        for i in 0..n {
            let z = 0.05 + (i % 1000) as f32 * 9e-4;
            acc += b.g1(black_box(Vec3::new((1.0 - z * z).sqrt(), 0.0, z)), Vec3::Z);
        }
        let g1b = t0.elapsed().as_nanos() as f64 / n as f64;
        let t0 = Instant::now();
        black_box(build_table());
        let build = t0.elapsed().as_secs_f64() * 1e3;
        println!(
            "Gaussian::new {ctor:.0} ns, g1 {g1:.0} ns (Beckmann g1 {g1b:.0} ns), table build {build:.1} ms ({acc})"
        );
        // Loose bound: the machine is shared; the measured figure is what the header quotes.
        assert!(ctor < 2000.0);
    }

    #[test]
    fn d_matches_beckmann_for_small_sigma() {
        // Ratio D_gauss / D_beckmann = cπσ² · exp((tan²θ − θ²)/σ²) · cos⁴θ, with cπσ² = σ / F(σ)
        // ≈ 1 + 2σ²/3 (Dawson series; the tail past π/2 is e^{−(π/2σ)²}, nil), tan²θ − θ² ≈ 2θ⁴/3
        // and cos⁴θ ≈ e^{−2θ²}: at θ = kσ, ln ratio ≈ σ² (2/3 − 2k² + 2k⁴/3), i.e. at σ = 0.01
        // +6.7e-5, −6.7e-5, +3.3e-4, +3.7e-3 for k = 0..3. Checked against that series and the exact
        // f64 expression.
        for sigma in [0.01f32, 0.1] {
            let g = Gaussian::new(sigma, sigma);
            let b = Beckmann::new(sigma, sigma);
            let mut line = format!("sigma {sigma}: D_gauss/D_beckmann at theta = 0,1,2,3 sigma:");
            for k in 0..4 {
                let th = k as f64 * sigma as f64;
                let m = dir(th, 0.7);
                let ratio = g.d(m) / b.d(m);
                let s = sigma as f64;
                let expect =
                    s * s / norm_integral(s) * ((th.tan().powi(2) - th * th) / (s * s)).exp() * th.cos().powi(4);
                line += &format!(" {ratio:.6}");
                assert!((ratio as f64 - expect).abs() < 2e-5 * expect, "{ratio} vs {expect}");
                if sigma == 0.01 {
                    let kk = k as f64;
                    let series = 1e-4 * (2.0 / 3.0 - 2.0 * kk * kk + 2.0 * kk.powi(4) / 3.0);
                    assert!((ratio as f64 - 1.0 - series).abs() < 2e-5, "{ratio} vs 1 + {series}");
                }
            }
            println!("{line}");
        }
        // G1's σ → 0 limit is Beckmann's exact Smith G1 (row q = 0 of the table).
        let g = Gaussian::new(1e-3, 1e-3);
        let mut worst = 0f64;
        for k in 0..200 {
            let th = T64 * (1.0 - 10f64.powf(-4.0 * k as f64 / 200.0)) * 0.9999;
            let v = dir(th, 0.0);
            let expect = beckmann_g1_exact(1.0 / (th.tan() * 1e-3));
            worst = worst.max((g.g1(v, Vec3::Z) as f64 - expect).abs());
        }
        println!("G1 at sigma 1e-3 vs Beckmann's exact Smith G1: max abs diff {worst:.2e}");
        assert!(worst < 2e-4);
    }

    #[test]
    fn g1_table_accuracy() {
        let gl = gauss_legendre::<24>();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let (mut e_formula, mut e_abs, mut e_rel) = (0f64, 0f64, 0f64);
        let sigmas = [0.1, 0.3, 0.7, 1.5];
        let mut e_beck = [0f64; 4];
        // Random σ (log-uniform in [1e-3, 10]) and angles (a third of them within 1e-4..1 rad of
        // grazing), against the independent 2-D reference.
        for k in 0..400 {
            let sigma = if k < 200 { 10f64.powf(rng.random_range(-3.0..1.0)) } else { sigmas[k % 4] };
            let theta_v = if k % 3 == 0 {
                T64 * (1.0 - 10f64.powf(rng.random_range(-4.0..0.0)))
            } else {
                rng.random_range(0.0..T64)
            };
            let r = g1_reference(sigma, theta_v);
            e_formula = e_formula.max((smith_g1_f64(sigma, theta_v, &gl) - r).abs());
            let g = Gaussian::new(sigma as f32, sigma as f32);
            let t = g.g1(dir(theta_v, 0.0), Vec3::Z) as f64;
            e_abs = e_abs.max((t - r).abs());
            if r > 1e-4 {
                e_rel = e_rel.max((t - r).abs() / r);
            }
            if k >= 200 {
                let b = beckmann_g1_exact(1.0 / (theta_v.tan() * sigma));
                e_beck[k % 4] = e_beck[k % 4].max((b - r).abs() / r);
            }
        }
        // Dense sweeps at fixed σ (off the table rows) against the 1-D formula.
        for sigma in [1e-4f64, 1e-3, 0.01, 0.05, 0.1, 0.3, 0.7, 1.5, 5.0, 1e3] {
            let g = Gaussian::new(sigma as f32, sigma as f32);
            for k in 0..2000 {
                let theta_v = T64 * (k as f64 + 0.5) / 2000.0;
                let r = smith_g1_f64(sigma, theta_v, &gl);
                let t = g.g1(dir(theta_v, 1.1), Vec3::Z) as f64;
                e_abs = e_abs.max((t - r).abs());
                e_rel = e_rel.max((t - r).abs() / r);
            }
        }
        println!("G1: 1-D formula vs 2-D reference max abs {e_formula:.2e}; table max abs {e_abs:.2e} rel {e_rel:.2e}");
        println!(
            "Beckmann G1 at alpha = sigma: max rel error {:?} for sigma {sigmas:?}",
            e_beck.map(|e| (e * 1e4).round() / 1e4)
        );
        assert!(e_formula < 1e-6);
        assert!(e_abs < 5e-5 && e_rel < 5e-5);
    }

    #[test]
    fn g1_range_and_limits() {
        let m = Vec3::Z;
        for sigma in [0.0f32, 1e-4, 0.01, 0.3, 1.0, 2.0, 10.0, 1e4, f32::INFINITY, f32::NAN] {
            let g = Gaussian::new(sigma, sigma);
            assert_eq!(g.g1(Vec3::Z, m), 1.0);
            assert_eq!(g.g1(Vec3::X, m), 0.0);
            // v sees the back of m (v·m < 0 < v·n): zero.
            assert_eq!(g.g1(Vec3::new(0.6, 0.0, 0.8), Vec3::new(-0.9, 0.0, 0.436)), 0.0);
            let mut prev = 1.0;
            for k in 0..=1000 {
                let z = 1.0 - k as f32 / 1000.0;
                let v = Vec3::new((1.0 - z * z).max(0.0).sqrt(), 0.0, z);
                let x = g.g1(v, m);
                assert!((0.0..=1.0).contains(&x), "{sigma} {z} {x}");
                assert!(x <= prev + 1e-5, "G1 not decreasing: {sigma} {z} {x} > {prev}");
                prev = x;
            }
            // cos θ = 1e-7: G1 ≈ 1e-7 / A(grazing) (A → σ/(2√π) for small σ, so 3.5e-3 at σ = 1e-4).
            let x = g.g1(Vec3::new(1.0, 0.0, 1e-7), m) as f64;
            let r = smith_g1_f64(g.sigma as f64, 1e-7f64.acos(), &gauss_legendre::<24>());
            assert!((x - r).abs() < 1e-4 * r, "{sigma}: {x} vs {r}");
        }
    }

    #[test]
    fn visible_pdf_integrates_to_one() {
        // ∫ pdf_visible(wi, m) dω_m = A_true(wi) / A_table(wi): a check of the table against the
        // f32 D. θ by composite Gauss–Legendre on [0, min(π/2, 12σ)], φ by a 512-point trapezoid
        // (periodic; the kink of max(0, wi·m) costs < 1e-6).
        let gl = gauss_legendre::<8>();
        let mut worst = 0f64;
        for sigma in [0.01f32, 0.1, 0.3, 0.7, 1.5, 3.0] {
            let g = Gaussian::new(sigma, sigma);
            for deg in [0.0f64, 30.0, 60.0, 80.0, 89.0, 89.9] {
                let wi = dir(deg.to_radians(), 0.4);
                let f = |t: f64| {
                    let s: f64 =
                        (0..512).map(|k| g.pdf_visible(wi, dir(t, 2.0 * PI64 * k as f64 / 512.0)) as f64).sum();
                    s * 2.0 * PI64 / 512.0 * t.sin()
                };
                let v = quad(&f, 0.0, (12.0 * sigma as f64).min(T64), 60, &gl);
                worst = worst.max((v - 1.0).abs());
                assert!((v - 1.0).abs() < 2e-4, "sigma {sigma} theta_i {deg}: {v}");
            }
        }
        println!("integral of pdf_visible over m: max |x - 1| = {worst:.2e}");
    }

    /// Chi-square statistic and degrees of freedom, pooling bins expected below 5.
    fn chi2(obs: &[f64], exp: &[f64]) -> (f64, usize) {
        let (mut stat, mut dof, mut po, mut pe) = (0.0, 0usize, 0.0, 0.0);
        for (&o, &e) in obs.iter().zip(exp) {
            if e < 5.0 {
                po += o;
                pe += e;
            } else {
                stat += (o - e) * (o - e) / e;
                dof += 1;
            }
        }
        if pe >= 5.0 {
            stat += (po - pe) * (po - pe) / pe;
            dof += 1;
        } else if po > 20.0 {
            stat += 1e9; // counts where the pdf says there is (almost) nothing
        }
        (stat, dof.saturating_sub(1))
    }

    /// Histogram of `n` samples of directions in polar coordinates (β, γ) around `axis`
    /// (β ∈ [0, β_max] in NB bins plus an overflow bin, γ in NG bins) against the expected counts
    /// from integrating `pdf` over each bin; returns (chi2, dof, fraction of failed samples).
    fn histogram_test(
        axis: Vec3,
        beta_max: f64,
        n: usize,
        sample: &mut dyn FnMut(Vec2) -> Option<(Vec3, f32)>,
        pdf: &dyn Fn(Vec3) -> f32,
    ) -> (f64, usize, f64) {
        const NB: usize = 16;
        const NG: usize = 16;
        let axis = axis.normalize();
        let e1 = if axis.z.abs() < 0.9 { Vec3::Z.cross(axis).normalize() } else { Vec3::X.cross(axis).normalize() };
        let e2 = axis.cross(e1);
        let to_dir = |b: f64, gm: f64| {
            let (sb, cb) = (b.sin() as f32, b.cos() as f32);
            (axis * cb + (e1 * gm.cos() as f32 + e2 * gm.sin() as f32) * sb).normalize()
        };
        let mut obs = vec![0f64; NB * NG + 1];
        let mut rng = rand_pcg::Pcg64::seed_from_u64(17);
        let mut failed = 0usize;
        for _ in 0..n {
            let Some((w, p)) = sample(Vec2::new(rng.random(), rng.random())) else {
                failed += 1;
                continue;
            };
            assert!(p > 0.0 && p.is_finite() && w.is_finite());
            let cb = w.dot(axis) as f64;
            let sb = (w - axis * w.dot(axis)).length() as f64;
            let b = sb.atan2(cb);
            let gm = (w.dot(e2) as f64).atan2(w.dot(e1) as f64).rem_euclid(2.0 * PI64);
            if b >= beta_max {
                obs[NB * NG] += 1.0;
            } else {
                let i = ((b / beta_max * NB as f64) as usize).min(NB - 1);
                let j = ((gm / (2.0 * PI64) * NG as f64) as usize).min(NG - 1);
                obs[i * NG + j] += 1.0;
            }
        }
        let gl = gauss_legendre::<6>();
        let mut exp = vec![0f64; NB * NG + 1];
        for i in 0..NB {
            for j in 0..NG {
                let (b0, b1) = (beta_max * i as f64 / NB as f64, beta_max * (i + 1) as f64 / NB as f64);
                let (g0, g1) = (2.0 * PI64 * j as f64 / NG as f64, 2.0 * PI64 * (j + 1) as f64 / NG as f64);
                let v = quad(
                    &|b: f64| quad(&|gm: f64| pdf(to_dir(b, gm)) as f64, g0, g1, 2, &gl) * b.sin(),
                    b0,
                    b1,
                    2,
                    &gl,
                );
                exp[i * NG + j] = v * n as f64;
            }
        }
        // Overflow: what the pdf puts beyond β_max, by the same quadrature out to π.
        let rest = quad(
            &|b: f64| quad(&|gm: f64| pdf(to_dir(b, gm)) as f64, 0.0, 2.0 * PI64, 32, &gl) * b.sin(),
            beta_max,
            PI64,
            64,
            &gl,
        );
        exp[NB * NG] = rest * n as f64;
        let (stat, dof) = chi2(&obs, &exp);
        (stat, dof, failed as f64 / n as f64)
    }

    /// 5-sigma bound of a chi-square with `dof` degrees of freedom.
    fn chi2_bound(dof: usize) -> f64 {
        dof as f64 + 5.0 * (2.0 * dof as f64).sqrt()
    }

    #[test]
    fn sampling_histograms() {
        let n = 200_000;
        for sigma in [0.05f32, 0.3, 1.0, 3.0] {
            let g = Gaussian::new(sigma, sigma);
            let beta_max = (4.0 * sigma as f64).min(T64);
            let (stat, dof, fail) = histogram_test(
                Vec3::Z,
                beta_max,
                n,
                &mut |u| {
                    let (m, p) = g.sample_all(u);
                    assert_eq!(p, g.pdf_all(m));
                    (p > 0.0).then_some((m, p))
                },
                &|m| g.pdf_all(m),
            );
            println!("sample_all sigma {sigma}: chi2 {stat:.1} dof {dof} failures {fail}");
            assert!(stat < chi2_bound(dof) && fail == 0.0);
            for deg in [0.0f64, 45.0, 80.0, 89.5] {
                let wi = dir(deg.to_radians(), 1.0);
                let (stat, dof, fail) = histogram_test(
                    Vec3::Z,
                    beta_max,
                    n,
                    &mut |u| {
                        let (m, p) = g.sample_visible(wi, u);
                        assert_eq!(p, g.pdf_visible(wi, m));
                        assert!(wi.dot(m) > 0.0);
                        (p > 0.0).then_some((m, p))
                    },
                    &|m| g.pdf_visible(wi, m),
                );
                println!("sample_visible sigma {sigma} theta_i {deg}: chi2 {stat:.1} dof {dof} failures {fail}");
                assert!(stat < chi2_bound(dof) && fail == 0.0);
            }
        }
    }

    #[test]
    fn rejection_acceptance_rates() {
        // Acceptance = ∫ target / ∫ envelope = (A(wi)/c) / (W1 + W2) for sample_visible, and
        // (1/(2πc)) / R(σ) for sample_all, from the closed-form masses of the header.
        let gl = gauss_legendre::<24>();
        let t2 = T64 * T64;
        let mut worst = 1f64;
        for k in 0..=40 {
            let sigma = 10f64.powf(-3.0 + 5.0 * k as f64 / 40.0);
            let c = 1.0 / (PI64 * norm_integral(sigma));
            let r = |s: f64| -0.5 * s * s * (-t2 / (s * s)).exp_m1();
            worst = worst.min(1.0 / (2.0 * PI64 * c) / r(sigma));
            for j in 0..=30 {
                let th = T64 * j as f64 / 30.0;
                let (si, ci) = th.sin_cos();
                let b = if sigma <= T64 { sigma * (-0.5f64).exp() } else { T64 * (-0.5 * t2 / (sigma * sigma)).exp() };
                let w = ci * 2.0 * PI64 * r(sigma) + si * b * 2.0 * r(2f64.sqrt() * sigma);
                worst = worst.min(projected_area_f64(sigma, th, &gl) / c / w);
            }
        }
        println!("lowest rejection acceptance rate over sigma in [1e-3, 1e2], all angles: {worst:.3}");
        assert!(worst > 0.25);
        // Failure after MAX_TRIES attempts: (1 − acceptance)^64.
        println!("worst failure probability {:.1e}", (1.0 - worst).powi(MAX_TRIES as i32));
    }

    fn ts(sigma: f32, masking: Masking, sample_visible: bool) -> TorranceSparrow<Gaussian> {
        TorranceSparrow {
            distribution: Gaussian::new(sigma, sigma),
            fresnel: FresnelTerm::conductor(Spectrum::ZERO, Spectrum::ONE),
            masking,
            sample_visible,
            specular: Spectrum::ONE,
        }
    }

    const COMBOS: [(Masking, bool); 4] =
        [(Masking::Smith, true), (Masking::Smith, false), (Masking::VCavity, true), (Masking::VCavity, false)];

    #[test]
    fn torrance_sparrow_consistency() {
        let ctx = Context::default();
        let n = 100_000;
        for (masking, vis) in COMBOS {
            for sigma in [0.05f32, 0.3, 1.0] {
                let b = ts(sigma, masking, vis);
                for deg in [0.0f64, 45.0, 80.0] {
                    let wi = dir(deg.to_radians(), 0.5);
                    let mut worst_w = 0f32;
                    let mut worst_p = 0f32;
                    let (stat, dof, fail) = histogram_test(
                        Vec3::new(-wi.x, -wi.y, wi.z),
                        (8.0 * sigma as f64).min(PI64),
                        n,
                        &mut |u| {
                            let s = b.sample(&ctx, wi, 0.5, u)?;
                            let (f, p) = b.eval_pdf(&ctx, wi, s.wo);
                            worst_p = worst_p.max((s.pdf - p).abs() / p);
                            let w = f / s.pdf;
                            worst_w = worst_w.max((s.weight - w).abs().max_element() / w.max_element().max(1e-3));
                            Some((s.wo, s.pdf))
                        },
                        &|wo| b.pdf(&ctx, wi, wo),
                    );
                    println!(
                        "{masking:?} visible={vis} sigma {sigma} theta_i {deg}: chi2 {stat:.1} dof {dof} \
                         no-sample {fail:.4} |pdf-pdf()| {worst_p:.1e} |weight-eval/pdf| {worst_w:.1e}"
                    );
                    assert!(stat < chi2_bound(dof), "chi2");
                    assert!(worst_p < 1e-3 && worst_w < 1e-3);
                }
            }
        }
    }

    /// Directional albedo ∫ f cos dωo by quadrature over the half vector (dωo = 4 (wo·h) dωh),
    /// θh on [0, min(π/2, 10σ)].
    fn albedo_quadrature(b: &TorranceSparrow<Gaussian>, wi: Vec3, sigma: f32) -> f64 {
        let gl = gauss_legendre::<8>();
        let ctx = Context::default();
        let f = |th: f64| {
            let ring: f64 = (0..256)
                .map(|k| {
                    let h = dir(th, 2.0 * PI64 * (k as f64 + 0.5) / 256.0);
                    let wo = crate::frame::reflect(wi, h);
                    let dot = wo.dot(h);
                    if dot <= 0.0 || wo.z <= 0.0 {
                        0.0
                    } else {
                        (b.eval(&ctx, wi, wo).x * 4.0 * dot) as f64
                    }
                })
                .sum();
            ring * 2.0 * PI64 / 256.0 * th.sin()
        };
        quad(&f, 0.0, (10.0 * sigma as f64).min(T64), 40, &gl)
    }

    #[test]
    fn torrance_sparrow_albedo() {
        let (mut worst, mut at) = (0f64, String::new());
        for masking in [Masking::Smith, Masking::VCavity] {
            let mut line = format!("{masking:?} albedo (F = 1), theta_i 0/45/75/89 deg:");
            for sigma in [0.01f32, 0.1, 0.3, 0.7, 1.5, 2.0] {
                let b = ts(sigma, masking, true);
                line += &format!(" | sigma {sigma}:");
                for deg in [0.0f64, 45.0, 75.0, 89.0] {
                    let a = albedo_quadrature(&b, dir(deg.to_radians(), 0.2), sigma);
                    line += &format!(" {a:.5}");
                    assert!(a.is_finite() && a <= 1.0 + 1e-4, "{masking:?} {sigma} {deg}: {a}");
                    if a > worst {
                        (worst, at) = (a, format!("{masking:?} sigma {sigma} theta_i {deg}"));
                    }
                }
            }
            println!("{line}");
        }
        println!("max albedo {worst:.7} ({at})");
        // Cross-check one case by the sampler: mean weight = albedo.
        let b = ts(0.3, Masking::Smith, false);
        let wi = dir(45f64.to_radians(), 0.2);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let n = 200_000;
        let mc: f64 = (0..n)
            .map(|_| {
                b.sample(&Context::default(), wi, 0.5, Vec2::new(rng.random(), rng.random()))
                    .map_or(0.0, |s| s.weight.x as f64)
            })
            .sum::<f64>()
            / n as f64;
        let q = albedo_quadrature(&b, wi, 0.3);
        println!("sigma 0.3, 45 deg: albedo quadrature {q:.4}, sampled {mc:.4}");
        // Weights are ≤ ~2 here, so the standard error is < 0.003.
        assert!((mc - q).abs() < 0.01);
    }

    #[test]
    fn degenerate_inputs_finite() {
        let ctx = Context::default();
        let dirs = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(1.0, 0.0, 1e-7).normalize(),
            Vec3::new(-1.0, 0.0, 1e-7).normalize(),
            Vec3::new(0.6, 0.0, 0.8),
            Vec3::new(-0.6, 0.0, 0.8),
            Vec3::new(0.6, 0.0, -0.8),
            Vec3::new(0.0, 0.0, 0.0),
        ];
        let us = [Vec2::ZERO, Vec2::new(0.999_999_9, 0.999_999_9), Vec2::new(0.5, 0.0), Vec2::new(0.0, 0.5)];
        for (au, av) in [
            (0.0f32, 0.0f32),
            (1e-9, 1e-9),
            (1e-4, 1e-4),
            (0.2, 0.6),
            (2.0, 2.0),
            (10.0, 10.0),
            (1e4, 1e4),
            (1e9, 1e9),
            (f32::INFINITY, f32::INFINITY),
            (f32::NAN, f32::NAN),
        ] {
            let g = Gaussian::new(au, av);
            assert!(g.c.is_finite() && g.c > 0.0, "{au}: c = {}", g.c);
            for &a in &dirs {
                for &m in &dirs {
                    for x in [g.d(m), g.g1(a, m), g.pdf_visible(a, m), g.pdf_all(m), g.g(a, m, Vec3::Z)] {
                        assert!(x.is_finite() && x >= 0.0, "{au} {a:?} {m:?}: {x}");
                    }
                }
                for &u in &us {
                    for (m, p) in [g.sample_visible(a, u), g.sample_all(u)] {
                        assert!(m.is_finite() && p.is_finite() && p >= 0.0, "{au} {a:?} {u:?}: {m:?} {p}");
                    }
                }
            }
            for (masking, vis) in COMBOS {
                let b = TorranceSparrow { distribution: g, ..ts(0.5, masking, vis) };
                for &wi in &dirs {
                    for &wo in &dirs {
                        let (f, p) = b.eval_pdf(&ctx, wi, wo);
                        assert!(f.is_finite() && f.min_element() >= 0.0 && p.is_finite() && p >= 0.0);
                    }
                    for &u in &us {
                        if let Some(s) = b.sample(&ctx, wi, 0.5, u) {
                            assert!(s.weight.is_finite() && s.pdf > 0.0 && s.pdf.is_finite() && s.wo.is_finite());
                        }
                    }
                }
            }
        }
        // Anisotropic input is averaged; both accessors report it.
        let g = Gaussian::new(0.2, 0.6);
        assert_eq!((g.alpha_u(), g.alpha_v()), (0.4, 0.4));
        // Hand value: σ = 0.01, D(n) = c = 1/(π σ F(σ)) ≈ (1 + 2σ²/3)/(π σ²) = 3183.31.
        let g = Gaussian::new(0.01, 0.01);
        let expect = (1.0 + 2.0 * 1e-4 / 3.0) / (PI64 * 1e-4);
        assert!((g.d(Vec3::Z) as f64 - expect).abs() < 1e-5 * expect, "{}", g.d(Vec3::Z));
        // The trait's σ = 1 hooks.
        let _ = (Gaussian::g1_from_tan2(1.0), Gaussian::sample_visible_11(0.5, Vec2::splat(0.3)));
        let c = Gaussian::sample_theta(0.09, 0.4);
        assert!(c > 0.0 && c <= 1.0);
    }
}
