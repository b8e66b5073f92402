//! Lafortune generalised cosine lobes.
//!
//! f(wi, wo) = ρd / π + Σ_i ρ_i · max(0, Cx,i wi.x wo.x + Cy,i wi.y wo.y + Cz,i wi.z wo.z)^n_i
//! for wi, wo in the upper hemisphere (Lafortune, Foo, Torrance & Greenberg, "Non-Linear
//! Approximation of Reflectance Functions", SIGGRAPH 1997; lecture slide "BRDF – Types",
//! empirical models). Written as a lobe about an axis, each term is a Phong lobe:
//!
//!   (C ⊙ wi) · wo = |C ⊙ wi| (a · wo),   a = normalize(C ⊙ wi),
//!   so ρ max(0, (C ⊙ wi) · wo)^n = ρ |C ⊙ wi|^n max(0, a · wo)^n.
//!
//! C = (-1, -1, 1) gives a = the mirror direction R of wi and the modified Phong lobe cos^n(R, wo);
//! -Cx = -Cy > Cz makes the lobe grow and tilt towards grazing (off-specular reflection); Cx = Cy > 0
//! gives retro-reflection; Cx ≠ Cy anisotropy. Paper-style fits fold ρ into C (ρ = 1, C scaled by
//! s with s^n = ρ_s (n+2)/(2π)); here ρ_i is also a per-lobe spectrum, so both conventions work.
//!
//! Parameters ([`Lafortune::new`] clamps, NaN becomes 0): ρd ∈ [0, 1e6] per channel; per lobe
//! Cx, Cy, Cz ∈ [-1e3, 1e3], n ∈ [0, 1e5] ([`MAX_EXPONENT`]), ρ_i ∈ [0, 1e6]; at most [`MAX_LOBES`]
//! lobes (extra ones are ignored). n = 0 gives the indicator of the hemisphere about a (we keep
//! max(0, ·) meaning "zero where the dot is ≤ 0", so 0^0 = 0 here). Each lobe power is capped at
//! 1e20 ([`MAX_LOBE_VALUE`]) so absurd sets (|C|^n > 1e20) stay finite; no fitted set comes near it.
//! Components: 0 = diffuse, 1 = all lobes as one glossy component ([`Lafortune::components`]).
//!
//! Status (figures from `tests::energy_report`: midpoint quadrature, 400 × 400 in (cos θo, φo),
//! θi in 5° steps from 0° to 85°):
//! - Energy: not conserving in general. Normalised Phong lobe (C = s(-1,-1,1), n = 20,
//!   s^20 = 22/2π): max directional albedo 1.000 at θi = 0° (exact value 1), then ≈ cos θi
//!   (0.707 at 45°, 0.138 at 85°). Off-specular lobe C = s(-1.1,-1.1,1), n = 20: 1.000 at 0°,
//!   max 2.010 at 60° (1.826 at 45°, 0.885 at 85°): gains energy. Retro-reflective C = s(1,1,1):
//!   the same figures as the Phong lobe, since (Cx, Cy, Cz) and (-Cx, -Cy, Cz) always have equal
//!   albedo (tested). Plugin default (ρd 0.5, C = (-1,-1,1), n = 20, ρ 1): max 0.786 at 0°.
//! - Reciprocity: yes; each term is symmetric in wi and wo (`tests::reciprocal`, rel. 1e-5).
//! - Sampling: exact mixture pdf. The diffuse term is cosine sampled; lobe i is sampled as
//!   cos^n about its axis a (pdf (n+1)/(2π) max(0, a·wo)^n over the sphere); samples below the
//!   horizon return None, so a lobe whose axis is low or below the horizon keeps a valid pdf
//!   (which then integrates to less than 1 over the upper hemisphere). Selection probabilities
//!   are ∝ each term's estimated albedo at this wi: max ρd for the diffuse term and
//!   |C⊙wi|^n · 2π/(n+2) · g · max ρ_i for a lobe, with g = max(a.z, h^(n+1), 1e-3 h),
//!   h = (1 + a.z)/2 (the axis-elevation factor g is exact at n = 0 and for a = z, close for
//!   narrow lobes well above the horizon, and zero only for a = -z, where the lobe lies wholly
//!   below the horizon). Checked by
//!   `tests::chi_square_sampling` (histogram vs. integrated pdf, None fraction as one more bin).

use crate::bsdf::{flags, Bsdf, Context, Sample};
use crate::models::coating::AlbedoEstimate;
use crate::spectrum::Spectrum;
use crate::warp;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, TAU};

/// Largest number of lobes a [`Lafortune`] holds.
pub const MAX_LOBES: usize = 8;
/// Exponents are clamped to [0, MAX_EXPONENT].
pub const MAX_EXPONENT: f32 = 1e5;
/// Lobe coefficients Cx, Cy, Cz are clamped to [-MAX_COEFFICIENT, MAX_COEFFICIENT].
pub const MAX_COEFFICIENT: f32 = 1e3;
/// Reflectances (diffuse and per lobe) are clamped to [0, MAX_REFLECTANCE].
pub const MAX_REFLECTANCE: f32 = 1e6;
/// Cap on max(0, (C⊙wi)·wo)^n and on |C⊙wi|^n, keeping values finite for any coefficients.
pub const MAX_LOBE_VALUE: f32 = 1e20;

const INV_TAU: f32 = 1.0 / TAU;

/// One generalised cosine lobe: ρ · max(0, Cx wi.x wo.x + Cy wi.y wo.y + Cz wi.z wo.z)^exponent.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LafortuneLobe {
    pub c: Vec3,
    pub exponent: f32,
    pub reflectance: Spectrum,
}

impl LafortuneLobe {
    const ZERO: Self = Self { c: Vec3::ZERO, exponent: 0.0, reflectance: Spectrum::ZERO };

    pub fn new(c: Vec3, exponent: f32, reflectance: Spectrum) -> Self {
        Self { c, exponent, reflectance }
    }

    /// The modified Phong lobe ρ cos^n(R, wo): C = (-1, -1, 1).
    pub fn phong(exponent: f32, reflectance: Spectrum) -> Self {
        Self::new(Vec3::new(-1.0, -1.0, 1.0), exponent, reflectance)
    }

