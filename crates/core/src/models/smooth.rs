//! Ideal (smooth) mirror reflection and refraction: two delta models.
//!
//! Lecture slide "Sample BRDF – Lambert and mirror reflection": ideal mirror
//! reflection/transmission, the Fresnel term and Snell's law. In the local frame
//! (normal +z, wi and wo both point away from the surface):
//! - reflection: wo = (−wi.x, −wi.y, wi.z), weight = ρ_s · F(cos θi);
//! - refraction (Snell 1621, n₁ sin θ₁ = n₂ sin θ₂): wo = (−wi.x/η', −wi.y/η', ∓cos θt),
//!   cos²θt = 1 − (1 − cos²θi)/η'², weight = τ_s · (1 − F) [· 1/η'² in radiance mode],
//!   where η' = η when wi is outside (wi.z ≥ 0) and 1/η when inside;
//! - F: unpolarised Fresnel (Fresnel 1823), dielectric or conductor with complex IOR η + ik
//!   (Moeller, "Optics", 1988), from [`crate::fresnel`]. Total internal reflection: F = 1.
//!
//! Both follow Mitsuba 3's `conductor` and `dielectric` plugins (read in
//! src/bsdfs/conductor.cpp and src/bsdfs/dielectric.cpp, commit b45b0a93; no code copied):
//! - [`SmoothConductor`] (`conductor`): one component DELTA_REFLECTION|FRONT_SIDE; only wi.z > 0
//!   reflects; the sample has pdf 1, eta 1, weight ρ_s · F_conductor(cos θi) (conductor.cpp,
//!   `sample`: `active &= cos_theta_i > 0`, `bs.pdf = 1`, `bs.eta = 1`,
//!   `reflectance * fresnel_conductor(cos_theta_i, eta)`).
//! - [`SmoothDielectric`] (`dielectric`): two-sided; components [DELTA_REFLECTION|FRONT_SIDE|BACK_SIDE,
//!   DELTA_TRANSMISSION|FRONT_SIDE|BACK_SIDE|NON_SYMMETRIC] (dielectric.cpp constructor). With both
//!   lobes enabled, reflection is chosen when u1 ≤ F, the sample pdf is F or 1 − F and the weight
//!   ρ_s or τ_s (F/F, (1−F)/(1−F)); with one lobe enabled, pdf 1 and weight ρ_s F or τ_s (1 − F).
//!   The transmitted sample's eta is `eta_it` of Mitsuba's `fresnel()` (η entering, 1/η leaving),
//!   and in radiance mode its weight is multiplied by `eta_ti²` = 1/eta_it² (dielectric.cpp
//!   `sample`, the "solid angle compression" block).
//!
//! Deviations from Mitsuba, all on measure-zero or degenerate inputs: a sample whose wo lies in the
//! tangent plane (wi.z = 0 exactly, or the transmission-only context under total internal
//! reflection, where Mitsuba returns a zero-weight sample) is `None`; reflection is not chosen
//! when F = 0 even for u1 = 0 (Mitsuba's `u1 <= F` would pick a zero-probability lobe there).
//!
//! Parameters: conductor η, k ∈ [0, 1e4] per channel (default mirror η = 0, k = 1 gives F = 1),
//! ρ_s ∈ [0, 1e4]; dielectric η = int_ior/ext_ior clamped to [1e-3, 1e3] (NaN → 1; η = 1 is a pure
//! transmitter with F = 0), ρ_s, τ_s ∈ [0, 1e4]. NaN channels become 0. Values above 1 are kept as
//! Mitsuba keeps them (they create energy).
//!
//! Status (tests in this file):
//! - energy: with ρ_s = τ_s = 1, R + T = 1 for every wi: the largest |pdf_R w_R + pdf_T w_T − 1|
//!   (importance mode; radiance mode after multiplying w_T by η'²) and |w_R(R only) + w_T(T only) − 1|
//!   over 200 polar angles in (0°, 90°) on each side and η ∈ {1/1.5, 1, 1.33, 1.5, 2.4} is 1.19e-7
//!   (`dielectric_energy_is_conserved`, prints the figure). The conductor reflects
//!   ρ_s F ≤ ρ_s; its albedo at normal incidence is ((η−1)² + k²)/((η+1)² + k²).
//! - reciprocity: reflection yes (F depends on the shared cosine only). Transmission is reciprocal
//!   in importance mode (1 − F is the same both ways, `dielectric_transmission_reciprocity`) and in
//!   radiance mode obeys the generalised rule w(wi→wo) η'² = w(wo→wi) η''², hence NON_SYMMETRIC.
//! - sampling: deterministic directions; the lobe is chosen by u1 with probability exactly F
//!   (`dielectric_lobe_frequency_is_fresnel`); eval and pdf are 0 for every pair (delta lobes).

use crate::bsdf::{flags, Bsdf, Context, Sample, TransportMode};
use crate::frame::reflect_z;
use crate::fresnel;
use crate::models::coating::AlbedoEstimate;
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3};

/// Largest accepted spectral parameter (keeps every product finite in f32).
const MAX_PARAM: f32 = 1e4;

/// Clamp every channel to [0, hi]; NaN becomes 0.
#[inline]
fn clamp_spectrum(s: Spectrum, hi: f32) -> Spectrum {
    Spectrum::from_array(s.to_array().map(|v| if v.is_nan() { 0.0 } else { v.clamp(0.0, hi) }))
}

/// Smooth conductor (Mitsuba's `conductor`): a perfect mirror weighted by the
/// conductor Fresnel term and a specular reflectance.
#[derive(Clone, Copy, Debug)]
pub struct SmoothConductor {
    eta: Spectrum,
    k: Spectrum,
    specular: Spectrum,
}

impl SmoothConductor {
    /// The single component.
    pub const COMPONENTS: [u32; 1] = [flags::DELTA_REFLECTION | flags::FRONT_SIDE];

