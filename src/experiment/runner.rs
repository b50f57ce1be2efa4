//! One run: a policy navigating a world for N episodes (Algorithm 1), and the experiment:
//! every model and seed, on worker threads, with progress, results and figures.

use super::config::{ExperimentConfig, Policy};
use super::driver::SimDriver;
use super::probe::{self, ProbeSet};
use super::recording::RunRecorder;
use super::results::{EpisodeRow, RunResult};
use crate::action::Action;
use crate::bag::BagError;
use crate::checked::Validate;
use crate::learn::{Adaptation, Learner};
use crate::method::{Method, Tuning};
use crate::nav::episode::{EpisodeLoop, Next};
use crate::nav::metrics::{windows, WINDOW};
use crate::nav::select::SelectionRule;
use crate::nav::{Choice, NavConfig, Navigator};
use crate::preprocess::Observation;
use crate::safety::{SafetyConfig, ValidSafetyConfig};
use crate::sim::{Simulator, World};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct RunSpec {
    /// The world (shared, read-only).
    pub world: World,
    /// Start location, 0-based.
    pub start: usize,
    /// The policy.
    pub model: Policy,
    /// Hidden layers of RA-DAE / SDAE.
    pub layers: usize,
    /// Seed of the run: the world's noise, the learner and eq. 5's draws all derive from it.
    pub seed: u64,
    /// Episodes.
    pub episodes: usize,
    /// Safety layer settings.
    pub safety: ValidSafetyConfig,
    /// Navigation loop settings.
    pub nav: NavConfig,
    /// The method the learner is built for, and its overrides.
    pub method: Method,
    /// Training settings overriding the method's.
    pub tuning: Tuning,
    /// Ground-truth probes the learner's heads are scored on every `probe_every` episodes
    /// and at the end ([`probe`]); `None` for no probing.
    pub probes: Option<Arc<ProbeSet>>,
    /// Episodes between probe scores.
    pub probe_every: usize,
    /// Record this run as an MCAP bag ([`super::recording`]).
    pub record: Option<RecordTarget>,
    /// Draw the learner's filters into this directory at the end of the run
    /// (`filters_layerN.png`, [`crate::learn::visualize::write_filters`]); the experiment
    /// sets it for the first seed's RA-DAE.
    pub filters: Option<PathBuf>,
}

/// Where a run's bag goes and how many of its episodes it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordTarget {
    /// The bag directory (replaced when the recording finishes).
    pub dir: PathBuf,
    /// Episodes to record from the start of the run.
    pub episodes: usize,
}

/// Frames taken standing still until the loop has the images of its next decision.
fn still_images(drv: &mut SimDriver, ep: &mut EpisodeLoop) -> Vec<Observation> {
    loop {
        for (f, labels) in drv.capture_still(1) {
            if let Some(c) = labels {
                ep.on_labels(c.labels());
            }
            if let Next::Decide(imgs) = ep.on_frame(f) {
                return imgs;
            }
        }
    }
}

/// One step of a run's recording. A failure ends the recording, not the run (the run's
/// results are the experiment's; the bag is a copy): the reason joins the run's warnings
/// and the partial bag stays under `OUT/.partial`.
fn record(
    bag: &mut Option<RunRecorder>,
    warnings: &mut Vec<String>,
    f: impl FnOnce(&mut RunRecorder) -> Result<(), BagError>,
) {
    if let Some(b) = bag.as_mut() {
        if let Err(e) = f(b) {
            warnings.push(format!(
                "recording stopped: {e}; the run went on without it"
            ));
            *bag = None;
        }
    }
}

/// Finishes a run's recording (see [`record`] for a failure).
fn finish_recording(bag: &mut Option<RunRecorder>, warnings: &mut Vec<String>) {
    if let Some(b) = bag.take() {
        if let Err(e) = b.finish() {
            warnings.push(format!("recording not finished: {e}"));
        }
    }
}

