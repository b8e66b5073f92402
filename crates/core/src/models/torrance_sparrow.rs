//! Torrance–Sparrow / Cook–Torrance microfacet reflection.
//!
//! f = F(wi·h) D(h) G(wi, wo, h) / (4 cos θi cos θo), h = normalize(wi + wo)
//! (Torrance & Sparrow 1967; Cook & Torrance 1982; lecture slide
//! "Sample BRDF – Torrance-Sparrow"), times an optional specular reflectance.
//!
//! - D: Beckmann or GGX ([`crate::microfacet`]), isotropic or anisotropic.
//! - G: separable Smith (Walter et al. 2007), or the lecture's V-cavity form
//!   G = min(1, 2(h·n)(wo·n)/(wo·h), 2(h·n)(wi·n)/(wo·h)) (Torrance–Sparrow's
//!   original; wo·h = wi·h for reflection).
//! - F: conductor (complex IOR η + ik, per channel) or dielectric (η = int/ext).
//!
//! Parameters: α > 0 (clamped to 1e-4), η > 0 for dielectrics, η ≥ 0 and
//! k ≥ 0 for conductors.
//! Status: reciprocal (every factor is symmetric in wi, wo); single-scattering
//! only, so albedo < 1 and energy is lost at high roughness. Sampling: visible
//! normals (default) or all normals, exact pdf either way. With Smith masking
//! and conductor Fresnel it is Mitsuba's `roughconductor` (the plugin tests
//! assert 1e-4 agreement).

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::frame::reflect;
use crate::fresnel;
use crate::lobe::Facet;
use crate::material::finite_lanes;
use crate::microfacet::Distribution;
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};

/// The Fresnel factor of a microfacet.
#[derive(Clone, Copy, Debug)]
pub enum FresnelTerm {
    Conductor(fresnel::ConductorIor),
    Dielectric { eta: f32 },
}

impl FresnelTerm {
    /// A conductor of complex IOR `eta + i k`.
    pub fn conductor(eta: Spectrum, k: Spectrum) -> Self {
        FresnelTerm::Conductor(fresnel::ConductorIor::new(eta, k))
    }

    /// The factor at cos θ (in [0, 1] for a conductor).
    #[inline]
    pub fn eval(&self, cos_theta: f32) -> Spectrum {
        match *self {
            FresnelTerm::Conductor(c) => c.fresnel(cos_theta),
            FresnelTerm::Dielectric { eta } => Spectrum::splat(fresnel::dielectric(cos_theta, eta).0),
        }
    }
}

/// Shadowing-masking term.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Masking {
    Smith,
    VCavity,
}

#[derive(Clone, Copy, Debug)]
pub struct TorranceSparrow<D: Distribution> {
    pub distribution: D,
    pub fresnel: FresnelTerm,
    pub masking: Masking,
    pub sample_visible: bool,
    pub specular: Spectrum,
}

impl<D: Distribution> TorranceSparrow<D> {
    pub fn flags(anisotropic: bool) -> u32 {
        let f = flags::GLOSSY_REFLECTION | flags::FRONT_SIDE;
        if anisotropic {
            f | flags::ANISOTROPIC
        } else {
            f
        }
    }

    /// D G / (4 cos θi) at half vector `h` (no Fresnel, no reflectance);
    /// zero when a direction sees the back of `h`.
    #[inline]
    fn dg(&self, wi: Vec3, wo: Vec3, h: Vec3) -> f32 {
        let facet = Facet::at(&self.distribution, wi, h);
        if facet.d == 0.0 {
            return 0.0;
        }
        facet.reflection(self.g(&facet, wi, wo, h), wi)
    }

    /// The masking term of the chosen form.
    #[inline]
    fn g(&self, facet: &Facet, wi: Vec3, wo: Vec3, h: Vec3) -> f32 {
        match self.masking {
            Masking::Smith => facet.smith(&self.distribution, wo, h),
            Masking::VCavity => vcavity_g(wi, wo, h),
        }
    }

