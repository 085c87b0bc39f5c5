//! Process models given by the user rather than learned: a linear-Gaussian model (exact) and
//! a function with its Jacobian (propagated by linearisation).
//!
//! [`LinearModel`]: `y = A x + b + ξ`, `ξ ~ N(0, Q)`. For `x ~ N(μ, Σ)` the output is exactly
//! `N(A μ + b, A Σ Aᵀ + Q)` and `∂E[y]/∂μ = A`, which makes linear-Gaussian chains with
//! quadratic rewards solvable in closed form (the planner's reference problem).
//!
//! [`FnModel`]: `y = f(x) + ξ`, propagated by the first-order expansion
//! `E[y] ≈ f(μ)`, `cov[y] ≈ J Σ Jᵀ + Q` with `J = ∂f/∂x (μ)`, the extended-Kalman-filter rule.
//!
//! Both report the sensitivities of their moments ([`ProcessModel::adjoint`]): for output
//! sensitivities `(g, G)`, the linear model's are exactly `(Aᵀ g, Aᵀ G A)`; the function
//! model's are `(Jᵀ g + ∇_μ⟨2 G J Σ, J(μ)⟩, Jᵀ G J)`, where the curvature term is the
//! central difference of the Jacobian you gave (step `1e-5 · max(1, |μ_i|)`), since the
//! model has no second derivatives of `f`.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use crate::model::{MomentAdjoint, Prediction, ProcessModel};

/// `y = A x + b + ξ`, `ξ ~ N(0, Q)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearModel {
    a: DMatrix<f64>,
    b: DVector<f64>,
    noise: DMatrix<f64>,
}

impl LinearModel {
    /// A noiseless linear model.
    ///
    /// # Errors
    /// `b` does not match the rows of `A`, or non-finite entries.
    pub fn new(a: DMatrix<f64>, b: DVector<f64>) -> Result<Self> {
        let n = a.nrows();
        Self::with_noise(a, b, DMatrix::zeros(n, n))
    }

    /// A linear model with output noise covariance `Q`.
    ///
    /// # Errors
    /// Mismatched shapes, non-finite entries, or a `Q` that is not symmetric PSD.
    pub fn with_noise(a: DMatrix<f64>, b: DVector<f64>, noise: DMatrix<f64>) -> Result<Self> {
        check_dim("offset b", a.nrows(), b.len())?;
        check_finite("matrix A", a.iter())?;
        check_finite("offset b", b.iter())?;
        // The noise is a covariance (bounded like one); the offset is not.
        let (_, noise) = Gaussian::new(DVector::zeros(b.len()), noise)?.into_parts();
        Ok(LinearModel { a, b, noise })
    }
}

impl ProcessModel for LinearModel {
    fn input_dim(&self) -> usize {
        self.a.ncols()
    }

    fn output_dim(&self) -> usize {
        self.a.nrows()
    }

    fn can_predict(&self) -> bool {
        true
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        check_dim("model input", self.input_dim(), x.dim())?;
        crate::gaussian::check_input("linear model input", x)?;
        let mean = &self.a * x.mean() + &self.b;
        let cov = &self.a * x.cov() * self.a.transpose() + &self.noise;
        check_finite("linear model output", mean.iter().chain(cov.iter()))?;
        Ok(Prediction {
            mean,
            cov,
            jacobian: with_jacobian.then(|| self.a.clone()),
        })
    }

    fn has_adjoint(&self) -> bool {
        true
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        check_dim("model input", self.input_dim(), x.dim())?;
        output.check("output sensitivities", self.output_dim())?;
        Ok(MomentAdjoint {
            mean: self.a.tr_mul(&output.mean),
            cov: crate::adjoint::symmetric(self.a.tr_mul(&(&output.cov * &self.a))),
        })
    }

    /// Zero: the Jacobian `A` does not move.
    fn jacobian_adjoint(&self, x: &Gaussian, weight: &DMatrix<f64>) -> Result<MomentAdjoint> {
        check_dim("model input", self.input_dim(), x.dim())?;
        check_dim("Jacobian weight rows", self.output_dim(), weight.nrows())?;
        check_dim("Jacobian weight columns", self.input_dim(), weight.ncols())?;
        Ok(MomentAdjoint::zeros(x.dim()))
    }
}

type VectorFn = std::sync::Arc<dyn Fn(&DVector<f64>) -> DVector<f64> + Send + Sync>;
type MatrixFn = std::sync::Arc<dyn Fn(&DVector<f64>) -> DMatrix<f64> + Send + Sync>;

/// `y = f(x) + ξ` from a function and its Jacobian, propagated by linearisation.
#[derive(Clone)]
pub struct FnModel {
    input_dim: usize,
    output_dim: usize,
    f: VectorFn,
    jacobian: MatrixFn,
    noise: DMatrix<f64>,
}

