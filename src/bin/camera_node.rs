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
//! `image_height` (0 or unset: the device's default), `camera_info_url` (empty: an uncalibrated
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
//!
//! The node is [`radae_nav::ros::nodes::camera::CameraNode`], run by the shared runner: exit
//! 0 after a clean shutdown, 2 for a bad parameter, 1 for a ROS failure.

use radae_nav::ros::nodes::camera::CameraNode;
use radae_nav::ros::runner;

fn main() {
    runner::run::<CameraNode>("camera_node")
}
