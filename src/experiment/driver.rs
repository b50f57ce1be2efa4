//! Runs discrete moves in the embedded simulator through the safety layer: the world side
//! of Algorithm 1 (execute, watch for a bump, reverse to lastSafePos), at the sensors'
//! rates (laser 40 Hz, learning frames 10 Hz).
//!
//! The same [`SafetyLayer`] runs in `safety_node`; here it is fed by the simulator
//! directly, with sim time as its clock.

use crate::action::Action;
use crate::geometry::Pose2D;
use crate::preprocess::Observation;
use crate::safety::{CorridorLabels, SafetyEvent, SafetyLayer, ValidSafetyConfig};
use crate::sensors::{LaserScan, Odometry, RgbFrame};
use crate::sim::{GroundTruth, Simulator};

/// Laser period: the control loop ticks once per scan (40 Hz, section 5).
pub const TICK: f64 = 1.0 / 40.0;
/// [`TICK`] in nanoseconds, exact: the stamps of a recording are multiples of it.
pub const TICK_NS: u64 = 25_000_000;
/// Learning frames are taken every 4th tick: 10 Hz (section 5's downsampling).
pub const FRAME_EVERY: u32 = 4;
/// A move (with its reverse) is abandoned after this much sim time.
const MAX_MOVE_TIME: f64 = 120.0;

/// How one move ended.
#[derive(Debug, Clone, PartialEq)]
pub struct MoveOutcome {
    /// The move ended in a bump (label y = 0).
    pub bumped: bool,
    /// Frames taken at 10 Hz while the move ran (not during the reverse), each with the
    /// laser's verdict on L, S, R from the scan of its tick (what safety_node publishes).
    pub frames: Vec<(Observation, Option<CorridorLabels>)>,
    /// The reverse after a bump did not reach the last safe pose within tolerance.
    pub reverse_failed: bool,
    /// The move did not finish (timeout, or the layer refused it).
    pub aborted: bool,
    /// Robot pose when everything stopped (the safe pose after a reverse).
    pub pose: Pose2D,
}

/// The sensor data of a 10 Hz frame tick, as the nodes would have published it.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameRecord {
    /// The scan the safety layer was fed after the tick.
    pub scan: LaserScan,
    /// The odometry it was fed.
    pub odometry: Odometry,
    /// The 128x96 camera frame. When `learned` it is the frame whose preprocessing is the
    /// observation the loop was given (same noise seed), else a frame from the camera
    /// topic's own noise stream.
    pub frame: RgbFrame,
    /// Whether the frame was handed to the navigation loop.
    pub learned: bool,
    /// The laser's verdict from `scan`, given to the loop with a learned frame.
    pub labels: Option<CorridorLabels>,
    /// The simulator's ground truth (contacts, clearance, true pose), for verification.
    pub truth: GroundTruth,
}

/// One tick of the run, kept when [`SimDriver::keep_ticks`] is on (ticks with neither a
/// frame nor an event are not kept).
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// 40 Hz ticks since the driver started; sim time is `tick * TICK`.
    pub tick: u64,
    /// The frame tick's sensor data (every [`FRAME_EVERY`] ticks).
    pub frame: Option<FrameRecord>,
    /// The safety events read after this tick, after the frame.
    pub events: Vec<SafetyEvent>,
}

/// The simulator and the safety layer, stepped together.
#[derive(Debug, Clone)]
pub struct SimDriver {
    /// The world.
    pub sim: Simulator,
    /// The safety layer in charge of cmd_vel.
    pub safety: SafetyLayer,
    ticks: u64,
    min_clearance: f64,
    /// The last scan fed to the layer, kept only while ticks are kept.
    last_scan: Option<LaserScan>,
    /// Ticks since [`SimDriver::take_ticks`], when kept.
    log: Option<Vec<TickRecord>>,
}

impl SimDriver {
    /// Couples a simulator with a safety layer and feeds it a first scan and odometry.
    pub fn new(sim: Simulator, safety: ValidSafetyConfig) -> Self {
        let mut d = SimDriver {
            sim,
            safety: SafetyLayer::new(safety),
            ticks: 0,
            min_clearance: f64::INFINITY,
            last_scan: None,
            log: None,
        };
        d.sense();
        d
    }

    /// Keeps (`on`) a [`TickRecord`] of every tick with a frame or an event from now on,
    /// for a recording, or stops keeping them. A frame the loop does not use is rendered
    /// from the camera topic's own noise stream, so keeping ticks leaves the run unchanged.
    pub fn keep_ticks(&mut self, on: bool) {
        if on {
            self.log.get_or_insert_with(Vec::new);
            self.last_scan.get_or_insert_with(LaserScan::default);
        } else {
            self.log = None;
            self.last_scan = None;
        }
    }

