//! The cross-entropy method over the same chain and criterion: a derivative-free baseline
//! (as used by PETS and similar model-based RL methods).
//!
//! Each iteration draws `population` action sequences from independent Gaussians per action
//! component (clipped to the bounds), evaluates the criterion by a forward pass, and refits
//! mean and standard deviation to the `elites` best, smoothed by `smoothing`:
//! `m ← α m + (1 − α) m_elite`, `s ← α s + (1 − α) s_elite`. It starts from the best
//! initial guess with `s = init_std · range`, stops after `iterations` or when every `s` is
//! below `min_std · range`, and returns the best sequence ever evaluated.

use nalgebra::DVector;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::check::{Interval, at_least, at_most, in_range, non_negative, positive};
use crate::ddp::chain::{Actions, Chain, Process};
use crate::ddp::criterion::Criterion;
use crate::ddp::plan::{
    PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, StopReason,
};
use crate::error::Result;

/// Settings of [`CemPlanner`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CemConfig {
    /// What is maximised.
    pub criterion: Criterion,
    /// Samples per iteration.
    pub population: usize,
    /// Samples the distribution is refitted to (`1 ≤ elites ≤ population`).
    pub elites: usize,
    /// Iterations at most (fewer once every standard deviation is below `min_std`).
    #[serde(alias = "iterations")]
    pub max_iterations: usize,
    /// Initial standard deviation in range units.
    pub init_std: f64,
    /// Stop when every standard deviation is below this (range units).
    pub min_std: f64,
    /// `α ∈ [0, 1)`: weight of the old distribution in the refit.
    pub smoothing: f64,
    /// Initial guesses, given plus random.
    pub initial_guesses: usize,
    /// `ρ ∈ [0, 1)`: the correlation of a candidate's noise from one stage to the next,
    /// `z_k = ρ z_{k−1} + √(1 − ρ²) w_k` with `w_k` standard normal (0: independent
    /// stages). Correlated noise samples sustained pushes, which a long horizon of small
    /// steps needs (Pinneri et al. 2020 use coloured noise for the same reason). Files
    /// written before it read as 0.
    #[serde(default)]
    pub correlation: f64,
}

impl Default for CemConfig {
    /// 8 iterations of 40 samples: about the forward passes of the default DDP plan.
    fn default() -> Self {
        CemConfig {
            criterion: Criterion::Sum,
            population: 40,
            elites: 6,
            max_iterations: 8,
            init_std: 0.3,
            min_std: 1e-3,
            smoothing: 0.1,
            initial_guesses: 10,
            correlation: 0.0,
        }
    }
}

impl CemConfig {
    /// Checks every setting.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the first bad setting.
    pub fn validate(&self) -> Result<()> {
        self.criterion.validate_at("criterion")?;
        at_least("population", self.population, 1)?;
        at_least("max_iterations", self.max_iterations, 1)?;
        at_least("initial_guesses", self.initial_guesses, 1)?;
        at_least("elites", self.elites, 1)?;
        at_most("elites", self.elites, self.population)?;
        positive("init_std", self.init_std)?;
        non_negative("min_std", self.min_std)?;
        in_range("smoothing", self.smoothing, Interval::closed_open(0.0, 1.0))?;
        in_range(
            "correlation",
            self.correlation,
            Interval::closed_open(0.0, 1.0),
        )
    }
}

/// The cross-entropy-method planner (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct CemPlanner {
    config: CemConfig,
}

impl Default for CemPlanner {
    /// The planner on [`CemConfig::default`].
    fn default() -> Self {
        CemPlanner {
            config: CemConfig::default(),
        }
    }
}

impl CemPlanner {
    /// A planner with a validated configuration.
    ///
    /// # Errors
    /// As [`CemConfig::validate`].
    pub fn new(config: CemConfig) -> Result<Self> {
        config.validate()?;
        Ok(CemPlanner { config })
    }

    /// The configuration.
    pub fn config(&self) -> &CemConfig {
        &self.config
    }
}

