//! What the sensors see of a surface: the optical properties of one MuJoCo geom, and the laser's
//! detection model.
//!
//! The laser scanner is a red (≈ 650 nm) time-of-flight/triangulation scanner: how much of its
//! light comes back depends on the surface's diffuse reflectance in red, its gloss, its
//! transparency, the incidence angle and the range; whether that light is detected is a smooth
//! function of the received power ([`LaserReturnModel`]). The camera sees the rendered colour and
//! texture.
//!
//! A surface may carry a **label band** ([`LabelBand`]): a horizontal band of the object (between
//! two heights in the object frame) whose optics differ from the rest of the surface, as the
//! opaque printed label on a clear bottle. The same rule holds for every object.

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
    /// Half-width at half maximum of the specular lobe, degrees: the mirror part that returns
    /// falls to half at this incidence angle (see the laser's return model).
    pub specular_lobe_deg: f64,
    /// Fraction of light transmitted (clear plastic, glass), 0..1: it does not come back.
    pub transparency: f64,
    /// A band of the object with its own optics (a label), object frame; `None` for a surface
    /// that is the same everywhere.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<LabelBand>,
}

/// A horizontal band of an object whose surface differs from the rest (the printed label on a
/// clear bottle): every point of the object's surface whose height `z` in the object frame
/// (metres above its bottom) lies in `z_range_m` has these optics instead of the body's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LabelBand {
    /// (lowest, highest) height of the band in the object frame, metres, lowest ≤ highest.
    pub z_range_m: [f64; 2],
    /// Diffuse albedo of the band at the laser's red wavelength, 0..1.
    pub red_reflectance: f64,
    /// Mirror-like fraction of the band's reflection, 0..1.
    pub specularity: f64,
    /// Half-width at half maximum of the band's specular lobe, degrees.
    pub specular_lobe_deg: f64,
    /// Fraction of light the band transmits, 0..1. Default 0 (an opaque label).
    #[serde(default)]
    pub transparency: f64,
}

impl LabelBand {
    /// The band's surface as a plain [`SurfaceOptics`] (without a band of its own).
    pub fn surface(&self) -> SurfaceOptics {
        SurfaceOptics {
            red_reflectance: self.red_reflectance,
            specularity: self.specularity,
            specular_lobe_deg: self.specular_lobe_deg,
            transparency: self.transparency,
            label: None,
        }
    }

    /// Whether the height `z` (object frame, metres) lies in the band (ends included).
    pub fn contains(&self, z: f64) -> bool {
        z >= self.z_range_m[0] && z <= self.z_range_m[1]
    }
}

impl SurfaceOptics {
    /// A surface the red laser does not see (the blue table). Blue pigments (phthalocyanine,
    /// ultramarine) absorb strongly above 600 nm: a few per cent of red light is diffusely
    /// reflected.
    pub const INVISIBLE_TO_LASER: SurfaceOptics = SurfaceOptics {
        red_reflectance: 0.02,
        specularity: 0.0,
        specular_lobe_deg: 0.0,
        transparency: 0.0,
        label: None,
    };

    /// A matte robot part (grey anodised aluminium).
    pub const ROBOT: SurfaceOptics = SurfaceOptics {
        red_reflectance: 0.4,
        specularity: 0.2,
        specular_lobe_deg: 10.0,
        transparency: 0.0,
        label: None,
    };

    /// The optics at height `z` of the object frame (metres): the label band's where `z` lies in
    /// it, the body's elsewhere.
    #[cfg(test)]
    pub(crate) fn at_height(&self, z: f64) -> SurfaceOptics {
        match &self.label {
            Some(band) if band.contains(z) => band.surface(),
            _ => SurfaceOptics { label: None, ..*self },
        }
    }

