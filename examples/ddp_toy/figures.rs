//! The pictures of `ddp_toy`: the criterion per iteration, the planned trajectories and a
//! slice of the criterion around the plans.

use nalgebra::{DVector, dvector};
use nnddp::Gaussian;
use nnddp::ddp::{Chain, Criterion};
use nnddp::plot::{BLUE_, ORANGE_, Panel, Series, padded_range};

use super::{AppResult, Run};

/// The best criterion so far per iteration, one line per planner.
pub fn criterion_panel(runs: &[Run]) -> Panel {
    let all: Vec<f64> = runs
        .iter()
        .flat_map(|r| r.history.iter().copied())
        .collect();
    let longest = runs.iter().map(|r| r.history.len()).max().unwrap_or(1) as f64;
    Panel {
        title: "best criterion so far".into(),
        x_label: "iteration".into(),
        y_label: "J (Sum)".into(),
        x_range: (0.0, longest),
        y_range: padded_range(all),
        series: runs
            .iter()
            .zip([BLUE_, ORANGE_])
            .map(|(r, color)| Series::Line {
                points: r
                    .history
                    .iter()
                    .enumerate()
                    .map(|(i, v)| (i as f64, *v))
                    .collect(),
                color,
                label: r.name.to_string(),
            })
            .collect(),
    }
}

/// The planned trajectories' first state component, mean ± std-dev per stage.
pub fn trajectory_panel(runs: &[Run]) -> Panel {
    let mut series = Vec::new();
    let mut values = Vec::new();
    for (run, color) in runs.iter().zip([BLUE_, ORANGE_]) {
        let pts: Vec<(f64, f64, f64)> = run
            .states
            .iter()
            .enumerate()
            .map(|(k, s)| (k as f64, s.mean()[0], s.cov()[(0, 0)].sqrt()))
            .collect();
        values.extend(pts.iter().flat_map(|p| [p.1 - p.2, p.1 + p.2]));
        series.push(Series::Band {
            lower: pts.iter().map(|p| (p.0, p.1 - p.2)).collect(),
            upper: pts.iter().map(|p| (p.0, p.1 + p.2)).collect(),
            color,
            label: format!("{} ± std", run.name),
        });
        series.push(Series::Line {
            points: pts.iter().map(|p| (p.0, p.1)).collect(),
            color,
            label: format!("{} mean", run.name),
        });
    }
    Panel {
        title: "planned trajectory (first state component)".into(),
        x_label: "stage".into(),
        y_label: "x_k[0]".into(),
        x_range: (0.0, 3.0),
        y_range: padded_range(values),
        series,
    }
}

/// `J(a0, a1*)` over a0 with a1 at the DDP plan's value, the planners' a0 marked.
pub fn criterion_slice(
    chain: &Chain<'_>,
    x0: &Gaussian,
    results: &[serde_json::Value],
) -> AppResult<Panel> {
    let a1 = results[0]["actions"][1].as_f64().unwrap_or(0.0);
    let curve: Vec<(f64, f64)> = (0..=300)
        .map(|i| -> AppResult<(f64, f64)> {
            let a0 = -1.5 + 3.0 * i as f64 / 300.0;
            let a = vec![dvector![a0], dvector![a1], DVector::zeros(0)];
            Ok((
                a0,
                chain.value(Criterion::Sum, &chain.rollout(0, x0, &a, false)?),
            ))
        })
        .collect::<AppResult<_>>()?;
    let mut series = vec![Series::Line {
        points: curve.clone(),
        color: nnddp::plot::GREY_,
        label: format!("J(a0, a1 = {a1:.2})"),
    }];
    for (r, color) in results.iter().zip([BLUE_, ORANGE_]) {
        let (a0, v) = (
            r["actions"][0].as_f64().unwrap_or(0.0),
            r["value"].as_f64().unwrap_or(0.0),
        );
        series.push(Series::Points {
            points: vec![(a0, v)],
            color,
            label: r["planner"].as_str().unwrap_or("").to_string(),
        });
    }
    Ok(Panel {
        title: "criterion over a0".into(),
        x_label: "a0".into(),
        y_label: "J".into(),
        x_range: (-1.5, 1.5),
        y_range: padded_range(curve.iter().map(|p| p.1)),
        series,
    })
}
