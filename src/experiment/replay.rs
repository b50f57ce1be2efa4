//! `radae-nav replay`: the learner run offline on a recorded run (a ROS 1 or ROS 2 bag), with
//! the experiment's metrics.
//!
//! The bag's topics of this package give the episodes: a move starts with a
//! `radae_nav/NavAction` (or `MoveCommand`) of a new episode number, and ends with a
//! `radae_nav/MoveStatus` (COMPLETED; BUMPED, or a `BumpEvent` during the move; ABORTED, an
//! episode without a bump after which still frames are used). Recovery turns
//! (`MoveCommand::MOVE_RECOVERY`) are not episodes. Camera images (`sensor_msgs/Image`) taken during a move, at 10 Hz, and those
//! taken standing still before a move, give each decision's images as in the in-process
//! experiment: the later half of the previous move's frames when it completed, else the
//! latest batch of frames taken standing at the pose. Which frames those are is decided
//! by the same [`EpisodeLoop`] and status reading ([`AwaitedMove`]) as `radae_node`'s. The learner (the same [`Navigator`] and
//! [`Learner`] as everywhere) then predicts, is told the move that was actually taken, and is
//! trained on its outcome; its probabilities weight L_W.

use super::classifications::{Classifications, Frame};
use super::config::Policy;
use super::results::{summarize, EpisodeRow, Results, RunResult};
use crate::action::{Action, NUM_ACTIONS};
use crate::bag::reader::{messages, BagMessage};
use crate::checked::Validate;
use crate::learn::{Adaptation, Labels, Learner};
use crate::nav::episode::{EpisodeLoop, Next, STILL_FRAMES};
use crate::nav::metrics::{bump_weight, windows, WINDOW};
use crate::nav::{NavConfig, Navigator};
use crate::preprocess::{preprocess, Observation, PixelFormat};
use crate::ros::convert;
use crate::ros::msg::radae_nav::{BumpEvent, MoveCommand, MoveLabels, MoveStatus, NavAction};
use crate::ros::msg::sensor_msgs::Image;
use crate::ros::nav::{AwaitedMove, StatusOutcome};
use std::collections::VecDeque;
use std::path::Path;
use std::time::Instant;

/// Learning frames are taken at 10 Hz whatever the camera's rate.
const FRAME_PERIOD_NS: u64 = 100_000_000;

/// What to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// The learner.
    pub model: Policy,
    /// Hidden layers of RA-DAE / SDAE.
    pub layers: usize,
    /// Seed of the learner and of eq. 5's draws.
    pub seed: u64,
    /// The camera topic; None: the only Image topic, or the one ending in `image_raw`.
    pub image_topic: Option<String>,
    /// The method the learner is built for and the loop runs ([`crate::method`]).
    pub method: crate::method::Method,
    /// Training settings overriding the method's.
    pub tuning: crate::method::Tuning,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions {
            model: Policy::Radae,
            method: Default::default(),
            tuning: Default::default(),
            layers: 3,
            seed: 1,
            image_topic: None,
        }
    }
}

/// One episode as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedEpisode {
    /// Episode number from the bag.
    pub episode: u32,
    /// The move taken.
    pub action: Action,
    /// p_L, p_S, p_R the robot chose with (NaN when the bag has none).
    pub recorded_probs: [f32; NUM_ACTIONS],
    /// Whether it ended in a bump.
    pub bumped: bool,
    /// The images the decision was made from.
    pub images: Vec<Observation>,
    /// The laser's labels (radae_nav/MoveLabels) latest at the decision, if the bag has
    /// them: the dense labels of a `supervision = laser` run.
    pub labels: Option<Labels>,
    /// The latest MoveLabels when each image arrived (empty when unknown).
    pub image_labels: Vec<Option<Labels>>,
}

/// What a replay found and computed.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    /// The episodes found in the bag.
    pub episodes: Vec<RecordedEpisode>,
    /// The offline learner's run, as the experiment reports one.
    pub results: Results,
    /// L_W of the recorded run with the robot's own probabilities, per window.
    pub recorded_l_w_windows: Vec<f64>,
    /// Messages read, images used, messages that failed to decode.
    pub counts: (u64, u64, u64),
    /// Why reading stopped early (a truncated bag), if it did.
    pub warning: Option<String>,
    /// The frames of classifications.png: the replayed learner's probabilities on the
    /// decisions of the last episodes ([`super::classifications`]).
    pub classifications: Classifications,
}

