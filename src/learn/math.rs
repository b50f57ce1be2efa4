//! Numeric kernels of the learning core: GEMM on strided views (matrixmultiply's
//! tuned sgemm, the one nalgebra uses), and branch-free `exp`, sigmoid and softplus that
//! the compiler vectorises.
//!
//! Why our own `exp`: one SGD step evaluates about 40 000 sigmoids and cross-entropies
//! (7424 pixels x batch 5, for the reconstruction); libm's scalar `expf`/`logf` would cost
//! a third of the step. The polynomials below (Cephes' `expf`, an `atanh` series for
//! `ln` on [1, 2]) are accurate to a few ulp, enough for finite-difference checks.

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
    rs: isize,
    cs: isize,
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
    fn ptr(&self) -> *const f32 {
        self.data.as_ptr().wrapping_add(self.offset)
    }

    fn check(&self) {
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
    // SAFETY (all branches): the views were bounds-checked above (first and last element
    // inside their slices, non-negative strides); `c` is exclusively borrowed, so it
    // aliases neither `a` nor `b`, and the written block lies inside it.
    unsafe {
        let g = skinny::Gemm::of_views(alpha, a, b, beta, cs.as_mut_ptr(), csc);
        // The network's products are skinny (n = batch size <= 8 columns, or inner
        // dimension 2B <= 16): matrixmultiply would repack the big weight matrix on
        // every call, which costs more than the arithmetic. These three kernels read it
        // once, in place.
        if n <= 8 && a.rs == 1 && k >= 16 {
            skinny::dispatch_cols(&g);
            return;
        }
        if n <= 8 && a.cs == 1 && b.rs == 1 && m >= 16 {
            skinny::dispatch_dots(&g);
            return;
        }
        if k <= 16 && a.rs == 1 && m >= 16 {
            skinny::rank_update(&g);
            return;
        }
        matrixmultiply::sgemm(
            m, k, n, alpha, g.a, a.rs, a.cs, g.b, b.rs, b.cs, beta, g.c, 1, csc,
        );
    }
}

/// Kernels for skinny products: AVX2 + FMA intrinsics, chosen at run time, and a plain
/// fallback for other CPUs. They read their operands through a [`skinny::Gemm`]
/// descriptor (BLAS-style sizes, pointers and strides).
mod skinny {
    /// One product `C = alpha A B + beta C` on raw operands: A is m x k with element
    /// (i, p) at `a + i rsa + p csa`, B is k x n with (p, j) at `b + p rsb + j csb`, C is
    /// column-major with column stride `ldc`. Each kernel documents the strides it needs
    /// to be unit.
    #[derive(Clone, Copy)]
    pub(super) struct Gemm {
        pub m: usize,
        pub k: usize,
        pub n: usize,
        pub alpha: f32,
        pub beta: f32,
        pub a: *const f32,
        pub rsa: isize,
        pub csa: isize,
        pub b: *const f32,
        pub rsb: isize,
        pub csb: isize,
        pub c: *mut f32,
        pub ldc: isize,
    }

    impl Gemm {
        /// The descriptor of `C = alpha A B + beta C` for two views (their sizes, first
        /// elements and strides) and C's block at `c` with column stride `ldc`. Building
        /// it reads nothing; the kernels may run on it once both views passed their check.
        pub(super) fn of_views(
            alpha: f32,
            a: super::View<'_>,
            b: super::View<'_>,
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

    /// Column count dispatch to a const generic (1..=8).
    macro_rules! by_n {
        ($n:expr, $($f:ident)::+, $($g:expr),+) => {
            match $n {
                1 => $($f)::+::<1>($($g),+),
                2 => $($f)::+::<2>($($g),+),
                3 => $($f)::+::<3>($($g),+),
                4 => $($f)::+::<4>($($g),+),
                5 => $($f)::+::<5>($($g),+),
                6 => $($f)::+::<6>($($g),+),
                7 => $($f)::+::<7>($($g),+),
                _ => $($f)::+::<8>($($g),+),
            }
        };
    }

    fn has_simd() -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    }

    #[inline(always)]
    unsafe fn store(c: *mut f32, v: f32, alpha: f32, beta: f32) {
        *c = if beta == 0.0 {
            alpha * v
        } else {
            alpha * v + beta * *c
        };
    }

    /// C (m x N) = alpha A B + beta C with A's columns contiguous (`rsa` = 1):
    /// accumulates A[:, p] * B[p, j] over p, 64 rows at a time in registers.
    #[inline(always)]
    unsafe fn cols<const N: usize>(g: &Gemm) {
        let mut r0 = 0usize;
        while r0 + 64 <= g.m {
            cols_block::<N, 64>(g, r0);
            r0 += 64;
        }
        while r0 + 16 <= g.m {
            cols_block::<N, 16>(g, r0);
            r0 += 16;
        }
        while r0 < g.m {
            cols_block::<N, 1>(g, r0);
            r0 += 1;
        }
    }

    #[inline(always)]
    unsafe fn cols_block<const N: usize, const R: usize>(g: &Gemm, r0: usize) {
        let mut acc = [[0f32; R]; N];
        for p in 0..g.k {
            let col = (g.a.offset(p as isize * g.csa).add(r0) as *const [f32; R]).read_unaligned();
            for (j, accj) in acc.iter_mut().enumerate() {
                let bv = *g.b.offset(p as isize * g.rsb + j as isize * g.csb);
                for r in 0..R {
                    accj[r] += col[r] * bv;
                }
            }
        }
        for (j, accj) in acc.iter().enumerate() {
            for (r, &v) in accj.iter().enumerate() {
                store(
                    g.c.offset(j as isize * g.ldc).add(r0 + r),
                    v,
                    g.alpha,
                    g.beta,
                );
            }
        }
    }

    /// C (m x N) = alpha A B + beta C with A's rows contiguous (`csa` = 1) and B's
    /// columns contiguous (`rsb` = 1): N dot products per row of A, sharing its loads.
    #[inline(always)]
    unsafe fn dots<const N: usize>(g: &Gemm) {
        let (k, lda, ldb) = (g.k, g.rsa, g.csb);
        let kc = k / 16 * 16;
        for i in 0..g.m {
            let ar = g.a.offset(i as isize * lda);
            let mut acc = [[0f32; 16]; N];
            let mut p = 0;
            while p < kc {
                let av = (ar.add(p) as *const [f32; 16]).read_unaligned();
                for (j, accj) in acc.iter_mut().enumerate() {
                    let bv =
                        (g.b.offset(j as isize * ldb).add(p) as *const [f32; 16]).read_unaligned();
                    for l in 0..16 {
                        accj[l] += av[l] * bv[l];
                    }
                }
                p += 16;
            }
            for (j, accj) in acc.iter().enumerate() {
                let bj = g.b.offset(j as isize * ldb);
                let mut s: f32 = accj.iter().sum();
                for q in kc..k {
                    s += *ar.add(q) * *bj.add(q);
                }
                store(g.c.offset(j as isize * g.ldc).add(i), s, g.alpha, g.beta);
            }
        }
    }

    /// C (m x n) = alpha A B + beta C for a small inner dimension k <= 16, A's columns
    /// contiguous (`rsa` = 1): each column of C is read and written once.
    #[inline(always)]
    unsafe fn rank(g: &Gemm) {
        let (m, k) = (g.m, g.k);
        let (alpha, beta) = (g.alpha, g.beta);
        let mc = m / 16 * 16;
        let mut bcol = [0f32; 16];
        for i in 0..g.n {
            for (p, bv) in bcol.iter_mut().enumerate().take(k) {
                *bv = alpha * *g.b.offset(p as isize * g.rsb + i as isize * g.csb);
            }
            let ci = g.c.offset(i as isize * g.ldc);
            let mut r = 0;
            while r < mc {
                let cptr = ci.add(r) as *mut [f32; 16];
                let mut acc = if beta == 0.0 {
                    [0f32; 16]
                } else {
                    cptr.read_unaligned()
                };
                if beta != 0.0 && beta != 1.0 {
                    for x in acc.iter_mut() {
                        *x *= beta;
                    }
                }
                for (p, &bv) in bcol.iter().enumerate().take(k) {
                    let av = (g.a.offset(p as isize * g.csa).add(r) as *const [f32; 16])
                        .read_unaligned();
                    for l in 0..16 {
                        acc[l] += av[l] * bv;
                    }
                }
                cptr.write_unaligned(acc);
                r += 16;
            }
            for r in mc..m {
                let mut s = if beta == 0.0 { 0.0 } else { beta * *ci.add(r) };
                for (p, &bv) in bcol.iter().enumerate().take(k) {
                    s += *g.a.offset(p as isize * g.csa).add(r) * bv;
                }
                *ci.add(r) = s;
            }
        }
    }

