//! `summary.json`: the campaign's rates and timings, built from the trial rows alone.
//!
//! Definitions (what each key means, exactly):
//! * `table1.<step>`: mean milliseconds of the step over the grasp-points trials of planner
//!   `paper` with modality `both` that recorded it (`overall` is `plan_ms`); `table1_trials` is the
//!   number of trials behind `overall`. Null when no trial recorded the step.
//! * `table2.per_object.<Name>.<modality>`: fraction of grasp-points trials of planner `paper`
//!   with `points_ok`; `table2.overall.<modality>` pools all objects (k and n summed). Crashed
//!   trials count as failures. Null when no trial ran.
//! * `table3.per_object.<Name>`: fraction of robot trials of planner `paper` with modality `both`
//!   whose outcome is `success`; `table3.overall` pools all objects.
//! * `table3.overall_without_too_large`: as `table3.overall`, but without the objects listed in
//!   `table3.too_large_objects`: those whose robot trials (planner `paper`, modality `both`) are
//!   *all* `too_wide` (at least one trial). The paper's equivalent is "without Manner".
//! * `planners.<name>`: the same overall rates for every planner (the comparison).
//! * `outcomes.<kind>.<planner>.<outcome>`: trial counts.
//! * `counts.<key>`: `{k, n}` behind every rate above (key = the rate's dotted path), so that
//!   `graspsim check` can compute tolerances.
//! * `grippers.<gripper>.*` and `gripper_pairs` (only for a campaign with `[robot] grippers`):
//!   the per-gripper rates and the paired tests between grippers ([`crate::report::grippers`]).
//!   With grippers every key above is of the grasp-point trials and the robot trials of the
//!   campaign's first gripper.
//!
//! `<Name>` is the library object: the copies of one object in a scene (`Dextro`, `Dextro#2`,
//! see [`crate::world::scene`]) are pooled in its per-object rates.

use crate::campaign::record::TrialRecord;
use crate::campaign::spec::{Modality, TrialKind};
use crate::error::{Error, Result};
use crate::exec::Outcome;
use crate::world::scene::object_kind;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The planner whose rates fill Tables 2 and 3.
pub(crate) const PAPER_PLANNER: &str = "paper";

/// The standard normal quantile for a two-sided 95 % interval (Φ⁻¹(0.975)).
pub(crate) const Z95: f64 = 1.959_963_984_540_054;

/// Wilson score interval for k successes in n trials at normal quantile `z`: (low, high), both
/// in [0, 1]; `None` when n = 0 or k > n.
pub(crate) fn wilson_z(k: u64, n: u64, z: f64) -> Option<(f64, f64)> {
    if n == 0 || k > n {
        return None;
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// Wilson score 95 % interval for k successes in n trials (see `wilson_z`).
pub fn wilson(k: u64, n: u64) -> Option<(f64, f64)> {
    wilson_z(k, n, Z95)
}

/// Successes k out of n trials behind one rate.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Count {
    /// Successes.
    pub k: u64,
    /// Trials.
    pub n: u64,
}

impl Count {
    /// Adds one trial.
    pub fn add(&mut self, success: bool) {
        self.n += 1;
        self.k += u64::from(success);
    }

    /// k/n, or `None` when n = 0.
    pub fn rate(&self) -> Option<f64> {
        (self.n > 0).then(|| self.k as f64 / self.n as f64)
    }

    /// Wilson 95 % interval, or `None` when n = 0.
    pub(crate) fn interval(&self) -> Option<(f64, f64)> {
        wilson(self.k, self.n)
    }

    /// The sum of two counts.
    pub fn plus(self, other: Count) -> Count {
        Count {
            k: self.k + other.k,
            n: self.n + other.n,
        }
    }
}

/// Table 1: mean milliseconds per planner step.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Table1 {
    /// Geometric filter, ms.
    pub filter: Option<f64>,
    /// Smoothing, ms.
    pub smooth: Option<f64>,
    /// Mesh generation, ms.
    pub mesh: Option<f64>,
    /// Segmentation, ms.
    pub segmentation: Option<f64>,
    /// Grasp point detection, ms.
    pub grasp_points: Option<f64>,
    /// Grasp angle sweep, ms.
    pub grasp_angle: Option<f64>,
    /// Whole planner, ms.
    pub overall: Option<f64>,
}

