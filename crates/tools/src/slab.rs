//! `lamina slab`: the physical reference of a layered material (issue #12).
//!
//! A stack given as lamina's JSON material (`roughcoating` / `coating` over a
//! `lambert`, `torrancesparrow` or `smoothconductor` base, any depth) is built
//! from Mitsuba's own geometry: one rectangle (scaled [`EXTENT`], normal +y)
//! per interface, [`GAP`] apart, the top one carrying `roughdielectric` (or
//! `dielectric` when α = 0) with the coat's IORs, distribution and α, an
//! absorbing `homogeneous` medium (albedo 0) between interfaces where the
//! coat absorbs (σt · scale = τ / gap, τ = σa · thickness the optical depth
//! per normal crossing; `volpath` then, else `path`; max depth 256, Russian
//! roulette from depth 64), and the bottom one carrying the base as a
//! Mitsuba BSDF (`diffuse`, `roughconductor`, `conductor`). The same
//! measurement scene then holds, instead, one rectangle with the lamina
//! plugin in each of its forms (the default `physical`, `lossless`,
//! `published`), the random walk (`mode = "reference"`) and, for one rough
//! coat over Lambert without absorption, Mitsuba's `roughplastic`
//! (`nonlinear` true).
//!
//! Measured by a radiancemeter a little above the surface along wo looking
//! along −wo (a batch of [`PIXELS`] identical meters, one pixel each, so the
//! cores share a render and every pixel is an independent replicate):
//! - `albedo`: under a constant environment of radiance 1, the directional
//!   albedo at wo;
//! - `lobe-mirror`, `lobe-off`: under an environment black but for a cap of
//!   radiance 1 and half-angle `cap_deg` (default 10°), centred at the mirror
//!   direction of the view or `offset_deg` (30°) from it towards the normal,
//!   the integral of f·cos over the cap (a mirror of reflectance F gives F).
//!
//! Every renderer is rendered with the same seeds and spp; a replicate is one
//! (seed, pixel) pair, its value the mean of R, G and B; the mean and its
//! standard error are over the replicates. A renderer's relative difference
//! to the slab, d = m / m_slab − 1, has the standard error
//! sqrt(se² + (m · se_slab / m_slab)²) / m_slab (independent renders). The
//! targets of the issue: over a Lambert base, albedo within 2 % and lobe
//! values within 5 %; over glossy bases, 5 % and 10 %; a miss counts when
//! |d| − 2 se exceeds the target.
//!
//! The renders run in one Python process (`src/slab.py`, embedded) with the
//! SDK of the build ([`crate::host::mitsuba_python`]) and the plugin folder
//! of the build ([`crate::host::plugin_dir`]).

use serde_json::{json, Map, Value};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Distance between neighbouring interfaces of the slab. Not 0.001: Mitsuba
/// (float32) starts every continued ray (1 + max|p|) · 8.9e-5 off the
/// surface along its normal, so each crossing of a layer 0.001 thick sees
/// 9 % less of it, and an absorbing layer of optical depth 0.5 over a white
/// Lambert rendered 11 % too bright (measured; at gap 1 it agrees with the
/// closed form to 0.02 %, tests/slab.rs). Scaling the whole slab changes
/// nothing else: the material is laterally uniform under distant light.
pub const GAP: f64 = 1.0;
/// Scale of the rectangles (half-width): [`GAP`] × 1e6, so that no path
/// walks off the edge.
pub const EXTENT: f64 = 1e6;
/// Identical radiancemeters per render (independent pixels): more
/// replicates at the same cost give a steadier standard error (with 8
/// replicates, a near-smooth coat's off-cap value once came out 3.6 % high
/// at 1.2 % se; 32 times the samples put it back within 1 se).
pub const PIXELS: u32 = 8;
/// The measures, in table order.
pub const MEASURES: &[&str] = &["albedo", "lobe-mirror", "lobe-off"];
/// The lamina renderers, in table order, beside the slab.
pub const RENDERERS: &[&str] = &["physical", "lossless", "published", "walk", "roughplastic"];

const PY: &str = include_str!("slab.py");

/// A stack to measure: lamina's JSON material and, optionally, its own views.
#[derive(Clone, Debug)]
pub struct StackSpec {
    pub id: String,
    pub title: String,
    pub json: String,
    /// Views (degrees) used unless [`Options::views`] is given.
    pub views: Option<Vec<f32>>,
}

impl StackSpec {
    pub fn new(id: &str, title: &str, json: &str) -> Self {
        Self { id: id.into(), title: title.into(), json: json.into(), views: None }
    }
}

fn coat(distribution: &str, alpha: f64, ior: f64, base: Value) -> Value {
    json!({"type": "roughcoating", "distribution": distribution, "alpha": alpha, "int_ior": ior, "base": base})
}

fn lambert(r: Value) -> Value {
    json!({"type": "lambert", "reflectance": r})
}

fn rough_metal(material: &str, alpha: f64) -> Value {
    json!({"type": "torrancesparrow", "distribution": "ggx", "alpha": alpha, "material": material})
}

