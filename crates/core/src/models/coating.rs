//! The Weidlich–Wilkie layered model: rough dielectric coatings with
//! absorbing layers, stacked over any base.
//!
//! Source: A. Weidlich and A. Wilkie, "Arbitrary Layered Micro-Facet
//! Surfaces", GRAPHITE 2007; lecture slides "Layered microfacet model". The
//! assumptions are the paper's: (1) large microfacets, thin layers; (2) the
//! point of exit is the point of incidence; (3) refracted rays meet at a single
//! point; (4) no scattering inside the layers. Directions inside a layer are
//! found by Snell's law at the macro-surface normal.
//!
//! Per layer, with η = int/ext, wi' and wo' the refracted directions:
//!
//! published (the lecture):  f = f_r1(wi, wo) + T12 · f_r2(wi', wo') · a · t,
//!     T12 = 1 − F(θi), a = exp(−σa d (1/cos θi' + 1/cos θo')),
//!     t = (1 − G) + T21 · G with G the interface's Smith masking of wo and
//!     T21 = 1 − F(θo') from inside.
//!
//! corrected (the default):
//!     f = f_r1 + T12(θi) T21(θo) · a · f_r2(wi', wo') / η² · S,
//! where the corrections are, each with the test that shows it
//! (tests/coating.rs):
//! - **radiance compression by η²**: radiance entering a denser medium grows
//!   by η² and leaving it shrinks by 1/η²; the solid-angle Jacobian of
//!   refraction, cos θo dωo = η² cos θo' dωo', makes the pair give 1/η² on f.
//!   Without it a glossy base gains energy: its lobe, narrow inside the coat,
//!   is spread over a η² larger solid angle outside (`published_form_gains_energy_over_a_glossy_base`).
//! - **T12, T21 of the rough interface**: the directional transmittance of
//!   the rough dielectric (∫ of its BTDF with masking, tabulated over cos θ),
//!   with T21(θo) = T12(θo) by reciprocity, in place of the smooth Fresnel
//!   transmittance and the heuristic t (which lets masked light pass).
//! - **light lost to internal reflection**: light reflected back down by the
//!   interface returns to the base; the geometric series of these round trips
//!   gives S = 1 / (1 − ρ̄ · F_int · ā), with ρ̄ the base's hemispherical
//!   albedo, F_int the interface's hemispherical reflectance from inside
//!   (including total internal reflection; from T by reciprocity,
//!   1 − F_int = 2 ∫ T(μ) μ dμ / η²) and ā the mean absorption of a diffuse
//!   round trip. A glossy base keeps the angle, so its light returns with the
//!   directional R at its angle instead (the geometric mean over the wi and
//!   wo paths, which keeps f reciprocal); the base's diffuse fraction blends
//!   the two.
//!   For a Lambert base this is the closed form of Mitsuba's `roughplastic`
//!   with `nonlinear = true`, and a smooth coat over a white Lambert base is
//!   exactly white (`smooth_coat_over_white_lambert_is_white`).
//!
//! An index-matched interface (η = 1) has no reflection and no refraction,
//! so a coat with int_ior = ext_ior and σa = 0 vanishes exactly. η < 1 (a
//! coat of lower index than the medium above) is handled: light beyond the
//! critical angle from outside is totally reflected. A smooth interface
//! (alpha = 0) has a delta reflection lobe; under other layers, and for a
//! delta base (a smooth conductor), the delta lobe stays a delta lobe of the
//! stack, carried through each layer above by `through`.
//!
//! Sampling, both exact about their pdf:
//! - global (per layer, the lecture's "path propagation"): reflect at the
//!   interface with the probability the interface reflects, R/(R + T);
//!   otherwise refract, sample the layer below, refract out;
//! - local (the lecture's weighted mixture p = Σ wᵢ pᵢ): the same lobes with
//!   weights from Fresnel, absorption and the albedo below, w_spec ∝ R(θi),
//!   w_sub ∝ T(θi) · a · ρ̄.
//!
//! In both, the light of a purely diffuse base under the innermost real
//! interface (η > 1) is proposed by the cosine distribution outside the coat:
//! sampling the base inside and refracting out loses the 1 − 1/η² of the
//! directions that meet the interface beyond the critical angle (53 % of the
//! samples of a coat of 1.5 over Lambert failed, and `lamina bench` measured
//! 2.8 times roughplastic's mean squared error at equal spp; 1.4 times now).
//!
//! Status: energy conserving in the corrected form (albedo ≤ 1 measured by
//! `lamina check`; the series is exact for a Lambert base and an estimate for
//! others); reciprocal in the corrected form (`lamina check
//! --expect-reciprocal` over the plugin table); not reciprocal in the
//! published form, whose t depends on θo alone.

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::frame::reflect;
use crate::fresnel;
pub(crate) use crate::lobe::scatter;
use crate::lobe::Facet;
pub use crate::lobe::Interface;
use crate::microfacet::{BeckmannExact, Distribution, Ggx};
pub use crate::models::adding::{StackDiffuse, StackTrapped};
use crate::models::glossy_coat::{GlossyLobe, Inner, Widened};
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3, Vec4};
use std::sync::Arc;

/// Deepest stack a material may have.
pub const MAX_LAYERS: usize = 16;

/// Entries of the transmittance tables over cos θ in [0, 1].
pub const TABLE_RES: usize = 64;

/// How a stack is sampled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    Global,
    Local,
}

/// Which closed form evaluates a stack.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    /// The lecture's form, for comparison (`form = "published"`).
    Published,
    /// The corrected form of lamina 0.1 (`form = "lossless"`, also accepted
    /// as `"corrected"`): masked light returns to the base, the internal
    /// reflectance is taken as 1 − T (a lossless interface).
    Lossless,
    /// The default (`form = "physical"`): the closed form measured against
    /// the geometric slab (see the module documentation).
    Physical,
}

/// Directional reflectance and transmittance of an interface, tabulated
/// over cos θ from outside, and its hemispherical reflectance from inside;
/// and what the physical form needs (see [`Absorbed`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Tables {
    pub r_ext: [f32; TABLE_RES],
    pub t_ext: [f32; TABLE_RES],
    /// Hemispherical (cosine-weighted) reflectance seen from inside,
    /// including total internal reflection, from T by reciprocity as if the
    /// interface were lossless (the lossless form's F_int).
    pub f_int: f32,
    /// The interface with its layer's absorption, at the optical depths the
    /// material needs (the physical form).
    pub absorbed: Absorbed,
    /// The interface seen from inside, for a glossy base under it (built
    /// only for such a layer, see [`Tables::with_glossy`]).
    pub glossy: Option<Arc<Inner>>,
    /// The light this coat traps over glossy layers below it (built after
    /// the stack is parsed, `StackDesc::add_trapped`; the physical form).
    pub stack_trapped: Option<Arc<StackTrapped>>,
    /// The innermost coat's widening under the coats above it, computed
    /// once (`StackDesc::add_blurred`; see [`Stack::widened`]).
    pub blurred: Option<Blurred>,
}

/// The roughness by which the innermost GGX coat widens the base lobe when
/// the coats above blur it too, and the widening's correction row for it
/// (the base-roughness correction folded in), for one blur and one base
/// roughness: a material's constants, computed once instead of per query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blurred {
    pub blur: f32,
    pub base_alpha: f32,
    pub alpha: f32,
    pub row: [f32; crate::models::glossy_coat::CORR_MU],
    /// The angular shape of the blur (the coat just above, GGX).
    pub above: Option<crate::models::glossy_coat::Above>,
}

impl Blurred {
    /// The coats above: their spread `blur`, seen through a coat of
    /// roughness `alpha` and relative IOR `eta`, as the roughness α_eq =
    /// spread / |η − 1| of a coat of this η that spreads as much, added to
    /// this coat's as the widening adds scales (the exponent P_GGX).
    #[inline]
    pub fn alpha(alpha: f32, blur: f32, eta: f32) -> f32 {
        let p = crate::models::glossy_coat::P_GGX;
        (alpha.powf(p) + Self::eq(blur, eta).powf(p)).powf(1.0 / p).min(1.0)
    }

    /// α_eq = spread / |η − 1| (|η − 1| at least 0.1).
    #[inline]
    pub fn eq(blur: f32, eta: f32) -> f32 {
        blur / (eta - 1.0).abs().max(0.1)
    }
}

/// The direction at cosine `mu` in the xz plane.
#[inline]
fn at_cos(mu: f32) -> Vec3 {
    Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu)
}

/// Stratified visible-normal quadrature of an interface of relative IOR
/// `eta` lit at cosine `mu` from the side the normal points to: `f` gets
/// [`scatter`]'s weights per stratum (24 × 24 strata; a smooth interface is
/// one stratum in the mirror and Snell directions). Returns the number of
/// strata the weights are averaged over. The lossless form's tables.
fn strata(interface: Interface, eta: f32, mu: f32, mut f: impl FnMut(f32, f32, f32, f32)) -> f32 {
    if let Interface::Smooth = interface {
        let (r, cos_t, ..) = fresnel::dielectric(mu, eta);
        f(r, mu, 1.0 - r, cos_t.abs());
        return 1.0;
    }
    let wi = at_cos(mu);
    const K: usize = 24;
    for a in 0..K {
        for b in 0..K {
            let u = Vec2::new((a as f32 + 0.5) / K as f32, (b as f32 + 0.5) / K as f32);
            if let Some((rw, rz, tw, tz)) = scatter(interface, eta, wi, u) {
                f(rw, rz, tw, tz);
            }
        }
    }
    (K * K) as f32
}

