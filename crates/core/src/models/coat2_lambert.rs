//! Two rough coats over a Lambert base, in the physical form: the
//! [`Stack`](crate::models::coating::Stack) of `coating.rs` specialised for
//! two coats of constant parameters, as `coat_lambert.rs` is for one, so
//! that a second coat costs about what the first does (issue #15).
//!
//! The formulas are the general stack's, term for term and in the same
//! order (its `Layer` methods are called for the interface lobes, the
//! refractions, the lobe probabilities and the albedo estimates); the
//! values equal the general stack's to 1e-6 relative, the pdfs and the
//! sampled directions exactly (`tests/coating.rs`,
//! `two_coats_over_lambert_kernel_equals_the_stack`). What the general
//! stack computes per query and the kernel once per material (or, for a
//! varying base reflectance, once per query instead of at every level and
//! lobe): binding the layers and the base, the inner level's albedo
//! estimate (its tables read at a typical angle), both levels' exit
//! energies (local sampling's weights), the outer coat's
//! internal-reflection series and the added tables' series; dispatching on
//! the base and on which lobes a query enables at every level; and within
//! one sample, the two lobe probabilities at wi and the refraction of wi,
//! which the general stack computes once to pick a lobe and again to weigh
//! the sample.
//!
//! The stack, for wi, wo outside and wi', wo' refracted into the outer
//! coat (η0 its relative IOR, η1 the inner coat's):
//!
//!   f cos θo = f_r0(wi, wo) + D(wi, wo)
//!            + f_r1(wi', wo') · T0(θi) T0(θo) / (1 − A1 r̄0) · cos θo / (η0² cos θo'),
//!
//! D the base's term from the coats' added tables
//! ([`StackDiffuse`]), T0 and r̄0 the outer coat's absorbed transmittance
//! and internal reflectance ([`Absorbed`](crate::models::coating::Absorbed))
//! and A1 the albedo estimate of the inner coat over the base. Its pdf is
//! the mixture
//!
//!   p0 · pdf_r0(wi, wo) + (1 − p0) · (p1 · pdf_r1(wi', wo') + (1 − p1) · cos θo'/π)
//!                                  · cos θo / (η0² cos θo'),
//!
//! the base's light proposed by the cosine distribution between the coats
//! when η1 > 1 (inside the inner coat and refracted out when η1 < 1), as
//! the general stack proposes it.
//!
//! Used by `Material` when both coats are rough with constant roughness,
//! absorption and specular scale (any η ≠ 1), the form is physical and the
//! mode closed, and only for queries that enable every lobe and component
//! (others take the general stack). The base's reflectance may vary (a
//! texture, or any spectrum in the spectral modes): [`Coat2Lambert::at`]
//! then derives the base's terms from each query's ρ.

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::frame::reflect;
use crate::material::{Query, SpecParam};
use crate::models::coating::{
    level_albedo, Form, Interface, Layer, Sampling, StackDiffuse, TableRef, Tables, TABLE_RES,
};
use crate::models::lambert::Lambert;
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3, Vec4};
use std::sync::Arc;

/// A transmittance over cos θ: one table for every channel, or one per
/// channel (read exactly as `Absorbed::t` and `StackDiffuse::t` read them).
#[derive(Clone, Debug)]
enum Rows {
    One(Box<[f32; TABLE_RES]>),
    Four(Box<[[f32; TABLE_RES]; 4]>),
}

impl Rows {
    /// The rows of four channels, one if they are the same.
    fn of(rows: [&[f32; TABLE_RES]; 4]) -> Self {
        if rows.iter().all(|r| *r == rows[0]) {
            Rows::One(Box::new(*rows[0]))
        } else {
            Rows::Four(Box::new(rows.map(|r| *r)))
        }
    }

    #[inline]
    fn at(&self, mu: f32) -> Spectrum {
        match self {
            Rows::One(t) => Vec4::splat(Tables::lookup(t, mu)),
            Rows::Four(t) => Vec4::from_array(std::array::from_fn(|c| Tables::lookup(&t[c], mu))),
        }
    }

