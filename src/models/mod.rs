//! One file per reflectance model, each opening with its formula, source and
//! measured status.

pub mod coating;
pub mod external;
pub mod lambert;
pub mod torrance_sparrow;

pub use lambert::Lambert;
pub use torrance_sparrow::{FresnelTerm, Masking, TorranceSparrow};
