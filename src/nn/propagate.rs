//! Propagating a Gaussian input through a ReLU network (Eq. 5-16) and the gradient of the
//! output mean with respect to the input mean (Eq. 17-22).
//!
//! Two modes ([`Propagation`]):
//!
//! * **Diagonal** (the paper's, METHOD.md 4): after the first linear layer the hidden units
//!   are treated as independent. With `s_1 = diag(W_1 Σ W_1ᵀ)` and, for `i ≥ 2`,
//!   `s_i = (W_i ∘ W_i) v_{i−1}`: `μ_i = Erelu(p_i, s_i)`, `v_i = Vrelu(p_i, s_i)`,
//!   `E[y] = W μ_n + b`, `cov[y] = W diag(v_n) Wᵀ` (Eq. 13-16). For a network without hidden
//!   layers this is exactly `W Σ Wᵀ`.
//! * **Correlated** (METHOD.md 4b): each layer carries its input sensitivity
//!   `A_i = diag(Φ(p_i/√s_i)) W_i A_{i−1}` and a diagonal remainder `d_i ≥ 0`, so that
//!   `cov(h_i) ≈ A_i Σ A_iᵀ + diag(d_i)`; then `cov[y] = (W A_n) Σ (W A_n)ᵀ + W diag(d_n) Wᵀ`.
//!   Exact for affine networks and in the small-noise limit.
//!
//! `Σ = 0` always takes the deterministic forward pass, with the step-function Jacobian of
//! Eq. 18, so a point input gives exactly `F(x)`.
//!
//! Gradient of `E[y]` ([`MeanGradient`]), a `D_y × D_x` matrix:
//!
//! * **Paper** (Eq. 19-22): `W_{n+1} diag(Φ_n) W_n ⋯ diag(Φ_1) W_1`, holding the `s_i` fixed.
//! * **Exact** (diagonal mode): the total derivative, adding for each `i ≥ 2` the path
//!   `∂Erelu/∂s_i · (W_i ∘ W_i) ∂v_{i−1}/∂μ`; computed backwards from the output as `Wᵀ Λ`
//!   products with `D_y` columns, so it costs about twice the paper's gradient.
//!
//! In the correlated mode the gradient is `W A_n` for both kinds: the paper's chain with the
//! better pre-activation variances of that mode. Its deviation from a finite difference of
//! `E[y]` is measured in the test suite (`tests/nn/propagation.rs`): 3.8 % of
//! `max |∂E[y]/∂μ|` at input std 0.3 on the 16 → 200×3 → 4 test networks.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::linalg;
use crate::nn::mlp::{Layer, Mlp, chain_rule_back, scale_rows};
use crate::rectified::{MomentColumns, rectified_moments_batch};

/// How covariance is carried through the hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Propagation {
    /// Independent hidden units (the paper's Eq. 13-16).
    #[default]
    Diagonal,
    /// Low-rank input sensitivity plus a diagonal remainder (METHOD.md 4b).
    Correlated,
}

/// Which gradient of `E[y]` to return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum MeanGradient {
    /// The total derivative, including the path through the variances.
    #[default]
    Exact,
    /// The paper's approximation, Eq. 19-22 (variances held constant).
    Paper,
}

/// The output moments of a network for a Gaussian input.
#[derive(Debug, Clone, PartialEq)]
pub struct Moments {
    /// `E[y]`.
    pub mean: DVector<f64>,
    /// `cov[y]` from the input uncertainty alone (without the model error `Q`).
    pub cov: DMatrix<f64>,
    /// `∂E[y]/∂μ` (`D_y × D_x`) when requested.
    pub jacobian: Option<DMatrix<f64>>,
}

