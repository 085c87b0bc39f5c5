//! Locally weighted regression (LWR), the baseline model of the authors' earlier work, behind
//! the same [`ProcessModel`] / [`LearningModel`] traits as the network model.
//!
//! With stored samples `(x_n, y_n)`, `n = 1..N`, `x_n ∈ R^D`, and a Gaussian query
//! `x ~ N(μ, Σ)` with variances `σ²_d = Σ_dd` (docs/method.md §6):
//!
//! ```text
//! w_n(μ) = exp(−½ Σ_d (μ_d − x_nd)² / (c_n² + σ²_d))      the input variance widens each kernel
//! c_n    = clip(0.7 · min_{m≠n} ‖x_n − x_m‖, 0.01, 1e6)   per-sample widths from the nearest neighbour
//! β      = (X̃ᵀ W X̃ + λ I)⁻¹ X̃ᵀ W Y,   X̃ = [X, 1],  λ = 1e-4
//! E[y]   = [μ, 1]ᵀ β
//! cov[y] = s² Errᵀ W Err / max(1e-4, tr(W) (1 − D/N))  +  J Σ Jᵀ,   Err = Y − X̃ β,  J = ∂E[y]/∂μ
//! ```
//!
//! `s` is the noise scale, 1 unless calibrated ([`Lwr::set_noise_scale`]).
//!
//! The Jacobian is, by default, the local slope `J = β_{1..D}ᵀ` (the paper's gradient,
//! which ignores that the kernel weights move with `μ`); [`MeanGradient::Exact`] adds that
//! dependence: `∂E[y]/∂μ_d = β_dᵀ + [μ, 1]ᵀ A⁻¹ Σ_n (∂w_n/∂μ_d) x̃_n err_nᵀ`,
//! `∂w_n/∂μ_d = −w_n (μ_d − x_nd) / (c_n² + σ²_d)`. The input-variance term of the covariance
//! always uses the local slope, as the paper's formula does. With one sample there is no
//! neighbour; its width is the upper clip `1e6`.
//!
//! **Far-away queries.** When every weight underflows (the query is hundreds of kernel widths
//! from all data), the weights are rescaled by their largest exponent, i.e. the fit is the
//! limit dominated by the nearest kernels, instead of the paper's all-zero weights that would
//! predict 0 with no variance. This only changes queries whose raw weights are all below
//! `f64::MIN_POSITIVE`.
//!
//! **Cost.** A query costs `O(N D²)` (brute force over the samples, no neighbour search: the
//! weights of all samples enter the fit, so there is nothing to prune without changing the
//! result); adding a sample updates all nearest-neighbour distances in `O(N D)`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{all_positive, at_least};
use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use repr::LwrRepr;

mod epistemic;
mod fit;
mod moment_adjoint;
mod repr;
use crate::model::{LearningModel, MeanGradient, Prediction, ProcessModel};

/// The largest input or output dimension of an [`Lwr`] model (10⁴), checked before
/// anything is allocated (also for dimensions read from a file).
pub const MAX_DIM: usize = 10_000;

/// Settings of an [`Lwr`] model; the defaults are the authors' (docs/method.md §6).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LwrConfig {
    /// Kernel width as a multiple of the nearest-neighbour distance (0.7).
    pub width_gain: f64,
    /// Smallest kernel width (0.01).
    pub width_min: f64,
    /// Largest kernel width (1e6).
    pub width_max: f64,
    /// Ridge regularisation λ (1e-4).
    pub ridge: f64,
    /// Floor of the effective sample count in the variance denominator (1e-4).
    pub var_floor: f64,
    /// Samples needed before the model predicts (3, as the network model).
    pub min_samples: usize,
    /// Which Jacobian to return.
    pub gradient: MeanGradient,
}

impl Default for LwrConfig {
    fn default() -> Self {
        LwrConfig {
            width_gain: 0.7,
            width_min: 0.01,
            width_max: 1e6,
            ridge: 1e-4,
            var_floor: 1e-4,
            min_samples: 3,
            gradient: MeanGradient::Paper,
        }
    }
}

