//! Strauss's empirical lighting model (P. S. Strauss, "A Realistic Lighting
//! Model for Computer Animators", IEEE CG&A 10(6), 56–64, 1990; listed as an
//! empirical model on the lecture slide "BRDF – Types").
//!
//! Parameters: colour c ∈ [0,1] per channel, smoothness s ∈ [0,1], metalness
//! m ∈ [0,1], transparency t ∈ [0,1]. With x = θ/(π/2) ∈ [0,1] the normalised
//! angle of a direction to the normal, θl that of the light L, θv that of the
//! viewer V, β the angle between V and the mirror image of L, and kf = 1.12,
//! kg = 1.01, kj = 0.1:
//!
//! ```text
//! F(x) = (1/(x−kf)² − 1/kf²) / (1/(1−kf)² − 1/kf²)      F(0) = 0, F(1) = 1
//! G(x) = (1/(1−kg)² − 1/(x−kg)²) / (1/(1−kg)² − 1/kg²)  G(0) = 1, G(1) = 0
//! rd = (1 − s³)(1 − t)     d = 1 − m s     h = 3 / (1 − s)
//! rn = (1 − t) − rd = s³ (1 − t)
//! j  = F(xl) G(xl) G(xv)   rj = min(1, rn + (rn + kj) j)
//! Cs = 1 + m (1 − F(xl)) (c − 1)
//! Qd = cos θl · d rd c     Qs = cos^h β · rj Cs
//! ```
//!
//! The formulas were checked against public reproductions: the RenderMan
//! shading library of luisbarrancos/shrimp (`data/rib/shaders/
//! shrimp_shadingmodels.h`, `strauss()`, which also uses x = θ/(π/2)) and
//! several GLSL/RSL shaders that quote the same constants and rj, Cs, rd, d
//! (some of them pass cos θ to F and G instead of x; that is their slip, not
//! the model's).
//!
//! **From Strauss's Q to a BRDF.** Q is the reflected intensity per unit
//! light intensity: a light of intensity I from L gives radiance I·Q towards V,
//! and the paper's Lambertian term Qd = cos θl · ρ (with ρ = d rd c) must be
//! the BRDF ρ/π, so the light unit delivers irradiance π I cos θl. Hence
//! f(L → V) = Q / (π cos θl):
//!
//! ```text
//! f_d = d rd c / π                       (reciprocal, albedo d rd c)
//! f_s = rj Cs cos^h β / (π cos θl)       (Phong's original 1/cos θl form)
//! ```
//!
//! The specular lobe is left un-normalised, as in the paper (its peak is rj for
//! every s); its albedo is about 2 rj Cs/(h + 2), so it fades as s → 1.
//! Transparency only reduces reflection: the transmitted share is not a lobe.
//! f_s is not reciprocal (F(xl) in rj and Cs, and 1/cos θl), so the light
//! direction matters: in `TransportMode::Radiance` L = wo (lamina and Mitsuba
//! put the light on the wo side), and `eval` = f cos θwo becomes
//! `d rd c cos θo / π + rj Cs cos^h β / π`: the cosine cancels. In
//! `TransportMode::Importance` L = wi and `eval` = f(wi → wo) cos θwo, the
//! adjoint (f*(wi, wo) = f(wo, wi)). There 1/cos θl makes the energy albedo
//! grow without bound at grazing light. The one numerical guard is that
//! 1/cos θl uses max(cos θl, 1e-6) (within 0.2" of grazing).
//! Components: 0 = diffuse (DIFFUSE_REFLECTION|FRONT_SIDE), 1 = specular
//! (GLOSSY_REFLECTION|FRONT_SIDE). The constructor clamps c, s, m, t into
//! [0,1] (NaN becomes 0) and s to at most 1 − 1e-3, so h ≤ 3000 stays finite.
//!
//! **Status** (measured by the tests named here, white c unless stated):
//! - Light at the normal: F(0) = 0 gives j = 0, and the energy albedo is
//!   exactly d rd c + rn (1 + m(c − 1)) · 2/(h + 2). With s = m = t = 0 it is
//!   exactly c (`normal_incidence_energy_albedo`). But s = m = t = 0 is not
//!   purely diffuse: rj = kj j adds a white off-specular term (h = 3) for
//!   oblique light. With c = 1 it gives a radiance-mode albedo of 1.0011 at
//!   θv = 0 and 1.0053 at most (θv = 80°) (`s0_is_diffuse_plus_kj_term`).
//! - t = 1: no diffuse term, and zero for light at the normal. The model does
//!   not give "no reflection": rj = kj j leaves f_s = kj j Cs cos^h β/(π cos θl),
//!   whose radiance albedo is at most 0.0053 (`t1_leaves_only_kj_term`).
//! - Energy, radiance mode (∫ f(wo → wi) cos θo dwo, what Mitsuba's furnace
//!   sees): the maximum over s ∈ {0, .25, .5, .75, .9, .99, .999},
//!   m ∈ {0, .5, 1}, t ∈ {0, .5} and θ ∈ {0°, …, 89°} is 1.0053 (s = m = t = 0,
//!   θ = 80°). Above 1 only through the kj term. Importance mode
//!   (∫ f(wi → wo) cos θo dwo, the energy albedo): at most 1.0055 up to 70°,
//!   1.0184 at 80°, 1.0532 at 85°, 1.514 at 89° (s = 0.5). For s = 0.5 it reaches
//!   1.89, 6.78 and 50.8 at cos θl = 1e-2, 1e-3 and 1e-4: it diverges like
//!   1/cos θl whenever rn > 0 (`albedo_grid`). The lobe is un-normalised, so
//!   s = 0.999 reflects 0.37% at 30°.
//! - Reciprocity: no. Over the test's pairs (θ ∈ 10°–80°, Δφ ∈ {150°, 180°})
//!   and five parameter sets, max f(a→b)/f(b→a) = 2.43 (s = 0.9, m = 1,
//!   50° vs 80°). The diffuse term alone is reciprocal
//!   (`reciprocity_measured`); `importance_mode_is_the_adjoint` checks
//!   f*(a, b) = f(b, a).
//! - Sampling: exact mixture pdf. Component 0 is cosine-weighted; component 1 is
//!   cos^h β about the mirror direction of wi, with pdf (h+1)/(2π) cos^h β.
//!   Mass below the horizon returns `None`, so ∫pdf equals the sampled fraction
//!   (`pdf_integrates_to_sampled_fraction`). Selection probabilities follow the
//!   estimated albedos: diffuse d rd max c, specular 2 rj max Cs/(h + 2) at
//!   θl = θv. When both are non-zero they are clamped to [0.1, 0.9]. Chi-square
//!   statistics are 168–185 over 160 cells, limit 249 (`chi_square`), and
//!   E[weight] matches quadrature to 1% (`sampled_albedo_matches_quadrature`).

