//! Inverse kinematics of the arm on MuJoCo's Jacobian: damped least squares with joint-limit
//! clamping and weighting, the redundant seventh degree of freedom used to stay near mid-range,
//! and seeded random restarts.
//!
//! The target is the pose of the `tcp` site (the hand frame, see [`crate::grasp::gripper`]) in
//! the world frame. Every iteration writes the seven arm angles into a scratch `MjData`, runs
//! `mj_kinematics` + `mj_comPos` (what `mj_jacSite` needs) and takes the 6×7 site Jacobian.

use crate::math::{Iso3, UnitQuat, Vector3};
use mujoco_rs::prelude::{MjData, MjModel};
use nalgebra::{Matrix6, Rotation3, SMatrix, SVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

pub(crate) use crate::world::robot_index::DOF;
pub use crate::world::robot_index::{ArmIndex, RobotIndexError};

/// A 6×7 Jacobian (rows: linear x, y, z, angular x, y, z; world frame).
pub(crate) type Jacobian = SMatrix<f64, 6, DOF>;

/// The MuJoCo data type used for trials and scratch work.
pub type SimData<'m> = MjData<&'m MjModel>;

/// IK settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IkSettings {
    /// Iterations per attempt. Default 200.
    pub max_iterations: usize,
    /// Random restarts after the attempt from the start configuration (and, in [`solve_ik_best`],
    /// its branch twins). Default 6.
    pub restarts: usize,
    /// Damping λ of the least squares, in the units of the error (m, rad). Default 0.02.
    pub damping: f64,
    /// Accepted position error, metres. Default 1e-4 (0.1 mm).
    pub position_tolerance_m: f64,
    /// Accepted orientation error, radians. Default 1e-3 (0.06°).
    pub orientation_tolerance_rad: f64,
    /// Largest change of one joint per iteration, radians. Default 0.3.
    pub max_step_rad: f64,
    /// Gain of the null-space motion toward mid-range (per iteration, fraction of the half range).
    /// Default 0.05.
    pub null_space_gain: f64,
    /// Distance to a limit below which a joint moving toward it is slowed down, radians.
    /// Default 0.3.
    pub limit_margin_rad: f64,
    /// Random restarts sample within this fraction of each joint range around its middle.
    /// Default 0.8.
    pub restart_range_fraction: f64,
    /// Seed of the restarts. Default 7.
    pub seed: u64,
    /// [`solve_ik_best`] stops after this many accepted solutions and returns the cheapest.
    /// Default 3.
    pub accepted_solutions: usize,
    /// Weight of the distance to the reference configuration in the cost of `solution_cost`
    /// (per rad², against 1 per squared half range of the limit-centre term). Default 0.5.
    pub reference_weight: f64,
}

impl Default for IkSettings {
    fn default() -> Self {
        IkSettings {
            max_iterations: 200,
            restarts: 6,
            damping: 0.02,
            position_tolerance_m: 1e-4,
            orientation_tolerance_rad: 1e-3,
            max_step_rad: 0.3,
            null_space_gain: 0.05,
            limit_margin_rad: 0.3,
            restart_range_fraction: 0.8,
            seed: 7,
            accepted_solutions: 3,
            reference_weight: 0.5,
        }
    }
}

/// Why IK gave no configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkFailure {
    /// No attempt reached the tolerance.
    #[error(
        "no IK solution after {attempts} attempts (best error {best_position_error_m:.4} m, \
         {best_orientation_error_rad:.4} rad)"
    )]
    NoConvergence {
        /// Attempts made (1 + restarts).
        attempts: usize,
        /// Smallest position error reached, metres.
        best_position_error_m: f64,
        /// Orientation error of that attempt, radians.
        best_orientation_error_rad: f64,
    },
    /// Every attempt stopped on a joint limit short of the target: the pose would need a joint
    /// beyond its range.
    #[error(
        "joint_limits: the pose needs {joint} beyond its limit (best error {best_position_error_m:.4} m, \
         {best_orientation_error_rad:.4} rad after {attempts} attempts)"
    )]
    JointLimits {
        /// Attempts made.
        attempts: usize,
        /// The joint pinned at its limit in the best attempt (`arm_j1` ..).
        joint: String,
        /// Smallest position error reached, metres.
        best_position_error_m: f64,
        /// Orientation error of that attempt, radians.
        best_orientation_error_rad: f64,
    },
    /// The pose was reached, but every configuration found was rejected by the check (a
    /// collision of the robot with itself or with the scene).
    #[error("{reason}: all {solutions} configurations reaching the pose collide ({detail})")]
    Rejected {
        /// Why the first rejected configuration was rejected.
        reason: IkReason,
        /// How many configurations reached the pose.
        solutions: usize,
        /// The check's message for the first one (e.g. the geom pair).
        detail: String,
    },
    /// The target pose or the start configuration is not finite.
    #[error("IK input is not finite")]
    NonFinite,
    /// The model lacks a name the arm needs, or a joint has the wrong type.
    #[error("model: {0}")]
    Model(#[from] RobotIndexError),
}

