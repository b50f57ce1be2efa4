//! camera_node end to end on ROS 1 (feature `camera`): Debian's roscore on a free loopback
//! port, the real `camera_node` binary playing an image sequence or a video written here
//! with OpenCV, and Debian's rospy as the independent subscriber
//! (tests/support/camera_peer_ros1.py), which saves every image it receives.
//!
//! - Image sequence: the node starts before the frames exist (a camera plugged in late),
//!   logs the error and retries; the frames then appear at once (a directory renamed into
//!   place) and all of them arrive, in order, pixel-exact, bgr8 640x480, each with its
//!   camera_info (the calibration YAML given in `camera_info_url`) of the same stamp, at the
//!   configured rate; after the end the node stays up and exits 0 on SIGINT.
//! - Video (VideoWriter, lossless FFV1 when Debian's FFmpeg has it): the frames published
//!   after the subscriber connected arrive in order, none skipped, each equal to the frame
//!   written (its index is drawn in it), with an uncalibrated camera_info of the right size.
//! - Bad devices: a missing /dev/video99 and a file that is not a video are logged once,
//!   reported at ERROR on /diagnostics, retried, nothing is published and the node keeps
//!   running, then exits 0 on SIGINT; bad parameters end it with exit 2 and a clear message.
//!
//! Run: `cargo test --features camera --test ros1 camera_node::`. Fails (does not skip) when
//! roscore or rospy are missing.
#![cfg(feature = "camera")]

use crate::support::camera_frames::*;
use crate::support::*;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

/// The rospy peer, subscribed (its "ready" line seen).
fn rospy_peer(core: &Roscore, out: &Path) -> JsonLines {
    require_python(
        DEBIAN_PYTHON,
        &["rospy", "sensor_msgs.msg", "diagnostic_msgs.msg"],
    );
    std::fs::create_dir_all(out).unwrap();
    let mut cmd = core.command(DEBIAN_PYTHON);
    cmd.arg(manifest_dir().join("tests/support/camera_peer_ros1.py"))
        .arg(out)
        .arg("300")
        .stderr(Stdio::inherit());
    let mut peer = JsonLines::spawn("rospy camera peer", &mut cmd);
    peer.wait_event("ready", Duration::from_secs(30), "rospy peer subscribed");
    peer
}

/// camera_node on this master, named `name`, with `params` (`name:=value`; ROS 1 keeps
/// them on the parameter server, so every run gets its own name), its log in `log`.
fn camera_node(core: &Roscore, name: &str, params: &[String], log: &Path) -> Peer {
    let mut cmd = core.command(env!("CARGO_BIN_EXE_camera_node"));
    cmd.arg(format!("__name:={name}"))
        .args(params.iter().map(|p| format!("_{p}")))
        .env("ROS_VERSION", "1")
        .env("OPENCV_LOG_LEVEL", "ERROR")
        .stdin(Stdio::null());
    // rosrust logs INFO to stdout and WARN and up to stderr: one file, in order.
    let file = File::create(log).unwrap();
    cmd.stdout(file.try_clone().unwrap()).stderr(file);
    Peer::spawn("camera_node", &mut cmd)
}

