//! The [`ProcessModel`] trait: what the planner needs from a learned dynamics model.
//!
//! A process model maps an input `x ∈ R^{D_x}` (for the planner: the state and the action of
//! one process, concatenated) to an output `y ∈ R^{D_y}` (the next state). Given a Gaussian
//! input `x ~ N(μ, Σ)` it returns
//!
//! * the output mean `E[y]`,
//! * the output covariance `cov[y]` (a full `D_y × D_y` matrix: propagated input
//!   uncertainty plus the model's own prediction error, `Q(μ)` in the paper's Eq. 5-8),
//! * on request, the Jacobian `∂E[y]/∂μ`, a `D_y × D_x` matrix (Eq. 17-22). Note that the
//!   authors' code returns the transpose; nnddp always uses rows = outputs.
//!
//! Models that can also report how their moments move with the input's moments implement
//! [`ProcessModel::adjoint`]: given the sensitivity of a scalar `J` to the output moments,
//! `(∂J/∂E[y], ∂J/∂cov[y])`, it returns `(∂J/∂μ, ∂J/∂Σ)` (reverse mode through the
//! propagation, the total derivative that [`crate::ddp::Chain::total_gradient`] chains
//! through a plan). Matrix sensitivities are symmetric: `dJ = ⟨G, dΣ⟩ = Σ_ij G_ij dΣ_ij`
//! for every symmetric perturbation `dΣ`.
//!
//! Models that learn on-line also implement [`LearningModel`]: samples are added one at a
//! time and [`LearningModel::fit`] re-trains warm-started from the current parameters.
//! Both the neural-network model ([`crate::nn::NnModel`]) and the LWR baseline implement
//! these traits, so the planner can use either, or a user's analytic model, unchanged.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::gaussian::Gaussian;

pub(crate) mod contract;
mod differenced;
pub(crate) use differenced::differenced_weight_adjoint;

/// The prediction of a process model for a Gaussian input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// `E[y]`, length `D_y`.
    pub mean: DVector<f64>,
    /// `cov[y]`, `D_y × D_y`, symmetric positive semi-definite.
    pub cov: DMatrix<f64>,
    /// `∂E[y]/∂μ`, `D_y × D_x`, when it was requested.
    pub jacobian: Option<DMatrix<f64>>,
}

/// The prediction of a process model for a point input (zero covariance) without its
/// covariance: all that a chain propagating means only needs
/// ([`ProcessModel::predict_point`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PointPrediction {
    /// `E[y]`, length `D_y`.
    pub mean: DVector<f64>,
    /// `∂E[y]/∂x`, `D_y × D_x`, when it was requested.
    pub jacobian: Option<DMatrix<f64>>,
}

/// Sensitivities of a scalar to the moments of a Gaussian: `∂J/∂mean` and the symmetric
/// `∂J/∂cov` (see the module docs for the convention).
#[derive(Debug, Clone, PartialEq)]
pub struct MomentAdjoint {
    /// `∂J/∂mean`.
    pub mean: DVector<f64>,
    /// `∂J/∂cov`, symmetric.
    pub cov: DMatrix<f64>,
}

impl MomentAdjoint {
    /// Zero sensitivities for a Gaussian of dimension `n`.
    pub fn zeros(n: usize) -> Self {
        MomentAdjoint {
            mean: DVector::zeros(n),
            cov: DMatrix::zeros(n, n),
        }
    }

    /// Checks the shapes against dimension `n` and that every entry is finite.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) or
    /// [`Error::NonFinite`](crate::Error::NonFinite) naming `what`.
    pub fn check(&self, what: &str, n: usize) -> Result<()> {
        crate::error::check_dim(&format!("{what} (mean)"), n, self.mean.len())?;
        crate::error::check_dim(&format!("{what} (covariance rows)"), n, self.cov.nrows())?;
        crate::error::check_dim(&format!("{what} (covariance columns)"), n, self.cov.ncols())?;
        crate::error::check_finite(what, self.mean.iter().chain(self.cov.iter()))
    }
}

/// The error of a model without [`ProcessModel::adjoint`].
pub(crate) fn no_adjoint(model: &str) -> crate::Error {
    crate::Error::invalid(
        "gradient",
        format!(
            "{model} does not report the sensitivities of its moments \
             (ProcessModel::adjoint); use the mean-path or the differenced gradient"
        ),
    )
}

