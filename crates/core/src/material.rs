//! Materials described in JSON: parsing, validation and per-call binding.
//!
//! A [`Material`] is immutable after creation. Parameters are constants, or
//! *slots*: values a renderer supplies with every query (a texture evaluated at
//! the shading point). Constants are validated once here; slot values are
//! clamped into range at bind time, never trusted to be sane.
//!
//! Each model declares its fields once, in its own file under
//! `crate::models` ([`registry::Declared`]): from those declarations come
//! [`MODELS`] (the unknown-field errors, the model table in docs/models.md,
//! `lamina models`, the C ABI's model table), the fields' defaults and ranges
//! the parser applies ([`Fields`]), and, through the one registration list in
//! `models/mod.rs`, the enums and match arms of this file's dispatch.

pub(crate) mod registry;

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::gaussian::Gaussian;
use crate::ior;
use crate::microfacet::{Beckmann, Ggx};
use crate::models::coat2_lambert::Coat2Lambert;
use crate::models::coat_lambert::CoatLambert;
use crate::models::coating::{Diffuse, Form, Layer, Sampling, Stack, StackDiffuse, MAX_LAYERS};
use crate::models::external::External;
use crate::models::random_walk::RandomWalk;
use crate::models::stack::{Reference, StackDesc};
use crate::models::torrance_sparrow::{MicrofacetKind, TorranceSparrowDesc};
pub use crate::models::MODELS;
use crate::models::{bind_leaf, bind_owned, components_of, heap_bytes_of, type_name_of, Leaf, Model};
use crate::spectrum::{Spectrum, MAX_CHANNELS};
use glam::{Vec2, Vec3, Vec4};
use registry::LeafModel;
use serde_json::{Map, Value};
use std::fmt;

/// How spectra are represented in queries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColorMode {
    /// Three channels, linear RGB.
    Rgb,
    /// One channel per wavelength carried by the query (up to four).
    Spectral,
}

/// A description that could not be turned into a material. `field` is the
/// dotted path of the offending field (e.g. `base.alpha`).
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    pub field: String,
    pub message: String,
    pub kind: ErrorKind,
}

/// Whether the description itself is malformed or a value is out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// Malformed JSON, not an object, missing or unknown `type`, unknown field.
    Structure,
    /// A field's value is of the wrong kind or out of range.
    Value,
}

impl fmt::Display for ParamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "'{}': {}", self.field, self.message)
        }
    }
}

impl std::error::Error for ParamError {}

pub(crate) fn err<T>(field: &str, message: impl Into<String>) -> Result<T, ParamError> {
    Err(ParamError { field: field.to_string(), message: message.into(), kind: ErrorKind::Value })
}

pub(crate) fn structure_err<T>(field: &str, message: impl Into<String>) -> Result<T, ParamError> {
    Err(ParamError { field: field.to_string(), message: message.into(), kind: ErrorKind::Structure })
}

/// Per-call inputs besides the directions.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    /// Wavelengths in nm (spectral mode); ignored in RGB mode.
    pub wavelengths: Vec4,
    /// Slot values, `MAX_CHANNELS` floats per slot (a scalar uses the first).
    pub slots: &'a [f32],
    /// Opaque per-query pointer handed to external bases (e.g. the host
    /// renderer's shading point); null when there are none.
    pub user: *const std::ffi::c_void,
    /// Channels the host uses (3 in RGB mode), passed on to external bases.
    pub n_channels: u32,
}

impl Query<'static> {
    pub const RGB: Query<'static> =
        Query { user: std::ptr::null(), n_channels: 3, wavelengths: Vec4::ZERO, slots: &[] };
}

/// A spectrally varying parameter.
///
/// (`repr(u8)`: a tag byte of its own. In the Vecs' niche every query
/// decoded the variant in nine instructions; the coat over a spectral
/// Lambert base reads it at every path vertex.)
#[derive(Clone, Debug, PartialEq)]
#[repr(u8)]
pub(crate) enum SpecParam {
    Const(Spectrum),
    Slot(usize),
    /// Piecewise-linear in wavelength (nm), spectral mode only.
    Table {
        wavelengths: Vec<f32>,
        values: Vec<f32>,
    },
}

impl SpecParam {
    #[inline]
    pub(crate) fn get(&self, q: &Query) -> Spectrum {
        match self {
            SpecParam::Const(s) => *s,
            // Every spectral parameter is non-negative; a texture may hold
            // anything (negative, NaN: 0). Found by the fuzz target.
            SpecParam::Slot(i) => slot4(q, *i).max(Vec4::ZERO),
            SpecParam::Table { wavelengths, values } => {
                let w = q.wavelengths.to_array();
                Vec4::from_array(w.map(|l| interpolate(wavelengths, values, l)))
            }
        }
    }

    /// Heap bytes it owns (a table's samples).
    pub(crate) fn heap_bytes(&self) -> usize {
        match self {
            SpecParam::Table { wavelengths, values } => {
                (wavelengths.capacity() + values.capacity()) * std::mem::size_of::<f32>()
            }
            _ => 0,
        }
    }
}

/// A scalar parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum FloatParam {
    Const(f32),
    Slot(usize),
}

impl FloatParam {
    #[inline]
    pub(crate) fn get(&self, q: &Query) -> f32 {
        match *self {
            FloatParam::Const(v) => v,
            FloatParam::Slot(i) => slot4(q, i).x,
        }
    }
}

#[inline]
fn slot4(q: &Query, i: usize) -> Vec4 {
    match q.slots.get(i * MAX_CHANNELS..(i + 1) * MAX_CHANNELS) {
        Some(s) => Vec4::new(s[0], s[1], s[2], s[3]),
        None => Vec4::ZERO,
    }
}

fn interpolate(xs: &[f32], ys: &[f32], x: f32) -> f32 {
    if !x.is_finite() {
        return 0.0;
    }
    let i = xs.partition_point(|&v| v <= x);
    if i == 0 {
        return ys[0];
    }
    if i == xs.len() {
        return ys[xs.len() - 1];
    }
    let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
    ys[i - 1] + t * (ys[i] - ys[i - 1])
}

/// One field of a model, declared once: its name, how a host renderer
/// passes it, its type, default, range and meaning as the docs show them.
/// The parser rejects fields not declared here and takes a missing field's
/// default and a number's range from here, the docs' model table is made
/// from these declarations, and the C ABI hands them to hosts
/// (`lamina_model_field`), from which the Mitsuba plugin reads its
/// properties.
#[derive(Clone, Copy, Debug)]
pub struct FieldDoc {
    pub name: &'static str,
    pub host: Host,
    pub ty: &'static str,
    /// What the docs show; where it is a value (a number, `true`/`false`,
    /// a quoted name) it is also the parser's default.
    pub default: &'static str,
    pub doc: &'static str,
    /// The values a number (or each channel of a spectrum) may take.
    pub range: Range,
    /// The names an option (`Host::Choice`) accepts, lower-case.
    pub options: &'static [&'static str],
}

