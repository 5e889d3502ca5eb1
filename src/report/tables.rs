//! `report.md`: the paper's Tables 1, 2 and 3 with the simulation beside the published numbers,
//! rates with Wilson 95 % intervals, the outcome breakdown, the planner comparison, where the
//! simulation disagrees with the paper, and how to reproduce the run.

use crate::campaign::record::TrialRecord;
use crate::campaign::spec::{Modality, TrialKind};
use crate::exec::Outcome;
use crate::report::paper::{self, ordered_objects};
use crate::report::summary::{Count, PAPER_PLANNER, RunMeta, Summary};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

/// A rate whose paper value lies outside the simulation's Wilson 95 % interval.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Disagreement {
    /// Object name, or `Overall`.
    pub object: String,
    /// Which cell: `Table 2, laser`, `Table 3`, ...
    pub what: String,
    /// The simulation's count.
    pub simulation: Count,
    /// The paper's rate, 0..1.
    pub paper: f64,
    /// The simulation's Wilson 95 % interval.
    pub interval: (f64, f64),
}

/// The key used for the overall rows in [`disagreements`] and in the explanations map.
pub(crate) const OVERALL: &str = crate::campaign::spec::NOTES_OVERALL;

/// Every rate of `summary` (planner `paper`) whose paper value lies outside its Wilson 95 %
/// interval: Table 2 per object and modality, Table 3 per object, then the overall rows.
pub(crate) fn disagreements(summary: &Summary) -> Vec<Disagreement> {
    let mut out = Vec::new();
    let mut push = |object: &str, what: String, key: String, paper_rate: f64| {
        let Some(c) = summary.counts.get(&key) else { return };
        let Some((lo, hi)) = c.interval() else { return };
        if paper_rate < lo || paper_rate > hi {
            out.push(Disagreement {
                object: object.into(),
                what,
                simulation: *c,
                paper: paper_rate,
                interval: (lo, hi),
            });
        }
    };
    for object in ordered_objects(
        summary
            .table2
            .per_object
            .keys()
            .chain(summary.table3.per_object.keys()),
    ) {
        if let Some(row) = paper::table2_row(&object) {
            for (m, rate) in [
                (Modality::Laser, row.laser),
                (Modality::Stereo, row.stereo),
                (Modality::Both, row.both),
            ] {
                push(
                    &object,
                    format!("Table 2, {m}"),
                    format!("table2.per_object.{object}.{m}"),
                    rate,
                );
            }
        }
        if let Some(rate) = paper::table3_rate(&object) {
            push(
                &object,
                "Table 3".into(),
                format!("table3.per_object.{object}"),
                rate,
            );
        }
    }
    let (l, s, b) = paper::TABLE2_OVERALL;
    let table2_paper = paper::are_the_papers_objects(summary.table2.per_object.keys());
    for (m, rate) in [(Modality::Laser, l), (Modality::Stereo, s), (Modality::Both, b)] {
        if !table2_paper {
            break;
        }
        push(
            OVERALL,
            format!("Table 2, {m}"),
            format!("table2.overall.{m}"),
            rate,
        );
    }
    if !paper::are_the_papers_objects(summary.table3.per_object.keys()) {
        return out;
    }
    push(
        OVERALL,
        "Table 3".into(),
        "table3.overall".into(),
        paper::TABLE3_OVERALL,
    );
    push(
        OVERALL,
        "Table 3 without too large objects".into(),
        "table3.overall_without_too_large".into(),
        paper::TABLE3_OVERALL_WITHOUT_TOO_LARGE,
    );
    out
}

/// A fraction as a percentage: `82.5 %`, `75 %`.
pub(crate) fn percent(x: f64) -> String {
    let p = x * 100.0;
    if (p - p.round()).abs() < 0.05 {
        format!("{:.0} %", p.round())
    } else {
        format!("{p:.1} %")
    }
}

/// A rate cell: `75 % [30, 95] (3/4)`, or `–` when no trial ran.
pub(crate) fn rate_cell(c: Option<&Count>) -> String {
    match c.and_then(|c| Some((c, c.rate()?, c.interval()?))) {
        Some((c, rate, (lo, hi))) => {
            format!(
                "{} [{:.0}, {:.0}] ({}/{})",
                percent(rate),
                lo * 100.0,
                hi * 100.0,
                c.k,
                c.n
            )
        }
        None => "–".into(),
    }
}

