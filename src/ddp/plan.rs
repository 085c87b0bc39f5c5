//! What a planner is asked and what it answers: [`Planner`], [`PlanRequest`], [`Plan`] and
//! its [`PlanReport`].
//!
//! Receding horizon: `plan` at stage `n` returns actions for `n … N−1`; the caller
//! executes only `a_n`, observes `x_{n+1}` and plans again.

use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::ddp::chain::{Actions, Chain};
use crate::ddp::criterion::Criterion;
use crate::ddp::feedback::Feedback;
use crate::error::{Result, check_dim, check_finite};
use crate::gaussian::Gaussian;

/// A planner over a [`Chain`].
///
/// # The planner rules
/// Every planner of the crate follows them, and a user's planner gets them by writing only
/// its search ([`Planner::search`]) and leaving [`Planner::plan`] as provided
/// (tests/ddp/rules.rs checks them for every planner, one written outside the crate among
/// them):
/// 1. It starts from [`PlanRequest::starting_guesses`]: the request is checked against the
///    chain (typed errors for a bad stage, state, guess or reference), the caller's
///    guesses are clipped to the bounds and topped up with random ones to
///    [`Planner::initial_guesses`].
/// 2. When a model from stage `n` on cannot predict yet, it answers [`Plan::random`]:
///    uniform random actions inside the bounds ([`StopReason::ModelsNotReady`]), as the
///    paper does for its first episodes.
/// 3. Every random choice comes from [`PlanRequest::rng`]: the same request gives the same
///    plan.
/// 4. Its actions lie inside the bounds, one per remaining stage; its value is at least the
///    best of its starting guesses' values ([`PlanReport::initial_values`]).
/// 5. It returns through [`Plan::checked`]: never a non-finite plan as `Ok`.
///
/// Rules 1, 2, 3 (the generator is handed to the search) and 5 are [`Planner::plan`]'s, and
/// so is the first half of rule 4: a search whose plan leaves the bounds gets an error, not
/// a plan. The second half (no worse than the guesses) is the search's. A planner that combines others (e.g. [`crate::ddp::Refined`])
/// overrides `plan` instead.
pub trait Planner {
    /// A short name for reports ("ddp", "cem").
    fn name(&self) -> &'static str;

    /// The criterion the planner maximises.
    fn criterion(&self) -> Criterion;

    /// How many starting guesses the search wants: the request's, then random ones up to
    /// this count (default 1).
    fn initial_guesses(&self) -> usize {
        1
    }

    /// The planner's own search over stages `request.stage … N−1` from `guesses` (at least
    /// one, each inside the bounds), drawing every random choice from `rng`.
    ///
    /// # Errors
    /// Any model or reward error met while searching. The default, for a planner that
    /// overrides [`Planner::plan`] instead, is [`Error::InvalidState`](crate::Error::InvalidState).
    fn search(
        &self,
        chain: &Chain<'_>,
        request: &PlanRequest,
        guesses: Vec<Actions>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Plan> {
        let _ = (chain, request, guesses, rng);
        Err(crate::Error::state(
            "planner",
            format!("{} implements neither `search` nor `plan`", self.name()),
        ))
    }

    /// Plans actions for stages `request.stage … N−1` by the planner rules: the starting
    /// guesses, random actions while the models cannot predict, then [`Planner::search`],
    /// whose plan is [`Plan::checked_for`] the chain.
    ///
    /// # Errors
    /// A stage beyond the chain, a state or guess of the wrong dimension, non-finite input,
    /// a non-finite plan, and any model or reward error met while planning.
    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> Result<Plan> {
        let mut rng = request.rng();
        let Some(guesses) = request.starting_guesses(chain, self.initial_guesses(), &mut rng)?
        else {
            return Ok(Plan::random(chain, request, self.name()));
        };
        self.search(chain, request, guesses, &mut rng)?
            .checked_for(chain, request.stage)
    }
}

/// A boxed planner plans as the planner in the box (so that, e.g., [`crate::ddp::Refined`]
/// can chain the planners a [`crate::ddp::PlannerConfig`] builds).
impl<P: Planner + ?Sized> Planner for Box<P> {
    fn name(&self) -> &'static str {
        (**self).name()
    }

    fn criterion(&self) -> Criterion {
        (**self).criterion()
    }

    fn initial_guesses(&self) -> usize {
        (**self).initial_guesses()
    }

