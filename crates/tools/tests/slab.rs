//! The physical reference (`lamina slab`, issue #12): the slab built from
//! Mitsuba's geometry is checked against closed forms and against Mitsuba's
//! roughplastic, the random walk against the slab, and the default closed
//! form against the issue's targets.
//!
//! Every figure is a relative difference d to the slab with its standard
//! error se (replicates: independent seeds × the render's pixels; see
//! src/slab.rs). Renders are at reduced spp; each test states its tolerance
//! and why. Each test is one Python process; the file takes about 2-3 min on
//! two cores.

use lamina_tools::slab::{self, Options, Row, StackSpec};

fn opts(spp: u32, renderers: &[&str], measures: &[&str]) -> Options {
    Options {
        spp,
        renderers: renderers.iter().map(|s| s.to_string()).collect(),
        measures: measures.iter().map(|s| s.to_string()).collect(),
        ..Options::default()
    }
}

fn stacks(ids: &[&str]) -> Vec<StackSpec> {
    slab::select(&ids.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap()
}

fn show(rows: &[Row]) {
    eprint!("{}", slab::table(rows));
}

/// 2 E3(τ) = 2 ∫₀¹ μ exp(−τ/μ) dμ: the fraction of light leaving a white
/// Lambertian floor that crosses a non-scattering layer of optical depth τ
/// (midpoint rule, 20000 intervals: far below the render noise).
fn two_e3(tau: f64) -> f64 {
    let n = 20000;
    (0..n).map(|i| (i as f64 + 0.5) / n as f64).map(|mu| mu * (-tau / mu).exp()).sum::<f64>() * 2.0 / n as f64
}

/// The slab's geometry and media against closed forms.
/// - A perfect mirror (smoothconductor, η 0, k 1 → Mitsuba's conductor) has
///   albedo 1, 1 in the cap at the mirror direction and 0 in the cap 30°
///   off it: the envmap's orientation, the cap's radiance and the meter's
///   direction are right (an envmap mirrored in x would put the cap where the
///   mirror reflects black).
/// - An index-matched smooth interface (η 1 over η 1) with an absorbing
///   layer (τ = 0.5 per normal crossing) over a white Lambert: the albedo at
///   θo is exp(−τ/cos θo) · 2E3(τ). Within 4 se + 0.3 %: the medium is on
///   the right side of each rectangle and its σt · scale is τ / gap; the
///   0.3 % floor allows for Mitsuba's ray offsets, (1 + |p|) · 8.9e-5 of the
///   gap of 1 per crossing (at a gap of 0.001 they made this 11 % too bright:
///   see slab::GAP).
#[test]
fn slab_geometry_matches_closed_forms() {
    let mirror = StackSpec::new("mirror", "perfect mirror", r#"{"type": "smoothconductor"}"#);
    let absorber = StackSpec::new(
        "absorber",
        "index-matched absorbing layer over white Lambert",
        r#"{"type": "coating", "int_ior": 1.0, "ext_ior": 1.0, "sigma_a": 2.0, "thickness": 0.25,
            "base": {"type": "lambert", "reflectance": 1.0}}"#,
    );
    let o =
        Options { views: Some(vec![0.0, 60.0]), ..opts(8192, &["physical"], &["albedo", "lobe-mirror", "lobe-off"]) };
    let rows = slab::measure(&[mirror, absorber], &o).unwrap();
    show(&rows);
    for r in rows.iter().filter(|r| r.stack == "mirror") {
        let expect = if r.measure == "lobe-off" { 0.0 } else { 1.0 };
        assert!((r.slab.mean - expect).abs() < 1e-4, "mirror {} at {}: {:?}", r.measure, r.view, r.slab);
        // lamina's smoothconductor is the same mirror.
        let d = r.diff("physical").unwrap();
        assert!((d.stat.mean - expect).abs() < 1e-4, "lamina mirror {} at {}: {:?}", r.measure, r.view, d.stat);
    }
    for r in rows.iter().filter(|r| r.stack == "absorber" && r.measure == "albedo") {
        let tau = 0.5;
        let mu = (r.view as f64).to_radians().cos();
        let expect = (-tau / mu).exp() * two_e3(tau);
        let d = r.slab.mean / expect - 1.0;
        eprintln!(
            "absorber at {}: slab {:.5} ± {:.5}, closed form {expect:.5}, d {:+.2} %",
            r.view,
            r.slab.mean,
            r.slab.se,
            100.0 * d
        );
        assert!(d.abs() < 4.0 * r.slab.se / expect + 0.003, "absorber at {}: d {d}", r.view);
    }
}

/// The slab of one rough coat over Lambert is the material Mitsuba's
/// roughplastic (nonlinear) approximates: the doc measured albedo within
/// 0.5 % (GGX 0.2) and 1.3 % (GGX 0.5), η 1.5, ρ 0.8. Tolerance: |d| − 2 se
/// < 1.5 %, with se < 0.4 % so that the test has the power to see a 2.5 %
/// error. At the slab's default views (0, 45, 70, 80°: −0.4 to −0.8 %).
#[test]
fn slab_agrees_with_roughplastic() {
    let o = opts(4096, &["roughplastic"], &["albedo"]);
    let rows = slab::measure(&stacks(&["ggx0.2-lambert0.8", "ggx0.5-lambert0.8"]), &o).unwrap();
    show(&rows);
    assert_eq!(rows.len(), 2 * slab::DEFAULT_VIEWS.len());
    for r in &rows {
        let d = r.diff("roughplastic").expect("roughplastic applies to one rough coat over Lambert");
        assert!(d.se < 0.004, "{} {}: se {} too large to test", r.stack, r.view, d.se);
        assert!(
            d.rel.abs() - 2.0 * d.se < 0.015,
            "{} {}: roughplastic {:+.2} % ± {:.2} %",
            r.stack,
            r.view,
            100.0 * d.rel,
            100.0 * d.se
        );
    }
}

/// The walk (`mode = "reference"`, the unbiased random walk through the
/// stack) against the slab, on seven stacks: the plastic-like coat, a GGX
/// 0.5 coat over Lambert, an absorbing coat, the tinted two-layer stack, a
/// smooth coat over Lambert, a clear coat over rough gold and a rough coat
/// over rough copper; albedo and both lobe measures, views 0° and 60°.
///
/// Tolerance: |d| < 4 se + floor, se the combined standard error of the two
/// measurements (4 se: 27 rows × 7 stacks at 4 se expect no false alarm
/// from noise alone); the floor is 1 % for the albedo and 2 % for lobe
/// values, the walk's own bias: its conductor base sees lamina's RGB
/// Fresnel of the named metal where the slab's roughconductor uses
/// Mitsuba's, and the issue measured the walk within 0.9 % (Lambert) and
/// 2.5 % (gold) of the slab.
///
/// That the tolerance has teeth: the published closed form, measured in the
/// same runs, must fail it on the plastic-like stack.
#[test]
fn walk_agrees_with_the_slab() {
    let ids = [
        "plastic",
        "ggx0.5-lambert0.8",
        "ggx0.2-absorbing-lambert0.8",
        "tinted-two-layer",
        "smooth-lambert0.8",
        "coated-conductor",
        "rough-over-rough",
    ];
    let o = Options {
        views: Some(vec![0.0, 60.0]),
        walk_spp: Some(512),
        nsamples: 8,
        ..opts(2048, &["walk", "published"], slab::MEASURES)
    };
    let rows = slab::measure(&stacks(&ids), &o).unwrap();
    show(&rows);
    let tol = |r: &Row, se: f64| 4.0 * se + if r.measure == "albedo" { 0.01 } else { 0.02 };
    let mut bad = Vec::new();
    for r in &rows {
        let d = r.diff("walk").unwrap();
        if d.rel.is_finite() && d.rel.abs() >= tol(r, d.se) {
            bad.push(format!(
                "{} {} {}: walk {:+.2} % ± {:.2} %",
                r.stack,
                r.view,
                r.measure,
                100.0 * d.rel,
                100.0 * d.se
            ));
        }
    }
    assert!(bad.is_empty(), "the walk differs from the slab:\n{}", bad.join("\n"));
    let teeth = rows
        .iter()
        .filter(|r| r.stack == "plastic")
        .filter_map(|r| r.diff("published").map(|d| d.rel.abs() >= tol(r, d.se)))
        .any(|x| x);
    assert!(teeth, "the published form passes the walk's tolerance on the plastic-like stack");
}

/// Item 4 of the issue: the default closed form against the slab at a rough
/// coat (GGX 0.5, η 1.5) over a bright Lambert base (0.9). Targets: albedo
/// within 2 %, lobe values within 5 %, a miss when |d| − 2 se exceeds them
/// (se ≈ 0.2 % in albedo, 1 % to 1.5 % in lobe values at this spp).
#[test]
fn default_form_meets_the_targets_over_bright_lambert() {
    let rows = every_measure("ggx0.5-lambert0.9", 8192);
    check_targets(&rows);
}

/// Item 4 of the issue: the default closed form against the slab at a rough
/// coat (GGX 0.5) over a smooth conductor (gold). Glossy targets: albedo
/// within 5 %, lobe values within 10 %, beyond 2 se (se ≈ 0.2 % in albedo,
/// 0.2–0.5 % in the caps). Before a GGX coat's lobe over a mirror was
/// evaluated at a share of the interface's refraction shift
/// (`glossy_coat::shift_share`) the off cap at 70° missed, +12.1 ± 0.4 %
/// (docs/slab-f5fd546.txt), and the mirror cap there was −7.8 %; before
/// the base was traced under GGX coats of α ≥ 0.2 (`glossy_coat::TRACE_GGX`)
/// the off cap at 80° was +24.8 ± 0.4 %.
#[test]
fn default_form_meets_the_targets_over_a_smooth_conductor() {
    let rows = every_measure("ggx0.5-mirror", 8192);
    check_targets(&rows);
}

/// The default closed form against the slab at a rough coat over a rough
/// conductor (Beckmann 0.5, η 1.5, over Beckmann 0.5 copper): every measure
/// within the glossy targets (albedo 5 %, lobe 10 %) beyond 2 se at 0, 45,
/// 70 and 80° (se ≈ 0.2–0.3 % in albedo, 0.3–0.9 % in the caps at 4096 spp).
/// Before κ0 rose with a Beckmann base's roughness the albedo missed by
/// 14–16 %; before the compensation leaned forward in azimuth the mirror
/// caps at 45° and 70° missed by −13 % and the off cap at 70° by −17 %
/// (now +2.0, −3.2 and −1.3 %).
#[test]
fn default_form_meets_the_targets_over_a_rough_conductor() {
    let rows = every_measure("rough-over-rough", 4096);
    check_targets(&rows);
}

/// The default closed form's albedo against the slab at a rough GGX coat
/// over a rough GGX conductor (GGX 0.5, η 1.5, over GGX 0.5 copper, beyond
/// the built-in stacks): within the glossy target of 5 % beyond 2 se at 0,
/// 45 and 70° (se ≈ 0.3–0.4 % at 4096 spp). With κ0 = 0.35 for every GGX
/// base it missed by −7.8 / −9.1 / −7.9 %; now +2.3 / +1.4 / +1.7 %.
#[test]
fn default_form_meets_the_albedo_target_over_rough_ggx() {
    let json = r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.5, "int_ior": 1.5,
        "base": {"type": "torrancesparrow", "distribution": "ggx", "alpha": 0.5, "material": "Cu"}}"#;
    let stack = StackSpec::new("ggx0.5-copper0.5", "GGX 0.5 coat over GGX 0.5 copper", json);
    let o = Options { views: Some(vec![0.0, 45.0, 70.0]), ..opts(4096, &["physical"], &["albedo"]) };
    let rows = slab::measure(&[stack], &o).unwrap();
    show(&rows);
    assert_eq!(rows.len(), 3);
    check_targets(&rows);
}

