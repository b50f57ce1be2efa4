//! `camera_node`: a camera (device index, device file, IIDC/DC1394, video file or image
//! sequence) as a ROS 1 or ROS 2 node, a thin layer over [`radae_nav::camera::CameraDriver`].
//!
//! ```text
//! ROS_VERSION=1 camera_node _device_id:=0 _camera_info_url:=file:///etc/firefly.yaml
//! camera_node --ros-version 2 --ros-args -p file:=run.avi -p rate:=30.0
//! ```
//!
//! Parameters (private `~name` on ROS 1, `-p name:=value` on ROS 2), named and defaulted as
//! cv_camera's: `rate` (30 Hz), `device_id` (0), `device_path` (empty), `file` (empty; a video
//! or a `%04d` image pattern, played once), `frame_id` (camera), `image_width` and
//! `image_height` (unset: the device's default), `camera_info_url` (empty: an uncalibrated
//! camera_info of the captured size), `rescale_camera_info` (false). Ours: `camera_name`
//! (camera), `backend` (auto, v4l2, dc1394, ffmpeg, gstreamer, images), `error_limit` (10),
//! `diagnostics_period` (1.0 s).
//!
//! Topics: `camera/image_raw` (sensor_msgs/Image, bgr8), `camera/camera_info`
//! (sensor_msgs/CameraInfo, same stamp and frame), `/diagnostics` (one status: open state,
//! frames, dropped and invalid frames, opens, losses, last error).
//!
//! A missing or lost camera is logged and retried with backoff; the node never exits for it.
//! When playback of a file ends the node stays up (diagnostics say so) until shut down.
//!
//! Built without the `camera` cargo feature (no OpenCV) the node still runs: every open
//! fails with a clear "capture unavailable" error, reported on /diagnostics at ERROR level
//! and logged once; nothing is published on the image topics.

use radae_nav::camera::{
    Backend, CameraConfig, CameraDriver, CameraInfo, DriverState, Frame, FrameStats,
    ValidCameraConfig, ENCODING,
};
use radae_nav::checked::Validate;
use radae_nav::ros::msg::builtin_interfaces::Time;
use radae_nav::ros::msg::diagnostic_msgs::{DiagnosticArray, DiagnosticStatus, KeyValue};
use radae_nav::ros::msg::sensor_msgs;
use radae_nav::ros::{convert, run_node, Node, NodeFailure as Failure, Qos};
use std::time::{Duration, Instant};

/// Diagnostic levels (diagnostic_msgs/DiagnosticStatus constants).
const OK: u8 = 0;
const WARN: u8 = 1;
const ERROR: u8 = 2;

fn main() {
    run_node("camera_node", run)
}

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
    impl radae_nav::camera::Opener for Unavailable {
        fn open(&mut self) -> Result<Box<dyn radae_nav::camera::FrameSource>, String> {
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

fn run(node: &Node) -> Result<(), Failure> {
    let cfg = config(node)?;
    let period: f64 = node.param_or("diagnostics_period", 1.0)?;
    if !(period.is_finite() && period > 0.0) {
        return Err(Failure::Config(format!(
            "diagnostics_period: {period} is not a positive time in seconds"
        )));
    }
    let period = Duration::from_secs_f64(period);
    let images = node.publisher::<sensor_msgs::Image>("camera/image_raw", Qos::sensor_data())?;
    let infos =
        node.publisher::<sensor_msgs::CameraInfo>("camera/camera_info", Qos::sensor_data())?;
    let diagnostics = node.publisher::<DiagnosticArray>("/diagnostics", Qos::default())?;
    let mut driver = driver(&cfg);
    node.info(format!(
        "camera_node: {} -> {} (frame {}, {} Hz)",
        driver.describe(),
        images.topic(),
        cfg.frame_id,
        cfg.rate
    ));

    // The calibration for the current stream size; reloaded when the size changes.
    let mut info: Option<((usize, usize), sensor_msgs::CameraInfo)> = None;
    let mut last_error: Option<String> = None;
    let mut ended_logged = false;
    let mut publish_errors = 0u64;
    let mut next_diag = Instant::now();
    let wait = cfg
        .period()
        .clamp(Duration::from_millis(10), Duration::from_millis(100));
    while node.ok() {
        if let Some(frame) = driver.next_frame(wait) {
            let size = (frame.width, frame.height);
            if info.as_ref().map(|(s, _)| *s) != Some(size) {
                info = Some((size, camera_info(node, &cfg, size)));
            }
            let stamp = Time::from_secs(frame.stamp);
            let mut ci = info.as_ref().map(|(_, m)| m.clone()).unwrap_or_default();
            ci.header = convert::header(stamp, &cfg.frame_id);
            for r in [
                images.publish(image(&frame, stamp, &cfg.frame_id)),
                infos.publish(ci),
            ] {
                if let Err(e) = r {
                    publish_errors += 1;
                    if publish_errors.is_power_of_two() {
                        node.warn(format!("{e} ({publish_errors} so far)"));
                    }
                }
            }
        }
        let stats = driver.stats();
        if stats.last_error != last_error {
            if let Some(e) = &stats.last_error {
                node.error(format!("{e}; retrying"));
            }
            last_error = stats.last_error.clone();
        }
        if driver.state() == DriverState::Ended && !ended_logged {
            node.info(format!(
                "playback of {} ended after {} frames",
                cfg.source(),
                stats.frames
            ));
            ended_logged = true;
        }
        let now = Instant::now();
        if now >= next_diag {
            let msg = DiagnosticArray {
                header: convert::header(node.now(), ""),
                status: vec![status(node, &driver)],
            };
            if let Err(e) = diagnostics.publish(msg) {
                node.warn(format!("{e}"));
            }
            next_diag += period;
            if next_diag < now {
                next_diag = now + period;
            }
        }
    }
    driver.close();
    node.info("camera_node: stopped");
    Ok(())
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
        DriverState::Open if s.frames > 0 => (OK, format!("capturing from {}", driver.describe())),
        DriverState::Open => (WARN, format!("{} open, no frame yet", driver.describe())),
        DriverState::Ended => (OK, format!("playback ended after {} frames", s.frames)),
        DriverState::Closed => (
            ERROR,
            format!(
                "no camera: {}",
                s.last_error.as_deref().unwrap_or("not opened yet")
            ),
        ),
    };
    let kv = |k: &str, v: String| KeyValue {
        key: k.to_string(),
        value: v,
    };
    let mut values = vec![
        kv("state", format!("{:?}", driver.state())),
        kv("source", driver.describe()),
        kv("frames", s.frames.to_string()),
        kv("dropped frames", s.dropped.to_string()),
        kv("invalid frames", s.invalid.to_string()),
        kv("opens", s.opens.to_string()),
        kv("open failures", s.open_failures.to_string()),
        kv("lost", s.lost.to_string()),
    ];
    if let Some((w, h)) = driver.stream_size() {
        values.push(kv("size", format!("{w}x{h}")));
    }
    if let Some(e) = &s.last_error {
        values.push(kv("last error", e.clone()));
    }
    DiagnosticStatus {
        level,
        name: format!("{}: camera", node.name().trim_start_matches('/')),
        message,
        hardware_id: driver.describe(),
        values,
    }
}
