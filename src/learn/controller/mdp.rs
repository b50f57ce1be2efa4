//! The adaptation MDP: the state (eq. 1) built from moving averages of the losses, the
//! actions (eq. 2) and the reward (eq. 4).

use super::config::{invalid, ControllerConfig, ControllerConfigError};
use serde::{Deserialize, Serialize};

/// The moving exponential average after eq. 1: L~^n = alpha L^n + (1 - alpha) L~^{n-1}.
///
/// The paper gives the recursion and a window m but not alpha nor the start. We use the
/// usual window-to-rate rule alpha = 2 / (m + 1) (m = 15 gives 0.125; m = 1 gives no
/// smoothing), and the first value initialises the average (L~^1 = L^1), so early
/// states are not biased towards 0 as a zero start would make them. Non-finite values are
/// ignored, so one diverged batch cannot poison the state for good.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ema {
    alpha: f64,
    value: Option<f64>,
}

impl Ema {
    /// An empty average with window `m` (alpha = 2 / (m + 1)); `m == 0` is an error.
    pub fn new(m: usize) -> Result<Self, ControllerConfigError> {
        if m == 0 {
            return Err(invalid("m", 0, "an EMA window of at least 1"));
        }
        Ok(Ema {
            alpha: 2.0 / (m as f64 + 1.0),
            value: None,
        })
    }

    /// The smoothing rate, 2 / (m + 1).
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    /// Folds in `x` and returns the new average (the unchanged one if `x` is not finite;
    /// `None` while nothing finite was seen).
    pub fn update(&mut self, x: f64) -> Option<f64> {
        if x.is_finite() {
            self.value = Some(match self.value {
                None => x,
                Some(v) => self.alpha * x + (1.0 - self.alpha) * v,
            });
        }
        self.value
    }

    /// The current average, `None` before the first finite value.
    pub fn value(&self) -> Option<f64> {
        self.value
    }
}

/// The reward of eq. 4 for step n:
/// g_n = (1 - (L_c^n - L_c^{n-1})) (1 - L_c^n), and r_n = g_n - penalty_scale |U - nu_1|
/// when nu_1 < V1 or nu_1 > V2, else g_n. `nu_1` is the node-count ratio of the layer the
/// controller adapts; the bounds are strict (nu_1 = V1 is not penalised).
///
/// ```
/// use radae_nav::learn::controller::{reward, ControllerConfig};
/// let cfg = ControllerConfig::default();
/// // g = (1 - (0.3 - 0.5)) * (1 - 0.3) = 0.84; nu_1 = 0.8 < V1: 0.84 - 0.5 * 0.7 = 0.49.
/// assert!((reward(0.3, 0.5, 0.8, &cfg) - 0.49).abs() < 1e-12);
/// ```
pub fn reward(l_c: f64, l_c_prev: f64, nu_1: f64, cfg: &ControllerConfig) -> f64 {
    let g = (1.0 - (l_c - l_c_prev)) * (1.0 - l_c);
    if nu_1 < cfg.v1 || nu_1 > cfg.v2 {
        g - cfg.penalty_scale * (cfg.u - nu_1).abs()
    } else {
        g
    }
}

/// The size term added to eq. 4's reward for the action that moved the layer's
/// node-count ratio from `nu_before` to `nu_after`: -size_cost (nu_after - nu_before).
/// Increment pays for the neurons it adds, Merge earns back what it removes, Pool costs
/// nothing, so the Q-values of the three actions differ by what their sizes cost.
///
/// ```
/// use radae_nav::learn::controller::{size_term, ControllerConfig};
/// let cfg = ControllerConfig { size_cost: 2.0, ..ControllerConfig::default() };
/// // Increment(5) on a layer of initial size 64: nu 1.0 -> 69/64; 2 * 5/64 = 0.15625.
/// assert!((size_term(1.0, 69.0 / 64.0, &cfg) + 0.15625).abs() < 1e-12);
/// assert_eq!(size_term(1.0, 1.0, &cfg), 0.0);
/// ```
pub fn size_term(nu_before: f64, nu_after: f64, cfg: &ControllerConfig) -> f64 {
    if cfg.size_cost == 0.0 {
        return 0.0; // the paper's reward, bit for bit
    }
    -cfg.size_cost * (nu_after - nu_before)
}

/// A state of the adaptation MDP (eq. 1): s = (L~_g, L~_c, nu_l).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// EMA of the generative error L_gen, window m.
    pub l_gen_ema: f64,
    /// EMA of the discriminative error L_disc, window m.
    pub l_disc_ema: f64,
    /// nu_l: current / initial node count of the controller's layer.
    pub nu: f64,
}

impl State {
    /// The state as the GP's input vector.
    pub fn to_array(&self) -> [f64; 3] {
        [self.l_gen_ema, self.l_disc_ema, self.nu]
    }

    /// `true` if every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }
}

/// Tracks the per-batch errors the MDP needs: the two EMAs of the state and the last two
/// L_c for the reward. One per network (the errors are network-wide; nu is per layer).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LossTracker {
    l_gen: Ema,
    l_disc: Ema,
    l_c: Option<f64>,
    l_c_prev: Option<f64>,
}

impl LossTracker {
    /// A tracker with EMA window `m`.
    pub fn new(m: usize) -> Result<Self, ControllerConfigError> {
        Ok(LossTracker {
            l_gen: Ema::new(m)?,
            l_disc: Ema::new(m)?,
            l_c: None,
            l_c_prev: None,
        })
    }

    /// Folds in step n's mean errors L_g^n and L_c^n (non-finite values are ignored).
    pub fn observe(&mut self, l_gen: f64, l_disc: f64) {
        self.l_gen.update(l_gen);
        self.l_disc.update(l_disc);
        if l_disc.is_finite() {
            self.l_c_prev = self.l_c;
            self.l_c = Some(l_disc);
        }
    }

    /// The MDP state for a layer whose node-count ratio is `nu`; `None` until both errors
    /// have been observed.
    pub fn state(&self, nu: f64) -> Option<State> {
        Some(State {
            l_gen_ema: self.l_gen.value()?,
            l_disc_ema: self.l_disc.value()?,
            nu,
        })
    }

    /// Eq. 4 for the last observed step; at the first step L_c^{n-1} is taken equal to
    /// L_c^n (no change). `None` before any observation.
    pub fn reward(&self, nu_1: f64, cfg: &ControllerConfig) -> Option<f64> {
        let l_c = self.l_c?;
        Some(reward(l_c, self.l_c_prev.unwrap_or(l_c), nu_1, cfg))
    }
}

/// The controller's action (eq. 2). The network turns it into an
/// [`crate::learn::Adaptation`] for its layer, with its Delta.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum AdaptAction {
    /// Fine-tune the whole network on B_ft.
    Pool = 0,
    /// Add Delta neurons to the layer, initialised greedily on B_r.
    Increment = 1,
    /// Merge the Delta closest pairs of neurons of the layer.
    Merge = 2,
}

impl AdaptAction {
    /// All actions, in Q-value order (also the round-robin order).
    pub const ALL: [AdaptAction; 3] = [
        AdaptAction::Pool,
        AdaptAction::Increment,
        AdaptAction::Merge,
    ];

    /// Index into [`AdaptAction::ALL`] and
    /// [`QController::q_values`](super::QController::q_values).
    pub fn index(self) -> usize {
        self as usize
    }
}