/// The default closed form against the slab at a rough GGX coat over a
/// moderately rough GGX conductor (GGX 0.5, η 1.5, over GGX 0.2 copper):
/// every measure within the glossy targets (albedo 5 %, lobe 10 %) beyond
/// 2 se at 0, 45, 70 and 80° (se ≈ 0.3 % in albedo, 0.2–0.5 % in the caps
/// at 4096 spp). Before the widening was corrected for the base's roughness
/// (`glossy_fit::BASE`) its mirror caps were 13–18 % too dim (against the
/// walk, `cargo run --release --example glossy_grid -p lamina-core`); the
/// slab puts them at −3.9 / −5.9 / −6.3 % (docs/slab-glossy-283fdca.txt).
#[test]
fn default_form_meets_the_targets_over_moderately_rough_ggx() {
    let rows = every_measure("ggx0.5-copper0.2", 4096);
    check_targets(&rows);
}

/// A GGX coat over a *Beckmann* base (GGX 0.3, η 1.5, over Beckmann 0.2
/// copper): every target. Before the base-roughness correction was fitted
/// over a grey base and beyond halving the widening, its mirror caps were
/// −20 / −26 / −18 % (docs/slab-glossy-283fdca.txt); now −0.8 / −1.4 /
/// −5.0 %, the albedo at 0° +5.3 ± 0.2 % (inside the 5 % target by its
/// 2 se; docs/slab-14a7403.txt).
#[test]
fn default_form_meets_the_targets_over_a_beckmann_base() {
    let rows = every_measure("ggx0.3-copper-beckmann0.2", 4096);
    check_targets(&rows);
}

