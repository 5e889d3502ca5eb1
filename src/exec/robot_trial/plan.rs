//! A trial's plan, made before the first simulation step: the plan's own checks (too wide, not
//! feasible), the hand poses to try, the approach opening, and the collision-checked motion of one
//! hand pose (IK, approach, close, lift, transit).

use crate::exec::ik::{IkReason, SimData, solve_ik_best};
use crate::exec::motion::{
    CollisionChecker, JointVec, MotionFailure, PathKind, RobotIndex, blocked, cartesian_chain, check_chain,
    geom_pair_names, plan_path, pre_grasp_pose,
};
use crate::exec::outcome::Outcome;
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{Grasp, InfeasibleReason};
use crate::math::{Iso3, UnitQuat, Vector3};

use super::TrialSettings;

/// The grasp plan turned into motion: everything computed (and collision-checked) before the
/// first simulation step.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Motion {
    /// Home to pre-grasp, joint waypoints (radians).
    pub transit: Vec<JointVec>,
    /// How the transit was found.
    pub kind: PathKind,
    /// Pre-grasp to grasp, one configuration per Cartesian waypoint.
    pub approach: Vec<JointVec>,
    /// Grasp to lifted, one configuration per Cartesian waypoint.
    pub lift: Vec<JointVec>,
    /// True for the hand turned 180° about its approach axis.
    pub flipped: bool,
    /// Length of the approach, metres.
    pub approach_length: f64,
    /// Height of the lift, metres.
    pub lift_length: f64,
}

/// The hand poses (tcp, world frame) to try, in order, with whether each is the flipped hand: the planned pose, then (when `try_free_range`) the other rolls
/// of the planner's collision-free range about the grasp axis (hand y), nearest first, in the
/// planner's step; each also turned 180° about the approach axis when `try_flipped_hand` (the
/// calliper is symmetric). The planner does not know the arm, as in the paper, where a path
/// planner brought the hand to the pose: the first pose the arm can reach on a free path is taken.
pub(crate) fn hand_variants(grasp: &Grasp, s: &TrialSettings) -> Vec<(Iso3, bool)> {
    let mut rolls = vec![0.0f64];
    if s.try_free_range
        && let Some((lo, hi)) = grasp.free_range_deg
    {
        let step = 5.0;
        let mut k = 1;
        loop {
            let mut any = false;
            for d in [k as f64 * step, -(k as f64) * step] {
                let r = grasp.roll_deg + d;
                if r >= lo - 1e-9 && r <= hi + 1e-9 {
                    rolls.push(d);
                    any = true;
                }
            }
            if !any {
                break;
            }
            k += 1;
        }
    }
    let flip = UnitQuat::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    let mut out = Vec::new();
    for d in rolls {
        let tcp = grasp.tcp * UnitQuat::from_axis_angle(&Vector3::y_axis(), d.to_radians());
        out.push((tcp, false));
        if s.motion.try_flipped_hand {
            out.push((tcp * flip, true));
        }
    }
    out
}

pub(super) fn infeasible_outcome(grasp: &Grasp, gripper: &GripperSpec) -> Option<(Outcome, String)> {
    if !grasp.feasible {
        let outcome = match grasp.reason {
            Some(InfeasibleReason::TooWide) => Outcome::TooWide,
            _ => Outcome::NoFeasibleGrasp,
        };
        let why = grasp.reason.map_or("unspecified", |r| r.as_str());
        return Some((outcome, format!("plan marked infeasible ({why})")));
    }
    if !(grasp.width_m.is_finite() && grasp.width_m >= 0.0) {
        return Some((
            Outcome::NoFeasibleGrasp,
            format!("plan width {} is not a width", grasp.width_m),
        ));
    }
    if grasp.width_m > gripper.max_opening_m {
        return Some((
            Outcome::TooWide,
            format!(
                "width {:.4} m exceeds the maximum opening {:.4} m",
                grasp.width_m, gripper.max_opening_m
            ),
        ));
    }
    let finite = grasp
        .tcp
        .translation
        .vector
        .iter()
        .chain(grasp.tcp.rotation.coords.iter())
        .all(|v| v.is_finite());
    if !finite {
        return Some((Outcome::NoFeasibleGrasp, "plan tcp pose is not finite".into()));
    }
    None
}

/// The pad opening while the hand approaches, metres: the plan's `approach_opening_m` (fully
/// open unless the planner's collision model found no room), or, when that is not a usable value,
/// the planned width plus the gripper's approach clearance (at most its maximum opening). The one
/// place the approach opening is decided.
pub(crate) fn approach_opening(grasp: &Grasp, gripper: &GripperSpec) -> f64 {
    let narrowest = (grasp.width_m + gripper.approach_clearance_m).min(gripper.max_opening_m);
    let planned = grasp.approach_opening_m;
    // The planner's opening (fully open unless the neighbours leave no room); a value that is not
    // finite or outside [narrowest, max] is not one the planner's collision model decided.
    if planned.is_finite() && planned >= narrowest - 1e-9 && planned <= gripper.max_opening_m + 1e-9 {
        planned.min(gripper.max_opening_m)
    } else {
        narrowest
    }
}

