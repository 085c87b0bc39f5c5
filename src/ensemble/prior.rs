//! Randomised prior functions (Osband, Aslanides & Cassirer 2018): a member that must
//! overrule a fixed random function with data, so that members disagree where there are
//! no data.
//!
//! [`Prior`] wraps a learned model `M` with a fixed random ReLU network `P` and predicts
//!
//! ```text
//! f(x) = g(x) + p(x),   p(x) = s · σ_y ∘ P((x − m_x) / σ_x) / σ_P
//! ```
//!
//! where `g` is `M` trained on the residuals `y − p(x)`. The frame `(m_x, σ_x, σ_y, σ_P)`
//! is set once, at the first fit, from the samples seen so far (their means and
//! standard deviations, and `σ_P` the standard deviation of `P` over them), and frozen, so
//! every residual is taken against the same `p`. `s` is the prior's scale in standard
//! deviations of the targets: nothing is in the units of a task's reward. Where the data
//! are dense `g` cancels `p`; far from them each member keeps its own `p`, which a ReLU
//! network extrapolates linearly, and the ensemble's spread grows with the distance.
//!
//! For a Gaussian input the prior's moments are propagated like a network's (Eq. 5-16,
//! diagonal mode) and added to the model's; the cross-covariance of `g` and `p` is left
//! out (the point form, on which the means' chains plan, is exact). There is no adjoint.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{FitReport, LearningModel, PointPrediction, Prediction, ProcessModel};
use crate::nn::{Init, MeanGradient, Mlp, Propagation};

/// Where the prior lives: fixed at the first fit (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Frame {
    x_mean: DVector<f64>,
    x_std: DVector<f64>,
    /// `s σ_y / σ_P` per output.
    out_scale: DVector<f64>,
}

/// A learned model with a randomised prior function (module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prior<M> {
    model: M,
    net: Mlp,
    scale: f64,
    frame: Option<Frame>,
    pending: Vec<(DVector<f64>, DVector<f64>)>,
}

/// The smallest standard deviation a frame divides by (a constant input or target).
const MIN_STD: f64 = 1e-9;

fn mean_std(values: &[&DVector<f64>]) -> (DVector<f64>, DVector<f64>) {
    let n = values.len() as f64;
    let mean = values
        .iter()
        .fold(DVector::zeros(values[0].len()), |a, v| a + *v)
        / n;
    let var = values.iter().fold(DVector::zeros(mean.len()), |a, v| {
        a + (*v - &mean).map(|d| d * d)
    }) / n;
    (mean, var.map(|v| v.sqrt().max(MIN_STD)))
}

impl<M: LearningModel> Prior<M> {
    /// Wraps a fresh `model` with a random prior network of `hidden` widths drawn from
    /// `seed`, at `scale` standard deviations of the targets (0: no prior, the model as it
    /// is).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a negative or non-finite scale, a model that holds
    /// samples, or invalid widths.
    pub fn new(model: M, hidden: &[usize], scale: f64, seed: u64) -> Result<Self> {
        crate::check::non_negative("prior scale", scale)?;
        if model.num_samples() > 0 {
            return Err(Error::invalid("prior", "the model must start empty"));
        }
        let mut sizes = vec![model.input_dim()];
        sizes.extend_from_slice(hidden);
        sizes.push(model.output_dim());
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
        let net = Mlp::random(&sizes, Init::MEAN_NET, &mut rng)?;
        Ok(Prior {
            model,
            net,
            scale,
            frame: None,
            pending: Vec::new(),
        })
    }

    /// The learned part `g`.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The learned part, mutably (e.g. its noise scale).
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// The prior's scale `s`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Freezes the frame on the pending samples and hands them to the model as residuals.
    fn freeze(&mut self) -> Result<()> {
        let xs: Vec<&DVector<f64>> = self.pending.iter().map(|(x, _)| x).collect();
        let ys: Vec<&DVector<f64>> = self.pending.iter().map(|(_, y)| y).collect();
        let (x_mean, x_std) = mean_std(&xs);
        let (_, y_std) = mean_std(&ys);
        let raw: Vec<DVector<f64>> = xs
            .iter()
            .map(|x| self.net.forward(&(*x - &x_mean).component_div(&x_std)))
            .collect::<Result<_>>()?;
        let (_, p_std) = mean_std(&raw.iter().collect::<Vec<_>>());
        let out_scale = y_std.component_div(&p_std) * self.scale;
        self.frame = Some(Frame {
            x_mean,
            x_std,
            out_scale,
        });
        for (x, y) in std::mem::take(&mut self.pending) {
            let p = self.prior_point(&x, false)?.0;
            self.model.add_sample(&x, &(y - p))?;
        }
        Ok(())
    }

    /// `p(x)` and on request `∂p/∂x` (zero before the frame is set or without a prior).
    fn prior_point(
        &self,
        x: &DVector<f64>,
        jac: bool,
    ) -> Result<(DVector<f64>, Option<DMatrix<f64>>)> {
        let dy = self.model.output_dim();
        let Some(f) = self.frame.as_ref().filter(|_| self.scale > 0.0) else {
            return Ok((DVector::zeros(dy), jac.then(|| DMatrix::zeros(dy, x.len()))));
        };
        let z = (x - &f.x_mean).component_div(&f.x_std);
        let out = self.net.propagate(
            &Gaussian::point(z)?,
            Propagation::Diagonal,
            jac.then_some(MeanGradient::Exact),
        )?;
        let mean = out.mean.component_mul(&f.out_scale);
        let jacobian = out
            .jacobian
            .map(|j| DMatrix::from_fn(dy, x.len(), |r, c| f.out_scale[r] * j[(r, c)] / f.x_std[c]));
        Ok((mean, jacobian))
    }

