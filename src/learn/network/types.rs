//! The network's types: the DAE layers, the heads, the step settings and losses, and
//! the [`Network`] itself with its construction, accessors and training workspace.

use crate::action::NUM_ACTIONS;
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// One tied-weight denoising autoencoder layer (section 3.1): `W in R^{H x In}`, `b`,
/// `b'`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DaeLayer {
    /// Incoming weights W (H x In); row i is neuron i's incoming weight vector. The
    /// decoder uses W^T.
    pub w: DMatrix<f32>,
    /// Encoder bias b (H).
    pub b: DVector<f32>,
    /// Decoder bias b' (In).
    pub b_prime: DVector<f32>,
}

impl DaeLayer {
    /// A layer with Glorot-uniform weights scaled by 4 for sigmoid units
    /// (`U(+-4 sqrt(6 / (In + H)))`, the Theano DAE recipe the authors built on) and zero
    /// biases.
    pub fn new(inputs: usize, size: usize, rng: &mut impl Rng) -> Self {
        let w = init_weights(size, inputs, inputs + size, rng);
        DaeLayer {
            w,
            b: DVector::zeros(size),
            b_prime: DVector::zeros(inputs),
        }
    }

    /// Number of neurons H.
    pub fn size(&self) -> usize {
        self.w.nrows()
    }

    /// Input dimension.
    pub fn inputs(&self) -> usize {
        self.w.ncols()
    }
}

/// Uniform weights `U(+-4 sqrt(6 / fan))` for sigmoid units, `rows x cols`.
pub(crate) fn init_weights(
    rows: usize,
    cols: usize,
    fan: usize,
    rng: &mut impl Rng,
) -> DMatrix<f32> {
    let r = 4.0 * (6.0 / fan.max(1) as f32).sqrt();
    DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-r..r))
}

/// The K single-output sigmoid heads on h_J (section 4): `p_k = sig(v_k . h_J + c_k)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Heads {
    /// Weights, K x H_J (row k is head k).
    pub v: DMatrix<f32>,
    /// Biases c (K).
    pub c: DVector<f32>,
}

/// Targets of the heads for one batch: `Some(y)` for every head with a label (y = 1 safe,
/// 0 blocked), `None` for a head the batch does not train. The paper labels one head per
/// batch (the move taken); dense self-supervision labels all three.
pub type HeadTargets = [Option<f32>; NUM_ACTIONS];

/// Targets of a whole batch: one [`HeadTargets`] for every image (a batch of one
/// decision's images, as Algorithm 1 trains), or one per image (a replay minibatch drawn
/// image by image from B_r, [`crate::learn::config::LearnerConfig::replay_steps`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BatchTargets<'a> {
    /// The same targets for every image.
    Same(&'a HeadTargets),
    /// Image i's targets at index i.
    Each(&'a [HeadTargets]),
}

impl<'a> From<&'a HeadTargets> for BatchTargets<'a> {
    fn from(t: &'a HeadTargets) -> Self {
        BatchTargets::Same(t)
    }
}

impl<'a> From<&'a [HeadTargets]> for BatchTargets<'a> {
    fn from(t: &'a [HeadTargets]) -> Self {
        BatchTargets::Each(t)
    }
}

impl BatchTargets<'_> {
    /// Head `a`'s target for image `i` of the batch.
    #[inline]
    pub fn get(&self, i: usize, a: usize) -> Option<f32> {
        match self {
            BatchTargets::Same(t) => t[a],
            BatchTargets::Each(t) => t[i][a],
        }
    }

    /// Whether any image of the batch labels head `a` (the heads a step trains).
    pub fn trains(&self, a: usize) -> bool {
        match self {
            BatchTargets::Same(t) => t[a].is_some(),
            BatchTargets::Each(t) => t.iter().any(|t| t[a].is_some()),
        }
    }
}

/// The losses of one step, in the paper's units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepLoss {
    /// L_disc: binary cross-entropy of the labelled heads, each a mean over the batch,
    /// summed over the heads (with one head, the paper's L_disc).
    pub l_disc: f32,
    /// L_gen: reconstruction cross-entropy summed over the d input values, mean over the
    /// batch (0 when the step had no generative term).
    pub l_gen: f32,
}

/// The settings of one layer-wise denoising step ([`Network::layer_dae_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaeStep {
    /// SGD learning rate.
    pub lr: f32,
    /// Masking noise: the probability of zeroing each input value (section 3.3).
    pub corruption: f32,
    /// `Some(r0)`: train only neurons `r0..` (Increment's new neurons); `None`: the
    /// whole layer, decoder bias included.
    pub first_row: Option<usize>,
}

/// Dense gradients for the tests: per layer (dW, db, db'), then head a's (dv, dc).
#[cfg(test)]
pub(crate) type DenseGrads = (
    Vec<(DMatrix<f32>, DVector<f32>, DVector<f32>)>,
    DVector<f32>,
    f32,
);

