//! The ReLU multilayer perceptron `F(x)` of Eq. 1-4: ReLU hidden layers, linear output.

use nalgebra::{DMatrix, DVector};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_dim, check_finite};
use crate::linalg;

/// One affine layer `W x + b`, with `W ∘ W` (for batch variance propagation) and the
/// kernels' aligned copy of `W` cached.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer {
    pub(crate) w: DMatrix<f64>,
    pub(crate) b: DVector<f64>,
    pub(crate) w_sq: DMatrix<f64>,
    pub(crate) packed: linalg::Packed,
}

impl Layer {
    /// Builds a layer from its weights (`n_out × n_in`) and bias (`n_out`).
    ///
    /// # Errors
    /// Bias length different from the weights' rows, an empty matrix, or non-finite values.
    pub fn new(w: DMatrix<f64>, b: DVector<f64>) -> Result<Self> {
        check_dim("bias length", w.nrows(), b.len())?;
        if w.is_empty() {
            return Err(Error::invalid(
                "weights",
                "a layer needs at least one input and one output",
            ));
        }
        check_finite("layer weights", w.iter())?;
        check_finite("layer bias", b.iter())?;
        let w_sq = w.component_mul(&w);
        let packed = linalg::Packed::from_matrix(&w);
        Ok(Layer { w, b, w_sq, packed })
    }

    /// The weight matrix `W` (`n_out × n_in`).
    pub fn weights(&self) -> &DMatrix<f64> {
        &self.w
    }

    /// The bias vector `b`.
    pub fn bias(&self) -> &DVector<f64> {
        &self.b
    }

    /// Input width.
    pub fn n_in(&self) -> usize {
        self.w.ncols()
    }

    /// Output width.
    pub fn n_out(&self) -> usize {
        self.w.nrows()
    }

    /// `W X + b 1ᵀ` for a batch of column inputs.
    pub(crate) fn affine(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        if x.ncols() == 1 {
            let mut y = DMatrix::zeros(self.n_out(), 1);
            linalg::gemv(&self.packed, x.as_slice(), y.as_mut_slice());
            y += &self.b;
            return y;
        }
        // `W X + b 1ᵀ` in one call of matrixmultiply, whatever the shapes (nalgebra would
        // take its unblocked loops for an output layer of at most five rows).
        let mut p = DMatrix::from_fn(self.n_out(), x.ncols(), |i, _| self.b[i]);
        linalg::gemm(1.0, &self.w, linalg::Op::N, x, linalg::Op::N, 1.0, &mut p);
        p
    }

    /// Refreshes the cached `W ∘ W` and packed `W` after the weights changed.
    pub(crate) fn refresh(&mut self) {
        self.w_sq = self.w.component_mul(&self.w);
        self.packed = linalg::Packed::from_matrix(&self.w);
    }
}

/// The most parameters a network built by [`Mlp::random`] may have (2·10⁷, 160 MB of
/// weights; the paper's 16 → 200×3 → 4 has 84 k): a bound checked before anything is
/// allocated, so a mistyped size is an error, not an allocation failure.
pub const MAX_PARAMETERS: usize = 20_000_000;

/// How to initialise a network (docs/method.md §1): `W ~ N(0, 1/fan_in)`, `b ~ U[low, high]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Init {
    /// Lower end of the bias distribution.
    pub bias_low: f64,
    /// Upper end of the bias distribution.
    pub bias_high: f64,
}

impl Init {
    /// The authors' initialisation for the mean network `F`: biases `U[-1, 1]`.
    pub const MEAN_NET: Init = Init {
        bias_low: -1.0,
        bias_high: 1.0,
    };
    /// The authors' initialisation for the error network `ΔF`: biases `U[0, 0.5]`.
    pub const ERROR_NET: Init = Init {
        bias_low: 0.0,
        bias_high: 0.5,
    };

    /// Checks `low ≤ high`, both finite.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on `init` otherwise.
    pub fn validate(&self) -> Result<()> {
        self.validate_at("init")
    }

    /// [`Self::validate`], naming the range `path` (`mean_init`).
    pub(crate) fn validate_at(&self, path: &str) -> Result<()> {
        if !(self.bias_low.is_finite()
            && self.bias_high.is_finite()
            && self.bias_low <= self.bias_high)
        {
            return Err(Error::invalid(
                path,
                format!(
                    "bias range [{}, {}] is not a finite interval",
                    self.bias_low, self.bias_high
                ),
            ));
        }
        Ok(())
    }
}

