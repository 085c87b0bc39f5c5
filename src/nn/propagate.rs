//! Propagating a Gaussian input through a ReLU network (Eq. 5-16) and the gradient of the
//! output mean with respect to the input mean (Eq. 17-22).
//!
//! Two modes ([`Propagation`]):
//!
//! * **Diagonal** (the paper's, docs/method.md §4): after the first linear layer the hidden units
//!   are treated as independent. With `s_1 = diag(W_1 Σ W_1ᵀ)` and, for `i ≥ 2`,
//!   `s_i = (W_i ∘ W_i) v_{i−1}`: `μ_i = Erelu(p_i, s_i)`, `v_i = Vrelu(p_i, s_i)`,
//!   `E[y] = W μ_n + b`, `cov[y] = W diag(v_n) Wᵀ` (Eq. 13-16). For a network without hidden
//!   layers this is exactly `W Σ Wᵀ`.
//! * **Correlated** (docs/method.md §4b): each layer carries its input sensitivity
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

pub use crate::model::MeanGradient;

use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::linalg::{self, Packed};
use crate::nn::mlp::{Layer, Mlp, chain_rule_back};
use crate::rectified::{MomentColumns, rectified_moments_batch};

/// How covariance is carried through the hidden layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Propagation {
    /// Independent hidden units (the paper's Eq. 13-16).
    #[default]
    Diagonal,
    /// Low-rank input sensitivity plus a diagonal remainder (docs/method.md §4b).
    Correlated,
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

/// The largest input variance [`Mlp::propagate`] accepts: the crate's one bound on mean
/// and covariance entries, [`crate::MAX_MAGNITUDE`] (beyond it the pre-activation
/// variances overflow and the moments would be meaningless).
pub const MAX_INPUT_VARIANCE: f64 = crate::gaussian::MAX_MAGNITUDE;

impl Moments {
    /// Overflow guard: an input far outside the network's range (e.g. a variance near
    /// `f64::MAX`) gives a typed error instead of infinite or NaN moments.
    fn check_finite(&self) -> Result<()> {
        let jac = self.jacobian.iter().flat_map(|j| j.iter());
        crate::error::check_finite(
            "propagated moments (the input is too large for this network)",
            self.mean.iter().chain(self.cov.iter()).chain(jac),
        )
    }
}

impl Mlp {
    /// Propagates `x ~ N(μ, Σ)` through the network; see the module docs for the math.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) if `x.dim()` differs
    /// from the input width; [`Error::InvalidParameter`](crate::Error::InvalidParameter)
    /// for [`MeanGradient::Exact`] in the correlated mode with an uncertain input (that mode
    /// has only the `W A_n` chain); [`Error::NonFinite`](crate::Error::NonFinite) when the moments overflow.
    pub fn propagate(
        &self,
        x: &Gaussian,
        mode: Propagation,
        gradient: Option<MeanGradient>,
    ) -> Result<Moments> {
        check_dim("network input", self.input_dim(), x.dim())?;
        crate::gaussian::check_input("network input", x)?;
        let moments = if x.structure() == CovStructure::Zero {
            self.propagate_point(x, gradient.is_some())?
        } else {
            let (hidden, out) = self.split();
            if hidden.is_empty() {
                affine_moments(out, x, gradient.is_some())
            } else {
                match mode {
                    Propagation::Diagonal => self.propagate_diagonal(x, gradient),
                    Propagation::Correlated if gradient == Some(MeanGradient::Exact) => {
                        return Err(crate::Error::invalid(
                            "gradient",
                            "the correlated mode has no exact gradient of its mean for an \
                             uncertain input; ask for MeanGradient::Paper (its W A_n chain) \
                             or use the diagonal mode",
                        ));
                    }
                    Propagation::Correlated => self.propagate_correlated(x, gradient.is_some()),
                }
            }
        };
        moments.check_finite()?;
        Ok(moments)
    }

