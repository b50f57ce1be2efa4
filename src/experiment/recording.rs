//! An MCAP recording of one experiment run (`radae-nav experiment --record MODEL:SEED`): a
//! rosbag2 bag directory (metadata.yaml + one .mcap) holding what the nodes would have
//! published on the same run, under the same topic names, in the form Foxglove and the ROS 2
//! bag tools read (checked with PyPI `rosbags` and `mcap`); `radae-nav replay` opens it like
//! a bag of the robot.
//!
//! | topic | type | rate |
//! |---|---|---|
//! | `/camera/image_raw` | sensor_msgs/Image, 128x96 rgb8 | 10 Hz |
//! | `/camera/camera_info` | sensor_msgs/CameraInfo | 10 Hz |
//! | `/scan` | sensor_msgs/LaserScan, 1081 beams | 10 Hz |
//! | `/odom` | nav_msgs/Odometry | 10 Hz |
//! | `/tf`, `/tf_static` | tf2_msgs/TFMessage: odom -> base_link; base_link -> laser, camera | 10 Hz, once |
//! | `/radae/move_labels` | radae_nav/MoveLabels (the laser's verdict on L, S, R: with each learning frame, and the one at each decision) | 10 Hz and per decision |
//! | `/radae/action` | radae_nav/NavAction (the move and eq. 5's p_k) | per move |
//! | `/radae/move_command` | radae_nav/MoveCommand (moves and recovery turns) | per move |
//! | `/radae/move_status` | radae_nav/MoveStatus | per event |
//! | `/radae/bump` | radae_nav/BumpEvent | per bump |
//! | `/radae/episode` | radae_nav/EpisodeResult (outcome, running L_NW / L_W) | per episode |
//! | `/diagnostics` | diagnostic_msgs/DiagnosticArray: sim_node's ground truth (contacts, clearance, true pose) | 1 Hz |
//!
//! Sensors are recorded at the learning rate (10 Hz), not the laser's 40 Hz: 2.3-2.7 MB per
//! episode, 1.2 GB for 500. The frames are the learning path's 128x96 frames: those the
//! learner was given preprocess to exactly its observations (same noise seed), so a replay
//! of the bag with the same model and seed repeats the run's probabilities. Stamps are sim
//! time, exact multiples of the 25 ms control tick.
//!
//! The bag is written under `OUT/.partial/` and moved into place when finished, so a
//! crashed run never leaves a half bag under the final name.

use super::driver::{TickRecord, TICK_NS};
use crate::bag::rosbag2::{BagWriter, OfferedQos, TopicInfo};
use crate::bag::BagError;
use crate::geometry::Pose2D;
use crate::nav::metrics::WindowMetrics;
use crate::nav::{Decision, EpisodeRecord};
use crate::ros::msg::builtin_interfaces::Time;
use crate::ros::msg::radae_nav::{
    BumpEvent, EpisodeResult, MoveCommand, MoveLabels, MoveStatus, NavAction,
};
use crate::ros::msg::{diagnostic_msgs, nav_msgs, sensor_msgs, tf2_msgs, to_cdr};
use crate::ros::nav::{
    episode_result, event_messages, ground_truth_diagnostics, nav_action, BASE_FRAME,
};
use crate::ros::{convert, Message};
use crate::sim::Simulator;
use std::path::{Path, PathBuf};

/// Offsets within one tick, so that every message has a distinct stamp in the order the
/// nodes would publish: sensors, then the tick's events, then the episode's result, then
/// the next decision.
const EVENT_NS: u64 = 1_000;
const RESULT_NS: u64 = 2_000;
const DECISION_NS: u64 = 3_000;
/// Ground truth on /diagnostics once a second (40 ticks), as sim_node publishes it.
const TRUTH_EVERY: u64 = 40;

struct Channels {
    image: u16,
    info: u16,
    scan: u16,
    odom: u16,
    tf: u16,
    tf_static: u16,
    labels: u16,
    action: u16,
    command: u16,
    status: u16,
    bump: u16,
    episode: u16,
    diagnostics: u16,
}

fn topic<M: Message>(name: &str, durability: &'static str) -> TopicInfo {
    TopicInfo::of::<M>(
        name,
        OfferedQos {
            durability,
            ..OfferedQos::default()
        },
    )
}