/// A model of one process `y = F(x) + ξ(x)` that can predict for a Gaussian input.
///
/// Models are `Send + Sync`: planners may evaluate them from several threads at once
/// (feature `parallel`), and learners run in parallel trials.
pub trait ProcessModel: Send + Sync {
    /// The input dimension `D_x`.
    fn input_dim(&self) -> usize;

    /// The output dimension `D_y`.
    fn output_dim(&self) -> usize;

    /// Whether the model can predict yet (e.g. it has seen enough samples).
    ///
    /// The planner replaces actions by random ones while a downstream model cannot predict,
    /// as the paper does for its first episodes.
    fn can_predict(&self) -> bool;

    /// Predicts the output distribution for `x`, with `∂E[y]/∂μ` when `with_jacobian`.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) when `x.dim() !=
    /// input_dim()`, [`Error::NotEnoughSamples`](crate::Error::NotEnoughSamples) when the
    /// model cannot predict yet.
    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction>;

    /// The predictions (without Jacobians) of several inputs, in order: what a planner
    /// evaluating a population calls. By default one [`Self::predict`] per input; models
    /// with batch kernels override it (the networks: matrix-matrix products through the
    /// layers) and must return the same as one call per input, to rounding.
    ///
    /// # Errors
    /// As [`Self::predict`]: the error of the first input that fails.
    fn predict_batch(&self, inputs: &[Gaussian]) -> Result<Vec<Prediction>> {
        inputs.iter().map(|x| self.predict(x, false)).collect()
    }

    /// The mean (and on request the Jacobian) of the prediction at a point `x`, without
    /// its covariance: what a chain on the models' means calls
    /// ([`Chain::with_mean_propagation`](crate::ddp::Chain::with_mean_propagation), the
    /// receding-horizon planners' default). By default [`Self::predict`] of the point with
    /// the covariance dropped; models override it to skip the covariance's work (the
    /// networks: the error network) and must return the same mean and Jacobian as
    /// [`Self::predict`], bit for bit.
    ///
    /// # Errors
    /// As [`Self::predict`].
    fn predict_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<PointPrediction> {
        let p = self.predict(&Gaussian::point(x.clone())?, with_jacobian)?;
        Ok(PointPrediction {
            mean: p.mean,
            jacobian: p.jacobian,
        })
    }

    /// The means of [`Self::predict_batch`] at several points, in order, without their
    /// covariances: what a chain on the models' means calls for a population. By default
    /// [`Self::predict_batch`] of the points, the covariances dropped; models override it
    /// to skip the covariances' work and must return the same means as
    /// [`Self::predict_batch`], bit for bit.
    ///
    /// # Errors
    /// As [`Self::predict_batch`].
    fn predict_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<DVector<f64>>> {
        let points = inputs
            .iter()
            .map(|x| Gaussian::point(x.clone()))
            .collect::<Result<Vec<_>>>()?;
        Ok(self
            .predict_batch(&points)?
            .into_iter()
            .map(|p| p.mean)
            .collect())
    }

    /// Whether [`Self::adjoint`] is implemented (by default it is not).
    fn has_adjoint(&self) -> bool {
        false
    }

    /// Reverse mode through [`Self::predict`]: from the sensitivities of a scalar `J` to the
    /// output moments, `output = (∂J/∂E[y], ∂J/∂cov[y])`, the sensitivities to the input's
    /// `(μ, Σ)`, every path included (the covariance's dependence on `μ`, the mean's on `Σ`).
    /// Implement it together with [`Self::has_adjoint`].
    ///
    /// # Errors
    /// By default [`Error::InvalidParameter`](crate::Error::InvalidParameter) (not
    /// supported); otherwise as [`Self::predict`], and output sensitivities of the wrong
    /// shape.
    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        let _ = (x, output);
        Err(no_adjoint("this model"))
    }

    /// The sensitivities to `(μ, Σ)` of `⟨M, ∂E[y]/∂μ⟩ = Σ_rc M_rc ∂E[y_r]/∂μ_c` for a
    /// `D_y × D_x` weight `M`: what a model built on this one needs when its covariance holds
    /// this one's Jacobian (a state-change model's `cov(x, Δ) = Σ Jᵀ`, Stein's lemma).
    ///
    /// By default, central differences of [`Self::adjoint`] along the singular directions
    /// of `M` (`⟨M, J⟩ = Σ_k σ_k u_kᵀ J v_k`, so `2 rank(M)` adjoints, step `1e-4 √(v_kᵀ Σ
    /// v_k)` or `1e-6` for a point input): valid for a model whose reported Jacobian is the
    /// exact derivative of its mean, accurate to about `1e-8` relative. Models override it
    /// with a closed form where they have one.
    ///
    /// # Errors
    /// As [`Self::adjoint`]; a weight of the wrong shape.
    fn jacobian_adjoint(&self, x: &Gaussian, weight: &DMatrix<f64>) -> Result<MomentAdjoint> {
        differenced::differenced_jacobian_adjoint(self, x, weight)
    }
}

