//! Our messages as the rest of ROS uses them, through the bindings the package's own colcon
//! builds install (tests/colcon_build.sh): rosidl's typesupport on ROS 2, genmsg's (genpy,
//! gencpp) on ROS 1. With sim_node + safety_node + radae_node running:
//!
//! - ROS 2 (in a network namespace; the genuine Jazzy venv of `support::ros2_venv` with
//!   the colcon install tree as overlay, as `source install/setup.bash` would give):
//!   `ros2 interface show radae_nav/msg/EpisodeResult`, the real `ros2 topic echo
//!   /radae/episode --once` decoding a live episode, and an rclpy node importing
//!   radae_nav.msg (tests/support/msgs_peer_ros2.py) receiving EpisodeResult and
//!   NavAction with the values our own subscriber decoded.
//! - ROS 1 (Debian's roscore on a free port, the nodes started by roslaunch from the catkin
//!   install tree): `rosmsg show radae_nav/EpisodeResult`, live `rostopic echo -n 1
//!   /radae/episode`, a rospy node importing radae_nav.msg (msgs_peer_ros1.py) receiving both
//!   types with the values our subscriber decoded, and every genpy class's md5sum equal to
//!   the one our Rust ROS 1 messages use.
//!
//! The install trees come from $RADAE_ROS2_INSTALL and $RADAE_ROS1_INSTALL (colcon install
//! bases holding `radae_nav/`, copies scripts/test.sh makes with tests/colcon_build.sh);
//! without them the test runs that script itself (a few minutes). Without the ROS 2 venv
//! the ROS 2 test skips loudly (fails in CI). Run: `cargo test --test ros_tools msgs::`.

use crate::support::*;
use radae_nav::ros::msg::radae_nav::{EpisodeResult, NavAction};
use radae_nav::ros::msg::{catalog, Message};
use radae_nav::ros::{Backend, Node, Qos, Subscription};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Handed to the test inside the namespace: the venv and the ROS 2 install base.
const ENV_VENV: &str = "RADAE_TEST_MSGS_VENV";
const ENV_INSTALL: &str = "RADAE_TEST_MSGS_INSTALL";
/// Messages of each type the Python peers must receive.
const WANT: usize = 3;

/// The colcon install bases (each holding `radae_nav/`): ROS 2, ROS 1.
struct Installs {
    ros2: PathBuf,
    ros1: PathBuf,
}

/// The install trees scripts/test.sh named, or ones tests/colcon_build.sh makes now (both
/// builds, no `colcon test`), once per test binary.
fn installs() -> &'static Installs {
    static INSTALLS: OnceLock<Installs> = OnceLock::new();
    INSTALLS.get_or_init(|| {
        // The features this test was built with, so the binaries cargo leaves in the target
        // directory are the ones the next `cargo test` expects.
        let features = if cfg!(feature = "camera") {
            "camera"
        } else {
            ""
        };
        let i = colcon_installs("ros-tools-msgs-install", features, true);
        Installs {
            ros2: i.ros2,
            ros1: i.ros1.unwrap(),
        }
    })
}

