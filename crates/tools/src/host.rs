//! Safe access to the Mitsuba host of the harness (through [`crate::ffi`]).

use crate::ffi::bridge::{self, HostCtx, HostDir, HostRand, HostSpec};
use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use std::path::PathBuf;
use std::sync::OnceLock;

pub use bridge::{HostEval, HostSample};

/// The folder holding `plugins/<name>.so` for every lamina plugin:
/// `LAMINA_PLUGIN_DIR` if set, else the `mitsuba/` folder next to the running
/// executable's profile directory (`target/<profile>/mitsuba`).
pub fn plugin_dir() -> Option<PathBuf> {
    if let Ok(d) = std::env::var("LAMINA_PLUGIN_DIR") {
        return Some(PathBuf::from(d));
    }
    let exe = std::env::current_exe().ok()?;
    exe.ancestors().map(|a| a.join("mitsuba")).find(|d| d.join("plugins").join("lambert.so").exists())
}

/// The Python interpreter with the pinned Mitsuba SDK that the build used.
pub fn mitsuba_python() -> PathBuf {
    std::env::var_os("MITSUBA_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("LAMINA_MITSUBA_PYTHON")))
}

/// The libLLVM for Mitsuba's LLVM variants: `DRJIT_LIBLLVM_PATH` if set,
/// else the one the build located or installed (scripts/install-llvm.sh).
pub fn libllvm() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("DRJIT_LIBLLVM_PATH").filter(|p| !p.is_empty()) {
        return Ok(PathBuf::from(p));
    }
    let built = env!("LAMINA_LIBLLVM");
    if built.is_empty() || !std::path::Path::new(built).is_file() {
        return Err("no libLLVM 19 or newer for Mitsuba's LLVM variants: run scripts/install-llvm.sh (it installs \
                    Debian's libllvm19) and rebuild, or set DRJIT_LIBLLVM_PATH"
            .into());
    }
    Ok(PathBuf::from(built))
}

/// The wheel's folder (libmitsuba.so, plugins/, data/ and the renderer binary).
pub fn mitsuba_dir() -> PathBuf {
    PathBuf::from(env!("LAMINA_MITSUBA_DIR"))
}

static INIT: OnceLock<Result<(), String>> = OnceLock::new();

/// Initialise libmitsuba once for this process.
pub fn init() -> Result<(), String> {
    INIT.get_or_init(|| {
        let dir = plugin_dir().ok_or("lamina plugin folder not found (build first, or set LAMINA_PLUGIN_DIR)")?;
        bridge::init_host(&dir.to_string_lossy()).map_err(|e| e.what().to_string())
    })
    .clone()
}

static LLVM: OnceLock<Result<(), String>> = OnceLock::new();

/// Start Dr.Jit's LLVM back end once for this process, with [`libllvm`].
pub fn init_llvm() -> Result<(), String> {
    init()?;
    LLVM.get_or_init(|| {
        let lib = libllvm()?;
        if !lib.is_file() {
            return Err(format!(
                "DRJIT_LIBLLVM_PATH={}: no such file (Mitsuba's LLVM variants need libLLVM 19 or newer)",
                lib.display()
            ));
        }
        bridge::init_llvm(&lib.to_string_lossy()).map_err(|e| e.what().to_string())
    })
    .clone()
}

/// The variants the host can load a BSDF in.
pub const VARIANTS: &[&str] = &["scalar_rgb", "scalar_spectral", "llvm_ad_rgb", "llvm_ad_spectral"];

/// A Mitsuba BSDF (ours or any other) instantiated in a scalar variant or
/// an LLVM one.
pub struct MitsubaBsdf {
    inner: cxx::UniquePtr<bridge::HostBsdf>,
    pub variant: String,
}

// The host objects are immutable after instantiation; Mitsuba's scalar BSDFs
// are safe to query from several threads, and in the LLVM variants the host
// serialises every use of Dr.Jit behind one lock (cpp/host.cpp).
unsafe impl Send for MitsubaBsdf {}
unsafe impl Sync for MitsubaBsdf {}

fn ctx(c: &Context) -> HostCtx {
    HostCtx { mode: c.mode as u32, type_mask: c.type_mask, component: c.component }
}

fn dir(v: Vec3) -> HostDir {
    HostDir { x: v.x, y: v.y, z: v.z }
}

fn dirs(v: &[Vec3]) -> Vec<HostDir> {
    v.iter().map(|&d| dir(d)).collect()
}

fn spec(v: Vec4) -> HostSpec {
    HostSpec { v: v.to_array() }
}

impl MitsubaBsdf {
    /// Instantiate `<bsdf ...>` from an XML fragment in `variant`.
    pub fn load(variant: &str, xml: &str) -> Result<Self, String> {
        init()?;
        if variant.starts_with("llvm_") && VARIANTS.contains(&variant) {
            init_llvm().map_err(|e| format!("variant {variant}: {e}"))?;
        }
        let inner = bridge::load_bsdf(variant, xml).map_err(|e| e.what().to_string())?;
        Ok(Self { inner, variant: variant.to_string() })
    }

