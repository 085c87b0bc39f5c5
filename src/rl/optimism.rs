//! Optimism in the face of what the models do not know: hallucinated control
//! (Curi, Berkenkamp & Krause 2020, H-UCRL), for any horizon and any reward scale.
//!
//! A model that knows what it does not know (an [`Ensemble`](crate::Ensemble)) predicts at
//! a point `z = [x; a]` the members' mean `m̄(z)` and their spread `σ(z)` per output
//! dimension. The planner is given, besides the action `a`, a hallucinated input
//! `η ∈ [−1, 1]^{D_y}` per stage and plans on the optimistic model
//!
//! ```text
//! x' = m̄(z) + β σ(z) ∘ η,     ∂x'/∂z = ∂m̄/∂z + β diag(η) ∂σ/∂z,   ∂x'/∂η = β diag(σ(z))
//! ```
//!
//! maximising the task's own return over `(a, η)` jointly: the best outcome the models
//! cannot rule out at `β` standard deviations of their disagreement. Where the data are
//! dense `σ ≈ 0` and the planner cannot hallucinate, so the optimism fades as data fill in;
//! where they are thin it plans into the unknown whenever the unknown could pay. Nothing
//! here is in the reward's units: multiplying the reward by `c > 0` multiplies every
//! plan's value by `c` and leaves the best `(a, η)` where it was. Only the action part of a
//! plan is executed and logged.
//!
//! With a Gaussian input (a chain that propagates covariances) the spread is taken at the
//! input's mean and the covariance is the model's own; the point form above is exact for
//! chains on the models' means ([`crate::ddp::Chain::with_mean_propagation`]). Models
//! without an epistemic spread (a single network, LWR, a user's model) are planned on as
//! they are.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{Interval, in_range};
use crate::error::{Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{PointPrediction, Prediction, ProcessModel};
use crate::rl::online_model::OnlineModel;
use crate::task::{ActionBounds, Reward};

/// Settings of hallucinated optimism (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Optimism {
    /// `β`: how many standard deviations of the members' disagreement the planner may
    /// hallucinate (1).
    pub beta: f64,
}

impl Default for Optimism {
    fn default() -> Self {
        Optimism { beta: 1.0 }
    }
}

impl Optimism {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`crate::Error::InvalidParameter`] for `β` outside `(0, 10]`.
    pub fn validate(&self) -> Result<()> {
        in_range("optimism.beta", self.beta, Interval::open_closed(0.0, 10.0))
    }
}

/// The bounds of `[a; η]`: the action's, then `[−1, 1]` for each of `outputs`.
pub(crate) fn hallucinated_bounds(bounds: &ActionBounds, outputs: usize) -> Result<ActionBounds> {
    let lower = bounds
        .lower()
        .iter()
        .copied()
        .chain(std::iter::repeat_n(-1.0, outputs));
    let upper = bounds
        .upper()
        .iter()
        .copied()
        .chain(std::iter::repeat_n(1.0, outputs));
    ActionBounds::new(
        DVector::from_iterator(bounds.dim() + outputs, lower),
        DVector::from_iterator(bounds.dim() + outputs, upper),
    )
}

/// A process model on `[x; a; η]`: `view`'s mean plus `β σ ∘ η`, with `σ` the members'
/// spread of `model` at `[x; a]` (module docs).
pub(crate) struct Hallucinated<'a, M> {
    /// The model as the planner sees it on `[x; a]` (a state change, angles on the circle).
    pub(crate) view: M,
    /// The learner's model behind `view`, which reports the spread.
    pub(crate) model: &'a OnlineModel,
    /// `β`.
    pub(crate) beta: f64,
    /// How `view` is made of `model` when that is simple (the model itself, or a state
    /// change without angles): the view's mean of a batch then comes from the same pass
    /// as the spread, the same values bit for bit; `None` otherwise.
    pub(crate) shortcut: Option<Shortcut>,
}

/// How a view's mean follows from its model's (see [`Hallucinated::shortcut`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shortcut {
    /// The view is the model.
    Plain,
    /// The view is `x + Δ` around the model of the change `Δ`.
    Change,
}