/// The message fields both Python peers report, from our own subscriber's decoding.
fn episode_json(m: &EpisodeResult) -> Vec<(&'static str, Value)> {
    let f = |x: f32| Value::from(x as f64);
    vec![
        ("episode", m.episode.into()),
        ("move", m.r#move.into()),
        ("collided", m.collided.into()),
        ("weighted_bump", f(m.weighted_bump)),
        ("l_nw", f(m.l_nw)),
        ("l_w", f(m.l_w)),
        ("train_ms", f(m.train_ms)),
        ("predict_ms", f(m.predict_ms)),
        ("frame_id", m.header.frame_id.clone().into()),
    ]
}

/// The `event` lines of `peer` that equal no message our subscriber got (`ours`), each with
/// ours of the same episode, for the failure message.
fn unmatched<M: std::fmt::Debug>(
    peer: &JsonLines,
    event: &str,
    ours: &[M],
    fields: impl Fn(&M) -> Vec<(&'static str, Value)>,
    episode: impl Fn(&M) -> u32,
) -> Vec<String> {
    peer.events(event)
        .into_iter()
        .filter(|g| {
            !ours
                .iter()
                .any(|m| fields(m).into_iter().all(|(k, v)| g[k] == v))
        })
        .map(|g| {
            let n = g["episode"].as_u64().unwrap() as u32;
            let same: Vec<&M> = ours.iter().filter(|m| episode(m) == n).collect();
            format!("peer {g}; ours of episode {n}: {same:?}")
        })
        .collect()
}

/// Waits (up to 10 s: our subscriber may get the last ones a moment after the peer) until
/// every message `peer` received equals one our subscriptions received; their numbers.
/// `ours_e` and `ours_a` collect what the subscriptions delivered.
fn same_as_ours(
    peer: &JsonLines,
    episodes: &Subscription<EpisodeResult>,
    actions: &Subscription<NavAction>,
    ours_e: &mut Vec<EpisodeResult>,
    ours_a: &mut Vec<NavAction>,
) -> (usize, usize) {
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        ours_e.extend(episodes.drain());
        ours_a.extend(actions.drain());
        let mut bad = unmatched(peer, "episode", ours_e, episode_json, |m| m.episode);
        bad.extend(unmatched(peer, "action", ours_a, action_json, |m| {
            m.episode
        }));
        if bad.is_empty() {
            break;
        }
        assert!(
            Instant::now() < end,
            "the peer received messages our subscriber did not (or decoded otherwise):\n{}",
            bad.join("\n")
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let (e, a) = (peer.events("episode").len(), peer.events("action").len());
    assert!(e >= WANT && a >= WANT, "peer: {e} episodes, {a} actions");
    (e, a)
}

/// The index in `ours_e` of our subscriber's episode `n`. The echo ends after
/// [`same_as_ours`] and may have printed a later episode than any our subscriber had then:
/// keeps collecting from `episodes` for up to 10 s before giving up.
fn ours_of_episode(
    episodes: &Subscription<EpisodeResult>,
    ours_e: &mut Vec<EpisodeResult>,
    n: u32,
) -> usize {
    let end = Instant::now() + Duration::from_secs(10);
    loop {
        ours_e.extend(episodes.drain());
        if let Some(i) = ours_e.iter().position(|m| m.episode == n) {
            return i;
        }
        assert!(
            Instant::now() < end,
            "episode {n} of the echo not seen by our subscriber within 10 s (ours: {:?})",
            ours_e.iter().map(|m| m.episode).collect::<Vec<_>>()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn action_json(m: &NavAction) -> Vec<(&'static str, Value)> {
    let p: Vec<Value> = m
        .probabilities
        .iter()
        .map(|&x| {
            if x.is_finite() {
                Value::from(x as f64)
            } else {
                Value::Null
            }
        })
        .collect();
    vec![
        ("episode", m.episode.into()),
        ("move", m.r#move.into()),
        ("rule", m.rule.into()),
        ("probabilities", p.into()),
        ("frame_id", m.header.frame_id.clone().into()),
    ]
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Every field line of msg/`name`.msg (comments and blank lines dropped).
fn msg_lines(name: &str) -> Vec<String> {
    std::fs::read_to_string(manifest_dir().join("msg").join(format!("{name}.msg")))
        .unwrap()
        .lines()
        .map(|l| l.split('#').next().unwrap().trim().to_string())
        .filter(|l| !l.is_empty())
        .collect()
}

#[test]
fn ros2_cli_and_rclpy_use_our_typesupport() {
    let Some(venv) = ros2_venv() else { return };
    let install = &installs().ros2;
    assert!(
        install
            .join("radae_nav/lib/python3.11/site-packages/radae_nav/msg")
            .is_dir(),
        "{}: no rosidl Python bindings of radae_nav",
        install.display()
    );
    // The re-run runs the lines above too: it must find the trees, not build them again
    // beside the ROS 1 test using them.
    let ros1 = &installs().ros1;
    let envs = [
        (ENV_VENV, venv.as_os_str()),
        (ENV_INSTALL, install.as_os_str()),
        ("RADAE_ROS2_INSTALL", install.as_os_str()),
        ("RADAE_ROS1_INSTALL", ros1.as_os_str()),
    ];
    let netns = Isolation::Netns("tools-msgs");
    isolated(netns, Duration::from_secs(400), &envs, ros2_inside);
}

fn ros2_inside() {
    let venv = PathBuf::from(std::env::var(ENV_VENV).unwrap());
    let overlay = PathBuf::from(std::env::var(ENV_INSTALL).unwrap()).join("radae_nav");
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("ros2_logs");
    std::fs::create_dir_all(&logs).unwrap();
    let ros2 = |program: &str| ros2_command(&venv, program, &[overlay.as_path()], &logs);

    // The type as `ros2 interface show` prints it: every line of msg/, Header expanded.
    let out = output_ok(
        ros2("ros2").args(["interface", "show", "radae_nav/msg/EpisodeResult"]),
        "ros2 interface show radae_nav/msg/EpisodeResult",
    );
    let shown = lossy(&out.stdout);
    let lines: Vec<&str> = shown.lines().map(str::trim_end).collect();
    for l in msg_lines("EpisodeResult") {
        assert!(lines.contains(&l.as_str()), "`{l}` not in:\n{shown}");
    }
    assert!(lines.contains(&"\tstring frame_id"), "{shown}");

    let ckpt = dir.path().join("radae.ckpt");
    let mut sim = ros2_node(
        env!("CARGO_BIN_EXE_sim_node"),
        "sim_node",
        Some("sim_node.yaml"),
        &[
            "sim_speed:=10.0",
            "lockstep:=true",
            "image_width:=128",
            "image_height:=96",
            "seed:=5",
        ],
        None,
    );
    let mut safety = ros2_node(
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_node",
        Some("safety_node.yaml"),
        &["use_sim_time:=true"],
        None,
    );
    let ckpt_param = format!("checkpoint:={}", ckpt.display());
    let mut radae = ros2_node(
        env!("CARGO_BIN_EXE_radae_node"),
        "radae_node",
        Some("radae_node.yaml"),
        &["use_sim_time:=true", "seed:=5", &ckpt_param],
        None,
    );
    let node = Node::init_with("msgs_monitor", Backend::Ros2, &["monitor".to_string()])
        .expect("monitor node");
    let episodes = node
        .subscribe::<EpisodeResult>("/radae/episode", Qos::default().with_depth(1000))
        .unwrap();
    let actions = node
        .subscribe::<NavAction>("/radae/action", Qos::default().with_depth(1000))
        .unwrap();

    // The rclpy node on our classes, and `ros2 topic echo --once`, started together.
    let mut cmd = ros2("python");
    cmd.arg(manifest_dir().join("tests/support/msgs_peer_ros2.py"))
        .args(["240", &WANT.to_string()])
        .stderr(Stdio::inherit());
    let mut peer = JsonLines::spawn("rclpy peer", &mut cmd);
    let ready = peer.wait_event("ready", Duration::from_secs(30), "rclpy peer up");
    let module = ready["module"].as_str().unwrap();
    assert!(
        module.starts_with(overlay.to_str().unwrap()),
        "radae_nav.msg from {module}, not the colcon install"
    );
    // Once an episode flowed, so `ros2 topic echo` finds the topic's type by discovery as
    // a user's does (it gives up on a topic not yet discovered).
    peer.wait_event(
        "episode",
        Duration::from_secs(180),
        "a first episode at rclpy",
    );
    let mut echo_cmd = ros2("ros2");
    echo_cmd.args(["topic", "echo", "/radae/episode", "--once", "--no-daemon"]);
    echo_cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let echo = Peer::spawn("ros2 topic echo", &mut echo_cmd);

    let t0 = Instant::now();
    let done = peer.wait_until(
        Duration::from_secs(240),
        "the rclpy peer's messages",
        |seen| seen.iter().find(|v| v["event"] == "done").cloned(),
    );
    let (mut ours_e, mut ours_a) = (Vec::new(), Vec::new());
    let (e, a) = same_as_ours(&peer, &episodes, &actions, &mut ours_e, &mut ours_a);
    eprintln!(
        "rclpy peer: {done} after {:?}; each of its {e} episodes and {a} actions equal to one of \
         the {} and {} our subscriber got",
        t0.elapsed(),
        ours_e.len(),
        ours_a.len()
    );
    assert!(
        !sim.exited() && !safety.exited() && !radae.exited(),
        "a node exited"
    );
    let out = echo
        .wait_output(Duration::from_secs(60))
        .expect("ros2 topic echo --once did not end");
    let text = lossy(&out.stdout);
    assert!(
        out.status.success(),
        "ros2 topic echo: {text}{}",
        lossy(&out.stderr)
    );
    eprintln!("ros2 topic echo /radae/episode --once:\n{text}");
    let echoed: serde_yaml_ng::Value =
        serde_yaml_ng::from_str(text.trim_end().trim_end_matches("---").trim_end())
            .unwrap_or_else(|e| panic!("ros2 topic echo printed no YAML message: {e}\n{text}"));
    let n = echoed["episode"].as_u64().expect("episode in the echo") as u32;
    let i = ours_of_episode(&episodes, &mut ours_e, n);
    let mine = &ours_e[i];
    assert_eq!(echoed["move"].as_u64(), Some(u64::from(mine.r#move)));
    assert_eq!(echoed["collided"].as_bool(), Some(mine.collided));
    // L_NW is NaN until a window of 25 episodes is complete: compare bit for bit.
    let l_nw = echoed["l_nw"].as_f64().expect("l_nw in the echo");
    assert!(
        l_nw.to_bits() == f64::from(mine.l_nw).to_bits() || (l_nw.is_nan() && mine.l_nw.is_nan()),
        "l_nw: echo {l_nw}, ours {}",
        mine.l_nw
    );
    assert_eq!(
        echoed["header"]["frame_id"].as_str(),
        Some(mine.header.frame_id.as_str())
    );

    for (event, ty) in [
        ("episode", "radae_nav.msg._episode_result.EpisodeResult"),
        ("action", "radae_nav.msg._nav_action.NavAction"),
    ] {
        for m in peer.events(event) {
            assert_eq!(m["type"], ty, "{m}");
        }
    }
    drop(radae);
    drop(safety);
    drop(sim);
}

/// The environment a ROS 1 user has after sourcing the catkin install (`prefix` is its
/// radae_nav/ base): catkin's setup.bash names the path it was built for, so the copy is
/// put on the paths directly.
fn catkin_env(cmd: &mut Command, prefix: &Path) {
    cmd.env("CMAKE_PREFIX_PATH", prefix)
        .env(
            "ROS_PACKAGE_PATH",
            format!("{}:/usr/share", prefix.join("share").display()),
        )
        .env("PYTHONPATH", prefix.join("lib/python3/dist-packages"))
        .env("ROS_VERSION", "1")
        .env("ROS_DISTRO", "noetic")
        .env("ROS_ETC_DIR", "/etc/ros")
        .env("ROS_ROOT", "/usr/share/ros");
}

#[test]
fn ros1_tools_and_rospy_use_our_genmsg_classes() {
    // Built once, here; the re-run finds them through the variables scripts/test.sh sets.
    let i = installs();
    let envs = [
        ("RADAE_ROS2_INSTALL", i.ros2.as_os_str()),
        ("RADAE_ROS1_INSTALL", i.ros1.as_os_str()),
    ];
    // In-process rosrust: one node per process, its master from the environment.
    isolated(Isolation::Process, Duration::from_secs(600), &envs, || {
        require("roslaunch");
        require("rostopic");
        require("rosmsg");
        let prefix = installs().ros1.join("radae_nav");
        let py = prefix.join("lib/python3/dist-packages/radae_nav/msg");
        assert!(py.is_dir(), "{}: no genpy classes", py.display());
        let core = Roscore::start();
        let tool = |program: &str, args: &[&str]| {
            let mut c = core.command(program);
            catkin_env(&mut c, &prefix);
            c.args(args);
            c
        };

        // rosmsg show: the fields of msg/, Header expanded as ROS 1 has it.
        let out = output_ok(
            &mut tool("rosmsg", &["show", "radae_nav/EpisodeResult"]),
            "rosmsg show radae_nav/EpisodeResult",
        );
        let shown = lossy(&out.stdout);
        let lines: Vec<&str> = shown.lines().collect();
        for l in msg_lines("EpisodeResult") {
            assert!(lines.contains(&l.as_str()), "`{l}` not in:\n{shown}");
        }
        assert!(lines.contains(&"  uint32 seq"), "{shown}");

        // Every genpy class's md5sum is the one our ROS 1 messages publish with.
        let ours: Vec<_> = catalog()
            .into_iter()
            .filter(|t| t.type_name.starts_with("radae_nav/"))
            .collect();
        let code = "import sys, radae_nav.msg as m\nfor t in sys.argv[1:]:\n    \
                print(t, getattr(m, t.split('/')[1])._md5sum)";
        let mut c = tool(DEBIAN_PYTHON, &["-c", code]);
        c.args(ours.iter().map(|t| t.type_name));
        let out = output_ok(&mut c, "import radae_nav.msg");
        let md5s = lossy(&out.stdout);
        for t in &ours {
            assert!(
                md5s.lines()
                    .any(|l| l == format!("{} {}", t.type_name, t.ros1_md5sum)),
                "{}: our md5 {} not genpy's:\n{md5s}",
                t.type_name,
                t.ros1_md5sum
            );
        }
        assert_eq!(md5s.lines().count(), ours.len(), "{md5s}");

        // The loop from the catkin install, as a user would launch it.
        let dir = tempfile::tempdir().unwrap();
        let ckpt = dir.path().join("radae.ckpt");
        let log_path = dir.path().join("roslaunch.log");
        let log = std::fs::File::create(&log_path).unwrap();
        let mut cmd = core.command("roslaunch");
        catkin_env(&mut cmd, &prefix);
        cmd.arg(prefix.join("share/radae_nav/launch_configs/sim.launch"))
            .args([
                "sim_speed:=10",
                "lockstep:=true",
                "image_width:=128",
                "image_height:=96",
                "seed:=5",
            ])
            .arg(format!("checkpoint:={}", ckpt.display()))
            .stdout(log.try_clone().unwrap())
            .stderr(log);
        let mut launch = Peer::spawn("roslaunch sim.launch", &mut cmd);

        core.export_env();
        let node = Node::init_with("msgs_monitor", Backend::Ros1, &[]).expect("monitor node");
        let episodes = node
            .subscribe::<EpisodeResult>("/radae/episode", Qos::default().with_depth(1000))
            .unwrap();
        let actions = node
            .subscribe::<NavAction>("/radae/action", Qos::default().with_depth(1000))
            .unwrap();
        let mut pcmd = core.command(DEBIAN_PYTHON);
        catkin_env(&mut pcmd, &prefix);
        pcmd.arg(manifest_dir().join("tests/support/msgs_peer_ros1.py"))
            .args(["240", &WANT.to_string()])
            .stderr(Stdio::inherit());
        let mut peer = JsonLines::spawn("rospy peer", &mut pcmd);
        let ready = peer.wait_event("ready", Duration::from_secs(30), "rospy peer up");
        assert!(
            ready["module"]
                .as_str()
                .unwrap()
                .starts_with(prefix.to_str().unwrap()),
            "radae_nav.msg from {ready}, not the catkin install"
        );
        let mut echo = tool("rostopic", &["echo", "-n", "1", "/radae/episode"]);
        echo.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        let echo = Peer::spawn("rostopic echo", &mut echo);

        let t0 = Instant::now();
        let done = peer.wait_until(
            Duration::from_secs(240),
            "the rospy peer's messages",
            |seen| seen.iter().find(|v| v["event"] == "done").cloned(),
        );
        assert!(
            !launch.exited(),
            "roslaunch exited:\n{}",
            std::fs::read_to_string(&log_path).unwrap_or_default()
        );
        let (mut ours_e, mut ours_a) = (Vec::new(), Vec::new());
        let (e, a) = same_as_ours(&peer, &episodes, &actions, &mut ours_e, &mut ours_a);
        eprintln!(
        "rospy peer: {done} after {:?}; each of its {e} episodes and {a} actions equal to one of \
         the {} and {} our subscriber got",
        t0.elapsed(),
        ours_e.len(),
        ours_a.len()
    );
        let md5_of = |name: &str| {
            ours.iter()
                .find(|t| t.type_name == name)
                .unwrap()
                .ros1_md5sum
                .clone()
        };
        for (event, ty) in [
            ("episode", EpisodeResult::TYPE_NAME),
            ("action", NavAction::TYPE_NAME),
        ] {
            for m in peer.events(event) {
                assert_eq!(m["type"], ty, "{m}");
                assert_eq!(m["md5"].as_str(), Some(md5_of(ty).as_str()), "{m}");
            }
        }

        let out = echo
            .wait_output(Duration::from_secs(60))
            .expect("rostopic echo -n 1 did not end");
        let text = lossy(&out.stdout);
        assert!(
            out.status.success(),
            "rostopic echo: {text}{}",
            lossy(&out.stderr)
        );
        eprintln!("rostopic echo -n 1 /radae/episode:\n{text}");
        let echoed: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(text.trim_end().trim_end_matches("---").trim_end())
                .unwrap_or_else(|e| panic!("rostopic echo printed no YAML message: {e}\n{text}"));
        let n = echoed["episode"].as_u64().expect("episode in the echo") as u32;
        let i = ours_of_episode(&episodes, &mut ours_e, n);
        let mine = &ours_e[i];
        assert_eq!(echoed["move"].as_u64(), Some(u64::from(mine.r#move)));
        assert_eq!(echoed["collided"].as_bool(), Some(mine.collided));
        assert_eq!(
            echoed["header"]["frame_id"].as_str(),
            Some(mine.header.frame_id.as_str())
        );
        drop(peer);
        drop(launch);
    });
}
