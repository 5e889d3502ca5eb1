//! What ICP gives back: [`IcpResult`] with the [`Unobservable`] motions, or an [`IcpError`].

use crate::cloud::normals::IndexError;
use crate::math::{Iso3, Vector3};

/// A rigid motion the correspondences did not constrain (an eigen-direction of the normal
/// equations below [`IcpSettings::observability_ratio`](super::IcpSettings::observability_ratio)),
/// in the target frame: the unit 6-vector `(rotation · r, translation)` split in its parts, `r`
/// the samples' RMS radius about their centroid (so that both parts are lengths).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Unobservable {
    /// Rotation part (radians per unit motion, times the RMS radius), target frame.
    pub rotation: Vector3,
    /// Translation part (metres per unit motion), target frame.
    pub translation: Vector3,
    /// Its eigenvalue over the largest, in [0, observability_ratio).
    pub ratio: f64,
}

impl Unobservable {
    /// "translation along (x, y, z)" or "rotation about (x, y, z)", whichever part dominates,
    /// the direction normalised and its sign fixed (largest component positive).
    pub fn describe(&self) -> String {
        let (what, v) = if self.rotation.norm() >= self.translation.norm() {
            ("rotation about", self.rotation)
        } else {
            ("translation along", self.translation)
        };
        let mut d = v.normalize();
        let largest = d
            .iter()
            .copied()
            .fold(0.0f64, |m, x| if x.abs() > m.abs() { x } else { m });
        if largest < 0.0 {
            d = -d;
        }
        // Components that print as zero are written without a sign.
        let c = |v: f64| if v.abs() < 0.005 { 0.0 } else { v };
        format!("{what} ({:.2}, {:.2}, {:.2})", c(d.x), c(d.y), c(d.z))
    }
}

/// What ICP found.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IcpResult {
    /// Maps source points into the target frame (`p_target = transform * p_source`).
    pub transform: Iso3,
    /// RMS point-to-plane residual of the kept correspondences of the last iteration, metres
    /// (measured before that iteration's step, which is below the tolerances when converged).
    pub rmse_m: f64,
    /// Iterations run.
    pub iterations: usize,
    /// True when a step fell below both tolerances at the final correspondence distance; false
    /// when the iteration limit was reached first.
    pub converged: bool,
    /// Kept correspondences with non-zero robust weight over the source points sampled, last
    /// iteration, in [0, 1].
    pub inlier_fraction: f64,
    /// Kept correspondences with non-zero robust weight, last iteration.
    pub correspondences: usize,
    /// Smallest over largest eigenvalue of the normalised 6x6 normal equations, last iteration,
    /// in (0, 1]: near 0, some motion (for example sliding along a single plane) is barely
    /// constrained by the scene.
    pub conditioning: f64,
    /// With [`IcpSettings::constrain_degenerate`](super::IcpSettings::constrain_degenerate): the
    /// motions the last iteration could not constrain and left as they were; empty when all six
    /// were constrained.
    pub unobservable: Vec<Unobservable>,
}

/// Why ICP could not run or finish. Never a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IcpError {
    /// A cloud has fewer points than
    /// [`IcpSettings::min_correspondences`](super::IcpSettings::min_correspondences).
    #[error("{cloud} cloud has {found} points; at least {needed} are needed")]
    TooFewPoints {
        /// "source" or "target".
        cloud: &'static str,
        /// Points found.
        found: usize,
        /// Points needed.
        needed: usize,
    },
    /// A coordinate, normal or the initial transform is NaN or infinite.
    #[error("{what} {index} is not finite")]
    NonFinite {
        /// What was checked ("source point", "target point", "target normal", "target plane",
        /// "initial transform").
        what: &'static str,
        /// Its index (0 for the transform).
        index: usize,
    },
    /// `target_normals` (or planes) does not have one entry per target point.
    #[error("target has {points} points but {normals} normals")]
    NormalCountMismatch {
        /// Target points.
        points: usize,
        /// Normals given.
        normals: usize,
    },
    /// An iteration found too few usable correspondences (clouds too far apart or not overlapping,
    /// or target normals all zero).
    #[error(
        "iteration {iteration}: {found} usable correspondences within {distance_m} m; at least {needed} are needed"
    )]
    TooFewCorrespondences {
        /// 1-based iteration.
        iteration: usize,
        /// Correspondences found.
        found: usize,
        /// Correspondences needed.
        needed: usize,
        /// Correspondence distance of that iteration, metres.
        distance_m: f64,
    },
    /// The correspondences do not constrain all six degrees of freedom (for example a single
    /// plane, which leaves sliding and spinning in it free).
    #[error(
        "iteration {iteration}: the scene does not constrain all six degrees of freedom (conditioning {conditioning:e})"
    )]
    Degenerate {
        /// 1-based iteration.
        iteration: usize,
        /// Smallest/largest eigenvalue of the normalised normal equations.
        conditioning: f64,
    },
    /// A setting is out of range.
    #[error("setting `{field}`: {expected}")]
    InvalidSettings {
        /// The field name in [`IcpSettings`](super::IcpSettings).
        field: &'static str,
        /// What is expected.
        expected: &'static str,
    },
    /// The target kd-tree could not be built.
    #[error(transparent)]
    Index(#[from] IndexError),
}
