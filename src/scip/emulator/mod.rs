//! A Hokuyo device emulator speaking SCIP 2.0 as a UTM-30LX or a URG-04LX (SCIP 2.0 spec,
//! all command sections), serving ranges from a [`RangeSource`], with seeded fault injection.
//!
//! [`Emulator`] is pure: command bytes and the device clock in, response bytes and link
//! actions ([`Output`]) out. [`link`] runs it over a pty or TCP, and the `hokuyo_emulator`
//! binary wraps that.
//!
//! Timing model: the motor turns at SCAN rpm from boot; scan `n` covers device time
//! `[n T, (n + 1) T)` (T = 60 / SCAN), is stamped `n T` in ms (mod 2^24, spec "Time stamp"),
//! and is sent at `(n + 1) T`, when the revolution is complete.

pub mod link;
pub mod scene;

pub use scene::{Echo, RangeSource, RoomScene};

use super::codec::{self, LF};
use super::command::{Command, ScanEncoding, ScanRange};
use super::params::{DeviceIdentity, SensorParams};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A device model: its PP parameters, VV identity and what it supports.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceModel {
    /// PP answer.
    pub params: SensorParams,
    /// VV answer.
    pub identity: DeviceIdentity,
    /// Whether GE / ME exist (the URG-04LX has no intensity: they answer 0E).
    pub intensity: bool,
    /// The error code sent for a beam with no return (any value below DMIN is an error code).
    pub no_echo_code: u32,
}

impl DeviceModel {
    /// UTM-30LX: 1081 steps (AMIN 0 .. AMAX 1080), front 540, ARES 1440 (0.25 deg), 2400 rpm
    /// (40 Hz), 23 mm .. 60 m.
    pub fn utm_30lx() -> DeviceModel {
        DeviceModel {
            params: SensorParams {
                model: "UTM-30LX".into(),
                dmin: 23,
                dmax: 60000,
                ares: 1440,
                amin: 0,
                amax: 1080,
                afrt: 540,
                scan_rpm: 2400,
            },
            identity: DeviceIdentity {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: "SOKUIKI Sensor TOP-URG UTM-30LX".into(),
                firmware: "1.19.00(radae_nav emulator)".into(),
                protocol: "SCIP 2.0".into(),
                serial: "EMU30LX0001".into(),
            },
            intensity: true,
            no_echo_code: 1,
        }
    }

    /// URG-04LX: AMIN 44 .. AMAX 725, front 384, ARES 1024, 600 rpm (10 Hz), 20 mm .. 5.6 m.
    pub fn urg_04lx() -> DeviceModel {
        DeviceModel {
            params: SensorParams {
                model: "URG-04LX".into(),
                dmin: 20,
                dmax: 5600,
                ares: 1024,
                amin: 44,
                amax: 725,
                afrt: 384,
                scan_rpm: 600,
            },
            identity: DeviceIdentity {
                vendor: "Hokuyo Automatic Co.,Ltd.".into(),
                product: "SOKUIKI Sensor URG-04LX".into(),
                firmware: "3.3.00(radae_nav emulator)".into(),
                protocol: "SCIP 2.0".into(),
                serial: "EMU04LX0001".into(),
            },
            intensity: false,
            no_echo_code: 0,
        }
    }

    /// Scan period in microseconds: 60 s / SCAN.
    pub fn period_us(&self) -> u64 {
        60_000_000 / self.params.scan_rpm as u64
    }

    /// Bearings of every step AMIN..=AMAX.
    pub fn bearings(&self) -> Vec<f64> {
        (self.params.amin..=self.params.amax)
            .map(|s| self.params.step_to_angle(s))
            .collect()
    }
}

/// A fault the emulator can inject into a streamed frame or the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fault {
    /// One data line's checksum character changed.
    BadChecksum,
    /// One byte of the frame (anywhere, terminator included) left out.
    DropByte,
    /// The link goes silent for this long; scans of that time are never sent.
    Stall(Duration),
    /// The device goes away (link closed) for this long, then comes back in standby.
    Disconnect(Duration),
}

