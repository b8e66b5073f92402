//! Fresnel reflectance: dielectric, conductor (complex IOR) and Schlick.

use crate::spectrum::Spectrum;
use glam::Vec4;

/// Unpolarised Fresnel reflectance of a dielectric interface.
///
/// `cos_theta_i` is the cosine of the incident direction with the normal;
/// a negative value means the ray arrives from the inside and the interface
/// is flipped (as pbrt's `FrDielectric`). `eta` is the relative IOR
/// (inside / outside). Returns `(F, cos_theta_t, eta_it, eta_ti)`, where
/// `cos_theta_t` carries the sign of the transmitted side (opposite to
/// `cos_theta_i`), `eta_it` is the IOR ratio along the ray and `eta_ti` its
/// inverse. Total internal reflection gives `F = 1`, `cos_theta_t = 0`.
/// Always inlined: its callers in the per-query paths (the coat's lobe, the
/// dielectric models) read a part of the result, and a call spills their
/// registers around it.
#[inline(always)]
pub fn dielectric(cos_theta_i: f32, eta: f32) -> (f32, f32, f32, f32) {
    let outside = cos_theta_i >= 0.0;
    let (eta_it, eta_ti) = if outside { (eta, 1.0 / eta) } else { (1.0 / eta, eta) };
    let cos_i = cos_theta_i.abs();
    let cos_t2 = 1.0 - (1.0 - cos_i * cos_i) * eta_ti * eta_ti;
    if eta == 1.0 {
        return (0.0, -cos_theta_i, 1.0, 1.0);
    }
    if cos_t2 <= 0.0 {
        return (1.0, 0.0, eta_it, eta_ti);
    }
    if cos_i == 0.0 {
        return (1.0, if outside { -cos_t2.sqrt() } else { cos_t2.sqrt() }, eta_it, eta_ti);
    }
    let cos_t = cos_t2.sqrt();
    let a_s = (cos_i - eta_it * cos_t) / (cos_i + eta_it * cos_t);
    let a_p = (cos_t - eta_it * cos_i) / (cos_t + eta_it * cos_i);
    let r = 0.5 * (a_s * a_s + a_p * a_p);
    (r, if outside { -cos_t } else { cos_t }, eta_it, eta_ti)
}

/// Unpolarised Fresnel reflectance of a conductor with complex relative IOR
/// `eta + i k`, per channel (Moeller, "Optics", 1988; the form Mitsuba uses).
/// `cos_theta_i` must lie in [0, 1]. Always inlined, as [`dielectric`]:
/// the conductors' eval and sample call it per query. A model that
/// evaluates one IOR many times holds a [`ConductorIor`] instead (the
/// same bits, its IOR's terms computed once).
#[inline(always)]
pub fn conductor(cos_theta_i: f32, eta: Spectrum, k: Spectrum) -> Spectrum {
    ConductorIor::new(eta, k).fresnel(cos_theta_i)
}

/// A conductor's complex IOR `eta + i k` with the terms of [`conductor`]
/// that depend on it alone, η² − k² and 4 k² η², computed once: a
/// `torrancesparrow` evaluates its Fresnel factor twice a path vertex, and
/// these terms were 7 vector operations of each (docs/bench.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConductorIor {
    pub eta: Spectrum,
    pub k: Spectrum,
    eta2_minus_k2: Spectrum,
    four_k2_eta2: Spectrum,
}

impl ConductorIor {
    #[inline(always)]
    pub fn new(eta: Spectrum, k: Spectrum) -> Self {
        // The operations of the expressions they replace, in their order,
        // so the same bits.
        Self { eta, k, eta2_minus_k2: eta * eta - k * k, four_k2_eta2: 4.0 * k * k * eta * eta }
    }

    /// [`conductor`] at `cos_theta_i` in [0, 1].
    #[inline(always)]
    pub fn fresnel(&self, cos_theta_i: f32) -> Spectrum {
        let c2 = Vec4::splat(cos_theta_i * cos_theta_i);
        let s2 = Vec4::ONE - c2;
        let s4 = s2 * s2;
        let temp1 = self.eta2_minus_k2 - s2;
        let a2pb2 = safe_sqrt4(temp1 * temp1 + self.four_k2_eta2);
        let a = safe_sqrt4(0.5 * (a2pb2 + temp1));
        let term1 = a2pb2 + c2;
        let term2 = 2.0 * cos_theta_i * a;
        let rs = (term1 - term2) / (term1 + term2);
        let term3 = a2pb2 * c2 + s4;
        let term4 = term2 * s2;
        let rp = rs * (term3 - term4) / (term3 + term4);
        // Clamped: where the IOR is (nearly) matched, eta = 1 and k = 0, the
        // differences above round to values like -1e-8 (found by lamina stability).
        (0.5 * (rs + rp)).clamp(Vec4::ZERO, Vec4::ONE)
    }
}

/// Schlick's approximation F0 + (1 - F0)(1 - cos)^5.
#[inline]
pub fn schlick(cos_theta_i: f32, f0: Spectrum) -> Spectrum {
    let m = (1.0 - cos_theta_i.clamp(0.0, 1.0)).powi(5);
    f0 + (Vec4::ONE - f0) * m
}

#[inline]
fn safe_sqrt4(v: Vec4) -> Vec4 {
    v.max(Vec4::ZERO).map(f32::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_normal_incidence_closed_form() {
        // ((n-1)/(n+1))^2 for n = 1.5 is 0.04.
        let (f, cos_t, _, _) = dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        assert!((cos_t + 1.0).abs() < 1e-6);
    }

    #[test]
    fn dielectric_tir_and_symmetry() {
        // Critical angle of glass from inside: sin = 1/1.5.
        let (f, ..) = dielectric(-0.5, 1.5);
        assert_eq!(f, 1.0);
        // Reciprocity of the interface: F from outside at theta_i equals F from
        // inside at theta_t.
        let (f_out, cos_t, ..) = dielectric(0.7, 1.5);
        let (f_in, ..) = dielectric(cos_t, 1.5);
        assert!((f_out - f_in).abs() < 1e-6);
    }

    #[test]
    fn conductor_reduces_to_dielectric_for_k0() {
        for c in [0.1f32, 0.5, 0.9, 1.0] {
            let f = conductor(c, Vec4::splat(1.5), Vec4::ZERO);
            let (d, ..) = dielectric(c, 1.5);
            assert!((f.x - d).abs() < 1e-5, "{c}: {} vs {d}", f.x);
        }
    }

    #[test]
    fn conductor_default_mirror_is_one() {
        // Mitsuba's material="none": eta = 0, k = 1 is a perfect mirror.
        let f = conductor(0.3, Vec4::ZERO, Vec4::ONE);
        assert!((f.x - 1.0).abs() < 1e-6);
    }
}