/// The reason of an IK failure, as written in `detail` (snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IkReason {
    /// No attempt came within tolerance of the pose (out of reach or no converging seed).
    Unreachable,
    /// The pose would need a joint beyond its range.
    JointLimits,
    /// Every configuration reaching the pose makes the robot touch itself.
    SelfCollision,
    /// Every configuration reaching the pose makes the robot touch the table or an object.
    CollidesWithScene,
}

impl IkReason {
    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            IkReason::Unreachable => "unreachable",
            IkReason::JointLimits => "joint_limits",
            IkReason::SelfCollision => "self_collision",
            IkReason::CollidesWithScene => "collides_with_scene",
        }
    }
}

impl std::fmt::Display for IkReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl IkFailure {
    /// The reason in the vocabulary of `detail`; `None` for input and model errors.
    pub fn reason(&self) -> Option<IkReason> {
        match self {
            IkFailure::NoConvergence { .. } => Some(IkReason::Unreachable),
            IkFailure::JointLimits { .. } => Some(IkReason::JointLimits),
            IkFailure::Rejected { reason, .. } => Some(*reason),
            IkFailure::NonFinite | IkFailure::Model(_) => None,
        }
    }
}

impl ArmIndex {
    /// Pose of the `tcp` site in the world as computed by the last kinematics pass on `data`.
    pub(crate) fn tcp_pose(&self, data: &SimData<'_>) -> Iso3 {
        site_pose(data, self.tcp_site)
    }

    /// Writes `q`, runs the kinematics and returns the tcp pose (world frame).
    pub fn tcp_pose_at(&self, data: &mut SimData<'_>, q: &[f64; DOF]) -> Iso3 {
        self.write_q(data, q);
        data.kinematics();
        self.tcp_pose(data)
    }

    /// The 6×7 Jacobian of the tcp site with respect to the arm joints; needs `mj_kinematics` and
    /// `mj_comPos` to have run on `data` for the current state.
    pub(crate) fn tcp_jacobian(&self, data: &SimData<'_>) -> Jacobian {
        let nv = data.model().ffi().nv as usize;
        let (jp, jr) = data.jac_site(true, true, self.tcp_site);
        Jacobian::from_fn(|r, c| {
            if r < 3 {
                jp[r * nv + self.dof[c]]
            } else {
                jr[(r - 3) * nv + self.dof[c]]
            }
        })
    }
}

/// Pose of a site (world frame) from `site_xpos` / `site_xmat`.
pub fn site_pose(data: &SimData<'_>, site: usize) -> Iso3 {
    let p = data.site_xpos()[site];
    let m = data.site_xmat()[site];
    let r = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_row_slice(&m));
    Iso3::from_parts(
        Vector3::new(p[0], p[1], p[2]).into(),
        UnitQuat::from_rotation_matrix(&r),
    )
}

