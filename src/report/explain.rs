//! `graspsim explain DIR TRIAL`: why one trial of a results folder came out as it did. The trial
//! is re-created from the folder's `run.json` (the campaign file named by its command, its seed
//! and its `--set` overrides; same seeds, so the same sensing and plan), its record compared with
//! the row of `trials.csv`, and what decided it written as text ([`Explanation::text`]), as JSON
//! ([`Explanation::json`]) and drawn as one PNG (top and side view, `explain_figure`).

use crate::campaign::explain::{TrialExplanation, fixed_axis};
use crate::campaign::record::{TrialRecord, is_timing_column, read_trials};
use crate::campaign::trial_runner::TrialRunner;
use crate::campaign::{CampaignSpec, expand_checked, trials_path};
use crate::cloud::point_cloud::PointSource;
use crate::error::{Error, Result};
use crate::math::Point3;
use crate::report::{RUN_FILE, campaign_hash, read_run_meta};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The folder of a results directory that explanations are drawn into by default.
pub const EXPLAIN_DIR: &str = "explain";

/// The default picture of `trial`'s explanation: `DIR/explain/trial_<TRIAL>.png`.
pub fn default_figure_path(dir: &Path, trial: usize) -> PathBuf {
    dir.join(EXPLAIN_DIR).join(format!("trial_{trial}.png"))
}

/// How to re-create a trial.
#[derive(Debug, Clone, Default)]
pub struct ExplainOptions {
    /// The models directory (the campaign's).
    pub models_dir: PathBuf,
    /// The campaign file; default: the one `run.json`'s command names (`--campaign`, else
    /// `scenes/paper.toml`), relative to the current directory.
    pub campaign: Option<PathBuf>,
    /// Dotted planner settings set on top of the trial's built-in planner's (`--planner-setting`:
    /// what the trial would give with another setting; the re-created record then differs).
    pub planner_settings: Vec<(String, toml::Value)>,
}

/// One trial explained.
#[derive(Debug, Clone)]
pub struct Explanation {
    /// For people (what `graspsim explain` prints).
    pub text: String,
    /// For scripts (what `--json` prints).
    pub json: Value,
    /// Whether the re-created record equals the row of `trials.csv` (timing columns aside).
    pub matches: bool,
    /// The fields that differ (`field: trials.csv X, now Y`), and a changed campaign file.
    pub differences: Vec<String>,
}

/// The campaign file a run's command names (`--campaign FILE` or `--campaign=FILE` after the
/// `campaign` subcommand), else the default `scenes/paper.toml`.
pub fn campaign_of_command(command: &str) -> PathBuf {
    let words: Vec<&str> = command.split_whitespace().collect();
    for (i, w) in words.iter().enumerate() {
        if let Some(v) = w.strip_prefix("--campaign=") {
            return PathBuf::from(v);
        }
        if *w == "--campaign"
            && let Some(v) = words.get(i + 1)
        {
            return PathBuf::from(v);
        }
    }
    PathBuf::from("scenes/paper.toml")
}

/// The fields of `now` that differ from `row` (timing columns aside), as `field: trials.csv X,
/// now Y`.
pub(crate) fn record_differences(row: &TrialRecord, now: &TrialRecord) -> Vec<String> {
    let (Ok(Value::Object(a)), Ok(Value::Object(b))) = (serde_json::to_value(row), serde_json::to_value(now))
    else {
        return vec!["the records do not serialise".into()];
    };
    a.iter()
        .filter(|(k, _)| !is_timing_column(k))
        .filter_map(|(k, v)| {
            let w = b.get(k).unwrap_or(&Value::Null);
            (v != w).then(|| format!("{k}: trials.csv {v}, now {w}"))
        })
        .collect()
}

