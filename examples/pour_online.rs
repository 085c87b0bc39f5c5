//! On-line model-based learning of the pouring task (the paper's Section IV, Figs. 7-8).
//!
//! `cargo run --release --example pour_online` runs one trial of DNN-Sum/Grad and draws its
//! learning curve. A study runs several trials in parallel (`--trials`), or one trial per
//! job (`--trial K`, e.g. a Slurm array) followed by `--merge`; `--compare A,B` draws merged
//! studies side by side with paired tests (t and Wilcoxon) on the last 20 episodes.
//!
//! Each trial (`nnddp::rl::Trial`) writes `trial_K/episodes.jsonl` (appended per episode;
//! a re-run resumes from it and from `trial_K/checkpoint.msgpack`, re-fitting only the
//! episodes after the checkpoint, but only under the settings recorded in
//! `trial_K/episodes.setup.json`),
//! `trial_K/episodes.csv` and `trial_K/models/`. The study writes `curves.csv`,
//! `study.json` and `learning_curves.png`.

mod online;

use clap::Parser;
use nnddp::plot::prepare_output as prepare;

use nnddp::rl::report::{POURING, render_blocks};
use online::{
    ArchiveTarget, ModelChoice, PlannerChoice, Study, StudyArgs, compare, merge, run_trials,
};

/// The result type of `main`.
type AppResult<T = ()> = Result<T, Box<dyn std::error::Error>>;

#[derive(Parser, Clone)]
#[command(about = "On-line learning of the pouring task with NN or LWR models and DDP or CEM")]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pour_online")]
    out: std::path::PathBuf,
    /// Process models: dnn (the settings that learn on-line), dnn-paper (the authors'
    /// training) or lwr.
    #[arg(long, value_enum, default_value_t = ModelChoice::Dnn)]
    model: ModelChoice,
    /// Planner: ddp (the paper's) or cem.
    #[arg(long, value_enum, default_value_t = PlannerChoice::Ddp)]
    planner: PlannerChoice,
    /// Episodes per trial.
    #[arg(long, default_value_t = 40)]
    episodes: usize,
    /// Trials (run in parallel on the available cores).
    #[arg(long, default_value_t = 1)]
    trials: usize,
    /// Run only trial K of the study (for job arrays); combine with --merge afterwards.
    #[arg(long)]
    trial: Option<usize>,
    /// Only merge the trials found in --out into the study's curves.
    #[arg(long)]
    merge: bool,
    /// Draw merged studies (comma-separated folders) together and test their difference.
    #[arg(long, value_delimiter = ',')]
    compare: Vec<std::path::PathBuf>,
    /// Labels for --compare (comma-separated); with --archive, the arm's label.
    #[arg(long, value_delimiter = ',')]
    labels: Vec<String>,
    /// Also write the merged study's compact archive (`nnddp::rl::archive`) to this file
    /// (the study folder always gets `archive.csv`).
    #[arg(long)]
    archive: Option<std::path::PathBuf>,
    /// The commit of the binary that ran the study, recorded in the --archive file.
    #[arg(long, default_value = "")]
    commit: String,
    /// Recompute the archive tables of a Markdown file in place (`nnddp::rl::report`; the
    /// arms are read under --archive-root) and exit.
    #[arg(long)]
    report: Option<std::path::PathBuf>,
    /// The folder the --report tables' arms are read from.
    #[arg(long, default_value = "results/archive")]
    archive_root: std::path::PathBuf,
    /// Base seed; trial K uses seed + K.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The redundant 47-D states (12, 13, 16, 4, 2).
    #[arg(long)]
    redundant: bool,
    /// Propagate the networks' moments in the correlated mode (with the paper's mean
    /// gradient, the one it has) instead of the diagonal one.
    #[arg(long)]
    correlated: bool,
    /// Use the models' error bars as trained (the paper), without the on-line calibration
    /// against the run's one-step checks (`nnddp::rl::Calibration`).
    #[arg(long)]
    uncalibrated: bool,
    /// Ablation: train the error network `ΔF` on `F`'s in-sample residuals (the paper)
    /// instead of the preset's cross-fitted ones (`NnParams::error_folds` = 0).
    #[arg(long)]
    no_cross_fit: bool,
    /// Ablation: train both networks with the authors' optimiser (AdaDelta,
    /// `Optimizer::PAPER`) instead of the preset's Adam; the rest of the preset's training
    /// (minibatch, plateau stop, weight decay) is kept.
    #[arg(long)]
    paper_optimizer: bool,
    /// The plain spill stop of the authors' state machine: no ballistic prediction of
    /// where the particles in the air land (`TaskSettings::landing_prediction` = false).
    #[arg(long)]
    plain_stop: bool,
    /// Particles in the source cup.
    #[arg(long, default_value_t = 100)]
    particles: usize,
    /// Cap on network training updates per re-fit (default: the preset's, 3000 for dnn,
    /// the authors' 5000 for dnn-paper).
    #[arg(long)]
    updates: Option<usize>,
    /// Parallel workers (default: the available cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Checkpoint each trial's models every this many episodes and at its end, so a
    /// resumed trial re-fits only the episodes after its checkpoint (0: no checkpoints;
    /// resuming then re-fits every logged episode).
    #[arg(long, default_value_t = 10)]
    checkpoint_every: usize,
    /// Episodes of random actions at the start (default: the learner's preset, the
    /// paper's 3).
    #[arg(long)]
    random_episodes: Option<usize>,
    /// Plan on the optimistic criterion `Ucb { kappa }` (mean plus kappa standard
    /// deviations of the return) instead of the paper's `Sum`.
    #[arg(long)]
    ucb: Option<f64>,
    /// The exploration bonus' κ (`nnddp::rl::Exploration`; 0: none; default: the learner's
    /// preset).
    #[arg(long)]
    explore: Option<f64>,
    /// The exploration kernel's length scale, in units of the action's range (default: the
    /// preset's).
    #[arg(long)]
    explore_length: Option<f64>,
    /// The exploration's caution ρ: below a recent regret of ρ/κ the bonus becomes a
    /// penalty on untried actions (default: the preset's; 0: none).
    #[arg(long)]
    caution: Option<f64>,
    /// The statistic of the last returns behind the exploration's regret: mean, median or
    /// best (default: the preset's, best).
    #[arg(long)]
    regret: Option<nnddp::rl::Regret>,
    /// The networks as an ensemble of this many members (`nnddp::Ensemble`; default: one
    /// network).
    #[arg(long)]
    members: Option<usize>,
    /// The scale of each ensemble member's randomised prior (`nnddp::Prior`), in standard
    /// deviations of the targets (default 0: none).
    #[arg(long)]
    prior: Option<f64>,
    /// Hallucinated optimism's β (`nnddp::rl::Optimism`; replaces the exploration bonus).
    #[arg(long)]
    optimism: Option<f64>,
    /// Plan on the models' means only (`LearnerConfig::mean_propagation`), without
    /// propagating the predicted covariances.
    #[arg(long)]
    mean_propagation: bool,
    /// Fail (after writing the summary) when a trial does not end at the optimum (last-20
    /// return ≤ −0.05): the check of a study before its results are released.
    #[arg(long)]
    require_optimum: bool,
}

