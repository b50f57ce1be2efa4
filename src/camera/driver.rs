//! The camera driver: a state machine the node pumps with [`CameraDriver::next_frame`].
//!
//! It never panics and never gives up on a device: a camera that is missing at start, or
//! stops delivering (unplugged, `error_limit` failed reads in a row), is closed and
//! reopened with exponential backoff, without a restart of the caller (cv_camera exits
//! instead). Dropped and malformed frames are counted in [`FrameStats`] and never
//! returned. Playback sources (files, image sequences) end instead of being reopened.
//!
//! The driver knows no backend: an [`Opener`] makes [`FrameSource`]s. OpenCV's is
//! `camera::Capture` (feature `camera`, so not linked here); tests use scripted ones.
//!
//! A node's loop (with `CameraDriver::open_config(&cfg)` under feature `camera`):
//!
//! ```
//! use radae_nav::checked::Validate;
//! use radae_nav::camera::{CameraConfig, CameraDriver, FrameSource, Opener};
//! use std::time::Duration;
//!
//! struct Unplugged; // an opener whose camera is never there
//! impl Opener for Unplugged {
//!     fn open(&mut self) -> Result<Box<dyn FrameSource>, String> {
//!         Err("cannot open device /dev/video0 (v4l2): no such device".into())
//!     }
//!     fn describe(&self) -> String {
//!         "device /dev/video0 (v4l2)".into()
//!     }
//! }
//!
//! let cfg = CameraConfig::default().validate().unwrap();
//! let mut driver = CameraDriver::new(&cfg, Box::new(Unplugged));
//! for _ in 0..3 {
//!     match driver.next_frame(Duration::from_millis(50)) {
//!         Some(_frame) => { /* publish _frame.data as bgr8 on camera/image_raw */ }
//!         None => { /* publish driver.stats() on /diagnostics; keep pumping */ }
//!     }
//! }
//! assert!(driver.stats().open_failures >= 1);
//! assert!(driver.stats().last_error.as_deref().unwrap().contains("no such device"));
//! ```

use super::config::ValidCameraConfig;
use super::frame::{validate_frame, Frame, FrameStats, RawFrame};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// What one read of a source gave.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ReadOutcome {
    /// A frame, still to be validated.
    Frame(RawFrame),
    /// No frame this time, the device still open (a grab timeout, a dropped frame).
    NoFrame(String),
    /// A playback source has no more frames.
    End,
    /// The device is gone (unplugged, I/O error): close it and reopen.
    Lost(String),
}

/// An open camera or playback source.
pub trait FrameSource: Send {
    /// Reads the next frame, blocking at most as long as the backend's own timeout.
    fn read(&mut self) -> ReadOutcome;
    /// What is open, for diagnostics ("v4l2 /dev/video0 640x480 at 30 Hz").
    fn describe(&self) -> String;
}

/// Opens the configured source; called again after every failure or loss.
pub trait Opener: Send {
    /// Opens the source, or says clearly why not.
    fn open(&mut self) -> Result<Box<dyn FrameSource>, String>;
    /// The source this opens ("device /dev/video0 (v4l2)").
    fn describe(&self) -> String;
}

/// Where the driver is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriverState {
    /// No source open; the next open attempt is due after the backoff.
    Closed,
    /// A source is open and read.
    Open,
    /// A playback source ended; [`CameraDriver::next_frame`] returns `None` at once.
    Ended,
}

/// The camera driver (see the module documentation).
pub struct CameraDriver {
    opener: Box<dyn Opener>,
    source: Option<Box<dyn FrameSource>>,
    state: DriverState,
    period: Duration,
    next_due: Option<Instant>,
    error_limit: u32,
    failures_in_a_row: u32,
    backoff_min: Duration,
    backoff_max: Duration,
    backoff: Duration,
    next_attempt: Instant,
    stream_size: Option<(usize, usize)>,
    stats: FrameStats,
}

impl CameraDriver {
    /// A driver for `cfg` over `opener`. Nothing is opened until the first
    /// [`CameraDriver::next_frame`].
    pub fn new(cfg: &ValidCameraConfig, opener: Box<dyn Opener>) -> Self {
        CameraDriver {
            opener,
            source: None,
            state: DriverState::Closed,
            period: cfg.period(),
            next_due: None,
            error_limit: cfg.error_limit,
            failures_in_a_row: 0,
            backoff_min: cfg.reconnect_backoff_min,
            backoff_max: cfg.reconnect_backoff_max,
            backoff: cfg.reconnect_backoff_min,
            next_attempt: Instant::now(),
            stream_size: None,
            stats: FrameStats::default(),
        }
    }

