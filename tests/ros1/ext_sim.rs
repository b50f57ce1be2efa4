//! safety_node driven by an external simulator faster than real time, over ROS 1, as users
//! run it: Debian's roscore on a free port of 127.0.0.1, `/use_sim_time` true, and a rospy
//! simulator of our own (tests/support/ext_sim_ros1.py, on Debian's Python) publishing
//! /clock, /odom and /scan at 1x, 3x and 10x real time and driving the robot with /cmd_vel.
//! The laser reaches the nodes 5-35 ms of wall time behind /clock, as a simulator's sensor
//! thread does. At each speed the test sends moves on radae/move_command: every move must
//! complete, the watchdog holding the robot at most once outside the stall; then it stalls the
//! laser during a move at full speed: the robot must get a zero command within 150 ms of wall
//! time after the last scan, stay still while the stall lasts, and finish the move when scans
//! return. Each speed prints its figures (distance, holds, stop delay, distance driven blind).

use crate::support::*;
use radae_nav::ros::msg::diagnostic_msgs;
use radae_nav::ros::msg::radae_nav::{MoveCommand, MoveStatus};
use radae_nav::ros::{Backend, Node, Publisher, Qos, Subscription};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// A stalled laser must stop the robot within this much wall time of its last scan.
const STALL_STOP_WALL: f64 = 0.150;
/// The laser's latency behind /clock, ms of wall time (uniform): with 3 scan periods of sim
/// time as the only limit, it held the robot most of the time at 3x (the README has figures).
const LATENCY_MS: &str = "5-35";
/// How long the test keeps the laser stalled, wall time.
const STALL_WALL: Duration = Duration::from_millis(500);

/// The test's own ROS 1 node: commands out, statuses and diagnostics in.
struct Driver {
    commands: Publisher<MoveCommand>,
    statuses: Subscription<MoveStatus>,
    diags: Subscription<diagnostic_msgs::DiagnosticArray>,
    episode: u32,
}

/// What one speed showed.
#[derive(Debug, Default)]
struct PhaseResult {
    speed: f64,
    completed: usize,
    commanded: usize,
    other_endings: Vec<String>,
    waiting: usize,
    watchdog_trips: Option<u64>,
    move_wall: Vec<f64>,
    sim: f64,
    wall: f64,
    travelled: f64,
    stall_stop_wall: Option<f64>,
    stall_stop_sim: Option<f64>,
    stall_travel: Option<f64>,
    moved_after_stop: Option<u64>,
    stall_move_completed: bool,
    stall_speed: Option<f64>,
}

fn move_name(m: u8) -> &'static str {
    ["L", "S", "R", "recovery"].get(m as usize).unwrap_or(&"?")
}

impl Driver {
    /// Sends `mv` and waits for its ending status (or `timeout`); counts WAITING statuses.
    /// Returns the ending status, if one came.
    fn run_move(
        &mut self,
        mv: u8,
        timeout: Duration,
        res: &mut PhaseResult,
        mut during: impl FnMut(),
    ) -> Option<MoveStatus> {
        self.episode += 1;
        let episode = self.episode;
        self.commands
            .publish(MoveCommand {
                episode,
                r#move: mv,
                ..MoveCommand::default()
            })
            .unwrap();
        res.commanded += 1;
        let t0 = Instant::now();
        let end = t0 + timeout;
        while Instant::now() < end {
            during();
            let Some(s) = self.statuses.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            if s.episode != episode {
                continue;
            }
            if s.status == MoveStatus::STATUS_WAITING {
                res.waiting += 1;
                continue;
            }
            res.move_wall.push(t0.elapsed().as_secs_f64());
            if s.status == MoveStatus::STATUS_COMPLETED {
                res.completed += 1;
            } else {
                res.other_endings.push(format!(
                    "{} status {} {}",
                    move_name(mv),
                    s.status,
                    s.detail
                ));
            }
            return Some(s);
        }
        res.other_endings
            .push(format!("{}: no ending within {timeout:?}", move_name(mv)));
        None
    }

