//! [`SafetyLayer`]: the facade combining bump detection, move execution, the reverse to the
//! last safe pose, the watchdog and the velocity mux (paper, Algorithm 1 and section 5).
//!
//! It is driven by three inputs and one clock, and is the only producer of cmd_vel:
//!
//! - [`SafetyLayer::on_scan`] for every LaserScan: bump detection; on a bump it returns the
//!   stop command to publish at once, in the same callback;
//! - [`SafetyLayer::on_odometry`] for every odometry message: feedback and path recording;
//! - [`SafetyLayer::tick`] at the control rate: the final command;
//! - [`SafetyLayer::start_move`] from the learner (Algorithm 1, "Execute action").
//!
//! A node whose ROS clock may be simulated also passes the wall clock, with
//! [`SafetyLayer::on_scan_at`], [`SafetyLayer::on_odometry_at`] and [`SafetyLayer::tick_at`]
//! (use those three throughout, or the three above): the watchdog then holds the robot only
//! when data is old on the ROS clock and none has arrived for the timeout on the wall clock
//! (see [`super::watchdog`]). Without a wall clock the ROS clock stands in for it.
//!
//! Events ([`SafetyEvent`]) are queued and taken with [`SafetyLayer::take_events`].
//!
//! ```
//! use radae_nav::checked::Validate;
//! use radae_nav::safety::{SafetyConfig, SafetyEvent, SafetyLayer};
//! use radae_nav::sensors::{LaserScan, Odometry};
//! use radae_nav::Action;
//!
//! let cfg = SafetyConfig::default().validate().expect("valid config");
//! let mut layer = SafetyLayer::new(cfg);
//! // A 3-beam scan seeing nothing (+inf: no return, REP 117).
//! let scan = LaserScan {
//!     stamp: 0.0,
//!     angle_min: -0.1,
//!     angle_max: 0.1,
//!     angle_increment: 0.1,
//!     range_min: 0.02,
//!     range_max: 30.0,
//!     ranges: vec![f32::INFINITY; 3],
//!     ..LaserScan::default()
//! };
//! layer.on_odometry(&Odometry::default());
//! let outcome = layer.on_scan(&scan).expect("consistent scan");
//! assert!(outcome.stop.is_none());
//! layer.start_move(Action::Straight).expect("idle, with odometry");
//! let cmd = layer.tick(0.01); // publish this as cmd_vel
//! assert!(cmd.linear >= 0.0);
//! assert!(matches!(layer.take_events()[0], SafetyEvent::MoveStarted { .. }));
//! ```

use super::beams::Motion;
use super::config::ValidSafetyConfig;
use super::control::RateLimiter;
use super::detector::{BumpDetector, BumpEvent, ScanError, ScanReading};
use super::diagnostics::Diagnostics;
use super::executor::{MoveExecutor, MoveStatus, ReverseExecutor, ReverseFailure, ReverseStatus};
use super::mux::{self, Source, TeleopInput};
use super::watchdog::{Freshness, Watchdog};
use crate::action::Action;
use crate::geometry::{Pose2D, Twist};
use crate::sensors::{LaserScan, Odometry};
use serde::{Deserialize, Serialize};

/// Why a move was cancelled without a result.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CancelReason {
    /// A teleoperation command took over.
    Teleop,
    /// [`SafetyLayer::cancel`] was called.
    Requested,
}

