//! Minibatch training of an [`Mlp`]: losses, optimisers and the early-stopping rule.
//!
//! Losses, over a minibatch of `N` samples with `D` outputs:
//!
//! * squared error `L = 1/(N D) Σ (F(x_n) − y_n)²` for the mean network `F`;
//! * the asymmetric loss of Eq. 23 for the error network `ΔF`:
//!   `L = 1/(N D) Σ [max(0, Δy − ΔF(x))² + β min(0, Δy − ΔF(x))²]`, `0 < β < 1`.
//!
//! Dropout (inverted: kept units scaled by `1/(1 − p)`) follows every hidden ReLU during
//! training only. Optimisers: AdaDelta (`ρ = 0.9`, `ε = 1e-6`, the authors' setting and the
//! default) or Adam. Early stop (METHOD.md 1): every `check_every` updates the mean loss
//! `m` of those updates feeds an exponential moving average with rate `α`; its running
//! variance `v ← (1 − α) v + α (m − mean_old)²` starts at `(init_std_factor · stop_std)²`,
//! and training stops once `√v < stop_std`, or after `max_updates` updates.

use nalgebra::{DMatrix, DVector};
use rand::RngExt;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_positive};
use crate::nn::mlp::Mlp;

/// The training objective.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Loss {
    /// Mean squared error.
    Squared,
    /// Eq. 23 with the given `β ∈ (0, 1)`: under-prediction costs `1/β` times more.
    Asymmetric {
        /// Weight of over-prediction.
        beta: f64,
    },
}

impl Loss {
    /// Loss value and `∂L/∂prediction` for predictions `f` and targets `y` (`D × N`).
    pub(crate) fn value_and_grad(&self, f: &DMatrix<f64>, y: &DMatrix<f64>) -> (f64, DMatrix<f64>) {
        let scale = 1.0 / (f.len() as f64);
        let mut grad = DMatrix::zeros(f.nrows(), f.ncols());
        let mut total = 0.0;
        for ((g, &fv), &yv) in grad.iter_mut().zip(f.iter()).zip(y.iter()) {
            let e = yv - fv;
            let (l, dl_de) = match *self {
                Loss::Squared => (e * e, 2.0 * e),
                Loss::Asymmetric { .. } if e >= 0.0 => (e * e, 2.0 * e),
                Loss::Asymmetric { beta } => (beta * e * e, 2.0 * beta * e),
            };
            total += l;
            *g = -dl_de * scale;
        }
        (total * scale, grad)
    }

    fn validate(&self) -> Result<()> {
        match *self {
            Loss::Asymmetric { beta } if !(beta > 0.0 && beta < 1.0) => {
                Err(Error::invalid("beta", format!("{beta} is not in (0, 1)")))
            }
            _ => Ok(()),
        }
    }
}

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

    fn validate(&self) -> Result<()> {
        let unit = |name: &str, v: f64| {
            if v > 0.0 && v < 1.0 {
                Ok(())
            } else {
                Err(Error::invalid(name, format!("{v} is not in (0, 1)")))
            }
        };
        match *self {
            Optimizer::AdaDelta { rho, eps } => unit("rho", rho).and(check_positive("eps", eps)),
            Optimizer::Adam {
                lr,
                beta1,
                beta2,
                eps,
            } => check_positive("lr", lr)
                .and(unit("beta1", beta1))
                .and(unit("beta2", beta2))
                .and(check_positive("eps", eps)),
        }
    }
}

/// Training hyper-parameters; defaults are the authors' (METHOD.md 1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainParams {
    /// The optimiser.
    pub optimizer: Optimizer,
    /// Minibatch size (10).
    pub batch_size: usize,
    /// Maximum updates per training call (5000).
    pub max_updates: usize,
    /// Dropout probability after each hidden ReLU, training only (0.01).
    pub dropout: f64,
    /// Updates between early-stopping checks (50).
    pub check_every: usize,
    /// Rate of the loss moving average (0.4).
    pub ema_alpha: f64,
    /// Stop once the moving std-dev of the loss is below this (1e-3).
    pub stop_std: f64,
    /// Initial moving std-dev, as a multiple of `stop_std` (2).
    pub init_std_factor: f64,
    /// L2 penalty `λ/2 ‖W‖²` on the weights (not the biases) added to the loss (0, as the
    /// authors; a small value limits overfitting of noisy data by wide networks).
    #[serde(default)]
    pub weight_decay: f64,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            optimizer: Optimizer::PAPER,
            batch_size: 10,
            max_updates: 5000,
            dropout: 0.01,
            check_every: 50,
            ema_alpha: 0.4,
            stop_std: 1e-3,
            init_std_factor: 2.0,
            weight_decay: 0.0,
        }
    }
}

