//! The navigation loop's nodes over ROS 2 (ros2-client), inside a network namespace this test
//! creates: sim_node + safety_node + radae_node started with the params files of
//! launch_configs/ros2 (as sim.launch.xml does; no ros2 launch on this machine), at least 50
//! episodes in simulated time, with an independent peer (PyPI cyclonedds) in the loop: it
//! relays sim_node's camera frames to camera/image_raw, which radae_node consumes, and
//! subscribes to radae/action and radae/status.

use crate::support::*;
use radae_nav::ros::msg::diagnostic_msgs;
use radae_nav::ros::msg::radae_nav::EpisodeResult;
use radae_nav::ros::{Backend, Node, Qos};
use std::fs::File;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const EPISODES: usize = 50;

fn ros2_node(exe: &str, name: &str, params_file: &str, params: &[String]) -> Peer {
    let mut cmd = Command::new(exe);
    cmd.env("ROS_VERSION", "2")
        .args([
            "--ros-args",
            "-r",
            &format!("__node:={name}"),
            "--params-file",
        ])
        .arg(manifest_dir().join("launch_configs/ros2").join(params_file));
    for p in params {
        cmd.args(["-p", p]);
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::inherit());
    Peer::spawn(name, &mut cmd)
}

#[test]
fn ros2_navigation_loop_with_cyclonedds_camera() {
    require_python(&pypi_python(), &["cyclonedds"]);
    isolated(
        Isolation::Netns("nodes-ros2"),
        Duration::from_secs(500),
        &[],
        inside_namespace,
    );
}

fn inside_namespace() {
    let dir = tempfile::tempdir().unwrap();
    let stop = dir.path().join("stop");
    let peer_out = dir.path().join("peer.json");
    let ckpt = dir.path().join("radae.ckpt");
    let mut cmd = Command::new(pypi_python());
    cmd.arg(manifest_dir().join("tests/support/nav_peer.py"))
        .arg("450")
        .arg(&stop)
        .stdout(File::create(&peer_out).unwrap())
        .stderr(Stdio::inherit());
    let mut peer = Peer::spawn("cyclonedds camera relay", &mut cmd);

    // sim_node's frames go to sim/image_raw: the peer, not sim_node, feeds radae_node.
    let mut sim_cmd = Command::new(env!("CARGO_BIN_EXE_sim_node"));
    sim_cmd
        .env("ROS_VERSION", "2")
        .args([
            "--ros-args",
            "-r",
            "__node:=sim_node",
            "-r",
            "camera/image_raw:=sim/image_raw",
        ])
        .arg("--params-file")
        .arg(manifest_dir().join("launch_configs/ros2/sim_node.yaml"))
        .args([
            "-p",
            "sim_speed:=10.0",
            "-p",
            "lockstep:=true",
            "-p",
            "image_width:=128",
            "-p",
            "image_height:=96",
            "-p",
            "seed:=3",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit());
    let mut sim = Peer::spawn("sim_node", &mut sim_cmd);
    let mut safety = ros2_node(
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_node",
        "safety_node.yaml",
        &["use_sim_time:=true".into()],
    );
    let mut radae = ros2_node(
        env!("CARGO_BIN_EXE_radae_node"),
        "radae_node",
        "radae_node.yaml",
        &[
            "use_sim_time:=true".into(),
            "seed:=3".into(),
            format!("checkpoint:={}", ckpt.display()),
        ],
    );

    let node = Node::init_with(
        "nodes_ros2_monitor",
        Backend::Ros2,
        &["monitor".to_string()],
    )
    .expect("monitor node");
    let episodes = node
        .subscribe::<EpisodeResult>("/radae/episode", Qos::default().with_depth(1000))
        .unwrap();
    let diags = node
        .subscribe::<diagnostic_msgs::DiagnosticArray>(
            "/diagnostics",
            Qos::default().with_depth(100),
        )
        .unwrap();
    let mut results: Vec<EpisodeResult> = Vec::new();
    let mut contacts = None;
    let mut radae_diag = None;
    let t0 = Instant::now();
    while results.len() < EPISODES {
        assert!(!sim.exited(), "sim_node exited");
        assert!(!safety.exited(), "safety_node exited");
        assert!(!radae.exited(), "radae_node exited");
        assert!(!peer.exited(), "the cyclonedds peer exited");
        assert!(
            t0.elapsed() < Duration::from_secs(420),
            "only {} episodes in {:?}",
            results.len(),
            t0.elapsed()
        );
        std::thread::sleep(Duration::from_millis(200));
        results.extend(episodes.drain());
        for d in diags.drain() {
            for s in &d.status {
                for kv in &s.values {
                    if s.name.contains("ground truth") && kv.key == "contacts" {
                        contacts = Some(kv.value.clone());
                    }
                    if s.name.contains("learner") && kv.key == "images_dropped" {
                        radae_diag = Some(kv.value.clone());
                    }
                }
            }
        }
    }
    let wall = t0.elapsed();
    std::fs::write(&stop, "").unwrap();
    let out = peer
        .wait_output(Duration::from_secs(20))
        .expect("the peer did not stop");
    assert!(out.status.success(), "the peer failed");
    let text = std::fs::read_to_string(&peer_out).unwrap();
    let seen: serde_json::Value =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("peer output: {e}: {text}"));
    drop(radae); // SIGINT: checkpoint on shutdown
    drop(safety);
    drop(sim);

    let bumps: Vec<bool> = results.iter().map(|r| r.collided).collect();
    let n = bumps.len();
    let first = bumps[..25].iter().filter(|&&b| b).count();
    let last = bumps[n - 25..].iter().filter(|&&b| b).count();
    let relayed = seen["relayed"].as_u64().unwrap();
    let actions = seen["actions"].as_array().unwrap();
    let statuses = seen["statuses"].as_array().unwrap();
    println!(
        "ROS 2: {n} episodes in {wall:.1?}; bumps first 25 {first}, last 25 {last}; \
         peer relayed {relayed} frames, saw {} actions and {} statuses; contacts {contacts:?}; \
         images dropped by radae_node {radae_diag:?}",
        actions.len(),
        statuses.len()
    );
    for (i, r) in results.iter().enumerate() {
        assert_eq!(r.episode as usize, i, "episodes in order, none lost");
    }
    // radae_node decided from the peer's frames: without them no move is ever started.
    assert!(relayed as usize >= 5 * n, "{relayed} frames relayed");
    assert!(actions.len() >= n, "peer saw {} actions", actions.len());
    assert!(statuses.len() >= n, "peer saw {} statuses", statuses.len());
    assert_eq!(statuses.last().unwrap()["model"], "radae");
    let lgen: Vec<f64> = statuses
        .iter()
        .map(|s| s["l_gen"].as_f64().unwrap())
        .collect();
    assert!(
        lgen.windows(2).any(|w| w[0] != w[1]),
        "learning: l_gen moved"
    );
    assert_eq!(contacts.as_deref(), Some("0"), "no ground-truth contact");
    assert_eq!(
        radae_diag.as_deref(),
        Some("0"),
        "radae_node dropped no relayed frame"
    );
    let model = radae_nav::learn::checkpoint::load(&ckpt).expect("checkpoint saved on shutdown");
    assert!(model.episodes() as usize >= EPISODES - 1);
}
