//! safety_node's task: [`crate::safety::SafetyLayer`] on topics, the only publisher of
//! cmd_vel. Topics and parameters are listed in the binary's documentation
//! (`src/bin/safety_node.rs`).

use crate::checked::Validate;
use crate::geometry::Twist;
use crate::ros::backend::Qos;
use crate::ros::convert;
use crate::ros::diagnostics::{ClockWatch, Dropped, Level, StatusBuilder};
use crate::ros::error::RosError;
use crate::ros::handles::{Publisher, Subscription};
use crate::ros::msg::diagnostic_msgs::DiagnosticStatus;
use crate::ros::msg::radae_nav::{BumpEvent, MoveCommand, MoveLabels, MoveStatus};
use crate::ros::msg::{geometry_msgs, nav_msgs, sensor_msgs};
use crate::ros::nav as navmsg;
use crate::ros::node::Node;
use crate::ros::params::{
    period, spec, ParamSpec, Range, SettingsError, AT_LEAST_ONE, NON_NEGATIVE,
};
use crate::ros::runner::{Context, NodeFailure, NodeTask};
use crate::safety::{SafetyConfig, SafetyEvent, SafetyLayer, SafetyState, ValidSafetyConfig};
use crate::Action;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// safety_node's parameters: the safety layer's configuration (its fields at the top level,
/// as a params file or `-p stop_distance:=0.2` names them) and the node's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SafetyParams {
    /// The safety layer ([`SafetyConfig`]).
    #[serde(flatten)]
    pub safety: SafetyConfig,
    /// Angle of the recovery turn radae_node asks for when trapped, rad (default pi).
    pub recovery_angle: f64,
    /// Period of the /diagnostics status, s (default 1).
    pub diagnostics_period: f64,
}

impl Default for SafetyParams {
    fn default() -> Self {
        SafetyParams {
            safety: SafetyConfig::default(),
            recovery_angle: std::f64::consts::PI,
            diagnostics_period: 1.0,
        }
    }
}

/// [`SafetyParams`] checked: the layer's configuration and the node's periods.
pub struct ValidSafetyParams {
    /// The checked layer configuration.
    pub safety: ValidSafetyConfig,
    /// The recovery turn, rad (finite).
    pub recovery_angle: f64,
    /// The diagnostics period.
    pub diagnostics_period: Duration,
}

impl Validate for SafetyParams {
    type Valid = ValidSafetyParams;
    type Error = SettingsError;

    fn validate(self) -> Result<ValidSafetyParams, Self::Error> {
        let bad = SettingsError::new;
        if !self.recovery_angle.is_finite() {
            return Err(bad(format!(
                "recovery_angle: {} is not a finite angle",
                self.recovery_angle
            )));
        }
        let diagnostics_period = period("diagnostics_period", self.diagnostics_period)?;
        // The node waits up to one scan period for a scan: a time Duration can hold.
        period("scan_period", self.safety.scan_period)?;
        let safety = self
            .safety
            .validate()
            .map_err(|e| bad(format!("safety parameters: {e}")))?;
        Ok(ValidSafetyParams {
            safety,
            recovery_angle: self.recovery_angle,
            diagnostics_period,
        })
    }
}

