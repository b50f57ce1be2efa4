//! Executing the discrete moves (paper, section 3: L, S, R) and reversing to the last safe
//! pose after a bump (Algorithm 1, "Reverse to lastSafePos"), both closed loop on odometry
//! under the configured velocity and acceleration limits.
//!
//! A move is S = drive `move_delta` straight; L / R = rotate in place by +-`turn_angle`, then
//! drive `move_delta`. Each phase ends with a ramp down to zero under the acceleration limit,
//! so "completed" means "stopped at the goal". The braking curves plan with less than the
//! full deceleration, so the ramp-down always lands short of the goal, inside the tolerance.
//!
//! A reverse retraces the path recorded during the move, backwards: it drives backwards along
//! the recorded positions to the last safe position (pure pursuit on the robot's rear), then
//! rotates back to the last safe heading.

use super::beams::{Motion, Proximity};
use super::config::ValidSafetyConfig;
use super::control::{braking_speed, RateLimiter};
use super::detector::BumpEvent;
use crate::action::Action;
use crate::geometry::{normalize_angle, Pose2D, Twist};
use crate::sensors::Odometry;
use serde::{Deserialize, Serialize};

/// Heading gain while driving a move, rad/s per rad.
const K_HEADING: f64 = 2.0;
/// Cross-track gain while driving a move, rad/s per m.
const K_LATERAL: f64 = 3.0;
/// Steering gain of the backwards pure pursuit, rad/s per rad.
const K_PURSUIT: f64 = 2.0;
/// Look-ahead of the backwards pure pursuit, m.
const LOOKAHEAD: f64 = 0.15;
/// Within this distance of the last safe position the reverse stops steering (the bearing to
/// a point that close is meaningless) and only closes the along-track gap, m.
const NEAR_GOAL: f64 = 0.03;
/// Beyond this heading error the reverse turns in place before driving, rad.
const TURN_FIRST: f64 = std::f64::consts::FRAC_PI_4;
/// Odometry speeds below these count as stopped (at a move's end, settling after a bump),
/// m/s and rad/s.
const STOPPED_LINEAR: f64 = 0.01;
const STOPPED_ANGULAR: f64 = 0.02;

/// Where a move stands after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MoveStatus {
    /// Still rotating or driving.
    Running,
    /// Reached its goal and stopped: no collision (Algorithm 1: the pose becomes the last
    /// safe position).
    Completed,
    /// Stopped by a bump (Algorithm 1: a collision; the robot must reverse).
    Interrupted(BumpEvent),
    /// Did not complete within `move_timeout` (e.g. wheels slipping, odometry frozen).
    TimedOut,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum MovePhase {
    Rotate {
        target: f64,
    },
    /// Ramping the turn rate down before driving.
    EndRotate {
        target: f64,
    },
    Drive {
        origin: Pose2D,
        heading: f64,
    },
    /// Ramping the speed down at the goal, then waiting (at most `settle_timeout`) for
    /// odometry to show the robot stopped: the end pose becomes the last safe pose.
    EndDrive {
        zero_since: Option<f64>,
    },
    Done,
}

/// Appends `pose` to `path` if it moved or turned at least `spacing` since the last entry.
fn record_pose(path: &mut Vec<Pose2D>, pose: Pose2D, spacing: f64) {
    match path.last() {
        Some(last) if last.distance(&pose) < spacing && last.heading_error(&pose) < spacing => {}
        _ => path.push(pose),
    }
}

/// Executes one discrete move, closed loop on odometry, recording its path.
#[derive(Debug, Clone)]
pub struct MoveExecutor {
    cfg: ValidSafetyConfig,
    action: Action,
    start: Pose2D,
    start_time: Option<f64>,
    phase: MovePhase,
    /// Whether the rotation is followed by the drive (false for a recovery turn).
    drive: bool,
    path: Vec<Pose2D>,
    status: MoveStatus,
    limiter: RateLimiter,
}

fn limiter_for(cfg: &ValidSafetyConfig) -> RateLimiter {
    RateLimiter::new(
        cfg.max_linear_accel,
        cfg.max_angular_accel,
        cfg.max_linear_speed,
        cfg.max_angular_speed,
    )
}

