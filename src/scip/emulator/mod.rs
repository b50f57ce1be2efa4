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

mod commands;
mod device;
mod faults;
pub mod link;
mod output;
mod scans;
pub mod scene;
mod session;
#[cfg(test)]
mod tests;

pub use device::DeviceModel;
pub use faults::{Fault, FaultConfig};
pub use output::{EmulatorLog, Output, SentScan};
pub use scene::{Echo, RangeSource, RoomScene};
pub use session::Emulator;
