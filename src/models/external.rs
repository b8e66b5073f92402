//! A BSDF implemented by the host renderer, used as the base of a coating
//! (Mitsuba's own BSDFs under a lamina `roughcoating`, or any renderer's
//! through the C ABI's `lamina_external_bsdf`).
//!
//! The host supplies two callbacks, eval_pdf and sample, in the local shading
//! frame with lamina's conventions, plus its lobe flags and an estimate of
//! its hemispherical albedo and of how diffuse it is (for the local sampling
//! weights and the internal-reflection series of the coat above it). The
//! callbacks must be thread-safe and must not unwind (a C++ exception must be
//! caught and returned as a non-zero status, which lamina treats as a zero
//! value or a failed sample).

use crate::bsdf::{Bsdf, Context, Sample};
use crate::capi::{lamina_bsdf_sample, lamina_context, lamina_spectrum, lamina_status, lamina_vec3};
use crate::models::coating::AlbedoEstimate;
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};
use std::ffi::c_void;

pub use crate::capi::{
    lamina_external_albedo_fn as AlbedoFn, lamina_external_eval_pdf_fn as EvalPdfFn,
    lamina_external_sample_fn as SampleFn,
};

/// The description of an external BSDF, copied at material creation.
/// (Equality compares the callbacks' addresses: enough to tell materials
/// apart in tests, which is all it is used for.)
#[allow(unpredictable_function_pointer_comparisons)]
#[derive(Clone, Debug, PartialEq)]
pub struct External {
    pub user: *const c_void,
    pub eval_pdf: EvalPdfFn,
    pub sample: SampleFn,
    pub albedo_at: AlbedoFn,
    pub components: Vec<u32>,
    pub albedo: Spectrum,
    pub diffuse_fraction: f32,
}

// SAFETY: the host promises (lamina.h) that `user` and the callbacks may be
// used from any thread for the lifetime of the material.
unsafe impl Send for External {}
unsafe impl Sync for External {}

/// An external BSDF bound to one query.
#[derive(Clone, Copy, Debug)]
pub struct BoundExternal<'a> {
    pub desc: &'a External,
    pub wavelengths: Vec4,
    pub n_channels: u32,
    /// The per-query pointer of the host (e.g. its shading point).
    pub query_user: *const c_void,
}

impl BoundExternal<'_> {
    fn context(&self, ctx: &Context) -> lamina_context {
        lamina_context {
            mode: ctx.mode as u32,
            type_mask: ctx.type_mask,
            component: ctx.component,
            n_channels: self.n_channels,
            wavelengths: self.wavelengths.to_array(),
            slots: std::ptr::null(),
            user: self.query_user,
        }
    }
}

fn v(w: Vec3) -> lamina_vec3 {
    lamina_vec3 { x: w.x, y: w.y, z: w.z }
}

impl Bsdf for BoundExternal<'_> {
    fn flags(&self) -> u32 {
        self.desc.components.iter().fold(0, |a, f| a | f)
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        self.eval_pdf(ctx, wi, wo).0
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf(ctx, wi, wo).1
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        let c = self.context(ctx);
        let mut value = lamina_spectrum::default();
        let mut pdf = 0.0f32;
        let Some(f) = self.desc.eval_pdf else {
            return (Vec4::ZERO, 0.0);
        };
        // SAFETY: the callback contract of lamina.h.
        let status = unsafe { f(self.desc.user, &c, v(wi), v(wo), &mut value, &mut pdf) };
        if status != lamina_status::LAMINA_OK {
            return (Vec4::ZERO, 0.0);
        }
        let value = Vec4::from_array(value.v);
        let value = Vec4::select(value.is_finite_mask(), value.max(Vec4::ZERO), Vec4::ZERO);
        (value, if pdf.is_finite() && pdf > 0.0 { pdf } else { 0.0 })
    }

    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        let c = self.context(ctx);
        let mut out = lamina_bsdf_sample::default();
        let f = self.desc.sample?;
        // SAFETY: the callback contract of lamina.h.
        let status = unsafe { f(self.desc.user, &c, v(wi), u1, u2.x, u2.y, &mut out) };
        let wo = Vec3::new(out.wo.x, out.wo.y, out.wo.z);
        if status != lamina_status::LAMINA_OK || !(out.pdf > 0.0 && out.pdf.is_finite()) || !wo.is_finite() {
            return None;
        }
        Some(Sample {
            wo,
            pdf: out.pdf,
            eta: out.eta,
            weight: Vec4::from_array(out.weight.v),
            sampled_type: out.sampled_type,
            sampled_component: out.sampled_component,
        })
    }
}

impl AlbedoEstimate for BoundExternal<'_> {
    fn albedo_estimate(&self) -> Spectrum {
        if let Some(f) = self.desc.albedo_at {
            let c = self.context(&Context::default());
            let mut out = lamina_spectrum::default();
            // SAFETY: the callback contract of lamina.h.
            if unsafe { f(self.desc.user, &c, &mut out) } == lamina_status::LAMINA_OK {
                let a = Vec4::from_array(out.v);
                if a.is_finite() {
                    return a.clamp(Vec4::ZERO, Vec4::ONE);
                }
            }
        }
        self.desc.albedo
    }
    fn diffuse_fraction(&self) -> f32 {
        self.desc.diffuse_fraction
    }
}
