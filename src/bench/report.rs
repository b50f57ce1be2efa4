//! What `radae-nav bench` runs and the figures it reports.

use super::learning::{episode, sgd_step};
use super::peak::fma_peak_gflops;
use super::sweeps::{sweeps, Sweeps};
use crate::checked::Validate;
use crate::learn::config::{LearnerConfig, ModelKind};
use crate::learn::model::Model;
use crate::method::Method;
use serde::Serialize;
use std::collections::BTreeMap;

/// What to run.
#[derive(Debug, Clone)]
pub struct BenchOptions {
    /// Timed SGD steps (the median is reported).
    pub steps: usize,
    /// Timed episodes per model.
    pub episodes: usize,
    /// Untimed episodes before timing.
    pub warmup_episodes: usize,
    /// Decision images per episode.
    pub images_per_episode: usize,
    /// Timings of each W_1 sweep (0: no sweeps).
    pub sweep_reps: usize,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            steps: 400,
            episodes: 24,
            warmup_episodes: 6,
            images_per_episode: 20,
            sweep_reps: 300,
        }
    }
}

/// The benchmark's figures.
///
/// - `sgd_step_ms`: median of one combined-objective SGD step (L_disc + lambda L_gen,
///   update of every layer and the head) on a batch of 5 through 7424-64-48-32 with 3
///   heads, single thread.
/// - `episode_ms`: median of one episode's learning work at the paper's settings, per
///   model: train on the episode's decision images (`images_per_episode`, in batches of
///   5), one adaptation or Pool step, and the prediction of every head on the latest
///   batch, on synthetic images with random labels. Each model first runs
///   `warmup_episodes` = eta1 + 1 untimed episodes (the pools fill, the warm-up
///   pretraining is over), then `episodes` = 24 timed ones: episodes 7..30, RA-DAE's
///   seeding phase, where its controllers take Pool, Increment and Merge in turn on every
///   layer, so each action is timed equally often and the sizes stay near the paper's
///   initial ones. `radae3_dense`: RA-DAE with `--method dense`'s training settings
///   ([`crate::method`]), every head labelled at every episode.
/// - Rates: FLOPs are those of the products (2 per multiply-add; element-wise work such
///   as the sigmoids and cross-entropies is not counted), counted as they run; the
///   episode's rate is its FLOPs over its thread CPU time. `peak_gflops` is this core's
///   AVX2 FMA peak, measured in the same run ([`super::fma_peak_gflops`]); the shares
///   are rates over it.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Median ms of one episode's learning work: `radae1`, `radae3`, `radae3_dense`,
    /// `radae3_1pass` (one SGD step per batch instead of the default 5), `sdae3`, `lr`.
    pub episode_ms: BTreeMap<String, f64>,
    /// The same, in thread CPU time: on a shared machine the wall clock also counts the
    /// time other processes held the core.
    pub episode_cpu_ms: BTreeMap<String, f64>,
    /// GFLOP/s of each model's episodes (products' FLOPs over thread CPU time).
    pub episode_gflops: BTreeMap<String, f64>,
    /// `episode_gflops` over `peak_gflops`.
    pub episode_fraction_of_peak: BTreeMap<String, f64>,
    /// Mean FLOPs of one timed episode's products.
    pub episode_flops: BTreeMap<String, f64>,
    /// Hidden layer sizes of each model at the end of its timed episodes.
    pub final_sizes: BTreeMap<String, Vec<usize>>,
    /// Median ms of one combined-objective SGD step, batch 5, 7424-64-48-32, 3 heads.
    pub sgd_step_ms: f64,
    /// The same, in thread CPU time.
    pub sgd_step_cpu_ms: f64,
    /// FLOPs of that step's GEMMs, counted (those of [`super::combined_step_flops`]
    /// but the head's 640, which are loops).
    pub sgd_step_flops: f64,
    /// GFLOP/s reached by the step (over its CPU time).
    pub sgd_step_gflops: f64,
    /// This core's AVX2 FMA peak, GFLOP/s, measured in this run (None without AVX2).
    pub peak_gflops: Option<f64>,
    /// `sgd_step_gflops / peak_gflops`.
    pub fraction_of_peak: Option<f64>,
    /// The nominal peak from `/proc/cpuinfo`'s `cpu MHz` x 32 FLOP per cycle (two
    /// 8-lane FMA pipes), for comparison with the measured one (None if unknown).
    pub nominal_peak_gflops: Option<f64>,
    /// The four W_1 sweeps of one step, each alone, for 64 and 79 rows (the bench's
    /// RA-DAE grows its bottom layer to about 79 neurons).
    pub w1_sweeps: Vec<Sweeps>,
    /// Threads used (the GEMM is single-threaded).
    pub threads: usize,
    /// Decision images per timed episode.
    pub images_per_episode: usize,
    /// `radae3` / the paper's 497 ms per episode (Table 1, i7-4500U).
    pub radae3_vs_paper: f64,
    /// `sdae3 / radae3` (the paper: about 2).
    pub sdae3_over_radae3: f64,
}

