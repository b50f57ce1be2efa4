//! Simulator tests: boxes and polygons against analytic ranges and depths, lighting over
//! time, REP 117 near returns, odometry noise, and cloning for look-ahead.

use crate::support::fixtures::*;
use radae_nav::geometry::{Pose2D, Twist};
use radae_nav::sim::{CameraConfig, RobotConfig, SimConfig, Simulator, World, ROBOT_RADIUS};
use radae_nav::Action;

const LX: f64 = 0.2;

#[test]
fn box_faces_at_analytic_ranges() {
    let w = square_room(
        6.0,
        [200, 30, 10],
        r#"{"shape": "box", "center": [3.0, 0.0], "size": [1.0, 2.0], "height": 1.0,
            "material": {"color": [0, 200, 0]}}"#,
    );
    let sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let r = sim.laser_ranges_exact();
    let inc = 0.25f64.to_radians();
    // The front face x = 2.5 spans |y| <= 1: range (2.5 - lx) / cos(a) while it hits.
    for (i, &got) in r.iter().enumerate() {
        let a = -135f64.to_radians() + i as f64 * inc;
        let t = (2.5 - LX) / a.cos();
        if a.cos() > 0.0 && (t * a.sin()).abs() < 0.999 {
            assert!((got - t).abs() < 1e-9, "beam {i}: {got} vs {t}");
        }
    }
    // Rotated by 45 degrees, a 1x1 box shows its corner at 3 - sqrt(0.5).
    let w = square_room(
        6.0,
        [200, 30, 10],
        r#"{"shape": "box", "center": [3.0, 0.0], "size": [1.0, 1.0], "angle_deg": 45,
            "height": 1.0, "material": {"color": [0, 200, 0]}}"#,
    );
    let sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let r = sim.laser_ranges_exact();
    assert!((r[540] - (3.0 - 0.5f64.sqrt() - LX)).abs() < 1e-9);
    // Beside the corner the two faces are mirror images, receding from it.
    for k in 1..20 {
        assert!((r[540 + k] - r[540 - k]).abs() < 1e-9, "symmetric at {k}");
        assert!(
            r[540 + k] > r[540 + k - 1] - 1e-12,
            "grows away from the corner"
        );
    }
}

#[test]
fn polygon_edges_at_analytic_ranges() {
    // A triangle pointing away; its near edge is x = 2 for |y| <= 1. Winding is clockwise
    // on purpose: the loader normalises it.
    let w = square_room(
        6.0,
        [200, 30, 10],
        r#"{"shape": "polygon", "points": [[2, -1], [3, 0], [2, 1]], "height": 0.6,
            "material": {"color": [0, 0, 200]}}"#,
    );
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let r = sim.laser_ranges_exact();
    assert!((r[540] - (2.0 - LX)).abs() < 1e-9);
    let a = 20f64.to_radians();
    let t = (2.0 - LX) / a.cos();
    assert!((r[540 + 80] - t).abs() < 1e-9);
    assert!((r[540 - 80] - t).abs() < 1e-9);
    // Ground truth clearance from the robot's disc.
    assert!(sim.set_pose(Pose2D::new(1.0, 0.0, 0.0)));
    assert!((sim.clearance() - (1.0 - ROBOT_RADIUS)).abs() < 1e-12);
    assert!(!sim.move_is_free(Action::Straight, 0.0));
    assert!((sim.move_free_distance(Action::Straight) - 0.75).abs() < 1e-12);
}

#[test]
fn camera_draws_the_near_face_of_closed_shapes() {
    let w = square_room(
        6.0,
        [200, 30, 10],
        r#"{"shape": "box", "center": [2.0, 0.0], "size": [1.0, 3.0], "height": 2.5,
            "material": {"color": [0, 200, 0]}}"#,
    );
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    let f = sim.render_rgb(640, 480);
    let cam = CameraConfig::default();
    let fpx = 320.0 / (cam.hfov_deg / 2.0).to_radians().tan();
    let cy = cam.horizon * 480.0;
    // Near face at x = 1.5: its bottom edge is where the floor begins.
    let z = 1.5 - cam.mount_x;
    let bottom = cy + fpx * cam.height / z;
    let px = |y: f64| {
        let i = ((y as usize) * 640 + 320) * 3;
        [f.data[i], f.data[i + 1], f.data[i + 2]]
    };
    assert_eq!(px(bottom - 1.5), [0, 200, 0]);
    assert_eq!(px(bottom + 1.5), [80, 80, 80]);
}

