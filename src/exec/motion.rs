//! Motion for a grasp: the pre-grasp pose, a collision-free joint path from home to it, the
//! straight Cartesian approach and lift, and their time parameterisation.
//!
//! * Pre-grasp: the grasp pose moved back along the approach direction (hand −z) by
//!   [`MotionSettings::pre_grasp_distance_m`].
//! * Transit: the straight joint-space segment from home to the pre-grasp configuration, checked
//!   for collisions in MuJoCo (`mj_kinematics` + `mj_collision` on a scratch `MjData`) at steps of
//!   at most [`PathPlannerSettings::check_step_rad`] per joint; when it collides, RRT-Connect in joint
//!   space (seeded, bounded iterations) and random shortcut smoothing.
//! * Approach and lift: IK at Cartesian waypoints [`MotionSettings::waypoint_spacing_m`] apart,
//!   each seeded with the previous solution and no restarts, so the joint path stays on one
//!   branch; a jump larger than [`MotionSettings::max_joint_jump_rad`] between waypoints is a
//!   failure.
//! * A robot configuration collides when a contact involving a robot geom (any geom of the
//!   `arm_base` subtree) penetrates (`dist < 0`).

use crate::exec::ik::{ArmIndex, DOF, IkSettings, SimData, solve_ik_indexed};
use crate::math::{Iso3, UnitQuat, Vector3};
pub use crate::world::robot_index::RobotIndex;
pub(crate) use crate::world::robot_index::{geom_mask, subtree_mask};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A joint configuration of the arm, radians.
pub(crate) type JointVec = [f64; DOF];

/// Names of a geom pair, for messages.
pub(crate) fn geom_pair_names(model: &MjModel, pair: (usize, usize)) -> String {
    let name = |g: usize| {
        model
            .id_to_name(MjtObjBase::mjOBJ_GEOM, g)
            .map_or_else(|| format!("geom#{g}"), str::to_string)
    };
    format!("{} / {}", name(pair.0), name(pair.1))
}

/// Settings of the transit path planner (straight segment, else RRT-Connect in joint space, then
/// shortcuts), not the grasp planner's ([`crate::grasp::planner::PlannerSettings`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PathPlannerSettings {
    /// Largest joint change between collision checks along a segment, radians. Default 0.01
    /// (≈ 1 cm at the hand for the arm's 1.2 m reach).
    pub check_step_rad: f64,
    /// RRT-Connect iterations before giving up. Default 2000.
    pub rrt_max_iterations: usize,
    /// RRT extension step (Euclidean in joint space), radians. Default 0.2.
    pub rrt_step_rad: f64,
    /// Shortcut attempts after a path is found. Default 80.
    pub shortcut_iterations: usize,
    /// Seed of the path planner's random draws. Default 11.
    pub seed: u64,
}

impl Default for PathPlannerSettings {
    fn default() -> Self {
        PathPlannerSettings {
            check_step_rad: 0.01,
            rrt_max_iterations: 2000,
            rrt_step_rad: 0.2,
            shortcut_iterations: 80,
            seed: 11,
        }
    }
}

/// Settings of the whole grasp motion.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MotionSettings {
    /// Distance of the pre-grasp pose behind the grasp pose along the approach, metres. Default 0.10.
    pub pre_grasp_distance_m: f64,
    /// How far the object is lifted (world +z), metres. Default 0.10.
    pub lift_height_m: f64,
    /// Spacing of IK waypoints along the approach and lift, metres. Default 0.01.
    pub waypoint_spacing_m: f64,
    /// Largest joint change between consecutive waypoints, radians. Default 0.25.
    pub max_joint_jump_rad: f64,
    /// Also try the hand turned by 180° about its approach axis (thumb and index swapped; the
    /// calliper is symmetric). Default true.
    pub try_flipped_hand: bool,
    /// IK for the pre-grasp pose.
    pub ik: IkSettings,
    /// Transit path planning.
    pub path_planner: PathPlannerSettings,
}

