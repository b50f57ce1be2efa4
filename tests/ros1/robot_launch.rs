//! ROS 1's robot.launch run by Debian's roslaunch (ros_comm 1.15.15) on a private roscore,
//! as its ROS 2 twin runs in tests/ros_tools/ros2_launch.rs: camera_node plays a video file
//! (`camera_file:=`), hokuyo_node reads the Hokuyo emulator (UTM-30LX) on a pty, with
//! safety_node and radae_node, all found through a catkin-like prefix of the cargo-built
//! binaries (feature camera), as an install space holds them.
//!
//! Checked: every node registered (rosnode list), scans at 40 Hz with 1081 beams and 160x120
//! bgr8 images at camera_node's 30 Hz (by their stamps, through a subscriber in the test),
//! the `file` parameter on the master, and SIGINT to roslaunch ends every node within 5 s
//! (radae_node writing its checkpoint). Run: `cargo test --features camera --test
//! robot_launch_ros1`.
#![cfg(feature = "camera")]

use crate::support::*;
use radae_nav::ros::msg::sensor_msgs::{Image, LaserScan};
use radae_nav::ros::{Backend, Node, Qos};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant, SystemTime};

fn secs(t: &radae_nav::ros::msg::builtin_interfaces::Time) -> f64 {
    f64::from(t.sec) + f64::from(t.nanosec) * 1e-9
}

/// Messages per second by their stamps.
fn rate(stamps: &[f64]) -> f64 {
    (stamps.len() - 1) as f64 / (stamps[stamps.len() - 1] - stamps[0])
}

