//! The network shared by RA-DAE, SDAE and LR: tied-weight sigmoid denoising autoencoder
//! layers (section 3), and K single-output sigmoid heads on the top layer (section 4,
//! "K single node softmax layers"; docs/ALGORITHM.md section 1).
//!
//! Notation follows the paper: hidden layer l (1-based in the comments, 0-based in the
//! code) computes `h_l = sig(W_l h_{l-1} + b_l)` and reconstructs its input with the
//! tied decoder `sig(W_l^T h_l + b'_l)`; head k outputs `p_k = sig(v_k . h_J + c_k)`.
//!
//! # Mean subtraction meets cross-entropy (docs/ALGORITHM.md section 1)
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
//! - Combined (docs/ALGORITHM.md section 1, the authors' fine-tuning objective):
//!   L_disc + lambda * L_gen, where L_gen is the reconstruction of the input through the
//!   whole stack (encode to h_J, decode down with the tied transposes). One forward pass
//!   on the clean input serves both terms, so a step costs one pass through W_1 each way.
//! - Layer-wise DAE objective (greedy pretraining, and Increment's training of new
//!   neurons): layer l reconstructs its clean input from its masked input.
//!
//! Batches are matrices with one column per image (column-major), so every product is
//! one GEMM on a strided view (transposes are free); the workspace is reused across
//! steps, so the hot loop allocates nothing once the shapes are stable.
//!
//! # Files
//! - `types.rs`: the layers, heads, step settings and the [`Network`] itself (construction,
//!   accessors, the training workspace).
//! - `train.rs`: the combined-objective training step ([`Network::combined_step`]).
//! - `dae.rs`: the layer-wise denoising step and per-image reconstruction errors
//!   ([`Network::layer_dae_step`], [`Network::layer_recon_errors`]).
//! - `infer.rs`: clean forward passes and prediction ([`Network::predict`]).

mod dae;
mod infer;
mod train;
mod types;

#[cfg(test)]
mod tests;

pub(crate) use types::init_weights;
#[cfg(test)]
pub(crate) use types::DenseGrads;
pub use types::{BatchTargets, DaeLayer, DaeStep, HeadTargets, Heads, Network, StepLoss};
