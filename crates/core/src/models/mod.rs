//! One file per reflectance model, each opening with its formula, source and
//! measured status, and ending with its material description: its fields
//! declared once, its parser and its binding (see docs/architecture.md,
//! "Adding a model"). The registry below lists them.

pub mod adding;
pub mod coat2_lambert;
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
pub(crate) mod stack;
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

use crate::gaussian::Gaussian;
use crate::microfacet::{Beckmann, Ggx};

// The registry: every model, one line each, in the order of `MODELS` (the
// docs' table, the C ABI's model indices). `Variant(its description) =>
// its bound form(s);` for a single model, `(declaration);` for one whose
// parser builds the stack or the host's BSDF. See `material::registry`.
crate::material::registry::registry! {
    Lambert(lambert::LambertDesc) => Lambert(Lambert);
    TorranceSparrow(torrance_sparrow::TorranceSparrowDesc) =>
        TsBeckmann(TorranceSparrow<Beckmann>), TsGgx(TorranceSparrow<Ggx>), TsGaussian(TorranceSparrow<Gaussian>);
    (stack::RoughCoating);
    (external::External);
    Phong(phong::PhongDesc) => Phong(Phong);
    Ward(ward::WardDesc) => Ward(Ward);
    Lafortune(lafortune::LafortuneDesc) => Lafortune(Lafortune);
    Strauss(strauss::StraussDesc) => Strauss(Strauss);
    OrenNayar(oren_nayar::OrenNayarDesc) => OrenNayar(OrenNayar);
    SmoothConductor(smooth::SmoothConductorDesc) => SmoothConductor(SmoothConductor);
    SmoothDielectric(smooth::SmoothDielectricDesc) => SmoothDielectric(SmoothDielectric);
    (stack::SmoothCoating);
}