/// The fractional part of `x` ≥ 0: `x % 1.0` to the bit (x − ⌊x⌋ is exact),
/// without the software `fmod` it compiles to, which was a quarter of a
/// coat's table construction (callgrind: 12 M of 48 M instructions).
#[inline]
pub(crate) fn fract(x: f64) -> f64 {
    x - x.floor()
}

/// Point `k` of the Rd low-discrepancy sequence (Roberts 2018) in `D`
/// dimensions, rotated by a shift drawn from `seed`.
#[inline]
pub(crate) fn rd<const D: usize>(k: usize, seed: u32) -> [f32; D] {
    // The generalised golden ratios: x^(D+1) = x + 1.
    let g: f64 = match D {
        1 => 1.618_033_988_749_895,
        2 => 1.324_717_957_244_746,
        3 => 1.220_744_084_605_759,
        _ => 1.167_303_978_261_418_7,
    };
    let h = |x: u32| {
        let mut z = x.wrapping_mul(0x9E37_79B9) ^ 0x85EB_CA6B;
        z = (z ^ (z >> 16)).wrapping_mul(0x7FEB_352D);
        z = (z ^ (z >> 15)).wrapping_mul(0x846C_A68B);
        f64::from(z ^ (z >> 16)) / 4_294_967_296.0
    };
    let mut out = [0.0f32; D];
    let mut a = 1.0;
    for (d, o) in out.iter_mut().enumerate() {
        a /= g;
        *o = fract(h(seed.wrapping_mul(D as u32) + d as u32) + a * k as f64) as f32;
    }
    out
}

/// As [`strata`], over `n` points of the R2 low-discrepancy sequence
/// (Roberts 2018) shifted by a rotation drawn from `seed`: the midpoints of
/// 24² strata miss the tails of the visible-normal distribution and the
/// edge of total internal reflection on the microsurface (r̄ of a GGX 0.2
/// interface 3.5 % high against Mitsuba's `roughdielectric`), where this
/// rule converges to it (tests below).
pub(crate) fn strata_qmc(
    interface: Interface,
    eta: f32,
    mu: f32,
    n: usize,
    seed: u32,
    mut f: impl FnMut(f32, f32, f32, f32),
) -> f32 {
    if let Interface::Smooth = interface {
        return strata(interface, eta, mu, f);
    }
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    const G: f64 = 1.324_717_957_244_746;
    let (a1, a2) = (1.0 / G, 1.0 / (G * G));
    // A rotation per table entry, so that the entries' errors do not align.
    let h = |x: u32| {
        let mut z = x.wrapping_mul(0x9E37_79B9) ^ 0x85EB_CA6B;
        z = (z ^ (z >> 16)).wrapping_mul(0x7FEB_352D);
        z = (z ^ (z >> 15)).wrapping_mul(0x846C_A68B);
        f64::from(z ^ (z >> 16)) / 4_294_967_296.0
    };
    let (o1, o2) = (h(2 * seed), h(2 * seed + 1));
    for k in 0..n {
        let u = Vec2::new(fract(o1 + a1 * k as f64) as f32, fract(o2 + a2 * k as f64) as f32);
        if let Some((rw, rz, tw, tz)) = scatter(interface, eta, wi, u) {
            f(rw, rz, tw, tz);
        }
    }
    n as f32
}

/// Points per entry of the physical form's table over cos θ (R2), and in
/// all for its internal reflectance (R3 over the cosine and the normal).
/// The 24² midpoints of [`strata`] miss the tails of the visible-normal
/// distribution and the edge of total internal reflection on the
/// microsurface (r̄ of a GGX 0.2 interface 3.5 % above Mitsuba's
/// `roughdielectric`); these converge to it (tests below).
const QMC_POINTS: usize = 256;
/// Points per entry where the light from outside meets total reflection at
/// the macro-normal (η < 1): the rough interface's transmittance beyond the
/// critical cosine falls steeply, and 256 points leave 1.5 % of noise there
/// against the walk (tests/coating.rs, η 0.8 at 60°), 2048 points 0.5 %.
const QMC_POINTS_TIR: usize = 2048;
const INTERNAL_POINTS: usize = 16384;

/// The interface of a layer together with the layer's absorption, exact
/// for the single-scattering microfacet interface (Mitsuba's
/// `roughdielectric`, the slab of `lamina slab`), at a list of optical depths
/// τ (σa · thickness per normal crossing):
/// - T_τ(μ): the fraction of light arriving from outside at cos μ that
///   crosses the interface and the layer (absorbed along each refracted
///   direction, exp(−τ / |cos θt|), not along the Snell direction alone);
/// - r̄_τ: of diffuse light leaving the bottom of the layer upwards, the
///   fraction the interface returns to the bottom: its actual inside
///   reflection lobe (total internal reflection included, the masking loss
///   kept), absorbed on the way up and down;
/// - t̄_τ = 2 ∫ T_τ(μ) μ dμ / η²: the fraction of that light that leaves the
///   coat (by reciprocity of the interface's BTDF). r̄ + t̄ < 1 by what the
///   microsurface masks (equal for a smooth interface without absorption).
///
/// Over a Lambert base of albedo ρ the stack is separable, and
/// f cos θo = ρ T_τ(θi) T_τ(θo) cos θo / (π η² (1 − ρ r̄_τ)) is its diffuse
/// term exactly, up to the tables' interpolation.
#[derive(Clone, Debug, PartialEq)]
pub struct Absorbed {
    /// Optical depths at which the tables are exact, ascending, 0 first.
    pub tau: Vec<f32>,
    pub t: Vec<[f32; TABLE_RES]>,
    pub r_bar: Vec<f32>,
    pub t_bar: Vec<f32>,
}

impl Absorbed {
    /// The tables at the optical depths `taus` (0 is always included).
    pub fn new(interface: Interface, eta: f32, taus: &[f32]) -> Self {
        let mut tau: Vec<f32> =
            std::iter::once(0.0).chain(taus.iter().copied().filter(|t| t.is_finite() && *t > 0.0)).collect();
        tau.sort_by(f32::total_cmp);
        tau.dedup();
        let n = tau.len();
        let smooth = matches!(interface, Interface::Smooth);
        let mut t = vec![[0.0f32; TABLE_RES]; n];
        let mut acc = vec![0.0f64; n];
        let add = |acc: &mut [f64], w: f32, depth: &dyn Fn(f32) -> f32| {
            if w > 0.0 {
                for (a, &d) in acc.iter_mut().zip(&tau) {
                    *a += (w * depth(d)) as f64;
                }
            }
        };
        for i in 0..TABLE_RES {
            let mu = (i as f32 / (TABLE_RES - 1) as f32).max(1e-4);
            acc.iter_mut().for_each(|a| *a = 0.0);
            let count = if smooth {
                strata(interface, eta, mu, |_, _, tw, tz| add(&mut acc, tw, &|d| (-d / tz).exp()))
            } else {
                let wi = at_cos(mu);
                let points = if eta < 1.0 { QMC_POINTS_TIR } else { QMC_POINTS };
                for k in 0..points {
                    let [u1, u2] = rd::<2>(k, i as u32);
                    if let Some((_, _, tw, tz)) = scatter(interface, eta, wi, Vec2::new(u1, u2)) {
                        add(&mut acc, tw, &|d| (-d / tz).exp());
                    }
                }
                points as f32
            };
            for (row, a) in t.iter_mut().zip(&acc) {
                row[i] = (*a / count as f64) as f32;
            }
        }
        // r̄_τ = 2 ∫ μ exp(−τ/μ) r_τ(μ) dμ over the inside, where r_τ(μ) is
        // the inside reflection (relative IOR 1/η) absorbed on the way down.
        let r_bar = if smooth {
            smooth_internal(eta, &tau)
        } else {
            // Cosines drawn ∝ 2μ (μ = √ξ), one visible normal each.
            acc.iter_mut().for_each(|a| *a = 0.0);
            for k in 0..INTERNAL_POINTS {
                let [x, u1, u2] = rd::<3>(k, 0x5EED);
                let mu = x.sqrt().max(1e-4);
                if let Some((rw, rz, _, _)) = scatter(interface, 1.0 / eta, at_cos(mu), Vec2::new(u1, u2)) {
                    add(&mut acc, rw, &|d| (-d / mu - d / rz).exp());
                }
            }
            acc.iter().map(|r| (r / INTERNAL_POINTS as f64).clamp(0.0, 1.0) as f32).collect()
        };
        let t_bar = t.iter().map(|tt| (hemispherical(tt) / (eta * eta) as f64).clamp(0.0, 1.0) as f32).collect();
        Self { tau, t, r_bar, t_bar }
    }

    /// Bytes held on the heap.
    pub fn heap_bytes(&self) -> usize {
        self.tau.capacity() * 4
            + self.t.capacity() * TABLE_RES * 4
            + self.r_bar.capacity() * 4
            + self.t_bar.capacity() * 4
    }

    /// The two nodes around τ and the weight of the upper one (beyond the
    /// last node, the last one).
    #[inline]
    pub(crate) fn node(&self, tau: f32) -> (usize, usize, f32) {
        let n = self.tau.len();
        if n == 1 || tau <= 0.0 {
            return (0, 0, 0.0);
        }
        let i = self.tau.partition_point(|&x| x <= tau);
        if i >= n {
            return (n - 1, n - 1, 0.0);
        }
        let (a, b) = (self.tau[i - 1], self.tau[i]);
        (i - 1, i, (tau - a) / (b - a))
    }

