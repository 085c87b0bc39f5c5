//! Merging a study's trials into its curves, `curves.csv`, `study.json` and the picture.

use std::path::Path;

use crate::archive::{ArchiveMeta, ArmArchive};
use crate::study::tail_mean;
use nnddp::fsio::write_csv;
use nnddp::plot::draw_grid;
use nnddp::pour::SPILLED_PARTICLES;
use nnddp::rl::{EpisodeRecord, model_health};

use super::trials::trial_builds;
use super::{
    ArchiveTarget, LAST, ModelChoice, PlannerChoice, Study, StudyArgs, curves, health,
    spill_penalty,
};
use crate::AppResult;
use crate::provenance::Build;

/// Per-trial series of one quantity.
pub(crate) struct Trials {
    pub returns: Vec<Vec<f64>>,
    /// Spilled particles per episode.
    pub spill: Vec<Vec<f64>>,
    /// The spill term of the reward per episode.
    pub penalty: Vec<Vec<f64>>,
    pub records: Vec<Vec<EpisodeRecord>>,
    /// The trials' numbers `K` (folders `trial_K`, seed `--seed + K`).
    pub numbers: Vec<usize>,
}

pub(crate) fn load_trials(dir: &Path) -> AppResult<Trials> {
    let (numbers, records): (Vec<usize>, Vec<Vec<EpisodeRecord>>) =
        nnddp::rl::load_trials(dir)?.into_iter().unzip();
    if records.is_empty() {
        anyhow::bail!("no trials with episodes in {}", dir.display());
    }
    let series = |f: &dyn Fn(&EpisodeRecord) -> f64| -> Vec<Vec<f64>> {
        records.iter().map(|r| r.iter().map(f).collect()).collect()
    };
    Ok(Trials {
        returns: series(&|r| r.total_reward),
        penalty: series(&spill_penalty),
        spill: series(&|r| r.outcome(SPILLED_PARTICLES).unwrap_or(f64::NAN)),
        records,
        numbers,
    })
}

/// The outcomes archived per episode: the spill the studies test (first), then what the
/// pouring figures also show.
pub(crate) const ARCHIVED_OUTCOMES: [&str; 4] = [
    nnddp::pour::SPILLED_PARTICLES,
    "poured",
    "spill_penalty",
    "receiver_movement",
];

/// The archive of the trials in `dir` (`crate::archive`), loaded from their logs.
pub(crate) fn archive_of(dir: &Path, label: &str) -> AppResult<ArmArchive> {
    archive(label, 0, &nnddp::rl::load_trials(dir)?)
}

/// The archive of logged trials `(K, records)` that ran on seeds `seed + K`.
fn archive(
    label: &str,
    seed: u64,
    trials: &[(usize, impl AsRef<[EpisodeRecord]>)],
) -> AppResult<ArmArchive> {
    let meta = ArchiveMeta {
        label: label.to_string(),
        seed,
        command: std::env::args().collect::<Vec<_>>().join(" "),
        commit: String::new(),
        builds: Vec::new(),
    };
    Ok(ArmArchive::from_trials(meta, &ARCHIVED_OUTCOMES, trials)?)
}

/// The distinct builds that ran the trials in `dir`, in the order first seen.
fn builds_of(dir: &Path, numbers: &[usize]) -> AppResult<Vec<Build>> {
    let mut builds = Vec::new();
    for k in numbers {
        for b in trial_builds(&dir.join(format!("trial_{k}")))? {
            if !builds.contains(&b) {
                builds.push(b);
            }
        }
    }
    Ok(builds)
}

/// Where an archive's trial setups are written: `dnn.csv` → `dnn.setups.json`.
pub fn setups_path(archive: &Path) -> std::path::PathBuf {
    archive.with_extension("setups.json")
}

/// The largest trial setup file that is read (1 MiB).
const MAX_SETUP_BYTES: u64 = 1 << 20;

/// The setup file of every trial in `dir` (what shaped its episodes: the task, the model,
/// the planner, the learner), keyed by trial number.
fn read_setups(
    dir: &Path,
    numbers: &[usize],
) -> AppResult<serde_json::Map<String, serde_json::Value>> {
    let mut setups = serde_json::Map::new();
    for k in numbers {
        let file = dir.join(format!("trial_{k}")).join("episodes.setup.json");
        let text = nnddp::fsio::read_bounded(&file, MAX_SETUP_BYTES)?;
        setups.insert(k.to_string(), serde_json::from_str(&text)?);
    }
    Ok(setups)
}

/// Checks that each trial `K` ran on seed `base + K`, as its setup says.
fn check_seeds(
    dir: &Path,
    setups: &serde_json::Map<String, serde_json::Value>,
    base: u64,
) -> AppResult {
    for (k, ran) in setups {
        let k: u64 = k.parse()?;
        if ran["learner"]["seed"].as_u64() != Some(base + k) {
            anyhow::bail!(
                "{}: trial {k} ran on seed {}, not --seed {base} + {k}",
                dir.display(),
                ran["learner"]["seed"]
            );
        }
    }
    Ok(())
}

fn last_means(series: &[Vec<f64>]) -> Vec<f64> {
    series.iter().map(|s| tail_mean(s, LAST)).collect()
}

/// Mean and std over the values (NaN for none or non-finite ones).
pub(crate) fn stats(v: &[f64]) -> (f64, f64) {
    crate::stats::mean_std(v).unwrap_or((f64::NAN, f64::NAN))
}

/// Merges the trials in `out` into curves, a plot and the study's key figures; `program`
/// names the program in the figures' `"example"` field.
pub fn merge(
    out: &Path,
    args: &StudyArgs,
    target: Option<&ArchiveTarget>,
    program: &str,
) -> AppResult<Study> {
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
    let setups = read_setups(out, &t.numbers)?;
    check_seeds(out, &setups, args.seed)?;
    let logged: Vec<(usize, &[EpisodeRecord])> = t
        .numbers
        .iter()
        .zip(&t.records)
        .map(|(k, r)| (*k, r.as_slice()))
        .collect();
    let mut archive = archive(&label, args.seed, &logged)?;
    archive.meta.builds = builds_of(out, &t.numbers)?;
    archive.meta.commit = archive
        .meta
        .builds
        .iter()
        .map(|b| b.label())
        .collect::<Vec<_>>()
        .join(",");
    archive.write(out.join("archive.csv"))?;
    if let Some(target) = target {
        archive.meta.label = target.label.clone().unwrap_or(label.clone());
        archive.write(&target.path)?;
        let text = serde_json::to_string_pretty(&setups)?;
        nnddp::fsio::write_atomic(setups_path(&target.path), text.as_bytes())?;
    }
    let mut panels = curves::curve_panels(&[(label.clone(), &archive)])?;
    panels.extend(health::health_panels(&t));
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
    // A trial "at the optimum" ends within 0.05 of the best return, 0 (the pre-stated
    // design of the lab's RESULTS.md).
    let stuck: Vec<usize> = last_means(&t.returns)
        .iter()
        .zip(&t.numbers)
        .filter(|(r, _)| **r <= -0.05)
        .map(|(_, k)| *k)
        .collect();
    let summary = serde_json::json!({
        "example": program,
        "method": label,
        "trials_at_optimum": t.records.len() - stuck.len(),
        "stuck_trials": stuck,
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