/// The built-in stacks: every stack of `lamina bench` (same ids) and the
/// issue's families.
pub fn builtin() -> Vec<StackSpec> {
    let mut v: Vec<StackSpec> = crate::bench::STACKS
        .iter()
        .map(|s| StackSpec {
            id: s.id.into(),
            title: s.title.into(),
            json: s.json.into(),
            // The bench's grazing stack is measured at 75-88°; the slab's
            // views stop at the issue's 80°.
            views: (s.id == "grazing").then(|| vec![75.0, 80.0]),
        })
        .collect();
    let mut add = |id: &str, title: &str, m: Value| v.push(StackSpec::new(id, title, &m.to_string()));
    let w8 = || lambert(json!(0.8));
    add("ggx0.2-lambert0.8", "GGX 0.2 coat, η 1.5, over Lambert 0.8", coat("ggx", 0.2, 1.5, w8()));
    add("ggx0.5-lambert0.8", "GGX 0.5 coat, η 1.5, over Lambert 0.8", coat("ggx", 0.5, 1.5, w8()));
    add("ggx0.5-lambert0.9", "GGX 0.5 coat, η 1.5, over Lambert 0.9", coat("ggx", 0.5, 1.5, lambert(json!(0.9))));
    add("ggx0.6-lambert0.8", "GGX 0.6 coat, η 1.5, over Lambert 0.8", coat("ggx", 0.6, 1.5, w8()));
    for a in [0.05, 0.3, 0.6] {
        add(
            &format!("beckmann{a}-lambert0.8"),
            &format!("Beckmann {a} coat, η 1.5, over Lambert 0.8"),
            coat("beckmann", a, 1.5, w8()),
        );
    }
    for eta in [1.3, 2.0] {
        add(
            &format!("ggx0.3-eta{eta:.1}-lambert0.8"),
            &format!("GGX 0.3 coat, η {eta}, over Lambert 0.8"),
            coat("ggx", 0.3, eta, w8()),
        );
    }
    add(
        "ggx0.3-lambert-coloured",
        "GGX 0.3 coat, η 1.5, over Lambert (0.9, 0.5, 0.1)",
        coat("ggx", 0.3, 1.5, lambert(json!([0.9, 0.5, 0.1]))),
    );
    for r in [0.2, 0.9] {
        add(
            &format!("ggx0.3-lambert{r}"),
            &format!("GGX 0.3 coat, η 1.5, over Lambert {r}"),
            coat("ggx", 0.3, 1.5, lambert(json!(r))),
        );
    }
    add(
        "smooth-lambert0.8",
        "smooth coat, η 1.5, over Lambert 0.8",
        json!({"type": "coating", "int_ior": 1.5, "base": w8()}),
    );
    let mut absorbing = coat("ggx", 0.2, 1.5, w8());
    absorbing["sigma_a"] = json!([1.2, 0.3, 0.1]);
    absorbing["thickness"] = json!(0.5);
    add("ggx0.2-absorbing-lambert0.8", "GGX 0.2 coat, η 1.5, σa·d (0.6, 0.15, 0.05), over Lambert 0.8", absorbing);
    let mut inner = coat("ggx", 0.3, 1.7, lambert(json!(0.5)));
    inner["ext_ior"] = json!(1.5);
    add(
        "two-layer-lambert0.5",
        "GGX 0.1 coat (1.5) over a GGX 0.3 coat (1.7) over Lambert 0.5",
        coat("ggx", 0.1, 1.5, inner),
    );
    for (m, name) in [("Au", "gold"), ("Cu", "copper"), ("Ag", "silver"), ("Al", "aluminium")] {
        add(
            &format!("ggx0.1-{name}0.3"),
            &format!("GGX 0.1 coat, η 1.5, over GGX 0.3 {name} ({m})"),
            coat("ggx", 0.1, 1.5, rough_metal(m, 0.3)),
        );
    }
    add(
        "ggx0.3-copper0.1",
        "GGX 0.3 coat, η 1.5, over GGX 0.1 copper (Cu)",
        coat("ggx", 0.3, 1.5, rough_metal("Cu", 0.1)),
    );
    let mirror = |m: &str| json!({"type": "smoothconductor", "material": m});
    // A clear GGX 0.1 coat over the copper mirror and over narrow GGX 0.05
    // copper: traced, their off caps at 80° were −12.9 / −11.5 % while the
    // trapped light's colour was the base's Fresnel to the power of its
    // mean number of bounces and its azimuth a von Mises law (stop 29;
    // docs/layered.md).
    add(
        "ggx0.1-copper-mirror",
        "GGX 0.1 coat, η 1.5, over a smooth conductor (copper, Cu)",
        coat("ggx", 0.1, 1.5, mirror("Cu")),
    );
    add(
        "ggx0.1-copper0.05",
        "GGX 0.1 coat, η 1.5, over GGX 0.05 copper (Cu)",
        coat("ggx", 0.1, 1.5, rough_metal("Cu", 0.05)),
    );
    // Absorbing layers over a glossy base under GGX 0.2 and GGX 0.05 coats
    // (the first traced, the second not: `glossy_coat::TRACE_GGX_NARROW`
    // leaves GGX bases rougher than 0.1 out): the trapped light's
    // round trips after the first were not absorbed (the first one's albedo
    // at 80° +9.0 %; stop 29).
    for a in [0.2, 0.05] {
        let mut absorbing = coat("ggx", a, 1.5, rough_metal("Cu", 0.2));
        absorbing["sigma_a"] = json!([1.2, 0.3, 0.1]);
        absorbing["thickness"] = json!(0.5);
        add(
            &format!("ggx{a}-absorbing-copper0.2"),
            &format!("GGX {a} coat, η 1.5, σa·d (0.6, 0.15, 0.05), over GGX 0.2 copper (Cu)"),
            absorbing,
        );
    }
    // Rough coats over rough conductors and Beckmann coats over glossy bases
    // (issue #12's grid beyond the bench's stacks).
    for b in [0.2, 0.3] {
        add(
            &format!("ggx0.5-copper{b}"),
            &format!("GGX 0.5 coat, η 1.5, over GGX {b} copper (Cu)"),
            coat("ggx", 0.5, 1.5, rough_metal("Cu", b)),
        );
    }
    let beckmann_metal = |m: &str, a: f64| {
        let mut v = rough_metal(m, a);
        v["distribution"] = json!("beckmann");
        v
    };
    // Coats over rough Beckmann copper: a GGX 0.1 coat over Beckmann 0.4
    // missed 6 of its 12 rows until κ0 followed the base's distribution
    // (stop 26); rough GGX 0.5 and Beckmann 0.6 coats over narrow Beckmann
    // 0.1, the peak at 0° −21 % and the off caps +16 to +31 % until the
    // traced tables measured the lobe they correct and rough bases under
    // Beckmann coats were traced (stop 28; docs/layered.md).
    for (d, name, a, b) in [
        ("ggx", "GGX", 0.3, 0.2),
        ("ggx", "GGX", 0.1, 0.4),
        ("ggx", "GGX", 0.5, 0.1),
        ("beckmann", "Beckmann", 0.6, 0.1),
    ] {
        add(
            &format!("{d}{a}-copper-beckmann{b}"),
            &format!("{name} {a} coat, η 1.5, over Beckmann {b} copper (Cu)"),
            coat(d, a, 1.5, beckmann_metal("Cu", b)),
        );
    }
    // A clear GGX 0.05 coat over the copper mirror and over Beckmann 0.3
    // copper: untraced, their off caps were +24 to +40 % (45–80°) and −17 /
    // −15 % (70 / 80°); traced since stop 29 (`glossy_coat::TRACE_GGX_NARROW`).
    add(
        "ggx0.05-copper-mirror",
        "GGX 0.05 coat, η 1.5, over a smooth conductor (copper, Cu)",
        coat("ggx", 0.05, 1.5, mirror("Cu")),
    );
    add(
        "ggx0.05-copper-beckmann0.3",
        "GGX 0.05 coat, η 1.5, over Beckmann 0.3 copper (Cu)",
        coat("ggx", 0.05, 1.5, beckmann_metal("Cu", 0.3)),
    );
    add(
        "beckmann0.4-eta1.3-aluminium0.2",
        "Beckmann 0.4 coat, η 1.3, over Beckmann 0.2 aluminium (Al)",
        coat("beckmann", 0.4, 1.3, beckmann_metal("Al", 0.2)),
    );
    add(
        "beckmann0.4-eta1.3-mirror",
        "Beckmann 0.4 coat, η 1.3, over a smooth conductor (aluminium, Al)",
        coat("beckmann", 0.4, 1.3, mirror("Al")),
    );
    // Beckmann coats over mirrors beyond 0.4 / η 1.3 (traced too): a rough
    // coat's peak at 70° and a smooth one's tail at 0° missed until the
    // traced tables were pooled over both directions and the azimuth
    // matched in two moments (docs/layered.md).
    for (a, eta, m, name) in
        [(0.2, 1.5, "Ag", "silver"), (0.3, 1.3, "Cu", "copper"), (0.5, 1.5, "Cu", "copper"), (0.6, 1.5, "Au", "gold")]
    {
        let id = if eta == 1.5 { format!("beckmann{a}-mirror") } else { format!("beckmann{a}-eta{eta}-mirror") };
        add(
            &id,
            &format!("Beckmann {a} coat, η {eta}, over a smooth conductor ({name}, {m})"),
            coat("beckmann", a, eta, mirror(m)),
        );
    }
    // Coats over coated metals: the closed form evaluated the layers below
    // at the refracted directions and lost what they send beyond the outer
    // coat's escape cone (albedo −6.6 / −6.9 % at 45 / 70° over copper,
    // −12.0 / −17.5 / −13.1 % at 45 / 70 / 80° over aluminium, three coats
    // −7.1 / −6.9 %), and took the way out from outside (a rough GGX 0.5
    // coat +21 to +25 % in every row); stop 30, `adding::StackTrapped`.
    let coat_inside = |d: &str, a: f64, ior: f64, ext: f64, base: Value| {
        let mut c = coat(d, a, ior, base);
        c["ext_ior"] = json!(ext);
        c
    };
    add(
        "ggx0.1-over-ggx0.3-copper0.2",
        "GGX 0.1 coat (1.5) over a GGX 0.3 coat (1.7) over GGX 0.2 copper (Cu)",
        coat("ggx", 0.1, 1.5, coat_inside("ggx", 0.3, 1.7, 1.5, rough_metal("Cu", 0.2))),
    );
    add(
        "beckmann0.3-over-beckmann0.2-aluminium0.2",
        "Beckmann 0.3 coat (1.3) over a Beckmann 0.2 coat (1.7) over Beckmann 0.2 aluminium (Al)",
        coat("beckmann", 0.3, 1.3, coat_inside("beckmann", 0.2, 1.7, 1.3, beckmann_metal("Al", 0.2))),
    );
    let mut absorbing = coat_inside("ggx", 0.2, 1.6, 1.5, rough_metal("Au", 0.3));
    absorbing["sigma_a"] = json!([0.8, 0.4, 0.2]);
    absorbing["thickness"] = json!(0.5);
    add(
        "ggx0.5-over-absorbing-gold0.3",
        "GGX 0.5 coat (1.5) over a GGX 0.2 coat (1.6), σa·d (0.4, 0.2, 0.1), over GGX 0.3 gold (Au)",
        coat("ggx", 0.5, 1.5, absorbing),
    );
    // A rough coat over a clear coat on narrow silver: the outer coat's
    // roughness did not widen the layers below it (mirror caps +151 / +145
    // / +91 / +47 % at 0 / 45 / 70 / 80°; stop 30, `Stack::blur`).
    add(
        "ggx0.5-over-ggx0.05-silver0.1",
        "GGX 0.5 coat (1.5) over a GGX 0.05 coat (2.0) over GGX 0.1 silver (Ag)",
        coat("ggx", 0.5, 1.5, coat_inside("ggx", 0.05, 2.0, 1.5, rough_metal("Ag", 0.1))),
    );
    add(
        "three-coats-gold0.2",
        "GGX 0.1 (1.5) over GGX 0.2 (1.6) over GGX 0.3 (1.8) coats over GGX 0.2 gold (Au)",
        coat(
            "ggx",
            0.1,
            1.5,
            coat_inside("ggx", 0.2, 1.6, 1.5, coat_inside("ggx", 0.3, 1.8, 1.6, rough_metal("Au", 0.2))),
        ),
    );
    add(
        "ggx0.5-mirror",
        "GGX 0.5 coat, η 1.5, over a smooth conductor (gold, Au)",
        coat("ggx", 0.5, 1.5, mirror("Au")),
    );
    add(
        "smooth-mirror",
        "smooth coat, η 1.5, over a smooth conductor (silver, Ag)",
        json!({"type": "coating", "int_ior": 1.5, "base": mirror("Ag")}),
    );
    v
}