use crate::bsdf::{flags, Bsdf, Context, Sample, TransportMode};
use crate::frame::reflect_z;
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_2_PI, PI};

/// Fresnel constant of Strauss's F(x).
pub const KF: f32 = 1.12;
/// Shadowing constant of Strauss's G(x).
pub const KG: f32 = 1.01;
/// Off-specular peak constant kj.
pub const KJ: f32 = 0.1;
/// Largest smoothness the constructor keeps (h = 3/(1 − s) ≤ 3000).
pub const MAX_SMOOTHNESS: f32 = 1.0 - 1e-3;
/// Floor of cos θl in f_s's 1/cos θl (importance mode only).
const MIN_COS_LIGHT: f32 = 1e-6;
/// Selection-probability clamp when both components can contribute.
const MIN_PROB: f32 = 0.1;

/// Strauss's Fresnel approximation, x = θ/(π/2) ∈ [0, 1]; F(0) = 0, F(1) = 1.
#[inline]
pub fn fresnel_f(x: f32) -> f32 {
    let inv_kf2 = 1.0 / (KF * KF);
    let num = 1.0 / ((x - KF) * (x - KF)) - inv_kf2;
    let den = 1.0 / ((1.0 - KF) * (1.0 - KF)) - inv_kf2;
    (num / den).clamp(0.0, 1.0)
}

/// Strauss's shadowing approximation, x = θ/(π/2) ∈ [0, 1]; G(0) = 1, G(1) = 0.
#[inline]
pub fn shadow_g(x: f32) -> f32 {
    let a = 1.0 / ((1.0 - KG) * (1.0 - KG));
    let num = a - 1.0 / ((x - KG) * (x - KG));
    let den = a - 1.0 / (KG * KG);
    (num / den).clamp(0.0, 1.0)
}

/// Normalised angle x = θ/(π/2) of a direction with cosine `cos_theta`.
#[inline]
pub fn normalized_angle(cos_theta: f32) -> f32 {
    (cos_theta.clamp(0.0, 1.0).acos() * FRAC_2_PI).clamp(0.0, 1.0)
}

#[inline]
fn unit(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// Strauss's model bound to one set of parameters.
#[derive(Clone, Copy, Debug)]
pub struct Strauss {
    color: Spectrum,
    smoothness: f32,
    metalness: f32,
    transparency: f32,
    /// d rd c / π.
    diffuse: Spectrum,
    /// d rd max(c): the diffuse albedo estimate.
    diffuse_albedo: f32,
    rn: f32,
    h: f32,
}

impl Strauss {
    /// The glossy lobe is flagged NON_SYMMETRIC: it is not reciprocal (its
    /// 1/cos θ of the light makes radiance and importance differ).
    pub const COMPONENTS: [u32; 2] = [
        flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE,
        flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | flags::NON_SYMMETRIC,
    ];

    /// `color` is clamped per channel to [0, 1], `metalness` and `transparency`
    /// to [0, 1], `smoothness` to [0, 1 − 1e-3] (so h = 3/(1 − s) ≤ 3000); NaN
    /// becomes 0.
    pub fn new(color: Spectrum, smoothness: f32, metalness: f32, transparency: f32) -> Self {
        let color = Spectrum::new(unit(color.x), unit(color.y), unit(color.z), unit(color.w));
        let s = unit(smoothness).min(MAX_SMOOTHNESS);
        let m = unit(metalness);
        let t = unit(transparency);
        let s3 = s * s * s;
        let rd = (1.0 - s3) * (1.0 - t);
        let d = 1.0 - m * s;
        Self {
            color,
            smoothness: s,
            metalness: m,
            transparency: t,
            diffuse: color * (d * rd * FRAC_1_PI),
            diffuse_albedo: d * rd * color.max_element(),
            rn: s3 * (1.0 - t),
            h: 3.0 / (1.0 - s),
        }
    }

    pub fn components(&self) -> [u32; 2] {
        Self::COMPONENTS
    }

    pub fn color(&self) -> Spectrum {
        self.color
    }
    pub fn smoothness(&self) -> f32 {
        self.smoothness
    }
    pub fn metalness(&self) -> f32 {
        self.metalness
    }
    pub fn transparency(&self) -> f32 {
        self.transparency
    }
    /// Specular exponent h = 3/(1 − s).
    pub fn exponent(&self) -> f32 {
        self.h
    }

    /// (rj, Cs) for light and viewer at normalised angles `xl`, `xv`.
    #[inline]
    fn reflectivity(&self, xl: f32, xv: f32) -> (f32, Spectrum) {
        let f = fresnel_f(xl);
        let j = f * shadow_g(xl) * shadow_g(xv);
        let rj = (self.rn + (self.rn + KJ) * j).min(1.0);
        let cs = Spectrum::ONE + (self.color - Spectrum::ONE) * (self.metalness * (1.0 - f));
        (rj, cs)
    }

    /// Specular albedo estimate 2 rj Cs/(h + 2) with the light at the viewer's angle.
    #[inline]
    fn glossy_albedo(&self, cos_theta: f32) -> f32 {
        let x = normalized_angle(cos_theta);
        let (rj, cs) = self.reflectivity(x, x);
        2.0 * rj * cs.max_element() / (self.h + 2.0)
    }

    /// Probabilities of choosing (diffuse, specular) for `wi` under `ctx`.
    #[inline]
    fn probs(&self, ctx: &Context, wi: Vec3) -> (f32, f32) {
        let on_d = ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) && self.diffuse_albedo > 0.0;
        let on_s = ctx.is_enabled(flags::GLOSSY_REFLECTION, 1);
        match (on_d, on_s) {
            (false, false) => (0.0, 0.0),
            (true, false) => (1.0, 0.0),
            (false, true) => (0.0, 1.0),
            (true, true) => {
                let ws = self.glossy_albedo(wi.z);
                let ps = (ws / (ws + self.diffuse_albedo)).clamp(MIN_PROB, 1.0 - MIN_PROB);
                (1.0 - ps, ps)
            }
        }
    }

    /// cos β between wo and the mirror direction of wi (symmetric in wi, wo).
    #[inline]
    fn cos_beta(wi: Vec3, wo: Vec3) -> f32 {
        reflect_z(wi).dot(wo).clamp(0.0, 1.0)
    }

    /// Specular term of `eval` (f_s cos θwo), both directions above the surface.
    #[inline]
    fn glossy_eval(&self, mode: TransportMode, wi: Vec3, wo: Vec3) -> Spectrum {
        let cb = Self::cos_beta(wi, wo);
        if cb <= 0.0 {
            return Spectrum::ZERO;
        }
        let lobe = cb.powf(self.h) * FRAC_1_PI;
        if lobe <= 0.0 {
            return Spectrum::ZERO;
        }
        match mode {
            // L = wo: f_s cos θl = rj Cs cos^h β / π.
            TransportMode::Radiance => {
                let (rj, cs) = self.reflectivity(normalized_angle(wo.z), normalized_angle(wi.z));
                cs * (rj * lobe)
            }
            // L = wi: f_s cos θv = rj Cs cos^h β cos θv / (π cos θl).
            TransportMode::Importance => {
                let (rj, cs) = self.reflectivity(normalized_angle(wi.z), normalized_angle(wo.z));
                cs * (rj * lobe * wo.z / wi.z.max(MIN_COS_LIGHT))
            }
        }
    }

    #[inline]
    fn lobe_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        warp::cosine_power_pdf(Self::cos_beta(wi, wo), self.h)
    }

    /// Direction drawn from the cos^h β lobe about the mirror direction of `wi`.
    #[inline]
    fn sample_lobe(&self, wi: Vec3, u: Vec2) -> Vec3 {
        warp::square_to_cosine_power(reflect_z(wi).normalize(), self.h, u)
    }

    #[inline]
    fn mixture_pdf(&self, pd: f32, ps: f32, wi: Vec3, wo: Vec3) -> f32 {
        let mut pdf = 0.0;
        if pd > 0.0 {
            pdf += pd * warp::cosine_hemisphere_pdf(wo);
        }
        if ps > 0.0 {
            pdf += ps * self.lobe_pdf(wi, wo);
        }
        pdf
    }
}

