//! include/lamina.h must be exactly what cbindgen generates from src/lib.rs.
//! Run with LAMINA_BLESS=1 to rewrite the header after changing the ABI.

use std::path::Path;

#[test]
fn header_matches_rust_side() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(root.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(root.join("src/lib.rs"))
        .generate()
        .expect("cbindgen parses src/lib.rs")
        .write(&mut generated);
    let generated = String::from_utf8(generated).unwrap();
    let path = root.join("include/lamina.h");
    if std::env::var_os("LAMINA_BLESS").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).expect("include/lamina.h");
    assert!(
        committed == generated,
        "include/lamina.h drifted from src/lib.rs; rerun with LAMINA_BLESS=1 and review the diff"
    );
}