    fn heap_bytes(&self) -> usize {
        match self {
            Rows::One(_) => std::mem::size_of::<[f32; TABLE_RES]>(),
            Rows::Four(_) => std::mem::size_of::<[[f32; TABLE_RES]; 4]>(),
        }
    }
}

/// One coat's bound parameters.
#[derive(Clone, Debug)]
pub(crate) struct Coat {
    pub(crate) interface: Interface,
    pub(crate) eta: f32,
    pub(crate) sigma_d: Spectrum,
    pub(crate) specular: Spectrum,
    pub(crate) tables: Arc<Tables>,
}

impl Coat {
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
}

/// What depends on the base's reflectance ρ.
#[derive(Clone, Copy, Debug)]
struct BaseTerms {
    /// ρ / (1 − ρ R̄) of the added tables: the base's term is this times
    /// T(θi) T(θo) cos θo / (π η²).
    diffuse: Spectrum,
    /// The outer coat's internal-reflection series 1 / (1 − A1 r̄0), A1 the
    /// albedo estimate of the inner coat over the base.
    series: Spectrum,
    /// `Layer::exit_energy` of the outer coat over A1 and of the inner coat
    /// over ρ (local sampling's weights; 0, unused, in global sampling for a
    /// varying base).
    exit: [f32; 2],
}

/// The bound parameters of the coats and the base, and the constants of
/// the closed form.
#[derive(Clone, Debug)]
pub struct Coat2Lambert {
    coats: [Coat; 2],
    sampling: Sampling,
    /// The coats' added tables (their T and R̄ over the base).
    added: Arc<StackDiffuse>,
    /// T(μ) of the added tables.
    t_added: Rows,
    /// T0_τ(μ): the outer coat's absorbed transmittance at its optical depths.
    t_outer: Rows,
    /// The inner coat's base light is proposed between the coats (η1 > 1).
    exit_between: bool,
    /// The base's reflectance when it varies per query (`base` then holds
    /// the terms of ρ = 0.5, unused).
    varying: Option<SpecParam>,
    base: BaseTerms,
}

impl Coat2Lambert {
    /// The kernel of two rough coats (outer first; parameters bound) over a
    /// Lambert base of `reflectance` with the coats' added tables `added`,
    /// in the physical form; None where the general stack must be used.
    pub(crate) fn new(
        coats: [Coat; 2],
        added: Arc<StackDiffuse>,
        reflectance: Spectrum,
        varying: Option<SpecParam>,
        sampling: Sampling,
    ) -> Option<Self> {
        if coats.iter().any(|c| matches!(c.interface, Interface::Smooth) || c.eta == 1.0 || !c.eta.is_finite()) {
            return None;
        }
        // T0_τ per channel, as `Absorbed::t` reads it: the channel's node
        // when τ is one (a constant absorption has a node per channel).
        let outer = &coats[0];
        let a = &outer.tables.absorbed;
        let t_outer = if outer.sigma_d == Vec4::ZERO || a.tau.len() == 1 {
            Rows::One(Box::new(a.t[0]))
        } else {
            let mut rows = [&a.t[0]; 4];
            for (c, row) in rows.iter_mut().enumerate() {
                let (i, _, w) = a.node(outer.sigma_d[c]);
                if w != 0.0 {
                    return None;
                }
                *row = &a.t[i];
            }
            Rows::Four(Box::new(rows.map(|r| *r)))
        };
        let t_added = Rows::of([&added.t[0], &added.t[1], &added.t[2], &added.t[3]]);
        let exit_between = coats[1].eta > 1.0;
        let mut k = Self {
            coats,
            sampling,
            added,
            t_added,
            t_outer,
            exit_between,
            varying: None,
            base: BaseTerms { diffuse: Vec4::ZERO, series: Vec4::ONE, exit: [0.0; 2] },
        };
        k.base = k.base_terms(reflectance, true);
        k.varying = varying;
        Some(k)
    }