    fn clamped(self) -> Self {
        let c = Vec3::new(
            clamp_nan0(self.c.x, -MAX_COEFFICIENT, MAX_COEFFICIENT),
            clamp_nan0(self.c.y, -MAX_COEFFICIENT, MAX_COEFFICIENT),
            clamp_nan0(self.c.z, -MAX_COEFFICIENT, MAX_COEFFICIENT),
        );
        Self {
            c,
            exponent: clamp_nan0(self.exponent, 0.0, MAX_EXPONENT),
            reflectance: clamp_spectrum(self.reflectance),
        }
    }

    /// max(0, (C⊙wi)·wo)^n, capped.
    #[inline]
    fn value(&self, wi: Vec3, wo: Vec3) -> f32 {
        lobe_power((self.c * wi).dot(wo), self.exponent)
    }

    /// The lobe axis a = normalize(C⊙wi) and the albedo estimate (without ρ)
    /// |C⊙wi|^n · 2π/(n+2) · g, g = max(a.z, h^(n+1), 1e-3 h), h = (1 + a.z)/2; None when C⊙wi = 0.
    /// g is exact at n = 0 (π/2 (1 + a.z)) and for a = z; a.z is the unclipped value
    /// (∫ (a·w)^n w dω = 2π/(n+2) a), close for narrow lobes; g = 0 only for a = -z.
    #[inline]
    fn axis_estimate(&self, wi: Vec3) -> Option<(Vec3, f32)> {
        let v = self.c * wi;
        let a = v.try_normalize()?;
        let n = self.exponent;
        let m = v.length().powf(n).min(MAX_LOBE_VALUE);
        let h = (0.5 * (1.0 + a.z)).clamp(0.0, 1.0);
        let g = a.z.max(h.powf(n + 1.0)).max(1e-3 * h);
        Some((a, m * TAU / (n + 2.0) * g))
    }
}

#[inline]
fn clamp_nan0(x: f32, lo: f32, hi: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(lo, hi)
    }
}

#[inline]
fn clamp_spectrum(s: Spectrum) -> Spectrum {
    Spectrum::new(
        clamp_nan0(s.x, 0.0, MAX_REFLECTANCE),
        clamp_nan0(s.y, 0.0, MAX_REFLECTANCE),
        clamp_nan0(s.z, 0.0, MAX_REFLECTANCE),
        clamp_nan0(s.w, 0.0, MAX_REFLECTANCE),
    )
}

/// Strictly above the horizon (false for NaN).
#[inline]
fn above(w: Vec3) -> bool {
    w.z > 0.0
}

/// max(0, x)^n with 0 where x ≤ 0 (also for n = 0) and a cap; NaN gives 0.
#[inline]
fn lobe_power(x: f32, n: f32) -> f32 {
    if x > 0.0 {
        x.powf(n).min(MAX_LOBE_VALUE)
    } else {
        0.0
    }
}

/// Selection probabilities for one wi: index 0 the diffuse term, 1 + i lobe i.
#[derive(Clone, Copy, Debug)]
struct Mixture {
    p: [f32; MAX_LOBES + 1],
    axis: [Vec3; MAX_LOBES],
}

/// Diffuse term plus up to [`MAX_LOBES`] generalised cosine lobes; see the module header.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lafortune {
    diffuse: Spectrum,
    lobes: [LafortuneLobe; MAX_LOBES],
    count: usize,
    components: [u32; 2],
}

impl Lafortune {
    /// `diffuse`: ρd (f gets ρd/π); `lobes`: the first [`MAX_LOBES`] are used (the caller validates
    /// the count). Clamps ρ to [0, 1e6], C to [-1e3, 1e3], exponents to [0, 1e5]; NaN becomes 0.
    pub fn new(diffuse: Spectrum, lobes: &[LafortuneLobe]) -> Self {
        let count = lobes.len().min(MAX_LOBES);
        let mut stored = [LafortuneLobe::ZERO; MAX_LOBES];
        for (s, l) in stored.iter_mut().zip(lobes) {
            *s = l.clamped();
        }
        let anisotropic = stored[..count].iter().any(|l| l.c.x != l.c.y);
        let glossy = flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | if anisotropic { flags::ANISOTROPIC } else { 0 };
        let components = [flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE, glossy];
        Self { diffuse: clamp_spectrum(diffuse), lobes: stored, count, components }
    }

    /// Component flags: [diffuse term, all lobes (glossy, ANISOTROPIC if some lobe has Cx ≠ Cy)].
    pub fn components(&self) -> [u32; 2] {
        self.components
    }

    /// The clamped diffuse reflectance ρd.
    pub fn diffuse(&self) -> Spectrum {
        self.diffuse
    }

    /// The clamped lobes in use.
    pub fn lobes(&self) -> &[LafortuneLobe] {
        &self.lobes[..self.count]
    }

    #[inline]
    fn enabled(ctx: &Context) -> (bool, bool) {
        (ctx.is_enabled(flags::DIFFUSE_REFLECTION, 0), ctx.is_enabled(flags::GLOSSY_REFLECTION, 1))
    }

    /// f · cos θo of the enabled components.
    #[inline]
    fn f_cos(&self, (diffuse_on, glossy_on): (bool, bool), wi: Vec3, wo: Vec3) -> Spectrum {
        if !(above(wi) && above(wo)) {
            return Spectrum::ZERO;
        }
        let mut f = if diffuse_on { self.diffuse * FRAC_1_PI } else { Spectrum::ZERO };
        if glossy_on {
            for l in self.lobes() {
                let v = l.value(wi, wo);
                if v > 0.0 {
                    f += l.reflectance * v;
                }
            }
        }
        f * wo.z
    }

    /// Selection probabilities at wi; None when wi is not above the horizon or nothing enabled can
    /// reflect (then eval is zero too).
    fn mixture(&self, (diffuse_on, glossy_on): (bool, bool), wi: Vec3) -> Option<Mixture> {
        if !above(wi) {
            return None;
        }
        let mut p = [0.0f32; MAX_LOBES + 1];
        let mut axis = [Vec3::Z; MAX_LOBES];
        if diffuse_on {
            p[0] = self.diffuse.max_element();
        }
        if glossy_on {
            for (i, l) in self.lobes().iter().enumerate() {
                if let Some((a, est)) = l.axis_estimate(wi) {
                    axis[i] = a;
                    p[i + 1] = est * l.reflectance.max_element();
                }
            }
        }
        let total: f32 = p.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        let inv = total.recip();
        p.iter_mut().for_each(|x| *x *= inv);
        Some(Mixture { p, axis })
    }