fn main() -> AppResult {
    let args = Args::parse();
    if let Some(doc) = &args.report {
        let text = nnddp::fsio::read_bounded(doc, 16 << 20)?;
        let rendered = render_blocks(&text, &args.archive_root, &POURING)?;
        let changed = rendered != text;
        if changed {
            nnddp::fsio::write_atomic(doc, rendered.as_bytes())?;
        }
        let summary =
            serde_json::json!({"example": "pour_online", "report": doc, "changed": changed});
        println!("{summary}");
        return Ok(());
    }
    let out = prepare(&args.out)?;
    if !args.compare.is_empty() {
        let summary = compare(&out, &args.compare, &args.labels)?;
        println!("{summary}");
        return Ok(());
    }
    let study_args = StudyArgs {
        model: args.model,
        planner: args.planner,
        episodes: args.episodes,
        seed: args.seed,
        redundant: args.redundant,
        correlated: args.correlated,
        uncalibrated: args.uncalibrated,
        no_cross_fit: args.no_cross_fit,
        paper_optimizer: args.paper_optimizer,
        plain_stop: args.plain_stop,
        particles: args.particles,
        updates: args.updates,
        quiet: args.quiet,
        checkpoint_every: args.checkpoint_every,
        random_episodes: args.random_episodes,
        ucb: args.ucb,
        explore: args.explore,
        explore_length: args.explore_length,
        caution: args.caution,
        regret: args.regret,
        members: args.members,
        prior: args.prior,
        optimism: args.optimism,
        mean_propagation: args.mean_propagation,
    };
    if !args.merge {
        let trials: Vec<usize> = match args.trial {
            Some(k) => vec![k],
            None => (0..args.trials).collect(),
        };
        let jobs = args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
        run_trials(&out, &study_args, &trials, jobs)?;
        if args.trial.is_some() {
            let summary = serde_json::json!({"example": "pour_online", "trial": args.trial, "out": out.display().to_string()});
            println!("{summary}");
            return Ok(());
        }
    }
    let target = args.archive.as_ref().map(|path| ArchiveTarget {
        path: path.clone(),
        label: args.labels.first().cloned(),
        commit: args.commit.clone(),
    });
    let study: Study = merge(&out, &study_args, target.as_ref())?;
    println!("{}", study.summary);
    let stuck = &study.summary["stuck_trials"];
    if args.require_optimum && stuck.as_array().is_some_and(|s| !s.is_empty()) {
        return Err(format!("trials {stuck} do not end at the optimum").into());
    }
    Ok(())
}
