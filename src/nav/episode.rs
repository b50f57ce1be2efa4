//! The episode state machine of Algorithm 1, fed by events: which frames label a decision,
//! when to wait for still frames, when to turn out of a trap. The in-process experiment
//! (frames from the simulator) and `radae_node` (frames from camera/image_raw, move ends from
//! radae/move_status) both drive it, so the two cannot drift apart.
//!
//! ```
//! use radae_nav::checked::Validate;
//! use radae_nav::nav::episode::{EpisodeLoop, Next, STILL_FRAMES};
//! use radae_nav::nav::{NavConfig, Navigator};
//! use radae_nav::preprocess::{Observation, INPUT_DIM};
//! use radae_nav::learn::model::Model;
//! use radae_nav::Action;
//!
//! let nav = Navigator::new(NavConfig::default().validate().unwrap(), 1);
//! let mut ep = EpisodeLoop::new(nav);
//! let mut model = Model::lr(1);
//! let frame = || Observation::from_pixels(vec![128; INPUT_DIM]).unwrap();
//! // Standing at the start pose: still frames first, then the first decision (S).
//! let mut next = Next::Wait;
//! for _ in 0..STILL_FRAMES {
//!     next = ep.on_frame(frame());
//! }
//! let Next::Decide(images) = next else { panic!("still frames make a decision") };
//! assert_eq!(ep.decide(Some(&model), images).decision().unwrap().action, Action::Straight);
//! ep.started();
//! for _ in 0..30 {
//!     ep.on_frame(frame()); // 10 Hz frames while the move runs
//! }
//! let (rec, next) = ep.finish(Some(&mut model), false, false);
//! assert!(!rec.bumped);
//! // A completed move decides at once from the later half of its frames.
//! assert!(matches!(next, Next::Decide(ref imgs) if imgs.len() == 15));
//! ```

use super::navigator::{decision_images, Choice, EpisodeRecord, Navigator, RECOVERY_TURN};
use crate::learn::{Labels, Learner};
use crate::preprocess::Observation;

/// Frames a decision at a pose reached by a reverse (or at the start) is made from: one
/// batch, 0.5 s at 10 Hz.
pub const STILL_FRAMES: usize = 5;

/// Where the loop stands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Standing still, collecting frames for the next decision.
    Still,
    /// A decision was made and not yet started ([`EpisodeLoop::started`]).
    Decided,
    /// A move is running; its frames are kept until a bump.
    Moving,
    /// The move bumped: stopping and reversing; frames are ignored.
    Bumped,
    /// A recovery turn is running; frames are ignored.
    Recovering,
}

/// What the world side must do next.
#[derive(Debug, Clone, PartialEq)]
pub enum Next {
    /// Nothing yet (keep feeding frames / wait for the move's end).
    Wait,
    /// Decide from these images ([`EpisodeLoop::decide`]), then start the move.
    Decide(Vec<Observation>),
    /// Turn in place by this angle (rad, counter-clockwise), then call
    /// [`EpisodeLoop::recovery_done`].
    Recover(f64),
}

/// Algorithm 1 as events: a [`Navigator`] plus the frames of the running move.
#[derive(Debug, Clone)]
pub struct EpisodeLoop {
    nav: Navigator,
    phase: Phase,
    frames: Vec<Observation>,
    /// The latest laser labels when each of `frames` arrived.
    frame_labels: Vec<Option<Labels>>,
    /// Those of the images of the last [`Next::Decide`].
    decide_labels: Vec<Option<Labels>>,
    still_frames: usize,
    labels: Option<Labels>,
}

impl EpisodeLoop {
    /// A loop standing at its start pose, waiting for [`STILL_FRAMES`] frames.
    pub fn new(nav: Navigator) -> Self {
        EpisodeLoop {
            nav,
            phase: Phase::Still,
            frames: Vec::new(),
            frame_labels: Vec::new(),
            decide_labels: Vec::new(),
            still_frames: STILL_FRAMES,
            labels: None,
        }
    }

    /// The navigator (episode index, pending decision).
    pub fn navigator(&self) -> &Navigator {
        &self.nav
    }

    /// The navigator, for reference policies that override the decision.
    pub fn navigator_mut(&mut self) -> &mut Navigator {
        &mut self.nav
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// One preprocessed camera frame (10 Hz), seen with the latest laser labels given by
    /// [`EpisodeLoop::on_labels`]. While standing still it may complete the images of the
    /// next decision.
    pub fn on_frame(&mut self, obs: Observation) -> Next {
        match self.phase {
            Phase::Still => {
                self.push(obs);
                if self.frames.len() >= self.still_frames {
                    self.decide_labels = std::mem::take(&mut self.frame_labels);
                    Next::Decide(std::mem::take(&mut self.frames))
                } else {
                    Next::Wait
                }
            }
            Phase::Moving => {
                self.push(obs);
                Next::Wait
            }
            Phase::Decided | Phase::Bumped | Phase::Recovering => Next::Wait,
        }
    }

    /// The laser labels the images of the last [`Next::Decide`] were seen with, one per
    /// image (until [`EpisodeLoop::decide`] takes them).
    pub fn decision_image_labels(&self) -> &[Option<Labels>] {
        &self.decide_labels
    }

    fn push(&mut self, obs: Observation) {
        self.frames.push(obs);
        self.frame_labels.push(self.labels);
    }

    fn clear_frames(&mut self) {
        self.frames.clear();
        self.frame_labels.clear();
    }

    /// The laser's labels of L, S and R from the latest scan
    /// ([`crate::safety::corridor`]): the next decision takes the latest ones given since
    /// its move began (with [`crate::nav::navigator::Supervision::Laser`]).
    pub fn on_labels(&mut self, labels: Labels) {
        self.labels = Some(labels);
    }

    /// Chooses the next move from `images`: S on the first episode (Algorithm 1), eq. 5 on
    /// `learner`'s probabilities after, a uniform draw without a learner; or an escape
    /// turn (then call [`EpisodeLoop::recovery_done`] when it ends).
    pub fn decide<L: Learner + ?Sized>(
        &mut self,
        learner: Option<&L>,
        images: Vec<Observation>,
    ) -> Choice<'_> {
        self.clear_frames();
        let labels = self.labels;
        // The labels the images were seen with, if these are the images this loop gave.
        let per_image = std::mem::take(&mut self.decide_labels);
        let choice = self.nav.next_decision(learner, images, labels, per_image);
        self.phase = match choice {
            Choice::Move(_) => Phase::Decided,
            Choice::Escape(_) => Phase::Recovering,
        };
        choice
    }

