//! The pinned Mitsuba SDK as both C++ builds use it: the plugin's build
//! (`build.rs`, which provisions it) and the tools' build (the harness host,
//! which includes this file and receives the paths as links metadata).

#![allow(dead_code)] // each build script uses its own half

use std::path::PathBuf;

/// Where the SDK lives: the Python that imports it and the wheels' folders.
pub struct Sdk {
    pub python: PathBuf,
    pub mitsuba: PathBuf,
    pub drjit: PathBuf,
    pub nanobind: PathBuf,
}

const KEYS: [&str; 4] = ["python", "mitsuba", "drjit", "nanobind"];

impl Sdk {
    fn paths(&self) -> [&PathBuf; 4] {
        [&self.python, &self.mitsuba, &self.drjit, &self.nanobind]
    }

    /// Hand the paths to dependents' build scripts (`links =
    /// "lamina_mitsuba_sdk"` makes them `DEP_LAMINA_MITSUBA_SDK_<KEY>`).
    pub fn export(&self) {
        for (key, path) in KEYS.iter().zip(self.paths()) {
            println!("cargo:{key}={}", path.display());
        }
    }

    /// The paths the plugin's build exported, in a dependent's build script.
    pub fn from_dependency() -> Sdk {
        let get = |key: &str| {
            let var = format!("DEP_LAMINA_MITSUBA_SDK_{}", key.to_uppercase());
            PathBuf::from(std::env::var(&var).unwrap_or_else(|_| panic!("{var} not set by lamina-mitsuba's build")))
        };
        Sdk { python: get(KEYS[0]), mitsuba: get(KEYS[1]), drjit: get(KEYS[2]), nanobind: get(KEYS[3]) }
    }

    /// Headers and the ABI-relevant settings measured against the wheel
    /// (docs/mitsuba-sdk.md): Dr.Jit lays out small vectors by target
    /// features, so C++ that shares Mitsuba's types must be compiled for the
    /// same ISA level as the wheel's own plugins.
    pub fn configure<'a>(&self, build: &'a mut cc::Build) -> &'a mut cc::Build {
        build
            .cpp(true)
            .std("c++17")
            .include(self.mitsuba.join("include"))
            .include(self.drjit.join("include"))
            .include(self.nanobind.join("include"))
            .include(self.nanobind.join("ext/robin_map/include"))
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
    }

    /// Link libmitsuba and libdrjit-core, found at run time through rpath.
    pub fn link(&self) {
        for lib_dir in [&self.mitsuba, &self.drjit] {
            println!("cargo:rustc-link-search=native={}", lib_dir.display());
            println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
        }
        println!("cargo:rustc-link-lib=dylib=mitsuba");
        println!("cargo:rustc-link-lib=dylib=drjit-core");
    }
}