    /// `eta` + i`k`: the complex relative IOR (conductor over outside) per channel, each clamped to
    /// [0, 1e4]; `specular`: the specular reflectance scale, clamped to [0, 1e4]. NaN channels
    /// become 0. Mitsuba's `material = "none"` is `eta = 0, k = 1` (F = 1).
    pub fn new(eta: Spectrum, k: Spectrum, specular: Spectrum) -> Self {
        Self {
            eta: clamp_spectrum(eta, MAX_PARAM),
            k: clamp_spectrum(k, MAX_PARAM),
            specular: clamp_spectrum(specular, MAX_PARAM),
        }
    }

    pub fn components(&self) -> [u32; 1] {
        Self::COMPONENTS
    }

    /// Weight of the mirror reflection for an incident cosine: ρ_s F(cos θ), zero for cos θ ≤ 0
    /// (the back side does not reflect, as in Mitsuba) and for NaN.
    #[inline]
    pub fn reflectance(&self, cos_theta: f32) -> Spectrum {
        if cos_theta.is_nan() || cos_theta <= 0.0 {
            return Spectrum::ZERO;
        }
        self.specular * fresnel::conductor(cos_theta.min(1.0), self.eta, self.k)
    }
}

impl Bsdf for SmoothConductor {
    fn flags(&self) -> u32 {
        Self::COMPONENTS[0]
    }

    fn eval_pdf(&self, _ctx: &Context, _wi: Vec3, _wo: Vec3) -> (Spectrum, f32) {
        (Spectrum::ZERO, 0.0)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, _u1: f32, _u2: Vec2) -> Option<Sample> {
        if !ctx.is_enabled(flags::DELTA_REFLECTION, 0) || !wi.is_finite() || wi.z <= 0.0 {
            return None;
        }
        Some(Sample {
            wo: reflect_z(wi),
            pdf: 1.0,
            eta: 1.0,
            weight: self.reflectance(wi.z),
            sampled_type: flags::DELTA_REFLECTION,
            sampled_component: 0,
        })
    }
}

impl AlbedoEstimate for SmoothConductor {
    /// ρ_s F(0.6): the whole albedo of a mirror at the typical angle.
    fn albedo_estimate(&self) -> Spectrum {
        self.reflectance(0.6)
    }
    fn diffuse_fraction(&self) -> f32 {
        0.0
    }
    /// A mirror: a microfacet lobe of roughness 0, which a rough coat widens.
    fn glossy_lobe(&self) -> Option<crate::models::glossy_coat::GlossyLobe> {
        Some(crate::models::glossy_coat::GlossyLobe {
            ggx: true,
            alpha_u: 0.0,
            alpha_v: 0.0,
            fresnel: crate::models::torrance_sparrow::FresnelTerm::conductor(self.eta, self.k),
            specular: self.specular,
        })
    }
}

/// Smooth dielectric interface (Mitsuba's `dielectric`): Fresnel-weighted
/// mirror reflection plus Snell refraction, from either side.
#[derive(Clone, Copy, Debug)]
pub struct SmoothDielectric {
    eta: f32,
    specular_reflectance: Spectrum,
    specular_transmittance: Spectrum,
}

impl SmoothDielectric {
    /// Reflection (component 0) and transmission (component 1).
    pub const COMPONENTS: [u32; 2] = [
        flags::DELTA_REFLECTION | flags::FRONT_SIDE | flags::BACK_SIDE,
        flags::DELTA_TRANSMISSION | flags::FRONT_SIDE | flags::BACK_SIDE | flags::NON_SYMMETRIC,
    ];

    /// `eta` = int_ior / ext_ior, clamped to [1e-3, 1e3] (NaN → 1; 1 is index-matched: pure
    /// transmission); `specular_reflectance` and `specular_transmittance` scale the two lobes,
    /// clamped to [0, 1e4] per channel (NaN → 0).
    pub fn new(eta: f32, specular_reflectance: Spectrum, specular_transmittance: Spectrum) -> Self {
        Self {
            eta: if eta.is_nan() { 1.0 } else { eta.clamp(1e-3, 1e3) },
            specular_reflectance: clamp_spectrum(specular_reflectance, MAX_PARAM),
            specular_transmittance: clamp_spectrum(specular_transmittance, MAX_PARAM),
        }
    }

    pub fn components(&self) -> [u32; 2] {
        Self::COMPONENTS
    }

    /// The relative IOR int/ext after clamping.
    pub fn eta(&self) -> f32 {
        self.eta
    }

    /// Fresnel reflectance F at a signed incident cosine (negative: from inside).
    #[inline]
    fn fresnel(&self, cos_theta: f32) -> f32 {
        fresnel::dielectric(cos_theta.clamp(-1.0, 1.0), self.eta).0
    }

    /// Weight of the delta reflection alone: ρ_s F(cos θ) (signed cosine: negative means the
    /// light arrives from inside; total internal reflection gives ρ_s). Zero for NaN.
    #[inline]
    pub fn reflectance(&self, cos_theta: f32) -> Spectrum {
        if cos_theta.is_nan() {
            return Spectrum::ZERO;
        }
        self.specular_reflectance * self.fresnel(cos_theta)
    }

    /// Weight of the delta transmission alone in importance mode (flux transmittance):
    /// τ_s (1 − F(cos θ)), signed cosine as in [`Self::reflectance`]. Radiance mode additionally
    /// multiplies by 1/η'² (η' = η entering, 1/η leaving), as [`Bsdf::sample`] does.
    #[inline]
    pub fn transmittance(&self, cos_theta: f32) -> Spectrum {
        if cos_theta.is_nan() {
            return Spectrum::ZERO;
        }
        self.specular_transmittance * (1.0 - self.fresnel(cos_theta))
    }
}

