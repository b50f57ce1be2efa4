//! Core types to and from messages. Functions produce and take the ROS 2 form (what nodes
//! use on both middlewares); the ROS 1 form is one [`Message::into_ros1`] /
//! [`Message::from_ros1`] away.
//!
//! Frames and units follow REP 103/105: metres, radians, x forward, y left, yaw about +z.
//!
//! [`Message::into_ros1`]: super::Message::into_ros1
//! [`Message::from_ros1`]: super::Message::from_ros1

use super::msg::builtin_interfaces::Time;
use super::msg::{geometry_msgs, nav_msgs, sensor_msgs, std_msgs};
use crate::geometry::{Pose2D, Twist};
use crate::preprocess::PixelFormat;
use crate::sensors::{LaserScan, Odometry, RgbFrame};
use std::borrow::Cow;

/// Why a message could not become a core type. Nodes log these, count them and drop the
/// message.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// The image's data does not hold `step * height` bytes, or `step` is too short a row.
    #[error("image {width}x{height} step {step}: {len} data bytes, expected {expected}")]
    ImageSize {
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
        /// Bytes per row as sent.
        step: u32,
        /// Bytes present.
        len: usize,
        /// Bytes that width, height and step call for.
        expected: usize,
    },
    /// An encoding other than rgb8, bgr8, rgba8, bgra8 or mono8.
    #[error("unsupported image encoding `{0}`")]
    Encoding(String),
    /// A scan whose angle fields are not finite or whose increment is zero.
    #[error("laser scan geometry is invalid: {0}")]
    ScanGeometry(String),
}

/// A Header with `stamp` and `frame_id`.
pub fn header(stamp: Time, frame_id: &str) -> std_msgs::Header {
    std_msgs::Header {
        stamp,
        frame_id: frame_id.to_string(),
    }
}

/// A laser scan as sensor_msgs/LaserScan in `frame_id`.
pub fn laser_scan_to_msg(scan: &LaserScan, frame_id: &str) -> sensor_msgs::LaserScan {
    sensor_msgs::LaserScan {
        header: header(Time::from_secs(scan.stamp), frame_id),
        angle_min: scan.angle_min as f32,
        angle_max: scan.angle_max as f32,
        angle_increment: scan.angle_increment as f32,
        time_increment: scan.time_increment as f32,
        scan_time: scan.scan_time as f32,
        range_min: scan.range_min as f32,
        range_max: scan.range_max as f32,
        ranges: scan.ranges.clone(),
        intensities: scan.intensities.clone(),
    }
}

/// A sensor_msgs/LaserScan as the core scan. Ranges pass through unchanged (NaN and inf keep
/// their REP 117 meanings); only the beam geometry is checked.
pub fn laser_scan_from_msg(m: &sensor_msgs::LaserScan) -> Result<LaserScan, ConvertError> {
    let geometry = [m.angle_min, m.angle_max, m.angle_increment];
    if geometry.iter().any(|a| !a.is_finite()) || m.angle_increment == 0.0 {
        return Err(ConvertError::ScanGeometry(format!(
            "angle_min {} angle_max {} angle_increment {}",
            m.angle_min, m.angle_max, m.angle_increment
        )));
    }
    Ok(LaserScan {
        stamp: m.header.stamp.as_secs(),
        angle_min: f64::from(m.angle_min),
        angle_max: f64::from(m.angle_max),
        angle_increment: f64::from(m.angle_increment),
        time_increment: f64::from(m.time_increment),
        scan_time: f64::from(m.scan_time),
        range_min: f64::from(m.range_min),
        range_max: f64::from(m.range_max),
        ranges: m.ranges.clone(),
        intensities: m.intensities.clone(),
    })
}

/// An RGB frame as a sensor_msgs/Image, encoding rgb8, rows packed.
pub fn image_to_msg(frame: &RgbFrame, frame_id: &str) -> sensor_msgs::Image {
    sensor_msgs::Image {
        header: header(Time::from_secs(frame.stamp), frame_id),
        height: frame.height as u32,
        width: frame.width as u32,
        encoding: "rgb8".to_string(),
        is_bigendian: 0,
        step: (frame.width * 3) as u32,
        data: frame.data.clone(),
    }
}

