//! The physical closed form of a rough coat over a glossy or delta base
//! (`form = "physical"`, the part of `coating.rs`'s `Stack` below the
//! innermost interface when the base is a microfacet lobe lamina knows the
//! roughness of: `torrancesparrow` with GGX or Beckmann and Smith masking,
//! `smoothconductor`).
//!
//! The lossless form evaluates the base at the Snell-refracted directions
//! (wi', wo') and scales it by T(θi) T(θo) a S / η². Measured against the
//! random walk (and, in issue #12, the geometric slab) that lobe is up to
//! twice too bright at its peak over a rough coat: the rough interface
//! spreads the transmitted light on the way in and on the way out, and a
//! smooth conductor under a rough coat is glossy, not a mirror.
//!
//! Here, in the spirit of Belcour 2018 (statistical operators: the lobes a
//! path goes through add their spreads), the base is evaluated at (wi', wo')
//! with a widened roughness
//!
//!   α_w^p = α_b^p + s(μi)^p + s(μo)^p,   s(μ) = c α_c (k0 + q (k(μ) − k0)),
//!   k(μ) = |μ/η − μ'| / (2 μ'),  k0 = |1 − 1/η| / 2,
//!
//! μ the cosine outside, μ' = cos θ' inside. k is the first-order tilt of the
//! base's half vector per unit slope of a coat microfacet: a facet of slope s
//! deflects the refracted direction by (μ/η − μ') s in the tangent plane, and
//! a deflection ε of one direction of a mirror pair moves their half vector
//! by ε / (2μ'). Beckmann coats: p = 2 (Gaussian slopes, variances add),
//! c = 0.85, q = 0.85; GGX coats: p = 4/3 (heavy tails add more linearly;
//! x^p = x ∛x, v^(1/p) = √v ∜v, no powf), c = 0.97, q = 0.6. Fitted by hand
//! to the lobe values of the walk on the nine stacks of
//! `examples/glossy_probe.rs` (`cargo run --release --example glossy_probe`
//! prints the comparison). Symmetric in (wi, wo): reciprocal.
//!
//! Energy:
//! - the widened lobe is renormalised to the base's own directional albedo,
//!   N = sqrt(A(μi', α_b)/A(μi', α_w) · A(μo', α_b)/A(μo', α_w)), A the
//!   single-scattering albedo of a mirror microfacet surface (tabulated once
//!   per process over (cos θ, α), GGX and Beckmann, on first use);
//! - through the interface: T(μi) in, T_in(μo') out, the interface's
//!   directional transmittance from inside (total internal reflection on
//!   tilted facets and the masking loss kept; [`Inner`], per material, only
//!   for a layer over such a base), as the geometric mean
//!   sqrt(T(μi) T_in(μi') T(μo) T_in(μo')) (exact at the mirror
//!   configuration, reciprocal); what the interface reflects back inside,
//!   R_in(μ'), returns to the base near its angle: the series
//!   1 / sqrt((1 − ρ R_in(μi') a)(1 − ρ R_in(μo') a));
//! - the light the base sends beyond the escape cone is trapped and leaves
//!   later, spread: a Kulla–Conty-style separable compensation
//!   ([`Compensation`]) from the albedo E(μ) of this closed form over a white
//!   base, computed once per material;
//! - a guard 1/sqrt(max(1, E(μi)) max(1, E(μo))) on the direct lobe where
//!   that white-base albedo exceeds 1.
//!
//! Sampling: the base is sampled inside with the roughness that depends on
//! wi alone (s(μo) := s(μi), visible normals) and refracted out, or, with
//! probability clamp(κ (1 − E(μi)), 0.05, 0.5), by the cosine distribution
//! outside (the compensation); `pdf` is that mixture's density (exact), the
//! weight is eval / pdf.
//!
//! Opaque external (Mitsuba) bases, Gaussian or V-cavity `torrancesparrow`,
//! a base under more than the innermost coat: the lossless form's
//! refracted-direction evaluation (no widening), since their roughness is
//! unknown here. A textured base roughness gets the widening and the inside
//! tables but no compensation.
//!
//! Measured against the walk (16–32 walks per point, albedo from sample
//! weights, lobe = mean f·cos over a 5° cap at the mirror), see the report
//! of issue #12 for the table; known misses: grazing (80°) albedo of rough
//! GGX coats +9 to +11 %, a Beckmann 0.4 / η 1.3 coat's lobe at 45–80°
//! (−12 to −38 %), GGX 0.6 / η 2 over GGX 0.5 gold (albedo −13 %, lobe
//! −20 %), and 1.3× the 1.5× cost budget over a coated conductor.

