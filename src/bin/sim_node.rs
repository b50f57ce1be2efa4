//! `sim_node`: the embedded simulator ([`radae_nav::sim::Simulator`]) as a ROS node, standing
//! in for the robot, its camera and its Hokuyo.
//!
//! Publishes `scan` (sensor_msgs/LaserScan, every step), `odom` (nav_msgs/Odometry),
//! `/tf` (odom -> base_link), `/tf_static` (base_link -> laser, base_link -> camera),
//! `camera/image_raw` and `camera/camera_info` (at `camera_rate`), `/clock` (with
//! `publish_clock`), and `/diagnostics` with the ground truth (contacts, clearance, pose).
//! Subscribes `cmd_vel` (geometry_msgs/Twist).
//!
//! Parameters: `world` (built-in name or JSON file), `start` (0-based start location),
//! `seed`, `rate` (Hz, physics and laser; 40), `camera_rate` (Hz; 10), `image_width`,
//! `image_height` (640x480), `encoding` (rgb8 | bgr8), `sim_speed` (sim seconds per wall
//! second), `publish_clock` (true), `lockstep` (wait for the cmd_vel answering each scan, up
//! to `lockstep_timeout` wall seconds: reproducible runs on a loaded machine).

use radae_nav::geometry::Pose2D;
use radae_nav::geometry::Twist;
use radae_nav::ros::msg::builtin_interfaces::Time;
use radae_nav::ros::msg::{
    diagnostic_msgs, geometry_msgs, nav_msgs, rosgraph_msgs, sensor_msgs, tf2_msgs,
};
use radae_nav::ros::{convert, Node, Qos, RosError};
use radae_nav::sim::Simulator;
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim_node: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), RosError> {
    let node = Node::init("sim_node")?;
    let world: String = node.param_or("world", "indoor".to_string())?;
    let start: usize = node.param_or("start", 0)?;
    let seed: u64 = node.param_or("seed", 1)?;
    let rate: f64 = node.param_or("rate", 40.0)?;
    let camera_rate: f64 = node.param_or("camera_rate", 10.0)?;
    let width: u32 = node.param_or("image_width", 640)?;
    let height: u32 = node.param_or("image_height", 480)?;
    let encoding: String = node.param_or("encoding", "rgb8".to_string())?;
    let sim_speed: f64 = node.param_or("sim_speed", 1.0)?;
    let publish_clock: bool = node.param_or("publish_clock", true)?;
    let lockstep: bool = node.param_or("lockstep", false)?;
    let lockstep_timeout: f64 = node.param_or("lockstep_timeout", 0.5)?;
    if !(rate > 0.0 && camera_rate > 0.0 && sim_speed > 0.0) {
        return Err(RosError::Config(format!(
            "rate {rate}, camera_rate {camera_rate} and sim_speed {sim_speed} must be positive"
        )));
    }
    if encoding != "rgb8" && encoding != "bgr8" {
        return Err(RosError::Config(format!(
            "encoding `{encoding}`: rgb8 or bgr8"
        )));
    }
    let mut sim = Simulator::load(&world, start, seed)
        .map_err(|e| RosError::Config(format!("world `{world}`: {e}")))?;
    let dt = 1.0 / rate;
    let camera_every = (rate / camera_rate).round().max(1.0) as u64;
    let hfov = sim.config().camera.hfov_deg.to_radians();

    let cmds = node.subscribe::<geometry_msgs::Twist>("cmd_vel", Qos::default())?;
    let scan_pub = node.publisher::<sensor_msgs::LaserScan>("scan", Qos::sensor_data())?;
    let odom_pub = node.publisher::<nav_msgs::Odometry>("odom", Qos::sensor_data())?;
    let tf_pub = node.publisher::<tf2_msgs::TFMessage>("/tf", Qos::default())?;
    let tf_static = node.publisher::<tf2_msgs::TFMessage>("/tf_static", Qos::latched())?;
    let image_pub = node.publisher::<sensor_msgs::Image>("camera/image_raw", Qos::sensor_data())?;
    let info_pub =
        node.publisher::<sensor_msgs::CameraInfo>("camera/camera_info", Qos::sensor_data())?;
    let clock_pub = if publish_clock {
        Some(node.publisher::<rosgraph_msgs::Clock>("/clock", Qos::default())?)
    } else {
        None
    };
    let diag_pub =
        node.publisher::<diagnostic_msgs::DiagnosticArray>("/diagnostics", Qos::default())?;

    let stamp0 = Time::from_secs(sim.time());
    // The mounts relative to the base, not the laser's pose in the world.
    let laser = Pose2D::new(sim.config().laser.mount_x, 0.0, 0.0);
    let camera_mount = Pose2D::new(sim.config().camera.mount_x, 0.0, 0.0);
    tf_static.publish(tf2_msgs::TFMessage {
        transforms: vec![
            convert::transform(stamp0, "base_link", "laser", &laser),
            convert::transform(stamp0, "base_link", "camera", &camera_mount),
        ],
    })?;
    node.info(format!(
        "sim_node: world `{world}` start {start} seed {seed}, {rate} Hz, camera {width}x{height} \
         {encoding} at {camera_rate} Hz, sim speed {sim_speed}{}",
        if lockstep { ", lockstep" } else { "" }
    ));

    let mut cmd = Twist::ZERO;
    let mut cmd_stamp: Option<f64> = None;
    let mut step: u64 = 0;
    let wall0 = Instant::now();
    let sim0 = sim.time();
    let publish = |sim: &mut Simulator, step: u64| -> Result<(), RosError> {
        let now = Time::from_secs(sim.time());
        if let Some(c) = &clock_pub {
            c.publish(rosgraph_msgs::Clock { clock: now })?;
        }
        let odom = sim.odometry();
        odom_pub.publish(convert::odometry_to_msg(&odom, "odom", "base_link"))?;
        tf_pub.publish(tf2_msgs::TFMessage {
            transforms: vec![convert::transform(now, "odom", "base_link", &odom.pose)],
        })?;
        if step % camera_every == 0 {
            let frame = sim.render_rgb(width as usize, height as usize);
            let mut msg = convert::image_to_msg(&frame, "camera");
            if encoding == "bgr8" {
                for px in msg.data.chunks_exact_mut(3) {
                    px.swap(0, 2);
                }
                msg.encoding = "bgr8".into();
            }
            image_pub.publish(msg)?;
            info_pub.publish(convert::camera_info(now, "camera", width, height, hfov))?;
        }
        if step % (rate as u64).max(1) == 0 {
            let truth = sim.ground_truth();
            diag_pub.publish(radae_nav::ros::nav::ground_truth_diagnostics(
                &node.name(),
                now,
                &truth,
            ))?;
        }
        // The scan last: a lockstep safety node answers it with the next command.
        scan_pub.publish(convert::laser_scan_to_msg(&sim.laser_scan(), "laser"))?;
        Ok(())
    };
    // One step first: a zero stamp means "now" to ROS 1 publishers, not sim time 0.
    sim.step(Twist::ZERO, dt);
    publish(&mut sim, step)?;
    while node.ok() {
        // The command answering the last scan (lockstep), or the newest one.
        let mut got = false;
        if lockstep {
            if let Some(c) = cmds.recv_timeout(Duration::from_secs_f64(lockstep_timeout)) {
                cmd = convert::twist_from_msg(&c);
                got = true;
            }
        }
        for c in cmds.drain() {
            cmd = convert::twist_from_msg(&c);
            got = true;
        }
        if got {
            cmd_stamp = Some(sim.time());
        }
        // A robot base stops when its commands stop (as real drivers do): 0.5 s.
        if cmd_stamp.is_none_or(|t| sim.time() - t > 0.5) {
            cmd = Twist::ZERO;
        }
        sim.step(cmd, dt);
        step += 1;
        publish(&mut sim, step)?;
        // Real-time pacing, scaled by sim_speed.
        let due = wall0 + Duration::from_secs_f64((sim.time() - sim0) / sim_speed);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
    }
    Ok(())
}