impl Bsdf for SmoothDielectric {
    fn flags(&self) -> u32 {
        Self::COMPONENTS[0] | Self::COMPONENTS[1]
    }

    fn eval_pdf(&self, _ctx: &Context, _wi: Vec3, _wo: Vec3) -> (Spectrum, f32) {
        (Spectrum::ZERO, 0.0)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, _u2: Vec2) -> Option<Sample> {
        let has_r = ctx.is_enabled(flags::DELTA_REFLECTION, 0);
        let has_t = ctx.is_enabled(flags::DELTA_TRANSMISSION, 1);
        if !(has_r || has_t) || !wi.is_finite() {
            return None;
        }
        // eta_it: IOR ratio along the ray (wo's side over wi's side); eta_ti = 1 / eta_it.
        let (f, cos_t, eta_it, eta_ti) = fresnel::dielectric(wi.z.clamp(-1.0, 1.0), self.eta);
        let (reflect, pdf, lobe) = if has_r && has_t {
            // Mitsuba's `sample1 <= r_i`, except that a zero-probability reflection is never chosen.
            if u1 <= f && f > 0.0 {
                (true, f, 1.0)
            } else {
                (false, 1.0 - f, 1.0)
            }
        } else if has_r {
            (true, 1.0, f)
        } else {
            (false, 1.0, 1.0 - f)
        };
        let sample = if reflect {
            Sample {
                wo: reflect_z(wi),
                pdf,
                eta: 1.0,
                weight: self.specular_reflectance * lobe,
                sampled_type: flags::DELTA_REFLECTION,
                sampled_component: 0,
            }
        } else {
            // Snell: the tangential components scale by eta_ti; cos_t carries wo's side.
            let factor = if ctx.mode == TransportMode::Radiance { eta_ti * eta_ti } else { 1.0 };
            Sample {
                wo: Vec3::new(-eta_ti * wi.x, -eta_ti * wi.y, cos_t),
                pdf,
                eta: eta_it,
                weight: self.specular_transmittance * (lobe * factor),
                sampled_type: flags::DELTA_TRANSMISSION,
                sampled_component: 1,
            }
        };
        // wo in the tangent plane: wi.z = 0, or transmission-only under total internal reflection.
        (sample.wo.z != 0.0 && sample.pdf > 0.0).then_some(sample)
    }
}

impl AlbedoEstimate for SmoothDielectric {
    /// ρ_s F(0.6), the reflected part only (the transmitted part leaves the upper hemisphere).
    fn albedo_estimate(&self) -> Spectrum {
        self.reflectance(0.6)
    }
    fn diffuse_fraction(&self) -> f32 {
        0.0
    }
}

// The material descriptions (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{field, Fields, Host, ModelDoc, ParamError, Parser, Query, SpecParam};
use crate::models::{Leaf, Model};

/// `smoothconductor` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SmoothConductorDesc {
    eta: SpecParam,
    k: SpecParam,
    specular: SpecParam,
}

impl Declared for SmoothConductorDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "smoothconductor",
        summary: "Ideal mirror reflection with conductor Fresnel: one delta lobe (equals Mitsuba's `conductor`); usable as a base.",
        fields: &[
            field(Host::Conductor, "eta", "spectrum", "0", "conductor IOR, real part (≥ 0)"),
            field(Host::Conductor, "k", "spectrum", "1", "conductor IOR, imaginary part (≥ 0); eta 0, k 1 is a perfect mirror"),
            field(Host::Conductor, "material", "string", "\"none\"", "named conductor (the Mitsuba plugin resolves every Mitsuba name; the C ABI knows \"none\")"),
            field(Host::Texture, "specular_reflectance", "spectrum", "1", "scale factor on the reflection"),
        ],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        let (eta, k) = p.conductor(f)?;
        Ok(Self { eta, k, specular: p.spectrum(f, "specular_reflectance")? }.into())
    }
}

impl LeafModel for SmoothConductorDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        Leaf::SmoothConductor(SmoothConductor::new(self.eta.get(q), self.k.get(q), self.specular.get(q)))
    }
    fn components(&self) -> Vec<u32> {
        SmoothConductor::COMPONENTS.to_vec()
    }
    fn heap_bytes(&self) -> usize {
        self.eta.heap_bytes() + self.k.heap_bytes() + self.specular.heap_bytes()
    }
}

/// `smoothdielectric` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct SmoothDielectricDesc {
    eta: f32,
    reflectance: SpecParam,
    transmittance: SpecParam,
}

impl Declared for SmoothDielectricDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "smoothdielectric",
        summary: "Ideal reflection and Snell refraction with dielectric Fresnel: two delta lobes (equals Mitsuba's `dielectric`). Under a coating only its reflection is seen.",
        fields: &[
            field(Host::Ior, "int_ior", "float or name", "\"bk7\"", "interior IOR"),
            field(Host::Ior, "ext_ior", "float or name", "\"air\"", "exterior IOR"),
            field(Host::Texture, "specular_reflectance", "spectrum", "1", "scale factor on the reflection"),
            field(Host::Texture, "specular_transmittance", "spectrum", "1", "scale factor on the transmission"),
        ],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        Ok(Self {
            eta: f.ior("int_ior")? / f.ior("ext_ior")?,
            reflectance: p.spectrum(f, "specular_reflectance")?,
            transmittance: p.spectrum(f, "specular_transmittance")?,
        }
        .into())
    }
}

