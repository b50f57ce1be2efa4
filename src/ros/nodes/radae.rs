//! radae_node's task: the learner and decision maker of the navigation loop
//! ([`crate::nav::episode::EpisodeLoop`]) fed by topics. Topics and parameters are listed in
//! the binary's documentation (`src/bin/radae_node.rs`).

use crate::checked::Validate;
use crate::learn::config::{ModelKind, ValidLearnerConfig, MAX_LAYERS};
use crate::learn::model::Model;
use crate::learn::{checkpoint, Adaptation, Learner, TrainReport};
use crate::method::{Method, Tuning};
use crate::nav::episode::{EpisodeLoop, Next};
use crate::nav::metrics::{windows, WINDOW};
use crate::nav::navigator::ValidNavConfig;
use crate::nav::select::SelectionConfig;
use crate::nav::{Choice, EpisodeRecord, NavConfig, Navigator};
use crate::preprocess::{preprocess, Observation};
use crate::ros::backend::Qos;
use crate::ros::convert;
use crate::ros::diagnostics::{ClockWatch, Dropped, Level, StatusBuilder};
use crate::ros::error::RosError;
use crate::ros::handles::{Publisher, Subscription};
use crate::ros::live::LiveParams;
use crate::ros::msg::diagnostic_msgs::DiagnosticStatus;
use crate::ros::msg::radae_nav::{
    BumpEvent, EpisodeResult, MoveCommand, MoveLabels, MoveStatus, NavAction, NetworkStatus,
};
use crate::ros::msg::sensor_msgs;
use crate::ros::nav::{self as navmsg, AwaitedMove, StatusOutcome};
use crate::ros::node::Node;
use crate::ros::params::{
    spec, ParamSpec, Range, SettingsError, AT_LEAST_ONE, COUNT, NON_NEGATIVE, PROBABILITY,
};
use crate::ros::runner::{Context, NodeFailure, NodeTask};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Drop causes, as [`Dropped`] counts them.
const IMAGE_SIZE: &str = "image_size";
const IMAGE_ENCODING: &str = "image_encoding";
const IMAGE_TOO_SMALL: &str = "image_too_small";
const IMAGE_OUT_OF_ORDER: &str = "image_out_of_order";
const STALE_STATUS: &str = "stale_status";

/// NetworkStatus's `last_adaptation` and `adapted_layer` (-1: none).
fn adaptation(a: Option<Adaptation>) -> (&'static str, i32) {
    a.map_or(("", -1), |a| (a.name(), a.layer().map_or(-1, |l| l as i32)))
}

/// radae_node's parameters: the learner, the method and its navigation loop (the loop's
/// fields at the top level, `selection.mu1` nested), checkpoints and `paused`. The loop's
/// defaults are the method's ([`RadaeParams::for_method`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadaeParams {
    /// The learner: radae, sdae or lr.
    #[serde(with = "model_name")]
    pub model: ModelKind,
    /// Hidden layers of RA-DAE or SDAE (1 to [`MAX_LAYERS`]; LR has none).
    pub layers: usize,
    /// Seed of the learner and of eq. 5's draws.
    pub seed: u64,
    /// Checkpoint file: resumed from when it exists, saved to; empty for none.
    pub checkpoint: String,
    /// Episodes between checkpoints (0 is every episode).
    pub checkpoint_period: u64,
    /// Frames kept per second of camera time (the paper's 10 Hz).
    pub frame_rate: f64,
    /// The named preset of the whole method ([`Method`]).
    pub method: Method,
    /// Hold the next move while true (live).
    pub paused: bool,
    /// The navigation loop ([`NavConfig`]); `selection` is live.
    #[serde(flatten)]
    pub nav: NavConfig,
}

impl Default for RadaeParams {
    fn default() -> Self {
        RadaeParams::for_method(Method::default())
    }
}

impl RadaeParams {
    /// The defaults under `method`: its navigation loop.
    pub fn for_method(method: Method) -> Self {
        RadaeParams {
            model: ModelKind::Radae,
            layers: 3,
            seed: 1,
            checkpoint: String::new(),
            checkpoint_period: 25,
            frame_rate: 10.0,
            method,
            paused: false,
            nav: method.nav(),
        }
    }
}

