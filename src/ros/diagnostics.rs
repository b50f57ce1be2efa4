//! The one way nodes fill /diagnostics (in the spirit of urg_node's
//! `populateDiagnosticsStatus`): a [`StatusBuilder`] per status, levels as [`Level`], and the
//! counters of input a node dropped ([`Dropped`]), which the runner keeps for every node,
//! and the check of input stamps against the node's clock ([`ClockWatch`]).

use super::convert::header;
use super::msg::builtin_interfaces::Time;
use super::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use super::node::Node;
use crate::safety::clock::{ClockChange, ClockCheck};
use std::fmt::Display;
use std::time::Instant;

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

    /// Adds `key` = `value` (formatted with `Display`). Keys are snake_case, as the nodes'
    /// parameter names are: a key reads the same in `rostopic echo`, in a test and in code.
    /// A counter of input set aside names the input first and its fate after
    /// (`images_dropped`, `scans_rejected_out_of_order`, `frames_invalid`), so one node's
    /// counters sort together.
    pub fn with(mut self, key: &str, value: impl Display) -> Self {
        self.status.values.push(KeyValue {
            key: key.to_string(),
            value: value.to_string(),
        });
        self
    }

    /// Raises the level to `level` unless it is already as severe, and puts `message` in
    /// front of the current one (the more urgent news first).
    pub fn escalate(mut self, level: Level, message: &str) -> Self {
        self.status.level = self.status.level.max(level.code());
        self.status.message = if self.status.message.is_empty() {
            message.to_string()
        } else {
            format!("{message}; {}", self.status.message)
        };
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

/// The stamps of one input of a node (its scans, its camera frames) against the node's
/// clock ([`ClockCheck`]): a mismatch, typically `use_sim_time` set wrong, is logged once when
/// it begins (and once when it ends) and makes the node's status ERROR while it lasts, where
/// otherwise the node would hold still in silence.
#[derive(Debug, Clone)]
pub struct ClockWatch {
    check: ClockCheck,
    start: Instant,
    input: &'static str,
}

impl ClockWatch {
    /// Watches `input` (a short name for the log: "scan", "image").
    pub fn new(input: &'static str) -> Self {
        ClockWatch {
            check: ClockCheck::default(),
            start: Instant::now(),
            input,
        }
    }

    /// A message of the input stamped `stamp` arrived now.
    pub fn observe(&mut self, node: &Node, stamp: Time) {
        let now = node.now().as_secs();
        let wall = self.start.elapsed().as_secs_f64();
        match self.check.observe(stamp.as_secs(), now, wall) {
            Some(ClockChange::Mismatch(s)) => {
                node.error(format!("{} {}", self.input, s.explain(node.use_sim_time())))
            }
            Some(ClockChange::Agreed) => node.info(format!(
                "{} stamps agree with the clock again (use_sim_time {})",
                self.input,
                node.use_sim_time()
            )),
            None => {}
        }
    }

    /// The check itself (its counters).
    pub fn check(&self) -> &ClockCheck {
        &self.check
    }

    /// `status` with the clock's keys (`use_sim_time`, `clock_skew`: latest stamp minus
    /// clock, `clock_mismatches`), made ERROR naming `use_sim_time` during a mismatch.
    pub fn status(&self, node: &Node, status: StatusBuilder) -> StatusBuilder {
        let use_sim_time = node.use_sim_time();
        let skew = self
            .check
            .last()
            .map_or("none".to_string(), |s| format!("{:.3}", s.skew()));
        let status = status
            .with("use_sim_time", use_sim_time)
            .with("clock_skew", skew)
            .with("clock_mismatches", self.check.mismatches());
        match self.check.mismatch() {
            Some(s) => status.escalate(
                Level::Error,
                &format!("{} {}", self.input, s.explain(use_sim_time)),
            ),
            None => status,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statuses_keep_their_order_and_levels() {
        let s = StatusBuilder::new("/n: part", Level::Warn, "2 dropped")
            .hardware_id("h")
            .with("a", 1)
            .with("b", "x")
            .with("c", 2.5)
            .build();
        assert_eq!(s.level, DiagnosticStatus::WARN);
        assert_eq!((s.name.as_str(), s.hardware_id.as_str()), ("/n: part", "h"));
        let kv: Vec<_> = s.values.iter().map(|v| (&*v.key, &*v.value)).collect();
        assert_eq!(kv, [("a", "1"), ("b", "x"), ("c", "2.5")]);
        assert_eq!(Level::Error.code(), DiagnosticStatus::ERROR);
    }

    #[test]
    fn escalation_raises_the_level_and_leads_the_message() {
        let s = StatusBuilder::new("n", Level::Warn, "Moving(Straight)")
            .escalate(Level::Error, "clock mismatch")
            .build();
        assert_eq!(s.level, DiagnosticStatus::ERROR);
        assert_eq!(s.message, "clock mismatch; Moving(Straight)");
        // Never lowered.
        let s = StatusBuilder::new("n", Level::Error, "")
            .escalate(Level::Warn, "x")
            .build();
        assert_eq!(
            (s.level, s.message.as_str()),
            (DiagnosticStatus::ERROR, "x")
        );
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
