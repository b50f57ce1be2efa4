//! The experiment's settings, validated once before anything runs.

use crate::checked::Validate;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// What drives the robot in one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
pub enum Policy {
    /// RA-DAE (section 4).
    Radae,
    /// Stacked denoising autoencoder of fixed size, with a pooling step (section 5).
    Sdae,
    /// Logistic regression on the pixels, one head per move (section 5).
    Lr,
    /// Reference: uniformly random moves (an upper bound on collisions).
    Random,
    /// Reference: a move that ground truth says is free, when there is one (a lower bound).
    Oracle,
}

impl Policy {
    /// The name used on the command line and in results.json.
    pub fn name(self) -> &'static str {
        match self {
            Policy::Radae => "radae",
            Policy::Sdae => "sdae",
            Policy::Lr => "lr",
            Policy::Random => "random",
            Policy::Oracle => "oracle",
        }
    }

    /// Whether the model has hidden layers (its runs depend on `--layers`).
    pub fn has_hidden_layers(self) -> bool {
        matches!(self, Policy::Radae | Policy::Sdae)
    }

    /// Whether the policy learns (RA-DAE, SDAE, LR), as opposed to a reference policy.
    pub fn has_learner(self) -> bool {
        self.learner().is_some()
    }

    /// The learner this policy runs, `None` for the reference policies.
    pub fn learner(self) -> Option<crate::learn::config::ModelKind> {
        use crate::learn::config::ModelKind as L;
        match self {
            Policy::Radae => Some(L::Radae),
            Policy::Sdae => Some(L::Sdae),
            Policy::Lr => Some(L::Lr),
            Policy::Random | Policy::Oracle => None,
        }
    }
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Policy {
    type Err = ExperimentConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "radae" | "ra-dae" => Ok(Policy::Radae),
            "sdae" => Ok(Policy::Sdae),
            "lr" => Ok(Policy::Lr),
            "random" => Ok(Policy::Random),
            "oracle" => Ok(Policy::Oracle),
            other => Err(ExperimentConfigError::UnknownModel(other.to_string())),
        }
    }
}

/// Why an experiment configuration was rejected.
#[derive(Debug, Error, PartialEq)]
pub enum ExperimentConfigError {
    /// A model name that is not one of radae, sdae, lr, random, oracle.
    #[error("unknown model {0:?}: expected radae, sdae, lr, random or oracle")]
    UnknownModel(String),
    /// No model given.
    #[error("no model to run: give at least one of radae, sdae, lr, random, oracle")]
    NoModels,
    /// No seed given.
    #[error("no seed given")]
    NoSeeds,
    /// Too few episodes to form one window of 25.
    #[error("--episodes {0}: need at least 25 (one metrics window)")]
    TooFewEpisodes(usize),
    /// Unsupported depth.
    #[error("--layers {0}: RA-DAE and SDAE are defined for 1 or 3 hidden layers")]
    BadLayers(usize),
    /// Start location not in the world.
    #[error("--start {start}: world {world:?} has start locations 1..={count}")]
    BadStart {
        /// The world.
        world: String,
        /// Requested start.
        start: usize,
        /// Starts available.
        count: usize,
    },
    /// World not found / unreadable.
    #[error("world {0}")]
    World(String),
    /// Navigation settings out of range (eq. 5's thresholds).
    #[error("navigation settings: {0}")]
    Nav(String),
    /// `--record` names a run the experiment does not make, or is malformed.
    #[error("--record {0}")]
    BadRecord(String),
}

/// Which run to record as an MCAP bag (`--record MODEL[:SEED]`, see
/// [`super::recording`]).
///
/// ```
/// use radae_nav::experiment::config::{Policy, RecordRun};
/// let r: RecordRun = "radae:3".parse().unwrap();
/// assert_eq!((r.model, r.seed), (Policy::Radae, Some(3)));
/// assert!("radae:x".parse::<RecordRun>().is_err());
/// ```
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordRun {
    /// The policy of the run.
    pub model: Policy,
    /// Its seed; `None`: the experiment's first seed.
    pub seed: Option<u64>,
    /// Record only this many episodes from the start (`None`: all).
    pub episodes: Option<usize>,
}

impl FromStr for RecordRun {
    type Err = ExperimentConfigError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (m, seed) = match s.split_once(':') {
            Some((m, seed)) => {
                let seed = seed.trim().parse::<u64>().map_err(|_| {
                    ExperimentConfigError::BadRecord(format!(
                        "{s:?}: the seed after ':' is not a number"
                    ))
                })?;
                (m, Some(seed))
            }
            None => (s, None),
        };
        Ok(RecordRun {
            model: m.parse()?,
            seed,
            episodes: None,
        })
    }
}

impl RecordRun {
    /// The bag's directory name: `bag_<model>_seed<seed>`.
    pub fn dir_name(&self, seed: u64) -> String {
        format!("bag_{}_seed{seed}", self.model.name())
    }
}

