//! The plan figure (like the paper's Fig. 6-8): a top view of the cloud projected on the table
//! plane with each object's cutting-plane hull (black corners joined by lines in the object's
//! colour), the centre c (yellow), the shifted centre (red) when the gripper check moved it, the
//! two grasp points (green), the gripper's outline (pads dark, palm and wrist light, in the
//! object's colour) at the chosen pose and, where a campaign trial knows it, the judge's optimal
//! grasp (magenta); beside it a side view (height above the table against the same horizontal
//! axis). Every object is named (the scene's instance names where the caller knows them, else
//! `object 1..n`, object k being PLAN.json's `objects[k-1]`) and has its own colour; a legend
//! under the views explains every mark. With more than [`MAX_OBJECTS_IN_ONE_VIEW`] objects a row
//! of zoomed top views, one per object (small multiples), follows the two views.
//!
//! The views use the table's frame: up = the table normal (or the cloud's +z without a table),
//! the horizontal axes the cloud's x and y made perpendicular to up. Metres on both axes, equal
//! scale.

use crate::cloud::PointCloud;
use crate::error::{Error, Result};
use crate::geometry::hull::convex_hull_2d;
use crate::grasp::collision::{HandModel, PrimitiveShape};
use crate::grasp::gripper::{GripperSpec, HandPart};
use crate::grasp::plan::GraspPlan;
use crate::math::{Point2, Point3, Vector3, any_orthogonal};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

pub mod hand;
mod legend;

/// More objects than this get one zoomed top view each under the two views (small multiples).
pub const MAX_OBJECTS_IN_ONE_VIEW: usize = 4;
/// Zoomed views per row.
const GRID_COLUMNS: usize = 4;
/// Height of a row of zoomed views, pixels.
const GRID_ROW_HEIGHT: u32 = 400;

/// What a plan figure says beyond the plan: the objects' names and the judge's optimal grasps.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FigureLabels {
    /// The name of each plan object in the plan's order (PLAN.json's `objects[k]`); a missing or
    /// empty name is drawn as `object k+1`.
    pub names: Vec<String>,
    /// The optimal grasps to draw, each with the index of the plan object it belongs to.
    pub optimal: Vec<(usize, OptimalMark)>,
}

/// An optimal grasp to draw, in the cloud's frame: a centre, its optimal axes (unit; empty for
/// a body of revolution, whose every horizontal axis through the centre is optimal) and the
/// opening across them, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct OptimalMark {
    /// Midpoint of the optimal grasp, cloud frame, metres.
    pub centre: Point3,
    /// The optimal axes (unit, cloud frame); empty: every horizontal axis.
    pub axes: Vec<Vector3>,
    /// The object's width across the axis, metres.
    pub width_m: f64,
}

/// The name of every plan object: `labels.names[k]` where given and not empty, else `object k+1`.
fn object_names(plan: &GraspPlan, labels: &FigureLabels) -> Vec<String> {
    (0..plan.objects.len())
        .map(|k| match labels.names.get(k) {
            Some(n) if !n.is_empty() => n.clone(),
            _ => format!("object {}", k + 1),
        })
        .collect()
}

/// Width of the PNG, pixels.
const WIDTH: u32 = 1600;
/// Height of the PNG, pixels.
const HEIGHT: u32 = 800;
/// At most this many cloud points are drawn (an even subsample beyond).
const MAX_DRAWN_POINTS: usize = 300_000;

/// DejaVu Sans (see `assets/fonts/DejaVu-LICENSE`), compiled in.
pub(crate) const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// The font family name the figures use; [`ensure_font`] registers [`FONT`] under it.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers [`FONT`] as [`FAMILY`] with plotters (once per process); every figure the crate draws
/// (these, the plan figure, the reach and sensitivity charts) calls this, the one place the font
/// is embedded and registered.
///
/// # Errors
/// A message when the compiled-in font does not parse (it always does for the shipped file).
pub(crate) fn ensure_font() -> std::result::Result<(), String> {
    static REGISTERED: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
                .map_err(|_| "the compiled-in DejaVu Sans does not parse".to_string())
        })
        .clone()
}

