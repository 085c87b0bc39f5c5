//! Probabilistic ReLU networks (the paper's Section II).
//!
//! * [`Mlp`]: `h_i = relu(W_i h_{i−1} + b_i)`, `y = W_{n+1} h_n + b_{n+1}` (Eq. 1-4), with
//!   the deterministic Jacobian of Eq. 18.
//! * [`train()`]: minibatch AdaDelta (or Adam), dropout, early stopping, the squared loss
//!   and the asymmetric error loss of Eq. 23.
//! * [`Mlp::propagate`]: moments of the output for a Gaussian input (Eq. 5-16) in the
//!   paper's diagonal mode or the correlated mode of docs/method.md §4b, with the gradient of the
//!   output mean (Eq. 17-22): the paper's approximation or the exact total derivative.
//! * [`NnModel`]: `F` and `ΔF` together, `y = F(x) + ξ`, `ξ ~ N(0, diag(ΔF(x))²)`, learning
//!   on-line and implementing [`ProcessModel`](crate::ProcessModel).
//!
//! # Presets
//! [`NnConfig::paper`] is the authors' model and training; [`NnConfig::default`] the
//! settings that learn on-line from a few dozen samples, which depart from the paper in
//! four documented ways (`docs/model-learning.md` has the measurements): an affine part
//! under the networks ([`Affine`], `F(x) = A x + c + MLP(x)`), `ΔF` trained on cross-fitted
//! out-of-sample residuals (Eq. 23 stays its loss), `β = 0.3` so that `ΔF` estimates the
//! error's std-dev rather than a far envelope, and training to convergence
//! ([`StopRule::Plateau`]) instead of the authors' early stop ([`StopRule::PAPER`]).
//!
//! # Accuracy of the two propagation modes
//! Measured against Monte Carlo (2·10⁵ samples) on seeded random 16 → 200×3 → 4 networks
//! (weights `N(0, 1/fan_in)`, biases `U[-1, 1]`, input `N(μ, σ² I)`), worst output over the
//! nine networks and four outputs; reproduced by `cargo test --release -- --ignored propagation_error_table
//! --nocapture`. Mean errors are in Monte-Carlo standard errors (and % of the output
//! std-dev), variance errors relative.
//!
//! | input mean | input std | diagonal: mean error | diagonal: variance error | correlated: mean error | correlated: variance error |
//! |---|---|---|---|---|---|
//! | μ = 0 | 0.01 | 16.3 SE (3.6 %) | 89 % | 3.1 SE (0.70 %) | 1.0 % |
//! | μ = 0 | 0.3 | 41.6 SE (9.3 %) | 103 % | 6.7 SE (1.49 %) | 8.8 % |
//! | μ = 0 | 1 | 79.0 SE (17.7 %) | 63 % | 18.5 SE (4.14 %) | 14.2 % |
//! | μ ~ U[-1, 1] | 0.01 | 12.6 SE (2.8 %) | 134 % | 2.3 SE (0.50 %) | 2.1 % |
//! | μ ~ U[-1, 1] | 0.3 | 48.6 SE (10.9 %) | 130 % | 4.3 SE (0.97 %) | 6.8 % |
//! | μ ~ U[-1, 1] | 1 | 91.8 SE (20.5 %) | 124 % | 12.7 SE (2.85 %) | 16.7 % |
//!
//! The diagonal mode is what the paper used and what the paper-reproduction settings use;
//! the correlated mode costs about 10× the multiply-adds and is far more faithful.
//!
//! # JSON format
//! [`NnModel::to_json`] writes one object:
//!
//! ```text
//! {
//!   "format": "nnddp.nn-model.v1",
//!   "params": { "hidden": [200, 200, 200], "train": {...}, "error_train": null | {...},
//!               "error_beta": 0.1, "error_folds": 0, "linear_ridge": null | 0.001,
//!               "min_samples": 3, "normalization": "Standardize" | "None",
//!               "propagation": "Diagonal" | "Correlated", "gradient": "Exact" | "Paper",
//!               "mean_init": {"bias_low": -1.0, "bias_high": 1.0}, "error_init": {...},
//!               "seed": 0 },
//!   "mean_net":  { "layers": [ { "weights": [[w_00, w_01, ...], ...], "bias": [b_0, ...] }, ... ] },
//!   "error_net": { "layers": [ ... ] },
//!   "mean_opt":  { "first": [...], "second": [...], "steps": 0 },   // optimiser state
//!   "error_opt": { ... },
//!   "folds": [ { "net": {...}, "opt": {...} }, ... ],   // cross-fitting copies of F (or [])
//!   "affine": null | { "a": ..., "c": ... },            // the affine part, normalised units
//!   "inputs":  [[x_0, x_1, ...], ...],   "outputs": [[y_0, ...], ...],
//!   "input_scaling":  { "shift": [...], "scale": [...] },
//!   "output_scaling": { "shift": [...], "scale": [...] },
//!   "fits": 0, "ready": false
//! }
//! ```
//!
//! Layer `weights` are row-major, `n_out` rows of `n_in` numbers, input layer first; every
//! layer but the last is followed by ReLU. Networks are in normalised units: the model maps
//! `x̃ = (x − shift)/scale` in and `y = ỹ · scale + shift` out (the error network's output is
//! scaled only). The optimiser accumulators use nalgebra's serde layout. Loading checks the
//! format tag, every shape against the parameters and the data, finiteness and positive
//! scales, and fails with [`Error::Serialization`](crate::Error::Serialization) or a
//! dimension error. A bare network ([`Mlp`]) serialises as its `{"layers": [...]}` object,
//! which is also the way to import weights trained elsewhere.

mod affine;
mod backprop;
mod crossfit;
mod loss;
mod minibatches;
mod mlp;
mod model;
mod optim;
mod params;
mod propagate;
mod propagate_adjoint;
mod propagate_batch;
mod scaling;
mod stop;
mod train;

pub use affine::Affine;
pub use mlp::{Init, Layer, MAX_PARAMETERS, Mlp};
pub use model::{MODEL_FORMAT, NnModel, Scaling};
pub use params::{NnConfig, Normalization};
pub use propagate::{MAX_INPUT_VARIANCE, MeanGradient, Moments, Propagation};
pub use train::{Loss, Optimizer, OptimizerState, StopRule, TrainConfig, TrainReport, train};
