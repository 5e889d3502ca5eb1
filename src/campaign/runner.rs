//! Running a campaign: parallel, ordered, resumable.
//!
//! * Trials run on a rayon pool of [`RunOptions::threads`] workers; the per-trial work is a
//!   closure (which makes its own simulation state per call), so the runner knows nothing of
//!   MuJoCo.
//! * Each finished trial is appended to `trials.csv` and flushed at once (completion order, the
//!   header written once), so a killed campaign loses only the trials in flight.
//! * At the end `trials.csv` is rewritten in trial order (temporary file, then rename): the same
//!   seed gives the same file for any thread count, timing columns aside.
//! * With [`RunOptions::resume`], the rows of an existing `trials.csv` are kept (an incomplete
//!   last line from a kill is dropped) and only the missing trials run; a row whose identity does
//!   not match the trial of that index means the file belongs to another campaign: an error.
//! * A trial closure that panics gives a `crashed` row ([`TrialRecord::crashed`], the panic message
//!   and location in `detail`) and the campaign goes on. The default panic hook's report is
//!   suppressed for panics inside trial closures only.
//! * The runner owns `trial_ms` (wall clock around the closure) and the identity columns (taken
//!   from the [`TrialSpec`], whatever the closure put there).
//! * Results are collected by index (rayon's ordered `collect`), never in completion order.

use crate::campaign::record::{self, TrialIdentity, TrialRecord};
use crate::campaign::spec::TrialSpec;
use crate::error::{Error, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::cell::{Cell, RefCell};
use std::fs::{File, OpenOptions};
use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, Once};
use std::time::Instant;

/// The file name of the trial table inside the output folder.
pub const TRIALS_FILE: &str = "trials.csv";

/// How to run a campaign.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Worker threads; 0 means one per logical CPU (rayon's default). Default 0.
    pub threads: usize,
    /// Keep the rows of an existing `trials.csv` and run only the missing trials. Default false:
    /// an existing file is replaced.
    pub resume: bool,
    /// Show a progress bar (only when stderr is a terminal) and report crashed trials on stderr
    /// (one line each). Default false.
    pub progress: bool,
}

/// The path of `trials.csv` in `out_dir`.
pub fn trials_path(out_dir: &Path) -> PathBuf {
    out_dir.join(TRIALS_FILE)
}

/// Runs `trials` (which must be numbered 0..n in order, as [`crate::campaign::expand`] makes them)
/// with `run_trial`, writing `out_dir/trials.csv`; returns one record per trial, in trial order.
///
/// # Errors
/// [`Error::Invalid`] when the trial numbers are not 0..n, when resuming from a `trials.csv` with
/// another header, unreadable rows, or rows of another campaign; [`Error::Io`] when the folder or
/// the file cannot be written or the thread pool cannot start.
pub fn run_campaign(
    trials: &[TrialSpec],
    run_trial: &(dyn Fn(&TrialSpec) -> TrialRecord + Sync),
    out_dir: &Path,
    opts: &RunOptions,
) -> Result<Vec<TrialRecord>> {
    let path = trials_path(out_dir);
    if let Some((i, t)) = trials.iter().enumerate().find(|(i, t)| t.trial != *i) {
        return Err(Error::invalid(
            &path,
            "trial",
            format!(
                "trials numbered 0..{} in order, but position {i} holds trial {}",
                trials.len(),
                t.trial
            ),
        ));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;

    let mut slots: Vec<Option<TrialRecord>> = vec![None; trials.len()];
    if opts.resume && path.exists() {
        for record in resumable_rows(&path, trials)? {
            let index = record.trial;
            slots[index] = Some(record);
        }
    }
    // Start the file afresh with the kept rows (this also cuts off a truncated line).
    let kept: Vec<TrialRecord> = slots.iter().flatten().cloned().collect();
    record::write_trials_atomic(&path, &kept)?;

    let todo: Vec<usize> = (0..trials.len()).filter(|&i| slots[i].is_none()).collect();
    let file = OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    let writer = Mutex::new(csv::WriterBuilder::new().has_headers(false).from_writer(file));
    let bar = progress_bar(todo.len() as u64, opts.progress);

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| Error::io(out_dir, std::io::Error::other(e)))?;
    let fresh: Vec<Result<TrialRecord>> = pool.install(|| {
        todo.par_iter()
            .map(|&i| {
                let record = run_one(&trials[i], run_trial);
                if record.outcome == crate::exec::Outcome::Crashed && opts.progress {
                    let line = format!(
                        "{}: crashed: {}",
                        TrialIdentity::of_spec(&trials[i]),
                        record.detail
                    );
                    if bar.is_hidden() {
                        eprintln!("{line}")
                    } else {
                        bar.println(line)
                    }
                }
                append_row(&writer, &path, &record)?;
                bar.inc(1);
                Ok(record)
            })
            .collect()
    });
    bar.finish_and_clear();
    drop(writer);

    for (&i, record) in todo.iter().zip(fresh) {
        slots[i] = Some(record?);
    }
    let records: Vec<TrialRecord> = slots.into_iter().flatten().collect();
    record::write_trials_atomic(&path, &records)?;
    Ok(records)
}