impl Default for MotionSettings {
    fn default() -> Self {
        MotionSettings {
            pre_grasp_distance_m: 0.10,
            lift_height_m: 0.10,
            waypoint_spacing_m: 0.01,
            max_joint_jump_rad: 0.25,
            try_flipped_hand: true,
            ik: IkSettings::default(),
            path_planner: PathPlannerSettings::default(),
        }
    }
}

/// The pre-grasp pose: `tcp` moved back by `distance` along its approach axis (hand +z).
pub(crate) fn pre_grasp_pose(tcp: &Iso3, distance: f64) -> Iso3 {
    let approach = tcp.rotation * Vector3::z();
    Iso3::from_parts(
        (tcp.translation.vector - approach * distance).into(),
        tcp.rotation,
    )
}

/// Poses from `from` to `to` (inclusive) at most `spacing` apart: linear in position, slerp in
/// orientation.
pub(crate) fn interpolate_poses(from: &Iso3, to: &Iso3, spacing: f64) -> Vec<Iso3> {
    let dist = (to.translation.vector - from.translation.vector).norm();
    let angle = (to.rotation * from.rotation.inverse()).angle();
    // 0.1 rad of hand rotation counts like 1 cm.
    let n = ((dist.max(angle * 0.1)) / spacing.max(1e-6)).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| match k {
            0 => *from,
            k if k == n => *to,
            k => {
                let t = k as f64 / n as f64;
                let p = from.translation.vector.lerp(&to.translation.vector, t);
                let r: UnitQuat = from.rotation.slerp(&to.rotation, t);
                Iso3::from_parts(p.into(), r)
            }
        })
        .collect()
}

/// Why a motion could not be planned.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionFailure {
    /// No IK solution for a pose of the motion.
    #[error("ik: {stage}: {reason}")]
    Ik {
        /// Which pose ("pre-grasp", "approach waypoint 3", ...).
        stage: String,
        /// Why.
        reason: String,
        /// True when the pose was reached but every configuration collides (a blocked pose,
        /// reported as `path_blocked`).
        collision: bool,
    },
    /// No collision-free path: the message starts with the stage (`transit`, `approach`, `close`,
    /// `lift`) and names the geom pair.
    #[error("{0}")]
    Blocked(String),
}

/// The straight Cartesian IK chain from `q_from` (whose tcp pose is `from`) to `to`.
///
/// # Errors
/// [`MotionFailure::Ik`] when a waypoint has no solution or the chain jumps.
pub(crate) fn cartesian_chain(
    arm: &ArmIndex,
    scratch: &mut SimData<'_>,
    q_from: &JointVec,
    from: &Iso3,
    to: &Iso3,
    settings: &MotionSettings,
    stage: &str,
) -> Result<Vec<JointVec>, MotionFailure> {
    let poses = interpolate_poses(from, to, settings.waypoint_spacing_m);
    let ik = IkSettings {
        restarts: 0,
        ..settings.ik.clone()
    };
    let mut chain = vec![*q_from];
    for (k, pose) in poses.iter().enumerate().skip(1) {
        let prev = chain[chain.len() - 1];
        let sol = solve_ik_indexed(arm, scratch, pose, &prev, &ik).map_err(|e| MotionFailure::Ik {
            stage: format!("{stage} waypoint {k}"),
            reason: e.to_string(),
            collision: false,
        })?;
        let jump = sol
            .q
            .iter()
            .zip(&prev)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if jump > settings.max_joint_jump_rad {
            return Err(MotionFailure::Ik {
                stage: format!("{stage} waypoint {k}"),
                reason: format!(
                    "joint jump {jump:.3} rad exceeds {:.3} rad",
                    settings.max_joint_jump_rad
                ),
                collision: false,
            });
        }
        chain.push(sol.q);
    }
    Ok(chain)
}

