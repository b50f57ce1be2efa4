//! ROS 2 smoke test of the node layer against an independent DDS (PyPI cyclonedds): a node on
//! `radae_nav::ros::Node` (ros2-client backend) publishes a custom message the peer receives,
//! receives a 640x480 image the peer publishes, reads `--ros-args` parameters and a params
//! file, follows /clock in simulated time, honours namespace and remap arguments, and its logs
//! reach /rosout.
//!
//! DDS multicasts on every interface, so the test re-runs itself inside a network namespace
//! with only loopback, created here and deleted afterwards (also on failure).

use crate::support::*;
use radae_nav::ros::msg::radae_nav::NavAction;
use radae_nav::ros::msg::sensor_msgs;
use radae_nav::ros::{convert, Backend, Node, Qos};
use std::fs::File;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ros2_node_talks_to_cyclonedds() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("ros2"),
        Duration::from_secs(90),
        &[],
        inside_namespace,
    );
}

fn inside_namespace() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("params.yaml");
    std::fs::write(
        &params,
        "/robot/smoke:\n  ros__parameters:\n    world: corridor\n    net:\n      lr: 3\n",
    )
    .unwrap();
    let peer_out = dir.path().join("peer.json");
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/dds_peer.py"))
        .arg("40")
        .stdout(File::create(&peer_out).unwrap())
        .stderr(Stdio::inherit());
    let mut peer = Peer::spawn("cyclonedds peer", &mut cmd);

    let args: Vec<String> = [
        "radae_ros2_smoke",
        "--own-flag",
        "--ros-args",
        "-r",
        "__node:=smoke",
        "-r",
        "__ns:=/robot",
        "-r",
        "image:=/camera/image_raw",
        "-p",
        "rate:=7.5",
        "-p",
        "use_sim_time:=true",
        "--params-file",
        params.to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let node = Node::init_with("radae_ros2_smoke", Backend::Ros2, &args).expect("ROS 2 node");
    assert_eq!(node.backend(), Backend::Ros2);
    assert_eq!(node.name(), "/robot/smoke");
    assert_eq!(node.param::<f64>("rate").unwrap(), Some(7.5));
    assert_eq!(
        node.param::<String>("world").unwrap().as_deref(),
        Some("corridor")
    );
    assert_eq!(node.param::<f64>("net.lr").unwrap(), Some(3.0));
    assert_eq!(node.param_or("missing", 11_u32).unwrap(), 11);
    assert!(node.param::<u32>("world").is_err(), "a string is not a u32");
    assert!(node.use_sim_time());

    let images = node
        .subscribe::<sensor_msgs::Image>("image", Qos::default())
        .unwrap();
    assert_eq!(images.topic(), "/camera/image_raw");
    let actions = node
        .publisher::<NavAction>("radae/action", Qos::default())
        .unwrap();
    assert_eq!(actions.topic(), "/robot/radae/action");

    let mut action = NavAction {
        header: convert::header(Default::default(), "base_link"),
        episode: 1,
        r#move: NavAction::MOVE_LEFT,
        rule: NavAction::RULE_RANDOM_CONFIDENT,
        probabilities: [0.25, 0.5, 0.75],
    };
    let (mut frame, mut sim_time) = (None, None);
    let end = Instant::now() + Duration::from_secs(45);
    while !peer.exited() && Instant::now() < end {
        if let Some(img) = images.try_recv() {
            frame = Some(convert::image_from_msg(&img).expect("a valid image"));
        }
        let now = node.now();
        if now.sec == 1234 {
            sim_time = Some(now);
        }
        if frame.is_some() && sim_time.is_some() {
            // Tells the peer we have what we wanted.
            action.episode = 42;
        }
        action.header.stamp = now;
        actions.publish(action.clone()).unwrap();
        node.info("ros2 smoke: still here");
        std::thread::sleep(Duration::from_millis(100));
    }
    let frame = frame.expect("no image from the cyclonedds peer");
    assert_eq!((frame.width, frame.height), (640, 480));
    assert!(frame
        .data
        .iter()
        .enumerate()
        .all(|(i, &b)| b as usize == (i * 31) % 251));
    let t = sim_time.expect("node time never followed /clock");
    assert_eq!((t.sec, t.nanosec), (1234, 500));

    let out = peer
        .wait_output(Duration::from_secs(10))
        .expect("peer did not exit");
    assert!(out.status.success(), "the cyclonedds peer failed");
    let seen: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&peer_out).unwrap()).expect("peer report");
    let last = seen["actions"]
        .as_array()
        .and_then(|a| a.last())
        .cloned()
        .unwrap_or_else(|| panic!("the peer received no NavAction: {seen}"));
    assert_eq!(last["episode"], 42, "{seen}");
    assert_eq!(last["move"], 0);
    assert_eq!(last["rule"], 2);
    assert_eq!(last["probabilities"], serde_json::json!([0.25, 0.5, 0.75]));
    assert_eq!(last["frame_id"], "base_link");
    let log = seen["logs"]
        .as_array()
        .and_then(|a| a.last())
        .cloned()
        .unwrap_or_else(|| panic!("no log of ours on /rosout: {seen}"));
    assert_eq!(log["name"], "smoke");
    assert_eq!(log["level"], 20, "rcl_interfaces/Log INFO");
}
