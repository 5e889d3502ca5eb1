//! Running a campaign: parallel, ordered, resumable.
//!
//! * Trials run on [`RunOptions::threads`] worker threads that take them from a shared counter in
//!   execution order ([`execution_order`]: scene by scene, in order of each scene's first trial),
//!   so the workers finish a scene before they start others and what a scene's trials share can
//!   be dropped when its last trial has started; the per-trial work is a closure (which makes its
//!   own simulation state per call), so the runner knows nothing of MuJoCo.
//! * The trials are a whole campaign or a part of it (a shard: [`crate::campaign::shard`]), with
//!   their campaign numbers, in increasing order.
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
//! * A trial still running after [`RunOptions::trial_timeout`] becomes a `time_limit` row; its
//!   worker is abandoned (left to finish, its result discarded) and a fresh worker takes its place,
//!   so a hung trial neither stops the campaign nor lowers its parallelism.
//! * Results are stored by trial index, never in completion order.

use crate::campaign::record::{self, TrialIdentity, TrialRecord};
use crate::campaign::spec::TrialSpec;
use crate::error::{Error, Result};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::cell::{Cell, RefCell};
use std::fs::{File, OpenOptions};
use std::io::IsTerminal;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, Once, mpsc};
use std::time::{Duration, Instant};

/// The file name of the trial table inside the output folder.
pub(crate) const TRIALS_FILE: &str = "trials.csv";

/// The most worker threads a campaign (or its sensing stage) starts, whatever `--threads` asks:
/// a trial holds a MuJoCo model and data (tens of MB) and 256 is well above the cores of any one
/// machine this runs on, while 100 000 threads would take minutes only to start.
pub(crate) const MAX_THREADS: usize = 256;

/// The worker threads to use for `work` items when `requested` were asked for (0: one per
/// logical CPU): never more than the work, never more than `MAX_THREADS`, at least 1.
pub fn worker_threads(requested: usize, work: usize) -> usize {
    let wanted = match requested {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    wanted.min(work).clamp(1, MAX_THREADS)
}

/// The lock file a run holds in its results directory (see [`DirLock`]).
pub(crate) const LOCK_FILE: &str = ".graspsim.lock";

/// An advisory lock on a results directory: one writer at a time. It is an exclusive `flock` on
/// `<dir>/.graspsim.lock`, which holds the process id of its holder; the lock lasts as long as
/// this value (and ends with the process, however it ends, so a killed run leaves no stale lock).
/// `graspsim campaign` (also with `--resume`), `graspsim report` and `graspsim baseline` (on the
/// run it copies and on the baseline folder) hold it for their whole run; taking it removes the
/// temporary files a killed writer left behind.
#[derive(Debug)]
pub struct DirLock {
    /// The open lock file; closing it releases the lock.
    _file: File,
    /// The lock file's path.
    pub path: PathBuf,
}

impl DirLock {
    /// Takes the lock on `dir` (which must exist), without waiting.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming the lock file and the holder's process id when another process
    /// (or another [`DirLock`] of this one) holds it; [`Error::Io`] when the lock file cannot be
    /// opened or written.
    pub fn acquire(dir: &Path) -> Result<DirLock> {
        use std::io::{Read, Seek, Write};
        use std::os::fd::AsRawFd;
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        // SAFETY: flock on a file descriptor this function owns; no memory is shared.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let err = std::io::Error::last_os_error();
            if err.raw_os_error() != Some(libc::EWOULDBLOCK) {
                return Err(Error::io(&path, err));
            }
            let mut holder = String::new();
            let _ = file.read_to_string(&mut holder);
            let holder = match holder.trim().parse::<u32>() {
                Ok(pid) => format!("process {pid}"),
                Err(_) => "another process".to_string(),
            };
            return Err(Error::invalid(
                &path,
                "lock",
                format!(
                    "no other graspsim writing into {}, but {holder} holds it (wait for it to end, or \
                     use another --out)",
                    dir.display()
                ),
            ));
        }
        file.set_len(0).map_err(|e| Error::io(&path, e))?;
        file.seek(std::io::SeekFrom::Start(0))
            .map_err(|e| Error::io(&path, e))?;
        writeln!(file, "{}", std::process::id()).map_err(|e| Error::io(&path, e))?;
        file.flush().map_err(|e| Error::io(&path, e))?;
        remove_stale_temporaries(dir);
        Ok(DirLock { _file: file, path })
    }
}

