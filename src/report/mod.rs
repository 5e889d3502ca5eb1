//! Reports: `summary.json` (`summary`), `report.md` (`tables`), `figures/*.png` (`figures`) from
//! the rows of `trials.csv`, and the baseline check (`check`): these need the `sim` feature.
//! [`segscore`] (segmentation labels against ground truth) and [`paper`] (the paper's published
//! numbers) are pure and always built.
//!
//! A report folder holds `trials.csv` (written by `campaign::run_campaign`), `run.json`
//! (`RunMeta`: what the rows do not hold), `summary.json`, `report.md` and `figures/`.

#[cfg(feature = "sim")]
pub mod check;
#[cfg(feature = "sim")]
pub mod completeness;
#[cfg(feature = "sim")]
pub mod explain;
#[cfg(feature = "sim")]
pub(crate) mod explain_figure;
#[cfg(feature = "sim")]
pub mod figures;
#[cfg(feature = "sim")]
pub(crate) mod fisher;
#[cfg(feature = "sim")]
pub mod grippers;
#[cfg(feature = "sim")]
pub mod health;
#[cfg(feature = "sim")]
pub(crate) mod judging;
#[cfg(feature = "sim")]
pub mod merge;
pub mod paper;
#[cfg(feature = "sim")]
pub mod reach_figure;
#[cfg(feature = "sim")]
pub mod scan_images;
pub mod segscore;
#[cfg(feature = "sim")]
pub mod sensitivity;
#[cfg(feature = "sim")]
pub mod summary;
#[cfg(feature = "sim")]
pub(crate) mod tables;
#[cfg(feature = "sim")]
pub(crate) mod yaw_figure;

#[cfg(feature = "sim")]
pub use check::{CheckResult, Mode, check};
#[cfg(feature = "sim")]
pub use summary::{Count, RunMeta, ShardRun, Summary, campaign_hash, wilson};

#[cfg(feature = "sim")]
use crate::campaign::record::{self, TrialRecord};
#[cfg(feature = "sim")]
use crate::error::{Error, Result};
#[cfg(feature = "sim")]
use crate::io::write_atomic;
#[cfg(feature = "sim")]
use std::path::Path;

/// The summary file name in a report folder.
#[cfg(feature = "sim")]
pub(crate) const SUMMARY_FILE: &str = "summary.json";
/// The report file name in a report folder.
#[cfg(feature = "sim")]
pub(crate) const REPORT_FILE: &str = "report.md";
/// The run description file name in a report folder.
#[cfg(feature = "sim")]
pub const RUN_FILE: &str = "run.json";
/// The figures folder name in a report folder.
#[cfg(feature = "sim")]
pub const FIGURES_DIR: &str = "figures";

/// Writes `run.json`, `summary.json`, `report.md` and `figures/*.png` for `records` into `dir`
/// (created if needed); returns the summary. When `dir` holds a `sensitivity.json`
/// ([`sensitivity::Sensitivity`]), `report.md` gets its section. A grasp-points record whose
/// outcome says `success` (older words) is reported in today's words (`on_optimal_grasp` or
/// `off_optimal_grasp` by its `points_ok`), as `trials.csv` reads back.
///
/// # Errors
/// [`Error::Io`] naming the file that could not be written.
#[cfg(feature = "sim")]
pub fn write_report(dir: &Path, records: &[TrialRecord], meta: &RunMeta) -> Result<Summary> {
    let records: Vec<TrialRecord> = records.iter().cloned().map(record::in_todays_words).collect();
    let records = records.as_slice();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    write_run_meta(dir, meta)?;
    let summary = Summary::from_records(records, meta);
    let summary_path = dir.join(SUMMARY_FILE);
    write_atomic(&summary_path, summary.to_json(&summary_path)?.as_bytes())?;
    // With `[robot] grippers` the classic tables and figures are of the first gripper; the
    // gripper section compares them all.
    let all = records;
    let classic = grippers::classic_records(all);
    let records: &[TrialRecord] = &classic;
    figures::write_figures(&dir.join(FIGURES_DIR), &summary, records)?;
    let mut md = tables::render_markdown(&summary, records, meta, &meta.explanations);
    // What the regression check can detect at these n, before the reproduction section.
    let mut power = grippers::render_markdown(&summary, all);
    power.push_str(&fisher::render_markdown(&summary));
    power.push_str(&yaw_figure::render_markdown(dir, records, meta));
    power.push_str(&explain::links_markdown(records));
    power.push_str(&check::render_power_markdown(&summary));
    power.push_str(&check::render_planner_pairs_markdown(records));
    let at = md.find("## Reproduction").unwrap_or(md.len());
    md.insert_str(at, &power);
    if let Some(study) = sensitivity::Sensitivity::read(dir)? {
        // The study's section goes before the reproduction section.
        let mut section = String::new();
        study.render_markdown(&mut section);
        let at = md.find("## Reproduction").unwrap_or(md.len());
        md.insert_str(at, &section);
    }
    write_atomic(&dir.join(REPORT_FILE), md.as_bytes())?;
    Ok(summary)
}

