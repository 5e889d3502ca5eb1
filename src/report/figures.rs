//! The report's figures (PNG, plotters bitmap backend, text in the shipped DejaVu Sans):
//! Table 2 and Table 3 as bar charts with the simulation beside the paper, and the outcome
//! breakdown as stacked bars.
//!
//! Pixels are drawn into a buffer and encoded with `image`, so every failure is an error naming
//! the file. Text uses only the font compiled into the binary (`crate::plan_figure::FONT`), never
//! system fonts.

use crate::campaign::record::TrialRecord;
use crate::campaign::spec::{Modality, TrialKind};
use crate::error::{Error, Result};
use crate::exec::Outcome;
use crate::plan_figure::{FAMILY, ensure_font};
use crate::report::paper;
use crate::report::paper::ordered_objects;
use crate::report::summary::{Count, Summary};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The figures written by `write_figures`: file name in `figures/` and caption.
pub const FIGURES: [(&str, &str); 3] = [
    (
        "table2.png",
        "Table 2: grasp points on the optimal grasp, simulation beside the paper",
    ),
    (
        "table3.png",
        "Table 3: robot grasp rate, simulation beside the paper",
    ),
    ("outcomes.png", "Outcomes per object and planner"),
];

/// Colour of each modality.
fn modality_colour(m: Modality) -> RGBColor {
    match m {
        Modality::Laser => RGBColor(214, 39, 40),
        Modality::Stereo => RGBColor(31, 119, 180),
        Modality::Both => RGBColor(44, 160, 44),
    }
}

/// Colour of each outcome (success green, planning failures warm, execution failures cool).
fn outcome_colour(o: Outcome) -> RGBColor {
    match o {
        Outcome::Success => RGBColor(44, 160, 44),
        Outcome::OnOptimalGrasp => RGBColor(152, 223, 138),
        Outcome::OffOptimalGrasp => RGBColor(219, 219, 141),
        Outcome::NoObjectFound => RGBColor(127, 127, 127),
        Outcome::NoFeasibleGrasp => RGBColor(255, 127, 14),
        Outcome::TooWide => RGBColor(188, 189, 34),
        Outcome::IkFailed => RGBColor(148, 103, 189),
        Outcome::PathBlocked => RGBColor(197, 176, 213),
        Outcome::CollisionOnApproach => RGBColor(214, 39, 40),
        Outcome::Missed => RGBColor(31, 119, 180),
        Outcome::SlippedWhileLifting => RGBColor(23, 190, 207),
        Outcome::DroppedWhileHolding => RGBColor(158, 218, 229),
        Outcome::SimUnstable => RGBColor(140, 86, 75),
        Outcome::TimeLimit => RGBColor(227, 119, 194),
        Outcome::PlannerError => RGBColor(255, 187, 120),
        Outcome::Crashed => RGBColor(0, 0, 0),
    }
}

/// A plotters failure as an error naming the figure file.
fn draw_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::io(
        path,
        std::io::Error::other(format!("drawing the figure failed: {e}")),
    )
}

/// Draws into an RGB buffer of `size` pixels with `draw`, then writes it to `path` as PNG.
pub(crate) fn render_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> std::result::Result<(), String>,
) -> Result<()> {
    ensure_font().map_err(|e| draw_err(path, e))?;
    let (w, h) = size;
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let backend =
            BitMapBackend::with_buffer_and_format(&mut buffer, size).map_err(|e| draw_err(path, e))?;
        let root = backend.into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(path, e))?;
        draw(&root).map_err(|e| draw_err(path, e))?;
        root.present().map_err(|e| draw_err(path, e))?;
    }
    let mut png = Vec::new();
    image::ImageEncoder::write_image(
        image::codecs::png::PngEncoder::new(&mut png),
        &buffer,
        w,
        h,
        image::ExtendedColorType::Rgb8,
    )
    .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    std::fs::write(path, png).map_err(|e| Error::io(path, e))
}

