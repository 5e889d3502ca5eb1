//! The Gauss-Newton step of point-to-plane ICP: the weighted 6x6 normal equations, their
//! conditioning, the step along the constrained directions only when asked, and the unobservable
//! motions taken back out of the final transform.

use nalgebra::{Matrix6, SymmetricEigen, Translation3, Vector6};
use rayon::prelude::*;

use super::Unobservable;
use super::correspondences::Pair;
use crate::math::{Iso3, Point3, UnitQuat, Vector3};

/// Correspondences per chunk of the parallel reduction (fixed so sums do not depend on threads).
const CHUNK: usize = 512;
/// Smallest/largest eigenvalue ratio of the normalised 6x6 system below which the problem counts
/// as degenerate (some motion is not constrained by the correspondences).
const DEGENERATE_RATIO: f64 = 1e-10;

/// One Gauss-Newton step.
pub(super) struct Step {
    /// The rigid motion to compose on the left of the current transform.
    pub(super) motion: Iso3,
    /// How far it moves the samples' centroid, metres.
    pub(super) translation_m: f64,
    /// Its rotation angle, radians.
    pub(super) rotation_rad: f64,
    /// Conditioning of the normalised normal equations.
    pub(super) conditioning: f64,
    /// The directions left out (only when constraining degenerate problems).
    pub(super) unobservable: Vec<Unobservable>,
    /// The pairs' centroid the step was solved about, target frame.
    pub(super) centroid: Vector3,
    /// The pairs' RMS radius about it (the rotation scale), metres.
    pub(super) length: f64,
}

/// Solves the weighted, linearised point-to-plane problem about the pairs' centroid `c`:
/// `p' = c + R(ω)(p - c) + t`, residual `r + ((p - c) × n) · ω + n · t`, with `ω` scaled by the
/// pairs' RMS radius so the 6x6 system is dimensionless. Err carries the conditioning when the
/// system is degenerate. With `constrain = Some(ratio)`, a degenerate system is solved in the
/// span of the eigen-directions whose eigenvalue is at least `ratio` times the largest (the
/// minimum-norm step: nothing moves along the others, which are returned), and only a system
/// with no constrained direction at all is an error.
pub(super) fn solve_step(
    pairs: &[Pair],
    residuals: &[f64],
    weights: &[f64],
    constrain: Option<f64>,
) -> Result<Step, f64> {
    let count = pairs.len() as f64;
    let centroid = pairs.iter().fold(Vector3::zeros(), |acc, c| acc + c.p.coords) / count;
    let radius2 = pairs
        .iter()
        .map(|c| (c.p.coords - centroid).norm_squared())
        .sum::<f64>()
        / count;
    let length = radius2.sqrt().max(f64::MIN_POSITIVE);
    let partial: Vec<(Matrix6<f64>, Vector6<f64>)> = pairs
        .par_chunks(CHUNK)
        .zip(residuals.par_chunks(CHUNK))
        .zip(weights.par_chunks(CHUNK))
        .map(|((pairs, residuals), weights)| {
            let mut a = Matrix6::zeros();
            let mut b = Vector6::zeros();
            for ((c, &r), &w) in pairs.iter().zip(residuals).zip(weights) {
                if w == 0.0 {
                    continue;
                }
                let arm = (c.p.coords - centroid).cross(&c.n) / length;
                let j = Vector6::new(arm.x, arm.y, arm.z, c.n.x, c.n.y, c.n.z);
                a += (w * j) * j.transpose();
                b += (w * r) * j;
            }
            (a, b)
        })
        .collect();
    let (a, b) = partial
        .iter()
        .fold((Matrix6::zeros(), Vector6::zeros()), |(sa, sb), (a, b)| {
            (sa + a, sb + b)
        });
    let eigen = SymmetricEigen::new(a);
    let eigenvalues = eigen.eigenvalues;
    let (lo, hi) = eigenvalues
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), &e| (lo.min(e), hi.max(e)));
    let conditioning = if hi > 0.0 && hi.is_finite() {
        (lo / hi).max(0.0)
    } else {
        0.0
    };
    let mut unobservable = Vec::new();
    let x = match constrain {
        Some(ratio) if conditioning.is_nan() || conditioning < ratio => {
            if !(hi > 0.0 && hi.is_finite()) {
                return Err(conditioning);
            }
            let mut x = Vector6::zeros();
            for (i, &e) in eigenvalues.iter().enumerate() {
                let v = eigen.eigenvectors.column(i);
                if e >= ratio * hi {
                    x += v * (v.dot(&(-b)) / e);
                } else {
                    unobservable.push(Unobservable {
                        rotation: Vector3::new(v[0], v[1], v[2]),
                        translation: Vector3::new(v[3], v[4], v[5]),
                        ratio: (e / hi).max(0.0),
                    });
                }
            }
            x
        }
        _ => {
            if conditioning.is_nan() || conditioning < DEGENERATE_RATIO {
                return Err(conditioning);
            }
            a.cholesky().ok_or(conditioning)?.solve(&(-b))
        }
    };
    let omega = Vector3::new(x[0], x[1], x[2]) / length;
    let t = Vector3::new(x[3], x[4], x[5]);
    let rotation = UnitQuat::from_scaled_axis(omega);
    let c = Point3::from(centroid);
    let motion = Iso3::from_parts(Translation3::from(c.coords + t - rotation * c.coords), rotation);
    Ok(Step {
        motion,
        translation_m: t.norm(),
        rotation_rad: omega.norm(),
        conditioning,
        unobservable,
        centroid,
        length,
    })
}

/// `transform` with the components of its motion relative to `initial` along the `free`
/// (orthonormal, normalised) directions removed, to first order: the relative motion about
/// `centroid` is written as the 6-vector `(ω · length, t)`, projected, and rebuilt.
pub(super) fn without_motions(
    transform: &Iso3,
    initial: &Iso3,
    free: &[Unobservable],
    (centroid, length): (Vector3, f64),
) -> Iso3 {
    let relative = transform * initial.inverse();
    let c = Point3::from(centroid);
    let omega = relative.rotation.scaled_axis() * length;
    let t = relative * c - c;
    let mut delta = Vector6::new(omega.x, omega.y, omega.z, t.x, t.y, t.z);
    for u in free {
        let v = Vector6::new(
            u.rotation.x,
            u.rotation.y,
            u.rotation.z,
            u.translation.x,
            u.translation.y,
            u.translation.z,
        );
        delta -= v * v.dot(&delta);
    }
    let rotation = UnitQuat::from_scaled_axis(Vector3::new(delta[0], delta[1], delta[2]) / length);
    let shift = Vector3::new(delta[3], delta[4], delta[5]);
    let motion = Iso3::from_parts(
        Translation3::from(c.coords + shift - rotation * c.coords),
        rotation,
    );
    let mut out = motion * initial;
    out.rotation.renormalize();
    out
}
