//! The camera: capture library for the robot's Point Grey Firefly MV (640x480 at 30 Hz,
//! paper section 5) and any camera OpenCV opens, with no ROS in it.
//!
//! - [`config`]: parameters named as cv_camera's, validated once.
//! - [`info`]: sensor_msgs/CameraInfo and the camera_info YAML format.
//! - [`frame`]: frames (bgr8, as camera/image_raw), validation, counters.
//! - [`driver`]: the reopening state machine the node pumps.
//! - `capture` (feature `camera`): the OpenCV source: device index, `/dev/videoN`,
//!   IIDC/DC1394, video files and image sequences.
//!
//! Everything but `capture` is pure Rust and builds without OpenCV.

pub mod config;
pub mod driver;
pub mod frame;
pub mod info;

#[cfg(feature = "camera")]
pub mod capture;

#[cfg(feature = "camera")]
pub use capture::{Capture, CaptureOpener};
pub use config::{Backend, CameraConfig, CameraConfigError, Source, ValidCameraConfig};
pub use driver::{CameraDriver, DriverState, FrameSource, Opener, ReadOutcome};
pub use frame::{validate_frame, CameraFrameError, Frame, FrameStats, RawFrame, ENCODING};
pub use info::{CameraInfo, CameraInfoError};