/// Whether ground truth says `action` would complete from the robot's pose
/// ([`probe::move_is_free`], with the layer's own move geometry).
fn oracle_free(drv: &SimDriver, action: Action) -> bool {
    probe::move_is_free(drv.sim.world(), drv.sim.pose(), action, drv.safety.config())
}

/// Runs one policy for `spec.episodes` episodes. `progress` is called after each episode.
pub fn run_one(spec: &RunSpec, mut progress: impl FnMut()) -> Result<RunResult, String> {
    let wall = Instant::now();
    let sim =
        Simulator::new(spec.world.clone(), spec.start, spec.seed).map_err(|e| e.to_string())?;
    let mut drv = SimDriver::new(sim, spec.safety.clone());
    let mut res = RunResult::empty(spec.model, spec.layers, spec.seed);
    let mut bag = match &spec.record {
        Some(t) => match RunRecorder::create(&t.dir, &drv.sim) {
            Ok(b) => {
                drv.keep_ticks(true);
                Some(b)
            }
            Err(e) => {
                res.warnings.push(format!("no recording: {e}"));
                None
            }
        },
        None => None,
    };
    let record_episodes = spec.record.as_ref().map_or(0, |t| t.episodes);
    let mut learner: Option<Box<dyn Learner + Send>> = super::models::build(
        spec.model,
        spec.layers,
        spec.seed,
        spec.method,
        &spec.tuning,
    )?;
    let nav_cfg = spec.nav.validate().map_err(|e| e.to_string())?;
    let nav = Navigator::new(nav_cfg, spec.seed ^ 0x5EED_0001);
    let mut oracle_rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x0AC1_E000);

    let mut bumps = Vec::with_capacity(spec.episodes);
    let mut p_taken = Vec::with_capacity(spec.episodes);

    let mut ep = EpisodeLoop::new(nav);
    let mut images = still_images(&mut drv, &mut ep);
    for i in 0..spec.episodes {
        if i == record_episodes {
            finish_recording(&mut bag, &mut res.warnings);
        }
        if bag.is_none() {
            drv.keep_ticks(false);
        }
        // Decide from the images at the current pose (eq. 5; S on the first episode), or
        // escape (a turn, not an episode) and decide again at the new heading.
        let (free, t1, corridor) = loop {
            // Ground truth at the decision pose, for every policy: the oracle's choice, and
            // the `trapped` figure (bumps with no free move are no policy's fault). Not timed.
            let free: Vec<Action> = Action::ALL
                .into_iter()
                .filter(|&a| oracle_free(&drv, a))
                .collect();
            // The laser's labels at the decision pose, as safety_node publishes them.
            let corridor = drv.safety.detector().corridor();
            if let Some(c) = &corridor {
                ep.on_labels(c.labels());
            }
            let t1 = Instant::now();
            let Choice::Escape(angle) = ep.decide(learner.as_deref(), images) else {
                break (free, t1, corridor);
            };
            record(&mut bag, &mut res.warnings, |b| {
                b.ticks(&drv.take_ticks())?;
                b.recovery(drv.time_ns(), ep.navigator().episode() as u32)
            });
            drv.recover(angle);
            ep.recovery_done();
            res.escapes += 1;
            res.escapes_trapped += free.is_empty() as usize;
            images = still_images(&mut drv, &mut ep);
        };
        let first = ep.navigator().pending().map(|d| d.rule) == Some(SelectionRule::First);
        // The oracle overrides eq. 5's draw, but not Algorithm 1's first move (S).
        if learner.is_none() && spec.model == Policy::Oracle && !first && !free.is_empty() {
            ep.navigator_mut()
                .override_action(free[oracle_rng.random_range(0..free.len())]);
        }
        let predict_ms = t1.elapsed().as_secs_f64() * 1e3;
        let decision = ep.navigator().pending().expect("a decision is pending");
        let action = decision.action;
        // What the laser said of the move taken, to compare with the bump it meets.
        let decision_laser = corridor.as_ref().map(|c| c.free[action.index()]);
        record(&mut bag, &mut res.warnings, |b| {
            b.ticks(&drv.take_ticks())?;
            b.decision(drv.time_ns(), i as u32, decision, corridor.as_ref())
        });
        ep.started();
        let out = drv.execute(action);
        record(&mut bag, &mut res.warnings, |b| b.ticks(&drv.take_ticks()));
        res.reverse_failures += out.reverse_failed as usize;
        // The driver keeps only the frames taken before a bump, as the loop wants.
        for (f, labels) in out.frames {
            if let Some(c) = labels {
                ep.on_labels(c.labels());
            }
            ep.on_frame(f);
        }

        // Algorithm 1: label the decision by the outcome, train the head of the move taken.
        let t0 = Instant::now();
        let (rec, next) = ep.finish(learner.as_deref_mut(), out.bumped, out.aborted);
        let train_ms = t0.elapsed().as_secs_f64() * 1e3;
        bumps.push(rec.bumped);
        // Reference policies have no probabilities: their bumps weigh 1 in L_W.
        p_taken.push(rec.bump_weight());
        record(&mut bag, &mut res.warnings, |b| {
            let w = windows(&bumps, &p_taken, WINDOW);
            b.episode(drv.time_ns(), &rec, w.last(), train_ms, predict_ms)
        });

        // The next decision's images: the later half of this move's frames, or, after a
        // reverse or a recovery turn, frames taken standing at the new pose.
        images = match next {
            Next::Decide(imgs) => imgs,
            Next::Wait => still_images(&mut drv, &mut ep),
            Next::Recover(angle) => {
                record(&mut bag, &mut res.warnings, |b| {
                    b.recovery(drv.time_ns(), ep.navigator().episode() as u32)
                });
                drv.recover(angle);
                ep.recovery_done();
                res.recoveries += 1;
                still_images(&mut drv, &mut ep)
            }
        };

        let adaptation = rec.report.as_ref().and_then(|r| r.adaptation);
        res.adaptations.add(adaptation);
        let sizes = learner
            .as_ref()
            .map(|l| l.layer_sizes())
            .unwrap_or_default();
        res.bumps += rec.bumped as usize;
        if let (Some(laser), false) = (decision_laser, out.aborted) {
            res.laser_checked += 1;
            res.laser_agreed += (laser != rec.bumped) as usize;
        }
        res.train_ms.push(train_ms);
        res.predict_ms.push(predict_ms);
        res.rows.push(EpisodeRow {
            episode: rec.index,
            action: rec.action.letter(),
            probs: rec.probs,
            bumped: rec.bumped,
            adaptation: adaptation.map_or("", Adaptation::name).into(),
            layer_sizes: sizes.clone(),
            train_ms,
            predict_ms,
            pose: [out.pose.x, out.pose.y, out.pose.theta],
            free_moves: Some(free.len() as u8),
        });
        res.layer_sizes.push(sizes);
        let done = res.rows.len();
        if let (Some(probes), Some(l)) = (&spec.probes, learner.as_deref()) {
            if done % spec.probe_every.max(1) == 0 || done == spec.episodes {
                res.probe.push(probes.evaluate(l, done));
            }
        }
        progress();
    }
    record(&mut bag, &mut res.warnings, |b| b.ticks(&drv.take_ticks()));
    finish_recording(&mut bag, &mut res.warnings);
    let w = windows(&bumps, &p_taken, WINDOW);
    res.l_nw_windows = w.iter().map(|x| x.l_nw).collect();
    res.l_w_windows = w.iter().map(|x| x.l_w).collect();
    res.contacts = drv.sim.contacts();
    // Exploration: distinct 1 m cells the robot ended an episode in over the last half of
    // the run. A policy can avoid bumps by circling in a free spot; this shows it.
    let half = res.rows.len() / 2;
    let mut cells: Vec<(i64, i64)> = res.rows[half..]
        .iter()
        .map(|r| (r.pose[0].floor() as i64, r.pose[1].floor() as i64))
        .collect();
    cells.sort_unstable();
    cells.dedup();
    res.cells_visited_last_half = cells.len();
    res.wall_s = wall.elapsed().as_secs_f64();
    // After wall_s: the figure is output, not the run's cost. A failure loses the figure only.
    if let (Some(dir), Some(net)) = (&spec.filters, learner.as_ref().and_then(|l| l.network())) {
        let opts = crate::learn::visualize::FilterOptions::default();
        if let Err(e) = crate::learn::visualize::write_filters(net, dir, &opts) {
            res.warnings.push(format!("no filter figure: {e}"));
        }
    }
    Ok(res)
}

