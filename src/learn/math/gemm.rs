//! The safe entry points: shapes and bounds checked, then the kernel for the product's
//! shape (ours for the network's skinny products, matrixmultiply's sgemm otherwise).

use super::kernels::{self, Gemm, Then};
use super::View;
use nalgebra::DMatrix;
use std::cell::Cell;

thread_local! {
    /// FLOPs (2 per multiply-add) of the products this thread asked for, for the
    /// benchmark's rates ([`flops`]).
    static FLOPS: Cell<u64> = const { Cell::new(0) };
}

/// FLOPs (2 per multiply-add) of every product of the three entry points this thread has
/// run so far; a benchmark reads it before and after the work it times.
pub(crate) fn flops() -> u64 {
    FLOPS.with(Cell::get)
}

/// Counts the FLOPs of an m x k by k x n product.
fn count(m: usize, k: usize, n: usize) {
    FLOPS.with(|f| f.set(f.get() + 2 * (m * k * n) as u64));
}

/// `C[r0.., c0..] = alpha * A * B + beta * C[r0.., c0..]`: the block of `A.rows x B.cols`
/// at row `r0`, column `c0` of `c` is written.
pub(crate) fn gemm_block(
    alpha: f32,
    a: View<'_>,
    b: View<'_>,
    beta: f32,
    c: &mut DMatrix<f32>,
    r0: usize,
    c0: usize,
) {
    assert_eq!(a.cols, b.rows, "gemm: inner dimensions differ");
    assert!(r0 + a.rows <= c.nrows(), "gemm: row range out of bounds");
    assert!(c0 + b.cols <= c.ncols(), "gemm: column range out of bounds");
    a.check();
    b.check();
    let (m, k, n) = (a.rows, a.cols, b.cols);
    count(m, k, n);
    if m == 0 || n == 0 {
        return;
    }
    let csc = c.nrows() as isize;
    let start = r0 + c0 * c.nrows();
    let cs = &mut c.as_mut_slice()[start..];
    if k == 0 {
        // matrixmultiply requires k > 0 for nothing, but make beta explicit.
        for j in 0..n {
            for i in 0..m {
                let x = &mut cs[i + j * csc as usize];
                *x = if beta == 0.0 { 0.0 } else { beta * *x };
            }
        }
        return;
    }
    // The views were bounds-checked above (first and last element inside their slices,
    // non-negative strides); `c` is exclusively borrowed, so it aliases neither `a` nor
    // `b`, and the written block lies inside it: `g` is valid (see `kernels::Gemm`).
    let g = Gemm::of_views(alpha, a, b, beta, cs.as_mut_ptr(), csc);
    // The network's products are skinny (n = batch size <= 8 columns, or inner
    // dimension 2B <= 16): matrixmultiply would repack the big weight matrix on every
    // call, which costs more than the arithmetic. These three kernels read it once, in
    // place.
    if n <= 8 && a.rs == 1 && k >= 16 {
        // SAFETY: `g` is valid, 1 <= n <= 8, A's columns are contiguous.
        unsafe { kernels::dispatch_cols(&g) };
    } else if n <= 8 && a.cs == 1 && b.rs == 1 && m >= 16 {
        // SAFETY: `g` is valid, 1 <= n <= 8, A's rows and B's columns are contiguous.
        unsafe { kernels::dispatch_dots(&g) };
    } else if k <= 16 && a.rs == 1 && m >= 16 {
        // SAFETY: `g` is valid, k <= 16, A's columns are contiguous.
        unsafe { kernels::rank_update(&g) };
    } else {
        // SAFETY: `g` is valid, which is matrixmultiply's contract too (C's strides 1 and
        // `csc`, every element of the three operands inside its allocation).
        unsafe {
            matrixmultiply::sgemm(
                m, k, n, alpha, g.a, a.rs, a.cs, g.b, b.rs, b.cs, beta, g.c, 1, csc,
            )
        };
    }
}

/// The weight update `C = alpha A B + beta C` (inner dimension <= 16) followed by the
/// next step's encoder product with the updated C into Z's first columns, `Z[..,
/// ..X.cols] = C X`: the same results, bit for bit, as `gemm(alpha, a, b, beta, c)` then
/// `gemm_block(1.0, View::of(c), x, 0.0, z, 0, 0)`, but in one sweep over C when those two calls would
/// take the AVX2 rank and column kernels (C of 16..=128 rows, X of at most 8 columns):
/// each tile of C, once updated, is multiplied into Z's sums while still in registers,
/// every sum keeping the column kernel's chain of FMAs in the order of C's columns.
pub(crate) fn gemm_then(
    alpha: f32,
    a: View<'_>,
    b: View<'_>,
    beta: f32,
    c: &mut DMatrix<f32>,
    x: View<'_>,
    z: &mut DMatrix<f32>,
) {
    let (m, k, n, nb) = (a.rows, a.cols, b.cols, x.cols);
    let fusable = a.rs == 1
        && (1..=16).contains(&k)
        && (16..=128).contains(&m)
        && n >= 16
        && (1..=8).contains(&nb);
    if fusable {
        assert_eq!(a.cols, b.rows, "gemm_then: inner dimensions differ");
        assert!(
            m == c.nrows() && n == c.ncols(),
            "gemm_then: C of the wrong size"
        );
        assert_eq!(x.rows, n, "gemm_then: X of the wrong size");
        assert!(
            z.nrows() == m && nb <= z.ncols(),
            "gemm_then: Z of the wrong size"
        );
        a.check();
        b.check();
        x.check();
        // The views were bounds-checked above; `c` and `z` are exclusively borrowed (so
        // alias no view) and the written blocks lie inside them: `g` and `t` are valid
        // (see `kernels::Gemm` and `kernels::Then`).
        let g = Gemm::of_views(alpha, a, b, beta, c.as_mut_slice().as_mut_ptr(), m as isize);
        let t = Then {
            x: x.ptr(),
            rsx: x.rs,
            csx: x.cs,
            z: z.as_mut_slice().as_mut_ptr(),
            ldz: m as isize,
        };
        // SAFETY: `g` and `t` are valid, k <= 16, A's columns are contiguous.
        let done = unsafe { kernels::rank_then_cols(&g, &t, nb) };
        if done {
            count(m, k, n);
            count(m, n, nb);
            return;
        }
    }
    gemm(alpha, a, b, beta, c);
    gemm_block(1.0, View::of(c), x, 0.0, z, 0, 0);
}

/// `C = alpha * A * B + beta * C`.
pub(crate) fn gemm(alpha: f32, a: View<'_>, b: View<'_>, beta: f32, c: &mut DMatrix<f32>) {
    assert_eq!(a.rows, c.nrows(), "gemm: row counts differ");
    assert_eq!(b.cols, c.ncols(), "gemm: column counts differ");
    gemm_block(alpha, a, b, beta, c, 0, 0);
}
