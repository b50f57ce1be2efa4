//! The one way nodes fill /diagnostics (in the spirit of urg_node's
//! `populateDiagnosticsStatus`): a [`StatusBuilder`] per status, levels as [`Level`], and the
//! counters of input a node dropped ([`Dropped`]), which the runner keeps for every node.

use super::convert::header;
use super::msg::builtin_interfaces::Time;
use super::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use std::fmt::Display;

/// A status's level, as diagnostic_msgs/DiagnosticStatus defines them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Working as it should.
    Ok,
    /// Working, but something needs a look (dropped input, no data yet).
    Warn,
    /// Not working (no device).
    Error,
}

impl Level {
    /// The message's byte for this level.
    pub fn code(self) -> u8 {
        match self {
            Level::Ok => DiagnosticStatus::OK,
            Level::Warn => DiagnosticStatus::WARN,
            Level::Error => DiagnosticStatus::ERROR,
        }
    }
}

/// One diagnostic status under construction: name, level and message first, then its
/// key-value pairs in the order added.
#[derive(Debug, Clone)]
pub struct StatusBuilder {
    status: DiagnosticStatus,
}

impl StatusBuilder {
    /// A status named `name` at `level` saying `message`, with no hardware id yet.
    pub fn new(name: impl Into<String>, level: Level, message: impl Into<String>) -> Self {
        StatusBuilder {
            status: DiagnosticStatus {
                level: level.code(),
                name: name.into(),
                message: message.into(),
                hardware_id: String::new(),
                values: Vec::new(),
            },
        }
    }

    /// Sets the hardware id (device serial or link).
    pub fn hardware_id(mut self, id: impl Into<String>) -> Self {
        self.status.hardware_id = id.into();
        self
    }

    /// Adds `key` = `value` (formatted with `Display`).
    pub fn add(&mut self, key: &str, value: impl Display) -> &mut Self {
        self.status.values.push(KeyValue {
            key: key.to_string(),
            value: value.to_string(),
        });
        self
    }

    /// [`StatusBuilder::add`] for chaining by value.
    pub fn with(mut self, key: &str, value: impl Display) -> Self {
        self.add(key, value);
        self
    }

    /// The finished status.
    pub fn build(self) -> DiagnosticStatus {
        self.status
    }
}

/// A /diagnostics message stamped `stamp` carrying `status`.
pub fn array(stamp: Time, status: Vec<DiagnosticStatus>) -> DiagnosticArray {
    DiagnosticArray {
        header: header(stamp, ""),
        status,
    }
}

/// Input a node dropped before it reached its component, counted by cause (a short
/// snake_case name, which is also how diagnostics report it).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Dropped {
    counts: Vec<(&'static str, u64)>,
}

impl Dropped {
    /// Counts one input dropped for `cause`.
    pub fn count(&mut self, cause: &'static str) {
        match self.counts.iter_mut().find(|(c, _)| *c == cause) {
            Some((_, n)) => *n += 1,
            None => self.counts.push((cause, 1)),
        }
    }

    /// Inputs dropped for `cause` so far.
    pub fn get(&self, cause: &str) -> u64 {
        self.counts
            .iter()
            .find(|(c, _)| *c == cause)
            .map_or(0, |(_, n)| *n)
    }

    /// Inputs dropped for any of `causes`.
    pub fn sum(&self, causes: &[&str]) -> u64 {
        causes.iter().map(|c| self.get(c)).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_keep_their_order_and_levels() {
        let mut b = StatusBuilder::new("/n: part", Level::Warn, "2 dropped").hardware_id("h");
        b.add("a", 1).add("b", "x");
        let s = b.with("c", 2.5).build();
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert_eq!((s.name.as_str(), s.hardware_id.as_str()), ("/n: part", "h"));
        let kv: Vec<_> = s.values.iter().map(|v| (&*v.key, &*v.value)).collect();
        assert_eq!(kv, [("a", "1"), ("b", "x"), ("c", "2.5")]);
        assert_eq!(Level::Error.code(), DiagnosticStatus::ERROR);
    }

    #[test]
    fn drops_count_by_cause() {
        let mut d = Dropped::default();
        d.count("size");
        d.count("size");
        d.count("order");
        assert_eq!((d.get("size"), d.get("order"), d.get("other")), (2, 1, 0));
        assert_eq!(d.sum(&["size", "order", "other"]), 3);
    }
}
