//! A sensitivity study's results: `sensitivity.json`, `sensitivity.csv`, the section of
//! `report.md` and `figures/sensitivity.png` (a tornado chart), built from the base run's and
//! each parameter's low and high runs' [`Summary`].
//!
//! The rates are the campaign's overall rates (`OVERALL_RATES`, planner `paper`, exactly as in
//! `summary.json`); a change is in percentage points (the run's rate minus the base rate, × 100).
//! A parameter's swing in a rate is the largest |change| of its two runs; tables and chart panels
//! list parameters by falling swing (ties in file order).

use crate::error::{Error, Result};
use crate::io::write_atomic;
use crate::plan_figure::FAMILY;
use crate::report::figures::render_png;
use crate::report::summary::{Count, Summary};
use crate::report::tables::rate_cell;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// The results file in the out dir.
pub const SENSITIVITY_JSON: &str = "sensitivity.json";
/// The same results as one row per (parameter, side, rate).
pub(crate) const SENSITIVITY_CSV: &str = "sensitivity.csv";
/// The tornado chart in `figures/`.
pub(crate) const SENSITIVITY_FIGURE: &str = "sensitivity.png";

/// The overall rates a study reports: the `summary.json` count key and a label.
pub(crate) const OVERALL_RATES: [(&str, &str); 5] = [
    ("table2.overall.laser", "Table 2 laser"),
    ("table2.overall.stereo", "Table 2 stereo"),
    ("table2.overall.both", "Table 2 both"),
    ("table3.overall", "Table 3"),
    ("table3.overall_without_too_large", "Table 3 without too large"),
];

/// One run of a study: where it was written, its overrides and its overall counts.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunRates {
    /// The run's folder, relative to the study's out dir (`.` for the base).
    pub dir: String,
    /// The `--set` overrides of the run, in order (the base's own ones included).
    pub overrides: Vec<String>,
    /// k and n of each rate of `OVERALL_RATES` that has trials, by key.
    pub rates: BTreeMap<String, Count>,
}

impl RunRates {
    /// The overall counts of `summary` (only rates with at least one trial).
    pub fn from_summary(dir: &str, overrides: Vec<String>, summary: &Summary) -> RunRates {
        let rates = OVERALL_RATES
            .iter()
            .filter_map(|(key, _)| {
                summary
                    .counts
                    .get(*key)
                    .filter(|c| c.n > 0)
                    .map(|c| (key.to_string(), *c))
            })
            .collect();
        RunRates {
            dir: dir.into(),
            overrides,
            rates,
        }
    }

    /// The rate `key` as a fraction, if it has trials.
    pub fn rate(&self, key: &str) -> Option<f64> {
        self.rates.get(key).and_then(Count::rate)
    }
}

/// One parameter's two runs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParameterResult {
    /// The parameter's label (from the campaign file).
    pub label: String,
    /// The label's slug (the runs' folder names are `runs/<slug>-low` and `runs/<slug>-high`).
    pub slug: String,
    /// The low run.
    pub low: RunRates,
    /// The high run.
    pub high: RunRates,
}

impl ParameterResult {
    /// The change of rate `key` from the base to the low and to the high run, percentage points.
    pub fn changes(&self, base: &RunRates, key: &str) -> (Option<f64>, Option<f64>) {
        let change = |run: &RunRates| Some((run.rate(key)? - base.rate(key)?) * 100.0);
        (change(&self.low), change(&self.high))
    }

    /// The largest |change| of rate `key` over the two runs, percentage points (0 when neither
    /// has the rate).
    pub fn swing(&self, base: &RunRates, key: &str) -> f64 {
        let (lo, hi) = self.changes(base, key);
        lo.unwrap_or(0.0).abs().max(hi.unwrap_or(0.0).abs())
    }
}

/// A whole study: `sensitivity.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// Campaign name.
    pub campaign: String,
    /// The base run (the out dir itself).
    pub base: RunRates,
    /// The parameters in file order.
    pub parameters: Vec<ParameterResult>,
}

impl Sensitivity {
    /// The rates of `OVERALL_RATES` that the base run has (key, label).
    pub fn rates(&self) -> Vec<(&'static str, &'static str)> {
        OVERALL_RATES
            .iter()
            .copied()
            .filter(|(key, _)| self.base.rates.contains_key(*key))
            .collect()
    }

