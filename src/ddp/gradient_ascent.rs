//! The paper's planner: multi-criteria gradient ascent over the chain (docs/method.md §7).
//!
//! 1. Initial guesses (the request's, clipped, plus uniform random ones up to
//!    [`DdpConfig::initial_guesses`]) are evaluated; with the multi-criteria scheme on,
//!    reference states are selected from the request's references and the guesses'
//!    predicted paths (the `reference` module), and their linking actions join the
//!    guesses.
//! 2. Phase 0 ascends the true criterion from the best guess. Each later phase starts from
//!    the best plan seen so far plus a random jump `N(0, (jump_scale · range)²)` and
//!    alternates between the "ideal" criterion `J − w Σ_k ‖μ_k − r_k‖²` and the true one.
//!    Every step tries the gradients of both criteria and keeps the candidate that is best
//!    for the phase's criterion.
//! 3. A step is normalised in range units, `Δa = ℓ · range ∘ u/‖u‖` with `u = range ∘ ∂J/∂a`
//!    (components pushing against an active bound removed), then clipped to the bounds.
//!    [`StepRule::Normalized`] uses `ℓ = 0.03`, halved when a step fails;
//!    [`StepRule::LineSearch`] backtracks from `ℓ = 0.2` by `ρ = 0.5` (Armijo).
//!    A phase ends when the gain of a step falls below the tolerance or after
//!    `max_iterations`. The best plan ever evaluated (true criterion) is returned.

use nalgebra::DVector;
use rand::RngExt;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::StandardNormal;

use crate::ddp::chain::{Actions, Chain, Rollout};
use crate::ddp::criterion::Criterion;
use crate::ddp::gradient_ascent_config::{DdpConfig, Differentiation, MultiCriteria, StepRule};
use crate::ddp::plan::{
    PhaseKind, PhaseReport, Plan, PlanReport, PlanRequest, Planner, StopReason,
};
use crate::ddp::pull::Pull;
use crate::ddp::reference::{means_after_start, random_states, select_references};
use crate::error::Result;

/// Stochastic DDP by multi-criteria gradient ascent (module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct DdpPlanner {
    config: DdpConfig,
}

impl Default for DdpPlanner {
    /// The planner on [`DdpConfig::default`].
    fn default() -> Self {
        DdpPlanner {
            config: DdpConfig::default(),
        }
    }
}

impl DdpPlanner {
    /// A planner with a validated configuration.
    ///
    /// # Errors
    /// As [`DdpConfig::validate`].
    pub fn new(config: DdpConfig) -> Result<Self> {
        config.validate()?;
        Ok(DdpPlanner { config })
    }

    /// The configuration.
    pub fn config(&self) -> &DdpConfig {
        &self.config
    }
}

impl Planner for DdpPlanner {
    fn name(&self) -> &'static str {
        "ddp"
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
        Search::new(chain, request, self.config).run(guesses, rng)
    }
}

/// The state of one planning call.
struct Search<'c, 'a> {
    chain: &'c Chain<'a>,
    request: &'c PlanRequest,
    config: DdpConfig,
    ranges: Vec<DVector<f64>>,
    best: (f64, Actions),
    report: PlanReport,
}

impl<'c, 'a> Search<'c, 'a> {
    fn new(chain: &'c Chain<'a>, request: &'c PlanRequest, config: DdpConfig) -> Self {
        let ranges = chain.processes()[request.stage..]
            .iter()
            .map(|p| p.bounds.range())
            .collect();
        Search {
            chain,
            request,
            config,
            ranges,
            best: (f64::NEG_INFINITY, Vec::new()),
            report: PlanReport::new("ddp", StopReason::IterationLimit),
        }
    }

    fn rollout(&mut self, a: &Actions, jacobians: bool) -> Result<(f64, Rollout)> {
        self.report.evaluations += 1;
        let r = self
            .chain
            .rollout(self.request.stage, &self.request.state, a, jacobians)?;
        let v = self.chain.value(self.config.criterion, &r);
        if v > self.best.0 {
            self.best = (v, a.clone());
        }
        Ok((v, r))
    }