/// [`RadaeParams`] checked: the loop, the learner's configuration (used when no checkpoint
/// is resumed) and the node's own settings.
pub struct ValidRadaeParams {
    /// The checked navigation loop.
    pub nav: ValidNavConfig,
    /// A fresh learner's checked configuration.
    pub learner: ValidLearnerConfig,
    /// The checkpoint file, if any.
    pub checkpoint: Option<PathBuf>,
    /// Episodes between checkpoints.
    pub checkpoint_period: u64,
    /// Frames kept per second (> 0).
    pub frame_rate: f64,
}

impl Validate for RadaeParams {
    type Valid = ValidRadaeParams;
    type Error = SettingsError;

    fn validate(self) -> Result<ValidRadaeParams, SettingsError> {
        let bad = SettingsError::new;
        if !(self.frame_rate.is_finite() && self.frame_rate > 0.0) {
            return Err(bad(format!(
                "frame_rate: {} is not a positive rate in Hz",
                self.frame_rate
            )));
        }
        let nav = self
            .nav
            .validate()
            .map_err(|e| bad(format!("navigation parameters: {e}")))?;
        let learner = self
            .method
            .learner_params(self.model, self.layers, &Tuning::default())
            .with_seed(self.seed)
            .validate()
            .map_err(|e| bad(format!("model parameters: {e}")))?;
        Ok(ValidRadaeParams {
            nav,
            learner,
            checkpoint: (!self.checkpoint.is_empty()).then(|| PathBuf::from(self.checkpoint)),
            checkpoint_period: self.checkpoint_period,
            frame_rate: self.frame_rate,
        })
    }
}

/// [`ModelKind`] by its command-line name (`radae`), not its variant name.
mod model_name {
    use crate::learn::config::ModelKind;
    use serde::{Deserialize, Deserializer, Serializer};

    /// The model kind as its parameter string (`radae`, `sdae`, `lr`).
    pub fn serialize<S: Serializer>(k: &ModelKind, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(k.name())
    }

    /// The model kind from its parameter string; an unknown name is refused, quoting it.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<ModelKind, D::Error> {
        let name = String::deserialize(d)?;
        name.parse()
            .map_err(|_| serde::de::Error::custom(format!("model `{name}`: radae, sdae or lr")))
    }
}

/// What `ros2 param describe /radae_node NAME` says.
pub const RADAE_PARAMS: &[ParamSpec] = &[
    spec("model", "The learner: radae, sdae or lr", Range::Any),
    spec(
        "layers",
        "Hidden layers of RA-DAE or SDAE (LR has none); 1 to 6",
        Range::Int(1, MAX_LAYERS as i64),
    ),
    spec("seed", "Seed of the learner and of eq. 5's draws", COUNT),
    spec(
        "checkpoint",
        "Checkpoint file, resumed from when it exists and saved to; empty for none",
        Range::Any,
    ),
    spec(
        "checkpoint_period",
        "Episodes between checkpoints (0: every episode)",
        COUNT,
    ),
    spec(
        "frame_rate",
        "Camera frames kept per second of stamp time, Hz; > 0",
        NON_NEGATIVE,
    ),
    spec(
        "method",
        "Named preset of the method: paper or dense; sets the loop's defaults",
        Range::Any,
    ),
    spec("paused", "Hold the next move while true (live)", Range::Any),
    spec(
        "selection.mu1",
        "Eq. 5's mu1: a move is a candidate above this probability; <= mu2 (live)",
        PROBABILITY,
    ),
    spec(
        "selection.mu2",
        "Eq. 5's mu2: candidates all above this are drawn at random; >= mu1 (live)",
        PROBABILITY,
    ),
    spec(
        "batch_size",
        "Images per decision's batch; >= 1",
        AT_LEAST_ONE,
    ),
    spec(
        "trap_bumps",
        "Bumps in a row from one pose before a recovery turn (0: never)",
        COUNT,
    ),
    spec(
        "selection_mode",
        "How the move is chosen among the candidates: eq5 or greedy",
        Range::Any,
    ),
    spec(
        "supervision",
        "What labels a decision's images: bump (Algorithm 1) or laser",
        Range::Any,
    ),
    spec(
        "escape",
        "Turn half a turn in place when no head is above mu1",
        Range::Any,
    ),
];

