//! The coatings `roughcoating` and `coating` as a material holds them: their
//! declarations, the parser that flattens nested coatings into one stack of
//! layers over a base that is not a coating, and the binding of that stack
//! for one query. The stack's maths is `coating.rs` (closed forms),
//! `random_walk.rs` (the reference), `adding.rs`, `coat_lambert.rs` and
//! `coat2_lambert.rs`.
//!
//! Unlike the single models, the stack is not a `LeafModel`: it binds into
//! `Bound::Stack` around its base's `Leaf`, so its variant `Model::Stack` is
//! part of the registry's fixed frame and these two declarations register
//! their parsers only.

use crate::bsdf::flags;
use crate::bsdf::Context;
use crate::material::registry::Declared;
use crate::material::{
    err, field, sane_nonneg, Bound, ErrorKind, FieldDoc, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query,
    SpecParam,
};
use crate::material::{ColorMode, Material};
use crate::microfacet::{BeckmannExact, Distribution, Ggx};
use crate::models::coat2_lambert::{Coat, Coat2Lambert};
use crate::models::coat_lambert::CoatLambert;
use crate::models::coating::{
    absorption_nodes, fill_albedos, AlbedoEstimate as _, AlphaTables, Diffuse, Form, Interface, Layer, Sampling, Stack,
    StackDiffuse, StackTrapped, TableRef, Tables, MAX_LAYERS,
};
use crate::models::lambert::LambertDesc;
use crate::models::torrance_sparrow::{MicrofacetKind, TorranceSparrowDesc};
use crate::models::{bind_leaf, components_of, heap_bytes_of, Live, Masking, Model};
use glam::Vec4;
use std::sync::{Arc, Mutex};

/// `roughcoating`: a rough dielectric interface over an absorbing layer.
pub(crate) struct RoughCoating;

/// `coating`: the same with a smooth interface.
pub(crate) struct SmoothCoating;

impl Declared for RoughCoating {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "roughcoating",
        summary:
            "Weidlich–Wilkie layer: a rough dielectric interface over an absorbing layer over any base (stackable).",
        fields: &COATING_FIELDS,
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        coating(p, f, false)
    }
}

impl Declared for SmoothCoating {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "coating",
        summary: "`roughcoating` with a smooth interface (alpha = 0): delta reflection, Snell refraction.",
        fields: &SMOOTH_COATING_FIELDS,
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        coating(p, f, true)
    }
}

const COATING_FIELDS: [FieldDoc; 13] = [
    field(Host::Base, "base", "material", "required", "the coated material: any lamina model or another roughcoating (stacks of any depth); in Mitsuba the nested BSDF"),
    field(Host::Choice, "distribution", "string", "\"beckmann\"", "microfacet distribution of the interface: beckmann or ggx")
        .options(&["beckmann", "ggx"]),
    field(Host::ScalarTexture, "alpha", "float", "0.1", "roughness of the interface, ≥ 0 (0: smooth); may be textured"),
    field(Host::CoatIor, "int_ior", "float or name", "\"bk7\"", "IOR of the coating"),
    field(Host::CoatIor, "ext_ior", "float or name", "\"air\"", "IOR above the coating (in a stack: the outer coating's int_ior)"),
    field(Host::UnboundedTexture, "sigma_a", "spectrum", "0", "absorption coefficient of the layer, ≥ 0, per unit thickness"),
    field(Host::Number, "thickness", "float", "1", "layer thickness, ≥ 0"),
    field(Host::Texture, "specular_reflectance", "spectrum", "1", "scale on the interface's reflection lobe"),
    field(Host::Choice, "sampling", "string", "\"local\"", "global (per layer, by Fresnel) or local (mixture weighted by Fresnel, absorption and albedo)")
        .options(&["local", "global"]),
    field(Host::Choice, "form", "string", "\"physical\"", "physical (the closed form that agrees with the geometric slab), lossless (lamina 0.1's corrected form; \"corrected\" is accepted for it) or published (the lecture's form), the last two for comparison")
        .options(&["physical", "lossless", "corrected", "published"]),
    field(Host::Choice, "mode", "string", "\"closed\"", "closed (the closed form) or reference (an unbiased random walk through the stack: noisy, slow; pdf and sampling stay the closed form's)")
        .options(&["closed", "reference"]),
    field(Host::Number, "nsamples", "integer", "16", "reference mode: walks per evaluation, 1 to 2^20"),
    field(Host::Number, "max_depth", "integer", "64", "reference mode: scattering events per walk, 1 to 2^16 (Russian roulette after 3)"),
];

const SMOOTH_COATING_FIELDS: [FieldDoc; 12] = [
    COATING_FIELDS[0],
    COATING_FIELDS[3],
    COATING_FIELDS[4],
    COATING_FIELDS[5],
    COATING_FIELDS[6],
    COATING_FIELDS[7],
    COATING_FIELDS[8],
    COATING_FIELDS[9],
    COATING_FIELDS[10],
    COATING_FIELDS[11],
    COATING_FIELDS[12],
    field(
        Host::Choice,
        "distribution",
        "string",
        "—",
        "not used (accepted for Mitsuba 0.6 scenes): the interface is smooth",
    )
    .options(&["beckmann", "ggx"]),
];

