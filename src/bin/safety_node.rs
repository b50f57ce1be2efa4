//! `safety_node`: the laser used as a bump sensor, the discrete moves and the reverse to the
//! last safe pose, as a ROS node ([`radae_nav::safety::SafetyLayer`] on topics). The only
//! publisher of cmd_vel.
//!
//! Subscribes: `scan` (sensor_msgs/LaserScan), `odom` (nav_msgs/Odometry),
//! `radae/move_command` (radae_nav/MoveCommand), `cmd_vel_teleop` (geometry_msgs/Twist,
//! optional). Publishes: `cmd_vel` (geometry_msgs/Twist), `radae/bump`
//! (radae_nav/BumpEvent), `radae/move_status` (radae_nav/MoveStatus), `radae/move_labels`
//! (radae_nav/MoveLabels: the laser's verdict on every move, after every scan),
//! `/diagnostics`.
//! Parameters: every field of [`radae_nav::safety::SafetyConfig`] by name (e.g.
//! `stop_distance`, `straight_sector.min`), `recovery_angle` (rad), `diagnostics_period` (s).

use radae_nav::checked::Validate;
use radae_nav::geometry::Twist;
use radae_nav::ros::msg::radae_nav::{BumpEvent, MoveCommand, MoveLabels, MoveStatus};
use radae_nav::ros::msg::{diagnostic_msgs, geometry_msgs, nav_msgs, sensor_msgs};
use radae_nav::ros::{convert, Node, Qos, RosError};
use radae_nav::safety::{SafetyConfig, SafetyEvent, SafetyLayer, SafetyState};
use radae_nav::Action;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Counters of input the node dropped before it reached the layer.
#[derive(Default)]
struct Dropped {
    /// Scans whose geometry fields are unusable.
    bad_geometry: u64,
    /// Scans stamped before the last accepted one.
    out_of_order: u64,
    /// Move commands with an unknown move or refused by the layer.
    bad_commands: u64,
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("safety_node: {e}");
            ExitCode::FAILURE
        }
    }
}

fn status(node: &Node, episode: u32, mv: u8, status: u8, detail: impl Into<String>) -> MoveStatus {
    MoveStatus {
        header: convert::header(node.now(), "base_link"),
        episode,
        r#move: mv,
        status,
        detail: detail.into(),
    }
}