/// A ReLU network: every layer but the last is followed by `relu`.
///
/// JSON form (see [`crate::nn`]): `{"layers": [{"weights": [[row], ...], "bias": [...]}, ...]}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MlpJson", into = "MlpJson")]
pub struct Mlp {
    pub(crate) layers: Vec<Layer>,
}

#[derive(Serialize, Deserialize)]
struct LayerJson {
    weights: Vec<Vec<f64>>,
    bias: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct MlpJson {
    layers: Vec<LayerJson>,
}

impl Mlp {
    /// A randomly initialised network with layer widths `sizes = [D_x, h_1, ..., h_n, D_y]`.
    ///
    /// # Errors
    /// Fewer than two sizes, a zero width, or an invalid [`Init`].
    pub fn random<R: rand::Rng + ?Sized>(sizes: &[usize], init: Init, rng: &mut R) -> Result<Self> {
        init.validate()?;
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(Error::invalid(
                "layer sizes",
                format!("{sizes:?}: need an input and an output width, all positive"),
            ));
        }
        let parameters = sizes
            .windows(2)
            .map(|p| p[0].saturating_mul(p[1]).saturating_add(p[1]))
            .fold(0usize, usize::saturating_add);
        if parameters > MAX_PARAMETERS {
            return Err(Error::invalid(
                "layer sizes",
                format!("{sizes:?} make {parameters} parameters, more than {MAX_PARAMETERS}"),
            ));
        }
        let layers = sizes
            .windows(2)
            .map(|pair| {
                let (n_in, n_out) = (pair[0], pair[1]);
                let scale = 1.0 / (n_in as f64).sqrt();
                let w = DMatrix::from_fn(n_out, n_in, |_, _| {
                    scale * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
                });
                let b = DVector::from_fn(n_out, |_, _| {
                    if init.bias_high > init.bias_low {
                        rng.random_range(init.bias_low..init.bias_high)
                    } else {
                        init.bias_low
                    }
                });
                Layer::new(w, b)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Mlp { layers })
    }

    /// Builds a network from explicit layers (e.g. weights trained elsewhere).
    ///
    /// # Errors
    /// No layers, or consecutive layers whose widths do not chain.
    pub fn from_layers(layers: Vec<Layer>) -> Result<Self> {
        if layers.is_empty() {
            return Err(Error::invalid(
                "layers",
                "a network needs at least one layer",
            ));
        }
        for (i, pair) in layers.windows(2).enumerate() {
            check_dim(
                &format!("input width of layer {}", i + 1),
                pair[0].n_out(),
                pair[1].n_in(),
            )?;
        }
        Ok(Mlp { layers })
    }

    /// The layers, input first; all but the last are followed by ReLU.
    pub fn layers(&self) -> &[Layer] {
        &self.layers
    }

    /// Input dimension `D_x`.
    pub fn input_dim(&self) -> usize {
        self.layers[0].n_in()
    }

    /// Output dimension `D_y`.
    pub fn output_dim(&self) -> usize {
        self.layers[self.layers.len() - 1].n_out()
    }

    /// Widths of the hidden layers.
    pub fn hidden_sizes(&self) -> Vec<usize> {
        self.layers[..self.layers.len() - 1]
            .iter()
            .map(Layer::n_out)
            .collect()
    }

    /// The hidden layers and the output layer.
    pub(crate) fn split(&self) -> (&[Layer], &Layer) {
        let (out, hidden) = self
            .layers
            .split_last()
            .expect("a network has at least one layer");
        (hidden, out)
    }

    /// `F(x)`, the deterministic forward pass (Eq. 1-4).
    ///
    /// # Errors
    /// Wrong input length or non-finite input.
    pub fn forward(&self, x: &DVector<f64>) -> Result<DVector<f64>> {
        let batch = DMatrix::from_column_slice(x.len(), 1, x.as_slice());
        let y = self.forward_batch(&batch)?;
        Ok(y.column(0).into_owned())
    }

    /// `F` applied to each column of `x` (`D_x × B`), giving `D_y × B`.
    ///
    /// # Errors
    /// Wrong input rows or non-finite input.
    pub fn forward_batch(&self, x: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        check_dim("network input", self.input_dim(), x.nrows())?;
        check_finite("network input", x.iter())?;
        Ok(self.forward_unchecked(x))
    }