/// The layout of a sensor_msgs/Image whose encoding and size were checked, before any pixel
/// is touched: callers that may drop the frame (order, rate) decide on the stamp first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageLayout {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Bytes per row, padding included.
    pub step: usize,
    /// Bytes per pixel.
    pub bpp: usize,
    /// Byte offsets of R, G and B within a pixel.
    offsets: [usize; 3],
    /// The preprocessing format of the bytes as they are, when rows are unpadded and the
    /// order is one preprocessing reads (rgb8, bgr8): no repacking needed.
    direct: Option<PixelFormat>,
}

/// Checks a sensor_msgs/Image's encoding (rgb8, bgr8, rgba8, bgra8, mono8) and that its
/// data length matches height and step.
pub fn image_layout(m: &sensor_msgs::Image) -> Result<ImageLayout, ConvertError> {
    // (bytes per pixel, byte offsets of R, G, B, the format read in place)
    let (bpp, offsets, direct) = match m.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2], Some(PixelFormat::Rgb8)),
        "bgr8" => (3, [2, 1, 0], Some(PixelFormat::Bgr8)),
        "rgba8" => (4, [0, 1, 2], None),
        "bgra8" => (4, [2, 1, 0], None),
        // Read as RGB with R = G = B, as image_from_msg gives it: in place, preprocessing's
        // grey weights would round differently.
        "mono8" | "8UC1" => (1, [0, 0, 0], None),
        other => return Err(ConvertError::Encoding(other.to_string())),
    };
    let (w, h, step) = (m.width as usize, m.height as usize, m.step as usize);
    let expected = step.saturating_mul(h);
    if step < w.saturating_mul(bpp) || m.data.len() != expected {
        return Err(ConvertError::ImageSize {
            width: m.width,
            height: m.height,
            step: m.step,
            len: m.data.len(),
            expected: expected.max(w * bpp * h),
        });
    }
    Ok(ImageLayout {
        width: w,
        height: h,
        step,
        bpp,
        offsets,
        direct: direct.filter(|_| step == w * bpp),
    })
}

/// A sensor_msgs/Image as an RGB frame. Accepts rgb8, bgr8, rgba8, bgra8 and mono8 with any
/// row padding; checks that the data length matches height and step.
pub fn image_from_msg(m: &sensor_msgs::Image) -> Result<RgbFrame, ConvertError> {
    let l = image_layout(m)?;
    Ok(RgbFrame {
        stamp: m.header.stamp.as_secs(),
        width: l.width,
        height: l.height,
        data: rgb_bytes(m, &l),
    })
}

/// The image's pixels in a format preprocessing reads: borrowed as they are for packed
/// rgb8 and bgr8 (the camera's own order, nothing copied), else repacked to RGB.
pub fn image_pixels<'a>(
    m: &'a sensor_msgs::Image,
    l: &ImageLayout,
) -> (Cow<'a, [u8]>, PixelFormat) {
    match l.direct {
        Some(f) => (Cow::Borrowed(&m.data[..]), f),
        None => (Cow::Owned(rgb_bytes(m, l)), PixelFormat::Rgb8),
    }
}

fn rgb_bytes(m: &sensor_msgs::Image, l: &ImageLayout) -> Vec<u8> {
    let [r, g, b] = l.offsets;
    let mut data = Vec::with_capacity(l.width * l.height * 3);
    for row in m.data.chunks_exact(l.step.max(1)).take(l.height) {
        for px in row[..l.width * l.bpp].chunks_exact(l.bpp) {
            data.extend_from_slice(&[px[r], px[g], px[b]]);
        }
    }
    data
}

/// A camera model for sensor_msgs/CameraInfo: pinhole, no distortion, principal point at
/// the image centre, focal length from the horizontal field of view.
pub fn camera_info(
    stamp: Time,
    frame_id: &str,
    width: u32,
    height: u32,
    hfov: f64,
) -> sensor_msgs::CameraInfo {
    let f = f64::from(width) / 2.0 / (hfov / 2.0).tan();
    let (cx, cy) = (f64::from(width) / 2.0, f64::from(height) / 2.0);
    sensor_msgs::CameraInfo {
        header: header(stamp, frame_id),
        height,
        width,
        distortion_model: "plumb_bob".to_string(),
        d: vec![0.0; 5],
        k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        ..Default::default()
    }
}

/// A rotation by `yaw` about +z.
pub fn yaw_to_quaternion(yaw: f64) -> geometry_msgs::Quaternion {
    let (s, c) = (yaw / 2.0).sin_cos();
    geometry_msgs::Quaternion {
        x: 0.0,
        y: 0.0,
        z: s,
        w: c,
    }
}