/// Something the learner or the node must know about.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SafetyEvent {
    /// A move began from `start`, the last safe pose.
    MoveStarted {
        /// The move.
        action: Action,
        /// Where it started.
        start: Pose2D,
    },
    /// A move reached its goal without a bump (Algorithm 1: label 1, new lastSafePos).
    MoveCompleted {
        /// The move.
        action: Action,
        /// Where it ended (the new last safe pose).
        pose: Pose2D,
    },
    /// A move was stopped by a bump (Algorithm 1: label 0); a reverse follows.
    Bumped(BumpEvent),
    /// The reverse reached the last safe pose within tolerance.
    ReverseFinished {
        /// Distance from the last safe position, m.
        position_error: f64,
        /// Heading difference, rad.
        heading_error: f64,
    },
    /// The reverse stopped short; the robot stands where it stopped, which becomes the pose
    /// the next move starts from.
    ReverseFailed {
        /// Why.
        reason: ReverseFailure,
        /// Distance from the last safe position, m.
        position_error: f64,
        /// Heading difference, rad.
        heading_error: f64,
    },
    /// A move did not finish within `move_timeout`; the robot was stopped where it is.
    MoveTimedOut {
        /// The move.
        action: Action,
        /// Where it stopped.
        pose: Pose2D,
    },
    /// A move was abandoned without a result.
    MoveCancelled {
        /// The move.
        action: Action,
        /// Why.
        reason: CancelReason,
    },
    /// Scans or odometry went stale: zero velocity until they return.
    WatchdogTripped {
        /// Age of the newest accepted scan on the ROS clock, s (`None`: never).
        scan_age: Option<f64>,
        /// Age of the newest odometry on the ROS clock, s (`None`: never).
        odom_age: Option<f64>,
        /// Wall time since a new scan arrived, s (`None`: never).
        scan_silence: Option<f64>,
        /// Wall time since new odometry arrived, s (`None`: never).
        odom_silence: Option<f64>,
    },
    /// Data is fresh again after a trip.
    WatchdogCleared,
}

/// The layer's state, as the node publishes it (radae_node waits while it is not `Idle`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SafetyState {
    /// Ready for a move.
    Idle,
    /// Executing a move.
    Moving(Action),
    /// Stopping and reversing to the last safe pose after a bump.
    Reversing,
    /// Scans or odometry are stale: holding zero velocity (overrides the others).
    Stale,
    /// A teleoperation command is in control.
    Teleop,
}

/// Why [`SafetyLayer::start_move`] refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error, Serialize, Deserialize)]
pub enum StartError {
    /// Another move or a reverse is in progress.
    #[error("busy: {0:?}")]
    Busy(SafetyState),
    /// No odometry yet: the start pose is unknown.
    #[error("no odometry received yet")]
    NoOdometry,
    /// A teleoperation command is in control.
    #[error("teleoperation is in control")]
    Teleop,
}

/// What an accepted scan did.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOutcome {
    /// The detector's reading (nearest distance per motion).
    pub reading: ScanReading,
    /// The bump this scan raised, if any.
    pub bump: Option<BumpEvent>,
    /// A command to publish immediately (a stop), if the scan requires one.
    pub stop: Option<Twist>,
}

#[derive(Debug, Clone)]
enum Mode {
    Idle,
    Moving(MoveExecutor),
    Reversing(ReverseExecutor),
}

/// The safety layer: the single place where bump detection, moves, reverses, the watchdog and
/// the velocity mux live (see the module documentation).
#[derive(Debug, Clone)]
pub struct SafetyLayer {
    cfg: ValidSafetyConfig,
    detector: BumpDetector,
    watchdog: Watchdog,
    teleop: TeleopInput,
    limiter: RateLimiter,
    mode: Mode,
    odom: Option<Odometry>,
    events: Vec<SafetyEvent>,
    diag: Diagnostics,
    last_safe: Option<Pose2D>,
    move_closest: f64,
    last_now: Option<f64>,
    last_wall: Option<f64>,
    output: (Twist, Source),
    teleop_in_control: bool,
}

impl SafetyLayer {
    /// A layer at rest, stale until the first scan and odometry arrive.
    pub fn new(cfg: ValidSafetyConfig) -> Self {
        SafetyLayer {
            detector: BumpDetector::new(cfg.clone()),
            watchdog: Watchdog::new(cfg.watchdog_timeout),
            teleop: TeleopInput::new(cfg.teleop_timeout),
            limiter: RateLimiter::new(
                cfg.max_linear_accel,
                cfg.max_angular_accel,
                cfg.max_linear_speed,
                cfg.max_angular_speed,
            ),
            mode: Mode::Idle,
            odom: None,
            events: Vec::new(),
            diag: Diagnostics::new(cfg.near_miss_bin_width, cfg.near_miss_bins),
            last_safe: None,
            move_closest: f64::INFINITY,
            last_now: None,
            last_wall: None,
            output: (Twist::ZERO, Source::Idle),
            teleop_in_control: false,
            cfg,
        }
    }