/// Re-creates trial `trial` of the results folder `dir` and explains it; draws the picture at
/// `figure` (its folder created).
///
/// # Errors
/// [`Error::Invalid`] naming `run.json` or `trials.csv` when the run cannot be re-created (no such
/// trial, no row for it), the campaign file's and the models' errors, the trial's harness error,
/// [`Error::Io`] when the picture cannot be written.
pub fn explain_trial(dir: &Path, trial: usize, opts: &ExplainOptions, figure: &Path) -> Result<Explanation> {
    let meta = read_run_meta(dir)?;
    let run_path = dir.join(RUN_FILE);
    let campaign = opts
        .campaign
        .clone()
        .unwrap_or_else(|| campaign_of_command(&meta.command));
    let overrides = crate::overrides::Overrides::parse(&meta.overrides)?;
    let mut differences = Vec::new();
    let text = std::fs::read(&campaign).map_err(|e| Error::io(&campaign, e))?;
    if let Some(hash) = &meta.campaign_hash
        && *hash != campaign_hash(&text, &meta.overrides)
    {
        differences.push(format!(
            "campaign file: {} is not the file this run was made from (its hash with the overrides differs \
             from run.json's campaign_hash): the trial re-created below may be another one",
            campaign.display()
        ));
    }
    let models = crate::world::Models::load_with(&opts.models_dir, &overrides)?;
    let mut spec = CampaignSpec::load_with(&campaign, &overrides)?;
    if let Some(seed) = meta.seed {
        spec.seed = seed;
    }
    let trials = expand_checked(&spec, &campaign, &models)?;
    let Some(t) = trials.get(trial) else {
        return Err(Error::invalid(
            &run_path,
            "trial",
            format!(
                "a trial of this campaign: 0..{} ({} expands to {} trials), found {trial}",
                trials.len().saturating_sub(1),
                campaign.display(),
                trials.len()
            ),
        ));
    };
    let csv = trials_path(dir);
    let rows = read_trials(&csv)?;
    let Some(row) = rows.records.iter().find(|r| r.trial == trial) else {
        return Err(Error::invalid(
            &csv,
            "trial",
            format!(
                "a row for trial {trial} (the file has {} rows)",
                rows.records.len()
            ),
        ));
    };
    if row.identity() != TrialRecord::new(t, row.outcome).identity() {
        differences.push(format!(
            "identity: trials.csv's row {trial} is {}, the campaign's trial {trial} is {}",
            row.identity(),
            TrialRecord::new(t, row.outcome).identity()
        ));
    }
    let runner = TrialRunner::new(&models, std::slice::from_ref(t))
        .with_judge(spec.judge.clone())
        .with_planner_variants(spec.planner_variants())
        .with_external_planners(spec.external_planners(&campaign))
        .map_err(|e| Error::invalid(&campaign, "planners", e.to_string()))?
        .with_extra_settings(opts.planner_settings.clone());
    let ex = runner.explain(t)?;
    differences.extend(record_differences(row, &ex.record));
    let matches = differences.is_empty();
    crate::report::explain_figure::draw_explanation(&ex, figure)?;
    let text = render_text(
        dir,
        &meta.campaign,
        &ex,
        &differences,
        figure,
        &opts.planner_settings,
    );
    let json = render_json(&ex, &differences, figure);
    Ok(Explanation {
        text,
        json,
        matches,
        differences,
    })
}

fn mm(p: &Point3) -> String {
    format!("({:.1}, {:.1}, {:.1}) mm", p.x * 1e3, p.y * 1e3, p.z * 1e3)
}

fn counts(points: &[(Point3, PointSource)]) -> (usize, usize, usize) {
    let mut c = (0, 0, 0);
    for (_, s) in points {
        match s {
            PointSource::Laser => c.0 += 1,
            PointSource::Stereo => c.1 += 1,
            PointSource::Unknown => c.2 += 1,
        }
    }
    c
}

