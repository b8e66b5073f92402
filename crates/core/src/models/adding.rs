//! The diffuse term of a stack of several coats over a Lambert base,
//! computed by adding the layers' transfer matrices (the physical form).
//!
//! A Lambert base forgets where light came from, so the part of a stack's
//! reflection that has met the base is separable whatever lies above it:
//!
//!   f cos θo = ρ T(θi) T(θo) cos θo / (π η² (1 − ρ R̄)),
//!
//! with T(μ) the fraction of light arriving from outside at cos μ that
//! reaches the base through every coat (their inter-reflections and
//! absorption included), R̄ the fraction of diffuse light leaving the base
//! that the coats return to it, and η the ratio of the IOR just above the
//! base to the IOR outside (the exit radiance of a uniformly lit base is
//! T(θo)/η² by reciprocity). For one coat these are [`Absorbed`]'s T_τ and
//! r̄_τ (and [`StackDiffuse::one_coat`] reads them); for several, the coats' interreflections shape the light in angle,
//! and that is what this module computes.
//!
//! Each coat (its interface and the absorbing layer below it) becomes four
//! matrices over cells of cos θ (azimuthally averaged: for isotropic
//! interfaces the total flux is carried exactly by the zeroth Fourier mode):
//! reflection and transmission for light from above and from below, as
//! fractions of flux, from visible-normal samples of the interface (an R3
//! point set per cell). They are added from the top down,
//!
//!   X = (I − R↑ R_B)⁻¹,  T' = T_B X T,  R↑' = R↑_B + T_B X R↑ T↑_B,
//!
//! and T(μ) is read with the outermost coat lit by a collimated beam at the
//! table's cosines. What remains is the cells' resolution: light keeps its
//! cell's cosine between interfaces.

#[cfg(doc)]
use crate::models::coating::Absorbed;
use crate::models::coating::{fract, Interface, Layer, TABLE_RES};
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};

/// Cells over cos θ, uniform in cos² θ (equal cosine-weighted solid angle).
const CELLS: usize = 48;
/// Samples per cell (or per table entry) and direction of a coat's matrices.
const SAMPLES: usize = 512;

/// T(μ) per channel over the table's cosines, R̄ per channel and η² of a
/// stack of coats over a diffuse base.
#[derive(Clone, Debug, PartialEq)]
pub struct StackDiffuse {
    /// T(μ) per channel, over μ = i / (TABLE_RES − 1).
    pub t: [[f32; TABLE_RES]; 4],
    pub r_bar: Spectrum,
    /// (IOR above the base / IOR outside)².
    pub eta2: f32,
}

pub type Matrix = Vec<[f64; CELLS]>;

fn zero() -> Matrix {
    vec![[0.0; CELLS]; CELLS]
}

#[inline]
fn cell(mu: f32) -> usize {
    ((mu * mu * CELLS as f32) as usize).min(CELLS - 1)
}

/// c = a · b (`b` may have any number of columns: `b[j]` is column j).
fn mul(a: &Matrix, b: &Matrix) -> Matrix {
    b.iter()
        .map(|col| {
            let mut out = [0.0; CELLS];
            for (k, &v) in col.iter().enumerate() {
                if v != 0.0 {
                    for (o, x) in out.iter_mut().zip(&a[k]) {
                        *o += x * v;
                    }
                }
            }
            out
        })
        .collect()
}

/// (I − a)⁻¹ by Gauss–Jordan elimination with partial pivoting; a's
/// columns sum to less than 1 (a fraction of flux that is not created), so
/// I − a is well conditioned.
fn inv_i_minus(a: &Matrix) -> Matrix {
    // Row-major working copies: m = I − a (m[r][c] = δ − a[c][r]), inv = I.
    let mut m: Vec<[f64; CELLS]> =
        (0..CELLS).map(|r| std::array::from_fn(|c| if r == c { 1.0 } else { 0.0 } - a[c][r])).collect();
    let mut inv: Vec<[f64; CELLS]> =
        (0..CELLS).map(|r| std::array::from_fn(|c| if r == c { 1.0 } else { 0.0 })).collect();
    for col in 0..CELLS {
        let p = (col..CELLS).max_by(|&x, &y| m[x][col].abs().total_cmp(&m[y][col].abs())).unwrap();
        m.swap(col, p);
        inv.swap(col, p);
        let d = m[col][col];
        if d.abs() < 1e-12 {
            continue;
        }
        for c in 0..CELLS {
            m[col][c] /= d;
            inv[col][c] /= d;
        }
        for r in 0..CELLS {
            if r != col && m[r][col] != 0.0 {
                let f = m[r][col];
                for c in 0..CELLS {
                    m[r][c] -= f * m[col][c];
                    inv[r][c] -= f * inv[col][c];
                }
            }
        }
    }
    // Back to column storage.
    (0..CELLS).map(|c| std::array::from_fn(|r| inv[r][c])).collect()
}