impl Bsdf for Strauss {
    fn flags(&self) -> u32 {
        Self::COMPONENTS[0] | Self::COMPONENTS[1]
    }

    #[inline]
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let mut v = Spectrum::ZERO;
        if ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) {
            v += self.diffuse * wo.z;
        }
        if ctx.is_enabled(flags::GLOSSY_REFLECTION, 1) {
            v += self.glossy_eval(ctx.mode, wi, wo);
        }
        v
    }

    #[inline]
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let (pd, ps) = self.probs(ctx, wi);
        self.mixture_pdf(pd, ps, wi, wo)
    }

    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        (self.eval(ctx, wi, wo), self.pdf(ctx, wi, wo))
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if wi.z <= 0.0 {
            return None;
        }
        let (pd, ps) = self.probs(ctx, wi);
        if pd + ps <= 0.0 {
            return None;
        }
        let diffuse = u1 < pd;
        let wo = if diffuse { warp::square_to_cosine_hemisphere(u2) } else { self.sample_lobe(wi, u2) };
        if wo.z <= 0.0 || !wo.is_finite() {
            return None;
        }
        let pdf = self.mixture_pdf(pd, ps, wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.eval(ctx, wi, wo) / pdf;
        let (sampled_type, sampled_component) =
            if diffuse { (flags::DIFFUSE_REFLECTION, 0) } else { (flags::GLOSSY_REFLECTION, 1) };
        Some(Sample { wo, pdf, eta: 1.0, weight, sampled_type, sampled_component })
    }
}

impl crate::models::coating::AlbedoEstimate for Strauss {
    /// d rd c + 2 rj Cs/(h + 2) at cos θ = 0.6 (light and viewer at that angle).
    fn albedo_estimate(&self) -> Spectrum {
        let x = normalized_angle(0.6);
        let (rj, cs) = self.reflectivity(x, x);
        self.diffuse * PI + cs * (2.0 * rj / (self.h + 2.0))
    }
    fn diffuse_fraction(&self) -> f32 {
        let ws = self.glossy_albedo(0.6);
        let total = self.diffuse_albedo + ws;
        if total > 0.0 {
            (self.diffuse_albedo / total).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

// The material description (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{field, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query, SpecParam};
use crate::models::{Leaf, Model};

/// `strauss` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StraussDesc {
    color: SpecParam,
    smoothness: FloatParam,
    metalness: FloatParam,
    transparency: FloatParam,
}

impl Declared for StraussDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "strauss",
        summary: "Strauss 1990: smoothness, metalness and transparency in [0, 1] (empirical, not reciprocal).",
        fields: &[
            field(
                Host::Texture,
                "color",
                "spectrum",
                "0.5",
                "surface colour c in [0, 1]: the diffuse colour and the tint of metallic highlights",
            )
            .unit(),
            field(
                Host::ScalarTexture,
                "smoothness",
                "float",
                "0.5",
                "s in [0, 1] (capped at 0.999): specular exponent 3/(1 − s)",
            )
            .unit(),
            field(Host::ScalarTexture, "metalness", "float", "0", "m in [0, 1]: less diffuse, highlight tinted by c")
                .unit(),
            field(
                Host::ScalarTexture,
                "transparency",
                "float",
                "0",
                "t in [0, 1]: reduces reflection (no transmission lobe)",
            )
            .unit(),
        ],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        Ok(Self {
            color: p.spectrum(f, "color")?,
            smoothness: p.float(f, "smoothness")?,
            metalness: p.float(f, "metalness")?,
            transparency: p.float(f, "transparency")?,
        }
        .into())
    }
}