    /// The configuration in use.
    pub fn config(&self) -> &ValidSafetyConfig {
        &self.cfg
    }

    /// Handles one LaserScan. A rejected scan is counted and does not refresh the watchdog.
    /// On a bump (or a bump behind while reversing) `stop` is `Some(Twist::ZERO)`: publish it
    /// now rather than waiting for the next tick.
    pub fn on_scan(&mut self, scan: &LaserScan) -> Result<ScanOutcome, ScanError> {
        self.scan_in(scan, None)
    }

    /// [`SafetyLayer::on_scan`] for a scan that arrived at `wall` (wall clock, s).
    pub fn on_scan_at(&mut self, scan: &LaserScan, wall: f64) -> Result<ScanOutcome, ScanError> {
        self.scan_in(scan, Some(wall))
    }

    fn scan_in(&mut self, scan: &LaserScan, wall: Option<f64>) -> Result<ScanOutcome, ScanError> {
        let reading = match self.detector.process(scan) {
            Ok(r) => r,
            Err(e) => {
                self.diag.scans_rejected.count(&e);
                return Err(e);
            }
        };
        self.diag.scans_accepted += 1;
        let stamp = self.arrival(scan.stamp);
        self.watchdog.scan(stamp, self.wall_arrival(wall, stamp));
        self.diag.last_scan_stamp = self.watchdog.last_scan();
        let mut bump = None;
        let mut stop = None;
        match &mut self.mode {
            Mode::Moving(ex) => {
                let motion = ex.motion();
                if let Some(p) = reading.motion(motion).nearest {
                    self.move_closest = self.move_closest.min(p.distance);
                }
                if let Some(b) = reading.bump(motion, ex.action()) {
                    bump = Some(b);
                }
            }
            Mode::Reversing(rev) => {
                let r = reading.motion(Motion::Backward);
                if rev.motion() == Motion::Backward && r.blocked {
                    if let (Some(p), Some(o)) = (r.nearest, self.odom) {
                        rev.abort_bump_behind(reading.stamp, p, o.pose);
                        stop = Some(Twist::ZERO);
                    }
                }
            }
            Mode::Idle => {
                // Teleoperation, or the ramp-down after a cancelled move: whatever is moving
                // the robot, it does not move into a blocked direction.
                let (out, _) = self.output;
                if reading
                    .motion(Motion::of_command(out.linear, out.angular))
                    .blocked
                {
                    stop = Some(Twist::ZERO);
                }
            }
        }
        if let Some(b) = bump {
            self.bumped(b);
            stop = Some(Twist::ZERO);
        }
        if stop.is_some() {
            self.emergency_stop(scan.stamp);
            // Report the failed reverse now; the next tick would also do it.
            self.poll_reverse_end();
        }
        Ok(ScanOutcome {
            reading,
            bump,
            stop,
        })
    }

    /// Handles one odometry message: feedback for the moves, and the recorded path.
    pub fn on_odometry(&mut self, odom: &Odometry) {
        self.odometry_in(odom, None);
    }

    /// [`SafetyLayer::on_odometry`] for a message that arrived at `wall` (wall clock, s).
    pub fn on_odometry_at(&mut self, odom: &Odometry, wall: f64) {
        self.odometry_in(odom, Some(wall));
    }

    fn odometry_in(&mut self, odom: &Odometry, wall: Option<f64>) {
        let stamp = self.arrival(odom.stamp);
        self.watchdog
            .odometry(stamp, self.wall_arrival(wall, stamp));
        self.odom = Some(*odom);
        match &mut self.mode {
            Mode::Moving(ex) => ex.record(odom.pose),
            Mode::Reversing(rev) => rev.record(odom.pose),
            Mode::Idle => {}
        }
    }