/// Reusable buffers of one training step. Layouts (B = batch size):
/// - `lo[l]` (H_l x 2B, H_0 = d): columns 0..B hold the input of layer l+1 (`A_l`; the
///   masked centred image for l = 0), columns B..2B the decoder delta dZ'_{l+1}.
/// - `hi[l]` (H_{l+1} x 2B): columns 0..B the encoder delta dZ_{l+1}, columns B..2B the
///   decoder value G_{l+1} (= A_J on the top layer).
///
/// so the weight gradient of layer l+1, `dZ A^T + G dZ'^T`, is the single product
/// `hi[l] lo[l]^T` with inner dimension 2B.
#[derive(Debug, Clone, Default)]
pub(super) struct Workspace {
    pub(super) batch: usize,
    pub(super) lo: Vec<DMatrix<f32>>,
    pub(super) hi: Vec<DMatrix<f32>>,
    /// dG_l / dA_l scratch, H_l x B for l = 1..J.
    pub(super) tmp: Vec<DMatrix<f32>>,
    /// Reconstruction targets: the [0, 1] image, d x B.
    pub(super) target: DMatrix<f32>,
    /// Head outputs, then head deltas, K x B (head k's at k * B..), 0 for unlabelled heads.
    pub(super) head: Vec<f32>,
    /// Layer-wise DAE scratch: [input | dR] (In x 2B), [dZ | H] (H x 2B), H x B.
    pub(super) dae_lo: DMatrix<f32>,
    pub(super) dae_hi: DMatrix<f32>,
    pub(super) dae_tmp: DMatrix<f32>,
    pub(super) dae_target: DMatrix<f32>,
    /// The bottom layer's encoder product `W_1 x` (H_1 x B) for the next step on the
    /// same batch, computed by the fused weight update of [`Network::combined_steps`].
    pub(super) enc0: DMatrix<f32>,
}

pub(super) fn ensure(m: &mut DMatrix<f32>, r: usize, c: usize) {
    if m.nrows() != r || m.ncols() != c {
        *m = DMatrix::zeros(r, c);
    }
}

/// The network: hidden layers bottom first, then the heads. With no hidden layer it is
/// the LR baseline (heads straight on the centred pixels).
#[derive(Debug, Clone)]
pub struct Network {
    pub(super) input_dim: usize,
    pub(super) layers: Vec<DaeLayer>,
    pub(super) heads: Heads,
    pub(super) ws: Workspace,
}

impl PartialEq for Network {
    fn eq(&self, o: &Self) -> bool {
        self.input_dim == o.input_dim && self.layers == o.layers && self.heads == o.heads
    }
}

impl Network {
    /// A network with `input_dim` inputs, hidden layers of the given sizes (bottom first;
    /// none for LR) and K = 3 heads. Heads start at zero (as the Theano logistic layer
    /// the authors used), so every p_k starts at 0.5.
    pub fn new(input_dim: usize, hidden: &[usize], rng: &mut impl Rng) -> Self {
        let mut layers = Vec::with_capacity(hidden.len());
        let mut inputs = input_dim;
        for &h in hidden {
            layers.push(DaeLayer::new(inputs, h, rng));
            inputs = h;
        }
        Network {
            input_dim,
            layers,
            heads: Heads {
                v: DMatrix::zeros(NUM_ACTIONS, inputs),
                c: DVector::zeros(NUM_ACTIONS),
            },
            ws: Workspace::default(),
        }
    }

    /// Rebuilds a network from its parameters (checkpoints); `None` if the shapes do not
    /// chain (layer l's input is layer l-1's size, the heads sit on the top layer).
    pub fn from_parts(input_dim: usize, layers: Vec<DaeLayer>, heads: Heads) -> Option<Self> {
        let mut inputs = input_dim;
        for l in &layers {
            if l.inputs() != inputs || l.b.len() != l.size() || l.b_prime.len() != inputs {
                return None;
            }
            inputs = l.size();
        }
        if heads.v.nrows() != NUM_ACTIONS
            || heads.v.ncols() != inputs
            || heads.c.len() != NUM_ACTIONS
        {
            return None;
        }
        Some(Network {
            input_dim,
            layers,
            heads,
            ws: Workspace::default(),
        })
    }

    /// Input dimension d.
    pub fn input_dim(&self) -> usize {
        self.input_dim
    }

    /// The hidden layers, bottom first.
    pub fn layers(&self) -> &[DaeLayer] {
        &self.layers
    }

    /// Mutable hidden layers (for the adaptation operations and tests). Callers must keep
    /// the shapes chained.
    pub(crate) fn layers_mut(&mut self) -> &mut Vec<DaeLayer> {
        &mut self.layers
    }

    /// The heads.
    pub fn heads(&self) -> &Heads {
        &self.heads
    }

    /// Mutable heads.
    pub(crate) fn heads_mut(&mut self) -> &mut Heads {
        &mut self.heads
    }

    /// Sizes of the hidden layers, bottom first.
    pub fn sizes(&self) -> Vec<usize> {
        self.layers.iter().map(DaeLayer::size).collect()
    }

    /// Number of trainable parameters.
    pub fn num_params(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.w.len() + l.b.len() + l.b_prime.len())
            .sum::<usize>()
            + self.heads.v.len()
            + self.heads.c.len()
    }

    /// Size of layer `l`'s input (d for the bottom layer).
    #[cfg(test)]
    pub(super) fn in_dim(&self, l: usize) -> usize {
        if l == 0 {
            self.input_dim
        } else {
            self.layers[l - 1].size()
        }
    }

    pub(super) fn ensure_ws(&mut self, batch: usize) {
        let j = self.layers.len();
        let ws = &mut self.ws;
        ws.batch = batch;
        ws.lo.resize_with(j.max(1), || DMatrix::zeros(0, 0));
        ws.hi.resize_with(j, || DMatrix::zeros(0, 0));
        ws.tmp.resize_with(j, || DMatrix::zeros(0, 0));
        let mut inputs = self.input_dim;
        for l in 0..j {
            let h = self.layers[l].size();
            ensure(&mut ws.lo[l], inputs, 2 * batch);
            ensure(&mut ws.hi[l], h, 2 * batch);
            ensure(&mut ws.tmp[l], h, batch);
            inputs = h;
        }
        if j == 0 {
            ensure(&mut ws.lo[0], self.input_dim, batch);
        }
        ensure(&mut ws.target, self.input_dim, batch);
        ws.head.resize(NUM_ACTIONS * batch, 0.0);
    }
}
