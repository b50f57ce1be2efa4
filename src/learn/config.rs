//! Hyperparameters of the three models, checked once into a [`ValidLearnerConfig`] before any
//! training starts (the "params / checked params" pattern of linfa).
//!
//! Defaults are the paper's (section 5): batch 5, corruption 0.15, sigmoid units,
//! learning rates RA-DAE 0.01, SDAE 0.05, LR 0.001, initial sizes 64/48/32 (RA-DAE) and
//! 256/196/128 (SDAE), Delta = 5, tau = 10000, m = 15, eta1 = 5, eta2 = 30.
//! Eq. 5's thresholds mu1, mu2 belong to the navigation loop ([`crate::nav::select`]).

use super::controller::{ControllerConfig, ValidControllerConfig};
use crate::checked::Validate;
use serde::{Deserialize, Serialize};
use std::ops::Deref;
use thiserror::Error;

/// The most hidden layers RA-DAE and SDAE take (the paper uses 1 or 3): a bound on the
/// memory and time a `layers` setting can ask for.
pub const MAX_LAYERS: usize = 6;

/// Images per batch (section 5: 5), the one default of both the learner's SGD batch
/// ([`LearnerConfig::batch_size`]) and the navigation loop's
/// ([`crate::nav::NavConfig::batch_size`]).
pub const BATCH_SIZE: usize = 5;

/// Which of the paper's three models a configuration describes (section 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum ModelKind {
    /// Reinforced Adaptive Denoising Autoencoder (section 4).
    Radae,
    /// Stacked denoising autoencoder of fixed size, with a Pool step like RA-DAE's.
    Sdae,
    /// Logistic regression on the pixels, one head per move.
    Lr,
}

impl ModelKind {
    /// The short name used on the command line and in reports: `radae`, `sdae`, `lr`.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Radae => "radae",
            ModelKind::Sdae => "sdae",
            ModelKind::Lr => "lr",
        }
    }
}

impl std::str::FromStr for ModelKind {
    type Err = String;
    /// `radae` (or `ra-dae`), `sdae`, `lr`, in any case: the names `--models` and the node
    /// parameter `model` take.
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "radae" | "ra-dae" => Ok(ModelKind::Radae),
            "sdae" => Ok(ModelKind::Sdae),
            "lr" => Ok(ModelKind::Lr),
            other => Err(format!(
                "unknown model {other:?} (expected radae, sdae or lr)"
            )),
        }
    }
}

impl std::fmt::Display for ModelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The pool a Pool step (and SDAE's step) samples its batches from.
///
/// serde keeps the names results.json has always had (`finetune`, `replay`); the command
/// line's are `ft` and `r`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PoolSource {
    /// B_ft (eq. 6): the episodes that bumped and the ones right after a bump; B_r while
    /// B_ft is empty. The paper's: with one label per episode, the bumps are the rare,
    /// informative data.
    #[default]
    #[value(name = "ft", alias = "b_ft")]
    FineTune,
    /// B_r: every recent batch. With every move labelled at every decision (laser
    /// supervision) every episode is informative, and B_ft would replay only the
    /// neighbourhoods of bumps.
    #[value(name = "r", alias = "b_r")]
    Replay,
}

impl PoolSource {
    /// The name on the command line and in results.json: `ft` or `r` (B_ft, B_r).
    pub fn name(self) -> &'static str {
        match self {
            PoolSource::FineTune => "ft",
            PoolSource::Replay => "r",
        }
    }
}

impl std::str::FromStr for PoolSource {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "ft" | "b_ft" => Ok(PoolSource::FineTune),
            "r" | "b_r" => Ok(PoolSource::Replay),
            o => Err(format!("unknown pool {o:?} (expected ft or r)")),
        }
    }
}

