//! Simulator tests: analytic ray-casting distances, laser metadata, kinematics, contact,
//! map-file errors, determinism and rendering sanity.

use crate::support::fixtures::*;
use radae_nav::geometry::{Pose2D, Twist};
use radae_nav::preprocess::{preprocess, PixelFormat};
use radae_nav::sim::{
    move_target, random_walk_bump_rate, CameraConfig, LaserConfig, Simulator, World, MOVE_DELTA,
    ROBOT_RADIUS, TURN_ANGLE,
};
use radae_nav::Action;
use std::f64::consts::PI;

fn rms(a: &[f32], b: &[f64]) -> f64 {
    (a.iter()
        .zip(b)
        .map(|(x, y)| (*x as f64 - y).powi(2))
        .sum::<f64>()
        / a.len() as f64)
        .sqrt()
}

#[test]
fn laser_metadata_follows_the_hokuyo_and_rep_117() {
    let mut sim = Simulator::new(square_room(3.0, [200, 0, 0], ""), 0, 1).unwrap();
    let s = sim.laser_scan();
    assert_eq!(s.ranges.len(), 1081);
    assert!((s.angle_min + 135f64.to_radians()).abs() < 1e-12);
    assert!((s.angle_max - 135f64.to_radians()).abs() < 1e-12);
    assert!((s.angle_increment - 0.25f64.to_radians()).abs() < 1e-12);
    assert!((s.bearing(1080) - s.angle_max).abs() < 1e-9);
    assert!((s.scan_time - 0.025).abs() < 1e-12);
    assert!((s.time_increment - 0.025 / 1440.0).abs() < 1e-15);
    assert_eq!((s.range_min, s.range_max), (0.1, 30.0));
    assert!(s.ranges.iter().all(|r| r.is_finite()));
    // A room larger than the range: no return is +inf.
    let mut far = Simulator::new(square_room(40.0, [200, 0, 0], ""), 0, 1).unwrap();
    let s = far.laser_scan();
    assert!(s.ranges[540].is_infinite() && s.ranges[540] > 0.0);
}

#[test]
fn laser_ranges_in_a_square_room_are_analytic() {
    let h = 3.0;
    let mut sim =
        Simulator::with_config(square_room(h, [200, 0, 0], ""), 0, 1, exact_sim()).unwrap();
    let lx = LaserConfig::default().mount_x;
    let inc = 0.25f64.to_radians();
    let r = sim.laser_ranges_exact();
    for (i, &got) in r.iter().enumerate() {
        let a = -135f64.to_radians() + i as f64 * inc;
        let (s, c) = a.sin_cos();
        // Distance from (lx, 0) to the square's boundary along (c, s).
        let tx = if c > 1e-12 {
            (h - lx) / c
        } else if c < -1e-12 {
            (-h - lx) / c
        } else {
            f64::INFINITY
        };
        let ty = if s > 1e-12 {
            h / s
        } else if s < -1e-12 {
            -h / s
        } else {
            f64::INFINITY
        };
        let want = tx.min(ty);
        assert!((got - want).abs() < 1e-9, "beam {i}: {got} vs {want}");
    }
    // Straight ahead, left and right.
    assert!((r[540] - (h - lx)).abs() < 1e-12);
    assert!((r[900] - h).abs() < 1e-9);
    assert!((r[180] - h).abs() < 1e-9);
    let s = sim.laser_scan();
    assert!(rms(&s.ranges, &r) < 1e-6, "exact config has no noise");
    // Default noise: about 1 cm, seeded.
    let mut noisy = Simulator::new(square_room(h, [200, 0, 0], ""), 0, 9).unwrap();
    let e = rms(&noisy.laser_scan().ranges, &r);
    assert!(e > 0.007 && e < 0.013, "rms {e}");
}

