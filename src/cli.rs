//! The subcommands' work: thin wrappers that read files, call the library and write results.

use anyhow::{Context, Result};
use graspsim::world::{Models, Scene};
use std::path::Path;

/// `graspsim scene FILE --mjcf OUT.xml`: the scene as MuJoCo XML with its assets beside it.
pub fn scene(models: &Models, file: &Path, mjcf_out: &Path) -> Result<()> {
    let scene = Scene::load(file, &models.library, &models.world)?;
    let mjcf = models.scene_mjcf(&scene)?;
    // Check that MuJoCo accepts what we write before writing it.
    graspsim::world::load_mjcf(&mjcf).with_context(|| format!("compiling {}", file.display()))?;
    let dir = mjcf_out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(mjcf_out, &mjcf.xml).with_context(|| format!("writing {}", mjcf_out.display()))?;
    for (name, bytes) in &mjcf.assets {
        let path = dir.join(name);
        std::fs::write(&path, bytes).with_context(|| format!("writing {}", path.display()))?;
    }
    eprintln!(
        "wrote {} ({} objects, {} assets)",
        mjcf_out.display(),
        scene.objects.len(),
        mjcf.assets.len()
    );
    Ok(())
}

/// `graspsim scan SCENE --sensor S --out CLOUD [--images DIR] [--seed S] [--labels LABELS.pcd]`.
pub fn scan(
    models: &Models,
    file: &Path,
    sensor_name: &str,
    out: &Path,
    images: Option<&Path>,
    seed: u64,
    labels: Option<&Path>,
) -> Result<()> {
    use graspsim::sensor::Modality;
    use graspsim::sensor::acquire::{SensorSettings, acquire, lab_stereo};
    let modality = Modality::parse(sensor_name)
        .with_context(|| format!("--sensor: expected laser, stereo or both, found `{sensor_name}`"))?;
    // Fail on a bad output name before the work.
    let encoding = graspsim::io::Encoding::Binary;
    graspsim::io::CloudFormat::from_path(out)?;
    if let Some(path) = labels
        && graspsim::io::CloudFormat::from_path(path)? != graspsim::io::CloudFormat::Pcd
    {
        return Err(
            graspsim::Error::invalid(path, "--labels", "a .pcd file (PCD carries the label field)").into(),
        );
    }
    let scene = Scene::load(file, &models.library, &models.world)?;
    let compiled = models.compile(&scene)?;
    let settings = SensorSettings::default();
    let home = graspsim::exec::robot_trial::TrialSettings::default().home_q;
    let mut data =
        graspsim::exec::settle::settled_data(&compiled.model, &home, 0.3).map_err(|e| anyhow::anyhow!(e))?;
    let mut stereo = lab_stereo(models, &settings)?;
    // The calibration error a campaign with seed `seed` draws for this scene's repetition 0.
    let calibration_seed = graspsim::campaign::seed::calibration_seed(seed, &scene.name, 0);
    let calibration = models.world.draw_calibration_error(calibration_seed);
    let acq = acquire(
        models,
        &compiled,
        &mut data,
        modality,
        seed,
        &calibration,
        &settings,
        &mut stereo,
        images.is_some(),
    )?;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    graspsim::io::write_cloud(out, &acq.cloud, encoding)?;
    let mut labels_meta = None;
    if let Some(path) = labels {
        let intrinsics = models.stereo_rig()?.intrinsics;
        let point_labels =
            graspsim::sensor::ground_truth::point_labels(&acq, &compiled, &mut data, &intrinsics)
                .map_err(|e| anyhow::anyhow!("ground-truth labels: {e}"))?;
        if let Some(dir) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        graspsim::io::write_labelled_cloud(path, &acq.cloud, &point_labels)?;
        let mut points_per_label = std::collections::BTreeMap::<u32, usize>::new();
        for &l in &point_labels {
            *points_per_label.entry(l).or_default() += 1;
        }
        labels_meta = Some(serde_json::json!({
            "file": path.display().to_string(),
            "convention": "0 nothing (no surface, laser mixed pixel or outlier, robot), 1 table, 2.. the objects in scene order",
            "objects": scene.instance_names(),
            "points_per_label": points_per_label,
        }));
        eprintln!(
            "wrote {} (labels: 0 nothing, 1 table, 2..{} the objects {})",
            path.display(),
            1 + scene.objects.len(),
            scene.instance_names().join(", ")
        );
    }
    let mut meta = serde_json::json!({
        "sensor": modality.as_str(),
        "n_points": acq.cloud.len(),
        "scene": file.display().to_string(),
        "scene_name": scene.name,
        "seed": seed,
        "sense_ms": acq.sense_ms,
        "frame": "world (z up, metres, table top at z = 0)",
    });
    if let Some(l) = &acq.laser {
        meta["laser"] = serde_json::to_value(l)?;
    }
    if let Some(s) = &acq.stereo {
        meta["stereo"] = serde_json::json!({
            "valid_fraction": s.quality.valid_fraction,
            "depth_error_mm_median": s.quality.depth_error_mm_median,
            "depth_error_mm_p95": s.quality.depth_error_mm_p95,
            "object_pixels": s.quality.pixels,
            "n_points": s.n_points,
        });
    }
    if let (Some(c), Some(a)) = (&acq.calibration, &acq.stereo_frame_error) {
        meta["calibration"] = serde_json::json!({
            "seed": calibration_seed,
            "component": c.component,
            "translation_mm": c.translation_mm,
            "rotation_deg": c.rotation_deg,
            "error_mm": c.translation_norm_mm(),
            "error_deg": c.rotation_angle_deg(),
            "shift_mm": a.translation.vector.norm() * 1e3,
            "frame": "rig frame (E: triangulation believes the rig at T·E); shift_mm: |A·0| at the table centre, A = T·E·T⁻¹",
        });
        meta["stereo_frame_error"] = frame_json(a);
    }
    meta["cloud_frame_error"] = frame_json(&acq.cloud_frame_error);
    if let Some(l) = labels_meta {
        meta["labels"] = l;
    }
    if let Some(i) = &acq.icp {
        meta["icp"] = serde_json::to_value(i)?;
    }
    let json_path = out.with_extension("json");
    std::fs::write(&json_path, serde_json::to_string_pretty(&meta)?)
        .with_context(|| format!("writing {}", json_path.display()))?;
    if let (Some(dir), Some(img)) = (images, &acq.images) {
        graspsim::report::scan_images::write_scan_images(dir, img)?;
    }
    eprintln!(
        "wrote {} ({} points) and {}",
        out.display(),
        acq.cloud.len(),
        json_path.display()
    );
    Ok(())
}

