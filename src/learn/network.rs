//! The network shared by RA-DAE, SDAE and LR: tied-weight sigmoid denoising autoencoder
//! layers (section 3), and K single-output sigmoid heads on the top layer (section 4,
//! "K single node softmax layers"; ALGORITHM.md 1).
//!
//! Notation follows the paper: hidden layer l (1-based in the comments, 0-based in the
//! code) computes `h_l = sig(W_l h_{l-1} + b_l)` and reconstructs its input with the
//! tied decoder `sig(W_l^T h_l + b'_l)`; head k outputs `p_k = sig(v_k . h_J + c_k)`.
//!
//! # Mean subtraction meets cross-entropy (ALGORITHM.md 1)
//! The encoder is fed the **centred** image `x - mean` (section 5's zero-mean input), and
//! the bottom decoder reconstructs the **[0, 1]** image `x`, the only target for which the
//! paper's cross-entropy L_gen is defined. The decoder bias `b'_1` absorbs the mean. A
//! pleasant consequence: masking noise sets a centred pixel to 0, which is "replace the
//! pixel by the mean image", not "make it black". Upper layers reconstruct their input
//! `h_{l-1}`, already in (0, 1).
//!
//! # Objectives
//! - L_gen (section 3.1): cross-entropy summed over the reconstructed values, averaged
//!   over the batch.
//! - L_disc (section 3.2): binary cross-entropy of the head of the batch's move.
//! - Combined (ALGORITHM.md 1, the authors' fine-tuning objective): L_disc + lambda *
//!   L_gen, where L_gen is the reconstruction of the input through the whole stack
//!   (encode to h_J, decode down with the tied transposes). One forward pass on the
//!   clean input serves both terms, so a step costs one pass through W_1 each way.
//! - Layer-wise DAE objective (greedy pretraining, and Increment's training of new
//!   neurons): layer l reconstructs its clean input from its masked input.
//!
//! Batches are matrices with one column per image (column-major), so every product is
//! one GEMM on a strided view (transposes are free); the workspace is reused across
//! steps, so the hot loop allocates nothing once the shapes are stable.

use super::math::{ce_column, ce_logit, gemm, gemm_block, sigmoid, View};
use crate::action::NUM_ACTIONS;
use crate::preprocess::Observation;
use nalgebra::{DMatrix, DVector};
use rand::{Rng, RngCore};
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
struct Workspace {
    batch: usize,
    lo: Vec<DMatrix<f32>>,
    hi: Vec<DMatrix<f32>>,
    /// dG_l / dA_l scratch, H_l x B for l = 1..J.
    tmp: Vec<DMatrix<f32>>,
    /// Reconstruction targets: the [0, 1] image, d x B.
    target: DMatrix<f32>,
    /// Head outputs, then head deltas, K x B (head k's at k * B..), 0 for unlabelled heads.
    head: Vec<f32>,
    /// Layer-wise DAE scratch: [input | dR] (In x 2B), [dZ | H] (H x 2B), H x B.
    dae_lo: DMatrix<f32>,
    dae_hi: DMatrix<f32>,
    dae_tmp: DMatrix<f32>,
    dae_target: DMatrix<f32>,
}

fn ensure(m: &mut DMatrix<f32>, r: usize, c: usize) {
    if m.nrows() != r || m.ncols() != c {
        *m = DMatrix::zeros(r, c);
    }
}

/// The network: hidden layers bottom first, then the heads. With no hidden layer it is
/// the LR baseline (heads straight on the centred pixels).
#[derive(Debug, Clone)]
pub struct Network {
    input_dim: usize,
    layers: Vec<DaeLayer>,
    heads: Heads,
    ws: Workspace,
}

impl PartialEq for Network {
    fn eq(&self, o: &Self) -> bool {
        self.input_dim == o.input_dim && self.layers == o.layers && self.heads == o.heads
    }
}

/// Masking noise (section 3.3): zeroes each value with probability `p`, drawing 16-bit
/// uniforms four at a time from one `u64` (probability resolution 1/65536).
pub(crate) fn mask_inplace(xs: &mut [f32], p: f32, rng: &mut impl RngCore) {
    if p <= 0.0 {
        return;
    }
    let thr = (p * 65536.0).round().min(65536.0) as u32;
    for chunk in xs.chunks_mut(4) {
        let r = rng.next_u64();
        for (k, x) in chunk.iter_mut().enumerate() {
            if (((r >> (16 * k)) & 0xffff) as u32) < thr {
                *x = 0.0;
            }
        }
    }
}

/// Adds `bias` to every column of the first `cols` columns of `m`, then applies the
/// sigmoid.
fn bias_sigmoid(m: &mut DMatrix<f32>, c0: usize, cols: usize, bias: &DVector<f32>) {
    let r = m.nrows();
    let bs = bias.as_slice();
    for col in m.as_mut_slice()[c0 * r..(c0 + cols) * r].chunks_exact_mut(r) {
        for (x, &b) in col.iter_mut().zip(bs) {
            *x = sigmoid(*x + b);
        }
    }
}

