//! The commands of a results folder: `graspsim campaign` (and its sensitivity studies and shards),
//! `merge`, `report`, `check` and `baseline`.

use anyhow::{Context, Result};
use graspsim::campaign::fingerprint::Fingerprint;
use std::path::Path;

/// The campaign's trial time limit from `--trial-timeout-s` (0: none).
///
/// # Errors
/// A negative or non-finite value, or one above [`graspsim::validate::MAX_DURATION_S`].
pub fn trial_timeout(seconds: f64) -> Result<Option<std::time::Duration>> {
    let limit = graspsim::validate::duration_s(seconds, false)
        .map_err(|e| anyhow::anyhow!("--trial-timeout-s: expected {e} (0: no limit)"))?;
    Ok((seconds > 0.0).then_some(limit))
}

/// What `graspsim campaign` was asked for besides the campaign file.
#[derive(Debug, Clone)]
pub struct CampaignArgs {
    /// `--models`: the models directory.
    pub models_dir: std::path::PathBuf,
    /// How the models directory was found (`world::shipped::ModelsSource::how`), for run.json.
    pub models_source: String,
    /// `--out` (default: `results/<campaign name>`).
    pub out: Option<std::path::PathBuf>,
    /// `--threads` (0 or none: all cores).
    pub threads: Option<usize>,
    /// `--seed`: replaces the campaign's seed.
    pub seed: Option<u64>,
    /// `--resume`.
    pub resume: bool,
    /// `--force`: replace the results of an earlier campaign in `--out` (without it, and without
    /// `--resume`, an existing `trials.csv` there is an error).
    pub force: bool,
    /// `--trial-timeout-s` as a duration (none: no limit).
    pub trial_timeout: Option<std::time::Duration>,
    /// `--set` overrides, in order.
    pub overrides: graspsim::overrides::Overrides,
    /// `--strict`: exit 1 when a planner fails loudly (see `graspsim::report::health`).
    pub strict: bool,
    /// `--shard K/N`: run only part K of N of the campaign (none: all of it).
    pub shard: Option<graspsim::campaign::Shard>,
    /// `--no-external`: refuse a campaign that names an external planner.
    pub no_external: bool,
}

/// One run of a campaign ready to go: its models (leaked once: the workers may outlive the call
/// when a trial hangs), its spec and its overrides.
struct PreparedRun {
    models: &'static graspsim::world::Models,
    spec: graspsim::campaign::CampaignSpec,
    overrides: graspsim::overrides::Overrides,
    /// The trials this run runs (all, or the shard's), expanded and checked against the models
    /// before any trial runs.
    trials: Vec<graspsim::campaign::TrialSpec>,
    /// The whole campaign's trial count.
    campaign_trials: usize,
    /// The whole campaign's `planned_trials` (every trial's identity hash in trial order; a
    /// shard records the campaign's, so that its rows and its merge are checked against them).
    campaign_planned: String,
    /// The scenes whose first robot trial gets its pictures: the campaign's first four (a shard
    /// draws those it holds, so merged shards hold the pictures a single run draws).
    figure_scenes: Vec<String>,
    /// The experiment this run is (written into run.json before the first trial).
    fingerprint: Fingerprint,
}

