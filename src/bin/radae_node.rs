//! `radae_node`: the learner and decision maker of the navigation loop (Algorithm 1) as a
//! ROS node: [`radae_nav::nav::episode::EpisodeLoop`] fed by topics. safety_node executes
//! the moves it asks for.
//!
//! Subscribes: `camera/image_raw` (sensor_msgs/Image: rgb8, bgr8, rgba8, bgra8, mono8),
//! `radae/move_status` (radae_nav/MoveStatus), `radae/bump` (radae_nav/BumpEvent),
//! `radae/move_labels` (radae_nav/MoveLabels, the laser's verdict on every move; used with
//! `supervision` = laser).
//! Publishes: `radae/move_command` (radae_nav/MoveCommand), `radae/action`
//! (radae_nav/NavAction), `radae/status` (radae_nav/NetworkStatus, latched),
//! `radae/episode` (radae_nav/EpisodeResult), `/diagnostics` (dropped input).
//!
//! Parameters: `method` (paper | dense: [`radae_nav::method`]), `model` (radae | sdae |
//! lr), `layers` (1 or 3), `seed`, `checkpoint` (file; empty: none), `checkpoint_period`
//! (episodes), `frame_rate` (Hz of the frames kept; 10), `paused` (true holds the robot),
//! and the fields of [`radae_nav::nav::NavConfig`] over the method's (`batch_size`,
//! `trap_bumps`, `selection.mu1`, `selection.mu2`, `selection_mode` eq5 | greedy,
//! `supervision` bump | laser, `escape`).
//!
//! Set while it runs (`rosparam set` on ROS 1, `ros2 param set` on ROS 2), applied before the
//! next move: `paused`, `selection.mu1` and `selection.mu2` (eq. 5's thresholds; a pair with
//! mu1 above mu2 or outside [0, 1] is refused). The others are read at start.