/// Row sums of columns `c0..c0 + cols` of `m`, rows `r0..`, scaled by `-lr` and added to
/// `bias[r0..]`.
fn bias_step(
    bias: &mut DVector<f32>,
    m: &DMatrix<f32>,
    c0: usize,
    cols: usize,
    r0: usize,
    lr: f32,
) {
    let r = m.nrows();
    let bs = &mut bias.as_mut_slice()[r0..];
    for col in m.as_slice()[c0 * r..(c0 + cols) * r].chunks_exact(r) {
        for (b, &g) in bs.iter_mut().zip(&col[r0..]) {
            *b -= lr * g;
        }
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
    fn in_dim(&self, l: usize) -> usize {
        if l == 0 {
            self.input_dim
        } else {
            self.layers[l - 1].size()
        }
    }

    fn ensure_ws(&mut self, batch: usize) {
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

    /// Loads a batch into the workspace: the centred image `x/255 - mean` as the input,
    /// the [0, 1] image as the reconstruction target.
    pub(crate) fn load_batch<'a, I>(&mut self, mean: &[f32], images: I)
    where
        I: ExactSizeIterator<Item = &'a Observation>,
    {
        assert_eq!(mean.len(), self.input_dim, "mean image of the wrong size");
        let b = images.len();
        assert!(b > 0, "empty batch");
        self.ensure_ws(b);
        let d = self.input_dim;
        let ws = &mut self.ws;
        let inp = &mut ws.lo[0].as_mut_slice()[..d * b];
        let tgt = ws.target.as_mut_slice();
        for (j, obs) in images.enumerate() {
            let px = obs.pixels();
            assert_eq!(px.len(), d, "observation of the wrong size");
            let (ic, tc) = (&mut inp[j * d..(j + 1) * d], &mut tgt[j * d..(j + 1) * d]);
            for i in 0..d {
                let u = px[i] as f32 * (1.0 / 255.0);
                tc[i] = u;
                ic[i] = u - mean[i];
            }
        }
    }

    /// Loads an already-centred input and a target directly (tests).
    #[cfg(test)]
    pub(crate) fn load_raw(&mut self, input: &DMatrix<f32>, target: &DMatrix<f32>) {
        assert_eq!(input.nrows(), self.input_dim);
        assert_eq!(input.shape(), target.shape());
        let b = input.ncols();
        self.ensure_ws(b);
        let d = self.input_dim;
        self.ws.lo[0].as_mut_slice()[..d * b].copy_from_slice(input.as_slice());
        self.ws.target.copy_from(target);
    }

    /// Forward pass on the loaded input: hidden activations, the labelled heads' outputs,
    /// and (if `gen`) the full-stack reconstruction, fused with the start of its backward
    /// pass (the bottom decoder's delta for weight `lambda`, and dG_1). Returns the losses
    /// against `targets`.
    pub(crate) fn forward_loss(
        &mut self,
        targets: &HeadTargets,
        gen: bool,
        lambda: f32,
    ) -> StepLoss {
        let j = self.layers.len();
        let b = self.ws.batch;
        let ws = &mut self.ws;
        // Encoder.
        for l in 0..j {
            let (lo, rest) = ws.lo.split_at_mut(l + 1);
            let input = View::cols_of(&lo[l], 0, b);
            let layer = &self.layers[l];
            if l + 1 < j {
                let out = &mut rest[0];
                gemm_block(1.0, View::of(&layer.w), input, 0.0, out, 0, 0);
                bias_sigmoid(out, 0, b, &layer.b);
            } else {
                let out = &mut ws.hi[l];
                gemm_block(1.0, View::of(&layer.w), input, 0.0, out, 0, b);
                bias_sigmoid(out, b, b, &layer.b);
            }
        }
        // Head of `action` on h_J.
        let top = if j == 0 {
            View::cols_of(&ws.lo[0], 0, b)
        } else {
            View::cols_of(&ws.hi[j - 1], b, b)
        };
        let mut l_disc = 0.0;
        {
            let hj = top.rows;
            let v = &self.heads.v;
            let topm = if j == 0 { &ws.lo[0] } else { &ws.hi[j - 1] };
            let c0 = if j == 0 { 0 } else { b };
            ws.head.fill(0.0);
            for (a, y) in targets.iter().enumerate() {
                let Some(y) = *y else { continue };
                let c = self.heads.c[a];
                let mut head_loss = 0.0;
                for i in 0..b {
                    let col = &topm.as_slice()[(c0 + i) * hj..(c0 + i + 1) * hj];
                    let mut z = c;
                    for (k, &h) in col.iter().enumerate() {
                        z += v[(a, k)] * h;
                    }
                    let (loss, p) = ce_logit(z, y);
                    head_loss += loss;
                    ws.head[a * b + i] = p;
                }
                l_disc += head_loss / b as f32;
            }
        }
        // Decoder: G_J = A_J, G_{l-1} = sig(W_l^T G_l + b'_l); the bottom one is compared
        // with the [0, 1] image.
        let mut l_gen = 0.0;
        if gen && j > 0 {
            for l in (0..j).rev() {
                let layer = &self.layers[l];
                if l > 0 {
                    let (hi_lo, hi_hi) = ws.hi.split_at_mut(l);
                    let g = View::cols_of(&hi_hi[0], b, b);
                    let out = &mut hi_lo[l - 1];
                    gemm_block(1.0, View::of(&layer.w).t(), g, 0.0, out, 0, b);
                    bias_sigmoid(out, b, b, &layer.b_prime);
                } else {
                    // The bottom decoder, its loss, its delta dZ'_1 = lambda / B (x^ - x)
                    // and the backward product dG_1 = W_1 dZ'_1 in one sweep over W_1, in
                    // blocks of input pixels, so each block of W_1 is still in cache for
                    // its second use (W_1 is the one matrix that does not fit in L1/L2
                    // comfortably: 7424 x 64 floats).
                    let d = self.input_dim;
                    let bp = layer.b_prime.as_slice();
                    let scale = lambda / b as f32;
                    let (hi, lo, tmp, tgt) = (&ws.hi, &mut ws.lo, &mut ws.tmp, &ws.target);
                    tmp[0].fill(0.0);
                    let g = View::cols_of(&hi[0], b, b);
                    const BLOCK: usize = 512;
                    let mut r0 = 0;
                    while r0 < d {
                        let n = BLOCK.min(d - r0);
                        let wblk = View::cols_of(&layer.w, r0, n);
                        gemm_block(1.0, wblk.t(), g, 0.0, &mut lo[0], r0, b);
                        {
                            let rec = lo[0].as_mut_slice();
                            let t = tgt.as_slice();
                            for jj in 0..b {
                                let col = &mut rec[(b + jj) * d + r0..(b + jj) * d + r0 + n];
                                let tc = &t[jj * d + r0..jj * d + r0 + n];
                                l_gen += ce_column(col, tc, &bp[r0..r0 + n]);
                                for (x, &tv) in col.iter_mut().zip(tc) {
                                    *x = scale * (*x - tv);
                                }
                            }
                        }
                        let dzd = View::cols_of(&lo[0], b, b).sub_rows(r0, n);
                        gemm_block(1.0, wblk, dzd, 1.0, &mut tmp[0], 0, 0);
                        r0 += n;
                    }
                }
            }
            l_gen /= b as f32;
        }
        StepLoss { l_disc, l_gen }
    }

    /// Backward pass after [`Network::forward_loss`] for L_disc + lambda L_gen: fills the
    /// deltas so that layer l's weight gradient is `hi[l] lo[l]^T` (or its first halves
    /// when `gen` is false).
    pub(crate) fn backward(&mut self, targets: &HeadTargets, lambda: f32, gen: bool) {
        let j = self.layers.len();
        let b = self.ws.batch;
        let bf = b as f32;
        let ws = &mut self.ws;
        for (a, y) in targets.iter().enumerate() {
            if let Some(y) = *y {
                for p in &mut ws.head[a * b..(a + 1) * b] {
                    *p = (*p - y) / bf;
                }
            }
        }
        if j == 0 {
            return;
        }
        let gen = gen && lambda != 0.0;
        if gen {
            // dZ'_1 and dG_1 were computed by the forward pass.
            // dG_l = W_l dZ'_l; below the top, dZ'_{l+1} = dG_l * G_l (1 - G_l).
            for l in 0..j {
                if l > 0 {
                    let w = &self.layers[l].w;
                    let dzd = View::cols_of(&ws.lo[l], b, b);
                    gemm(1.0, View::of(w), dzd, 0.0, &mut ws.tmp[l]);
                }
                if l + 1 < j {
                    let h = ws.tmp[l].nrows();
                    let g = &ws.hi[l].as_slice()[b * h..2 * b * h];
                    let out = &mut ws.lo[l + 1].as_mut_slice()[b * h..2 * b * h];
                    for ((o, &dg), &gv) in out.iter_mut().zip(ws.tmp[l].as_slice()).zip(g) {
                        *o = dg * gv * (1.0 - gv);
                    }
                }
            }
        } else {
            ws.tmp[j - 1].fill(0.0);
        }
        // dA_J = sum_a v_a e_a^T (+ dG_J, already in tmp[J-1]); dZ_J = dA_J * A_J (1 - A_J).
        {
            let h = self.layers[j - 1].size();
            let hi = ws.hi[j - 1].as_mut_slice();
            let (dz, a) = hi.split_at_mut(b * h);
            let da = ws.tmp[j - 1].as_slice();
            // The labelled heads, in order (no allocation in the step).
            let mut heads = [0usize; NUM_ACTIONS];
            let mut nl = 0;
            for (k, t) in targets.iter().enumerate() {
                if t.is_some() {
                    heads[nl] = k;
                    nl += 1;
                }
            }
            let labelled = &heads[..nl];
            for i in 0..b {
                for k in 0..h {
                    let av = a[i * h + k];
                    let mut g = da[i * h + k];
                    for &act in labelled {
                        g += self.heads.v[(act, k)] * ws.head[act * b + i];
                    }
                    dz[i * h + k] = g * av * (1.0 - av);
                }
            }
        }
        // Down the encoder: dA_{l-1} = W_l^T dZ_l, dZ_{l-1} = dA_{l-1} * A_{l-1}(1 - A_{l-1}).
        for l in (1..j).rev() {
            let w = &self.layers[l].w;
            {
                let dz = View::cols_of(&ws.hi[l], 0, b);
                gemm(1.0, View::of(w).t(), dz, 0.0, &mut ws.tmp[l - 1]);
            }
            let h = ws.tmp[l - 1].nrows();
            let a = &ws.lo[l].as_slice()[..b * h];
            let out = &mut ws.hi[l - 1].as_mut_slice()[..b * h];
            for ((o, &da), &av) in out.iter_mut().zip(ws.tmp[l - 1].as_slice()).zip(a) {
                *o = da * av * (1.0 - av);
            }
        }
    }

    /// SGD update from the deltas of [`Network::backward`]: every layer, and every labelled
    /// head. With `gen`, each layer's gradient includes the decoder term and the decoder
    /// bias is updated.
    pub(crate) fn apply(&mut self, targets: &HeadTargets, lr: f32, gen: bool) {
        let j = self.layers.len();
        let b = self.ws.batch;
        let ws = &self.ws;
        let k = if gen { 2 * b } else { b };
        for l in 0..j {
            let layer = &mut self.layers[l];
            let hi = View::cols_of(&ws.hi[l], 0, k);
            let lo = View::cols_of(&ws.lo[l], 0, k);
            gemm(-lr, hi, lo.t(), 1.0, &mut layer.w);
            bias_step(&mut layer.b, &ws.hi[l], 0, b, 0, lr);
            if gen {
                bias_step(&mut layer.b_prime, &ws.lo[l], b, b, 0, lr);
            }
        }
        // Each labelled head a: v_a -= lr e_a A_J^T, c_a -= lr sum e_a.
        let (topm, c0) = if j == 0 {
            (&ws.lo[0], 0)
        } else {
            (&ws.hi[j - 1], b)
        };
        let hj = topm.nrows();
        for action in (0..NUM_ACTIONS).filter(|&k| targets[k].is_some()) {
            let mut dc = 0.0;
            for i in 0..b {
                let e = ws.head[action * b + i];
                dc += e;
                let col = &topm.as_slice()[(c0 + i) * hj..(c0 + i + 1) * hj];
                for (kk, &h) in col.iter().enumerate() {
                    self.heads.v[(action, kk)] -= lr * e * h;
                }
            }
            self.heads.c[action] -= lr * dc;
        }
    }

    /// One SGD step of the combined objective L_disc + lambda * L_gen (ALGORITHM.md 1) on
    /// a batch with head targets `targets`, training every labelled head and every hidden
    /// layer.
    ///
    /// The input is **clean**: masking noise belongs to the generative, layer-wise
    /// training ([`Network::layer_dae_step`]; ALGORITHM.md 1, "for generative training"),
    /// as in SDAE's supervised fine-tuning (Vincent et al. 2010). Masking here too made
    /// the 3-layer heads learn far slower (the prediction sees clean images), and here
    /// the reconstruction term is a regulariser, not the denoising criterion.
    pub fn combined_step<'a, I>(
        &mut self,
        mean: &[f32],
        images: I,
        targets: &HeadTargets,
        lr: f32,
        lambda: f32,
    ) -> StepLoss
    where
        I: ExactSizeIterator<Item = &'a Observation>,
    {
        self.load_batch(mean, images);
        let gen = lambda != 0.0 && !self.layers.is_empty();
        let loss = self.forward_loss(targets, gen, lambda);
        self.backward(targets, lambda, gen);
        self.apply(targets, lr, gen);
        loss
    }

    /// Dense gradients of the last backward pass, for the finite-difference tests:
    /// per layer (dW, db, db'), then head `action`'s (dv_a, dc_a).
    #[cfg(test)]
    pub(crate) fn dense_grads(&self, gen: bool, action: usize) -> DenseGrads {
        let b = self.ws.batch;
        let k = if gen { 2 * b } else { b };
        let mut out = Vec::new();
        for l in 0..self.layers.len() {
            let mut dw = DMatrix::zeros(self.layers[l].size(), self.in_dim(l));
            gemm(
                1.0,
                View::cols_of(&self.ws.hi[l], 0, k),
                View::cols_of(&self.ws.lo[l], 0, k).t(),
                0.0,
                &mut dw,
            );
            let mut db = DVector::zeros(self.layers[l].size());
            bias_step(&mut db, &self.ws.hi[l], 0, b, 0, -1.0);
            let mut dbp = DVector::zeros(self.in_dim(l));
            if gen {
                bias_step(&mut dbp, &self.ws.lo[l], b, b, 0, -1.0);
            }
            out.push((dw, db, dbp));
        }
        let j = self.layers.len();
        let (topm, c0) = if j == 0 {
            (&self.ws.lo[0], 0)
        } else {
            (&self.ws.hi[j - 1], b)
        };
        let hj = topm.nrows();
        let mut dv = DVector::zeros(hj);
        let mut dc = 0.0;
        for i in 0..b {
            let e = self.ws.head[action * b + i];
            dc += e;
            for kk in 0..hj {
                dv[kk] += e * topm[(kk, c0 + i)];
            }
        }
        (out, dv, dc)
    }

    /// Clean (unmasked) forward pass of a centred input batch (columns), returning every
    /// hidden activation, bottom first. Allocates: for prediction and analysis, not for
    /// the training loop.
    pub fn activations(&self, input: &DMatrix<f32>) -> Vec<DMatrix<f32>> {
        let mut acts: Vec<DMatrix<f32>> = Vec::with_capacity(self.layers.len());
        for (l, layer) in self.layers.iter().enumerate() {
            let mut out = DMatrix::zeros(layer.size(), input.ncols());
            let inp = if l == 0 { input } else { &acts[l - 1] };
            gemm(1.0, View::of(&layer.w), View::of(inp), 0.0, &mut out);
            let nc = out.ncols();
            bias_sigmoid(&mut out, 0, nc, &layer.b);
            acts.push(out);
        }
        acts
    }

    /// Head outputs p_k for every image (K x n), on a centred input batch.
    pub fn head_outputs(&self, input: &DMatrix<f32>) -> DMatrix<f32> {
        let acts = self.activations(input);
        let top = acts.last().unwrap_or(input);
        let mut z = DMatrix::zeros(NUM_ACTIONS, input.ncols());
        gemm(1.0, View::of(&self.heads.v), View::of(top), 0.0, &mut z);
        for (col_i, mut col) in z.column_iter_mut().enumerate() {
            let _ = col_i;
            for (k, x) in col.iter_mut().enumerate() {
                *x = sigmoid(*x + self.heads.c[k]);
            }
        }
        z
    }

    /// Centred input matrix (d x n) of observations: `x/255 - mean`.
    pub fn centred(mean: &[f32], images: &[&Observation]) -> DMatrix<f32> {
        let d = mean.len();
        let mut m = DMatrix::zeros(d, images.len());
        for (j, obs) in images.iter().enumerate() {
            let col = &mut m.as_mut_slice()[j * d..(j + 1) * d];
            for ((o, &p), &mu) in col.iter_mut().zip(obs.pixels()).zip(mean) {
                *o = p as f32 * (1.0 / 255.0) - mu;
            }
        }
        m
    }

    /// The [0, 1] image matrix (d x n) of observations (reconstruction targets).
    pub fn unit(images: &[&Observation]) -> DMatrix<f32> {
        let d = images.first().map_or(0, |o| o.pixels().len());
        DMatrix::from_fn(d, images.len(), |i, j| images[j].pixels()[i] as f32 / 255.0)
    }

    /// Input of layer `l` (clean): the centred image for l = 0, h_{l-1} above; and the
    /// layer's reconstruction target: the [0, 1] image for l = 0, h_{l-1} above.
    fn layer_input(
        &self,
        l: usize,
        centred: &DMatrix<f32>,
        unit: &DMatrix<f32>,
    ) -> (DMatrix<f32>, DMatrix<f32>) {
        if l == 0 {
            (centred.clone(), unit.clone())
        } else {
            let mut acts = self.activations_upto(centred, l);
            let h = acts.pop().expect("l > 0");
            (h.clone(), h)
        }
    }

    /// Activations of layers 0..l (exclusive end), bottom first.
    fn activations_upto(&self, input: &DMatrix<f32>, l: usize) -> Vec<DMatrix<f32>> {
        let mut acts: Vec<DMatrix<f32>> = Vec::with_capacity(l);
        for i in 0..l {
            let layer = &self.layers[i];
            let mut out = DMatrix::zeros(layer.size(), input.ncols());
            let inp = if i == 0 { input } else { &acts[i - 1] };
            gemm(1.0, View::of(&layer.w), View::of(inp), 0.0, &mut out);
            let nc = out.ncols();
            bias_sigmoid(&mut out, 0, nc, &layer.b);
            acts.push(out);
        }
        acts
    }

    /// Per-image reconstruction error (layer-wise DAE cross-entropy, clean input) of
    /// layer `l`: Increment uses it to pick the harder examples of B_r (ALGORITHM.md 4,
    /// authors: above-median error).
    pub fn layer_recon_errors(
        &self,
        l: usize,
        centred: &DMatrix<f32>,
        unit: &DMatrix<f32>,
    ) -> Vec<f32> {
        let (inp, tgt) = self.layer_input(l, centred, unit);
        let layer = &self.layers[l];
        let n = inp.ncols();
        let mut h = DMatrix::zeros(layer.size(), n);
        gemm(1.0, View::of(&layer.w), View::of(&inp), 0.0, &mut h);
        bias_sigmoid(&mut h, 0, n, &layer.b);
        let mut r = DMatrix::zeros(layer.inputs(), n);
        gemm(1.0, View::of(&layer.w).t(), View::of(&h), 0.0, &mut r);
        let bp = layer.b_prime.as_slice();
        (0..n)
            .map(|j| {
                r.column(j)
                    .iter()
                    .zip(tgt.column(j).iter())
                    .zip(bp)
                    .map(|((&z, &t), &bb)| ce_logit(z + bb, t).0)
                    .sum()
            })
            .collect()
    }

    /// One SGD step of layer `l`'s own denoising objective (greedy layer-wise
    /// pretraining, section 3.3): reconstruct the clean input of the layer from its
    /// masked input with the tied decoder. With `first_row = Some(r0)` only neurons
    /// `r0..` (their incoming weights, which are also their decoder weights, and their
    /// biases) are trained: Increment's greedy initialisation of new neurons. Returns the
    /// layer's L_gen (sum over inputs, mean over the batch).
    pub fn layer_dae_step(
        &mut self,
        l: usize,
        centred: &DMatrix<f32>,
        unit: &DMatrix<f32>,
        step: DaeStep,
        rng: &mut impl RngCore,
    ) -> f32 {
        let DaeStep {
            lr,
            corruption,
            first_row,
        } = step;
        let (inp, tgt) = self.layer_input(l, centred, unit);
        let b = inp.ncols();
        let bf = b as f32;
        let layer = &self.layers[l];
        let (h, n_in) = (layer.size(), layer.inputs());
        let ws = &mut self.ws;
        ensure(&mut ws.dae_lo, n_in, 2 * b);
        ensure(&mut ws.dae_hi, h, 2 * b);
        ensure(&mut ws.dae_tmp, h, b);
        ws.dae_target = tgt;
        ws.dae_lo.as_mut_slice()[..n_in * b].copy_from_slice(inp.as_slice());
        mask_inplace(&mut ws.dae_lo.as_mut_slice()[..n_in * b], corruption, rng);
        // H = sig(W x~ + b) into dae_hi[:, B..2B].
        gemm_block(
            1.0,
            View::of(&layer.w),
            View::cols_of(&ws.dae_lo, 0, b),
            0.0,
            &mut ws.dae_hi,
            0,
            b,
        );
        bias_sigmoid(&mut ws.dae_hi, b, b, &layer.b);
        // R = sig(W^T H + b') into dae_lo[:, B..2B]; loss; dR = (R - t) / B.
        gemm_block(
            1.0,
            View::of(&layer.w).t(),
            View::cols_of(&ws.dae_hi, b, b),
            0.0,
            &mut ws.dae_lo,
            0,
            b,
        );
        let mut loss = 0.0;
        {
            let bp = layer.b_prime.as_slice();
            let rec = &mut ws.dae_lo.as_mut_slice()[n_in * b..];
            for (col, tcol) in rec
                .chunks_exact_mut(n_in)
                .zip(ws.dae_target.as_slice().chunks_exact(n_in))
            {
                for ((z, &t), &bb) in col.iter_mut().zip(tcol).zip(bp) {
                    let (lo, p) = ce_logit(*z + bb, t);
                    loss += lo;
                    *z = (p - t) / bf;
                }
            }
        }
        let r0 = first_row.unwrap_or(0).min(h);
        let nr = h - r0;
        // dH = W dR (rows r0..), dZ = dH * H (1 - H).
        gemm_block(
            1.0,
            View::rows_of(&layer.w, r0, nr),
            View::cols_of(&ws.dae_lo, b, b),
            0.0,
            &mut ws.dae_tmp,
            r0,
            0,
        );
        for i in 0..b {
            for k in r0..h {
                let hv = ws.dae_hi[(k, b + i)];
                ws.dae_hi[(k, i)] = ws.dae_tmp[(k, i)] * hv * (1.0 - hv);
            }
        }
        // dW = dZ x~^T + H dR^T, rows r0.. only.
        let layer = &mut self.layers[l];
        gemm_block(
            -lr,
            View::of(&ws.dae_hi).sub_rows(r0, nr),
            View::of(&ws.dae_lo).t(),
            1.0,
            &mut layer.w,
            r0,
            0,
        );
        bias_step(&mut layer.b, &ws.dae_hi, 0, b, r0, lr);
        if first_row.is_none() {
            bias_step(&mut layer.b_prime, &ws.dae_lo, b, b, 0, lr);
        }
        loss / bf
    }

    /// p_k for every move: the mean output of head k over `images` (eq. 5's inputs).
    pub fn predict(&self, mean: &[f32], images: &[&Observation]) -> [f32; NUM_ACTIONS] {
        let mut p = [0.5; NUM_ACTIONS];
        if images.is_empty() {
            return p;
        }
        let out = self.head_outputs(&Self::centred(mean, images));
        for (k, pk) in p.iter_mut().enumerate() {
            *pk = out.row(k).mean();
        }
        p
    }

    /// Applies the sigmoid to a matrix in place (tests).
    #[cfg(test)]
    pub(crate) fn sigmoid_matrix(m: &mut DMatrix<f32>) {
        m.apply(|x| *x = sigmoid(*x));
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rand_batch(d: usize, b: usize, rng: &mut ChaCha8Rng) -> (DMatrix<f32>, DMatrix<f32>) {
        let unit = DMatrix::from_fn(d, b, |_, _| rng.random_range(0.0..1.0f32));
        let centred = unit.map(|u| u - 0.45);
        (centred, unit)
    }

    /// Randomises every parameter (heads included) so no gradient is trivially zero.
    fn randomise(net: &mut Network, rng: &mut ChaCha8Rng) {
        for l in net.layers_mut() {
            l.b = DVector::from_fn(l.b.len(), |_, _| rng.random_range(-0.5..0.5));
            l.b_prime = DVector::from_fn(l.b_prime.len(), |_, _| rng.random_range(-0.5..0.5));
        }
        let h = net.heads_mut();
        h.v = DMatrix::from_fn(h.v.nrows(), h.v.ncols(), |_, _| rng.random_range(-1.0..1.0));
        h.c = DVector::from_fn(h.c.len(), |_, _| rng.random_range(-0.5..0.5));
    }

    /// Central differences in f64 of the f32 loss; compares with the analytic gradient.
    fn check_param(
        net: &mut Network,
        get: &mut dyn FnMut(&mut Network) -> &mut f32,
        analytic: f32,
        loss: &mut dyn FnMut(&mut Network) -> f64,
        what: &str,
    ) {
        let eps = 1e-2f32;
        let x0 = *get(net);
        *get(net) = x0 + eps;
        let lp = loss(net);
        *get(net) = x0 - eps;
        let lm = loss(net);
        *get(net) = x0;
        let num = (lp - lm) / (2.0 * eps as f64);
        let err = (num - analytic as f64).abs();
        let scale = num.abs().max(analytic.abs() as f64).max(1e-2);
        assert!(
            err / scale < 2e-2,
            "{what}: numeric {num} vs analytic {analytic}"
        );
    }

    fn one_head(a: usize, y: f32) -> HeadTargets {
        let mut t = [None; NUM_ACTIONS];
        t[a] = Some(y);
        t
    }

    /// Dense labels (all three heads, section "dense self-supervision" of the README): the
    /// objective is the sum of the heads' L_disc plus lambda L_gen; every head's and the
    /// shared layers' gradients match finite differences, and a head left unlabelled gets
    /// no update.
    #[test]
    fn gradient_check_three_labelled_heads() {
        let mut rng = ChaCha8Rng::seed_from_u64(27);
        let mut net = Network::new(12, &[6, 4], &mut rng);
        randomise(&mut net, &mut rng);
        let (c, u) = rand_batch(12, 3, &mut rng);
        let lambda = 0.2f32;
        let t: HeadTargets = [Some(1.0), Some(0.0), Some(1.0)];
        net.load_raw(&c, &u);
        let s = net.forward_loss(&t, true, lambda);
        // The summed L_disc equals the sum of the three single-head losses.
        let mut single = 0.0;
        for a in 0..3 {
            let mut n = net.clone();
            n.load_raw(&c, &u);
            single += n
                .forward_loss(&one_head(a, t[a].unwrap()), true, lambda)
                .l_disc;
        }
        assert!((s.l_disc - single).abs() < 1e-5, "{} vs {single}", s.l_disc);
        net.backward(&t, lambda, true);
        let mut loss = |n: &mut Network| {
            n.load_raw(&c, &u);
            let s = n.forward_loss(&t, true, lambda);
            s.l_disc as f64 + lambda as f64 * s.l_gen as f64
        };
        // Every head's gradients before any check: a check's forward pass overwrites them.
        let all: Vec<DenseGrads> = (0..3).map(|a| net.dense_grads(true, a)).collect();
        for (a, (grads, dv, dc)) in all.into_iter().enumerate() {
            check_param(
                &mut net,
                &mut |n| &mut n.heads_mut().v[(a, 1)],
                dv[1],
                &mut loss,
                "v",
            );
            check_param(
                &mut net,
                &mut |n| &mut n.heads_mut().c[a],
                dc,
                &mut loss,
                "c",
            );
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[0].w[(2, 5)],
                grads[0].0[(2, 5)],
                &mut loss,
                "W0",
            );
        }
        // Head 1 unlabelled: a step leaves its weights alone, the others move.
        let before = net.heads().clone();
        let t2: HeadTargets = [Some(1.0), None, Some(0.0)];
        net.load_raw(&c, &u);
        net.forward_loss(&t2, true, lambda);
        net.backward(&t2, lambda, true);
        net.apply(&t2, 0.5, true);
        assert_eq!(net.heads().v.row(1), before.v.row(1));
        assert_eq!(net.heads().c[1], before.c[1]);
        assert_ne!(net.heads().v.row(0), before.v.row(0));
        assert_ne!(net.heads().c[2], before.c[2]);
    }

    /// Combined objective through 3 layers: every layer's W, b, b', and the head.
    #[test]
    fn gradient_check_combined_three_layers() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut net = Network::new(12, &[6, 5, 4], &mut rng);
        randomise(&mut net, &mut rng);
        let (c, u) = rand_batch(12, 3, &mut rng);
        let (action, lambda) = (1usize, 0.3f32);
        let t = one_head(action, 1.0);
        net.load_raw(&c, &u);
        net.forward_loss(&t, true, lambda);
        net.backward(&t, lambda, true);
        let (grads, dv, dc) = net.dense_grads(true, action);
        let mut loss = |n: &mut Network| {
            n.load_raw(&c, &u);
            let s = n.forward_loss(&t, true, lambda);
            s.l_disc as f64 + lambda as f64 * s.l_gen as f64
        };
        for l in 0..3 {
            let (dw, db, dbp) = &grads[l];
            for &(r, cc) in &[(0usize, 0usize), (1, 2), (3, 1)] {
                check_param(
                    &mut net,
                    &mut |n| &mut n.layers_mut()[l].w[(r, cc)],
                    dw[(r, cc)],
                    &mut loss,
                    &format!("W{l}[{r},{cc}]"),
                );
            }
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[l].b[2],
                db[2],
                &mut loss,
                &format!("b{l}"),
            );
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[l].b_prime[1],
                dbp[1],
                &mut loss,
                &format!("b'{l}"),
            );
        }
        for k in 0..4 {
            check_param(
                &mut net,
                &mut |n| &mut n.heads_mut().v[(action, k)],
                dv[k],
                &mut loss,
                "v",
            );
        }
        check_param(
            &mut net,
            &mut |n| &mut n.heads_mut().c[action],
            dc,
            &mut loss,
            "c",
        );
    }

    /// The bottom decoder is swept in blocks of 512 inputs: check weights in three blocks.
    #[test]
    fn gradient_check_combined_across_decoder_blocks() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let d = 1100;
        let mut net = Network::new(d, &[4, 3], &mut rng);
        randomise(&mut net, &mut rng);
        let (c, u) = rand_batch(d, 2, &mut rng);
        let (action, lambda) = (0usize, 0.05f32);
        let t = one_head(action, 0.0);
        net.load_raw(&c, &u);
        net.forward_loss(&t, true, lambda);
        net.backward(&t, lambda, true);
        let (grads, _, _) = net.dense_grads(true, action);
        let mut loss = |n: &mut Network| {
            n.load_raw(&c, &u);
            let s = n.forward_loss(&t, true, lambda);
            s.l_disc as f64 + lambda as f64 * s.l_gen as f64
        };
        for &(r, cc) in &[(0usize, 5usize), (2, 600), (3, 1090)] {
            let g = grads[0].0[(r, cc)];
            check_param(
                &mut net,
                &mut |n| &mut n.layers_mut()[0].w[(r, cc)],
                g,
                &mut loss,
                &format!("W0[{r},{cc}]"),
            );
        }
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[0].b[1],
            grads[0].1[1],
            &mut loss,
            "b0",
        );
        check_param(
            &mut net,
            &mut |n| &mut n.layers_mut()[1].w[(1, 2)],
            grads[1].0[(1, 2)],
            &mut loss,
            "W1",
        );
    }

    /// A head alone (L_disc on one layer, no generative term) and the LR baseline.
    #[test]
    fn gradient_check_head_and_lr() {
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        for hidden in [vec![5usize], vec![]] {
            let mut net = Network::new(10, &hidden, &mut rng);
            randomise(&mut net, &mut rng);
            let (c, u) = rand_batch(10, 4, &mut rng);
            let t = one_head(2, 0.0);
            net.load_raw(&c, &u);
            net.forward_loss(&t, false, 0.0);
            net.backward(&t, 0.0, false);
            let (grads, dv, dc) = net.dense_grads(false, 2);
            let mut loss = |n: &mut Network| {
                n.load_raw(&c, &u);
                n.forward_loss(&t, false, 0.0).l_disc as f64
            };
            for k in 0..dv.len().min(5) {
                check_param(
                    &mut net,
                    &mut |n| &mut n.heads_mut().v[(2, k)],
                    dv[k],
                    &mut loss,
                    "v",
                );
            }
            check_param(
                &mut net,
                &mut |n| &mut n.heads_mut().c[2],
                dc,
                &mut loss,
                "c",
            );
            if !hidden.is_empty() {
                let dw = &grads[0].0;
                check_param(
                    &mut net,
                    &mut |n| &mut n.layers_mut()[0].w[(3, 7)],
                    dw[(3, 7)],
                    &mut loss,
                    "W",
                );
            }
        }
    }

    /// The autoencoder layer's own objective (layer-wise pretraining): its SGD step moves
    /// the parameters by -lr times the finite-difference gradient.
    #[test]
    fn gradient_check_autoencoder_layer() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut net = Network::new(9, &[5, 4], &mut rng);
        randomise(&mut net, &mut rng);
        let (c, u) = rand_batch(9, 3, &mut rng);
        for l in 0..2 {
            let loss = |n: &Network| -> f64 {
                let (inp, tgt) = n.layer_input(l, &c, &u);
                let layer = &n.layers()[l];
                let mut h = &layer.w * &inp;
                for mut col in h.column_iter_mut() {
                    col += &layer.b;
                }
                Network::sigmoid_matrix(&mut h);
                let mut r = layer.w.transpose() * &h;
                for mut col in r.column_iter_mut() {
                    col += &layer.b_prime;
                }
                let mut s = 0.0f64;
                for (z, t) in r.iter().zip(tgt.iter()) {
                    s += ce_logit(*z, *t).0 as f64;
                }
                s / inp.ncols() as f64
            };
            let before = net.clone();
            let lr = 1e-3;
            let mut zero_rng = ChaCha8Rng::seed_from_u64(0);
            let step = DaeStep {
                lr,
                corruption: 0.0,
                first_row: None,
            };
            net.layer_dae_step(l, &c, &u, step, &mut zero_rng);
            let after = net.clone();
            net = before.clone();
            let eps = 1e-2f32;
            let num_grad = |f: &mut dyn FnMut(&mut Network) -> &mut f32| {
                let mut n = before.clone();
                let x0 = *f(&mut n);
                *f(&mut n) = x0 + eps;
                let lp = loss(&n);
                *f(&mut n) = x0 - eps;
                let lm = loss(&n);
                (lp - lm) / (2.0 * eps as f64)
            };
            for &(r, cc) in &[(0usize, 0usize), (2, 3), (3, 1)] {
                let num = num_grad(&mut |n| &mut n.layers_mut()[l].w[(r, cc)]);
                let step = (before.layers()[l].w[(r, cc)] - after.layers()[l].w[(r, cc)]) as f64
                    / lr as f64;
                assert!(
                    (num - step).abs() / num.abs().max(1e-2) < 3e-2,
                    "layer {l} W[{r},{cc}]: {num} vs {step}"
                );
            }
            let num = num_grad(&mut |n| &mut n.layers_mut()[l].b[1]);
            let step = (before.layers()[l].b[1] - after.layers()[l].b[1]) as f64 / lr as f64;
            assert!(
                (num - step).abs() / num.abs().max(1e-2) < 3e-2,
                "layer {l} b: {num} vs {step}"
            );
            let num = num_grad(&mut |n| &mut n.layers_mut()[l].b_prime[2]);
            let step =
                (before.layers()[l].b_prime[2] - after.layers()[l].b_prime[2]) as f64 / lr as f64;
            assert!(
                (num - step).abs() / num.abs().max(1e-2) < 3e-2,
                "layer {l} b': {num} vs {step}"
            );
        }
    }

    /// With `first_row`, only the given neurons change.
    #[test]
    fn layer_step_restricted_to_new_rows() {
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let mut net = Network::new(9, &[6, 4], &mut rng);
        let (c, u) = rand_batch(9, 5, &mut rng);
        let before = net.clone();
        let step = DaeStep {
            lr: 0.5,
            corruption: 0.15,
            first_row: Some(4),
        };
        net.layer_dae_step(0, &c, &u, step, &mut rng);
        let (w0, w1) = (&before.layers()[0].w, &net.layers()[0].w);
        assert_eq!(w0.rows(0, 4), w1.rows(0, 4));
        assert_ne!(w0.rows(4, 2), w1.rows(4, 2));
        assert_eq!(before.layers()[0].b_prime, net.layers()[0].b_prime);
        assert_eq!(before.layers()[1], net.layers()[1]);
        assert_eq!(before.heads(), net.heads());
    }

    #[test]
    fn masking_rate_is_the_corruption_level() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut xs = vec![1.0f32; 100_000];
        mask_inplace(&mut xs, 0.15, &mut rng);
        let zeros = xs.iter().filter(|&&x| x == 0.0).count() as f64 / 1e5;
        assert!((zeros - 0.15).abs() < 0.005, "{zeros}");
    }
}
