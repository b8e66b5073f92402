//! One plugin instance hammered from many threads returns, in every thread,
//! exactly the values one thread computes (no data race in the shim, the
//! ABI or a nested Mitsuba BSDF's callbacks); and a 16-thread render equals a
//! 3-thread render statistically.

use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_tools::host::MitsubaBsdf;
use lamina_tools::render::{self, Comparison};

#[test]
fn one_instance_many_threads() {
    let xml = r#"<bsdf type="roughcoating"><float name="alpha" value="0.1"/><rgb name="sigma_a" value="0.2, 0.5, 0.9"/><bsdf type="roughcoating"><float name="alpha" value="0.3"/><float name="int_ior" value="1.7"/><float name="ext_ior" value="1.5"/><bsdf type="roughconductor"><string name="material" value="Au"/></bsdf></bsdf></bsdf>"#;
    let b = MitsubaBsdf::load("scalar_spectral", xml).unwrap();
    let wl = Vec4::new(450.0, 520.0, 600.0, 680.0);
    let queries: Vec<(Vec3, Vec3, Vec2)> = (0..2000)
        .map(|i| {
            let t = i as f32 * 0.618;
            let wi = Vec3::new(t.sin() * 0.6, t.cos() * 0.6, 0.8).normalize();
            let wo = Vec3::new((t * 1.7).cos() * 0.9, (t * 2.3).sin() * 0.3, 0.3).normalize();
            (wi, wo, Vec2::new((t * 3.1).fract(), (t * 7.7).fract()))
        })
        .collect();
    let ctx = Context::default();
    let expect: Vec<(Vec4, f32, [f32; 3])> = queries
        .iter()
        .map(|&(wi, wo, u)| {
            let (v, p) = b.eval_pdf(&ctx, wi, wo, wl).unwrap();
            let s = b.sample(&ctx, wi, 0.37, u, wl).unwrap();
            (v, p, [s.wo.x, s.wo.y, s.pdf])
        })
        .collect();
    std::thread::scope(|scope| {
        for _ in 0..8 {
            scope.spawn(|| {
                for _ in 0..5 {
                    for (q, e) in queries.iter().zip(&expect) {
                        let (v, p) = b.eval_pdf(&ctx, q.0, q.1, wl).unwrap();
                        let s = b.sample(&ctx, q.0, 0.37, q.2, wl).unwrap();
                        assert_eq!((v, p, [s.wo.x, s.wo.y, s.pdf]), *e);
                    }
                }
            });
        }
    });
}

/// Mitsuba's command-line renderer with 16 threads and with 3, same scene and
/// seed-independent statistics as the built-in comparisons. (Not 1: Mitsuba
/// 3.9.1's renderer with `-t 1` or `-t 2` never finishes writing its EXR on
/// these 2-core machines, built-in scenes included — a wait on IlmThread's
/// semaphore in Imf::OutputFile::writePixels; 3 is its default here.)
#[test]
fn sixteen_threads_render_like_one() {
    let dir = std::env::temp_dir().join(format!("lamina-threads-{}", std::process::id()));
    let scene = render::scene("showcase_layers.xml");
    let plugins = lamina_tools::host::plugin_dir().unwrap();
    let r = |threads: &str, seed: u32, name: &str| {
        let out = dir.join(name);
        std::fs::create_dir_all(&dir).unwrap();
        let o = std::process::Command::new(render::mitsuba_command())
            .args(["-m", "scalar_rgb", "-t", threads, "-a"])
            .arg(&plugins)
            .args(["-D", &format!("seed={}", render::independent_seed(seed)), "-D", "spp=16", "-o"])
            .arg(&out)
            .arg(&scene)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        render::read_exr(&out).unwrap()
    };
    let (a0, a1) = (r("16", 0, "a0.exr"), r("16", 1, "a1.exr"));
    let (b0, b1) = (r("3", 2, "b0.exr"), r("3", 3, "b1.exr"));
    let f = Comparison::new(&a0, &a1, &b0, &b1);
    assert!(f.passes(), "{f:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
