//! Our ROS 2 launch files run by ROS 2's own launch front end over the real rclpy: `ros2
//! launch` (launch 3.4.3, launch_xml, launch_ros 0.26.6, ros2launch, ros2cli 0.32.2) from the
//! genuine ROS 2 Jazzy venv (`support::ros2_venv`: rclpy 7.1.6, rcl, rmw_fastrtps_cpp;
//! tests/ros2_venv.sh), nothing standing in for rclpy, over the install tree `colcon build`
//! makes (ROS_VERSION=2, ament_cmake, feature camera: tests/colcon_build.sh, whose copy
//! $RADAE_ROS2_INSTALL names; without it the test runs that script for its ROS 2 part). Each
//! launch runs in a network namespace made for it, with a PyPI cyclonedds peer
//! (tests/support/launch_peer_ros2.py) watching the topics, and the real `ros2 param get`
//! reading the overrides back.
//!
//! - sim.launch.xml with `sim_speed:=4` (an integer where the YAML has 1.0), a checkpoint
//!   path with spaces, `world:=office`, `seed:=7` and a 128x96 image: all three nodes up,
//!   each override read back from the running node, sim time running about 4x wall time,
//!   decisions on radae/action and frames on camera/image_raw, no node died.
//! - robot.launch.xml with the Hokuyo emulator on a pty and camera_node on a video file (and
//!   the peer as the robot's base: cmd_vel in, odom out): scans at the UTM-30LX's 40 Hz and
//!   images at camera_node's 30 Hz, decisions flowing; hokuyo_node and camera_node (respawn
//!   true) killed by PID come back and the loop goes on.
//! - Both: SIGINT to `ros2 launch` ends every node within 5 s, radae_node writes its
//!   checkpoint, no process of the launch is left, TMPDIR (private) is empty.
//!
//! Without the ROS 2 venv the tests skip with a loud message, except with $CI set, where they
//! fail. Run: `cargo test --features camera --test ros_tools ros2_launch::`.
#![cfg(feature = "camera")]

use crate::support;

use crate::support::*;
use serde_json::{json, Value};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant, SystemTime};

/// Handed to the test inside the namespace: the venv, the install base.
const ENV_VENV: &str = "RADAE_TEST_LAUNCH_VENV";
const ENV_INSTALL: &str = "RADAE_TEST_LAUNCH_INSTALL";

/// What `ros2 launch` needs: the ROS 2 venv and the colcon install base (holding
/// `radae_nav/`).
struct Setup {
    venv: PathBuf,
    install: PathBuf,
}

/// Finds the venv and finds or builds the install tree. `None`: no venv, outside CI.
fn setup() -> Option<&'static Setup> {
    static SETUP: OnceLock<Option<Setup>> = OnceLock::new();
    SETUP
        .get_or_init(|| {
            let venv = ros2_venv()?;
            // camera: the launch files start camera_node.
            let install = colcon_installs("ros2-launch-install", "camera", false).ros2;
            assert!(
                install.join("radae_nav/lib/radae_nav/radae_node").is_file(),
                "{}: not a colcon install base with radae_nav",
                install.display()
            );
            Some(Setup { venv, install })
        })
        .as_ref()
}

fn setup_in_namespace() -> Setup {
    let get = |k| PathBuf::from(std::env::var(k).unwrap());
    Setup {
        venv: get(ENV_VENV),
        install: get(ENV_INSTALL),
    }
}

/// Runs `inside` in a namespace of its own, with no other test beside it (2 cores); the
/// setup (the venv, the install tree) is found once, outside, and handed in.
fn run_in_namespace(tag: &'static str, inside: fn()) {
    if support::inside() {
        return inside();
    }
    require_python(&pypi_python(), &["cyclonedds"]);
    let Some(s) = setup() else { return };
    let envs = [
        (ENV_VENV, s.venv.as_os_str()),
        (ENV_INSTALL, s.install.as_os_str()),
    ];
    isolated_alone(
        Isolation::Netns(tag),
        Duration::from_secs(400),
        &envs,
        inside,
    );
}

/// `ros2 launch radae_nav FILE ARGS...` with its output in `dir/launch.log`, a private
/// TMPDIR (`dir/tmp`), its logs in `dir/ros_log`.
struct Launch {
    file: String,
    peer: Peer,
    log: PathBuf,
    tmp: PathBuf,
}

