//! Warps from the unit square to directions, with their densities.

use crate::frame::basis;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, TAU};

/// Shirley–Chiu concentric map of [0,1]^2 onto the unit disk.
#[inline]
pub fn square_to_disk_concentric(u: Vec2) -> Vec2 {
    let x = 2.0 * u.x - 1.0;
    let y = 2.0 * u.y - 1.0;
    if x == 0.0 && y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, phi) = if x.abs() > y.abs() { (x, FRAC_PI_4 * (y / x)) } else { (y, FRAC_PI_2 - FRAC_PI_4 * (x / y)) };
    let (s, c) = phi.sin_cos();
    Vec2::new(r * c, r * s)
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