    /// A teleoperation command stamped `stamp`; obeyed for `teleop_timeout` after it, above
    /// the learner and below the safety layer. It cancels a running move; it is ignored while
    /// a reverse runs, and never drives into a direction the detector has blocked.
    pub fn on_teleop(&mut self, cmd: Twist, stamp: f64) {
        self.teleop.set(cmd, self.arrival(stamp));
    }

    /// Starts a discrete move from the current odometry pose, which becomes the last safe
    /// pose (Algorithm 1: the move is reversed to it on a bump).
    pub fn start_move(&mut self, action: Action) -> Result<(), StartError> {
        self.start_with(|cfg, start| MoveExecutor::new(cfg, action, start))
    }

    /// Starts a recovery: a rotation in place by `angle` (rad, counter-clockwise positive)
    /// with no drive. The navigation loop asks for it when every move from the same safe
    /// pose keeps bumping (a robot facing a wall or in a corner); it is not an episode.
    /// It ends with [`SafetyEvent::MoveCompleted`] like a move, and is supervised the same
    /// way (a bump during the rotation stops it and reverses the rotation).
    pub fn start_recovery_turn(&mut self, angle: f64) -> Result<(), StartError> {
        self.start_with(|cfg, start| MoveExecutor::turn_in_place(cfg, angle, start))
    }

    fn start_with(
        &mut self,
        make: impl FnOnce(&ValidSafetyConfig, Pose2D) -> MoveExecutor,
    ) -> Result<(), StartError> {
        if !matches!(self.mode, Mode::Idle) {
            return Err(StartError::Busy(self.state()));
        }
        let Some(odom) = self.odom else {
            return Err(StartError::NoOdometry);
        };
        if self
            .last_now
            .is_some_and(|t| self.teleop.active(t).is_some())
        {
            return Err(StartError::Teleop);
        }
        let start = odom.pose;
        let ex = make(&self.cfg, start);
        let action = ex.action();
        self.mode = Mode::Moving(ex);
        self.last_safe = Some(start);
        self.move_closest = f64::INFINITY;
        self.events.push(SafetyEvent::MoveStarted { action, start });
        Ok(())
    }

    /// Abandons a running move (not a reverse: that always runs to its end). Returns whether
    /// a move was cancelled.
    pub fn cancel(&mut self) -> bool {
        if let Mode::Moving(ex) = &self.mode {
            self.events.push(SafetyEvent::MoveCancelled {
                action: ex.action(),
                reason: CancelReason::Requested,
            });
            self.diag.moves_cancelled += 1;
            self.mode = Mode::Idle;
            true
        } else {
            false
        }
    }

    /// One control step at `now`: the final cmd_vel, from the highest-priority source.
    pub fn tick(&mut self, now: f64) -> Twist {
        self.tick_in(now, None)
    }

    /// [`SafetyLayer::tick`] at `now` on the ROS clock and `wall` on the wall clock, s.
    pub fn tick_at(&mut self, now: f64, wall: f64) -> Twist {
        self.tick_in(now, Some(wall))
    }

    fn tick_in(&mut self, now: f64, wall: Option<f64>) -> Twist {
        self.last_now = Some(now);
        let wall = self.monotonic_wall(wall.unwrap_or(now));
        let fresh = self.check_watchdog(now, wall);
        let teleop = self.teleop_takeover(now);
        let odom = match (fresh, self.odom) {
            (Freshness::Fresh, Some(o)) => o,
            _ => {
                // Blind or open loop: stand still, and restart ramps from rest afterwards.
                match &mut self.mode {
                    Mode::Moving(ex) => ex.hold(now),
                    Mode::Reversing(rev) => rev.hold(now),
                    Mode::Idle => {}
                }
                return self.publish_stop(now);
            }
        };
        let Some((mut safety, learner)) = self.tick_mode(&odom, now) else {
            // The move bumped.
            return self.publish_stop(now);
        };
        if let (Some(t), Mode::Idle) = (teleop, &self.mode) {
            if self
                .detector
                .is_blocked(Motion::of_command(t.linear, t.angular))
            {
                self.diag.teleop_blocked_ticks += 1;
                safety = Some(Twist::ZERO);
            }
        }
        self.mux_output(safety, teleop, learner, now)
    }

