//! The portable kernels: plain Rust that LLVM vectorises for the target's baseline
//! instruction set, for CPUs without AVX2 + FMA (and as the reference the AVX2 kernels
//! are tested against).

use super::Gemm;

/// `*c = alpha v + beta *c` (`*c` not read when beta = 0).
///
/// # Safety
///
/// `c` is valid for reads and writes of one `f32`.
#[inline(always)]
pub(super) unsafe fn store(c: *mut f32, v: f32, alpha: f32, beta: f32) {
    *c = if beta == 0.0 {
        alpha * v
    } else {
        alpha * v + beta * *c
    };
}

/// C (m x N) = alpha A B + beta C with A's columns contiguous (`rsa` = 1):
/// accumulates A[:, p] * B[p, j] over p, 64 rows at a time in registers.
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]), `g.n == N`, `g.rsa == 1`.
#[inline(always)]
pub(super) unsafe fn cols<const N: usize>(g: &Gemm) {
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

/// Rows `r0..r0 + R` of [`cols`].
///
/// # Safety
///
/// As for [`cols`], and `r0 + R <= g.m`.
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
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]), `g.n == N`, `g.csa == 1`, `g.rsb == 1`.
#[inline(always)]
pub(super) unsafe fn dots<const N: usize>(g: &Gemm) {
    let (k, lda, ldb) = (g.k, g.rsa, g.csb);
    let kc = k / 16 * 16;
    for i in 0..g.m {
        let ar = g.a.offset(i as isize * lda);
        let mut acc = [[0f32; 16]; N];
        let mut p = 0;
        while p < kc {
            let av = (ar.add(p) as *const [f32; 16]).read_unaligned();
            for (j, accj) in acc.iter_mut().enumerate() {
                let bv = (g.b.offset(j as isize * ldb).add(p) as *const [f32; 16]).read_unaligned();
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
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]), `g.k <= 16`, `g.rsa == 1`.
#[inline(always)]
pub(super) unsafe fn rank(g: &Gemm) {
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
                let av =
                    (g.a.offset(p as isize * g.csa).add(r) as *const [f32; 16]).read_unaligned();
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
