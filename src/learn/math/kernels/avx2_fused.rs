//! The fused sweep of [`super::rank_then_cols`]: the AVX2 rank update of C followed by
//! the column kernel's product `Z = C X` with the updated C, each tile of C multiplied
//! into Z's sums while it is still in registers.

use super::{Gemm, Then};
use std::arch::x86_64::*;

/// Z's sums: 16 vectors (128 rows) per column.
type Sums<const NB: usize> = [[__m256; 16]; NB];

/// Columns `j0 .. j0 + NC` of the rank update, every row, each tile's new values
/// then added into Z's sums (`e`): per sum, one FMA per column of C, in column
/// order, as the column kernel's chain over A's columns.
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.k <= 16`, `g.rsa ==
/// 1` and `g.m <= 128`; `t` is valid for NB columns (see [`Then`]); `j0 + NC <= g.n`.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn cols<const NC: usize, const NB: usize>(g: &Gemm, t: &Then, j0: usize, e: &mut Sums<NB>) {
    /// Adds one tile's new values (`new`, rows `8 v0..` of columns `j0..j0 + NC` of C)
    /// into Z's sums for those rows.
    ///
    /// # Safety
    ///
    /// The CPU supports AVX2 and FMA; `t` is valid for NB columns (see [`Then`]) and X
    /// has at least `j0 + NC` rows; `v0 + V <= 16`.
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
        let new = super::avx2::rank_tile::<NC, 2>(g, r0, 16, j0);
        add::<NC, 2, NB>(&new, t, j0, e, r0 / 8);
        r0 += 16;
    }
    let rest = g.m - r0;
    if rest > 8 {
        let new = super::avx2::rank_tile::<NC, 2>(g, r0, rest, j0);
        add::<NC, 2, NB>(&new, t, j0, e, r0 / 8);
    } else if rest > 0 {
        let new = super::avx2::rank_tile::<NC, 1>(g, r0, rest, j0);
        add::<NC, 1, NB>(&new, t, j0, e, r0 / 8);
    }
}

/// See [`Then`]; `g.m <= 128`. Z is written as the column kernel writes it
/// (alpha 1, beta 0).
///
/// # Safety
///
/// The CPU supports AVX2 and FMA; `g` is valid (see [`Gemm`]) with `g.k <= 16`,
/// `g.rsa == 1` and `g.m <= 128`; `t` is valid for NB columns (see [`Then`]).
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn rank_then_cols<const NB: usize>(g: &Gemm, t: &Then) {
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
            let mask = super::avx2::lane_mask(n.min(7));
            super::avx2::store(zb.wrapping_add(8 * v), x, 1.0, 0.0, n < 8, mask);
        }
    }
}