#[test]
fn laser_sees_a_cylinder_at_its_distance() {
    let w = square_room(
        6.0,
        [200, 0, 0],
        r#"{"shape": "cylinder", "center": [3.0, 0.0], "radius": 0.5,
        "height": 1.0, "material": {"color": [0, 0, 255]}}"#,
    );
    let sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let r = sim.laser_ranges_exact();
    let lx = LaserConfig::default().mount_x;
    assert!((r[540] - (3.0 - 0.5 - lx)).abs() < 1e-9);
    let inc = 0.25f64.to_radians();
    for (i, &got) in r.iter().enumerate().take(551).skip(530) {
        let a = (i as f64 - 540.0) * inc;
        let d = 3.0 - lx;
        let b = d * a.cos();
        let perp2 = d * d - b * b;
        let want = b - (0.25 - perp2).sqrt();
        assert!((got - want).abs() < 1e-9, "beam {i}");
    }
    // Beams passing beside it hit the far wall.
    let half = (0.5f64 / (3.0 - lx)).asin();
    let i_out = 540 + (half / inc).ceil() as usize + 2;
    assert!(r[i_out] > 5.0);
}

#[test]
fn rotating_the_robot_rotates_the_scan() {
    let w = square_room(
        4.0,
        [200, 0, 0],
        r#"{"shape": "box", "center": [2.0, 1.0], "size": [0.6, 0.4],
        "angle_deg": 20, "height": 1.0, "material": {"color": [0, 0, 255]}}"#,
    );
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    assert!(sim.set_pose(Pose2D::new(-0.2, 0.0, 0.0)));
    let a = sim.laser_ranges_exact();
    // Turn by 40 beams (10 degrees) about the laser's own position.
    let lp = sim.laser_pose();
    let th = 10f64.to_radians();
    let lx = LaserConfig::default().mount_x;
    assert!(sim.set_pose(Pose2D::new(lp.x - lx * th.cos(), lp.y - lx * th.sin(), th)));
    let b = sim.laser_ranges_exact();
    for i in 0..1081 - 40 {
        assert!(
            (a[i + 40] - b[i]).abs() < 1e-6,
            "beam {i}: {} vs {}",
            a[i + 40],
            b[i]
        );
    }
}

#[test]
fn kinematics_match_closed_form() {
    let mut sim = Simulator::new(square_room(20.0, [200, 0, 0], ""), 0, 1).unwrap();
    for _ in 0..40 {
        sim.step(Twist::new(0.5, 0.0), 0.1);
    }
    // Ramp 0.5 s at 1 m/s^2 (0.125 m), then 3.5 s at 0.5 m/s; the 25 ms sub-steps
    // integrate the ramp as a staircase, which overshoots by 0.5 * a * h * t_ramp.
    let p = sim.odometry().pose;
    assert!((p.x - 1.875).abs() < 0.01, "x {}", p.x);
    assert!(p.y.abs() < 1e-12 && p.theta.abs() < 1e-12);
    assert!((sim.twist().linear - 0.5).abs() < 1e-12);
    assert_eq!(sim.odometry().pose, sim.pose(), "exact odometry by default");
    // Rotation in place: heading follows w t, position does not move.
    let mut sim = Simulator::new(square_room(20.0, [200, 0, 0], ""), 0, 1).unwrap();
    for _ in 0..10 {
        sim.step(Twist::new(0.0, 1.0), 0.1);
    }
    // Ramp 0.25 s at 4 rad/s^2: 0.125 rad, then 0.75 s at 1 rad/s.
    let p = sim.pose();
    assert!((p.theta - 0.875).abs() < 0.02, "theta {}", p.theta);
    assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);
    // A constant arc stays on the circle of radius v / w.
    let mut sim = Simulator::new(square_room(20.0, [200, 0, 0], ""), 0, 1).unwrap();
    let (v, w) = (0.4, 0.8);
    for _ in 0..50 {
        sim.step(Twist::new(v, w), 0.1);
    }
    let p = sim.pose();
    let r = v / w;
    let c = (p.x - r * p.theta.sin(), p.y + r * p.theta.cos());
    sim.step(Twist::new(v, w), 1.0);
    let q = sim.pose();
    let d = ((q.x - c.0).powi(2) + (q.y - c.1).powi(2)).sqrt();
    assert!((d - r).abs() < 1e-9, "radius {d}");
    assert!((q.theta - (p.theta + w)).abs() < 1e-9);
    assert!((sim.time() - 6.0).abs() < 1e-9);
}