/// The text of an explanation.
fn render_text(
    dir: &Path,
    campaign: &str,
    ex: &TrialExplanation,
    differences: &[String],
    figure: &Path,
    extra: &[(String, toml::Value)],
) -> String {
    let mut o = String::new();
    let t = &ex.spec;
    let r = &ex.record;
    let _ = writeln!(
        o,
        "trial {} of {} (campaign {campaign}): {} trial, scene {}, object {}, modality {}, planner {}, repetition {}",
        t.trial,
        dir.display(),
        t.kind,
        t.scene_name,
        t.object,
        t.modality,
        t.planner,
        t.repetition
    );
    if !extra.is_empty() {
        let keys: Vec<String> = extra.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let _ = writeln!(o, "re-created with planner settings {} on top", keys.join(", "));
    }
    if differences.is_empty() {
        let _ = writeln!(
            o,
            "re-created: the same record as trials.csv (timing columns aside)"
        );
    } else {
        let _ = writeln!(
            o,
            "!!! WARNING: THE RE-CREATED TRIAL DIFFERS FROM ITS ROW IN trials.csv ({} fields); what follows \
             explains the trial as it comes out now:",
            differences.len()
        );
        for d in differences {
            let _ = writeln!(o, "!!!   {d}");
        }
    }
    let _ = writeln!(
        o,
        "outcome: {}{}; points on the optimal grasp (Table 2): {}",
        r.outcome,
        if r.detail.is_empty() {
            String::new()
        } else {
            format!(" ({})", r.detail)
        },
        if r.points_ok { "yes" } else { "no" }
    );
    let g = &ex.optimal;
    let axis = match fixed_axis(g) {
        Some(a) => format!("axis ({:.3}, {:.3}, {:.3})", a.x, a.y, a.z),
        None => "any horizontal line through the body's axis (a body of revolution)".into(),
    };
    let _ = writeln!(
        o,
        "optimal grasp: centre {}, {axis}; judge range: height offset free in [{:.1}, {:.1}] mm, face offset free \
         within ±{:.1} mm, beyond them centre tolerance {:.1} mm; axis tolerance {:.1}°",
        mm(&g.centre),
        g.band_m[0] * 1e3,
        g.band_m[1] * 1e3,
        g.face_half_m * 1e3,
        g.centre_tol_m * 1e3,
        g.axis_tol_rad.to_degrees()
    );
    let (cl, cs, cu) = counts(&ex.cloud_points);
    let _ = writeln!(
        o,
        "cloud: {} points drawn (laser {cl}, stereo {cs}, unknown {cu})",
        ex.cloud_points.len()
    );
    let plan = match &ex.plan {
        Ok(p) => p,
        Err(message) => {
            let _ = writeln!(o, "plan: none, the planner failed: {message}");
            let _ = writeln!(o, "picture: {}", figure.display());
            return o;
        }
    };
    let Some(k) = ex.object else {
        let _ = writeln!(
            o,
            "plan: {} objects segmented, none matched to {} (no object found)",
            plan.objects.len(),
            t.object
        );
        let _ = writeln!(o, "picture: {}", figure.display());
        return o;
    };
    let object = &plan.objects[k];
    let (ol, os, ou) = counts(&ex.object_points);
    let _ = writeln!(
        o,
        "object: plan object #{k} of {}, {} points (laser {ol}, stereo {os}, unknown {ou})",
        plan.objects.len(),
        ex.object_points.len()
    );
    if let Some(tr) = &ex.trace {
        let _ = writeln!(o, "stage 3, edge rule {}:", tr.settings_rule.describe());
        let _ = writeln!(
            o,
            "  box centre c {}, half extents ({:.1}, {:.1}, {:.1}) mm; cutting normal ({:.3}, {:.3}, {:.3}){}",
            mm(&tr.centre),
            tr.bbox.half_extents.x * 1e3,
            tr.bbox.half_extents.y * 1e3,
            tr.bbox.half_extents.z * 1e3,
            tr.cut_normal.x,
            tr.cut_normal.y,
            tr.cut_normal.z,
            if tr.top_plane.is_some() {
                " (the top plane's)"
            } else {
                " (up: no top plane)"
            }
        );
        match &tr.slab {
            None => {
                let _ = writeln!(o, "  no slab held enough points for a hull");
            }
            Some(s) => {
                let _ = writeln!(
                    o,
                    "  slab at shift {:.0} mm, centre c' {}: {} points, hull of {} vertices",
                    s.shift_m * 1e3,
                    mm(&s.shifted_centre),
                    s.slab.len(),
                    s.hull.len()
                );
                let _ = writeln!(
                    o,
                    "  edges, nearest first by the rule's distance (line = Equ. 2's altitude, segment = to the edge):"
                );
                for (i, e) in s.edges.iter().take(6).enumerate() {
                    let mark = if Some(e.edge) == s.picked {
                        "picked"
                    } else if i == 0 {
                        "nearest"
                    } else {
                        "runner-up"
                    };
                    let _ = writeln!(
                        o,
                        "    edge {:>3}: length {:6.1} mm, line {:6.1} mm, segment {:6.1} mm, {}, {}, direction {:+6.1}° - {mark}",
                        e.edge,
                        (e.b - e.a).norm() * 1e3,
                        e.line_distance_m * 1e3,
                        e.segment_distance_m * 1e3,
                        if e.inner { "inner" } else { "outer" },
                        if e.supported { "supported" } else { "unsupported" },
                        (e.b.y - e.a.y).atan2(e.b.x - e.a.x).to_degrees()
                    );
                }
                if s.edges.len() > 6 {
                    let _ = writeln!(o, "    ... and {} more edges", s.edges.len() - 6);
                }
                let fits: Vec<String> = s
                    .rolls
                    .iter()
                    .filter(|r| r.1)
                    .map(|r| format!("{:+.0}", r.0))
                    .collect();
                let _ = writeln!(
                    o,
                    "  gripper check at the reported pair: fits at {} of {} rolls{}",
                    fits.len(),
                    s.rolls.len(),
                    if fits.is_empty() {
                        String::new()
                    } else {
                        format!(" ({}°)", fits.join(", "))
                    }
                );
            }
        }
    }
    let gr = &object.grasp;
    let _ = writeln!(
        o,
        "grasp: p1 {}, p2 {}, width {:.1} mm, centre shift {:.0} mm, {}",
        mm(&gr.p1),
        mm(&gr.p2),
        gr.width_m * 1e3,
        gr.centre_shift_m * 1e3,
        match gr.reason {
            None => format!("feasible, roll {:+.1}°", gr.roll_deg),
            Some(reason) => format!("infeasible: {}", reason.as_str()),
        }
    );
    if let Some(j) = &ex.judgement {
        let _ = writeln!(
            o,
            "judge: centre error {:.1} mm (tolerance {:.1}), height offset {:+.1} mm (free {:.1}..{:.1}), face offset \
             {:+.1} mm (free ±{:.1}), axis error {:.1}° (tolerance {:.1}) -> {}",
            j.centre_error_m * 1e3,
            g.centre_tol_m * 1e3,
            j.band_offset_m * 1e3,
            g.band_m[0] * 1e3,
            g.band_m[1] * 1e3,
            j.face_offset_m * 1e3,
            g.face_half_m * 1e3,
            j.axis_error_rad.to_degrees(),
            g.axis_tol_rad.to_degrees(),
            if j.ok {
                "on the optimal grasp"
            } else if j.axis_error_rad > g.axis_tol_rad && j.centre_error_m > g.centre_tol_m {
                "off: centre and axis"
            } else if j.axis_error_rad > g.axis_tol_rad {
                "off: axis"
            } else {
                "off: centre"
            }
        );
    }
    let _ = writeln!(o, "picture: {}", figure.display());
    o
}

