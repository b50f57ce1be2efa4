//! The OpenCV capture through the driver (feature `camera`): an image sequence written with
//! imgcodecs and a video written with VideoWriter, played back, every frame counted and
//! compared pixel by pixel; missing devices give clear errors, retries and no panic.
#![cfg(feature = "camera")]

use opencv::core::Mat;
use opencv::prelude::*;
use radae_nav::camera::capture::mat_to_bgr8;
use radae_nav::camera::{Backend, CameraConfig, CameraDriver, DriverState, Frame};
use radae_nav::checked::Validate;
use radae_nav::preprocess::{preprocess, PixelFormat};
// The frames and the writers the camera_node tests use too: frame k is a pattern unique
// to k with its index drawn in, written with imgcodecs or VideoWriter.
use crate::support::camera_frames::{pattern, write_sequence, write_video, H, W};
use std::path::Path;
use std::time::{Duration, Instant};

fn quiet() {
    // The failures are the test's subject; OpenCV's own warnings would only be noise.
    let _ = opencv::core::set_log_level(opencv::core::LogLevel::LOG_LEVEL_SILENT);
}

/// Plays `file` through the driver to its end.
fn play(file: &str, backend: Backend) -> (Vec<Frame>, CameraDriver) {
    let cfg = CameraConfig {
        file: file.into(),
        backend,
        rate: 1000.0,
        ..Default::default()
    }
    .validate()
    .unwrap();
    let mut d = CameraDriver::open_config(&cfg);
    let mut frames = Vec::new();
    let end = Instant::now() + Duration::from_secs(60);
    while d.state() != DriverState::Ended && Instant::now() < end {
        frames.extend(d.next_frame(Duration::from_millis(500)));
        if frames.len() == 1 {
            eprintln!("playing: {}", d.describe());
            assert!(d.describe().contains(file), "{}", d.describe());
        }
    }
    (frames, d)
}

fn max_diff(a: &[u8], b: &[u8]) -> u8 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| x.abs_diff(y))
        .max()
        .unwrap_or(0)
}

#[test]
fn image_sequence_plays_back_pixel_exact() {
    quiet();
    let dir = tempfile::tempdir().unwrap();
    const N: usize = 12;
    let seq = dir.path().join("seq");
    write_sequence(&seq, N);
    let pat = seq.join("f%04d.png");
    let (frames, d) = play(pat.to_str().unwrap(), Backend::Auto);
    assert_eq!(frames.len(), N, "{:?}", d.stats());
    for (k, f) in frames.iter().enumerate() {
        assert_eq!(
            (f.width, f.height, f.step(), f.seq),
            (W, H, W * 3, k as u64)
        );
        assert!(
            f.data == pattern(k),
            "frame {k} differs from what was written"
        );
    }
    let st = d.stats();
    assert_eq!(
        (st.frames, st.dropped, st.invalid, st.opens),
        (N as u64, 0, 0, 1)
    );
    // Live frames go through the same preprocessing as recorded (RGB) ones.
    let f = &frames[3];
    let rgb = f.to_rgb();
    assert_eq!(
        f.observation().unwrap(),
        preprocess(&rgb.data, rgb.width, rgb.height, PixelFormat::Rgb8).unwrap()
    );
}

#[test]
fn video_file_plays_back_every_frame() {
    quiet();
    let dir = tempfile::tempdir().unwrap();
    const N: usize = 10;
    // The best codec this OpenCV can write: FFV1 or HFYU (lossless), else MJPG with a
    // tolerance.
    let path = dir.path().join("v.avi");
    let (codec, tol) = write_video(&path, N);
    eprintln!("video codec: {codec}");
    let (frames, d) = play(path.to_str().unwrap(), Backend::Ffmpeg);
    assert_eq!(frames.len(), N, "{:?}", d.stats());
    for (k, f) in frames.iter().enumerate() {
        assert_eq!((f.width, f.height), (W, H));
        let diff = max_diff(&f.data, &pattern(k));
        assert!(diff <= tol, "frame {k}: max difference {diff} > {tol}");
        if tol > 0 {
            // A lossy codec still keeps frames apart: the neighbour is much further off.
            let mean = |a: &[u8], b: &[u8]| {
                a.iter()
                    .zip(b)
                    .map(|(&x, &y)| x.abs_diff(y) as f64)
                    .sum::<f64>()
                    / a.len() as f64
            };
            assert!(mean(&f.data, &pattern(k)) < mean(&f.data, &pattern(k + 1)) / 2.0);
        }
    }
    assert_eq!(d.stats().dropped + d.stats().invalid, 0);
}