/// A legend row: swatches and labels drawn left to right in `area`.
fn legend_row(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    entries: &[(String, ShapeStyle)],
) -> std::result::Result<(), String> {
    let style = TextStyle::from((FAMILY, 15).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
    let (mut x, y) = (70i32, 14i32);
    for (label, swatch) in entries {
        area.draw(&Rectangle::new([(x, y - 7), (x + 16, y + 7)], *swatch))
            .map_err(|e| e.to_string())?;
        area.draw(&Rectangle::new(
            [(x, y - 7), (x + 16, y + 7)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| e.to_string())?;
        area.draw(&Text::new(label.clone(), (x + 22, y), style.clone()))
            .map_err(|e| e.to_string())?;
        let width = area
            .estimate_text_size(label, &style)
            .map(|(w, _)| w as i32)
            .unwrap_or(8 * label.len() as i32);
        x += 22 + width + 24;
    }
    Ok(())
}

/// A bar to draw: x span in group units, height (fraction), style, optional Wilson interval.
struct Bar {
    x0: f64,
    x1: f64,
    value: f64,
    style: ShapeStyle,
    interval: Option<(f64, f64)>,
}

/// Grouped bars of rates (percent axis) with one label per group under the x axis.
fn grouped_rate_chart(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    title: &str,
    y_desc: &str,
    groups: &[String],
    bars: &[Bar],
    legend: &[(String, ShapeStyle)],
) -> std::result::Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (top, body) = root.split_vertically(70);
    top.draw(&Text::new(
        title.to_string(),
        (70, 12),
        TextStyle::from((FAMILY, 22).into_font()).pos(Pos::new(HPos::Left, VPos::Top)),
    ))
    .map_err(|x| e(&x))?;
    let (_, legend_area) = top.split_vertically(40);
    legend_row(&legend_area, legend)?;
    let n = groups.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&body)
        .margin_left(10)
        .margin_right(20)
        .margin_top(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..n, 0f64..105f64)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .x_label_formatter(&|_| String::new())
        .y_desc(y_desc)
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 15))
        .draw()
        .map_err(|x| e(&x))?;
    for bar in bars {
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(bar.x0, 0.0), (bar.x1, bar.value * 100.0)],
                bar.style,
            )))
            .map_err(|x| e(&x))?;
        if let Some((lo, hi)) = bar.interval {
            // Whisker with caps (plotters' ErrorBar needs a feature the crate does not enable).
            let x = (bar.x0 + bar.x1) / 2.0;
            let cap = (bar.x1 - bar.x0) * 0.3;
            let (lo, hi) = (lo * 100.0, hi * 100.0);
            let lines = [
                vec![(x, lo), (x, hi)],
                vec![(x - cap, lo), (x + cap, lo)],
                vec![(x - cap, hi), (x + cap, hi)],
            ];
            chart
                .draw_series(
                    lines
                        .into_iter()
                        .map(|l| PathElement::new(l, BLACK.stroke_width(1))),
                )
                .map_err(|x| e(&x))?;
        }
    }
    let label_style = TextStyle::from((FAMILY, 14).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    for (i, name) in groups.iter().enumerate() {
        let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
        root.draw(&Text::new(name.clone(), (px, py + 8), label_style.clone()))
            .map_err(|x| e(&x))?;
    }
    if groups.is_empty() {
        let (px, py) = chart.backend_coord(&(0.5, 50.0));
        root.draw(&Text::new("no trials", (px, py), label_style))
            .map_err(|x| e(&x))?;
    }
    Ok(())
}

/// The simulation's bar style (solid) and the paper's (light fill, coloured border).
fn sim_and_paper_styles(colour: RGBColor) -> (ShapeStyle, ShapeStyle) {
    (colour.filled(), colour.mix(0.3).filled())
}

