//! `graspsim segscore`: per-point labels scored against ground truth, per scene and category.

use anyhow::{Context, Result};
use std::path::Path;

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
    outln!("scene\tsegmenter\tobjects\tsegments\tmean_f1\tover\tunder\tweighted_overlap");
    for (scene, seg, s) in &runs {
        outln!(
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
        outln!(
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
        outln!();
        outln!(
            "| category | scenes | objects | segmenter | mean F1 | mean P | mean R | mean IoU | over | under | weighted overlap |"
        );
        outln!("|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|");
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
            outln!(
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
        say!("wrote {}", out.display());
    }
    Ok(())
}
