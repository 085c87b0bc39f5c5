//! Gymnasium's Pendulum-v1 learned on-line and controlled by receding-horizon DDP on the
//! learned model (one network of the state change shared by every step), beside LWR, the
//! same planner on the true dynamics and random actions, on the same seeds.
//!
//! `cargo run --release --example pendulum -- --out out/pendulum`

use clap::Parser;
use nnddp::control::Pendulum;
use nnddp::nn::NnConfig;
use nnddp::rl::LearnerConfig;
use nnddp_lab::AppResult;
use nnddp_lab::runner::{
    ARMS, Arm, PlannerPreset, Pose, StepStudy, StudyConfig, control_planner, write_outputs,
};

#[derive(Parser)]
#[command(about = "Pendulum-v1: learned networks, LWR, true model and random actions")]
struct Args {
    /// Output folder (one trial folder per arm and seed, CSV, PNG, JSON).
    #[arg(long, default_value = "out/pendulum")]
    out: std::path::PathBuf,
    /// Seeds 0, 1, … (10 for the benchmark).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// The first seed (seeds `first-seed … first-seed + seeds − 1`).
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Episodes per seed.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Planning horizon in steps.
    #[arg(long, default_value_t = 20)]
    horizon: usize,
    /// Gradient iterations per plan.
    #[arg(long, default_value_t = 5)]
    iterations: usize,
    /// The planner: ilqr (iterative LQR) or ddp (the paper's gradient ascent).
    #[arg(long, default_value = "ddp")]
    planner: String,
    /// Plan on the models' means only (certainty equivalence), not their propagated
    /// Gaussians.
    #[arg(long)]
    mean_propagation: bool,
    /// Re-fit the learned models every this many steps within an episode (default: after
    /// each episode).
    #[arg(long)]
    refit_every: Option<usize>,
    /// Arms to run (of nn, lwr, true, random).
    #[arg(long, value_delimiter = ',', default_values_t = ARMS.map(String::from))]
    arms: Vec<String>,
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = nnddp::plot::prepare_output(&args.out)?;
    let config = StudyConfig {
        nn: NnConfig::default().with_hidden(&[64, 64]),
        ensemble: None,
        learner: LearnerConfig {
            mean_propagation: args.mean_propagation,
            refit_every: args.refit_every,
            ..LearnerConfig::receding_horizon(args.horizon)
        },
        planner: control_planner(&PlannerPreset {
            kind: args.planner.clone(),
            iterations: args.iterations,
            ..PlannerPreset::default()
        })?,
        episodes: args.episodes,
        seeds: (args.first_seed..args.first_seed + args.seeds).collect(),
        late: args.episodes / 2..args.episodes,
        arms: Arm::parse_list(&args.arms)?,
    };
    let study = StepStudy::new(
        "pendulum",
        Pendulum::gymnasium,
        Pendulum::true_model,
        config,
    );
    let runs = study.run_all(&out)?;
    let pose = Pose::PENDULUM;
    let summary = write_outputs(&out, "pendulum", &runs, study.config.late.clone(), pose)?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
