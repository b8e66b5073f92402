//! One rough coat over a Lambert base, in the corrected closed form: the
//! [`Stack`](crate::models::coating::Stack) of `coating.rs` specialised for
//! the plastic-like material that renderers use most (Mitsuba's
//! `roughplastic` is this model), so that it costs what a hand-written
//! plugin costs.
//!
//! The formulas are `coating.rs`'s (its `Layer` methods are called for the
//! interface lobe, the refractions and the absorption); the values equal the
//! general stack's to rounding, 1e-6 relative, the pdf and the sampled
//! directions exactly (`tests/coating.rs`,
//! `coat_over_lambert_kernel_equals_the_stack`). What is saved per query:
//! binding the layer and the base, dispatching on the base at each use, the
//! internal-reflection series (a constant here: 1 / (1 − ρ F_int ā)), the
//! second lookup of T(θi), and without absorption the two refractions: the
//! base's term ρ/π cos θo' · T T S · cos θo / (η² cos θo') is ρ S T T cos θo / (π η²).
//!
//! Used by `Material` when the coat's parameters are constant, the
//! interface is rough with η > 1, the form is corrected and the mode closed,
//! and only for queries that enable every lobe and component (others take
//! the general stack). The base's reflectance may vary (a texture, or any
//! spectrum in the spectral modes, where hosts pass even constants per
//! wavelength): [`CoatLambert::at`] then derives the series and the diffuse
//! term from each query's ρ.

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::frame::reflect;
use crate::material::{Query, SpecParam};
use crate::models::coating::TABLE_RES;
use crate::models::coating::{Form, Interface, Layer, Sampling, TableRef, Tables};
use crate::models::lambert::Lambert;
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3, Vec4};
use std::sync::Arc;

/// How the diffuse term reads the interface's transmittance.
#[derive(Clone, Debug)]
enum Transmit {
    /// Lossless form: the shared T table, absorption along the Snell directions.
    Lossless,
    /// Physical form without absorption: T_0(μ).
    Physical(Box<[f32; TABLE_RES]>),
    /// Physical form with absorption: T_τ(μ) per channel (the interface's
    /// tables read at each channel's optical depth).
    Absorbed(Box<[[f32; TABLE_RES]; 4]>),
}

/// The bound parameters of the coat and the base, and the constants of the
/// closed form.
#[derive(Clone, Debug)]
pub struct CoatLambert {
    interface: Interface,
    eta: f32,
    sigma_d: Spectrum,
    specular: Spectrum,
    tables: Arc<Tables>,
    sampling: Sampling,
    /// The internal-reflection series of a diffuse base: 1 / (1 − ρ r̄_τ)
    /// in the physical form, 1 / (1 − ρ F_int ā) in the lossless one.
    series: Spectrum,
    /// What the series divides by ρ: r̄_τ (physical) or F_int ā (lossless).
    series_k: Spectrum,
    /// The base's reflectance when it varies per query (`series`,
    /// `diffuse` and `exit` then hold those of ρ = 0.5, unused).
    varying: Option<SpecParam>,
    /// ρ · series / (π η²): the base's term is this times T(θi) T(θo) cos θo
    /// without absorption (the refracted cosine cancels against the
    /// Jacobian of the refraction).
    diffuse: Spectrum,
    /// The transmittances of the diffuse term.
    transmit: Transmit,
    /// What the base sends back out of the coat (`Layer::exit_energy`, the
    /// local sampling weight), of the constant reflectance.
    exit: f32,
    /// What `Layer::exit_energy` multiplies ρ · series by: t̄_τ (physical)
    /// or 1 − F_int (lossless), a constant of the coat; a varying base's
    /// weight is then read from its series (`at_varying`).
    exit_out: Spectrum,
}