/// A world-frame rigid motion as JSON: translation (mm) and rotation vector (degrees).
fn frame_json(f: &graspsim::math::Iso3) -> serde_json::Value {
    let t = f.translation.vector * 1e3;
    let r = f.rotation.scaled_axis().map(f64::to_degrees);
    serde_json::json!({
        "translation_mm": [t.x, t.y, t.z],
        "rotation_vector_deg": [r.x, r.y, r.z],
    })
}

/// `graspsim plan CLOUD [--gripper G] [--out PLAN.json] [--figure PLAN.png] [--planner P]
/// [--labels LABELS.pcd]`; `P` is a built-in planner's name or `exec:PROGRAM ARGS...`, an external
/// planner run once through the protocol of `docs/planner-protocol.md` (each reply waited for
/// `timeout_s`). `--labels` (built-in planners only) writes one label per point of CLOUD as
/// stored (0 removed or invalid, 1 table, 2.. the plan's objects in order).
#[allow(clippy::too_many_arguments)] // one argument per option of `graspsim plan`
pub fn plan(
    cloud_path: &Path,
    gripper_path: &Path,
    out: Option<&Path>,
    figure: Option<&Path>,
    planner: &str,
    timeout_s: f64,
    labels: Option<&Path>,
    planner_settings: &[String],
) -> Result<()> {
    use graspsim::grasp::external::{ExternalPlanner, ExternalSpec, PlanContext, exec_command};
    let mut keys = Vec::new();
    for text in planner_settings {
        let Some((key, value)) = text.split_once('=') else {
            anyhow::bail!("--planner-setting: expected KEY=VALUE, found `{text}`");
        };
        let value = value.trim();
        // A TOML value; text that is not one is a string (as `--set`).
        let value = format!("v = {value}")
            .parse::<toml::Table>()
            .ok()
            .and_then(|t| t.get("v").cloned())
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        keys.push((key.trim().to_string(), value));
    }
    if !keys.is_empty() && exec_command(planner).is_some() {
        anyhow::bail!(
            "--planner-setting: the settings of a built-in planner; an external planner (exec:) has its own"
        );
    }
    let settings = PlannerSettings::default()
        .with_dotted(&keys)
        .map_err(|(key, expected)| anyhow::anyhow!("--planner-setting {key}: expected {expected}"))?;
    use graspsim::grasp::planner::{PLANNER_NAMES, PlannerSettings, plan_to_json, planner_by_name};
    let gripper = graspsim::grasp::GripperSpec::load(gripper_path)?;
    if let Some(path) = labels {
        if exec_command(planner).is_some() {
            anyhow::bail!("--labels: an external planner (exec:) does not report its segmentation");
        }
        // Fail on a bad output name before the work.
        if graspsim::io::CloudFormat::from_path(path)? != graspsim::io::CloudFormat::Pcd {
            anyhow::bail!(
                "--labels {}: expected a .pcd file (a PCD `label` field)",
                path.display()
            );
        }
    }
    // With --labels every point of the file is kept in place for the labels file; the planner
    // gets the finite points, as without it.
    let stored = match labels {
        Some(_) => Some(graspsim::io::read_cloud_as_stored(cloud_path)?),
        None => None,
    };
    let cloud = match &stored {
        Some(s) => {
            let mut c = s.clone();
            c.drop_non_finite();
            c
        }
        None => graspsim::io::read_cloud_with(
            cloud_path,
            &graspsim::io::ReadOptions {
                drop_non_finite: true,
            },
        )?,
    };
    let plan = if let Some(command) = exec_command(planner) {
        let spec = ExternalSpec {
            command,
            timeout_s,
            env: Default::default(),
        };
        if let Some((field, expected)) = spec.check() {
            anyhow::bail!("--planner exec:...: {field}: {expected}");
        }
        let external = ExternalPlanner::new("exec", spec)?;
        external
            .plan_in(&cloud, &gripper, &PlanContext::default())
            .with_context(|| format!("external planner `{}` on {}", &planner[5..], cloud_path.display()))?
    } else {
        let Some(planner) = planner_by_name(planner, settings) else {
            anyhow::bail!(
                "--planner: expected one of {} or exec:PROGRAM ARGS..., found `{planner}`",
                PLANNER_NAMES.join(", ")
            );
        };
        let (plan, segments) = planner
            .plan_with_segments(&cloud, &gripper)
            .with_context(|| format!("planning on {}", cloud_path.display()))?;
        if let (Some(path), Some(stored)) = (labels, &stored) {
            let segments = segments.context("--labels: the planner gave no segmentation")?;
            let finite = segments.labels(&cloud);
            let all = graspsim::segment::labels::expand_to_stored(&stored.points, &finite);
            graspsim::io::write_labelled_cloud(path, stored, &all)?;
            eprintln!("wrote {} ({} labelled points)", path.display(), all.len());
        }
        plan
    };
    let json = serde_json::to_string_pretty(&plan_to_json(&plan))?;
    match out {
        Some(path) => {
            std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("wrote {} ({} objects)", path.display(), plan.objects.len());
        }
        None => println!("{json}"),
    }
    if let Some(fig) = figure {
        graspsim::plan_figure::draw_plan_figure(&cloud, &plan, &gripper, fig)?;
    }
    Ok(())
}