/// Removes the temporary files (`NAME.<pid>.tmp`, see `io::write_atomic`) that a killed writer
/// left in `dir` and `dir/figures`: whoever holds the lock is the only writer there, so no
/// other process is still writing them. Best effort: a file that cannot be removed stays.
fn remove_stale_temporaries(dir: &Path) {
    let own = format!(".{}.tmp", std::process::id());
    // `figures/` is the report's FIGURES_DIR (the report layer comes after this one).
    for d in [dir.to_path_buf(), dir.join("figures")] {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if is_pid_temporary(&name) && !name.ends_with(&own) && entry.path().is_file() {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

/// Whether `name` is `SOMETHING.<digits>.tmp`.
fn is_pid_temporary(name: &str) -> bool {
    name.strip_suffix(".tmp")
        .and_then(|stem| stem.rsplit_once('.'))
        .is_some_and(|(base, pid)| {
            !base.is_empty() && !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit())
        })
}

/// How to run a campaign.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    /// Worker threads; 0 means one per logical CPU. Default 0. Capped at the trials to run and at
    /// `MAX_THREADS` (see [`worker_threads`]).
    pub threads: usize,
    /// Keep the rows of an existing `trials.csv` and run only the missing trials. Default false:
    /// an existing file is replaced.
    pub resume: bool,
    /// Show a progress bar (only when stderr is a terminal) and report crashed and abandoned
    /// trials on stderr (one line each). Default false.
    pub progress: bool,
    /// A trial still running after this long (wall clock) is abandoned: it is recorded as
    /// `time_limit`, its worker is left to finish (its result is discarded) and a new worker takes
    /// its place. `None`: no limit. Default 300 s.
    pub trial_timeout: Option<Duration>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            threads: 0,
            resume: false,
            progress: false,
            trial_timeout: Some(Duration::from_secs(300)),
        }
    }
}

/// The per-trial work of a campaign: a trial in, its record out. Shared with the worker threads,
/// which may outlive [`run_campaign`] when a trial hangs, hence `'static`.
pub(crate) type TrialFn = dyn Fn(&TrialSpec) -> TrialRecord + Send + Sync + 'static;

/// The path of `trials.csv` in `out_dir`.
pub fn trials_path(out_dir: &Path) -> PathBuf {
    out_dir.join(TRIALS_FILE)
}