    /// The parameters by falling swing in rate `key` (stable: ties keep file order).
    pub(crate) fn by_swing(&self, key: &str) -> Vec<&ParameterResult> {
        let mut v: Vec<&ParameterResult> = self.parameters.iter().collect();
        v.sort_by(|a, b| b.swing(&self.base, key).total_cmp(&a.swing(&self.base, key)));
        v
    }

    /// Reads `dir/sensitivity.json`, if there is one.
    ///
    /// # Errors
    /// [`Error::Io`] when it exists but cannot be read; [`Error::Invalid`] when it does not parse.
    pub fn read(dir: &Path) -> Result<Option<Sensitivity>> {
        let path = dir.join(SENSITIVITY_JSON);
        if !path.exists() {
            return Ok(None);
        }
        let text = crate::error::read_text(&path)?;
        serde_json::from_str(&text).map(Some).map_err(|e| {
            Error::invalid(
                &path,
                format!("line {}", e.line()),
                format!("a graspsim sensitivity.json: {e}"),
            )
        })
    }

    /// Writes `sensitivity.json`, `sensitivity.csv` and `figures/sensitivity.png` into `dir`.
    ///
    /// # Errors
    /// [`Error::Io`] naming the file that could not be written.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let json_path = dir.join(SENSITIVITY_JSON);
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::invalid(&json_path, "sensitivity", e.to_string()))?;
        write_atomic(&json_path, json.as_bytes())?;
        let csv_path = dir.join(SENSITIVITY_CSV);
        write_atomic(&csv_path, &self.to_csv(&csv_path)?)?;
        let figures = dir.join(crate::report::FIGURES_DIR);
        std::fs::create_dir_all(&figures).map_err(|e| Error::io(&figures, e))?;
        tornado_figure(&figures.join(SENSITIVITY_FIGURE), self)
    }

    /// One row per (parameter, side, rate): `parameter, side, rate, k, n, percent, base_k,
    /// base_n, base_percent, change_points, dir, overrides` (overrides joined by `; `); the base
    /// run's rows have side `base` and an empty parameter.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` if the CSV writer fails.
    pub(crate) fn to_csv(&self, path: &Path) -> Result<Vec<u8>> {
        let err = |e: csv::Error| Error::invalid(path, "csv", e.to_string());
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record([
            "parameter",
            "side",
            "rate",
            "k",
            "n",
            "percent",
            "base_k",
            "base_n",
            "base_percent",
            "change_points",
            "dir",
            "overrides",
        ])
        .map_err(err)?;
        let pct = |c: Option<&Count>| {
            c.and_then(Count::rate)
                .map(|r| format!("{:.2}", r * 100.0))
                .unwrap_or_default()
        };
        let num = |v: Option<u64>| v.map(|v| v.to_string()).unwrap_or_default();
        let mut runs: Vec<(&str, &str, &RunRates)> = vec![("", "base", &self.base)];
        for p in &self.parameters {
            runs.push((&p.label, "low", &p.low));
            runs.push((&p.label, "high", &p.high));
        }
        for (label, side, run) in runs {
            for (key, _) in self.rates() {
                let c = run.rates.get(key);
                let b = self.base.rates.get(key);
                let change = match (c.and_then(Count::rate), b.and_then(Count::rate)) {
                    (Some(r), Some(b)) => format!("{:.2}", (r - b) * 100.0),
                    _ => String::new(),
                };
                w.write_record([
                    label.to_string(),
                    side.to_string(),
                    key.to_string(),
                    num(c.map(|c| c.k)),
                    num(c.map(|c| c.n)),
                    pct(c),
                    num(b.map(|c| c.k)),
                    num(b.map(|c| c.n)),
                    pct(b),
                    change,
                    run.dir.clone(),
                    run.overrides.join("; "),
                ])
                .map_err(err)?;
            }
        }
        w.into_inner()
            .map_err(|e| Error::invalid(path, "csv", e.to_string()))
    }

    /// The `## Sensitivity` section of `report.md`: per overall rate, a table of every parameter
    /// (by falling swing) with the base, low and high rates and the changes in points.
    pub(crate) fn render_markdown(&self, md: &mut String) {
        let _ = writeln!(md, "## Sensitivity\n");
        let _ = writeln!(
            md,
            "The campaign rerun with each parameter at its low and at its high value (all else as in \
             the base run; each run's folder is given in `sensitivity.csv`). Rates as `rate [low, high] \
             (k/n)` with the Wilson 95 % interval; the change is in percentage points from the base. \
             Parameters by falling swing.\n"
        );
        let _ = writeln!(md, "| parameter | low | high |\n|---|---|---|");
        for p in &self.parameters {
            let _ = writeln!(
                md,
                "| {} | `{}` | `{}` |",
                p.label,
                new_overrides(&self.base, &p.low).join("`, `"),
                new_overrides(&self.base, &p.high).join("`, `")
            );
        }
        let _ = writeln!(md);
        let signed = |v: Option<f64>| v.map(|v| format!("{v:+.1}")).unwrap_or_else(|| "–".into());
        for (key, label) in self.rates() {
            let _ = writeln!(md, "### {label}\n");
            let _ = writeln!(
                md,
                "| parameter | base | low | high | change low | change high |\n|---|---|---|---|---|---|"
            );
            for p in self.by_swing(key) {
                let (lo, hi) = p.changes(&self.base, key);
                let _ = writeln!(
                    md,
                    "| {} | {} | {} | {} | {} | {} |",
                    p.label,
                    rate_cell(self.base.rates.get(key)),
                    rate_cell(p.low.rates.get(key)),
                    rate_cell(p.high.rates.get(key)),
                    signed(lo),
                    signed(hi)
                );
            }
            let _ = writeln!(md);
        }
        let _ = writeln!(
            md,
            "![Sensitivity: how each overall rate moves with each parameter](figures/{SENSITIVITY_FIGURE})\n"
        );
    }
}