    /// Checks ranges; returns the name of the first field out of range (dotted for the label
    /// band, `label.…`), with the expectation.
    pub fn check(&self) -> Result<(), (&'static str, &'static str)> {
        check_surface(
            self.red_reflectance,
            self.specularity,
            self.specular_lobe_deg,
            self.transparency,
        )?;
        if let Some(band) = &self.label {
            let [lo, hi] = band.z_range_m;
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return Err((
                    "label.z_range_m",
                    "[lowest, highest] heights in metres, lowest <= highest",
                ));
            }
            check_surface(
                band.red_reflectance,
                band.specularity,
                band.specular_lobe_deg,
                band.transparency,
            )
            .map_err(|(field, expected)| {
                let dotted = match field {
                    "red_reflectance" => "label.red_reflectance",
                    "specularity" => "label.specularity",
                    "transparency" => "label.transparency",
                    _ => "label.specular_lobe_deg",
                };
                (dotted, expected)
            })?;
        }
        Ok(())
    }
}

fn check_surface(
    red_reflectance: f64,
    specularity: f64,
    specular_lobe_deg: f64,
    transparency: f64,
) -> Result<(), (&'static str, &'static str)> {
    let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
    if !unit(red_reflectance) {
        return Err(("red_reflectance", "a number in 0..1"));
    }
    if !unit(specularity) {
        return Err(("specularity", "a number in 0..1"));
    }
    if !unit(transparency) {
        return Err(("transparency", "a number in 0..1"));
    }
    if !(specular_lobe_deg.is_finite() && (0.0..=90.0).contains(&specular_lobe_deg)) {
        return Err(("specular_lobe_deg", "degrees in 0..90"));
    }
    Ok(())
}

/// How the laser turns received power into a detection (models/world.toml `[laser]`).
///
/// The received power of a ray, relative to the emitted power, is
/// `P = (ρ·s_ρ·(1−t)·(1−s)·cos θ + (1−t)·s·L(θ)) · (R_ref / R)²` for a surface of red reflectance
/// `ρ` (times `reflectance_scale` = `s_ρ`, clamped to 0..1), transparency `t`, specularity `s`,
/// incidence `θ` and range `R` (the lidar equation for an extended target: Lambertian `cos θ`,
/// inverse-square range), with the mirror lobe `L(θ) = exp(−ln 2·tan²θ / tan²θ_lobe)`
/// (a Beckmann facet-slope distribution with half maximum at the lobe angle). The ray is detected
/// with probability `Φ(ln(P / detection_threshold) / detection_spread_ln)`: a threshold detector
/// whose received power fluctuates log-normally from spot to spot (speckle, print, detector
/// noise). A spread of 0 is the hard threshold (the limit of the smooth model).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserReturnModel {
    /// Received power (fraction of the emitted power, at `reference_range_m`) detected half the
    /// time, > 0. Default 0.08.
    pub detection_threshold: f64,
    /// Standard deviation of the natural log of the received power from spot to spot, ≥ 0
    /// (0 = a hard threshold). Default 0.3.
    pub detection_spread_ln: f64,
    /// Range at which the received power is `ρ·cos θ` (the inverse-square law is normalised
    /// there), metres, > 0. Default 1.0.
    pub reference_range_m: f64,
    /// Factor on every surface's red reflectance (the result clamped to 0..1), ≥ 0. Default 1.
    pub reflectance_scale: f64,
}

impl Default for LaserReturnModel {
    fn default() -> Self {
        LaserReturnModel {
            detection_threshold: 0.08,
            detection_spread_ln: 0.3,
            reference_range_m: 1.0,
            reflectance_scale: 1.0,
        }
    }
}

