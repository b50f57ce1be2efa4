//! The GEMM entry points against nalgebra, and the bit-identity of the fused and
//! blocked paths.

use super::*;
use nalgebra::DMatrix;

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
                    0,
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
