//! Seeded fault injection: what can go wrong with a frame or the link, and when.

use std::time::Duration;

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