/// The safety settings the experiment uses: the layer's defaults.
pub fn default_safety() -> ValidSafetyConfig {
    SafetyConfig::default()
        .validate()
        .expect("the default safety configuration is valid")
}

/// All (model, seed) runs of an experiment, in a stable order, sharing one probe set
/// (sampled when a learner is among the models).
/// The run of `cfg.record` is recorded into `out` (none without `out`).
pub fn specs(
    cfg: &ExperimentConfig,
    world: &World,
    out: Option<&Path>,
) -> Result<Vec<RunSpec>, String> {
    let safety = default_safety();
    let probes = if cfg.models.iter().any(|m| m.has_learner()) {
        Some(Arc::new(ProbeSet::sample(
            world,
            probe::DEFAULT_POSES,
            &safety,
        )?))
    } else {
        None
    };
    let mut v = Vec::new();
    for &model in &cfg.models {
        for &seed in &cfg.seeds {
            v.push(RunSpec {
                world: world.clone(),
                start: cfg.start - 1,
                model,
                layers: cfg.layers,
                seed,
                episodes: cfg.episodes,
                safety: safety.clone(),
                nav: cfg.nav,
                method: cfg.method,
                tuning: cfg.tuning,
                probes: probes.clone(),
                probe_every: PROBE_EVERY,
                record: match (out, cfg.recorded_run(), &cfg.record) {
                    (Some(out), Some((m, s)), Some(r)) if m == model && s == seed => {
                        Some(RecordTarget {
                            dir: out.join(r.dir_name(seed)),
                            episodes: r.episodes.unwrap_or(cfg.episodes).min(cfg.episodes),
                        })
                    }
                    _ => None,
                },
                filters: out
                    .filter(|_| model == Policy::Radae && Some(&seed) == cfg.seeds.first())
                    .map(Path::to_path_buf),
            });
        }
    }
    Ok(v)
}

