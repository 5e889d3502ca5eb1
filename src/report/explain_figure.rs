//! The picture of `graspsim explain` (one PNG): a top view (world x, y) and a side view (x
//! against height z) of the trial's object. Cloud points near the object by sensor (laser red,
//! stereo blue, other grey), the object's own points darker, the cutting slab's points black, its
//! hull in red, the edge picked thick green and the two runner-up edges orange, the centre c
//! (yellow) and the shifted centre c' (red), p1 and p2 (green, joined), and the optimal grasp
//! (blue: its centre, and its axis through it as wide as the plan's grasp).

use crate::campaign::explain::{TrialExplanation, fixed_axis};
use crate::cloud::point_cloud::PointSource;
use crate::error::{Error, Result};
use crate::math::Point3;
use crate::plan_figure::{FAMILY, ensure_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const WIDTH: u32 = 1600;
const HEIGHT: u32 = 800;

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the explanation: {e}")),
    )
}

/// Draws the explanation of one trial at `path` (its folder created; see the module docs).
///
/// # Errors
/// [`Error::Io`] naming `path` when it cannot be written.
pub(crate) fn draw_explanation(ex: &TrialExplanation, path: &Path) -> Result<()> {
    if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
    }
    ensure_font().map_err(|e| plot_err(path, e))?;
    let root = BitMapBackend::new(path, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (left, right) = root.split_horizontally(WIDTH / 2);
    panel(&left, ex, true).map_err(|e| plot_err(path, e))?;
    panel(&right, ex, false).map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

type PanelResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn panel(area: &DrawingArea<BitMapBackend<'_>, Shift>, ex: &TrialExplanation, top: bool) -> PanelResult {
    let project = |p: &Point3| if top { (p.x, p.y) } else { (p.x, p.z) };
    // Window: the optimal grasp's centre and the grasp, 12 cm around.
    let mut focus = vec![project(&ex.optimal.centre)];
    let grasp = ex
        .object
        .and_then(|k| ex.plan.as_ref().ok().map(|p| &p.objects[k].grasp));
    if let Some(g) = grasp {
        focus.push(project(&g.p1));
        focus.push(project(&g.p2));
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in focus.iter().filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let m = 0.09;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let half = ((x1 - x0).max(y1 - y0) / 2.0 + m).max(0.05);
    let (w, h) = area.dim_in_pixel();
    let aspect = (h as f64 - 90.0) / (w as f64 - 90.0);
    let x = (cx - half, cx + half);
    let y = if top {
        (cy - half * aspect, cy + half * aspect)
    } else {
        (-0.02, 2.0 * half * aspect - 0.02)
    };
    let title = if top {
        format!(
            "trial {}: {} {} {} {} - top view (x, y)",
            ex.spec.trial, ex.spec.scene_name, ex.spec.object, ex.spec.modality, ex.spec.planner
        )
    } else {
        format!(
            "side view (x, height z): {}{}",
            ex.record.outcome,
            if ex.record.points_ok {
                ", points on the optimal grasp"
            } else {
                ", points off"
            }
        )
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 18))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("m")
        .y_desc("m")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()?;
    let inside = |(px, py): (f64, f64)| px >= x.0 && px <= x.1 && py >= y.0 && py <= y.1;
    let colour = |s: &PointSource, own: bool| match (s, own) {
        (PointSource::Laser, false) => RGBColor(245, 170, 170),
        (PointSource::Laser, true) => RGBColor(200, 30, 30),
        (PointSource::Stereo, false) => RGBColor(170, 190, 245),
        (PointSource::Stereo, true) => RGBColor(30, 60, 200),
        (PointSource::Unknown, false) => RGBColor(200, 200, 200),
        (PointSource::Unknown, true) => RGBColor(90, 90, 90),
    };
    chart.draw_series(ex.cloud_points.iter().filter_map(|(p, s)| {
        let q = project(p);
        inside(q).then(|| Pixel::new(q, colour(s, false)))
    }))?;
    chart.draw_series(ex.object_points.iter().filter_map(|(p, s)| {
        let q = project(p);
        inside(q).then(|| Pixel::new(q, colour(s, true)))
    }))?;
    if !top {
        chart.draw_series(LineSeries::new([(x.0, 0.0), (x.1, 0.0)], BLACK.stroke_width(2)))?;
    }
    if let Some(tr) = &ex.trace
        && let Some(s) = &tr.slab
    {
        chart.draw_series(s.slab.iter().map(|p| Circle::new(project(p), 1, BLACK.filled())))?;
        let hull: Vec<(f64, f64)> = s.hull.iter().map(project).collect();
        if hull.len() >= 2 {
            let edges = (0..hull.len()).map(|i| (hull[i], hull[(i + 1) % hull.len()]));
            chart.draw_series(edges.map(|(a, b)| PathElement::new(vec![a, b], RED.stroke_width(1))))?;
        }
        let orange = RGBColor(255, 140, 0);
        let mut runners = 0;
        for e in &s.edges {
            let (style, label) = if Some(e.edge) == s.picked {
                (RGBColor(0, 160, 0).stroke_width(4), "picked")
            } else if runners < 2 {
                runners += 1;
                (orange.stroke_width(3), "runner-up")
            } else {
                continue;
            };
            chart.draw_series(std::iter::once(PathElement::new(
                vec![project(&e.a), project(&e.b)],
                style,
            )))?;
            if top {
                let mid = Point3::from((e.a.coords + e.b.coords) / 2.0);
                let at = project(&mid);
                chart.draw_series(std::iter::once(Text::new(
                    format!("{label} {:.1} mm", e.used_distance_m * 1e3),
                    at,
                    (FAMILY, 13).into_font(),
                )))?;
            }
        }
        chart.draw_series([
            Circle::new(project(&tr.centre), 7, YELLOW.filled()),
            Circle::new(project(&tr.centre), 7, BLACK.stroke_width(1)),
        ])?;
        if s.shift_m > 0.0 {
            chart.draw_series([Circle::new(project(&s.shifted_centre), 4, RED.filled())])?;
        }
    }
    // The optimal grasp: its centre and, for a box, its axis as wide as the planned grasp.
    let blue = RGBColor(0, 90, 255);
    let oc = ex.optimal.centre;
    let width = grasp.map(|g| g.width_m).filter(|w| *w > 0.0).unwrap_or(0.06);
    if let Some(a) = fixed_axis(&ex.optimal) {
        let (p, q) = (oc - a * (width / 2.0), oc + a * (width / 2.0));
        chart.draw_series(std::iter::once(PathElement::new(
            vec![project(&p), project(&q)],
            blue.stroke_width(3),
        )))?;
    }
    chart.draw_series([Circle::new(project(&oc), 6, blue.stroke_width(2))])?;
    if let Some(g) = grasp {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![project(&g.p1), project(&g.p2)],
            RGBColor(0, 160, 0).stroke_width(2),
        )))?;
        for p in [&g.p1, &g.p2] {
            chart.draw_series([
                Circle::new(project(p), 6, GREEN.filled()),
                Circle::new(project(p), 6, BLACK.stroke_width(1)),
            ])?;
        }
    }
    if top {
        let legend = "laser red, stereo blue (object darker), slab black, hull red, picked edge green, \
                      runner-ups orange, c yellow, c' red, p1/p2 green, optimal grasp blue";
        chart.draw_series(std::iter::once(Text::new(
            legend,
            (x.0 + 0.005, y.0 + 0.005),
            (FAMILY, 12).into_font(),
        )))?;
    }
    Ok(())
}