/// The model to run: the checkpoint's when there is one, else a fresh one of `learner`.
fn load_or_build(
    node: &Node,
    ckpt: Option<&Path>,
    learner: ValidLearnerConfig,
) -> Result<Model, NodeFailure> {
    let kind = learner.kind.name();
    let Some(p) = ckpt.filter(|p| p.exists()) else {
        return Ok(Model::new(learner));
    };
    let m = checkpoint::load(p).map_err(|e| NodeFailure::Config(format!("cannot resume: {e}")))?;
    node.info(format!(
        "resumed {} from {} after {} episodes",
        m.name(),
        p.display(),
        m.episodes()
    ));
    if m.name() != kind {
        node.warn(format!(
            "the checkpoint holds a {} model, not the `{kind}` asked for: using it",
            m.name()
        ));
    }
    Ok(m)
}

/// The node's topics.
struct Io {
    images: Subscription<sensor_msgs::Image>,
    statuses: Subscription<MoveStatus>,
    bumps: Subscription<BumpEvent>,
    labels: Subscription<MoveLabels>,
    commands: Publisher<MoveCommand>,
    actions: Publisher<NavAction>,
    status: Publisher<NetworkStatus>,
    episodes: Publisher<EpisodeResult>,
}

impl Io {
    fn new(node: &Node) -> Result<Self, RosError> {
        let deep = Qos::default().with_depth(50);
        Ok(Io {
            images: node.subscribe("camera/image_raw", Qos::sensor_data())?,
            statuses: node.subscribe("radae/move_status", deep)?,
            bumps: node.subscribe("radae/bump", deep)?,
            labels: node.subscribe("radae/move_labels", Qos::default().with_depth(10))?,
            commands: node.publisher("radae/move_command", Qos::default())?,
            actions: node.publisher("radae/action", deep)?,
            status: node.publisher("radae/status", Qos::latched())?,
            episodes: node.publisher("radae/episode", deep)?,
        })
    }

    /// Asks safety_node for move `mv` of `episode`.
    fn command(&self, node: &Node, episode: u32, mv: u8) -> Result<(), RosError> {
        self.commands.publish(MoveCommand {
            header: convert::header(node.now(), "base_link"),
            episode,
            r#move: mv,
        })
    }
}

/// Where and how often the model is saved.
struct Checkpoints {
    path: Option<PathBuf>,
    period: u64,
    last_saved: u64,
}

impl Checkpoints {
    /// Saves the model (if there is a file) and logs the outcome.
    fn save(&self, node: &Node, model: &Model) {
        let Some(path) = &self.path else { return };
        match checkpoint::save(model, path) {
            Ok(()) => node.info(format!(
                "checkpoint: {} after {} episodes",
                path.display(),
                model.episodes()
            )),
            Err(e) => node.error(format!("checkpoint failed: {e}")),
        }
    }
}

/// The parameters set while running, polled before each move.
struct Live {
    paused: bool,
    paused_live: LiveParams<bool>,
    selection: LiveParams<SelectionConfig>,
    paused_logged: bool,
}

/// The learner as a node: [`NodeTask`] for radae_node.
pub struct RadaeNode {
    io: Io,
    live: Live,
    checkpoints: Checkpoints,
    model: Model,
    ep: EpisodeLoop,
    awaiting: Option<AwaitedMove>,
    /// Frames stamped before this (sim or ROS time, s) belong to an earlier phase.
    frames_after: f64,
    last_frame: Option<f64>,
    /// Frames closer than this (s) to the last kept one are skipped (`frame_rate`).
    min_gap: f64,
    bumps: Vec<bool>,
    p_taken: Vec<f32>,
    predict_ms: f64,
    last_report: TrainReport,
    /// The frames of the next decision, once the loop asks for one.
    pending: Option<Vec<Observation>>,
    /// The angle of a recovery turn the loop asked for.
    recover: Option<f64>,
    /// Frame stamps against the ROS clock: with a wrong `use_sim_time` every frame falls
    /// before `frames_after` and the loop would wait in silence.
    clock: ClockWatch,
}