    fn run(mut self, guesses: Vec<Actions>, rng: &mut Xoshiro256PlusPlus) -> Result<Plan> {
        let n = self.request.stage;
        // The guesses in one batch of model evaluations (`Chain::rollouts`).
        let rollouts = self.chain.rollouts(n, &self.request.state, &guesses)?;
        let mut evaluated = Vec::with_capacity(guesses.len());
        for (g, r) in guesses.into_iter().zip(rollouts) {
            self.report.evaluations += 1;
            let v = self.chain.value(self.config.criterion, &r);
            if v > self.best.0 {
                self.best = (v, g.clone());
            }
            self.report.initial_values.push(v);
            evaluated.push((v, g, r));
        }
        if self.ranges.iter().all(|r| r.is_empty()) {
            self.report.stop = StopReason::NothingToOptimise;
            return Ok(self.finish());
        }
        evaluated.sort_by(|a, b| b.0.total_cmp(&a.0));
        let references = match self.config.multi_criteria {
            Some(m) => Some(self.solve_references(m, &evaluated)?),
            None => None,
        };
        let mut start = self.best.1.clone();
        let jump = |a: &mut Actions, rng: &mut Xoshiro256PlusPlus, s: &Self| {
            for ((ak, r), p) in a.iter_mut().zip(&s.ranges).zip(&s.chain.processes()[n..]) {
                for i in 0..ak.len() {
                    let sd = s.config.jump_scale * r[i];
                    if sd > 0.0 {
                        ak[i] += sd * rng.sample::<f64, _>(StandardNormal);
                    }
                }
                p.bounds.clip_fitted(ak);
            }
        };
        for phase in 0..self.config.phases {
            let kind = if phase % 2 == 1 && references.is_some() {
                PhaseKind::Ideal
            } else {
                PhaseKind::True
            };
            if phase > 0 {
                start = self.best.1.clone();
                jump(&mut start, rng, &self);
            }
            let report = self.phase(start.clone(), kind, references.as_deref())?;
            self.report.stop = if report.converged {
                StopReason::Converged
            } else {
                StopReason::IterationLimit
            };
            self.report.phases.push(report);
        }
        Ok(self.finish())
    }

    fn finish(self) -> Plan {
        Plan {
            stage: self.request.stage,
            actions: self.best.1,
            value: Some(self.best.0),
            report: self.report,
            feedback: None,
        }
    }

    /// Selects the reference states from the request's references and the guesses'
    /// predicted paths (the `reference` module); adds the linking actions as a guess and
    /// returns the states.
    fn solve_references(
        &mut self,
        m: MultiCriteria,
        evaluated: &[(f64, Actions, Rollout)],
    ) -> Result<Vec<DVector<f64>>> {
        let steps = self.chain.len() - self.request.stage;
        let mut pools: Vec<Vec<DVector<f64>>> = vec![Vec::new(); steps];
        let paths = self
            .request
            .references
            .iter()
            .cloned()
            .chain(
                evaluated
                    .iter()
                    .map(|(_, _, r)| means_after_start(&r.states)),
            )
            .take(m.candidates);
        for path in paths {
            for (pool, x) in pools.iter_mut().zip(path) {
                pool.push(x);
            }
        }
        let mut rng =
            rand::rngs::Xoshiro256PlusPlus::seed_from_u64(self.request.seed ^ 0x5eed_5ea7);
        for pool in &mut pools {
            let draws = random_states(pool, m.candidates, &mut rng);
            pool.extend(draws);
        }
        let actions: Vec<Actions> = evaluated
            .iter()
            .take(m.candidates)
            .map(|e| e.1.clone())
            .collect();
        let refs = select_references(
            self.chain,
            self.request.stage,
            self.request.state.mean(),
            &pools,
            &actions,
            m.pull_weight,
        )?;
        self.report.evaluations += refs.evaluations;
        let (value, _) = self.rollout(&refs.actions, false)?;
        self.report.reference_value = Some(value);
        self.report.reference_states = refs.states.iter().map(|x| x.as_slice().to_vec()).collect();
        Ok(refs.states)
    }

    /// Phase objective: the true criterion, minus the pull in ideal phases.
    fn objective(&self, kind: PhaseKind, r: &Rollout, pull: Option<&Pull<'_>>) -> Result<f64> {
        let pull = pull.filter(|_| kind == PhaseKind::Ideal);
        self.chain.pulled_value(self.config.criterion, r, pull)
    }

    /// The gradient of the criterion with an optional pull, by the configured mode.
    fn gradient(
        &mut self,
        a: &Actions,
        roll: &Rollout,
        pull: Option<&Pull<'_>>,
    ) -> Result<Actions> {
        let criterion = self.config.criterion;
        match self.differentiation() {
            Differentiation::MeanPath => self.chain.gradient(criterion, roll, pull),
            Differentiation::Adjoint => {
                self.report.evaluations += 1;
                self.chain.total_gradient(criterion, roll, pull)
            }
            Differentiation::Differenced => {
                let (g, passes) = self.chain.differenced_gradient(
                    criterion,
                    self.request.stage,
                    &self.request.state,
                    a,
                    pull,
                    1e-4,
                )?;
                self.report.evaluations += passes;
                Ok(g)
            }
        }
    }

    /// The gradient the configured mode computes on this chain.
    fn differentiation(&self) -> Differentiation {
        let adjoints = self.chain.has_adjoints_from(self.request.stage);
        self.config
            .gradient
            .resolve(self.config.criterion, adjoints)
    }