fn paper_cell(rate: Option<f64>) -> String {
    rate.map(percent).unwrap_or_else(|| "–".into())
}

/// Writes the whole `report.md`. `explanations` maps an object name (or [`OVERALL`]) to the text
/// that explains why the simulation differs from the paper there.
pub(crate) fn render_markdown(
    summary: &Summary,
    records: &[TrialRecord],
    meta: &RunMeta,
    explanations: &BTreeMap<String, String>,
) -> String {
    let mut md = String::new();
    let title = if summary.campaign.is_empty() {
        "campaign".to_string()
    } else {
        summary.campaign.clone()
    };
    let _ = writeln!(md, "# graspsim report: {title}\n");
    let _ = writeln!(
        md,
        "{} trials. Paper numbers are from {}. Rates are shown as `rate [low, high] (k/n)` with the \
         Wilson 95 % score interval in percent.\n",
        summary.trials,
        paper::CITATION
    );
    md.push_str(&crate::report::health::warnings_markdown(records));
    table1(&mut md, summary);
    table2(&mut md, summary);
    crate::report::judging::judge_ranges_section(
        &mut md,
        &meta.judge_ranges,
        &ordered_objects(meta.judge_ranges.keys()),
    );
    table3(&mut md, summary);
    planner_comparison(&mut md, summary);
    outcome_breakdown(&mut md, records);
    failure_stages(&mut md, records);
    disagreement_section(&mut md, summary, explanations);
    figures(&mut md);
    crate::report::judging::trial_judgements_section(&mut md, records, PAPER_PLANNER);
    reproduction(&mut md, summary, meta);
    md
}

fn table1(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Table 1: duration of the calculation steps\n");
    let _ = writeln!(
        md,
        "Mean over {} grasp-points trials of planner `{PAPER_PLANNER}` with combined data. The paper \
         timed one cloud on a {}.\n",
        s.table1_trials,
        paper::TABLE1_MACHINE
    );
    let _ = writeln!(
        md,
        "| Calculation step | Paper [s] | Simulation [ms] | Share of overall (simulation) |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for step in paper::TABLE1 {
        let sim = s.table1.get(step.key);
        let share = match (sim, s.table1.overall) {
            (Some(v), Some(o)) if o > 0.0 && step.key != "overall" => percent(v / o),
            _ => "–".into(),
        };
        let sim = sim.map(|v| format!("{v:.2}")).unwrap_or_else(|| "–".into());
        let _ = writeln!(md, "| {} | {:.2} | {sim} | {share} |", step.label, step.seconds);
    }
    let _ = writeln!(md);
}

fn table2(md: &mut String, s: &Summary) {
    let _ = writeln!(
        md,
        "## Table 2: grasp points on the pre-defined (optimal) grasping points\n"
    );
    let _ = writeln!(
        md,
        "Planner `{PAPER_PLANNER}`; a trial counts when its grasp points are within tolerance of the object's optimal grasp.\n"
    );
    let _ = writeln!(
        md,
        "| No. | Object | Laser (sim) | Laser (paper) | Stereo (sim) | Stereo (paper) | Both (sim) | Both (paper) |"
    );
    let _ = writeln!(md, "|---:|---|---:|---:|---:|---:|---:|---:|");
    for object in ordered_objects(s.table2.per_object.keys()) {
        let row = paper::table2_row(&object);
        let no = paper::object_number(&object)
            .map(|n| n.to_string())
            .unwrap_or_default();
        let _ = write!(md, "| {no} | {object} |");
        for m in Modality::ALL {
            let sim = rate_cell(s.counts.get(&format!("table2.per_object.{object}.{m}")));
            let p = row.map(|r| match m {
                Modality::Laser => r.laser,
                Modality::Stereo => r.stereo,
                Modality::Both => r.both,
            });
            let _ = write!(md, " {sim} | {} |", paper_cell(p));
        }
        let _ = writeln!(md);
    }
    let (l, st, b) = paper::TABLE2_OVERALL;
    let comparable = paper::are_the_papers_objects(s.table2.per_object.keys());
    let _ = write!(md, "| | **Overall** |");
    for (m, p) in [(Modality::Laser, l), (Modality::Stereo, st), (Modality::Both, b)] {
        let _ = write!(
            md,
            " {} | {} |",
            rate_cell(s.counts.get(&format!("table2.overall.{m}"))),
            paper_cell(comparable.then_some(p))
        );
    }
    let _ = writeln!(md, "\n");
    not_the_papers_objects_note(md, comparable);
}

