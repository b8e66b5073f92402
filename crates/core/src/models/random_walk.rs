//! Unbiased Monte Carlo reference for the Weidlich–Wilkie layer model: a
//! position-free random walk through the stack of `coating.rs`.
//!
//! Source: the layer model of `coating.rs` (Weidlich and Wilkie 2007: rough
//! dielectric interfaces, absorbing non-scattering layers with attenuation
//! exp(−σd/|cos θ|) per crossing, any base, exit point = entry point),
//! simulated as in Guo, Hašan and Zhao, "Position-free Monte Carlo simulation
//! for arbitrary layered BSDFs", SIGGRAPH Asia 2018 (paths as products of
//! solid angles, no positions), with an exit-direction connection as in
//! pbrt-v4's LayeredBxDF. The interfaces are Walter et al. 2007's rough
//! dielectric (Smith single scattering, Beckmann or GGX, visible-normal
//! sampling) or smooth (Fresnel + Snell, delta).
//!
//! eval(wi, wo) = f_r1(wi, wo) cos θo (the top interface's reflection,
//! analytic) + the mean over `nsamples` walks of:
//! - an **exit chain**, sampled once per walk from wo downwards: through each
//!   interface j by refraction only (visible normals), giving `up[j]`, the
//!   direction in layer j that leaves towards wo, and its weight
//!   E_j = cos θo · Π (1 − F) G1 / η² · Π exp(−σd/cos) (deterministic for
//!   smooth interfaces);
//! - a **walk** from wi: refract into the top layer (weight (1 − F) G1), then
//!   at the base sample the base; at an interface from above reflect with
//!   probability F (weight G1 · specular) or refract (G1); from below reflect
//!   with probability F or refract up (at the top always reflect, weight F G1:
//!   escaping light is counted by the connections). Absorption per crossing,
//!   Russian roulette after `RR_DEPTH` = 3 vertices (q = min(1, max β)), at most
//!   `max_depth` vertices; index-matched layers are no vertex, only absorption.
//! - **connections** (next-event estimation): at each vertex that scatters
//!   upwards (the base, an interface reflecting from above) to the chain,
//!   β f_v(w, up[j]) E_j; and at the first real interface above such a vertex,
//!   from below, through its BTDF to the chain above, β f_t(w → up[k−1]) E_{k−1}
//!   (to wo itself at the top). These are the two strategies for the segment
//!   above the vertex (chain-sampled or walk-sampled); they are weighted by
//!   the power heuristic of their densities, and no other junction is used,
//!   so the weights sum to one: unbiased. A delta side (smooth interface,
//!   delta base lobe) takes the other strategy with weight 1.
//!
//! η² convention: the walk evaluates every factor in the direction of the
//! walk (camera to light, Walter's f_t(i → o) with its η_o² factor, i.e. no
//! 1/η² radiance factor on the walk's own refractions); the chain, sampled
//! from the light side, carries 1/η² per crossing, f_t(a → b) = η² f_t(b → a).
//! Over a path that enters and leaves through the same medium the factors
//! cancel, so the value is the same in radiance and importance mode. Checked:
//! index-matched coat exact (`index_matched_coat_equals_base_and_closed_form`),
//! smooth coat = corrected closed form T T / η² within 0.4 %
//! (`smooth_coat_over_white_lambert`), reciprocal within 0.5 % (`reciprocal`),
//! the interface's T_up from below 0.4087 vs the closed form's 1 − F_int
//! 0.4085 (`rough_coat_albedo_vs_closed_forms`).
//!
//! Parameters: those of the `Layer`s (eta clamped to [0.01, 100], a non-finite
//! or non-positive eta is index-matched; σd, specular clamped to ≥ 0, specular
//! ≤ 1e6; `specular` scales each interface's reflection from above only),
//! `nsamples` clamped to [1, 2^20], `max_depth` to [1, 2^16], at most
//! `MAX_LAYERS` layers. eval is a deterministic function of (wi, wo, seed):
//! a PCG32 seeded by hashing their bits.
//!
//! Components and masking: those of [`Stack`] (layer i: its reflection lobe;
//! then the base's). A component's eval counts the walks whose first upward
//! scattering is that lobe (later events use every lobe), so the components
//! add up to the whole (`components_add_up`, within 0.7 % at 20k walks).
//!
//! Status (measured by the tests named):
//! - unbiased: eval integrated over wo matches an analog walk (no
//!   connections) within 0.6 % for three stacks (`eval_matches_analog_walk`),
//!   and the exact series R(θi) + T(θi) ρ T_up / (1 − ρ R_up) of a Lambert base
//!   within 0.7 %; the RMS error falls as N^(−0.504) (relative RMS 0.305,
//!   0.158, 0.076, 0.038 at N = 4, 16, 64, 256 for Beckmann 0.3 / η 1.5 / σd 0.1
//!   over a GGX 0.2 conductor; `error_falls_as_inverse_sqrt_n`).
//! - energy: a smooth coat over a white Lambert base has F + albedo =
//!   0.998–1.001 (`smooth_coat_over_white_lambert`); rough interfaces lose the
//!   energy of Smith single scattering (Beckmann 0.3, η 1.5, from below: 5.3 %
//!   of a diffuse flux), so a white base under that coat reflects 0.86–0.89.
//! - closed forms against this reference (Beckmann 0.3, η 1.5 over Lambert,
//!   directional albedo at 0–80°): corrected +5.8 to +7.2 % at ρ = 0.8, +10.6 to
//!   +13.2 % at ρ = 1 — all of it the interface loss the corrected form ignores
//!   (it assumes R_up = 1 − T_up); published +25 % (ρ 0.8, ≤ 60°) to +1 % (80°),
//!   +4 % to −14 % at ρ = 1 (`rough_coat_albedo_vs_closed_forms`).
//! - reciprocal: yes, f(wi, wo) = f(wo, wi) within the noise (`reciprocal`).
//! - sampling: `pdf` and `sample` are the closed-form `Stack`'s (exact pdf);
//!   weight = eval / pdf exactly (`sample_matches_eval_and_pdf`). Delta samples
//!   pass unchanged (the smooth top's F/p, exact); a delta lobe below a rough
//!   interface (smooth base, smooth inner coat) is a delta lobe of the `Stack`
//!   but glossy light in the walk, which `sample` does not draw; pure-delta
//!   paths (all-smooth) have eval 0 and keep the `Stack`'s approximate weight.
//! - cost (`timing`, one shared core, two runs): 1.7–2.2 µs per eval at N = 1,
//!   25–30 µs at N = 16, 0.39–0.47 ms at N = 256 (one Beckmann coat over
//!   Lambert: about 1.5–1.8 µs per walk).

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::lobe::{refl_f, refl_pdf, sample_interface, trans_f, trans_pdf, Select, TINY};
use crate::models::coating::{AlbedoEstimate, Diffuse, Form, Interface, Layer, Sampling, Stack, MAX_LAYERS};
use crate::spectrum::Spectrum;
use glam::{Vec2, Vec3, Vec4};

/// Vertices after which Russian roulette starts.
pub const RR_DEPTH: u32 = 3;
/// Largest `max_depth` and `nsamples` accepted (larger values are clamped).
pub const MAX_WALK_DEPTH: u32 = 1 << 16;
pub const MAX_SAMPLES: u32 = 1 << 20;

