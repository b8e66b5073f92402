//! The C ABI (`include/lamina.h`, generated from this file by cbindgen and
//! checked for drift by `tests/header.rs`).
//!
//! Guarantees, for every function below:
//! - panic-safe: a panic inside lamina becomes `LAMINA_ERROR_PANIC`, never an
//!   abort or an unwind into C;
//! - a material handle is immutable after creation and may be shared by any
//!   number of threads without locking;
//! - `lamina_eval`, `lamina_pdf`, `lamina_eval_pdf`, `lamina_sample` and their
//!   batched forms never allocate;
//! - NaN, infinite or non-normalised directions (length off 1 by more than
//!   1e-3) give zero values, zero pdfs and failed samples, never NaN.

#![allow(non_camel_case_types)]
#![allow(clippy::missing_safety_doc)]

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Sample;
use lamina_core::bsdf::{Context, TransportMode};
use lamina_core::material::{ColorMode, ErrorKind, Material, Query};
use lamina_core::models::external::{External, HostBsdf, HostQuery};
use lamina_core::spectrum::Spectrum;
use lamina_core::spectrum::MAX_CHANNELS;
use std::ffi::{c_char, c_void, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Version of this ABI; bumped on any incompatible change of `lamina.h`.
pub const LAMINA_ABI_VERSION: u32 = 1;
/// Largest number of spectral channels in a query.
pub const LAMINA_MAX_CHANNELS: u32 = 4;
const _: () = assert!(LAMINA_MAX_CHANNELS as usize == MAX_CHANNELS);
/// Queries carry linear RGB (three channels).
pub const LAMINA_COLOR_RGB: u32 = 0;
/// Queries carry one channel per wavelength (up to four).
pub const LAMINA_COLOR_SPECTRAL: u32 = 1;
/// `lamina_context.component` value selecting every component.
pub const LAMINA_ALL_COMPONENTS: u32 = u32::MAX;
/// `lamina_context.type_mask` value enabling every lobe type.
pub const LAMINA_ALL_LOBES: u32 = 0x1FF;
const _: () = assert!(LAMINA_ALL_LOBES == lamina_core::bsdf::flags::ALL_LOBES);

/// Status code returned by every function.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum lamina_status {
    LAMINA_OK = 0,
    /// A required pointer argument was NULL.
    LAMINA_ERROR_NULL = 1,
    /// The JSON description was malformed or named an unknown model/field.
    LAMINA_ERROR_JSON = 2,
    /// A parameter value was out of range or of the wrong kind.
    LAMINA_ERROR_PARAM = 3,
    /// Another argument was invalid (color mode, channel count, batch size).
    LAMINA_ERROR_ARGUMENT = 4,
    /// An internal error (a bug in lamina); the call had no effect.
    LAMINA_ERROR_PANIC = 5,
}
use lamina_status::*;

/// A direction in the local shading frame (z is the normal).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct lamina_vec3 {
    pub x: f32,
    pub y: f32,
    pub z: f32,
}

/// Channel values: RGB in `v[0..3]`, or one value per wavelength.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct lamina_spectrum {
    pub v: [f32; 4],
}

/// Per-call inputs besides the directions.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct lamina_context {
    /// 0: radiance (from the camera), 1: importance (from the lights).
    pub mode: u32,
    /// Allowed lobe types (`LAMINA_ALL_LOBES` for all; Mitsuba's BSDFFlags bits).
    pub type_mask: u32,
    /// Component index, or `LAMINA_ALL_COMPONENTS`.
    pub component: u32,
    /// Number of channels: 3 in RGB mode, 1..4 wavelengths in spectral mode.
    pub n_channels: u32,
    /// Wavelengths in nm (spectral mode only).
    pub wavelengths: [f32; 4],
    /// Slot values: `LAMINA_MAX_CHANNELS` floats per slot declared in the JSON
    /// (`{"slot": n}`), a scalar in the first. May be NULL when the material
    /// has no slots.
    pub slots: *const f32,
    /// Opaque per-query pointer, handed unchanged to the callbacks of
    /// external BSDFs (e.g. the renderer's shading point). May be NULL.
    pub user: *const c_void,
}

