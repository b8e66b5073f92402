//! Build script of the tools: compiles the harness's Mitsuba host (the cxx
//! bridge `src/ffi.rs` and `cpp/host.cpp`) against the SDK that the plugin's
//! build provisioned (`DEP_LAMINA_MITSUBA_SDK_*`, see crates/mitsuba/build.rs),
//! links libmitsuba, and records where the SDK lives for run time.

use std::env;

#[path = "../mitsuba/sdk.rs"]
mod sdk;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=../mitsuba/sdk.rs");
    println!("cargo:rerun-if-changed=cpp");
    println!("cargo:rerun-if-changed=src/ffi.rs");

    let sdk = sdk::Sdk::from_dependency();
    sdk.configure(&mut cxx_build::bridge("src/ffi.rs")).file("cpp/host.cpp").include("cpp").compile("lamina_host");
    sdk.link();
    // The LLVM variants' arrays (dr::DiffArray) call Dr.Jit's AD layer.
    println!("cargo:rustc-link-lib=dylib=drjit-extra");

    // Facts the harness, tests and report need at run time.
    println!("cargo:rustc-env=LAMINA_MITSUBA_PYTHON={}", sdk.python.display());
    println!("cargo:rustc-env=LAMINA_MITSUBA_DIR={}", sdk.mitsuba.display());
    println!("cargo:rustc-env=LAMINA_TARGET={}", env::var("TARGET").unwrap());
    // The libLLVM of Mitsuba's LLVM variants (empty where none could be had).
    println!("cargo:rustc-env=LAMINA_LIBLLVM={}", env::var("DEP_LAMINA_MITSUBA_SDK_LIBLLVM").unwrap_or_default());
}