/// The random-walk reference of a stack: `layers` over `base`, estimated by
/// `nsamples` walks of at most `max_depth` scattering vertices per `eval`.
/// `pdf` and `sample` are the closed-form [`Stack`]'s (with `sampling`), the
/// sample weight is this estimate divided by that pdf.
pub struct RandomWalk<'a, B: Bsdf + AlbedoEstimate> {
    /// At most [`MAX_LAYERS`] are used (the rest is ignored).
    pub layers: &'a [Layer<'a>],
    pub base: &'a B,
    /// Walks per `eval`; clamped to [1, 2^20].
    pub nsamples: u32,
    /// Scattering vertices per walk (base, interface from above or below);
    /// clamped to [1, 2^16].
    pub max_depth: u32,
    pub sampling: Sampling,
    /// Mixed into the per-query seed; different seeds give independent estimates.
    pub seed: u64,
}

impl<B: Bsdf + AlbedoEstimate> Clone for RandomWalk<'_, B> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<B: Bsdf + AlbedoEstimate> Copy for RandomWalk<'_, B> {}

impl<'a, B: Bsdf + AlbedoEstimate> RandomWalk<'a, B> {
    /// `layers` (outermost first) over `base`, `nsamples` walks per eval,
    /// `max_depth` vertices per walk, `sampling` for the closed-form sampler; seed 0.
    pub fn new(layers: &'a [Layer<'a>], base: &'a B, nsamples: u32, max_depth: u32, sampling: Sampling) -> Self {
        Self { layers, base, nsamples, max_depth, sampling, seed: 0 }
    }

    #[inline]
    fn used_layers(&self) -> &'a [Layer<'a>] {
        &self.layers[..self.layers.len().min(MAX_LAYERS)]
    }

    /// The closed form (the default, physical) on the same layers, base and
    /// sampling: its pdf and sampler are the walk's.
    pub fn stack(&self) -> Stack<'a, B> {
        Stack {
            layers: self.used_layers(),
            base: self.base,
            sampling: self.sampling,
            form: Form::Physical,
            diffuse: Diffuse::Closed,
            albedos: &[],
            blur: 0.0,
            above: None,
        }
    }

    /// Component flags of the layers (index i: interface i's reflection lobe,
    /// 0 for an index-matched layer) and their count; the base's components
    /// follow from index `count` on, as in [`Stack`].
    pub fn layer_components(&self) -> ([u32; MAX_LAYERS], usize) {
        let mut c = [0u32; MAX_LAYERS];
        let layers = self.used_layers();
        for (c, l) in c.iter_mut().zip(layers) {
            let p = LayerP::of(l);
            if !p.matched {
                *c = p.flag | flags::FRONT_SIDE;
            }
        }
        (c, layers.len())
    }
}

// ---------------------------------------------------------------------------
// Small seeded PRNG (PCG32, O'Neill 2014: LCG state, xorshift-high + random rotation output).

struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MUL: u64 = 6_364_136_223_846_793_005;

    fn new(seed: u64, stream: u64) -> Self {
        let mut r = Self { state: 0, inc: (stream << 1) | 1 };
        r.next_u32();
        r.state = r.state.wrapping_add(seed);
        r.next_u32();
        r
    }

    #[inline]
    fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MUL).wrapping_add(self.inc);
        let x = (((old >> 18) ^ old) >> 27) as u32;
        x.rotate_right((old >> 59) as u32)
    }

    /// Uniform in [0, 1).
    #[inline]
    fn f(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    #[inline]
    fn v2(&mut self) -> Vec2 {
        let x = self.f();
        Vec2::new(x, self.f())
    }
}

/// SplitMix64 finaliser.
#[inline]
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A seed that is a function of the query's directions and `seed` only.
fn query_seed(wi: Vec3, wo: Vec3, seed: u64) -> (u64, u64) {
    let mut h = mix64(seed);
    for v in [wi.x, wi.y, wi.z, wo.x, wo.y, wo.z] {
        h = mix64(h ^ v.to_bits() as u64);
    }
    (h, mix64(h ^ 0x5851_f42d_4c95_7f2d))
}

// ---------------------------------------------------------------------------
// The rough dielectric interface (Walter et al. 2007, "Microfacet Models for
// Refraction through Rough Surfaces"), in the frame where the direction `a` on
// the camera side lies above (a.z > 0); `eta` = IOR of the other side / IOR of
// a's side. Seen from below, callers negate both directions and pass 1/η
// (D and the Smith G1 are even under v → −v).

/// Power heuristic weight of the strategy with density `pa` against one with
/// `pb`; INFINITY marks a delta strategy, pb = 0 an impossible alternative.
#[inline]
fn power(pa: f32, pb: f32) -> f32 {
    if pb.is_nan() || pb <= 0.0 || pa == f32::INFINITY {
        return 1.0;
    }
    if pb == f32::INFINITY || pa.is_nan() || pa <= 0.0 {
        return 0.0;
    }
    let r = pb / pa;
    1.0 / (1.0 + r * r)
}

/// Beer–Lambert attenuation of one crossing at cosine `c`.
#[inline]
fn absorb(sigma: Spectrum, c: f32) -> Spectrum {
    (-sigma / c.abs().max(1e-30)).map(f32::exp)
}

// ---------------------------------------------------------------------------
// Per-query state.

/// A layer's parameters, sanitised.
#[derive(Clone, Copy, Debug)]
struct LayerP {
    interface: Interface,
    eta: f32,
    matched: bool,
    smooth: bool,
    sigma: Spectrum,
    absorbs: bool,
    spec: Spectrum,
    flag: u32,
}

impl LayerP {
    fn of(l: &Layer) -> Self {
        let eta = if l.eta.is_finite() && l.eta > 0.0 { l.eta.clamp(1e-2, 1e2) } else { 1.0 };
        let matched = l.tables.is_none() || (eta - 1.0).abs() < 1e-6;
        let smooth = matches!(l.interface, Interface::Smooth);
        let sigma = l.sigma_d.max(Vec4::ZERO);
        Self {
            interface: l.interface,
            eta,
            matched,
            smooth,
            sigma,
            absorbs: sigma != Vec4::ZERO,
            spec: l.specular.max(Vec4::ZERO).min(Vec4::splat(1e6)),
            flag: if smooth { flags::DELTA_REFLECTION } else { flags::GLOSSY_REFLECTION },
        }
    }
}

/// Which lobes the first upward scattering of a walk may use.
struct Mask {
    /// Bit k: interface k's reflection lobe is enabled.
    refl: u32,
    base_on: bool,
    /// Highest enabled component index (base = layer count).
    last_on: usize,
    base_first: Context,
    base_all: Context,
}

impl Mask {
    fn new<B: Bsdf>(ctx: &Context, lp: &[LayerP], base: &B) -> Self {
        let n = lp.len();
        let mut refl = 0u32;
        let mut last_on = 0usize;
        for (k, l) in lp.iter().enumerate() {
            if !l.matched && ctx.is_enabled(l.flag, k as u32) {
                refl |= 1 << k;
                last_on = k;
            }
        }
        let comp_ok = ctx.component == u32::MAX || ctx.component as usize >= n;
        let lobes = base.flags() & flags::ALL_LOBES;
        let base_on = comp_ok && (ctx.type_mask == u32::MAX || ctx.type_mask & lobes != 0);
        if base_on {
            last_on = n;
        }
        let component = if ctx.component == u32::MAX { u32::MAX } else { ctx.component.wrapping_sub(n as u32) };
        Self {
            refl,
            base_on,
            last_on,
            base_first: Context { mode: ctx.mode, type_mask: ctx.type_mask, component },
            base_all: Context { mode: ctx.mode, type_mask: u32::MAX, component: u32::MAX },
        }
    }

    #[inline]
    fn refl_on(&self, k: usize) -> bool {
        self.refl & (1 << k) != 0
    }
}