fn add(a: &Matrix, b: &Matrix) -> Matrix {
    a.iter().zip(b).map(|(x, y)| std::array::from_fn(|i| x[i] + y[i])).collect()
}

/// Point k of the R3 sequence shifted by the cell's rotation.
#[inline]
fn r3(k: usize, seed: usize) -> [f32; 3] {
    const G: f64 = 1.220_744_084_605_759;
    let shift = |d: usize| fract((seed * 3 + d) as f64 * 0.618_033_988_749_895);
    let mut a = 1.0;
    std::array::from_fn(|d| {
        a /= G;
        fract(shift(d) + a * k as f64) as f32
    })
}

/// One coat's matrices for one channel's optical depth: (R from above, T
/// downwards, R↑ for light arriving from below, T↑ upwards). `columns`
/// gives the incident cosine of each sample: within a cell (uniform in μ²),
/// or one collimated cosine per column for the outermost coat's T.
struct Coat {
    r_dn: Matrix,
    t_dn: Matrix,
    r_up: Matrix,
    t_up: Matrix,
}

/// What one interface does to a beam at cosine `mu` from the side the
/// normal points to, with relative IOR `eta`: (reflected weight, cos θr,
/// transmitted weight, |cos θt|) per visible-normal sample `u`.
fn scatter(l: &Layer, eta: f32, mu: f32, u: Vec2) -> Option<(f32, f32, f32, f32)> {
    if l.tables.is_none() {
        return Some((0.0, mu, 1.0, mu));
    }
    if let Interface::Smooth = l.interface {
        let (f, cos_t, ..) = crate::fresnel::dielectric(mu, eta);
        return Some((f, mu, 1.0 - f, cos_t.abs()));
    }
    let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
    crate::models::coating::scatter(l.interface, eta, wi, u)
}

/// A coat's matrices, per channel (the interface is sampled once, the
/// absorption of its layer applied per channel).
fn coat(l: &Layer) -> [Coat; 4] {
    let tau = l.sigma_d.to_array();
    let mut out: [Coat; 4] = std::array::from_fn(|_| Coat { r_dn: zero(), t_dn: zero(), r_up: zero(), t_up: zero() });
    let w = 1.0 / SAMPLES as f64;
    for i in 0..CELLS {
        for k in 0..SAMPLES {
            let [x, u1, u2] = r3(k, i);
            let mu = ((i as f32 + x) / CELLS as f32).sqrt().max(1e-4);
            let u = Vec2::new(u1, u2);
            if let Some((rw, rz, tw, tz)) = scatter(l, l.eta, mu, u) {
                for (c, m) in out.iter_mut().enumerate() {
                    m.r_dn[i][cell(rz)] += (rw as f64) * w;
                    m.t_dn[i][cell(tz)] += (tw * (-tau[c] / tz).exp()) as f64 * w;
                }
            }
            // From below: up through the layer, then the interface seen from
            // inside (relative IOR 1/η); what it reflects crosses the layer
            // again.
            if let Some((rw, rz, tw, tz)) = scatter(l, 1.0 / l.eta, mu, u) {
                for (c, m) in out.iter_mut().enumerate() {
                    let up = (-tau[c] / mu).exp();
                    m.r_up[i][cell(rz)] += (rw * up * (-tau[c] / rz).exp()) as f64 * w;
                    m.t_up[i][cell(tz)] += (tw * up) as f64 * w;
                }
            }
        }
    }
    out
}

/// The outermost coat's downward transmission of collimated light at the
/// table's cosines, per channel: column j is μ = j / (TABLE_RES − 1).
fn entry(l: &Layer) -> [Matrix; 4] {
    let tau = l.sigma_d.to_array();
    let mut out: [Matrix; 4] = std::array::from_fn(|_| vec![[0.0; CELLS]; TABLE_RES]);
    let w = 1.0 / SAMPLES as f64;
    for j in 0..TABLE_RES {
        let mu = (j as f32 / (TABLE_RES - 1) as f32).max(1e-4);
        for k in 0..SAMPLES {
            let [_, u1, u2] = r3(k, CELLS + j);
            if let Some((_, _, tw, tz)) = scatter(l, l.eta, mu, Vec2::new(u1, u2)) {
                for (c, m) in out.iter_mut().enumerate() {
                    m[j][cell(tz)] += (tw * (-tau[c] / tz).exp()) as f64 * w;
                }
            }
        }
    }
    out
}