impl TrainParams {
    /// Checks every value; called before any training.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad value.
    pub fn validate(&self) -> Result<()> {
        self.optimizer.validate()?;
        if self.batch_size == 0 {
            return Err(Error::invalid("batch_size", "must be at least 1"));
        }
        if self.check_every == 0 {
            return Err(Error::invalid("check_every", "must be at least 1"));
        }
        if !(0.0..1.0).contains(&self.dropout) {
            return Err(Error::invalid(
                "dropout",
                format!("{} is not in [0, 1)", self.dropout),
            ));
        }
        if !(self.ema_alpha > 0.0 && self.ema_alpha <= 1.0) {
            return Err(Error::invalid(
                "ema_alpha",
                format!("{} is not in (0, 1]", self.ema_alpha),
            ));
        }
        if !(self.stop_std >= 0.0 && self.stop_std.is_finite()) {
            return Err(Error::invalid(
                "stop_std",
                format!("{} is not a non-negative number", self.stop_std),
            ));
        }
        if !(self.weight_decay >= 0.0 && self.weight_decay.is_finite()) {
            return Err(Error::invalid(
                "weight_decay",
                format!("{} is not a non-negative number", self.weight_decay),
            ));
        }
        if !(self.init_std_factor >= 0.0 && self.init_std_factor.is_finite()) {
            return Err(Error::invalid(
                "init_std_factor",
                "must be a non-negative number",
            ));
        }
        Ok(())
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
    fn ensure_shape(&mut self, net: &Mlp) {
        let fits = self.first.len() == net.layers.len()
            && self
                .first
                .iter()
                .zip(&net.layers)
                .all(|((w, _), l)| w.shape() == l.w.shape());
        if !fits {
            let zeros = || {
                net.layers
                    .iter()
                    .map(|l| (l.w.map(|_| 0.0), l.b.map(|_| 0.0)))
                    .collect::<Vec<_>>()
            };
            self.first = zeros();
            self.second = zeros();
            self.steps = 0;
        }
    }
}

/// What one training call did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrainReport {
    /// Updates performed.
    pub updates: usize,
    /// Mean loss over the last check window (or all updates if fewer).
    pub final_loss: f64,
    /// Whether the early-stopping rule fired.
    pub converged: bool,
}

/// Gradients of one minibatch, per layer (weights, bias).
type Grads = Vec<(DMatrix<f64>, DVector<f64>)>;

/// Trains `net` on the columns of `x` (`D_x × N`) and `y` (`D_y × N`), warm-starting from
/// its current weights and `state`.
///
/// # Errors
/// Invalid parameters or loss, mismatched shapes, or no samples.
pub fn train<R: rand::Rng + ?Sized>(
    net: &mut Mlp,
    state: &mut OptimizerState,
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    loss: Loss,
    params: &TrainParams,
    rng: &mut R,
) -> Result<TrainReport> {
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
    let mut grads: Grads = net
        .layers
        .iter()
        .map(|l| (l.w.map(|_| 0.0), l.b.map(|_| 0.0)))
        .collect();
    let mut order: Vec<usize> = (0..x.ncols()).collect();
    let mut cursor = order.len();
    let mut stopper = EarlyStop::new(params);
    let mut window = (0.0, 0usize);
    let mut last_mean = f64::NAN;
    let mut updates = 0;
    let mut converged = false;
    while updates < params.max_updates {
        let batch = next_batch(&mut order, &mut cursor, params.batch_size, rng);
        let xb = x.select_columns(&batch);
        let yb = y.select_columns(&batch);
        let l = loss_and_grads(net, &xb, &yb, loss, params.dropout, rng, &mut grads);
        if params.weight_decay > 0.0 {
            for ((gw, _), layer) in grads.iter_mut().zip(&net.layers) {
                *gw += &layer.w * params.weight_decay;
            }
        }
        apply_update(net, state, &grads, &params.optimizer);
        updates += 1;
        window = (window.0 + l, window.1 + 1);
        if window.1 == params.check_every {
            last_mean = window.0 / window.1 as f64;
            window = (0.0, 0);
            if stopper.update(last_mean) {
                converged = true;
                break;
            }
        }
    }
    for layer in net.layers_mut() {
        layer.refresh();
    }
    let final_loss = if window.1 > 0 && last_mean.is_nan() {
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
        converged,
    })
}

fn next_batch<R: rand::Rng + ?Sized>(
    order: &mut [usize],
    cursor: &mut usize,
    size: usize,
    rng: &mut R,
) -> Vec<usize> {
    let size = size.min(order.len());
    if *cursor + size > order.len() {
        order.shuffle(rng);
        *cursor = 0;
    }
    let batch = order[*cursor..*cursor + size].to_vec();
    *cursor += size;
    batch
}

struct EarlyStop {
    alpha: f64,
    stop_std: f64,
    mean: Option<f64>,
    var: f64,
}

impl EarlyStop {
    fn new(p: &TrainParams) -> Self {
        EarlyStop {
            alpha: p.ema_alpha,
            stop_std: p.stop_std,
            mean: None,
            var: (p.init_std_factor * p.stop_std).powi(2),
        }
    }

    /// Feeds one window mean; true when training should stop.
    fn update(&mut self, m: f64) -> bool {
        match self.mean {
            None => self.mean = Some(m),
            Some(old) => {
                self.var = (1.0 - self.alpha) * self.var + self.alpha * (m - old).powi(2);
                self.mean = Some((1.0 - self.alpha) * old + self.alpha * m);
            }
        }
        self.var.sqrt() < self.stop_std
    }
}