use crate::fresnel;
use crate::models::coating::{strata_qmc, Interface, Tables, TABLE_RES};
use crate::microfacet::{BeckmannExact, Distribution, Ggx};
use crate::models::torrance_sparrow::FresnelTerm;
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};
use std::sync::OnceLock;

/// A base lobe the physical form can widen: a microfacet conductor or
/// dielectric reflector with Smith masking (α = 0: a smooth conductor).
#[derive(Clone, Copy, Debug)]
pub struct GlossyLobe {
    pub ggx: bool,
    pub alpha_u: f32,
    pub alpha_v: f32,
    pub fresnel: FresnelTerm,
    pub specular: Spectrum,
}

impl GlossyLobe {
    /// The Fresnel factor at cos θ (no specular scale).
    #[inline]
    pub fn fresnel_at(&self, cos: f32) -> Spectrum {
        match self.fresnel {
            FresnelTerm::Conductor { eta, k } => fresnel::conductor(cos, eta, k),
            FresnelTerm::Dielectric { eta } => Spectrum::splat(fresnel::dielectric(cos, eta).0),
        }
    }
}

/// The widening coefficient c (fitted to the walk).
pub const WIDEN_GGX: f32 = 0.97;
pub const WIDEN_BECKMANN: f32 = 0.85;
/// The exponent by which the lobes' scales add: 2 for Beckmann (Gaussian
/// slopes: variances add), less for GGX's heavy tails (fitted).
pub const P_GGX: f32 = 4.0 / 3.0;
/// The cross term that stands for P_GGX without powers: α_w² = α_b² + s_i²
/// + s_o² + γ α_b sqrt(s_i² + s_o²).
pub const CROSS_GGX: f32 = 0.83;
pub const P_BECKMANN: f32 = 2.0;
/// How much of k's growth with the view angle is kept, k0 + q (k − k0)
/// with k0 = k at normal incidence (fitted).
pub const Q_GGX: f32 = 0.6;
pub const Q_BECKMANN: f32 = 0.85;

/// Entries of the albedo table over cos θ and over α.
const A_MU: usize = 32;
const A_ALPHA: usize = 32;
/// Largest roughness of the albedo table (beyond: clamped).
const A_ALPHA_MAX: f32 = 2.0;

/// A(μ, α): the directional albedo of a mirror microfacet surface (F = 1,
/// Smith masking), over μ in [0, 1] and α = A_ALPHA_MAX · t² in [0, A_ALPHA_MAX].
pub struct AlbedoTable {
    a: [[f32; A_ALPHA]; A_MU],
}

fn build<D: Distribution>() -> AlbedoTable {
    let mut a = [[1.0f32; A_ALPHA]; A_MU];
    const K: usize = 40;
    for (i, row) in a.iter_mut().enumerate() {
        let mu = (i as f32 / (A_MU - 1) as f32).max(2e-3);
        let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
        for (j, v) in row.iter_mut().enumerate() {
            let t = j as f32 / (A_ALPHA - 1) as f32;
            let alpha = (A_ALPHA_MAX * t * t).max(1e-4);
            let d = D::new(alpha, alpha);
            let mut acc = 0.0f64;
            for x in 0..K {
                for y in 0..K {
                    let u = Vec2::new((x as f32 + 0.5) / K as f32, (y as f32 + 0.5) / K as f32);
                    let (m, _) = d.sample_visible(wi, u);
                    let wo = crate::frame::reflect(wi, m);
                    if wo.z > 0.0 {
                        acc += d.g1(wo, m) as f64;
                    }
                }
            }
            *v = (acc / (K * K) as f64) as f32;
        }
    }
    AlbedoTable { a }
}

/// The tables of both distributions, built on first use.
pub fn albedo_table(ggx: bool) -> &'static AlbedoTable {
    static GGX: OnceLock<AlbedoTable> = OnceLock::new();
    static BECKMANN: OnceLock<AlbedoTable> = OnceLock::new();
    if ggx {
        GGX.get_or_init(build::<Ggx>)
    } else {
        BECKMANN.get_or_init(build::<BeckmannExact>)
    }
}