#[test]
fn limits_clamp_commands() {
    let mut sim = Simulator::new(square_room(20.0, [200, 0, 0], ""), 0, 1).unwrap();
    for _ in 0..30 {
        sim.step(Twist::new(5.0, -9.0), 0.1);
    }
    assert!((sim.twist().linear - 0.5).abs() < 1e-12);
    assert!((sim.twist().angular + 1.5).abs() < 1e-12);
}

#[test]
fn contact_stops_the_robot_without_penetration() {
    let mut sim = Simulator::new(square_room(2.0, [200, 0, 0], ""), 0, 1).unwrap();
    let mut blocked_steps = 0;
    for _ in 0..80 {
        if sim.step(Twist::new(0.5, 0.0), 0.1) {
            blocked_steps += 1;
        }
        assert!(sim.clearance() >= 0.0);
    }
    assert!(blocked_steps > 10);
    assert_eq!(sim.contacts(), 1, "one contact while pushing");
    assert!(sim.in_contact());
    assert!(sim.clearance() < 1e-4);
    assert!((sim.pose().x - (2.0 - ROBOT_RADIUS)).abs() < 1e-4);
    assert_eq!(sim.twist(), Twist::ZERO);
    // Backing off frees it; pushing again is a second contact.
    for _ in 0..10 {
        assert!(!sim.step(Twist::new(-0.3, 0.0), 0.1));
    }
    assert!(sim.clearance() > 0.1);
    for _ in 0..30 {
        sim.step(Twist::new(0.5, 0.0), 0.1);
    }
    assert_eq!(sim.contacts(), 2);
    // Turning in place against the wall is never blocked.
    assert!(!sim.step(Twist::new(0.0, 1.0), 0.1));
    // A huge time step does not tunnel through a thin wall.
    let mut sim = Simulator::new(square_room(2.0, [200, 0, 0], ""), 0, 1).unwrap();
    for _ in 0..3 {
        sim.step(Twist::new(0.5, 0.0), 10.0);
    }
    assert!(sim.pose().x < 2.0 - ROBOT_RADIUS + 1e-9);
}

#[test]
fn moves_and_the_free_check() {
    let w = square_room(3.0, [200, 0, 0], "");
    let p = Pose2D::new(0.0, 0.0, 0.0);
    let t = move_target(p, Action::Left);
    // 45 degrees left (REP 103: counter-clockwise), then 1 m along the new heading.
    assert_eq!(TURN_ANGLE, PI / 4.0);
    let d = MOVE_DELTA * (PI / 4.0).cos();
    assert!((t.x - d).abs() < 1e-12 && (t.y - d).abs() < 1e-12);
    assert!((t.theta - PI / 4.0).abs() < 1e-12);
    let t = move_target(p, Action::Right);
    assert!((t.x - d).abs() < 1e-12 && (t.y + d).abs() < 1e-12);
    assert!((t.theta + PI / 4.0).abs() < 1e-12);
    assert!((move_target(p, Action::Straight).x - MOVE_DELTA).abs() < 1e-12);
    assert!(w.move_is_free(p, Action::Straight, ROBOT_RADIUS, 0.05));
    // 1.6 m from the wall ahead: the disc (0.25) plus 1 m fits with margin 0.3, not 0.4.
    let q = Pose2D::new(1.4, 0.0, 0.0);
    assert!(w.move_is_free(q, Action::Straight, ROBOT_RADIUS, 0.3));
    assert!(!w.move_is_free(q, Action::Straight, ROBOT_RADIUS, 0.4));
    assert!((w.move_free_distance(q, Action::Straight, ROBOT_RADIUS) - 1.0).abs() < 1e-12);
    let q = Pose2D::new(2.0, 0.0, 0.0);
    assert!((w.move_free_distance(q, Action::Straight, ROBOT_RADIUS) - 0.75).abs() < 1e-12);
    // Left from (0, 0) heading +x: free in a 3 m room. From (0, 2.2) the wall at y = 3 is
    // 0.8 m away, and the 45-degree drive would end 0.09 m from it (the disc needs 0.30);
    // right runs away from it.
    assert!(w.move_is_free(Pose2D::new(0.0, 0.0, 0.0), Action::Left, ROBOT_RADIUS, 0.05));
    assert!(!w.move_is_free(Pose2D::new(0.0, 2.2, 0.0), Action::Left, ROBOT_RADIUS, 0.05));
    assert!(w.move_is_free(
        Pose2D::new(0.0, 2.2, 0.0),
        Action::Right,
        ROBOT_RADIUS,
        0.05
    ));
    // In an empty, huge room a random policy never bumps; in a tiny one it often does.
    let big = square_room(500.0, [200, 0, 0], "");
    assert_eq!(random_walk_bump_rate(&big, 0, 200, 1, 0.05), Some(0.0));
    let small = square_room(1.5, [200, 0, 0], "");
    assert!(random_walk_bump_rate(&small, 0, 200, 1, 0.05).unwrap() > 0.5);
}