/// Coatings (outermost first) over a base that is not a coating: the
/// payload of `Model::Stack`.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct StackDesc {
    pub(crate) layers: Vec<LayerDesc>,
    pub(crate) base: Box<Model>,
    pub(crate) sampling: Sampling,
    pub(crate) form: Form,
    /// The random-walk reference instead of the closed form.
    pub(crate) reference: Option<Reference>,
    /// The physical form of several coats over a Lambert base: the base's
    /// term from the coats' added tables (built once, see `adding.rs`).
    pub(crate) diffuse: Option<Arc<StackDiffuse>>,
}

/// Parameters of the random-walk reference (`mode = "reference"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Reference {
    pub(crate) nsamples: u32,
    pub(crate) max_depth: u32,
    /// Mixed into each query's random numbers (see [`Material::with_walk_seed`]).
    pub(crate) seed: u64,
}

/// One coating layer as parsed.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LayerDesc {
    /// Roughness (0: smooth); a slot for a textured coat.
    pub(crate) alpha: FloatParam,
    pub(crate) ggx: bool,
    pub(crate) smooth: bool,
    pub(crate) eta: f32,
    pub(crate) sigma_a: SpecParam,
    pub(crate) thickness: f32,
    pub(crate) specular: SpecParam,
    /// None when index-matched (no interface).
    pub(crate) tables: Option<LayerTables>,
}

/// What a coat's trapped light depends on: the parameters of its layers and
/// of those below it (without their tables), the base, the sampling, the
/// colour mode and the examples' forced constants.
type TrappedKey = (Vec<LayerDesc>, Model, Sampling, ColorMode, [u32; 5]);

/// The interface tables of a layer: one set for a constant roughness, a set
/// per roughness for a textured one.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum LayerTables {
    Fixed(Arc<Tables>),
    ByAlpha(AlphaTables),
}

/// A layer's interface at roughness `alpha`: smooth, or isotropic
/// Beckmann or GGX.
#[inline]
fn interface(smooth: bool, ggx: bool, alpha: f32) -> Interface {
    match (smooth, ggx) {
        (true, _) => Interface::Smooth,
        (false, false) => Interface::Beckmann(BeckmannExact::new(alpha, alpha)),
        (false, true) => Interface::Ggx(Ggx::new(alpha, alpha)),
    }
}

/// The deepest stack whose coats get their trapped light over glossy
/// layers ([`StackDesc::add_trapped`]).
pub(crate) const TRAPPED_MAX_LAYERS: usize = 4;

const EMPTY_LAYER: Layer<'static> =
    Layer { interface: Interface::Smooth, eta: 1.0, sigma_d: Vec4::ZERO, specular: Vec4::ONE, tables: None };

