//! The Hokuyo client driver: configuration, start-up sequence, streaming, reconnection and
//! diagnostics (SCIP 2.0 spec, "SCIP2.0", "VV", "PP", "II", "TM", "MD/MS/ME", "QT").
//!
//! The driver is a blocking state machine the caller pumps with [`Driver::next_scan`]. It never
//! gives up: a device that is unplugged, stops answering, or sends too many bad frames is
//! closed and reopened with exponential backoff, and streaming resumes, without any restart
//! of the caller. Errors are counted in [`Diagnostics`], never returned.
//!
//! Start-up on every (re)connection: drop stale input; `QT` (a device may still be streaming
//! to a host that died); `SCIP2.0`; `VV` (identity); `PP` (geometry: nothing is hard-coded);
//! `II` (state); optionally `TM0`, `TM1` x N, `TM2` (time calibration); then `MD` (or `ME` with
//! intensity) over the configured angles, cluster and skip, unlimited scans.

use super::clock::ClockMap;
use super::command::{Command, ScanRange};
use super::decoder::{Decoder, Reply, ScanFrame, Status};
use super::params::{DeviceIdentity, SensorParams};
use super::transport::{Connector, SerialConnector, TcpConnector, Transport};
use crate::checked::Validate;
use crate::sensors::LaserScan;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::ops::RangeInclusive;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The `skip` values MD/MS accept (spec, "MD/MS command").
pub const SKIP_RANGE: RangeInclusive<u8> = 0..=9;
/// The `cluster` values we accept: the spec's 0..=99 but 0, which means 1.
pub const CLUSTER_RANGE: RangeInclusive<u8> = 1..=99;
/// The shortest `scan_timeout`: below it a slow device would reconnect between scans.
pub const MIN_SCAN_TIMEOUT: Duration = Duration::from_millis(100);

/// Driver parameters, named as urg_node's where the meaning is the same. Its serde form is
/// what hokuyo_node's parameters flatten: the fields by name, missing ones at their default.
/// The times are left out of it: the node takes `scan_timeout` in seconds and checks it as it
/// checks every time parameter, and the backoffs are not parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DriverConfig {
    /// Serial device (used when `ip_address` is empty). urg_node default /dev/ttyACM0.
    pub serial_port: String,
    /// Serial bit rate (RS-232 models; ignored by USB ones). Default 115200.
    pub serial_baud: u32,
    /// Ethernet models: the sensor's address; empty means serial.
    pub ip_address: String,
    /// Ethernet port, default 10940.
    pub ip_port: u16,
    /// TF frame of the scans.
    pub laser_frame_id: String,
    /// First angle to measure, radians (clamped to the device's AMIN).
    pub angle_min: f64,
    /// Last angle, radians (clamped to AMAX).
    pub angle_max: f64,
    /// Ask for intensities (ME); falls back to MD on models without them.
    pub publish_intensity: bool,
    /// Scans the device skips between two sent ones, 0..=9.
    pub skip: u8,
    /// Adjacent steps grouped into one range, 1..=99.
    pub cluster: u8,
    /// Calibrate device time against host time with TM at each connection.
    pub calibrate_time: bool,
    /// Consecutive errors (bad frames, error statuses) tolerated before reconnecting.
    /// Unlike urg_node, reaching it reconnects; it never exits or loops restarting.
    pub error_limit: u32,
    /// No valid scan for this long: reconnect. Default 1 s; never less than three scan
    /// intervals of the device at hand.
    #[serde(skip)]
    pub scan_timeout: Duration,
    /// First reconnect delay; doubles on each failure up to `reconnect_backoff_max`.
    #[serde(skip)]
    pub reconnect_backoff_min: Duration,
    /// Longest reconnect delay (bounds how late we notice the device is back).
    #[serde(skip)]
    pub reconnect_backoff_max: Duration,
}

