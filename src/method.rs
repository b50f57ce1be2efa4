//! Named presets of the whole method: the navigation loop's settings and the learners'
//! training settings together, so the experiment and the nodes run the same thing by name
//! (`--method`, node parameter `method`). Single settings override a preset ([`Tuning`],
//! the loop's own flags).
//!
//! | | `paper` | `dense` |
//! |---|---|---|
//! | labels (Algorithm 1) | the move taken, by its bump | also L, S, R by the laser's corridor test ([`crate::safety::corridor`]) |
//! | no head above mu1 | eq. 5's random move | an escape: half a turn in place |
//! | selection | eq. 5 (least confident candidate) | the most confident candidate |
//! | training | the paper's rates and lambda | the settings of [`Method::tuning`] (README, "Training settings") |

use crate::learn::config::{LearnerConfig, ModelKind, PoolSource};
use crate::nav::select::SelectionMode;
use crate::nav::{NavConfig, Supervision};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A named preset.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The paper's method as we read it (docs/ALGORITHM.md sections 1-8): the reference
    /// row of every table, `--method paper`.
    Paper,
    /// Dense laser self-supervision, escape from traps, greedy selection, and training
    /// settings that let the features learn: the default of the experiment, `replay`, the
    /// nodes and the launch files, since it is the one that learns (docs/ALGORITHM.md
    /// section 9).
    #[default]
    Dense,
}

impl Method {
    /// [`Method::Paper`], the method of files written before the method was recorded
    /// (results.json, experiment settings): serde's default for a missing `method`.
    pub fn paper() -> Method {
        Method::Paper
    }

    /// The name on the command line, in results.json and in node parameters.
    pub fn name(self) -> &'static str {
        match self {
            Method::Paper => "paper",
            Method::Dense => "dense",
        }
    }

    /// The navigation loop of this method (eq. 5's thresholds, batch size and trap rule
    /// are the paper's in both).
    pub fn nav(self) -> NavConfig {
        match self {
            Method::Paper => NavConfig::default(),
            Method::Dense => NavConfig {
                supervision: Supervision::Laser,
                escape: true,
                selection_mode: SelectionMode::Greedy,
                ..NavConfig::default()
            },
        }
    }

    /// The training settings this method applies on top of `kind`'s paper settings.
    pub fn tuning(self, kind: ModelKind) -> Tuning {
        match self {
            Method::Paper => Tuning::default(),
            Method::Dense => {
                let learning_rate = match kind {
                    ModelKind::Radae => Some(DENSE_RATE_RADAE),
                    ModelKind::Sdae => Some(DENSE_RATE_SDAE),
                    ModelKind::Lr => Some(DENSE_RATE_LR),
                };
                Tuning {
                    learning_rate,
                    lambda: Some(DENSE_LAMBDA),
                    denoise_steps: Some(DENSE_DENOISE_STEPS),
                    v2: Some(DENSE_V2),
                    size_cost: Some(DENSE_SIZE_COST),
                    replay_steps: Some(DENSE_REPLAY_STEPS),
                    replay_rate: Some(DENSE_REPLAY_RATE),
                    ..Tuning::default()
                }
            }
        }
    }

    /// `kind`'s hyperparameters with `layers` hidden layers under this method, then
    /// `overrides` on top (the command line's single settings).
    pub fn learner_params(
        self,
        kind: ModelKind,
        layers: usize,
        overrides: &Tuning,
    ) -> LearnerConfig {
        let mut p = match kind {
            ModelKind::Radae => LearnerConfig::radae(layers),
            ModelKind::Sdae => LearnerConfig::sdae(layers),
            ModelKind::Lr => LearnerConfig::lr(),
        };
        self.tuning(kind).apply(&mut p);
        overrides.apply(&mut p);
        p
    }
}