/// Parse a coating over its base, flattening nested coatings into one stack.
fn coating(p: &mut Parser, f: &Fields, smooth: bool) -> Result<Model, ParamError> {
    let alpha = if smooth { FloatParam::Const(0.0) } else { p.float(f, "alpha")? };
    // `coating` declares its distribution without a default (not used).
    let ggx = f.choice_or("distribution", "beckmann")? == "ggx";
    let int_ior = f.ior("int_ior")?;
    let ext_ior = f.ior("ext_ior")?;
    let eta = int_ior / ext_ior;
    let sigma_a = p.spectrum(f, "sigma_a")?;
    let thickness = f.number("thickness")?;
    let specular = p.spectrum(f, "specular_reflectance")?;
    let sampling = if f.choice("sampling")? == "local" { Sampling::Local } else { Sampling::Global };
    let form = match f.choice("form")?.as_str() {
        "physical" => Form::Physical,
        "published" => Form::Published,
        // "corrected" was lamina 0.1's name of the lossless form.
        _ => Form::Lossless,
    };
    let reference = match f.choice("mode")?.as_str() {
        "reference" => Some(Reference {
            nsamples: f.count("nsamples", 1 << 20)?,
            max_depth: f.count("max_depth", 1 << 16)?,
            seed: 0,
        }),
        _ => {
            for key in ["nsamples", "max_depth"] {
                if f.has(key) {
                    return err(&f.path(key), "only used with mode \"reference\"");
                }
            }
            None
        }
    };
    let base_value = f.get("base").ok_or_else(|| ParamError {
        field: f.path("base"),
        message: "missing: a coating needs exactly one base material".into(),
        kind: ErrorKind::Value,
    })?;
    let base = p.model(base_value, &format!("{}base.", f.prefix))?;
    let smooth = alpha == FloatParam::Const(0.0);
    // The optical depths the physical form's tables need: none without
    // absorption, the channels of a constant one, else a grid (built
    // whatever this coat's form: the outermost coat's form is the stack's).
    let taus = match &sigma_a {
        SpecParam::Const(s) if *s == Vec4::ZERO => Vec::new(),
        SpecParam::Const(s) => absorption_nodes(Some(s.max(Vec4::ZERO) * thickness)),
        _ => absorption_nodes(None),
    };
    // An index-matched interface does not exist: no tables, no lobe.
    // A glossy base directly under this coat (the physical form widens
    // it) needs the interface's inside tables too.
    // Some((ggx, alpha)) when the roughness is a constant (isotropic:
    // the geometric mean), for the compensation.
    let (glossy_base, base_alpha) = match &base {
        Model::SmoothConductor(_) => (true, Some((true, 0.0))),
        Model::TorranceSparrow(TorranceSparrowDesc {
            distribution: d @ (MicrofacetKind::Beckmann | MicrofacetKind::Ggx),
            masking: Masking::Smith,
            alpha_u,
            alpha_v,
            ..
        }) => match (alpha_u, alpha_v) {
            (FloatParam::Const(u), FloatParam::Const(v)) => {
                (true, Some((*d == MicrofacetKind::Ggx, (sane_nonneg(*u) * sane_nonneg(*v)).sqrt())))
            }
            _ => (true, None),
        },
        // Coats over glossy layers: the inside tables for the physical
        // form's way out (`Stack::through`).
        Model::Stack(s) if matches!(*s.base, Model::TorranceSparrow(_) | Model::SmoothConductor(_)) => (true, None),
        _ => (false, None),
    };
    let tables = (eta != 1.0).then(|| match alpha {
        FloatParam::Const(a) => {
            let interface = interface(smooth, ggx, a);
            let t = Tables::with_absorption(interface, eta, &taus);
            LayerTables::Fixed(Arc::new(match (glossy_base, base_alpha) {
                (true, Some((g, a))) if !smooth || a > 0.0 => t.with_glossy_base(interface, eta, g, a),
                (true, _) => t.with_glossy(interface, eta),
                _ => t,
            }))
        }
        FloatParam::Slot(_) => LayerTables::ByAlpha(AlphaTables::new(ggx, eta, &taus)),
    });
    let layer = LayerDesc { alpha, ggx, smooth, eta, sigma_a, thickness, specular, tables };
    // An index-matched layer without absorption vanishes exactly.
    let vanishes = layer.tables.is_none() && matches!(layer.sigma_a, SpecParam::Const(s) if s == Vec4::ZERO);
    let (mut layers, base) = match base {
        Model::Stack(StackDesc { layers, base, .. }) => (layers, base),
        leaf => (Vec::new(), Box::new(leaf)),
    };
    if !vanishes {
        layers.insert(0, layer);
    }
    if layers.len() > MAX_LAYERS {
        return err(&f.path("base"), format!("a stack may have at most {MAX_LAYERS} coatings"));
    }
    if layers.is_empty() {
        return Ok(*base);
    }
    Ok(Model::Stack(StackDesc { layers, base, sampling, form, reference, diffuse: None }))
}

/// A rough coat whose roughness, absorption and specular scale are
/// constants, as the coat-over-Lambert kernels take it; None for a smooth
/// or index-matched coat or a textured parameter.
fn constant_rough_coat(l: &LayerDesc) -> Option<Coat> {
    let (FloatParam::Const(alpha), SpecParam::Const(sigma_a), SpecParam::Const(specular), Some(LayerTables::Fixed(t))) =
        (l.alpha, &l.sigma_a, &l.specular, &l.tables)
    else {
        return None;
    };
    if l.smooth {
        return None;
    }
    Some(Coat {
        interface: interface(false, l.ggx, sane_nonneg(alpha)),
        eta: l.eta,
        sigma_d: sigma_a.max(Vec4::ZERO) * l.thickness,
        specular: specular.max(Vec4::ZERO),
        tables: t.clone(),
    })
}

/// A Lambert base's reflectance for the kernels: a constant as it is, a
/// varying one (a slot, a spectral table; read per query by the kernel)
/// with the kernel's constants taken at ρ = 0.5.
fn lambert_reflectance(reflectance: &SpecParam) -> (Vec4, Option<SpecParam>) {
    match reflectance {
        SpecParam::Const(rho) => (*rho, None),
        other => (Vec4::splat(0.5), Some(other.clone())),
    }
}