/// Writes one run's bag (see the module documentation).
pub struct RunRecorder {
    bag: BagWriter,
    ch: Channels,
    work: PathBuf,
    dest: PathBuf,
    hfov: f64,
    /// The move in progress: (episode, MOVE_*), for the statuses of its events.
    current: (u32, u8),
}

impl RunRecorder {
    /// Starts the bag that will be `dest` (a directory, replaced when the recording
    /// finishes), with the static transforms of `sim`'s robot.
    pub fn create(dest: &Path, sim: &Simulator) -> Result<RunRecorder, BagError> {
        let name = dest
            .file_name()
            .ok_or_else(|| BagError::Format(format!("{}: not a directory name", dest.display())))?;
        let parent = dest.parent().unwrap_or(Path::new("."));
        let work = parent.join(".partial").join(name);
        if work.exists() {
            std::fs::remove_dir_all(&work).map_err(|e| BagError::io(&work, e))?;
        }
        let mut bag = BagWriter::create(&work)?;
        let ch = Channels {
            image: bag.add_topic(topic::<sensor_msgs::Image>("/camera/image_raw", "volatile"))?,
            info: bag.add_topic(topic::<sensor_msgs::CameraInfo>(
                "/camera/camera_info",
                "volatile",
            ))?,
            scan: bag.add_topic(topic::<sensor_msgs::LaserScan>("/scan", "volatile"))?,
            odom: bag.add_topic(topic::<nav_msgs::Odometry>("/odom", "volatile"))?,
            tf: bag.add_topic(topic::<tf2_msgs::TFMessage>("/tf", "volatile"))?,
            tf_static: bag.add_topic(topic::<tf2_msgs::TFMessage>(
                "/tf_static",
                "transient_local",
            ))?,
            labels: bag.add_topic(topic::<MoveLabels>("/radae/move_labels", "volatile"))?,
            action: bag.add_topic(topic::<NavAction>("/radae/action", "volatile"))?,
            command: bag.add_topic(topic::<MoveCommand>("/radae/move_command", "volatile"))?,
            status: bag.add_topic(topic::<MoveStatus>("/radae/move_status", "volatile"))?,
            bump: bag.add_topic(topic::<BumpEvent>("/radae/bump", "volatile"))?,
            episode: bag.add_topic(topic::<EpisodeResult>("/radae/episode", "volatile"))?,
            diagnostics: bag.add_topic(topic::<diagnostic_msgs::DiagnosticArray>(
                "/diagnostics",
                "volatile",
            ))?,
        };
        let mut r = RunRecorder {
            bag,
            ch,
            work,
            dest: dest.to_path_buf(),
            hfov: sim.config().camera.hfov_deg.to_radians(),
            current: (0, NavAction::MOVE_STRAIGHT),
        };
        let t0 = Time::from_secs(0.0);
        let mounts = tf2_msgs::TFMessage {
            transforms: vec![
                convert::transform(
                    t0,
                    BASE_FRAME,
                    "laser",
                    &Pose2D::new(sim.config().laser.mount_x, 0.0, 0.0),
                ),
                convert::transform(
                    t0,
                    BASE_FRAME,
                    "camera",
                    &Pose2D::new(sim.config().camera.mount_x, 0.0, 0.0),
                ),
            ],
        };
        r.put(r.ch.tf_static, 0, &mounts)?;
        Ok(r)
    }

    fn put<M: serde::Serialize>(&mut self, ch: u16, t_ns: u64, m: &M) -> Result<(), BagError> {
        let data = to_cdr(m).map_err(BagError::Format)?;
        self.bag.write(ch, t_ns, t_ns, &data)
    }