    fn phase(
        &mut self,
        start: Actions,
        kind: PhaseKind,
        refs: Option<&[DVector<f64>]>,
    ) -> Result<PhaseReport> {
        let mut a = start;
        let (mut value, mut roll) = self.rollout(&a, self.needs_jacobians())?;
        let pull = match (refs, self.config.multi_criteria) {
            (Some(refs), Some(m)) => {
                Some(self.chain.pull(self.request.stage, m.pull_weight, refs)?)
            }
            _ => None,
        };
        let mut objective = self.objective(kind, &roll, pull.as_ref())?;
        let mut report = PhaseReport {
            kind,
            values: vec![value],
            converged: false,
        };
        let mut length = match self.config.step {
            StepRule::Normalized { size } => size,
            StepRule::LineSearch { initial, .. } => initial,
        };
        for _ in 0..self.config.max_iterations {
            self.report.iterations += 1;
            let mut directions = vec![self.gradient(&a, &roll, None)?];
            if let Some(pull) = &pull {
                directions.push(self.gradient(&a, &roll, Some(pull))?);
                if kind == PhaseKind::Ideal {
                    directions.swap(0, 1);
                }
            }
            let mut best: Option<(f64, Actions, f64)> = None;
            for d in &directions {
                let candidate =
                    self.try_direction(&a, d, length, objective, kind, pull.as_ref())?;
                if let Some(c) = candidate.filter(|c| best.as_ref().is_none_or(|b| c.0 > b.0)) {
                    best = Some(c);
                }
            }
            match best {
                Some((obj, cand, len)) => {
                    let gain = obj - objective;
                    a = cand;
                    (value, roll) = self.rollout(&a, self.needs_jacobians())?;
                    objective = self.objective(kind, &roll, pull.as_ref())?;
                    report.values.push(value);
                    if let StepRule::LineSearch { initial, .. } = self.config.step {
                        length = (2.0 * len).min(initial);
                    }
                    if gain < self.config.tolerance {
                        report.converged = true;
                        break;
                    }
                }
                None => match self.config.step {
                    StepRule::Normalized { size } if length > size / 64.0 => length *= 0.5,
                    _ => {
                        report.converged = true;
                        break;
                    }
                },
            }
        }
        Ok(report)
    }

    /// One step along `direction` by the step rule; `Some` when it improves the objective.
    fn try_direction(
        &mut self,
        a: &Actions,
        direction: &Actions,
        length: f64,
        objective: f64,
        kind: PhaseKind,
        pull: Option<&Pull<'_>>,
    ) -> Result<Option<(f64, Actions, f64)>> {
        let Some((u, norm)) = self.scaled_direction(a, direction) else {
            return Ok(None);
        };
        let (mut len, shrink, tries, armijo) = match self.config.step {
            StepRule::Normalized { .. } => (length, 1.0, 1, 0.0),
            StepRule::LineSearch {
                shrink,
                max_backtracks,
                ..
            } => (length, shrink, max_backtracks + 1, 1e-4 * norm),
        };
        for _ in 0..tries {
            let cand = self.step(a, &u, len / norm);
            let (_, r) = self.rollout(&cand, false)?;
            let obj = self.objective(kind, &r, pull)?;
            if obj > objective + armijo * len {
                return Ok(Some((obj, cand, len)));
            }
            len *= shrink;
        }
        Ok(None)
    }

    /// Whether the configured gradient needs the models' Jacobians.
    fn needs_jacobians(&self) -> bool {
        self.differentiation() == Differentiation::MeanPath
    }

    /// `u = range ∘ g` with components against an active bound removed, and `‖u‖`.
    fn scaled_direction(&self, a: &Actions, g: &Actions) -> Option<(Actions, f64)> {
        let procs = &self.chain.processes()[self.request.stage..];
        let mut norm2 = 0.0;
        let u: Actions = (0..a.len())
            .map(|k| {
                let (lo, hi) = (procs[k].bounds.lower(), procs[k].bounds.upper());
                DVector::from_fn(a[k].len(), |i, _| {
                    let ui = self.ranges[k][i] * g[k][i];
                    let blocked = (ui > 0.0 && a[k][i] >= hi[i]) || (ui < 0.0 && a[k][i] <= lo[i]);
                    let ui = if blocked { 0.0 } else { ui };
                    norm2 += ui * ui;
                    ui
                })
            })
            .collect();
        let norm = norm2.sqrt();
        (norm > 0.0 && norm.is_finite()).then_some((u, norm))
    }

    /// `clip(a + t · range ∘ u)`.
    fn step(&self, a: &Actions, u: &Actions, t: f64) -> Actions {
        let procs = &self.chain.processes()[self.request.stage..];
        (0..a.len())
            .map(|k| {
                let mut next = &a[k] + u[k].component_mul(&self.ranges[k]) * t;
                procs[k].bounds.clip_fitted(&mut next);
                next
            })
            .collect()
    }
}