impl Default for DriverConfig {
    fn default() -> Self {
        DriverConfig {
            serial_port: "/dev/ttyACM0".into(),
            serial_baud: 115_200,
            ip_address: String::new(),
            ip_port: 10940,
            laser_frame_id: "laser".into(),
            angle_min: -std::f64::consts::PI,
            angle_max: std::f64::consts::PI,
            publish_intensity: false,
            skip: 0,
            cluster: 1,
            calibrate_time: false,
            error_limit: 4,
            scan_timeout: Duration::from_secs(1),
            reconnect_backoff_min: Duration::from_millis(50),
            reconnect_backoff_max: Duration::from_millis(800),
        }
    }
}

/// A configuration error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DriverConfigError {
    /// Out-of-range or inconsistent value.
    #[error("parameter {0}: {1}")]
    Invalid(&'static str, String),
}

/// A [`DriverConfig`] that passed [`Validate::validate`].
#[derive(Debug, Clone, PartialEq)]
pub struct ValidDriverConfig(DriverConfig);

impl std::ops::Deref for ValidDriverConfig {
    type Target = DriverConfig;
    fn deref(&self) -> &DriverConfig {
        &self.0
    }
}

impl Validate for DriverConfig {
    type Valid = ValidDriverConfig;
    type Error = DriverConfigError;

    /// Check every parameter (spec, "MD/MS command": skip 0..=9, cluster 0..=99).
    fn validate(self) -> Result<ValidDriverConfig, DriverConfigError> {
        let bad = |k, m: &str| Err(DriverConfigError::Invalid(k, m.to_string()));
        if self.ip_address.is_empty() && self.serial_port.is_empty() {
            return bad("serial_port", "empty, and no ip_address");
        }
        if self.ip_address.is_empty() && self.serial_baud == 0 {
            return bad("serial_baud", "must be > 0");
        }
        if !self.ip_address.is_empty() && self.ip_port == 0 {
            return bad("ip_port", "must be > 0");
        }
        if !(self.angle_min.is_finite() && self.angle_max.is_finite()) {
            return bad("angle_min", "angles must be finite");
        }
        if self.angle_min > self.angle_max {
            return bad("angle_min", "must be <= angle_max");
        }
        if !SKIP_RANGE.contains(&self.skip) {
            return bad("skip", "must be 0..=9");
        }
        if !CLUSTER_RANGE.contains(&self.cluster) {
            return bad("cluster", "must be 1..=99");
        }
        if self.error_limit == 0 {
            return bad("error_limit", "must be >= 1");
        }
        if self.scan_timeout < MIN_SCAN_TIMEOUT {
            return bad("scan_timeout", "must be >= 100 ms");
        }
        if self.reconnect_backoff_min.is_zero()
            || self.reconnect_backoff_min > self.reconnect_backoff_max
        {
            return bad(
                "reconnect_backoff_min",
                "must be > 0 and <= reconnect_backoff_max",
            );
        }
        Ok(ValidDriverConfig(self))
    }
}

impl ValidDriverConfig {
    /// The connector the configuration names: TCP when `ip_address` is set, else serial.
    pub fn connector(&self) -> Box<dyn Connector> {
        if self.ip_address.is_empty() {
            Box::new(SerialConnector {
                path: self.serial_port.clone(),
                baud: self.serial_baud,
                read_timeout: READ_TIMEOUT,
            })
        } else {
            Box::new(TcpConnector {
                address: self.ip_address.clone(),
                port: self.ip_port,
                connect_timeout: Duration::from_millis(500),
                read_timeout: READ_TIMEOUT,
            })
        }
    }
}

/// One read call's wait: short, so deadlines are kept.
const READ_TIMEOUT: Duration = Duration::from_millis(20);
/// Per-command wait during start-up.
const REPLY_TIMEOUT: Duration = Duration::from_millis(1000);
/// TM1 round trips for calibration.
const TM_SAMPLES: usize = 10;

/// Connection state, for diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConnectionState {
    /// Not connected, next attempt after the backoff.
    Disconnected,
    /// Running the start-up sequence.
    Connecting,
    /// Receiving scans.
    Streaming,
}