/// Unchecked hyperparameters. Build one with [`LearnerConfig::radae`],
/// [`LearnerConfig::sdae`] or [`LearnerConfig::lr`], adjust fields, then call
/// [`Validate::validate`].
///
/// ```
/// use radae_nav::checked::Validate;
/// use radae_nav::learn::config::LearnerConfig;
/// let cfg = LearnerConfig::radae(3).validate().unwrap();
/// assert_eq!(cfg.hidden, vec![64, 48, 32]);
/// let mut bad = LearnerConfig::radae(1);
/// bad.learning_rate = -0.1;
/// assert!(bad.validate().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnerConfig {
    /// The model these parameters are for.
    pub kind: ModelKind,
    /// Initial size of every hidden layer, bottom first (empty for LR).
    pub hidden: Vec<usize>,
    /// SGD learning rate (section 5: RA-DAE 0.01, SDAE 0.05, LR 0.001).
    pub learning_rate: f32,
    /// Images per SGD batch ([`BATCH_SIZE`]).
    pub batch_size: usize,
    /// Masking-noise probability: each input set to 0 (section 3.3: 0.15).
    pub corruption: f32,
    /// Weight of L_gen in the combined objective L_disc + lambda * L_gen (docs/ALGORITHM.md
    /// section 1). L_gen is the paper's sum over the d pixels, so lambda is small.
    pub lambda: f32,
    /// Neurons added by Increment and removed by Merge (section 4: Delta = 5).
    pub delta: usize,
    /// Merge never shrinks a layer below this size.
    pub min_layer: usize,
    /// Merge only averages pairs of neurons whose incoming weights have at least this
    /// cosine similarity (default 0.4); -1 merges the most similar pairs whatever they
    /// are. Without it, Merge averages distinct features and the controller can shrink a
    /// layer to `min_layer` within a few hundred episodes, leaving the heads blind. The
    /// authors used 0.94, which no pair reaches here (measured after 400 episodes: at most
    /// 0.05 in the first layer, whose 7424-wide rows barely leave their random start, and
    /// 0.4-0.52 in the upper ones), so Merge would never remove a neuron.
    #[serde(default = "default_merge_similarity")]
    pub merge_similarity: f32,
    /// Increment never grows a layer beyond this size (default 160: 2.5x RA-DAE's first
    /// layer, below SDAE's 256). It bounds memory and time: eq. 4 only penalises growth
    /// past V2 = 10x the initial size, which lets the controller Increment a layer to
    /// several hundred neurons within 500 episodes (measured: 64 -> 539), and RA-DAE would
    /// then cost more per episode than the SDAE it is meant to undercut (section 5).
    pub max_layer: usize,
    /// Capacity of B_r and B_ft in batches (section 5: tau = 10000).
    pub tau: usize,
    /// Batches of B_ft one Pool step trains on (the step budget).
    pub pool_batches: usize,
    /// The pool Pool samples: B_ft (eq. 6, the paper) or B_r.
    #[serde(default)]
    pub pool_source: PoolSource,
    /// Combined-objective steps on each of the episode's own batches (default and authors: 5
    /// iterations per batch). One step at batch size 5 and the paper's rates moves the
    /// heads too little for a policy to form before eq. 5 settles on one move.
    #[serde(default = "one")]
    pub iterations: usize,
    /// Replay steps after each episode's own batches (not in the paper: 0 there): combined
    /// steps on minibatches of [`LearnerConfig::replay_images`] images drawn one by one from
    /// B_r, each with its own labels ([`crate::learn::pools::ReplayPool::sample_images`]).
    /// An episode's batches are consecutive frames of one move; SGD on them alone follows
    /// the latest data, while i.i.d. minibatches approach the shuffled training a network
    /// on this data needs (README, "Replay of single images").
    #[serde(default)]
    pub replay_steps: usize,
    /// Images per replay minibatch.
    #[serde(default = "default_replay_images")]
    pub replay_images: usize,
    /// Learning rate of the replay steps; `None`: [`LearnerConfig::learning_rate`].
    #[serde(default)]
    pub replay_rate: Option<f32>,
    /// Layer-wise denoising steps (masking noise at `corruption`, every hidden layer, bottom
    /// up) on each of the episode's own batches, beside the combined steps. The combined
    /// objective trains on clean input (see [`crate::learn::network::Network::combined_step`]),
    /// so without these the encoder's generative training sees masking noise only during
    /// warm-up and Increment. Default 0 (the paper's settings as we read them).
    #[serde(default)]
    pub denoise_steps: usize,
    /// Batches of hard B_r examples Increment trains its new neurons on.
    pub increment_batches: usize,
    /// Batches of B_r screened by Increment for above-median reconstruction error.
    pub increment_candidates: usize,
    /// Batches of fine-tuning (combined objective) after Increment or Merge.
    pub finetune_batches: usize,
    /// Batches of B_r for layer-wise greedy pretraining per layer while n <= eta1.
    pub pretrain_batches: usize,
    /// The adaptation controller (section 4): eta1, eta2, epsilon, the EMA window m, the
    /// reward's U/V1/V2, the Q approximator. eta1 also sets SDAE's warm-up.
    pub controller: ControllerConfig,
    /// Seed of every random choice (initial weights, noise, sampling, exploration).
    pub seed: u64,
}