impl Launch {
    fn start(s: &Setup, file: &str, args: &[String], dir: &Path) -> Launch {
        let tmp = dir.join("tmp");
        let home = dir.join("home");
        std::fs::create_dir_all(&tmp).unwrap();
        std::fs::create_dir_all(&home).unwrap();
        let log = dir.join("launch.log");
        let out = File::create(&log).unwrap();
        // The shell of a ROS 2 user who sourced the workspace: the venv's ROS 2 with the
        // install tree as overlay (rclpy is the real one; ros2_command sets no PYTHONPATH
        // but the overlay's).
        let overlay = s.install.join("radae_nav");
        let mut cmd = ros2_command(&s.venv, "ros2", &[overlay.as_path()], &dir.join("ros_log"));
        cmd.args(["launch", "radae_nav", file])
            .args(args)
            .env("TMPDIR", &tmp)
            .env("HOME", &home)
            .env("ROS_VERSION", "2")
            .env("OPENCV_LOG_LEVEL", "ERROR")
            .stdin(Stdio::null())
            .stdout(out.try_clone().unwrap())
            .stderr(out);
        eprintln!("ros2 launch radae_nav {file} {}", args.join(" "));
        Launch {
            file: file.to_string(),
            peer: Peer::spawn("ros2 launch", &mut cmd),
            log,
            tmp,
        }
    }

    fn text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// `(node, pid)` for every "process started with pid [N]" launch printed, in order.
    fn started(&self) -> Vec<(String, u32)> {
        self.text()
            .lines()
            .filter_map(|l| {
                let rest = l.split("process started with pid [").nth(1)?;
                let pid = rest.split(']').next()?.parse().ok()?;
                // "[INFO] [sim_node-1]: process started ..."
                let tag = l.split("] [").nth(1)?.split("]:").next()?;
                let name = tag.rsplit_once('-').map_or(tag, |(n, _)| n);
                Some((name.to_string(), pid))
            })
            .collect()
    }

    /// The latest pid of `node`.
    fn pid_of(&self, node: &str) -> Option<u32> {
        self.started()
            .into_iter()
            .rev()
            .find(|(n, _)| n == node)
            .map(|(_, p)| p)
    }

