//! The microfacet interface lobe, written once: the distribution of an
//! interface ([`Interface`]), the reflection lobe of any microsurface with
//! Smith masking ([`Facet`]: D, G1, the value and the visible-normal pdf,
//! used by `torrancesparrow`, the coats' specular lobe and the walk), the
//! rough dielectric's refraction (the generalised half vector, the BTDF and
//! its pdf) and the sampling of reflection or refraction at a visible normal
//! (the walk's vertices and the coats' tables).
//!
//! Conventions as everywhere in lamina: directions in the local frame, both
//! pointing away from the surface; `a` (or `wi`) is the side the light or
//! the path arrives from, `eta` the relative IOR of the far side over the
//! near one.

use crate::frame::{reflect, refract};
use crate::fresnel;
use crate::microfacet::{BeckmannExact, Distribution, Ggx};
use glam::{Vec2, Vec3};

/// Below this a cosine counts as grazing (the walk's and the BTDF's guard).
pub(crate) const TINY: f32 = 1e-12;

/// What the reflection lobe needs of a microsurface: its normal
/// distribution D and Smith's G1. Every [`Distribution`] and every
/// [`Interface`] has one.
pub trait Microsurface {
    fn d(&self, m: Vec3) -> f32;
    fn g1(&self, v: Vec3, m: Vec3) -> f32;
}

impl<D: Distribution> Microsurface for D {
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        Distribution::d(self, m)
    }
    #[inline]
    fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        Distribution::g1(self, v, m)
    }
}

impl Microsurface for Interface {
    #[inline]
    fn d(&self, m: Vec3) -> f32 {
        Interface::d(self, m)
    }
    #[inline]
    fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        Interface::g1(self, v, m)
    }
}

/// The microfacet at the half vector `h` of a reflection from `wi`: its
/// density D(h) and the masking G1(wi, h) of the incoming side; the
/// reflection lobe's value and pdf follow from them.
#[derive(Clone, Copy, Debug)]
pub struct Facet {
    pub d: f32,
    pub g1_wi: f32,
}

impl Facet {
    #[inline]
    pub fn at<S: Microsurface + ?Sized>(s: &S, wi: Vec3, h: Vec3) -> Facet {
        Facet { d: s.d(h), g1_wi: s.g1(wi, h) }
    }
    /// Smith's separable G = G1(wi, h) G1(wo, h).
    #[inline]
    pub fn smith<S: Microsurface + ?Sized>(&self, s: &S, wo: Vec3, h: Vec3) -> f32 {
        self.g1_wi * s.g1(wo, h)
    }
    /// D G / (4 cos θi): the reflection lobe f_r · cos θo without Fresnel,
    /// for a masking term `g`.
    #[inline]
    pub fn reflection(&self, g: f32, wi: Vec3) -> f32 {
        self.d * g / (4.0 * wi.z)
    }
    /// The density of `wo` when the visible normal is sampled from `wi` and
    /// reflected: D G1(wi) (wi·h) / cos θi / (4 wo·h) = D G1(wi) / (4 cos θi).
    #[inline]
    pub fn reflection_pdf(&self, wi: Vec3) -> f32 {
        self.d * self.g1_wi / (4.0 * wi.z)
    }
}

/// The microfacet distribution of an interface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interface {
    /// alpha = 0: delta reflection, Snell refraction.
    Smooth,
    /// Beckmann with the exact Smith G1 (see [`BeckmannExact`]).
    Beckmann(BeckmannExact),
    Ggx(Ggx),
}

impl Interface {
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        match self {
            Interface::Smooth => 0.0,
            Interface::Beckmann(d) => Distribution::d(d, m),
            Interface::Ggx(d) => Distribution::d(d, m),
        }
    }
    #[inline]
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        match self {
            Interface::Smooth => 1.0,
            Interface::Beckmann(d) => Distribution::g1(d, v, m),
            Interface::Ggx(d) => Distribution::g1(d, v, m),
        }
    }
    /// A visible normal seen from `wi` and its density D(m) G1(wi, m) (wi·m) / cos θi
    /// (infinite for the smooth interface: a delta).
    #[inline]
    pub fn sample_visible(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        match self {
            Interface::Smooth => (Vec3::Z, f32::INFINITY),
            Interface::Beckmann(d) => Distribution::sample_visible(d, wi, u),
            Interface::Ggx(d) => Distribution::sample_visible(d, wi, u),
        }
    }
    /// The normal of [`Self::sample_visible`] without its density.
    #[inline]
    pub fn sample_visible_normal(&self, wi: Vec3, u: Vec2) -> Vec3 {
        match self {
            Interface::Smooth => Vec3::Z,
            Interface::Beckmann(d) => Distribution::sample_visible_normal(d, wi, u),
            Interface::Ggx(d) => Distribution::sample_visible_normal(d, wi, u),
        }
    }
    #[inline]
    pub fn pdf_visible(&self, wi: Vec3, m: Vec3) -> f32 {
        match self {
            Interface::Smooth => 0.0,
            Interface::Beckmann(d) => Distribution::pdf_visible(d, wi, m),
            Interface::Ggx(d) => Distribution::pdf_visible(d, wi, m),
        }
    }
}

