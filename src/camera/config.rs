//! Camera parameters, named as cv_camera's where the meaning is the same, and validated once.

use super::info::{CameraInfo, CameraInfoError};
use crate::checked::Validate;
use std::fmt;
use std::path::PathBuf;
use std::time::Duration;

/// Which OpenCV capture backend opens the source (cv::VideoCaptureAPIs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// Let the source decide: V4L2 for `/dev/video*` paths, CAP_IMAGES for `%`-patterns,
    /// OpenCV's CAP_ANY otherwise (it probes backends, 60-90 ms without a camera).
    #[default]
    Auto,
    /// Video4Linux2 (USB UVC cameras, `/dev/videoN`).
    V4l2,
    /// IIDC over libdc1394 (CAP_DC1394 = CAP_FIREWIRE): the Point Grey Firefly MV.
    Dc1394,
    /// FFmpeg (video files, network streams).
    Ffmpeg,
    /// GStreamer (pipelines, files).
    Gstreamer,
    /// Image sequences (`frames/%04d.png`).
    Images,
}

impl Backend {
    /// Parses a backend name: `auto`, `v4l2`, `dc1394` (or `firewire`, `iidc`), `ffmpeg`,
    /// `gstreamer`, `images`.
    pub fn parse(name: &str) -> Option<Backend> {
        Some(match name.to_ascii_lowercase().as_str() {
            "" | "auto" | "any" => Backend::Auto,
            "v4l2" | "v4l" => Backend::V4l2,
            "dc1394" | "firewire" | "iidc" => Backend::Dc1394,
            "ffmpeg" => Backend::Ffmpeg,
            "gstreamer" => Backend::Gstreamer,
            "images" => Backend::Images,
            _ => return None,
        })
    }
}

impl fmt::Display for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Backend::Auto => "auto",
            Backend::V4l2 => "v4l2",
            Backend::Dc1394 => "dc1394",
            Backend::Ffmpeg => "ffmpeg",
            Backend::Gstreamer => "gstreamer",
            Backend::Images => "images",
        })
    }
}

/// Camera parameters. The first eight and `rescale_camera_info` are cv_camera's (same
/// names, same meanings, same precedence: `file`, else `device_path`, else `device_id`);
/// the rest are ours.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// Frames per second returned (and asked of devices). cv_camera default 30.
    pub rate: f64,
    /// Device index (V4L2: N of /dev/videoN; DC1394: camera number on the bus).
    pub device_id: i32,
    /// Device file (`/dev/video1`); overrides `device_id` when not empty.
    pub device_path: String,
    /// Video file or image sequence (`frames/%04d.png`); overrides the device when not empty.
    pub file: String,
    /// frame_id of the published images.
    pub frame_id: String,
    /// Width to ask of the device; `None` keeps the backend's default.
    pub image_width: Option<u32>,
    /// Height to ask of the device; `None` keeps the backend's default.
    pub image_height: Option<u32>,
    /// camera_info YAML: `file:///abs/path.yaml` or a plain path; empty = no calibration.
    pub camera_info_url: String,
    /// Name in an empty calibration and in written camera_info files.
    pub camera_name: String,
    /// Rescale a calibration made at another image size to the captured size (cv_camera's
    /// parameter; without it the calibration is published as loaded, size and all).
    pub rescale_camera_info: bool,
    /// Capture backend (cv_camera always uses CAP_ANY).
    pub backend: Backend,
    /// Consecutive failed reads tolerated before the device is closed and reopened.
    pub error_limit: u32,
    /// First reopen delay; doubles on each failed open up to `reconnect_backoff_max`.
    pub reconnect_backoff_min: Duration,
    /// Longest reopen delay (bounds how late a returning camera is noticed).
    pub reconnect_backoff_max: Duration,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            rate: 30.0,
            device_id: 0,
            device_path: String::new(),
            file: String::new(),
            frame_id: "camera".into(),
            image_width: None,
            image_height: None,
            camera_info_url: String::new(),
            camera_name: "camera".into(),
            rescale_camera_info: false,
            backend: Backend::Auto,
            error_limit: 10,
            reconnect_backoff_min: Duration::from_millis(100),
            reconnect_backoff_max: Duration::from_secs(2),
        }
    }
}

/// A parameter that failed validation: its name and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("camera parameter {param}: {reason}")]
pub struct CameraConfigError {
    /// Parameter name, as in [`CameraConfig`].
    pub param: &'static str,
    /// What is wrong with it.
    pub reason: String,
}

/// What a validated configuration opens.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// A device by index.
    Index(i32),
    /// A device file such as `/dev/video0`.
    Device(PathBuf),
    /// A video file or an image-sequence pattern, played back once.
    File(String),
}