    #[inline]
    fn mixture_pdf(&self, mix: &Mixture, wo: Vec3) -> f32 {
        if !above(wo) {
            return 0.0;
        }
        let mut pdf = mix.p[0] * warp::cosine_hemisphere_pdf(wo);
        for (i, l) in self.lobes().iter().enumerate() {
            let p = mix.p[i + 1];
            if p > 0.0 {
                let n = l.exponent;
                pdf += p * (n + 1.0) * INV_TAU * lobe_power(mix.axis[i].dot(wo), n);
            }
        }
        pdf
    }
}

impl Bsdf for Lafortune {
    fn flags(&self) -> u32 {
        self.components[0] | self.components[1]
    }

    #[inline]
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Spectrum {
        self.f_cos(Self::enabled(ctx), wi, wo)
    }

    #[inline]
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> f32 {
        if !above(wo) {
            return 0.0;
        }
        self.mixture(Self::enabled(ctx), wi).map_or(0.0, |m| self.mixture_pdf(&m, wo))
    }

    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> (Spectrum, f32) {
        let on = Self::enabled(ctx);
        if !(above(wi) && above(wo)) {
            return (Spectrum::ZERO, 0.0);
        }
        let pdf = self.mixture(on, wi).map_or(0.0, |m| self.mixture_pdf(&m, wo));
        (self.f_cos(on, wi, wo), pdf)
    }

    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        let on = Self::enabled(ctx);
        let mix = self.mixture(on, wi)?;
        // The first index whose cumulative probability exceeds u1 (the last positive one if
        // rounding leaves u1 past the total).
        let mut k = usize::MAX;
        let mut cdf = 0.0;
        for (i, &p) in mix.p.iter().enumerate() {
            if p > 0.0 {
                k = i;
                cdf += p;
                if u1 < cdf {
                    break;
                }
            }
        }
        let (wo, sampled_type, sampled_component) = if k == 0 {
            (warp::square_to_cosine_hemisphere(u2), flags::DIFFUSE_REFLECTION, 0)
        } else {
            let n = self.lobes[k - 1].exponent;
            (warp::square_to_cosine_power(mix.axis[k - 1], n, u2), flags::GLOSSY_REFLECTION, 1)
        };
        if !above(wo) {
            return None;
        }
        let pdf = self.mixture_pdf(&mix, wo);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let weight = self.f_cos(on, wi, wo) / pdf;
        weight.is_finite().then_some(Sample { wo, pdf, eta: 1.0, weight, sampled_type, sampled_component })
    }
}

impl AlbedoEstimate for Lafortune {
    /// ρd plus each lobe's estimated albedo (the sampling estimate above) averaged over wi at
    /// cos θ = 0.6 along x and along y; clamped to [0, 1].
    fn albedo_estimate(&self) -> Spectrum {
        let (d, g) = self.albedo_parts();
        (d + g).clamp(Spectrum::ZERO, Spectrum::ONE)
    }

    /// max ρd / (max ρd + max lobe estimate); 1 when both are zero.
    fn diffuse_fraction(&self) -> f32 {
        let (d, g) = self.albedo_parts();
        let (d, g) = (d.max_element(), g.max_element());
        if d + g > 0.0 {
            (d / (d + g)).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }
}

impl Lafortune {
    fn albedo_parts(&self) -> (Spectrum, Spectrum) {
        let mut g = Spectrum::ZERO;
        for wi in [Vec3::new(0.8, 0.0, 0.6), Vec3::new(0.0, 0.8, 0.6)] {
            for l in self.lobes() {
                if let Some((_, est)) = l.axis_estimate(wi) {
                    g += l.reflectance * (0.5 * est);
                }
            }
        }
        (self.diffuse, g.min(Spectrum::splat(MAX_LOBE_VALUE)))
    }
}

/// Parses the compact lobe list of the Mitsuba plugin, e.g. `"-1 -1 1 20; 0.5 0.5 0.8 5"`: lobes
/// separated by `;` (one trailing `;` allowed), each four numbers `cx cy cz exponent` separated by
/// spaces or commas. An empty or blank string is no lobes. Errors name the lobe and the number
/// (both 1-based): non-numbers, non-finite values, a negative exponent, a wrong count, or more
/// than [`MAX_LOBES`] lobes. Exponents above [`MAX_EXPONENT`] are accepted ([`Lafortune::new`]
/// clamps them).
pub fn parse_lobes(s: &str) -> Result<Vec<(Vec3, f32)>, String> {
    const NAMES: [&str; 4] = ["cx", "cy", "cz", "exponent"];
    let mut segments: Vec<&str> = s.split(';').collect();
    if segments.last().is_some_and(|t| t.trim().is_empty()) {
        segments.pop();
    }
    if segments.len() > MAX_LOBES {
        return Err(format!("{} lobes given, at most {MAX_LOBES} are supported", segments.len()));
    }
    let mut out = Vec::with_capacity(segments.len());
    for (i, seg) in segments.iter().enumerate() {
        let lobe = i + 1;
        let fields: Vec<&str> = seg.split(|c: char| c.is_whitespace() || c == ',').filter(|t| !t.is_empty()).collect();
        if fields.len() != 4 {
            return Err(format!("lobe {lobe}: expected 4 numbers (cx cy cz exponent), found {}", fields.len()));
        }
        let mut v = [0.0f32; 4];
        for (j, t) in fields.iter().enumerate() {
            let x: f32 = t
                .parse()
                .map_err(|_| format!("lobe {lobe}: number {} ({}) is not a number: '{t}'", j + 1, NAMES[j]))?;
            if !x.is_finite() {
                return Err(format!("lobe {lobe}: number {} ({}) must be finite: '{t}'", j + 1, NAMES[j]));
            }
            v[j] = x;
        }
        if v[3] < 0.0 {
            return Err(format!("lobe {lobe}: number 4 (exponent) must be >= 0: '{}'", fields[3]));
        }
        out.push((Vec3::new(v[0], v[1], v[2]), v[3]));
    }
    Ok(out)
}

// The material description (see docs/architecture.md, "Adding a model").

use crate::material::registry::{Declared, LeafModel};
use crate::material::{err, field, FieldDoc, Fields, Host, ModelDoc, ParamError, Parser, Query, SpecParam};
use crate::models::{Leaf, Model};
use glam::Vec4;
use serde_json::Value;

/// `lafortune` as a material holds it.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct LafortuneDesc {
    diffuse: SpecParam,
    specular: SpecParam,
    /// (C, exponent, reflectance) per lobe.
    lobes: Vec<(Vec3, f32, SpecParam)>,
}

