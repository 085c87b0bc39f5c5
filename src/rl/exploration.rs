//! Directed exploration: an optimism bonus for the actions a stage has never tried.
//!
//! The paper's planner maximises the models' prediction of the return (Eq. 24, the `Sum`
//! criterion). Where the data say nothing, a model's prediction is an extrapolation, and a
//! pessimistic one keeps the planner away for good: a trial whose random episodes pour
//! nothing has flat models and plans into a corner of the bounds; a trial that found a
//! partial pour creeps along it and settles in a local optimum (`docs/model-learning.md`,
//! "Stuck trials"). The models' error bars do not help: `ΔF` (Eq. 23) is the size of the
//! error where there is data, not what the models do not know.
//!
//! [`Exploration`] adds to each stage `k` with an action a bonus that is large where the
//! stage's past actions are far and vanishes where they are dense. With the action scaled
//! to the unit box, `u = (a − lower) / (upper − lower)`, and the stage's past actions
//! `u_1 … u_m`, it is the posterior standard deviation of a Gaussian process with a
//! unit-variance squared-exponential prior and noise variance `λ` (the nugget):
//!
//! ```text
//! k_i(u) = exp(−‖u − u_i‖² / (2 ℓ²)),   K_ij = k_i(u_j),   M = (K + λ I)⁻¹
//! σ_k(u) = √(1 − k(u)ᵀ M k(u))   (1 far from every u_i, about √(λ / (c + λ)) at c repeats)
//! bonus_k(a) = (κ G − ρ S) σ_k(u(a)),   G = max(0, R* − best (or mean, median) of the last W returns)
//! ```
//!
//! and the planner maximises `J + Σ_k bonus_k(a_k)` (GP-UCB's optimism in the face of
//! uncertainty, Srinivas et al. 2010, with the uncertainty of where the data are rather
//! than of the reward's values). `R*` is the return of a perfect episode, which a task
//! whose rewards are penalties knows (pouring: 0), so `G` is the recent regret, in the
//! return's units: a trial far from `R*` explores hard, one that gets `R*` stops exploring
//! and exploits. `S` is the spread of the past returns when the learner normalises its
//! rewards ([`crate::rl::return_scale`], the default; 1 otherwise), so that the caution is
//! in the returns' units. The caution `ρ` makes the weight negative once `G < ρ S / κ`: a trial at
//! `R*` then pays for leaving its tried actions, a trust region around them. Without it
//! the planner of a healthy trial would leave the incumbent for any untried action the
//! models rate a hair better: on pouring, a corner plan rated a hair above an incumbent
//! that had poured spill-free for 50 episodes spilled 8 particles (`docs/model-learning.md`,
//! "Exploration where the data are thin"). The bonus needs
//! no model internals, so it serves LWR and the networks alike; `σ_k` does not depend on
//! the observed returns, so a flat model gets the same push as a misleading one. It is for
//! decomposed tasks planned to their end, whose stages each choose one action per episode;
//! a time-stepped task's actions are not comparable across steps and states.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{Interval, at_least, in_range, non_negative};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::task::{ActionBounds, Reward};

/// Settings of the exploration bonus (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Exploration {
    /// The bonus far from every tried action, in standard deviations of the past returns
    /// (`κ`).
    pub kappa: f64,
    /// The length scale `ℓ` of the kernel, in units of the action's range.
    pub length_scale: f64,
    /// The noise variance `λ` of the Gaussian process (how much one trial of an action
    /// counts; keeps `K + λI` well conditioned when actions repeat).
    pub nugget: f64,
    /// The return `R*` of a perfect episode (0 when the rewards are penalties).
    pub best_return: f64,
    /// How many of the latest episodes' returns set the regret `G` (`W`).
    pub window: usize,
    /// The caution `ρ` subtracted from the weight, `w = κ G − ρ`: once the recent regret
    /// is below `ρ / κ` the bonus turns into a penalty on untried actions, a trust region
    /// around the tried ones (0: none, the behaviour before it existed; files written
    /// before it read as 0).
    #[serde(default)]
    pub caution: f64,
    /// Which statistic of the last `W` returns sets `G` (files written before it read as
    /// [`Regret::Mean`]).
    #[serde(default)]
    pub regret: Regret,
    /// The weight `π` of the promise term `π μ_k(u)`: the Gaussian process' posterior mean
    /// of the past returns (centred on their mean, in units of their scale `S`) at the
    /// stage's action, divided over the stages with actions (0: none, the behaviour
    /// before it existed; files written before it read as 0).
    #[serde(default)]
    pub promise: f64,
}