impl NodeTask for RadaeNode {
    fn new(node: &Node) -> Result<Self, NodeFailure> {
        // The method sets the loop's defaults, so it is read first; then the whole struct
        // over that method's defaults.
        let method = node.params_over(RadaeParams::default())?.method;
        let (params, valid) = node.settings(RadaeParams::for_method(method), RADAE_PARAMS)?;
        let model = load_or_build(node, valid.checkpoint.as_deref(), valid.learner)?;
        let io = Io::new(node)?;
        let nav = Navigator::new(valid.nav, params.seed ^ 0x5EED_0001);
        let paused = params.paused;
        let live = Live {
            paused,
            paused_live: node.live_params("paused", paused, |_| Ok(()))?,
            selection: node.live_params(
                "selection",
                params.nav.selection,
                |s: &SelectionConfig| s.validate().map(|_| ()).map_err(|e| e.to_string()),
            )?,
            paused_logged: false,
        };
        let (path, period, frame_rate) =
            (valid.checkpoint, valid.checkpoint_period, valid.frame_rate);
        Ok(RadaeNode {
            io,
            live,
            checkpoints: Checkpoints {
                path,
                period,
                last_saved: 0,
            },
            model,
            ep: EpisodeLoop::new(nav),
            awaiting: None,
            frames_after: f64::NEG_INFINITY,
            last_frame: None,
            min_gap: 0.9 / frame_rate.max(1e-3),
            bumps: Vec::new(),
            p_taken: Vec::new(),
            predict_ms: 0.0,
            last_report: TrainReport::default(),
            pending: None,
            recover: None,
            clock: ClockWatch::new("image"),
        })
    }

    fn start(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
        let node = &cx.node;
        self.publish_status(node, 0)?;
        node.info(format!(
            "radae_node up: {} with layers {:?}",
            self.model.name(),
            self.model.layer_sizes()
        ));
        // A command sent before safety_node listens would be lost. Waited for in short
        // slices so that SIGINT during the wait ends the node at once.
        let wait_end = Instant::now() + Duration::from_secs(60);
        while node.ok()
            && !self
                .io
                .commands
                .wait_for_subscribers(1, Duration::from_millis(100))
        {
            if Instant::now() >= wait_end {
                node.warn("no subscriber on radae/move_command after 60 s; going on");
                break;
            }
        }
        Ok(())
    }

    fn tick(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
        let Context { node, dropped, .. } = cx;
        if let Some(img) = self.io.images.recv_timeout(Duration::from_millis(20)) {
            self.clock.observe(node, img.header.stamp);
            if let Some(obs) = self.frame(node, dropped, &img) {
                if let Next::Decide(imgs) = self.ep.on_frame(obs) {
                    self.pending = Some(imgs);
                }
            }
        }
        for _b in self.io.bumps.drain() {
            self.ep.on_bump();
        }
        // The laser's latest verdict labels the next decision (supervision = laser).
        for l in self.io.labels.drain() {
            self.ep.on_labels(navmsg::labels_of(&l));
        }
        for s in self.io.statuses.drain() {
            match self.on_status(node, dropped, &s)? {
                Some(Next::Decide(imgs)) => self.pending = Some(imgs),
                Some(Next::Recover(a)) => self.recover = Some(a),
                _ => {}
            }
            self.maybe_save(node);
        }
        if self.awaiting.is_none() && (self.pending.is_some() || self.recover.is_some()) {
            self.next_move(node)?;
        }
        Ok(())
    }

    fn status(&self, cx: &Context) -> Option<DiagnosticStatus> {
        Some(self.diagnostics(&cx.node, &cx.dropped))
    }

    fn stop(&mut self, cx: &mut Context) {
        self.checkpoints.save(&cx.node, &self.model);
    }
}

impl RadaeNode {
    /// Saves every `checkpoint_period` episodes, between moves.
    fn maybe_save(&mut self, node: &Node) {
        let done = self.ep.navigator().episode() as u64;
        let c = &mut self.checkpoints;
        if done % c.period.max(1) == 0
            && done != c.last_saved
            && self.awaiting.is_none()
            && c.path.is_some()
        {
            c.save(node, &self.model);
            c.last_saved = done;
        }
    }

