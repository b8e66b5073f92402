//! Oren–Nayar rough diffuse reflection (Oren & Nayar, "Generalization of
//! Lambert's Reflectance Model", SIGGRAPH 1994), in two forms.
//!
//! The surface is a field of V-cavities whose Lambertian facets have a
//! Gaussian distribution of slope angle with standard deviation σ (radians).
//! θi, θo are the polar angles of wi, wo, φ = φo − φi, α = max(θi, θo),
//! β = min(θi, θo).
//!
//! - `Qualitative` (the paper's simplified model; the lecture slide "Sample BRDF –
//!   Oren-Nayar"): f = ρ/π (A + B max(0, cos φ) sin α tan β),
//!   A = 1 − 0.5 σ²/(σ² + 0.33), B = 0.45 σ²/(σ² + 0.09).
//!   Computed without acos/atan: cos φ sin θi sin θo = wi.x wo.x + wi.y wo.y =: s
//!   and sin α tan β = sin θi sin θo / max(cos θi, cos θo), so
//!   f cos θo = ρ/π (A cos θo + B max(0, s) cos θo / max(cos θi, cos θo)),
//!   exact at wi = wo = n (s = 0) and bounded at grazing angles.
//! - `Full` (the paper's complete model, direct term L1 and interreflection L2):
//!   f = ρ/π L1 + ρ²/π L2 with
//!   L1 = C1 + cos φ C2 tan β + (1 − |cos φ|) C3 tan((α + β)/2),
//!   C1 = 1 − 0.5 σ²/(σ² + 0.33),
//!   C2 = 0.45 σ²/(σ² + 0.09) sin α                  if cos φ ≥ 0,
//!   C2 = 0.45 σ²/(σ² + 0.09) (sin α − (2β/π)³)      otherwise,
//!   C3 = 0.125 σ²/(σ² + 0.09) (4αβ/π²)²,
//!   L2 = 0.17 σ²/(σ² + 0.13) (1 − cos φ (2β/π)²)   (interreflections).
//!   L2 is weighted by ρ², per channel, so the model is not linear in ρ.
//!   α and β need acos (C2, C3, L2 are polynomial in the angles); tan β and
//!   tan((α+β)/2) = (sin α + sin β)/(cos α + cos β) are formed from cosines and
//!   folded with cos θo so eval stays bounded. The formulas were checked
//!   against public implementations: Mitsuba 0.6 `src/bsdfs/roughdiffuse.cpp`
//!   (Jakob; its default `useFastApprox = false` is this form) and
//!   antoinecrts/ProjetMoteur3D `Core/Materials/Common/BRDF/diffuse/OrenNayar.glsl`
//!   (both agree with the above; an appleseed-style variant using |cos φ| in
//!   the C2 term was seen and not followed).
//!   Deviation: L1 goes negative in grazing forward directions
//!   (both θ near 90°, cos φ near −1: C2 tan β → 0.45 σ²/(σ²+0.09) · 6/π
//!   exceeds C1 for σ > 0.664); L1 is clamped at 0 there (`full_l1_sign`: min of the
//!   unclamped L1 ≈ −0.16 at σ = 1).
//! - σ = 0 gives A = C1 = 1, B = C2 = C3 = L2 = 0: Lambert exactly.
//!
//! Parameters: ρ per channel, clamped to [0, 1] (NaN → 0); σ in radians,
//! clamped to [0, π/2] (NaN → 0). [`sigma_from_alpha`] converts a Beckmann
//! RMS slope α to σ = α/√2 (see its doc).
//!
//! Status (measured by the tests named):
//! - Energy (`directional_albedo`, ρ = 1, midpoint quadrature in
//!   (cos θo, φ), max over θi with cos θi ∈ [0.001, 1]), σ = 0.1 / 0.3 / 0.5 / 1.0:
//!   qualitative max 1.0078 / 1.0053 / 0.9498 / 0.8304,
//!   full max 1.0150 / 1.0504 / 1.0257 / 0.9362,
//!   all at grazing incidence; at normal incidence A = 0.985 / 0.893 / 0.784 /
//!   0.624 (qualitative) and C1 + 0.17σ²/(σ²+0.13) = 0.997 / 0.962 / 0.896 /
//!   0.774 (full). The qualitative albedo is ρ (A + B KQ(θi)) with KQ rising
//!   from 0 to 1/2 at grazing, so its supremum A + B/2 exceeds 1 for σ < 0.326.
//!   Neither form conserves energy strictly at ρ = 1 (up to +0.8 % and
//!   +5 %, at grazing incidence only); both lose energy at normal incidence.
//!   The 2-D quadrature matches independent 1-D reduced integrals to < 1e-3
//!   (`albedo_matches_reduced_integrals`); the L2 term adds exactly
//!   0.17 ρ² σ²/(σ²+0.13) at every θi (its cos φ part integrates to 0).
//! - Reciprocity: yes for both forms, every factor is symmetric in wi, wo
//!   (α, β, cos φ, the C2 switch, the L1 clamp); `reciprocal` measures max
//!   relative |f(wi,wo) − f(wo,wi)| / f = 3.3e-7 over random pairs (f32
//!   rounding only; asserted < 1e-5).
//! - Sampling: cosine-weighted hemisphere (Malley, as Lambert), exact pdf;
//!   the retro-reflective lobe is not importance sampled.
//!   Component list: [`DIFFUSE_REFLECTION | FRONT_SIDE`] (Mitsuba 0.6 tags
//!   `roughdiffuse` as glossy; here it is diffuse as the lobe covers the
//!   hemisphere and only the cosine is importance sampled).

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::models::coating::AlbedoEstimate;
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_1_SQRT_2, FRAC_2_PI, FRAC_PI_2};

