//! `hokuyo_node`: a Hokuyo laser (SCIP 2.0, serial or Ethernet) as a ROS 1 or ROS 2 node, a
//! thin layer over [`radae_nav::scip::Driver`].
//!
//! ```text
//! ROS_VERSION=1 hokuyo_node _ip_address:=192.168.0.10 _laser_frame_id:=laser
//! hokuyo_node --ros-version 2 --ros-args -p serial_port:=/dev/ttyACM0
//! ```
//!
//! Parameters (private `~name` on ROS 1, `-p name:=value` on ROS 2), named and defaulted as
//! urg_node's: `serial_port` (/dev/ttyACM0), `serial_baud` (115200), `ip_address` (empty:
//! serial), `ip_port` (10940), `laser_frame_id` (laser), `angle_min` (-pi, clamped to the
//! device), `angle_max` (pi), `publish_intensity` (false), `skip` (0), `cluster` (1),
//! `calibrate_time` (false), `error_limit` (4). Ours: `scan_timeout` (1.0 s without a valid
//! scan reconnects) and `diagnostics_period` (1.0 s).
//!
//! Topics: `scan` (sensor_msgs/LaserScan in `laser_frame_id`, ranges in metres, stamped with
//! the device time mapped to host wall-clock time, see [`radae_nav::scip::clock`]) and
//! `/diagnostics` (diagnostic_msgs/DiagnosticArray, one status: connection state, scan
//! rate, corrupted / dropped / error counts, device identity from VV and PP).
//!
//! Device errors never end the node: the driver reconnects with backoff and streaming
//! resumes. Only a bad parameter (exit 2) or a ROS failure at start-up (exit 1) ends it.
//! The driver runs on its own thread so diagnostics keep their period even while a
//! reconnection blocks.

use radae_nav::checked::Validate;
use radae_nav::ros::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use radae_nav::ros::msg::sensor_msgs::LaserScan;
use radae_nav::ros::{convert, run_node, Node, NodeFailure as Failure, Qos};
use radae_nav::scip::{ConnectionState, Diagnostics, Driver, DriverConfig};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Diagnostic levels (diagnostic_msgs/DiagnosticStatus constants).
const OK: u8 = 0;
const WARN: u8 = 1;
const ERROR: u8 = 2;

/// How long one driver call may wait for a scan before the loop checks for shutdown.
const PUMP: Duration = Duration::from_millis(100);

fn main() {
    run_node("hokuyo_node", run)
}

/// The driver configuration from the node's parameters (urg_node names and defaults).
fn config(node: &Node) -> Result<DriverConfig, Failure> {
    let d = DriverConfig::default();
    let small = |name: &str, v: i64| -> Result<u8, Failure> {
        u8::try_from(v).map_err(|_| Failure::Config(format!("{name}: {v} is out of range")))
    };
    let ip_port: i64 = node.param_or("ip_port", i64::from(d.ip_port))?;
    let serial_baud: i64 = node.param_or("serial_baud", i64::from(d.serial_baud))?;
    let error_limit: i64 = node.param_or("error_limit", i64::from(d.error_limit))?;
    let scan_timeout: f64 = node.param_or("scan_timeout", d.scan_timeout.as_secs_f64())?;
    if !(scan_timeout.is_finite() && scan_timeout > 0.0) {
        return Err(Failure::Config(format!(
            "scan_timeout: {scan_timeout} is not a positive time in seconds"
        )));
    }
    Ok(DriverConfig {
        serial_port: node.param_or("serial_port", d.serial_port.clone())?,
        serial_baud: u32::try_from(serial_baud)
            .map_err(|_| Failure::Config(format!("serial_baud: {serial_baud} is out of range")))?,
        ip_address: node.param_or("ip_address", d.ip_address.clone())?,
        ip_port: u16::try_from(ip_port)
            .map_err(|_| Failure::Config(format!("ip_port: {ip_port} is out of range")))?,
        laser_frame_id: node.param_or("laser_frame_id", d.laser_frame_id.clone())?,
        angle_min: node.param_or("angle_min", d.angle_min)?,
        angle_max: node.param_or("angle_max", d.angle_max)?,
        publish_intensity: node.param_or("publish_intensity", d.publish_intensity)?,
        skip: small("skip", node.param_or("skip", i64::from(d.skip))?)?,
        cluster: small("cluster", node.param_or("cluster", i64::from(d.cluster))?)?,
        calibrate_time: node.param_or("calibrate_time", d.calibrate_time)?,
        error_limit: u32::try_from(error_limit)
            .map_err(|_| Failure::Config(format!("error_limit: {error_limit} is out of range")))?,
        scan_timeout: Duration::from_secs_f64(scan_timeout),
        ..d
    })
}