    /// `wall`, or the last wall time if it is later: the wall clock never runs back,
    /// whatever the caller passes.
    fn monotonic_wall(&mut self, wall: f64) -> f64 {
        let wall = self.last_wall.map_or(wall, |w| w.max(wall));
        self.last_wall = Some(wall);
        wall
    }

    /// Asks the watchdog, reporting a trip or its clearing as an event.
    fn check_watchdog(&mut self, now: f64, wall: f64) -> Freshness {
        let was_stale = self.watchdog.is_stale();
        let trips = self.watchdog.trips();
        let fresh = self.watchdog.check(now, wall);
        if let Freshness::Stale {
            scan_age,
            odom_age,
            scan_silence,
            odom_silence,
        } = fresh
        {
            if self.watchdog.trips() > trips {
                self.events.push(SafetyEvent::WatchdogTripped {
                    scan_age,
                    odom_age,
                    scan_silence,
                    odom_silence,
                });
            }
        } else if was_stale && trips > 0 {
            self.events.push(SafetyEvent::WatchdogCleared);
        }
        self.diag.watchdog_trips = self.watchdog.trips();
        fresh
    }

    /// The live teleoperation command, if any; it cancels a running move.
    fn teleop_takeover(&mut self, now: f64) -> Option<Twist> {
        let teleop = self.teleop.active(now);
        self.teleop_in_control = teleop.is_some();
        if teleop.is_some() {
            if let Mode::Moving(ex) = &self.mode {
                self.events.push(SafetyEvent::MoveCancelled {
                    action: ex.action(),
                    reason: CancelReason::Teleop,
                });
                self.diag.moves_cancelled += 1;
                self.last_safe = self.odom.map(|o| o.pose);
                self.mode = Mode::Idle;
            }
        }
        teleop
    }

    /// Steps the running move or reverse with fresh odometry: the (safety, learner)
    /// commands it asks for, or None when the move bumped (the caller stops).
    fn tick_mode(&mut self, odom: &Odometry, now: f64) -> Option<(Option<Twist>, Option<Twist>)> {
        let mut safety = None;
        let mut learner = None;
        // A move heading into a direction the last scan blocked (e.g. started between scans,
        // or its phase just changed from rotating to driving) bumps now.
        if let Mode::Moving(ex) = &self.mode {
            let motion = ex.motion();
            if let Some(b) = self
                .detector
                .last_reading()
                .and_then(|r| r.bump(motion, ex.action()))
            {
                self.bumped(b);
                return None;
            }
        }
        match &mut self.mode {
            Mode::Moving(ex) => {
                let (cmd, status) = ex.tick(odom, now);
                match status {
                    // A phase change (rotation done, now driving) into a blocked direction.
                    MoveStatus::Running if self.detector.is_blocked(ex.motion()) => {
                        let b = self
                            .detector
                            .last_reading()
                            .and_then(|r| r.bump(ex.motion(), ex.action()));
                        if let Some(b) = b {
                            self.bumped(b);
                            return None;
                        }
                        learner = Some(cmd);
                    }
                    MoveStatus::Running => learner = Some(cmd),
                    MoveStatus::Completed => {
                        let action = ex.action();
                        self.move_ended_at(odom.pose);
                        self.events.push(SafetyEvent::MoveCompleted {
                            action,
                            pose: odom.pose,
                        });
                        self.diag.moves_completed += 1;
                        self.diag.near_miss.add(self.move_closest);
                    }
                    MoveStatus::TimedOut => {
                        let action = ex.action();
                        self.move_ended_at(odom.pose);
                        self.events.push(SafetyEvent::MoveTimedOut {
                            action,
                            pose: odom.pose,
                        });
                        self.diag.moves_timed_out += 1;
                        safety = Some(Twist::ZERO);
                    }
                    // Interruptions switch to Reversing where they happen.
                    MoveStatus::Interrupted(_) => safety = Some(Twist::ZERO),
                }
            }
            Mode::Reversing(rev) => {
                let (cmd, _) = rev.tick(odom, now);
                safety = Some(cmd);
                self.poll_reverse_end();
            }
            Mode::Idle => {}
        }
        Some((safety, learner))
    }