impl Table1 {
    /// The value of step `key` (the keys of [`crate::report::paper::TABLE1`]).
    pub fn get(&self, key: &str) -> Option<f64> {
        match key {
            "filter" => self.filter,
            "smooth" => self.smooth,
            "mesh" => self.mesh,
            "segmentation" => self.segmentation,
            "grasp_points" => self.grasp_points,
            "grasp_angle" => self.grasp_angle,
            "overall" => self.overall,
            _ => None,
        }
    }
}

/// One rate per modality (fractions 0..1, null when no trial ran).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ModalityRates {
    /// Laser alone.
    pub laser: Option<f64>,
    /// Stereo alone.
    pub stereo: Option<f64>,
    /// Both combined.
    pub both: Option<f64>,
}

impl ModalityRates {
    /// The rate of `modality`.
    pub fn get(&self, modality: Modality) -> Option<f64> {
        match modality {
            Modality::Laser => self.laser,
            Modality::Stereo => self.stereo,
            Modality::Both => self.both,
        }
    }

    fn from_counts(counts: &BTreeMap<Modality, Count>) -> Self {
        let rate = |m| counts.get(&m).and_then(Count::rate);
        ModalityRates {
            laser: rate(Modality::Laser),
            stereo: rate(Modality::Stereo),
            both: rate(Modality::Both),
        }
    }
}

/// Table 2: grasp points on the optimal grasp, planner `paper`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Table2 {
    /// Per object.
    pub per_object: BTreeMap<String, ModalityRates>,
    /// All objects pooled.
    pub overall: ModalityRates,
}

/// Table 3: robot success with modality `both`, planner `paper`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Table3 {
    /// Per object.
    pub per_object: BTreeMap<String, Option<f64>>,
    /// All objects pooled.
    pub overall: Option<f64>,
    /// All objects but the too large ones, pooled.
    pub overall_without_too_large: Option<f64>,
    /// Objects whose robot trials were all `too_wide`.
    pub too_large_objects: Vec<String>,
}

/// One planner's overall rates (the comparison).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlannerRates {
    /// Table 2 overall per modality.
    pub table2_overall: ModalityRates,
    /// Table 3 overall.
    pub table3_overall: Option<f64>,
    /// Table 3 overall without this planner's too large objects.
    pub table3_overall_without_too_large: Option<f64>,
}