/// Checks a joint chain (consecutive configurations joined by straight segments) for collisions
/// before any simulation step: every segment at [`PathPlannerSettings::check_step_rad`], the pads
/// `opening` apart, contacts with `ignore`d geoms skipped.
///
/// # Errors
/// [`MotionFailure::Blocked`] naming `stage`, the waypoint and the geom pair (and whether it is a
/// self-collision).
pub(crate) fn check_chain(
    checker: &mut CollisionChecker<'_>,
    chain: &[JointVec],
    opening: f64,
    ignore: Option<&[bool]>,
    step: f64,
    stage: &str,
) -> Result<(), MotionFailure> {
    if let Some(first) = chain.first()
        && let Some(pair) = checker.collision_ignoring(first, opening, ignore)
    {
        return Err(blocked(checker, stage, 0, pair));
    }
    for (k, w) in chain.windows(2).enumerate() {
        if let Some((_, pair)) = checker.segment_collision(&w[0], &w[1], (opening, opening), step, ignore) {
            return Err(blocked(checker, stage, k + 1, pair));
        }
    }
    Ok(())
}

/// The `path_blocked` failure of a contact found at waypoint `k` of `stage`.
pub fn blocked(checker: &CollisionChecker<'_>, stage: &str, k: usize, pair: (usize, usize)) -> MotionFailure {
    let kind = if checker.robot().is_self_contact(pair) {
        "self_collision"
    } else {
        "collides_with_scene"
    };
    MotionFailure::Blocked(format!(
        "{stage}: {kind} {} at waypoint {k}",
        geom_pair_names(checker.model(), pair)
    ))
}

/// Collision checks of robot configurations against a frozen world state.
pub struct CollisionChecker<'m> {
    data: MjData<&'m MjModel>,
    robot: RobotIndex,
    /// Number of configurations checked so far.
    pub checks: u64,
}

impl<'m> CollisionChecker<'m> {
    /// A checker whose non-arm coordinates are `world_qpos` (length nq).
    pub fn new(model: &'m MjModel, robot: &RobotIndex, world_qpos: &[f64]) -> Self {
        let mut data = MjData::new(model);
        let n = data.qpos().len().min(world_qpos.len());
        data.qpos_mut()[..n].copy_from_slice(&world_qpos[..n]);
        CollisionChecker {
            data,
            robot: robot.clone(),
            checks: 0,
        }
    }

    /// The first robot contact in configuration `q` with the pads `opening` apart.
    pub fn collision(&mut self, q: &JointVec, opening: f64) -> Option<(usize, usize)> {
        self.collision_ignoring(q, opening, None)
    }

    /// [`CollisionChecker::collision`] skipping contacts with the geoms marked in `ignore` (the
    /// target once it is held).
    pub(crate) fn collision_ignoring(
        &mut self,
        q: &JointVec,
        opening: f64,
        ignore: Option<&[bool]>,
    ) -> Option<(usize, usize)> {
        self.checks += 1;
        self.robot.arm.write_q(&mut self.data, q);
        self.robot.write_opening(&mut self.data, opening);
        self.data.kinematics();
        self.data.collision();
        self.robot.robot_contact_ignoring(&self.data, ignore)
    }

