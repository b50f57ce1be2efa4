//! Closed-loop tests of the safety layer on the embedded simulator (`radae_nav::sim`): its
//! worlds, its laser and its differential-drive motion, with a thin actuator model written
//! here (lag, wheel slip, wheels that spin without moving the robot backwards). Just
//! enough world, a few walls and posts, to exercise Algorithm 1's move / bump / reverse
//! cycle and the watchdog.

use crate::support::fixtures::*;
use radae_nav::checked::Validate;
use radae_nav::geometry::{Pose2D, Twist};
use radae_nav::safety::{
    BumpEvent, CancelReason, Motion, ReverseFailure, SafetyConfig, SafetyEvent, SafetyLayer,
    SafetyState, ScanError, Sector, Source, StartError, ValidSafetyConfig,
};
use radae_nav::sensors::LaserScan;
use radae_nav::sim::{LaserConfig, RobotConfig, SimConfig, Simulator};
use radae_nav::Action;
use std::f64::consts::PI;

/// The simulator's parameters for the layer's configuration: the laser where `cfg` says it
/// is (on the robot's x axis, facing forward), exact ranges, and a base that follows
/// commands braking no harder than `brake_deceleration` (turning ten times as hard).
fn sim_config(cfg: &ValidSafetyConfig, fov: (f64, f64), beams: usize) -> SimConfig {
    let lp = cfg.laser_pose;
    assert!(
        lp.y == 0.0 && lp.theta == 0.0,
        "the sim mounts the laser on the x axis"
    );
    SimConfig {
        robot: RobotConfig {
            radius: cfg.robot_radius,
            // The layer limits speeds; the base does not.
            max_linear: 10.0,
            max_angular: 10.0,
            max_linear_accel: cfg.brake_deceleration,
            max_angular_accel: 10.0 * cfg.brake_deceleration,
            ..RobotConfig::default()
        },
        laser: LaserConfig {
            mount_x: lp.x,
            beams,
            angle_min: fov.0,
            angle_max: fov.1,
            range_min: 0.02,
            range_max: 30.0,
            noise_sigma: 0.0,
            ..LaserConfig::default()
        },
        ..SimConfig::default()
    }
}

struct Harness {
    layer: SafetyLayer,
    cfg: ValidSafetyConfig,
    /// The world, the robot's ground truth (which odometry reports exactly) and the laser.
    sim: Simulator,
    obstacles: Vec<Obstacle>,
    /// The layer's last command.
    cmd: Twist,
    /// The command the base is following now (after the actuator lag).
    applied: Twist,
    /// Time, s: the stamp of every message (the simulator's clock restarts when an
    /// obstacle is added).
    t: f64,
    scans_on: bool,
    odom_on: bool,
    /// Multiplies backward motion (0: the robot is stuck when reversing).
    reverse_gain: f64,
    /// Actuator time constant, s (0: the base follows commands at once).
    lag: f64,
    /// Multiplies all motion (wheel slip: odometry still reports the truth).
    slip: f64,
    laser_fov: (f64, f64),
    laser_beams: usize,
    events: Vec<(f64, SafetyEvent)>,
    /// (time, command, source) of every tick.
    commands: Vec<(f64, Twist, Source)>,
    /// Smallest ground-truth clearance seen.
    min_clearance: f64,
    /// Contacts counted by simulators replaced by [`Harness::add_obstacle`].
    earlier_contacts: u64,
    /// Stops returned by on_scan, with their time.
    immediate_stops: Vec<f64>,
    next_scan: f64,
    next_odom: f64,
    next_tick: f64,
}

const DT: f64 = 0.001;
const ODOM_PERIOD: f64 = 0.01;
const TICK_PERIOD: f64 = 0.02;

impl Harness {
    fn new(cfg: ValidSafetyConfig, obstacles: Vec<Obstacle>) -> Self {
        Harness::with_laser(
            cfg,
            obstacles,
            (-135f64.to_radians(), 135f64.to_radians()),
            1081,
        )
    }

    fn with_laser(
        cfg: ValidSafetyConfig,
        obstacles: Vec<Obstacle>,
        laser_fov: (f64, f64),
        laser_beams: usize,
    ) -> Self {
        let start = Pose2D::default();
        let sim_cfg = sim_config(&cfg, laser_fov, laser_beams);
        let sim = Simulator::with_config(world(&obstacles, start), 0, 1, sim_cfg)
            .expect("the robot starts clear of the obstacles");
        Harness {
            layer: SafetyLayer::new(cfg.clone()),
            cfg,
            min_clearance: sim.clearance(),
            earlier_contacts: 0,
            sim,
            obstacles,
            cmd: Twist::ZERO,
            applied: Twist::ZERO,
            t: 0.0,
            scans_on: true,
            odom_on: true,
            reverse_gain: 1.0,
            lag: 0.0,
            slip: 1.0,
            laser_fov,
            laser_beams,
            events: vec![],
            commands: vec![],
            immediate_stops: vec![],
            next_scan: 0.0,
            next_odom: 0.0,
            next_tick: 0.0,
        }
    }