/// A Beckmann 0.4 / η 1.3 coat over a smooth aluminium mirror, where the
/// lobe is the coat's nearly Gaussian slopes refracted in and out
/// (`glossy_coat::mirror_mix`, its GGX share growing with the refraction's
/// tilt) at the interface's shifted directions (`glossy_coat::Inner::shifted`),
/// its ring energies those of the traced single scattering and the light
/// trapped by total internal reflection traced too
/// (`glossy_coat::Inner::ring`, `Inner::trapped`): with the GGX shape at
/// Snell's directions the mirror caps were −13.1 / −8.5 / −11.1 % at 0 /
/// 45 / 70° and the off caps +289 / +110 / +110 % (docs/slab-14a7403.txt);
/// with a share constant over the angle the off cap at 0° was +15.3 ±
/// 1.8 % (docs/slab-1276c39.txt); before the tracing the off cap at 70° was
/// +46.9 ± 1.6 % (docs/slab-a6b2318.txt), now +5.5 ± 1.0 %, and the 45°
/// one −11.7 ± 1.6 % before the azimuthal correction (docs/slab-c869f6e.txt),
/// now +1.4 ± 1.8 % (docs/slab-3f6dc39.txt). Every row.
#[test]
fn default_form_meets_the_targets_over_a_mirror_under_a_beckmann_coat() {
    let rows = every_measure("beckmann0.4-eta1.3-mirror", 4096);
    check_targets(&rows);
}

