//! Judging grasp points against an object's optimal grasp (the blue lines of the paper's
//! Fig. 11): the grasp points should lie on parallel surfaces near the centre of the object.
//!
//! A grasp is the line through its two contact points p1, p2; its *midpoint* is (p1 + p2)/2 and
//! its *axis* is the direction p2 − p1, sign-free (a line has no direction, so p1 and p2 may be
//! swapped without changing the judgement).
//!
//! Two kinds of optimal grasp:
//! * [`OptimalAxis::Fixed`]: one optimal line direction, e.g. the normal of a box's pair of
//!   parallel faces that fit the gripper. Axis error: the angle between the two lines, in
//!   [0, π/2].
//! * [`OptimalAxis::AnyHorizontalThroughAxis`]: a body of revolution (a cylinder) whose axis
//!   runs along `axis_dir` through `centre`: every line through that axis and perpendicular to it
//!   is optimal (for an upright cylinder: every horizontal line through its centre line). Axis
//!   error: the angle of the grasp axis out of the plane perpendicular to `axis_dir`, in [0, π/2].
//!
//! Centre error, both kinds: the grasp midpoint's offset d = midpoint − centre is split into its
//! component a along the *band direction* (world up for `Fixed`, `axis_dir` for a body of
//! revolution) and the rest r. Along the band, an offset up to `half_band_m` is free: the error is
//! √(|r|² + max(0, |a| − half_band_m)²). For a cylinder with a band as tall as the graspable part
//! this is the distance of the midpoint from the cylinder axis at the grasp height while the
//! height lies within the band. With `half_band_m` = 0 it is the plain distance |d|.
//!
//! All positions are in the world frame, metres; angles radians.

use crate::math::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Which grasp axes are optimal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OptimalAxis {
    /// One optimal line direction (need not be unit; sign-free), world frame.
    Fixed(Vector3),
    /// Any line through the body's axis (through `centre` along `axis_dir`) and perpendicular to
    /// it; `axis_dir` need not be unit (z for an upright cylinder), world frame.
    AnyHorizontalThroughAxis {
        /// Direction of the body's axis of revolution.
        axis_dir: Vector3,
    },
}

/// An object's optimal grasp and how far a grasp may be from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimalGrasp {
    /// Centre of the optimal grasp (the object's centre at the optimal grasp height), world, m.
    pub centre: Point3,
    /// Which axes are optimal.
    pub axis_kind: OptimalAxis,
    /// Largest accepted centre error, metres.
    pub centre_tol_m: f64,
    /// Largest accepted axis error, radians.
    pub axis_tol_rad: f64,
    /// Half height of the band along the band direction in which the midpoint may lie at no
    /// cost, metres (0: the midpoint must be at `centre`).
    pub half_band_m: f64,
}

/// Tolerances as written in files (degrees for people): turned into an [`OptimalGrasp`] with
/// [`JudgeTolerances::optimal`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JudgeTolerances {
    /// Largest accepted centre error, metres (default 0.015).
    pub centre_tol_m: f64,
    /// Largest accepted axis error, degrees (default 15).
    pub axis_tol_deg: f64,
    /// Free half band along the band direction, metres (default 0.0).
    pub half_band_m: f64,
}

impl Default for JudgeTolerances {
    fn default() -> Self {
        JudgeTolerances {
            centre_tol_m: 0.015,
            axis_tol_deg: 15.0,
            half_band_m: 0.0,
        }
    }
}

impl JudgeTolerances {
    /// The optimal grasp at `centre` with axes `axis_kind` under these tolerances.
    pub fn optimal(&self, centre: Point3, axis_kind: OptimalAxis) -> OptimalGrasp {
        OptimalGrasp {
            centre,
            axis_kind,
            centre_tol_m: self.centre_tol_m,
            axis_tol_rad: self.axis_tol_deg.to_radians(),
            half_band_m: self.half_band_m,
        }
    }
}

/// How far a grasp is from the optimal one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Judgement {
    /// Centre error (see the module docs), metres, ≥ 0.
    pub centre_error_m: f64,
    /// Axis error, sign-free, radians in [0, π/2].
    pub axis_error_rad: f64,
    /// True when both errors are within their tolerances.
    pub ok: bool,
}

