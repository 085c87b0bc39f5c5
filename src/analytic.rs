//! Process models given by the user rather than learned: a linear-Gaussian model (exact) and
//! a function with its Jacobian (propagated by linearisation).
//!
//! [`LinearModel`]: `y = A x + b + ξ`, `ξ ~ N(0, Q)`. For `x ~ N(μ, Σ)` the output is exactly
//! `N(A μ + b, A Σ Aᵀ + Q)` and `∂E[y]/∂μ = A`, which makes linear-Gaussian chains with
//! quadratic rewards solvable in closed form (the planner's reference problem).
//!
//! [`FnModel`]: `y = f(x) + ξ`, propagated by the first-order expansion
//! `E[y] ≈ f(μ)`, `cov[y] ≈ J Σ Jᵀ + Q` with `J = ∂f/∂x (μ)`, the extended-Kalman-filter rule.

use nalgebra::{DMatrix, DVector};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::gaussian::Gaussian;
use crate::model::{Prediction, ProcessModel};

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
            let j = (self.jacobian)(x.mean());
            check_dim("Jacobian rows", self.output_dim, j.nrows())?;
            check_dim("Jacobian columns", self.input_dim, j.ncols())?;
            check_finite("Jacobian", j.iter())?;
            Some(j)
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
}
