//! Lambertian (ideal diffuse) reflection.
//!
//! f = ρ / π for wi, wo in the upper hemisphere (Lambert 1760; lecture slide
//! "Sample BRDF – Lambert"). Parameters: ρ ∈ [0, 1] per channel.
//! Status: reciprocal; directional albedo = ρ exactly; sampling exact
//! (cosine-weighted, Malley's method over the concentric disk, so it draws the
//! same directions as Mitsuba's `diffuse` for the same random numbers).

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::material::registry::{Declared, LeafModel};
use crate::material::{field, Fields, Host, ModelDoc, ParamError, Parser, Query, SpecParam};
use crate::models::{Leaf, Model};
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Copy, Debug)]
pub struct Lambert {
    pub reflectance: Spectrum,
}

impl Lambert {
    pub const FLAGS: u32 = flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE;
}

impl Bsdf for Lambert {
    fn flags(&self) -> u32 {
        Self::FLAGS
    }

    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if !ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) || wi.z <= 0.0 || wo.z <= 0.0 {
            return (Spectrum::ZERO, 0.0);
        }
        (self.reflectance * (FRAC_1_PI * wo.z), warp::cosine_hemisphere_pdf(wo))
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, _u1: f32, u2: Vec2) -> Option<Sample> {
        if !ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0) || wi.z <= 0.0 {
            return None;
        }
        let wo = warp::square_to_cosine_hemisphere(u2);
        let pdf = warp::cosine_hemisphere_pdf(wo);
        (pdf > 0.0).then_some(Sample {
            wo,
            pdf,
            eta: 1.0,
            weight: self.reflectance,
            sampled_type: flags::DIFFUSE_REFLECTION,
            sampled_component: 0,
        })
    }
}

impl crate::models::coating::AlbedoEstimate for Lambert {
    fn albedo_estimate(&self) -> Spectrum {
        self.reflectance
    }
    fn diffuse_fraction(&self) -> f32 {
        1.0
    }
}

// The material description (see docs/architecture.md, "Adding a model").

/// `lambert` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LambertDesc {
    pub(crate) reflectance: SpecParam,
}

impl Declared for LambertDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "lambert",
        summary: "Ideal diffuse reflection, f = ρ/π (equals Mitsuba's `diffuse`).",
        fields: &[field(Host::Texture, "reflectance", "spectrum", "0.5", "diffuse albedo ρ, ≥ 0 per channel")],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        Ok(Self { reflectance: p.spectrum(f, "reflectance")? }.into())
    }
}

impl LeafModel for LambertDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        Leaf::Lambert(Lambert { reflectance: self.reflectance.get(q) })
    }
    fn components(&self) -> Vec<u32> {
        vec![Lambert::FLAGS]
    }
    fn heap_bytes(&self) -> usize {
        self.reflectance.heap_bytes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_value() {
        let l = Lambert { reflectance: Spectrum::new(0.5, 0.25, 1.0, 0.0) };
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let v = l.eval(&Context::default(), Vec3::Z, wo);
        // 0.5 / pi * 0.8
        assert!((v.x - 0.5 * 0.8 / std::f32::consts::PI).abs() < 1e-7);
        assert_eq!(l.eval(&Context::default(), Vec3::Z, -wo), Spectrum::ZERO);
    }

    #[test]
    fn component_selection() {
        let l = Lambert { reflectance: Spectrum::ONE };
        let wo = Vec3::new(0.0, 0.6, 0.8);
        assert_eq!(l.pdf(&Context::component(1), Vec3::Z, wo), 0.0);
        assert!(l.pdf(&Context::component(0), Vec3::Z, wo) > 0.0);
        let glossy_only = Context { type_mask: flags::GLOSSY_REFLECTION, ..Context::default() };
        assert!(l.sample(&glossy_only, Vec3::Z, 0.5, Vec2::splat(0.3)).is_none());
    }
}