    /// The robot's true pose.
    fn pose(&self) -> Pose2D {
        self.sim.pose()
    }

    /// Puts the robot at `pose`, at rest.
    fn place(&mut self, pose: Pose2D) {
        assert!(self.sim.set_pose(pose), "{pose:?} overlaps an obstacle");
        self.applied = Twist::ZERO;
        self.min_clearance = self.min_clearance.min(self.sim.clearance());
    }

    /// Adds an obstacle with the robot nearly at rest where it stands (the simulator is
    /// rebuilt around it, the robot at rest; the clock goes on).
    fn add_obstacle(&mut self, o: Obstacle) {
        assert!(self.nearly_at_rest(), "add obstacles at rest");
        self.obstacles.push(o);
        let pose = self.pose();
        self.earlier_contacts += self.sim.contacts();
        let sim_cfg = sim_config(&self.cfg, self.laser_fov, self.laser_beams);
        self.sim = Simulator::with_config(world(&self.obstacles, pose), 0, 1, sim_cfg)
            .expect("the new obstacle leaves the robot clear");
        self.min_clearance = self.min_clearance.min(self.sim.clearance());
    }

    fn scan(&mut self) -> LaserScan {
        let mut s = self.sim.laser_scan();
        s.stamp = self.t;
        s
    }

    fn record_events(&mut self) {
        for e in self.layer.take_events() {
            self.events.push((self.t, e));
        }
    }

    /// What the base does with a command: lags behind it, slips, and may fail to reverse.
    fn actuate(&mut self) -> Twist {
        let k = if self.lag > 0.0 { DT / self.lag } else { 1.0 };
        self.applied.linear += (self.cmd.linear - self.applied.linear) * k;
        self.applied.angular += (self.cmd.angular - self.applied.angular) * k;
        let back = if self.applied.linear < 0.0 {
            self.reverse_gain
        } else {
            1.0
        };
        Twist::new(
            self.slip * back * self.applied.linear,
            self.slip * self.applied.angular,
        )
    }

    /// Advances the world by one integration step, delivering messages that are due.
    fn step(&mut self) {
        let drive = self.actuate();
        self.sim.step(drive, DT);
        self.t += DT;
        self.min_clearance = self.min_clearance.min(self.sim.clearance());

        let eps = 1e-9;
        if self.t + eps >= self.next_odom {
            self.next_odom += ODOM_PERIOD;
            if self.odom_on {
                let mut o = self.sim.odometry();
                o.stamp = self.t;
                self.layer.on_odometry(&o);
            }
        }
        if self.t + eps >= self.next_scan {
            self.next_scan += self.cfg.scan_period;
            if self.scans_on {
                let s = self.scan();
                let out = self.layer.on_scan(&s).expect("simulated scans are valid");
                if let Some(stop) = out.stop {
                    self.cmd = stop;
                    self.immediate_stops.push(self.t);
                }
            }
        }
        if self.t + eps >= self.next_tick {
            self.next_tick += TICK_PERIOD;
            self.cmd = self.layer.tick(self.t);
            let (_, src) = self.layer.output();
            self.commands.push((self.t, self.cmd, src));
        }
        self.record_events();
    }

    fn run_for(&mut self, secs: f64) {
        let end = self.t + secs;
        while self.t < end {
            self.step();
        }
    }

    /// Runs until an event matching `f` or `limit` seconds; returns it.
    fn run_until(&mut self, limit: f64, f: impl Fn(&SafetyEvent) -> bool) -> SafetyEvent {
        let end = self.t + limit;
        let seen = self.events.len();
        while self.t < end {
            self.step();
            if let Some((_, e)) = self.events[seen..].iter().find(|(_, e)| f(e)) {
                return *e;
            }
        }
        panic!(
            "no matching event within {limit} s; events: {:?}",
            &self.events[seen..]
        );
    }

    /// Whether the robot is nearly at rest (under 1 cm/s and 0.01 rad/s).
    fn nearly_at_rest(&self) -> bool {
        let v = self.sim.twist();
        v.linear.abs() < 0.01 && v.angular.abs() < 0.01
    }

    /// Runs until the robot is nearly at rest (at most `limit` seconds).
    fn run_until_at_rest(&mut self, limit: f64) {
        let end = self.t + limit;
        while !self.nearly_at_rest() {
            assert!(self.t < end, "still moving after {limit} s");
            self.step();
        }
    }

    /// Lets data flow so the watchdog is fresh.
    fn warm_up(&mut self) {
        self.run_for(0.1);
        assert_eq!(self.layer.state(), SafetyState::Idle);
    }

