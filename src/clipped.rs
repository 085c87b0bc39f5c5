//! [`Clipped`]: a process model whose outputs are clipped to the range its states can
//! take (amounts that cannot be negative, a position between two walls).
//!
//! A learned model's Gaussian prediction puts mass where the state cannot be: a network
//! that extrapolates beyond its data predicts a negative amount poured, and a reward that
//! is steep there (the pouring task's `−100 (t − a)²` for too little) rates an uncertain
//! plan far below anything that can happen. The clipped output `z = min(h, max(l, y))` is
//! what the true state would be: the mass beyond a bound collapses onto it. For one output
//! `y ~ N(m, s)`, `σ = √s`, `α = (l − m)/σ`, `β = (h − m)/σ`, `P = Φ(β) − Φ(α)` (the mass
//! inside), and any reference `c` (the code takes `c = clamp(m, l, h)`, so that nothing
//! cancels when the mass sits on a bound):
//!
//! ```text
//! E[z] − c   = (l − c) Φ(α) + (h − c)(1 − Φ(β)) + (m − c) P + σ (φ(α) − φ(β))
//! E[(z−c)²]  = (l − c)² Φ(α) + (h − c)²(1 − Φ(β)) + ((m − c)² + s) P
//!              + 2 (m − c) σ (φ(α) − φ(β)) + s (α φ(α) − β φ(β))
//! var[z]     = E[(z−c)²] − (E[z] − c)²
//! ∂E[z]/∂m = P                    ∂E[z]/∂s = (φ(α) − φ(β)) / (2σ)
//! ∂var/∂m  = 2σ (φ(α) − φ(β)) + 2 P (m − E[z])
//! ∂var/∂s  = P + ((l − E[z]) φ(α) − (h − E[z]) φ(β)) / σ
//! ∂P/∂m    = (φ(α) − φ(β)) / σ    ∂P/∂s    = (α φ(α) − β φ(β)) / (2s)
//! ```
//!
//! (the derivatives by Price's theorem, `∂E[f]/∂m = E[f′]`, `∂E[f]/∂s = ½ E[f″]`). For
//! outputs `i ≠ j` of `y ~ N(m, S)` the covariance is taken to first order in the
//! correlation, `cov[z_i, z_j] = P_i P_j S_ij` (exact when either output is unbounded, by
//! Stein's lemma `cov(z_i, y_j) = P_i S_ij`); with `var[z_i] ≥ P_i² S_ii` (Cacoullos'
//! inequality) the covariance `D S D + diag(var[z_i] − P_i² S_ii)`, `D = diag(P)`, is
//! positive semi-definite. Unbounded outputs pass through unchanged, bit for bit.
//!
//! The Jacobian `∂E[z]/∂μ` is `P_i J_i + ∂E[z_i]/∂s_i · ∂S_ii/∂μ`, the second term from the
//! inner model's adjoint (without one, the mean path `P_i J_i` only). Adjoint
//! ([`ProcessModel::adjoint`]): for output sensitivities `(g', G')` the inner model's
//! adjoint of `(g, G)` with `G_ij = G'_ij P_i P_j` (`i ≠ j`) and, with
//! `w_i = 2 Σ_{j≠i} G'_ij S_ij P_j`,
//! `g_i = g'_i P_i + G'_ii ∂var_i/∂m + w_i ∂P_i/∂m`,
//! `G_ii = g'_i ∂E[z_i]/∂s + G'_ii ∂var_i/∂s + w_i ∂P_i/∂s`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{MomentAdjoint, PointPrediction, Prediction, ProcessModel};
use crate::rectified::normal_upper_tail;

mod moments;
use moments::{ClipMoments, clip_moments};

/// The range `lower ≤ x ≤ upper` a state can take; either bound of a component may be
/// infinite (unbounded on that side).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateRange {
    lower: DVector<f64>,
    upper: DVector<f64>,
}

impl StateRange {
    /// A range from its corners.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for corners of different lengths;
    /// [`Error::InvalidParameter`] for a NaN bound, `lower_i ≥ upper_i`, `lower_i = +∞` or
    /// `upper_i = −∞`.
    pub fn new(lower: DVector<f64>, upper: DVector<f64>) -> Result<Self> {
        check_dim("upper corner of the state range", lower.len(), upper.len())?;
        for i in 0..lower.len() {
            let (l, h) = (lower[i], upper[i]);
            let ordered = l.partial_cmp(&h) == Some(std::cmp::Ordering::Less);
            if !ordered || l == f64::INFINITY || h == f64::NEG_INFINITY {
                return Err(Error::invalid(
                    "state range",
                    format!("component {i}: lower {l} must be below upper {h}"),
                ));
            }
        }
        Ok(StateRange { lower, upper })
    }

    /// `x_i ≥ 0` for every component of a `dim`-dimensional state.
    pub fn non_negative(dim: usize) -> Self {
        StateRange {
            lower: DVector::zeros(dim),
            upper: DVector::from_element(dim, f64::INFINITY),
        }
    }

    /// The dimension of the state.
    pub fn dim(&self) -> usize {
        self.lower.len()
    }

    /// The lower corner.
    pub fn lower(&self) -> &DVector<f64> {
        &self.lower
    }

    /// The upper corner.
    pub fn upper(&self) -> &DVector<f64> {
        &self.upper
    }

    /// Whether component `i` is bounded on either side.
    fn bounded(&self, i: usize) -> bool {
        self.lower[i].is_finite() || self.upper[i].is_finite()
    }
}

