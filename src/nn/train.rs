//! Training of an [`Mlp`]: losses, the stopping rules and the two presets.
//!
//! Losses, over a minibatch of `N` samples with `D` outputs:
//!
//! * squared error `L = 1/(N D) Σ (F(x_n) − y_n)²` for the mean network `F`;
//! * the asymmetric loss of Eq. 23 for the error network `ΔF`:
//!   `L = 1/(N D) Σ [max(0, Δy − ΔF(x))² + β min(0, Δy − ΔF(x))²]`, `0 < β < 1`;
//!
//! plus, optionally, `λ/2 Σ ‖W_i‖²` over the weights (not the biases). Dropout (inverted:
//! kept units scaled by `1/(1 − p)`) follows every hidden ReLU during training only.
//!
//! Two presets:
//!
//! * [`TrainConfig::paper`], the authors' settings (Section II and their code): AdaDelta
//!   (`ρ = 0.9`, `ε = 1e-6`), minibatches of 10, dropout 0.01, at most 5000 updates, and
//!   their early stop [`StopRule::LossSpread`]: every `check_every` updates the window's
//!   mean loss `m` feeds a moving average with rate `α` whose running variance
//!   `v ← (1 − α) v + α (m − mean_old)²` starts at `(init_std_factor · stop_std)²`; training
//!   stops once `√v < stop_std`. That fires when the loss is *flat in absolute terms*, which
//!   for a loss of 1e-2 still falling by 1 % per window is long before convergence.
//! * [`TrainConfig::default`], the settings the on-line learner uses (a deviation from the
//!   paper, measured in `docs/model-learning.md`): Adam on the full data set while it has
//!   at most `batch_size` samples, weight decay, no dropout, and [`StopRule::Plateau`], a
//!   convergence test: every `check_every` updates the window's mean objective is compared
//!   with the best so far; an improvement of less than `rel_tol` (relative) halves the step
//!   size, and the fit has converged when it stalls again after `halvings` halvings (or the
//!   data loss falls below `abs_tol`: the targets are fitted to that tolerance). At the final step size the objective then changes by
//!   less than `rel_tol` per window: a relative-tolerance convergence criterion on the
//!   objective actually minimised, independent of its scale.

use std::time::Instant;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::check::{Interval, at_least, in_range, join, non_negative};
use crate::error::{Error, Result};
use crate::model::FitStopReason;
use crate::nn::backprop::Workspace;
pub use crate::nn::loss::Loss;
use crate::nn::minibatches::{Batches, Stopper};
use crate::nn::mlp::Mlp;
pub use crate::nn::optim::{Optimizer, OptimizerState};
pub use crate::nn::stop::StopRule;

/// Training hyper-parameters; [`Default`] is the on-line learner's preset,
/// [`TrainConfig::paper`] the authors' (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// The optimiser.
    pub optimizer: Optimizer,
    /// Minibatch size; a data set no larger is trained on in full batches.
    pub batch_size: usize,
    /// Maximum updates per training call.
    pub max_updates: usize,
    /// Dropout probability after each hidden ReLU, training only.
    pub dropout: f64,
    /// Updates per window of the stopping rule.
    pub check_every: usize,
    /// When training ends before `max_updates`.
    pub stop: StopRule,
    /// L2 penalty `λ/2 ‖W‖²` on the weights (not the biases) added to the objective.
    pub weight_decay: f64,
}

impl TrainConfig {
    /// The authors' settings: AdaDelta, minibatch 10, at most 5000 updates, dropout 0.01,
    /// their early stop every 50 updates, no weight decay.
    pub fn paper() -> Self {
        TrainConfig {
            optimizer: Optimizer::PAPER,
            batch_size: 10,
            max_updates: 5000,
            dropout: 0.01,
            check_every: 50,
            stop: StopRule::PAPER,
            weight_decay: 0.0,
        }
    }

    /// Same settings, always `updates` updates (no early stop).
    pub fn fixed_updates(mut self, updates: usize) -> Self {
        self.max_updates = updates;
        self.stop = StopRule::None;
        self
    }

    /// Checks every value; called before any training.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) naming the first bad
    /// value.
    pub fn validate(&self) -> Result<()> {
        self.validate_at("")
    }

    /// [`Self::validate`], naming values under `path` (`error_train.stop.rel_tol`).
    pub(crate) fn validate_at(&self, path: &str) -> Result<()> {
        let at = |name: &str| join(path, name);
        self.optimizer.validate_at(&at("optimizer"))?;
        self.stop.validate_at(&at("stop"))?;
        at_least(&at("batch_size"), self.batch_size, 1)?;
        at_least(&at("check_every"), self.check_every, 1)?;
        in_range(
            &at("dropout"),
            self.dropout,
            Interval::closed_open(0.0, 1.0),
        )?;
        non_negative(&at("weight_decay"), self.weight_decay)
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            optimizer: Optimizer::Adam {
                lr: 3e-3,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-8,
            },
            batch_size: 64,
            max_updates: 2000,
            dropout: 0.0,
            check_every: 10,
            stop: StopRule::Plateau {
                rel_tol: 5e-3,
                halvings: 2,
                abs_tol: 1e-4,
            },
            weight_decay: 1e-3,
        }
    }
}