#[test]
fn map_file_errors_name_the_problem() {
    let base = |obstacles: &str, starts: &str| {
        format!(
            r#"{{"name": "t", "floor": {{"color": [1, 2, 3]}},
            "lighting": {{"ambient": 0.5, "diffuse": 0.5}}, "starts": [{starts}],
            "walls": [{{"points": [[-3,-3],[3,-3],[3,3],[-3,3]], "closed": true,
                        "height": 2.0, "material": {{"color": [9, 9, 9]}}}}],
            "obstacles": [{obstacles}]}}"#
        )
    };
    let start = r#"{"x": 0, "y": 0, "theta_deg": 0}"#;
    let cyl = r#"{"shape": "cylinder", "center": [2, 2], "radius": 0.3, "height": 1, "material": {"color": [1,1,1]}}"#;
    assert!(World::from_json_str(&base(cyl, start)).is_ok());
    let bow = r#"{"shape": "polygon", "points": [[0,0],[1,1],[1,0],[0,1]], "height": 1, "material": {"color": [1,1,1]}}"#;
    let two = r#"{"shape": "polygon", "points": [[0,0],[1,1]], "height": 1, "material": {"color": [1,1,1]}}"#;
    let cases = [
        (
            base(&cyl.replace("0.3", "-1"), start),
            "obstacles[0].radius",
        ),
        (
            base(
                &format!("{cyl}, {}", cyl.replace("radius", "radios")),
                start,
            ),
            "obstacles[1]: unknown field `radios`",
        ),
        (
            base(&cyl.replace("cylinder", "cube"), start),
            "obstacles[0]: unknown variant `cube`",
        ),
        (
            base(&cyl.replace("[1,1,1]", "[1,1,300]"), start),
            "obstacles[0]",
        ),
        (base(bow, start), "obstacles[0].points: edges"),
        (base(two, start), "obstacles[0].points"),
        (
            base(&cyl.replace("\"height\": 1", "\"height\": 0"), start),
            "obstacles[0].height",
        ),
        (
            base(cyl, r#"{"x": 2, "y": 2.1, "theta_deg": 0}"#),
            "starts[0]",
        ),
        (base(cyl, ""), "starts"),
        (
            base(cyl, start).replace("\"closed\": true,", "\"closed\": true, \"heigth\": 1,"),
            "walls[0]: unknown field `heigth`",
        ),
        ("{".to_string(), "map file"),
        (r#"{"name": "x"}"#.to_string(), "missing field `floor`"),
    ];
    for (text, want) in cases {
        let e = World::from_json_str(&text).unwrap_err().to_string();
        assert!(e.contains(want), "{e:?} should mention {want:?}");
    }
    assert!(World::builtin("mars")
        .unwrap_err()
        .to_string()
        .contains("indoor, office, outdoor"));
    let w = World::from_json_str(&base(cyl, start)).unwrap();
    let e = Simulator::new(w, 3, 1).unwrap_err().to_string();
    assert!(e.contains("start 3"), "{e}");
}

#[test]
fn builtin_worlds_load_with_two_starts() {
    for name in ["indoor", "office", "outdoor"] {
        let w = World::builtin(name).unwrap();
        assert_eq!(w.name(), name);
        assert!(w.num_starts() >= 2);
        for s in 0..w.num_starts() {
            assert!(Simulator::new(w.clone(), s, 1).is_ok());
        }
    }
}

#[test]
fn same_seed_same_frames_and_scans() {
    let run = |seed| {
        let mut sim = Simulator::builtin("outdoor", 1, seed).unwrap();
        let mut out = Vec::new();
        for k in 0..5 {
            sim.step(Twist::new(0.4, 0.3 * k as f64 - 0.5), 0.1);
            out.push((
                sim.render_observation(),
                sim.laser_scan().ranges,
                sim.pose(),
            ));
        }
        (out, sim.render_rgb(64, 48).data)
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5).0[0].0, run(6).0[0].0);
    // Rendering RGB frames does not change the learning stream.
    let mut a = Simulator::builtin("indoor", 0, 3).unwrap();
    let mut b = a.clone();
    let _ = b.render_rgb(32, 24);
    assert_eq!(a.render_observation(), b.render_observation());
}

