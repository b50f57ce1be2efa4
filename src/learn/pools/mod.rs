//! The data pools of RA-DAE (section 4): B_r, the tau most recent batches, and B_ft, the
//! fine-tuning pool of eq. 6 (docs/ALGORITHM.md section 3).
//!
//! Images are stored as the camera's 8-bit [`Observation`]s behind an [`Arc`], so an image
//! held by both pools costs its 7424 bytes once; at tau = 10000 batches of 5 images an `f32`
//! copy would take 1.5 GB per pool, the 8-bit shared form at most 0.75 GB for both.
//!
//! Both pools serialise compactly ([`ReplayPool::to_bytes`], [`Pools::to_bytes`]): one table
//! of distinct images as raw bytes, then batches as indices into it, so sharing survives a
//! checkpoint. Decoding checks every length and index: a truncated or foreign buffer gives a
//! [`PoolDecodeError`], never a panic.
//!
//! # Files
//! - `batch.rs`: one stored batch, [`PoolBatch`].
//! - `store.rs`: the bounded ring of batches both pools share, sampling and memory
//!   accounting.
//! - `pool.rs`: B_r and B_ft ([`ReplayPool`], [`FineTunePool`], [`Pools`]): what they admit
//!   and evict, sampling, memory.
//! - `codec.rs`: the compact byte form and serde ([`PoolDecodeError`]).
//!
//! [`Observation`]: crate::preprocess::Observation
//! [`Arc`]: std::sync::Arc

mod batch;
mod codec;
mod pool;
mod store;

#[cfg(test)]
mod tests;

pub use batch::PoolBatch;
pub use codec::PoolDecodeError;
pub use pool::{FineTunePool, Pools, ReplayPool, PAPER_TAU};
