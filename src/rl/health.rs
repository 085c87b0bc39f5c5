//! Model health over an on-line run: how well each process's model predicted the next
//! observation (one-step error, the share inside the predicted ±2σ) and how its fits ended.
//!
//! For a calibrated Gaussian prediction about 95 % of the observations fall inside ±2σ;
//! much less means overconfident error bars (the planner then trusts wrong predictions),
//! much more means uninformative ones.

use serde::{Deserialize, Serialize};

use crate::model::FitStopReason;
use crate::rl::log::EpisodeRecord;

/// One process's model over a range of episodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessHealth {
    /// The process.
    pub process: usize,
    /// One-step checks: (episode, process) pairs in which the model predicted (for one
    /// process, the episodes).
    pub checked: usize,
    /// Root-mean-square one-step error per output dimension.
    pub rms: Vec<f64>,
    /// Share of (episode, dimension) pairs inside the predicted ±2σ.
    pub coverage_2sigma: f64,
    /// Median `|error| / σ` over (episode, dimension) pairs.
    pub median_z: f64,
    /// The share inside the model's own ±2σ, before calibration ([`StepCheck::model_z`](crate::rl::StepCheck::model_z);
    /// equal to `coverage_2sigma` without calibration).
    pub model_coverage_2sigma: f64,
    /// Mean factor on the model's error std-dev over the checked predictions
    /// ([`crate::rl::Calibration`]; 1 without calibration).
    pub noise_scale: f64,
    /// Mean wall-clock seconds per fit.
    pub fit_seconds: f64,
    /// Mean parameter updates per fit.
    pub fit_updates: f64,
    /// Share of fits that ended converged (or in closed form).
    pub fits_converged: f64,
    /// Share of fits that hit the update limit.
    pub fits_at_limit: f64,
    /// Whether `coverage_2sigma` lies outside [`COVERAGE_BAND`] over at least
    /// [`MIN_FLAGGED_SCORES`] scores: error bars that cover too little (overconfident) or
    /// too much (uninformative). Files written before it read as `false`.
    #[serde(default)]
    pub miscalibrated: bool,
    /// The epistemic variance over the predicted variance (summed over dimensions, at
    /// most 1, averaged over the checked predictions), for models that report it (an
    /// ensemble, LWR); `None` otherwise.
    #[serde(default)]
    pub epistemic_share: Option<f64>,
}

/// The share of one-step observations inside ±2σ that counts as calibrated (nominal
/// 0.954).
pub const COVERAGE_BAND: (f64, f64) = (0.85, 0.99);

/// The fewest scores (checks × dimensions) on which [`ProcessHealth::miscalibrated`] is
/// judged.
pub const MIN_FLAGGED_SCORES: usize = 20;

/// The health of every process's model over `records` (e.g. the last 20 episodes).
pub fn model_health(records: &[EpisodeRecord]) -> Vec<ProcessHealth> {
    let processes = records.iter().map(|r| r.actions.len()).max().unwrap_or(0);
    (0..processes)
        .map(|n| shared_model_health(records, n, &[n]))
        .collect()
}

/// The health of model `model` (index into each record's fits) that learns `processes`
/// (e.g. every step of a time-stepped task): the checks of all those processes pooled,
/// `process` set to `model`. Processes of different state dimensions may be pooled: the
/// RMS error of dimension `d` is over the checks that have one.
pub fn shared_model_health(
    records: &[EpisodeRecord],
    model: usize,
    processes: &[usize],
) -> ProcessHealth {
    let checks: Vec<_> = records
        .iter()
        .flat_map(|r| processes.iter().filter_map(|&n| r.step_check(n)))
        .collect();
    // Processes of different state dimensions pool, per dimension, the checks that have it.
    let dims = checks.iter().map(|c| c.error.len()).max().unwrap_or(0);
    let rms = (0..dims)
        .map(|d| {
            let errors: Vec<f64> = checks
                .iter()
                .filter_map(|c| c.error.get(d).copied())
                .collect();
            (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
        })
        .collect();
    let mut z: Vec<f64> = checks.iter().flat_map(|c| c.z.iter().copied()).collect();
    z.sort_by(f64::total_cmp);
    let inside = z.iter().filter(|&&v| v <= 2.0).count();
    let model_inside = checks
        .iter()
        .flat_map(|c| c.model_z.iter())
        .filter(|&&v| v <= 2.0)
        .count();
    let scales: Vec<f64> = records
        .iter()
        .flat_map(|r| {
            processes
                .iter()
                .filter_map(|&n| r.predictions.get(n)?.as_ref().map(|p| p.noise_scale))
        })
        .collect();
    let fits: Vec<_> = records.iter().filter_map(|r| r.fits.get(model)).collect();
    let share = |f: &dyn Fn(FitStopReason) -> bool| {
        fits.iter().filter(|r| f(r.stop)).count() as f64 / fits.len().max(1) as f64
    };
    let mean = |f: &dyn Fn(&crate::model::FitReport) -> f64| {
        fits.iter().map(|r| f(r)).sum::<f64>() / fits.len().max(1) as f64
    };
    let coverage = inside as f64 / z.len().max(1) as f64;
    let shares: Vec<f64> = records
        .iter()
        .flat_map(|r| {
            processes
                .iter()
                .filter_map(|&n| r.predictions.get(n)?.as_ref())
        })
        .filter_map(|p| {
            let epistemic: f64 = p.epistemic_variance.as_ref()?.iter().sum();
            let total: f64 = p.variance.iter().sum();
            (total > 0.0).then(|| (epistemic / total).min(1.0))
        })
        .collect();
    ProcessHealth {
        miscalibrated: z.len() >= MIN_FLAGGED_SCORES
            && !(COVERAGE_BAND.0..=COVERAGE_BAND.1).contains(&coverage),
        process: model,
        checked: checks.len(),
        rms,
        coverage_2sigma: coverage,
        median_z: z.get(z.len() / 2).copied().unwrap_or(f64::NAN),
        model_coverage_2sigma: model_inside as f64 / z.len().max(1) as f64,
        noise_scale: scales.iter().sum::<f64>() / scales.len().max(1) as f64,
        fit_seconds: mean(&|r| r.seconds),
        fit_updates: mean(&|r| r.updates as f64),
        fits_converged: share(&|s| {
            matches!(s, FitStopReason::Converged | FitStopReason::ClosedForm)
        }),
        fits_at_limit: share(&|s| s == FitStopReason::UpdateLimit),
        epistemic_share: (!shares.is_empty())
            .then(|| shares.iter().sum::<f64>() / shares.len() as f64),
    }
}