    /// Applies the live parameters, then sends the move the loop asked for unless paused.
    fn next_move(&mut self, node: &Node) -> Result<(), RosError> {
        // Live parameters apply from the next move on: `paused` holds the robot at once.
        if let Some(p) = self.live.paused_live.poll() {
            self.live.paused = p;
        }
        if let Some(sel) = self.live.selection.poll() {
            match self.ep.navigator_mut().set_selection(sel) {
                Ok(()) => node.info(format!(
                    "selection thresholds now mu1 = {}, mu2 = {}",
                    sel.mu1, sel.mu2
                )),
                Err(e) => node.error(format!("selection thresholds refused: {e}")),
            }
        }
        if self.live.paused {
            if !self.live.paused_logged {
                node.info("paused: holding the next move");
                self.live.paused_logged = true;
            }
            return Ok(());
        }
        self.live.paused_logged = false;
        let episode = self.ep.navigator().episode() as u32;
        if let Some(angle) = self.recover.take() {
            node.info(format!("trapped: recovery turn of {angle:.2} rad"));
            return self.recovery_turn(node, episode);
        }
        let Some(imgs) = self.pending.take() else {
            return Ok(());
        };
        let t0 = Instant::now();
        let choice = self.ep.decide(Some(&self.model), imgs);
        self.predict_ms = t0.elapsed().as_secs_f64() * 1e3;
        let d = match choice {
            Choice::Move(d) => d,
            Choice::Escape(angle) => {
                node.info(format!("no move above mu1: escape turn of {angle:.2} rad"));
                return self.recovery_turn(node, episode);
            }
        };
        let msg = navmsg::nav_action(node.now(), episode, d);
        let mv = msg.r#move;
        self.io.actions.publish(msg)?;
        self.awaiting = Some(AwaitedMove::new(episode, mv));
        self.ep.started();
        self.frames_after = node.now().as_secs();
        self.io.command(node, episode, mv)
    }

    /// Asks for the recovery (or escape) turn and waits for its end.
    fn recovery_turn(&mut self, node: &Node, episode: u32) -> Result<(), RosError> {
        self.awaiting = Some(AwaitedMove::new(episode, MoveCommand::MOVE_RECOVERY));
        self.io.command(node, episode, MoveCommand::MOVE_RECOVERY)
    }

    /// One camera message to an observation, or a logged, counted drop.
    fn frame(
        &mut self,
        node: &Node,
        dropped: &mut Dropped,
        img: &sensor_msgs::Image,
    ) -> Option<Observation> {
        // Checked but not converted: two frames in three from a 30 Hz camera are dropped by
        // the rate check below, before any pixel is read.
        let layout = match convert::image_layout(img) {
            Ok(l) => l,
            Err(e) => {
                dropped.count(match e {
                    convert::ConvertError::Encoding(_) => IMAGE_ENCODING,
                    _ => IMAGE_SIZE,
                });
                node.error(format!("image dropped: {e}"));
                return None;
            }
        };
        let stamp = img.header.stamp.as_secs();
        if let Some(last) = self.last_frame {
            if stamp < last {
                dropped.count(IMAGE_OUT_OF_ORDER);
                node.error(format!(
                    "image dropped: stamp {stamp:.3} is before the last one {last:.3}"
                ));
                return None;
            }
            // Keep frame_rate frames a second (the paper's 10 Hz) from faster cameras.
            if stamp - last < self.min_gap {
                return None;
            }
        }
        if stamp < self.frames_after {
            return None;
        }
        let (pixels, format) = convert::image_pixels(img, &layout);
        match preprocess(&pixels, layout.width, layout.height, format) {
            Ok(obs) => {
                self.last_frame = Some(stamp);
                Some(obs)
            }
            Err(e) => {
                dropped.count(IMAGE_TOO_SMALL);
                node.error(format!("image dropped: {e}"));
                None
            }
        }
    }

    /// A move status from safety_node: the end of the awaited move trains and decides.
    fn on_status(
        &mut self,
        node: &Node,
        dropped: &mut Dropped,
        s: &MoveStatus,
    ) -> Result<Option<Next>, RosError> {
        let Some(mut aw) = self.awaiting else {
            dropped.count(STALE_STATUS);
            return Ok(None);
        };
        let (bumped, aborted) = match aw.on_status(&mut self.ep, s) {
            StatusOutcome::Stale => {
                dropped.count(STALE_STATUS);
                node.debug(format!(
                    "status for episode {} move {} ignored (awaiting {} {})",
                    s.episode, s.r#move, aw.episode, aw.mv
                ));
                return Ok(None);
            }
            StatusOutcome::Bumped => {
                self.awaiting = Some(aw);
                return Ok(None);
            }
            StatusOutcome::Waiting => {
                node.warn(format!("safety layer holding: {}", s.detail));
                return Ok(None);
            }
            StatusOutcome::Unknown(other) => {
                node.warn(format!("unknown move status {other}: ignored"));
                return Ok(None);
            }
            StatusOutcome::Recovered => {
                if s.status == MoveStatus::STATUS_ABORTED {
                    node.warn(format!("recovery turn aborted: {}", s.detail));
                }
                self.awaiting = None;
                self.frames_after = s.header.stamp.as_secs();
                return Ok(None);
            }
            StatusOutcome::Ended { bumped, aborted } => (bumped, aborted),
        };
        if aborted {
            node.warn(format!(
                "move of episode {} aborted: {}",
                s.episode, s.detail
            ));
        }
        self.awaiting = None;
        self.frames_after = s.header.stamp.as_secs();
        let t0 = Instant::now();
        let (rec, next) = self.ep.finish(Some(&mut self.model), bumped, aborted);
        let train_ms = t0.elapsed().as_secs_f64() * 1e3;
        if let Some(r) = &rec.report {
            self.last_report = r.clone();
        }
        self.episode_result(node, &rec, train_ms)?;
        self.publish_status(node, rec.index as u32)?;
        Ok(Some(next))
    }