    /// The next valid frame, waiting at most about `max_wait` (a blocking backend read can
    /// overrun it by the backend's own timeout). `None`: no frame in time (camera absent,
    /// being reopened, or frames dropped), or playback ended (see [`CameraDriver::state`]).
    /// Frames come at most at `rate` Hz.
    pub fn next_frame(&mut self, max_wait: Duration) -> Option<Frame> {
        let deadline = Instant::now() + max_wait;
        loop {
            if self.state == DriverState::Ended {
                return None;
            }
            let now = Instant::now();
            if self.source.is_none() {
                if now < self.next_attempt {
                    if self.next_attempt >= deadline {
                        sleep_until(deadline);
                        return None;
                    }
                    sleep_until(self.next_attempt);
                }
                self.try_open();
            } else {
                if let Some(due) = self.next_due.filter(|&d| d > now) {
                    if due > deadline {
                        sleep_until(deadline);
                        return None;
                    }
                    sleep_until(due);
                }
                if let Some(frame) = self.read_one() {
                    return Some(frame);
                }
            }
            if Instant::now() >= deadline {
                return None;
            }
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> &FrameStats {
        &self.stats
    }

    /// Where the driver is.
    pub fn state(&self) -> DriverState {
        self.state
    }

    /// What the driver opens, and what is open now if anything.
    pub fn describe(&self) -> String {
        match &self.source {
            Some(s) => s.describe(),
            None => self.opener.describe(),
        }
    }

    /// Width and height of the open stream, once a frame has been read.
    pub fn stream_size(&self) -> Option<(usize, usize)> {
        self.stream_size
    }

    /// Closes the source; the next [`CameraDriver::next_frame`] opens it again (a playback
    /// source restarts from its first frame).
    pub fn close(&mut self) {
        self.source = None;
        self.state = DriverState::Closed;
        self.next_attempt = Instant::now();
        self.backoff = self.backoff_min;
        self.stream_size = None;
    }

    fn try_open(&mut self) {
        match self.opener.open() {
            Ok(src) => {
                self.source = Some(src);
                self.state = DriverState::Open;
                self.stats.opens += 1;
                self.failures_in_a_row = 0;
                self.backoff = self.backoff_min;
                // A reopened device may come back with another size.
                self.stream_size = None;
            }
            Err(why) => {
                self.stats.open_failures += 1;
                self.stats.last_error = Some(why);
                self.next_attempt = Instant::now() + self.backoff;
                self.backoff = (self.backoff * 2).min(self.backoff_max);
            }
        }
    }

    fn lose(&mut self, why: String) {
        self.stats.lost += 1;
        self.stats.last_error = Some(why);
        self.source = None;
        self.state = DriverState::Closed;
        // Retry soon: a USB reset or a brief unplug usually clears on reopening.
        self.backoff = self.backoff_min;
        self.next_attempt = Instant::now() + self.backoff;
        self.backoff = (self.backoff * 2).min(self.backoff_max);
    }

    /// One read: a frame to return, or `None` after counting what went wrong.
    fn read_one(&mut self) -> Option<Frame> {
        let outcome = self.source.as_mut()?.read();
        let failure = match outcome {
            ReadOutcome::Frame(raw) => {
                let (w, h) = (raw.width, raw.height);
                match validate_frame(raw, self.stream_size) {
                    Ok(data) => return Some(self.accept(w, h, data)),
                    Err(e) => {
                        self.stats.invalid += 1;
                        e.to_string()
                    }
                }
            }
            ReadOutcome::NoFrame(why) => {
                self.stats.dropped += 1;
                why
            }
            ReadOutcome::End => {
                self.source = None;
                self.state = DriverState::Ended;
                return None;
            }
            ReadOutcome::Lost(why) => {
                self.lose(format!("{}: {why}", self.opener.describe()));
                return None;
            }
        };
        self.failures_in_a_row += 1;
        if self.failures_in_a_row >= self.error_limit {
            self.lose(format!(
                "{}: {} failed reads in a row, last: {failure}; reopening",
                self.opener.describe(),
                self.failures_in_a_row
            ));
        } else {
            self.stats.last_error = Some(failure);
        }
        None
    }

    fn accept(&mut self, width: usize, height: usize, data: Vec<u8>) -> Frame {
        let now = Instant::now();
        self.failures_in_a_row = 0;
        self.stream_size = Some((width, height));
        self.next_due = Some(match self.next_due {
            // Keep the schedule, but never owe more than one frame after a slow read.
            Some(d) => (d + self.period).max(now),
            None => now + self.period,
        });
        let stamp = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let frame = Frame {
            seq: self.stats.frames,
            stamp,
            width,
            height,
            data,
        };
        self.stats.frames += 1;
        frame
    }
}

fn sleep_until(t: Instant) {
    let now = Instant::now();
    if t > now {
        std::thread::sleep(t - now);
    }
}
