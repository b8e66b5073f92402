//! The conformance harness: checks that a BSDF samples what its pdf says,
//! that eval, pdf and sample agree, that it conserves energy, how reciprocal
//! it is, that it never returns NaN, Inf or negative values, and that its
//! flags are honest.
//!
//! The checks are generic over [`Subject`]: a Mitsuba BSDF instantiated by the
//! host (ours or any other), or a lamina [`Material`] queried directly (fast
//! unit tests without Mitsuba). Every check uses a fixed seed and states its
//! criterion next to the measured value.

use crate::host::{sample_wo, MitsubaBsdf};
use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::{flags, Context};
use lamina_core::material::{Material, Query};
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// A sampled direction as the harness sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleRec {
    pub wo: Vec3,
    pub pdf: f32,
    pub eta: f32,
    pub weight: Vec4,
    pub sampled_type: u32,
    pub sampled_component: u32,
}

/// Something that samples, evaluates and gives a pdf. Errors are exceptions
/// thrown by the BSDF (reported as failures of the check that met them).
pub trait Subject: Sync {
    fn describe(&self) -> String;
    /// Number of meaningful channels (3 RGB, 4 spectral).
    fn channels(&self) -> usize;
    fn flags(&self) -> u32;
    fn component_flags(&self) -> Vec<u32>;
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<Vec4, String>;
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<f32, String>;
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<(Vec4, f32), String>;
    /// `None` for a failed sample (Mitsuba: pdf 0 or zero weight).
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Result<Option<SampleRec>, String>;

    // Batches: query i is (wi[i], wo[i]) or (wi[i], u[i]); the results come
    // in query order. The defaults make the single queries one by one; a
    // subject in a JIT variant answers a batch in one evaluation.

    fn eval_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<Vec4>, String> {
        lengths(wi.len(), wo.len())?;
        wi.iter().zip(wo).map(|(&a, &b)| self.eval(ctx, a, b)).collect()
    }
    fn pdf_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<f32>, String> {
        lengths(wi.len(), wo.len())?;
        wi.iter().zip(wo).map(|(&a, &b)| self.pdf(ctx, a, b)).collect()
    }
    fn eval_pdf_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<(Vec4, f32)>, String> {
        lengths(wi.len(), wo.len())?;
        wi.iter().zip(wo).map(|(&a, &b)| self.eval_pdf(ctx, a, b)).collect()
    }
    /// `u[i]` is (u1, u2) of query i.
    fn sample_batch(&self, ctx: &Context, wi: &[Vec3], u: &[(f32, Vec2)]) -> Result<Vec<Option<SampleRec>>, String> {
        lengths(wi.len(), u.len())?;
        wi.iter().zip(u).map(|(&w, &(u1, u2))| self.sample(ctx, w, u1, u2)).collect()
    }
    /// Queries per batch call: the harness cuts longer lists into batches of
    /// this size and runs them on rayon's threads.
    fn batch_size(&self) -> usize {
        4096
    }
}

fn lengths(wi: usize, other: usize) -> Result<(), String> {
    if wi != other {
        return Err(format!("a batch of {wi} incident directions with {other} second arguments"));
    }
    Ok(())
}

/// `f` over `0..n` in batches of `s.batch_size()` on rayon's threads, the
/// results concatenated in order.
fn batched<T: Send>(
    s: &dyn Subject,
    n: usize,
    f: impl Fn(std::ops::Range<usize>) -> Result<Vec<T>, String> + Sync,
) -> Result<Vec<T>, String> {
    let size = s.batch_size().max(1);
    let parts: Result<Vec<Vec<T>>, String> =
        (0..n.div_ceil(size)).into_par_iter().map(|k| f(k * size..((k + 1) * size).min(n))).collect();
    Ok(parts?.into_iter().flatten().collect())
}

/// eval_pdf of (wi, wo[i]) for every i, batched.
fn eval_pdf_all(s: &dyn Subject, ctx: &Context, wi: Vec3, wo: &[Vec3]) -> Result<Vec<(Vec4, f32)>, String> {
    batched(s, wo.len(), |r| s.eval_pdf_batch(ctx, &vec![wi; r.len()], &wo[r]))
}

/// pdf of (wi, wo[i]) for every i, batched.
fn pdf_all(s: &dyn Subject, ctx: &Context, wi: Vec3, wo: &[Vec3]) -> Result<Vec<f32>, String> {
    batched(s, wo.len(), |r| s.pdf_batch(ctx, &vec![wi; r.len()], &wo[r]))
}

/// `n` samples at `wi` with random numbers drawn from `rng` in the order of
/// the single-query loops (u1, then u2.x, u2.y), batched.
fn sample_all(
    s: &dyn Subject,
    ctx: &Context,
    wi: Vec3,
    rng: &mut rand_pcg::Pcg64,
    n: usize,
) -> Result<Vec<Option<SampleRec>>, String> {
    let u = draw(rng, n);
    batched(s, n, |r| s.sample_batch(ctx, &vec![wi; r.len()], &u[r]))
}

fn draw(rng: &mut rand_pcg::Pcg64, n: usize) -> Vec<(f32, Vec2)> {
    (0..n)
        .map(|_| {
            let u1: f32 = rng.random();
            (u1, Vec2::new(rng.random(), rng.random()))
        })
        .collect()
}

const ALL_ANGLES: &[f32] = &[0.0, 30.0, 60.0, 85.0];
/// Beckmann below 70 degrees: Mitsuba's (and so torrancesparrow's) Beckmann
/// pdf uses a rational G1 that the chi-square test resolves at grazing
/// incidence (see tests/harness.rs, `beckmann_rational_g1_is_detected_at_grazing`).
const MODERATE_ANGLES: &[f32] = &[0.0, 30.0, 60.0];