    /// Solid-angle pdf of `wo` given the half vector (both on the front side).
    #[inline]
    fn pdf_h(&self, facet: &Facet, wi: Vec3, wo: Vec3, h: Vec3) -> f32 {
        if self.sample_visible {
            facet.reflection_pdf(wi)
        } else {
            self.distribution.pdf_all(h) / (4.0 * wo.dot(h))
        }
    }

    #[inline]
    fn front(wi: Vec3, wo: Vec3, h: Vec3) -> bool {
        wi.z > 0.0 && wo.z > 0.0 && wi.dot(h) > 0.0 && wo.dot(h) > 0.0
    }
}

/// The default `Distribution::g1` of wi at normal `m` given its
/// `g1_front` value `g`.
#[inline(always)]
fn g1_at(wi: Vec3, m: Vec3, g: f32) -> f32 {
    if wi.dot(m) * wi.z <= 0.0 {
        0.0
    } else {
        g
    }
}

/// The V-cavity masking of Torrance–Sparrow as the lecture writes it.
#[inline]
pub fn vcavity_g(wi: Vec3, wo: Vec3, h: Vec3) -> f32 {
    let oh = wo.dot(h);
    if oh <= 0.0 || wi.dot(h) <= 0.0 {
        return 0.0;
    }
    (2.0 * h.z * wo.z / oh).min(2.0 * h.z * wi.z / oh).clamp(0.0, 1.0)
}

impl<D: Distribution> Bsdf for TorranceSparrow<D> {
    fn flags(&self) -> u32 {
        Self::flags(self.distribution.alpha_u() != self.distribution.alpha_v())
    }

    #[inline]
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        if !ctx.is_enabled(flags::GLOSSY_REFLECTION, 0) || wi.z <= 0.0 || wo.z <= 0.0 {
            return Spectrum::ZERO;
        }
        let h = (wi + wo).normalize();
        let dg = self.dg(wi, wo, h);
        if dg == 0.0 {
            return Spectrum::ZERO;
        }
        self.fresnel.eval(wi.dot(h)) * self.specular * dg
    }

    #[inline]
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        let h = (wi + wo).normalize();
        if !ctx.is_enabled(flags::GLOSSY_REFLECTION, 0) || !Self::front(wi, wo, h) {
            return 0.0;
        }
        self.pdf_h(&Facet::at(&self.distribution, wi, h), wi, wo, h)
    }

    /// `eval` and `pdf` with D and the masking of wi computed once (the
    /// same arithmetic as the two calls, so the same values).
    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        self.eval_pdf_inline(ctx, wi, wo, None)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        self.sample_inline(ctx, wi, u1, u2, None)
    }

    /// The two calls' bodies in one function (a path vertex): one call
    /// and its spills instead of two, the context's test read once; the
    /// same arithmetic, so the same values. Out of line on purpose: inlined
    /// into the C ABI's function it cost more (884.9 instructions a vertex
    /// against 846.3 for the two calls, scalar_rgb; docs/bench.md).
    #[inline(never)]
    fn eval_pdf_sample(
        &self,
        ctx: &Context,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
    ) -> ((Spectrum, f32), Option<Sample>) {
        // G1 of wi, read at the half vector and at the sampled normal: for
        // GGX and Beckmann a function of wi alone once the sign test holds
        // (`Distribution::g1_front`), so computed once; the same operations.
        let g1_wi = D::family_ggx().is_some().then(|| self.distribution.g1_front(wi));
        (self.eval_pdf_inline(ctx, wi, wo, g1_wi), self.sample_inline(ctx, wi, u1, u2, g1_wi))
    }
}

