//! The machine's own peak, measured in the same run as the figures it divides: a short
//! loop of independent AVX2 FMA chains on the calling thread.
//!
//! Why measured rather than nominal: a guest's `cpu MHz` is often the base clock, not
//! what the core runs at, and FMA throughput per cycle differs between cores (two
//! 256-bit FMA pipes on Haswell to Zen 5). Only a ratio to a peak measured on the same
//! machine compares across machines.

use std::time::Instant;

/// Independent FMA chains: at least latency x pipes (4-5 cycles x 2 on the cores this
/// runs on) to keep both pipes busy, within the 16 ymm registers.
#[cfg(target_arch = "x86_64")]
const CHAINS: usize = 12;
/// Loop trips of one timed run: 12 x 8-lane FMAs each, about 0.5 ms.
const TRIPS: usize = 200_000;
/// Timed runs; the best is the peak (a run the scheduler preempted is slower, never
/// faster).
const RUNS: usize = 60;

/// FLOPs of one run: CHAINS FMAs of 8 lanes, 2 FLOPs each, per trip.
#[cfg(target_arch = "x86_64")]
const RUN_FLOPS: f64 = (TRIPS * CHAINS * 8 * 2) as f64;

/// One run of the FMA loop; returns the chains' sum so the work cannot be dropped.
///
/// # Safety
///
/// The CPU supports AVX2 and FMA.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn fma_loop(trips: usize) -> f32 {
    use std::arch::x86_64::*;
    let mul = _mm256_set1_ps(0.999_999);
    let add = _mm256_set1_ps(1e-7);
    let mut acc = [_mm256_setzero_ps(); CHAINS];
    for (i, a) in acc.iter_mut().enumerate() {
        *a = _mm256_set1_ps(i as f32);
    }
    for _ in 0..trips {
        for a in acc.iter_mut() {
            *a = _mm256_fmadd_ps(*a, mul, add);
        }
    }
    let mut s = _mm256_setzero_ps();
    for a in acc {
        s = _mm256_add_ps(s, a);
    }
    let mut out = [0f32; 8];
    _mm256_storeu_ps(out.as_mut_ptr(), s);
    out.iter().sum()
}

/// One core's f32 peak in GFLOP/s for AVX2 FMA (8 lanes, 2 FLOPs per lane), the best of
/// [`RUNS`] short runs; `None` when the CPU has no AVX2 + FMA (the kernels then run their
/// portable versions, and no AVX2 peak applies).
pub fn fma_peak_gflops() -> Option<f64> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        let mut best = f64::INFINITY;
        for _ in 0..RUNS {
            let t = Instant::now();
            // SAFETY: the CPU supports AVX2 and FMA (checked above).
            std::hint::black_box(unsafe { fma_loop(std::hint::black_box(TRIPS)) });
            best = best.min(t.elapsed().as_secs_f64());
        }
        return Some(RUN_FLOPS / best / 1e9);
    }
    let _ = (Instant::now, TRIPS, RUNS);
    None
}

#[cfg(test)]
mod tests {
    /// The measured peak is a plausible one-core AVX2 figure (1 to 400 GFLOP/s: 8 lanes x
    /// 2 FLOPs x 2 pipes at 0.03 to 12 GHz).
    #[test]
    fn peak_is_plausible() {
        if let Some(p) = super::fma_peak_gflops() {
            assert!((1.0..400.0).contains(&p), "peak {p} GFLOP/s");
        }
    }
}
