//! lamina-tools: the `lamina` command's library — the conformance harness
//! (`check`), the report, `bench`, `slab`, `stability` and the f64 precision
//! reference — and the harness's embedded Mitsuba host (the cxx bridge
//! [`ffi`], safe in [`host`]). The models come from `lamina_core`.

pub mod bench;
pub mod ffi;
pub mod harness;
pub mod host;
pub mod plot;
pub mod precision;
pub mod render;
pub mod report;
pub mod slab;
pub mod stability;