/// What a model does not know at a point input, per output dimension: its mean and the
/// standard deviation of that mean ([`crate::Ensemble::epistemic_point`]: the members'
/// disagreement; [`crate::lwr::Lwr::epistemic_point`] and the networks': the spread of a
/// local mean given the data's density, [`crate::density`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EpistemicPoint {
    /// The mixture's mean `m̄`.
    pub mean: DVector<f64>,
    /// `σ_j`, the standard deviation of the mean `m̄_j` (an ensemble's: `√E_jj`, the
    /// members' standard deviation about `m̄_j`).
    pub std: DVector<f64>,
    /// `∂m̄/∂x` (`D_y × D_x`), when requested.
    pub mean_jacobian: Option<DMatrix<f64>>,
    /// `∂σ/∂x` (`D_y × D_x`), when requested (an ensemble's row `j`:
    /// `Σ_k (m_kj − m̄_j)(J_kj − J̄_j) / (K σ_j)`, zero where `σ_j = 0`).
    pub std_jacobian: Option<DMatrix<f64>>,
}

/// A model's mean `m̄` and its spread `σ` at one point (e.g.
/// [`crate::Ensemble::epistemic_points`]).
pub type MeanAndSpread = (DVector<f64>, DVector<f64>);

/// A model that knows what it does not know: at a point input, its mean and the standard
/// deviation of that mean, per output ([`EpistemicPoint`]): what optimistic planning
/// ([`crate::rl::Optimism`]) pushes into and the episode log reports.
///
/// The library's learned models implement it: an [`crate::Ensemble`] by its members'
/// disagreement, [`crate::lwr::Lwr`] and [`crate::nn::NnModel`] by the spread of a local
/// mean of their samples ([`crate::density`]). A user's model offers it to the on-line
/// loop through [`crate::rl::OnlineCapabilities::epistemic`].
pub trait Epistemic: ProcessModel {
    /// The mean and its spread at a point, with their Jacobians on request.
    ///
    /// # Errors
    /// As [`ProcessModel::predict_point`].
    fn epistemic_point(&self, x: &DVector<f64>, with_jacobian: bool) -> Result<EpistemicPoint>;

    /// The mean and its spread at several points, without Jacobians (as
    /// [`Self::epistemic_point`] at each).
    ///
    /// # Errors
    /// As [`ProcessModel::predict_points`].
    fn epistemic_points(&self, inputs: &[DVector<f64>]) -> Result<Vec<MeanAndSpread>>;
}

/// Which Jacobian `∂E[y]/∂μ` a model reports for a Gaussian input (its default is the
/// model's own: the networks' is [`MeanGradient::Exact`], LWR's the paper's).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MeanGradient {
    /// The total derivative of the mean: for a network including the path through the
    /// hidden units' variances, for LWR including the motion of the kernel weights.
    Exact,
    /// The paper's: for a network Eq. 19-22 (the variances held constant), for LWR the
    /// local slope of the weighted fit.
    #[serde(alias = "LocalSlope")]
    Paper,
}

/// Why a fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FitStopReason {
    /// A convergence criterion was met (for the networks:
    /// [`StopRule::Plateau`](crate::nn::StopRule::Plateau)).
    Converged,
    /// The authors' early stop fired: the loss was flat in absolute terms
    /// ([`StopRule::LossSpread`](crate::nn::StopRule::LossSpread)), which need not mean
    /// converged.
    LossFlat,
    /// The update limit was reached first.
    UpdateLimit,
    /// Fitted in closed form (e.g. LWR stores its samples), nothing iterative.
    ClosedForm,
}