impl<M: ProcessModel> Hallucinated<'_, M> {
    /// `[x; a]` and `η` of an input.
    fn split(&self, z: &DVector<f64>) -> Result<(DVector<f64>, DVector<f64>)> {
        let (inner, outputs) = (self.view.input_dim(), self.view.output_dim());
        check_dim("hallucinated model input", inner + outputs, z.len())?;
        Ok((
            z.rows(0, inner).into_owned(),
            z.rows(inner, outputs).into_owned(),
        ))
    }

    /// The spread `σ` and `∂σ/∂[x; a]` at `x` (zero for a model without one).
    fn spread(&self, x: &DVector<f64>, jac: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>)> {
        let outputs = self.view.output_dim();
        match self.model.epistemic() {
            Some(e) => {
                let p = e.epistemic_point(x, jac)?;
                Ok((p.std, p.std_jacobian))
            }
            None => Ok((
                DVector::zeros(outputs),
                jac.then(|| DMatrix::zeros(outputs, x.len())),
            )),
        }
    }

    /// `β σ ∘ η` and, on request, its Jacobian over `[x; a; η]` added to `inner` (over
    /// `[x; a]`).
    fn optimistic(
        &self,
        x: &DVector<f64>,
        eta: &DVector<f64>,
        inner: Option<DMatrix<f64>>,
    ) -> Result<(DVector<f64>, Option<DMatrix<f64>>)> {
        let (std, dstd) = self.spread(x, inner.is_some())?;
        let shift = std.component_mul(eta) * self.beta;
        let jacobian = inner.map(|j| {
            let (rows, cols) = (j.nrows(), j.ncols());
            let mut out = DMatrix::zeros(rows, cols + rows);
            let dstd = dstd.expect("asked with the Jacobian");
            for r in 0..rows {
                for c in 0..cols {
                    out[(r, c)] = j[(r, c)] + self.beta * eta[r] * dstd[(r, c)];
                }
                out[(r, cols + r)] = self.beta * std[r];
            }
            out
        });
        Ok((shift, jacobian))
    }
}

impl<M: ProcessModel> ProcessModel for Hallucinated<'_, M> {
    fn input_dim(&self) -> usize {
        self.view.input_dim() + self.view.output_dim()
    }

    fn output_dim(&self) -> usize {
        self.view.output_dim()
    }

    fn can_predict(&self) -> bool {
        self.view.can_predict()
    }

    /// The view's prediction for the `[x; a]` marginal, its mean moved by `β σ(μ) ∘ E[η]`.
    fn predict(&self, z: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        let inner = self.view.input_dim();
        let marginal = Gaussian::new(
            z.mean().rows(0, inner).into_owned(),
            z.cov().view((0, 0), (inner, inner)).into_owned(),
        )?;
        let (x, eta) = self.split(z.mean())?;
        let p = self.view.predict(&marginal, with_jacobian)?;
        let (shift, jacobian) = self.optimistic(&x, &eta, p.jacobian)?;
        Ok(Prediction {
            mean: p.mean + shift,
            cov: p.cov,
            jacobian,
        })
    }

    fn predict_point(&self, z: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let (x, eta) = self.split(z)?;
        let p = self.view.predict_point(&x, with_jacobian)?;
        let (shift, jacobian) = self.optimistic(&x, &eta, p.jacobian)?;
        Ok(PointPrediction {
            mean: p.mean + shift,
            jacobian,
        })
    }

    /// Through the view's and the members' batches.
    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let (xs, etas): (Vec<_>, Vec<_>) = inputs
            .iter()
            .map(|z| self.split(z))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .unzip();
        let (means, stds): (Vec<_>, Vec<_>) = match (
            self.shortcut,
            self.model.epistemic().map(|e| e.epistemic_points(&xs)),
        ) {
            (Some(shortcut), Some(points)) => {
                let dy = self.view.output_dim();
                points?
                    .into_iter()
                    .zip(&xs)
                    .map(|((mut m, s), x)| {
                        if shortcut == Shortcut::Change {
                            m += x.rows(0, dy);
                        }
                        (m, s)
                    })
                    .unzip()
            }
            (None, Some(points)) => {
                let stds = points?.into_iter().map(|(_, s)| s).collect();
                (self.view.predict_points(&xs)?, stds)
            }
            (_, None) => return self.view.predict_points(&xs),
        };
        Ok(means
            .into_iter()
            .zip(stds)
            .zip(etas)
            .map(|((m, s), e)| m + s.component_mul(&e) * self.beta)
            .collect())
    }
}