/// Runs `trials` (numbered in increasing order: all of [`crate::campaign::expand`]'s, or a shard of
/// them) with `run_trial`, writing `out_dir/trials.csv`; returns one record per trial, in trial
/// order.
///
/// # Errors
/// [`Error::Invalid`] when the trial numbers do not increase, when resuming from a `trials.csv` with
/// another header, unreadable rows, or rows of another campaign; [`Error::Io`] when the folder or
/// the file cannot be written or a worker thread cannot start.
///
/// # Examples
///
/// The paper's campaign (`scenes/paper.toml`) cut down to the laser grasp-point trials of its
/// first scene (two trials), run the way `graspsim campaign` runs it, with its report:
///
/// ```
/// use graspsim::campaign::trial_runner::TrialRunner;
/// use graspsim::campaign::{CampaignSpec, Modality, RunOptions, SectionSpec, TrialSpec};
/// use graspsim::campaign::{expand_checked, run_campaign};
/// use graspsim::report::{RunMeta, write_report};
/// use graspsim::world::Models;
/// use std::path::Path;
/// use std::sync::Arc;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper.toml");
/// let mut spec = CampaignSpec::load(&path)?;
/// spec.scenes.truncate(1); // paper/s01.toml: Dextro and Yippi
/// spec.points = Some(SectionSpec { modalities: vec![Modality::Laser], ..SectionSpec::default() });
/// spec.robot = None;
/// // The workers may outlive a hung trial, so the trial closure owns what it uses.
/// let models: &'static Models = Box::leak(Box::new(Models::load_default()?));
/// let trials = expand_checked(&spec, &path, models)?;
/// assert_eq!(trials.len(), 2);
///
/// let runner = Arc::new(TrialRunner::new(models, &trials));
/// let run_trial = Arc::new(move |t: &TrialSpec| runner.run(t));
/// let out = tempfile::tempdir()?;
/// let options = RunOptions { threads: 2, ..RunOptions::default() };
/// let records = run_campaign(&trials, run_trial, out.path(), &options)?;
/// assert_eq!(records.len(), 2); // in trial order, also written to out/trials.csv
/// assert!(graspsim::campaign::trials_path(out.path()).exists());
///
/// let summary = write_report(out.path(), &records, &RunMeta::new(&spec.name, spec.seed, 2, "doc"))?;
/// assert_eq!(summary.trials, 2);
/// let laser = summary.table2.overall.laser.expect("laser trials ran"); // a fraction 0..1
/// assert_eq!(laser, records.iter().filter(|r| r.points_ok).count() as f64 / 2.0);
/// assert!(out.path().join("report.md").exists() && out.path().join("summary.json").exists());
/// # Ok(())
/// # }
/// ```
pub fn run_campaign(
    trials: &[TrialSpec],
    run_trial: Arc<TrialFn>,
    out_dir: &Path,
    opts: &RunOptions,
) -> Result<Vec<TrialRecord>> {
    let path = trials_path(out_dir);
    if let Some(w) = trials.windows(2).find(|w| w[0].trial >= w[1].trial) {
        return Err(Error::invalid(
            &path,
            "trial",
            format!(
                "trials numbered in increasing order, but trial {} follows trial {}",
                w[1].trial, w[0].trial
            ),
        ));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| Error::io(out_dir, e))?;

    let mut slots: Vec<Option<TrialRecord>> = vec![None; trials.len()];
    if opts.resume && path.exists() {
        for (position, record) in resumable_rows(&path, trials)? {
            slots[position] = Some(record);
        }
    }
    // Start the file afresh with the kept rows (this also cuts off a truncated line). The
    // `gripper` column is there when a trial names a gripper, decided before any row exists.
    let with_gripper = trials.iter().any(|t| t.gripper.is_some());
    let kept: Vec<TrialRecord> = slots.iter().flatten().cloned().collect();
    record::write_trials_atomic_with(&path, &kept, with_gripper)?;

    let missing: Vec<usize> = (0..trials.len()).filter(|&i| slots[i].is_none()).collect();
    let todo = execution_order(trials, &missing);
    let file = OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|e| Error::io(&path, e))?;
    let mut writer = csv::WriterBuilder::new().has_headers(false).from_writer(file);
    let bar = progress_bar(todo.len() as u64, opts.progress);
    let report = |line: String| match (opts.progress, bar.is_hidden()) {
        (false, _) => {}
        (true, true) => {
            use std::io::Write as _;
            // A full or closed stderr loses the line, never the campaign.
            let _ = writeln!(std::io::stderr(), "{line}");
        }
        (true, false) => bar.println(line),
    };

    let threads = worker_threads(opts.threads, todo.len());
    let pool = WorkerPool::start(
        Arc::new(todo.iter().map(|&i| trials[i].clone()).collect()),
        run_trial,
        threads,
        out_dir,
    )?;
    // Rows are appended as trials end (completion order) by this thread alone; a trial past the
    // time limit is recorded as `time_limit` and its worker replaced.
    let mut done = 0;
    while done < todo.len() {
        let poll = opts.trial_timeout.map_or(Duration::from_millis(500), |t| {
            (t / 4).clamp(Duration::from_millis(5), Duration::from_millis(500))
        });
        let finished = match pool.results.recv_timeout(poll) {
            Ok(Finished { job, record, .. }) => {
                if !pool.take(job) {
                    continue; // already recorded as abandoned
                }
                Some((job, record))
            }
            Err(mpsc::RecvTimeoutError::Timeout) => None,
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(Error::io(
                    out_dir,
                    std::io::Error::other("every campaign worker stopped before the trials were done"),
                ));
            }
        };
        let mut ended: Vec<(usize, TrialRecord)> = finished.into_iter().collect();
        if let Some(limit) = opts.trial_timeout {
            for (job, ran_for) in pool.overdue(limit) {
                let spec = &trials[todo[job]];
                let record = abandoned(spec, ran_for);
                report(format!(
                    "{}: time_limit: {}",
                    TrialIdentity::of_spec(spec),
                    record.detail
                ));
                pool.replace_worker(out_dir)?;
                ended.push((job, record));
            }
        }
        for (job, record) in ended {
            let i = todo[job];
            if record.outcome == crate::exec::Outcome::Crashed {
                report(format!(
                    "{}: crashed: {}",
                    TrialIdentity::of_spec(&trials[i]),
                    record.detail
                ));
            }
            record::append_row(&mut writer, &path, &record, with_gripper)?;
            bar.inc(1);
            slots[i] = Some(record);
            done += 1;
        }
    }
    bar.finish_and_clear();
    drop(writer);
    drop(pool);

    let records: Vec<TrialRecord> = slots.into_iter().flatten().collect();
    record::write_trials_atomic_with(&path, &records, with_gripper)?;
    Ok(records)
}

