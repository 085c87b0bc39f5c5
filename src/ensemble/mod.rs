//! An ensemble of learned models: what the models do not know (epistemic uncertainty)
//! apart from the noise in the data (aleatoric).
//!
//! [`Ensemble`] holds `K` members `M_1 … M_K` of one kind, each with its own
//! initialisation and its own bootstrap of the data, and predicts their equal-weight
//! mixture. For a Gaussian input `x ~ N(μ, Σ)` member `k` predicts `(m_k, C_k)` (its mean
//! and covariance, Eq. 5-16 for a network); the mixture's exact moments are
//!
//! ```text
//! E[y]   = m̄ = (1/K) Σ_k m_k
//! cov[y] = A + E,   A = (1/K) Σ_k C_k                        (aleatoric: the members' own)
//!                   E = (1/K) Σ_k (m_k − m̄)(m_k − m̄)ᵀ        (epistemic: their disagreement)
//! ∂E[y]/∂μ = (1/K) Σ_k J_k
//! ```
//!
//! Where the data are dense the members agree and `E` vanishes; far from them each member
//! extrapolates in its own way and `E` grows (Lakshminarayanan et al. 2017; Chua et al.
//! 2018, PETS). The error network `ΔF` (Eq. 23) of a network member fits the residuals
//! where there is data: it is part of `A`, not of `E`.
//!
//! The reverse mode ([`ProcessModel::adjoint`]) follows from `dE = (1/K) Σ_k (dm_k (m_k −
//! m̄)ᵀ + (m_k − m̄) dm_kᵀ)` (the `dm̄` terms cancel as `Σ_k (m_k − m̄) = 0`): with the
//! output sensitivities `(g, G)`, member `k` gets `(g/K + (G + Gᵀ)(m_k − m̄)/K, G/K)`,
//! and the input sensitivities are the sum of the members' adjoints.
//!
//! **Bootstrap.** On-line, samples come one at a time, so each member takes each sample
//! `c ~ Poisson(1)` times ([`Bootstrap::Poisson`], Oza & Russell's on-line bagging: the
//! limit of a bootstrap of a growing data set), with `c` drawn from a generator seeded by
//! the ensemble's seed, the member and the sample's index, so that a resumed run draws the
//! same counts. A member that holds no sample yet takes the sample once whatever `c` is.
//! [`Bootstrap::Shared`] gives every member every sample (diversity from the
//! initialisations alone).
//!
//! **Priors.** Trained members extrapolate alike where the dynamics are smooth, so their
//! spread can stay small off the data; a [`Prior`] member adds a fixed random function
//! that the data must overrule (randomised prior functions), and the spread grows with
//! the distance from the data.
//!
//! **Training** fits the members one after the other, or on rayon's pool with the
//! `parallel` feature; each member's fit depends only on its own data and seed, so the
//! result is the same either way.

use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rand_distr::{Distribution, Poisson};
use serde::{Deserialize, Serialize};

mod epistemic;
mod prior;
mod repr;
pub use prior::Prior;

pub use crate::model::{EpistemicPoint, MeanAndSpread};

use crate::error::{Error, Result, check_dim};
use crate::gaussian::Gaussian;
use crate::model::{
    FitReport, FitStopReason, LearningModel, MomentAdjoint, PointPrediction, Prediction,
    ProcessModel,
};

/// How an [`Ensemble`]'s members share the samples (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Bootstrap {
    /// Each member takes each sample `Poisson(1)` times (on-line bagging).
    #[default]
    Poisson,
    /// Every member takes every sample once.
    Shared,
}

/// The mixture's prediction with its covariance split into its two parts
/// ([`Ensemble::predict_split`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SplitPrediction {
    /// The mixture's prediction: `cov = aleatoric + epistemic`.
    pub prediction: Prediction,
    /// `A`, the mean of the members' covariances.
    pub aleatoric: DMatrix<f64>,
    /// `E`, the covariance of the members' means.
    pub epistemic: DMatrix<f64>,
}

/// An ensemble of `K ≥ 2` learned models of one kind, predicting their mixture (see the
/// module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(
    try_from = "repr::EnsembleRepr<M>",
    bound(deserialize = "M: LearningModel + serde::Deserialize<'de>")
)]
pub struct Ensemble<M> {
    members: Vec<M>,
    bootstrap: Bootstrap,
    seed: u64,
    /// Samples added to the ensemble (each member holds its bootstrap's share of them).
    samples: usize,
}

/// The fewest members an ensemble has.
pub const MIN_MEMBERS: usize = 2;

