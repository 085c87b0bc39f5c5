//! Rewards on the states of a decomposed task (docs/method.md §7): `r_n = R_n(x_n)`.
//!
//! The planner needs, for a Gaussian state `x ~ N(μ, Σ)`, the reward at the mean and its
//! gradient (the paper's `Sum` criterion, `Σ R(μ_k)`), and the expected value and variance
//! of the reward (the `ESum`, `Ucb` and `Lcb` criteria). With `g = ∇R(μ)`, `H = ∇²R(μ)`,
//! the second-order expansion gives
//!
//! ```text
//! E[R(x)]   ≈ R(μ) + ½ tr(H Σ)
//! var[R(x)] ≈ gᵀ Σ g + ½ tr(H Σ H Σ)
//! ```
//!
//! which is exact for the quadratic rewards of [`QuadraticReward`] (where `H = −2Q`, so the
//! variance term is `2 tr(QΣQΣ)`). [`ClosureReward`] wraps a user's function and gradient; its
//! Hessian is the central difference of the gradient unless one is given.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;

/// Expected value and variance of a reward for a Gaussian state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardMoments {
    /// `R(μ)`, the reward at the mean.
    pub at_mean: f64,
    /// `E[R(x)]`.
    pub mean: f64,
    /// `var[R(x)]`, never negative.
    pub variance: f64,
}

/// A reward on one state, known to the planner.
pub trait Reward: Send + Sync {
    /// The state dimension the reward expects.
    fn dim(&self) -> usize;

    /// `R(x)`.
    ///
    /// # Errors
    /// Wrong dimension or non-finite state.
    fn value(&self, x: &DVector<f64>) -> Result<f64>;

    /// `∇R(x)`.
    ///
    /// # Errors
    /// Wrong dimension or non-finite state.
    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>>;

    /// `∇²R(x)`; by default the central difference of [`Reward::gradient`] (step `1e-5 ·
    /// max(1, |x_i|)`), symmetrised.
    ///
    /// # Errors
    /// Wrong dimension or non-finite state.
    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        differenced_hessian(self, x)
    }

    /// `E[R(x)]` and `var[R(x)]` for `x ~ N(μ, Σ)`, by the second-order expansion of the
    /// module docs (exact for quadratic rewards).
    ///
    /// # Errors
    /// Wrong dimension.
    fn expected(&self, x: &Gaussian) -> Result<RewardMoments> {
        check_dim("reward state", self.dim(), x.dim())?;
        let mu = x.mean();
        let (value, g) = (self.value(mu)?, self.gradient(mu)?);
        if x.structure() == crate::CovStructure::Zero {
            return Ok(RewardMoments {
                at_mean: value,
                mean: value,
                variance: 0.0,
            });
        }
        let hs = self.hessian(mu)? * x.cov();
        let mean = finite_output("reward mean", value + 0.5 * hs.trace())?;
        let variance = (g.dot(&(x.cov() * &g)) + 0.5 * (&hs * &hs).trace()).max(0.0);
        let variance = finite_output("reward variance", variance)?;
        Ok(RewardMoments {
            at_mean: value,
            mean,
            variance,
        })
    }

    /// `∂E[R(x)]/∂μ` and `∂var[R(x)]/∂μ` with `Σ` held fixed, for the `ESum`, `Ucb` and
    /// `Lcb` criteria; by default central differences of [`Reward::expected`] (step
    /// `1e-5 · max(1, |μ_i|)`).
    ///
    /// # Errors
    /// Wrong dimension or non-finite state.
    fn expected_gradient(&self, x: &Gaussian) -> Result<(DVector<f64>, DVector<f64>)> {
        check_dim("reward state", self.dim(), x.dim())?;
        if x.structure() == crate::CovStructure::Zero {
            let n = x.dim();
            return Ok((self.gradient(x.mean())?, DVector::zeros(n)));
        }
        differenced_moments_gradient(self, x)
    }

    /// `∂E[R(x)]/∂Σ` and `∂var[R(x)]/∂Σ` (symmetric `D × D`, `μ` fixed), for the total
    /// derivative of the `ESum`, `Ucb` and `Lcb` criteria through the covariances. By
    /// default the derivatives of the second-order expansion of [`Reward::expected`]'s
    /// default: `½ H` and `g gᵀ + H Σ H`. A reward that overrides `expected` must override
    /// this too.
    ///
    /// # Errors
    /// Wrong dimension or non-finite state.
    fn expected_cov_gradient(&self, x: &Gaussian) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
        check_dim("reward state", self.dim(), x.dim())?;
        let mu = x.mean();
        let (g, h) = (self.gradient(mu)?, self.hessian(mu)?);
        let h = (&h + h.transpose()) * 0.5;
        let d_var = &g * g.transpose() + &h * x.cov() * &h;
        Ok((h * 0.5, d_var))
    }
}