    /// Checks that every command change between two non-stop ticks obeys the limits.
    fn assert_limits(&self) {
        let c = &self.cfg;
        for w in self.commands.windows(2) {
            let ((t0, a, _), (t1, b, sb)) = (w[0], w[1]);
            assert!(b.linear.abs() <= c.max_linear_speed + 1e-9, "{b:?}");
            assert!(b.angular.abs() <= c.max_angular_speed + 1e-9, "{b:?}");
            if sb == Source::Safety && b == Twist::ZERO {
                continue; // emergency stops are immediate by design
            }
            let dt = t1 - t0;
            assert!(
                (b.linear - a.linear).abs() <= c.max_linear_accel * dt + 1e-9,
                "linear accel at t = {t1}: {a:?} -> {b:?}"
            );
            assert!(
                (b.angular - a.angular).abs() <= c.max_angular_accel * dt + 1e-9,
                "angular accel at t = {t1}: {a:?} -> {b:?}"
            );
        }
    }

    /// No contact with any obstacle so far (the simulator's ground truth).
    fn assert_no_contact(&self) {
        let contacts = self.earlier_contacts + self.sim.contacts();
        assert_eq!(contacts, 0, "clearance {}", self.min_clearance);
    }
}

fn is_bump(e: &SafetyEvent) -> bool {
    matches!(e, SafetyEvent::Bumped(_))
}

fn reverse_end(e: &SafetyEvent) -> bool {
    matches!(
        e,
        SafetyEvent::ReverseFinished { .. } | SafetyEvent::ReverseFailed { .. }
    )
}

/// Each move run to completion in free space from a tilted, off-centre pose: the move, the
/// harness, the start pose and the completion pose.
fn completed_moves() -> Vec<(Action, Harness, Pose2D, Pose2D)> {
    Action::ALL
        .into_iter()
        .map(|action| {
            let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
            h.place(Pose2D::new(0.3, -0.2, 0.4));
            h.warm_up();
            let start = h.pose();
            h.layer.start_move(action).unwrap();
            assert_eq!(h.layer.state(), SafetyState::Moving(action));
            let e = h.run_until(20.0, |e| matches!(e, SafetyEvent::MoveCompleted { .. }));
            let SafetyEvent::MoveCompleted { pose, .. } = e else {
                unreachable!()
            };
            (action, h, start, pose)
        })
        .collect()
}

#[test]
fn moves_complete_at_their_goal() {
    for (action, h, start, pose) in completed_moves() {
        let turn = match action {
            Action::Left => h.cfg.turn_angle,
            Action::Straight => 0.0,
            Action::Right => -h.cfg.turn_angle,
        };
        let th = start.theta + turn;
        let goal = Pose2D::new(
            start.x + h.cfg.move_delta * th.cos(),
            start.y + h.cfg.move_delta * th.sin(),
            th,
        );
        // Tolerances: the goal tolerance plus the stop ramp lands inside it; the heading is
        // held by the drive's heading loop.
        assert!(
            pose.distance(&goal) <= 0.02,
            "{action}: {pose:?} vs {goal:?}"
        );
        assert!(pose.heading_error(&goal) <= 1.5f64.to_radians(), "{action}");
        assert_eq!(h.layer.last_safe_pose(), Some(pose), "{action}");
    }
}

#[test]
fn a_completed_move_stands_still_and_kept_the_limits() {
    for (action, mut h, _, pose) in completed_moves() {
        // Completed means stopped.
        h.run_for(0.1);
        assert!(
            h.pose().distance(&pose) < 0.005,
            "{action}: still moving after completion"
        );
        assert_eq!(h.layer.state(), SafetyState::Idle);
        h.assert_limits();
        assert!(
            h.commands.iter().any(|c| c.1.linear > 0.29),
            "{action}: never reached speed"
        );
    }
}

/// A 1 m straight move toward a wall 0.9 m ahead, run to its bump: the harness, the start
/// pose and the bump.
fn bumped_into_wall_ahead() -> (Harness, Pose2D, BumpEvent) {
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![wall_ahead(0.9)]);
    h.warm_up();
    let start = h.pose();
    h.layer.start_move(Action::Straight).unwrap();
    let SafetyEvent::Bumped(b) = h.run_until(10.0, is_bump) else {
        unreachable!()
    };
    (h, start, b)
}

#[test]
fn a_bump_ahead_is_reported_within_the_stop_distance() {
    let (h, _, b) = bumped_into_wall_ahead();
    assert_eq!(b.interrupted, Action::Straight);
    assert_eq!(b.motion, Motion::Forward);
    assert!(
        b.distance <= h.cfg.stop_distance && b.distance > 0.0,
        "{b:?}"
    );
    assert!(b.bearing.abs() < 0.05, "{b:?}");
    assert_eq!(h.layer.diagnostics().bumps, 1);
}