/// The record of a trial abandoned after running for `ran_for`.
fn abandoned(spec: &TrialSpec, ran_for: Duration) -> TrialRecord {
    let mut record = TrialRecord::new(spec, crate::exec::Outcome::TimeLimit);
    record.detail = format!(
        "still running after {:.1} s of wall time: abandoned by the campaign",
        ran_for.as_secs_f64()
    );
    record.set_identity(spec);
    record.trial_ms = (ran_for.as_secs_f64() * 1e6).round() / 1e3;
    record.sanitized()
}

/// One trial's result from a worker.
struct Finished {
    job: usize,
    record: TrialRecord,
}

/// What the workers share: the jobs, the next job to take, and which worker runs which job since
/// when (`None` when idle or abandoned).
struct Shared {
    jobs: Arc<Vec<TrialSpec>>,
    next: AtomicUsize,
    running: Mutex<Vec<Option<(usize, Instant)>>>,
    /// Per job: true once recorded (by its worker's result or as abandoned).
    recorded: Mutex<Vec<bool>>,
}

/// Worker threads pulling jobs in order from a shared counter. Not a rayon pool: a worker stuck in
/// a hung trial must be left behind without blocking the campaign, which a scoped or pooled
/// thread cannot be.
struct WorkerPool {
    shared: Arc<Shared>,
    run_trial: Arc<TrialFn>,
    sender: mpsc::Sender<Finished>,
    results: mpsc::Receiver<Finished>,
}

impl WorkerPool {
    fn start(
        jobs: Arc<Vec<TrialSpec>>,
        run_trial: Arc<TrialFn>,
        threads: usize,
        out_dir: &Path,
    ) -> Result<Self> {
        let (sender, results) = mpsc::channel();
        let n = jobs.len();
        let pool = WorkerPool {
            shared: Arc::new(Shared {
                jobs,
                next: AtomicUsize::new(0),
                running: Mutex::new(Vec::new()),
                recorded: Mutex::new(vec![false; n]),
            }),
            run_trial,
            sender,
            results,
        };
        for _ in 0..threads {
            pool.replace_worker(out_dir)?;
        }
        Ok(pool)
    }

