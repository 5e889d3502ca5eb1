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

/// `graspsim scan SCENE --sensor S --out CLOUD [--images DIR] [--seed S]`.
pub fn scan(
    models: &Models,
    file: &Path,
    sensor_name: &str,
    out: &Path,
    images: Option<&Path>,
    seed: u64,
) -> Result<()> {
    use graspsim::sensor::Modality;
    use graspsim::sensor::acquire::{SensorSettings, acquire, lab_stereo};
    let modality = Modality::parse(sensor_name)
        .with_context(|| format!("--sensor: expected laser, stereo or both, found `{sensor_name}`"))?;
    // Fail on a bad output name before the work.
    let encoding = graspsim::io::Encoding::Binary;
    graspsim::io::CloudFormat::from_path(out)?;
    let scene = Scene::load(file, &models.library, &models.world)?;
    let compiled = models.compile(&scene)?;
    let settings = SensorSettings::default();
    let home = graspsim::exec::trial::TrialSettings::default().home_q;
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

/// `graspsim plan CLOUD [--gripper G] [--out PLAN.json] [--figure PLAN.png] [--planner P]`.
pub fn plan(
    cloud_path: &Path,
    gripper_path: &Path,
    out: Option<&Path>,
    figure: Option<&Path>,
    planner: &str,
) -> Result<()> {
    use graspsim::grasp::planner::{PLANNER_NAMES, PlannerSettings, plan_to_json, planner_by_name};
    let gripper = graspsim::grasp::GripperSpec::load(gripper_path)?;
    let options = graspsim::io::ReadOptions {
        drop_non_finite: true,
    };
    let cloud = graspsim::io::read_cloud_with(cloud_path, &options)?;
    let Some(planner) = planner_by_name(planner, PlannerSettings::default()) else {
        anyhow::bail!(
            "--planner: expected one of {}, found `{planner}`",
            PLANNER_NAMES.join(", ")
        );
    };
    let plan = planner
        .plan(&cloud, &gripper)
        .with_context(|| format!("planning on {}", cloud_path.display()))?;
    let json = serde_json::to_string_pretty(&plan_to_json(&plan))?;
    match out {
        Some(path) => {
            std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
            eprintln!("wrote {} ({} objects)", path.display(), plan.objects.len());
        }
        None => println!("{json}"),
    }
    if let Some(fig) = figure {
        graspsim::report::plan_figure::draw_plan_figure(&cloud, &plan, &gripper, fig)?;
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

/// `graspsim campaign [--campaign FILE] [--out DIR] [--threads N] [--seed S] [--resume]
/// [--trial-timeout-s S]`.
pub fn campaign(
    models: &'static Models,
    campaign_path: &Path,
    out: Option<std::path::PathBuf>,
    threads: Option<usize>,
    seed: Option<u64>,
    resume: bool,
    trial_timeout: Option<std::time::Duration>,
) -> Result<()> {
    use graspsim::campaign::trial::TrialRunner;
    use graspsim::campaign::{CampaignSpec, RunOptions, expand, run_campaign};
    let mut spec = CampaignSpec::load(campaign_path)?;
    if let Some(s) = seed {
        spec.seed = s;
    }
    let scene_objects = |path: &Path| -> graspsim::Result<Vec<String>> {
        let scene = Scene::load(path, &models.library, &models.world)?;
        Ok(scene.objects.iter().map(|o| o.spec.name.clone()).collect())
    };
    let trials = expand(&spec, campaign_path, &scene_objects)?;
    let out = out.unwrap_or_else(|| std::path::PathBuf::from("results").join(&spec.name));
    let threads = threads.unwrap_or(0);
    let used_threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let runner = std::sync::Arc::new(TrialRunner::new(models, &trials));
    let run = {
        let runner = runner.clone();
        std::sync::Arc::new(move |t: &graspsim::campaign::TrialSpec| runner.run(t))
    };
    let started = std::time::Instant::now();
    eprintln!(
        "sensing and planning {} trials' scenes on {used_threads} threads",
        trials.len()
    );
    runner.prepare(&trials, used_threads);
    let records = run_campaign(
        &trials,
        run,
        &out,
        &RunOptions {
            threads,
            resume,
            progress: true,
            trial_timeout,
        },
    )?;
    let wall_s = started.elapsed().as_secs_f64();
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let mut meta = graspsim::report::RunMeta::new(&spec.name, spec.seed, used_threads, &command);
    meta.explanations = spec.notes.clone();
    let summary = graspsim::report::write_report(&out, &records, &meta)?;
    // Pictures people want to see, for the first robot trial of each of the first scenes.
    let mut drawn = std::collections::BTreeSet::new();
    for t in trials
        .iter()
        .filter(|t| t.kind == graspsim::campaign::TrialKind::Robot)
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
    Ok(())
}

/// `graspsim report DIR`.
pub fn report(dir: &Path) -> Result<()> {
    let summary = graspsim::report::rebuild_report(dir)?;
    eprintln!(
        "rebuilt {}/report.md from {} trials",
        dir.display(),
        summary.trials
    );
    Ok(())
}

/// `graspsim check DIR --baseline SUMMARY.json`: exit 1 on a regression.
pub fn check(dir: &Path, baseline: &Path) -> Result<std::process::ExitCode> {
    use graspsim::report::{Summary, check};
    let current = Summary::load(&dir.join("summary.json"))?;
    let base = Summary::load(baseline)?;
    let result = check(&current, &base);
    for r in &result.regressions {
        match r.current {
            Some(c) => println!(
                "REGRESSION {}: {:.3} (n = {}) below baseline {:.3} beyond tolerance {:.3}",
                r.key, c, r.n, r.baseline, r.tolerance
            ),
            None => println!("REGRESSION {}: missing (baseline {:.3})", r.key, r.baseline),
        }
    }
    println!(
        "{} rates compared, {} skipped, {} regressions",
        result.compared,
        result.skipped.len(),
        result.regressions.len()
    );
    Ok(if result.passed() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}
