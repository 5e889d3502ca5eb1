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
//! Centre error, both kinds: the paper's optimal grasping points lie "on parallel surfaces near
//! the centre of the objects", within a "pre-defined range" (Fig. 11's blue lines). The grasp
//! midpoint's offset d = midpoint − centre is split into its component a along the *band
//! direction* (up for `Fixed`, `axis_dir` for a body of revolution), for `Fixed` its component b
//! along the faces (horizontal and perpendicular to the optimal axis), and the rest r (along the
//! optimal axis, i.e. how far the mirrored back point is off the back face's mirror image). An
//! offset a within the range `band_m` = [lo, hi] and |b| within `face_half_m` is free; beyond, the
//! excess counts: error = √(|r|² + excess(a)² + excess(b)²). With a band and a face range of zero
//! this is the plain distance |d|. The ranges come from each object's geometry by one rule
//! ([`crate::world::objects::ObjectSpec::judge_range`]).
//!
//! All positions are in one frame (the frame the judged cloud places the object in), metres;
//! angles radians.

use crate::math::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Which grasp axes are optimal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub(crate) enum OptimalAxis {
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
pub(crate) struct OptimalGrasp {
    /// Centre of the optimal grasp (the object's centre at the optimal grasp height), metres.
    pub centre: Point3,
    /// Which axes are optimal.
    pub axis_kind: OptimalAxis,
    /// The up direction (need not be unit): the band direction of a `Fixed` optimal axis.
    pub up: Vector3,
    /// Largest accepted centre error, metres.
    pub centre_tol_m: f64,
    /// Largest accepted axis error, radians.
    pub axis_tol_rad: f64,
    /// The range [lo, hi] (lo ≤ 0 ≤ hi) of the midpoint's offset from `centre` along the band
    /// direction that is free, metres.
    pub band_m: [f64; 2],
    /// Half the range of the midpoint's offset along the faces that is free, metres (`Fixed` only).
    pub face_half_m: f64,
}

/// Tolerances and ranges as written in files (degrees for people): turned into an
/// [`OptimalGrasp`] with [`JudgeTolerances::optimal`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(crate) struct JudgeTolerances {
    /// Largest accepted centre error, metres (default 0.015).
    pub centre_tol_m: f64,
    /// Largest accepted axis error, degrees (default 15).
    pub axis_tol_deg: f64,
    /// Free range of the midpoint along the band direction relative to the centre, metres
    /// (default [0, 0]).
    pub band_m: [f64; 2],
    /// Free half range along the faces, metres (default 0).
    pub face_half_m: f64,
}

impl Default for JudgeTolerances {
    fn default() -> Self {
        JudgeTolerances {
            centre_tol_m: 0.015,
            axis_tol_deg: 15.0,
            band_m: [0.0, 0.0],
            face_half_m: 0.0,
        }
    }
}

impl JudgeTolerances {
    /// The optimal grasp at `centre` with axes `axis_kind` (band direction `up` for a fixed axis)
    /// under these tolerances.
    pub(crate) fn optimal(&self, centre: Point3, axis_kind: OptimalAxis, up: Vector3) -> OptimalGrasp {
        OptimalGrasp {
            centre,
            axis_kind,
            up,
            centre_tol_m: self.centre_tol_m,
            axis_tol_rad: self.axis_tol_deg.to_radians(),
            band_m: self.band_m,
            face_half_m: self.face_half_m,
        }
    }

    /// These tolerances with the free ranges (band and faces) scaled by `factor` about the centre
    /// (the sensitivity study's judge range); tolerances unchanged.
    pub(crate) fn with_range_scale(&self, factor: f64) -> JudgeTolerances {
        JudgeTolerances {
            band_m: [self.band_m[0] * factor, self.band_m[1] * factor],
            face_half_m: self.face_half_m * factor,
            ..*self
        }
    }
}

/// One object's judge range as a campaign used it (after its `[judge] range_scale`), for
/// `run.json` and the report. Heights above the table in the object frame; millimetres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JudgeRange {
    /// Height of the optimal grasp, mm.
    pub height_mm: f64,
    /// Lowest and highest midpoint height that is free, mm.
    pub height_range_mm: [f64; 2],
    /// Free half range along the faces, mm (0 for a body of revolution).
    pub face_half_range_mm: f64,
    /// Centre tolerance beyond the free range, mm.
    pub centre_tol_mm: f64,
    /// Axis tolerance, degrees.
    pub axis_tol_deg: f64,
}

/// How far a grasp is from the optimal one.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Judgement {
    /// Centre error (see the module docs), metres, ≥ 0.
    pub centre_error_m: f64,
    /// Signed offset of the midpoint from the centre along the band direction (height), metres.
    pub band_offset_m: f64,
    /// Signed offset of the midpoint along the faces, metres (0 for a body of revolution).
    pub face_offset_m: f64,
    /// Axis error, sign-free, radians in [0, π/2].
    pub axis_error_rad: f64,
    /// True when both errors are within their tolerances.
    pub ok: bool,
}