/// What `ros2 param describe /safety_node NAME` says: every leaf of [`SafetyParams`] but
/// `rear_sector` (unset by default: a front-mounted laser sees nothing behind).
pub const SAFETY_PARAMS: &[ParamSpec] = &[
    spec("robot_radius", "Radius of the robot's circular footprint, m; > 0", NON_NEGATIVE),
    spec("laser_pose.x", "Laser frame x in the base frame, m", Range::Any),
    spec("laser_pose.y", "Laser frame y in the base frame, m", Range::Any),
    spec("laser_pose.theta", "Laser frame heading in the base frame, rad", Range::Any),
    spec("margin", "Clearance kept to every obstacle, m; >= 0", NON_NEGATIVE),
    spec(
        "stop_distance",
        "Stop when the robot could travel at most this far before its clearance falls to \
         margin, m; > 0 and at least the braking distance at max_linear_speed plus one scan \
         period of travel",
        NON_NEGATIVE,
    ),
    spec(
        "turn_stop_distance",
        "stop_distance for in-place turns, m; >= -margin",
        Range::Any,
    ),
    spec("brake_deceleration", "Deceleration on a zero command, m/s^2; > 0", NON_NEGATIVE),
    spec("straight_sector.min", "First bearing checked for straight moves, rad; min < max, max - min <= 2 pi", Range::Any),
    spec("straight_sector.max", "Last bearing checked for straight moves, rad", Range::Any),
    spec("turn_sector.min", "First bearing checked for a left turn (mirrored for right), rad; min < max, max - min <= 2 pi", Range::Any),
    spec("turn_sector.max", "Last bearing checked for a left turn, rad", Range::Any),
    spec("min_consecutive_beams", "In-path beams in a row within stop_distance for a bump; >= 1", AT_LEAST_ONE),
    spec("hysteresis", "A blocked direction clears this much beyond its threshold, m; >= 0", NON_NEGATIVE),
    spec("scan_period", "Nominal scan period, s; > 0", NON_NEGATIVE),
    spec("watchdog_timeout", "No scan or odometry for this long stops the robot, s; > scan_period", NON_NEGATIVE),
    spec("teleop_timeout", "A teleoperation command is obeyed this long, s; > 0", NON_NEGATIVE),
    spec("max_linear_speed", "Forward speed limit, m/s; > 0", NON_NEGATIVE),
    spec("max_angular_speed", "Turn-rate limit, rad/s; > 0", NON_NEGATIVE),
    spec("max_linear_accel", "Linear acceleration limit, m/s^2; > 0", NON_NEGATIVE),
    spec("max_angular_accel", "Angular acceleration limit, rad/s^2; > 0", NON_NEGATIVE),
    spec("reverse_speed", "Speed reversing to the last safe pose, m/s; > 0, <= max_linear_speed", NON_NEGATIVE),
    spec("move_delta", "Drive length of every move (delta), m; > 0", NON_NEGATIVE),
    spec("turn_angle", "Rotation of L and R before their drive, rad; > 0, <= pi", Range::Float(0.0, std::f64::consts::PI)),
    spec("goal_tolerance", "A drive is complete this close to its goal, m; > 0, < reverse_position_tolerance", NON_NEGATIVE),
    spec("goal_angle_tolerance", "A rotation is complete this close to its goal, rad; > 0, < reverse_heading_tolerance", NON_NEGATIVE),
    spec("reverse_position_tolerance", "A reverse ends this close to the last safe pose, m; > 0", NON_NEGATIVE),
    spec("reverse_heading_tolerance", "A reverse ends this close to the last safe heading, rad; > 0", NON_NEGATIVE),
    spec("reverse_timeout", "A reverse is abandoned after this long, s; > 0 and long enough for a full reverse", NON_NEGATIVE),
    spec("move_timeout", "A move is abandoned after this long, s; > 0 and long enough for a move", NON_NEGATIVE),
    spec("settle_timeout", "After a bump, wait this long at most for the robot to stop, s; >= 0", NON_NEGATIVE),
    spec("path_spacing", "Spacing of the recorded path's poses, m (rad for turns); > 0", NON_NEGATIVE),
    spec("near_miss_bin_width", "Width of a near-miss histogram bin, m; > 0", NON_NEGATIVE),
    spec("near_miss_bins", "Near-miss histogram bins; >= 1", AT_LEAST_ONE),
    spec("recovery_angle", "Angle of the recovery turn when trapped, rad; finite", Range::Any),
    spec("diagnostics_period", "Period of the /diagnostics status, s; > 0", NON_NEGATIVE),
];

// Drop causes, as `Dropped` counts them.
/// Scans whose geometry fields are unusable.
const BAD_GEOMETRY: &str = "bad_geometry";
/// Scans stamped before the last accepted one.
const OUT_OF_ORDER: &str = "out_of_order";
/// Move commands with an unknown move or refused by the layer.
const BAD_COMMAND: &str = "bad_command";

/// The node's topics.
struct Io {
    scans: Subscription<sensor_msgs::LaserScan>,
    odoms: Subscription<nav_msgs::Odometry>,
    commands: Subscription<MoveCommand>,
    teleop: Subscription<geometry_msgs::Twist>,
    cmd_vel: Publisher<geometry_msgs::Twist>,
    bumps: Publisher<BumpEvent>,
    statuses: Publisher<MoveStatus>,
    /// The laser's verdict on L, S and R after every accepted scan: radae_node's labels.
    labels: Publisher<MoveLabels>,
}