/// The campaign's trial time limit from `--trial-timeout-s` (0: none).
///
/// # Errors
/// A negative or non-finite value.
pub fn trial_timeout(seconds: f64) -> Result<Option<std::time::Duration>> {
    if !(seconds.is_finite() && seconds >= 0.0) {
        anyhow::bail!("--trial-timeout-s: expected seconds >= 0 (0: no limit), found {seconds}");
    }
    Ok((seconds > 0.0).then(|| std::time::Duration::from_secs_f64(seconds)))
}

/// What `graspsim campaign` was asked for besides the campaign file.
#[derive(Debug, Clone)]
pub struct CampaignArgs {
    /// `--models`: the models directory.
    pub models_dir: std::path::PathBuf,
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
}

/// One run of a campaign ready to go: its models (leaked once: the workers may outlive the call
/// when a trial hangs), its spec and its overrides.
struct PreparedRun {
    models: &'static graspsim::world::Models,
    spec: graspsim::campaign::CampaignSpec,
    overrides: graspsim::overrides::Overrides,
    /// The trials, expanded and checked against the models before any trial runs.
    trials: Vec<graspsim::campaign::TrialSpec>,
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
    let trials = graspsim::campaign::expand_checked(&spec, campaign_path, models)?;
    Ok(PreparedRun {
        models,
        spec,
        overrides,
        trials,
    })
}

