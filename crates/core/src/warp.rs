//! Warps from the unit square to directions, with their densities.

use crate::frame::basis;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_4, TAU};

/// Shirley–Chiu concentric map of [0,1]^2 onto the unit disk.
#[inline]
pub fn square_to_disk_concentric(u: Vec2) -> Vec2 {
    let x = 2.0 * u.x - 1.0;
    let y = 2.0 * u.y - 1.0;
    if x == 0.0 && y == 0.0 {
        return Vec2::ZERO;
    }
    // φ = π/4 · y/x in the octants about the x axis, π/2 − π/4 · x/y in
    // those about the y axis: both sines and cosines of |t| ≤ π/4.
    if x.abs() > y.abs() {
        let (s, c) = sin_cos_octant(FRAC_PI_4 * (y / x));
        Vec2::new(x * c, x * s)
    } else {
        let (s, c) = sin_cos_octant(FRAC_PI_4 * (x / y));
        Vec2::new(y * s, y * c)
    }
}

/// (sin t, cos t) for |t| ≤ π/4, by the minimax polynomials of Cephes'
/// single-precision sinf and cosf kernels (within 2 ulp of the correctly
/// rounded values there; `tests::octant_sin_cos_is_within_two_ulp`).
///
/// Why not `f32::sin_cos`: the concentric map's angle never leaves this
/// range, and the library call (range reduction for any argument, out of
/// line: about 40 instructions and a call at every diffuse or
/// visible-normal sample, 0.8 a path vertex of the coat over Lambert in
/// Mitsuba) was the one libm call left in a path vertex.
#[inline(always)]
pub fn sin_cos_octant(t: f32) -> (f32, f32) {
    let z = t * t;
    let s = t + t * z * (-1.666_665_5e-1 + z * (8.332_161e-3 + z * -1.951_529_6e-4));
    let c = 1.0 - 0.5 * z + z * z * (4.166_664_6e-2 + z * (-1.388_731_6e-3 + z * 2.443_315_7e-5));
    (s, c)
}

/// Cosine-weighted hemisphere (Malley's method over the concentric disk).
#[inline]
pub fn square_to_cosine_hemisphere(u: Vec2) -> Vec3 {
    let p = square_to_disk_concentric(u);
    let z = (1.0 - p.length_squared()).max(0.0).sqrt();
    Vec3::new(p.x, p.y, z)
}

#[inline]
pub fn cosine_hemisphere_pdf(w: Vec3) -> f32 {
    FRAC_1_PI * w.z.max(0.0)
}

/// Uniform sphere, for tests and the harness.
#[inline]
pub fn square_to_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * std::f32::consts::PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// (cos θ, sin θ) of a polar angle drawn with density ∝ cos^n θ over the
/// hemisphere (in solid angle): cos θ = u^(1/(n+1)), computed through
/// exp/expm1 so that 1 − cos θ keeps its precision for huge n.
#[inline]
pub fn power_cosine(u: f32, n: f32) -> (f32, f32) {
    let e = u.clamp(0.0, 1.0).ln() / (n + 1.0);
    let cos = e.exp();
    let one_minus_cos = -e.exp_m1();
    (cos, (one_minus_cos * (1.0 + cos)).max(0.0).sqrt())
}

/// A direction about the unit vector `axis` with density
/// [`cosine_power_pdf`]: the lobe of Phong, Lafortune and Strauss. It may lie
/// below the horizon; callers decide what that means.
#[inline]
pub fn square_to_cosine_power(axis: Vec3, n: f32, u: Vec2) -> Vec3 {
    let (cos, sin) = power_cosine(u.x, n);
    let (s, c) = (TAU * u.y).sin_cos();
    let (t, b) = basis(axis);
    t * (sin * c) + b * (sin * s) + axis * cos
}

/// (n + 1)/(2π) max(0, cos)^n: the density of [`square_to_cosine_power`]
/// at a direction of cosine `cos` to its axis (over the sphere).
#[inline]
pub fn cosine_power_pdf(cos: f32, n: f32) -> f32 {
    if cos <= 0.0 {
        return 0.0;
    }
    (n + 1.0) * 0.5 * FRAC_1_PI * cos.powf(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_2;

    fn ulps(a: f32, b: f32) -> u32 {
        // Distance in representable floats (same sign here, or both near 0).
        if a == b {
            return 0;
        }
        if a.signum() != b.signum() {
            return (a.to_bits() & 0x7fff_ffff) + (b.to_bits() & 0x7fff_ffff);
        }
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32
    }

    /// Over the whole octant, the endpoints included, sin and cos are within
    /// 2 ulp of the correctly rounded values (f64 rounded to f32); near 0
    /// sin's error is below one ulp of 1e-30 (it is t itself).
    #[test]
    fn octant_sin_cos_is_within_two_ulp() {
        let n = 1_000_000;
        let (mut worst_s, mut worst_c) = (0, 0);
        for k in 0..=n {
            let t = -FRAC_PI_4 + (2.0 * FRAC_PI_4) * (k as f32 / n as f32);
            let t = t.clamp(-FRAC_PI_4, FRAC_PI_4);
            let (s, c) = sin_cos_octant(t);
            let (rs, rc) = ((t as f64).sin() as f32, (t as f64).cos() as f32);
            worst_s = worst_s.max(ulps(s, rs));
            worst_c = worst_c.max(ulps(c, rc));
        }
        assert!(worst_s <= 2 && worst_c <= 2, "sin {worst_s} ulp, cos {worst_c} ulp");
        assert_eq!(sin_cos_octant(0.0), (0.0, 1.0));
        assert_eq!(sin_cos_octant(1e-30).0, 1e-30);
    }

    /// The concentric map with the octant kernel agrees with the library's
    /// sin and cos to 1e-6 and never leaves the unit disk.
    #[test]
    fn concentric_map_matches_the_library_sin_cos() {
        let n = 400;
        for i in 0..=n {
            for j in 0..=n {
                let u = Vec2::new(i as f32 / n as f32, j as f32 / n as f32);
                let p = square_to_disk_concentric(u);
                let (x, y) = (2.0 * u.x - 1.0, 2.0 * u.y - 1.0);
                let q = if x == 0.0 && y == 0.0 {
                    Vec2::ZERO
                } else {
                    let (r, phi) =
                        if x.abs() > y.abs() { (x, FRAC_PI_4 * (y / x)) } else { (y, FRAC_PI_2 - FRAC_PI_4 * (x / y)) };
                    let (s, c) = phi.sin_cos();
                    Vec2::new(r * c, r * s)
                };
                assert!((p - q).abs().max_element() < 1e-6, "u {u}: {p} against {q}");
                assert!(p.length_squared() <= 1.0 + 1e-6, "u {u}: {p}");
            }
        }
    }
}
