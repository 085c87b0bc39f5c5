//! Diagonal-mode moment propagation of a batch of inputs (Eq. 13-16 for every column at
//! once): the layers' products become matrix-matrix products, much faster per input than
//! single calls.

use nalgebra::DMatrix;

use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::nn::mlp::{Layer, Mlp};
use crate::nn::propagate::first_layer_variances;
use crate::rectified::{MomentColumns, rectified_moments_batch, rectified_values_batch};

impl Mlp {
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
            return Ok((out.affine(means), scaled_grams(&out.w, variances)));
        };
        let s1 = &first.w_sq * variances;
        let trace = diagonal_trace(hidden, means, s1, false);
        Ok(output_moments(out, &trace, means.ncols()))
    }
}

/// The diagonal mode for a batch of Gaussian inputs with any covariances: column `b` of
/// the results belongs to `inputs[b]`.
pub(crate) struct BatchMoments {
    /// `E[y]`, `D_y × B`.
    pub(crate) mean: DMatrix<f64>,
    /// `cov[y]` of each input (without a model error).
    pub(crate) covs: Vec<DMatrix<f64>>,
    /// `∂E[y]/∂μ` of each input (the exact gradient), when requested.
    pub(crate) jacobians: Option<Vec<DMatrix<f64>>>,
}

impl Mlp {
    /// [`Mlp::propagate`] in the diagonal mode for every input at once (matrix-matrix
    /// products through the hidden layers), with the exact gradients of the means on
    /// request; the inputs' widths and magnitudes are checked by the caller.
    pub(crate) fn propagate_many(&self, inputs: &[Gaussian], jacobians: bool) -> BatchMoments {
        let (hidden, out) = self.split();
        let b = inputs.len();
        let means = DMatrix::from_fn(self.input_dim(), b, |i, k| inputs[k].mean()[i]);
        if hidden.is_empty() {
            let covs = inputs
                .iter()
                .map(|x| crate::adjoint::symmetric(&out.w * x.cov() * out.w.transpose()))
                .collect();
            let jac = jacobians.then(|| vec![out.w.clone(); b]);
            return BatchMoments {
                mean: out.affine(&means),
                covs,
                jacobians: jac.map(|j| j.into_iter().collect()),
            };
        }
        if !jacobians && inputs.iter().all(|x| x.structure() == CovStructure::Zero) {
            // Points: the deterministic forward pass, as `propagate` takes for one.
            let d = out.n_out();
            return BatchMoments {
                mean: self.forward_unchecked(&means),
                covs: vec![DMatrix::zeros(d, d); b],
                jacobians: None,
            };
        }
        let first = &hidden[0];
        let mut s1 = DMatrix::zeros(first.n_out(), b);
        for (k, x) in inputs.iter().enumerate() {
            let s = first_layer_variances(first, x);
            s1.column_mut(k).copy_from_slice(&s);
        }
        let trace = diagonal_trace(hidden, &means, s1, jacobians);
        let (mean, covs) = output_moments(out, &trace, b);
        BatchMoments {
            mean,
            covs,
            jacobians: jacobians.then(|| exact_gradients(self, &trace, b)),
        }
    }
}

/// `E[y] = W μ_n + b` (`D_y × B`) and each `cov[y] = W diag(v_n) Wᵀ` from the top hidden
/// layer's moments of a batch of `b` inputs.
fn output_moments(
    out: &Layer,
    trace: &[MomentColumns],
    b: usize,
) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
    let top = trace.last().expect("at least one hidden layer");
    let n = top.len() / b;
    let mu = DMatrix::from_column_slice(n, b, &top.mean);
    let var = DMatrix::from_column_slice(n, b, &top.var);
    (out.affine(&mu), scaled_grams(&out.w, &var))
}

