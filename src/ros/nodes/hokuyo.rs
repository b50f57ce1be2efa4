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
use crate::ros::params::{period, spec, ParamSpec, Range, SettingsError, NON_NEGATIVE};
use crate::ros::runner::{warn_sparsely, Context, NodeFailure as Failure, NodeTask};
use crate::scip::driver::{ValidDriverConfig, CLUSTER_RANGE, MIN_SCAN_TIMEOUT, SKIP_RANGE};
use crate::scip::{ConnectionState, Diagnostics, Driver, DriverConfig};
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// How long one driver call may wait for a scan before the loop checks for shutdown.
const PUMP: Duration = Duration::from_millis(100);

/// hokuyo_node's parameters: the driver's configuration (urg_node's names and defaults, its
/// fields at the top level as `-p cluster:=2` names them), its scan timeout in seconds, and
/// the diagnostics period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HokuyoParams {
    /// The driver ([`DriverConfig`]), but for its times.
    #[serde(flatten)]
    pub driver: DriverConfig,
    /// No valid scan for this long: reconnect, s ([`DriverConfig::scan_timeout`]).
    pub scan_timeout: f64,
    /// Period of the /diagnostics status, s.
    pub diagnostics_period: f64,
}

impl Default for HokuyoParams {
    fn default() -> Self {
        let driver = DriverConfig::default();
        HokuyoParams {
            scan_timeout: driver.scan_timeout.as_secs_f64(),
            driver,
            diagnostics_period: 1.0,
        }
    }
}

impl Validate for HokuyoParams {
    type Valid = (ValidDriverConfig, Duration);
    type Error = SettingsError;

    /// The driver's checked configuration and the diagnostics period.
    fn validate(self) -> Result<(ValidDriverConfig, Duration), SettingsError> {
        let scan_timeout = period("scan_timeout", self.scan_timeout)?;
        let diagnostics_period = period("diagnostics_period", self.diagnostics_period)?;
        let cfg = DriverConfig {
            scan_timeout,
            ..self.driver
        }
        .validate()
        .map_err(|e| SettingsError::new(e.to_string()))?;
        Ok((cfg, diagnostics_period))
    }
}

