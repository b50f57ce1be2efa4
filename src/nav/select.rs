//! Choosing the next move from the heads' probabilities (eq. 5, as the authors implemented
//! it; docs/ALGORITHM.md section 5).

use crate::action::{Action, NUM_ACTIONS};
use crate::checked::Validate;
use rand::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Thresholds of eq. 5.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SelectionConfig {
    /// mu1: a move is a candidate when its p_k is above this (paper: 0.45).
    pub mu1: f32,
    /// mu2: when every candidate is above this, pick among them at random (paper: 0.95).
    pub mu2: f32,
}

impl Default for SelectionConfig {
    fn default() -> Self {
        SelectionConfig {
            mu1: 0.45,
            mu2: 0.95,
        }
    }
}

/// Why a [`SelectionConfig`] was rejected.
#[derive(Debug, Error, PartialEq)]
pub enum SelectionConfigError {
    /// A threshold outside [0, 1] or not a number.
    #[error("{name} = {value} must be a probability in [0, 1]")]
    NotAProbability {
        /// Field name.
        name: &'static str,
        /// Value given.
        value: f32,
    },
    /// mu1 above mu2.
    #[error("mu1 = {mu1} must not exceed mu2 = {mu2}")]
    Order {
        /// mu1 given.
        mu1: f32,
        /// mu2 given.
        mu2: f32,
    },
}

/// A [`SelectionConfig`] that passed validation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionSelector {
    cfg: SelectionConfig,
}

/// How eq. 5 reached its choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SelectionRule {
    /// No move above mu1: uniform random over all moves.
    RandomAll,
    /// Exactly one move above mu1.
    Single,
    /// Several candidates, all above mu2: uniform random among them.
    RandomConfident,
    /// Several candidates: the one with the smallest p_k (still probably safe, least sure).
    LeastConfident,
    /// The first move of a run (Algorithm 1: S).
    First,
    /// [`SelectionMode::Greedy`]: the candidate with the largest p_k.
    MostConfident,
}

/// How the next move is chosen among the candidates above mu1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum SelectionMode {
    /// Eq. 5 as the authors implemented it: the least confident candidate (exploration
    /// among moves that are probably safe), random among them when all are above mu2.
    #[default]
    Eq5,
    /// Eq. 5 with its last branch turned round: the most confident candidate instead of
    /// the least (exploitation). Candidates all above mu2 are still drawn at random: taking
    /// the largest of three near-certain heads would repeat the same turn in open space and
    /// close a loop (measured: 3 of 5 indoor seeds circled in 8 cells).
    Greedy,
}

impl SelectionMode {
    /// The name on the command line and in results.json: `eq5` or `greedy`.
    pub fn name(self) -> &'static str {
        match self {
            SelectionMode::Eq5 => "eq5",
            SelectionMode::Greedy => "greedy",
        }
    }
}

impl std::str::FromStr for SelectionMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "eq5" => Ok(SelectionMode::Eq5),
            "greedy" => Ok(SelectionMode::Greedy),
            _ => Err(format!("unknown selection {s:?} (expected eq5 or greedy)")),
        }
    }
}

impl Validate for SelectionConfig {
    type Valid = ActionSelector;
    type Error = SelectionConfigError;

    /// Validates the thresholds: both in [0, 1], mu1 not above mu2.
    fn validate(self) -> Result<ActionSelector, SelectionConfigError> {
        for (name, value) in [("mu1", self.mu1), ("mu2", self.mu2)] {
            if !(0.0..=1.0).contains(&value) {
                return Err(SelectionConfigError::NotAProbability { name, value });
            }
        }
        if self.mu1 > self.mu2 {
            return Err(SelectionConfigError::Order {
                mu1: self.mu1,
                mu2: self.mu2,
            });
        }
        Ok(ActionSelector { cfg: self })
    }
}

impl ActionSelector {
    /// The thresholds in use.
    pub fn config(&self) -> SelectionConfig {
        self.cfg
    }

    /// Eq. 5: the next move given p_k for every move.
    ///
    /// ```
    /// use radae_nav::checked::Validate;
    /// use radae_nav::nav::select::{SelectionConfig, SelectionRule};
    /// use radae_nav::Action;
    /// use rand::SeedableRng;
    /// let sel = SelectionConfig::default().validate().unwrap();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// // L and S are candidates, S is the least sure of them.
    /// let (a, rule) = sel.select([0.9, 0.6, 0.1], &mut rng);
    /// assert_eq!((a, rule), (Action::Straight, SelectionRule::LeastConfident));
    /// ```
    pub fn select<R: Rng + ?Sized>(
        &self,
        p: [f32; NUM_ACTIONS],
        rng: &mut R,
    ) -> (Action, SelectionRule) {
        self.select_with(SelectionMode::Eq5, p, rng)
    }

    /// Whether any move is a candidate (p_k above mu1). Without one, eq. 5 draws a move
    /// at random and the navigation loop may escape instead ([`crate::nav::NavConfig`]).
    pub fn has_candidate(&self, p: [f32; NUM_ACTIONS]) -> bool {
        p.iter().any(|&x| x > self.cfg.mu1)
    }