    /// Per channel of the optical depths `tau`, `f` at the nodes around it,
    /// interpolated linearly in τ in the logarithm (what absorption makes
    /// nearly linear; exact at the nodes).
    #[inline]
    fn per_channel(&self, tau: Spectrum, f: impl Fn(usize) -> f32) -> Spectrum {
        if tau == Vec4::ZERO || self.tau.len() == 1 {
            return Vec4::splat(f(0));
        }
        let mut out = [0.0f32; 4];
        for (c, o) in out.iter_mut().enumerate() {
            let (i, j, w) = self.node(tau[c]);
            let a = f(i);
            *o = if w == 0.0 {
                a
            } else {
                let b = f(j);
                if a > 0.0 && b > 0.0 {
                    a * (b / a).powf(w)
                } else {
                    a + (b - a) * w
                }
            };
        }
        Vec4::from_array(out)
    }

    /// T_τ(μ) per channel.
    #[inline]
    pub fn t(&self, mu: f32, tau: Spectrum) -> Spectrum {
        self.per_channel(tau, |k| Tables::lookup(&self.t[k], mu))
    }

    /// r̄_τ per channel.
    #[inline]
    pub fn r_bar(&self, tau: Spectrum) -> Spectrum {
        self.per_channel(tau, |k| self.r_bar[k])
    }

    /// t̄_τ per channel.
    #[inline]
    pub fn t_bar(&self, tau: Spectrum) -> Spectrum {
        self.per_channel(tau, |k| self.t_bar[k])
    }
}

/// r̄_τ of a smooth interface, 2 ∫ μ F(μ) exp(−2τ/μ) dμ from inside
/// (relative IOR 1/η), by the midpoint rule on 2048 points either side of
/// the critical cosine, where total internal reflection begins (the step
/// would cost a rule over [0, 1] its accuracy); in f64.
fn smooth_internal(eta: f32, tau: &[f32]) -> Vec<f32> {
    let eta = f64::from(eta);
    let mu_c = if eta > 1.0 { (1.0 - 1.0 / (eta * eta)).sqrt() } else { 0.0 };
    const N: usize = 2048;
    tau.iter()
        .map(|&t| {
            let t = f64::from(t);
            let mut sum = 0.0;
            for (lo, hi) in [(0.0, mu_c), (mu_c, 1.0)] {
                if hi <= lo {
                    continue;
                }
                let h = (hi - lo) / N as f64;
                for k in 0..N {
                    let mu = lo + (k as f64 + 0.5) * h;
                    let f = f64::from(fresnel::dielectric(mu as f32, (1.0 / eta) as f32).0);
                    sum += mu * f * (-2.0 * t / mu).exp() * h;
                }
            }
            (2.0 * sum).clamp(0.0, 1.0) as f32
        })
        .collect()
}

/// 2 ∫ T(μ) μ dμ of a table over cos θ.
fn hemispherical(table: &[f32; TABLE_RES]) -> f64 {
    const N: usize = 4096;
    let mut hemi = 0.0f64;
    for k in 0..N {
        let mu = (k as f32 + 0.5) / N as f32;
        hemi += (Tables::lookup(table, mu) * mu) as f64;
    }
    2.0 * hemi / N as f64
}

/// The optical depths at which a layer's absorption tables are built: the
/// channels of a constant σa · d exactly, else (a spectrum that varies with
/// the wavelength, a texture) a grid of factor √2 from 1/64 to 64 that
/// linear interpolation reads to a fraction of a percent.
pub fn absorption_nodes(constant: Option<Spectrum>) -> Vec<f32> {
    match constant {
        Some(s) => s.to_array().to_vec(),
        None => (0..=24).map(|k| 2f32.powf(-6.0 + 0.5 * k as f32)).collect(),
    }
}

impl Tables {
    /// Tabulate by deterministic stratified integration over visible
    /// normals (24 × 24 strata per entry), without absorption.
    pub fn new(interface: Interface, eta: f32) -> Self {
        Self::with_absorption(interface, eta, &[])
    }

    /// As [`Tables::new`], with the physical form's tables at the optical
    /// depths `taus` too.
    pub fn with_absorption(interface: Interface, eta: f32, taus: &[f32]) -> Self {
        let absorbed = Absorbed::new(interface, eta, taus);
        let (mut r_ext, mut t_ext) = ([0.0; TABLE_RES], [0.0; TABLE_RES]);
        for i in 0..TABLE_RES {
            let mu = (i as f32 / (TABLE_RES - 1) as f32).max(1e-4);
            let (mut r, mut t) = (0.0f64, 0.0f64);
            let count = strata(interface, eta, mu, |rw, _, tw, _| {
                r += rw as f64;
                t += tw as f64;
            });
            r_ext[i] = (r / count as f64) as f32;
            t_ext[i] = (t / count as f64) as f32;
        }
        // F_int from the transmittance by reciprocity (Stokes): diffuse light
        // crossing the interface outwards is η² times rarer than inwards,
        // 1 − F_int = (1/η²) · 2 ∫ T(μ) μ dμ. Defining F_int from the same
        // table the evaluation uses makes a white base under a smooth coat
        // exactly white (tests/coating.rs).
        let f_int = (1.0 - hemispherical(&t_ext) / (eta * eta) as f64).clamp(0.0, 1.0) as f32;
        Self { r_ext, t_ext, f_int, absorbed, glossy: None, stack_trapped: None, blurred: None }
    }

    /// These tables with the inside directional ones a glossy base under
    /// the interface needs (`glossy_coat.rs`).
    pub fn with_glossy(mut self, interface: Interface, eta: f32) -> Self {
        self.glossy = Some(Arc::new(Inner::new(interface, eta)));
        self
    }

    /// [`Tables::with_glossy`] and the compensation for a base lobe of
    /// constant roughness `alpha` (GGX or Beckmann, 0: a mirror), shared
    /// with every live material of the same coat and base roughness
    /// (`glossy_coat::shared_inner`).
    pub fn with_glossy_base(self, interface: Interface, eta: f32, ggx: bool, alpha: f32) -> Self {
        // (The compensation reads these tables' own, not their glossy ones.)
        let mut t = self;
        t.glossy = Some(crate::models::glossy_coat::shared_inner(interface, eta, ggx, alpha, || {
            Inner::new(interface, eta).with_compensation(interface, eta, &t, ggx, alpha)
        }));
        t
    }

    /// Bytes held on the heap.
    pub fn heap_bytes(&self) -> usize {
        self.absorbed.heap_bytes()
            + self.glossy.as_ref().map_or(0, |g| g.bytes())
            + self.stack_trapped.as_ref().map_or(0, |_| std::mem::size_of::<StackTrapped>())
    }

    #[inline]
    pub(crate) fn lookup(table: &[f32; TABLE_RES], mu: f32) -> f32 {
        let x = mu.clamp(0.0, 1.0) * (TABLE_RES - 1) as f32;
        // Through i32: a float's conversion to usize takes a branchy
        // sequence (unsigned range), to i32 one instruction and a fix-up.
        let i = (x as i32 as usize).min(TABLE_RES - 2);
        let t = x - i as f32;
        table[i] * (1.0 - t) + table[i + 1] * t
    }

    #[inline]
    pub fn r(&self, mu: f32) -> f32 {
        Self::lookup(&self.r_ext, mu)
    }

    #[inline]
    pub fn t(&self, mu: f32) -> f32 {
        Self::lookup(&self.t_ext, mu)
    }
}

/// Interface tables tabulated over roughness, for a textured coat alpha:
/// lookups interpolate linearly in log alpha between the two nearest tables.
#[derive(Clone, Debug, PartialEq)]
pub struct AlphaTables {
    alphas: Vec<f32>,
    tables: Vec<Tables>,
}

impl AlphaTables {
    /// Tables at 20 roughnesses from 1e-3 to 1.5, log-spaced, with the
    /// physical form's tables at the optical depths `taus`.
    pub fn new(ggx: bool, eta: f32, taus: &[f32]) -> Self {
        let alphas: Vec<f32> = (0..20).map(|i| 1e-3f32 * 1500f32.powf(i as f32 / 19.0)).collect();
        let tables = alphas
            .iter()
            .map(|&a| {
                Tables::with_absorption(
                    if ggx { Interface::Ggx(Ggx::new(a, a)) } else { Interface::Beckmann(BeckmannExact::new(a, a)) },
                    eta,
                    taus,
                )
            })
            .collect();
        Self { alphas, tables }
    }

    /// Bytes held on the heap (the roughness list and the tables).
    pub fn heap_bytes(&self) -> usize {
        self.alphas.capacity() * std::mem::size_of::<f32>()
            + self.tables.capacity() * std::mem::size_of::<Tables>()
            + self.tables.iter().map(Tables::heap_bytes).sum::<usize>()
    }

    pub fn at(&self, alpha: f32) -> TableRef<'_> {
        let a = alpha.clamp(self.alphas[0], *self.alphas.last().unwrap());
        let i = self.alphas.partition_point(|&x| x <= a).clamp(1, self.alphas.len() - 1);
        let (a0, a1) = (self.alphas[i - 1], self.alphas[i]);
        let w = ((a / a0).ln() / (a1 / a0).ln()).clamp(0.0, 1.0);
        TableRef { lo: &self.tables[i - 1], hi: &self.tables[i], w }
    }
}

/// The tables of one query: one set, or two blended (textured roughness).
#[derive(Clone, Copy, Debug)]
pub struct TableRef<'a> {
    lo: &'a Tables,
    hi: &'a Tables,
    w: f32,
}