/// The traced mirror under a rough and a smooth Beckmann coat (0.6 over
/// gold, 0.2 over silver, η 1.5): every target at 0, 45, 70 and 80° (se ≈
/// 0.1–0.3 % in albedo and the mirror caps, 0.4–2.5 % in the off caps at
/// 4096 spp; the smooth coat's off cap at 0° is its dimmest, 0.003). With
/// the traced tables symmetrised as plain means of the two directions
/// (whose bins near the normal hold a path or none) and the direct lobe's
/// azimuth matched in its mean cosine alone, the rough coat's mirror cap at
/// 70° was +18.4 ± 0.2 % and the smooth coat's off cap at 0° −14.2 ± 1.8 %.
#[test]
fn default_form_meets_the_targets_over_mirrors_under_rough_and_smooth_beckmann_coats() {
    let rows = every_measure_of(&["beckmann0.6-mirror", "beckmann0.2-mirror"], 4096);
    check_targets(&rows);
}

/// A Beckmann 0.4 / η 1.3 coat over Beckmann 0.2 aluminium: at 70° the
/// lobe evaluated at Snell's directions was 11.8 % too dim in the mirror cap
/// (docs/slab-14a7403.txt); at the interface's shifted directions every
/// target held at 0, 45 and 70° but the mirror cap at 80°, +10.9 ± 0.3 %
/// (docs/slab-4bb7be4.txt). Traced (a rough base under a Beckmann coat,
/// stop 28): −1.7 ± 0.3 % there, every row (docs/slab-55d848d.txt).
#[test]
fn default_form_meets_the_targets_over_rough_aluminium_under_a_beckmann_coat() {
    let rows = every_measure("beckmann0.4-eta1.3-aluminium0.2", 4096);
    check_targets(&rows);
}

