//! Inference: clean forward passes of centred batches, the heads' outputs, and
//! prediction of p_k for every move.

use super::train::bias_sigmoid;
use super::types::Network;
use crate::action::NUM_ACTIONS;
use crate::learn::math::{gemm, sigmoid, View};
use crate::preprocess::Observation;
use nalgebra::DMatrix;

impl Network {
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

    /// Activations of layers 0..l (exclusive end), bottom first.
    pub(super) fn activations_upto(&self, input: &DMatrix<f32>, l: usize) -> Vec<DMatrix<f32>> {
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
