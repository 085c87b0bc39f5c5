//! The paper's experiment: on-line model-based learning of the pouring task (Section IV,
//! Figs. 7-8) with the library's default learner — DNN process models, stochastic DDP on
//! the expected return (`Sum`), the exploration bonus and the models' calibration.
//!
//! `cargo run --release --example pour_online` runs one 40-episode trial (seed 0) and writes
//! into `--out` (default `out/pour_online`): `trial_0/episodes.jsonl` (the episode log; a
//! re-run resumes from it), `trial_0/episodes.csv`, `curves.csv`, `study.json` and
//! `learning_curves.png` (the return and spill per episode, and each process model's
//! one-step error and ±2σ coverage). Its last line is the study's key figures as JSON.
//!
//! Studies over many seeds, ablations, merges of cluster jobs and comparisons with paired
//! tests are the lab's `pour_study` (`cargo run --release -p nnddp-lab --bin pour_study --
//! --help`), which takes these same flags and more.

use std::process::ExitCode;

use clap::Parser;
use nnddp::plot::prepare_output;
use nnddp_lab::pour::{ModelChoice, PlannerChoice, StudyArgs, merge, run_trials};

#[derive(Parser)]
#[command(about = "On-line learning of the pouring task (the paper's experiment)")]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pour_online")]
    out: std::path::PathBuf,
    /// Process models: dnn (the settings that learn on-line), dnn-paper (the authors'
    /// training) or lwr (the paper's baseline).
    #[arg(long, value_enum, default_value_t = ModelChoice::Dnn)]
    model: ModelChoice,
    /// Planner: ddp (the paper's) or cem.
    #[arg(long, value_enum, default_value_t = PlannerChoice::Ddp)]
    planner: PlannerChoice,
    /// Episodes per trial.
    #[arg(long, default_value_t = 40)]
    episodes: usize,
    /// Trials, run in parallel on the available cores; trial K uses seed + K.
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Base seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn run(args: Args) -> nnddp_lab::AppResult<serde_json::Value> {
    let study = StudyArgs {
        model: args.model,
        planner: args.planner,
        episodes: args.episodes,
        seed: args.seed,
        quiet: args.quiet,
        ..StudyArgs::default()
    };
    let out = prepare_output(&args.out)?;
    let trials: Vec<usize> = (0..args.trials).collect();
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    run_trials(&out, &study, &trials, jobs)?;
    Ok(merge(&out, &study, None, "pour_online")?.summary)
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(summary) => {
            println!("{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("pour_online: {e}");
            ExitCode::FAILURE
        }
    }
}