/// What `ros2 param describe /hokuyo_node NAME` says.
pub const HOKUYO_PARAMS: &[ParamSpec] = &[
    spec(
        "serial_port",
        "Serial device, used when ip_address is empty",
        Range::Any,
    ),
    spec(
        "serial_baud",
        "Serial bit rate (RS-232 models); > 0",
        Range::Int(0, u32::MAX as i64),
    ),
    spec(
        "ip_address",
        "Ethernet models: the sensor's address; empty for serial",
        Range::Any,
    ),
    spec(
        "ip_port",
        "Ethernet port; > 0 with ip_address",
        Range::Int(0, u16::MAX as i64),
    ),
    spec("laser_frame_id", "TF frame of the scans", Range::Any),
    spec(
        "angle_min",
        "First angle to measure, rad; <= angle_max (clamped to the device's)",
        Range::Any,
    ),
    spec(
        "angle_max",
        "Last angle to measure, rad (clamped to the device's)",
        Range::Any,
    ),
    spec(
        "publish_intensity",
        "Ask for intensities (ME), MD on models without",
        Range::Any,
    ),
    spec(
        "skip",
        "Scans the device skips between two sent ones; 0 to 9",
        Range::Int(*SKIP_RANGE.start() as i64, *SKIP_RANGE.end() as i64),
    ),
    spec(
        "cluster",
        "Adjacent steps grouped into one range; 1 to 99",
        Range::Int(*CLUSTER_RANGE.start() as i64, *CLUSTER_RANGE.end() as i64),
    ),
    spec(
        "calibrate_time",
        "Calibrate device time against host time (TM) at each connection",
        Range::Any,
    ),
    spec(
        "error_limit",
        "Consecutive errors tolerated before reconnecting; >= 1",
        Range::Int(1, u32::MAX as i64),
    ),
    spec(
        "scan_timeout",
        "No valid scan for this long: reconnect, s; >= 0.1",
        Range::Float(MIN_SCAN_TIMEOUT.as_secs_f64(), f64::MAX),
    ),
    spec(
        "diagnostics_period",
        "Period of the /diagnostics status, s; > 0",
        NON_NEGATIVE,
    ),
];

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
        let (_, (cfg, diagnostics_period)) =
            node.settings(HokuyoParams::default(), HOKUYO_PARAMS)?;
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
    let mut b = StatusBuilder::new(name, level, message)
        .with("connection", format!("{:?}", d.state))
        .with("link", &d.link)
        .with("frame_id", frame_id)
        .with("scan_rate_hz", format!("{:.2}", d.scan_rate_hz))
        .with("scans", d.scans)
        .with("scans_corrupted", d.corrupted)
        .with("scans_dropped", d.missed)
        .with("frames_stale", d.stale_frames)
        .with("error_statuses", d.error_statuses)
        .with("timeouts", d.timeouts)
        .with("connections", d.connections)
        .with("connect_failures", d.connect_failures)
        .with("clock_drift_ppm", format!("{:.1}", d.clock_drift_ppm))
        .with("latency_s", format!("{:.4}", d.latency_s));
    let mut hardware_id = d.link.clone();
    if let Some(i) = &d.identity {
        b = b
            .with("vendor", &i.vendor)
            .with("product", &i.product)
            .with("firmware", &i.firmware)
            .with("protocol", &i.protocol)
            .with("serial", &i.serial);
        if !i.serial.is_empty() {
            hardware_id = i.serial.clone();
        }
    }
    if let Some(p) = &d.params {
        b = b.with("model", &p.model);
    }
    if d.intensity_unavailable {
        b = b.with("intensity", "unavailable on this model");
    }
    if let Some(e) = &d.last_error {
        b = b.with("last_error", e);
    }
    b.hardware_id(hardware_id).build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_described_and_defaults_pass() {
        let p = HokuyoParams::default();
        assert_eq!(
            crate::ros::params::undescribed(&p, HOKUYO_PARAMS),
            Vec::<String>::new()
        );
        assert!(p.validate().is_ok());
        let mut bad = HokuyoParams::default();
        bad.driver.cluster = 0;
        assert!(bad.validate().unwrap_err().to_string().contains("cluster"));
    }

    #[test]
    fn the_driver_fields_are_parameters_at_the_top_level() {
        let p = HokuyoParams::default();
        let v = crate::ros::params::exact_value(&p).unwrap();
        let mut names: Vec<String> = crate::ros::params::leaf_params(&v)
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        let mut specs: Vec<String> = HOKUYO_PARAMS.iter().map(|s| s.name.into()).collect();
        names.sort();
        specs.sort();
        assert_eq!(names, specs);
        assert_eq!(v["scan_timeout"], serde_json::json!(1.0));
        // An override reaches the driver; the rest keep the driver's defaults.
        let mut v = v;
        v["cluster"] = serde_json::json!(3);
        v["scan_timeout"] = serde_json::json!(0.5);
        let q: HokuyoParams = serde_json::from_value(v).unwrap();
        assert_eq!(q.driver.cluster, 3);
        let (cfg, _) = q.validate().unwrap();
        assert_eq!(cfg.scan_timeout, Duration::from_millis(500));
        assert_eq!(
            cfg.reconnect_backoff_max,
            DriverConfig::default().reconnect_backoff_max
        );
    }

    #[test]
    fn an_unbounded_scan_timeout_is_refused() {
        for t in [1e20, f64::INFINITY, 0.0] {
            let p = HokuyoParams {
                scan_timeout: t,
                ..HokuyoParams::default()
            };
            let Err(e) = p.validate() else {
                panic!("accepted")
            };
            assert!(e.0.starts_with("scan_timeout: "), "{t}: {e}");
        }
    }
}
