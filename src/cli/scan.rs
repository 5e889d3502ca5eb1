//! `graspsim scene` and `graspsim scan`: a scene as MJCF, a simulated cloud with its CLOUD.json.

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
    say!(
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
    let mut data = graspsim::exec::settle::settled_data(&compiled, &home, 0.3)?;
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
        say!(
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
    say!(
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