/// How a campaign was run: what the trial rows do not hold. Saved as `run.json` beside the
/// report so that `graspsim report DIR` can rebuild it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RunMeta {
    /// Campaign name.
    pub campaign: String,
    /// Campaign seed (null when unknown).
    pub seed: Option<u64>,
    /// Worker threads used (null when unknown).
    pub threads: Option<usize>,
    /// The machine that ran it (see `machine_description`).
    pub machine: String,
    /// The exact command that ran it.
    pub command: String,
    /// Per-object notes for "where the simulation disagrees with the paper" (object → text).
    pub explanations: BTreeMap<String, String>,
    /// Each object's judge range as the campaign used it (object → range).
    pub judge_ranges: BTreeMap<String, crate::campaign::judge::JudgeRange>,
    /// The `--set` overrides the run used, as written, in the order applied (empty: none).
    pub overrides: Vec<String>,
    /// SHA-256 (hex) of the campaign file's bytes followed by every override text (see
    /// [`campaign_hash`]): two runs with the same hash and seed ran the same trials (null: unknown,
    /// an older run.json).
    pub campaign_hash: Option<String>,
    /// Number of trials the campaign expanded to (null when unknown).
    pub trial_count: Option<u64>,
    /// Why this run was accepted as the baseline (`graspsim baseline --reason`); null otherwise.
    pub baseline_reason: Option<String>,
    /// The distribution the campaign's `[random]` placements were drawn from (null: no
    /// `[random]` section, or an older run.json).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub placement: Option<crate::world::scene::PlacementDistribution>,
    /// `K/N` when the folder holds shard K of N of the campaign (`graspsim campaign --shard`);
    /// absent for a whole campaign. `trial_count` is then the whole campaign's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
    /// The trials of this shard (with `shard`; absent for a whole campaign).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shard_trials: Option<u64>,
    /// The shards a merged folder was made of (`graspsim merge`), in shard order; empty (absent)
    /// otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub shards: Vec<ShardRun>,
    /// The experiment (campaign, models, overrides, planners, build, seed; see
    /// [`crate::campaign::fingerprint`]); null: unknown (a run.json of an older graspsim).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fingerprint: Option<crate::campaign::fingerprint::Fingerprint>,
    /// The fingerprint of each part that wrote rows into this folder (the first run, then every
    /// resume; a merge adds its shards'), in order. `report` refuses a part that differs from
    /// [`RunMeta::fingerprint`].
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub parts: Vec<crate::campaign::fingerprint::Fingerprint>,
    /// The planned trials in order, 8 hex digits each: the first 32 bits of the SHA-256 of the
    /// trial's identity (see [`crate::campaign::fingerprint::planned_trials`]), so that `report`
    /// can tell a row of another campaign from a row of this one; null: unknown.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub planned_trials: Option<String>,
}

/// One shard of a merged folder, as its `run.json` recorded it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ShardRun {
    /// `K/N`.
    pub shard: String,
    /// The shard's results folder as given to `graspsim merge`.
    pub dir: String,
    /// The machine that ran it (its `run.json`'s `machine`).
    pub machine: String,
    /// Its worker threads (null when unknown).
    pub threads: Option<usize>,
    /// Its trials.
    pub trials: u64,
    /// The command that ran it.
    pub command: String,
}

