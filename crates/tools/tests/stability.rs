//! The short, seeded form of `lamina stability` (the long form runs 1e7
//! queries per family): over hard-case parameters and directions, no model
//! returns NaN, Inf or a negative value, and no sample has a zero pdf.
//! Weights above the bound are reported, not failed, where a model is known
//! to be unbounded: torrancesparrow with vcavity masking (sampled with Smith
//! visible normals, weight F·G_vcavity/G1(wi) grows without bound at grazing
//! incidence) or without visible-normal sampling (weight ∝ 1/cos θi), and the
//! coatings over such bases or in the published form; where the model itself
//! is unbounded (Ward's original and Dür forms at grazing incidence, Lafortune
//! with coefficients ≫ 1, Oren–Nayar's tan β term as both directions graze);
//! Lambert must stay ≤ 1.

use lamina_tools::stability::{families, sweep, WEIGHT_BOUND};

#[test]
fn sweeps_are_clean() {
    for family in families() {
        let c = sweep(family, 60_000, 7);
        eprintln!("{family}: {c:?}");
        assert!(c.clean(), "{family}: {c:?}");
        assert_eq!(c.queries, 60_000);
    }
    let l = sweep("lambert", 60_000, 8);
    assert!(l.max_weight <= 1.0 && l.weight_above_bound == 0, "{l:?} (bound {WEIGHT_BOUND})");
}

/// `lamina stability`'s default seed (1) drew a Lafortune material with an
/// empty lobe list, which the spectral conversion turned into a tabulated
/// spectrum: the sweep panicked on its own invalid description.
#[test]
fn default_seed_sweeps_run() {
    for family in families() {
        assert!(sweep(family, 100_000, 1).clean(), "{family}");
    }
}