/// The frame of the views: up and two horizontal unit axes (e1 → image right, e2 → image up in
/// the top view), and the table's height along up.
#[derive(Debug, Clone, Copy)]
struct ViewFrame {
    e1: Vector3,
    e2: Vector3,
    up: Vector3,
    base: f64,
}

impl ViewFrame {
    fn new(plan: &GraspPlan) -> Self {
        let (up, base) = match &plan.table {
            Some(t) => match t.normal.try_normalize(1e-12) {
                Some(n) => (n, t.offset / t.normal.norm()),
                None => (Vector3::z(), 0.0),
            },
            None => (Vector3::z(), 0.0),
        };
        let x = Vector3::x() - up * up.dot(&Vector3::x());
        let e1 = x.try_normalize(1e-6).unwrap_or_else(|| any_orthogonal(&up));
        ViewFrame {
            e1,
            e2: up.cross(&e1),
            up,
            base,
        }
    }

    fn top(&self, p: &Point3) -> (f64, f64) {
        (self.e1.dot(&p.coords), self.e2.dot(&p.coords))
    }

    fn side(&self, p: &Point3) -> (f64, f64) {
        (self.e1.dot(&p.coords), self.up.dot(&p.coords) - self.base)
    }
}

fn finite(p: &Point3) -> bool {
    p.coords.iter().all(|v| v.is_finite())
}

/// Bounds (min, max) of 2D points, grown by `margin`; a default window when there are none.
fn bounds(points: impl Iterator<Item = (f64, f64)>, margin: f64) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        return ((-0.5, 0.5), (-0.5, 0.5));
    }
    ((x0 - margin, x1 + margin), (y0 - margin, y1 + margin))
}

/// Grows the shorter range so that x and y have the same metres per pixel in a `w` × `h` area.
fn equal_aspect(x: (f64, f64), y: (f64, f64), w: f64, h: f64) -> ((f64, f64), (f64, f64)) {
    let (sx, sy) = ((x.1 - x.0).max(1e-6), (y.1 - y.0).max(1e-6));
    let scale = (sx / w).max(sy / h);
    let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
    (
        (cx - scale * w / 2.0, cx + scale * w / 2.0),
        (cy - scale * h / 2.0, cy + scale * h / 2.0),
    )
}

/// The cloud-frame corners (or rim points) of a hand primitive at a hand pose.
fn primitive_outline_points(shape: &PrimitiveShape, pose: &crate::math::Iso3) -> Vec<Point3> {
    let mut out = Vec::new();
    match shape {
        PrimitiveShape::Cuboid(c) => {
            let h = c.half_extents;
            for k in 0..8 {
                let l = Point3::new(
                    if k & 1 == 0 { -h.x } else { h.x },
                    if k & 2 == 0 { -h.y } else { h.y },
                    if k & 4 == 0 { -h.z } else { h.z },
                );
                out.push(pose * l);
            }
        }
        PrimitiveShape::Cylinder(c) => {
            for k in 0..24 {
                let a = k as f64 / 24.0 * std::f64::consts::TAU;
                for y in [-c.half_height, c.half_height] {
                    out.push(pose * Point3::new(c.radius * a.cos(), y, c.radius * a.sin()));
                }
            }
        }
        PrimitiveShape::Ball(b) => sphere_points(&mut out, pose, b.radius, 0.0),
        PrimitiveShape::Capsule { half_height, radius } => {
            for y in [-half_height, *half_height] {
                sphere_points(&mut out, pose, *radius, y);
            }
        }
    }
    out
}

/// Points on three great circles of a sphere of `radius` centred at local (0, `y`, 0): its
/// outline under any of the plan's axis-aligned projections.
fn sphere_points(out: &mut Vec<Point3>, pose: &crate::math::Iso3, radius: f64, y: f64) {
    for k in 0..24 {
        let a = k as f64 / 24.0 * std::f64::consts::TAU;
        let (c, s) = (radius * a.cos(), radius * a.sin());
        for l in [
            Point3::new(c, y + s, 0.0),
            Point3::new(c, y, s),
            Point3::new(0.0, y + c, s),
        ] {
            out.push(pose * l);
        }
    }
}

