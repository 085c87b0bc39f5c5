//! Learning curves in the paper's layout (Figs. 7 and 8: a 15-episode trailing moving
//! average per trial, then the mean over trials, here with its 95 % bootstrap interval),
//! and comparisons of merged studies with paired tests (`crate::study`).

use std::path::{Path, PathBuf};

use crate::archive::ArmArchive;
use crate::report::{POURING, Pairing, arm_figures, arms_table, family, family_table};
use crate::stats::MeanCi;
use crate::study::{moving_average, smoothed_curve};
use nnddp::plot::plotters::style::RGBColor;

use super::WINDOW;
use super::merge::archive_of;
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

/// The return and spill panels of one or more archived studies.
pub fn curve_panels(studies: &[(String, &ArmArchive)]) -> AppResult<Vec<Panel>> {
    let colors = [BLUE_, ORANGE_, GREEN_, RED_, RGBColor(148, 103, 189)];
    let grey = RGBColor(120, 120, 120);
    let mut panels = Vec::new();
    for return_panel in [true, false] {
        let mut series = Vec::new();
        let mut values = Vec::new();
        let mut len = 1.0f64;
        for ((label, t), color) in studies.iter().zip(colors.iter().cycle()) {
            let raw = if return_panel {
                t.series(|e| e.total_reward)
            } else {
                let spill = t.outcome_index(POURING.failure)?;
                t.series(|e| e.outcomes[spill])
            };
            let c = curve(&raw)?;
            values.extend(c.iter().flat_map(|m| [m.lower, m.upper]));
            len = len.max(c.len() as f64 - 1.0);
            series.extend(ci_band(&c, *color, label));
        }
        if return_panel {
            let random: Vec<f64> = studies
                .iter()
                .flat_map(|(_, t)| t.trials.iter().flat_map(|t| &t.episodes))
                .filter(|e| e.random)
                .map(|e| e.total_reward)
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

/// An arm to compare: an archive file (`.csv`) or a study folder with trial logs.
fn load_arm(path: &Path, label: Option<&String>) -> AppResult<ArmArchive> {
    let mut arm = if path.extension().is_some_and(|e| e == "csv") {
        ArmArchive::read(path)?
    } else {
        archive_of(path, &path.display().to_string())?
    };
    if let Some(l) = label {
        arm.meta.label = l.clone();
    }
    Ok(arm)
}

/// Draws studies (archives or folders) together and tests each against the first on the
/// trials both ran: the pre-stated family (`crate::report`: paired tests on return
/// and spill, Holm-adjusted, paired TOST, verdicts), also written as `compare.md`.
pub fn compare(out: &Path, paths: &[PathBuf], labels: &[String]) -> AppResult<serde_json::Value> {
    let arms: Vec<ArmArchive> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| load_arm(p, labels.get(i)))
        .collect::<AppResult<_>>()?;
    let studies: Vec<(String, &ArmArchive)> =
        arms.iter().map(|a| (a.meta.label.clone(), a)).collect();
    draw_grid(
        &out.join("compare.png"),
        900,
        380,
        1,
        &curve_panels(&studies)?,
    )?;
    let figures = arms
        .iter()
        .map(|a| arm_figures(a, &POURING))
        .collect::<Result<Vec<_>, _>>()?;
    let pairs: Vec<_> = figures.iter().skip(1).map(|b| (&figures[0], b)).collect();
    let tests = family(&pairs, &POURING, Pairing::All)?;
    let table = format!(
        "{}\n{}",
        arms_table(&figures, &POURING),
        family_table(&tests, &POURING, Pairing::All)
    );
    nnddp::fsio::write_atomic(out.join("compare.md"), table.as_bytes())?;
    let arm_json: Vec<serde_json::Value> = figures
        .iter()
        .map(|f| {
            serde_json::json!({
                "summary": f.summary,
                "trial_numbers": f.numbers,
                "stuck_trials": f.stuck,
                "late_rms_coverage_per_process": f.health,
            })
        })
        .collect();
    let test_json: Vec<serde_json::Value> = tests
        .iter()
        .map(|t| {
            serde_json::json!({
                "a": t.a, "b": t.b, "endpoint": format!("{:?}", t.endpoint),
                "paired": t.paired, "holm_p": t.holm_p, "tost": t.tost,
                "verdict": format!("{:?}", t.verdict),
            })
        })
        .collect();
    let summary = serde_json::json!({
        "example": "pour_study",
        "last_episodes": POURING.last,
        "arms": arm_json,
        "family_against_first": test_json,
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(
        out.join("compare.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}