impl<D: Distribution> TorranceSparrow<D> {
    /// The body of `eval_pdf` (always inlined: its callers are the trait's
    /// `eval_pdf` and the fused `eval_pdf_sample`).
    /// `g1_wi`: [`Distribution::g1_front`] of wi when the caller has it
    /// (then the default `g1` is the distribution's), else computed here.
    #[inline(always)]
    fn eval_pdf_inline(&self, ctx: &Context, wi: Vec3, wo: Vec3, g1_wi: Option<f32>) -> (Spectrum, f32) {
        let h = (wi + wo).normalize();
        if !ctx.is_enabled(flags::GLOSSY_REFLECTION, 0) || !Self::front(wi, wo, h) {
            return (Spectrum::ZERO, 0.0);
        }
        let facet = match g1_wi {
            Some(g) => Facet { d: self.distribution.d(h), g1_wi: g1_at(wi, h, g) },
            None => Facet::at(&self.distribution, wi, h),
        };
        let pdf = self.pdf_h(&facet, wi, wo, h);
        if facet.d == 0.0 {
            return (Spectrum::ZERO, pdf);
        }
        let dg = facet.reflection(self.g(&facet, wi, wo, h), wi);
        let value = if dg == 0.0 { Spectrum::ZERO } else { self.fresnel.eval(wi.dot(h)) * self.specular * dg };
        (value, pdf)
    }

    /// The body of `sample`, as [`Self::eval_pdf_inline`].
    #[inline(always)]
    fn sample_inline(&self, ctx: &Context, wi: Vec3, _u1: f32, u2: Vec2, g1_wi: Option<f32>) -> Option<Sample> {
        if !ctx.is_enabled(flags::GLOSSY_REFLECTION, 0) || wi.z <= 0.0 {
            return None;
        }
        let (m, pdf_m) = if self.sample_visible {
            match g1_wi {
                // `Distribution::sample_visible`'s normal and density
                // (`pdf_visible`) with G1 of wi given.
                Some(g) => {
                    let m = self.distribution.sample_visible_normal(wi, u2);
                    (m, self.distribution.d(m) * g1_at(wi, m, g) * wi.dot(m).abs() / wi.z)
                }
                None => self.distribution.sample_visible(wi, u2),
            }
        } else {
            self.distribution.sample_all(u2)
        };
        let wo = reflect(wi, m);
        if pdf_m == 0.0 || wo.z <= 0.0 || !finite_lanes(wo.extend(0.0)) {
            return None;
        }
        let dot_om = wo.dot(m);
        let pdf = pdf_m / (4.0 * dot_om);
        // f cos / pdf in the simplified forms (the D and the Jacobian cancel).
        let g_weight = match (self.masking, self.sample_visible) {
            (Masking::Smith, true) => self.distribution.g1(wo, m),
            (Masking::Smith, false) => self.distribution.g(wi, wo, m) * wi.dot(m) / (wi.z * m.z),
            (Masking::VCavity, _) => self.dg(wi, wo, m) / pdf,
        };
        let weight = self.fresnel.eval(wi.dot(m)) * self.specular * g_weight;
        (pdf > 0.0 && finite_lanes(Vec4::splat(pdf))).then_some(Sample {
            wo,
            pdf,
            eta: 1.0,
            weight,
            sampled_type: flags::GLOSSY_REFLECTION,
            sampled_component: 0,
        })
    }
}

impl<D: Distribution> crate::models::coating::AlbedoEstimate for TorranceSparrow<D> {
    /// Fresnel at a typical angle (cos 0.6) times the specular scale: the
    /// single-scattering albedo of a microfacet reflector is close to it.
    fn albedo_estimate(&self) -> Spectrum {
        self.fresnel.eval(0.6) * self.specular
    }
    fn diffuse_fraction(&self) -> f32 {
        0.0
    }
    /// GGX or Beckmann with Smith masking (the widened lobe samples its own
    /// visible normals, so `sample_visible` does not matter).
    fn glossy_lobe(&self) -> Option<crate::models::glossy_coat::GlossyLobe> {
        let ggx = D::family_ggx()?;
        (self.masking == Masking::Smith).then_some(crate::models::glossy_coat::GlossyLobe {
            ggx,
            alpha_u: self.distribution.alpha_u(),
            alpha_v: self.distribution.alpha_v(),
            fresnel: self.fresnel,
            specular: self.specular,
        })
    }
}

