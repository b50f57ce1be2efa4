//! Clock mismatch: data stamped on one clock read against another.
//!
//! Every node compares message stamps with its ROS clock (the watchdog's data age, the
//! learner's "frames after the move began"). Under ROS that clock is simulated time from
//! /clock when `use_sim_time` is set and the wall clock otherwise, and nothing checks that the
//! data agrees: a node started without `use_sim_time` beside a simulator reads sim-time stamps
//! (seconds since the simulation began) against the wall clock (seconds since 1970), and the
//! other way round a node on `use_sim_time` with no /clock reads wall-clock stamps against
//! zero. The watchdog then holds the robot still for ever, correctly but silently.
//!
//! [`ClockCheck`] is told the stamp of each message as it arrives and the clock's reading at
//! that moment, and says when the two have stayed further apart than any delivery latency
//! explains ([`CLOCK_SKEW_LIMIT`]) for [`CLOCK_SKEW_HOLD`] of wall time, and when they agree
//! again. Pure: the caller passes the clock and a monotonic wall time in seconds.

/// Data stamped further than this from the clock, s, is on another clock. Delivery latency
/// is milliseconds of wall time, a second of sim time only for a simulator 30 times faster
/// than real time with 35 ms of latency (tests/ros1/ext_sim.rs runs 10x with 5-35 ms);
/// clocks that disagree are seconds since 1970 against seconds since a simulation began.
pub const CLOCK_SKEW_LIMIT: f64 = 5.0;

/// A skew (or its end) must last this long in wall time before it is reported, s: the first
/// messages of a node on `use_sim_time` may arrive just before its first /clock message.
pub const CLOCK_SKEW_HOLD: f64 = 0.5;

/// One message whose stamp is far from the clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSkew {
    /// The message's stamp, s.
    pub stamp: f64,
    /// The clock when it arrived, s (0 under `use_sim_time` before any /clock message).
    pub now: f64,
}

impl ClockSkew {
    /// How far the stamp is ahead of the clock, s (negative: behind).
    pub fn skew(&self) -> f64 {
        self.stamp - self.now
    }

    /// What is wrong and what to do, for a node whose clock is simulated (`use_sim_time`)
    /// or not: names `use_sim_time`, as users look for it.
    pub fn explain(&self, use_sim_time: bool) -> String {
        let (stamp, now, skew) = (self.stamp, self.now, self.skew());
        if use_sim_time && now == 0.0 {
            format!(
                "clock mismatch: use_sim_time is true but no /clock message has arrived, and \
                 data is stamped {stamp:.3}: start the simulator or play the bag with --clock, \
                 or set use_sim_time false"
            )
        } else if use_sim_time {
            format!(
                "clock mismatch: use_sim_time is true and data is stamped {skew:.3} s from \
                 /clock ({stamp:.3} against {now:.3}): is it stamped on the wall clock? set \
                 use_sim_time false, or stamp it with the simulator's clock"
            )
        } else {
            format!(
                "clock mismatch: use_sim_time is false and data is stamped {skew:.3} s from \
                 the wall clock ({stamp:.3} against {now:.3}): is a simulator or a bag \
                 publishing /clock? set use_sim_time true"
            )
        }
    }
}

/// What one observation changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ClockChange {
    /// Stamps have been far from the clock for [`CLOCK_SKEW_HOLD`]: this is the latest.
    Mismatch(ClockSkew),
    /// Stamps have agreed with the clock again for [`CLOCK_SKEW_HOLD`].
    Agreed,
}

/// Watches the stamps of one stream against the clock they are read with.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockCheck {
    limit: f64,
    hold: f64,
    /// Wall time since which every stamp disagreed (or, while mismatched, agreed).
    since: Option<f64>,
    mismatched: bool,
    last: Option<ClockSkew>,
    samples: u64,
    mismatches: u64,
}

impl Default for ClockCheck {
    fn default() -> Self {
        ClockCheck::new(CLOCK_SKEW_LIMIT, CLOCK_SKEW_HOLD)
    }
}

impl ClockCheck {
    /// A check calling stamps further than `limit` s from the clock for `hold` s of wall
    /// time a mismatch.
    pub fn new(limit: f64, hold: f64) -> Self {
        ClockCheck {
            limit,
            hold,
            since: None,
            mismatched: false,
            last: None,
            samples: 0,
            mismatches: 0,
        }
    }

    /// A message stamped `stamp` arrived when the clock read `now`, at wall time `wall`;
    /// returns the change it completes, if any. A stamp that is not finite counts as far.
    pub fn observe(&mut self, stamp: f64, now: f64, wall: f64) -> Option<ClockChange> {
        let seen = ClockSkew { stamp, now };
        let far = seen.skew().is_nan() || seen.skew().abs() > self.limit;
        self.samples += 1;
        self.last = Some(seen);
        if far != self.mismatched {
            // A run against the current verdict: it flips once the run has lasted `hold`.
            let since = *self.since.get_or_insert(wall);
            if wall - since >= self.hold {
                self.mismatched = far;
                self.since = None;
                return Some(if far {
                    self.mismatches += 1;
                    ClockChange::Mismatch(seen)
                } else {
                    ClockChange::Agreed
                });
            }
        } else {
            self.since = None;
        }
        None
    }

