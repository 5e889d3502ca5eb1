//! Complete or labelled partial: do a folder's rows match what its run.json says was planned, and
//! did every part that wrote them run the same experiment?
//!
//! `report` refuses a folder whose `trials.csv` misses planned trials, holds a trial beyond the
//! plan, or a row whose identity is not the planned trial's (a row of another campaign; found
//! through `planned_trials`, one 32-bit hash per trial), unless asked for a partial report; then
//! every table and figure of report.md says `partial: k of n trials` ([`mark_partial`]). Extra
//! and foreign rows are refused even then: a partial report is still one experiment. A part of
//! run.json's `parts` whose fingerprint differs from the folder's is refused with the part named.

use crate::campaign::fingerprint::{FingerprintMatch, compare, trial_id_hash};
use crate::campaign::record::TrialRecord;
use crate::error::{Error, Result};
use crate::report::summary::RunMeta;
use std::path::Path;

/// How many rows a folder holds of how many planned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Coverage {
    /// Rows present (each a planned trial).
    pub present: u64,
    /// Trials planned; `None` when run.json does not say (an older graspsim).
    pub planned: Option<u64>,
}

impl Coverage {
    /// Whether every planned trial has its row (true when the plan is unknown and rows exist).
    pub fn complete(&self) -> bool {
        match self.planned {
            Some(n) => self.present == n,
            None => self.present > 0,
        }
    }
}

/// Checks `records` (read from `trials_path`, each trial once) against `meta` (read from
/// `run_path`).
///
/// # Errors
/// [`Error::Invalid`] naming `run_path` and `parts[i]` for a part of another experiment, or
/// naming `trials_path` and the line for a row beyond the plan or of another campaign; with
/// `partial` false also for missing rows (or none at all), naming how many and the first.
pub fn check_rows(
    trials_path: &Path,
    run_path: &Path,
    records: &[TrialRecord],
    meta: &RunMeta,
    partial: bool,
) -> Result<Coverage> {
    if let Some(own) = &meta.fingerprint {
        for (i, part) in meta.parts.iter().enumerate() {
            let m = compare(own, part);
            if !matches!(m, FingerprintMatch::Same) {
                return Err(Error::invalid(
                    run_path,
                    format!("parts[{i}]"),
                    format!(
                        "every part that wrote rows ran this folder's experiment, found {}: the rows \
                         mix two experiments (run the campaign again with --force)",
                        m.describe()
                    ),
                ));
            }
        }
    }
    let planned = meta.trial_count;
    if let Some(n) = planned
        && n > crate::campaign::MAX_TRIALS
    {
        return Err(Error::invalid(
            run_path,
            "trial_count",
            format!(
                "at most {} trials (a campaign's most), found {n}",
                crate::campaign::MAX_TRIALS
            ),
        ));
    }
    // The hashes are read only beside a count they were checked against.
    let hashes = planned.and(meta.planned_trials.as_deref());
    if let (Some(n), Some(h)) = (planned, hashes)
        && (h.len() as u64 != n.saturating_mul(8) || !h.is_ascii())
    {
        return Err(Error::invalid(
            run_path,
            "planned_trials",
            format!(
                "8 hex digits for each of the {n} planned trials, found {} characters",
                h.len()
            ),
        ));
    }
    for (row, r) in records.iter().enumerate() {
        let line = format!("line {}", row + 2);
        if let Some(n) = planned
            && r.trial as u64 >= n
        {
            return Err(Error::invalid(
                trials_path,
                line,
                format!(
                    "a trial of the {n} that run.json says were planned (0..{}), found trial {}: \
                     a row of another campaign",
                    n.saturating_sub(1),
                    r.trial
                ),
            ));
        }
        if let Some(h) = hashes {
            let want = &h[r.trial * 8..r.trial * 8 + 8];
            let found = trial_id_hash(&r.identity());
            if want != found {
                return Err(Error::invalid(
                    trials_path,
                    line,
                    format!(
                        "the planned trial {} of run.json, found {}: a row of another campaign",
                        r.trial,
                        r.identity()
                    ),
                ));
            }
        }
    }
    // A shard's folder holds its own trials of the campaign's plan (their campaign numbers and
    // hashes): complete with `shard_trials` rows.
    let own = match (&meta.shard, meta.shard_trials) {
        (Some(shard), Some(k)) if planned.is_some_and(|n| k > n) => {
            return Err(Error::invalid(
                run_path,
                "shard_trials",
                format!(
                    "at most the campaign's {} trials in shard {shard}, found {k}",
                    planned.unwrap_or(0)
                ),
            ));
        }
        (Some(shard), Some(k)) => Some((shard.as_str(), k)),
        (Some(shard), None) => {
            return Err(Error::invalid(
                run_path,
                "shard_trials",
                format!("the trial count of shard {shard}, found none"),
            ));
        }
        (None, _) => None,
    };
    let coverage = Coverage {
        present: records.len() as u64,
        planned: own.map(|(_, k)| k).or(planned),
    };
    if !partial && !coverage.complete() {
        let expected = match (own, planned) {
            (Some((shard, k)), _) => format!(
                "a row for each of the {k} trials of shard {shard}, found {} (missing {}): finish \
                 the shard with `graspsim campaign --shard {shard} --resume`, or pass --partial for \
                 a report marked partial",
                records.len(),
                k.saturating_sub(records.len() as u64)
            ),
            (None, Some(n)) => {
                let mut have = vec![false; n as usize]; // n ≤ MAX_TRIALS, checked above
                for r in records {
                    have[r.trial] = true;
                }
                let first = have.iter().position(|h| !h).unwrap_or(0);
                format!(
                    "a row for each of the {n} planned trials, found {} (missing {}, the first trial {first}): \
                     finish the campaign with --resume, or pass --partial for a report marked partial",
                    records.len(),
                    n - records.len() as u64
                )
            }
            (None, None) => {
                "at least one trial row, found none (a header alone): pass --partial for an empty \
                     report marked partial"
                    .to_string()
            }
        };
        return Err(Error::invalid(trials_path, "rows", expected));
    }
    Ok(coverage)
}

/// `markdown` with `*partial: k of n trials*` at its top and before every table and figure.
pub fn mark_partial(markdown: &str, coverage: Coverage) -> String {
    let n = coverage
        .planned
        .map_or_else(|| "an unknown number of".to_string(), |n| n.to_string());
    let mark = format!("*partial: {} of {n} trials*", coverage.present);
    let mut out = String::with_capacity(markdown.len() + 1024);
    let mut previous_was_table = false;
    let mut marked_top = false;
    for line in markdown.lines() {
        let table = line.starts_with('|');
        if (table && !previous_was_table) || line.starts_with("![") {
            out.push_str(&mark);
            out.push_str("\n\n");
        }
        out.push_str(line);
        out.push('\n');
        if !marked_top && line.starts_with("# ") {
            out.push('\n');
            out.push_str(&mark);
            out.push('\n');
            marked_top = true;
        }
        previous_was_table = table;
    }
    if !marked_top {
        out.insert_str(0, &format!("{mark}\n\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_and_figures_are_marked() {
        let md = "# Report\n\n## Table 1\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![t](figures/t.png)\n";
        let c = Coverage {
            present: 3,
            planned: Some(8),
        };
        let out = mark_partial(md, c);
        assert_eq!(out.matches("*partial: 3 of 8 trials*").count(), 3, "{out}");
        assert!(
            out.contains("*partial: 3 of 8 trials*\n\n| a | b |\n|---|---|"),
            "{out}"
        );
    }
}
