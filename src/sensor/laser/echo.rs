//! The laser's return model: the echo of a surface ([`EchoModel`]), the seeded per-ray draw that
//! decides its detection, and what became of a ray ([`RayOutcome`]).

use serde::{Deserialize, Serialize};

use crate::sensor::noise;
use crate::world::optics::{LaserReturnModel, SurfaceOptics};

/// The light a surface returns to the scanner at the reference range, as fractions of the
/// emitted light.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Echo {
    /// Lambertian part.
    pub diffuse: f64,
    /// Mirror part (largest at normal incidence, falling smoothly with the incidence angle).
    pub specular: f64,
}

impl Echo {
    /// Total returned intensity.
    pub(crate) fn total(&self) -> f64 {
        self.diffuse + self.specular
    }
}

/// The return model of one surface, prepared for fast evaluation (see the [`laser`](super) module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EchoModel {
    /// `ρ·(1−transparency)·(1−specularity)` with `ρ` the red reflectance times the reflectance
    /// scale (clamped to 0..1): the diffuse return at normal incidence and the reference range.
    pub diffuse_gain: f64,
    /// `(1−transparency)·specularity`: the mirror return at normal incidence.
    pub specular_gain: f64,
    /// `ln 2 / tan²(lobe)`: the mirror part is `specular_gain·exp(−tan²θ·lobe_rate)`; infinite
    /// for a zero lobe (no mirror return).
    pub lobe_rate: f64,
}

impl EchoModel {
    /// The model of a surface with these optics (assumed to pass [`SurfaceOptics::check`]; a
    /// label band is not looked at: pass [`SurfaceOptics::at_height`]'s result for a hit) under
    /// the lab's return model (its reflectance scale).
    pub(crate) fn new(optics: &SurfaceOptics, returns: &LaserReturnModel) -> Self {
        let kept = 1.0 - optics.transparency;
        let tan_lobe = optics.specular_lobe_deg.to_radians().tan();
        EchoModel {
            diffuse_gain: returns.scaled_reflectance(optics.red_reflectance)
                * kept
                * (1.0 - optics.specularity),
            specular_gain: kept * optics.specularity,
            lobe_rate: if tan_lobe > 0.0 {
                std::f64::consts::LN_2 / (tan_lobe * tan_lobe)
            } else {
                f64::INFINITY
            },
        }
    }

    /// The echo at the reference range at an incidence whose cosine (between the ray and the
    /// surface normal, sign ignored) is `cos_incidence`.
    pub(crate) fn echo(&self, cos_incidence: f64) -> Echo {
        let c = cos_incidence.abs().min(1.0);
        let specular = if self.specular_gain > 0.0 && c > 0.0 && self.lobe_rate.is_finite() {
            let tan2 = (1.0 - c * c).max(0.0) / (c * c);
            self.specular_gain * (-tan2 * self.lobe_rate).exp()
        } else {
            0.0
        };
        Echo {
            diffuse: self.diffuse_gain * c,
            specular,
        }
    }

    /// Received power (fraction of the emitted power, relative to a target at the reference
    /// range) at incidence cosine `cos_incidence` and range `range_m` (metres).
    pub(crate) fn received_power(&self, cos_incidence: f64, range_m: f64, returns: &LaserReturnModel) -> f64 {
        self.echo(cos_incidence).total() * returns.range_gain(range_m)
    }

    /// Probability that the ray is detected, 0..1.
    pub(crate) fn detection_probability(
        &self,
        cos_incidence: f64,
        range_m: f64,
        returns: &LaserReturnModel,
    ) -> f64 {
        returns.detection_probability(self.received_power(cos_incidence, range_m, returns))
    }

    /// What the scanner makes of this echo for a ray whose uniform draw (0..1) is `draw`: it
    /// returns when `draw` is below the detection probability. A lost ray is counted as lost to
    /// the mirror (`DroppedSpecular`) when the surface's mirror part would have been detected at
    /// least half the time at normal incidence at this range, and as lost dark otherwise.
    pub(crate) fn outcome(
        &self,
        cos_incidence: f64,
        range_m: f64,
        draw: f64,
        returns: &LaserReturnModel,
    ) -> RayOutcome {
        if draw < self.detection_probability(cos_incidence, range_m, returns) {
            RayOutcome::Returned
        } else if self.specular_gain * returns.range_gain(range_m) >= returns.detection_threshold {
            RayOutcome::DroppedSpecular
        } else {
            RayOutcome::DroppedDark
        }
    }
}