    /// The last watchdog trip count safety_node reported on /diagnostics.
    fn trips(&self) -> Option<u64> {
        self.diags
            .drain()
            .iter()
            .rev()
            .flat_map(|d| d.status.iter())
            .filter(|s| s.name.contains("safety layer"))
            .flat_map(|s| s.values.iter())
            .find(|kv| kv.key == "watchdog_trips")
            .and_then(|kv| kv.value.parse().ok())
    }
}

/// One speed: a fresh simulator (its clock starts at zero) and a fresh safety_node.
fn phase(core: &Roscore, drv: &mut Driver, dir: &Path, speed: f64, moves: &[u8]) -> PhaseResult {
    let mut res = PhaseResult {
        speed,
        ..PhaseResult::default()
    };
    let stall = dir.join(format!("stall_{speed}"));
    let _ = std::fs::remove_file(&stall);
    let script = manifest_dir().join("tests/support/ext_sim_ros1.py");
    let mut cmd = core.command(DEBIAN_PYTHON);
    cmd.arg(&script)
        .arg(speed.to_string())
        .arg(&stall)
        .arg("300")
        .arg(LATENCY_MS)
        .stderr(Stdio::inherit());
    let mut sim = JsonLines::spawn(&format!("ext_sim {speed}x"), &mut cmd);
    sim.wait_event("ready", Duration::from_secs(30), "simulator ready");

    let log = dir.join(format!("safety_node_{speed}.log"));
    let mut cmd = core.command(env!("CARGO_BIN_EXE_safety_node"));
    cmd.env("ROS_VERSION", "1")
        .args(["__name:=safety_node", "_diagnostics_period:=0.5"])
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap());
    let mut safety = Peer::spawn("safety_node", &mut cmd);
    // safety_node ticks on scans: its first cmd_vel says it is up and fed.
    sim.wait_event("cmd", Duration::from_secs(30), "a first cmd_vel");
    assert!(
        drv.commands
            .wait_for_subscribers(1, Duration::from_secs(30)),
        "safety_node never subscribed to radae/move_command"
    );
    std::thread::sleep(Duration::from_millis(500));
    drv.statuses.drain();

    // A move is a few seconds of sim time; the layer's own move timeout is 30 s of it.
    let timeout = Duration::from_secs_f64(40.0 / speed + 5.0);
    for &mv in moves {
        drv.run_move(mv, timeout, &mut res, || {});
        assert!(!safety.exited(), "safety_node died; see {}", log.display());
    }

    // The laser stalls while the robot drives at full speed (lines of earlier moves skipped).
    sim.pump(Duration::from_millis(0));
    sim.seen.clear();
    let mut stall_started = None;
    let mut stall_done = false;
    let ended = drv.run_move(MoveCommand::MOVE_STRAIGHT, timeout, &mut res, || {
        if stall_done {
            return;
        }
        sim.pump(Duration::from_millis(0));
        match stall_started {
            None if !sim.events("moving").is_empty() => {
                std::fs::write(&stall, "").unwrap();
                stall_started = Some(Instant::now());
            }
            Some(t) if t.elapsed() >= STALL_WALL => {
                std::fs::remove_file(&stall).unwrap();
                stall_done = true;
            }
            _ => {}
        }
    });
    res.stall_move_completed = ended.is_some_and(|s| s.status == MoveStatus::STATUS_COMPLETED);
    let _ = std::fs::remove_file(&stall);
    if stall_started.is_some() {
        for e in sim
            .events("stall")
            .iter()
            .chain(&sim.events("stall_stopped"))
        {
            println!("{speed}x simulator: {e}");
        }
        res.stall_speed = sim.events("stall").first().and_then(|e| e["v"].as_f64());
        if let Some(s) = sim.events("stall_stopped").first() {
            res.stall_stop_wall = s["wall_delay"].as_f64();
            res.stall_stop_sim = s["sim_delay"].as_f64();
        }
        let resume = sim.wait_event("resume", Duration::from_secs(10), "scans resumed");
        res.stall_travel = resume["travelled_during_stall"].as_f64();
        res.moved_after_stop = resume["moved_after_stop"].as_u64();
    }
    std::thread::sleep(Duration::from_millis(700));
    res.watchdog_trips = drv.trips();
    drop(safety);
    // What safety_node said about holds and timeouts, for the failure message.
    let said = std::fs::read_to_string(&log).unwrap_or_default();
    for line in said
        .lines()
        .filter(|l| l.contains("watchdog") || l.contains("timed out") || l.contains("bump"))
        .take(12)
    {
        println!("{speed}x safety_node: {line}");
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
    println!(
        "{speed}x: {}/{} moves completed, sim {:.1} s in {:.1} s wall ({:.2}x), {:.2} m \
         travelled, {} WAITING statuses, watchdog trips {:?}, move wall times {:?}, \
         other endings {:?}; stall: stop after {:?} s wall / {:?} s sim, {:?} m driven \
         blind, {:?} non-zero commands after the stop, stall move completed {}",
        res.completed,
        res.commanded,
        res.sim,
        res.wall,
        res.sim / res.wall.max(1e-9),
        res.travelled,
        res.waiting,
        res.watchdog_trips,
        res.move_wall
            .iter()
            .map(|t| format!("{t:.2}"))
            .collect::<Vec<_>>(),
        res.other_endings,
        res.stall_stop_wall,
        res.stall_stop_sim,
        res.stall_travel,
        res.moved_after_stop,
        res.stall_move_completed,
    );
    res
}