/// The built-in stacks named by `ids` (all when empty); an unknown id is an
/// error naming it and the known ones.
pub fn select(ids: &[String]) -> Result<Vec<StackSpec>, String> {
    let all = builtin();
    if ids.is_empty() {
        return Ok(all);
    }
    ids.iter()
        .map(|id| {
            all.iter().find(|s| &s.id == id).cloned().ok_or_else(|| {
                let known: Vec<_> = all.iter().map(|s| s.id.as_str()).collect();
                format!("unknown stack {id:?} (known: {})", known.join(", "))
            })
        })
        .collect()
}

/// What a run measures.
#[derive(Clone, Debug)]
pub struct Options {
    /// Samples per pixel of every render (each render has [`PIXELS`] pixels).
    pub spp: u32,
    /// Samples per pixel of the walk's renders (default spp / 4: each
    /// evaluation runs `nsamples` walks).
    pub walk_spp: Option<u32>,
    /// The slab of an absorbing stack renders this many times spp (volpath
    /// estimates the medium's transmittance by whether a path survives it,
    /// noisier than the closed forms' weights; a chromatic medium is rendered
    /// once per channel as a grey one, src/slab.py, which already keeps its
    /// standard error near the others').
    pub absorbing_factor: u32,
    /// Walks per evaluation of the walk (`nsamples`).
    pub nsamples: u32,
    /// Independent seeds per render.
    pub seeds: u32,
    /// Views in degrees (override every stack's own); default 0, 45, 70.
    pub views: Option<Vec<f32>>,
    /// Half-angle of the caps of the lobe measures, degrees.
    pub cap_deg: f32,
    /// Angle between the mirror direction and the off-mirror cap, degrees.
    pub offset_deg: f32,
    /// Width of the lat-long cap images (height is half).
    pub env_width: u32,
    /// Measures to take (of [`MEASURES`]).
    pub measures: Vec<String>,
    /// Renderers beside the slab (of [`RENDERERS`]; roughplastic only where it applies).
    pub renderers: Vec<String>,
    /// Print the Python side's progress to stderr.
    pub progress: bool,
    /// The plugin folder (default [`crate::host::plugin_dir`]).
    pub plugin_dir: Option<PathBuf>,
}

pub const DEFAULT_VIEWS: &[f32] = &[0.0, 45.0, 70.0, 80.0];

impl Default for Options {
    fn default() -> Self {
        Self {
            spp: 4096,
            walk_spp: None,
            absorbing_factor: 1,
            nsamples: 16,
            seeds: 4,
            views: None,
            cap_deg: 10.0,
            offset_deg: 30.0,
            env_width: 512,
            measures: MEASURES.iter().map(|s| s.to_string()).collect(),
            renderers: RENDERERS.iter().map(|s| s.to_string()).collect(),
            progress: false,
            plugin_dir: None,
        }
    }
}

/// The mean of the replicates and its standard error.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stat {
    pub mean: f64,
    pub se: f64,
    pub n: usize,
    /// Mean per channel.
    pub rgb: [f64; 3],
    /// Wall time of the renders (scene loading included).
    pub seconds: f64,
    /// Replicates left out because a value was NaN or Inf (the slab only;
    /// see [`Stat::of_finite`]).
    pub dropped: usize,
}