    /// The first contact along the straight joint segment `a → b` (opening interpolated from
    /// `opening.0` to `opening.1`), checked at steps of at most `step` radians per joint and
    /// 5 mm of opening; `a` itself is not checked, `b` is. Returns the step's fraction and the pair.
    pub(crate) fn segment_collision(
        &mut self,
        a: &JointVec,
        b: &JointVec,
        opening: (f64, f64),
        step: f64,
        ignore: Option<&[bool]>,
    ) -> Option<(f64, (usize, usize))> {
        let longest = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let n = (longest / step.max(1e-6))
            .max((opening.1 - opening.0).abs() / 0.005)
            .ceil()
            .max(1.0) as usize;
        (1..=n).find_map(|k| {
            let t = k as f64 / n as f64;
            let q: JointVec = std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t);
            let o = opening.0 + (opening.1 - opening.0) * t;
            self.collision_ignoring(&q, o, ignore).map(|pair| (t, pair))
        })
    }

    /// The robot's index.
    pub fn robot(&self) -> &RobotIndex {
        &self.robot
    }

    /// True when `q` is collision-free.
    pub fn free(&mut self, q: &JointVec, opening: f64) -> bool {
        self.collision(q, opening).is_none()
    }

    /// True when the straight joint segment `a → b` is free, checked at steps of at most `step`
    /// radians per joint (`a` itself is not checked, `b` is).
    pub fn segment_free(&mut self, a: &JointVec, b: &JointVec, opening: f64, step: f64) -> bool {
        let longest = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        let n = (longest / step.max(1e-6)).ceil().max(1.0) as usize;
        (1..=n).all(|k| {
            let t = k as f64 / n as f64;
            let q: JointVec = std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t);
            self.free(&q, opening)
        })
    }

    /// The model this checker works on.
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }
}

/// How the transit path was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// The straight joint segment was free.
    Straight,
    /// RRT-Connect (then shortcut smoothing).
    Rrt,
}

/// A collision-free joint path.
#[derive(Debug, Clone, PartialEq)]
pub struct JointPath {
    /// Vertices, start first; consecutive vertices are joined by checked straight segments.
    pub waypoints: Vec<JointVec>,
    /// How it was found.
    pub kind: PathKind,
    /// RRT iterations used (0 for a straight path).
    pub iterations: usize,
}

fn dist(a: &JointVec, b: &JointVec) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

struct Tree {
    nodes: Vec<JointVec>,
    parent: Vec<usize>,
}

impl Tree {
    fn new(root: JointVec) -> Self {
        Tree {
            nodes: vec![root],
            parent: vec![usize::MAX],
        }
    }

    fn nearest(&self, q: &JointVec) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, n) in self.nodes.iter().enumerate() {
            let d = dist(n, q);
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    fn path_to_root(&self, mut i: usize) -> Vec<JointVec> {
        let mut out = vec![self.nodes[i]];
        while self.parent[i] != usize::MAX {
            i = self.parent[i];
            out.push(self.nodes[i]);
        }
        out
    }
}

#[derive(PartialEq)]
enum Extend {
    Trapped,
    Advanced,
    Reached,
}

fn extend(
    tree: &mut Tree,
    q: &JointVec,
    checker: &mut CollisionChecker<'_>,
    opening: f64,
    s: &PathPlannerSettings,
) -> Extend {
    let near = tree.nearest(q);
    let from = tree.nodes[near];
    let d = dist(&from, q);
    let (target, reached) = if d <= s.rrt_step_rad {
        (*q, true)
    } else {
        let t = s.rrt_step_rad / d;
        (std::array::from_fn(|i| from[i] + (q[i] - from[i]) * t), false)
    };
    if !checker.segment_free(&from, &target, opening, s.check_step_rad) {
        return Extend::Trapped;
    }
    tree.nodes.push(target);
    tree.parent.push(near);
    if reached {
        Extend::Reached
    } else {
        Extend::Advanced
    }
}