/// The fields of one lobe of the array form (not a model: not in `MODELS`).
const LOBE_FIELDS: [FieldDoc; 5] = [
    field(Host::Number, "cx", "float", "-1", "coefficient Cx"),
    field(Host::Number, "cy", "float", "-1", "coefficient Cy"),
    field(Host::Number, "cz", "float", "1", "coefficient Cz"),
    field(Host::Number, "exponent", "float", "20", "exponent n ≥ 0"),
    field(Host::Texture, "reflectance", "spectrum", "1", "the lobe's reflectance"),
];

impl Declared for LafortuneDesc {
    const DOCS: &'static [ModelDoc] = &[ModelDoc {
        name: "lafortune",
        summary: "Lafortune et al. 1997: generalised cosine lobes [Cx ux vx + Cy uy vy + Cz uz vz]^n plus a diffuse term.",
        fields: &[
            field(Host::Texture, "diffuse_reflectance", "spectrum", "0.5", "Lambertian albedo ρd"),
            field(Host::Text, "lobes", "array or string", "one lobe (-1, -1, 1, 20)", "up to 8 lobes: [{\"cx\", \"cy\", \"cz\", \"exponent\", \"reflectance\"}, ...] or (Mitsuba) \"cx cy cz n; ...\"; Cx = Cy = -1, Cz = 1 is a Phong lobe"),
            field(Host::Texture, "specular_reflectance", "spectrum", "1", "scale factor on every lobe (colours them)"),
        ],
    }];
    fn parse(p: &mut Parser, f: &Fields, _: &str) -> Result<Model, ParamError> {
        Ok(Self {
            diffuse: p.spectrum(f, "diffuse_reflectance")?,
            specular: p.spectrum(f, "specular_reflectance")?,
            lobes: lobes(p, f)?,
        }
        .into())
    }
}

/// The lobes: an array of {"cx", "cy", "cz", "exponent", "reflectance"}
/// objects, or Mitsuba's string form "cx cy cz n; ...". By default one
/// lobe of [`LOBE_FIELDS`]' defaults.
fn lobes(p: &mut Parser, f: &Fields) -> Result<Vec<(Vec3, f32, SpecParam)>, ParamError> {
    let path = f.path("lobes");
    let lobes = match f.get("lobes") {
        None => {
            let none = serde_json::Map::new();
            let lf = Fields::new(&none, String::new(), &LOBE_FIELDS, "a lobe", false)?;
            let c = Vec3::new(lf.default("cx"), lf.default("cy"), lf.default("cz"));
            vec![(c, lf.default("exponent"), SpecParam::Const(Vec4::splat(lf.default("reflectance"))))]
        }
        Some(Value::String(text)) => parse_lobes(text)
            .map_err(|m| ParamError { field: path.clone(), message: m, kind: crate::material::ErrorKind::Value })?
            .into_iter()
            .map(|(c, n)| (c, n, SpecParam::Const(Vec4::ONE)))
            .collect(),
        Some(Value::Array(items)) => {
            let mut lobes = Vec::new();
            for (i, item) in items.iter().enumerate() {
                let Value::Object(obj) = item else {
                    return err(
                        &format!("{path}[{i}]"),
                        "a lobe must be an object {\"cx\", \"cy\", \"cz\", \"exponent\"}",
                    );
                };
                let lf = Fields::new(obj, format!("{path}[{i}]."), &LOBE_FIELDS, "a lobe", false)?;
                let num = |k: &str| -> Result<f32, ParamError> {
                    match lf.get(k) {
                        None => Ok(lf.default(k)),
                        Some(v) => v.as_f64().map(|x| x as f32).filter(|x| x.is_finite()).ok_or_else(|| ParamError {
                            field: lf.path(k),
                            message: format!("expected a finite number, got {v}"),
                            kind: crate::material::ErrorKind::Value,
                        }),
                    }
                };
                let c = Vec3::new(num("cx")?, num("cy")?, num("cz")?);
                let n = num("exponent")?;
                lf.range("exponent").check(&lf.path("exponent"), n)?;
                lobes.push((c, n, p.spectrum(&lf, "reflectance")?));
            }
            lobes
        }
        Some(v) => return err(&path, format!("expected an array of lobes or a string \"cx cy cz n; ...\", got {v}")),
    };
    if lobes.len() > MAX_LOBES {
        return err(&path, format!("at most {MAX_LOBES} lobes (got {})", lobes.len()));
    }
    Ok(lobes)
}

