//! Numeric aliases and frame conventions.
//!
//! * World frame: right-handed, z up, metres; the table top is the plane z = 0.
//! * Angles are radians in every API; degrees appear only in files meant for people
//!   (scene files, JSON/CSV results, reports) and are named `*_deg` there.
//! * A pose `Iso3` maps points of the child frame into the parent frame (`p_parent = pose * p_child`).

/// A point in metres.
pub type Point3 = nalgebra::Point3<f64>;
/// A direction or displacement in metres.
pub type Vector3 = nalgebra::Vector3<f64>;
/// A rigid transform (rotation + translation in metres).
pub type Iso3 = nalgebra::Isometry3<f64>;
/// A unit quaternion (rotation).
pub type UnitQuat = nalgebra::UnitQuaternion<f64>;
/// A 3x3 matrix.
pub type Matrix3 = nalgebra::Matrix3<f64>;
/// A 2D point (metres, in a plane's own coordinates).
pub type Point2 = nalgebra::Point2<f64>;
/// A 2D vector.
pub type Vector2 = nalgebra::Vector2<f64>;

/// The world's up direction (+z).
pub fn world_up() -> Vector3 {
    Vector3::z()
}

/// Degrees to radians.
pub fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Any unit vector orthogonal to `n` (which need not be normalised but must be non-zero).
pub fn any_orthogonal(n: &Vector3) -> Vector3 {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&a).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orthogonal_is_orthogonal_and_unit() {
        for n in [
            Vector3::x(),
            Vector3::y(),
            Vector3::z(),
            Vector3::new(1.0, 2.0, -3.0),
        ] {
            let o = any_orthogonal(&n);
            assert!(o.dot(&n).abs() < 1e-12);
            assert!((o.norm() - 1.0).abs() < 1e-12);
        }
    }
}
