//! `radae-nav bench`: the timings behind BENCHMARKS.md, as one JSON object.
//!
//! - `sgd_step_ms`: median of one combined-objective SGD step (L_disc + lambda L_gen,
//!   update of every layer and the head) on a batch of 5 through
//!   7424-64-48-32 with 3 heads, single thread.
//! - `episode_ms`: median of one episode's learning work at the paper's settings, per
//!   model: train on the episode's decision images (`images_per_episode`, in batches of
//!   5), one adaptation or Pool step, and the prediction of every head on the latest
//!   batch, on synthetic images with random labels. Each model first runs
//!   `warmup_episodes` = eta1 + 1 untimed episodes (the pools fill, the warm-up
//!   pretraining is over), then `episodes` = 24 timed ones: episodes 7..30, RA-DAE's
//!   seeding phase, where its controllers take Pool, Increment and Merge in turn on every
//!   layer, so each action is timed equally often and the sizes stay near the paper's
//!   initial ones (the cost of an episode grows with the layers, and later sizes depend
//!   on what the controller learned from the stream).
//! - `episode_ms["radae3_dense"]`: RA-DAE with `--method dense`'s training settings
//!   ([`crate::method`]), every head labelled at every episode (dense self-supervision).
//! - `sgd_step_flops`: the step's floating-point operation count (GEMMs, 2 per
//!   multiply-add; element-wise work excluded), `sgd_step_gflops` the rate reached, and
//!   `fraction_of_peak` against one core's nominal peak for the instructions the step's
//!   kernels use: `cpu MHz` x 32 f32 FLOP/cycle (two 8-lane AVX2 FMA units).

use super::config::LearnerConfig;
use super::model::Model;
use super::network::Network;
use super::Learner;
use crate::action::Action;
use crate::checked::Validate;
use crate::preprocess::{Observation, INPUT_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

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
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            steps: 400,
            episodes: 24,
            warmup_episodes: 6,
            images_per_episode: 20,
        }
    }
}

/// The benchmark's figures (see the module docs).
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// Median ms of one episode's learning work: `radae1`, `radae3`, `radae3_dense`, `radae3_1pass` (one
    /// SGD step per batch instead of the default 5), `sdae3`, `lr`.
    pub episode_ms: BTreeMap<String, f64>,
    /// The same, in thread CPU time: on a shared machine the wall clock also counts the
    /// time other processes held the core.
    pub episode_cpu_ms: BTreeMap<String, f64>,
    /// Hidden layer sizes of each model at the end of its timed episodes.
    pub final_sizes: BTreeMap<String, Vec<usize>>,
    /// Median ms of one combined-objective SGD step, batch 5, 7424-64-48-32, 3 heads.
    pub sgd_step_ms: f64,
    /// The same, in thread CPU time.
    pub sgd_step_cpu_ms: f64,
    /// FLOPs of that step (GEMMs).
    pub sgd_step_flops: f64,
    /// GFLOP/s reached by the step.
    pub sgd_step_gflops: f64,
    /// Assumed single-core peak, GFLOP/s (None if the clock is unknown).
    pub peak_gflops: Option<f64>,
    /// `sgd_step_gflops / peak_gflops`.
    pub fraction_of_peak: Option<f64>,
    /// Threads used (the GEMM is single-threaded).
    pub threads: usize,
    /// Decision images per timed episode.
    pub images_per_episode: usize,
    /// `radae3` / the paper's 497 ms per episode (Table 1, i7-4500U).
    pub radae3_vs_paper: f64,
    /// `sdae3 / radae3` (the paper: about 2).
    pub sdae3_over_radae3: f64,
}

/// GEMM FLOPs of one combined step on `batch` images through `sizes` from `d` inputs:
/// per layer, encoder, decoder, decoder delta (W dZ'), encoder delta (W^T dZ, not for
/// the bottom layer) each 2 H In B, and the fused weight update 2 H In 2B; plus the head.
pub fn combined_step_flops(d: usize, sizes: &[usize], batch: usize) -> f64 {
    let mut inputs = d;
    let mut f = 0.0;
    for (l, &h) in sizes.iter().enumerate() {
        let hib = (h * inputs * batch) as f64;
        f += 2.0 * hib * if l == 0 { 5.0 } else { 6.0 };
        inputs = h;
    }
    f + 4.0 * (inputs * batch) as f64
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

fn random_image(rng: &mut ChaCha8Rng) -> Observation {
    // Smooth-ish random scenes: a random brightness gradient plus noise.
    let (a, b, c) = (
        rng.random_range(0.0..255.0f32),
        rng.random_range(-1.0..1.0f32),
        rng.random_range(-1.0..1.0f32),
    );
    let px = (0..INPUT_DIM)
        .map(|i| {
            let (x, y) = ((i % 128) as f32, (i / 128) as f32);
            (a + b * x + c * y * 2.0 + rng.random_range(-20.0..20.0f32)).clamp(0.0, 255.0) as u8
        })
        .collect();
    Observation::from_pixels(px).expect("INPUT_DIM pixels")
}

/// CPU time of the calling thread, ms.
fn thread_cpu_ms() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: a valid clock id and a valid pointer to a timespec.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    ts.tv_sec as f64 * 1e3 + ts.tv_nsec as f64 * 1e-6
}

