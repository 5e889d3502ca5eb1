//! The outcome of one trial: exactly one per trial. A robot trial ends in `success` (lifted and
//! held) or its first failure; a grasp-points trial in `on_optimal_grasp` / `off_optimal_grasp`
//! (its points judged against the object's optimal grasp) or the reason it has no points to judge.

use serde::{Deserialize, Serialize};

/// What happened in a trial (written to `trials.csv` in snake_case).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Robot trials only: grasped, lifted 10 cm and held for 5 s.
    Success,
    /// Grasp-points trials only: the grasp points lie within the judge's range of the object's
    /// optimal grasp (Table 2 counts these).
    OnOptimalGrasp,
    /// Grasp-points trials only: the planner gave grasp points for the object (feasible, or too
    /// wide for the hand) and they are off its optimal grasp.
    OffOptimalGrasp,
    /// The planner found no object at the target's place.
    NoObjectFound,
    /// The planner found no feasible grasp (no collision-free pose, degenerate object).
    NoFeasibleGrasp,
    /// The needed opening exceeds the gripper's maximum.
    TooWide,
    /// Inverse kinematics found no joint configuration for the pre-grasp or grasp pose.
    IkFailed,
    /// No collision-free path to the pre-grasp pose.
    PathBlocked,
    /// The hand hit something while approaching.
    CollisionOnApproach,
    /// The fingers closed without holding the object.
    Missed,
    /// The object slipped out while lifting.
    SlippedWhileLifting,
    /// The object fell during the hold.
    DroppedWhileHolding,
    /// MuJoCo reported warnings or non-finite state.
    SimUnstable,
    /// The trial ran past its wall-clock or simulated-time limit.
    TimeLimit,
    /// An external planner failed (exit, timeout, malformed or out-of-range reply, wrong protocol
    /// version); the reason and its first stderr lines are in the trial's `detail`.
    PlannerError,
    /// The harness itself failed inside the trial (a panic, a broken model): a bug to report,
    /// kept as an outcome so that the campaign goes on.
    Crashed,
}

impl Outcome {
    /// Every outcome, in report order.
    pub const ALL: [Outcome; 16] = [
        Outcome::Success,
        Outcome::OnOptimalGrasp,
        Outcome::OffOptimalGrasp,
        Outcome::NoObjectFound,
        Outcome::NoFeasibleGrasp,
        Outcome::TooWide,
        Outcome::IkFailed,
        Outcome::PathBlocked,
        Outcome::CollisionOnApproach,
        Outcome::Missed,
        Outcome::SlippedWhileLifting,
        Outcome::DroppedWhileHolding,
        Outcome::SimUnstable,
        Outcome::TimeLimit,
        Outcome::PlannerError,
        Outcome::Crashed,
    ];

    /// The snake_case name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::OnOptimalGrasp => "on_optimal_grasp",
            Outcome::OffOptimalGrasp => "off_optimal_grasp",
            Outcome::NoObjectFound => "no_object_found",
            Outcome::NoFeasibleGrasp => "no_feasible_grasp",
            Outcome::TooWide => "too_wide",
            Outcome::IkFailed => "ik_failed",
            Outcome::PathBlocked => "path_blocked",
            Outcome::CollisionOnApproach => "collision_on_approach",
            Outcome::Missed => "missed",
            Outcome::SlippedWhileLifting => "slipped_while_lifting",
            Outcome::DroppedWhileHolding => "dropped_while_holding",
            Outcome::SimUnstable => "sim_unstable",
            Outcome::TimeLimit => "time_limit",
            Outcome::PlannerError => "planner_error",
            Outcome::Crashed => "crashed",
        }
    }

    /// Parses the snake_case name.
    pub fn parse(s: &str) -> Option<Outcome> {
        Outcome::ALL.iter().copied().find(|o| o.as_str() == s)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