/// Fault injection: per-frame probabilities plus a schedule by scan index, all from one seed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaultConfig {
    /// RNG seed: the same seed gives the same faults on the same scans.
    pub seed: u64,
    /// Probability that a streamed frame gets a bad checksum.
    pub bad_checksum_rate: f64,
    /// Probability that a streamed frame loses a byte.
    pub drop_byte_rate: f64,
    /// Probability of a stall after a streamed frame, and its length.
    pub stall_rate: f64,
    /// Stall length for `stall_rate`.
    pub stall_for: Duration,
    /// Probability of a disconnect after a streamed frame, and the time away.
    pub disconnect_rate: f64,
    /// Time away for `disconnect_rate`.
    pub disconnect_for: Duration,
    /// Faults at given scan indices (applied to the frame of that scan, or after it).
    pub schedule: Vec<(u64, Fault)>,
}

/// What the emulator wants done on the link.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// Send these bytes.
    Bytes(Vec<u8>),
    /// Send nothing for this long.
    Stall(Duration),
    /// Close the link, come back after this long.
    Disconnect(Duration),
}

/// What the emulator sent for one scan: the truth a test compares the driver against.
#[derive(Debug, Clone, PartialEq)]
pub struct SentScan {
    /// Revolution index since boot.
    pub index: u64,
    /// The 24-bit timestamp in the frame.
    pub timestamp: u32,
    /// Distances (mm or error codes) per cluster, as encoded.
    pub distances: Vec<u32>,
    /// Intensities per cluster (empty without intensity).
    pub intensities: Vec<u32>,
    /// The fault injected into this frame's bytes, if any (BadChecksum or DropByte).
    pub fault: Option<Fault>,
}

/// Everything the emulator did, shared with tests.
#[derive(Debug, Clone, Default)]
pub struct EmulatorLog {
    /// Streamed frames in order.
    pub sent: Vec<SentScan>,
    /// Scans that fell into a stall or a disconnect and were never sent.
    pub skipped: u64,
    /// Link faults (stall, disconnect) with the scan index after which they happened.
    pub link_faults: Vec<(u64, Fault)>,
    /// Commands received, in order (lines without LF).
    pub commands: Vec<String>,
    /// Host times at which the link came back up after a disconnect fault (set by the
    /// link runner, the only part of the emulator that sees host time).
    pub link_up_at: Vec<std::time::Instant>,
}

#[derive(Debug, Clone)]
struct Stream {
    command: Command,
    encoding: ScanEncoding,
    range: ScanRange,
    skip: u8,
    /// Scans still to send; None = unlimited.
    remaining: Option<u8>,
    /// The next revolution to send.
    next_index: u64,
}

/// The emulated device (see the module documentation).
pub struct Emulator {
    model: DeviceModel,
    source: Box<dyn RangeSource>,
    faults: FaultConfig,
    rng: ChaCha8Rng,
    bearings: Vec<f64>,
    line: Vec<u8>,
    laser_on: bool,
    time_adjust: bool,
    /// Device time of the last RS (the timer restarts from 0).
    epoch_us: u64,
    stream: Option<Stream>,
    /// Scans ending before this device time are skipped (stall / disconnect).
    silent_until_us: u64,
    log: Arc<Mutex<EmulatorLog>>,
}

impl Emulator {
    /// A device of `model` serving `source`, without faults.
    pub fn new(model: DeviceModel, source: impl RangeSource + 'static) -> Self {
        let bearings = model.bearings();
        Emulator {
            model,
            source: Box::new(source),
            faults: FaultConfig::default(),
            rng: ChaCha8Rng::seed_from_u64(0),
            bearings,
            line: Vec::new(),
            laser_on: false,
            time_adjust: false,
            epoch_us: 0,
            stream: None,
            silent_until_us: 0,
            log: Arc::new(Mutex::new(EmulatorLog::default())),
        }
    }

    /// With fault injection.
    pub fn with_faults(mut self, faults: FaultConfig) -> Self {
        self.rng = ChaCha8Rng::seed_from_u64(faults.seed);
        self.faults = faults;
        self
    }

    /// The model served.
    pub fn model(&self) -> &DeviceModel {
        &self.model
    }

    /// A handle on the log of what was sent.
    pub fn log(&self) -> Arc<Mutex<EmulatorLog>> {
        self.log.clone()
    }

    /// The link went down (or a new client replaced the old): like a device whose host
    /// closed the port, stop streaming, laser off, drop half-received commands.
    pub fn reset_session(&mut self) {
        self.line.clear();
        self.stream = None;
        self.laser_on = false;
        self.time_adjust = false;
    }

