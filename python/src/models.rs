//! The library's learned models on numpy arrays: `NnModel` (the networks, `nnddp::nn`)
//! and `Lwr` (the paper's baseline, `nnddp::lwr`), with the same methods: add samples,
//! fit, predict for a point or a Gaussian input (mean, covariance, Jacobian), batches, and
//! saving to JSON.

use nnddp::nalgebra::DMatrix;
use nnddp::{Gaussian, LearningModel, ProcessModel};
use numpy::{PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::{
    matrix_of, rows_of, shape_error, stack_of, to_matrix, to_rows, to_stack, to_vector, vector_of,
};
use crate::errors::IntoPy;

/// A Gaussian input of dimension `n` from a mean and an optional covariance (a point
/// without one).
fn gaussian(
    py: Python<'_>,
    mean: &Bound<'_, PyAny>,
    cov: Option<&Bound<'_, PyAny>>,
    n: usize,
) -> PyResult<Gaussian> {
    let mean = vector_of("mean", mean, Some(n))?;
    match cov {
        None => Gaussian::point(mean).py_err(py),
        Some(c) => Gaussian::new(mean, matrix_of("cov", c, Some(n), Some(n))?).py_err(py),
    }
}

/// `(mean, cov, jacobian or None)` as numpy arrays.
type PredictionArrays<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray2<f64>>,
    Option<Bound<'py, PyArray2<f64>>>,
);

/// Defines the Python methods every model class shares over its `inner` model.
macro_rules! model_methods {
    ($class:ident, $rust:ty, { $($extra:tt)* }) => {
        #[pymethods]
        impl $class {
            $($extra)*

            /// The input dimension `D_x`.
            #[getter]
            fn input_dim(&self) -> usize {
                self.inner.input_dim()
            }

            /// The output dimension `D_y`.
            #[getter]
            fn output_dim(&self) -> usize {
                self.inner.output_dim()
            }

            /// The number of samples added so far.
            #[getter]
            fn num_samples(&self) -> usize {
                self.inner.num_samples()
            }

            /// Whether the model can predict (enough samples, fitted).
            #[getter]
            fn can_predict(&self) -> bool {
                self.inner.can_predict()
            }

            /// Adds the rows of `x` (`n × D_x`) and `y` (`n × D_y`) as samples.
            fn add_samples(
                &mut self,
                py: Python<'_>,
                x: &Bound<'_, PyAny>,
                y: &Bound<'_, PyAny>,
            ) -> PyResult<()> {
                let xs = rows_of("x", x, self.inner.input_dim())?;
                let ys = rows_of("y", y, self.inner.output_dim())?;
                if xs.len() != ys.len() {
                    let dy = self.inner.output_dim();
                    return Err(shape_error("y", &format!("({}, {dy})", xs.len()), &[ys.len(), dy]));
                }
                for (a, b) in xs.iter().zip(&ys) {
                    self.inner.add_sample(a, b).py_err(py)?;
                }
                Ok(())
            }

            /// Fits (re-fits, warm-started) on every sample; returns the fit's report as a
            /// dict. Releases the GIL while it trains.
            fn fit<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
                let inner = &mut self.inner;
                let report = py.detach(|| inner.fit()).py_err(py)?;
                crate::json::to_py(py, &report)
            }

            /// The prediction for the input `N(mean, cov)` (a point when `cov` is `None`):
            /// `(mean, cov, jacobian)`, the Jacobian `∂E[y]/∂μ` (`D_y × D_x`) only when asked
            /// for (else `None`).
            #[pyo3(signature = (mean, cov=None, jacobian=false))]
            fn predict<'py>(
                &self,
                py: Python<'py>,
                mean: &Bound<'_, PyAny>,
                cov: Option<&Bound<'_, PyAny>>,
                jacobian: bool,
            ) -> PyResult<PredictionArrays<'py>> {
                let x = gaussian(py, mean, cov, self.inner.input_dim())?;
                let p = self.inner.predict(&x, jacobian).py_err(py)?;
                let j = p.jacobian.map(|j| to_matrix(py, j)).transpose()?;
                Ok((to_vector(py, p.mean), to_matrix(py, p.cov)?, j))
            }

            /// The predictions for the rows of `means` (`n × D_x`), with covariances `covs`
            /// (`n × D_x × D_x`) or as points: `(means, covs)` of shapes `n × D_y` and
            /// `n × D_y × D_y`. Releases the GIL while it predicts.
            #[pyo3(signature = (means, covs=None))]
            fn predict_batch<'py>(
                &self,
                py: Python<'py>,
                means: &Bound<'_, PyAny>,
                covs: Option<&Bound<'_, PyAny>>,
            ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray3<f64>>)> {
                let dx = self.inner.input_dim();
                let mus = rows_of("means", means, dx)?;
                let inputs = match covs {
                    None => mus.into_iter().map(Gaussian::point).collect::<nnddp::Result<Vec<_>>>(),
                    Some(c) => {
                        let cs = stack_of("covs", c, mus.len(), dx)?;
                        mus.into_iter().zip(cs).map(|(m, c)| Gaussian::new(m, c)).collect()
                    }
                }
                .py_err(py)?;
                let inner = &self.inner;
                let out = py.detach(|| inner.predict_batch(&inputs)).py_err(py)?;
                let dy = self.inner.output_dim();
                let m: Vec<_> = out.iter().map(|p| p.mean.clone()).collect();
                let c: Vec<DMatrix<f64>> = out.into_iter().map(|p| p.cov).collect();
                Ok((to_rows(py, &m, dy), to_stack(py, &c, dy)))
            }

            /// The model as JSON (its settings, parameters and samples).
            fn to_json(&self, py: Python<'_>) -> PyResult<String> {
                self.inner.to_json().py_err(py)
            }

            /// A model from [`Self::to_json`]'s text.
            #[staticmethod]
            fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
                Ok($class { inner: <$rust>::from_json(text).py_err(py)? })
            }

            /// Saves the model to `path` (JSON, written whole or not at all).
            fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
                self.inner.save(path).py_err(py)
            }

            /// A model saved by [`Self::save`].
            #[staticmethod]
            fn load(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
                Ok($class { inner: <$rust>::load(path).py_err(py)? })
            }

            fn __repr__(&self) -> String {
                format!(
                    "{}(input_dim={}, output_dim={}, samples={})",
                    stringify!($class),
                    self.inner.input_dim(),
                    self.inner.output_dim(),
                    self.inner.num_samples()
                )
            }
        }
    };
}