#[test]
fn a_bump_stops_the_robot_from_the_scan_callback() {
    let (mut h, _, b) = bumped_into_wall_ahead();
    // The stop came out of the scan callback itself, at the bump's stamp.
    assert_eq!(h.immediate_stops.len(), 1);
    assert!((h.immediate_stops[0] - b.stamp).abs() < 1e-9);
    assert_eq!(h.cmd, Twist::ZERO);
    assert_eq!(h.layer.state(), SafetyState::Reversing);
    // The next tick also commands zero (settling before reversing).
    let before = h.commands.len();
    h.run_for(TICK_PERIOD + DT);
    assert_eq!(h.commands[before].1, Twist::ZERO);
}

#[test]
fn the_reverse_after_a_bump_returns_to_the_safe_pose() {
    let (mut h, start, _) = bumped_into_wall_ahead();
    let e = h.run_until(30.0, reverse_end);
    let SafetyEvent::ReverseFinished {
        position_error,
        heading_error,
    } = e
    else {
        panic!("reverse failed: {e:?}")
    };
    assert!(position_error <= 0.05 && heading_error <= 5f64.to_radians());
    assert!(h.pose().distance(&start) <= 0.05, "{:?}", h.pose());
    assert!(h.pose().heading_error(&start) <= 5f64.to_radians());
    assert_eq!(h.layer.state(), SafetyState::Idle);
    assert_eq!(h.layer.diagnostics().reverses_finished, 1);
}

#[test]
fn a_bump_and_its_reverse_keep_the_margin_and_the_limits() {
    let (mut h, _, _) = bumped_into_wall_ahead();
    h.run_until(30.0, reverse_end);
    // No contact, and the margin held to within one scan period of travel.
    let scan_travel = h.cfg.max_linear_speed * h.cfg.scan_period;
    assert!(
        h.min_clearance >= h.cfg.margin - scan_travel,
        "clearance {}",
        h.min_clearance
    );
    h.assert_no_contact();
    h.assert_limits();
}

#[test]
fn reverse_undoes_the_turn_of_l_and_r() {
    let cfg = ValidSafetyConfig::default();
    for (action, y) in [(Action::Left, 0.9), (Action::Right, -0.9)] {
        // A wall parallel to x at |y| = 0.9: the 45 deg drive runs into it.
        let n = if y > 0.0 { (0.0, 1.0) } else { (0.0, -1.0) };
        let mut h = Harness::new(cfg.clone(), vec![Obstacle::Wall { p: (0.0, y), n }]);
        h.place(Pose2D::new(0.0, 0.0, 0.1));
        h.warm_up();
        let start = h.pose();
        h.layer.start_move(action).unwrap();
        let SafetyEvent::Bumped(b) = h.run_until(15.0, is_bump) else {
            unreachable!()
        };
        assert_eq!(b.motion, Motion::Forward, "{action}: bumped while driving");
        let e = h.run_until(30.0, reverse_end);
        assert!(
            matches!(e, SafetyEvent::ReverseFinished { .. }),
            "{action}: {e:?}"
        );
        assert!(
            h.pose().distance(&start) <= 0.05,
            "{action}: {:?}",
            h.pose()
        );
        assert!(
            h.pose().heading_error(&start) <= 5f64.to_radians(),
            "{action}"
        );
        assert!(h.min_clearance > 0.0);
        h.assert_limits();
    }
}

#[test]
fn moves_and_reverses_hold_their_tolerances_with_actuator_lag_and_slip() {
    let cfg = ValidSafetyConfig::default();
    for action in Action::ALL {
        // Free space: the move completes.
        let mut h = Harness::new(cfg.clone(), vec![]);
        h.lag = 0.1;
        h.slip = 0.9;
        h.warm_up();
        let start = h.pose();
        h.layer.start_move(action).unwrap();
        let SafetyEvent::MoveCompleted { pose, .. } =
            h.run_until(30.0, |e| matches!(e, SafetyEvent::MoveCompleted { .. }))
        else {
            unreachable!()
        };
        let th = start.theta
            + match action {
                Action::Left => cfg.turn_angle,
                Action::Straight => 0.0,
                Action::Right => -cfg.turn_angle,
            };
        let goal = Pose2D::new(th.cos(), th.sin(), th);
        assert!(pose.distance(&goal) <= 0.02, "{action}: {pose:?}");
        assert!(pose.heading_error(&goal) <= 1.5f64.to_radians(), "{action}");
        h.run_for(0.5);
        assert!(
            h.pose().distance(&pose) <= 0.001,
            "{action}: kept moving after completion"
        );

        // A wall 0.8 m along the move's drive: bump, and the reverse still lands.
        let wall = Obstacle::Wall {
            p: (0.8 * th.cos(), 0.8 * th.sin()),
            n: (th.cos(), th.sin()),
        };
        let mut h = Harness::new(cfg.clone(), vec![wall]);
        h.lag = 0.1;
        h.slip = 0.9;
        h.warm_up();
        h.layer.start_move(action).unwrap();
        h.run_until(30.0, is_bump);
        let e = h.run_until(30.0, reverse_end);
        assert!(
            matches!(e, SafetyEvent::ReverseFinished { .. }),
            "{action}: {e:?}"
        );
        assert!(h.pose().distance(&start) <= 0.05 && h.pose().heading_error(&start) <= 0.087);
        assert!(h.min_clearance > 0.0);
    }
}