/// A missing camera: `next_frame` returns `None` after about `max_wait`, the error names
/// the source, opens are retried, and the driver stays usable.
fn assert_missing(cfg: CameraConfig, needle: &str) {
    let cfg = CameraConfig {
        reconnect_backoff_min: Duration::from_millis(20),
        reconnect_backoff_max: Duration::from_millis(100),
        ..cfg
    }
    .validate()
    .unwrap();
    let mut d = CameraDriver::open_config(&cfg);
    let t = Instant::now();
    assert!(d.next_frame(Duration::from_millis(400)).is_none());
    assert!(t.elapsed() < Duration::from_secs(3), "{:?}", t.elapsed());
    assert!(d.next_frame(Duration::from_millis(200)).is_none());
    let st = d.stats();
    assert!(st.open_failures >= 2, "{st:?}");
    assert_eq!((st.opens, st.frames), (0, 0));
    assert_eq!(d.state(), DriverState::Closed);
    let e = st.last_error.as_deref().unwrap();
    eprintln!(
        "{} open failures in {:?}; last error: {e}",
        st.open_failures,
        t.elapsed()
    );
    assert!(e.contains("cannot open") && e.contains(needle), "{e}");
}

#[test]
fn missing_device_path() {
    quiet();
    assert!(
        Path::new("/dev/video99").metadata().is_err(),
        "test assumes no /dev/video99"
    );
    assert_missing(
        CameraConfig {
            device_path: "/dev/video99".into(),
            ..Default::default()
        },
        "/dev/video99",
    );
}

#[test]
fn not_a_camera_device() {
    quiet();
    assert_missing(
        CameraConfig {
            device_path: "/dev/null".into(),
            ..Default::default()
        },
        "/dev/null exists but could not be opened",
    );
}

#[test]
fn missing_device_index() {
    quiet();
    assert_missing(
        CameraConfig {
            device_id: 99,
            backend: Backend::V4l2,
            ..Default::default()
        },
        "device index 99",
    );
}

#[test]
fn missing_firewire_camera() {
    quiet();
    // No IEEE 1394 bus or IIDC camera here: libdc1394 finds nothing.
    assert_missing(
        CameraConfig {
            device_id: 0,
            backend: Backend::Dc1394,
            ..Default::default()
        },
        "dc1394",
    );
}

#[test]
fn missing_image_sequence() {
    quiet();
    let dir = tempfile::tempdir().unwrap();
    let pat = dir.path().join("none%04d.png");
    assert_missing(
        CameraConfig {
            file: pat.to_string_lossy().into_owned(),
            ..Default::default()
        },
        "none%04d.png",
    );
}

#[test]
fn grey_and_16_bit_mats_become_bgr8() {
    let grey = Mat::from_slice(&[0u8, 100, 200, 255])
        .unwrap()
        .reshape(1, 2)
        .unwrap()
        .try_clone()
        .unwrap();
    let mut scratch = Mat::default();
    let f = mat_to_bgr8(&grey, &mut scratch).unwrap();
    assert_eq!((f.width, f.height, f.step), (2, 2, 6));
    assert_eq!(
        f.data,
        vec![0, 0, 0, 100, 100, 100, 200, 200, 200, 255, 255, 255]
    );
    let deep = Mat::from_slice(&[0u16, 25600, 65535, 512])
        .unwrap()
        .reshape(1, 2)
        .unwrap()
        .try_clone()
        .unwrap();
    let f = mat_to_bgr8(&deep, &mut scratch).unwrap();
    assert_eq!(f.data, vec![0, 0, 0, 100, 100, 100, 255, 255, 255, 2, 2, 2]);
    let empty = mat_to_bgr8(&Mat::default(), &mut scratch).unwrap();
    assert_eq!((empty.width, empty.height), (0, 0));
}