/// Callback of an external BSDF: f·|cos θo| into `value` and the pdf of
/// sampling `wo` into `pdf`.
pub type lamina_external_eval_pdf_fn = Option<
    unsafe extern "C" fn(
        user: *const c_void,
        ctx: *const lamina_context,
        wi: lamina_vec3,
        wo: lamina_vec3,
        value: *mut lamina_spectrum,
        pdf: *mut f32,
    ) -> lamina_status,
>;

/// Callback of an external BSDF: sample a direction (pdf 0 on failure).
pub type lamina_external_sample_fn = Option<
    unsafe extern "C" fn(
        user: *const c_void,
        ctx: *const lamina_context,
        wi: lamina_vec3,
        u1: f32,
        u2x: f32,
        u2y: f32,
        out: *mut lamina_bsdf_sample,
    ) -> lamina_status,
>;

/// Optional callback of an external BSDF: its hemispherical albedo at the
/// query's shading point and wavelengths (better than the constant estimate
/// where the base is textured or the query spectral).
pub type lamina_external_albedo_fn = Option<
    unsafe extern "C" fn(user: *const c_void, ctx: *const lamina_context, out: *mut lamina_spectrum) -> lamina_status,
>;

/// A BSDF of the host renderer, usable as the base of a coating: the JSON
/// `{"type": "external", "index": i}` refers to `externals[i]` of
/// `lamina_material_create_with_externals`. The callbacks receive `user`, a
/// context whose `user` is the query's, and lamina's conventions (local
/// frame, eval includes the cosine, a failed sample has pdf 0). They must be
/// thread-safe, must not unwind (catch exceptions and return a non-zero
/// status: lamina then treats the value as zero or the sample as failed),
/// and `user` must outlive the material.
#[repr(C)]
#[derive(Clone, Copy)]
pub struct lamina_external_bsdf {
    pub user: *const c_void,
    pub eval_pdf: lamina_external_eval_pdf_fn,
    pub sample: lamina_external_sample_fn,
    /// Number of entries of `component_flags`.
    pub component_count: u32,
    /// Lobe flags of each component (Mitsuba's BSDFFlags bits).
    pub component_flags: *const u32,
    /// Estimate of the hemispherical albedo per channel (sampling weights,
    /// internal reflection series of the coating above).
    pub albedo: lamina_spectrum,
    /// How diffuse the reflection is: 1 Lambertian, 0 glossy.
    pub diffuse_fraction: f32,
    /// Per-query albedo, or NULL to use `albedo`.
    pub albedo_at: lamina_external_albedo_fn,
}

/// The result of `lamina_sample`. `pdf == 0` means no direction was drawn.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct lamina_bsdf_sample {
    pub wo: lamina_vec3,
    /// Solid-angle density of `wo`.
    pub pdf: f32,
    /// Relative IOR along the path (1 for reflection).
    pub eta: f32,
    /// The lobe type drawn (one BSDFFlags bit).
    pub sampled_type: u32,
    pub sampled_component: u32,
    /// f · |cos θo| / pdf.
    pub weight: lamina_spectrum,
}

/// An immutable material created from JSON.
pub struct lamina_material {
    inner: Material,
}

fn guard(f: impl FnOnce() -> lamina_status) -> lamina_status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(LAMINA_ERROR_PANIC)
}

/// `guard` for the functions that report a message: a panic's message is
/// written to `err` too.
fn guard_with_message(err: *mut c_char, err_len: usize, f: impl FnOnce() -> lamina_status) -> lamina_status {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(s) => s,
        Err(payload) => {
            let what = payload
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            write_message(err, err_len, &format!("internal error in lamina (please report): {what}"));
            LAMINA_ERROR_PANIC
        }
    }
}

fn write_message(buf: *mut c_char, len: usize, msg: &str) {
    if buf.is_null() || len == 0 {
        return;
    }
    let bytes = msg.as_bytes();
    let n = bytes.len().min(len - 1);
    // SAFETY: the caller promises `buf` holds `len` bytes.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), buf as *mut u8, n);
        *buf.add(n) = 0;
    }
}

/// The library version as a NUL-terminated string (e.g. "0.1.0").
#[no_mangle]
pub extern "C" fn lamina_version() -> *const c_char {
    concat!(env!("CARGO_PKG_VERSION"), "\0").as_ptr() as *const c_char
}

