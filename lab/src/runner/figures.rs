//! The control benchmarks' outputs: per-episode CSV, the first seed's last-episode
//! trajectories, the learning curves, the swing-up and the summary JSON.

use std::path::Path;

use nnddp::fsio::write_csv;
use nnddp::plot::plotters::style::RGBColor;
use nnddp::plot::{
    BLUE_, GREEN_, GREY_, ORANGE_, Panel, Series, band, draw_grid, mean_std, padded_range,
};
use serde_json::{Value, json};

use super::{ARMS, Run, cost, one_step, outcome, plan_seconds_per_step};
use crate::AppResult;

/// How a state is drawn: its pole angle (0 upright) and the pole's pivot x and tip
/// `(x, y)` relative to the pivot.
#[derive(Clone, Copy)]
pub struct Pose {
    /// The pole angle of a state.
    pub angle: fn(&[f64]) -> f64,
    /// The cart's position of a state (0 for a fixed pivot).
    pub pivot: fn(&[f64]) -> f64,
}

impl Pose {
    /// A fixed pole whose state starts with `(cos θ, sin θ)` (Pendulum-v1).
    pub const PENDULUM: Pose = Pose {
        angle: |x| x[1].atan2(x[0]),
        pivot: |_| 0.0,
    };
    /// A cart at `x[0]` with a pole at `(cos θ, sin θ) = (x[2], x[3])` (the cart-pole).
    pub const CART_POLE: Pose = Pose {
        angle: |x| x[3].atan2(x[2]),
        pivot: |x| x[0],
    };
    /// The first state component drawn as the angle, a fixed pivot (any other task).
    pub const FIRST_COMPONENT: Pose = Pose {
        angle: |x| x[0],
        pivot: |_| 0.0,
    };
}

const COLORS: [RGBColor; 4] = [BLUE_, ORANGE_, GREEN_, GREY_];

fn arm_color(arm: &str) -> RGBColor {
    COLORS[ARMS.iter().position(|&a| a == arm).unwrap_or(3)]
}