    /// Bytes from the host at device time `now` (since boot); returns the responses.
    /// Commands end with LF (CR and CR LF are accepted too: spec, "Command and response
    /// format").
    pub fn receive(&mut self, bytes: &[u8], now: Duration) -> Vec<Output> {
        let mut out = Vec::new();
        for &b in bytes {
            if b == LF || b == b'\r' {
                let line = std::mem::take(&mut self.line);
                if !line.is_empty() {
                    let resp = self.respond(&line, now);
                    out.push(Output::Bytes(resp));
                }
            } else if self.line.len() < 256 {
                self.line.push(b);
            }
        }
        out
    }

    /// When the next streamed frame is due (device time), if streaming.
    pub fn next_due(&self) -> Option<Duration> {
        self.stream
            .as_ref()
            .map(|s| Duration::from_micros((s.next_index + 1) * self.model.period_us()))
    }

    /// Frames due by device time `now`, and any link fault that follows them.
    pub fn poll(&mut self, now: Duration) -> Vec<Output> {
        let mut out = Vec::new();
        let now_us = now.as_micros() as u64;
        let period = self.model.period_us();
        while let Some(s) = self.stream.as_mut() {
            let index = s.next_index;
            let end_us = (index + 1) * period;
            if end_us > now_us {
                break;
            }
            s.next_index += s.skip as u64 + 1;
            if end_us <= self.silent_until_us {
                self.log.lock().unwrap().skipped += 1;
                continue;
            }
            let s = s.clone();
            if let Some(r) = s.remaining {
                let r = r - 1;
                if r == 0 {
                    self.stream = None;
                    self.laser_on = false;
                } else if let Some(st) = self.stream.as_mut() {
                    st.remaining = Some(r);
                }
            }
            let remaining = s.remaining.map_or(0, |r| r - 1);
            let (bytes, link_fault) = self.stream_frame(&s, index, remaining);
            out.push(Output::Bytes(bytes));
            if let Some(f) = link_fault {
                self.log.lock().unwrap().link_faults.push((index, f));
                match f {
                    Fault::Stall(d) => {
                        self.silent_until_us = now_us + d.as_micros() as u64;
                        out.push(Output::Stall(d));
                    }
                    Fault::Disconnect(d) => {
                        self.silent_until_us = now_us + d.as_micros() as u64;
                        self.reset_session();
                        out.push(Output::Disconnect(d));
                    }
                    _ => {}
                }
                break;
            }
        }
        out
    }

    fn device_ms(&self, t_us: u64) -> u32 {
        ((t_us.saturating_sub(self.epoch_us) / 1000) % codec::TIMESTAMP_MODULUS as u64) as u32
    }