/// Why a grasp could not be judged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub(crate) enum JudgeError {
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
pub(crate) fn try_judge(p1: &Point3, p2: &Point3, optimal: &OptimalGrasp) -> Result<Judgement, JudgeError> {
    if !(p1.coords.iter().chain(p2.coords.iter()).all(|c| c.is_finite())) {
        return Err(JudgeError::NonFinitePoint);
    }
    if !optimal.centre.coords.iter().all(|c| c.is_finite()) {
        return Err(JudgeError::BadOptimal("centre is not finite"));
    }
    let tolerances = [
        optimal.centre_tol_m,
        optimal.axis_tol_rad,
        -optimal.band_m[0],
        optimal.band_m[1],
        optimal.face_half_m,
    ];
    if !tolerances.iter().all(|t| t.is_finite() && *t >= 0.0) {
        return Err(JudgeError::BadOptimal(
            "tolerances must be finite and ≥ 0, the band must contain 0",
        ));
    }
    let span = p2 - p1;
    if span.norm() < MIN_GRASP_LENGTH_M {
        return Err(JudgeError::DegenerateGrasp);
    }
    let grasp_axis = span.normalize();
    let (band_dir, face_dir, axis_error_rad) = match optimal.axis_kind {
        OptimalAxis::Fixed(axis) => {
            let axis = unit(&axis).ok_or(JudgeError::BadOptimal("axis is zero or not finite"))?;
            let up = unit(&optimal.up).ok_or(JudgeError::BadOptimal("up is zero or not finite"))?;
            // The faces run along up (the band) and along up × axis.
            let face = unit(&up.cross(&axis));
            (up, face, grasp_axis.dot(&axis).abs().min(1.0).acos())
        }
        OptimalAxis::AnyHorizontalThroughAxis { axis_dir } => {
            let dir = unit(&axis_dir).ok_or(JudgeError::BadOptimal("axis_dir is zero or not finite"))?;
            (dir, None, grasp_axis.dot(&dir).abs().min(1.0).asin())
        }
    };
    let midpoint = Point3::from((p1.coords + p2.coords) * 0.5);
    let d = midpoint - optimal.centre;
    let band_offset_m = d.dot(&band_dir);
    let face_offset_m = face_dir.map_or(0.0, |f| d.dot(&f));
    let rest = d - band_dir * band_offset_m - face_dir.map_or(Vector3::zeros(), |f| f * face_offset_m);
    let band_excess = (band_offset_m - optimal.band_m[1])
        .max(optimal.band_m[0] - band_offset_m)
        .max(0.0);
    let face_excess = (face_offset_m.abs() - optimal.face_half_m).max(0.0);
    let centre_error_m = (rest.norm_squared() + band_excess * band_excess + face_excess * face_excess).sqrt();
    Ok(Judgement {
        centre_error_m,
        band_offset_m,
        face_offset_m,
        axis_error_rad,
        ok: centre_error_m <= optimal.centre_tol_m && axis_error_rad <= optimal.axis_tol_rad,
    })
}

/// Judges the grasp p1–p2 against `optimal`, never failing: a grasp that [`try_judge`] rejects
/// is judged not ok, with axis error π/2 (the largest possible) and as centre error the distance
/// of the nearer finite contact point from `optimal.centre` (`f64::MAX` when neither is finite),
/// so that results stay NaN-free.
pub(crate) fn judge(p1: &Point3, p2: &Point3, optimal: &OptimalGrasp) -> Judgement {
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
                band_offset_m: 0.0,
                face_offset_m: 0.0,
                axis_error_rad: std::f64::consts::FRAC_PI_2,
                ok: false,
            }
        }
    }
}

