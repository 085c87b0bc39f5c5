//! Sweeps of the pouring scene over fixed actions and seeds (docs/pouring.md): what a pour
//! at each grasp height and lip position gives, episode by episode, for tables and tests.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::pour::{EpisodeSummary, FlowStop, PourConfig, PourTask};
use crate::task::DecomposedTask;

/// Fixed actions of one episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PourActions {
    /// `a0`: grasp height ratio.
    pub grasp: f64,
    /// `a1`: lip position relative to the receiver's centre.
    pub lip: [f64; 2],
}

/// One swept episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepEpisode {
    /// The actions.
    pub actions: PourActions,
    /// The episode's seed.
    pub seed: u64,
    /// Its summary.
    pub summary: EpisodeSummary,
    /// The sum of the task's rewards.
    pub total_reward: f64,
    /// Wall-clock seconds of the episode.
    pub wall_seconds: f64,
}

/// Runs every action with seeds `0..seeds` on `threads` scoped threads (one scene each);
/// the results are in the order of `actions`, then seed, and do not depend on `threads`.
///
/// # Errors
/// An invalid configuration, `threads == 0`, or an action outside the task's bounds.
pub fn sweep(
    config: &PourConfig,
    actions: &[PourActions],
    seeds: u64,
    threads: usize,
) -> Result<Vec<SweepEpisode>> {
    if threads == 0 {
        return Err(Error::invalid("threads", "must be at least 1"));
    }
    let jobs: Vec<(PourActions, u64)> = actions
        .iter()
        .flat_map(|a| (0..seeds).map(move |s| (*a, s)))
        .collect();
    let chunk = jobs.len().div_ceil(threads).max(1);
    let results: Vec<Result<Vec<SweepEpisode>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .chunks(chunk)
            .map(|part| scope.spawn(move || run_jobs(config, part)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a sweep thread panicked"))
            .collect()
    });
    let mut all = Vec::with_capacity(jobs.len());
    for part in results {
        all.extend(part?);
    }
    Ok(all)
}

fn run_jobs(config: &PourConfig, jobs: &[(PourActions, u64)]) -> Result<Vec<SweepEpisode>> {
    let mut task = PourTask::new(config.clone())?;
    jobs.iter()
        .map(|&(actions, seed)| run_episode(&mut task, actions, seed))
        .collect()
}

/// One episode of `task` with fixed actions.
///
/// # Errors
/// Actions outside the task's bounds.
pub fn run_episode(task: &mut PourTask, actions: PourActions, seed: u64) -> Result<SweepEpisode> {
    let start = std::time::Instant::now();
    task.reset(seed)?;
    let mut total_reward = 0.0;
    let plan = [
        DVector::from_element(1, actions.grasp),
        DVector::from_row_slice(&actions.lip),
        DVector::zeros(0),
        DVector::zeros(0),
    ];
    for (stage, action) in plan.iter().enumerate() {
        let state = task.execute(action)?;
        if let Some(r) = task.reward(stage + 1) {
            total_reward += r.value(&state)?;
        }
    }
    Ok(SweepEpisode {
        actions,
        seed,
        summary: task.summary().cloned().unwrap_or_default(),
        total_reward,
        wall_seconds: start.elapsed().as_secs_f64(),
    })
}

/// The statistics of one action over its seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepCell {
    /// The actions.
    pub actions: PourActions,
    /// Episodes.
    pub episodes: usize,
    /// Particles in the receiver: mean, min, max.
    pub poured: [f64; 3],
    /// Particles spilled: mean, min, max.
    pub spilled: [f64; 3],
    /// The most particles in flight at once: mean, min, max.
    pub most_in_flight: [f64; 3],
    /// The mean sum of rewards.
    pub mean_reward: f64,
    /// Shares of the flow stops: target reached, spill limit, timeout.
    pub stops: [f64; 3],
    /// Mean wall-clock seconds per episode.
    pub wall_seconds: f64,
}

/// Groups swept episodes by action (in the order they first appear).
pub fn summarise(episodes: &[SweepEpisode]) -> Vec<SweepCell> {
    let mut cells: Vec<(PourActions, Vec<&SweepEpisode>)> = Vec::new();
    for e in episodes {
        match cells.iter_mut().find(|(a, _)| *a == e.actions) {
            Some((_, list)) => list.push(e),
            None => cells.push((e.actions, vec![e])),
        }
    }
    cells
        .into_iter()
        .map(|(actions, list)| cell(actions, &list))
        .collect()
}

fn cell(actions: PourActions, list: &[&SweepEpisode]) -> SweepCell {
    let n = list.len() as f64;
    let stats = |f: &dyn Fn(&SweepEpisode) -> f64| {
        let v: Vec<f64> = list.iter().map(|e| f(e)).collect();
        let mean = v.iter().sum::<f64>() / n;
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(*x), b.max(*x))
            });
        [mean, lo, hi]
    };
    let share = |stop: FlowStop| {
        list.iter()
            .filter(|e| e.summary.flow_stop == Some(stop))
            .count() as f64
            / n
    };
    SweepCell {
        actions,
        episodes: list.len(),
        poured: stats(&|e| e.summary.poured as f64),
        spilled: stats(&|e| e.summary.spilled as f64),
        most_in_flight: stats(&|e| e.summary.max_flowing as f64),
        mean_reward: stats(&|e| e.total_reward)[0],
        stops: [
            share(FlowStop::TargetReached),
            share(FlowStop::SpillLimit),
            share(FlowStop::Timeout),
        ],
        wall_seconds: stats(&|e| e.wall_seconds)[0],
    }
}