impl CoatLambert {
    /// The kernel of a coat (`interface` rough, `eta` > 1) over a Lambert
    /// base of `reflectance`; None where the general stack must be used.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        interface: Interface,
        eta: f32,
        sigma_d: Spectrum,
        specular: Spectrum,
        tables: Arc<Tables>,
        reflectance: Spectrum,
        varying: Option<SpecParam>,
        sampling: Sampling,
        form: Form,
    ) -> Option<Self> {
        if matches!(interface, Interface::Smooth) || !(eta > 1.0 && eta.is_finite()) || form == Form::Published {
            return None;
        }
        let mut k = Self {
            interface,
            eta,
            sigma_d,
            specular,
            tables,
            sampling,
            series: Vec4::ONE,
            series_k: Vec4::ZERO,
            varying,
            diffuse: Vec4::ZERO,
            transmit: Transmit::Lossless,
            exit: 0.0,
            exit_out: Vec4::ZERO,
        };
        // Stack::series for a diffuse base: ρ̄ is the base's albedo estimate.
        let l = k.layer();
        let t = l.tables.unwrap();
        let (series_k, exit_out) = match form {
            Form::Physical => (t.r_bar(sigma_d), t.t_bar(sigma_d)),
            _ => (t.f_int() * l.mean_round_trip(), Vec4::splat(1.0 - t.f_int())),
        };
        let transmit = match form {
            Form::Physical if sigma_d == Vec4::ZERO => Transmit::Physical(Box::new(k.tables.absorbed.t[0])),
            Form::Physical => Transmit::Absorbed(Box::new(std::array::from_fn(|c| {
                let (i, j, w) = k.tables.absorbed.node(sigma_d[c]);
                debug_assert!(w == 0.0 && i == j, "a constant absorption has a node per channel");
                k.tables.absorbed.t[i]
            }))),
            _ => Transmit::Lossless,
        };
        k.series_k = series_k;
        k.exit_out = exit_out;
        k.transmit = transmit;
        k.exit = k.exit_energy(reflectance);
        (k.series, k.diffuse) = k.base_terms(reflectance);
        Some(k)
    }

    /// The series and the diffuse term of a base of reflectance ρ.
    #[inline]
    fn base_terms(&self, reflectance: Spectrum) -> (Spectrum, Spectrum) {
        let series = (Vec4::ONE - reflectance * self.series_k).max(Vec4::splat(1e-3)).recip();
        (series, reflectance * series * (std::f32::consts::FRAC_1_PI / (self.eta * self.eta)))
    }

    /// `Layer::exit_energy` of a base of reflectance ρ (as the general
    /// stack computes it, so that the two sample alike).
    #[inline]
    fn exit_energy(&self, reflectance: Spectrum) -> f32 {
        self.layer().exit_energy(reflectance, !matches!(self.transmit, Transmit::Lossless))
    }

    /// The kernel at query `q`: the constants, or those of the query's ρ
    /// (out of line: a constant base's query inlines only the copy).
    #[inline]
    pub fn at(&self, q: &Query) -> CoatLambertAt<'_> {
        match &self.varying {
            None => CoatLambertAt { k: self, diffuse: self.diffuse, exit: self.exit },
            Some(p) => self.at_varying(p, q),
        }
    }

    /// `Layer::exit_energy` of the query's ρ is ρ t̄ · series (its series
    /// is the base term's, the same expression), so it is read from the
    /// series and the constant [`Self::exit_out`], in the same operations:
    /// the same bits, without the coat's tables per query.
    #[inline(never)]
    fn at_varying(&self, p: &SpecParam, q: &Query) -> CoatLambertAt<'_> {
        let reflectance = p.get(q);
        let (series, diffuse) = self.base_terms(reflectance);
        // Only local sampling reads the weight.
        let exit = if self.sampling == Sampling::Local {
            let e = reflectance * self.exit_out * series;
            (e.x + e.y + e.z) / 3.0
        } else {
            0.0
        };
        CoatLambertAt { k: self, diffuse, exit }
    }

    /// Whether a query may use the kernel: every lobe and component enabled.
    #[inline]
    pub fn handles(&self, ctx: &Context) -> bool {
        ctx.component == u32::MAX
            && ctx.is_enabled(flags::GLOSSY_REFLECTION, 0)
            && ctx.is_enabled(flags::DIFFUSE_REFLECTION, 1)
    }

    /// Bytes held on the heap (the interface tables are shared with the material).
    pub fn heap_bytes(&self) -> usize {
        match self.transmit {
            Transmit::Lossless => 0,
            Transmit::Physical(_) => std::mem::size_of::<[f32; TABLE_RES]>(),
            Transmit::Absorbed(_) => std::mem::size_of::<[[f32; TABLE_RES]; 4]>(),
        }
    }

    #[inline]
    fn layer(&self) -> Layer<'_> {
        Layer {
            interface: self.interface,
            eta: self.eta,
            sigma_d: self.sigma_d,
            specular: self.specular,
            tables: Some(TableRef::fixed(&self.tables)),
        }
    }

    /// What depends on wi alone: Stack::p_spec with both lobes enabled,
    /// T(θi) and the diffuse term's transmittance at θi.
    #[inline]
    fn at_wi(&self, l: &Layer, wi: Vec3, exit: f32) -> AtWi {
        let (r, tr) = (self.tables.r(wi.z), self.tables.t(wi.z));
        let p = l.spec_probability(self.sampling, wi, r, tr, || exit);
        let t_diffuse = match &self.transmit {
            Transmit::Physical(t) => Vec4::splat(Tables::lookup(t, wi.z)),
            Transmit::Absorbed(a) => Vec4::from_array(std::array::from_fn(|c| Tables::lookup(&a[c], wi.z))),
            Transmit::Lossless => Vec4::splat(tr),
        };
        AtWi { p, t_wi: tr, t_diffuse }
    }

    /// Stack::eval_pdf_with: wi, wo above the surface, `w` what depends on
    /// wi alone ([`Self::at_wi`]).
    #[inline(always)]
    fn eval_pdf_with(&self, l: &Layer, wi: Vec3, wo: Vec3, w: &AtWi, diffuse: Spectrum) -> (Spectrum, f32) {
        let (p, t_wi) = (w.p, w.t_wi);
        let (mut value, spec_pdf) = l.spec_eval_pdf(wi, wo);
        let mut pdf = if p > 0.0 { p * spec_pdf } else { 0.0 };
        pdf += (1.0 - p) * warp::cosine_hemisphere_pdf(wo);
        match &self.transmit {
            Transmit::Physical(t) => {
                value += diffuse * (w.t_diffuse.x * Tables::lookup(t, wo.z) * wo.z);
            }
            Transmit::Absorbed(a) => {
                let t = |mu: f32| Vec4::from_array(std::array::from_fn(|c| Tables::lookup(&a[c], mu)));
                value += diffuse * w.t_diffuse * t(wo.z) * wo.z;
            }
            Transmit::Lossless if self.sigma_d == Vec4::ZERO => {
                value += diffuse * (t_wi * self.tables.t(wo.z) * wo.z);
            }
            Transmit::Lossless => {
                if let (Some(wi_in), Some(wo_in)) = (l.inside(wi), l.inside(wo)) {
                    value += diffuse * l.absorption(wi_in, wo_in) * (t_wi * self.tables.t(wo.z) * wo.z);
                }
            }
        }
        (value, pdf)
    }
}

