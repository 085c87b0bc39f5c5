//! The study machinery of `pour_online`: trials (in parallel, resumable), merging trials
//! into learning curves, and comparing studies.

mod curves;

pub use curves::compare;

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use nnddp::ddp::{CemConfig, CemPlanner, DdpConfig, DdpPlanner, Planner};
use nnddp::nn::{MeanGradient, NnParams, Propagation};
use nnddp::pour::{PourConfig, PourTask, StateLayout};
use nnddp::rl::study::{moving_average, spilled_particles, tail_mean};
use nnddp::rl::{
    EpisodeLog, EpisodeRecord, LearnerConfig, ModelKind, OnlineLearner, Trial, TrialEvent,
    TrialOptions, check_episode_sequence, model_health,
};
use serde::{Deserialize, Serialize};

use crate::common::{
    AppResult, BLUE_, GREEN_, ORANGE_, Panel, RED_, Series, draw_grid, mean_std, write_csv,
};

/// What a study runs.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StudyArgs {
    pub model: ModelChoice,
    pub planner: PlannerChoice,
    pub episodes: usize,
    pub seed: u64,
    pub redundant: bool,
    pub correlated: bool,
    pub particles: usize,
    pub updates: Option<usize>,
    pub quiet: bool,
    /// Checkpoint the models every this many episodes (0: never).
    #[serde(default)]
    pub checkpoint_every: usize,
}

/// A merged study's key figures.
pub struct Study {
    pub summary: serde_json::Value,
}

/// The moving-average window of the paper's Figs. 7 and 8.
const WINDOW: usize = 15;
/// Episodes whose mean is compared between methods.
const LAST: usize = 20;

fn pour_config(args: &StudyArgs) -> PourConfig {
    let mut c = PourConfig::default();
    c.material.particles = args.particles;
    if args.redundant {
        c.states = StateLayout::Redundant;
    }
    c
}

/// The process models of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelChoice {
    /// The networks' on-line settings (`NnParams::default`).
    Dnn,
    /// The authors' network training (`NnParams::paper_training`).
    DnnPaper,
    /// Locally weighted regression.
    Lwr,
}

/// The planner of a study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlannerChoice {
    /// The paper's multi-criteria gradient ascent.
    Ddp,
    /// The cross-entropy method.
    Cem,
}

fn model_kind(args: &StudyArgs) -> AppResult<ModelKind> {
    Ok(match args.model {
        ModelChoice::Dnn | ModelChoice::DnnPaper => {
            let mut p = if args.model == ModelChoice::Dnn {
                NnParams::default()
            } else {
                NnParams::paper_training()
            };
            if let Some(cap) = args.updates {
                p.train.max_updates = cap;
            }
            if args.correlated {
                p.propagation = Propagation::Correlated;
                p.gradient = MeanGradient::Paper;
            }
            ModelKind::Nn(Box::new(p))
        }
        ModelChoice::Lwr if args.correlated => {
            return Err("--correlated applies to the network models only".into());
        }
        ModelChoice::Lwr => ModelKind::lwr(),
    })
}

/// The planner and its settings (for the episode log's setup).
fn planner(args: &StudyArgs) -> AppResult<(Box<dyn Planner + Send + Sync>, serde_json::Value)> {
    Ok(match args.planner {
        PlannerChoice::Ddp => {
            let c = DdpConfig::paper();
            (
                Box::new(DdpPlanner::new(c)?),
                serde_json::json!({ "ddp": c }),
            )
        }
        PlannerChoice::Cem => {
            let c = CemConfig::default();
            (
                Box::new(CemPlanner::new(c)?),
                serde_json::json!({ "cem": c }),
            )
        }
    })
}

/// Runs the given trials on `jobs` worker threads.
pub fn run_trials(out: &Path, args: &StudyArgs, trials: &[usize], jobs: usize) -> AppResult {
    model_kind(args)?;
    planner(args)?;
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
        Err(errors.join("; ").into())
    }
}

