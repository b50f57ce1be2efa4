//! The whole experiment as `radae-nav experiment` runs it: check the world and the start,
//! run every model for every seed, summarise, and write the files.

use super::config::{ExperimentConfig, ExperimentConfigError};
use super::results::{summarize, Results};
use super::{output, runner};
use std::path::Path;

/// The hyperparameters each learner of `cfg` ran with (its method's and the overrides),
/// for results.json: what "the preset's settings" were, in full.
fn learner_settings(cfg: &ExperimentConfig) -> Vec<(String, crate::learn::config::LearnerConfig)> {
    cfg.models
        .iter()
        .filter_map(|m| {
            let k = m.learner()?;
            Some((
                m.name().to_string(),
                cfg.method.learner_params(k, cfg.layers, &cfg.tuning),
            ))
        })
        .collect()
}

/// Runs the experiment and writes its files into `out`.
pub fn run(cfg: &ExperimentConfig, out: &Path, progress: bool) -> Result<Results, String> {
    cfg.check_basic().map_err(|e| e.to_string())?;
    let world = crate::sim::World::load(&cfg.world)
        .map_err(|e| ExperimentConfigError::World(e.to_string()).to_string())?;
    if cfg.start == 0 || cfg.start > world.num_starts() {
        return Err(ExperimentConfigError::BadStart {
            world: cfg.world.clone(),
            start: cfg.start,
            count: world.num_starts(),
        }
        .to_string());
    }
    let runs = runner::run_all(cfg, &world, Some(out), progress)?;
    let summary = summarize(&runs, cfg.episodes);
    let res = Results {
        world: world.name().to_string(),
        start: cfg.start,
        episodes: cfg.episodes,
        nav: cfg.nav,
        method: cfg.method,
        tuning: cfg.tuning,
        learners: learner_settings(cfg),
        runs,
        summary,
    };
    output::write_all(out, &res)
        .and_then(|()| output::write_trajectories(out, &res, &world))
        .map_err(|e| format!("writing {}: {e}", out.display()))?;
    Ok(res)
}
