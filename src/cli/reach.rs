//! `graspsim reach`: the reachability map of the placement region.

use anyhow::Result;
use std::path::Path;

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
    outln!(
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