// The material description (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{
    err, field, sane_nonneg, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query, SpecParam,
};
use crate::microfacet::Ggx;
use crate::models::{Leaf, Model};

/// The microfacet distribution of `torrancesparrow`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum MicrofacetKind {
    Beckmann,
    Ggx,
    Gaussian,
}

#[derive(Clone, Debug, PartialEq)]
pub(crate) enum FresnelDesc {
    Conductor { eta: SpecParam, k: SpecParam },
    Dielectric { eta: f32 },
}

/// `torrancesparrow` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct TorranceSparrowDesc {
    pub(crate) distribution: MicrofacetKind,
    pub(crate) alpha_u: FloatParam,
    pub(crate) alpha_v: FloatParam,
    pub(crate) masking: Masking,
    pub(crate) sample_visible: bool,
    pub(crate) fresnel: FresnelDesc,
    pub(crate) specular: SpecParam,
}

impl Declared for TorranceSparrowDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "torrancesparrow",
        summary: "Microfacet reflection f = F·D·G / (4 cosθi cosθo) (equals Mitsuba's `roughconductor` with Smith masking and conductor Fresnel).",
        fields: &[
            field(Host::Choice, "distribution", "string", "\"beckmann\"", "microfacet distribution: beckmann, ggx or gaussian (the lecture's D = c·exp(−(θm/α)²), isotropic)")
                .options(&["beckmann", "ggx", "gaussian"]),
            field(Host::ScalarTexture, "alpha", "float", "0.1", "isotropic roughness α ≥ 0 (clamped to 1e-4)"),
            field(Host::ScalarTexture, "alpha_u", "float", "—", "roughness along the tangent; give with alpha_v instead of alpha"),
            field(Host::ScalarTexture, "alpha_v", "float", "—", "roughness along the bitangent"),
            field(Host::Choice, "masking", "string", "\"smith\"", "shadowing-masking: smith or vcavity (the lecture's Torrance–Sparrow form)")
                .options(&["smith", "vcavity"]),
            field(Host::Bool, "sample_visible", "bool", "true", "sample visible normals (else all normals)"),
            field(Host::Conductor, "eta", "spectrum", "0", "conductor IOR, real part (≥ 0)"),
            field(Host::Conductor, "k", "spectrum", "1", "conductor IOR, imaginary part (≥ 0)"),
            field(Host::Conductor, "material", "string", "\"none\"", "named conductor; through the C ABI only \"none\" (eta 0, k 1: a perfect mirror) — the Mitsuba plugin resolves every Mitsuba name"),
            field(Host::Ior, "int_ior", "float or name", "—", "interior IOR: makes the Fresnel term dielectric (e.g. 1.5 or \"bk7\")"),
            field(Host::Ior, "ext_ior", "float or name", "\"air\" if int_ior is given", "exterior IOR of the dielectric Fresnel term"),
            field(Host::Texture, "specular_reflectance", "spectrum", "1", "scale factor on the specular lobe"),
        ],
    }];

    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        let distribution = match f.choice("distribution")?.as_str() {
            "ggx" => MicrofacetKind::Ggx,
            "gaussian" => MicrofacetKind::Gaussian,
            _ => MicrofacetKind::Beckmann,
        };
        let (alpha_u, alpha_v) = p.roughness(f)?;
        if distribution == MicrofacetKind::Gaussian && alpha_u != alpha_v {
            return err(&f.path("alpha_u"), "the gaussian distribution is isotropic: give alpha");
        }
        let masking = if f.choice("masking")? == "smith" { Masking::Smith } else { Masking::VCavity };
        let sample_visible = f.bool("sample_visible")?;
        let dielectric = f.has("int_ior") || f.has("ext_ior");
        let conductor_keys = ["eta", "k", "material"].into_iter().filter(|k| f.has(k)).collect::<Vec<_>>();
        let fresnel = if dielectric {
            if let Some(k) = conductor_keys.first() {
                return err(
                    &f.path(k),
                    "give either a conductor (eta/k/material) or a dielectric (int_ior/ext_ior), not both",
                );
            }
            // Declared in words (the Fresnel term is a conductor's unless
            // one of them is given): bk7 inside, air outside.
            let int_ior = f.ior_or("int_ior", 1.5046)?;
            let ext_ior = f.ior_or("ext_ior", 1.000277)?;
            FresnelDesc::Dielectric { eta: int_ior / ext_ior }
        } else {
            let (eta, k) = p.conductor(f)?;
            FresnelDesc::Conductor { eta, k }
        };
        let specular = p.spectrum(f, "specular_reflectance")?;
        Ok(Self { distribution, alpha_u, alpha_v, masking, sample_visible, fresnel, specular }.into())
    }
}

