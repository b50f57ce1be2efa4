//! The Q-learning controller of one hidden layer and its phases (section 4).

use super::config::ValidControllerConfig;
use super::gp::GpRegressor;
use super::mdp::{AdaptAction, State};
use rand::Rng;
use serde::{Deserialize, Serialize};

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
    pub(super) q: [GpRegressor; 3],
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
