//! Phong and Blinn–Phong glossy reflection over a Lambertian base.
//!
//! f(wi, wo) = ρd/π + ks · s(n) · cos^n(angle), for wi and wo above the horizon, with
//! exponent n, normal N (= +z) and
//! - Phong (Phong 1975; lecture slide "Sample BRDF – Phong/Blinn-Phong", k_spec = cos^n(R, V)):
//!   cos = max(0, R·wo), R = 2 (N·wi) N − wi the mirror of wi about N;
//! - Blinn–Phong (Blinn 1977; k_spec = cos^n(N, H)): cos = N·h, h = normalize(wi + wo).
//!
//! x^0 = 1, so n = 0 is a constant lobe over the whole hemisphere. For Phong that
//! is a jump at oblique incidence: as n → 0+ the lobe tends to the indicator of
//! R·wo > 0 instead (at normal incidence every wo has R·wo ≥ 0, so there is no
//! jump there; Blinn–Phong has N·h > 0 everywhere and no jump at all).
//!
//! **Classic form** (`normalized = false`): s = 1, the lecture's k_spec used
//! directly as the BRDF lobe, i.e. the reciprocal "modified Phong" of Lewis 1994
//! ("Making shaders more physically plausible") and Lafortune & Willems 1994
//! ("Using the modified Phong reflectance model for physically based rendering").
//! Phong's 1975 original shades with ks cos^n independently of cos θi, which as a
//! BRDF is ks cos^n / cos θi: not reciprocal (and unbounded at grazing incidence);
//! it is not implemented. The classic form does not conserve energy: the lobe's
//! directional albedo at normal incidence is A(n) = ∫ cos^n cos θo dω = 2π/(n+2)
//! for Phong (2π/3 ≈ 2.094 at n = 1, π at n = 0) and 8π (n + 2^(−n/2)) / ((n+2)(n+4))
//! for Blinn–Phong (2.860 at n = 1). Measured (test `albedo_curves`): the maximum over
//! θi is at normal incidence, 2.0944 for Phong n = 1 (falling to 0.685 at 89°), 2.8603
//! for Blinn–Phong n = 1, π for n = 0 at every angle; at the default n = 30,
//! 0.1963 (Phong) and 0.6930 (Blinn–Phong).
//!
//! **Normalised form** (`normalized = true`): s = 1/A(n), so the lobe's albedo at
//! normal incidence is ks exactly. Phong: s = (n+2)/(2π) (Lafortune & Willems 1994).
//! Blinn–Phong, exact: with wi = N the half vector bisects N and wo, θh = θo/2, so
//! A = 2π ∫₀^{π/2} cos^n(θ/2) cos θ sin θ dθ. Substitute c = cos(θ/2): cos θ = 2c² − 1,
//! sin θ dθ = −d(cos θ) = −4c dc, and θ: 0 → π/2 maps to c: 1 → 1/√2, so
//! A = 8π ∫_{1/√2}^{1} (2c^(n+3) − c^(n+1)) dc = 8π [2c^(n+4)/(n+4) − c^(n+2)/(n+2)]_{1/√2}^{1}.
//! At c = 1 the bracket is n/((n+2)(n+4)); at c = 1/√2, c^(n+4) = c^(n+2)/2 and
//! c^(n+2) = 2^(−(n+2)/2), giving −2 · 2^(−(n+2)/2)/((n+2)(n+4)) = −2^(−n/2)/((n+2)(n+4)).
//! Hence A = 8π (n + 2^(−n/2)) / ((n+2)(n+4)) and s = (n+2)(n+4) / (8π (n + 2^(−n/2)))
//! (n = 0: π; n = 2: 5π/6, checked by hand in the tests). The common (n+8)/(8π)
//! (Akenine-Möller, Haines & Hoffman, Real-Time Rendering, 3rd ed., 2008) is its
//! large-n approximation and over-normalises by (n+8)(n+2^(−n/2))/((n+2)(n+4)):
//! +2.4 % at n = 1, +7.5 % at n = 10, +4.8 % at n = 30, +0.2 % at n = 1000
//! (printed by `normal_incidence_closed_forms`). Not used.
//!
//! Parameters: ρd (`diffuse`) and ks (`specular`) per channel, clamped to
//! [0, 1e6] (NaN → 0); energy conservation needs ρd + ks ≤ 1 with the normalised
//! form. n (`exponent`) clamped to [0, 1e5] (NaN → 0); s(n) stays ≤ 1.6e4 and
//! cos^n is exp(n ln(1 − x)) with x = 1 − cos computed without cancellation.
//!
//! Status (tests named in brackets):
//! - Energy, normalised: lobe albedo at normal incidence 1 · ks, quadrature within
//!   2e-5 for n ≤ 1e3 and 1.5e-4 (quadrature error) at n = 1e5 [`normal_incidence_closed_forms`];
//!   strictly below elsewhere and decreasing with θi (horizon clipping; Phong
//!   tends to cos θi, 0.500 at 60° for n ≥ 30; Blinn–Phong to cos² θi, 0.302 at
//!   60° for n = 30): curve maximum 1.0000 at θi = 0 for every n tested
//!   (0.5 … 100), and exactly 1 at every angle for n = 0 [`albedo_curves`].
//! - Reciprocal, both lobes: R(wi)·wo = wi·R(wo) (the mirror is a symmetric
//!   orthogonal map) and h(wi, wo) = h(wo, wi); checked to 1e-4 relative [`reciprocity`].
//! - Sampling, exact pdf: a mixture of component 0, cosine-weighted, and component 1,
//!   Phong: cos^n about R, pdf (n+1)/(2π) cos^n (n = 0: cosine-weighted about N,
//!   the constant lobe's support); Blinn–Phong: h with pdf (n+1)/(2π) cos^n θh,
//!   wo = reflect(wi, h), pdf / (4 wo·h). Selection probability ∝ (max ρd,
//!   max ks · the lobe's estimated albedo at cos θi = 0.6), independent of wi; a
//!   zero component is never chosen; component and type masks are honoured. Lobe
//!   samples below the horizon (or with h facing away from wi) return None, so
//!   ∫ pdf < 1; it matches the sampled fraction to 1.2e-4 (tolerance 1e-3)
//!   [`pdf_integrates_to_sampled_fraction`]; χ² against the pdf [`chi_square_sampling`].
//!   Blinn–Phong's lobe sampling is wasteful for small n at normal incidence
//!   (29 % of lobe samples valid at n = 0, 50 % at n = 1).
//! - `AlbedoEstimate`: ρd + ks · s · A(n) · [`typical_albedo_ratio`], a fit within
//!   0.55 % of quadrature at cos θi = 0.6 [`albedo_estimate_matches_quadrature`].

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::frame::{reflect, reflect_z};
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// Largest exponent a [`Phong`] uses; larger values are clamped to it.
pub const MAX_EXPONENT: f32 = 1e5;
/// Largest reflectance a [`Phong`] uses per channel (keeps every product finite).
pub const MAX_REFLECTANCE: f32 = 1e6;