/// Table 2: per object, laser/stereo/both, simulation (with Wilson interval) beside the paper.
pub(crate) fn table2_figure(path: &Path, summary: &Summary) -> Result<()> {
    let mut groups = ordered_objects(summary.table2.per_object.keys());
    groups.push("Overall".into());
    let mut bars = Vec::new();
    let width = 0.8 / 6.0;
    for (i, object) in groups.iter().enumerate() {
        let overall = i + 1 == groups.len();
        for (j, m) in Modality::ALL.iter().enumerate() {
            let (sim_style, paper_style) = sim_and_paper_styles(modality_colour(*m));
            let key = if overall {
                format!("table2.overall.{m}")
            } else {
                format!("table2.per_object.{object}.{m}")
            };
            let x = i as f64 + 0.1 + (2 * j) as f64 * width;
            if let Some(c) = summary.counts.get(&key).filter(|c| c.n > 0) {
                bars.push(Bar {
                    x0: x,
                    x1: x + width,
                    value: ratio(c),
                    style: sim_style,
                    interval: c.interval(),
                });
            }
            let paper_rate = if overall {
                let (l, s, b) = paper::TABLE2_OVERALL;
                Some(match m {
                    Modality::Laser => l,
                    Modality::Stereo => s,
                    Modality::Both => b,
                })
            } else {
                paper::table2_row(object).map(|r| match m {
                    Modality::Laser => r.laser,
                    Modality::Stereo => r.stereo,
                    Modality::Both => r.both,
                })
            };
            if let Some(p) = paper_rate {
                bars.push(Bar {
                    x0: x + width,
                    x1: x + 2.0 * width,
                    value: p,
                    style: paper_style,
                    interval: None,
                });
            }
        }
    }
    let legend: Vec<(String, ShapeStyle)> = Modality::ALL
        .iter()
        .flat_map(|m| {
            let (s, p) = sim_and_paper_styles(modality_colour(*m));
            [
                (format!("{m} (simulation, 95 % CI)"), s),
                (format!("{m} (paper)"), p),
            ]
        })
        .collect();
    render_png(path, (1400, 640), |root| {
        grouped_rate_chart(
            root,
            "Table 2: grasp points on the optimal grasp (planner paper)",
            "grasp points on the optimal grasp [%]",
            &groups,
            &bars,
            &legend,
        )
    })
}

/// k/n of a count with n > 0.
fn ratio(c: &Count) -> f64 {
    c.k as f64 / c.n as f64
}

/// Table 3: per object, simulation (with Wilson interval) beside the paper.
pub(crate) fn table3_figure(path: &Path, summary: &Summary) -> Result<()> {
    let mut groups = ordered_objects(summary.table3.per_object.keys());
    groups.push("Overall".into());
    let colour = modality_colour(Modality::Both);
    let (sim_style, paper_style) = sim_and_paper_styles(colour);
    let mut bars = Vec::new();
    for (i, object) in groups.iter().enumerate() {
        let overall = i + 1 == groups.len();
        let key = if overall {
            "table3.overall".to_string()
        } else {
            format!("table3.per_object.{object}")
        };
        let x = i as f64 + 0.15;
        if let Some(c) = summary.counts.get(&key).filter(|c| c.n > 0) {
            bars.push(Bar {
                x0: x,
                x1: x + 0.35,
                value: ratio(c),
                style: sim_style,
                interval: c.interval(),
            });
        }
        let paper_rate = if overall {
            Some(paper::TABLE3_OVERALL)
        } else {
            paper::table3_rate(object)
        };
        if let Some(p) = paper_rate {
            bars.push(Bar {
                x0: x + 0.35,
                x1: x + 0.7,
                value: p,
                style: paper_style,
                interval: None,
            });
        }
    }
    let legend = vec![
        ("simulation (95 % CI)".to_string(), sim_style),
        ("paper".to_string(), paper_style),
    ];
    render_png(path, (1200, 600), |root| {
        grouped_rate_chart(
            root,
            "Table 3: grasped, lifted and held (combined data, planner paper)",
            "robot grasp rate [%]",
            &groups,
            &bars,
            &legend,
        )
    })
}