/// The exit chain of one walk: from wo, transmission sampled down through
/// every interface. `up[j]` is the direction in layer j that leaves towards
/// wo, `e[j]` the chain's weight down to layer j (cos θo, each crossing's
/// (1 − F) G1 / η², the absorption of layers 0..=j), `pdf[j]` the density with
/// which the last real interface above sampled `up[j]` (INFINITY: delta or none).
struct Chain {
    up: [Vec3; MAX_LAYERS],
    e: [Spectrum; MAX_LAYERS],
    pdf: [f32; MAX_LAYERS],
    n: usize,
}

impl Chain {
    fn sample(lp: &[LayerP], wo: Vec3, rng: &mut Pcg32) -> Self {
        let mut c = Chain { up: [Vec3::Z; MAX_LAYERS], e: [Vec4::ZERO; MAX_LAYERS], pdf: [0.0; MAX_LAYERS], n: 0 };
        let mut above = wo;
        let mut e = Vec4::splat(wo.z);
        let mut pdf = f32::INFINITY;
        for (j, l) in lp.iter().enumerate() {
            if !l.matched {
                let Some(s) = sample_interface(&l.interface, above, l.eta, rng.v2(), 0.0, Select::Transmit) else {
                    break;
                };
                pdf = s.pdf;
                e *= s.weight / (l.eta * l.eta);
                above = -s.dir;
            }
            if l.absorbs {
                e *= absorb(l.sigma, above.z);
            }
            if !e.is_finite() || e.max_element() <= 0.0 {
                break;
            }
            c.up[j] = above;
            c.e[j] = e;
            c.pdf[j] = pdf;
            c.n = j + 1;
        }
        c
    }
}

impl<B: Bsdf + AlbedoEstimate> RandomWalk<'_, B> {
    /// One walk from wi: its estimate of the stack's f · cos θo without the top
    /// interface's own reflection.
    fn walk(&self, lp: &[LayerP], mask: &Mask, wi: Vec3, wo: Vec3, max_depth: u32, rng: &mut Pcg32) -> Spectrum {
        let nl = lp.len();
        let chain = Chain::sample(lp, wo, rng);
        let top = &lp[0];
        let (mut dir, mut beta) = if top.matched {
            (-wi, Vec4::ONE)
        } else {
            match sample_interface(&top.interface, wi, top.eta, rng.v2(), 0.0, Select::Transmit) {
                Some(s) => (s.dir, Vec4::splat(s.weight)),
                None => return Vec4::ZERO,
            }
        };
        let mut acc = Vec4::ZERO;
        let mut j = 0usize;
        let mut depth = 0u32;
        let mut first = true;
        // Density of the last upward scattering when the walk may still connect
        // through the first real interface above it (INFINITY: it was delta).
        let mut prev: Option<f32> = None;
        loop {
            let l = &lp[j];
            if l.absorbs {
                beta *= absorb(l.sigma, dir.z);
            }
            if !beta.is_finite() || beta.max_element() <= 0.0 {
                break;
            }
            if dir.z < 0.0 {
                // Travelling down through layer j.
                if j + 1 < nl && lp[j + 1].matched {
                    j += 1;
                    continue;
                }
                depth += 1;
                let w = -dir;
                if j + 1 < nl {
                    // Interface k = j + 1 seen from above.
                    let k = j + 1;
                    let lk = &lp[k];
                    let r_on = !first || mask.refl_on(k);
                    let below_on = !first || mask.last_on > k;
                    let sel = match (r_on, below_on) {
                        (true, true) => Select::Fresnel,
                        (true, false) => Select::Reflect,
                        (false, true) => Select::Transmit,
                        (false, false) => break,
                    };
                    if r_on && !lk.smooth && j < chain.n {
                        let f = refl_f(&lk.interface, w, chain.up[j], lk.eta);
                        if f > 0.0 {
                            let pb = if depth < max_depth {
                                refl_pdf(&lk.interface, w, chain.up[j], lk.eta, sel == Select::Fresnel)
                            } else {
                                0.0
                            };
                            acc += beta * lk.spec * chain.e[j] * (f * power(chain.pdf[j], pb));
                        }
                    }
                    if depth >= max_depth {
                        break;
                    }
                    let Some(s) = sample_interface(&lk.interface, w, lk.eta, rng.v2(), rng.f(), sel) else { break };
                    dir = s.dir;
                    if s.reflected {
                        beta *= lk.spec * s.weight;
                        prev = Some(s.pdf);
                        first = false;
                    } else {
                        beta *= s.weight;
                        prev = None;
                        j = k;
                    }
                } else {
                    // The base.
                    if first && !mask.base_on {
                        break;
                    }
                    let bctx = if first { mask.base_first } else { mask.base_all };
                    if j < chain.n && chain.up[j].z > TINY {
                        let e = chain.up[j];
                        let (f, p) = self.base.eval_pdf(&bctx, w, e);
                        if f.max_element() > 0.0 {
                            let pb = if depth < max_depth { p } else { 0.0 };
                            acc += beta * f * chain.e[j] * (power(chain.pdf[j], pb) / e.z);
                        }
                    }
                    if depth >= max_depth {
                        break;
                    }
                    let Some(s) = self.base.sample(&bctx, w, rng.f(), rng.v2()) else { break };
                    if !s.wo.is_finite() || s.wo.z <= TINY || !s.weight.is_finite() {
                        break;
                    }
                    beta *= s.weight.max(Vec4::ZERO);
                    prev = Some(if s.sampled_type & flags::DELTA != 0 { f32::INFINITY } else { s.pdf });
                    first = false;
                    dir = s.wo;
                }
            } else {
                // Travelling up through layer j to interface j, seen from below.
                if l.matched {
                    if j == 0 {
                        break;
                    }
                    j -= 1;
                    continue;
                }
                depth += 1;
                // Flipped frame: the camera-side direction -dir becomes dir (up).
                let a = dir;
                let eta_up = 1.0 / l.eta;
                if let (Some(p_prev), false) = (prev, l.smooth) {
                    let target = if j == 0 {
                        Some((wo, Vec4::splat(wo.z)))
                    } else if j - 1 < chain.n {
                        Some((chain.up[j - 1], chain.e[j - 1]))
                    } else {
                        None
                    };
                    if let Some((t, e)) = target {
                        let f = trans_f(&l.interface, a, -t, eta_up);
                        if f > 0.0 {
                            let pa = trans_pdf(&l.interface, t, -a, l.eta);
                            acc += beta * e * (f * power(p_prev, pa));
                        }
                    }
                }
                if depth >= max_depth {
                    break;
                }
                // Light leaving through the top is accounted for by the
                // connections only, so the top interface reflects with weight F.
                let sel = if j == 0 { Select::Reflect } else { Select::Fresnel };
                let Some(s) = sample_interface(&l.interface, a, eta_up, rng.v2(), rng.f(), sel) else { break };
                beta *= s.weight;
                dir = -s.dir;
                prev = None;
                if !s.reflected {
                    j -= 1;
                }
            }
            if depth >= RR_DEPTH {
                let q = beta.max_element().min(1.0);
                if q.is_nan() || q <= 0.0 || rng.f() >= q {
                    break;
                }
                beta /= q;
            }
        }
        acc
    }
}

#[inline]
fn sanitize(v: Spectrum) -> Spectrum {
    let v = Vec4::select(v.is_finite_mask(), v, Vec4::ZERO);
    v.max(Vec4::ZERO)
}

