//! Measurements and streamed scan frames, with the faults injected into them.

use super::session::Stream;
use super::{Echo, Emulator, Fault, SentScan};
use crate::scip::codec::{self, LF};
use crate::scip::command::{ScanEncoding, ScanRange};
use rand::Rng;

impl Emulator {
    /// Distances (mm / error codes) and intensities of revolution `index` per cluster.
    pub(super) fn measure(&mut self, range: ScanRange, index: u64) -> (Vec<u32>, Vec<u32>) {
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
    pub(super) fn push_scan_body(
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

    pub(super) fn stream_frame(
        &mut self,
        s: &Stream,
        index: u64,
        remaining: u8,
    ) -> (Vec<u8>, Option<Fault>) {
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