/// A model whose outputs are clipped to a [`StateRange`] (module docs).
#[derive(Debug, Clone)]
pub struct Clipped<M> {
    inner: M,
    range: StateRange,
}

impl<M: ProcessModel> Clipped<M> {
    /// Wraps `inner`, whose outputs lie in `range`.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when the range is not of the output's dimension.
    pub fn new(inner: M, range: StateRange) -> Result<Self> {
        check_dim(
            "state range of a clipped model",
            inner.output_dim(),
            range.dim(),
        )?;
        Ok(Clipped { inner, range })
    }

    /// The wrapped model.
    pub fn inner(&self) -> &M {
        &self.inner
    }

    /// The range of the outputs.
    pub fn range(&self) -> &StateRange {
        &self.range
    }

    /// The moments of every output (identity moments where unbounded).
    fn moments(&self, p: &Prediction) -> Vec<ClipMoments> {
        (0..p.mean.len())
            .map(|i| {
                let (m, s) = (p.mean[i], p.cov[(i, i)].max(0.0));
                if self.range.bounded(i) {
                    clip_moments(m, s, self.range.lower[i], self.range.upper[i])
                } else {
                    ClipMoments::unbounded(m, s)
                }
            })
            .collect()
    }

    /// The clipped prediction of `p` (without its Jacobian).
    fn clip(&self, p: &Prediction, c: &[ClipMoments]) -> Prediction {
        let n = p.mean.len();
        let mean = DVector::from_fn(n, |i, _| c[i].mean);
        let cov = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                c[i].var
            } else {
                c[i].inside * c[j].inside * p.cov[(i, j)]
            }
        });
        Prediction {
            mean,
            cov,
            jacobian: None,
        }
    }

    /// `∂E[z]/∂μ` from the inner prediction's Jacobian and, where the inner model has an
    /// adjoint, the path through its variances.
    fn jacobian(
        &self,
        x: &Gaussian,
        inner: &DMatrix<f64>,
        c: &[ClipMoments],
    ) -> Result<DMatrix<f64>> {
        let mut j = inner.clone();
        let dy = c.len();
        for (i, ci) in c.iter().enumerate() {
            j.row_mut(i).scale_mut(ci.inside);
            if ci.dmean_ds != 0.0 && self.inner.has_adjoint() {
                let mut cov = DMatrix::zeros(dy, dy);
                cov[(i, i)] = ci.dmean_ds;
                let output = MomentAdjoint {
                    mean: DVector::zeros(dy),
                    cov,
                };
                let path = self.inner.adjoint(x, &output)?.mean;
                let mut row = j.row_mut(i);
                row += path.transpose();
            }
        }
        Ok(j)
    }
}

impl<M: ProcessModel> ProcessModel for Clipped<M> {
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
        let p = self.inner.predict(x, with_jacobian)?;
        check_dim("clipped model output", self.range.dim(), p.mean.len())?;
        let c = self.moments(&p);
        let mut out = self.clip(&p, &c);
        if let Some(inner) = &p.jacobian {
            out.jacobian = Some(self.jacobian(x, inner, &c)?);
        }
        Ok(out)
    }

    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        self.inner
            .predict_batch(inputs)?
            .iter()
            .map(|p| {
                check_dim("clipped model output", self.range.dim(), p.mean.len())?;
                Ok(self.clip(p, &self.moments(p)))
            })
            .collect()
    }

    /// [`Self::predict`] of the point: the clip needs the prediction's covariance.
    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let p = self.predict(&Gaussian::point(x.clone())?, with_jacobian)?;
        Ok(PointPrediction {
            mean: p.mean,
            jacobian: p.jacobian,
        })
    }

    fn has_adjoint(&self) -> bool {
        self.inner.has_adjoint()
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        let dy = self.output_dim();
        output.check("adjoint of the clipped output", dy)?;
        let p = self.inner.predict(x, false)?;
        check_dim("clipped model output", dy, p.mean.len())?;
        let c = self.moments(&p);
        let (gp, big_gp) = (&output.mean, &output.cov);
        let mut mean = DVector::zeros(dy);
        let mut cov = DMatrix::zeros(dy, dy);
        for i in 0..dy {
            let w: f64 = (0..dy)
                .filter(|&j| j != i)
                .map(|j| 2.0 * big_gp[(i, j)] * p.cov[(i, j)] * c[j].inside)
                .sum();
            let ci = &c[i];
            mean[i] = gp[i] * ci.inside + big_gp[(i, i)] * ci.dvar_dm + w * ci.dinside_dm;
            cov[(i, i)] = gp[i] * ci.dmean_ds + big_gp[(i, i)] * ci.dvar_ds + w * ci.dinside_ds;
            for j in (0..dy).filter(|&j| j != i) {
                cov[(i, j)] = big_gp[(i, j)] * ci.inside * c[j].inside;
            }
        }
        self.inner.adjoint(x, &MomentAdjoint { mean, cov })
    }
}

/// `Φ(u)` and `φ(u)` of a standardised bound (`±∞` allowed: `(0, 0)` below, `(1, 0)` above).
fn normal_at(u: f64) -> (f64, f64) {
    if u.is_infinite() {
        return (if u > 0.0 { 1.0 } else { 0.0 }, 0.0);
    }
    let density = (-0.5 * u * u).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (normal_upper_tail(-u), density)
}