    /// The base's terms of reflectance ρ, as the general stack computes
    /// them (its `tabulated`, `through` and `p_spec`); the exit energies
    /// only if `exit`.
    #[inline]
    fn base_terms(&self, rho: Spectrum, exit: bool) -> BaseTerms {
        let (l0, l1) = (self.coats[0].layer(), self.coats[1].layer());
        let floor = Vec4::splat(1e-3);
        let a1 = level_albedo(&l1, rho, Form::Physical);
        let r_bar = l0.tables.unwrap().r_bar(l0.sigma_d);
        let series = (Vec4::ONE - a1 * r_bar).max(floor).recip();
        let diffuse = rho * (Vec4::ONE - rho * self.added.r_bar).max(floor).recip();
        let exit = if exit { [l0.exit_energy(a1, true), l1.exit_energy(rho, true)] } else { [0.0; 2] };
        BaseTerms { diffuse, series, exit }
    }

    /// The kernel at query `q`: the constants, or those of the query's ρ.
    #[inline]
    pub fn at(&self, q: &Query) -> Coat2LambertAt<'_> {
        match &self.varying {
            None => Coat2LambertAt { k: self, base: self.base },
            // Only local sampling reads the exit energies.
            Some(p) => Coat2LambertAt { k: self, base: self.base_terms(p.get(q), self.sampling == Sampling::Local) },
        }
    }

    /// `f` of the kernel at query `q` ([`Self::at`]), in a function of its
    /// own: inlined into `Material`'s boundary functions, this kernel's
    /// code slowed the one-coat kernel's varying-base path there (the
    /// textured and spectral rows of `bench --parts effects`, +9 ns).
    #[inline(never)]
    pub fn with_at<R>(&self, q: &Query, f: impl FnOnce(&Coat2LambertAt<'_>) -> R) -> R {
        f(&self.at(q))
    }

    /// Whether a query may use the kernel: every lobe and component enabled.
    #[inline]
    pub fn handles(&self, ctx: &Context) -> bool {
        ctx.component == u32::MAX
            && ctx.is_enabled(flags::GLOSSY_REFLECTION, 0)
            && ctx.is_enabled(flags::DIFFUSE_REFLECTION, 2)
    }

    /// Bytes held on the heap (the interface and added tables are shared
    /// with the material).
    pub fn heap_bytes(&self) -> usize {
        self.t_added.heap_bytes() + self.t_outer.heap_bytes()
    }

    /// The base's term D(wi, wo) (`StackDiffuse::eval`), T(θi) given.
    #[inline]
    fn added(&self, base: &BaseTerms, t_wi: Spectrum, wo: Vec3) -> Spectrum {
        base.diffuse * t_wi * self.t_added.at(wo.z) * (wo.z * std::f32::consts::FRAC_1_PI / self.added.eta2)
    }
}

/// What the kernel's queries at one wi share.
struct AtWi {
    /// The probability of the outer coat's lobe.
    p0: f32,
    /// wi refracted into the outer coat (None: totally reflected, η0 < 1).
    wi_in: Option<Vec3>,
    /// The probability of the inner coat's lobe at `wi_in` (0 without it).
    p1: f32,
    /// T(θi) of the added tables and T0_τ(θi).
    t_added: Spectrum,
    t_outer: Spectrum,
}

/// [`Coat2Lambert`] at one query: the kernel and its base's terms there.
#[derive(Clone, Copy, Debug)]
pub struct Coat2LambertAt<'a> {
    k: &'a Coat2Lambert,
    base: BaseTerms,
}

impl Bsdf for Coat2Lambert {
    fn flags(&self) -> u32 {
        Coat2LambertAt::FLAGS
    }

    /// A constant base's kernel (`at` for a varying one).
    #[inline]
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        debug_assert!(self.varying.is_none(), "a varying base is evaluated through Coat2Lambert::at");
        self.at(&Query::RGB).eval_pdf(ctx, wi, wo)
    }

    #[inline]
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        debug_assert!(self.varying.is_none(), "a varying base is sampled through Coat2Lambert::at");
        self.at(&Query::RGB).sample(ctx, wi, u1, u2)
    }
}

