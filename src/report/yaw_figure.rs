//! report.md's figure of the success rate against the object's yaw relative to the sensor
//! (`figures/yaw.png`), per modality, boxes and round objects apart, so a user sees where a
//! planner breaks.
//!
//! The yaw is not a column of trials.csv: each trial's placement is re-created from the campaign
//! file `run.json` names (its seed and overrides; placements are pure functions of them, no
//! simulation). The relative yaw is the object's yaw minus the azimuth of the horizontal line of
//! sight from the laser's origin to the object's position, in degrees folded into [0, 180) (a box
//! turned by 180° shows the same faces): 90° shows the sensor the face spanned by the object's x
//! axis (the broad face of the library's boxes), 0° and 180° its end. Boxes are the objects of
//! shape kind `box`; round objects every other kind (cylinder, revolved, superellipsoid: curved
//! sides).

use crate::campaign::record::TrialRecord;
use crate::campaign::spec::{SceneRef, TrialKind};
use crate::campaign::{CampaignSpec, expand_checked};
use crate::report::summary::{PAPER_PLANNER, RunMeta};
use crate::sensor::Modality;
use crate::world::Scene;
use crate::world::objects::Shape;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The figure's file name in `figures/`.
pub(crate) const YAW_FIGURE: &str = "yaw.png";
/// Width of a yaw bin, degrees.
const BIN_DEG: f64 = 15.0;
/// Bins over [0, 180).
const BINS: usize = 12;

/// A trial's object: its relative yaw (degrees in [0, 180)) and whether it is round.
type Yaws = BTreeMap<usize, (f64, bool)>;

/// The relative yaw of every trial of the campaign `meta` describes (see the module docs).
///
/// # Errors
/// Why the placements cannot be re-created (no campaign file, a changed one, a bad model).
fn trial_yaws(meta: &RunMeta) -> std::result::Result<Yaws, String> {
    let campaign = crate::report::explain::campaign_of_command(&meta.command);
    let overrides = crate::overrides::Overrides::parse(&meta.overrides).map_err(|e| e.to_string())?;
    let text = std::fs::read(&campaign).map_err(|e| format!("{}: {e}", campaign.display()))?;
    if let Some(hash) = &meta.campaign_hash
        && *hash != crate::report::campaign_hash(&text, &meta.overrides)
    {
        return Err(format!(
            "{} is not the campaign file of this run (its hash differs from run.json's)",
            campaign.display()
        ));
    }
    let models = crate::world::Models::load_with(&crate::world::default_models_dir(), &overrides)
        .map_err(|e| e.to_string())?;
    let mut spec = CampaignSpec::load_with(&campaign, &overrides).map_err(|e| e.to_string())?;
    if let Some(seed) = meta.seed {
        spec.seed = seed;
    }
    let trials = expand_checked(&spec, &campaign, &models).map_err(|e| e.to_string())?;
    let sensor = models.world.laser.position_m;
    let mut scenes: BTreeMap<String, Option<Scene>> = BTreeMap::new();
    let mut out = Yaws::new();
    for t in &trials {
        let scene = scenes.entry(t.scene_name.clone()).or_insert_with(|| {
            match &t.scene {
                SceneRef::File(path) => Scene::load(path, &models.library, &models.world),
                SceneRef::Random {
                    target,
                    neighbours,
                    placement_seed,
                    distribution,
                } => {
                    let mut names = vec![target.clone()];
                    names.extend(neighbours.iter().cloned());
                    Scene::random(
                        &t.scene_name,
                        &names,
                        *placement_seed,
                        distribution,
                        &models.library,
                        &models.world,
                    )
                }
            }
            .ok()
        });
        let Some(object) = scene.as_ref().and_then(|s| s.object(&t.object)) else {
            continue;
        };
        let at = object.pose.translation.vector;
        let sight = (at.y - sensor[1]).atan2(at.x - sensor[0]);
        let rel = (object.yaw - sight).to_degrees().rem_euclid(180.0);
        let round = !matches!(object.spec.shape, Shape::Box { .. });
        out.insert(t.trial, (rel, round));
    }
    Ok(out)
}

/// A series of the figure: grasp points of one modality, or the robot.
#[derive(Clone, Copy, PartialEq)]
enum Series {
    Points(Modality),
    Robot,
}

impl Series {
    const ALL: [Series; 4] = [
        Series::Points(Modality::Laser),
        Series::Points(Modality::Stereo),
        Series::Points(Modality::Both),
        Series::Robot,
    ];
    fn label(&self) -> String {
        match self {
            Series::Points(m) => format!("Table 2 {m}"),
            Series::Robot => "Table 3 (robot, both)".into(),
        }
    }
    fn of(r: &TrialRecord) -> Option<Series> {
        match r.kind {
            TrialKind::GraspPoints => Some(Series::Points(r.modality)),
            TrialKind::Robot if r.modality == Modality::Both => Some(Series::Robot),
            TrialKind::Robot => None,
        }
    }
    fn colour(&self) -> RGBColor {
        match self {
            Series::Points(Modality::Laser) => RGBColor(210, 40, 40),
            Series::Points(Modality::Stereo) => RGBColor(30, 80, 210),
            Series::Points(Modality::Both) => RGBColor(20, 150, 60),
            Series::Robot => RGBColor(60, 60, 60),
        }
    }
}