    /// Starts one more worker (at the start, or in place of an abandoned one).
    fn replace_worker(&self, out_dir: &Path) -> Result<()> {
        let slot = {
            let mut running = lock(&self.shared.running);
            running.push(None);
            running.len() - 1
        };
        let (shared, run_trial, sender) = (self.shared.clone(), self.run_trial.clone(), self.sender.clone());
        std::thread::Builder::new()
            .name(format!("trial-worker-{slot}"))
            .spawn(move || {
                loop {
                    let job = shared.next.fetch_add(1, Ordering::SeqCst);
                    let Some(spec) = shared.jobs.get(job) else {
                        return;
                    };
                    lock(&shared.running)[slot] = Some((job, Instant::now()));
                    let record = run_one(spec, run_trial.as_ref());
                    let mine = {
                        let mut running = lock(&shared.running);
                        let mine = running[slot].is_some_and(|(j, _)| j == job);
                        running[slot] = None;
                        mine
                    };
                    // An abandoned worker stops: another took its place.
                    if !mine || sender.send(Finished { job, record }).is_err() {
                        return;
                    }
                }
            })
            .map(|_| ())
            .map_err(|e| Error::io(out_dir, e))
    }

    /// Marks `job` as recorded; false when it already was (abandoned before it finished).
    fn take(&self, job: usize) -> bool {
        !std::mem::replace(&mut lock(&self.shared.recorded)[job], true)
    }

    /// The jobs running for longer than `limit`, with how long; each is marked recorded and its
    /// worker abandoned.
    fn overdue(&self, limit: Duration) -> Vec<(usize, Duration)> {
        let now = Instant::now();
        let mut running = lock(&self.shared.running);
        let mut recorded = lock(&self.shared.recorded);
        let mut out = Vec::new();
        for slot in running.iter_mut() {
            if let Some((job, since)) = *slot
                && now.duration_since(since) > limit
                && !recorded[job]
            {
                recorded[job] = true;
                *slot = None;
                out.push((job, now.duration_since(since)));
            }
        }
        out
    }
}

/// Locks a mutex, taking it back when another thread panicked while holding it (the data are
/// plain counters and flags, still valid).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The positions of `positions` (into `trials`) in the order the workers take them: grouped by
/// scene, the scenes in the order of their first trial among `positions`. A campaign's expansion
/// runs every scene's grasp-point trials before any robot trial; run in that order a scene's
/// clouds and plans would wait from its first grasp-point trial to its last robot trial, half the
/// campaign later. Scene by scene, at most about one scene per worker is in progress at a time.
///
/// Within a scene the trials are dealt in rounds, so that workers starting on a scene together
/// sense and plan different things instead of waiting for one another: round r holds the r-th
/// trial of every plan (scene, modality, repetition, planner, gripper), the first plan of every
/// acquisition (scene, modality, repetition) before the second, in the order the trials first
/// name them. The order changes nothing in the results: each record depends only on its trial,
/// and `trials.csv` is written in trial order at the end.
pub(crate) fn execution_order(trials: &[TrialSpec], positions: &[usize]) -> Vec<usize> {
    use std::collections::HashMap;
    type Acquisition<'t> = (&'t str, crate::sensor::Modality, u32);
    let mut scene_rank: HashMap<&str, usize> = HashMap::new();
    let mut acquisition_rank: HashMap<Acquisition<'_>, usize> = HashMap::new();
    let mut plans_of_acquisition: HashMap<Acquisition<'_>, usize> = HashMap::new();
    type Plan<'t> = (Acquisition<'t>, &'t str, Option<&'t str>);
    let mut plan_rank: HashMap<Plan<'_>, usize> = HashMap::new();
    let mut trials_of_plan: HashMap<Plan<'_>, usize> = HashMap::new();
    let mut keyed = Vec::with_capacity(positions.len());
    for &p in positions {
        let t = &trials[p];
        let next = scene_rank.len();
        let scene = *scene_rank.entry(t.scene_name.as_str()).or_insert(next);
        let acquisition = (t.scene_name.as_str(), t.modality, t.repetition);
        let next = acquisition_rank.len();
        let a_rank = *acquisition_rank.entry(acquisition).or_insert(next);
        let plan = (acquisition, t.planner.as_str(), t.gripper.as_deref());
        let p_rank = match plan_rank.get(&plan) {
            Some(&r) => r,
            None => {
                let n = plans_of_acquisition.entry(acquisition).or_insert(0);
                *n += 1;
                plan_rank.insert(plan, *n - 1);
                *n - 1
            }
        };
        let round = trials_of_plan.entry(plan).or_insert(0);
        *round += 1;
        keyed.push(((scene, *round - 1, p_rank, a_rank), p));
    }
    // Stable: equal keys (none here) would keep trial order.
    keyed.sort_by_key(|(key, _)| *key);
    keyed.into_iter().map(|(_, p)| p).collect()
}