#[test]
fn bump_during_rotation_reverses_in_place() {
    let cfg = ValidSafetyConfig::default();
    // A post 0.05 m from the robot at 60 deg to the left: inside the margin.
    let b = 60f64.to_radians();
    let d = cfg.robot_radius + 0.05 + 0.05;
    let post = Obstacle::Post {
        c: (d * b.cos(), d * b.sin()),
        r: 0.05,
    };
    let mut h = Harness::new(cfg.clone(), vec![post]);
    h.warm_up();
    let start = h.pose();
    h.layer.start_move(Action::Left).unwrap();
    let SafetyEvent::Bumped(ev) = h.run_until(5.0, is_bump) else {
        unreachable!()
    };
    assert_eq!(ev.motion, Motion::RotateLeft);
    assert!(ev.distance < 0.0);
    let e = h.run_until(10.0, reverse_end);
    assert!(matches!(e, SafetyEvent::ReverseFinished { .. }), "{e:?}");
    assert!(h.pose().distance(&start) <= 0.05);
    // The right turn looks away from the post: it goes ahead.
    h.layer.start_move(Action::Right).unwrap();
    h.run_until(20.0, |e| matches!(e, SafetyEvent::MoveCompleted { .. }));
}

#[test]
fn start_into_a_blocked_direction_bumps_before_moving() {
    let cfg = ValidSafetyConfig::default();
    // Wall so close that the forward distance is already below the stop distance.
    let x = cfg.inflated_radius() + cfg.stop_distance / 2.0;
    let mut h = Harness::new(cfg, vec![wall_ahead(x)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    let cmd = h.layer.tick(h.t);
    assert_eq!(cmd, Twist::ZERO);
    assert!(h.layer.take_events().iter().any(is_bump));
    assert_eq!(h.layer.state(), SafetyState::Reversing);
}

/// A straight move at speed whose scans stop: the harness and the stamp of the last scan
/// the layer had, after 0.15 s without scans.
fn scans_stop_mid_move() -> (Harness, f64) {
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_for(1.5);
    assert!(h.cmd.linear > 0.2, "mid-move at speed: {:?}", h.cmd);
    h.scans_on = false;
    let last_scan = h.layer.diagnostics().last_scan_stamp.unwrap();
    h.run_for(0.15);
    (h, last_scan)
}

#[test]
fn watchdog_zeroes_velocity_within_150_ms_when_scans_stop() {
    let (h, last_scan) = scans_stop_mid_move();
    let first_zero = h
        .commands
        .iter()
        .find(|(t, c, _)| *t > last_scan && *c == Twist::ZERO)
        .expect("no zero command")
        .0;
    assert!(
        first_zero - last_scan <= 0.150,
        "zero after {} s",
        first_zero - last_scan
    );
    // And it stays zero while scans are missing.
    assert!(h
        .commands
        .iter()
        .filter(|(t, _, _)| *t >= first_zero)
        .all(|(_, c, _)| *c == Twist::ZERO));
}

#[test]
fn a_watchdog_trip_is_reported() {
    let (h, _) = scans_stop_mid_move();
    assert_eq!(h.layer.state(), SafetyState::Stale);
    assert_eq!(h.layer.diagnostics().watchdog_trips, 1);
    assert!(h
        .events
        .iter()
        .any(|(_, e)| matches!(e, SafetyEvent::WatchdogTripped { .. })));
    let age = h.layer.diagnostics().time_since_last_scan(h.t).unwrap();
    assert!(age >= 0.149, "{age}");
}

#[test]
fn a_move_resumes_and_completes_when_scans_return() {
    let (mut h, _) = scans_stop_mid_move();
    // The move resumes, ramping up from rest, and completes.
    h.scans_on = true;
    h.run_until(10.0, |e| matches!(e, SafetyEvent::MoveCompleted { .. }));
    assert!(h
        .events
        .iter()
        .any(|(_, e)| matches!(e, SafetyEvent::WatchdogCleared)));
    assert!(h.pose().x > 0.98 && h.pose().x < 1.01, "{:?}", h.pose());
    h.assert_limits();
}

#[test]
fn watchdog_zeroes_velocity_when_odometry_stops() {
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_for(1.0);
    h.odom_on = false;
    let t0 = h.t;
    h.run_for(0.15);
    let first_zero = h
        .commands
        .iter()
        .find(|(t, c, _)| *t > t0 && *c == Twist::ZERO)
        .unwrap()
        .0;
    assert!(first_zero - t0 <= 0.150);
    assert_eq!(h.layer.state(), SafetyState::Stale);
}

/// A straight move 0.5 s under way when a teleoperation command (returned) arrives and
/// runs for 0.3 s; the nearest wall is far.
fn teleop_during_a_move() -> (Harness, Twist) {
    let cfg = ValidSafetyConfig::default();
    let x = cfg.inflated_radius() + cfg.stop_distance / 2.0;
    let mut h = Harness::new(cfg, vec![wall_ahead(x + 2.0)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_for(0.5);
    let teleop = Twist::new(0.1, 0.2);
    h.layer.on_teleop(teleop, h.t);
    h.run_for(0.3);
    (h, teleop)
}

#[test]
fn teleop_cancels_the_move_and_takes_over() {
    let (mut h, teleop) = teleop_during_a_move();
    assert!(h.events.iter().any(|(_, e)| matches!(
        e,
        SafetyEvent::MoveCancelled {
            reason: CancelReason::Teleop,
            ..
        }
    )));
    assert_eq!(h.layer.state(), SafetyState::Teleop);
    assert_eq!(h.layer.output(), (teleop, Source::Teleop));
    assert_eq!(
        h.layer.start_move(Action::Left),
        Err(StartError::Teleop),
        "no move while teleop is in control"
    );
}

#[test]
fn teleop_times_out_and_moves_are_accepted_again() {
    let (mut h, _) = teleop_during_a_move();
    h.run_for(h.cfg.teleop_timeout + 0.3);
    assert_eq!(h.layer.state(), SafetyState::Idle);
    assert_eq!(h.layer.output().1, Source::Idle);
    assert_eq!(h.layer.start_move(Action::Left), Ok(()));
}

#[test]
fn safety_blocks_teleop_into_a_wall_but_not_away_from_it() {
    let cfg = ValidSafetyConfig::default();
    let x = cfg.inflated_radius() + cfg.stop_distance / 2.0;
    let mut h = Harness::new(cfg, vec![wall_ahead(x)]);
    h.warm_up();
    for _ in 0..20 {
        h.layer.on_teleop(Twist::new(0.2, 0.0), h.t);
        h.run_for(0.02);
    }
    assert_eq!(h.layer.output(), (Twist::ZERO, Source::Safety));
    assert!(h.layer.diagnostics().teleop_blocked_ticks > 0);
    assert!(h.min_clearance > 0.0);
    h.assert_no_contact();
    for _ in 0..20 {
        h.layer.on_teleop(Twist::new(-0.1, 0.0), h.t);
        h.run_for(0.02);
    }
    let (out, src) = h.layer.output();
    assert_eq!(src, Source::Teleop);
    assert!(out.linear < 0.0);
}

#[test]
fn a_cancelled_move_coasting_into_an_obstacle_is_stopped() {
    let cfg = ValidSafetyConfig::default();
    let mut h = Harness::new(cfg.clone(), vec![wall_ahead(0.9)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    // Cancel at full speed, shortly before the bump would have come: the ramp-down would
    // carry the robot on, unsupervised by a move, into the stop distance.
    while h.pose().x < 0.44 {
        h.step();
    }
    assert!(h.layer.cancel());
    let t_cancel = h.t;
    h.run_for(1.0);
    let stopped_by_safety = h.immediate_stops.iter().any(|&t| t > t_cancel)
        || h.commands
            .iter()
            .any(|c| c.0 > t_cancel && c.2 == Source::Safety);
    assert!(stopped_by_safety);
    // Ramping down at max_linear_accel alone would have ended near x = 0.53.
    assert!(h.pose().x < 0.51, "{:?}", h.pose());
    assert!(h.min_clearance >= cfg.margin);
    assert!(
        !h.events.iter().any(|(_, e)| is_bump(e)),
        "no move, so no bump event"
    );
}

#[test]
fn a_bogus_future_stamp_cannot_keep_the_watchdog_fresh() {
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_for(0.5);
    h.scans_on = false;
    let mut s = h.scan();
    s.stamp = 1e9;
    h.layer.on_scan(&s).unwrap();
    h.layer.on_teleop(Twist::new(0.2, 0.0), 1e9);
    h.run_for(0.15);
    assert_eq!(h.layer.state(), SafetyState::Stale);
    assert_eq!(h.cmd, Twist::ZERO);
    // The teleoperation command aged from the same clamped stamp: it has expired too.
    h.scans_on = true;
    h.run_for(1.0);
    assert_ne!(h.layer.state(), SafetyState::Teleop);
}

#[test]
fn rejected_scans_are_counted_and_do_not_feed_the_watchdog() {
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
    h.warm_up();
    h.scans_on = false;
    let mut bad = h.scan();
    bad.ranges.clear();
    assert_eq!(h.layer.on_scan(&bad), Err(ScanError::Empty));
    let mut bad = h.scan();
    bad.ranges.truncate(500);
    assert!(matches!(
        h.layer.on_scan(&bad),
        Err(ScanError::AngleMismatch { .. })
    ));
    for _ in 0..10 {
        let mut s = h.scan();
        s.ranges.push(1.0);
        assert!(h.layer.on_scan(&s).is_err());
        h.run_for(0.025);
    }
    let d = h.layer.diagnostics();
    assert_eq!(d.scans_rejected.empty, 1);
    assert_eq!(d.scans_rejected.angle_mismatch, 11);
    assert_eq!(h.layer.state(), SafetyState::Stale);
}

/// A 360 deg laser at the centre and a rear sector: the reverse is supervised behind.
fn rear_config() -> ValidSafetyConfig {
    SafetyConfig {
        laser_pose: Pose2D::new(0.0, 0.0, 0.0),
        rear_sector: Some(Sector::from_degrees(90.0, 270.0)),
        ..SafetyConfig::default()
    }
    .validate()
    .unwrap()
}

fn rear_harness(world: Vec<Obstacle>) -> Harness {
    Harness::with_laser(rear_config(), world, (-PI, PI - 2.0 * PI / 1440.0), 1440)
}

#[test]
fn bump_behind_aborts_the_reverse() {
    let cfg = rear_config();
    // Wall ahead stops the move; then someone stands behind the robot.
    let mut h = rear_harness(vec![wall_ahead(0.9)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_until(10.0, is_bump);
    h.run_until_at_rest(2.0);
    let rear = Obstacle::Wall {
        p: (h.pose().x - cfg.inflated_radius() - 0.15, 0.0),
        n: (-1.0, 0.0),
    };
    h.add_obstacle(rear);
    let e = h.run_until(20.0, reverse_end);
    let SafetyEvent::ReverseFailed {
        reason,
        position_error,
        ..
    } = e
    else {
        panic!("{e:?}")
    };
    assert!(matches!(reason, ReverseFailure::BumpBehind { .. }), "{e:?}");
    assert!(position_error > 0.05, "reported how far off it is");
    // It stopped: no motion afterwards, no contact with either wall.
    let p = h.pose();
    h.run_for(1.0);
    assert!(h.pose().distance(&p) < 0.02);
    assert!(h.min_clearance > 0.0, "{}", h.min_clearance);
    assert_eq!(h.layer.state(), SafetyState::Idle);
    assert_eq!(h.layer.diagnostics().reverses_failed, 1);
    // The next move starts from where the robot stands.
    assert!(h.layer.last_safe_pose().unwrap().distance(&h.pose()) < 0.02);
}

#[test]
fn rear_sector_reverse_finishes_when_clear() {
    let mut h = rear_harness(vec![wall_ahead(0.9)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_until(10.0, is_bump);
    let e = h.run_until(20.0, reverse_end);
    assert!(matches!(e, SafetyEvent::ReverseFinished { .. }), "{e:?}");
}

#[test]
fn stuck_reverse_times_out() {
    let cfg = SafetyConfig {
        reverse_timeout: 10.0,
        ..SafetyConfig::default()
    }
    .validate()
    .unwrap();
    let mut h = Harness::new(cfg, vec![wall_ahead(0.9)]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    h.run_until(10.0, is_bump);
    h.reverse_gain = 0.0; // wheels spin, the robot does not move backwards
    let e = h.run_until(15.0, reverse_end);
    assert!(
        matches!(
            e,
            SafetyEvent::ReverseFailed {
                reason: ReverseFailure::Timeout,
                ..
            }
        ),
        "{e:?}"
    );
    h.run_for(0.1);
    assert_eq!(h.cmd, Twist::ZERO);
}

#[test]
fn busy_and_no_odometry_are_refused() {
    let mut layer = SafetyLayer::new(ValidSafetyConfig::default());
    assert_eq!(
        layer.start_move(Action::Straight),
        Err(StartError::NoOdometry)
    );
    assert_eq!(layer.state(), SafetyState::Stale);
    assert_eq!(layer.tick(0.0), Twist::ZERO);
    let mut h = Harness::new(ValidSafetyConfig::default(), vec![]);
    h.warm_up();
    h.layer.start_move(Action::Straight).unwrap();
    assert!(matches!(
        h.layer.start_move(Action::Left),
        Err(StartError::Busy(SafetyState::Moving(Action::Straight)))
    ));
    assert!(h.layer.cancel());
    assert_eq!(h.layer.state(), SafetyState::Idle);
}

/// A 6 m x 6 m box with a few posts.
fn box_world() -> Vec<Obstacle> {
    let wall = |p: (f64, f64), n: (f64, f64)| Obstacle::Wall { p, n };
    let post = |x: f64, y: f64, r: f64| Obstacle::Post { c: (x, y), r };
    vec![
        wall((3.0, 0.0), (1.0, 0.0)),
        wall((-3.0, 0.0), (-1.0, 0.0)),
        wall((0.0, 3.0), (0.0, 1.0)),
        wall((0.0, -3.0), (0.0, -1.0)),
        post(1.4, 0.6, 0.15),
        post(-1.2, -1.3, 0.3),
        post(-0.9, 1.6, 0.1),
        post(1.5, -1.7, 0.2),
    ]
}

#[test]
fn random_moves_keep_the_margin_and_every_reverse_ends_near_the_safe_pose() {
    use rand::{Rng, SeedableRng};
    let cfg = ValidSafetyConfig::default();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut h = Harness::new(cfg.clone(), box_world());
    h.warm_up();
    let scan_travel = cfg.max_linear_speed * cfg.scan_period;
    let (mut moves, mut bumps, mut finished) = (0, 0, 0);
    let mut streak = 0;
    while moves < 150 {
        // A random policy gets cornered (every move bumps): carry the robot back to the
        // middle, as an operator would, with a random heading.
        if streak >= 4 {
            streak = 0;
            h.place(Pose2D::new(0.0, 0.0, rng.random_range(-PI..PI)));
            h.warm_up();
        }
        let action = Action::ALL[rng.random_range(0..3)];
        h.layer.start_move(action).unwrap();
        moves += 1;
        let e = h.run_until(40.0, |e| {
            matches!(
                e,
                SafetyEvent::MoveCompleted { .. } | SafetyEvent::Bumped(_)
            )
        });
        streak = if matches!(e, SafetyEvent::Bumped(_)) {
            streak + 1
        } else {
            0
        };
        if let SafetyEvent::Bumped(_) = e {
            bumps += 1;
            match h.run_until(40.0, reverse_end) {
                SafetyEvent::ReverseFinished { .. } => {
                    finished += 1;
                    // Ground truth agrees with the report (odometry is exact here).
                    let start = h.layer.last_safe_pose().unwrap();
                    assert!(h.pose().distance(&start) <= 0.05, "move {moves}");
                    assert!(h.pose().heading_error(&start) <= 5f64.to_radians());
                }
                // Without a rear sector only a timeout can fail a reverse, and there is no
                // reason for one here.
                other => panic!("move {moves}: {other:?}"),
            }
        }
        assert!(
            h.min_clearance >= cfg.margin - scan_travel,
            "move {moves} ({action}): clearance {}",
            h.min_clearance
        );
    }
    assert!(
        bumps > 10 && bumps < moves,
        "a mix of bumps ({bumps}) and completions"
    );
    assert_eq!(finished, bumps);
    assert_eq!(h.layer.diagnostics().bumps, bumps as u64);
    let d = h.layer.diagnostics();
    let hist: u64 = d.near_miss.counts.iter().sum::<u64>() + d.near_miss.overflow;
    assert_eq!(hist, d.moves_completed);
    eprintln!(
        "{moves} moves, {bumps} bumps, min clearance {:.3} m",
        h.min_clearance
    );
    h.assert_limits();
}

#[test]
fn recovery_turn_rotates_in_place_without_driving() {
    let cfg = ValidSafetyConfig::default();
    // A wall 0.45 m ahead: every move would bump, a turn in place must not.
    let mut h = Harness::new(cfg.clone(), vec![wall_ahead(0.7)]);
    h.warm_up();
    let start = h.pose();
    h.layer
        .start_recovery_turn(std::f64::consts::PI * 0.999)
        .unwrap();
    let e = h.run_until(20.0, |e| matches!(e, SafetyEvent::MoveCompleted { .. }));
    let SafetyEvent::MoveCompleted { pose, .. } = e else {
        unreachable!()
    };
    assert!(pose.distance(&start) < 0.01, "drove: {pose:?}");
    let expect = radae_nav::geometry::normalize_angle(start.theta + std::f64::consts::PI * 0.999);
    assert!(
        radae_nav::geometry::normalize_angle(pose.theta - expect).abs() < 2f64.to_radians(),
        "{pose:?}"
    );
    assert!(!h.events.iter().any(|(_, e)| is_bump(e)));
    assert_eq!(h.layer.state(), SafetyState::Idle);
}