/// (successes, trials) per (round, series, bin) of planner `paper`.
type Bins = BTreeMap<(bool, usize, usize), (u64, u64)>;

fn bins(records: &[TrialRecord], yaws: &Yaws) -> Bins {
    let mut b = Bins::new();
    for r in records.iter().filter(|r| r.planner == PAPER_PLANNER) {
        let (Some(series), Some(&(rel, round))) = (Series::of(r), yaws.get(&r.trial)) else {
            continue;
        };
        let s = Series::ALL.iter().position(|x| *x == series).unwrap_or(0);
        let bin = ((rel / BIN_DEG) as usize).min(BINS - 1);
        let ok = match r.kind {
            TrialKind::GraspPoints => r.points_ok,
            TrialKind::Robot => r.outcome == crate::exec::Outcome::Success,
        };
        let e = b.entry((round, s, bin)).or_default();
        e.0 += u64::from(ok);
        e.1 += 1;
    }
    b
}

fn draw(path: &Path, b: &Bins) -> std::result::Result<(), Box<dyn std::error::Error>> {
    crate::plan_figure::ensure_font()?;
    let family = crate::plan_figure::FAMILY;
    let root = BitMapBackend::new(path, (1400, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(700);
    for (area, round) in [(left, false), (right, true)] {
        let title = if round {
            "round objects (cylinder, revolved, superellipsoid)"
        } else {
            "boxes"
        };
        let mut chart = ChartBuilder::on(&area)
            .caption(title, (family, 20))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..180.0, 0.0..1.05)?;
        chart
            .configure_mesh()
            .x_desc("yaw relative to the line of sight [deg] (90: broad face to the sensor)")
            .y_desc("success rate")
            .label_style((family, 13))
            .axis_desc_style((family, 14))
            .draw()?;
        for (s, series) in Series::ALL.iter().enumerate() {
            let pts: Vec<(f64, f64)> = (0..BINS)
                .filter_map(|bin| {
                    let (k, n) = b.get(&(round, s, bin)).copied()?;
                    (n > 0).then(|| ((bin as f64 + 0.5) * BIN_DEG, k as f64 / n as f64))
                })
                .collect();
            if pts.is_empty() {
                continue;
            }
            let c = series.colour();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
                .label(series.label())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
            chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, c.filled())))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font((family, 13))
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// The section "Success against the object's yaw" of report.md, drawing `figures/yaw.png` in
/// `dir`; a line saying why when the placements cannot be re-created.
pub(crate) fn render_markdown(dir: &Path, records: &[TrialRecord], meta: &RunMeta) -> String {
    let mut md = String::from("## Success against the object's yaw relative to the sensor\n\n");
    let yaws = match trial_yaws(meta) {
        Ok(y) => y,
        Err(why) => {
            let _ = writeln!(md, "No figure: the placements could not be re-created ({why}).\n");
            return md;
        }
    };
    let b = bins(records, &yaws);
    let path = dir.join(crate::report::FIGURES_DIR).join(YAW_FIGURE);
    if let Some(parent) = path.parent() {
        let _ = std::fs::create_dir_all(parent);
    }
    if let Err(e) = draw(&path, &b) {
        let _ = writeln!(md, "No figure: {}: {e}.\n", path.display());
        return md;
    }
    let _ = writeln!(
        md,
        "Planner `{PAPER_PLANNER}`. The yaw of each trial's object minus the azimuth of the line of sight from \
         the laser to it, folded into [0, 180)°: 90° shows the sensor the face along the object's x axis (the \
         broad face of the boxes), 0° and 180° its end. Boxes are the objects of shape kind `box`, round \
         objects the others. Bins of {BIN_DEG:.0}°; k/n per bin below.\n"
    );
    let _ = writeln!(md, "![success rate against yaw](figures/{YAW_FIGURE})\n");
    let _ = writeln!(
        md,
        "| objects | series | {} |",
        (0..BINS)
            .map(|i| format!("{:.0}-{:.0}°", i as f64 * BIN_DEG, (i + 1) as f64 * BIN_DEG))
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(md, "|---|---|{}", "---:|".repeat(BINS));
    for round in [false, true] {
        for (s, series) in Series::ALL.iter().enumerate() {
            let cells: Vec<String> = (0..BINS)
                .map(|bin| match b.get(&(round, s, bin)) {
                    Some((k, n)) => format!("{k}/{n}"),
                    None => "–".into(),
                })
                .collect();
            if cells.iter().all(|c| c == "–") {
                continue;
            }
            let _ = writeln!(
                md,
                "| {} | {} | {} |",
                if round { "round" } else { "boxes" },
                series.label(),
                cells.join(" | ")
            );
        }
    }
    md.push('\n');
    md
}
