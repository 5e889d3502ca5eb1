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
pub(crate) fn any_orthogonal(n: &Vector3) -> Vector3 {
    let a = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    n.cross(&a).normalize()
}

/// The standard normal CDF Φ(x). Neither std nor the allowed crates offer it; this uses the
/// Abramowitz & Stegun 7.1.26 approximation of erf (absolute error below 1.5e-7, a hundred times
/// finer than the 1/65536 steps of `sensor::noise::RoundedGaussian`).
#[cfg(any(test, feature = "sim"))]
pub(crate) fn normal_cdf(x: f64) -> f64 {
    if x.is_nan() {
        return f64::NAN;
    }
    let z = x.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * z);
    let poly = t
        * (0.254_829_592
            + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erf = 1.0 - poly * (-z * z).exp();
    if x >= 0.0 {
        0.5 * (1.0 + erf)
    } else {
        0.5 * (1.0 - erf)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_cdf_matches_known_values() {
        assert!((normal_cdf(0.0) - 0.5).abs() < 1e-7);
        assert!((normal_cdf(1.0) - 0.841_344_746).abs() < 2e-7);
        assert!((normal_cdf(-1.96) - 0.024_997_895).abs() < 2e-7);
        assert!((normal_cdf(3.0) - 0.998_650_102).abs() < 2e-7);
        assert!(normal_cdf(-40.0) >= 0.0 && normal_cdf(40.0) <= 1.0);
    }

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