impl<'a> TableRef<'a> {
    /// The inside directional tables (of the lower table of a blend).
    #[inline]
    pub(crate) fn glossy(&self) -> Option<&'a Inner> {
        self.lo.glossy.as_deref()
    }
    /// The light the coat traps over glossy layers below it (fixed tables
    /// only: a textured roughness has none).
    #[inline]
    pub(crate) fn stack_trapped(&self) -> Option<&'a StackTrapped> {
        self.lo.stack_trapped.as_deref()
    }
    /// The innermost coat's widening under the coats above (fixed tables only).
    #[inline]
    pub(crate) fn blurred(&self) -> Option<&'a Blurred> {
        self.lo.blurred.as_ref()
    }
    pub fn fixed(t: &'a Tables) -> Self {
        Self { lo: t, hi: t, w: 0.0 }
    }
    /// `f` of the lower table, blended towards the upper one.
    #[inline]
    fn blend<T>(&self, f: impl Fn(&Tables) -> T) -> T
    where
        T: Copy + std::ops::Add<Output = T> + std::ops::Sub<Output = T> + std::ops::Mul<f32, Output = T>,
    {
        let a = f(self.lo);
        if self.w == 0.0 {
            a
        } else {
            a + (f(self.hi) - a) * self.w
        }
    }
    #[inline]
    pub fn r(&self, mu: f32) -> f32 {
        self.blend(|t| t.r(mu))
    }
    #[inline]
    pub fn t(&self, mu: f32) -> f32 {
        self.blend(|t| t.t(mu))
    }
    #[inline]
    pub fn f_int(&self) -> f32 {
        self.blend(|t| t.f_int)
    }
    /// `f` of the lower table's absorbed tables, blended towards the upper one.
    #[inline]
    fn blend4(&self, f: impl Fn(&Absorbed) -> Spectrum) -> Spectrum {
        self.blend(|t| f(&t.absorbed))
    }
    /// T_τ(μ) per channel (see [`Absorbed`]).
    #[inline]
    pub fn t_abs(&self, mu: f32, tau: Spectrum) -> Spectrum {
        self.blend4(|a| a.t(mu, tau))
    }
    /// r̄_τ per channel.
    #[inline]
    pub fn r_bar(&self, tau: Spectrum) -> Spectrum {
        self.blend4(|a| a.r_bar(tau))
    }
    /// t̄_τ per channel.
    #[inline]
    pub fn t_bar(&self, tau: Spectrum) -> Spectrum {
        self.blend4(|a| a.t_bar(tau))
    }
}

/// One coating layer with its parameters bound for a query.
#[derive(Clone, Copy, Debug)]
pub struct Layer<'a> {
    pub interface: Interface,
    /// Relative IOR int/ext; 1 means no interface at all.
    pub eta: f32,
    /// σa · thickness per channel.
    pub sigma_d: Spectrum,
    /// Scale on the interface's reflection lobe.
    pub specular: Spectrum,
    /// None for an index-matched layer.
    pub tables: Option<TableRef<'a>>,
}

impl Layer<'_> {
    #[inline]
    fn matched(&self) -> bool {
        self.tables.is_none()
    }

    #[inline]
    fn spec_flag(&self) -> u32 {
        match self.interface {
            Interface::Smooth => flags::DELTA_REFLECTION,
            _ => flags::GLOSSY_REFLECTION,
        }
    }

    /// Refract a direction from outside into the layer (both pointing away
    /// from the surface); None under total reflection (η < 1).
    #[inline]
    pub fn inside(&self, w: Vec3) -> Option<Vec3> {
        if self.matched() {
            return Some(w);
        }
        let s2 = (1.0 - w.z * w.z).max(0.0) / (self.eta * self.eta);
        if s2 >= 1.0 {
            return None;
        }
        Some(Vec3::new(w.x / self.eta, w.y / self.eta, (1.0 - s2).sqrt()))
    }

    /// Refract a direction from inside out; None under total internal reflection.
    #[inline]
    pub(crate) fn outside(&self, w: Vec3) -> Option<Vec3> {
        if self.matched() {
            return Some(w);
        }
        let s2 = (1.0 - w.z * w.z).max(0.0) * self.eta * self.eta;
        if s2 >= 1.0 {
            return None;
        }
        Some(Vec3::new(w.x * self.eta, w.y * self.eta, (1.0 - s2).sqrt()))
    }

    #[inline]
    pub(crate) fn absorption(&self, wi_in: Vec3, wo_in: Vec3) -> Spectrum {
        if self.sigma_d == Vec4::ZERO {
            return Vec4::ONE;
        }
        let l = 1.0 / wi_in.z + 1.0 / wo_in.z;
        (-self.sigma_d * l).map(f32::exp)
    }

    /// Mean absorption of a diffuse round trip, (2 ∫ exp(−σd/μ) μ dμ)².
    #[inline]
    pub(crate) fn mean_round_trip(&self) -> Spectrum {
        if self.sigma_d == Vec4::ZERO {
            return Vec4::ONE;
        }
        const N: usize = 8;
        let mut acc = Vec4::ZERO;
        for k in 0..N {
            let mu = (k as f32 + 0.5) / N as f32;
            acc += (-self.sigma_d / mu).map(f32::exp) * mu;
        }
        let one_way = acc * (2.0 / N as f32);
        one_way * one_way
    }

    /// The energy that lobes below of albedo estimate `below` send back out
    /// through this layer, per unit of light transmitted in (local
    /// sampling's weight of the layers below, beside T(θi) and the in-path
    /// absorption): the albedo times the interface's hemispherical
    /// transmittance from inside and the internal-reflection series, in
    /// the physical form t̄_τ / (1 − ρ r̄_τ), in the others
    /// (1 − F_int) / (1 − ρ F_int ā); the mean of the first three channels
    /// (RGB, or three of the wavelengths). Measured against roughplastic
    /// (64×64 px, 16 spp, 4 seeds; docs/bench.md), this weight left the
    /// coat's image with 1.10× its mean squared error at GGX 0.2 where the
    /// largest channel of the albedo alone (the earlier weight) did, 1.02×.
    #[inline]
    pub(crate) fn exit_energy(&self, below: Spectrum, physical: bool) -> f32 {
        let e = match self.tables {
            None => below,
            Some(t) => {
                let (k, out) = if physical {
                    (t.r_bar(self.sigma_d), t.t_bar(self.sigma_d))
                } else {
                    (t.f_int() * self.mean_round_trip(), Vec4::splat(1.0 - t.f_int()))
                };
                below * out * (Vec4::ONE - below * k).max(Vec4::splat(1e-3)).recip()
            }
        };
        (e.x + e.y + e.z) / 3.0
    }

    /// Probability of choosing this layer's reflection lobe when the layers
    /// below are enabled too, from R(θi), T(θi) and (local sampling) the
    /// energy the layers below send out ([`Self::exit_energy`]), asked for
    /// only when needed; clamped to [0.02, 0.98] so that neither lobe is
    /// starved.
    #[inline]
    pub(crate) fn spec_probability(
        &self,
        sampling: Sampling,
        wi: Vec3,
        r: f32,
        tr: f32,
        below_albedo: impl FnOnce() -> f32,
    ) -> f32 {
        let p = match sampling {
            Sampling::Global => r / (r + tr).max(1e-6),
            Sampling::Local => {
                let ws = r * self.specular.max_element();
                let sigma = self.sigma_d.max_element();
                let a = if sigma == 0.0 {
                    1.0
                } else {
                    let inside = self.inside(wi).map_or(1.0, |w| w.z);
                    (-sigma * 2.0 / inside).exp()
                };
                let wb = tr * a * below_albedo();
                ws / (ws + wb).max(1e-6)
            }
        };
        p.clamp(0.02, 0.98)
    }

    /// f_r1 · cos θo of the interface's reflection (rough only).
    #[inline]
    fn spec_eval(&self, wi: Vec3, wo: Vec3) -> Spectrum {
        self.spec_eval_pdf(wi, wo).0
    }

    /// The interface's reflection lobe ([`Facet`]): value and pdf in one pass.
    #[inline(always)]
    pub(crate) fn spec_eval_pdf(&self, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if self.matched() || matches!(self.interface, Interface::Smooth) {
            return (Vec4::ZERO, 0.0);
        }
        let h = (wi + wo).normalize();
        if wi.dot(h) <= 0.0 || wo.dot(h) <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        let facet = Facet::at(&self.interface, wi, h);
        let pdf = facet.reflection_pdf(wi);
        if facet.d == 0.0 {
            return (Vec4::ZERO, pdf);
        }
        let f = fresnel::dielectric(wi.dot(h), self.eta).0;
        (self.specular * (f * facet.reflection(facet.smith(&self.interface, wo, h), wi)), pdf)
    }

    #[inline]
    fn spec_pdf(&self, wi: Vec3, wo: Vec3) -> f32 {
        self.spec_eval_pdf(wi, wo).1
    }
}

/// Rough estimate of a BSDF's hemispherical albedo, used by the local
/// sampling weights and the internal-reflection series, and of how diffuse
/// its reflection is (1: Lambertian, 0: a glossy lobe around the mirror
/// direction).
pub trait AlbedoEstimate {
    fn albedo_estimate(&self) -> Spectrum;
    fn diffuse_fraction(&self) -> f32;
    /// The microfacet lobe of a base whose roughness lamina knows, which the
    /// physical form widens under a rough coat (`glossy_coat.rs`); None for
    /// any other base.
    fn glossy_lobe(&self) -> Option<GlossyLobe> {
        None
    }
}

/// A stack of layers over a base, for one query.
pub struct Stack<'a, B: Bsdf + AlbedoEstimate> {
    pub layers: &'a [Layer<'a>],
    pub base: &'a B,
    pub sampling: Sampling,
    pub form: Form,
    /// How the light that meets a diffuse base is evaluated.
    pub diffuse: Diffuse<'a>,
    /// The albedo estimates of this stack and of each stack below it, top
    /// down (`albedos[k]`: layers k.. over the base), where the binding
    /// computed them once per query ([`fill_albedos`]); empty, they are
    /// computed where needed (each level asks for the one below it, so a
    /// deep stack would compute them a quadratic number of times).
    pub albedos: &'a [Spectrum],
    /// The spread the coats above this level add to light in the medium
    /// above its first interface (slopes; 0 at the top), which widens the
    /// base lobe under the innermost coat (physical form).
    pub blur: f32,
    /// The coat just above this level's first layer, if any (the angular
    /// shape of the blur, [`crate::models::glossy_coat::Above`]).
    pub above: Option<&'a Layer<'a>>,
}