/// Counters and state, to publish on /diagnostics.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    /// Where we are.
    pub state: ConnectionState,
    /// The link ("serial /dev/ttyACM0").
    pub link: String,
    /// VV of the device last connected.
    pub identity: Option<DeviceIdentity>,
    /// PP of the device last connected.
    pub params: Option<SensorParams>,
    /// II fields at the last connection.
    pub device_state: Vec<(String, String)>,
    /// Scans returned.
    pub scans: u64,
    /// Scan frames rejected (bad checksum, short, wrong length, bad timestamp).
    pub corrupted: u64,
    /// Scans the device sent that we never saw, from gaps in device timestamps (corrupted
    /// ones included) within a connection.
    pub missed: u64,
    /// Frames from a previous session or command, dropped at start-up.
    pub stale_frames: u64,
    /// Error statuses received while streaming.
    pub error_statuses: u64,
    /// Scan timeouts (no valid scan within `scan_timeout`).
    pub timeouts: u64,
    /// Connections established (the first included).
    pub connections: u64,
    /// Connection attempts that failed.
    pub connect_failures: u64,
    /// Streaming falls back to MD because the model has no ME.
    pub intensity_unavailable: bool,
    /// Scans per second over the last second.
    pub scan_rate_hz: f64,
    /// Device clock drift estimate, ppm.
    pub clock_drift_ppm: f64,
    /// Latency subtracted from stamps, seconds.
    pub latency_s: f64,
    /// The last error, for humans.
    pub last_error: Option<String>,
}

/// A scan as returned by the driver.
#[derive(Debug, Clone, PartialEq)]
pub struct Scan {
    /// sensor_msgs/LaserScan contents, stamped in host time.
    pub scan: LaserScan,
    /// The frame id from the configuration.
    pub frame_id: String,
    /// The device's 24-bit timestamp, ms.
    pub device_timestamp: u32,
    /// Host time the frame was read, seconds since the UNIX epoch (`scan.stamp` is the
    /// mapped device time; the difference is the latency).
    pub received: f64,
    /// The raw frame (distances in mm or error codes, intensities).
    pub frame: ScanFrame,
}

/// Why a connection ended.
#[derive(Debug)]
enum Lost {
    Io(std::io::Error),
    Timeout(&'static str),
    Protocol(String),
}

impl std::fmt::Display for Lost {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Lost::Io(e) => write!(f, "I/O: {e}"),
            Lost::Timeout(w) => write!(f, "timeout: {w}"),
            Lost::Protocol(m) => write!(f, "protocol: {m}"),
        }
    }
}

struct Connection {
    transport: Box<dyn Transport>,
    decoder: Decoder,
    params: SensorParams,
    stream: Command,
    last_scan: Instant,
    consecutive_errors: u32,
    last_dev_ms: Option<u64>,
    unwrapper: super::codec::TimestampUnwrapper,
}

/// The driver (see the module documentation).
pub struct Driver {
    cfg: ValidDriverConfig,
    connector: Box<dyn Connector>,
    conn: Option<Connection>,
    diag: Diagnostics,
    backoff: Duration,
    next_attempt: Instant,
    clock: ClockMap,
    rate_window: VecDeque<Instant>,
    buf: Vec<u8>,
}

fn host_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

impl Driver {
    /// A driver on the link its configuration names. Nothing is opened until
    /// [`Driver::next_scan`].
    pub fn new(cfg: ValidDriverConfig) -> Self {
        let c = cfg.connector();
        Self::with_connector(cfg, c)
    }

