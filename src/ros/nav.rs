//! The package's own messages (msg/) built from the navigation loop's values: the one place
//! that says which MoveStatus a safety event is, or what a NavAction carries. `safety_node`,
//! `radae_node` and the experiment's recording ([`crate::experiment::recording`]) all use
//! these, so a bag of an in-process run reads like a bag of the nodes.
//!
//! ```
//! use radae_nav::ros::msg::builtin_interfaces::Time;
//! use radae_nav::ros::msg::radae_nav::MoveStatus;
//! use radae_nav::ros::nav::event_messages;
//! use radae_nav::safety::SafetyEvent;
//! use radae_nav::geometry::Pose2D;
//! use radae_nav::Action;
//!
//! let ev = SafetyEvent::MoveCompleted { action: Action::Left, pose: Pose2D::new(1.0, 0.0, 0.0) };
//! let m = event_messages(&ev, 7, 0, Time::from_secs(2.5));
//! let st = m.status.unwrap();
//! assert_eq!((st.episode, st.status), (7, MoveStatus::STATUS_COMPLETED));
//! assert!(m.bump.is_none());
//! ```

use super::convert::header;
use super::diagnostics::{self, Level, StatusBuilder};
use super::msg::builtin_interfaces::Time;
use super::msg::diagnostic_msgs::DiagnosticArray;
use super::msg::radae_nav::{
    BumpEvent, EpisodeResult, MoveCommand, MoveLabels, MoveStatus, NavAction,
};
use crate::learn::Labels;
use crate::nav::episode::{EpisodeLoop, Phase};
use crate::nav::metrics::WindowMetrics;
use crate::nav::select::SelectionRule;
use crate::nav::{Decision, EpisodeRecord};
use crate::safety::{CorridorLabels, SafetyEvent};
use crate::sim::GroundTruth;

/// The frame the package's own messages are stamped in.
pub const BASE_FRAME: &str = "base_link";

/// NavAction's `rule` code of an eq. 5 branch.
pub fn rule_code(r: SelectionRule) -> u8 {
    match r {
        SelectionRule::RandomAll => NavAction::RULE_RANDOM_ALL,
        SelectionRule::Single => NavAction::RULE_SINGLE,
        SelectionRule::RandomConfident => NavAction::RULE_RANDOM_CONFIDENT,
        SelectionRule::LeastConfident => NavAction::RULE_LEAST_CONFIDENT,
        SelectionRule::First => NavAction::RULE_FIRST,
        SelectionRule::MostConfident => NavAction::RULE_MOST_CONFIDENT,
    }
}

/// The NavAction announcing decision `d` of episode `episode`.
pub fn nav_action(stamp: Time, episode: u32, d: &Decision) -> NavAction {
    NavAction {
        header: header(stamp, BASE_FRAME),
        episode,
        r#move: d.action.index() as u8,
        rule: rule_code(d.rule),
        probabilities: d.probs,
    }
}

/// The MoveLabels safety_node publishes for the laser's verdict `c` (stamped with its
/// scan's stamp).
pub fn move_labels(c: &CorridorLabels) -> MoveLabels {
    MoveLabels {
        header: header(Time::from_secs(c.stamp), BASE_FRAME),
        free: c.free,
        clearance: c.clearance.map(|d| d as f32),
    }
}

/// A MoveLabels message as the learner's labels (every move labelled).
pub fn labels_of(m: &MoveLabels) -> Labels {
    Labels(m.free.map(Some))
}

/// What safety_node publishes for one safety event.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EventMessages {
    /// On `radae/bump`, before the status (a bump stops the move).
    pub bump: Option<BumpEvent>,
    /// On `radae/move_status`.
    pub status: Option<MoveStatus>,
}