impl ReplayReport {
    /// The printed report: episodes found, the windows, then the experiment's table.
    pub fn text(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let (msgs, images, bad) = self.counts;
        let bumps = self.episodes.iter().filter(|e| e.bumped).count();
        let _ = writeln!(
            s,
            "{msgs} messages, {images} images, {bad} undecodable; {} episodes, {bumps} bumps",
            self.episodes.len()
        );
        if let Some(w) = &self.warning {
            let _ = writeln!(s, "warning: {w}");
        }
        if let Some(r) = self.results.runs.first() {
            let _ = writeln!(s, "window  L_NW %  L_W % (replayed)  L_W % (recorded)");
            for (j, (nw, w)) in r.l_nw_windows.iter().zip(&r.l_w_windows).enumerate() {
                let rec = self
                    .recorded_l_w_windows
                    .get(j)
                    .copied()
                    .unwrap_or(f64::NAN);
                let _ = writeln!(s, "{:>6} {:>7.1} {:>16.2} {:>17.2}", j * WINDOW, nw, w, rec);
            }
        }
        s.push_str(&super::results::table(&self.results));
        s
    }
}

/// Rebuilds the episodes from the bag's messages (in time order) with the same
/// [`EpisodeLoop`] and [`AwaitedMove`] as `radae_node`, so a decision's images are the ones
/// the robot chose from. The bag's recovery turns are the truth: the loop's own trap rule is
/// off (the recording robot's may have been another).
struct Episodes {
    image_topic: Option<String>,
    ep: EpisodeLoop,
    awaited: Option<AwaitedMove>,
    current: Option<RecordedEpisode>,
    /// Images of the next decision, once the loop has them, and their labels.
    pending: Option<(Vec<Observation>, Vec<Option<Labels>>)>,
    /// The latest frames, for a decision the bag gave the loop no frames for (a bag that
    /// starts mid-run, a move right after a recovery turn).
    recent: VecDeque<Observation>,
    last_frame_ns: Option<u64>,
    /// The latest MoveLabels since the last move began (as radae_node keeps them).
    labels: Option<Labels>,
    done: Vec<RecordedEpisode>,
    images_used: u64,
    bad: u64,
}

/// The loop needs no learner to say which frames are a decision's.
type NoLearner = dyn Learner;

impl Episodes {
    fn new(image_topic: Option<String>, batch: usize) -> Self {
        let cfg = NavConfig {
            batch_size: batch,
            trap_bumps: 0,
            ..NavConfig::default()
        };
        let nav = Navigator::new(cfg.validate().expect("the default loop is valid"), 0);
        Episodes {
            image_topic,
            ep: EpisodeLoop::new(nav),
            awaited: None,
            current: None,
            pending: None,
            recent: VecDeque::with_capacity(STILL_FRAMES + 1),
            last_frame_ns: None,
            labels: None,
            done: Vec::new(),
            images_used: 0,
            bad: 0,
        }
    }

    fn start(&mut self, episode: u32, mv: u8, probs: [f32; NUM_ACTIONS]) {
        if self.current.as_ref().is_some_and(|c| c.episode == episode)
            || self.done.last().is_some_and(|c| c.episode == episode)
        {
            // The same move announced twice (NavAction and MoveCommand): keep the first, but
            // take the probabilities if the first had none.
            if let Some(c) = self.current.as_mut().filter(|c| c.episode == episode) {
                if c.recorded_probs.iter().all(|p| p.is_nan()) {
                    c.recorded_probs = probs;
                }
            }
            return;
        }
        if mv == MoveCommand::MOVE_RECOVERY {
            // A recovery turn is not an episode; the frames after it are still frames.
            self.ep.recovery_started();
            self.awaited = Some(AwaitedMove::new(episode, mv));
            self.labels = None;
            return;
        }
        let Some(action) = Action::from_index(mv as usize) else {
            self.bad += 1;
            return;
        };
        let (images, image_labels) = self
            .pending
            .take()
            .unwrap_or_else(|| (self.recent.iter().cloned().collect(), Vec::new()));
        self.ep.decide::<NoLearner>(None, images.clone());
        self.ep.started();
        self.awaited = Some(AwaitedMove::new(episode, mv));
        // A move that never reports its end is dropped: its outcome is unknown.
        self.current = Some(RecordedEpisode {
            episode,
            action,
            recorded_probs: probs,
            bumped: false,
            images,
            labels: self.labels.take(),
            image_labels,
        });
    }