/// The rows of an existing `trials.csv` that belong to `trials` (first row per trial kept), each
/// with its trial's position in `trials`.
fn resumable_rows(path: &Path, trials: &[TrialSpec]) -> Result<Vec<(usize, TrialRecord)>> {
    let text = crate::error::read_text(path)?;
    let file = record::parse_trials_with(path, &text, true)?;
    for (line, trial, outcome) in &file.unknown_outcomes {
        warn(&format!(
            "{}: line {line}: trial {trial} has the outcome `{outcome}`, which no finished trial has: \
             running it again",
            path.display()
        ));
    }
    let position: std::collections::HashMap<usize, usize> =
        trials.iter().enumerate().map(|(i, t)| (t.trial, i)).collect();
    let mut seen = vec![false; trials.len()];
    let mut rows = Vec::new();
    for (row, record) in file.records.into_iter().enumerate() {
        let found = record.identity();
        let Some(&at) = position.get(&found.trial) else {
            return Err(Error::invalid(
                path,
                format!("line {}", row + 2),
                format!(
                    "a row of this campaign (or shard) of {} trials, found {found}",
                    trials.len()
                ),
            ));
        };
        let spec = &trials[at];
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
        if let Some(column) = impossible_value(&record) {
            warn(&format!(
                "{}: line {}: trial {} has a non-finite `{column}`, which no finished trial has: \
                 running it again",
                path.display(),
                row + 2,
                found.trial
            ));
            continue;
        }
        if !std::mem::replace(&mut seen[at], true) {
            rows.push((at, record));
        }
    }
    Ok(rows)
}

/// The first column of `record` holding a value a finished trial cannot have: a measured value
/// that is not finite (the runner writes them finite or empty, [`TrialRecord::sanitized`]).
fn impossible_value(record: &TrialRecord) -> Option<&'static str> {
    let r = record;
    let measured = [
        ("centre_error_mm", r.centre_error_mm),
        ("axis_error_deg", r.axis_error_deg),
        ("height_offset_mm", r.height_offset_mm),
        ("face_offset_mm", r.face_offset_mm),
        ("p1_x", r.p1_x),
        ("p1_y", r.p1_y),
        ("p1_z", r.p1_z),
        ("p2_x", r.p2_x),
        ("p2_y", r.p2_y),
        ("p2_z", r.p2_z),
        ("width_m", r.width_m),
        ("roll_deg", r.roll_deg),
        ("lift_height_m", r.lift_height_m),
        ("sim_time_s", r.sim_time_s),
        ("calibration_error_mm", r.calibration_error_mm),
        ("calibration_error_deg", r.calibration_error_deg),
        ("calibration_shift_mm", r.calibration_shift_mm),
        ("icp_residual_mm", r.icp_residual_mm),
        ("icp_residual_deg", r.icp_residual_deg),
        ("filter_ms", r.filter_ms),
        ("smooth_ms", r.smooth_ms),
        ("mesh_ms", r.mesh_ms),
        ("segmentation_ms", r.segmentation_ms),
        ("grasp_points_ms", r.grasp_points_ms),
        ("grasp_angle_ms", r.grasp_angle_ms),
        ("plan_ms", r.plan_ms),
        ("sense_ms", r.sense_ms),
        ("exec_ms", r.exec_ms),
        ("mj_step_ms", r.mj_step_ms),
        ("trial_ms", Some(r.trial_ms)),
    ];
    measured
        .into_iter()
        .find(|(_, v)| v.is_some_and(|x| !x.is_finite()))
        .map(|(name, _)| name)
}

