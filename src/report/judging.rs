//! The judge in the report: each object's optimal-grasp range (written in its object file, the
//! same rule for every object) and, trial by trial, how far each grasp-points trial's midpoint
//! was from the optimal grasp (the columns `centre_error_mm`, `height_offset_mm`,
//! `face_offset_mm`, `axis_error_deg` of `trials.csv`).

use crate::campaign::TrialKind;
use crate::campaign::judge::JudgeRange;
use crate::campaign::record::TrialRecord;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Appends the per-object judge ranges (nothing when `ranges` is empty, e.g. an old run.json).
pub(crate) fn judge_ranges_section(
    md: &mut String,
    ranges: &BTreeMap<String, JudgeRange>,
    objects: &[String],
) {
    if ranges.is_empty() {
        return;
    }
    let _ = writeln!(md, "## The judge's range per object\n");
    let _ = writeln!(
        md,
        "A grasp counts in Table 2 when its axis is within the axis tolerance of the optimal axis and its \
         midpoint lies in the object's range (heights above the table, and along the faces on either \
         side of the centre), or beyond it by at most the centre tolerance. One rule for every object, \
         from its geometry: the central half of its height about the optimal height and the central \
         half of its faces (`ObjectSpec::judge_range_rule`), written in `models/objects/`. Each \
         modality's grasp points are judged against the object as that modality's cloud places it \
         (the stereo cloud carries the lab's calibration error).\n"
    );
    let _ = writeln!(
        md,
        "| Object | Optimal height [mm] | Height range [mm] | Along the faces [mm] | Centre tolerance [mm] | Axis tolerance [°] |"
    );
    let _ = writeln!(md, "|---|---:|---:|---:|---:|---:|");
    for name in objects {
        if let Some(r) = ranges.get(crate::world::scene::object_kind(name)) {
            let _ = writeln!(
                md,
                "| {name} | {:.1} | {:.1} – {:.1} | ± {:.1} | {:.0} | {:.0} |",
                r.height_mm,
                r.height_range_mm[0],
                r.height_range_mm[1],
                r.face_half_range_mm,
                r.centre_tol_mm,
                r.axis_tol_deg
            );
        }
    }
    let _ = writeln!(md);
}

fn cell(v: Option<f64>, digits: usize) -> String {
    v.map(|x| format!("{x:.digits$}")).unwrap_or_else(|| "–".into())
}

/// `mm / ° (component)` of the trial's stereo calibration error, `–` when it has none.
fn calibration_cell(r: &TrialRecord) -> String {
    match (r.calibration_error_mm, r.calibration_error_deg) {
        (Some(mm), Some(deg)) => {
            let component = r
                .calibration_component
                .map(|c| match c {
                    crate::world::CalibrationComponent::Good => " (good)",
                    crate::world::CalibrationComponent::Bad => " (bad)",
                })
                .unwrap_or("");
            format!("{mm:.1} mm / {deg:.2}°{component}")
        }
        _ => "–".into(),
    }
}

/// `status: mm / °` of what ICP left of the calibration error (`both` trials), `–` otherwise.
fn icp_cell(r: &TrialRecord) -> String {
    match (r.icp_status, r.icp_residual_mm, r.icp_residual_deg) {
        (Some(status), Some(mm), Some(deg)) => format!("{}: {mm:.1} mm / {deg:.2}°", status.as_str()),
        (Some(status), _, _) => status.as_str().to_string(),
        _ => "–".into(),
    }
}

/// Appends the trial-by-trial list of `planner`'s grasp-points trials: the judge's distances
/// (centre error, midpoint height and face offset from the optimal centre, axis error).
pub(crate) fn trial_judgements_section(md: &mut String, records: &[TrialRecord], planner: &str) {
    let rows: Vec<&TrialRecord> = records
        .iter()
        .filter(|r| r.kind == TrialKind::GraspPoints && r.planner == planner)
        .collect();
    if rows.is_empty() {
        return;
    }
    let _ = writeln!(md, "## Table 2 trial by trial (planner `{planner}`)\n");
    let _ = writeln!(
        md,
        "Centre error: what is left of the midpoint's offset outside the free range; height and face: \
         the midpoint's signed offset from the optimal centre (up; along the faces). Calibration: the \
         scene's drawn stereo calibration error (translation mm / rotation °, its component), and for \
         `both` what ICP left of it. Only this planner's trials are listed: the trial numbers it \
         skips are other planners' trials of the same scenes (the trials.csv rows of those numbers).\n"
    );
    let _ = writeln!(
        md,
        "| Trial | Planner | Scene | Object | Modality | Outcome | Centre error [mm] | Height offset [mm] | Face offset [mm] | Axis error [°] | Calibration error | ICP left |"
    );
    let _ = writeln!(md, "|---:|---|---|---|---|---|---:|---:|---:|---:|---|---|");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | `{}` | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.trial,
            r.planner,
            r.scene,
            r.object,
            r.modality,
            r.outcome,
            cell(r.centre_error_mm, 1),
            cell(r.height_offset_mm, 1),
            cell(r.face_offset_mm, 1),
            cell(r.axis_error_deg, 1),
            calibration_cell(r),
            icp_cell(r)
        );
    }
    let _ = writeln!(md);
}