impl Mlp {
    /// Propagates `x ~ N(μ, Σ)` through the network; see the module docs for the math.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) if `x.dim()` differs
    /// from the input width.
    pub fn propagate(
        &self,
        x: &Gaussian,
        mode: Propagation,
        gradient: Option<MeanGradient>,
    ) -> Result<Moments> {
        check_dim("network input", self.input_dim(), x.dim())?;
        if x.structure() == CovStructure::Zero {
            return self.propagate_point(x, gradient.is_some());
        }
        let (hidden, out) = self.split();
        if hidden.is_empty() {
            return Ok(affine_moments(out, x, gradient.is_some()));
        }
        match mode {
            Propagation::Diagonal => Ok(self.propagate_diagonal(x, gradient)),
            Propagation::Correlated => Ok(self.propagate_correlated(x, gradient.is_some())),
        }
    }

    /// Diagonal-mode propagation of a batch: column `k` of `means` with the diagonal input
    /// covariance `diag(variances[:, k])`. Returns `E[y]` as `D_y × B` and one `cov[y]` per
    /// input. Uses matrix-matrix products, so it is much faster per input than single calls.
    ///
    /// # Errors
    /// Mismatched shapes, non-finite values or negative variances.
    pub fn propagate_batch(
        &self,
        means: &DMatrix<f64>,
        variances: &DMatrix<f64>,
    ) -> Result<(DMatrix<f64>, Vec<DMatrix<f64>>)> {
        check_dim("batch input rows", self.input_dim(), means.nrows())?;
        check_dim("batch variance rows", means.nrows(), variances.nrows())?;
        check_dim("batch variance columns", means.ncols(), variances.ncols())?;
        crate::error::check_finite("batch means", means.iter())?;
        crate::error::check_finite("batch variances", variances.iter())?;
        if variances.iter().any(|&v| v < 0.0) {
            return Err(crate::Error::invalid(
                "variances",
                "input variances must be non-negative",
            ));
        }
        let (hidden, out) = self.split();
        let Some(first) = hidden.first() else {
            let mean = out.affine(means);
            let covs = variances
                .column_iter()
                .map(|v| scaled_gram(&out.w, v.as_slice()))
                .collect();
            return Ok((mean, covs));
        };
        let s1 = linalg::matmul(&first.w_sq, variances);
        let (mu, var, _) = diagonal_hidden(hidden, means, s1, false);
        let mean = out.affine(&mu);
        let covs = var
            .column_iter()
            .map(|v| scaled_gram(&out.w, v.as_slice()))
            .collect();
        Ok((mean, covs))
    }

    fn propagate_point(&self, x: &Gaussian, with_jacobian: bool) -> Result<Moments> {
        let mean = self.forward(x.mean())?;
        let jacobian = if with_jacobian {
            Some(self.jacobian(x.mean())?)
        } else {
            None
        };
        let n = mean.len();
        Ok(Moments {
            mean,
            cov: DMatrix::zeros(n, n),
            jacobian,
        })
    }

    fn propagate_diagonal(&self, x: &Gaussian, gradient: Option<MeanGradient>) -> Moments {
        let (hidden, out) = self.split();
        let s1 = first_layer_variances(&hidden[0], x);
        let m0 = DMatrix::from_column_slice(x.dim(), 1, x.mean().as_slice());
        let (mu, var, trace) = diagonal_hidden(hidden, &m0, s1, gradient.is_some());
        let mean = out.affine(&mu).column(0).into_owned();
        let cov = scaled_gram(&out.w, var.as_slice());
        let jacobian = gradient.map(|kind| match kind {
            MeanGradient::Exact => exact_gradient(self, &trace),
            MeanGradient::Paper => {
                let slopes: Vec<DMatrix<f64>> = trace
                    .iter()
                    .map(|layer| DMatrix::from_column_slice(layer.len(), 1, &layer.dmean_dmu))
                    .collect();
                chain_rule_back(self, &slopes)
            }
        });
        Moments {
            mean,
            cov,
            jacobian,
        }
    }

