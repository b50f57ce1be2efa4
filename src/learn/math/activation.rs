//! Branch-free `exp`, sigmoid and cross-entropy from the logit, written so that LLVM
//! vectorises their loops; the reconstruction's pass over every pixel
//! ([`ce_column`]) compiled for AVX2 + FMA when the CPU has them.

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

/// [`ce_column_generic`] compiled for AVX2 + FMA (the same operations, so the same
/// results: LLVM does not contract them into FMAs).
///
/// # Safety
///
/// The CPU supports AVX2 and FMA.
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
}
