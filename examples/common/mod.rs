//! Shared helpers of the examples: output folder, fonts, CSV, and simple line plots.

#![allow(dead_code)]

use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

/// The result type of the examples' `main`.
pub type AppResult<T = ()> = Result<T, Box<dyn Error>>;

/// Creates the output folder and registers the bundled font (no system fonts needed).
pub fn prepare(out: &Path) -> AppResult<PathBuf> {
    std::fs::create_dir_all(out)?;
    plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "the bundled DejaVu font could not be loaded")?;
    Ok(out.to_path_buf())
}

/// Writes a CSV file with a header line.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> AppResult {
    let mut text = header.join(",");
    text.push('\n');
    for row in rows {
        let cells: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        writeln!(text, "{}", cells.join(","))?;
    }
    nnddp::fsio::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// One thing drawn in a panel.
pub enum Series {
    /// A polyline.
    Line {
        points: Vec<(f64, f64)>,
        color: RGBColor,
        label: String,
    },
    /// A dashed polyline.
    Dashed {
        points: Vec<(f64, f64)>,
        color: RGBColor,
        label: String,
    },
    /// A shaded band between two curves sampled at the same x.
    Band {
        lower: Vec<(f64, f64)>,
        upper: Vec<(f64, f64)>,
        color: RGBColor,
        label: String,
    },
    /// Scattered points.
    Points {
        points: Vec<(f64, f64)>,
        color: RGBColor,
        label: String,
    },
}

/// A panel: title, axis labels, ranges and its series.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub series: Vec<Series>,
}

/// Draws panels stacked vertically into one PNG.
pub fn draw_panels(path: &Path, width: u32, panel_height: u32, panels: &[Panel]) -> AppResult {
    draw_grid(path, width, panel_height, 1, panels)
}

/// Draws panels row by row, `columns` to a row, into one PNG.
pub fn draw_grid(
    path: &Path,
    panel_width: u32,
    panel_height: u32,
    columns: usize,
    panels: &[Panel],
) -> AppResult {
    let rows = panels.len().div_ceil(columns);
    let size = (panel_width * columns as u32, panel_height * rows as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((rows, columns));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, panel)?;
    }
    root.present()?;
    Ok(())
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    p: &Panel,
) -> AppResult {
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(p.x_range.0..p.x_range.1, p.y_range.0..p.y_range.1)?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 14))
        .draw()?;
    for s in &p.series {
        match s {
            Series::Line {
                points,
                color,
                label,
            } => {
                let c = *color;
                chart
                    .draw_series(LineSeries::new(points.clone(), c.stroke_width(2)))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2))
                    });
            }
            Series::Dashed {
                points,
                color,
                label,
            } => {
                let c = *color;
                chart
                    .draw_series(DashedLineSeries::new(
                        points.clone(),
                        6,
                        4,
                        c.stroke_width(2),
                    ))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new([(x, y), (x + 18, y)], c.stroke_width(1))
                    });
            }
            Series::Band {
                lower,
                upper,
                color,
                label,
            } => {
                let c = *color;
                let mut outline: Vec<(f64, f64)> = upper.clone();
                outline.extend(lower.iter().rev());
                chart
                    .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.25).filled())))?
                    .label(label.as_str())
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.mix(0.25).filled())
                    });
            }
            Series::Points {
                points,
                color,
                label,
            } => {
                let c = *color;
                chart
                    .draw_series(points.iter().map(|&pt| Circle::new(pt, 2, c.filled())))?
                    .label(label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}

/// A tick label: whole numbers without decimals, others with up to 3 significant decimals.
fn tick(v: f64) -> String {
    if (v - v.round()).abs() < 1e-9 * v.abs().max(1.0) && v.abs() < 1e9 {
        format!("{}", v.round() as i64)
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// `(min, max)` of the values, widened by 5 % on each side.
pub fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    let pad = 0.05 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Colours used throughout.
pub const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub const RED_: RGBColor = RGBColor(214, 39, 40);
pub const GREY_: RGBColor = RGBColor(110, 110, 110);

/// Per episode, the mean and std over the series that reach it (series may differ in
/// length; a single value has std 0).
pub fn mean_std(series: &[Vec<f64>]) -> Vec<(f64, f64)> {
    let len = series.iter().map(|s| s.len()).max().unwrap_or(0);
    (0..len)
        .map(|i| {
            let vals: Vec<f64> = series.iter().filter_map(|s| s.get(i).copied()).collect();
            let m = vals.iter().sum::<f64>() / vals.len() as f64;
            let var =
                vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (vals.len().max(2) - 1) as f64;
            (m, if vals.len() > 1 { var.sqrt() } else { 0.0 })
        })
        .collect()
}

/// A mean ± std band and its mean line.
pub fn band(curve: &[(f64, f64)], color: plotters::style::RGBColor, label: &str) -> Vec<Series> {
    vec![
        Series::Band {
            lower: curve
                .iter()
                .enumerate()
                .map(|(i, (m, s))| (i as f64, m - s))
                .collect(),
            upper: curve
                .iter()
                .enumerate()
                .map(|(i, (m, s))| (i as f64, m + s))
                .collect(),
            color,
            label: format!("{label} ± std"),
        },
        Series::Line {
            points: curve
                .iter()
                .enumerate()
                .map(|(i, (m, _))| (i as f64, *m))
                .collect(),
            color,
            label: label.to_string(),
        },
    ]
}
