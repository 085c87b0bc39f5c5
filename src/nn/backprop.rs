//! One minibatch of training: the forward pass with dropout, the loss, and the gradients
//! of every weight and bias by back-propagation, all in buffers allocated once per
//! training call.
//!
//! With `P_i = W_i H_{i−1} + b_i 1ᵀ`, `H_i = relu(P_i) ∘ M_i / (1 − p)` (dropout mask `M_i`,
//! inverted scaling) and `δ` the loss gradient at the output:
//! `∂L/∂W_i = δ_i H_{i−1}ᵀ`, `∂L/∂b_i = δ_i 1`, `δ_{i−1} = (W_iᵀ δ_i) ∘ G_{i−1}` with the
//! gates `G = step(P) ∘ M / (1 − p)`.

use nalgebra::{DMatrix, DVector};
use rand::RngExt;

use crate::linalg::{Isa, Op, add_w_x, gemm, set_wt_e};
use crate::nn::loss::Loss;
use crate::nn::mlp::Mlp;

/// Gradients of one minibatch, per layer (weights, bias).
pub(crate) type Grads = Vec<(DMatrix<f64>, DVector<f64>)>;

/// Zeros shaped like `net`'s parameters.
pub(crate) fn zeros_like(net: &Mlp) -> Grads {
    net.layers
        .iter()
        .map(|l| {
            (
                DMatrix::zeros(l.w.nrows(), l.w.ncols()),
                DVector::zeros(l.b.len()),
            )
        })
        .collect()
}

/// The buffers of one training call, for minibatches of a fixed size.
pub(crate) struct Workspace {
    /// `acts[i]`: the input of layer `i` (`acts[0]` the minibatch's inputs).
    acts: Vec<DMatrix<f64>>,
    /// `gates[i]`: `step(P_i) ∘ M_i / (1 − p)` of hidden layer `i`.
    gates: Vec<DMatrix<f64>>,
    /// The output `F(X)` of the batch.
    out: DMatrix<f64>,
    /// The minibatch's targets.
    targets: DMatrix<f64>,
    /// Back-propagated errors, one buffer per layer output.
    deltas: Vec<DMatrix<f64>>,
    /// The gradients of the last minibatch.
    pub(crate) grads: Grads,
}

impl Workspace {
    /// Buffers for `net` and minibatches of `batch` samples.
    pub(crate) fn new(net: &Mlp, batch: usize) -> Self {
        let mut acts = vec![DMatrix::zeros(net.input_dim(), batch)];
        let mut gates = Vec::new();
        let mut deltas = Vec::new();
        for l in &net.layers {
            deltas.push(DMatrix::zeros(l.n_out(), batch));
        }
        for l in &net.layers[..net.layers.len() - 1] {
            acts.push(DMatrix::zeros(l.n_out(), batch));
            gates.push(DMatrix::zeros(l.n_out(), batch));
        }
        Workspace {
            acts,
            gates,
            out: DMatrix::zeros(net.output_dim(), batch),
            targets: DMatrix::zeros(net.output_dim(), batch),
            deltas,
            grads: zeros_like(net),
        }
    }

    /// Copies the columns `batch` of `x` and `y` in as the next minibatch.
    pub(crate) fn load(&mut self, x: &DMatrix<f64>, y: &DMatrix<f64>, batch: &[usize]) {
        for (j, &c) in batch.iter().enumerate() {
            self.acts[0].column_mut(j).copy_from(&x.column(c));
            self.targets.column_mut(j).copy_from(&y.column(c));
        }
    }

    /// Forward pass with dropout, the loss, and its gradients into [`Self::grads`].
    pub(crate) fn loss_and_grads<R: rand::Rng + ?Sized>(
        &mut self,
        net: &Mlp,
        loss: Loss,
        dropout: f64,
        rng: &mut R,
    ) -> f64 {
        let (hidden, last) = net.split();
        let keep_scale = 1.0 / (1.0 - dropout);
        let isa = Isa::detect();
        for (i, layer) in hidden.iter().enumerate() {
            let (before, after) = self.acts.split_at_mut(i + 1);
            let (input, p) = (&before[i], &mut after[0]);
            affine_into(isa, layer.weights(), layer.bias(), input, p);
            let gates = self.gates[i].as_mut_slice().iter_mut();
            if dropout == 0.0 {
                for (g, v) in gates.zip(p.as_mut_slice()) {
                    *g = if *v > 0.0 { keep_scale } else { 0.0 };
                    *v *= *g;
                }
            } else {
                for (g, v) in gates.zip(p.as_mut_slice()) {
                    let kept = rng.random::<f64>() >= dropout;
                    *g = if *v > 0.0 && kept { keep_scale } else { 0.0 };
                    *v *= *g;
                }
            }
        }
        let top = self.acts.last().expect("the input is always there");
        affine_into(isa, last.weights(), last.bias(), top, &mut self.out);
        let n_layers = net.layers.len();
        let l = loss.value_and_grad_into(&self.out, &self.targets, &mut self.deltas[n_layers - 1]);
        for i in (0..n_layers).rev() {
            let (gw, gb) = &mut self.grads[i];
            gemm(1.0, &self.deltas[i], Op::N, &self.acts[i], Op::T, 0.0, gw);
            // Row sums, column by column (contiguous; the same order of additions).
            gb.fill(0.0);
            for col in self.deltas[i].column_iter() {
                for (g, d) in gb.iter_mut().zip(col.iter()) {
                    *g += d;
                }
            }
            if i > 0 {
                let (lower, upper) = self.deltas.split_at_mut(i);
                let prev = &mut lower[i - 1];
                set_wt_e(isa, &net.layers[i].w, &upper[0], prev);
                prev.component_mul_assign(&self.gates[i - 1]);
            }
        }
        l
    }
}

/// `p ← W x + b 1ᵀ`.
fn affine_into(
    isa: Isa,
    w: &DMatrix<f64>,
    b: &DVector<f64>,
    x: &DMatrix<f64>,
    p: &mut DMatrix<f64>,
) {
    for mut col in p.column_iter_mut() {
        col.copy_from(b);
    }
    add_w_x(isa, w, x, p);
}