/// Forward with dropout, loss, and backpropagation for one minibatch.
fn loss_and_grads<R: rand::Rng + ?Sized>(
    net: &Mlp,
    xb: &DMatrix<f64>,
    yb: &DMatrix<f64>,
    loss: Loss,
    dropout: f64,
    rng: &mut R,
    grads: &mut Grads,
) -> f64 {
    let (hidden, out) = net.split();
    let keep_scale = 1.0 / (1.0 - dropout);
    // inputs[i] is the input of layer i; gates[i] = step(p_i) · mask_i / (1 − p).
    let mut inputs = vec![xb.clone()];
    let mut gates = Vec::with_capacity(hidden.len());
    for layer in hidden {
        let p = layer.affine(inputs.last().expect("inputs start non-empty"));
        let gate = p.map(|v| {
            let kept = dropout == 0.0 || rng.random::<f64>() >= dropout;
            if v > 0.0 && kept { keep_scale } else { 0.0 }
        });
        inputs.push(p.component_mul(&gate));
        gates.push(gate);
    }
    let f = out.affine(inputs.last().expect("inputs start non-empty"));
    let (l, mut delta) = loss.value_and_grad(&f, yb);
    // Gradients go into the caller's buffers: no large allocation per update.
    for (i, layer) in net.layers.iter().enumerate().rev() {
        let (gw, gb) = &mut grads[i];
        gw.gemm(1.0, &delta, &inputs[i].transpose(), 0.0);
        for (g, row) in gb.iter_mut().zip(delta.row_iter()) {
            *g = row.sum();
        }
        if i > 0 {
            delta = layer.w.tr_mul(&delta).component_mul(&gates[i - 1]);
        }
    }
    l
}

fn apply_update(net: &mut Mlp, state: &mut OptimizerState, grads: &Grads, opt: &Optimizer) {
    state.steps += 1;
    let steps = state.steps;
    for (((layer, (gw, gb)), first), second) in net
        .layers
        .iter_mut()
        .zip(grads)
        .zip(state.first.iter_mut())
        .zip(state.second.iter_mut())
    {
        step_params(
            layer.w.as_mut_slice(),
            gw.as_slice(),
            first.0.as_mut_slice(),
            second.0.as_mut_slice(),
            opt,
            steps,
        );
        step_params(
            layer.b.as_mut_slice(),
            gb.as_slice(),
            first.1.as_mut_slice(),
            second.1.as_mut_slice(),
            opt,
            steps,
        );
    }
}

fn step_params(
    x: &mut [f64],
    g: &[f64],
    s1: &mut [f64],
    s2: &mut [f64],
    opt: &Optimizer,
    steps: u64,
) {
    match *opt {
        Optimizer::AdaDelta { rho, eps } => adadelta_step(x, g, s1, s2, rho, eps),
        Optimizer::Adam {
            lr,
            beta1,
            beta2,
            eps,
        } => {
            let t = steps.min(i32::MAX as u64) as i32;
            let corrections = (1.0 - beta1.powi(t), 1.0 - beta2.powi(t));
            adam_step(x, g, s1, s2, lr, (beta1, beta2), corrections, eps);
        }
    }
}

/// One AdaDelta update (Zeiler 2012, Algorithm 1); vectorised per instruction set.
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx", "aarch64+neon"))]
fn adadelta_step(x: &mut [f64], g: &[f64], eg2: &mut [f64], edx2: &mut [f64], rho: f64, eps: f64) {
    for (((x, &g), eg2), edx2) in x.iter_mut().zip(g).zip(eg2.iter_mut()).zip(edx2.iter_mut()) {
        *eg2 = rho * *eg2 + (1.0 - rho) * g * g;
        let dx = -((*edx2 + eps) / (*eg2 + eps)).sqrt() * g;
        *edx2 = rho * *edx2 + (1.0 - rho) * dx * dx;
        *x += dx;
    }
}

/// One Adam update with bias corrections `(1 − β1^t, 1 − β2^t)`.
#[allow(clippy::too_many_arguments)]
#[multiversion::multiversion(targets("x86_64+avx2+fma", "x86_64+avx", "aarch64+neon"))]
fn adam_step(
    x: &mut [f64],
    g: &[f64],
    m: &mut [f64],
    v: &mut [f64],
    lr: f64,
    (beta1, beta2): (f64, f64),
    (c1, c2): (f64, f64),
    eps: f64,
) {
    for (((x, &g), m), v) in x.iter_mut().zip(g).zip(m.iter_mut()).zip(v.iter_mut()) {
        *m = beta1 * *m + (1.0 - beta1) * g;
        *v = beta2 * *v + (1.0 - beta2) * g * g;
        *x -= lr * (*m / c1) / ((*v / c2).sqrt() + eps);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nn::mlp::Init;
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
            let mut grads: Grads = net
                .layers
                .iter()
                .map(|l| (l.w.map(|_| 0.0), l.b.map(|_| 0.0)))
                .collect();
            loss_and_grads(&net, &x, &y, loss, 0.0, &mut rng, &mut grads);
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