    /// The decided move began: its frames are collected from now on, and labels given
    /// before it no longer describe the robot's pose.
    pub fn started(&mut self) {
        self.phase = Phase::Moving;
        self.clear_frames();
        self.labels = None;
    }

    /// The move bumped: frames after this do not belong to the decision.
    pub fn on_bump(&mut self) {
        if self.phase == Phase::Moving {
            self.phase = Phase::Bumped;
        }
    }

    /// The move ended (completed, or bumped and the reverse ended; `aborted`: timed out or
    /// refused). Trains the head of the move taken (Algorithm 1) and says what comes next:
    /// a recovery turn when trapped, still frames after a reverse or an abort or too short
    /// a move, else a decision from the later half of the move's frames.
    ///
    /// # Panics
    /// If no decision is pending.
    pub fn finish<L: Learner + ?Sized>(
        &mut self,
        learner: Option<&mut L>,
        bumped: bool,
        aborted: bool,
    ) -> (EpisodeRecord, Next) {
        let rec = self.nav.finish_episode(learner, bumped);
        let frames = std::mem::take(&mut self.frames);
        let frame_labels = std::mem::take(&mut self.frame_labels);
        let batch = self.nav.batch_size();
        if self.nav.needs_recovery() {
            self.phase = Phase::Recovering;
            return (rec, Next::Recover(RECOVERY_TURN));
        }
        if bumped || aborted || frames.len() < batch {
            self.phase = Phase::Still;
            return (rec, Next::Wait);
        }
        self.phase = Phase::Decided;
        let images = decision_images(&frames, batch);
        self.decide_labels = frame_labels[frames.len() - images.len()..].to_vec();
        (rec, Next::Decide(images))
    }

    /// A recovery turn began that this loop did not ask for (the robot of a bag being
    /// replayed, whose trap rule may differ): frames are ignored until
    /// [`EpisodeLoop::recovery_done`].
    pub fn recovery_started(&mut self) {
        self.phase = Phase::Recovering;
        self.clear_frames();
    }

    /// The recovery turn ended (however it ended): collect still frames afresh; labels
    /// given before or during the turn no longer describe the robot's heading.
    pub fn recovery_done(&mut self) {
        self.nav.recovered();
        self.phase = Phase::Still;
        self.clear_frames();
        self.labels = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Action;
    use crate::checked::Validate;
    use crate::nav::NavConfig;
    use crate::preprocess::INPUT_DIM;

    fn obs(v: u8) -> Observation {
        Observation::from_pixels(vec![v; INPUT_DIM]).unwrap()
    }

    fn still(ep: &mut EpisodeLoop) -> Vec<Observation> {
        for i in 0..STILL_FRAMES {
            if let Next::Decide(imgs) = ep.on_frame(obs(i as u8)) {
                return imgs;
            }
        }
        panic!("no decision after {STILL_FRAMES} still frames");
    }

    #[test]
    fn bumps_wait_for_still_frames_and_traps_turn() {
        let nav = Navigator::new(NavConfig::default().validate().unwrap(), 3);
        let mut ep = EpisodeLoop::new(nav);
        let imgs = still(&mut ep);
        assert_eq!(imgs.len(), STILL_FRAMES);
        assert_eq!(
            ep.decide::<crate::learn::model::Model>(None, imgs)
                .decision()
                .unwrap()
                .action,
            Action::Straight
        );
        ep.started();
        ep.on_frame(obs(9));
        ep.on_bump();
        // Frames during the reverse are ignored.
        assert_eq!(ep.on_frame(obs(10)), Next::Wait);
        assert_eq!(ep.phase(), Phase::Bumped);
        for k in 0..3 {
            let (rec, next) = ep.finish::<crate::learn::model::Model>(None, true, false);
            assert!(rec.bumped);
            if k < 2 {
                assert_eq!(next, Next::Wait, "after a bump: still frames");
                let imgs = still(&mut ep);
                ep.decide::<crate::learn::model::Model>(None, imgs);
                ep.started();
            } else {
                assert_eq!(next, Next::Recover(RECOVERY_TURN), "three bumps in a row");
                assert_eq!(ep.on_frame(obs(1)), Next::Wait);
                ep.recovery_done();
                assert!(!ep.navigator().needs_recovery());
                assert_eq!(still(&mut ep).len(), STILL_FRAMES);
            }
        }
    }

    #[test]
    fn short_moves_take_still_frames() {
        let nav = Navigator::new(NavConfig::default().validate().unwrap(), 3);
        let mut ep = EpisodeLoop::new(nav);
        let imgs = still(&mut ep);
        ep.decide::<crate::learn::model::Model>(None, imgs);
        ep.started();
        ep.on_frame(obs(1));
        let (_, next) = ep.finish::<crate::learn::model::Model>(None, false, false);
        assert_eq!(next, Next::Wait);
        assert_eq!(ep.phase(), Phase::Still);
    }
}
