//! The BSDF contract shared by every model (see the crate-level conventions).

use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3};

/// Lobe flags. The bit values equal Mitsuba 3's `BSDFFlags`, so the shim and
/// the C ABI pass them through unchanged.
pub mod flags {
    pub const NULL: u32 = 0x00001;
    pub const DIFFUSE_REFLECTION: u32 = 0x00002;
    pub const DIFFUSE_TRANSMISSION: u32 = 0x00004;
    pub const GLOSSY_REFLECTION: u32 = 0x00008;
    pub const GLOSSY_TRANSMISSION: u32 = 0x00010;
    pub const DELTA_REFLECTION: u32 = 0x00020;
    pub const DELTA_TRANSMISSION: u32 = 0x00040;
    pub const ANISOTROPIC: u32 = 0x01000;
    pub const SPATIALLY_VARYING: u32 = 0x02000;
    pub const NON_SYMMETRIC: u32 = 0x04000;
    pub const FRONT_SIDE: u32 = 0x08000;
    pub const BACK_SIDE: u32 = 0x10000;
    /// Every lobe type (Mitsuba's `BSDFFlags::All`).
    pub const ALL_LOBES: u32 = 0x001FF;
    pub const REFLECTION: u32 = DIFFUSE_REFLECTION | GLOSSY_REFLECTION | DELTA_REFLECTION;
    pub const DELTA: u32 = DELTA_REFLECTION | DELTA_TRANSMISSION;
    pub const TRANSMISSION: u32 = DIFFUSE_TRANSMISSION | GLOSSY_TRANSMISSION | DELTA_TRANSMISSION;
}

/// Radiance (from the camera) or importance (from the lights) transport.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TransportMode {
    #[default]
    Radiance,
    Importance,
}

/// Which lobes a query may use (Mitsuba's `BSDFContext`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Context {
    pub mode: TransportMode,
    /// Allowed lobe types; `flags::ALL_LOBES` (or `u32::MAX`) allows all.
    pub type_mask: u32,
    /// Component index to use; `u32::MAX` for all.
    pub component: u32,
}

impl Default for Context {
    fn default() -> Self {
        Self { mode: TransportMode::Radiance, type_mask: flags::ALL_LOBES, component: u32::MAX }
    }
}

impl Context {
    /// A context that selects only component `index`.
    pub fn component(index: u32) -> Self {
        Self { component: index, ..Self::default() }
    }

    /// Whether lobe type `lobe` of component `index` may be used.
    #[inline]
    pub fn is_enabled(&self, lobe: u32, index: u32) -> bool {
        (self.type_mask == u32::MAX || self.type_mask & lobe == lobe)
            && (self.component == u32::MAX || self.component == index)
    }
}

/// A sampled direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub wo: Vec3,
    /// Solid-angle density of `wo`, equal to `pdf(wi, wo)` for smooth lobes.
    pub pdf: f32,
    /// Relative IOR along the sampled path (1 for reflection).
    pub eta: f32,
    /// f · |cos θo| / pdf.
    pub weight: Spectrum,
    pub sampled_type: u32,
    pub sampled_component: u32,
}

/// A BSDF with all parameters bound: pure maths in the local frame.
pub trait Bsdf {
    /// Union of the component flags.
    fn flags(&self) -> u32;
    /// `(f(wi, wo) · |cos θo|, pdf of sampling wo from wi)` in one call: the
    /// one method every model writes. The value is zero for delta lobes; the
    /// pdf is a solid-angle density.
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32);
    /// f(wi, wo) · |cos θo| alone (override only where it is cheaper than
    /// `eval_pdf`'s first half after inlining, e.g. the random walk's).
    #[inline]
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        self.eval_pdf(ctx, wi, wo).0
    }
    /// The pdf alone (override only where it is cheaper, as for `eval`).
    #[inline]
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        self.eval_pdf(ctx, wi, wo).1
    }
    /// Sample `wo` given `wi`; `u1` picks a lobe, `u2` the direction.
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample>;
    /// `eval_pdf(wi, wo)` and `sample(wi, u1, u2)` in one call (a path
    /// vertex: the light connection and the continuation share `wi`).
    /// Override where the two share work that depends on `wi` alone (lobe
    /// probabilities, tables read at θi); the result must equal the two
    /// calls'.
    #[inline]
    fn eval_pdf_sample(
        &self,
        ctx: &Context,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
    ) -> ((Spectrum, f32), Option<Sample>) {
        (self.eval_pdf(ctx, wi, wo), self.sample(ctx, wi, u1, u2))
    }
}