/// Loads the models and the campaign file with `overrides` applied (and `--seed`).
fn prepare_run(
    campaign_path: &Path,
    args: &CampaignArgs,
    overrides: graspsim::overrides::Overrides,
) -> Result<PreparedRun> {
    let models =
        graspsim::world::Models::load_with(&args.models_dir, &overrides).context("loading the models")?;
    let models: &'static graspsim::world::Models = Box::leak(Box::new(models));
    let mut spec = graspsim::campaign::CampaignSpec::load_with(campaign_path, &overrides)?;
    if let Some(s) = args.seed {
        spec.seed = s;
    }
    let all = graspsim::campaign::expand_checked(&spec, campaign_path, models)?;
    let mut figure_scenes: Vec<String> = Vec::new();
    for t in all
        .iter()
        .filter(|t| t.kind == graspsim::campaign::TrialKind::Robot)
    {
        if figure_scenes.len() < 4 && !figure_scenes.contains(&t.scene_name) {
            figure_scenes.push(t.scene_name.clone());
        }
    }
    let campaign_trials = all.len();
    let campaign_planned = graspsim::campaign::fingerprint::planned_trials(&all);
    let trials = match args.shard {
        Some(shard) => graspsim::campaign::shard::select(&all, shard),
        None => all,
    };
    let mut fingerprint =
        Fingerprint::of_campaign(campaign_path, &spec, &args.models_dir, &overrides.texts())?;
    fingerprint.models_source.clone_from(&args.models_source);
    Ok(PreparedRun {
        models,
        spec,
        overrides,
        trials,
        campaign_trials,
        campaign_planned,
        figure_scenes,
        fingerprint,
    })
}