/// What a call to [`LearningModel::fit`] did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Number of samples the model was fitted on.
    pub samples: usize,
    /// Parameter updates performed, over all the model's parts (0 in closed form).
    pub updates: usize,
    /// Training loss of the mean model at the end (model-specific; `NaN`-free).
    pub final_loss: f64,
    /// Why the fit ended; for a model of several parts, the worst of them
    /// (`UpdateLimit` before `LossFlat` before `Converged`).
    pub stop: FitStopReason,
    /// Wall-clock seconds of the fit.
    pub seconds: f64,
    /// The error model's final loss (the network model's `ΔF` on Eq. 23), if it has one.
    pub error_loss: Option<f64>,
}

impl FitReport {
    /// Whether the fit ended on a convergence criterion or in closed form.
    pub fn converged(&self) -> bool {
        matches!(
            self.stop,
            FitStopReason::Converged | FitStopReason::ClosedForm
        )
    }
}

impl FitStopReason {
    /// The worse of two reasons (for a model of several parts).
    pub fn worst(self, other: FitStopReason) -> FitStopReason {
        let rank = |r: FitStopReason| match r {
            FitStopReason::ClosedForm => 0,
            FitStopReason::Converged => 1,
            FitStopReason::LossFlat => 2,
            FitStopReason::UpdateLimit => 3,
        };
        if rank(other) > rank(self) {
            other
        } else {
            self
        }
    }
}

/// The noise scale of a model or prediction saved before calibration existed (serde's
/// default for the `noise_scale` fields).
pub(crate) fn unit_noise_scale() -> f64 {
    1.0
}

/// A process model that learns incrementally from samples.
pub trait LearningModel: ProcessModel {
    /// Adds one sample `(x, y)`; does not re-fit.
    ///
    /// # Errors
    /// Wrong dimensions or non-finite values give typed errors and leave the model unchanged.
    fn add_sample(&mut self, x: &DVector<f64>, y: &DVector<f64>) -> Result<()>;

    /// Re-fits on all samples, warm-started from the current parameters.
    ///
    /// # Errors
    /// [`Error::NotEnoughSamples`](crate::Error::NotEnoughSamples) when there is no data.
    fn fit(&mut self) -> Result<FitReport>;

    /// The number of samples stored.
    fn num_samples(&self) -> usize;
}

/// The batch, point and adjoint methods of a [`ProcessModel`] that wraps another (`$s => inner expression`).
macro_rules! forward_adjoint {
    ($s:ident => $inner:expr) => {
        fn predict_batch(
            &$s,
            inputs: &[$crate::Gaussian],
        ) -> $crate::Result<Vec<$crate::Prediction>> {
            $inner.predict_batch(inputs)
        }
        fn predict_point(
            &$s,
            x: &nalgebra::DVector<f64>,
            with_jacobian: bool,
        ) -> $crate::Result<$crate::PointPrediction> {
            $inner.predict_point(x, with_jacobian)
        }
        fn predict_points(
            &$s,
            inputs: &[nalgebra::DVector<f64>],
        ) -> $crate::Result<Vec<nalgebra::DVector<f64>>> {
            $inner.predict_points(inputs)
        }
        fn has_adjoint(&$s) -> bool {
            $inner.has_adjoint()
        }
        fn adjoint(
            &$s,
            x: &$crate::Gaussian,
            output: &$crate::MomentAdjoint,
        ) -> $crate::Result<$crate::MomentAdjoint> {
            $inner.adjoint(x, output)
        }
        fn jacobian_adjoint(
            &$s,
            x: &$crate::Gaussian,
            weight: &nalgebra::DMatrix<f64>,
        ) -> $crate::Result<$crate::MomentAdjoint> {
            $inner.jacobian_adjoint(x, weight)
        }
    };
}
pub(crate) use forward_adjoint;

/// Forwards [`ProcessModel`] through a smart pointer or reference.
macro_rules! forward_process_model {
    ($($ptr:ty),*) => {$(
        impl<M: ProcessModel + ?Sized> ProcessModel for $ptr {
            fn input_dim(&self) -> usize {
                (**self).input_dim()
            }
            fn output_dim(&self) -> usize {
                (**self).output_dim()
            }
            fn can_predict(&self) -> bool {
                (**self).can_predict()
            }
            fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
                (**self).predict(x, with_jacobian)
            }
            forward_adjoint!(self => (**self));
        }
    )*};
}

forward_process_model!(Box<M>, std::sync::Arc<M>, &M);
