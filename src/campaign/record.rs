//! One row of `trials.csv`, and reading/writing the file.
//!
//! Columns, in order (`COLUMNS`): the identity (`trial, kind, scene, object, modality, planner,
//! repetition, seed`; a campaign that names `[robot] grippers` has a `gripper` column after
//! `planner`, see [`GRIPPER_COLUMN`]), the result (`outcome, points_ok, centre_error_mm, axis_error_deg,
//! height_offset_mm, face_offset_mm`, the
//! contact points `p1_x … p2_z` in metres in the world frame, `width_m, roll_deg, feasible,
//! reason, lift_height_m, sim_time_s, detail`), the lab's calibration and ICP's correction of it
//! (`CALIBRATION_COLUMNS`: `calibration_error_mm, calibration_error_deg, calibration_component,
//! calibration_shift_mm, icp_status, icp_reason, icp_residual_mm, icp_residual_deg`), then the
//! timings, all named `*_ms`
//! (milliseconds). An empty cell means "does not apply" (no grasp, no robot run, a stage that did
//! not run); no cell is ever NaN. The timing columns are the only ones that may differ between two
//! runs with the same seed.

use crate::campaign::judge::Judgement;
use crate::campaign::spec::{Modality, TrialKind, TrialSpec};
use crate::error::{Error, Result, short_detail};
use crate::exec::Outcome;
use crate::grasp::{Grasp, InfeasibleReason, StageTimings};
use crate::io::write_atomic;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The column names of `trials.csv`, in order.
pub(crate) const COLUMNS: [&str; 47] = [
    "trial",
    "kind",
    "scene",
    "object",
    "modality",
    "planner",
    "repetition",
    "seed",
    "outcome",
    "points_ok",
    "centre_error_mm",
    "axis_error_deg",
    "height_offset_mm",
    "face_offset_mm",
    "p1_x",
    "p1_y",
    "p1_z",
    "p2_x",
    "p2_y",
    "p2_z",
    "width_m",
    "roll_deg",
    "feasible",
    "reason",
    "lift_height_m",
    "sim_time_s",
    "detail",
    "calibration_error_mm",
    "calibration_error_deg",
    "calibration_component",
    "calibration_shift_mm",
    "icp_status",
    "icp_reason",
    "icp_residual_mm",
    "icp_residual_deg",
    "mj_warnings",
    "filter_ms",
    "smooth_ms",
    "mesh_ms",
    "segmentation_ms",
    "grasp_points_ms",
    "grasp_angle_ms",
    "plan_ms",
    "sense_ms",
    "exec_ms",
    "mj_step_ms",
    "trial_ms",
];

/// The columns added with the drawn calibration error: a `trials.csv` written before them (the
/// same header without these) still reads, with these cells empty.
pub(crate) const CALIBRATION_COLUMNS: [&str; 8] = [
    "calibration_error_mm",
    "calibration_error_deg",
    "calibration_component",
    "calibration_shift_mm",
    "icp_status",
    "icp_reason",
    "icp_residual_mm",
    "icp_residual_deg",
];