impl LearnerConfig {
    fn base(kind: ModelKind, hidden: Vec<usize>, learning_rate: f32) -> Self {
        LearnerConfig {
            kind,
            hidden,
            learning_rate,
            batch_size: BATCH_SIZE,
            corruption: 0.15,
            lambda: 0.01,
            delta: 5,
            min_layer: 10,
            merge_similarity: default_merge_similarity(),
            max_layer: 160,
            tau: 10_000,
            pool_batches: 2,
            pool_source: PoolSource::FineTune,
            iterations: 5,
            replay_steps: 0,
            replay_images: default_replay_images(),
            replay_rate: None,
            denoise_steps: 0,
            increment_batches: 2,
            increment_candidates: 4,
            finetune_batches: 1,
            pretrain_batches: 1,
            controller: ControllerConfig::default(),
            seed: 0,
        }
    }

    /// RA-DAE with 1 (64) or 3 (64/48/32) hidden layers, learning rate 0.01 (section 5;
    /// Table 1). Other depths repeat the last size.
    pub fn radae(layers: usize) -> Self {
        Self::base(ModelKind::Radae, sizes(&[64, 48, 32], layers), 0.01)
    }

    /// SDAE with 1 (256) or 3 (256/196/128) hidden layers, learning rate 0.05 (section 5).
    pub fn sdae(layers: usize) -> Self {
        Self::base(ModelKind::Sdae, sizes(&[256, 196, 128], layers), 0.05)
    }

    /// Logistic regression on the pixels, learning rate 0.001 (section 5). No masking
    /// noise: denoising belongs to the autoencoders' generative training.
    pub fn lr() -> Self {
        let mut p = Self::base(ModelKind::Lr, vec![], 0.001);
        p.corruption = 0.0;
        p
    }

    /// Same parameters with another seed.
    pub fn with_seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }
}

impl Validate for LearnerConfig {
    type Valid = ValidLearnerConfig;
    type Error = LearnerConfigError;

    /// Validates every field; the error names the first offending one.
    fn validate(self) -> Result<ValidLearnerConfig, LearnerConfigError> {
        use LearnerConfigError::*;
        if self.kind != ModelKind::Lr && !(1..=MAX_LAYERS).contains(&self.hidden.len()) {
            return Err(Layers(self.hidden.len()));
        }
        match self.kind {
            ModelKind::Lr if !self.hidden.is_empty() => return Err(LrHasHidden),
            _ => {}
        }
        if let Some(l) = self.hidden.iter().position(|&h| h == 0) {
            return Err(ZeroLayer(l));
        }
        for (name, v) in [
            ("learning_rate", self.learning_rate),
            ("lambda", self.lambda),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(NotNonNegative(name, v));
            }
        }
        if let Some(v) = self.replay_rate {
            if !v.is_finite() || v <= 0.0 {
                return Err(NotPositive("replay_rate", v));
            }
        }
        if !(-1.0..=1.0).contains(&self.merge_similarity) || self.merge_similarity.is_nan() {
            return Err(NotCosine("merge_similarity", self.merge_similarity));
        }
        if self.learning_rate == 0.0 {
            return Err(NotPositive("learning_rate", 0.0));
        }
        for (name, v) in [("corruption", self.corruption)] {
            if !(0.0..=1.0).contains(&v) || v.is_nan() {
                return Err(NotProbability(name, v));
            }
        }
        for (name, v) in [
            ("batch_size", self.batch_size),
            ("tau", self.tau),
            ("iterations", self.iterations),
            ("replay_images", self.replay_images),
        ] {
            if v == 0 {
                return Err(ZeroSize(name));
            }
        }
        if self.kind == ModelKind::Radae {
            if self.delta == 0 {
                return Err(ZeroSize("delta"));
            }
            if self.min_layer == 0 {
                return Err(ZeroSize("min_layer"));
            }
            if self.min_layer > self.max_layer {
                return Err(MinAboveMax(self.min_layer, self.max_layer));
            }
            if let Some(l) = self
                .hidden
                .iter()
                .position(|&h| h < self.min_layer || h > self.max_layer)
            {
                return Err(LayerOutOfRange(
                    l,
                    self.hidden[l],
                    self.min_layer,
                    self.max_layer,
                ));
            }
        }
        let controller = self
            .controller
            .clone()
            .validate()
            .map_err(|e| Controller(e.to_string()))?;
        Ok(ValidLearnerConfig(self, controller))
    }
}

fn default_replay_images() -> usize {
    32
}

fn default_merge_similarity() -> f32 {
    0.4
}

fn one() -> usize {
    1
}

fn sizes(base: &[usize], layers: usize) -> Vec<usize> {
    (0..layers).map(|i| base[i.min(base.len() - 1)]).collect()
}

