//! `lamina bench` on a very reduced ladder: what can be asserted honestly
//! about accuracy (never about timings, which depend on the machine).

use lamina_core::material::{ColorMode, Material};
use lamina_tools::bench::{self, ladder, ladder_table, pareto_front, write_plot, Options, Rung, STACKS};
use std::time::Duration;

fn reduced() -> Options {
    Options {
        rungs: vec![4, 256],
        n_ref: 1024,
        n_theta: 4,
        n_phi: 6,
        albedo_samples: 32,
        time_per_measurement: Duration::from_millis(1),
        rounds: 1,
    }
}

/// The plastic-like stack: the random walk's error falls with N (RMS
/// ∝ N^(−1/2): a factor 8 from N = 4 to 256, asserted ≥ 4 with the reference's
/// own noise at N = 1024 included), and the physical closed form (the
/// default) is closer to the reference than the lossless and the published
/// ones, in f·cos and in albedo. The table names every rung and the plot is
/// written.
#[test]
fn reduced_ladder_plastic() {
    let plastic = STACKS.iter().find(|s| s.id == "plastic").unwrap();
    let l = ladder(plastic, &reduced());
    let rms = |r: Rung| l.rung(r).unwrap().rms;
    let albedo = |r: Rung| l.rung(r).unwrap().albedo_error.abs();
    assert!(
        rms(Rung::Reference(256)) * 4.0 < rms(Rung::Reference(4)),
        "walk N=256 {} vs N=4 {}",
        rms(Rung::Reference(256)),
        rms(Rung::Reference(4))
    );
    for worse in [Rung::Lossless, Rung::Published] {
        assert!(rms(Rung::Physical) < rms(worse), "physical {} vs {worse:?} {}", rms(Rung::Physical), rms(worse));
        assert!(
            albedo(Rung::Physical) < albedo(worse),
            "physical {} vs {worse:?} {}",
            albedo(Rung::Physical),
            albedo(worse)
        );
    }
    // The reference (4 × the walks of the best rung) is less noisy than the
    // rungs it judges: expected ratio sqrt(1/1024) / sqrt(1/256 + 1/1024) = 0.45.
    assert!(
        l.ref_noise_rms < rms(Rung::Reference(256)),
        "reference noise {} vs walk N=256 {}",
        l.ref_noise_rms,
        rms(Rung::Reference(256))
    );
    for r in &l.rungs {
        assert!(r.rms.is_finite() && r.ns_eval > 0.0 && r.ns_sample > 0.0 && r.bytes > 0, "{r:?}");
    }

    let table = ladder_table(std::slice::from_ref(&l));
    for label in ["published", "lossless", "physical", "walk N=4", "walk N=256"] {
        assert!(table.contains(label), "{table}");
    }
    let dir = std::env::temp_dir().join(format!("lamina-bench-test-{}", std::process::id()));
    let plot = dir.join("bench.svg");
    write_plot(std::slice::from_ref(&l), &plot).unwrap();
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.len() > 1000 && svg.contains("<svg"), "{} bytes", svg.len());
    let _ = std::fs::remove_dir_all(&dir);
}

/// The Pareto front keeps exactly the rungs no other rung beats in both
/// time and error.
#[test]
fn pareto_front_of_a_ladder() {
    // (time, error): a slow accurate point, a fast inaccurate one, one
    // dominated by the first, one in between.
    let pts = [(100.0, 0.1), (10.0, 0.5), (200.0, 0.2), (50.0, 0.3)];
    assert_eq!(pareto_front(&pts), vec![1, 3, 0]);
}

/// A coat's memory includes its interface tables; independent walk seeds
/// give different estimates of the same value.
#[test]
fn memory_and_walk_seeds() {
    let lambert = Material::from_json(r#"{"type": "lambert"}"#, ColorMode::Rgb).unwrap();
    let coat = Material::from_json(r#"{"type": "roughcoating", "base": {"type": "lambert"}}"#, ColorMode::Rgb).unwrap();
    let table_bytes = std::mem::size_of::<lamina_core::models::coating::Tables>();
    assert!(bench::material_bytes(&coat) >= bench::material_bytes(&lambert) + table_bytes);

    let walk = r#"{"type": "roughcoating", "mode": "reference", "nsamples": 4, "base": {"type": "lambert"}}"#;
    let a = Material::from_json(walk, ColorMode::Rgb).unwrap();
    let b = a.clone().with_walk_seed(1);
    let (wi, wo) = (glam::Vec3::new(0.6, 0.0, 0.8), glam::Vec3::new(-0.3, 0.2, 0.932_737_9));
    let q = lamina_core::material::Query::RGB;
    let ctx = lamina_core::bsdf::Context::default();
    assert_eq!(a.eval(&ctx, &q, wi, wo), a.eval(&ctx, &q, wi, wo), "deterministic per seed");
    assert_ne!(a.eval(&ctx, &q, wi, wo), b.eval(&ctx, &q, wi, wo), "independent seeds");
}
