//! Loud failures: each planner's outcomes at a glance, and a warning for a planner whose trials
//! mostly never got as far as a grasp because the planner or the harness failed.
//!
//! A planner *fails loudly* when more than [`FAILING_FRACTION`] of its trials end in
//! `planner_error`, `crashed` or `time_limit` (an external planner that cannot start, a
//! broken model, a hung trial): the campaign prints a warning naming the planner, the count and
//! the first such trial's `detail` on stderr, `report.md` starts with it, and
//! `graspsim campaign --strict` exits 1.

use crate::campaign::record::TrialRecord;
use crate::exec::Outcome;
use std::collections::BTreeMap;
use std::fmt::Write;

/// The share of a planner's trials that may end in a harness or planner failure before it is
/// reported as failing: one in ten (a planner that cannot start fails them all; a few crashed
/// trials in a long campaign stay a note in the outcome tables).
pub const FAILING_FRACTION: f64 = 0.1;

/// The outcomes that say the trial never got a fair run: the planner failed, the harness
/// failed or the trial ran out of time.
pub const BROKEN_OUTCOMES: [Outcome; 3] = [Outcome::PlannerError, Outcome::Crashed, Outcome::TimeLimit];

/// One planner's outcomes over a campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerHealth {
    /// The planner's name.
    pub planner: String,
    /// Its trials.
    pub trials: u64,
    /// Trials per outcome.
    pub outcomes: BTreeMap<Outcome, u64>,
    /// Trials that ended in one of [`BROKEN_OUTCOMES`].
    pub broken: u64,
    /// The first such trial (lowest trial number): its number, outcome and `detail`.
    pub first_broken: Option<(usize, Outcome, String)>,
}

impl PlannerHealth {
    /// Whether more than [`FAILING_FRACTION`] of the planner's trials are broken.
    pub fn is_failing(&self) -> bool {
        self.trials > 0 && self.broken as f64 > FAILING_FRACTION * self.trials as f64
    }

    /// `planner `NAME`: N trials: K outcome, ...` (outcomes in report order).
    pub fn summary_line(&self) -> String {
        let counts: Vec<String> = Outcome::ALL
            .iter()
            .filter_map(|o| self.outcomes.get(o).map(|k| format!("{k} {o}")))
            .collect();
        format!(
            "planner `{}`: {} trials: {}",
            self.planner,
            self.trials,
            counts.join(", ")
        )
    }

    /// The warning of a failing planner (see [`PlannerHealth::is_failing`]), quoting the first
    /// broken trial's detail; `None` for a planner that is not failing.
    pub fn warning(&self) -> Option<String> {
        if !self.is_failing() {
            return None;
        }
        let (trial, outcome, detail) = self.first_broken.as_ref()?;
        let detail = if detail.is_empty() {
            "(no detail)"
        } else {
            detail.as_str()
        };
        Some(format!(
            "planner `{}`: {} of {} trials ended in planner_error, crashed or time_limit (more than \
             1 in 10); the first, trial {trial} ({outcome}): {detail}",
            self.planner, self.broken, self.trials
        ))
    }
}

/// Every planner's outcomes in `records`, by planner name.
pub fn planner_health(records: &[TrialRecord]) -> Vec<PlannerHealth> {
    let mut by_planner: BTreeMap<&str, PlannerHealth> = BTreeMap::new();
    for r in records {
        let h = by_planner
            .entry(r.planner.as_str())
            .or_insert_with(|| PlannerHealth {
                planner: r.planner.clone(),
                trials: 0,
                outcomes: BTreeMap::new(),
                broken: 0,
                first_broken: None,
            });
        h.trials += 1;
        *h.outcomes.entry(r.outcome).or_default() += 1;
        if BROKEN_OUTCOMES.contains(&r.outcome) {
            h.broken += 1;
            if h.first_broken.as_ref().is_none_or(|(t, _, _)| r.trial < *t) {
                h.first_broken = Some((r.trial, r.outcome, r.detail.clone()));
            }
        }
    }
    by_planner.into_values().collect()
}

/// The warnings of every failing planner in `records` (empty when none fails).
pub fn warnings(records: &[TrialRecord]) -> Vec<String> {
    planner_health(records)
        .iter()
        .filter_map(PlannerHealth::warning)
        .collect()
}

/// The warnings as the first section of `report.md` (nothing when no planner fails).
pub(crate) fn warnings_markdown(records: &[TrialRecord]) -> String {
    let mut md = String::new();
    let warnings = warnings(records);
    if warnings.is_empty() {
        return md;
    }
    let _ = writeln!(md, "## Warning: failing planners\n");
    for w in warnings {
        let _ = writeln!(md, "- **{w}**");
    }
    let _ = writeln!(md);
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::{Modality, SceneRef, TrialKind, TrialSpec};

    fn record(trial: usize, planner: &str, outcome: Outcome, detail: &str) -> TrialRecord {
        let spec = TrialSpec {
            trial,
            kind: TrialKind::GraspPoints,
            scene: SceneRef::File("s.toml".into()),
            scene_name: "s".into(),
            object: "A".into(),
            modality: Modality::Laser,
            planner: planner.into(),
            repetition: 0,
            seed: 1,
            exec_seed: 1,
            calibration_seed: 1,
            gripper: None,
        };
        let mut r = TrialRecord::new(&spec, outcome);
        r.detail = detail.into();
        r
    }

    #[test]
    fn a_planner_is_failing_above_one_in_ten_and_its_first_error_is_quoted() {
        let mut records: Vec<TrialRecord> = (0..10)
            .map(|i| record(i, "paper", Outcome::OnOptimalGrasp, ""))
            .collect();
        records.push(record(10, "paper", Outcome::Crashed, "boom"));
        records.push(record(12, "py", Outcome::PlannerError, "second"));
        records.push(record(11, "py", Outcome::PlannerError, "could not start"));
        let health = planner_health(&records);
        assert_eq!(health.len(), 2);
        // 1 crashed of 11 trials is less than a tenth: not failing.
        assert!(!health[0].is_failing(), "{:?}", health[0]);
        assert!(
            health[0]
                .summary_line()
                .contains("10 on_optimal_grasp, 1 crashed")
        );
        let w = warnings(&records);
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("`py`") && w[0].contains("2 of 2") && w[0].contains("trial 11"));
        assert!(w[0].contains("could not start"), "{}", w[0]);
        assert!(warnings_markdown(&records).starts_with("## Warning"));
        assert!(warnings_markdown(&records[..10]).is_empty());
    }
}