/// `dense`'s RA-DAE learning rate (grid search: README, "Training settings").
pub const DENSE_RATE_RADAE: f32 = 0.05;
/// `dense`'s SDAE learning rate.
pub const DENSE_RATE_SDAE: f32 = 0.05;
/// `dense`'s LR learning rate.
pub const DENSE_RATE_LR: f32 = 0.001;
/// `dense`'s lambda: L_gen is a sum over the d = 7424 pixels, so lambda = 1/d puts the
/// reconstruction term on a per-pixel scale, comparable with L_disc.
pub const DENSE_LAMBDA: f32 = 1.0 / crate::preprocess::INPUT_DIM as f32;
/// `dense`'s layer-wise denoising steps per new batch: 0, since one step per layer cost
/// AUC (0.71 to 0.67) and L_NW (16.9 to 20.9 %) at 500 episodes (README, "Training settings").
pub const DENSE_DENOISE_STEPS: usize = 0;
/// `dense`'s V2 (eq. 4): growth past twice the initial size is penalised, so Increment
/// pays for size instead of running every layer to its cap.
pub const DENSE_V2: f64 = 2.0;
/// `dense`'s cost of size in the controller's reward, per unit of nu: from a grid
/// {0, 1, 2, 3, 4, 6} (README, "Training settings"), the value at which no layer reached the
/// 160 cap in 5 seeds while L_NW stayed within the seeds' spread.
pub const DENSE_SIZE_COST: f64 = 6.0;

/// `dense`'s replay steps per episode (RA-DAE and SDAE; LR keeps no pool): minibatches of
/// single images from B_r. From a grid of steps {2, 4, 6}, rates {0.5, 1.0}, iterations
/// {1, 5} (README, "Replay of single images"): AUC 0.72 to 0.77, L_NW 16.9 to 13.8 %.
pub const DENSE_REPLAY_STEPS: usize = 2;
/// `dense`'s learning rate of the replay steps: a minibatch of 32 images drawn from the
/// whole run averages its gradient over views far apart, so it takes a larger step than
/// a batch of one move's 5 consecutive frames (0.05) without following the latest data.
pub const DENSE_REPLAY_RATE: f32 = 0.5;

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "paper" => Ok(Method::Paper),
            "dense" => Ok(Method::Dense),
            other => Err(format!(
                "unknown method {other:?} (expected paper or dense)"
            )),
        }
    }
}

/// Training settings that override a model's paper settings where given; also the
/// experiment's command-line flags (`--learning-rate`, ...), flattened into its arguments.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct Tuning {
    /// SGD learning rate.
    #[arg(long, help = "SGD learning rate of every learner")]
    pub learning_rate: Option<f32>,
    /// Weight of L_gen in the combined objective.
    #[arg(
        long,
        help = "Weight of L_gen (a sum over the pixels) in the combined objective"
    )]
    pub lambda: Option<f32>,
    /// Layer-wise denoising steps per new batch ([`LearnerConfig::denoise_steps`]).
    #[arg(long, help = "Layer-wise denoising steps per new batch")]
    pub denoise_steps: Option<usize>,
    /// V2 of eq. 4's size penalty (RA-DAE's controller).
    #[arg(
        long,
        help = "V2 of eq. 4: RA-DAE's layers past V2 x their initial size are penalised"
    )]
    pub v2: Option<f64>,
    /// The controller's cost of size per unit of nu ([`crate::learn::controller::ControllerConfig::size_cost`]).
    #[arg(
        long,
        help = "RA-DAE's controller: reward lost per unit of nu an action adds (Merge earns it back; 0 in the paper)"
    )]
    pub size_cost: Option<f64>,
    /// Combined steps on each new batch ([`LearnerConfig::iterations`]).
    #[arg(long, help = "Combined-objective steps on each new batch")]
    pub iterations: Option<usize>,
    /// Batches one Pool step trains on ([`LearnerConfig::pool_batches`]).
    #[arg(
        long,
        help = "Batches of the pool each Pool step (and SDAE's step) trains on"
    )]
    pub pool_batches: Option<usize>,
    /// The pool Pool samples ([`LearnerConfig::pool_source`]).
    #[arg(
        long,
        value_enum,
        help = "The pool Pool samples: ft (B_ft, eq. 6) or r (B_r, every recent batch)"
    )]
    pub pool_source: Option<PoolSource>,
    /// Batches of fine-tuning after Increment or Merge ([`LearnerConfig::finetune_batches`]).
    #[arg(long, help = "Batches of fine-tuning after Increment or Merge")]
    pub finetune_batches: Option<usize>,
    /// Replay steps per episode ([`LearnerConfig::replay_steps`]).
    #[arg(
        long,
        help = "Replay steps per episode on minibatches of single images drawn from B_r (0 in the paper)"
    )]
    pub replay_steps: Option<usize>,
    /// Learning rate of the replay steps ([`LearnerConfig::replay_rate`]).
    #[arg(
        long,
        help = "Learning rate of the replay steps (default: the learning rate)"
    )]
    pub replay_rate: Option<f32>,
    /// Images per replay minibatch ([`LearnerConfig::replay_images`]).
    #[arg(long, help = "Images per replay minibatch (default 32)")]
    pub replay_images: Option<usize>,
    /// Factor on the model's initial hidden-layer sizes ([`LearnerConfig::hidden`]; RA-DAE
    /// and SDAE), rounded; a layer left with no neuron is refused by validation. 4 gives
    /// RA-DAE 256/192/128, about SDAE's size.
    #[arg(
        long,
        help = "Factor on RA-DAE's and SDAE's initial hidden-layer sizes (4: RA-DAE starts at 256/192/128, SDAE's size; 1 in both methods)"
    )]
    pub hidden_scale: Option<f32>,
    /// RA-DAE's cap on a layer's size, which Increment does not pass
    /// ([`LearnerConfig::max_layer`]; 160).
    #[arg(
        long,
        help = "RA-DAE's cap on a layer's size, which Increment does not pass (default 160)"
    )]
    pub max_layer: Option<usize>,
}

