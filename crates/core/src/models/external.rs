//! A BSDF implemented by the host renderer, used as the base of a coating
//! (Mitsuba's own BSDFs under a lamina `roughcoating`, or any renderer's
//! through the C ABI's `lamina_external_bsdf`).
//!
//! The host implements [`HostBsdf`] (eval_pdf and sample in the local shading
//! frame with lamina's conventions, optionally a per-query albedo) and
//! describes it with its lobe flags and an estimate of its hemispherical
//! albedo and of how diffuse it is (for the local sampling weights and the
//! internal-reflection series of the coat above it). The core knows nothing
//! of C: the C library wraps `lamina_external_bsdf`'s callbacks in a
//! `HostBsdf` (a C++ exception must be caught there and returned as a
//! non-zero status, which becomes a zero value or a failed sample).

use crate::bsdf::{Bsdf, Context, Sample};
use crate::models::coating::AlbedoEstimate;
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};
use std::ffi::c_void;
use std::fmt::Debug;
use std::sync::Arc;

/// What one query tells the host besides the directions: the wavelengths
/// (spectral mode) or nothing (RGB), the channels in use, and the host's own
/// per-query pointer (e.g. its shading point), passed through untouched.
#[derive(Clone, Copy, Debug)]
pub struct HostQuery {
    pub wavelengths: Vec4,
    pub n_channels: u32,
    pub user: *const c_void,
}

/// What the layered model needs of a BSDF implemented by the host renderer.
/// The C library implements it over `lamina_external_bsdf`'s callbacks; any
/// Rust host may implement it directly. Implementations are shared by every
/// thread that queries the material and must not panic. Values that come
/// back negative, NaN or infinite are treated as zero (pdfs) or failures.
pub trait HostBsdf: Send + Sync + Debug {
    /// f(wi, wo) · |cos θo| and the pdf of sampling `wo`; `None` on failure.
    fn eval_pdf(&self, q: &HostQuery, ctx: &Context, wi: Vec3, wo: Vec3) -> Option<(Spectrum, f32)>;
    /// A sampled direction with its pdf and weight; `None` on failure.
    fn sample(&self, q: &HostQuery, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample>;
    /// The BSDF's hemispherical albedo at this query, if the host can say
    /// (else the description's constant [`External::albedo`] is used).
    fn albedo(&self, _q: &HostQuery, _ctx: &Context) -> Option<Spectrum> {
        None
    }
}

/// The description of an external BSDF, made once at material creation.
/// (Equality compares the hosts' addresses: enough to tell materials apart
/// in tests, which is all it is used for.)
#[derive(Clone, Debug)]
pub struct External {
    pub host: Arc<dyn HostBsdf>,
    /// The lobe flags of each component.
    pub components: Vec<u32>,
    /// Hemispherical albedo in [0, 1] where the host has no per-query one.
    pub albedo: Spectrum,
    /// How diffuse the BSDF is, in [0, 1] (for the coat's sampling weights).
    pub diffuse_fraction: f32,
}

impl PartialEq for External {
    fn eq(&self, other: &Self) -> bool {
        std::ptr::addr_eq(Arc::as_ptr(&self.host), Arc::as_ptr(&other.host))
            && self.components == other.components
            && self.albedo == other.albedo
            && self.diffuse_fraction == other.diffuse_fraction
    }
}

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
    fn query(&self) -> HostQuery {
        HostQuery { wavelengths: self.wavelengths, n_channels: self.n_channels, user: self.query_user }
    }
}

impl Bsdf for BoundExternal<'_> {
    fn flags(&self) -> u32 {
        self.desc.components.iter().fold(0, |a, f| a | f)
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        let Some((value, pdf)) = self.desc.host.eval_pdf(&self.query(), ctx, wi, wo) else {
            return (Vec4::ZERO, 0.0);
        };
        let value = Vec4::select(value.is_finite_mask(), value.max(Vec4::ZERO), Vec4::ZERO);
        (value, if pdf.is_finite() && pdf > 0.0 { pdf } else { 0.0 })
    }

    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        let s = self.desc.host.sample(&self.query(), ctx, wi, u1, u2)?;
        (s.pdf > 0.0 && s.pdf.is_finite() && s.wo.is_finite()).then_some(s)
    }
}

impl AlbedoEstimate for BoundExternal<'_> {
    fn albedo_estimate(&self) -> Spectrum {
        match self.desc.host.albedo(&self.query(), &Context::default()) {
            Some(a) if a.is_finite() => a.clamp(Vec4::ZERO, Vec4::ONE),
            _ => self.desc.albedo,
        }
    }
    fn diffuse_fraction(&self) -> f32 {
        self.desc.diffuse_fraction
    }
}

// The material description (see docs/architecture.md, "Adding a model"):
// `Model::External` holds the host's `External` itself, and binds it into
// `Leaf::External` (a `BoundExternal` borrows the material), both part of
// the registry's fixed frame; this declaration registers the parser.

use crate::material::registry::Declared;
use crate::material::{err, field, ErrorKind, Fields, Host, ModelDoc, ParamError, Parser};
use crate::models::Model;
use serde_json::Value;

impl Declared for External {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "external",
        summary: "A BSDF of the host renderer (C ABI: `lamina_material_create_with_externals`; in Mitsuba, any nested non-lamina BSDF), usable as a base.",
        fields: &[field(Host::Index, "index", "integer", "required", "index into the host's list of external BSDFs")],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        let path = f.path("index");
        let i = f.get("index").and_then(Value::as_u64).ok_or_else(|| ParamError {
            field: path.clone(),
            message: "an external base needs an integer index into the host's BSDF list".into(),
            kind: ErrorKind::Value,
        })? as usize;
        match p.externals.get(i) {
            Some(e) => Ok(Model::External(e.clone())),
            None => err(&path, format!("no external BSDF {i} (the host supplied {})", p.externals.len())),
        }
    }
}
