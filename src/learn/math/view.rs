//! Strided views of column-major matrices: the operands of every GEMM.

use nalgebra::DMatrix;

/// A read-only strided view of a column-major matrix (rows x cols, element (i, j) at
/// `ptr + i * rs + j * cs`). Transposition is a swap of the strides, so every GEMM of the
/// network is one call with no copy.
#[derive(Clone, Copy)]
pub(crate) struct View<'a> {
    data: &'a [f32],
    offset: usize,
    pub rows: usize,
    pub cols: usize,
    pub(super) rs: isize,
    pub(super) cs: isize,
}

impl<'a> View<'a> {
    /// The whole matrix.
    pub fn of(m: &'a DMatrix<f32>) -> Self {
        View {
            data: m.as_slice(),
            offset: 0,
            rows: m.nrows(),
            cols: m.ncols(),
            rs: 1,
            cs: m.nrows() as isize,
        }
    }

    /// Rows `r0..r0 + n` of the matrix.
    pub fn rows_of(m: &'a DMatrix<f32>, r0: usize, n: usize) -> Self {
        assert!(r0 + n <= m.nrows());
        View {
            data: m.as_slice(),
            offset: r0,
            rows: n,
            cols: m.ncols(),
            rs: 1,
            cs: m.nrows() as isize,
        }
    }

    /// Columns `c0..c0 + n` of the matrix.
    pub fn cols_of(m: &'a DMatrix<f32>, c0: usize, n: usize) -> Self {
        assert!(c0 + n <= m.ncols());
        View {
            data: m.as_slice(),
            offset: c0 * m.nrows(),
            rows: m.nrows(),
            cols: n,
            rs: 1,
            cs: m.nrows() as isize,
        }
    }

    /// Rows `r0..r0 + n` of this view.
    pub fn sub_rows(self, r0: usize, n: usize) -> Self {
        assert!(r0 + n <= self.rows);
        View {
            offset: (self.offset as isize + r0 as isize * self.rs) as usize,
            rows: n,
            ..self
        }
    }

    /// The transpose (no copy).
    pub fn t(self) -> Self {
        View {
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
            ..self
        }
    }

    /// The address of element (0, 0); dereferenced only after [`View::check`].
    pub(super) fn ptr(&self) -> *const f32 {
        self.data.as_ptr().wrapping_add(self.offset)
    }

    /// Panics unless every element lies inside the slice (first and last, with
    /// non-negative strides, so every one between).
    pub(super) fn check(&self) {
        if self.rows > 0 && self.cols > 0 {
            let last = self.offset as isize
                + (self.rows as isize - 1) * self.rs
                + (self.cols as isize - 1) * self.cs;
            assert!(
                last >= 0 && (last as usize) < self.data.len(),
                "view out of bounds"
            );
        }
    }
}
