//! Data watchdog: without fresh scans the bump sensor is blind, without fresh odometry the
//! moves are open loop; either way the robot must stand still until data returns.
//!
//! A stream (scans, odometry) is judged on two clocks, both passed in by the caller:
//!
//! - its data age: `now` (the ROS clock: sim time under `use_sim_time`) minus its newest
//!   stamp;
//! - its silence: wall time since a message with a newer stamp than any before arrived.
//!
//! It is stale only when both exceed the timeout (or it was never seen): data that is old on
//! the ROS clock but still arriving is a simulator running faster than the nodes' wall-clock
//! latency allows (every millisecond of delivery jitter is `speed` milliseconds of sim time),
//! not a stall; a silent stream is a stall only once the simulation, too, has moved on without
//! it (a paused or slow simulator is not a stall either). On a robot the two clocks are one
//! and a stalled stream trips after the timeout, as a single clock would. Messages that
//! repeat an old stamp do not count as arrivals, so a stream stuck on one message goes stale.
//!
//! A stamp from the future counts as fresh (age clamped at zero); the safety layer therefore
//! clamps stamps to its last tick, so no stamp can stay fresh for ever. Arrival times come
//! from the caller's monotonic wall clock, the one it checks with, so none is in the future.
//! Callers with a single clock pass it twice (stamp as arrival, `now` as wall): the rule is
//! then the plain one, data age against the timeout.

use serde::{Deserialize, Serialize};

/// What the watchdog says at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Freshness {
    /// Both scans and odometry are fresh.
    Fresh,
    /// At least one is missing, or old on both clocks; `None`: never received.
    Stale {
        /// Age of the newest accepted scan on the ROS clock, s.
        scan_age: Option<f64>,
        /// Age of the newest odometry on the ROS clock, s.
        odom_age: Option<f64>,
        /// Wall time since a new scan last arrived, s.
        scan_silence: Option<f64>,
        /// Wall time since new odometry last arrived, s.
        odom_silence: Option<f64>,
    },
}

/// The newest stamp of a stream and the wall time it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    stamp: f64,
    wall: f64,
}

impl Seen {
    /// Takes a message stamped `stamp` arriving at `wall`; only a newer stamp is an arrival.
    fn update(seen: &mut Option<Seen>, stamp: f64, wall: f64) {
        match seen {
            Some(s) if stamp <= s.stamp => {}
            Some(s) => {
                s.stamp = stamp;
                s.wall = s.wall.max(wall);
            }
            None => *seen = Some(Seen { stamp, wall }),
        }
    }
}

/// Tracks the newest scan and odometry stamps and their arrival times, and counts trips (fresh
/// to stale transitions).
#[derive(Debug, Clone, PartialEq)]
pub struct Watchdog {
    timeout: f64,
    last_scan: Option<Seen>,
    last_odom: Option<Seen>,
    stale: bool,
    trips: u64,
}

impl Watchdog {
    /// A watchdog with the given timeout, s; stale until both streams have been seen.
    pub fn new(timeout: f64) -> Self {
        Watchdog {
            timeout,
            last_scan: None,
            last_odom: None,
            stale: true,
            trips: 0,
        }
    }

    /// An accepted scan stamped `stamp` (ROS clock) arrived at `wall` (wall clock), s.
    pub fn scan(&mut self, stamp: f64, wall: f64) {
        Seen::update(&mut self.last_scan, stamp, wall);
    }

    /// An odometry message stamped `stamp` (ROS clock) arrived at `wall` (wall clock), s.
    pub fn odometry(&mut self, stamp: f64, wall: f64) {
        Seen::update(&mut self.last_odom, stamp, wall);
    }

    /// The state at `now` (ROS clock) and `wall` (wall clock); counts a trip when it turns
    /// stale.
    pub fn check(&mut self, now: f64, wall: f64) -> Freshness {
        let age = |s: Option<Seen>| s.map(|s| (now - s.stamp).max(0.0));
        let silence = |s: Option<Seen>| s.map(|s| (wall - s.wall).max(0.0));
        let (scan_age, odom_age) = (age(self.last_scan), age(self.last_odom));
        let (scan_silence, odom_silence) = (silence(self.last_scan), silence(self.last_odom));
        let fresh = |a: Option<f64>, q: Option<f64>| match (a, q) {
            (Some(a), Some(q)) => a <= self.timeout || q <= self.timeout,
            _ => false,
        };
        if fresh(scan_age, scan_silence) && fresh(odom_age, odom_silence) {
            self.stale = false;
            Freshness::Fresh
        } else {
            // Never having had data is not a trip: nothing went wrong yet.
            if !self.stale {
                self.trips += 1;
            }
            self.stale = true;
            Freshness::Stale {
                scan_age,
                odom_age,
                scan_silence,
                odom_silence,
            }
        }
    }

    /// Whether the last check found stale data.
    pub fn is_stale(&self) -> bool {
        self.stale
    }

    /// Fresh-to-stale transitions so far.
    pub fn trips(&self) -> u64 {
        self.trips
    }

