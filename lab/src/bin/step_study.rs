//! A study of a built-in time-stepped task from a configuration file: every arm (networks,
//! LWR, the true model, random actions) on the same seeds, each seed a resumable trial.
//!
//! ```sh
//! cargo run --release -p nnddp-lab --bin step_study -- --task pendulum --print-config > p.json
//! cargo run --release -p nnddp-lab --bin step_study -- --task pendulum --config p.json
//! ```
//!
//! The file is a `nnddp_lab::runner::StepStudyConfig` in JSON; the fields it leaves out take
//! their defaults. The last line printed is the study's summary as JSON.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use nnddp::control::{CartPoleConfig, CartPoleSwingUp, MountainCar, Pendulum};
use nnddp_lab::AppResult;
use nnddp_lab::runner::{Pose, Run, StepStudy, StepStudyConfig, write_outputs};

/// The built-in tasks.
#[derive(Clone, Copy, ValueEnum)]
enum Task {
    /// Gymnasium's Pendulum-v1.
    Pendulum,
    /// The cart-pole swing-up on CartPole-v1's equations.
    Cartpole,
    /// Gymnasium's MountainCarContinuous-v0.
    MountainCar,
}

#[derive(Parser)]
#[command(about = "A study of a built-in time-stepped task from a JSON configuration")]
struct Args {
    /// The task.
    #[arg(long, value_enum)]
    task: Task,
    /// The study's settings (`StepStudyConfig` as JSON; omitted fields take their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the default configuration and exit.
    #[arg(long)]
    print_config: bool,
    /// Output folder (default `out/step_study/<task>`).
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Runs `config` on `task` into `out` and returns the runs and the pose the plots draw.
fn run_task(
    task: Task,
    config: StepStudyConfig,
    out: &std::path::Path,
) -> AppResult<(Vec<Run>, Pose)> {
    Ok(match task {
        Task::Pendulum => {
            let study = StepStudy::new(
                "pendulum",
                Pendulum::gymnasium,
                Pendulum::true_model,
                config,
            );
            let pose = Pose::PENDULUM;
            (study.run_all(out)?, pose)
        }
        Task::Cartpole => {
            CartPoleSwingUp::new(CartPoleConfig::default())?; // the constants, checked once
            let make = || CartPoleSwingUp::new(CartPoleConfig::default()).expect("checked above");
            let study = StepStudy::new("cartpole", make, CartPoleSwingUp::true_model, config);
            let pose = Pose::CART_POLE;
            (study.run_all(out)?, pose)
        }
        Task::MountainCar => {
            let exact = |_: &MountainCar| MountainCar::true_model();
            let study = StepStudy::new("mountain_car", MountainCar::gymnasium, exact, config);
            let pose = Pose::FIRST_COMPONENT;
            (study.run_all(out)?, pose)
        }
    })
}

fn run(args: &Args) -> AppResult<serde_json::Value> {
    if args.print_config {
        return Ok(serde_json::to_value(StepStudyConfig::default())?);
    }
    let config: StepStudyConfig = match &args.config {
        Some(path) => serde_json::from_str(&nnddp::fsio::read_bounded(path, 1 << 20)?)?,
        None => StepStudyConfig::default(),
    };
    let name = args
        .task
        .to_possible_value()
        .map(|v| v.get_name().to_string());
    let name = name.unwrap_or_default();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/step_study").join(&name));
    let out = nnddp::plot::prepare_output(&out)?;
    let late = config.late.clone();
    let (runs, pose) = run_task(args.task, config, &out)?;
    write_outputs(&out, &name, &runs, late, pose)
}

fn main() -> std::process::ExitCode {
    nnddp_lab::exit_with("step_study", run(&Args::parse()))
}