impl<M: LearningModel> Ensemble<M> {
    /// An ensemble of `members` (fresh models, each with its own initialisation), sharing
    /// samples by `bootstrap` drawn from `seed`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for fewer than [`MIN_MEMBERS`] members or members that
    /// already hold samples; [`Error::DimensionMismatch`] for members of other dimensions
    /// than the first.
    pub fn new(members: Vec<M>, bootstrap: Bootstrap, seed: u64) -> Result<Self> {
        if members.len() < MIN_MEMBERS {
            return Err(Error::invalid(
                "ensemble",
                format!(
                    "{} members: needs at least {MIN_MEMBERS} to disagree",
                    members.len()
                ),
            ));
        }
        let (dx, dy) = (members[0].input_dim(), members[0].output_dim());
        for (k, m) in members.iter().enumerate() {
            check_dim(&format!("ensemble member {k} input"), dx, m.input_dim())?;
            check_dim(&format!("ensemble member {k} output"), dy, m.output_dim())?;
            if m.num_samples() > 0 {
                return Err(Error::invalid(
                    "ensemble",
                    format!("member {k} already holds samples; members start empty"),
                ));
            }
        }
        Ok(Ensemble {
            members,
            bootstrap,
            seed,
            samples: 0,
        })
    }

    /// The members.
    pub fn members(&self) -> &[M] {
        &self.members
    }

    /// The members, mutably (e.g. to set each one's noise scale). Adding samples to one
    /// directly bypasses the bootstrap.
    pub fn members_mut(&mut self) -> &mut [M] {
        &mut self.members
    }

    /// How the members share samples.
    pub fn bootstrap(&self) -> Bootstrap {
        self.bootstrap
    }

    /// The number of members `K`.
    pub fn len(&self) -> usize {
        self.members.len()
    }

    /// Always `false` (an ensemble has at least [`MIN_MEMBERS`] members).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// How often member `k` takes sample `index` (see the module docs).
    fn copies(&self, k: usize, index: usize) -> usize {
        if self.bootstrap == Bootstrap::Shared || self.members[k].num_samples() == 0 {
            return 1;
        }
        let stream = self.seed
            ^ (k as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15)
            ^ (index as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(stream);
        let poisson = Poisson::new(1.0).expect("a positive rate");
        poisson.sample(&mut rng) as usize
    }

    /// The mixture's prediction with its covariance split into the aleatoric and the
    /// epistemic part.
    ///
    /// # Errors
    /// As [`ProcessModel::predict`] of the members.
    pub fn predict_split(&self, x: &Gaussian, with_jacobian: bool) -> Result<SplitPrediction> {
        let preds = self
            .members
            .iter()
            .map(|m| m.predict(x, with_jacobian))
            .collect::<Result<Vec<_>>>()?;
        if with_jacobian {
            member_jacobians(preds.iter().map(|p| p.jacobian.as_ref()))?;
        }
        Ok(mixture(&preds))
    }
}

/// Every member's Jacobian, asked for; a member that gave none breaks its
/// [`ProcessModel`] contract, and that is an error, not a panic.
fn member_jacobians<'a>(
    jacobians: impl Iterator<Item = Option<&'a DMatrix<f64>>>,
) -> Result<Vec<&'a DMatrix<f64>>> {
    jacobians
        .enumerate()
        .map(|(k, j)| {
            j.ok_or_else(|| {
                Error::state(
                    "ensemble",
                    format!("member {k} gave no Jacobian when asked for one"),
                )
            })
        })
        .collect()
}

/// The mean of equally shaped vectors or matrices, summed in order.
fn mean_of<'a, R, C, S>(
    items: impl Iterator<Item = &'a nalgebra::Matrix<f64, R, C, S>>,
) -> nalgebra::OMatrix<f64, R, C>
where
    R: nalgebra::Dim + 'a,
    C: nalgebra::Dim + 'a,
    S: nalgebra::Storage<f64, R, C> + 'a,
    nalgebra::DefaultAllocator: nalgebra::allocator::Allocator<R, C>,
{
    let mut count = 0usize;
    let mut sum: Option<nalgebra::OMatrix<f64, R, C>> = None;
    for m in items {
        count += 1;
        sum = Some(match sum {
            None => m.clone_owned(),
            Some(s) => s + m,
        });
    }
    sum.expect("an ensemble has members") / count as f64
}

/// The mixture of the members' predictions (module docs).
fn mixture(preds: &[Prediction]) -> SplitPrediction {
    let k = preds.len() as f64;
    let mean = mean_of(preds.iter().map(|p| &p.mean));
    let aleatoric = mean_of(preds.iter().map(|p| &p.cov));
    let n = mean.len();
    let mut epistemic = DMatrix::zeros(n, n);
    for p in preds {
        let d = &p.mean - &mean;
        epistemic.ger(1.0 / k, &d, &d, 1.0);
    }
    // The members' mean Jacobian when every member gave one.
    let jacobian = preds
        .iter()
        .map(|p| p.jacobian.as_ref())
        .collect::<Option<Vec<_>>>()
        .map(|js| mean_of(js.into_iter()));
    SplitPrediction {
        prediction: Prediction {
            mean,
            cov: &aleatoric + &epistemic,
            jacobian,
        },
        aleatoric,
        epistemic,
    }
}

impl<M: LearningModel> ProcessModel for Ensemble<M> {
    fn input_dim(&self) -> usize {
        self.members[0].input_dim()
    }