    /// `F(x)` and, when asked, `∂F/∂x` in one pass through the hidden layers: the same
    /// arithmetic as [`Self::forward`] and [`Self::jacobian`] (bit for bit), for an input
    /// checked by the caller.
    pub(crate) fn point_forward(
        &self,
        x: &DVector<f64>,
        with_jacobian: bool,
    ) -> (DVector<f64>, Option<DMatrix<f64>>) {
        let (hidden, out) = self.split();
        let mut h = DMatrix::from_column_slice(x.len(), 1, x.as_slice());
        let mut slopes = Vec::with_capacity(if with_jacobian { hidden.len() } else { 0 });
        for layer in hidden {
            let mut p = layer.affine(&h);
            if with_jacobian {
                slopes.push(p.map(|v| if v > 0.0 { 1.0 } else { 0.0 }));
            }
            p.apply(|v| *v = v.max(0.0));
            h = p;
        }
        let y = out.affine(&h).column(0).into_owned();
        (y, with_jacobian.then(|| chain_rule_back(self, &slopes)))
    }

    pub(crate) fn forward_unchecked(&self, x: &DMatrix<f64>) -> DMatrix<f64> {
        let (hidden, out) = self.split();
        let mut h = x.clone();
        for layer in hidden {
            h = layer.affine(&h).map(|v| v.max(0.0));
        }
        out.affine(&h)
    }

    /// `∂F/∂x` at `x` (`D_y × D_x`), Eq. 18: `W_{n+1} diag(step(p_n)) W_n ⋯ diag(step(p_1)) W_1`.
    ///
    /// The step function is taken as `step(0) = 0`, the right-continuous convention at the kink.
    ///
    /// # Errors
    /// Wrong input length or non-finite input.
    pub fn jacobian(&self, x: &DVector<f64>) -> Result<DMatrix<f64>> {
        check_dim("network input", self.input_dim(), x.len())?;
        check_finite("network input", x.iter())?;
        let (hidden, _) = self.split();
        let mut h = DMatrix::from_column_slice(x.len(), 1, x.as_slice());
        let mut slopes = Vec::with_capacity(hidden.len());
        for layer in hidden {
            let p = layer.affine(&h);
            slopes.push(p.map(|v| if v > 0.0 { 1.0 } else { 0.0 }));
            h = p.map(|v| v.max(0.0));
        }
        Ok(chain_rule_back(self, &slopes))
    }

    pub(crate) fn layers_mut(&mut self) -> &mut [Layer] {
        &mut self.layers
    }
}

/// `W_{n+1} diag(d_n) W_n ⋯ diag(d_1) W_1`, evaluated from the output back as `Wᵀ Λ`
/// products (`D_y` columns), for per-layer slopes `d_i` (column vectors).
pub(crate) fn chain_rule_back(net: &Mlp, slopes: &[DMatrix<f64>]) -> DMatrix<f64> {
    let (hidden, out) = net.split();
    // Λᵀ: n_i × D_y, column r = row r of the partial product.
    let mut lambda_t = linalg::Packed::from_matrix(&out.w.transpose());
    for (layer, d) in hidden.iter().zip(slopes).rev() {
        for r in 0..lambda_t.ncols() {
            for (v, s) in lambda_t.column_mut(r).iter_mut().zip(d.as_slice()) {
                *v *= s;
            }
        }
        lambda_t = linalg::gemv_t(&layer.packed, &lambda_t);
    }
    lambda_t.to_matrix().transpose()
}

impl TryFrom<MlpJson> for Mlp {
    type Error = Error;
    fn try_from(json: MlpJson) -> Result<Self> {
        let layers = json
            .layers
            .into_iter()
            .enumerate()
            .map(|(i, l)| {
                let n_out = l.weights.len();
                let n_in = l.weights.first().map_or(0, Vec::len);
                for row in &l.weights {
                    check_dim(&format!("row length of layer {i} weights"), n_in, row.len())?;
                }
                let w = DMatrix::from_fn(n_out, n_in, |r, c| l.weights[r][c]);
                Layer::new(w, DVector::from_vec(l.bias))
            })
            .collect::<Result<Vec<_>>>()?;
        Mlp::from_layers(layers)
    }
}

impl From<Mlp> for MlpJson {
    fn from(net: Mlp) -> Self {
        MlpJson {
            layers: net
                .layers
                .into_iter()
                .map(|l| LayerJson {
                    weights: l
                        .w
                        .row_iter()
                        .map(|r| r.iter().copied().collect())
                        .collect(),
                    bias: l.b.iter().copied().collect(),
                })
                .collect(),
        }
    }
}
