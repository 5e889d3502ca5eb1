//! `graspsim merge`: the shards of one campaign (`graspsim campaign --shard K/N`, each its own
//! results folder) put back together into one results folder, as a single run would have written
//! it: `trials.csv` in trial order (the same rows, timing columns aside), `summary.json`,
//! `report.md`, `figures/` and a `run.json` that lists the shards and their machines.
//!
//! Before anything is written the shards are checked: each folder holds a `run.json` of a shard
//! with its experiment's fingerprint and a complete `trials.csv` whose rows are its planned
//! trials (`report::completeness`: every part of the folder ran its experiment, no row of another
//! campaign); all run the same experiment, by the one comparison of `--resume`, `report`, `check`
//! and `baseline` (`campaign::fingerprint::compare`: a changed models file, override, campaign
//! file, planner definition, seed, version or revision refuses), cut the same way (N, trial
//! count, planned trials); every K of 1..=N is there exactly once; no trial is in two shards and
//! none is missing; no scene is in two shards. Any mismatch is an error naming the shard's folder
//! and what differs.

use crate::campaign::record::{self, TrialRecord};
use crate::error::{Error, Result};
use crate::report::summary::{RunMeta, ShardRun};
use crate::report::{FIGURES_DIR, RUN_FILE, Summary};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// One shard folder read back.
#[derive(Debug)]
struct ShardDir {
    dir: PathBuf,
    meta: RunMeta,
    index: usize,
    count: usize,
    records: Vec<TrialRecord>,
}

/// What makes shard `b` no part of the campaign run that shard `a` belongs to, or `None` when it
/// is one: first the experiments' fingerprints, compared as `--resume`, `report`, `check` and
/// `baseline` compare them ([`crate::campaign::fingerprint::compare`]: the campaign file, every
/// models file, the overrides, the planner definitions, the seed, graspsim's version and git
/// revision; any difference refuses, the text names the part), then the cutting: the shard count
/// N, the campaign's trial count and its planned trials (equal whenever the fingerprints are,
/// unless a run.json was edited). Both sides hold a fingerprint ([`read_shard`] requires one).
fn shard_difference(a: &RunMeta, b: &RunMeta) -> Option<String> {
    use crate::campaign::fingerprint::{FingerprintMatch, compare_optional};
    let relation = compare_optional(
        a.fingerprint.as_ref(),
        "the first shard",
        b.fingerprint.as_ref(),
        "this shard",
    );
    if !matches!(relation, FingerprintMatch::Same) {
        return Some(format!("{} (the first shard vs this one)", relation.describe()));
    }
    let count = |m: &RunMeta| {
        m.shard
            .as_deref()
            .and_then(|s| s.split_once('/'))
            .map(|(_, n)| n.to_string())
    };
    if count(a) != count(b) {
        return Some(format!(
            "shard {} (N differs), not of {}",
            b.shard.as_deref().unwrap_or("null"),
            count(a).map_or("null".to_string(), |n| format!("N = {n}"))
        ));
    }
    if a.trial_count != b.trial_count {
        return Some(format!(
            "trial_count {:?}, not {:?}",
            b.trial_count, a.trial_count
        ));
    }
    if a.planned_trials != b.planned_trials {
        return Some("planned_trials that differ from the first shard's (another plan of trials)".into());
    }
    None
}

/// Reads and checks one shard folder: a shard's `run.json` and a complete `trials.csv`.
fn read_shard(dir: &Path) -> Result<ShardDir> {
    let run_path = dir.join(RUN_FILE);
    if !run_path.exists() {
        return Err(Error::invalid(
            &run_path,
            "run.json",
            "a shard's results folder (written by `graspsim campaign --shard K/N`), found no run.json",
        ));
    }
    let meta = crate::report::read_run_meta(dir)?;
    let text = meta.shard.clone().ok_or_else(|| {
        Error::invalid(
            &run_path,
            "shard",
            "the run.json of a shard (`shard = \"K/N\"`), found a whole campaign's",
        )
    })?;
    let shard: crate::campaign::shard::Shard = text
        .parse()
        .map_err(|e: crate::campaign::shard::ShardError| Error::invalid(&run_path, "shard", e.to_string()))?;
    if meta.fingerprint.is_none() {
        return Err(Error::invalid(
            &run_path,
            "fingerprint",
            "the fingerprint of the shard's experiment, found none (a shard of a graspsim before \
             fingerprints): run the shard again with --force",
        ));
    }
    let total = meta
        .trial_count
        .ok_or_else(|| Error::invalid(&run_path, "trial_count", "the campaign's trial count, found none"))?;
    let expected = meta
        .shard_trials
        .ok_or_else(|| Error::invalid(&run_path, "shard_trials", "the shard's trial count, found none"))?;
    let trials_path = crate::campaign::trials_path(dir);
    let file = record::read_trials(&trials_path)?;
    record::check_unique_trials(&trials_path, &file)?;
    if file.dropped_bytes > 0 || file.records.len() as u64 != expected {
        return Err(Error::invalid(
            &trials_path,
            "rows",
            format!(
                "the {expected} trials of shard {text}, found {} complete rows: the shard did not \
                 finish; complete it with `graspsim campaign --shard {text} --resume` into this folder",
                file.records.len()
            ),
        ));
    }
    if let Some(r) = file.records.iter().find(|r| r.trial as u64 >= total) {
        return Err(Error::invalid(
            &trials_path,
            format!("trial {}", r.trial),
            format!("trials 0..{total} of the campaign, found trial {}", r.trial),
        ));
    }
    // Its parts ran its experiment, and every row is the planned trial of its number: the
    // completeness check of `report` (the row count is checked above).
    crate::report::completeness::check_rows(&trials_path, &run_path, &file.records, &meta, true)?;
    Ok(ShardDir {
        dir: dir.to_path_buf(),
        meta,
        index: shard.index,
        count: shard.count,
        records: file.records,
    })
}

