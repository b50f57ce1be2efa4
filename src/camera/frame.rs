//! Captured frames, their validation, and the counters the diagnostics publish.

use crate::preprocess::{preprocess, Observation, PixelFormat, PreprocessError};
use crate::sensors::RgbFrame;

/// The encoding of every [`Frame`]: OpenCV's native order, and camera/image_raw's encoding,
/// so no conversion happens between capture and publication.
pub const ENCODING: &str = "bgr8";

/// Bytes per pixel of a [`Frame`].
pub const CHANNELS: usize = 3;

/// A frame as a backend hands it over, before validation: row `y` starts at `y * step`.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RawFrame {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Bytes per row (at least width x 3; more when rows are padded).
    pub step: usize,
    /// The pixels, B G R.
    pub data: Vec<u8>,
}

/// A validated frame, as published on camera/image_raw (sensor_msgs/Image, bgr8).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Frames returned before this one since the driver started (header.seq in ROS 1).
    pub seq: u64,
    /// Host time the frame was read, seconds since the UNIX epoch.
    pub stamp: f64,
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// width x height x 3 bytes, B G R, rows packed (step = width x 3).
    pub data: Vec<u8>,
}

impl Frame {
    /// Bytes per row (sensor_msgs/Image step): rows are always packed.
    pub fn step(&self) -> usize {
        self.width * CHANNELS
    }

    /// The learning pipeline's input, through the one shared [`preprocess`] (BGR path).
    pub fn observation(&self) -> Result<Observation, PreprocessError> {
        preprocess(&self.data, self.width, self.height, PixelFormat::Bgr8)
    }

    /// The frame in R G B order, as the simulator and recorded data carry it.
    pub fn to_rgb(&self) -> RgbFrame {
        RgbFrame {
            stamp: self.stamp,
            width: self.width,
            height: self.height,
            data: self
                .data
                .chunks_exact(3)
                .flat_map(|p| [p[2], p[1], p[0]])
                .collect(),
        }
    }
}

/// Why a raw frame was not published.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CameraFrameError {
    /// Width or height is zero (an empty Mat: the backend delivered nothing).
    #[error("empty frame {width}x{height}")]
    Empty {
        /// Width.
        width: usize,
        /// Height.
        height: usize,
    },
    /// The row stride is shorter than a row of pixels.
    #[error("step {step} is less than width {width} x 3")]
    BadStep {
        /// Bytes per row claimed.
        step: usize,
        /// Width.
        width: usize,
    },
    /// The buffer is shorter than height rows of step bytes (a truncated transfer).
    #[error("short frame: {got} bytes, {expected} needed for {width}x{height} step {step}")]
    Short {
        /// Bytes received.
        got: usize,
        /// Bytes needed: step x (height - 1) + width x 3.
        expected: usize,
        /// Width.
        width: usize,
        /// Height.
        height: usize,
        /// Bytes per row.
        step: usize,
    },
    /// The size differs from the first frame since the device was opened.
    #[error("frame is {got_w}x{got_h}, the stream is {want_w}x{want_h}")]
    SizeChanged {
        /// Width received.
        got_w: usize,
        /// Height received.
        got_h: usize,
        /// The stream's width.
        want_w: usize,
        /// The stream's height.
        want_h: usize,
    },
}

/// Checks a raw frame against its own width, height and step, and against the stream's
/// size when known; returns the pixels packed (padding dropped).
pub fn validate_frame(
    raw: RawFrame,
    stream: Option<(usize, usize)>,
) -> Result<Vec<u8>, CameraFrameError> {
    let RawFrame {
        width,
        height,
        step,
        mut data,
    } = raw;
    if width == 0 || height == 0 {
        return Err(CameraFrameError::Empty { width, height });
    }
    let row = width * CHANNELS;
    if step < row {
        return Err(CameraFrameError::BadStep { step, width });
    }
    // The last row need not carry its padding.
    let expected = step * (height - 1) + row;
    if data.len() < expected {
        return Err(CameraFrameError::Short {
            got: data.len(),
            expected,
            width,
            height,
            step,
        });
    }
    if let Some((want_w, want_h)) = stream {
        if (want_w, want_h) != (width, height) {
            return Err(CameraFrameError::SizeChanged {
                got_w: width,
                got_h: height,
                want_w,
                want_h,
            });
        }
    }
    if step == row {
        data.truncate(row * height);
        return Ok(data);
    }
    Ok(data
        .chunks(step)
        .take(height)
        .flat_map(|r| &r[..row])
        .copied()
        .collect())
}

/// Counters and state of a [`super::CameraDriver`], for /diagnostics.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameStats {
    /// Frames returned (published).
    pub frames: u64,
    /// Reads that returned no frame while the device was open (grab or retrieve failed).
    pub dropped: u64,
    /// Frames rejected by [`validate_frame`] (short, empty, bad step, size changed).
    pub invalid: u64,
    /// Successful opens, the first included.
    pub opens: u64,
    /// Failed open attempts.
    pub open_failures: u64,
    /// Times an open device was given up as lost (error limit reached or read error).
    pub lost: u64,
    /// The last error, for humans.
    pub last_error: Option<String>,
}
