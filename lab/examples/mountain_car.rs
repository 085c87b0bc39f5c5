//! Gymnasium's MountainCarContinuous-v0 on its own reward (−0.1 u² a step, +100 at the
//! flag), learned on-line by an ensemble of networks and planned by CEM over a receding
//! horizon with optimism over what the ensemble does not know (hallucinated control),
//! beside LWR, the same planner on the true dynamics and random actions, on the same seeds.
//! The planner is given the task's reward and nothing task-specific.
//!
//! `cargo run --release --example mountain_car -- --out out/mountain_car`

// The shared harness; the pendulum-style figures are not used here.
#[allow(dead_code, unused_imports)]
use std::path::Path;

use clap::Parser;
use nnddp::control::MountainCar;
use nnddp::ddp::Criterion;
use nnddp::fsio::write_csv;
use nnddp::nn::NnParams;
use nnddp::plot::{BLUE_, GREEN_, GREY_, ORANGE_, Panel, band, draw_grid, mean_std, padded_range};
use nnddp::rl::{COVERAGE_BAND, LearnerConfig, Optimism};
use nnddp_lab::AppResult;
use nnddp_lab::runner::{
    ARMS, Arm, EnsembleArm, PlannerPreset, Run, StepStudy, StepStudyConfig, control_planner,
    one_step, outcome, plan_seconds_per_step,
};
use serde_json::json;

#[derive(Parser)]
#[command(about = "MountainCarContinuous-v0: ensemble + optimism, LWR, true model, random")]
struct Args {
    /// Output folder (one trial folder per arm and seed, CSV, PNG, JSON).
    #[arg(long, default_value = "out/mountain_car")]
    out: std::path::PathBuf,
    /// Seeds (`first-seed …`).
    #[arg(long, default_value_t = 2)]
    seeds: u64,
    /// The first seed.
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Episodes per seed.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Planning horizon in steps.
    #[arg(long, default_value_t = 80)]
    horizon: usize,
    /// Re-plan every this many steps.
    #[arg(long, default_value_t = 4)]
    replan_every: usize,
    /// Members of the networks' ensemble.
    #[arg(long, default_value_t = 5)]
    members: usize,
    /// The scale of each member's randomised prior, in standard deviations of the
    /// targets (0: none).
    #[arg(long, default_value_t = 1.0)]
    prior: f64,
    /// Optimism `β` (standard deviations of the members' spread; 0: none).
    #[arg(long, default_value_t = 2.0)]
    beta: f64,
    /// The correlation of CEM's noise from step to step.
    #[arg(long, default_value_t = 0.95)]
    correlation: f64,
    /// CEM's samples per iteration.
    #[arg(long, default_value_t = 64)]
    population: usize,
    /// Re-fit the learned models every this many steps within an episode.
    #[arg(long, default_value_t = 200)]
    refit_every: usize,
    /// Plan on the models' propagated Gaussians for the expected reward (`ESum`), not on
    /// their means: the goal's expectation is smooth where its value is a step.
    #[arg(long)]
    gaussian: bool,
    /// Keep the networks' closed-form affine part (shared by every member, so they agree
    /// off the data).
    #[arg(long)]
    affine: bool,
    /// Hidden widths of each member.
    #[arg(long, value_delimiter = ',', default_values_t = [32, 32])]
    hidden: Vec<usize>,
    /// Arms to run (of nn, lwr, true, random).
    #[arg(long, value_delimiter = ',', default_values_t = ARMS.map(String::from))]
    arms: Vec<String>,
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = nnddp::plot::prepare_output(&args.out)?;
    let config = StepStudyConfig {
        nn: NnParams {
            linear_ridge: NnParams::default().linear_ridge.filter(|_| args.affine),
            ..NnParams::default().with_hidden(&args.hidden)
        },
        ensemble: Some(EnsembleArm {
            members: args.members,
            prior: args.prior,
        }),
        learner: LearnerConfig {
            mean_propagation: !args.gaussian,
            refit_every: Some(args.refit_every),
            project_angles: false,
            optimism: (args.beta > 0.0).then_some(Optimism { beta: args.beta }),
            replan_every: args.replan_every,
            ..LearnerConfig::receding_horizon(args.horizon)
        },
        planner: control_planner(&PlannerPreset {
            kind: "cem".into(),
            iterations: 4,
            guesses: 2,
            population: args.population,
            feedback_law: false,
            correlation: args.correlation,
            criterion: if args.gaussian {
                Criterion::ESum
            } else {
                Criterion::Sum
            },
        })?,
        episodes: args.episodes,
        seeds: (args.first_seed..args.first_seed + args.seeds).collect(),
        late: args.episodes.saturating_sub(5)..args.episodes,
        arms: Arm::parse_list(&args.arms)?,
    };
    let study = StepStudy::new(
        "mountain_car",
        MountainCar::gymnasium,
        |_: &MountainCar| MountainCar::true_model(),
        config,
    );
    let runs = study.run_all(&out)?;
    write_episodes(&out, &runs)?;
    draw_returns(&out, &runs)?;
    let summary = summarise(&runs, study.config.late.clone());
    nnddp::fsio::write_atomic(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}

fn write_episodes(out: &Path, runs: &[Run]) -> AppResult {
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

fn draw_returns(out: &Path, runs: &[Run]) -> AppResult {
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

fn summarise(runs: &[Run], late: std::ops::Range<usize>) -> serde_json::Value {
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