    /// A driver over any [`Connector`] (tests, other links).
    pub fn with_connector(cfg: ValidDriverConfig, connector: Box<dyn Connector>) -> Self {
        let diag = Diagnostics {
            state: ConnectionState::Disconnected,
            link: connector.describe(),
            identity: None,
            params: None,
            device_state: Vec::new(),
            scans: 0,
            corrupted: 0,
            missed: 0,
            stale_frames: 0,
            error_statuses: 0,
            timeouts: 0,
            connections: 0,
            connect_failures: 0,
            intensity_unavailable: false,
            scan_rate_hz: 0.0,
            clock_drift_ppm: 0.0,
            latency_s: 0.0,
            last_error: None,
        };
        Driver {
            backoff: cfg.reconnect_backoff_min,
            cfg,
            connector,
            conn: None,
            diag,
            next_attempt: Instant::now(),
            clock: ClockMap::new(2000, 0.025),
            rate_window: VecDeque::new(),
            buf: vec![0u8; 8192],
        }
    }

    /// Counters and state.
    pub fn diagnostics(&self) -> &Diagnostics {
        &self.diag
    }

    /// The configuration.
    pub fn config(&self) -> &DriverConfig {
        &self.cfg
    }

    /// Pump the driver for up to `max_wait`: connect, reconnect, read. Returns the next valid
    /// scan, or `None` if none came in time (the driver keeps trying on the next call).
    /// A (re)connection in progress finishes first, so a call can overrun `max_wait` by one
    /// start-up sequence (a few round trips; at most ~6 s against a mute device).
    pub fn next_scan(&mut self, max_wait: Duration) -> Option<Scan> {
        let deadline = Instant::now() + max_wait;
        loop {
            let now = Instant::now();
            if now >= deadline {
                return None;
            }
            if self.conn.is_none() {
                if now < self.next_attempt {
                    std::thread::sleep((self.next_attempt.min(deadline)) - now);
                    continue;
                }
                self.connect();
                continue;
            }
            match self.pump() {
                Ok(Some(scan)) => return Some(scan),
                Ok(None) => {}
                Err(why) => self.disconnect(why),
            }
        }
    }

    /// Stop streaming (QT) and close. The next [`Driver::next_scan`] connects again.
    pub fn shutdown(&mut self) {
        if let Some(mut c) = self.conn.take() {
            let _ = c.transport.write_all(&Command::Quit.to_bytes());
        }
        self.diag.state = ConnectionState::Disconnected;
    }

    fn disconnect(&mut self, why: Lost) {
        if let Lost::Timeout(_) = why {
            self.diag.timeouts += 1;
        }
        self.diag.last_error = Some(why.to_string());
        if let Some(mut c) = self.conn.take() {
            // Best effort: a device still there stops streaming into a closed port.
            let _ = c.transport.write_all(&Command::Quit.to_bytes());
        }
        self.diag.state = ConnectionState::Disconnected;
        // Retry soon: a timeout or a burst of bad frames usually clears on reopening.
        self.backoff = self.cfg.reconnect_backoff_min;
        self.next_attempt = Instant::now() + self.backoff;
    }

    fn connect(&mut self) {
        self.diag.state = ConnectionState::Connecting;
        let result = self
            .connector
            .connect()
            .map_err(Lost::Io)
            .and_then(|t| self.start(t));
        match result {
            Ok(conn) => {
                self.conn = Some(conn);
                self.diag.connections += 1;
                self.diag.state = ConnectionState::Streaming;
                self.backoff = self.cfg.reconnect_backoff_min;
            }
            Err(why) => {
                self.diag.connect_failures += 1;
                self.diag.last_error = Some(why.to_string());
                self.diag.state = ConnectionState::Disconnected;
                self.next_attempt = Instant::now() + self.backoff;
                self.backoff = (self.backoff * 2).min(self.cfg.reconnect_backoff_max);
            }
        }
    }