impl MoveExecutor {
    /// A move of `action` from `start` (the last safe pose). The clock for `move_timeout`
    /// starts at the first tick.
    pub fn new(cfg: &ValidSafetyConfig, action: Action, start: Pose2D) -> Self {
        let phase = match action {
            Action::Straight => MovePhase::Drive {
                origin: start,
                heading: start.theta,
            },
            Action::Left => MovePhase::Rotate {
                target: normalize_angle(start.theta + cfg.turn_angle),
            },
            Action::Right => MovePhase::Rotate {
                target: normalize_angle(start.theta - cfg.turn_angle),
            },
        };
        MoveExecutor {
            cfg: cfg.clone(),
            action,
            start,
            start_time: None,
            phase,
            drive: true,
            path: vec![start],
            status: MoveStatus::Running,
            limiter: limiter_for(cfg),
        }
    }

    /// A rotation in place by `angle` from `start`, with no drive: the recovery turn of
    /// [`SafetyLayer::start_recovery_turn`](super::SafetyLayer::start_recovery_turn).
    pub fn turn_in_place(cfg: &ValidSafetyConfig, angle: f64, start: Pose2D) -> Self {
        let action = if angle >= 0.0 {
            Action::Left
        } else {
            Action::Right
        };
        let mut ex = MoveExecutor::new(cfg, action, start);
        ex.phase = MovePhase::Rotate {
            target: normalize_angle(start.theta + angle),
        };
        ex.drive = false;
        ex
    }

    /// Adds an odometry pose to the recorded path (also done by [`MoveExecutor::tick`]); call
    /// it for every odometry message so the path has the odometry's resolution.
    pub fn record(&mut self, pose: Pose2D) {
        record_pose(&mut self.path, pose, self.cfg.path_spacing);
    }

    /// One control step: the command to send now and the move's status.
    pub fn tick(&mut self, odom: &Odometry, now: f64) -> (Twist, MoveStatus) {
        if self.status != MoveStatus::Running {
            return (Twist::ZERO, self.status);
        }
        let pose = odom.pose;
        self.record(pose);
        let t0 = *self.start_time.get_or_insert(now);
        if now - t0 > self.cfg.move_timeout {
            self.status = MoveStatus::TimedOut;
            self.phase = MovePhase::Done;
            self.limiter.reset(Twist::ZERO, now);
            return (Twist::ZERO, self.status);
        }
        let c = &self.cfg;
        // Phases may end within one tick; at most one transition per phase, so bounded.
        let desired = loop {
            match self.phase {
                MovePhase::Rotate { target } => {
                    let e = normalize_angle(target - pose.theta);
                    if e.abs() <= c.goal_angle_tolerance {
                        self.phase = MovePhase::EndRotate { target };
                        continue;
                    }
                    let w = braking_speed(e.abs(), c.max_angular_speed, c.max_angular_accel);
                    break Twist::new(0.0, w.copysign(e));
                }
                MovePhase::EndRotate { target } => {
                    if self.limiter.last() == Twist::ZERO && !self.drive {
                        self.phase = MovePhase::EndDrive { zero_since: None };
                        continue;
                    }
                    if self.limiter.last() == Twist::ZERO {
                        self.phase = MovePhase::Drive {
                            origin: pose,
                            heading: target,
                        };
                        continue;
                    }
                    break Twist::ZERO;
                }
                MovePhase::Drive { origin, heading } => {
                    let (s, co) = heading.sin_cos();
                    let (dx, dy) = (pose.x - origin.x, pose.y - origin.y);
                    let along = dx * co + dy * s;
                    let lateral = -dx * s + dy * co;
                    let remaining = c.move_delta - along;
                    if remaining <= c.goal_tolerance {
                        self.phase = MovePhase::EndDrive { zero_since: None };
                        continue;
                    }
                    let v = braking_speed(remaining, c.max_linear_speed, c.max_linear_accel);
                    let e = normalize_angle(heading - pose.theta);
                    let w = (K_HEADING * e - K_LATERAL * lateral)
                        .clamp(-c.max_angular_speed, c.max_angular_speed);
                    break Twist::new(v, w);
                }
                MovePhase::EndDrive { zero_since } => {
                    if self.limiter.last() != Twist::ZERO {
                        break Twist::ZERO;
                    }
                    let since = zero_since.unwrap_or(now);
                    self.phase = MovePhase::EndDrive {
                        zero_since: Some(since),
                    };
                    let stopped = odom.twist.linear.abs() < STOPPED_LINEAR
                        && odom.twist.angular.abs() < STOPPED_ANGULAR;
                    if stopped || now - since >= c.settle_timeout {
                        self.phase = MovePhase::Done;
                        self.status = MoveStatus::Completed;
                        self.record(pose);
                        return (Twist::ZERO, self.status);
                    }
                    break Twist::ZERO;
                }
                MovePhase::Done => return (Twist::ZERO, self.status),
            }
        };
        (self.limiter.limit(desired, now), self.status)
    }