/// `graspsim campaign [--campaign FILE] [--out DIR] [--threads N] [--seed S] [--resume]
/// [--trial-timeout-s S] [--set KEY=VALUE ...]`. With a `[sensitivity]` section the campaign
/// runs once as it is (into the out dir) and once per parameter at its low and its high value
/// (into `runs/<slug>-low/` and `runs/<slug>-high/`), then writes `sensitivity.json`,
/// `sensitivity.csv`, `figures/sensitivity.png` and the section of `report.md`.
pub fn campaign(campaign_path: &Path, args: &CampaignArgs) -> Result<()> {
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
    let stale = out.join(SENSITIVITY_JSON);
    if stale.exists() {
        // A study's results belong to the run that wrote them; this run replaces that one.
        std::fs::remove_file(&stale).with_context(|| format!("removing {}", stale.display()))?;
    }
    let Some(study) = base.spec.sensitivity.clone() else {
        run_once(&base, campaign_path, &out, args, true)?;
        return Ok(());
    };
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
    eprintln!("sensitivity run 1/{total}: the base campaign");
    let base_summary = run_once(&base, campaign_path, &out, args, true)?;
    let mut results = Vec::new();
    let mut i = 1;
    for (p, sides) in variants {
        let mut rates = Vec::new();
        for (dir, run) in sides {
            i += 1;
            eprintln!(
                "sensitivity run {i}/{total}: {} with {}",
                p.label,
                run.overrides.texts().join(", ")
            );
            let summary = run_once(&run, campaign_path, &out.join(&dir), args, false)?;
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
    eprintln!(
        "wrote {}/{{sensitivity.json, sensitivity.csv, figures/sensitivity.png}} and the sensitivity section of report.md",
        out.display()
    );
    Ok(())
}

/// Runs one campaign into `out` and writes its report (and, with `trial_figures`, the pictures of
/// the first robot trials); returns its summary.
fn run_once(
    run: &PreparedRun,
    campaign_path: &Path,
    out: &Path,
    args: &CampaignArgs,
    trial_figures: bool,
) -> Result<graspsim::report::Summary> {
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
    let started = std::time::Instant::now();
    eprintln!(
        "sensing and planning {} trials' scenes on {used_threads} threads",
        trials.len()
    );
    runner.prepare(trials, used_threads);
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
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let mut meta = graspsim::report::RunMeta::new(&spec.name, spec.seed, used_threads, &command);
    meta.explanations = spec.notes.clone();
    meta.judge_ranges = runner.judge_ranges();
    meta.overrides = run.overrides.texts();
    let campaign_text =
        std::fs::read(campaign_path).with_context(|| format!("reading {}", campaign_path.display()))?;
    meta.campaign_hash = Some(graspsim::report::campaign_hash(&campaign_text, &meta.overrides));
    meta.trial_count = Some(trials.len() as u64);
    meta.placement = spec.random.as_ref().map(|r| r.distribution());
    let summary = graspsim::report::write_report(out, &records, &meta)?;
    // Pictures people want to see, for the first robot trial of each of the first scenes.
    let mut drawn = std::collections::BTreeSet::new();
    for t in trials
        .iter()
        .filter(|t| trial_figures && t.kind == graspsim::campaign::TrialKind::Robot)
    {
        if drawn.len() >= 4 || !drawn.insert(t.scene_name.clone()) {
            continue;
        }
        let stem = format!("{}_{}_{}", t.scene_name.replace('/', "_"), t.modality, t.planner);
        match runner.draw_trial_figures(t, &out.join("figures"), &stem) {
            Ok(figures) => {
                if let Some(why) = figures.skipped {
                    eprintln!("figures of trial {} ({stem}): {why}", t.trial);
                }
            }
            Err(e) => eprintln!("figures of trial {} ({stem}): {e}", t.trial),
        }
    }
    eprintln!(
        "{} trials in {wall_s:.1} s on {used_threads} threads; wrote {}/{{trials.csv, summary.json, report.md, figures/}}",
        summary.trials,
        out.display()
    );
    Ok(summary)
}

/// `graspsim report DIR`.
pub fn report(dir: &Path) -> Result<()> {
    if !dir.is_dir() {
        anyhow::bail!(
            "{}: expected a results directory (holding trials.csv)",
            dir.display()
        );
    }
    let _lock = graspsim::campaign::runner::DirLock::acquire(dir)?;
    let summary = graspsim::report::rebuild_report(dir)?;
    eprintln!(
        "rebuilt {}/report.md from {} trials",
        dir.display(),
        summary.trials
    );
    Ok(())
}

/// `graspsim check DIR --baseline BASE [--exact]`: BASE is a results directory or its
/// summary.json. Prints the changed trials and every rate's comparison; exit 1 when a rate fails.
pub fn check(dir: &Path, baseline: &Path, exact: bool) -> Result<std::process::ExitCode> {
    use graspsim::report::check::{Mode, Run, check, render_text};
    let current = Run::load(dir)?;
    let base = Run::load(baseline)?;
    let mode = if exact { Mode::Exact } else { Mode::Default };
    let result = check(&current, &base, mode)?;
    print!("{}", render_text(&result));
    Ok(if result.passed() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}

/// `graspsim baseline DIR --reason TEXT [--out results/baseline]`: accepts the run in DIR as the
/// baseline on purpose: copies its trials.csv, summary.json, report.md and figures/ into `out` and
/// writes its run.json there with `baseline_reason` set. Other files in `out` are left as they are.
pub fn baseline(dir: &Path, reason: &str, out: &Path) -> Result<()> {
    if reason.trim().is_empty() {
        anyhow::bail!("--reason: expected why this run becomes the baseline, found an empty text");
    }
    // Only a consistent run becomes a baseline.
    let run = graspsim::report::check::Run::load(dir)?;
    graspsim::report::check::validate(&run.summary, &run.summary_path)?;
    if run.records.is_none() {
        anyhow::bail!("{}: a results directory with trials.csv", dir.display());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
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
    let run_path = out.join(graspsim::report::RUN_FILE);
    std::fs::write(&run_path, serde_json::to_string_pretty(&meta)?)
        .with_context(|| format!("writing {}", run_path.display()))?;
    eprintln!(
        "accepted {} as the baseline in {} ({} trials): {reason}",
        dir.display(),
        out.display(),
        run.summary.trials
    );
    Ok(())
}

/// `graspsim reach`: the reachability map of the placement region into `out` (reach.json,
/// figures/reach.png), a one-line summary printed.
///
/// # Errors
/// A cell count of zero, or the map or its files could not be made.
pub fn reach(
    models: &graspsim::world::Models,
    out: &Path,
    cells: Option<&[usize]>,
    home: Option<&[f64]>,
) -> Result<()> {
    let mut settings = graspsim::exec::reach::ReachSettings::default();
    if let Some(c) = cells {
        if c.len() != 2 || c.contains(&0) {
            anyhow::bail!("--cells: expected two counts of at least 1, got {c:?}");
        }
        settings.cells = [c[0], c[1]];
    }
    let mut trial = graspsim::exec::robot_trial::TrialSettings::for_arm(&models.arm);
    if let Some(h) = home {
        if h.len() != 7 || !h.iter().all(|v| v.is_finite()) {
            anyhow::bail!("--home: expected seven finite angles in radians, got {h:?}");
        }
        trial.home_q = std::array::from_fn(|i| h[i]);
    }
    let map = graspsim::exec::reach::reach_map(models, &settings, &trial)?;
    graspsim::report::reach_figure::write_reach(out, &map)?;
    println!(
        "reach: base at {:?} yaw {} deg; {} cells, min {:.0} %, mean {:.0} % of {} directions; arm at home in view: laser {}, left {}, right {} of {} points; wrote {}",
        map.base_position_m,
        map.base_yaw_deg,
        map.cells.len(),
        100.0 * map.min_fraction,
        100.0 * map.mean_fraction,
        map.cells.first().map_or(0, |c| c.total),
        map.view.laser,
        map.view.left_camera,
        map.view.right_camera,
        map.view.sampled,
        out.display()
    );
    Ok(())
}

/// `graspsim segscore TRUTH... [--pred LABELS.pcd] [--segmenter S]... [--truth-labels C]
/// [--out SCORE.json] [--labels-dir DIR]`: scores per-point labels against ground truth
/// (`graspsim::report::segscore`). With `--pred`, the one TRUTH file's labels against those of
/// LABELS.pcd (the same points in the same order); otherwise each segmenter (`paper`: the
/// paper planner's segmentation as `plan --labels` writes it; `baseline`: RANSAC plane +
/// Euclidean clustering as PCL's tutorial) is run on each TRUTH cloud and scored.
pub struct SegscoreArgs<'a> {
    /// Clouds with a ground-truth `label` field.
    pub truth: &'a [std::path::PathBuf],
    /// Predicted labels to score instead of running segmenters.
    pub pred: Option<&'a Path>,
    /// Segmenters to run.
    pub segmenters: &'a [String],
    /// `graspsim` or `osd`.
    pub convention: &'a str,
    /// The gripper the planner is given.
    pub gripper: &'a Path,
    /// Scores as JSON.
    pub out: Option<&'a Path>,
    /// Where each run's labels go (`<scene>.<segmenter>.pcd`).
    pub labels_dir: Option<&'a Path>,
    /// The sensor origin in the clouds' frame for files that do not state one (VIEWPOINT unset).
    pub viewpoint: Option<graspsim::math::Point3>,
    /// `NAME=DIR`: labels made elsewhere, `DIR/<scene>.NAME.pcd` for every TRUTH cloud, scored as
    /// segmenter NAME.
    pub pred_from: &'a [String],
    /// `NAME=SCENE,SCENE,...`: the categories of the per-category summary (TRUTH file stems).
    pub categories: &'a [String],
}

/// `NAME=VALUE` of a repeatable flag, split at the first `=`; NAME must be a plain name (letters,
/// digits, `_`, `-`, `.`) and VALUE non-empty.
fn split_named<'s>(flag: &str, arg: &'s str) -> Result<(&'s str, &'s str)> {
    let plain = |n: &str| {
        !n.is_empty()
            && n.chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
    };
    match arg.split_once('=') {
        Some((name, value)) if plain(name) && !value.is_empty() => Ok((name, value)),
        _ => anyhow::bail!(
            "{flag}: expected NAME=VALUE with a plain NAME (letters, digits, _ - .), found `{arg}`"
        ),
    }
}

/// The categories of `--category NAME=SCENE,...` (in the order given), each scene a file stem of
/// `stems` (the TRUTH clouds); an unknown scene, an empty or repeated name is an error.
fn parse_categories(args: &[String], stems: &[String]) -> Result<Vec<(String, Vec<String>)>> {
    let mut out: Vec<(String, Vec<String>)> = Vec::new();
    for arg in args {
        let (name, list) = split_named("--category", arg)?;
        if out.iter().any(|(n, _)| n == name) {
            anyhow::bail!("--category: `{name}` is given twice");
        }
        let scenes: Vec<String> = list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect();
        if scenes.is_empty() {
            anyhow::bail!("--category {name}: expected at least one scene");
        }
        if let Some(missing) = scenes.iter().find(|s| !stems.contains(s)) {
            anyhow::bail!(
                "--category {name}: scene `{missing}` is not among the ground-truth clouds (their file stems: {})",
                stems.join(", ")
            );
        }
        out.push((name.to_string(), scenes));
    }
    Ok(out)
}

/// The file stem of a scene path (`learn0` of `dir/learn0.pcd`).
fn scene_stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "cloud".to_string(), |s| s.to_string_lossy().into_owned())
}

