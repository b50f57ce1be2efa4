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
use crate::ros::runner::{period_param, Context, NodeFailure, NodeTask};
use crate::safety::{SafetyConfig, SafetyEvent, SafetyLayer, SafetyState};
use crate::Action;
use std::time::{Duration, Instant};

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
        let cfg = node.params_over(SafetyConfig::default())?;
        let cfg = cfg
            .validate()
            .map_err(|e| NodeFailure::Config(format!("safety parameters: {e}")))?;
        let recovery_angle: f64 = node.param_or("recovery_angle", std::f64::consts::PI)?;
        let diagnostics_period = period_param(node, "diagnostics_period", 1.0)?;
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