impl AlbedoTable {
    /// A(μ1, α) · A(μ2, α), the α weights computed once.
    #[inline]
    pub fn at2(&self, mu1: f32, mu2: f32, alpha: f32) -> f32 {
        let y = (alpha.max(0.0) / A_ALPHA_MAX).sqrt().min(1.0) * (A_ALPHA - 1) as f32;
        let j = (y as usize).min(A_ALPHA - 2);
        let t = y - j as f32;
        let row = |mu: f32| {
            let x = mu.clamp(0.0, 1.0) * (A_MU - 1) as f32;
            let i = (x as usize).min(A_MU - 2);
            let s = x - i as f32;
            let r0 = self.a[i][j] * (1.0 - t) + self.a[i][j + 1] * t;
            let r1 = self.a[i + 1][j] * (1.0 - t) + self.a[i + 1][j + 1] * t;
            r0 * (1.0 - s) + r1 * s
        };
        row(mu1) * row(mu2)
    }

    /// Bilinear lookup at (μ, α).
    #[inline]
    pub fn at(&self, mu: f32, alpha: f32) -> f32 {
        let x = mu.clamp(0.0, 1.0) * (A_MU - 1) as f32;
        let y = (alpha.max(0.0) / A_ALPHA_MAX).sqrt().min(1.0) * (A_ALPHA - 1) as f32;
        let (i, j) = ((x as usize).min(A_MU - 2), (y as usize).min(A_ALPHA - 2));
        let (s, t) = (x - i as f32, y - j as f32);
        let r0 = self.a[i][j] * (1.0 - t) + self.a[i][j + 1] * t;
        let r1 = self.a[i + 1][j] * (1.0 - t) + self.a[i + 1][j + 1] * t;
        r0 * (1.0 - s) + r1 * s
    }
}

/// The widening scale of one direction, c α_c k(μ) g(μ), with μ outside,
/// μ' inside and `g` the correction row of the coat's roughness.
#[inline]
pub fn widening(c_alpha: f32, q: f32, eta: f32, mu: f32, mu_in: f32, g: &[f32; CORR_MU]) -> f32 {
    if mu_in <= 0.0 {
        return 0.0;
    }
    let k0 = (1.0 - 1.0 / eta).abs() / 2.0;
    let k = (mu / eta - mu_in).abs() / (2.0 * mu_in);
    let k = k0 + q * (k - k0);
    c_alpha * k * correction_at(g, mu)
}

/// Nodes of the widening correction over the coat's roughness.
pub const CORR_ALPHA: [f32; 6] = [0.05, 0.1, 0.2, 0.3, 0.45, 0.6];
/// Nodes over the coat's relative IOR.
pub const CORR_ETA: [f32; 3] = [1.3, 1.5, 2.0];
/// Nodes over cos θ outside: 0.1 + 0.18 j.
pub const CORR_MU: usize = 6;

/// The cosine of node j of the correction.
pub fn correction_mu(j: usize) -> f32 {
    0.1 + 0.18 * j as f32
}

/// g at μ, linear between the nodes (clamped beyond).
#[inline]
fn correction_at(g: &[f32; CORR_MU], mu: f32) -> f32 {
    let x = ((mu - 0.1) / 0.18).clamp(0.0, (CORR_MU - 1) as f32);
    let j = (x as usize).min(CORR_MU - 2);
    let t = x - j as f32;
    g[j] * (1.0 - t) + g[j + 1] * t
}

/// The correction row of a coat of roughness `alpha` (linear between the
/// roughness nodes, clamped beyond).
pub fn correction_row(ggx: bool, alpha: f32, eta: f32) -> [f32; CORR_MU] {
    let table = if ggx { &crate::models::glossy_fit::GGX } else { &crate::models::glossy_fit::BECKMANN };
    let node = |xs: &[f32], x: f32| {
        let x = x.clamp(xs[0], xs[xs.len() - 1]);
        let i = xs.partition_point(|&v| v <= x).clamp(1, xs.len() - 1);
        (i, ((x - xs[i - 1]) / (xs[i] - xs[i - 1])).clamp(0.0, 1.0))
    };
    let (i, t) = node(&CORR_ALPHA, alpha);
    // A coat of lower index than the medium above (η < 1) takes the row of 1/η.
    let e = if eta.is_finite() && eta > 0.0 { eta.max(1.0 / eta) } else { 1.5 };
    let (k, u) = node(&CORR_ETA, e);
    let mut row = [0.0; CORR_MU];
    for (j, r) in row.iter_mut().enumerate() {
        let at = |k: usize| table[k][i - 1][j] * (1.0 - t) + table[k][i][j] * t;
        *r = at(k - 1) * (1.0 - u) + at(k) * u;
    }
    row
}

