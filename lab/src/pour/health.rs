//! The model-health panels of a study: one-step error and ±2σ coverage per process.

use crate::study::moving_average;
use nnddp::plot::{BLUE_, GREEN_, GREY_, ORANGE_, Panel, RED_, Series, mean_std};

use super::merge::{Trials, stats};

/// Per process and episode, averaged over trials: the norm of the one-step error over the
/// norm of the observed values' std-devs (so dimensions that barely vary do not dominate)
/// and the share inside ±2σ, both smoothed over 10 episodes.
pub(crate) fn health_panels(t: &Trials) -> Vec<Panel> {
    let colors = [BLUE_, ORANGE_, GREEN_, RED_, BLUE_, ORANGE_];
    let processes = t.records[0][0].actions.len();
    let len = t.records.iter().map(|r| r.len()).min().unwrap_or(0);
    let mut err_series = Vec::new();
    let mut cov_series = Vec::new();
    let (mut err_max, smooth10) = (0.0f64, |v: &[f64]| moving_average(v, 10));
    for (n, color) in (0..processes).zip(colors) {
        let spread = observed_spread(t, n);
        let per_trial = |f: &dyn Fn(&nnddp::rl::StepCheck) -> f64| -> Vec<(f64, f64)> {
            let series: Vec<Vec<f64>> = t
                .records
                .iter()
                .map(|r| {
                    let raw: Vec<f64> = r[..len]
                        .iter()
                        .map(|e| e.step_check(n).map_or(f64::NAN, |c| f(&c)))
                        .collect();
                    smooth10(&fill_nan(&raw))
                })
                .collect();
            mean_std(&series)
        };
        let spread_norm = spread.iter().map(|s| s * s).sum::<f64>().sqrt().max(1e-12);
        let err = per_trial(&|c| c.error.iter().map(|e| e * e).sum::<f64>().sqrt() / spread_norm);
        let cov = per_trial(&|c| c.inside_2sigma());
        let model_cov = per_trial(&|c| c.model_inside_2sigma());
        err_max = err.iter().map(|v| v.0).fold(err_max, f64::max);
        let points = |c: &[(f64, f64)]| -> Vec<(f64, f64)> {
            c.iter()
                .enumerate()
                .filter(|(_, v)| v.0.is_finite())
                .map(|(i, v)| (i as f64, v.0))
                .collect()
        };
        let label = format!("process {n}");
        err_series.push(Series::Line {
            points: points(&err),
            color,
            label: label.clone(),
        });
        cov_series.push(Series::Line {
            points: points(&cov),
            color,
            label: label.clone(),
        });
        if model_cov != cov {
            cov_series.push(Series::Dashed {
                points: points(&model_cov),
                color,
                label: format!("{label}, before calibration"),
            });
        }
    }
    cov_series.push(Series::Dashed {
        points: vec![(0.0, 0.95), (len as f64, 0.95)],
        color: GREY_,
        label: "0.95".into(),
    });
    vec![
        Panel {
            title: "model one-step error ‖e‖ / ‖std of the observed values‖ (10-episode average)"
                .into(),
            x_label: "episode".into(),
            y_label: "relative RMS error".into(),
            x_range: (0.0, len as f64),
            y_range: (0.0, (err_max * 1.1).max(1e-3)),
            series: err_series,
        },
        Panel {
            title: "share inside the predicted ±2σ (10-episode average; dashed: the model's own σ)"
                .into(),
            x_label: "episode".into(),
            y_label: "coverage".into(),
            x_range: (0.0, len as f64),
            y_range: (0.0, 1.05),
            series: cov_series,
        },
    ]
}

/// Std-dev of each dimension of `x_{n+1}` over all trials' episodes (floored).
fn observed_spread(t: &Trials, n: usize) -> Vec<f64> {
    let rows: Vec<&Vec<f64>> = t
        .records
        .iter()
        .flatten()
        .map(|r| &r.states[n + 1])
        .collect();
    let dims = rows.first().map_or(0, |r| r.len());
    (0..dims)
        .map(|d| {
            let v: Vec<f64> = rows.iter().map(|r| r[d]).collect();
            stats(&v).1
        })
        .collect()
}

/// Episodes without a check (models not ready) carry the next checked value backwards, so
/// the moving average starts where the checks start.
fn fill_nan(v: &[f64]) -> Vec<f64> {
    let first = v.iter().copied().find(|x| x.is_finite()).unwrap_or(0.0);
    let mut last = first;
    v.iter()
        .map(|&x| {
            if x.is_finite() {
                last = x;
            }
            last
        })
        .collect()
}