impl LaserReturnModel {
    /// Checks every field; returns the name of the first bad one and what was expected.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("detection_threshold", self.detection_threshold),
            ("reference_range_m", self.reference_range_m),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((field, format!("a positive number, found {v}")));
            }
        }
        for (field, v) in [
            ("detection_spread_ln", self.detection_spread_ln),
            ("reflectance_scale", self.reflectance_scale),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err((field, format!("a number >= 0, found {v}")));
            }
        }
        Ok(())
    }

    /// The red reflectance the laser works with: `red_reflectance · reflectance_scale`, clamped
    /// to 0..1.
    pub(crate) fn scaled_reflectance(&self, red_reflectance: f64) -> f64 {
        (red_reflectance * self.reflectance_scale).clamp(0.0, 1.0)
    }

    /// The inverse-square factor `(R_ref / range)²` (range in metres; a range of 0 is taken as
    /// 1 mm, so the factor stays finite).
    pub fn range_gain(&self, range_m: f64) -> f64 {
        let r = range_m.max(1e-3);
        (self.reference_range_m / r).powi(2)
    }

    /// Probability that a ray whose received power is `power` (fraction of the emitted power,
    /// inverse-square law applied) is detected, 0..1: continuous and non-decreasing in `power`,
    /// 0 for no power, ½ at `detection_threshold`.
    pub fn detection_probability(&self, power: f64) -> f64 {
        if power.is_nan() || power <= 0.0 {
            return 0.0;
        }
        let log_ratio = (power / self.detection_threshold).ln();
        if self.detection_spread_ln <= 0.0 {
            return if log_ratio >= 0.0 { 1.0 } else { 0.0 };
        }
        crate::math::normal_cdf(log_ratio / self.detection_spread_ln).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn clear_with_label() -> SurfaceOptics {
        SurfaceOptics {
            red_reflectance: 0.0,
            specularity: 1.0,
            specular_lobe_deg: 3.0,
            transparency: 0.9,
            label: Some(LabelBand {
                z_range_m: [0.04, 0.11],
                red_reflectance: 0.6,
                specularity: 0.2,
                specular_lobe_deg: 10.0,
                transparency: 0.0,
            }),
        }
    }

    #[test]
    fn the_label_band_holds_between_its_heights() {
        let o = clear_with_label();
        assert_eq!(o.at_height(0.02).transparency, 0.9);
        assert_eq!(o.at_height(0.04).red_reflectance, 0.6);
        assert_eq!(o.at_height(0.08).transparency, 0.0);
        assert_eq!(o.at_height(0.11).specularity, 0.2);
        assert_eq!(o.at_height(0.12).specularity, 1.0);
        assert!(o.at_height(0.08).label.is_none() && o.at_height(0.2).label.is_none());
        let plain = SurfaceOptics::ROBOT;
        assert_eq!(plain.at_height(0.3), plain);
    }

    #[test]
    fn bad_optics_name_the_field() {
        let mut o = clear_with_label();
        o.check().unwrap();
        o.label.as_mut().unwrap().z_range_m = [0.1, 0.05];
        assert_eq!(o.check().unwrap_err().0, "label.z_range_m");
        let mut o = clear_with_label();
        o.label.as_mut().unwrap().specularity = 1.5;
        assert_eq!(o.check().unwrap_err().0, "label.specularity");
        let mut o = clear_with_label();
        o.transparency = -0.1;
        assert_eq!(o.check().unwrap_err().0, "transparency");
        let bad = LaserReturnModel {
            detection_threshold: 0.0,
            ..Default::default()
        };
        assert_eq!(bad.check().unwrap_err().0, "detection_threshold");
        let bad = LaserReturnModel {
            reflectance_scale: f64::NAN,
            ..Default::default()
        };
        assert_eq!(bad.check().unwrap_err().0, "reflectance_scale");
    }

    #[test]
    fn the_label_table_parses_from_toml() {
        let text = "red_reflectance = 0.0\nspecularity = 1.0\nspecular_lobe_deg = 3.0\ntransparency = 0.9\n\
                    [label]\nz_range_m = [0.04, 0.11]\nred_reflectance = 0.6\nspecularity = 0.2\nspecular_lobe_deg = 10.0\n";
        let o: SurfaceOptics = toml::from_str(text).unwrap();
        assert_eq!(o, clear_with_label());
        let no_band: SurfaceOptics = toml::from_str(
            "red_reflectance = 0.5\nspecularity = 0.1\nspecular_lobe_deg = 8.0\ntransparency = 0.0\n",
        )
        .unwrap();
        assert!(no_band.label.is_none());
        assert!(toml::from_str::<SurfaceOptics>(&format!("{text}colour = 1\n")).is_err());
    }

    #[test]
    fn detection_is_half_at_the_threshold_and_hard_without_spread() {
        let m = LaserReturnModel::default();
        assert!((m.detection_probability(0.08) - 0.5).abs() < 1e-6);
        assert_eq!(m.detection_probability(0.0), 0.0);
        assert_eq!(m.detection_probability(f64::NAN), 0.0);
        // One spread below and above: Φ(∓1).
        let below = m.detection_probability(0.08 * (-0.3f64).exp());
        assert!((below - 0.158_655).abs() < 1e-5, "{below}");
        let hard = LaserReturnModel {
            detection_spread_ln: 0.0,
            ..m
        };
        assert_eq!(hard.detection_probability(0.0799), 0.0);
        assert_eq!(hard.detection_probability(0.08), 1.0);
        assert!((m.range_gain(0.5) - 4.0).abs() < 1e-12);
        assert_eq!(m.scaled_reflectance(0.9), 0.9);
        let bright = LaserReturnModel {
            reflectance_scale: 1.3,
            ..m
        };
        assert_eq!(bright.scaled_reflectance(0.9), 1.0, "clamped to 1");
        assert!((bright.scaled_reflectance(0.5) - 0.65).abs() < 1e-12);
    }

    /// The shipped files, with one value changed, must name the bad field.
    fn shipped(file: &str) -> (std::path::PathBuf, String) {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(file);
        let text = std::fs::read_to_string(&path).unwrap();
        (path, text)
    }

    #[test]
    fn a_label_outside_the_object_or_a_bad_laser_setting_is_named() {
        use crate::world::config::WorldConfig;
        use crate::world::objects::ObjectSpec;
        let (path, text) = shipped("objects/cappy.toml");
        let good: ObjectSpec = toml::from_str(&text).unwrap();
        good.validate(&path).unwrap();
        assert!(
            good.optics.label.is_some(),
            "the shipped Cappy has its label band"
        );
        let bad: ObjectSpec =
            toml::from_str(&text.replace("z_range_m = [0.045, 0.115]", "z_range_m = [0.045, 0.3]")).unwrap();
        let e = bad.validate(&path).unwrap_err().to_string();
        assert!(
            e.contains("cappy.toml") && e.contains("optics.label.z_range_m"),
            "{e}"
        );

        let (path, text) = shipped("world.toml");
        let world: WorldConfig = toml::from_str(&text).unwrap();
        world.validate(&path).unwrap();
        assert_eq!(world.laser.reflectance_scale, 1.0);
        let bad: WorldConfig =
            toml::from_str(&text.replace("reflectance_scale = 1.0", "reflectance_scale = -0.5")).unwrap();
        let e = bad.validate(&path).unwrap_err().to_string();
        assert!(
            e.contains("world.toml") && e.contains("laser.reflectance_scale"),
            "{e}"
        );
    }

    proptest! {
        /// No cliff: the detection probability never decreases with the power, and a small
        /// change of power changes it a little (its slope is at most φ(0)/(σ·P) ≈ 1.33/P).
        #[test]
        fn detection_is_monotone_and_continuous_in_power(
            p in 1e-4f64..2.0,
            rel in 0.0f64..1e-3,
            threshold in 0.01f64..0.3,
            spread in 0.05f64..1.0,
        ) {
            let m = LaserReturnModel {
                detection_threshold: threshold,
                detection_spread_ln: spread,
                ..Default::default()
            };
            let q = p * (1.0 + rel);
            let (a, b) = (m.detection_probability(p), m.detection_probability(q));
            prop_assert!((0.0..=1.0).contains(&a));
            prop_assert!(b >= a - 1e-12, "P_d({q}) = {b} < P_d({p}) = {a}");
            // Lipschitz in ln P with constant φ(0)/σ, plus the erf approximation's error.
            let bound = (1.0 + rel).ln() * 0.398_942_3 / spread + 4e-7;
            prop_assert!(b - a <= bound, "a jump of {} over a power step of {rel}", b - a);
        }
    }
}
