//! radae_node's parameters set while it runs, over ROS 2, inside a network namespace this
//! test creates: an independent client (PyPI cyclonedds speaking rcl_interfaces'
//! SetParameters, GetParameters and ListParameters services, what `ros2 param` does) changes
//! eq. 5's thresholds and `paused`, and the node's next moves show it. The test itself plays
//! the camera (images on camera/image_raw) and safety_node (a completed move_status for each
//! move_command).
//!
//! radae_node starts with mu1 = mu2 = 1.0: no move is above mu1, so eq. 5 draws among all
//! (rule RANDOM_ALL). Setting mu1 = mu2 = 0.0 makes every move a candidate above mu2
//! (rule RANDOM_CONFIDENT). Bad values are refused with a reason and change nothing.

use crate::support;

use crate::support::*;
use radae_nav::ros::msg::radae_nav::{MoveCommand, MoveStatus, NavAction};
use radae_nav::ros::msg::sensor_msgs;
use radae_nav::ros::{convert, Backend, Node, Qos};
use serde_json::{json, Value};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

#[test]
fn ros2_parameters_set_at_run_time_by_cyclonedds() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("params-ros2"),
        Duration::from_secs(240),
        &[],
        inside_namespace,
    );
}

/// Runs the cyclonedds parameter client on `ops` in the default (Enhanced) mapping.
fn param_client(ops: Value) -> Vec<Value> {
    support::param_client("/radae_node", "enhanced", 30, &ops).unwrap_or_else(|e| panic!("{e}"))
}

fn image(stamp: radae_nav::ros::msg::builtin_interfaces::Time, k: u8) -> sensor_msgs::Image {
    let (w, h) = (128u32, 96u32);
    sensor_msgs::Image {
        header: convert::header(stamp, "camera"),
        height: h,
        width: w,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: w * 3,
        data: (0..w * h * 3)
            .map(|i| (i % 251) as u8 ^ k.wrapping_mul(13))
            .collect(),
    }
}

/// The camera and safety_node radae_node expects: frames at 10 Hz; each move commanded
/// completes 0.7 s later. Every action seen goes to `actions`.
fn drive(node: &Node, stop: &AtomicBool, actions: &Mutex<Vec<NavAction>>) {
    let images = node
        .publisher::<sensor_msgs::Image>("/camera/image_raw", Qos::sensor_data())
        .unwrap();
    let statuses = node
        .publisher::<MoveStatus>("/radae/move_status", Qos::default().with_depth(50))
        .unwrap();
    let commands = node
        .subscribe::<MoveCommand>("/radae/move_command", Qos::default().with_depth(50))
        .unwrap();
    let acts = node
        .subscribe::<NavAction>("/radae/action", Qos::default().with_depth(50))
        .unwrap();
    let mut moving: Option<(MoveCommand, Instant)> = None;
    let mut k = 0u8;
    let mut next_frame = Instant::now();
    while !stop.load(Ordering::SeqCst) {
        if Instant::now() >= next_frame {
            next_frame += Duration::from_millis(100);
            k = k.wrapping_add(1);
            images.publish(image(node.now(), k)).unwrap();
        }
        for c in commands.drain() {
            moving = Some((c, Instant::now()));
        }
        if let Some((c, t)) = &moving {
            if t.elapsed() >= Duration::from_millis(700) {
                statuses
                    .publish(MoveStatus {
                        header: convert::header(node.now(), "base_link"),
                        episode: c.episode,
                        r#move: c.r#move,
                        status: MoveStatus::STATUS_COMPLETED,
                        detail: String::new(),
                    })
                    .unwrap();
                moving = None;
            }
        }
        actions.lock().unwrap().extend(acts.drain());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn rules(actions: &Mutex<Vec<NavAction>>) -> Vec<u8> {
    actions.lock().unwrap().iter().map(|a| a.rule).collect()
}

/// Waits until `done(rules seen)`; panics with `what` after `timeout`.
fn wait_rules(
    actions: &Mutex<Vec<NavAction>>,
    radae: &mut Peer,
    timeout: Duration,
    what: &str,
    done: impl Fn(&[u8]) -> bool,
) {
    let end = Instant::now() + timeout;
    loop {
        let r = rules(actions);
        if done(&r) {
            return;
        }
        assert!(
            !radae.exited(),
            "radae_node exited while waiting for {what}"
        );
        assert!(Instant::now() < end, "{what}: rules seen {r:?}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn inside_namespace() {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_radae_node"));
    cmd.env("ROS_VERSION", "2")
        .args(["--ros-args", "-r", "__node:=radae_node"])
        .args(["-p", "seed:=3", "-p", "selection.mu1:=1.0"])
        .args(["-p", "selection.mu2:=1.0"])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let mut radae = Peer::spawn("radae_node", &mut cmd);
    let node = Node::init_with("params_ros2_driver", Backend::Ros2, &["driver".to_string()])
        .expect("driver node");
    let stop = AtomicBool::new(false);
    let actions = Mutex::new(Vec::new());
    let t0 = Instant::now();
    std::thread::scope(|s| {
        s.spawn(|| drive(&node, &stop, &actions));
        let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            checks(&actions, &mut radae)
        }));
        stop.store(true, Ordering::SeqCst);
        if let Err(e) = result {
            std::panic::resume_unwind(e);
        }
    });
    println!("parameters test: {:.1?} in all", t0.elapsed());
    let status = interrupt(radae, Duration::from_secs(10)).expect("radae_node stops on SIGINT");
    assert!(status.success(), "radae_node exit: {status}");
}