/// The experiment's settings as given.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExperimentConfig {
    /// Built-in world name or path of a map file.
    pub world: String,
    /// Start location, 1-based.
    pub start: usize,
    /// Models to run.
    pub models: Vec<Policy>,
    /// Hidden layers of RA-DAE and SDAE (1 or 3).
    pub layers: usize,
    /// Episodes per run (paper: 500).
    pub episodes: usize,
    /// One run per model per seed.
    pub seeds: Vec<u64>,
    /// Worker threads (runs are independent).
    pub jobs: usize,
    /// The run to record as an MCAP bag, if any.
    pub record: Option<RecordRun>,
    /// The method every learner and the loop run ([`crate::method`]).
    #[serde(default = "crate::method::Method::paper")]
    pub method: crate::method::Method,
    /// Training settings overriding the method's.
    #[serde(default)]
    pub tuning: crate::method::Tuning,
    /// The navigation loop's settings (eq. 5's thresholds, batch size, recovery turns).
    pub nav: crate::nav::NavConfig,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            world: "indoor".into(),
            start: 1,
            models: vec![
                Policy::Radae,
                Policy::Sdae,
                Policy::Lr,
                Policy::Random,
                Policy::Oracle,
            ],
            layers: 3,
            episodes: 500,
            seeds: vec![1, 2, 3, 4, 5],
            jobs: 2,
            record: None,
            method: crate::method::Method::Dense,
            tuning: crate::method::Tuning::default(),
            nav: crate::method::Method::Dense.nav(),
        }
    }
}

/// Parses a comma-separated model list.
pub fn parse_models(s: &str) -> Result<Vec<Policy>, ExperimentConfigError> {
    let mut v = Vec::new();
    for part in s.split(',').filter(|p| !p.trim().is_empty()) {
        let m: Policy = part.parse()?;
        if !v.contains(&m) {
            v.push(m);
        }
    }
    if v.is_empty() {
        return Err(ExperimentConfigError::NoModels);
    }
    Ok(v)
}

impl ExperimentConfig {
    /// Checks everything that does not need the world loaded.
    pub fn check_basic(&self) -> Result<(), ExperimentConfigError> {
        if self.models.is_empty() {
            return Err(ExperimentConfigError::NoModels);
        }
        if self.seeds.is_empty() {
            return Err(ExperimentConfigError::NoSeeds);
        }
        if self.episodes < crate::nav::metrics::WINDOW {
            return Err(ExperimentConfigError::TooFewEpisodes(self.episodes));
        }
        if self.layers != 1 && self.layers != 3 {
            return Err(ExperimentConfigError::BadLayers(self.layers));
        }
        self.nav
            .validate()
            .map_err(|e| ExperimentConfigError::Nav(e.to_string()))?;
        if let Some(r) = &self.record {
            if !self.models.contains(&r.model) {
                return Err(ExperimentConfigError::BadRecord(format!(
                    "{}: not among --models",
                    r.model
                )));
            }
            if let Some(seed) = r.seed.filter(|s| !self.seeds.contains(s)) {
                return Err(ExperimentConfigError::BadRecord(format!(
                    "seed {seed}: not among --seeds"
                )));
            }
            if r.episodes == Some(0) {
                return Err(ExperimentConfigError::BadRecord(
                    "--record-episodes 0: nothing to record".into(),
                ));
            }
        }
        Ok(())
    }

    /// The (model, seed) of the recorded run, if one is asked for.
    pub fn recorded_run(&self) -> Option<(Policy, u64)> {
        let r = self.record.as_ref()?;
        Some((r.model, r.seed.or_else(|| self.seeds.first().copied())?))
    }
}

impl Validate for ExperimentConfig {
    /// The configuration itself: the world is loaded and checked by the run, not here.
    type Valid = ExperimentConfig;
    type Error = ExperimentConfigError;

    /// [`ExperimentConfig::check_basic`]: everything that does not need the world loaded.
    fn validate(self) -> Result<ExperimentConfig, ExperimentConfigError> {
        self.check_basic()?;
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_check() {
        assert_eq!(
            parse_models("radae, lr,radae").unwrap(),
            vec![Policy::Radae, Policy::Lr]
        );
        assert_eq!(
            parse_models("radae,cnn"),
            Err(ExperimentConfigError::UnknownModel("cnn".into()))
        );
        assert_eq!(parse_models(" , "), Err(ExperimentConfigError::NoModels));
        let mut c = ExperimentConfig::default();
        assert!(c.check_basic().is_ok());
        assert!(c.clone().validate().is_ok());
        c.layers = 2;
        assert_eq!(c.check_basic(), Err(ExperimentConfigError::BadLayers(2)));
        c.layers = 1;
        c.episodes = 10;
        assert_eq!(
            c.check_basic(),
            Err(ExperimentConfigError::TooFewEpisodes(10))
        );
    }

    #[test]
    fn the_recorded_run_must_be_one_of_the_experiment() {
        let mut c = ExperimentConfig {
            models: vec![Policy::Radae, Policy::Lr],
            seeds: vec![4, 5],
            ..Default::default()
        };
        c.record = Some("lr".parse().unwrap());
        assert!(c.check_basic().is_ok());
        assert_eq!(c.recorded_run(), Some((Policy::Lr, 4)), "the first seed");
        c.record = Some("lr:5".parse().unwrap());
        assert_eq!(c.recorded_run(), Some((Policy::Lr, 5)));
        c.record = Some("lr:6".parse().unwrap());
        assert!(
            matches!(c.check_basic(), Err(ExperimentConfigError::BadRecord(m)) if m.contains("seed 6"))
        );
        c.record = Some("sdae:4".parse().unwrap());
        assert!(
            matches!(c.check_basic(), Err(ExperimentConfigError::BadRecord(m)) if m.contains("sdae"))
        );
        assert_eq!(
            "cnn:1".parse::<RecordRun>(),
            Err(ExperimentConfigError::UnknownModel("cnn".into()))
        );
    }
}