    /// Waits until every node in `nodes` has started; their pids.
    fn wait_started(&mut self, nodes: &[&str], timeout: Duration) -> Vec<(String, u32)> {
        let end = Instant::now() + timeout;
        loop {
            let started = self.started();
            if nodes.iter().all(|n| started.iter().any(|(s, _)| s == n)) {
                return nodes
                    .iter()
                    .map(|n| (n.to_string(), self.pid_of(n).unwrap()))
                    .collect();
            }
            assert!(!self.peer.exited(), "ros2 launch exited:\n{}", self.text());
            assert!(
                Instant::now() < end,
                "not all of {nodes:?} started:\n{}",
                self.text()
            );
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

/// Whether process `pid` is gone (or a zombie: it exited, its parent has not reaped it yet).
fn gone(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z')),
    }
}

/// The names of the `<param name= value=>` elements of `file` (launch_configs/), sorted.
fn value_params(file: &str) -> Vec<String> {
    let text = std::fs::read_to_string(manifest_dir().join("launch_configs").join(file)).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let mut names: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("param") && n.has_attribute("value"))
        .map(|n| n.attribute("name").unwrap().to_string())
        .collect();
    names.sort();
    names
}

/// SIGINT to `ros2 launch` only (its pid, as Ctrl-C in its terminal would reach it): every
/// node exits within 5 s, launch itself ends, nothing of its process group is left,
/// radae_node wrote `checkpoint` and TMPDIR is empty.
fn interrupt_launch(launch: Launch, nodes: &[(String, u32)], checkpoint: &Path) {
    let launch_file = launch.file.clone();
    let launch_file = launch_file.as_str();
    let sent = SystemTime::now();
    let t0 = Instant::now();
    let pgid = launch.peer.pid();
    let (log, tmp) = (launch.log.clone(), launch.tmp.clone());
    // SAFETY: kill(2) on the id of the child this test spawned and still owns.
    unsafe {
        libc::kill(pgid as libc::pid_t, libc::SIGINT);
    }
    let mut pending: Vec<&(String, u32)> = nodes.iter().collect();
    while !pending.is_empty() && t0.elapsed() < Duration::from_secs(10) {
        pending.retain(|(name, pid)| {
            if gone(*pid) {
                eprintln!("{name} ({pid}) exited {:?} after SIGINT", t0.elapsed());
                assert!(
                    t0.elapsed() <= Duration::from_secs(5),
                    "{name} took {:?} to exit",
                    t0.elapsed()
                );
                false
            } else {
                true
            }
        });
        std::thread::sleep(Duration::from_millis(20));
    }
    let text = || std::fs::read_to_string(&log).unwrap_or_default();
    assert!(pending.is_empty(), "still running: {pending:?}\n{}", text());
    let status = launch
        .peer
        .wait_output(Duration::from_secs(10))
        .unwrap_or_else(|| panic!("ros2 launch did not end after SIGINT:\n{}", text()))
        .status;
    eprintln!(
        "ros2 launch ended {:?} after SIGINT: {status}",
        t0.elapsed()
    );
    // SAFETY: signal 0 sends nothing; it asks whether any process of the group is left.
    let left = unsafe { libc::kill(-(pgid as libc::pid_t), 0) == 0 };
    assert!(!left, "processes of ros2 launch's group are left");
    for (name, pid) in nodes {
        assert!(gone(*pid), "{name} ({pid}) is an orphan");
    }
    let modified = std::fs::metadata(checkpoint)
        .and_then(|m| m.modified())
        .unwrap_or_else(|e| panic!("no checkpoint at {}: {e}\n{}", checkpoint.display(), text()));
    assert!(
        modified >= sent,
        "radae_node did not write its checkpoint on SIGINT"
    );
    // TMPDIR: nothing of ours. launch_ros 0.26.6 writes each `<param name= value=>` to a
    // `launch_params_*` file there and never deletes it (ros2/launch_ros#5, open): those,
    // exactly one per such <param> of the launch file, are all that may be left.
    let mut left: Vec<String> = Vec::new();
    for e in std::fs::read_dir(&tmp).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        assert!(name.starts_with("launch_params_"), "{name} left in TMPDIR");
        let v: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let params = v["/**"]["ros__parameters"].as_mapping().unwrap();
        assert_eq!(params.len(), 1, "{name}: {v:?}");
        left.extend(params.keys().map(|k| k.as_str().unwrap().to_string()));
    }
    left.sort();
    assert_eq!(
        left,
        value_params(launch_file),
        "launch_ros's files in TMPDIR"
    );
    let t = text();
    assert!(!t.contains("panicked"), "{t}");
}

/// The cyclonedds watcher (and base driver with `base`), up.
fn watcher(base: bool) -> JsonLines {
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/launch_peer_ros2.py"))
        .arg("300")
        .args(base.then_some("base"))
        .stderr(Stdio::inherit());
    let mut p = JsonLines::spawn("cyclonedds launch peer", &mut cmd);
    p.wait_event("ready", Duration::from_secs(30), "cyclonedds peer up");
    p
}

/// `ros2 param get NODE NAME` from the venv (the real CLI over rclpy, Fast DDS's
/// request/reply mapping, retried when its wait for the node timed out:
/// `support::ros2_param`), in a user's sourced shell: the answer it printed, e.g.
/// `Double value is: 4.0`.
fn param_get(s: &Setup, dir: &Path, node: &str, name: &str) -> String {
    let overlay = s.install.join("radae_nav");
    let out = ros2_param(&s.venv, &[overlay.as_path()], dir, "get", &[node, name]);
    let text = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert!(
        out.status.success(),
        "ros2 param get {node} {name}: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

/// Messages with `event` received at or after wall time `since` (seconds).
fn since<'a>(p: &'a JsonLines, event: &str, since: f64) -> Vec<&'a Value> {
    p.events(event)
        .into_iter()
        .filter(|v| v["t"].as_f64().unwrap() >= since)
        .collect()
}

fn wall() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap()
        .as_secs_f64()
}

/// Waits until `n` messages with `event` arrived after `from`.
fn wait_for(p: &mut JsonLines, event: &str, n: usize, from: f64, timeout: Duration, what: &str) {
    p.wait_until(timeout, what, |seen| {
        (seen
            .iter()
            .filter(|v| v["event"] == event && v["t"].as_f64().unwrap() >= from)
            .count()
            >= n)
            .then_some(())
    });
}

#[test]
fn ros2_launch_sim_launch_xml() {
    run_in_namespace("launch-sim", sim_inside);
}