/// `LAMINA_ABI_VERSION` of the library actually loaded.
#[no_mangle]
pub extern "C" fn lamina_abi_version() -> u32 {
    LAMINA_ABI_VERSION
}

/// How a host passes a field of a model (`lamina_field_info.kind`).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum lamina_field_kind {
    /// A spectrum in [0, 1] per channel that may vary over the surface (a
    /// constant, or a slot).
    LAMINA_FIELD_TEXTURE = 0,
    /// A spectrum >= 0 without the upper bound that may vary (sigma_a).
    LAMINA_FIELD_UNBOUNDED_TEXTURE = 1,
    /// A number that may vary over the surface.
    LAMINA_FIELD_SCALAR_TEXTURE = 2,
    /// A plain number.
    LAMINA_FIELD_NUMBER = 3,
    LAMINA_FIELD_BOOL = 4,
    /// An option name, case-insensitive.
    LAMINA_FIELD_CHOICE = 5,
    /// A string taken verbatim.
    LAMINA_FIELD_TEXT = 6,
    /// An index of refraction: a number or a name the host may resolve.
    LAMINA_FIELD_IOR = 7,
    /// As LAMINA_FIELD_IOR; the host passes it always, resolving the
    /// default name (`default_value`) itself (a coat's int_ior, ext_ior).
    LAMINA_FIELD_COAT_IOR = 8,
    /// Part of a conductor: `material` (a name the host may resolve) or
    /// `eta` and `k` (spectra >= 0).
    LAMINA_FIELD_CONDUCTOR = 9,
    /// The material under a coating (in a host, a nested BSDF).
    LAMINA_FIELD_BASE = 10,
    /// An index into the host's list of external BSDFs.
    LAMINA_FIELD_INDEX = 11,
}

impl From<lamina_core::material::Host> for lamina_field_kind {
    fn from(h: lamina_core::material::Host) -> Self {
        use lamina_core::material::Host;
        use lamina_field_kind::*;
        match h {
            Host::Texture => LAMINA_FIELD_TEXTURE,
            Host::UnboundedTexture => LAMINA_FIELD_UNBOUNDED_TEXTURE,
            Host::ScalarTexture => LAMINA_FIELD_SCALAR_TEXTURE,
            Host::Number => LAMINA_FIELD_NUMBER,
            Host::Bool => LAMINA_FIELD_BOOL,
            Host::Choice => LAMINA_FIELD_CHOICE,
            Host::Text => LAMINA_FIELD_TEXT,
            Host::Ior => LAMINA_FIELD_IOR,
            Host::CoatIor => LAMINA_FIELD_COAT_IOR,
            Host::Conductor => LAMINA_FIELD_CONDUCTOR,
            Host::Base => LAMINA_FIELD_BASE,
            Host::Index => LAMINA_FIELD_INDEX,
        }
    }
}

/// One field of a model, as declared by lamina (the same declarations make
/// the docs' model table and the JSON parser's list of known fields).
/// The strings are static and NUL-terminated.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct lamina_field_info {
    pub name: *const c_char,
    pub kind: lamina_field_kind,
    /// The documented default, as the docs show it (e.g. `0.5`, `"bk7"`
    /// with its quotes, `required`, or `—` where there is none).
    pub default_value: *const c_char,
}

/// The model table with NUL-terminated copies of its strings, made once.
struct CModel {
    name: std::ffi::CString,
    fields: Vec<(std::ffi::CString, lamina_field_kind, std::ffi::CString)>,
}

fn c_models() -> &'static [CModel] {
    static TABLE: std::sync::OnceLock<Vec<CModel>> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let c = |s: &str| std::ffi::CString::new(s).unwrap_or_default();
        lamina_core::material::MODELS
            .iter()
            .map(|m| CModel {
                name: c(m.name),
                fields: m.fields.iter().map(|f| (c(f.name), f.host.into(), c(f.default))).collect(),
            })
            .collect()
    })
}

/// How many models lamina has (each a JSON `type`; all but `external` are
/// also Mitsuba plugins).
#[no_mangle]
pub extern "C" fn lamina_model_count() -> u32 {
    catch_unwind(|| c_models().len() as u32).unwrap_or(0)
}

