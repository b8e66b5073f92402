//! One file per reflectance model, each opening with its formula, source and
//! measured status.

pub mod adding;
pub mod coat_lambert;
pub mod coating;
pub mod external;
pub mod glossy_coat;
pub mod glossy_fit;
pub mod lafortune;
pub mod lambert;
pub mod oren_nayar;
pub mod phong;
pub mod random_walk;
pub mod smooth;
pub mod strauss;
pub mod torrance_sparrow;
pub mod ward;

pub use lafortune::{Lafortune, LafortuneLobe};
pub use lambert::Lambert;
pub use oren_nayar::{OrenNayar, OrenNayarForm};
pub use phong::{Phong, PhongLobe};
pub use smooth::{SmoothConductor, SmoothDielectric};
pub use strauss::Strauss;
pub use torrance_sparrow::{FresnelTerm, Masking, TorranceSparrow};
pub use ward::{Ward, WardNormalization};