impl TorranceSparrowDesc {
    /// The model at the values of query `q` with distribution `D` (the
    /// caller has matched `self.distribution`): [`LeafModel::bind`]'s
    /// values, which it builds through this, so the same bits. Inlined
    /// into a material's prebound path for a slotted or spectral model,
    /// which dispatches on the distribution once per query instead of
    /// binding a [`Leaf`] and matching it again.
    #[inline(always)]
    pub(crate) fn bind_as<D: Distribution>(&self, q: &Query) -> TorranceSparrow<D> {
        let au = sane_nonneg(self.alpha_u.get(q));
        let av = sane_nonneg(self.alpha_v.get(q));
        let fresnel = match &self.fresnel {
            FresnelDesc::Conductor { eta, k } => {
                FresnelTerm::conductor(eta.get(q).max(Vec4::ZERO), k.get(q).max(Vec4::ZERO))
            }
            FresnelDesc::Dielectric { eta } => FresnelTerm::Dielectric { eta: *eta },
        };
        TorranceSparrow {
            distribution: D::new(au, av),
            fresnel,
            masking: self.masking,
            sample_visible: self.sample_visible,
            specular: self.specular.get(q),
        }
    }
}

impl LeafModel for TorranceSparrowDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        match self.distribution {
            MicrofacetKind::Beckmann => Leaf::TsBeckmann(self.bind_as(q)),
            MicrofacetKind::Ggx => Leaf::TsGgx(self.bind_as(q)),
            MicrofacetKind::Gaussian => Leaf::TsGaussian(self.bind_as(q)),
        }
    }
    fn components(&self) -> Vec<u32> {
        vec![TorranceSparrow::<Ggx>::flags(self.alpha_u != self.alpha_v)]
    }
    fn heap_bytes(&self) -> usize {
        self.specular.heap_bytes()
            + match &self.fresnel {
                FresnelDesc::Conductor { eta, k } => eta.heap_bytes() + k.heap_bytes(),
                FresnelDesc::Dielectric { .. } => 0,
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gaussian::Gaussian;
    use crate::microfacet::{Beckmann, Ggx};
    use std::f32::consts::PI;

    fn ts<D: Distribution>(d: D, masking: Masking) -> TorranceSparrow<D> {
        TorranceSparrow {
            distribution: d,
            fresnel: FresnelTerm::conductor(Spectrum::ZERO, Spectrum::ONE),
            masking,
            sample_visible: true,
            specular: Spectrum::ONE,
        }
    }

    #[test]
    fn normal_incidence_closed_form() {
        // wi = wo = n: h = n, D_ggx(n) = 1/(pi a^2), G = 1, F = 1 (eta 0, k 1):
        // f cos = D / 4.
        let a = 0.3f32;
        let m = ts(Ggx::new(a, a), Masking::Smith);
        let v = m.eval(&Context::default(), Vec3::Z, Vec3::Z);
        let expect = 1.0 / (PI * a * a) / 4.0;
        assert!((v.x - expect).abs() / expect < 1e-6, "{} vs {expect}", v.x);
        // Beckmann: D(n) = 1 / (pi a^2).
        let m = ts(Beckmann::new(a, a), Masking::VCavity);
        let v = m.eval(&Context::default(), Vec3::Z, Vec3::Z);
        assert!((v.x - expect).abs() / expect < 1e-6);
    }

    #[test]
    fn vcavity_closed_form() {
        // Symmetric configuration at 60 degrees either side of the normal in
        // one plane: h = n, wo.h = cos 60 = 0.5, 2 (h.n)(wo.n)/(wo.h) = 2.
        let wi = Vec3::new(-(3f32.sqrt()) / 2.0, 0.0, 0.5);
        let wo = Vec3::new(3f32.sqrt() / 2.0, 0.0, 0.5);
        assert!((vcavity_g(wi, wo, Vec3::Z) - 1.0).abs() < 1e-6);
        // wi at 20 deg and wo at 80 deg on opposite sides: h lies at 30 deg,
        // wo.h = cos 50, so G = 2 cos30 cos80 / cos50.
        let d = |deg: f32| deg.to_radians();
        let wi = Vec3::new(-d(20.0).sin(), 0.0, d(20.0).cos());
        let wo = Vec3::new(d(80.0).sin(), 0.0, d(80.0).cos());
        let h = (wi + wo).normalize();
        let expect = 2.0 * d(30.0).cos() * d(80.0).cos() / d(50.0).cos();
        assert!((vcavity_g(wi, wo, h) - expect.min(1.0)).abs() < 1e-5);
    }

    /// The fused `eval_pdf_sample` (one function, G1 of wi shared) gives
    /// the bits of the two calls, for every distribution and form.
    #[test]
    fn fused_call_equals_the_two_calls() {
        fn check<D: Distribution>(d: D) {
            for masking in [Masking::Smith, Masking::VCavity] {
                for sample_visible in [true, false] {
                    let m = TorranceSparrow { sample_visible, ..ts(d, masking) };
                    let ctx = Context::default();
                    for i in 0..64 {
                        let t = i as f32 / 64.0;
                        let wi = Vec3::new(0.9 * (7.0 * t).sin(), 0.5 * (3.0 * t).cos(), 0.05 + t).normalize();
                        let wo = Vec3::new(-0.7 * (5.0 * t).cos(), 0.6 * (2.0 * t).sin(), 1.0 - 0.9 * t).normalize();
                        let u = Vec2::new((0.37 + 0.61 * t) % 1.0, (0.11 + 0.83 * t) % 1.0);
                        let ((v, p), s) = m.eval_pdf_sample(&ctx, wi, wo, 0.5, u);
                        let (v2, p2) = m.eval_pdf(&ctx, wi, wo);
                        let s2 = m.sample(&ctx, wi, 0.5, u);
                        assert_eq!(
                            (v.to_array().map(f32::to_bits), p.to_bits()),
                            (v2.to_array().map(f32::to_bits), p2.to_bits())
                        );
                        assert_eq!(s.map(|s| (s.wo, s.pdf, s.weight)), s2.map(|s| (s.wo, s.pdf, s.weight)));
                    }
                }
            }
        }
        check(Ggx::new(0.2, 0.2));
        check(Ggx::new(0.1, 0.4));
        check(Beckmann::new(0.3, 0.3));
        check(Gaussian::new(0.25, 0.25));
    }

    #[test]
    fn reciprocal() {
        let m = ts(Ggx::new(0.2, 0.5), Masking::Smith);
        let wi = Vec3::new(0.3, -0.4, 0.866).normalize();
        let wo = Vec3::new(-0.5, 0.1, 0.7).normalize();
        let a = m.eval(&Context::default(), wi, wo) / wo.z;
        let b = m.eval(&Context::default(), wo, wi) / wi.z;
        assert!((a - b).abs().max_element() < 1e-5 * a.max_element());
    }
}