impl StackDesc {
    /// The physical form of several coats (or of one coat of η < 1) over a
    /// Lambert base: add the coats' transfer matrices once ([`StackDiffuse`]), where every coat's roughness
    /// and absorption are constants (a texture or a spectrum that varies with
    /// the wavelength keeps the layer-by-layer closed form).
    pub(crate) fn add_coats(&mut self) {
        let StackDesc { layers, base, form: Form::Physical, reference: None, diffuse, .. } = self else {
            return;
        };
        // One coat of η > 1 has its own exact tables (`Absorbed`, the kernel of
        // coat_lambert.rs); one of η < 1 needs these too, because its base's
        // light leaves outside the refraction cone of the macro-normal.
        let one_dense_coat = layers.len() == 1 && layers[0].eta >= 1.0;
        if one_dense_coat || !matches!(**base, Model::Lambert(_)) {
            return;
        }
        let mut bound = Vec::with_capacity(layers.len());
        for l in layers.iter() {
            let (FloatParam::Const(alpha), SpecParam::Const(sigma_a)) = (l.alpha, &l.sigma_a) else {
                return;
            };
            let alpha = sane_nonneg(alpha);
            bound.push(Layer {
                interface: interface(l.smooth, l.ggx, alpha),
                eta: l.eta,
                sigma_d: sigma_a.max(Vec4::ZERO) * l.thickness,
                specular: Vec4::ONE,
                tables: match &l.tables {
                    Some(LayerTables::Fixed(t)) => Some(TableRef::fixed(t)),
                    Some(LayerTables::ByAlpha(_)) => return,
                    None => None,
                },
            });
        }
        *diffuse = Some(Arc::new(match bound.as_slice() {
            [one] => StackDiffuse::one_coat(one),
            all => StackDiffuse::new(all),
        }));
    }

    /// The physical form of coats over glossy layers: for each coat with
    /// coats below it over a glossy base (a microfacet `torrancesparrow` or
    /// a smooth conductor), the light it traps over them, measured once
    /// ([`StackTrapped`]), bottom up so that each coat's layers below carry
    /// their own. Stacks of constant parameters (no slots: the caller
    /// checks) of at most [`TRAPPED_MAX_LAYERS`] coats; deeper ones keep the
    /// closed form without it (each level samples the whole stack below it).
    pub(crate) fn add_trapped(&mut self, color: ColorMode) {
        if self.form != Form::Physical
            || self.reference.is_some()
            || self.layers.len() < 2
            || self.layers.len() > TRAPPED_MAX_LAYERS
            || !matches!(*self.base, Model::TorranceSparrow(_) | Model::SmoothConductor(_))
        {
            return;
        }
        // Spectral materials are measured at four wavelengths and kept grey
        // (each query takes its colour from its own albedo estimate).
        // (A function, not a value: a query holds a raw pointer, so the
        // sampling closures below, run on several threads, build their own.)
        let query = move || match color {
            ColorMode::Rgb => Query::RGB,
            ColorMode::Spectral => {
                Query { wavelengths: Vec4::new(450.0, 510.0, 570.0, 630.0), n_channels: 4, ..Query::RGB }
            }
        };
        let q = query();
        let sub = |from: usize, layers: &[LayerDesc]| {
            Model::Stack(StackDesc {
                layers: layers[from..].to_vec(),
                base: self.base.clone(),
                sampling: self.sampling,
                form: self.form,
                reference: None,
                diffuse: None,
            })
        };
        for k in (0..self.layers.len() - 1).rev() {
            let l = &self.layers[k];
            let (FloatParam::Const(alpha), SpecParam::Const(sigma_a), Some(LayerTables::Fixed(t))) =
                (l.alpha, &l.sigma_a, &l.tables)
            else {
                continue;
            };
            let top = Layer {
                interface: interface(l.smooth, l.ggx, sane_nonneg(alpha)),
                eta: l.eta,
                sigma_d: sigma_a.max(Vec4::ZERO) * l.thickness,
                specular: Vec4::ONE,
                tables: Some(TableRef::fixed(t)),
            };
            // Materials alike share the term while one of them lives: it
            // depends on the parameters of the stack from this coat down
            // (the key holds them without their tables, which they
            // determine: a key holding them would keep them alive).
            static LIVE: Mutex<Live<TrappedKey, StackTrapped>> = Mutex::new(Vec::new());
            let params = self.layers[k..].iter().map(|l| LayerDesc { tables: None, ..l.clone() }).collect();
            let key =
                (params, (*self.base).clone(), self.sampling, color, crate::models::glossy_coat::forced_constants());
            let trapped = crate::models::shared(&LIVE, key, || {
                let below = Material::from_model(sub(k + 1, &self.layers), color);
                let here = Material::from_model(sub(k, &self.layers), color);
                let rho = match &below.model_ref() {
                    Model::Stack(s) => s.bind::<TRAPPED_MAX_LAYERS, _>(&q, |b| match b {
                        Bound::Stack { layers, base, form, .. } => {
                            let mut a = [Vec4::ZERO; TRAPPED_MAX_LAYERS];
                            fill_albedos(layers, base.albedo_estimate(), *form, &mut a[..layers.len()]);
                            a[0]
                        }
                        Bound::Leaf(_) => Vec4::ZERO,
                    }),
                    _ => Vec4::ZERO,
                };
                let ctx = Context::default();
                let ctx0 = Context::component(0);
                StackTrapped::new(
                    &top,
                    |wi, u1, u2| below.sample(&ctx, &query(), wi, u1, u2).map(|s| (s.wo, s.weight)),
                    |wi, u1, u2| {
                        let q = query();
                        let s = here.sample(&ctx, &q, wi, u1, u2)?;
                        if s.sampled_component == 0 && s.sampled_type & flags::DELTA != 0 {
                            return None;
                        }
                        Some((s.wo, s.weight - here.eval(&ctx0, &q, wi, s.wo) / s.pdf))
                    },
                    rho,
                    color == ColorMode::Spectral,
                )
            });
            if let (Some(trapped), Some(LayerTables::Fixed(t))) = (trapped, &mut self.layers[k].tables) {
                Arc::make_mut(t).stack_trapped = Some(trapped);
            }
        }
    }