/// Rough coats over narrow Beckmann copper (Beckmann 0.1): a traced GGX 0.5
/// coat, whose peak at 0 and 45° was −21.3 / −21.9 % while the traced tables
/// measured a lobe with the base's roughness correction applied twice
/// (`glossy_coat::Inner::widening_row`), and a Beckmann 0.6 coat, whose off
/// caps were +16.0 / +15.9 / +24.7 / +31.1 % under the energy ratio before
/// rough bases under Beckmann coats were traced (stop 26, copper by its RGB
/// η and k; docs/layered.md). Every target at 0, 45, 70 and 80° (se ≈
/// 0.2–0.4 % in albedo, 0.2–0.6 % in the caps at 4096 spp).
#[test]
fn default_form_meets_the_targets_over_narrow_beckmann_copper_under_rough_coats() {
    let rows = every_measure_of(&["ggx0.5-copper-beckmann0.1", "beckmann0.6-copper-beckmann0.1"], 4096);
    check_targets(&rows);
}

/// A clear GGX 0.1 coat over the copper mirror and over GGX 0.05 copper
/// (traced), at grazing views: the light trapped by total internal
/// reflection leaves about the mirror direction after from two to dozens of
/// base bounces. With its colour the base's Fresnel to the power of the
/// mean bounce count (below the mean of the powers) and its azimuth a von
/// Mises law, the off caps at 80° were −12.9 ± 0.6 and −11.5 ± 0.5 % (4096
/// spp, copper by its RGB η and k; docs/layered.md, stop 29), and at 8192
/// spp with copper's spectral data −12.6 ± 0.4 and −10.8 ± 0.4 %. Every
/// target at 70 and 80° at 8192 spp (at 0 and 45° these lobes' off caps are
/// too faint to judge within the se bound of `check_targets`: se 2–3 % at
/// 4096 spp).
#[test]
fn default_form_meets_the_targets_at_grazing_over_copper_mirror_and_narrow_copper_under_a_clear_ggx_coat() {
    let o = Options { views: Some(vec![70.0, 80.0]), ..opts(8192, &["physical"], slab::MEASURES) };
    let rows = slab::measure(&stacks(&["ggx0.1-copper-mirror", "ggx0.1-copper0.05"]), &o).unwrap();
    show(&rows);
    assert_eq!(rows.len(), 12);
    check_targets(&rows);
}

