//! Line plots for the examples and studies (feature `plot`): panels of lines, dashed
//! lines, shaded bands and points drawn with plotters' bitmap backend and a bundled font
//! (DejaVu Sans), so a fresh machine needs no system font libraries.

use std::path::{Path, PathBuf};

/// The plotting crate the functions here draw with (colours, areas, backends), re-exported
/// so a picture can be finished with plotters' own calls without a second dependency on it.
pub use plotters;
use plotters::prelude::*;

use crate::error::{Error, Result};

/// A drawing error, as an I/O error on the picture.
fn drawing(e: impl std::fmt::Display) -> Error {
    Error::Io(std::io::Error::other(format!("drawing failed: {e}")))
}

/// Registers the bundled font under "sans-serif" (once per process; every drawing function
/// here calls it, so text renders without a font on the machine).
///
/// # Errors
/// The font not loading.
pub fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(drawing("the bundled DejaVu font could not be loaded"))
    }
}

/// Creates the output folder `out` and registers the bundled font ([`register_font`]).
///
/// # Errors
/// I/O errors; the font not loading.
pub fn prepare_output(out: &Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out)?;
    register_font()?;
    Ok(out.to_path_buf())
}

/// One thing drawn in a panel.
pub enum Series {
    /// A polyline.
    Line {
        /// The vertices.
        points: Vec<(f64, f64)>,
        /// Its colour.
        color: RGBColor,
        /// Its legend entry (none when empty).
        label: String,
    },
    /// A dashed polyline.
    Dashed {
        /// The vertices.
        points: Vec<(f64, f64)>,
        /// Its colour.
        color: RGBColor,
        /// Its legend entry (none when empty).
        label: String,
    },
    /// A shaded band between two curves sampled at the same x.
    Band {
        /// The lower curve.
        lower: Vec<(f64, f64)>,
        /// The upper curve, at the same x.
        upper: Vec<(f64, f64)>,
        /// Its colour (drawn at a quarter opacity).
        color: RGBColor,
        /// Its legend entry (none when empty).
        label: String,
    },
    /// Scattered points.
    Points {
        /// The points.
        points: Vec<(f64, f64)>,
        /// Their colour.
        color: RGBColor,
        /// Their legend entry.
        label: String,
    },
}

/// A panel: title, axis labels, ranges and its series.
pub struct Panel {
    /// The caption.
    pub title: String,
    /// The x axis' label.
    pub x_label: String,
    /// The y axis' label.
    pub y_label: String,
    /// The x range shown.
    pub x_range: (f64, f64),
    /// The y range shown.
    pub y_range: (f64, f64),
    /// What is drawn, in order.
    pub series: Vec<Series>,
}

/// Draws panels stacked vertically into one PNG.
pub fn draw_panels(path: &Path, width: u32, panel_height: u32, panels: &[Panel]) -> Result<()> {
    draw_grid(path, width, panel_height, 1, panels)
}

/// Draws panels row by row, `columns` to a row, into one PNG.
pub fn draw_grid(
    path: &Path,
    panel_width: u32,
    panel_height: u32,
    columns: usize,
    panels: &[Panel],
) -> Result<()> {
    register_font()?;
    let rows = panels.len().div_ceil(columns);
    let size = (panel_width * columns as u32, panel_height * rows as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(drawing)?;
    let areas = root.split_evenly((rows, columns));
    for (panel, area) in panels.iter().zip(areas.iter()) {
        draw_panel(area, panel)?;
    }
    root.present().map_err(drawing)?;
    Ok(())
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    p: &Panel,
) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(&p.title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(p.x_range.0..p.x_range.1, p.y_range.0..p.y_range.1)
        .map_err(drawing)?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(drawing)?;
    for s in &p.series {
        draw_series(&mut chart, s)?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(drawing)?;
    Ok(())
}

/// The chart a panel draws into.
type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Draws one series into `chart`, with its legend entry unless its label is empty.
fn draw_series(chart: &mut Chart<'_, '_>, s: &Series) -> Result<()> {
    match s {
        Series::Line {
            points,
            color,
            label,
        } => {
            let c = *color;
            let anno = chart
                .draw_series(LineSeries::new(points.clone(), c.stroke_width(2)))
                .map_err(drawing)?;
            // An empty label: no legend entry.
            if !label.is_empty() {
                anno.label(label.as_str()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], c.stroke_width(2))
                });
            }
        }
        Series::Dashed {
            points,
            color,
            label,
        } => {
            let c = *color;
            let anno = chart
                .draw_series(DashedLineSeries::new(
                    points.clone(),
                    6,
                    4,
                    c.stroke_width(2),
                ))
                .map_err(drawing)?;
            // An empty label: no legend entry.
            if !label.is_empty() {
                anno.label(label.as_str()).legend(move |(x, y)| {
                    PathElement::new([(x, y), (x + 18, y)], c.stroke_width(1))
                });
            }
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
            let anno = chart
                .draw_series(std::iter::once(Polygon::new(outline, c.mix(0.25).filled())))
                .map_err(drawing)?;
            // An empty label: no legend entry.
            if !label.is_empty() {
                anno.label(label.as_str()).legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.mix(0.25).filled())
                });
            }
        }
        Series::Points {
            points,
            color,
            label,
        } => {
            let c = *color;
            let anno = chart
                .draw_series(points.iter().map(|&pt| Circle::new(pt, 2, c.filled())))
                .map_err(drawing)?;
            // An empty label: no legend entry.
            if !label.is_empty() {
                anno.label(label.as_str())
                    .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
            }
        }
    }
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

/// Blue (the first of the colours used throughout).
pub const BLUE_: RGBColor = RGBColor(31, 119, 180);
/// Orange.
pub const ORANGE_: RGBColor = RGBColor(255, 127, 14);
/// Green.
pub const GREEN_: RGBColor = RGBColor(44, 160, 44);
/// Red.
pub const RED_: RGBColor = RGBColor(214, 39, 40);
/// Grey.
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
