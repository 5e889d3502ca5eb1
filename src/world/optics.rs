//! What the sensors see of a surface: the optical properties of one MuJoCo geom.
//!
//! The laser scanner is a red (≈ 650 nm) time-of-flight/triangulation scanner: how much of its
//! light comes back depends on the surface's diffuse reflectance in red, its gloss, and the
//! incidence angle. The camera sees the rendered colour and texture.

use serde::{Deserialize, Serialize};

/// Optical properties of one surface (one MuJoCo geom).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceOptics {
    /// Diffuse (Lambertian) albedo at the laser's red wavelength, 0..1. Blue and black
    /// surfaces are near 0, white and red cardboard near 0.8.
    pub red_reflectance: f64,
    /// Fraction of reflected light that is mirror-like (gloss, metallised foil, PET), 0..1.
    /// The mirror part returns to the scanner only near normal incidence.
    pub specularity: f64,
    /// Half-width of the specular lobe, degrees: the mirror part returns only when the angle
    /// between the surface normal and the ray is below this.
    pub specular_lobe_deg: f64,
    /// Fraction of light transmitted (clear plastic, glass), 0..1: it does not come back.
    pub transparency: f64,
}

impl SurfaceOptics {
    /// A surface the red laser does not see (the blue table).
    pub const INVISIBLE_TO_LASER: SurfaceOptics = SurfaceOptics {
        red_reflectance: 0.02,
        specularity: 0.0,
        specular_lobe_deg: 0.0,
        transparency: 0.0,
    };

    /// A matte robot part (grey anodised aluminium).
    pub const ROBOT: SurfaceOptics = SurfaceOptics {
        red_reflectance: 0.4,
        specularity: 0.2,
        specular_lobe_deg: 10.0,
        transparency: 0.0,
    };

    /// Checks ranges; returns the name of the first field out of range, with the expectation.
    pub fn check(&self) -> Result<(), (&'static str, &'static str)> {
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if !unit(self.red_reflectance) {
            return Err(("red_reflectance", "a number in 0..1"));
        }
        if !unit(self.specularity) {
            return Err(("specularity", "a number in 0..1"));
        }
        if !unit(self.transparency) {
            return Err(("transparency", "a number in 0..1"));
        }
        if !(self.specular_lobe_deg.is_finite() && (0.0..=90.0).contains(&self.specular_lobe_deg)) {
            return Err(("specular_lobe_deg", "degrees in 0..90"));
        }
        Ok(())
    }
}
