//! Property tests: every kernel, on both paths, against a naive f64 product, on random
//! shapes (1 row, odd sizes, sizes that are not multiples of the tiles: 8 and 16 rows, 64
//! row panels, KB columns, 4 x 2 and 8 x 1 dot blocks, 5-column rank tiles), random
//! alpha and beta in {0, 1, other}, padded leading dimensions, and a border around C
//! that must stay untouched.

use super::dispatch::{run, Kernel};
use super::Gemm;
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
