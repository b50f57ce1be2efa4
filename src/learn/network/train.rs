//! The combined-objective training step (L_disc + lambda * L_gen): loading a batch, the
//! fused forward pass and losses, the backward pass, the SGD update, and the bias helpers
//! the other passes share.

use super::types::ensure;
#[cfg(test)]
use super::types::DenseGrads;
use super::types::{BatchTargets, HeadTargets, Network, StepLoss};
use crate::action::NUM_ACTIONS;
use crate::learn::math::{ce_column, ce_logit, gemm, gemm_block, gemm_then, sigmoid, View};
use crate::preprocess::Observation;
use nalgebra::{DMatrix, DVector};

/// Adds `bias` to every column of the first `cols` columns of `m`, then applies the
/// sigmoid.
pub(super) fn bias_sigmoid(m: &mut DMatrix<f32>, c0: usize, cols: usize, bias: &DVector<f32>) {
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
pub(super) fn bias_step(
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
    #[cfg(test)]
    pub(crate) fn forward_loss<'t>(
        &mut self,
        targets: impl Into<BatchTargets<'t>>,
        gen: bool,
        lambda: f32,
    ) -> StepLoss {
        self.forward_loss_with(targets.into(), gen, lambda, false)
    }

    /// [`Network::forward_loss`]; with `pre0`, the bottom layer's encoder product is the
    /// one the previous step's fused update left in `ws.enc0` (the same batch).
    fn forward_loss_with(
        &mut self,
        targets: BatchTargets<'_>,
        gen: bool,
        lambda: f32,
        pre0: bool,
    ) -> StepLoss {
        let j = self.layers.len();
        let b = self.ws.batch;
        let ws = &mut self.ws;
        // Encoder.
        for l in 0..j {
            let (lo, rest) = ws.lo.split_at_mut(l + 1);
            let input = View::cols_of(&lo[l], 0, b);
            let layer = &self.layers[l];
            let (out, c0) = if l + 1 < j {
                (&mut rest[0], 0)
            } else {
                (&mut ws.hi[l], b)
            };
            if l == 0 && pre0 {
                let h = out.nrows();
                out.as_mut_slice()[c0 * h..(c0 + b) * h].copy_from_slice(ws.enc0.as_slice());
            } else {
                gemm_block(1.0, View::of(&layer.w), input, 0.0, out, 0, c0);
            }
            bias_sigmoid(out, c0, b, &layer.b);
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
            for a in (0..NUM_ACTIONS).filter(|&a| targets.trains(a)) {
                let c = self.heads.c[a];
                let mut head_loss = 0.0;
                for i in 0..b {
                    // An image that does not label this head adds nothing (its error
                    // stays 0 in `backward`).
                    let Some(y) = targets.get(i, a) else { continue };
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
                                l_gen += ce_column(col, tc, &bp[r0..r0 + n], scale);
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
    pub(crate) fn backward<'t>(
        &mut self,
        targets: impl Into<BatchTargets<'t>>,
        lambda: f32,
        gen: bool,
    ) {
        let targets = targets.into();
        let j = self.layers.len();
        let b = self.ws.batch;
        let bf = b as f32;
        let ws = &mut self.ws;
        for a in 0..NUM_ACTIONS {
            for (i, p) in ws.head[a * b..(a + 1) * b].iter_mut().enumerate() {
                *p = match targets.get(i, a) {
                    Some(y) => (*p - y) / bf,
                    None => 0.0,
                };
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
            for k in (0..NUM_ACTIONS).filter(|&k| targets.trains(k)) {
                heads[nl] = k;
                nl += 1;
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
    #[cfg(test)]
    pub(crate) fn apply<'t>(&mut self, targets: impl Into<BatchTargets<'t>>, lr: f32, gen: bool) {
        self.apply_with(targets.into(), lr, gen, false);
    }

    /// [`Network::apply`]; with `next0`, the bottom layer's update also computes the next
    /// step's encoder product on the same input into `ws.enc0` (one sweep over W_1).
    fn apply_with(&mut self, targets: BatchTargets<'_>, lr: f32, gen: bool, next0: bool) {
        let j = self.layers.len();
        let b = self.ws.batch;
        if next0 && j > 0 {
            ensure(&mut self.ws.enc0, self.layers[0].size(), b);
        }
        let ws = &mut self.ws;
        let k = if gen { 2 * b } else { b };
        for l in 0..j {
            let layer = &mut self.layers[l];
            let hi = View::cols_of(&ws.hi[l], 0, k);
            let lo = View::cols_of(&ws.lo[l], 0, k);
            if l == 0 && next0 {
                let x = View::cols_of(&ws.lo[0], 0, b);
                gemm_then(-lr, hi, lo.t(), 1.0, &mut layer.w, x, &mut ws.enc0);
            } else {
                gemm(-lr, hi, lo.t(), 1.0, &mut layer.w);
            }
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
        for action in (0..NUM_ACTIONS).filter(|&k| targets.trains(k)) {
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

    /// One SGD step of the combined objective L_disc + lambda * L_gen (docs/ALGORITHM.md
    /// section 1) on a batch with head targets `targets`, training every labelled head and
    /// every hidden layer.
    ///
    /// The input is **clean**: masking noise belongs to the generative, layer-wise
    /// training ([`Network::layer_dae_step`]; docs/ALGORITHM.md section 1, "Denoising"), as
    /// in SDAE's supervised fine-tuning (Vincent et al. 2010). Masking here too made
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
        self.combined_steps(mean, images, targets, lr, lambda, 1)
    }

    /// [`Network::combined_step`] on a batch whose images carry their own targets
    /// (`targets[i]` for image i): a replay minibatch drawn image by image from B_r.
    pub fn combined_step_each<'a, I>(
        &mut self,
        mean: &[f32],
        images: I,
        targets: &[HeadTargets],
        lr: f32,
        lambda: f32,
    ) -> StepLoss
    where
        I: ExactSizeIterator<Item = &'a Observation>,
    {
        assert_eq!(images.len(), targets.len(), "one target set per image");
        self.steps_on(mean, images, BatchTargets::Each(targets), lr, lambda, 1)
    }

    /// `iterations` (at least 1) [`Network::combined_step`]s on the same batch; returns
    /// the first step's losses. The results are those of the separate steps, bit for bit,
    /// but the batch is loaded once, and each step but the last computes the next one's
    /// bottom encoder product `W_1 x` in its update of W_1 ([`gemm_then`]), which saves
    /// one of the four sweeps over W_1 on every repeated step.
    pub fn combined_steps<'a, I>(
        &mut self,
        mean: &[f32],
        images: I,
        targets: &HeadTargets,
        lr: f32,
        lambda: f32,
        iterations: usize,
    ) -> StepLoss
    where
        I: ExactSizeIterator<Item = &'a Observation>,
    {
        self.steps_on(
            mean,
            images,
            BatchTargets::Same(targets),
            lr,
            lambda,
            iterations,
        )
    }

    fn steps_on<'a, I>(
        &mut self,
        mean: &[f32],
        images: I,
        targets: BatchTargets<'_>,
        lr: f32,
        lambda: f32,
        iterations: usize,
    ) -> StepLoss
    where
        I: ExactSizeIterator<Item = &'a Observation>,
    {
        self.load_batch(mean, images);
        let gen = lambda != 0.0 && !self.layers.is_empty();
        let n = iterations.max(1);
        let mut first = None;
        for it in 0..n {
            let loss = self.forward_loss_with(targets, gen, lambda, it > 0);
            self.backward(targets, lambda, gen);
            self.apply_with(targets, lr, gen, it + 1 < n);
            first.get_or_insert(loss);
        }
        first.expect("at least one step")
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
}
