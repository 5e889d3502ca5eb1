//! The checks before ICP runs: every setting in its range, enough finite points in each cloud, a
//! finite initial transform, one finite normal or plane per target point.

use super::{IcpError, IcpSettings, ReferencePlane, RobustKernel};
use crate::cloud::normals::LocalPlane;
use crate::math::{Iso3, Point3, Vector3};

/// Fewest correspondences that can determine six degrees of freedom.
const MIN_DOF: usize = 6;

pub(super) fn check_inputs(
    source: &[Point3],
    target: &[Point3],
    initial: &Iso3,
    s: &IcpSettings,
) -> Result<(), IcpError> {
    validate_settings(s)?;
    for (cloud, points) in [("source", source), ("target", target)] {
        if points.len() < s.min_correspondences {
            return Err(IcpError::TooFewPoints {
                cloud,
                found: points.len(),
                needed: s.min_correspondences,
            });
        }
        let what = if cloud == "source" {
            "source point"
        } else {
            "target point"
        };
        if let Some(index) = points
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(IcpError::NonFinite { what, index });
        }
    }
    let finite = initial
        .translation
        .vector
        .iter()
        .chain(initial.rotation.coords.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Err(IcpError::NonFinite {
            what: "initial transform",
            index: 0,
        });
    }
    Ok(())
}

pub(super) fn check_normals(target: &[Point3], normals: &[Vector3]) -> Result<(), IcpError> {
    if normals.len() != target.len() {
        return Err(IcpError::NormalCountMismatch {
            points: target.len(),
            normals: normals.len(),
        });
    }
    match normals.iter().position(|n| !n.iter().all(|v| v.is_finite())) {
        Some(index) => Err(IcpError::NonFinite {
            what: "target normal",
            index,
        }),
        None => Ok(()),
    }
}

pub(super) fn check_planes(target: &[Point3], planes: &[LocalPlane]) -> Result<(), IcpError> {
    if planes.len() != target.len() {
        return Err(IcpError::NormalCountMismatch {
            points: target.len(),
            normals: planes.len(),
        });
    }
    let finite = |p: &LocalPlane| {
        p.normal
            .iter()
            .chain(p.centroid.coords.iter())
            .all(|v| v.is_finite())
    };
    match planes.iter().position(|p| !finite(p)) {
        Some(index) => Err(IcpError::NonFinite {
            what: "target plane",
            index,
        }),
        None => Ok(()),
    }
}

fn validate_settings(s: &IcpSettings) -> Result<(), IcpError> {
    let bad = |field, expected| Err(IcpError::InvalidSettings { field, expected });
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if s.max_iterations == 0 {
        return bad("max_iterations", "at least 1");
    }
    if !positive(s.final_correspondence_m) {
        return bad("final_correspondence_m", "a finite distance > 0");
    }
    if !positive(s.max_correspondence_m) || s.max_correspondence_m < s.final_correspondence_m {
        return bad(
            "max_correspondence_m",
            "a finite distance >= final_correspondence_m",
        );
    }
    if !(positive(s.correspondence_shrink) && s.correspondence_shrink <= 1.0) {
        return bad("correspondence_shrink", "a factor in (0, 1]");
    }
    if !(positive(s.trim_fraction) && s.trim_fraction <= 1.0) {
        return bad("trim_fraction", "a fraction in (0, 1]");
    }
    let kernel_ok = match s.kernel {
        RobustKernel::None => true,
        RobustKernel::Huber { k } => positive(k),
        RobustKernel::Tukey { c } => positive(c),
    };
    if !kernel_ok {
        return bad("kernel", "a finite tuning constant > 0");
    }
    if !positive(s.min_kernel_scale_m) {
        return bad("min_kernel_scale_m", "a finite distance > 0");
    }
    if s.min_correspondences < MIN_DOF {
        return bad("min_correspondences", "at least 6");
    }
    if s.source_sample != 0 && s.source_sample < s.min_correspondences {
        return bad("source_sample", "0 (all points) or at least min_correspondences");
    }
    if !(s.translation_tolerance_m.is_finite() && s.translation_tolerance_m >= 0.0) {
        return bad("translation_tolerance_m", "a finite distance >= 0");
    }
    if !(s.rotation_tolerance_rad.is_finite() && s.rotation_tolerance_rad >= 0.0) {
        return bad("rotation_tolerance_rad", "a finite angle >= 0");
    }
    if !(s.observability_ratio.is_finite() && (0.0..1.0).contains(&s.observability_ratio)) {
        return bad("observability_ratio", "a fraction in [0, 1)");
    }
    let plane_ok = |r: &ReferencePlane| {
        r.offset.is_finite() && r.normal.iter().all(|v| v.is_finite()) && (r.normal.norm() - 1.0).abs() < 1e-6
    };
    if !s.reference_planes.iter().all(plane_ok) {
        return bad("reference_planes", "unit normals and finite offsets");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::icp_point_to_plane;
    use super::super::tests::corner;
    use super::*;
    use crate::register::icp::IcpResult;

    #[test]
    fn bad_settings_and_inputs_are_errors() {
        let (target, normals) = corner();
        let id = Iso3::identity();
        let run = |s: &IcpSettings| icp_point_to_plane(&target, &target, &normals, &id, s);
        let field = |r: Result<IcpResult, IcpError>| match r {
            Err(IcpError::InvalidSettings { field, .. }) => field,
            other => panic!("expected InvalidSettings, got {other:?}"),
        };
        let d = IcpSettings::default();
        assert_eq!(
            field(run(&IcpSettings {
                max_iterations: 0,
                ..d.clone()
            })),
            "max_iterations"
        );
        assert_eq!(
            field(run(&IcpSettings {
                trim_fraction: 0.0,
                ..d.clone()
            })),
            "trim_fraction"
        );
        assert_eq!(
            field(run(&IcpSettings {
                final_correspondence_m: f64::NAN,
                ..d.clone()
            })),
            "final_correspondence_m"
        );
        assert_eq!(
            field(run(&IcpSettings {
                max_correspondence_m: 0.001,
                ..d.clone()
            })),
            "max_correspondence_m"
        );
        assert_eq!(
            field(run(&IcpSettings {
                kernel: RobustKernel::Tukey { c: -1.0 },
                ..d.clone()
            })),
            "kernel"
        );
        assert_eq!(
            field(run(&IcpSettings {
                min_correspondences: 3,
                ..d.clone()
            })),
            "min_correspondences"
        );
        assert_eq!(
            field(run(&IcpSettings {
                source_sample: 10,
                ..d.clone()
            })),
            "source_sample"
        );
        let bad_initial = Iso3::translation(f64::NAN, 0.0, 0.0);
        assert_eq!(
            icp_point_to_plane(&target, &target, &normals, &bad_initial, &d),
            Err(IcpError::NonFinite {
                what: "initial transform",
                index: 0
            })
        );
        assert_eq!(
            icp_point_to_plane(&target, &target, &normals[1..], &id, &d),
            Err(IcpError::NormalCountMismatch {
                points: target.len(),
                normals: target.len() - 1
            })
        );
    }
}
