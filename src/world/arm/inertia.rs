//! Mass properties of the hand's solid parts (boxes, cylinders, spheres, capsules) and their combination about a
//! common centre of mass.

use crate::grasp::gripper::HandShape;
use crate::math::{Matrix3, Vector3};

/// Mass properties of a solid box (half extents) about its centre, in its own axes.
fn box_inertia(mass: f64, half: &Vector3) -> Matrix3 {
    let (a, b, c) = (2.0 * half.x, 2.0 * half.y, 2.0 * half.z);
    Matrix3::from_diagonal(&Vector3::new(
        mass * (b * b + c * c) / 12.0,
        mass * (a * a + c * c) / 12.0,
        mass * (a * a + b * b) / 12.0,
    ))
}

/// Mass properties of a solid cylinder along z about its centre.
fn cylinder_inertia(mass: f64, radius: f64, half_length: f64) -> Matrix3 {
    let l = 2.0 * half_length;
    let t = mass * (3.0 * radius * radius + l * l) / 12.0;
    Matrix3::from_diagonal(&Vector3::new(t, t, mass * radius * radius / 2.0))
}

/// Combines point-mass-distributed parts (mass, centre, inertia about the centre in the body axes)
/// into one inertial about the common centre (parallel axis theorem).
pub(super) fn combine_inertia(parts: &[(f64, Vector3, Matrix3)]) -> (f64, Vector3, Matrix3) {
    let mass: f64 = parts.iter().map(|p| p.0).sum();
    let com = parts.iter().fold(Vector3::zeros(), |acc, p| acc + p.1 * p.0) / mass;
    let inertia = parts.iter().fold(Matrix3::zeros(), |acc, (m, c, i)| {
        let d = c - com;
        acc + i + (Matrix3::identity() * d.dot(&d) - d * d.transpose()) * *m
    });
    (mass, com, inertia)
}

pub(super) fn shape_volume(shape: &HandShape) -> f64 {
    match shape {
        HandShape::Box { half, .. } => 8.0 * half.x * half.y * half.z,
        HandShape::Cylinder {
            radius, half_length, ..
        } => std::f64::consts::PI * radius * radius * 2.0 * half_length,
        HandShape::Sphere { radius, .. } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        HandShape::Capsule {
            radius, half_length, ..
        } => std::f64::consts::PI * radius * radius * (2.0 * half_length + 4.0 / 3.0 * radius),
    }
}

pub(super) fn shape_inertia(shape: &HandShape, mass: f64) -> (Vector3, Matrix3) {
    let (pose, local) = match shape {
        HandShape::Box { pose, half, .. } => (pose, box_inertia(mass, half)),
        HandShape::Cylinder {
            pose,
            radius,
            half_length,
            ..
        } => (pose, cylinder_inertia(mass, *radius, *half_length)),
        HandShape::Sphere { pose, radius, .. } => {
            (pose, Matrix3::from_diagonal_element(0.4 * mass * radius * radius))
        }
        // Approximated as the cylinder of the same radius and volume (length 2 h + 4 r / 3).
        HandShape::Capsule {
            pose,
            radius,
            half_length,
            ..
        } => (
            pose,
            cylinder_inertia(mass, *radius, *half_length + 2.0 / 3.0 * radius),
        ),
    };
    let r = pose.rotation.to_rotation_matrix();
    (
        pose.translation.vector,
        r.matrix() * local * r.matrix().transpose(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn combined_inertia_of_two_points_follows_parallel_axes() {
        let parts = [
            (1.0, Vector3::new(-1.0, 0.0, 0.0), Matrix3::zeros()),
            (1.0, Vector3::new(1.0, 0.0, 0.0), Matrix3::zeros()),
        ];
        let (m, c, i) = combine_inertia(&parts);
        assert_eq!(m, 2.0);
        assert!(c.norm() < 1e-15);
        assert!(
            (i[(1, 1)] - 2.0).abs() < 1e-12 && (i[(2, 2)] - 2.0).abs() < 1e-12 && i[(0, 0)].abs() < 1e-12
        );
    }
}