/// The uniform number (0..1) that decides whether ray `ray` of a scan with seed `seed` is
/// detected: a hash of the two alone (SplitMix64 finaliser, see [`noise::derive_seed`]), so a
/// ray's fate depends on nothing else: not on other rays, the order of evaluation or threads.
pub(crate) fn detection_draw(seed: u64, ray: usize) -> f64 {
    let bits = noise::derive_seed(noise::derive_seed(seed, DETECTION_TAG), ray as u64);
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Tag of the detection draws in [`noise::derive_seed`] (ASCII "laserdet"), apart from the
/// sequential streams of [`noise`].
const DETECTION_TAG: u64 = 0x6c61_7365_7264_6574;

/// What became of one ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum RayOutcome {
    /// Hit nothing the scanner sees within range.
    NoHit,
    /// Came back: the ray is a point of the cloud.
    Returned,
    /// Hit a surface that absorbs or transmits too much red light (blue, black, clear) and was
    /// not detected.
    DroppedDark,
    /// Hit a glossy surface whose mirror return would have been seen near normal incidence but
    /// was mirrored away at this incidence, and was not detected.
    DroppedSpecular,
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn optics(r: f64, s: f64, lobe: f64, t: f64) -> SurfaceOptics {
        SurfaceOptics {
            red_reflectance: r,
            specularity: s,
            specular_lobe_deg: lobe,
            transparency: t,
            label: None,
        }
    }

    /// The hard-threshold limit (spread 0) at the reference range: the former model's cases.
    fn hard() -> LaserReturnModel {
        LaserReturnModel {
            detection_spread_ln: 0.0,
            ..Default::default()
        }
    }

    #[test]
    fn echo_model_matches_the_formula() {
        let r = LaserReturnModel::default();
        let at_ref = r.reference_range_m;
        let matte = EchoModel::new(&optics(0.7, 0.0, 0.0, 0.0), &r);
        assert!((matte.echo(1.0).total() - 0.7).abs() < 1e-12);
        assert!((matte.echo(0.5).total() - 0.35).abs() < 1e-12);
        assert!(
            (matte.echo(-0.5).total() - 0.35).abs() < 1e-12,
            "the normal's sign does not matter"
        );
        // Inverse-square range law.
        assert!((matte.received_power(0.5, 2.0 * at_ref, &r) - 0.35 / 4.0).abs() < 1e-12);
        assert_eq!(matte.outcome(0.5, at_ref, 0.999, &hard()), RayOutcome::Returned);
        assert_eq!(matte.outcome(0.1, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);

        let blue = EchoModel::new(&SurfaceOptics::INVISIBLE_TO_LASER, &r);
        assert_eq!(blue.outcome(1.0, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);
        assert!(
            blue.detection_probability(1.0, at_ref, &r) < 1e-4,
            "the blue table is ~4σ below"
        );

        let glossy = EchoModel::new(&optics(0.7, 0.9, 10.0, 0.0), &r);
        assert!((glossy.diffuse_gain - 0.07).abs() < 1e-12);
        // The lobe: full at normal incidence, half at its half-width, smoothly less beyond.
        assert!((glossy.echo(1.0).specular - 0.9).abs() < 1e-12);
        let at = |deg: f64| glossy.echo(deg.to_radians().cos()).specular;
        assert!((at(10.0) - 0.45).abs() < 1e-9, "{}", at(10.0));
        assert!(at(5.0) > 0.45 && at(15.0) < 0.45 && at(15.0) > 0.0);
        assert!(at(40.0) < 1e-6 && at(60.0) < 1e-20);
        assert_eq!(glossy.outcome(1.0, at_ref, 0.999, &hard()), RayOutcome::Returned);
        assert_eq!(
            glossy.outcome(30f64.to_radians().cos(), at_ref, 0.0, &hard()),
            RayOutcome::DroppedSpecular
        );

        let clear = EchoModel::new(&optics(0.8, 0.0, 0.0, 0.95), &r);
        assert!((clear.echo(1.0).total() - 0.04).abs() < 1e-12);
        assert_eq!(clear.outcome(1.0, at_ref, 0.0, &hard()), RayOutcome::DroppedDark);

        let no_lobe = EchoModel::new(&optics(0.0, 1.0, 0.0, 0.0), &r);
        assert_eq!(no_lobe.echo(1.0).specular, 0.0, "a zero lobe never mirrors back");

        // The reflectance scale multiplies the red reflectance, clamped to 1.
        let scaled = LaserReturnModel {
            reflectance_scale: 1.3,
            ..r
        };
        assert!((EchoModel::new(&optics(0.5, 0.0, 0.0, 0.0), &scaled).diffuse_gain - 0.65).abs() < 1e-12);
        assert_eq!(
            EchoModel::new(&optics(0.9, 0.0, 0.0, 0.0), &scaled).diffuse_gain,
            1.0
        );
    }

    #[test]
    fn detection_draws_are_uniform_and_per_ray() {
        let draws: Vec<f64> = (0..20_000).map(|i| detection_draw(7, i)).collect();
        assert!(draws.iter().all(|u| (0.0..1.0).contains(u)));
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
        let below = draws.iter().filter(|&&u| u < 0.1).count() as f64 / draws.len() as f64;
        assert!((below - 0.1).abs() < 0.01, "{below}");
        assert_eq!(
            detection_draw(7, 123),
            draws[123],
            "a pure function of seed and ray"
        );
        assert_ne!(detection_draw(8, 123), draws[123]);
    }

    proptest! {
        /// The return probability of a surface falls smoothly with incidence and range: it never
        /// rises when the ray turns away from the normal or the range grows.
        #[test]
        fn detection_never_rises_with_incidence_or_range(
            rho in 0.0f64..1.0, spec in 0.0f64..1.0, lobe in 0.0f64..30.0, t in 0.0f64..1.0,
            c in 0.0f64..1.0, dc in 0.0f64..0.1, range in 0.2f64..3.0, dr in 0.0f64..0.5,
        ) {
            let r = LaserReturnModel::default();
            let m = EchoModel::new(&optics(rho, spec, lobe, t), &r);
            let here = m.detection_probability((c + dc).min(1.0), range, &r);
            prop_assert!(m.detection_probability(c, range, &r) <= here + 1e-12);
            prop_assert!(m.detection_probability((c + dc).min(1.0), range + dr, &r) <= here + 1e-12);
        }
    }
}