    /// The same three kernels with explicit AVX2 + FMA intrinsics (8 lanes, fused
    /// multiply-add; LLVM does not vectorise the generic ones reliably). AVX2 rather than
    /// AVX-512: it is what the paper's robot CPU (i7-4500U, Haswell) has, and its
    /// intrinsics are stable on the crate's MSRV.
    ///
    /// Register tiles (16 ymm registers): the column kernel holds 16 rows x N <= 5
    /// columns of C, the rank update 16 rows x 4 columns, the dot kernel 2 rows of A
    /// against N <= 5 columns of B. Each element of C is one chain of FMAs in the order
    /// of the inner index, and the dot kernel's horizontal sums add the lanes in one fixed
    /// tree, so the tiling does not change any result.
    #[cfg(target_arch = "x86_64")]
    mod simd {
        use super::Gemm;
        use std::arch::x86_64::*;

        /// Rows of C one pass of the column kernel keeps (in a stack buffer) while it
        /// sweeps blocks of columns of A: each block (about `BLOCK_BYTES`) is read from
        /// memory once and then from L1 by the other row tiles. 128 rows, so the layer
        /// sizes the controller reaches (64 to about 100 neurons) are one panel: a second
        /// panel would sweep the whole of A again for its few rows.
        const PANEL: usize = 128;
        const BLOCK_BYTES: usize = 16 * 1024;

        /// Columns of A per block for a panel of `rows` rows: a multiple of 8, 16 to 64.
        #[inline]
        fn block_cols(rows: usize) -> usize {
            (BLOCK_BYTES / (4 * rows.max(1)) / 8 * 8).clamp(16, 64)
        }

        /// Lane mask selecting the first `n < 8` lanes, for maskload / maskstore.
        #[inline]
        #[target_feature(enable = "avx2")]
        pub(super) unsafe fn lane_mask(n: usize) -> __m256i {
            let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
            _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), idx)
        }