    /// Stamp of the newest accepted scan.
    pub fn last_scan(&self) -> Option<f64> {
        self.last_scan.map(|s| s.stamp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = 0.075;

    /// One clock for both (the in-process simulator, the unit tests of the layer).
    fn one_clock(w: &mut Watchdog, now: f64) -> Freshness {
        w.check(now, now)
    }

    #[test]
    fn one_clock_is_the_plain_rule() {
        let mut w = Watchdog::new(T);
        assert!(matches!(
            one_clock(&mut w, 0.0),
            Freshness::Stale { scan_age: None, .. }
        ));
        assert_eq!(w.trips(), 0);
        w.scan(0.0, 0.0);
        w.odometry(0.0, 0.0);
        assert_eq!(one_clock(&mut w, 0.05), Freshness::Fresh);
        assert_eq!(one_clock(&mut w, 0.075), Freshness::Fresh);
        assert!(matches!(one_clock(&mut w, 0.08), Freshness::Stale { .. }));
        assert!(matches!(one_clock(&mut w, 0.09), Freshness::Stale { .. }));
        assert_eq!(w.trips(), 1);
        w.scan(0.1, 0.1);
        assert!(
            one_clock(&mut w, 0.1) != Freshness::Fresh,
            "odometry still old"
        );
        w.odometry(0.1, 0.1);
        assert_eq!(one_clock(&mut w, 0.1), Freshness::Fresh);
        // An out-of-order old stamp does not move the last stamp back.
        w.scan(0.0, 0.1);
        assert_eq!(w.last_scan(), Some(0.1));
    }

    #[test]
    fn late_data_still_arriving_is_fresh_faster_than_real_time() {
        // 10x: sim = 10 * wall. Scans every 2.5 ms of wall time (25 ms of sim), each arriving
        // 30 ms of wall time (0.3 s of sim) after its stamp: 4 times the timeout on the sim
        // clock, yet a stream that never stops.
        let mut w = Watchdog::new(T);
        for i in 0..=400 {
            let wall = 0.030 + 0.0025 * i as f64; // 0.030 .. 1.030
            let stamp = 0.025 * i as f64; // 0 .. 10.0
            w.scan(stamp, wall);
            w.odometry(stamp, wall);
            let now = 10.0 * wall; // the sim clock when it arrives: stamp + 0.3
            assert_eq!(w.check(now, wall), Freshness::Fresh, "scan {i}");
        }
        // The laser stalls after the scan that arrived at wall 1.030 (stamp 10.0); odometry
        // goes on. Sim age at wall 1.10 is 11.0 - 10.0 = 1.0 s, silence 0.07 s: still fresh.
        w.odometry(10.7, 1.1);
        assert_eq!(w.check(11.0, 1.10), Freshness::Fresh);
        // Wall 1.110: silence 0.080 s > 0.075 and sim age 1.1 s > 0.075: stale.
        w.odometry(10.8, 1.11);
        match w.check(11.1, 1.11) {
            Freshness::Stale {
                scan_age: Some(a),
                scan_silence: Some(q),
                odom_silence: Some(o),
                ..
            } => {
                assert!((a - 1.1).abs() < 1e-9, "{a}");
                assert!((q - 0.08).abs() < 1e-9, "{q}");
                assert_eq!(o, 0.0);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(w.trips(), 1);
        // A new scan clears it.
        w.scan(11.05, 1.12);
        assert_eq!(w.check(11.2, 1.12), Freshness::Fresh);
    }

    #[test]
    fn silence_alone_is_no_stall_when_the_simulation_is_slow() {
        // 0.5x: sim = 0.5 * wall; a scan every 25 ms of sim is 50 ms of wall apart.
        let mut w = Watchdog::new(T);
        w.scan(1.0, 2.0);
        w.odometry(1.0, 2.0);
        // Wall 2.12: silence 0.12 s, but the sim has moved 0.06 s only: fresh.
        assert_eq!(w.check(1.06, 2.12), Freshness::Fresh);
        // Wall 2.15: sim age 0.075 s: still fresh (not above the timeout).
        assert_eq!(w.check(1.075, 2.15), Freshness::Fresh);
        // Wall 2.16: sim age 0.08 s and silence 0.16 s: stale (75 ms of sim driven blind).
        assert!(matches!(w.check(1.08, 2.16), Freshness::Stale { .. }));
        assert_eq!(w.trips(), 1);
    }

    #[test]
    fn a_repeated_stamp_is_not_an_arrival() {
        // A driver republishing its last scan (same stamp) at full rate: not fresh data.
        let mut w = Watchdog::new(T);
        w.odometry(0.0, 0.0);
        w.scan(0.0, 0.0);
        for i in 1..=10 {
            let t = 0.01 * i as f64;
            w.scan(0.0, t);
            w.odometry(t, t);
        }
        // At 0.1 on both clocks: the scan is 0.1 s old and was last new 0.1 s ago.
        assert!(matches!(
            w.check(0.1, 0.1),
            Freshness::Stale {
                scan_silence: Some(q),
                odom_silence: Some(o),
                ..
            } if (q - 0.1).abs() < 1e-9 && o == 0.0
        ));
    }

    #[test]
    fn either_stream_stalling_trips() {
        let mut w = Watchdog::new(T);
        w.scan(0.0, 0.0);
        w.odometry(0.0, 0.0);
        assert_eq!(w.check(0.05, 0.05), Freshness::Fresh);
        // Scans go on, odometry stops at 0: at 0.1 on both clocks it is old on both.
        w.scan(0.1, 0.1);
        assert!(matches!(
            w.check(0.1, 0.1),
            Freshness::Stale {
                odom_age: Some(_),
                scan_age: Some(a),
                ..
            } if a == 0.0
        ));
        // An arrival time from the future counts as now (silence clamped at zero), never as
        // a negative silence.
        w.odometry(0.15, 5.0);
        w.scan(0.3, 0.3);
        assert_eq!(w.check(0.3, 0.3), Freshness::Fresh);
    }
}