/// Writes `meta` as `dir/run.json` (temporary file, then rename). The campaign writes it before
/// its first trial (with the fingerprint and the planned trials, so that an interrupted run can
/// be resumed and checked) and again with the report.
///
/// # Errors
/// [`Error::Io`] naming the file.
#[cfg(feature = "sim")]
pub fn write_run_meta(dir: &Path, meta: &RunMeta) -> Result<()> {
    let run_path = dir.join(RUN_FILE);
    let run =
        serde_json::to_string_pretty(meta).map_err(|e| Error::invalid(&run_path, "run", e.to_string()))?;
    write_atomic(&run_path, run.as_bytes())
}

/// Reads `run.json` from `dir` when it exists (else an empty [`RunMeta`]: seed, threads and
/// machine unknown).
///
/// # Errors
/// [`Error::Io`] when it exists but cannot be read, [`Error::Invalid`] when it does not parse.
#[cfg(feature = "sim")]
pub fn read_run_meta(dir: &Path) -> Result<RunMeta> {
    let path = dir.join(RUN_FILE);
    if !path.exists() {
        return Ok(RunMeta::default());
    }
    let text = crate::error::read_text(&path)?;
    serde_json::from_str(&text).map_err(|e| {
        Error::invalid(
            &path,
            format!("line {}", e.line()),
            format!("a graspsim run.json: {e}"),
        )
    })
}

/// Rebuilds `summary.json`, `report.md` and the figures of `dir` from its `trials.csv` (and
/// `run.json` when present): what `graspsim report DIR` does. An incomplete last line of
/// `trials.csv` (a killed run) is left out and said on stderr; a trial with two rows is an
/// error. Returns the summary.
///
/// # Errors
/// [`Error::Io`] when `trials.csv` is missing or a file cannot be written; [`Error::Invalid`] when
/// `trials.csv` or `run.json` does not parse.
#[cfg(feature = "sim")]
pub fn rebuild_report(dir: &Path) -> Result<Summary> {
    rebuild_report_with(dir, false)
}

/// [`rebuild_report`], checking the rows against run.json first ([`completeness::check_rows`]):
/// a part of another experiment, a row beyond the plan or of another campaign is refused; so are
/// missing rows unless `partial`, which marks report.md's tables and figures `partial: k of n
/// trials` instead.
///
/// # Errors
/// As [`rebuild_report`], and as [`completeness::check_rows`].
#[cfg(feature = "sim")]
pub fn rebuild_report_with(dir: &Path, partial: bool) -> Result<Summary> {
    let path = crate::campaign::trials_path(dir);
    let trials = record::read_trials(&path)?;
    record::check_unique_trials(&path, &trials)?;
    if trials.dropped_bytes > 0 {
        // Said where the user sees it: the report leaves out a trial that was being written.
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "{}: dropped an incomplete last line ({} bytes, no final newline: a run killed while \
             writing it); its trial is not in the report",
            path.display(),
            trials.dropped_bytes
        );
    }
    let meta = read_run_meta(dir)?;
    let coverage = completeness::check_rows(&path, &dir.join(RUN_FILE), &trials.records, &meta, partial)?;
    if meta.fingerprint.is_none() {
        use std::io::Write as _;
        let _ = writeln!(
            std::io::stderr(),
            "{}: no fingerprint (written by an older graspsim): the rows' experiment is unknown",
            dir.join(RUN_FILE).display()
        );
    }
    let summary = write_report(dir, &trials.records, &meta)?;
    if !coverage.complete() {
        let report = dir.join(REPORT_FILE);
        let md = crate::error::read_text(&report)?;
        write_atomic(&report, completeness::mark_partial(&md, coverage).as_bytes())?;
    }
    Ok(summary)
}
