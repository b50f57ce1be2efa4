//! Gaussian-process regression, the Q(s, a) of one action over the continuous state.

use super::config::{ControllerConfigError, GpConfig};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// Gaussian-process regression with a constant prior mean, used as the Q(s, a) of one
/// action a over the continuous state.
///
/// Posterior mean: Q(x) = mu + k(x)^T (K + noise I)^{-1} (y - mu), with mu the mean of the
/// support targets (scikit-learn's `normalize_y` without the scaling), so far from any
/// data Q reverts to the action's average rather than to 0. With no data it is 0. Only
/// the `max_support` most recent points are kept (oldest evicted first): it bounds the
/// cost and lets Q follow the non-stationary targets of Q-learning. Refits by Cholesky
/// after each new point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "GpData", into = "GpData")]
pub struct GpRegressor {
    pub(super) cfg: GpConfig,
    xs: VecDeque<[f64; 3]>,
    ys: VecDeque<f64>,
    /// Prior mean mu, the mean of `ys`.
    mean: f64,
    /// (K + noise I)^{-1} (y - mu), in `xs` order.
    weights: Vec<f64>,
}

/// What a [`GpRegressor`] serialises: its settings and support points (the solve is redone
/// on load).
#[derive(Clone, Serialize, Deserialize)]
struct GpData {
    cfg: GpConfig,
    xs: Vec<[f64; 3]>,
    ys: Vec<f64>,
}

impl TryFrom<GpData> for GpRegressor {
    type Error = String;
    fn try_from(d: GpData) -> Result<Self, String> {
        d.cfg.check().map_err(|e| e.to_string())?;
        if d.xs.len() != d.ys.len() || d.xs.len() > d.cfg.max_support {
            return Err(format!(
                "GP with {} inputs, {} targets, max_support {}",
                d.xs.len(),
                d.ys.len(),
                d.cfg.max_support
            ));
        }
        let finite = d.xs.iter().flatten().chain(&d.ys).all(|v| v.is_finite());
        if !finite {
            return Err("GP support point is not finite".into());
        }
        let mut gp = GpRegressor {
            cfg: d.cfg,
            xs: d.xs.into(),
            ys: d.ys.into(),
            mean: 0.0,
            weights: Vec::new(),
        };
        gp.refit();
        Ok(gp)
    }
}

impl From<GpRegressor> for GpData {
    fn from(g: GpRegressor) -> Self {
        GpData {
            cfg: g.cfg,
            xs: g.xs.into(),
            ys: g.ys.into(),
        }
    }
}

impl GpRegressor {
    /// An empty regressor (predicts 0 everywhere).
    pub fn new(cfg: GpConfig) -> Result<Self, ControllerConfigError> {
        cfg.check()?;
        Ok(GpRegressor {
            cfg,
            xs: VecDeque::new(),
            ys: VecDeque::new(),
            mean: 0.0,
            weights: Vec::new(),
        })
    }

    /// Number of support points, at most `max_support`.
    pub fn len(&self) -> usize {
        self.xs.len()
    }

    /// `true` with no support point.
    pub fn is_empty(&self) -> bool {
        self.xs.is_empty()
    }

    /// The kernel k(a, b), without the noise term.
    pub fn kernel(&self, a: &[f64; 3], b: &[f64; 3]) -> f64 {
        let d2: f64 = (0..3)
            .map(|i| ((a[i] - b[i]) / self.cfg.length_scales[i]).powi(2))
            .sum();
        self.cfg.signal_variance * (-0.5 * d2).exp()
    }

    /// Adds the support point (x, y), evicting the oldest beyond `max_support`, and
    /// refits. Returns `false` (and changes nothing) if x or y is not finite.
    pub fn add(&mut self, x: [f64; 3], y: f64) -> bool {
        if !(y.is_finite() && x.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.xs.push_back(x);
        self.ys.push_back(y);
        while self.xs.len() > self.cfg.max_support {
            self.xs.pop_front();
            self.ys.pop_front();
        }
        self.refit();
        true
    }

    /// The posterior mean at `x` (0 with no data).
    pub fn predict(&self, x: &[f64; 3]) -> f64 {
        self.mean
            + self
                .xs
                .iter()
                .zip(&self.weights)
                .map(|(xi, w)| w * self.kernel(x, xi))
                .sum::<f64>()
    }

    fn refit(&mut self) {
        let n = self.xs.len();
        self.weights.clear();
        if n == 0 {
            self.mean = 0.0;
            return;
        }
        self.mean = self.ys.iter().sum::<f64>() / n as f64;
        let centred = DVector::from_iterator(n, self.ys.iter().map(|y| y - self.mean));
        // noise > 0 makes K + noise I positive definite; the extra jitter only guards
        // against rounding with near-duplicate points.
        let mut jitter = 0.0;
        for _ in 0..6 {
            let k = DMatrix::from_fn(n, n, |i, j| {
                let v = self.kernel(&self.xs[i], &self.xs[j]);
                if i == j {
                    v + self.cfg.noise_variance + jitter
                } else {
                    v
                }
            });
            if let Some(chol) = k.cholesky() {
                self.weights = chol.solve(&centred).iter().copied().collect();
                return;
            }
            jitter = if jitter == 0.0 {
                1e-9 * self.cfg.signal_variance
            } else {
                jitter * 100.0
            };
        }
        // Unreachable for finite inputs; predicting the mean is the safe fallback.
    }
}