/// How a host renderer passes a field (the C ABI's `lamina_field_kind`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Host {
    /// A spectrum in [0, 1] per channel that may vary over the surface
    /// (a texture: a constant, or a slot).
    Texture,
    /// A spectrum ≥ 0 without the upper bound that may vary (σa).
    UnboundedTexture,
    /// A number that may vary over the surface (a scalar texture).
    ScalarTexture,
    /// A plain number.
    Number,
    Bool,
    /// An option name, case-insensitive.
    Choice,
    /// A string taken verbatim.
    Text,
    /// An index of refraction: a number or a name the host may resolve.
    Ior,
    /// As `Ior`, and the host passes it always, resolving its documented
    /// default name itself (a coat's int_ior and ext_ior).
    CoatIor,
    /// A conductor: `material` (a name the host may resolve) or `eta` and
    /// `k` (spectra ≥ 0, may vary).
    Conductor,
    /// The material under a coating (a nested BSDF).
    Base,
    /// An index into the host's list of external BSDFs.
    Index,
}

/// The documentation of one model: its JSON `type`, which is also its
/// Mitsuba plugin name, and its fields.
#[derive(Clone, Copy, Debug)]
pub struct ModelDoc {
    pub name: &'static str,
    pub summary: &'static str,
    pub fields: &'static [FieldDoc],
}

impl ModelDoc {
    /// Whether a scene can name this model (all but `external`, which stands
    /// for a BSDF of the host): each such model is a Mitsuba plugin.
    pub fn is_plugin(&self) -> bool {
        !self.fields.iter().any(|f| f.host == Host::Index)
    }
}

/// A field of range [`Range::NonNeg`] (a number's usual range; see [`FieldDoc::unit`]).
pub(crate) const fn field(
    host: Host,
    name: &'static str,
    ty: &'static str,
    default: &'static str,
    doc: &'static str,
) -> FieldDoc {
    FieldDoc { name, host, ty, default, doc, range: Range::NonNeg, options: &[] }
}

impl FieldDoc {
    /// The same field with values in [0, 1].
    pub(crate) const fn unit(self) -> FieldDoc {
        FieldDoc { range: Range::Unit, ..self }
    }
    /// The same field accepting the names `options` (an option's).
    pub(crate) const fn options(self, options: &'static [&'static str]) -> FieldDoc {
        FieldDoc { options, ..self }
    }
}

/// A model bound to the values of one query: pure maths, static dispatch.
/// A stack's bound layers live in an array on the caller's stack, sized by
/// the layer count (no allocation per query, nothing copied out).
pub(crate) enum Bound<'a> {
    Leaf(Leaf<'a>),
    Stack {
        layers: &'a [Layer<'a>],
        base: Leaf<'a>,
        sampling: Sampling,
        form: Form,
        reference: Option<Reference>,
        diffuse: Option<&'a StackDiffuse>,
        /// Each level's albedo estimate (empty: computed where needed).
        albedos: &'a [Spectrum],
    },
}

macro_rules! dispatch {
    ($self:expr, $b:ident => $e:expr) => {
        match $self {
            Bound::Leaf($b) => $e,
            Bound::Stack { layers, base, sampling, form, reference: None, diffuse, albedos } => {
                let diffuse = diffuse.map_or(Diffuse::Closed, Diffuse::Tabulated);
                let $b =
                    Stack { layers, base, sampling: *sampling, form: *form, diffuse, albedos, blur: 0.0, above: None };
                $e
            }
            Bound::Stack { layers, base, sampling, reference: Some(r), .. } => {
                let $b =
                    RandomWalk { seed: r.seed, ..RandomWalk::new(layers, base, r.nsamples, r.max_depth, *sampling) };
                $e
            }
        }
    };
}

/// A bound model's `eval_pdf_sample` for a valid wi: the parts whose inputs
/// are valid (wo a unit vector, the random numbers finite), zeros and no
/// sample for the others.
macro_rules! fused {
    ($m:expr, $ctx:expr, $wi:expr, $wo:expr, $u1:expr, $u2:expr, $valid:expr) => {
        match ($valid & VALID_WO != 0, $valid & VALID_U != 0) {
            (true, true) => $m.eval_pdf_sample($ctx, $wi, $wo, $u1, $u2),
            (true, false) => ($m.eval_pdf($ctx, $wi, $wo), None),
            (false, true) => ((Spectrum::ZERO, 0.0), $m.sample($ctx, $wi, $u1, $u2)),
            (false, false) => ((Spectrum::ZERO, 0.0), None),
        }
    };
}

/// Evaluate `$e` with `$b` bound to a prebound model (the coat kernel for
/// the queries it handles), else evaluate `$general`: the hot path of a
/// query, small enough to inline into the caller (the C ABI), the binding
/// of the general path kept out of line (`Material::general_*`).
macro_rules! with_prebound {
    ($m:expr, $q:expr, $ctx:expr, $b:ident => $e:expr, else $general:expr) => {
        match &$m.prebound {
            Prebound::Leaf($b) => $e,
            Prebound::CoatLambert(k) if k.handles($ctx) => {
                let at = k.at($q);
                let $b = &at;
                $e
            }
            _ => $general,
        }
    };
}

/// Evaluate `$e` with `$b` the `torrancesparrow` of description `$d` bound
/// to query `$q`, its distribution matched once: [`TorranceSparrowDesc::bind_as`],
/// the values of [`bind_leaf`] without building a `Leaf` and matching it
/// again.
macro_rules! with_varying_ts {
    ($d:expr, $q:expr, $b:ident => $e:expr) => {
        match $d.distribution {
            MicrofacetKind::Ggx => {
                let $b = &$d.bind_as::<Ggx>($q);
                $e
            }
            MicrofacetKind::Beckmann => {
                let $b = &$d.bind_as::<Beckmann>($q);
                $e
            }
            MicrofacetKind::Gaussian => {
                let $b = &$d.bind_as::<Gaussian>($q);
                $e
            }
        }
    };
}

/// Evaluate `$e` with `$b` bound to the material's model for query `$q`
/// without a prebound model on the hot path: the two-coat kernel (itself
/// out of line, [`Coat2Lambert::with_at`]) for the queries it handles, a
/// single model bound directly (its code inlined here), a stack through
/// [`Material::with_bound`].
macro_rules! with_general {
    ($m:expr, $q:expr, $ctx:expr, $b:ident => $e:expr) => {
        match (&$m.prebound, &$m.model) {
            (Prebound::Coat2Lambert(k), _) if k.handles($ctx) => k.with_at($q, |$b| $e),
            (_, Model::Stack(_)) => $m.with_bound($q, |bound| dispatch!(bound, $b => $e)),
            (_, leaf) => {
                let $b = bind_leaf(leaf, $q);
                $e
            }
        }
    };
}