/// A multiplier on the correction, 1 except while `lamina glossy-fit`
/// (`examples/glossy_fit.rs`) searches the table's values.
pub static FIT_SCALE: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0x3f80_0000);

/// The base lobe under one coat, bound for a query.
#[derive(Clone, Copy, Debug)]
pub struct Widened {
    pub lobe: GlossyLobe,
    /// c α_c of the coat.
    pub c_alpha: f32,
    /// The exponent by which the scales add (2: variances).
    pub p: f32,
    /// How much of k's growth with the angle is kept (fitted).
    pub q: f32,
    /// The fitted correction of the widening over cos θ for this coat.
    pub g: [f32; CORR_MU],
    pub eta: f32,
}

impl Widened {
    /// `row`: the coat's correction row if precomputed (see [`Inner`]).
    pub fn new(lobe: GlossyLobe, coat_alpha: f32, coat_ggx: bool, eta: f32, row: Option<[f32; CORR_MU]>) -> Self {
        let (c, p, q) = if coat_ggx { (WIDEN_GGX, P_GGX, Q_GGX) } else { (WIDEN_BECKMANN, P_BECKMANN, Q_BECKMANN) };
        Self { lobe, c_alpha: c * coat_alpha, p, q, g: Self::scaled(row.unwrap_or_else(|| correction_row(coat_ggx, coat_alpha, eta))), eta }
    }

    /// The row times [`FIT_SCALE`] (1 outside the fit).
    #[inline]
    fn scaled(row: [f32; CORR_MU]) -> [f32; CORR_MU] {
        let scale = f32::from_bits(FIT_SCALE.load(std::sync::atomic::Ordering::Relaxed));
        if scale == 1.0 {
            row
        } else {
            row.map(|g| g * scale)
        }
    }

    /// The widened roughnesses (α_b^p + s_i^p + s_o^p)^(1/p) per axis; for
    /// GGX blended towards p = 2 by `grazing` (0 at normal incidence, 1 at
    /// the horizon): a rough base adds less at oblique views (fitted).
    #[inline]
    fn alphas(&self, si: f32, so: f32, grazing: f32) -> (f32, f32) {
        let (au, av) = (self.lobe.alpha_u, self.lobe.alpha_v);
        let e2 = si * si + so * so;
        if self.p == 2.0 {
            // Beckmann: variances add at normal incidence, the larger scale
            // alone towards grazing (a rough base adds less at oblique views).
            let s = e2.sqrt();
            let w = |a: f32| {
                let lo = (a * a + e2).sqrt();
                lo + (a.max(s) - lo) * grazing
            };
            let u = w(au);
            return (u, if av == au { u } else { w(av) });
        }
        // GGX: a cross term γ α_b s adds the heavy tails' more linear
        // growth (γ 0.83 matches p = 4/3 at α_b = s), fading out towards
        // grazing (p = 2 there), with two square roots.
        let s = e2.sqrt();
        let cross = CROSS_GGX * (1.0 - grazing) * s;
        let w = |a: f32| (a * a + e2 + cross * a).sqrt();
        let u = w(au);
        (u, if av == au { u } else { w(av) })
    }