/// The checked shards of `dirs`, in shard order.
fn checked_shards(dirs: &[PathBuf]) -> Result<Vec<ShardDir>> {
    let Some(first_dir) = dirs.first() else {
        return Err(Error::invalid(
            Path::new("."),
            "SHARD_DIR",
            "at least one shard folder to merge",
        ));
    };
    let mut shards = Vec::with_capacity(dirs.len());
    for dir in dirs {
        shards.push(read_shard(dir)?);
    }
    let reference = &shards[0].meta;
    for s in &shards[1..] {
        if let Some(why) = shard_difference(reference, &s.meta) {
            return Err(Error::invalid(
                s.dir.join(RUN_FILE),
                "fingerprint",
                format!(
                    "a shard of the experiment of {} (shard {}), found {why}",
                    first_dir.display(),
                    reference.shard.as_deref().unwrap_or("")
                ),
            ));
        }
    }
    let count = shards[0].count;
    let mut by_index: BTreeMap<usize, &ShardDir> = BTreeMap::new();
    for s in &shards {
        if let Some(other) = by_index.insert(s.index, s) {
            return Err(Error::invalid(
                s.dir.join(RUN_FILE),
                "shard",
                format!(
                    "each shard once, found shard {}/{count} twice: here and in {}",
                    s.index,
                    other.dir.display()
                ),
            ));
        }
    }
    let missing: Vec<String> = (1..=count)
        .filter(|k| !by_index.contains_key(k))
        .map(|k| format!("{k}/{count}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::invalid(
            first_dir,
            "SHARD_DIR",
            format!(
                "all {count} shards of the campaign, found {} (missing: {})",
                shards.len(),
                missing.join(", ")
            ),
        ));
    }
    // No trial, and no scene, in two shards.
    let mut trial_owner: HashMap<usize, usize> = HashMap::new();
    let mut scene_owner: HashMap<&str, usize> = HashMap::new();
    for (i, s) in shards.iter().enumerate() {
        for r in &s.records {
            let path = crate::campaign::trials_path(&s.dir);
            if let Some(j) = trial_owner.insert(r.trial, i) {
                return Err(Error::invalid(
                    &path,
                    format!("trial {}", r.trial),
                    format!(
                        "each trial in one shard, found trial {} also in shard {}/{count} ({})",
                        r.trial,
                        shards[j].index,
                        shards[j].dir.display()
                    ),
                ));
            }
            if let Some(&j) = scene_owner.get(r.scene.as_str())
                && j != i
            {
                return Err(Error::invalid(
                    &path,
                    format!("trial {}", r.trial),
                    format!(
                        "each scene in one shard, found scene {} also in shard {}/{count} ({}): \
                         not shards of one campaign",
                        r.scene,
                        shards[j].index,
                        shards[j].dir.display()
                    ),
                ));
            }
            scene_owner.insert(r.scene.as_str(), i);
        }
    }
    let total = reference.trial_count.unwrap_or(0);
    if trial_owner.len() as u64 != total {
        return Err(Error::invalid(
            first_dir,
            "trials",
            format!(
                "the campaign's {total} trials in its shards, found {}",
                trial_owner.len()
            ),
        ));
    }
    shards.sort_by_key(|s| s.index);
    Ok(shards)
}

/// What [`merge`] wrote.
#[derive(Debug)]
pub struct Merged {
    /// The merged folder's summary.
    pub summary: Summary,
    /// The shards merged, in shard order.
    pub shards: Vec<ShardRun>,
}