/// A model bound once when the material is created, so that its queries
/// skip the binding: a single model whose parameters are all constants (RGB
/// mode, no slots, not an external BSDF), or the specialised kernel of one
/// rough coat of constant parameters over Lambert ([`CoatLambert`]) or of
/// two in the physical form ([`Coat2Lambert`]; in both the base's
/// reflectance may be a slot or a spectral table). A `torrancesparrow`
/// whose values vary (slots, or any spectral material, whose spectra depend
/// on the query's wavelengths) keeps its description, bound per query
/// with its distribution known (no `Leaf` built and matched again).
// The leaf stays inline: queries read it without following a pointer.
// The tag is a byte of its own: folded into the leaf's (a 16-byte niche),
// every query decoded it in a 128-bit comparison (docs/bench.md).
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
#[repr(u8)]
enum Prebound {
    None,
    Leaf(Leaf<'static>),
    CoatLambert(Box<CoatLambert>),
    Coat2Lambert(Box<Coat2Lambert>),
    TorranceSparrow(TorranceSparrowDesc),
}

impl Prebound {
    fn of(model: &Model, color: ColorMode, slot_count: usize) -> Self {
        match model {
            // The kernel reads a varying base reflectance per query itself.
            Model::Stack(s) => match s.coat_lambert() {
                Some(k) => Self::CoatLambert(Box::new(k)),
                None => s.coat2_lambert().map_or(Self::None, |k| Self::Coat2Lambert(Box::new(k))),
            },
            Model::TorranceSparrow(d) if slot_count > 0 || color != ColorMode::Rgb => Self::TorranceSparrow(d.clone()),
            _ if slot_count > 0 => Self::None,
            // Tabulated spectra depend on the query's wavelengths.
            _ if color != ColorMode::Rgb => Self::None,
            // Every registered single model owns its bound values; the
            // external BSDF (`None` here) borrows the material.
            m => bind_owned(m, &Query::RGB).map_or(Self::None, Self::Leaf),
        }
    }

    fn heap_bytes(&self) -> usize {
        match self {
            Prebound::CoatLambert(k) => std::mem::size_of::<CoatLambert>() + k.heap_bytes(),
            Prebound::Coat2Lambert(k) => std::mem::size_of::<Coat2Lambert>() + k.heap_bytes(),
            Prebound::TorranceSparrow(d) => d.heap_bytes(),
            _ => 0,
        }
    }
}

/// The prebound value is a function of the model and the colour mode, which
/// the material's equality compares.
impl PartialEq for Prebound {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

// SAFETY: a Prebound never holds `Leaf::External` (the only variant with a
// raw pointer, see `Prebound::of`); every other value is plain data (a
// torrancesparrow description owns its values).
unsafe impl Send for Prebound {}
unsafe impl Sync for Prebound {}

/// An immutable, thread-safe material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    model: Model,
    prebound: Prebound,
    color: ColorMode,
    flags: u32,
    components: Vec<u32>,
    slot_count: usize,
    warnings: Vec<String>,
}

/// Largest number of slots a material may declare.
pub const MAX_SLOTS: usize = 64;

impl Material {
    /// The same material with every query taking the general path (tests
    /// compare the prebound kernels with it).
    #[doc(hidden)]
    pub fn without_prebinding(mut self) -> Self {
        self.prebound = Prebound::None;
        self
    }

    /// Parse a JSON description (see [`MODELS`] for the fields).
    pub fn from_json(text: &str, color: ColorMode) -> Result<Self, ParamError> {
        Self::from_json_with_externals(text, color, &[])
    }

    /// Parse a description whose `{"type": "external", "index": i}` bases
    /// refer to `externals[i]` (BSDFs of the host renderer).
    pub fn from_json_with_externals(text: &str, color: ColorMode, externals: &[External]) -> Result<Self, ParamError> {
        let value: Value = serde_json::from_str(text).map_err(|e| ParamError {
            field: String::new(),
            message: format!("malformed JSON: {e}"),
            kind: ErrorKind::Structure,
        })?;
        Self::from_value_with_externals(&value, color, externals)
    }

    pub fn from_value(value: &Value, color: ColorMode) -> Result<Self, ParamError> {
        Self::from_value_with_externals(value, color, &[])
    }

    pub fn from_value_with_externals(
        value: &Value,
        color: ColorMode,
        externals: &[External],
    ) -> Result<Self, ParamError> {
        let mut p = Parser { color, max_slot: None, externals, warnings: Vec::new() };
        let mut model = p.model(value, "")?;
        let slot_count = p.max_slot.map_or(0, |m| m + 1);
        if let Model::Stack(s) = &mut model {
            s.add_coats();
            if slot_count == 0 {
                // (The widening first: the trapped light is measured
                // against the closed form the material evaluates.)
                s.add_blurred();
                s.add_trapped(color);
            }
        }
        let components = components_of(&model);
        let flags = components.iter().fold(0, |a, f| a | f);
        let prebound = Prebound::of(&model, color, slot_count);
        Ok(Self { model, prebound, color, flags, components, slot_count, warnings: p.warnings })
    }

    /// A material of a parsed model without slots, on the general path
    /// (what a stack's tables are measured with while it is built).
    pub(crate) fn from_model(model: Model, color: ColorMode) -> Self {
        let components = components_of(&model);
        let flags = components.iter().fold(0, |a, f| a | f);
        Self { model, prebound: Prebound::None, color, flags, components, slot_count: 0, warnings: Vec::new() }
    }

    pub(crate) fn model_ref(&self) -> &Model {
        &self.model
    }

    /// The model, to take a table out in a test (a stack binds per query,
    /// so nothing prebound goes stale).
    #[cfg(test)]
    pub(crate) fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// Union of the lobe flags (Mitsuba's `BSDFFlags` bits).
    pub fn flags(&self) -> u32 {
        self.flags
    }

    /// Flags of each component.
    pub fn components(&self) -> &[u32] {
        &self.components
    }

    /// Parameters that are valid but make the model physically implausible
    /// (a reflectance above 1 lets a surface reflect more than it receives).
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Number of slots a query must supply.
    pub fn slot_count(&self) -> usize {
        self.slot_count
    }

    pub fn color_mode(&self) -> ColorMode {
        self.color
    }

    /// The JSON `type` of the material.
    pub fn type_name(&self) -> &'static str {
        type_name_of(&self.model)
    }

    /// Number of coating layers (0 for a single model).
    pub fn layer_count(&self) -> usize {
        match &self.model {
            Model::Stack(s) => s.layers.len(),
            _ => 0,
        }
    }

    /// The same material with its random-walk reference (`mode = "reference"`)
    /// drawing other random numbers: different seeds give independent
    /// estimates of the same value (a closed form is returned unchanged).
    pub fn with_walk_seed(mut self, seed: u64) -> Self {
        if let Model::Stack(StackDesc { reference: Some(r), .. }) = &mut self.model {
            r.seed = seed;
        }
        self
    }

    /// Bytes the material owns on the heap: its layer list, interface tables,
    /// base, lobes, tabulated spectra and component flags. Its whole footprint
    /// is `size_of::<Material>()` plus this.
    pub fn heap_bytes(&self) -> usize {
        self.components.capacity() * std::mem::size_of::<u32>()
            + heap_bytes_of(&self.model)
            + self.prebound.heap_bytes()
    }