    /// The innermost coat's widening under the coats above it
    /// ([`Stack::blurred`]), computed once for the stack's constant
    /// parameters rather than per query (a correction row and three powers
    /// a query; the caller checks that there are no slots). A query whose
    /// blur or base roughness differs derives its own.
    pub(crate) fn add_blurred(&mut self) {
        let n = self.layers.len();
        if self.form != Form::Physical || self.reference.is_some() || !(2..=MAX_LAYERS).contains(&n) {
            return;
        }
        let blurred = self.bind::<MAX_LAYERS, _>(&Query::RGB, |b| match b {
            Bound::Stack { layers, base, sampling, form, .. } => {
                let top = Stack {
                    layers,
                    base,
                    sampling: *sampling,
                    form: *form,
                    diffuse: Diffuse::Closed,
                    albedos: &[],
                    blur: 0.0,
                    above: None,
                };
                top.innermost().blurred()
            }
            Bound::Leaf(_) => None,
        });
        if let (Some(b), Some(LayerTables::Fixed(t))) = (blurred, &mut self.layers[n - 1].tables) {
            Arc::make_mut(t).blurred = Some(b);
        }
    }

    /// Bind a stack of at most `N` layers into an array of `N` on the stack
    /// and hand it to `f`.
    #[inline]
    pub(crate) fn bind<const N: usize, R>(&self, q: &Query, f: impl FnOnce(&Bound) -> R) -> R {
        let mut bound = [EMPTY_LAYER; N];
        for (b, l) in bound.iter_mut().zip(&self.layers) {
            let alpha = sane_nonneg(l.alpha.get(q));
            *b = Layer {
                interface: interface(l.smooth, l.ggx, alpha),
                eta: l.eta,
                sigma_d: l.sigma_a.get(q).max(Vec4::ZERO) * l.thickness,
                specular: l.specular.get(q).max(Vec4::ZERO),
                tables: l.tables.as_ref().map(|t| match t {
                    LayerTables::Fixed(t) => TableRef::fixed(t),
                    LayerTables::ByAlpha(t) => t.at(alpha),
                }),
            };
        }
        let layers = &bound[..self.layers.len().min(N)];
        let base = bind_leaf(&self.base, q);
        // Each level's albedo estimate, once, from two layers on (one layer
        // asks only for its base's, which the base holds; two over a glossy
        // base ask for the inner level's three times or more: the series,
        // the trapped light, the way out).
        let mut albedos = [Vec4::ZERO; N];
        let albedos = if layers.len() >= 2 && self.reference.is_none() {
            fill_albedos(layers, base.albedo_estimate(), self.form, &mut albedos);
            &albedos[..layers.len()]
        } else {
            &[]
        };
        f(&Bound::Stack {
            layers,
            base,
            sampling: self.sampling,
            form: self.form,
            reference: self.reference,
            diffuse: self.diffuse.as_deref(),
            albedos,
        })
    }

    /// The kernel for one rough coat of constant parameters over a Lambert
    /// base (bound as [`Self::bind`] binds; its reflectance constant or read
    /// per query), for the closed forms that have one (lossless and physical).
    pub(crate) fn coat_lambert(&self) -> Option<CoatLambert> {
        let StackDesc {
            layers, base, sampling, form: form @ (Form::Lossless | Form::Physical), reference: None, ..
        } = self
        else {
            return None;
        };
        let ([l], Model::Lambert(LambertDesc { reflectance })) = (layers.as_slice(), &**base) else {
            return None;
        };
        let (rho, varying) = lambert_reflectance(reflectance);
        let c = constant_rough_coat(l)?;
        CoatLambert::new(c.interface, c.eta, c.sigma_d, c.specular, c.tables, rho, varying, *sampling, *form)
    }

    /// The kernel for two rough coats of constant parameters over a Lambert
    /// base in the physical form (bound as [`Self::bind`] binds; the
    /// reflectance constant or read per query), with the coats' added
    /// tables ([`Self::add_coats`]).
    pub(crate) fn coat2_lambert(&self) -> Option<Coat2Lambert> {
        let StackDesc { layers, base, sampling, form: Form::Physical, reference: None, diffuse: Some(added) } = self
        else {
            return None;
        };
        let ([a, b], Model::Lambert(LambertDesc { reflectance })) = (layers.as_slice(), &**base) else {
            return None;
        };
        let (rho, varying) = lambert_reflectance(reflectance);
        Coat2Lambert::new([constant_rough_coat(a)?, constant_rough_coat(b)?], added.clone(), rho, varying, *sampling)
    }