    /// The ticks a move, a reverse or a wait gave ([`super::driver::SimDriver::take_ticks`]).
    pub fn ticks(&mut self, ticks: &[TickRecord]) -> Result<(), BagError> {
        for t in ticks {
            let ns = t.tick * TICK_NS;
            let stamp = Time::from_nanos(ns as i64);
            if let Some(f) = &t.frame {
                let mut scan = convert::laser_scan_to_msg(&f.scan, "laser");
                scan.header.stamp = stamp;
                self.put(self.ch.scan, ns, &scan)?;
                let mut odom = convert::odometry_to_msg(&f.odometry, "odom", BASE_FRAME);
                odom.header.stamp = stamp;
                self.put(self.ch.odom, ns, &odom)?;
                let tf = tf2_msgs::TFMessage {
                    transforms: vec![convert::transform(
                        stamp,
                        "odom",
                        BASE_FRAME,
                        &f.odometry.pose,
                    )],
                };
                self.put(self.ch.tf, ns, &tf)?;
                // The verdict the loop saw this frame with, before the frame (a replay
                // pairs each image with the latest labels, as radae_node does).
                if let Some(c) = &f.labels {
                    let mut l = crate::ros::nav::move_labels(c);
                    l.header.stamp = stamp;
                    self.put(self.ch.labels, ns, &l)?;
                }
                let mut img = convert::image_to_msg(&f.frame, "camera");
                img.header.stamp = stamp;
                self.put(self.ch.image, ns, &img)?;
                let (w, h) = (f.frame.width as u32, f.frame.height as u32);
                let info = convert::camera_info(stamp, "camera", w, h, self.hfov);
                self.put(self.ch.info, ns, &info)?;
                if t.tick % TRUTH_EVERY == 0 {
                    let d = ground_truth_diagnostics("/sim_node", stamp, &f.truth);
                    self.put(self.ch.diagnostics, ns, &d)?;
                }
            }
            let (episode, mv) = self.current;
            let at = Time::from_nanos((ns + EVENT_NS) as i64);
            for ev in &t.events {
                let m = event_messages(ev, episode, mv, at);
                if let Some(b) = m.bump {
                    self.put(self.ch.bump, ns + EVENT_NS, &b)?;
                }
                if let Some(s) = m.status {
                    self.put(self.ch.status, ns + EVENT_NS, &s)?;
                }
            }
        }
        Ok(())
    }

    /// Decision `d` of `episode`, made at sim time `t_ns` with the laser's verdict
    /// `labels` at hand: its MoveLabels, NavAction and MoveCommand.
    pub fn decision(
        &mut self,
        t_ns: u64,
        episode: u32,
        d: &Decision,
        labels: Option<&crate::safety::CorridorLabels>,
    ) -> Result<(), BagError> {
        let ns = t_ns + DECISION_NS;
        let stamp = Time::from_nanos(ns as i64);
        if let Some(c) = labels {
            // Stamped with the log time, as every message of the bag (its scan's time is
            // the /scan message's).
            let mut l = crate::ros::nav::move_labels(c);
            l.header.stamp = stamp;
            self.put(self.ch.labels, ns, &l)?;
        }
        let a = nav_action(stamp, episode, d);
        self.current = (episode, a.r#move);
        self.put(self.ch.action, ns, &a)?;
        self.command(ns, episode, a.r#move)
    }

    /// The recovery turn asked for at `t_ns`, before `episode` (as radae_node numbers it).
    pub fn recovery(&mut self, t_ns: u64, episode: u32) -> Result<(), BagError> {
        self.current = (episode, MoveCommand::MOVE_RECOVERY);
        self.command(t_ns + DECISION_NS, episode, MoveCommand::MOVE_RECOVERY)
    }

    fn command(&mut self, ns: u64, episode: u32, mv: u8) -> Result<(), BagError> {
        let c = MoveCommand {
            header: convert::header(Time::from_nanos(ns as i64), BASE_FRAME),
            episode,
            r#move: mv,
        };
        self.put(self.ch.command, ns, &c)
    }

    /// The result of episode `rec`, trained at `t_ns`.
    pub fn episode(
        &mut self,
        t_ns: u64,
        rec: &EpisodeRecord,
        last_window: Option<&WindowMetrics>,
        train_ms: f64,
        predict_ms: f64,
    ) -> Result<(), BagError> {
        let ns = t_ns + RESULT_NS;
        let m = episode_result(
            Time::from_nanos(ns as i64),
            rec,
            last_window,
            train_ms,
            predict_ms,
        );
        self.put(self.ch.episode, ns, &m)
    }

    /// Finishes the bag and moves it to its place (replacing an older one); returns it.
    pub fn finish(self) -> Result<PathBuf, BagError> {
        let RunRecorder {
            bag, work, dest, ..
        } = self;
        bag.finish()?;
        if dest.exists() {
            std::fs::remove_dir_all(&dest).map_err(|e| BagError::io(&dest, e))?;
        }
        // The MCAP file is named after the directory (rosbag2's form), which keeps its name.
        std::fs::rename(&work, &dest).map_err(|e| BagError::io(&dest, e))?;
        if let Some(p) = work.parent() {
            // Only removes `.partial` when no other recording is under way in it.
            let _ = std::fs::remove_dir(p);
        }
        Ok(dest)
    }
}
