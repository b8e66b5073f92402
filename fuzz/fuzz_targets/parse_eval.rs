//! Parameter parsing plus eval, pdf, eval_pdf and sample on whatever parses:
//! the body, its input layout and what it asserts are in `lamina_core::fuzz`
//! (shared with the stable smoke runner `tests/fuzz_smoke.rs`).
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| lamina_core::fuzz::parse_eval(data));