/// Largest σ accepted (radians); larger values are clamped.
pub const SIGMA_MAX: f32 = FRAC_PI_2;

/// Which of the paper's two forms to evaluate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OrenNayarForm {
    /// A + B max(0, cos φ) sin α tan β (single scattering, simplified).
    Qualitative,
    /// C1, C2, C3 direct term plus the ρ² interreflection term.
    #[default]
    Full,
}

/// Beckmann RMS slope α → Oren–Nayar σ: σ = α/√2, clamped to [0, π/2]
/// (negative or NaN α gives 0).
///
/// Beckmann D(m) cos θm is the slope density exp(−(p² + q²)/α²)/(π α²), so
/// each slope component p, q (the slope seen in one vertical cross-section,
/// which is what a V-cavity's facet angle measures) has RMS α/√2, while α is
/// the RMS of the full slope |(p, q)|. σ is an angle; taking the slope angle
/// equal to the slope (small-angle, θa ≈ tan θa) gives σ = α/√2. This is the
/// conversion Mitsuba 0.6 `roughdiffuse` applies to its `alpha` (reported
/// there as a close fit up to α ≈ 0.5), so scenes written for it match.
/// Tested against lamina's Beckmann in `sigma_from_alpha_matches_beckmann_slopes`.
#[inline]
pub fn sigma_from_alpha(alpha: f32) -> f32 {
    if alpha > 0.0 {
        (alpha * FRAC_1_SQRT_2).min(SIGMA_MAX)
    } else {
        0.0
    }
}

/// Reduced integrals of the geometric factors at cos θi = 0.6 (see
/// `albedo_matches_reduced_integrals`): albedo_q = ρ (A + B KQ),
/// albedo_full = ρ (C1 + C2' K2 + C3' K3) + ρ² C4 with C2' = 0.45 σ²/(σ²+0.09),
/// C3' = 0.125 σ²/(σ²+0.09), C4 = 0.17 σ²/(σ²+0.13).
/// KQ = (2/π) ∫ sin α tan β cos θo sin θo dθo,
/// K2 = (2/π) ∫ (2β/π)³ tan β cos θo sin θo dθo,
/// K3 = ((2π − 4)/π) ∫ (4αβ/π²)² tan((α+β)/2) cos θo sin θo dθo (θo ∈ [0, π/2]).
const KQ_06: f32 = 0.251_978_5;
const K2_06: f32 = 0.045_422_74;
const K3_06: f32 = 0.059_909_39;

#[derive(Clone, Copy, Debug)]
pub struct OrenNayar {
    pub reflectance: Spectrum,
    pub sigma: f32,
    pub form: OrenNayarForm,
    /// A = C1.
    c1: f32,
    /// B (qualitative) = the C2 prefactor 0.45 σ²/(σ²+0.09).
    c2: f32,
    /// 0.125 σ²/(σ²+0.09).
    c3: f32,
    /// 0.17 σ²/(σ²+0.13).
    c4: f32,
}

impl OrenNayar {
    pub const FLAGS: u32 = flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE;
    pub const COMPONENTS: [u32; 1] = [Self::FLAGS];

    /// `reflectance` ρ per channel (clamped to [0, 1]), `sigma` the standard
    /// deviation of the facet slope angle in radians (clamped to [0, π/2]),
    /// `form` the variant.
    pub fn new(reflectance: Spectrum, sigma: f32, form: OrenNayarForm) -> Self {
        let reflectance = reflectance.max(Spectrum::ZERO).min(Spectrum::ONE);
        let reflectance = Spectrum::select(reflectance.is_nan_mask(), Spectrum::ZERO, reflectance);
        let sigma = if sigma > 0.0 { sigma.min(SIGMA_MAX) } else { 0.0 };
        let s2 = sigma * sigma;
        let t = s2 / (s2 + 0.09);
        Self {
            reflectance,
            sigma,
            form,
            c1: 1.0 - 0.5 * s2 / (s2 + 0.33),
            c2: 0.45 * t,
            c3: 0.125 * t,
            c4: 0.17 * s2 / (s2 + 0.13),
        }
    }

    pub fn components(&self) -> [u32; 1] {
        Self::COMPONENTS
    }

