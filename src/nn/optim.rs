//! Optimisers for [`train`](crate::nn::train()): AdaDelta (the authors') and Adam, with a
//! step-size multiplier for the plateau schedule of
//! [`StopRule::Plateau`](crate::nn::StopRule::Plateau).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::check::{UNIT_OPEN, in_range, join, positive};
use crate::error::{Error, Result};
use crate::nn::backprop::Grads;
use crate::nn::mlp::Mlp;

/// The optimiser and its settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Optimizer {
    /// AdaDelta (Zeiler 2012).
    AdaDelta {
        /// Decay of the running averages.
        rho: f64,
        /// Conditioning constant.
        eps: f64,
    },
    /// Adam (Kingma & Ba 2015).
    Adam {
        /// Step size.
        lr: f64,
        /// Decay of the first moment.
        beta1: f64,
        /// Decay of the second moment.
        beta2: f64,
        /// Conditioning constant.
        eps: f64,
    },
}

impl Optimizer {
    /// The authors' AdaDelta: `ρ = 0.9`, `ε = 1e-6`.
    pub const PAPER: Optimizer = Optimizer::AdaDelta {
        rho: 0.9,
        eps: 1e-6,
    };
    /// Adam with its customary defaults.
    pub const ADAM: Optimizer = Optimizer::Adam {
        lr: 1e-3,
        beta1: 0.9,
        beta2: 0.999,
        eps: 1e-8,
    };

    /// Checks every value; `path` names the optimiser in errors (`train.optimizer`).
    pub(crate) fn validate_at(&self, path: &str) -> Result<()> {
        let at = |name: &str| join(path, name);
        match *self {
            Optimizer::AdaDelta { rho, eps } => {
                in_range(&at("rho"), rho, UNIT_OPEN)?;
                positive(&at("eps"), eps)
            }
            Optimizer::Adam {
                lr,
                beta1,
                beta2,
                eps,
            } => {
                positive(&at("lr"), lr)?;
                in_range(&at("beta1"), beta1, UNIT_OPEN)?;
                in_range(&at("beta2"), beta2, UNIT_OPEN)?;
                positive(&at("eps"), eps)
            }
        }
    }
}

/// Per-parameter optimiser accumulators, kept across warm-started training calls.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct OptimizerState {
    /// First accumulator per layer (AdaDelta: E[g²]; Adam: m), weights then bias.
    first: Vec<(DMatrix<f64>, DVector<f64>)>,
    /// Second accumulator per layer (AdaDelta: E[Δx²]; Adam: v).
    second: Vec<(DMatrix<f64>, DVector<f64>)>,
    /// Updates taken so far (Adam's bias correction).
    steps: u64,
}

impl OptimizerState {
    /// Resets the accumulators when they do not fit `net` (a new or resized network).
    pub(crate) fn ensure_shape(&mut self, net: &Mlp) {
        let fits = self.first.len() == net.layers.len()
            && self.second.len() == net.layers.len()
            && self
                .first
                .iter()
                .chain(&self.second)
                .zip(net.layers.iter().chain(&net.layers))
                .all(|((w, b), l)| w.shape() == l.w.shape() && b.len() == l.b.len());
        if !fits {
            self.first = crate::nn::backprop::zeros_like(net);
            self.second = crate::nn::backprop::zeros_like(net);
            self.steps = 0;
        }
    }

    /// Checks a loaded state against its network: empty (fresh) or one accumulator pair of
    /// the right shapes per layer, all finite.
    pub(crate) fn validate_for(&self, net: &Mlp, what: &str) -> Result<()> {
        if self.first.is_empty() && self.second.is_empty() {
            return Ok(());
        }
        let layers = net.layers.len();
        if self.first.len() != layers || self.second.len() != layers {
            return Err(Error::Serialization(format!(
                "{what}: optimiser state for {} / {} layers, the network has {layers}",
                self.first.len(),
                self.second.len()
            )));
        }
        for (k, ((w, b), l)) in self
            .first
            .iter()
            .chain(&self.second)
            .zip(net.layers.iter().chain(&net.layers))
            .enumerate()
        {
            if w.shape() != l.w.shape() || b.len() != l.b.len() {
                return Err(Error::Serialization(format!(
                    "{what}: optimiser accumulator {k} is {:?} + {}, its layer {:?} + {}",
                    w.shape(),
                    b.len(),
                    l.w.shape(),
                    l.b.len()
                )));
            }
            crate::error::check_finite(what, w.iter().chain(b.iter()))?;
        }
        Ok(())
    }