        /// Loads 8 floats, or the first `rows < 8` of them when `masked`.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn load(p: *const f32, masked: bool, mask: __m256i) -> __m256 {
            if masked {
                _mm256_maskload_ps(p, mask)
            } else {
                _mm256_loadu_ps(p)
            }
        }

        /// `c <- alpha x + beta c` on 8 lanes (the first few when `masked`), as one
        /// multiply and one FMA; for beta = 1 the FMA is an addition (the same rounding,
        /// and it runs beside the FMAs instead of on their pipes). Returns the value
        /// written (in the masked lanes; the others are unspecified).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn store(
            c: *mut f32,
            x: __m256,
            alpha: f32,
            beta: f32,
            masked: bool,
            mask: __m256i,
        ) -> __m256 {
            let ax = _mm256_mul_ps(x, _mm256_set1_ps(alpha));
            let out = if beta == 0.0 {
                ax
            } else if beta == 1.0 {
                _mm256_add_ps(load(c, masked, mask), ax)
            } else {
                _mm256_fmadd_ps(load(c, masked, mask), _mm256_set1_ps(beta), ax)
            };
            if masked {
                _mm256_maskstore_ps(c, mask, out);
            } else {
                _mm256_storeu_ps(c, out);
            }
            out
        }

        /// [`store`] of the lanes in `mask` by a full 8-lane load and store: the other
        /// lanes are written back as they were. All 8 floats at `c` must be valid to
        /// read and write. Returns the value written in the lanes of `mask`.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn store_blend(
            c: *mut f32,
            x: __m256,
            alpha: f32,
            beta: f32,
            mask: __m256i,
        ) -> __m256 {
            let old = _mm256_loadu_ps(c);
            let ax = _mm256_mul_ps(x, _mm256_set1_ps(alpha));
            let out = if beta == 0.0 {
                ax
            } else if beta == 1.0 {
                _mm256_add_ps(old, ax)
            } else {
                _mm256_fmadd_ps(old, _mm256_set1_ps(beta), ax)
            };
            _mm256_storeu_ps(c, _mm256_blendv_ps(old, out, _mm256_castsi256_ps(mask)));
            out
        }

        /// The sum of the 8 lanes: `((v0 + v4) + (v2 + v6)) + ((v1 + v5) + (v3 + v7))`.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn hsum(v: __m256) -> f32 {
            let s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
            let s = _mm_add_ps(s, _mm_movehl_ps(s, s));
            let s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
            _mm_cvtss_f32(s)
        }

        /// [`hsum`] of 8 vectors at once (the same additions, so the same sums), in the
        /// lane order `[0, 2, 4, 6, 1, 3, 5, 7]`.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn hsum8(a: &[__m256; 8]) -> __m256 {
            // Per vector, lanes i + (i + 4): two vectors' halves per register.
            // ([x.hi | y.lo] + [x.lo | y.hi]: one lane-crossing shuffle, one blend.)
            let half = |x: __m256, y: __m256| {
                _mm256_add_ps(
                    _mm256_permute2f128_ps(x, y, 0x21),
                    _mm256_blend_ps(x, y, 0xf0),
                )
            };
            let (p01, p23) = (half(a[0], a[1]), half(a[2], a[3]));
            let (p45, p67) = (half(a[4], a[5]), half(a[6], a[7]));
            // Then lanes (0 + 2) and (1 + 3) of each.
            let pair = |x: __m256, y: __m256| {
                _mm256_add_ps(
                    _mm256_shuffle_ps(x, y, 0b01_00_01_00),
                    _mm256_shuffle_ps(x, y, 0b11_10_11_10),
                )
            };
            let (q0, q1) = (pair(p01, p23), pair(p45, p67));
            _mm256_add_ps(
                _mm256_shuffle_ps(q0, q1, 0b10_00_10_00),
                _mm256_shuffle_ps(q0, q1, 0b11_01_11_01),
            )
        }

        /// Rows `r0 .. r0 + min(rows, 8 V)` of C (its vectors `v0..v0 + V` of `acc`), all N
        /// columns, accumulated over columns `p0..p1` of A onto the sums in `acc`. Only the
        /// last vector may be partial (`rows > 8 (V - 1)`). It is then loaded in full
        /// where that stays inside A (every column but A's last, `csa` >= 8: the extra
        /// lanes are the next column's first rows or padding, and their sums are never
        /// stored), masked otherwise (a masked load costs more than a plain one).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn cols_tile<const N: usize, const V: usize>(
            g: &Gemm,
            r0: usize,
            rows: usize,
            (p0, p1): (usize, usize),
            acc: &mut [[__m256; PANEL / 8]; N],
            v0: usize,
        ) {
            let last = rows - 8 * (V - 1);
            let masked = last < 8;
            let mask = lane_mask(last.min(7));
            let mut t = [[_mm256_setzero_ps(); V]; N];
            for (tj, accj) in t.iter_mut().zip(acc.iter()) {
                tj.copy_from_slice(&accj[v0..v0 + V]);
            }
            // Columns p0..pm with plain loads, pm..p1 with the last vector masked.
            let pm = if !masked {
                p1
            } else if g.csa >= 8 {
                p1.min(g.k - 1).max(p0)
            } else {
                p0
            };
            cols_steps::<N, V, false>(g, r0, (p0, pm), mask, &mut t);
            cols_steps::<N, V, true>(g, r0, (pm, p1), mask, &mut t);
            for (tj, accj) in t.iter().zip(acc.iter_mut()) {
                accj[v0..v0 + V].copy_from_slice(tj);
            }
        }

        /// The FMAs of [`cols_tile`] over columns `p0..p1` of A, the last vector loaded
        /// with `mask` when `MASKED`.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn cols_steps<const N: usize, const V: usize, const MASKED: bool>(
            g: &Gemm,
            r0: usize,
            (p0, p1): (usize, usize),
            mask: __m256i,
            t: &mut [[__m256; V]; N],
        ) {
            for p in p0..p1 {
                let ap = g.a.wrapping_offset(p as isize * g.csa).wrapping_add(r0);
                let mut col = [_mm256_setzero_ps(); V];
                for (v, cv) in col.iter_mut().enumerate() {
                    *cv = load(ap.wrapping_add(8 * v), MASKED && v + 1 == V, mask);
                }
                let bp = g.b.wrapping_offset(p as isize * g.rsb);
                for (j, tj) in t.iter_mut().enumerate() {
                    let bv = _mm256_set1_ps(*bp.wrapping_offset(j as isize * g.csb));
                    for v in 0..V {
                        tj[v] = _mm256_fmadd_ps(col[v], bv, tj[v]);
                    }
                }
            }
        }

        /// The column kernel: C (m x N) = alpha A B + beta C, `rsa` = 1. Panels of up to
        /// 128 rows; in each, blocks of [`block_cols`] columns of A swept by tiles of 16
        /// rows (8 when N > 5, so the tile stays in registers; the last tile may be
        /// partial), the sums kept in a stack buffer between blocks.
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn cols<const N: usize>(g: &Gemm) {
            const { assert!(N >= 1 && N <= 8) };
            let wide = N <= 5;
            let mut r0 = 0usize;
            while r0 < g.m {
                let rows = PANEL.min(g.m - r0);
                let kb = block_cols(rows);
                let mut acc = [[_mm256_setzero_ps(); PANEL / 8]; N];
                let mut p0 = 0;
                while p0 < g.k {
                    let p1 = (p0 + kb).min(g.k);
                    let mut v = 0;
                    if wide {
                        // (Full tiles with a constant row count: the masks fold away.)
                        while 8 * (v + 2) <= rows {
                            cols_tile::<N, 2>(g, r0 + 8 * v, 16, (p0, p1), &mut acc, v);
                            v += 2;
                        }
                        if 8 * (v + 1) < rows {
                            let n = rows - 8 * v;
                            cols_tile::<N, 2>(g, r0 + 8 * v, n, (p0, p1), &mut acc, v);
                            v += 2;
                        }
                    }
                    while 8 * v < rows {
                        let n = (rows - 8 * v).min(8);
                        cols_tile::<N, 1>(g, r0 + 8 * v, n, (p0, p1), &mut acc, v);
                        v += 1;
                    }
                    p0 = p1;
                }
                for (j, accj) in acc.iter().enumerate() {
                    let cj = g.c.wrapping_offset(j as isize * g.ldc).wrapping_add(r0);
                    for (v, &x) in accj.iter().enumerate().take(rows.div_ceil(8)) {
                        let n = (rows - 8 * v).min(8);
                        let masked = n < 8;
                        let mask = lane_mask(n.min(7));
                        store(cj.wrapping_add(8 * v), x, g.alpha, g.beta, masked, mask);
                    }
                }
                r0 += rows;
            }
        }

        /// Row `i` of C, N columns: N dot products of length k sharing the loads of A's
        /// row (the rows after the last block of 8).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn dots_row<const N: usize>(g: &Gemm, i: usize) {
            let (k, ldb) = (g.k, g.csb);
            let kc = k / 8 * 8;
            let mask = lane_mask(k - kc);
            let ar = g.a.wrapping_offset(i as isize * g.rsa);
            let bc = |j: usize| g.b.wrapping_offset(j as isize * ldb);
            let mut acc = [_mm256_setzero_ps(); N];
            let mut p = 0;
            while p < kc {
                let av = _mm256_loadu_ps(ar.wrapping_add(p));
                for (j, x) in acc.iter_mut().enumerate() {
                    *x = _mm256_fmadd_ps(av, _mm256_loadu_ps(bc(j).wrapping_add(p)), *x);
                }
                p += 8;
            }
            if kc < k {
                let av = _mm256_maskload_ps(ar.wrapping_add(kc), mask);
                for (j, x) in acc.iter_mut().enumerate() {
                    let bv = _mm256_maskload_ps(bc(j).wrapping_add(kc), mask);
                    *x = _mm256_fmadd_ps(av, bv, *x);
                }
            }
            for (j, &x) in acc.iter().enumerate() {
                let cp = g.c.wrapping_offset(j as isize * g.ldc).wrapping_add(i);
                super::store(cp, hsum(x), g.alpha, g.beta);
            }
        }

        /// Rows `i .. i + R`, columns `j .. j + NC` of C with R NC = 8: the 8 dot products
        /// of length k, then one [`hsum8`] whose lanes are, in order, column `j`'s R rows,
        /// then column `j + 1`'s (when NC = 2), written with `alpha`, `beta` as
        /// [`super::store`] does (no fused multiply-add, so the same roundings).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn dots_block<const R: usize, const NC: usize>(g: &Gemm, i: usize, j: usize) {
            const { assert!(R * NC == 8) };
            let (k, lda, ldb) = (g.k, g.rsa, g.csb);
            let kc = k / 8 * 8;
            let mask = lane_mask(k - kc);
            let mut acc = [[_mm256_setzero_ps(); NC]; R];
            let ar = |r: usize| g.a.wrapping_offset((i + r) as isize * lda);
            let bc = |c: usize| g.b.wrapping_offset((j + c) as isize * ldb);
            let mut p = 0;
            while p < kc {
                let mut bv = [_mm256_setzero_ps(); NC];
                for (c, x) in bv.iter_mut().enumerate() {
                    *x = _mm256_loadu_ps(bc(c).wrapping_add(p));
                }
                for (r, accr) in acc.iter_mut().enumerate() {
                    let av = _mm256_loadu_ps(ar(r).wrapping_add(p));
                    for c in 0..NC {
                        accr[c] = _mm256_fmadd_ps(av, bv[c], accr[c]);
                    }
                }
                p += 8;
            }
            if kc < k {
                let mut bv = [_mm256_setzero_ps(); NC];
                for (c, x) in bv.iter_mut().enumerate() {
                    *x = _mm256_maskload_ps(bc(c).wrapping_add(kc), mask);
                }
                for (r, accr) in acc.iter_mut().enumerate() {
                    let av = _mm256_maskload_ps(ar(r).wrapping_add(kc), mask);
                    for c in 0..NC {
                        accr[c] = _mm256_fmadd_ps(av, bv[c], accr[c]);
                    }
                }
            }
            // Lane l of hsum8's result is flat[[0, 2, 4, 6, 1, 3, 5, 7][l]]; lane l should
            // be row l % R of column l / R.
            const ORDER: [usize; 8] = [0, 2, 4, 6, 1, 3, 5, 7];
            let mut flat = [_mm256_setzero_ps(); 8];
            for (l, &q) in ORDER.iter().enumerate() {
                flat[q] = acc[l % R][l / R];
            }
            let s = _mm256_mul_ps(hsum8(&flat), _mm256_set1_ps(g.alpha));
            let cp = |c: usize| {
                g.c.wrapping_offset((j + c) as isize * g.ldc)
                    .wrapping_add(i)
            };
            if R == 8 {
                let out = if g.beta == 0.0 {
                    s
                } else {
                    _mm256_add_ps(
                        s,
                        _mm256_mul_ps(_mm256_loadu_ps(cp(0)), _mm256_set1_ps(g.beta)),
                    )
                };
                _mm256_storeu_ps(cp(0), out);
            } else {
                for (c, x) in [_mm256_castps256_ps128(s), _mm256_extractf128_ps(s, 1)]
                    .into_iter()
                    .enumerate()
                {
                    let out = if g.beta == 0.0 {
                        x
                    } else {
                        _mm_add_ps(x, _mm_mul_ps(_mm_loadu_ps(cp(c)), _mm_set1_ps(g.beta)))
                    };
                    _mm_storeu_ps(cp(c), out);
                }
            }
        }

        /// Rows `i .. i + 8`, all N columns of C: blocks of 2 rows x N columns (2 N FMA
        /// chains: 10 for the batch of 5, what Zen 2's FMA latency needs), the sums kept
        /// in a stack buffer, then one [`hsum8`] per column, whose lanes are its 8 rows:
        /// the same sums and roundings as [`dots_block`]`::<8, 1>` column by column.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        #[allow(clippy::needless_range_loop)]
        unsafe fn dots_rows8<const N: usize>(g: &Gemm, i: usize) {
            let (k, lda, ldb) = (g.k, g.rsa, g.csb);
            let kc = k / 8 * 8;
            let mask = lane_mask(k - kc);
            let bc = |c: usize| g.b.wrapping_offset(c as isize * ldb);
            let mut sums = [[_mm256_setzero_ps(); 8]; N];
            for r0 in (0..8).step_by(2) {
                let ar = |r: usize| g.a.wrapping_offset((i + r0 + r) as isize * lda);
                let mut acc = [[_mm256_setzero_ps(); N]; 2];
                let mut p = 0;
                while p < kc {
                    let av = [
                        _mm256_loadu_ps(ar(0).wrapping_add(p)),
                        _mm256_loadu_ps(ar(1).wrapping_add(p)),
                    ];
                    for c in 0..N {
                        let bv = _mm256_loadu_ps(bc(c).wrapping_add(p));
                        for r in 0..2 {
                            acc[r][c] = _mm256_fmadd_ps(av[r], bv, acc[r][c]);
                        }
                    }
                    p += 8;
                }
                if kc < k {
                    let av = [
                        _mm256_maskload_ps(ar(0).wrapping_add(kc), mask),
                        _mm256_maskload_ps(ar(1).wrapping_add(kc), mask),
                    ];
                    for c in 0..N {
                        let bv = _mm256_maskload_ps(bc(c).wrapping_add(kc), mask);
                        for r in 0..2 {
                            acc[r][c] = _mm256_fmadd_ps(av[r], bv, acc[r][c]);
                        }
                    }
                }
                for (r, accr) in acc.iter().enumerate() {
                    for c in 0..N {
                        sums[c][r0 + r] = accr[c];
                    }
                }
            }
            // Lane l of hsum8's result is flat[[0, 2, 4, 6, 1, 3, 5, 7][l]]: row l.
            const ORDER: [usize; 8] = [0, 2, 4, 6, 1, 3, 5, 7];
            for (c, sc) in sums.iter().enumerate() {
                let mut flat = [_mm256_setzero_ps(); 8];
                for (l, &q) in ORDER.iter().enumerate() {
                    flat[q] = sc[l];
                }
                let s = _mm256_mul_ps(hsum8(&flat), _mm256_set1_ps(g.alpha));
                let cp = g.c.wrapping_offset(c as isize * g.ldc).wrapping_add(i);
                let out = if g.beta == 0.0 {
                    s
                } else {
                    _mm256_add_ps(
                        s,
                        _mm256_mul_ps(_mm256_loadu_ps(cp), _mm256_set1_ps(g.beta)),
                    )
                };
                _mm256_storeu_ps(cp, out);
            }
        }

        /// The dot kernel: C (m x N) = alpha A B + beta C, `csa` = 1, `rsb` = 1. Blocks of
        /// 8 rows: 4 rows x 2 columns per pair of columns, 8 rows x 1 for an odd last one;
        /// the last `m % 8` rows one at a time.
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn dots<const N: usize>(g: &Gemm) {
            let mut i = 0;
            if N == 5 {
                while i + 8 <= g.m {
                    dots_rows8::<N>(g, i);
                    i += 8;
                }
            }
            while i + 8 <= g.m {
                let mut j = 0;
                while j + 2 <= N {
                    dots_block::<4, 2>(g, i, j);
                    dots_block::<4, 2>(g, i + 4, j);
                    j += 2;
                }
                if j < N {
                    dots_block::<8, 1>(g, i, j);
                }
                i += 8;
            }
            while i < g.m {
                dots_row::<N>(g, i);
                i += 1;
            }
        }

        /// Rows `r0 .. r0 + min(rows, 8 V)`, columns `j0 .. j0 + NC` of the rank update.
        /// Only the last vector may be partial (`rows > 8 (V - 1)`). Its store is a full
        /// 8-lane store of C's old values blended with the new ones where that stays
        /// inside C (not C's last column, `ldc` >= 8: the extra lanes are the next
        /// column's first rows or padding, written back unchanged), a masked store
        /// otherwise (`vmaskmovps` stores are slow on AMD cores). Returns the new values
        /// of C (unspecified in the lanes past `rows`).
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn rank_tile<const NC: usize, const V: usize>(
            g: &Gemm,
            r0: usize,
            rows: usize,
            j0: usize,
        ) -> [[__m256; V]; NC] {
            let last = rows - 8 * (V - 1);
            let masked = last < 8;
            let mask = lane_mask(last.min(7));
            let mut acc = [[_mm256_setzero_ps(); V]; NC];
            for p in 0..g.k {
                let ap = g.a.wrapping_offset(p as isize * g.csa).wrapping_add(r0);
                let mut col = [_mm256_setzero_ps(); V];
                for (v, cv) in col.iter_mut().enumerate() {
                    *cv = load(ap.wrapping_add(8 * v), masked && v + 1 == V, mask);
                }
                let bp =
                    g.b.wrapping_offset(p as isize * g.rsb + j0 as isize * g.csb);
                for (j, accj) in acc.iter_mut().enumerate() {
                    let bv = _mm256_set1_ps(*bp.wrapping_offset(j as isize * g.csb));
                    for v in 0..V {
                        accj[v] = _mm256_fmadd_ps(col[v], bv, accj[v]);
                    }
                }
            }
            for (j, accj) in acc.iter_mut().enumerate() {
                let cj =
                    g.c.wrapping_offset((j0 + j) as isize * g.ldc)
                        .wrapping_add(r0);
                let blend_ok = g.ldc >= 8 && j0 + j + 1 < g.n;
                for (v, x) in accj.iter_mut().enumerate() {
                    let cv = cj.wrapping_add(8 * v);
                    *x = if masked && v + 1 == V && blend_ok {
                        store_blend(cv, *x, g.alpha, g.beta, mask)
                    } else {
                        store(cv, *x, g.alpha, g.beta, masked && v + 1 == V, mask)
                    };
                }
            }
            acc
        }

        /// Columns `j0 .. j0 + NC` of the rank update, every row: tiles of 16 rows, the
        /// last one partial.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn rank_cols<const NC: usize>(g: &Gemm, j0: usize) {
            // (The full tiles with a constant row count: the masks fold away.)
            let mut r0 = 0;
            while r0 + 16 <= g.m {
                rank_tile::<NC, 2>(g, r0, 16, j0);
                r0 += 16;
            }
            let rest = g.m - r0;
            if rest > 8 {
                rank_tile::<NC, 2>(g, r0, rest, j0);
            } else if rest > 0 {
                rank_tile::<NC, 1>(g, r0, rest, j0);
            }
        }

        /// The rank update: C (m x n) = alpha A B + beta C for k <= 16, `rsa` = 1. C is
        /// swept once, 4 columns at a time (C is the large operand; A stays in L1).
        #[target_feature(enable = "avx2,fma")]
        pub(super) unsafe fn rank(g: &Gemm) {
            let mut j = 0;
            while j + 5 <= g.n {
                rank_cols::<5>(g, j);
                j += 5;
            }
            match g.n - j {
                4 => rank_cols::<4>(g, j),
                3 => rank_cols::<3>(g, j),
                2 => rank_cols::<2>(g, j),
                1 => rank_cols::<1>(g, j),
                _ => {}
            }
        }
    }

    /// The rank update of [`simd::rank`] (C m x n, m <= 128) followed by the column
    /// kernel's product `Z = C X` with the updated C (X: n x NB, element (p, j) at
    /// `x + p rsx + j csx`; Z column-major, column stride `ldz`), in one sweep over C.
    #[derive(Clone, Copy)]
    pub(super) struct Then {
        pub x: *const f32,
        pub rsx: isize,
        pub csx: isize,
        pub z: *mut f32,
        pub ldz: isize,
    }

    #[cfg(target_arch = "x86_64")]
    mod fused {
        use super::{Gemm, Then};
        use std::arch::x86_64::*;

        /// Z's sums: 16 vectors (128 rows) per column.
        type Sums<const NB: usize> = [[__m256; 16]; NB];

        /// Columns `j0 .. j0 + NC` of the rank update, every row, each tile's new values
        /// then added into Z's sums (`e`): per sum, one FMA per column of C, in column
        /// order, as the column kernel's chain over A's columns.
        #[inline]
        #[target_feature(enable = "avx2,fma")]
        unsafe fn cols<const NC: usize, const NB: usize>(
            g: &Gemm,
            t: &Then,
            j0: usize,
            e: &mut Sums<NB>,
        ) {
            #[inline(always)]
            unsafe fn add<const NC: usize, const V: usize, const NB: usize>(
                new: &[[__m256; V]; NC],
                t: &Then,
                j0: usize,
                e: &mut Sums<NB>,
                v0: usize,
            ) {
                let mut s = [[_mm256_setzero_ps(); V]; NB];
                for (b, sb) in s.iter_mut().enumerate() {
                    sb.copy_from_slice(&e[b][v0..v0 + V]);
                }
                for (j, nj) in new.iter().enumerate() {
                    let xp = t.x.wrapping_offset((j0 + j) as isize * t.rsx);
                    for (b, sb) in s.iter_mut().enumerate() {
                        let xv = _mm256_set1_ps(*xp.wrapping_offset(b as isize * t.csx));
                        for v in 0..V {
                            sb[v] = _mm256_fmadd_ps(nj[v], xv, sb[v]);
                        }
                    }
                }
                for (b, sb) in s.iter().enumerate() {
                    e[b][v0..v0 + V].copy_from_slice(sb);
                }
            }
            let mut r0 = 0;
            while r0 + 16 <= g.m {
                let new = super::simd::rank_tile::<NC, 2>(g, r0, 16, j0);
                add::<NC, 2, NB>(&new, t, j0, e, r0 / 8);
                r0 += 16;
            }
            let rest = g.m - r0;
            if rest > 8 {
                let new = super::simd::rank_tile::<NC, 2>(g, r0, rest, j0);
                add::<NC, 2, NB>(&new, t, j0, e, r0 / 8);
            } else if rest > 0 {
                let new = super::simd::rank_tile::<NC, 1>(g, r0, rest, j0);
                add::<NC, 1, NB>(&new, t, j0, e, r0 / 8);
            }
        }

        /// See [`Then`]; `g.m <= 128`. Z is written as the column kernel writes it
        /// (alpha 1, beta 0).
        #[target_feature(enable = "avx2,fma")]
        pub(in super::super) unsafe fn rank_then_cols<const NB: usize>(g: &Gemm, t: &Then) {
            debug_assert!(g.m <= 128);
            let mut e = [[_mm256_setzero_ps(); 16]; NB];
            let mut j = 0;
            while j + 5 <= g.n {
                cols::<5, NB>(g, t, j, &mut e);
                j += 5;
            }
            match g.n - j {
                4 => cols::<4, NB>(g, t, j, &mut e),
                3 => cols::<3, NB>(g, t, j, &mut e),
                2 => cols::<2, NB>(g, t, j, &mut e),
                1 => cols::<1, NB>(g, t, j, &mut e),
                _ => {}
            }
            for (b, eb) in e.iter().enumerate() {
                let zb = t.z.wrapping_offset(b as isize * t.ldz);
                for (v, &x) in eb.iter().enumerate().take(g.m.div_ceil(8)) {
                    let n = (g.m - 8 * v).min(8);
                    let mask = super::simd::lane_mask(n.min(7));
                    super::simd::store(zb.wrapping_add(8 * v), x, 1.0, 0.0, n < 8, mask);
                }
            }
        }
    }

    /// [`fused::rank_then_cols`] when the CPU has AVX2 + FMA and `NB = n_x <= 8`, `g.m
    /// <= 128`; returns false (nothing done) otherwise.
    pub(super) unsafe fn rank_then_cols(g: &Gemm, t: &Then, n_x: usize) -> bool {
        #[cfg(target_arch = "x86_64")]
        if has_simd() && g.m <= 128 && (1..=8).contains(&n_x) {
            by_n!(n_x, fused::rank_then_cols, g, t);
            return true;
        }
        let _ = (g, t, n_x);
        false
    }

    /// The three kernels, for the tests.
    #[cfg(test)]
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub(super) enum Kernel {
        Cols,
        Dots,
        Rank,
    }

    /// Runs one kernel on its AVX2 path (`simd`, where the CPU has it; false when it does
    /// not) or its portable one, whatever the sizes (the dispatch thresholds of
    /// [`super::gemm_block`] do not apply). The strides must be those the kernel needs.
    #[cfg(test)]
    pub(super) unsafe fn run(kernel: Kernel, simd: bool, g: &Gemm) -> bool {
        #[cfg(target_arch = "x86_64")]
        if simd {
            if !has_simd() {
                return false;
            }
            match kernel {
                Kernel::Cols => by_n!(g.n, simd::cols, g),
                Kernel::Dots => by_n!(g.n, simd::dots, g),
                Kernel::Rank => simd::rank(g),
            }
            return true;
        }
        if simd {
            return false;
        }
        match kernel {
            Kernel::Cols => by_n!(g.n, cols_base, g),
            Kernel::Dots => by_n!(g.n, dots_base, g),
            Kernel::Rank => rank(g),
        }
        true
    }

    unsafe fn cols_base<const N: usize>(g: &Gemm) {
        cols::<N>(g)
    }

    unsafe fn dots_base<const N: usize>(g: &Gemm) {
        dots::<N>(g)
    }

    /// See [`cols`]; `n <= 8`.
    pub(super) unsafe fn dispatch_cols(g: &Gemm) {
        #[cfg(target_arch = "x86_64")]
        if has_simd() {
            return by_n!(g.n, simd::cols, g);
        }
        by_n!(g.n, cols_base, g)
    }

    /// See [`dots`]; `n <= 8`.
    pub(super) unsafe fn dispatch_dots(g: &Gemm) {
        #[cfg(target_arch = "x86_64")]
        if has_simd() {
            return by_n!(g.n, simd::dots, g);
        }
        by_n!(g.n, dots_base, g)
    }

    /// See [`rank`]; `k <= 16`.
    pub(super) unsafe fn rank_update(g: &Gemm) {
        #[cfg(target_arch = "x86_64")]
        if has_simd() {
            return simd::rank(g);
        }
        rank(g)
    }
}