impl<B: Bsdf + AlbedoEstimate> AlbedoEstimate for RandomWalk<'_, B> {
    fn albedo_estimate(&self) -> Spectrum {
        self.stack().albedo_estimate()
    }
    fn diffuse_fraction(&self) -> f32 {
        self.stack().diffuse_fraction()
    }
}

impl<B: Bsdf + AlbedoEstimate> Bsdf for RandomWalk<'_, B> {
    fn flags(&self) -> u32 {
        self.stack().flags()
    }

    /// Both halves, each as below: the value is a Monte Carlo estimate and
    /// the pdf the closed-form stack's, so neither shares work with the other.
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        (self.eval(ctx, wi, wo), self.pdf(ctx, wi, wo))
    }

    /// Overridden: the walk alone, without the stack's pdf.
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        let layers = self.used_layers();
        if layers.is_empty() {
            return self.base.eval(ctx, wi, wo);
        }
        if !(wi.is_finite() && wo.is_finite()) || wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec4::ZERO;
        }
        let mut lp = [LayerP::of(&layers[0]); MAX_LAYERS];
        for (p, l) in lp.iter_mut().zip(layers) {
            *p = LayerP::of(l);
        }
        let lp = &lp[..layers.len()];
        let mask = Mask::new(ctx, lp, self.base);
        let top = &lp[0];
        let mut value = Vec4::ZERO;
        if !top.matched && !top.smooth && mask.refl_on(0) {
            value += top.spec * (refl_f(&top.interface, wi, wo, top.eta) * wo.z);
        }
        if mask.last_on == 0 {
            return sanitize(value);
        }
        let n = self.nsamples.clamp(1, MAX_SAMPLES);
        let max_depth = self.max_depth.clamp(1, MAX_WALK_DEPTH);
        let (s, stream) = query_seed(wi, wo, self.seed);
        let mut rng = Pcg32::new(s, stream);
        let mut acc = Vec4::ZERO;
        for _ in 0..n {
            acc += self.walk(lp, &mask, wi, wo, max_depth, &mut rng);
        }
        sanitize(value + acc / n as f32)
    }

    /// Overridden: the stack's pdf alone, without a walk.
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if !(wi.is_finite() && wo.is_finite()) {
            return 0.0;
        }
        let p = self.stack().pdf(ctx, wi, wo);
        if p.is_finite() && p > 0.0 {
            p
        } else {
            0.0
        }
    }

    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        if !wi.is_finite() {
            return None;
        }
        let s = self.stack().sample(ctx, wi, u1, u2)?;
        if s.sampled_type & flags::DELTA != 0 {
            return Some(s);
        }
        if !(s.pdf > 0.0 && s.pdf.is_finite()) || s.wo.z <= 0.0 {
            return None;
        }
        let weight = sanitize(self.eval(ctx, wi, s.wo) / s.pdf);
        Some(Sample { weight, ..s })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lobe::fr;
    use crate::microfacet::Distribution;
    use crate::microfacet::{BeckmannExact, Ggx};
    use crate::models::coating::{TableRef, Tables};
    use crate::models::lambert::Lambert;
    use crate::models::torrance_sparrow::{FresnelTerm, Masking, TorranceSparrow};
    use std::f32::consts::TAU;

    /// Lambert with the albedo estimate a coating needs.
    #[derive(Clone, Copy)]
    struct Lam(Lambert);
    impl Bsdf for Lam {
        fn flags(&self) -> u32 {
            self.0.flags()
        }
        fn eval_pdf(&self, c: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
            self.0.eval_pdf(c, wi, wo)
        }
        fn sample(&self, c: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
            self.0.sample(c, wi, u1, u2)
        }
    }
    impl AlbedoEstimate for Lam {
        fn albedo_estimate(&self) -> Spectrum {
            self.0.reflectance
        }
        fn diffuse_fraction(&self) -> f32 {
            1.0
        }
    }
    fn lam(r: f32) -> Lam {
        Lam(Lambert { reflectance: Vec4::new(r, r, r, r) })
    }

    fn dir(deg: f32) -> Vec3 {
        let t = deg.to_radians();
        Vec3::new(t.sin(), 0.0, t.cos())
    }
    fn dir_phi(deg: f32, phi_deg: f32) -> Vec3 {
        let (t, p) = (deg.to_radians(), phi_deg.to_radians());
        Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
    }

    fn layer<'a>(interface: Interface, eta: f32, sigma: f32, tables: Option<&'a Tables>) -> Layer<'a> {
        Layer { interface, eta, sigma_d: Vec4::splat(sigma), specular: Vec4::ONE, tables: tables.map(TableRef::fixed) }
    }
    fn beckmann(a: f32) -> Interface {
        Interface::Beckmann(BeckmannExact::new(a, a))
    }

    /// Directional albedo of the non-delta part: midpoint rule in
    /// (s = sqrt(1 − cos θ), φ), ns × np directions.
    fn albedo<F: Fn(Vec3) -> Spectrum>(f: F, ns: usize, np: usize) -> Vec4 {
        let mut acc = Vec4::ZERO;
        for a in 0..ns {
            let s = (a as f32 + 0.5) / ns as f32;
            let z = 1.0 - s * s;
            let r = (1.0 - z * z).max(0.0).sqrt();
            for b in 0..np {
                let phi = (b as f32 + 0.5) / np as f32 * TAU;
                acc += f(Vec3::new(r * phi.cos(), r * phi.sin(), z)) * (2.0 * s);
            }
        }
        acc * (TAU / (ns * np) as f32)
    }

    // -- the interface on its own ------------------------------------------------

    /// The BTDF, its density and the sampler agree: weight = f |cos| / pdf,
    /// and f_t(a → b; η) = η² f_t(b → a; 1/η) (the η² bookkeeping the walk
    /// relies on). Checked on random samples from both sides.
    #[test]
    fn interface_btdf_is_consistent() {
        let mut rng = Pcg32::new(1, 2);
        for i in [beckmann(0.3), Interface::Ggx(Ggx::new(0.2, 0.5))] {
            for eta in [1.5f32, 1.0 / 1.5, 1.33] {
                let mut checked = 0;
                for _ in 0..2000 {
                    let a = crate::warp::square_to_cosine_hemisphere(rng.v2());
                    let Some(s) = sample_interface(&i, a, eta, rng.v2(), rng.f(), Select::Fresnel) else { continue };
                    let (f, p) = if s.reflected {
                        (refl_f(&i, a, s.dir, eta), refl_pdf(&i, a, s.dir, eta, true))
                    } else {
                        let f = trans_f(&i, a, s.dir, eta);
                        let back = trans_f(&i, -s.dir, -a, 1.0 / eta);
                        assert!((f - eta * eta * back).abs() <= 2e-3 * f.max(1e-3), "reciprocity {f} {back}");
                        let p = trans_pdf(&i, a, s.dir, eta)
                            * (1.0 - fr(a.dot((-(a + eta * s.dir)).normalize()).abs(), eta));
                        (f, p)
                    };
                    if p < 1e-3 || f < 1e-4 {
                        continue;
                    }
                    let w = f * s.dir.z.abs() / p;
                    assert!((w - s.weight).abs() <= 2e-3 * s.weight.max(0.05), "{eta} {:?}: {w} vs {}", s, s.weight);
                    assert!((p - s.pdf).abs() <= 2e-3 * p, "pdf {p} vs {}", s.pdf);
                    checked += 1;
                }
                assert!(checked > 500, "{checked}");
            }
        }
    }

    /// ∫ f_t |cos θb| dωb and ∫ f_r cos θb dωb by quadrature (midpoint in
    /// cos θb and φ, 2000 × 200 per hemisphere) equal coating.rs's tabulated
    /// T(μ) and R(μ), which average the sampler's weights instead: an
    /// independent check of the BTDF's normalisation (its Jacobian).
    /// Tolerance 1 % (the table's 24 × 24 strata; measured < 0.3 %).
    #[test]
    fn interface_integrates_to_tables() {
        let eta = 1.5;
        let i = beckmann(0.3);
        let tables = Tables::new(i, eta);
        for mu in [0.3f32, 0.7, 1.0] {
            let a = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            let (nt, np) = (2000, 200);
            let (mut r, mut t) = (0.0f64, 0.0f64);
            for x in 0..nt {
                let z = (x as f32 + 0.5) / nt as f32;
                let s = (1.0 - z * z).max(0.0).sqrt();
                for y in 0..np {
                    let phi = (y as f32 + 0.5) / np as f32 * TAU;
                    let b = Vec3::new(s * phi.cos(), s * phi.sin(), z);
                    r += (refl_f(&i, a, b, eta) * z) as f64;
                    t += (trans_f(&i, a, Vec3::new(b.x, b.y, -z), eta) * z) as f64;
                }
            }
            let k = TAU as f64 / (nt * np) as f64;
            let (r, t) = ((r * k) as f32, (t * k) as f32);
            println!("mu {mu}: R {r:.4} (table {:.4}), T {t:.4} (table {:.4})", tables.r(mu), tables.t(mu));
            assert!((t - tables.t(mu)).abs() < 0.01 * tables.t(mu), "T {t} vs {}", tables.t(mu));
            assert!((r - tables.r(mu)).abs() < 0.01 * tables.r(mu), "R {r} vs {}", tables.r(mu));
        }
    }

    /// Directional (R, T) of an interface seen from the side of a direction
    /// at cosine mu (relative IOR eta), from the sampler's weights over 48 × 48 strata.
    fn directional(i: &Interface, eta: f32, mu: f32) -> (f32, f32) {
        let a = Vec3::new((1.0 - mu * mu).max(0.0).sqrt(), 0.0, mu.max(1e-4));
        let k = 48;
        let (mut r, mut t) = (0.0f64, 0.0f64);
        for x in 0..k {
            for y in 0..k {
                let u = Vec2::new((x as f32 + 0.5) / k as f32, (y as f32 + 0.5) / k as f32);
                r += sample_interface(i, a, eta, u, 0.0, Select::Reflect).map_or(0.0, |s| s.weight) as f64;
                t += sample_interface(i, a, eta, u, 0.0, Select::Transmit).map_or(0.0, |s| s.weight) as f64;
            }
        }
        let n = (k * k) as f64;
        ((r / n) as f32, (t / n) as f32)
    }

    /// Hemispherical (cosine-weighted) (R, T): 2 ∫ X(μ) μ dμ, 32-point midpoint rule.
    fn hemispherical(i: &Interface, eta: f32) -> (f32, f32) {
        let n = 32;
        let (mut r, mut t) = (0.0, 0.0);
        for k in 0..n {
            let mu = (k as f32 + 0.5) / n as f32;
            let (a, b) = directional(i, eta, mu);
            r += a * mu;
            t += b * mu;
        }
        (2.0 * r / n as f32, 2.0 * t / n as f32)
    }

    /// Directional albedo by an analog walk (no connections, no exit chain):
    /// sample every event, including the top's reflection, and average the
    /// weight of walks leaving through the top. Independent of the NEE/MIS
    /// machinery of `eval`, it checks it (and its η² bookkeeping).
    fn analog_albedo<B: Bsdf>(layers: &[Layer], base: &B, wi: Vec3, n: usize, seed: u64) -> f32 {
        let lp: Vec<LayerP> = layers.iter().map(LayerP::of).collect();
        let nl = lp.len();
        let ctx = Context::default();
        let mut rng = Pcg32::new(seed, 77);
        let mut acc = 0.0f64;
        for _ in 0..n {
            let top = &lp[0];
            let (mut dir, mut beta) = if top.matched {
                (-wi, Vec4::ONE)
            } else {
                let Some(s) = sample_interface(&top.interface, wi, top.eta, rng.v2(), rng.f(), Select::Fresnel) else {
                    continue;
                };
                if s.reflected {
                    acc += s.weight as f64;
                    continue;
                }
                (s.dir, Vec4::splat(s.weight))
            };
            let mut j = 0;
            for _ in 0..10_000 {
                let l = &lp[j];
                beta *= absorb(l.sigma, dir.z);
                if dir.z < 0.0 {
                    if j + 1 < nl {
                        let lk = &lp[j + 1];
                        if lk.matched {
                            j += 1;
                            continue;
                        }
                        let Some(s) = sample_interface(&lk.interface, -dir, lk.eta, rng.v2(), rng.f(), Select::Fresnel)
                        else {
                            break;
                        };
                        beta *= s.weight;
                        dir = s.dir;
                        if !s.reflected {
                            j += 1;
                        }
                    } else {
                        let Some(s) = base.sample(&ctx, -dir, rng.f(), rng.v2()) else { break };
                        beta *= s.weight;
                        dir = s.wo;
                    }
                } else {
                    if !l.matched {
                        let Some(s) =
                            sample_interface(&l.interface, dir, 1.0 / l.eta, rng.v2(), rng.f(), Select::Fresnel)
                        else {
                            break;
                        };
                        beta *= s.weight;
                        dir = -s.dir;
                        if s.reflected {
                            continue;
                        }
                    }
                    if j == 0 {
                        acc += beta.x as f64;
                        break;
                    }
                    j -= 1;
                }
                let q = beta.max_element().min(1.0);
                if q.is_nan() || q <= 0.0 || rng.f() >= q {
                    break;
                }
                beta /= q;
            }
        }
        (acc / n as f64) as f32
    }

    /// eval integrated over wo (24 × 48 directions, 32 walks each) equals the
    /// analog walk's albedo (200k walks) for a rough coat over Lambert, a
    /// two-layer stack with absorption over a rough conductor and a smooth
    /// coat over a rough coat: the connections, the exit chain, the MIS pairs
    /// and the η² bookkeeping are unbiased. Tolerance 1.5 % (quadrature noise
    /// ~0.4 %, analog noise ~0.2 %; measured figures printed).
    #[test]
    fn eval_matches_analog_walk() {
        let t1 = Tables::new(beckmann(0.3), 1.5);
        let t2 = Tables::new(Interface::Ggx(Ggx::new(0.4, 0.4)), 1.2);
        let ts = Tables::new(Interface::Smooth, 1.4);
        let metal = TorranceSparrow {
            distribution: Ggx::new(0.3, 0.3),
            fresnel: FresnelTerm::conductor(Vec4::splat(0.2), Vec4::splat(3.0)),
            masking: Masking::Smith,
            sample_visible: true,
            specular: Vec4::ONE,
        };
        let lb = lam(0.8);
        let one = [layer(beckmann(0.3), 1.5, 0.0, Some(&t1))];
        let two =
            [layer(beckmann(0.3), 1.5, 0.1, Some(&t1)), layer(Interface::Ggx(Ggx::new(0.4, 0.4)), 1.2, 0.2, Some(&t2))];
        let smooth_over_rough =
            [layer(Interface::Smooth, 1.4, 0.0, Some(&ts)), layer(beckmann(0.3), 1.5 / 1.4, 0.0, Some(&t1))];
        let ctx = Context::default();
        let mut worst = 0.0f32;
        let mut run = |name: &str, v: &dyn Fn(Vec3) -> (f32, f32)| {
            for deg in [10.0f32, 60.0] {
                let (q, a) = v(dir(deg));
                println!("{name}, {deg} deg: eval integrated {q:.5}, analog {a:.5} ({:+.2} %)", 100.0 * (q / a - 1.0));
                worst = worst.max((q / a - 1.0).abs());
            }
        };
        let rw = RandomWalk::new(&one, &lb, 32, 256, Sampling::Local);
        run("rough/lambert", &|wi| {
            (albedo(|wo| rw.eval(&ctx, wi, wo), 24, 48).x, analog_albedo(&one, &lb, wi, 200_000, 1))
        });
        let rw = RandomWalk::new(&two, &metal, 32, 256, Sampling::Local);
        run("2 layers/metal", &|wi| {
            (albedo(|wo| rw.eval(&ctx, wi, wo), 24, 48).x, analog_albedo(&two, &metal, wi, 200_000, 2))
        });
        let rw = RandomWalk::new(&smooth_over_rough, &lb, 32, 256, Sampling::Local);
        run("smooth/rough/lambert", &|wi| {
            let f = fr(wi.z, 1.4);
            (f + albedo(|wo| rw.eval(&ctx, wi, wo), 24, 48).x, analog_albedo(&smooth_over_rough, &lb, wi, 200_000, 3))
        });
        assert!(worst < 0.015, "eval vs analog {worst}");
    }

    // -- the brief's tests ---------------------------------------------------------

    /// (1) An index-matched coat (eta 1, no tables) over Lambert: with σd = 0
    /// the walk returns the base (the chain is deterministic, wo itself, and
    /// every walk gives the same single connection); with σd > 0 it returns
    /// the closed form's base · exp(−σd (1/cos θi + 1/cos θo)), exact there.
    #[test]
    fn index_matched_coat_equals_base_and_closed_form() {
        let base = Lam(Lambert { reflectance: Vec4::new(0.8, 0.5, 0.2, 1.0) });
        let ctx = Context::default();
        for sigma in [0.0f32, 0.3] {
            let layers = [Layer {
                sigma_d: Vec4::new(sigma, 2.0 * sigma, 0.0, sigma / 3.0),
                ..layer(beckmann(0.3), 1.0, 0.0, None)
            }];
            let rw = RandomWalk::new(&layers, &base, 8, 16, Sampling::Local);
            let stack = rw.stack();
            for (wi, wo) in [(dir(0.0), dir(0.0)), (dir(30.0), dir_phi(60.0, 120.0)), (dir(80.0), dir(10.0))] {
                let v = rw.eval(&ctx, wi, wo);
                let expect = if sigma == 0.0 { base.eval(&ctx, wi, wo) } else { stack.eval(&ctx, wi, wo) };
                assert!((v - expect).abs().max_element() <= 1e-5 * expect.max_element(), "{v} vs {expect}");
            }
        }
    }

    /// (2) A smooth interface (eta 1.5) over a white Lambert base, no
    /// absorption: F(θi) + ∫ f cos dωo = 1 exactly (nothing absorbs), and f
    /// equals coating.rs's corrected closed form T(θi) T(θo) / (π η² (1 − F_int)),
    /// exact for this case up to its tables. The albedo integral: 24 × 48
    /// midpoint directions, 96 walks each (noise about 0.3 %), tolerance
    /// 0.8 %; pointwise at 50k walks (noise about 0.4 %), tolerance 1.5 %.
    #[test]
    fn smooth_coat_over_white_lambert() {
        let eta = 1.5;
        let tables = Tables::new(Interface::Smooth, eta);
        let layers = [layer(Interface::Smooth, eta, 0.0, Some(&tables))];
        let base = lam(1.0);
        let ctx = Context::default();
        let rw = RandomWalk::new(&layers, &base, 96, 256, Sampling::Local);
        let mut worst = 0.0f32;
        for deg in [0.0f32, 30.0, 60.0, 80.0] {
            let wi = dir(deg);
            let f = fr(wi.z, eta);
            let total = f + albedo(|wo| rw.eval(&ctx, wi, wo), 24, 48).x;
            println!("smooth coat, white base, {deg} deg: F + albedo = {total:.5}");
            worst = worst.max((total - 1.0).abs());
        }
        assert!(worst < 0.008, "energy error {worst}");
        // Pointwise against the closed form at high N.
        let stack = rw.stack();
        let hi = RandomWalk { nsamples: 50_000, ..rw };
        let mut worst = 0.0f32;
        for (wi, wo) in [(dir(0.0), dir(0.0)), (dir(45.0), dir_phi(30.0, 90.0)), (dir(75.0), dir_phi(60.0, 180.0))] {
            let (v, c) = (hi.eval(&ctx, wi, wo).x, stack.eval(&ctx, wi, wo).x);
            println!("smooth coat f cos: walk {v:.6}, corrected closed form {c:.6}, rel {:+.4}", v / c - 1.0);
            worst = worst.max((v / c - 1.0).abs());
        }
        assert!(worst < 0.015, "closed form vs walk {worst}");
    }

    /// (3) Convergence: the RMS error against a 65536-walk estimate, over 64
    /// seeds and three direction pairs, at N = 4, 16, 64, 256 walks falls as
    /// N^(-1/2): least-squares log-log slope −0.5 ± 0.1 (the RMS from 192
    /// replicas is known to about 5 %, which moves the slope by < 0.04).
    #[test]
    fn error_falls_as_inverse_sqrt_n() {
        let tables = Tables::new(beckmann(0.3), 1.5);
        let layers = [layer(beckmann(0.3), 1.5, 0.1, Some(&tables))];
        let base = TorranceSparrow {
            distribution: Ggx::new(0.2, 0.2),
            fresnel: FresnelTerm::conductor(Vec4::splat(0.2), Vec4::splat(3.0)),
            masking: Masking::Smith,
            sample_visible: true,
            specular: Vec4::ONE,
        };
        let ctx = Context::default();
        let pairs = [(dir(20.0), dir_phi(30.0, 180.0)), (dir(50.0), dir_phi(40.0, 150.0)), (dir(0.0), dir(60.0))];
        let rw = RandomWalk::new(&layers, &base, 65_536, 256, Sampling::Local);
        let refs: Vec<f32> =
            pairs.iter().map(|&(wi, wo)| RandomWalk { seed: 999, ..rw }.eval(&ctx, wi, wo).x).collect();
        let ns = [4u32, 16, 64, 256];
        let mut pts = Vec::new();
        for &n in &ns {
            let mut se = 0.0f64;
            let mut count = 0;
            for (p, &(wi, wo)) in pairs.iter().enumerate() {
                for seed in 0..64u64 {
                    let v = RandomWalk { nsamples: n, seed, ..rw }.eval(&ctx, wi, wo).x;
                    se += ((v - refs[p]) / refs[p]).powi(2) as f64;
                    count += 1;
                }
            }
            let rms = (se / count as f64).sqrt();
            println!("N = {n}: relative RMS error {rms:.5}");
            pts.push(((n as f64).ln(), rms.ln()));
        }
        let mx = pts.iter().map(|p| p.0).sum::<f64>() / 4.0;
        let my = pts.iter().map(|p| p.1).sum::<f64>() / 4.0;
        let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        println!("log-log slope {slope:.4}");
        assert!((slope + 0.5).abs() < 0.1, "slope {slope}");
    }

    /// (4) Beckmann 0.3, eta 1.5 over Lambert (ρ 0.8 and 1): directional
    /// albedo of the walk against the corrected and the published closed
    /// forms (same quadrature, 32 × 64 directions, 24 walks each).
    /// For a Lambert base the albedo has an exact series in the interface's
    /// directional T(θi) and its hemispherical R_up, T_up from below; the walk
    /// must match it within 1 % (noise ~0.3 %). The corrected form equals the
    /// same series with R_up = 1 − T_up (within 1 %): it ignores the energy the
    /// single-scattering interface loses from below (5.3 %), which makes it
    /// 6–7 % too bright at ρ = 0.8 and 11–13 % at ρ = 1; asserted: its ratio
    /// to the walk equals lossless / lossy series within 1.5 %. Figures are printed.
    #[test]
    fn rough_coat_albedo_vs_closed_forms() {
        let tables = Tables::new(beckmann(0.3), 1.5);
        let layers = [layer(beckmann(0.3), 1.5, 0.0, Some(&tables))];
        let ctx = Context::default();
        let top = Context::component(0);
        // From below (1/η): hemispherical reflectance and transmittance; the
        // closed form assumes R_up = 1 − T_up (F_int), the single-scattering
        // interface loses the rest.
        let (r_up, t_up) = hemispherical(&beckmann(0.3), 1.0 / 1.5);
        println!(
            "interface from below: R_up {r_up:.4}, T_up {t_up:.4}, loss {:.4}; closed form 1 - F_int {:.4}",
            1.0 - r_up - t_up,
            1.0 - tables.f_int
        );
        for rho in [0.8f32, 1.0] {
            let base = lam(rho);
            let rw = RandomWalk::new(&layers, &base, 24, 256, Sampling::Local);
            // The walk's own pdf and sampler are the default (physical)
            // form's; this test is about the lossless one.
            let corrected = Stack { form: Form::Lossless, ..rw.stack() };
            let published = Stack { form: Form::Published, ..rw.stack() };
            let mut worst = 0.0f32;
            for deg in [0.0f32, 30.0, 60.0, 80.0] {
                let wi = dir(deg);
                // Exact for a Lambert base (it forgets the direction): light
                // entering with T(θi) is re-diffused, leaves with the
                // hemispherical T_up and returns with R_up each round trip.
                let (r_i, t_i) = directional(&beckmann(0.3), 1.5, wi.z);
                let series = t_i * rho * t_up / (1.0 - rho * r_up);
                let a_rw = albedo(|wo| rw.eval(&ctx, wi, wo), 32, 64).x;
                // The top's reflection alone (component 0) is the same
                // analytic f_r1 in both models.
                let a_sub = a_rw - albedo(|wo| corrected.eval(&top, wi, wo), 32, 64).x;
                println!(
                    "rho {rho}, {deg} deg: subsurface albedo walk {a_sub:.4}, series {series:.4} ({:+.2} %), R(θi) {r_i:.4}",
                    100.0 * (a_sub / series - 1.0)
                );
                assert!((a_sub / series - 1.0).abs() < 0.01, "walk vs series");
                let a_c = albedo(|wo| corrected.eval(&ctx, wi, wo), 32, 64).x;
                // The closed form is this series with a lossless interface
                // below, R_up = 1 − T_up.
                let lossless = r_i + t_i * rho * t_up / (1.0 - rho * (1.0 - t_up));
                assert!((a_c / lossless - 1.0).abs() < 0.01, "corrected {a_c} vs lossless series {lossless}");
                let a_p = albedo(|wo| published.eval(&ctx, wi, wo), 32, 64).x;
                println!(
                    "rho {rho}, {deg} deg: albedo walk {a_rw:.4}, corrected {a_c:.4} ({:+.2} %), published {a_p:.4} ({:+.2} %)",
                    100.0 * (a_c / a_rw - 1.0),
                    100.0 * (a_p / a_rw - 1.0)
                );
                worst = worst.max((a_c / a_rw - 1.0).abs());
                // The whole error of the corrected form is the loss it ignores.
                let explained = lossless / (r_i + series);
                assert!((a_c / a_rw - explained).abs() < 0.015, "error {} vs explained {explained}", a_c / a_rw);
                assert!(a_rw <= 1.0 + 0.005, "walk albedo {a_rw}");
            }
            println!("rho {rho}: largest error of the corrected form {:.2} %", 100.0 * worst);
        }
    }

    /// (5) Degenerate inputs and parameter extremes give finite, non-negative
    /// values, and an 8-layer stack (mixed distributions, etas above and below
    /// one, absorption) too, through eval, pdf and sample.
    #[test]
    fn degenerate_inputs_finite() {
        let t15 = Tables::new(beckmann(0.3), 1.5);
        let tg = Tables::new(Interface::Ggx(Ggx::new(1e-4, 1e-4)), 0.7);
        let ts = Tables::new(Interface::Smooth, 1.5);
        let tb = Tables::new(beckmann(2.0), 3.0);
        let layers8 = [
            layer(Interface::Smooth, 1.5, 0.0, Some(&ts)),
            layer(beckmann(0.3), 1.5, 0.2, Some(&t15)),
            layer(Interface::Ggx(Ggx::new(1e-4, 1e-4)), 0.7, 0.0, Some(&tg)),
            layer(beckmann(0.3), 1.0, 5.0, None),
            layer(beckmann(2.0), 3.0, 1e3, Some(&tb)),
            layer(beckmann(0.3), 1.5, 0.0, Some(&t15)),
            layer(Interface::Ggx(Ggx::new(1e-4, 1e-4)), 0.7, 0.01, Some(&tg)),
            layer(beckmann(0.3), 1.5, 0.0, Some(&t15)),
        ];
        let base = lam(1.0);
        let dirs = [
            Vec3::Z,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new((1.0f32 - 1e-14).sqrt(), 0.0, 1e-7),
            Vec3::new(0.6, 0.0, -0.8),
            Vec3::new(-0.6, 0.0, 0.8),
            Vec3::new(0.6, 0.0, 0.8),
            Vec3::new(0.0, 0.0, -1.0),
            Vec3::new(f32::NAN, 0.0, 1.0),
        ];
        let single = [layer(beckmann(0.3), 1.5, 0.0, Some(&t15))];
        let extreme = [layer(Interface::Ggx(Ggx::new(1e-4, 1e-4)), 0.7, 1e30, Some(&tg))];
        let ctx = Context::default();
        for (layers, nsamples, max_depth) in
            [(&layers8[..], 16, 64), (&single[..], 0, 0), (&extreme[..], 4, 1), (&layers8[..1], 4, 8), (&[][..], 1, 1)]
        {
            let rw = RandomWalk::new(layers, &base, nsamples, max_depth, Sampling::Global);
            for &wi in &dirs {
                for &wo in &dirs {
                    let v = rw.eval(&ctx, wi, wo);
                    let p = rw.pdf(&ctx, wi, wo);
                    assert!(v.is_finite() && v.min_element() >= 0.0, "{wi} {wo}: {v}");
                    assert!(p.is_finite() && p >= 0.0, "{wi} {wo}: {p}");
                }
                for k in 0..16 {
                    let u = Vec2::new((k as f32 + 0.5) / 16.0, ((k * 7) % 16) as f32 / 16.0);
                    if let Some(s) = rw.sample(&ctx, wi, u.x, u) {
                        assert!(s.weight.is_finite() && s.weight.min_element() >= 0.0 && s.pdf.is_finite(), "{s:?}");
                    }
                }
            }
        }
        // The 8-layer stack also delivers energy (not all zero) and keeps albedo <= 1.
        let rw = RandomWalk::new(&layers8, &base, 8, 128, Sampling::Local);
        let a = albedo(|wo| rw.eval(&ctx, dir(30.0), wo), 12, 24).x + fr(dir(30.0).z, 1.5);
        println!("8 layers: albedo incl. delta reflection {a:.4}");
        assert!(a > 0.01 && a < 1.02, "{a}");
    }

    // -- the contract's tests ------------------------------------------------------

    /// sample(): pdf == pdf() (the closed form's), weight == eval/pdf exactly
    /// (eval is a deterministic function of (wi, wo)); the smooth top's delta
    /// sample passes unchanged with weight F/p.
    #[test]
    fn sample_matches_eval_and_pdf() {
        let tables = Tables::new(beckmann(0.3), 1.5);
        let ts = Tables::new(Interface::Smooth, 1.5);
        let base = lam(0.7);
        let ctx = Context::default();
        for layers in [
            vec![layer(beckmann(0.3), 1.5, 0.1, Some(&tables))],
            vec![layer(Interface::Smooth, 1.5, 0.0, Some(&ts)), layer(beckmann(0.3), 1.5, 0.0, Some(&tables))],
        ] {
            let rw = RandomWalk::new(&layers, &base, 4, 32, Sampling::Global);
            let wi = dir(35.0);
            let mut deltas = 0;
            for k in 0..64 {
                let u1 = (k as f32 + 0.5) / 64.0;
                let u2 = Vec2::new(((k * 37) % 64) as f32 / 64.0 + 0.003, ((k * 11) % 64) as f32 / 64.0 + 0.007);
                let Some(s) = rw.sample(&ctx, wi, u1, u2) else { continue };
                if s.sampled_type & flags::DELTA != 0 {
                    assert_eq!(s.wo, Vec3::new(-wi.x, -wi.y, wi.z));
                    deltas += 1;
                    continue;
                }
                let p = rw.pdf(&ctx, wi, s.wo);
                assert!((s.pdf - p).abs() <= 1e-5 * p, "{} vs {p}", s.pdf);
                let w = rw.eval(&ctx, wi, s.wo) / p;
                assert!((s.weight - w).abs().max_element() <= 1e-5 * w.max_element(), "{} vs {w}", s.weight);
            }
            assert_eq!(deltas > 0, matches!(layers[0].interface, Interface::Smooth));
        }
    }

    /// Component masking: each component's eval counts the walks whose first
    /// upward scattering is that lobe, so the components add up to the whole
    /// (in expectation: 20000 walks each, tolerance 2 %), a disabled top
    /// reflection removes exactly f_r1, and pdf/sample honour the mask.
    #[test]
    fn components_add_up() {
        let tables = Tables::new(beckmann(0.3), 1.5);
        let t2 = Tables::new(Interface::Ggx(Ggx::new(0.2, 0.2)), 1.2);
        let layers = [
            layer(beckmann(0.3), 1.5, 0.1, Some(&tables)),
            layer(Interface::Ggx(Ggx::new(0.2, 0.2)), 1.2, 0.0, Some(&t2)),
        ];
        let base = lam(0.6);
        let rw = RandomWalk::new(&layers, &base, 20_000, 128, Sampling::Local);
        let (comps, n) = rw.layer_components();
        assert_eq!(n, 2);
        assert_eq!(comps[0], flags::GLOSSY_REFLECTION | flags::FRONT_SIDE);
        for (wi, wo) in [(dir(30.0), dir_phi(30.0, 180.0)), (dir(60.0), dir_phi(20.0, 90.0))] {
            let all = rw.eval(&Context::default(), wi, wo).x;
            let parts: Vec<f32> = (0..3).map(|c| rw.eval(&Context::component(c), wi, wo).x).collect();
            let sum: f32 = parts.iter().sum();
            println!("components {parts:?}: sum {sum:.5}, all {all:.5}");
            assert!((sum - all).abs() < 0.02 * all, "{sum} vs {all}");
            let fr1 = refl_f(&beckmann(0.3), wi, wo, 1.5) * wo.z;
            assert!((parts[0] - fr1).abs() <= 1e-6 * fr1, "{} vs {fr1}", parts[0]);
            assert!(parts.iter().all(|&p| p > 0.0));
            let diffuse_only = Context { type_mask: flags::DIFFUSE_REFLECTION, ..Context::default() };
            assert_eq!(rw.eval(&diffuse_only, wi, wo).x, rw.eval(&Context::component(2), wi, wo).x);
        }
        let none = Context::component(7);
        assert_eq!(rw.eval(&none, dir(30.0), dir(40.0)), Vec4::ZERO);
        assert_eq!(rw.pdf(&none, dir(30.0), dir(40.0)), 0.0);
        assert!(rw.sample(&none, dir(30.0), 0.5, Vec2::splat(0.3)).is_none());
    }

    /// Reciprocity, the check of the η² convention on rough interfaces: the
    /// walk from wi and the walk from wo (two strategies each, MIS) estimate
    /// the same f: f(wi, wo) = f(wo, wi) within 2 % at 40000 walks, for two
    /// coats of different η over Lambert and over a rough conductor.
    #[test]
    fn reciprocal() {
        let t1 = Tables::new(beckmann(0.3), 1.5);
        let t2 = Tables::new(Interface::Ggx(Ggx::new(0.4, 0.4)), 1.6 / 1.5);
        let layers = [
            layer(beckmann(0.3), 1.5, 0.1, Some(&t1)),
            layer(Interface::Ggx(Ggx::new(0.4, 0.4)), 1.6 / 1.5, 0.0, Some(&t2)),
        ];
        let metal = TorranceSparrow {
            distribution: Ggx::new(0.3, 0.3),
            fresnel: FresnelTerm::conductor(Vec4::splat(0.2), Vec4::splat(3.0)),
            masking: Masking::Smith,
            sample_visible: true,
            specular: Vec4::ONE,
        };
        let lb = lam(0.8);
        let ctx = Context::default();
        let check = |rw: &dyn Fn(Vec3, Vec3) -> f32| {
            for (wi, wo) in [(dir(20.0), dir_phi(60.0, 160.0)), (dir(70.0), dir_phi(10.0, 90.0))] {
                let (a, b) = (rw(wi, wo) / wo.z, rw(wo, wi) / wi.z);
                println!("reciprocity: {a:.5} vs {b:.5}");
                assert!((a - b).abs() < 0.02 * a.max(b), "{a} vs {b}");
            }
        };
        let rw = RandomWalk::new(&layers, &lb, 40_000, 256, Sampling::Local);
        check(&|wi, wo| rw.eval(&ctx, wi, wo).x);
        let rw = RandomWalk::new(&layers, &metal, 40_000, 256, Sampling::Local);
        check(&|wi, wo| rw.eval(&ctx, wi, wo).x);
    }

    /// Cost of one eval at N = 1, 16, 256 walks (printed, not asserted).
    #[test]
    fn timing() {
        let tables = Tables::new(beckmann(0.3), 1.5);
        let layers = [layer(beckmann(0.3), 1.5, 0.1, Some(&tables))];
        let base = lam(0.8);
        let ctx = Context::default();
        for n in [1u32, 16, 256] {
            let rw = RandomWalk::new(&layers, &base, n, 256, Sampling::Local);
            let reps = (20_000 / n).max(50);
            let mut sink = 0.0f32;
            let t = std::time::Instant::now();
            for k in 0..reps {
                let wo = dir_phi(10.0 + (k % 70) as f32, (k * 13 % 360) as f32);
                sink += rw.eval(&ctx, dir(40.0), wo).x;
            }
            let ns = t.elapsed().as_nanos() as f64 / reps as f64;
            println!("N = {n}: {ns:.0} ns per eval (checksum {sink:.3})");
        }
    }
}