    /// Stops the move because of a bump: it will report [`MoveStatus::Interrupted`].
    pub fn interrupt(&mut self, bump: BumpEvent) {
        if self.status == MoveStatus::Running {
            self.status = MoveStatus::Interrupted(bump);
            self.phase = MovePhase::Done;
        }
    }

    /// The output was forced to zero (watchdog): restart the acceleration ramp from rest.
    pub fn hold(&mut self, now: f64) {
        self.limiter.reset(Twist::ZERO, now);
    }

    /// The motion the move is making now, for the bump detector.
    pub fn motion(&self) -> Motion {
        match self.phase {
            MovePhase::Rotate { .. } | MovePhase::EndRotate { .. } => match self.action {
                Action::Right => Motion::RotateRight,
                _ => Motion::RotateLeft,
            },
            MovePhase::Drive { .. } | MovePhase::EndDrive { .. } => Motion::Forward,
            MovePhase::Done => Motion::Stationary,
        }
    }

    /// The move being executed.
    pub fn action(&self) -> Action {
        self.action
    }

    /// The pose the move started from (the last safe pose).
    pub fn start(&self) -> Pose2D {
        self.start
    }

    /// The status after the last tick.
    pub fn status(&self) -> MoveStatus {
        self.status
    }

    /// The recorded path, from the start pose on.
    pub fn path(&self) -> &[Pose2D] {
        &self.path
    }

    /// Consumes the executor, keeping its path (to hand to a reverse).
    pub fn into_path(self) -> Vec<Pose2D> {
        self.path
    }
}

/// Why a reverse did not bring the robot back to the last safe pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ReverseFailure {
    /// The rear sector saw an obstacle in the way (only with a rear sector configured).
    BumpBehind {
        /// Stamp of the scan that saw it, s.
        stamp: f64,
        /// Where it was.
        obstacle: Proximity,
    },
    /// `reverse_timeout` passed (counted from the bump).
    Timeout,
    /// The reverse ended but outside `reverse_position_tolerance` / `reverse_heading_tolerance`.
    OutOfTolerance,
}

