//! The emulator's state, the device clock and the session: bytes in, link actions out.

use super::{DeviceModel, EmulatorLog, Fault, FaultConfig, Output, RangeSource};
use crate::scip::codec::{self, LF};
use crate::scip::command::{Command, ScanEncoding, ScanRange};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, Mutex};
use std::time::Duration;

#[derive(Debug, Clone)]
pub(super) struct Stream {
    pub(super) command: Command,
    pub(super) encoding: ScanEncoding,
    pub(super) range: ScanRange,
    pub(super) skip: u8,
    /// Scans still to send; None = unlimited.
    pub(super) remaining: Option<u8>,
    /// The next revolution to send.
    pub(super) next_index: u64,
}

/// The emulated device (see the module documentation).
pub struct Emulator {
    pub(super) model: DeviceModel,
    pub(super) source: Box<dyn RangeSource>,
    pub(super) faults: FaultConfig,
    pub(super) rng: ChaCha8Rng,
    pub(super) bearings: Vec<f64>,
    pub(super) line: Vec<u8>,
    pub(super) laser_on: bool,
    pub(super) time_adjust: bool,
    /// Device time of the last RS (the timer restarts from 0).
    pub(super) epoch_us: u64,
    pub(super) stream: Option<Stream>,
    /// Scans ending before this device time are skipped (stall / disconnect).
    pub(super) silent_until_us: u64,
    pub(super) log: Arc<Mutex<EmulatorLog>>,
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

    pub(super) fn device_ms(&self, t_us: u64) -> u32 {
        ((t_us.saturating_sub(self.epoch_us) / 1000) % codec::TIMESTAMP_MODULUS as u64) as u32
    }
}
