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

mod figures;

use clap::Parser;
use figures::{criterion_panel, criterion_slice, trajectory_panel};
use nnddp::fsio::write_csv;
use nnddp::plot::{draw_grid, prepare_output as prepare};

use nalgebra::{DMatrix, dmatrix, dvector};
use nnddp::analytic::FnModel;
use nnddp::ddp::{
    CemConfig, CemPlanner, Chain, DdpConfig, DdpPlanner, Plan, PlanRequest, Planner, Process,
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
/// One planner's plan: its figures, its criterion per iteration and its rollout.
pub struct Run {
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
        states: roll.states().to_vec(),
    })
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