    /// A move ended (completed or timed out) at `pose`: the new last safe pose.
    fn move_ended_at(&mut self, pose: Pose2D) {
        self.last_safe = Some(pose);
        self.mode = Mode::Idle;
    }

    /// The mux's choice, rate-limited, unless it is a safety stop or would move into a
    /// direction the last scan blocked.
    fn mux_output(
        &mut self,
        safety: Option<Twist>,
        teleop: Option<Twist>,
        learner: Option<Twist>,
        now: f64,
    ) -> Twist {
        let (desired, source) = mux::select(safety, teleop, learner);
        if source == Source::Safety && desired == Twist::ZERO {
            return self.publish_stop(now);
        }
        let out = self.limiter.limit(desired, now);
        // Moves and reverses have their own checks; anything else (teleoperation, the ramp
        // after a cancel) must not move into a direction the last scan blocked.
        if matches!(source, Source::Teleop | Source::Idle)
            && self
                .detector
                .is_blocked(Motion::of_command(out.linear, out.angular))
        {
            return self.publish_stop(now);
        }
        self.output = (out, source);
        out
    }

    /// Takes the queued events, oldest first.
    pub fn take_events(&mut self) -> Vec<SafetyEvent> {
        std::mem::take(&mut self.events)
    }

    /// The state to publish.
    pub fn state(&self) -> SafetyState {
        if self.watchdog.is_stale() {
            return SafetyState::Stale;
        }
        match &self.mode {
            Mode::Moving(ex) => SafetyState::Moving(ex.action()),
            Mode::Reversing(_) => SafetyState::Reversing,
            Mode::Idle if self.teleop_in_control => SafetyState::Teleop,
            Mode::Idle => SafetyState::Idle,
        }
    }

    /// The last command produced and its source.
    pub fn output(&self) -> (Twist, Source) {
        self.output
    }

    /// The pose a bump would make the robot reverse to: the start of the current move, or
    /// where the last move, reverse or stop left the robot. `None` before the first move.
    pub fn last_safe_pose(&self) -> Option<Pose2D> {
        self.last_safe
    }

    /// The recorded path of the current move, if one is running.
    pub fn current_path(&self) -> Option<&[Pose2D]> {
        match &self.mode {
            Mode::Moving(ex) => Some(ex.path()),
            _ => None,
        }
    }

    /// The counters.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The bump detector (its last reading and latches).
    pub fn detector(&self) -> &BumpDetector {
        &self.detector
    }

    /// The stamp to age a message by: its own, but never later than the last tick. A sensor
    /// clock running ahead, or one bogus stamp, must not keep the watchdog (or a teleoperation
    /// command) fresh for ever; the cost is ageing early by at most one tick period.
    fn arrival(&self, stamp: f64) -> f64 {
        match self.last_now {
            Some(now) if stamp > now => now,
            _ => stamp,
        }
    }

    /// The wall time to count a message's arrival from: the caller's, else the clamped stamp
    /// itself. Unlike a stamp it is not clamped to the last tick: it comes from the same
    /// monotonic clock as the ticks', not from a sensor, and clamping would age every message
    /// by up to a tick period of wall time.
    fn wall_arrival(&self, wall: Option<f64>, stamp: f64) -> f64 {
        wall.unwrap_or(stamp)
    }

    /// Interrupts the move and starts the reverse to its start pose.
    fn bumped(&mut self, b: BumpEvent) {
        let mode = std::mem::replace(&mut self.mode, Mode::Idle);
        if let Mode::Moving(mut ex) = mode {
            ex.interrupt(b);
            self.diag.bumps += 1;
            self.events.push(SafetyEvent::Bumped(b));
            let t = self.last_now.map_or(b.stamp, |n| n.max(b.stamp));
            self.mode = Mode::Reversing(ReverseExecutor::new(&self.cfg, ex.into_path(), t));
        } else {
            self.mode = mode;
        }
    }