/// What the kernel's queries at one wi share: the probability of the coat's
/// lobe, T(θi) and the diffuse term's transmittance at θi (per channel with
/// absorption).
struct AtWi {
    p: f32,
    t_wi: f32,
    t_diffuse: Spectrum,
}

/// [`CoatLambert`] at one query: the kernel and its base's terms there.
#[derive(Clone, Copy, Debug)]
pub struct CoatLambertAt<'a> {
    k: &'a CoatLambert,
    diffuse: Spectrum,
    /// [`CoatLambert::exit_energy`] of this reflectance (local sampling's
    /// weight; unused, 0 for a varying base, in global sampling).
    exit: f32,
}

impl Bsdf for CoatLambert {
    fn flags(&self) -> u32 {
        CoatLambertAt::FLAGS
    }

    /// A constant base's kernel (`at` for a varying one).
    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        debug_assert!(self.varying.is_none(), "a varying base is evaluated through CoatLambert::at");
        self.at(&Query::RGB).eval_pdf(ctx, wi, wo)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        debug_assert!(self.varying.is_none(), "a varying base is sampled through CoatLambert::at");
        self.at(&Query::RGB).sample(ctx, wi, u1, u2)
    }
}

impl Bsdf for CoatLambertAt<'_> {
    fn flags(&self) -> u32 {
        Self::FLAGS
    }

    #[inline]
    fn eval_pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        let k = self.k;
        let l = k.layer();
        k.eval_pdf_with(&l, wi, wo, &k.at_wi(&l, wi, self.exit), self.diffuse)
    }

    #[inline]
    fn sample(&self, _ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if wi.z <= 0.0 {
            return None;
        }
        let l = self.k.layer();
        self.sample_with(&l, wi, u1, u2, &self.k.at_wi(&l, wi, self.exit))
    }

    /// What depends on wi alone ([`CoatLambert::at_wi`]) read once for
    /// both halves.
    #[inline]
    fn eval_pdf_sample(
        &self,
        _ctx: &Context,
        wi: Vec3,
        wo: Vec3,
        u1: f32,
        u2: Vec2,
    ) -> ((Spectrum, f32), Option<Sample>) {
        if wi.z <= 0.0 {
            return ((Vec4::ZERO, 0.0), None);
        }
        let k = self.k;
        let l = k.layer();
        let w = k.at_wi(&l, wi, self.exit);
        let e = if wo.z > 0.0 { k.eval_pdf_with(&l, wi, wo, &w, self.diffuse) } else { (Vec4::ZERO, 0.0) };
        (e, self.sample_with(&l, wi, u1, u2, &w))
    }
}

impl CoatLambertAt<'_> {
    const FLAGS: u32 = (Lambert::FLAGS | flags::GLOSSY_REFLECTION | flags::FRONT_SIDE) & !flags::BACK_SIDE;

    /// `sample` given what depends on wi alone.
    #[inline(always)]
    fn sample_with(&self, l: &Layer, wi: Vec3, u1: f32, u2: Vec2, w: &AtWi) -> Option<Sample> {
        let k = self.k;
        let (wo, sampled_type, sampled_component) = if u1 < w.p {
            let m = l.interface.sample_visible_normal(wi, u2);
            (reflect(wi, m), flags::GLOSSY_REFLECTION, 0)
        } else {
            // The diffuse base's light, proposed outside (see coating.rs).
            (warp::square_to_cosine_hemisphere(u2), flags::DIFFUSE_REFLECTION, 1)
        };
        if wo.z <= 0.0 {
            return None;
        }
        let (value, pdf) = k.eval_pdf_with(l, wi, wo, w, self.diffuse);
        // Positive and finite, tested as a vector lane (NaN fails both
        // comparisons): `pdf.is_finite()`, and the two scalar comparisons
        // too, compiled to a classification of its bits.
        if !crate::material::positive_finite_lanes(Vec4::splat(pdf)).all() {
            return None;
        }
        Some(Sample { wo, pdf, eta: 1.0, weight: value / pdf, sampled_type, sampled_component })
    }
}
