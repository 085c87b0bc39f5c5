//! `pr2_pour`'s learning curves (the paper's Fig. 10): return, poured and spilled amounts
//! per episode, a 5-episode moving average, mean ± std over runs.

use std::path::Path;

use nnddp::plot::{BLUE_, GREEN_, Panel, RED_, Series, band, draw_grid, mean_std, padded_range};
use nnddp::pr2::SimPr2Config;
use nnddp::rl::EpisodeRecord;
use nnddp_lab::study::moving_average;

use crate::AppResult;

/// Draws the three panels of `runs` into `path`.
pub fn draw(path: &Path, runs: &[Vec<EpisodeRecord>]) -> AppResult {
    let series = |f: &dyn Fn(&EpisodeRecord) -> f64| -> Vec<(f64, f64)> {
        mean_std(
            &runs
                .iter()
                .map(|r| moving_average(&r.iter().map(f).collect::<Vec<_>>(), 5))
                .collect::<Vec<_>>(),
        )
    };
    let panels: Vec<Panel> = [
        (
            "sum of rewards per episode",
            "return",
            BLUE_,
            series(&|r| r.total_reward),
        ),
        (
            "poured amount per episode",
            "a_rcv",
            GREEN_,
            series(&|r| r.outcome("poured").unwrap_or(0.0)),
        ),
        (
            "spilled amount per episode",
            "a_spill",
            RED_,
            series(&|r| r.outcome("spilled").unwrap_or(0.0)),
        ),
    ]
    .into_iter()
    .map(|(title, y, color, curve)| Panel {
        title: format!("{title} (5-episode moving average, mean ± std over runs)"),
        x_label: "episode".into(),
        y_label: y.into(),
        x_range: (0.0, curve.len().max(1) as f64),
        y_range: padded_range(curve.iter().flat_map(|(m, s)| [m - s, m + s])),
        series: {
            let mut s = band(&curve, color, y);
            if y == "a_rcv" {
                let t = SimPr2Config::default().scene.task.target;
                s.push(Series::Dashed {
                    points: vec![(0.0, t), (curve.len().max(1) as f64, t)],
                    color: nnddp::plot::plotters::style::BLACK,
                    label: format!("target {t}"),
                });
            }
            s
        },
    })
    .collect();
    Ok(draw_grid(path, 900, 330, 1, &panels)?)
}