    /// (f·cos inside at (wi_in, wo_in) with the symmetric widening, the
    /// sampling density of wo_in from wi_in, the Fresnel factor times the
    /// specular scale at the half vector, zero where not computed); μi, μo
    /// the outside cosines.
    #[inline]
    pub fn eval_pdf(
        &self,
        wi_in: Vec3,
        wo_in: Vec3,
        mu_i: f32,
        mu_o: f32,
        want_eval: bool,
        want_pdf: bool,
    ) -> (Spectrum, f32, Spectrum) {
        if wi_in.z <= 0.0 || wo_in.z <= 0.0 {
            return (Vec4::ZERO, 0.0, Vec4::ZERO);
        }
        let h = (wi_in + wo_in).normalize();
        if wi_in.dot(h) <= 0.0 || wo_in.dot(h) <= 0.0 {
            return (Vec4::ZERO, 0.0, Vec4::ZERO);
        }
        let ei = widening(self.c_alpha, self.q, self.eta, mu_i, wi_in.z, &self.g);
        let eo = widening(self.c_alpha, self.q, self.eta, mu_o, wo_in.z, &self.g);
        let pdf = if want_pdf {
            let (su, sv) = self.alphas(ei, ei, 1.0 - mu_i);
            if self.lobe.ggx {
                Ggx::new(su, sv).pdf_visible(wi_in, h) / (4.0 * wo_in.dot(h))
            } else {
                BeckmannExact::new(su, sv).pdf_visible(wi_in, h) / (4.0 * wo_in.dot(h))
            }
        } else {
            0.0
        };
        if !want_eval {
            return (Vec4::ZERO, pdf, Vec4::ZERO);
        }
        let (au, av) = self.alphas(ei, eo, 1.0 - 0.5 * (mu_i + mu_o));
        let dg = if self.lobe.ggx {
            let d = Ggx::new(au, av);
            d.d(h) * d.g(wi_in, wo_in, h)
        } else {
            let d = BeckmannExact::new(au, av);
            d.d(h) * d.g(wi_in, wo_in, h)
        } / (4.0 * wi_in.z);
        if dg == 0.0 {
            return (Vec4::ZERO, pdf, Vec4::ZERO);
        }
        // Renormalise to the base's own albedo at each end (geometric mean:
        // reciprocal).
        let table = albedo_table(self.lobe.ggx);
        let a0 = if self.lobe.alpha_u == self.lobe.alpha_v {
            self.lobe.alpha_u
        } else {
            (self.lobe.alpha_u * self.lobe.alpha_v).sqrt()
        };
        let aw = if au == av { au } else { (au * av).sqrt() };
        let n = ((table.at2(wi_in.z, wo_in.z, a0)) / table.at2(wi_in.z, wo_in.z, aw).max(1e-6)).sqrt();
        let f = match self.lobe.fresnel {
            FresnelTerm::Conductor { eta, k } => fresnel::conductor(wi_in.dot(h), eta, k),
            FresnelTerm::Dielectric { eta } => Spectrum::splat(fresnel::dielectric(wi_in.dot(h), eta).0),
        };
        let fs = f * self.lobe.specular;
        (fs * (dg * n), pdf, fs)
    }

    /// A direction inside drawn from the sampling density at wi_in (μi the
    /// outside cosine); None when it leaves below the surface.
    #[inline]
    pub fn sample(&self, wi_in: Vec3, mu_i: f32, u: Vec2) -> Option<Vec3> {
        let ei = widening(self.c_alpha, self.q, self.eta, mu_i, wi_in.z, &self.g);
        let (su, sv) = self.alphas(ei, ei, 1.0 - mu_i);
        let (m, _) =
            if self.lobe.ggx { Ggx::new(su, sv).sample_visible(wi_in, u) } else { BeckmannExact::new(su, sv).sample_visible(wi_in, u) };
        let w = crate::frame::reflect(wi_in, m);
        (w.z > 0.0 && w.is_finite()).then_some(w)
    }
}

/// The interface seen from inside: directional transmittance and
/// reflectance over cos θ inside, total internal reflection and the masking
/// loss included (1024 R2 points per entry, as the physical form's other
/// tables).
#[derive(Clone, Debug, PartialEq)]
pub struct Inner {
    t_in: [f32; TABLE_RES],
    r_in: [f32; TABLE_RES],
    /// The light the direct lobe misses (see [`Compensation`]); None when
    /// the base's roughness is not a constant.
    pub comp: Option<Compensation>,
    /// The widening correction of this interface (None for a smooth one).
    pub row: Option<[f32; CORR_MU]>,
}

/// Entries of the compensation's albedo table over cos θ outside.
const COMP_RES: usize = 32;