    fn search(
        &self,
        chain: &Chain<'_>,
        request: &PlanRequest,
        guesses: Vec<Actions>,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Plan> {
        (**self).search(chain, request, guesses, rng)
    }

    fn plan(&self, chain: &Chain<'_>, request: &PlanRequest) -> Result<Plan> {
        (**self).plan(chain, request)
    }
}

/// The input of one planning call.
#[derive(Debug, Clone)]
pub struct PlanRequest {
    /// The stage `n` whose state was just observed.
    pub stage: usize,
    /// The observed state `x_n` (a point mass, or a Gaussian when it is uncertain).
    pub state: Gaussian,
    /// Initial guesses for `a_n … a_{N−1}`, e.g. the actions of past good episodes; they are
    /// clipped to the bounds. The planner adds random ones up to its configured number.
    pub guesses: Vec<Actions>,
    /// Observed states `x_{n+1} … x_N` of past good episodes, seeds for the reference
    /// states of the multi-criteria scheme.
    pub references: Vec<Vec<DVector<f64>>>,
    /// The seed of every random choice in this call.
    pub seed: u64,
}

impl PlanRequest {
    /// A request to plan from stage `stage` in `state`, without guesses or references,
    /// with seed 0 ([`Self::with_seed`]).
    pub fn new(stage: usize, state: Gaussian) -> Self {
        PlanRequest {
            stage,
            state,
            guesses: Vec::new(),
            references: Vec::new(),
            seed: 0,
        }
    }

    /// Sets the seed of every random choice of the call (the same seed gives the same
    /// plan).
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Adds initial guesses.
    pub fn with_guesses(mut self, guesses: Vec<Actions>) -> Self {
        self.guesses = guesses;
        self
    }

    /// Adds reference-state seeds.
    pub fn with_references(mut self, references: Vec<Vec<DVector<f64>>>) -> Self {
        self.references = references;
        self
    }

    /// The random generator of this call, seeded with [`Self::seed`](PlanRequest::seed):
    /// a planner draws every random choice from it, so the same request gives the same
    /// plan.
    pub fn rng(&self) -> Xoshiro256PlusPlus {
        Xoshiro256PlusPlus::seed_from_u64(self.seed)
    }

    /// The starting guesses of a planner: the request's (checked and clipped), topped up with
    /// uniform random ones to `count`, drawn from `rng`; `None` when a model from the stage
    /// on cannot predict yet (the planner then answers [`Plan::random`]).
    ///
    /// Every planner starts here ([`Planner::plan`], the rules of [`Planner`]).
    ///
    /// # Errors
    /// A stage beyond the chain, a state, guess or reference of the wrong dimension, or a
    /// non-finite one.
    pub fn starting_guesses(
        &self,
        chain: &Chain<'_>,
        count: usize,
        rng: &mut Xoshiro256PlusPlus,
    ) -> Result<Option<Vec<Actions>>> {
        let mut guesses = self.checked_guesses(chain)?;
        if !chain.can_predict_from(self.stage) {
            return Ok(None);
        }
        while guesses.len() < count {
            guesses.push(chain.random_actions(self.stage, rng));
        }
        Ok(Some(guesses))
    }

    /// Checks the request against the chain and returns the guesses clipped to the bounds.
    fn checked_guesses(&self, chain: &Chain<'_>) -> Result<Vec<Actions>> {
        let n = self.stage;
        chain.check_start(n, &self.state)?;
        let mut out = Vec::with_capacity(self.guesses.len());
        for g in &self.guesses {
            check_dim("actions in a guess", chain.len() - n, g.len())?;
            let mut g = g.clone();
            for (a, p) in g.iter_mut().zip(&chain.processes()[n..]) {
                check_dim("guessed action", p.bounds.dim(), a.len())?;
                check_finite("guessed action", a.iter())?;
                p.bounds.clip_fitted(a);
            }
            out.push(g);
        }
        for r in &self.references {
            check_dim("states in a reference", chain.len() - n, r.len())?;
            for (i, x) in r.iter().enumerate() {
                check_dim("reference state", chain.state_dims()[n + 1 + i], x.len())?;
                check_finite("reference state", x.iter())?;
            }
        }
        Ok(out)
    }
}

/// A planned action sequence and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// The stage the plan starts at.
    pub stage: usize,
    /// `a_n … a_{N−1}`; execute the first.
    pub actions: Actions,
    /// The criterion value of the plan (`None` for random actions).
    pub value: Option<f64>,
    /// What the planner did.
    pub report: PlanReport,
    /// The feedback law around the plan, from planners that compute one (iLQR); a
    /// receding-horizon loop warm-starts the next plan through it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feedback: Option<Feedback>,
}