fn checks(actions: &Mutex<Vec<NavAction>>, radae: &mut Peer) {
    let first = NavAction::RULE_FIRST;
    let all = NavAction::RULE_RANDOM_ALL;
    let confident = NavAction::RULE_RANDOM_CONFIDENT;
    // Start-up thresholds 1.0 / 1.0: after the first move (S), eq. 5 draws among all.
    wait_rules(actions, radae, Duration::from_secs(60), "3 moves", |r| {
        r.len() >= 4
    });
    let r = rules(actions);
    assert_eq!(r[0], first, "{r:?}");
    assert!(r[1..].iter().all(|&x| x == all), "{r:?}");

    let t = Instant::now();
    let out = param_client(json!([
        {"op": "list"},
        {"op": "get", "names": ["selection.mu1", "selection.mu2", "paused", "seed"]},
        {"op": "set", "params": [["selection.mu2", "double", 1.5]]},
        {"op": "set", "params": [["selection.mu1", "double", 0.0], ["selection.mu2", "double", 0.0]]},
        {"op": "set", "params": [["selection.mu1", "double", 0.5]]},
        {"op": "set", "params": [["selection.mu1", "string", "high"]]},
        {"op": "set", "params": [["seed", "integer", 9]]},
        {"op": "get", "names": ["selection.mu1", "selection.mu2", "seed"]},
    ]));
    println!("parameter client (8 calls): {:.2?}", t.elapsed());
    let n_set = rules(actions).len();
    for v in &out {
        println!("  {v}");
    }
    assert_eq!(out.len(), 8);
    let names: Vec<&str> = out[0]["names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    for n in ["selection.mu1", "selection.mu2", "paused", "seed"] {
        assert!(names.contains(&n), "list_parameters lacks {n}: {names:?}");
    }
    assert_eq!(
        out[1]["values"],
        json!([
            {"type": "double", "value": 1.0},
            {"type": "double", "value": 1.0},
            {"type": "bool", "value": false},
            {"type": "integer", "value": 3},
        ])
    );
    let r = support::set_results(&out[2]);
    assert!(!r[0].0 && r[0].1.contains("selection.mu2"), "{r:?}");
    assert_eq!(
        support::set_results(&out[3]),
        vec![(true, String::new()), (true, String::new())]
    );
    let r = support::set_results(&out[4]);
    assert!(
        !r[0].0 && r[0].1.contains("mu1"),
        "mu1 above mu2 accepted: {r:?}"
    );
    assert!(
        !support::set_results(&out[5])[0].0,
        "a string accepted for mu1"
    );
    let r = support::set_results(&out[6]);
    assert!(!r[0].0 && r[0].1.contains("restart"), "{r:?}");
    assert_eq!(
        out[7]["values"],
        json!([
            {"type": "double", "value": 0.0},
            {"type": "double", "value": 0.0},
            {"type": "integer", "value": 3},
        ]),
        "refused sets changed nothing"
    );

    // The next decisions use the new thresholds: every move is a candidate above mu2. One
    // move may already have been decided while the client ran.
    wait_rules(
        actions,
        radae,
        Duration::from_secs(30),
        "3 moves with the new thresholds",
        |r| r.len() >= n_set + 4,
    );
    let r = rules(actions);
    let after = &r[n_set..];
    assert!(after[0] == confident || after[0] == all, "{r:?}");
    assert!(after[1..].iter().all(|&x| x == confident), "{r:?}");

    // `paused` holds the next move at once, and releasing it lets the moves go on.
    let out = param_client(json!([{"op": "set", "params": [["paused", "bool", true]]}]));
    assert_eq!(support::set_results(&out[0]), vec![(true, String::new())]);
    let held = rules(actions).len();
    std::thread::sleep(Duration::from_secs(3));
    let r = rules(actions);
    assert!(r.len() <= held + 1, "moves went on while paused: {r:?}");
    assert!(!radae.exited(), "radae_node exited while paused");
    let paused_at = r.len();
    let out = param_client(json!([{"op": "set", "params": [["paused", "bool", false]]}]));
    assert_eq!(support::set_results(&out[0]), vec![(true, String::new())]);
    wait_rules(
        actions,
        radae,
        Duration::from_secs(30),
        "moves after resuming",
        |r| r.len() >= paused_at + 2,
    );
    println!(
        "{} actions; thresholds changed after {n_set}, paused at {paused_at}",
        rules(actions).len()
    );
}