/// The messages of safety event `ev` during move `mv` (MOVE_*) of `episode`, stamped
/// `stamp`; the bump keeps its own scan stamp. Events radae_node need not hear (a move
/// started, the watchdog) give none.
pub fn event_messages(ev: &SafetyEvent, episode: u32, mv: u8, stamp: Time) -> EventMessages {
    let status = |code: u8, detail: String| MoveStatus {
        header: header(stamp, BASE_FRAME),
        episode,
        r#move: mv,
        status: code,
        detail,
    };
    match ev {
        SafetyEvent::MoveCompleted { .. } => EventMessages {
            bump: None,
            status: Some(status(MoveStatus::STATUS_COMPLETED, String::new())),
        },
        SafetyEvent::Bumped(b) => EventMessages {
            bump: Some(BumpEvent {
                header: header(Time::from_secs(b.stamp), BASE_FRAME),
                distance: b.distance as f32,
                bearing: b.bearing as f32,
                interrupted_move: mv,
            }),
            status: Some(status(MoveStatus::STATUS_BUMPED, String::new())),
        },
        SafetyEvent::ReverseFinished { position_error, .. } => EventMessages {
            bump: None,
            status: Some(status(
                MoveStatus::STATUS_REVERSE_FINISHED,
                format!("{position_error:.3} m from the last safe pose"),
            )),
        },
        SafetyEvent::ReverseFailed {
            reason,
            position_error,
            ..
        } => EventMessages {
            bump: None,
            status: Some(status(
                MoveStatus::STATUS_REVERSE_FAILED,
                format!("{reason:?}, {position_error:.3} m from the last safe pose"),
            )),
        },
        SafetyEvent::MoveTimedOut { .. } => EventMessages {
            bump: None,
            status: Some(status(MoveStatus::STATUS_ABORTED, "timed out".into())),
        },
        SafetyEvent::MoveCancelled { reason, .. } => EventMessages {
            bump: None,
            status: Some(status(
                MoveStatus::STATUS_ABORTED,
                format!("cancelled: {reason:?}"),
            )),
        },
        SafetyEvent::MoveStarted { .. }
        | SafetyEvent::WatchdogTripped { .. }
        | SafetyEvent::WatchdogCleared => EventMessages::default(),
    }
}

/// The move a navigator waits on: `radae_node`'s own, or the robot's in a bag that
/// `radae-nav replay` reads. [`AwaitedMove::on_status`] is the one reading of
/// `radae/move_status` into Algorithm 1's events ([`EpisodeLoop`]), so the node and the
/// replay cannot read a status differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AwaitedMove {
    /// Episode number of the move.
    pub episode: u32,
    /// Its MoveCommand `move` code (MOVE_LEFT .. MOVE_RECOVERY).
    pub mv: u8,
    /// Whether a BUMPED status came for it (the reverse then runs until its end).
    pub bumped: bool,
}

/// What one MoveStatus meant for the awaited move ([`AwaitedMove::on_status`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StatusOutcome {
    /// For another episode or move: ignored.
    Stale,
    /// The move bumped and the robot reverses; [`EpisodeLoop::on_bump`] was called.
    Bumped,
    /// The safety layer holds the move (STATUS_WAITING); it goes on later.
    Waiting,
    /// A status code this package does not know: ignored.
    Unknown(u8),
    /// The recovery turn ended; [`EpisodeLoop::recovery_done`] was called.
    Recovered,
    /// The move ended (completed, reverse finished or failed, or aborted): the caller
    /// ends the episode with [`EpisodeLoop::finish`]`(learner, bumped, aborted)`.
    Ended {
        /// The move bumped.
        bumped: bool,
        /// It ended without a result (timed out, refused).
        aborted: bool,
    },
}

impl AwaitedMove {
    /// Waiting on move `mv` (MOVE_*) of `episode`, not bumped yet.
    pub fn new(episode: u32, mv: u8) -> Self {
        AwaitedMove {
            episode,
            mv,
            bumped: false,
        }
    }

    /// Applies status `s` to the loop `ep`. A bumped move ends when its reverse does, so
    /// the frames taken while reversing never label a decision.
    pub fn on_status(&mut self, ep: &mut EpisodeLoop, s: &MoveStatus) -> StatusOutcome {
        if s.episode != self.episode || s.r#move != self.mv {
            return StatusOutcome::Stale;
        }
        let aborted = match s.status {
            MoveStatus::STATUS_BUMPED => {
                self.bumped = true;
                ep.on_bump();
                return StatusOutcome::Bumped;
            }
            MoveStatus::STATUS_COMPLETED
            | MoveStatus::STATUS_REVERSE_FINISHED
            | MoveStatus::STATUS_REVERSE_FAILED => false,
            MoveStatus::STATUS_ABORTED => true,
            MoveStatus::STATUS_WAITING => return StatusOutcome::Waiting,
            other => return StatusOutcome::Unknown(other),
        };
        if self.mv == MoveCommand::MOVE_RECOVERY || ep.phase() == Phase::Recovering {
            ep.recovery_done();
            return StatusOutcome::Recovered;
        }
        StatusOutcome::Ended {
            bumped: self.bumped,
            aborted,
        }
    }
}