/// The weight update `C = alpha A B + beta C` (inner dimension <= 16) followed by the
/// next step's encoder product with the updated C, `Z[.., z0..z0 + X.cols] = C X`: the
/// same results, bit for bit, as `gemm(alpha, a, b, beta, c)` then `gemm_block(1.0,
/// View::of(c), x, 0.0, z, 0, z0)`, but in one sweep over C when those two calls would
/// take the AVX2 rank and column kernels (C of 16..=128 rows, X of at most 8 columns):
/// each tile of C, once updated, is multiplied into Z's sums while still in registers,
/// every sum keeping the column kernel's chain of FMAs in the order of C's columns.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm_then(
    alpha: f32,
    a: View<'_>,
    b: View<'_>,
    beta: f32,
    c: &mut DMatrix<f32>,
    x: View<'_>,
    z: &mut DMatrix<f32>,
    z0: usize,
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
            z.nrows() == m && z0 + nb <= z.ncols(),
            "gemm_then: Z of the wrong size"
        );
        a.check();
        b.check();
        x.check();
        let ldz = z.nrows() as isize;
        // SAFETY: the views were bounds-checked above; `c` and `z` are exclusively
        // borrowed (so alias no view) and the written blocks lie inside them.
        let done = unsafe {
            let g = skinny::Gemm::of_views(
                alpha,
                a,
                b,
                beta,
                c.as_mut_slice().as_mut_ptr(),
                m as isize,
            );
            let t = skinny::Then {
                x: x.ptr(),
                rsx: x.rs,
                csx: x.cs,
                z: z.as_mut_slice()[z0 * m..].as_mut_ptr(),
                ldz,
            };
            skinny::rank_then_cols(&g, &t, nb)
        };
        if done {
            return;
        }
    }
    gemm(alpha, a, b, beta, c);
    gemm_block(1.0, View::of(c), x, 0.0, z, 0, z0);
}

