//! Rendering bundled scenes with Mitsuba's command-line renderer, reading the
//! EXR it writes, comparing images and writing PNGs.

use crate::host;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A linear RGB image.
#[derive(Clone, Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// Row-major RGB triples.
    pub data: Vec<f32>,
}

/// The user-facing `mitsuba` command of the SDK environment the build used.
pub fn mitsuba_command() -> PathBuf {
    let python = host::mitsuba_python();
    let launcher = python.parent().map(|d| d.join("mitsuba"));
    match launcher {
        Some(l) if l.exists() => l,
        _ => host::mitsuba_dir().join("mitsuba"),
    }
}

/// The value for a scene's sampler `seed` property that makes render `k`
/// statistically independent of render `k'`. Mitsuba seeds pixel i of a
/// render with `base seed + block offset + i`, so the sampler's `seed`
/// property only shifts the streams by that many pixels: seeds 0 and 1 give
/// neighbouring pixels the same random numbers. Spacing seeds by 2^24 (more
/// than any film here has pixels) keeps every stream distinct.
pub fn independent_seed(k: u32) -> String {
    (u64::from(k) << 24).to_string()
}

/// Path of a bundled scene.
pub fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes").join(name)
}

/// Render `scene` in `variant` with `-D key=value` parameters, writing `out`
/// (EXR), through `mitsuba -a <plugin folder>`. Returns the image.
pub fn render(scene: &Path, variant: &str, defines: &[(&str, String)], out: &Path) -> Result<Image, String> {
    run_mitsuba(scene, variant, defines, out).map(|(image, _, _)| image)
}

/// What a render took.
#[derive(Clone, Copy, Debug)]
pub struct RenderTime {
    /// The render job alone, as Mitsuba reports it ("Rendering finished.
    /// (took ...)"): without start-up, scene loading and writing the image.
    pub render: std::time::Duration,
    /// The whole `mitsuba` process.
    pub wall: std::time::Duration,
    /// CPU time (user + system, all threads) of the whole process, where the
    /// platform reports it (Linux: /proc/self/stat of the parent); less
    /// disturbed than wall time by other processes on a shared machine.
    pub cpu: Option<std::time::Duration>,
}

/// [`render`], also returning what the render took.
pub fn render_timed(
    scene: &Path,
    variant: &str,
    defines: &[(&str, String)],
    out: &Path,
) -> Result<(Image, RenderTime), String> {
    let before = children_cpu_time();
    let (image, log, wall) = run_mitsuba(scene, variant, defines, out)?;
    let cpu = children_cpu_time().zip(before).map(|(a, b)| a.saturating_sub(b));
    let render = reported_render_time(&log)
        .ok_or_else(|| format!("mitsuba's log for {} reports no render time:\n{log}", scene.display()))?;
    Ok((image, RenderTime { render, wall, cpu }))
}

/// CPU time of this process's waited-for children (cutime + cstime of
/// /proc/self/stat, in Linux's fixed USER_HZ of 100 per second). Only
/// meaningful between two calls with no other child running meanwhile.
fn children_cpu_time() -> Option<std::time::Duration> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the parenthesised command name; cutime and cstime are
    // fields 16 and 17 of the whole line, 14th and 15th after the name.
    let rest = &stat[stat.rfind(')')? + 1..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: u64 = fields.get(13)?.parse::<u64>().ok()? + fields.get(14)?.parse::<u64>().ok()?;
    Some(std::time::Duration::from_millis(ticks * 10))
}

/// Suffix of a variant name that renders it in Dr.Jit's evaluated
/// (wavefront) mode: `mitsuba -W -W` turns off symbolic loops and calls.
/// Without it a JIT variant renders in Mitsuba's default symbolic mode.
pub const EVALUATED: &str = "/evaluated";

