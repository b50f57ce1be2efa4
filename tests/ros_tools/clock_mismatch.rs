//! A node whose input is stamped on another clock than its own says so (issue 19, item 6):
//! within 2 s in /diagnostics, as an ERROR naming `use_sim_time`, and once in its log, where
//! before it held the robot still in silence (safety_node sat in Moving(Straight) publishing
//! zero cmd_vel with `time_since_last_scan` 1.8e9 s).
//!
//! Both ways round, on both ROS versions, with real peers as the simulator and the listener:
//! - ROS 2, in a network namespace: the rclpy simulator tests/support/ext_sim_ros2.py
//!   (genuine ROS 2 Jazzy rclpy) publishing /clock and sim-time stamps beside safety_node and
//!   radae_node started without `use_sim_time`; then the same simulator stamping on the wall
//!   clock with no /clock beside nodes on `use_sim_time`. It also reads /diagnostics.
//! - ROS 1, on Debian's roscore: the rospy simulator tests/support/ext_sim_ros1.py beside
//!   safety_node without `/use_sim_time`, then stamping on the wall clock with `/use_sim_time`
//!   true and no /clock; a rospy listener (tests/support/diag_listener_ros1.py) reads
//!   /diagnostics.

use crate::support::*;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

/// The error must be on /diagnostics within this long of the node running with its input
/// arriving (and its statuses heard), s.
const WITHIN: f64 = 2.0;
/// How long the nodes run after their first error: their logs must say it once.
const LINGER: Duration = Duration::from_secs(4);

/// What /diagnostics and the log showed for one node.
#[derive(Debug)]
struct Seen {
    node: &'static str,
    /// Wall clock (s since 1970) when the simulator's topic this node reads got its first
    /// subscriber: the node's input flows from then.
    input_from: Option<f64>,
    /// Wall clock when the listener discovered the node's /diagnostics publisher (ROS 2;
    /// statuses sent before are lost to it, the topic being volatile).
    heard_from: Option<f64>,
    /// Wall clock of the node's first status on /diagnostics.
    first_status: Option<f64>,
    /// Wall clock and message of the first ERROR status.
    error: Option<(f64, String)>,
    /// Log lines saying "clock mismatch".
    log_lines: usize,
}

/// What `node` (e.g. "/safety_node") showed: its statuses from the listener's lines, when
/// its input `topic` was matched from the simulator's, the mismatch lines of its `log`.
fn seen(
    listener: &JsonLines,
    sim: &JsonLines,
    node: &'static str,
    topic: &str,
    log: &Path,
) -> Seen {
    let mine: Vec<_> = listener
        .events("diag")
        .into_iter()
        .filter(|d| {
            d["name"]
                .as_str()
                .is_some_and(|n| n.starts_with(&format!("{node}:")))
        })
        .collect();
    let input_from = sim
        .events("matched")
        .iter()
        .find(|m| m["topic"] == topic)
        .and_then(|m| m["t"].as_f64());
    let heard_from = listener
        .events("diag_publisher")
        .iter()
        .find(|m| m["node"] == node)
        .and_then(|m| m["t"].as_f64());
    let first_status = mine.first().and_then(|d| d["t"].as_f64());
    let error = mine
        .iter()
        .find(|d| d["level"].as_u64() == Some(2))
        .map(|d| {
            (
                d["t"].as_f64().unwrap(),
                d["message"].as_str().unwrap().to_string(),
            )
        });
    let said = std::fs::read_to_string(log).unwrap_or_default();
    let log_lines = said
        .lines()
        .filter(|l| l.contains("clock mismatch"))
        .count();
    Seen {
        node,
        input_from,
        heard_from,
        first_status,
        error,
        log_lines,
    }
}

/// Waits until every node in `nodes` has an ERROR status, or `timeout`.
fn wait_errors(listener: &mut JsonLines, nodes: &[&str], timeout: Duration) {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        listener.wait_until(timeout, "an ERROR status from every node", |seen| {
            nodes
                .iter()
                .all(|n| {
                    seen.iter().any(|d| {
                        d["event"] == "diag"
                            && d["level"].as_u64() == Some(2)
                            && d["name"]
                                .as_str()
                                .is_some_and(|s| s.starts_with(&format!("{n}:")))
                    })
                })
                .then_some(())
        })
    }));
}

/// The checks on one node: an ERROR naming `use_sim_time` and `expect`, within [`WITHIN`] of
/// the latest of: its input's first subscriber, the listener discovering its /diagnostics
/// publisher, and its first status (the runner publishes statuses only once the task's
/// start() returned, and radae_node's start() may wait for a radae/move_command
/// subscriber before it reads any input); said once in its log.
fn check(s: &Seen, case: &str, expect: &str) {
    let delay = |t: Option<f64>| {
        s.error
            .as_ref()
            .zip(t)
            .map(|((e, _), t)| format!("{:.2} s", e - t))
    };
    println!(
        "{case}: {}: ERROR {} after its input was matched, {} after the listener found its \
         /diagnostics publisher, {} after its first status; {s:?}",
        s.node,
        delay(s.input_from).unwrap_or_else(|| "-".into()),
        delay(s.heard_from).unwrap_or_else(|| "-".into()),
        delay(s.first_status).unwrap_or_else(|| "-".into()),
    );
    let (at, msg) = s
        .error
        .as_ref()
        .unwrap_or_else(|| panic!("{case}: no ERROR status from {}", s.node));
    assert!(msg.contains("use_sim_time"), "{case}: {msg}");
    assert!(msg.contains(expect), "{case}: `{expect}` in {msg}");
    let from = s.input_from.expect("the simulator saw the node subscribe");
    let from = s.heard_from.map_or(from, |h| h.max(from));
    let from = s.first_status.map_or(from, |f| f.max(from));
    assert!(
        at - from <= WITHIN,
        "{case}: {} said it {:.2} s after it ran with its input (and could be heard)",
        s.node,
        at - from
    );
    assert_eq!(s.log_lines, 1, "{case}: {} logs the mismatch once", s.node);
}