/// Under a table whose objects are not the paper's ten: why its Overall row has no paper value.
fn not_the_papers_objects_note(md: &mut String, comparable: bool) {
    if !comparable {
        let _ = writeln!(
            md,
            "The paper's columns hold its values only for its own objects, and its Overall only \
             beside a campaign of exactly its ten objects; this campaign's objects differ.\n"
        );
    }
}

fn table3(md: &mut String, s: &Summary) {
    let _ = writeln!(
        md,
        "## Table 3: successful grasps with the robot (combined laser and stereo data)\n"
    );
    let _ = writeln!(
        md,
        "Planner `{PAPER_PLANNER}`; a trial counts when the object was grasped, lifted and held.\n"
    );
    let _ = writeln!(md, "| No. | Object | Grasp rate (sim) | Grasp rate (paper) |");
    let _ = writeln!(md, "|---:|---|---:|---:|");
    for object in ordered_objects(s.table3.per_object.keys()) {
        let no = paper::object_number(&object)
            .map(|n| n.to_string())
            .unwrap_or_default();
        let sim = rate_cell(s.counts.get(&format!("table3.per_object.{object}")));
        let _ = writeln!(
            md,
            "| {no} | {object} | {sim} | {} |",
            paper_cell(paper::table3_rate(&object))
        );
    }
    let comparable = paper::are_the_papers_objects(s.table3.per_object.keys());
    let _ = writeln!(
        md,
        "| | **Overall** | {} | {} |",
        rate_cell(s.counts.get("table3.overall")),
        paper_cell(comparable.then_some(paper::TABLE3_OVERALL))
    );
    let too_large = if s.table3.too_large_objects.is_empty() {
        "none".to_string()
    } else {
        s.table3.too_large_objects.join(", ")
    };
    let _ = writeln!(
        md,
        "| | **Overall without too large objects** (simulation: {too_large}; paper: {}) | {} | {} |\n",
        paper::TOO_LARGE_OBJECT,
        rate_cell(s.counts.get("table3.overall_without_too_large")),
        paper_cell(comparable.then_some(paper::TABLE3_OVERALL_WITHOUT_TOO_LARGE))
    );
    not_the_papers_objects_note(md, comparable);
}

fn planner_comparison(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "## Planner comparison\n");
    let _ = writeln!(
        md,
        "Every planner sees the same sensor data (the sensing seed does not depend on the planner).\n"
    );
    let _ = writeln!(
        md,
        "| Planner | Table 2 laser | Table 2 stereo | Table 2 both | Table 3 | Table 3 without too large |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for name in s.planners.keys() {
        let c = |suffix: &str| rate_cell(s.counts.get(&format!("planners.{name}.{suffix}")));
        let _ = writeln!(
            md,
            "| `{name}` | {} | {} | {} | {} | {} |",
            c("table2_overall.laser"),
            c("table2_overall.stereo"),
            c("table2_overall.both"),
            c("table3_overall"),
            c("table3_overall_without_too_large")
        );
    }
    let _ = writeln!(md);
}

fn outcome_breakdown(md: &mut String, records: &[TrialRecord]) {
    let _ = writeln!(md, "## Outcomes per object, planner and modality\n");
    let _ = writeln!(
        md,
        "Grasp-points trials end `on_optimal_grasp` (what Table 2 counts), `off_optimal_grasp` or \
         the reason there were no points to judge; robot trials end `success` (lifted and held, \
         what Table 3 counts) or their first failure.\n"
    );
    for kind in TrialKind::ALL {
        let of_kind: Vec<&TrialRecord> = records.iter().filter(|r| r.kind == kind).collect();
        if of_kind.is_empty() {
            continue;
        }
        let label = match kind {
            TrialKind::GraspPoints => "Grasp-points trials",
            TrialKind::Robot => "Robot trials",
        };
        let present: Vec<Outcome> = Outcome::ALL
            .iter()
            .copied()
            .filter(|o| of_kind.iter().any(|r| r.outcome == *o))
            .collect();
        let mut table: BTreeMap<(String, String, Modality), BTreeMap<Outcome, u64>> = BTreeMap::new();
        for r in &of_kind {
            *table
                .entry((r.object.clone(), r.planner.clone(), r.modality))
                .or_default()
                .entry(r.outcome)
                .or_default() += 1;
        }
        let _ = writeln!(md, "### {label}\n");
        let _ = write!(md, "| Object | Planner | Modality | Trials |");
        for o in &present {
            let _ = write!(md, " {o} |");
        }
        let _ = write!(md, "\n|---|---|---|---:|");
        for _ in &present {
            let _ = write!(md, "---:|");
        }
        let _ = writeln!(md);
        let planners: BTreeSet<&String> = of_kind.iter().map(|r| &r.planner).collect();
        for object in ordered_objects(of_kind.iter().map(|r| &r.object)) {
            for planner in &planners {
                for modality in Modality::ALL {
                    let Some(row) = table.get(&(object.clone(), (*planner).clone(), modality)) else {
                        continue;
                    };
                    let total: u64 = row.values().sum();
                    let _ = write!(md, "| {object} | `{planner}` | {modality} | {total} |");
                    for o in &present {
                        let _ = write!(md, " {} |", row.get(o).copied().unwrap_or(0));
                    }
                    let _ = writeln!(md);
                }
            }
        }
        let _ = writeln!(md);
    }
}