    fn propagate_point(&self, x: &Gaussian, with_jacobian: bool) -> Result<Moments> {
        // A Gaussian's mean is finite and its dimension was checked.
        let (mean, jacobian) = self.point_forward(x.mean(), with_jacobian);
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
        let (moments, trace) = diagonal_hidden_single(hidden, x.mean().as_slice(), s1);
        let mut mean = DVector::zeros(out.n_out());
        linalg::gemv(&out.packed, &moments.mean, mean.as_mut_slice());
        mean += &out.b;
        let cov = scaled_gram(&out.w, &moments.var);
        let jacobian = gradient.map(|kind| {
            let trace: Vec<&MomentColumns> = trace.iter().chain([&moments]).collect();
            match kind {
                MeanGradient::Exact => exact_gradient(self, &trace),
                MeanGradient::Paper => {
                    let slopes: Vec<DMatrix<f64>> = trace
                        .iter()
                        .map(|layer| DMatrix::from_column_slice(layer.len(), 1, &layer.dmean_dmu))
                        .collect();
                    chain_rule_back(self, &slopes)
                }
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
        // W A_n as (A_nᵀ Wᵀ)ᵀ: a thin product for the kernels (D_y columns).
        let w_t = Packed::from_matrix(&out.w.transpose());
        let g = linalg::gemv_t(&Packed::from_matrix(&a_n), &w_t)
            .to_matrix()
            .transpose();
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
            &layer.packed,
            mu.as_slice(),
            d.as_slice(),
            p.as_mut_slice(),
            s_rem.as_mut_slice(),
        ),
        None => linalg::gemv(&layer.packed, mu.as_slice(), p.as_mut_slice()),
    }
    p += &layer.b;
    let mut b = match sens {
        None => layer.w.clone(),
        Some(a) => &layer.w * a,
    };
    // q = diag(B Σ Bᵀ), accumulated column by column.
    let mut q = vec![0.0; n];
    if diagonal_input {
        for (col, &v) in b.as_slice().chunks_exact(n).zip(sigma0.diagonal().iter()) {
            for (qk, &bk) in q.iter_mut().zip(col) {
                *qk += bk * bk * v;
            }
        }
    } else {
        let b_sigma = &b * sigma0;
        let columns = b.as_slice().chunks_exact(n);
        for (col, scol) in columns.zip(b_sigma.as_slice().chunks_exact(n)) {
            for ((qk, &bk), &sk) in q.iter_mut().zip(col).zip(scol) {
                *qk += bk * sk;
            }
        }
    }
    let total: Vec<f64> = q
        .iter()
        .zip(s_rem.iter())
        .map(|(a, b)| (a + b).max(0.0))
        .collect();
    let mut m = MomentColumns::default();
    rectified_moments_batch(p.as_slice(), &total, &mut m);
    let d = DVector::from_iterator(
        n,
        (m.var.iter().zip(&m.dmean_dmu).zip(&q)).map(|((v, g), qk)| (v - g * g * qk).max(0.0)),
    );
    for col in b.as_mut_slice().chunks_exact_mut(n) {
        for (bk, g) in col.iter_mut().zip(&m.dmean_dmu) {
            *bk *= g;
        }
    }
    (DMatrix::from_column_slice(n, 1, &m.mean), b, d)
}

/// `W Σ Wᵀ`, exact linear-Gaussian moments of a network without hidden layers.
fn affine_moments(out: &Layer, x: &Gaussian, with_jacobian: bool) -> Moments {
    let mut mean = DVector::zeros(out.n_out());
    linalg::gemv(&out.packed, x.mean().as_slice(), mean.as_mut_slice());
    mean += &out.b;
    Moments {
        mean,
        cov: symmetric(&out.w * x.cov() * out.w.transpose()),
        jacobian: with_jacobian.then(|| out.w.clone()),
    }
}

/// `s_1 = diag(W_1 Σ W_1ᵀ)`, using `(W ∘ W) σ²` for a diagonal `Σ`.
pub(crate) fn first_layer_variances(first: &Layer, x: &Gaussian) -> Vec<f64> {
    match x.structure() {
        CovStructure::Zero => vec![0.0; first.n_out()],
        CovStructure::Diagonal => {
            let var = x.variances();
            let mut s = vec![0.0; first.n_out()];
            linalg::gemv_squared(&first.packed, var.as_slice(), &mut s);
            s
        }
        CovStructure::Full => {
            let ws = &first.w * x.cov();
            (0..first.n_out())
                .map(|k| ws.row(k).dot(&first.w.row(k)).max(0.0))
                .collect()
        }
    }
}

/// The diagonal recursion through the hidden layers for one input: the moments of the top
/// hidden layer, and those of the layers below it (for the Jacobian).
pub(crate) fn diagonal_hidden_single(
    hidden: &[Layer],
    m0: &[f64],
    s1: Vec<f64>,
) -> (MomentColumns, Vec<MomentColumns>) {
    let first = &hidden[0];
    let mut p = vec![0.0; first.n_out()];
    linalg::gemv(&first.packed, m0, &mut p);
    let mut s = s1;
    let mut below = Vec::with_capacity(hidden.len() - 1);
    let mut moments = MomentColumns::default();
    for (i, layer) in hidden.iter().enumerate() {
        for (pk, bk) in p.iter_mut().zip(layer.b.iter()) {
            *pk += bk;
        }
        rectified_moments_batch(&p, &s, &mut moments);
        let Some(next) = hidden.get(i + 1) else {
            break;
        };
        (p, s) = (vec![0.0; next.n_out()], vec![0.0; next.n_out()]);
        linalg::gemv_mean_var(&next.packed, &moments.mean, &moments.var, &mut p, &mut s);
        below.push(std::mem::take(&mut moments));
    }
    (moments, below)
}

/// The exact `∂E[y]/∂μ` of the diagonal mode by reverse accumulation (see module docs).
fn exact_gradient(net: &Mlp, trace: &[&MomentColumns]) -> DMatrix<f64> {
    let (hidden, out) = net.split();
    let d_y = out.n_out();
    // ∂E[y_r]/∂μ_i and ∂E[y_r]/∂v_i of the top hidden layer's outputs, column r.
    let mut lam_mu = Packed::from_matrix(&out.w.transpose());
    let mut lam_var = Packed::zeros(lam_mu.nrows(), d_y);
    for (i, layer) in hidden.iter().enumerate().rev() {
        let m = trace[i];
        let mut lam_p = Packed::zeros(m.len(), d_y);
        let mut lam_s = Packed::zeros(m.len(), d_y);
        for r in 0..d_y {
            let (a, v) = (lam_mu.column(r), lam_var.column(r));
            let chain = |out: &mut [f64], da: &[f64], dv: &[f64]| {
                for ((o, (&a, &v)), (&da, &dv)) in
                    out.iter_mut().zip(a.iter().zip(v)).zip(da.iter().zip(dv))
                {
                    *o = a * da + v * dv;
                }
            };
            chain(lam_p.column_mut(r), &m.dmean_dmu, &m.dvar_dmu);
            chain(lam_s.column_mut(r), &m.dmean_ds, &m.dvar_ds);
        }
        if i > 0 {
            (lam_mu, lam_var) = linalg::gemv_t_mean_var(&layer.packed, &lam_p, &lam_s);
        } else {
            lam_mu = linalg::gemv_t(&layer.packed, &lam_p);
        }
    }
    lam_mu.to_matrix().transpose()
}

/// `W diag(v) Wᵀ`, exactly symmetric: entry `(a, b)` is the dot product of rows `a` and
/// `b` of `W` weighted by `v`, computed for `a ≤ b` and mirrored.
pub(crate) fn scaled_gram(w: &DMatrix<f64>, v: &[f64]) -> DMatrix<f64> {
    let n = w.nrows();
    let rows = w.transpose(); // column a = row a of W, contiguous
    let mut g = DMatrix::zeros(n, n);
    for b in 0..n {
        let scaled: Vec<f64> = rows
            .column(b)
            .as_slice()
            .iter()
            .zip(v)
            .map(|(x, y)| x * y)
            .collect();
        for a in 0..=b {
            g[(a, b)] = dot(rows.column(a).as_slice(), &scaled);
        }
    }
    g.fill_lower_triangle_with_upper_triangle();
    g
}

/// A dot product with eight independent accumulators, so that it vectorises.
fn dot(x: &[f64], y: &[f64]) -> f64 {
    const LANES: usize = 8;
    let mut acc = [0.0; LANES];
    for (a, b) in x.chunks_exact(LANES).zip(y.chunks_exact(LANES)) {
        for t in 0..LANES {
            acc[t] += a[t] * b[t];
        }
    }
    let body = x.len() - x.len() % LANES;
    let tail: f64 = x[body..].iter().zip(&y[body..]).map(|(a, b)| a * b).sum();
    acc.iter().sum::<f64>() + tail
}

fn symmetric(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}