/// A collision-free path from `start` to `goal` with the pads `opening` apart: the straight
/// segment when free, otherwise RRT-Connect with shortcut smoothing. `lower`/`upper` bound the
/// sampling (joint limits).
///
/// # Errors
/// [`MotionFailure::Blocked`] when the start or goal collides (naming the geoms) or no path is
/// found within the iteration budget.
pub fn plan_path(
    checker: &mut CollisionChecker<'_>,
    start: &JointVec,
    goal: &JointVec,
    opening: f64,
    lower: &JointVec,
    upper: &JointVec,
    s: &PathPlannerSettings,
) -> Result<JointPath, MotionFailure> {
    if let Some(pair) = checker.collision(start, opening) {
        return Err(MotionFailure::Blocked(format!(
            "transit: start in collision ({})",
            geom_pair_names(checker.model(), pair)
        )));
    }
    if let Some(pair) = checker.collision(goal, opening) {
        return Err(MotionFailure::Blocked(format!(
            "transit: pre-grasp configuration in collision ({})",
            geom_pair_names(checker.model(), pair)
        )));
    }
    if checker.segment_free(start, goal, opening, s.check_step_rad) {
        return Ok(JointPath {
            waypoints: vec![*start, *goal],
            kind: PathKind::Straight,
            iterations: 0,
        });
    }
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let mut a = Tree::new(*start);
    let mut b = Tree::new(*goal);
    let mut a_is_start = true;
    for it in 1..=s.rrt_max_iterations {
        let sample: JointVec = std::array::from_fn(|i| rng.random_range(lower[i]..=upper[i]));
        if extend(&mut a, &sample, checker, opening, s) != Extend::Trapped {
            let q_new = a.nodes[a.nodes.len() - 1];
            let mut status = Extend::Advanced;
            while status == Extend::Advanced {
                status = extend(&mut b, &q_new, checker, opening, s);
            }
            if status == Extend::Reached {
                let mut from_a = a.path_to_root(a.nodes.len() - 1);
                from_a.reverse();
                let from_b = b.path_to_root(b.nodes.len() - 1);
                // from_a ends at q_new, from_b starts at q_new.
                let mut path: Vec<JointVec> = from_a;
                path.extend(from_b.into_iter().skip(1));
                if !a_is_start {
                    path.reverse();
                }
                let path = shortcut(checker, path, opening, s, &mut rng);
                return Ok(JointPath {
                    waypoints: path,
                    kind: PathKind::Rrt,
                    iterations: it,
                });
            }
        }
        std::mem::swap(&mut a, &mut b);
        a_is_start = !a_is_start;
    }
    Err(MotionFailure::Blocked(format!(
        "transit: no collision-free path after {} RRT-Connect iterations ({} collision checks)",
        s.rrt_max_iterations, checker.checks
    )))
}

/// Random shortcut smoothing: replaces the part between two random vertices by the straight
/// segment when that is free.
fn shortcut(
    checker: &mut CollisionChecker<'_>,
    mut path: Vec<JointVec>,
    opening: f64,
    s: &PathPlannerSettings,
    rng: &mut ChaCha8Rng,
) -> Vec<JointVec> {
    for _ in 0..s.shortcut_iterations {
        if path.len() < 3 {
            break;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if checker.segment_free(&path[i], &path[j], opening, s.check_step_rad) {
            path.drain(i + 1..j);
        }
    }
    path
}

/// Quintic ease 10τ³ − 15τ⁴ + 6τ⁵ (zero velocity and acceleration at both ends); peak slope 1.875.
pub(crate) fn ease(tau: f64) -> f64 {
    let t = tau.clamp(0.0, 1.0);
    t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
}

/// How a [`Trajectory`] passes its knots.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Timing {
    /// Stop at every knot; entry `k` is the end time of segment `k` (knot k → k+1), seconds.
    StopAtKnots(Vec<f64>),
    /// One ease over the whole polyline in this many seconds (constant spacing of the knots along
    /// the path is assumed, as for Cartesian waypoints).
    Through(f64),
}

/// Joint setpoints over time. The constructors expect at least one knot; `sample` and `end` panic
/// on a trajectory without knots (the planner never makes one).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Trajectory {
    /// Knots, radians.
    pub knots: Vec<JointVec>,
    /// Their timing.
    pub timing: Timing,
}