/// The stage of a robot trial's failure: the `<stage>:` that starts its `detail` (see
/// [`crate::exec::robot_trial::STAGES`]), or `plan` when the detail names none (the plan was refused or
/// no object was found).
pub(crate) fn failure_stage(detail: &str) -> &'static str {
    let head = detail.split(':').next().unwrap_or("").trim();
    crate::exec::robot_trial::STAGES
        .iter()
        .copied()
        .find(|s| *s == head)
        .unwrap_or("plan")
}

/// Robot trials that did not succeed, per stage (plan, IK, transit, approach, close, lift, hold)
/// and planner: the count per outcome and the first trial of each (stage, outcome) with its detail.
fn failure_stages(md: &mut String, records: &[TrialRecord]) {
    let failed: Vec<&TrialRecord> = records
        .iter()
        .filter(|r| r.kind == TrialKind::Robot && r.outcome != Outcome::Success)
        .collect();
    if failed.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Robot failures per stage
"
    );
    let _ = writeln!(
        md,
        "Each robot trial's `detail` starts with the stage it ended in. Per stage, planner and \
         outcome: the number of trials and the first one's detail.\n"
    );
    let _ = writeln!(
        md,
        "| Stage | Planner | Outcome | Trials | First trial | Its detail |"
    );
    let _ = writeln!(md, "|---|---|---|---:|---:|---|");
    let mut groups: BTreeMap<(usize, String, Outcome), Vec<&TrialRecord>> = BTreeMap::new();
    for r in failed {
        let stage = failure_stage(&r.detail);
        let order = crate::exec::robot_trial::STAGES
            .iter()
            .position(|s| *s == stage)
            .unwrap_or(0);
        groups
            .entry((order, r.planner.clone(), r.outcome))
            .or_default()
            .push(r);
    }
    for ((order, planner, outcome), rs) in &groups {
        let first = rs.iter().min_by_key(|r| r.trial).expect("non-empty group");
        let mut detail: String = first.detail.replace('|', "/").chars().take(200).collect();
        if first.detail.chars().count() > 200 {
            detail.push('…');
        }
        let _ = writeln!(
            md,
            "| {} | `{planner}` | {outcome} | {} | {} | {detail} |",
            crate::exec::robot_trial::STAGES[*order],
            rs.len(),
            first.trial
        );
    }
    let _ = writeln!(md);
}

fn disagreement_section(md: &mut String, s: &Summary, explanations: &BTreeMap<String, String>) {
    let _ = writeln!(md, "## Where the simulation disagrees with the paper\n");
    let list = disagreements(s);
    if list.is_empty() {
        let _ = writeln!(
            md,
            "Nowhere: every paper value lies inside the simulation's 95 % interval.\n"
        );
        return;
    }
    let _ = writeln!(
        md,
        "Rates whose paper value lies outside the simulation's Wilson 95 % interval (the paper's own \
         per-object rates rest on {} trials each), with the note on each object:\n",
        paper::TRIALS_PER_OBJECT
    );
    let mut objects: Vec<String> =
        ordered_objects(list.iter().map(|d| &d.object).filter(|o| o.as_str() != OVERALL));
    if list.iter().any(|d| d.object == OVERALL) {
        objects.push(OVERALL.into());
    }
    for object in objects {
        let why = explanations
            .get(&object)
            .map(String::as_str)
            .unwrap_or("(no explanation recorded yet)");
        let _ = writeln!(md, "- **{object}**: {why}");
        for d in list.iter().filter(|d| d.object == object) {
            let _ = writeln!(
                md,
                "  - {}: simulation {} [{:.0}, {:.0}] ({}/{}), paper {}.",
                d.what,
                percent(d.simulation.k as f64 / d.simulation.n as f64),
                d.interval.0 * 100.0,
                d.interval.1 * 100.0,
                d.simulation.k,
                d.simulation.n,
                percent(d.paper)
            );
        }
    }
    let _ = writeln!(md);
}