/// The JSON `type` of model `model` (0 .. lamina_model_count() - 1) as a
/// static NUL-terminated string, or NULL past the end.
#[no_mangle]
pub extern "C" fn lamina_model_name(model: u32) -> *const c_char {
    catch_unwind(|| c_models().get(model as usize).map_or(std::ptr::null(), |m| m.name.as_ptr()))
        .unwrap_or(std::ptr::null())
}

/// How many fields model `model` declares (0 past the end).
#[no_mangle]
pub extern "C" fn lamina_model_field_count(model: u32) -> u32 {
    catch_unwind(|| c_models().get(model as usize).map_or(0, |m| m.fields.len() as u32)).unwrap_or(0)
}

/// Field `field` of model `model` into `*out`; LAMINA_ERROR_ARGUMENT past
/// the end of either.
#[no_mangle]
pub unsafe extern "C" fn lamina_model_field(model: u32, field: u32, out: *mut lamina_field_info) -> lamina_status {
    if out.is_null() {
        return LAMINA_ERROR_NULL;
    }
    guard(|| {
        let Some((name, kind, default)) = c_models().get(model as usize).and_then(|m| m.fields.get(field as usize))
        else {
            return LAMINA_ERROR_ARGUMENT;
        };
        *out = lamina_field_info { name: name.as_ptr(), kind: *kind, default_value: default.as_ptr() };
        LAMINA_OK
    })
}

/// Create a material from a NUL-terminated JSON description, e.g.
/// `{"type": "torrancesparrow", "alpha": 0.2, "eta": 0.2, "k": 3.9}`.
/// `color_mode` is `LAMINA_COLOR_RGB` or `LAMINA_COLOR_SPECTRAL`.
/// On success stores a handle in `*out`; on failure stores NULL and writes a
/// message naming the offending field into `err` (at most `err_len` bytes,
/// NUL-terminated; `err` may be NULL).
#[no_mangle]
pub unsafe extern "C" fn lamina_material_create(
    json: *const c_char,
    color_mode: u32,
    out: *mut *mut lamina_material,
    err: *mut c_char,
    err_len: usize,
) -> lamina_status {
    lamina_material_create_with_externals(json, color_mode, std::ptr::null(), 0, out, err, err_len)
}

/// `lamina_material_create` for descriptions with external bases:
/// `externals` holds `n_externals` host BSDFs (copied; may be NULL when 0).
#[no_mangle]
pub unsafe extern "C" fn lamina_material_create_with_externals(
    json: *const c_char,
    color_mode: u32,
    externals: *const lamina_external_bsdf,
    n_externals: usize,
    out: *mut *mut lamina_material,
    err: *mut c_char,
    err_len: usize,
) -> lamina_status {
    guard_with_message(err, err_len, || {
        if out.is_null() {
            write_message(err, err_len, "out is NULL");
            return LAMINA_ERROR_NULL;
        }
        *out = std::ptr::null_mut();
        if json.is_null() {
            write_message(err, err_len, "json is NULL");
            return LAMINA_ERROR_NULL;
        }
        // Test hook: proves that an internal error (a panic) arrives at the
        // host as an error code with a message, never as an abort.
        if std::env::var_os("LAMINA_TEST_PANIC").is_some() {
            panic!("forced by LAMINA_TEST_PANIC");
        }
        let color = match color_mode {
            LAMINA_COLOR_RGB => ColorMode::Rgb,
            LAMINA_COLOR_SPECTRAL => ColorMode::Spectral,
            other => {
                write_message(
                    err,
                    err_len,
                    &format!("color_mode {other} is neither LAMINA_COLOR_RGB (0) nor LAMINA_COLOR_SPECTRAL (1)"),
                );
                return LAMINA_ERROR_ARGUMENT;
            }
        };
        let text = match CStr::from_ptr(json).to_str() {
            Ok(t) => t,
            Err(_) => {
                write_message(err, err_len, "json is not valid UTF-8");
                return LAMINA_ERROR_JSON;
            }
        };
        if n_externals > 0 && externals.is_null() {
            write_message(err, err_len, "externals is NULL but n_externals > 0");
            return LAMINA_ERROR_NULL;
        }
        let mut list = Vec::with_capacity(n_externals);
        for i in 0..n_externals {
            let e = &*externals.add(i);
            let (Some(_), Some(_)) = (e.eval_pdf, e.sample) else {
                write_message(err, err_len, &format!("externals[{i}]: eval_pdf and sample must not be NULL"));
                return LAMINA_ERROR_NULL;
            };
            if e.component_count == 0 || e.component_flags.is_null() {
                write_message(err, err_len, &format!("externals[{i}]: needs at least one component"));
                return LAMINA_ERROR_ARGUMENT;
            }
            let components = std::slice::from_raw_parts(e.component_flags, e.component_count as usize).to_vec();
            let host = Callbacks { user: e.user, eval_pdf: e.eval_pdf, sample: e.sample, albedo_at: e.albedo_at };
            list.push(External {
                host: std::sync::Arc::new(host),
                components,
                albedo: Vec4::from_array(e.albedo.v.map(|a| if a.is_finite() { a.clamp(0.0, 1.0) } else { 0.5 })),
                diffuse_fraction: if e.diffuse_fraction.is_finite() { e.diffuse_fraction.clamp(0.0, 1.0) } else { 0.5 },
            });
        }
        match Material::from_json_with_externals(text, color, &list) {
            Ok(m) => {
                *out = Box::into_raw(Box::new(lamina_material { inner: m }));
                write_message(err, err_len, "");
                LAMINA_OK
            }
            Err(e) => {
                write_message(err, err_len, &e.to_string());
                match e.kind {
                    ErrorKind::Structure => LAMINA_ERROR_JSON,
                    ErrorKind::Value => LAMINA_ERROR_PARAM,
                }
            }
        }
    })
}

