//! The C ABI from the foreign side: tests/c/abi_test.c is compiled with the
//! system C compiler (through the cc crate), linked against liblamina.so and
//! run. It checks the error paths, the batched forms, a coat over a BSDF
//! written in C (external callbacks) and one handle shared by eight threads
//! itself; its printed values (four materials, the last a three-layer stack)
//! are compared here with the Rust
//! API (bit for bit: the same code) and with the Mitsuba plugin of the same
//! material (to 1e-6 relative: the plugin reaches the model through the same
//! ABI, with parameters passed as slots).

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
use lamina_tools::host::MitsubaBsdf;
use std::path::PathBuf;
use std::process::Command;

const MATERIALS: [(&str, &str); 4] = [
    (
        r#"{"type": "lambert", "reflectance": [0.2, 0.5, 0.8]}"#,
        r#"<bsdf type="lambert"><rgb name="reflectance" value="0.2, 0.5, 0.8"/></bsdf>"#,
    ),
    (
        r#"{"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.3, "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]}"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="ggx"/><float name="alpha" value="0.3"/><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/></bsdf>"#,
    ),
    (
        r#"{"type": "torrancesparrow", "distribution": "beckmann", "alpha_u": 0.1, "alpha_v": 0.4, "masking": "vcavity", "int_ior": 1.5}"#,
        r#"<bsdf type="torrancesparrow"><string name="distribution" value="beckmann"/><float name="alpha_u" value="0.1"/><float name="alpha_v" value="0.4"/><string name="masking" value="vcavity"/><float name="int_ior" value="1.5"/></bsdf>"#,
    ),
    (
        r#"{"type": "roughcoating", "alpha": 0.05, "distribution": "ggx", "base": {"type": "roughcoating", "alpha": 0.3, "int_ior": 1.7, "ext_ior": 1.5046, "sigma_a": [0.2, 0.5, 1.0], "base": {"type": "torrancesparrow", "alpha": 0.2, "eta": [0.2, 0.9, 1.1], "k": [3.9, 2.4, 2.2]}}}"#,
        r#"<bsdf type="roughcoating"><float name="alpha" value="0.05"/><string name="distribution" value="ggx"/><bsdf type="roughcoating"><float name="alpha" value="0.3"/><float name="int_ior" value="1.7"/><float name="ext_ior" value="1.5046"/><rgb name="sigma_a" value="0.2, 0.5, 1.0"/><bsdf type="torrancesparrow"><float name="alpha" value="0.2"/><rgb name="eta" value="0.2, 0.9, 1.1"/><rgb name="k" value="3.9, 2.4, 2.2"/></bsdf></bsdf></bsdf>"#,
    ),
];

fn build_c_program() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let deps = std::env::current_exe().unwrap().parent().unwrap().to_path_buf();
    assert!(deps.join("liblamina.so").exists(), "liblamina.so not next to the test binary");
    let out_dir = deps.join("c_abi_test");
    std::fs::create_dir_all(&out_dir).unwrap();
    let exe = out_dir.join("abi_test");
    let compiler = cc::Build::new()
        .cargo_metadata(false)
        .target(env!("LAMINA_TARGET"))
        .host(env!("LAMINA_TARGET"))
        .opt_level(1)
        .get_compiler();
    let mut cmd = compiler.to_command();
    cmd.arg("-std=c99")
        .arg("-Wall")
        .arg("-Wextra")
        .arg("-Werror")
        .arg("-pedantic")
        .arg("-I")
        .arg(root.join("../clib/include"))
        .arg(root.join("../clib/tests/c/abi_test.c"))
        .arg("-o")
        .arg(&exe)
        .arg(format!("-L{}", deps.display()))
        .arg("-llamina")
        .arg(format!("-Wl,-rpath,{}", deps.display()))
        .arg("-lpthread")
        .arg("-lm");
    let out = cmd.output().expect("run the C compiler");
    assert!(out.status.success(), "compiling abi_test.c failed:\n{}", String::from_utf8_lossy(&out.stderr));
    exe
}

fn rel(a: f32, b: f32) -> f32 {
    (a - b).abs() / b.abs().max(1e-6)
}

#[test]
fn c_program_agrees_with_rust_and_mitsuba() {
    let exe = build_c_program();
    let out = Command::new(&exe).output().expect("run abi_test");
    let stdout = String::from_utf8_lossy(&out.stdout);
    for line in stdout.lines().filter(|l| l.starts_with("FAIL")) {
        eprintln!("{line}");
    }
    assert!(out.status.success(), "abi_test failed:\n{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("checks passed"));

    let rust: Vec<Material> = MATERIALS.iter().map(|(j, _)| Material::from_json(j, ColorMode::Rgb).unwrap()).collect();
    let mitsuba: Vec<MitsubaBsdf> =
        MATERIALS.iter().map(|(_, x)| MitsubaBsdf::load("scalar_rgb", x).unwrap()).collect();
    let ctx = Context::default();
    let (mut evals, mut samples) = (0, 0);
    for line in stdout.lines().filter_map(|l| l.strip_prefix("value ")) {
        let f: Vec<&str> = line.split_whitespace().collect();
        let m: usize = f[1].parse().unwrap();
        let n = |i: usize| -> f32 { f[i].parse().unwrap() };
        let wi = Vec3::new(n(2), n(3), n(4));
        match f[0] {
            "eval" => {
                let wo = Vec3::new(n(5), n(6), n(7));
                let c_value = Vec3::new(n(8), n(9), n(10));
                let (v, p) = rust[m].eval_pdf(&ctx, &Query::RGB, wi, wo);
                assert_eq!((c_value, n(11)), (v.truncate(), p), "C vs Rust, material {m}, wi {wi} wo {wo}");
                let (mv, mp) = mitsuba[m].eval_pdf(&ctx, wi, wo, Vec4::ZERO).unwrap();
                for c in 0..3 {
                    assert!(rel(c_value[c], mv[c]) < 1e-6, "C vs Mitsuba plugin, material {m}: {c_value} vs {mv}");
                }
                assert!(rel(n(11), mp) < 1e-6, "pdf: C {} vs Mitsuba {mp}", n(11));
                evals += 1;
            }
            "sample" => {
                let (u1, u2) = (n(5), Vec2::new(n(6), n(7)));
                let s = rust[m].sample(&ctx, &Query::RGB, wi, u1, u2);
                let (wo, pdf) = (Vec3::new(n(8), n(9), n(10)), n(11));
                match s {
                    Some(s) => {
                        assert_eq!((s.wo, s.pdf, s.weight.truncate()), (wo, pdf, Vec3::new(n(12), n(13), n(14))));
                    }
                    None => assert_eq!(pdf, 0.0),
                }
                let ms = mitsuba[m].sample(&ctx, wi, u1, u2, Vec4::ZERO).unwrap();
                assert!(
                    rel(ms.pdf, pdf) < 1e-6 && (Vec3::new(ms.wo.x, ms.wo.y, ms.wo.z) - wo).length() < 1e-6
                        || (ms.pdf == 0.0 && pdf == 0.0),
                    "sample: C ({wo}, {pdf}) vs Mitsuba plugin ({:?}, {})",
                    ms.wo,
                    ms.pdf
                );
                samples += 1;
            }
            other => panic!("unknown line kind {other}"),
        }
    }
    assert_eq!((evals, samples), (4 * 20, 4 * 16), "every printed value was compared");
}
