//! camera_node end to end on ROS 2 (ros2-client; feature `camera`), inside a network
//! namespace this test creates and deletes, with PyPI cyclonedds as the independent
//! subscriber (tests/support/driver_peer_ros2.py), which saves every image it receives.
//!
//! - Video (VideoWriter, lossless FFV1 when Debian's FFmpeg has it) at 10 Hz: the frames
//!   published once discovery matched the peer arrive in order on the best-effort topic,
//!   none skipped, each equal to the frame written (its index is drawn in it), 640x480 bgr8
//!   in `frame_id`, each with the camera_info of the calibration YAML and the same stamp.
//! - Image sequence plugged in late: the node retries while it is missing (ERROR on
//!   /diagnostics), then plays every frame, pixel-exact; SIGINT ends it with exit 0.
//!
//! Run: `cargo test --features camera --test ros2 camera_node::`.
#![cfg(feature = "camera")]

use crate::support::camera_frames::*;
use crate::support::*;
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ros2_camera_node_video_and_late_sequence() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("camera-ros2"),
        Duration::from_secs(240),
        &[],
        inside_namespace,
    );
}

/// The cyclonedds peer in camera mode, saving images under `out`, up.
fn peer(out: &Path) -> JsonLines {
    std::fs::create_dir_all(out).unwrap();
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/driver_peer_ros2.py"))
        .arg("camera")
        .arg(out)
        .arg("200")
        .stderr(Stdio::inherit());
    let mut p = JsonLines::spawn("cyclonedds camera peer", &mut cmd);
    p.wait_event("ready", Duration::from_secs(30), "cyclonedds peer up");
    p
}

fn check_calibrated(peer: &JsonLines) {
    let infos = peer.events("info");
    assert!(!infos.is_empty(), "no camera_info");
    for info in infos {
        assert_eq!(info["distortion_model"], "plumb_bob", "{info}");
        assert_eq!(info["k"][0].as_f64(), Some(812.4617), "{info}");
        assert_eq!(info["k"][5].as_f64(), Some(244.3291), "{info}");
        assert_eq!(info["d"][0].as_f64(), Some(-0.3717), "{info}");
        assert_eq!(info["p"][2].as_f64(), Some(319.8), "{info}");
    }
}

fn first_index(peer: &JsonLines) -> usize {
    let images = peer.events("image");
    assert!(!images.is_empty(), "no image received");
    drawn_index(&std::fs::read(images[0]["file"].as_str().unwrap()).unwrap())
}

fn inside_namespace() {
    let dir = tempfile::tempdir().unwrap();
    let calib = dir.path().join("firefly.yaml");
    std::fs::write(&calib, CALIBRATION).unwrap();
    let calib_url = format!("camera_info_url:=file://{}", calib.display());

    // --- A video, played once at 10 Hz.
    const N: usize = 40;
    const RATE: f64 = 10.0;
    let video = dir.path().join("clip.avi");
    let (codec, tol) = write_video(&video, N);
    let mut p = peer(&dir.path().join("video"));
    let log = dir.path().join("video.log");
    let t0 = Instant::now();
    let node = ros2_node_logged(
        env!("CARGO_BIN_EXE_camera_node"),
        "camera_node",
        &[
            format!("file:={}", video.display()),
            "backend:=ffmpeg".into(),
            format!("rate:={RATE}"),
            "frame_id:=test_camera".into(),
            calib_url.clone(),
            "diagnostics_period:=0.2".into(),
        ],
        &log,
    );
    p.wait_event("matched", Duration::from_secs(30), "camera topics matched");
    let matched = t0.elapsed();
    let d = wait_diag(&mut p, "camera_node", "playback of the video ends", |d| {
        d["values"]["state"] == "Ended"
    });
    p.pump(Duration::from_millis(1000));
    assert_eq!(d["values"]["frames"], N.to_string(), "{d}");
    assert_eq!(d["values"]["frames_dropped"], "0", "{d}");
    assert_eq!(d["values"]["frames_invalid"], "0", "{d}");
    // Frames published before discovery matched the peer are not delivered (volatile
    // durability, as for any ROS 2 sensor topic): all later ones must arrive.
    let first = first_index(&p);
    assert!(
        first <= 10,
        "frames 0..{first} lost: discovery took {:.1} s",
        first as f64 / RATE
    );
    let stamps = check_images(&p, first, N, tol, "test_camera", (N - first) / 10);
    check_calibrated(&p);
    let hz = rate(&stamps);
    println!(
        "ROS 2 video ({codec}, tolerance {tol}): matched {matched:?} after start; frames \
         {first}..{N} received of {N} published, at {hz:.2} Hz (rate {RATE})"
    );
    assert!((hz - RATE).abs() < 0.1 * RATE, "{hz:.2} Hz");
    stop_cleanly(node, &log);
    drop(p);

    // --- An image sequence that appears after the node started.
    const M: usize = 20;
    let seq = dir.path().join("seq");
    let mut p = peer(&dir.path().join("seq_got"));
    let log = dir.path().join("seq.log");
    let mut node = ros2_node_logged(
        env!("CARGO_BIN_EXE_camera_node"),
        "camera_seq",
        &[
            format!("file:={}", seq.join("f%04d.png").display()),
            "rate:=15.0".into(),
            "frame_id:=test_camera".into(),
            calib_url,
            "diagnostics_period:=0.2".into(),
        ],
        &log,
    );
    p.wait_event("matched", Duration::from_secs(30), "camera topics matched");
    let d = wait_diag(&mut p, "camera_seq", "the missing sequence reported", |d| {
        d["level"] == 2 && d["values"]["open_failures"].as_str() != Some("0")
    });
    assert!(d["message"].as_str().unwrap().contains("no camera"), "{d}");
    assert!(p.events("image").is_empty());
    assert!(
        !node.exited(),
        "camera_node exited while the camera was missing"
    );
    // Discovery of camera_info may trail the image topic's a little: let both settle.
    std::thread::sleep(Duration::from_millis(500));
    write_sequence(&seq, M);
    let d = wait_diag(&mut p, "camera_seq", "playback of the sequence ends", |d| {
        d["values"]["state"] == "Ended"
    });
    p.pump(Duration::from_millis(1000));
    assert_eq!(d["values"]["frames"], M.to_string(), "{d}");
    let stamps = check_images(&p, 0, M, 0, "test_camera", M / 10);
    let infos: Vec<&Value> = p.events("info");
    assert!(
        infos.len() <= M && infos.len() + M / 10 >= M,
        "one camera_info per frame: {} of {M}",
        infos.len()
    );
    check_calibrated(&p);
    let text = read(&log);
    assert!(
        text.contains("cannot open") && text.contains("retrying"),
        "{text}"
    );
    println!(
        "ROS 2 sequence: {M} of {M} frames pixel-exact at {:.2} Hz (rate 15)",
        rate(&stamps)
    );
    stop_cleanly(node, &log);
}