fn run() -> Result<(), RosError> {
    let node = Node::init("safety_node")?;
    let cfg = node.params_over(SafetyConfig::default())?;
    let cfg = cfg
        .validate()
        .map_err(|e| RosError::Config(format!("safety parameters: {e}")))?;
    let recovery_angle: f64 = node.param_or("recovery_angle", std::f64::consts::PI)?;
    let diag_period: f64 = node.param_or("diagnostics_period", 1.0)?;
    let scan_period = cfg.scan_period;
    let mut layer = SafetyLayer::new(cfg);

    let scans = node.subscribe::<sensor_msgs::LaserScan>("scan", Qos::sensor_data())?;
    let odoms = node.subscribe::<nav_msgs::Odometry>("odom", Qos::sensor_data())?;
    let commands = node.subscribe::<MoveCommand>("radae/move_command", Qos::default())?;
    let teleop = node.subscribe::<geometry_msgs::Twist>("cmd_vel_teleop", Qos::default())?;
    let cmd_vel = node.publisher::<geometry_msgs::Twist>("cmd_vel", Qos::default())?;
    let bumps = node.publisher::<BumpEvent>("radae/bump", Qos::default().with_depth(50))?;
    let statuses =
        node.publisher::<MoveStatus>("radae/move_status", Qos::default().with_depth(50))?;
    // The laser's verdict on L, S and R after every accepted scan: radae_node's dense labels.
    let labels =
        node.publisher::<MoveLabels>("radae/move_labels", Qos::default().with_depth(10))?;
    let diagnostics =
        node.publisher::<diagnostic_msgs::DiagnosticArray>("/diagnostics", Qos::default())?;
    node.info(format!(
        "safety_node up: stop distance {:.3} m, watchdog {:.3} s",
        layer.config().stop_distance,
        layer.config().watchdog_timeout
    ));

    let mut dropped = Dropped::default();
    let mut current: (u32, u8) = (0, 0);
    let mut last_stamp: Option<f64> = None;
    let mut last_tick: Option<f64> = None;
    let mut last_tick_wall = 0.0;
    let mut last_diag = Instant::now();
    let mut stale_reported = false;
    let wait = Duration::from_secs_f64(scan_period.max(0.001));
    // The wall clock beside the ROS clock: the watchdog judges a stall on both, so that a
    // simulator faster than real time is not mistaken for one (radae_nav::safety::watchdog).
    let start = Instant::now();
    let wall = || start.elapsed().as_secs_f64();
    while node.ok() {
        let scan_msg = scans.recv_timeout(wait);
        for o in odoms.drain() {
            layer.on_odometry_at(&convert::odometry_from_msg(&o), wall());
        }
        for t in teleop.drain() {
            let now = node.now().as_secs();
            layer.on_teleop(convert::twist_from_msg(&t), now);
        }
        for c in commands.drain() {
            let started = match c.r#move {
                MoveCommand::MOVE_RECOVERY => layer.start_recovery_turn(recovery_angle),
                m => match Action::from_index(m as usize) {
                    Some(a) => layer.start_move(a),
                    None => {
                        dropped.bad_commands += 1;
                        node.error(format!("move command with unknown move {m}: dropped"));
                        statuses.publish(status(
                            &node,
                            c.episode,
                            m,
                            MoveStatus::STATUS_ABORTED,
                            format!("unknown move {m}"),
                        ))?;
                        continue;
                    }
                },
            };
            match started {
                Ok(()) => current = (c.episode, c.r#move),
                Err(e) => {
                    dropped.bad_commands += 1;
                    node.warn(format!(
                        "move {} of episode {} refused: {e}",
                        c.r#move, c.episode
                    ));
                    statuses.publish(status(
                        &node,
                        c.episode,
                        c.r#move,
                        MoveStatus::STATUS_ABORTED,
                        format!("refused: {e}"),
                    ))?;
                }
            }
        }
        // The control loop ticks once per accepted scan at the scan's stamp (as the
        // in-process driver does), and on its own when scans stop, so the watchdog fires.
        let mut tick_at = None;
        if let Some(m) = scan_msg {
            match convert::laser_scan_from_msg(&m) {
                Err(e) => {
                    dropped.bad_geometry += 1;
                    node.error(format!("scan dropped: {e}"));
                }
                Ok(scan) if last_stamp.is_some_and(|t| scan.stamp < t) => {
                    dropped.out_of_order += 1;
                    node.error(format!(
                        "scan dropped: stamp {:.3} is before the last one {:.3}",
                        scan.stamp,
                        last_stamp.unwrap_or_default()
                    ));
                }
                Ok(scan) => match layer.on_scan_at(&scan, wall()) {
                    Err(e) => node.error(format!("scan rejected (counted): {e}")),
                    Ok(outcome) => {
                        last_stamp = Some(scan.stamp);
                        if let Some(stop) = outcome.stop {
                            // A bump stops the robot in the same callback, before any tick.
                            cmd_vel.publish(convert::twist_to_msg(&stop))?;
                        }
                        tick_at = Some(scan.stamp);
                        if let Some(c) = layer.detector().corridor() {
                            labels.publish(radae_nav::ros::nav::move_labels(&c))?;
                        }
                    }
                },
            }
        }
        let now = node.now().as_secs();
        let tick_at = match tick_at {
            Some(t) => Some(t.max(last_tick.unwrap_or(t))),
            // Without scans for two periods, tick on the clock so the watchdog fires (a paused
            // sim clock needs no ticks). Two periods of wall time too: the watchdog waits for
            // that much silence anyway, and a tick on a sim clock running ahead of late scans
            // would hold the control loop's time still until their stamps catch up.
            None if last_tick.is_none_or(|t| {
                now >= t + 2.0 * scan_period && wall() >= last_tick_wall + 2.0 * scan_period
            }) =>
            {
                Some(now)
            }
            None => None,
        };
        if let Some(t) = tick_at {
            let cmd: Twist = layer.tick_at(t, wall());
            last_tick = Some(t);
            last_tick_wall = wall();
            cmd_vel.publish(convert::twist_to_msg(&cmd))?;
        }
        for ev in layer.take_events() {
            let (ep, mv) = current;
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
            let msgs = radae_nav::ros::nav::event_messages(&ev, ep, mv, node.now());
            if let Some(b) = msgs.bump {
                bumps.publish(b)?;
            }
            if let Some(s) = msgs.status {
                statuses.publish(s)?;
            }
        }
        // While stale, say so (once per trip) so that radae_node waits.
        let stale = layer.state() == SafetyState::Stale;
        if stale && !stale_reported {
            let (ep, mv) = current;
            statuses.publish(status(
                &node,
                ep,
                mv,
                MoveStatus::STATUS_WAITING,
                "stale scan or odometry",
            ))?;
        }
        stale_reported = stale;
        if last_diag.elapsed().as_secs_f64() >= diag_period {
            last_diag = Instant::now();
            diagnostics.publish(diagnostic_array(&node, &layer, &dropped, now))?;
        }
    }
    // Leave the robot standing.
    let _ = cmd_vel.publish(convert::twist_to_msg(&Twist::ZERO));
    Ok(())
}

