//! Moving the robot: the moves' geometry, the ground-truth "is this move free" tests, and
//! the integration of velocity commands with contacts and odometry.

use super::geom::V2;
use super::{Simulator, World, ROBOT_RADIUS};
use crate::action::{Action, MOVE_DELTA, TURN_ANGLE};
use crate::geometry::{normalize_angle, Pose2D, Twist};
use crate::sensors::Odometry;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

/// Longest integration sub-step, seconds.
const MAX_SUBSTEP: f64 = 0.025;

/// The end pose of a move from `pose` (turn by +-[`TURN_ANGLE`] for L/R, then 1 m ahead).
pub fn move_target(pose: Pose2D, action: Action) -> Pose2D {
    let th = normalize_angle(pose.theta + move_turn(action));
    Pose2D::new(
        pose.x + MOVE_DELTA * th.cos(),
        pose.y + MOVE_DELTA * th.sin(),
        th,
    )
}

/// The in-place rotation that starts a move: +[`TURN_ANGLE`] (L), 0 (S), -[`TURN_ANGLE`] (R).
pub fn move_turn(action: Action) -> f64 {
    action.rotation(TURN_ANGLE)
}

impl World {
    /// How far (up to [`MOVE_DELTA`]) the disc of radius `radius` can drive on the
    /// straight part of `action` from `pose` before touching a shape.
    pub fn move_free_distance(&self, pose: Pose2D, action: Action, radius: f64) -> f64 {
        let th = pose.theta + move_turn(action);
        self.sweep(
            V2::new(pose.x, pose.y),
            V2::from_angle(th),
            radius,
            MOVE_DELTA,
        )
    }

    /// Whether `action` from `pose` completes with the robot's disc grown by `margin`
    /// never touching a shape (ground truth).
    pub fn move_is_free(&self, pose: Pose2D, action: Action, radius: f64, margin: f64) -> bool {
        self.drive_is_free(pose, move_turn(action), radius + margin, MOVE_DELTA)
    }

    /// Whether a disc of radius `radius` at `pose`, turned in place by `turn` (rad), can
    /// drive `distance` straight ahead touching nothing: the one ground-truth test behind
    /// every "is this move free" question (the simulator's moves, the experiment's probes).
    pub fn drive_is_free(&self, pose: Pose2D, turn: f64, radius: f64, distance: f64) -> bool {
        let origin = V2::new(pose.x, pose.y);
        self.sweep(origin, V2::from_angle(pose.theta + turn), radius, distance) >= distance
    }
}

impl Simulator {
    /// Puts the robot at `pose`, at rest (tests, resets). Refused (returns false) if the
    /// disc would overlap a shape.
    pub fn set_pose(&mut self, pose: Pose2D) -> bool {
        let p = V2::new(pose.x, pose.y);
        if self.world.nearest(p).0 <= self.cfg.robot.radius || self.world.inside_shape(p) {
            return false;
        }
        self.pose = pose;
        self.odom = pose;
        self.twist = Twist::ZERO;
        self.in_contact = false;
        true
    }

    /// Whether `action` from the current ground-truth pose would complete with the disc
    /// grown by `margin` never touching a shape.
    pub fn move_is_free(&self, action: Action, margin: f64) -> bool {
        self.world
            .move_is_free(self.pose, action, self.cfg.robot.radius, margin)
    }

    /// For each move in [`Action::ALL`] order (L, S, R), whether it is free with `margin`
    /// (the `oracle` policy's view of the world).
    pub fn free_moves(&self, margin: f64) -> [bool; 3] {
        Action::ALL.map(|a| self.move_is_free(a, margin))
    }

    /// How far the straight part of `action` from the current pose can go before contact
    /// (up to [`MOVE_DELTA`]).
    pub fn move_free_distance(&self, action: Action) -> f64 {
        self.world
            .move_free_distance(self.pose, action, self.cfg.robot.radius)
    }

    /// Odometry: pose in the odometry (= world) frame and velocity in the base frame.
    pub fn odometry(&self) -> Odometry {
        Odometry {
            stamp: self.time,
            pose: self.odom,
            twist: self.twist,
        }
    }