/// Which angle the glossy lobe is a power of.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhongLobe {
    /// cos^n of the angle between wo and R, the mirror of wi about the normal (Phong 1975).
    Phong,
    /// cos^n of the angle between the normal and h = normalize(wi + wo) (Blinn 1977).
    BlinnPhong,
}

/// A Phong or Blinn–Phong BSDF with all parameters bound.
#[derive(Clone, Copy, Debug)]
pub struct Phong {
    lobe: PhongLobe,
    diffuse: Spectrum,
    specular: Spectrum,
    exponent: f32,
    normalized: bool,
    /// s(n): the glossy BRDF is `specular · s · cos^n`.
    scale: f32,
    /// Directional albedo of `s · cos^n` at normal incidence (1 when normalized).
    lobe_albedo: f32,
    /// Estimated directional albedo of `s · cos^n` at cos θi = 0.6.
    lobe_albedo_typical: f32,
    /// Component sampling weights before masking: max diffuse channel, and
    /// max specular channel times `lobe_albedo_typical`.
    weight_diffuse: f32,
    weight_glossy: f32,
}

/// ∫ cos^n(angle) cos θo dω over the upper hemisphere at normal incidence
/// (wi = N): the classic lobe's directional albedo there.
/// Phong: 2π/(n+2). Blinn–Phong: 8π (n + 2^(-n/2)) / ((n+2)(n+4)) (derived in
/// the module header). Evaluated in f64; finite for every n ≥ 0.
pub fn normal_incidence_integral(lobe: PhongLobe, n: f64) -> f64 {
    match lobe {
        PhongLobe::Phong => 2.0 * std::f64::consts::PI / (n + 2.0),
        PhongLobe::BlinnPhong => 8.0 * std::f64::consts::PI * (n + (-0.5 * n).exp2()) / ((n + 2.0) * (n + 4.0)),
    }
}

/// Ratio of a lobe's directional albedo at cos θi = 0.6 to its albedo at
/// normal incidence, fitted to quadrature (test `albedo_estimate_matches_quadrature`):
/// t + (1 - t) g(n), with t the large-n limit (cos θi for Phong, cos² θi for
/// Blinn–Phong: the lobe's mean cos θo, times the 4 (wo·h) Jacobian of h for
/// Blinn–Phong) and g a rational fit. g(0) = 1: the n = 0 lobe is constant,
/// so its albedo does not depend on θi; Phong's g tends to 1/2 as n → 0+
/// instead (the lobe tends to the indicator of R·wo > 0).
pub fn typical_albedo_ratio(lobe: PhongLobe, n: f32) -> f32 {
    match lobe {
        PhongLobe::Phong if n == 0.0 => 1.0,
        PhongLobe::Phong => 0.6 + 0.2 / (1.0 + n * (1.25 + n * (0.285 + 0.045 * n))),
        PhongLobe::BlinnPhong => 0.36 + 0.64 * (1.0 + 0.1 * n) / (1.0 + n * (0.35 + 0.05 * n)),
    }
}

/// Clamp a reflectance to [0, MAX_REFLECTANCE] per channel; NaN becomes 0.
#[inline]
fn clamp_spectrum(s: Spectrum) -> Spectrum {
    let c = |v: f32| if v > 0.0 { v.min(MAX_REFLECTANCE) } else { 0.0 };
    Spectrum::new(c(s.x), c(s.y), c(s.z), c(s.w))
}

impl Phong {
    /// The components: 0 the Lambertian base, 1 the glossy lobe.
    pub const COMPONENTS: [u32; 2] =
        [flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE, flags::GLOSSY_REFLECTION | flags::FRONT_SIDE];

    /// `lobe`: Phong or Blinn–Phong; `diffuse`: Lambertian albedo ρd (f = ρd/π),
    /// clamped to [0, 1e6] per channel (NaN → 0); `specular`: ks, clamped likewise;
    /// `exponent`: n, clamped to [0, 1e5] (NaN → 0); `normalized`: scale the
    /// lobe by s(n) so that its albedo at normal incidence is `specular` exactly
    /// (otherwise s = 1, the classic form).
    pub fn new(lobe: PhongLobe, diffuse: Spectrum, specular: Spectrum, exponent: f32, normalized: bool) -> Self {
        let n = if exponent > 0.0 { exponent.min(MAX_EXPONENT) } else { 0.0 };
        let diffuse = clamp_spectrum(diffuse);
        let specular = clamp_spectrum(specular);
        let integral = normal_incidence_integral(lobe, n as f64);
        let (scale, lobe_albedo) = if normalized { ((1.0 / integral) as f32, 1.0) } else { (1.0, integral as f32) };
        let lobe_albedo_typical = lobe_albedo * typical_albedo_ratio(lobe, n);
        Self {
            lobe,
            diffuse,
            specular,
            exponent: n,
            normalized,
            scale,
            lobe_albedo,
            lobe_albedo_typical,
            weight_diffuse: diffuse.max_element(),
            weight_glossy: specular.max_element() * lobe_albedo_typical,
        }
    }

