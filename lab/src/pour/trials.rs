//! Running a study's trials: in parallel on worker threads, each a resumable
//! [`nnddp::rl::Trial`] with a progress bar.

use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use nnddp::fsio::write_csv;
use nnddp::pour::PourTask;
use nnddp::rl::{
    Exploration, LearnerConfig, OnlineLearner, Optimism, Trial, TrialConfig, TrialEvent,
};

use super::{COLUMNS, StudyArgs, WINDOW, episode_row, model_kind, planner, pour_config};
use crate::AppResult;
use crate::provenance::Build;

/// Runs the given trials on `jobs` worker threads.
pub fn run_trials(out: &Path, args: &StudyArgs, trials: &[usize], jobs: usize) -> AppResult {
    model_kind(args)?;
    planner(args).build()?;
    let bars = MultiProgress::new();
    if args.quiet {
        bars.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    let next = AtomicUsize::new(0);
    let errors = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, trials.len().max(1)) {
            scope.spawn(|| {
                while let Some(&k) = trials.get(next.fetch_add(1, Ordering::SeqCst)) {
                    let bar = bars.add(ProgressBar::new(args.episodes as u64));
                    bar.set_style(
                        ProgressStyle::with_template(
                            "trial {prefix:>2} [{bar:30}] {pos}/{len} {msg} ({elapsed}, eta {eta})",
                        )
                        .expect("valid template")
                        .progress_chars("=> "),
                    );
                    bar.set_prefix(k.to_string());
                    if let Err(e) = run_trial(&out.join(format!("trial_{k}")), args, k, &bar) {
                        errors
                            .lock()
                            .expect("no panics while holding it")
                            .push(format!("trial {k}: {e}"));
                    }
                    bar.finish();
                }
            });
        }
    });
    let errors = errors.into_inner().expect("threads joined");
    if errors.is_empty() {
        Ok(())
    } else {
        Err(anyhow::anyhow!(errors.join("; ")))
    }
}

/// The learner's exploration: the preset's with `--explore`, `--explore-length`,
/// `--caution`, `--regret` and `--promise` applied (`--explore 0`: none).
fn exploration(args: &StudyArgs, preset: Option<Exploration>) -> Option<Exploration> {
    let base = preset.unwrap_or_default();
    match args.explore {
        Some(0.0) => None,
        Some(kappa) => Some(Exploration { kappa, ..base }),
        None => preset,
    }
    .map(|e| Exploration {
        length_scale: args.explore_length.unwrap_or(e.length_scale),
        caution: args.caution.unwrap_or(e.caution),
        regret: args.regret.unwrap_or(e.regret),
        promise: args.promise.unwrap_or(e.promise),
        ..e
    })
}

/// One trial: resumes from its log when there is one.
fn run_trial(dir: &Path, args: &StudyArgs, k: usize, bar: &ProgressBar) -> AppResult {
    let mut task = PourTask::new(pour_config(args))?;
    let planner_setup = planner(args);
    let planner = planner_setup.build()?;
    let preset = if args.paper_loop {
        LearnerConfig::paper()
    } else {
        LearnerConfig::default()
    };
    let config = LearnerConfig {
        seed: args.seed + k as u64,
        calibration: preset.calibration.filter(|_| !args.uncalibrated),
        random_episodes: args.random_episodes.unwrap_or(preset.random_episodes),
        exploration: match args.optimism {
            Some(_) => None,
            None => exploration(args, preset.exploration),
        },
        optimism: args.optimism.map(|beta| Optimism { beta }),
        mean_propagation: args.mean_propagation || preset.mean_propagation,
        clip_to_ranges: args.clip || preset.clip_to_ranges,
        ..preset
    };
    let kind = model_kind(args)?;
    let mut learner = OnlineLearner::new(&task, &kind, config)?;
    // Everything that shapes the episodes except their number, so a finished study can be
    // extended with more `--episodes` but never resumed under other settings.
    let setup = serde_json::json!({
        "nnddp": env!("CARGO_PKG_VERSION"),
        "task": task.config(),
        "model": kind,
        "planner": planner_setup,
        "learner": config,
    });
    let trial = Trial::open(dir, &setup)?;
    record_build(dir, args, k)?;
    let options = TrialConfig {
        episodes: args.episodes,
        checkpoint_every: args.checkpoint_every,
    };
    trial.run(
        &mut learner,
        &mut task,
        planner.as_ref(),
        options,
        &mut |event| match event {
            TrialEvent::Repaired(repair) => eprintln!(
                "warning: trial {k}: the log's last line was unterminated ({repair:?}); that episode runs again"
            ),
            TrialEvent::CheckpointIgnored(e) => {
                eprintln!("warning: trial {k}: checkpoint not used ({e}); replaying the log")
            }
            TrialEvent::Resumed { from_checkpoint, replayed } => {
                bar.set_position((from_checkpoint + replayed) as u64)
            }
            TrialEvent::Episode { record, history } => {
                let recent = &history[history.len().saturating_sub(WINDOW)..];
                let avg =
                    recent.iter().map(|r| r.total_reward).sum::<f64>() / recent.len() as f64;
                bar.set_message(format!(
                    "return {:+.2} (avg of last {} {avg:+.2})",
                    record.total_reward,
                    recent.len()
                ));
                bar.inc(1);
            }
            _ => {}
        },
    )?;
    std::fs::create_dir_all(dir.join("models"))?;
    for (i, m) in learner.models().iter().enumerate() {
        m.save_predictor(dir.join("models").join(format!("process_{i}.json")))?;
    }
    let rows: Vec<Vec<f64>> = learner.history().iter().map(episode_row).collect();
    write_csv(&dir.join("episodes.csv"), &COLUMNS, &rows)?;
    Ok(())
}

/// The largest `trial.json` that is read (1 MiB).
const MAX_TRIAL_FILE: u64 = 1 << 20;

/// Writes `trial.json`: the trial's arguments and every build that has run part of it
/// ([`Build`]), this one added when it is new, so that a trial resumed by another binary
/// says so.
fn record_build(dir: &Path, args: &StudyArgs, k: usize) -> AppResult {
    let path = dir.join("trial.json");
    let mut builds = trial_builds(dir)?;
    let current = Build::current();
    if !builds.contains(&current) {
        builds.push(current);
    }
    let record = serde_json::json!({"args": args, "trial": k, "builds": builds});
    nnddp::fsio::write_atomic(path, serde_json::to_string_pretty(&record)?.as_bytes())?;
    Ok(())
}

/// The builds a trial's `trial.json` records (none for a trial without the file, or from
/// before builds were recorded).
pub(crate) fn trial_builds(dir: &Path) -> AppResult<Vec<Build>> {
    let path = dir.join("trial.json");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let text = nnddp::fsio::read_bounded(&path, MAX_TRIAL_FILE)?;
    let record: serde_json::Value = serde_json::from_str(&text)?;
    Ok(match record.get("builds") {
        Some(b) => serde_json::from_value(b.clone())?,
        None => Vec::new(),
    })
}
