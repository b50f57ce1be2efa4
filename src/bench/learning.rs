//! The learning core's timings: one combined SGD step, and one episode's learning work
//! per model, each in wall and thread CPU time and with the FLOPs of its products.

use crate::action::Action;
use crate::learn::config::LearnerConfig;
use crate::learn::math;
use crate::learn::model::Model;
use crate::learn::network::Network;
use crate::learn::{Labels, Learner};
use crate::preprocess::{Observation, INPUT_DIM};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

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

/// The median of `xs` (NaN when empty).
pub(super) fn median(mut xs: Vec<f64>) -> f64 {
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

/// One combined SGD step's median times and its FLOPs.
#[derive(Debug, Clone, Copy)]
pub struct StepTimes {
    /// Median wall ms.
    pub wall_ms: f64,
    /// Median thread CPU ms.
    pub cpu_ms: f64,
    /// FLOPs of its products, counted (2 per multiply-add).
    pub flops: f64,
}

/// One combined SGD step through 7424-64-48-32 (batch 5, 3 heads), `steps` times after
/// 20 untimed ones.
pub fn sgd_step(steps: usize) -> StepTimes {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut net = Network::new(INPUT_DIM, &[64, 48, 32], &mut rng);
    let imgs: Vec<Observation> = (0..5).map(|_| random_image(&mut rng)).collect();
    let mean = vec![0.5f32; INPUT_DIM];
    let cfg = LearnerConfig::radae(3);
    let mut times = Vec::with_capacity(steps);
    let mut cpu = Vec::with_capacity(steps);
    let mut flops = 0;
    for i in 0..steps + 20 {
        let (t, c, f) = (Instant::now(), thread_cpu_ms(), math::flops());
        net.combined_step(
            &mean,
            imgs.iter(),
            &Labels::one(Action::ALL[i % 3], i % 2 == 0).targets(),
            cfg.learning_rate,
            cfg.lambda,
        );
        if i >= 20 {
            times.push(t.elapsed().as_secs_f64() * 1e3);
            cpu.push(thread_cpu_ms() - c);
            flops = math::flops() - f;
        }
    }
    StepTimes {
        wall_ms: median(times),
        cpu_ms: median(cpu),
        flops: flops as f64,
    }
}

/// One model's episodes: median times, the rate of their products, the final sizes.
#[derive(Debug, Clone)]
pub struct EpisodeTimes {
    /// Median wall ms of one episode.
    pub wall_ms: f64,
    /// Median thread CPU ms.
    pub cpu_ms: f64,
    /// FLOPs of the timed episodes' products over their total thread CPU time, GFLOP/s.
    pub gflops: f64,
    /// FLOPs of one timed episode's products, mean.
    pub flops: f64,
    /// Hidden layer sizes after the last episode.
    pub sizes: Vec<usize>,
}

/// `opts.warmup_episodes` untimed then `opts.episodes` timed episodes of `model`, each
/// `images` decision images (see [`super::BenchReport::episode_ms`]). With `dense`, every
/// head is labelled at every episode, as laser supervision does.
pub fn episode(
    mut model: Model,
    (warmup, episodes, images): (usize, usize, usize),
    dense: bool,
) -> EpisodeTimes {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut times = Vec::with_capacity(episodes);
    let mut cpu = Vec::with_capacity(episodes);
    let mut flops = 0;
    for e in 0..warmup + episodes {
        let imgs: Vec<Observation> = (0..images).map(|_| random_image(&mut rng)).collect();
        let action = Action::ALL[rng.random_range(0..3)];
        let safe = rng.random_bool(0.7);
        let labels = if dense {
            Labels(std::array::from_fn(|_| Some(rng.random_bool(0.6)))).with(action, Some(safe))
        } else {
            Labels::one(action, safe)
        };
        let (t, c, f) = (Instant::now(), thread_cpu_ms(), math::flops());
        model.train_labelled(&imgs, labels, safe);
        let tail = &imgs[imgs.len().saturating_sub(5)..];
        std::hint::black_box(model.predict(tail));
        if e >= warmup {
            times.push(t.elapsed().as_secs_f64() * 1e3);
            cpu.push(thread_cpu_ms() - c);
            flops += math::flops() - f;
        }
    }
    let total_cpu_s: f64 = cpu.iter().sum::<f64>() * 1e-3;
    EpisodeTimes {
        wall_ms: median(times),
        cpu_ms: median(cpu),
        gflops: flops as f64 / total_cpu_s / 1e9,
        flops: flops as f64 / episodes.max(1) as f64,
        sizes: model.layer_sizes(),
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

    /// The products' counter agrees with the analytic count of one step, but for the
    /// head's 640 FLOPs (its products are loops over 3 x 32 weights, not GEMMs).
    #[test]
    fn counted_flops_of_one_step_match_the_formula() {
        let t = sgd_step(1);
        let f = combined_step_flops(INPUT_DIM, &[64, 48, 32], 5) - 4.0 * 32.0 * 5.0;
        assert_eq!(t.flops, f, "counted {} against {f}", t.flops);
    }

    #[test]
    fn median_of_even_and_odd() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 2.0, 3.0]), 2.5);
    }
}