/// Why a grasp could not be judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum JudgeError {
    /// A contact point is not finite.
    #[error("grasp point is not finite")]
    NonFinitePoint,
    /// p1 and p2 coincide: the grasp has no axis.
    #[error("grasp points coincide, the grasp has no axis")]
    DegenerateGrasp,
    /// The optimal grasp's direction is zero or not finite, or a tolerance is negative or NaN.
    #[error("optimal grasp is malformed: {0}")]
    BadOptimal(&'static str),
}

/// Shortest accepted distance between p1 and p2, metres.
const MIN_GRASP_LENGTH_M: f64 = 1e-9;

/// The unit vector along `v`, if `v` is finite and not (nearly) zero.
fn unit(v: &Vector3) -> Option<Vector3> {
    let n = v.norm();
    (n.is_finite() && n > 1e-12).then(|| v / n)
}

/// Judges the grasp p1–p2 against `optimal`.
///
/// # Errors
/// [`JudgeError`] when a point is not finite, the points coincide or `optimal` is malformed.
pub fn try_judge(p1: &Point3, p2: &Point3, optimal: &OptimalGrasp) -> Result<Judgement, JudgeError> {
    if !(p1.coords.iter().chain(p2.coords.iter()).all(|c| c.is_finite())) {
        return Err(JudgeError::NonFinitePoint);
    }
    if !optimal.centre.coords.iter().all(|c| c.is_finite()) {
        return Err(JudgeError::BadOptimal("centre is not finite"));
    }
    let tolerances = [optimal.centre_tol_m, optimal.axis_tol_rad, optimal.half_band_m];
    if !tolerances.iter().all(|t| t.is_finite() && *t >= 0.0) {
        return Err(JudgeError::BadOptimal("tolerances must be finite and ≥ 0"));
    }
    let span = p2 - p1;
    if span.norm() < MIN_GRASP_LENGTH_M {
        return Err(JudgeError::DegenerateGrasp);
    }
    let grasp_axis = span.normalize();
    let (band_dir, axis_error_rad) = match optimal.axis_kind {
        OptimalAxis::Fixed(axis) => {
            let axis = unit(&axis).ok_or(JudgeError::BadOptimal("axis is zero or not finite"))?;
            (Vector3::z(), grasp_axis.dot(&axis).abs().min(1.0).acos())
        }
        OptimalAxis::AnyHorizontalThroughAxis { axis_dir } => {
            let dir = unit(&axis_dir).ok_or(JudgeError::BadOptimal("axis_dir is zero or not finite"))?;
            (dir, grasp_axis.dot(&dir).abs().min(1.0).asin())
        }
    };
    let midpoint = Point3::from((p1.coords + p2.coords) * 0.5);
    let centre_error_m = banded_distance(&(midpoint - optimal.centre), &band_dir, optimal.half_band_m);
    Ok(Judgement {
        centre_error_m,
        axis_error_rad,
        ok: centre_error_m <= optimal.centre_tol_m && axis_error_rad <= optimal.axis_tol_rad,
    })
}

/// Judges the grasp p1–p2 against `optimal`, never failing: a grasp that [`try_judge`] rejects
/// is judged not ok, with axis error π/2 (the largest possible) and as centre error the distance
/// of the nearer finite contact point from `optimal.centre` (`f64::MAX` when neither is finite),
/// so that results stay NaN-free.
pub fn judge(p1: &Point3, p2: &Point3, optimal: &OptimalGrasp) -> Judgement {
    match try_judge(p1, p2, optimal) {
        Ok(j) => j,
        Err(_) => {
            let centre_error_m = [p1, p2]
                .iter()
                .map(|p| (*p - optimal.centre).norm())
                .filter(|d| d.is_finite())
                .fold(f64::MAX, f64::min);
            Judgement {
                centre_error_m,
                axis_error_rad: std::f64::consts::FRAC_PI_2,
                ok: false,
            }
        }
    }
}

