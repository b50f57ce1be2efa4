//! safety_node and radae_node driven by an external ROS 2 simulator, as users run them beside
//! one: the ROS 2 twin of tests/ros1/ext_sim.rs. The simulator is an rclpy node of our own
//! (tests/support/ext_sim_ros2.py) on the genuine ROS 2 Jazzy rclpy (rcl, rmw_fastrtps_cpp:
//! the venv of tests/ros2_venv.sh), inside a network namespace this test creates. It publishes
//! /clock, /odom, /scan (5-35 ms of wall time behind /clock) and a 640x480 rgb8
//! /camera/image_raw with a bridge's QoS (reliable, keep last 10), in a closed 6 x 6 m room,
//! at 1x and 5x real time, and counts the robot's contacts with the walls. Both nodes run with
//! `use_sim_time` true and their ROS 2 params files: radae_node decides from the simulator's
//! frames, safety_node executes the moves on its laser.
//!
//! At each speed: the moves complete (episodes end in order, none timed out), no contact,
//! no ERROR status from our nodes (the clock check of issue 19 item 6 must not fire when the
//! clocks agree); then the laser stalls during a move at full speed: the robot gets a zero
//! command within [`STALL_STOP_WALL`] of wall time after the last scan, stays still while the
//! stall lasts, and the move ends when scans return. At 1x, the real `ros2 node list` names
//! our nodes and the real `ros2 topic hz /scan` reports the simulator's rate within 20 %.

use crate::support::*;
use radae_nav::ros::msg::radae_nav::{EpisodeResult, MoveStatus};
use radae_nav::ros::{Backend, Node, Qos, Subscription};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A stalled laser must stop the robot within this much wall time of its last scan: the
/// watchdog's 75 ms plus the control loop's two scan periods and delivery, 0.11-0.145 s
/// measured on a loaded 2-core machine; the limit leaves room for scheduling on CI while a
/// watchdog that missed a scan period or two more still fails it.
const STALL_STOP_WALL: f64 = 0.25;
/// The laser's latency behind /clock, ms of wall time (uniform), as in tests/ros1/ext_sim.rs.
const LATENCY_MS: &str = "5-35";
/// How long the test keeps the laser stalled, wall time.
const STALL_WALL: Duration = Duration::from_millis(500);
/// The simulator's laser rate, Hz of sim time.
const SCAN_HZ: f64 = 40.0;

/// What one speed showed.
#[derive(Debug, Default)]
struct PhaseResult {
    speed: f64,
    episodes: Vec<EpisodeResult>,
    waiting: usize,
    errors: Vec<String>,
    moves_completed: Option<u64>,
    moves_timed_out: Option<u64>,
    bumps: Option<u64>,
    watchdog_trips: Option<u64>,
    sim: f64,
    wall: f64,
    travelled: f64,
    contacts: Option<u64>,
    min_clearance: Option<f64>,
    images: Option<u64>,
    images_skipped: Option<u64>,
    max_odom_gap: Option<f64>,
    max_lag: Option<f64>,
    stall_stop_wall: Option<f64>,
    stall_stop_sim: Option<f64>,
    stall_travel: Option<f64>,
    moved_after_stop: Option<u64>,
    stall_speed: Option<f64>,
    stall_move_ended: bool,
    hz: Option<f64>,
    sim_scan_rate: Option<f64>,
    node_list: Option<String>,
}

/// The test's own ROS 2 node: episodes and move statuses in (our radae_nav types; the
/// simulator only uses standard ones, so it needs no colcon install tree of our messages).
struct Monitor {
    episodes: Subscription<EpisodeResult>,
    statuses: Subscription<MoveStatus>,
}

/// The value of `key` in the latest status of a node named like `name` the simulator saw.
fn diag_value(sim: &JsonLines, name: &str, key: &str) -> Option<u64> {
    sim.events("diag")
        .iter()
        .rev()
        .filter(|d| d["name"].as_str().is_some_and(|n| n.contains(name)))
        .find_map(|d| d["values"][key].as_str().and_then(|v| v.parse().ok()))
}

