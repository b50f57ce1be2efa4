//! ROS 2 conformance of the generated messages: the CDR bytes we put on the wire (the same
//! serializer ros2-client uses) equal what PyPI rosbags serializes for the same values, for
//! all of the package's messages and the standard ones the nodes send; and our full ROS 2
//! definitions (the future MCAP schemas) parse in rosbags to the types it knows.

use crate::support::*;
use radae_nav::ros::msg::builtin_interfaces::Time;
use radae_nav::ros::msg::{
    diagnostic_msgs, from_cdr, geometry_msgs, radae_nav as nav, rosgraph_msgs, sensor_msgs,
    std_msgs, tf2_msgs, to_cdr,
};
use radae_nav::ros::{convert, Message};
use radae_nav::sensors::RgbFrame;
use std::process::Command;

fn header(sec: i32, frame: &str) -> std_msgs::Header {
    std_msgs::Header {
        stamp: Time {
            sec,
            nanosec: 123_456_789,
        },
        frame_id: frame.to_string(),
    }
}

struct Samples(Vec<serde_json::Value>);

impl Samples {
    /// Records `m` with its CDR bytes, after checking our own decode round-trips.
    fn add<M: Message>(&mut self, m: M) {
        let cdr = to_cdr(&m).expect("serialize");
        let back: M = from_cdr(&cdr).expect("deserialize our own bytes");
        assert_eq!(back, m, "{} does not round-trip", M::TYPE_NAME);
        let hex: String = cdr.iter().map(|b| format!("{b:02x}")).collect();
        self.0.push(serde_json::json!({
            "type": M::TYPE_NAME.replacen('/', "/msg/", 1),
            "value": serde_json::to_value(&m).unwrap(),
            "cdr": hex,
            "msgdef": M::ROS2_DEFINITION,
        }));
    }
}

#[test]
fn cdr_bytes_match_rosbags() {
    let python = pypi_python();
    require_python(&python, &["rosbags.typesys", "numpy"]);
    let mut s = Samples(Vec::new());

    // The package's own messages, with values that exercise alignment after u8/strings.
    s.add(nav::BumpEvent {
        header: header(17, "base_link"),
        distance: 0.25,
        bearing: -0.5,
        interrupted_move: nav::BumpEvent::MOVE_RIGHT,
    });
    s.add(nav::NavAction {
        header: header(18, ""),
        episode: 42,
        r#move: nav::NavAction::MOVE_STRAIGHT,
        rule: nav::NavAction::RULE_LEAST_CONFIDENT,
        probabilities: [0.125, 0.75, 0.5],
    });
    s.add(nav::NetworkStatus {
        header: header(19, "x"),
        model: "RA-DAE".into(),
        episode: 7,
        layer_sizes: vec![256, 128, 64],
        last_adaptation: "merge".into(),
        adapted_layer: -1,
        l_gen: 0.031_25,
        l_disc: 1.5,
        q_values: vec![0.1, -0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9],
    });
    s.add(nav::EpisodeResult {
        header: header(20, "odom"),
        episode: 99,
        r#move: nav::EpisodeResult::MOVE_LEFT,
        collided: true,
        weighted_bump: 0.875,
        l_nw: 12.0,
        l_w: 8.5,
        train_ms: 3.25,
        predict_ms: 0.5,
    });
    s.add(nav::MoveCommand {
        header: header(21, "base_link"),
        episode: 3,
        r#move: nav::MoveCommand::MOVE_RIGHT,
    });
    s.add(nav::MoveStatus {
        header: header(22, "base_link"),
        episode: 3,
        r#move: nav::MoveStatus::MOVE_LEFT,
        status: nav::MoveStatus::STATUS_REVERSE_FAILED,
        detail: "obstacle behind: 0.12 m (ü)".into(),
    });

    // The standard messages the nodes publish and subscribe.
    s.add(sensor_msgs::LaserScan {
        header: header(23, "laser"),
        angle_min: -2.09,
        angle_max: 2.09,
        angle_increment: 0.006_13,
        time_increment: 1.7e-5,
        scan_time: 0.1,
        range_min: 0.02,
        range_max: 5.6,
        // Finite only: the values reach rosbags as JSON, which has no inf or NaN.
        ranges: vec![1.0, 2.5, 5.6, 0.03, 5.0],
        intensities: vec![],
    });
    let frame = RgbFrame {
        stamp: 24.5,
        width: 5,
        height: 3,
        data: (0..45).map(|i| (i * 7) as u8).collect(),
    };
    s.add(convert::image_to_msg(&frame, "camera"));
    s.add(sensor_msgs::Image {
        encoding: "mono8".into(),
        step: 3,
        width: 3,
        height: 1,
        is_bigendian: 1,
        data: vec![1, 2, 3],
        header: header(25, "cam"),
    });
    s.add(convert::camera_info(
        Time {
            sec: 26,
            nanosec: 1,
        },
        "camera",
        640,
        480,
        1.2,
    ));
    let odom = radae_nav::sensors::Odometry {
        stamp: 27.25,
        pose: radae_nav::geometry::Pose2D::new(1.5, -0.5, 0.3),
        twist: radae_nav::geometry::Twist::new(0.2, 0.1),
    };
    let mut o = convert::odometry_to_msg(&odom, "odom", "base_link");
    o.pose.covariance[0] = 0.01;
    o.twist.covariance[35] = 0.02;
    s.add(o);
    s.add(convert::twist_to_msg(&radae_nav::geometry::Twist::new(
        0.3, -0.4,
    )));
    s.add(tf2_msgs::TFMessage {
        transforms: vec![
            convert::transform(
                Time {
                    sec: 28,
                    nanosec: 0,
                },
                "odom",
                "base_link",
                &radae_nav::geometry::Pose2D::new(1.0, 2.0, 0.5),
            ),
            geometry_msgs::TransformStamped::default(),
        ],
    });
    s.add(rosgraph_msgs::Clock {
        clock: Time {
            sec: 29,
            nanosec: 999_999_999,
        },
    });
    s.add(diagnostic_msgs::DiagnosticArray {
        header: header(30, ""),
        status: vec![diagnostic_msgs::DiagnosticStatus {
            level: diagnostic_msgs::DiagnosticStatus::WARN,
            name: "hokuyo_node: scan".into(),
            message: "stale".into(),
            hardware_id: "H1".into(),
            values: vec![diagnostic_msgs::KeyValue {
                key: "age".into(),
                value: "0.6".into(),
            }],
        }],
    });
    s.add(header(31, "frame"));

    let dir = tempfile::tempdir().unwrap();
    let samples = dir.path().join("samples.json");
    std::fs::write(&samples, serde_json::to_vec(&s.0).unwrap()).unwrap();
    let out = Command::new(&python)
        .arg(manifest_dir().join("tests/support/cdr_check.py"))
        .arg(&samples)
        .arg(manifest_dir().join("msg"))
        .output()
        .expect("run rosbags check");
    let report: Vec<serde_json::Value> = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "rosbags check printed no report ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert_eq!(report.len(), s.0.len());
    let bad: Vec<String> = report
        .iter()
        .filter(|r| r["equal"] != true)
        .map(|r| format!("{}: {}", r["type"], r["detail"]))
        .collect();
    assert!(
        bad.is_empty(),
        "CDR differs from rosbags:\n{}",
        bad.join("\n")
    );
    assert!(out.status.success());
}