/// Refuses `--no-external` with a campaign that names external planners; else says on stderr,
/// before any trial, every external program the campaign will start (resolved path, arguments).
fn announce_external(
    spec: &graspsim::campaign::CampaignSpec,
    campaign_path: &Path,
    no_external: bool,
) -> Result<()> {
    let external = spec.external_planners(campaign_path);
    if external.is_empty() {
        return Ok(());
    }
    if no_external {
        anyhow::bail!(
            "{}: field `planners`: --no-external: expected a campaign that starts no programs, found \
             external planners {}",
            campaign_path.display(),
            external
                .keys()
                .map(|k| format!("[planners.{k}]"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    for (name, e) in &external {
        say!(
            "external planner `{name}` will run: {} {}",
            e.resolved_program().display(),
            e.command[1..].join(" ")
        );
    }
    Ok(())
}

/// Refuses to resume in `out` unless its run.json records the same experiment as `now`.
fn check_resumable(out: &Path, now: &Fingerprint) -> Result<()> {
    use graspsim::campaign::fingerprint::{FingerprintMatch, compare};
    let run_path = out.join(graspsim::report::RUN_FILE);
    let meta = graspsim::report::read_run_meta(out)?;
    let Some(before) = &meta.fingerprint else {
        anyhow::bail!(
            "{}: field `fingerprint`: --resume: expected the fingerprint of the interrupted run \
             (the experiment is unknown: an older graspsim wrote this folder, or it has no run.json); \
             pass --force to start over",
            run_path.display()
        );
    };
    match compare(before, now) {
        FingerprintMatch::Same => Ok(()),
        m => anyhow::bail!(
            "{}: field `fingerprint`: --resume: expected the experiment of the interrupted run, found \
             {} (interrupted run vs this one); pass --force to start over",
            run_path.display(),
            m.describe()
        ),
    }
}

/// `graspsim campaign [--campaign FILE] [--out DIR] [--threads N] [--seed S] [--resume]
/// [--trial-timeout-s S] [--set KEY=VALUE ...]`. With a `[sensitivity]` section the campaign
/// runs once as it is (into the out dir) and once per parameter at its low and its high value
/// (into `runs/<slug>-low/` and `runs/<slug>-high/`), then writes `sensitivity.json`,
/// `sensitivity.csv`, `figures/sensitivity.png` and the section of `report.md`.
/// Returns exit code 1 under `--strict` when a planner of a run failed loudly, else success.
pub fn campaign(campaign_path: &Path, args: &CampaignArgs) -> Result<std::process::ExitCode> {
    let failing = run_campaign_file(campaign_path, args)?;
    Ok(if args.strict && failing {
        eprintln!("--strict: a planner failed in more than 1 of 10 of its trials (warning above): exit 1");
        std::process::ExitCode::from(1)
    } else {
        std::process::ExitCode::SUCCESS
    })
}

/// [`campaign`]'s work; returns whether a planner of any of its runs failed loudly.
fn run_campaign_file(campaign_path: &Path, args: &CampaignArgs) -> Result<bool> {
    use graspsim::report::sensitivity::{ParameterResult, RunRates, SENSITIVITY_JSON, Sensitivity};
    let base = prepare_run(campaign_path, args, args.overrides.clone())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from("results").join(&base.spec.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    // One writer per results directory, for the whole run (sensitivity runs included).
    let _lock = graspsim::campaign::runner::DirLock::acquire(&out)?;
    let existing = graspsim::campaign::trials_path(&out);
    if existing.exists() && !args.resume && !args.force {
        anyhow::bail!(
            "{}: a campaign's results are already there: pass --resume to complete that campaign, \
             or --force to replace its results",
            existing.display()
        );
    }
    if existing.exists() && args.resume {
        check_resumable(&out, &base.fingerprint)?;
    }
    announce_external(&base.spec, campaign_path, args.no_external)?;
    let stale = out.join(SENSITIVITY_JSON);
    if stale.exists() {
        // A study's results belong to the run that wrote them; this run replaces that one.
        std::fs::remove_file(&stale).with_context(|| format!("removing {}", stale.display()))?;
    }
    let Some(study) = base.spec.sensitivity.clone() else {
        let (_, failing) = run_once(&base, campaign_path, &out, args, true)?;
        return Ok(failing);
    };
    if args.shard.is_some() {
        anyhow::bail!(
            "{}: --shard: expected a campaign without a [sensitivity] section (a study's runs              are not sharded), found one",
            campaign_path.display()
        );
    }
    // Load every variant first, so a bad override fails before any trial runs.
    let mut variants = Vec::new();
    for p in &study.parameters {
        let mut sides = Vec::new();
        for (side, texts) in [("low", &p.low), ("high", &p.high)] {
            let own = graspsim::overrides::Overrides::parse(&texts.texts())?;
            let run = prepare_run(campaign_path, args, args.overrides.then(&own))
                .with_context(|| format!("sensitivity parameter {:?} ({side})", p.label))?;
            sides.push((format!("runs/{}-{side}", p.slug()), run));
        }
        variants.push((p, sides));
    }
    let total = 1 + 2 * variants.len();
    say!("sensitivity run 1/{total}: the base campaign");
    let (base_summary, mut failing) = run_once(&base, campaign_path, &out, args, true)?;
    let mut results = Vec::new();
    let mut i = 1;
    for (p, sides) in variants {
        let mut rates = Vec::new();
        for (dir, run) in sides {
            i += 1;
            say!(
                "sensitivity run {i}/{total}: {} with {}",
                p.label,
                run.overrides.texts().join(", ")
            );
            let (summary, failed) = run_once(&run, campaign_path, &out.join(&dir), args, false)?;
            failing |= failed;
            rates.push(RunRates::from_summary(&dir, run.overrides.texts(), &summary));
        }
        let high = rates.pop().context("a high run")?;
        let low = rates.pop().context("a low run")?;
        results.push(ParameterResult {
            label: p.label.clone(),
            slug: p.slug(),
            low,
            high,
        });
    }
    let sensitivity = Sensitivity {
        campaign: base.spec.name.clone(),
        base: RunRates::from_summary(".", base.overrides.texts(), &base_summary),
        parameters: results,
    };
    sensitivity.write(&out)?;
    // The base report again, now with the study's section.
    graspsim::report::rebuild_report(&out)?;
    say!(
        "wrote {}/{{sensitivity.json, sensitivity.csv, figures/sensitivity.png}} and the sensitivity section of report.md",
        out.display()
    );
    Ok(failing)
}

/// Runs one campaign into `out` and writes its report (and, with `trial_figures`, the pictures of
/// the first robot trials); prints each planner's outcomes and the warnings of failing planners
/// on stderr; returns its summary and whether a planner failed loudly.
fn run_once(
    run: &PreparedRun,
    campaign_path: &Path,
    out: &Path,
    args: &CampaignArgs,
    trial_figures: bool,
) -> Result<(graspsim::report::Summary, bool)> {
    use graspsim::campaign::trial_runner::TrialRunner;
    use graspsim::campaign::{RunOptions, run_campaign};
    let (models, spec, trials) = (run.models, &run.spec, &run.trials);
    let used_threads = graspsim::campaign::runner::worker_threads(args.threads.unwrap_or(0), trials.len());
    let threads = used_threads;
    let runner = std::sync::Arc::new(
        TrialRunner::new(models, trials)
            .with_judge(spec.judge.clone())
            .with_planner_variants(spec.planner_variants())
            .with_external_planners(spec.external_planners(campaign_path))?,
    );
    let run_trial = {
        let runner = runner.clone();
        std::sync::Arc::new(move |t: &graspsim::campaign::TrialSpec| runner.run(t))
    };
    let trials_csv = graspsim::campaign::trials_path(out);
    let resuming = args.resume && trials_csv.exists();
    if resuming {
        check_resumable(out, &run.fingerprint)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let mut meta = graspsim::report::RunMeta::new(&spec.name, spec.seed, used_threads, &command);
    meta.explanations = spec.notes.clone();
    meta.overrides = run.overrides.texts();
    let campaign_text =
        std::fs::read(campaign_path).with_context(|| format!("reading {}", campaign_path.display()))?;
    meta.campaign_hash = Some(graspsim::report::campaign_hash(&campaign_text, &meta.overrides));
    meta.trial_count = Some(run.campaign_trials as u64);
    if let Some(shard) = args.shard {
        meta.shard = Some(shard.to_string());
        meta.shard_trials = Some(trials.len() as u64);
    }
    meta.placement = spec.random.as_ref().map(|r| r.distribution());
    meta.fingerprint = Some(run.fingerprint.clone());
    meta.planned_trials = Some(run.campaign_planned.clone());
    // This run is one more part of the folder's rows (a resume keeps the earlier parts).
    if resuming {
        meta.parts = graspsim::report::read_run_meta(out)?.parts;
    }
    meta.parts.push(run.fingerprint.clone());
    // Before the first trial: an interrupted run can be resumed and its rows checked.
    graspsim::report::write_run_meta(out, &meta)?;
    let started = std::time::Instant::now();
    match args.shard {
        Some(shard) => say!(
            "shard {shard}: {} of the campaign's {} trials on {used_threads} threads",
            trials.len(),
            run.campaign_trials
        ),
        None => say!("{} trials on {used_threads} threads", trials.len()),
    }
    // No sensing ahead of the trials: each scene's clouds and plans are made by its first trials
    // and dropped after its last (memory bounded by the scenes in progress, not the campaign).
    let records = run_campaign(
        trials,
        run_trial,
        out,
        &RunOptions {
            threads,
            resume: args.resume,
            progress: true,
            trial_timeout: args.trial_timeout,
        },
    )?;
    let wall_s = started.elapsed().as_secs_f64();
    meta.judge_ranges = runner.judge_ranges();
    let summary = graspsim::report::write_report(out, &records, &meta)?;
    // Pictures people want to see, for the first robot trial of each of the campaign's first
    // scenes (those of them in this shard).
    let mut drawn = std::collections::BTreeSet::new();
    for t in trials.iter().filter(|t| {
        trial_figures
            && t.kind == graspsim::campaign::TrialKind::Robot
            && run.figure_scenes.contains(&t.scene_name)
    }) {
        if !drawn.insert(t.scene_name.clone()) {
            continue;
        }
        let stem = format!("{}_{}_{}", t.scene_name.replace('/', "_"), t.modality, t.planner);
        match runner.draw_trial_figures(t, &out.join("figures"), &stem) {
            Ok(figures) => {
                if let Some(why) = figures.skipped {
                    say!("figures of trial {} ({stem}): {why}", t.trial);
                }
            }
            Err(e) => say!("figures of trial {} ({stem}): {e}", t.trial),
        }
    }
    say!(
        "{} trials in {wall_s:.1} s on {used_threads} threads; wrote {}/{{trials.csv, summary.json, report.md, figures/}}",
        summary.trials,
        out.display()
    );
    let failing = print_planner_health(&records);
    Ok((summary, failing))
}

/// Each planner's outcomes on stderr, then a `warning:` line per failing planner; whether one
/// failed.
fn print_planner_health(records: &[graspsim::campaign::TrialRecord]) -> bool {
    use graspsim::report::health::planner_health;
    let health = planner_health(records);
    for h in &health {
        eprintln!("{}", h.summary_line());
    }
    let mut failing = false;
    for w in health.iter().filter_map(|h| h.warning()) {
        eprintln!("warning: {w}");
        failing = true;
    }
    failing
}

/// `graspsim merge OUT SHARD_DIR... [--force]`: the shards of one campaign into one results
/// folder (see `graspsim::report::merge`), holding OUT's lock as `campaign` does.
pub fn merge(out: &Path, shards: &[std::path::PathBuf], force: bool) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let _lock = graspsim::campaign::runner::DirLock::acquire(out)?;
    let existing = graspsim::campaign::trials_path(out);
    if existing.exists() && !force {
        anyhow::bail!(
            "{}: results are already there: pass --force to replace them with the merge",
            existing.display()
        );
    }
    let started = std::time::Instant::now();
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let merged = graspsim::report::merge::merge(out, shards, &command)?;
    eprintln!(
        "merged {} shards ({} trials) into {}/{{trials.csv, summary.json, report.md, run.json, figures/}} in {:.2} s",
        merged.shards.len(),
        merged.summary.trials,
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `graspsim report DIR [--partial]`.
pub fn report(dir: &Path, partial: bool) -> Result<()> {
    if !dir.is_dir() {
        anyhow::bail!(
            "{}: expected a results directory (holding trials.csv)",
            dir.display()
        );
    }
    let _lock = graspsim::campaign::runner::DirLock::acquire(dir)?;
    let summary = graspsim::report::rebuild_report_with(dir, partial)?;
    say!(
        "rebuilt {}/report.md from {} trials",
        dir.display(),
        summary.trials
    );
    Ok(())
}

/// `graspsim check DIR --baseline BASE [--exact]`: BASE is a results directory or its
/// summary.json. Prints the changed trials and every rate's comparison; exit 1 when a rate fails.
///
/// The first line says which experiments are compared (run.json's fingerprints): the same
/// experiment (also under another build of graspsim: what the check is for), the same campaign
/// under another configuration, or different campaigns. The last two are refused (exit 2, naming
/// the part) unless `across`; a side without a fingerprint is compared with a warning.
pub fn check(dir: &Path, baseline: &Path, exact: bool, across: bool) -> Result<std::process::ExitCode> {
    use graspsim::campaign::fingerprint::{FingerprintMatch, compare_optional};
    use graspsim::report::check::{Mode, Run, check, render_text};
    let current = Run::load(dir)?;
    let base = Run::load(baseline)?;
    let relation = compare_optional(
        current.meta.fingerprint.as_ref(),
        &dir.display().to_string(),
        base.meta.fingerprint.as_ref(),
        &baseline.display().to_string(),
    );
    let refused = matches!(
        relation,
        FingerprintMatch::SameCampaignOtherConfiguration(_) | FingerprintMatch::DifferentCampaigns(_)
    );
    if refused && !across {
        anyhow::bail!(
            "{}: field `fingerprint`: expected the experiment of the baseline {}, found {} (this run vs \
             the baseline); pass --across to compare them by counts anyway",
            dir.join(graspsim::report::RUN_FILE).display(),
            baseline.display(),
            relation.describe()
        );
    }
    if let FingerprintMatch::Unknown(why) = &relation {
        say!("graspsim: warning: {why}: the experiments cannot be compared; checking as before");
    }
    let mode = if exact { Mode::Exact } else { Mode::Default };
    let result = check(&current, &base, mode)?;
    super::stdout(&format!("{}\n{}", relation.describe(), render_text(&result)))?;
    Ok(if result.passed() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}

/// `graspsim baseline DIR --reason TEXT [--out results/baseline]`: accepts the run in DIR as the
/// baseline on purpose: copies its trials.csv, summary.json, report.md and figures/ into `out` and
/// writes its run.json there with `baseline_reason` set. Other files in `out` are left as they are.
///
/// Both folders are locked for the copy (no campaign may be writing either). A baseline already
/// in `out` of another experiment (another campaign or configuration; run.json's fingerprints)
/// is replaced only with `force`; one without a fingerprint is replaced with a warning.
pub fn baseline(dir: &Path, reason: &str, out: &Path, force: bool) -> Result<()> {
    use graspsim::campaign::fingerprint::{FingerprintMatch, compare_optional};
    if reason.trim().is_empty() {
        anyhow::bail!("--reason: expected why this run becomes the baseline, found an empty text");
    }
    if !dir.is_dir() {
        anyhow::bail!(
            "{}: expected a results directory (holding trials.csv)",
            dir.display()
        );
    }
    let _read_lock = graspsim::campaign::runner::DirLock::acquire(dir)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let same_dir = std::fs::canonicalize(dir).ok() == std::fs::canonicalize(out).ok();
    let _write_lock = match same_dir {
        true => None,
        false => Some(graspsim::campaign::runner::DirLock::acquire(out)?),
    };
    // Only a consistent run becomes a baseline.
    let run = graspsim::report::check::Run::load(dir)?;
    graspsim::report::check::validate(&run.summary, &run.summary_path)?;
    if run.records.is_none() {
        anyhow::bail!("{}: a results directory with trials.csv", dir.display());
    }
    if out.join(graspsim::report::RUN_FILE).exists() && !same_dir {
        let old = graspsim::report::read_run_meta(out)?;
        let relation = compare_optional(
            run.meta.fingerprint.as_ref(),
            &dir.display().to_string(),
            old.fingerprint.as_ref(),
            &out.display().to_string(),
        );
        match relation {
            FingerprintMatch::SameCampaignOtherConfiguration(_) | FingerprintMatch::DifferentCampaigns(_)
                if !force =>
            {
                anyhow::bail!(
                    "{}: field `fingerprint`: expected a run of the baseline's experiment, found {} \
                     (the run vs the baseline in {}); pass --force to replace that baseline",
                    dir.join(graspsim::report::RUN_FILE).display(),
                    relation.describe(),
                    out.display()
                );
            }
            FingerprintMatch::Unknown(why) => {
                say!("graspsim: warning: {why}: replacing the baseline without comparing experiments")
            }
            _ => {}
        }
    }
    for name in ["trials.csv", "summary.json", "report.md"] {
        let from = dir.join(name);
        if from.exists() {
            std::fs::copy(&from, out.join(name)).with_context(|| format!("copying {}", from.display()))?;
        }
    }
    let figures = dir.join(graspsim::report::FIGURES_DIR);
    if figures.is_dir() {
        let to = out.join(graspsim::report::FIGURES_DIR);
        std::fs::create_dir_all(&to).with_context(|| format!("creating {}", to.display()))?;
        for entry in std::fs::read_dir(&figures).with_context(|| format!("reading {}", figures.display()))? {
            let path = entry?.path();
            if path.is_file()
                && let Some(name) = path.file_name()
            {
                std::fs::copy(&path, to.join(name)).with_context(|| format!("copying {}", path.display()))?;
            }
        }
    }
    let mut meta = run.meta;
    meta.baseline_reason = Some(reason.to_string());
    graspsim::report::write_run_meta(out, &meta)?;
    say!(
        "accepted {} as the baseline in {} ({} trials): {reason}",
        dir.display(),
        out.display(),
        run.summary.trials
    );
    Ok(())
}