/// `W diag(v_k) Wᵀ` for every column `v_k` of `var`, exactly symmetric, as one product:
/// entry `(a, c)`, `a ≤ c`, of all of them is row `(a, c)` of `(W_a ∘ W_c)` times `var`.
fn scaled_grams(w: &DMatrix<f64>, var: &DMatrix<f64>) -> Vec<DMatrix<f64>> {
    let d = w.nrows();
    let pairs: Vec<(usize, usize)> = (0..d).flat_map(|c| (0..=c).map(move |a| (a, c))).collect();
    let rows = DMatrix::from_fn(pairs.len(), w.ncols(), |p, k| {
        let (a, c) = pairs[p];
        w[(a, k)] * w[(c, k)]
    });
    let mut entries = DMatrix::zeros(pairs.len(), var.ncols());
    crate::linalg::gemm(
        1.0,
        &rows,
        crate::linalg::Op::N,
        var,
        crate::linalg::Op::N,
        0.0,
        &mut entries,
    );
    (0..var.ncols())
        .map(|k| {
            let mut g = DMatrix::zeros(d, d);
            for (p, &(a, c)) in pairs.iter().enumerate() {
                (g[(a, c)], g[(c, a)]) = (entries[(p, k)], entries[(p, k)]);
            }
            g
        })
        .collect()
}

/// The diagonal recursion for a batch, keeping every hidden layer's moments, and their
/// slopes when `slopes` (for the Jacobians; otherwise only the means and variances).
fn diagonal_trace(
    hidden: &[Layer],
    m0: &DMatrix<f64>,
    s1: DMatrix<f64>,
    slopes: bool,
) -> Vec<MomentColumns> {
    let mut p = hidden[0].affine(m0);
    let mut s = s1;
    let mut trace = Vec::with_capacity(hidden.len());
    for (i, _) in hidden.iter().enumerate() {
        let mut moments = MomentColumns::default();
        if slopes {
            rectified_moments_batch(p.as_slice(), s.as_slice(), &mut moments);
        } else {
            rectified_values_batch(
                p.as_slice(),
                s.as_slice(),
                &mut moments.mean,
                &mut moments.var,
            );
        }
        if let Some(next) = hidden.get(i + 1) {
            let mu = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.mean);
            let var = DMatrix::from_column_slice(p.nrows(), p.ncols(), &moments.var);
            (p, s) = (next.affine(&mu), &next.w_sq * &var);
        }
        trace.push(moments);
    }
    trace
}

/// The exact `∂E[y]/∂μ` of every input of a batch by reverse accumulation: the
/// sensitivities of all `D_y` outputs of all `B` inputs as `D_y · B` columns (column
/// `k D_y + r` is output `r` of input `k`), so each layer's step is one matrix product.
fn exact_gradients(net: &Mlp, trace: &[MomentColumns], b: usize) -> Vec<DMatrix<f64>> {
    let (hidden, out) = net.split();
    let dy = out.n_out();
    let wt = out.w.transpose();
    let mut lam_mu = DMatrix::from_fn(wt.nrows(), dy * b, |i, c| wt[(i, c % dy)]);
    let mut lam_var = DMatrix::zeros(wt.nrows(), dy * b);
    for (i, layer) in hidden.iter().enumerate().rev() {
        let m = &trace[i];
        let units = lam_mu.nrows();
        let mut lam_p = DMatrix::zeros(units, dy * b);
        let mut lam_s = DMatrix::zeros(units, dy * b);
        for c in 0..dy * b {
            let at = (c / dy) * units;
            for u in 0..units {
                let (a, v) = (lam_mu[(u, c)], lam_var[(u, c)]);
                lam_p[(u, c)] = a * m.dmean_dmu[at + u] + v * m.dvar_dmu[at + u];
                lam_s[(u, c)] = a * m.dmean_ds[at + u] + v * m.dvar_ds[at + u];
            }
        }
        lam_mu = layer.w.tr_mul(&lam_p);
        if i > 0 {
            lam_var = layer.w_sq.tr_mul(&lam_s);
        }
    }
    (0..b)
        .map(|k| lam_mu.columns(k * dy, dy).transpose())
        .collect()
}