/// A clear GGX 0.05 coat over Beckmann 0.3 copper (every target at 0, 45,
/// 70 and 80°, 4096 spp) and over the copper mirror (at 70 and 80°, 8192
/// spp; at 0 and 45° its off caps are too faint for `check_targets`'s se
/// bound, se 3–5 % at 4096 spp), traced since stop 29
/// (`glossy_coat::TRACE_GGX_NARROW`): untraced, the off caps at 70 / 80°
/// were −16.7 ± 1.0 / −14.7 ± 1.2 % and +34.6 ± 2.2 / +40.3 ± 1.3 %.
#[test]
fn default_form_meets_the_targets_under_a_clear_ggx_coat_over_the_copper_mirror_and_beckmann_copper() {
    let mut rows = every_measure("ggx0.05-copper-beckmann0.3", 4096);
    let o = Options { views: Some(vec![70.0, 80.0]), ..opts(8192, &["physical"], slab::MEASURES) };
    let mirror = slab::measure(&stacks(&["ggx0.05-copper-mirror"]), &o).unwrap();
    show(&mirror);
    assert_eq!(mirror.len(), 6);
    rows.extend(mirror);
    check_targets(&rows);
}

/// Absorbing layers (σa·d (0.6, 0.15, 0.05)) over GGX 0.2 copper, under a
/// traced GGX 0.2 coat and an untraced GGX 0.05 one (over a GGX base of
/// α 0.2 a GGX 0.05 coat is not traced, `glossy_coat::TRACE_GGX_NARROW`):
/// until stop 29 the
/// trapped light was absorbed by one diffuse round trip, whatever its
/// number of bounces, and the traced stack's albedo was +6.6 / +8.7 / +9.0
/// ± 0.3 % at 45 / 70 / 80° (the GGX 0.05 one's, untraced, +4.5 % at 45°). Every target
/// at 0, 45, 70 and 80° (se ≈ 0.2–0.3 % in albedo, 0.1–1.3 % in the caps at
/// 4096 spp).
#[test]
fn default_form_meets_the_targets_with_an_absorbing_layer_over_rough_copper() {
    let rows = every_measure_of(&["ggx0.2-absorbing-copper0.2", "ggx0.05-absorbing-copper0.2"], 4096);
    check_targets(&rows);
}

/// A clear GGX 0.1 coat over Beckmann 0.4 copper (untraced until stop 28,
/// when `glossy_coat::TRACE_GGX` came down to 0.1): every target at 0, 45, 70 and 80° (se
/// ≈ 0.2 % in albedo, 0.4–1.5 % in the caps at 4096 spp). While κ0 of a
/// Beckmann base under a GGX coat was GGX's (`glossy_coat::kappa0`), the
/// albedo was −12.0 / −12.5 / −10.2 / −6.1 ± 0.2 % and the off caps at 45,
/// 70 and 80° −18.6 / −18.7 / −13.6 % (copper by its RGB η and k).
#[test]
fn default_form_meets_the_targets_over_rough_beckmann_copper_under_a_clear_ggx_coat() {
    let rows = every_measure("ggx0.1-copper-beckmann0.4", 4096);
    check_targets(&rows);
}

/// Coats over coated metals (`adding::StackTrapped` and the way out by the
/// inside transmittance, stop 30): every target at 0, 45, 70 and 80° (se
/// ≈ 0.2–0.4 % in albedo, 0.1–1.6 % in the caps at 4096 spp). Before, the
/// two-coat copper stack's albedo was −6.6 / −6.9 ± 0.3 % at 45 / 70° (the
/// light the inner coat and the base send beyond the outer coat's escape
/// cone lost) and the rough GGX 0.5 one's every row +19 to +32 % (the way
/// out taken as the transmittance from outside). (The set's Beckmann
/// stack over aluminium, −17.5 → +0.4 % at 70°, is left to the full run:
/// its mirror cap at 70°, −10.7 ± 0.4 %, is inside the target only by its
/// 2 se.)
#[test]
fn default_form_meets_the_targets_over_coated_metals() {
    let rows = every_measure_of(&["ggx0.1-over-ggx0.3-copper0.2", "ggx0.5-over-absorbing-gold0.3"], 4096);
    check_targets(&rows);
}