impl Trajectory {
    /// A trajectory that rests at each knot, each segment an ease whose peak joint speed is at most
    /// `speed_fraction` of `vmax` (rad/s), and at least `min_segment_s` long.
    pub(crate) fn stop_at_knots(
        knots: Vec<JointVec>,
        vmax: &JointVec,
        speed_fraction: f64,
        min_segment_s: f64,
    ) -> Self {
        let mut t = 0.0;
        let ends = knots
            .windows(2)
            .map(|w| {
                t += segment_time(&w[0], &w[1], vmax, speed_fraction).max(min_segment_s);
                t
            })
            .collect();
        Trajectory {
            knots,
            timing: Timing::StopAtKnots(ends),
        }
    }

    /// A trajectory through all knots with one ease of `duration` seconds (made longer when a
    /// joint would exceed `speed_fraction` of `vmax`).
    pub(crate) fn through_knots(
        knots: Vec<JointVec>,
        duration: f64,
        vmax: &JointVec,
        speed_fraction: f64,
    ) -> Self {
        let joint_time: f64 = knots
            .windows(2)
            .map(|w| segment_time(&w[0], &w[1], vmax, speed_fraction))
            .sum();
        Trajectory {
            knots,
            timing: Timing::Through(duration.max(joint_time).max(1e-3)),
        }
    }

    /// Total duration, seconds.
    pub(crate) fn duration(&self) -> f64 {
        match &self.timing {
            Timing::StopAtKnots(ends) => ends.last().copied().unwrap_or(0.0),
            Timing::Through(d) => *d,
        }
    }

    /// The last knot.
    pub(crate) fn end(&self) -> JointVec {
        self.knots[self.knots.len() - 1]
    }

    /// The setpoint at time `t` seconds (clamped to the ends).
    pub(crate) fn sample(&self, t: f64) -> JointVec {
        let n = self.knots.len();
        if n == 1 || t <= 0.0 {
            return self.knots[0];
        }
        if t >= self.duration() {
            return self.knots[n - 1];
        }
        let lerp = |a: &JointVec, b: &JointVec, s: f64| -> JointVec {
            std::array::from_fn(|i| a[i] + (b[i] - a[i]) * s)
        };
        match &self.timing {
            Timing::StopAtKnots(ends) => {
                let k = ends.iter().position(|&e| t < e).unwrap_or(n - 2);
                let start = if k == 0 { 0.0 } else { ends[k - 1] };
                let len = (ends[k] - start).max(1e-12);
                lerp(&self.knots[k], &self.knots[k + 1], ease((t - start) / len))
            }
            Timing::Through(d) => {
                let x = ease(t / d) * (n - 1) as f64;
                let k = (x.floor() as usize).min(n - 2);
                lerp(&self.knots[k], &self.knots[k + 1], x - k as f64)
            }
        }
    }
}