    /// Bind the material for one query and hand the bound model to `f`.
    #[inline]
    fn with_bound<R>(&self, q: &Query, f: impl FnOnce(&Bound) -> R) -> R {
        match &self.model {
            Model::Stack(s) => match s.layers.len() {
                1 => s.bind::<1, R>(q, f),
                2 => s.bind::<2, R>(q, f),
                3 | 4 => s.bind::<4, R>(q, f),
                _ => s.bind::<MAX_LAYERS, R>(q, f),
            },
            leaf => f(&Bound::Leaf(bind_leaf(leaf, q))),
        }
    }

    /// f · |cos θo|. Invalid directions (NaN, Inf, or length off 1 by more
    /// than 1e-3) and non-finite results give zero.
    #[inline]
    pub fn eval(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> Spectrum {
        if units(wi, wo) != VALID_WI | VALID_WO {
            return Spectrum::ZERO;
        }
        finite_or_zero(with_prebound!(self, q, ctx, m => m.eval(ctx, wi, wo), else self.general_eval(ctx, q, wi, wo)))
    }

    #[inline]
    pub fn pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> f32 {
        if units(wi, wo) != VALID_WI | VALID_WO {
            return 0.0;
        }
        let p = with_prebound!(self, q, ctx, m => m.pdf(ctx, wi, wo), else self.general_pdf(ctx, q, wi, wo));
        if p.is_finite() && p > 0.0 {
            p
        } else {
            0.0
        }
    }

    #[inline]
    pub fn eval_pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if units(wi, wo) != VALID_WI | VALID_WO {
            return (Spectrum::ZERO, 0.0);
        }
        clean_eval_pdf(
            with_prebound!(self, q, ctx, m => m.eval_pdf(ctx, wi, wo), else self.general_eval_pdf(ctx, q, wi, wo)),
        )
    }

    /// `eval_pdf(wi, wo)` and `sample(wi, u1, u2)` of one query (a
    /// renderer's path vertex: the light connection and the continuation),
    /// bound once; the values of the two calls. Its prebound match has the
    /// varying torrancesparrow's arm (out of line) beside the kernels'
    /// (inlined): see the general path's functions below.
    #[inline]
    pub fn eval_pdf_sample(
        &self,
        ctx: &Context,
        q: &Query,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
    ) -> ((Spectrum, f32), Option<Sample>) {
        let valid = validity(wi, wo, u1, u2);
        if valid & VALID_WI == 0 {
            return ((Spectrum::ZERO, 0.0), None);
        }
        let (e, s) = match &self.prebound {
            Prebound::Leaf(m) => fused!(m, ctx, wi, wo, u1, u2, valid),
            Prebound::CoatLambert(k) if k.handles(ctx) => {
                let at = k.at(q);
                fused!(&at, ctx, wi, wo, u1, u2, valid)
            }
            Prebound::TorranceSparrow(d) => self.varying_eval_pdf_sample(d, ctx, q, wi, wo, u1, u2, valid),
            _ => self.bound_eval_pdf_sample(ctx, q, wi, wo, u1, u2, valid),
        };
        (clean_eval_pdf(e), clean_sample(s))
    }

    /// Sample `wo`; `None` when no direction could be drawn (including
    /// invalid input and non-finite results).
    #[inline]
    pub fn sample(&self, ctx: &Context, q: &Query, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if !unit(wi) || !finite_u(u1, u2) {
            return None;
        }
        clean_sample(
            with_prebound!(self, q, ctx, m => m.sample(ctx, wi, u1, u2), else self.general_sample(ctx, q, wi, u1, u2)),
        )
    }

    // A varying torrancesparrow's queries, each a small function without
    // the stack's binding (bound in the general path's functions, beside
    // it: 21 instructions a vertex more; docs/bench.md).