impl Plan {
    /// The plan, or [`Error::NonFinite`](crate::Error::NonFinite) when its value or an
    /// action is not finite (models or rewards that overflow for every candidate): a
    /// planner never returns such a plan as `Ok`, so every planner ends with this.
    ///
    /// # Errors
    /// [`Error::NonFinite`](crate::Error::NonFinite) as above.
    pub fn checked(self) -> crate::Result<Plan> {
        let actions = self.actions.iter().flat_map(|a| a.iter());
        crate::error::check_finite(
            "plan (every candidate's value overflowed)",
            actions.chain(self.value.iter()),
        )?;
        Ok(self)
    }

    /// [`Self::checked`], and the plan fits `chain` from `stage`: it starts there, has one
    /// action per remaining stage, each of its stage's dimension and inside its bounds.
    ///
    /// # Errors
    /// [`Error::NonFinite`](crate::Error::NonFinite) as [`Self::checked`];
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) for a wrong count or
    /// dimension; [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a wrong
    /// stage or an action outside its bounds.
    pub fn checked_for(self, chain: &Chain<'_>, stage: usize) -> crate::Result<Plan> {
        if self.stage != stage {
            return Err(crate::Error::invalid(
                "plan",
                format!("starts at stage {}, asked for stage {stage}", self.stage),
            ));
        }
        let processes = chain.processes().get(stage..).unwrap_or_default();
        check_dim("actions in a plan", processes.len(), self.actions.len())?;
        for (k, (a, p)) in self.actions.iter().zip(processes).enumerate() {
            check_dim("planned action", p.bounds.dim(), a.len())?;
            if !p.bounds.contains(a) && a.iter().all(|v| v.is_finite()) {
                return Err(crate::Error::invalid(
                    "plan",
                    format!("the action of stage {} leaves its bounds", stage + k),
                ));
            }
        }
        self.checked()
    }

    /// The action to execute now, `a_n`.
    pub fn first(&self) -> &DVector<f64> {
        &self.actions[0]
    }

    /// The random plan every planner gives while models cannot predict (when
    /// [`PlanRequest::starting_guesses`] answers `None`): uniform actions inside the bounds
    /// drawn from the request's seed, no value, [`StopReason::ModelsNotReady`].
    pub fn random(chain: &Chain<'_>, request: &PlanRequest, planner: &str) -> Plan {
        let actions = chain.random_actions(request.stage, &mut request.rng());
        Plan {
            stage: request.stage,
            actions,
            value: None,
            report: PlanReport::new(planner, StopReason::ModelsNotReady),
            feedback: None,
        }
    }
}

/// Why planning stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum StopReason {
    /// A model from this stage on cannot predict yet: random actions.
    ModelsNotReady,
    /// No remaining stage has an action: the plan was only evaluated.
    NothingToOptimise,
    /// The last phase's gain fell below the tolerance.
    Converged,
    /// The iteration budget ran out.
    IterationLimit,
}

/// The kind of one optimisation phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PhaseKind {
    /// Ascent on the true criterion.
    True,
    /// Ascent on the criterion plus the pull toward the reference states.
    Ideal,
    /// Cross-entropy method iterations.
    CrossEntropy,
    /// Iterative-LQR iterations.
    Ilqr,
}

/// One phase of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PhaseReport {
    /// What was optimised.
    pub kind: PhaseKind,
    /// The true criterion of the iterate at the start and after each iteration.
    pub values: Vec<f64>,
    /// Whether the phase ended by its tolerance (rather than its iteration limit).
    pub converged: bool,
}

/// What a planning call did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanReport {
    /// The planner's name.
    pub planner: String,
    /// Why it stopped.
    pub stop: StopReason,
    /// Iterations over all phases.
    pub iterations: usize,
    /// Forward passes of the chain (with or without Jacobians).
    pub evaluations: usize,
    /// The criterion of every initial guess.
    pub initial_values: Vec<f64>,
    /// The best value of the relaxed (reference-state) problem, when it was solved.
    pub reference_value: Option<f64>,
    /// The reference states' means it selected, for states `n+1 … N` (empty without the
    /// multi-criteria phases).
    #[serde(default)]
    pub reference_states: Vec<Vec<f64>>,
    /// The phases in order.
    pub phases: Vec<PhaseReport>,
}

impl PlanReport {
    /// An empty report of `planner` that stopped for `stop` (a planner fills in its
    /// counts and phases).
    pub fn new(planner: &str, stop: StopReason) -> Self {
        PlanReport {
            planner: planner.to_string(),
            stop,
            iterations: 0,
            evaluations: 0,
            initial_values: Vec::new(),
            reference_value: None,
            reference_states: Vec::new(),
            phases: Vec::new(),
        }
    }
}