/// One trial's result: one row of `trials.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// Trial index (the row order of the final file).
    pub trial: usize,
    /// Grasp points or robot trial.
    pub kind: TrialKind,
    /// Scene name ([`TrialSpec::scene_name`]).
    pub scene: String,
    /// Target object.
    pub object: String,
    /// Sensor modality.
    pub modality: Modality,
    /// Planner name.
    pub planner: String,
    /// The hand of a robot trial of a campaign with `[robot] grippers` ([`TrialSpec::gripper`]);
    /// `None` (an empty cell, or no `gripper` column at all): the default hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper: Option<String>,
    /// Repetition, 0-based.
    pub repetition: u32,
    /// Sensing seed ([`TrialSpec::seed`]).
    pub seed: u64,
    /// Robot trials: what happened on the robot (`success`: lifted and held). Grasp-points
    /// trials: `on_optimal_grasp` when `points_ok`, `off_optimal_grasp` when the planner gave
    /// points (feasible or too wide) off the optimal grasp, else `no_object_found`,
    /// `no_feasible_grasp`, `planner_error`, `crashed` or `time_limit` (see
    /// `grasp_points_verdict`).
    pub outcome: Outcome,
    /// The grasp points lie within tolerance of the object's optimal grasp (Table 2). Judged on
    /// the points alone, so a too-wide grasp (Manner) counts when its points are right, as in the
    /// paper. False when there is no grasp.
    pub points_ok: bool,
    /// Centre error against the optimal grasp, millimetres; empty without a grasp.
    pub centre_error_mm: Option<f64>,
    /// Axis error against the optimal grasp, degrees; empty without a grasp.
    pub axis_error_deg: Option<f64>,
    /// Signed height of the grasp midpoint above the optimal grasp's centre (in the judged
    /// frame), millimetres; the judge's height range is free. Empty without a grasp.
    pub height_offset_mm: Option<f64>,
    /// Signed offset of the grasp midpoint along the optimal faces, millimetres (0 for a body of
    /// revolution); the judge's face range is free. Empty without a grasp.
    pub face_offset_mm: Option<f64>,
    /// First contact point x, world, metres.
    pub p1_x: Option<f64>,
    /// First contact point y, world, metres.
    pub p1_y: Option<f64>,
    /// First contact point z, world, metres.
    pub p1_z: Option<f64>,
    /// Second contact point x, world, metres.
    pub p2_x: Option<f64>,
    /// Second contact point y, world, metres.
    pub p2_y: Option<f64>,
    /// Second contact point z, world, metres.
    pub p2_z: Option<f64>,
    /// Needed opening, metres.
    pub width_m: Option<f64>,
    /// Roll about the grasp axis chosen by the sweep, degrees.
    pub roll_deg: Option<f64>,
    /// Whether the hand can execute the grasp; empty without a grasp.
    pub feasible: Option<bool>,
    /// Why the grasp is not feasible, when it is not.
    pub reason: Option<InfeasibleReason>,
    /// Robot trials: how high the object was lifted above its start, metres.
    pub lift_height_m: Option<f64>,
    /// Robot trials: simulated time, seconds.
    pub sim_time_s: Option<f64>,
    /// Short text for failures (one line, at most `crate::error::DETAIL_MAX_CHARS` characters).
    pub detail: String,
    /// Stereo and both: the drawn calibration error's translation, rig frame, mm (|E.t|).
    #[serde(default)]
    pub calibration_error_mm: Option<f64>,
    /// Stereo and both: the drawn calibration error's rotation angle, degrees.
    #[serde(default)]
    pub calibration_error_deg: Option<f64>,
    /// Stereo and both: the mixture component it was drawn from (`good` or `bad`).
    #[serde(default)]
    pub calibration_component: Option<crate::world::CalibrationComponent>,
    /// Stereo and both: how far the calibration error moves the table centre in the stereo
    /// cloud, mm (|A·0|, `A = T·E·T⁻¹`; compare with `icp_residual_mm`).
    #[serde(default)]
    pub calibration_shift_mm: Option<f64>,
    /// Both: whether ICP's correction was applied (`accepted`, `partial`, `rejected`, `failed`).
    #[serde(default)]
    pub icp_status: Option<crate::sensor::acquire::IcpStatus>,
    /// Both: why ICP's correction was not (fully) applied (one line); empty when accepted.
    #[serde(default)]
    pub icp_reason: String,
    /// Both: how far the stereo part still moves the table centre after ICP, mm (|X·A·0|).
    #[serde(default)]
    pub icp_residual_mm: Option<f64>,
    /// Both: the residual rotation angle after ICP, degrees.
    #[serde(default)]
    pub icp_residual_deg: Option<f64>,
    /// How many warnings MuJoCo gave on the trial's thread while it ran (see
    /// [`crate::world::mjlog`]; their text is in `detail`). Empty in files written before the
    /// column existed.
    #[serde(default)]
    pub mj_warnings: Option<u32>,
    /// Planner: geometric filter, ms.
    pub filter_ms: Option<f64>,
    /// Planner: smoothing, ms.
    pub smooth_ms: Option<f64>,
    /// Planner: Delaunay mesh, ms.
    pub mesh_ms: Option<f64>,
    /// Planner: segmentation, ms.
    pub segmentation_ms: Option<f64>,
    /// Planner: grasp point detection, ms.
    pub grasp_points_ms: Option<f64>,
    /// Planner: grasp angle sweep, ms.
    pub grasp_angle_ms: Option<f64>,
    /// Planner overall, ms.
    pub plan_ms: Option<f64>,
    /// Sensing (scan, stereo, registration), ms.
    pub sense_ms: Option<f64>,
    /// Execution on the robot, ms.
    pub exec_ms: Option<f64>,
    /// Time spent inside MuJoCo's step, ms.
    pub mj_step_ms: Option<f64>,
    /// Whole trial, wall clock, ms (set by the runner).
    pub trial_ms: f64,
}

/// The identity of a row: what must match between a row and its trial.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialIdentity {
    /// Trial index.
    pub trial: usize,
    /// Kind.
    pub kind: TrialKind,
    /// Scene name.
    pub scene: String,
    /// Target object.
    pub object: String,
    /// Modality.
    pub modality: Modality,
    /// Planner.
    pub planner: String,
    /// Gripper (`None`: the default hand).
    pub gripper: Option<String>,
    /// Repetition.
    pub repetition: u32,
    /// Sensing seed.
    pub seed: u64,
}

impl TrialIdentity {
    /// The identity of a trial spec.
    pub(crate) fn of_spec(spec: &TrialSpec) -> Self {
        TrialIdentity {
            trial: spec.trial,
            kind: spec.kind,
            scene: spec.scene_name.clone(),
            object: spec.object.clone(),
            modality: spec.modality,
            planner: spec.planner.clone(),
            gripper: spec.gripper.clone(),
            repetition: spec.repetition,
            seed: spec.seed,
        }
    }
}

impl std::fmt::Display for TrialIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let gripper = self
            .gripper
            .as_ref()
            .map(|g| format!(" gripper {g}"))
            .unwrap_or_default();
        write!(
            f,
            "trial {} ({} {} {} {} {}{gripper} rep {} seed {})",
            self.trial,
            self.kind,
            self.scene,
            self.object,
            self.modality,
            self.planner,
            self.repetition,
            self.seed
        )
    }
}

