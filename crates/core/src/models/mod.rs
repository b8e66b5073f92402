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
use std::sync::{Arc, Mutex, Weak};

/// What live materials hold of one kind of table, by what it depends on.
pub(crate) type Live<K, V> = Vec<(K, Weak<V>)>;

/// The tables of `key`, built by `build` only when no live material holds
/// them already (Mitsuba rebuilds a material whenever a parameter changes,
/// and a scene's materials alike share one build). Entries are weak, so the
/// tables go with the last material that holds them; a build of nothing
/// (None) is not kept. Built outside the lock, so that other materials'
/// builds go on meanwhile; a poisoned lock builds without sharing.
pub(crate) fn shared<K: PartialEq, V>(
    live: &Mutex<Live<K, V>>,
    key: K,
    build: impl FnOnce() -> Option<V>,
) -> Option<Arc<V>> {
    let find = |live: &Live<K, V>| live.iter().find(|(k, _)| *k == key).and_then(|(_, w)| w.upgrade());
    if let Some(a) = live.lock().ok().and_then(|live| find(&live)) {
        return Some(a);
    }
    let a = Arc::new(build()?);
    if let Ok(mut live) = live.lock() {
        if let Some(b) = find(&live) {
            return Some(b); // another thread built the same tables meanwhile
        }
        live.retain(|(_, w)| w.strong_count() > 0);
        live.push((key, Arc::downgrade(&a)));
    }
    Some(a)
}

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