/// `C = alpha * A * B + beta * C`.
pub(crate) fn gemm(alpha: f32, a: View<'_>, b: View<'_>, beta: f32, c: &mut DMatrix<f32>) {
    assert_eq!(a.rows, c.nrows(), "gemm: row counts differ");
    assert_eq!(b.cols, c.ncols(), "gemm: column counts differ");
    gemm_block(alpha, a, b, beta, c, 0, 0);
}

const LOG2E: f32 = std::f32::consts::LOG2_E;
const LN2_HI: f32 = 0.693_359_4;
const LN2_LO: f32 = -2.121_944_4e-4;

/// `exp(x)` for `x <= 0` (inputs below -87 give about 1e-38), branch-free. Cephes `expf`
/// (its coefficients as published, hence the precision allowance).
#[inline(always)]
#[allow(clippy::excessive_precision)]
pub(crate) fn exp_neg(x: f32) -> f32 {
    let x = x.clamp(-87.0, 0.0);
    // Round x / ln 2 to nearest with the 1.5 * 2^23 trick (vectorises, unlike round()):
    // `t`'s low mantissa bits then hold n as an integer, which gives 2^n without a
    // float-to-int conversion (`as i32` saturates, and LLVM scalarises that).
    let t = x * LOG2E + 12_582_912.0;
    let n = t - 12_582_912.0;
    let r = x - n * LN2_HI - n * LN2_LO;
    let mut p = 1.987_569_1e-4_f32;
    p = p * r + 1.398_199_9e-3;
    p = p * r + 8.333_452e-3;
    p = p * r + 4.166_579_6e-2;
    p = p * r + 1.666_666_5e-1;
    p = p * r + 5.000_000_1e-1;
    let y = p * r * r + r + 1.0;
    let ni = (t.to_bits() as i32).wrapping_sub(0x4b40_0000);
    let scale = f32::from_bits(((ni + 127) as u32) << 23);
    y * scale
}