/// The mean of replicates `x` and its standard error (the sample variance
/// over n − 1, ÷ n, square root; NaN for fewer than two replicates).
pub fn mean_se(x: &[f64]) -> (f64, f64) {
    let n = x.len();
    let mean = if n == 0 { f64::NAN } else { x.iter().sum::<f64>() / n as f64 };
    let var = if n > 1 { x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64 } else { f64::NAN };
    (mean, (var / n as f64).sqrt())
}

impl Stat {
    /// Of replicate RGB triples; each replicate's value is its channel mean.
    pub fn of(values: &[[f64; 3]]) -> Self {
        let n = values.len();
        let x: Vec<f64> = values.iter().map(|v| (v[0] + v[1] + v[2]) / 3.0).collect();
        let (mean, se) = mean_se(&x);
        let mut rgb = [0.0; 3];
        for v in values {
            for c in 0..3 {
                rgb[c] += v[c] / n.max(1) as f64;
            }
        }
        Self { mean, se, n, rgb, seconds: 0.0, dropped: 0 }
    }

    /// [`Stat::of`] the replicates whose three values are finite. Mitsuba's
    /// volpath returns a rare NaN sample in some absorbing slabs (seen: the
    /// tinted two-layer stack at 70° under a cap, 3 of 96 pixels of 16384
    /// samples); one NaN sample spoils its whole pixel, and leaving such a
    /// replicate out keeps the mean unbiased (the other samples do not depend
    /// on it). The count is reported.
    pub fn of_finite(values: &[[f64; 3]]) -> Self {
        let ok: Vec<[f64; 3]> = values.iter().filter(|v| v.iter().all(|x| x.is_finite())).cloned().collect();
        Self { dropped: values.len() - ok.len(), ..Self::of(&ok) }
    }
}

/// A renderer against the slab.
#[derive(Clone, Debug)]
pub struct Diff {
    pub renderer: String,
    pub stat: Stat,
    /// m / m_slab − 1 (NaN when the slab measured 0).
    pub rel: f64,
    /// Its standard error.
    pub se: f64,
    /// |rel| − 2 se exceeds the row's target.
    pub miss: bool,
}

/// One (stack, view, measure).
#[derive(Clone, Debug)]
pub struct Row {
    pub stack: String,
    pub view: f32,
    pub measure: String,
    /// "lambert" or "glossy": which targets apply.
    pub base: &'static str,
    pub slab: Stat,
    pub diffs: Vec<Diff>,
    /// The issue's target for this row (relative).
    pub target: f64,
}

impl Row {
    pub fn diff(&self, renderer: &str) -> Option<&Diff> {
        self.diffs.iter().find(|d| d.renderer == renderer)
    }

    /// The default closed form's verdict: Some(true) within the target,
    /// Some(false) a miss, None not measured or the slab is 0 here.
    pub fn verdict(&self) -> Option<bool> {
        self.diff("physical").filter(|d| d.rel.is_finite() || d.miss).map(|d| !d.miss)
    }
}

/// The issue's targets: (albedo, lobe) over a Lambert base and over glossy bases.
pub const TARGETS_LAMBERT: (f64, f64) = (0.02, 0.05);
pub const TARGETS_GLOSSY: (f64, f64) = (0.05, 0.10);

pub fn target(base: &str, measure: &str) -> f64 {
    let (a, l) = if base == "lambert" { TARGETS_LAMBERT } else { TARGETS_GLOSSY };
    if measure == "albedo" {
        a
    } else {
        l
    }
}

// ---------------------------------------------------------------------------
// Translation: lamina JSON -> Mitsuba scene dictionaries

/// The slab of a stack: interfaces from the top, and the base.
#[derive(Clone, Debug, PartialEq)]
pub struct Slab {
    /// (interface BSDF, medium below it) per coat, outermost first.
    pub layers: Vec<(Value, Option<Value>)>,
    pub base: Value,
    pub volpath: bool,
    /// "lambert" or "glossy".
    pub base_kind: &'static str,
}

fn err<T>(path: &str, msg: impl std::fmt::Display) -> Result<T, String> {
    Err(format!("{path}: {msg}"))
}

/// A spectrum field: a number ≥ 0 or [r, g, b] (RGB only: slots and
/// sampled spectra are not expressible by the slab).
fn spectrum(v: &Value, path: &str) -> Result<[f64; 3], String> {
    let ok = |x: f64| x.is_finite() && x >= 0.0;
    if let Some(x) = v.as_f64() {
        if ok(x) {
            return Ok([x; 3]);
        }
    }
    if let Some(a) = v.as_array() {
        let xs: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
        if xs.len() == 3 && a.len() == 3 && xs.iter().all(|&x| ok(x)) {
            return Ok([xs[0], xs[1], xs[2]]);
        }
    }
    err(
        path,
        format!("expected a number >= 0 or [r, g, b] (textures and spectra are not supported by the slab), got {v}"),
    )
}

/// A spectrum as a load_dict value.
fn mi_spectrum(s: [f64; 3]) -> Value {
    if s[0] == s[1] && s[1] == s[2] {
        json!(s[0])
    } else {
        json!({"type": "rgb", "value": s})
    }
}

fn number(o: &Map<String, Value>, key: &str, default: f64, path: &str) -> Result<f64, String> {
    match o.get(key) {
        None => Ok(default),
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() && x >= 0.0 => Ok(x),
            _ => err(path, format!("'{key}' must be a number >= 0, got {v}")),
        },
    }
}

fn string<'a>(o: &'a Map<String, Value>, key: &str, default: &'a str, path: &str) -> Result<&'a str, String> {
    match o.get(key) {
        None => Ok(default),
        Some(Value::String(s)) => Ok(s),
        Some(v) => err(path, format!("'{key}' must be a string, got {v}")),
    }
}

/// An IOR: (the value for Mitsuba, its number).
fn ior(o: &Map<String, Value>, key: &str, default: &str, path: &str) -> Result<(Value, f64), String> {
    match o.get(key) {
        None => Ok((json!(default), lamina_core::ior::lookup(default).unwrap() as f64)),
        Some(Value::String(s)) => match lamina_core::ior::lookup(s) {
            Some(x) => Ok((json!(s), x as f64)),
            None => err(path, format!("unknown IOR name {s:?} for '{key}'")),
        },
        Some(v) => match v.as_f64() {
            Some(x) if x.is_finite() && x > 0.0 => Ok((json!(x), x)),
            _ => err(path, format!("'{key}' must be a number > 0 or a name, got {v}")),
        },
    }
}

fn check_fields(o: &Map<String, Value>, allowed: &[&str], path: &str, ty: &str) -> Result<(), String> {
    for k in o.keys() {
        if k != "type" && !allowed.contains(&k.as_str()) {
            return err(
                path,
                format!("field '{k}' of {ty} is not expressible by the slab (it knows: {})", allowed.join(", ")),
            );
        }
    }
    Ok(())
}

const COAT_FIELDS: &[&str] = &[
    "base",
    "distribution",
    "alpha",
    "int_ior",
    "ext_ior",
    "sigma_a",
    "thickness",
    "specular_reflectance",
    "sampling",
    "form",
    "mode",
    "nsamples",
    "max_depth",
];