/// The predicted labels of `segmenter` on `stored` (every point of the file, non-finite in place).
fn segment_labels(
    segmenter: &str,
    stored: &graspsim::cloud::PointCloud,
    gripper: &graspsim::grasp::GripperSpec,
) -> Result<Vec<u32>> {
    use graspsim::grasp::planner::{PlannerSettings, planner_by_name};
    use graspsim::segment::baseline::{BaselineSettings, baseline_segment};
    let mut cloud = stored.clone();
    cloud.drop_non_finite();
    let finite = match segmenter {
        "baseline" => baseline_segment(&cloud, &BaselineSettings::default()).labels,
        name => {
            let planner = planner_by_name(name, PlannerSettings::default()).with_context(|| {
                format!("--segmenter: expected paper, centroid_axis or baseline, found `{name}`")
            })?;
            let (_, segments) = planner.plan_with_segments(&cloud, gripper)?;
            segments
                .context("the planner gave no segmentation")?
                .labels(&cloud)
        }
    };
    Ok(graspsim::segment::labels::expand_to_stored(
        &stored.points,
        &finite,
    ))
}

/// `graspsim segscore`: see [`SegscoreArgs`].
pub fn segscore(args: &SegscoreArgs<'_>) -> Result<()> {
    use graspsim::report::segscore::{ScoreSettings, ScoreSummary, osd_truth, score_labels};
    let settings = ScoreSettings::default();
    let truth_of = |path: &Path| -> Result<(graspsim::cloud::PointCloud, Vec<u32>)> {
        let (mut cloud, raw) = graspsim::io::read_labelled_cloud(path)?;
        cloud.viewpoint = cloud.viewpoint.or(args.viewpoint);
        let truth = match args.convention {
            "osd" => osd_truth(&raw).map_err(|e| graspsim::Error::invalid(path, "label", e.to_string()))?,
            _ => raw,
        };
        Ok((cloud, truth))
    };
    if args.truth.is_empty() {
        anyhow::bail!("segscore: expected at least one ground-truth cloud (PCD with a `label` field)");
    }
    let stems: Vec<String> = args.truth.iter().map(|p| scene_stem(p)).collect();
    let categories = parse_categories(args.categories, &stems)?;
    let pred_from: Vec<(&str, &Path)> = args
        .pred_from
        .iter()
        .map(|a| split_named("--pred-from", a).map(|(n, d)| (n, Path::new(d))))
        .collect::<Result<_>>()?;
    if let Some((name, _)) = pred_from
        .iter()
        .enumerate()
        .find(|(k, (n, _))| {
            args.segmenters.iter().any(|s| s == n) || pred_from[..*k].iter().any(|p| p.0 == *n)
        })
        .map(|(_, p)| *p)
    {
        anyhow::bail!("--pred-from {name}: the name is already a segmenter's or another --pred-from's");
    }
    let mut runs: Vec<(String, String, graspsim::report::segscore::SceneScore)> = Vec::new();
    if let Some(pred) = args.pred {
        if !pred_from.is_empty() {
            anyhow::bail!("--pred and --pred-from: give one of them");
        }
        if args.truth.len() != 1 {
            anyhow::bail!(
                "--pred: expected one ground-truth cloud, found {}",
                args.truth.len()
            );
        }
        let (_, truth) = truth_of(&args.truth[0])?;
        let (_, predicted) = graspsim::io::read_labelled_cloud(pred)?;
        let score = score_labels(&predicted, &truth, &settings)
            .map_err(|e| graspsim::Error::invalid(pred, "label", e.to_string()))?;
        runs.push((
            args.truth[0].display().to_string(),
            pred.display().to_string(),
            score,
        ));
    } else {
        let gripper = graspsim::grasp::GripperSpec::load(args.gripper)?;
        for path in args.truth {
            let (cloud, truth) = truth_of(path)?;
            for seg in args.segmenters {
                let predicted = segment_labels(seg, &cloud, &gripper)
                    .with_context(|| format!("segmenting {}", path.display()))?;
                if let Some(dir) = args.labels_dir {
                    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
                    let stem = path.file_stem().map_or("cloud".into(), |s| s.to_string_lossy());
                    graspsim::io::write_labelled_cloud(
                        &dir.join(format!("{stem}.{seg}.pcd")),
                        &cloud,
                        &predicted,
                    )?;
                }
                let score = score_labels(&predicted, &truth, &settings)?;
                runs.push((path.display().to_string(), seg.clone(), score));
            }
            for (name, dir) in &pred_from {
                let file = dir.join(format!("{}.{name}.pcd", scene_stem(path)));
                let (_, predicted) = graspsim::io::read_labelled_cloud(&file).with_context(|| {
                    format!("--pred-from {name}: reading the labels of {}", path.display())
                })?;
                let score = score_labels(&predicted, &truth, &settings)
                    .map_err(|e| graspsim::Error::invalid(&file, "label", e.to_string()))?;
                runs.push((path.display().to_string(), name.to_string(), score));
            }
        }
    }
    println!("scene\tsegmenter\tobjects\tsegments\tmean_f1\tover\tunder\tweighted_overlap");
    for (scene, seg, s) in &runs {
        println!(
            "{scene}\t{seg}\t{}\t{}\t{:.3}\t{}\t{}\t{:.3}",
            s.objects.len(),
            s.segments,
            s.mean_f1,
            s.over_segmented,
            s.under_segmented,
            s.weighted_overlap
        );
    }
    let mut names: Vec<&String> = runs.iter().map(|r| &r.1).collect();
    names.dedup();
    names.sort();
    names.dedup();
    let mut summaries = serde_json::Map::new();
    for name in names {
        let scenes: Vec<_> = runs
            .iter()
            .filter(|r| &r.1 == name)
            .map(|r| r.2.clone())
            .collect();
        let sum = ScoreSummary::of(&scenes);
        println!(
            "all ({} scenes)\t{name}\t{}\t-\t{:.3}\t{}\t{}\t{:.3}",
            sum.scenes,
            sum.objects,
            sum.mean_f1,
            sum.over_segmented,
            sum.under_segmented,
            sum.weighted_overlap
        );
        summaries.insert(name.clone(), serde_json::to_value(sum)?);
    }
    let mut by_category = serde_json::Map::new();
    if !categories.is_empty() {
        println!();
        println!(
            "| category | scenes | objects | segmenter | mean F1 | mean P | mean R | mean IoU | over | under | weighted overlap |"
        );
        println!("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|");
    }
    for (category, scenes) in &categories {
        let mut per_segmenter = serde_json::Map::new();
        for name in summaries.keys() {
            let picked: Vec<_> = runs
                .iter()
                .filter(|r| &r.1 == name && scenes.contains(&scene_stem(Path::new(&r.0))))
                .map(|r| r.2.clone())
                .collect();
            let sum = ScoreSummary::of(&picked);
            println!(
                "| {category} | {} | {} | {name} | {:.3} | {:.3} | {:.3} | {:.3} | {} | {} | {:.3} |",
                sum.scenes,
                sum.objects,
                sum.mean_f1,
                sum.mean_precision,
                sum.mean_recall,
                sum.mean_iou,
                sum.over_segmented,
                sum.under_segmented,
                sum.weighted_overlap
            );
            per_segmenter.insert(name.clone(), serde_json::to_value(sum)?);
        }
        by_category.insert(
            category.clone(),
            serde_json::json!({ "scenes": scenes, "summary": per_segmenter }),
        );
    }
    if let Some(out) = args.out {
        let json = serde_json::json!({
            "settings": settings,
            "viewpoint": args.viewpoint.map(|v| [v.x, v.y, v.z]),
            "truth_labels": args.convention,
            "runs": runs.iter().map(|(scene, seg, s)| serde_json::json!({
                "scene": scene, "segmenter": seg, "score": s,
            })).collect::<Vec<_>>(),
            "summary": summaries,
            "categories": by_category,
        });
        std::fs::write(out, serde_json::to_string_pretty(&json)?)
            .with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {}", out.display());
    }
    Ok(())
}
