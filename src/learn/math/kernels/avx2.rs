//! The three kernels of [`super::portable`] with explicit AVX2 + FMA intrinsics (8
//! lanes, fused multiply-add; LLVM does not vectorise the generic ones reliably). AVX2
//! rather than AVX-512: it is what the paper's robot CPU (i7-4500U, Haswell) has, and its
//! intrinsics are stable on the crate's MSRV.
//!
//! Register tiles (16 ymm registers): the column kernel holds 16 rows x N <= 5
//! columns of C, the rank update 16 rows x 4 columns, the dot kernel 2 rows of A
//! against N <= 5 columns of B. Each element of C is one chain of FMAs in the order
//! of the inner index, and the dot kernel's horizontal sums add the lanes in one fixed
//! tree, so the tiling does not change any result.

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
///
/// # Safety
///
/// The CPU supports AVX2 (nothing is read or written).
#[inline]
#[target_feature(enable = "avx2")]
pub(super) unsafe fn lane_mask(n: usize) -> __m256i {
    let idx = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), idx)
}

/// Loads 8 floats, or the first `rows < 8` of them when `masked`.
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; the 8 floats at `p` (with `masked`, those in the lanes of
/// `mask`) are readable.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; the 8 floats at `c` (with `masked`, those in the lanes of
/// `mask`) are readable and writable, and nothing else accesses them during the call.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; all 8 floats at `c` are readable and writable, and
/// nothing else accesses them during the call.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn store_blend(c: *mut f32, x: __m256, alpha: f32, beta: f32, mask: __m256i) -> __m256 {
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA (nothing is read or written).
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA (nothing is read or written).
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.n == N` and
/// `g.rsa == 1`; `r0 + rows <= g.m`, `8 (V - 1) < rows <= 8 V`, `p0 <= p1 <= g.k`.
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
///
/// # Safety
///
/// As for [`cols_tile`], and: with `MASKED` the lanes of the last vector outside
/// `mask` are past the tile's rows; without it, all `8 V` floats from row `r0` of each
/// column `p0..p1` of A lie inside A's span (rows of the tile, or the next column's first
/// rows or padding: `p1 < g.k`, `g.csa >= 8` when the last vector is partial).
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.n == N` and `g.rsa ==
/// 1`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.n == N`, `g.csa ==
/// 1` and `g.rsb == 1`; `i < g.m`.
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
        super::portable::store(cp, hsum(x), g.alpha, g.beta);
    }
}

/// Rows `i .. i + R`, columns `j .. j + NC` of C with R NC = 8: the 8 dot products
/// of length k, then one [`hsum8`] whose lanes are, in order, column `j`'s R rows,
/// then column `j + 1`'s (when NC = 2), written with `alpha`, `beta` as
/// [`super::portable::store`] does (no fused multiply-add, so the same roundings).
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.csa == 1` and
/// `g.rsb == 1`; `i + R <= g.m`, `j + NC <= g.n`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.n == N`, `g.csa ==
/// 1` and `g.rsb == 1`; `i + 8 <= g.m`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.n == N`, `g.csa == 1`
/// and `g.rsb == 1`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.k <= 16` and
/// `g.rsa == 1`; `r0 + rows <= g.m`, `8 (V - 1) < rows <= 8 V`, `j0 + NC <= g.n`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.k <= 16` and
/// `g.rsa == 1`; `j0 + NC <= g.n`.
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
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.k <= 16` and `g.rsa
/// == 1`.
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