    /// Component flags: one per coating layer (its reflection lobe; 0 for an
    /// index-matched layer, which has none), then the base's.
    pub(crate) fn components(&self) -> Vec<u32> {
        let StackDesc { layers, base, form, .. } = self;
        // The physical form widens a smooth conductor under a rough
        // innermost coat into a glossy lobe (`glossy_coat.rs`).
        let widened = *form == Form::Physical
            && matches!(**base, Model::SmoothConductor(_))
            && layers.last().is_some_and(|l| l.tables.is_some() && !l.smooth);
        let mut c: Vec<u32> = layers
            .iter()
            .map(|l| match (&l.tables, l.smooth) {
                (None, _) => 0,
                (Some(_), true) => flags::DELTA_REFLECTION | flags::FRONT_SIDE,
                (Some(_), false) => flags::GLOSSY_REFLECTION | flags::FRONT_SIDE,
            })
            .collect();
        // A stack reflects only: a base's transmission (a dielectric
        // base) leaves the stack and is not a lobe of it.
        c.extend(components_of(base).into_iter().map(|f| {
            let f = if widened { (f & !flags::DELTA_REFLECTION) | flags::GLOSSY_REFLECTION } else { f };
            let r = (f & !(flags::BACK_SIDE | flags::TRANSMISSION)) | flags::FRONT_SIDE;
            if f & flags::TRANSMISSION != 0 {
                r & !flags::NON_SYMMETRIC
            } else {
                r
            }
        }));
        c
    }