/// The albedo estimates of `layers` over a base of albedo estimate `base`,
/// bottom up into `out` (`out[k]` for layers k..; `out` as long as `layers`).
pub fn fill_albedos(layers: &[Layer], base: Spectrum, form: Form, out: &mut [Spectrum]) {
    let mut below = base;
    for (l, a) in layers.iter().zip(out.iter_mut()).rev() {
        below = level_albedo(l, below, form);
        *a = below;
    }
}

/// The albedo estimate of one layer `l` over what lies below it (of albedo
/// estimate `below`).
#[inline]
pub(crate) fn level_albedo(l: &Layer, below: Spectrum, form: Form) -> Spectrum {
    match l.tables {
        None => below * l.mean_round_trip(),
        Some(t) if form == Form::Physical => {
            // R + T_τ ρ̄ t̄_τ / (1 − ρ̄ r̄_τ) at a typical angle.
            let mu = 0.6;
            let series = (Vec4::ONE - below * t.r_bar(l.sigma_d)).max(Vec4::splat(1e-3)).recip();
            Vec4::splat(t.r(mu)) * l.specular + below * t.t_abs(mu, l.sigma_d) * t.t_bar(l.sigma_d) * series
        }
        Some(t) => {
            // R + T ρ̄ ā (1 − F_int) / (1 − ρ̄ F_int ā) at a typical angle.
            let mu = 0.6;
            let a = l.mean_round_trip();
            let series = (Vec4::ONE - below * t.f_int() * a).max(Vec4::splat(1e-3)).recip();
            Vec4::splat(t.r(mu)) * l.specular + below * a * series * (t.t(mu) * (1.0 - t.f_int()))
        }
    }
}

/// The spread below layer `l` of light that has the spread `blur` above it
/// (the coats' above; slopes), where a coat below is to widen by it
/// (physical form): the spread above shrinks by 1/η through the interface
/// (Snell's law at small angles), its own refraction adds α |η − 1| / η.
#[inline]
fn carried_blur(blur: f32, l: &Layer, form: Form) -> f32 {
    if form != Form::Physical || l.matched() {
        return blur;
    }
    let own = crate::models::glossy_coat::interface_alpha(l.interface) * (l.eta - 1.0).abs() / l.eta;
    // (Not hypot: the spreads are far from overflow, and hypotf's guard
    // against it was 1.7 % of a two-coat stack's eval.)
    let above = blur / l.eta;
    (above * above + own * own).sqrt()
}

/// How a stack evaluates the light that meets its base.
#[derive(Clone, Copy, Debug)]
pub enum Diffuse<'a> {
    /// Layer by layer, in the stack's closed form.
    Closed,
    /// From the tables of the coats added together over a Lambert base
    /// ([`StackDiffuse`], the physical form of several coats): this level
    /// adds the base's term, the levels below evaluate the coats alone.
    Tabulated(&'a StackDiffuse),
    /// The base contributes no value (only its pdf): the coats alone.
    Off,
}

/// Context for the part of the stack below its first layer: component
/// indices shift by one; selecting the first layer's lobe selects nothing below.
#[inline]
fn inner_context(ctx: &Context) -> Context {
    let component = match ctx.component {
        u32::MAX => u32::MAX,
        0 => u32::MAX - 1,
        c => c - 1,
    };
    Context { component, ..*ctx }
}

impl<'a, B: Bsdf + AlbedoEstimate> Stack<'a, B> {
    #[inline]
    fn below(&self) -> Stack<'a, B> {
        let diffuse = match self.diffuse {
            Diffuse::Closed => Diffuse::Closed,
            _ => Diffuse::Off,
        };
        let albedos = self.albedos.get(1..).unwrap_or(&[]);
        let blur = if self.layers.len() < 2 { 0.0 } else { carried_blur(self.blur, &self.layers[0], self.form) };
        Stack {
            layers: &self.layers[1..],
            base: self.base,
            sampling: self.sampling,
            form: self.form,
            diffuse,
            albedos,
            blur,
            above: Some(&self.layers[0]),
        }
    }

    /// The innermost level of a stack of two layers or more (its last
    /// layer over the base), as the levels above hand it down
    /// ([`Stack::below`]: the blur carried, the coat just above).
    pub(crate) fn innermost(&self) -> Stack<'a, B> {
        let mut s = self.below();
        while s.layers.len() > 1 {
            s = s.below();
        }
        s
    }

    /// The tabulated base term of a query (zero unless this level holds
    /// the tables and the query enables the base's lobe).
    #[inline]
    fn tabulated(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        match self.diffuse {
            Diffuse::Tabulated(t) if ctx.is_enabled(flags::DIFFUSE_REFLECTION, self.layers.len() as u32) => {
                t.eval(self.base.albedo_estimate(), wi, wo)
            }
            _ => Vec4::ZERO,
        }
    }

    /// Whether any lobe below the first layer is enabled in `ctx`.
    fn below_enabled(&self, ctx: &Context) -> bool {
        let inner = inner_context(ctx);
        if inner.component == u32::MAX - 1 {
            return false;
        }
        let lobes = self.below_flags() & flags::ALL_LOBES;
        inner.type_mask == u32::MAX || inner.type_mask & lobes != 0
    }

    /// The flags of the part below the first layer, as this stack sees it: a
    /// delta base widened by a rough coat (physical form) is glossy.
    #[inline]
    fn below_flags(&self) -> u32 {
        let f = self.below().flags();
        match self.widened_parts() {
            Some((lobe, ..)) if lobe.alpha_u == 0.0 => (f & !flags::DELTA_REFLECTION) | flags::GLOSSY_REFLECTION,
            _ => f,
        }
    }

    /// What [`Stack::widened`] needs, without building it: the base's lobe,
    /// the coat's roughness and whether it is GGX.
    #[inline]
    fn widened_parts(&self) -> Option<(GlossyLobe, f32, bool)> {
        if self.form != Form::Physical || self.layers.len() != 1 {
            return None;
        }
        let l = &self.layers[0];
        if l.matched() {
            return None;
        }
        let (alpha, ggx) = match l.interface {
            Interface::Smooth => (0.0, true),
            Interface::Beckmann(d) => (d.alpha_u(), false),
            Interface::Ggx(d) => (d.alpha_u(), true),
        };
        let lobe = self.base.glossy_lobe()?;
        if alpha == 0.0 && lobe.alpha_u == 0.0 {
            return None;
        }
        Some((lobe, alpha, ggx))
    }

    /// The base's lobe widened by the coat above it, in the physical form:
    /// for the innermost layer over a base with a known microfacet lobe,
    /// unless both the coat and the base are smooth (a delta lobe then).
    #[inline]
    pub(crate) fn widened(&self) -> Option<Widened> {
        let (lobe, alpha, ggx) = self.widened_parts()?;
        let l = &self.layers[0];
        // The correction row is the layer's (built with its tables) unless
        // the coat's roughness is textured or the coats above blur it.
        let inner = l.tables.and_then(|t| t.glossy());
        let row = inner.and_then(|g| g.widening_row()).filter(|_| self.blur == 0.0);
        // The coats above widen it too ([`Blurred::alpha`]), under GGX
        // coats only: under Beckmann ones it took the Beckmann stack over
        // aluminium's mirror cap at 45 / 70° from −6.2 / −10.6 to −9.8 /
        // −11.8 % against the walk (stop 30). The material's build
        // computed the roughness and row for its blur; a query of another
        // (a textured coat or base) derives them.
        let pre = || {
            let b = l.tables.and_then(|t| t.blurred())?;
            (b.blur == self.blur && b.base_alpha == lobe.alpha_u && lobe.alpha_v == lobe.alpha_u).then_some(*b)
        };
        let (alpha, row, above) = match (self.blur > 0.0 && ggx).then(|| pre().or_else(|| self.blurred())).flatten() {
            Some(b) => (b.alpha, Some((b.row, true)), b.above),
            None => (alpha, row, None),
        };
        let mut w = Widened::new(lobe, alpha, ggx, l.eta, row);
        w.mix = inner.map_or(0.0, |g| g.mix);
        w.above = above;
        Some(w)
    }

    /// The innermost coat's widening under the coats above it, as
    /// [`Stack::widened`] derives it for this level's blur: for a material's
    /// build (`StackDesc::add_blurred`). None where the coats above do not
    /// blur it (no blur, a Beckmann coat).
    pub(crate) fn blurred(&self) -> Option<Blurred> {
        use crate::models::glossy_coat as gc;
        let (lobe, alpha, ggx) = self.widened_parts()?;
        if self.blur <= 0.0 || !ggx {
            return None;
        }
        let eta = self.layers[0].eta;
        let a = Blurred::alpha(alpha, self.blur, eta);
        let row = gc::folded_row(&lobe, ggx, a, eta);
        let above = self.above.filter(|l| !l.matched() && matches!(l.interface, Interface::Ggx(_))).map(|l| {
            let (alpha_a, eta_a) = (gc::interface_alpha(l.interface), l.eta);
            let g = gc::correction_row(true, alpha_a, eta_a);
            gc::Above::new(alpha, Blurred::eq(self.blur, eta), eta, &row, eta_a, g)
        });
        Some(Blurred { blur: self.blur, base_alpha: lobe.alpha_u, alpha: a, row, above })
    }

    /// The first layer's factor on a widened base (`glossy_coat.rs`) and,
    /// in the physical form, over glossy layers (`through`):
    /// transmittances, absorption (`absorb`, the layer's round trip along
    /// wi_in and wo_in) and the glossy internal-reflection series.
    #[inline]
    fn through_glossy(&self, wi: Vec3, wo: Vec3, wi_in: Vec3, wo_in: Vec3, absorb: Spectrum) -> Spectrum {
        let l = &self.layers[0];
        let t = l.tables.unwrap();
        // (Over a widened base, the base's; over glossy layers, theirs.)
        let rho = self.below().albedo_estimate();
        let floor = Vec4::splat(1e-3);
        // Light enters at wi with T(μi) and leaves at wo with the inside
        // transmittance T_in(μo'); the geometric mean of the two paths'
        // factors keeps the stack reciprocal (exact at the mirror
        // configuration). What the interface reflects back inside, R_in(μ'),
        // returns to the base near the same angle: the glossy series.
        let Some(g) = t.glossy() else {
            let one_way = |w: Vec3, w_in: Vec3| (Vec4::ONE - rho * t.r(w.z) * l.absorption(w_in, w_in)).max(floor);
            let series = (one_way(wi, wi_in) * one_way(wo, wo_in)).map(f32::sqrt).recip();
            return absorb * series * (t.t(wi.z) * t.t(wo.z));
        };
        let one_way = |w_in: Vec3| (Vec4::ONE - rho * g.r_in(w_in.z) * l.absorption(w_in, w_in)).max(floor);
        // (A traced direct lobe is single scattering: the light reflected
        // back inside is `Inner::trapped`'s.)
        let series = if g.traced { Vec4::ONE } else { (one_way(wi_in) * one_way(wo_in)).map(f32::sqrt).recip() };
        let tr = (t.t(wi.z) * g.t_in(wi_in.z) * t.t(wo.z) * g.t_in(wo_in.z)).sqrt();
        absorb * series * tr
    }

    /// The light the first layer traps over the glossy layers below it
    /// ([`StackTrapped`], physical form), f · cos θo, attributed to the
    /// first component below.
    #[inline]
    fn stack_trapped(&self, inner: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        match self.layers[0].tables.and_then(|t| t.stack_trapped()) {
            Some(s) if self.form == Form::Physical && inner.is_enabled(flags::GLOSSY_REFLECTION, 0) => {
                s.value(self.below().albedo_estimate(), wi, wo)
            }
            _ => Vec4::ZERO,
        }
    }

    /// Whether the lobe below the first layer is proposed by the cosine
    /// distribution outside the coat instead of by sampling the layer below
    /// and refracting out: for the innermost real interface (η > 1) over a
    /// purely diffuse base, with every component enabled (the proposal is
    /// labelled as the base's first component).
    #[inline]
    fn diffuse_exit(&self, ctx: &Context) -> bool {
        let l = &self.layers[0];
        self.layers.len() == 1
            && !l.matched()
            && l.eta > 1.0
            && ctx.component == u32::MAX
            && self.base.flags() & flags::ALL_LOBES == flags::DIFFUSE_REFLECTION
            && self.base.diffuse_fraction() >= 1.0
    }

    /// Probability of choosing the first layer's reflection lobe.
    fn p_spec(&self, ctx: &Context, wi: Vec3) -> f32 {
        let l = &self.layers[0];
        let spec_on = !l.matched() && ctx.is_enabled(l.spec_flag(), 0);
        let below_on = self.below_enabled(ctx);
        match (spec_on, below_on) {
            (false, _) => 0.0,
            (true, false) => 1.0,
            (true, true) => {
                let t = l.tables.unwrap();
                l.spec_probability(self.sampling, wi, t.r(wi.z), t.t(wi.z), || {
                    l.exit_energy(self.below().albedo_estimate(), self.form == Form::Physical)
                })
            }
        }
    }

    /// The internal-reflection series S for light leaving towards `wo`
    /// (`wo_in` inside). Light a diffuse base sends up meets the interface
    /// at all angles and returns with the hemispherical F_int; light a glossy
    /// base sends up keeps its angle, so it returns with the directional
    /// reflectance at that angle, R(θo), and is absorbed along that path. The
    /// base's diffuse fraction blends the two geometric series.
    ///
    /// The glossy series is the geometric mean of the series along wi and
    /// along wo, which keeps the stack reciprocal (the light of a glossy
    /// lobe returns near its own angle on either path).
    ///
    /// Public so that `lamina bench` can time this term alone.
    pub fn series(&self, wi: Vec3, wo: Vec3, wi_in: Vec3, wo_in: Vec3) -> Spectrum {
        let l = &self.layers[0];
        let t = l.tables.unwrap();
        let below = self.below();
        let rho = below.albedo_estimate();
        let d = below.diffuse_fraction();
        let floor = Vec4::splat(1e-3);
        let diffuse = (Vec4::ONE - rho * t.f_int() * l.mean_round_trip()).max(floor).recip();
        if d >= 1.0 {
            return diffuse;
        }
        let one_way = |w: Vec3, w_in: Vec3| (Vec4::ONE - rho * t.r(w.z) * l.absorption(w_in, w_in)).max(floor);
        let glossy = (one_way(wi, wi_in) * one_way(wo, wo_in)).map(f32::sqrt).recip();
        diffuse * d + glossy * (1.0 - d)
    }
}