    /// Advances by `dt` seconds under velocity command `cmd` (limited by the robot's
    /// speed and acceleration limits). Returns true if the motion was blocked by contact.
    pub fn step(&mut self, cmd: Twist, dt: f64) -> bool {
        if dt.is_nan() || dt <= 0.0 {
            return false;
        }
        let cfg = Arc::clone(&self.cfg);
        let rc = &cfg.robot;
        let target_v = cmd.linear.clamp(-rc.max_linear, rc.max_linear);
        let target_w = cmd.angular.clamp(-rc.max_angular, rc.max_angular);
        let n = (dt / MAX_SUBSTEP).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let mut blocked = false;
        for _ in 0..n {
            let dv = (target_v - self.twist.linear)
                .clamp(-rc.max_linear_accel * h, rc.max_linear_accel * h);
            let dw = (target_w - self.twist.angular)
                .clamp(-rc.max_angular_accel * h, rc.max_angular_accel * h);
            self.twist.linear += dv;
            self.twist.angular += dw;
            let (v, w) = (self.twist.linear, self.twist.angular);
            let p0 = self.pose;
            let th1 = p0.theta + w * h;
            let (dx, dy) = if w.abs() < 1e-9 {
                (v * h * p0.theta.cos(), v * h * p0.theta.sin())
            } else {
                let r = v / w;
                (
                    r * (th1.sin() - p0.theta.sin()),
                    -r * (th1.cos() - p0.theta.cos()),
                )
            };
            let free = |k: f64| {
                let p = V2::new(p0.x + k * dx, p0.y + k * dy);
                self.world.nearest(p).0 > rc.radius
            };
            let mut k = 1.0;
            if (dx != 0.0 || dy != 0.0) && !free(1.0) {
                // Largest free fraction of this sub-step, by bisection.
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..20 {
                    let mid = 0.5 * (lo + hi);
                    if free(mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                k = lo;
                blocked = true;
            }
            let new = Pose2D::new(p0.x + k * dx, p0.y + k * dy, normalize_angle(th1));
            self.advance_odom(p0, new);
            self.pose = new;
            if blocked {
                self.twist = Twist::ZERO;
                break;
            }
        }
        if blocked && !self.in_contact {
            self.contacts += 1;
        }
        self.in_contact = blocked;
        self.time += dt;
        blocked
    }

    fn advance_odom(&mut self, from: Pose2D, to: Pose2D) {
        let rc = &self.cfg.robot;
        let ds = from.distance(&to);
        let dth = normalize_angle(to.theta - from.theta);
        if rc.odom_linear_noise == 0.0 && rc.odom_angular_noise == 0.0 {
            self.odom = Pose2D::new(
                self.odom.x + (to.x - from.x),
                self.odom.y + (to.y - from.y),
                normalize_angle(self.odom.theta + dth),
            );
            return;
        }
        // Motion in the base frame of `from`, replayed from the odometry pose with noise.
        let (s, c) = from.theta.sin_cos();
        let (lx, ly) = (
            c * (to.x - from.x) + s * (to.y - from.y),
            -s * (to.x - from.x) + c * (to.y - from.y),
        );
        let scale =
            1.0 + rc.odom_linear_noise * self.rng_odom.sample::<f64, _>(rand_distr::StandardNormal);
        let drift = rc.odom_angular_noise
            * (ds + dth.abs())
            * self.rng_odom.sample::<f64, _>(rand_distr::StandardNormal);
        let (x, y) = self.odom.transform_point(lx * scale, ly * scale);
        self.odom = Pose2D::new(x, y, normalize_angle(self.odom.theta + dth + drift));
    }
}

/// Fraction of moves that bump for a uniformly random policy, from ground truth: each of
/// `episodes` moves is drawn uniformly from L, S, R; a move bumps if the disc grown by
/// `margin` would touch a shape on its straight part. After a bump the robot is back at
/// the move's start position with the turned heading (the safety layer reverses it to the
/// last safe pose); otherwise it is at the move's end.
pub fn random_walk_bump_rate(
    world: &World,
    start: usize,
    episodes: usize,
    seed: u64,
    margin: f64,
) -> Option<f64> {
    let mut pose = world.start(start)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut bumps = 0usize;
    for _ in 0..episodes {
        let a = Action::ALL[rng.random_range(0..3)];
        if world.move_is_free(pose, a, ROBOT_RADIUS, margin) {
            pose = move_target(pose, a);
        } else {
            bumps += 1;
            pose.theta = normalize_angle(pose.theta + move_turn(a));
        }
    }
    Some(bumps as f64 / episodes.max(1) as f64)
}
