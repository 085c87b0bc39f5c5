//! Stochastic DDP on a 3-stage nonlinear toy chain, planned by the paper's multi-criteria
//! gradient ascent and by the cross-entropy method: the criterion per iteration, the
//! planned trajectories (state mean ± std-dev per stage) and a slice of the criterion.
//!
//! The chain (all models `FnModel` with output noise 0.05², propagated by linearisation):
//!
//! ```text
//! x1 = [x0 + a0, sin(2 a0)]          R1 = −0.1 x1₀²
//! x2 = [x1₀ + 0.5 a1, x1₁ cos(a1)]   (no reward)
//! x3 = [sin(2 x2₀) + x2₁]  (no action)  R3 = cos(3 x3) + 0.5 x3
//! ```
//!
//! `cargo run --release --example ddp_toy -- --out out/ddp_toy`

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::{
    BLUE_, ORANGE_, Panel, Series, draw_grid, padded_range, prepare_output as prepare,
};

use nalgebra::{DMatrix, DVector, dmatrix, dvector};
use nnddp::analytic::FnModel;
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, Criterion, DdpConfig, DdpPlanner, Plan, PlanRequest, Planner,
    Process,
};
use nnddp::task::{ActionBounds, ClosureReward, QuadraticReward};
use nnddp::{Gaussian, ProcessModel};

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

#[derive(Parser)]
#[command(about = "Multi-criteria DDP and CEM on a nonlinear toy chain")]
struct Args {
    /// Output folder for the PNG, CSV and JSON files.
    #[arg(long, default_value = "out/ddp_toy")]
    out: std::path::PathBuf,
    /// Seed of the planners.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Initial state x0.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    x0: f64,
}

fn models() -> AppResult<Vec<FnModel>> {
    let noise = |n: usize| DMatrix::identity(n, n) * 0.05f64.powi(2);
    Ok(vec![
        FnModel::new(
            2,
            2,
            |x| dvector![x[0] + x[1], (2.0 * x[1]).sin()],
            |x| dmatrix![1.0, 1.0; 0.0, 2.0 * (2.0 * x[1]).cos()],
        )?
        .with_noise(noise(2))?,
        FnModel::new(
            3,
            2,
            |x| dvector![x[0] + 0.5 * x[2], x[1] * x[2].cos()],
            |x| dmatrix![1.0, 0.0, 0.5; 0.0, x[2].cos(), -x[1] * x[2].sin()],
        )?
        .with_noise(noise(2))?,
        FnModel::new(
            2,
            1,
            |x| dvector![(2.0 * x[0]).sin() + x[1]],
            |x| dmatrix![2.0 * (2.0 * x[0]).cos(), 1.0],
        )?
        .with_noise(noise(1))?,
    ])
}

/// The toy chain's models, bounds and rewards (module docs).
struct Toy {
    models: Vec<FnModel>,
    bounds: [ActionBounds; 3],
    r1: QuadraticReward,
    r3: ClosureReward,
}

impl Toy {
    fn new() -> AppResult<Self> {
        Ok(Toy {
            models: models()?,
            bounds: [
                ActionBounds::from_pairs(&[(-1.5, 1.5)])?,
                ActionBounds::from_pairs(&[(-2.0, 2.0)])?,
                ActionBounds::none(),
            ],
            r1: QuadraticReward::target(dvector![0.0, 0.0], &dvector![0.1, 0.0])?,
            r3: ClosureReward::new(
                1,
                |x| (3.0 * x[0]).cos() + 0.5 * x[0],
                |x| dvector![-3.0 * (3.0 * x[0]).sin() + 0.5],
            )?,
        })
    }

    fn chain(&self) -> AppResult<Chain<'_>> {
        let procs = self
            .models
            .iter()
            .zip(&self.bounds)
            .map(|(m, b)| Process {
                model: m as &dyn ProcessModel,
                bounds: b,
            })
            .collect();
        Ok(Chain::from_processes(procs)?
            .with_reward(1, &self.r1)?
            .with_reward(3, &self.r3)?)
    }
}

/// One planner's plan: its JSON summary, best criterion per iteration and trajectory.
struct Run {
    name: &'static str,
    result: serde_json::Value,
    history: Vec<f64>,
    states: Vec<Gaussian>,
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = prepare(&args.out)?;
    let toy = Toy::new()?;
    let chain = toy.chain()?;
    let x0 = Gaussian::point(dvector![args.x0])?;
    let request = PlanRequest::new(0, x0.clone()).with_seed(args.seed);
    let planners: Vec<Box<dyn Planner>> = vec![
        Box::new(DdpPlanner::new(DdpConfig::default())?),
        Box::new(CemPlanner::new(CemConfig::default())?),
    ];
    let runs = planners
        .iter()
        .map(|p| plan_with(p.as_ref(), &chain, &request))
        .collect::<AppResult<Vec<Run>>>()?;
    let rows: Vec<Vec<f64>> = runs
        .iter()
        .enumerate()
        .flat_map(|(p, r)| {
            let h = r.history.iter().enumerate();
            h.map(move |(i, v)| vec![p as f64, i as f64, *v])
        })
        .collect();
    let header = ["planner_is_cem", "iteration", "best_criterion"];
    write_csv(&out.join("criterion.csv"), &header, &rows)?;
    let results: Vec<serde_json::Value> = runs.iter().map(|r| r.result.clone()).collect();
    let panels = [
        criterion_panel(&runs),
        trajectory_panel(&runs),
        criterion_slice(&chain, &x0, &results)?,
    ];
    draw_grid(&out.join("ddp_toy.png"), 620, 400, 3, &panels)?;
    let summary = serde_json::json!({"example": "ddp_toy", "x0": args.x0, "seed": args.seed, "plans": results, "out": out.display().to_string()});
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// Plans once with `planner` and rolls its plan out.
fn plan_with(planner: &dyn Planner, chain: &Chain<'_>, request: &PlanRequest) -> AppResult<Run> {
    let start = std::time::Instant::now();
    let plan = planner.plan(chain, request)?;
    let seconds = start.elapsed().as_secs_f64();
    let roll = chain.rollout(0, &request.state, &plan.actions, false)?;
    Ok(Run {
        name: planner.name(),
        result: serde_json::json!({
            "planner": planner.name(),
            "value": plan.value,
            "actions": plan.actions.iter().flatten().copied().collect::<Vec<f64>>(),
            "iterations": plan.report.iterations,
            "evaluations": plan.report.evaluations,
            "stop": format!("{:?}", plan.report.stop),
            "seconds": seconds,
        }),
        history: criterion_history(&plan),
        states: roll.states,
    })
}

/// The best criterion so far per iteration, one line per planner.
fn criterion_panel(runs: &[Run]) -> Panel {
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
fn trajectory_panel(runs: &[Run]) -> Panel {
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

/// The best criterion value after each iteration, over all phases.
fn criterion_history(plan: &Plan) -> Vec<f64> {
    let mut best = plan
        .report
        .initial_values
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut out = vec![best];
    for phase in &plan.report.phases {
        for v in phase.values.iter().skip(1) {
            best = best.max(*v);
            out.push(best);
        }
    }
    out
}

/// `J(a0, a1*)` over a0 with a1 at the DDP plan's value, the planners' a0 marked.
fn criterion_slice(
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