#[test]
fn fast_path_equals_preprocess_of_the_learning_frame() {
    for name in ["indoor", "office", "outdoor"] {
        let sim = Simulator::builtin(name, 0, 11).unwrap();
        let frame = sim.render_learning_rgb(1234);
        let want = preprocess(&frame.data, 128, 96, PixelFormat::Rgb8).unwrap();
        assert_eq!(sim.render_observation_seeded(1234), want, "{name}");
    }
}

#[test]
fn a_wall_of_one_colour_fills_the_view() {
    // Facing a red wall 0.6 m ahead of the camera: every centre column, from well above
    // to well below the horizon, is the wall's red (ambient 1, no noise).
    let w = square_room(1.0, [200, 30, 10], "");
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let cam = CameraConfig::default();
    assert!(sim.set_pose(Pose2D::new(1.0 - 0.6 - cam.mount_x, 0.0, 0.0)));
    let f = sim.render_rgb(640, 480);
    for y in 100..380 {
        for x in 280..360 {
            let i = (y * 640 + x) * 3;
            assert_eq!(&f.data[i..i + 3], &[200, 30, 10], "pixel {x},{y}");
        }
    }
    // Floor at the bottom: grey.
    let i = (479 * 640 + 320) * 3;
    assert_eq!(&f.data[i..i + 3], &[80, 80, 80]);
    // A blue cylinder in front of the red wall shows blue in the centre, red beside.
    let w = square_room(
        3.0,
        [200, 30, 10],
        r#"{"shape": "cylinder", "center": [1.0, 0.0], "radius": 0.2,
        "height": 2.5, "material": {"color": [0, 0, 220]}}"#,
    );
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let f = sim.render_rgb(640, 480);
    let px = |x: usize, y: usize| {
        let i = (y * 640 + x) * 3;
        [f.data[i], f.data[i + 1], f.data[i + 2]]
    };
    assert_eq!(px(320, 200), [0, 0, 220]);
    assert_eq!(px(20, 200), [200, 30, 10]);
    // A low box: the camera (0.45 m high) sees the wall above it and floor behind it.
    let w = square_room(
        3.0,
        [200, 30, 10],
        r#"{"shape": "box", "center": [1.0, 0.0], "size": [0.4, 2.0],
        "height": 0.3, "material": {"color": [0, 200, 0]}}"#,
    );
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let f = sim.render_rgb(640, 480);
    let px = |x: usize, y: usize| {
        let i = (y * 640 + x) * 3;
        [f.data[i], f.data[i + 1], f.data[i + 2]]
    };
    let fpx = 320.0 / 52.5f64.to_radians().tan();
    let cy = 0.42 * 480.0;
    let z = 0.8 - cam.mount_x;
    let top = cy + fpx * (0.45 - 0.3) / z;
    let bottom = cy + fpx * 0.45 / z;
    assert_eq!(px(320, (top + 3.0) as usize), [0, 200, 0]);
    assert_eq!(px(320, (bottom - 3.0) as usize), [0, 200, 0]);
    assert_eq!(
        px(320, (top - 3.0) as usize),
        [80, 80, 80],
        "floor behind the box"
    );
    assert_eq!(
        px(320, (cy - 5.0) as usize),
        [200, 30, 10],
        "wall above the horizon"
    );
}