    /// `p` at several points in one pass through the network (`None` without a frame or
    /// a prior: zero).
    fn prior_points(&self, inputs: &[DVector<f64>]) -> Result<Option<Vec<DVector<f64>>>> {
        let Some(f) = self.frame.as_ref().filter(|_| self.scale > 0.0) else {
            return Ok(None);
        };
        for x in inputs {
            check_dim("prior input", f.x_mean.len(), x.len())?;
        }
        let z = DMatrix::from_fn(f.x_mean.len(), inputs.len(), |r, c| {
            (inputs[c][r] - f.x_mean[r]) / f.x_std[r]
        });
        let out = self.net.forward_batch(&z)?;
        Ok(Some(
            out.column_iter()
                .map(|c| c.component_mul(&f.out_scale))
                .collect(),
        ))
    }

    /// The prior's moments for a Gaussian input (module docs).
    fn prior_moments(&self, x: &Gaussian, jac: bool) -> Result<Prediction> {
        let dy = self.model.output_dim();
        let Some(f) = self.frame.as_ref().filter(|_| self.scale > 0.0) else {
            return Ok(Prediction {
                mean: DVector::zeros(dy),
                cov: DMatrix::zeros(dy, dy),
                jacobian: jac.then(|| DMatrix::zeros(dy, x.dim())),
            });
        };
        let inv = f.x_std.map(|s| 1.0 / s);
        let z = Gaussian::new(
            (x.mean() - &f.x_mean).component_mul(&inv),
            DMatrix::from_fn(x.dim(), x.dim(), |r, c| x.cov()[(r, c)] * inv[r] * inv[c]),
        )?;
        let out = self.net.propagate(
            &z,
            Propagation::Diagonal,
            jac.then_some(MeanGradient::Exact),
        )?;
        let s = &f.out_scale;
        Ok(Prediction {
            mean: out.mean.component_mul(s),
            cov: DMatrix::from_fn(dy, dy, |r, c| out.cov[(r, c)] * s[r] * s[c]),
            jacobian: out
                .jacobian
                .map(|j| DMatrix::from_fn(dy, x.dim(), |r, c| s[r] * j[(r, c)] * inv[c])),
        })
    }
}

impl<M: LearningModel> ProcessModel for Prior<M> {
    fn input_dim(&self) -> usize {
        self.model.input_dim()
    }

    fn output_dim(&self) -> usize {
        self.model.output_dim()
    }

    fn can_predict(&self) -> bool {
        self.frame.is_some() && self.model.can_predict()
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        let mut p = self.model.predict(x, with_jacobian)?;
        let q = self.prior_moments(x, with_jacobian)?;
        p.mean += q.mean;
        p.cov += q.cov;
        if let (Some(j), Some(k)) = (p.jacobian.as_mut(), q.jacobian) {
            *j += k;
        }
        Ok(p)
    }

    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let mut p = self.model.predict_point(x, with_jacobian)?;
        let (mean, jac) = self.prior_point(x, with_jacobian)?;
        p.mean += mean;
        if let (Some(j), Some(k)) = (p.jacobian.as_mut(), jac) {
            *j += k;
        }
        Ok(p)
    }

    /// The model's batch and the prior's in one pass.
    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let means = self.model.predict_points(inputs)?;
        Ok(match self.prior_points(inputs)? {
            Some(prior) => means.into_iter().zip(prior).map(|(m, p)| m + p).collect(),
            None => means,
        })
    }

    /// The model's batch; the prior's in one pass when every input is a point (so that
    /// the means are those of [`Self::predict_points`], bit for bit), else input by input.
    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        let mut preds = self.model.predict_batch(inputs)?;
        if inputs
            .iter()
            .all(|x| x.structure() == crate::CovStructure::Zero)
        {
            let points: Vec<DVector<f64>> = inputs.iter().map(|x| x.mean().clone()).collect();
            if let Some(prior) = self.prior_points(&points)? {
                for (p, q) in preds.iter_mut().zip(prior) {
                    p.mean += q;
                }
            }
            return Ok(preds);
        }
        for (p, x) in preds.iter_mut().zip(inputs) {
            let q = self.prior_moments(x, false)?;
            p.mean += q.mean;
            p.cov += q.cov;
        }
        Ok(preds)
    }
}

impl<M: LearningModel> LearningModel for Prior<M> {
    /// Before the first fit the sample waits (the frame is not set yet); after it, the
    /// model takes the residual `y − p(x)`.
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        crate::error::check_sample(self.input_dim(), self.output_dim(), x, y)?;
        if self.frame.is_none() {
            self.pending.push((x.clone(), y.clone()));
            return Ok(());
        }
        let p = self.prior_point(x, false)?.0;
        self.model.add_sample(x, &(y - p))
    }

    /// Sets the frame on the samples so far at the first call, then fits the model.
    fn fit(&mut self) -> Result<FitReport> {
        if self.frame.is_none() {
            if self.pending.is_empty() {
                return Err(Error::NotEnoughSamples {
                    what: "prior model fit".into(),
                    needed: 1,
                    got: 0,
                });
            }
            self.freeze()?;
        }
        self.model.fit()
    }

    fn num_samples(&self) -> usize {
        self.model.num_samples() + self.pending.len()
    }
}
