//! Numeric kernels of the learning core: GEMM on strided views (our own skinny kernels
//! for the network's products, matrixmultiply's tuned sgemm for the rest), and
//! branch-free `exp`, sigmoid and softplus that the compiler vectorises.
//!
//! Why our own `exp`: one SGD step evaluates about 40 000 sigmoids and cross-entropies
//! (7424 pixels x batch 5, for the reconstruction); libm's scalar `expf`/`logf` would cost
//! a third of the step. The polynomials ([`activation`], Cephes' `expf`, an `atanh`
//! series for `ln` on [1, 2]) are accurate to a few ulp, enough for finite-difference
//! checks.
//!
//! Split by concern: [`view`] (strided views, transposes without copies), [`gemm`] (the
//! safe entry points: bounds checks, then the choice of kernel), `kernels` (the unsafe
//! kernels on raw operands, by instruction set: `kernels/portable.rs`,
//! `kernels/avx2.rs`, `kernels/avx2_fused.rs`; their contract is on `kernels::Gemm`),
//! [`activation`] (`exp`, sigmoid, cross-entropy).

pub(crate) mod activation;
pub(crate) mod gemm;
mod kernels;
pub(crate) mod view;

#[cfg(test)]
mod tests;

pub(crate) use activation::{ce_column, ce_logit, sigmoid};
pub(crate) use gemm::{flops, gemm, gemm_block, gemm_then};
pub(crate) use view::View;