/// `ln(1 + e)` for `e` in [0, 1], by `2 atanh(e / (2 + e))` (series to s^13, error < 2e-8).
#[inline(always)]
fn ln1p_unit(e: f32) -> f32 {
    let s = e / (2.0 + e);
    let s2 = s * s;
    let mut p = 1.0 / 13.0_f32;
    p = p * s2 + 1.0 / 11.0;
    p = p * s2 + 1.0 / 9.0;
    p = p * s2 + 1.0 / 7.0;
    p = p * s2 + 1.0 / 5.0;
    p = p * s2 + 1.0 / 3.0;
    p = p * s2 + 1.0;
    2.0 * s * p
}

/// The logistic sigmoid, branch-free and overflow-free.
#[inline(always)]
pub(crate) fn sigmoid(z: f32) -> f32 {
    let e = exp_neg(-z.abs());
    let inv = 1.0 / (1.0 + e);
    if z >= 0.0 {
        inv
    } else {
        e * inv
    }
}

/// Cross-entropy of target `t` against `sig(z)`, from the logit: softplus(z) - t z.
/// Stable for any z; also returns `sig(z)`.
#[inline(always)]
pub(crate) fn ce_logit(z: f32, t: f32) -> (f32, f32) {
    let e = exp_neg(-z.abs());
    let inv = 1.0 / (1.0 + e);
    let s = if z >= 0.0 { inv } else { e * inv };
    let loss = z.max(0.0) - t * z + ln1p_unit(e);
    (loss, s)
}