    fn status(&mut self, s: &MoveStatus) {
        let Some(aw) = self.awaited.as_mut() else {
            return;
        };
        match aw.on_status(&mut self.ep, s) {
            StatusOutcome::Ended { bumped, aborted } => {
                self.awaited = None;
                let (_, next) = self.ep.finish::<NoLearner>(None, bumped, aborted);
                if let Next::Decide(images) = next {
                    self.pending = Some((images, self.ep.decision_image_labels().to_vec()));
                }
                if let Some(mut e) = self.current.take() {
                    e.bumped = bumped;
                    self.done.push(e);
                }
            }
            StatusOutcome::Recovered => self.awaited = None,
            _ => {}
        }
    }

    fn image(&mut self, m: &BagMessage) {
        if let Some(t) = &self.image_topic {
            if &m.topic != t {
                return;
            }
        }
        if self
            .last_frame_ns
            .is_some_and(|t| m.time_ns < t + FRAME_PERIOD_NS && m.time_ns >= t)
        {
            return;
        }
        let obs = m
            .decode::<Image>()
            .map_err(|e| e.to_string())
            .and_then(|img| convert::image_from_msg(&img).map_err(|e| e.to_string()))
            .and_then(|f| {
                preprocess(&f.data, f.width, f.height, PixelFormat::Rgb8).map_err(|e| e.to_string())
            });
        let Ok(obs) = obs else {
            self.bad += 1;
            return;
        };
        self.last_frame_ns = Some(m.time_ns);
        self.images_used += 1;
        if self.recent.len() == STILL_FRAMES {
            self.recent.pop_front();
        }
        self.recent.push_back(obs.clone());
        if let Next::Decide(images) = self.ep.on_frame(obs) {
            self.pending = Some((images, self.ep.decision_image_labels().to_vec()));
        }
    }