/// The overrides of `run` that the base run does not have (the parameter's own).
fn new_overrides(base: &RunRates, run: &RunRates) -> Vec<String> {
    run.overrides.iter().skip(base.overrides.len()).cloned().collect()
}

/// Colour of the low run's bars.
const LOW_COLOUR: RGBColor = RGBColor(31, 119, 180);
/// Colour of the high run's bars.
const HIGH_COLOUR: RGBColor = RGBColor(214, 39, 40);

/// The tornado chart: one panel per overall rate, one row per parameter (by falling swing), a
/// bar from the base rate to the low run's rate (blue, upper half of the row) and one to the high
/// run's (red, lower half), the base rate a vertical line; x in percent.
///
/// # Errors
/// [`Error::Io`] naming `path` when drawing or writing fails.
pub(crate) fn tornado_figure(path: &Path, study: &Sensitivity) -> Result<()> {
    let rates = study.rates();
    let rows = study.parameters.len().max(1);
    let panel_h = 90 + 34 * rows as u32;
    let height = 70 + panel_h * rates.len().max(1) as u32;
    render_png(path, (1300, height), |root| {
        let e = |x: &dyn std::fmt::Display| x.to_string();
        let (top, body) = root.split_vertically(70);
        top.draw(&Text::new(
            format!("Sensitivity of the overall rates: {}", study.campaign),
            (20, 10),
            TextStyle::from((FAMILY, 22).into_font()).pos(Pos::new(HPos::Left, VPos::Top)),
        ))
        .map_err(|x| e(&x))?;
        let legend = TextStyle::from((FAMILY, 15).into_font()).pos(Pos::new(HPos::Left, VPos::Center));
        for (i, (label, colour)) in [("low value", LOW_COLOUR), ("high value", HIGH_COLOUR)]
            .iter()
            .enumerate()
        {
            let x = 20 + 160 * i as i32;
            top.draw(&Rectangle::new([(x, 43), (x + 16, 57)], colour.filled()))
                .map_err(|x| e(&x))?;
            top.draw(&Text::new(label.to_string(), (x + 22, 50), legend.clone()))
                .map_err(|x| e(&x))?;
        }
        top.draw(&Text::new("black line: base rate", (340, 50), legend.clone()))
            .map_err(|x| e(&x))?;
        if rates.is_empty() {
            body.draw(&Text::new("no rates", (20, 20), legend))
                .map_err(|x| e(&x))?;
            return Ok(());
        }
        let panels = body.split_evenly((rates.len(), 1));
        for (panel, (key, label)) in panels.iter().zip(&rates) {
            let order = study.by_swing(key);
            let base = study.base.rate(key).unwrap_or(0.0) * 100.0;
            let n = order.len().max(1) as f64;
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("{label} (base {base:.1} %)"), (FAMILY, 17))
                .margin_left(10)
                .margin_right(30)
                .margin_top(4)
                .x_label_area_size(32)
                .y_label_area_size(300)
                .build_cartesian_2d(0f64..100f64, 0f64..n)
                .map_err(|x| e(&x))?;
            chart
                .configure_mesh()
                .disable_y_mesh()
                .y_labels(0)
                .y_label_formatter(&|_| String::new())
                .x_desc("rate [%]")
                .x_labels(11)
                .x_label_formatter(&|v| format!("{v:.0}"))
                .label_style((FAMILY, 13))
                .axis_desc_style((FAMILY, 14))
                .draw()
                .map_err(|x| e(&x))?;
            let label_style =
                TextStyle::from((FAMILY, 14).into_font()).pos(Pos::new(HPos::Right, VPos::Center));
            for (i, p) in order.iter().enumerate() {
                // Row i from the top: y from n - i - 1 (bottom of the row) to n - i.
                let y0 = n - i as f64 - 1.0;
                for (run, colour, (a, b)) in [
                    (&p.low, LOW_COLOUR, (0.52, 0.88)),
                    (&p.high, HIGH_COLOUR, (0.12, 0.48)),
                ] {
                    if let Some(r) = run.rate(key) {
                        let r = r * 100.0;
                        // A zero change still shows as a thin bar at the base line.
                        let (x0, x1) = if (r - base).abs() < 0.3 {
                            (base - 0.3, base + 0.3)
                        } else {
                            (base.min(r), base.max(r))
                        };
                        chart
                            .draw_series(std::iter::once(Rectangle::new(
                                [(x0, y0 + a), (x1, y0 + b)],
                                colour.filled(),
                            )))
                            .map_err(|x| e(&x))?;
                    }
                }
                let (px, py) = chart.backend_coord(&(0.0, y0 + 0.5));
                let swing = p.swing(&study.base, key);
                // backend_coord is in the whole image's pixels, so the label goes on the root.
                root.draw(&Text::new(
                    format!("{} (swing {swing:.1} pt)", p.label),
                    (px - 8, py),
                    label_style.clone(),
                ))
                .map_err(|x| e(&x))?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(base, 0.0), (base, n)],
                    BLACK.stroke_width(2),
                )))
                .map_err(|x| e(&x))?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(dir: &str, rates: &[(&str, u64, u64)]) -> RunRates {
        RunRates {
            dir: dir.into(),
            overrides: vec![],
            rates: rates
                .iter()
                .map(|(k, kk, n)| (k.to_string(), Count { k: *kk, n: *n }))
                .collect(),
        }
    }

    fn study() -> Sensitivity {
        let key = "table2.overall.both";
        Sensitivity {
            campaign: "t".into(),
            base: run(".", &[(key, 5, 10)]),
            parameters: vec![
                ParameterResult {
                    label: "small".into(),
                    slug: "small".into(),
                    low: run("a", &[(key, 4, 10)]),
                    high: run("b", &[(key, 6, 10)]),
                },
                ParameterResult {
                    label: "large".into(),
                    slug: "large".into(),
                    low: run("c", &[(key, 5, 10)]),
                    high: run("d", &[(key, 9, 10)]),
                },
            ],
        }
    }

    #[test]
    fn changes_are_points_and_swing_orders() {
        let s = study();
        let key = "table2.overall.both";
        let (lo, hi) = s.parameters[1].changes(&s.base, key);
        assert!((lo.unwrap() - 0.0).abs() < 1e-9 && (hi.unwrap() - 40.0).abs() < 1e-9);
        assert!((s.parameters[0].swing(&s.base, key) - 10.0).abs() < 1e-9);
        let order: Vec<&str> = s.by_swing(key).iter().map(|p| p.label.as_str()).collect();
        assert_eq!(order, ["large", "small"]);
        assert_eq!(s.rates(), vec![(key, "Table 2 both")]);
        let mut md = String::new();
        s.render_markdown(&mut md);
        assert!(
            md.contains("| large | 50 % [24, 76] (5/10) | 50 % [24, 76] (5/10) | 90 %"),
            "{md}"
        );
        assert!(md.contains("+40.0"), "{md}");
        let csv = String::from_utf8(s.to_csv(Path::new("x.csv")).unwrap()).unwrap();
        assert_eq!(csv.lines().count(), 1 + 5);
        assert!(
            csv.contains("large,high,table2.overall.both,9,10,90.00,5,10,50.00,40.00,d,"),
            "{csv}"
        );
    }
}