#[test]
fn ros1_robot_launch_runs_on_the_emulator_and_a_video() {
    // In-process rosrust: one node per process, its master from the environment.
    isolated(Isolation::Process, Duration::from_secs(300), &[], || {
        require("roslaunch");
        require("rosnode");
        let core = Roscore::start();
        let dir = tempfile::tempdir().unwrap();
        let prefix = catkin_prefix(
            dir.path(),
            &[
                ("camera_node", env!("CARGO_BIN_EXE_camera_node")),
                ("hokuyo_node", env!("CARGO_BIN_EXE_hokuyo_node")),
                ("safety_node", env!("CARGO_BIN_EXE_safety_node")),
                ("radae_node", env!("CARGO_BIN_EXE_radae_node")),
            ],
        );
        let video = dir.path().join("clip.avi");
        camera_frames::write_small_video(&video, 900);
        let ckpt = dir.path().join("robot ckpt").join("radae.ckpt");
        std::fs::create_dir_all(ckpt.parent().unwrap()).unwrap();
        let pty = dir.path().join("hokuyo");
        let emulator =
            hokuyo_emulator_on_pty(Path::new(env!("CARGO_BIN_EXE_hokuyo_emulator")), &pty);

        core.export_env();
        let node = Node::init_with("robot_launch_monitor", Backend::Ros1, &[]).expect("monitor");
        let scans = node
            .subscribe::<LaserScan>("/scan", Qos::default().with_depth(2000))
            .unwrap();
        let images = node
            .subscribe::<Image>("/camera/image_raw", Qos::default().with_depth(2000))
            .unwrap();

        let log = dir.path().join("roslaunch.log");
        let out = std::fs::File::create(&log).unwrap();
        let mut cmd = core.command("roslaunch");
        cmd.env("CMAKE_PREFIX_PATH", &prefix)
            .env("ROS_PACKAGE_PATH", prefix.join("share"))
            .env("ROS_VERSION", "1")
            .env("ROS_DISTRO", "noetic")
            .env("ROS_ETC_DIR", "/etc/ros")
            .env("ROS_ROOT", "/usr/share/ros")
            .env("OPENCV_LOG_LEVEL", "ERROR")
            .args(["radae_nav", "robot.launch"])
            .arg(format!("hokuyo_port:={}", pty.display()))
            .arg(format!("camera_file:={}", video.display()))
            .arg(format!("checkpoint:={}", ckpt.display()))
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out);
        let launch = Peer::spawn("roslaunch robot.launch", &mut cmd);
        let text = || std::fs::read_to_string(&log).unwrap_or_default();

        // Every node registered with the master.
        let want = [
            "/camera_node",
            "/hokuyo_node",
            "/safety_node",
            "/radae_node",
        ];
        let end = Instant::now() + Duration::from_secs(60);
        loop {
            let o = core.tool("rosnode", &["list"]);
            let listed = String::from_utf8_lossy(&o.stdout).into_owned();
            if want.iter().all(|n| listed.lines().any(|l| l == *n)) {
                break;
            }
            assert!(
                Instant::now() < end,
                "nodes missing from rosnode list:\n{listed}\n{}",
                text()
            );
            std::thread::sleep(Duration::from_millis(500));
        }
        let file = core.tool("rosparam", &["get", "/camera_node/file"]);
        assert_eq!(
            String::from_utf8_lossy(&file.stdout).trim(),
            video.to_str().unwrap()
        );

        // Flowing, then measured over 5 s by their stamps.
        let end = Instant::now() + Duration::from_secs(60);
        let (mut s, mut i) = (Vec::new(), Vec::new());
        while (s.len() < 40 || i.len() < 30) && Instant::now() < end {
            s.extend(scans.drain());
            i.extend(images.drain());
            std::thread::sleep(Duration::from_millis(50));
        }
        assert!(
            s.len() >= 40 && i.len() >= 30,
            "{} scans, {} images:\n{}",
            s.len(),
            i.len(),
            text()
        );
        std::thread::sleep(Duration::from_secs(5));
        let s: Vec<LaserScan> = scans.drain();
        let i: Vec<Image> = images.drain();
        let scan_hz = rate(&s.iter().map(|m| secs(&m.header.stamp)).collect::<Vec<_>>());
        let image_hz = rate(&i.iter().map(|m| secs(&m.header.stamp)).collect::<Vec<_>>());
        eprintln!(
            "scans {scan_hz:.1} Hz ({}), images {image_hz:.1} Hz ({})",
            s.len(),
            i.len()
        );
        assert!(
            (36.0..44.0).contains(&scan_hz),
            "UTM-30LX at {scan_hz:.1} Hz"
        );
        assert!(
            (27.0..33.0).contains(&image_hz),
            "camera_node at {image_hz:.1} Hz"
        );
        assert!(s.len() >= 150 && i.len() >= 100);
        assert!(s
            .iter()
            .all(|m| m.ranges.len() == 1081 && m.header.frame_id == "laser"));
        assert!(i.iter().all(|m| (
            m.width,
            m.height,
            m.encoding.as_str(),
            m.header.frame_id.as_str()
        ) == (160, 120, "bgr8", "camera")));

        // SIGINT to roslaunch: every node gone within 5 s, the checkpoint written.
        // roslaunch prints "process[camera_node-1]: started with pid [1234]".
        let pids: Vec<u32> = text()
            .lines()
            .filter_map(|l| {
                l.split("started with pid [")
                    .nth(1)?
                    .split(']')
                    .next()?
                    .parse()
                    .ok()
            })
            .collect();
        assert_eq!(pids.len(), 4, "{}", text());
        let sent = SystemTime::now();
        let t0 = Instant::now();
        let status = interrupt(launch, Duration::from_secs(20)).expect("roslaunch ignored SIGINT");
        eprintln!("roslaunch ended {:?} after SIGINT: {status}", t0.elapsed());
        assert!(
            t0.elapsed() <= Duration::from_secs(5),
            "roslaunch and its nodes took {:?}",
            t0.elapsed()
        );
        for pid in pids {
            assert!(
                !Path::new(&format!("/proc/{pid}")).exists(),
                "node {pid} outlived roslaunch"
            );
        }
        let modified = std::fs::metadata(&ckpt)
            .and_then(|m| m.modified())
            .unwrap_or_else(|e| panic!("no checkpoint: {e}\n{}", text()));
        assert!(modified >= sent, "radae_node wrote no checkpoint on SIGINT");
        let t = text();
        assert!(!t.contains("process has died"), "{t}");
        assert!(!t.contains("panicked"), "{t}");
        drop(emulator);
    });
}