#[test]
fn ros1_image_sequence_plugged_in_late_plays_every_frame() {
    const N: usize = 24;
    const RATE: f64 = 15.0;
    let core = Roscore::start();
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    let calib = dir.path().join("firefly.yaml");
    std::fs::write(&calib, CALIBRATION).unwrap();
    let log = dir.path().join("camera_node.log");
    let mut peer = rospy_peer(&core, &dir.path().join("got"));
    let mut node = camera_node(
        &core,
        "camera_node",
        &[
            format!("file:={}", seq.join("f%04d.png").display()),
            format!("rate:={RATE}"),
            "frame_id:=test_camera".into(),
            format!("camera_info_url:=file://{}", calib.display()),
            "diagnostics_period:=0.2".into(),
        ],
        &log,
    );
    peer.wait_event(
        "connected",
        Duration::from_secs(30),
        "camera topics connected",
    );

    // No frames yet: an error, retries, and the node stays up.
    let d = wait_diag(
        &mut peer,
        "camera_node",
        "diagnostics of the missing sequence",
        |d| d["level"] == 2 && d["values"]["open_failures"].as_str() != Some("0"),
    );
    assert!(d["message"].as_str().unwrap().contains("no camera"), "{d}");
    let end = Instant::now() + Duration::from_secs(10);
    while !read(&log).contains("retrying") {
        assert!(Instant::now() < end, "no error logged:\n{}", read(&log));
        std::thread::sleep(Duration::from_millis(100));
    }
    let text = read(&log);
    assert!(
        text.contains("cannot open") && text.contains("f%04d.png"),
        "the error should name the source:\n{text}"
    );
    assert!(
        !node.exited(),
        "camera_node exited while the camera was missing"
    );
    assert!(peer.events("image").is_empty());

    let t0 = Instant::now();
    write_sequence(&seq, N);
    let d = wait_diag(
        &mut peer,
        "camera_node",
        "playback of the sequence ends",
        |d| d["values"]["state"] == "Ended",
    );
    peer.pump(Duration::from_millis(500));
    let played = t0.elapsed();
    assert_eq!(d["values"]["frames"], N.to_string(), "{d}");
    assert_eq!(d["values"]["frames_dropped"], "0", "{d}");
    assert_eq!(d["values"]["frames_invalid"], "0", "{d}");
    assert_eq!(d["values"]["opens"], "1", "{d}");
    let stamps = check_images(&peer, 0, N, 0, "test_camera", 0);
    let info = peer.events("info")[0].clone();
    assert_eq!(info["distortion_model"], "plumb_bob");
    assert_eq!(info["K"][0].as_f64(), Some(812.4617));
    assert_eq!(info["K"][5].as_f64(), Some(244.3291));
    assert_eq!(info["D"].as_array().unwrap().len(), 5);
    assert_eq!(info["D"][0].as_f64(), Some(-0.3717));
    assert_eq!(info["P"][2].as_f64(), Some(319.8));
    let hz = rate(&stamps);
    let lag: Vec<f64> = peer
        .events("image")
        .iter()
        .map(|i| i["received"].as_f64().unwrap() - secs(&i["header"]))
        .collect();
    let max_lag = lag.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "sequence: {N} of {N} frames pixel-exact at {hz:.2} Hz (rate {RATE}); \
         {played:?} from the frames appearing to the end of playback; \
         stamp-to-rospy latency max {:.1} ms",
        max_lag * 1e3
    );
    assert!(
        (hz - RATE).abs() < 0.1 * RATE,
        "frames at {hz:.2} Hz, configured {RATE}"
    );
    let text = read(&log);
    assert!(text.contains(&format!("ended after {N} frames")), "{text}");
    // Playback over: the node stays up until shut down.
    std::thread::sleep(Duration::from_secs(1));
    assert!(!node.exited(), "camera_node exited after playback");
    stop_cleanly(node, &log);
}

#[test]
fn ros1_video_file_every_frame_after_connection() {
    const N: usize = 40;
    const RATE: f64 = 10.0;
    let core = Roscore::start();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip.avi");
    let (codec, tol) = write_video(&video, N);
    let log = dir.path().join("camera_node.log");
    let mut peer = rospy_peer(&core, &dir.path().join("got"));
    let node = camera_node(
        &core,
        "camera_node",
        &[
            format!("file:={}", video.display()),
            "backend:=ffmpeg".into(),
            format!("rate:={RATE}"),
            "diagnostics_period:=0.2".into(),
        ],
        &log,
    );
    let d = wait_diag(
        &mut peer,
        "camera_node",
        "playback of the video ends",
        |d| d["values"]["state"] == "Ended",
    );
    peer.pump(Duration::from_millis(500));
    assert_eq!(d["values"]["frames"], N.to_string(), "{d}");
    assert_eq!(d["values"]["frames_dropped"], "0", "{d}");
    assert_eq!(d["values"]["frames_invalid"], "0", "{d}");
    // Frames published before rospy had connected are not delivered (no latching on an
    // image topic): the rest must all arrive.
    let images = peer.events("image");
    assert!(!images.is_empty(), "no image received");
    let first = {
        let data = std::fs::read(images[0]["file"].as_str().unwrap()).unwrap();
        drawn_index(&data)
    };
    assert!(
        first <= 5,
        "frames 0..{first} lost: the subscriber connected {:.1} s late",
        first as f64 / RATE
    );
    let stamps = check_images(&peer, first, N, tol, "camera", 0);
    for info in peer.events("info") {
        assert_eq!(
            info["K"],
            serde_json::json!(vec![0.0; 9]),
            "uncalibrated: {info}"
        );
    }
    let hz = rate(&stamps);
    eprintln!(
        "video ({codec}, tolerance {tol}): frames {first}..{N} received of {N} published, \
         at {hz:.2} Hz (rate {RATE})"
    );
    assert!((hz - RATE).abs() < 0.1 * RATE, "{hz:.2} Hz");
    stop_cleanly(node, &log);
}