/// Runs the real `ros2 topic hz /scan` for `secs` and returns the last average rate printed.
fn topic_hz(venv: &Path, log: &Path, secs: u64) -> (Option<f64>, String) {
    let mut cmd = ros2_command(venv, "ros2", &[], log);
    cmd.args(["topic", "hz", "/scan"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let peer = Peer::spawn("ros2 topic hz", &mut cmd);
    std::thread::sleep(Duration::from_secs(secs));
    let pid = peer.pid() as i32;
    // SAFETY: kill(2) on the id of the `ros2` process this test spawned and still owns.
    unsafe {
        libc::kill(pid, libc::SIGINT);
    }
    let out = peer
        .wait_output(Duration::from_secs(10))
        .expect("ros2 topic hz did not end on SIGINT");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    // "average rate: 39.998" once a second.
    let rate = text
        .lines()
        .filter_map(|l| l.trim().strip_prefix("average rate:"))
        .filter_map(|v| v.trim().parse::<f64>().ok())
        .next_back();
    (rate, text)
}

/// One speed: a fresh simulator (its clock starts at zero) and fresh nodes.
fn phase(venv: &Path, mon: &Monitor, dir: &Path, speed: f64, episodes: usize) -> PhaseResult {
    let mut res = PhaseResult {
        speed,
        ..PhaseResult::default()
    };
    let stall = dir.join(format!("stall_{speed}"));
    let _ = std::fs::remove_file(&stall);
    let mut cmd = ros2_command(venv, "python", &[], dir);
    cmd.arg(manifest_dir().join("tests/support/ext_sim_ros2.py"))
        .arg(speed.to_string())
        .arg(&stall)
        .arg("300")
        .arg(LATENCY_MS)
        .stderr(Stdio::inherit());
    let mut sim = JsonLines::spawn(&format!("ext_sim_ros2 {speed}x"), &mut cmd);
    sim.wait_event("ready", Duration::from_secs(30), "simulator ready");
    // Episodes the last phase's radae_node (already stopped) published late are not this
    // phase's. Drained before this phase's nodes start: with discovery still settling, a
    // move or two can end before the simulator gets its first cmd_vel.
    mon.episodes.drain();

    let safety_log = dir.join(format!("safety_node_{speed}.log"));
    let radae_log = dir.join(format!("radae_node_{speed}.log"));
    let mut safety = ros2_node(
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_node",
        Some("safety_node.yaml"),
        &["use_sim_time:=true", "diagnostics_period:=0.5"],
        Some(&safety_log),
    );
    let mut radae = ros2_node(
        env!("CARGO_BIN_EXE_radae_node"),
        "radae_node",
        Some("radae_node.yaml"),
        &["use_sim_time:=true", "seed:=5"],
        Some(&radae_log),
    );
    sim.wait_event("cmd", Duration::from_secs(30), "a first cmd_vel");
    mon.statuses.drain();

    if speed == 1.0 {
        // What a user types beside the running simulation. Without a daemon each run
        // discovers afresh (the default half second of spin): a user would type it again,
        // and on a loaded machine more than three times (one run listed only the test's
        // own node three times), so it is retried for up to 30 s.
        let end = Instant::now() + Duration::from_secs(30);
        while Instant::now() < end {
            let out = output_ok(
                ros2_command(venv, "ros2", &[], dir).args([
                    "node",
                    "list",
                    "--no-daemon",
                    "--spin-time",
                    "2",
                ]),
                "ros2 node list",
            );
            let list = String::from_utf8_lossy(&out.stdout).to_string();
            let all = ["/safety_node", "/radae_node", "/ext_sim"]
                .iter()
                .all(|n| list.lines().any(|l| l.trim() == *n));
            res.node_list = Some(list);
            if all {
                break;
            }
        }
        let (hz, text) = topic_hz(venv, dir, 6);
        println!("{speed}x ros2 topic hz /scan:\n{text}");
        res.hz = hz;
        sim.pump(Duration::from_millis(0));
        res.sim_scan_rate = sim
            .events("state")
            .last()
            .and_then(|s| s["scan_rate"].as_f64());
    }

    // A move is a few seconds of sim time; the layer's own move timeout is 30 s of it.
    let per_move = Duration::from_secs_f64(40.0 / speed + 10.0);
    let end = Instant::now() + per_move * episodes as u32;
    while res.episodes.len() < episodes {
        assert!(
            Instant::now() < end,
            "{speed}x: {} episodes",
            res.episodes.len()
        );
        assert!(
            !safety.exited(),
            "safety_node died; see {}",
            safety_log.display()
        );
        assert!(
            !radae.exited(),
            "radae_node died; see {}",
            radae_log.display()
        );
        std::thread::sleep(Duration::from_millis(100));
        sim.pump(Duration::from_millis(0));
        res.episodes.extend(mon.episodes.drain());
    }

    // The laser stalls while the robot drives at full speed (lines of earlier moves skipped).
    sim.pump(Duration::from_millis(0));
    let before = sim.seen.len();
    let stall_wait = Instant::now() + per_move * 2;
    let mut stall_started = None;
    let mut stall_episode = None;
    while Instant::now() < stall_wait {
        sim.pump(Duration::from_millis(10));
        res.episodes.extend(mon.episodes.drain());
        let moving = sim.seen[before..].iter().any(|v| v["event"] == "moving");
        match stall_started {
            None if moving => {
                std::fs::write(&stall, "").unwrap();
                stall_started = Some(Instant::now());
                stall_episode = Some(res.episodes.len());
            }
            Some(t) if t.elapsed() >= STALL_WALL => break,
            _ => {}
        }
    }
    let _ = std::fs::remove_file(&stall);
    if let Some(n) = stall_episode {
        let resume = sim.wait_event("resume", Duration::from_secs(10), "scans resumed");
        res.stall_travel = resume["travelled_during_stall"].as_f64();
        res.moved_after_stop = resume["moved_after_stop"].as_u64();
        let seen = &sim.seen[before..];
        if let Some(s) = seen.iter().find(|v| v["event"] == "stall") {
            res.stall_speed = s["v"].as_f64();
        }
        if let Some(s) = seen.iter().find(|v| v["event"] == "stall_stopped") {
            res.stall_stop_wall = s["wall_delay"].as_f64();
            res.stall_stop_sim = s["sim_delay"].as_f64();
        }
        // The stalled move ends once scans are back: its episode is published.
        let end = Instant::now() + per_move;
        while res.episodes.len() <= n && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(100));
            res.episodes.extend(mon.episodes.drain());
        }
        res.stall_move_ended = res.episodes.len() > n;
    }
    std::thread::sleep(Duration::from_millis(1200));
    sim.pump(Duration::from_millis(0));
    res.waiting = mon
        .statuses
        .drain()
        .iter()
        .filter(|s| s.status == MoveStatus::STATUS_WAITING)
        .count();
    res.moves_completed = diag_value(&sim, "safety layer", "moves_completed");
    res.moves_timed_out = diag_value(&sim, "safety layer", "moves_timed_out");
    res.bumps = diag_value(&sim, "safety layer", "bumps");
    res.watchdog_trips = diag_value(&sim, "safety layer", "watchdog_trips");
    res.errors = sim
        .events("diag")
        .iter()
        .filter(|d| d["level"].as_u64() == Some(2))
        .map(|d| format!("{}: {}", d["name"], d["message"]))
        .collect();
    drop(radae);
    drop(safety);
    for (who, log) in [("safety_node", &safety_log), ("radae_node", &radae_log)] {
        let said = std::fs::read_to_string(log).unwrap_or_default();
        for line in said
            .lines()
            .filter(|l| {
                l.contains("watchdog")
                    || l.contains("timed out")
                    || l.contains("clock")
                    || l.contains("ERROR")
            })
            .take(12)
        {
            println!("{speed}x {who}: {line}");
        }
    }
    let pid = sim.peer.pid() as i32;
    // SAFETY: kill(2) on the id of the simulator this test spawned and still owns.
    unsafe {
        libc::kill(pid, libc::SIGINT);
    }
    let summary = sim.wait_event("summary", Duration::from_secs(10), "simulator summary");
    res.sim = summary["sim"].as_f64().unwrap_or_default();
    res.wall = summary["wall"].as_f64().unwrap_or_default();
    res.travelled = summary["travelled"].as_f64().unwrap_or_default();
    res.contacts = summary["contacts"].as_u64();
    res.min_clearance = summary["min_clearance"].as_f64();
    res.images = summary["images"].as_u64();
    res.images_skipped = summary["images_skipped"].as_u64();
    res.max_odom_gap = summary["max_odom_gap"].as_f64();
    res.max_lag = summary["max_lag"].as_f64();
    let collided = res.episodes.iter().filter(|e| e.collided).count();
    println!(
        "{speed}x: {} episodes ({collided} bumped), sim {:.1} s in {:.1} s wall ({:.2}x), \
         {:.2} m travelled, {:?} images ({:?} skipped), longest odometry gap {:?} s wall, contacts {:?}, min clearance {:?} m; safety layer: \
         {:?} moves completed, {:?} timed out, {:?} bumps, watchdog trips {:?}, {} WAITING \
         statuses; ERROR statuses {:?}; stall at {:?} m/s: stop after {:?} s wall / {:?} s \
         sim, {:?} m driven blind, {:?} non-zero commands after the stop, stalled move \
         ended {}; ros2 topic hz /scan {:?} (simulator {:?}); ros2 node list {:?}",
        res.episodes.len(),
        res.sim,
        res.wall,
        res.sim / res.wall.max(1e-9),
        res.travelled,
        res.images,
        res.images_skipped,
        res.max_odom_gap,
        res.contacts,
        res.min_clearance,
        res.moves_completed,
        res.moves_timed_out,
        res.bumps,
        res.watchdog_trips,
        res.waiting,
        res.errors,
        res.stall_speed,
        res.stall_stop_wall,
        res.stall_stop_sim,
        res.stall_travel,
        res.moved_after_stop,
        res.stall_move_ended,
        res.hz,
        res.sim_scan_rate,
        res.node_list,
    );
    res
}