/// A stage reward on `[x; a]` read on `[x; a; η]` (the hallucinated inputs earn nothing).
pub(crate) struct PaddedReward<'a> {
    pub(crate) inner: &'a dyn Reward,
    pub(crate) extra: usize,
}

impl PaddedReward<'_> {
    fn head(&self, z: &DVector<f64>) -> Result<DVector<f64>> {
        check_dim("hallucinated stage reward input", self.dim(), z.len())?;
        Ok(z.rows(0, self.inner.dim()).into_owned())
    }
}

impl Reward for PaddedReward<'_> {
    fn dim(&self) -> usize {
        self.inner.dim() + self.extra
    }

    fn value(&self, z: &DVector<f64>) -> Result<f64> {
        self.inner.value(&self.head(z)?)
    }

    fn gradient(&self, z: &DVector<f64>) -> Result<DVector<f64>> {
        let g = self.inner.gradient(&self.head(z)?)?;
        let mut out = DVector::zeros(self.dim());
        out.rows_mut(0, g.len()).copy_from(&g);
        Ok(out)
    }

    fn hessian(&self, z: &DVector<f64>) -> Result<DMatrix<f64>> {
        let h = self.inner.hessian(&self.head(z)?)?;
        let mut out = DMatrix::zeros(self.dim(), self.dim());
        out.view_mut((0, 0), (h.nrows(), h.ncols())).copy_from(&h);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LearningModel;
    use crate::rl::ModelKind;

    /// A trained 3-member ensemble of `[x; a] ↦ x'` (2 + 1 → 2).
    fn trained() -> OnlineModel {
        let mut p = crate::nn::NnConfig::default().with_hidden(&[8, 8]);
        p.train.max_updates = 200;
        let kind = ModelKind::Ensemble {
            members: 3,
            params: Box::new(p),
            prior: 1.0,
        };
        let mut m = kind.build(3, 2, 5).unwrap();
        for i in 0..30 {
            let t = f64::from(i) / 10.0 - 1.5;
            let x = DVector::from_vec(vec![t, (3.0 * t).sin(), 0.5 - t * t]);
            let y = DVector::from_vec(vec![x[0] + 0.1 * x[2], x[1].cos()]);
            m.add_sample(&x, &y).unwrap();
        }
        m.fit().unwrap();
        m
    }

    #[test]
    fn hallucinated_jacobian_and_batch_match_the_point_prediction() {
        let model = trained();
        let h = Hallucinated {
            view: &model,
            model: &model,
            beta: 1.5,
            shortcut: None,
        };
        let fast = Hallucinated {
            view: &model,
            model: &model,
            beta: 1.5,
            shortcut: Some(Shortcut::Plain),
        };
        let z = DVector::from_vec(vec![0.4, -0.3, 0.2, 0.7, -0.6]);
        let p = h.predict_point(&z, true).unwrap();
        let j = p.jacobian.unwrap();
        let step = 1e-6;
        for c in 0..5 {
            let mut d = DVector::zeros(5);
            d[c] = step;
            let at = |y: DVector<f64>| h.predict_point(&y, false).unwrap().mean;
            let fd = (at(&z + &d) - at(&z - &d)) / (2.0 * step);
            assert!(
                (fd - j.column(c)).amax() < 1e-6 * (1.0 + j.amax()),
                "column {c}"
            );
        }
        let batch = h.predict_points(&[z.clone(), z.clone()]).unwrap();
        assert!((&batch[0] - &p.mean).amax() < 1e-12);
        assert_eq!(fast.predict_points(&[z.clone(), z.clone()]).unwrap(), batch);
        // At η = 0 it is the model itself; σ > 0 moves it.
        let mut zero = z.clone();
        zero.rows_mut(3, 2).fill(0.0);
        let plain = model
            .predict_point(&zero.rows(0, 3).into_owned(), false)
            .unwrap();
        assert_eq!(h.predict_point(&zero, false).unwrap().mean, plain.mean);
        assert!((&p.mean - plain.mean).amax() > 0.0);
        assert!(h.predict_point(&DVector::zeros(3), false).is_err());
    }

    #[test]
    fn bounds_and_padded_rewards_cover_the_hallucinated_inputs() {
        let b = ActionBounds::from_pairs(&[(-2.0, 3.0)]).unwrap();
        let hb = hallucinated_bounds(&b, 2).unwrap();
        assert_eq!(hb.lower().as_slice(), &[-2.0, -1.0, -1.0]);
        assert_eq!(hb.upper().as_slice(), &[3.0, 1.0, 1.0]);
        let inner = crate::task::QuadraticReward::target(
            DVector::from_vec(vec![1.0, 0.0]),
            &DVector::from_vec(vec![1.0, 2.0]),
        )
        .unwrap();
        let r = PaddedReward {
            inner: &inner,
            extra: 2,
        };
        let z = DVector::from_vec(vec![0.5, 0.3, 9.0, -9.0]);
        assert_eq!(
            r.value(&z).unwrap(),
            inner.value(&z.rows(0, 2).into_owned()).unwrap()
        );
        assert_eq!(r.gradient(&z).unwrap().rows(2, 2).amax(), 0.0);
        assert_eq!(r.hessian(&z).unwrap().shape(), (4, 4));
        assert!(r.value(&DVector::zeros(2)).is_err());
        assert!(Optimism { beta: 0.0 }.validate().is_err());
        assert!(Optimism::default().validate().is_ok());
    }
}
#[cfg(test)]
mod frontier {
    use super::*;
    use crate::LearningModel;
    use crate::rl::ModelKind;
    use crate::task::StepTask;
    use rand::{RngExt, SeedableRng};