#[test]
fn ros1_external_simulator_faster_than_real_time() {
    // In-process rosrust: one node per process, its master from the environment.
    isolated_alone(Isolation::Process, Duration::from_secs(600), &[], || {
        require("roscore");
        require_python(
            DEBIAN_PYTHON,
            &[
                "rospy",
                "rosgraph_msgs.msg",
                "geometry_msgs.msg",
                "nav_msgs.msg",
                "sensor_msgs.msg",
            ],
        );
        let core = Roscore::start();
        let o = core.tool("rosparam", &["set", "/use_sim_time", "true"]);
        assert!(o.status.success(), "rosparam set /use_sim_time");
        let dir = tempfile::tempdir().unwrap();
        core.export_env();
        let node = Node::init_with("ext_sim_test", Backend::Ros1, &[]).expect("test node");
        let mut drv = Driver {
            commands: node
                .publisher::<MoveCommand>("/radae/move_command", Qos::default())
                .unwrap(),
            statuses: node
                .subscribe::<MoveStatus>("/radae/move_status", Qos::default().with_depth(1000))
                .unwrap(),
            diags: node
                .subscribe::<diagnostic_msgs::DiagnosticArray>(
                    "/diagnostics",
                    Qos::default().with_depth(100),
                )
                .unwrap(),
            episode: 0,
        };
        let (l, s, r) = (
            MoveCommand::MOVE_LEFT,
            MoveCommand::MOVE_STRAIGHT,
            MoveCommand::MOVE_RIGHT,
        );
        let t0 = Instant::now();
        let results: Vec<PhaseResult> = [
            (1.0, vec![s]),
            (3.0, vec![l, s, r]),
            // Six moves that keep the robot near its start (turns mostly one way).
            (10.0, vec![l, l, r, l, l, l]),
        ]
        .into_iter()
        .map(|(speed, moves)| phase(&core, &mut drv, dir.path(), speed, &moves))
        .collect();
        println!("all speeds in {:.1} s wall", t0.elapsed().as_secs_f64());
        for r in &results {
            let x = r.speed;
            assert_eq!(
                r.completed, r.commanded,
                "{x}x: every move completes (other endings: {:?})",
                r.other_endings
            );
            // The stall's hold, and at most one more: a loaded machine may starve a stream for
            // 75 ms of wall time (without the wall clock the 3x run had hundreds).
            assert!(
                (1..=2).contains(&r.waiting),
                "{x}x: {} holds, the stall's and more",
                r.waiting
            );
            assert!(
                r.stall_speed.is_some_and(|v| v > 0.2),
                "{x}x: the laser stalled at speed ({:?} m/s)",
                r.stall_speed
            );
            assert!(r.stall_move_completed, "{x}x: the stalled move completes");
            let stop = r.stall_stop_wall.expect("a zero cmd_vel during the stall");
            assert!(
                stop <= STALL_STOP_WALL,
                "{x}x: stopped {stop:.3} s of wall time after the last scan"
            );
            assert_eq!(r.moved_after_stop, Some(0), "{x}x: still while stalled");
        }
    });
}
