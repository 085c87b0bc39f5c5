//! Gymnasium's MountainCarContinuous-v0 on its own reward (−0.1 u² a step, +100 at the
//! flag), learned on-line by an ensemble of networks and planned by CEM over a receding
//! horizon with optimism over what the ensemble does not know (hallucinated control),
//! beside LWR, the same planner on the true dynamics and random actions, on the same seeds.
//! The planner is given the task's reward and nothing task-specific.
//!
//! `cargo run --release --example mountain_car -- --out out/mountain_car`

mod outputs;

use clap::Parser;
use nnddp::control::MountainCar;
use nnddp::ddp::Criterion;
use nnddp::nn::NnConfig;
use nnddp::rl::{LearnerConfig, Optimism};
use nnddp_lab::AppResult;
use nnddp_lab::runner::{
    ARMS, Arm, EnsembleArm, PlannerPreset, StepStudy, StudyConfig, control_planner,
};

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
    let config = StudyConfig {
        nn: NnConfig {
            linear_ridge: NnConfig::default().linear_ridge.filter(|_| args.affine),
            ..NnConfig::default().with_hidden(&args.hidden)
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
    outputs::write_episodes(&out, &runs)?;
    outputs::draw_returns(&out, &runs)?;
    let summary = outputs::summarise(&runs, study.config.late.clone());
    nnddp::fsio::write_atomic(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}