/// What the direct lobe misses, in the manner of Kulla and Conty 2017: the
/// light the base sends beyond the interface's escape cone is trapped, and
/// returns after more bounces, spread. With E(μ) the directional albedo of
/// the closed form over a white base (computed once per material), the
/// missing light is given back by the reciprocal, separable lobe
///
///   f_c cos θo = κ F_ms (1 − E(μi)) (1 − E(μo)) cos θo / (π (1 − Ē)),
///   F_ms = F̄² Ē / (1 − F̄ (1 − Ē)),
///
/// Ē = 2 ∫ E μ dμ, F̄ the base's Fresnel at cos 0.5, κ = κ0 t̄ / (t̄ + m)
/// the fraction of it that leaves rather than being lost on the
/// microsurface (t̄, r̄ the interface's diffuse transmittance and
/// reflectance from inside, m = 1 − r̄ − t̄ what it masks; κ0 = 0.35 fitted
/// to the walk on the stacks of `examples/glossy_probe.rs`). Over a white
/// base, with κ ≤ 1, the albedo stays ≤ 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Compensation {
    e: [f32; COMP_RES],
    pub e_avg: f32,
    /// 2 ∫ (1 − E) μ dμ (1 − Ē up to the table's interpolation).
    pub d_avg: f32,
    /// κ for this interface: κ0 t̄ / (t̄ + m), with t̄ the fraction of diffuse
    /// light from inside that leaves and m the fraction the microsurface
    /// masks (1 − r̄ − t̄): trapped light meets the interface many times.
    pub kappa: f32,
}


/// κ (fitted to the walk).
pub const KAPPA: f32 = 0.35;

impl Compensation {
    #[inline]
    fn e(&self, mu: f32) -> f32 {
        let x = mu.clamp(0.0, 1.0) * (COMP_RES - 1) as f32;
        let i = (x as usize).min(COMP_RES - 2);
        let t = x - i as f32;
        self.e[i] * (1.0 - t) + self.e[i + 1] * t
    }

    /// (1 − E(μ)) clamped to [0, 1].
    #[inline]
    pub fn deficit(&self, mu: f32) -> f32 {
        (1.0 - self.e(mu)).clamp(0.0, 1.0)
    }

    /// The guard on the direct lobe, 1 / sqrt(max(1, E(μ))) per direction:
    /// where the white-base closed form exceeds 1 (measured up to 2.7 % near
    /// normal incidence under a Beckmann 0.3, η 1.3 coat) it is scaled back
    /// to 1, reciprocally (the product over μi and μo).
    #[inline]
    pub fn guard(&self, mu: f32) -> f32 {
        let e = self.e(mu);
        if e > 1.0 {
            e.sqrt().recip()
        } else {
            1.0
        }
    }

    /// f_c cos θo without the colour κ F_ms.
    #[inline]
    pub fn value(&self, mu_i: f32, mu_o: f32) -> f32 {
        self.deficit(mu_i) * self.deficit(mu_o) * mu_o / (std::f32::consts::PI * self.d_avg.max(1e-3))
    }

    /// κ F_ms for the base's Fresnel at cos 0.5.
    #[inline]
    pub fn colour(&self, f: Spectrum) -> Spectrum {
        let e = self.e_avg;
        f * f * (self.kappa * e) / (Vec4::ONE - f * (1.0 - e)).max(Vec4::splat(1e-3))
    }

    /// The probability of proposing the compensation lobe (by the cosine
    /// distribution) once the base is chosen.
    #[inline]
    pub fn probability(&self, mu_i: f32) -> f32 {
        (self.kappa * self.deficit(mu_i)).clamp(0.05, 0.5)
    }
}

impl Inner {
    pub fn new(interface: Interface, eta: f32) -> Self {
        let (mut t_in, mut r_in) = ([0.0; TABLE_RES], [0.0; TABLE_RES]);
        for i in 0..TABLE_RES {
            let mu = (i as f32 / (TABLE_RES - 1) as f32).max(1e-4);
            let (mut r, mut t) = (0.0f64, 0.0f64);
            let n = strata_qmc(interface, 1.0 / eta, mu, 1024, 7919 + i as u32, |rw, _, tw, _| {
                r += rw as f64;
                t += tw as f64;
            });
            r_in[i] = (r / n as f64) as f32;
            t_in[i] = (t / n as f64) as f32;
        }
        let row = match interface {
            Interface::Smooth => None,
            Interface::Beckmann(d) => Some(correction_row(false, d.alpha_u(), eta)),
            Interface::Ggx(d) => Some(correction_row(true, d.alpha_u(), eta)),
        };
        Self { t_in, r_in, comp: None, row }
    }

