//! The documentation stays true: the model table in docs/models.md is the
//! generated one, and the Python ctypes example in docs/c-abi.md runs and
//! prints what its comments say.

use std::path::Path;

fn doc(path: &str) -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(path))
        .unwrap_or_else(|e| panic!("cannot read {path}: {e}"))
}

fn between<'a>(file: &str, text: &'a str, begin: &str, end: &str) -> &'a str {
    let b = text.find(begin).unwrap_or_else(|| panic!("{file} lacks {begin}")) + begin.len();
    let e = text[b..].find(end).unwrap_or_else(|| panic!("{file} lacks {end}")) + b;
    &text[b..e]
}

#[test]
fn model_table_matches_the_code() {
    let file = "docs/models.md";
    let text = doc(file);
    let table = between(file, &text, "<!-- models:begin -->", "<!-- models:end -->");
    assert_eq!(
        table.trim(),
        lamina_core::material::fields_markdown().trim(),
        "{file} model table drifted: paste the output of `cargo run --release -- models`"
    );
}

#[test]
fn ctypes_example_runs() {
    let file = "docs/c-abi.md";
    let text = doc(file);
    let block = between(file, &text, "<!-- ctypes:begin -->", "<!-- ctypes:end -->");
    let code = between(file, block, "```python\n", "```");
    let lib = std::env::current_exe().unwrap().parent().unwrap().join("liblamina.so");
    let out = std::process::Command::new(lamina_tools::host::mitsuba_python())
        .arg("-c")
        .arg(code)
        .arg(&lib)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines[0], "[0.05093, 0.127324, 0.203718]");
    assert_eq!(lines[1], "2 'albedo': unknown field of \"lambert\" (fields: reflectance)");
}
