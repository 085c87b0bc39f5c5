//! The outputs of `mountain_car`: per-episode CSV, the returns per arm and the summary.

use std::path::Path;

use nnddp::fsio::write_csv;
use nnddp::plot::{BLUE_, GREEN_, GREY_, ORANGE_, Panel, band, draw_grid, mean_std, padded_range};
use nnddp::rl::COVERAGE_BAND;
use nnddp_lab::AppResult;
use nnddp_lab::runner::{ARMS, Run, one_step, outcome, plan_seconds_per_step};
use serde_json::json;

pub fn write_episodes(out: &Path, runs: &[Run]) -> AppResult {
    let header = [
        "arm",
        "seed",
        "episode",
        "return",
        "reached_goal",
        "steps_to_goal",
        "plan_s_per_step",
        "one_step_rms",
        "coverage_2sigma",
    ];
    let rows: Vec<Vec<f64>> = runs
        .iter()
        .flat_map(|run| {
            let arm = ARMS.iter().position(|&a| a == run.arm).unwrap_or(9) as f64;
            run.records.iter().map(move |r| {
                let (rms, cov) = one_step(std::slice::from_ref(r))
                    .map_or((f64::NAN, f64::NAN), |(rms, c)| {
                        (rms.iter().sum::<f64>() / rms.len() as f64, c)
                    });
                vec![
                    arm,
                    run.seed as f64,
                    r.episode as f64,
                    r.total_reward,
                    outcome(r, "reached_goal"),
                    outcome(r, "steps_to_goal"),
                    plan_seconds_per_step(r),
                    rms,
                    cov,
                ]
            })
        })
        .collect();
    write_csv(&out.join("episodes.csv"), &header, &rows)?;
    Ok(())
}

fn returns(runs: &[Run], arm: &str) -> Vec<Vec<f64>> {
    runs.iter()
        .filter(|r| r.arm == arm)
        .map(|r| r.records.iter().map(|e| e.total_reward).collect())
        .collect()
}

pub fn draw_returns(out: &Path, runs: &[Run]) -> AppResult {
    let colors = [BLUE_, ORANGE_, GREEN_, GREY_];
    let (mut series, mut values, mut episodes) = (Vec::new(), Vec::new(), 1.0f64);
    for (arm, color) in ARMS.iter().zip(colors) {
        let r = returns(runs, arm);
        if r.is_empty() {
            continue;
        }
        let curve = mean_std(&r);
        episodes = episodes.max(curve.len() as f64 - 1.0);
        values.extend(curve.iter().flat_map(|(m, s)| [m - s, m + s]));
        series.extend(band(&curve, color, arm));
    }
    let panel = Panel {
        title: "MountainCarContinuous-v0: return per episode (mean ± std over seeds)".into(),
        x_label: "episode".into(),
        y_label: "return".into(),
        x_range: (0.0, episodes),
        y_range: padded_range(values),
        series,
    };
    draw_grid(&out.join("mountain_car_returns.png"), 900, 420, 1, &[panel])?;
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

pub fn summarise(runs: &[Run], late: std::ops::Range<usize>) -> serde_json::Value {
    let mut arms = serde_json::Map::new();
    for arm in ARMS {
        let mine: Vec<&Run> = runs.iter().filter(|r| r.arm == arm).collect();
        if mine.is_empty() {
            continue;
        }
        let late_returns: Vec<f64> = mine
            .iter()
            .flat_map(|r| r.records.get(late.clone()).unwrap_or(&[]))
            .map(|e| e.total_reward)
            .collect();
        let reached = mine
            .iter()
            .filter(|r| r.records.iter().any(|e| outcome(e, "reached_goal") > 0.0))
            .count();
        let records: Vec<_> = mine.iter().flat_map(|r| r.records.clone()).collect();
        let mut plan: Vec<f64> = records
            .iter()
            .filter(|e| !e.random)
            .map(plan_seconds_per_step)
            .collect();
        plan.sort_by(f64::total_cmp);
        let health = one_step(&records).filter(|_| matches!(arm, "nn" | "lwr"));
        arms.insert(
            arm.into(),
            json!({
                "seeds_reaching_goal": reached,
                "seeds": mine.len(),
                "mean_return_late": mean(&late_returns),
                "episodes_at_goal": records.iter().filter(|e| outcome(e, "reached_goal") > 0.0).count(),
                "plan_ms_per_step_median": plan.get(plan.len() / 2).map(|s| 1e3 * s),
                "one_step_rms": health.as_ref().map(|h| h.0.clone()),
                "miscalibrated": health.as_ref().map(|h| !(COVERAGE_BAND.0..=COVERAGE_BAND.1).contains(&h.1)),
                "coverage_2sigma": health.map(|h| h.1),
            }),
        );
    }
    json!({
        "example": "mountain_car",
        "late_episodes": [late.start, late.end],
        "arms": arms,
    })
}
