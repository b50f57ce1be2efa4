//! safety_node and radae_node against what a real robot can send them, over ROS 1 (Debian
//! roscore on a free port) and ROS 2 (ros2-client in a network namespace this test creates):
//!
//! - bad input (an Image whose data length does not match, an unknown encoding, out-of-order
//!   image and scan stamps, an all-NaN scan, a scan with NaN angle fields): each is logged,
//!   counted in /diagnostics and dropped, and the nodes keep running and accept good input;
//! - recorded scans: safety_node fed the scans and odometry of a closed-loop library run
//!   (simulator + `SafetyLayer`), in simulated time, produces the same bump events as the
//!   library did on the same input.

use crate::support::*;
use radae_nav::action::Action;
use radae_nav::checked::Validate;
use radae_nav::ros::msg::builtin_interfaces::Time;
use radae_nav::ros::msg::radae_nav::{BumpEvent, MoveCommand};
use radae_nav::ros::msg::{diagnostic_msgs, geometry_msgs, nav_msgs, rosgraph_msgs, sensor_msgs};
use radae_nav::ros::{convert, Backend, Node, Qos};
use radae_nav::safety::{SafetyConfig, SafetyEvent, SafetyLayer};
use radae_nav::sensors::{LaserScan, Odometry};
use radae_nav::sim::Simulator;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A node binary started as a peer, on `backend`, named `name`, in namespace `ns`.
fn start_node(
    backend: Backend,
    exe: &str,
    name: &str,
    ns: &str,
    params: &[(&str, &str)],
    ros1_port: Option<u16>,
    home: &std::path::Path,
) -> Peer {
    let mut cmd = Command::new(exe);
    match backend {
        Backend::Ros1 => {
            ros1_env(&mut cmd, ros1_port.expect("a ROS 1 master"), home);
            cmd.env("ROS_VERSION", "1")
                .arg(format!("__name:={name}"))
                .arg(format!("__ns:={ns}"));
            for (k, v) in params {
                cmd.arg(format!("_{k}:={v}"));
            }
        }
        Backend::Ros2 => {
            cmd.env("ROS_VERSION", "2").args([
                "--ros-args",
                "-r",
                &format!("__node:={name}"),
                "-r",
                &format!("__ns:={ns}"),
            ]);
            for (k, v) in params {
                cmd.args(["-p", &format!("{k}:={v}")]);
            }
        }
    }
    cmd.stdout(Stdio::null()).stderr(Stdio::inherit());
    Peer::spawn(name, &mut cmd)
}

fn value(d: &diagnostic_msgs::DiagnosticArray, name: &str, key: &str) -> Option<u64> {
    d.status
        .iter()
        .filter(|s| s.name.contains(name))
        .flat_map(|s| s.values.iter())
        .find(|kv| kv.key == key)
        .and_then(|kv| kv.value.parse().ok())
}

/// Waits until the newest diagnostics of node `name` satisfy `ok`.
fn wait_diag(
    sub: &radae_nav::ros::Subscription<diagnostic_msgs::DiagnosticArray>,
    name: &str,
    what: &str,
    ok: impl Fn(&diagnostic_msgs::DiagnosticArray) -> bool,
) -> diagnostic_msgs::DiagnosticArray {
    let end = Instant::now() + Duration::from_secs(30);
    let mut last = None;
    while Instant::now() < end {
        if let Some(d) = sub.recv_timeout(Duration::from_millis(200)) {
            if d.status.iter().any(|s| s.name.contains(name)) {
                if ok(&d) {
                    return d;
                }
                last = Some(d);
            }
        }
    }
    panic!("{what}: last diagnostics of {name}: {last:#?}");
}

fn scan(stamp: f64, ranges: Vec<f32>) -> sensor_msgs::LaserScan {
    let n = ranges.len();
    convert::laser_scan_to_msg(
        &LaserScan {
            stamp,
            angle_min: -1.0,
            angle_max: -1.0 + (n - 1) as f64 * 0.01,
            angle_increment: 0.01,
            scan_time: 0.025,
            range_min: 0.02,
            range_max: 5.0,
            ranges,
            ..LaserScan::default()
        },
        "laser",
    )
}

fn image(stamp: f64, encoding: &str, data_len: usize) -> sensor_msgs::Image {
    sensor_msgs::Image {
        header: convert::header(Time::from_secs(stamp), "camera"),
        height: 96,
        width: 128,
        encoding: encoding.to_string(),
        is_bigendian: 0,
        step: 128 * 3,
        data: vec![100; data_len],
    }
}