/// The statistic of the latest returns that sets the regret `G = max(0, R* − stat)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Regret {
    /// Their mean: one failed episode among `W` raises `G` by its loss over `W` (what
    /// files written before this choice existed used).
    #[default]
    Mean,
    /// Their median (the mean of the two middle ones for even `W`): `G` rises only when most of the last `W` episodes fall
    /// short, so an isolated failure of a trial at the optimum does not start exploring
    /// again.
    Median,
    /// Their best (the default of [`Exploration::default`]): one episode at `R*` among
    /// the last `W` stops the exploring (the bonus becomes the caution's trust region)
    /// until `W` episodes in a row fall short. Under the median a trial that had just
    /// found the optimum went on exploring for `W / 2` more episodes and often lost it.
    Best,
}

impl std::str::FromStr for Regret {
    type Err = Error;

    /// `mean`, `median` or `best`.
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "mean" => Ok(Regret::Mean),
            "median" => Ok(Regret::Median),
            "best" => Ok(Regret::Best),
            _ => Err(Error::invalid("regret", "expected mean, median or best")),
        }
    }
}

impl Regret {
    /// The statistic of `returns` (not empty, finite).
    fn of(self, returns: &[f64]) -> f64 {
        match self {
            Regret::Mean => returns.iter().sum::<f64>() / returns.len() as f64,
            Regret::Median => median(returns).unwrap_or(f64::NAN),
            Regret::Best => returns.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// The median of `values` (the mean of the two middle ones for an even count; NaNs sort
/// last, by `f64::total_cmp`); `None` for no values.
pub fn median(values: &[f64]) -> Option<f64> {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

impl Default for Exploration {
    fn default() -> Self {
        Exploration {
            kappa: 1.0,
            length_scale: 0.15,
            nugget: 0.01,
            best_return: 0.0,
            window: 5,
            caution: CAUTION,
            regret: Regret::Best,
            promise: 0.0,
        }
    }
}

/// The default caution `ρ` (module docs).
const CAUTION: f64 = 0.1;

impl Exploration {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite `kappa` or `caution`, a length scale
    /// outside `(0, 10]`, a nugget outside `[1e-8, 1]`, a non-finite best return or a zero
    /// window.
    pub fn validate(&self) -> Result<()> {
        non_negative("exploration.kappa", self.kappa)?;
        non_negative("exploration.caution", self.caution)?;
        non_negative("exploration.promise", self.promise)?;
        check_finite("exploration.best_return", [self.best_return].iter())?;
        at_least("exploration.window", self.window, 1)?;
        in_range(
            "exploration.length_scale",
            self.length_scale,
            Interval::open_closed(0.0, 10.0),
        )?;
        in_range(
            "exploration.nugget",
            self.nugget,
            Interval::closed(1e-8, 1.0),
        )
    }

    /// The bonus' weight `κ G − ρ` after episodes with `returns` (0 before the first;
    /// negative, a penalty on novelty, once the regret is below `ρ / κ`).
    pub fn weight(&self, returns: &[f64]) -> f64 {
        self.scaled_weight(returns, 1.0)
    }

    /// The weight `κ G − ρ S` with the caution in units of the returns' scale `S`
    /// ([`crate::rl::return_scale`], when the learner normalises its rewards; `S = 1`
    /// is [`Self::weight`]).
    pub fn scaled_weight(&self, returns: &[f64], scale: f64) -> f64 {
        let recent = &returns[returns.len().saturating_sub(self.window)..];
        if recent.is_empty() {
            return 0.0;
        }
        let stat = self.regret.of(recent);
        self.kappa * (self.best_return - stat).max(0.0) - self.caution * scale
    }

    /// The bonus of one stage: `weight σ(u(a))` over the stage's `tried` actions (inside or
    /// outside `bounds`), added to `inner` (the task's stage reward, if any) on the stage's
    /// input `[x; a]` of dimension `state_dim + bounds.dim()`.
    ///
    /// # Errors
    /// An action of the wrong dimension or not finite, a weight that is not finite.
    pub fn bonus<'a>(
        &self,
        bounds: &ActionBounds,
        state_dim: usize,
        tried: &[&[f64]],
        weight: f64,
        inner: Option<&'a dyn Reward>,
    ) -> Result<NoveltyBonus<'a>> {
        check_finite("exploration bonus weight", [weight].iter())?;
        let range = bounds.upper() - bounds.lower();
        let scale = range.map(|r| if r > 0.0 { 1.0 / r } else { 0.0 });
        let unit = |a: &[f64]| -> Result<DVector<f64>> {
            check_dim("tried action", bounds.dim(), a.len())?;
            check_finite("tried action", a)?;
            Ok((DVector::from_row_slice(a) - bounds.lower()).component_mul(&scale))
        };
        let points = tried.iter().map(|a| unit(a)).collect::<Result<Vec<_>>>()?;
        let ell2 = self.length_scale * self.length_scale;
        let m = points.len();
        let gram = DMatrix::from_fn(m, m, |i, j| {
            let k = kernel(&points[i], &points[j], ell2);
            if i == j { k + self.nugget } else { k }
        });
        let inverse = gram
            .cholesky()
            .map(|c| c.inverse())
            .ok_or_else(|| Error::state("exploration", "K + λI is not positive definite"))?;
        Ok(NoveltyBonus {
            inner,
            state_dim,
            lower: bounds.lower().clone(),
            scale,
            points,
            alpha: DVector::zeros(m),
            inverse,
            ell2,
            weight,
        })
    }
}

fn kernel(u: &DVector<f64>, v: &DVector<f64>, ell2: f64) -> f64 {
    (-(u - v).norm_squared() / (2.0 * ell2)).exp()
}

/// A stage's reward plus its exploration bonus (made by [`Exploration::bonus`]).
pub struct NoveltyBonus<'a> {
    inner: Option<&'a dyn Reward>,
    state_dim: usize,
    lower: DVector<f64>,
    scale: DVector<f64>,
    points: Vec<DVector<f64>>,
    inverse: DMatrix<f64>,
    /// `π M (R − R̄) / S`: the promise term's weights on the tried actions' kernels.
    alpha: DVector<f64>,
    ell2: f64,
    weight: f64,
}

/// How many derivatives to compute.
#[derive(Clone, Copy, PartialEq)]
enum Order {
    Value,
    Gradient,
    Hessian,
}

/// A value with its gradient and Hessian (zero where not asked for).
struct Derivatives {
    value: f64,
    gradient: DVector<f64>,
    hessian: DMatrix<f64>,
}

impl NoveltyBonus<'_> {
    /// Adds the promise term `weight · μ(u)`, `μ(u) = k(u)ᵀ M v`, the Gaussian process'
    /// posterior mean of `values`, one per tried action (centred returns in units of
    /// their scale).
    ///
    /// # Errors
    /// A count of `values` other than the tried actions', or a value or weight that is
    /// not finite.
    pub fn with_promise(mut self, values: &[f64], weight: f64) -> Result<Self> {
        check_dim("promise values", self.points.len(), values.len())?;
        check_finite("promise values", values.iter())?;
        check_finite("promise weight", [weight].iter())?;
        self.alpha = &self.inverse * DVector::from_row_slice(values) * weight;
        Ok(self)
    }