/// The yaw of a quaternion (its rotation projected on the plane).
pub fn quaternion_to_yaw(q: &geometry_msgs::Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// A planar pose as geometry_msgs/Pose (z = 0).
pub fn pose_to_msg(p: &Pose2D) -> geometry_msgs::Pose {
    geometry_msgs::Pose {
        position: geometry_msgs::Point {
            x: p.x,
            y: p.y,
            z: 0.0,
        },
        orientation: yaw_to_quaternion(p.theta),
    }
}

/// A geometry_msgs/Pose projected on the plane.
pub fn pose_from_msg(p: &geometry_msgs::Pose) -> Pose2D {
    Pose2D::new(
        p.position.x,
        p.position.y,
        quaternion_to_yaw(&p.orientation),
    )
}

/// A planar velocity as geometry_msgs/Twist.
pub fn twist_to_msg(t: &Twist) -> geometry_msgs::Twist {
    geometry_msgs::Twist {
        linear: geometry_msgs::Vector3 {
            x: t.linear,
            y: 0.0,
            z: 0.0,
        },
        angular: geometry_msgs::Vector3 {
            x: 0.0,
            y: 0.0,
            z: t.angular,
        },
    }
}

/// The planar part of a geometry_msgs/Twist (linear.x, angular.z).
pub fn twist_from_msg(t: &geometry_msgs::Twist) -> Twist {
    Twist::new(t.linear.x, t.angular.z)
}

/// Odometry as nav_msgs/Odometry: pose in `frame_id` (odom), twist in `child_frame_id`
/// (base_link), covariances unknown (zero).
pub fn odometry_to_msg(o: &Odometry, frame_id: &str, child_frame_id: &str) -> nav_msgs::Odometry {
    nav_msgs::Odometry {
        header: header(Time::from_secs(o.stamp), frame_id),
        child_frame_id: child_frame_id.to_string(),
        pose: geometry_msgs::PoseWithCovariance {
            pose: pose_to_msg(&o.pose),
            ..Default::default()
        },
        twist: geometry_msgs::TwistWithCovariance {
            twist: twist_to_msg(&o.twist),
            ..Default::default()
        },
    }
}

/// A nav_msgs/Odometry as core odometry.
pub fn odometry_from_msg(m: &nav_msgs::Odometry) -> Odometry {
    Odometry {
        stamp: m.header.stamp.as_secs(),
        pose: pose_from_msg(&m.pose.pose),
        twist: twist_from_msg(&m.twist.twist),
    }
}

/// The transform `parent` -> `child` placing `child` at `pose`, for /tf.
pub fn transform(
    stamp: Time,
    parent: &str,
    child: &str,
    pose: &Pose2D,
) -> geometry_msgs::TransformStamped {
    geometry_msgs::TransformStamped {
        header: header(stamp, parent),
        child_frame_id: child.to_string(),
        transform: geometry_msgs::Transform {
            translation: geometry_msgs::Vector3 {
                x: pose.x,
                y: pose.y,
                z: 0.0,
            },
            rotation: yaw_to_quaternion(pose.theta),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros::Message;

    #[test]
    fn scan_round_trips_through_both_forms() {
        let scan = LaserScan {
            stamp: 12.25,
            angle_min: -1.5,
            angle_max: 1.5,
            angle_increment: 0.5,
            time_increment: 0.0,
            scan_time: 0.1,
            range_min: 0.02,
            range_max: 5.5,
            ranges: vec![1.0, f32::NAN, f32::INFINITY, 2.0, 0.5, 3.0, 4.0],
            intensities: vec![],
        };
        let m = laser_scan_to_msg(&scan, "laser");
        let back = sensor_msgs::LaserScan::from_ros1(m.clone().into_ros1());
        assert_eq!(back.header, m.header);
        let core = laser_scan_from_msg(&back).unwrap();
        assert_eq!(core.stamp, 12.25);
        assert!(core.ranges[1].is_nan() && core.ranges[2].is_infinite());
        assert!((core.range_max - 5.5).abs() < 1e-6);
        let bad = sensor_msgs::LaserScan {
            angle_increment: 0.0,
            ..m
        };
        assert!(laser_scan_from_msg(&bad).is_err());
    }

    #[test]
    fn images_check_size_and_encoding() {
        let f = RgbFrame {
            stamp: 1.0,
            width: 2,
            height: 2,
            data: (0..12).collect(),
        };
        let m = image_to_msg(&f, "camera");
        assert_eq!(m.step, 6);
        assert_eq!(image_from_msg(&m).unwrap(), f);
        // bgr8 with 2 bytes of row padding.
        let bgr = sensor_msgs::Image {
            encoding: "bgr8".into(),
            step: 8,
            data: vec![3, 2, 1, 6, 5, 4, 0, 0, 9, 8, 7, 12, 11, 10, 0, 0],
            ..m.clone()
        };
        assert_eq!(
            image_from_msg(&bgr).unwrap().data,
            vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
        );
        let short = sensor_msgs::Image {
            data: vec![0; 11],
            ..m.clone()
        };
        assert!(matches!(
            image_from_msg(&short),
            Err(ConvertError::ImageSize { len: 11, .. })
        ));
        let odd = sensor_msgs::Image {
            encoding: "yuv422".into(),
            ..m
        };
        assert_eq!(
            image_from_msg(&odd),
            Err(ConvertError::Encoding("yuv422".into()))
        );
    }

    #[test]
    fn packed_rgb8_and_bgr8_are_read_in_place_with_the_same_observation() {
        use crate::preprocess::preprocess;
        let (w, h) = (160usize, 120usize);
        let rgb: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
        let bgr: Vec<u8> = rgb
            .chunks_exact(3)
            .flat_map(|p| [p[2], p[1], p[0]])
            .collect();
        let msg = |encoding: &str, step: usize, data: Vec<u8>| sensor_msgs::Image {
            header: header(Time::from_secs(2.0), "camera"),
            height: h as u32,
            width: w as u32,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: step as u32,
            data,
        };
        let want = preprocess(&rgb, w, h, PixelFormat::Rgb8).unwrap();
        for m in [
            msg("rgb8", 3 * w, rgb.clone()),
            msg("bgr8", 3 * w, bgr.clone()),
        ] {
            let l = image_layout(&m).unwrap();
            let (px, f) = image_pixels(&m, &l);
            assert!(matches!(px, Cow::Borrowed(_)), "{}: copied", m.encoding);
            assert_eq!(preprocess(&px, w, h, f).unwrap(), want, "{}", m.encoding);
        }
        // Padded rows, four channels and grey are repacked to RGB first.
        let padded: Vec<u8> = bgr
            .chunks_exact(3 * w)
            .flat_map(|r| r.iter().copied().chain([0, 0]))
            .collect();
        let rgba: Vec<u8> = rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        for m in [
            msg("bgr8", 3 * w + 2, padded),
            msg("rgba8", 4 * w, rgba),
            msg("mono8", w, vec![7; w * h]),
        ] {
            let l = image_layout(&m).unwrap();
            let (px, f) = image_pixels(&m, &l);
            assert!(matches!(px, Cow::Owned(_)), "{}: not repacked", m.encoding);
            assert_eq!(f, PixelFormat::Rgb8);
            assert_eq!(px.as_ref(), image_from_msg(&m).unwrap().data.as_slice());
            if m.encoding != "mono8" {
                assert_eq!(preprocess(&px, w, h, f).unwrap(), want, "{}", m.encoding);
            }
        }
    }

    #[test]
    fn odometry_and_ros1_header() {
        let o = Odometry {
            stamp: 3.5,
            pose: Pose2D::new(1.0, -2.0, 2.5),
            twist: Twist::new(0.3, -0.1),
        };
        let m = odometry_to_msg(&o, "odom", "base_link");
        let r1 = m.clone().into_ros1();
        assert_eq!(r1.header.seq, 0);
        assert_eq!(
            (r1.header.stamp.sec, r1.header.stamp.nsec),
            (3, 500_000_000)
        );
        assert_eq!(r1.header.frame_id, "odom");
        let back = odometry_from_msg(&nav_msgs::Odometry::from_ros1(r1));
        assert!((back.pose.theta - 2.5).abs() < 1e-12);
        assert_eq!((back.pose.x, back.twist.angular), (1.0, -0.1));
    }

    #[test]
    fn camera_info_keeps_case_mapped_fields() {
        let ci = camera_info(Time::default(), "camera", 640, 480, 1.0);
        let r1 = ci.clone().into_ros1();
        assert_eq!(r1.K, ci.k);
        assert_eq!(r1.D, ci.d);
        assert_eq!(sensor_msgs::CameraInfo::from_ros1(r1), ci);
    }
}