/// A closed-loop library run in node order (odometry, command, scan, tick), recorded.
struct Recording {
    scans: Vec<LaserScan>,
    odoms: Vec<Odometry>,
    commands: Vec<(usize, Action)>,
    /// cmd_vel messages each scan makes: the tick's, plus a stop published at once.
    cmd_vels: Vec<usize>,
    bumps: Vec<radae_nav::safety::BumpEvent>,
}

fn record() -> Recording {
    let cfg = SafetyConfig::default().validate().unwrap();
    let mut sim = Simulator::load("indoor", 0, 11).unwrap();
    let mut layer = SafetyLayer::new(cfg);
    let moves = [
        Action::Straight,
        Action::Left,
        Action::Straight,
        Action::Right,
    ];
    let mut rec = Recording {
        scans: vec![],
        odoms: vec![],
        commands: vec![],
        cmd_vels: vec![],
        bumps: vec![],
    };
    // safety_node ticks once at start-up, before any scan (sim time 0). The first scan is
    // stamped one step later: a zero stamp means "now" to rosrust.
    layer.tick(0.0);
    sim.step(radae_nav::geometry::Twist::ZERO, 1.0 / 40.0);
    let mut next = Some(Action::Straight);
    let mut m = 0;
    for k in 0..4000 {
        // The input as the node gets it: through the messages (f32 scan fields, quaternions).
        let odom = convert::odometry_from_msg(&convert::odometry_to_msg(
            &sim.odometry(),
            "odom",
            "base_link",
        ));
        let scan =
            convert::laser_scan_from_msg(&convert::laser_scan_to_msg(&sim.laser_scan(), "laser"))
                .unwrap();
        layer.on_odometry(&odom);
        if let Some(a) = next.take() {
            layer.start_move(a).expect("idle");
            rec.commands.push((k, a));
        }
        let out = layer.on_scan(&scan).expect("a good scan");
        rec.cmd_vels.push(1 + out.stop.is_some() as usize);
        let cmd = layer.tick(scan.stamp);
        rec.scans.push(scan);
        rec.odoms.push(odom);
        for ev in layer.take_events() {
            match ev {
                SafetyEvent::Bumped(b) => rec.bumps.push(b),
                SafetyEvent::MoveCompleted { .. }
                | SafetyEvent::ReverseFinished { .. }
                | SafetyEvent::ReverseFailed { .. }
                | SafetyEvent::MoveTimedOut { .. } => {
                    m += 1;
                    next = Some(moves[m % moves.len()]);
                }
                _ => {}
            }
        }
        sim.step(cmd, 1.0 / 40.0);
        if rec.bumps.len() >= 4 && next.is_some() {
            break;
        }
    }
    assert!(
        rec.bumps.len() >= 2,
        "the recorded run should bump: {} bumps",
        rec.bumps.len()
    );
    rec
}

