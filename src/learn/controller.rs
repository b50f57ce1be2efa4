//! The adaptation MDP of RA-DAE and its Q-learning controller (section 4, eqs. 1-4;
//! ALGORITHM.md section 4).
//!
//! - State (eq. 1): s = (EMA of L_gen, EMA of L_disc, nu_l), see [`Ema`], [`State`],
//!   [`LossTracker`].
//! - Actions (eq. 2): Pool, Increment(Delta), Merge(Delta), see [`AdaptAction`]; the network
//!   maps them to [`crate::learn::Adaptation`] with its layer and Delta.
//! - Reward (eq. 4): [`reward`].
//! - Q-learning over the continuous state with one Gaussian-process regressor per action,
//!   see [`GpRegressor`] and [`QController`] (one controller per hidden layer).
//!
//! Pure: the caller passes the random generator; no clock, no I/O.

use crate::checked::Validate;
use nalgebra::{DMatrix, DVector};
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::ops::Deref;
use thiserror::Error;

/// A controller setting outside its allowed range.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("invalid controller config: {field} = {value}, expected {expected}")]
pub struct ControllerConfigError {
    /// The offending field, as named in [`ControllerConfig`] (`gp.` for [`GpConfig`]).
    pub field: &'static str,
    /// Its value, printed.
    pub value: String,
    /// What was expected.
    pub expected: String,
}

fn invalid(
    field: &'static str,
    value: impl ToString,
    expected: impl ToString,
) -> ControllerConfigError {
    ControllerConfigError {
        field,
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

/// Settings of the Gaussian-process Q approximator (one GP per action; the authors fit a
/// GP regression per action over the visited (s, Q) pairs).
///
/// Kernel: k(a, b) = signal_variance * exp(-1/2 sum_i ((a_i - b_i) / length_scales_i)^2),
/// plus noise_variance on the diagonal. Hyperparameters are fixed, not fitted: our choice,
/// so that a step costs a bounded, predictable time on the robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpConfig {
    /// RBF length scale per state component (EMA of L_gen, EMA of L_disc, nu), in the
    /// component's own units. Defaults assume per-element mean losses (order 0.1-1) and
    /// nu steps of Delta / initial size (5/64 = 0.08 for the first layer).
    pub length_scales: [f64; 3],
    /// Prior variance of Q around its mean.
    pub signal_variance: f64,
    /// Observation noise variance: the Q targets are noisy bootstrapped estimates; it
    /// also keeps the kernel matrix well conditioned.
    pub noise_variance: f64,
    /// Support points kept per action, most recent first out of the window: bounds a refit
    /// to O(max_support^3) and a prediction to O(max_support).
    pub max_support: usize,
}

impl Default for GpConfig {
    fn default() -> Self {
        GpConfig {
            length_scales: [0.1, 0.1, 0.25],
            signal_variance: 1.0,
            noise_variance: 0.05,
            max_support: 200,
        }
    }
}

impl GpConfig {
    /// Checks every field; see [`ControllerConfig::validate`].
    pub fn check(&self) -> Result<(), ControllerConfigError> {
        for &l in &self.length_scales {
            if !(l.is_finite() && l > 0.0) {
                return Err(invalid(
                    "gp.length_scales",
                    format!("{:?}", self.length_scales),
                    "three finite values > 0",
                ));
            }
        }
        if !(self.signal_variance.is_finite() && self.signal_variance > 0.0) {
            return Err(invalid(
                "gp.signal_variance",
                self.signal_variance,
                "a finite value > 0",
            ));
        }
        if !(self.noise_variance.is_finite() && self.noise_variance > 0.0) {
            return Err(invalid(
                "gp.noise_variance",
                self.noise_variance,
                "a finite value > 0 (it keeps the kernel matrix positive definite)",
            ));
        }
        if self.max_support == 0 {
            return Err(invalid("gp.max_support", 0, "at least 1"));
        }
        Ok(())
    }
}

/// Settings of one adaptation controller (section 4 and section 5's values).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// eta1: for steps n <= eta1 the network trains on B_r only (no adaptation). Paper: 5.
    pub eta1: u64,
    /// eta2: for eta1 < n <= eta2 the actions are taken round robin to seed Q. Paper: 30.
    pub eta2: u64,
    /// epsilon of the epsilon-greedy policy for n > eta2. Paper: 0.1.
    pub epsilon: f64,
    /// Q-learning rate alpha (authors: 0.5). Not the EMA's alpha, which is 2 / (m + 1).
    pub alpha: f64,
    /// Discount gamma (authors: 0.9).
    pub gamma: f64,
    /// EMA window m of the state (eq. 1). Paper: 15.
    pub m: usize,
    /// U of eq. 4: the penalty is |U - nu_1| (authors: 1.5).
    pub u: f64,
    /// V1 of eq. 4: penalise nu_1 < V1 (authors: 1).
    pub v1: f64,
    /// V2 of eq. 4: penalise nu_1 > V2 (authors: 10).
    pub v2: f64,
    /// Factor applied to the penalty |U - nu_1| (authors: 0.5).
    pub penalty_scale: f64,
    /// Cost of size per unit of nu, charged to the action that changed it: r_n loses
    /// size_cost * (nu after - nu before) (see [`size_term`]). Not in the paper (0 there):
    /// eq. 4's band penalty falls on every action of a state alike, so it cannot tell
    /// Increment from Pool; this term does.
    pub size_cost: f64,
    /// The Q approximator.
    pub gp: GpConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            eta1: 5,
            eta2: 30,
            epsilon: 0.1,
            alpha: 0.5,
            gamma: 0.9,
            m: 15,
            u: 1.5,
            v1: 1.0,
            v2: 10.0,
            penalty_scale: 0.5,
            size_cost: 0.0,
            gp: GpConfig::default(),
        }
    }
}