/// Destroy a material (NULL is ignored).
#[no_mangle]
pub unsafe extern "C" fn lamina_material_destroy(material: *mut lamina_material) {
    if !material.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(material))));
    }
}

/// Union of the lobe flags of a material (Mitsuba's BSDFFlags bits).
#[no_mangle]
pub unsafe extern "C" fn lamina_material_flags(material: *const lamina_material, out: *mut u32) -> lamina_status {
    guard(|| match (material.as_ref(), out.is_null()) {
        (Some(m), false) => {
            *out = m.inner.flags();
            LAMINA_OK
        }
        _ => LAMINA_ERROR_NULL,
    })
}

/// Number of components (lobes that can be selected by index).
#[no_mangle]
pub unsafe extern "C" fn lamina_material_component_count(
    material: *const lamina_material,
    out: *mut u32,
) -> lamina_status {
    guard(|| match (material.as_ref(), out.is_null()) {
        (Some(m), false) => {
            *out = m.inner.components().len() as u32;
            LAMINA_OK
        }
        _ => LAMINA_ERROR_NULL,
    })
}

/// Flags of component `index`.
#[no_mangle]
pub unsafe extern "C" fn lamina_material_component_flags(
    material: *const lamina_material,
    index: u32,
    out: *mut u32,
) -> lamina_status {
    guard(|| match (material.as_ref(), out.is_null()) {
        (Some(m), false) => match m.inner.components().get(index as usize) {
            Some(f) => {
                *out = *f;
                LAMINA_OK
            }
            None => LAMINA_ERROR_ARGUMENT,
        },
        _ => LAMINA_ERROR_NULL,
    })
}

/// Warnings about the material's parameters (e.g. a reflectance above 1),
/// one per line, written NUL-terminated into `buf` (truncated to `len`);
/// an empty string when there are none.
#[no_mangle]
pub unsafe extern "C" fn lamina_material_warnings(
    material: *const lamina_material,
    buf: *mut c_char,
    len: usize,
) -> lamina_status {
    guard(|| match (material.as_ref(), buf.is_null() || len == 0) {
        (Some(m), false) => {
            write_message(buf, len, &m.inner.warnings().join("\n"));
            LAMINA_OK
        }
        _ => LAMINA_ERROR_NULL,
    })
}

/// Number of slots a query on this material must supply in `slots`.
#[no_mangle]
pub unsafe extern "C" fn lamina_material_slot_count(material: *const lamina_material, out: *mut u32) -> lamina_status {
    guard(|| match (material.as_ref(), out.is_null()) {
        (Some(m), false) => {
            *out = m.inner.slot_count() as u32;
            LAMINA_OK
        }
        _ => LAMINA_ERROR_NULL,
    })
}