/// Run the renderer: the image, its log (stdout) and the process's wall time.
fn run_mitsuba(
    scene: &Path,
    variant: &str,
    defines: &[(&str, String)],
    out: &Path,
) -> Result<(Image, String, std::time::Duration), String> {
    let plugins = host::plugin_dir().ok_or("lamina plugin folder not found (build first)")?;
    if let Some(d) = out.parent() {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let mut cmd = Command::new(mitsuba_command());
    let (variant, evaluated) = match variant.strip_suffix(EVALUATED) {
        Some(v) => (v, true),
        None => (variant, false),
    };
    cmd.arg("-m").arg(variant).arg("-a").arg(&plugins).arg("-o").arg(out);
    if evaluated {
        cmd.arg("-W").arg("-W");
    }
    if variant.starts_with("llvm_") {
        cmd.env("DRJIT_LIBLLVM_PATH", host::libllvm()?);
    }
    for (k, v) in defines {
        cmd.arg("-D").arg(format!("{k}={v}"));
    }
    cmd.arg(scene);
    let start = std::time::Instant::now();
    let o = cmd.output().map_err(|e| format!("cannot run {}: {e}", mitsuba_command().display()))?;
    let wall = start.elapsed();
    if !o.status.success() {
        return Err(format!(
            "mitsuba failed on {} ({}):\n{}{}",
            scene.display(),
            o.status,
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ));
    }
    Ok((read_exr(out)?, String::from_utf8_lossy(&o.stdout).into_owned(), wall))
}

/// The duration in Mitsuba's "Rendering finished. (took 1.23s)" log line
/// (units ms, s, m, h, d as Mitsuba's time_string writes them).
pub fn reported_render_time(log: &str) -> Option<std::time::Duration> {
    let line = log.lines().rev().find(|l| l.contains("Rendering finished"))?;
    let took = line.split("(took ").nth(1)?.split(')').next()?.trim();
    let split = took.find(|c: char| !(c.is_ascii_digit() || c == '.'))?;
    let (value, unit) = took.split_at(split);
    let value: f64 = value.parse().ok()?;
    let seconds = match unit.trim() {
        "us" | "\u{b5}s" => 1e-6,
        "ms" => 1e-3,
        "s" => 1.0,
        "m" | "min" => 60.0,
        "h" => 3600.0,
        "d" => 86400.0,
        _ => return None,
    };
    Some(std::time::Duration::from_secs_f64(value * seconds))
}

/// Read the first RGB(A) layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<self::Image, String> {
    use exr::prelude::*;
    let img = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![0f32; res.width() * res.height() * 3]),
        |(w, data), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            let i = 3 * (pos.y() * *w + pos.x());
            data[i] = r;
            data[i + 1] = g;
            data[i + 2] = b;
        },
    )
    .map_err(|e| format!("{}: {e}", path.display()))?;
    let size = img.layer_data.size;
    let (_, data) = img.layer_data.channel_data.pixels;
    Ok(self::Image { width: size.width(), height: size.height(), data })
}

impl Image {
    pub fn mean(&self) -> f64 {
        self.data.iter().map(|&v| v as f64).sum::<f64>() / self.data.len() as f64
    }

    /// Per-value difference self - other.
    pub fn diff(&self, other: &Image) -> Vec<f64> {
        assert_eq!((self.width, self.height), (other.width, other.height), "image sizes differ");
        self.data.iter().zip(&other.data).map(|(&a, &b)| a as f64 - b as f64).collect()
    }

    /// Mean absolute difference, relative to the mean of `other`.
    pub fn relative_mad(&self, other: &Image) -> f64 {
        let d = self.diff(other);
        d.iter().map(|v| v.abs()).sum::<f64>() / d.len() as f64 / other.mean().max(1e-12)
    }

    /// Write an 8-bit sRGB PNG (values scaled by `exposure`, clamped).
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<(), String> {
        let bytes: Vec<u8> = self.data.iter().map(|&v| to_srgb8(v * exposure)).collect();
        write_rgb_png(path, self.width, self.height, &bytes)
    }

    /// A false-colour PNG of |self - other| scaled so that `scale` maps to white.
    pub fn write_diff_png(&self, other: &Image, path: &Path, scale: f32) -> Result<(), String> {
        let d = self.diff(other);
        let mut bytes = Vec::with_capacity(d.len());
        for px in d.chunks(3) {
            let m = (px.iter().map(|v| v.abs()).fold(0.0, f64::max) as f32 / scale).clamp(0.0, 1.0);
            bytes.extend_from_slice(&[(255.0 * m) as u8, (255.0 * m * m) as u8, (255.0 * (1.0 - m) * 0.3) as u8]);
        }
        write_rgb_png(path, self.width, self.height, &bytes)
    }
}