    pub fn components(&self) -> [u32; 2] {
        Self::COMPONENTS
    }

    pub fn lobe(&self) -> PhongLobe {
        self.lobe
    }

    /// The exponent after clamping.
    pub fn exponent(&self) -> f32 {
        self.exponent
    }

    pub fn normalized(&self) -> bool {
        self.normalized
    }

    /// s(n), the factor of `specular · cos^n` in the BRDF.
    pub fn lobe_scale(&self) -> f32 {
        self.scale
    }

    /// Directional albedo of `s · cos^n` at normal incidence: 1 when normalized,
    /// [`normal_incidence_integral`] otherwise.
    pub fn lobe_albedo_normal(&self) -> f32 {
        self.lobe_albedo
    }

    /// Estimated directional albedo of `s · cos^n` at cos θi = 0.6 (see
    /// [`typical_albedo_ratio`]).
    pub fn lobe_albedo_typical(&self) -> f32 {
        self.lobe_albedo_typical
    }

    /// Probabilities of choosing the diffuse and the glossy component in `ctx`
    /// (both zero when no enabled component reflects anything).
    #[inline]
    pub fn selection(&self, ctx: &Context) -> (f32, f32) {
        let wd = if ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) { self.weight_diffuse } else { 0.0 };
        let ws = if ctx.is_enabled(flags::GLOSSY_REFLECTION, 1) { self.weight_glossy } else { 0.0 };
        let total = wd + ws;
        if total > 0.0 {
            (wd / total, ws / total)
        } else {
            (0.0, 0.0)
        }
    }

    /// (cos^n of the lobe angle, solid-angle pdf of the lobe's sampling) for
    /// unit wi, wo both strictly above the horizon. cos^n is evaluated as
    /// exp(n ln(1 - x)) from x = 1 - cos computed without cancellation, so a
    /// sharp lobe keeps its accuracy (a rounded cosine near 1 would perturb
    /// cos^n by n · 6e-8 relative: 0.6 % at n = 1e5).
    #[inline]
    fn lobe_terms(&self, wi: Vec3, wo: Vec3) -> (f32, f32) {
        let n = self.exponent;
        let norm = (n + 1.0) * (0.5 * FRAC_1_PI);
        let pow = |x: f32| if n == 0.0 { 1.0 } else { (n * (-x).ln_1p()).exp() };
        match self.lobe {
            PhongLobe::Phong => {
                if n == 0.0 {
                    // cos^0 = 1 everywhere (a constant lobe), sampled cosine-weighted.
                    return (1.0, warp::cosine_hemisphere_pdf(wo));
                }
                // 1 - R·wo = |R - wo|² / 2 for unit vectors.
                let x = 0.5 * (reflect_z(wi) - wo).length_squared();
                if x.is_nan() || x >= 1.0 {
                    return (0.0, 0.0);
                }
                let v = pow(x);
                (v, norm * v)
            }
            PhongLobe::BlinnPhong => {
                let s = wi + wo;
                let len = s.length();
                // 1 - cos θh = (|s| - s.z) / |s| = (s.x² + s.y²) / (|s| (|s| + s.z)).
                let x = (s.x * s.x + s.y * s.y) / (len * (len + s.z));
                let oh = wo.dot(s) / len;
                if !(s.z > 0.0 && oh > 0.0 && x < 1.0) {
                    return (0.0, 0.0);
                }
                let v = pow(x);
                (v, norm * v / (4.0 * oh))
            }
        }
    }

    /// A direction from the glossy lobe's sampling, or None when it fails.
    #[inline]
    fn sample_lobe(&self, wi: Vec3, u: Vec2) -> Option<Vec3> {
        let n = self.exponent;
        match self.lobe {
            PhongLobe::Phong if n == 0.0 => Some(warp::square_to_cosine_hemisphere(u)),
            PhongLobe::Phong => Some(warp::square_to_cosine_power(reflect_z(wi), n, u)),
            PhongLobe::BlinnPhong => {
                let (cos_h, sin_h) = warp::power_cosine(u.x, n);
                let (s, c) = (2.0 * PI * u.y).sin_cos();
                let h = Vec3::new(sin_h * c, sin_h * s, cos_h);
                (wi.dot(h) > 0.0).then(|| reflect(wi, h))
            }
        }
    }
}

// The material description (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{
    field, sane_nonneg, FieldDoc, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query, SpecParam,
};
use crate::models::{Leaf, Model};

/// `phong` and `blinnphong` as a material holds them.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct PhongDesc {
    lobe: PhongLobe,
    diffuse: SpecParam,
    specular: SpecParam,
    exponent: FloatParam,
    normalized: bool,
}

const PHONG_FIELDS: [FieldDoc; 4] = [
    field(Host::Texture, "diffuse_reflectance", "spectrum", "0.5", "Lambertian albedo ρd"),
    field(Host::Texture, "specular_reflectance", "spectrum", "0.2", "lobe scale k_s"),
    field(Host::ScalarTexture, "exponent", "float", "30", "n ≥ 0 (clamped to 1e5)"),
    field(
        Host::Bool,
        "normalized",
        "bool",
        "false",
        "true: scale the lobe so its albedo at normal incidence is k_s exactly",
    ),
];