    /// The first step at which full force and full optimism (`a = 1`, `η = 1`) reach the
    /// mountain car's goal from the valley in the hallucinated model, within 80 steps,
    /// after one episode of random forces.
    fn steps_to_goal_in_imagination(prior: f64, beta: f64) -> Option<usize> {
        let params = crate::nn::NnConfig {
            linear_ridge: None,
            ..crate::nn::NnConfig::default().with_hidden(&[32, 32])
        };
        let kind = ModelKind::Ensemble {
            members: 5,
            params: Box::new(params),
            prior,
        };
        let mut m = kind.build(3, 2, 1).unwrap();
        let mut car = crate::control::MountainCar::gymnasium();
        let mut x = car.reset(0).unwrap();
        let mut rng = rand::rngs::Xoshiro256PlusPlus::seed_from_u64(0);
        for _ in 0..999 {
            let u: f64 = rng.random_range(-1.0..1.0);
            let s = car.step(&DVector::from_vec(vec![u])).unwrap();
            let input = DVector::from_vec(vec![x[0], x[1], u]);
            m.add_sample(&input, &(&s.state - &x)).unwrap();
            x = s.state;
        }
        m.fit().unwrap();
        let view = crate::StateChange::new(&m).unwrap();
        let h = Hallucinated {
            view: &view,
            model: &m,
            beta,
            shortcut: None,
        };
        let mut s = DVector::from_vec(vec![-0.5, 0.0]);
        (0..80).find(|_| {
            let z = DVector::from_vec(vec![s[0], s[1], 1.0, 1.0, 1.0]);
            s = h.predict_point(&z, false).unwrap().mean;
            s[0] >= crate::control::mountain_car::GOAL_POSITION
        })
    }

    #[test]
    fn a_prior_lets_optimism_imagine_what_lies_past_the_data() {
        // Trained members alone agree off the data: no optimistic plan reaches the goal.
        assert_eq!(steps_to_goal_in_imagination(0.0, 2.0), None);
        // With priors that the data must overrule they disagree there, and one does.
        let steps = steps_to_goal_in_imagination(1.0, 2.0);
        assert!(steps.is_some_and(|t| t > 20), "{steps:?}");
    }
}