#[test]
fn outdoor_light_changes_over_time_and_over_exposes() {
    let mut sim = Simulator::builtin("outdoor", 0, 1).unwrap();
    let mean = |s: &Simulator| {
        let f = s.render_rgb_seeded(160, 120, 9);
        let sat = f.data.iter().filter(|&&v| v == 255).count() as f64 / f.data.len() as f64;
        (
            f.data.iter().map(|&v| v as f64).sum::<f64>() / f.data.len() as f64,
            sat,
        )
    };
    // The slow swing peaks at a quarter period (45 s) and bottoms out at 135 s.
    sim.step(Twist::ZERO, 45.0);
    let (bright, sat_hi) = mean(&sim);
    sim.step(Twist::ZERO, 90.0);
    let (dark, sat_lo) = mean(&sim);
    assert!(bright > dark * 1.5, "{bright} vs {dark}");
    assert!(sat_hi > 0.2, "over-exposed sky: {sat_hi}");
    assert!(sat_lo < 0.01);
    // The office's light is constant.
    let mut office = Simulator::builtin("office", 0, 1).unwrap();
    let a = office.render_rgb_seeded(64, 48, 3);
    office.step(Twist::ZERO, 100.0);
    assert_eq!(a.data, office.render_rgb_seeded(64, 48, 3).data);
}

#[test]
fn returns_closer_than_range_min_are_minus_inf() {
    let w = square_room(2.0, [200, 30, 10], "");
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    // Disc 1 cm from the wall ahead: the laser, 0.2 m ahead of the centre, is 6 cm away.
    assert!(sim.set_pose(Pose2D::new(2.0 - ROBOT_RADIUS - 0.01, 0.0, 0.0)));
    let s = sim.laser_scan();
    assert_eq!(s.ranges[540], f32::NEG_INFINITY);
    assert!(s.ranges[0].is_finite());
}

#[test]
fn odometry_noise_drifts_but_is_seeded() {
    let cfg = SimConfig {
        robot: RobotConfig {
            odom_linear_noise: 0.02,
            odom_angular_noise: 0.01,
            ..RobotConfig::default()
        },
        ..SimConfig::default()
    };
    let run = |seed| {
        let mut sim =
            Simulator::with_config(World::builtin("outdoor").unwrap(), 0, seed, cfg.clone())
                .unwrap();
        for _ in 0..30 {
            sim.step(Twist::new(0.4, 0.1), 0.1);
        }
        (sim.odometry().pose, sim.pose())
    };
    let (odom, truth) = run(4);
    assert_ne!(odom, truth);
    assert!(odom.distance(&truth) < 0.1);
    assert_eq!(run(4), (odom, truth));
}

#[test]
fn clones_look_ahead_without_touching_the_original() {
    let mut sim = Simulator::builtin("indoor", 1, 2).unwrap();
    let before = (sim.pose(), sim.time(), sim.contacts());
    let mut ahead = sim.clone();
    for _ in 0..50 {
        ahead.step(Twist::new(0.5, 0.0), 0.1);
    }
    assert_ne!(ahead.pose(), sim.pose());
    assert_eq!((sim.pose(), sim.time(), sim.contacts()), before);
    // Same future for both when driven alike.
    for _ in 0..50 {
        sim.step(Twist::new(0.5, 0.0), 0.1);
    }
    assert_eq!(sim.pose(), ahead.pose());
    assert_eq!(sim.render_observation(), ahead.render_observation());
}

#[test]
fn fast_path_resembles_preprocessing_the_full_frame() {
    use radae_nav::preprocess::{preprocess, PixelFormat};
    for name in ["indoor", "office", "outdoor"] {
        let mut sim = Simulator::builtin(name, 1, 5).unwrap();
        sim.step(Twist::new(0.3, 0.2), 0.5);
        let full = sim.render_rgb(640, 480);
        let a = preprocess(&full.data, 640, 480, PixelFormat::Rgb8).unwrap();
        let b = sim.render_observation();
        let mad = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .map(|(x, y)| (*x as f64 - *y as f64).abs())
            .sum::<f64>()
            / a.pixels().len() as f64;
        // Only sampling (one sample vs a 5x5 average per pixel) and noise differ.
        assert!(mad < 6.0, "{name}: mean abs difference {mad}");
    }
}

#[test]
fn oracle_view_of_free_moves() {
    let w = square_room(3.0, [200, 30, 10], "");
    let mut sim = Simulator::with_config(w, 0, 1, exact_sim()).unwrap();
    assert_eq!(sim.free_moves(0.05), [true, true, true]);
    // Facing the wall 1.2 m ahead: straight needs 1.8 + 1 + 0.25 + 0.05 = 3.1 > 3 m; the
    // diagonals end at x = 2.507 and need 2.807 < 3 m.
    assert!(sim.set_pose(Pose2D::new(1.8, 0.0, 0.0)));
    assert_eq!(sim.free_moves(0.05), [true, false, true]);
}