impl Declared for PhongDesc {
    const DOCS: &'static [ModelDoc] = &[
        ModelDoc {
            name: "phong",
            summary: "Phong's empirical lobe k_s cos^n(R, wo) plus a diffuse term (the lecture's form; reciprocal, not energy conserving unless normalized).",
            fields: &PHONG_FIELDS,
        },
        ModelDoc {
            name: "blinnphong",
            summary: "Blinn–Phong: k_s cos^n(n, h) plus a diffuse term (reciprocal, not energy conserving unless normalized).",
            fields: &PHONG_FIELDS,
        },
    ];
    fn parse(p: &mut Parser, f: &Fields, ty: &str) -> Result<Model, ParamError> {
        Ok(Self {
            lobe: if ty == "phong" { PhongLobe::Phong } else { PhongLobe::BlinnPhong },
            diffuse: p.spectrum(f, "diffuse_reflectance")?,
            specular: p.spectrum(f, "specular_reflectance")?,
            exponent: p.float(f, "exponent")?,
            normalized: f.bool("normalized")?,
        }
        .into())
    }
}

impl LeafModel for PhongDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        Leaf::Phong(Phong::new(
            self.lobe,
            self.diffuse.get(q),
            self.specular.get(q),
            sane_nonneg(self.exponent.get(q)),
            self.normalized,
        ))
    }
    fn components(&self) -> Vec<u32> {
        Phong::COMPONENTS.to_vec()
    }
    fn heap_bytes(&self) -> usize {
        self.diffuse.heap_bytes() + self.specular.heap_bytes()
    }
    fn type_name(&self) -> &'static str {
        match self.lobe {
            PhongLobe::Phong => "phong",
            PhongLobe::BlinnPhong => "blinnphong",
        }
    }
}

#[cfg(test)]
impl Phong {
    fn albedo_estimate_parts(&self) -> (Spectrum, Spectrum) {
        (self.diffuse, self.specular)
    }
}

impl Bsdf for Phong {
    fn flags(&self) -> u32 {
        Self::COMPONENTS[0] | Self::COMPONENTS[1]
    }

    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if !(wi.z > 0.0 && wo.z > 0.0) {
            return (Spectrum::ZERO, 0.0);
        }
        let (pd, ps) = self.selection(ctx);
        let mut f = Spectrum::ZERO;
        let mut pdf = 0.0;
        if ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) {
            f += self.diffuse * FRAC_1_PI;
            pdf += pd * warp::cosine_hemisphere_pdf(wo);
        }
        if ctx.is_enabled(flags::GLOSSY_REFLECTION, 1) {
            let (v, lobe_pdf) = self.lobe_terms(wi, wo);
            f += self.specular * (self.scale * v);
            pdf += ps * lobe_pdf;
        }
        (f * wo.z, pdf)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if wi.z.is_nan() || wi.z <= 0.0 {
            return None;
        }
        let (pd, ps) = self.selection(ctx);
        if pd + ps <= 0.0 {
            return None;
        }
        let glossy = !(u1 < pd || ps == 0.0);
        let wo = if glossy { self.sample_lobe(wi, u2)? } else { warp::square_to_cosine_hemisphere(u2) };
        if wo.z.is_nan() || wo.z <= 0.0 {
            return None;
        }
        let (value, pdf) = self.eval_pdf(ctx, wi, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = value / pdf;
        weight.is_finite().then_some(Sample {
            wo,
            pdf,
            eta: 1.0,
            weight,
            sampled_type: if glossy { flags::GLOSSY_REFLECTION } else { flags::DIFFUSE_REFLECTION },
            sampled_component: glossy as u32,
        })
    }
}

