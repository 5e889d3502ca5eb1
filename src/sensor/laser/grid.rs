//! The scanner's organised pan × tilt grid of rays: its shape, each cell's angles, the rays'
//! world directions, and aiming the scanner ([`LaserScanner::look_at`],
//! [`LaserScanner::fit_window`]).

use super::scanner::{LaserError, LaserScanner, invalid};
use crate::math::{Iso3, Point3, Vector3};

/// Number of grid lines from `min` to `max` (inclusive) at `step`.
pub(super) fn line_count(range: (f64, f64), step: f64) -> usize {
    ((range.1 - range.0) / step + 1e-9).floor() as usize + 1
}

impl LaserScanner {
    /// Grid size `(width, height)` = (columns along pan, rows along tilt). Meaningful for
    /// settings that pass [`LaserScanner::validate`].
    pub fn grid_shape(&self) -> (usize, usize) {
        (
            line_count(self.pan_range_deg, self.pan_step_deg),
            line_count(self.tilt_range_deg, self.tilt_step_deg),
        )
    }

    /// Number of rays of one scan.
    pub fn ray_count(&self) -> usize {
        let (w, h) = self.grid_shape();
        w * h
    }

    /// Pan and tilt of grid cell (`row`, `col`), radians (see the grid convention of [`LaserScanner`]).
    pub(crate) fn ray_angles(&self, row: usize, col: usize) -> (f64, f64) {
        let pan = self.pan_range_deg.1 - col as f64 * self.pan_step_deg;
        let tilt = self.tilt_range_deg.1 - row as f64 * self.tilt_step_deg;
        (pan.to_radians(), tilt.to_radians())
    }

    /// Unit direction of the ray at `pan`, `tilt` (radians) in the scanner frame.
    #[cfg(test)]
    pub(crate) fn direction_local(pan: f64, tilt: f64) -> Vector3 {
        let (sp, cp) = pan.sin_cos();
        let (st, ct) = tilt.sin_cos();
        Vector3::new(ct * cp, ct * sp, st)
    }

    /// The scanner origin (where all rays start), world frame, metres.
    pub fn origin(&self) -> Point3 {
        Point3::from(self.pose.translation.vector)
    }

    /// A scanner pose at `origin` whose forward axis points at `target` and whose left axis is
    /// horizontal (no roll). `None` when `target` is at `origin` or straight above or below it.
    pub fn look_at(origin: Point3, target: Point3) -> Option<Iso3> {
        let forward = target - origin;
        let horizontal = forward.x.hypot(forward.y);
        if !(horizontal > 1e-12 && forward.z.is_finite()) {
            return None;
        }
        let yaw = forward.y.atan2(forward.x);
        let pitch_down = (-forward.z).atan2(horizontal);
        let rotation = crate::math::UnitQuat::from_axis_angle(&Vector3::z_axis(), yaw)
            * crate::math::UnitQuat::from_axis_angle(&Vector3::y_axis(), pitch_down);
        Some(Iso3::from_parts(origin.coords.into(), rotation))
    }

    /// Sets the pan and tilt windows to the smallest ones that cover `points` (world frame, for
    /// example the table corners and the corners of the space above it) from the current pose,
    /// widened by `margin_deg` on every side and clipped to the valid ranges. Steps are kept.
    ///
    /// # Errors
    /// [`LaserError::NoPoints`] for an empty slice, [`LaserError::PointBehind`] for a point that
    /// is not in front of the scanner (scanner-frame x ≤ 0) or not finite, and
    /// [`LaserError::InvalidSetting`] for a negative or non-finite margin.
    pub fn fit_window(&mut self, points: &[Point3], margin_deg: f64) -> Result<(), LaserError> {
        if !(margin_deg.is_finite() && margin_deg >= 0.0) {
            return Err(invalid("margin_deg", format!("degrees >= 0, found {margin_deg}")));
        }
        if points.is_empty() {
            return Err(LaserError::NoPoints);
        }
        let inverse = self.pose.inverse();
        let (mut pan, mut tilt) = (
            (f64::INFINITY, f64::NEG_INFINITY),
            (f64::INFINITY, f64::NEG_INFINITY),
        );
        for (index, p) in points.iter().enumerate() {
            let local = inverse * p;
            if !(local.x > 0.0 && local.coords.iter().all(|v| v.is_finite())) {
                return Err(LaserError::PointBehind {
                    index,
                    point: [p.x, p.y, p.z],
                });
            }
            let a = local.y.atan2(local.x).to_degrees();
            let t = local.z.atan2(local.x.hypot(local.y)).to_degrees();
            pan = (pan.0.min(a), pan.1.max(a));
            tilt = (tilt.0.min(t), tilt.1.max(t));
        }
        self.pan_range_deg = ((pan.0 - margin_deg).max(-180.0), (pan.1 + margin_deg).min(180.0));
        self.tilt_range_deg = ((tilt.0 - margin_deg).max(-90.0), (tilt.1 + margin_deg).min(90.0));
        Ok(())
    }