fn p3(p: &Point3) -> Value {
    json!([p.x, p.y, p.z])
}

/// The JSON of an explanation.
fn render_json(ex: &TrialExplanation, differences: &[String], figure: &Path) -> Value {
    let g = &ex.optimal;
    let (cl, cs, cu) = counts(&ex.cloud_points);
    let (ol, os, ou) = counts(&ex.object_points);
    let plan = ex.plan.as_ref().ok();
    let object = ex.object.and_then(|k| plan.map(|p| &p.objects[k]));
    json!({
        "trial": ex.spec.trial,
        "record": serde_json::to_value(&ex.record).unwrap_or(Value::Null),
        "matches_trials_csv": differences.is_empty(),
        "differences": differences,
        "optimal_grasp": {
            "centre_m": p3(&g.centre),
            "axis": fixed_axis(g).map(|a| json!([a.x, a.y, a.z])),
            "height_range_m": g.band_m,
            "face_half_range_m": g.face_half_m,
            "centre_tol_m": g.centre_tol_m,
            "axis_tol_deg": g.axis_tol_rad.to_degrees(),
        },
        "cloud_points": {"laser": cl, "stereo": cs, "unknown": cu},
        "planner_error": ex.plan.as_ref().err(),
        "plan_objects": plan.map(|p| p.objects.len()),
        "object": ex.object,
        "object_points": {"laser": ol, "stereo": os, "unknown": ou},
        "grasp": object.map(|o| serde_json::to_value(&o.grasp).unwrap_or(Value::Null)),
        "stage3": ex.trace.as_ref().map(|t| serde_json::to_value(t).unwrap_or(Value::Null)),
        "judgement": ex.judgement.map(|j| json!({
            "centre_error_m": j.centre_error_m,
            "height_offset_m": j.band_offset_m,
            "face_offset_m": j.face_offset_m,
            "axis_error_deg": j.axis_error_rad.to_degrees(),
            "ok": j.ok,
        })),
        "figure": figure.display().to_string(),
    })
}