fn check(backend: Backend, ros1_port: Option<u16>, home: &std::path::Path) {
    let node = Node::init_with(
        "nodes_input_test",
        backend,
        &["nodes_input_test".to_string()],
    )
    .expect("test node");
    let diags = node
        .subscribe::<diagnostic_msgs::DiagnosticArray>(
            "/diagnostics",
            Qos::default().with_depth(100),
        )
        .unwrap();

    // --- Bad input, wall time.
    let mut safety = start_node(
        backend,
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_bad",
        "/bad",
        &[("diagnostics_period", "0.2")],
        ros1_port,
        home,
    );
    let mut radae = start_node(
        backend,
        env!("CARGO_BIN_EXE_radae_node"),
        "radae_bad",
        "/bad",
        &[("model", "lr")],
        ros1_port,
        home,
    );
    let scans = node
        .publisher::<sensor_msgs::LaserScan>("/bad/scan", Qos::sensor_data())
        .unwrap();
    let images = node
        .publisher::<sensor_msgs::Image>("/bad/camera/image_raw", Qos::sensor_data())
        .unwrap();
    assert!(scans.wait_for_subscribers(1, Duration::from_secs(30)));
    assert!(images.wait_for_subscribers(1, Duration::from_secs(30)));
    std::thread::sleep(Duration::from_millis(500));
    let send = |f: &dyn Fn()| {
        f();
        std::thread::sleep(Duration::from_millis(150));
    };
    send(&|| scans.publish(scan(10.0, vec![1.0; 100])).unwrap());
    send(&|| scans.publish(scan(10.1, vec![f32::NAN; 100])).unwrap());
    send(&|| {
        let mut s = scan(10.2, vec![1.0; 100]);
        s.angle_increment = f32::NAN;
        scans.publish(s).unwrap()
    });
    send(&|| scans.publish(scan(5.0, vec![1.0; 100])).unwrap());
    send(&|| scans.publish(scan(10.3, vec![1.0; 100])).unwrap());
    let d = wait_diag(&diags, "safety_bad", "safety_node counts bad scans", |d| {
        value(d, "safety", "scans_rejected_no_valid_beams") == Some(1)
            && value(d, "safety", "scans_rejected_bad_increment") == Some(1)
            && value(d, "safety", "scans_rejected_out_of_order") == Some(1)
            && value(d, "safety", "scans_accepted") == Some(2)
    });
    println!(
        "{backend:?} safety_node: {} scans rejected, 2 accepted",
        value(&d, "safety", "scans_rejected").unwrap()
    );
    send(&|| images.publish(image(10.0, "rgb8", 1000)).unwrap());
    send(&|| images.publish(image(10.1, "yuv422", 128 * 96 * 2)).unwrap());
    send(&|| images.publish(image(10.2, "rgb8", 128 * 96 * 3)).unwrap());
    send(&|| images.publish(image(9.0, "bgr8", 128 * 96 * 3)).unwrap());
    send(&|| images.publish(image(10.4, "bgr8", 128 * 96 * 3)).unwrap());
    wait_diag(&diags, "radae_bad", "radae_node counts bad images", |d| {
        value(d, "learner", "images_dropped_size") == Some(1)
            && value(d, "learner", "images_dropped_encoding") == Some(1)
            && value(d, "learner", "images_dropped_out_of_order") == Some(1)
            && value(d, "learner", "images_dropped") == Some(3)
    });
    assert!(!safety.exited(), "safety_node died on bad input");
    assert!(!radae.exited(), "radae_node died on bad input");
    println!("{backend:?}: bad input logged, counted, dropped; nodes running");
    drop(radae);
    drop(safety);

    // --- Recorded scans, simulated time: the node's bumps are the library's.
    let rec = record();
    let clock = node
        .publisher::<rosgraph_msgs::Clock>("/clock", Qos::default())
        .unwrap();
    if backend == Backend::Ros1 {
        std::process::Command::new("rosparam")
            .args(["set", "/use_sim_time", "true"])
            .env(
                "ROS_MASTER_URI",
                format!("http://127.0.0.1:{}", ros1_port.unwrap()),
            )
            .status()
            .unwrap();
    }
    // No clock yet: the node starts at sim time 0, as the recording did.
    let eq = start_node(
        backend,
        env!("CARGO_BIN_EXE_safety_node"),
        "safety_eq",
        "/eq",
        &[("use_sim_time", "true"), ("diagnostics_period", "1000.0")],
        ros1_port,
        home,
    );
    let scans = node
        .publisher::<sensor_msgs::LaserScan>("/eq/scan", Qos::sensor_data())
        .unwrap();
    let odoms = node
        .publisher::<nav_msgs::Odometry>("/eq/odom", Qos::sensor_data())
        .unwrap();
    let commands = node
        .publisher::<MoveCommand>("/eq/radae/move_command", Qos::default())
        .unwrap();
    let cmd_vel = node
        .subscribe::<geometry_msgs::Twist>("/eq/cmd_vel", Qos::default().with_depth(100))
        .unwrap();
    let bumps = node
        .subscribe::<BumpEvent>("/eq/radae/bump", Qos::default().with_depth(100))
        .unwrap();
    assert!(scans.wait_for_subscribers(1, Duration::from_secs(30)));
    assert!(odoms.wait_for_subscribers(1, Duration::from_secs(30)));
    assert!(commands.wait_for_subscribers(1, Duration::from_secs(30)));
    let end = Instant::now() + Duration::from_secs(30);
    while clock.subscriber_count() < 1 {
        assert!(Instant::now() < end, "safety_eq never subscribed to /clock");
        std::thread::sleep(Duration::from_millis(50));
    }
    // The node's cmd_vel publisher connects to our subscription meanwhile.
    std::thread::sleep(Duration::from_secs(1));
    std::thread::sleep(Duration::from_millis(300));
    cmd_vel.drain();
    let mut c = 0;
    let mut resent = 0usize;
    let t0 = Instant::now();
    for (k, (s, o)) in rec.scans.iter().zip(&rec.odoms).enumerate() {
        clock
            .publish(rosgraph_msgs::Clock {
                clock: Time::from_secs(s.stamp),
            })
            .unwrap();
        odoms
            .publish(convert::odometry_to_msg(o, "odom", "base_link"))
            .unwrap();
        if c < rec.commands.len() && rec.commands[c].0 == k {
            commands
                .publish(MoveCommand {
                    header: convert::header(Time::from_secs(s.stamp), "base_link"),
                    episode: c as u32,
                    r#move: rec.commands[c].1.index() as u8,
                })
                .unwrap();
            c += 1;
        }
        // Odometry and the command reach the node before the scan that follows them (they
        // travel on other topics, so nothing else orders them; 3 ms was too little on a
        // loaded CI machine, where ROS 1 once diverged from the library after 1571 scans).
        std::thread::sleep(Duration::from_millis(8));
        // Scans are best effort (sensor-data QoS, as on a robot): a datagram lost on a loaded
        // machine is sent again, never skipped, so the node sees the recording's sequence.
        let scan_msg = convert::laser_scan_to_msg(s, "laser");
        scans.publish(scan_msg.clone()).unwrap();
        // Lockstep: the tick's command (and a stop, if the library made one) answers the
        // scan; the next odometry must not overtake it.
        for n in 0..rec.cmd_vels[k] {
            let mut answer = cmd_vel.recv_timeout(Duration::from_secs(3));
            if n == 0 && answer.is_none() {
                for _ in 0..3 {
                    resent += 1;
                    scans.publish(scan_msg.clone()).unwrap();
                    answer = cmd_vel.recv_timeout(Duration::from_secs(3));
                    if answer.is_some() {
                        break;
                    }
                }
            }
            assert!(answer.is_some(), "no cmd_vel after scan {k}");
        }
    }
    println!("{backend:?}: {resent} lost scans sent again");
    assert!(
        resent * 100 <= rec.scans.len(),
        "{resent} of {} scans lost: more than 1 %",
        rec.scans.len()
    );
    std::thread::sleep(Duration::from_millis(500));
    let got: Vec<BumpEvent> = bumps.drain();
    println!(
        "{backend:?}: {} scans replayed in {:.1?}; library bumps {}, node bumps {}",
        rec.scans.len(),
        t0.elapsed(),
        rec.bumps.len(),
        got.len()
    );
    assert_eq!(
        got.len(),
        rec.bumps.len(),
        "bump count: node {got:?}, library {:?}",
        rec.bumps
    );
    for (g, b) in got.iter().zip(&rec.bumps) {
        println!(
            "  bump at {:.3} s: {:.4} m at {:.3} rad",
            b.stamp, b.distance, b.bearing
        );
        assert!(
            (g.header.stamp.as_secs() - b.stamp).abs() < 1e-6,
            "{g:?} vs {b:?}"
        );
        assert_eq!(g.distance, b.distance as f32, "{g:?} vs {b:?}");
        assert_eq!(g.bearing, b.bearing as f32, "{g:?} vs {b:?}");
        assert_eq!(g.interrupted_move, b.interrupted.index() as u8);
    }
    drop(eq);
}

#[test]
fn ros1_bad_input_and_recorded_scans() {
    // In-process rosrust: one node per process, its master from the environment. Alone:
    // side by side on 2 cores, a lockstep replay starves the other's nodes and the timing
    // it relies on (see the sleep in `check`).
    isolated_alone(Isolation::Process, Duration::from_secs(240), &[], || {
        require("roscore");
        let core = Roscore::start();
        core.export_env();
        std::env::set_var("ROS_VERSION", "1");
        check(Backend::Ros1, Some(core.port), core.home.path());
    });
}

#[test]
fn ros2_bad_input_and_recorded_scans() {
    isolated_alone(
        Isolation::Netns("nodes-in"),
        Duration::from_secs(240),
        &[],
        || {
            let home = tempfile::tempdir().unwrap();
            check(Backend::Ros2, None, home.path());
        },
    );
}
