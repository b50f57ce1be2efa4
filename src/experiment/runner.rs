//! One run: a policy navigating a world for N episodes (Algorithm 1), and the experiment:
//! every model and seed, on worker threads, with progress, results and figures.

use super::classifications::{self, Classifications, Frame};
use super::config::{ExperimentConfig, Policy};
use super::driver::{MoveOutcome, SimDriver};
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
use crate::nav::{Choice, EpisodeRecord, NavConfig, Navigator};
use crate::preprocess::Observation;
use crate::safety::{CorridorLabels, SafetyConfig, ValidSafetyConfig};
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
    /// Draw this run's own figures into this directory at the end of the run: the
    /// learner's filters (`filters_layerN.png`, [`crate::learn::visualize::write_filters`])
    /// and classifications.png ([`super::classifications`]); the experiment sets it for the
    /// first seed's RA-DAE.
    pub figures: Option<PathBuf>,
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
    let mut run = Run::start(spec)?;
    let mut images = still_images(&mut run.drv, &mut run.ep);
    for i in 0..spec.episodes {
        images = run.episode(i, images);
        progress();
    }
    Ok(run.finish(wall))
}

/// The decision of an episode: what ground truth and the laser said at its pose, and when
/// the choice began (for the predict time).
struct Decided {
    /// The moves ground truth says are free from the decision pose.
    free: Vec<Action>,
    /// When the choice that was kept began.
    t1: Instant,
    /// The laser's labels at the decision pose.
    corridor: Option<CorridorLabels>,
    /// The newest image the choice was made from, when classifications.png samples this
    /// episode.
    image: Option<Observation>,
}

/// A run in progress: the robot in the simulator behind its safety layer, the navigation
/// loop, the learner, the recording and the results so far.
struct Run<'a> {
    spec: &'a RunSpec,
    drv: SimDriver,
    ep: EpisodeLoop,
    learner: Option<Box<dyn Learner + Send>>,
    bag: Option<RunRecorder>,
    /// Episodes recorded before the recording is finished.
    record_episodes: usize,
    oracle_rng: ChaCha8Rng,
    res: RunResult,
    /// Per episode: whether it bumped, and the bump's weight in L_W.
    bumps: Vec<bool>,
    p_taken: Vec<f32>,
    /// The frames of classifications.png, for a run that draws its figures.
    classified: Option<Classifications>,
}