    /// Send `cmd` and wait for its reply, dropping anything else (stale frames).
    fn request(
        &mut self,
        t: &mut dyn Transport,
        dec: &mut Decoder,
        cmd: &Command,
        timeout: Duration,
    ) -> Result<Reply, Lost> {
        t.write_all(&cmd.to_bytes()).map_err(Lost::Io)?;
        dec.expect(cmd);
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(r) = dec.next_frame() {
                match r {
                    Ok(reply) => {
                        let ours = match &reply {
                            Reply::Status { command, .. } | Reply::Info { command, .. } => {
                                command == cmd
                            }
                            Reply::Time { .. } => matches!(cmd, Command::Time(1)),
                            Reply::Scan(f) => f.command == *cmd,
                        };
                        if ours {
                            return Ok(reply);
                        }
                        self.diag.stale_frames += 1;
                    }
                    Err(_) => self.diag.stale_frames += 1,
                }
            }
            if Instant::now() >= deadline {
                return Err(Lost::Timeout("no reply at start-up"));
            }
            let n = t.read(&mut self.buf).map_err(Lost::Io)?;
            dec.feed(&self.buf[..n]);
        }
    }

    fn info(
        &mut self,
        t: &mut dyn Transport,
        dec: &mut Decoder,
        cmd: Command,
    ) -> Result<Vec<(String, String)>, Lost> {
        match self.request(t, dec, &cmd, REPLY_TIMEOUT)? {
            Reply::Info { fields, .. } => Ok(fields),
            Reply::Status { status, .. } => Err(Lost::Protocol(format!(
                "{cmd} answered {}",
                status.as_str()
            ))),
            other => Err(Lost::Protocol(format!("{cmd} answered {other:?}"))),
        }
    }

    fn start(&mut self, mut t: Box<dyn Transport>) -> Result<Connection, Lost> {
        let mut dec = Decoder::new();
        let t_ref: &mut dyn Transport = t.as_mut();
        t_ref.discard_input().map_err(Lost::Io)?;
        // QT first: a device may still stream to a host that died; its frames are stale.
        // No answer is fine (an SCIP 1.1 device does not know QT).
        let _ = self.request(t_ref, &mut dec, &Command::Quit, Duration::from_millis(300));
        // Any answer means the device now speaks SCIP 2.0: "0" from SCIP 1.1, an error
        // status from a device already in 2.0.
        self.request(t_ref, &mut dec, &Command::Scip20, REPLY_TIMEOUT)?;
        let vv = self.info(t_ref, &mut dec, Command::Version)?;
        let pp = self.info(t_ref, &mut dec, Command::Parameters)?;
        let ii = self.info(t_ref, &mut dec, Command::State)?;
        let params = SensorParams::from_fields(&pp).map_err(|e| Lost::Protocol(e.to_string()))?;
        self.diag.identity = Some(DeviceIdentity::from_fields(&vv));
        self.diag.params = Some(params.clone());
        self.diag.device_state = ii;

        // A new connection may be another device or a reset counter: new clock map.
        self.clock.reset();
        if self.cfg.calibrate_time {
            self.calibrate(t_ref, &mut dec)?;
        }

        let range: ScanRange =
            params.scan_range(self.cfg.angle_min, self.cfg.angle_max, self.cfg.cluster);
        let skip = self.cfg.skip;
        let stream = |with_intensity| Command::Stream {
            encoding: params.encoding(with_intensity),
            range,
            skip,
            count: 0,
        };
        let mut cmd = stream(self.cfg.publish_intensity);
        let mut status = self.stream_ack(t_ref, &mut dec, &cmd)?;
        if self.cfg.publish_intensity && status == Status::UNDEFINED {
            // No ME on this model (URG-04LX): distances only, flagged in diagnostics.
            self.diag.intensity_unavailable = true;
            cmd = stream(false);
            status = self.stream_ack(t_ref, &mut dec, &cmd)?;
        }
        if !status.is_ok() {
            return Err(Lost::Protocol(format!(
                "{cmd} answered {}",
                status.as_str()
            )));
        }
        Ok(Connection {
            transport: t,
            decoder: dec,
            params,
            stream: cmd,
            last_scan: Instant::now(),
            consecutive_errors: 0,
            last_dev_ms: None,
            unwrapper: Default::default(),
        })
    }

    fn stream_ack(
        &mut self,
        t: &mut dyn Transport,
        dec: &mut Decoder,
        cmd: &Command,
    ) -> Result<Status, Lost> {
        match self.request(t, dec, cmd, REPLY_TIMEOUT)? {
            Reply::Status { status, .. } => Ok(status),
            other => Err(Lost::Protocol(format!("{cmd} answered {other:?}"))),
        }
    }

    /// TM0, TM1 x N, TM2 (spec, "TM command"): keep the shortest round trip, take its midpoint
    /// as the host time of the device reading.
    fn calibrate(&mut self, t: &mut dyn Transport, dec: &mut Decoder) -> Result<(), Lost> {
        self.request(t, dec, &Command::Time(0), REPLY_TIMEOUT)?;
        let mut best: Option<(f64, u32, f64)> = None;
        for _ in 0..TM_SAMPLES {
            let sent = host_now();
            if let Reply::Time { timestamp } =
                self.request(t, dec, &Command::Time(1), REPLY_TIMEOUT)?
            {
                let rtt = host_now() - sent;
                if best.is_none_or(|b| rtt < b.0) {
                    best = Some((rtt, timestamp, sent + rtt / 2.0));
                }
            }
        }
        self.request(t, dec, &Command::Time(2), REPLY_TIMEOUT)?;
        if let Some((_, dev, host)) = best {
            self.clock.calibrate(dev, host);
        }
        Ok(())
    }

    /// One read and whatever frames it completes.
    fn pump(&mut self) -> Result<Option<Scan>, Lost> {
        let conn = self.conn.as_mut().expect("connected");
        while let Some(r) = conn.decoder.next_frame() {
            match r {
                Ok(Reply::Scan(frame)) if frame.command == conn.stream => {
                    let recv = host_now();
                    conn.last_scan = Instant::now();
                    conn.consecutive_errors = 0;
                    let dev = conn.unwrapper.unwrap(frame.timestamp);
                    let period_ms =
                        conn.params.scan_period() * 1000.0 * (self.cfg.skip as f64 + 1.0);
                    if let Some(last) = conn.last_dev_ms {
                        if dev > last {
                            let gap = ((dev - last) as f64 / period_ms).round() as u64;
                            self.diag.missed += gap.saturating_sub(1);
                        }
                    }
                    conn.last_dev_ms = Some(dev);
                    let mut scan = conn.params.to_laser_scan(
                        &frame,
                        self.cfg.skip,
                        self.cfg.publish_intensity,
                    );
                    scan.stamp = self.clock.observe(frame.timestamp, recv);
                    self.diag.scans += 1;
                    self.diag.clock_drift_ppm = self.clock.drift_ppm();
                    self.diag.latency_s = self.clock.latency();
                    let now = Instant::now();
                    self.rate_window.push_back(now);
                    while self
                        .rate_window
                        .front()
                        .is_some_and(|&t| now - t > Duration::from_secs(1))
                    {
                        self.rate_window.pop_front();
                    }
                    if self.rate_window.len() >= 2 {
                        let span = (now - self.rate_window[0]).as_secs_f64();
                        self.diag.scan_rate_hz = (self.rate_window.len() - 1) as f64 / span;
                    }
                    return Ok(Some(Scan {
                        scan,
                        frame_id: self.cfg.laser_frame_id.clone(),
                        device_timestamp: frame.timestamp,
                        received: recv,
                        frame,
                    }));
                }
                Ok(Reply::Status { command, status }) if command == conn.stream => {
                    if status.is_ok() {
                        continue; // a repeated acknowledgement
                    }
                    self.diag.error_statuses += 1;
                    conn.consecutive_errors += 1;
                }
                Ok(_) => self.diag.stale_frames += 1,
                Err(rej) => {
                    if rej.was_scan {
                        self.diag.corrupted += 1;
                        conn.consecutive_errors += 1;
                    } else {
                        self.diag.stale_frames += 1;
                    }
                }
            }
            if conn.consecutive_errors >= self.cfg.error_limit {
                return Err(Lost::Protocol(format!(
                    "{} consecutive errors (error_limit)",
                    conn.consecutive_errors
                )));
            }
        }
        // Never shorter than three scan intervals: a URG-04LX with skip 9 sends one per second.
        let interval = conn.params.scan_period() * (self.cfg.skip as f64 + 1.0);
        let timeout = self
            .cfg
            .scan_timeout
            .max(Duration::from_secs_f64(3.0 * interval));
        if conn.last_scan.elapsed() > timeout {
            return Err(Lost::Timeout("no scan within scan_timeout"));
        }
        let n = conn.transport.read(&mut self.buf).map_err(Lost::Io)?;
        conn.decoder.feed(&self.buf[..n]);
        Ok(None)
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        // Leave the device idle, not streaming into a port nobody reads.
        self.shutdown();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device that is never there.
    struct Absent(std::sync::Arc<std::sync::Mutex<Vec<Instant>>>);
    impl Connector for Absent {
        fn connect(&mut self) -> std::io::Result<Box<dyn Transport>> {
            self.0.lock().unwrap().push(Instant::now());
            Err(std::io::Error::from(std::io::ErrorKind::NotFound))
        }
        fn describe(&self) -> String {
            "absent".into()
        }
    }

    #[test]
    fn absent_device_backs_off_exponentially_and_never_panics() {
        let attempts = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let cfg = DriverConfig::default().validate().unwrap();
        let mut d = Driver::with_connector(cfg, Box::new(Absent(attempts.clone())));
        let t0 = Instant::now();
        assert!(d.next_scan(Duration::from_millis(2500)).is_none());
        // next_scan keeps its deadline (plus scheduling slack on a shared machine).
        assert!(t0.elapsed() < Duration::from_millis(2700));
        let a = attempts.lock().unwrap();
        // Attempts at 0, 50, 150, 350, 750, 1550, 2350 ms: the gap doubles from 50 ms to the
        // 800 ms cap (each gap at least that, late only by scheduling).
        let gaps: Vec<u128> = a.windows(2).map(|w| (w[1] - w[0]).as_millis()).collect();
        assert!(gaps.len() >= 5, "{gaps:?}");
        for (g, want) in gaps.iter().zip([50u128, 100, 200, 400, 800, 800]) {
            assert!(*g >= want && *g < want + 200, "{gaps:?}");
        }
        let diag = d.diagnostics();
        assert_eq!(diag.state, ConnectionState::Disconnected);
        assert_eq!(diag.connect_failures, a.len() as u64);
        assert!(diag.last_error.as_ref().unwrap().contains("I/O"));
    }

    #[test]
    fn config_validation() {
        assert!(DriverConfig::default().validate().is_ok());
        let bad = |f: fn(&mut DriverConfig)| {
            let mut c = DriverConfig::default();
            f(&mut c);
            c.validate().is_err()
        };
        assert!(bad(|c| c.cluster = 0));
        assert!(bad(|c| c.cluster = 100));
        assert!(bad(|c| c.skip = 10));
        assert!(bad(|c| c.error_limit = 0));
        assert!(bad(|c| c.angle_min = 4.0)); // > angle_max = pi
        assert!(bad(|c| c.angle_max = f64::NAN));
        assert!(bad(|c| c.serial_port.clear()));
        assert!(!bad(|c| {
            c.serial_port.clear();
            c.ip_address = "127.0.0.1".into()
        }));
        let tcp = DriverConfig {
            ip_address: "192.168.0.10".into(),
            ..DriverConfig::default()
        }
        .validate()
        .unwrap();
        assert_eq!(tcp.connector().describe(), "tcp 192.168.0.10:10940");
        let serial = DriverConfig::default().validate().unwrap();
        assert_eq!(serial.connector().describe(), "serial /dev/ttyACM0");
    }
}
