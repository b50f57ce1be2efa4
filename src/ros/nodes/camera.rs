//! camera_node's task: [`crate::camera::CameraDriver`] publishing images and camera_info.
//! Topics and parameters are listed in the binary's documentation (`src/bin/camera_node.rs`).

use crate::camera::{
    Backend, CameraConfig, CameraDriver, CameraInfo, DriverState, Frame, FrameStats,
    ValidCameraConfig, ENCODING,
};
use crate::checked::Validate;
use crate::ros::backend::Qos;
use crate::ros::convert;
use crate::ros::diagnostics::{Level, StatusBuilder};
use crate::ros::handles::Publisher;
use crate::ros::msg::builtin_interfaces::Time;
use crate::ros::msg::diagnostic_msgs::DiagnosticStatus;
use crate::ros::msg::sensor_msgs;
use crate::ros::node::Node;
use crate::ros::params::{
    period, spec, ParamSpec, Range, SettingsError, MAX_IMAGE_SIDE, NON_NEGATIVE,
};
use crate::ros::runner::{warn_sparsely, Context, NodeFailure as Failure, NodeTask};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// camera_node's parameters: cv_camera's names and defaults ([`CameraConfig`]'s), ours, and
/// the diagnostics period. A ROS parameter cannot be unset, so an image size of 0 keeps the
/// device's own.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CameraParams {
    /// Frames per second, Hz.
    pub rate: f64,
    /// Device index.
    pub device_id: i32,
    /// Device file; overrides `device_id` when not empty.
    pub device_path: String,
    /// Video file or image sequence; overrides the device when not empty.
    pub file: String,
    /// frame_id of the images.
    pub frame_id: String,
    /// Width to ask of the device; 0 keeps its default.
    pub image_width: u32,
    /// Height to ask of the device; 0 keeps its default.
    pub image_height: u32,
    /// camera_info YAML (`file:///...` or a path); empty for none.
    pub camera_info_url: String,
    /// Name in an empty calibration.
    pub camera_name: String,
    /// Rescale a calibration made at another size.
    pub rescale_camera_info: bool,
    /// Capture backend: auto, v4l2, dc1394, ffmpeg, gstreamer, images.
    pub backend: String,
    /// Consecutive failed reads before the device is reopened.
    pub error_limit: u32,
    /// Period of the /diagnostics status, s.
    pub diagnostics_period: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        let d = CameraConfig::default();
        CameraParams {
            rate: d.rate,
            device_id: d.device_id,
            device_path: d.device_path,
            file: d.file,
            frame_id: d.frame_id,
            image_width: d.image_width.unwrap_or(0),
            image_height: d.image_height.unwrap_or(0),
            camera_info_url: d.camera_info_url,
            camera_name: d.camera_name,
            rescale_camera_info: d.rescale_camera_info,
            backend: d.backend.to_string(),
            error_limit: d.error_limit,
            diagnostics_period: 1.0,
        }
    }
}

impl Validate for CameraParams {
    type Valid = (ValidCameraConfig, Duration);
    type Error = SettingsError;

    /// The camera's checked configuration and the diagnostics period.
    fn validate(self) -> Result<(ValidCameraConfig, Duration), SettingsError> {
        let backend = Backend::parse(&self.backend).ok_or_else(|| {
            SettingsError::new(format!(
                "backend: `{}` is not one of auto, v4l2, dc1394, ffmpeg, gstreamer, images",
                self.backend
            ))
        })?;
        let diagnostics_period = period("diagnostics_period", self.diagnostics_period)?;
        for (name, side) in [
            ("image_width", self.image_width),
            ("image_height", self.image_height),
        ] {
            if side > MAX_IMAGE_SIDE {
                return Err(SettingsError::new(format!(
                    "{name}: {side} is above {MAX_IMAGE_SIDE} pixels"
                )));
            }
        }
        let size = |v: u32| (v > 0).then_some(v);
        let cfg = CameraConfig {
            rate: self.rate,
            device_id: self.device_id,
            device_path: self.device_path,
            file: self.file,
            frame_id: self.frame_id,
            image_width: size(self.image_width),
            image_height: size(self.image_height),
            camera_info_url: self.camera_info_url,
            camera_name: self.camera_name,
            rescale_camera_info: self.rescale_camera_info,
            backend,
            error_limit: self.error_limit,
            ..CameraConfig::default()
        }
        .validate()
        .map_err(|e| SettingsError::new(e.to_string()))?;
        Ok((cfg, diagnostics_period))
    }
}