/// Central differences of [`Reward::expected`] over the mean, `Σ` held fixed.
pub(crate) fn differenced_moments_gradient<R: Reward + ?Sized>(
    reward: &R,
    x: &Gaussian,
) -> Result<(DVector<f64>, DVector<f64>)> {
    let n = x.dim();
    let (mut d_mean, mut d_var) = (DVector::zeros(n), DVector::zeros(n));
    let mut mu = x.mean().clone();
    for i in 0..n {
        let h = 1e-5 * mu[i].abs().max(1.0);
        let centre = mu[i];
        mu[i] = centre + h;
        let plus = reward.expected(&Gaussian::trusted(mu.clone(), x.cov().clone()))?;
        mu[i] = centre - h;
        let minus = reward.expected(&Gaussian::trusted(mu.clone(), x.cov().clone()))?;
        mu[i] = centre;
        d_mean[i] = (plus.mean - minus.mean) / (2.0 * h);
        d_var[i] = (plus.variance - minus.variance) / (2.0 * h);
    }
    Ok((d_mean, d_var))
}

/// The central difference of a reward's gradient, symmetrised (step `1e-5 · max(1, |x_i|)`).
fn differenced_hessian<R: Reward + ?Sized>(reward: &R, x: &DVector<f64>) -> Result<DMatrix<f64>> {
    let n = reward.dim();
    check_state(n, x)?;
    let mut h = DMatrix::zeros(n, n);
    for i in 0..n {
        let step = 1e-5 * x[i].abs().max(1.0);
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[i] += step;
        xm[i] -= step;
        h.set_column(
            i,
            &((reward.gradient(&xp)? - reward.gradient(&xm)?) / (2.0 * step)),
        );
    }
    Ok((&h + h.transpose()) * 0.5)
}

/// `R(x) = c + bᵀx − (x − t)ᵀ Q (x − t)` with `Q` symmetric positive semi-definite: a
/// target with quadratic penalty, plus a linear term (e.g. amount poured minus a spill
/// penalty, `b = [1, −w]`, `Q = 0`).
#[derive(Debug, Clone, PartialEq)]
pub struct QuadraticReward {
    offset: f64,
    linear: DVector<f64>,
    target: DVector<f64>,
    weight: DMatrix<f64>,
}

impl QuadraticReward {
    /// Builds the reward after checking shapes, finiteness and that `Q` is PSD.
    ///
    /// # Errors
    /// Mismatched lengths, non-finite values, or a `Q` that is not symmetric PSD.
    pub fn new(
        offset: f64,
        linear: DVector<f64>,
        target: DVector<f64>,
        weight: DMatrix<f64>,
    ) -> Result<Self> {
        let n = target.len();
        check_dim("linear term", n, linear.len())?;
        check_finite("reward offset", [offset].iter())?;
        check_finite("linear term", linear.iter())?;
        check_finite("reward target", target.iter())?;
        check_dim("reward weight Q rows", n, weight.nrows())?;
        let weight = crate::gaussian::psd_matrix("reward weight Q", weight)?;
        Ok(QuadraticReward {
            offset,
            linear,
            target,
            weight,
        })
    }

    /// `−(x − t)ᵀ Q (x − t)`: a target with a full weight matrix `Q` (symmetric PSD).
    ///
    /// # Errors
    /// Mismatched shapes, non-finite values, or a `Q` that is not symmetric PSD.
    pub fn quadratic(target: DVector<f64>, weight: DMatrix<f64>) -> Result<Self> {
        let n = target.len();
        Self::new(0.0, DVector::zeros(n), target, weight)
    }

    /// `−Σ_i w_i (x_i − t_i)²`: a target with per-dimension weights.
    ///
    /// # Errors
    /// Mismatched lengths, negative or non-finite weights.
    pub fn target(target: DVector<f64>, weights: &DVector<f64>) -> Result<Self> {
        let n = target.len();
        check_dim("target weights", n, weights.len())?;
        Self::new(
            0.0,
            DVector::zeros(n),
            target,
            DMatrix::from_diagonal(weights),
        )
    }

    /// `c + bᵀx`.
    ///
    /// # Errors
    /// Non-finite values.
    pub fn linear(offset: f64, linear: DVector<f64>) -> Result<Self> {
        let n = linear.len();
        Self::new(offset, linear, DVector::zeros(n), DMatrix::zeros(n, n))
    }
}

/// `v` when it is finite; [`crate::Error::NonFinite`] naming `what` when a finite input
/// overflowed it.
pub(crate) fn finite_output(what: &str, v: f64) -> Result<f64> {
    check_finite(what, [v].iter())?;
    Ok(v)
}