    /// Logs and publishes one finished episode.
    fn episode_result(
        &mut self,
        node: &Node,
        rec: &EpisodeRecord,
        train_ms: f64,
    ) -> Result<(), RosError> {
        self.bumps.push(rec.bumped);
        self.p_taken.push(rec.bump_weight());
        let w = windows(&self.bumps, &self.p_taken, WINDOW);
        node.info(format!(
            "episode {}: {} {} (p = {:?})",
            rec.index,
            rec.action.letter(),
            if rec.bumped { "bumped" } else { "ok" },
            rec.probs
        ));
        self.io.episodes.publish(navmsg::episode_result(
            node.now(),
            rec,
            w.last(),
            train_ms,
            self.predict_ms,
        ))
    }

    /// Publishes the network's state after `episode` (latched).
    fn publish_status(&self, node: &Node, episode: u32) -> Result<(), RosError> {
        let m = &self.model;
        let (last_adaptation, adapted_layer) = adaptation(m.last_adaptation());
        let mut q_values = Vec::new();
        for (l, c) in m.controllers().iter().enumerate() {
            if let Some(s) = m.state(l) {
                q_values.extend(c.q_values(&s).iter().map(|&q| q as f32));
            }
        }
        self.io.status.publish(NetworkStatus {
            header: convert::header(node.now(), "base_link"),
            model: m.name().to_string(),
            episode,
            layer_sizes: m.layer_sizes().iter().map(|&n| n as u32).collect(),
            last_adaptation: last_adaptation.to_string(),
            adapted_layer,
            l_gen: self.last_report.l_gen,
            l_disc: self.last_report.l_disc,
            q_values,
        })
    }

    /// The learner's status: episodes, bumps and the input dropped by cause.
    fn diagnostics(&self, node: &Node, d: &Dropped) -> DiagnosticStatus {
        let total = d.sum(&[
            IMAGE_SIZE,
            IMAGE_ENCODING,
            IMAGE_TOO_SMALL,
            IMAGE_OUT_OF_ORDER,
        ]);
        let episode = self.ep.navigator().episode();
        let level = if total > 0 { Level::Warn } else { Level::Ok };
        let images = &self.io.images;
        let status = StatusBuilder::new(
            format!("{}: learner", node.name()),
            level,
            format!("episode {episode}, {total} images dropped"),
        )
        .with("episode", episode)
        .with("bumps", self.bumps.iter().filter(|&&b| b).count())
        .with("images_dropped", total)
        .with("images_dropped_size", d.get(IMAGE_SIZE))
        .with("images_dropped_encoding", d.get(IMAGE_ENCODING))
        .with("images_dropped_too_small", d.get(IMAGE_TOO_SMALL))
        .with("images_dropped_out_of_order", d.get(IMAGE_OUT_OF_ORDER))
        .with("images_queue_overflow", images.dropped())
        .with("images_decode_errors", images.decode_errors().0)
        .with("stale_statuses", d.get(STALE_STATUS));
        self.clock.status(node, status).build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_described_and_defaults_pass() {
        for method in [Method::Paper, Method::Dense] {
            let p = RadaeParams::for_method(method);
            assert_eq!(
                crate::ros::params::undescribed(&p, RADAE_PARAMS),
                Vec::<String>::new()
            );
            assert!(p.validate().is_ok());
        }
        let v = crate::ros::params::exact_value(&RadaeParams::default()).unwrap();
        assert_eq!(v["model"], "radae");
        assert_eq!(v["selection"]["mu1"].as_f64(), Some(0.45));
        let bad = RadaeParams {
            layers: 9,
            ..RadaeParams::default()
        };
        assert!(bad.validate().is_err());
    }
}