/// What one training call did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Updates performed.
    pub updates: usize,
    /// Mean data loss over the last window (or all updates if fewer), weight decay excluded.
    pub final_loss: f64,
    /// Why training ended.
    pub stop: FitStopReason,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Trains `net` on the columns of `x` (`D_x × N`) and `y` (`D_y × N`), warm-starting from
/// its current weights and `state`.
///
/// # Errors
/// Invalid parameters or loss, mismatched shapes, or no samples;
/// [`Error::NonFinite`] when the weights diverged (the network is then left as the failed
/// training made it: callers that need it back keep a copy, as [`crate::nn::NnModel`] does).
pub fn train<R: rand::Rng + ?Sized>(
    net: &mut Mlp,
    state: &mut OptimizerState,
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    loss: Loss,
    params: &TrainConfig,
    rng: &mut R,
) -> Result<TrainReport> {
    let start = Instant::now();
    params.validate()?;
    loss.validate()?;
    crate::error::check_dim("training inputs", net.input_dim(), x.nrows())?;
    crate::error::check_dim("training targets", net.output_dim(), y.nrows())?;
    crate::error::check_dim("training sample count", x.ncols(), y.ncols())?;
    if x.ncols() == 0 {
        return Err(Error::NotEnoughSamples {
            what: "training".into(),
            needed: 1,
            got: 0,
        });
    }
    state.ensure_shape(net);
    let mut batches = Batches::new(x.ncols(), params.batch_size);
    let mut ws = Workspace::new(net, batches.size);
    let full_batch = batches.size == x.ncols();
    if full_batch {
        ws.load(x, y, &batches.order);
    }
    let mut stopper = Stopper::new(&params.stop);
    let (mut window, mut last_mean) = ((0.0, 0usize), f64::NAN);
    let (mut updates, mut reason) = (0, FitStopReason::UpdateLimit);
    while updates < params.max_updates {
        if !full_batch {
            ws.load(x, y, batches.next(rng));
        }
        let l = ws.loss_and_grads(net, loss, params.dropout, rng);
        let decay = (stopper.step_scale, params.weight_decay);
        state.step(net, &ws.grads, &params.optimizer, decay);
        updates += 1;
        window = (window.0 + l, window.1 + 1);
        if window.1 == params.check_every {
            last_mean = window.0 / window.1 as f64;
            window = (0.0, 0);
            let objective = last_mean + 0.5 * params.weight_decay * weight_norm2(net);
            if let Some(r) = stopper.update(last_mean, objective) {
                reason = r;
                break;
            }
        }
    }
    for layer in net.layers_mut() {
        layer.refresh();
    }
    let weights = net.layers.iter().flat_map(|l| l.w.iter().chain(l.b.iter()));
    crate::error::check_finite("network weights after training (the fit diverged)", weights)?;
    let final_loss = if last_mean.is_nan() && window.1 > 0 {
        window.0 / window.1 as f64
    } else {
        last_mean
    };
    Ok(TrainReport {
        updates,
        final_loss: if final_loss.is_finite() {
            final_loss
        } else {
            0.0
        },
        stop: reason,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// `Σ_i ‖W_i‖²` over the weight matrices.
fn weight_norm2(net: &Mlp) -> f64 {
    net.layers.iter().map(|l| l.w.norm_squared()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::mlp::Init;
    use rand::RngExt;
    use rand::SeedableRng;
    use rand::rngs::Xoshiro256PlusPlus;

    fn net_and_batch() -> (Mlp, DMatrix<f64>, DMatrix<f64>) {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let net = Mlp::random(&[3, 7, 5, 2], Init::MEAN_NET, &mut rng).unwrap();
        let x = DMatrix::from_fn(3, 6, |_, _| rng.random_range(-1.0..1.0));
        let y = DMatrix::from_fn(2, 6, |_, _| rng.random_range(0.0..1.0));
        (net, x, y)
    }

    #[test]
    fn backprop_matches_finite_differences() {
        let (net, x, y) = net_and_batch();
        for loss in [Loss::Squared, Loss::Asymmetric { beta: 0.1 }] {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(0);
            let mut ws = Workspace::new(&net, x.ncols());
            ws.load(&x, &y, &(0..x.ncols()).collect::<Vec<_>>());
            ws.loss_and_grads(&net, loss, 0.0, &mut rng);
            let grads = &ws.grads;
            let value = |n: &Mlp| loss.value_and_grad(&n.forward_unchecked(&x), &y).0;
            let h = 1e-6;
            for (li, (gw, gb)) in grads.iter().enumerate() {
                for idx in 0..gw.len() + gb.len() {
                    let bump = |d: f64| {
                        let mut n = net.clone();
                        let l = &mut n.layers_mut()[li];
                        if idx < gw.len() {
                            l.w.as_mut_slice()[idx] += d
                        } else {
                            l.b[idx - gw.len()] += d
                        }
                        value(&n)
                    };
                    let fd = (bump(h) - bump(-h)) / (2.0 * h);
                    let an = if idx < gw.len() {
                        gw.as_slice()[idx]
                    } else {
                        gb[idx - gw.len()]
                    };
                    assert!(
                        (fd - an).abs() < 1e-7 * (1.0 + fd.abs()),
                        "layer {li} param {idx}: {an} vs {fd}"
                    );
                }
            }
        }
    }
}