    /// One update of every parameter of `net` along `grads` plus the weight decay
    /// `decay · W` (weights only), the step multiplied by `scale`.
    pub(crate) fn step(
        &mut self,
        net: &mut Mlp,
        grads: &Grads,
        opt: &Optimizer,
        (scale, decay): (f64, f64),
    ) {
        self.steps += 1;
        let t = self.steps.min(i32::MAX as u64) as i32;
        let opt = match *opt {
            Optimizer::Adam {
                lr,
                beta1,
                beta2,
                eps,
            } => Step::Adam {
                lr: lr * scale,
                betas: (beta1, beta2),
                corrections: (1.0 - beta1.powi(t), 1.0 - beta2.powi(t)),
                eps,
            },
            Optimizer::AdaDelta { rho, eps } => Step::AdaDelta { rho, eps, scale },
        };
        for (((layer, (gw, gb)), first), second) in net
            .layers
            .iter_mut()
            .zip(grads)
            .zip(self.first.iter_mut())
            .zip(self.second.iter_mut())
        {
            opt.apply(
                layer.w.as_mut_slice(),
                gw.as_slice(),
                (first.0.as_mut_slice(), second.0.as_mut_slice()),
                decay,
            );
            opt.apply(
                layer.b.as_mut_slice(),
                gb.as_slice(),
                (first.1.as_mut_slice(), second.1.as_mut_slice()),
                0.0,
            );
        }
    }
}

/// One update's constants.
enum Step {
    AdaDelta {
        rho: f64,
        eps: f64,
        scale: f64,
    },
    Adam {
        lr: f64,
        betas: (f64, f64),
        corrections: (f64, f64),
        eps: f64,
    },
}

impl Step {
    fn apply(&self, x: &mut [f64], g: &[f64], (s1, s2): (&mut [f64], &mut [f64]), decay: f64) {
        match *self {
            Step::AdaDelta { rho, eps, scale } => {
                adadelta_step(x, g, s1, s2, (rho, eps, scale), decay)
            }
            Step::Adam {
                lr,
                betas,
                corrections,
                eps,
            } => adam_step(x, g, s1, s2, (lr, eps, decay), betas, corrections),
        }
    }
}

/// One AdaDelta update (Zeiler 2012, Algorithm 1), the applied step scaled by `scale`
/// ([`crate::linalg::adadelta_update`]).
fn adadelta_step(
    x: &mut [f64],
    g: &[f64],
    eg2: &mut [f64],
    edx2: &mut [f64],
    (rho, eps, scale): (f64, f64, f64),
    decay: f64,
) {
    let step = crate::linalg::AdaDeltaStep {
        rho,
        eps,
        scale,
        decay,
    };
    crate::linalg::adadelta_update(crate::linalg::Isa::detect(), x, g, eg2, edx2, &step);
}

/// One Adam update with bias corrections `(1 − β1^t, 1 − β2^t)`, the gradient plus
/// `decay · x` ([`crate::linalg::adam_update`]: on AVX-512 the square root and division
/// by Newton steps on the FMA units, agreeing with the exact ones to a few ulp).
fn adam_step(
    x: &mut [f64],
    g: &[f64],
    m: &mut [f64],
    v: &mut [f64],
    (lr, eps, decay): (f64, f64, f64),
    betas: (f64, f64),
    (c1, c2): (f64, f64),
) {
    let step = crate::linalg::AdamStep {
        step: lr / c1,
        inv_c2: 1.0 / c2,
        betas,
        eps,
        decay,
    };
    crate::linalg::adam_update(crate::linalg::Isa::detect(), x, g, m, v, &step);
}