impl Coat2LambertAt<'_> {
    const FLAGS: u32 = (Lambert::FLAGS | flags::GLOSSY_REFLECTION | flags::FRONT_SIDE) & !flags::BACK_SIDE;

    /// What depends on wi alone (wi above the surface): the general
    /// stack's `p_spec` of both levels, the refraction of wi and the
    /// transmittances at θi.
    #[inline]
    fn at_wi(&self, l0: &Layer, l1: &Layer, wi: Vec3) -> AtWi {
        let k = self.k;
        let exit = self.base.exit;
        let t0 = &k.coats[0].tables;
        let p0 = l0.spec_probability(k.sampling, wi, t0.r(wi.z), t0.t(wi.z), || exit[0]);
        let wi_in = l0.inside(wi);
        let p1 = match wi_in {
            Some(w) if w.z > 0.0 => {
                let t1 = &k.coats[1].tables;
                l1.spec_probability(k.sampling, w, t1.r(w.z), t1.t(w.z), || exit[1])
            }
            _ => 0.0,
        };
        AtWi { p0, wi_in, p1, t_added: k.t_added.at(wi.z), t_outer: k.t_outer.at(wi.z) }
    }

    /// The outer coat's factor on the inner coat's lobe (the general
    /// stack's `through`), T0_τ(θi) given.
    #[inline]
    fn through(&self, t_outer_wi: Spectrum, wo: Vec3) -> Spectrum {
        t_outer_wi * self.k.t_outer.at(wo.z) * self.base.series
    }

    /// f · cos θo alone: the general stack's `eval` (wi, wo above the surface).
    #[inline]
    fn eval_value(&self, l0: &Layer, l1: &Layer, wi: Vec3, wo: Vec3) -> Spectrum {
        let k = self.k;
        let mut value = l0.spec_eval_pdf(wi, wo).0;
        value += k.added(&self.base, k.t_added.at(wi.z), wo);
        let (Some(wi_in), Some(wo_in)) = (l0.inside(wi), l0.inside(wo)) else {
            return value;
        };
        if wi_in.z <= 0.0 || wo_in.z <= 0.0 {
            return value;
        }
        let below = l1.spec_eval_pdf(wi_in, wo_in).0;
        if below == Vec4::ZERO {
            return value;
        }
        let jacobian = wo.z / (l0.eta * l0.eta * wo_in.z);
        value + below * self.through(k.t_outer.at(wi.z), wo) * jacobian
    }

    /// (eval, pdf): the general stack's `eval_pdf_with` of both levels
    /// (wi, wo above the surface), `w` what depends on wi alone.
    #[inline]
    fn eval_pdf_with(&self, l0: &Layer, l1: &Layer, wi: Vec3, wo: Vec3, w: &AtWi) -> (Spectrum, f32) {
        let k = self.k;
        let p0 = w.p0;
        let (mut value, spec_pdf) = l0.spec_eval_pdf(wi, wo);
        value += k.added(&self.base, w.t_added, wo);
        let mut pdf = if p0 > 0.0 { p0 * spec_pdf } else { 0.0 };
        let (Some(wi_in), Some(wo_in)) = (w.wi_in, l0.inside(wo)) else {
            return (value, pdf);
        };
        let jacobian = wo.z / (l0.eta * l0.eta * wo_in.z);
        // The inner level: its lobe, and the base's pdf (its value is the
        // added tables' term above).
        let (f_below, p_below) = if wi_in.z <= 0.0 || wo_in.z <= 0.0 {
            (Vec4::ZERO, 0.0)
        } else {
            let p1 = w.p1;
            let (v1, spec_pdf1) = l1.spec_eval_pdf(wi_in, wo_in);
            let mut pdf1 = if p1 > 0.0 { p1 * spec_pdf1 } else { 0.0 };
            let mut base_pdf = p1 < 1.0;
            if base_pdf && k.exit_between {
                pdf1 += (1.0 - p1) * warp::cosine_hemisphere_pdf(wo_in);
                base_pdf = false;
            }
            if base_pdf {
                if let (Some(wi_2), Some(wo_2)) = (l1.inside(wi_in), l1.inside(wo_in)) {
                    let jacobian1 = wo_in.z / (l1.eta * l1.eta * wo_2.z);
                    let p_base = if wi_2.z <= 0.0 || wo_2.z <= 0.0 { 0.0 } else { warp::cosine_hemisphere_pdf(wo_2) };
                    pdf1 += (1.0 - p1) * p_base * jacobian1;
                }
            }
            (v1, pdf1)
        };
        if p0 < 1.0 {
            pdf += (1.0 - p0) * p_below * jacobian;
        }
        if f_below != Vec4::ZERO {
            value += f_below * self.through(w.t_outer, wo) * jacobian;
        }
        (value, pdf)
    }

    /// `sample` given what depends on wi alone (wi above the surface): the
    /// general stack's `pick` of both levels, then the sample weighted by
    /// the whole stack.
    #[inline]
    fn sample_with(&self, l0: &Layer, l1: &Layer, wi: Vec3, u1: f32, u2: Vec2, w: &AtWi) -> Option<Sample> {
        let p0 = w.p0;
        let (wo, sampled_type, sampled_component) = if u1 < p0 {
            let (m, _) = l0.interface.sample_visible(wi, u2);
            (reflect(wi, m), flags::GLOSSY_REFLECTION, 0)
        } else {
            let u1 = ((u1 - p0) / (1.0 - p0)).min(1.0 - f32::EPSILON);
            let wi_in = w.wi_in?;
            if wi_in.z <= 0.0 {
                return None;
            }
            let p1 = w.p1;
            let (wo_in, sampled_type, sampled_component) = if u1 < p1 {
                let (m, _) = l1.interface.sample_visible(wi_in, u2);
                (reflect(wi_in, m), flags::GLOSSY_REFLECTION, 1)
            } else if self.k.exit_between {
                // The base's light, proposed between the coats (see coating.rs).
                (warp::square_to_cosine_hemisphere(u2), flags::DIFFUSE_REFLECTION, 2)
            } else {
                // Lambert's sample inside the inner coat, refracted out.
                let wi_2 = l1.inside(wi_in)?;
                if wi_2.z <= 0.0 {
                    return None;
                }
                let wo_2 = warp::square_to_cosine_hemisphere(u2);
                // (Lambert's test pdf > 0; the pdf is never NaN.)
                if warp::cosine_hemisphere_pdf(wo_2) <= 0.0 {
                    return None;
                }
                (l1.outside(wo_2)?, flags::DIFFUSE_REFLECTION, 2)
            };
            if wo_in.z <= 0.0 {
                return None;
            }
            (l0.outside(wo_in)?, sampled_type, sampled_component)
        };
        if wo.z <= 0.0 {
            return None;
        }
        let (value, pdf) = self.eval_pdf_with(l0, l1, wi, wo, w);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(Sample { wo, pdf, eta: 1.0, weight: value / pdf, sampled_type, sampled_component })
    }
}