impl<'a> Run<'a> {
    /// The simulator at the start pose, the recording if asked for, the learner and the
    /// navigator, all seeded from the run's seed.
    fn start(spec: &'a RunSpec) -> Result<Self, String> {
        let sim =
            Simulator::new(spec.world.clone(), spec.start, spec.seed).map_err(|e| e.to_string())?;
        let mut drv = SimDriver::new(sim, spec.safety.clone());
        let mut res = RunResult::empty(spec.model, spec.layers, spec.seed);
        let bag = match &spec.record {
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
        let learner = super::models::build(
            spec.model,
            spec.layers,
            spec.seed,
            spec.method,
            &spec.tuning,
        )?;
        let nav_cfg = spec.nav.validate().map_err(|e| e.to_string())?;
        let nav = Navigator::new(nav_cfg, spec.seed ^ 0x5EED_0001);
        let learner_runs = learner.is_some();
        Ok(Run {
            spec,
            drv,
            ep: EpisodeLoop::new(nav),
            learner,
            bag,
            record_episodes: spec.record.as_ref().map_or(0, |t| t.episodes),
            oracle_rng: ChaCha8Rng::seed_from_u64(spec.seed ^ 0x0AC1_E000),
            res,
            bumps: Vec::with_capacity(spec.episodes),
            p_taken: Vec::with_capacity(spec.episodes),
            classified: spec
                .figures
                .as_ref()
                .filter(|_| learner_runs)
                .map(|_| Classifications::new(spec.episodes, spec.seed)),
        })
    }

    /// Episode `i` from `images` (Algorithm 1: decide, move, label, train); the images of
    /// the next decision.
    fn episode(&mut self, i: usize, images: Vec<Observation>) -> Vec<Observation> {
        if i == self.record_episodes {
            finish_recording(&mut self.bag, &mut self.res.warnings);
        }
        if self.bag.is_none() {
            self.drv.keep_ticks(false);
        }
        let decided = self.decide(i, images);
        let first = self.ep.navigator().pending().map(|d| d.rule) == Some(SelectionRule::First);
        // The oracle overrides eq. 5's draw, but not Algorithm 1's first move (S).
        let free = &decided.free;
        if self.learner.is_none() && self.spec.model == Policy::Oracle && !first && !free.is_empty()
        {
            let pick = free[self.oracle_rng.random_range(0..free.len())];
            self.ep.navigator_mut().override_action(pick);
        }
        let predict_ms = decided.t1.elapsed().as_secs_f64() * 1e3;
        let decision = self
            .ep
            .navigator()
            .pending()
            .expect("a decision is pending");
        let action = decision.action;
        // What the laser said of the move taken, to compare with the bump it meets.
        let decision_laser = decided.corridor.as_ref().map(|c| c.free[action.index()]);
        record(&mut self.bag, &mut self.res.warnings, |b| {
            b.ticks(&self.drv.take_ticks())?;
            b.decision(
                self.drv.time_ns(),
                i as u32,
                decision,
                decided.corridor.as_ref(),
            )
        });
        let out = self.execute(action);

        // Algorithm 1: label the decision by the outcome, train the head of the move taken.
        let t0 = Instant::now();
        let (rec, next) = self
            .ep
            .finish(self.learner.as_deref_mut(), out.bumped, out.aborted);
        let train_ms = t0.elapsed().as_secs_f64() * 1e3;
        self.bumps.push(rec.bumped);
        // Reference policies have no probabilities: their bumps weigh 1 in L_W.
        self.p_taken.push(rec.bump_weight());
        record(&mut self.bag, &mut self.res.warnings, |b| {
            let w = windows(&self.bumps, &self.p_taken, WINDOW);
            b.episode(self.drv.time_ns(), &rec, w.last(), train_ms, predict_ms)
        });
        let images = self.next_images(next);
        if let (Some(laser), false) = (decision_laser, out.aborted) {
            self.res.laser_checked += 1;
            self.res.laser_agreed += (laser != rec.bumped) as usize;
        }
        let free_moves = decided.free.len() as u8;
        if let (Some(c), Some(image)) = (self.classified.as_mut(), decided.image) {
            c.offer(Frame {
                episode: rec.index,
                action: rec.action,
                probs: rec.probs,
                bumped: rec.bumped,
                image,
            });
        }
        self.tally(&rec, &out, free_moves, train_ms, predict_ms);
        images
    }

    /// Decides from the images at the current pose (eq. 5; S on the first episode), or
    /// escapes (a turn, not an episode) and decides again at the new heading.
    fn decide(&mut self, i: usize, mut images: Vec<Observation>) -> Decided {
        let sampled = self.classified.as_ref().is_some_and(|c| c.wants(i));
        loop {
            // Ground truth at the decision pose, for every policy: the oracle's choice, and
            // the `trapped` figure (bumps with no free move are no policy's fault). Not timed.
            let free: Vec<Action> = Action::ALL
                .into_iter()
                .filter(|&a| oracle_free(&self.drv, a))
                .collect();
            // The laser's labels at the decision pose, as safety_node publishes them.
            let corridor = self.drv.safety.detector().corridor();
            if let Some(c) = &corridor {
                self.ep.on_labels(c.labels());
            }
            // A copy (7424 bytes) only for the episodes the figure samples.
            let image = images.last().filter(|_| sampled).cloned();
            let t1 = Instant::now();
            let Choice::Escape(angle) = self.ep.decide(self.learner.as_deref(), images) else {
                return Decided {
                    free,
                    t1,
                    corridor,
                    image,
                };
            };
            record(&mut self.bag, &mut self.res.warnings, |b| {
                b.ticks(&self.drv.take_ticks())?;
                b.recovery(self.drv.time_ns(), self.ep.navigator().episode() as u32)
            });
            self.drv.recover(angle);
            self.ep.recovery_done();
            self.res.escapes += 1;
            self.res.escapes_trapped += free.is_empty() as usize;
            images = still_images(&mut self.drv, &mut self.ep);
        }
    }

    /// Starts and runs the move, feeding the loop the frames taken before any bump (the
    /// driver keeps only those, as the loop wants).
    fn execute(&mut self, action: Action) -> MoveOutcome {
        self.ep.started();
        let mut out = self.drv.execute(action);
        record(&mut self.bag, &mut self.res.warnings, |b| {
            b.ticks(&self.drv.take_ticks())
        });
        self.res.reverse_failures += out.reverse_failed as usize;
        for (f, labels) in std::mem::take(&mut out.frames) {
            if let Some(c) = labels {
                self.ep.on_labels(c.labels());
            }
            self.ep.on_frame(f);
        }
        out
    }

    /// The next decision's images: the later half of this move's frames, or, after a
    /// reverse or a recovery turn, frames taken standing at the new pose.
    fn next_images(&mut self, next: Next) -> Vec<Observation> {
        match next {
            Next::Decide(imgs) => imgs,
            Next::Wait => still_images(&mut self.drv, &mut self.ep),
            Next::Recover(angle) => {
                record(&mut self.bag, &mut self.res.warnings, |b| {
                    b.recovery(self.drv.time_ns(), self.ep.navigator().episode() as u32)
                });
                self.drv.recover(angle);
                self.ep.recovery_done();
                self.res.recoveries += 1;
                still_images(&mut self.drv, &mut self.ep)
            }
        }
    }

    /// Adds the episode to the results: counters, timings, its row, and a probe score when
    /// one is due.
    fn tally(
        &mut self,
        rec: &EpisodeRecord,
        out: &MoveOutcome,
        free_moves: u8,
        train_ms: f64,
        predict_ms: f64,
    ) {
        let res = &mut self.res;
        let adaptation = rec.report.as_ref().and_then(|r| r.adaptation);
        res.adaptations.add(adaptation);
        let sizes = self
            .learner
            .as_ref()
            .map(|l| l.layer_sizes())
            .unwrap_or_default();
        res.bumps += rec.bumped as usize;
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
            free_moves: Some(free_moves),
        });
        res.layer_sizes.push(sizes);
        let done = res.rows.len();
        if let (Some(probes), Some(l)) = (&self.spec.probes, self.learner.as_deref()) {
            if done % self.spec.probe_every.max(1) == 0 || done == self.spec.episodes {
                res.probe.push(probes.evaluate(l, done));
            }
        }
    }

    /// Ends the recording, computes the run's metrics, and draws the filters if asked.
    fn finish(mut self, wall: Instant) -> RunResult {
        record(&mut self.bag, &mut self.res.warnings, |b| {
            b.ticks(&self.drv.take_ticks())
        });
        finish_recording(&mut self.bag, &mut self.res.warnings);
        let res = &mut self.res;
        let w = windows(&self.bumps, &self.p_taken, WINDOW);
        res.l_nw_windows = w.iter().map(|x| x.l_nw).collect();
        res.l_w_windows = w.iter().map(|x| x.l_w).collect();
        res.contacts = self.drv.sim.contacts();
        res.cells_visited_last_half = cells_visited_last_half(&res.rows);
        res.wall_s = wall.elapsed().as_secs_f64();
        // After wall_s: the figure is output, not the run's cost. A failure loses the figure
        // only.
        let net = self.learner.as_ref().and_then(|l| l.network());
        if let (Some(dir), Some(net)) = (&self.spec.figures, net) {
            let opts = crate::learn::visualize::FilterOptions::default();
            if let Err(e) = crate::learn::visualize::write_filters(net, dir, &opts) {
                res.warnings.push(format!("no filter figure: {e}"));
            }
        }
        if let (Some(dir), Some(c)) = (&self.spec.figures, &self.classified) {
            let title = format!("{} seed {}", self.spec.model, self.spec.seed);
            if let Err(e) = c.write(&dir.join(classifications::FILE_NAME), &title) {
                res.warnings.push(format!("no classifications figure: {e}"));
            }
        }
        self.res
    }
}