/// Check a context against a material and convert it.
unsafe fn prepare<'a>(
    m: &'a Material,
    ctx: &lamina_context,
    slots: *const f32,
) -> Result<(Context, Query<'a>), lamina_status> {
    let ok_channels = match m.color_mode() {
        ColorMode::Rgb => ctx.n_channels == 3,
        ColorMode::Spectral => (1..=LAMINA_MAX_CHANNELS).contains(&ctx.n_channels),
    };
    if !ok_channels || ctx.mode > 1 {
        return Err(LAMINA_ERROR_ARGUMENT);
    }
    let n = m.slot_count() * MAX_CHANNELS;
    let slots: &[f32] = if n == 0 {
        &[]
    } else if slots.is_null() {
        return Err(LAMINA_ERROR_NULL);
    } else {
        std::slice::from_raw_parts(slots, n)
    };
    let c = Context {
        mode: if ctx.mode == 1 { TransportMode::Importance } else { TransportMode::Radiance },
        type_mask: ctx.type_mask,
        component: ctx.component,
    };
    Ok((c, Query { user: ctx.user, n_channels: ctx.n_channels, wavelengths: Vec4::from_array(ctx.wavelengths), slots }))
}

/// Check the handle and the context, convert the query and run `f` on it.
unsafe fn query(
    material: *const lamina_material,
    ctx: *const lamina_context,
    f: impl FnOnce(&Material, &Context, &Query),
) -> lamina_status {
    let (Some(m), Some(c)) = (material.as_ref(), ctx.as_ref()) else {
        return LAMINA_ERROR_NULL;
    };
    match prepare(&m.inner, c, c.slots) {
        Ok((cc, q)) => {
            f(&m.inner, &cc, &q);
            LAMINA_OK
        }
        Err(e) => e,
    }
}

/// Run `f` for each item of a batch with its slots (per item when `slots`
/// is not NULL, else the context's).
unsafe fn for_each_item(
    m: &Material,
    ctx: &lamina_context,
    n: usize,
    slots: *const f32,
    mut f: impl FnMut(usize, &Material, &Context, &Query),
) -> lamina_status {
    let stride = m.slot_count() * MAX_CHANNELS;
    for i in 0..n {
        let item_slots = if slots.is_null() { ctx.slots } else { slots.add(i * stride) };
        match prepare(m, ctx, item_slots) {
            Ok((c, q)) => f(i, m, &c, &q),
            Err(e) => return e,
        }
    }
    LAMINA_OK
}

#[inline]
fn v3(v: lamina_vec3) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

#[inline]
fn spec(s: Vec4) -> lamina_spectrum {
    lamina_spectrum { v: s.to_array() }
}

/// f(wi, wo) · |cos θo| into `*out`.
#[no_mangle]
pub unsafe extern "C" fn lamina_eval(
    material: *const lamina_material,
    ctx: *const lamina_context,
    wi: lamina_vec3,
    wo: lamina_vec3,
    out: *mut lamina_spectrum,
) -> lamina_status {
    guard(|| {
        if out.is_null() {
            return LAMINA_ERROR_NULL;
        }
        query(material, ctx, |m, c, q| *out = spec(m.eval(c, q, v3(wi), v3(wo))))
    })
}

/// Solid-angle density of sampling `wo` from `wi` into `*out`.
#[no_mangle]
pub unsafe extern "C" fn lamina_pdf(
    material: *const lamina_material,
    ctx: *const lamina_context,
    wi: lamina_vec3,
    wo: lamina_vec3,
    out: *mut f32,
) -> lamina_status {
    guard(|| {
        if out.is_null() {
            return LAMINA_ERROR_NULL;
        }
        query(material, ctx, |m, c, q| *out = m.pdf(c, q, v3(wi), v3(wo)))
    })
}

/// `lamina_eval` and `lamina_pdf` in one call.
#[no_mangle]
pub unsafe extern "C" fn lamina_eval_pdf(
    material: *const lamina_material,
    ctx: *const lamina_context,
    wi: lamina_vec3,
    wo: lamina_vec3,
    out_value: *mut lamina_spectrum,
    out_pdf: *mut f32,
) -> lamina_status {
    guard(|| {
        if out_value.is_null() || out_pdf.is_null() {
            return LAMINA_ERROR_NULL;
        }
        query(material, ctx, |m, c, q| {
            let (v, p) = m.eval_pdf(c, q, v3(wi), v3(wo));
            *out_value = spec(v);
            *out_pdf = p;
        })
    })
}

