//! The gripper figure (`graspsim gripper show`): the hand of a [`GripperSpec`] drawn from its
//! collision shapes, so a user can check a new gripper file before a campaign. Four panels: the
//! front view (looking along +x of the hand frame: the closing axis y across, the approach axis
//! z up) and the side view (looking along -y: x across, z up), each with the hand open
//! (`max_opening_m`) and closed (opening 0). Each shape is outlined (the pads darker than the
//! body), the TCP is a cross and the approach axis an arrow from behind the hand through the TCP.
//! Metres in the hand frame.

use super::{FAMILY, ensure_font, outline, primitive_outline_points};
use crate::error::{Error, Result};
use crate::grasp::collision::HandModel;
use crate::grasp::gripper::{GripperSpec, HandPart};
use crate::math::Point3;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Width and height of the picture, pixels.
const SIZE: (u32, u32) = (1200, 1000);

fn draw_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the gripper figure: {e}")),
    )
}

/// Which way a panel looks at the hand.
#[derive(Clone, Copy)]
enum Look {
    /// Along +x: y across, z up.
    Front,
    /// Along -y: x across, z up.
    Side,
}

impl Look {
    fn project(self, p: &Point3) -> (f64, f64) {
        match self {
            Look::Front => (p.y, p.z),
            Look::Side => (p.x, p.z),
        }
    }
}

/// The outlines of the hand's shapes at `opening` under `look`, each with whether it is a pad.
fn outlines(g: &GripperSpec, opening: f64, look: Look) -> Vec<(bool, Vec<(f64, f64)>)> {
    HandModel::new(g, opening, 0.0)
        .solids
        .iter()
        .map(|s| {
            let pad = matches!(s.part, Some(HandPart::Thumb) | Some(HandPart::Index));
            let points = primitive_outline_points(&s.shape, &s.pose);
            (pad, outline(&points, |p| look.project(p)))
        })
        .collect()
}

/// Draws the gripper figure of `g` as a PNG at `path`.
///
/// # Errors
/// [`Error::Io`] naming `path` when the file cannot be written or drawing fails.
///
/// # Examples
///
/// ```
/// use graspsim::grasp::GripperSpec;
///
/// # fn main() -> Result<(), Box<dyn std::error::Error>> {
/// let dir = tempfile::tempdir()?;
/// let png = dir.path().join("hand.png");
/// graspsim::plan_figure::hand::draw_gripper_figure(&GripperSpec::default_hand(), &png)?;
/// assert!(std::fs::metadata(&png)?.len() > 1000);
/// # Ok(())
/// # }
/// ```
pub fn draw_gripper_figure(g: &GripperSpec, path: &Path) -> Result<()> {
    ensure_font().map_err(|e| draw_err(path, e))?;
    let root = BitMapBackend::new(path, SIZE).into_drawing_area();
    root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
    let (title, body) = root.split_vertically(50);
    title
        .draw(&Text::new(
            format!(
                "{}: opening 0 .. {:.0} mm, grip {:.0} N (hand frame: TCP at 0, +z approach, +y closing)",
                g.name,
                g.max_opening_m * 1000.0,
                g.grip_force_n
            ),
            (20, 15),
            (FAMILY, 22),
        ))
        .map_err(|e| draw_err(path, e))?;
    // One window for all four panels (equal scales), around every outline and the axis arrow.
    let panels = [
        (Look::Front, g.max_opening_m, "front view, open"),
        (Look::Front, 0.0, "front view, closed"),
        (Look::Side, g.max_opening_m, "side view, open"),
        (Look::Side, 0.0, "side view, closed"),
    ];
    let drawn: Vec<_> = panels
        .iter()
        .map(|(look, opening, _)| outlines(g, *opening, *look))
        .collect();
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for (_, poly) in drawn.iter().flatten() {
        for &(x, y) in poly {
            lo = (lo.0.min(x), lo.1.min(y));
            hi = (hi.0.max(x), hi.1.max(y));
        }
    }
    let pad = 0.02;
    let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0 + pad).max(0.05);
    let centre = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
    let window = (
        (centre.0 - half, centre.0 + half),
        (centre.1 - half, centre.1 + half),
    );
    let tail = lo.1 - pad / 2.0;
    for (area, ((look, _, caption), shapes)) in
        body.split_evenly((2, 2)).iter().zip(panels.iter().zip(&drawn))
    {
        draw_panel(area, *look, caption, shapes, window, tail).map_err(|e| draw_err(path, e))?;
    }
    root.present().map_err(|e| draw_err(path, e))?;
    Ok(())
}

type PanelResult = std::result::Result<(), Box<dyn std::error::Error>>;

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    look: Look,
    caption: &str,
    shapes: &[(bool, Vec<(f64, f64)>)],
    window: ((f64, f64), (f64, f64)),
    tail: f64,
) -> PanelResult {
    let (x, y) = window;
    let across = match look {
        Look::Front => "y (closing axis), m",
        Look::Side => "x, m",
    };
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FAMILY, 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(across)
        .y_desc("z (approach), m")
        .label_style((FAMILY, 13))
        .axis_desc_style((FAMILY, 15))
        .draw()?;
    let body = RGBColor(120, 130, 150);
    let pads = RGBColor(20, 20, 20);
    for (pad, poly) in shapes {
        let colour = if *pad { pads } else { body };
        chart.draw_series(std::iter::once(PathElement::new(
            poly.clone(),
            colour.stroke_width(2),
        )))?;
    }
    // The approach axis: from behind the hand through the TCP, an arrowhead beyond it.
    let red = RGBColor(200, 30, 30);
    let tip = (y.1 - y.0) * 0.04;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, tail), (0.0, tip * 3.0)],
        red.stroke_width(2),
    )))?;
    chart.draw_series(std::iter::once(Polygon::new(
        vec![(-tip / 2.0, tip * 2.0), (tip / 2.0, tip * 2.0), (0.0, tip * 3.0)],
        red.filled(),
    )))?;
    // The TCP: a cross at the origin.
    let blue = RGBColor(20, 80, 220);
    let c = tip / 1.5;
    for seg in [vec![(-c, 0.0), (c, 0.0)], vec![(0.0, -c), (0.0, c)]] {
        chart.draw_series(std::iter::once(PathElement::new(seg, blue.stroke_width(3))))?;
    }
    chart.draw_series(std::iter::once(Text::new(
        "TCP",
        (c * 1.3, c * 1.3),
        (FAMILY, 15).into_font().color(&blue),
    )))?;
    Ok(())
}