/// One visible normal drawn by `u` from `wi` on an interface of relative IOR
/// `eta`: the reflected weight F · G1(wr) with cos θr, and the transmitted
/// weight (1 − F) · G1(wt) with |cos θt| (weight 0 where the direction does
/// not leave on its side); None where the normal faces away.
#[inline]
pub fn scatter(interface: Interface, eta: f32, wi: Vec3, u: Vec2) -> Option<(f32, f32, f32, f32)> {
    let m = interface.sample_visible_normal(wi, u);
    let c = wi.dot(m);
    if c <= 0.0 {
        return None;
    }
    let fr = fresnel::dielectric(c, eta).0;
    let wr = reflect(wi, m);
    let (rw, rz) = if wr.z > 0.0 { (fr * interface.g1(wr, m), wr.z) } else { (0.0, 1.0) };
    let (tw, tz) = transmitted(interface, eta, wi, m, fr).map_or((0.0, 1.0), |(w, wt)| (w, -wt.z));
    Some((rw, rz, tw, tz))
}

/// The light refracted through normal `m` from `wi` (Fresnel reflectance
/// `fr` at it): weight (1 − F) · G1(wt) and the direction wt; None where it
/// does not leave on the other side.
#[inline]
pub fn transmitted(interface: Interface, eta: f32, wi: Vec3, m: Vec3, fr: f32) -> Option<(f32, Vec3)> {
    match crate::frame::refract(wi, m, eta) {
        Some(wt) if wt.z < 0.0 => Some(((1.0 - fr) * interface.g1(wt, m), wt)),
        _ => None,
    }
}

/// Fresnel reflectance at a microfacet, `c` = cosine on a's side.
#[inline]
pub(crate) fn fr(c: f32, eta: f32) -> f32 {
    fresnel::dielectric(c, eta).0.clamp(0.0, 1.0)
}

