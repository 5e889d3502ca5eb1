//! The reachability map of the placement region ([`crate::exec::reach`]) as files:
//! `reach.json` and `figures/reach.png`.

use crate::error::{Error, Result};
use crate::exec::reach::ReachMap;
use crate::plan_figure::FAMILY;
use crate::report::figures::render_png;
use plotters::prelude::*;
use std::path::Path;

/// Writes `figures/reach.png` (cells coloured by their reachable fraction, the arm base marked)
/// and `reach.json` into `out`.
///
/// # Errors
/// A file that cannot be written.
pub fn write_reach(out: &Path, map: &ReachMap) -> Result<()> {
    let figures = out.join("figures");
    std::fs::create_dir_all(&figures).map_err(|e| Error::io(&figures, e))?;
    let json_path = out.join("reach.json");
    let json =
        serde_json::to_string_pretty(map).map_err(|e| Error::io(&json_path, std::io::Error::other(e)))?;
    std::fs::write(&json_path, json).map_err(|e| Error::io(&json_path, e))?;
    render_png(&figures.join("reach.png"), (900, 800), |root| {
        let xs: Vec<f64> = map.cells.iter().map(|c| c.x_m).collect();
        let ys: Vec<f64> = map.cells.iter().map(|c| c.y_m).collect();
        let [nx, ny] = map.settings.cells;
        let dx = if nx > 1 {
            (xs[ny.max(1)] - xs[0]).abs()
        } else {
            0.05
        };
        let dy = if ny > 1 { (ys[1] - ys[0]).abs() } else { 0.05 };
        let lo_x = xs.iter().copied().fold(f64::INFINITY, f64::min) - dx;
        let hi_x = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max) + dx;
        let lo_y = ys.iter().copied().fold(f64::INFINITY, f64::min) - dy;
        let hi_y =
            (ys.iter().copied().fold(f64::NEG_INFINITY, f64::max) + dy).max(map.base_position_m[1] + 0.1);
        let family = FAMILY;
        let title = format!(
            "Reach: fraction of {} approach directions planned (tcp {:.2} m above the table); min {:.0} %, mean {:.0} %",
            map.cells.first().map_or(0, |c| c.total),
            map.settings.grasp_height_m,
            100.0 * map.min_fraction,
            100.0 * map.mean_fraction
        );
        let mut chart = ChartBuilder::on(root)
            .caption(title, (family, 16))
            .margin(20)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(lo_y..hi_y, lo_x..hi_x)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("world y [m] (arm side to the right)")
            .y_desc("world x [m] (sensors below)")
            .label_style((family, 12))
            .draw()
            .map_err(|e| e.to_string())?;
        for c in &map.cells {
            let f = c.fraction.clamp(0.0, 1.0);
            let colour = RGBColor((255.0 * (1.0 - f)) as u8, (200.0 * f + 40.0) as u8, 60);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [
                        (c.y_m - dy / 2.0, c.x_m - dx / 2.0),
                        (c.y_m + dy / 2.0, c.x_m + dx / 2.0),
                    ],
                    colour.filled(),
                )))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{:.0}", 100.0 * f),
                    (c.y_m - dy / 4.0, c.x_m),
                    (family, 14).into_font().color(&BLACK),
                )))
                .map_err(|e| e.to_string())?;
        }
        let b = map.base_position_m;
        chart
            .draw_series(std::iter::once(Circle::new((b[1], b[0]), 10, BLACK.filled())))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(Text::new(
                "arm base",
                (b[1] - 0.03, b[0] + 0.03),
                (family, 14).into_font(),
            )))
            .map_err(|e| e.to_string())?;
        Ok(())
    })
}
