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
use crate::material::registry::Declared;
use crate::material::{
    err, field, sane_nonneg, Bound, ErrorKind, FieldDoc, Fields, FloatParam, Host, ModelDoc, ParamError, Parser, Query,
    SpecParam,
};
use crate::microfacet::{BeckmannExact, Distribution, Ggx};
use crate::models::coat2_lambert::{Coat, Coat2Lambert};
use crate::models::coat_lambert::CoatLambert;
use crate::models::coating::{
    absorption_nodes, fill_albedos, AlbedoEstimate as _, AlphaTables, Form, Interface, Layer, Sampling, StackDiffuse,
    TableRef, Tables, MAX_LAYERS,
};
use crate::models::lambert::LambertDesc;
use crate::models::torrance_sparrow::{MicrofacetKind, TorranceSparrowDesc};
use crate::models::{bind_leaf, components_of, heap_bytes_of, Masking, Model};
use glam::Vec4;
use std::sync::Arc;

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
        // Each level's albedo estimate, once, from three layers on (one
        // layer asks only for its base's, which the base holds; two ask for
        // the inner level's twice, what filling costs).
        let mut albedos = [Vec4::ZERO; N];
        let albedos = if layers.len() >= 3 && self.reference.is_none() {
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