impl Validate for ControllerConfig {
    type Valid = ValidControllerConfig;
    type Error = ControllerConfigError;

    /// Checks every field: eta1 <= eta2, epsilon in [0, 1], alpha in (0, 1], gamma in
    /// [0, 1), m >= 1, U finite, V1 <= V2 (either may be infinite, disabling that side),
    /// penalty_scale and size_cost finite and >= 0, and the GP settings.
    fn validate(self) -> Result<ValidControllerConfig, ControllerConfigError> {
        if self.eta1 > self.eta2 {
            return Err(invalid(
                "eta1",
                self.eta1,
                format!("<= eta2 ({})", self.eta2),
            ));
        }
        if !(0.0..=1.0).contains(&self.epsilon) {
            return Err(invalid("epsilon", self.epsilon, "a value in [0, 1]"));
        }
        if !(self.alpha > 0.0 && self.alpha <= 1.0) {
            return Err(invalid("alpha", self.alpha, "a value in (0, 1]"));
        }
        if !(0.0..1.0).contains(&self.gamma) {
            return Err(invalid("gamma", self.gamma, "a value in [0, 1)"));
        }
        if self.m == 0 {
            return Err(invalid("m", 0, "an EMA window of at least 1"));
        }
        if !self.u.is_finite() {
            return Err(invalid("u", self.u, "a finite value"));
        }
        if self.v1.is_nan() || self.v2.is_nan() || self.v1 > self.v2 {
            return Err(invalid(
                "v1",
                self.v1,
                format!("a number <= v2 ({})", self.v2),
            ));
        }
        if !(self.penalty_scale.is_finite() && self.penalty_scale >= 0.0) {
            return Err(invalid(
                "penalty_scale",
                self.penalty_scale,
                "a finite value >= 0",
            ));
        }
        if !(self.size_cost.is_finite() && self.size_cost >= 0.0) {
            return Err(invalid("size_cost", self.size_cost, "a finite value >= 0"));
        }
        self.gp.check()?;
        Ok(ValidControllerConfig(self))
    }
}

/// A [`ControllerConfig`] that passed [`Validate::validate`]; read its fields
/// through `Deref`. Deserialising validates again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ControllerConfig", into = "ControllerConfig")]
pub struct ValidControllerConfig(ControllerConfig);

impl Deref for ValidControllerConfig {
    type Target = ControllerConfig;
    fn deref(&self) -> &ControllerConfig {
        &self.0
    }
}