fn is_coat(ty: &str) -> bool {
    ty == "roughcoating" || ty == "coating"
}

/// Build the slab of a stack (lamina JSON).
pub fn slab_of(stack: &Value) -> Result<Slab, String> {
    let mut layers = Vec::new();
    let mut node = stack;
    let mut path = String::from("material");
    let mut outer_int: Option<f64> = None;
    let mut volpath = false;
    loop {
        let o = node.as_object().ok_or_else(|| format!("{path}: expected a JSON object"))?;
        let ty = string(o, "type", "", &path)?;
        if !is_coat(ty) {
            let (base, kind) = base_of(o, ty, &path)?;
            return Ok(Slab { layers, base, volpath, base_kind: kind });
        }
        check_fields(o, COAT_FIELDS, &path, ty)?;
        let (int_v, int_n) = ior(o, "int_ior", "bk7", &path)?;
        let (ext_v, ext_n) = ior(o, "ext_ior", "air", &path)?;
        if let Some(outer) = outer_int {
            if (outer - ext_n).abs() > 1e-4 {
                return err(
                    &path,
                    format!(
                        "ext_ior {} differs from the outer coat's int_ior {}: the slab has one medium between \
                         the two interfaces (give ext_ior = {})",
                        ext_n as f32, outer as f32, outer as f32
                    ),
                );
            }
        }
        if let Some(s) = o.get("specular_reflectance") {
            if spectrum(s, &format!("{path}.specular_reflectance"))? != [1.0; 3] {
                return err(
                    &path,
                    "specular_reflectance other than 1 is not expressible by the slab (a physical interface)",
                );
            }
        }
        let alpha = if ty == "coating" {
            0.0
        } else {
            match o.get("alpha") {
                Some(v) if v.is_object() => return err(&path, "a textured alpha is not expressible by the slab"),
                _ => number(o, "alpha", 0.1, &path)?,
            }
        };
        let dist = string(o, "distribution", "beckmann", &path)?;
        if ty == "roughcoating" && !["beckmann", "ggx"].contains(&dist) {
            return err(&path, format!("unknown distribution {dist:?} (beckmann or ggx)"));
        }
        // An index-matched coat has no interface (lamina's vanishes
        // exactly): a smooth dielectric of equal indices passes light
        // unchanged, where Mitsuba's roughdielectric refuses equal ones.
        let interface = if alpha == 0.0 || (int_n - ext_n).abs() < 1e-6 {
            json!({"type": "dielectric", "int_ior": int_v, "ext_ior": ext_v})
        } else {
            json!({"type": "roughdielectric", "distribution": dist, "alpha": alpha, "int_ior": int_v, "ext_ior": ext_v})
        };
        let sigma = match o.get("sigma_a") {
            Some(v) => spectrum(v, &format!("{path}.sigma_a"))?,
            None => [0.0; 3],
        };
        let d = number(o, "thickness", 1.0, &path)?;
        let tau = sigma.map(|s| s * d);
        let max = tau.iter().cloned().fold(0.0, f64::max);
        let medium = (max > 0.0).then(|| {
            volpath = true;
            // σt as an rgb is read as a reflectance (values ≤ 1): the
            // normalised colour, the magnitude in scale.
            json!({"type": "homogeneous", "albedo": 0.0, "sigma_t": mi_spectrum(tau.map(|t| t / max)), "scale": max / GAP})
        });
        layers.push((interface, medium));
        outer_int = Some(int_n);
        node = o.get("base").ok_or_else(|| format!("{path}: a {ty} needs a 'base'"))?;
        path.push_str(".base");
    }
}

fn base_of(o: &Map<String, Value>, ty: &str, path: &str) -> Result<(Value, &'static str), String> {
    let conductor = |o: &Map<String, Value>, d: &mut Map<String, Value>| -> Result<(), String> {
        match o.get("material") {
            Some(Value::String(m)) if m != "none" => {
                if o.contains_key("eta") || o.contains_key("k") {
                    return err(path, "give either 'material' or 'eta' and 'k'");
                }
                d.insert("material".into(), json!(m));
            }
            Some(Value::String(_)) | None => {
                let eta = o.get("eta").map(|v| spectrum(v, &format!("{path}.eta"))).transpose()?.unwrap_or([0.0; 3]);
                let k = o.get("k").map(|v| spectrum(v, &format!("{path}.k"))).transpose()?.unwrap_or([1.0; 3]);
                d.insert("eta".into(), mi_spectrum(eta));
                d.insert("k".into(), mi_spectrum(k));
            }
            Some(v) => return err(path, format!("'material' must be a string, got {v}")),
        }
        if let Some(s) = o.get("specular_reflectance") {
            d.insert("specular_reflectance".into(), mi_spectrum(spectrum(s, &format!("{path}.specular_reflectance"))?));
        }
        Ok(())
    };
    match ty {
        "lambert" => {
            check_fields(o, &["reflectance"], path, ty)?;
            let r = o.get("reflectance").map(|v| spectrum(v, &format!("{path}.reflectance"))).transpose()?;
            Ok((json!({"type": "diffuse", "reflectance": mi_spectrum(r.unwrap_or([0.5; 3]))}), "lambert"))
        }
        "torrancesparrow" => {
            check_fields(
                o,
                &[
                    "distribution",
                    "alpha",
                    "alpha_u",
                    "alpha_v",
                    "masking",
                    "sample_visible",
                    "eta",
                    "k",
                    "material",
                    "specular_reflectance",
                ],
                path,
                ty,
            )?;
            let dist = string(o, "distribution", "beckmann", path)?;
            if !["beckmann", "ggx"].contains(&dist) {
                return err(path, format!("distribution {dist:?} has no Mitsuba roughconductor (beckmann or ggx)"));
            }
            if string(o, "masking", "smith", path)? != "smith" {
                return err(path, "only smith masking is expressible by Mitsuba's roughconductor");
            }
            let mut d = Map::new();
            d.insert("type".into(), json!("roughconductor"));
            d.insert("distribution".into(), json!(dist));
            if o.contains_key("alpha_u") || o.contains_key("alpha_v") {
                d.insert("alpha_u".into(), json!(number(o, "alpha_u", 0.1, path)?));
                d.insert("alpha_v".into(), json!(number(o, "alpha_v", 0.1, path)?));
            } else {
                d.insert("alpha".into(), json!(number(o, "alpha", 0.1, path)?));
            }
            if let Some(Value::Bool(b)) = o.get("sample_visible") {
                d.insert("sample_visible".into(), json!(b));
            }
            conductor(o, &mut d)?;
            Ok((Value::Object(d), "glossy"))
        }
        "smoothconductor" => {
            check_fields(o, &["eta", "k", "material", "specular_reflectance"], path, ty)?;
            let mut d = Map::new();
            d.insert("type".into(), json!("conductor"));
            conductor(o, &mut d)?;
            Ok((Value::Object(d), "glossy"))
        }
        "" => err(path, "missing 'type'"),
        other => err(
            path,
            format!(
                "base type {other:?} is not expressible by the slab (bases: lambert, torrancesparrow, smoothconductor)"
            ),
        ),
    }
}