/// The 2D outline (closed convex polygon) of 3D points under a projection.
fn outline(points: &[Point3], project: impl Fn(&Point3) -> (f64, f64)) -> Vec<(f64, f64)> {
    let flat: Vec<Point2> = points
        .iter()
        .map(&project)
        .map(|(x, y)| Point2::new(x, y))
        .collect();
    let mut poly: Vec<(f64, f64)> = convex_hull_2d(&flat)
        .into_iter()
        .map(|i| (flat[i].x, flat[i].y))
        .collect();
    if let Some(&first) = poly.first() {
        poly.push(first);
    }
    poly
}

/// The part of the segment a–b inside the window `x` × `y` (Liang–Barsky), if any: marks are
/// cut at a panel's edge instead of piling up on it.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    x: (f64, f64),
    y: (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x.0),
        (dx, x.1 - a.0),
        (-dy, a.1 - y.0),
        (dy, y.1 - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some(((a.0 + t0 * dx, a.1 + t0 * dy), (a.0 + t1 * dx, a.1 + t1 * dy)))
}

/// The visible pieces of the polyline `line` in the window, one two-point path per segment.
fn clipped(line: &[(f64, f64)], x: (f64, f64), y: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    line.windows(2)
        .filter_map(|w| clip_segment(w[0], w[1], x, y))
        .map(|(a, b)| vec![a, b])
        .collect()
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the plan figure: {e}")),
    )
}

/// Which view a panel shows.
#[derive(Clone, Copy, PartialEq)]
enum View {
    Top,
    Side,
}

/// Draws the plan figure of `plan` over `cloud` as a PNG at `path` (see the module docs), its
/// objects named `object 1..n`. `gripper` gives the hand outline at each grasp's pose.
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written or drawing fails.
///
/// # Examples
///
/// ```
/// use graspsim::cloud::synthetic::synthetic_table_scene;
/// use graspsim::grasp::GripperSpec;
/// use graspsim::grasp::planner::{GraspPlanner, PaperPlanner};
/// use graspsim::plan_figure::draw_plan_figure;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let (cloud, _) = synthetic_table_scene(20_000, 4); // world frame, metres
/// let gripper = GripperSpec::default_hand();
/// let plan = PaperPlanner::default().plan(&cloud, &gripper)?;
///
/// let dir = tempfile::tempdir()?;
/// let png = dir.path().join("plan.png");
/// draw_plan_figure(&cloud, &plan, &gripper, &png)?;
/// let bytes = std::fs::read(&png)?;
/// assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
/// // 1600 pixels wide: the top view beside the side view; the legend (and, with more than four
/// // objects, a row of zoomed views) below them.
/// assert_eq!(&bytes[16..20], &[0, 0, 0x06, 0x40]);
/// assert!(u32::from_be_bytes(bytes[20..24].try_into()?) > 800);
/// # Ok(())
/// # }
/// ```
pub fn draw_plan_figure(
    cloud: &PointCloud,
    plan: &GraspPlan,
    gripper: &GripperSpec,
    path: &Path,
) -> Result<()> {
    draw_plan_figure_with(cloud, plan, gripper, &FigureLabels::default(), path)
}