    fn propagate_correlated(&self, x: &Gaussian, with_jacobian: bool) -> Moments {
        let (hidden, out) = self.split();
        let sigma0 = x.cov();
        let diagonal_input = x.structure() == CovStructure::Diagonal;
        let mut mu = DMatrix::from_column_slice(x.dim(), 1, x.mean().as_slice());
        let mut sens: Option<DMatrix<f64>> = None; // A_{i−1}; None = identity
        let mut rem: Option<DVector<f64>> = None; // d_{i−1}; None = 0
        for layer in hidden {
            let (m, a, d) = correlated_layer(
                layer,
                &mu,
                sens.as_ref(),
                rem.as_ref(),
                sigma0,
                diagonal_input,
            );
            (mu, sens, rem) = (m, Some(a), Some(d));
        }
        let a_n = sens.expect("correlated propagation has at least one hidden layer");
        let g = &out.w * &a_n;
        let mean = out.affine(&mu).column(0).into_owned();
        let d = rem.expect("remainder set with the sensitivity");
        let cov = symmetric(&g * sigma0 * g.transpose() + scaled_gram(&out.w, d.as_slice()));
        Moments {
            mean,
            cov,
            jacobian: with_jacobian.then_some(g),
        }
    }
}

/// One hidden layer of the correlated mode: from `(μ_{i−1}, A_{i−1}, d_{i−1})` (`None` for
/// `A_0 = I`, `d_0 = 0`) to `(μ_i, A_i, d_i)`.
fn correlated_layer(
    layer: &Layer,
    mu: &DMatrix<f64>,
    sens: Option<&DMatrix<f64>>,
    rem: Option<&DVector<f64>>,
    sigma0: &DMatrix<f64>,
    diagonal_input: bool,
) -> (DMatrix<f64>, DMatrix<f64>, DVector<f64>) {
    let n = layer.n_out();
    // p = W μ + b and, with a remainder, s_rem = (W ∘ W) d in one pass over W.
    let (mut p, mut s_rem): (DVector<f64>, DVector<f64>) = (DVector::zeros(n), DVector::zeros(n));
    match rem {
        Some(d) => linalg::gemv_mean_var(
            &layer.w,
            mu.as_slice(),
            d.as_slice(),
            p.as_mut_slice(),
            s_rem.as_mut_slice(),
        ),
        None => linalg::gemv(&layer.w, mu.as_slice(), p.as_mut_slice()),
    }
    p += &layer.b;
    let mut b = match sens {
        None => layer.w.clone(),
        Some(a) => &layer.w * a,
    };
    // q = diag(B Σ Bᵀ), accumulated column by column.
    let mut q: DVector<f64> = DVector::zeros(n);
    if diagonal_input {
        for (col, &v) in b.column_iter().zip(sigma0.diagonal().iter()) {
            q.zip_apply(&col, |qk, bk| *qk += bk * bk * v);
        }
    } else {
        let b_sigma = &b * sigma0;
        for (col, scol) in b.column_iter().zip(b_sigma.column_iter()) {
            q.zip_zip_apply(&col, &scol, |qk, bk, sk| *qk += bk * sk);
        }
    }
    let total: Vec<f64> = q
        .iter()
        .zip(s_rem.iter())
        .map(|(a, b)| (a + b).max(0.0))
        .collect();
    let mut m = MomentColumns::default();
    rectified_moments_batch(p.as_slice(), &total, &mut m);
    let d = DVector::from_fn(n, |k, _| {
        (m.var[k] - m.dmean_dmu[k] * m.dmean_dmu[k] * q[k]).max(0.0)
    });
    scale_rows(&mut b, &m.dmean_dmu);
    (DMatrix::from_column_slice(n, 1, &m.mean), b, d)
}

/// `W Σ Wᵀ`, exact linear-Gaussian moments of a network without hidden layers.
fn affine_moments(out: &Layer, x: &Gaussian, with_jacobian: bool) -> Moments {
    let mut mean = DVector::zeros(out.n_out());
    linalg::gemv(&out.w, x.mean().as_slice(), mean.as_mut_slice());
    mean += &out.b;
    Moments {
        mean,
        cov: symmetric(&out.w * x.cov() * out.w.transpose()),
        jacobian: with_jacobian.then(|| out.w.clone()),
    }
}