impl LeafModel for LafortuneDesc {
    #[inline]
    fn bind(&self, q: &Query) -> Leaf<'static> {
        let scale = self.specular.get(q);
        let mut bound = [LafortuneLobe::new(Vec3::ZERO, 0.0, Vec4::ZERO); MAX_LOBES];
        for (b, (c, n, r)) in bound.iter_mut().zip(&self.lobes) {
            *b = LafortuneLobe::new(*c, *n, r.get(q) * scale);
        }
        Leaf::Lafortune(Lafortune::new(self.diffuse.get(q), &bound[..self.lobes.len().min(MAX_LOBES)]))
    }
    fn components(&self) -> Vec<u32> {
        let aniso = if self.lobes.iter().any(|(c, ..)| c.x != c.y) { flags::ANISOTROPIC } else { 0 };
        vec![flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE, flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | aniso]
    }
    fn heap_bytes(&self) -> usize {
        self.diffuse.heap_bytes()
            + self.specular.heap_bytes()
            + self.lobes.capacity() * std::mem::size_of::<(Vec3, f32, SpecParam)>()
            + self.lobes.iter().map(|(_, _, r)| r.heap_bytes()).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{self, dir, Chi2Grid, Expect};
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64;

    fn lobe(cx: f32, cy: f32, cz: f32, n: f32, rho: f32) -> LafortuneLobe {
        LafortuneLobe::new(Vec3::new(cx, cy, cz), n, Spectrum::splat(rho))
    }

    fn albedo(m: &Lafortune, wi: Vec3) -> f64 {
        testkit::hemisphere(400, 400, |wo| m.eval(&Context::default(), wi, wo).x as f64)
    }

    /// Parameter sets used by the sampling tests.
    fn sets() -> Vec<(&'static str, Lafortune)> {
        vec![
            ("default", Lafortune::new(Spectrum::splat(0.5), &[LafortuneLobe::phong(20.0, Spectrum::ONE)])),
            (
                "three lobes",
                Lafortune::new(
                    Spectrum::splat(0.2),
                    &[
                        lobe(-1.1, -1.1, 1.0, 20.0, 0.5),
                        lobe(0.9, 0.9, 1.0, 8.0, 0.3),
                        lobe(-1.2, -0.6, 0.9, 15.0, 0.4),
                    ],
                ),
            ),
            ("axis below horizon", Lafortune::new(Spectrum::ZERO, &[lobe(1.0, 1.0, -0.3, 3.0, 1.0)])),
            ("n = 0", Lafortune::new(Spectrum::splat(0.1), &[lobe(-1.0, -1.0, 1.0, 0.0, 0.2)])),
        ]
    }

    #[test]
    fn phong_special_case_hand_check() {
        // C = (-1,-1,1): C⊙wi = (-wi.x, -wi.y, wi.z) = R, |R| = 1, so the lobe is cos^n(R, wo).
        // wi at θ = 30° (φ = 0), R at 30° on the -x side; wo at 50° on the -x side: angle(R, wo) = 20°,
        // cos 20° = 0.9396926, ^20 = exp(20 ln 0.9396926) = exp(-1.244042) = 0.288205.
        // eval = (ρd/π + ρ · 0.288205) · cos 50° = (0.5/π + 2 · 0.288205) · 0.6427876 = 0.472812.
        let m = Lafortune::new(Spectrum::splat(0.5), &[LafortuneLobe::phong(20.0, Spectrum::splat(2.0))]);
        let v = m.eval(&Context::default(), dir(30.0, 0.0), dir(50.0, 180.0));
        assert!((v.x - 0.472812).abs() < 2e-5, "{}", v.x);
        // Out of plane: wo = (0.6, 0.48, 0.64) (unit), R = (-0.5, 0, 0.8660254):
        // R·wo = -0.3 + 0.5542563 = 0.2542563; ^20 = 1.2851e-12; eval ≈ 0.5/π · 0.64 = 0.1018592.
        let wo = Vec3::new(0.6, 0.48, 0.64);
        let r = Vec3::new(-0.5, 0.0, 0.8660254);
        let expect = (0.5 / std::f64::consts::PI + 2.0 * (r.dot(wo) as f64).powi(20)) * 0.64;
        let v = m.eval(&Context::default(), dir(30.0, 0.0), wo);
        assert!((v.x as f64 - expect).abs() < 1e-6 && (expect - 0.1018592).abs() < 1e-6);
        // Anisotropic lobe C = (-1.2, -0.6, 0.9), n = 2, ρ = 1, no diffuse; wi = (0.6, 0, 0.8):
        // wo = (0, 0.6, 0.8): dot = 0.9·0.64 = 0.576, ^2 = 0.331776, eval = 0.331776·0.8 = 0.2654208.
        // wo = (-0.6, 0, 0.8): dot = 1.2·0.36 + 0.576 = 1.008, ^2 = 1.016064, eval = 0.8128512.
        let a = Lafortune::new(Spectrum::ZERO, &[lobe(-1.2, -0.6, 0.9, 2.0, 1.0)]);
        let wi = Vec3::new(0.6, 0.0, 0.8);
        assert!((a.eval(&Context::default(), wi, Vec3::new(0.0, 0.6, 0.8)).x - 0.2654208).abs() < 1e-6);
        assert!((a.eval(&Context::default(), wi, Vec3::new(-0.6, 0.0, 0.8)).x - 0.8128512).abs() < 1e-6);
    }

    #[test]
    fn exponent_zero() {
        // C = (0,0,1), n = 0: C⊙wi = (0,0,wi.z), a = z, the lobe is 1 on the whole upper hemisphere:
        // f = ρd/π + ρ, albedo = ρd + πρ = 0.1 + 0.2π = 0.7283185 for every wi.
        let m = Lafortune::new(Spectrum::splat(0.1), &[lobe(0.0, 0.0, 1.0, 0.0, 0.2)]);
        for t in [0.0, 40.0, 80.0] {
            let wi = dir(t, 30.0);
            let v = m.eval(&Context::default(), wi, dir(70.0, 200.0));
            assert!((v.x - (0.1 / std::f32::consts::PI + 0.2) * 70f32.to_radians().cos()).abs() < 1e-6);
            let a = albedo(&m, wi);
            assert!((a - 0.7283185).abs() < 1e-4, "{a}");
        }
        // C = (-1,-1,1), n = 0: the indicator of R·wo > 0. wi = (0.6,0,0.8), R = (-0.6,0,0.8);
        // wo = (0.8,0,0.6): R·wo = 0 -> 0; wo = (0.6,0,0.8): R·wo = 0.28 > 0 -> 1.
        let m = Lafortune::new(Spectrum::ZERO, &[lobe(-1.0, -1.0, 1.0, 0.0, 1.0)]);
        let wi = Vec3::new(0.6, 0.0, 0.8);
        assert_eq!(m.eval(&Context::default(), wi, Vec3::new(0.8, 0.0, 0.6)).x, 0.0);
        assert!((m.eval(&Context::default(), wi, Vec3::new(0.6, 0.0, 0.8)).x - 0.8).abs() < 1e-6);
        // Albedo: the hemisphere about R intersected with the upper one, cosine weighted,
        // = π/2 (1 + R.z) = π/2 · 1.8 = 2.827433.
        let a = albedo(&m, wi);
        assert!((a - 2.827433).abs() < 2e-3, "{a}");
        // The albedo estimate is exact in this case (R.z = 0.6 at cos θ = 0.6): clamped to 1.
        assert_eq!(m.albedo_estimate(), Spectrum::ONE);
    }

    #[test]
    fn lobe_below_horizon() {
        // C = (0,0,-1): a = -z, (C⊙wi)·wo = -wi.z wo.z < 0: zero value, zero selection weight.
        let m = Lafortune::new(Spectrum::splat(0.5), &[lobe(0.0, 0.0, -1.0, 5.0, 1.0)]);
        let wi = dir(40.0, 10.0);
        let wo = dir(35.0, 190.0);
        let ctx = Context::default();
        assert!((m.eval(&ctx, wi, wo).x - 0.5 / std::f32::consts::PI * wo.z).abs() < 1e-7);
        assert!((m.pdf(&ctx, wi, wo) - wo.z / std::f32::consts::PI).abs() < 1e-6);
        // Lobes only: nothing can be sampled and the pdf is 0, no NaN.
        let g = Context::component(1);
        assert_eq!(m.eval(&g, wi, wo), Spectrum::ZERO);
        assert_eq!(m.pdf(&g, wi, wo), 0.0);
        assert!(m.sample(&g, wi, 0.5, Vec2::splat(0.5)).is_none());
        // Partly below: C = (1,1,-1), wi at 60°: a = (wi.x, wi.y, -wi.z), a.z = -0.5; the pdf over
        // the upper hemisphere integrates to the fraction of samples that are not None.
        let m = Lafortune::new(Spectrum::ZERO, &[lobe(1.0, 1.0, -1.0, 2.0, 1.0)]);
        let wi = dir(60.0, 0.0);
        // ∫ over w.z > 0 of 3/(2π) max(0, a·w)^2: the share of the lobe above the horizon.
        let integral = testkit::hemisphere(400, 400, |wo| m.pdf(&ctx, wi, wo) as f64);
        let mut rng = Pcg64::seed_from_u64(7);
        let n = 200_000;
        let mut ok = 0;
        for _ in 0..n {
            if let Some(s) = m.sample(&ctx, wi, rng.random(), Vec2::new(rng.random(), rng.random())) {
                assert!(s.wo.z > 0.0 && s.weight.is_finite() && s.pdf > 0.0);
                ok += 1;
            }
        }
        let frac = ok as f64 / n as f64;
        // Binomial σ = sqrt(p(1-p)/n) ≈ 1.1e-3; allow 5σ.
        println!("axis below horizon: ∫pdf = {integral:.4}, sampled fraction = {frac:.4}");
        assert!((integral - frac).abs() < 5.5e-3, "{integral} vs {frac}");
        assert!(integral > 0.01 && integral < 0.5);
    }

    #[test]
    fn zero_coefficients() {
        // C = 0: the lobe is 0 everywhere, its axis undefined; only the diffuse term remains.
        let m = Lafortune::new(Spectrum::splat(0.5), &[lobe(0.0, 0.0, 0.0, 10.0, 1.0), lobe(0.0, 0.0, 0.0, 0.0, 1.0)]);
        let ctx = Context::default();
        let (wi, wo) = (dir(20.0, 0.0), dir(50.0, 90.0));
        assert!((m.eval(&ctx, wi, wo).x - 0.5 / std::f32::consts::PI * wo.z).abs() < 1e-7);
        assert!((m.pdf(&ctx, wi, wo) - wo.z / std::f32::consts::PI).abs() < 1e-6);
        let s = m.sample(&ctx, wi, 0.9, Vec2::new(0.3, 0.6)).unwrap();
        assert_eq!(s.sampled_component, 0);
        // No diffuse either: everything is zero, no sample.
        let z = Lafortune::new(Spectrum::ZERO, &[lobe(0.0, 0.0, 0.0, 0.0, 1.0)]);
        assert_eq!(z.eval(&ctx, wi, wo), Spectrum::ZERO);
        assert_eq!(z.pdf(&ctx, wi, wo), 0.0);
        assert!(z.sample(&ctx, wi, 0.5, Vec2::splat(0.5)).is_none());
        assert!(z.albedo_estimate() == Spectrum::ZERO && z.diffuse_fraction() == 1.0);
    }

    #[test]
    fn parameter_clamps() {
        let m = Lafortune::new(
            Spectrum::new(-1.0, f32::NAN, 2e6, 0.5),
            &[
                lobe(-1.0, -1.0, 1.0, 1e9, 1.0),
                lobe(f32::NAN, 5e3, -5e3, -3.0, f32::INFINITY),
                lobe(1.0, 1.0, 1.0, f32::NAN, 1.0),
            ],
        );
        assert_eq!(m.diffuse(), Spectrum::new(0.0, 0.0, MAX_REFLECTANCE, 0.5));
        let l = m.lobes();
        assert_eq!(l[0].exponent, MAX_EXPONENT);
        assert_eq!((l[1].c, l[1].exponent), (Vec3::new(0.0, 1e3, -1e3), 0.0));
        assert_eq!(l[1].reflectance, Spectrum::splat(MAX_REFLECTANCE));
        assert_eq!(l[2].exponent, 0.0);
        // More than MAX_LOBES: the rest is ignored.
        let many = [LafortuneLobe::phong(5.0, Spectrum::ONE); 11];
        assert_eq!(Lafortune::new(Spectrum::ZERO, &many).lobes().len(), MAX_LOBES);
        // Huge |C|^n is capped: finite values, pdfs, weights.
        let big = Lafortune::new(Spectrum::ONE, &[lobe(3.0, 3.0, 3.0, 1e5, 1e6), lobe(-2.0, -2.0, 2.0, 50.0, 1.0)]);
        let wi = dir(30.0, 0.0);
        let v = big.eval(&Context::default(), wi, wi);
        assert!(v.is_finite() && v.x > 1e20);
        let mut rng = Pcg64::seed_from_u64(3);
        for _ in 0..2000 {
            if let Some(s) = big.sample(&Context::default(), wi, rng.random(), Vec2::new(rng.random(), rng.random())) {
                assert!(s.weight.is_finite() && s.pdf.is_finite() && s.pdf > 0.0);
            }
        }
        // n = 1e5 at the exact mirror direction: cos^n(R, R) = 1.
        let sharp = Lafortune::new(Spectrum::ZERO, &[LafortuneLobe::phong(1e5, Spectrum::ONE)]);
        let r = Vec3::new(-wi.x, -wi.y, wi.z);
        let v = sharp.eval(&Context::default(), wi, r);
        assert!((v.x - r.z).abs() < 1e-2 * r.z, "{}", v.x);
    }

    #[test]
    fn reciprocal() {
        let mut rng = Pcg64::seed_from_u64(11);
        for (name, m) in sets() {
            for _ in 0..500 {
                let wi = warp::square_to_uniform_sphere(Vec2::new(rng.random(), rng.random()));
                let wo = warp::square_to_uniform_sphere(Vec2::new(rng.random(), rng.random()));
                let ctx = Context::default();
                let a = m.eval(&ctx, wi, wo) / wo.z.abs().max(1e-30);
                let b = m.eval(&ctx, wo, wi) / wi.z.abs().max(1e-30);
                assert!((a - b).abs().max_element() <= 1e-5 * a.max_element().max(1e-6), "{name}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn energy_report() {
        // Paper convention: ρ folded into C; the normalised Phong lobe ρ_s (n+2)/(2π) cos^n with
        // ρ_s = 1 is C = s(-1,-1,1), s^n = (n+2)/(2π). Its albedo at normal incidence is
        // s^n · 2π/(n+2) = 1 exactly.
        let n = 20.0f32;
        let s = ((n + 2.0) / std::f32::consts::TAU).powf(1.0 / n);
        let cases = [
            ("normalised Phong s(-1,-1,1) n=20", Lafortune::new(Spectrum::ZERO, &[lobe(-s, -s, s, n, 1.0)])),
            (
                "off-specular s(-1.1,-1.1,1) n=20",
                Lafortune::new(Spectrum::ZERO, &[lobe(-1.1 * s, -1.1 * s, s, n, 1.0)]),
            ),
            ("retro-reflective s(1,1,1) n=20", Lafortune::new(Spectrum::ZERO, &[lobe(s, s, s, n, 1.0)])),
            ("plugin default", Lafortune::new(Spectrum::splat(0.5), &[LafortuneLobe::phong(20.0, Spectrum::ONE)])),
        ];
        let mut maxima = Vec::new();
        for (name, m) in &cases {
            let mut best = (0.0, 0.0);
            let mut row = String::new();
            for t in (0..=85).step_by(5) {
                let a = albedo(m, dir(t as f32, 0.0));
                if a > best.0 {
                    best = (a, t as f64);
                }
                if t % 15 == 0 || t == 85 {
                    row += &format!(" {t}°:{a:.3}");
                }
            }
            println!("{name}: max albedo {:.3} at θi = {}°;{row}", best.0, best.1);
            maxima.push(best);
        }
        // The same lobe written with ρ instead of a scaled C gives the same albedo.
        let rho_form = Lafortune::new(Spectrum::ZERO, &[LafortuneLobe::phong(n, Spectrum::splat(s.powf(n)))]);
        let a = albedo(&rho_form, dir(40.0, 0.0));
        assert!((a - albedo(&cases[0].1, dir(40.0, 0.0))).abs() < 1e-4);
        // Normal incidence: 1 for the normalised lobe, and 0.5 + 2π/22 = 0.7856 for the default.
        assert!((maxima[0].0 - 1.0).abs() < 2e-3 && maxima[0].1 == 0.0);
        assert!((albedo(&cases[3].1, Vec3::Z) - (0.5 + std::f64::consts::TAU / 22.0)).abs() < 2e-3);
        // Off-specular lobes gain energy towards grazing: not conserving.
        assert!(maxima[1].0 > 1.5 && maxima[1].1 >= 45.0);
        // (Cx, Cy, Cz) and (-Cx, -Cy, Cz) have the same albedo: negating Cx, Cy is the rotation
        // wo -> (-wo.x, -wo.y, wo.z), which maps the hemisphere onto itself.
        for t in [0.0, 35.0, 70.0] {
            let (a, b) = (albedo(&cases[0].1, dir(t, 20.0)), albedo(&cases[2].1, dir(t, 20.0)));
            assert!((a - b).abs() < 1e-4, "{a} vs {b}");
        }
        let retro = Lafortune::new(Spectrum::ZERO, &[lobe(1.1 * s, 1.1 * s, s, n, 1.0)]);
        assert!((albedo(&retro, dir(60.0, 0.0)) - albedo(&cases[1].1, dir(60.0, 0.0))).abs() < 1e-4);
    }

    #[test]
    fn chi_square_sampling() {
        // 100k samples over 16 × 32 cells, 10 × 10 midpoints each; Chi2::limit is 5σ.
        let grid = |wi: Vec3| Chi2Grid {
            n_mu: 16,
            n_phi: 32,
            sub: 10,
            samples: 100_000,
            seed: 0x5eed ^ wi.x.to_bits() as u64,
        };
        for (name, m) in sets() {
            for wi in [dir(10.0, 40.0), dir(45.0, 40.0), dir(75.0, 130.0)] {
                let c = testkit::chi_square(&m, &Context::default(), wi, &grid(wi));
                println!(
                    "{name}, θi {:.0}°: chi2 {:.1}, dof {}, limit {:.1}",
                    wi.z.acos().to_degrees(),
                    c.stat,
                    c.dof,
                    c.limit()
                );
                assert!(c.passes(), "{name}: chi2 {} dof {}", c.stat, c.dof);
            }
        }
        // One component only.
        let m = &sets()[1].1;
        let c = testkit::chi_square(m, &Context::component(1), dir(30.0, 0.0), &grid(dir(30.0, 0.0)));
        assert!(c.passes(), "glossy only: {} {}", c.stat, c.dof);
    }

    #[test]
    fn sample_matches_eval_and_pdf() {
        let mut rng = Pcg64::seed_from_u64(5);
        for (name, m) in sets() {
            for ctx in [Context::default(), Context::component(0), Context::component(1)] {
                for t in [0.0, 30.0, 60.0, 89.0] {
                    let wi = dir(t, 25.0);
                    for _ in 0..500 {
                        let Some(s) = m.sample(&ctx, wi, rng.random(), Vec2::new(rng.random(), rng.random())) else {
                            continue;
                        };
                        let (v, p) = m.eval_pdf(&ctx, wi, s.wo);
                        assert!((s.wo.length() - 1.0).abs() < 1e-5 && s.wo.z > 0.0);
                        assert!((s.pdf - p).abs() <= 1e-6 * p && p == m.pdf(&ctx, wi, s.wo), "{name}");
                        assert!((s.weight - v / p).abs().max_element() <= 1e-5 * (v / p).max_element().max(1e-6));
                        assert_eq!(v, m.eval(&ctx, wi, s.wo));
                        assert_eq!(s.eta, 1.0);
                        let expect =
                            if s.sampled_component == 0 { flags::DIFFUSE_REFLECTION } else { flags::GLOSSY_REFLECTION };
                        assert_eq!(s.sampled_type, expect);
                        if ctx.component != u32::MAX {
                            assert_eq!(s.sampled_component, ctx.component);
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn component_masking() {
        let m = &sets()[1].1;
        assert_eq!(m.components()[0], flags::DIFFUSE_REFLECTION | flags::FRONT_SIDE);
        assert_eq!(m.components()[1], flags::GLOSSY_REFLECTION | flags::FRONT_SIDE | flags::ANISOTROPIC);
        assert_eq!(m.flags(), m.components()[0] | m.components()[1]);
        let iso = &sets()[0].1;
        assert_eq!(iso.components()[1], flags::GLOSSY_REFLECTION | flags::FRONT_SIDE);
        let (wi, wo) = (dir(35.0, 10.0), dir(40.0, 200.0));
        let all = m.eval(&Context::default(), wi, wo);
        let d = m.eval(&Context::component(0), wi, wo);
        let g = m.eval(&Context::component(1), wi, wo);
        assert!((all - d - g).abs().max_element() < 1e-6 && d.x > 0.0 && g.x > 0.0);
        assert!((d.x - 0.2 / std::f32::consts::PI * wo.z).abs() < 1e-7);
        assert!((m.pdf(&Context::component(0), wi, wo) - wo.z / std::f32::consts::PI).abs() < 1e-6);
        let mask = |t| Context { type_mask: t, ..Context::default() };
        assert_eq!(m.eval(&mask(flags::GLOSSY_REFLECTION), wi, wo), g);
        assert_eq!(m.pdf(&mask(flags::GLOSSY_REFLECTION), wi, wo), m.pdf(&Context::component(1), wi, wo));
        assert_eq!(m.eval(&mask(flags::DELTA_REFLECTION), wi, wo), Spectrum::ZERO);
        assert_eq!(m.pdf(&Context::component(2), wi, wo), 0.0);
        assert!(m.sample(&mask(flags::DELTA_REFLECTION), wi, 0.5, Vec2::splat(0.5)).is_none());
        // Glossy-only pdf integrates to the fraction of lobe samples above the horizon (≤ 1).
        let i = testkit::hemisphere(300, 300, |w| m.pdf(&Context::component(1), wi, w) as f64);
        assert!(i <= 1.0 + 2e-3 && i > 0.8, "{i}");
        let i = testkit::hemisphere(300, 300, |w| m.pdf(&Context::component(0), wi, w) as f64);
        assert!((i - 1.0).abs() < 1e-3, "{i}");
    }

    #[test]
    fn degenerate_inputs_are_finite() {
        let mut models: Vec<Lafortune> = sets().into_iter().map(|(_, m)| m).collect();
        models.push(Lafortune::new(Spectrum::ZERO, &[]));
        models.push(Lafortune::new(Spectrum::ONE, &[lobe(-1.0, -1.0, 1.0, MAX_EXPONENT, 1.0)]));
        models.push(Lafortune::new(Spectrum::ONE, &[lobe(1e3, -1e3, 1e3, 1e5, 1e6), lobe(0.0, 0.0, 0.0, 0.0, 1.0)]));
        let g = 1e-7f32;
        let s = (1.0 - g * g).sqrt();
        let dirs = [
            Vec3::Z,
            -Vec3::Z,
            Vec3::X,
            Vec3::new(s, 0.0, g),
            Vec3::new(0.0, -s, g),
            Vec3::new(0.6, 0.0, -0.8),
            dir(45.0, 45.0),
            dir(89.9, 300.0),
        ];
        let ctxs = [Context::default(), Context::component(0), Context::component(1)];
        for m in &models {
            testkit::assert_safe_everywhere(m, &ctxs, &dirs, Expect { reflection_only: true }, "lafortune");
            let a = m.albedo_estimate();
            assert!(a.is_finite() && a.min_element() >= 0.0 && a.max_element() <= 1.0);
            assert!((0.0..=1.0).contains(&m.diffuse_fraction()));
        }
    }

    #[test]
    fn albedo_estimate_close_at_typical_angle() {
        // Normalised Phong ρ cos^20 with ρ = 22/(2π): at cos θ = 0.6, R.z = 0.6, g = max(0.6, 0.8^21)
        // = 0.6, estimate 0.6; the lobe is almost wholly above the horizon, so the albedo is ≈ R.z.
        let m = Lafortune::new(Spectrum::ZERO, &[LafortuneLobe::phong(20.0, Spectrum::splat(22.0 / 6.2831855))]);
        let est = m.albedo_estimate().x as f64;
        let exact = albedo(&m, Vec3::new(0.8, 0.0, 0.6));
        println!("normalised Phong at cos θ = 0.6: estimate {est:.4}, quadrature {exact:.4}");
        assert!((est - 0.6).abs() < 1e-5 && (est - exact).abs() < 0.05 * exact);
        assert_eq!(m.diffuse_fraction(), 0.0);
        let d = Lafortune::new(Spectrum::splat(0.3), &[]);
        assert_eq!((d.albedo_estimate(), d.diffuse_fraction()), (Spectrum::splat(0.3), 1.0));
    }

    #[test]
    fn parse_lobe_strings() {
        let l = parse_lobes("-1 -1 1 20; 0.5 0.5 0.8 5").unwrap();
        assert_eq!(l, vec![(Vec3::new(-1.0, -1.0, 1.0), 20.0), (Vec3::new(0.5, 0.5, 0.8), 5.0)]);
        assert_eq!(parse_lobes(" -1,-1, 1 ,1e1 ;").unwrap(), vec![(Vec3::new(-1.0, -1.0, 1.0), 10.0)]);
        assert_eq!(parse_lobes("   ").unwrap(), vec![]);
        let err = |s: &str| parse_lobes(s).unwrap_err();
        assert_eq!(err("-1 -1 1 20; 0.5 x 0.8 5"), "lobe 2: number 2 (cy) is not a number: 'x'");
        assert_eq!(err("-1 -1 1"), "lobe 1: expected 4 numbers (cx cy cz exponent), found 3");
        assert_eq!(err("1 1 1 1;; 1 1 1 1"), "lobe 2: expected 4 numbers (cx cy cz exponent), found 0");
        assert_eq!(err("1 1 1 1; 1 1 1 -2"), "lobe 2: number 4 (exponent) must be >= 0: '-2'");
        assert_eq!(err("1 1 inf 2"), "lobe 1: number 3 (cz) must be finite: 'inf'");
        assert_eq!(err("NaN 1 1 2"), "lobe 1: number 1 (cx) must be finite: 'NaN'");
        assert_eq!(err(&["1 1 1 1"; 9].join(";")), "9 lobes given, at most 8 are supported");
        assert_eq!(err("1 1 1 1 1"), "lobe 1: expected 4 numbers (cx cy cz exponent), found 5");
    }
}