/// [`draw_plan_figure`] with the objects' names and the judge's optimal grasps of `labels`.
///
/// # Errors
/// As [`draw_plan_figure`].
pub fn draw_plan_figure_with(
    cloud: &PointCloud,
    plan: &GraspPlan,
    gripper: &GripperSpec,
    labels: &FigureLabels,
    path: &Path,
) -> Result<()> {
    ensure_font().map_err(|e| plot_err(path, e))?;
    let names = object_names(plan, labels);
    let n = plan.objects.len();
    let grid_rows = if n > MAX_OBJECTS_IN_ONE_VIEW {
        n.div_ceil(GRID_COLUMNS) as u32
    } else {
        0
    };
    let key_height = legend::height(n);
    let total = HEIGHT + grid_rows * GRID_ROW_HEIGHT + key_height;
    let root = BitMapBackend::new(path, (WIDTH, total)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (views, rest) = root.split_vertically(HEIGHT);
    let (left, right) = views.split_horizontally(WIDTH / 2);
    let frame = ViewFrame::new(plan);
    let overview = Panel {
        focus: None,
        names: &names,
        optimal: &labels.optimal,
        detailed: n <= MAX_OBJECTS_IN_ONE_VIEW,
    };
    draw_panel(&left, View::Top, cloud, plan, gripper, &frame, &overview).map_err(|e| plot_err(path, e))?;
    draw_panel(&right, View::Side, cloud, plan, gripper, &frame, &overview).map_err(|e| plot_err(path, e))?;
    let key = if grid_rows > 0 {
        let (grid, key) = rest.split_vertically(grid_rows * GRID_ROW_HEIGHT);
        for (i, cell) in grid
            .split_evenly((grid_rows as usize, GRID_COLUMNS))
            .iter()
            .enumerate()
            .take(n)
        {
            let zoomed = Panel {
                focus: Some(i),
                ..overview
            };
            draw_panel(cell, View::Top, cloud, plan, gripper, &frame, &zoomed)
                .map_err(|e| plot_err(path, e))?;
        }
        key
    } else {
        rest
    };
    legend::draw(&key, &names, !labels.optimal.is_empty(), FAMILY).map_err(|e| plot_err(path, e))?;
    root.present().map_err(|e| plot_err(path, e))?;
    Ok(())
}

/// What one panel shows: all objects (`focus` none) or zoomed on one, the names, the optimal
/// grasps, and whether each object's label carries its width and roll.
#[derive(Clone, Copy)]
struct Panel<'a> {
    focus: Option<usize>,
    names: &'a [String],
    optimal: &'a [(usize, OptimalMark)],
    detailed: bool,
}

/// The label of object `i`: its name, with `detailed` its opening and roll (or why infeasible).
fn object_label(plan: &GraspPlan, names: &[String], i: usize, detailed: bool) -> String {
    let g = &plan.objects[i].grasp;
    if !detailed {
        return names[i].clone();
    }
    let status = match g.reason {
        None => format!("roll {:+.1}°", g.roll_deg),
        Some(r) => r.as_str().to_string(),
    };
    format!("{}: w {:.0} mm, {}", names[i], g.width_m * 1e3, status)
}

/// The 2D polyline(s) of an optimal grasp mark under `project`: one segment per axis across the
/// width through the centre; for a body of revolution the circle of its width about the centre
/// in the top view and the horizontal diameter in the side view.
fn optimal_lines(mark: &OptimalMark, frame: &ViewFrame, view: View) -> Vec<Vec<(f64, f64)>> {
    let project = |p: &Point3| match view {
        View::Top => frame.top(p),
        View::Side => frame.side(p),
    };
    let half = mark.width_m / 2.0;
    if !mark.axes.is_empty() {
        return mark
            .axes
            .iter()
            .map(|a| {
                vec![
                    project(&(mark.centre - a * half)),
                    project(&(mark.centre + a * half)),
                ]
            })
            .collect();
    }
    match view {
        View::Top => vec![
            (0..=32)
                .map(|k| {
                    let t = k as f64 / 32.0 * std::f64::consts::TAU;
                    project(&(mark.centre + (frame.e1 * t.cos() + frame.e2 * t.sin()) * half))
                })
                .collect(),
        ],
        View::Side => vec![vec![
            project(&(mark.centre - frame.e1 * half)),
            project(&(mark.centre + frame.e1 * half)),
        ]],
    }
}

type PanelResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    view: View,
    cloud: &PointCloud,
    plan: &GraspPlan,
    gripper: &GripperSpec,
    frame: &ViewFrame,
    panel: &Panel<'_>,
) -> PanelResult {
    let project = |p: &Point3| match view {
        View::Top => frame.top(p),
        View::Side => frame.side(p),
    };
    // Window: the objects (boxes, hulls, grasp points) with a margin; the whole cloud when no
    // object was found.
    let mut focus: Vec<(f64, f64)> = Vec::new();
    for (i, o) in plan.objects.iter().enumerate() {
        if panel.focus.is_some_and(|f| f != i) {
            continue;
        }
        let b = &o.bbox;
        for k in 0..8 {
            let l = Vector3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 } * b.half_extents.x,
                if k & 2 == 0 { -1.0 } else { 1.0 } * b.half_extents.y,
                if k & 4 == 0 { -1.0 } else { 1.0 } * b.half_extents.z,
            );
            focus.push(project(&(b.centre + b.rotation * l)));
        }
        focus.push(project(&o.grasp.p1));
        focus.push(project(&o.grasp.p2));
    }
    if view == View::Side {
        focus.push((focus.first().map(|f| f.0).unwrap_or(0.0), 0.0));
    }
    if focus.is_empty() {
        focus = cloud.points.iter().filter(|p| finite(p)).map(project).collect();
    }
    let margin = if panel.focus.is_some() { 0.03 } else { 0.08 };
    let (x, y) = bounds(focus.into_iter(), margin);
    let (w, h) = area.dim_in_pixel();
    let (x, mut y) = equal_aspect(x, y, w as f64 - 90.0, h as f64 - 90.0);
    if view == View::Side {
        // Keep the table near the bottom edge rather than in the middle.
        let span = y.1 - y.0;
        y = (-0.05, span - 0.05);
    }
    let title = match (view, panel.focus) {
        (_, Some(i)) => object_label(plan, panel.names, i, true),
        (View::Top, None) => "top view (on the table plane)".to_string(),
        (View::Side, None) => "side view (height above the table)".to_string(),
    };
    let caption_size = if panel.focus.is_some() { 17 } else { 22 };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, caption_size))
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

    // Cloud points, coloured when the cloud has colour, else grey.
    let stride = cloud.points.len().div_ceil(MAX_DRAWN_POINTS).max(1);
    let inside = |(px, py): (f64, f64)| px >= x.0 && px <= x.1 && py >= y.0 && py <= y.1;
    let grey = RGBColor(150, 150, 150);
    chart.draw_series(
        cloud
            .points
            .iter()
            .enumerate()
            .step_by(stride)
            .filter_map(|(i, p)| {
                let q = project(p);
                if !finite(p) || !inside(q) {
                    return None;
                }
                let c = match &cloud.colors {
                    Some(cs) => cs.get(i).map(|c| RGBColor(c[0], c[1], c[2])).unwrap_or(grey),
                    None => grey,
                };
                Some(Pixel::new(q, c))
            }),
    )?;
    if view == View::Side {
        chart.draw_series(LineSeries::new([(x.0, 0.0), (x.1, 0.0)], BLACK.stroke_width(2)))?;
    }

    for (i, o) in plan.objects.iter().enumerate() {
        let g = &o.grasp;
        let own = legend::object_colour(i);
        // The hand's outline at the chosen pose, opened as it approaches.
        let hand = HandModel::new(gripper, g.approach_opening_m, 0.0);
        for s in &hand.solids {
            let colour = match s.part {
                Some(HandPart::Thumb) | Some(HandPart::Index) => own,
                _ => legend::light(own),
            };
            let poly = outline(&primitive_outline_points(&s.shape, &(g.tcp * s.pose)), project);
            chart.draw_series(
                clipped(&poly, x, y)
                    .into_iter()
                    .map(|piece| PathElement::new(piece, colour.stroke_width(2))),
            )?;
        }
        // The cutting-plane hull: black points joined by red lines (one segment per edge: a thick
        // polyline would draw miter spikes at the hairpin turns of a thin hull).
        let hull: Vec<(f64, f64)> = o.hull.iter().map(project).collect();
        if hull.len() >= 2 {
            let edges = (0..hull.len()).map(|i| (hull[i], hull[(i + 1) % hull.len()]));
            chart.draw_series(
                edges
                    .filter_map(|(a, b)| clip_segment(a, b, x, y))
                    .map(|(a, b)| PathElement::new(vec![a, b], own.stroke_width(2))),
            )?;
        }
        chart.draw_series(
            hull.iter()
                .filter(|&&q| inside(q))
                .map(|&q| Circle::new(q, 3, BLACK.filled())),
        )?;
        // The judge's optimal grasp of this object, under the grasp points.
        for (_, mark) in panel.optimal.iter().filter(|(k, _)| *k == i) {
            for line in optimal_lines(mark, frame, view) {
                chart.draw_series(
                    clipped(&line, x, y)
                        .into_iter()
                        .map(|piece| PathElement::new(piece, legend::OPTIMAL.stroke_width(3))),
                )?;
            }
        }
        // Centre c (yellow), shifted centre (red), grasp points (green).
        let c = project(&o.centre);
        if inside(c) {
            chart.draw_series([
                Circle::new(c, 7, YELLOW.filled()),
                Circle::new(c, 7, BLACK.stroke_width(1)),
            ])?;
        }
        if g.centre_shift_m > 0.0 {
            // Smaller than c, so both show where they coincide in the top view.
            let shifted = project(&Point3::from((g.p1.coords + g.p2.coords) / 2.0));
            if inside(shifted) {
                chart.draw_series([Circle::new(shifted, 4, RED.filled())])?;
            }
        }
        for q in [project(&g.p1), project(&g.p2)]
            .into_iter()
            .filter(|&q| inside(q))
        {
            chart.draw_series([
                Circle::new(q, 6, GREEN.filled()),
                Circle::new(q, 6, BLACK.stroke_width(1)),
            ])?;
        }
        if view == View::Top && panel.focus.is_none() && inside(c) {
            let label = object_label(plan, panel.names, i, panel.detailed);
            let at = (
                c.0 + 0.01,
                c.1 + o.bbox.half_extents.y.max(o.bbox.half_extents.x) + 0.02,
            );
            let font = (FAMILY, 15).into_font().color(&own);
            chart.draw_series(std::iter::once(Text::new(label, at, font)))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aspect_is_equal() {
        let (x, y) = equal_aspect((0.0, 1.0), (0.0, 0.1), 800.0, 400.0);
        assert!(((x.1 - x.0) / 800.0 - (y.1 - y.0) / 400.0).abs() < 1e-12);
        assert!(x.1 - x.0 >= 1.0 && y.1 - y.0 >= 0.1);
        assert_eq!(bounds(std::iter::empty(), 0.1), ((-0.5, 0.5), (-0.5, 0.5)));
    }

    #[test]
    fn segments_are_cut_at_the_window() {
        let (x, y) = ((0.0, 1.0), (0.0, 1.0));
        assert_eq!(
            clip_segment((-1.0, 0.5), (2.0, 0.5), x, y),
            Some(((0.0, 0.5), (1.0, 0.5)))
        );
        assert_eq!(
            clip_segment((0.2, 0.2), (0.4, 0.6), x, y),
            Some(((0.2, 0.2), (0.4, 0.6)))
        );
        assert_eq!(clip_segment((2.0, 0.0), (3.0, 1.0), x, y), None);
        assert_eq!(
            clipped(&[(0.5, 0.5), (0.5, 2.0), (2.0, 2.0)], x, y),
            vec![vec![(0.5, 0.5), (0.5, 1.0)]]
        );
    }

    #[test]
    fn empty_plan_draws() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("empty.png");
        let plan = GraspPlan {
            objects: vec![],
            table: None,
            timings_ms: Default::default(),
            front_end: Default::default(),
        };
        draw_plan_figure(&PointCloud::default(), &plan, &GripperSpec::default_hand(), &path).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        let bad = dir.path().join("no_such_dir").join("x.png");
        assert!(draw_plan_figure(&PointCloud::default(), &plan, &GripperSpec::default_hand(), &bad).is_err());
    }
}
