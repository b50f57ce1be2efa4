//! ROS 1 smoke test of the node layer against Debian's ROS 1 as the real peer: a node on
//! `radae_nav::ros::Node` (rosrust backend) publishes a standard and a custom message that
//! `rostopic echo` decodes, receives both kinds from `rostopic pub`, reads private parameters
//! set with `rosparam set`, follows simulated time from /clock, and its logs reach /rosout.
//! roscore runs on 127.0.0.1 and a free port; everything is stopped on the way out.
//!
//! One test per file: rosrust allows one node per process.

use crate::support::*;
use radae_nav::ros::msg::radae_nav::{MoveStatus, NavAction};
use radae_nav::ros::msg::{geometry_msgs, sensor_msgs};
use radae_nav::ros::{convert, Backend, Node, Qos};
use std::fs::File;
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A ROS 1 tool running in the background with its output going to `log`.
fn background(core: &Roscore, log: &Path, py: &Path, args: &[&str]) -> Peer {
    let mut cmd = core.command(args[0]);
    cmd.args(&args[1..])
        .env("PYTHONPATH", py)
        .stdin(Stdio::null())
        .stdout(File::create(log).unwrap())
        .stderr(File::create(log.with_extension("err")).unwrap());
    Peer::spawn(args[0], &mut cmd)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}