/// The planning outcome of a trial from the planner's grasp for the target: `success` for a
/// feasible or a too-wide grasp (its points can still be judged; a grasp-points trial's verdict
/// then comes from [`grasp_points_verdict`], a robot trial's from the robot),
/// `no_feasible_grasp` for any other infeasible grasp, `no_object_found` when the planner found
/// no object for the target.
pub(crate) fn grasp_points_outcome(grasp: Option<&Grasp>) -> Outcome {
    match grasp {
        None => Outcome::NoObjectFound,
        Some(g) if g.feasible || g.reason == Some(InfeasibleReason::TooWide) => Outcome::Success,
        Some(_) => Outcome::NoFeasibleGrasp,
    }
}

/// A grasp-points trial's outcome from its planning outcome and its judgement, one rule:
/// points on the optimal grasp are `on_optimal_grasp` (what Table 2 counts, whatever the hand
/// could do with them), points off it that the planner offered as a grasp (`success` of
/// [`grasp_points_outcome`]) are `off_optimal_grasp`; every other outcome stays (the reason there
/// is nothing to count). Also reads a `trials.csv` written before these two outcomes existed,
/// whose grasp-points rows said `success` for both.
pub(crate) fn grasp_points_verdict(outcome: Outcome, points_ok: bool) -> Outcome {
    match (outcome, points_ok) {
        (_, true) => Outcome::OnOptimalGrasp,
        (Outcome::Success, false) => Outcome::OffOptimalGrasp,
        (other, false) => other,
    }
}

impl TrialRecord {
    /// A row for `spec` with `outcome` and every result and timing cell empty.
    pub fn new(spec: &TrialSpec, outcome: Outcome) -> Self {
        TrialRecord {
            trial: spec.trial,
            kind: spec.kind,
            scene: spec.scene_name.clone(),
            object: spec.object.clone(),
            modality: spec.modality,
            planner: spec.planner.clone(),
            gripper: spec.gripper.clone(),
            repetition: spec.repetition,
            seed: spec.seed,
            outcome,
            points_ok: false,
            centre_error_mm: None,
            axis_error_deg: None,
            height_offset_mm: None,
            face_offset_mm: None,
            p1_x: None,
            p1_y: None,
            p1_z: None,
            p2_x: None,
            p2_y: None,
            p2_z: None,
            width_m: None,
            roll_deg: None,
            feasible: None,
            reason: None,
            lift_height_m: None,
            sim_time_s: None,
            detail: String::new(),
            calibration_error_mm: None,
            calibration_error_deg: None,
            calibration_component: None,
            calibration_shift_mm: None,
            icp_status: None,
            icp_reason: String::new(),
            icp_residual_mm: None,
            icp_residual_deg: None,
            mj_warnings: None,
            filter_ms: None,
            smooth_ms: None,
            mesh_ms: None,
            segmentation_ms: None,
            grasp_points_ms: None,
            grasp_angle_ms: None,
            plan_ms: None,
            sense_ms: None,
            exec_ms: None,
            mj_step_ms: None,
            trial_ms: 0.0,
        }
    }

    /// A `crashed` row for `spec` whose `detail` is `message` (shortened to one line).
    pub fn crashed(spec: &TrialSpec, message: &str) -> Self {
        let mut record = TrialRecord::new(spec, Outcome::Crashed);
        record.detail = short_detail(message);
        record
    }

    /// Fills the contact points, width, roll, feasibility and reason from `grasp`.
    pub(crate) fn with_grasp(mut self, grasp: &Grasp) -> Self {
        self.p1_x = Some(grasp.p1.x);
        self.p1_y = Some(grasp.p1.y);
        self.p1_z = Some(grasp.p1.z);
        self.p2_x = Some(grasp.p2.x);
        self.p2_y = Some(grasp.p2.y);
        self.p2_z = Some(grasp.p2.z);
        self.width_m = Some(grasp.width_m);
        self.roll_deg = Some(grasp.roll_deg);
        self.feasible = Some(grasp.feasible);
        self.reason = grasp.reason;
        self
    }

    /// Fills `points_ok`, `centre_error_mm` and `axis_error_deg` from a judgement.
    pub(crate) fn with_judgement(mut self, judgement: &Judgement) -> Self {
        self.points_ok = judgement.ok;
        self.centre_error_mm = Some(judgement.centre_error_m * 1e3);
        self.axis_error_deg = Some(judgement.axis_error_rad.to_degrees());
        self.height_offset_mm = Some(judgement.band_offset_m * 1e3);
        self.face_offset_mm = Some(judgement.face_offset_m * 1e3);
        self
    }

    /// Fills the planner's stage timings (`plan_ms` from `overall`).
    pub(crate) fn with_plan_timings(mut self, t: &StageTimings) -> Self {
        self.filter_ms = Some(t.filter);
        self.smooth_ms = Some(t.smooth);
        self.mesh_ms = Some(t.mesh);
        self.segmentation_ms = Some(t.segmentation);
        self.grasp_points_ms = Some(t.grasp_points);
        self.grasp_angle_ms = Some(t.grasp_angle);
        self.plan_ms = Some(t.overall);
        self
    }

