//! Probabilistic ReLU networks (the paper's Section II).
//!
//! * [`Mlp`]: `h_i = relu(W_i h_{i−1} + b_i)`, `y = W_{n+1} h_n + b_{n+1}` (Eq. 1-4), with
//!   the deterministic Jacobian of Eq. 18.
//! * [`train()`]: minibatch AdaDelta (or Adam), dropout, early stopping, the squared loss
//!   and the asymmetric error loss of Eq. 23.
//! * [`Mlp::propagate`]: moments of the output for a Gaussian input (Eq. 5-16) in the
//!   paper's diagonal mode or the correlated mode of METHOD.md 4b, with the gradient of the
//!   output mean (Eq. 17-22): the paper's approximation or the exact total derivative.
//! * [`NnModel`]: `F` and `ΔF` together, `y = F(x) + ξ`, `ξ ~ N(0, diag(ΔF(x))²)`, learning
//!   on-line and implementing [`ProcessModel`](crate::ProcessModel).
//!
//! # Accuracy of the two propagation modes
//! Measured against Monte Carlo (2·10⁵ samples) on seeded random 16 → 200×3 → 4 networks
//! (weights `N(0, 1/fan_in)`, biases `U[-1, 1]`, input `N(0.5·1, σ² I)`), worst output of
//! each network; reproduced by `cargo test --release -- --ignored propagation_error_table
//! --nocapture`. Mean errors are in Monte-Carlo standard errors (and % of the output
//! std-dev), variance errors relative.
//!
//! PROPAGATION_TABLE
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
//!   "params": { "hidden": [200, 200, 200], "train": {...}, "error_beta": 0.1,
//!               "min_samples": 3, "normalization": "Standardize" | "None",
//!               "propagation": "Diagonal" | "Correlated", "gradient": "Exact" | "Paper",
//!               "mean_init": {"bias_low": -1.0, "bias_high": 1.0}, "error_init": {...},
//!               "seed": 0 },
//!   "mean_net":  { "layers": [ { "weights": [[w_00, w_01, ...], ...], "bias": [b_0, ...] }, ... ] },
//!   "error_net": { "layers": [ ... ] },
//!   "mean_opt":  { "first": [...], "second": [...], "steps": 0 },   // optimiser state
//!   "error_opt": { ... },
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

pub mod mlp;
pub mod model;
pub mod params;
pub mod propagate;
pub mod train;

pub use mlp::{Init, Layer, Mlp};
pub use model::{MODEL_FORMAT, NnModel, Scaling};
pub use params::{NnParams, Normalization};
pub use propagate::{MeanGradient, Moments, Propagation};
pub use train::{Loss, Optimizer, OptimizerState, TrainParams, TrainReport, train};