/// Sample a direction from `wi` with random numbers `u1` (lobe choice) and
/// `(u2x, u2y)` (direction), all in [0, 1). A failed sample is `LAMINA_OK`
/// with `out->pdf == 0` and a zero weight.
#[no_mangle]
pub unsafe extern "C" fn lamina_sample(
    material: *const lamina_material,
    ctx: *const lamina_context,
    wi: lamina_vec3,
    u1: f32,
    u2x: f32,
    u2y: f32,
    out: *mut lamina_bsdf_sample,
) -> lamina_status {
    guard(|| {
        if out.is_null() {
            return LAMINA_ERROR_NULL;
        }
        query(material, ctx, |m, c, q| *out = sample_one(m, c, q, wi, u1, u2x, u2y))
    })
}

/// `lamina_eval_pdf` at `wo` and `lamina_sample` from `wi` in one call
/// (what a path tracer needs at a vertex: the light connection and the
/// continuation), with the material bound once; the results are those of
/// the two calls.
#[no_mangle]
#[allow(clippy::too_many_arguments)]
pub unsafe extern "C" fn lamina_eval_pdf_sample(
    material: *const lamina_material,
    ctx: *const lamina_context,
    wi: lamina_vec3,
    wo: lamina_vec3,
    u1: f32,
    u2x: f32,
    u2y: f32,
    out_value: *mut lamina_spectrum,
    out_pdf: *mut f32,
    out_sample: *mut lamina_bsdf_sample,
) -> lamina_status {
    guard(|| {
        if out_value.is_null() || out_pdf.is_null() || out_sample.is_null() {
            return LAMINA_ERROR_NULL;
        }
        query(material, ctx, |m, c, q| {
            let ((v, p), s) = m.eval_pdf_sample(c, q, v3(wi), v3(wo), u1, Vec2::new(u2x, u2y));
            *out_value = spec(v);
            *out_pdf = p;
            *out_sample = bsdf_sample(s);
        })
    })
}

#[inline]
fn bsdf_sample(s: Option<lamina_core::bsdf::Sample>) -> lamina_bsdf_sample {
    match s {
        Some(s) => lamina_bsdf_sample {
            wo: lamina_vec3 { x: s.wo.x, y: s.wo.y, z: s.wo.z },
            pdf: s.pdf,
            eta: s.eta,
            sampled_type: s.sampled_type,
            sampled_component: s.sampled_component,
            weight: spec(s.weight),
        },
        None => lamina_bsdf_sample { eta: 1.0, ..Default::default() },
    }
}

#[inline]
fn sample_one(
    m: &Material,
    c: &Context,
    q: &Query,
    wi: lamina_vec3,
    u1: f32,
    u2x: f32,
    u2y: f32,
) -> lamina_bsdf_sample {
    bsdf_sample(m.sample(c, q, v3(wi), u1, Vec2::new(u2x, u2y)))
}

/// Batched `lamina_eval_pdf` over `n` direction pairs. `slots`, when not
/// NULL, holds per-item slot values (`slot_count * LAMINA_MAX_CHANNELS`
/// floats per item) and overrides `ctx->slots`. `out_pdf` may be NULL.
/// `n == 0` is a no-op.
#[no_mangle]
pub unsafe extern "C" fn lamina_eval_batch(
    material: *const lamina_material,
    ctx: *const lamina_context,
    n: usize,
    wi: *const lamina_vec3,
    wo: *const lamina_vec3,
    slots: *const f32,
    out_value: *mut lamina_spectrum,
    out_pdf: *mut f32,
) -> lamina_status {
    guard(|| {
        let (Some(m), Some(c)) = (material.as_ref(), ctx.as_ref()) else {
            return LAMINA_ERROR_NULL;
        };
        if n == 0 {
            return LAMINA_OK;
        }
        if wi.is_null() || wo.is_null() || out_value.is_null() {
            return LAMINA_ERROR_NULL;
        }
        for_each_item(&m.inner, c, n, slots, |i, m, c, q| {
            let (v, p) = m.eval_pdf(c, q, v3(*wi.add(i)), v3(*wo.add(i)));
            *out_value.add(i) = spec(v);
            if !out_pdf.is_null() {
                *out_pdf.add(i) = p;
            }
        })
    })
}

