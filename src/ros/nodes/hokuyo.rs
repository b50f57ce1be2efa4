//! hokuyo_node's task: [`crate::scip::Driver`] publishing scans. Topics and parameters are
//! listed in the binary's documentation (`src/bin/hokuyo_node.rs`). The driver runs on a
//! thread of its own so diagnostics keep their period even while a reconnection blocks.

use crate::checked::Validate;
use crate::ros::backend::Qos;
use crate::ros::convert;
use crate::ros::diagnostics::{Level, StatusBuilder};
use crate::ros::handles::Publisher;
use crate::ros::msg::diagnostic_msgs::DiagnosticStatus;
use crate::ros::msg::sensor_msgs::LaserScan;
use crate::ros::node::Node;
use crate::ros::runner::{period_param, warn_sparsely, Context, NodeFailure as Failure, NodeTask};
use crate::scip::{ConnectionState, Diagnostics, Driver, DriverConfig};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long one driver call may wait for a scan before the loop checks for shutdown.
const PUMP: Duration = Duration::from_millis(100);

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

/// The laser as a node: [`NodeTask`] for hokuyo_node.
pub struct HokuyoNode {
    diagnostics_period: Duration,
    frame_id: String,
    /// The driver and its topic until started; then they live on the driver thread.
    idle: Option<(Driver, Publisher<LaserScan>)>,
    /// The driver's diagnostics as of its last call, shared with the driver thread.
    snapshot: Arc<Mutex<Diagnostics>>,
    /// Tells the driver thread to end (also on a failure, not only at shutdown).
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl NodeTask for HokuyoNode {
    fn new(node: &Node) -> Result<Self, Failure> {
        let cfg = config(node)?
            .validate()
            .map_err(|e| Failure::Config(e.to_string()))?;
        let diagnostics_period = period_param(node, "diagnostics_period", 1.0)?;
        let scans = node.publisher::<LaserScan>("scan", Qos::sensor_stream())?;
        let driver = Driver::new(cfg);
        let frame_id = driver.config().laser_frame_id.clone();
        node.info(format!(
            "hokuyo_node: {} -> {} (frame {frame_id})",
            driver.diagnostics().link,
            scans.topic()
        ));
        Ok(HokuyoNode {
            diagnostics_period,
            frame_id,
            snapshot: Arc::new(Mutex::new(driver.diagnostics().clone())),
            idle: Some((driver, scans)),
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
        })
    }

    fn start(&mut self, cx: &mut Context) -> Result<(), Failure> {
        let Some((driver, scans)) = self.idle.take() else {
            return Ok(());
        };
        let (node, shared, stop) = (cx.node.clone(), self.snapshot.clone(), self.stop.clone());
        let thread = std::thread::Builder::new()
            .name("hokuyo-driver".into())
            .spawn(move || pump(&node, driver, &scans, &shared, &stop))
            .map_err(|e| {
                Failure::Ros(crate::ros::error::RosError::Config(format!(
                    "driver thread: {e}"
                )))
            })?;
        self.thread = Some(thread);
        Ok(())
    }

    fn tick(&mut self, _cx: &mut Context) -> Result<(), Failure> {
        std::thread::sleep(Duration::from_millis(20));
        Ok(())
    }

    fn diagnostics_period(&self) -> Duration {
        self.diagnostics_period
    }

    fn status(&self, cx: &Context) -> Option<DiagnosticStatus> {
        let d = self
            .snapshot
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        Some(status(&cx.node, &d, &self.frame_id))
    }

    fn stop(&mut self, cx: &mut Context) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        cx.node.info("hokuyo_node: stopped");
    }
}

/// The driver thread: scans to the topic, state changes to the log, diagnostics to `shared`,
/// until shutdown or `stop`.
fn pump(
    node: &Node,
    mut driver: Driver,
    scans: &Publisher<LaserScan>,
    shared: &Mutex<Diagnostics>,
    stop: &AtomicBool,
) {
    let mut last_state = ConnectionState::Disconnected;
    let mut publish_errors = 0u64;
    while node.ok() && !stop.load(Ordering::SeqCst) {
        if let Some(scan) = driver.next_scan(PUMP) {
            let msg = convert::laser_scan_to_msg(&scan.scan, &scan.frame_id);
            if let Err(e) = scans.publish(msg) {
                warn_sparsely(node, &mut publish_errors, &e);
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
            (Level::Ok, format!("streaming at {:.1} Hz", d.scan_rate_hz))
        }
        ConnectionState::Streaming => (Level::Warn, "streaming, no scan in the last second".into()),
        ConnectionState::Connecting => (Level::Warn, format!("connecting to {}", d.link)),
        ConnectionState::Disconnected => (
            Level::Error,
            format!(
                "disconnected from {}: {}",
                d.link,
                d.last_error.as_deref().unwrap_or("not connected yet")
            ),
        ),
    };
    let name = format!("{}: Hokuyo laser", node.name().trim_start_matches('/'));
    let mut b = StatusBuilder::new(name, level, message);
    b.add("connection", format!("{:?}", d.state))
        .add("link", &d.link)
        .add("frame_id", frame_id)
        .add("scan rate (Hz)", format!("{:.2}", d.scan_rate_hz))
        .add("scans", d.scans)
        .add("corrupted scans", d.corrupted)
        .add("dropped scans", d.missed)
        .add("stale frames", d.stale_frames)
        .add("error statuses", d.error_statuses)
        .add("timeouts", d.timeouts)
        .add("connections", d.connections)
        .add("connect failures", d.connect_failures)
        .add("clock drift (ppm)", format!("{:.1}", d.clock_drift_ppm))
        .add("latency (s)", format!("{:.4}", d.latency_s));
    let mut hardware_id = d.link.clone();
    if let Some(i) = &d.identity {
        b.add("vendor", &i.vendor)
            .add("product", &i.product)
            .add("firmware", &i.firmware)
            .add("protocol", &i.protocol)
            .add("serial", &i.serial);
        if !i.serial.is_empty() {
            hardware_id = i.serial.clone();
        }
    }
    if let Some(p) = &d.params {
        b.add("model", &p.model);
    }
    if d.intensity_unavailable {
        b.add("intensity", "unavailable on this model");
    }
    if let Some(e) = &d.last_error {
        b.add("last error", e);
    }
    b.hardware_id(hardware_id).build()
}