impl crate::models::coating::AlbedoEstimate for Phong {
    fn albedo_estimate(&self) -> Spectrum {
        self.diffuse + self.specular * self.lobe_albedo_typical
    }
    fn diffuse_fraction(&self) -> f32 {
        let total = self.weight_diffuse + self.weight_glossy;
        if total > 0.0 {
            self.weight_diffuse / total
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{self, dir, Chi2Grid};
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI as PI64;

    const LOBES: [PhongLobe; 2] = [PhongLobe::Phong, PhongLobe::BlinnPhong];

    fn spec_only(lobe: PhongLobe, n: f32, normalized: bool) -> Phong {
        Phong::new(lobe, Spectrum::ZERO, Spectrum::ONE, n, normalized)
    }

    fn mixed(lobe: PhongLobe, n: f32, normalized: bool) -> Phong {
        Phong::new(lobe, Spectrum::new(0.5, 0.4, 0.3, 0.2), Spectrum::new(0.2, 0.3, 0.4, 0.5), n, normalized)
    }

    /// ∫ g(w) dω over polar angles α < alpha_max about `axis`, by the midpoint
    /// rule in (α, φ), accumulated in f64.
    fn sphere_integral(axis: Vec3, n_alpha: usize, n_phi: usize, alpha_max: f64, g: impl Fn(Vec3) -> f64) -> f64 {
        let (t, b) = crate::frame::basis(axis);
        let (da, dp) = (alpha_max / n_alpha as f64, 2.0 * PI64 / n_phi as f64);
        let mut sum = 0.0;
        for i in 0..n_alpha {
            let a = (i as f64 + 0.5) * da;
            let (sa, ca) = a.sin_cos();
            let mut ring = 0.0;
            for j in 0..n_phi {
                let (sp, cp) = ((j as f64 + 0.5) * dp).sin_cos();
                let w = t * (sa * cp) as f32 + b * (sa * sp) as f32 + axis * ca as f32;
                ring += g(w);
            }
            sum += ring * sa;
        }
        sum * da * dp
    }

    /// Directional albedo of channel 0 at incidence `wi`, by quadrature about
    /// R (where every lobe peaks). The integrand f cos θo is continuous (it
    /// vanishes at the horizon), so the midpoint rule converges as O(h²).
    fn albedo(m: &Phong, wi: Vec3, n_alpha: usize, n_phi: usize) -> f64 {
        let ctx = Context::default();
        sphere_integral(reflect_z(wi), n_alpha, n_phi, PI64, |wo| m.eval(&ctx, wi, wo).x as f64)
    }

    #[test]
    fn hand_derived_values() {
        // wi at 60° on the -x side, wo at 30° on the +x side, both in the xz plane.
        // Phong: R = (sin60, 0, cos60), so cos(R, wo) = cos(60° - 30°) = cos 30°, cos² = 3/4.
        // Blinn-Phong: h bisects polar angles -60° and +30°, so θh = 15°,
        // cos² 15° = (1 + cos 30°)/2, and wo·h = cos(30° + 15°) = cos 45°.
        // n = 2, ρd = 0.5, ks = 0.2. Normalisations at n = 2: Phong (n+2)/(2π) = 2/π;
        // Blinn-Phong (n+2)(n+4)/(8π(n + 2^(-n/2))) = 24/(8π · 2.5) = 1.2/π.
        let wi = dir(60.0, 180.0);
        let wo = dir(30.0, 0.0);
        let (c30, c45) = (0.75f32.sqrt(), 0.5f32.sqrt());
        let kp = 0.75;
        let kb = (1.0 + c30) / 2.0;
        let cases = [
            (PhongLobe::Phong, false, 1.0, kp),
            (PhongLobe::Phong, true, 2.0 / PI, kp),
            (PhongLobe::BlinnPhong, false, 1.0, kb),
            (PhongLobe::BlinnPhong, true, 1.2 / PI, kb),
        ];
        let ctx = Context::default();
        for (lobe, normalized, s, k) in cases {
            let m = Phong::new(lobe, Spectrum::splat(0.5), Spectrum::splat(0.2), 2.0, normalized);
            assert!((m.lobe_scale() - s).abs() < 1e-6 * s, "{lobe:?} {normalized}: s {}", m.lobe_scale());
            let expect = (0.5 / PI + 0.2 * s * k) * c30;
            let v = m.eval(&ctx, wi, wo);
            assert!((v - Spectrum::splat(expect)).abs().max_element() < 2e-6, "{lobe:?} {normalized}: {v} vs {expect}");
            // pdf: the mixture of cos θo/π and the lobe's density, (n+1)/(2π) cos^n
            // (Phong) or (n+1)/(2π) cos^n θh / (4 wo·h) (Blinn-Phong).
            let (pd, ps) = m.selection(&ctx);
            let lobe_pdf = match lobe {
                PhongLobe::Phong => 1.5 / PI * k,
                PhongLobe::BlinnPhong => 1.5 / PI * k / (4.0 * c45),
            };
            let expect_pdf = pd * c30 / PI + ps * lobe_pdf;
            let p = m.pdf(&ctx, wi, wo);
            assert!((p - expect_pdf).abs() < 1e-6 * expect_pdf, "{lobe:?} {normalized}: pdf {p} vs {expect_pdf}");
            // Selection ∝ (max ρd, max ks · lobe albedo estimate).
            let ratio = ps / pd;
            let expect_ratio = 0.2 * m.lobe_albedo_typical() / 0.5;
            assert!((ratio - expect_ratio).abs() < 1e-6 * expect_ratio);
            // wi = wo = n: cos = 1 for both lobes, f = ρd/π + ks s.
            let v = m.eval(&ctx, Vec3::Z, Vec3::Z).x;
            assert!((v - (0.5 / PI + 0.2 * s)).abs() < 1e-6);
        }
    }

    #[test]
    fn normal_incidence_closed_forms() {
        // Hand values of ∫ k_spec cos θo dω at wi = n:
        // n = 0 (constant lobe): ∫ cos θo dω = π for both.
        // Phong n = 1: ∫ cos² θ dω = 2π/3 (the classic form's 2.094 > 1).
        // Blinn-Phong n = 2: cos²(θ/2) = (1 + cos θ)/2, so 2π ∫ (1+μ)/2 μ dμ = π(1/2 + 1/3) = 5π/6.
        let i = normal_incidence_integral;
        assert!((i(PhongLobe::Phong, 0.0) - PI64).abs() < 1e-12);
        assert!((i(PhongLobe::BlinnPhong, 0.0) - PI64).abs() < 1e-12);
        assert!((i(PhongLobe::Phong, 1.0) - 2.0 * PI64 / 3.0).abs() < 1e-12);
        assert!((i(PhongLobe::BlinnPhong, 2.0) - 5.0 * PI64 / 6.0).abs() < 1e-12);
        // Quadrature of eval at wi = n over θo ∈ [0, π/2], 8192 steps h. The lobe
        // has width σ ≈ n^(-1/2) (0.003 rad = 16 steps at n = 1e5) and the midpoint
        // error is ~(h/σ)²/24: < 1e-5 up to n = 1e3, 1.6e-4 at n = 1e5. f32
        // evaluation error < 1e-5 (cos^n from 1 - cos without cancellation).
        // Tolerance 2e-5 up to n = 1e3, 5e-4 above.
        let ctx = Context::default();
        for lobe in LOBES {
            for n in [0.0f32, 0.5, 1.0, 2.0, 7.5, 30.0, 100.0, 1e3, 1e4, 1e5] {
                for normalized in [false, true] {
                    let m = spec_only(lobe, n, normalized);
                    let a = sphere_integral(Vec3::Z, 8192, 8, PI64 / 2.0, |wo| m.eval(&ctx, Vec3::Z, wo).x as f64);
                    let expect = if normalized { 1.0 } else { i(lobe, n as f64) };
                    let tol = if n <= 1e3 { 2e-5 } else { 5e-4 };
                    println!("normal incidence {lobe:?} n={n} normalized={normalized}: {a:.6} (expect {expect:.6})");
                    assert!((a - expect).abs() < tol * expect, "{lobe:?} n={n} {normalized}: {a} vs {expect}");
                }
            }
        }
        // The (n+8)/(8π) approximation of the Blinn-Phong normalisation against the exact one.
        for n in [1.0, 4.0, 10.0, 30.0, 100.0, 1e3] {
            let ratio = (n + 8.0) / (8.0 * PI64) * i(PhongLobe::BlinnPhong, n);
            println!("(n+8)/(8pi) / exact at n={n}: {ratio:.4}");
        }
    }

    #[test]
    fn albedo_curves() {
        // Normalised lobes: albedo 1 at normal incidence, strictly below it
        // (and decreasing) elsewhere for n > 0; n = 0 is 1 everywhere.
        // Classic lobes: the maximum is at normal incidence too. 512 x 128
        // grid about R: quadrature error < 2e-4 at 0° up to n = 100 (checked
        // against the closed forms), tolerance 5e-4.
        let thetas = [0.0f32, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 85.0, 89.0];
        for lobe in LOBES {
            for normalized in [false, true] {
                for n in [0.0, 0.5, 1.0, 2.0, 10.0, 30.0, 100.0] {
                    let m = spec_only(lobe, n, normalized);
                    let a: Vec<f64> = thetas.iter().map(|&t| albedo(&m, dir(t, 30.0), 512, 128)).collect();
                    let line: String = thetas.iter().zip(&a).map(|(t, a)| format!(" {t}:{a:.4}")).collect();
                    println!("albedo {lobe:?} normalized={normalized} n={n}:{line}");
                    let a0 = if normalized { 1.0 } else { normal_incidence_integral(lobe, n as f64) };
                    assert!((a[0] - a0).abs() < 5e-4 * a0, "{lobe:?} n={n} {normalized}: {} vs {a0}", a[0]);
                    for k in 1..a.len() {
                        if n == 0.0 {
                            assert!((a[k] - a0).abs() < 1e-4 * a0);
                        } else {
                            assert!(a[k] < a[k - 1], "{lobe:?} n={n}: not decreasing at {}", thetas[k]);
                            assert!(a[k] < a0 * (1.0 - 1e-3));
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn albedo_estimate_matches_quadrature() {
        use crate::models::coating::AlbedoEstimate;
        // The fitted estimate at cos θi = 0.6 against quadrature, within 2 %.
        let wi = Vec3::new(0.8, 0.0, 0.6);
        let mut worst: f64 = 0.0;
        for lobe in LOBES {
            for n in [0.0, 0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0, 30.0, 100.0, 1e3] {
                for normalized in [false, true] {
                    let m = spec_only(lobe, n, normalized);
                    let a = albedo(&m, wi, 2048, 256);
                    let e = m.albedo_estimate().x as f64;
                    worst = worst.max((e - a).abs() / a);
                    assert!((e - a).abs() < 0.02 * a, "{lobe:?} n={n} {normalized}: estimate {e} vs {a}");
                }
            }
        }
        println!("albedo estimate at cos 0.6: worst relative error {worst:.4}");
        let m = mixed(PhongLobe::Phong, 30.0, true);
        let f = m.diffuse_fraction();
        let expect = 0.5 / (0.5 + 0.5 * m.lobe_albedo_typical());
        assert!((f - expect).abs() < 1e-6);
        assert_eq!(Phong::new(PhongLobe::Phong, Spectrum::ZERO, Spectrum::ZERO, 1.0, false).diffuse_fraction(), 1.0);
    }

    #[test]
    fn reciprocity() {
        // Both lobes are symmetric: R(wi)·wo = wi·R(wo) (the mirror is a
        // symmetric orthogonal map) and h(wi, wo) = h(wo, wi).
        let mut rng = rand_pcg::Pcg32::seed_from_u64(7);
        let ctx = Context::default();
        for lobe in LOBES {
            for normalized in [false, true] {
                for n in [0.0, 1.0, 30.0, 1000.0] {
                    let m = mixed(lobe, n, normalized);
                    for _ in 0..2000 {
                        let wi = warp::square_to_cosine_hemisphere(Vec2::new(rng.random(), rng.random()));
                        let wo = warp::square_to_cosine_hemisphere(Vec2::new(rng.random(), rng.random()));
                        if wi.z < 1e-3 || wo.z < 1e-3 {
                            continue;
                        }
                        let a = m.eval(&ctx, wi, wo) / wo.z;
                        let b = m.eval(&ctx, wo, wi) / wi.z;
                        assert!((a - b).abs().max_element() <= 1e-4 * a.max_element().max(1e-3), "{a} vs {b}");
                    }
                }
            }
        }
    }

    #[test]
    fn pdf_integrates_to_sampled_fraction() {
        // ∫ pdf dω over the upper hemisphere equals the fraction of sample()
        // calls that return a direction (lobe samples below the horizon, and
        // Blinn-Phong half vectors facing away from wi, are lost). Fraction from
        // a 512² stratified grid per component (indicator boundary error ~1e-4), the
        // integral from a 1024 x 256 grid; tolerance 1e-3.
        let cases = [(0.0, 0.0), (1.0, 30.0), (20.0, 60.0), (300.0, 75.0), (5.0, 85.0)];
        for lobe in LOBES {
            for (n, theta) in cases {
                for (label, ctx) in [("all", Context::default()), ("glossy", Context::component(1))] {
                    let m = mixed(lobe, n, true);
                    let wi = dir(theta, 200.0);
                    let integral = sphere_integral(reflect_z(wi), 1024, 256, PI64, |wo| m.pdf(&ctx, wi, wo) as f64);
                    // Per component (u1 = 0 picks diffuse when enabled, u1 -> 1 the
                    // lobe), weighted by the selection probabilities.
                    let g = 512;
                    let valid = |u1: f32| {
                        let mut hits = 0usize;
                        for i in 0..g {
                            for j in 0..g {
                                let u2 = Vec2::new((i as f32 + 0.5) / g as f32, (j as f32 + 0.5) / g as f32);
                                hits += m.sample(&ctx, wi, u1, u2).is_some() as usize;
                            }
                        }
                        hits as f64 / (g * g) as f64
                    };
                    let (pd, ps) = m.selection(&ctx);
                    let fraction = pd as f64 * valid(0.0) + ps as f64 * valid(0.999_999);
                    println!("{lobe:?} n={n} θi={theta} {label}: ∫pdf = {integral:.5}, sampled fraction {fraction:.5}");
                    assert!((integral - fraction).abs() < 1e-3, "{lobe:?} n={n} θ={theta}: {integral} vs {fraction}");
                }
            }
        }
    }

    #[test]
    fn sample_agrees_with_eval_and_pdf() {
        let mut rng = rand_pcg::Pcg32::seed_from_u64(11);
        for lobe in LOBES {
            for normalized in [false, true] {
                for n in [0.0, 2.0, 50.0, 1e5] {
                    let m = mixed(lobe, n, normalized);
                    for ctx in [Context::default(), Context::component(0), Context::component(1)] {
                        for _ in 0..2000 {
                            let wi = warp::square_to_cosine_hemisphere(Vec2::new(rng.random(), rng.random()));
                            let Some(s) = m.sample(&ctx, wi, rng.random(), Vec2::new(rng.random(), rng.random()))
                            else {
                                continue;
                            };
                            let (f, p) = m.eval_pdf(&ctx, wi, s.wo);
                            assert_eq!(p, s.pdf);
                            assert_eq!(m.pdf(&ctx, wi, s.wo), p);
                            assert_eq!(m.eval(&ctx, wi, s.wo), f);
                            assert!((s.weight * p - f).abs().max_element() <= 1e-5 * f.max_element());
                            assert!(s.wo.z > 0.0 && (s.wo.length() - 1.0).abs() < 1e-4);
                            assert_eq!(s.eta, 1.0);
                            assert_eq!(
                                s.sampled_type,
                                [flags::DIFFUSE_REFLECTION, flags::GLOSSY_REFLECTION][s.sampled_component as usize]
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn chi_square_sampling() {
        // Threshold: Chi2::limit, a 5-sigma bound on χ² for these dof.
        let cases = [(0.0, 40.0), (1.0, 20.0), (20.0, 50.0), (60.0, 70.0)];
        for lobe in LOBES {
            for (k, (n, theta)) in cases.into_iter().enumerate() {
                for (label, ctx) in [("all", Context::default()), ("glossy", Context::component(1))] {
                    let m = mixed(lobe, n, false);
                    let grid = Chi2Grid { n_mu: 16, n_phi: 32, sub: 12, samples: 400_000, seed: 100 + k as u64 };
                    let c = testkit::chi_square(&m, &ctx, dir(theta, 60.0), &grid);
                    println!(
                        "chi2 {lobe:?} n={n} θi={theta} {label}: {:.1} (dof {}, limit {:.1})",
                        c.stat,
                        c.dof,
                        c.limit()
                    );
                    assert!(c.passes(), "{lobe:?} n={n} θ={theta} {label}: χ² {} > {}", c.stat, c.limit());
                }
            }
        }
    }

    #[test]
    fn component_masking() {
        let wi = dir(40.0, 10.0);
        let wo = dir(35.0, 200.0);
        let u2 = Vec2::new(0.3, 0.7);
        for lobe in LOBES {
            let m = mixed(lobe, 10.0, true);
            let all = Context::default();
            let diffuse = Context::component(0);
            let glossy = Context::component(1);
            let by_type = |t: u32| Context { type_mask: t, ..Context::default() };
            // Values add up; each component alone has its own pdf.
            let (fd, fs) = (m.eval(&diffuse, wi, wo), m.eval(&glossy, wi, wo));
            assert!((m.eval(&all, wi, wo) - fd - fs).abs().max_element() < 1e-6);
            assert!((fd - Spectrum::new(0.5, 0.4, 0.3, 0.2) / PI * wo.z).abs().max_element() < 1e-6);
            assert_eq!(m.eval(&by_type(flags::DIFFUSE_REFLECTION), wi, wo), fd);
            assert_eq!(m.eval(&by_type(flags::GLOSSY_REFLECTION), wi, wo), fs);
            assert!((m.pdf(&diffuse, wi, wo) - wo.z / PI).abs() < 1e-6);
            let (pd, ps) = m.selection(&all);
            let mix = pd * m.pdf(&diffuse, wi, wo) + ps * m.pdf(&glossy, wi, wo);
            assert!((m.pdf(&all, wi, wo) - mix).abs() < 1e-6 * mix);
            // Nothing enabled: component 2, or an empty / delta-only mask.
            for ctx in [Context::component(2), by_type(0), by_type(flags::DELTA_REFLECTION)] {
                assert_eq!(m.eval(&ctx, wi, wo), Spectrum::ZERO);
                assert_eq!(m.pdf(&ctx, wi, wo), 0.0);
                assert!(m.sample(&ctx, wi, 0.5, u2).is_none());
            }
            // Sampling picks only enabled components, for every u1.
            for u1 in [0.0, 0.3, 0.6, 0.999_999] {
                let s = m.sample(&diffuse, wi, u1, u2).unwrap();
                assert_eq!((s.sampled_component, s.sampled_type), (0, flags::DIFFUSE_REFLECTION));
                let s = m.sample(&by_type(flags::GLOSSY_REFLECTION), wi, u1, u2).unwrap();
                assert_eq!((s.sampled_component, s.sampled_type), (1, flags::GLOSSY_REFLECTION));
            }
            assert_eq!(m.flags(), Phong::COMPONENTS[0] | Phong::COMPONENTS[1]);
            assert_eq!(m.components()[1], flags::GLOSSY_REFLECTION | flags::FRONT_SIDE);
        }
    }

    #[test]
    fn zero_spectra_are_never_sampled() {
        let wi = dir(30.0, 0.0);
        for lobe in LOBES {
            let no_spec = Phong::new(lobe, Spectrum::splat(0.5), Spectrum::ZERO, 10.0, false);
            let no_diff = Phong::new(lobe, Spectrum::ZERO, Spectrum::splat(0.5), 10.0, false);
            let black = Phong::new(lobe, Spectrum::ZERO, Spectrum::ZERO, 10.0, false);
            assert_eq!(no_spec.selection(&Context::default()), (1.0, 0.0));
            assert_eq!(no_diff.selection(&Context::default()), (0.0, 1.0));
            for i in 0..64 {
                let u1 = i as f32 / 64.0;
                let u2 = Vec2::new(0.37, 0.1 + 0.8 * u1);
                assert_eq!(no_spec.sample(&Context::default(), wi, u1, u2).unwrap().sampled_component, 0);
                if let Some(s) = no_diff.sample(&Context::default(), wi, u1, u2) {
                    assert_eq!(s.sampled_component, 1);
                }
                assert!(black.sample(&Context::default(), wi, u1, u2).is_none());
                assert!(no_spec.sample(&Context::component(1), wi, u1, u2).is_none());
            }
            assert_eq!(black.pdf(&Context::default(), wi, wi), 0.0);
        }
    }

    #[test]
    fn parameters_are_clamped() {
        let m = Phong::new(PhongLobe::Phong, Spectrum::splat(f32::NAN), Spectrum::splat(-1.0), 1e9, true);
        assert_eq!(m.exponent(), MAX_EXPONENT);
        assert_eq!(m.albedo_estimate_parts(), (Spectrum::ZERO, Spectrum::ZERO));
        assert_eq!(Phong::new(PhongLobe::BlinnPhong, Spectrum::ONE, Spectrum::ONE, f32::NAN, true).exponent(), 0.0);
        assert_eq!(Phong::new(PhongLobe::BlinnPhong, Spectrum::ONE, Spectrum::ONE, -3.0, true).exponent(), 0.0);
        let big = Phong::new(PhongLobe::Phong, Spectrum::splat(f32::INFINITY), Spectrum::ONE, 1.0, true);
        assert_eq!(big.albedo_estimate_parts().0, Spectrum::splat(MAX_REFLECTANCE));
        // Normalisations stay finite at the extremes.
        for lobe in LOBES {
            for n in [0.0, 1e-30, MAX_EXPONENT] {
                let m = spec_only(lobe, n, true);
                assert!(m.lobe_scale().is_finite() && m.lobe_scale() > 0.0);
                assert!(m.lobe_albedo_typical().is_finite() && m.lobe_albedo_typical() > 0.0);
            }
        }
    }

    #[test]
    fn degenerate_inputs_stay_finite() {
        let g = (1.0f32 - 1e-14).sqrt();
        let dirs = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(g, 0.0, 1e-7),
            Vec3::new(-g, 0.0, 1e-7),
            Vec3::new(0.0, g, 1e-7),
            Vec3::X,
            -Vec3::X,
            Vec3::new(0.6, 0.0, -0.8),
            Vec3::new(0.6, 0.0, 0.8),
            Vec3::new(-0.6, 0.0, 0.8),
            Vec3::new(0.0, 1e-20, 1.0),
        ];
        let spectra = [Spectrum::ZERO, Spectrum::ONE, Spectrum::splat(MAX_REFLECTANCE)];
        let ctxs = [Context::default(), Context::component(0), Context::component(1)];
        for lobe in LOBES {
            for normalized in [false, true] {
                for n in [0.0, 1e-6, 1.0, 30.0, 1e4, MAX_EXPONENT] {
                    for (kd, ks) in spectra.iter().flat_map(|&a| spectra.iter().map(move |&b| (a, b))) {
                        let m = Phong::new(lobe, kd, ks, n, normalized);
                        for ctx in &ctxs {
                            for &wi in &dirs {
                                for &wo in dirs.iter().chain([wi, -wi].iter()) {
                                    let (f, p) = m.eval_pdf(ctx, wi, wo);
                                    assert!(f.is_finite() && f.min_element() >= 0.0, "{wi} {wo}: {f}");
                                    assert!(p.is_finite() && p >= 0.0, "{wi} {wo}: {p}");
                                }
                                for u in [0.0, 1e-7, 0.5, 0.999_999_9] {
                                    for v in [0.0, 0.25, 0.999_999_9] {
                                        if let Some(s) = m.sample(ctx, wi, u, Vec2::new(u, v)) {
                                            assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0);
                                            assert!(s.pdf.is_finite() && s.pdf > 0.0 && s.wo.is_finite());
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
    }
}