/// What `ros2 param describe /camera_node NAME` says.
pub const CAMERA_PARAMS: &[ParamSpec] = &[
    spec(
        "rate",
        "Frames per second returned, Hz; > 0, <= 1000",
        Range::Float(0.0, 1000.0),
    ),
    spec(
        "device_id",
        "Device index (/dev/videoN, IIDC camera number); >= 0",
        Range::Int(0, i32::MAX as i64),
    ),
    spec(
        "device_path",
        "Device file (/dev/video1), absolute; overrides device_id",
        Range::Any,
    ),
    spec(
        "file",
        "Video file or image sequence (frames/%04d.png); overrides the device",
        Range::Any,
    ),
    spec("frame_id", "frame_id of the images; not empty", Range::Any),
    spec(
        "image_width",
        "Width to ask of the device, pixels, at most 8192; 0 keeps its default",
        Range::Int(0, MAX_IMAGE_SIDE as i64),
    ),
    spec(
        "image_height",
        "Height to ask of the device, pixels, at most 8192; 0 keeps its default",
        Range::Int(0, MAX_IMAGE_SIDE as i64),
    ),
    spec(
        "camera_info_url",
        "camera_info YAML (file:///path.yaml or a path); empty for none",
        Range::Any,
    ),
    spec(
        "camera_name",
        "Name in an empty calibration and in written camera_info files",
        Range::Any,
    ),
    spec(
        "rescale_camera_info",
        "Rescale a calibration made at another image size",
        Range::Any,
    ),
    spec(
        "backend",
        "Capture backend: auto, v4l2, dc1394, ffmpeg, gstreamer or images",
        Range::Any,
    ),
    spec(
        "error_limit",
        "Consecutive failed reads before the device is reopened; >= 1",
        Range::Int(1, u32::MAX as i64),
    ),
    spec(
        "diagnostics_period",
        "Period of the /diagnostics status, s; > 0",
        NON_NEGATIVE,
    ),
];

/// The driver over OpenCV.
#[cfg(feature = "camera")]
fn driver(cfg: &ValidCameraConfig) -> CameraDriver {
    CameraDriver::open_config(cfg)
}

/// Without OpenCV: a driver whose every open fails, saying why.
#[cfg(not(feature = "camera"))]
fn driver(cfg: &ValidCameraConfig) -> CameraDriver {
    /// The opener of a build without capture.
    struct Unavailable(String);
    impl crate::camera::Opener for Unavailable {
        fn open(&mut self) -> Result<Box<dyn crate::camera::FrameSource>, String> {
            Err(format!(
                "cannot open {}: capture unavailable, radae_nav was built without the \
                 `camera` feature (rebuild with --features camera)",
                self.0
            ))
        }
        fn describe(&self) -> String {
            self.0.clone()
        }
    }
    CameraDriver::new(cfg, Box::new(Unavailable(cfg.source().to_string())))
}

/// The camera as a node: [`NodeTask`] for camera_node.
pub struct CameraNode {
    cfg: ValidCameraConfig,
    diagnostics_period: Duration,
    images: Publisher<sensor_msgs::Image>,
    infos: Publisher<sensor_msgs::CameraInfo>,
    driver: CameraDriver,
    /// The calibration for the current stream size; reloaded when the size changes.
    info: Option<((usize, usize), sensor_msgs::CameraInfo)>,
    last_error: Option<String>,
    ended_logged: bool,
    publish_errors: u64,
}

impl NodeTask for CameraNode {
    fn new(node: &Node) -> Result<Self, Failure> {
        let (_, (cfg, diagnostics_period)) =
            node.settings(CameraParams::default(), CAMERA_PARAMS)?;
        let images = node.publisher("camera/image_raw", Qos::sensor_stream())?;
        let infos = node.publisher("camera/camera_info", Qos::sensor_stream())?;
        Ok(CameraNode {
            driver: driver(&cfg),
            cfg,
            diagnostics_period,
            images,
            infos,
            info: None,
            last_error: None,
            ended_logged: false,
            publish_errors: 0,
        })
    }

    fn start(&mut self, cx: &mut Context) -> Result<(), Failure> {
        cx.node.info(format!(
            "camera_node: {} -> {} (frame {}, {} Hz)",
            self.driver.describe(),
            self.images.topic(),
            self.cfg.frame_id,
            self.cfg.rate
        ));
        Ok(())
    }

    fn tick(&mut self, cx: &mut Context) -> Result<(), Failure> {
        let node = &cx.node;
        let wait = self
            .cfg
            .period()
            .clamp(Duration::from_millis(10), Duration::from_millis(100));
        if let Some(frame) = self.driver.next_frame(wait) {
            self.publish(node, &frame);
        }
        let stats = self.driver.stats();
        if stats.last_error != self.last_error {
            if let Some(e) = &stats.last_error {
                node.error(format!("{e}; retrying"));
            }
            self.last_error = stats.last_error.clone();
        }
        if self.driver.state() == DriverState::Ended && !self.ended_logged {
            node.info(format!(
                "playback of {} ended after {} frames",
                self.cfg.source(),
                stats.frames
            ));
            self.ended_logged = true;
        }
        Ok(())
    }

    fn diagnostics_period(&self) -> Duration {
        self.diagnostics_period
    }

