//! Learning curves in the paper's layout (Figs. 7 and 8: a 15-episode trailing moving
//! average per trial, then the mean over trials, here with its 95 % bootstrap interval),
//! and comparisons of merged studies with paired tests (`nnddp::rl::study`).

use std::path::{Path, PathBuf};

use nnddp::plot::plotters::style::RGBColor;
use nnddp::pour::spilled_particles;
use nnddp::rl::stats::MeanCi;
use nnddp::rl::study::{compare_arms, moving_average, smoothed_curve, summarise_arm};

use super::merge::{Trials, load_trials};
use super::{LAST, WINDOW};
use crate::AppResult;
use nnddp::plot::{BLUE_, GREEN_, ORANGE_, Panel, RED_, Series, draw_grid, padded_range};

/// The smoothed curve over trials; one trial gives its own moving average (no interval).
pub fn curve(series: &[Vec<f64>]) -> AppResult<Vec<MeanCi>> {
    if series.len() >= 2 {
        return Ok(smoothed_curve(series, WINDOW)?);
    }
    Ok(series
        .first()
        .map(|s| moving_average(s, WINDOW))
        .unwrap_or_default()
        .into_iter()
        .map(|m| MeanCi {
            mean: m,
            lower: m,
            upper: m,
        })
        .collect())
}

fn ci_band(curve: &[MeanCi], color: RGBColor, label: &str) -> Vec<Series> {
    let at = |f: fn(&MeanCi) -> f64| -> Vec<(f64, f64)> {
        curve
            .iter()
            .enumerate()
            .map(|(i, c)| (i as f64, f(c)))
            .collect()
    };
    vec![
        Series::Band {
            lower: at(|c| c.lower),
            upper: at(|c| c.upper),
            color,
            label: format!("{label}: 95 % interval"),
        },
        Series::Line {
            points: at(|c| c.mean),
            color,
            label: label.to_string(),
        },
    ]
}

fn level(value: f64, len: f64, color: RGBColor, label: String) -> Series {
    Series::Dashed {
        points: vec![(0.0, value), (len, value)],
        color,
        label,
    }
}

/// The return and spill panels of one or more studies.
pub fn curve_panels(studies: &[(String, &Trials)]) -> AppResult<Vec<Panel>> {
    let colors = [BLUE_, ORANGE_, GREEN_, RED_, RGBColor(148, 103, 189)];
    let grey = RGBColor(120, 120, 120);
    let mut panels = Vec::new();
    for return_panel in [true, false] {
        let mut series = Vec::new();
        let mut values = Vec::new();
        let mut len = 1.0f64;
        for ((label, t), color) in studies.iter().zip(colors.iter().cycle()) {
            let raw = if return_panel { &t.returns } else { &t.spill };
            let c = curve(raw)?;
            values.extend(c.iter().flat_map(|m| [m.lower, m.upper]));
            len = len.max(c.len() as f64 - 1.0);
            series.extend(ci_band(&c, *color, label));
        }
        if return_panel {
            let random: Vec<f64> = studies
                .iter()
                .flat_map(|(_, t)| t.records.iter().flatten())
                .filter(|r| r.random)
                .map(|r| r.total_reward)
                .collect();
            let random = random.iter().sum::<f64>() / random.len().max(1) as f64;
            values.extend([random, 0.0]);
            series.push(level(
                random,
                len,
                grey,
                format!("random actions ({random:.2})"),
            ));
            series.push(level(
                0.0,
                len,
                RGBColor(0, 0, 0),
                "best achievable (0)".into(),
            ));
        }
        let (lo, hi) = padded_range(values);
        let first_full = (WINDOW - 1) as f64;
        series.push(Series::Dashed {
            points: vec![(first_full, lo), (first_full, hi)],
            color: grey,
            label: format!("first full {WINDOW}-episode window"),
        });
        let (title, y) = if return_panel {
            ("sum of rewards per episode", "return")
        } else {
            ("spilled particles per episode", "particles")
        };
        panels.push(Panel {
            title: format!("{title} ({WINDOW}-episode moving average; mean over trials)"),
            x_label: "episode".into(),
            y_label: y.into(),
            x_range: (0.0, len),
            y_range: (lo, hi),
            series,
        });
    }
    Ok(panels)
}

/// Draws merged studies together and tests each against the first on the same seeds.
pub fn compare(out: &Path, dirs: &[PathBuf], labels: &[String]) -> AppResult<serde_json::Value> {
    let loaded: Vec<Trials> = dirs
        .iter()
        .map(|d| load_trials(d))
        .collect::<AppResult<_>>()?;
    let names: Vec<String> = dirs
        .iter()
        .enumerate()
        .map(|(i, d)| {
            labels
                .get(i)
                .cloned()
                .unwrap_or_else(|| d.display().to_string())
        })
        .collect();
    let studies: Vec<(String, &Trials)> = names.iter().cloned().zip(loaded.iter()).collect();
    draw_grid(
        &out.join("compare.png"),
        900,
        380,
        1,
        &curve_panels(&studies)?,
    )?;
    let arms = studies
        .iter()
        .map(|(n, t)| summarise_arm(n, &t.records, LAST, &spilled_particles))
        .collect::<Result<Vec<_>, _>>()?;
    let tests = arms
        .iter()
        .skip(1)
        .map(|a| compare_arms(&arms[0], a))
        .collect::<Result<Vec<_>, _>>()?;
    let summary = serde_json::json!({
        "example": "pour_online",
        "last_episodes": LAST,
        "arms": arms,
        "paired_against_first": tests,
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(
        out.join("compare.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}