/// Flux reflection matrices over cells, per channel, of a reflector lit
/// inside the layer above it, by its own importance sampling: `sample(wi,
/// u1, u2)` gives (wo, f·cos/pdf) for wi in the x–z plane; column i is light
/// arriving in cell i, `n` samples per cell (an R3 point set).
pub fn reflection_matrices(
    sample: impl Fn(Vec3, f32, Vec2) -> Option<(Vec3, Spectrum)> + Sync,
    n: usize,
) -> [Matrix; 4] {
    let w = 1.0 / n as f64;
    // Column i per channel; the columns are independent (in parallel).
    let column = |i: usize| {
        let mut col = [[0.0f64; CELLS]; 4];
        for k in 0..n {
            let [x, u1, u2, u3] = crate::models::coating::rd::<4>(k, i as u32);
            let mu = ((i as f32 + x) / CELLS as f32).sqrt().max(1e-4);
            let wi = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu);
            let Some((wo, v)) = sample(wi, u1, Vec2::new(u2, u3)) else {
                continue;
            };
            if wo.z <= 0.0 || !v.is_finite() {
                continue;
            }
            for (c, m) in col.iter_mut().enumerate() {
                m[cell(wo.z)] += v[c].max(0.0) as f64 * w;
            }
        }
        col
    };
    let cols = crate::par::map(CELLS, column);
    std::array::from_fn(|c| cols.iter().map(|col| col[c]).collect())
}

/// What leaves through `top` (its own reflection excluded) of light
/// arriving from outside over a reflector of flux matrices `r_b` (per
/// channel) below it, every inter-reflection between the two included: per
/// channel, column i (light arriving in cell i of cos θ outside) the flux
/// per cell outside.
pub fn over_reflector(top: &Layer, r_b: &[Matrix; 4]) -> [Matrix; 4] {
    let coat = coat(top);
    std::array::from_fn(|c| {
        let up = inv_i_minus(&mul(&r_b[c], &coat[c].r_up));
        mul(&coat[c].t_up, &mul(&up, &mul(&r_b[c], &coat[c].t_dn)))
    })
}

/// The light a coat traps over glossy layers below it, which its closed
/// form misses (the physical form of a coat over a stack that is not a
/// Lambert base, `coating.rs`): the closed form evaluates the layers below
/// at the refracted directions, so what they send beyond the coat's escape
/// cone, which the coat reflects back to them and which leaves after more
/// bounces, is lost. Its amount from each direction is measured once per
/// material, d(μ) = A(μ) − D(μ): A the light that leaves through the coat
/// over the layers below, every inter-reflection between the coat and them
/// included ([`over_reflector`], the coat's flux matrices added to the
/// layers' own, sampled from their closed form), D what the closed form
/// returns (sampled, the coat's own reflection taken out), both per cell
/// of cos θ and channel. It is given back as a separable, reciprocal lobe
/// (the trapped light leaves spread, after several bounces: by
/// reciprocity where light arriving is trapped most),
///
///   f_t cos θo = ρ² d̂(μi) d̂(μo) cos θo / (π d̄),  d̂ = d / ρ_b²,
///   d̄ = 2 ∫ d̂ μ dμ,
///
/// whose integral over wo is d(μi) at ρ = ρ_b: ρ is the albedo estimate of
/// the layers below at the query, ρ_b the one at which d was measured (the
/// trapped light meets them at least twice), so that a spectral query,
/// measured here at four wavelengths and kept grey, takes its own colour.
#[derive(Clone, Debug, PartialEq)]
pub struct StackTrapped {
    /// d̂ per channel at the cells' centres (uniform in μ²).
    d: [Spectrum; CELLS],
    /// 1 / (π d̄) per channel (0 where d̄ is 0).
    scale: Spectrum,
}

/// Samples per cell of the layers' and of the closed form's flux matrices.
const TRAPPED_SAMPLES: usize = 2048;

