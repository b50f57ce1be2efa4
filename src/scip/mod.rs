//! The Hokuyo SCIP 2.0 protocol: framing, checksums, encodings, commands, a client driver with
//! serial and TCP transports, and a device emulator for tests.
//!
//! References are to Hokuyo's *Communication Protocol Specification For SCIP2.0 Standard*
//! ("the spec"), by section title: "Command and response format", "Status", "Sum
//! (checksum)", "Data encoding and decoding", "Data block", "Time stamp", and the sections of
//! each command (VV, PP, II, BM, QT, RS, TM, GD/GS/GE, MD/MS/ME, SCIP2.0).
//!
//! Layers, pure to impure:
//! - [`codec`]: checksum, 2/3/4-character encodings, timestamps.
//! - [`command`]: what the host sends.
//! - [`decoder`]: incremental, validating response decoder.
//! - [`params`]: PP / VV and the conversion to [`crate::sensors::LaserScan`].
//! - [`clock`]: device time to host time, with drift.
//! - [`emulator`]: a UTM-30LX / URG-04LX emulator with fault injection, and its links.
//! - [`transport`]: serial and TCP links (the only I/O of the client side).
//! - [`driver`]: configuration, start-up, streaming, reconnection, diagnostics.

pub mod clock;
pub mod codec;
pub mod command;
pub mod decoder;
pub mod driver;
pub mod emulator;
pub mod params;
pub mod transport;

pub use command::{Command, ScanEncoding, ScanRange};
pub use decoder::{Decoder, FrameError, Reply, ScanFrame, Status};
pub use driver::{ConnectionState, Diagnostics, Driver, DriverConfig, Scan, ValidDriverConfig};
pub use emulator::{DeviceModel, Emulator, RangeSource, RoomScene};
pub use params::{DeviceIdentity, SensorParams};