/// Median wall and CPU ms of one combined SGD step through 7424-64-48-32 (batch 5, 3
/// heads).
pub fn sgd_step_ms(steps: usize) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut net = Network::new(INPUT_DIM, &[64, 48, 32], &mut rng);
    let imgs: Vec<Observation> = (0..5).map(|_| random_image(&mut rng)).collect();
    let mean = vec![0.5f32; INPUT_DIM];
    let cfg = LearnerConfig::radae(3);
    let mut times = Vec::with_capacity(steps);
    let mut cpu = Vec::with_capacity(steps);
    for i in 0..steps + 20 {
        let (t, c) = (Instant::now(), thread_cpu_ms());
        net.combined_step(
            &mean,
            imgs.iter(),
            &crate::learn::Labels::one(crate::action::Action::ALL[i % 3], i % 2 == 0).targets(),
            cfg.learning_rate,
            cfg.lambda,
        );
        if i >= 20 {
            times.push(t.elapsed().as_secs_f64() * 1e3);
            cpu.push(thread_cpu_ms() - c);
        }
    }
    (median(times), median(cpu))
}

/// Median wall and CPU ms of one episode of `model` (module docs), and its final sizes.
/// With `dense`, every head is labelled at every episode, as laser supervision does.
pub fn episode_ms(mut model: Model, opts: &BenchOptions, dense: bool) -> (f64, f64, Vec<usize>) {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut times = Vec::with_capacity(opts.episodes);
    let mut cpu = Vec::with_capacity(opts.episodes);
    for e in 0..opts.warmup_episodes + opts.episodes {
        let imgs: Vec<Observation> = (0..opts.images_per_episode)
            .map(|_| random_image(&mut rng))
            .collect();
        let action = Action::ALL[rng.random_range(0..3)];
        let safe = rng.random_bool(0.7);
        let labels = if dense {
            super::Labels(std::array::from_fn(|_| Some(rng.random_bool(0.6))))
                .with(action, Some(safe))
        } else {
            super::Labels::one(action, safe)
        };
        let (t, c) = (Instant::now(), thread_cpu_ms());
        model.train_labelled(&imgs, labels, safe);
        let tail = &imgs[imgs.len().saturating_sub(5)..];
        std::hint::black_box(model.predict(tail));
        if e >= opts.warmup_episodes {
            times.push(t.elapsed().as_secs_f64() * 1e3);
            cpu.push(thread_cpu_ms() - c);
        }
    }
    (median(times), median(cpu), model.layer_sizes())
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

/// Runs every figure of the benchmark.
pub fn run(opts: &BenchOptions) -> BenchReport {
    let (step, step_cpu) = sgd_step_ms(opts.steps);
    let flops = combined_step_flops(INPUT_DIM, &[64, 48, 32], 5);
    let gflops = flops / (step * 1e-3) / 1e9;
    let peak = cpu_mhz().map(|mhz| mhz * 1e-3 * 32.0);
    let (mut episode, mut episode_cpu, mut sizes) =
        (BTreeMap::new(), BTreeMap::new(), BTreeMap::new());
    // The defaults train each batch `iterations` = 5 times (the authors' setting); the
    // `_1pass` entry is the same model with one step per batch, the cost of the bare
    // algorithm.
    let single_pass = {
        let mut p = crate::learn::config::LearnerConfig::radae(3);
        p.iterations = 1;
        Model::new(p.with_seed(1).validate().expect("valid"))
    };
    let dense = Model::new(
        crate::method::Method::Dense
            .learner_params(super::config::ModelKind::Radae, 3, &Default::default())
            .with_seed(1)
            .validate()
            .expect("the dense preset is valid"),
    );
    // The paper's depths, always within the layer bound.
    let paper = |m: Result<Model, _>| m.expect("1 or 3 layers are valid");
    for (name, model, labels) in [
        ("radae1", paper(Model::radae(1, 1)), false),
        ("radae3", paper(Model::radae(3, 1)), false),
        ("radae3_1pass", single_pass, false),
        ("radae3_dense", dense, true),
        ("sdae3", paper(Model::sdae(3, 1)), false),
        ("lr", Model::lr(1), false),
    ] {
        let (wall, cpu, s) = episode_ms(model, opts, labels);
        episode.insert(name.to_string(), wall);
        episode_cpu.insert(name.to_string(), cpu);
        sizes.insert(name.to_string(), s);
    }
    let (r3, s3) = (episode["radae3"], episode["sdae3"]);
    BenchReport {
        episode_ms: episode,
        episode_cpu_ms: episode_cpu,
        final_sizes: sizes,
        sgd_step_ms: step,
        sgd_step_cpu_ms: step_cpu,
        sgd_step_flops: flops,
        sgd_step_gflops: gflops,
        peak_gflops: peak,
        fraction_of_peak: peak.map(|p| gflops / p),
        threads: 1,
        images_per_episode: opts.images_per_episode,
        radae3_vs_paper: r3 / 497.0,
        sdae3_over_radae3: s3 / r3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flop_count_of_the_paper_network() {
        // Bottom layer dominates: 10 x 64 x 7424 x 5 = 23.76 MFLOP.
        let f = combined_step_flops(INPUT_DIM, &[64, 48, 32], 5);
        assert!(
            (f - (10.0 * 64.0 * 7424.0 * 5.0
                + 12.0 * 48.0 * 64.0 * 5.0
                + 12.0 * 32.0 * 48.0 * 5.0
                + 4.0 * 32.0 * 5.0))
                .abs()
                < 1.0
        );
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