/// Batched `lamina_sample`: `u` holds three random numbers per item
/// (u1, u2x, u2y). `slots` as in `lamina_eval_batch`.
#[no_mangle]
pub unsafe extern "C" fn lamina_sample_batch(
    material: *const lamina_material,
    ctx: *const lamina_context,
    n: usize,
    wi: *const lamina_vec3,
    u: *const f32,
    slots: *const f32,
    out: *mut lamina_bsdf_sample,
) -> lamina_status {
    guard(|| {
        let (Some(m), Some(c)) = (material.as_ref(), ctx.as_ref()) else {
            return LAMINA_ERROR_NULL;
        };
        if n == 0 {
            return LAMINA_OK;
        }
        if wi.is_null() || u.is_null() || out.is_null() {
            return LAMINA_ERROR_NULL;
        }
        for_each_item(&m.inner, c, n, slots, |i, m, c, q| {
            let r = u.add(3 * i);
            *out.add(i) = sample_one(m, c, q, *wi.add(i), *r, *r.add(1), *r.add(2));
        })
    })
}

/// An external BSDF of the C host: `lamina_external_bsdf`'s callbacks as the
/// core's [`HostBsdf`].
#[derive(Debug)]
struct Callbacks {
    user: *const c_void,
    eval_pdf: lamina_external_eval_pdf_fn,
    sample: lamina_external_sample_fn,
    albedo_at: lamina_external_albedo_fn,
}

// SAFETY: the host promises (lamina.h) that `user` and the callbacks may be
// used from any thread for the lifetime of the material.
unsafe impl Send for Callbacks {}
unsafe impl Sync for Callbacks {}

fn host_context(q: &HostQuery, ctx: &Context) -> lamina_context {
    lamina_context {
        mode: ctx.mode as u32,
        type_mask: ctx.type_mask,
        component: ctx.component,
        n_channels: q.n_channels,
        wavelengths: q.wavelengths.to_array(),
        slots: std::ptr::null(),
        user: q.user,
    }
}

fn c_vec(w: Vec3) -> lamina_vec3 {
    lamina_vec3 { x: w.x, y: w.y, z: w.z }
}

impl HostBsdf for Callbacks {
    fn eval_pdf(&self, q: &HostQuery, ctx: &Context, wi: Vec3, wo: Vec3) -> Option<(Spectrum, f32)> {
        let f = self.eval_pdf?;
        let c = host_context(q, ctx);
        let mut value = lamina_spectrum::default();
        let mut pdf = 0.0f32;
        // SAFETY: the callback contract of lamina.h.
        let status = unsafe { f(self.user, &c, c_vec(wi), c_vec(wo), &mut value, &mut pdf) };
        (status == lamina_status::LAMINA_OK).then(|| (Vec4::from_array(value.v), pdf))
    }

    fn sample(&self, q: &HostQuery, ctx: &Context, wi: Vec3, u1: f32, u2: Vec2) -> Option<Sample> {
        let f = self.sample?;
        let c = host_context(q, ctx);
        let mut out = lamina_bsdf_sample::default();
        // SAFETY: the callback contract of lamina.h.
        let status = unsafe { f(self.user, &c, c_vec(wi), u1, u2.x, u2.y, &mut out) };
        (status == lamina_status::LAMINA_OK).then(|| Sample {
            wo: Vec3::new(out.wo.x, out.wo.y, out.wo.z),
            pdf: out.pdf,
            eta: out.eta,
            weight: Vec4::from_array(out.weight.v),
            sampled_type: out.sampled_type,
            sampled_component: out.sampled_component,
        })
    }

    fn albedo(&self, q: &HostQuery, ctx: &Context) -> Option<Spectrum> {
        let f = self.albedo_at?;
        let c = host_context(q, ctx);
        let mut out = lamina_spectrum::default();
        // SAFETY: the callback contract of lamina.h.
        (unsafe { f(self.user, &c, &mut out) } == lamina_status::LAMINA_OK).then(|| Vec4::from_array(out.v))
    }
}
