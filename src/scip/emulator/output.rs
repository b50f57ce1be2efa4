//! What the emulator hands back: link actions, and the log of what it sent.

use super::Fault;
use std::time::Duration;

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
