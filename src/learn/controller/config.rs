//! The controller's settings (eqs. 1-4, the Gaussian process) and their check.

use crate::checked::Validate;
use serde::{Deserialize, Serialize};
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

pub(super) fn invalid(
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

impl Validate for GpConfig {
    /// The configuration itself, once [`GpConfig::check`] passed (a GP is built from it by
    /// [`ControllerConfig`]'s checked form).
    type Valid = GpConfig;
    type Error = ControllerConfigError;

    fn validate(self) -> Result<GpConfig, ControllerConfigError> {
        self.check()?;
        Ok(self)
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
    /// size_cost * (nu after - nu before) (see [`size_term`](super::size_term)). Not in
    /// the paper (0 there): eq. 4's band penalty falls on every action of a state alike,
    /// so it cannot tell Increment from Pool; this term does.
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