/// Exploration: distinct 1 m cells the robot ended an episode in over the last half of
/// the run. A policy can avoid bumps by circling in a free spot; this shows it.
fn cells_visited_last_half(rows: &[EpisodeRow]) -> usize {
    let half = rows.len() / 2;
    let mut cells: Vec<(i64, i64)> = rows[half..]
        .iter()
        .map(|r| (r.pose[0].floor() as i64, r.pose[1].floor() as i64))
        .collect();
    cells.sort_unstable();
    cells.dedup();
    cells.len()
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
                figures: out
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
    run_share(cfg, world, out, show_progress, None)
}

/// [`run_all`] for the runs of `shard` only (all with `None`), in the order of [`specs`].
/// A run's results depend on its spec alone, so a shard's runs are those of the whole
/// experiment ([`super::shard`]).
pub fn run_share(
    cfg: &ExperimentConfig,
    world: &World,
    out: Option<&Path>,
    show_progress: bool,
    shard: Option<super::shard::Shard>,
) -> Result<Vec<RunResult>, String> {
    use indicatif::{ProgressBar, ProgressStyle};
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;

    let specs: Vec<RunSpec> = specs(cfg, world, out)?
        .into_iter()
        .enumerate()
        .filter(|(i, _)| shard.is_none_or(|s| s.owns(*i)))
        .map(|(_, spec)| spec)
        .collect();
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