/// The rows of an existing `trials.csv` that belong to `trials` (first row per trial kept).
fn resumable_rows(path: &Path, trials: &[TrialSpec]) -> Result<Vec<TrialRecord>> {
    let file = record::read_trials(path)?;
    let mut seen = vec![false; trials.len()];
    let mut rows = Vec::new();
    for (row, record) in file.records.into_iter().enumerate() {
        let found = record.identity();
        let Some(spec) = trials.get(found.trial) else {
            return Err(Error::invalid(
                path,
                format!("line {}", row + 2),
                format!("a row of this campaign of {} trials, found {found}", trials.len()),
            ));
        };
        let expected = TrialIdentity::of_spec(spec);
        if expected != found {
            return Err(Error::invalid(
                path,
                format!("line {}", row + 2),
                format!(
                    "a row of this campaign ({expected}), found {found}: the file belongs to another campaign"
                ),
            ));
        }
        if !std::mem::replace(&mut seen[found.trial], true) {
            rows.push(record);
        }
    }
    Ok(rows)
}

/// Runs one trial: times it, catches a panic, fixes the identity columns, sanitises.
fn run_one(spec: &TrialSpec, run_trial: &(dyn Fn(&TrialSpec) -> TrialRecord + Sync)) -> TrialRecord {
    install_quiet_panic_hook();
    LAST_PANIC.with(|l| l.borrow_mut().take());
    let start = Instant::now();
    IN_TRIAL.with(|f| f.set(true));
    let result = catch_unwind(AssertUnwindSafe(|| run_trial(spec)));
    IN_TRIAL.with(|f| f.set(false));
    let elapsed_ms = start.elapsed().as_secs_f64() * 1e3;
    let mut record = match result {
        Ok(record) => record,
        Err(payload) => {
            let message = LAST_PANIC
                .with(|l| l.borrow_mut().take())
                .unwrap_or_else(|| format!("panicked: {}", payload_text(payload.as_ref())));
            TrialRecord::crashed(spec, &message)
        }
    };
    record.set_identity(spec);
    // Whole microseconds: more digits are noise.
    record.trial_ms = (elapsed_ms * 1e3).round() / 1e3;
    record.sanitized()
}

/// Appends one row and flushes it to the file.
fn append_row(writer: &Mutex<csv::Writer<File>>, path: &Path, record: &TrialRecord) -> Result<()> {
    // A poisoned lock only means another worker panicked while holding it; the writer is still
    // usable (rows are written whole or the error is reported), so take it back.
    let mut w = writer.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    w.serialize(record)
        .map_err(|e| Error::invalid(path, format!("trial {}", record.trial), e.to_string()))?;
    w.flush().map_err(|e| Error::io(path, e))
}

/// A progress bar on stderr when `wanted` and stderr is a terminal, else a hidden one.
fn progress_bar(len: u64, wanted: bool) -> ProgressBar {
    if !wanted || !std::io::stderr().is_terminal() {
        return ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template("{bar:40} {pos}/{len} trials  {elapsed_precise} (eta {eta})")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    ProgressBar::new(len).with_style(style)
}

thread_local! {
    /// True while this thread runs a trial closure.
    static IN_TRIAL: Cell<bool> = const { Cell::new(false) };
    /// The last panic report of a trial closure on this thread.
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

static HOOK: Once = Once::new();

/// Installs (once per process) a panic hook that records panics inside trial closures as a short
/// message instead of printing them, and passes every other panic to the previous hook.
fn install_quiet_panic_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if IN_TRIAL.with(|f| f.get()) {
                let text = info.payload_as_str().unwrap_or("non-text panic payload");
                let message = match info.location() {
                    Some(l) => format!("panicked at {}:{}: {text}", l.file(), l.line()),
                    None => format!("panicked: {text}"),
                };
                LAST_PANIC.with(|l| *l.borrow_mut() = Some(message));
            } else {
                previous(info);
            }
        }));
    });
}

/// The text of a panic payload.
fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-text panic payload".into()
    }
}
