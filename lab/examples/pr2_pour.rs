//! On-line learning of the robot pouring task of Section V on the simulated PR2 (or a real
//! one over TCP): sum of rewards, poured and spilled amounts per episode, mean ± std over
//! runs with a 5-episode moving average (the paper's Fig. 10).
//!
//! `cargo run --release --example pr2_pour -- --episodes 38,39,69 --out out/pr2_pour`
//! `cargo run --release --example pr2_pour -- --remote 192.168.1.5:7070` drives a robot bridge
//! (protocol: docs/pr2-protocol.md).

#[path = "pr2/curves.rs"]
mod curves;
#[path = "pr2/fig11.rs"]
mod fig11;

use std::time::Duration;

use clap::Parser;
use nnddp::fsio::write_csv;
use nnddp::plot::prepare_output as prepare;

use nnddp::ddp::{DdpConfig, DdpPlanner};
use nnddp::nn::NnConfig;
use nnddp::pr2::{Pr2, Pr2Task, RemotePr2, SafetyBounds, SimPr2, SimPr2Config, TARGET_RETURN};
use nnddp::rl::{
    EpisodeRecord, Exploration, LearnerConfig, ModelKind, OnlineLearner, Trial, TrialConfig,
    TrialEvent,
};
use nnddp::task::DecomposedTask;

/// The result type of `main`: an error prints its message and causes, not its debug form.
type AppResult<T = ()> = anyhow::Result<T>;

#[derive(Parser)]
#[command(about = "On-line learning of the PR2 pouring task (Section V)")]
struct Args {
    /// Output folder.
    #[arg(long, default_value = "out/pr2_pour")]
    out: std::path::PathBuf,
    /// Episodes of each run, comma-separated (the paper's three runs: 38, 39 and 69; the
    /// runs go in parallel on the simulated robot).
    #[arg(long, value_delimiter = ',', default_value = "38,39,69")]
    episodes: Vec<usize>,
    /// Base seed; run K uses seed + K.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Particles in the simulated cup.
    #[arg(long, default_value_t = 100)]
    particles: usize,
    /// Cap on network training updates per re-fit (default: the preset's).
    #[arg(long)]
    updates: Option<usize>,
    /// Drive a robot bridge at HOST:PORT instead of the simulation (one run).
    #[arg(long)]
    remote: Option<String>,
    /// The bridge's shared secret (default: the NNDDP_ROBOT_TOKEN environment variable).
    #[arg(long, env = "NNDDP_ROBOT_TOKEN", hide_env_values = true)]
    token: Option<String>,
}

/// One run on `robot` (described by `robot_setup` for the episode log) in `dir`, resumed
/// from its log when there is one.
fn run<R: Pr2>(
    robot: R,
    robot_setup: serde_json::Value,
    args: &Args,
    k: usize,
    dir: &std::path::Path,
) -> AppResult<(Vec<EpisodeRecord>, Pr2Task<R>)> {
    let safety = SafetyBounds::default();
    let mut task = Pr2Task::new(robot, safety, 100.0)?;
    let mut params = NnConfig::default();
    if let Some(cap) = args.updates {
        params.train.max_updates = cap;
    }
    // The exploration's regret is measured from the return of pouring the target exactly
    // (the default's best return, 0, is the pouring task's; this task's returns reach
    // about +1.5, where a best return of 0 would make the bonus a pure penalty).
    let config = LearnerConfig {
        seed: args.seed + k as u64,
        exploration: Some(Exploration {
            best_return: TARGET_RETURN,
            ..Exploration::default()
        }),
        ..LearnerConfig::default()
    };
    let kind = ModelKind::Nn(Box::new(params));
    let mut learner = OnlineLearner::new(&task, &kind, config)?;
    let planner_config = DdpConfig::paper();
    let planner = DdpPlanner::new(planner_config)?;
    let setup = serde_json::json!({
        "nnddp": env!("CARGO_PKG_VERSION"),
        "robot": robot_setup,
        "safety": safety,
        "model": kind,
        "planner": { "ddp": planner_config },
        "learner": config,
    });
    let trial = Trial::open(dir, &setup)?;
    let episodes = args.episodes[k.min(args.episodes.len() - 1)];
    trial.run(
        &mut learner,
        &mut task,
        &planner,
        TrialConfig::new(episodes),
        &mut |event| match event {
            TrialEvent::Repaired(repair) => eprintln!(
                "warning: run {k}: the log's last line was unterminated ({repair:?}); that episode runs again"
            ),
            TrialEvent::CheckpointIgnored(e) => {
                eprintln!("warning: run {k}: checkpoint not used ({e}); replaying the log")
            }
            _ => {}
        },
    )?;
    let rows: Vec<Vec<f64>> = learner
        .history()
        .iter()
        .map(|r| {
            vec![
                r.episode as f64,
                r.total_reward,
                r.outcome("poured").unwrap_or(f64::NAN),
                r.outcome("spilled").unwrap_or(f64::NAN),
            ]
        })
        .collect();
    write_csv(
        &dir.join("episodes.csv"),
        &["episode", "return", "poured", "spilled"],
        &rows,
    )?;
    let reward = task
        .reward(3)
        .ok_or_else(|| anyhow::anyhow!("the robot task has a reward at x3"))?;
    let fig11 = fig11::draw(
        &learner.models()[2],
        reward,
        learner.history(),
        &dir.join("fig11.png"),
    )?;
    nnddp::fsio::write_atomic(dir.join("fig11.json"), fig11.to_string().as_bytes())?;
    Ok((learner.history().to_vec(), task))
}