impl Io {
    fn new(node: &Node) -> Result<Self, RosError> {
        let deep = Qos::default().with_depth(50);
        Ok(Io {
            scans: node.subscribe("scan", Qos::sensor_data())?,
            odoms: node.subscribe("odom", Qos::sensor_data())?,
            commands: node.subscribe("radae/move_command", Qos::default())?,
            teleop: node.subscribe("cmd_vel_teleop", Qos::default())?,
            cmd_vel: node.publisher("cmd_vel", Qos::default())?,
            bumps: node.publisher("radae/bump", deep)?,
            statuses: node.publisher("radae/move_status", deep)?,
            labels: node.publisher("radae/move_labels", Qos::default().with_depth(10))?,
        })
    }

    /// Publishes a move status for move `mv` of `episode`.
    fn status(
        &self,
        node: &Node,
        (episode, mv): (u32, u8),
        status: u8,
        detail: impl Into<String>,
    ) -> Result<(), RosError> {
        self.statuses.publish(MoveStatus {
            header: convert::header(node.now(), "base_link"),
            episode,
            r#move: mv,
            status,
            detail: detail.into(),
        })
    }

    /// Sends `t` to the base.
    fn drive(&self, t: &Twist) -> Result<(), RosError> {
        self.cmd_vel.publish(convert::twist_to_msg(t))
    }
}

/// The safety layer as a node: [`NodeTask`] for safety_node.
pub struct SafetyNode {
    io: Io,
    layer: SafetyLayer,
    recovery_angle: f64,
    diagnostics_period: Duration,
    scan_period: f64,
    /// The episode and move being executed.
    current: (u32, u8),
    last_stamp: Option<f64>,
    last_tick: Option<f64>,
    last_tick_wall: f64,
    stale_reported: bool,
    /// Scan stamps against the ROS clock: a wrong `use_sim_time` is reported, not just held.
    clock: ClockWatch,
    /// The wall clock beside the ROS clock: the watchdog judges a stall on both, so that a
    /// simulator faster than real time is not mistaken for one (crate::safety::watchdog).
    start: Instant,
}

impl NodeTask for SafetyNode {
    fn new(node: &Node) -> Result<Self, NodeFailure> {
        let (
            _,
            ValidSafetyParams {
                safety: cfg,
                recovery_angle,
                diagnostics_period,
            },
        ) = node.settings(SafetyParams::default(), SAFETY_PARAMS)?;
        let scan_period = cfg.scan_period;
        let layer = SafetyLayer::new(cfg);
        let io = Io::new(node)?;
        node.info(format!(
            "safety_node up: stop distance {:.3} m, watchdog {:.3} s",
            layer.config().stop_distance,
            layer.config().watchdog_timeout
        ));
        Ok(SafetyNode {
            io,
            layer,
            recovery_angle,
            diagnostics_period,
            scan_period,
            current: (0, 0),
            last_stamp: None,
            last_tick: None,
            last_tick_wall: 0.0,
            stale_reported: false,
            clock: ClockWatch::new("scan"),
            start: Instant::now(),
        })
    }

    fn tick(&mut self, cx: &mut Context) -> Result<(), NodeFailure> {
        let Context { node, dropped, .. } = cx;
        let scan = self
            .io
            .scans
            .recv_timeout(Duration::from_secs_f64(self.scan_period.max(0.001)));
        for o in self.io.odoms.drain() {
            let wall = self.wall();
            self.layer
                .on_odometry_at(&convert::odometry_from_msg(&o), wall);
        }
        for t in self.io.teleop.drain() {
            let now = node.now().as_secs();
            self.layer.on_teleop(convert::twist_from_msg(&t), now);
        }
        for c in self.io.commands.drain() {
            self.on_command(node, dropped, &c)?;
        }
        // The control loop ticks once per accepted scan at the scan's stamp (as the
        // in-process driver does), and on its own when scans stop, so the watchdog fires.
        let scan_at = match scan {
            Some(m) => {
                self.clock.observe(node, m.header.stamp);
                self.on_scan(node, dropped, &m)?
            }
            None => None,
        };
        self.control(node, scan_at)?;
        self.publish_events(node)?;
        // While stale, say so (once per trip) so that radae_node waits.
        let stale = self.layer.state() == SafetyState::Stale;
        if stale && !self.stale_reported {
            let status = MoveStatus::STATUS_WAITING;
            self.io
                .status(node, self.current, status, "stale scan or odometry")?;
        }
        self.stale_reported = stale;
        Ok(())
    }

