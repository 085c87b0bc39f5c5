//! A cart-pole swing-up on Gymnasium's CartPole-v1 equations (continuous force, the pole
//! starting down, PILCO's saturating cost) learned on-line and controlled by
//! receding-horizon DDP on the learned model, beside LWR, the same planner on the true
//! dynamics and random actions, on the same seeds.
//!
//! `cargo run --release --example cartpole -- --out out/cartpole`

use clap::Parser;
use nnddp::control::{CartPoleConfig, CartPoleSwingUp};
use nnddp::nn::NnConfig;
use nnddp::rl::{LearnerConfig, WarmStart};
use nnddp_lab::AppResult;
use nnddp_lab::runner::{
    ARMS, Arm, PlannerPreset, Pose, StepStudy, StudyConfig, control_planner, write_outputs,
};

#[derive(Parser)]
#[command(about = "Cart-pole swing-up: learned networks, LWR, true model and random actions")]
struct Args {
    /// Output folder (one trial folder per arm and seed, CSV, PNG, JSON).
    #[arg(long, default_value = "out/cartpole")]
    out: std::path::PathBuf,
    /// Seeds 0, 1, … (10 for the benchmark).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// The first seed (seeds `first-seed … first-seed + seeds − 1`).
    #[arg(long, default_value_t = 0)]
    first_seed: u64,
    /// Episodes per seed.
    #[arg(long, default_value_t = 15)]
    episodes: usize,
    /// Planning horizon in control steps of 0.1 s.
    #[arg(long, default_value_t = 15)]
    horizon: usize,
    /// Gradient iterations per plan.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// Initial guesses per plan (the warm start and random ones).
    #[arg(long, default_value_t = 3)]
    guesses: usize,
    /// The planner: ilqr (iterative LQR) or ddp (the paper's gradient ascent).
    #[arg(long, default_value = "cem+ilqr")]
    planner: String,
    /// Episodes of random actions before the learned arms plan.
    #[arg(long, default_value_t = 3)]
    random_episodes: usize,
    /// Plan on the models' means only (certainty equivalence; `false`: their propagated
    /// Gaussians, 4-5× slower for the same results on this task).
    #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
    mean_propagation: bool,
    /// Hidden layer widths of the network model.
    #[arg(long, value_delimiter = ',', default_values_t = [64, 64])]
    hidden: Vec<usize>,
    /// Weight decay of the mean network's training (`TrainConfig::weight_decay`).
    #[arg(long, default_value_t = nnddp::nn::TrainConfig::default().weight_decay)]
    weight_decay: f64,
    /// Most updates per training call of the mean network (`TrainConfig::max_updates`).
    #[arg(long, default_value_t = nnddp::nn::TrainConfig::default().max_updates)]
    max_updates: usize,
    /// Re-fit the learned models every this many steps within an episode (default: after
    /// each episode).
    #[arg(long)]
    refit_every: Option<usize>,
    /// CEM's samples per iteration.
    #[arg(long, default_value_t = 24)]
    population: usize,
    /// The planner's extra cost per step beyond the track (`CartPoleConfig::track_penalty`;
    /// not part of the episode's cost).
    #[arg(long, default_value_t = CartPoleConfig::default().track_penalty)]
    track_penalty: f64,
    /// Warm-start each re-plan from the previous plan rolled out through iLQR's feedback
    /// law (`WarmStart::Feedback`) instead of its actions shifted.
    #[arg(long)]
    feedback_warm_start: bool,
    /// Arms to run (of nn, lwr, true, random).
    #[arg(long, value_delimiter = ',', default_values_t = ARMS.map(String::from))]
    arms: Vec<String>,
}

fn swing_up(track_penalty: f64) -> AppResult<impl Fn() -> CartPoleSwingUp + Sync + 'static> {
    let config = CartPoleConfig {
        track_penalty,
        ..CartPoleConfig::default()
    };
    CartPoleSwingUp::new(config)?; // the constants are checked here, once
    Ok(move || CartPoleSwingUp::new(config).expect("checked above"))
}

/// The network model: the default settings with the widths and training budget asked for.
fn network(args: &Args) -> NnConfig {
    let mut nn = NnConfig::default().with_hidden(&args.hidden);
    nn.train.weight_decay = args.weight_decay;
    nn.train.max_updates = args.max_updates;
    nn
}

fn main() -> AppResult {
    let args = Args::parse();
    let out = nnddp::plot::prepare_output(&args.out)?;
    let config = StudyConfig {
        nn: network(&args),
        ensemble: None,
        learner: LearnerConfig {
            mean_propagation: args.mean_propagation,
            refit_every: args.refit_every,
            warm_start: if args.feedback_warm_start {
                WarmStart::Feedback
            } else {
                WarmStart::Shifted
            },
            random_episodes: args.random_episodes,
            ..LearnerConfig::receding_horizon(args.horizon)
        },
        planner: control_planner(&PlannerPreset {
            kind: args.planner.clone(),
            iterations: args.iterations,
            guesses: args.guesses,
            population: args.population,
            feedback_law: args.feedback_warm_start,
            ..PlannerPreset::default()
        })?,
        episodes: args.episodes,
        seeds: (args.first_seed..args.first_seed + args.seeds).collect(),
        late: args.episodes.saturating_sub(5)..args.episodes,
        arms: Arm::parse_list(&args.arms)?,
    };
    let make = swing_up(args.track_penalty)?;
    let study = StepStudy::new("cartpole", make, CartPoleSwingUp::true_model, config);
    let runs = study.run_all(&out)?;
    let pose = Pose::CART_POLE;
    let summary = write_outputs(&out, "cartpole", &runs, study.config.late.clone(), pose)?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