    #[inline(never)]
    fn varying_eval(&self, d: &TorranceSparrowDesc, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> Spectrum {
        with_varying_ts!(d, q, m => m.eval(ctx, wi, wo))
    }

    #[inline(never)]
    fn varying_pdf(&self, d: &TorranceSparrowDesc, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> f32 {
        with_varying_ts!(d, q, m => m.pdf(ctx, wi, wo))
    }

    #[inline(never)]
    fn varying_eval_pdf(
        &self,
        d: &TorranceSparrowDesc,
        ctx: &Context,
        q: &Query,
        wi: Vec3,
        wo: Vec3,
    ) -> (Spectrum, f32) {
        with_varying_ts!(d, q, m => m.eval_pdf(ctx, wi, wo))
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn varying_eval_pdf_sample(
        &self,
        d: &TorranceSparrowDesc,
        ctx: &Context,
        q: &Query,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
        valid: u32,
    ) -> ((Spectrum, f32), Option<Sample>) {
        with_varying_ts!(d, q, m => fused!(m, ctx, wi, wo, u1, u2, valid))
    }

    #[inline(never)]
    fn varying_sample(
        &self,
        d: &TorranceSparrowDesc,
        ctx: &Context,
        q: &Query,
        wi: Vec3,
        u1: f32,
        u2: Vec2,
    ) -> Option<Sample> {
        with_varying_ts!(d, q, m => m.sample(ctx, wi, u1, u2))
    }

    // The general path of each query (no prebound model for it): a varying
    // torrancesparrow (`varying_*`) or the general binding (`bound_*`),
    // each out of line. The test is here, not among the prebound path's
    // arms: there, inlined into the C ABI, it cost the coat over Lambert
    // 25 instructions a vertex (docs/bench.md). The path vertex's query,
    // `eval_pdf_sample`, is the exception: its prebound match calls
    // `varying_eval_pdf_sample` directly, one out-of-line level less, and
    // that cost nothing but saved (torrancesparrow 672.3 -> 664.4 a vertex
    // in RGB, 1,149.5 -> 1,135.5 in spectral; the coat 777.9 -> 763.6 and
    // 872.1 -> 857.9).

    #[inline(never)]
    fn general_eval(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> Spectrum {
        match &self.prebound {
            Prebound::TorranceSparrow(d) => self.varying_eval(d, ctx, q, wi, wo),
            _ => self.bound_eval(ctx, q, wi, wo),
        }
    }

    #[inline(never)]
    fn general_pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> f32 {
        match &self.prebound {
            Prebound::TorranceSparrow(d) => self.varying_pdf(d, ctx, q, wi, wo),
            _ => self.bound_pdf(ctx, q, wi, wo),
        }
    }

    #[inline(never)]
    fn general_eval_pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        match &self.prebound {
            Prebound::TorranceSparrow(d) => self.varying_eval_pdf(d, ctx, q, wi, wo),
            _ => self.bound_eval_pdf(ctx, q, wi, wo),
        }
    }

    #[inline(never)]
    fn general_sample(&self, ctx: &Context, q: &Query, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        match &self.prebound {
            Prebound::TorranceSparrow(d) => self.varying_sample(d, ctx, q, wi, u1, u2),
            _ => self.bound_sample(ctx, q, wi, u1, u2),
        }
    }

    // The general path of each query (no prebound model for it) past a
    // varying torrancesparrow, out of line: the prebound path above
    // inlines into its caller (the C ABI) without the stack's binding, its
    // stack arrays and their code.

    #[inline(never)]
    fn bound_eval(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> Spectrum {
        with_general!(self, q, ctx, m => m.eval(ctx, wi, wo))
    }

    #[inline(never)]
    fn bound_pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> f32 {
        with_general!(self, q, ctx, m => m.pdf(ctx, wi, wo))
    }

    #[inline(never)]
    fn bound_eval_pdf(&self, ctx: &Context, q: &Query, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        with_general!(self, q, ctx, m => m.eval_pdf(ctx, wi, wo))
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn bound_eval_pdf_sample(
        &self,
        ctx: &Context,
        q: &Query,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
        valid: u32,
    ) -> ((Spectrum, f32), Option<Sample>) {
        with_general!(self, q, ctx, m => fused!(m, ctx, wi, wo, u1, u2, valid))
    }

    #[inline(never)]
    fn bound_sample(&self, ctx: &Context, q: &Query, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        with_general!(self, q, ctx, m => m.sample(ctx, wi, u1, u2))
    }
}

/// Non-finite values become zero, non-finite or negative pdfs zero.
#[inline]
fn clean_eval_pdf((v, p): (Spectrum, f32)) -> (Spectrum, f32) {
    (finite_or_zero(v), sane_nonneg(p))
}

/// A sample with a non-finite weight channel zeroed; none without a
/// positive finite pdf and a finite direction.
#[inline]
fn clean_sample(s: Option<Sample>) -> Option<Sample> {
    let mut s = s?;
    s.weight = finite_or_zero(s.weight);
    // The direction and the pdf tested in one vector comparison: finite,
    // and the pdf positive (NaN fails every comparison).
    let ok = finite_lanes(s.wo.extend(s.pdf)) && s.pdf > 0.0;
    ok.then_some(s)
}

/// Whether the random numbers are finite, in one comparison: x − x is 0
/// for a finite x and NaN for an infinite or NaN one (three `is_finite`
/// tests compiled to three classifications of the bits).
// x − x is the point: it is not 0 for infinite and NaN x.
#[allow(clippy::eq_op)]
#[inline]
fn finite_u(u1: f32, u2: Vec2) -> bool {
    (u1 - u1) + (u2.x - u2.x) + (u2.y - u2.y) == 0.0
}

/// [`validity`]'s bits: wi and wo unit vectors ([`unit`]), the random
/// numbers finite ([`finite_u`]).
const VALID_WI: u32 = 1;
const VALID_WO: u32 = 2;
const VALID_U: u32 = 4;

/// The checks of a path vertex's query at once: [`unit`] of wi and of wo
/// as two lanes of one vector computation (their sums of squares in
/// `unit`'s order, so the same tests to the bit; two scalar tests were
/// about 20 instructions), and [`finite_u`].
#[inline(always)]
fn validity(wi: Vec3, wo: Vec3, u1: f32, u2: Vec2) -> u32 {
    units(wi, wo) | if finite_u(u1, u2) { VALID_U } else { 0 }
}

/// [`unit`] of wi and of wo ([`VALID_WI`], [`VALID_WO`]) as two lanes of
/// one vector computation.
#[inline(always)]
fn units(wi: Vec3, wo: Vec3) -> u32 {
    let x = Vec4::new(wi.x, wo.x, 0.0, 0.0);
    let y = Vec4::new(wi.y, wo.y, 0.0, 0.0);
    let z = Vec4::new(wi.z, wo.z, 0.0, 0.0);
    ((x * x + y * y + z * z) - Vec4::ONE).abs().cmple(Vec4::splat(2e-3)).bitmask() & (VALID_WI | VALID_WO)
}

/// Unit length to 2e-3 (NaN and infinite components fail the comparison).
#[inline]
fn unit(w: Vec3) -> bool {
    (w.length_squared() - 1.0).abs() <= 2e-3
}

/// Non-finite channels become zero (channels a query does not use, e.g. the
/// fourth in RGB mode, may hold anything).
#[inline]
fn finite_or_zero(s: Spectrum) -> Spectrum {
    Vec4::select(s.is_finite_mask(), s, Vec4::ZERO)
}

/// `v` where it is positive and finite, else 0: tested as a vector lane
/// (`v.is_finite() && v > 0.0`, and two scalar comparisons too, compiled to
/// a classification of its bits, about 13 instructions per value bound).
#[inline]
pub(crate) fn sane_nonneg(v: f32) -> f32 {
    let pv = Vec4::splat(v);
    Vec4::select(positive_finite_lanes(pv), pv, Vec4::ZERO).x
}

/// The lanes of `v` that are positive and finite (NaN fails both
/// comparisons): the vector form of `x > 0.0 && x.is_finite()`, whose
/// scalar forms compile to a classification of the bits.
#[inline(always)]
pub(crate) fn positive_finite_lanes(v: Vec4) -> glam::BVec4A {
    v.cmpgt(Vec4::ZERO) & v.cmplt(Vec4::splat(f32::INFINITY))
}

/// Whether every lane of `v` is finite, as one vector comparison (the
/// scalar `is_finite` tests compile to classifications of their bits).
#[inline(always)]
pub(crate) fn finite_lanes(v: Vec4) -> bool {
    v.abs().cmplt(Vec4::splat(f32::INFINITY)).all()
}

/// The parser's state: the colour mode, the slots seen so far, the host's
/// external BSDFs and the warnings.
pub(crate) struct Parser<'e> {
    pub(crate) color: ColorMode,
    max_slot: Option<usize>,
    pub(crate) externals: &'e [External],
    warnings: Vec<String>,
}

/// The fields of one JSON object, checked against their declarations: a
/// missing field takes its declared default, a number its declared range.
/// An accessor asked for a field that is not declared, or for the default of
/// a field whose declared default is not a value (`—`, `required`, prose),
/// panics: a mistake in the model's code, which the tests of every model at
/// its defaults catch; such fields are read with the `_or` accessors.
pub(crate) struct Fields<'a> {
    obj: &'a Map<String, Value>,
    pub(crate) prefix: String,
    decl: &'static [FieldDoc],
}

impl<'a> Fields<'a> {
    /// The fields `obj` (at path `prefix`) declared by `decl`: rejects any
    /// other field, naming `what` and the declared ones. `typed`: `obj` is
    /// a material, `what` its type, and `type` is not a field.
    pub(crate) fn new(
        obj: &'a Map<String, Value>,
        prefix: String,
        decl: &'static [FieldDoc],
        what: &str,
        typed: bool,
    ) -> Result<Self, ParamError> {
        for key in obj.keys() {
            let declared = decl.iter().any(|f| f.name == key) || (typed && key == "type");
            if !declared {
                return structure_err(
                    &format!("{prefix}{key}"),
                    format!(
                        "unknown field of {} (fields: {})",
                        if typed { format!("\"{what}\"") } else { what.to_string() },
                        decl.iter().map(|f| f.name).collect::<Vec<_>>().join(", ")
                    ),
                );
            }
        }
        Ok(Self { obj, prefix, decl })
    }
    pub(crate) fn path(&self, name: &str) -> String {
        format!("{}{name}", self.prefix)
    }
    pub(crate) fn get(&self, name: &str) -> Option<&'a Value> {
        self.obj.get(name)
    }
    pub(crate) fn has(&self, name: &str) -> bool {
        self.obj.contains_key(name)
    }
    fn decl(&self, name: &str) -> &'static FieldDoc {
        self.decl.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("field {name} is not declared"))
    }
    /// The declared default of `name` as text (a quoted name without its quotes).
    fn default_str(&self, name: &str) -> &'static str {
        let d = self.decl(name).default;
        d.strip_prefix('"').and_then(|d| d.strip_suffix('"')).unwrap_or(d)
    }
    /// The declared default of `name`, parsed.
    pub(crate) fn default<T: std::str::FromStr>(&self, name: &str) -> T {
        self.default_str(name).parse().unwrap_or_else(|_| {
            panic!(
                "the declared default of {name} ({}) is not a value: read it with an _or accessor",
                self.decl(name).default
            )
        })
    }
    /// The declared range of `name`.
    pub(crate) fn range(&self, name: &str) -> Range {
        self.decl(name).range
    }
    /// A string (lower-cased), by default the declared one.
    pub(crate) fn string(&self, name: &str) -> Result<String, ParamError> {
        self.string_or(name, self.default_str(name))
    }
    pub(crate) fn string_or(&self, name: &str, default: &str) -> Result<String, ParamError> {
        match self.get(name) {
            None => Ok(default.to_string()),
            Some(Value::String(s)) => Ok(s.to_ascii_lowercase()),
            Some(v) => err(&self.path(name), format!("expected a string, got {v}")),
        }
    }
    /// An option: a string (lower-cased) that must be one of the field's
    /// declared options; by default the declared one.
    pub(crate) fn choice(&self, name: &str) -> Result<String, ParamError> {
        self.choice_or(name, self.default_str(name))
    }
    pub(crate) fn choice_or(&self, name: &str, default: &str) -> Result<String, ParamError> {
        let allowed = self.decl(name).options;
        assert!(!allowed.is_empty(), "option {name} declares no options");
        let v = self.string_or(name, default)?;
        if allowed.contains(&v.as_str()) {
            Ok(v)
        } else {
            err(&self.path(name), format!("unknown {name} \"{v}\" (allowed: {})", allowed.join(", ")))
        }
    }

    /// An integer in 1..=max.
    pub(crate) fn count(&self, name: &str, max: u32) -> Result<u32, ParamError> {
        match self.get(name) {
            None => Ok(self.default(name)),
            Some(v) => match v.as_f64() {
                Some(x) if x.fract() == 0.0 && x >= 1.0 && x <= max as f64 => Ok(x as u32),
                _ => err(&self.path(name), format!("must be an integer in 1..={max} (got {v})")),
            },
        }
    }

    /// A plain number in its declared range (not a slot).
    pub(crate) fn number(&self, name: &str) -> Result<f32, ParamError> {
        match self.get(name) {
            None => Ok(self.default(name)),
            Some(Value::Number(n)) => {
                let t = n.as_f64().unwrap_or(f64::NAN) as f32;
                self.range(name).check(&self.path(name), t)?;
                Ok(t)
            }
            Some(v) => err(&self.path(name), format!("expected a number, got {v}")),
        }
    }

    pub(crate) fn bool(&self, name: &str) -> Result<bool, ParamError> {
        match self.get(name) {
            None => Ok(self.default(name)),
            Some(Value::Bool(b)) => Ok(*b),
            Some(v) => err(&self.path(name), format!("expected true or false, got {v}")),
        }
    }
    /// A refractive index: a positive number or a name from [`ior`]; by
    /// default the declared one (a name).
    pub(crate) fn ior(&self, name: &str) -> Result<f32, ParamError> {
        let d = self.default_str(name);
        let default = ior::lookup(d).unwrap_or_else(|| panic!("the declared default of {name} ({d}) is not an IOR"));
        self.ior_or(name, default)
    }
    pub(crate) fn ior_or(&self, name: &str, default: f32) -> Result<f32, ParamError> {
        let v = match self.get(name) {
            None => default,
            Some(Value::String(s)) => ior::lookup(s).ok_or_else(|| ParamError {
                field: self.path(name),
                message: format!("unknown IOR name \"{s}\" (known: {})", ior::names().collect::<Vec<_>>().join(", ")),
                kind: ErrorKind::Value,
            })?,
            Some(Value::Number(n)) => n.as_f64().unwrap_or(f64::NAN) as f32,
            Some(v) => return err(&self.path(name), format!("expected a number or an IOR name, got {v}")),
        };
        if !(v.is_finite() && v > 0.0) {
            return err(&self.path(name), format!("must be a finite number > 0 (got {v})"));
        }
        Ok(v)
    }
}

