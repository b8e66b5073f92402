use glam::{Vec2, Vec3, Vec4};
use lamina_core::bsdf::Context;
use lamina_core::material::{ColorMode, Material, Query};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let json = &args[1];
    for form in ["lossless", "physical"] {
        let mat =
            Material::from_json(&json.replacen('{', &format!(r#"{{"form": "{form}", "#), 1), ColorMode::Rgb).unwrap();
        for v in [0.0f32, 45.0, 80.0] {
            let wi = Vec3::new(v.to_radians().sin(), 0.0, v.to_radians().cos());
            let n = 1 << 16;
            let mut acc = Vec4::ZERO;
            let mut spec = Vec4::ZERO;
            for k in 0..n {
                let u = Vec2::new(
                    ((k as f64 * 0.7548776662466927) % 1.0) as f32,
                    ((k as f64 * 0.5698402909980532) % 1.0) as f32,
                );
                let u1 = ((k as f64 * 0.618034 + 0.1) % 1.0) as f32;
                if let Some(s) = mat.sample(&Context::default(), &Query::RGB, wi, u1, u) {
                    acc += s.weight;
                    if s.sampled_component == 0 {
                        spec += s.weight;
                    }
                }
            }
            println!("{form} {v}°: albedo {:.4} (first-lobe samples {:.4})", acc.x / n as f32, spec.x / n as f32);
        }
    }
}