#[test]
fn ros1_node_talks_to_debian_ros() {
    // In-process rosrust: one node per process, its master from the environment.
    isolated(Isolation::Process, Duration::from_secs(120), &[], || {
        require("rostopic");
        require("rosparam");
        let core = Roscore::start();
        let dir = tempfile::tempdir().unwrap();
        let py = genpy_classes(&dir.path().join("py"));
        let node_name = "radae_ros1_smoke";
        for (k, v) in [
            ("rate", "7.5"),
            ("world", "corridor"),
            ("net/lr", "3"),
            ("/use_sim_time", "true"),
        ] {
            let key = if k.starts_with('/') {
                k.to_string()
            } else {
                format!("/{node_name}/{k}")
            };
            let out = core.tool("rosparam", &["set", &key, v]);
            assert!(out.status.success(), "rosparam set {key}: {out:?}");
        }

        let log = |n: &str| dir.path().join(format!("{n}.out"));
        let _echo_scan = background(
            &core,
            &log("scan"),
            &py,
            &["rostopic", "echo", "-n", "1", "/scan"],
        );
        let _echo_action = background(
            &core,
            &log("action"),
            &py,
            &["rostopic", "echo", "-n", "1", "/radae/action"],
        );
        let _echo_rosout = background(&core, &log("rosout"), &py, &["rostopic", "echo", "/rosout"]);
        let _clock = background(
            &core,
            &log("clock"),
            &py,
            &[
                "rostopic",
                "pub",
                "-r",
                "20",
                "/clock",
                "rosgraph_msgs/Clock",
                "clock: {secs: 1234, nsecs: 500}",
            ],
        );
        let _cmd = background(
            &core,
            &log("cmd"),
            &py,
            &[
                "rostopic",
                "pub",
                "-r",
                "5",
                "/cmd_vel",
                "geometry_msgs/Twist",
                "{linear: {x: 0.25}, angular: {z: -0.5}}",
            ],
        );
        let _status = background(
            &core,
            &log("status"),
            &py,
            &[
                "rostopic",
                "pub",
                "-r",
                "5",
                "/move_status",
                "radae_nav/MoveStatus",
                "{episode: 3, move: 2, status: 1, detail: 'bumped at 0.1 m'}",
            ],
        );

        core.export_env();
        let node = Node::init_with(node_name, Backend::Ros1, &[]).expect("ROS 1 node");
        assert_eq!(node.backend(), Backend::Ros1);
        assert_eq!(node.name(), format!("/{node_name}"));
        assert_eq!(node.param::<f64>("rate").unwrap(), Some(7.5));
        assert_eq!(
            node.param::<String>("world").unwrap().as_deref(),
            Some("corridor")
        );
        // Dotted names are nested ROS 1 parameters; an integer reads as a float.
        assert_eq!(node.param::<f64>("net.lr").unwrap(), Some(3.0));
        assert_eq!(node.param_or("missing", 11_u32).unwrap(), 11);
        assert!(node.param::<u32>("world").is_err(), "a string is not a u32");
        assert!(node.use_sim_time());

        let cmd = node
            .subscribe::<geometry_msgs::Twist>("cmd_vel", Qos::default())
            .unwrap();
        let status = node
            .subscribe::<MoveStatus>("/move_status", Qos::default())
            .unwrap();
        let scans = node
            .publisher::<sensor_msgs::LaserScan>("scan", Qos::sensor_data())
            .unwrap();
        let actions = node
            .publisher::<NavAction>("radae/action", Qos::default())
            .unwrap();
        let scan = convert::laser_scan_to_msg(
            &radae_nav::sensors::LaserScan {
                stamp: 1234.0,
                angle_min: -1.0,
                angle_max: 1.0,
                angle_increment: 1.0,
                range_min: 0.02,
                range_max: 5.5,
                ranges: vec![1.5, 2.5, 3.5],
                ..Default::default()
            },
            "laser",
        );
        let action = NavAction {
            episode: 42,
            r#move: NavAction::MOVE_RIGHT,
            rule: NavAction::RULE_SINGLE,
            probabilities: [0.25, 0.5, 0.75],
            ..Default::default()
        };

        let (mut got_cmd, mut got_status, mut sim_time) = (None, None, None);
        let end = Instant::now() + Duration::from_secs(45);
        loop {
            scans.publish(scan.clone()).unwrap();
            actions.publish(action.clone()).unwrap();
            node.info("ros1 smoke: still here");
            if let Some(m) = cmd.try_recv() {
                got_cmd = Some(m);
            }
            if let Some(m) = status.try_recv() {
                got_status = Some(m);
            }
            if node.now().sec == 1234 {
                sim_time = Some(node.now());
            }
            let done = got_cmd.is_some()
                && got_status.is_some()
                && sim_time.is_some()
                && read(&log("scan")).contains("range_max")
                && read(&log("action")).contains("probabilities")
                && read(&log("rosout")).contains("ros1 smoke: still here");
            if done || Instant::now() > end {
                break;
            }
            std::thread::sleep(Duration::from_millis(100));
        }

        let scan_out = read(&log("scan"));
        assert!(
            scan_out.contains("range_max: 5.5") && scan_out.contains("frame_id: \"laser\""),
            "rostopic echo /scan printed:\n{scan_out}\n{}",
            read(&log("scan").with_extension("err"))
        );
        assert!(scan_out.contains("ranges: [1.5, 2.5, 3.5]"), "{scan_out}");
        let action_out = read(&log("action"));
        assert!(
            action_out.contains("episode: 42")
                && action_out.contains("move: 2")
                && action_out.contains("probabilities: [0.25, 0.5, 0.75]"),
            "rostopic echo /radae/action printed:\n{action_out}\n{}",
            read(&log("action").with_extension("err"))
        );
        let rosout = read(&log("rosout"));
        assert!(
            rosout.contains("ros1 smoke: still here") && rosout.contains(node_name),
            "/rosout showed:\n{rosout}"
        );
        let c = got_cmd.expect("no Twist from rostopic pub /cmd_vel");
        assert_eq!((c.linear.x, c.angular.z), (0.25, -0.5));
        let s = got_status.expect("no MoveStatus from rostopic pub /move_status");
        assert_eq!(
            (s.episode, s.r#move, s.status, s.detail.as_str()),
            (3, 2, MoveStatus::STATUS_BUMPED, "bumped at 0.1 m")
        );
        let t = sim_time.expect("node time never followed /clock");
        assert_eq!((t.sec, t.nanosec), (1234, 500));
    });
}