    fn status(&self, cx: &Context) -> Option<DiagnosticStatus> {
        Some(status(&cx.node, &self.driver))
    }

    fn stop(&mut self, cx: &mut Context) {
        self.driver.close();
        cx.node.info("camera_node: stopped");
    }
}

impl CameraNode {
    /// Publishes a frame and its camera_info; failures are counted and logged sparsely.
    fn publish(&mut self, node: &Node, frame: &Frame) {
        let size = (frame.width, frame.height);
        if self.info.as_ref().map(|(s, _)| *s) != Some(size) {
            self.info = Some((size, camera_info(node, &self.cfg, size)));
        }
        let stamp = Time::from_secs(frame.stamp);
        let mut ci = self
            .info
            .as_ref()
            .map(|(_, m)| m.clone())
            .unwrap_or_default();
        ci.header = convert::header(stamp, &self.cfg.frame_id);
        for r in [
            self.images.publish(image(frame, stamp, &self.cfg.frame_id)),
            self.infos.publish(ci),
        ] {
            if let Err(e) = r {
                warn_sparsely(node, &mut self.publish_errors, &e);
            }
        }
    }
}

/// A bgr8 frame as sensor_msgs/Image.
fn image(frame: &Frame, stamp: Time, frame_id: &str) -> sensor_msgs::Image {
    sensor_msgs::Image {
        header: convert::header(stamp, frame_id),
        height: frame.height as u32,
        width: frame.width as u32,
        encoding: ENCODING.to_string(),
        is_bigendian: 0,
        step: frame.step() as u32,
        data: frame.data.clone(),
    }
}

/// The camera_info for `size`: the configured calibration, or an uncalibrated one (with a
/// logged error) when the file cannot be read, as cv_camera does.
fn camera_info(
    node: &Node,
    cfg: &ValidCameraConfig,
    (w, h): (usize, usize),
) -> sensor_msgs::CameraInfo {
    let (w, h) = (w as u32, h as u32);
    let c = cfg.camera_info(w, h).unwrap_or_else(|e| {
        node.error(format!(
            "camera_info_url: {e}; publishing an uncalibrated camera_info"
        ));
        CameraInfo::uncalibrated(&cfg.camera_name, w, h)
    });
    if (c.width, c.height) != (w, h) {
        node.warn(format!(
            "calibration is for {}x{}, images are {w}x{h} (set rescale_camera_info)",
            c.width, c.height
        ));
    }
    sensor_msgs::CameraInfo {
        height: c.height,
        width: c.width,
        distortion_model: c.distortion_model,
        d: c.d,
        k: c.k,
        r: c.r,
        p: c.p,
        ..Default::default()
    }
}

/// The driver's state as one diagnostic status.
fn status(node: &Node, driver: &CameraDriver) -> DiagnosticStatus {
    let s: &FrameStats = driver.stats();
    let (level, message) = match driver.state() {
        DriverState::Open if s.frames > 0 => {
            (Level::Ok, format!("capturing from {}", driver.describe()))
        }
        DriverState::Open => (
            Level::Warn,
            format!("{} open, no frame yet", driver.describe()),
        ),
        DriverState::Ended => (
            Level::Ok,
            format!("playback ended after {} frames", s.frames),
        ),
        DriverState::Closed => (
            Level::Error,
            format!(
                "no camera: {}",
                s.last_error.as_deref().unwrap_or("not opened yet")
            ),
        ),
    };
    let name = format!("{}: camera", node.name().trim_start_matches('/'));
    let mut b = StatusBuilder::new(name, level, message)
        .hardware_id(driver.describe())
        .with("state", format!("{:?}", driver.state()))
        .with("source", driver.describe())
        .with("frames", s.frames)
        .with("frames_dropped", s.dropped)
        .with("frames_invalid", s.invalid)
        .with("opens", s.opens)
        .with("open_failures", s.open_failures)
        .with("lost", s.lost);
    if let Some((w, h)) = driver.stream_size() {
        b = b.with("size", format!("{w}x{h}"));
    }
    if let Some(e) = &s.last_error {
        b = b.with("last_error", e);
    }
    b.build()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_parameter_is_described_and_defaults_pass() {
        let p = CameraParams::default();
        assert_eq!(
            crate::ros::params::undescribed(&p, CAMERA_PARAMS),
            Vec::<String>::new()
        );
        assert!(p.validate().is_ok());
        let bad = CameraParams {
            backend: "bogus".into(),
            ..CameraParams::default()
        };
        assert!(bad.validate().unwrap_err().to_string().contains("backend"));
    }

    #[test]
    fn an_image_side_above_the_cap_is_refused() {
        let p = CameraParams {
            image_height: u32::MAX,
            ..CameraParams::default()
        };
        let Err(e) = p.validate() else {
            panic!("accepted")
        };
        assert!(e.0.starts_with("image_height: "), "{e}");
    }
}
