//! The four sweeps over the bottom layer's weights W_1 (H x 7424) that one SGD step makes
//! on a batch of 5, each timed alone (it was the ignored `kernel_timings` test): encoder
//! `W_1 x` (column kernel), decoder `W_1^T G_1` and `dG_1 = W_1 dZ'_1` in 512-pixel
//! blocks (dot and column kernels, as the step runs them), the rank-10 update of W_1,
//! and the update fused with the next step's encoder.

use crate::learn::math::{gemm, gemm_block, gemm_then, View};
use crate::preprocess::INPUT_DIM;
use nalgebra::DMatrix;
use serde::Serialize;
use std::time::Instant;

/// Median microseconds of each sweep, and the rate it reached.
#[derive(Debug, Clone, Serialize)]
pub struct Sweeps {
    /// Rows of W_1 (neurons of the bottom layer).
    pub rows: usize,
    /// Encoder `W_1 x`, us.
    pub encoder_us: f64,
    /// Decoder `W_1^T G_1`, 512-pixel blocks, us.
    pub decoder_us: f64,
    /// `dG_1 = W_1 dZ'_1`, 512-pixel blocks, us.
    pub dg_us: f64,
    /// Rank-10 update `W_1 -= lr [dZ_1 | G_1] [x | dZ'_1]^T`, us.
    pub update_us: f64,
    /// The update fused with the next step's encoder, us.
    pub fused_us: f64,
    /// GFLOP/s of each, in the order above.
    pub gflops: [f64; 5],
}

/// Median of `reps` timings of `f`, us.
fn time(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// `f` over 512-pixel blocks of the 7424 pixels: `f(r0, n)`.
fn by_blocks(mut f: impl FnMut(usize, usize)) {
    let mut r0 = 0;
    while r0 < INPUT_DIM {
        let n = 512.min(INPUT_DIM - r0);
        f(r0, n);
        r0 += n;
    }
}

/// Times the sweeps for a bottom layer of `h` neurons, `reps` times each.
pub fn sweeps(h: usize, reps: usize) -> Sweeps {
    let f =
        |r: usize, c: usize| DMatrix::from_fn(r, c, |i, j| ((i * 7 + j * 13) % 17) as f32 * 0.01);
    let (d, b) = (INPUT_DIM, 5usize);
    let mut w = f(h, d);
    let x = f(d, 2 * b);
    let mut z = f(h, 2 * b);
    let mut lo = f(d, 2 * b);
    let mut dg = f(h, b);
    let x_b = View::cols_of(&x, 0, b);
    let encoder_us = time(reps, || {
        gemm_block(1.0, View::of(&w), x_b, 0.0, &mut z, 0, 0)
    });
    let g = z.clone();
    let decoder_us = time(reps, || {
        by_blocks(|r0, n| {
            let wt = View::cols_of(&w, r0, n).t();
            gemm_block(1.0, wt, View::cols_of(&g, b, b), 0.0, &mut lo, r0, b)
        })
    });
    let dg_us = time(reps, || {
        by_blocks(|r0, n| {
            let xs = View::cols_of(&x, b, b).sub_rows(r0, n);
            gemm_block(1.0, View::cols_of(&w, r0, n), xs, 1.0, &mut dg, 0, 0)
        })
    });
    let (hi, lo_t) = (View::cols_of(&g, 0, 2 * b), View::cols_of(&x, 0, 2 * b).t());
    let update_us = time(reps, || gemm(-1e-9, hi, lo_t, 1.0, &mut w));
    let fused_us = time(reps, || {
        gemm_then(-1e-9, hi, lo_t, 1.0, &mut w, x_b, &mut z)
    });
    let fl = (2 * h * d * b) as f64;
    let rate = |flops: f64, us: f64| flops / us / 1e3;
    Sweeps {
        rows: h,
        encoder_us,
        decoder_us,
        dg_us,
        update_us,
        fused_us,
        gflops: [
            rate(fl, encoder_us),
            rate(fl, decoder_us),
            rate(fl, dg_us),
            rate(2.0 * fl, update_us),
            rate(3.0 * fl, fused_us),
        ],
    }
}