impl<B: Bsdf + AlbedoEstimate> Stack<'_, B> {
    /// The factor by which the first layer scales light that enters at wi,
    /// reaches the layer below as wi_in, returns from it as wo_in and leaves
    /// at wo: transmittances, absorption and the internal-reflection series
    /// (physical and lossless forms) or the lecture's T12 · t (published
    /// form). For a
    /// delta lobe below, this is the radiance factor (the η² gained entering
    /// is lost leaving); a smooth lobe below also takes the Jacobian.
    #[inline]
    fn through(&self, wi: Vec3, wo: Vec3, wi_in: Vec3, wo_in: Vec3) -> Spectrum {
        let l = &self.layers[0];
        let Some(t) = l.tables else {
            // Index-matched: only absorption (no refraction, no Fresnel).
            return l.absorption(wi_in, wo_in);
        };
        let a = || l.absorption(wi_in, wo_in);
        match self.form {
            Form::Physical if self.base.diffuse_fraction() >= 1.0 => {
                // Light below that a diffuse base scatters: separable and, over
                // Lambert, exact (see `Absorbed`); absorption is in T_τ.
                let below = self.below().albedo_estimate();
                let series = (Vec4::ONE - below * t.r_bar(l.sigma_d)).max(Vec4::splat(1e-3)).recip();
                t.t_abs(wi.z, l.sigma_d) * t.t_abs(wo.z, l.sigma_d) * series
            }
            // Over glossy layers (inside tables built for a coat over a
            // stack on a glossy base): the way out through the interface's
            // transmittance from inside, as over a widened base
            // ([`Stack::through_glossy`]).
            Form::Physical if self.layers.len() > 1 && t.glossy().is_some() => {
                self.through_glossy(wi, wo, wi_in, wo_in, a())
            }
            Form::Lossless | Form::Physical => a() * self.series(wi, wo, wi_in, wo_in) * (t.t(wi.z) * t.t(wo.z)),
            Form::Published => {
                let t12 = 1.0 - fresnel::dielectric(wi.z, l.eta).0;
                let t21 = 1.0 - fresnel::dielectric(wo_in.z, 1.0 / l.eta).0;
                let g = l.interface.g1(wo, Vec3::Z);
                // The published form has no radiance compression: η²
                // undoes the Jacobian's 1/η².
                a() * (t12 * ((1.0 - g) + t21 * g) * l.eta * l.eta)
            }
        }
    }
}

impl<B: Bsdf + AlbedoEstimate> AlbedoEstimate for Stack<'_, B> {
    fn diffuse_fraction(&self) -> f32 {
        self.base.diffuse_fraction()
    }

    fn albedo_estimate(&self) -> Spectrum {
        if let Some(&a) = self.albedos.first() {
            return a;
        }
        let Some(l) = self.layers.first() else {
            return self.base.albedo_estimate();
        };
        level_albedo(l, self.below().albedo_estimate(), self.form)
    }
}