#[test]
fn ros2_external_simulator_at_1x_and_5x() {
    let Some(venv) = ros2_venv() else { return };
    isolated_alone(
        Isolation::Netns("extsim2"),
        Duration::from_secs(900),
        &[],
        || {
            let dir = tempfile::tempdir().unwrap();
            let node = Node::init_with("ext_sim_ros2_test", Backend::Ros2, &["test".to_string()])
                .expect("test node");
            let mon = Monitor {
                episodes: node
                    .subscribe("/radae/episode", Qos::default().with_depth(1000))
                    .unwrap(),
                statuses: node
                    .subscribe("/radae/move_status", Qos::default().with_depth(1000))
                    .unwrap(),
            };
            let t0 = Instant::now();
            let results: Vec<PhaseResult> = [(1.0, 3), (5.0, 12)]
                .into_iter()
                .map(|(speed, n)| phase(&venv, &mon, dir.path(), speed, n))
                .collect();
            println!("both speeds in {:.1} s wall", t0.elapsed().as_secs_f64());
            for r in &results {
                let x = r.speed;
                for (i, e) in r.episodes.iter().enumerate() {
                    assert_eq!(e.episode as usize, i, "{x}x: episodes in order, none lost");
                }
                assert_eq!(r.contacts, Some(0), "{x}x: no contact with a wall");
                assert_eq!(r.moves_timed_out, Some(0), "{x}x: no move timed out");
                assert!(
                    r.moves_completed.is_some_and(|n| n > 0),
                    "{x}x: moves completed ({:?})",
                    r.moves_completed
                );
                assert!(r.errors.is_empty(), "{x}x: ERROR statuses {:?}", r.errors);
                // The stall's hold, and at most four more: the simulator's loop, starved on a loaded
                // machine, went silent for 90 ms once as the nodes started (1-3 measured); a safety
                // layer holding on every move would still fail.
                assert!(
                    (1..=5).contains(&r.waiting),
                    "{x}x: {} holds, the stall's and more",
                    r.waiting
                );
                assert!(
                    r.stall_speed.is_some_and(|v| v > 0.2),
                    "{x}x: the laser stalled at speed ({:?} m/s)",
                    r.stall_speed
                );
                let stop = r.stall_stop_wall.expect("a zero cmd_vel during the stall");
                assert!(
                    stop <= STALL_STOP_WALL,
                    "{x}x: stopped {stop:.3} s of wall time after the last scan"
                );
                assert_eq!(r.moved_after_stop, Some(0), "{x}x: still while stalled");
                assert!(r.stall_move_ended, "{x}x: the stalled move ends");
            }
            // The fast phase must be faster than real time for real: the Python simulator catches up
            // when late, so a starved one runs slower than asked (2.3-3.5x of 5x with a load of 12-15
            // on 2 cores while it rendered frames in its physics loop; 5.0x with its camera thread).
            // 2.5x: half the speed asked, still well above 1x, so a run that fell back to real time
            // fails. (Its largest lag behind the pace is printed, not asserted: a slow pace is a lag.)
            let fast = &results[1];
            let pace = fast.sim / fast.wall.max(1e-9);
            println!(
                "{}x asked, {pace:.2}x achieved; the simulator's largest lag {:?} s wall",
                fast.speed, fast.max_lag
            );
            assert!(
                pace >= 2.5,
                "{}x asked, {pace:.2}x achieved: the simulator was starved of CPU",
                fast.speed
            );
            let one = &results[0];
            let list = one.node_list.as_deref().unwrap_or_default();
            for n in ["/safety_node", "/radae_node", "/ext_sim"] {
                assert!(
                    list.lines().any(|l| l.trim() == n),
                    "ros2 node list names {n}: {list}"
                );
            }
            let hz = one.hz.expect("ros2 topic hz printed an average rate");
            assert!(
                (hz - SCAN_HZ).abs() <= 0.2 * SCAN_HZ,
                "ros2 topic hz /scan: {hz:.2} Hz, published {SCAN_HZ} Hz"
            );
        },
    );
}
