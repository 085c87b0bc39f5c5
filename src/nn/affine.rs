//! The affine part of the network model: `F(x) = A x + c + MLP(x)` (in standardised
//! units), a deviation from the paper's pure MLP (`docs/model-learning.md`).
//!
//! `A, c` are the ridge regression of the targets on the inputs,
//! `min Σ_n ‖y_n − A x_n − c‖² + λ N ‖A‖²_F` (closed form, re-solved at every fit); the
//! networks learn what it leaves. A ReLU network fitted to a few dozen samples interpolates
//! them with kinks and misses held-out points of a linear map by several per cent of the
//! range, however it is regularised; many processes of a decomposed task are nearly affine
//! (a position copied, an action reached), and this part gets those exact from `D_x + 1`
//! samples.
//!
//! Moments for `x ~ N(μ, Σ)` (Eq. 5-8 extended): `E[y] = A μ + c + E[MLP(x)]`;
//! `cov[y] = cov[MLP] + A Σ Aᵀ + A Σ Jᵀ + J Σ Aᵀ`, the cross-covariance of the two parts to
//! first order with `J = ∂E[MLP]/∂μ` (exact for affine networks), projected onto the PSD
//! cone (eigenvalues clipped at zero); `∂E[y]/∂μ = A + J`.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// `y ≈ A x + c`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Affine {
    /// `A`, `D_y × D_x`.
    pub a: DMatrix<f64>,
    /// `c`, `D_y`.
    pub c: DVector<f64>,
}

impl Affine {
    /// The zero map `D_x → D_y`.
    pub fn zero(input_dim: usize, output_dim: usize) -> Self {
        Affine {
            a: DMatrix::zeros(output_dim, input_dim),
            c: DVector::zeros(output_dim),
        }
    }

    /// The ridge fit of the columns of `y` (`D_y × N`) on those of `x` (`D_x × N`) with
    /// penalty `ridge · N · ‖A‖²` (the intercept is not penalised). Falls back to the
    /// targets' mean when the normal equations are singular (e.g. `ridge = 0` and
    /// collinear inputs).
    pub fn fit(x: &DMatrix<f64>, y: &DMatrix<f64>, ridge: f64) -> Self {
        let (dx, n) = (x.nrows(), x.ncols());
        let mean_y = DVector::from_fn(y.nrows(), |r, _| y.row(r).sum() / n.max(1) as f64);
        let design = DMatrix::from_fn(n, dx + 1, |i, j| if j < dx { x[(j, i)] } else { 1.0 });
        let mut gram = design.tr_mul(&design);
        for j in 0..dx {
            gram[(j, j)] += ridge * n as f64;
        }
        let rhs = design.tr_mul(&y.transpose());
        match gram.cholesky() {
            Some(ch) => {
                let beta = ch.solve(&rhs);
                Affine {
                    a: beta.rows(0, dx).transpose(),
                    c: beta.row(dx).transpose(),
                }
            }
            None => Affine {
                a: DMatrix::zeros(y.nrows(), dx),
                c: mean_y,
            },
        }
    }

    /// `A X + c 1ᵀ` for column inputs.
    pub fn apply(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let mut y = &self.a * x;
        for mut col in y.column_iter_mut() {
            col += &self.c;
        }
        y
    }

    /// Adds this part to the moments of the network part for input `N(μ, Σ)`: the mean,
    /// the covariance (with the first-order cross terms through `jacobian`, then made PSD)
    /// and the Jacobian.
    pub(crate) fn add_to_moments(
        &self,
        mu: &DVector<f64>,
        sigma: &DMatrix<f64>,
        moments: &mut crate::nn::Moments,
        cross_jacobian: Option<&DMatrix<f64>>,
    ) {
        moments.mean += &self.a * mu + &self.c;
        if sigma.iter().any(|&v| v != 0.0) {
            moments.cov = psd_part(self.combined_cov(sigma, &moments.cov, cross_jacobian));
        }
        if let Some(j) = moments.jacobian.as_mut() {
            *j += &self.a;
        }
    }

    /// `cov[MLP] + A Σ Aᵀ + A Σ Jᵀ + J Σ Aᵀ` before the PSD projection, symmetrised.
    pub(crate) fn combined_cov(
        &self,
        sigma: &DMatrix<f64>,
        net_cov: &DMatrix<f64>,
        cross_jacobian: Option<&DMatrix<f64>>,
    ) -> DMatrix<f64> {
        let a_sigma = &self.a * sigma;
        let mut cov = net_cov + &a_sigma * self.a.transpose();
        if let Some(j) = cross_jacobian {
            let cross = &a_sigma * j.transpose();
            cov += &cross + cross.transpose();
        }
        (&cov + cov.transpose()) * 0.5
    }
}

/// The nearest PSD matrix of a symmetric one ([`crate::gaussian::nearest_psd`]),
/// symmetrised to rounding.
pub(crate) fn psd_part(sym: DMatrix<f64>) -> DMatrix<f64> {
    let out = crate::gaussian::nearest_psd(sym);
    (&out + out.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ridge_recovers_an_affine_map_and_clips_to_psd() {
        let x = DMatrix::from_fn(3, 8, |i, j| {
            ((i * 7 + j * 3) % 5) as f64 - 2.0 + 0.1 * j as f64
        });
        let a = DMatrix::from_row_slice(2, 3, &[1.0, -2.0, 0.5, 0.0, 3.0, 1.0]);
        let c = DVector::from_vec(vec![0.3, -1.0]);
        let truth = Affine { a, c };
        let fit = Affine::fit(&x, &truth.apply(&x), 0.0);
        assert!((fit.a - &truth.a).abs().max() < 1e-9);
        assert!((fit.c - &truth.c).abs().max() < 1e-9);
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]);
        let p = psd_part((&m + m.transpose()) * 0.5);
        assert!(p.symmetric_eigen().eigenvalues.iter().all(|&l| l > -1e-12));
    }
}