    fn respond(&mut self, line: &[u8], now: Duration) -> Vec<u8> {
        let now_us = now.as_micros() as u64;
        let text = String::from_utf8_lossy(line).into_owned();
        self.log.lock().unwrap().commands.push(text);
        let mut out = Vec::new();
        out.extend_from_slice(line);
        out.push(LF);
        let status = |out: &mut Vec<u8>, s: &str| codec::push_checked_line(s.as_bytes(), out);
        let command = match Command::parse(line) {
            Ok(c) => c,
            Err(e) => {
                status(&mut out, e.status());
                out.push(LF);
                return out;
            }
        };
        match &command {
            // Already in SCIP 2.0: the switch command is not defined in this mode.
            Command::Scip20 => status(&mut out, "0E"),
            Command::Version | Command::Parameters | Command::State => {
                status(&mut out, "00");
                let fields = match command {
                    Command::Version => {
                        let id = &self.model.identity;
                        vec![
                            ("VEND", id.vendor.clone()),
                            ("PROD", id.product.clone()),
                            ("FIRM", id.firmware.clone()),
                            ("PROT", id.protocol.clone()),
                            ("SERI", id.serial.clone()),
                        ]
                        .into_iter()
                        .map(|(k, v)| (k.to_string(), v))
                        .collect()
                    }
                    Command::Parameters => self.model.params.to_fields(),
                    _ => self.state_fields(now_us),
                };
                for (k, v) in fields {
                    // The sum covers KEY:VALUE, not the semicolon (spec, "VV command").
                    let payload = format!("{k}:{v}");
                    out.extend_from_slice(payload.as_bytes());
                    out.push(b';');
                    out.push(codec::checksum(payload.as_bytes()));
                    out.push(LF);
                }
            }
            Command::LaserOn => {
                if self.laser_on {
                    status(&mut out, "02");
                } else {
                    self.laser_on = true;
                    status(&mut out, "00");
                }
            }
            Command::Quit => {
                self.stream = None;
                self.laser_on = false;
                self.time_adjust = false;
                status(&mut out, "00");
            }
            Command::Reset => {
                self.stream = None;
                self.laser_on = false;
                self.time_adjust = false;
                self.epoch_us = now_us;
                status(&mut out, "00");
            }
            Command::Time(code) => match (code, self.time_adjust) {
                (0, false) => {
                    self.time_adjust = true;
                    self.stream = None;
                    status(&mut out, "00");
                }
                (0, true) => status(&mut out, "02"),
                (1, true) => {
                    status(&mut out, "00");
                    let ts = codec::encode(self.device_ms(now_us), 4);
                    codec::push_checked_line(&ts, &mut out);
                }
                (1, false) => status(&mut out, "04"),
                (2, true) => {
                    self.time_adjust = false;
                    status(&mut out, "00");
                }
                _ => status(&mut out, "03"),
            },
            Command::Single { encoding, range } => {
                if let Err(code) = self.check_scan(*encoding, *range) {
                    status(&mut out, code);
                } else if !self.laser_on {
                    status(&mut out, "10"); // laser off (spec, "GD/GS command")
                } else {
                    status(&mut out, "00");
                    // The scan in progress completes at the next revolution boundary; the
                    // emulator answers at once with the revolution that just ended.
                    let period = self.model.period_us();
                    let index = (now_us / period).saturating_sub(1);
                    self.push_scan_body(*encoding, *range, index, None, &mut out);
                }
            }
            Command::Stream {
                encoding,
                range,
                skip,
                count,
            } => {
                if let Err(code) = self.check_scan(*encoding, *range) {
                    status(&mut out, code);
                } else if self.time_adjust {
                    status(&mut out, "0L"); // not in time adjust mode
                } else {
                    // MD lights the laser itself (spec, "MD/MS command").
                    self.laser_on = true;
                    let period = self.model.period_us();
                    self.stream = Some(Stream {
                        command: command.clone(),
                        encoding: *encoding,
                        range: *range,
                        skip: *skip,
                        remaining: (*count > 0).then_some(*count),
                        // The first full revolution after the command.
                        next_index: now_us / period + 1,
                    });
                    status(&mut out, "00");
                }
            }
        }
        out.push(LF);
        out
    }

    fn state_fields(&self, now_us: u64) -> Vec<(String, String)> {
        let p = &self.model.params;
        vec![
            ("MODL".into(), p.model.clone()),
            (
                "LASR".into(),
                if self.laser_on { "ON" } else { "OFF" }.into(),
            ),
            ("SCSP".into(), format!("Initial({})[rpm]", p.scan_rpm)),
            ("MESM".into(), "Measuring by Normal Mode".into()),
            ("SBPS".into(), "USB only".into()),
            ("TIME".into(), format!("{:06X}", self.device_ms(now_us))),
            ("STAT".into(), "Sensor works well.".into()),
        ]
    }