/// At most this many failed Table 2 trials are linked one by one in report.md (the paper
/// campaign has 120 grasp-points trials of planner `paper`: all of them fit).
const MAX_LINKED: usize = 150;

/// The section of report.md that links the explanation of every failed Table 2 trial (planner
/// `paper`): the command that re-creates and draws it (`graspsim explain DIR TRIAL`, DIR this
/// results folder), one per trial, at most [`MAX_LINKED`] (a count beyond).
pub(crate) fn links_markdown(records: &[TrialRecord]) -> String {
    use crate::campaign::TrialKind;
    let failed: Vec<&TrialRecord> = records
        .iter()
        .filter(|r| r.kind == TrialKind::GraspPoints && r.planner == "paper" && !r.points_ok)
        .collect();
    let mut md = String::new();
    if failed.is_empty() {
        return md;
    }
    let _ = writeln!(md, "## Why a Table 2 trial failed: `graspsim explain`\n");
    let _ = writeln!(
        md,
        "{} grasp-points trials of planner `paper` are off the optimal grasp. `graspsim explain DIR TRIAL` \
         (DIR this results folder) re-creates one (same seeds: the same cloud and plan), checks it against \
         its row of trials.csv, prints the optimal grasp, the cloud by sensor, the cutting slab, hull and \
         edges with their distances, p1/p2, the gripper check's rolls and the judge's verdict, and draws \
         them into `DIR/explain/trial_TRIAL.png`.\n",
        failed.len()
    );
    if failed.len() > MAX_LINKED {
        let _ = writeln!(
            md,
            "(More than {MAX_LINKED}: not listed one by one; the `trial` column of trials.csv names them.)\n"
        );
        return md;
    }
    let _ = writeln!(
        md,
        "| Trial | Scene | Object | Modality | Outcome | Centre error [mm] | Axis error [°] | Command |"
    );
    let _ = writeln!(md, "|---:|---|---|---|---|---:|---:|---|");
    let f = |v: Option<f64>| v.map(|x| format!("{x:.1}")).unwrap_or_else(|| "–".into());
    for r in failed {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | `graspsim explain DIR {}` |",
            r.trial,
            r.scene,
            r.object,
            r.modality,
            r.outcome,
            f(r.centre_error_mm),
            f(r.axis_error_deg),
            r.trial
        );
    }
    let _ = writeln!(md);
    md
}