    /// If the reverse ended, reports it and returns to idle.
    fn poll_reverse_end(&mut self) {
        let Mode::Reversing(rev) = &self.mode else {
            return;
        };
        match rev.status() {
            ReverseStatus::Running => {}
            ReverseStatus::Finished {
                position_error,
                heading_error,
            } => {
                self.last_safe = Some(rev.target());
                self.events.push(SafetyEvent::ReverseFinished {
                    position_error,
                    heading_error,
                });
                self.diag.reverses_finished += 1;
                self.mode = Mode::Idle;
            }
            ReverseStatus::Failed {
                reason,
                position_error,
                heading_error,
            } => {
                self.last_safe = self.odom.map(|o| o.pose);
                self.events.push(SafetyEvent::ReverseFailed {
                    reason,
                    position_error,
                    heading_error,
                });
                self.diag.reverses_failed += 1;
                self.mode = Mode::Idle;
            }
        }
    }

    /// Zero at once, without the acceleration ramp (the base brakes as hard as it can).
    fn emergency_stop(&mut self, t: f64) {
        let t = self.last_now.map_or(t, |n| n.max(t));
        self.limiter.reset(Twist::ZERO, t);
        self.output = (Twist::ZERO, Source::Safety);
    }

    fn publish_stop(&mut self, now: f64) -> Twist {
        self.emergency_stop(now);
        Twist::ZERO
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::checked::Validate;
    use crate::safety::SafetyConfig;

    fn scan(stamp: f64) -> LaserScan {
        LaserScan {
            stamp,
            angle_min: -0.1,
            angle_max: 0.1,
            angle_increment: 0.1,
            range_min: 0.02,
            range_max: 30.0,
            ranges: vec![f32::INFINITY; 3],
            ..LaserScan::default()
        }
    }

    fn odom(stamp: f64) -> Odometry {
        Odometry {
            stamp,
            ..Odometry::default()
        }
    }

    fn layer() -> SafetyLayer {
        SafetyLayer::new(SafetyConfig::default().validate().expect("defaults"))
    }

    #[test]
    fn late_data_at_10x_is_fresh_and_a_stall_trips_on_the_wall_clock() {
        let mut l = layer();
        // 10x: a scan and odometry every 2.5 ms of wall time, 0.3 s of sim behind /clock.
        for i in 0..100 {
            let wall = 0.0025 * i as f64;
            let stamp = 0.025 * i as f64;
            l.on_odometry_at(&odom(stamp), wall);
            l.on_scan_at(&scan(stamp), wall).expect("valid scan");
            l.tick_at(stamp + 0.3, wall);
            assert_ne!(l.state(), SafetyState::Stale, "scan {i}");
        }
        // The laser stalls after wall 0.2475 (stamp 2.475); odometry goes on.
        l.on_odometry_at(&odom(2.9), 0.32);
        l.tick_at(3.2, 0.32); // silence 0.0725 s
        assert_ne!(l.state(), SafetyState::Stale);
        l.on_odometry_at(&odom(3.0), 0.33);
        assert_eq!(l.tick_at(3.3, 0.33), Twist::ZERO); // silence 0.0825 s
        assert_eq!(l.state(), SafetyState::Stale);
        let tripped = l.take_events().into_iter().find_map(|e| match e {
            SafetyEvent::WatchdogTripped {
                scan_age,
                scan_silence,
                ..
            } => Some((scan_age, scan_silence)),
            _ => None,
        });
        let (age, silence) = tripped.expect("a trip event");
        assert!((age.unwrap() - 0.825).abs() < 1e-9, "{age:?}");
        assert!((silence.unwrap() - 0.0825).abs() < 1e-9, "{silence:?}");
    }

    #[test]
    fn without_a_wall_clock_data_age_alone_decides() {
        // The same late data through the one-clock calls: 0.3 s old is stale, as before.
        let mut l = layer();
        l.on_odometry(&odom(0.0));
        l.on_scan(&scan(0.0)).expect("valid scan");
        l.tick(0.05);
        assert_eq!(l.state(), SafetyState::Idle);
        l.tick(0.3);
        assert_eq!(l.state(), SafetyState::Stale);
    }
}