use radae_nav::checked::Validate;
use radae_nav::learn::model::Model;
use radae_nav::learn::{checkpoint, Adaptation, Learner, TrainReport};
use radae_nav::method::{Method, Tuning};
use radae_nav::nav::episode::{EpisodeLoop, Next};
use radae_nav::nav::metrics::{windows, WINDOW};
use radae_nav::nav::select::SelectionConfig;
use radae_nav::nav::{Choice, EpisodeRecord, NavConfig, Navigator};
use radae_nav::preprocess::preprocess;
use radae_nav::ros::msg::radae_nav::{
    BumpEvent, EpisodeResult, MoveCommand, MoveLabels, MoveStatus, NavAction, NetworkStatus,
};
use radae_nav::ros::msg::{diagnostic_msgs, sensor_msgs};
use radae_nav::ros::nav::{AwaitedMove, StatusOutcome};
use radae_nav::ros::{convert, Node, Publisher, Qos, RosError};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("radae_node: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Input dropped before it reached the learner, by cause.
#[derive(Default)]
struct Dropped {
    image_size: u64,
    image_encoding: u64,
    image_too_small: u64,
    image_out_of_order: u64,
    stale_status: u64,
}

/// NetworkStatus's `last_adaptation` and `adapted_layer` (-1: none).
fn adaptation(a: Option<Adaptation>) -> (&'static str, i32) {
    a.map_or(("", -1), |a| (a.name(), a.layer().map_or(-1, |l| l as i32)))
}

/// A fresh learner of `kind` under `method`'s settings; a bad `layers` is an error naming
/// the parameter (the learner's own check), never a panic.
fn build_model(kind: &str, layers: usize, seed: u64, method: Method) -> Result<Model, RosError> {
    // The experiment's names, so `model` takes what `--models` takes.
    let k = kind
        .parse::<radae_nav::experiment::config::Policy>()
        .ok()
        .and_then(|m| m.learner())
        .ok_or_else(|| RosError::Config(format!("model `{kind}`: radae, sdae or lr")))?;
    let cfg = method
        .learner_params(k, layers, &Tuning::default())
        .with_seed(seed)
        .validate()
        .map_err(|e| RosError::Config(format!("model parameters: {e}")))?;
    Ok(Model::new(cfg))
}

/// The node's state besides the ROS handles.
struct Radae {
    model: Model,
    ep: EpisodeLoop,
    awaiting: Option<AwaitedMove>,
    /// Frames stamped before this (sim or ROS time, s) belong to an earlier phase.
    frames_after: f64,
    last_frame: Option<f64>,
    bumps: Vec<bool>,
    p_taken: Vec<f32>,
    predict_ms: f64,
    last_report: TrainReport,
    dropped: Dropped,
}

fn run() -> Result<(), RosError> {
    let node = Node::init("radae_node")?;
    let kind: String = node.param_or("model", "radae".to_string())?;
    let layers: usize = node.param_or("layers", 1)?;
    let seed: u64 = node.param_or("seed", 1)?;
    let ckpt: String = node.param_or("checkpoint", String::new())?;
    let ckpt_period: u64 = node.param_or("checkpoint_period", 25)?;
    let frame_rate: f64 = node.param_or("frame_rate", 10.0)?;
    let method: String = node.param_or("method", "paper".to_string())?;
    let method: Method = method
        .parse()
        .map_err(|e: String| RosError::Config(format!("method: {e}")))?;
    // The method's loop, with any of its fields set as parameters on top.
    let nav_cfg: NavConfig = node.params_over(method.nav())?;
    let selection = nav_cfg.selection;
    let nav_cfg = nav_cfg
        .validate()
        .map_err(|e| RosError::Config(format!("navigation parameters: {e}")))?;
    let ckpt = (!ckpt.is_empty()).then(|| PathBuf::from(ckpt));

    let model = match &ckpt {
        Some(p) if p.exists() => {
            let m =
                checkpoint::load(p).map_err(|e| RosError::Config(format!("cannot resume: {e}")))?;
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
            m
        }
        _ => build_model(&kind, layers, seed, method)?,
    };

    let images = node.subscribe::<sensor_msgs::Image>("camera/image_raw", Qos::sensor_data())?;
    let statuses =
        node.subscribe::<MoveStatus>("radae/move_status", Qos::default().with_depth(50))?;
    let bumps = node.subscribe::<BumpEvent>("radae/bump", Qos::default().with_depth(50))?;
    let labels =
        node.subscribe::<MoveLabels>("radae/move_labels", Qos::default().with_depth(10))?;
    let commands = node.publisher::<MoveCommand>("radae/move_command", Qos::default())?;
    let actions = node.publisher::<NavAction>("radae/action", Qos::default().with_depth(50))?;
    let status_pub = node.publisher::<NetworkStatus>("radae/status", Qos::latched())?;
    let episodes_pub =
        node.publisher::<EpisodeResult>("radae/episode", Qos::default().with_depth(50))?;
    let diag_pub =
        node.publisher::<diagnostic_msgs::DiagnosticArray>("/diagnostics", Qos::default())?;

    let nav = Navigator::new(nav_cfg, seed ^ 0x5EED_0001);
    // Parameters applied while running, polled before each move.
    let mut paused: bool = node.param_or("paused", false)?;
    let mut paused_live = node.live_params("paused", paused, |_| Ok(()))?;
    let mut selection_live = node.live_params("selection", selection, |s: &SelectionConfig| {
        s.validate().map(|_| ()).map_err(|e| e.to_string())
    })?;
    let mut st = Radae {
        model,
        ep: EpisodeLoop::new(nav),
        awaiting: None,
        frames_after: f64::NEG_INFINITY,
        last_frame: None,
        bumps: Vec::new(),
        p_taken: Vec::new(),
        predict_ms: 0.0,
        last_report: TrainReport::default(),
        dropped: Dropped::default(),
    };
    publish_status(&node, &status_pub, &st, 0)?;
    node.info(format!(
        "radae_node up: {} with layers {:?}",
        st.model.name(),
        st.model.layer_sizes()
    ));
    // A command sent before safety_node listens would be lost. Waited for in short slices
    // so that SIGINT during the wait ends the node at once.
    let wait_end = Instant::now() + Duration::from_secs(60);
    while node.ok() && !commands.wait_for_subscribers(1, Duration::from_millis(100)) {
        if Instant::now() >= wait_end {
            node.warn("no subscriber on radae/move_command after 60 s; going on");
            break;
        }
    }

    let mut pending: Option<Vec<radae_nav::preprocess::Observation>> = None;
    let mut recover: Option<f64> = None;
    let mut last_diag = Instant::now();
    let mut paused_logged = false;
    let mut last_saved = 0u64;
    let min_gap = 0.9 / frame_rate.max(1e-3);
    while node.ok() {
        if let Some(img) = images.recv_timeout(Duration::from_millis(20)) {
            if let Some(obs) = frame(&node, &mut st, &img, min_gap) {
                if let Next::Decide(imgs) = st.ep.on_frame(obs) {
                    pending = Some(imgs);
                }
            }
        }
        for _b in bumps.drain() {
            st.ep.on_bump();
        }
        // The laser's latest verdict labels the next decision (supervision = laser).
        for l in labels.drain() {
            st.ep.on_labels(radae_nav::ros::nav::labels_of(&l));
        }
        for s in statuses.drain() {
            match on_status(&node, &mut st, &s, &episodes_pub, &status_pub)? {
                Some(Next::Decide(imgs)) => pending = Some(imgs),
                Some(Next::Recover(a)) => recover = Some(a),
                _ => {}
            }
            let done = st.ep.navigator().episode() as u64;
            if done % ckpt_period.max(1) == 0 && done != last_saved && st.awaiting.is_none() {
                if let Some(p) = &ckpt {
                    save(&node, &st.model, p);
                    last_saved = done;
                }
            }
        }
        if st.awaiting.is_none() && (pending.is_some() || recover.is_some()) {
            // Live parameters apply from the next move on: `paused` holds the robot at once.
            if let Some(p) = paused_live.poll() {
                paused = p;
            }
            if let Some(sel) = selection_live.poll() {
                match st.ep.navigator_mut().set_selection(sel) {
                    Ok(()) => node.info(format!(
                        "selection thresholds now mu1 = {}, mu2 = {}",
                        sel.mu1, sel.mu2
                    )),
                    Err(e) => node.error(format!("selection thresholds refused: {e}")),
                }
            }
            if paused {
                if !paused_logged {
                    node.info("paused: holding the next move");
                    paused_logged = true;
                }
            } else {
                paused_logged = false;
                let episode = st.ep.navigator().episode() as u32;
                if let Some(angle) = recover.take() {
                    node.info(format!("trapped: recovery turn of {angle:.2} rad"));
                    st.awaiting = Some(AwaitedMove::new(episode, MoveCommand::MOVE_RECOVERY));
                    commands.publish(MoveCommand {
                        header: convert::header(node.now(), "base_link"),
                        episode,
                        r#move: MoveCommand::MOVE_RECOVERY,
                    })?;
                } else if let Some(imgs) = pending.take() {
                    let t0 = Instant::now();
                    let choice = st.ep.decide(Some(&st.model), imgs);
                    st.predict_ms = t0.elapsed().as_secs_f64() * 1e3;
                    let d = match choice {
                        Choice::Move(d) => d,
                        Choice::Escape(angle) => {
                            node.info(format!("no move above mu1: escape turn of {angle:.2} rad"));
                            st.awaiting =
                                Some(AwaitedMove::new(episode, MoveCommand::MOVE_RECOVERY));
                            commands.publish(MoveCommand {
                                header: convert::header(node.now(), "base_link"),
                                episode,
                                r#move: MoveCommand::MOVE_RECOVERY,
                            })?;
                            continue;
                        }
                    };
                    let msg = radae_nav::ros::nav::nav_action(node.now(), episode, d);
                    let mv = msg.r#move;
                    actions.publish(msg)?;
                    st.awaiting = Some(AwaitedMove::new(episode, mv));
                    st.ep.started();
                    st.frames_after = node.now().as_secs();
                    commands.publish(MoveCommand {
                        header: convert::header(node.now(), "base_link"),
                        episode,
                        r#move: mv,
                    })?;
                }
            }
        }
        if last_diag.elapsed() >= Duration::from_secs(1) {
            last_diag = Instant::now();
            diag_pub.publish(diagnostics(&node, &st, &images))?;
        }
    }
    if let Some(p) = &ckpt {
        save(&node, &st.model, p);
    }
    Ok(())
}

fn save(node: &Node, model: &Model, path: &std::path::Path) {
    match checkpoint::save(model, path) {
        Ok(()) => node.info(format!(
            "checkpoint: {} after {} episodes",
            path.display(),
            model.episodes()
        )),
        Err(e) => node.error(format!("checkpoint failed: {e}")),
    }
}

/// One camera message to an observation, or a logged, counted drop.
fn frame(
    node: &Node,
    st: &mut Radae,
    img: &sensor_msgs::Image,
    min_gap: f64,
) -> Option<radae_nav::preprocess::Observation> {
    // Checked but not converted: two frames in three from a 30 Hz camera are dropped by
    // the rate check below, before any pixel is read.
    let layout = match convert::image_layout(img) {
        Ok(l) => l,
        Err(e) => {
            match e {
                convert::ConvertError::Encoding(_) => st.dropped.image_encoding += 1,
                _ => st.dropped.image_size += 1,
            }
            node.error(format!("image dropped: {e}"));
            return None;
        }
    };
    let stamp = img.header.stamp.as_secs();
    if let Some(last) = st.last_frame {
        if stamp < last {
            st.dropped.image_out_of_order += 1;
            node.error(format!(
                "image dropped: stamp {stamp:.3} is before the last one {last:.3}"
            ));
            return None;
        }
        // Keep frame_rate frames a second (the paper's 10 Hz) from faster cameras.
        if stamp - last < min_gap {
            return None;
        }
    }
    if stamp < st.frames_after {
        return None;
    }
    let (pixels, format) = convert::image_pixels(img, &layout);
    match preprocess(&pixels, layout.width, layout.height, format) {
        Ok(obs) => {
            st.last_frame = Some(stamp);
            Some(obs)
        }
        Err(e) => {
            st.dropped.image_too_small += 1;
            node.error(format!("image dropped: {e}"));
            None
        }
    }
}

/// A move status from safety_node: the end of the awaited move trains and decides.
fn on_status(
    node: &Node,
    st: &mut Radae,
    s: &MoveStatus,
    episodes_pub: &Publisher<EpisodeResult>,
    status_pub: &Publisher<NetworkStatus>,
) -> Result<Option<Next>, RosError> {
    let Some(mut aw) = st.awaiting else {
        st.dropped.stale_status += 1;
        return Ok(None);
    };
    let (bumped, aborted) = match aw.on_status(&mut st.ep, s) {
        StatusOutcome::Stale => {
            st.dropped.stale_status += 1;
            node.debug(format!(
                "status for episode {} move {} ignored (awaiting {} {})",
                s.episode, s.r#move, aw.episode, aw.mv
            ));
            return Ok(None);
        }
        StatusOutcome::Bumped => {
            st.awaiting = Some(aw);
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
            st.awaiting = None;
            st.frames_after = s.header.stamp.as_secs();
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
    st.awaiting = None;
    st.frames_after = s.header.stamp.as_secs();
    let t0 = Instant::now();
    let (rec, next) = st.ep.finish(Some(&mut st.model), bumped, aborted);
    let train_ms = t0.elapsed().as_secs_f64() * 1e3;
    if let Some(r) = &rec.report {
        st.last_report = r.clone();
    }
    episode_result(node, st, &rec, train_ms, episodes_pub)?;
    publish_status(node, status_pub, st, rec.index as u32)?;
    Ok(Some(next))
}

fn episode_result(
    node: &Node,
    st: &mut Radae,
    rec: &EpisodeRecord,
    train_ms: f64,
    episodes_pub: &Publisher<EpisodeResult>,
) -> Result<(), RosError> {
    st.bumps.push(rec.bumped);
    st.p_taken.push(rec.bump_weight());
    let w = windows(&st.bumps, &st.p_taken, WINDOW);
    node.info(format!(
        "episode {}: {} {} (p = {:?})",
        rec.index,
        rec.action.letter(),
        if rec.bumped { "bumped" } else { "ok" },
        rec.probs
    ));
    episodes_pub.publish(radae_nav::ros::nav::episode_result(
        node.now(),
        rec,
        w.last(),
        train_ms,
        st.predict_ms,
    ))
}

fn publish_status(
    node: &Node,
    status_pub: &Publisher<NetworkStatus>,
    st: &Radae,
    episode: u32,
) -> Result<(), RosError> {
    let m = &st.model;
    let (last_adaptation, adapted_layer) = adaptation(m.last_adaptation());
    let mut q_values = Vec::new();
    for (l, c) in m.controllers().iter().enumerate() {
        if let Some(s) = m.state(l) {
            q_values.extend(c.q_values(&s).iter().map(|&q| q as f32));
        }
    }
    status_pub.publish(NetworkStatus {
        header: convert::header(node.now(), "base_link"),
        model: m.name().to_string(),
        episode,
        layer_sizes: m.layer_sizes().iter().map(|&n| n as u32).collect(),
        last_adaptation: last_adaptation.to_string(),
        adapted_layer,
        l_gen: st.last_report.l_gen,
        l_disc: st.last_report.l_disc,
        q_values,
    })
}

fn kv(key: &str, value: impl ToString) -> diagnostic_msgs::KeyValue {
    diagnostic_msgs::KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

fn diagnostics(
    node: &Node,
    st: &Radae,
    images: &radae_nav::ros::Subscription<sensor_msgs::Image>,
) -> diagnostic_msgs::DiagnosticArray {
    let d = &st.dropped;
    let total = d.image_size + d.image_encoding + d.image_too_small + d.image_out_of_order;
    diagnostic_msgs::DiagnosticArray {
        header: convert::header(node.now(), ""),
        status: vec![diagnostic_msgs::DiagnosticStatus {
            level: if total > 0 {
                diagnostic_msgs::DiagnosticStatus::WARN
            } else {
                diagnostic_msgs::DiagnosticStatus::OK
            },
            name: format!("{}: learner", node.name()),
            message: format!(
                "episode {}, {total} images dropped",
                st.ep.navigator().episode()
            ),
            hardware_id: String::new(),
            values: vec![
                kv("episode", st.ep.navigator().episode()),
                kv("bumps", st.bumps.iter().filter(|&&b| b).count()),
                kv("images_dropped", total),
                kv("images_dropped_size", d.image_size),
                kv("images_dropped_encoding", d.image_encoding),
                kv("images_dropped_too_small", d.image_too_small),
                kv("images_dropped_out_of_order", d.image_out_of_order),
                kv("images_queue_overflow", images.dropped()),
                kv("images_decode_errors", images.decode_errors().0),
                kv("stale_statuses", d.stale_status),
            ],
        }],
    }
}
