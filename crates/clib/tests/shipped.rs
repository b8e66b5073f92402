//! What the C library ships: `liblamina.so` needs no Mitsuba, Dr.Jit or C++
//! runtime (only the C runtime a Rust cdylib always needs) and exports the
//! functions of `include/lamina.h` and nothing else.

use object::read::elf::{Dyn, FileHeader};
use object::{Object, ObjectSymbol};
use std::path::PathBuf;

fn library() -> Vec<u8> {
    let path = std::env::current_exe().unwrap().parent().unwrap().join("liblamina.so");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn needs_only_the_c_runtime() {
    let data = library();
    let elf = object::elf::FileHeader64::<object::Endianness>::parse(&*data).expect("an ELF64 file");
    let endian = elf.endian().unwrap();
    let sections = elf.sections(endian, &*data).unwrap();
    let (dynamic, link) = sections.dynamic(endian, &*data).unwrap().expect("a dynamic section");
    let strings = sections.strings(endian, &*data, link).unwrap();
    let needed: Vec<String> = dynamic
        .iter()
        .filter(|d| d.tag32(endian) == Some(object::elf::DT_NEEDED))
        .map(|d| String::from_utf8_lossy(d.string(endian, strings).unwrap()).into_owned())
        .collect();
    // The C runtime of glibc and the unwinder every Rust cdylib links.
    const ALLOWED: [&str; 7] =
        ["libc.so", "libm.so", "libgcc_s.so", "ld-linux", "libpthread.so", "libdl.so", "librt.so"];
    for lib in &needed {
        assert!(ALLOWED.iter().any(|a| lib.starts_with(a)), "liblamina.so needs {lib} (all: {needed:?})");
    }
    assert!(needed.iter().any(|l| l.starts_with("libc.so")), "no libc among {needed:?}: not the right file?");
}

#[test]
fn exports_the_header_and_nothing_else() {
    let data = library();
    let file = object::File::parse(&*data).unwrap();
    let mut exported: Vec<String> = file
        .dynamic_symbols()
        .filter(|s| s.is_definition() && s.is_global())
        .map(|s| s.name().unwrap().to_string())
        .collect();
    exported.sort();
    let header = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("include/lamina.h")).unwrap();
    // Every function declaration of the header: `<type> lamina_name(`.
    let mut declared: Vec<String> = header
        .split('(')
        .filter_map(|before| {
            let name = before.rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).next()?;
            name.starts_with("lamina_").then(|| name.to_string())
        })
        .collect();
    declared.sort();
    declared.dedup();
    assert!(declared.len() >= 17, "found only {declared:?} in lamina.h");
    assert_eq!(exported, declared, "liblamina.so's exports differ from lamina.h's functions");
}