impl FnModel {
    /// A noiseless model from `f` and its Jacobian `∂f/∂x` (`D_y × D_x`).
    ///
    /// # Errors
    /// A zero dimension.
    pub fn new(
        input_dim: usize,
        output_dim: usize,
        f: impl Fn(&DVector<f64>) -> DVector<f64> + Send + Sync + 'static,
        jacobian: impl Fn(&DVector<f64>) -> DMatrix<f64> + Send + Sync + 'static,
    ) -> Result<Self> {
        if input_dim == 0 || output_dim == 0 {
            return Err(Error::invalid(
                "dimensions",
                "a model needs at least one input and one output",
            ));
        }
        Ok(FnModel {
            input_dim,
            output_dim,
            f: std::sync::Arc::new(f),
            jacobian: std::sync::Arc::new(jacobian),
            noise: DMatrix::zeros(output_dim, output_dim),
        })
    }

    /// Sets the output noise covariance `Q`.
    ///
    /// # Errors
    /// Wrong shape, non-finite, or not symmetric PSD.
    pub fn with_noise(mut self, noise: DMatrix<f64>) -> Result<Self> {
        let (_, noise) = Gaussian::new(DVector::zeros(self.output_dim), noise)?.into_parts();
        self.noise = noise;
        Ok(self)
    }
}

impl std::fmt::Debug for FnModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FnModel")
            .field("input_dim", &self.input_dim)
            .field("output_dim", &self.output_dim)
            .finish()
    }
}

impl ProcessModel for FnModel {
    fn input_dim(&self) -> usize {
        self.input_dim
    }

    fn output_dim(&self) -> usize {
        self.output_dim
    }

    fn can_predict(&self) -> bool {
        true
    }

    fn predict(&self, x: &Gaussian, with_jacobian: bool) -> Result<Prediction> {
        check_dim("model input", self.input_dim, x.dim())?;
        crate::gaussian::check_input("function model input", x)?;
        let mean = (self.f)(x.mean());
        check_dim("model output", self.output_dim, mean.len())?;
        check_finite("model output", mean.iter())?;
        let needs_jacobian = with_jacobian || x.structure() != crate::CovStructure::Zero;
        let jacobian = if needs_jacobian {
            Some(self.jacobian_at(x.mean())?)
        } else {
            None
        };
        let cov = match &jacobian {
            Some(j) if x.structure() != crate::CovStructure::Zero => {
                j * x.cov() * j.transpose() + &self.noise
            }
            _ => self.noise.clone(),
        };
        check_finite("function model output covariance", cov.iter())?;
        Ok(Prediction {
            mean,
            cov,
            jacobian: jacobian.filter(|_| with_jacobian),
        })
    }

    fn has_adjoint(&self) -> bool {
        true
    }

    fn adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        output.check("output sensitivities", self.output_dim)?;
        let j = self.checked_jacobian(x)?;
        let g = crate::adjoint::symmetric(output.cov.clone());
        let mut mean = j.tr_mul(&output.mean);
        if x.structure() != crate::CovStructure::Zero {
            let weight = &g * &j * x.cov() * 2.0;
            mean += self.jacobian_weight_gradient(x.mean(), &weight)?;
        }
        Ok(MomentAdjoint {
            mean,
            cov: crate::adjoint::symmetric(j.tr_mul(&(&g * &j))),
        })
    }

    /// `∇_μ⟨M, J(μ)⟩` by central differences of the Jacobian; nothing through `Σ`.
    fn jacobian_adjoint(&self, x: &Gaussian, weight: &DMatrix<f64>) -> Result<MomentAdjoint> {
        self.checked_jacobian(x)?;
        check_dim("Jacobian weight rows", self.output_dim, weight.nrows())?;
        check_dim("Jacobian weight columns", self.input_dim, weight.ncols())?;
        Ok(MomentAdjoint {
            mean: self.jacobian_weight_gradient(x.mean(), weight)?,
            cov: DMatrix::zeros(x.dim(), x.dim()),
        })
    }
}

impl FnModel {
    /// The Jacobian at the input's mean, after the input and the Jacobian are checked.
    fn checked_jacobian(&self, x: &Gaussian) -> Result<DMatrix<f64>> {
        check_dim("model input", self.input_dim, x.dim())?;
        crate::gaussian::check_input("function model input", x)?;
        self.jacobian_at(x.mean())
    }

    fn jacobian_at(&self, mu: &DVector<f64>) -> Result<DMatrix<f64>> {
        let j = (self.jacobian)(mu);
        check_dim("Jacobian rows", self.output_dim, j.nrows())?;
        check_dim("Jacobian columns", self.input_dim, j.ncols())?;
        check_finite("Jacobian", j.iter())?;
        Ok(j)
    }

    /// `∇_μ⟨M, J(μ)⟩`, central differences of the Jacobian (step `1e-5 · max(1, |μ_i|)`).
    fn jacobian_weight_gradient(
        &self,
        mu: &DVector<f64>,
        weight: &DMatrix<f64>,
    ) -> Result<DVector<f64>> {
        let mut out = DVector::zeros(mu.len());
        let mut at = mu.clone();
        for i in 0..mu.len() {
            let h = 1e-5 * mu[i].abs().max(1.0);
            at[i] = mu[i] + h;
            let plus = self.jacobian_at(&at)?.dot(weight);
            at[i] = mu[i] - h;
            let minus = self.jacobian_at(&at)?.dot(weight);
            at[i] = mu[i];
            out[i] = (plus - minus) / (2.0 * h);
        }
        Ok(out)
    }
}