#[test]
fn worlds_round_trip_through_the_file_format() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["indoor", "office", "outdoor"] {
        let w = World::builtin(name).unwrap();
        let path = dir.path().join(format!("{name}.json"));
        std::fs::write(&path, w.to_json()).unwrap();
        let back = World::from_file(&path).unwrap();
        assert_eq!(back, w);
        assert_eq!(World::load(path.to_str().unwrap()).unwrap(), w);
        let sim = Simulator::load(path.to_str().unwrap(), 1, 3).unwrap();
        assert_eq!(sim.pose(), w.start(1).unwrap());
    }
    let e = World::from_file(&dir.path().join("missing.json")).unwrap_err();
    assert!(e.to_string().contains("cannot read map file"), "{e}");
}

#[test]
fn mangled_map_files_give_errors_not_panics() {
    use rand::{Rng, SeedableRng};
    let text = World::builtin("indoor").unwrap().to_json();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut errors = 0;
    for _ in 0..300 {
        let mut t: Vec<char> = text.chars().collect();
        for _ in 0..rng.random_range(1..4) {
            let i = rng.random_range(0..t.len());
            match rng.random_range(0..4) {
                0 => {
                    t.remove(i);
                }
                1 => t[i] = ['-', '0', '9', 'e', ',', '"', ']'][rng.random_range(0..7)],
                2 => t.insert(i, '-'),
                _ => {
                    let j = (i + rng.random_range(1..40)).min(t.len());
                    t.drain(i..j);
                }
            }
        }
        let s: String = t.into_iter().collect();
        if let Err(e) = World::from_json_str(&s) {
            assert!(e.to_string().starts_with("map file"), "{e}");
            errors += 1;
        }
    }
    assert!(errors > 200, "most mangled files are rejected ({errors})");
    let src = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/src/sim/worlds/indoor.json"
    ))
    .unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&src).unwrap();
    v["walls"][0]["points"][1][0] = serde_json::json!(1e300);
    let e = World::from_json_str(&v.to_string())
        .unwrap_err()
        .to_string();
    assert!(e.contains("walls[0]: coordinates"), "{e}");
}

/// Drives `action` with a simple turn-then-drive controller at 10 Hz; returns whether it
/// was blocked by contact.
fn execute(sim: &mut Simulator, action: Action) -> bool {
    use radae_nav::geometry::normalize_angle;
    let goal = radae_nav::sim::move_target(sim.pose(), action);
    let start = sim.pose();
    let mut blocked = false;
    for _ in 0..100 {
        let err = normalize_angle(goal.theta - sim.pose().theta);
        if err.abs() < 0.002 && sim.twist().angular.abs() < 0.01 {
            break;
        }
        blocked |= sim.step(Twist::new(0.0, (3.0 * err).clamp(-1.5, 1.5)), 0.1);
    }
    for _ in 0..100 {
        let left = 1.0 - sim.pose().distance(&start);
        if left < 0.002 {
            break;
        }
        // Decelerate to arrive: v <= sqrt(2 a d).
        let v = (2.0 * 1.0 * left).sqrt().clamp(0.02, 0.5);
        blocked |= sim.step(Twist::new(v, 0.0), 0.1);
    }
    sim.step(Twist::ZERO, 0.5);
    blocked
}

#[test]
fn the_free_check_agrees_with_driving_the_move() {
    let w = World::builtin("indoor").unwrap();
    let mut agree = 0;
    for start in 0..2 {
        let mut sim = Simulator::new(w.clone(), start, 3).unwrap();
        for k in 0..30 {
            let action = Action::ALL[k % 3];
            let free = sim.move_is_free(action, 0.03);
            let blocked_for_sure = !sim.move_is_free(action, 0.0);
            let before = sim.pose();
            let blocked = execute(&mut sim, action);
            if free {
                assert!(!blocked, "free move {action} from {before:?} made contact");
                let goal = radae_nav::sim::move_target(before, action);
                assert!(
                    sim.pose().distance(&goal) < 0.05,
                    "{:?} vs {goal:?}",
                    sim.pose()
                );
                agree += 1;
            } else if blocked_for_sure {
                assert!(
                    blocked,
                    "blocked move {action} from {before:?} made no contact"
                );
                agree += 1;
                // Back to where the move started, as the safety layer would.
                assert!(sim.set_pose(before));
            }
        }
    }
    assert!(agree >= 50);
}