/// Reconstruction pass over one column: with `p = sig(z + bias)`, `z <- scale (p - t)`
/// in place (the decoder's delta), returning the summed cross-entropy against `t`.
/// Sixteen partial sums, so the loop vectorises.
#[inline(always)]
fn ce_column_generic(z: &mut [f32], t: &[f32], bias: &[f32], scale: f32) -> f32 {
    let mut acc = [0f32; 16];
    let n = z.len() / 16 * 16;
    for ((zc, tc), bc) in z[..n]
        .chunks_exact_mut(16)
        .zip(t[..n].chunks_exact(16))
        .zip(bias[..n].chunks_exact(16))
    {
        for l in 0..16 {
            let (loss, p) = ce_logit(zc[l] + bc[l], tc[l]);
            acc[l] += loss;
            zc[l] = scale * (p - tc[l]);
        }
    }
    let mut s: f32 = acc.iter().sum();
    for ((zv, &tv), &bv) in z[n..].iter_mut().zip(&t[n..]).zip(&bias[n..]) {
        let (loss, p) = ce_logit(*zv + bv, tv);
        s += loss;
        *zv = scale * (p - tv);
    }
    s
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn ce_column_avx2(z: &mut [f32], t: &[f32], bias: &[f32], scale: f32) -> f32 {
    ce_column_generic(z, t, bias, scale)
}

/// See [`ce_column_generic`]; AVX2 code when the CPU has it. The three slices have the
/// same length.
pub(crate) fn ce_column(z: &mut [f32], t: &[f32], bias: &[f32], scale: f32) -> f32 {
    assert!(z.len() == t.len() && z.len() == bias.len());
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports the enabled features (checked just above).
        return unsafe { ce_column_avx2(z, t, bias, scale) };
    }
    ce_column_generic(z, t, bias, scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_and_ln_match_std() {
        for i in 0..=2000 {
            let x = -(i as f32) * 0.04;
            let (a, b) = (exp_neg(x), x.exp());
            assert!((a - b).abs() <= 4e-7 * b + 1e-37, "exp({x}) = {a} vs {b}");
        }
        for i in 0..=1000 {
            let e = i as f32 / 1000.0;
            assert!((ln1p_unit(e) - e.ln_1p()).abs() < 2e-7, "ln1p({e})");
        }
        for z in [-30.0f32, -3.0, -0.1, 0.0, 0.2, 4.0, 50.0] {
            let (l, s) = ce_logit(z, 0.3);
            let s_ref = 1.0 / (1.0 + (-z as f64).exp());
            let zf = z as f64;
            let l_ref = zf.max(0.0) + (-zf.abs()).exp().ln_1p() - 0.3 * zf;
            assert!((s as f64 - s_ref).abs() < 1e-6);
            assert!(
                (l as f64 - l_ref).abs() < 1e-5 * l_ref.max(1.0),
                "{z}: {l} {l_ref}"
            );
        }
    }

    /// The bit trick for 2^n gives the same `exp` as a float-to-int conversion, bit for
    /// bit, over the whole clamped range.
    #[test]
    #[allow(clippy::excessive_precision)]
    fn exp_scale_from_bits_matches_conversion() {
        let reference = |x: f32| {
            let x = x.clamp(-87.0, 0.0);
            let n = (x * LOG2E + 12_582_912.0) - 12_582_912.0;
            let r = x - n * LN2_HI - n * LN2_LO;
            let mut p = 1.987_569_1e-4_f32;
            p = p * r + 1.398_199_9e-3;
            p = p * r + 8.333_452e-3;
            p = p * r + 4.166_579_6e-2;
            p = p * r + 1.666_666_5e-1;
            p = p * r + 5.000_000_1e-1;
            let y = p * r * r + r + 1.0;
            y * f32::from_bits(((n as i32 + 127) as u32) << 23)
        };
        let mut x = 0.0f32;
        while x > -90.0 {
            assert_eq!(exp_neg(x).to_bits(), reference(x).to_bits(), "exp({x})");
            x = f32::from_bits(x.to_bits() + 997).min(-1e-30);
        }
        for x in [0.0, -0.0, 1.0, 100.0, -87.0, -87.5, -1000.0, f32::MIN] {
            assert_eq!(exp_neg(x).to_bits(), reference(x).to_bits(), "exp({x})");
        }
    }

    /// Every kernel path (skinny columns, dot rows, rank update, matrixmultiply) against
    /// nalgebra's product, with row remainders and beta in {0, 1, 0.5}.
    #[test]
    fn gemm_kernels_match_nalgebra() {
        let f = |r: usize, c: usize, s: f32| {
            DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 13) % 17) as f32 * s - 0.3)
        };
        for &(m, k, n) in &[
            (69usize, 40usize, 5usize),
            (64, 130, 3),
            (37, 21, 8),
            (70, 64, 1),
        ] {
            for &beta in &[0.0f32, 1.0, 0.5] {
                // cols: A plain, n small.
                let (a, b) = (f(m, k, 0.1), f(k, n, 0.05));
                let mut c = f(m, n, 0.2);
                let want = &a * &b * 0.7 + &c * beta;
                gemm(0.7, View::of(&a), View::of(&b), beta, &mut c);
                assert!((&c - &want).abs().max() < 1e-4, "cols {m} {k} {n}");
                // dots: A transposed, B plain.
                let at = f(k, m, 0.1);
                let mut c = f(m, n, 0.2);
                let want = at.transpose() * &b * 0.7 + &c * beta;
                gemm(0.7, View::of(&at).t(), View::of(&b), beta, &mut c);
                assert!((&c - &want).abs().max() < 1e-4, "dots {m} {k} {n}");
                // rank: inner dimension <= 16 (register path <= 12, else by column), B
                // transposed.
                for inner in [10usize, 3, 14] {
                    let (l, r) = (f(m, inner, 0.1), f(k, inner, 0.05));
                    let mut c = f(m, k, 0.2);
                    let want = &l * r.transpose() * -0.7 + &c * beta;
                    gemm(-0.7, View::of(&l), View::of(&r).t(), beta, &mut c);
                    assert!((&c - &want).abs().max() < 1e-4, "rank {m} {k} {inner}");
                }
            }
        }
        // Fallback: wide B.
        let (a, b) = (f(20, 30, 0.1), f(30, 25, 0.1));
        let mut c = DMatrix::zeros(20, 25);
        gemm(1.0, View::of(&a), View::of(&b), 0.0, &mut c);
        assert!((&c - &a * &b).abs().max() < 1e-4);
    }

    /// The fused update-then-encoder equals the two calls bit for bit (and so keeps the
    /// column kernel's FMA order), for row counts around the tiles and 1..=8 columns of X.
    #[test]
    fn gemm_then_equals_update_then_gemm() {
        let f = |r: usize, c: usize, s: f32, o: usize| {
            DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 13 + o) % 17) as f32 * s - 0.3)
        };
        for &(m, k, n) in &[
            (79usize, 10usize, 7424usize),
            (64, 10, 300),
            (16, 3, 16),
            (17, 16, 41),
            (23, 7, 99),
            (128, 10, 64),
            (97, 1, 18),
        ] {
            for nb in 1..=8 {
                for &beta in &[1.0f32, 0.5] {
                    let (a, bt) = (f(m, k, 0.1, 1), f(n, k, 0.05, 2));
                    let x = f(n, nb + 2, 0.02, 3);
                    let c0 = f(m, n, 0.2, 4);
                    let z0 = f(m, nb + 3, 1.0, 5);
                    let (mut c1, mut z1) = (c0.clone(), z0.clone());
                    gemm(-0.7, View::of(&a), View::of(&bt).t(), beta, &mut c1);
                    gemm_block(
                        1.0,
                        View::of(&c1),
                        View::cols_of(&x, 1, nb),
                        0.0,
                        &mut z1,
                        0,
                        2,
                    );
                    let (mut c2, mut z2) = (c0.clone(), z0.clone());
                    gemm_then(
                        -0.7,
                        View::of(&a),
                        View::of(&bt).t(),
                        beta,
                        &mut c2,
                        View::cols_of(&x, 1, nb),
                        &mut z2,
                        2,
                    );
                    let bits = |m: &DMatrix<f32>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert!(bits(&c1) == bits(&c2), "C {m} {k} {n} {nb}");
                    assert!(bits(&z1) == bits(&z2), "Z {m} {k} {n} {nb}");
                }
            }
        }
    }

    /// The dot kernel's blocks do not change any result: 5 columns at once (2 x 5
    /// blocks) equal 5 single-column products (8 x 1 blocks), bit for bit.
    #[test]
    fn dot_kernel_blocks_are_bit_identical() {
        let f = |r: usize, c: usize, s: f32, o: usize| {
            DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 13 + o) % 17) as f32 * s - 0.3)
        };
        for &(m, k) in &[(7424usize, 79usize), (64, 64), (13, 7), (40, 130), (16, 9)] {
            for &beta in &[0.0f32, 1.0, 0.5] {
                let (at, b) = (f(k, m, 0.1, 1), f(k, 5, 0.05, 2));
                let c0 = f(m, 5, 0.2, 3);
                let mut c5 = c0.clone();
                gemm(0.7, View::of(&at).t(), View::of(&b), beta, &mut c5);
                let mut c1 = c0.clone();
                for j in 0..5 {
                    let v = View::cols_of(&b, j, 1);
                    gemm_block(0.7, View::of(&at).t(), v, beta, &mut c1, 0, j);
                }
                let bits = |m: &DMatrix<f32>| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert!(bits(&c5) == bits(&c1), "dots {m} {k} beta {beta}");
            }
        }
    }

    #[test]
    fn gemm_views_transpose_and_row_ranges() {
        let a = DMatrix::from_fn(3, 4, |i, j| (i * 4 + j) as f32);
        let b = DMatrix::from_fn(3, 2, |i, j| (i + 2 * j) as f32 - 1.0);
        // C = A^T B
        let mut c = DMatrix::zeros(4, 2);
        gemm(1.0, View::of(&a).t(), View::of(&b), 0.0, &mut c);
        assert_eq!(c, a.transpose() * &b);
        // Rows 1..3 of D += 2 * A[1..3, :] * E
        let e = DMatrix::from_fn(4, 2, |i, j| (i as f32) - (j as f32));
        let mut d = DMatrix::from_element(5, 2, 1.0f32);
        gemm_block(
            2.0,
            View::rows_of(&a, 1, 2),
            View::of(&e),
            1.0,
            &mut d,
            1,
            0,
        );
        let want = a.rows(1, 2) * &e * 2.0;
        for j in 0..2 {
            assert_eq!(d[(0, j)], 1.0);
            assert_eq!(d[(1, j)], 1.0 + want[(0, j)]);
            assert_eq!(d[(2, j)], 1.0 + want[(1, j)]);
            assert_eq!(d[(3, j)], 1.0);
        }
    }
}

#[cfg(test)]
mod timing {
    use super::*;
    use std::time::Instant;

    fn med(mut v: Vec<f64>) -> f64 {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    }

    fn time(reps: usize, mut f: impl FnMut()) -> f64 {
        let mut v = Vec::new();
        for _ in 0..reps {
            let t = Instant::now();
            f();
            v.push(t.elapsed().as_secs_f64() * 1e6);
        }
        med(v)
    }

