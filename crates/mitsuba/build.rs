//! Build script of the plugin: provisions the pinned Mitsuba SDK, compiles the
//! C++ shim against it, lays out the plugin folder
//! `target/<profile>/mitsuba/plugins/<name>.so`, and hands the SDK's paths to
//! dependents' build scripts (`links = "lamina_mitsuba_sdk"`: the tools read
//! them as `DEP_LAMINA_MITSUBA_SDK_*`, so the SDK is provisioned once, here).
//!
//! SDK discovery, in order:
//! 1. `MITSUBA_PYTHON`: a Python interpreter that imports the pinned mitsuba;
//! 2. the workspace-local environment `.venv/` (gitignored, at the root);
//! 3. otherwise `.venv/` is created with `python3 -m venv` and pip, once.
//!
//! Mitsuba's LLVM variants also need a libLLVM shared library (19 or newer)
//! at run time: `scripts/install-llvm.sh` locates it or installs Debian's
//! `libllvm19`, and its path is handed on as `DEP_LAMINA_MITSUBA_SDK_LIBLLVM`
//! (empty, with a warning, where it cannot be had: the scalar variants work
//! without it).

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

mod sdk;
use sdk::Sdk;

const MITSUBA_VERSION: &str = "3.9.1";
const DRJIT_VERSION: &str = "1.5.0";
const NANOBIND_VERSION: &str = "3.1.0";

fn main() {
    println!("cargo:rerun-if-env-changed=MITSUBA_PYTHON");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=plugins.cpp");
    println!("cargo:rerun-if-changed=packet_call.h");
    println!("cargo:rerun-if-changed=sdk.rs");
    println!("cargo:rerun-if-changed=../clib/include/lamina.h");

    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let root = manifest.ancestors().nth(2).expect("crates/mitsuba lies two levels below the root").to_path_buf();
    let sdk = query_sdk(find_python(&root));

    sdk.configure(&mut cc::Build::new()).file("plugins.cpp").include("../clib/include").compile("lamina_shim");
    sdk.link();
    sdk.export();
    println!("cargo:libllvm={}", provision_llvm(&root));

    lay_out_plugin_folder();
}

/// The libLLVM that Dr.Jit's LLVM back end loads (`DRJIT_LIBLLVM_PATH`), or
/// an empty string when the project's script could not find or install one.
fn provision_llvm(root: &Path) -> String {
    println!("cargo:rerun-if-env-changed=DRJIT_LIBLLVM_PATH");
    let script = root.join("scripts/install-llvm.sh");
    println!("cargo:rerun-if-changed={}", script.display());
    println!("cargo:rerun-if-changed={}", root.join("scripts/apt-install.sh").display());
    let found = Command::new("sh").arg(&script).output();
    match found {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            let path = text.lines().last().unwrap_or("").trim().to_string();
            if Path::new(&path).is_file() {
                // Re-run when the library goes away (e.g. a new machine).
                println!("cargo:rerun-if-changed={path}");
                return path;
            }
            println!("cargo:warning=lamina: {} printed no library path", script.display());
        }
        Ok(o) => println!(
            "cargo:warning=lamina: no libLLVM for Mitsuba's LLVM variants (the scalar variants work without it): {}",
            String::from_utf8_lossy(&o.stderr).trim()
        ),
        Err(e) => println!("cargo:warning=lamina: cannot run {}: {e}", script.display()),
    }
    String::new()
}

fn find_python(root: &Path) -> PathBuf {
    if let Ok(p) = env::var("MITSUBA_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = root.join(".venv");
    let python = venv.join("bin/python");
    if python.exists() && sdk_ok(&python) {
        return python;
    }
    println!(
        "cargo:warning=lamina: creating {} with mitsuba=={MITSUBA_VERSION}, drjit=={DRJIT_VERSION}, \
         nanobind=={NANOBIND_VERSION} (once; set MITSUBA_PYTHON to use another environment)",
        venv.display()
    );
    if !python.exists() {
        run(Command::new("python3").arg("-m").arg("venv").arg(&venv), "python3 -m venv .venv");
    }
    run(
        Command::new(&python).args([
            "-m",
            "pip",
            "install",
            "--disable-pip-version-check",
            "-q",
            &format!("mitsuba=={MITSUBA_VERSION}"),
            &format!("drjit=={DRJIT_VERSION}"),
            &format!("nanobind=={NANOBIND_VERSION}"),
        ]),
        "pip install of the Mitsuba SDK into .venv",
    );
    python
}

const PROBE: &str = "import os, mitsuba, drjit, nanobind\n\
print(mitsuba.__version__); print(drjit.__version__)\n\
print(os.path.dirname(mitsuba.__file__)); print(os.path.dirname(drjit.__file__)); print(os.path.dirname(nanobind.__file__))";

fn sdk_ok(python: &Path) -> bool {
    Command::new(python)
        .args(["-c", PROBE])
        .output()
        .map(|o| o.status.success() && String::from_utf8_lossy(&o.stdout).starts_with(MITSUBA_VERSION))
        .unwrap_or(false)
}

fn query_sdk(python: PathBuf) -> Sdk {
    let out = Command::new(&python)
        .args(["-c", PROBE])
        .output()
        .unwrap_or_else(|e| panic!("lamina: cannot run {}: {e}", python.display()));
    if !out.status.success() {
        panic!(
            "lamina: {} cannot import mitsuba/drjit/nanobind:\n{}",
            python.display(),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 5, "lamina: unexpected SDK probe output: {text}");
    if lines[0] != MITSUBA_VERSION || lines[1] != DRJIT_VERSION {
        panic!(
            "lamina: the plugin ABI is tied to mitsuba {MITSUBA_VERSION} / drjit {DRJIT_VERSION}, \
             but {} has mitsuba {} / drjit {}",
            python.display(),
            lines[0],
            lines[1]
        );
    }
    Sdk { mitsuba: PathBuf::from(lines[2]), drjit: PathBuf::from(lines[3]), nanobind: PathBuf::from(lines[4]), python }
}

fn run(cmd: &mut Command, what: &str) {
    let status = cmd.status().unwrap_or_else(|e| panic!("lamina: {what} failed to start: {e}"));
    if !status.success() {
        panic!("lamina: {what} failed ({status})");
    }
}

/// `target/<profile>/mitsuba/plugins/<name>.so` are symbolic links to the
/// cdylib `deps/liblamina_mitsuba.so` that cargo links after this script has run
/// (`cargo test` refreshes `deps/` but does not copy the library up): one
/// library backs every plugin name (its `init_plugin` receives the name).
fn lay_out_plugin_folder() {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    // OUT_DIR = target/<profile>/build/<pkg>-<hash>/out
    let profile_dir = out.ancestors().nth(3).expect("OUT_DIR layout").to_path_buf();
    let plugins = profile_dir.join("mitsuba").join("plugins");
    std::fs::create_dir_all(&plugins).expect("create plugin folder");
    // Every model a scene can name: lamina's own table (all but `external`,
    // which stands for a BSDF of the host), as the shim registers them.
    let names = lamina_core::material::MODELS.iter().filter(|m| m.is_plugin()).map(|m| m.name);
    for name in names {
        let link = plugins.join(format!("{name}.so"));
        let _ = std::fs::remove_file(&link);
        std::os::unix::fs::symlink("../../deps/liblamina_mitsuba.so", &link).expect("plugin symlink");
    }
}