/// Merges the shard folders `dirs` (any order) into `out` (created if needed): checks them (see
/// the module docs), then writes `trials.csv` in trial order, `run.json` (the shards' campaign
/// meta, this `command`, and [`RunMeta::shards`]), `summary.json`, `report.md`, `figures/`, and
/// copies the shards' other figures (the trial pictures) that the report does not draw. The
/// caller holds `out`'s lock.
///
/// # Errors
/// [`Error::Invalid`] naming the shard's file and what differs, or is missing; [`Error::Io`] when
/// a file cannot be read or written.
pub fn merge(out: &Path, dirs: &[PathBuf], command: &str) -> Result<Merged> {
    let shards = checked_shards(dirs)?;
    let mut meta = shards[0].meta.clone();
    meta.command = command.to_string();
    meta.machine = crate::report::summary::machine_description();
    meta.threads = None;
    meta.shard = None;
    meta.shard_trials = None;
    meta.baseline_reason = None;
    // Every shard's runs wrote rows of the merged folder (all of one experiment, checked above).
    meta.parts = shards.iter().flat_map(|s| s.meta.parts.iter().cloned()).collect();
    meta.shards = shards
        .iter()
        .map(|s| ShardRun {
            shard: format!("{}/{}", s.index, s.count),
            dir: s.dir.display().to_string(),
            machine: s.meta.machine.clone(),
            threads: s.meta.threads,
            trials: s.records.len() as u64,
            command: s.meta.command.clone(),
        })
        .collect();
    let mut records: Vec<TrialRecord> = Vec::with_capacity(meta.trial_count.unwrap_or(0) as usize);
    let shard_runs = meta.shards.clone();
    for s in shards.iter() {
        records.extend(s.records.iter().cloned());
    }
    records.sort_by_key(|r| r.trial);
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    record::write_trials_atomic(&crate::campaign::trials_path(out), &records)?;
    let summary = crate::report::write_report(out, &records, &meta)?;
    let figures = out.join(FIGURES_DIR);
    for s in &shards {
        copy_missing_files(&s.dir.join(FIGURES_DIR), &figures)?;
    }
    Ok(Merged {
        summary,
        shards: shard_runs,
    })
}

/// Copies the plain files of `from` (when it is a folder) that `to` does not hold.
fn copy_missing_files(from: &Path, to: &Path) -> Result<()> {
    if !from.is_dir() {
        return Ok(());
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(from)
        .map_err(|e| Error::io(from, e))?
        .map(|e| e.map(|e| e.path()).map_err(|err| Error::io(from, err)))
        .collect::<Result<_>>()?;
    entries.sort();
    std::fs::create_dir_all(to).map_err(|e| Error::io(to, e))?;
    for path in entries {
        if let Some(name) = path.file_name()
            && path.is_file()
            && !to.join(name).exists()
        {
            std::fs::copy(&path, to.join(name)).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::fingerprint::Fingerprint;

    fn shard_meta(k: &str) -> RunMeta {
        let mut m = RunMeta::new("c", 7, 2, "graspsim campaign");
        m.campaign_hash = Some("abc".into());
        m.trial_count = Some(10);
        m.shard = Some(k.into());
        m.planned_trials = Some("0".repeat(80));
        m.fingerprint = Some(Fingerprint {
            campaign_sha256: "aa".repeat(32),
            models: [("gripper.toml".to_string(), "bb".repeat(32))].into(),
            models_source: "--models models".into(),
            version: "0.1.0".into(),
            git_revision: "abc".into(),
            seed: 7,
            ..Fingerprint::default()
        });
        m
    }

    fn with(k: &str, change: impl FnOnce(&mut Fingerprint)) -> RunMeta {
        let mut m = shard_meta(k);
        change(m.fingerprint.as_mut().unwrap());
        m
    }

    #[test]
    fn a_shard_differs_by_its_fingerprint_then_by_its_cutting() {
        let a = shard_meta("1/3");
        assert_eq!(shard_difference(&a, &shard_meta("2/3")), None);
        // Where the models were read from is not compared (as for --resume).
        let moved = with("2/3", |f| f.models_source = "embedded".into());
        assert_eq!(shard_difference(&a, &moved), None);
        for (b, words) in [
            (with("2/3", |f| f.seed = 8), "the seed differs (7 vs 8)"),
            (
                with("2/3", |f| {
                    f.models.insert("gripper.toml".into(), "cc".repeat(32));
                }),
                "same campaign, other configuration: the models file gripper.toml differs",
            ),
            (
                with("2/3", |f| f.overrides = vec!["campaign.seed=3".into()]),
                "the --set overrides differ",
            ),
            (
                with("2/3", |f| f.campaign_sha256 = "dd".repeat(32)),
                "different campaigns: the campaign file differs",
            ),
            (
                with("2/3", |f| f.git_revision = "def".into()),
                "another build of graspsim: graspsim's git revision differs",
            ),
        ] {
            let why = shard_difference(&a, &b).unwrap();
            assert!(why.contains(words), "{why}");
        }
        let mut none = shard_meta("2/3");
        none.fingerprint = None;
        assert!(
            shard_difference(&a, &none)
                .unwrap()
                .contains("this shard records no fingerprint")
        );
        assert!(
            shard_difference(&a, &shard_meta("2/4"))
                .unwrap()
                .contains("N differs")
        );
        let mut b = shard_meta("2/3");
        b.trial_count = Some(11);
        assert!(shard_difference(&a, &b).unwrap().contains("trial_count"));
        let mut b = shard_meta("2/3");
        b.planned_trials = Some("1".repeat(80));
        assert!(shard_difference(&a, &b).unwrap().contains("planned_trials"));
    }
}