/// Writes every output to `out` and returns the summary (the example's last JSON line).
pub fn write_outputs(
    out: &Path,
    name: &str,
    runs: &[Run],
    late: std::ops::Range<usize>,
    pose: Pose,
) -> AppResult<Value> {
    write_episodes(out, runs)?;
    write_trajectories(out, runs, pose)?;
    draw_curves(out, name, runs)?;
    draw_swing(out, name, runs, pose)?;
    let summary = summary(name, runs, late);
    nnddp::fsio::write_atomic(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}

fn write_episodes(out: &Path, runs: &[Run]) -> AppResult {
    let header = [
        "arm",
        "seed",
        "episode",
        "cost",
        "upright_seconds",
        "held",
        "plan_s_per_step",
        "train_s",
        "one_step_rms",
        "coverage_2sigma",
    ];
    let mut rows = Vec::new();
    for run in runs {
        let arm = ARMS.iter().position(|&a| a == run.arm).unwrap_or(9) as f64;
        for r in &run.records {
            let (rms, cov) = one_step(std::slice::from_ref(r))
                .map_or((f64::NAN, f64::NAN), |(rms, c)| {
                    (rms.iter().sum::<f64>() / rms.len() as f64, c)
                });
            rows.push(vec![
                arm,
                run.seed as f64,
                r.episode as f64,
                cost(r),
                outcome(r, "upright_seconds"),
                outcome(r, "held"),
                plan_seconds_per_step(r),
                r.timings.train,
                rms,
                cov,
            ]);
        }
    }
    write_csv(&out.join("episodes.csv"), &header, &rows)?;
    Ok(())
}

/// The first seed's last episode of every arm, step by step.
fn last_episodes(runs: &[Run]) -> Vec<&Run> {
    let first = runs.iter().map(|r| r.seed).min().unwrap_or(0);
    runs.iter().filter(|r| r.seed == first).collect()
}

fn write_trajectories(out: &Path, runs: &[Run], pose: Pose) -> AppResult {
    for run in last_episodes(runs) {
        let Some(r) = run.records.last() else {
            continue;
        };
        let dim = r.states[0].len();
        let mut header: Vec<String> = vec!["step".into()];
        header.extend((0..dim).map(|d| format!("x{d}")));
        header.extend(["angle".into(), "action".into(), "reward".into()]);
        let rows: Vec<Vec<f64>> = r
            .actions
            .iter()
            .enumerate()
            .map(|(t, a)| {
                let mut row = vec![t as f64];
                row.extend(&r.states[t]);
                row.push((pose.angle)(&r.states[t]));
                row.push(a[0]);
                row.push(
                    r.stage_rewards
                        .get(t)
                        .copied()
                        .flatten()
                        .unwrap_or(f64::NAN),
                );
                row
            })
            .collect();
        let header: Vec<&str> = header.iter().map(String::as_str).collect();
        write_csv(
            &out.join(format!("trajectory_{}.csv", run.arm)),
            &header,
            &rows,
        )?;
    }
    Ok(())
}

fn costs(runs: &[Run], arm: &str) -> Vec<Vec<f64>> {
    runs.iter()
        .filter(|r| r.arm == arm)
        .map(|r| r.records.iter().map(cost).collect())
        .collect()
}

fn draw_curves(out: &Path, name: &str, runs: &[Run]) -> AppResult {
    let mut series = Vec::new();
    let mut values = Vec::new();
    let mut episodes = 1.0;
    for arm in ARMS {
        let c = costs(runs, arm);
        if c.is_empty() {
            continue;
        }
        let curve = mean_std(&c);
        episodes = f64::max(episodes, curve.len() as f64 - 1.0);
        values.extend(curve.iter().flat_map(|(m, s)| [m - s, m + s]));
        series.extend(band(&curve, arm_color(arm), &label(arm)));
    }
    let panel = Panel {
        title: format!("{name}: cost per episode (mean ± std over seeds)"),
        x_label: "episode".into(),
        y_label: "cost".into(),
        x_range: (0.0, episodes),
        y_range: padded_range(values),
        series,
    };
    draw_grid(
        &out.join(format!("{name}_curves.png")),
        900,
        420,
        1,
        &[panel],
    )?;
    Ok(())
}

fn label(arm: &str) -> String {
    match arm {
        "nn" => "networks".into(),
        "lwr" => "LWR".into(),
        "true" => "true model".into(),
        _ => "random".into(),
    }
}

/// The last episode's pole angle and action over time per arm, and a strip of poses.
fn draw_swing(out: &Path, name: &str, runs: &[Run], pose: Pose) -> AppResult {
    let (mut angles, mut actions, mut strip) = (Vec::new(), Vec::new(), Vec::new());
    let (mut amin, mut amax) = (0.0f64, 0.0f64);
    for (i, run) in last_episodes(runs).iter().enumerate() {
        let Some(r) = run.records.last() else {
            continue;
        };
        let color = arm_color(run.arm);
        let angle: Vec<(f64, f64)> = r
            .states
            .iter()
            .enumerate()
            .map(|(t, x)| (t as f64, (pose.angle)(x)))
            .collect();
        angles.push(Series::Line {
            points: angle,
            color,
            label: label(run.arm),
        });
        let act: Vec<(f64, f64)> = r
            .actions
            .iter()
            .enumerate()
            .map(|(t, a)| (t as f64, a[0]))
            .collect();
        amin = act.iter().fold(amin, |m, p| m.min(p.1));
        amax = act.iter().fold(amax, |m, p| m.max(p.1));
        actions.push(Series::Line {
            points: act,
            color,
            label: label(run.arm),
        });
        // Twelve poses spread over the episode, one row per arm.
        let n = r.states.len();
        for k in 0..12 {
            let x = &r.states[k * (n - 1) / 11];
            let (a, p) = ((pose.angle)(x), (pose.pivot)(x));
            let base = (k as f64 * 2.5 + p * 0.2, -(i as f64) * 2.5);
            let tip = (base.0 + a.sin(), base.1 + a.cos());
            let lbl = if k == 0 {
                label(run.arm)
            } else {
                String::new()
            };
            strip.push(Series::Line {
                points: vec![base, tip],
                color,
                label: lbl,
            });
        }
    }
    let steps = runs
        .iter()
        .flat_map(|r| r.records.last())
        .map(|r| r.actions.len())
        .max()
        .unwrap_or(1) as f64;
    let panels = [
        Panel {
            title: "pole angle in the first seed's last episode (0 = upright)".into(),
            x_label: "step".into(),
            y_label: "angle (rad)".into(),
            x_range: (0.0, steps),
            y_range: (-3.3, 3.3),
            series: angles,
        },
        Panel {
            title: "action".into(),
            x_label: "step".into(),
            y_label: "action".into(),
            x_range: (0.0, steps),
            y_range: padded_range([amin, amax]),
            series: actions,
        },
        Panel {
            title: "poses over the episode, left to right (one row per arm)".into(),
            x_label: "".into(),
            y_label: "".into(),
            x_range: (-7.0, 29.0),
            y_range: (-2.5 * last_episodes(runs).len() as f64 + 1.0, 1.5),
            series: strip,
        },
    ];
    draw_grid(
        &out.join(format!("{name}_swing.png")),
        1000,
        330,
        1,
        &panels,
    )?;
    Ok(())
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn summary(name: &str, runs: &[Run], late: std::ops::Range<usize>) -> Value {
    let mut arms = serde_json::Map::new();
    for arm in ARMS {
        let mine: Vec<&Run> = runs.iter().filter(|r| r.arm == arm).collect();
        if mine.is_empty() {
            continue;
        }
        let window = |r: &Run| -> Vec<nnddp::rl::EpisodeRecord> {
            r.records.get(late.clone()).unwrap_or(&[]).to_vec()
        };
        let per_seed: Vec<f64> = mine
            .iter()
            .map(|r| mean(&window(r).iter().map(cost).collect::<Vec<_>>()))
            .collect();
        let late_records: Vec<_> = mine.iter().flat_map(|r| window(r)).collect();
        // Only the learned arms have a model whose one-step health means anything.
        let health = one_step(&late_records).filter(|_| matches!(arm, "nn" | "lwr"));
        arms.insert(
            arm.into(),
            json!({
                "mean_cost": mean(&per_seed),
                "mean_cost_all_episodes": mean(&mine.iter().flat_map(|r| r.records.iter().map(cost)).collect::<Vec<_>>()),
                "per_seed_cost": per_seed,
                "held_share": mean(&late_records.iter().map(|e| outcome(e, "held")).collect::<Vec<_>>()),
                "upright_seconds": mean(&late_records.iter().map(|e| outcome(e, "upright_seconds")).collect::<Vec<_>>()),
                "plan_ms_per_step_median": 1e3 * median(late_records.iter().filter(|e| !e.random).map(plan_seconds_per_step).collect()),
                "train_s_per_episode": mean(&late_records.iter().map(|e| e.timings.train).collect::<Vec<_>>()),
                "one_step_rms": health.as_ref().map(|h| h.0.clone()),
                "coverage_2sigma": health.map(|h| h.1),
            }),
        );
    }
    json!({
        "example": name,
        "seeds": runs.iter().map(|r| r.seed).collect::<std::collections::BTreeSet<_>>(),
        "late_episodes": [late.start, late.end],
        "nn_over_true": ratio(&arms),
        "arms": arms,
    })
}

/// The networks' mean late cost over the true model's on the same episodes.
fn ratio(arms: &serde_json::Map<String, Value>) -> Option<f64> {
    let cost = |a: &str| arms.get(a)?.get("mean_cost")?.as_f64();
    Some(cost("nn")? / cost("true")?)
}