    /// Status for a bad range (spec, "GD/GS command": 04 end out of range, 05 end < start).
    fn check_scan(&self, encoding: ScanEncoding, range: ScanRange) -> Result<(), &'static str> {
        if encoding.has_intensity() && !self.model.intensity {
            return Err("0E");
        }
        let p = &self.model.params;
        if (range.start as u32) < p.amin || range.start as u32 > p.amax {
            return Err("01");
        }
        if range.end as u32 > p.amax {
            return Err("04");
        }
        if range.end < range.start {
            return Err("05");
        }
        Ok(())
    }

    /// Distances (mm / error codes) and intensities of revolution `index` per cluster.
    fn measure(&mut self, range: ScanRange, index: u64) -> (Vec<u32>, Vec<u32>) {
        let mut echoes = self.source.sample(index, &self.bearings);
        // A source that returns too few echoes gets "no return" for the rest, not a panic.
        echoes.resize(
            self.bearings.len(),
            Echo {
                range_m: f64::NAN,
                intensity: 0.0,
            },
        );
        let p = self.model.params.clone();
        let quantise = |e: &Echo| -> u32 {
            let mm = (e.range_m * 1000.0).round();
            if !mm.is_finite() || mm > p.dmax as f64 {
                self.model.no_echo_code
            } else if mm < p.dmin as f64 {
                // Too near to measure: also an error code (any value below DMIN).
                self.model.no_echo_code.max(1).min(p.dmin - 1)
            } else {
                mm as u32
            }
        };
        let mut dist = Vec::with_capacity(range.value_count());
        let mut inten = Vec::with_capacity(range.value_count());
        let first = (range.start as u32 - p.amin) as usize;
        let last = (range.end as u32 - p.amin) as usize;
        let steps = &echoes[first..=last];
        for group in steps.chunks(range.cluster_size()) {
            // The cluster reports its nearest valid distance; all-error clusters their first code.
            let q: Vec<(u32, u32)> = group
                .iter()
                .map(|e| (quantise(e), e.intensity.clamp(0.0, 262_143.0) as u32))
                .collect();
            let best = q
                .iter()
                .filter(|(d, _)| *d >= p.dmin)
                .min_by_key(|(d, _)| *d)
                .copied()
                .unwrap_or(q[0]);
            dist.push(best.0);
            inten.push(best.1);
        }
        (dist, inten)
    }

    /// Timestamp line and data block of revolution `index`.
    fn push_scan_body(
        &mut self,
        encoding: ScanEncoding,
        range: ScanRange,
        index: u64,
        log: Option<(&mut Vec<u32>, &mut Vec<u32>)>,
        out: &mut Vec<u8>,
    ) -> u32 {
        let period = self.model.period_us();
        let ts = self.device_ms(index * period);
        codec::push_checked_line(&codec::encode(ts, 4), out);
        let (dist, inten) = self.measure(range, index);
        let w = encoding.value_width();
        let max = codec::max_value(w);
        let mut data = Vec::with_capacity(dist.len() * encoding.chars_per_step());
        for (i, &d) in dist.iter().enumerate() {
            codec::encode_into(d.min(max), w, &mut data);
            if encoding.has_intensity() {
                codec::encode_into(inten[i].min(max), w, &mut data);
            }
        }
        codec::push_data_block(&data, out);
        if let Some((ld, li)) = log {
            *ld = dist.iter().map(|&d| d.min(max)).collect();
            *li = if encoding.has_intensity() {
                inten.iter().map(|&v| v.min(max)).collect()
            } else {
                Vec::new()
            };
        }
        ts
    }

    fn stream_frame(&mut self, s: &Stream, index: u64, remaining: u8) -> (Vec<u8>, Option<Fault>) {
        let mut out = Vec::new();
        let echo = s.command.stream_echo(remaining).expect("stream command");
        out.extend_from_slice(echo.as_bytes());
        out.push(LF);
        codec::push_checked_line(b"99", &mut out);
        let mut dist = Vec::new();
        let mut inten = Vec::new();
        let ts = self.push_scan_body(
            s.encoding,
            s.range,
            index,
            Some((&mut dist, &mut inten)),
            &mut out,
        );
        out.push(LF);

        // Faults: the schedule first, then the rates (one draw each, so the stream of random
        // numbers does not depend on which faults fire).
        let mut byte_fault = None;
        let mut link_fault = None;
        for &(at, f) in &self.faults.schedule {
            if at == index {
                match f {
                    Fault::BadChecksum | Fault::DropByte => byte_fault = Some(f),
                    _ => link_fault = Some(f),
                }
            }
        }
        let draws: [f64; 4] = std::array::from_fn(|_| self.rng.random::<f64>());
        let f = &self.faults;
        if byte_fault.is_none() {
            if draws[0] < f.bad_checksum_rate {
                byte_fault = Some(Fault::BadChecksum);
            } else if draws[1] < f.drop_byte_rate {
                byte_fault = Some(Fault::DropByte);
            }
        }
        if link_fault.is_none() {
            if draws[2] < f.stall_rate {
                link_fault = Some(Fault::Stall(f.stall_for));
            } else if draws[3] < f.disconnect_rate {
                link_fault = Some(Fault::Disconnect(f.disconnect_for));
            }
        }
        match byte_fault {
            Some(Fault::BadChecksum) => {
                // Data lines start after echo, status (3 + LF) and timestamp (5 + LF).
                let header = echo.len() + 1 + 4 + 6;
                let body = &out[header..out.len() - 1];
                let line_ends: Vec<usize> = body
                    .iter()
                    .enumerate()
                    .filter(|(_, &b)| b == LF)
                    .map(|(i, _)| header + i)
                    .collect();
                let pick = line_ends[self.rng.random_range(0..line_ends.len())];
                let sum = &mut out[pick - 1];
                // Another checksum character, still in the alphabet.
                *sum = codec::CHAR_OFFSET
                    + ((*sum - codec::CHAR_OFFSET + 1 + self.rng.random_range(0..62)) % 64);
            }
            Some(Fault::DropByte) => {
                let i = self.rng.random_range(0..out.len());
                out.remove(i);
            }
            _ => {}
        }
        self.log.lock().unwrap().sent.push(SentScan {
            index,
            timestamp: ts,
            distances: dist,
            intensities: inten,
            fault: byte_fault,
        });
        (out, link_fault)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scip::decoder::{Decoder, Reply};

    fn run(emu: &mut Emulator, dec: &mut Decoder, cmd: &Command, now: Duration) -> Vec<Reply> {
        dec.expect(cmd);
        for o in emu.receive(&cmd.to_bytes(), now) {
            if let Output::Bytes(b) = o {
                dec.feed(&b);
            }
        }
        std::iter::from_fn(|| dec.next_frame())
            .map(|r| r.unwrap())
            .collect()
    }

    #[test]
    fn answers_info_and_streams() {
        let mut emu = Emulator::new(DeviceModel::utm_30lx(), RoomScene::default());
        let mut dec = Decoder::new();
        let t = Duration::from_millis(1000);
        let pp = run(&mut emu, &mut dec, &Command::Parameters, t);
        let Reply::Info { fields, .. } = &pp[0] else {
            panic!()
        };
        assert_eq!(
            SensorParams::from_fields(fields).unwrap(),
            DeviceModel::utm_30lx().params
        );
        let md = Command::Stream {
            encoding: ScanEncoding::Distance3,
            range: ScanRange {
                start: 0,
                end: 1080,
                cluster: 1,
            },
            skip: 0,
            count: 0,
        };
        assert!(run(&mut emu, &mut dec, &md, t).len() == 1);
        // 1000 ms = revolution 40 in progress; the first sent is 41, done at 1050 ms.
        assert_eq!(emu.next_due(), Some(Duration::from_millis(1050)));
        for o in emu.poll(Duration::from_millis(1100)) {
            if let Output::Bytes(b) = o {
                dec.feed(&b);
            }
        }
        let frames: Vec<_> = std::iter::from_fn(|| dec.next_frame()).collect();
        assert_eq!(frames.len(), 3); // revolutions 41, 42, 43 (due 1050, 1075, 1100 ms)
        let log = emu.log();
        let log = log.lock().unwrap();
        for (f, sent) in frames.iter().zip(&log.sent) {
            let Ok(Reply::Scan(f)) = f else { panic!() };
            assert_eq!(f.timestamp, sent.timestamp);
            assert_eq!(f.distances, sent.distances);
            assert_eq!(f.distances.len(), 1081);
        }
        assert_eq!(log.sent[0].timestamp, 1025);
        // Forward (step 540): on revolution 41 the pillar (at 0.41 rad) is off the beam, which
        // meets the wall at x = 3 m.
        assert_eq!(log.sent[0].distances[540], 3000);
        let scene = RoomScene::default();
        let bearings = DeviceModel::utm_30lx().bearings();
        for (i, &d) in log.sent[0].distances.iter().enumerate() {
            assert_eq!(d, (scene.range(41, bearings[i]) * 1000.0).round() as u32);
        }
    }

    #[test]
    fn urg_has_no_intensity_and_errors_are_statuses() {
        let mut emu = Emulator::new(DeviceModel::urg_04lx(), RoomScene::default());
        let mut dec = Decoder::new();
        let t = Duration::from_millis(10);
        let ge = Command::Single {
            encoding: ScanEncoding::DistanceIntensity3,
            range: ScanRange {
                start: 44,
                end: 725,
                cluster: 0,
            },
        };
        let r = run(&mut emu, &mut dec, &ge, t);
        assert!(matches!(&r[0], Reply::Status { status, .. } if status.as_str() == "0E"));
        let gd = Command::Single {
            encoding: ScanEncoding::Distance3,
            range: ScanRange {
                start: 44,
                end: 800,
                cluster: 0,
            },
        };
        let r = run(&mut emu, &mut dec, &gd, t);
        assert!(matches!(&r[0], Reply::Status { status, .. } if status.as_str() == "04"));
        run(&mut emu, &mut dec, &Command::LaserOn, t);
        let gd = Command::Single {
            encoding: ScanEncoding::Distance3,
            range: ScanRange {
                start: 44,
                end: 725,
                cluster: 2,
            },
        };
        let r = run(&mut emu, &mut dec, &gd, Duration::from_millis(500));
        let Reply::Scan(f) = &r[0] else { panic!() };
        assert_eq!(f.distances.len(), 341);
        let t1 = run(&mut emu, &mut dec, &Command::Time(1), t);
        assert!(matches!(&t1[0], Reply::Status { status, .. } if status.as_str() == "04"));
    }

    #[test]
    fn closure_sources_and_error_codes() {
        // 1 m everywhere except: step 0 no return, step 1 too near, step 2 beyond DMAX; the
        // closure also returns one echo too few.
        let source = |_: u64, bearings: &[f64]| -> Vec<Echo> {
            (0..bearings.len() - 1)
                .map(|i| Echo {
                    range_m: [f64::NAN, 0.01, 70.0].get(i).copied().unwrap_or(1.0),
                    intensity: 100.0,
                })
                .collect()
        };
        let mut emu = Emulator::new(DeviceModel::utm_30lx(), source);
        let mut dec = Decoder::new();
        run(&mut emu, &mut dec, &Command::LaserOn, Duration::ZERO);
        let gd = Command::Single {
            encoding: ScanEncoding::Distance3,
            range: ScanRange {
                start: 0,
                end: 1080,
                cluster: 0,
            },
        };
        let r = run(&mut emu, &mut dec, &gd, Duration::from_millis(100));
        let Reply::Scan(f) = &r[0] else { panic!() };
        assert_eq!(&f.distances[..4], &[1, 1, 1, 1000]);
        assert_eq!(f.distances[1080], 1); // the missing echo
        let p = &emu.model().params;
        assert!(p.distance_to_range(f.distances[0]).is_nan());
        assert_eq!(p.distance_to_range(f.distances[3]), 1.0);
    }

    #[test]
    fn faults_are_seeded_and_logged() {
        let faults = FaultConfig {
            seed: 7,
            bad_checksum_rate: 0.3,
            drop_byte_rate: 0.3,
            ..FaultConfig::default()
        };
        let mut emu =
            Emulator::new(DeviceModel::utm_30lx(), RoomScene::default()).with_faults(faults);
        let mut dec = Decoder::new();
        let md = Command::Stream {
            encoding: ScanEncoding::DistanceIntensity3,
            range: ScanRange {
                start: 0,
                end: 1080,
                cluster: 1,
            },
            skip: 0,
            count: 0,
        };
        run(&mut emu, &mut dec, &md, Duration::ZERO);
        for o in emu.poll(Duration::from_millis(2500)) {
            if let Output::Bytes(b) = o {
                dec.feed(&b);
            }
        }
        let out: Vec<_> = std::iter::from_fn(|| dec.next_frame()).collect();
        let log = emu.log();
        let log = log.lock().unwrap();
        assert_eq!(log.sent.len(), 99);
        let faulty = log.sent.iter().filter(|s| s.fault.is_some()).count();
        assert!(faulty > 30, "{faulty}");
        // Every accepted scan is a clean one, with the truth's content.
        for r in out.iter().flatten() {
            let Reply::Scan(f) = r else { continue };
            let s = log
                .sent
                .iter()
                .find(|s| s.timestamp == f.timestamp)
                .unwrap();
            assert!(s.fault.is_none());
            assert_eq!(f.distances, s.distances);
            assert_eq!(f.intensities, s.intensities);
        }
        let accepted = out
            .iter()
            .filter(|r| matches!(r, Ok(Reply::Scan(_))))
            .count();
        assert!(accepted >= 99 - 2 * faulty, "{accepted}");
    }
}