    /// (L1 cos θo, L2 cos θo): the geometric factors of ρ/π and ρ²/π, with
    /// the cosine of wo folded in; `None` outside the upper hemispheres.
    #[inline]
    fn terms(&self, wi: Vec3, wo: Vec3) -> Option<(f32, f32)> {
        if !(wi.z > 0.0 && wo.z > 0.0 && wi.is_finite() && wo.is_finite()) {
            return None;
        }
        let (ci, co) = (wi.z.min(1.0), wo.z.min(1.0));
        // cos β = max, cos α = min (β is the smaller polar angle).
        let (cb, ca) = if ci >= co { (ci, co) } else { (co, ci) };
        // s = cos φ sin θi sin θo; co / cb ≤ 1.
        let s = wi.x * wo.x + wi.y * wo.y;
        let co_cb = co / cb;
        match self.form {
            OrenNayarForm::Qualitative => Some((self.c1 * co + self.c2 * s.max(0.0) * co_cb, 0.0)),
            OrenNayarForm::Full => {
                let sa = (1.0 - ca * ca).max(0.0).sqrt();
                let sb = (1.0 - cb * cb).max(0.0).sqrt();
                let alpha = ca.acos();
                let beta = cb.acos();
                // cos φ from the tangential parts; undefined at the pole, where
                // every term that uses it carries a factor β (or sin β) = 0.
                let ni = (wi.x * wi.x + wi.y * wi.y).sqrt();
                let no = (wo.x * wo.x + wo.y * wo.y).sqrt();
                let cos_phi = if ni > 1e-18 && no > 1e-18 { (s / (ni * no)).clamp(-1.0, 1.0) } else { 0.0 };
                let b2 = FRAC_2_PI * beta;
                // cos φ C2 tan β cos θo = C2' (s − [cos φ < 0] cos φ (2β/π)³ sin β) cos θo / cos β.
                let back = if cos_phi < 0.0 { cos_phi * b2 * b2 * b2 * sb } else { 0.0 };
                let t2 = self.c2 * (s - back) * co_cb;
                // (1 − |cos φ|) C3 tan((α+β)/2) cos θo, tan of the half sum from
                // the half-angle formula; co / (ca + cb) ≤ 1.
                let ab = 4.0 * FRAC_1_PI * FRAC_1_PI * alpha * beta;
                let t3 = (1.0 - cos_phi.abs()) * self.c3 * ab * ab * (sa + sb) * (co / (ca + cb));
                let l1 = (self.c1 * co + t2 + t3).max(0.0);
                let l2 = self.c4 * (1.0 - cos_phi * b2 * b2) * co;
                Some((l1, l2))
            }
        }
    }

    #[inline]
    fn value(&self, wi: Vec3, wo: Vec3) -> Spectrum {
        match self.terms(wi, wo) {
            Some((l1, l2)) => {
                // Grouped as Lambert's ρ (cos θo / π), so σ = 0 matches it bit for bit.
                let r = self.reflectance;
                r * (FRAC_1_PI * l1) + r * r * (FRAC_1_PI * l2)
            }
            None => Spectrum::ZERO,
        }
    }
}

impl Bsdf for OrenNayar {
    fn flags(&self) -> u32 {
        Self::FLAGS
    }

    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if !ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) {
            return (Spectrum::ZERO, 0.0);
        }
        let usable = wi.z > 0.0 && wo.z > 0.0 && wi.is_finite() && wo.is_finite();
        (self.value(wi, wo), if usable { warp::cosine_hemisphere_pdf(wo) } else { 0.0 })
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, _u1: f32, u2: Vec2) -> Option<Sample> {
        let usable = ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) && wi.z > 0.0 && wi.is_finite();
        if !usable {
            return None;
        }
        let wo = warp::square_to_cosine_hemisphere(u2);
        let pdf = self.pdf(ctx, wi, wo);
        if pdf.is_nan() || pdf <= 0.0 {
            return None;
        }
        Some(Sample {
            wo,
            pdf,
            eta: 1.0,
            weight: self.value(wi, wo) / pdf,
            sampled_type: flags::DIFFUSE_REFLECTION,
            sampled_component: 0,
        })
    }
}

impl AlbedoEstimate for OrenNayar {
    /// Directional albedo at cos θi = 0.6 from the reduced integrals
    /// (exact up to quadrature error < 1e-3 where the L1 clamp is inactive,
    /// which holds at that angle for every σ; `albedo_estimate_is_albedo_at_06`).
    fn albedo_estimate(&self) -> Spectrum {
        let r = self.reflectance;
        match self.form {
            OrenNayarForm::Qualitative => r * (self.c1 + self.c2 * KQ_06),
            OrenNayarForm::Full => r * (self.c1 + self.c2 * K2_06 + self.c3 * K3_06) + r * r * self.c4,
        }
    }
    fn diffuse_fraction(&self) -> f32 {
        1.0
    }
}

// The material description (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{
    err, field, sane_nonneg, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query, SpecParam,
};
use crate::models::{Leaf, Model};

/// `orennayar` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct OrenNayarDesc {
    reflectance: SpecParam,
    /// σ in radians, or the RMS slope α when `from_alpha`.
    roughness: FloatParam,
    from_alpha: bool,
    form: OrenNayarForm,
}

impl Declared for OrenNayarDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "orennayar",
        summary: "Oren–Nayar 1994 rough diffuse reflection: the lecture's qualitative A/B form or the full model with interreflection.",
        fields: &[
            field(Host::Texture, "reflectance", "spectrum", "0.5", "albedo ρ of the facets"),
            field(Host::ScalarTexture, "alpha", "float", "0.2", "RMS slope; σ = α/√2 (Mitsuba 0.6 `roughdiffuse`'s convention)"),
            field(Host::ScalarTexture, "sigma", "float", "—", "instead of alpha: standard deviation of the facet angle, radians (0 is Lambert)"),
            field(Host::Choice, "form", "string", "\"full\"", "full (C1, C2, C3 and the ρ² interreflection term) or qualitative (A + B max(0, cos Δφ) sin α tan β)")
                .options(&["full", "qualitative"]),
        ],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        if f.has("sigma") && f.has("alpha") {
            return err(&f.path("sigma"), "give either sigma (radians) or alpha (RMS slope), not both");
        }
        let from_alpha = !f.has("sigma");
        Ok(Self {
            reflectance: p.spectrum(f, "reflectance")?,
            // sigma is read only when given (its default is alpha's).
            roughness: if from_alpha { p.float(f, "alpha")? } else { p.float_or(f, "sigma", 0.0)? },
            from_alpha,
            form: match f.choice("form")?.as_str() {
                "full" => OrenNayarForm::Full,
                _ => OrenNayarForm::Qualitative,
            },
        }
        .into())
    }
}

