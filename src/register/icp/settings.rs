//! The settings of ICP: [`IcpSettings`], the robust kernel on the residuals and the reference
//! planes known in the target frame.

use crate::cloud::normals::NormalSettings;
use crate::math::Vector3;

/// Robust weight function applied to point-to-plane residuals divided by the robust scale.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum RobustKernel {
    /// Plain least squares: every kept correspondence has weight 1.
    None,
    /// Huber: weight 1 up to `k` robust scales, `k / u` beyond (`u` = |r| / scale).
    Huber {
        /// Threshold in robust scales (1.345 is the usual 95 %-efficiency choice).
        k: f64,
    },
    /// Tukey's biweight: `(1 - (u / c)²)²` below `c` robust scales, 0 beyond.
    Tukey {
        /// Cut-off in robust scales (4.685 is the usual 95 %-efficiency choice).
        c: f64,
    },
}

impl Default for RobustKernel {
    /// Tukey with `c = 4.685`.
    fn default() -> Self {
        RobustKernel::Tukey { c: 4.685 }
    }
}

impl RobustKernel {
    /// The weight of a residual of `u` robust scales (`u >= 0`), in `[0, 1]`.
    pub(crate) fn weight(&self, u: f64) -> f64 {
        match *self {
            RobustKernel::None => 1.0,
            RobustKernel::Huber { k } => {
                if u <= k {
                    1.0
                } else {
                    k / u
                }
            }
            RobustKernel::Tukey { c } => {
                if u < c {
                    let t = 1.0 - (u / c) * (u / c);
                    t * t
                } else {
                    0.0
                }
            }
        }
    }
}

/// Settings of [`icp_point_to_plane`](super::icp_point_to_plane),
/// [`icp_point_to_local_planes`](super::icp_point_to_local_planes) and
/// [`register`](super::register). Every field has a default, and a partial
/// config (TOML/JSON) fills the rest from [`Default`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct IcpSettings {
    /// Iteration limit. Default 30.
    pub max_iterations: usize,
    /// Correspondence distance of the first iteration, metres: the largest initial misalignment
    /// that can be recovered. Default 0.05.
    pub max_correspondence_m: f64,
    /// Correspondence distance the schedule shrinks to, metres (a few noise sigmas). Default 0.005.
    pub final_correspondence_m: f64,
    /// Factor applied to the correspondence distance after each iteration, in (0, 1]. Default 0.5.
    pub correspondence_shrink: f64,
    /// Fraction of the correspondences kept each iteration, the closest ones, in (0, 1]. Default 0.9.
    pub trim_fraction: f64,
    /// Robust kernel on the point-to-plane residuals. Default Tukey, c = 4.685.
    pub kernel: RobustKernel,
    /// Floor of the robust residual scale, metres (keeps the kernel from collapsing on noise-free
    /// data). Default 0.0005.
    pub min_kernel_scale_m: f64,
    /// Source points used per iteration, drawn at random (seeded) once; 0 uses all. Default 6000.
    pub source_sample: usize,
    /// Fewest correspondences an iteration needs (at least 6); also the fewest points each cloud
    /// needs. Default 50.
    pub min_correspondences: usize,
    /// Convergence: a step moving the samples' centroid less than this, metres. Default 3e-5.
    pub translation_tolerance_m: f64,
    /// Convergence: a step rotating less than this, radians. Default 3e-5 (0.0017°).
    pub rotation_tolerance_rad: f64,
    /// Seed of the source subsample. Default 0.
    pub seed: u64,
    /// While the correspondence distance is above its final value, pair samples with approximate
    /// nearest neighbours (the closest point of the kd-tree leaf the sample falls in: several
    /// times cheaper, and enough for the coarse steps); exact ones always at the final distance,
    /// where convergence is decided. Default true.
    pub approximate_coarse: bool,
    /// Normal estimation for the target in [`register`](super::register) (when the target has no
    /// normals).
    pub normals: NormalSettings,
    /// What to do when the correspondences leave some motion unconstrained (a single plane seen,
    /// for example): `false` (default) fails with
    /// [`IcpError::Degenerate`](super::IcpError::Degenerate); `true` solves each step only along
    /// the constrained directions, leaves the others as they were (the initial transform's), and
    /// lists them in [`IcpResult::unobservable`](super::IcpResult::unobservable).
    pub constrain_degenerate: bool,
    /// With `constrain_degenerate`: an eigen-direction of the normalised 6x6 normal equations
    /// whose eigenvalue is below this fraction of the largest counts as unobservable. A plane
    /// whose noisy normals scatter by θ constrains sliding along it with a ratio of about θ²/2
    /// (0.004 for 5°): below 0.01 a direction rests on noise, not on structure. Default 0.01.
    pub observability_ratio: f64,
    /// Surfaces known in the target frame besides the target cloud (for the lab: the table top,
    /// which the laser does not see but the lab is calibrated to). A source sample pairs with
    /// the nearest of its nearest target point and these planes, within the correspondence
    /// distance. Default none.
    pub reference_planes: Vec<ReferencePlane>,
}

/// An infinite plane `normal · p = offset` known in the target frame (metres).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferencePlane {
    /// Unit normal, target frame.
    pub normal: Vector3,
    /// Offset along the normal, metres.
    pub offset: f64,
}

impl Default for IcpSettings {
    fn default() -> Self {
        IcpSettings {
            max_iterations: 30,
            max_correspondence_m: 0.05,
            final_correspondence_m: 0.005,
            correspondence_shrink: 0.5,
            trim_fraction: 0.9,
            kernel: RobustKernel::default(),
            min_kernel_scale_m: 0.0005,
            source_sample: 6000,
            min_correspondences: 50,
            translation_tolerance_m: 3e-5,
            rotation_tolerance_rad: 3e-5,
            seed: 0,
            approximate_coarse: true,
            normals: NormalSettings::default(),
            constrain_degenerate: false,
            observability_ratio: 0.01,
            reference_planes: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernels_weigh_as_documented() {
        assert_eq!(RobustKernel::None.weight(100.0), 1.0);
        let huber = RobustKernel::Huber { k: 1.345 };
        assert_eq!(huber.weight(1.0), 1.0);
        assert!((huber.weight(2.69) - 0.5).abs() < 1e-12);
        let tukey = RobustKernel::Tukey { c: 4.0 };
        assert_eq!(tukey.weight(0.0), 1.0);
        assert!((tukey.weight(2.0) - 0.5625).abs() < 1e-12);
        assert_eq!(tukey.weight(4.0), 0.0);
        assert_eq!(tukey.weight(9.0), 0.0);
    }

    #[test]
    fn partial_toml_config_loads_with_defaults() {
        let s: IcpSettings =
            toml::from_str("max_iterations = 7\nkernel = { type = \"huber\", k = 2.0 }\n").unwrap();
        assert_eq!(s.max_iterations, 7);
        assert_eq!(s.kernel, RobustKernel::Huber { k: 2.0 });
        assert_eq!(s.trim_fraction, IcpSettings::default().trim_fraction);
        let s: IcpSettings = toml::from_str("[normals]\nk = 8\n").unwrap();
        assert_eq!(s.normals.k, 8);
        assert_eq!(s.normals.max_radius_m, NormalSettings::default().max_radius_m);
    }
}