/// One line on stderr; a failed write is ignored (never a panic).
fn warn(line: &str) {
    use std::io::Write as _;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Runs one trial: times it, catches a panic, counts MuJoCo's warnings, fixes the identity
/// columns, sanitises (what a row of trials.csv is made by; `explain` re-creates rows with it).
pub(crate) fn run_one(spec: &TrialSpec, run_trial: &dyn Fn(&TrialSpec) -> TrialRecord) -> TrialRecord {
    install_quiet_panic_hook();
    LAST_PANIC.with(|l| l.borrow_mut().take());
    let start = Instant::now();
    IN_TRIAL.with(|f| f.set(true));
    let _ = crate::world::mjlog::take_warnings();
    let result = catch_unwind(AssertUnwindSafe(|| run_trial(spec)));
    let warnings = crate::world::mjlog::take_warnings();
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
    record.mj_warnings = Some(u32::try_from(warnings.len()).unwrap_or(u32::MAX));
    if let Some(first) = warnings.first() {
        let more = match warnings.len() {
            1 => String::new(),
            n => format!(" (and {} more)", n - 1),
        };
        let sep = if record.detail.is_empty() { "" } else { "; " };
        record.detail = format!("{}{sep}MuJoCo warning: {first}{more}", record.detail);
    }
    // Whole microseconds: more digits are noise.
    record.trial_ms = (elapsed_ms * 1e3).round() / 1e3;
    record.sanitized()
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

#[cfg(test)]
mod order_tests {
    use super::execution_order;
    use crate::campaign::spec::{SceneRef, TrialKind, TrialSpec};
    use crate::sensor::Modality;

    fn trial(
        i: usize,
        kind: TrialKind,
        scene: &str,
        object: &str,
        modality: Modality,
        planner: &str,
    ) -> TrialSpec {
        TrialSpec {
            trial: i,
            kind,
            scene: SceneRef::File(scene.into()),
            scene_name: scene.into(),
            object: object.into(),
            modality,
            planner: planner.into(),
            repetition: 0,
            seed: 0,
            exec_seed: 0,
            calibration_seed: 0,
            gripper: None,
        }
    }

    #[test]
    fn trials_run_scene_by_scene_and_a_scenes_acquisitions_side_by_side() {
        // The expansion's order: grasp points of both scenes (two modalities, two planners, one
        // object), then robot trials of both scenes (laser, paper).
        let mut trials = Vec::new();
        for scene in ["a", "b"] {
            for m in [Modality::Laser, Modality::Stereo] {
                for p in ["paper", "centroid_axis"] {
                    trials.push(trial(trials.len(), TrialKind::GraspPoints, scene, "X", m, p));
                }
            }
        }
        for scene in ["a", "b"] {
            trials.push(trial(
                trials.len(),
                TrialKind::Robot,
                scene,
                "X",
                Modality::Laser,
                "paper",
            ));
        }
        let all: Vec<usize> = (0..trials.len()).collect();
        let order = execution_order(&trials, &all);
        // Scene a: laser/paper, stereo/paper, laser/centroid, stereo/centroid, then the robot
        // trial (the second trial of laser/paper); then scene b likewise.
        assert_eq!(order, vec![0, 2, 1, 3, 8, 4, 6, 5, 7, 9]);
        // A subset (resumed) keeps the rule.
        assert_eq!(execution_order(&trials, &[1, 5, 8, 9]), vec![1, 8, 5, 9]);
    }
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
