//! The operands of one kernel call, and the contract every kernel relies on.

use crate::learn::math::View;

/// One product `C = alpha A B + beta C` on raw operands: A is m x k with element
/// (i, p) at `a + i rsa + p csa`, B is k x n with (p, j) at `b + p rsb + j csb`, C is
/// column-major with column stride `ldc`. Each kernel documents the strides it needs
/// to be unit.
///
/// # Validity
///
/// Every kernel's `# Safety` section requires its `Gemm` to be *valid*:
///
/// - the strides are non-negative, and `ldc >= m` (C's columns do not overlap);
/// - A's span, from A(0, 0) to A(m - 1, k - 1), lies inside one live allocation and is
///   readable for the whole call; so does B's, from B(0, 0) to B(k - 1, n - 1);
/// - C's span, from C(0, 0) to C(m - 1, n - 1), lies inside one live allocation, is
///   readable and writable, overlaps neither A's nor B's span, and nothing else reads or
///   writes it during the call.
///
/// [`Gemm::of_views`] on two checked [`View`]s and the block of an exclusively borrowed
/// matrix gives a valid `Gemm`. Spans rather than elements because some AVX2 kernels
/// read, or write back unchanged, a few floats past a column's last row: they do so only
/// where those floats are the next column's first rows or padding, inside the span
/// (each kernel says when).
#[derive(Clone, Copy)]
pub(crate) struct Gemm {
    /// Rows of A and C.
    pub m: usize,
    /// Columns of A, rows of B.
    pub k: usize,
    /// Columns of B and C.
    pub n: usize,
    /// Factor on the product.
    pub alpha: f32,
    /// Factor on C's old value; with 0 the old values do not enter the result (they may
    /// be NaN).
    pub beta: f32,
    /// A(0, 0).
    pub a: *const f32,
    /// A's row stride.
    pub rsa: isize,
    /// A's column stride.
    pub csa: isize,
    /// B(0, 0).
    pub b: *const f32,
    /// B's row stride.
    pub rsb: isize,
    /// B's column stride.
    pub csb: isize,
    /// C(0, 0).
    pub c: *mut f32,
    /// C's column stride.
    pub ldc: isize,
}

impl Gemm {
    /// The descriptor of `C = alpha A B + beta C` for two views (their sizes, first
    /// elements and strides) and C's block at `c` with column stride `ldc`. Building
    /// it reads nothing; it is valid (see [`Gemm`]) once both views passed their check
    /// and `c` points at an exclusively borrowed m x n block with column stride `ldc`.
    pub(crate) fn of_views(
        alpha: f32,
        a: View<'_>,
        b: View<'_>,
        beta: f32,
        c: *mut f32,
        ldc: isize,
    ) -> Self {
        Gemm {
            m: a.rows,
            k: a.cols,
            n: b.cols,
            alpha,
            beta,
            a: a.ptr(),
            rsa: a.rs,
            csa: a.cs,
            b: b.ptr(),
            rsb: b.rs,
            csb: b.cs,
            c,
            ldc,
        }
    }
}

/// The second product of the fused sweep: after the rank update of a [`Gemm`] (C m x n,
/// m <= 128), the column kernel's product `Z = C X` with the updated C (X: n x NB,
/// element (p, j) at `x + p rsx + j csx`; Z column-major, column stride `ldz`), in one
/// sweep over C.
///
/// # Validity
///
/// As for [`Gemm`]: the strides non-negative, `ldz >= m`; X's span, from X(0, 0) to
/// X(n - 1, NB - 1), readable; Z's span, from Z(0, 0) to Z(m - 1, NB - 1), readable and
/// writable, overlapping none of A's, B's, C's and X's spans, and accessed by nothing
/// else during the call.
#[derive(Clone, Copy)]
pub(crate) struct Then {
    /// X(0, 0).
    pub x: *const f32,
    /// X's row stride.
    pub rsx: isize,
    /// X's column stride.
    pub csx: isize,
    /// Z(0, 0).
    pub z: *mut f32,
    /// Z's column stride.
    pub ldz: isize,
}