fn cpu_mhz() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/cpuinfo").ok()?;
    s.lines()
        .find(|l| l.starts_with("cpu MHz"))?
        .split(':')
        .nth(1)?
        .trim()
        .parse()
        .ok()
}

/// The models the bench times, by name, and whether each is labelled densely.
fn models() -> Vec<(&'static str, Model, bool)> {
    // The defaults train each batch `iterations` = 5 times (the authors' setting); the
    // `_1pass` entry is the same model with one step per batch, the cost of the bare
    // algorithm.
    let single_pass = {
        let mut p = LearnerConfig::radae(3);
        p.iterations = 1;
        Model::new(p.with_seed(1).validate().expect("valid"))
    };
    let dense = Model::new(
        Method::Dense
            .learner_params(ModelKind::Radae, 3, &Default::default())
            .with_seed(1)
            .validate()
            .expect("the dense preset is valid"),
    );
    // The paper's depths, always within the layer bound.
    let paper = |m: Result<Model, _>| m.expect("1 or 3 layers are valid");
    vec![
        ("radae1", paper(Model::radae(1, 1)), false),
        ("radae3", paper(Model::radae(3, 1)), false),
        ("radae3_1pass", single_pass, false),
        ("radae3_dense", dense, true),
        ("sdae3", paper(Model::sdae(3, 1)), false),
        ("lr", Model::lr(1), false),
    ]
}

/// Runs every figure of the benchmark.
pub fn run(opts: &BenchOptions) -> BenchReport {
    let peak = fma_peak_gflops();
    let step = sgd_step(opts.steps);
    let gflops = step.flops / (step.cpu_ms * 1e-3) / 1e9;
    let share = |g: f64| peak.map(|p| g / p);
    let mut by_model: [BTreeMap<String, f64>; 5] = Default::default();
    let mut sizes = BTreeMap::new();
    let plan = (opts.warmup_episodes, opts.episodes, opts.images_per_episode);
    for (name, model, dense) in models() {
        let e = episode(model, plan, dense);
        let figures = [e.wall_ms, e.cpu_ms, e.gflops, e.flops];
        for (map, v) in by_model.iter_mut().zip(figures) {
            map.insert(name.to_string(), v);
        }
        if let Some(s) = share(e.gflops) {
            by_model[4].insert(name.to_string(), s);
        }
        sizes.insert(name.to_string(), e.sizes);
    }
    let w1_sweeps = match opts.sweep_reps {
        0 => Vec::new(),
        r => vec![sweeps(64, r), sweeps(79, r)],
    };
    let [episode_ms, episode_cpu_ms, episode_gflops, episode_flops, episode_fraction_of_peak] =
        by_model;
    let (r3, s3) = (episode_ms["radae3"], episode_ms["sdae3"]);
    BenchReport {
        episode_ms,
        episode_cpu_ms,
        episode_gflops,
        episode_fraction_of_peak,
        episode_flops,
        final_sizes: sizes,
        sgd_step_ms: step.wall_ms,
        sgd_step_cpu_ms: step.cpu_ms,
        sgd_step_flops: step.flops,
        sgd_step_gflops: gflops,
        peak_gflops: peak,
        fraction_of_peak: share(gflops),
        nominal_peak_gflops: cpu_mhz().map(|mhz| mhz * 1e-3 * 32.0),
        w1_sweeps,
        threads: 1,
        images_per_episode: opts.images_per_episode,
        radae3_vs_paper: r3 / 497.0,
        sdae3_over_radae3: s3 / r3,
    }
}
