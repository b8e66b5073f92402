//! Build script of the tools: compiles the harness's Mitsuba host (the cxx
//! bridge `src/ffi.rs` and `cpp/host.cpp`) against the SDK that the plugin's
//! build provisioned (`DEP_LAMINA_MITSUBA_SDK_*`, see crates/mitsuba/build.rs),
//! links libmitsuba, and records where the SDK lives for run time.

use std::env;
use std::path::PathBuf;

fn sdk(key: &str) -> PathBuf {
    let var = format!("DEP_LAMINA_MITSUBA_SDK_{key}");
    PathBuf::from(env::var(&var).unwrap_or_else(|_| panic!("lamina-tools: {var} not set by lamina-mitsuba's build")))
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=cpp");
    println!("cargo:rerun-if-changed=src/ffi.rs");

    let (python, mitsuba, drjit, nanobind) = (sdk("PYTHON"), sdk("MITSUBA"), sdk("DRJIT"), sdk("NANOBIND"));

    cxx_build::bridge("src/ffi.rs")
        .cpp(true)
        .std("c++17")
        .file("cpp/host.cpp")
        .include("cpp")
        .include(mitsuba.join("include"))
        .include(drjit.join("include"))
        .include(nanobind.join("include"))
        .include(nanobind.join("ext/robin_map/include"))
        // The same ABI-relevant settings as the plugin's (docs/mitsuba-sdk.md):
        // Dr.Jit lays out small vectors by target features.
        .flag("-mavx2")
        .flag("-mfma")
        .flag("-fno-strict-aliasing")
        .flag("-fvisibility=hidden")
        .flag_if_supported("-Wno-unused-parameter")
        .flag_if_supported("-Wno-missing-field-initializers")
        .flag_if_supported("-Wno-deprecated-declarations")
        .flag_if_supported("-Wno-unused-variable")
        .flag_if_supported("-Wno-class-memaccess")
        .flag_if_supported("-Wno-unused-local-typedefs")
        .define("MI_ENABLE_LLVM", None)
        .define("MI_ENABLE_CUDA", None)
        .define("MI_ENABLE_EMBREE", None)
        .define("MI_ENABLE_AUTODIFF", None)
        .opt_level(2)
        .compile("lamina_host");

    for lib_dir in [&mitsuba, &drjit] {
        println!("cargo:rustc-link-search=native={}", lib_dir.display());
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    }
    println!("cargo:rustc-link-lib=dylib=mitsuba");
    println!("cargo:rustc-link-lib=dylib=drjit-core");

    // Facts the harness, tests and report need at run time.
    println!("cargo:rustc-env=LAMINA_MITSUBA_PYTHON={}", python.display());
    println!("cargo:rustc-env=LAMINA_MITSUBA_DIR={}", mitsuba.display());
    println!("cargo:rustc-env=LAMINA_TARGET={}", env::var("TARGET").unwrap());
}