fn sim_inside() {
    let s = setup_in_namespace();
    let dir = tempfile::tempdir().unwrap();
    let ckpt_dir = dir.path().join("check points");
    std::fs::create_dir_all(&ckpt_dir).unwrap();
    let ckpt = ckpt_dir.join("radae sim.ckpt");
    let mut peer = watcher(false);
    let mut launch = Launch::start(
        &s,
        "sim.launch.xml",
        &[
            "sim_speed:=4".into(),
            "image_width:=128".into(),
            "image_height:=96".into(),
            "seed:=7".into(),
            "world:=office".into(),
            format!("checkpoint:={}", ckpt.display()),
        ],
        dir.path(),
    );
    let nodes = launch.wait_started(
        &["sim_node", "safety_node", "radae_node"],
        Duration::from_secs(60),
    );
    let t0 = wall();
    wait_for(
        &mut peer,
        "action",
        3,
        t0,
        Duration::from_secs(120),
        "3 decisions",
    );
    wait_for(
        &mut peer,
        "image",
        20,
        t0,
        Duration::from_secs(30),
        "frames",
    );

    // Each override, read back from the running node by `ros2 param get`.
    let get = |node: &str, name: &str| param_get(&s, dir.path(), node, name);
    let speed = get("/sim_node", "sim_speed");
    assert!(
        ["Double value is: 4.0", "Integer value is: 4"].contains(&speed.as_str()),
        "sim_speed: {speed}"
    );
    assert_eq!(get("/sim_node", "image_width"), "Integer value is: 128");
    assert_eq!(get("/sim_node", "image_height"), "Integer value is: 96");
    assert_eq!(get("/sim_node", "seed"), "Integer value is: 7");
    assert_eq!(get("/sim_node", "world"), "String value is: office");
    assert_eq!(
        get("/radae_node", "checkpoint"),
        format!("String value is: {}", ckpt.display()),
        "a path with spaces"
    );
    assert_eq!(get("/radae_node", "seed"), "Integer value is: 7");
    assert_eq!(get("/radae_node", "use_sim_time"), "Boolean value is: True");
    assert_eq!(
        get("/safety_node", "use_sim_time"),
        "Boolean value is: True"
    );

    // The loop: decisions and 128x96 frames, and sim time at about 4x wall time.
    peer.pump(Duration::from_millis(2000));
    let clock = peer.events("clock");
    let (a, b) = (clock[clock.len() / 2], clock[clock.len() - 1]);
    let speed = (b["stamp"].as_f64().unwrap() - a["stamp"].as_f64().unwrap())
        / (b["t"].as_f64().unwrap() - a["t"].as_f64().unwrap());
    eprintln!(
        "sim time at {speed:.2}x wall time; {} decisions, {} frames",
        peer.events("action").len(),
        peer.events("image").len()
    );
    assert!(
        (2.5..4.6).contains(&speed),
        "sim_speed 4 runs at {speed:.2}x"
    );
    for i in since(&peer, "image", t0) {
        assert_eq!(
            (&i["width"], &i["height"]),
            (&json!(128), &json!(96)),
            "{i}"
        );
    }
    let text = launch.text();
    assert!(!text.contains("process has died"), "{text}");
    for (name, pid) in &nodes {
        assert!(!gone(*pid), "{name} died:\n{text}");
    }
    interrupt_launch(launch, &nodes, &ckpt);
}

#[test]
fn ros2_launch_robot_launch_xml() {
    run_in_namespace("launch-robot", robot_inside);
}