fn main() -> AppResult {
    let args = Args::parse();
    if args.episodes.is_empty() || args.episodes.contains(&0) {
        anyhow::bail!("--episodes needs one or more positive counts");
    }
    let out = prepare(&args.out)?;
    let (runs, robot_hours) = match &args.remote {
        Some(addr) => (vec![run_remote(addr, &args, &out)?], 0.0),
        None => run_simulated(&args, &out)?,
    };
    curves::draw(&out.join("learning_curves.png"), &runs)?;
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let last = |f: &dyn Fn(&EpisodeRecord) -> f64| -> f64 {
        mean(
            runs.iter()
                .flat_map(|r| r[r.len().saturating_sub(10)..].iter().map(f))
                .collect(),
        )
    };
    let first = |f: &dyn Fn(&EpisodeRecord) -> f64| -> f64 {
        mean(
            runs.iter()
                .flat_map(|r| r[..r.len().min(10)].iter().map(f))
                .collect(),
        )
    };
    let summary = serde_json::json!({
        "example": "pr2_pour",
        "runs": runs.len(),
        "episodes": runs.iter().map(|r| r.len()).collect::<Vec<_>>(),
        "first10_return": first(&|r| r.total_reward),
        "last10_return": last(&|r| r.total_reward),
        "last10_poured": last(&|r| r.outcome("poured").unwrap_or(0.0)),
        "last10_spilled": last(&|r| r.outcome("spilled").unwrap_or(0.0)),
        "robot_hours": robot_hours,
        "out": out.display().to_string(),
    });
    nnddp::fsio::write_atomic(out.join("summary.json"), summary.to_string().as_bytes())?;
    println!("{summary}");
    Ok(())
}

/// One run on a robot behind the bridge at `addr` (docs/pr2-protocol.md).
fn run_remote(addr: &str, args: &Args, out: &std::path::Path) -> AppResult<Vec<EpisodeRecord>> {
    let token = args.token.as_deref().ok_or_else(|| {
        anyhow::anyhow!("--remote needs the bridge's token (--token or NNDDP_ROBOT_TOKEN)")
    })?;
    let robot = RemotePr2::connect(
        addr,
        SafetyBounds::default(),
        token,
        Duration::from_secs(10),
        Duration::from_secs(120),
    )?;
    let setup = serde_json::json!({ "remote": addr });
    Ok(run(robot, setup, args, 0, &out.join("run_0"))?.0)
}

/// One run per `--episodes` count on simulated robots, in parallel, and the robot hours
/// they took.
fn run_simulated(args: &Args, out: &std::path::Path) -> AppResult<(Vec<Vec<EpisodeRecord>>, f64)> {
    let one = |k: usize| -> Result<(Vec<EpisodeRecord>, f64), String> {
        let mut config = SimPr2Config::default();
        config.scene.material.particles = args.particles;
        let setup = serde_json::json!({ "sim": config });
        let robot = SimPr2::new(config).map_err(|e| e.to_string())?;
        let dir = out.join(format!("run_{k}"));
        let (records, task) =
            run(robot, setup, args, k, &dir).map_err(|e| format!("run {k}: {e}"))?;
        Ok((records, task.robot().robot_seconds()))
    };
    let results: Vec<Result<(Vec<EpisodeRecord>, f64), String>> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..args.episodes.len())
            .map(|k| s.spawn(move || one(k)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err("a run panicked".to_string()))
            })
            .collect()
    });
    let (mut all, mut robot_hours) = (Vec::new(), 0.0);
    for r in results {
        let (records, seconds) = r.map_err(anyhow::Error::msg)?;
        robot_hours += seconds / 3600.0;
        all.push(records);
    }
    Ok((all, robot_hours))
}