const INTEGER_FIELDS: &[&str] = &["nsamples", "max_depth"];

/// lamina's JSON material as a `mi.load_dict` dictionary of the lamina
/// plugins: [r, g, b] becomes an `rgb`, numbers floats (integers where the
/// field is one), the base a nested BSDF.
pub fn lamina_dict(v: &Value, path: &str) -> Result<Value, String> {
    let o = v.as_object().ok_or_else(|| format!("{path}: expected a JSON object"))?;
    let mut d = Map::new();
    for (k, x) in o {
        let y = match (k.as_str(), x) {
            ("base", _) => lamina_dict(x, &format!("{path}.base"))?,
            (_, Value::String(_) | Value::Bool(_)) => x.clone(),
            (_, Value::Number(n)) if INTEGER_FIELDS.contains(&k.as_str()) => match n.as_u64() {
                Some(i) => json!(i),
                None => return err(path, format!("'{k}' must be an integer")),
            },
            (_, Value::Number(n)) => json!(n.as_f64().unwrap()),
            (_, Value::Array(_)) => mi_spectrum(spectrum(x, &format!("{path}.{k}"))?),
            _ => return err(path, format!("field '{k}' ({x}) cannot be passed to the plugin by the slab tool")),
        };
        d.insert(k.clone(), y);
    }
    Ok(Value::Object(d))
}

/// The stack with its outermost coat set to one of the lamina renderers.
fn variant(stack: &Value, renderer: &str, nsamples: u32) -> Value {
    let mut v = stack.clone();
    let o = v.as_object_mut().unwrap();
    for k in ["form", "mode", "nsamples", "max_depth"] {
        o.remove(k);
    }
    match renderer {
        "physical" => {}
        "lossless" | "published" => {
            o.insert("form".into(), json!(renderer));
        }
        "walk" => {
            o.insert("mode".into(), json!("reference"));
            o.insert("nsamples".into(), json!(nsamples));
            o.insert("max_depth".into(), json!(256));
        }
        _ => unreachable!(),
    }
    v
}

/// Mitsuba's roughplastic (nonlinear) for one rough coat over Lambert
/// without absorption, else None.
pub fn roughplastic_of(stack: &Value) -> Option<Value> {
    let slab = slab_of(stack).ok()?;
    let o = stack.as_object()?;
    let b = o.get("base")?.as_object()?;
    if o.get("type")? != "roughcoating" || b.get("type")? != "lambert" || slab.volpath || slab.layers.len() != 1 {
        return None;
    }
    let iface = &slab.layers[0].0;
    if iface["type"] != "roughdielectric" {
        return None;
    }
    Some(json!({
        "type": "roughplastic",
        "distribution": iface["distribution"],
        "alpha": iface["alpha"],
        "int_ior": iface["int_ior"],
        "ext_ior": iface["ext_ior"],
        "diffuse_reflectance": slab.base["reflectance"],
        "nonlinear": true,
    }))
}

// ---------------------------------------------------------------------------
// The run

struct Prepared {
    spec: StackSpec,
    slab: Slab,
    views: Vec<f32>,
    renderers: Vec<(String, Value, u32)>,
}

fn prepare(spec: &StackSpec, o: &Options) -> Result<Prepared, String> {
    let ctx = |e: String| format!("stack {}: {e}", spec.id);
    let v: Value = serde_json::from_str(&spec.json).map_err(|e| ctx(format!("invalid JSON: {e}")))?;
    let slab = slab_of(&v).map_err(ctx)?;
    let walk_spp = o.walk_spp.unwrap_or((o.spp / 4).max(1));
    let coated = !slab.layers.is_empty();
    let mut renderers = Vec::new();
    for r in &o.renderers {
        match r.as_str() {
            "physical" | "lossless" | "published" | "walk" if coated => {
                let d = lamina_dict(&variant(&v, r, o.nsamples), "material").map_err(ctx)?;
                renderers.push((r.clone(), d, if r == "walk" { walk_spp } else { o.spp }));
            }
            "physical" => {
                // A bare base: the lamina model itself, once.
                renderers.push(("physical".into(), lamina_dict(&v, "material").map_err(ctx)?, o.spp));
            }
            "lossless" | "published" | "walk" => {}
            "roughplastic" => {
                if let Some(d) = roughplastic_of(&v) {
                    renderers.push((r.clone(), d, o.spp));
                }
            }
            other => return Err(format!("unknown renderer {other:?} (renderers: {})", RENDERERS.join(", "))),
        }
    }
    let views = o.views.clone().or_else(|| spec.views.clone()).unwrap_or_else(|| DEFAULT_VIEWS.to_vec());
    if let Some(bad) = views.iter().find(|a| !a.is_finite() || **a < 0.0 || **a >= 90.0) {
        return Err(format!("view {bad} must be a zenith angle in [0, 90) degrees"));
    }
    Ok(Prepared { spec: spec.clone(), slab, views, renderers })
}

/// The seed of replicate render `k`: pixel p of a render is seeded with
/// seed + p, so seeds are spaced far apart.
pub fn seed(k: u32) -> u64 {
    u64::from(k) << 20
}