impl LeafModel for OrenNayarDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        let r = sane_nonneg(self.roughness.get(q));
        let sigma = if self.from_alpha { sigma_from_alpha(r) } else { r };
        Leaf::OrenNayar(OrenNayar::new(self.reflectance.get(q), sigma, self.form))
    }
    fn components(&self) -> Vec<u32> {
        OrenNayar::COMPONENTS.to_vec()
    }
    fn heap_bytes(&self) -> usize {
        self.reflectance.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::Lambert;
    use crate::testkit::{self, dir, Expect};
    use rand::{Rng, SeedableRng};
    use std::f32::consts::PI;

    const FORMS: [OrenNayarForm; 2] = [OrenNayarForm::Qualitative, OrenNayarForm::Full];

    fn rng() -> rand_pcg::Pcg32 {
        rand_pcg::Pcg32::seed_from_u64(0x5eed_0e7e)
    }

    fn random_upper(r: &mut rand_pcg::Pcg32) -> Vec3 {
        let w = warp::square_to_uniform_sphere(Vec2::new(r.random(), r.random()));
        Vec3::new(w.x, w.y, w.z.abs())
    }

    /// ∫ f cos θo dωo = ∫₀¹ dx ∫₀^{2π} dφ eval, x = cos θo, by the midpoint
    /// rule, with [0, cos θi] and [cos θi, 1] given n_x/2 cells each so the
    /// α/β swap at θo = θi is a cell edge (eval is bounded and smooth in x
    /// elsewhere, also at grazing incidence where f ~ tan β peaks). wi lies in
    /// the xz plane, so f is even in φ: [0, π] is integrated and doubled; the
    /// cell edges include φ = π/2 (the kinks of max(0, cos φ) and |cos φ|).
    fn albedo(m: &OrenNayar, ci: f32, n_x: usize, n_phi: usize) -> Spectrum {
        let wi = Vec3::new((1.0 - ci * ci).max(0.0).sqrt(), 0.0, ci);
        let ctx = Context::default();
        let mut sum = glam::DVec4::ZERO;
        let half = n_x / 2;
        for (lo, hi) in [(0.0f64, ci as f64), (ci as f64, 1.0)] {
            let h = (hi - lo) / half as f64;
            if h <= 0.0 {
                continue;
            }
            for j in 0..half {
                let ct = (lo + (j as f64 + 0.5) * h) as f32;
                let st = (1.0 - ct * ct).max(0.0).sqrt();
                let mut row = glam::DVec4::ZERO;
                for k in 0..n_phi {
                    let phi = PI * (k as f32 + 0.5) / n_phi as f32;
                    let wo = Vec3::new(st * phi.cos(), st * phi.sin(), ct);
                    row += m.eval(&ctx, wi, wo).as_dvec4();
                }
                sum += row * h;
            }
        }
        (sum * (2.0 * std::f64::consts::PI / n_phi as f64)).as_vec4()
    }

    #[test]
    fn sigma_zero_is_lambert() {
        let rho = Spectrum::new(0.5, 0.25, 1.0, 0.75);
        let lambert = Lambert { reflectance: rho };
        let ctx = Context::default();
        let mut r = rng();
        for form in FORMS {
            let m = OrenNayar::new(rho, 0.0, form);
            for _ in 0..2000 {
                let (wi, wo) = (random_upper(&mut r), random_upper(&mut r));
                assert_eq!(m.eval(&ctx, wi, wo), lambert.eval(&ctx, wi, wo), "{form:?} {wi} {wo}");
                assert_eq!(m.pdf(&ctx, wi, wo), lambert.pdf(&ctx, wi, wo));
            }
            for (wi, wo) in [(Vec3::Z, Vec3::Z), (dir(89.9, 0.0), dir(89.9, 180.0)), (dir(60.0, 10.0), Vec3::Z)] {
                assert_eq!(m.eval(&ctx, wi, wo), lambert.eval(&ctx, wi, wo));
            }
        }
    }

    #[test]
    fn hand_values() {
        // σ = 0.5: σ² = 0.25, A = C1 = 1 − 0.125/0.58 = 0.7844828,
        // B = C2' = 0.45·0.25/0.34 = 0.3308824, C3' = 0.125·0.25/0.34 = 0.0919118,
        // C4 = 0.17·0.25/0.38 = 0.1118421. wi at θ = 60°, wo at θ = 30°:
        // α = 60°, β = 30°, sin α = 0.8660254, tan β = 0.5773503,
        // sin α tan β = 0.5, 2β/π = 1/3, 4αβ/π² = 4·(1/3)(1/6) = 2/9,
        // tan((α+β)/2) = tan 45° = 1; eval = f · cos 30° = f · 0.8660254.
        let rho = 0.5f32;
        let ctx = Context::default();
        let q = OrenNayar::new(Spectrum::splat(rho), 0.5, OrenNayarForm::Qualitative);
        let fl = OrenNayar::new(Spectrum::splat(rho), 0.5, OrenNayarForm::Full);
        let wi = dir(60.0, 0.0);
        let cos_o = 0.866_025_4f32;
        let check = |m: &OrenNayar, wo: Vec3, l1: f32, l2: f32| {
            let expect = (rho * l1 + rho * rho * l2) / PI * cos_o;
            let v = m.eval(&ctx, wi, wo);
            assert!((v.x - expect).abs() < 2e-6 * expect, "{:?} {wo}: {} vs {expect}", m.form, v.x);
            assert_eq!(v.x, v.w);
        };
        // φ = 0 (cos φ = 1): qualitative A + 0.5 B = 0.9499240; full L1 the same
        // (C3 term × (1 − |cos φ|) = 0), L2 = C4 (1 − 1/9) = 0.0994152.
        check(&q, dir(30.0, 0.0), 0.949_924, 0.0);
        check(&fl, dir(30.0, 0.0), 0.949_924, 0.099_415_2);
        // φ = 120° (cos φ = −0.5): qualitative A only.
        check(&q, dir(30.0, 120.0), 0.784_482_8, 0.0);
        // φ = 180° (cos φ = −1): C2 = B (sin α − 1/27) = 0.3308824·0.8289884 = 0.2742976,
        // L1 = A − C2 tan β = 0.7844828 − 0.1583658 = 0.6261170, L2 = C4 (1 + 1/9) = 0.1242690.
        check(&q, dir(30.0, 180.0), 0.784_482_8, 0.0);
        check(&fl, dir(30.0, 180.0), 0.626_117, 0.124_269);
        // φ = 90° (cos φ = 0): C3 (4αβ/π²)² tan 45° = 0.0919118·(2/9)² = 0.0045389,
        // L1 = 0.7890216, L2 = C4 = 0.1118421.
        check(&q, dir(30.0, 90.0), 0.784_482_8, 0.0);
        check(&fl, dir(30.0, 90.0), 0.789_021_6, 0.111_842_1);
        // wi = wo = n: β = 0, so only C1 and L2 = C4 remain.
        let v = fl.eval(&ctx, Vec3::Z, Vec3::Z).x;
        assert!((v - (rho * 0.784_482_8 + rho * rho * 0.111_842_1) / PI).abs() < 1e-6);
        let v = q.eval(&ctx, Vec3::Z, Vec3::Z).x;
        assert!((v - rho * 0.784_482_8 / PI).abs() < 1e-6);
    }

    #[test]
    fn interreflection_is_quadratic_per_channel() {
        // Channels 0.2 and 0.8: L2 enters as ρ², so eval(ρ) is not ρ·eval(1).
        let m = OrenNayar::new(Spectrum::new(0.2, 0.8, 1.0, 0.0), 0.5, OrenNayarForm::Full);
        let (wi, wo) = (dir(60.0, 0.0), dir(30.0, 90.0));
        let v = m.eval(&Context::default(), wi, wo);
        let cos_o = 0.866_025_4f32;
        for (c, rho) in [(v.x, 0.2f32), (v.y, 0.8), (v.z, 1.0)] {
            let expect = (rho * 0.789_021_6 + rho * rho * 0.111_842_1) / PI * cos_o;
            assert!((c - expect).abs() < 2e-6, "{c} vs {expect}");
        }
        assert_eq!(v.w, 0.0);
    }

    #[test]
    fn reciprocal() {
        let ctx = Context::default();
        let mut r = rng();
        for form in FORMS {
            for sigma in [0.1, 0.5, 1.0, SIGMA_MAX] {
                let m = OrenNayar::new(Spectrum::new(0.9, 0.5, 0.1, 1.0), sigma, form);
                let mut worst = 0.0f32;
                for _ in 0..5000 {
                    let (wi, wo) = (random_upper(&mut r), random_upper(&mut r));
                    if wi.z < 1e-3 || wo.z < 1e-3 {
                        continue;
                    }
                    let a = m.eval(&ctx, wi, wo) / wo.z;
                    let b = m.eval(&ctx, wo, wi) / wi.z;
                    let scale = a.max(b).max_element();
                    if scale > 0.0 {
                        worst = worst.max((a - b).abs().max_element() / scale);
                    }
                }
                println!("reciprocity {form:?} sigma {sigma}: max rel diff {worst:.2e}");
                assert!(worst < 1e-5, "{form:?} {sigma}: {worst}");
            }
        }
    }

    #[test]
    fn full_l1_sign() {
        // Unclamped L1 over a grid, to locate where the clamp acts.
        let l1 = |sigma: f32, ti: f32, to: f32, phi: f32| -> f32 {
            let s2 = sigma * sigma;
            let t = s2 / (s2 + 0.09);
            let (a, b, c) = (ti.max(to), ti.min(to), phi.cos());
            let c2 = 0.45 * t * (a.sin() - if c < 0.0 { (2.0 * b / PI).powi(3) } else { 0.0 });
            let c3 = 0.125 * t * (4.0 * a * b / (PI * PI)).powi(2);
            1.0 - 0.5 * s2 / (s2 + 0.33) + c * c2 * b.tan() + (1.0 - c.abs()) * c3 * ((a + b) / 2.0).tan()
        };
        let grid = |sigma: f32| {
            let mut lo = f32::MAX;
            for i in 1..180 {
                for j in 1..180 {
                    let (ti, to) = (i as f32 * FRAC_PI_2 / 180.0, j as f32 * FRAC_PI_2 / 180.0);
                    lo = lo.min(l1(sigma, ti, to, PI));
                }
            }
            lo
        };
        let (l05, l1s) = (grid(0.5), grid(1.0));
        println!("full model: min unclamped L1 = {l05:.4} (sigma 0.5), {l1s:.4} (sigma 1)");
        assert!(l05 > 0.1 && l1s < -0.1);
        // The clamp: eval stays >= 0 there, and equals the L2 part alone.
        let m = OrenNayar::new(Spectrum::splat(0.1), 1.0, OrenNayarForm::Full);
        let (wi, wo) = (dir(89.5, 0.0), dir(89.5, 180.0));
        let v = m.eval(&Context::default(), wi, wo).x;
        let b2 = (2.0 * 89.5f32.to_radians() / PI).powi(2);
        let l2 = 0.17 / 1.13 * (1.0 + b2) * wo.z;
        assert!(v >= 0.0 && (v - 0.01 * l2 / PI).abs() < 1e-6 * l2, "{v}");
    }

    #[test]
    fn directional_albedo() {
        // ρ = 1, cos θi from 1 down to 0.001 (denser near grazing). The maxima
        // are the header's figures; the qualitative one is at the grazing
        // limit, where KQ → (2/π) ∫ sin²θo dθo = 1/2, i.e. A + B/2.
        let cis: Vec<f32> = (0..=40).map(|k| 1.0 - (k as f32 / 40.0).powf(0.5) * 0.999).collect();
        let maxima = [
            (OrenNayarForm::Qualitative, [1.0078f32, 1.0053, 0.9498, 0.8304]),
            (OrenNayarForm::Full, [1.0150, 1.0504, 1.0257, 0.9362]),
        ];
        for (form, expect_max) in maxima {
            for (sigma, expect_max) in [0.1f32, 0.3, 0.5, 1.0].into_iter().zip(expect_max) {
                let m = OrenNayar::new(Spectrum::ONE, sigma, form);
                let mut best = (0.0f32, 0.0f32);
                let mut row = String::new();
                for (k, &ci) in cis.iter().enumerate() {
                    let a = albedo(&m, ci, 192, 96).x;
                    if a > best.0 {
                        best = (a, ci);
                    }
                    if [0, 20, 30, 40].contains(&k) {
                        row += &format!(" cos {ci:.3}: {a:.4}");
                    }
                }
                println!("albedo {form:?} sigma {sigma}: max {:.4} at cos {:.3};{row}", best.0, best.1);
                assert!((best.0 - expect_max).abs() < 1e-3 && best.1 < 0.01, "{form:?} {sigma}: {best:?}");
                if form == OrenNayarForm::Qualitative {
                    assert!((best.0 - (m.c1 + 0.5 * m.c2)).abs() < 1e-3);
                }
                // Normal incidence in closed form: A (qualitative), C1 + C4 (full).
                let a0 = albedo(&m, 1.0, 192, 96).x;
                let expect = match form {
                    OrenNayarForm::Qualitative => m.c1,
                    OrenNayarForm::Full => m.c1 + m.c4,
                };
                assert!((a0 - expect).abs() < 1e-5, "{a0} vs {expect}");
            }
        }
    }

    /// The reduced 1-D integrals (f64, 20000-point midpoint in θo) at θi.
    fn reduced(ci: f64) -> (f64, f64, f64) {
        use std::f64::consts::PI;
        let ti = ci.acos();
        let n = 20000;
        let h = 0.5 * PI / n as f64;
        let (mut kq, mut k2, mut k3) = (0.0, 0.0, 0.0);
        for j in 0..n {
            let to = (j as f64 + 0.5) * h;
            let (a, b) = (ti.max(to), ti.min(to));
            let w = to.cos() * to.sin() * h;
            kq += a.sin() * b.tan() * w;
            k2 += (2.0 * b / PI).powi(3) * b.tan() * w;
            k3 += (4.0 * a * b / (PI * PI)).powi(2) * ((a + b) / 2.0).tan() * w;
        }
        (2.0 / PI * kq, 2.0 / PI * k2, (2.0 * PI - 4.0) / PI * k3)
    }

    #[test]
    fn albedo_matches_reduced_integrals() {
        // 2-D quadrature of eval (f32) against ρ(A + B KQ) and
        // ρ(C1 + C2' K2 + C3' K3) + ρ² C4 (f64); tolerance 1e-3 covers the
        // midpoint error at the θo = θi kink with 192 × 96 cells. σ ≤ 0.5 keeps
        // the L1 clamp inactive.
        let rho = Spectrum::new(1.0, 0.5, 0.2, 0.0);
        for ci in [1.0f32, 0.9, 0.6, 0.3, 0.1, 0.02] {
            let (kq, k2, k3) = reduced(ci as f64);
            for sigma in [0.1f32, 0.3, 0.5] {
                for form in FORMS {
                    let m = OrenNayar::new(rho, sigma, form);
                    let a = albedo(&m, ci, 192, 96);
                    for c in 0..4 {
                        let r = rho[c] as f64;
                        let e = match form {
                            OrenNayarForm::Qualitative => r * (m.c1 as f64 + m.c2 as f64 * kq),
                            OrenNayarForm::Full => {
                                r * (m.c1 as f64 + m.c2 as f64 * k2 + m.c3 as f64 * k3) + r * r * m.c4 as f64
                            }
                        };
                        assert!((a[c] as f64 - e).abs() < 1e-3, "{form:?} s {sigma} cos {ci} ch {c}: {} vs {e}", a[c]);
                    }
                }
            }
        }
        // The constants used by albedo_estimate.
        let (kq, k2, k3) = reduced(0.6);
        assert!((kq - KQ_06 as f64).abs() < 1e-6 && (k2 - K2_06 as f64).abs() < 1e-6);
        assert!((k3 - K3_06 as f64).abs() < 1e-6);
    }

    #[test]
    fn albedo_estimate_is_albedo_at_06() {
        for form in FORMS {
            for sigma in [0.0f32, 0.3, 1.0, SIGMA_MAX] {
                let m = OrenNayar::new(Spectrum::new(1.0, 0.6, 0.3, 0.0), sigma, form);
                let a = albedo(&m, 0.6, 192, 96);
                let e = m.albedo_estimate();
                assert!((a - e).abs().max_element() < 1e-3, "{form:?} {sigma}: {a} vs {e}");
            }
        }
    }

    #[test]
    fn sigma_from_alpha_matches_beckmann_slopes() {
        use crate::microfacet::{Beckmann, Distribution};
        // E[p²] = ∫ D(m) cos θm (m.x/m.z)² dωm over the hemisphere (D cos θm is
        // the slope density) must equal sigma_from_alpha(α)² = α²/2. Midpoint
        // rule in (θm, φ), dωm = sin θm dθm dφ; 0.1 % tolerance covers it.
        for alpha in [0.1f32, 0.3, 0.5] {
            let d = Beckmann::new(alpha, alpha);
            let (nt, np) = (4000, 64);
            let mut e = 0.0f64;
            for i in 0..nt {
                let t = (i as f32 + 0.5) / nt as f32 * FRAC_PI_2;
                for k in 0..np {
                    let p = (k as f32 + 0.5) / np as f32 * 2.0 * PI;
                    let m = Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                    let slope = m.x / m.z;
                    e += (d.d(m) * m.z * slope * slope * t.sin()) as f64;
                }
            }
            e *= (FRAC_PI_2 / nt as f32 * 2.0 * PI / np as f32) as f64;
            let s = sigma_from_alpha(alpha) as f64;
            assert!((e.sqrt() - s).abs() < 1e-3 * s, "alpha {alpha}: rms slope {} vs {s}", e.sqrt());
        }
        assert_eq!(sigma_from_alpha(0.0), 0.0);
        assert_eq!(sigma_from_alpha(-1.0), 0.0);
        assert_eq!(sigma_from_alpha(f32::NAN), 0.0);
        assert_eq!(sigma_from_alpha(10.0), SIGMA_MAX);
        assert!((sigma_from_alpha(1.0) - 0.5f32.sqrt()).abs() < 1e-7);
    }

    #[test]
    fn pdf_integrates_to_one_and_sample_agrees() {
        let mut r = rng();
        for form in FORMS {
            let m = OrenNayar::new(Spectrum::new(0.8, 0.4, 0.2, 0.6), 0.6, form);
            let ctx = Context::default();
            let wi = dir(50.0, 30.0);
            // ∫ pdf dω by midpoint in (θ, φ).
            let (nt, np) = (400, 200);
            let mut total = 0.0f64;
            for i in 0..nt {
                let t = (i as f32 + 0.5) / nt as f32 * PI;
                for k in 0..np {
                    let p = (k as f32 + 0.5) / np as f32 * 2.0 * PI;
                    total += (m.pdf(&ctx, wi, dir(t.to_degrees(), p.to_degrees())) * t.sin()) as f64;
                }
            }
            total *= (PI / nt as f32 * 2.0 * PI / np as f32) as f64;
            assert!((total - 1.0).abs() < 1e-4, "{total}");
            for _ in 0..2000 {
                let s = m.sample(&ctx, wi, r.random(), Vec2::new(r.random(), r.random())).unwrap();
                assert_eq!(s.pdf, m.pdf(&ctx, wi, s.wo));
                let w = m.eval(&ctx, wi, s.wo) / m.pdf(&ctx, wi, s.wo);
                assert!((s.weight - w).abs().max_element() <= 1e-6 * w.max_element());
                assert_eq!((s.sampled_type, s.sampled_component, s.eta), (flags::DIFFUSE_REFLECTION, 0, 1.0));
            }
        }
    }

    #[test]
    fn sampling_histogram() {
        // Bins equal in μ = sin²θ and φ; expected counts from pdf() integrated
        // over each bin (4 × 4 sub-cells); chi-square with 63 dof, limit 120
        // (p ≈ 2e-5).
        let m = OrenNayar::new(Spectrum::splat(0.5), 0.7, OrenNayarForm::Full);
        let ctx = Context::default();
        let wi = dir(70.0, 0.0);
        let (nb, n) = (8usize, 64_000usize);
        let mut counts = vec![0f64; nb * nb];
        let mut r = rng();
        for _ in 0..n {
            let s = m.sample(&ctx, wi, r.random(), Vec2::new(r.random(), r.random())).unwrap();
            let mu = 1.0 - s.wo.z * s.wo.z;
            let phi = s.wo.y.atan2(s.wo.x).rem_euclid(2.0 * PI);
            let (i, k) =
                (((mu * nb as f32) as usize).min(nb - 1), ((phi / (2.0 * PI) * nb as f32) as usize).min(nb - 1));
            counts[i * nb + k] += 1.0;
        }
        let mut chi2 = 0.0;
        for i in 0..nb {
            for k in 0..nb {
                // dω = dμ dφ / (2 cos θ).
                let mut p = 0.0f64;
                for a in 0..4 {
                    for b in 0..4 {
                        let mu = (i as f32 + (a as f32 + 0.5) / 4.0) / nb as f32;
                        let phi = (k as f32 + (b as f32 + 0.5) / 4.0) / nb as f32 * 2.0 * PI;
                        let (st, ct) = (mu.sqrt(), (1.0 - mu).sqrt());
                        let wo = Vec3::new(st * phi.cos(), st * phi.sin(), ct);
                        p += (m.pdf(&ctx, wi, wo) / (2.0 * ct)) as f64;
                    }
                }
                let expect = p / 16.0 * (1.0 / nb as f64) * (2.0 * std::f64::consts::PI / nb as f64) * n as f64;
                chi2 += (counts[i * nb + k] - expect).powi(2) / expect;
            }
        }
        println!("sampling chi2 = {chi2:.1} (63 dof)");
        assert!(chi2 < 120.0, "{chi2}");
    }

    #[test]
    fn monte_carlo_albedo_matches_quadrature() {
        // Mean sample weight at cos θi = 0.6 over 200k seeded samples, within
        // 4 standard errors of the quadrature albedo.
        let m = OrenNayar::new(Spectrum::splat(0.9), 0.5, OrenNayarForm::Full);
        let ctx = Context::default();
        let wi = Vec3::new(0.8, 0.0, 0.6);
        let mut r = rng();
        let n = 200_000;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let w =
                m.sample(&ctx, wi, r.random(), Vec2::new(r.random(), r.random())).map_or(0.0, |s| s.weight.x) as f64;
            s1 += w;
            s2 += w * w;
        }
        let mean = s1 / n as f64;
        let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
        let q = albedo(&m, 0.6, 192, 96).x as f64;
        assert!((mean - q).abs() < 4.0 * se + 1e-4, "{mean} ± {se} vs {q}");
    }

    #[test]
    fn component_masking() {
        for form in FORMS {
            let m = OrenNayar::new(Spectrum::ONE, 0.4, form);
            assert_eq!(m.components(), [flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE]);
            assert_eq!(m.flags(), flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE);
            let (wi, wo) = (dir(40.0, 0.0), dir(20.0, 150.0));
            let c1 = Context::component(1);
            assert_eq!(m.eval(&c1, wi, wo), Spectrum::ZERO);
            assert_eq!(m.pdf(&c1, wi, wo), 0.0);
            assert!(m.sample(&c1, wi, 0.5, Vec2::splat(0.3)).is_none());
            let glossy = Context { type_mask: flags::GLOSSY_REFLECTION, ..Context::default() };
            assert_eq!(m.eval(&glossy, wi, wo), Spectrum::ZERO);
            assert_eq!(m.pdf(&glossy, wi, wo), 0.0);
            assert!(m.sample(&glossy, wi, 0.5, Vec2::splat(0.3)).is_none());
            let c0 = Context::component(0);
            assert!(m.eval(&c0, wi, wo).x > 0.0 && m.pdf(&c0, wi, wo) > 0.0);
            assert!(m.sample(&c0, wi, 0.5, Vec2::splat(0.3)).is_some());
        }
    }

    #[test]
    fn degenerate_inputs_are_finite() {
        let ctx = Context::default();
        let g = 1e-7f32;
        let gr = (1.0 - g * g).sqrt();
        let dirs = [
            Vec3::Z,
            Vec3::new(gr, 0.0, g),
            Vec3::new(0.0, -gr, g),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(-1.0, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -1.0),
            dir(60.0, 45.0),
            -dir(60.0, 45.0),
            Vec3::new(1e-20, 0.0, 1.0),
            Vec3::new(1e-30, 1e-30, 1e-38),
            Vec3::new(f32::NAN, 0.0, 1.0),
            Vec3::new(0.0, 0.0, f32::NAN),
            Vec3::new(0.0, f32::INFINITY, 1.0),
            Vec3::new(0.0, 0.0, f32::INFINITY),
        ];
        for form in FORMS {
            for sigma in [0.0f32, 1e-8, 0.3, 1.0, SIGMA_MAX, 100.0, f32::NAN, -1.0, f32::INFINITY] {
                for rho in [Spectrum::ZERO, Spectrum::ONE, Spectrum::splat(f32::NAN), Spectrum::splat(5.0)] {
                    let m = OrenNayar::new(rho, sigma, form);
                    assert!(m.sigma >= 0.0 && m.sigma <= SIGMA_MAX);
                    let e = m.albedo_estimate();
                    assert!(e.is_finite() && e.min_element() >= 0.0);
                    let label = format!("{form:?} σ={sigma} ρ={rho}");
                    testkit::assert_safe_everywhere(&m, &[ctx], &dirs, Expect { reflection_only: true }, &label);
                }
            }
        }
        // Specific limits with σ = 0.5, ρ = 1.
        for form in FORMS {
            let m = OrenNayar::new(Spectrum::ONE, 0.5, form);
            // wi = wo = n: the azimuth is undefined and unused.
            let n = m.eval(&ctx, Vec3::Z, Vec3::Z).x;
            let near = m.eval(&ctx, Vec3::new(1e-4, 0.0, 1.0).normalize(), Vec3::new(0.0, -1e-4, 1.0).normalize()).x;
            assert!((n - near).abs() < 1e-5, "{n} vs {near}");
            // Exactly grazing (cos = 0) and below the horizon are zero.
            assert_eq!(m.eval(&ctx, Vec3::X, Vec3::Z), Spectrum::ZERO);
            assert_eq!(m.eval(&ctx, Vec3::Z, Vec3::X), Spectrum::ZERO);
            assert_eq!(m.eval(&ctx, dir(60.0, 0.0), -dir(60.0, 0.0)), Spectrum::ZERO);
            // Mirrored azimuth (wo = wi reflected about n, φ = 180°) at grazing
            // 1e-7: eval ≤ ρ/π (A + B) for the qualitative form, finite for full.
            let wi = Vec3::new(gr, 0.0, g);
            let wo = Vec3::new(-gr, 0.0, g);
            let v = m.eval(&ctx, wi, wo).x;
            assert!(v.is_finite() && v >= 0.0 && v <= (m.c1 + m.c2 + m.c3 + 2.0 * m.c4) / PI * 2.0);
            // Same-azimuth grazing pair: qualitative gives ρ/π (A g + B s g / g) ≈ B/π.
            let v = m.eval(&ctx, wi, wi).x;
            if form == OrenNayarForm::Qualitative {
                assert!((v - m.c2 / PI).abs() < 1e-5, "{v}");
            }
            assert!(v.is_finite());
        }
    }
}
