//! The README stays true: its model table is the generated one, and its
//! Python ctypes example runs and prints what its comments say.

use std::path::Path;

fn readme() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md")).unwrap()
}

fn between<'a>(text: &'a str, begin: &str, end: &str) -> &'a str {
    let b = text.find(begin).unwrap_or_else(|| panic!("README lacks {begin}")) + begin.len();
    let e = text[b..].find(end).unwrap_or_else(|| panic!("README lacks {end}")) + b;
    &text[b..e]
}

#[test]
fn model_table_matches_the_code() {
    let text = readme();
    let table = between(&text, "<!-- models:begin -->", "<!-- models:end -->");
    assert_eq!(
        table.trim(),
        lamina_core::material::fields_markdown().trim(),
        "README model table drifted: paste the output of `cargo run --release -- models`"
    );
}

#[test]
fn ctypes_example_runs() {
    let text = readme();
    let block = between(&text, "<!-- ctypes:begin -->", "<!-- ctypes:end -->");
    let code = between(block, "```python\n", "```");
    let lib = std::env::current_exe().unwrap().parent().unwrap().join("liblamina.so");
    let out =
        std::process::Command::new(lamina_tools::host::mitsuba_python()).arg("-c").arg(code).arg(&lib).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "[0.05093, 0.127324, 0.203718]");
    assert_eq!(lines[1], "2 'albedo': unknown field of \"lambert\" (fields: reflectance)");
}