/// Hyperparameters that passed [`Validate::validate`]; read them through `Deref`.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidLearnerConfig(LearnerConfig, ValidControllerConfig);

impl Deref for ValidLearnerConfig {
    type Target = LearnerConfig;
    fn deref(&self) -> &LearnerConfig {
        &self.0
    }
}

impl ValidLearnerConfig {
    /// The parameters, to adjust and check again.
    pub fn into_params(self) -> LearnerConfig {
        self.0
    }

    /// The validated controller settings.
    pub fn controller_config(&self) -> &ValidControllerConfig {
        &self.1
    }
}

/// Why a configuration was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LearnerConfigError {
    /// A size that must be at least 1 is 0.
    #[error("{0} must be at least 1")]
    ZeroSize(&'static str),
    /// A hidden layer has no neurons.
    #[error("hidden layer {0} has size 0")]
    ZeroLayer(usize),
    /// RA-DAE and SDAE take 1 to [`MAX_LAYERS`] hidden layers.
    #[error("layers = {0}: RA-DAE and SDAE take 1 to {max} hidden layers (the paper's: 1 or 3)", max = MAX_LAYERS)]
    Layers(usize),
    /// Logistic regression has no hidden layer.
    #[error("logistic regression takes no hidden layers")]
    LrHasHidden,
    /// A rate or weight is negative or not finite.
    #[error("{0} must be a finite number >= 0, got {1}")]
    NotNonNegative(&'static str, f32),
    /// A rate is zero.
    #[error("{0} must be > 0, got {1}")]
    NotPositive(&'static str, f32),
    /// A probability outside [0, 1].
    #[error("{0} must be in [0, 1], got {1}")]
    NotProbability(&'static str, f32),
    /// A cosine-similarity threshold outside [-1, 1].
    #[error("{0} must be a cosine similarity in [-1, 1], got {1}")]
    NotCosine(&'static str, f32),
    /// The Merge floor exceeds the Increment ceiling.
    #[error("min_layer ({0}) must not exceed max_layer ({1})")]
    MinAboveMax(usize, usize),
    /// An initial layer size outside [min_layer, max_layer].
    #[error("hidden layer {0} starts at {1} neurons, outside [{2}, {3}]")]
    LayerOutOfRange(usize, usize, usize, usize),
    /// The controller settings were rejected.
    #[error("controller: {0}")]
    Controller(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_paper_sized() {
        assert_eq!(LearnerConfig::radae(1).validate().unwrap().hidden, vec![64]);
        assert_eq!(
            LearnerConfig::sdae(3).validate().unwrap().hidden,
            vec![256, 196, 128]
        );
        let lr = LearnerConfig::lr().validate().unwrap();
        assert!(lr.hidden.is_empty());
        assert_eq!(lr.learning_rate, 0.001);
    }

    #[test]
    fn invalid_configs_are_rejected_with_the_field_named() {
        let mut p = LearnerConfig::radae(3);
        p.hidden[1] = 0;
        assert_eq!(p.validate(), Err(LearnerConfigError::ZeroLayer(1)));
        let mut p = LearnerConfig::sdae(1);
        p.learning_rate = -0.05;
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("learning_rate"), "{e}");
        let mut p = LearnerConfig::radae(1);
        p.corruption = 1.5;
        assert!(p.validate().is_err());
        let mut p = LearnerConfig::radae(1);
        p.batch_size = 0;
        assert_eq!(
            p.validate(),
            Err(LearnerConfigError::ZeroSize("batch_size"))
        );
        let mut p = LearnerConfig::lr();
        p.hidden = vec![3];
        assert_eq!(p.validate(), Err(LearnerConfigError::LrHasHidden));
        let mut p = LearnerConfig::radae(1);
        p.lambda = f32::NAN;
        assert!(p.validate().is_err());
        let mut p = LearnerConfig::radae(1);
        p.controller.eta1 = 40;
        let e = p.validate().unwrap_err();
        assert!(e.to_string().contains("eta1"), "{e}");
    }

    #[test]
    fn layers_outside_one_to_six_are_refused_by_name() {
        for kind in [ModelKind::Radae, ModelKind::Sdae] {
            for layers in [0, MAX_LAYERS + 1] {
                let p = match kind {
                    ModelKind::Sdae => LearnerConfig::sdae(layers),
                    _ => LearnerConfig::radae(layers),
                };
                let e = p.validate().unwrap_err();
                assert_eq!(e, LearnerConfigError::Layers(layers));
                assert!(
                    e.to_string().starts_with(&format!("layers = {layers}:")),
                    "{e}"
                );
            }
            assert!(LearnerConfig::radae(MAX_LAYERS).validate().is_ok());
        }
    }
}