/// The campaign hash of [`RunMeta::campaign_hash`]: SHA-256 of the campaign file's bytes, then for
/// each `--set` override (in order) a newline, `--set ` and its text; lower-case hex.
pub fn campaign_hash(campaign_file: &[u8], overrides: &[String]) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(campaign_file);
    for o in overrides {
        h.update(b"\n--set ");
        h.update(o.as_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

impl RunMeta {
    /// Meta for a run on this machine.
    pub fn new(campaign: &str, seed: u64, threads: usize, command: &str) -> Self {
        RunMeta {
            campaign: campaign.into(),
            seed: Some(seed),
            threads: Some(threads),
            machine: machine_description(),
            command: command.into(),
            explanations: BTreeMap::new(),
            judge_ranges: BTreeMap::new(),
            overrides: Vec::new(),
            campaign_hash: None,
            trial_count: None,
            baseline_reason: None,
            placement: None,
            shard: None,
            shard_trials: None,
            shards: Vec::new(),
            fingerprint: None,
            parts: Vec::new(),
            planned_trials: None,
        }
    }
}

/// This machine: the CPU model name and logical core count from `/proc/cpuinfo`, with the
/// architecture and OS, e.g. `Intel(R) Xeon(R) CPU @ 2.20GHz, 2 logical cores (x86_64 linux)`.
/// Without `/proc/cpuinfo` the model is `unknown CPU` and the count comes from the OS.
pub(crate) fn machine_description() -> String {
    let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let (model, cores) = parse_cpuinfo(&cpuinfo);
    let cores = cores
        .or_else(|| std::thread::available_parallelism().ok().map(|n| n.get()))
        .unwrap_or(1);
    format!(
        "{}, {cores} logical cores ({} {})",
        model.unwrap_or_else(|| "unknown CPU".into()),
        std::env::consts::ARCH,
        std::env::consts::OS
    )
}

/// The first `model name` and the number of `processor` entries of a `/proc/cpuinfo` text.
pub(crate) fn parse_cpuinfo(text: &str) -> (Option<String>, Option<usize>) {
    let field = |line: &str, name: &str| {
        let (key, value) = line.split_once(':')?;
        (key.trim() == name).then(|| value.trim().to_string())
    };
    let model = text.lines().find_map(|l| field(l, "model name"));
    let cores = text.lines().filter(|l| field(l, "processor").is_some()).count();
    (model, (cores > 0).then_some(cores))
}

/// The contents of `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// graspsim version that wrote it.
    pub version: String,
    /// Campaign name.
    pub campaign: String,
    /// Campaign seed.
    pub seed: Option<u64>,
    /// Number of trials (rows).
    pub trials: u64,
    /// Worker threads.
    pub threads: Option<usize>,
    /// The machine.
    pub machine: String,
    /// Table 1, ms per step.
    pub table1: Table1,
    /// Trials behind `table1.overall`.
    pub table1_trials: u64,
    /// Table 2.
    pub table2: Table2,
    /// Table 3.
    pub table3: Table3,
    /// Overall rates per planner.
    pub planners: BTreeMap<String, PlannerRates>,
    /// Outcome counts: kind → planner → outcome → trials.
    pub outcomes: BTreeMap<String, BTreeMap<String, BTreeMap<String, u64>>>,
    /// k and n behind every rate, by the rate's dotted key.
    pub counts: BTreeMap<String, Count>,
    /// Per gripper (a campaign with `[robot] grippers`; absent otherwise): its rates.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub grippers: BTreeMap<String, crate::report::grippers::GripperRates>,
    /// Every two grippers compared on the same trials (absent without grippers).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gripper_pairs: Vec<crate::report::grippers::GripperPair>,
}

/// Whether a trial counts as a success in the rates it belongs to: grasp-points trials (Table 2)
/// count `points_ok`, robot trials (Table 3) count outcome `success`.
pub(crate) fn counts_as_success(r: &TrialRecord) -> bool {
    match r.kind {
        TrialKind::GraspPoints => r.points_ok,
        TrialKind::Robot => r.outcome == Outcome::Success,
    }
}

/// Which trials lie behind each rate of [`Summary::counts`]: rate key → (trial index, success),
/// by the same rules (and the same too-large objects) as [`Summary::from_records`]. Keys whose
/// count has n = 0 are absent.
pub(crate) fn rate_members(all: &[TrialRecord]) -> BTreeMap<String, Vec<(usize, bool)>> {
    let mut members: BTreeMap<String, Vec<(usize, bool)>> = BTreeMap::new();
    for r in all {
        for k in crate::report::grippers::rate_keys(r) {
            members
                .entry(k)
                .or_default()
                .push((r.trial, counts_as_success(r)));
        }
    }
    let classic = crate::report::grippers::classic_records(all);
    let records: &[TrialRecord] = &classic;
    let planner_names: BTreeSet<&str> = records.iter().map(|r| r.planner.as_str()).collect();
    for name in planner_names {
        let too_large = PlannerCounts::of(records, name).too_large();
        let paper = name == PAPER_PLANNER;
        for r in records.iter().filter(|r| r.planner == name) {
            let mut keys = Vec::new();
            match r.kind {
                TrialKind::GraspPoints => {
                    keys.push(format!("planners.{name}.table2_overall.{}", r.modality));
                    if paper {
                        keys.push(format!(
                            "table2.per_object.{}.{}",
                            object_kind(&r.object),
                            r.modality
                        ));
                        keys.push(format!("table2.overall.{}", r.modality));
                    }
                }
                TrialKind::Robot if r.modality == Modality::Both => {
                    let small = !too_large.iter().any(|o| o == object_kind(&r.object));
                    keys.push(format!("planners.{name}.table3_overall"));
                    if small {
                        keys.push(format!("planners.{name}.table3_overall_without_too_large"));
                    }
                    if paper {
                        keys.push(format!("table3.per_object.{}", object_kind(&r.object)));
                        keys.push("table3.overall".into());
                        if small {
                            keys.push("table3.overall_without_too_large".into());
                        }
                    }
                }
                TrialKind::Robot => {}
            }
            for k in keys {
                members
                    .entry(k)
                    .or_default()
                    .push((r.trial, counts_as_success(r)));
            }
        }
    }
    members
}

/// Per-object counts of one planner.
#[derive(Debug, Clone, Default)]
struct PlannerCounts {
    /// Grasp-points trials: object → modality → points_ok count.
    points: BTreeMap<String, BTreeMap<Modality, Count>>,
    /// Robot trials with `both`: object → success count.
    robot: BTreeMap<String, Count>,
    /// Robot trials with `both`: objects with a trial that was not too_wide.
    robot_not_all_too_wide: BTreeSet<String>,
}

impl PlannerCounts {
    fn of(records: &[TrialRecord], planner: &str) -> Self {
        let mut c = PlannerCounts::default();
        for r in records.iter().filter(|r| r.planner == planner) {
            match r.kind {
                TrialKind::GraspPoints => {
                    c.points
                        .entry(object_kind(&r.object).to_string())
                        .or_default()
                        .entry(r.modality)
                        .or_default()
                        .add(counts_as_success(r));
                }
                TrialKind::Robot if r.modality == Modality::Both => {
                    c.robot
                        .entry(object_kind(&r.object).to_string())
                        .or_default()
                        .add(counts_as_success(r));
                    if r.outcome != Outcome::TooWide {
                        c.robot_not_all_too_wide
                            .insert(object_kind(&r.object).to_string());
                    }
                }
                TrialKind::Robot => {}
            }
        }
        c
    }

    fn points_overall(&self) -> BTreeMap<Modality, Count> {
        let mut overall: BTreeMap<Modality, Count> =
            Modality::ALL.iter().map(|&m| (m, Count::default())).collect();
        for per_modality in self.points.values() {
            for (m, count) in per_modality {
                let total = overall.entry(*m).or_default();
                *total = total.plus(*count);
            }
        }
        overall
    }

    fn too_large(&self) -> Vec<String> {
        self.robot
            .keys()
            .filter(|o| !self.robot_not_all_too_wide.contains(*o))
            .cloned()
            .collect()
    }

    fn robot_overall(&self, without: &[String]) -> Count {
        self.robot
            .iter()
            .filter(|(o, _)| !without.contains(o))
            .fold(Count::default(), |acc, (_, c)| acc.plus(*c))
    }
}

/// The mean of the present values, or `None`.
fn mean(values: impl Iterator<Item = Option<f64>>) -> Option<f64> {
    let (sum, n) = values.flatten().fold((0.0, 0u64), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

impl Summary {
    /// Builds the summary of `records` (see the module docs for every definition).
    ///
    /// # Examples
    ///
    /// The rates of four grasp-point trials (two objects, two repetitions, laser), three of
    /// which put the grasp points on the optimal grasp; no simulator needed:
    ///
    /// ```
    /// use graspsim::campaign::{CampaignSpec, TrialRecord, expand};
    /// use graspsim::exec::Outcome;
    /// use graspsim::report::{RunMeta, Summary, wilson};
    /// use std::path::Path;
    ///
    /// # fn main() -> Result<(), Box<dyn std::error::Error>> {
    /// let text = "name = \"tiny\"\nseed = 1\nscenes = [\"s.toml\"]\n\
    ///             [points]\nmodalities = [\"laser\"]\nrepetitions = 2\n";
    /// let path = Path::new("tiny.toml");
    /// let spec = CampaignSpec::from_toml_str(path, text)?;
    /// let objects = |_: &Path| Ok(vec!["Dextro".to_string(), "Yippi".to_string()]);
    /// let trials = expand(&spec, path, &objects)?; // Dextro x 2, then Yippi x 2
    /// let records: Vec<TrialRecord> = trials
    ///     .iter()
    ///     .map(|t| {
    ///         let mut r = TrialRecord::new(t, Outcome::Success);
    ///         r.points_ok = !(t.object == "Yippi" && t.repetition == 1);
    ///         r
    ///     })
    ///     .collect();
    ///
    /// let summary = Summary::from_records(&records, &RunMeta::new("tiny", 1, 1, "doc"));
    /// assert_eq!(summary.trials, 4);
    /// assert_eq!(summary.table2.overall.laser, Some(0.75)); // fractions, not percent
    /// assert_eq!(summary.table2.per_object["Yippi"].laser, Some(0.5));
    /// assert_eq!(summary.table2.overall.stereo, None); // no stereo trial ran
    /// let (low, high) = wilson(3, 4).unwrap(); // the report's 95 % interval
    /// assert!(low < 0.75 && 0.75 < high);
    /// # Ok(())
    /// # }
    /// ```
    pub fn from_records(all: &[TrialRecord], meta: &RunMeta) -> Summary {
        let mut counts = BTreeMap::new();
        let grippers = crate::report::grippers::gripper_rates(all, &mut counts);
        let gripper_pairs = crate::report::grippers::gripper_pairs(all);
        let classic = crate::report::grippers::classic_records(all);
        let records: &[TrialRecord] = &classic;

        let timed: Vec<&TrialRecord> = records
            .iter()
            .filter(|r| {
                r.kind == TrialKind::GraspPoints && r.planner == PAPER_PLANNER && r.modality == Modality::Both
            })
            .collect();
        let step = |f: fn(&TrialRecord) -> Option<f64>| mean(timed.iter().map(|r| f(r)));
        let table1 = Table1 {
            filter: step(|r| r.filter_ms),
            smooth: step(|r| r.smooth_ms),
            mesh: step(|r| r.mesh_ms),
            segmentation: step(|r| r.segmentation_ms),
            grasp_points: step(|r| r.grasp_points_ms),
            grasp_angle: step(|r| r.grasp_angle_ms),
            overall: step(|r| r.plan_ms),
        };
        let table1_trials = timed.iter().filter(|r| r.plan_ms.is_some()).count() as u64;

        let planner_names: BTreeSet<&str> = records.iter().map(|r| r.planner.as_str()).collect();
        let mut planners = BTreeMap::new();
        for name in &planner_names {
            let pc = PlannerCounts::of(records, name);
            let prefix = format!("planners.{name}");
            let overall = pc.points_overall();
            for (m, c) in &overall {
                counts.insert(format!("{prefix}.table2_overall.{m}"), *c);
            }
            let too_large = pc.too_large();
            let robot_all = pc.robot_overall(&[]);
            let robot_without = pc.robot_overall(&too_large);
            counts.insert(format!("{prefix}.table3_overall"), robot_all);
            counts.insert(
                format!("{prefix}.table3_overall_without_too_large"),
                robot_without,
            );
            planners.insert(
                name.to_string(),
                PlannerRates {
                    table2_overall: ModalityRates::from_counts(&overall),
                    table3_overall: robot_all.rate(),
                    table3_overall_without_too_large: robot_without.rate(),
                },
            );
        }

        let pc = PlannerCounts::of(records, PAPER_PLANNER);
        let mut table2 = Table2::default();
        for (object, per_modality) in &pc.points {
            for m in Modality::ALL {
                let c = per_modality.get(&m).copied().unwrap_or_default();
                counts.insert(format!("table2.per_object.{object}.{m}"), c);
            }
            table2
                .per_object
                .insert(object.clone(), ModalityRates::from_counts(per_modality));
        }
        let overall = pc.points_overall();
        for (m, c) in &overall {
            counts.insert(format!("table2.overall.{m}"), *c);
        }
        table2.overall = ModalityRates::from_counts(&overall);

        let too_large = pc.too_large();
        let mut table3 = Table3::default();
        for (object, c) in &pc.robot {
            counts.insert(format!("table3.per_object.{object}"), *c);
            table3.per_object.insert(object.clone(), c.rate());
        }
        let robot_all = pc.robot_overall(&[]);
        let robot_without = pc.robot_overall(&too_large);
        counts.insert("table3.overall".into(), robot_all);
        counts.insert("table3.overall_without_too_large".into(), robot_without);
        table3.overall = robot_all.rate();
        table3.overall_without_too_large = robot_without.rate();
        table3.too_large_objects = too_large;

        let mut outcomes: BTreeMap<String, BTreeMap<String, BTreeMap<String, u64>>> = BTreeMap::new();
        for r in records {
            *outcomes
                .entry(r.kind.as_str().into())
                .or_default()
                .entry(r.planner.clone())
                .or_default()
                .entry(r.outcome.as_str().into())
                .or_default() += 1;
        }

        Summary {
            version: env!("CARGO_PKG_VERSION").into(),
            campaign: meta.campaign.clone(),
            seed: meta.seed,
            trials: all.len() as u64,
            threads: meta.threads,
            machine: meta.machine.clone(),
            table1,
            table1_trials,
            table2,
            table3,
            planners,
            outcomes,
            counts,
            grippers,
            gripper_pairs,
        }
    }

    /// The summary as pretty JSON.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` if serialisation fails.
    pub(crate) fn to_json(&self, path: &Path) -> Result<String> {
        serde_json::to_string_pretty(self).map_err(|e| Error::invalid(path, "summary", e.to_string()))
    }

    /// Reads a `summary.json`.
    ///
    /// # Errors
    /// [`Error::Io`] when it cannot be read; [`Error::Invalid`] naming the file, the line and what
    /// serde expected when it is not a summary.
    pub fn load(path: &Path) -> Result<Summary> {
        let text = crate::error::read_text(path)?;
        serde_json::from_str(&text).map_err(|e| {
            Error::invalid(
                path,
                format!("line {}", e.line()),
                format!("a graspsim summary: {e}"),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_known_values() {
        let (lo, hi) = wilson(8, 10).unwrap();
        assert!(
            (lo - 0.4902).abs() < 5e-4 && (hi - 0.9433).abs() < 5e-4,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(0, 4).unwrap();
        assert!(lo == 0.0 && (hi - 3.8415 / 7.8415).abs() < 1e-4);
        let (lo, hi) = wilson(4, 4).unwrap();
        assert!((lo - 4.0 / 7.8415).abs() < 1e-4 && hi == 1.0);
        let (lo, hi) = wilson(50, 100).unwrap();
        assert!((lo - 0.4038).abs() < 5e-4 && (hi - 0.5962).abs() < 5e-4);
        assert_eq!(wilson(0, 0), None);
        assert_eq!(wilson(5, 4), None);
    }

    proptest::proptest! {
        #[test]
        fn wilson_contains_the_estimate(n in 1u64..500, frac in 0.0..=1.0f64) {
            let k = ((n as f64) * frac).round() as u64;
            let (lo, hi) = wilson(k, n).unwrap();
            let p = k as f64 / n as f64;
            proptest::prop_assert!(0.0 <= lo && lo <= p + 1e-12 && p <= hi + 1e-12 && hi <= 1.0);
        }
    }

    #[test]
    fn cpuinfo_is_parsed() {
        let text = "processor\t: 0\nmodel name\t: Test CPU @ 3.2GHz\n\nprocessor\t: 1\nmodel name\t: Test CPU @ 3.2GHz\n";
        assert_eq!(parse_cpuinfo(text), (Some("Test CPU @ 3.2GHz".into()), Some(2)));
        assert_eq!(parse_cpuinfo(""), (None, None));
        assert!(machine_description().contains("logical cores"));
    }
}