    fn feed(&mut self, m: &BagMessage) {
        let bad = |s: &mut Self| s.bad += 1;
        if m.is::<Image>() {
            self.image(m);
        } else if m.is::<NavAction>() {
            match m.decode::<NavAction>() {
                Ok(a) => self.start(a.episode, a.r#move, a.probabilities),
                Err(_) => bad(self),
            }
        } else if m.is::<MoveCommand>() {
            match m.decode::<MoveCommand>() {
                Ok(c) => self.start(c.episode, c.r#move, [f32::NAN; NUM_ACTIONS]),
                Err(_) => bad(self),
            }
        } else if m.is::<MoveStatus>() {
            match m.decode::<MoveStatus>() {
                Ok(s) => self.status(&s),
                Err(_) => bad(self),
            }
        } else if m.is::<MoveLabels>() {
            match m.decode::<MoveLabels>() {
                Ok(l) => {
                    let l = crate::ros::nav::labels_of(&l);
                    self.labels = Some(l);
                    self.ep.on_labels(l);
                }
                Err(_) => bad(self),
            }
        } else if m.is::<BumpEvent>() {
            // As radae_node: a bump stops the frames; the move's statuses give its outcome.
            match m.decode::<BumpEvent>() {
                Ok(_) => self.ep.on_bump(),
                Err(_) => bad(self),
            }
        }
    }
}

/// Picks the camera topic: the one asked for, else the only Image topic, else the first one
/// ending in `image_raw`.
fn choose_image_topic(path: &Path, asked: Option<&str>) -> Result<Option<String>, String> {
    if let Some(t) = asked {
        return Ok(Some(t.to_string()));
    }
    let mut topics: Vec<String> = Vec::new();
    for m in messages(path).map_err(|e| e.to_string())? {
        let Ok(m) = m else { break };
        if m.is::<Image>() && !topics.contains(&m.topic) {
            topics.push(m.topic);
        }
    }
    Ok(match topics.len() {
        0 | 1 => topics.pop(),
        _ => topics
            .iter()
            .find(|t| t.ends_with("image_raw"))
            .cloned()
            .or_else(|| topics.first().cloned()),
    })
}

/// The episodes of a bag, the counts of [`ReplayReport::counts`], and why reading stopped
/// early, if it did.
pub type BagEpisodes = (Vec<RecordedEpisode>, (u64, u64, u64), Option<String>);

/// Reads the bag's episodes (see the module documentation).
pub fn read_episodes(
    path: &Path,
    image_topic: Option<&str>,
    batch: usize,
) -> Result<BagEpisodes, String> {
    let topic = choose_image_topic(path, image_topic)?;
    let mut eps = Episodes::new(topic, batch);
    let mut count = 0u64;
    let mut warning = None;
    for m in messages(path).map_err(|e| e.to_string())? {
        match m {
            Ok(m) => {
                count += 1;
                eps.feed(&m);
            }
            Err(e) => {
                warning = Some(format!("reading stopped after {count} messages: {e}"));
                break;
            }
        }
    }
    Ok((eps.done, (count, eps.images_used, eps.bad), warning))
}

/// Replays the bag at `path` through a fresh learner.
pub fn replay(path: &Path, opts: &ReplayOptions) -> Result<ReplayReport, String> {
    // The method's loop, but the bag's escapes and recovery turns are the truth: the
    // replayed learner takes the robot's moves.
    let nav_cfg = NavConfig {
        escape: false,
        ..opts.method.nav()
    };
    let (episodes, counts, warning) =
        read_episodes(path, opts.image_topic.as_deref(), nav_cfg.batch_size)?;
    if episodes.is_empty() {
        return Err(format!(
            "{}: no episodes found (needs radae_nav/NavAction or MoveCommand, and MoveStatus)",
            path.display()
        ));
    }
    let mut learner: Box<dyn Learner + Send> = super::models::build(
        opts.model,
        opts.layers,
        opts.seed,
        opts.method,
        &opts.tuning,
    )?
    .ok_or_else(|| {
        format!(
            "model {} does not learn: replay radae, sdae or lr",
            opts.model.name()
        )
    })?;
    let mut nav = Navigator::new(
        nav_cfg.validate().map_err(|e| e.to_string())?,
        opts.seed ^ 0x5EED_0001,
    );
    let mut run = RunResult::empty(opts.model, opts.layers, opts.seed);
    let wall = Instant::now();
    let (mut bumps, mut p_replay, mut p_recorded) = (vec![], vec![], vec![]);
    let mut classified = Classifications::new(episodes.len(), opts.seed);
    for (i, e) in episodes.iter().enumerate() {
        let t1 = Instant::now();
        nav.next_decision(
            Some(learner.as_ref()),
            e.images.clone(),
            e.labels,
            e.image_labels.clone(),
        );
        // The robot's move, whatever this learner would have chosen.
        nav.override_action(e.action);
        let predict_ms = t1.elapsed().as_secs_f64() * 1e3;
        let t0 = Instant::now();
        let rec = nav.finish_episode(Some(learner.as_mut()), e.bumped);
        let train_ms = t0.elapsed().as_secs_f64() * 1e3;
        let adaptation = rec.report.as_ref().and_then(|r| r.adaptation);
        run.adaptations.add(adaptation);
        p_replay.push(rec.bump_weight());
        p_recorded.push(bump_weight(e.recorded_probs[e.action.index()]));
        bumps.push(e.bumped);
        run.bumps += e.bumped as usize;
        let sizes = learner.layer_sizes();
        run.train_ms.push(train_ms);
        run.predict_ms.push(predict_ms);
        run.rows.push(EpisodeRow {
            episode: e.episode as usize,
            action: e.action.letter(),
            probs: rec.probs,
            bumped: e.bumped,
            adaptation: adaptation.map_or("", Adaptation::name).into(),
            layer_sizes: sizes.clone(),
            train_ms,
            predict_ms,
            pose: [f64::NAN; 3],
            free_moves: None,
        });
        run.layer_sizes.push(sizes);
        if let Some(image) = e.images.last().filter(|_| classified.wants(i)) {
            classified.offer(Frame {
                episode: i,
                action: e.action,
                probs: rec.probs,
                bumped: e.bumped,
                image: image.clone(),
            });
        }
    }
    let w = windows(&bumps, &p_replay, WINDOW);
    run.l_nw_windows = w.iter().map(|x| x.l_nw).collect();
    run.l_w_windows = w.iter().map(|x| x.l_w).collect();
    run.wall_s = wall.elapsed().as_secs_f64();
    let recorded_l_w_windows = windows(&bumps, &p_recorded, WINDOW)
        .iter()
        .map(|x| x.l_w)
        .collect();
    let n = episodes.len();
    let runs = vec![run];
    let summary = summarize(&runs, n);
    Ok(ReplayReport {
        episodes,
        results: Results {
            nav: nav_cfg,
            method: opts.method,
            tuning: opts.tuning,
            learners: Vec::new(),
            world: format!("replay of {}", path.display()),
            start: 1,
            episodes: n,
            runs,
            summary,
        },
        recorded_l_w_windows,
        counts,
        warning,
        classifications: classified,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bag::reader::Encoding;
    use crate::ros::msg::to_cdr;
    use crate::ros::Message;

    fn msg<M: Message>(topic: &str, t: u64, m: &M) -> BagMessage {
        BagMessage {
            topic: topic.into(),
            type_name: M::TYPE_NAME.into(),
            time_ns: t,
            encoding: Encoding::Cdr,
            data: to_cdr(m).unwrap(),
        }
    }

    fn image(v: u8) -> Image {
        Image {
            height: 96,
            width: 128,
            encoding: "mono8".into(),
            step: 128,
            data: vec![v; 128 * 96],
            ..Default::default()
        }
    }

    #[test]
    fn episodes_from_messages() {
        let mut e = Episodes::new(None, 5);
        let mut t = 0u64;
        let mut next = || {
            t += 100_000_000;
            t
        };
        // Standing frames, then move 0 (straight) completes with 12 frames, then move 1
        // (left) bumps; frames while reversing are ignored.
        for v in 0..7 {
            e.feed(&msg("/camera/image_raw", next(), &image(v)));
        }
        let a = |ep, mv| NavAction {
            episode: ep,
            r#move: mv,
            probabilities: [0.1, 0.2, 0.3],
            ..Default::default()
        };
        // A status names its move as well as its episode (as safety_node's do).
        let st = |ep, mv, s| MoveStatus {
            episode: ep,
            r#move: mv,
            status: s,
            ..Default::default()
        };
        e.feed(&msg("/action", next(), &a(0, 1)));
        for v in 10..22 {
            e.feed(&msg("/camera/image_raw", next(), &image(v)));
        }
        e.feed(&msg("/move_status", next(), &st(0, 1, 0)));
        e.feed(&msg("/action", next(), &a(1, 0)));
        e.feed(&msg("/action", next(), &a(1, 0))); // repeated: ignored
        e.feed(&msg("/move_status", next(), &st(1, 0, 1)));
        e.feed(&msg("/camera/image_raw", next(), &image(99)));
        e.feed(&msg("/move_status", next(), &st(1, 0, 2)));
        assert_eq!(e.done.len(), 2);
        let (a0, a1) = (&e.done[0], &e.done[1]);
        assert_eq!((a0.action, a0.bumped), (Action::Straight, false));
        // The first batch of standing frames: radae_node decides as soon as it has one.
        assert_eq!(a0.images.len(), 5);
        assert_eq!(a0.images[0].pixels()[0], 0);
        assert_eq!((a1.action, a1.bumped), (Action::Left, true));
        // 12 frames -> 2 whole batches -> the later one.
        assert_eq!(a1.images.len(), 5);
        assert_eq!(a1.images[0].pixels()[0], 17);
        assert_eq!(e.ep.phase(), crate::nav::episode::Phase::Still);
        assert_eq!(e.bad, 0);
    }

    #[test]
    fn recovery_turns_are_not_episodes_and_aborted_moves_are() {
        let mut e = Episodes::new(None, 5);
        let mut t = 0u64;
        let mut next = || {
            t += 100_000_000;
            t
        };
        let cmd = |ep, mv| MoveCommand {
            episode: ep,
            r#move: mv,
            ..Default::default()
        };
        let st = |ep, mv, s| MoveStatus {
            episode: ep,
            r#move: mv,
            status: s,
            ..Default::default()
        };
        for v in 0..5 {
            e.feed(&msg("/camera/image_raw", next(), &image(v)));
        }
        e.feed(&msg("/cmd", next(), &cmd(0, 1)));
        for v in 10..22 {
            e.feed(&msg("/camera/image_raw", next(), &image(v)));
        }
        // Aborted: an episode without a bump, and the next decision waits for still frames.
        e.feed(&msg("/st", next(), &st(0, 1, MoveStatus::STATUS_ABORTED)));
        e.feed(&msg("/cmd", next(), &cmd(1, MoveCommand::MOVE_RECOVERY)));
        for v in 30..40 {
            e.feed(&msg("/camera/image_raw", next(), &image(v)));
        }
        e.feed(&msg("/st", next(), &st(1, 3, MoveStatus::STATUS_COMPLETED)));
        e.feed(&msg("/cmd", next(), &cmd(1, 2)));
        e.feed(&msg("/st", next(), &st(1, 2, MoveStatus::STATUS_COMPLETED)));
        assert_eq!(e.bad, 0, "a recovery command is not undecodable");
        assert_eq!(e.done.len(), 2);
        assert!(!e.done[0].bumped);
        assert_eq!(e.done[1].action, Action::Right);
        // The still frames after the abort (the last 5 of the turn's), not the move's.
        assert_eq!(e.done[1].images.len(), 5);
        assert_eq!(e.done[1].images[0].pixels()[0], 35);
    }
}