/// Measure `stacks` (one Python process for the whole run).
pub fn measure(stacks: &[StackSpec], o: &Options) -> Result<Vec<Row>, String> {
    if o.seeds == 0 || o.spp == 0 || o.nsamples == 0 {
        return Err("need seeds, spp and nsamples >= 1".into());
    }
    if o.seeds * PIXELS < 2 {
        return Err("need at least two replicates".into());
    }
    if let Some(m) = o.measures.iter().find(|m| !MEASURES.contains(&m.as_str())) {
        return Err(format!("unknown measure {m:?} (measures: {})", MEASURES.join(", ")));
    }
    if !(o.cap_deg > 0.0 && o.cap_deg < 45.0 && o.offset_deg > 0.0 && o.offset_deg < 90.0) {
        return Err("need 0 < cap_deg < 45 and 0 < offset_deg < 90".into());
    }
    let prepared = stacks.iter().map(|s| prepare(s, o)).collect::<Result<Vec<_>, _>>()?;
    let plugins = match &o.plugin_dir {
        Some(d) => d.clone(),
        None => {
            crate::host::plugin_dir().ok_or("lamina plugin folder not found (build first, or set LAMINA_PLUGIN_DIR)")?
        }
    };
    let dir = std::env::temp_dir().join(format!(
        "lamina-slab-{}-{}",
        std::process::id(),
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos()).unwrap_or(0)
    ));
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let out = dir.join("results.json");
    let job = json!({
        "plugins": plugins.to_string_lossy(),
        "out": out.to_string_lossy(),
        "spp": o.spp,
        "seeds": (0..o.seeds).map(seed).collect::<Vec<_>>(),
        "pixels": PIXELS,
        "lift": 0.01,
        "extent": EXTENT,
        "max_depth": 256,
        "rr_depth": 64,
        "cap_deg": o.cap_deg,
        "offset_deg": o.offset_deg,
        "env_width": o.env_width,
        "measures": o.measures,
        "stacks": prepared.iter().map(|p| json!({
            "id": p.spec.id,
            "views": p.views,
            "slab": {
                "gap": GAP,
                "volpath": p.slab.volpath,
                "spp": if p.slab.volpath { o.spp * o.absorbing_factor } else { o.spp },
                "layers": p.slab.layers.iter().map(|(b, m)| json!({"bsdf": b, "medium": m})).collect::<Vec<_>>(),
                "base": p.slab.base,
            },
            "renderers": p.renderers.iter().map(|(n, b, spp)| json!({"name": n, "bsdf": b, "spp": spp})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    });
    let script = dir.join("slab.py");
    let job_path = dir.join("job.json");
    std::fs::write(&script, PY).map_err(|e| format!("{}: {e}", script.display()))?;
    std::fs::write(&job_path, job.to_string()).map_err(|e| format!("{}: {e}", job_path.display()))?;
    let python = crate::host::mitsuba_python();
    let mut cmd = std::process::Command::new(&python);
    cmd.arg(&script).arg(&job_path);
    if o.progress {
        cmd.stderr(std::process::Stdio::inherit());
    }
    let res = cmd.output().map_err(|e| format!("cannot run {}: {e}", python.display()));
    let result = res.and_then(|p| {
        if !p.status.success() {
            return Err(format!(
                "the slab's Python failed ({}):\n{}{}",
                p.status,
                String::from_utf8_lossy(&p.stdout),
                String::from_utf8_lossy(&p.stderr)
            ));
        }
        let text = std::fs::read_to_string(&out).map_err(|e| format!("{}: {e}", out.display()))?;
        serde_json::from_str::<Value>(&text).map_err(|e| format!("{}: {e}", out.display()))
    });
    let _ = std::fs::remove_dir_all(&dir);
    rows(&prepared, &result?)
}

fn rows(prepared: &[Prepared], res: &Value) -> Result<Vec<Row>, String> {
    let mut out = Vec::new();
    let stacks = res["stacks"].as_array().ok_or("results: no stacks")?;
    let mut errors = Vec::new();
    for (p, r) in prepared.iter().zip(stacks) {
        if let Some(e) = r["error"].as_str() {
            errors.push(format!("stack {}: {e}", p.spec.id));
            continue;
        }
        let cells = r["cells"].as_array().ok_or("results: no cells")?;
        let values = |c: &Value| -> Vec<[f64; 3]> {
            c["values"]
                .as_array()
                .map(|a| a.iter().map(|t| [0, 1, 2].map(|i| t[i].as_f64().unwrap_or(f64::NAN))).collect())
                .unwrap_or_default()
        };
        let mut current: Option<Row> = None;
        for c in cells {
            let view = c["view"].as_f64().unwrap_or(f64::NAN) as f32;
            let measure = c["measure"].as_str().unwrap_or("").to_string();
            let renderer = c["renderer"].as_str().unwrap_or("");
            let v = values(c);
            // Only the slab's own NaN replicates are left out: a NaN from
            // lamina is a defect and shows as NaN.
            let stat = if renderer == "slab" { Stat::of_finite(&v) } else { Stat::of(&v) };
            let stat = Stat { seconds: c["seconds"].as_f64().unwrap_or(0.0), ..stat };
            if renderer == "slab" {
                out.extend(current.take());
                let target = target(p.slab.base_kind, &measure);
                current = Some(Row {
                    stack: p.spec.id.clone(),
                    view,
                    measure,
                    base: p.slab.base_kind,
                    slab: stat,
                    diffs: Vec::new(),
                    target,
                });
                continue;
            }
            let row = current.as_mut().ok_or("results: a renderer before its slab")?;
            let s = row.slab;
            let (rel, se) = if stat.mean.is_nan() {
                // The renderer returned NaN or Inf: a miss, shown as NaN.
                (f64::NAN, f64::NAN)
            } else if s.mean > 0.0 {
                let q = stat.mean / s.mean;
                (q - 1.0, (stat.se.powi(2) + (q * s.se).powi(2)).sqrt() / s.mean)
            } else {
                (f64::NAN, f64::NAN)
            };
            let miss = stat.mean.is_nan() || (rel.is_finite() && rel.abs() - 2.0 * se > row.target);
            row.diffs.push(Diff { renderer: renderer.to_string(), stat, rel, se, miss });
        }
        out.extend(current.take());
    }
    if !errors.is_empty() {
        return Err(errors.join("\n"));
    }
    Ok(out)
}

// ---------------------------------------------------------------------------
// Output

fn pct(d: Option<&Diff>) -> String {
    match d {
        None => "—".into(),
        Some(d) if d.stat.mean.is_nan() => "NaN!".into(),
        Some(d) if !d.rel.is_finite() => "n/a".into(),
        Some(d) => format!("{:+.1}±{:.1}{}", 100.0 * d.rel, 100.0 * d.se, if d.miss { "!" } else { "" }),
    }
}

/// The table: slab ± se, each renderer's relative difference ± se in %
/// ("!" where it misses the target beyond 2 se), the default's verdict.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>4} {:<11} {:>17} {:>12} {:>12} {:>12} {:>12} {:>12} {:>6}  verdict",
        "stack",
        "view",
        "measure",
        "slab ± se",
        "physical %",
        "lossless %",
        "published %",
        "walk %",
        "roughplas. %",
        "target"
    );
    for r in rows {
        let v = match r.verdict() {
            Some(true) => "ok",
            Some(false) => "MISS",
            None => "n/a",
        };
        let _ = writeln!(
            s,
            "{:<28} {:>4} {:<11} {:>17} {:>12} {:>12} {:>12} {:>12} {:>12} {:>5.0}%  {}",
            r.stack,
            r.view,
            r.measure,
            format!("{:.5}±{:.5}", r.slab.mean, r.slab.se),
            pct(r.diff("physical")),
            pct(r.diff("lossless")),
            pct(r.diff("published")),
            pct(r.diff("walk")),
            pct(r.diff("roughplastic")),
            100.0 * r.target,
            v
        );
    }
    let mut times = vec![("slab".to_string(), rows.iter().map(|r| r.slab.seconds).sum::<f64>())];
    for name in RENDERERS {
        let t: f64 = rows.iter().filter_map(|r| r.diff(name)).map(|d| d.stat.seconds).sum();
        if t > 0.0 {
            times.push((name.to_string(), t));
        }
    }
    let times: Vec<_> = times.iter().map(|(n, t)| format!("{n} {t:.0} s")).collect();
    let _ = writeln!(s, "render time: {}", times.join(", "));
    let dropped: Vec<_> = rows
        .iter()
        .filter(|r| r.slab.dropped > 0)
        .map(|r| format!("{} {} {} ({} of {})", r.stack, r.view, r.measure, r.slab.dropped, r.slab.dropped + r.slab.n))
        .collect();
    if !dropped.is_empty() {
        let _ = writeln!(s, "slab replicates left out for a NaN sample: {}", dropped.join(", "));
    }
    let judged: Vec<_> = rows.iter().filter_map(|r| r.verdict()).collect();
    let _ = writeln!(
        s,
        "default form (physical): {} of {} rows within target (a miss: |diff| − 2 se > target; Lambert base 2 % albedo / 5 % lobe, glossy 5 % / 10 %)",
        judged.iter().filter(|v| **v).count(),
        judged.len()
    );
    s
}

fn stat_json(s: &Stat) -> Value {
    json!({"mean": s.mean, "se": s.se, "n": s.n, "rgb": s.rgb, "seconds": s.seconds, "dropped": s.dropped})
}

/// Every number of a run.
pub fn to_json(rows: &[Row], o: &Options) -> Value {
    json!({
        "options": {
            "spp": o.spp, "walk_spp": o.walk_spp.unwrap_or((o.spp / 4).max(1)), "nsamples": o.nsamples,
            "seeds": o.seeds, "pixels": PIXELS, "absorbing_factor": o.absorbing_factor, "cap_deg": o.cap_deg, "offset_deg": o.offset_deg,
            "env_width": o.env_width, "gap": GAP, "extent": EXTENT, "max_depth": 256, "rr_depth": 64,
        },
        "rows": rows.iter().map(|r| json!({
            "stack": r.stack, "view": r.view, "measure": r.measure, "base": r.base, "target": r.target,
            "slab": stat_json(&r.slab),
            "verdict": r.verdict(),
            "renderers": r.diffs.iter().map(|d| json!({
                "renderer": d.renderer, "value": stat_json(&d.stat),
                "rel": if d.rel.is_finite() { json!(d.rel) } else { Value::Null },
                "se": if d.se.is_finite() { json!(d.se) } else { Value::Null },
                "miss": d.miss,
            })).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_stack_translates() {
        for s in builtin() {
            let v: Value = serde_json::from_str(&s.json).unwrap();
            let slab = slab_of(&v).unwrap_or_else(|e| panic!("{}: {e}", s.id));
            assert!(!slab.layers.is_empty(), "{}", s.id);
            lamina_dict(&v, "material").unwrap_or_else(|e| panic!("{}: {e}", s.id));
        }
        let ids: Vec<_> = builtin().into_iter().map(|s| s.id).collect();
        for b in crate::bench::STACKS {
            assert!(ids.iter().any(|i| i == b.id), "bench stack {} missing", b.id);
        }
        let mut sorted = ids.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), ids.len(), "duplicate ids");
    }

    #[test]
    fn geometry_of_an_absorbing_two_layer_stack() {
        let v: Value = serde_json::from_str(
            r#"{"type": "roughcoating", "alpha": 0, "int_ior": 1.5, "sigma_a": [2, 1, 0], "thickness": 0.25,
                "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.3, "int_ior": 1.7, "ext_ior": 1.5,
                         "base": {"type": "torrancesparrow", "material": "Au", "alpha": 0.2}}}"#,
        )
        .unwrap();
        let s = slab_of(&v).unwrap();
        assert_eq!(s.layers.len(), 2);
        assert_eq!(s.layers[0].0["type"], "dielectric");
        let m = s.layers[0].1.as_ref().unwrap();
        assert_eq!(m["sigma_t"]["value"], json!([1.0, 0.5, 0.0]));
        assert!((m["scale"].as_f64().unwrap() - 0.5 / GAP).abs() < 1e-9);
        assert_eq!(s.layers[1].0["type"], "roughdielectric");
        assert_eq!(s.layers[1].0["ext_ior"], json!(1.5));
        assert!(s.layers[1].1.is_none());
        assert_eq!(s.base["type"], "roughconductor");
        assert_eq!(s.base["material"], "Au");
        assert_eq!(s.base["distribution"], "beckmann");
        assert!(s.volpath);
        assert_eq!(s.base_kind, "glossy");
    }

    /// An index-matched rough coat (an absorbing layer between two coats of
    /// the same index) is a smooth dielectric of equal indices in the slab:
    /// Mitsuba's roughdielectric refuses equal ones ("must differ").
    #[test]
    fn an_index_matched_rough_coat_is_no_interface() {
        let v: Value = serde_json::from_str(
            r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.5, "int_ior": 1.5,
                "base": {"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.5, "ext_ior": 1.5,
                         "sigma_a": 1, "base": {"type": "lambert"}}}"#,
        )
        .unwrap();
        let s = slab_of(&v).unwrap();
        assert_eq!(s.layers[0].0["type"], "roughdielectric");
        assert_eq!(s.layers[1].0, json!({"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.5}));
        assert!(s.layers[1].1.is_some());
    }

    #[test]
    fn inexpressible_stacks_are_errors_naming_the_problem() {
        let bad = [
            (r#"{"type": "roughcoating", "base": {"type": "phong"}}"#, "phong"),
            (
                r#"{"type": "roughcoating", "int_ior": 1.5, "base": {"type": "roughcoating", "int_ior": 1.7, "base": {"type": "lambert"}}}"#,
                "ext_ior",
            ),
            (r#"{"type": "roughcoating", "alpha": {"slot": 0}, "base": {"type": "lambert"}}"#, "textured alpha"),
            (
                r#"{"type": "roughcoating", "base": {"type": "torrancesparrow", "distribution": "gaussian"}}"#,
                "gaussian",
            ),
            (
                r#"{"type": "roughcoating", "base": {"type": "lambert", "reflectance": {"wavelengths": [400], "values": [1]}}}"#,
                "reflectance",
            ),
            (r#"{"type": "roughcoating"}"#, "base"),
        ];
        for (j, needle) in bad {
            let e = slab_of(&serde_json::from_str(j).unwrap()).unwrap_err();
            assert!(e.contains(needle), "{j}: {e}");
        }
        let e = select(&["nope".to_string()]).unwrap_err();
        assert!(e.contains("\"nope\"") && e.contains("plastic"), "{e}");
    }

    #[test]
    fn roughplastic_only_where_it_is_the_same_material() {
        let p = |j: &str| roughplastic_of(&serde_json::from_str(j).unwrap());
        let rp = p(r#"{"type": "roughcoating", "distribution": "ggx", "alpha": 0.2, "int_ior": 1.5, "base": {"type": "lambert", "reflectance": 0.8}}"#).unwrap();
        assert_eq!(rp["diffuse_reflectance"], json!(0.8));
        assert_eq!(rp["nonlinear"], json!(true));
        assert!(p(r#"{"type": "roughcoating", "sigma_a": 1, "base": {"type": "lambert"}}"#).is_none());
        assert!(p(r#"{"type": "coating", "base": {"type": "lambert"}}"#).is_none());
        assert!(p(r#"{"type": "roughcoating", "base": {"type": "smoothconductor"}}"#).is_none());
    }

    #[test]
    fn relative_difference_and_its_error() {
        let s = Stat::of(&[[1.0; 3], [1.2; 3], [0.8; 3], [1.0; 3]]);
        assert!((s.mean - 1.0).abs() < 1e-12);
        // sd = sqrt(0.08 / 3), se = sd / 2
        assert!((s.se - (0.08f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
    }
}
