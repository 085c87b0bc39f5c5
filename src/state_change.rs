//! [`StateChange`]: a process model that learns the change of the state, `Δ = x' − x`,
//! and predicts `x' = x + Δ` (as PILCO, PETS and most models of time-stepped dynamics do:
//! the change is small and smooth where the next state is close to the identity).
//!
//! The input is `[x; a]` with `x` the first `D_y` components. For `[x; a] ~ N(μ, Σ)` and
//! the inner model's prediction `Δ ~ N(m, S)` with Jacobian `J = ∂m/∂μ`:
//!
//! ```text
//! E[x']   = μ_x + m
//! cov[x'] = Σ_xx + S + C + Cᵀ,   C = cov(x, Δ) = Σ_{x·} Jᵀ
//! ∂E[x']/∂μ = [I 0] + J
//! ```
//!
//! `C` is exact for a Gaussian input by Stein's lemma (`cov(z, f(z)) = Σ E[∇f(z)]ᵀ` and
//! `E[∇f(z)] = ∂E[f(z)]/∂μ`) when `J` is the exact gradient of the propagated mean (the
//! networks' [`MeanGradient::Exact`](crate::nn::MeanGradient::Exact), LWR's exact one);
//! with the paper's gradient it is that gradient's approximation. Where the inner model's
//! moments are themselves approximations (the networks' diagonal propagation), the sum
//! can have small negative eigenvalues; they are set to 0 (the nearest PSD matrix). For a
//! point input `C = 0` and the inner model is asked for a Jacobian only when the caller
//! wants one.
//!
//! Adjoint ([`ProcessModel::adjoint`]), for output sensitivities `(g, G)` and `Ĝ` the
//! PSD projection's adjoint of `G`: the inner model's adjoint of `(g, Ĝ)`, plus `g` on
//! `μ_x`, `Ĝ` on `Σ_xx`, `Ĝ J + Jᵀ Ĝ` on the rows `x` of `Σ` (through `C`), and the inner
//! model's [`jacobian_adjoint`](ProcessModel::jacobian_adjoint) of `2 Ĝ Σ_{x·}` (`J` moves
//! with the input too). It needs the inner model's adjoint, and a Jacobian that is the
//! exact derivative of its mean.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::model::{
    FitReport, LearningModel, MomentAdjoint, PointPrediction, Prediction, ProcessModel,
};

/// A model of `x' = x + Δ(x, a)` around an inner model of `Δ` (module docs).
#[derive(Debug, Clone)]
pub struct StateChange<M> {
    inner: M,
}

impl<M: ProcessModel> StateChange<M> {
    /// Wraps a model of the change `Δ`, whose input `[x; a]` starts with the state.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when the inner model's input is smaller than its
    /// output (the state must be part of the input).
    pub fn new(inner: M) -> Result<Self> {
        if inner.input_dim() < inner.output_dim() {
            return Err(Error::DimensionMismatch {
                what: "state-change model input (at least its output, the state)".into(),
                expected: inner.output_dim(),
                got: inner.input_dim(),
            });
        }
        Ok(StateChange { inner })
    }

    /// The model of `Δ`.
    pub fn inner(&self) -> &M {
        &self.inner
    }

    /// The model of `Δ`, mutably.
    pub fn inner_mut(&mut self) -> &mut M {
        &mut self.inner
    }

    /// Unwraps the model of `Δ`.
    pub fn into_inner(self) -> M {
        self.inner
    }
}

/// `y − x` for a sample `(x, y)` of a state-change model: the target its inner model learns.
///
/// # Errors
/// [`Error::DimensionMismatch`] when `x` is shorter than `y`.
pub(crate) fn change_target(x: &DVector<f64>, y: &DVector<f64>) -> Result<DVector<f64>> {
    if x.len() < y.len() {
        return Err(Error::DimensionMismatch {
            what: "state-change sample input (at least the state)".into(),
            expected: y.len(),
            got: x.len(),
        });
    }
    Ok(y - x.rows(0, y.len()))
}

impl<M: ProcessModel> ProcessModel for StateChange<M> {
    fn input_dim(&self) -> usize {
        self.inner.input_dim()
    }

    fn output_dim(&self) -> usize {
        self.inner.output_dim()
    }

    fn can_predict(&self) -> bool {
        self.inner.can_predict()
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        check_dim("state-change model input", self.input_dim(), x.dim())?;
        crate::gaussian::check_input("state-change model input", x)?;
        let dy = self.output_dim();
        let uncertain = x.structure() != CovStructure::Zero;
        let p = self.inner.predict(x, with_jacobian || uncertain)?;
        let mut mean = p.mean;
        mean += x.mean().rows(0, dy);
        let mut cov = p.cov;
        if uncertain {
            let j = inner_jacobian(p.jacobian.as_ref())?;
            cov = crate::gaussian::nearest_psd(combined_cov(x, cov, j));
        }
        let jacobian = if with_jacobian {
            p.jacobian.map(|mut j| {
                for i in 0..dy {
                    j[(i, i)] += 1.0;
                }
                j
            })
        } else {
            None
        };
        Ok(Prediction {
            mean,
            cov,
            jacobian,
        })
    }

