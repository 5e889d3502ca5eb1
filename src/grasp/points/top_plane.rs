//! Step 2 of stage 3: the object's top surface, a RANSAC plane among its upper points whose
//! normal is near up, refitted on a thin band.

use crate::grasp::points::PointsSettings;
use crate::math::{Point3, Vector3};
use crate::segment::plane::{Plane, RansacSettings, fit_plane_ransac};

/// The top surface: a RANSAC plane among the points within `settings.top_band_m` of the highest
/// one (along `up`) whose normal is within `settings.top_max_angle_deg` of up, with enough inliers,
/// refitted to the points within `settings.top_refine_band_m` of it. The normal points along up.
pub(crate) fn fit_top_plane(points: &[Point3], up: &Vector3, settings: &PointsSettings) -> Option<Plane> {
    let up = up.try_normalize(1e-12)?;
    let zmax = points.iter().map(|p| up.dot(&p.coords)).fold(f64::MIN, f64::max);
    let upper: Vec<Point3> = points
        .iter()
        .filter(|p| up.dot(&p.coords) >= zmax - settings.top_band_m)
        .copied()
        .collect();
    let stride = upper.len().div_ceil(settings.top_max_points.max(3)).max(1);
    let sample: Vec<Point3> = upper.iter().step_by(stride).copied().collect();
    if sample.len() < 3 {
        return None;
    }
    let max_angle = settings.top_max_angle_deg.to_radians();
    let min_inliers = settings
        .top_min_inliers
        .max((settings.top_min_inlier_fraction * sample.len() as f64).ceil() as usize);
    let ransac = RansacSettings {
        distance_threshold_m: settings.top_distance_threshold_m,
        max_iterations: settings.top_iterations,
        min_inliers,
        seed: settings.seed,
        normal_constraint: Some((up, max_angle)),
        ..RansacSettings::default()
    };
    let fit = fit_plane_ransac(&sample, &ransac)?;
    let orient = |p: Plane| {
        if p.normal.dot(&up) < 0.0 {
            Plane {
                normal: -p.normal,
                offset: -p.offset,
            }
        } else {
            p
        }
    };
    let mut plane = orient(fit.plane);
    for _ in 0..3 {
        let near: Vec<Point3> = upper
            .iter()
            .filter(|p| plane.signed_distance(p).abs() <= settings.top_refine_band_m)
            .copied()
            .collect();
        match Plane::from_points_least_squares(&near) {
            Some(p) => plane = orient(p),
            None => break,
        }
    }
    let ok =
        plane.normal.dot(&up).clamp(-1.0, 1.0).acos() <= max_angle + 1e-9 && fit.inliers.len() >= min_inliers;
    ok.then_some(plane)
}