fn figures(md: &mut String) {
    let _ = writeln!(md, "## Figures\n");
    for (file, caption) in crate::report::figures::FIGURES {
        let _ = writeln!(md, "![{caption}](figures/{file})\n");
    }
}

fn reproduction(md: &mut String, s: &Summary, meta: &RunMeta) {
    let or_unknown = |v: Option<String>| v.unwrap_or_else(|| "unknown".into());
    let _ = writeln!(md, "## Reproduction\n");
    let _ = writeln!(md, "```text");
    let _ = writeln!(md, "version:  graspsim {}", s.version);
    let _ = writeln!(
        md,
        "campaign: {}",
        or_unknown((!s.campaign.is_empty()).then(|| s.campaign.clone()))
    );
    let _ = writeln!(md, "seed:     {}", or_unknown(s.seed.map(|v| v.to_string())));
    let _ = writeln!(md, "threads:  {}", or_unknown(s.threads.map(|v| v.to_string())));
    let _ = writeln!(
        md,
        "machine:  {}",
        or_unknown((!s.machine.is_empty()).then(|| s.machine.clone()))
    );
    let _ = writeln!(md, "trials:   {}", s.trials);
    let _ = writeln!(
        md,
        "command:  {}",
        or_unknown((!meta.command.is_empty()).then(|| meta.command.clone()))
    );
    let overrides = if meta.overrides.is_empty() {
        "none".to_string()
    } else {
        meta.overrides
            .iter()
            .map(|o| format!("--set '{o}'"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(md, "overrides: {overrides}");
    if let Some(p) = &meta.placement {
        let range = |r: Option<[f64; 2]>, key: &str| {
            r.map_or(format!("{key} as models/world.toml [placement]"), |[lo, hi]| {
                format!("{key} {lo}..{hi} m")
            })
        };
        let _ = writeln!(
            md,
            "placements: [random] yaw {}..{} deg (90 faces the sensors), {}, {}",
            p.yaw_deg[0],
            p.yaw_deg[1],
            range(p.x_m, "x"),
            range(p.y_m, "y")
        );
    }
    let _ = writeln!(md, "```\n");
    let _ = writeln!(
        md,
        "The same seed gives the same `trials.csv` for any thread count, apart from the `*_ms` timing \
         columns. `graspsim report DIR` rebuilds this report from `trials.csv` (and `run.json`)."
    );
}

#[cfg(test)]
mod stage_tests {
    use super::failure_stage;

    #[test]
    fn stages_are_read_from_the_start_of_the_detail() {
        assert_eq!(
            failure_stage("approach: collides_with_scene pad_index / obj_A"),
            "approach"
        );
        assert_eq!(failure_stage("ik: pre-grasp: joint_limits: ..."), "ik");
        assert_eq!(failure_stage("hold: object sank"), "hold");
        assert_eq!(failure_stage("no object near the target"), "plan");
        assert_eq!(failure_stage(""), "plan");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentages_drop_needless_decimals() {
        assert_eq!(percent(0.75), "75 %");
        assert_eq!(percent(0.825), "82.5 %");
        assert_eq!(percent(1.0), "100 %");
        assert_eq!(rate_cell(None), "–");
        assert_eq!(rate_cell(Some(&Count { k: 8, n: 10 })), "80 % [49, 94] (8/10)");
    }

    #[test]
    fn objects_follow_the_paper_order_then_the_alphabet() {
        let names: Vec<String> = ["Zeta", "Koala", "Alpha", "Dextro", "Koala"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            ordered_objects(names.iter()),
            vec!["Dextro", "Koala", "Alpha", "Zeta"]
        );
    }
}