/// One trial: resumes from its log when there is one.
fn run_trial(dir: &Path, args: &StudyArgs, k: usize, bar: &ProgressBar) -> AppResult {
    let mut task = PourTask::new(pour_config(args))?;
    let (planner, planner_setup) = planner(args)?;
    let config = LearnerConfig {
        seed: args.seed + k as u64,
        ..LearnerConfig::default()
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
    let options = TrialOptions {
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
    nnddp::fsio::write_atomic(
        dir.join("trial.json"),
        serde_json::to_string_pretty(&serde_json::json!({"args": args, "trial": k}))?.as_bytes(),
    )?;
    Ok(())
}

const COLUMNS: [&str; 10] = [
    "episode",
    "random",
    "return",
    "spill_penalty",
    "poured",
    "spilled",
    "receiver_movement",
    "task_s",
    "train_s",
    "plan_s",
];

/// The spill term of the outcome reward, as the task reported it.
fn spill_penalty(r: &EpisodeRecord) -> f64 {
    r.outcome("spill_penalty").unwrap_or(f64::NAN)
}

fn episode_row(r: &EpisodeRecord) -> Vec<f64> {
    vec![
        r.episode as f64,
        if r.random { 1.0 } else { 0.0 },
        r.total_reward,
        spill_penalty(r),
        r.outcome("poured").unwrap_or(f64::NAN),
        r.outcome("spilled").unwrap_or(f64::NAN),
        r.outcome("receiver_movement").unwrap_or(f64::NAN),
        r.timings.task,
        r.timings.train,
        r.timings.plan,
    ]
}

/// Per-trial series of one quantity.
struct Trials {
    returns: Vec<Vec<f64>>,
    /// Spilled particles per episode.
    spill: Vec<Vec<f64>>,
    /// The spill term of the reward per episode.
    penalty: Vec<Vec<f64>>,
    records: Vec<Vec<EpisodeRecord>>,
}

fn load_trials(dir: &Path) -> AppResult<Trials> {
    let mut paths: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with("trial_"))
        })
        .collect();
    paths.sort();
    let mut t = Trials {
        returns: Vec::new(),
        spill: Vec::new(),
        penalty: Vec::new(),
        records: Vec::new(),
    };
    for p in paths {
        let records = EpisodeLog::new(p.join("episodes.jsonl")).load()?;
        check_episode_sequence(&records).map_err(|e| format!("{}: {e}", p.display()))?;
        if records.is_empty() {
            continue;
        }
        t.returns
            .push(records.iter().map(|r| r.total_reward).collect());
        t.penalty.push(records.iter().map(spill_penalty).collect());
        t.spill.push(
            records
                .iter()
                .map(|r| spilled_particles(r).unwrap_or(f64::NAN))
                .collect(),
        );
        t.records.push(records);
    }
    if t.records.is_empty() {
        return Err(format!("no trials with episodes in {}", dir.display()).into());
    }
    Ok(t)
}

fn last_means(series: &[Vec<f64>]) -> Vec<f64> {
    series.iter().map(|s| tail_mean(s, LAST)).collect()
}

/// Mean and std over the values (NaN for none or non-finite ones).
fn stats(v: &[f64]) -> (f64, f64) {
    nnddp::rl::stats::mean_std(v).unwrap_or((f64::NAN, f64::NAN))
}