impl StackTrapped {
    /// The trapped light of `top` (its parameters bound) over the layers
    /// below it: `below(wi, u1, u2)` samples them (wo, f·cos/pdf, inside
    /// the coat), `closed(wi, u1, u2)` samples the coat's closed form over
    /// them without this term (the coat's own reflection lobe's weight
    /// taken out), `rho` their albedo estimate; `grey` keeps the channels'
    /// mean. None where nothing is trapped.
    pub fn new(
        top: &Layer,
        below: impl Fn(Vec3, f32, Vec2) -> Option<(Vec3, Spectrum)> + Sync,
        closed: impl Fn(Vec3, f32, Vec2) -> Option<(Vec3, Spectrum)> + Sync,
        rho: Spectrum,
        grey: bool,
    ) -> Option<Self> {
        let added = over_reflector(top, &reflection_matrices(below, TRAPPED_SAMPLES));
        let direct = reflection_matrices(closed, TRAPPED_SAMPLES);
        let row = |m: &Matrix, i: usize| m[i].iter().sum::<f64>();
        // The deficit per cell, smoothed over neighbouring cells (each
        // row is an independent estimate, about 1 % noisy in D).
        let raw: Vec<[f64; 4]> =
            (0..CELLS).map(|i| std::array::from_fn(|c| row(&added[c], i) - row(&direct[c], i))).collect();
        let sigma = 1.5f64;
        let rho2 = (rho * rho).max(Vec4::splat(1e-4));
        let mut d = [Vec4::ZERO; CELLS];
        for (i, di) in d.iter_mut().enumerate() {
            let (mut acc, mut wsum) = ([0.0f64; 4], 0.0);
            for (j, r) in raw.iter().enumerate() {
                let x = (i as f64 - j as f64) / sigma;
                let w = (-0.5 * x * x).exp();
                wsum += w;
                for c in 0..4 {
                    acc[c] += w * r[c];
                }
            }
            *di = (Vec4::from_array(acc.map(|a| (a / wsum) as f32)).max(Vec4::ZERO)) / rho2;
        }
        if grey {
            for di in d.iter_mut() {
                *di = Vec4::splat(di.to_array().iter().sum::<f32>() / 4.0);
            }
        }
        // d̄ = 2 ∫ d̂ μ dμ = ∫ d̂ dμ², the mean over the cells.
        let mean = d.iter().fold(Vec4::ZERO, |a, b| a + *b) / CELLS as f32;
        if mean.max_element() <= 0.0 {
            return None;
        }
        let scale =
            Vec4::from_array(mean.to_array().map(|m| if m > 0.0 { std::f32::consts::FRAC_1_PI / m } else { 0.0 }));
        Some(Self { d, scale })
    }

    /// d̂ at cos θ = `mu`, linear in μ² between the cells' centres.
    #[inline]
    fn at(&self, mu: f32) -> Spectrum {
        let x = (mu * mu * CELLS as f32 - 0.5).clamp(0.0, (CELLS - 1) as f32);
        let i = (x as i32 as usize).min(CELLS - 2);
        let t = x - i as f32;
        self.d[i] * (1.0 - t) + self.d[i + 1] * t
    }

    /// f_t cos θo for wi, wo outside, `rho` the albedo estimate of the
    /// layers below at this query.
    #[inline]
    pub fn value(&self, rho: Spectrum, wi: Vec3, wo: Vec3) -> Spectrum {
        rho * rho * self.at(wi.z) * self.at(wo.z) * self.scale * wo.z
    }

    /// The trapped light's directional albedo, ∫ f_t cos θo dωo = ρ² d̂(μ).
    pub fn albedo(&self, rho: Spectrum, mu: f32) -> Spectrum {
        let on = Vec4::select(self.scale.cmpgt(Vec4::ZERO), Vec4::ONE, Vec4::ZERO);
        rho * rho * self.at(mu) * on
    }
}

impl StackDiffuse {
    /// The tables of `layers` (outermost first, parameters bound) over a
    /// diffuse base.
    pub fn new(layers: &[Layer]) -> Self {
        let Some((top, rest)) = layers.split_first() else {
            return Self { t: [[1.0; TABLE_RES]; 4], r_bar: Vec4::ZERO, eta2: 1.0 };
        };
        let mut t_nodes = entry(top);
        let mut r_up: [Matrix; 4] = coat(top).map(|c| c.r_up);
        for l in rest {
            let below = coat(l);
            for c in 0..4 {
                let b = &below[c];
                let x = inv_i_minus(&mul(&r_up[c], &b.r_dn));
                let tx = mul(&b.t_dn, &x);
                t_nodes[c] = mul(&tx, &t_nodes[c]);
                r_up[c] = add(&b.r_up, &mul(&mul(&tx, &r_up[c]), &b.t_up));
            }
        }
        let t = std::array::from_fn(|c| std::array::from_fn(|j| t_nodes[c][j].iter().sum::<f64>() as f32));
        // Diffuse light from the base is uniform over the cells.
        let r_bar = Vec4::from_array(std::array::from_fn(|c| {
            (r_up[c].iter().map(|col| col.iter().sum::<f64>()).sum::<f64>() / CELLS as f64).clamp(0.0, 1.0) as f32
        }));
        let eta: f32 = layers.iter().filter(|l| l.tables.is_some()).map(|l| l.eta).product();
        Self { t, r_bar, eta2: eta * eta }
    }

