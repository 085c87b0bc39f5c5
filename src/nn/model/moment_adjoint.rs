//! [`NnModel::moment_adjoint`]: reverse mode through the whole prediction of the network
//! model — the standardisation, the mean network's diagonal propagation
//! ([`crate::nn::propagate_adjoint`](super::super::moment_adjoint)), the affine part with its cross
//! covariance and PSD projection, and the model error `Q(μ) = diag(s ΔF(μ))²`.
//!
//! In standardised units (`μ̃ = (μ − c) / σ_x`, `Σ̃ = diag(σ_x)⁻¹ Σ diag(σ_x)⁻¹`, output
//! sensitivities `g̃ = σ_y ∘ g`, `G̃ = diag(σ_y) G diag(σ_y)`):
//!
//! ```text
//! ∂J/∂μ̃ ⊇ s J_ΔFᵀ (2 s ΔF(μ̃) ∘ diag G̃)                      the model error, at the mean
//! C = cov[MLP] + A Σ̃ Aᵀ + A Σ̃ Jᵀ + J Σ̃ Aᵀ,  Ĝ = P*(C; G̃)       the affine part (P* the
//!                                                                 projection's adjoint)
//! ∂J/∂μ̃ ⊇ Aᵀ g̃,   ∂J/∂Σ̃ ⊇ Aᵀ Ĝ A + Aᵀ Ĝ J + Jᵀ Ĝ A
//! ∂J/∂(μ̃, Σ̃) ⊇ ∇⟨2 Ĝ A Σ̃, J⟩                                  J = ∂E[MLP]/∂μ̃ moves too
//! ∂J/∂(μ̃, Σ̃) ⊇ MLP*(g̃, Ĝ)                                      the network's adjoint
//! ```
//!
//! The curvature term `∇⟨M, J⟩` is the one part not in closed form: central differences
//! of the network's analytic adjoint along the `≤ D_y` singular directions of `M`
//! ([`ProcessModel::jacobian_adjoint`](crate::ProcessModel::jacobian_adjoint)'s default),
//! accurate to about `1e-8` relative. Then `∂J/∂μ = ∂J/∂μ̃ ⊘ σ_x` and
//! `∂J/∂Σ_ij = ∂J/∂Σ̃_ij / (σ_xi σ_xj)`.

use nalgebra::{DMatrix, DVector};

use crate::adjoint::nearest_psd_adjoint;
use crate::error::{Result, check_dim};
use crate::gaussian::{CovStructure, Gaussian};
use crate::model::differenced_weight_adjoint;
use crate::model::{MomentAdjoint, ProcessModel, no_adjoint};
use crate::nn::model::NnModel;
use crate::nn::model::scale_gaussian;
use crate::nn::propagate::{MeanGradient, Propagation};

impl NnModel {
    /// The sensitivities of a scalar to the input's `(μ, Σ)` from those to the prediction's
    /// `(E[y], cov[y])` ([`ProcessModel::adjoint`]; module docs for the math).
    ///
    /// # Errors
    /// As [`ProcessModel::predict`]; the correlated mode (no adjoint); output
    /// sensitivities of the wrong shape or not finite.
    pub fn moment_adjoint(&self, x: &Gaussian, output: &MomentAdjoint) -> Result<MomentAdjoint> {
        if self.params.propagation != Propagation::Diagonal {
            return Err(no_adjoint("a network model in the correlated mode"));
        }
        self.check_query(x)?;
        output.check("output sensitivities", self.output_dim())?;
        let (sx, sy) = (&self.input_scaling, &self.output_scaling);
        let xn = scale_gaussian(x, sx)?;
        let dy = self.output_dim();
        let g = DVector::from_fn(dy, |i, _| output.mean[i] * sy.scale[i]);
        let big_g = DMatrix::from_fn(dy, dy, |i, j| {
            0.5 * (output.cov[(i, j)] + output.cov[(j, i)]) * sy.scale[i] * sy.scale[j]
        });
        let mut total = self.error_adjoint(&xn, &big_g);
        let net_cov_seed = match &self.affine {
            None => big_g,
            Some(affine) => {
                let m = self.mean_net.propagate(
                    &xn,
                    Propagation::Diagonal,
                    Some(MeanGradient::Exact),
                )?;
                let j = m.jacobian.expect("requested");
                let sigma = xn.cov();
                let seed = if xn.structure() == CovStructure::Zero {
                    big_g
                } else {
                    let pre = affine.combined_cov(sigma, &m.cov, Some(&j));
                    nearest_psd_adjoint(&pre, &big_g)
                };
                let a = &affine.a;
                total.mean += a.tr_mul(&g);
                let ga = &seed * a;
                total.cov += a.tr_mul(&ga) + a.tr_mul(&(&seed * &j)) + j.tr_mul(&ga);
                let weight = &ga * sigma * 2.0;
                let net = &self.mean_net;
                let curvature = differenced_weight_adjoint(&xn, &weight, |at, s| {
                    Ok(net.diagonal_adjoint(at, s))
                })?;
                total.mean += curvature.mean;
                total.cov += curvature.cov;
                seed
            }
        };
        let seed = MomentAdjoint {
            mean: g,
            cov: net_cov_seed,
        };
        let net = self.mean_net.diagonal_adjoint(&xn, &seed);
        total.mean += net.mean;
        total.cov += net.cov;
        Ok(to_raw_units(total, &sx.scale))
    }

    /// The model error's part, `s J_ΔFᵀ (2 s ΔF(μ̃) ∘ diag G̃)`, in standardised units.
    fn error_adjoint(&self, xn: &Gaussian, big_g: &DMatrix<f64>) -> MomentAdjoint {
        let mu = xn.mean();
        let err = self
            .error_net
            .forward(mu)
            .expect("the prediction checked the input")
            * self.noise_scale;
        let v = DVector::from_fn(err.len(), |i, _| {
            2.0 * err[i] * big_g[(i, i)] * self.noise_scale
        });
        MomentAdjoint {
            mean: self.error_net.point_vjp(mu, &v),
            cov: DMatrix::zeros(mu.len(), mu.len()),
        }
    }

    /// [`ProcessModel::jacobian_adjoint`] of the network model: its default (differences of
    /// [`Self::moment_adjoint`]) when the reported Jacobian is the exact one.
    pub(crate) fn checked_jacobian_adjoint(
        &self,
        x: &Gaussian,
        weight: &DMatrix<f64>,
    ) -> Result<MomentAdjoint> {
        if self.params.gradient != MeanGradient::Exact {
            return Err(no_adjoint(
                "a network model reporting the paper's gradient (not the derivative of its \
                 mean) as its Jacobian",
            ));
        }
        check_dim("Jacobian weight rows", self.output_dim(), weight.nrows())?;
        check_dim("Jacobian weight columns", self.input_dim(), weight.ncols())?;
        differenced_weight_adjoint(x, weight, |at, seed| self.moment_adjoint(at, seed))
    }
}

/// Standardised-input sensitivities to raw ones.
fn to_raw_units(mut adj: MomentAdjoint, scale: &[f64]) -> MomentAdjoint {
    let n = scale.len();
    for i in 0..n {
        adj.mean[i] /= scale[i];
        for j in 0..n {
            adj.cov[(i, j)] /= scale[i] * scale[j];
        }
    }
    adj.cov = crate::adjoint::symmetric(adj.cov);
    adj
}