/// The EpisodeResult of `rec`: its outcome, its weight in L_W, and the last complete
/// window's L_NW and L_W (NaN before the first window closes).
pub fn episode_result(
    stamp: Time,
    rec: &EpisodeRecord,
    last_window: Option<&WindowMetrics>,
    train_ms: f64,
    predict_ms: f64,
) -> EpisodeResult {
    let (l_nw, l_w) = last_window.map_or((f32::NAN, f32::NAN), |w| (w.l_nw as f32, w.l_w as f32));
    EpisodeResult {
        header: header(stamp, BASE_FRAME),
        episode: rec.index as u32,
        r#move: rec.action.index() as u8,
        collided: rec.bumped,
        weighted_bump: if rec.bumped { rec.bump_weight() } else { 0.0 },
        l_nw,
        l_w,
        train_ms: train_ms as f32,
        predict_ms: predict_ms as f32,
    }
}

/// The /diagnostics message of `truth`, in a status named `<node>: ground truth` (what
/// `sim_node` publishes at 1 Hz).
pub fn ground_truth_diagnostics(node: &str, stamp: Time, truth: &GroundTruth) -> DiagnosticArray {
    let p = truth.pose;
    let status = StatusBuilder::new(
        format!("{node}: ground truth"),
        Level::Ok,
        format!("{} contacts", truth.contacts),
    )
    .hardware_id("simulator")
    .with("contacts", truth.contacts)
    .with("in_contact", truth.in_contact)
    .with("clearance", format!("{:.4}", truth.clearance))
    .with("x", format!("{:.4}", p.x))
    .with("y", format!("{:.4}", p.y))
    .with("theta", format!("{:.4}", p.theta))
    .with("sim_time", format!("{:.3}", truth.sim_time));
    diagnostics::array(stamp, vec![status.build()])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::action::Action;
    use crate::checked::Validate;
    use crate::geometry::Pose2D;
    use crate::safety::BumpEvent as Bump;

    #[test]
    fn a_bump_gives_the_event_then_the_status() {
        let ev = SafetyEvent::Bumped(Bump {
            stamp: 3.25,
            distance: 0.2,
            bearing: -0.1,
            interrupted: Action::Right,
            motion: crate::safety::Motion::Forward,
        });
        let m = event_messages(&ev, 4, NavAction::MOVE_RIGHT, Time::from_secs(3.5));
        let b = m.bump.unwrap();
        assert_eq!(b.header.stamp, Time::from_secs(3.25), "the scan's stamp");
        assert_eq!(b.interrupted_move, NavAction::MOVE_RIGHT);
        assert!((b.distance - 0.2).abs() < 1e-6);
        let s = m.status.unwrap();
        assert_eq!((s.episode, s.status), (4, MoveStatus::STATUS_BUMPED));
        let none = event_messages(
            &SafetyEvent::MoveStarted {
                action: Action::Straight,
                start: Pose2D::new(0.0, 0.0, 0.0),
            },
            4,
            1,
            Time::from_secs(1.0),
        );
        assert_eq!(none, EventMessages::default());
    }

    #[test]
    fn statuses_end_a_bumped_move_with_its_reverse() {
        use crate::nav::episode::Next;
        use crate::nav::{NavConfig, Navigator};
        use crate::preprocess::{Observation, INPUT_DIM};
        type L = crate::learn::model::Model;
        let mut ep = EpisodeLoop::new(Navigator::new(NavConfig::default().validate().unwrap(), 1));
        let frame = || Observation::from_pixels(vec![7; INPUT_DIM]).unwrap();
        let imgs = (0..5).map(|_| frame()).collect();
        ep.decide::<L>(None, imgs);
        ep.started();
        let st = |episode, mv, status| MoveStatus {
            episode,
            r#move: mv,
            status,
            ..Default::default()
        };
        let mut aw = AwaitedMove::new(0, MoveCommand::MOVE_STRAIGHT);
        let stale = st(1, MoveCommand::MOVE_STRAIGHT, MoveStatus::STATUS_COMPLETED);
        assert_eq!(aw.on_status(&mut ep, &stale), StatusOutcome::Stale);
        let other_move = st(0, MoveCommand::MOVE_LEFT, MoveStatus::STATUS_COMPLETED);
        assert_eq!(aw.on_status(&mut ep, &other_move), StatusOutcome::Stale);
        let bumped = st(0, MoveCommand::MOVE_STRAIGHT, MoveStatus::STATUS_BUMPED);
        assert_eq!(aw.on_status(&mut ep, &bumped), StatusOutcome::Bumped);
        assert!(aw.bumped);
        assert_eq!(
            ep.phase(),
            Phase::Bumped,
            "frames while reversing are not kept"
        );
        assert_eq!(ep.on_frame(frame()), Next::Wait);
        let held = st(0, MoveCommand::MOVE_STRAIGHT, MoveStatus::STATUS_WAITING);
        assert_eq!(aw.on_status(&mut ep, &held), StatusOutcome::Waiting);
        assert_eq!(
            aw.on_status(&mut ep, &st(0, MoveCommand::MOVE_STRAIGHT, 99)),
            StatusOutcome::Unknown(99)
        );
        let back = st(
            0,
            MoveCommand::MOVE_STRAIGHT,
            MoveStatus::STATUS_REVERSE_FINISHED,
        );
        assert_eq!(
            aw.on_status(&mut ep, &back),
            StatusOutcome::Ended {
                bumped: true,
                aborted: false
            }
        );
        let (rec, _) = ep.finish::<L>(None, true, false);
        assert!(rec.bumped);
        // An aborted move ends unbumped and aborted; a recovery's end ends the recovery.
        ep.decide::<L>(None, vec![frame()]);
        ep.started();
        let mut aw = AwaitedMove::new(1, MoveCommand::MOVE_RIGHT);
        let abort = st(1, MoveCommand::MOVE_RIGHT, MoveStatus::STATUS_ABORTED);
        assert_eq!(
            aw.on_status(&mut ep, &abort),
            StatusOutcome::Ended {
                bumped: false,
                aborted: true
            }
        );
        ep.finish::<L>(None, false, true);
        ep.recovery_started();
        assert_eq!(ep.phase(), Phase::Recovering);
        let mut aw = AwaitedMove::new(2, MoveCommand::MOVE_RECOVERY);
        let done = st(2, MoveCommand::MOVE_RECOVERY, MoveStatus::STATUS_COMPLETED);
        assert_eq!(aw.on_status(&mut ep, &done), StatusOutcome::Recovered);
        assert_eq!(ep.phase(), Phase::Still);
    }

    #[test]
    fn ground_truth_reads_as_key_values() {
        let d = ground_truth_diagnostics(
            "/sim_node",
            Time::from_secs(2.0),
            &GroundTruth {
                contacts: 0,
                in_contact: false,
                clearance: 0.31234,
                pose: Pose2D::new(1.0, -2.5, 0.5),
                sim_time: 2.0,
            },
        );
        let st = &d.status[0];
        assert_eq!(st.name, "/sim_node: ground truth");
        let get = |k: &str| st.values.iter().find(|v| v.key == k).unwrap().value.clone();
        assert_eq!(get("contacts"), "0");
        assert_eq!(get("clearance"), "0.3123");
        assert_eq!(get("y"), "-2.5000");
    }

    #[test]
    fn episode_results_weigh_bumps_by_p_taken() {
        let rec = EpisodeRecord {
            index: 30,
            action: Action::Left,
            probs: [0.6, 0.2, 0.1],
            rule: SelectionRule::LeastConfident,
            bumped: true,
            labels: Labels::one(Action::Left, false),
            report: None,
        };
        let w = WindowMetrics {
            start: 0,
            l_nw: 12.0,
            l_w: 5.0,
        };
        let r = episode_result(Time::from_secs(1.0), &rec, Some(&w), 2.0, 0.5);
        assert_eq!((r.episode, r.r#move, r.collided), (30, 0, true));
        assert!((r.weighted_bump - 0.6).abs() < 1e-6);
        assert_eq!((r.l_nw, r.l_w), (12.0, 5.0));
        let first = EpisodeRecord {
            probs: [f32::NAN; 3],
            bumped: false,
            ..rec
        };
        assert_eq!(first.bump_weight(), 1.0);
        let r = episode_result(Time::from_secs(1.0), &first, None, 0.0, 0.0);
        assert_eq!(r.weighted_bump, 0.0);
        assert!(r.l_nw.is_nan());
    }
}
