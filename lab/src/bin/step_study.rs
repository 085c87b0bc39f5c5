//! A study of a built-in time-stepped task from a configuration file: every arm (networks,
//! LWR, the true model, random actions) on the same seeds, each seed a resumable trial.
//!
//! ```sh
//! cargo run --release -p nnddp-lab --bin step_study -- --task pendulum --print-config > p.json
//! cargo run --release -p nnddp-lab --bin step_study -- --task pendulum --config p.json
//! ```
//!
//! The file is a `nnddp_lab::runner::StudyConfig` in JSON; the fields it leaves out take
//! their defaults. The last line printed is the study's summary as JSON.
//!
//! On a cluster, each task of an array runs one trial (`--trial K`, `K` from 0 to
//! `--count-trials` − 1, arm by arm and seed by seed) and a last job merges them (`--merge`:
//! the outputs from the logs, refusing a trial that is missing, unfinished or of another
//! setup). A killed trial resumes from its log when run again.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};
use nnddp::control::{CartPoleConfig, CartPoleSwingUp, MountainCar, Pendulum};
use nnddp_lab::AppResult;
use nnddp_lab::runner::{Pose, Run, StepStudy, StudyConfig, write_outputs};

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
    /// The study's settings (`StudyConfig` as JSON; omitted fields take their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Print the default configuration and exit.
    #[arg(long)]
    print_config: bool,
    /// Output folder (default `out/step_study/<task>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run (or resume) only trial K and print its key figures.
    #[arg(long, value_name = "K", conflicts_with = "merge")]
    trial: Option<usize>,
    /// Write the outputs from the trials' logs without running anything.
    #[arg(long)]
    merge: bool,
    /// Print the number of trials (`{"trials": N}`) and exit.
    #[arg(long)]
    count_trials: bool,
}

/// What the program does with a study.
#[derive(Clone, Copy)]
enum Mode {
    /// Run every trial, two at a time.
    All,
    /// Run one trial.
    Trial(usize),
    /// Read every trial's log.
    Merge,
    /// Count the trials.
    Count,
}

/// What a mode gives back.
enum Done {
    Runs(Vec<Run>, Pose),
    One(Run),
    Count(usize),
}

fn go<T: nnddp::task::StepTask + Send + 'static>(
    study: StepStudy<T>,
    pose: Pose,
    mode: Mode,
    out: &std::path::Path,
) -> AppResult<Done> {
    Ok(match mode {
        Mode::All => Done::Runs(study.run_all(out)?, pose),
        Mode::Merge => Done::Runs(study.collect(out)?, pose),
        Mode::Trial(k) => Done::One(study.run_trial(k, out)?),
        Mode::Count => Done::Count(study.jobs().len()),
    })
}

/// Does `mode` with `config` on `task` in `out`.
fn run_task(task: Task, config: StudyConfig, mode: Mode, out: &std::path::Path) -> AppResult<Done> {
    match task {
        Task::Pendulum => {
            let study = StepStudy::new(
                "pendulum",
                Pendulum::gymnasium,
                Pendulum::true_model,
                config,
            );
            go(study, Pose::PENDULUM, mode, out)
        }
        Task::Cartpole => {
            CartPoleSwingUp::new(CartPoleConfig::default())?; // the constants, checked once
            let make = || CartPoleSwingUp::new(CartPoleConfig::default()).expect("checked above");
            let study = StepStudy::new("cartpole", make, CartPoleSwingUp::true_model, config);
            go(study, Pose::CART_POLE, mode, out)
        }
        Task::MountainCar => {
            let exact = |_: &MountainCar| MountainCar::true_model();
            let study = StepStudy::new("mountain_car", MountainCar::gymnasium, exact, config);
            go(study, Pose::FIRST_COMPONENT, mode, out)
        }
    }
}

fn run(args: &Args) -> AppResult<serde_json::Value> {
    if args.print_config {
        return Ok(serde_json::to_value(StudyConfig::default())?);
    }
    let config: StudyConfig = match &args.config {
        Some(path) => serde_json::from_str(&nnddp::fsio::read_bounded(path, 1 << 20)?)?,
        None => StudyConfig::default(),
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
    let mode = match (args.trial, args.merge, args.count_trials) {
        (_, _, true) => Mode::Count,
        (Some(k), _, _) => Mode::Trial(k),
        (None, true, _) => Mode::Merge,
        (None, false, _) => Mode::All,
    };
    let out = nnddp::plot::prepare_output(&out)?;
    let late = config.late.clone();
    match run_task(args.task, config, mode, &out)? {
        Done::Runs(runs, pose) => write_outputs(&out, &name, &runs, late, pose),
        Done::One(run) => Ok(serde_json::json!({
            "arm": run.arm,
            "seed": run.seed,
            "episodes": run.records.len(),
            "late_cost": late_cost(&run, late),
        })),
        Done::Count(n) => Ok(serde_json::json!({ "trials": n })),
    }
}

/// The trial's mean cost (its task's own) over the `late` episodes it has.
fn late_cost(run: &Run, late: std::ops::Range<usize>) -> Option<f64> {
    let costs: Vec<f64> = run
        .records
        .get(late.start.min(run.records.len())..late.end.min(run.records.len()))?
        .iter()
        .map(nnddp_lab::runner::cost)
        .collect();
    (!costs.is_empty()).then(|| costs.iter().sum::<f64>() / costs.len() as f64)
}

fn main() -> std::process::ExitCode {
    nnddp_lab::exit_with("step_study", run(&Args::parse()))
}
