//! Local shading frame helpers: z is the normal.

use glam::Vec3;

#[inline]
pub fn cos_theta(w: Vec3) -> f32 {
    w.z
}

#[inline]
pub fn cos2_theta(w: Vec3) -> f32 {
    w.z * w.z
}

#[inline]
pub fn sin2_theta(w: Vec3) -> f32 {
    (1.0 - w.z * w.z).max(0.0)
}

#[inline]
pub fn tan2_theta(w: Vec3) -> f32 {
    sin2_theta(w) / cos2_theta(w)
}

/// (sin φ, cos φ) of a direction; (0, 1) at the pole.
#[inline]
pub fn sincos_phi(w: Vec3) -> (f32, f32) {
    let s2 = w.x * w.x + w.y * w.y;
    if s2 <= 4.0 * f32::EPSILON {
        return (0.0, 1.0);
    }
    let inv = s2.sqrt().recip();
    ((w.y * inv).clamp(-1.0, 1.0), (w.x * inv).clamp(-1.0, 1.0))
}

/// Mirror `w` about the normal `m` (both pointing away from the surface).
#[inline]
pub fn reflect(w: Vec3, m: Vec3) -> Vec3 {
    2.0 * w.dot(m) * m - w
}

/// Mirror about the macro-surface normal z.
#[inline]
pub fn reflect_z(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// Refract `w` through the interface with normal `m`, where `eta` is the
/// relative IOR (inside over outside) on the side `m` points to. Returns the
/// refracted direction (pointing away from the interface on the other side),
/// or `None` under total internal reflection.
#[inline]
pub fn refract(w: Vec3, m: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = w.dot(m);
    let (eta, m, cos_i) = if cos_i < 0.0 { (1.0 / eta, -m, -cos_i) } else { (eta, m, cos_i) };
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(-w / eta + (cos_i / eta - cos_t) * m)
}

/// True when all components are finite and the vector is not zero.
#[inline]
pub fn is_valid_direction(w: Vec3) -> bool {
    w.is_finite() && w.length_squared() > 0.0
}

/// Normalise a direction given by a caller; `None` for NaN, Inf or zero.
#[inline]
pub fn sanitize(w: Vec3) -> Option<Vec3> {
    if !is_valid_direction(w) {
        return None;
    }
    let n = w.normalize();
    n.is_finite().then_some(n)
}

/// An orthonormal pair (t, b) completing the unit vector `n` to a
/// right-handed frame (t, b, n) (Duff et al. 2017, "Building an orthonormal
/// basis, revisited": continuous, and exact for every n but n = −z's
/// antipode of the branch it takes).
#[inline]
pub fn basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refract_obeys_snell_and_reverses() {
        let w = Vec3::new(0.6, 0.0, 0.8);
        let t = refract(w, Vec3::Z, 1.5).unwrap();
        // Snell: sin_i = eta sin_t
        assert!((0.6 - 1.5 * t.x.abs()).abs() < 1e-6);
        assert!(t.z < 0.0);
        let back = refract(t, Vec3::Z, 1.5).unwrap();
        assert!((back - w).length() < 1e-6);
    }

    #[test]
    fn total_internal_reflection_is_none() {
        // From inside glass (z < 0) at 60 degrees: sin = 0.866 > 1/1.5.
        let w = Vec3::new(0.866, 0.0, -0.5);
        assert!(refract(w, Vec3::Z, 1.5).is_none());
    }
}