impl TryFrom<ControllerConfig> for ValidControllerConfig {
    type Error = ControllerConfigError;
    fn try_from(c: ControllerConfig) -> Result<Self, ControllerConfigError> {
        c.validate()
    }
}

impl From<ValidControllerConfig> for ControllerConfig {
    fn from(v: ValidControllerConfig) -> Self {
        v.0
    }
}

impl Default for ValidControllerConfig {
    fn default() -> Self {
        ControllerConfig::default()
            .validate()
            .expect("the paper's settings are valid")
    }
}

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

    /// Index into [`AdaptAction::ALL`] and [`QController::q_values`].
    pub fn index(self) -> usize {
        self as usize
    }
}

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
    cfg: GpConfig,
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

/// Phase of the controller at step n (section 4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// n <= eta1: train with B_r only, no adaptation.
    Warmup,
    /// eta1 < n <= eta2: actions round robin, to seed Q.
    Seeding,
    /// n > eta2: epsilon-greedy on Q.
    Greedy,
}

/// The Q-learning controller of one hidden layer (section 4).
///
/// Each training step n calls [`QController::decide`] once (which counts the step) and,
/// once the chosen action was executed and the network trained, [`QController::learn`]
/// with the reward r_n (eq. 4) and the new state:
/// Q(s, a) <- (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a')), after which the
/// GP of a is refitted with the new value at s.
///
/// Exploration (n > eta2): with probability epsilon the action is drawn uniformly from
/// all three, which may coincide with the greedy one; so a non-greedy action is taken
/// with probability exactly epsilon * 2/3. Ties in Q go to the lowest index (Pool first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QController {
    cfg: ValidControllerConfig,
    /// Steps counted so far (calls to `decide`).
    n: u64,
    /// Q(., a) for each a, in [`AdaptAction::ALL`] order.
    q: [GpRegressor; 3],
    /// The last decision, waiting for its reward.
    pending: Option<(State, AdaptAction)>,
}

