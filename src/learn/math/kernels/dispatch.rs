//! Which kernel runs: the AVX2 one when the CPU has AVX2 + FMA (checked at run time,
//! once per call: `is_x86_feature_detected!` caches), the portable one otherwise.

#[cfg(target_arch = "x86_64")]
use super::{avx2, avx2_fused};
use super::{portable, Gemm, Then};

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

/// Whether the AVX2 kernels may run on this CPU.
fn has_simd() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`avx2_fused::rank_then_cols`] when the CPU has AVX2 + FMA and `NB = n_x <= 8`, `g.m
/// <= 128`; returns false (nothing done) otherwise.
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]) with `g.k <= 16` and `g.rsa == 1`; `t` is valid for
/// `n_x` columns (see [`Then`]). (The CPU is checked here.)
pub(crate) unsafe fn rank_then_cols(g: &Gemm, t: &Then, n_x: usize) -> bool {
    #[cfg(target_arch = "x86_64")]
    if has_simd() && g.m <= 128 && (1..=8).contains(&n_x) {
        by_n!(n_x, avx2_fused::rank_then_cols, g, t);
        return true;
    }
    let _ = (g, t, n_x);
    false
}

/// The three kernels, for the property tests.
#[cfg(test)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Kernel {
    Cols,
    Dots,
    Rank,
}

/// Runs one kernel on its AVX2 path (`simd`, where the CPU has it; false when it does
/// not) or its portable one, whatever the sizes (the dispatch thresholds of
/// [`crate::learn::math::gemm_block`] do not apply). The strides must be those the kernel needs.
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]) with the strides `kernel` needs (Cols: `rsa` = 1;
/// Dots: `csa` = 1 and `rsb` = 1; Rank: `rsa` = 1 and `k <= 16`), and `n` in 1..=8 for
/// Cols and Dots.
#[cfg(test)]
pub(super) unsafe fn run(kernel: Kernel, simd: bool, g: &Gemm) -> bool {
    #[cfg(target_arch = "x86_64")]
    if simd {
        if !has_simd() {
            return false;
        }
        match kernel {
            Kernel::Cols => by_n!(g.n, avx2::cols, g),
            Kernel::Dots => by_n!(g.n, avx2::dots, g),
            Kernel::Rank => avx2::rank(g),
        }
        return true;
    }
    if simd {
        return false;
    }
    match kernel {
        Kernel::Cols => by_n!(g.n, cols_base, g),
        Kernel::Dots => by_n!(g.n, dots_base, g),
        Kernel::Rank => portable::rank(g),
    }
    true
}

/// [`portable::cols`], a function the dispatch can name with its column count.
///
/// # Safety
///
/// As for [`portable::cols`].
unsafe fn cols_base<const N: usize>(g: &Gemm) {
    portable::cols::<N>(g)
}

/// [`portable::dots`], a function the dispatch can name with its column count.
///
/// # Safety
///
/// As for [`portable::dots`].
unsafe fn dots_base<const N: usize>(g: &Gemm) {
    portable::dots::<N>(g)
}

/// [`avx2::cols`] or [`portable::cols`].
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]) with `g.n` in 1..=8 and `g.rsa == 1`.
pub(crate) unsafe fn dispatch_cols(g: &Gemm) {
    #[cfg(target_arch = "x86_64")]
    if has_simd() {
        return by_n!(g.n, avx2::cols, g);
    }
    by_n!(g.n, cols_base, g)
}

/// [`avx2::dots`] or [`portable::dots`].
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]) with `g.n` in 1..=8, `g.csa == 1` and `g.rsb == 1`.
pub(crate) unsafe fn dispatch_dots(g: &Gemm) {
    #[cfg(target_arch = "x86_64")]
    if has_simd() {
        return by_n!(g.n, avx2::dots, g);
    }
    by_n!(g.n, dots_base, g)
}

/// [`avx2::rank`] or [`portable::rank`].
///
/// # Safety
///
/// `g` is valid (see [`Gemm`]) with `g.k <= 16` and `g.rsa == 1`.
pub(crate) unsafe fn rank_update(g: &Gemm) {
    #[cfg(target_arch = "x86_64")]
    if has_simd() {
        return avx2::rank(g);
    }
    portable::rank(g)
}