    /// The next move by `mode`: eq. 5, or the most confident candidate. Both draw
    /// uniformly when no move is above mu1.
    ///
    /// ```
    /// use radae_nav::checked::Validate;
    /// use radae_nav::nav::select::{SelectionConfig, SelectionMode, SelectionRule};
    /// use radae_nav::Action;
    /// use rand::SeedableRng;
    /// let sel = SelectionConfig::default().validate().unwrap();
    /// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    /// let (a, rule) = sel.select_with(SelectionMode::Greedy, [0.9, 0.6, 0.1], &mut rng);
    /// assert_eq!((a, rule), (Action::Left, SelectionRule::MostConfident));
    /// ```
    pub fn select_with<R: Rng + ?Sized>(
        &self,
        mode: SelectionMode,
        p: [f32; NUM_ACTIONS],
        rng: &mut R,
    ) -> (Action, SelectionRule) {
        // NaN compares false, so a NaN head is never a candidate.
        let cand: Vec<Action> = Action::ALL
            .into_iter()
            .filter(|a| p[a.index()] > self.cfg.mu1)
            .collect();
        let all_sure = cand.iter().all(|a| p[a.index()] > self.cfg.mu2);
        if mode == SelectionMode::Greedy && cand.len() > 1 && !all_sure {
            let best = cand
                .into_iter()
                .max_by(|a, b| p[a.index()].total_cmp(&p[b.index()]))
                .expect("at least two candidates");
            return (best, SelectionRule::MostConfident);
        }
        match cand.len() {
            0 => (
                Action::ALL[rng.random_range(0..NUM_ACTIONS)],
                SelectionRule::RandomAll,
            ),
            1 => (cand[0], SelectionRule::Single),
            _ if all_sure => (
                cand[rng.random_range(0..cand.len())],
                SelectionRule::RandomConfident,
            ),
            _ => {
                let best = cand
                    .into_iter()
                    .min_by(|a, b| p[a.index()].total_cmp(&p[b.index()]))
                    .expect("at least two candidates");
                (best, SelectionRule::LeastConfident)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn sel() -> ActionSelector {
        SelectionConfig::default().validate().unwrap()
    }

    #[test]
    fn every_branch_of_eq5() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let s = sel();
        assert_eq!(
            s.select([0.1, 0.46, 0.2], &mut rng),
            (Action::Straight, SelectionRule::Single)
        );
        // Exactly mu1 is not a candidate (strictly above).
        assert_eq!(s.select([0.45, 0.2, 0.5], &mut rng).0, Action::Right);
        assert_eq!(
            s.select([0.7, 0.9, 0.5], &mut rng),
            (Action::Right, SelectionRule::LeastConfident)
        );
        let (a, r) = s.select([0.99, 0.2, 0.97], &mut rng);
        assert_eq!(r, SelectionRule::RandomConfident);
        assert!(a == Action::Left || a == Action::Right);
        assert_eq!(
            s.select([0.1, 0.2, 0.3], &mut rng).1,
            SelectionRule::RandomAll
        );
        assert_eq!(
            s.select([f32::NAN, 0.2, 0.3], &mut rng).1,
            SelectionRule::RandomAll
        );
    }

    #[test]
    fn greedy_takes_the_most_confident_candidate() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let s = sel();
        let g = SelectionMode::Greedy;
        assert_eq!(
            s.select_with(g, [0.7, 0.9, 0.5], &mut rng),
            (Action::Straight, SelectionRule::MostConfident)
        );
        // All above mu2: a draw among them, as eq. 5.
        assert_eq!(
            s.select_with(g, [0.99, 0.2, 0.97], &mut rng).1,
            SelectionRule::RandomConfident
        );
        assert_eq!(
            s.select_with(g, [0.99, 0.2, 0.9], &mut rng),
            (Action::Left, SelectionRule::MostConfident)
        );
        // One candidate and none: the same branches as eq. 5.
        assert_eq!(
            s.select_with(g, [0.1, 0.46, 0.2], &mut rng),
            (Action::Straight, SelectionRule::Single)
        );
        assert_eq!(
            s.select_with(g, [0.1, 0.2, f32::NAN], &mut rng).1,
            SelectionRule::RandomAll
        );
        assert!(!s.has_candidate([0.45, 0.1, f32::NAN]));
        assert!(s.has_candidate([0.45, 0.46, 0.1]));
        assert_eq!("greedy".parse::<SelectionMode>(), Ok(g));
        assert!("best".parse::<SelectionMode>().is_err());
    }

    #[test]
    fn random_branches_are_uniform() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let s = sel();
        let mut all = [0usize; 3];
        let mut conf = [0usize; 3];
        for _ in 0..30_000 {
            all[s.select([0.0; 3], &mut rng).0.index()] += 1;
            conf[s.select([0.99, 0.2, 0.99], &mut rng).0.index()] += 1;
        }
        for c in all {
            assert!((c as f64 / 30_000.0 - 1.0 / 3.0).abs() < 0.015, "{all:?}");
        }
        assert_eq!(conf[1], 0);
        assert!((conf[0] as f64 / 30_000.0 - 0.5).abs() < 0.015, "{conf:?}");
    }

    #[test]
    fn bad_thresholds_rejected() {
        assert_eq!(
            SelectionConfig { mu1: 0.9, mu2: 0.5 }.validate(),
            Err(SelectionConfigError::Order { mu1: 0.9, mu2: 0.5 })
        );
        assert!(matches!(
            SelectionConfig {
                mu1: -0.1,
                mu2: 0.5
            }
            .validate(),
            Err(SelectionConfigError::NotAProbability { name: "mu1", .. })
        ));
        assert!(SelectionConfig {
            mu1: f32::NAN,
            mu2: 0.5
        }
        .validate()
        .is_err());
    }
}