    /// Heap bytes it owns: layers, tables, base (see `Material::heap_bytes`).
    pub(crate) fn heap_bytes(&self) -> usize {
        use std::mem::size_of;
        let StackDesc { layers, base, diffuse, .. } = self;
        let added = diffuse.as_ref().map_or(0, |_| size_of::<StackDiffuse>() + 2 * size_of::<usize>());
        let tables = |l: &LayerDesc| match &l.tables {
            Some(LayerTables::Fixed(t)) => size_of::<Tables>() + 2 * size_of::<usize>() + t.heap_bytes(),
            Some(LayerTables::ByAlpha(t)) => t.heap_bytes(),
            None => 0,
        };
        layers.capacity() * size_of::<LayerDesc>()
            + layers.iter().map(|l| tables(l) + l.sigma_a.heap_bytes() + l.specular.heap_bytes()).sum::<usize>()
            + size_of::<Model>()
            + heap_bytes_of(base)
            + added
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::adding::{over_reflector, reflection_matrices};
    use glam::{Vec2, Vec3};

    const CU: &str = r#""eta": [0.200, 0.924, 1.102], "k": [3.912, 2.452, 2.142]"#;

    /// A GGX 0.1 coat (1.5) over a GGX 0.3 coat (1.7) over GGX 0.2 copper.
    fn two_coats() -> String {
        format!(
            r#"{{"type": "roughcoating", "distribution": "ggx", "alpha": 0.1, "int_ior": 1.5,
                "base": {{"type": "roughcoating", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.7, "ext_ior": 1.5,
                "base": {{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.2, {CU}}}}}}}"#
        )
    }

    fn trapped_of(m: &Material) -> StackTrapped {
        let Model::Stack(s) = m.model_ref() else { panic!("not a stack") };
        let Some(LayerTables::Fixed(t)) = &s.layers[0].tables else { panic!("no tables") };
        (**t.stack_trapped.as_ref().expect("no trapped light")).clone()
    }

    /// Directional albedo of a material at cos `mu` by its own (exact)
    /// sampling, 2^16 points of a rank-1 lattice.
    fn albedo(m: &Material, mu: f32) -> Vec4 {
        let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let n = 1 << 16;
        let mut sum = Vec4::ZERO;
        for k in 0..n {
            let u = [
                (k as f64 + 0.5) / n as f64,
                (k as f64 * 0.754_877_666_246_692_7).fract(),
                (k as f64 * 0.569_840_290_998_053_2).fract(),
            ];
            if let Some(s) =
                m.sample(&Context::default(), &Query::RGB, wi, u[0] as f32, Vec2::new(u[1] as f32, u[2] as f32))
            {
                sum += s.weight;
            }
        }
        sum / n as f32
    }

    /// A spectral material measures its trapped light at four wavelengths
    /// and keeps it grey, each query taking its colour from its own albedo
    /// estimate: over a grey conductor (η 0.5, k 3 at every wavelength) its
    /// albedo is the RGB material's (within 0.5 %: the same lobes, d
    /// measured from other sampling points), and the term is there.
    #[test]
    fn spectral_stack_gets_the_rgb_trapped_light_over_a_grey_base() {
        let json = two_coats().replace(CU, r#""eta": 0.5, "k": 3.0"#);
        let rgb = Material::from_json(&json, ColorMode::Rgb).unwrap();
        let spectral = Material::from_json(&json, ColorMode::Spectral).unwrap();
        trapped_of(&spectral);
        let q = Query { wavelengths: Vec4::new(420.0, 500.0, 580.0, 660.0), n_channels: 4, ..Query::RGB };
        for deg in [0.0f32, 45.0, 70.0] {
            let wi = crate::testkit::dir(deg, 0.0);
            let a = |m: &Material, q: &Query| {
                crate::testkit::hemisphere(128, 64, |wo| m.eval(&Context::default(), q, wi, wo).x as f64)
            };
            let (x, y) = (a(&rgb, &Query::RGB), a(&spectral, &q));
            assert!(x > 0.1 && (y / x - 1.0).abs() < 5e-3, "at {deg}°: spectral {y} vs RGB {x}");
        }
    }

    /// Coats over coated metals stay reciprocal and create no light with
    /// the trapped term and the widening: a GGX 0.5 coat over a GGX 0.05
    /// coat (η 2) over a perfect GGX 0.1 mirror (η 0, k 1), f(wi, wo) =
    /// f(wo, wi) to 1e-4 at 24 pairs, the albedo (its own exact sampling,
    /// 2^16 points) at most 1 + 0.5 % (the estimate's noise) at 0–85°. (It
    /// is 0.63 / 0.45 / 0.34 at 0 / 60 / 85°, the walk's 0.62 / 0.45 / 0.33
    /// in `glossy_rings`: the rough single-scattering interfaces lose the
    /// light their microsurfaces mask.)
    #[test]
    fn coats_over_a_coated_white_mirror_are_reciprocal_and_conserve_energy() {
        let json = r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.5, "int_ior": 1.5,
            "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.05, "int_ior": 2.0, "ext_ior": 1.5,
            "base": {"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.1, "eta": 0.0, "k": 1.0}}}"#;
        let m = Material::from_json(json, ColorMode::Rgb).unwrap();
        trapped_of(&m);
        let ctx = Context::default();
        for k in 0..24 {
            let (a, b) = (
                crate::testkit::dir(3.0 + 3.5 * k as f32, 15.0 * k as f32),
                crate::testkit::dir(80.0 - 3.0 * k as f32, 200.0 - 9.0 * k as f32),
            );
            let x = m.eval(&ctx, &Query::RGB, a, b) / b.z;
            let y = m.eval(&ctx, &Query::RGB, b, a) / a.z;
            assert!((x - y).abs().max_element() <= 1e-4 * x.max_element().max(1e-3), "pair {k}: {x} vs {y}");
        }
        for deg in [0.0f32, 30.0, 60.0, 75.0, 85.0] {
            let e = albedo(&m, deg.to_radians().cos());
            eprintln!("albedo at {deg}°: {e}");
            assert!(e.max_element() < 1.005, "albedo at {deg}°: {e}");
        }
    }

    /// The trapped light's lobe is reciprocal and returns what was measured
    /// as missing: ∫ f_t cos θo dωo = ρ² d̂(μi) (midpoint rule, 1e-3).
    #[test]
    fn stack_trapped_lobe_is_reciprocal_and_integrates_to_its_deficit() {
        let m = Material::from_json(&two_coats(), ColorMode::Rgb).unwrap();
        let t = trapped_of(&m);
        let rho = Vec4::new(0.7, 0.5, 0.4, 0.5);
        let (a, b) = (crate::testkit::dir(30.0, 0.0), crate::testkit::dir(65.0, 140.0));
        let (x, y) = (t.value(rho, a, b) / b.z, t.value(rho, b, a) / a.z);
        assert!((x - y).abs().max_element() < 1e-6 * x.max_element(), "{x} vs {y}");
        for deg in [0.0f32, 45.0, 75.0] {
            let wi = crate::testkit::dir(deg, 0.0);
            let e = crate::testkit::hemisphere(256, 64, |wo| t.value(rho, wi, wo).x as f64);
            let want = t.albedo(rho, wi.z).x as f64;
            assert!(want > 0.0 && (e / want - 1.0).abs() < 1e-3, "at {deg}°: {e} vs {want}");
        }
    }

    /// With the trapped light, the closed form's albedo over two coats is
    /// what adding the outer coat's flux matrices to the inner stack's
    /// gives (the independent computation it is measured from: within 1 %,
    /// the sampling noise of the two estimates and the cells' resolution),
    /// where without it the closed form is 6 / 10 / 14 % short at 23 / 44 /
    /// 65°.
    #[test]
    fn closed_form_over_coats_meets_the_added_albedo() {
        let m = Material::from_json(&two_coats(), ColorMode::Rgb).unwrap();
        let Model::Stack(s) = m.model_ref() else { panic!() };
        let inner = Material::from_model(
            Model::Stack(StackDesc { layers: s.layers[1..].to_vec(), ..s.clone() }),
            ColorMode::Rgb,
        );
        let Some(LayerTables::Fixed(t)) = &s.layers[0].tables else { panic!() };
        let top = Layer {
            interface: Interface::Ggx(Ggx::new(0.1, 0.1)),
            eta: 1.5,
            sigma_d: Vec4::ZERO,
            specular: Vec4::ONE,
            tables: Some(TableRef::fixed(t)),
        };
        let ctx = Context::default();
        let rb = reflection_matrices(
            |wi, u1, u2| inner.sample(&ctx, &Query::RGB, wi, u1, u2).map(|s| (s.wo, s.weight)),
            4096,
        );
        let added = over_reflector(&top, &rb);
        let mut bare = s.clone();
        if let Some(LayerTables::Fixed(t)) = &mut bare.layers[0].tables {
            Arc::make_mut(t).stack_trapped = None;
        }
        let bare = Material::from_model(Model::Stack(bare), ColorMode::Rgb);
        // Cells 8, 24 and 40 of 48 (cos² θ at their centres): 64.6, 44.4, 23.3°.
        for i in [8usize, 24, 40] {
            let mu = ((i as f32 + 0.5) / 48.0).sqrt();
            let want = (0..3).map(|c| added[c][i].iter().sum::<f64>()).sum::<f64>() / 3.0 + t.r(mu) as f64;
            let mean = |v: Vec4| ((v.x + v.y + v.z) / 3.0) as f64;
            let (with, without) = (mean(albedo(&m, mu)), mean(albedo(&bare, mu)));
            eprintln!(
                "{:.1}°: added {want:.4}, closed {with:.4}, without the trapped light {without:.4}",
                mu.acos().to_degrees()
            );
            assert!(
                (with / want - 1.0).abs() < 0.01,
                "at {:.1}°: closed {with} vs added {want}",
                mu.acos().to_degrees()
            );
        }
    }

    /// Materials alike share their trapped light while one of them lives
    /// (a second one costs no sampling), and another outer roughness gets
    /// its own; the shared term is what a build of its own gives.
    #[test]
    fn trapped_light_is_shared_by_materials_alike() {
        let tables = |m: &Material| {
            let Model::Stack(s) = m.model_ref() else { panic!("not a stack") };
            let Some(LayerTables::Fixed(t)) = &s.layers[0].tables else { panic!("no tables") };
            t.stack_trapped.clone().expect("no trapped light")
        };
        let a = Material::from_json(&two_coats(), ColorMode::Rgb).unwrap();
        let b = Material::from_json(&two_coats(), ColorMode::Rgb).unwrap();
        let other = Material::from_json(&two_coats().replacen("0.1", "0.15", 1), ColorMode::Rgb).unwrap();
        assert!(Arc::ptr_eq(&tables(&a), &tables(&b)), "materials alike");
        assert!(!Arc::ptr_eq(&tables(&a), &tables(&other)), "another outer roughness");
        // Once no material holds it, the next one builds its own (unless
        // a test running beside this one holds one alike), which is equal.
        let kept = (*tables(&a)).clone();
        drop((a, b));
        let own = Material::from_json(&two_coats(), ColorMode::Rgb).unwrap();
        assert!(*tables(&own) == kept, "a build of its own differs from the shared term");
    }

    /// The innermost coat's widening under the coats above, computed once
    /// per material (`add_blurred`), gives every value the per-query
    /// derivation gives (bit for bit: the same arithmetic), and a stack
    /// that the coats above do not blur (a Beckmann innermost coat) has
    /// none.
    #[test]
    fn blurred_widening_once_per_material_equals_the_per_query_one() {
        let json = two_coats().replace(r#""alpha": 0.3, "int_ior": 1.7"#, r#""alpha": 0.05, "int_ior": 1.8"#);
        let m = Material::from_json(&json, ColorMode::Rgb).unwrap();
        let mut plain = m.clone();
        let strip = |m: &mut Material| {
            let Model::Stack(s) = m.model_mut() else { panic!("not a stack") };
            let Some(LayerTables::Fixed(t)) = &mut s.layers[1].tables else { panic!("no tables") };
            let had = t.blurred.is_some();
            Arc::make_mut(t).blurred = None;
            had
        };
        assert!(strip(&mut plain), "no widening computed at the build");
        let ctx = Context::default();
        for (i, o) in [(0.0, 10.0), (30.0, 35.0), (60.0, 55.0), (75.0, 80.0), (45.0, 0.0)] {
            let (wi, wo) = (crate::testkit::dir(i, 0.0), crate::testkit::dir(o, 180.0));
            let (x, y) = (m.eval(&ctx, &Query::RGB, wi, wo), plain.eval(&ctx, &Query::RGB, wi, wo));
            assert!(x == y && x.x > 0.0, "at {i}° / {o}°: {x} once per material, {y} per query");
            assert_eq!(m.pdf(&ctx, &Query::RGB, wi, wo), plain.pdf(&ctx, &Query::RGB, wi, wo));
        }
        let beckmann =
            json.replacen(r#""distribution": "ggx", "alpha": 0.05"#, r#""distribution": "beckmann", "alpha": 0.05"#, 1);
        let mut b = Material::from_json(&beckmann, ColorMode::Rgb).unwrap();
        assert!(!strip(&mut b), "a Beckmann innermost coat is not blurred");
    }
}