fn to_srgb8(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// Write 8-bit RGB data as PNG.
pub fn write_rgb_png(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<(), String> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| e.to_string())?;
    }
    let file = std::fs::File::create(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(|e| e.to_string())?;
    w.write_image_data(rgb).map_err(|e| e.to_string())
}

/// A statistical comparison of two renderers' images of one scene.
///
/// `ours` and `theirs` are rendered with the same seed (`same_seed`) and
/// `theirs` again with another seed (`theirs_other`): the difference between
/// the two seeds of the reference measures the render noise. Ours passes when
/// (a) its mean over the image agrees with the reference within 4 standard
/// errors of that mean (estimated from the noise image), and (b) its per-pixel
/// difference to the reference is no larger than 1.25 × the noise difference
/// (an estimator with the same expectation and variance would give ≈ 1).
#[derive(Clone, Debug)]
pub struct Comparison {
    /// |mean(ours) - mean(theirs)| / standard error of that difference.
    pub bias_z: f64,
    /// Mean |ours - theirs| / mean |theirs(seed 0) - theirs(seed 1)|, with
    /// ours rendered at seed 1 and theirs at seed 0.
    pub noise_ratio: f64,
    /// Mean |ours - theirs| / mean(theirs), same seed.
    pub relative_error: f64,
    /// Mean |theirs(seed 0) - theirs(seed 1)| / mean(theirs).
    pub relative_noise: f64,
}

impl Comparison {
    pub const MAX_BIAS_Z: f64 = 4.0;
    pub const MAX_NOISE_RATIO: f64 = 1.25;

    /// `ours1`: ours at seed 1; `theirs0`, `theirs1`: the reference at seeds 0 and 1;
    /// `ours0`: ours at seed 0.
    pub fn new(ours0: &Image, ours1: &Image, theirs0: &Image, theirs1: &Image) -> Self {
        let noise = theirs0.diff(theirs1);
        let n = noise.len() as f64;
        let noise_mad = noise.iter().map(|v| v.abs()).sum::<f64>() / n;
        // The difference of two independent renders has twice a render's
        // variance; the image mean's standard error follows from its spread.
        let var_diff = noise.iter().map(|v| v * v).sum::<f64>() / n;
        let se_mean = (var_diff / n).sqrt();
        let bias = ours1.mean() - theirs0.mean();
        let ours_mad = ours1.diff(theirs0).iter().map(|v| v.abs()).sum::<f64>() / n;
        Self {
            bias_z: bias.abs() / se_mean.max(1e-12),
            noise_ratio: ours_mad / noise_mad.max(1e-12),
            relative_error: ours0.relative_mad(theirs0),
            relative_noise: noise_mad / theirs0.mean().max(1e-12),
        }
    }

    /// Statistically indistinguishable from the reference.
    pub fn passes(&self) -> bool {
        self.bias_z <= Self::MAX_BIAS_Z && self.noise_ratio <= Self::MAX_NOISE_RATIO
    }

    /// For models that coincide and draw the same directions from the same
    /// random numbers: additionally, the same-seed difference is below 1 % of
    /// the seed-to-seed noise (rounding differences only).
    pub fn passes_identical(&self) -> bool {
        self.passes() && self.relative_error <= Self::MAX_IDENTICAL_FRACTION * self.relative_noise
    }

    pub const MAX_IDENTICAL_FRACTION: f64 = 0.01;

    /// [`Comparison::passes_identical`], with a message naming the criterion
    /// that failed and its figures (for the scene tests' assertions).
    pub fn check_identical(&self, what: &str) -> Result<(), String> {
        if self.bias_z > Self::MAX_BIAS_Z {
            return Err(format!("{what}: mean differs by {:.2} standard errors", self.bias_z));
        }
        if self.noise_ratio > Self::MAX_NOISE_RATIO {
            return Err(format!("{what}: noise ratio {:.3}", self.noise_ratio));
        }
        if !self.passes_identical() {
            return Err(format!(
                "{what}: same-seed error {:.2e} vs noise {:.2e}",
                self.relative_error, self.relative_noise
            ));
        }
        Ok(())
    }
}
