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
use crate::ros::runner::{period_param, warn_sparsely, Context, NodeFailure as Failure, NodeTask};
use std::time::Duration;

/// The camera configuration from the node's parameters (cv_camera names and defaults).
fn config(node: &Node) -> Result<ValidCameraConfig, Failure> {
    let d = CameraConfig::default();
    let size = |name: &str| -> Result<Option<u32>, Failure> {
        match node.param::<i64>(name)? {
            None => Ok(None),
            Some(v) => u32::try_from(v)
                .map(Some)
                .map_err(|_| Failure::Config(format!("{name}: {v} is out of range"))),
        }
    };
    let backend: String = node.param_or("backend", d.backend.to_string())?;
    let backend = Backend::parse(&backend).ok_or_else(|| {
        Failure::Config(format!(
            "backend: `{backend}` is not one of auto, v4l2, dc1394, ffmpeg, gstreamer, images"
        ))
    })?;
    let device_id: i64 = node.param_or("device_id", i64::from(d.device_id))?;
    let error_limit: i64 = node.param_or("error_limit", i64::from(d.error_limit))?;
    let cfg = CameraConfig {
        rate: node.param_or("rate", d.rate)?,
        device_id: i32::try_from(device_id)
            .map_err(|_| Failure::Config(format!("device_id: {device_id} is out of range")))?,
        device_path: node.param_or("device_path", d.device_path.clone())?,
        file: node.param_or("file", d.file.clone())?,
        frame_id: node.param_or("frame_id", d.frame_id.clone())?,
        image_width: size("image_width")?,
        image_height: size("image_height")?,
        camera_info_url: node.param_or("camera_info_url", d.camera_info_url.clone())?,
        camera_name: node.param_or("camera_name", d.camera_name.clone())?,
        rescale_camera_info: node.param_or("rescale_camera_info", d.rescale_camera_info)?,
        backend,
        error_limit: u32::try_from(error_limit)
            .map_err(|_| Failure::Config(format!("error_limit: {error_limit} is out of range")))?,
        ..d
    };
    cfg.validate().map_err(|e| Failure::Config(e.to_string()))
}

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
        let cfg = config(node)?;
        let diagnostics_period = period_param(node, "diagnostics_period", 1.0)?;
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
    let mut b = StatusBuilder::new(name, level, message).hardware_id(driver.describe());
    b.add("state", format!("{:?}", driver.state()))
        .add("source", driver.describe())
        .add("frames", s.frames)
        .add("dropped frames", s.dropped)
        .add("invalid frames", s.invalid)
        .add("opens", s.opens)
        .add("open failures", s.open_failures)
        .add("lost", s.lost);
    if let Some((w, h)) = driver.stream_size() {
        b.add("size", format!("{w}x{h}"));
    }
    if let Some(e) = &s.last_error {
        b.add("last error", e);
    }
    b.build()
}