/// Outcome breakdown: one panel per (kind, planner), stacked trial counts per object.
pub(crate) fn outcomes_figure(path: &Path, records: &[TrialRecord]) -> Result<()> {
    let mut panels: BTreeMap<(TrialKind, String), Vec<&TrialRecord>> = BTreeMap::new();
    for r in records {
        panels.entry((r.kind, r.planner.clone())).or_default().push(r);
    }
    let present: Vec<Outcome> = Outcome::ALL
        .iter()
        .copied()
        .filter(|o| records.iter().any(|r| r.outcome == *o))
        .collect();
    let height = 70 + 330 * panels.len().max(1) as u32;
    render_png(path, (1400, height), |root| {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let (top, body) = root.split_vertically(70);
        top.draw(&Text::new(
            "Outcomes per object (trial counts)",
            (70, 12),
            TextStyle::from((FAMILY, 22).into_font()).pos(Pos::new(HPos::Left, VPos::Top)),
        ))
        .map_err(|x| e(&x))?;
        let (_, legend_area) = top.split_vertically(40);
        let legend: Vec<(String, ShapeStyle)> = present
            .iter()
            .map(|o| (o.as_str().to_string(), outcome_colour(*o).filled()))
            .collect();
        legend_row(&legend_area, &legend)?;
        if panels.is_empty() {
            return body
                .draw(&Text::new("no trials", (100, 100), (FAMILY, 18).into_font()))
                .map_err(|x| e(&x));
        }
        let areas = body.split_evenly((panels.len(), 1));
        for (area, ((kind, planner), rows)) in areas.iter().zip(&panels) {
            let objects = ordered_objects(rows.iter().map(|r| &r.object));
            let mut counts: BTreeMap<&str, BTreeMap<Outcome, u64>> = BTreeMap::new();
            for r in rows {
                *counts
                    .entry(r.object.as_str())
                    .or_default()
                    .entry(r.outcome)
                    .or_default() += 1;
            }
            let max = counts
                .values()
                .map(|m| m.values().sum::<u64>())
                .max()
                .unwrap_or(1)
                .max(1);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{kind} trials, planner {planner}"), (FAMILY, 17))
                .margin_left(10)
                .margin_right(20)
                .x_label_area_size(35)
                .y_label_area_size(60)
                .build_cartesian_2d(0f64..objects.len().max(1) as f64, 0f64..max as f64 * 1.05)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(0)
                .x_label_formatter(&|_| String::new())
                .y_labels((max as usize + 1).min(7))
                .y_label_formatter(&|v| {
                    if v.fract() == 0.0 {
                        format!("{v:.0}")
                    } else {
                        String::new()
                    }
                })
                .y_desc("trials")
                .label_style((FAMILY, 13))
                .axis_desc_style((FAMILY, 14))
                .draw()
                .map_err(|x| e(&x))?;
            let used: BTreeSet<Outcome> = rows.iter().map(|r| r.outcome).collect();
            for (i, object) in objects.iter().enumerate() {
                let mut base = 0.0;
                for o in present.iter().filter(|o| used.contains(o)) {
                    let n = counts
                        .get(object.as_str())
                        .and_then(|m| m.get(o))
                        .copied()
                        .unwrap_or(0) as f64;
                    if n > 0.0 {
                        let x = i as f64;
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x + 0.15, base), (x + 0.85, base + n)],
                                outcome_colour(*o).filled(),
                            )))
                            .map_err(|x| e(&x))?;
                        base += n;
                    }
                }
                let (px, py) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
                let style = TextStyle::from((FAMILY, 13).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
                root.draw(&Text::new(object.clone(), (px, py + 6), style))
                    .map_err(|x| e(&x))?;
            }
        }
        Ok(())
    })
}

/// Writes every figure of [`FIGURES`] into `dir` (created if needed).
///
/// # Errors
/// [`Error::Io`] naming the folder or the figure that could not be written.
pub(crate) fn write_figures(dir: &Path, summary: &Summary, records: &[TrialRecord]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    table2_figure(&dir.join(FIGURES[0].0), summary)?;
    table3_figure(&dir.join(FIGURES[1].0), summary)?;
    outcomes_figure(&dir.join(FIGURES[2].0), records)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_font_registers() {
        assert!(ensure_font().is_ok());
        assert!(crate::plan_figure::FONT.len() > 100_000);
    }
}