/// Time of an eased straight segment whose peak speed stays within `fraction · vmax`.
fn segment_time(a: &JointVec, b: &JointVec, vmax: &JointVec, fraction: f64) -> f64 {
    (0..DOF)
        .map(|i| 1.875 * (b[i] - a[i]).abs() / (vmax[i] * fraction).max(1e-9))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn interpolation_is_spaced_and_ends_exactly(
            d in proptest::array::uniform3(-0.5..0.5f64),
            angle in 0.0..3.0f64,
            spacing in 0.002..0.05f64,
        ) {
            let a = Iso3::translation(0.1, 0.2, 0.3);
            let b = Iso3::from_parts(
                (a.translation.vector + Vector3::from(d)).into(),
                UnitQuat::from_axis_angle(&Vector3::x_axis(), angle),
            );
            let poses = interpolate_poses(&a, &b, spacing);
            prop_assert_eq!(poses[0], a);
            let last = poses[poses.len() - 1];
            prop_assert!((last.translation.vector - b.translation.vector).norm() < 1e-12);
            prop_assert!(last.rotation.angle_to(&b.rotation) < 1e-9);
            for w in poses.windows(2) {
                prop_assert!((w[1].translation.vector - w[0].translation.vector).norm() <= spacing + 1e-12);
                prop_assert!(w[1].rotation.angle_to(&w[0].rotation) <= 10.0 * spacing + 1e-9);
            }
        }

        #[test]
        fn trajectory_samples_stay_within_the_knots(
            knots in proptest::collection::vec(proptest::array::uniform7(-2.0..2.0f64), 2..6),
            t in 0.0..1.0f64,
        ) {
            let vmax = [1.0; DOF];
            for tr in [
                Trajectory::stop_at_knots(knots.clone(), &vmax, 0.5, 0.1),
                Trajectory::through_knots(knots.clone(), 1.0, &vmax, 0.5),
            ] {
                let q = tr.sample(t * tr.duration());
                for i in 0..DOF {
                    let lo = knots.iter().map(|k| k[i]).fold(f64::INFINITY, f64::min);
                    let hi = knots.iter().map(|k| k[i]).fold(f64::NEG_INFINITY, f64::max);
                    prop_assert!(q[i] >= lo - 1e-12 && q[i] <= hi + 1e-12);
                }
                prop_assert_eq!(tr.sample(tr.duration()), knots[knots.len() - 1]);
                prop_assert_eq!(tr.sample(0.0), knots[0]);
            }
        }
    }

    #[test]
    fn ease_has_the_right_ends_and_symmetry() {
        assert_eq!(ease(0.0), 0.0);
        assert_eq!(ease(1.0), 1.0);
        assert!((ease(0.5) - 0.5).abs() < 1e-15);
        for k in 0..=10 {
            let t = k as f64 / 10.0;
            assert!((ease(t) + ease(1.0 - t) - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn pre_grasp_is_behind_along_the_approach() {
        let down = UnitQuat::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        let tcp = Iso3::from_parts(Vector3::new(0.5, 0.0, 0.05).into(), down);
        let pre = pre_grasp_pose(&tcp, 0.1);
        assert!((pre.translation.vector - Vector3::new(0.5, 0.0, 0.15)).norm() < 1e-12);
    }

    #[test]
    fn interpolated_poses_are_evenly_spaced_and_end_exactly() {
        let a = Iso3::translation(0.0, 0.0, 0.0);
        let b = Iso3::translation(0.1, 0.0, 0.0);
        let poses = interpolate_poses(&a, &b, 0.01);
        assert_eq!(poses.len(), 11);
        assert_eq!(poses[10].translation.vector, b.translation.vector);
        for w in poses.windows(2) {
            assert!(((w[1].translation.vector - w[0].translation.vector).norm() - 0.01).abs() < 1e-12);
        }
    }

    #[test]
    fn trajectories_start_and_end_at_their_knots_and_respect_speed() {
        let a = [0.0; DOF];
        let mut b = [0.0; DOF];
        b[0] = 1.0;
        let mut c = b;
        c[3] = -0.5;
        let vmax = [1.0; DOF];
        let tr = Trajectory::stop_at_knots(vec![a, b, c], &vmax, 0.5, 0.1);
        assert_eq!(tr.sample(0.0), a);
        assert_eq!(tr.sample(tr.duration() + 1.0), c);
        // segment 1 takes 1.875 * 1 / 0.5 = 3.75 s and stops at b.
        let mid = tr.sample(3.75);
        assert!((mid[0] - 1.0).abs() < 1e-12 && mid[3].abs() < 1e-12);
        let dt = 1e-3;
        let mut prev = tr.sample(0.0);
        let mut t = dt;
        while t < tr.duration() {
            let q = tr.sample(t);
            let speed = (0..DOF).map(|i| (q[i] - prev[i]).abs() / dt).fold(0.0, f64::max);
            assert!(speed <= 0.5 + 1e-3, "speed {speed} at {t}");
            prev = q;
            t += dt;
        }
        let th = Trajectory::through_knots(vec![a, b, c], 0.1, &vmax, 0.5);
        assert!(th.duration() >= 3.75, "joint speed limit lengthens the ease");
        assert_eq!(th.sample(th.duration()), c);
    }
}