impl Source {
    /// True for playback sources, which end instead of being reopened.
    pub fn is_playback(&self) -> bool {
        matches!(self, Source::File(_))
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Index(i) => write!(f, "device index {i}"),
            Source::Device(p) => write!(f, "device {}", p.display()),
            Source::File(p) => write!(f, "file {p}"),
        }
    }
}

/// A [`CameraConfig`] that passed [`Validate::validate`], with its source resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidCameraConfig {
    cfg: CameraConfig,
    source: Source,
    period: Duration,
}

impl std::ops::Deref for ValidCameraConfig {
    type Target = CameraConfig;
    fn deref(&self) -> &CameraConfig {
        &self.cfg
    }
}

impl ValidCameraConfig {
    /// The source to open, after cv_camera's precedence.
    pub fn source(&self) -> &Source {
        &self.source
    }

    /// Time between two returned frames, 1 / `rate`.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// The backend to use for the source (resolves [`Backend::Auto`]).
    pub fn resolved_backend(&self) -> Backend {
        match (self.backend, &self.source) {
            (Backend::Auto, Source::Device(_)) => Backend::V4l2,
            (Backend::Auto, Source::File(f)) if f.contains('%') => Backend::Images,
            (b, _) => b,
        }
    }
}

impl ValidCameraConfig {
    /// The camera_info to publish with `width` x `height` images: the file at
    /// `camera_info_url` (rescaled when `rescale_camera_info` is set), or an empty
    /// calibration of that size when the URL is empty.
    pub fn camera_info(&self, width: u32, height: u32) -> Result<CameraInfo, CameraInfoError> {
        let info = CameraInfo::from_url(&self.camera_info_url, &self.camera_name, width, height)?;
        Ok(if self.rescale_camera_info {
            info.rescaled(width, height)
        } else {
            info
        })
    }
}

impl Validate for CameraConfig {
    type Valid = ValidCameraConfig;
    type Error = CameraConfigError;

    /// Checks every parameter and resolves the source; the error names the parameter.
    fn validate(self) -> Result<ValidCameraConfig, CameraConfigError> {
        let bad = |param, reason: &str| {
            Err(CameraConfigError {
                param,
                reason: reason.to_string(),
            })
        };
        if !(self.rate.is_finite() && self.rate > 0.0) {
            return bad(
                "rate",
                &format!("{} is not a positive rate in Hz", self.rate),
            );
        }
        if self.rate > 1000.0 {
            return bad(
                "rate",
                &format!("{} Hz is above the 1000 Hz limit", self.rate),
            );
        }
        for (name, v) in [
            ("image_width", self.image_width),
            ("image_height", self.image_height),
        ] {
            if v == Some(0) {
                return bad(name, "must be > 0 (leave unset for the device default)");
            }
        }
        if self.frame_id.is_empty() {
            return bad("frame_id", "must not be empty");
        }
        if self.error_limit == 0 {
            return bad("error_limit", "must be >= 1");
        }
        if self.reconnect_backoff_min.is_zero()
            || self.reconnect_backoff_min > self.reconnect_backoff_max
        {
            return bad(
                "reconnect_backoff_min",
                "must be > 0 and <= reconnect_backoff_max",
            );
        }
        let source = if !self.file.is_empty() {
            if self.backend == Backend::V4l2 || self.backend == Backend::Dc1394 {
                return bad(
                    "file",
                    &format!("cannot be opened by backend {}", self.backend),
                );
            }
            // An image sequence's files exist frame by frame; a plain file must exist now.
            if !self.file.contains('%')
                && !self.file.contains("://")
                && !std::path::Path::new(&self.file).is_file()
            {
                return bad("file", &format!("{}: no such file", self.file));
            }
            Source::File(self.file.clone())
        } else if !self.device_path.is_empty() {
            if !self.device_path.starts_with('/') {
                return bad(
                    "device_path",
                    &format!(
                        "{}: must be an absolute path such as /dev/video0",
                        self.device_path
                    ),
                );
            }
            if matches!(self.backend, Backend::Images | Backend::Dc1394) {
                // IIDC cameras have no device file: they are numbered on the bus.
                return bad(
                    "device_path",
                    &format!(
                        "cannot be opened by backend {} (use device_id)",
                        self.backend
                    ),
                );
            }
            Source::Device(PathBuf::from(&self.device_path))
        } else {
            if self.device_id < 0 {
                return bad("device_id", &format!("{} is negative", self.device_id));
            }
            if self.backend == Backend::Images {
                return bad("device_id", "cannot be opened by backend images (set file)");
            }
            Source::Index(self.device_id)
        };
        let period = Duration::from_secs_f64(1.0 / self.rate);
        Ok(ValidCameraConfig {
            cfg: self,
            source,
            period,
        })
    }
}