fn run(node: &Node) -> Result<(), Failure> {
    let cfg = config(node)?
        .validate()
        .map_err(|e| Failure::Config(e.to_string()))?;
    let period: f64 = node.param_or("diagnostics_period", 1.0)?;
    if !(period.is_finite() && period > 0.0) {
        return Err(Failure::Config(format!(
            "diagnostics_period: {period} is not a positive time in seconds"
        )));
    }
    let period = Duration::from_secs_f64(period);
    let scans = node.publisher::<LaserScan>("scan", Qos::sensor_data())?;
    let diagnostics = node.publisher::<DiagnosticArray>("/diagnostics", Qos::default())?;
    let mut driver = Driver::new(cfg);
    let frame_id = driver.config().laser_frame_id.clone();
    node.info(format!(
        "hokuyo_node: {} -> {} (frame {frame_id})",
        driver.diagnostics().link,
        scans.topic()
    ));
    let snapshot = Arc::new(Mutex::new(driver.diagnostics().clone()));

    std::thread::scope(|s| {
        let shared = snapshot.clone();
        s.spawn(move || {
            let mut last_state = ConnectionState::Disconnected;
            let mut publish_errors = 0u64;
            while node.ok() {
                if let Some(scan) = driver.next_scan(PUMP) {
                    let msg = convert::laser_scan_to_msg(&scan.scan, &scan.frame_id);
                    if let Err(e) = scans.publish(msg) {
                        publish_errors += 1;
                        if publish_errors.is_power_of_two() {
                            node.warn(format!("{e} ({publish_errors} so far)"));
                        }
                    }
                }
                let d = driver.diagnostics();
                if d.state != last_state {
                    log_transition(node, last_state, d);
                    last_state = d.state;
                }
                *shared.lock().unwrap_or_else(|e| e.into_inner()) = d.clone();
            }
            driver.shutdown();
        });

        let mut next = Instant::now();
        while node.ok() {
            let now = Instant::now();
            if now >= next {
                let d = snapshot.lock().unwrap_or_else(|e| e.into_inner()).clone();
                let msg = DiagnosticArray {
                    header: convert::header(node.now(), ""),
                    status: vec![status(node, &d, &frame_id)],
                };
                if let Err(e) = diagnostics.publish(msg) {
                    node.warn(format!("{e}"));
                }
                next += period;
                if next < now {
                    next = now + period;
                }
            }
            std::thread::sleep(Duration::from_millis(20).min(next.saturating_duration_since(now)));
        }
    });
    node.info("hokuyo_node: stopped");
    Ok(())
}

/// Logs a change of connection state once (not once per failed attempt).
fn log_transition(node: &Node, from: ConnectionState, d: &Diagnostics) {
    let why = d.last_error.as_deref().unwrap_or("no error recorded");
    match d.state {
        ConnectionState::Streaming => {
            let who = d
                .identity
                .as_ref()
                .map(|i| format!("{} {} (serial {})", i.vendor, i.product, i.serial))
                .unwrap_or_else(|| "device".into());
            node.info(format!("streaming from {who} on {}", d.link));
        }
        ConnectionState::Disconnected if from == ConnectionState::Streaming => {
            node.warn(format!("lost {}: {why}; reconnecting", d.link));
        }
        ConnectionState::Disconnected => {
            node.debug(format!("cannot connect to {}: {why}; retrying", d.link));
        }
        ConnectionState::Connecting => node.debug(format!("connecting to {}", d.link)),
    }
}

/// The driver's state as one diagnostic status.
fn status(node: &Node, d: &Diagnostics, frame_id: &str) -> DiagnosticStatus {
    let (level, message) = match d.state {
        ConnectionState::Streaming if d.scan_rate_hz > 0.0 => {
            (OK, format!("streaming at {:.1} Hz", d.scan_rate_hz))
        }
        ConnectionState::Streaming => (WARN, "streaming, no scan in the last second".into()),
        ConnectionState::Connecting => (WARN, format!("connecting to {}", d.link)),
        ConnectionState::Disconnected => (
            ERROR,
            format!(
                "disconnected from {}: {}",
                d.link,
                d.last_error.as_deref().unwrap_or("not connected yet")
            ),
        ),
    };
    let kv = |k: &str, v: String| KeyValue {
        key: k.to_string(),
        value: v,
    };
    let mut values = vec![
        kv("connection", format!("{:?}", d.state)),
        kv("link", d.link.clone()),
        kv("frame_id", frame_id.to_string()),
        kv("scan rate (Hz)", format!("{:.2}", d.scan_rate_hz)),
        kv("scans", d.scans.to_string()),
        kv("corrupted scans", d.corrupted.to_string()),
        kv("dropped scans", d.missed.to_string()),
        kv("stale frames", d.stale_frames.to_string()),
        kv("error statuses", d.error_statuses.to_string()),
        kv("timeouts", d.timeouts.to_string()),
        kv("connections", d.connections.to_string()),
        kv("connect failures", d.connect_failures.to_string()),
        kv("clock drift (ppm)", format!("{:.1}", d.clock_drift_ppm)),
        kv("latency (s)", format!("{:.4}", d.latency_s)),
    ];
    let mut hardware_id = d.link.clone();
    if let Some(i) = &d.identity {
        values.extend([
            kv("vendor", i.vendor.clone()),
            kv("product", i.product.clone()),
            kv("firmware", i.firmware.clone()),
            kv("protocol", i.protocol.clone()),
            kv("serial", i.serial.clone()),
        ]);
        if !i.serial.is_empty() {
            hardware_id = i.serial.clone();
        }
    }
    if let Some(p) = &d.params {
        values.push(kv("model", p.model.clone()));
    }
    if d.intensity_unavailable {
        values.push(kv("intensity", "unavailable on this model".into()));
    }
    if let Some(e) = &d.last_error {
        values.push(kv("last error", e.clone()));
    }
    DiagnosticStatus {
        level,
        name: format!("{}: Hokuyo laser", node.name().trim_start_matches('/')),
        message,
        hardware_id,
        values,
    }
}