impl LeafModel for SmoothDielectricDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        Leaf::SmoothDielectric(SmoothDielectric::new(self.eta, self.reflectance.get(q), self.transmittance.get(q)))
    }
    fn components(&self) -> Vec<u32> {
        SmoothDielectric::COMPONENTS.to_vec()
    }
    fn heap_bytes(&self) -> usize {
        self.reflectance.heap_bytes() + self.transmittance.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn dir(theta_deg: f32, phi_deg: f32, inside: bool) -> Vec3 {
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        let z = t.cos();
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), if inside { -z } else { z })
    }

    fn importance() -> Context {
        Context { mode: TransportMode::Importance, ..Context::default() }
    }

    fn mask(type_mask: u32) -> Context {
        Context { type_mask, ..Context::default() }
    }

    fn close(a: f32, b: f32, tol: f32) -> bool {
        (a - b).abs() <= tol
    }

    // ---------------------------------------------------------------- conductor

    #[test]
    fn conductor_normal_incidence_closed_form() {
        // At normal incidence the conductor Fresnel term is |(n - 1 + ik)/(n + 1 + ik)|²
        // = ((n-1)² + k²)/((n+1)² + k²):
        //   n = 1.5, k = 0: 0.25/6.25 = 0.04;  n = 0.2, k = 3: (0.64 + 9)/(1.44 + 9) = 0.9233716;
        //   n = 0 (Mitsuba's "none"), k = 1: 1/1 = 1.
        let m =
            SmoothConductor::new(Spectrum::new(1.5, 0.2, 0.0, 1.5), Spectrum::new(0.0, 3.0, 1.0, 0.0), Spectrum::ONE);
        let r = m.reflectance(1.0);
        assert!(close(r.x, 0.04, 1e-6), "{r}");
        assert!(close(r.y, 9.64 / 10.44, 1e-6), "{r}");
        assert!(close(r.z, 1.0, 1e-6), "{r}");
        assert!(close(r.w, 0.04, 1e-6), "{r}");
    }

    #[test]
    fn conductor_k0_matches_dielectric_at_45_degrees() {
        // η = 1.5 at 45°: sin θt = 0.7071068/1.5 = 0.4714045, cos θt = 0.8819171.
        // a_s = (cos θi − η cos θt)/(cos θi + η cos θt) = (0.7071068 − 1.3228757)/(2.0299825) = −0.3033370
        // a_p = (cos θt − η cos θi)/(cos θt + η cos θi) = (0.8819171 − 1.0606602)/(1.9425773) = −0.0920134
        // (at 45° r_p = r_s², a classic identity: 0.303337² = 0.092013). F = (0.0920134 + 0.0084665)/2 = 0.0502399.
        let m = SmoothConductor::new(Spectrum::splat(1.5), Spectrum::ZERO, Spectrum::ONE);
        let c = std::f32::consts::FRAC_1_SQRT_2;
        assert!(close(m.reflectance(c).x, 0.0502399, 2e-6), "{}", m.reflectance(c));
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, Spectrum::ONE);
        assert!(close(d.reflectance(c).x, 0.0502399, 2e-6), "{}", d.reflectance(c));
    }

    #[test]
    fn conductor_sample_is_mirror_with_unit_pdf() {
        let specular = Spectrum::new(0.9, 0.5, 0.25, 1.0);
        let m = SmoothConductor::new(Spectrum::new(0.2, 1.1, 1.2, 0.2), Spectrum::new(3.9, 2.4, 2.2, 3.9), specular);
        let ctx = Context::default();
        for theta in [0.0f32, 10.0, 45.0, 70.0, 89.9] {
            let wi = dir(theta, 37.0, false);
            let s = m.sample(&ctx, wi, 0.3, Vec2::new(0.1, 0.9)).unwrap();
            assert_eq!(s.wo, Vec3::new(-wi.x, -wi.y, wi.z));
            assert_eq!((s.pdf, s.eta, s.sampled_type, s.sampled_component), (1.0, 1.0, flags::DELTA_REFLECTION, 0));
            let f = fresnel::conductor(wi.z, m.eta, m.k);
            assert!((s.weight - specular * f).abs().max_element() < 1e-7);
            // Fresnel of a conductor is at most 1 and rises towards grazing.
            assert!(s.weight.cmple(specular + 1e-6).all());
            // Delta lobe: no value and no density for any pair, the mirror pair included.
            assert_eq!(m.eval(&ctx, wi, s.wo), Spectrum::ZERO);
            assert_eq!(m.pdf(&ctx, wi, s.wo), 0.0);
        }
        // Mirror preset: weight = specular at every angle.
        let mirror = SmoothConductor::new(Spectrum::ZERO, Spectrum::ONE, specular);
        for c in [1e-7f32, 0.3, 1.0] {
            assert!((mirror.reflectance(c) - specular).abs().max_element() < 1e-6);
        }
        assert_eq!(m.flags(), flags::DELTA_REFLECTION | flags::FRONT_SIDE);
        assert_eq!(m.components(), [m.flags()]);
    }

    #[test]
    fn conductor_masking_and_back_side() {
        let m = SmoothConductor::new(Spectrum::splat(0.2), Spectrum::splat(3.0), Spectrum::ONE);
        let wi = dir(30.0, 0.0, false);
        let u2 = Vec2::splat(0.5);
        assert!(m.sample(&Context::component(0), wi, 0.5, u2).is_some());
        assert!(m.sample(&Context::component(1), wi, 0.5, u2).is_none());
        assert!(m.sample(&mask(flags::DELTA_REFLECTION), wi, 0.5, u2).is_some());
        assert!(m.sample(&mask(flags::GLOSSY_REFLECTION | flags::DELTA_TRANSMISSION), wi, 0.5, u2).is_none());
        // Front side only, as Mitsuba (`active &= cos_theta_i > 0`).
        assert!(m.sample(&Context::default(), dir(30.0, 0.0, true), 0.5, u2).is_none());
        assert!(m.sample(&Context::default(), Vec3::X, 0.5, u2).is_none());
        assert_eq!(m.reflectance(-0.5), Spectrum::ZERO);
    }

    #[test]
    fn conductor_albedo_estimate() {
        let m = SmoothConductor::new(Spectrum::splat(1.5), Spectrum::ZERO, Spectrum::splat(0.5));
        // 0.5 · F_dielectric(0.6, 1.5)
        let (f, ..) = fresnel::dielectric(0.6, 1.5);
        assert!(close(m.albedo_estimate().x, 0.5 * f, 1e-7));
        assert_eq!(m.diffuse_fraction(), 0.0);
    }

    // ---------------------------------------------------------------- dielectric

    #[test]
    fn dielectric_fresnel_hand_values() {
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, Spectrum::ONE);
        // Normal incidence ((η−1)/(η+1))² = (0.5/2.5)² = 0.04, from either side.
        assert!(close(d.reflectance(1.0).x, 0.04, 1e-6));
        assert!(close(d.reflectance(-1.0).x, 0.04, 1e-6));
        // η = 2.4 (diamond): (1.4/3.4)² = 0.1695502.
        let diamond = SmoothDielectric::new(2.4, Spectrum::ONE, Spectrum::ONE);
        assert!(close(diamond.reflectance(1.0).x, 0.1695502, 1e-6));
        // Brewster angle tan θB = η: cos θB = 1/√(1+η²) = 0.5547002; there θi + θt = 90°, so
        // r_p = 0 and a_s = (cos θi − η sin θi)/(cos θi + η sin θi) = (1 − η²)/(1 + η²) = −0.3846154,
        // F = a_s²/2 = 0.0739645. F is the minimum of r_p there, so F(θB ± 5°) depends on r_s too;
        // check that r_p = 2F − r_s vanishes: compare F at θB with a_s²/2.
        let cos_b = 1.0 / (1.0f32 + 1.5 * 1.5).sqrt();
        assert!(close(d.reflectance(cos_b).x, 0.0739645, 1e-6), "{}", d.reflectance(cos_b).x);
        // Light from inside at the Brewster angle of the inverse interface, tan θ = 1/η:
        // cos = η/√(1+η²) = 0.8320503, a_s = (η² − 1)/(η² + 1) → the same F.
        let cos_b_in = -1.5 / (1.0f32 + 1.5 * 1.5).sqrt();
        assert!(close(d.reflectance(cos_b_in).x, 0.0739645, 1e-6), "{}", d.reflectance(cos_b_in).x);
        // Critical angle from inside glass: sin θc = 1/1.5, cos θc = √(1 − 4/9) = 0.7453560.
        // Just above θc (cos smaller) total internal reflection F = 1; just below F < 1.
        let cos_c = (1.0f32 - 1.0 / 2.25).sqrt();
        assert_eq!(d.reflectance(-(cos_c - 1e-3)).x, 1.0);
        assert!(d.reflectance(-(cos_c + 1e-3)).x < 1.0);
        // Same with η = 1/1.5 (an air bubble in glass) and light from outside.
        let bubble = SmoothDielectric::new(1.0 / 1.5, Spectrum::ONE, Spectrum::ONE);
        assert_eq!(bubble.reflectance(cos_c - 1e-3).x, 1.0);
        assert!(bubble.reflectance(cos_c + 1e-3).x < 1.0);
        assert!(close(bubble.reflectance(1.0).x, 0.04, 1e-6));
        // Grazing incidence from outside: F → 1 (exactly 1 at cos = 0, Mitsuba's special case).
        assert_eq!(d.reflectance(0.0).x, 1.0);
        assert!(d.reflectance(1e-4).x > 0.999);
    }

    #[test]
    fn dielectric_snell_law_both_sides() {
        let ctx = Context::default();
        for eta in [1.0f32 / 1.5, 1.33, 1.5, 2.4] {
            let d = SmoothDielectric::new(eta, Spectrum::ONE, Spectrum::ONE);
            for inside in [false, true] {
                for theta in [0.0f32, 15.0, 30.0, 40.0, 60.0, 80.0] {
                    let wi = dir(theta, 123.0, inside);
                    let Some(s) = d.sample(&mask(flags::DELTA_TRANSMISSION), wi, 0.5, Vec2::ZERO) else {
                        // Only total internal reflection may refuse: sin θi > n2/n1.
                        let (n1, n2) = if inside { (eta, 1.0) } else { (1.0, eta) };
                        assert!(n1 * (theta.to_radians().sin()) > n2 * 0.999, "{eta} {inside} {theta}");
                        continue;
                    };
                    // Transmitted to the other side, unit length, azimuth turned by 180°.
                    assert!(s.wo.z * wi.z < 0.0 || theta == 0.0 && s.wo.z * wi.z <= 0.0);
                    assert!(close(s.wo.length(), 1.0, 1e-6));
                    let (n1, n2) = if inside { (eta, 1.0) } else { (1.0, eta) };
                    let sin_i = wi.truncate().length();
                    let sin_t = s.wo.truncate().length();
                    assert!(close(n1 * sin_i, n2 * sin_t, 2e-6), "{eta} {inside} {theta}: {sin_i} {sin_t}");
                    assert!(s.wo.x * wi.x <= 0.0 && s.wo.y * wi.y <= 0.0);
                    // Mitsuba: eta = n2/n1 (eta entering, 1/eta leaving).
                    assert!(close(s.eta, n2 / n1, 1e-6));
                    assert_eq!((s.sampled_type, s.sampled_component), (flags::DELTA_TRANSMISSION, 1));
                    // Agrees with the frame helper.
                    let t = crate::frame::refract(wi, Vec3::Z, eta).unwrap();
                    assert!((t - s.wo).length() < 1e-5);
                    assert_eq!(d.eval(&ctx, wi, s.wo), Spectrum::ZERO);
                    assert_eq!(d.pdf(&ctx, wi, s.wo), 0.0);
                }
            }
        }
    }

    /// pdf and weight of the reflection and the transmission sample for one wi.
    fn both_lobes(d: &SmoothDielectric, ctx: &Context, wi: Vec3) -> (Sample, Option<Sample>) {
        let r = d.sample(ctx, wi, 0.0, Vec2::ZERO);
        let t = d.sample(ctx, wi, 0.999_999_9, Vec2::ZERO);
        match (r, t) {
            (Some(r), Some(t)) if r.sampled_component == 0 && t.sampled_component == 1 => (r, Some(t)),
            (Some(r), Some(t)) if r.sampled_component == 0 && t.sampled_component == 0 => (r, None),
            (Some(t), _) if t.sampled_component == 1 => (t, None), // F = 0: never reflects
            other => panic!("unexpected {other:?} for {wi}"),
        }
    }

    #[test]
    fn dielectric_energy_is_conserved() {
        let mut worst: f32 = 0.0;
        for eta in [1.0f32 / 1.5, 1.0, 1.33, 1.5, 2.4] {
            let d = SmoothDielectric::new(eta, Spectrum::ONE, Spectrum::ONE);
            for i in 0..200 {
                for inside in [false, true] {
                    let theta = 89.99 * (i as f32 + 0.5) / 200.0;
                    let wi = dir(theta, 17.0 * i as f32, inside);
                    for mode in [TransportMode::Importance, TransportMode::Radiance] {
                        let ctx = Context { mode, ..Context::default() };
                        // Both lobes enabled: Σ pdf · weight (· η'² undoing the radiance factor) = 1.
                        let (a, b) = both_lobes(&d, &ctx, wi);
                        let mut total = 0.0;
                        for s in [Some(a), b].into_iter().flatten() {
                            let undo = if s.sampled_component == 1 && mode == TransportMode::Radiance {
                                s.eta * s.eta
                            } else {
                                1.0
                            };
                            assert_eq!(s.weight, Spectrum::splat(s.weight.x));
                            total += s.pdf * s.weight.x * undo;
                        }
                        if let Some(b) = b {
                            assert!(close(a.pdf + b.pdf, 1.0, 1e-6));
                        }
                        worst = worst.max((total - 1.0).abs());
                        // One lobe at a time: w_R + w_T = 1.
                        let r = d.sample(&Context { mode, ..mask(flags::DELTA_REFLECTION) }, wi, 0.5, Vec2::ZERO);
                        let t = d.sample(&Context { mode, ..mask(flags::DELTA_TRANSMISSION) }, wi, 0.5, Vec2::ZERO);
                        let wr = r.map_or(0.0, |s| s.weight.x);
                        let wt = t.map_or(0.0, |s| {
                            s.weight.x * if mode == TransportMode::Radiance { s.eta * s.eta } else { 1.0 }
                        });
                        worst = worst.max((wr + wt - 1.0).abs());
                        // Radiance weight of transmission carries exactly 1/η'².
                        if let (Some(ti), Some(tr)) = (
                            d.sample(
                                &Context { mode: TransportMode::Importance, ..mask(flags::DELTA_TRANSMISSION) },
                                wi,
                                0.5,
                                Vec2::ZERO,
                            ),
                            d.sample(&mask(flags::DELTA_TRANSMISSION), wi, 0.5, Vec2::ZERO),
                        ) {
                            assert!(close(tr.weight.x * tr.eta * tr.eta, ti.weight.x, 1e-6 * ti.weight.x.max(1.0)));
                        }
                    }
                }
            }
        }
        println!("dielectric_energy_is_conserved: max |R + T - 1| = {worst:e}");
        assert!(worst < 1e-6, "{worst}");
    }

    #[test]
    fn dielectric_lobe_frequency_is_fresnel() {
        // A stratified u1 grid picks reflection for a fraction F of the strata (within 1/N).
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, Spectrum::ONE);
        let n = 10_000;
        for (theta, inside) in [(0.0f32, false), (60.0, false), (85.0, false), (30.0, true), (41.0, true)] {
            let wi = dir(theta, 0.0, inside);
            let f = d.reflectance(wi.z).x;
            let mut hits = 0;
            for i in 0..n {
                let s = d.sample(&Context::default(), wi, (i as f32 + 0.5) / n as f32, Vec2::ZERO).unwrap();
                hits += (s.sampled_component == 0) as u32;
                assert!(close(s.pdf, if s.sampled_component == 0 { f } else { 1.0 - f }, 1e-7));
                // Weight F/F = 1 for reflection, (1 − F)/(1 − F) · 1/η² (radiance, entering) for transmission.
                let expect = if s.sampled_component == 0 { 1.0 } else { 1.0 / (s.eta * s.eta) };
                assert!((s.weight - Spectrum::splat(expect)).abs().max_element() < 1e-6, "{}", s.weight);
            }
            let freq = hits as f32 / n as f32;
            assert!(close(freq, f, 1.5 / n as f32), "{theta} {inside}: {freq} vs {f}");
        }
    }

    #[test]
    fn dielectric_inside_and_radiance_factor() {
        // From inside glass at 20°: the sample leaves into air (wo.z > 0), eta = 1/1.5, and the
        // radiance weight gains 1/eta'² = 2.25 (radiance increases leaving the dense medium).
        let tau = Spectrum::new(0.9, 0.8, 0.7, 0.6);
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, tau);
        let wi = dir(20.0, 45.0, true);
        let f = d.reflectance(wi.z).x;
        let s = d.sample(&Context::default(), wi, 0.999, Vec2::ZERO).unwrap();
        assert!(s.wo.z > 0.0);
        assert!(close(s.eta, 1.0 / 1.5, 1e-7));
        assert!(close(s.pdf, 1.0 - f, 1e-7));
        assert!((s.weight - tau * 2.25).abs().max_element() < 1e-6, "{}", s.weight);
        let si = d.sample(&importance(), wi, 0.999, Vec2::ZERO).unwrap();
        assert!((si.weight - tau).abs().max_element() < 1e-7);
        // Entering from outside the factor is 1/1.5² = 0.4444.
        let s = d.sample(&Context::default(), dir(20.0, 45.0, false), 0.999, Vec2::ZERO).unwrap();
        assert!(s.wo.z < 0.0 && close(s.eta, 1.5, 1e-7));
        assert!((s.weight - tau / 2.25).abs().max_element() < 1e-6, "{}", s.weight);
        // Reflection from inside stays inside.
        let r = d.sample(&Context::default(), wi, 0.0, Vec2::ZERO).unwrap();
        assert_eq!(r.wo, Vec3::new(-wi.x, -wi.y, wi.z));
        assert_eq!((r.eta, r.sampled_component), (1.0, 0));
    }

    #[test]
    fn dielectric_transmission_reciprocity() {
        // Importance-mode transmission weights agree both ways; radiance-mode ones differ by η².
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, Spectrum::ONE);
        let only_t = mask(flags::DELTA_TRANSMISSION);
        for theta in [5.0f32, 30.0, 60.0, 85.0] {
            let wi = dir(theta, 10.0, false);
            let a = d.sample(&Context { mode: TransportMode::Importance, ..only_t }, wi, 0.5, Vec2::ZERO).unwrap();
            let b = d.sample(&Context { mode: TransportMode::Importance, ..only_t }, a.wo, 0.5, Vec2::ZERO).unwrap();
            assert!((b.wo - wi).length() < 1e-5);
            assert!(close(a.weight.x, b.weight.x, 1e-5), "{theta}: {} {}", a.weight.x, b.weight.x);
            let ar = d.sample(&only_t, wi, 0.5, Vec2::ZERO).unwrap();
            let br = d.sample(&only_t, a.wo, 0.5, Vec2::ZERO).unwrap();
            assert!(close(ar.weight.x * 2.25 * 2.25, br.weight.x, 1e-4), "{} {}", ar.weight.x, br.weight.x);
        }
    }

    #[test]
    fn dielectric_total_internal_reflection() {
        let rho = Spectrum::new(0.5, 0.6, 0.7, 0.8);
        let d = SmoothDielectric::new(1.5, rho, Spectrum::ONE);
        // From inside at 60°: sin = 0.866 > 1/1.5.
        let wi = dir(60.0, 200.0, true);
        for u1 in [0.0f32, 0.3, 0.999_999_9, 1.0] {
            let s = d.sample(&Context::default(), wi, u1, Vec2::ZERO).unwrap();
            assert_eq!((s.sampled_component, s.pdf, s.eta), (0, 1.0, 1.0));
            assert_eq!(s.weight, rho);
            assert_eq!(s.wo, Vec3::new(-wi.x, -wi.y, wi.z));
        }
        assert!(d.sample(&mask(flags::DELTA_TRANSMISSION), wi, 0.5, Vec2::ZERO).is_none());
        let r = d.sample(&mask(flags::DELTA_REFLECTION), wi, 0.5, Vec2::ZERO).unwrap();
        assert_eq!((r.pdf, r.weight), (1.0, rho));
        assert_eq!(d.transmittance(wi.z), Spectrum::ZERO);
    }

    #[test]
    fn dielectric_masking() {
        let rho = Spectrum::new(0.9, 0.7, 0.5, 1.0);
        let tau = Spectrum::new(0.2, 0.4, 0.6, 1.0);
        let d = SmoothDielectric::new(1.5, rho, tau);
        let wi = dir(50.0, 30.0, false);
        let f = d.reflectance(wi.z).x / rho.x;
        let contexts_r = [mask(flags::DELTA_REFLECTION), Context::component(0)];
        let contexts_t = [mask(flags::DELTA_TRANSMISSION), Context::component(1)];
        for u1 in [0.0f32, 0.01, 0.5, 0.999] {
            for ctx in contexts_r {
                let s = d.sample(&ctx, wi, u1, Vec2::ZERO).unwrap();
                assert_eq!((s.sampled_component, s.pdf), (0, 1.0));
                assert!((s.weight - rho * f).abs().max_element() < 1e-7);
                assert!((s.weight - d.reflectance(wi.z)).abs().max_element() < 1e-7);
            }
            for ctx in contexts_t {
                let ctx = Context { mode: TransportMode::Importance, ..ctx };
                let s = d.sample(&ctx, wi, u1, Vec2::ZERO).unwrap();
                assert_eq!((s.sampled_component, s.pdf), (1, 1.0));
                assert!((s.weight - tau * (1.0 - f)).abs().max_element() < 1e-7);
                assert!((s.weight - d.transmittance(wi.z)).abs().max_element() < 1e-7);
            }
            for ctx in [mask(flags::GLOSSY_REFLECTION | flags::DIFFUSE_TRANSMISSION), Context::component(2)] {
                assert!(d.sample(&ctx, wi, u1, Vec2::ZERO).is_none());
            }
        }
        assert_eq!(d.flags(), d.components()[0] | d.components()[1]);
        assert_eq!(d.albedo_estimate(), d.reflectance(0.6));
        assert_eq!(d.diffuse_fraction(), 0.0);
        // ρ_s F(0.6) for η = 1.5: cos θt = √(1 − 0.64/2.25) = 0.8459051,
        // a_s = (0.6 − 1.2688577)/(1.8688577) = −0.3578966, a_p = (0.8459051 − 0.9)/(1.7459051) = −0.0309838,
        // F = (0.1280899 + 0.0009600)/2 = 0.0645250.
        assert!(close(d.albedo_estimate().x, 0.9 * 0.0645250, 1e-6), "{}", d.albedo_estimate());
    }

    #[test]
    fn dielectric_index_matched_is_pure_transmission() {
        let d = SmoothDielectric::new(1.0, Spectrum::ONE, Spectrum::ONE);
        for inside in [false, true] {
            for theta in [0.0f32, 45.0, 89.99] {
                let wi = dir(theta, 77.0, inside);
                for u1 in [0.0f32, 0.5, 0.999_999_9] {
                    let s = d.sample(&Context::default(), wi, u1, Vec2::ZERO).unwrap();
                    assert_eq!((s.sampled_component, s.pdf, s.eta, s.weight), (1, 1.0, 1.0, Spectrum::ONE));
                    assert!((s.wo + wi).length() < 1e-6, "{} {}", s.wo, wi);
                }
                assert!(
                    d.sample(&mask(flags::DELTA_REFLECTION), wi, 0.5, Vec2::ZERO).unwrap().weight == Spectrum::ZERO
                );
            }
        }
        assert_eq!(d.reflectance(0.3), Spectrum::ZERO);
        assert_eq!(d.albedo_estimate(), Spectrum::ZERO);
    }

    fn check(s: &Sample, wi: Vec3) {
        assert!(s.wo.is_finite() && s.weight.is_finite() && s.pdf.is_finite() && s.eta.is_finite(), "{s:?} {wi}");
        assert!(s.weight.cmpge(Spectrum::ZERO).all() && s.pdf > 0.0 && s.pdf <= 1.0 && s.eta > 0.0, "{s:?}");
        assert!(s.wo.z != 0.0);
        if s.sampled_component == 0 {
            assert!(s.wo.z * wi.z > 0.0);
        } else {
            assert!(s.wo.z * wi.z < 0.0 || wi.z == 0.0);
        }
    }

    #[test]
    fn degenerate_inputs_are_finite() {
        let mut rng = rand_pcg::Pcg32::seed_from_u64(7);
        let mut dirs: Vec<Vec3> = vec![
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            -Vec3::Y,
            Vec3::new(1.0, 0.0, 1e-7).normalize(),
            Vec3::new(0.0, 1.0, -1e-7).normalize(),
            Vec3::new(0.6, 0.0, 0.0),
            Vec3::new(0.0, 0.0, -0.0),
            Vec3::new(1.0005, 0.0, 0.0),
            Vec3::new(0.0, 0.0, 1.001),
            Vec3::new(f32::NAN, 0.0, 1.0),
            Vec3::new(0.0, f32::INFINITY, 0.5),
            Vec3::new(0.0, 0.0, f32::NAN),
        ];
        for _ in 0..200 {
            let v = Vec3::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            if v.length_squared() > 1e-6 {
                dirs.push(v.normalize());
            }
        }
        let spectra = [Spectrum::ZERO, Spectrum::ONE, Spectrum::splat(f32::NAN), Spectrum::splat(f32::INFINITY)];
        let conductors = [
            SmoothConductor::new(Spectrum::ZERO, Spectrum::ZERO, Spectrum::ONE),
            SmoothConductor::new(Spectrum::ONE, Spectrum::ZERO, Spectrum::ONE),
            SmoothConductor::new(Spectrum::splat(1e30), Spectrum::splat(1e30), spectra[3]),
            SmoothConductor::new(spectra[2], spectra[2], spectra[2]),
            SmoothConductor::new(Spectrum::splat(-1.0), Spectrum::splat(0.0), Spectrum::ONE),
        ];
        let dielectrics: Vec<SmoothDielectric> =
            [0.0f32, 1e-9, 0.5, 1.0 - 1e-7, 1.0, 1.0 + 1e-7, 1.5, 1e9, f32::NAN, f32::INFINITY]
                .iter()
                .flat_map(|&e| spectra.map(|s| SmoothDielectric::new(e, s, s)))
                .collect();
        let ctxs = [
            Context::default(),
            importance(),
            mask(flags::DELTA_REFLECTION),
            mask(flags::DELTA_TRANSMISSION),
            Context::component(1),
            Context { mode: TransportMode::Importance, ..mask(flags::DELTA_TRANSMISSION) },
        ];
        for wi in dirs {
            for ctx in &ctxs {
                for u1 in [0.0f32, 0.5, 0.999_999_9, 1.0] {
                    for c in &conductors {
                        if let Some(s) = c.sample(ctx, wi, u1, Vec2::ZERO) {
                            check(&s, wi);
                            assert!(s.weight.cmple(Spectrum::splat(MAX_PARAM)).all());
                        }
                        assert!(c.reflectance(wi.z).is_finite());
                        assert_eq!(c.eval(ctx, wi, -wi), Spectrum::ZERO);
                    }
                    for d in &dielectrics {
                        if let Some(s) = d.sample(ctx, wi, u1, Vec2::ZERO) {
                            check(&s, wi);
                        }
                        assert!(d.reflectance(wi.z).is_finite() && d.transmittance(wi.z).is_finite());
                        assert!(d.reflectance(wi.z).cmpge(Spectrum::ZERO).all());
                        assert!(d.transmittance(wi.z).cmpge(Spectrum::ZERO).all());
                        assert_eq!(d.pdf(ctx, wi, Vec3::new(-wi.x, -wi.y, wi.z)), 0.0);
                    }
                }
            }
        }
        // Grazing exactly: no sample (wo would lie in the tangent plane).
        let d = SmoothDielectric::new(1.5, Spectrum::ONE, Spectrum::ONE);
        assert!(d.sample(&Context::default(), Vec3::X, 0.5, Vec2::ZERO).is_none());
        // Grazing 1e-7 from outside: F ≈ 1, reflection.
        let wi = Vec3::new(1.0, 0.0, 1e-7);
        let s = d.sample(&Context::default(), wi, 0.5, Vec2::ZERO).unwrap();
        assert_eq!(s.sampled_component, 0);
        // Normal incidence both sides: wo = ±z exactly.
        let s = d.sample(&Context::default(), Vec3::Z, 0.999, Vec2::ZERO).unwrap();
        assert_eq!(s.wo, -Vec3::Z);
        let s = d.sample(&Context::default(), -Vec3::Z, 0.0, Vec2::ZERO).unwrap();
        assert_eq!((s.wo, s.sampled_component), (-Vec3::Z, 0));
    }
}