/// √(|r|² + max(0, |a| − half_band)²) for d split into a along the unit `band_dir` and r.
fn banded_distance(d: &Vector3, band_dir: &Vector3, half_band: f64) -> f64 {
    let a = d.dot(band_dir);
    let r = d - band_dir * a;
    let excess = (a.abs() - half_band).max(0.0);
    (r.norm_squared() + excess * excess).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};

    fn p(x: f64, y: f64, z: f64) -> Point3 {
        Point3::new(x, y, z)
    }

    fn boxed(centre: Point3, axis: Vector3) -> OptimalGrasp {
        OptimalGrasp {
            centre,
            axis_kind: OptimalAxis::Fixed(axis),
            centre_tol_m: 0.01,
            axis_tol_rad: 10f64.to_radians(),
            half_band_m: 0.0,
        }
    }

    fn cylinder(centre: Point3, half_band_m: f64) -> OptimalGrasp {
        OptimalGrasp {
            centre,
            axis_kind: OptimalAxis::AnyHorizontalThroughAxis {
                axis_dir: Vector3::z(),
            },
            centre_tol_m: 0.01,
            axis_tol_rad: 10f64.to_radians(),
            half_band_m,
        }
    }

    #[test]
    fn perfect_box_grasp_is_ok_and_sign_free() {
        let opt = boxed(p(0.5, 0.1, 0.05), Vector3::new(0.0, 2.0, 0.0));
        let j = try_judge(&p(0.5, 0.06, 0.05), &p(0.5, 0.14, 0.05), &opt).unwrap();
        assert!(j.centre_error_m < 1e-12 && j.axis_error_rad < 1e-7 && j.ok);
        let swapped = try_judge(&p(0.5, 0.14, 0.05), &p(0.5, 0.06, 0.05), &opt).unwrap();
        assert_eq!(j, swapped);
    }

    #[test]
    fn box_axis_error_is_the_angle_between_lines() {
        let opt = boxed(p(0.0, 0.0, 0.0), Vector3::x());
        // 45° in the xy plane, and 135° which is the same line as -45°: both 45°.
        for (a, b) in [
            (p(-1.0, -1.0, 0.0), p(1.0, 1.0, 0.0)),
            (p(1.0, -1.0, 0.0), p(-1.0, 1.0, 0.0)),
        ] {
            let j = try_judge(&a, &b, &opt).unwrap();
            assert!((j.axis_error_rad - FRAC_PI_4).abs() < 1e-12);
            assert!(!j.ok);
        }
        // Perpendicular: π/2.
        let j = try_judge(&p(0.0, -1.0, 0.0), &p(0.0, 1.0, 0.0), &opt).unwrap();
        assert!((j.axis_error_rad - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn box_centre_error_is_the_midpoint_distance() {
        let opt = boxed(p(0.0, 0.0, 0.0), Vector3::x());
        // Midpoint (0, 0.003, 0.004): 5 mm off, within 10 mm.
        let j = try_judge(&p(-0.04, 0.003, 0.004), &p(0.04, 0.003, 0.004), &opt).unwrap();
        assert!((j.centre_error_m - 0.005).abs() < 1e-12 && j.ok);
        let j = try_judge(&p(-0.04, 0.012, 0.0), &p(0.04, 0.012, 0.0), &opt).unwrap();
        assert!((j.centre_error_m - 0.012).abs() < 1e-12 && !j.ok);
    }

    #[test]
    fn cylinder_accepts_any_horizontal_axis_through_its_centre_line() {
        let opt = cylinder(p(0.3, 0.2, 0.06), 0.02);
        for k in 0..12 {
            let phi = k as f64 * FRAC_PI_6;
            let dir = Vector3::new(phi.cos(), phi.sin(), 0.0) * 0.03;
            // At a height 1.5 cm above the centre: inside the 2 cm band.
            let c = p(0.3, 0.2, 0.075);
            let j = try_judge(&(c - dir), &(c + dir), &opt).unwrap();
            assert!(j.axis_error_rad < 1e-7, "{phi}: {}", j.axis_error_rad);
            assert!(j.centre_error_m < 1e-12 && j.ok);
        }
    }

    #[test]
    fn cylinder_axis_error_is_the_tilt_out_of_the_horizontal() {
        let opt = cylinder(p(0.0, 0.0, 0.0), 0.0);
        // Tilted 30° up from horizontal.
        let d = Vector3::new(FRAC_PI_6.cos(), 0.0, FRAC_PI_6.sin());
        let j = try_judge(&Point3::from(-d), &Point3::from(d), &opt).unwrap();
        assert!((j.axis_error_rad - FRAC_PI_6).abs() < 1e-12 && !j.ok);
        // Vertical: π/2.
        let j = try_judge(&p(0.0, 0.0, -0.01), &p(0.0, 0.0, 0.01), &opt).unwrap();
        assert!((j.axis_error_rad - FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn cylinder_centre_error_is_distance_from_the_axis_then_outside_the_band() {
        let opt = cylinder(p(0.0, 0.0, 0.1), 0.02);
        // 3 mm off the axis sideways, 1 cm up: inside the band → 3 mm.
        let j = try_judge(&p(-0.03, 0.003, 0.11), &p(0.03, 0.003, 0.11), &opt).unwrap();
        assert!((j.centre_error_m - 0.003).abs() < 1e-12 && j.ok);
        // 3 mm off, 6 cm up: 4 cm above the band → √(3² + 40²) mm.
        let j = try_judge(&p(-0.03, 0.003, 0.16), &p(0.03, 0.003, 0.16), &opt).unwrap();
        assert!((j.centre_error_m - (0.003f64.powi(2) + 0.04f64.powi(2)).sqrt()).abs() < 1e-12);
        assert!(!j.ok);
    }

    #[test]
    fn tolerance_boundaries_are_inclusive() {
        let mut opt = boxed(p(0.0, 0.0, 0.0), Vector3::x());
        opt.centre_tol_m = 0.005;
        let j = try_judge(&p(-0.04, 0.005, 0.0), &p(0.04, 0.005, 0.0), &opt).unwrap();
        assert!(j.ok);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let opt = boxed(p(0.0, 0.0, 0.0), Vector3::x());
        let a = p(0.01, 0.0, 0.0);
        assert_eq!(try_judge(&a, &a, &opt), Err(JudgeError::DegenerateGrasp));
        assert_eq!(
            try_judge(&p(f64::NAN, 0.0, 0.0), &a, &opt),
            Err(JudgeError::NonFinitePoint)
        );
        let zero = boxed(p(0.0, 0.0, 0.0), Vector3::zeros());
        assert!(matches!(
            try_judge(&p(-1.0, 0.0, 0.0), &a, &zero),
            Err(JudgeError::BadOptimal(_))
        ));
        let j = judge(&a, &a, &opt);
        assert!(!j.ok && (j.centre_error_m - 0.01).abs() < 1e-12 && j.axis_error_rad == FRAC_PI_2);
        let j = judge(&p(f64::NAN, 0.0, 0.0), &p(f64::INFINITY, 0.0, 0.0), &opt);
        assert!(j.centre_error_m.is_finite() && j.axis_error_rad.is_finite() && !j.ok);
    }

    proptest::proptest! {
        #[test]
        fn judgement_is_symmetric_and_bounded(
            ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in -1.0..1.0f64,
            bx in -1.0..1.0f64, by in -1.0..1.0f64, bz in -1.0..1.0f64,
            cyl in proptest::bool::ANY,
        ) {
            let opt = if cyl { cylinder(p(0.1, 0.2, 0.3), 0.01) } else { boxed(p(0.1, 0.2, 0.3), Vector3::new(1.0, 1.0, 0.0)) };
            let (a, b) = (p(ax, ay, az), p(bx, by, bz));
            let j1 = judge(&a, &b, &opt);
            let j2 = judge(&b, &a, &opt);
            proptest::prop_assert!((j1.axis_error_rad - j2.axis_error_rad).abs() < 1e-9);
            proptest::prop_assert!((j1.centre_error_m - j2.centre_error_m).abs() < 1e-12);
            proptest::prop_assert!(j1.axis_error_rad >= 0.0 && j1.axis_error_rad <= FRAC_PI_2 + 1e-12);
            proptest::prop_assert!(j1.centre_error_m >= 0.0 && j1.centre_error_m.is_finite());
        }
    }
}
