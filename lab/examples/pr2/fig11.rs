//! The paper's Fig. 11 on the simulated robot: the learned process `x2 → x3` followed by the
//! reward at `x3`, split into its poured and spilled parts, over two of the 8 camera numbers
//! (the others at their sample medians), with the observed `x2` and the reference states
//! the planner selected for `x2`.

use std::path::Path;

use nnddp::nalgebra::DVector;
use nnddp::plot::plotters::prelude::*;
use nnddp::rl::EpisodeRecord;
use nnddp::task::Reward;
use nnddp::{Gaussian, ProcessModel};

use crate::AppResult;
use nnddp::plot::padded_range;

/// `x2`'s entries: camera 1 (x) then camera 2 (y), each movement, flow position, flow
/// variance, amount.
const FLOW_X: usize = 1;
const FLOW_Y: usize = 5;
const VAR_Y: usize = 6;
const CELLS: usize = 40;

/// One panel: a value over two inputs.
struct Map {
    title: String,
    axes: (usize, usize),
    names: (&'static str, &'static str),
    /// `(x, y, value)` per cell centre.
    cells: Vec<(f64, f64, f64)>,
    step: (f64, f64),
}

/// Draws the three maps into `path`; returns where the peaks are.
pub fn draw(
    model: &dyn ProcessModel,
    reward: &dyn Reward,
    records: &[EpisodeRecord],
    path: &Path,
) -> AppResult<serde_json::Value> {
    let samples: Vec<Vec<f64>> = records.iter().map(|r| r.states[2].clone()).collect();
    if samples.len() < 3 {
        anyhow::bail!("Fig. 11 needs at least 3 episodes");
    }
    let medians: Vec<f64> = (0..samples[0].len())
        .map(|i| {
            let column: Vec<f64> = samples.iter().map(|s| s[i]).collect();
            nnddp::rl::median(&column).unwrap_or(f64::NAN)
        })
        .collect();
    let references: Vec<Vec<f64>> = records
        .iter()
        .flat_map(|r| {
            r.plans.iter().enumerate().filter_map(|(stage, p)| {
                // A plan at stage n lists the references of states n+1 … N; x2 is 2 − n − 1.
                p.as_ref()
                    .and_then(|p| p.reference_states.get(1usize.checked_sub(stage)?).cloned())
            })
        })
        .collect();
    let parts = |x2: &DVector<f64>| -> AppResult<(f64, f64)> {
        let x3 = model.predict(&Gaussian::point(x2.clone())?, false)?.mean;
        let total = reward.value(&x3)?;
        let poured = reward.value(&DVector::from_vec(vec![x3[0], 0.0]))?;
        Ok((poured, total - poured))
    };
    let map = |axes: (usize, usize), pick: usize, title: &str| -> AppResult<Map> {
        let range = |i: usize| padded_range(samples.iter().map(|s| s[i]));
        let ((x0, x1), (y0, y1)) = (range(axes.0), range(axes.1));
        let step = ((x1 - x0) / CELLS as f64, (y1 - y0) / CELLS as f64);
        let mut cells = Vec::with_capacity(CELLS * CELLS);
        for i in 0..CELLS {
            for j in 0..CELLS {
                let (x, y) = (
                    x0 + (i as f64 + 0.5) * step.0,
                    y0 + (j as f64 + 0.5) * step.1,
                );
                let mut x2 = DVector::from_vec(medians.clone());
                x2[axes.0] = x;
                x2[axes.1] = y;
                let (p, s) = parts(&x2)?;
                cells.push((x, y, [p, s, p + s][pick]));
            }
        }
        Ok(Map {
            title: title.to_string(),
            axes,
            names: (name(axes.0), name(axes.1)),
            cells,
            step,
        })
    };
    let maps = [
        map((FLOW_X, FLOW_Y), 0, "poured part of the reward")?,
        map((FLOW_X, FLOW_Y), 1, "spilled part of the reward")?,
        map((FLOW_Y, VAR_Y), 2, "reward (poured + spilled)")?,
    ];
    let root = BitMapBackend::new(path, (1500, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    for (m, area) in maps.iter().zip(root.split_evenly((1, 3)).iter()) {
        draw_map(area, m, &samples, &references)?;
    }
    root.present()?;
    let peak = |m: &Map| {
        let best = m.cells.iter().fold((0.0, 0.0, f64::NEG_INFINITY), |b, c| {
            if c.2 > b.2 { *c } else { b }
        });
        serde_json::json!({"map": m.title, "at": [best.0, best.1], "value": best.2})
    };
    Ok(serde_json::json!({
        "samples": samples.len(),
        "references": references.len(),
        "peaks": maps.iter().map(peak).collect::<Vec<_>>(),
    }))
}

fn name(i: usize) -> &'static str {
    match i {
        FLOW_X => "flow x (m, relative to the receiver)",
        FLOW_Y => "flow y (m, relative to the receiver)",
        VAR_Y => "flow y variance (m²)",
        _ => "x2 entry",
    }
}

fn draw_map(
    area: &DrawingArea<BitMapBackend<'_>, nnddp::plot::plotters::coord::Shift>,
    m: &Map,
    samples: &[Vec<f64>],
    references: &[Vec<f64>],
) -> AppResult {
    let (lo, hi) = m
        .cells
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
            (a.min(c.2), b.max(c.2))
        });
    let xs = (
        m.cells.first().map_or(0.0, |c| c.0) - 0.5 * m.step.0,
        m.cells.last().map_or(1.0, |c| c.0) + 0.5 * m.step.0,
    );
    let ys = (
        m.cells.first().map_or(0.0, |c| c.1) - 0.5 * m.step.1,
        m.cells.last().map_or(1.0, |c| c.1) + 0.5 * m.step.1,
    );
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} [{lo:.2}, {hi:.2}]", m.title),
            ("sans-serif", 18),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(xs.0..xs.1, ys.0..ys.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(m.names.0)
        .y_desc(m.names.1)
        .label_style(("sans-serif", 12))
        .draw()?;
    let span = (hi - lo).max(1e-12);
    chart.draw_series(m.cells.iter().map(|&(x, y, v)| {
        let c = ViridisRGB.get_color(((v - lo) / span) as f32);
        Rectangle::new(
            [
                (x - 0.5 * m.step.0, y - 0.5 * m.step.1),
                (x + 0.5 * m.step.0, y + 0.5 * m.step.1),
            ],
            c.filled(),
        )
    }))?;
    chart
        .draw_series(
            samples
                .iter()
                .map(|s| Circle::new((s[m.axes.0], s[m.axes.1]), 3, WHITE.filled())),
        )?
        .label("observed x2")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, WHITE.filled()));
    chart
        .draw_series(
            references
                .iter()
                .filter(|r| r.len() > m.axes.0.max(m.axes.1))
                .map(|r| Cross::new((r[m.axes.0], r[m.axes.1]), 5, RED.stroke_width(2))),
        )?
        .label("reference states")
        .legend(|(x, y)| Cross::new((x + 8, y), 4, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(RGBColor(200, 200, 200).mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    Ok(())
}