    /// The error with which Mitsuba rejects `xml` in `variant`, or None when
    /// it loads (for tests of bad input).
    pub fn rejection(variant: &str, xml: &str) -> Option<String> {
        Self::load(variant, xml).err()
    }

    pub fn eval(&self, c: &Context, wi: Vec3, wo: Vec3, wavelengths: Vec4) -> Result<Vec4, String> {
        self.inner
            .eval(&ctx(c), dir(wi), dir(wo), spec(wavelengths))
            .map(|s| Vec4::from_array(s.v))
            .map_err(|e| e.what().to_string())
    }

    pub fn pdf(&self, c: &Context, wi: Vec3, wo: Vec3, wavelengths: Vec4) -> Result<f32, String> {
        self.inner.pdf(&ctx(c), dir(wi), dir(wo), spec(wavelengths)).map_err(|e| e.what().to_string())
    }

    pub fn eval_pdf(&self, c: &Context, wi: Vec3, wo: Vec3, wavelengths: Vec4) -> Result<(Vec4, f32), String> {
        self.inner
            .eval_pdf(&ctx(c), dir(wi), dir(wo), spec(wavelengths))
            .map(|e| (Vec4::from_array(e.value.v), e.pdf))
            .map_err(|e| e.what().to_string())
    }

    /// Mitsuba's (BSDFSample, weight): a failed sample has pdf 0.
    pub fn sample(&self, c: &Context, wi: Vec3, u1: f32, u2: Vec2, wavelengths: Vec4) -> Result<HostSample, String> {
        self.inner.sample(&ctx(c), dir(wi), u1, u2.x, u2.y, spec(wavelengths)).map_err(|e| e.what().to_string())
    }

    pub fn eval_batch(&self, c: &Context, wi: &[Vec3], wo: &[Vec3], wavelengths: Vec4) -> Result<Vec<Vec4>, String> {
        let mut out = vec![HostSpec::default(); wi.len()];
        self.inner
            .eval_batch(&ctx(c), &dirs(wi), &dirs(wo), spec(wavelengths), &mut out)
            .map_err(|e| e.what().to_string())?;
        Ok(out.into_iter().map(|s| Vec4::from_array(s.v)).collect())
    }

    pub fn pdf_batch(&self, c: &Context, wi: &[Vec3], wo: &[Vec3], wavelengths: Vec4) -> Result<Vec<f32>, String> {
        let mut out = vec![0f32; wi.len()];
        self.inner
            .pdf_batch(&ctx(c), &dirs(wi), &dirs(wo), spec(wavelengths), &mut out)
            .map_err(|e| e.what().to_string())?;
        Ok(out)
    }

    pub fn eval_pdf_batch(
        &self,
        c: &Context,
        wi: &[Vec3],
        wo: &[Vec3],
        wavelengths: Vec4,
    ) -> Result<Vec<(Vec4, f32)>, String> {
        let mut out = vec![HostEval::default(); wi.len()];
        self.inner
            .eval_pdf_batch(&ctx(c), &dirs(wi), &dirs(wo), spec(wavelengths), &mut out)
            .map_err(|e| e.what().to_string())?;
        Ok(out.into_iter().map(|e| (Vec4::from_array(e.value.v), e.pdf)).collect())
    }

    /// Mitsuba's (BSDFSample, weight) per query: `u[i]` is (u1, u2.x, u2.y).
    pub fn sample_batch(
        &self,
        c: &Context,
        wi: &[Vec3],
        u: &[(f32, Vec2)],
        wavelengths: Vec4,
    ) -> Result<Vec<HostSample>, String> {
        let u: Vec<HostRand> = u.iter().map(|&(u1, u2)| HostRand { u1, u2x: u2.x, u2y: u2.y }).collect();
        let mut out = vec![HostSample::default(); wi.len()];
        self.inner
            .sample_batch(&ctx(c), &dirs(wi), &u, spec(wavelengths), &mut out)
            .map_err(|e| e.what().to_string())?;
        Ok(out)
    }

    /// Whether the BSDF lives in a Dr.Jit variant (best queried in batches).
    pub fn is_jit(&self) -> bool {
        self.inner.is_jit()
    }

    pub fn flags(&self) -> u32 {
        self.inner.flags()
    }

    pub fn component_count(&self) -> u32 {
        self.inner.component_count()
    }

    pub fn component_flags(&self, i: u32) -> Result<u32, String> {
        if i >= self.component_count() {
            return Err(format!("component {i} out of range"));
        }
        Ok(self.inner.component_flags(i))
    }

    pub fn channels(&self) -> u32 {
        self.inner.channels()
    }

    pub fn describe(&self) -> String {
        self.inner.describe()
    }
}

pub fn sample_wo(s: &HostSample) -> Vec3 {
    Vec3::new(s.wo.x, s.wo.y, s.wo.z)
}