pub(crate) fn check_state(dim: usize, x: &DVector<f64>) -> Result<()> {
    check_dim("reward state", dim, x.len())?;
    check_finite("reward state", x.iter())
}

impl Reward for QuadraticReward {
    fn dim(&self) -> usize {
        self.target.len()
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        check_state(self.dim(), x)?;
        let d = x - &self.target;
        finite_output(
            "quadratic reward value",
            self.offset + self.linear.dot(x) - d.dot(&(&self.weight * &d)),
        )
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        check_state(self.dim(), x)?;
        let g = &self.linear - (&self.weight * (x - &self.target)) * 2.0;
        check_finite("quadratic reward gradient", g.iter())?;
        Ok(g)
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        check_state(self.dim(), x)?;
        let h = &self.weight * -2.0;
        check_finite("quadratic reward Hessian", h.iter())?;
        Ok(h)
    }

    /// Exact: `H = −2Q` is constant, so `∂E/∂μ = ∇R(μ)` and `∂var/∂μ = 2 H Σ ∇R(μ)`.
    fn expected_gradient(&self, x: &Gaussian) -> Result<(DVector<f64>, DVector<f64>)> {
        check_dim("reward state", self.dim(), x.dim())?;
        let g = self.gradient(x.mean())?;
        let d_var = (&self.weight * (x.cov() * &g)) * -4.0;
        Ok((g, d_var))
    }
}

/// A function of the state given by the user: value and gradient closures, optionally the
/// Hessian (otherwise differenced from the gradient).
pub struct ClosureReward {
    dim: usize,
    value: ValueFn,
    gradient: GradientFn,
    hessian: Option<HessianFn>,
}

type ValueFn = Box<dyn Fn(&DVector<f64>) -> f64 + Send + Sync>;
type GradientFn = Box<dyn Fn(&DVector<f64>) -> DVector<f64> + Send + Sync>;
type HessianFn = Box<dyn Fn(&DVector<f64>) -> DMatrix<f64> + Send + Sync>;

impl ClosureReward {
    /// A reward on `dim`-dimensional states from its value and gradient.
    ///
    /// # Errors
    /// `dim == 0`.
    pub fn new(
        dim: usize,
        value: impl Fn(&DVector<f64>) -> f64 + Send + Sync + 'static,
        gradient: impl Fn(&DVector<f64>) -> DVector<f64> + Send + Sync + 'static,
    ) -> Result<Self> {
        if dim == 0 {
            return Err(Error::invalid(
                "dim",
                "a reward needs a state of at least one dimension",
            ));
        }
        Ok(ClosureReward {
            dim,
            value: Box::new(value),
            gradient: Box::new(gradient),
            hessian: None,
        })
    }

    /// Adds an analytic Hessian.
    pub fn with_hessian(
        mut self,
        hessian: impl Fn(&DVector<f64>) -> DMatrix<f64> + Send + Sync + 'static,
    ) -> Self {
        self.hessian = Some(Box::new(hessian));
        self
    }
}

impl std::fmt::Debug for ClosureReward {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClosureReward")
            .field("dim", &self.dim)
            .field("hessian", &self.hessian.is_some())
            .finish()
    }
}

impl Reward for ClosureReward {
    fn dim(&self) -> usize {
        self.dim
    }

    fn value(&self, x: &DVector<f64>) -> Result<f64> {
        check_state(self.dim, x)?;
        let v = (self.value)(x);
        check_finite("reward value", [v].iter())?;
        Ok(v)
    }

    fn gradient(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        check_state(self.dim, x)?;
        let g = (self.gradient)(x);
        check_dim("reward gradient", self.dim, g.len())?;
        check_finite("reward gradient", g.iter())?;
        Ok(g)
    }

    fn hessian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        match &self.hessian {
            Some(h) => {
                check_state(self.dim, x)?;
                let m = h(x);
                check_dim("reward Hessian rows", self.dim, m.nrows())?;
                check_dim("reward Hessian columns", self.dim, m.ncols())?;
                check_finite("reward Hessian", m.iter())?;
                Ok(m)
            }
            None => differenced_hessian(self, x),
        }
    }
}

/// `v` clipped to `[0, 1]`: amounts and fractions in task rewards.
pub(crate) fn clip_unit(v: f64) -> f64 {
    v.clamp(0.0, 1.0)
}

/// The derivative of [`clip_unit`]: 1 inside `[0, 1]`, 0 outside.
pub(crate) fn unit_slope(v: f64) -> f64 {
    if (0.0..=1.0).contains(&v) { 1.0 } else { 0.0 }
}