/// The networks' model (`nnddp::nn::NnModel`): a ReLU network of the mean, one of the
/// error, analytic moments of a Gaussian input.
#[pyclass(module = "nnddp")]
pub struct NnModel {
    pub(crate) inner: nnddp::nn::NnModel,
}

model_methods!(NnModel, nnddp::nn::NnModel, {
    /// A model of `input_dim → output_dim` with the on-line settings (`NnConfig::default`);
    /// `hidden` sets the hidden layers, `seed` the initialisation, `params` (a dict)
    /// overrides any other setting.
    #[new]
    #[pyo3(signature = (input_dim, output_dim, *, hidden=None, seed=None, params=None))]
    fn new(
        py: Python<'_>,
        input_dim: usize,
        output_dim: usize,
        hidden: Option<Vec<usize>>,
        seed: Option<u64>,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut p = nnddp::nn::NnConfig::default();
        if let Some(h) = hidden {
            p = p.with_hidden(&h);
        }
        if let Some(s) = seed {
            p = p.with_seed(s);
        }
        let p = crate::json::settings(py, "NnModel params", &p, params)?;
        let inner = nnddp::nn::NnModel::new(input_dim, output_dim, p).py_err(py)?;
        Ok(NnModel { inner })
    }

    /// The settings, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::json::to_py(py, self.inner.params())
    }
});

/// Locally weighted regression (`nnddp::lwr::Lwr`), the paper's baseline.
#[pyclass(module = "nnddp")]
pub struct Lwr {
    pub(crate) inner: nnddp::lwr::Lwr,
}

model_methods!(Lwr, nnddp::lwr::Lwr, {
    /// A model of `input_dim → output_dim` with the authors' settings; `params` (a dict)
    /// overrides any of them.
    #[new]
    #[pyo3(signature = (input_dim, output_dim, *, params=None))]
    fn new(
        py: Python<'_>,
        input_dim: usize,
        output_dim: usize,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let p = crate::json::settings(py, "Lwr params", &nnddp::lwr::LwrConfig::default(), params)?;
        let inner = nnddp::lwr::Lwr::new(input_dim, output_dim, p).py_err(py)?;
        Ok(Lwr { inner })
    }

    /// The settings, as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        crate::json::to_py(py, self.inner.params())
    }
});