impl Planner for CemPlanner {
    fn name(&self) -> &'static str {
        "cem"
    }

    fn criterion(&self) -> Criterion {
        self.config.criterion
    }

    fn initial_guesses(&self) -> usize {
        self.config.initial_guesses
    }

    fn search(
        &self,
        chain: &Chain<'_>,
        request: &PlanRequest,
        guesses: Vec<Actions>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Plan> {
        let c = self.config;
        let n = request.stage;
        let procs = &chain.processes()[n..];
        let mut report = PlanReport::new(self.name(), StopReason::IterationLimit);
        let mut best = (f64::NEG_INFINITY, guesses[0].clone());
        report.evaluations += guesses.len();
        for (v, g) in evaluate_all(chain, request, c.criterion, &guesses)?
            .into_iter()
            .zip(&guesses)
        {
            report.initial_values.push(v);
            if v > best.0 {
                best = (v, g.clone());
            }
        }
        if procs.iter().all(|p| p.bounds.dim() == 0) {
            report.stop = StopReason::NothingToOptimise;
            return Ok(finish(n, best, report));
        }
        let ranges: Vec<DVector<f64>> = procs.iter().map(|p| p.bounds.range()).collect();
        let mut mean = best.1.clone();
        let mut std: Actions = ranges.iter().map(|r| r * c.init_std).collect();
        let mut phase = PhaseReport {
            kind: PhaseKind::CrossEntropy,
            values: vec![best.0],
            converged: false,
        };
        for _ in 0..c.max_iterations {
            report.iterations += 1;
            // Drawn in order from the request's generator, then evaluated (possibly in
            // parallel) and taken in order: the plan does not depend on the threads.
            let population: Vec<Actions> = (0..c.population)
                .map(|_| sample(&mean, &std, procs, c.correlation, &mut *rng))
                .collect();
            report.evaluations += population.len();
            let values = evaluate_all(chain, request, c.criterion, &population)?;
            let mut scored = Vec::with_capacity(c.population);
            for (v, a) in values.into_iter().zip(population) {
                if v > best.0 {
                    best = (v, a.clone());
                }
                scored.push((v, a));
            }
            scored.sort_by(|x, y| y.0.total_cmp(&x.0));
            refit(&mut mean, &mut std, &scored[..c.elites], c.smoothing);
            phase.values.push(best.0);
            let small = std
                .iter()
                .zip(&ranges)
                .all(|(s, r)| s.iter().zip(r.iter()).all(|(s, r)| *s <= c.min_std * r));
            if small {
                phase.converged = true;
                report.stop = StopReason::Converged;
                break;
            }
        }
        report.phases.push(phase);
        Ok(finish(n, best, report))
    }
}

/// One candidate from the per-component Gaussians, its noise correlated from stage to
/// stage by `rho` (restarted where the action's dimension changes), clipped to the bounds.
fn sample(
    mean: &Actions,
    std: &Actions,
    procs: &[Process<'_>],
    rho: f64,
    rng: &mut rand::rngs::Xoshiro256PlusPlus,
) -> Actions {
    let fresh = (1.0 - rho * rho).sqrt();
    let mut noise: DVector<f64> = DVector::zeros(0);
    (0..mean.len())
        .map(|k| {
            let dim = mean[k].len();
            let carry = if noise.len() == dim { rho } else { 0.0 };
            if noise.len() != dim {
                noise = DVector::zeros(dim);
            }
            let mut a = DVector::from_fn(dim, |i, _| {
                let w: f64 = StandardNormal.sample(rng);
                let z = if carry == 0.0 {
                    w
                } else {
                    carry * noise[i] + fresh * w
                };
                noise[i] = z;
                mean[k][i] + std[k][i] * z
            });
            procs[k].bounds.clip_fitted(&mut a);
            a
        })
        .collect()
}

/// Candidates per batch of model evaluations: half the default population, so that two
/// threads share it evenly. Fixed, so that the batches, and the plan, do not depend on the
/// number of threads.
const BATCH: usize = 20;

/// The criterion of every candidate, in order, in batches of [`BATCH`]
/// ([`Chain::values`]). With the feature `parallel` the batches are evaluated on rayon's
/// thread pool; the values, and the error returned (the first in candidate order), are the
/// same for any number of threads.
fn evaluate_all(
    chain: &Chain<'_>,
    request: &PlanRequest,
    criterion: Criterion,
    candidates: &[Actions],
) -> Result<Vec<f64>> {
    let one = |batch: &[Actions]| chain.values(criterion, request.stage, &request.state, batch);
    #[cfg(feature = "parallel")]
    let values: Vec<Result<Vec<f64>>> = {
        use rayon::prelude::*;
        candidates.par_chunks(BATCH).map(one).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let values: Vec<Result<Vec<f64>>> = candidates.chunks(BATCH).map(one).collect();
    let mut out = Vec::with_capacity(candidates.len());
    for v in values {
        out.extend(v?);
    }
    Ok(out)
}

fn finish(stage: usize, best: (f64, Actions), report: PlanReport) -> Plan {
    Plan {
        stage,
        actions: best.1,
        value: Some(best.0),
        report,
        feedback: None,
    }
}

/// Refits the per-component Gaussian to the elites, smoothed.
fn refit(mean: &mut Actions, std: &mut Actions, elites: &[(f64, Actions)], alpha: f64) {
    let m = elites.len() as f64;
    for k in 0..mean.len() {
        for i in 0..mean[k].len() {
            let mu = elites.iter().map(|e| e.1[k][i]).sum::<f64>() / m;
            let var = elites.iter().map(|e| (e.1[k][i] - mu).powi(2)).sum::<f64>() / m;
            mean[k][i] = alpha * mean[k][i] + (1.0 - alpha) * mu;
            std[k][i] = alpha * std[k][i] + (1.0 - alpha) * var.sqrt();
        }
    }
}