impl LwrConfig {
    /// Checks every value.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        all_positive(&[
            ("width_gain", self.width_gain),
            ("width_min", self.width_min),
            ("width_max", self.width_max),
            ("ridge", self.ridge),
            ("var_floor", self.var_floor),
        ])?;
        if self.width_min > self.width_max {
            return Err(Error::invalid(
                "width_min",
                format!("{} exceeds width_max {}", self.width_min, self.width_max),
            ));
        }
        at_least("min_samples", self.min_samples, 1)?;
        Ok(())
    }
}

/// A locally weighted regression model `R^D → R^{D_y}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "LwrRepr", into = "LwrRepr")]
pub struct Lwr {
    params: LwrConfig,
    input_dim: usize,
    output_dim: usize,
    /// `(D + 1) × N`: column `n` is `x̃_n = [x_n, 1]`.
    design: DMatrix<f64>,
    /// `D_y × N`: column `n` is `y_n`.
    targets: DMatrix<f64>,
    /// Distance of each sample to its nearest other sample (∞ for a lone sample).
    nearest: Vec<f64>,
    /// The factor `s` on the residual std-dev ([`Lwr::set_noise_scale`]).
    noise_scale: f64,
    /// Why the last fit failed, until one succeeds (not saved).
    fit_failure: Option<String>,
    /// The epistemic spread over the samples ([`Lwr::epistemic_point`]; not saved).
    spread: crate::density::SpreadCache,
}

/// The `format` tag of saved LWR models.
pub const LWR_FORMAT: &str = "nnddp.lwr-model.v1";

/// The weighted fit at one query: everything the prediction and its Jacobian need.
struct LocalFit {
    weights: Vec<f64>,
    /// The sample whose exponent rescaled the weights, when all of them underflowed.
    rescaled_by: Option<usize>,
    /// `X̃ᵀ W X̃ + λ I`, Cholesky-factored.
    gram: nalgebra::Cholesky<f64, nalgebra::Dyn>,
    /// `(D + 1) × D_y`.
    beta: DMatrix<f64>,
    /// `D_y × N` residuals `y_n − βᵀ x̃_n`.
    residuals: DMatrix<f64>,
}

impl Lwr {
    /// An empty model for `D → D_y`.
    ///
    /// # Errors
    /// Invalid parameters or a zero dimension.
    pub fn new(input_dim: usize, output_dim: usize, params: LwrConfig) -> Result<Self> {
        params.validate()?;
        if input_dim > MAX_DIM || output_dim > MAX_DIM {
            return Err(Error::invalid(
                "LWR dimensions",
                format!("{input_dim} → {output_dim}: at most {MAX_DIM} each"),
            ));
        }
        if input_dim == 0 || output_dim == 0 {
            return Err(Error::invalid(
                "dimensions",
                "input and output dimensions must be positive",
            ));
        }
        Ok(Lwr {
            params,
            input_dim,
            output_dim,
            design: DMatrix::zeros(input_dim + 1, 0),
            targets: DMatrix::zeros(output_dim, 0),
            nearest: Vec::new(),
            noise_scale: 1.0,
            fit_failure: None,
            spread: Default::default(),
        })
    }

    /// The factor `s` on the local residual std-dev in the predicted covariance (1 unless
    /// set by [`Lwr::set_noise_scale`]).
    pub fn noise_scale(&self) -> f64 {
        self.noise_scale
    }

    /// Sets the factor `s` on the local residual std-dev: the residual covariance is scaled
    /// by `s²`, the propagated input uncertainty is not (a calibration against held-out
    /// observations, such as [`crate::rl::Calibration`]).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `s` is finite and positive.
    pub fn set_noise_scale(&mut self, s: f64) -> Result<()> {
        crate::check::positive("noise_scale", s)?;
        self.noise_scale = s;
        Ok(())
    }

    /// The settings.
    pub fn params(&self) -> &LwrConfig {
        &self.params
    }

    /// The kernel width `c_n` of every stored sample.
    pub fn widths(&self) -> Vec<f64> {
        self.nearest.iter().map(|&d| self.width_of(d)).collect()
    }