impl<B: Bsdf + AlbedoEstimate> Bsdf for Stack<'_, B> {
    fn flags(&self) -> u32 {
        let mut f = self.base.flags();
        if let Some((lobe, ..)) = self.widened_parts() {
            if lobe.alpha_u == 0.0 {
                f = (f & !flags::DELTA_REFLECTION) | flags::GLOSSY_REFLECTION;
            }
        }
        for l in self.layers {
            if !l.matched() {
                f |= l.spec_flag() | flags::FRONT_SIDE;
            }
        }
        f & !flags::BACK_SIDE
    }

    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        let Some(l) = self.layers.first() else {
            return match self.diffuse {
                Diffuse::Off => Vec4::ZERO,
                _ => self.base.eval(ctx, wi, wo),
            };
        };
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec4::ZERO;
        }
        if self.widened_parts().is_some() {
            return self.eval_pdf_with(ctx, wi, wo, 1.0).0;
        }
        let mut value = if ctx.is_enabled(l.spec_flag(), 0) { l.spec_eval(wi, wo) } else { Vec4::ZERO };
        value += self.tabulated(ctx, wi, wo);
        let inner = inner_context(ctx);
        if inner.component == u32::MAX - 1 {
            return value;
        }
        let (Some(wi_in), Some(wo_in)) = (l.inside(wi), l.inside(wo)) else {
            return value;
        };
        value += self.stack_trapped(&inner, wi, wo);
        let below = self.below().eval(&inner, wi_in, wo_in);
        if below == Vec4::ZERO {
            return value;
        }
        // f below becomes f outside with the solid-angle Jacobian of the two
        // refractions (cos θo dωo = η² cos θo' dωo', hence the 1/η² of the
        // corrected form; an index-matched layer has none).
        let jacobian = if l.matched() { 1.0 } else { wo.z / (l.eta * l.eta * wo_in.z) };
        value + below * self.through(wi, wo, wi_in, wo_in) * jacobian
    }

    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        let Some(l) = self.layers.first() else {
            return self.base.pdf(ctx, wi, wo);
        };
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        let p = self.p_spec(ctx, wi);
        if self.widened_parts().is_some() {
            return self.eval_pdf_with(ctx, wi, wo, p).1;
        }
        let mut pdf = if p > 0.0 { p * l.spec_pdf(wi, wo) } else { 0.0 };
        if p < 1.0 {
            if self.diffuse_exit(ctx) {
                pdf += (1.0 - p) * warp::cosine_hemisphere_pdf(wo);
            } else if let (Some(wi_in), Some(wo_in)) = (l.inside(wi), l.inside(wo)) {
                let jac = wo.z / (l.eta * l.eta * wo_in.z);
                let jac = if l.matched() { 1.0 } else { jac };
                pdf += (1.0 - p) * self.below().pdf(&inner_context(ctx), wi_in, wo_in) * jac;
            }
        }
        pdf
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        if self.layers.is_empty() {
            return match self.diffuse {
                Diffuse::Off => (Vec4::ZERO, self.base.pdf(ctx, wi, wo)),
                _ => self.base.eval_pdf(ctx, wi, wo),
            };
        }
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return (Vec4::ZERO, 0.0);
        }
        self.eval_pdf_with(ctx, wi, wo, self.p_spec(ctx, wi))
    }

    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if self.layers.is_empty() {
            let s = self.base.sample(ctx, wi, u1, u2)?;
            return match self.diffuse {
                Diffuse::Off => Some(Sample { weight: Vec4::ZERO, ..s }),
                _ => Some(s),
            };
        }
        match self.pick(ctx, wi, u1, u2)? {
            (_, Picked::Delta(s)) => Some(s),
            (p, Picked::Smooth { wo, sampled_type, sampled_component }) => {
                self.weighted(ctx, wi, wo, p, sampled_type, sampled_component)
            }
        }
    }
}

/// What [`Stack::pick`] drew: a delta lobe's whole sample (its weight
/// carried through the layers above), or the direction, type and component
/// of a smooth lobe, whose weight is the whole stack's eval / pdf there.
enum Picked {
    Delta(Sample),
    Smooth { wo: Vec3, sampled_type: u32, sampled_component: u32 },
}

impl<B: Bsdf + AlbedoEstimate> Stack<'_, B> {
    /// Draw a lobe and a direction, top down, with this level's lobe
    /// probability p = `p_spec(ctx, wi)` (unused without layers). A smooth
    /// lobe's weight is computed once, for the whole stack, by the caller:
    /// the levels below only choose the direction (weighting at every level
    /// made sampling cubic in the layer count).
    fn pick(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<(f32, Picked)> {
        let Some(l) = self.layers.first() else {
            let s = self.base.sample(ctx, wi, u1, u2)?;
            if s.sampled_type & flags::DELTA == 0 {
                let (wo, sampled_type, sampled_component) = (s.wo, s.sampled_type, s.sampled_component);
                return Some((1.0, Picked::Smooth { wo, sampled_type, sampled_component }));
            }
            return match self.diffuse {
                Diffuse::Off => Some((1.0, Picked::Delta(Sample { weight: Vec4::ZERO, ..s }))),
                _ => Some((1.0, Picked::Delta(s))),
            };
        };
        if wi.z <= 0.0 {
            return None;
        }
        let p = self.p_spec(ctx, wi);
        let smooth = |wo: Vec3, sampled_type: u32, sampled_component: u32| {
            (wo.z > 0.0).then_some((p, Picked::Smooth { wo, sampled_type, sampled_component }))
        };
        if u1 < p {
            if let Interface::Smooth = l.interface {
                let f = fresnel::dielectric(wi.z, l.eta).0;
                return Some((
                    p,
                    Picked::Delta(Sample {
                        wo: Vec3::new(-wi.x, -wi.y, wi.z),
                        pdf: p,
                        eta: 1.0,
                        weight: l.specular * (f / p),
                        sampled_type: flags::DELTA_REFLECTION,
                        sampled_component: 0,
                    }),
                ));
            }
            let (m, _) = l.interface.sample_visible(wi, u2);
            return smooth(reflect(wi, m), flags::GLOSSY_REFLECTION, 0);
        }
        if self.diffuse_exit(ctx) {
            // Light of a diffuse base leaves the coat after any number of
            // internal reflections; proposing it by the cosine distribution
            // outside wastes none of the samples that sampling the base
            // inside and refracting out loses to total internal reflection
            // (1 − 1/η² of them).
            return smooth(warp::square_to_cosine_hemisphere(u2), flags::DIFFUSE_REFLECTION, 1);
        }
        if let Some(w) = self.widened() {
            let q =
                l.tables.and_then(|t| t.glossy()).and_then(|g| g.comp.as_ref()).map_or(0.0, |c| c.probability(wi.z));
            let u1 = ((u1 - p) / (1.0 - p)).min(1.0 - f32::EPSILON);
            if u1 < q {
                return smooth(warp::square_to_cosine_hemisphere(u2), flags::GLOSSY_REFLECTION, 1);
            }
            let wi_in = l.inside(wi)?;
            return smooth(l.outside(w.sample(wi_in, wi.z, u2)?)?, flags::GLOSSY_REFLECTION, 1);
        }
        let u1 = ((u1 - p) / (1.0 - p)).min(1.0 - f32::EPSILON);
        let wi_in = l.inside(wi)?;
        let (_, picked) = self.below().pick(&inner_context(ctx), wi_in, u1, u2)?;
        match picked {
            Picked::Smooth { wo: wo_in, sampled_type, sampled_component } => {
                if wo_in.z <= 0.0 {
                    return None;
                }
                smooth(l.outside(wo_in)?, sampled_type, sampled_component + 1)
            }
            Picked::Delta(s) => {
                if s.wo.z <= 0.0 {
                    return None;
                }
                let wo = l.outside(s.wo)?;
                if wo.z <= 0.0 {
                    return None;
                }
                // A delta lobe below (a smooth base or a smooth inner coat)
                // stays a delta lobe of the stack: its weight is carried
                // through this layer, its probability is that of choosing
                // the layer below.
                Some((
                    p,
                    Picked::Delta(Sample {
                        wo,
                        pdf: s.pdf * (1.0 - p),
                        eta: 1.0,
                        weight: s.weight * self.through(wi, wo, wi_in, s.wo) / (1.0 - p),
                        sampled_type: s.sampled_type,
                        sampled_component: s.sampled_component + 1,
                    }),
                ))
            }
        }
    }
}

