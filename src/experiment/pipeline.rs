//! The whole experiment as `radae-nav experiment` runs it: check the world and the start,
//! run every model for every seed, summarise, and write the files; or one shard's runs
//! ([`run_shard`]) and the merge of the shards ([`merge`]).

use super::config::{ExperimentConfig, ExperimentConfigError};
use super::results::{summarize, Results, RunResult};
use super::shard::Shard;
use super::{output, runner};
use std::path::{Path, PathBuf};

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

/// Loads and checks the world of `cfg`, with its start.
fn load_world(cfg: &ExperimentConfig) -> Result<crate::sim::World, String> {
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
    Ok(world)
}

/// The experiment's results from its runs (in [`runner::specs`]' order), summarised.
fn results(cfg: &ExperimentConfig, world: &crate::sim::World, runs: Vec<RunResult>) -> Results {
    let summary = summarize(&runs, cfg.episodes);
    Results {
        world: world.name().to_string(),
        start: cfg.start,
        episodes: cfg.episodes,
        nav: cfg.nav,
        method: cfg.method,
        tuning: cfg.tuning,
        learners: learner_settings(cfg),
        runs,
        summary,
    }
}

/// Writes results.json, episodes.csv and the figures drawn from all runs into `out`.
fn write(out: &Path, res: &Results, world: &crate::sim::World) -> Result<(), String> {
    output::write_all(out, res)
        .and_then(|()| output::write_trajectories(out, res, world))
        .map_err(|e| format!("writing {}: {e}", out.display()))
}

/// Runs the experiment and writes its files into `out`.
pub fn run(cfg: &ExperimentConfig, out: &Path, progress: bool) -> Result<Results, String> {
    let world = load_world(cfg)?;
    let runs = runner::run_all(cfg, &world, Some(out), progress)?;
    let res = results(cfg, &world, runs);
    write(out, &res, &world)?;
    Ok(res)
}

/// Runs `shard`'s share of the experiment ([`super::shard`]) and writes a partial output
/// directory `out`: its runs, to be assembled by [`merge`]. Returns them and the number of
/// runs of the whole experiment.
pub fn run_shard(
    cfg: &ExperimentConfig,
    shard: Shard,
    out: &Path,
    progress: bool,
) -> Result<(Vec<RunResult>, usize), String> {
    let world = load_world(cfg)?;
    let total = cfg.models.len() * cfg.seeds.len();
    let runs = runner::run_share(cfg, &world, Some(out), progress, Some(shard))?;
    super::shard::write_part(out, cfg, &world, shard, total, &runs)?;
    Ok((runs, total))
}

/// `radae-nav merge OUT PART...`: assembles the shards' partial directories into the
/// files of the whole experiment in `out`, as [`run`] writes them.
pub fn merge(out: &Path, parts: &[PathBuf]) -> Result<Results, String> {
    let a = super::shard::assemble(parts)?;
    let res = results(&a.config, &a.world, a.runs);
    write(out, &res, &a.world)?;
    super::shard::copy_run_files(parts, out)
        .map_err(|e| format!("copying the runs' figures into {}: {e}", out.display()))?;
    Ok(res)
}