    fn width_of(&self, nearest: f64) -> f64 {
        let p = &self.params;
        (p.width_gain * nearest).clamp(p.width_min, p.width_max)
    }

    /// Predicts with an explicit gradient kind (overriding the params).
    ///
    /// # Errors
    /// As [`ProcessModel::predict`].
    pub fn predict_with(&self, x: &Gaussian, gradient: Option<MeanGradient>) -> Result<Prediction> {
        self.check_query(x)?;
        let var = x.variances();
        let fit = self.local_fit(x.mean(), &var)?;
        let d = self.input_dim;
        let query = augmented(x.mean());
        let mean = fit.beta.tr_mul(&query).column(0).into_owned();
        let slope = fit.beta.rows(0, d).transpose();
        let trace_w: f64 = fit.weights.iter().sum();
        let n = self.num_samples() as f64;
        let denom = (trace_w * (1.0 - d as f64 / n)).max(self.params.var_floor);
        let mut weighted = fit.residuals.clone();
        for (mut col, &w) in weighted.column_iter_mut().zip(&fit.weights) {
            col *= w;
        }
        let residual_cov =
            (&weighted * fit.residuals.transpose()) * (self.noise_scale.powi(2) / denom);
        let input_term = &slope * x.cov() * slope.transpose();
        let cov = symmetric(residual_cov + input_term);
        let jacobian = gradient.map(|kind| match kind {
            MeanGradient::Paper => slope.clone(),
            MeanGradient::Exact => self.exact_jacobian(&fit, x.mean(), &var, &query),
        });
        Ok(Prediction {
            mean,
            cov,
            jacobian,
        })
    }

    /// The checks of a prediction: the input, and a model that can predict.
    fn check_query(&self, x: &Gaussian) -> Result<()> {
        check_dim("LWR input", self.input_dim, x.dim())?;
        crate::gaussian::check_input("LWR input", x)?;
        if let Some(failure) = &self.fit_failure {
            return Err(Error::state(
                "LWR model",
                format!(
                    "{} samples but no usable fit: its last fit failed ({failure})",
                    self.num_samples()
                ),
            ));
        }
        if !self.can_predict() {
            return Err(Error::NotEnoughSamples {
                what: "LWR prediction".into(),
                needed: self.params.min_samples,
                got: self.num_samples(),
            });
        }
        Ok(())
    }

    /// Weighted ridge fit at `mu` with input variances `var`.
    fn local_fit(&self, mu: &DVector<f64>, var: &DVector<f64>) -> Result<LocalFit> {
        let (weights, rescaled_by) = self.weights(mu, var);
        let d = self.input_dim;
        let mut weighted = self.design.clone();
        for (mut col, &w) in weighted.column_iter_mut().zip(&weights) {
            col *= w;
        }
        let mut gram = &weighted * self.design.transpose();
        for i in 0..=d {
            gram[(i, i)] += self.params.ridge;
        }
        let rhs = &weighted * self.targets.transpose();
        let chol = gram.cholesky().ok_or_else(|| Error::NonFinite {
            what: "LWR normal equations (inputs too large to square)".into(),
        })?;
        let beta = chol.solve(&rhs);
        let residuals = &self.targets - beta.tr_mul(&self.design);
        check_finite("LWR fit", beta.iter())?;
        Ok(LocalFit {
            weights,
            rescaled_by,
            gram: chol,
            beta,
            residuals,
        })
    }

    /// Kernel weights, rescaled by the largest exponent only if all of them underflow;
    /// with the index of that exponent when they were.
    fn weights(&self, mu: &DVector<f64>, var: &DVector<f64>) -> (Vec<f64>, Option<usize>) {
        let exponents: Vec<f64> = (0..self.design.ncols())
            .map(|i| self.exponent(mu, var, i))
            .collect();
        let weights: Vec<f64> = exponents.iter().map(|e| e.exp()).collect();
        if weights.iter().any(|&w| w >= f64::MIN_POSITIVE) {
            return (weights, None);
        }
        let top = (0..exponents.len())
            .max_by(|&a, &b| exponents[a].total_cmp(&exponents[b]))
            .expect("a model that predicts has samples");
        let shift = exponents[top];
        (
            exponents.iter().map(|e| (e - shift).exp()).collect(),
            Some(top),
        )
    }

