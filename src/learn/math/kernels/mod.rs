//! Kernels for the network's skinny products on raw operands, described by one
//! [`Gemm`] (BLAS-style sizes, pointers and strides, and the contract every kernel's
//! `# Safety` section refers to): a portable version of each, AVX2 + FMA versions chosen
//! at run time, and the fused update-then-encoder sweep.

#[cfg(target_arch = "x86_64")]
mod avx2;
#[cfg(target_arch = "x86_64")]
mod avx2_fused;
mod desc;
mod dispatch;
mod portable;

#[cfg(test)]
mod props;

pub(crate) use desc::{Gemm, Then};
pub(crate) use dispatch::{dispatch_cols, dispatch_dots, rank_then_cols, rank_update};