impl QController {
    /// A fresh controller at step 0 with empty Q.
    pub fn new(cfg: ValidControllerConfig) -> Self {
        let gp = GpRegressor::new(cfg.gp.clone()).expect("validated");
        QController {
            cfg,
            n: 0,
            q: [gp.clone(), gp.clone(), gp],
            pending: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &ValidControllerConfig {
        &self.cfg
    }

    /// Steps counted so far, n.
    pub fn steps(&self) -> u64 {
        self.n
    }

    /// The phase of step `n` (1-based).
    pub fn phase_of(&self, n: u64) -> Phase {
        if n <= self.cfg.eta1 {
            Phase::Warmup
        } else if n <= self.cfg.eta2 {
            Phase::Seeding
        } else {
            Phase::Greedy
        }
    }

    /// The phase the next call to [`QController::decide`] will be in.
    pub fn next_phase(&self) -> Phase {
        self.phase_of(self.n + 1)
    }

    /// Q(s, a) for every a, in [`AdaptAction::ALL`] order (for the status message).
    pub fn q_values(&self, state: &State) -> [f64; 3] {
        let x = state.to_array();
        [0, 1, 2].map(|a| self.q[a].predict(&x))
    }

    /// argmax_a Q(s, a); ties and NaNs resolve to the lowest index.
    pub fn greedy(&self, state: &State) -> AdaptAction {
        let q = self.q_values(state);
        let mut best = 0;
        for a in 1..3 {
            if q[a] > q[best] || (q[best].is_nan() && !q[a].is_nan()) {
                best = a;
            }
        }
        AdaptAction::ALL[best]
    }

    /// Counts step n and chooses its adaptation: `None` while n <= eta1 (train with B_r
    /// only), round robin Pool, Increment, Merge while eta1 < n <= eta2, epsilon-greedy
    /// after. The choice waits for [`QController::learn`]; a second `decide` first drops
    /// it unlearned.
    pub fn decide<R: Rng + ?Sized>(&mut self, state: &State, rng: &mut R) -> Option<AdaptAction> {
        self.n += 1;
        let action = match self.phase_of(self.n) {
            Phase::Warmup => None,
            Phase::Seeding => Some(AdaptAction::ALL[((self.n - self.cfg.eta1 - 1) % 3) as usize]),
            Phase::Greedy => Some(if rng.random::<f64>() < self.cfg.epsilon {
                AdaptAction::ALL[rng.random_range(0..3)]
            } else {
                self.greedy(state)
            }),
        };
        self.pending = action.map(|a| (*state, a));
        action
    }

    /// The Q-learning update for the pending decision (s, a), given its reward r and the
    /// state s' it led to. Returns the new Q(s, a), or `None` if nothing was learned: no
    /// pending decision (warm-up), or a non-finite reward or state (dropped, so one
    /// diverged loss cannot corrupt Q).
    pub fn learn(&mut self, reward: f64, next_state: &State) -> Option<f64> {
        let (s, a) = self.pending.take()?;
        if !(reward.is_finite() && s.is_finite() && next_state.is_finite()) {
            return None;
        }
        let x = s.to_array();
        let q_sa = self.q[a.index()].predict(&x);
        let max_next = self
            .q_values(next_state)
            .into_iter()
            .fold(f64::NEG_INFINITY, f64::max);
        let q_new =
            (1.0 - self.cfg.alpha) * q_sa + self.cfg.alpha * (reward + self.cfg.gamma * max_next);
        self.q[a.index()].add(x, q_new).then_some(q_new)
    }

    /// Support points held by the GP of each action (bounded by `gp.max_support`).
    pub fn support_sizes(&self) -> [usize; 3] {
        [0, 1, 2].map(|a| self.q[a].len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    fn state(l_gen: f64, l_disc: f64, nu: f64) -> State {
        State {
            l_gen_ema: l_gen,
            l_disc_ema: l_disc,
            nu,
        }
    }

    #[test]
    fn ema_by_hand() {
        // m = 3: alpha = 2/4 = 0.5. 1 -> 1 (first value); 3 -> 2; 5 -> 3.5.
        let mut e = Ema::new(3).unwrap();
        assert_eq!(e.alpha(), 0.5);
        assert_eq!(e.value(), None);
        assert_eq!(e.update(1.0), Some(1.0));
        assert_eq!(e.update(3.0), Some(2.0));
        assert_eq!(e.update(5.0), Some(3.5));
        assert_eq!(e.update(f64::NAN), Some(3.5), "non-finite is ignored");
        // m = 15 (paper): alpha = 0.125. 0 then 8 -> 1.
        let mut e = Ema::new(15).unwrap();
        assert!(close(e.alpha(), 0.125));
        e.update(0.0);
        assert!(close(e.update(8.0).unwrap(), 1.0));
        // m = 1: no smoothing.
        let mut e = Ema::new(1).unwrap();
        e.update(4.0);
        assert_eq!(e.update(-2.0), Some(-2.0));
        assert!(Ema::new(0).is_err());
    }

    #[test]
    fn reward_by_hand() {
        let cfg = ControllerConfig::default();
        // g = (1 - (0.3 - 0.5)) (1 - 0.3) = 1.2 * 0.7 = 0.84.
        assert!(close(reward(0.3, 0.5, 1.2, &cfg), 0.84));
        // Error rose: g = (1 - 0.2) (1 - 0.6) = 0.32.
        assert!(close(reward(0.6, 0.4, 5.0, &cfg), 0.32));
        // nu_1 = 0.8 < V1: 0.84 - 0.5 |1.5 - 0.8| = 0.49.
        assert!(close(reward(0.3, 0.5, 0.8, &cfg), 0.49));
        // nu_1 = 12 > V2: 0.84 - 0.5 * 10.5 = -4.41.
        assert!(close(reward(0.3, 0.5, 12.0, &cfg), -4.41));
        // The band is closed: nu_1 = V1 and nu_1 = V2 are not penalised.
        assert!(close(reward(0.3, 0.5, 1.0, &cfg), 0.84));
        assert!(close(reward(0.3, 0.5, 10.0, &cfg), 0.84));
        // The scale is a setting: 1.0 doubles the penalty.
        let full = ControllerConfig {
            penalty_scale: 1.0,
            ..ControllerConfig::default()
        };
        assert!(close(reward(0.3, 0.5, 0.8, &full), 0.14));
    }

    #[test]
    fn loss_tracker_builds_state_and_reward() {
        let cfg = ControllerConfig {
            m: 3,
            ..ControllerConfig::default()
        };
        let mut t = LossTracker::new(cfg.m).unwrap();
        assert_eq!(t.state(1.0), None);
        assert_eq!(t.reward(1.0, &cfg), None);
        t.observe(0.7, 0.5);
        // First step: L_c^{n-1} = L_c^n, g = 1 - 0.5.
        assert!(close(t.reward(1.0, &cfg).unwrap(), 0.5));
        t.observe(0.5, 0.3);
        assert_eq!(t.state(1.25), Some(state(0.6, 0.4, 1.25)));
        assert!(close(t.reward(1.2, &cfg).unwrap(), 0.84));
        t.observe(f64::NAN, f64::INFINITY);
        assert_eq!(t.state(1.25), Some(state(0.6, 0.4, 1.25)));
        assert!(close(t.reward(1.2, &cfg).unwrap(), 0.84));
    }

    fn unit_gp(noise: f64) -> GpRegressor {
        GpRegressor::new(GpConfig {
            length_scales: [1.0, 1.0, 2.0],
            signal_variance: 1.0,
            noise_variance: noise,
            max_support: 200,
        })
        .unwrap()
    }

    #[test]
    fn gp_empty_and_one_point_by_hand() {
        let mut gp = unit_gp(0.5);
        assert_eq!(gp.predict(&[0.3, 0.1, 2.0]), 0.0);
        // One point: mu = y, so the posterior mean is y everywhere.
        gp.add([0.0, 0.0, 0.0], 2.0);
        assert!(close(gp.predict(&[0.0, 0.0, 0.0]), 2.0));
        assert!(close(gp.predict(&[5.0, -3.0, 9.0]), 2.0));
        assert!(!gp.add([f64::NAN, 0.0, 0.0], 1.0));
        assert_eq!(gp.len(), 1);
    }

    #[test]
    fn gp_two_points_by_hand() {
        // x1 = 0, x2 one length scale away on the third axis (l3 = 2): k12 = e^{-1/2}.
        // y = (1, 3): mu = 2, y - mu = (-1, 1), K + 0.5 I = [[1.5, e], [e, 1.5]], so the
        // weights are (-1, 1) / (1.5 - e).
        let mut gp = unit_gp(0.5);
        gp.add([0.0, 0.0, 0.0], 1.0);
        gp.add([0.0, 0.0, 2.0], 3.0);
        let e = (-0.5f64).exp();
        assert!(close(gp.kernel(&[0.0; 3], &[0.0, 0.0, 2.0]), e));
        let w = 1.0 / (1.5 - e);
        // At x1: 2 + (-1 + e) w = 2 - 0.393469 / 0.893469 = 1.559616.
        let at_x1 = gp.predict(&[0.0; 3]);
        assert!(close(at_x1, 2.0 + (e - 1.0) * w));
        assert!((at_x1 - 1.559616).abs() < 1e-6);
        assert!(close(gp.predict(&[0.0, 0.0, 2.0]), 4.0 - at_x1));
        // Midway the two kernel values are equal and cancel: mu.
        assert!(close(gp.predict(&[0.0, 0.0, 1.0]), 2.0));
        // Far away: mu.
        assert!(close(gp.predict(&[100.0, 0.0, 0.0]), 2.0));
        // One length scale off x1 on the first axis: k = (e^{-1/2}, e^{-1/2 - 1/2}).
        let p = gp.predict(&[1.0, 0.0, 0.0]);
        assert!(close(p, 2.0 + (-e + (-1.0f64).exp()) * w));
    }

    #[test]
    fn gp_keeps_most_recent_support_points() {
        let mut gp = GpRegressor::new(GpConfig {
            max_support: 3,
            ..unit_gp(0.1).cfg
        })
        .unwrap();
        for i in 0..10 {
            gp.add([i as f64 * 100.0, 0.0, 0.0], i as f64);
        }
        assert_eq!(gp.len(), 3);
        // Points 7, 8, 9 are far apart: mu = 8, each point's own value is shrunk towards
        // mu by 1 / (1 + noise): at x = 900, 8 + 1 / 1.1.
        assert!(close(gp.predict(&[900.0, 0.0, 0.0]), 8.0 + 1.0 / 1.1));
        // Point 0 has been evicted: at x = 0 the prediction is mu.
        assert!(close(gp.predict(&[0.0, 0.0, 0.0]), 8.0));
    }

    #[test]
    fn gp_bounded_cost_with_duplicate_points() {
        // 500 identical inputs: the kernel matrix is singular without the noise term.
        let mut gp = GpRegressor::new(GpConfig::default()).unwrap();
        for i in 0..500 {
            gp.add([0.5, 0.5, 1.0], (i % 2) as f64);
        }
        assert_eq!(gp.len(), 200);
        assert!((gp.predict(&[0.5, 0.5, 1.0]) - 0.5).abs() < 1e-6);
    }

    fn cfg_with(f: impl FnOnce(&mut ControllerConfig)) -> ValidControllerConfig {
        let mut c = ControllerConfig::default();
        f(&mut c);
        c.validate().unwrap()
    }

    #[test]
    fn phases_switch_exactly_at_eta1_and_eta2() {
        // Paper settings; epsilon 0 so the greedy phase is deterministic.
        let mut c = QController::new(cfg_with(|c| c.epsilon = 0.0));
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let s = state(0.6, 0.5, 1.0);
        let mut got = Vec::new();
        for n in 1..=33u64 {
            assert_eq!(c.next_phase(), c.phase_of(n));
            let a = c.decide(&s, &mut rng);
            assert_eq!(c.steps(), n);
            // Reward Merge only, so that greedy differs from the round robin at n = 31.
            let learned = c.learn(
                if a == Some(AdaptAction::Merge) {
                    1.0
                } else {
                    0.0
                },
                &s,
            );
            assert_eq!(learned.is_some(), a.is_some());
            got.push(a);
        }
        use AdaptAction::*;
        assert!(got[..5].iter().all(|a| a.is_none()), "n <= eta1 = 5");
        assert_eq!(got[5..8], [Some(Pool), Some(Increment), Some(Merge)]);
        assert_eq!(
            got[27..30],
            [Some(Increment), Some(Merge), Some(Pool)],
            "n = 28..30"
        );
        let seeded: Vec<_> = got[5..30].iter().map(|a| a.unwrap()).collect();
        assert_eq!(seeded.len(), 25);
        assert_eq!(seeded.iter().filter(|&&a| a == Pool).count(), 9);
        // n = 31 would be Increment in the round robin; greedy picks Merge.
        assert_eq!(got[30..33], [Some(Merge), Some(Merge), Some(Merge)]);
        assert_eq!(c.phase_of(5), Phase::Warmup);
        assert_eq!(c.phase_of(6), Phase::Seeding);
        assert_eq!(c.phase_of(30), Phase::Seeding);
        assert_eq!(c.phase_of(31), Phase::Greedy);
        assert_eq!(c.support_sizes(), [9, 8, 11]);
    }

    #[test]
    fn q_update_matches_hand_computation() {
        // eta1 = eta2 = 0: greedy from step 1; epsilon 0; alpha 0.5, gamma 0.9.
        let cfg = cfg_with(|c| {
            c.eta1 = 0;
            c.eta2 = 0;
            c.epsilon = 0.0;
        });
        let noise = cfg.gp.noise_variance;
        let mut c = QController::new(cfg);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        // States far apart (in length scales): the GP treats them as independent.
        let (s0, s1, s2) = (
            state(0.0, 0.0, 1.0),
            state(5.0, 0.0, 1.0),
            state(10.0, 0.0, 1.0),
        );
        assert_eq!(c.q_values(&s0), [0.0; 3]);
        // Step 1: all Q = 0, tie -> Pool. Q(s0, Pool) = 0.5 * 0 + 0.5 (1 + 0.9 * 0) = 0.5.
        assert_eq!(c.decide(&s0, &mut rng), Some(AdaptAction::Pool));
        assert!(close(c.learn(1.0, &s1).unwrap(), 0.5));
        // One point: the Pool GP is 0.5 everywhere.
        assert!(close(c.q_values(&s1)[0], 0.5));
        assert_eq!(c.q_values(&s1)[1..], [0.0, 0.0]);
        // Step 2: greedy Pool. Q(s1, Pool) = 0.5, max Q(s2) = 0.5:
        // 0.5 * 0.5 + 0.5 (0.2 + 0.9 * 0.5) = 0.25 + 0.325 = 0.575.
        assert_eq!(c.decide(&s1, &mut rng), Some(AdaptAction::Pool));
        assert!(close(c.learn(0.2, &s2).unwrap(), 0.575));
        // Two independent points (0.5, 0.575): mu = 0.5375, each shrunk towards mu by
        // signal / (signal + noise) = 1 / 1.05.
        let mu = 0.5375;
        assert!(close(c.q_values(&s0)[0], mu - 0.0375 / (1.0 + noise)));
        assert!(close(c.q_values(&s1)[0], mu + 0.0375 / (1.0 + noise)));
        // learn without a pending decision does nothing.
        assert_eq!(c.learn(1.0, &s0), None);
        // A non-finite reward is dropped.
        c.decide(&s0, &mut rng);
        assert_eq!(c.learn(f64::NAN, &s1), None);
        assert_eq!(c.support_sizes(), [2, 0, 0]);
    }

    #[test]
    fn epsilon_greedy_explores_at_two_thirds_epsilon() {
        let cfg = cfg_with(|c| {
            c.eta1 = 0;
            c.eta2 = 0;
            c.epsilon = 0.1;
        });
        let mut c = QController::new(cfg);
        let s = state(0.5, 0.5, 1.0);
        // Make Increment clearly greedy.
        c.q[1].add(s.to_array(), 3.0);
        assert_eq!(c.greedy(&s), AdaptAction::Increment);
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut counts = [0usize; 3];
        let n = 10_000;
        for _ in 0..n {
            counts[c.decide(&s, &mut rng).unwrap().index()] += 1;
        }
        // A random pick is uniform over all 3, so it is non-greedy with probability
        // epsilon * 2/3 = 0.0667 (binomial sd 0.0025 over 10000).
        let non_greedy = (counts[0] + counts[2]) as f64 / n as f64;
        assert!((non_greedy - 0.1 * 2.0 / 3.0).abs() < 0.01, "{counts:?}");
        for k in [0, 2] {
            let f = counts[k] as f64 / n as f64;
            assert!((f - 0.1 / 3.0).abs() < 0.01, "{counts:?}");
        }
        // epsilon = 0 never explores, epsilon = 1 is uniform.
        let mut g = QController::new(cfg_with(|c| {
            c.eta1 = 0;
            c.eta2 = 0;
            c.epsilon = 0.0;
        }));
        g.q[2].add(s.to_array(), 1.0);
        assert!((0..1000).all(|_| g.decide(&s, &mut rng) == Some(AdaptAction::Merge)));
        let mut u = QController::new(cfg_with(|c| {
            c.eta1 = 0;
            c.eta2 = 0;
            c.epsilon = 1.0;
        }));
        u.q[2].add(s.to_array(), 1.0);
        let merges = (0..3000)
            .filter(|_| u.decide(&s, &mut rng) == Some(AdaptAction::Merge))
            .count();
        assert!((900..=1100).contains(&merges), "{merges}");
    }

    #[test]
    fn decisions_are_reproducible_from_the_seed() {
        let run = |seed| {
            let mut c = QController::new(cfg_with(|c| c.epsilon = 0.5));
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..80)
                .map(|i| {
                    let s = state(0.5, 0.5 - i as f64 * 0.005, 1.0 + i as f64 * 0.01);
                    let a = c.decide(&s, &mut rng);
                    c.learn(0.1 * (i % 3) as f64, &s);
                    a
                })
                .collect::<Vec<_>>()
        };
        assert_eq!(run(1), run(1));
        assert_ne!(run(1), run(2));
    }

    #[test]
    fn config_validation_rejects_each_bad_field() {
        assert!(ControllerConfig::default().validate().is_ok());
        let bad = |f: fn(&mut ControllerConfig), field: &str| {
            let mut c = ControllerConfig::default();
            f(&mut c);
            let err = c.validate().unwrap_err();
            assert_eq!(err.field, field, "{err}");
            assert!(err.to_string().contains(field));
        };
        bad(|c| c.eta1 = 31, "eta1");
        bad(|c| c.epsilon = -0.1, "epsilon");
        bad(|c| c.epsilon = 1.5, "epsilon");
        bad(|c| c.epsilon = f64::NAN, "epsilon");
        bad(|c| c.alpha = 0.0, "alpha");
        bad(|c| c.alpha = 1.01, "alpha");
        bad(|c| c.gamma = 1.0, "gamma");
        bad(|c| c.gamma = -0.5, "gamma");
        bad(|c| c.m = 0, "m");
        bad(|c| c.u = f64::INFINITY, "u");
        bad(|c| c.v1 = 11.0, "v1");
        bad(|c| c.v2 = f64::NAN, "v1");
        bad(|c| c.penalty_scale = -1.0, "penalty_scale");
        bad(|c| c.size_cost = -0.5, "size_cost");
        bad(|c| c.size_cost = f64::NAN, "size_cost");
        bad(|c| c.gp.length_scales[2] = 0.0, "gp.length_scales");
        bad(|c| c.gp.signal_variance = 0.0, "gp.signal_variance");
        bad(|c| c.gp.noise_variance = 0.0, "gp.noise_variance");
        bad(|c| c.gp.max_support = 0, "gp.max_support");
        // Boundaries that are allowed.
        let ok = |f: fn(&mut ControllerConfig)| {
            let mut c = ControllerConfig::default();
            f(&mut c);
            c.validate().unwrap();
        };
        ok(|c| c.eta1 = c.eta2);
        ok(|c| c.epsilon = 1.0);
        ok(|c| c.alpha = 1.0);
        ok(|c| c.gamma = 0.0);
        ok(|c| c.v2 = f64::INFINITY);
        let e = ControllerConfig {
            gamma: 1.0,
            ..Default::default()
        }
        .validate()
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid controller config: gamma = 1, expected a value in [0, 1)"
        );
    }

    fn probe_state() -> State {
        state(0.5, 0.5, 1.0)
    }

    #[test]
    fn serde_round_trip_and_validation_on_load() {
        let mut c = QController::new(ValidControllerConfig::default());
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for i in 0..40 {
            let s = state(0.5, 0.4 + 0.01 * i as f64, 1.0);
            c.decide(&s, &mut rng);
            c.learn(0.3, &s);
        }
        // Step 41 is decided but not yet learned when the checkpoint is taken.
        c.decide(&probe_state(), &mut rng);
        let json = serde_json::to_string(&c).unwrap();
        let back: QController = serde_json::from_str(&json).unwrap();
        // serde_json may round a float by one ulp, so compare Q up to rounding.
        assert_eq!(back.steps(), 41);
        assert_eq!(back.support_sizes(), c.support_sizes());
        assert_eq!(back.config(), c.config());
        for probe in [state(0.5, 0.6, 1.0), state(0.5, 0.45, 1.0)] {
            let (a, b) = (back.q_values(&probe), c.q_values(&probe));
            assert!((0..3).all(|k| (a[k] - b[k]).abs() < 1e-9), "{a:?} {b:?}");
        }
        // The pending decision survives too: learning after the reload works.
        assert!(back.clone().learn(0.1, &probe_state()).is_some());
        // A config that fails validation is refused on load.
        let cfg_json = r#"{"eta1": 40, "eta2": 30}"#;
        let err = serde_json::from_str::<ValidControllerConfig>(cfg_json).unwrap_err();
        assert!(err.to_string().contains("eta1"), "{err}");
        let partial: ValidControllerConfig = serde_json::from_str(r#"{"epsilon": 0.2}"#).unwrap();
        assert_eq!(partial.epsilon, 0.2);
        assert_eq!(partial.eta2, 30);
        assert!(serde_json::from_str::<ControllerConfig>(r#"{"epsilom": 0.2}"#).is_err());
    }
}