    /// Add the compensation for a base lobe of constant roughness `alpha`
    /// (GGX or Beckmann) under `interface`: E(μ) by sampling the stack's
    /// closed form over a white base of that roughness (4096 points per
    /// entry, the stack's own sampler).
    pub fn with_compensation(mut self, interface: Interface, eta: f32, tables: &Tables, ggx: bool, alpha: f32) -> Self {
        use crate::bsdf::{Bsdf, Context};
        use crate::models::coating::{Form, Layer, Sampling, Stack, TableRef};
        use crate::models::torrance_sparrow::{Masking, TorranceSparrow};
        let mut t = tables.clone();
        t.glossy = Some(std::sync::Arc::new(self.clone()));
        let layer =
            [Layer { interface, eta, sigma_d: Vec4::ZERO, specular: Vec4::ONE, tables: Some(TableRef::fixed(&t)) }];
        let white = FresnelTerm::Conductor { eta: Vec4::ZERO, k: Vec4::ONE };
        fn albedo<B: Bsdf + crate::models::coating::AlbedoEstimate>(s: &Stack<B>, mu: f32) -> f32 {
            let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
            const N: usize = 4096;
            const G: f64 = 1.220_744_084_605_759_5; // the R3 sequence (Roberts 2018)
            let (a1, a2, a3) = (1.0 / G, 1.0 / (G * G), 1.0 / (G * G * G));
            let mut acc = 0.0f64;
            for k in 0..N {
                let k = k as f64 + 0.5;
                let u = Vec2::new(((a2 * k) % 1.0) as f32, ((a3 * k) % 1.0) as f32);
                if let Some(x) = s.sample(&Context::default(), wi, ((a1 * k) % 1.0) as f32, u) {
                    acc += x.weight.x as f64;
                }
            }
            (acc / N as f64) as f32
        }
        let mut e = [0.0f32; COMP_RES];
        for (i, v) in e.iter_mut().enumerate() {
            let mu = (i as f32 / (COMP_RES - 1) as f32).max(0.02);
            *v = if ggx {
                let base = TorranceSparrow {
                    distribution: Ggx::new(alpha, alpha),
                    fresnel: white,
                    masking: Masking::Smith,
                    sample_visible: true,
                    specular: Vec4::ONE,
                };
                albedo(&Stack { layers: &layer, base: &base, sampling: Sampling::Global, form: Form::Physical }, mu)
            } else {
                let base = TorranceSparrow {
                    distribution: BeckmannExact::new(alpha, alpha),
                    fresnel: white,
                    masking: Masking::Smith,
                    sample_visible: true,
                    specular: Vec4::ONE,
                };
                albedo(&Stack { layers: &layer, base: &base, sampling: Sampling::Global, form: Form::Physical }, mu)
            }
            .clamp(0.0, 2.0);
        }
        const M: usize = 256;
        let mut avg = 0.0f64;
        let mut davg = 0.0f64;
        let c = Compensation { e, e_avg: 0.0, d_avg: 0.0, kappa: 0.0 };
        let (r_bar, t_bar) = (tables.absorbed.r_bar[0], tables.absorbed.t_bar[0]);
        let masked = (1.0 - r_bar - t_bar).max(0.0);
        for k in 0..M {
            let mu = (k as f32 + 0.5) / M as f32;
            avg += (c.e(mu).min(1.0) * mu) as f64;
            davg += (c.deficit(mu) * mu) as f64;
        }
        self.comp = Some(Compensation {
            e,
            e_avg: (2.0 * avg / M as f64).clamp(0.0, 0.999) as f32,
            d_avg: (2.0 * davg / M as f64).clamp(1e-3, 1.0) as f32,
            kappa: KAPPA * t_bar / (t_bar + masked).max(1e-3),
        });
        self
    }
    #[inline]
    pub fn t_in(&self, mu: f32) -> f32 {
        Tables::lookup(&self.t_in, mu)
    }
    #[inline]
    pub fn r_in(&self, mu: f32) -> f32 {
        Tables::lookup(&self.r_in, mu)
    }
}
