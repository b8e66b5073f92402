//! N-channel spectra: up to four channels in one SIMD register.
//!
//! RGB rendering uses channels 0..3 (channel 3 is carried but ignored);
//! spectral rendering uses one channel per sampled wavelength (Mitsuba's
//! scalar_spectral samples four).

use glam::Vec4;

/// Channel values of a spectral quantity (reflectance, weight, IOR...).
pub type Spectrum = Vec4;

/// Largest number of channels a query can carry.
pub const MAX_CHANNELS: usize = 4;

/// A spectrum with the same value in every channel.
#[inline]
pub fn splat(v: f32) -> Spectrum {
    Vec4::splat(v)
}

/// True when every channel is finite.
#[inline]
pub fn is_finite(s: Spectrum) -> bool {
    s.is_finite()
}