/// Kills `node` (SIGKILL, by its pid); waits until launch has respawned it and `event`
/// messages flow again; the new pid.
fn kill_and_respawn(launch: &Launch, peer: &mut JsonLines, node: &str, event: &str) -> u32 {
    let old = launch.pid_of(node).unwrap();
    // SAFETY: kill(2) on the pid launch reported for the node it started for this test.
    unsafe {
        libc::kill(old as libc::pid_t, libc::SIGKILL);
    }
    let killed = wall();
    let end = Instant::now() + Duration::from_secs(30);
    let new = loop {
        match launch.pid_of(node) {
            Some(p) if p != old => break p,
            _ => {}
        }
        assert!(
            Instant::now() < end,
            "{node} was not respawned:\n{}",
            launch.text()
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let respawned = wall();
    eprintln!(
        "{node}: killed {old}, respawned as {new} after {:.2} s",
        respawned - killed
    );
    wait_for(
        peer,
        event,
        10,
        respawned,
        Duration::from_secs(30),
        &format!("{event} after {node} respawned"),
    );
    new
}

fn robot_inside() {
    let s = setup_in_namespace();
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("clip.avi");
    camera_frames::write_small_video(&video, 3600);
    let ckpt = dir.path().join("robot ckpt").join("radae.ckpt");
    std::fs::create_dir_all(ckpt.parent().unwrap()).unwrap();
    let pty = dir.path().join("hokuyo");
    let emulator = hokuyo_emulator_on_pty(
        &s.install.join("radae_nav/lib/radae_nav/hokuyo_emulator"),
        &pty,
    );
    let mut peer = watcher(true);
    let mut launch = Launch::start(
        &s,
        "robot.launch.xml",
        &[
            format!("hokuyo_port:={}", pty.display()),
            format!("camera_file:={}", video.display()),
            format!("checkpoint:={}", ckpt.display()),
        ],
        dir.path(),
    );
    let nodes = launch.wait_started(
        &["camera_node", "hokuyo_node", "safety_node", "radae_node"],
        Duration::from_secs(60),
    );
    let t0 = wall();
    wait_for(&mut peer, "scan", 40, t0, Duration::from_secs(60), "scans");
    wait_for(
        &mut peer,
        "image",
        30,
        t0,
        Duration::from_secs(60),
        "images",
    );

    // Rates over a 5 s window, by the stamps the drivers gave (a late delivery is not a slow
    // sensor). The peer's lines queue up meanwhile; one pump at the end takes them all.
    const RATE_WINDOW: f64 = 5.0;
    let from = wall();
    std::thread::sleep(Duration::from_secs_f64(RATE_WINDOW));
    peer.pump(Duration::from_millis(100));
    let rate = |event: &str| {
        let m = since(&peer, event, from);
        let (a, b) = (
            m[0]["stamp"].as_f64().unwrap(),
            m[m.len() - 1]["stamp"].as_f64().unwrap(),
        );
        ((m.len() - 1) as f64 / (b - a), m.len())
    };
    let (scan_hz, n_scans) = rate("scan");
    let (image_hz, n_images) = rate("image");
    eprintln!("scans {scan_hz:.1} Hz ({n_scans}), images {image_hz:.1} Hz ({n_images})");
    assert!(
        (36.0..44.0).contains(&scan_hz),
        "UTM-30LX at {scan_hz:.1} Hz"
    );
    assert!(
        (27.0..33.0).contains(&image_hz),
        "camera_node at {image_hz:.1} Hz"
    );
    assert!(
        n_scans >= 150 && n_images >= 100,
        "{n_scans} scans, {n_images} images in {RATE_WINDOW} s"
    );
    for m in since(&peer, "scan", from) {
        assert_eq!(
            (&m["beams"], &m["frame_id"]),
            (&json!(1081), &json!("laser")),
            "{m}"
        );
    }
    for m in since(&peer, "image", from) {
        assert_eq!(
            (&m["width"], &m["height"], &m["encoding"], &m["frame_id"]),
            (&json!(160), &json!(120), &json!("bgr8"), &json!("camera")),
            "{m}"
        );
    }
    // The loop: radae_node decides, safety_node drives the peer's base.
    wait_for(
        &mut peer,
        "action",
        2,
        t0,
        Duration::from_secs(90),
        "2 decisions",
    );
    eprintln!("2 decisions {:.1} s after the nodes started", wall() - t0);

    // Respawn: each respawning node killed by its pid comes back; the loop goes on.
    let hokuyo = kill_and_respawn(&launch, &mut peer, "hokuyo_node", "scan");
    let camera = kill_and_respawn(&launch, &mut peer, "camera_node", "image");
    let after = wall();
    wait_for(
        &mut peer,
        "action",
        1,
        after,
        Duration::from_secs(90),
        "a decision after the respawns",
    );
    eprintln!("a decision {:.1} s after the respawns", wall() - after);
    let text = launch.text();
    assert_eq!(
        text.matches("process has died").count(),
        2,
        "only the two nodes killed died:\n{text}"
    );
    let mut now: Vec<(String, u32)> = nodes.clone();
    for (name, pid) in now.iter_mut() {
        if name == "hokuyo_node" {
            *pid = hokuyo;
        }
        if name == "camera_node" {
            *pid = camera;
        }
        assert!(!gone(*pid), "{name} ({pid}) is not running:\n{text}");
    }
    interrupt_launch(launch, &now, &ckpt);
    drop(emulator);
}