/// `s_1 = diag(W_1 Σ W_1ᵀ)`, using `(W ∘ W) σ²` for a diagonal `Σ`.
fn first_layer_variances(first: &Layer, x: &Gaussian) -> DMatrix<f64> {
    match x.structure() {
        CovStructure::Zero => DMatrix::zeros(first.n_out(), 1),
        CovStructure::Diagonal => {
            let var = x.variances();
            let mut s = DMatrix::zeros(first.n_out(), 1);
            linalg::gemv(&first.w_sq, var.as_slice(), s.as_mut_slice());
            s
        }
        CovStructure::Full => {
            let ws = &first.w * x.cov();
            DMatrix::from_iterator(
                first.n_out(),
                1,
                (0..first.n_out()).map(|k| ws.row(k).dot(&first.w.row(k)).max(0.0)),
            )
        }
    }
}

/// Runs the diagonal recursion through the hidden layers for a batch of columns, keeping
/// the per-unit moments (for the Jacobian) when `keep_trace`.
fn diagonal_hidden(
    hidden: &[Layer],
    m0: &DMatrix<f64>,
    s1: DMatrix<f64>,
    keep_trace: bool,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<MomentColumns>) {
    let mut trace = Vec::new();
    let mut p = hidden[0].affine(m0);
    let mut s = s1;
    let mut mu = DMatrix::zeros(p.nrows(), p.ncols());
    let mut var = DMatrix::zeros(p.nrows(), p.ncols());
    for (i, _) in hidden.iter().enumerate() {
        let mut moments = MomentColumns::default();
        rectified_moments_batch(p.as_slice(), s.as_slice(), &mut moments);
        mu = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.mean);
        var = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.var);
        if keep_trace {
            trace.push(moments);
        }
        if let Some(next) = hidden.get(i + 1) {
            if mu.ncols() == 1 {
                let (mut pn, mut sn) = (
                    DMatrix::zeros(next.n_out(), 1),
                    DMatrix::zeros(next.n_out(), 1),
                );
                linalg::gemv_mean_var(
                    &next.w,
                    mu.as_slice(),
                    var.as_slice(),
                    pn.as_mut_slice(),
                    sn.as_mut_slice(),
                );
                pn += &next.b;
                (p, s) = (pn, sn);
            } else {
                p = next.affine(&mu);
                s = linalg::matmul(&next.w_sq, &var);
            }
        }
    }
    (mu, var, trace)
}

/// The exact `∂E[y]/∂μ` of the diagonal mode by reverse accumulation (see module docs).
fn exact_gradient(net: &Mlp, trace: &[MomentColumns]) -> DMatrix<f64> {
    let (hidden, out) = net.split();
    let mut lam_mu = out.w.transpose(); // n_i × D_y
    let mut lam_var = DMatrix::zeros(lam_mu.nrows(), lam_mu.ncols());
    for (i, layer) in hidden.iter().enumerate().rev() {
        let moments = &trace[i];
        let d_y = lam_mu.ncols();
        let mut lam_p = DMatrix::zeros(moments.len(), d_y);
        let mut lam_s = DMatrix::zeros(moments.len(), d_y);
        for r in 0..d_y {
            for k in 0..moments.len() {
                let (a, v) = (lam_mu[(k, r)], lam_var[(k, r)]);
                lam_p[(k, r)] = a * moments.dmean_dmu[k] + v * moments.dvar_dmu[k];
                lam_s[(k, r)] = a * moments.dmean_ds[k] + v * moments.dvar_ds[k];
            }
        }
        if i > 0 {
            (lam_mu, lam_var) = linalg::gemv_t_mean_var(&layer.w, &lam_p, &lam_s);
        } else {
            lam_mu = linalg::gemv_t(&layer.w, &lam_p);
        }
    }
    lam_mu.transpose()
}

/// `W diag(v) Wᵀ`, exactly symmetric.
fn scaled_gram(w: &DMatrix<f64>, v: &[f64]) -> DMatrix<f64> {
    let mut wv = w.clone();
    for (mut col, &vk) in wv.column_iter_mut().zip(v) {
        col *= vk;
    }
    symmetric(wv * w.transpose())
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}