    fn output_dim(&self) -> usize {
        self.members[0].output_dim()
    }

    fn can_predict(&self) -> bool {
        self.members.iter().all(ProcessModel::can_predict)
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        Ok(self.predict_split(x, with_jacobian)?.prediction)
    }

    /// Each member's batch, mixed input by input.
    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        let batches = self
            .members
            .iter()
            .map(|m| m.predict_batch(inputs))
            .collect::<Result<Vec<_>>>()?;
        Ok((0..inputs.len())
            .map(|i| {
                let preds: Vec<Prediction> = batches.iter().map(|b| b[i].clone()).collect();
                mixture(&preds).prediction
            })
            .collect())
    }

    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let points = self
            .members
            .iter()
            .map(|m| m.predict_point(x, with_jacobian))
            .collect::<Result<Vec<_>>>()?;
        let jacobian = if with_jacobian {
            let js = member_jacobians(points.iter().map(|p| p.jacobian.as_ref()))?;
            Some(mean_of(js.into_iter()))
        } else {
            None
        };
        Ok(PointPrediction {
            mean: mean_of(points.iter().map(|p| &p.mean)),
            jacobian,
        })
    }

    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let batches = self
            .members
            .iter()
            .map(|m| m.predict_points(inputs))
            .collect::<Result<Vec<_>>>()?;
        Ok((0..inputs.len())
            .map(|i| mean_of(batches.iter().map(|b| &b[i])))
            .collect())
    }

    fn has_adjoint(&self) -> bool {
        self.members.iter().all(ProcessModel::has_adjoint)
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        output.check("ensemble output sensitivities", self.output_dim())?;
        let means = self
            .members
            .iter()
            .map(|m| m.predict(x, false).map(|p| p.mean))
            .collect::<Result<Vec<_>>>()?;
        let k = means.len() as f64;
        let mbar = mean_of(means.iter());
        let sym = &output.cov + output.cov.transpose();
        let mut total = MomentAdjoint::zeros(x.dim());
        for (member, m) in self.members.iter().zip(&means) {
            let share = MomentAdjoint {
                mean: (&output.mean + &sym * (m - &mbar)) / k,
                cov: &output.cov / k,
            };
            let a = member.adjoint(x, &share)?;
            total.mean += a.mean;
            total.cov += a.cov;
        }
        Ok(total)
    }

    /// The mean of the members' (the Jacobian is the mean of theirs).
    fn jacobian_adjoint(&self, x: &Gaussian, weight: &DMatrix<f64>) -> Result<MomentAdjoint> {
        let k = self.members.len() as f64;
        let mut total = MomentAdjoint::zeros(x.dim());
        for member in &self.members {
            let a = member.jacobian_adjoint(x, weight)?;
            total.mean += a.mean / k;
            total.cov += a.cov / k;
        }
        Ok(total)
    }
}

impl<M: LearningModel> LearningModel for Ensemble<M> {
    /// Adds the sample to each member by the bootstrap (module docs), checked for its
    /// dimensions and finiteness before any member takes it.
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()> {
        crate::error::check_sample(self.input_dim(), self.output_dim(), x, y)?;
        let index = self.samples;
        let copies: Vec<usize> = (0..self.members.len())
            .map(|k| self.copies(k, index))
            .collect();
        for (member, c) in self.members.iter_mut().zip(copies) {
            for _ in 0..c {
                member.add_sample(x, y)?;
            }
        }
        self.samples += 1;
        Ok(())
    }

    /// Fits every member (on rayon's pool with the `parallel` feature); the report sums
    /// their updates and averages their losses, its stop the worst of theirs.
    fn fit(&mut self) -> Result<FitReport> {
        let start = std::time::Instant::now();
        let reports = fit_members(&mut self.members)?;
        let k = reports.len() as f64;
        let error_losses: Vec<f64> = reports.iter().filter_map(|r| r.error_loss).collect();
        Ok(FitReport {
            samples: self.samples,
            updates: reports.iter().map(|r| r.updates).sum(),
            final_loss: reports.iter().map(|r| r.final_loss).sum::<f64>() / k,
            stop: reports
                .iter()
                .fold(FitStopReason::ClosedForm, |s, r| s.worst(r.stop)),
            seconds: start.elapsed().as_secs_f64(),
            error_loss: (!error_losses.is_empty())
                .then(|| error_losses.iter().sum::<f64>() / error_losses.len() as f64),
        })
    }

    fn num_samples(&self) -> usize {
        self.samples
    }
}

#[cfg(feature = "parallel")]
fn fit_members<M: LearningModel>(members: &mut [M]) -> Result<Vec<FitReport>> {
    use rayon::prelude::*;
    members.par_iter_mut().map(LearningModel::fit).collect()
}

#[cfg(not(feature = "parallel"))]
fn fit_members<M: LearningModel>(members: &mut [M]) -> Result<Vec<FitReport>> {
    members.iter_mut().map(LearningModel::fit).collect()
}
