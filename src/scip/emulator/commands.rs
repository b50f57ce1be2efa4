//! Answers to SCIP 2.0 commands (spec, all command sections).

use super::session::Stream;
use super::Emulator;
use crate::scip::codec::{self, LF};
use crate::scip::command::{Command, ScanEncoding, ScanRange};
use std::time::Duration;

impl Emulator {
    /// The bytes the device sends back for one command line received at `now`: the echo,
    /// the status and the command's payload (spec, "Command and response format").
    pub(super) fn respond(&mut self, line: &[u8], now: Duration) -> Vec<u8> {
        let now_us = now.as_micros() as u64;
        let text = String::from_utf8_lossy(line).into_owned();
        self.log.lock().unwrap().commands.push(text);
        let mut out = Vec::new();
        out.extend_from_slice(line);
        out.push(LF);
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
                self.push_info(&command, now_us, &mut out);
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
                self.stop_session();
                status(&mut out, "00");
            }
            Command::Reset => {
                self.stop_session();
                self.epoch_us = now_us;
                status(&mut out, "00");
            }
            Command::Time(code) => self.time_command(*code, now_us, &mut out),
            Command::Single { encoding, range } => {
                self.single_scan(*encoding, *range, now_us, &mut out)
            }
            Command::Stream {
                encoding,
                range,
                skip,
                count,
            } => {
                let stream = Stream {
                    command: command.clone(),
                    encoding: *encoding,
                    range: *range,
                    skip: *skip,
                    remaining: (*count > 0).then_some(*count),
                    // Set when the stream starts.
                    next_index: 0,
                };
                self.start_stream(stream, now_us, &mut out)
            }
        }
        out.push(LF);
        out
    }

    /// QT and RS: no stream, laser off, time adjust mode left.
    fn stop_session(&mut self) {
        self.stream = None;
        self.laser_on = false;
        self.time_adjust = false;
    }

    /// The KEY:VALUE lines of VV, PP or II.
    fn push_info(&self, command: &Command, now_us: u64, out: &mut Vec<u8>) {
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

    /// TM0 (enter time adjust mode), TM1 (the time), TM2 (leave).
    fn time_command(&mut self, code: u8, now_us: u64, out: &mut Vec<u8>) {
        match (code, self.time_adjust) {
            (0, false) => {
                self.time_adjust = true;
                self.stream = None;
                status(out, "00");
            }
            (0, true) => status(out, "02"),
            (1, true) => {
                status(out, "00");
                let ts = codec::encode(self.device_ms(now_us), 4);
                codec::push_checked_line(&ts, out);
            }
            (1, false) => status(out, "04"),
            (2, true) => {
                self.time_adjust = false;
                status(out, "00");
            }
            _ => status(out, "03"),
        }
    }

    /// GD / GS: one scan, answered at once.
    fn single_scan(
        &mut self,
        encoding: ScanEncoding,
        range: ScanRange,
        now_us: u64,
        out: &mut Vec<u8>,
    ) {
        if let Err(code) = self.check_scan(encoding, range) {
            status(out, code);
        } else if !self.laser_on {
            status(out, "10"); // laser off (spec, "GD/GS command")
        } else {
            status(out, "00");
            // The scan in progress completes at the next revolution boundary; the
            // emulator answers at once with the revolution that just ended.
            let period = self.model.period_us();
            let index = (now_us / period).saturating_sub(1);
            self.push_scan_body(encoding, range, index, None, out);
        }
    }

    /// MD / MS: starts `stream` from the next full revolution, unless refused.
    fn start_stream(&mut self, mut stream: Stream, now_us: u64, out: &mut Vec<u8>) {
        if let Err(code) = self.check_scan(stream.encoding, stream.range) {
            status(out, code);
        } else if self.time_adjust {
            status(out, "0L"); // not in time adjust mode
        } else {
            // MD lights the laser itself (spec, "MD/MS command").
            self.laser_on = true;
            // The first full revolution after the command.
            stream.next_index = now_us / self.model.period_us() + 1;
            self.stream = Some(stream);
            status(out, "00");
        }
    }

    pub(super) fn state_fields(&self, now_us: u64) -> Vec<(String, String)> {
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
    pub(super) fn check_scan(
        &self,
        encoding: ScanEncoding,
        range: ScanRange,
    ) -> Result<(), &'static str> {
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
}

/// A status line: the code and its sum (spec, "Status").
fn status(out: &mut Vec<u8>, s: &str) {
    codec::push_checked_line(s.as_bytes(), out);
}