impl Parser<'_> {
    /// Parse a material (`prefix`: the dotted path of a nested one, e.g. `base.`).
    pub(crate) fn model(&mut self, value: &Value, prefix: &str) -> Result<Model, ParamError> {
        let obj = match value {
            Value::Object(o) => o,
            _ => return structure_err(prefix.trim_end_matches('.'), "a material must be a JSON object"),
        };
        let ty = match obj.get("type") {
            Some(Value::String(s)) => s.as_str(),
            Some(_) => return structure_err(&format!("{prefix}type"), "must be a string"),
            None => return structure_err(&format!("{prefix}type"), "missing (the model name, e.g. \"lambert\")"),
        };
        let doc = MODELS.iter().find(|m| m.name == ty).ok_or_else(|| ParamError {
            field: format!("{prefix}type"),
            message: format!(
                "unknown model \"{ty}\" (known: {})",
                MODELS.iter().map(|m| m.name).collect::<Vec<_>>().join(", ")
            ),
            kind: ErrorKind::Structure,
        })?;
        let f = Fields::new(obj, prefix.to_string(), doc.fields, ty, true)?;
        crate::models::parse(self, &f, ty)
    }

    /// A conductor's complex IOR (eta, k); named conductors are resolved by
    /// the Mitsuba plugin, so here only "none" (a perfect mirror) is known.
    pub(crate) fn conductor(&mut self, f: &Fields) -> Result<(SpecParam, SpecParam), ParamError> {
        let material = f.string("material")?;
        if material != "none" {
            if f.has("eta") || f.has("k") {
                return err(&f.path("material"), "give either eta/k or material, not both");
            }
            return err(
                &f.path("material"),
                format!("named conductor \"{material}\" is not available through the C ABI yet; give eta and k (the Mitsuba plugin accepts every Mitsuba material name)"),
            );
        }
        Ok((self.spectrum(f, "eta")?, self.spectrum(f, "k")?))
    }

    /// `alpha`, or `alpha_u` and `alpha_v` (declared without a default:
    /// each takes alpha's).
    pub(crate) fn roughness(&mut self, f: &Fields) -> Result<(FloatParam, FloatParam), ParamError> {
        let (hu, hv) = (f.has("alpha_u"), f.has("alpha_v"));
        if hu || hv {
            if f.has("alpha") {
                return err(&f.path("alpha"), "give either alpha or alpha_u/alpha_v, not both");
            }
            if !(hu && hv) {
                return err(
                    &f.path(if hu { "alpha_v" } else { "alpha_u" }),
                    "alpha_u and alpha_v must be given together",
                );
            }
            let a: f32 = f.default("alpha");
            Ok((self.float_or(f, "alpha_u", a)?, self.float_or(f, "alpha_v", a)?))
        } else {
            let a = self.float(f, "alpha")?;
            Ok((a, a))
        }
    }

    fn slot(&mut self, field: &str, v: &Value) -> Result<usize, ParamError> {
        let i = v.as_u64().filter(|&i| (i as usize) < MAX_SLOTS).ok_or_else(|| ParamError {
            field: field.to_string(),
            message: format!("slot must be an integer in 0..{MAX_SLOTS} (got {v})"),
            kind: ErrorKind::Value,
        })? as usize;
        self.max_slot = Some(self.max_slot.map_or(i, |m| m.max(i)));
        Ok(i)
    }

    /// A number or a slot, by default the declared one.
    pub(crate) fn float(&mut self, f: &Fields, name: &str) -> Result<FloatParam, ParamError> {
        self.float_or(f, name, f.default(name))
    }

    pub(crate) fn float_or(&mut self, f: &Fields, name: &str, default: f32) -> Result<FloatParam, ParamError> {
        let path = f.path(name);
        let range = f.range(name);
        match f.get(name) {
            None => Ok(FloatParam::Const(default)),
            Some(Value::Number(n)) => {
                let v = n.as_f64().unwrap_or(f64::NAN) as f32;
                range.check(&path, v)?;
                Ok(FloatParam::Const(v))
            }
            Some(Value::Object(o)) if o.len() == 1 && o.contains_key("slot") => {
                Ok(FloatParam::Slot(self.slot(&format!("{path}.slot"), &o["slot"])?))
            }
            Some(v) => err(&path, format!("expected a number or {{\"slot\": n}}, got {v}")),
        }
    }

    /// A spectrum (a number, an RGB triple, a slot or a table), by default
    /// the declared number.
    pub(crate) fn spectrum(&mut self, f: &Fields, name: &str) -> Result<SpecParam, ParamError> {
        let p = self.spectrum_value(f, name, f.default(name), f.range(name))?;
        let albedo_like = name.ends_with("reflectance") || name.ends_with("transmittance") || name == "color";
        let above_one = match &p {
            SpecParam::Const(v) => v.max_element() > 1.0,
            SpecParam::Table { values, .. } => values.iter().any(|&v| v > 1.0),
            SpecParam::Slot(_) => false,
        };
        if albedo_like && above_one {
            self.warnings.push(format!(
                "'{}' exceeds 1: the surface may reflect more light than it receives (energy is not conserved)",
                f.path(name)
            ));
        }
        Ok(p)
    }

    fn spectrum_value(&mut self, f: &Fields, name: &str, default: f32, range: Range) -> Result<SpecParam, ParamError> {
        let path = f.path(name);
        let number = |v: &Value| -> Result<f32, ParamError> {
            let x = v.as_f64().map(|x| x as f32).ok_or_else(|| ParamError {
                field: path.clone(),
                message: format!("expected a number, got {v}"),
                kind: ErrorKind::Value,
            })?;
            range.check(&path, x)?;
            Ok(x)
        };
        match f.get(name) {
            None => Ok(SpecParam::Const(Vec4::splat(default))),
            Some(v @ Value::Number(_)) => Ok(SpecParam::Const(Vec4::splat(number(v)?))),
            Some(Value::Array(a)) => {
                if self.color != ColorMode::Rgb {
                    return err(&path, "an RGB triple needs RGB mode; in spectral mode give a number or {\"wavelengths\": [...], \"values\": [...]}");
                }
                if a.len() != 3 {
                    return err(&path, format!("an RGB triple needs 3 numbers (got {})", a.len()));
                }
                Ok(SpecParam::Const(Vec4::new(number(&a[0])?, number(&a[1])?, number(&a[2])?, 0.0)))
            }
            Some(Value::Object(o)) if o.len() == 1 && o.contains_key("slot") => {
                Ok(SpecParam::Slot(self.slot(&format!("{path}.slot"), &o["slot"])?))
            }
            Some(Value::Object(o)) if o.contains_key("wavelengths") && o.contains_key("values") && o.len() == 2 => {
                if self.color != ColorMode::Spectral {
                    return err(
                        &path,
                        "a tabulated spectrum needs spectral mode; in RGB mode give a number or [r, g, b]",
                    );
                }
                let list = |key: &str| -> Result<Vec<f32>, ParamError> {
                    match &o[key] {
                        Value::Array(a) if !a.is_empty() => a.iter().map(&number).collect(),
                        _ => err(&format!("{path}.{key}"), "expected a non-empty array of numbers"),
                    }
                };
                let values = list("values")?;
                // Wavelengths are not values: they need only be finite (and
                // increase, below), whatever the range of the parameter.
                let wavelengths: Vec<f32> = match &o["wavelengths"] {
                    Value::Array(a) if !a.is_empty() => a
                        .iter()
                        .map(|v| v.as_f64().map(|x| x as f32).filter(|x| x.is_finite()))
                        .collect::<Option<_>>()
                        .ok_or_else(|| ParamError {
                            field: format!("{path}.wavelengths"),
                            message: "expected finite numbers".into(),
                            kind: ErrorKind::Value,
                        })?,
                    _ => return err(&format!("{path}.wavelengths"), "expected a non-empty array of numbers"),
                };
                if wavelengths.len() != values.len() {
                    return err(&path, "wavelengths and values differ in length");
                }
                if wavelengths.windows(2).any(|w| w[0].partial_cmp(&w[1]) != Some(std::cmp::Ordering::Less)) {
                    return err(&format!("{path}.wavelengths"), "must increase strictly");
                }
                Ok(SpecParam::Table { wavelengths, values })
            }
            Some(v) => err(
                &path,
                format!("expected a number, [r, g, b], {{\"slot\": n}} or {{\"wavelengths\", \"values\"}}, got {v}"),
            ),
        }
    }
}

