//! `graspsim plan`: a cloud file planned into PLAN.json, its figure and labels.

use anyhow::{Context, Result};
use std::path::Path;

/// `graspsim plan CLOUD [--gripper G] [--out PLAN.json] [--figure PLAN.png] [--planner P]
/// [--labels LABELS.pcd]`; `P` is a built-in planner's name or `exec:PROGRAM ARGS...`, an external
/// planner run once through the protocol of `docs/planner-protocol.md` (each reply waited for
/// `timeout_s`). `--labels` (built-in planners only) writes one label per point of CLOUD as
/// stored (0 removed or invalid, 1 table, 2.. the plan's objects in order).
/// `planner_settings` are `--planner-setting KEY=VALUE` texts: dotted keys into the built-in
/// planner's settings. `viewpoint` (`--viewpoint X Y Z`, the cloud's frame, metres) is the
/// sensor origin for a cloud whose file sets none (a PLY, a PCD with PCL's default VIEWPOINT).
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
    viewpoint: Option<graspsim::math::Point3>,
) -> Result<()> {
    use graspsim::grasp::external::{ExternalPlanner, ExternalSpec, PlanContext, exec_command};
    let mut keys = Vec::new();
    for text in planner_settings {
        let Some((key, value)) = text.split_once('=') else {
            anyhow::bail!("--planner-setting: expected KEY=VALUE, found `{text}`");
        };
        keys.push((
            key.trim().to_string(),
            graspsim::overrides::parse_value(value.trim()),
        ));
    }
    if !keys.is_empty() && exec_command(planner).is_some() {
        anyhow::bail!(
            "--planner-setting: the settings of a built-in planner; an external planner (exec:) has its own"
        );
    }
    graspsim::validate::duration_s(timeout_s, true)
        .map_err(|e| anyhow::anyhow!("--planner-timeout-s: expected {e}"))?;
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
    let mut cloud = match &stored {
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
    cloud.viewpoint = cloud.viewpoint.or(viewpoint);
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
            say!("wrote {} ({} labelled points)", path.display(), all.len());
        }
        plan
    };
    let json = serde_json::to_string_pretty(&plan_to_json(&plan))?;
    match out {
        Some(path) => {
            std::fs::write(path, json).with_context(|| format!("writing {}", path.display()))?;
            say!("wrote {} ({} objects)", path.display(), plan.objects.len());
        }
        None => outln!("{json}"),
    }
    if let Some(fig) = figure {
        graspsim::plan_figure::draw_plan_figure(&cloud, &plan, &gripper, fig)?;
    }
    Ok(())
}