    /// The posterior standard deviation `σ(u(a))` at the action `a` (1 with no tried
    /// actions).
    pub fn sigma(&self, action: &DVector<f64>) -> f64 {
        self.variance(&self.unit(action), Order::Value)
            .value
            .max(0.0)
            .sqrt()
    }

    fn unit(&self, action: &DVector<f64>) -> DVector<f64> {
        (action - &self.lower).component_mul(&self.scale)
    }

    /// `σ²(u) = 1 − kᵀ M k` and, as asked, its gradient and Hessian in `u`.
    fn variance(&self, u: &DVector<f64>, order: Order) -> Derivatives {
        let (m, d) = (self.points.len(), u.len());
        let k = DVector::from_iterator(m, self.points.iter().map(|p| kernel(u, p, self.ell2)));
        let mk = &self.inverse * &k;
        let mut out = Derivatives {
            value: 1.0 - k.dot(&mk),
            gradient: DVector::zeros(d),
            hessian: DMatrix::zeros(d, d),
        };
        if order == Order::Value {
            return out;
        }
        // ∂k_i/∂u = −k_i δ_i / ℓ², δ_i = u − u_i (one row per tried action).
        let deltas = DMatrix::from_fn(m, d, |i, j| u[j] - self.points[i][j]);
        let jac = DMatrix::from_fn(m, d, |i, j| -k[i] * deltas[(i, j)] / self.ell2);
        out.gradient = -2.0 * jac.transpose() * &mk;
        if order == Order::Hessian {
            // ∂²k_i/∂u² = k_i (δ_i δ_iᵀ / ℓ² − I) / ℓ².
            let c = DVector::from_iterator(m, (0..m).map(|i| 2.0 * mk[i] * k[i] / self.ell2));
            let weighted = DMatrix::from_fn(m, d, |i, j| c[i] * deltas[(i, j)] / self.ell2);
            out.hessian = -2.0 * jac.transpose() * &self.inverse * &jac
                - weighted.transpose() * &deltas
                + DMatrix::identity(d, d) * c.sum();
        }
        out
    }