/// A rough coat over a clear coat on a mirror: GGX 0.2 (1.5) over GGX 0.1
/// (1.8 in 1.5) over the copper mirror, its albedo and mirror caps at 45,
/// 70 and 80° (se ≈ 0.2–0.3 % at 4096 spp). The innermost coat's widening
/// by the coat above takes the angular shape of that coat's own law
/// (`glossy_coat::Above`, stop 31); with the shape of the inner coat's law
/// the mirror caps were +16.8 / +18.4 / +11.3 ± 0.3 %, now +2.2 / −0.5 /
/// +0.8 %. (The off cap at 80°, +18.4 ± 0.5 %, is still a miss: not
/// measured here; the stack is not in the set for it.)
#[test]
fn default_form_meets_the_mirror_caps_of_a_rough_coat_over_a_clear_coat_on_a_mirror() {
    let json = r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.5,
        "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.1, "int_ior": 1.8, "ext_ior": 1.5,
        "base": {"type": "smoothconductor", "material": "Cu"}}}"#;
    let spec = StackSpec::new("ggx0.2-over-ggx0.1-copper-mirror", "GGX 0.2 over GGX 0.1 over the copper mirror", json);
    let o = Options { views: Some(vec![45.0, 70.0, 80.0]), ..opts(4096, &["physical"], &["albedo", "lobe-mirror"]) };
    let rows = slab::measure(&[spec], &o).unwrap();
    show(&rows);
    assert_eq!(rows.len(), 6);
    check_targets(&rows);
}

/// The default form's rows of built-in stack `id` against the slab: every
/// measure at 0, 45, 70 and 80° (12 rows), printed.
fn every_measure(id: &str, spp: u32) -> Vec<Row> {
    every_measure_of(&[id], spp)
}

/// [`every_measure`] of several built-in stacks (12 rows each).
fn every_measure_of(ids: &[&str], spp: u32) -> Vec<Row> {
    let o = Options { views: Some(vec![0.0, 45.0, 70.0, 80.0]), ..opts(spp, &["physical"], slab::MEASURES) };
    let rows = slab::measure(&stacks(ids), &o).unwrap();
    show(&rows);
    assert_eq!(rows.len(), 12 * ids.len());
    rows
}

fn check_targets(rows: &[Row]) {
    assert!(!rows.is_empty());
    let misses: Vec<_> = rows
        .iter()
        .filter(|r| r.verdict() == Some(false))
        .map(|r| {
            let d = r.diff("physical").unwrap();
            format!(
                "{} {} {}: {:+.2} % ± {:.2} % (target {} %)",
                r.stack,
                r.view,
                r.measure,
                100.0 * d.rel,
                100.0 * d.se,
                100.0 * r.target
            )
        })
        .collect();
    assert!(misses.is_empty(), "the default closed form misses the issue's targets:\n{}", misses.join("\n"));
    for r in rows {
        let d = r.diff("physical").unwrap();
        assert!(d.se < r.target / 4.0, "{} {} {}: se {} too large to judge", r.stack, r.view, r.measure, d.se);
    }
}

/// Bad input is an error naming it, not a panic: an unknown stack id, a base
/// the slab cannot express, a renderer or measure that does not exist.
#[test]
fn bad_input_is_named() {
    let e = slab::select(&["no-such-stack".into()]).unwrap_err();
    assert!(e.contains("no-such-stack"), "{e}");
    let phong = StackSpec::new("p", "", r#"{"type": "roughcoating", "base": {"type": "phong"}}"#);
    let e = slab::measure(&[phong], &Options::default()).unwrap_err();
    assert!(e.contains("stack p") && e.contains("phong"), "{e}");
    let ok = stacks(&["plastic"]);
    let e = slab::measure(&ok, &opts(16, &["nope"], &["albedo"])).unwrap_err();
    assert!(e.contains("nope"), "{e}");
    let e = slab::measure(&ok, &opts(16, &["physical"], &["shine"])).unwrap_err();
    assert!(e.contains("shine"), "{e}");
}
