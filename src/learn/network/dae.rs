//! The layer-wise denoising objective (greedy pretraining, and Increment's training of
//! new neurons): masking noise, per-image reconstruction errors, one SGD step of a layer.

use super::train::{bias_sigmoid, bias_step};
use super::types::{ensure, DaeStep, Network};
use crate::learn::math::{ce_logit, gemm, gemm_block, View};
use nalgebra::DMatrix;
use rand::RngCore;

/// Masking noise (section 3.3): zeroes each value with probability `p`, drawing 16-bit
/// uniforms four at a time from one `u64` (probability resolution 1/65536).
pub(super) fn mask_inplace(xs: &mut [f32], p: f32, rng: &mut impl RngCore) {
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

impl Network {
    /// Input of layer `l` (clean): the centred image for l = 0, h_{l-1} above; and the
    /// layer's reconstruction target: the [0, 1] image for l = 0, h_{l-1} above.
    pub(super) fn layer_input(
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

    /// Per-image reconstruction error (layer-wise DAE cross-entropy, clean input) of
    /// layer `l`: Increment uses it to pick the harder examples of B_r (docs/ALGORITHM.md
    /// section 4, authors: above-median error).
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
}