    /// World-frame unit directions of all rays, in grid order (row-major).
    pub fn ray_directions(&self) -> Vec<[f64; 3]> {
        let (w, h) = self.grid_shape();
        let m = *self.pose.rotation.to_rotation_matrix().matrix();
        let pans: Vec<(f64, f64)> = (0..w).map(|c| self.ray_angles(0, c).0.sin_cos()).collect();
        let mut out = Vec::with_capacity(w * h);
        for row in 0..h {
            let (st, ct) = self.ray_angles(row, 0).1.sin_cos();
            for &(sp, cp) in &pans {
                let d = m * Vector3::new(ct * cp, ct * sp, st);
                out.push([d.x, d.y, d.z]);
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn angles_follow_the_frame_convention() {
        let d = |p: f64, t: f64| LaserScanner::direction_local(p.to_radians(), t.to_radians());
        assert!((d(0.0, 0.0) - Vector3::x()).norm() < 1e-12);
        assert!(
            (d(90.0, 0.0) - Vector3::y()).norm() < 1e-12,
            "positive pan turns left"
        );
        assert!(
            (d(0.0, 90.0) - Vector3::z()).norm() < 1e-12,
            "positive tilt looks up"
        );
        let s = LaserScanner {
            pan_range_deg: (-10.0, 20.0),
            tilt_range_deg: (-5.0, 5.0),
            ..Default::default()
        };
        let (w, h) = s.grid_shape();
        assert_eq!((w, h), (301, 101));
        let (p0, t0) = s.ray_angles(0, 0);
        assert!((p0 - 20f64.to_radians()).abs() < 1e-12 && (t0 - 5f64.to_radians()).abs() < 1e-12);
        let (p1, t1) = s.ray_angles(h - 1, w - 1);
        assert!((p1 + 10f64.to_radians()).abs() < 1e-9 && (t1 + 5f64.to_radians()).abs() < 1e-9);
        let dirs = s.ray_directions();
        assert_eq!(dirs.len(), w * h);
        let expect = s.pose.rotation * LaserScanner::direction_local(p1, t1);
        let got = dirs[(h - 1) * w + w - 1];
        assert!((Vector3::new(got[0], got[1], got[2]) - expect).norm() < 1e-12);
    }

    #[test]
    fn look_at_aims_the_forward_axis() {
        let origin = Point3::new(0.3, -1.0, 0.8);
        let target = Point3::new(0.1, 0.2, 0.0);
        let pose = LaserScanner::look_at(origin, target).unwrap();
        let forward = pose.rotation * Vector3::x();
        assert!((forward - (target - origin).normalize()).norm() < 1e-12);
        assert!(
            (pose.rotation * Vector3::y()).z.abs() < 1e-12,
            "no roll: the left axis is horizontal"
        );
        assert!((pose.rotation * Vector3::z()).z > 0.0, "up stays up");
        assert!(LaserScanner::look_at(origin, origin + Vector3::z()).is_none());
        assert!(LaserScanner::look_at(origin, origin).is_none());
    }

    #[test]
    fn fit_window_refuses_bad_input() {
        let mut s = LaserScanner::default();
        assert_eq!(s.fit_window(&[], 1.0), Err(LaserError::NoPoints));
        let behind = s.origin() - s.pose.rotation * Vector3::x();
        assert!(matches!(
            s.fit_window(&[behind], 1.0),
            Err(LaserError::PointBehind { index: 0, .. })
        ));
        assert!(s.fit_window(&[Point3::origin()], -1.0).is_err());
    }

    proptest! {
        #[test]
        fn fitted_window_covers_the_points(
            pts in proptest::collection::vec((-0.5f64..0.5, -0.4f64..0.4, 0.0f64..0.3), 1..20),
            margin in 0.0f64..3.0,
        ) {
            let mut s = LaserScanner::default();
            let points: Vec<Point3> = pts.iter().map(|&(x, y, z)| Point3::new(x, y, z)).collect();
            s.fit_window(&points, margin).unwrap();
            s.validate().unwrap();
            let inverse = s.pose.inverse();
            for p in &points {
                let l = inverse * p;
                let pan = l.y.atan2(l.x).to_degrees();
                let tilt = l.z.atan2(l.x.hypot(l.y)).to_degrees();
                prop_assert!(pan >= s.pan_range_deg.0 + margin - 1e-9 && pan <= s.pan_range_deg.1 - margin + 1e-9);
                prop_assert!(tilt >= s.tilt_range_deg.0 + margin - 1e-9 && tilt <= s.tilt_range_deg.1 - margin + 1e-9);
            }
        }
    }
}
