//! The navigation loop's nodes over ROS 1 with Debian's tools as the real peers: roscore on a
//! free port, sim_node + safety_node + radae_node started by roslaunch from
//! launch_configs/sim.launch (found through a temporary catkin-like prefix, as an install
//! space would hold them), at least 50 episodes in simulated time, checked with rostopic,
//! rosparam and rosbag. A second test sends each kind of bad input to the nodes.

use crate::support::*;
use radae_nav::learn::Learner;
use radae_nav::ros::msg::diagnostic_msgs;
use radae_nav::ros::msg::radae_nav::{EpisodeResult, NavAction, NetworkStatus};
use radae_nav::ros::{Backend, Node, Qos};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const EPISODES: usize = 50;

/// Environment that lets roslaunch/rosrun/rospack find the prefix.
fn catkin_env(cmd: &mut Command, prefix: &Path) {
    cmd.env("CMAKE_PREFIX_PATH", prefix)
        .env("ROS_PACKAGE_PATH", prefix.join("share"))
        .env("ROS_VERSION", "1")
        .env("ROS_DISTRO", "noetic")
        .env("ROS_ETC_DIR", "/etc/ros")
        .env("ROS_ROOT", "/usr/share/ros");
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The value of `key` in the first status named like `name` of `d`.
fn diag_value(d: &diagnostic_msgs::DiagnosticArray, name: &str, key: &str) -> Option<String> {
    d.status
        .iter()
        .filter(|s| s.name.contains(name))
        .flat_map(|s| s.values.iter())
        .find(|kv| kv.key == key)
        .map(|kv| kv.value.clone())
}

#[test]
fn ros1_navigation_loop_learns_over_roslaunch() {
    // In-process rosrust: one node per process, its master from the environment.
    isolated(Isolation::Process, Duration::from_secs(600), &[], || {
        require("roslaunch");
        require("rosbag");
        require("rostopic");
        let core = Roscore::start();
        let dir = tempfile::tempdir().unwrap();
        let prefix = catkin_prefix(
            dir.path(),
            &[
                ("sim_node", env!("CARGO_BIN_EXE_sim_node")),
                ("safety_node", env!("CARGO_BIN_EXE_safety_node")),
                ("radae_node", env!("CARGO_BIN_EXE_radae_node")),
            ],
        );
        let ckpt = dir.path().join("radae.ckpt");
        let bag = dir.path().join("run.bag");
        let pydir = genpy_classes(&dir.path().join("py"));
        let log = std::fs::File::create(dir.path().join("roslaunch.log")).unwrap();

        core.export_env();
        let node = Node::init_with("nodes_ros1_monitor", Backend::Ros1, &[]).expect("monitor node");
        let episodes = node
            .subscribe::<EpisodeResult>("/radae/episode", Qos::default().with_depth(1000))
            .unwrap();
        let actions = node
            .subscribe::<NavAction>("/radae/action", Qos::default().with_depth(1000))
            .unwrap();
        let statuses = node
            .subscribe::<NetworkStatus>("/radae/status", Qos::default().with_depth(1000))
            .unwrap();
        let diags = node
            .subscribe::<diagnostic_msgs::DiagnosticArray>(
                "/diagnostics",
                Qos::default().with_depth(100),
            )
            .unwrap();

        let mut cmd = core.command("roslaunch");
        catkin_env(&mut cmd, &prefix);
        cmd.arg(manifest_dir().join("launch_configs/sim.launch"))
            .args([
                "sim_speed:=10",
                "lockstep:=true",
                "image_width:=128",
                "image_height:=96",
                "world:=indoor",
                "seed:=3",
            ])
            .arg(format!("checkpoint:={}", ckpt.display()))
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        let mut launch = Peer::spawn("roslaunch sim.launch", &mut cmd);

        let mut rec = core.command("rosbag");
        rec.args(["record", "-a", "-x", "/camera/(.*)", "-O"])
            .arg(&bag)
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(dir.path().join("rosbag_record.log")).unwrap());
        let recorder = Peer::spawn("rosbag record", &mut rec);

        let mut results: Vec<EpisodeResult> = Vec::new();
        let mut acts: Vec<NavAction> = Vec::new();
        let mut stats: Vec<NetworkStatus> = Vec::new();
        let mut last_sim_diag = None;
        let mut last_safety_diag = None;
        let mut collect = |results: &mut Vec<EpisodeResult>,
                           acts: &mut Vec<NavAction>,
                           stats: &mut Vec<NetworkStatus>| {
            results.extend(episodes.drain());
            acts.extend(actions.drain());
            stats.extend(statuses.drain());
            for d in diags.drain() {
                if d.status.iter().any(|s| s.name.contains("ground truth")) {
                    last_sim_diag = Some(d);
                } else if d.status.iter().any(|s| s.name.contains("safety layer")) {
                    last_safety_diag = Some(d);
                }
            }
        };
        let t0 = Instant::now();
        let deadline = t0 + Duration::from_secs(400);
        let mut paused_checked = false;
        let mut hz_out = String::new();
        while results.len() < EPISODES {
            assert!(
                !launch.exited(),
                "roslaunch exited early; see {}",
                dir.path().join("roslaunch.log").display()
            );
            assert!(
                Instant::now() < deadline,
                "only {} episodes in {:?}; roslaunch log:\n{}",
                results.len(),
                t0.elapsed(),
                std::fs::read_to_string(dir.path().join("roslaunch.log")).unwrap_or_default()
            );
            std::thread::sleep(Duration::from_millis(200));
            collect(&mut results, &mut acts, &mut stats);
            if !paused_checked && results.len() >= 10 {
                paused_checked = true;
                // The scan rate in sim time, by rostopic hz (rospy follows /clock).
                let mut hz = core.command("timeout");
                hz.args(["-s", "INT", "8", "rostopic", "hz", "/scan"]);
                let o = hz.output().unwrap();
                hz_out = lossy(&o.stdout);
                // A parameter set with rosparam takes effect: paused holds the next move.
                let o = core.tool("rosparam", &["set", "/radae_node/paused", "true"]);
                assert!(o.status.success(), "rosparam set: {}", lossy(&o.stderr));
                std::thread::sleep(Duration::from_secs(6)); // the move under way ends
                collect(&mut results, &mut acts, &mut stats);
                let held = acts.len();
                std::thread::sleep(Duration::from_secs(4));
                collect(&mut results, &mut acts, &mut stats);
                assert_eq!(acts.len(), held, "actions went on while paused");
                let o = core.tool("rosparam", &["set", "/radae_node/paused", "false"]);
                assert!(o.status.success());
                let resumed = Instant::now() + Duration::from_secs(30);
                while acts.len() == held {
                    assert!(Instant::now() < resumed, "no action after unpausing");
                    std::thread::sleep(Duration::from_millis(100));
                    collect(&mut results, &mut acts, &mut stats);
                }
                println!("paused at {held} actions, resumed");
            }
        }
        let wall = t0.elapsed();

        // rostopic decodes our messages live (with genpy's classes) and sees the sim clock.
        let mut echo = core.command("rostopic");
        echo.env("PYTHONPATH", &pydir)
            .args(["echo", "-n", "1", "/radae/status"]);
        let o = echo.output().unwrap();
        let status_text = lossy(&o.stdout);
        assert!(
            status_text.contains("model: \"radae\"") || status_text.contains("model: radae"),
            "rostopic echo /radae/status: {status_text} {}",
            lossy(&o.stderr)
        );
        let o = core.tool("rosparam", &["get", "/sim_node/image_width"]);
        assert_eq!(
            lossy(&o.stdout).trim(),
            "128",
            "launch argument reached the node"
        );

        collect(&mut results, &mut acts, &mut stats);
        drop(recorder);
        drop(launch); // SIGINT: radae_node saves its checkpoint on shutdown
        let model =
            radae_nav::learn::checkpoint::load(&ckpt).expect("checkpoint saved on shutdown");
        // A new radae_node resumes from it: its first (latched) status has the grown layers.
        statuses.drain();
        let mut resume = core.command(env!("CARGO_BIN_EXE_radae_node"));
        resume
            .env("ROS_VERSION", "1")
            .args(["__name:=radae_node", "_model:=radae"])
            .arg(format!("_checkpoint:={}", ckpt.display()))
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        let resumed = Peer::spawn("radae_node (resume)", &mut resume);
        let first = statuses
            .recv_timeout(Duration::from_secs(30))
            .expect("a status from the resumed radae_node");
        let want: Vec<u32> = model.layer_sizes().iter().map(|&n| n as u32).collect();
        assert_eq!(
            first.layer_sizes, want,
            "resumed with the checkpoint's layers"
        );
        println!("resumed from the checkpoint with layers {want:?}");
        drop(resumed);
        assert!(
            model.episodes() as usize >= EPISODES - 1,
            "checkpoint after {} episodes",
            model.episodes()
        );

        // What flowed.
        let bumps: Vec<bool> = results.iter().map(|r| r.collided).collect();
        let n = bumps.len();
        let first = bumps[..25].iter().filter(|&&b| b).count();
        let last = bumps[n - 25..].iter().filter(|&&b| b).count();
        println!(
            "{n} episodes in {wall:.1?} wall; bumps: first 25 {first}, last 25 {last}, total {}",
            bumps.iter().filter(|&&b| b).count()
        );
        for (i, r) in results.iter().enumerate() {
            assert_eq!(r.episode as usize, i, "episodes in order, none lost");
        }
        // ROS 1 gives no delivery before the TCP connection is up, so the monitor may miss
        // the very first action (CI saw 50 actions for 51 episodes, the first one missed);
        // every action after the first one it saw must arrive.
        let missed = acts[0].episode as usize;
        assert!(missed <= 1, "the monitor missed the first {missed} actions");
        assert!(
            acts.len() + missed >= n,
            "{} actions for {n} episodes ({missed} before the monitor connected)",
            acts.len()
        );
        // When the monitor saw the first action, it is Algorithm 1's opening S.
        if acts[0].episode == 0 {
            assert_eq!(
                acts[0].rule,
                NavAction::RULE_FIRST,
                "Algorithm 1 starts with S"
            );
            assert_eq!(acts[0].r#move, NavAction::MOVE_STRAIGHT);
        } else {
            println!("the monitor connected at episode {}", acts[0].episode);
        }
        assert!(
            acts.iter()
                .filter(|a| a.episode > 0)
                .all(|a| a.rule != NavAction::RULE_FIRST),
            "only the first move of a run is chosen by the First rule"
        );
        assert!(
            acts.iter()
                .any(|a| a.probabilities.iter().all(|p| p.is_finite())),
            "later actions carry the learner's probabilities"
        );
        // Learning happened: the network's state moved.
        assert!(stats.len() >= n, "{} statuses", stats.len());
        let lgen: Vec<f32> = stats.iter().map(|s| s.l_gen).collect();
        assert!(
            lgen.windows(2).any(|w| w[0] != w[1]),
            "the generative error never changed: {lgen:?}"
        );
        let sizes: Vec<_> = stats.iter().map(|s| s.layer_sizes.clone()).collect();
        println!(
            "layer sizes: first {:?}, last {:?}; adaptations: {}",
            sizes.first(),
            sizes.last(),
            stats
                .iter()
                .filter(|s| !s.last_adaptation.is_empty())
                .count()
        );
        let last_res = results.last().unwrap();
        println!(
            "L_NW {:.1}% L_W {:.1}% (last window)",
            last_res.l_nw, last_res.l_w
        );
        assert!(last_res.l_nw.is_finite(), "L_NW of a complete window");
        // The safety layer kept the robot out of contact, by ground truth.
        let sim_diag = last_sim_diag.expect("sim_node ground truth on /diagnostics");
        assert_eq!(
            diag_value(&sim_diag, "ground truth", "contacts").as_deref(),
            Some("0")
        );
        let safety = last_safety_diag.expect("safety_node diagnostics");
        let diag_bumps: usize = diag_value(&safety, "safety layer", "bumps")
            .unwrap()
            .parse()
            .unwrap();
        assert!(diag_bumps <= bumps.iter().filter(|&&b| b).count() + 1);
        // Scans at 40 Hz of sim time.
        let rate: f64 = hz_out
            .lines()
            .filter_map(|l| l.trim().strip_prefix("average rate: "))
            .filter_map(|v| v.trim().parse().ok())
            .next_back()
            .unwrap_or_else(|| panic!("rostopic hz /scan printed no rate: {hz_out}"));
        println!("rostopic hz /scan: {rate:.1} Hz (sim time)");
        assert!((30.0..50.0).contains(&rate), "scan rate {rate}");

        // rosbag: every topic of ours, with its type; our messages decode from the bag.
        assert!(
            bag.exists(),
            "rosbag record left no closed bag (active: {}); its log:\n{}",
            bag.with_extension("bag.active").exists(),
            std::fs::read_to_string(dir.path().join("rosbag_record.log")).unwrap_or_default()
        );
        let o = core.tool("rosbag", &["info", bag.to_str().unwrap()]);
        assert!(o.status.success(), "rosbag info: {}", lossy(&o.stderr));
        let info = lossy(&o.stdout);
        for (topic, ty) in [
            ("/radae/action", "radae_nav/NavAction"),
            ("/radae/status", "radae_nav/NetworkStatus"),
            ("/radae/episode", "radae_nav/EpisodeResult"),
            ("/radae/move_command", "radae_nav/MoveCommand"),
            ("/radae/move_status", "radae_nav/MoveStatus"),
            ("/cmd_vel", "geometry_msgs/Twist"),
            ("/scan", "sensor_msgs/LaserScan"),
            ("/odom", "nav_msgs/Odometry"),
            ("/clock", "rosgraph_msgs/Clock"),
            ("/tf", "tf2_msgs/TFMessage"),
        ] {
            let line = info
                .lines()
                .find(|l| l.contains(topic) && l.contains(ty))
                .unwrap_or_else(|| panic!("{topic} ({ty}) missing from rosbag info:\n{info}"));
            println!("bag: {}", line.trim());
        }
        if bumps.iter().any(|&b| b) {
            assert!(
                info.contains("radae_nav/BumpEvent"),
                "bumps in the bag:\n{info}"
            );
        }
        let o = core.tool(
            "rostopic",
            &[
                "echo",
                "-b",
                bag.to_str().unwrap(),
                "-n",
                "1",
                "/radae/action",
            ],
        );
        assert!(
            lossy(&o.stdout).contains("probabilities"),
            "rostopic echo -b: {}",
            lossy(&o.stderr)
        );
    });
}
