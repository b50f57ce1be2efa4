//! The collision metrics of section 5: L_NW (bumps per window) and L_W (bumps weighted by
//! the probability of the move that bumped), over windows of M = 25 episodes, in percent.

use serde::{Deserialize, Serialize};

/// Window length M of section 5.
pub const WINDOW: usize = 25;

/// L_NW and L_W of one window, in percent (value x 100 / M).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WindowMetrics {
    /// Index of the first episode of the window.
    pub start: usize,
    /// L_NW x 100 / M: bumps in the window, as a percentage of its episodes.
    pub l_nw: f64,
    /// L_W x 100 / M: sum over the window's bumps of p_k of the move that bumped.
    pub l_w: f64,
}

/// L_W's weight of a bump whose move was taken with probability `p` (section 5): `p`, or 1
/// for a move chosen without probabilities (NaN: the first move, a reference policy's draw,
/// a bag that did not record them).
///
/// ```
/// use radae_nav::nav::metrics::bump_weight;
/// assert_eq!(bump_weight(0.3), 0.3);
/// assert_eq!(bump_weight(f32::NAN), 1.0);
/// ```
pub fn bump_weight(p: f32) -> f32 {
    if p.is_nan() {
        1.0
    } else {
        p
    }
}

/// Splits a run into consecutive windows of `m` episodes, `bumps[i]` and `p_taken[i]` being
/// episode i's outcome and the probability of the move it took. A trailing partial window
/// is left out, as the paper's i = 0, 25, 50, ... does.
///
/// ```
/// use radae_nav::nav::metrics::windows;
/// let bumps = [true, false, true, false];
/// let p = [0.5, 0.9, 0.25, 0.1];
/// let w = windows(&bumps, &p, 2);
/// assert_eq!(w.len(), 2);
/// assert_eq!((w[0].l_nw, w[0].l_w), (50.0, 25.0));
/// assert_eq!((w[1].l_nw, w[1].l_w), (50.0, 12.5));
/// // A window without bumps weighs +0, not -0.
/// let w = windows(&[false], &[0.5], 1);
/// assert!(w[0].l_w.is_sign_positive());
/// ```
pub fn windows(bumps: &[bool], p_taken: &[f32], m: usize) -> Vec<WindowMetrics> {
    assert_eq!(bumps.len(), p_taken.len(), "one probability per episode");
    assert!(m > 0, "window length must be positive");
    bumps
        .chunks_exact(m)
        .zip(p_taken.chunks_exact(m))
        .enumerate()
        .map(|(j, (b, p))| {
            let n = b.iter().filter(|&&x| x).count();
            // Folded from +0.0: an empty f64 sum is -0.0, which prints as "-0.00".
            let w = b
                .iter()
                .zip(p)
                .filter(|(&x, _)| x)
                .fold(0.0, |acc, (_, &p)| acc + p as f64);
            WindowMetrics {
                start: j * m,
                l_nw: n as f64 * 100.0 / m as f64,
                l_w: w * 100.0 / m as f64,
            }
        })
        .collect()
}

/// Mean and (population) standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Table 1's statistic: mean and std of the window values over the last `last` episodes
/// (windows that start at or after `episodes - last`).
pub fn last_episodes_stats(
    w: &[WindowMetrics],
    episodes: usize,
    last: usize,
) -> ((f64, f64), (f64, f64)) {
    let from = episodes.saturating_sub(last);
    let sel: Vec<&WindowMetrics> = w.iter().filter(|x| x.start >= from).collect();
    let nw: Vec<f64> = sel.iter().map(|x| x.l_nw).collect();
    let lw: Vec<f64> = sel.iter().map(|x| x.l_w).collect();
    (mean_std(&nw), mean_std(&lw))
}

/// Median of a sample (NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        (s[n / 2 - 1] + s[n / 2]) / 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_windows() {
        // 60 episodes: window 0 has bumps at 0 and 10 (p 0.2 and 0.6), window 1 has
        // bumps at 25..30 (p 0.5 each); the last 10 episodes form no full window.
        let mut b = vec![false; 60];
        let mut p = vec![0.9f32; 60];
        b[0] = true;
        p[0] = 0.2;
        b[10] = true;
        p[10] = 0.6;
        for i in 25..30 {
            b[i] = true;
            p[i] = 0.5;
        }
        b[55] = true;
        let w = windows(&b, &p, WINDOW);
        assert_eq!(w.len(), 2);
        assert_eq!(w[0].l_nw, 8.0); // 2 * 100 / 25
        assert!((w[0].l_w - 3.2).abs() < 1e-5); // 0.8 * 4, p stored as f32
        assert_eq!(w[1].l_nw, 20.0);
        assert!((w[1].l_w - 10.0).abs() < 1e-5);
        let ((m, s), _) = last_episodes_stats(&w, 50, 25);
        assert_eq!((m, s), (20.0, 0.0));
        let ((m, s), _) = last_episodes_stats(&w, 50, 50);
        assert_eq!(m, 14.0);
        assert!((s - 6.0).abs() < 1e-12);
    }

    #[test]
    fn medians() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 2.0, 3.0]), 2.5);
        assert!(median(&[]).is_nan());
    }
}