    /// Fills the calibration and ICP columns from an acquisition (empty for a laser cloud; the
    /// ICP columns only for `both`).
    pub(crate) fn with_sensing(mut self, acquisition: &crate::sensor::acquire::Acquisition) -> Self {
        if let (Some(c), Some(a)) = (&acquisition.calibration, &acquisition.stereo_frame_error) {
            self.calibration_error_mm = Some(c.translation_norm_mm());
            self.calibration_error_deg = Some(c.rotation_angle_deg());
            self.calibration_component = Some(c.component);
            self.calibration_shift_mm = Some(a.translation.vector.norm() * 1e3);
        }
        if let Some(i) = &acquisition.icp {
            self.icp_status = Some(i.status);
            self.icp_reason = short_detail(&i.reason);
            self.icp_residual_mm = Some(i.residual_mm);
            self.icp_residual_deg = Some(i.residual_deg);
        }
        self
    }

    /// Sets `detail` (shortened to one line of at most [`crate::error::DETAIL_MAX_CHARS`] characters).
    pub(crate) fn with_detail(mut self, detail: &str) -> Self {
        self.detail = short_detail(detail);
        self
    }

    /// This row's identity.
    pub fn identity(&self) -> TrialIdentity {
        TrialIdentity {
            trial: self.trial,
            kind: self.kind,
            scene: self.scene.clone(),
            object: self.object.clone(),
            modality: self.modality,
            planner: self.planner.clone(),
            gripper: self.gripper.clone(),
            repetition: self.repetition,
            seed: self.seed,
        }
    }

    /// Overwrites the identity columns with `spec`'s.
    pub(crate) fn set_identity(&mut self, spec: &TrialSpec) {
        self.trial = spec.trial;
        self.kind = spec.kind;
        self.scene.clone_from(&spec.scene_name);
        self.object.clone_from(&spec.object);
        self.modality = spec.modality;
        self.planner.clone_from(&spec.planner);
        self.gripper.clone_from(&spec.gripper);
        self.repetition = spec.repetition;
        self.seed = spec.seed;
    }

    /// The contact points, when all six coordinates are present.
    pub fn points(&self) -> Option<(crate::math::Point3, crate::math::Point3)> {
        use crate::math::Point3;
        Some((
            Point3::new(self.p1_x?, self.p1_y?, self.p1_z?),
            Point3::new(self.p2_x?, self.p2_y?, self.p2_z?),
        ))
    }

    /// The row with every non-finite number emptied (the timing `trial_ms` set to 0),
    /// `detail` shortened to one line and a grasp-points outcome in today's words
    /// ([`grasp_points_verdict`]): what the runner writes.
    pub(crate) fn sanitized(mut self) -> Self {
        if self.kind == TrialKind::GraspPoints {
            self.outcome = grasp_points_verdict(self.outcome, self.points_ok);
        }
        let finite = |v: &mut Option<f64>| {
            if v.is_some_and(|x| !x.is_finite()) {
                *v = None;
            }
        };
        for v in [
            &mut self.centre_error_mm,
            &mut self.axis_error_deg,
            &mut self.height_offset_mm,
            &mut self.face_offset_mm,
            &mut self.p1_x,
            &mut self.p1_y,
            &mut self.p1_z,
            &mut self.p2_x,
            &mut self.p2_y,
            &mut self.p2_z,
            &mut self.width_m,
            &mut self.roll_deg,
            &mut self.lift_height_m,
            &mut self.sim_time_s,
            &mut self.calibration_error_mm,
            &mut self.calibration_error_deg,
            &mut self.calibration_shift_mm,
            &mut self.icp_residual_mm,
            &mut self.icp_residual_deg,
            &mut self.filter_ms,
            &mut self.smooth_ms,
            &mut self.mesh_ms,
            &mut self.segmentation_ms,
            &mut self.grasp_points_ms,
            &mut self.grasp_angle_ms,
            &mut self.plan_ms,
            &mut self.sense_ms,
            &mut self.exec_ms,
            &mut self.mj_step_ms,
        ] {
            finite(v);
        }
        if !self.trial_ms.is_finite() {
            self.trial_ms = 0.0;
        }
        self.detail = short_detail(&self.detail);
        self.icp_reason = short_detail(&self.icp_reason);
        self
    }
}

/// The judge's offset columns, added with the judge's range (with [`CALIBRATION_COLUMNS`]).
pub(crate) const JUDGE_OFFSET_COLUMNS: [&str; 2] = ["height_offset_mm", "face_offset_mm"];

/// Whether `column` was added after the legacy header (it reads back empty from an old file).
fn is_new_column(column: &str) -> bool {
    CALIBRATION_COLUMNS.contains(&column)
        || JUDGE_OFFSET_COLUMNS.contains(&column)
        || column == MJ_WARNINGS_COLUMN
}

/// The count of MuJoCo warnings per trial, added after [`CALIBRATION_COLUMNS`].
pub(crate) const MJ_WARNINGS_COLUMN: &str = "mj_warnings";

/// The header of a `trials.csv` written before [`MJ_WARNINGS_COLUMN`] existed.
fn columns_before_mj_warnings() -> impl Iterator<Item = &'static str> {
    COLUMNS.into_iter().filter(|c| *c != MJ_WARNINGS_COLUMN)
}

/// The header of a `trials.csv` written before [`CALIBRATION_COLUMNS`] and
/// [`JUDGE_OFFSET_COLUMNS`] existed.
fn legacy_columns() -> impl Iterator<Item = &'static str> {
    COLUMNS.into_iter().filter(|c| !is_new_column(c))
}