/// Plans the whole motion for one hand orientation before any simulation step: IK for the
/// pre-grasp pose (several seeds, collision-checked, the cheapest by
/// [`crate::exec::ik::solution_cost`]), the straight approach and lift chains, and the transit from
/// home; the approach (hand open at `opening`), the close (pads from `opening` to the planned
/// `width`, the target ignored), the lift (pads at `width`, target ignored: it moves with the
/// hand) and the transit are all collision-checked against the scene, the table and the robot.
#[allow(clippy::too_many_arguments)]
pub(crate) fn plan_variant(
    robot: &RobotIndex,
    scratch: &mut SimData<'_>,
    checker: &mut CollisionChecker<'_>,
    tcp: &Iso3,
    opening: f64,
    width: f64,
    target_geom: &[bool],
    s: &TrialSettings,
) -> Result<Motion, MotionFailure> {
    let m = &s.motion;
    let step = m.path_planner.check_step_rad;
    let pre = pre_grasp_pose(tcp, m.pre_grasp_distance_m);
    let sol = {
        let mut accept = |q: &JointVec| match checker.collision(q, opening) {
            None => Ok(()),
            Some(pair) => {
                let reason = if checker.robot().is_self_contact(pair) {
                    IkReason::SelfCollision
                } else {
                    IkReason::CollidesWithScene
                };
                Err((reason, geom_pair_names(checker.model(), pair)))
            }
        };
        solve_ik_best(&robot.arm, scratch, &pre, &s.home_q, &m.ik, &mut accept).map_err(|e| {
            MotionFailure::Ik {
                stage: "pre-grasp".into(),
                collision: matches!(
                    e.reason(),
                    Some(IkReason::SelfCollision | IkReason::CollidesWithScene)
                ),
                reason: e.to_string(),
            }
        })?
    };
    let approach = cartesian_chain(&robot.arm, scratch, &sol.q, &pre, tcp, m, "approach")?;
    check_chain(checker, &approach, opening, None, step, "approach")?;
    let q_grasp = approach[approach.len() - 1];
    let closed = width.min(opening);
    if let Some((_, pair)) =
        checker.segment_collision(&q_grasp, &q_grasp, (opening, closed), step, Some(target_geom))
    {
        return Err(blocked(checker, "close", 0, pair));
    }
    let lifted = Iso3::from_parts(
        (tcp.translation.vector + Vector3::z() * m.lift_height_m).into(),
        tcp.rotation,
    );
    let lift = cartesian_chain(&robot.arm, scratch, &q_grasp, tcp, &lifted, m, "lift")?;
    check_chain(checker, &lift, closed, Some(target_geom), step, "lift")?;
    let path = plan_path(
        checker,
        &s.home_q,
        &sol.q,
        opening,
        &robot.arm.lower,
        &robot.arm.upper,
        &m.path_planner,
    )?;
    Ok(Motion {
        transit: path.waypoints,
        kind: path.kind,
        approach,
        lift,
        flipped: false,
        approach_length: m.pre_grasp_distance_m,
        lift_length: m.lift_height_m,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Point3;

    fn grasp(width: f64, feasible: bool, reason: Option<InfeasibleReason>) -> Grasp {
        Grasp {
            p1: Point3::new(0.5, -width / 2.0, 0.05),
            p2: Point3::new(0.5, width / 2.0, 0.05),
            axis: Vector3::y(),
            tcp: Iso3::translation(0.5, 0.0, 0.05),
            roll_deg: 0.0,
            width_m: width,
            approach_opening_m: (width + 0.03).min(0.1),
            approach: -Vector3::z(),
            free_range_deg: None,
            centre_shift_m: 0.0,
            feasible,
            reason,
        }
    }

    #[test]
    fn infeasible_plans_map_to_their_outcomes() {
        let g = GripperSpec::default_hand();
        assert_eq!(infeasible_outcome(&grasp(0.05, true, None), &g), None);
        assert_eq!(
            infeasible_outcome(&grasp(0.12, true, None), &g).unwrap().0,
            Outcome::TooWide
        );
        assert_eq!(
            infeasible_outcome(&grasp(0.12, false, Some(InfeasibleReason::TooWide)), &g)
                .unwrap()
                .0,
            Outcome::TooWide
        );
        assert_eq!(
            infeasible_outcome(
                &grasp(0.05, false, Some(InfeasibleReason::NoCollisionFreePose)),
                &g
            )
            .unwrap()
            .0,
            Outcome::NoFeasibleGrasp
        );
        assert_eq!(
            infeasible_outcome(&grasp(f64::NAN, true, None), &g).unwrap().0,
            Outcome::NoFeasibleGrasp
        );
    }
}