impl Bsdf for Coat2LambertAt<'_> {
    fn flags(&self) -> u32 {
        Self::FLAGS
    }

    #[inline]
    fn eval(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec4::ZERO;
        }
        let (l0, l1) = (self.k.coats[0].layer(), self.k.coats[1].layer());
        self.eval_value(&l0, &l1, wi, wo)
    }

    #[inline]
    fn eval_pdf(&self, _ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        let (l0, l1) = (self.k.coats[0].layer(), self.k.coats[1].layer());
        self.eval_pdf_with(&l0, &l1, wi, wo, &self.at_wi(&l0, &l1, wi))
    }

    #[inline]
    fn sample(&self, _ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if wi.z <= 0.0 {
            return None;
        }
        let (l0, l1) = (self.k.coats[0].layer(), self.k.coats[1].layer());
        self.sample_with(&l0, &l1, wi, u1, u2, &self.at_wi(&l0, &l1, wi))
    }

    /// What depends on wi alone ([`Coat2LambertAt::at_wi`]) read once for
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
        let (l0, l1) = (self.k.coats[0].layer(), self.k.coats[1].layer());
        let w = self.at_wi(&l0, &l1, wi);
        let e = if wo.z > 0.0 { self.eval_pdf_with(&l0, &l1, wi, wo, &w) } else { (Vec4::ZERO, 0.0) };
        (e, self.sample_with(&l0, &l1, wi, u1, u2, &w))
    }
}