    /// One coat's tables read from its own exact ones ([`Absorbed`]) at
    /// each channel's optical depth.
    pub fn one_coat(l: &Layer) -> Self {
        let Some(t) = l.tables else {
            return Self::new(std::slice::from_ref(l));
        };
        let mut out = Self { t: [[0.0; TABLE_RES]; 4], r_bar: t.r_bar(l.sigma_d), eta2: l.eta * l.eta };
        for i in 0..TABLE_RES {
            let v = t.t_abs(i as f32 / (TABLE_RES - 1) as f32, l.sigma_d);
            for c in 0..4 {
                out.t[c][i] = v[c];
            }
        }
        out
    }

    /// T(μ) per channel.
    #[inline]
    pub fn t(&self, mu: f32) -> Spectrum {
        Vec4::from_array(std::array::from_fn(|c| crate::models::coating::Tables::lookup(&self.t[c], mu)))
    }

    /// The diffuse term f · cos θo of a base of albedo ρ, wi and wo outside.
    #[inline]
    pub fn eval(&self, rho: Spectrum, wi: Vec3, wo: Vec3) -> Spectrum {
        let series = (Vec4::ONE - rho * self.r_bar).max(Vec4::splat(1e-3)).recip();
        rho * series * self.t(wi.z) * self.t(wo.z) * (wo.z * std::f32::consts::FRAC_1_PI / self.eta2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::microfacet::{Distribution, Ggx};
    use crate::models::coating::{Absorbed, TableRef, Tables};

    fn layer<'a>(interface: Interface, eta: f32, tau: f32, tables: Option<&'a Tables>) -> Layer<'a> {
        Layer { interface, eta, sigma_d: Vec4::splat(tau), specular: Vec4::ONE, tables: tables.map(TableRef::fixed) }
    }

    /// One coat: the added tables are the coat's own T_τ and r̄_τ
    /// (`Absorbed`, computed without cells): within 1 % in T, 3e-3 in r̄
    /// (different point sets, and the cells' binning for r̄).
    #[test]
    fn one_coat_is_the_coats_own_tables() {
        let g = Interface::Ggx(Ggx::new(0.3, 0.3));
        let t = Tables::new(g, 1.5);
        for tau in [0.0f32, 0.4] {
            let s = StackDiffuse::new(&[layer(g, 1.5, tau, Some(&t))]);
            let a = Absorbed::new(g, 1.5, &[tau]);
            for mu in [0.1f32, 0.5, 0.9] {
                let (x, y) = (s.t(mu).x, a.t(mu, Vec4::splat(tau)).x);
                assert!((x / y - 1.0).abs() < 0.01, "tau {tau} mu {mu}: {x} vs {y}");
            }
            let (x, y) = (s.r_bar.x, a.r_bar(Vec4::splat(tau)).x);
            assert!((x - y).abs() < 3e-3, "tau {tau}: r_bar {x} vs {y}");
            assert!((s.eta2 - 2.25).abs() < 1e-6);
        }
    }

    /// Two smooth coats without absorption lose nothing: the light that
    /// leaves the base either returns to it or leaves the stack,
    /// R̄ + 2 ∫ T(μ) μ dμ / η² = 1 (within 5e-3: cells and quadrature).
    #[test]
    fn smooth_lossless_coats_conserve_energy() {
        let t1 = Tables::new(Interface::Smooth, 1.5);
        let t2 = Tables::new(Interface::Smooth, 1.8 / 1.5);
        let s = StackDiffuse::new(&[
            layer(Interface::Smooth, 1.5, 0.0, Some(&t1)),
            layer(Interface::Smooth, 1.8 / 1.5, 0.0, Some(&t2)),
        ]);
        let n = 4096;
        let out: f32 = (0..n).map(|k| (k as f32 + 0.5) / n as f32).map(|mu| 2.0 * s.t(mu).x * mu / n as f32).sum();
        let total = s.r_bar.x + out / s.eta2;
        assert!((total - 1.0).abs() < 5e-3, "R̄ {} + exit {} = {total}", s.r_bar.x, out / s.eta2);
    }
}