/// Reflection BRDF f_r(a, b) (no cosine): F D G1 G1 / (4 cos θa cos θb).
pub(crate) fn refl_f(i: &Interface, a: Vec3, b: Vec3, eta: f32) -> f32 {
    if a.z <= TINY || b.z <= TINY {
        return 0.0;
    }
    let Some(h) = (a + b).try_normalize() else { return 0.0 };
    let (ah, bh) = (a.dot(h), b.dot(h));
    if ah <= 0.0 || bh <= 0.0 {
        return 0.0;
    }
    let facet = Facet::at(i, a, h);
    if facet.d == 0.0 {
        return 0.0;
    }
    let v = fr(ah, eta) * facet.reflection(facet.smith(i, b, h), a) / b.z;
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// Density of reflecting into `b` by visible-normal sampling from `a`, times F
/// when reflection is chosen with probability F.
pub(crate) fn refl_pdf(i: &Interface, a: Vec3, b: Vec3, eta: f32, fresnel_choice: bool) -> f32 {
    if a.z <= TINY || b.z <= TINY {
        return 0.0;
    }
    let Some(h) = (a + b).try_normalize() else { return 0.0 };
    let ah = a.dot(h);
    if ah <= 0.0 || b.dot(h) <= 0.0 {
        return 0.0;
    }
    let p = Facet::at(i, a, h).reflection_pdf(a);
    let p = if fresnel_choice { p * fr(ah, eta) } else { p };
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

/// Generalised half vector of the refraction a → b (b.z < 0), oriented up:
/// (m, a·m, b·m, (a·m + η b·m)²); None when (a, b) is no refraction pair.
#[inline]
pub(crate) fn half_t(a: Vec3, b: Vec3, eta: f32) -> Option<(Vec3, f32, f32, f32)> {
    if a.z <= TINY || b.z >= -TINY {
        return None;
    }
    let m = (-(a + eta * b)).try_normalize()?;
    let m = if m.z < 0.0 { -m } else { m };
    let (am, bm) = (a.dot(m), b.dot(m));
    if am <= 0.0 || bm >= 0.0 {
        return None;
    }
    let s = am + eta * bm;
    let denom = s * s;
    (denom > 1e-20).then_some((m, am, bm, denom))
}

/// Transmission BTDF f_t(a → b) (no cosine), the form for transport from a's
/// side into b's side (Walter 2007 eq. 21 with η_i = 1, η_o = η):
/// η² |a·m||b·m| (1 − F) D G1 G1 / (cos θa |cos θb| (a·m + η b·m)²).
/// It obeys f_t(a → b) = η² f_t(b → a; 1/η).
pub(crate) fn trans_f(i: &Interface, a: Vec3, b: Vec3, eta: f32) -> f32 {
    let Some((m, am, bm, denom)) = half_t(a, b, eta) else { return 0.0 };
    let d = i.d(m);
    if d == 0.0 {
        return 0.0;
    }
    let g = i.g1(a, m) * i.g1(b, m);
    let v = eta * eta * am * (-bm) * (1.0 - fr(am, eta)) * d * g / (a.z * (-b.z) * denom);
    if v.is_finite() {
        v
    } else {
        0.0
    }
}

/// Density of refracting into `b` by visible-normal sampling from `a`
/// (always refracting: no (1 − F) selection factor).
pub(crate) fn trans_pdf(i: &Interface, a: Vec3, b: Vec3, eta: f32) -> f32 {
    let Some((m, _, bm, denom)) = half_t(a, b, eta) else { return 0.0 };
    let p = i.pdf_visible(a, m) * eta * eta * (-bm) / denom;
    if p.is_finite() {
        p
    } else {
        0.0
    }
}

/// What an interface vertex may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Select {
    /// Reflect with probability F, else refract.
    Fresnel,
    /// Always reflect (weight carries F).
    Reflect,
    /// Always refract (weight carries 1 − F).
    Transmit,
}

/// A sampled scattering at an interface (in the sampling frame).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Scatter {
    pub dir: Vec3,
    /// f |cos| / pdf, transport from a's side (no η² factor).
    pub weight: f32,
    /// Solid-angle density, INFINITY for a smooth interface.
    pub pdf: f32,
    pub reflected: bool,
}

/// Sample the interface seen from `a` (a.z > 0): visible normal, then reflect
/// or refract as `sel` says; `uc` decides under `Select::Fresnel`.
pub(crate) fn sample_interface(i: &Interface, a: Vec3, eta: f32, u: Vec2, uc: f32, sel: Select) -> Option<Scatter> {
    if a.z <= TINY {
        return None;
    }
    let (m, pm) = i.sample_visible(a, u);
    let am = a.dot(m);
    if am <= 0.0 || pm.is_nan() || pm <= 0.0 || !m.is_finite() {
        return None;
    }
    let f = fr(am, eta);
    let p_r = match sel {
        Select::Fresnel => f,
        Select::Reflect => 1.0,
        Select::Transmit => 0.0,
    };
    let smooth = matches!(i, Interface::Smooth);
    if uc < p_r {
        let b = reflect(a, m);
        if b.z <= TINY {
            return None;
        }
        let (g, pdf) = if smooth { (1.0, f32::INFINITY) } else { (i.g1(b, m), p_r * pm / (4.0 * am)) };
        let weight = f * g / p_r;
        (weight > 0.0 && weight.is_finite()).then_some(Scatter { dir: b, weight, pdf, reflected: true })
    } else {
        let t = refract(a, m, eta)?;
        if t.z >= -TINY {
            return None;
        }
        let (g, pdf) = if smooth {
            (1.0, f32::INFINITY)
        } else {
            let tm = t.dot(m);
            let s = am + eta * tm;
            (i.g1(t, m), (1.0 - p_r) * pm * eta * eta * (-tm) / (s * s).max(1e-20))
        };
        let weight = (1.0 - f) * g / (1.0 - p_r);
        (weight > 0.0 && weight.is_finite()).then_some(Scatter { dir: t, weight, pdf, reflected: false })
    }
}