/// One ROS 2 case: the simulator on `clock` beside both nodes with `use_sim_time`.
fn ros2_case(venv: &Path, dir: &Path, clock: &str, use_sim_time: bool) -> Vec<Seen> {
    let mut cmd = ros2_command(venv, "python", &[], dir);
    cmd.arg(manifest_dir().join("tests/support/ext_sim_ros2.py"))
        .arg("1")
        .arg(dir.join("no_stall"))
        .args(["120", "0-0", clock])
        .stderr(Stdio::inherit());
    let mut sim = JsonLines::spawn(&format!("ext_sim_ros2 {clock}"), &mut cmd);
    sim.wait_event("ready", Duration::from_secs(30), "simulator ready");
    let param = format!("use_sim_time:={use_sim_time}");
    let logs: Vec<PathBuf> = ["safety_node", "radae_node"]
        .iter()
        .map(|n| dir.join(format!("{n}_{clock}.log")))
        .collect();
    let safety = ros2_node(
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_node",
        Some("safety_node.yaml"),
        &[&param],
        Some(&logs[0]),
    );
    let radae = ros2_node(
        env!("CARGO_BIN_EXE_radae_node"),
        "radae_node",
        Some("radae_node.yaml"),
        &[&param],
        Some(&logs[1]),
    );
    let nodes = ["/safety_node", "/radae_node"];
    wait_errors(&mut sim, &nodes, Duration::from_secs(30));
    std::thread::sleep(LINGER);
    drop(radae);
    drop(safety);
    sim.pump(Duration::from_millis(100));
    vec![
        seen(&sim, &sim, "/safety_node", "/scan", &logs[0]),
        seen(&sim, &sim, "/radae_node", "/camera/image_raw", &logs[1]),
    ]
}

#[test]
fn ros2_clock_mismatch_is_diagnosed() {
    let Some(venv) = ros2_venv() else { return };
    isolated_alone(
        Isolation::Netns("clock2"),
        Duration::from_secs(300),
        &[],
        || {
            let dir = tempfile::tempdir().unwrap();
            // A simulator's /clock and sim-time stamps; the nodes on the wall clock.
            for s in ros2_case(&venv, dir.path(), "sim", false) {
                check(
                    &s,
                    "ROS 2, sim stamps, use_sim_time false",
                    "use_sim_time is false",
                );
            }
            // Wall-clock stamps and no /clock; the nodes wait for sim time.
            for s in ros2_case(&venv, dir.path(), "wall", true) {
                check(&s, "ROS 2, wall stamps, use_sim_time true", "no /clock");
            }
        },
    );
}

/// One ROS 1 case: ext_sim_ros1.py on `clock` beside safety_node, `/use_sim_time` as given.
fn ros1_case(dir: &Path, clock: &str, use_sim_time: bool) -> Seen {
    let core = Roscore::start();
    if use_sim_time {
        let o = core.tool("rosparam", &["set", "/use_sim_time", "true"]);
        assert!(o.status.success(), "rosparam set /use_sim_time");
    }
    let mut cmd = core.command(DEBIAN_PYTHON);
    cmd.arg(manifest_dir().join("tests/support/diag_listener_ros1.py"))
        .stderr(Stdio::inherit());
    let mut listener = JsonLines::spawn("diagnostics listener", &mut cmd);
    listener.wait_event("ready", Duration::from_secs(30), "listener ready");
    let mut cmd = core.command(DEBIAN_PYTHON);
    cmd.arg(manifest_dir().join("tests/support/ext_sim_ros1.py"))
        .arg("1")
        .arg(dir.join("no_stall"))
        .args(["120", "0-0", clock])
        .stderr(Stdio::inherit());
    let mut sim = JsonLines::spawn(&format!("ext_sim_ros1 {clock}"), &mut cmd);
    sim.wait_event("ready", Duration::from_secs(30), "simulator ready");
    let log = dir.join(format!("safety_node_ros1_{clock}.log"));
    let mut cmd = core.command(env!("CARGO_BIN_EXE_safety_node"));
    cmd.env("ROS_VERSION", "1")
        .arg("__name:=safety_node")
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    let safety = Peer::spawn("safety_node", &mut cmd);
    wait_errors(&mut listener, &["/safety_node"], Duration::from_secs(30));
    std::thread::sleep(LINGER);
    drop(safety);
    sim.pump(Duration::from_millis(100));
    listener.pump(Duration::from_millis(100));
    seen(&listener, &sim, "/safety_node", "/scan", &log)
}

#[test]
fn ros1_clock_mismatch_is_diagnosed() {
    // Timing windows: nothing beside it.
    isolated_alone(Isolation::Process, Duration::from_secs(300), &[], || {
        require("roscore");
        require_python(
            DEBIAN_PYTHON,
            &["rospy", "rosgraph_msgs.msg", "diagnostic_msgs.msg"],
        );
        let dir = tempfile::tempdir().unwrap();
        let s = ros1_case(dir.path(), "sim", false);
        check(
            &s,
            "ROS 1, sim stamps, no /use_sim_time",
            "use_sim_time is false",
        );
        let s = ros1_case(dir.path(), "wall", true);
        check(&s, "ROS 1, wall stamps, /use_sim_time true", "no /clock");
    });
}