fn kv(key: &str, value: impl ToString) -> diagnostic_msgs::KeyValue {
    diagnostic_msgs::KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

fn diagnostic_array(
    node: &Node,
    layer: &SafetyLayer,
    dropped: &Dropped,
    now: f64,
) -> diagnostic_msgs::DiagnosticArray {
    let d = layer.diagnostics();
    let rejected = &d.scans_rejected;
    let since = d
        .time_since_last_scan(now)
        .map_or("never".to_string(), |t| format!("{t:.3}"));
    let state = layer.state();
    let level = match state {
        SafetyState::Stale => diagnostic_msgs::DiagnosticStatus::WARN,
        _ => diagnostic_msgs::DiagnosticStatus::OK,
    };
    let hist = d
        .near_miss
        .counts
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(",");
    let values = vec![
        kv("state", format!("{state:?}")),
        kv("bumps", d.bumps),
        kv("moves_completed", d.moves_completed),
        kv("moves_timed_out", d.moves_timed_out),
        kv("moves_cancelled", d.moves_cancelled),
        kv("reverses_finished", d.reverses_finished),
        kv("reverses_failed", d.reverses_failed),
        kv("watchdog_trips", d.watchdog_trips),
        kv("scans_accepted", d.scans_accepted),
        kv(
            "scans_rejected",
            rejected.total() + dropped.bad_geometry + dropped.out_of_order,
        ),
        kv("scans_rejected_empty", rejected.empty),
        kv("scans_rejected_angle_mismatch", rejected.angle_mismatch),
        kv(
            "scans_rejected_bad_increment",
            rejected.bad_increment + dropped.bad_geometry,
        ),
        kv("scans_rejected_no_valid_beams", rejected.no_valid_beams),
        kv("scans_rejected_out_of_order", dropped.out_of_order),
        kv("commands_refused", dropped.bad_commands),
        kv("near_miss_bin_width", d.near_miss.bin_width),
        kv("near_miss_histogram", hist),
        kv("near_miss_overflow", d.near_miss.overflow),
        kv("time_since_last_scan", since),
    ];
    diagnostic_msgs::DiagnosticArray {
        header: convert::header(node.now(), ""),
        status: vec![diagnostic_msgs::DiagnosticStatus {
            level,
            name: format!("{}: safety layer", node.name()),
            message: format!("{state:?}"),
            hardware_id: String::new(),
            values,
        }],
    }
}