/// Where a reverse stands after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ReverseStatus {
    /// Still settling, driving back or rotating back.
    Running,
    /// Back at the last safe pose, within tolerance.
    Finished {
        /// Distance from the last safe position, m.
        position_error: f64,
        /// Heading difference to the last safe heading, rad.
        heading_error: f64,
    },
    /// Stopped short; the robot stands still where it is.
    Failed {
        /// Why.
        reason: ReverseFailure,
        /// Distance from the last safe position when it stopped, m.
        position_error: f64,
        /// Heading difference to the last safe heading when it stopped, rad.
        heading_error: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ReversePhase {
    /// Zero command until odometry shows the robot stopped (the braking after the bump is
    /// part of the path to retrace).
    Settle,
    Drive {
        k: usize,
    },
    EndDrive,
    Rotate,
    EndRotate,
    Done,
}

/// Reverses to the last safe pose by retracing a recorded path backwards.
#[derive(Debug, Clone)]
pub struct ReverseExecutor {
    cfg: ValidSafetyConfig,
    target: Pose2D,
    path: Vec<Pose2D>,
    waypoints: Vec<(f64, f64)>,
    /// Path length from waypoint i to the target.
    remaining_from: Vec<f64>,
    started: f64,
    settle_since: Option<f64>,
    phase: ReversePhase,
    status: ReverseStatus,
    limiter: RateLimiter,
}

impl ReverseExecutor {
    /// A reverse along `path` (first pose: the last safe pose) starting at `now` (the bump).
    /// The robot is assumed commanded to zero already.
    pub fn new(cfg: &ValidSafetyConfig, path: Vec<Pose2D>, now: f64) -> Self {
        let target = path.first().copied().unwrap_or_default();
        let mut limiter = RateLimiter::new(
            cfg.max_linear_accel,
            cfg.max_angular_accel,
            cfg.reverse_speed,
            cfg.max_angular_speed,
        );
        limiter.reset(Twist::ZERO, now);
        ReverseExecutor {
            cfg: cfg.clone(),
            target,
            path,
            waypoints: vec![],
            remaining_from: vec![],
            started: now,
            settle_since: None,
            phase: ReversePhase::Settle,
            status: ReverseStatus::Running,
            limiter,
        }
    }

    /// The pose being returned to.
    pub fn target(&self) -> Pose2D {
        self.target
    }

    /// Adds an odometry pose to the path while the robot is still braking after the bump.
    pub fn record(&mut self, pose: Pose2D) {
        if self.phase == ReversePhase::Settle {
            record_pose(&mut self.path, pose, self.cfg.path_spacing);
        }
    }

    /// Turns the recorded path into backwards waypoints: newest first, the target last.
    fn build_waypoints(&mut self) {
        let mut w: Vec<(f64, f64)> = Vec::with_capacity(self.path.len());
        for p in self.path.iter().rev() {
            match w.last() {
                Some(&(x, y)) if (p.x - x).hypot(p.y - y) < self.cfg.path_spacing => {}
                _ => w.push((p.x, p.y)),
            }
        }
        let goal = (self.target.x, self.target.y);
        match w.last_mut() {
            Some(last) => *last = goal,
            None => w.push(goal),
        }
        let mut rem = vec![0.0; w.len()];
        for i in (0..w.len().saturating_sub(1)).rev() {
            rem[i] = rem[i + 1] + (w[i].0 - w[i + 1].0).hypot(w[i].1 - w[i + 1].1);
        }
        self.waypoints = w;
        self.remaining_from = rem;
    }

    fn errors(&self, pose: Pose2D) -> (f64, f64) {
        (
            pose.distance(&self.target),
            pose.heading_error(&self.target),
        )
    }

    /// One control step: the command to send now and the reverse's status.
    pub fn tick(&mut self, odom: &Odometry, now: f64) -> (Twist, ReverseStatus) {
        if self.status != ReverseStatus::Running {
            return (Twist::ZERO, self.status);
        }
        let pose = odom.pose;
        if now - self.started > self.cfg.reverse_timeout {
            self.fail(ReverseFailure::Timeout, pose, now);
            return (Twist::ZERO, self.status);
        }
        // A copy, because the phases below call `&mut self` helpers (cheap: plain numbers).
        let c = &self.cfg.clone();
        let desired = loop {
            match self.phase {
                ReversePhase::Settle => {
                    self.record(pose);
                    let since = *self.settle_since.get_or_insert(now);
                    let stopped = odom.twist.linear.abs() < STOPPED_LINEAR
                        && odom.twist.angular.abs() < STOPPED_ANGULAR;
                    if stopped || now - since >= c.settle_timeout {
                        self.build_waypoints();
                        self.phase = ReversePhase::Drive { k: 0 };
                        continue;
                    }
                    // Settling is a stop: hold zero without ramping.
                    self.limiter.reset(Twist::ZERO, now);
                    return (Twist::ZERO, self.status);
                }
                ReversePhase::Drive { k } => match self.drive(k, pose) {
                    Some(cmd) => break cmd,
                    None => {
                        self.phase = ReversePhase::EndDrive;
                        continue;
                    }
                },
                ReversePhase::EndDrive => {
                    if self.limiter.last() == Twist::ZERO {
                        self.phase = ReversePhase::Rotate;
                        continue;
                    }
                    break Twist::ZERO;
                }
                ReversePhase::Rotate => {
                    let e = normalize_angle(self.target.theta - pose.theta);
                    if e.abs() <= c.goal_angle_tolerance {
                        self.phase = ReversePhase::EndRotate;
                        continue;
                    }
                    let w = braking_speed(e.abs(), c.max_angular_speed, c.max_angular_accel);
                    break Twist::new(0.0, w.copysign(e));
                }
                ReversePhase::EndRotate => {
                    if self.limiter.last() == Twist::ZERO {
                        self.phase = ReversePhase::Done;
                        self.status = self.final_status(pose);
                        return (Twist::ZERO, self.status);
                    }
                    break Twist::ZERO;
                }
                ReversePhase::Done => return (Twist::ZERO, self.status),
            }
        };
        (self.limiter.limit(desired, now), self.status)
    }

    /// The drive back along the recorded path from waypoint `k`: pure pursuit of the
    /// waypoints, then the along-track gap to the last one closed without steering. None
    /// once the gap is within `goal_tolerance` (the drive is over).
    fn drive(&mut self, mut k: usize, pose: Pose2D) -> Option<Twist> {
        let c = &self.cfg.clone();
        let last = self.waypoints.len() - 1;
        let d = |w: (f64, f64)| (w.0 - pose.x).hypot(w.1 - pose.y);
        while k < last && d(self.waypoints[k]) < LOOKAHEAD {
            k += 1;
        }
        self.phase = ReversePhase::Drive { k };
        let back = normalize_angle(pose.theta + std::f64::consts::PI);
        let goal = self.waypoints[last];
        if k == last && d(goal) < NEAR_GOAL {
            // Close the along-track gap only, without steering.
            let (s, co) = back.sin_cos();
            let proj = (goal.0 - pose.x) * co + (goal.1 - pose.y) * s;
            if proj <= c.goal_tolerance {
                return None;
            }
            let v = braking_speed(proj, c.reverse_speed, c.max_linear_accel);
            return Some(Twist::new(-v, 0.0));
        }
        let w = self.waypoints[k];
        let e = normalize_angle((w.1 - pose.y).atan2(w.0 - pose.x) - back);
        let rem = d(w) + self.remaining_from[k];
        let v = if e.abs() > TURN_FIRST {
            0.0
        } else {
            braking_speed(rem, c.reverse_speed, c.max_linear_accel) * e.cos()
        };
        let omega = (K_PURSUIT * e).clamp(-c.max_angular_speed, c.max_angular_speed);
        Some(Twist::new(-v, omega))
    }

    /// How the reverse ended at `pose`: finished within the tolerances, or failed.
    fn final_status(&self, pose: Pose2D) -> ReverseStatus {
        let c = &self.cfg;
        let (position_error, heading_error) = self.errors(pose);
        if position_error <= c.reverse_position_tolerance
            && heading_error <= c.reverse_heading_tolerance
        {
            ReverseStatus::Finished {
                position_error,
                heading_error,
            }
        } else {
            ReverseStatus::Failed {
                reason: ReverseFailure::OutOfTolerance,
                position_error,
                heading_error,
            }
        }
    }

    fn fail(&mut self, reason: ReverseFailure, pose: Pose2D, now: f64) {
        let (position_error, heading_error) = self.errors(pose);
        self.status = ReverseStatus::Failed {
            reason,
            position_error,
            heading_error,
        };
        self.phase = ReversePhase::Done;
        self.limiter.reset(Twist::ZERO, now);
    }

    /// Aborts the reverse because the rear sector saw an obstacle; `pose` is the current pose.
    pub fn abort_bump_behind(&mut self, stamp: f64, obstacle: Proximity, pose: Pose2D) {
        if self.status == ReverseStatus::Running {
            self.fail(ReverseFailure::BumpBehind { stamp, obstacle }, pose, stamp);
        }
    }

    /// The output was forced to zero (watchdog): restart the acceleration ramp from rest.
    pub fn hold(&mut self, now: f64) {
        self.limiter.reset(Twist::ZERO, now);
    }

    /// The motion the reverse is making now, for the bump detector.
    pub fn motion(&self) -> Motion {
        match self.phase {
            ReversePhase::Drive { .. } | ReversePhase::EndDrive => Motion::Backward,
            ReversePhase::Rotate | ReversePhase::EndRotate => {
                if self.limiter.last().angular < 0.0 {
                    Motion::RotateRight
                } else {
                    Motion::RotateLeft
                }
            }
            ReversePhase::Settle | ReversePhase::Done => Motion::Stationary,
        }
    }

    /// The status after the last tick.
    pub fn status(&self) -> ReverseStatus {
        self.status
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Perfect unicycle: integrates commands exactly; returns the final odometry.
    fn run_move(action: Action, dt: f64) -> (Odometry, MoveStatus, f64) {
        let cfg = ValidSafetyConfig::default();
        let mut ex = MoveExecutor::new(&cfg, action, Pose2D::default());
        let mut odom = Odometry::default();
        let mut t = 0.0;
        loop {
            let (cmd, st) = ex.tick(&odom, t);
            if st != MoveStatus::Running {
                return (odom, st, t);
            }
            let th = odom.pose.theta;
            odom.pose.x += cmd.linear * th.cos() * dt;
            odom.pose.y += cmd.linear * th.sin() * dt;
            odom.pose.theta = normalize_angle(th + cmd.angular * dt);
            odom.twist = cmd;
            t += dt;
            odom.stamp = t;
            assert!(t < 60.0, "move never finished");
        }
    }

    #[test]
    fn straight_move_reaches_its_goal() {
        let (o, st, _) = run_move(Action::Straight, 0.02);
        assert_eq!(st, MoveStatus::Completed);
        assert!((o.pose.x - 1.0).abs() <= 0.01, "{o:?}");
        assert!(o.pose.x <= 1.0 + 1e-9, "overshoot {o:?}");
        assert!(o.pose.y.abs() < 1e-6);
    }

    #[test]
    fn turns_rotate_then_drive() {
        for (a, sign) in [(Action::Left, 1.0), (Action::Right, -1.0)] {
            let (o, st, _) = run_move(a, 0.01);
            assert_eq!(st, MoveStatus::Completed);
            let th = sign * crate::action::TURN_ANGLE;
            assert!((o.pose.theta - th).abs() < 1.5f64.to_radians(), "{o:?}");
            let goal = Pose2D::new(th.cos(), th.sin(), th);
            assert!(o.pose.distance(&goal) < 0.02, "{a}: {o:?}");
        }
    }

    #[test]
    fn reverse_of_an_empty_path_finishes_in_place() {
        let cfg = ValidSafetyConfig::default();
        let start = Pose2D::new(1.0, 2.0, 0.5);
        let mut r = ReverseExecutor::new(&cfg, vec![start], 0.0);
        let odom = Odometry {
            pose: start,
            ..Default::default()
        };
        let mut st = ReverseStatus::Running;
        for k in 0..10 {
            st = r.tick(&odom, k as f64 * 0.02).1;
        }
        assert!(matches!(st, ReverseStatus::Finished { .. }), "{st:?}");
    }

    #[test]
    fn reverse_times_out() {
        let cfg = ValidSafetyConfig::default();
        let path = vec![Pose2D::default(), Pose2D::new(0.5, 0.0, 0.0)];
        let mut r = ReverseExecutor::new(&cfg, path, 0.0);
        // Odometry frozen: the robot never gets anywhere.
        let odom = Odometry {
            pose: Pose2D::new(0.5, 0.0, 0.0),
            ..Default::default()
        };
        let (_, st) = r.tick(&odom, cfg.reverse_timeout + 0.1);
        assert!(matches!(
            st,
            ReverseStatus::Failed {
                reason: ReverseFailure::Timeout,
                ..
            }
        ));
    }
}