/// The 6-vector error from `current` to `target` that IK drives to zero: position difference (m)
/// and the rotation vector of `target.rotation * current.rotation⁻¹` (rad), both in the world
/// frame (for the two scalar distances see [`crate::register::icp::pose_distance`]).
pub fn pose_error_vector(current: &Iso3, target: &Iso3) -> SVector<f64, 6> {
    let dp = target.translation.vector - current.translation.vector;
    let dr = (target.rotation * current.rotation.inverse()).scaled_axis();
    SVector::<f64, 6>::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// One damped-least-squares step.
///
/// `dq = W Jᵀ (J W Jᵀ + λ² I)⁻¹ e + (I − J⁺ J) z`, where λ is [`IkSettings::damping`] scaled down
/// near the solution, `W` is diagonal with 1 for free joints and
/// down to 0.01 for a joint within `limit_margin_rad` of a limit that the plain step would push
/// further toward it, `J⁺ = W Jᵀ (J W Jᵀ + λ² I)⁻¹` and `z` pulls each joint toward the middle of
/// its range. The step is scaled so that no joint moves more than `max_step_rad`.
pub(crate) fn dls_step(
    j: &Jacobian,
    e: &SVector<f64, 6>,
    q: &[f64; DOF],
    lower: &[f64; DOF],
    upper: &[f64; DOF],
    s: &IkSettings,
) -> [f64; DOF] {
    // Damping shrinks near the solution (down to 5 % below 0.5 mm / 0.03 rad of error): far away
    // it keeps steps tame near singularities, close by the step becomes Gauss-Newton and the
    // null-space motion no longer leaks into the task.
    let lambda = s.damping * (e.norm() / 0.01).clamp(0.05, 1.0);
    let lambda2 = lambda * lambda;
    let solve = |w: &SVector<f64, DOF>| -> Option<(SVector<f64, DOF>, SMatrix<f64, DOF, 6>)> {
        let jw = j * SMatrix::<f64, DOF, DOF>::from_diagonal(w);
        let a: Matrix6<f64> = jw * j.transpose() + Matrix6::identity() * lambda2;
        let inv = a.cholesky()?.inverse();
        let pinv = jw.transpose() * inv;
        Some((pinv * e, pinv))
    };
    let ones = SVector::<f64, DOF>::repeat(1.0);
    let Some((dq0, _)) = solve(&ones) else {
        return [0.0; DOF];
    };
    let w = SVector::<f64, DOF>::from_fn(|i, _| {
        let to_low = q[i] - lower[i];
        let to_high = upper[i] - q[i];
        let (dist, toward) = if dq0[i] < 0.0 {
            (to_low, true)
        } else {
            (to_high, dq0[i] > 0.0)
        };
        if toward && dist < s.limit_margin_rad {
            (dist / s.limit_margin_rad).clamp(0.01, 1.0)
        } else {
            1.0
        }
    });
    let Some((dq, pinv)) = solve(&w) else {
        return [0.0; DOF];
    };
    let z = SVector::<f64, DOF>::from_fn(|i, _| {
        let mid = 0.5 * (lower[i] + upper[i]);
        let half = 0.5 * (upper[i] - lower[i]);
        s.null_space_gain * (mid - q[i]) / half.max(1e-9) * half.min(1.0)
    });
    let null = SMatrix::<f64, DOF, DOF>::identity() - pinv * j;
    let mut step = dq + null * z;
    let largest = step.amax();
    if largest > s.max_step_rad {
        step *= s.max_step_rad / largest;
    }
    std::array::from_fn(|i| step[i])
}

/// A converged IK configuration with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles, radians.
    pub q: [f64; DOF],
    /// Remaining position error, metres.
    pub position_error_m: f64,
    /// Remaining orientation error, radians.
    pub orientation_error_rad: f64,
    /// Iterations of the successful attempt.
    pub iterations: usize,
    /// Which attempt succeeded (0 = from the start configuration).
    pub attempt: usize,
}

/// Solves for the arm angles that put the `tcp` site at `target` (world frame), starting from
/// `q_start`; `scratch` is any `MjData` of `model` (its arm coordinates are overwritten).
///
/// # Errors
/// [`IkFailure`] when the model lacks the arm, the input is not finite, or no attempt reaches
/// the tolerance.
pub fn solve_ik(
    model: &MjModel,
    scratch: &mut SimData<'_>,
    target: &Iso3,
    q_start: &[f64; DOF],
    settings: &IkSettings,
) -> Result<[f64; DOF], IkFailure> {
    let index = ArmIndex::resolve(model)?;
    solve_ik_indexed(&index, scratch, target, q_start, settings).map(|s| s.q)
}