    /// `e_n = −½ Σ_i (μ_i − x_ni)² / (c_n² + σ²_i)`, the log of sample `n`'s weight.
    fn exponent(&self, mu: &DVector<f64>, var: &DVector<f64>, n: usize) -> f64 {
        let x = self.design.column(n);
        let c2 = self.width_of(self.nearest[n]).powi(2);
        let sq: f64 = (0..self.input_dim)
            .map(|i| (mu[i] - x[i]).powi(2) / (c2 + var[i]))
            .sum();
        -0.5 * sq
    }

    fn exact_jacobian(
        &self,
        fit: &LocalFit,
        mu: &DVector<f64>,
        var: &DVector<f64>,
        query: &DVector<f64>,
    ) -> DMatrix<f64> {
        let (d, dy) = (self.input_dim, self.output_dim);
        let mut jac = fit.beta.rows(0, d).transpose();
        for dim in 0..d {
            // Σ_n (∂w_n/∂μ_d) x̃_n err_nᵀ, then A⁻¹ of it.
            let mut acc = DMatrix::zeros(d + 1, dy);
            for (k, (x, (&nearest, &w))) in self
                .design
                .column_iter()
                .zip(self.nearest.iter().zip(&fit.weights))
                .enumerate()
            {
                if w == 0.0 {
                    continue;
                }
                let c2 = self.width_of(nearest).powi(2);
                let dw = -w * (mu[dim] - x[dim]) / (c2 + var[dim]);
                acc.ger(dw, &x, &fit.residuals.column(k), 1.0);
            }
            let dbeta = fit.gram.solve(&acc);
            let column = dbeta.tr_mul(query);
            for r in 0..dy {
                jac[(r, dim)] += column[r];
            }
        }
        jac
    }

    /// Serialises the model (settings and samples) as JSON with a checksum; widths are
    /// recomputed on load.
    ///
    /// # Errors
    /// Serialisation failure (not expected).
    pub fn to_json(&self) -> Result<String> {
        crate::checksum::to_checked_json(self)
    }

    /// Loads a model written by [`Lwr::to_json`], validating it (and the checksum, when the
    /// text has one).
    ///
    /// # Errors
    /// [`Error::Serialization`] for malformed JSON, a checksum that does not match, or
    /// inconsistent contents.
    pub fn from_json(json: &str) -> Result<Self> {
        crate::checksum::from_checked_json(json)
    }

    /// Writes [`Lwr::to_json`] to a file.
    ///
    /// # Errors
    /// I/O failure.
    pub fn save(&self, path: impl AsRef<std::path::Path>) -> Result<()> {
        crate::fsio::write_atomic(path, self.to_json()?.as_bytes())
    }

    /// Reads a model from a file written by [`Lwr::save`].
    ///
    /// # Errors
    /// I/O failure or an invalid file.
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Self> {
        Self::from_json(&crate::fsio::read_bounded(
            path,
            crate::fsio::MAX_FILE_BYTES,
        )?)
    }
}

fn augmented(x: &DVector<f64>) -> DVector<f64> {
    let mut xt = DVector::from_element(x.len() + 1, 1.0);
    xt.rows_mut(0, x.len()).copy_from(x);
    xt
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

impl ProcessModel for Lwr {
    fn input_dim(&self) -> usize {
        self.input_dim
    }

    fn output_dim(&self) -> usize {
        self.output_dim
    }

    fn can_predict(&self) -> bool {
        self.num_samples() >= self.params.min_samples
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        self.predict_with(x, with_jacobian.then_some(self.params.gradient))
    }

    fn has_adjoint(&self) -> bool {
        true
    }

    fn adjoint(&self, x: &Gaussian, output: &crate::MomentAdjoint) -> Result<crate::MomentAdjoint> {
        self.moment_adjoint(x, output)
    }

    fn jacobian_adjoint(
        &self,
        x: &Gaussian,
        weight: &DMatrix<f64>,
    ) -> Result<crate::MomentAdjoint> {
        self.slope_adjoint(x, weight)
    }
}
