//! Reverse mode through an LWR prediction ([`Lwr::moment_adjoint`]), every path exact.
//!
//! With `A = X̃ W X̃ᵀ + λ I`, `β = A⁻¹ X̃ W Yᵀ`, residuals `r_n = y_n − βᵀ x̃_n`,
//! `q = [μ; 1]`, the local slope `S = β_{1..D}ᵀ`, `k = s² / den` and output sensitivities
//! `(g, G)`:
//!
//! ```text
//! E[y] = βᵀ q:              ∂J/∂β ⊇ q gᵀ,   ∂J/∂μ ⊇ S ᵀ g
//! S Σ Sᵀ:                   ∂J/∂Σ ⊇ Sᵀ G S,   ∂J/∂β_{1..D} ⊇ 2 Σ Sᵀ G
//! k Σ_n w_n r_n r_nᵀ:       ∂J/∂w_n ⊇ k r_nᵀ G r_n − ⟨G, K⟩ (1 − D/N) / den  (den not floored)
//!                           ∂J/∂β ⊇ −2 k Σ_n w_n x̃_n (G r_n)ᵀ
//! dβ = A⁻¹ X̃ dW Rᵀ:         ∂J/∂w_n ⊇ x̃_nᵀ A⁻¹ (∂J/∂β) r_n
//! w_n = exp(e_n), e_n = −½ Σ_i (μ_i − x_ni)² / (c_n² + σ²_i):
//!                           ∂J/∂μ_i ⊇ Σ_n w_n ∂J/∂w_n ∂e_n/∂μ_i,  ∂J/∂Σ_ii ⊇ … ∂e_n/∂σ²_i
//! ```
//!
//! Where every weight underflowed and they were rescaled by the largest exponent, that
//! exponent's motion is included. [`Lwr::slope_adjoint`] is the same backward pass for
//! `⟨M, S⟩` (what a state-change model around LWR needs).

use nalgebra::{DMatrix, DVector};

use crate::error::{Result, check_dim};
use crate::gaussian::Gaussian;
use crate::lwr::{LocalFit, Lwr, MeanGradient, augmented};
use crate::model::{LearningModel, MomentAdjoint};

impl Lwr {
    /// The sensitivities of a scalar to the input's `(μ, Σ)` from those to the prediction's
    /// `(E[y], cov[y])` (module docs).
    ///
    /// # Errors
    /// As [`crate::ProcessModel::predict`]; output sensitivities of the wrong shape.
    pub fn moment_adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        self.check_query(x)?;
        output.check("output sensitivities", self.output_dim)?;
        let (d, n) = (self.input_dim, self.num_samples());
        let var = x.variances();
        let fit = self.local_fit(x.mean(), &var)?;
        let g = crate::adjoint::symmetric(output.cov.clone());
        let slope = fit.beta.rows(0, d).transpose();
        let mut total = MomentAdjoint {
            mean: slope.tr_mul(&output.mean),
            cov: slope.tr_mul(&(&g * &slope)),
        };
        let mut d_beta = augmented(x.mean()) * output.mean.transpose();
        let mut rows = d_beta.rows_mut(0, d);
        rows += x.cov() * slope.tr_mul(&g) * 2.0;
        // The residual covariance k Σ w_n r_n r_nᵀ.
        let trace_w: f64 = fit.weights.iter().sum();
        let raw_denom = trace_w * (1.0 - d as f64 / n as f64);
        let denom = raw_denom.max(self.params.var_floor);
        let k = self.noise_scale.powi(2) / denom;
        let g_r = &g * &fit.residuals; // column n: G r_n
        let quad: Vec<f64> = (0..n)
            .map(|i| fit.residuals.column(i).dot(&g_r.column(i)))
            .collect();
        let inner: f64 = quad
            .iter()
            .zip(&fit.weights)
            .map(|(q, w)| q * w)
            .sum::<f64>()
            * k;
        let through_denom = if raw_denom > self.params.var_floor {
            -inner / denom * (1.0 - d as f64 / n as f64)
        } else {
            0.0
        };
        let mut d_w: Vec<f64> = quad.iter().map(|q| k * q + through_denom).collect();
        for (i, &w) in fit.weights.iter().enumerate() {
            d_beta.ger(-2.0 * k * w, &self.design.column(i), &g_r.column(i), 1.0);
        }
        self.add_beta_to_weights(&fit, &d_beta, &mut d_w);
        self.add_weights_to_input(x.mean(), &var, &fit, &d_w, &mut total);
        total.cov = crate::adjoint::symmetric(total.cov);
        Ok(total)
    }

    /// The sensitivities of `⟨M, J⟩` for the reported Jacobian `J`: in closed form for the
    /// local slope; differences of [`Self::moment_adjoint`] for the exact gradient.
    pub(crate) fn slope_adjoint(
        &self,
        x: &Gaussian,
        weight: &DMatrix<f64>,
    ) -> Result<MomentAdjoint> {
        self.check_query(x)?;
        check_dim("Jacobian weight rows", self.output_dim, weight.nrows())?;
        check_dim("Jacobian weight columns", self.input_dim, weight.ncols())?;
        if self.params.gradient == MeanGradient::Exact {
            return crate::model::differenced_weight_adjoint(x, weight, |at, seed| {
                self.moment_adjoint(at, seed)
            });
        }
        let d = self.input_dim;
        let var = x.variances();
        let fit = self.local_fit(x.mean(), &var)?;
        let mut d_beta = DMatrix::zeros(d + 1, self.output_dim);
        d_beta.rows_mut(0, d).copy_from(&weight.transpose());
        let mut d_w = vec![0.0; self.num_samples()];
        self.add_beta_to_weights(&fit, &d_beta, &mut d_w);
        let mut total = MomentAdjoint::zeros(d);
        self.add_weights_to_input(x.mean(), &var, &fit, &d_w, &mut total);
        Ok(total)
    }

    /// `∂J/∂w_n += x̃_nᵀ A⁻¹ (∂J/∂β) r_n`.
    fn add_beta_to_weights(&self, fit: &LocalFit, d_beta: &DMatrix<f64>, d_w: &mut [f64]) {
        let z = fit.gram.solve(d_beta); // (D+1) × D_y
        let zr = &z * &fit.residuals; // column n: Z r_n
        for (i, dw) in d_w.iter_mut().enumerate() {
            *dw += self.design.column(i).dot(&zr.column(i));
        }
    }

    /// From the weights' sensitivities to the input's mean and variances (and the largest
    /// exponent's motion when the weights were rescaled).
    fn add_weights_to_input(
        &self,
        mu: &DVector<f64>,
        var: &DVector<f64>,
        fit: &LocalFit,
        d_w: &[f64],
        total: &mut MomentAdjoint,
    ) {
        let d = self.input_dim;
        let mut d_e: Vec<f64> = d_w.iter().zip(&fit.weights).map(|(a, w)| a * w).collect();
        if let Some(top) = fit.rescaled_by {
            let sum: f64 = d_e.iter().sum();
            d_e[top] -= sum;
        }
        for (i, &de) in d_e.iter().enumerate() {
            if de == 0.0 {
                continue;
            }
            let x = self.design.column(i);
            let c2 = self.width_of(self.nearest[i]).powi(2);
            for dim in 0..d {
                let (diff, wide) = (mu[dim] - x[dim], c2 + var[dim]);
                total.mean[dim] -= de * diff / wide;
                total.cov[(dim, dim)] += de * 0.5 * diff * diff / (wide * wide);
            }
        }
    }
}