    /// The latest message, while stamps and clock disagree.
    pub fn mismatch(&self) -> Option<ClockSkew> {
        self.last.filter(|_| self.mismatched)
    }

    /// The latest message observed.
    pub fn last(&self) -> Option<ClockSkew> {
        self.last
    }

    /// Messages observed.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Times stamps and clock came to disagree.
    pub fn mismatches(&self) -> u64 {
        self.mismatches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2024-01-01T00:00:00Z, a wall-clock reading.
    const WALL_2024: f64 = 1_704_067_200.0;

    #[test]
    fn sim_stamps_against_the_wall_clock_are_reported_once_after_the_hold() {
        let mut c = ClockCheck::default();
        // A 40 Hz laser stamped 12.5 s into a simulation, read on the wall clock.
        let mut changes = Vec::new();
        for i in 0..40 {
            let t = i as f64 / 40.0;
            if let Some(ch) = c.observe(12.5 + t, WALL_2024 + t, t) {
                changes.push((i, ch));
            }
        }
        // Far from the first scan (wall 0.0); the hold of 0.5 s ends at scan 20 (0.5 s).
        assert_eq!(changes.len(), 1, "{changes:?}");
        let (i, ch) = changes[0];
        assert_eq!(i, 20);
        let ClockChange::Mismatch(s) = ch else {
            panic!("{ch:?}")
        };
        assert_eq!(s.skew(), 12.5 - WALL_2024);
        assert_eq!(c.mismatch(), c.last());
        assert_eq!((c.samples(), c.mismatches()), (40, 1));
        let said = s.explain(false);
        assert!(said.contains("use_sim_time is false"), "{said}");
        assert!(said.contains("-1704067187.500 s"), "{said}");
    }

    #[test]
    fn wall_stamps_without_a_clock_name_the_missing_clock() {
        let mut c = ClockCheck::new(5.0, 0.0);
        let ch = c.observe(WALL_2024, 0.0, 0.0);
        let Some(ClockChange::Mismatch(s)) = ch else {
            panic!("{ch:?}")
        };
        let said = s.explain(true);
        assert!(said.contains("no /clock"), "{said}");
        assert!(said.contains("1704067200.000"), "{said}");
        // With a clock, the skew is said in seconds.
        let s = ClockSkew {
            stamp: WALL_2024,
            now: 100.0,
        };
        assert!(s.explain(true).contains("1704067100.000 s from /clock"));
    }

    #[test]
    fn latency_within_the_limit_is_no_mismatch() {
        let mut c = ClockCheck::default();
        // Stamps 4.9 s behind (a 10x simulator and 490 ms of latency) and 4.9 s ahead.
        for i in 0..200 {
            let t = i as f64 * 0.01;
            let off = if i % 2 == 0 { -4.9 } else { 4.9 };
            assert_eq!(c.observe(100.0 + t + off, 100.0 + t, t), None);
        }
        assert_eq!((c.mismatch(), c.mismatches()), (None, 0));
    }

    #[test]
    fn a_short_run_of_far_stamps_is_ignored() {
        let mut c = ClockCheck::default();
        // Before the first /clock (now 0) for 0.4 s, then the clock agrees.
        for i in 0..80 {
            let t = i as f64 * 0.01;
            let now = if t < 0.4 { 0.0 } else { 30.0 + t };
            assert_eq!(c.observe(30.0 + t, now, t), None, "at {t}");
        }
        assert_eq!(c.mismatches(), 0);
    }

    #[test]
    fn agreement_is_reported_after_the_hold_and_a_new_mismatch_counts_again() {
        let mut c = ClockCheck::new(5.0, 0.5);
        assert_eq!(c.observe(0.0, 100.0, 0.0), None);
        assert!(matches!(
            c.observe(0.0, 100.0, 0.5),
            Some(ClockChange::Mismatch(_))
        ));
        // One agreeing stamp does not clear it; agreeing for 0.5 s does.
        assert_eq!(c.observe(100.0, 100.0, 1.0), None);
        assert_eq!(c.observe(0.0, 100.0, 1.2), None);
        assert_eq!(c.observe(100.0, 100.0, 1.3), None);
        assert!(c.mismatch().is_some());
        assert_eq!(c.observe(100.0, 100.0, 1.8), Some(ClockChange::Agreed));
        assert_eq!(c.mismatch(), None);
        assert_eq!(c.observe(f64::NAN, 100.0, 2.0), None);
        assert!(matches!(
            c.observe(f64::NAN, 100.0, 2.5),
            Some(ClockChange::Mismatch(_))
        ));
        assert_eq!(c.mismatches(), 2);
    }
}