impl<B: Bsdf + AlbedoEstimate> Stack<'_, B> {
    /// A sample at `wo` with the weight eval/pdf of the whole stack (exact and
    /// consistent with `pdf()` whichever lobe drew it); `p` is `p_spec(ctx, wi)`
    /// and wi, wo lie above the surface.
    fn weighted(
        &self,
        ctx: &Context,
        wi: Vec3,
        wo: Vec3,
        p: f32,
        sampled_type: u32,
        sampled_component: u32,
    ) -> Option<Sample> {
        let (value, pdf) = self.eval_pdf_with(ctx, wi, wo, p);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        Some(Sample { wo, pdf, eta: 1.0, weight: value / pdf, sampled_type, sampled_component })
    }

    /// (`eval`, `pdf`) of a stack with at least one layer, for wi, wo above
    /// the surface and `p` = `p_spec(ctx, wi)`: the same values as the two
    /// calls, with the refractions and the first layer's lobe computed once.
    fn eval_pdf_with(&self, ctx: &Context, wi: Vec3, wo: Vec3, p: f32) -> (Spectrum, f32) {
        let l = &self.layers[0];
        let (mut value, spec_pdf) =
            if ctx.is_enabled(l.spec_flag(), 0) { l.spec_eval_pdf(wi, wo) } else { (Vec4::ZERO, 0.0) };
        value += self.tabulated(ctx, wi, wo);
        let mut pdf = if p > 0.0 { p * spec_pdf } else { 0.0 };
        let inner = inner_context(ctx);
        // eval stops at the first layer's lobe when only it is selected; the
        // pdf adds the layer below whenever the sampler may choose it.
        let eval_below = inner.component != u32::MAX - 1;
        let mut pdf_below = p < 1.0;
        if pdf_below && self.diffuse_exit(ctx) {
            pdf += (1.0 - p) * warp::cosine_hemisphere_pdf(wo);
            pdf_below = false;
        }
        if !(eval_below || pdf_below) {
            return (value, pdf);
        }
        let (Some(wi_in), Some(wo_in)) = (l.inside(wi), l.inside(wo)) else {
            return (value, pdf);
        };
        let jacobian = if l.matched() { 1.0 } else { wo.z / (l.eta * l.eta * wo_in.z) };
        if let Some(w) = self.widened() {
            let on = eval_below && inner.is_enabled(flags::GLOSSY_REFLECTION, 0);
            let g_in = l.tables.and_then(|t| t.glossy());
            let (f_below, p_below, fresnel) = match g_in.filter(|g| g.shift.is_some()) {
                // Snell's directions (GGX coats over rough bases): one call
                // for both.
                None => w.eval_pdf(wi_in, wo_in, wi.z, wo.z, on, pdf_below),
                // A Beckmann coat (or a GGX one over a nearly smooth
                // base): the lobe at the shifted directions, as
                // f_in cos θo / η² (the Jacobian below divides by cos θo'),
                // the density the sampler's, at Snell's.
                Some(g) => {
                    let (wi_s, wo_s) = (g.shifted(wi_in, wi.z), g.shifted(wo_in, wo.z));
                    let (f, _, fresnel) = w.eval_pdf(wi_s, wo_s, wi.z, wo.z, on, false);
                    let (_, p, _) = w.eval_pdf(wi_in, wo_in, wi.z, wo.z, false, pdf_below);
                    (f * (wo_in.z / wo_s.z), p, fresnel)
                }
            };
            let comp = g_in.and_then(|g| g.comp.as_ref());
            let q = comp.map_or(0.0, |c| c.probability(wi.z));
            if pdf_below {
                pdf += (1.0 - p) * ((1.0 - q) * p_below * jacobian + q * warp::cosine_hemisphere_pdf(wo));
            }
            // The round trip along wi_in and wo_in: the direct lobe's and
            // the trapped light's first.
            let absorb = l.absorption(wi_in, wo_in);
            if f_below != Vec4::ZERO {
                let guard = comp.map_or(1.0, |c| c.guard(wi.z) * c.guard(wo.z));
                let energy = g_in.map_or(1.0, |g| g.energy(wi, wo));
                value += f_below * self.through_glossy(wi, wo, wi_in, wo_in, absorb) * (jacobian * guard * energy);
            }
            if let (Some(c), true) = (comp, on) {
                // The trapped light's colour: the base's Fresnel at the
                // half vector (symmetric in wi, wo), at cos 0.5 where the
                // lobe was not evaluated.
                let f = if fresnel != Vec4::ZERO { fresnel } else { w.lobe.fresnel_at(0.5) * w.lobe.specular };
                // A traced base (`glossy_coat::Inner::ring`): its trapped
                // light traced (`glossy_coat::Trapped`) in place of the
                // separable lobe.
                value += match g_in.and_then(|g| g.trapped.as_deref()) {
                    // Each base bounce a round trip through the layer: the
                    // first along the refracted wi and wo (symmetric), the
                    // others along the trapped light's mean path.
                    Some(t) => absorb * t.colour(f, t.round_trip(l.sigma_d)) * t.value(wi, wo),
                    // (The separable lobe's extra round trips diffuse.)
                    None => absorb * c.colour(f, l.mean_round_trip()) * c.value(wi, wo),
                };
            }
            return (value, pdf);
        }
        if eval_below {
            value += self.stack_trapped(&inner, wi, wo);
        }
        let below = self.below();
        let (f_below, p_below) = match (eval_below, pdf_below) {
            (true, true) => below.eval_pdf(&inner, wi_in, wo_in),
            (true, false) => (below.eval(&inner, wi_in, wo_in), 0.0),
            _ => (Vec4::ZERO, below.pdf(&inner, wi_in, wo_in)),
        };
        // (jacobian: the solid-angle Jacobian of the two refractions, see `eval`.)
        if pdf_below {
            pdf += (1.0 - p) * p_below * jacobian;
        }
        if f_below != Vec4::ZERO {
            value += f_below * self.through(wi, wo, wi_in, wo_in) * jacobian;
        }
        (value, pdf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ggx(a: f32) -> Interface {
        Interface::Ggx(Ggx::new(a, a))
    }

    /// A stack whose binding filled its levels' albedo estimates once
    /// ([`fill_albedos`]) evaluates and samples exactly as one that
    /// computes them where needed, in both closed forms that read them.
    #[test]
    fn precomputed_albedos_change_nothing() {
        use crate::models::Lambert;
        let tables: Vec<Tables> = [(0.2, 1.5), (0.4, 1.7 / 1.5), (0.1, 1.3 / 1.7), (0.3, 1.6 / 1.3)]
            .iter()
            .map(|&(a, eta)| Tables::new(ggx(a), eta))
            .collect();
        let layers: Vec<Layer> = [(0.2, 1.5), (0.4, 1.7 / 1.5), (0.1, 1.3 / 1.7), (0.3, 1.6 / 1.3)]
            .iter()
            .zip(&tables)
            .map(|(&(a, eta), t)| Layer {
                interface: ggx(a),
                eta,
                sigma_d: Vec4::new(0.3, 0.1, 0.0, 0.0),
                specular: Vec4::ONE,
                tables: Some(TableRef::fixed(t)),
            })
            .collect();
        let base = Lambert { reflectance: Vec4::new(0.8, 0.5, 0.2, 0.0) };
        let ctx = Context::default();
        for form in [Form::Physical, Form::Lossless] {
            let mut albedos = [Vec4::ZERO; 4];
            fill_albedos(&layers, base.albedo_estimate(), form, &mut albedos);
            let plain = Stack {
                layers: &layers,
                base: &base,
                sampling: Sampling::Local,
                form,
                diffuse: Diffuse::Closed,
                albedos: &[],
                blur: 0.0,
                above: None,
            };
            let cached = Stack { albedos: &albedos, ..plain };
            assert_eq!(cached.albedo_estimate(), plain.albedo_estimate());
            for i in 0..200 {
                let (a, b) = (i as f32 * 0.61803, i as f32 * 0.41421);
                let dir = |t: f32, p: f32| Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos());
                let (wi, wo) = (dir(a.fract() * 1.5, b * 6.0), dir(b.fract() * 1.5, a * 6.0));
                assert_eq!(cached.eval_pdf(&ctx, wi, wo), plain.eval_pdf(&ctx, wi, wo), "{form:?} {wi} {wo}");
                let (u1, u2) = ((a * 3.7).fract(), Vec2::new((b * 2.3).fract(), (a * 1.9).fract()));
                assert_eq!(cached.sample(&ctx, wi, u1, u2), plain.sample(&ctx, wi, u1, u2), "{form:?} {wi}");
            }
        }
    }

    /// The internal reflectance r̄ against the values computed from
    /// Mitsuba's own `roughdielectric` (Monte Carlo over its `sample`, 2^22
    /// samples; ../shared/docs/physical-reference.md): 0.294 at GGX 0.5 and
    /// 0.494 at GGX 0.2, η 1.5. Tolerance 0.006: the reference's rounding
    /// (3 digits), its noise (≈ 3e-4) and the 24² strata of the tables.
    #[test]
    fn internal_reflectance_matches_mitsubas_roughdielectric() {
        for (alpha, expected) in [(0.5, 0.294), (0.2, 0.494)] {
            let t = Tables::new(ggx(alpha), 1.5);
            let r = t.absorbed.r_bar[0];
            println!("GGX {alpha}: r_bar {r:.4} (Mitsuba {expected}), lossless F_int {:.4}", t.f_int);
            assert!((r - expected).abs() < 0.006, "GGX {alpha}: r_bar {r} vs {expected}");
        }
    }

    /// A smooth interface loses nothing: r̄ + t̄ = 1 up to the quadrature
    /// (2e-3: the step of total internal reflection on a 128-point rule);
    /// a rough one loses what its microsurface masks, more as α grows.
    #[test]
    fn smooth_interfaces_conserve_rough_ones_lose_the_masked_light() {
        for eta in [1.3f32, 1.5, 2.0, 1.0 / 1.5] {
            let a = Absorbed::new(Interface::Smooth, eta, &[]);
            assert!((a.r_bar[0] + a.t_bar[0] - 1.0).abs() < 2e-3, "eta {eta}: {} + {}", a.r_bar[0], a.t_bar[0]);
        }
        let mut last = 0.0;
        for alpha in [0.05, 0.2, 0.5, 0.8] {
            let a = Absorbed::new(ggx(alpha), 1.5, &[]);
            let loss = 1.0 - a.r_bar[0] - a.t_bar[0];
            assert!(loss > last - 1e-3 && loss < 0.5, "alpha {alpha}: loss {loss}");
            last = loss;
        }
        assert!(last > 0.1, "a GGX 0.8 interface masks {last}");
    }

    /// Absorption: at a node the tables are exact; between nodes linear
    /// interpolation stays within 0.5 % of the exact value for the grid of
    /// `absorption_nodes(None)` (r̄ within 1e-3); a smooth interface's T_τ is (1 − F) times
    /// the Snell direction's exp(−τ / cos θt).
    #[test]
    fn absorbed_tables_at_and_between_nodes() {
        let grid = Absorbed::new(ggx(0.3), 1.5, &absorption_nodes(None));
        for tau in [0.03f32, 0.3, 1.1, 3.7] {
            let exact = Absorbed::new(ggx(0.3), 1.5, &[tau]);
            for mu in [0.2f32, 0.6, 1.0] {
                let (a, b) = (grid.t(mu, Vec4::splat(tau)).x, exact.t(mu, Vec4::splat(tau)).x);
                assert!((a / b - 1.0).abs() < 5e-3, "tau {tau}, mu {mu}: {a} vs {b}");
            }
            // r̄ falls fast with τ: judged absolutely (what 1 − ρ r̄ sees).
            let (a, b) = (grid.r_bar(Vec4::splat(tau)).x, exact.r_bar(Vec4::splat(tau)).x);
            assert!((a - b).abs() < 1e-3, "tau {tau}: r_bar {a} vs {b}");
        }
        let s = Absorbed::new(Interface::Smooth, 1.5, &[0.5]);
        let (f, cos_t, ..) = fresnel::dielectric(0.6, 1.5);
        let expected = (1.0 - f) * (-0.5 / cos_t.abs()).exp();
        let got = s.t(0.6, Vec4::splat(0.5)).x;
        assert!((got / expected - 1.0).abs() < 2e-3, "{got} vs {expected}");
    }
}
