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
//! Here, in the spirit of Belcour 2018 (statistical operators: the variances
//! of the lobes a path goes through add), the base is evaluated at (wi', wo')
//! with a widened roughness
//!
//!   α_w² = α_b² + c² α_c² (k(μi)² + k(μo)²),   k(μ) = |μ/η − μ'| / (2 μ'),
//!
//! where μ is the cosine outside and μ' = cos θ' inside. k is the first-order
//! tilt of the base's half vector per unit slope of a coat microfacet: a facet
//! of slope s deflects the refracted direction by (μ/η − μ') s in the tangent
//! plane, and a deflection ε of one direction of a mirror pair moves their
//! half vector by ε / (2μ'). The sum is symmetric in (wi, wo), so the stack
//! stays reciprocal. c (below, `WIDEN`) was fitted to the random walk
//! (`cargo run --release --example glossy_probe` prints the comparison).
//!
//! Energy: the widened lobe is renormalised to the base's own directional
//! albedo, N = sqrt(A(μi', α_b)/A(μi', α_w) · A(μo', α_b)/A(μo', α_w)) with
//! A the single-scattering albedo of a mirror microfacet surface (tabulated
//! once per process over (cos θ, α), GGX and Beckmann, only when a material
//! needs it): spreading moves light, it does not absorb it.
//!
//! Sampling: the base is sampled inside with the roughness that depends on
//! wi alone, α_s² = α_b² + 2 c² α_c² k(μi)² (visible normals), and refracted
//! out; `pdf` is that density (exact), the weight is eval / pdf.

use crate::fresnel;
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

/// The widening coefficient c (fitted to the walk).
pub const WIDEN_GGX: f32 = 1.0;
pub const WIDEN_BECKMANN: f32 = 1.0;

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

/// The widening of one direction: c² α_c² k(μ)², with μ outside, μ' inside.
#[inline]
pub fn widening(c_alpha2: f32, eta: f32, mu: f32, mu_in: f32) -> f32 {
    if mu_in <= 0.0 {
        return 0.0;
    }
    let k = (mu / eta - mu_in).abs() / (2.0 * mu_in);
    c_alpha2 * k * k
}

/// The base lobe under one coat, bound for a query.
#[derive(Clone, Copy, Debug)]
pub struct Widened {
    pub lobe: GlossyLobe,
    /// c² α_c² of the coat.
    pub c_alpha2: f32,
    pub eta: f32,
}

impl Widened {
    pub fn new(lobe: GlossyLobe, coat_alpha: f32, eta: f32) -> Self {
        let c = if lobe.ggx { WIDEN_GGX } else { WIDEN_BECKMANN };
        Self { lobe, c_alpha2: (c * coat_alpha).powi(2), eta }
    }

    #[inline]
    fn alphas(&self, e: f32) -> (f32, f32) {
        ((self.lobe.alpha_u * self.lobe.alpha_u + e).sqrt(), (self.lobe.alpha_v * self.lobe.alpha_v + e).sqrt())
    }

    /// (f·cos inside at (wi_in, wo_in) with the symmetric widening, the
    /// sampling density of wo_in from wi_in); μi, μo the outside cosines.
    #[inline]
    pub fn eval_pdf(
        &self,
        wi_in: Vec3,
        wo_in: Vec3,
        mu_i: f32,
        mu_o: f32,
        want_eval: bool,
        want_pdf: bool,
    ) -> (Spectrum, f32) {
        if wi_in.z <= 0.0 || wo_in.z <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        let h = (wi_in + wo_in).normalize();
        if wi_in.dot(h) <= 0.0 || wo_in.dot(h) <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        let ei = widening(self.c_alpha2, self.eta, mu_i, wi_in.z);
        let eo = widening(self.c_alpha2, self.eta, mu_o, wo_in.z);
        let pdf = if want_pdf {
            let (su, sv) = self.alphas(2.0 * ei);
            if self.lobe.ggx {
                Ggx::new(su, sv).pdf_visible(wi_in, h) / (4.0 * wo_in.dot(h))
            } else {
                BeckmannExact::new(su, sv).pdf_visible(wi_in, h) / (4.0 * wo_in.dot(h))
            }
        } else {
            0.0
        };
        if !want_eval {
            return (Vec4::ZERO, pdf);
        }
        let (au, av) = self.alphas(ei + eo);
        let dg = if self.lobe.ggx {
            let d = Ggx::new(au, av);
            d.d(h) * d.g(wi_in, wo_in, h)
        } else {
            let d = BeckmannExact::new(au, av);
            d.d(h) * d.g(wi_in, wo_in, h)
        } / (4.0 * wi_in.z);
        if dg == 0.0 {
            return (Vec4::ZERO, pdf);
        }
        // Renormalise to the base's own albedo at each end (geometric mean:
        // reciprocal).
        let table = albedo_table(self.lobe.ggx);
        let a0 = (self.lobe.alpha_u * self.lobe.alpha_v).sqrt();
        let aw = (au * av).sqrt();
        let n = ((table.at(wi_in.z, a0) * table.at(wo_in.z, a0))
            / (table.at(wi_in.z, aw) * table.at(wo_in.z, aw)).max(1e-6))
        .sqrt();
        let f = match self.lobe.fresnel {
            FresnelTerm::Conductor { eta, k } => fresnel::conductor(wi_in.dot(h), eta, k),
            FresnelTerm::Dielectric { eta } => Spectrum::splat(fresnel::dielectric(wi_in.dot(h), eta).0),
        };
        (f * self.lobe.specular * (dg * n), pdf)
    }

    /// A direction inside drawn from the sampling density at wi_in (μi the
    /// outside cosine); None when it leaves below the surface.
    #[inline]
    pub fn sample(&self, wi_in: Vec3, mu_i: f32, u: Vec2) -> Option<Vec3> {
        let ei = widening(self.c_alpha2, self.eta, mu_i, wi_in.z);
        let (su, sv) = self.alphas(2.0 * ei);
        let (m, _) =
            if self.lobe.ggx { Ggx::new(su, sv).sample_visible(wi_in, u) } else { BeckmannExact::new(su, sv).sample_visible(wi_in, u) };
        let w = crate::frame::reflect(wi_in, m);
        (w.z > 0.0 && w.is_finite()).then_some(w)
    }
}