/// Whether a column holds a timing (`*_ms`): the only columns that may differ between runs.
pub fn is_timing_column(name: &str) -> bool {
    name.ends_with("_ms")
}

/// `trials.csv` rows read back.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TrialsFile {
    /// The complete rows, in file order.
    pub records: Vec<TrialRecord>,
    /// Bytes of an incomplete last line (a killed run) that were dropped; 0 when none.
    pub dropped_bytes: usize,
    /// Rows left out for an outcome graspsim does not write (line, trial, outcome); only when
    /// parsed for a resume ([`parse_trials_with`] `lenient`), which runs those trials again.
    pub unknown_outcomes: Vec<(usize, usize, String)>,
}

/// Parses the text of a `trials.csv`; an incomplete last line (no final newline, as a kill
/// mid-write leaves it) is dropped, every complete line must be a valid row.
///
/// # Errors
/// [`Error::Invalid`] naming `path` and the header or line when the header is neither
/// [`COLUMNS`] nor the older header without [`CALIBRATION_COLUMNS`] (whose rows read with those
/// cells empty), or a row does not parse.
pub(crate) fn parse_trials(path: &Path, text: &str) -> Result<TrialsFile> {
    parse_trials_with(path, text, false)
}

/// [`parse_trials`]; with `lenient` a row whose only fault is an outcome graspsim does not write
/// is left out and listed in [`TrialsFile::unknown_outcomes`] instead of refused (a resume runs
/// such a trial again).
///
/// # Errors
/// As [`parse_trials`].
pub(crate) fn parse_trials_with(path: &Path, text: &str, lenient: bool) -> Result<TrialsFile> {
    let complete = match text.rfind('\n') {
        Some(i) => &text[..=i],
        None => "",
    };
    let dropped_bytes = text.len() - complete.len();
    if complete.is_empty() {
        return Ok(TrialsFile {
            records: Vec::new(),
            dropped_bytes,
            unknown_outcomes: Vec::new(),
        });
    }
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(complete.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| Error::invalid(path, "header", e.to_string()))?
        .clone();
    // The `gripper` column, where present, stands after `planner`; the rest is one of the
    // known headers.
    let without_gripper: Vec<&str> = header
        .iter()
        .enumerate()
        .filter(|(i, h)| !(*h == GRIPPER_COLUMN && *i == GRIPPER_AT))
        .map(|(_, h)| h)
        .collect();
    if without_gripper.iter().copied().ne(COLUMNS.iter().copied())
        && without_gripper.iter().copied().ne(columns_before_mj_warnings())
        && without_gripper.iter().copied().ne(legacy_columns())
    {
        return Err(Error::invalid(
            path,
            "header",
            format!(
                "the trials.csv columns `{}`, found `{}`",
                COLUMNS.join(","),
                header.iter().collect::<Vec<_>>().join(",")
            ),
        ));
    }
    let mut records = Vec::new();
    let mut unknown_outcomes = Vec::new();
    let outcome_column = header.iter().position(|h| h == "outcome");
    for row in reader.records() {
        let row = row.map_err(|e| {
            let line = e
                .position()
                .map(|p| format!("line {}", p.line()))
                .unwrap_or_else(|| "row".into());
            Error::invalid(path, line, format!("a trials.csv row: {e}"))
        })?;
        let line = row.position().map_or(0, |p| p.line());
        match row.deserialize::<TrialRecord>(Some(&header)) {
            Ok(record) => records.push(in_todays_words(record)),
            Err(e) => {
                // A row that reads once its outcome is a known one has an unknown outcome.
                let known = outcome_column.and_then(|c| {
                    let cells: csv::StringRecord = row
                        .iter()
                        .enumerate()
                        .map(|(i, cell)| if i == c { "crashed" } else { cell })
                        .collect();
                    let r = cells.deserialize::<TrialRecord>(Some(&header)).ok()?;
                    Some((line as usize, r.trial, row.get(c).unwrap_or_default().to_string()))
                });
                match known {
                    Some(unknown) => unknown_outcomes.push(unknown),
                    None => {
                        return Err(Error::invalid(
                            path,
                            format!("line {line}"),
                            format!("a trials.csv row: {e}"),
                        ));
                    }
                }
            }
        }
    }
    if !lenient && let Some((line, _, outcome)) = unknown_outcomes.first() {
        return Err(Error::invalid(
            path,
            format!("line {line}"),
            format!(
                "a trials.csv row: an outcome graspsim writes ({}), found `{outcome}`",
                crate::exec::Outcome::ALL
                    .iter()
                    .map(|o| o.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(TrialsFile {
        records,
        dropped_bytes,
        unknown_outcomes,
    })
}

/// A row of a `trials.csv` written before the grasp-points outcomes `on_optimal_grasp` and
/// `off_optimal_grasp` existed reads in today's words: a grasp-points row with outcome
/// `success` takes its verdict from [`grasp_points_verdict`] (`on_optimal_grasp` when `points_ok`,
/// else `off_optimal_grasp`); every other row reads as written (a current file is unchanged by
/// this, and a row whose outcome was changed by hand stays changed).
pub(crate) fn in_todays_words(mut record: TrialRecord) -> TrialRecord {
    if record.kind == TrialKind::GraspPoints && record.outcome == Outcome::Success {
        record.outcome = grasp_points_verdict(record.outcome, record.points_ok);
    }
    record
}

/// Checks that no trial appears twice in `file` (a row appended twice, two runs into one file).
///
/// # Errors
/// [`Error::Invalid`] naming `path`, the line of the second row and the line of the first.
pub(crate) fn check_unique_trials(path: &Path, file: &TrialsFile) -> Result<()> {
    let mut first = std::collections::HashMap::new();
    for (row, record) in file.records.iter().enumerate() {
        // Row k of the records is line k + 2 (line 1 is the header; cells never hold a newline).
        if let Some(line) = first.insert(record.trial, row + 2) {
            return Err(Error::invalid(
                path,
                format!("line {}", row + 2),
                format!(
                    "one row per trial, found trial {} again (first at line {line}): the file holds \
                     rows of two runs; keep one of them",
                    record.trial
                ),
            ));
        }
    }
    Ok(())
}

/// Reads a `trials.csv` (see [`parse_trials`]).
///
/// # Errors
/// [`Error::Io`] when it cannot be read, else as [`parse_trials`].
pub(crate) fn read_trials(path: &Path) -> Result<TrialsFile> {
    let text = crate::error::read_text(path)?;
    parse_trials(path, &text)
}

/// The column of a robot trial's hand in the `trials.csv` of a campaign that names
/// `[robot] grippers`: right after `planner`, the gripper's name, empty for a grasp-point row
/// (the default hand). A campaign without `grippers` writes no such column, so its file is the
/// one it always was (the paper campaign's `trials.csv` stays byte for byte the baseline's); a
/// file without it reads as every trial with the default hand.
pub const GRIPPER_COLUMN: &str = "gripper";

/// Where [`GRIPPER_COLUMN`] stands: after `planner`.
const GRIPPER_AT: usize = 6;

/// Whether a `trials.csv` of `records` has the [`GRIPPER_COLUMN`]: when any row names a gripper.
pub(crate) fn has_gripper_column(records: &[TrialRecord]) -> bool {
    records.iter().any(|r| r.gripper.is_some())
}

/// The header of a `trials.csv`, with or without the [`GRIPPER_COLUMN`].
fn header(with_gripper: bool) -> Vec<&'static str> {
    let mut h = COLUMNS.to_vec();
    if with_gripper {
        h.insert(GRIPPER_AT, GRIPPER_COLUMN);
    }
    h
}

/// Writes one row of `r` to `writer`: its serde fields (without the gripper) and, with
/// `with_gripper`, the gripper cell after `planner`.
fn write_row<W: std::io::Write>(
    writer: &mut csv::Writer<W>,
    path: &Path,
    r: &TrialRecord,
    with_gripper: bool,
) -> Result<()> {
    let fail = |e: csv::Error| Error::invalid(path, format!("trial {}", r.trial), e.to_string());
    if !with_gripper && r.gripper.is_none() {
        return writer.serialize(r).map_err(fail);
    }
    let mut plain = r.clone();
    plain.gripper = None;
    let mut one = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    one.serialize(&plain).map_err(fail)?;
    let bytes = one.into_inner().map_err(|e| Error::io(path, e.into_error()))?;
    let mut cells = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(bytes.as_slice())
        .records()
        .next()
        .transpose()
        .map_err(fail)?
        .unwrap_or_default();
    if with_gripper {
        let mut with = csv::StringRecord::new();
        for (i, cell) in cells.iter().enumerate() {
            if i == GRIPPER_AT {
                with.push_field(r.gripper.as_deref().unwrap_or(""));
            }
            with.push_field(cell);
        }
        cells = with;
    }
    writer.write_record(&cells).map_err(fail)
}

/// Appends one row of `r` to an open `trials.csv` (see [`write_row`]) and flushes it.
///
/// # Errors
/// [`Error::Invalid`] when the row cannot be serialised, [`Error::Io`] when it cannot be written.
pub(crate) fn append_row<W: std::io::Write>(
    writer: &mut csv::Writer<W>,
    path: &Path,
    r: &TrialRecord,
    with_gripper: bool,
) -> Result<()> {
    write_row(writer, path, r, with_gripper)?;
    writer.flush().map_err(|e| Error::io(path, e))
}

/// The CSV text (header and rows) of `records`, in the given order, with the
/// [`GRIPPER_COLUMN`] when `with_gripper`.
///
/// # Errors
/// [`Error::Invalid`] (naming `path`) if a row cannot be serialised.
pub(crate) fn to_csv_with(path: &Path, records: &[TrialRecord], with_gripper: bool) -> Result<Vec<u8>> {
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    writer
        .write_record(header(with_gripper))
        .map_err(|e| Error::invalid(path, "header", e.to_string()))?;
    for r in records {
        write_row(&mut writer, path, r, with_gripper)?;
    }
    writer.into_inner().map_err(|e| Error::io(path, e.into_error()))
}

/// The CSV text of `records` ([`to_csv_with`]), with the [`GRIPPER_COLUMN`] when a row names a
/// gripper.
///
/// # Errors
/// As [`to_csv_with`].
#[cfg(test)]
pub(crate) fn to_csv(path: &Path, records: &[TrialRecord]) -> Result<Vec<u8>> {
    to_csv_with(path, records, has_gripper_column(records))
}

/// Writes `records` to `path` atomically: into `<path>.<pid>.tmp` in the same folder, flushed and
/// synced, then renamed over `path`. The [`GRIPPER_COLUMN`] is written when a row names a
/// gripper.
///
/// # Errors
/// [`Error::Io`] naming the file when writing or renaming fails.
pub fn write_trials_atomic(path: &Path, records: &[TrialRecord]) -> Result<()> {
    write_trials_atomic_with(path, records, has_gripper_column(records))
}

/// [`write_trials_atomic`] with the [`GRIPPER_COLUMN`] when `with_gripper` (a campaign's runner
/// decides from its trials, before their rows exist).
///
/// # Errors
/// As [`write_trials_atomic`].
pub(crate) fn write_trials_atomic_with(
    path: &Path,
    records: &[TrialRecord],
    with_gripper: bool,
) -> Result<()> {
    let bytes = to_csv_with(path, records, with_gripper)?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::SceneRef;

    fn spec() -> TrialSpec {
        TrialSpec {
            trial: 3,
            kind: TrialKind::Robot,
            scene: SceneRef::File("s.toml".into()),
            scene_name: "paper/s01".into(),
            object: "Dextro".into(),
            modality: Modality::Both,
            planner: "paper".into(),
            repetition: 0,
            seed: 42,
            exec_seed: 7,
            calibration_seed: 11,
            gripper: None,
        }
    }

    #[test]
    fn serde_header_matches_columns() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(TrialRecord::new(&spec(), Outcome::Success)).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
    }

    #[test]
    fn rows_round_trip_with_empty_cells() {
        let mut r = TrialRecord::crashed(&spec(), "boom,\n  with \"quotes\"");
        r.p1_x = Some(0.1 + 0.2);
        r.reason = Some(InfeasibleReason::TooWide);
        r.feasible = Some(false);
        r.trial_ms = 1.5;
        let path = Path::new("t.csv");
        let bytes = to_csv(path, std::slice::from_ref(&r)).unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert_eq!(text.lines().count(), 2, "{text}");
        assert!(text.contains("crashed") && text.contains("too_wide"));
        let back = parse_trials(path, &text).unwrap();
        assert_eq!(back.records, vec![r]);
        assert_eq!(back.dropped_bytes, 0);
    }

    #[test]
    fn files_without_the_calibration_columns_still_read() {
        let path = Path::new("t.csv");
        let mut r = TrialRecord::new(&spec(), Outcome::Success);
        r.calibration_error_mm = Some(1.5);
        r.icp_status = Some(crate::sensor::acquire::IcpStatus::Partial);
        r.icp_reason = "unobservable".into();
        let text = String::from_utf8(to_csv(path, std::slice::from_ref(&r)).unwrap()).unwrap();
        assert!(text.contains("partial"), "{text}");
        assert_eq!(parse_trials(path, &text).unwrap().records, vec![r.clone()]);
        // The same row as the older header wrote it: the new cells drop out and read back empty.
        let mut old = csv::WriterBuilder::new().from_writer(Vec::new());
        let header: Vec<&str> = legacy_columns().collect();
        old.write_record(&header).unwrap();
        let mut new = csv::ReaderBuilder::new().from_reader(text.as_bytes());
        let row = new.records().next().unwrap().unwrap();
        let keep: Vec<&str> = COLUMNS
            .iter()
            .zip(row.iter())
            .filter(|(c, _)| !is_new_column(c))
            .map(|(_, v)| v)
            .collect();
        old.write_record(&keep).unwrap();
        let old_text = String::from_utf8(old.into_inner().unwrap()).unwrap();
        let back = parse_trials(path, &old_text).unwrap().records;
        assert_eq!(back, vec![TrialRecord::new(&spec(), Outcome::Success)]);
    }

    #[test]
    fn the_gripper_column_is_written_only_when_a_row_names_a_gripper() {
        let path = Path::new("t.csv");
        let plain = TrialRecord::new(&spec(), Outcome::Success);
        let text = String::from_utf8(to_csv(path, std::slice::from_ref(&plain)).unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), COLUMNS.join(","));
        let mut wide = spec();
        wide.gripper = Some("wide, test".into());
        wide.trial = 4;
        let mut named = TrialRecord::new(&wide, Outcome::TooWide);
        named.width_m = Some(0.07);
        let both = [plain.clone(), named.clone()];
        let text = String::from_utf8(to_csv(path, &both).unwrap()).unwrap();
        let mut lines = text.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(head[GRIPPER_AT - 1..=GRIPPER_AT], ["planner", GRIPPER_COLUMN]);
        assert_eq!(head.len(), COLUMNS.len() + 1);
        // The default hand's row has an empty cell; the other names its gripper (quoted).
        assert!(lines.next().unwrap().contains(",paper,,0,"), "{text}");
        assert!(
            lines.next().unwrap().contains(",paper,\"wide, test\",0,"),
            "{text}"
        );
        let back = parse_trials(path, &text).unwrap().records;
        assert_eq!(back, both);
        assert_eq!(back[1].identity().gripper.as_deref(), Some("wide, test"));
        assert!(back[1].identity().to_string().contains("gripper wide, test"));
        // A file of plain rows written with the column reads the same as without it.
        let forced =
            String::from_utf8(to_csv_with(path, std::slice::from_ref(&plain), true).unwrap()).unwrap();
        assert_eq!(parse_trials(path, &forced).unwrap().records, vec![plain]);
        // The column anywhere else is not a trials.csv header.
        let moved = text.replacen("planner,gripper,repetition", "planner,repetition,gripper", 1);
        assert!(parse_trials(path, &moved).is_err());
    }

    #[test]
    fn truncated_last_line_is_dropped() {
        let path = Path::new("t.csv");
        let records = [
            TrialRecord::new(&spec(), Outcome::Success),
            TrialRecord::new(&spec(), Outcome::Missed),
        ];
        let text = String::from_utf8(to_csv(path, &records).unwrap()).unwrap();
        let cut = &text[..text.len() - 10];
        let back = parse_trials(path, cut).unwrap();
        assert_eq!(back.records.len(), 1);
        assert!(back.dropped_bytes > 0);
        assert!(parse_trials(path, "tri").unwrap().records.is_empty());
    }

    #[test]
    fn wrong_header_and_bad_rows_are_errors() {
        let path = Path::new("t.csv");
        let err = parse_trials(path, "a,b\n1,2\n").unwrap_err().to_string();
        assert!(err.contains("t.csv") && err.contains("header"), "{err}");
        let mut text =
            String::from_utf8(to_csv(path, &[TrialRecord::new(&spec(), Outcome::Success)]).unwrap()).unwrap();
        text = text.replace("success", "exploded");
        let err = parse_trials(path, &text).unwrap_err().to_string();
        assert!(err.contains("line 2"), "{err}");
    }

    #[test]
    fn sanitizing_removes_non_finite_values_and_long_details() {
        let mut r = TrialRecord::new(&spec(), Outcome::Success);
        r.width_m = Some(f64::NAN);
        r.plan_ms = Some(f64::INFINITY);
        r.trial_ms = f64::NAN;
        r.detail = "x".repeat(500);
        let r = r.sanitized();
        assert_eq!((r.width_m, r.plan_ms, r.trial_ms), (None, None, 0.0));
        assert_eq!(r.detail.chars().count(), crate::error::DETAIL_MAX_CHARS);
    }

    #[test]
    fn grasp_points_verdicts_follow_the_judge_and_old_files_read_in_todays_words() {
        assert_eq!(
            grasp_points_verdict(Outcome::Success, true),
            Outcome::OnOptimalGrasp
        );
        assert_eq!(
            grasp_points_verdict(Outcome::Success, false),
            Outcome::OffOptimalGrasp
        );
        assert_eq!(
            grasp_points_verdict(Outcome::NoFeasibleGrasp, true),
            Outcome::OnOptimalGrasp
        );
        assert_eq!(
            grasp_points_verdict(Outcome::NoFeasibleGrasp, false),
            Outcome::NoFeasibleGrasp
        );
        assert_eq!(
            grasp_points_verdict(Outcome::NoObjectFound, false),
            Outcome::NoObjectFound
        );
        let path = Path::new("old.csv");
        let mut points = spec();
        points.kind = TrialKind::GraspPoints;
        let mut on = TrialRecord::new(&points, Outcome::Success);
        on.points_ok = true;
        let off = TrialRecord::new(&points, Outcome::Success);
        let robot = TrialRecord::new(&spec(), Outcome::Success);
        let text = String::from_utf8(to_csv(path, &[on, off, robot]).unwrap()).unwrap();
        let back: Vec<Outcome> = parse_trials(path, &text)
            .unwrap()
            .records
            .iter()
            .map(|r| r.outcome)
            .collect();
        assert_eq!(
            back,
            [
                Outcome::OnOptimalGrasp,
                Outcome::OffOptimalGrasp,
                Outcome::Success
            ]
        );
    }

    #[test]
    fn grasp_points_outcomes_follow_the_rule() {
        use crate::math::{Iso3, Point3, Vector3};
        let mut g = Grasp {
            p1: Point3::origin(),
            p2: Point3::new(0.05, 0.0, 0.0),
            axis: Vector3::x(),
            tcp: Iso3::identity(),
            roll_deg: 0.0,
            width_m: 0.05,
            approach_opening_m: 0.08,
            approach: -Vector3::z(),
            free_range_deg: None,
            centre_shift_m: 0.0,
            feasible: true,
            reason: None,
        };
        assert_eq!(grasp_points_outcome(Some(&g)), Outcome::Success);
        g.feasible = false;
        g.reason = Some(InfeasibleReason::TooWide);
        assert_eq!(grasp_points_outcome(Some(&g)), Outcome::Success);
        g.reason = Some(InfeasibleReason::NoCollisionFreePose);
        assert_eq!(grasp_points_outcome(Some(&g)), Outcome::NoFeasibleGrasp);
        assert_eq!(grasp_points_outcome(None), Outcome::NoObjectFound);
        let r = TrialRecord::new(&spec(), Outcome::Success).with_grasp(&g);
        assert_eq!(r.points().unwrap().1, Point3::new(0.05, 0.0, 0.0));
        assert_eq!(r.feasible, Some(false));
    }
}