    /// `w σ + μ` at the action and, as asked, its gradient and Hessian in the action (σ
    /// floored at 1e-12 in the derivatives).
    fn bonus(&self, action: &DVector<f64>, order: Order) -> Derivatives {
        let u = self.unit(action);
        let mut out = self.novelty(&u, order);
        let promise = self.promise(&u, order);
        out.value += promise.value;
        out.gradient += promise.gradient.component_mul(&self.scale);
        if order == Order::Hessian {
            let scale = DMatrix::from_diagonal(&self.scale);
            out.hessian += &scale * promise.hessian * &scale;
        }
        out
    }

    /// `μ(u) = Σ_i α_i k_i(u)` and, as asked, its gradient and Hessian in `u`.
    fn promise(&self, u: &DVector<f64>, order: Order) -> Derivatives {
        let d = u.len();
        let mut out = Derivatives {
            value: 0.0,
            gradient: DVector::zeros(d),
            hessian: DMatrix::zeros(d, d),
        };
        for (p, &a) in self.points.iter().zip(self.alpha.iter()) {
            if a == 0.0 {
                continue;
            }
            let k = kernel(u, p, self.ell2);
            let delta = u - p;
            out.value += a * k;
            if order != Order::Value {
                // ∂k/∂u = −k δ / ℓ², ∂²k/∂u² = k (δ δᵀ / ℓ² − I) / ℓ².
                out.gradient -= &delta * (a * k / self.ell2);
            }
            if order == Order::Hessian {
                let outer = &delta * delta.transpose() / self.ell2 - DMatrix::identity(d, d);
                out.hessian += outer * (a * k / self.ell2);
            }
        }
        out
    }

    /// `w σ` at the unit-box point `u` and, as asked, its gradient and Hessian in the
    /// action.
    fn novelty(&self, u: &DVector<f64>, order: Order) -> Derivatives {
        let v = self.variance(u, order);
        let s2 = v.value.max(1e-24);
        let s = s2.sqrt();
        let mut out = Derivatives {
            value: self.weight * v.value.max(0.0).sqrt(),
            gradient: (&v.gradient * (self.weight / (2.0 * s))).component_mul(&self.scale),
            hessian: v.hessian,
        };
        if order == Order::Hessian {
            let in_u = (&out.hessian / (2.0 * s)
                - &v.gradient * v.gradient.transpose() / (4.0 * s2 * s))
                * self.weight;
            let scale = DMatrix::from_diagonal(&self.scale);
            out.hessian = &scale * in_u * &scale;
        }
        out
    }

    /// The action part of the stage input `[x; a]`, checked.
    fn action(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        check_dim("stage input", self.dim(), x.len())?;
        check_finite("stage input", x.iter())?;
        Ok(x.rows(self.state_dim, self.scale.len()).into_owned())
    }
}

impl Reward for NoveltyBonus<'_> {
    fn dim(&self) -> usize {
        self.state_dim + self.scale.len()
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        let action = self.action(x)?;
        let inner = self.inner.map_or(Ok(0.0), |r| r.value(x))?;
        Ok(inner + self.bonus(&action, Order::Value).value)
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        let action = self.action(x)?;
        let mut g = self
            .inner
            .map_or_else(|| Ok(DVector::zeros(self.dim())), |r| r.gradient(x))?;
        let mut tail = g.rows_mut(self.state_dim, self.scale.len());
        tail += self.bonus(&action, Order::Gradient).gradient;
        Ok(g)
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        let action = self.action(x)?;
        let mut h = self.inner.map_or_else(
            || Ok(DMatrix::zeros(self.dim(), self.dim())),
            |r| r.hessian(x),
        )?;
        let (n, m) = (self.state_dim, self.scale.len());
        let mut block = h.view_mut((n, n), (m, m));
        block += self.bonus(&action, Order::Hessian).hessian;
        Ok(h)
    }
}