/// Every lamina plugin over a parameter table (roughness from near 0 to 1,
/// several IORs, anisotropy), with the incident angles each is checked at.
/// Shared by the test suite and the report.
pub const PLUGIN_TABLE: &[(&str, &[f32])] = &[
    (r#"<bsdf type="lambert"/>"#, ALL_ANGLES),
    (r#"<bsdf type="lambert"><rgb name="reflectance" value="0.9, 0.5, 0.1"/></bsdf>"#, ALL_ANGLES),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.02"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Au"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="1.0"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.5"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><float name="int_ior" value="1.5"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="masking" value="vcavity"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><boolean name="sample_visible" value="false"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><float name="alpha" value="0.1"/><float name="int_ior" value="2.4"/></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><float name="alpha_u" value="0.3"/><float name="alpha_v" value="0.1"/><string name="masking" value="vcavity"/></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.1"/><rgb name="sigma_a" value="0.1, 0.4, 0.8"/><bsdf type="lambert"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.05"/><string name="sampling" value="global"/><bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><string name="material" value="Au"/></bsdf></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="coating"><float name="int_ior" value="1.6"/><bsdf type="lambert"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf></bsdf>"#,
        ALL_ANGLES,
    ),
    (r#"<bsdf type="phong"/>"#, ALL_ANGLES),
    (
        r#"<bsdf type="phong"><boolean name="normalized" value="true"/><float name="exponent" value="5"/><float name="diffuse_reflectance" value="0"/><float name="specular_reflectance" value="0.9"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="blinnphong"><boolean name="normalized" value="true"/><float name="exponent" value="100"/><rgb name="diffuse_reflectance" value="0.6, 0.3, 0.1"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="blinnphong"><float name="exponent" value="1"/><float name="specular_reflectance" value="0.1"/></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (r#"<bsdf type="ward"/>"#, ALL_ANGLES),
    (
        r#"<bsdf type="ward"><float name="alpha_u" value="0.05"/><float name="alpha_v" value="0.3"/><string name="normalization" value="original"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (r#"<bsdf type="lafortune"/>"#, ALL_ANGLES),
    (
        r#"<bsdf type="lafortune"><string name="lobes" value="-0.8 -0.8 0.9 12; 0.4 0.4 0.6 3"/><float name="diffuse_reflectance" value="0.2"/><rgb name="specular_reflectance" value="0.3, 0.5, 0.9"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (r#"<bsdf type="strauss"/>"#, ALL_ANGLES),
    (
        r#"<bsdf type="strauss"><float name="smoothness" value="0.9"/><float name="metalness" value="1"/><rgb name="color" value="0.9, 0.6, 0.2"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (r#"<bsdf type="orennayar"/>"#, ALL_ANGLES),
    (
        r#"<bsdf type="orennayar"><float name="sigma" value="0.5"/><string name="form" value="qualitative"/><rgb name="reflectance" value="0.8, 0.5, 0.3"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="gaussian"/><float name="alpha" value="0.3"/><string name="material" value="Cu"/></bsdf>"#,
        ALL_ANGLES,
    ),
    (r#"<bsdf type="smoothconductor"><string name="material" value="Au"/></bsdf>"#, ALL_ANGLES),
    (r#"<bsdf type="smoothdielectric"><float name="int_ior" value="1.33"/></bsdf>"#, ALL_ANGLES),
    (
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.3"/><bsdf type="smoothconductor"><string name="material" value="Au"/></bsdf></bsdf>"#,
        ALL_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.1"/><bsdf type="orennayar"><float name="alpha" value="0.5"/></bsdf></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/><string name="sampling" value="global"/><bsdf type="ward"><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.3"/></bsdf></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.05"/><rgb name="sigma_a" value="0.2, 0.1, 0.05"/><bsdf type="blinnphong"><boolean name="normalized" value="true"/></bsdf></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (r#"<bsdf type="roughcoating"><float name="alpha" value="0.2"/><bsdf type="lafortune"/></bsdf>"#, MODERATE_ANGLES),
    (r#"<bsdf type="roughcoating"><float name="alpha" value="0.3"/><bsdf type="strauss"/></bsdf>"#, MODERATE_ANGLES),
    (
        r#"<bsdf type="coating"><bsdf type="phong"><boolean name="normalized" value="true"/></bsdf></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.2"/><bsdf type="smoothdielectric"/></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><string name="mode" value="reference"/><integer name="nsamples" value="4"/><float name="alpha" value="0.2"/><rgb name="sigma_a" value="0.1, 0.2, 0.4"/><bsdf type="lambert"/></bsdf>"#,
        MODERATE_ANGLES,
    ),
    (
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.2"/><float name="int_ior" value="1.3"/><bsdf type="coating"><float name="int_ior" value="1.7"/><rgb name="sigma_a" value="0.5, 0.2, 0.1"/><bsdf type="lambert"/></bsdf></bsdf>"#,
        MODERATE_ANGLES,
    ),
];

/// Whether a BSDF of the plugin table is expected to be reciprocal: not when
/// it is flagged non-symmetric (Strauss, and stacks over it) nor in the
/// coatings' reference mode, whose eval is a Monte Carlo estimate.
pub fn expects_reciprocity(subject: &dyn Subject, xml: &str) -> bool {
    subject.flags() & flags::NON_SYMMETRIC == 0 && !xml.contains("\"reference\"")
}

/// Wavelengths the harness uses in spectral variants (nm).
pub const WAVELENGTHS: Vec4 = Vec4::new(440.0, 510.0, 580.0, 650.0);

/// A Mitsuba BSDF under test.
pub struct MitsubaSubject(pub MitsubaBsdf);

impl Subject for MitsubaSubject {
    fn describe(&self) -> String {
        self.0.describe()
    }
    fn channels(&self) -> usize {
        self.0.channels() as usize
    }
    fn flags(&self) -> u32 {
        self.0.flags()
    }
    fn component_flags(&self) -> Vec<u32> {
        (0..self.0.component_count()).filter_map(|i| self.0.component_flags(i).ok()).collect()
    }
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<Vec4, String> {
        self.0.eval(ctx, wi, wo, WAVELENGTHS)
    }
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<f32, String> {
        self.0.pdf(ctx, wi, wo, WAVELENGTHS)
    }
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<(Vec4, f32), String> {
        self.0.eval_pdf(ctx, wi, wo, WAVELENGTHS)
    }
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Result<Option<SampleRec>, String> {
        Ok(sample_rec(&self.0.sample(ctx, wi, u1, u2, WAVELENGTHS)?))
    }
    fn eval_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<Vec4>, String> {
        self.0.eval_batch(ctx, wi, wo, WAVELENGTHS)
    }
    fn pdf_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<f32>, String> {
        self.0.pdf_batch(ctx, wi, wo, WAVELENGTHS)
    }
    fn eval_pdf_batch(&self, ctx: &Context, wi: &[Vec3], wo: &[Vec3]) -> Result<Vec<(Vec4, f32)>, String> {
        self.0.eval_pdf_batch(ctx, wi, wo, WAVELENGTHS)
    }
    fn sample_batch(&self, ctx: &Context, wi: &[Vec3], u: &[(f32, Vec2)]) -> Result<Vec<Option<SampleRec>>, String> {
        Ok(self.0.sample_batch(ctx, wi, u, WAVELENGTHS)?.iter().map(sample_rec).collect())
    }
    fn batch_size(&self) -> usize {
        // A JIT batch is one kernel over all cores; a scalar one a loop.
        if self.0.is_jit() {
            JIT_BATCH
        } else {
            4096
        }
    }
}

/// Queries per batch in a JIT variant (see docs/harness.md for the timing).
pub const JIT_BATCH: usize = 1 << 16;

fn sample_rec(s: &crate::host::HostSample) -> Option<SampleRec> {
    let weight = Vec4::from_array(s.weight.v);
    if s.pdf == 0.0 || weight == Vec4::ZERO {
        return None;
    }
    Some(SampleRec {
        wo: sample_wo(s),
        pdf: s.pdf,
        eta: s.eta,
        weight,
        sampled_type: s.sampled_type,
        sampled_component: s.sampled_component,
    })
}

/// A lamina material queried directly (RGB, constant parameters).
pub struct MaterialSubject(pub Material);

impl Subject for MaterialSubject {
    fn describe(&self) -> String {
        format!("lamina material {}", self.0.type_name())
    }
    fn channels(&self) -> usize {
        3
    }
    fn flags(&self) -> u32 {
        self.0.flags()
    }
    fn component_flags(&self) -> Vec<u32> {
        self.0.components().to_vec()
    }
    fn eval(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<Vec4, String> {
        Ok(self.0.eval(ctx, &Query::RGB, wi, wo))
    }
    fn pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<f32, String> {
        Ok(self.0.pdf(ctx, &Query::RGB, wi, wo))
    }
    fn eval_pdf(&self, ctx: &Context, wi: Vec3, wo: Vec3) -> Result<(Vec4, f32), String> {
        Ok(self.0.eval_pdf(ctx, &Query::RGB, wi, wo))
    }
    fn sample(&self, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Result<Option<SampleRec>, String> {
        Ok(self.0.sample(ctx, &Query::RGB, wi, u1, u2).map(|s| SampleRec {
            wo: s.wo,
            pdf: s.pdf,
            eta: s.eta,
            weight: s.weight,
            sampled_type: s.sampled_type,
            sampled_component: s.sampled_component,
        }))
    }
}

/// Verdict of one check.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Status {
    Pass,
    Fail,
    /// Reported, not judged (e.g. reciprocity of a model not declared reciprocal).
    Info,
}

#[derive(Clone, Debug, Serialize)]
pub struct CheckResult {
    pub check: String,
    pub measured: String,
    pub criterion: String,
    pub status: Status,
    /// Numbers behind `measured`, for the JSON report.
    pub values: Vec<(String, f64)>,
}

impl CheckResult {
    fn new(check: impl Into<String>, measured: String, criterion: impl Into<String>, pass: bool) -> Self {
        Self {
            check: check.into(),
            measured,
            criterion: criterion.into(),
            status: if pass { Status::Pass } else { Status::Fail },
            values: Vec::new(),
        }
    }

    fn info(check: impl Into<String>, measured: String, criterion: impl Into<String>) -> Self {
        Self { status: Status::Info, ..Self::new(check, measured, criterion, true) }
    }

    fn error(check: impl Into<String>, e: String) -> Self {
        Self::new(check, format!("error: {e}"), "no exception", false)
    }

    fn with(mut self, key: &str, v: f64) -> Self {
        self.values.push((key.to_string(), v));
        self
    }
}

/// What to check and how hard.
#[derive(Clone, Debug)]
pub struct Options {
    /// Incident zenith angles in degrees (azimuth is fixed per angle).
    pub wi_deg: Vec<f32>,
    /// Samples per chi-square test.
    pub samples: usize,
    pub seed: u64,
    /// Overall significance level of the chi-square tests (Sidak-corrected).
    pub significance: f64,
    /// Treat non-reciprocity as a failure rather than a report.
    pub expect_reciprocal: bool,
    /// Show progress bars.
    pub progress: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            wi_deg: vec![0.0, 30.0, 60.0, 85.0],
            samples: 1_000_000,
            seed: 7,
            significance: 0.01,
            expect_reciprocal: false,
            progress: false,
        }
    }
}

/// Incident direction at zenith `deg`, with an azimuth that avoids the axes.
pub fn incident(deg: f32) -> Vec3 {
    let t = deg.to_radians();
    let p = 0.3f32 + 0.1 * deg.to_radians();
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()).normalize()
}

/// The chi-square histogram layout: cells of equal solid angle in
/// (cos θ, φ) over the whole sphere, plus one cell for failed samples.
#[derive(Clone, Copy, Debug)]
pub struct Grid {
    pub nz: usize,
    pub nphi: usize,
}

impl Grid {
    pub const DEFAULT: Grid = Grid { nz: 64, nphi: 128 };

    fn cells(&self) -> usize {
        self.nz * self.nphi
    }

    fn cell_of(&self, w: Vec3) -> usize {
        let z = ((w.z as f64 + 1.0) * 0.5 * self.nz as f64).floor().clamp(0.0, self.nz as f64 - 1.0) as usize;
        let mut phi = (w.y as f64).atan2(w.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let p = (phi / (2.0 * PI) * self.nphi as f64).floor().clamp(0.0, self.nphi as f64 - 1.0) as usize;
        z * self.nphi + p
    }

    /// Direction at fractional coordinates (z in [-1, 1], phi in radians).
    fn dir(z: f64, phi: f64) -> Vec3 {
        let r = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32)
    }
}

/// The outcome of one chi-square test, with the data for its images.
#[derive(Clone, Debug)]
pub struct Chi2 {
    pub label: String,
    pub grid: Grid,
    pub observed: Vec<f64>,
    pub expected: Vec<f64>,
    pub failed_observed: f64,
    pub failed_expected: f64,
    pub statistic: f64,
    pub dof: usize,
    pub p_value: f64,
    pub pdf_integral: f64,
    /// Estimated quadrature error of `pdf_integral`.
    pub pdf_quadrature_error: f64,
    /// Integrated pdf in cells where eval() is zero everywhere it was probed.
    pub pdf_mass_without_eval: f64,
    /// Integrated pdf in cells with no sample although ≥ 5 were expected.
    pub pdf_mass_unsampled: f64,
}

/// Integrate the pdf over one cell by recursive adaptive quadrature: on each
/// rectangle a 4 × 4 midpoint rule is compared with the 5 × 5 trapezoid rule
/// on its quarter points (border included); where they differ by more than the
/// tolerance, or where the pdf is zero at some points and positive at others
/// (an edge of its support: a total-internal-reflection cone, the horizon),
/// as found by the midpoints or by probes on the rectangle's corners and edges),
/// the rectangle is split in four with half the tolerance, down to 7 levels.
/// A rectangle's value is Simpson's combination (2 midpoint + trapezoid) / 3;
/// the error estimate is |value − trapezoid| summed over the rectangles that
/// reached the deepest level unresolved.
/// The tolerance is a twentieth of the cell's Poisson noise in counts. The
/// polar coordinate is s = sqrt(1 - |z|) (z = ±(1 - s²), |dz| = 2 s ds),
/// which spreads points evenly in angle near the poles. Returns (integral,
/// estimated quadrature error, whether eval was nonzero at any probe).
pub fn integrate_cell(
    s: &dyn Subject,
    ctx: &Context,
    wi: Vec3,
    grid: Grid,
    cell: usize,
    n: f64,
) -> Result<(f64, f64, bool), String> {
    Ok(integrate_cells(s, ctx, wi, grid, &[cell], n)?[0])
}

/// One rectangle of the adaptive quadrature of [`integrate_cell`].
struct Rect {
    /// Index into the cells being integrated.
    cell: usize,
    s: (f64, f64),
    phi: (f64, f64),
    /// NaN for a cell's first rectangle (its tolerance follows its value).
    tol: f64,
    depth: u32,
    /// Index of its first of four children, or 0 if it was accepted.
    children: usize,
    /// Accepted value and, at the deepest level, its error estimate.
    value: f64,
    error: f64,
}

/// [`integrate_cell`] for many cells at once: the rectangles of one level of
/// every cell's refinement are evaluated together (two batched queries per
/// level: eval_pdf at the midpoints, pdf on the lattices), and each cell's
/// sum is then taken over its tree in the order of the one-cell recursion, so
/// the result is bit for bit that of integrating cell by cell.
pub fn integrate_cells(
    s: &dyn Subject,
    ctx: &Context,
    wi: Vec3,
    grid: Grid,
    cells: &[usize],
    n: f64,
) -> Result<Vec<(f64, f64, bool)>, String> {
    const MAX_DEPTH: u32 = 7;
    const K: usize = 4;
    const W: [f64; 5] = [0.125, 0.25, 0.25, 0.25, 0.125];
    let dz = 2.0 / grid.nz as f64;
    let dphi = 2.0 * PI / grid.nphi as f64;
    // Per cell: whether it lies in the upper hemisphere (the sign of z).
    let mut upper = Vec::with_capacity(cells.len());
    let mut rects = Vec::with_capacity(cells.len());
    for (k, &cell) in cells.iter().enumerate() {
        let (iz, ip) = (cell / grid.nphi, cell % grid.nphi);
        let (z0, z1) = (-1.0 + iz as f64 * dz, -1.0 + (iz + 1) as f64 * dz);
        let up = z0 >= 0.0;
        let (s0, s1) = if up {
            ((1.0 - z1).max(0.0).sqrt(), (1.0 - z0).sqrt())
        } else {
            ((1.0 + z0).max(0.0).sqrt(), (1.0 + z1).sqrt())
        };
        let p0 = ip as f64 * dphi;
        upper.push(up);
        rects.push(Rect {
            cell: k,
            s: (s0, s1),
            phi: (p0, p0 + dphi),
            tol: f64::NAN,
            depth: 0,
            children: 0,
            value: 0.0,
            error: 0.0,
        });
    }
    let zof = |up: bool, sv: f64| if up { 1.0 - sv * sv } else { sv * sv - 1.0 };
    let mut any_eval = vec![false; cells.len()];
    let mut level: Vec<usize> = (0..rects.len()).collect();
    while !level.is_empty() {
        // Midpoints (K × K, s outer) and lattice (5 × 5, s outer) of every
        // rectangle of the level.
        let mut mid = Vec::with_capacity(level.len() * K * K);
        let mut lattice = Vec::with_capacity(level.len() * 25);
        for &r in &level {
            let Rect { s: (sa, sb), phi: (pa, pb), cell, .. } = rects[r];
            let (ds, dp) = ((sb - sa) / K as f64, (pb - pa) / K as f64);
            for a in 0..K {
                let z = zof(upper[cell], sa + (a as f64 + 0.5) * ds);
                for b in 0..K {
                    mid.push(Grid::dir(z, pa + (b as f64 + 0.5) * dp));
                }
            }
            for i in 0..5 {
                let z = zof(upper[cell], sa + (sb - sa) * i as f64 / 4.0);
                for j in 0..5 {
                    lattice.push(Grid::dir(z, pa + (pb - pa) * j as f64 / 4.0));
                }
            }
        }
        let mid = eval_pdf_all(s, ctx, wi, &mid)?;
        let lattice = pdf_all(s, ctx, wi, &lattice)?;
        let mut next = Vec::new();
        for (k, &r) in level.iter().enumerate() {
            let Rect { s: (sa, sb), phi: (pa, pb), cell, tol, depth, .. } = rects[r];
            // Midpoint rule; also whether the pdf was zero at some points and
            // positive at others (an edge of its support inside).
            let (ds, dp) = ((sb - sa) / K as f64, (pb - pa) / K as f64);
            let (mut acc, mut zeros, mut positives) = (0.0, 0, 0);
            for a in 0..K {
                let sv = sa + (a as f64 + 0.5) * ds;
                for b in 0..K {
                    let (v, p) = mid[k * K * K + a * K + b];
                    if v.max_element() > 0.0 {
                        any_eval[cell] = true;
                    }
                    if p > 0.0 {
                        positives += 1;
                    } else {
                        zeros += 1;
                    }
                    acc += p as f64 * 2.0 * sv;
                }
            }
            let (fine, edge_inside) = (acc * ds * dp, zeros > 0 && positives > 0);
            // The other estimate is the trapezoid rule on the 5 × 5 lattice of
            // quarter points (corners and border included). Its nodes interleave
            // with the midpoints, so a jump anywhere in the rectangle makes the
            // two rules disagree (by an eighth of the jump's share at least). The
            // lattice also detects an edge of the pdf's support.
            let mut trapezoid = 0.0;
            let mut probe_zero = false;
            let mut probe_positive = false;
            for (i, wi_s) in W.iter().enumerate() {
                let sv = sa + (sb - sa) * i as f64 / 4.0;
                for (j, wj) in W.iter().enumerate() {
                    let p = lattice[k * 25 + i * 5 + j];
                    probe_zero |= p <= 0.0;
                    probe_positive |= p > 0.0;
                    trapezoid += wi_s * wj * p as f64 * 2.0 * sv;
                }
            }
            trapezoid *= (sb - sa) * (pb - pa);
            let edge = edge_inside || (probe_zero && (probe_positive || fine > 0.0));
            // Accepted value: (2 midpoint + trapezoid) / 3, Simpson's combination.
            let (coarse, fine) = (trapezoid, (2.0 * fine + trapezoid) / 3.0);
            let tol = if tol.is_nan() { 0.05 * (n * fine).max(1.0).sqrt() / n } else { tol };
            let diff = (fine - coarse).abs();
            if depth >= MAX_DEPTH || (diff <= tol && !edge) {
                rects[r].value = fine;
                // Only rectangles left unresolved at the deepest level (a jump
                // still inside) carry an error; converged ones are trusted, so
                // the error does not dilute the test on smooth pdfs.
                if depth >= MAX_DEPTH {
                    rects[r].error = diff;
                }
                continue;
            }
            rects[r].children = rects.len();
            let (sm, pm) = (0.5 * (sa + sb), 0.5 * (pa + pb));
            for (x0, x1, y0, y1) in [(sa, sm, pa, pm), (sm, sb, pa, pm), (sa, sm, pm, pb), (sm, sb, pm, pb)] {
                next.push(rects.len());
                rects.push(Rect {
                    cell,
                    s: (x0, x1),
                    phi: (y0, y1),
                    tol: 0.5 * tol,
                    depth: depth + 1,
                    children: 0,
                    value: 0.0,
                    error: 0.0,
                });
            }
        }
        level = next;
    }
    // Each cell's sums in the order of a depth-first walk that pushes the
    // four children in turn and pops the last pushed first.
    Ok((0..cells.len())
        .map(|k| {
            let (mut total, mut error) = (0.0, 0.0);
            let mut stack = vec![k];
            while let Some(r) = stack.pop() {
                let rect = &rects[r];
                if rect.children == 0 {
                    total += rect.value;
                    error += rect.error;
                } else {
                    stack.extend(rect.children..rect.children + 4);
                }
            }
            (total, error, any_eval[k])
        })
        .collect())
}

/// Chi-square goodness of fit of sample() against pdf() for one incident
/// direction and context.
pub fn chi2_test(
    s: &dyn Subject,
    ctx: &Context,
    wi: Vec3,
    n: usize,
    seed: u64,
    label: &str,
    progress: bool,
) -> Result<Chi2, String> {
    let grid = Grid::DEFAULT;
    let cells = grid.cells();
    let bar = progress_bar(progress, (n + cells) as u64, label);
    // Histogram of n samples, in fixed chunks with their own seeds so the
    // result does not depend on the number of threads.
    const CHUNK: usize = 1 << 15;
    let chunks = n.div_ceil(CHUNK);
    let partial: Result<Vec<(Vec<u32>, u64)>, String> = (0..chunks)
        .into_par_iter()
        .map(|c| {
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ (c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            let mut hist = vec![0u32; cells];
            let mut failed = 0u64;
            let count = CHUNK.min(n - c * CHUNK);
            // One batch per chunk (a JIT variant's batch is one kernel).
            let u = draw(&mut rng, count);
            for r in s.sample_batch(ctx, &vec![wi; count], &u)? {
                match r {
                    Some(r) if r.sampled_type & flags::DELTA == 0 => hist[grid.cell_of(r.wo)] += 1,
                    _ => failed += 1,
                }
            }
            bar.inc(count as u64);
            Ok((hist, failed))
        })
        .collect();
    let mut observed = vec![0f64; cells];
    let mut failed_observed = 0f64;
    for (h, f) in partial? {
        for (o, v) in observed.iter_mut().zip(h) {
            *o += v as f64;
        }
        failed_observed += f as f64;
    }
    let nf = n as f64;
    let all: Vec<usize> = (0..cells).collect();
    let integrals = integrate_cells(s, ctx, wi, grid, &all, nf);
    bar.inc(cells as u64);
    bar.finish_and_clear();
    let integrals = integrals?;
    let expected: Vec<f64> = integrals.iter().map(|(i, _, _)| i * nf).collect();
    let quadrature: Vec<f64> = integrals.iter().map(|(_, q, _)| q * nf).collect();
    let pdf_integral: f64 = integrals.iter().map(|(i, _, _)| i).sum();
    let pdf_quadrature_error: f64 = integrals.iter().map(|(_, q, _)| q).sum();
    let pdf_mass_without_eval =
        0.0 + integrals.iter().filter(|(i, _, e)| !e && *i > 0.0).map(|(i, _, _)| i).sum::<f64>();
    let pdf_mass_unsampled = 0.0
        + integrals
            .iter()
            .zip(&observed)
            .filter(|((i, _, _), &o)| i * nf >= 5.0 && o == 0.0)
            .map(|((i, _, _), _)| i)
            .sum::<f64>();
    let failed_expected = (1.0 - pdf_integral).max(0.0) * nf;
    let (statistic, dof) = chi2_statistic_with_quadrature(
        &observed,
        &expected,
        &quadrature,
        failed_observed,
        failed_expected,
        pdf_quadrature_error * nf,
    );
    let p_value = if dof == 0 { 1.0 } else { chi2_survival(statistic, dof) };
    Ok(Chi2 {
        label: label.to_string(),
        grid,
        observed,
        expected,
        failed_observed,
        failed_expected,
        statistic,
        dof,
        p_value,
        pdf_integral,
        pdf_quadrature_error,
        pdf_mass_without_eval,
        pdf_mass_unsampled,
    })
}

/// Pearson's statistic with cells of expected count < 5 pooled into one.
pub fn chi2_statistic(observed: &[f64], expected: &[f64], failed_obs: f64, failed_exp: f64) -> (f64, usize) {
    chi2_statistic_with_quadrature(observed, expected, &vec![0.0; observed.len()], failed_obs, failed_exp, 0.0)
}

/// Pearson's statistic where each cell's variance is its expected count plus
/// the square of its quadrature error (in counts), so that a pdf integrated
/// imperfectly across a discontinuity is not mistaken for a sampling error.
/// The failed-sample cell carries the summed quadrature error of all cells.
pub fn chi2_statistic_with_quadrature(
    observed: &[f64],
    expected: &[f64],
    quadrature: &[f64],
    failed_obs: f64,
    failed_exp: f64,
    failed_quadrature: f64,
) -> (f64, usize) {
    let mut stat = 0.0;
    let mut kept = 0usize;
    let (mut pool_o, mut pool_e, mut pool_q) = (0.0, 0.0, 0.0);
    let cells = observed.iter().zip(expected).zip(quadrature).map(|((&o, &e), &q)| (o, e, q)).chain(std::iter::once((
        failed_obs,
        failed_exp,
        failed_quadrature,
    )));
    for (o, e, q) in cells {
        if e < 5.0 {
            pool_o += o;
            pool_e += e;
            pool_q += q;
        } else {
            stat += (o - e) * (o - e) / (e + q * q);
            kept += 1;
        }
    }
    if pool_e >= 5.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / (pool_e + pool_q * pool_q);
        kept += 1;
    } else if pool_o > 0.0 {
        // Samples where (almost) no density was expected: a pooled cell with
        // tiny expectation dominates the statistic, as it should.
        let e = pool_e.max(1e-3);
        stat += (pool_o - e) * (pool_o - e) / (e + pool_q * pool_q);
        kept += 1;
    }
    (stat, kept.saturating_sub(1))
}

/// P(X ≥ x) for a chi-square variable with `dof` degrees of freedom.
pub fn chi2_survival(x: f64, dof: usize) -> f64 {
    use statrs::distribution::{ChiSquared, ContinuousCDF};
    ChiSquared::new(dof as f64).map(|d| d.sf(x)).unwrap_or(0.0)
}

fn progress_bar(show: bool, len: u64, label: &str) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg:>28} [{bar:40}] {percent:>3}%").unwrap().progress_chars("=> "),
    );
    bar.set_message(label.to_string());
    bar
}

/// Everything `check` found, in table order.
pub struct Report {
    pub subject: String,
    pub results: Vec<CheckResult>,
    /// Chi-square tests that failed, with their data (for images).
    pub failed_chi2: Vec<Chi2>,
    /// Directional albedo (θi in degrees, albedo per channel, standard error).
    pub albedo_curve: Vec<(f32, Vec<f64>, f64)>,
}

impl Report {
    pub fn passed(&self) -> bool {
        self.results.iter().all(|r| r.status != Status::Fail)
    }

    pub fn table(&self) -> String {
        let mut s = format!("{}\n", self.subject.lines().next().unwrap_or(""));
        s += &format!("{:<40} {:<44} {:<38} {}\n", "check", "measured", "criterion", "result");
        for r in &self.results {
            let status = match r.status {
                Status::Pass => "PASS",
                Status::Fail => "FAIL",
                Status::Info => "INFO",
            };
            s += &format!("{:<40} {:<44} {:<38} {}\n", r.check, r.measured, r.criterion, status);
        }
        s
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "subject": self.subject,
            "passed": self.passed(),
            "checks": self.results.iter().map(|r| serde_json::json!({
                "check": r.check,
                "measured": r.measured,
                "criterion": r.criterion,
                "status": format!("{:?}", r.status).to_lowercase(),
                "values": r.values.iter().map(|(k, v)| (k.clone(), serde_json::json!(v))).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
            "albedo_curve": self.albedo_curve.iter().map(|(t, a, se)| serde_json::json!({
                "theta_i_deg": t, "albedo": a, "standard_error": se
            })).collect::<Vec<_>>(),
        })
    }
}

/// Run every check on `s`.
pub fn check(s: &dyn Subject, opts: &Options) -> Report {
    let mut results = Vec::new();
    let mut failed_chi2 = Vec::new();
    let components = s.component_flags();
    let smooth = |f: u32| {
        f & (flags::DIFFUSE_REFLECTION
            | flags::DIFFUSE_TRANSMISSION
            | flags::GLOSSY_REFLECTION
            | flags::GLOSSY_TRANSMISSION)
            != 0
    };

    // Chi-square: whole BSDF and each component (if more than one), for each
    // incident direction; Sidak correction over all of them.
    let mut contexts: Vec<(String, Context)> = vec![("all".into(), Context::default())];
    if components.len() > 1 {
        for (i, &f) in components.iter().enumerate() {
            if smooth(f) {
                contexts.push((format!("component {i}"), Context::component(i as u32)));
            }
        }
    }
    let has_smooth = smooth(s.flags());
    let tests = contexts.len() * opts.wi_deg.len();
    let alpha_each = 1.0 - (1.0 - opts.significance).powf(1.0 / tests as f64);
    if has_smooth {
        for (name, ctx) in &contexts {
            for (k, &deg) in opts.wi_deg.iter().enumerate() {
                let label = format!("chi2 {name}, wi {deg} deg");
                let seed = opts.seed.wrapping_add(1000 * k as u64 + name.len() as u64);
                match chi2_test(s, ctx, incident(deg), opts.samples, seed, &label, opts.progress) {
                    Ok(c) => {
                        let pass = c.p_value >= alpha_each;
                        results.push(
                            CheckResult::new(
                                label.clone(),
                                format!("p = {:.3e} (X2 {:.0}, dof {})", c.p_value, c.statistic, c.dof),
                                format!("p >= {alpha_each:.2e} (Sidak, 0.01/{tests})"),
                                pass,
                            )
                            .with("p_value", c.p_value)
                            .with("statistic", c.statistic)
                            .with("dof", c.dof as f64),
                        );
                        if name == "all" {
                            // A pdf may integrate to less than 1 (samples that
                            // fail), never to more, and its integral must equal
                            // the fraction of samples that succeed: within 4
                            // binomial standard errors plus 1e-3 for the
                            // quadrature of the adaptive midpoint rule.
                            let n = opts.samples as f64;
                            let success = 1.0 - c.failed_observed / n;
                            let tol =
                                4.0 * (success * (1.0 - success) / n).sqrt() + 1e-3 + 4.0 * c.pdf_quadrature_error;
                            let pass_int = c.pdf_integral <= 1.0 + 1e-3 && (c.pdf_integral - success).abs() <= tol;
                            results.push(
                                CheckResult::new(
                                    format!("pdf integral, wi {deg} deg"),
                                    format!("{:.5} (sampled fraction {success:.5})", c.pdf_integral),
                                    format!("<= 1, = sampled fraction ±{tol:.1e}"),
                                    pass_int,
                                )
                                .with("pdf_integral", c.pdf_integral)
                                .with("sampled_fraction", success),
                            );
                            results.push(
                                CheckResult::new(
                                    format!("pdf mass without eval/sample, wi {deg}"),
                                    format!("{:.2e} / {:.2e}", c.pdf_mass_without_eval, c.pdf_mass_unsampled),
                                    "both <= 1e-3",
                                    c.pdf_mass_without_eval <= 1e-3 && c.pdf_mass_unsampled <= 1e-3,
                                )
                                .with("pdf_mass_without_eval", c.pdf_mass_without_eval)
                                .with("pdf_mass_unsampled", c.pdf_mass_unsampled),
                            );
                        }
                        if !pass {
                            failed_chi2.push(c);
                        }
                    }
                    Err(e) => results.push(CheckResult::error(label, e)),
                }
            }
        }
    } else {
        results.push(CheckResult {
            check: "chi2".into(),
            measured: "no smooth lobe (delta only)".into(),
            criterion: "not applicable".into(),
            status: Status::Info,
            values: vec![],
        });
    }

    // Parameter warnings of lamina plugins (e.g. a reflectance above 1)
    // travel in their description; the energy check below measures their effect.
    let description = s.describe();
    if let Some(w) = description.rfind("warnings = \"").map(|i| &description[i + 12..]) {
        results.push(CheckResult::info(
            "parameters: warnings",
            w[..w.find('"').unwrap_or(w.len())].to_string(),
            "valid but physically implausible parameters",
        ));
    }
    results.push(consistency(s, opts));
    let (energy, curve) = energy(s, opts);
    results.push(energy);
    results.push(reciprocity(s, opts));
    results.push(hygiene(s));
    results.push(flag_check(s, opts));
    Report { subject: s.describe(), results, failed_chi2, albedo_curve: curve }
}

fn rel_err(a: f32, b: f32) -> f64 {
    let (a, b) = (a as f64, b as f64);
    (a - b).abs() / b.abs().max(1e-4)
}

/// sample weight == eval/pdf at the sampled direction; bs.pdf == pdf(bs.wo);
/// eval_pdf == (eval, pdf).
pub fn consistency(s: &dyn Subject, opts: &Options) -> CheckResult {
    let name = "sample/eval/pdf consistency";
    let ctx = Context::default();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed ^ 0xC0FFEE);
    let (mut w_err, mut p_err, mut ep_err) = (0f64, 0f64, 0f64);
    let (mut checked, mut delta, mut delta_seen) = (0, 0, 0);
    let delta_only = s.flags() & flags::ALL_LOBES & !flags::DELTA == 0;
    let n = s.channels();
    for &deg in &opts.wi_deg {
        let wi = incident(deg);
        let samples = match sample_all(s, &ctx, wi, &mut rng, 5000) {
            Ok(v) => v.into_iter().flatten().collect::<Vec<_>>(),
            Err(e) => return CheckResult::error(name, e),
        };
        // A delta lobe has no density: eval and pdf must not see it (other
        // lobes may have a value in its direction). The other samples are
        // compared with eval, pdf and eval_pdf at their direction.
        let is_delta = |r: &SampleRec| r.sampled_type & flags::DELTA != 0;
        delta += samples.iter().filter(|r| is_delta(r)).count();
        let probed: Vec<&SampleRec> = samples.iter().filter(|r| delta_only || !is_delta(r)).collect();
        let wo: Vec<Vec3> = probed.iter().map(|r| r.wo).collect();
        let (e, p) =
            match (batched(s, wo.len(), |r| s.eval_batch(&ctx, &vec![wi; r.len()], &wo[r])), pdf_all(s, &ctx, wi, &wo))
            {
                (Ok(e), Ok(p)) => (e, p),
                (Err(x), _) | (_, Err(x)) => return CheckResult::error(name, x),
            };
        if delta_only {
            delta_seen += probed
                .iter()
                .zip(e.iter().zip(&p))
                .filter(|(r, (e, &p))| is_delta(r) && (e.max_element() > 0.0 || p > 0.0))
                .count();
            continue;
        }
        let ep = match eval_pdf_all(s, &ctx, wi, &wo) {
            Ok(v) => v,
            Err(x) => return CheckResult::error(name, x),
        };
        for (((r, e), &p), &(e2, p2)) in probed.iter().zip(&e).zip(&p).zip(&ep) {
            checked += 1;
            p_err = p_err.max(rel_err(r.pdf, p));
            ep_err = ep_err.max(rel_err(p2, p));
            for c in 0..n {
                if p > 0.0 {
                    w_err = w_err.max(rel_err(r.weight[c], e[c] / p));
                } else {
                    w_err = w_err.max(r.weight[c].abs() as f64 * 1e4);
                }
                ep_err = ep_err.max(rel_err(e2[c], e[c]));
            }
        }
    }
    if delta_only {
        return CheckResult::new(
            name,
            format!("delta lobes only: {delta} samples, {delta_seen} seen by eval or pdf"),
            "eval = pdf = 0 at delta samples",
            delta_seen == 0,
        );
    }
    // f32 evaluation: 1e-3 relative leaves room for the rounding of a
    // weight computed in a simplified form (e.g. G1 instead of F D G / pdf).
    CheckResult::new(
        name,
        format!("weight {w_err:.1e}, pdf {p_err:.1e}, eval_pdf {ep_err:.1e} ({checked} samples, {delta} delta)"),
        "each <= 1e-3 relative",
        w_err <= 1e-3 && p_err <= 1e-3 && ep_err <= 1e-3 && checked > 0 && delta_seen == 0,
    )
    .with("weight_rel_err", w_err)
    .with("pdf_rel_err", p_err)
    .with("eval_pdf_rel_err", ep_err)
}

/// Directional albedo by importance sampling, per incident angle.
pub fn energy(s: &dyn Subject, opts: &Options) -> (CheckResult, Vec<(f32, Vec<f64>, f64)>) {
    let name = "energy: max directional albedo";
    let ctx = Context::default();
    let n = 100_000usize;
    let channels = s.channels();
    let mut curve = Vec::new();
    let mut worst = (0f64, 0f64, 0f32);
    for deg in [0.0f32, 15.0, 30.0, 45.0, 60.0, 70.0, 80.0, 85.0, 89.0] {
        let wi = incident(deg);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed ^ deg.to_bits() as u64);
        let mut sum = vec![0f64; channels];
        let mut sum2 = vec![0f64; channels];
        let samples = match sample_all(s, &ctx, wi, &mut rng, n) {
            Ok(v) => v,
            Err(e) => return (CheckResult::error(name, e), curve),
        };
        // Summed in sample order, as the single-query loop did.
        for r in samples.into_iter().flatten() {
            for c in 0..channels {
                let w = r.weight[c] as f64;
                sum[c] += w;
                sum2[c] += w * w;
            }
        }
        let mean: Vec<f64> = sum.iter().map(|v| v / n as f64).collect();
        let (cmax, amax) = mean.iter().enumerate().fold((0, f64::MIN), |a, (i, &v)| if v > a.1 { (i, v) } else { a });
        let var = (sum2[cmax] / n as f64 - amax * amax).max(0.0);
        let se = (var / n as f64).sqrt();
        if amax > worst.0 {
            worst = (amax, se, deg);
        }
        curve.push((deg, mean, se));
    }
    let (a, se, deg) = worst;
    // Pass when the albedo is consistent with <= 1: within 4 standard errors
    // of the importance-sampled estimate.
    (
        CheckResult::new(
            name,
            format!("{a:.4} ± {se:.4} at {deg} deg"),
            "<= 1 within 4 std. errors",
            a - 4.0 * se <= 1.0,
        )
        .with("max_albedo", a)
        .with("standard_error", se),
        curve,
    )
}

/// max relative |f(wi, wo) - f(wo, wi)| over a grid of upper-hemisphere pairs.
pub fn reciprocity(s: &dyn Subject, opts: &Options) -> CheckResult {
    let name = "reciprocity: max rel |f(wi,wo)-f(wo,wi)|";
    let ctx = Context::default();
    let mut worst = 0f64;
    let dirs: Vec<Vec3> = [5.0f32, 20.0, 35.0, 50.0, 65.0, 80.0]
        .iter()
        .flat_map(|&t| [10.0f32, 100.0, 190.0, 280.0].map(move |p| (t, p)))
        .map(|(t, p)| {
            let (t, p) = (t.to_radians(), p.to_radians());
            Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos())
        })
        .collect();
    let n = s.channels();
    // Every pair (a, b) of the grid, and each reversed, in two batches.
    let a: Vec<Vec3> = dirs.iter().flat_map(|&a| dirs.iter().map(move |_| a)).collect();
    let b: Vec<Vec3> = dirs.iter().flat_map(|_| dirs.iter().copied()).collect();
    let (fab, fba) = match (s.eval_batch(&ctx, &a, &b), s.eval_batch(&ctx, &b, &a)) {
        (Ok(x), Ok(y)) => (x, y),
        (Err(e), _) | (_, Err(e)) => return CheckResult::error(name, e),
    };
    for (((a, b), x), y) in a.iter().zip(&b).zip(&fab).zip(&fba) {
        let (fa, fb) = (*x / b.z, *y / a.z);
        for c in 0..n {
            let scale = (fa[c].abs().max(fb[c].abs()) as f64).max(1e-3);
            worst = worst.max((fa[c] - fb[c]).abs() as f64 / scale);
        }
    }
    let pass = worst <= 1e-3;
    let mut r = CheckResult::new(name, format!("{worst:.2e}"), "<= 1e-3 (judged only with --expect-reciprocal)", pass)
        .with("max_rel_diff", worst);
    if !opts.expect_reciprocal && !pass {
        r.status = Status::Info;
    }
    r
}

/// No NaN, Inf or negative value over a dense grid that includes the normal,
/// grazing and backfacing directions, wi = mirror(wo), wi = wo and wi = -wo.
pub fn hygiene(s: &dyn Subject) -> CheckResult {
    let name = "hygiene: NaN / Inf / negative";
    let ctx = Context::default();
    let mut dirs = vec![Vec3::Z, -Vec3::Z, Vec3::X, Vec3::new(0.0, 1.0, 1e-7).normalize()];
    for cos in [1.0f32, 0.999_999, 0.9, 0.5, 0.1, 1e-3, 1e-5, 1e-7, 0.0, -1e-7, -0.3, -0.9] {
        for phi in [0.0f32, 0.7, 2.1, 3.9, 5.5] {
            let s = (1.0 - cos * cos).max(0.0).sqrt();
            dirs.push(Vec3::new(s * phi.cos(), s * phi.sin(), cos));
        }
    }
    let (mut nan, mut inf, mut neg, mut total) = (0u64, 0u64, 0u64, 0u64);
    let mut tally = |v: f32| {
        total += 1;
        if v.is_nan() {
            nan += 1
        } else if v.is_infinite() {
            inf += 1
        } else if v < 0.0 {
            neg += 1
        }
    };
    let us = [0.0f32, 1e-7, 0.25, 0.5, 0.75, 0.999_999_9];
    // Every (wi, wo) pair and every (wi, u) sample, each kind in one batch.
    let (mut pi, mut po, mut si, mut su) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &wi in &dirs {
        let mut wos = dirs.clone();
        wos.push(lamina_core::frame::reflect_z(wi));
        wos.push(-wi);
        for wo in wos {
            pi.push(wi);
            po.push(wo);
        }
        for &a in &us {
            for &b in &us {
                si.push(wi);
                su.push((a, Vec2::new(b, a)));
            }
        }
    }
    let all = (|| -> Result<_, String> {
        Ok((
            s.eval_pdf_batch(&ctx, &pi, &po)?,
            s.eval_batch(&ctx, &pi, &po)?,
            s.pdf_batch(&ctx, &pi, &po)?,
            s.sample_batch(&ctx, &si, &su)?,
        ))
    })();
    let (ep, e, p, samples) = match all {
        Ok(v) => v,
        Err(x) => return CheckResult::error(name, x),
    };
    for (((v, p), v2), p2) in ep.iter().map(|x| x.0).zip(ep.iter().map(|x| x.1)).zip(&e).zip(&p) {
        v.to_array().into_iter().for_each(&mut tally);
        tally(p);
        v2.to_array().into_iter().for_each(&mut tally);
        tally(*p2);
    }
    for r in samples.into_iter().flatten() {
        r.weight.to_array().into_iter().for_each(&mut tally);
        tally(r.pdf);
        r.wo.to_array().into_iter().for_each(|x| tally(if x.is_finite() { x.abs() } else { x }));
    }
    CheckResult::new(name, format!("{nan} NaN, {inf} Inf, {neg} negative of {total}"), "all 0", nan + inf + neg == 0)
        .with("nan", nan as f64)
        .with("inf", inf as f64)
        .with("negative", neg as f64)
}

/// The lobes sample() reports match the declared components and flags, and
/// selecting a component restricts sampling to it.
pub fn flag_check(s: &dyn Subject, opts: &Options) -> CheckResult {
    let name = "flags: sampled lobes match declared";
    let comps = s.component_flags();
    let all = s.flags();
    let mut bad = Vec::new();
    let union = comps.iter().fold(0, |a, f| a | f);
    if union & flags::ALL_LOBES != all & flags::ALL_LOBES {
        bad.push(format!("flags {all:#x} differ from the union of components {union:#x}"));
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(opts.seed ^ 0xF1A6);
    let mut contexts = vec![(None, Context::default())];
    for i in 0..comps.len() {
        contexts.push((Some(i as u32), Context::component(i as u32)));
    }
    const N: usize = 2000;
    for (sel, ctx) in contexts {
        for &deg in &opts.wi_deg {
            // The batch draws all N samples' random numbers; where the
            // one-by-one loop stopped early (more than 5 mismatches), the
            // generator is put back to where that loop left it.
            let start = rng.clone();
            let samples = match sample_all(s, &ctx, incident(deg), &mut rng, N) {
                Ok(v) => v,
                Err(e) => return CheckResult::error(name, e),
            };
            for (k, r) in samples.into_iter().enumerate() {
                if let Some(r) = r {
                    let c = r.sampled_component as usize;
                    if c >= comps.len() {
                        bad.push(format!("sampled component {c} of {}", comps.len()));
                    } else if r.sampled_type.count_ones() != 1 || comps[c] & r.sampled_type == 0 {
                        bad.push(format!(
                            "sampled type {:#x} not a lobe of component {c} ({:#x})",
                            r.sampled_type, comps[c]
                        ));
                    }
                    if let Some(i) = sel {
                        if r.sampled_component != i {
                            bad.push(format!("component {i} selected, {} sampled", r.sampled_component));
                        }
                    }
                    if r.sampled_type & (flags::DIFFUSE_REFLECTION | flags::GLOSSY_REFLECTION | flags::DELTA_REFLECTION)
                        != 0
                        && r.wo.z < 0.0
                    {
                        bad.push("a reflection lobe sampled below the surface".into());
                    }
                }
                if bad.len() > 5 {
                    rng = start;
                    draw(&mut rng, k + 1);
                    break;
                }
            }
        }
    }
    bad.dedup();
    CheckResult::new(
        name,
        if bad.is_empty() { format!("{} component(s), flags {all:#x}", comps.len()) } else { bad[0].clone() },
        "no mismatch",
        bad.is_empty(),
    )
    .with("mismatches", bad.len() as f64)
}

/// Write the histogram, the integrated pdf and their difference of a failed
/// chi-square test as PNGs (φ horizontally, cos θ vertically, +1 on top).
pub fn write_chi2_images(c: &Chi2, dir: &std::path::Path, stem: &str) -> Result<Vec<std::path::PathBuf>, String> {
    let (w, h) = (c.grid.nphi, c.grid.nz);
    let max = c.expected.iter().chain(&c.observed).fold(0f64, |a, &b| a.max(b)).max(1.0);
    let gray = |v: &[f64]| -> Vec<u8> {
        let mut out = vec![0u8; w * h * 3];
        for iz in 0..h {
            for ip in 0..w {
                let x = (v[iz * w + ip] / max).clamp(0.0, 1.0).sqrt();
                let o = 3 * ((h - 1 - iz) * w + ip);
                out[o..o + 3].fill((255.0 * x) as u8);
            }
        }
        out
    };
    let mut diff = vec![0u8; w * h * 3];
    for iz in 0..h {
        for ip in 0..w {
            let i = iz * w + ip;
            let z = (c.observed[i] - c.expected[i]) / c.expected[i].max(1.0).sqrt();
            let m = (z.abs() / 5.0).clamp(0.0, 1.0);
            let o = 3 * ((h - 1 - iz) * w + ip);
            diff[o..o + 3].copy_from_slice(&if z > 0.0 {
                [(255.0 * m) as u8, 0, 0]
            } else {
                [0, 0, (255.0 * m) as u8]
            });
        }
    }
    // Nearest-neighbour upscaling by 4 so that single cells are visible.
    const S: usize = 4;
    let upscale = |data: &[u8]| -> Vec<u8> {
        let mut out = vec![0u8; w * h * 3 * S * S];
        for y in 0..h * S {
            for x in 0..w * S {
                let (i, o) = (3 * ((y / S) * w + x / S), 3 * (y * w * S + x));
                out[o..o + 3].copy_from_slice(&data[i..i + 3]);
            }
        }
        out
    };
    let mut paths = Vec::new();
    for (name, data) in [("histogram", gray(&c.observed)), ("pdf", gray(&c.expected)), ("difference", diff)] {
        let p = dir.join(format!("{stem}_{name}.png"));
        crate::render::write_rgb_png(&p, w * S, h * S, &upscale(&data))?;
        paths.push(p);
    }
    Ok(paths)
}

/// A bundled check scene with the BSDF between its `<!-- bsdf:begin -->` and
/// `<!-- bsdf:end -->` markers replaced by `fragment`, written to `dir`.
fn scene_with_bsdf(template: &str, fragment: &str, dir: &std::path::Path) -> Result<std::path::PathBuf, String> {
    let text = std::fs::read_to_string(crate::render::scene(template)).map_err(|e| format!("{template}: {e}"))?;
    let (b, e) = ("<!-- bsdf:begin -->", "<!-- bsdf:end -->");
    let (i, j) = (text.find(b).ok_or("no bsdf:begin marker")?, text.find(e).ok_or("no bsdf:end marker")?);
    // Drop an XML declaration or version attribute the fragment may carry.
    let frag = fragment.trim().trim_start_matches(|c| c != '<');
    let frag = if frag.starts_with("<?xml") { &frag[frag.find("?>").map_or(0, |k| k + 2)..] } else { frag };
    let out = format!("{}{b}\n{}\n{}", &text[..i], frag.trim(), &text[j..]);
    std::fs::create_dir_all(dir).map_err(|e| e.to_string())?;
    let path = dir.join(template);
    std::fs::write(&path, out).map_err(|e| e.to_string())?;
    Ok(path)
}

/// Per-block means and standard errors of the average of several renders
/// with different seeds, over `block` × `block` pixels, per channel; `mask`
/// selects the pixels that count. The standard error comes from the spread of
/// the block means across renders (k - 1 degrees of freedom), which stays
/// right when neighbouring pixels' errors are correlated.
fn block_stats(
    renders: &[crate::render::Image],
    block: usize,
    mask: &dyn Fn(usize, usize) -> bool,
) -> Vec<(f64, f64, usize)> {
    let (w, h) = (renders[0].width, renders[0].height);
    let k = renders.len() as f64;
    let mut out = Vec::new();
    for by in (0..h).step_by(block) {
        for bx in (0..w).step_by(block) {
            for c in 0..3 {
                let pixels: Vec<usize> = (by..(by + block).min(h))
                    .flat_map(|y| (bx..(bx + block).min(w)).map(move |x| (x, y)))
                    .filter(|&(x, y)| mask(x, y))
                    .map(|(x, y)| 3 * (y * w + x) + c)
                    .collect();
                if pixels.is_empty() {
                    continue;
                }
                let means: Vec<f64> = renders
                    .iter()
                    .map(|r| pixels.iter().map(|&i| r.data[i] as f64).sum::<f64>() / pixels.len() as f64)
                    .collect();
                let mean = means.iter().sum::<f64>() / k;
                let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (k * (k - 1.0));
                out.push((mean, var.sqrt(), pixels.len()));
            }
        }
    }
    out
}

/// Renderer-level checks of a Mitsuba BSDF given as an XML fragment:
/// - the `direct` integrator with emitter sampling only and with BSDF
///   sampling only converge to the same image: per 8 × 8-pixel block and
///   channel, |difference| ≤ 6 standard errors, estimated from the spread
///   of 16 renders of 32 spp each (t-distributed with ~30 dof: a false alarm
///   over 192 block-channels is ~0.5 %);
/// - white furnace: on the sphere, every 4 × 4 block's mean ≤ 1 + 4 standard
///   errors.
///
/// BSDFs with a delta lobe get the furnace only: emitter sampling cannot
/// reach a delta lobe, so the two estimators of the direct integrator
/// converge to different images (the comparison is reported, not judged).
pub fn render_checks(fragment: &str, variant: &str, has_delta: bool, dir: &std::path::Path) -> Vec<CheckResult> {
    use crate::render::render;
    /// Independent renders per estimator.
    const SEEDS: u32 = 16;
    let mut results = Vec::new();
    let r = |scene: &std::path::Path, d: &[(&str, &str)], seed: u32, name: &str| {
        let mut defs: Vec<(&str, String)> = d.iter().map(|&(k, v)| (k, v.to_string())).collect();
        defs.push(("seed", crate::render::independent_seed(seed)));
        render(scene, variant, &defs, &dir.join(name))
    };
    if has_delta {
        results.push(CheckResult::info(
            "render: emitter vs BSDF sampling",
            "not run: the BSDF has a delta lobe".into(),
            "emitter sampling cannot reach delta lobes",
        ));
    } else {
        let name = "render: emitter vs BSDF sampling";
        let res = (|| -> Result<CheckResult, String> {
            let scene = scene_with_bsdf("check_direct.xml", fragment, dir)?;
            let (mut e, mut b) = (Vec::new(), Vec::new());
            for k in 0..SEEDS {
                e.push(r(&scene, &[("es", "1"), ("bs", "0"), ("spp", "32")], k, &format!("direct_e{k}.exr"))?);
                b.push(r(&scene, &[("es", "0"), ("bs", "1"), ("spp", "32")], 100 + k, &format!("direct_b{k}.exr"))?);
            }
            let all = |_: usize, _: usize| true;
            let (se, sb) = (block_stats(&e, 8, &all), block_stats(&b, 8, &all));
            let mut worst = 0f64;
            for (a, b) in se.iter().zip(&sb) {
                let s = (a.1 * a.1 + b.1 * b.1).sqrt();
                if s > 0.0 {
                    worst = worst.max((a.0 - b.0).abs() / s);
                } else if (a.0 - b.0).abs() > 1e-6 {
                    worst = f64::INFINITY;
                }
            }
            let me = e.iter().map(|i| i.mean()).sum::<f64>() / SEEDS as f64;
            let mb = b.iter().map(|i| i.mean()).sum::<f64>() / SEEDS as f64;
            Ok(CheckResult::new(
                name,
                format!("max block z {worst:.2} (means {me:.4} / {mb:.4})"),
                "<= 6 std. errors per block",
                worst <= 6.0,
            )
            .with("max_block_z", worst))
        })();
        results.push(res.unwrap_or_else(|e| CheckResult::error(name, e)));
    }
    let name = "render: white furnace";
    let res = (|| -> Result<CheckResult, String> {
        let scene = scene_with_bsdf("check_furnace.xml", fragment, dir)?;
        let f: Vec<_> = (0..4).map(|k| r(&scene, &[], k, &format!("furnace_{k}.exr"))).collect::<Result<_, _>>()?;
        let (w, h) = (f[0].width as f64, f[0].height as f64);
        // The orthographic view spans [-1.05, 1.05]^2; pixels well inside
        // the unit disk see only the sphere.
        let on_sphere = |x: usize, y: usize| {
            let (u, v) = ((x as f64 + 0.5) / w * 2.1 - 1.05, (y as f64 + 0.5) / h * 2.1 - 1.05);
            u * u + v * v < 0.9 * 0.9
        };
        let stats = block_stats(&f, 4, &on_sphere);
        let (mut worst, mut worst_z) = (0f64, f64::MIN);
        for &(m, se, _) in &stats {
            worst = worst.max(m);
            worst_z = worst_z.max((m - 1.0) / se.max(1e-9));
        }
        Ok(CheckResult::new(
            name,
            format!("max block mean {worst:.4} (z {worst_z:.2} above 1)"),
            "<= 1 + 4 std. errors",
            worst_z <= 4.0,
        )
        .with("max_block_mean", worst))
    })();
    results.push(res.unwrap_or_else(|e| CheckResult::error(name, e)));
    results
}