/// Episodes between probe scores in an experiment.
pub const PROBE_EVERY: usize = 50;

/// Runs every (model, seed) of the experiment on `cfg.jobs` worker threads, with a progress
/// bar over all episodes. Runs are independent and deterministic per seed, so the thread
/// count changes only the wall time. The run `cfg.record` names is recorded into `out`.
pub fn run_all(
    cfg: &ExperimentConfig,
    world: &World,
    out: Option<&Path>,
    show_progress: bool,
) -> Result<Vec<RunResult>, String> {
    use indicatif::{ProgressBar, ProgressStyle};
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;

    let specs = specs(cfg, world, out)?;
    let total = (specs.len() * cfg.episodes) as u64;
    let bar = if show_progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} episodes ({per_sec}, eta {eta}) {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<RunResult, String>>>> =
        Mutex::new((0..specs.len()).map(|_| None).collect());
    let jobs = cfg.jobs.clamp(1, specs.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(spec) = specs.get(i) else { break };
                let r = run_one(spec, || bar.inc(1));
                if let Ok(r) = &r {
                    bar.println(format!(
                        "{:>6} layers {} seed {}: {} bumps / {} episodes, {} contacts, {:.1} s",
                        r.model, r.layers, r.seed, r.bumps, cfg.episodes, r.contacts, r.wall_s
                    ));
                }
                results.lock().expect("no panics while holding the lock")[i] = Some(r);
            });
        }
    });
    bar.finish_and_clear();
    results
        .into_inner()
        .expect("no panics while holding the lock")
        .into_iter()
        .map(|r| r.expect("every run finished"))
        .collect()
}