/// The values a number may take.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Range {
    NonNeg,
    /// In [0, 1].
    Unit,
}

impl Range {
    pub(crate) fn check(self, field: &str, v: f32) -> Result<(), ParamError> {
        match self {
            Range::NonNeg if !(v.is_finite() && v >= 0.0) => {
                err(field, format!("must be a finite number >= 0 (got {v})"))
            }
            Range::Unit if !(0.0..=1.0).contains(&v) => err(field, format!("must be in [0, 1] (got {v})")),
            _ => Ok(()),
        }
    }
}

/// Markdown table of every model's fields (docs/models.md, `lamina models`).
pub fn fields_markdown() -> String {
    let mut s = String::new();
    for m in MODELS {
        s +=
            &format!("#### `{}`\n\n{}\n\n| field | type | default | meaning |\n|---|---|---|---|\n", m.name, m.summary);
        for f in m.fields {
            s += &format!("| `{}` | {} | {} | {} |\n", f.name, f.ty, f.default, f.doc);
        }
        s += "\n";
    }
    s
}

/// The lobes of `flags` as readable names, for reports.
pub fn flag_names(f: u32) -> String {
    let names = [
        (flags::DIFFUSE_REFLECTION, "diffuse-reflection"),
        (flags::DIFFUSE_TRANSMISSION, "diffuse-transmission"),
        (flags::GLOSSY_REFLECTION, "glossy-reflection"),
        (flags::GLOSSY_TRANSMISSION, "glossy-transmission"),
        (flags::DELTA_REFLECTION, "delta-reflection"),
        (flags::DELTA_TRANSMISSION, "delta-transmission"),
        (flags::ANISOTROPIC, "anisotropic"),
        (flags::FRONT_SIDE, "front-side"),
        (flags::BACK_SIDE, "back-side"),
    ];
    names.iter().filter(|(b, _)| f & b != 0).map(|(_, n)| *n).collect::<Vec<_>>().join("|")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(json: &str) -> ParamError {
        Material::from_json(json, ColorMode::Rgb).unwrap_err()
    }

    #[test]
    fn errors_name_the_field() {
        assert_eq!(e(r#"{"type":"torrancesparrow","alpha":-0.1}"#).field, "alpha");
        assert_eq!(e(r#"{"type":"torrancesparrow","alpah":0.1}"#).field, "alpah");
        assert_eq!(e(r#"{"type":"torrancesparrow","distribution":"phong"}"#).field, "distribution");
        assert_eq!(e(r#"{"type":"torrancesparrow","int_ior":0}"#).field, "int_ior");
        assert_eq!(e(r#"{"type":"torrancesparrow","int_ior":"unobtainium"}"#).field, "int_ior");
        assert_eq!(e(r#"{"type":"torrancesparrow","alpha_u":0.1}"#).field, "alpha_v");
        assert_eq!(e(r#"{"type":"lambert","reflectance":[0.5,0.5]}"#).field, "reflectance");
        assert_eq!(e(r#"{"type":"lambert","reflectance":{"slot":999}}"#).field, "reflectance.slot");
        assert_eq!(e(r#"{"type":"plastic"}"#).field, "type");
        assert_eq!(e(r#"{"alpha":1}"#).field, "type");
        assert!(e("{not json").message.contains("malformed JSON"));
    }

    #[test]
    fn slots_are_counted_and_read() {
        let m = Material::from_json(r#"{"type":"lambert","reflectance":{"slot":1}}"#, ColorMode::Rgb).unwrap();
        assert_eq!(m.slot_count(), 2);
        let slots = [0.0, 0.0, 0.0, 0.0, 0.2, 0.4, 0.6, 0.0];
        let q = Query { user: std::ptr::null(), n_channels: 4, wavelengths: Vec4::ZERO, slots: &slots };
        let v = m.eval(&Context::default(), &q, Vec3::Z, Vec3::Z);
        assert!((v.y - 0.4 / std::f32::consts::PI).abs() < 1e-7);
    }

    #[test]
    fn tabulated_spectrum_interpolates() {
        let m = Material::from_json(
            r#"{"type":"lambert","reflectance":{"wavelengths":[400,700],"values":[0.0,0.6]}}"#,
            ColorMode::Spectral,
        )
        .unwrap();
        let q = Query {
            user: std::ptr::null(),
            n_channels: 4,
            wavelengths: Vec4::new(400.0, 550.0, 700.0, 800.0),
            slots: &[],
        };
        let v = m.eval(&Context::default(), &q, Vec3::Z, Vec3::Z) * std::f32::consts::PI;
        assert!((v - Vec4::new(0.0, 0.3, 0.6, 0.6)).abs().max_element() < 1e-6, "{v}");
    }

    #[test]
    fn invalid_directions_give_zero() {
        let m = Material::from_json(r#"{"type":"lambert"}"#, ColorMode::Rgb).unwrap();
        let c = Context::default();
        for w in [Vec3::NAN, Vec3::new(0.0, 0.0, 2.0), Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 1.0)] {
            assert_eq!(m.eval(&c, &Query::RGB, w, Vec3::Z), Spectrum::ZERO);
            assert_eq!(m.pdf(&c, &Query::RGB, Vec3::Z, w), 0.0);
            assert!(m.sample(&c, &Query::RGB, w, 0.5, Vec2::splat(0.5)).is_none());
        }
    }

    #[test]
    fn reflectances_above_one_warn() {
        let m =
            Material::from_json(r#"{"type":"phong","specular_reflectance":[0.5,1.5,0.2]}"#, ColorMode::Rgb).unwrap();
        assert_eq!(m.warnings().len(), 1);
        assert!(m.warnings()[0].contains("specular_reflectance"), "{:?}", m.warnings());
        let stack = r#"{"type":"roughcoating","base":{"type":"lambert","reflectance":1.2}}"#;
        assert!(Material::from_json(stack, ColorMode::Rgb).unwrap().warnings()[0].contains("base.reflectance"));
        assert!(Material::from_json(r#"{"type":"lambert","reflectance":1}"#, ColorMode::Rgb)
            .unwrap()
            .warnings()
            .is_empty());
        // eta and k are not albedos.
        let ts = r#"{"type":"torrancesparrow","eta":2.5,"k":3}"#;
        assert!(Material::from_json(ts, ColorMode::Rgb).unwrap().warnings().is_empty());
    }

    /// Every option declares the names it accepts, and its declared
    /// default (where it is a name) is one of them.
    #[test]
    fn options_are_declared() {
        for m in MODELS {
            for f in m.fields.iter().filter(|f| f.host == Host::Choice) {
                assert!(!f.options.is_empty(), "{}.{} declares no options", m.name, f.name);
                if let Some(d) = f.default.strip_prefix('"').and_then(|d| d.strip_suffix('"')) {
                    assert!(f.options.contains(&d), "{}.{}: default {d} is not an option", m.name, f.name);
                }
            }
            for f in m.fields.iter().filter(|f| f.host != Host::Choice) {
                assert!(f.options.is_empty(), "{}.{} is not an option", m.name, f.name);
            }
        }
    }

    #[test]
    fn anisotropy_flag() {
        let iso = Material::from_json(r#"{"type":"torrancesparrow","alpha":0.2}"#, ColorMode::Rgb).unwrap();
        let aniso =
            Material::from_json(r#"{"type":"torrancesparrow","alpha_u":0.2,"alpha_v":0.3}"#, ColorMode::Rgb).unwrap();
        assert_eq!(iso.flags() & flags::ANISOTROPIC, 0);
        assert_ne!(aniso.flags() & flags::ANISOTROPIC, 0);
    }
}