    /// `x + Δ` through the inner model's point prediction, the Jacobian `[I 0] + J`.
    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        check_dim("state-change model input", self.input_dim(), x.len())?;
        crate::gaussian::check_point("state-change model input", x)?;
        let dy = self.output_dim();
        let mut p = self.inner.predict_point(x, with_jacobian)?;
        p.mean += x.rows(0, dy);
        if let Some(j) = p.jacobian.as_mut() {
            for i in 0..dy {
                j[(i, i)] += 1.0;
            }
        }
        Ok(p)
    }

    /// `x + Δ` through the inner model's means.
    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        for x in inputs {
            check_dim("state-change model input", self.input_dim(), x.len())?;
            crate::gaussian::check_point("state-change model input", x)?;
        }
        let dy = self.output_dim();
        let mut means = self.inner.predict_points(inputs)?;
        for (m, x) in means.iter_mut().zip(inputs) {
            *m += x.rows(0, dy);
        }
        Ok(means)
    }

    /// Points (the inputs of a chain on the models' means) through the inner model's
    /// batch; anything else one input at a time (an uncertain input needs the inner
    /// model's Jacobian).
    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        if !inputs.iter().all(|x| x.structure() == CovStructure::Zero) {
            return inputs.iter().map(|x| self.predict(x, false)).collect();
        }
        for x in inputs {
            check_dim("state-change model input", self.input_dim(), x.dim())?;
            crate::gaussian::check_input("state-change model input", x)?;
        }
        let dy = self.output_dim();
        let predictions = self.inner.predict_batch(inputs)?;
        Ok(predictions
            .into_iter()
            .zip(inputs)
            .map(|(mut p, x)| {
                p.mean += x.mean().rows(0, dy);
                p.jacobian = None;
                p
            })
            .collect())
    }

    fn has_adjoint(&self) -> bool {
        self.inner.has_adjoint()
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        check_dim("state-change model input", self.input_dim(), x.dim())?;
        let dy = self.output_dim();
        output.check("output sensitivities", dy)?;
        let g = crate::adjoint::symmetric(output.cov.clone());
        let p = self.inner.predict(x, true)?;
        let j = inner_jacobian(p.jacobian.as_ref())?;
        // A point's covariance is the inner one alone: no projection, no curvature term
        // (its weight `2 Ĝ Σ_x·` is zero).
        let uncertain = x.structure() != CovStructure::Zero;
        let seed = if uncertain {
            crate::adjoint::nearest_psd_adjoint(&combined_cov(x, p.cov, j), &g)
        } else {
            g
        };
        let inner_seed = MomentAdjoint {
            mean: output.mean.clone(),
            cov: seed.clone(),
        };
        let mut total = self.inner.adjoint(x, &inner_seed)?;
        if uncertain {
            let weight = &seed * x.cov().rows(0, dy) * 2.0;
            let curvature = self.inner.jacobian_adjoint(x, &weight)?;
            total.mean += curvature.mean;
            total.cov += curvature.cov;
        }
        add_state_terms(&mut total, &output.mean, &seed, j);
        Ok(total)
    }
}

/// The inner model's Jacobian, which an uncertain input needs.
fn inner_jacobian(j: Option<&DMatrix<f64>>) -> Result<&DMatrix<f64>> {
    j.ok_or_else(|| Error::state("state-change model", "the inner model returned no Jacobian"))
}

/// `S + Σ_xx + C + Cᵀ`, `C = Σ_{x·} Jᵀ`, symmetrised (before the PSD projection).
fn combined_cov(x: &Gaussian, inner_cov: DMatrix<f64>, j: &DMatrix<f64>) -> DMatrix<f64> {
    let dy = inner_cov.nrows();
    let c: DMatrix<f64> = x.cov().rows(0, dy) * j.transpose();
    let mut cov = inner_cov;
    cov += x.cov().view((0, 0), (dy, dy));
    cov += &c + c.transpose();
    (&cov + cov.transpose()) * 0.5
}

/// The sensitivities through `x` itself: `g` on `μ_x`, `Ĝ` on `Σ_xx` and, through `C`,
/// `Ĝ J` on the rows `x` of `Σ` (with its mirror on the columns).
fn add_state_terms(
    total: &mut MomentAdjoint,
    g: &DVector<f64>,
    seed: &DMatrix<f64>,
    j: &DMatrix<f64>,
) {
    let dy = g.len();
    let mut mean = total.mean.rows_mut(0, dy);
    mean += g;
    let mut block = total.cov.view_mut((0, 0), (dy, dy));
    block += seed;
    let gj = seed * j; // dy × dx
    let mut rows = total.cov.rows_mut(0, dy);
    rows += &gj;
    let mut cols = total.cov.columns_mut(0, dy);
    cols += gj.transpose();
}

impl<M: LearningModel> LearningModel for StateChange<M> {
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        check_dim("state-change sample output", self.output_dim(), y.len())?;
        check_dim("state-change sample input", self.input_dim(), x.len())?;
        self.inner.add_sample(x, &change_target(x, y)?)
    }

    fn fit(&mut self) -> Result<FitReport> {
        self.inner.fit()
    }

    fn num_samples(&self) -> usize {
        self.inner.num_samples()
    }
}