impl LeafModel for StraussDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        Leaf::Strauss(Strauss::new(
            self.color.get(q),
            self.smoothness.get(q),
            self.metalness.get(q),
            self.transparency.get(q),
        ))
    }
    fn components(&self) -> Vec<u32> {
        Strauss::COMPONENTS.to_vec()
    }
    fn heap_bytes(&self) -> usize {
        self.color.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::coating::AlbedoEstimate;
    use crate::testkit::{self, dir, Chi2Grid, Expect};
    use rand::{Rng, SeedableRng};

    const RAD: Context = Context { mode: TransportMode::Radiance, type_mask: flags::ALL_LOBES, component: u32::MAX };
    const IMP: Context = Context { mode: TransportMode::Importance, type_mask: flags::ALL_LOBES, component: u32::MAX };

    fn close(a: f32, b: f32, rel: f32) -> bool {
        (a - b).abs() <= rel * b.abs().max(1e-6)
    }

    #[test]
    fn f_and_g_hand_values() {
        // Endpoints: F(0) = (1/kf² − 1/kf²)/… = 0, F(1) = 1 (numerator = denominator);
        // G(0) = 1 (numerator = denominator), G(1) = 0.
        assert!(fresnel_f(0.0).abs() < 1e-6);
        assert!((fresnel_f(1.0) - 1.0).abs() < 1e-5);
        assert!((shadow_g(0.0) - 1.0).abs() < 1e-6);
        assert!(shadow_g(1.0).abs() < 1e-5);
        // F(0.5) = (1/0.62² − 1/1.12²)/(1/0.12² − 1/1.12²) = (2.601457 − 0.797194)/(69.444444 − 0.797194)
        //        = 1.804263/68.647250 = 0.0262831.
        assert!(close(fresnel_f(0.5), 0.0262831, 1e-4), "{}", fresnel_f(0.5));
        // G(0.5) = (10000 − 1/0.51²)/(10000 − 1/1.01²) = 9996.155325/9999.019704 = 0.9997135.
        assert!(close(shadow_g(0.5), 0.9997135, 1e-5), "{}", shadow_g(0.5));
        // F(2/3) = (1/0.453333² − 0.797194)/68.647250 = 4.068724/68.647250 = 0.0592700;
        // G(2/3) = (10000 − 1/0.343333²)/9999.019704 = 0.9992496.
        assert!(close(fresnel_f(2.0 / 3.0), 0.0592700, 1e-4));
        assert!(close(shadow_g(2.0 / 3.0), 0.9992496, 1e-5));
        // x from the cosine: cos 60° -> 2/3, cos 0 -> 1, cos 1 -> 0.
        assert!((normalized_angle(0.5) - 2.0 / 3.0).abs() < 1e-6);
        assert!((normalized_angle(0.0) - 1.0).abs() < 1e-6 && normalized_angle(1.0) == 0.0);
        // Monotone: F rises and G falls on [0, 1].
        let xs: Vec<f32> = (0..=100).map(|i| i as f32 / 100.0).collect();
        assert!(xs.windows(2).all(|w| fresnel_f(w[1]) >= fresnel_f(w[0]) && shadow_g(w[1]) <= shadow_g(w[0])));
    }

    // s = 0.5, m = 0.5, t = 0.2, c = (0.8, 0.4, 0.2, 0.6):
    // rd = (1 − 0.125)·0.8 = 0.7, d = 1 − 0.25 = 0.75, rn = 0.125·0.8 = 0.1, h = 6.
    fn hand_model() -> Strauss {
        Strauss::new(Spectrum::new(0.8, 0.4, 0.2, 0.6), 0.5, 0.5, 0.2)
    }

    #[test]
    fn closed_form_values() {
        let b = hand_model();
        assert!(close(b.exponent(), 6.0, 1e-6));
        // A: viewer wi at 60° (φ = 0), light wo at its mirror (60°, φ = 180°): cos β = 1.
        // xl = xv = 2/3: j = F G² = 0.0592700·0.9992496² = 0.0591811,
        // rj = 0.1 + 0.2·0.0591811 = 0.1118362, Cs = 1 + 0.5(1 − 0.05927)(c − 1)
        //    = (0.905927, 0.717781, 0.623708, 0.811854).
        // Radiance eval = (d rd c cos θl + rj Cs)/π = (0.525 c·0.5 + rj Cs)/π
        //    = (0.0990948, 0.0589745, 0.0389144, 0.0790347).
        let a = b.eval(&RAD, dir(60.0, 0.0), dir(60.0, 180.0));
        let expect_a = [0.0990948, 0.0589745, 0.0389144, 0.0790347];
        for k in 0..4 {
            assert!(close(a[k], expect_a[k], 2e-5), "A[{k}] = {} vs {}", a[k], expect_a[k]);
        }
        // B: viewer at the normal, light at 60°: cos β = 0.5, cos^6 β = 1/64;
        // j = F(2/3) G(2/3) G(0) = 0.0592255, rj = 0.1118451, same Cs.
        // eval = (0.525 c·0.5 + rj Cs/64)/π = (0.0673490, 0.0338218, 0.0170582, 0.0505854).
        let v = b.eval(&RAD, Vec3::Z, dir(60.0, 30.0));
        let expect_b = [0.0673490, 0.0338218, 0.0170582, 0.0505854];
        for k in 0..4 {
            assert!(close(v[k], expect_b[k], 2e-5), "B[{k}] = {} vs {}", v[k], expect_b[k]);
        }
        // C: importance mode, light wi at the normal, viewer wo at 60°: F(0) = 0, so j = 0,
        // rj = rn = 0.1, Cs = 1 + 0.5(c − 1); f cos θv = (d rd c + rn Cs/64 / cos θl)/π · 0.5
        //    = (0.0670689, 0.0335966, 0.0168605, 0.0503328).
        let v = b.eval(&IMP, Vec3::Z, dir(60.0, 30.0));
        let expect_c = [0.0670689, 0.0335966, 0.0168605, 0.0503328];
        for k in 0..4 {
            assert!(close(v[k], expect_c[k], 2e-5), "C[{k}] = {} vs {}", v[k], expect_c[k]);
        }
    }

    #[test]
    fn importance_mode_is_the_adjoint() {
        // f*(wi, wo) = f(wo, wi): eval_imp(a, b)/cos θb == eval_rad(b, a)/cos θa.
        let models = [
            hand_model(),
            Strauss::new(Spectrum::splat(0.9), 0.9, 1.0, 0.0),
            Strauss::new(Spectrum::ONE, 0.0, 0.0, 0.0),
        ];
        for b in models {
            for (ta, tb, dphi) in [(10.0, 70.0, 180.0), (45.0, 30.0, 160.0), (80.0, 5.0, 200.0), (60.0, 60.0, 90.0)] {
                let (wa, wb) = (dir(ta, 0.0), dir(tb, dphi));
                let x = b.eval(&IMP, wa, wb) / wb.z;
                let y = b.eval(&RAD, wb, wa) / wa.z;
                assert!((x - y).abs().max_element() <= 1e-5 * y.max_element().max(1e-3), "{x} vs {y}");
            }
        }
    }

    /// ∫ eval(ctx, wi, ·) of the specular component by quadrature in lobe coordinates:
    /// cos β = u^(1/(h+1)) maps a midpoint grid on [0,1]² onto the lobe, with weight 1/pdf_lobe.
    fn glossy_albedo_quadrature(b: &Strauss, mode: TransportMode, wi: Vec3, n: usize) -> Spectrum {
        let ctx = Context { mode, ..Context::component(1) };
        let r = reflect_z(wi);
        let t = if r.x.abs() < 0.9 { Vec3::X.cross(r).normalize() } else { Vec3::Y.cross(r).normalize() };
        let bb = r.cross(t);
        let mut sum = Spectrum::ZERO;
        for i in 0..n {
            for k in 0..n {
                let u = (i as f32 + 0.5) / n as f32;
                let cb = u.powf(1.0 / (b.h + 1.0));
                let sb = (1.0 - cb * cb).max(0.0).sqrt();
                let phi = 2.0 * PI * (k as f32 + 0.5) / n as f32;
                let wo = (t * (sb * phi.cos()) + bb * (sb * phi.sin()) + r * cb).normalize();
                if wo.z <= 0.0 {
                    continue;
                }
                let p = (b.h + 1.0) / (2.0 * PI) * cb.powf(b.h);
                if p > 0.0 {
                    sum += b.eval(&ctx, wi, wo) / p;
                }
            }
        }
        sum / (n * n) as f32
    }

    /// Brute force ∫ eval over the hemisphere on a (cos θ, φ) midpoint grid.
    fn albedo_brute(b: &Strauss, ctx: &Context, wi: Vec3, n: usize) -> Spectrum {
        let mut sum = Spectrum::ZERO;
        for i in 0..n {
            for k in 0..2 * n {
                let z = (i as f32 + 0.5) / n as f32;
                let s = (1.0 - z * z).sqrt();
                let phi = PI * (k as f32 + 0.5) / n as f32;
                sum += b.eval(ctx, wi, Vec3::new(s * phi.cos(), s * phi.sin(), z));
            }
        }
        sum * (2.0 * PI / (2 * n * n) as f32)
    }

    #[test]
    fn normal_incidence_energy_albedo() {
        // Light at the normal (importance mode, wi = n): j = F(0)·… = 0, rj = rn, Cs = 1 + m(c − 1),
        // lobe about n: (1/π) ∫ cos^h θ cos θ dω = 2/(h + 2) exactly, so
        // albedo = d rd c + rn (1 + m(c − 1)) · 2/(h + 2).
        for (c, s, m, t) in [(0.7, 0.0, 0.0, 0.0), (0.5, 0.5, 0.5, 0.2), (0.9, 0.9, 1.0, 0.0), (0.3, 0.99, 0.2, 0.5)] {
            let b = Strauss::new(Spectrum::splat(c), s, m, t);
            let (rd, d, rn, h) = ((1.0 - s * s * s) * (1.0 - t), 1.0 - m * s, s * s * s * (1.0 - t), 3.0 / (1.0 - s));
            let expect = d * rd * c + rn * (1.0 + m * (c - 1.0)) * 2.0 / (h + 2.0);
            let got = glossy_albedo_quadrature(&b, TransportMode::Importance, Vec3::Z, 256).x + d * rd * c;
            // Midpoint quadrature; the integrand has u^(1/(h+1)) with an infinite slope at u = 0,
            // which costs 2.4e-4 relative at h = 300: tolerance 5e-4.
            assert!(close(got, expect, 5e-4), "c{c} s{s} m{m} t{t}: {got} vs {expect}");
            if s == 0.0 {
                assert!(close(got, c, 1e-5), "s = m = t = 0 at normal light must reflect exactly c");
            }
        }
        // The diffuse component alone integrates to d rd c (brute-force check of component 0).
        let b = hand_model();
        let a = albedo_brute(&b, &Context::component(0), dir(30.0, 0.0), 200);
        assert!(close(a.x, 0.75 * 0.7 * 0.8, 1e-4), "{}", a.x);
    }

    #[test]
    fn quadratures_agree() {
        // Lobe-coordinate quadrature vs. brute-force hemisphere quadrature for wide lobes
        // (h ≤ 6): agreement to 0.3% (the brute grid resolves cos^6 well).
        for (s, th) in [(0.0, 40.0), (0.5, 70.0), (0.5, 0.0)] {
            let b = Strauss::new(Spectrum::splat(0.6), s, 0.3, 0.1);
            for mode in [TransportMode::Radiance, TransportMode::Importance] {
                let ctx = Context { mode, ..Context::component(1) };
                let a = glossy_albedo_quadrature(&b, mode, dir(th, 0.0), 256).x;
                let c = albedo_brute(&b, &ctx, dir(th, 0.0), 400).x;
                assert!(close(a, c, 3e-3), "s{s} θ{th} {mode:?}: {a} vs {c}");
            }
        }
    }

    fn total_albedo(b: &Strauss, mode: TransportMode, wi: Vec3) -> f32 {
        (glossy_albedo_quadrature(b, mode, wi, 128) + b.diffuse * PI).max_element()
    }

    #[test]
    fn s0_is_diffuse_plus_kj_term() {
        // s = m = t = 0, c = 1: rd = 1, rn = 0, rj = kj j: radiance albedo = 1 + kj-term > 1 off normal.
        let b = Strauss::new(Spectrum::ONE, 0.0, 0.0, 0.0);
        let mut worst = (0.0f32, 0.0f32);
        for th in [0.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0] {
            let a = total_albedo(&b, TransportMode::Radiance, dir(th, 0.0));
            if a > worst.0 {
                worst = (a, th);
            }
            if th == 0.0 {
                println!("s=m=t=0, c=1: radiance albedo at θv=0: {a:.4}");
            }
        }
        println!("s=m=t=0, c=1: max radiance albedo {:.4} at θv={}°", worst.0, worst.1);
        assert!(worst.0 > 1.005 && worst.0 < 1.1, "{worst:?}");
    }

    #[test]
    fn t1_leaves_only_kj_term() {
        let mut worst = 0.0f32;
        for s in [0.0, 0.5, 0.9] {
            for m in [0.0, 1.0] {
                let b = Strauss::new(Spectrum::ONE, s, m, 1.0);
                // No diffuse term anywhere.
                assert_eq!(b.eval(&Context::component(0), dir(30.0, 0.0), dir(50.0, 10.0)), Spectrum::ZERO);
                // Light at the normal (radiance: wo = n; importance: wi = n): j = 0, rj = 0.
                for v in [dir(0.0, 0.0), dir(40.0, 0.0), dir(80.0, 90.0)] {
                    assert_eq!(b.eval(&RAD, v, Vec3::Z), Spectrum::ZERO);
                    assert_eq!(b.eval(&IMP, Vec3::Z, v), Spectrum::ZERO);
                }
                // Oblique light: kj j Cs cos^h β / π (radiance, mirror pair at 60°).
                let (wi, wo) = (dir(60.0, 0.0), dir(60.0, 180.0));
                let x = 2.0 / 3.0;
                let expect = KJ * fresnel_f(x) * shadow_g(x) * shadow_g(x) / PI;
                assert!(close(b.eval(&RAD, wi, wo).x, expect, 1e-5));
                for th in [0.0, 30.0, 60.0, 80.0, 89.0] {
                    worst = worst.max(total_albedo(&b, TransportMode::Radiance, dir(th, 0.0)));
                }
            }
        }
        println!("t=1: max radiance albedo (kj term only) {worst:.4}");
        assert!(worst > 0.0 && worst < 0.2);
    }

    #[test]
    fn albedo_grid() {
        let angles = [0.0, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0];
        let mut max_rad = vec![0.0f32; angles.len()];
        let mut max_imp = vec![0.0f32; angles.len()];
        let mut worst_rad = (0.0f32, String::new());
        let mut worst_imp = (0.0f32, String::new());
        for s in [0.0, 0.25, 0.5, 0.75, 0.9, 0.99, 0.999] {
            for m in [0.0, 0.5, 1.0] {
                for t in [0.0, 0.5] {
                    let b = Strauss::new(Spectrum::ONE, s, m, t);
                    for (i, &th) in angles.iter().enumerate() {
                        let wi = dir(th, 0.0);
                        let r = total_albedo(&b, TransportMode::Radiance, wi);
                        let p = total_albedo(&b, TransportMode::Importance, wi);
                        max_rad[i] = max_rad[i].max(r);
                        max_imp[i] = max_imp[i].max(p);
                        if r > worst_rad.0 {
                            worst_rad = (r, format!("s={s} m={m} t={t} θ={th}"));
                        }
                        if p > worst_imp.0 {
                            worst_imp = (p, format!("s={s} m={m} t={t} θ={th}"));
                        }
                    }
                }
            }
        }
        for (i, th) in angles.iter().enumerate() {
            println!(
                "θ={th:>4}°  max radiance albedo {:.4}  max importance (energy) albedo {:.4}",
                max_rad[i], max_imp[i]
            );
        }
        println!("max radiance albedo {:.4} at {}", worst_rad.0, worst_rad.1);
        println!("max importance albedo {:.4} at {}", worst_imp.0, worst_imp.1);
        // Growth towards grazing light (importance mode), s = 0.5, m = 0, t = 0.
        let b = Strauss::new(Spectrum::ONE, 0.5, 0.0, 0.0);
        let mut last = 0.0;
        for c in [1e-1f32, 1e-2, 1e-3, 1e-4] {
            let wi = Vec3::new((1.0 - c * c).sqrt(), 0.0, c);
            let p = total_albedo(&b, TransportMode::Importance, wi);
            let r = total_albedo(&b, TransportMode::Radiance, wi);
            println!("s=0.5: cos θ={c:e}: importance albedo {p:.4}, radiance albedo {r:.4}");
            assert!(p > last && r < 1.0);
            last = p;
        }
        // Radiance-mode albedo stays near 1 (only the kj term lifts it); the energy albedo
        // grows at grazing light because of 1/cos θl.
        assert!(worst_rad.0 < 1.1);
        assert!(max_imp[angles.len() - 1] > max_imp[4]);
        // Smoothness near 1 darkens the un-normalised lobe: s = 0.999 reflects < 1%.
        let b = Strauss::new(Spectrum::ONE, 0.999, 0.0, 0.0);
        let a = total_albedo(&b, TransportMode::Radiance, dir(30.0, 0.0));
        println!("s=0.999: radiance albedo at 30° {a:.5}");
        assert!(a < 0.01);
    }

    #[test]
    fn reciprocity_measured() {
        // f(L → V) from radiance eval: f(wo → wi) = eval(wi, wo)/cos θwo.
        let f = |b: &Strauss, ctx: &Context, v: Vec3, l: Vec3| b.eval(ctx, v, l) / l.z;
        let mut worst = (1.0f32, String::new());
        for (s, m, t) in [(0.0, 0.0, 0.0), (0.5, 0.0, 0.0), (0.5, 0.5, 0.2), (0.9, 1.0, 0.0), (0.9, 0.0, 0.0)] {
            let b = Strauss::new(Spectrum::new(0.8, 0.5, 0.2, 0.5), s, m, t);
            for ta in [10.0, 30.0, 50.0, 70.0, 80.0] {
                for tb in [10.0, 30.0, 50.0, 70.0, 80.0] {
                    for dphi in [150.0, 180.0] {
                        let (a, bd) = (dir(ta, 0.0), dir(tb, dphi));
                        let x = f(&b, &RAD, bd, a).max_element();
                        let y = f(&b, &RAD, a, bd).max_element();
                        if x > 1e-6 && y > 1e-6 {
                            let q = (x / y).max(y / x);
                            if q > worst.0 {
                                worst = (q, format!("s={s} m={m} t={t} {ta}° vs {tb}°"));
                            }
                        }
                    }
                }
            }
            // The diffuse component alone is reciprocal.
            let (a, bd) = (dir(20.0, 0.0), dir(70.0, 100.0));
            let d0 = Context::component(0);
            assert!((f(&b, &d0, a, bd) - f(&b, &d0, bd, a)).abs().max_element() < 1e-6);
        }
        println!("max f(a→b)/f(b→a) = {:.3} at {}", worst.0, worst.1);
        assert!(worst.0 > 1.5, "the specular term is expected to be non-reciprocal");
    }

    fn models() -> Vec<Strauss> {
        vec![
            hand_model(),
            Strauss::new(Spectrum::splat(0.7), 0.6, 0.3, 0.1),
            Strauss::new(Spectrum::ONE, 0.0, 0.0, 0.0),
            Strauss::new(Spectrum::new(0.9, 0.6, 0.3, 0.5), 0.9, 1.0, 0.0),
            Strauss::new(Spectrum::splat(0.5), 0.7, 0.0, 1.0),
            Strauss::new(Spectrum::ZERO, 0.999, 1.0, 0.0),
        ]
    }

    #[test]
    fn sample_matches_eval_and_pdf() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for b in models() {
            for ctx in [RAD, IMP, Context::component(0), Context::component(1)] {
                for th in [0.0, 30.0, 60.0, 85.0] {
                    let wi = dir(th, 20.0);
                    for _ in 0..2000 {
                        let u1: f32 = rng.random();
                        let u2 = Vec2::new(rng.random(), rng.random());
                        let Some(s) = b.sample(&ctx, wi, u1, u2) else { continue };
                        let p = b.pdf(&ctx, wi, s.wo);
                        assert!(close(s.pdf, p, 1e-5), "pdf {} vs {p}", s.pdf);
                        let e = b.eval(&ctx, wi, s.wo);
                        let w = e / p;
                        assert!((s.weight - w).abs().max_element() <= 1e-5 * w.max_element().max(1e-6));
                        assert!(s.wo.z > 0.0 && (s.wo.length() - 1.0).abs() < 1e-5);
                        assert_eq!(s.eta, 1.0);
                        assert!(ctx.is_enabled(s.sampled_type, s.sampled_component));
                    }
                }
            }
        }
    }

    #[test]
    fn pdf_integrates_to_sampled_fraction() {
        // ∫ pdf over the upper hemisphere (brute force) equals the fraction of sample() calls that
        // return a direction (stratified 256² grid; both estimates of a smooth quantity, 0.5%).
        for b in &models()[..5] {
            for ctx in [RAD, Context::component(1)] {
                for th in [0.0, 45.0, 80.0] {
                    let wi = dir(th, 0.0);
                    if b.h > 20.0 {
                        continue;
                    }
                    let n = 400;
                    let mut integral = 0.0f64;
                    for i in 0..n {
                        for k in 0..2 * n {
                            let z = (i as f32 + 0.5) / n as f32;
                            let sn = (1.0 - z * z).sqrt();
                            let phi = PI * (k as f32 + 0.5) / n as f32;
                            integral += b.pdf(&ctx, wi, Vec3::new(sn * phi.cos(), sn * phi.sin(), z)) as f64;
                        }
                    }
                    integral *= 2.0 * std::f64::consts::PI / (2 * n * n) as f64;
                    let m = 256;
                    let mut hits = 0usize;
                    for i in 0..m {
                        for k in 0..m {
                            let u1 = ((i * m + k) as f32 * 0.618034).fract();
                            let u2 = Vec2::new((i as f32 + 0.5) / m as f32, (k as f32 + 0.5) / m as f32);
                            hits += b.sample(&ctx, wi, u1, u2).is_some() as usize;
                        }
                    }
                    let frac = hits as f64 / (m * m) as f64;
                    assert!((integral - frac).abs() < 5e-3, "h {} θ{th}: ∫pdf {integral} vs {frac}", b.h);
                    assert!(integral <= 1.0 + 5e-3);
                }
            }
        }
    }

    #[test]
    fn chi_square() {
        // Histogram of 400k samples over 10 (cos θ) × 16 (φ) cells vs. the pdf integrated per cell
        // (16² midpoint sub-grid); cells with < 5 expected are pooled. Threshold: Chi2::limit (5σ).
        for (b, th) in [
            (Strauss::new(Spectrum::splat(0.7), 0.6, 0.3, 0.1), 50.0),
            (hand_model(), 20.0),
            (Strauss::new(Spectrum::ONE, 0.0, 0.0, 0.0), 70.0),
        ] {
            let wi = dir(th, 0.0);
            let c = testkit::chi_square(
                &b,
                &RAD,
                wi,
                &Chi2Grid { n_mu: 10, n_phi: 16, sub: 16, samples: 400_000, seed: 11 },
            );
            let (chi2, dof, limit) = (c.stat, c.dof, c.limit());
            println!("chi2 h={} θ={th}: {chi2:.1} over {dof} cells (limit {limit:.1})", b.h);
            assert!(chi2 < limit, "chi2 {chi2} > {limit}");
        }
    }

    #[test]
    fn sampled_albedo_matches_quadrature() {
        // E[weight] over 100k seeded samples vs. quadrature; tolerance 1% (the weight is bounded
        // in radiance mode, relative standard error < 0.3%).
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        for b in models() {
            for th in [0.0, 45.0, 75.0] {
                let wi = dir(th, 0.0);
                let n = 100_000;
                let mut sum = 0.0f64;
                for _ in 0..n {
                    if let Some(s) = b.sample(&RAD, wi, rng.random(), Vec2::new(rng.random(), rng.random())) {
                        sum += s.weight.x as f64;
                    }
                }
                let mc = (sum / n as f64) as f32;
                let q = glossy_albedo_quadrature(&b, TransportMode::Radiance, wi, 256).x + b.diffuse.x * PI;
                assert!((mc - q).abs() <= 0.01 * q.max(1e-3), "h {} θ{th}: MC {mc} vs {q}", b.h);
            }
        }
    }

    #[test]
    fn component_masking() {
        let b = hand_model();
        let (wi, wo) = (dir(40.0, 0.0), dir(40.0, 180.0));
        let c0 = Context::component(0);
        let c1 = Context::component(1);
        let all = b.eval(&RAD, wi, wo);
        let sum = b.eval(&c0, wi, wo) + b.eval(&c1, wi, wo);
        assert!((all - sum).abs().max_element() < 1e-6);
        assert!((b.eval(&c0, wi, wo) - b.diffuse * wo.z).abs().max_element() < 1e-7);
        assert!(b.pdf(&c0, wi, wo) > 0.0 && close(b.pdf(&c0, wi, wo), wo.z / PI, 1e-6));
        assert!(close(b.pdf(&c1, wi, wo), 7.0 / (2.0 * PI), 1e-5)); // (h+1)/(2π) at cos β = 1
        let glossy = Context { type_mask: flags::GLOSSY_REFLECTION, ..Context::default() };
        let diffuse = Context { type_mask: flags::DIFFUSE_REFLECTION, ..Context::default() };
        assert_eq!(b.eval(&glossy, wi, wo), b.eval(&c1, wi, wo));
        assert_eq!(b.eval(&diffuse, wi, wo), b.eval(&c0, wi, wo));
        for u1 in [0.0, 0.3, 0.7, 0.999] {
            if let Some(s) = b.sample(&glossy, wi, u1, Vec2::new(0.4, 0.6)) {
                assert_eq!(s.sampled_component, 1);
            }
            let s = b.sample(&diffuse, wi, u1, Vec2::new(0.4, 0.6)).unwrap();
            assert_eq!(s.sampled_component, 0);
            assert_eq!(s.sampled_type, flags::DIFFUSE_REFLECTION);
        }
        let none = Context::component(2);
        assert_eq!(b.eval(&none, wi, wo), Spectrum::ZERO);
        assert_eq!(b.pdf(&none, wi, wo), 0.0);
        assert!(b.sample(&none, wi, 0.5, Vec2::splat(0.5)).is_none());
        assert_eq!(
            b.components(),
            [
                flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE,
                flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | flags::NON_SYMMETRIC
            ]
        );
        assert_eq!(
            b.flags(),
            flags::DIFFUSE_REFLECTION | flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | flags::NON_SYMMETRIC
        );
        // t = 1 has no diffuse term: the diffuse component is never chosen.
        let t1 = Strauss::new(Spectrum::ONE, 0.5, 0.0, 1.0);
        assert_eq!(t1.pdf(&c0, wi, wo), 0.0);
        assert!(t1.sample(&c0, wi, 0.1, Vec2::splat(0.3)).is_none());
    }

    #[test]
    fn constructor_clamps() {
        let b = Strauss::new(Spectrum::new(-1.0, 2.0, f32::NAN, 0.5), 5.0, -3.0, f32::NAN);
        assert_eq!(b.color(), Spectrum::new(0.0, 1.0, 0.0, 0.5));
        assert_eq!(b.smoothness(), MAX_SMOOTHNESS);
        assert_eq!(b.metalness(), 0.0);
        assert_eq!(b.transparency(), 0.0);
        assert!(b.exponent().is_finite() && b.exponent() <= 3000.5);
        let b = Strauss::new(Spectrum::ONE, f32::INFINITY, f32::INFINITY, f32::NEG_INFINITY);
        assert!(b.exponent().is_finite());
        let e = b.albedo_estimate();
        assert!(e.is_finite() && e.min_element() >= 0.0);
        assert!((0.0..=1.0).contains(&b.diffuse_fraction()));
        // Estimate at cos 0.6 for the default-like parameters is close to the measured albedo.
        let d = Strauss::new(Spectrum::splat(0.5), 0.5, 0.0, 0.0);
        let q = glossy_albedo_quadrature(&d, TransportMode::Radiance, Vec3::new(0.8, 0.0, 0.6), 128) + d.diffuse * PI;
        assert!((d.albedo_estimate().x - q.x).abs() < 0.02 * q.x, "{} vs {}", d.albedo_estimate().x, q.x);
    }

    #[test]
    fn degenerate_inputs_are_finite() {
        let dirs = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(1.0, 0.0, 1e-7).normalize(),
            Vec3::new(0.0, 1.0, 1e-7),
            Vec3::X,
            Vec3::new(-1.0, 0.0, 0.0),
            dir(89.9, 45.0),
            dir(30.0, 0.0),
            dir(30.0, 180.0),
            -dir(30.0, 0.0),
            Vec3::new(1e-30, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1e-40),
        ];
        let mut params = vec![];
        for s in [0.0, 1.0, 0.999, -1.0, f32::NAN] {
            for m in [0.0, 1.0] {
                for t in [0.0, 1.0] {
                    for c in [Spectrum::ZERO, Spectrum::ONE] {
                        params.push(Strauss::new(c, s, m, t));
                    }
                }
            }
        }
        let ctxs = [RAD, IMP, Context::component(0), Context::component(1)];
        for b in &params {
            testkit::assert_safe_everywhere(b, &ctxs, &dirs, Expect::default(), "strauss");
        }
    }
}
