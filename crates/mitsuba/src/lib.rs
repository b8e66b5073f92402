//! The Mitsuba 3 plugin of lamina: `plugins.cpp` registers every lamina model
//! as a Mitsuba BSDF and reaches it through the C ABI (`lamina.h`, linked in
//! from the `lamina` crate). One shared library backs every plugin name;
//! build.rs lays out `target/<profile>/mitsuba/plugins/<name>.so` as links to
//! it, so `mitsuba -a target/<profile>/mitsuba` and
//! `mi.file_resolver().append("target/<profile>/mitsuba")` find them.
//!
//! The Mitsuba loader's entry point `init_plugin` is exported from here,
//! because a Rust cdylib does not re-export C symbols of the static libraries
//! it links; the C ABI's `lamina_*` functions are exported with it.

// The C ABI the shim calls: linked into this library, exported from it.
pub use lamina as capi;

/// `std::string_view` as libstdc++ lays it out (length, then pointer); it is
/// trivially copyable, so the Itanium ABI passes it in two registers exactly
/// like this struct.
#[repr(C)]
pub struct CxxStringView {
    len: usize,
    ptr: *const std::ffi::c_char,
}

extern "C" {
    fn lamina_mitsuba_init_plugin(name: *const std::ffi::c_char, len: usize, register: *const std::ffi::c_void);
}

/// Mitsuba's plugin entry point: `init_plugin(std::string_view name,
/// PluginRegisterFn fn)`. The C++ side catches every exception.
///
/// # Safety
/// Called by Mitsuba's plugin manager with a valid name and callback.
#[no_mangle]
pub unsafe extern "C" fn init_plugin(name: CxxStringView, register: *const std::ffi::c_void) {
    lamina_mitsuba_init_plugin(name.ptr, name.len, register);
}