#[test]
fn ros1_bad_devices_are_reported_and_retried() {
    let core = Roscore::start();
    let dir = tempfile::tempdir().unwrap();
    let mut peer = rospy_peer(&core, &dir.path().join("got"));
    assert!(
        Path::new("/dev/video99").metadata().is_err(),
        "test assumes no /dev/video99"
    );
    let garbage = dir.path().join("garbage.avi");
    std::fs::write(
        &garbage,
        (0..200_000u32)
            .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
            .collect::<Vec<u8>>(),
    )
    .unwrap();
    let cases: [(&str, Vec<String>, &str, PathBuf); 2] = [
        (
            "camera_video99",
            vec!["device_path:=/dev/video99".into()],
            "no such device /dev/video99",
            dir.path().join("video99.log"),
        ),
        (
            "camera_garbage",
            vec![
                format!("file:={}", garbage.display()),
                "backend:=ffmpeg".into(),
            ],
            "garbage.avi",
            dir.path().join("garbage.log"),
        ),
    ];
    for (name, params, needle, log) in cases {
        let mut params = params.clone();
        params.push("diagnostics_period:=0.2".into());
        let mut node = camera_node(&core, name, &params, &log);
        peer.seen.clear();
        let d = wait_diag(&mut peer, name, "open failures on /diagnostics", |d| {
            d["values"]["open_failures"]
                .as_str()
                .and_then(|v| v.parse::<u32>().ok())
                .is_some_and(|n| n >= 3)
        });
        assert_eq!(d["level"], 2, "{d}");
        assert!(
            d["message"].as_str().unwrap().contains("no camera")
                && d["values"]["last_error"].as_str().unwrap().contains(needle),
            "{d}"
        );
        assert_eq!(d["values"]["frames"], "0", "{d}");
        assert!(!node.exited(), "camera_node exited on {params:?}");
        let text = read(&log);
        let errors = text.lines().filter(|l| l.contains("retrying")).count();
        eprintln!(
            "{params:?}: {} open failures, logged {errors} time(s): {}",
            d["values"]["open_failures"], d["values"]["last_error"]
        );
        assert!(text.contains(needle), "the error should say why:\n{text}");
        assert_eq!(
            errors, 1,
            "the same error logged once, not per retry:\n{text}"
        );
        assert!(peer.events("image").is_empty(), "an image was published");
        stop_cleanly(node, &log);
    }

    // Bad parameters: exit 2 with the reason, no panic.
    for (i, (param, needle)) in [
        ("backend:=bogus", "bad parameter: backend"),
        ("file:=/nonexistent/clip.avi", "no such file"),
        ("rate:=-5.0", "camera parameter rate"),
    ]
    .into_iter()
    .enumerate()
    {
        let log = dir.path().join(format!("param{i}.log"));
        let node = camera_node(
            &core,
            &format!("camera_param{i}"),
            &[param.to_string()],
            &log,
        );
        let out = node
            .wait_output(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("camera_node kept running with {param}"));
        let text = read(&log);
        assert_eq!(out.status.code(), Some(2), "{param}:\n{text}");
        assert!(text.contains(needle), "{param}:\n{text}");
        assert!(!text.contains("panicked"), "{text}");
    }
}
