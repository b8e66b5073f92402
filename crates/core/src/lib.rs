//! lamina-core: physically based BSDFs in pure Rust — the lecture's
//! reflectance models, the Weidlich–Wilkie layered stack (closed forms and
//! the random walk) and JSON material descriptions. No C++, no Mitsuba: the C
//! library (`lamina`, crates/clib), the Mitsuba plugin (crates/mitsuba) and
//! the tools (crates/tools) are built on it.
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
//! - Spectra carry up to four channels ([`Spectrum`](spectrum::Spectrum)); RGB uses the first three.

pub mod bsdf;
pub mod frame;
pub mod fresnel;
pub mod fuzz;
pub mod gaussian;
pub mod ior;
pub mod lobe;
pub mod material;
pub mod microfacet;
pub mod models;
pub(crate) mod par;
pub mod spectrum;
#[doc(hidden)]
pub mod testkit;
pub mod warp;