impl Tuning {
    /// Sets the given fields of `p`. LR has no hidden layers, so lambda, denoising and V2
    /// do not apply to it.
    pub fn apply(&self, p: &mut LearnerConfig) {
        if let Some(v) = self.learning_rate {
            p.learning_rate = v;
        }
        if let Some(v) = self.iterations {
            p.iterations = v;
        }
        if let Some(v) = self.pool_batches {
            p.pool_batches = v;
        }
        if let Some(v) = self.pool_source {
            p.pool_source = v;
        }
        if let Some(v) = self.finetune_batches {
            p.finetune_batches = v;
        }
        if p.kind == ModelKind::Lr {
            return;
        }
        // LR keeps no pool, so it has nothing to replay.
        if let Some(v) = self.replay_steps {
            p.replay_steps = v;
        }
        if let Some(v) = self.replay_rate {
            p.replay_rate = Some(v);
        }
        if let Some(v) = self.replay_images {
            p.replay_images = v;
        }
        if let Some(f) = self.hidden_scale {
            // A non-positive or NaN factor gives 0-neuron layers, which validation names.
            for h in &mut p.hidden {
                *h = (*h as f32 * f).round().max(0.0) as usize;
            }
        }
        if let Some(v) = self.max_layer {
            p.max_layer = v;
        }
        if let Some(v) = self.lambda {
            p.lambda = v;
        }
        if let Some(v) = self.denoise_steps {
            p.denoise_steps = v;
        }
        if let Some(v) = self.v2 {
            p.controller.v2 = v;
        }
        if let Some(v) = self.size_cost {
            p.controller.size_cost = v;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checked::Validate;

    #[test]
    fn presets_and_overrides() {
        let paper = Method::Paper.learner_params(ModelKind::Radae, 3, &Tuning::default());
        assert_eq!(paper, LearnerConfig::radae(3));
        assert_eq!(Method::Paper.nav(), NavConfig::default());
        let dense = Method::Dense.learner_params(ModelKind::Radae, 3, &Tuning::default());
        assert_eq!(dense.learning_rate, DENSE_RATE_RADAE);
        assert_eq!(dense.lambda, DENSE_LAMBDA);
        assert_eq!(dense.denoise_steps, DENSE_DENOISE_STEPS);
        assert_eq!(dense.controller.v2, DENSE_V2);
        assert_eq!(dense.controller.size_cost, DENSE_SIZE_COST);
        assert_eq!(paper.controller.size_cost, 0.0);
        assert_eq!(
            (dense.replay_steps, dense.replay_rate),
            (DENSE_REPLAY_STEPS, Some(DENSE_REPLAY_RATE))
        );
        assert_eq!((paper.replay_steps, paper.replay_rate), (0, None));
        let sdae = Method::Dense.learner_params(ModelKind::Sdae, 3, &Tuning::default());
        assert_eq!(sdae.replay_steps, DENSE_REPLAY_STEPS);
        let lr = Method::Dense.learner_params(ModelKind::Lr, 3, &Tuning::default());
        assert_eq!(lr.replay_steps, 0);
        let nav = Method::Dense.nav();
        assert_eq!(
            (nav.supervision, nav.escape, nav.selection_mode),
            (Supervision::Laser, true, SelectionMode::Greedy)
        );
        // A single setting overrides the preset; LR ignores the autoencoder's settings.
        let o = Tuning {
            learning_rate: Some(0.02),
            lambda: Some(0.0),
            ..Tuning::default()
        };
        let p = Method::Dense.learner_params(ModelKind::Radae, 1, &o);
        assert_eq!((p.learning_rate, p.lambda, p.hidden.len()), (0.02, 0.0, 1));
        let lr = Method::Dense.learner_params(ModelKind::Lr, 3, &o);
        assert_eq!(
            (lr.learning_rate, lr.lambda),
            (0.02, LearnerConfig::lr().lambda)
        );
        // The width: RA-DAE's 64/48/32 times 4 is 256/192/128; the cap is RA-DAE's own.
        let w = Tuning {
            hidden_scale: Some(4.0),
            max_layer: Some(320),
            ..Tuning::default()
        };
        let p = Method::Dense.learner_params(ModelKind::Radae, 3, &w);
        assert_eq!((p.hidden.clone(), p.max_layer), (vec![256, 192, 128], 320));
        let p = Method::Paper.learner_params(ModelKind::Sdae, 1, &w);
        assert_eq!(p.hidden, vec![1024]);
        let half = Tuning {
            hidden_scale: Some(0.5),
            ..Tuning::default()
        };
        let p = Method::Paper.learner_params(ModelKind::Radae, 3, &half);
        assert_eq!(p.hidden, vec![32, 24, 16]);
        // A factor that leaves no neuron is refused by name, not panicked on.
        let zero = Tuning {
            hidden_scale: Some(0.0),
            ..Tuning::default()
        };
        let p = Method::Dense.learner_params(ModelKind::Radae, 3, &zero);
        assert!(p.validate().is_err());
        assert_eq!("dense".parse(), Ok(Method::Dense));
        assert!("best".parse::<Method>().is_err());
    }
}

/// Single settings of the navigation loop over a method's ([`Method::nav`]), where given:
/// the experiment's command-line flags (`--supervision`, `--mu1`, ...), flattened into its
/// arguments, so the flags and the loop's fields are one list.
#[derive(Debug, Clone, Copy, PartialEq, Default, clap::Args)]
pub struct NavOverrides {
    /// What labels a decision ([`NavConfig::supervision`]).
    #[arg(
        long,
        value_enum,
        help = "What labels a decision: bump (the move taken only) or laser (every move)"
    )]
    pub supervision: Option<Supervision>,
    /// The escape when no head is above mu1 ([`NavConfig::escape`]).
    #[arg(
        long,
        help = "Escape with half a turn when no head is above mu1 (true/false)"
    )]
    pub escape: Option<bool>,
    /// Selection among the candidates ([`NavConfig::selection_mode`]).
    #[arg(
        long = "selection",
        value_enum,
        help = "Selection among the candidates: eq5 or greedy"
    )]
    pub selection_mode: Option<SelectionMode>,
    /// Bumps in a row before the recovery turn ([`NavConfig::trap_bumps`]).
    #[arg(
        long,
        help = "Bumps in a row after which the robot turns 180 degrees in place before deciding again (not in the paper; 0: never, retry for ever as Algorithm 1 would). Default 3"
    )]
    pub trap_bumps: Option<usize>,
    /// Eq. 5's mu1.
    #[arg(
        long,
        help = "Eq. 5's mu1: moves with p_k above it are candidates (default 0.45)"
    )]
    pub mu1: Option<f32>,
    /// Eq. 5's mu2.
    #[arg(
        long,
        help = "Eq. 5's mu2: above it every candidate counts as sure, and one is drawn at random (default 0.95)"
    )]
    pub mu2: Option<f32>,
}

impl NavOverrides {
    /// `method`'s loop with the given settings on top.
    pub fn apply(&self, method: Method) -> NavConfig {
        let mut nav = method.nav();
        nav.supervision = self.supervision.unwrap_or(nav.supervision);
        nav.selection_mode = self.selection_mode.unwrap_or(nav.selection_mode);
        nav.escape = self.escape.unwrap_or(nav.escape);
        nav.trap_bumps = self.trap_bumps.unwrap_or(nav.trap_bumps);
        nav.selection.mu1 = self.mu1.unwrap_or(nav.selection.mu1);
        nav.selection.mu2 = self.mu2.unwrap_or(nav.selection.mu2);
        nav
    }
}