/// [`solve_ik`] with the arm already resolved, returning the diagnostics.
///
/// # Errors
/// As [`solve_ik`].
pub fn solve_ik_indexed(
    index: &ArmIndex,
    scratch: &mut SimData<'_>,
    target: &Iso3,
    q_start: &[f64; DOF],
    settings: &IkSettings,
) -> Result<IkSolution, IkFailure> {
    let finite = target.translation.vector.iter().all(|v| v.is_finite())
        && target.rotation.coords.iter().all(|v| v.is_finite())
        && q_start.iter().all(|v| v.is_finite());
    if !finite {
        return Err(IkFailure::NonFinite);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    let mut best = (f64::INFINITY, f64::INFINITY);
    for attempt in 0..=settings.restarts {
        let seed = if attempt == 0 {
            *q_start
        } else {
            std::array::from_fn(|i| {
                let mid = 0.5 * (index.lower[i] + index.upper[i]);
                let half = 0.5 * (index.upper[i] - index.lower[i]) * settings.restart_range_fraction;
                mid + rng.random_range(-1.0..=1.0) * half
            })
        };
        match descend(index, scratch, target, &seed, settings) {
            Ok(solution) => return Ok(IkSolution { attempt, ..solution }),
            Err((_, p, r)) => {
                if p < best.0 {
                    best = (p, r);
                }
            }
        }
    }
    Err(IkFailure::NoConvergence {
        attempts: settings.restarts + 1,
        best_position_error_m: best.0,
        best_orientation_error_rad: best.1,
    })
}

/// The check [`solve_ik_best`] applies to each converged configuration: `Err((reason, message))`
/// rejects it (a collision, with the geom pair).
pub(crate) type IkCheck<'a> = dyn FnMut(&[f64; DOF]) -> Result<(), (IkReason, String)> + 'a;

/// The cost by which [`solve_ik_best`] ranks solutions (dimensionless, lower is better):
/// `Σᵢ ((qᵢ − midᵢ) / halfᵢ)⁴ + w · Σᵢ (qᵢ − refᵢ)²`, where mid/half are the centre and half width
/// of joint i's range and `w` is [`IkSettings::reference_weight`] per rad². The quartic limit
/// term is flat near the centres and steep near the limits (room for the approach and lift that
/// follow); the reference term keeps the transit from the reference (home) short.
pub(crate) fn solution_cost(
    q: &[f64; DOF],
    reference: &[f64; DOF],
    lower: &[f64; DOF],
    upper: &[f64; DOF],
    w: f64,
) -> f64 {
    (0..DOF)
        .map(|i| {
            let mid = 0.5 * (lower[i] + upper[i]);
            let half = (0.5 * (upper[i] - lower[i])).max(1e-9);
            let u = (q[i] - mid) / half;
            u * u * u * u + w * (q[i] - reference[i]).powi(2)
        })
        .sum()
}

/// The configurations that put every link of an S-R-S arm whose axes alternate z, y, z, y, z, y, z
/// in the same place as `q` with other joint values: turning a roll joint by π and negating the
/// pitch joint after it, and turning the next roll joint back by π (shoulder j1/j2/j3, elbow
/// j3/j4/j5, wrist j5/j6/j7), in every combination. Since `R_z(a) R_y(b) R_z(c) = R_z(a+π) R_y(−b)
/// R_z(c+π)` and the links between these joints lie along z, the tcp pose is the same; the twins
/// differ only in how far each joint is from its limits, so they are the seeds that reach the
/// branches a single descent cannot (a roll joint near ±170° has its twin near ∓10°). Angles are
/// wrapped into (−π, π]; twins outside the joint limits are dropped by the caller.
pub fn branch_twins(q: &[f64; DOF]) -> Vec<[f64; DOF]> {
    let wrap = |a: f64| {
        let mut a = a % std::f64::consts::TAU;
        if a > std::f64::consts::PI {
            a -= std::f64::consts::TAU;
        } else if a <= -std::f64::consts::PI {
            a += std::f64::consts::TAU;
        }
        a
    };
    let mut out = Vec::new();
    for mask in 1u8..8 {
        let mut t = *q;
        for (bit, roll) in [(0u8, 0usize), (1, 2), (2, 4)] {
            if mask & (1 << bit) != 0 {
                t[roll] = wrap(t[roll] + std::f64::consts::PI);
                t[roll + 1] = -t[roll + 1];
                t[roll + 2] = wrap(t[roll + 2] + std::f64::consts::PI);
            }
        }
        out.push(t);
    }
    out
}

/// Redundancy-aware IK: damped least squares (with the null-space pull toward the joint-limit
/// centres of `dls_step`) from several seeds — `reference`, its [`branch_twins`] within the
/// limits, then [`IkSettings::restarts`] seeded random configurations — each converged solution
/// checked by `accept` (joint limits are kept by clamping; `accept` is where the collision check
/// goes and returns the reason and a message when it rejects). Stops after
/// [`IkSettings::accepted_solutions`] accepted solutions and returns the one of lowest
/// `solution_cost`.
///
/// # Errors
/// [`IkFailure::Rejected`] when the pose was reached but every configuration was rejected,
/// [`IkFailure::JointLimits`] when the best attempt ended pinned on a joint limit,
/// [`IkFailure::NoConvergence`] (unreachable) otherwise; [`IkFailure::NonFinite`] on bad input.
pub fn solve_ik_best(
    index: &ArmIndex,
    scratch: &mut SimData<'_>,
    target: &Iso3,
    reference: &[f64; DOF],
    settings: &IkSettings,
    accept: &mut IkCheck<'_>,
) -> Result<IkSolution, IkFailure> {
    let finite = target.translation.vector.iter().all(|v| v.is_finite())
        && target.rotation.coords.iter().all(|v| v.is_finite())
        && reference.iter().all(|v| v.is_finite());
    if !finite {
        return Err(IkFailure::NonFinite);
    }
    let within = |q: &[f64; DOF]| (0..DOF).all(|i| q[i] >= index.lower[i] && q[i] <= index.upper[i]);
    let mut seeds = vec![index.clamp(reference)];
    seeds.extend(branch_twins(reference).into_iter().filter(|q| within(q)));
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed);
    for _ in 0..settings.restarts {
        seeds.push(std::array::from_fn(|i| {
            let mid = 0.5 * (index.lower[i] + index.upper[i]);
            let half = 0.5 * (index.upper[i] - index.lower[i]) * settings.restart_range_fraction;
            mid + rng.random_range(-1.0..=1.0) * half
        }));
    }
    let single = IkSettings {
        restarts: 0,
        ..settings.clone()
    };
    let mut best: Option<(f64, IkSolution)> = None;
    let mut accepted = 0;
    let mut rejected: Option<(IkReason, String)> = None;
    let mut reached = 0;
    let mut closest = (f64::INFINITY, f64::INFINITY, None::<String>);
    for (attempt, seed) in seeds.iter().enumerate() {
        match descend(index, scratch, target, seed, &single) {
            Ok(mut sol) => {
                sol.attempt = attempt;
                reached += 1;
                match accept(&sol.q) {
                    Ok(()) => {
                        let cost = solution_cost(
                            &sol.q,
                            reference,
                            &index.lower,
                            &index.upper,
                            settings.reference_weight,
                        );
                        if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                            best = Some((cost, sol));
                        }
                        accepted += 1;
                        if accepted >= settings.accepted_solutions.max(1) {
                            break;
                        }
                    }
                    Err(why) => {
                        // Self-collision is named before a scene collision: it is the arm's own fault.
                        let replace = match &rejected {
                            None => true,
                            Some((r, _)) => *r != IkReason::SelfCollision && why.0 == IkReason::SelfCollision,
                        };
                        if replace {
                            rejected = Some(why);
                        }
                    }
                }
            }
            Err((q, p, r)) => {
                if p < closest.0 {
                    let pinned = (0..DOF)
                        .find(|&i| q[i] <= index.lower[i] + 1e-6 || q[i] >= index.upper[i] - 1e-6)
                        .map(|i| format!("arm_j{}", i + 1));
                    closest = (p, r, pinned);
                }
            }
        }
    }
    if let Some((_, sol)) = best {
        return Ok(sol);
    }
    if let Some((reason, detail)) = rejected {
        return Err(IkFailure::Rejected {
            reason,
            solutions: reached,
            detail,
        });
    }
    match closest.2 {
        Some(joint) => Err(IkFailure::JointLimits {
            attempts: seeds.len(),
            joint,
            best_position_error_m: closest.0,
            best_orientation_error_rad: closest.1,
        }),
        None => Err(IkFailure::NoConvergence {
            attempts: seeds.len(),
            best_position_error_m: closest.0,
            best_orientation_error_rad: closest.1,
        }),
    }
}