/// Merges the trials in `out` into curves, a plot and the study's key figures.
pub fn merge(out: &Path, args: &StudyArgs) -> AppResult<Study> {
    let t = load_trials(out)?;
    let label = format!(
        "{}-Sum/{}",
        match args.model {
            ModelChoice::Lwr => "LWR",
            _ => "DNN",
        },
        match args.planner {
            PlannerChoice::Ddp => "Grad",
            PlannerChoice::Cem => "CEM",
        }
    );
    let mut panels = curves::curve_panels(&[(label.clone(), &t)])?;
    panels.extend(health_panels(&t));
    draw_grid(&out.join("learning_curves.png"), 900, 380, 1, &panels)?;
    let smooth_returns = curves::curve(&t.returns)?;
    let smooth_spill = curves::curve(&t.spill)?;
    let rows: Vec<Vec<f64>> = smooth_returns
        .iter()
        .zip(&smooth_spill)
        .enumerate()
        .map(|(i, (r, s))| vec![i as f64, r.mean, r.lower, r.upper, s.mean, s.lower, s.upper])
        .collect();
    write_csv(
        &out.join("curves.csv"),
        &[
            "episode",
            "return_mean",
            "return_ci_lower",
            "return_ci_upper",
            "spilled_mean",
            "spilled_ci_lower",
            "spilled_ci_upper",
        ],
        &rows,
    )?;
    let random: Vec<f64> = t
        .records
        .iter()
        .flatten()
        .filter(|r| r.random)
        .map(|r| r.total_reward)
        .collect();
    let (ret_m, ret_s) = stats(&last_means(&t.returns));
    let (sp_m, sp_s) = stats(&last_means(&t.penalty));
    let (spilled_m, _) = stats(&last_means(&t.spill));
    let all: Vec<&EpisodeRecord> = t.records.iter().flatten().collect();
    let mean_of =
        |f: fn(&EpisodeRecord) -> f64| all.iter().map(|r| f(r)).sum::<f64>() / all.len() as f64;
    let late: Vec<EpisodeRecord> = t
        .records
        .iter()
        .flat_map(|r| r[r.len().saturating_sub(LAST)..].iter().cloned())
        .collect();
    let health = model_health(&late);
    let spill_free = late
        .iter()
        .filter(|r| r.outcome("spilled").is_some_and(|s| s == 0.0))
        .count() as f64
        / late.len().max(1) as f64;
    let summary = serde_json::json!({
        "example": "pour_online",
        "method": label,
        "last20_spill_free_share": spill_free,
        "last20_model_health": health,
        "trials": t.records.len(),
        "episodes": t.records.iter().map(|r| r.len()).min(),
        "random_action_return": stats(&random).0,
        "last20_return_mean": ret_m,
        "last20_return_std": ret_s,
        "last20_spill_penalty_mean": sp_m,
        "last20_spill_penalty_std": sp_s,
        "last20_spilled_particles_mean": spilled_m,
        "final_smoothed_return": smooth_returns.last().map(|v| v.mean),
        "seconds_per_episode": {"task": mean_of(|r| r.timings.task), "train": mean_of(|r| r.timings.train), "plan": mean_of(|r| r.timings.plan)},
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(
        out.join("study.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(Study { summary })
}

/// Per process and episode, averaged over trials: the norm of the one-step error over the
/// norm of the observed values' std-devs (so dimensions that barely vary do not dominate)
/// and the share inside ±2σ, both smoothed over 10 episodes.
fn health_panels(t: &Trials) -> Vec<Panel> {
    let colors = [BLUE_, ORANGE_, GREEN_, RED_, BLUE_, ORANGE_];
    let processes = t.records[0][0].actions.len();
    let len = t.records.iter().map(|r| r.len()).min().unwrap_or(0);
    let mut err_series = Vec::new();
    let mut cov_series = Vec::new();
    let (mut err_max, smooth10) = (0.0f64, |v: &[f64]| moving_average(v, 10));
    for (n, color) in (0..processes).zip(colors) {
        let spread = observed_spread(t, n);
        let per_trial = |f: &dyn Fn(&nnddp::rl::StepCheck) -> f64| -> Vec<(f64, f64)> {
            let series: Vec<Vec<f64>> = t
                .records
                .iter()
                .map(|r| {
                    let raw: Vec<f64> = r[..len]
                        .iter()
                        .map(|e| e.step_check(n).map_or(f64::NAN, |c| f(&c)))
                        .collect();
                    smooth10(&fill_nan(&raw))
                })
                .collect();
            mean_std(&series)
        };
        let spread_norm = spread.iter().map(|s| s * s).sum::<f64>().sqrt().max(1e-12);
        let err = per_trial(&|c| c.error.iter().map(|e| e * e).sum::<f64>().sqrt() / spread_norm);
        let cov = per_trial(&|c| c.inside_2sigma());
        err_max = err.iter().map(|v| v.0).fold(err_max, f64::max);
        let points = |c: &[(f64, f64)]| -> Vec<(f64, f64)> {
            c.iter()
                .enumerate()
                .filter(|(_, v)| v.0.is_finite())
                .map(|(i, v)| (i as f64, v.0))
                .collect()
        };
        let label = format!("process {n}");
        err_series.push(Series::Line {
            points: points(&err),
            color,
            label: label.clone(),
        });
        cov_series.push(Series::Line {
            points: points(&cov),
            color,
            label,
        });
    }
    cov_series.push(Series::Dashed {
        points: vec![(0.0, 0.95), (len as f64, 0.95)],
        color: RED_,
        label: "0.95 (calibrated)".into(),
    });
    vec![
        Panel {
            title: "model one-step error ‖e‖ / ‖std of the observed values‖ (10-episode average)"
                .into(),
            x_label: "episode".into(),
            y_label: "relative RMS error".into(),
            x_range: (0.0, len as f64),
            y_range: (0.0, (err_max * 1.1).max(1e-3)),
            series: err_series,
        },
        Panel {
            title: "share of observations inside the predicted ±2σ (10-episode average)".into(),
            x_label: "episode".into(),
            y_label: "coverage".into(),
            x_range: (0.0, len as f64),
            y_range: (0.0, 1.05),
            series: cov_series,
        },
    ]
}

/// Std-dev of each dimension of `x_{n+1}` over all trials' episodes (floored).
fn observed_spread(t: &Trials, n: usize) -> Vec<f64> {
    let rows: Vec<&Vec<f64>> = t
        .records
        .iter()
        .flatten()
        .map(|r| &r.states[n + 1])
        .collect();
    let dims = rows.first().map_or(0, |r| r.len());
    (0..dims)
        .map(|d| {
            let v: Vec<f64> = rows.iter().map(|r| r[d]).collect();
            stats(&v).1
        })
        .collect()
}

/// Episodes without a check (models not ready) carry the next checked value backwards, so
/// the moving average starts where the checks start.
fn fill_nan(v: &[f64]) -> Vec<f64> {
    let first = v.iter().copied().find(|x| x.is_finite()).unwrap_or(0.0);
    let mut last = first;
    v.iter()
        .map(|&x| {
            if x.is_finite() {
                last = x;
            }
            last
        })
        .collect()
}