    /// The frame ticks kept since the last call (empty when not kept).
    pub fn take_ticks(&mut self) -> Vec<TickRecord> {
        self.log.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Sim time of the last tick, in nanoseconds: exact multiples of [`TICK`], for stamps.
    pub fn time_ns(&self) -> u64 {
        self.ticks * TICK_NS
    }

    /// The learning frame of a frame tick if the loop wants one (`learned`), and the
    /// tick's record with `events` when ticks are kept.
    fn frame(
        &mut self,
        learned: bool,
        events: Vec<SafetyEvent>,
    ) -> Option<(Observation, Option<CorridorLabels>)> {
        let mut obs = None;
        let mut frame = None;
        let labels = if learned {
            self.safety.detector().corridor()
        } else {
            None
        };
        if learned {
            let seed = self.sim.next_observation_seed();
            obs = Some((self.sim.render_observation_seeded(seed), labels));
            if self.log.is_some() {
                frame = Some(self.sim.render_learning_rgb(seed));
            }
        }
        if self.log.is_some() {
            let frame = frame.unwrap_or_else(|| {
                let (w, h) = (
                    crate::preprocess::INPUT_WIDTH,
                    crate::preprocess::RESIZED_HEIGHT,
                );
                self.sim.render_rgb(w, h)
            });
            let rec = FrameRecord {
                scan: self.last_scan.clone().unwrap_or_default(),
                odometry: self.sim.odometry(),
                frame,
                learned,
                labels,
                truth: self.sim.ground_truth(),
            };
            self.keep(Some(rec), events);
        }
        obs
    }

    /// Keeps a tick's record, when ticks are kept and it holds something.
    fn keep(&mut self, frame: Option<FrameRecord>, events: Vec<SafetyEvent>) {
        let tick = self.ticks;
        if let Some(log) = self.log.as_mut() {
            if frame.is_some() || !events.is_empty() {
                log.push(TickRecord {
                    tick,
                    frame,
                    events,
                });
            }
        }
    }

    /// Feeds the current scan and odometry to the safety layer. A stop the scan asks
    /// for takes effect at once: the layer's next command is zero.
    fn sense(&mut self) {
        let scan = self.sim.laser_scan();
        // A rejected scan is counted in the layer's diagnostics; nothing else to do here.
        let _ = self.safety.on_scan(&scan);
        self.safety.on_odometry(&self.sim.odometry());
        if let Some(s) = self.last_scan.as_mut() {
            *s = scan;
        }
    }

    /// One 40 Hz control step: command from the safety layer, integrate, sense. Returns
    /// whether a 10 Hz frame is due.
    fn tick(&mut self) -> bool {
        let cmd = self.safety.tick(self.sim.time());
        self.sim.step(cmd, TICK);
        self.ticks += 1;
        self.min_clearance = self.min_clearance.min(self.sim.clearance());
        self.sense();
        self.ticks % FRAME_EVERY as u64 == 0
    }

    /// The smallest ground-truth clearance between the robot and any obstacle seen after
    /// any tick so far, metres (verification only: the robot never sees it).
    pub fn min_clearance(&self) -> f64 {
        self.min_clearance
    }

    /// Stands still for `n` frames (at 10 Hz) and returns them with the laser's verdict
    /// at each: the images a decision is made from at a pose reached by a reverse.
    pub fn capture_still(&mut self, n: usize) -> Vec<(Observation, Option<CorridorLabels>)> {
        let mut frames = Vec::with_capacity(n);
        while frames.len() < n {
            if self.tick() {
                frames.extend(self.frame(true, Vec::new()));
            }
        }
        frames
    }

    /// Executes one move: until it completes, or bumps and the reverse ends.
    pub fn execute(&mut self, action: Action) -> MoveOutcome {
        let started = self.safety.start_move(action).is_ok();
        self.run_to_end(started)
    }

    /// A recovery turn in place by `angle` (see [`SafetyLayer::start_recovery_turn`]).
    pub fn recover(&mut self, angle: f64) -> MoveOutcome {
        let started = self.safety.start_recovery_turn(angle).is_ok();
        self.run_to_end(started)
    }

    fn run_to_end(&mut self, started: bool) -> MoveOutcome {
        let mut out = MoveOutcome {
            bumped: false,
            frames: Vec::new(),
            reverse_failed: false,
            aborted: false,
            pose: self.sim.pose(),
        };
        if !started {
            out.aborted = true;
            return out;
        }
        let t_end = self.sim.time() + MAX_MOVE_TIME;
        let mut moving = true;
        loop {
            let frame_due = self.tick();
            // The frame is taken before the tick's events are read, as a node's frame
            // arrives before the status that follows it.
            let events = self.safety.take_events();
            let kept = if self.log.is_some() {
                events.clone()
            } else {
                Vec::new()
            };
            if frame_due {
                out.frames.extend(self.frame(moving, kept));
            } else {
                self.keep(None, kept);
            }
            let mut done = false;
            for ev in events {
                match ev {
                    SafetyEvent::MoveCompleted { .. } => done = true,
                    SafetyEvent::Bumped(_) => {
                        out.bumped = true;
                        moving = false;
                    }
                    SafetyEvent::ReverseFinished { .. } => done = true,
                    SafetyEvent::ReverseFailed { .. } => {
                        out.reverse_failed = true;
                        done = true;
                    }
                    SafetyEvent::MoveTimedOut { .. } | SafetyEvent::MoveCancelled { .. } => {
                        out.aborted = true;
                        done = true;
                    }
                    _ => {}
                }
            }
            if done || self.sim.time() > t_end {
                out.aborted |= !done;
                break;
            }
        }
        // Let the robot settle so the next move starts from rest.
        out.pose = self.sim.pose();
        out
    }
}