/// One damped-least-squares descent from `q0`; `Err((q, position error, orientation error))` of
/// where it stopped when it did not reach the tolerance.
fn descend(
    index: &ArmIndex,
    scratch: &mut SimData<'_>,
    target: &Iso3,
    q0: &[f64; DOF],
    settings: &IkSettings,
) -> Result<IkSolution, ([f64; DOF], f64, f64)> {
    let fine_p = settings.position_tolerance_m * 1e-2;
    let fine_r = settings.orientation_tolerance_rad * 1e-2;
    let mut q = index.clamp(q0);
    let mut errors = (f64::INFINITY, f64::INFINITY);
    let mut iterations = 0;
    for it in 0..=settings.max_iterations {
        index.write_q(scratch, &q);
        scratch.kinematics();
        let e = pose_error_vector(&index.tcp_pose(scratch), target);
        errors = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        iterations = it;
        if (errors.0 < fine_p && errors.1 < fine_r) || it == settings.max_iterations {
            break;
        }
        scratch.com_pos();
        let j = index.tcp_jacobian(scratch);
        let dq = dls_step(&j, &e, &q, &index.lower, &index.upper, settings);
        q = index.clamp(&std::array::from_fn(|i| q[i] + dq[i]));
    }
    if errors.0 <= settings.position_tolerance_m && errors.1 <= settings.orientation_tolerance_rad {
        Ok(IkSolution {
            q,
            position_error_m: errors.0,
            orientation_error_rad: errors.1,
            iterations,
            attempt: 0,
        })
    } else {
        Err((q, errors.0, errors.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_error_vector_is_zero_at_target_and_signed() {
        let a = Iso3::translation(0.1, 0.2, 0.3) * UnitQuat::from_euler_angles(0.1, -0.2, 0.3);
        assert!(pose_error_vector(&a, &a).norm() < 1e-12);
        let b = Iso3::from_parts(
            (a.translation.vector + Vector3::new(0.01, 0.0, 0.0)).into(),
            UnitQuat::from_axis_angle(&Vector3::z_axis(), 0.05) * a.rotation,
        );
        let e = pose_error_vector(&a, &b);
        assert!((e[0] - 0.01).abs() < 1e-12);
        assert!((e[5] - 0.05).abs() < 1e-9 && e[3].abs() < 1e-9 && e[4].abs() < 1e-9);
    }

    #[test]
    fn dls_step_solves_a_full_rank_linear_problem() {
        // J = [I6 | 0]: the step equals the error (small damping), the seventh joint only moves
        // in the null space toward its mid-range.
        let mut j = Jacobian::zeros();
        for i in 0..6 {
            j[(i, i)] = 1.0;
        }
        let e = SVector::<f64, 6>::new(0.01, -0.02, 0.0, 0.0, 0.01, 0.0);
        let lower = [-1.0; DOF];
        let upper = [1.0; DOF];
        let mut q = [0.0; DOF];
        q[6] = 0.5;
        let s = IkSettings {
            damping: 1e-4,
            ..IkSettings::default()
        };
        let dq = dls_step(&j, &e, &q, &lower, &upper, &s);
        for i in 0..6 {
            assert!((dq[i] - e[i]).abs() < 1e-6, "joint {i}: {} vs {}", dq[i], e[i]);
        }
        assert!(dq[6] < 0.0, "the redundant joint moves toward mid-range");
    }

    #[test]
    fn dls_step_slows_a_joint_at_its_limit() {
        let mut j = Jacobian::zeros();
        j[(0, 0)] = 1.0;
        j[(0, 1)] = 1.0;
        let e = SVector::<f64, 6>::new(0.1, 0.0, 0.0, 0.0, 0.0, 0.0);
        let lower = [-1.0; DOF];
        let upper = [1.0; DOF];
        let mut q = [0.0; DOF];
        q[0] = 0.99; // 1 cm from the upper limit, pushed toward it
        let s = IkSettings {
            null_space_gain: 0.0,
            ..IkSettings::default()
        };
        let dq = dls_step(&j, &e, &q, &lower, &upper, &s);
        assert!(dq[1] > 10.0 * dq[0].abs(), "the free joint does the work: {dq:?}");
    }

    #[test]
    fn step_never_exceeds_the_step_limit() {
        let j = Jacobian::from_fn(|r, c| ((r * 7 + c) as f64 * 0.37).sin());
        let e = SVector::<f64, 6>::repeat(10.0);
        let s = IkSettings::default();
        let dq = dls_step(&j, &e, &[0.0; DOF], &[-3.0; DOF], &[3.0; DOF], &s);
        assert!(dq.iter().all(|d| d.abs() <= s.max_step_rad + 1e-12));
    }
}