    fn diagnostics_period(&self) -> Duration {
        self.diagnostics_period
    }

    fn status(&self, cx: &Context) -> Option<DiagnosticStatus> {
        Some(self.diagnostics(&cx.node, &cx.dropped))
    }

    fn stop(&mut self, _cx: &mut Context) {
        // Leave the robot standing.
        let _ = self.io.drive(&Twist::ZERO);
    }
}

impl SafetyNode {
    /// Wall seconds since start.
    fn wall(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    /// Starts the commanded move, or answers that it was refused.
    fn on_command(
        &mut self,
        node: &Node,
        dropped: &mut Dropped,
        c: &MoveCommand,
    ) -> Result<(), RosError> {
        let started = match c.r#move {
            MoveCommand::MOVE_RECOVERY => self.layer.start_recovery_turn(self.recovery_angle),
            m => match Action::from_index(m as usize) {
                Some(a) => self.layer.start_move(a),
                None => {
                    dropped.count(BAD_COMMAND);
                    node.error(format!("move command with unknown move {m}: dropped"));
                    let aborted = MoveStatus::STATUS_ABORTED;
                    return self.io.status(
                        node,
                        (c.episode, m),
                        aborted,
                        format!("unknown move {m}"),
                    );
                }
            },
        };
        match started {
            Ok(()) => {
                self.current = (c.episode, c.r#move);
                Ok(())
            }
            Err(e) => {
                dropped.count(BAD_COMMAND);
                node.warn(format!(
                    "move {} of episode {} refused: {e}",
                    c.r#move, c.episode
                ));
                let aborted = MoveStatus::STATUS_ABORTED;
                self.io.status(
                    node,
                    (c.episode, c.r#move),
                    aborted,
                    format!("refused: {e}"),
                )
            }
        }
    }

    /// Feeds one scan to the layer; the stamp to tick at when it was accepted.
    fn on_scan(
        &mut self,
        node: &Node,
        dropped: &mut Dropped,
        m: &sensor_msgs::LaserScan,
    ) -> Result<Option<f64>, RosError> {
        let scan = match convert::laser_scan_from_msg(m) {
            Ok(s) => s,
            Err(e) => {
                dropped.count(BAD_GEOMETRY);
                node.error(format!("scan dropped: {e}"));
                return Ok(None);
            }
        };
        if let Some(last) = self.last_stamp.filter(|&t| scan.stamp < t) {
            dropped.count(OUT_OF_ORDER);
            node.error(format!(
                "scan dropped: stamp {:.3} is before the last one {last:.3}",
                scan.stamp
            ));
            return Ok(None);
        }
        let wall = self.wall();
        match self.layer.on_scan_at(&scan, wall) {
            Err(e) => {
                node.error(format!("scan rejected (counted): {e}"));
                Ok(None)
            }
            Ok(outcome) => {
                self.last_stamp = Some(scan.stamp);
                if let Some(stop) = outcome.stop {
                    // A bump stops the robot in the same callback, before any tick.
                    self.io.drive(&stop)?;
                }
                if let Some(c) = self.layer.detector().corridor() {
                    self.io.labels.publish(navmsg::move_labels(&c))?;
                }
                Ok(Some(scan.stamp))
            }
        }
    }

    /// Ticks the control loop at the scan's stamp, or on the clock when scans stop.
    fn control(&mut self, node: &Node, scan_at: Option<f64>) -> Result<(), RosError> {
        let now = node.now().as_secs();
        let period = self.scan_period;
        let tick_at = match scan_at {
            Some(t) => Some(t.max(self.last_tick.unwrap_or(t))),
            // Without scans for two periods, tick on the clock so the watchdog fires (a paused
            // sim clock needs no ticks). Two periods of wall time too: the watchdog waits for
            // that much silence anyway, and a tick on a sim clock running ahead of late scans
            // would hold the control loop's time still until their stamps catch up.
            None if self.last_tick.is_none_or(|t| {
                now >= t + 2.0 * period && self.wall() >= self.last_tick_wall + 2.0 * period
            }) =>
            {
                Some(now)
            }
            None => None,
        };
        let Some(t) = tick_at else { return Ok(()) };
        let cmd: Twist = self.layer.tick_at(t, self.wall());
        self.last_tick = Some(t);
        self.last_tick_wall = self.wall();
        self.io.drive(&cmd)
    }

    /// Logs the layer's events and publishes them as bumps and move statuses.
    fn publish_events(&mut self, node: &Node) -> Result<(), RosError> {
        for ev in self.layer.take_events() {
            let (ep, mv) = self.current;
            match &ev {
                SafetyEvent::Bumped(b) => node.info(format!(
                    "bump in episode {ep}: {:.3} m at {:.2} rad",
                    b.distance, b.bearing
                )),
                SafetyEvent::WatchdogTripped {
                    scan_age,
                    odom_age,
                    scan_silence,
                    odom_silence,
                } => node.warn(format!(
                    "watchdog: scan age {scan_age:?} s (none new for {scan_silence:?} s of \
                     wall time), odometry age {odom_age:?} s (none new for {odom_silence:?} \
                     s): holding still"
                )),
                SafetyEvent::WatchdogCleared => node.info("watchdog cleared"),
                _ => {}
            }
            let msgs = navmsg::event_messages(&ev, ep, mv, node.now());
            if let Some(b) = msgs.bump {
                self.io.bumps.publish(b)?;
            }
            if let Some(s) = msgs.status {
                self.io.statuses.publish(s)?;
            }
        }
        Ok(())
    }

    /// The layer's status: state, moves, scans accepted and rejected by cause.
    fn diagnostics(&self, node: &Node, dropped: &Dropped) -> DiagnosticStatus {
        let d = self.layer.diagnostics();
        let rejected = &d.scans_rejected;
        let since = d
            .time_since_last_scan(node.now().as_secs())
            .map_or("never".to_string(), |t| format!("{t:.3}"));
        let state = self.layer.state();
        let level = match state {
            SafetyState::Stale => Level::Warn,
            _ => Level::Ok,
        };
        let hist = d
            .near_miss
            .counts
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let (bad_geometry, out_of_order) = (dropped.get(BAD_GEOMETRY), dropped.get(OUT_OF_ORDER));
        let name = format!("{}: safety layer", node.name());
        let status = StatusBuilder::new(name, level, format!("{state:?}"))
            .with("state", format!("{state:?}"))
            .with("bumps", d.bumps)
            .with("moves_completed", d.moves_completed)
            .with("moves_timed_out", d.moves_timed_out)
            .with("moves_cancelled", d.moves_cancelled)
            .with("reverses_finished", d.reverses_finished)
            .with("reverses_failed", d.reverses_failed)
            .with("watchdog_trips", d.watchdog_trips)
            .with("scans_accepted", d.scans_accepted)
            .with(
                "scans_rejected",
                rejected.total() + bad_geometry + out_of_order,
            )
            .with("scans_rejected_empty", rejected.empty)
            .with("scans_rejected_angle_mismatch", rejected.angle_mismatch)
            .with(
                "scans_rejected_bad_increment",
                rejected.bad_increment + bad_geometry,
            )
            .with("scans_rejected_no_valid_beams", rejected.no_valid_beams)
            .with("scans_rejected_out_of_order", out_of_order)
            .with("commands_refused", dropped.get(BAD_COMMAND))
            .with("near_miss_bin_width", d.near_miss.bin_width)
            .with("near_miss_histogram", hist)
            .with("near_miss_overflow", d.near_miss.overflow)
            .with("time_since_last_scan", since);
        self.clock.status(node, status).build()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_described_and_defaults_pass() {
        let p = SafetyParams::default();
        assert_eq!(
            crate::ros::params::undescribed(&p, SAFETY_PARAMS),
            Vec::<String>::new()
        );
        assert!(p.validate().is_ok());
        let bad = SafetyParams {
            diagnostics_period: 0.0,
            ..SafetyParams::default()
        };
        let e = bad.validate().err().unwrap().to_string();
        assert!(e.contains("diagnostics_period"), "{e}");
    }
}