/// Judges the grasp p1–p2 against each of an object's equally good optimal grasps (a square
/// box's two face pairs: [`crate::world::objects::ObjectSpec::optimal_axes_local`]) and keeps the
/// best judgement: an accepted one before a rejected one, then the smaller axis error, then the
/// smaller centre error (the first in `optimal`'s order on a tie). `None` when `optimal` is empty.
pub(crate) fn judge_best(p1: &Point3, p2: &Point3, optimal: &[OptimalGrasp]) -> Option<Judgement> {
    optimal.iter().map(|o| judge(p1, p2, o)).reduce(|best, j| {
        let key = |j: &Judgement| (!j.ok, j.axis_error_rad, j.centre_error_m);
        let (a, b) = (key(&best), key(&j));
        let better = (!b.0 && a.0) || (b.0 == a.0 && (b.1, b.2) < (a.1, a.2));
        if better { j } else { best }
    })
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
            up: Vector3::z(),
            centre_tol_m: 0.01,
            axis_tol_rad: 10f64.to_radians(),
            band_m: [0.0, 0.0],
            face_half_m: 0.0,
        }
    }

    fn cylinder(centre: Point3, half_band_m: f64) -> OptimalGrasp {
        OptimalGrasp {
            centre,
            axis_kind: OptimalAxis::AnyHorizontalThroughAxis {
                axis_dir: Vector3::z(),
            },
            up: Vector3::z(),
            centre_tol_m: 0.01,
            axis_tol_rad: 10f64.to_radians(),
            band_m: [-half_band_m, half_band_m],
            face_half_m: 0.0,
        }
    }

    /// A box 60 mm wide (faces along y), grasped across x, whose range is the central half of
    /// its 100 mm height (±25 mm) and of its faces (±15 mm): a grasp at the top of the range
    /// passes, just outside fails; so along the faces; the centre tolerance adds on top.
    #[test]
    fn box_range_boundaries() {
        let mut opt = boxed(p(0.0, 0.0, 0.05), Vector3::x());
        opt.band_m = [-0.025, 0.025];
        opt.face_half_m = 0.015;
        opt.centre_tol_m = 0.005;
        let at = |y: f64, z: f64| try_judge(&p(-0.02, y, z), &p(0.02, y, z), &opt).unwrap();
        // Top of the range, and the tolerance beyond it.
        assert!(at(0.0, 0.075).ok && at(0.0, 0.075).centre_error_m < 1e-12);
        assert!(at(0.0, 0.08).ok && (at(0.0, 0.08).centre_error_m - 0.005).abs() < 1e-12);
        assert!(!at(0.0, 0.0801).ok);
        assert!(!at(0.0, 0.0199).ok && at(0.0, 0.0201).ok);
        // Along the faces (y): ±15 mm free, then 5 mm of tolerance.
        assert!(at(0.015, 0.05).ok && at(-0.0199, 0.05).ok && !at(0.0201, 0.05).ok);
        // Both excesses add in quadrature: 4 mm + 4 mm beyond → 5.66 mm > 5 mm.
        assert!(!at(0.019, 0.079).ok);
        // Along the grasp axis (the mirrored point's error) nothing is free.
        let j = try_judge(&p(-0.014, 0.0, 0.05), &p(0.026, 0.0, 0.05), &opt).unwrap();
        assert!((j.centre_error_m - 0.006).abs() < 1e-12 && !j.ok);
        // The signed offsets are reported.
        let j = at(0.01, 0.07);
        assert!((j.band_offset_m - 0.02).abs() < 1e-12 && (j.face_offset_m.abs() - 0.01).abs() < 1e-12);
    }

    /// A cylinder's range holds at every azimuth: a grasp through the axis at the top of the
    /// band passes from any direction, 1 mm above the band plus the tolerance fails.
    #[test]
    fn cylinder_range_at_any_azimuth() {
        let mut opt = cylinder(p(0.2, 0.1, 0.08), 0.04);
        opt.centre_tol_m = 0.008;
        for k in 0..24 {
            let phi = k as f64 * std::f64::consts::PI / 12.0;
            let dir = Vector3::new(phi.cos(), phi.sin(), 0.0) * 0.033;
            let c = p(0.2, 0.1, 0.12);
            assert!(try_judge(&(c - dir), &(c + dir), &opt).unwrap().ok, "{phi}");
            let c = p(0.2, 0.1, 0.1281);
            assert!(!try_judge(&(c - dir), &(c + dir), &opt).unwrap().ok, "{phi}");
        }
    }

    #[test]
    fn range_scale_scales_the_free_ranges_only() {
        let t = JudgeTolerances {
            centre_tol_m: 0.01,
            axis_tol_deg: 15.0,
            band_m: [-0.02, 0.03],
            face_half_m: 0.01,
        };
        let s = t.with_range_scale(2.0);
        assert_eq!(
            (s.band_m, s.face_half_m, s.centre_tol_m),
            ([-0.04, 0.06], 0.02, 0.01)
        );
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

    /// A square box has two optimal face pairs: a grasp across either is accepted, one across
    /// the diagonal is not (the judge's `judge_best` over both).
    #[test]
    fn both_face_pairs_of_a_square_box_are_accepted() {
        let both = [
            boxed(p(0.0, 0.0, 0.05), Vector3::x()),
            boxed(p(0.0, 0.0, 0.05), Vector3::y()),
        ];
        let across_x = judge_best(&p(-0.025, 0.0, 0.05), &p(0.025, 0.0, 0.05), &both).unwrap();
        let across_y = judge_best(&p(0.0, -0.025, 0.05), &p(0.0, 0.025, 0.05), &both).unwrap();
        assert!(across_x.ok && across_y.ok, "{across_x:?} {across_y:?}");
        assert!(!judge(&p(0.0, -0.025, 0.05), &p(0.0, 0.025, 0.05), &both[0]).ok);
        let diagonal = judge_best(&p(-0.02, -0.02, 0.05), &p(0.02, 0.02, 0.05), &both).unwrap();
        assert!(!diagonal.ok && (diagonal.axis_error_rad.to_degrees() - 45.0).abs() < 1e-9);
        assert!(judge_best(&p(0.0, 0.0, 0.0), &p(0.1, 0.0, 0.0), &[]).is_none());
    }
}
