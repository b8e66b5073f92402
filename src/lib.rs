//! lamina: physically based BSDFs with a C ABI, Mitsuba 3 plugins and a
//! conformance harness.
//!
//! # Conventions (used by every model, the C ABI and the shim)
//! - Directions live in the local shading frame: z is the normal, both
//!   directions point away from the surface. `wi` is the direction towards the
//!   viewer or previous path vertex (Mitsuba's `si.wi`), `wo` the other one
//!   (Mitsuba's `bs.wo`).
//! - `eval` returns f(wi, wo) · |cos θo| (the cosine is included).
//! - `pdf` is a density in solid angle over `wo`.
//! - `sample` returns `None` on failure, otherwise the direction, its pdf, the
//!   weight f · |cos θo| / pdf, the sampled lobe and the relative IOR `eta`
//!   along the path (1 for reflection).
//! - Spectra carry up to four channels ([`Spectrum`]); RGB uses the first three.

pub mod bench;
pub mod bsdf;
pub mod capi;
pub mod ffi;
pub mod frame;
pub mod fresnel;
pub mod fuzz;
pub mod gaussian;
pub mod harness;
pub mod host;
pub mod ior;
pub mod material;
pub mod microfacet;
pub mod models;
pub mod plot;
pub mod precision;
pub mod render;
pub mod report;
pub mod slab;
pub mod spectrum;
pub mod stability;
pub mod warp;