    /// The four W_1 sweeps of one step, in microseconds (`cargo test --release --lib
    /// kernel_timings -- --ignored --nocapture`; `KT_H=79` for a bottom layer of 79
    /// neurons instead of 64).
    #[test]
    #[ignore]
    fn kernel_timings() {
        let f = |r: usize, c: usize| {
            DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 13) % 17) as f32 * 0.01)
        };
        let h: usize = std::env::var("KT_H")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(64);
        let (d, b) = (7424usize, 5usize);
        let mut w = f(h, d);
        let x = f(d, 2 * b);
        let mut z = f(h, 2 * b);
        let mut lo = f(d, 2 * b);
        let mut dg = f(h, b);
        let reps = 300;
        let enc = time(reps, || {
            gemm_block(
                1.0,
                View::of(&w),
                View::cols_of(&x, 0, b),
                0.0,
                &mut z,
                0,
                0,
            )
        });
        let g = z.clone();
        let dec = time(reps, || {
            let mut r0 = 0;
            while r0 < d {
                let n = 512.min(d - r0);
                gemm_block(
                    1.0,
                    View::cols_of(&w, r0, n).t(),
                    View::cols_of(&g, b, b),
                    0.0,
                    &mut lo,
                    r0,
                    b,
                );
                r0 += n;
            }
        });
        let dec_hot = time(reps, || {
            for _ in 0..58 {
                gemm_block(
                    1.0,
                    View::cols_of(&w, 0, 128).t(),
                    View::cols_of(&g, b, b),
                    0.0,
                    &mut lo,
                    0,
                    b,
                );
            }
        });
        let upd_hot = time(reps, || {
            for _ in 0..58 {
                gemm_block(
                    -1e-9,
                    View::cols_of(&g, 0, 2 * b),
                    View::cols_of(&x, 0, 2 * b).sub_rows(0, 128).t(),
                    1.0,
                    &mut w,
                    0,
                    0,
                );
            }
        });
        println!("hot: dec {dec_hot:.1} upd {upd_hot:.1}");
        let dgt = time(reps, || {
            let mut r0 = 0;
            while r0 < d {
                let n = 512.min(d - r0);
                gemm_block(
                    1.0,
                    View::cols_of(&w, r0, n),
                    View::cols_of(&x, b, b).sub_rows(r0, n),
                    1.0,
                    &mut dg,
                    0,
                    0,
                );
                r0 += n;
            }
        });
        let upd = time(reps, || {
            gemm(
                -1e-9,
                View::cols_of(&g, 0, 2 * b),
                View::cols_of(&x, 0, 2 * b).t(),
                1.0,
                &mut w,
            )
        });
        let fused = time(reps, || {
            gemm_then(
                -1e-9,
                View::cols_of(&g, 0, 2 * b),
                View::cols_of(&x, 0, 2 * b).t(),
                1.0,
                &mut w,
                View::cols_of(&x, 0, b),
                &mut z,
                0,
            )
        });
        println!("upd + enc fused {fused:.1} us");
        let fl = (2 * h * d * b) as f64;
        println!(
            "enc {enc:.1} us ({:.1} GF/s), dec {dec:.1} ({:.1}), dG {dgt:.1} ({:.1}), upd {upd:.1} ({:.1})",
            fl / enc / 1e3,
            fl / dec / 1e3,
            fl / dgt / 1e3,
            2.0 * fl / upd / 1e3
        );
    }
}

/// Property tests: every kernel, on both paths, against a naive f64 product, on random
/// shapes (1 row, odd sizes, sizes that are not multiples of the tiles: 8 and 16 rows, 64
/// row panels, KB columns, 4 x 2 and 8 x 1 dot blocks, 5-column rank tiles), random
/// alpha and beta in {0, 1, other}, padded leading dimensions, and a border around C
/// that must stay untouched.
#[cfg(test)]
mod kernel_props {
    use super::skinny::{run, Gemm, Kernel};
    use proptest::prelude::*;

    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
        fn vec(&mut self, n: usize) -> Vec<f32> {
            (0..n).map(|_| self.next()).collect()
        }
    }

    /// Checks `kernel` on an m x k by k x n product. A is column-major (`rsa` = 1) for the
    /// column and rank kernels, row-major (`csa` = 1) for the dot kernel; B is
    /// column-major except for the rank kernel, which reads it transposed (as the weight
    /// update does).
    fn check(kernel: Kernel, (m, k, n): (usize, usize, usize), beta: f32, seed: u64) {
        let mut rng = Lcg(seed);
        let alpha = 0.25 + rng.next();
        let pad = (seed % 5) as usize;
        let (a_rows, a_cols) = if kernel == Kernel::Dots {
            (k, m)
        } else {
            (m, k)
        };
        let lda = a_rows + pad;
        let a = rng.vec(lda * a_cols);
        let (rsa, csa) = if kernel == Kernel::Dots {
            (lda as isize, 1)
        } else {
            (1, lda as isize)
        };
        let (b_rows, b_cols) = if kernel == Kernel::Rank {
            (n, k)
        } else {
            (k, n)
        };
        let ldb = b_rows + (seed % 3) as usize;
        let b = rng.vec(ldb * b_cols);
        let (rsb, csb) = if kernel == Kernel::Rank {
            (ldb as isize, 1)
        } else {
            (1, ldb as isize)
        };
        // C: the product's block at (1, 1) of an (m + 3) x (n + 2) matrix.
        let ldc = m + 3;
        let c0 = rng.vec(ldc * (n + 2));
        let at = |i: usize, p: usize| a[i * rsa as usize + p * csa as usize] as f64;
        let bt = |p: usize, j: usize| b[p * rsb as usize + j * csb as usize] as f64;
        for simd in [false, true] {
            let mut c = c0.clone();
            let g = Gemm {
                m,
                k,
                n,
                alpha,
                beta,
                a: a.as_ptr(),
                rsa,
                csa,
                b: b.as_ptr(),
                rsb,
                csb,
                c: c[ldc + 1..].as_mut_ptr(),
                ldc: ldc as isize,
            };
            // SAFETY: every element the strides reach lies inside a, b and c's block.
            if !unsafe { run(kernel, simd, &g) } {
                continue;
            }
            for j in 0..n + 2 {
                for i in 0..ldc {
                    let (got, old) = (c[i + j * ldc], c0[i + j * ldc]);
                    let inside = (1..=m).contains(&i) && (1..=n).contains(&j);
                    if !inside {
                        assert_eq!(
                            got.to_bits(),
                            old.to_bits(),
                            "{kernel:?} wrote outside C at ({i}, {j})"
                        );
                        continue;
                    }
                    let (r, q) = (i - 1, j - 1);
                    let (mut s, mut mag) = (0.0f64, 0.0f64);
                    for p in 0..k {
                        s += at(r, p) * bt(p, q);
                        mag += (at(r, p) * bt(p, q)).abs();
                    }
                    let want = alpha as f64 * s
                        + if beta == 0.0 {
                            0.0
                        } else {
                            beta as f64 * old as f64
                        };
                    let tol =
                        1e-5 * (alpha.abs() as f64 * mag + (beta as f64 * old as f64).abs()) + 1e-6;
                    assert!(
                        (got as f64 - want).abs() <= tol,
                        "{kernel:?} simd={simd} {m}x{k}x{n} beta {beta}: C[{r}, {q}] = {got}, want {want}"
                    );
                }
            }
        }
    }

    fn beta() -> impl Strategy<Value = f32> {
        prop_oneof![Just(0.0f32), Just(1.0f32), Just(-0.75f32)]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn column_kernel(m in 1usize..150, k in 1usize..200, n in 1usize..=8, beta in beta(), seed: u64) {
            check(Kernel::Cols, (m, k, n), beta, seed);
        }

        #[test]
        fn dot_kernel(m in 1usize..40, k in 1usize..90, n in 1usize..=8, beta in beta(), seed: u64) {
            check(Kernel::Dots, (m, k, n), beta, seed);
        }

        #[test]
        fn rank_kernel(m in 1usize..90, k in 1usize..=16, n in 1usize..40, beta in beta(), seed: u64) {
            check(Kernel::Rank, (m, k, n), beta, seed);
        }
    }

    /// The shapes of the paper's network and a few edges, explicitly.
    #[test]
    fn network_and_edge_shapes() {
        for (i, &(m, k, n)) in [
            (64usize, 7424usize, 5usize),
            (64, 512, 5),
            (1, 1, 1),
            (1, 17, 8),
            (17, 1, 1),
            (65, 65, 7),
            (79, 130, 6),
            (129, 63, 3),
        ]
        .iter()
        .enumerate()
        {
            for beta in [0.0, 1.0, 0.5] {
                check(Kernel::Cols, (m, k, n), beta, i as u64);
                check(Kernel::Dots, (m.min(600), k.min(80), n), beta, i as u64);
                check(Kernel::Rank, (m, k.min(16), n.max(m % 23)), beta, i as u64);
            }
        }
        check(Kernel::Dots, (512, 64, 5), 0.0, 9);
        check(Kernel::Rank, (64, 10, 7424), 1.0, 10);
    }
}
