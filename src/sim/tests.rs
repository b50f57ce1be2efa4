//! The grid queries against brute force, and the fast grey against preprocess.

use super::geom::V2;
use super::sensing::grey;
use super::*;
use crate::geometry::Pose2D;
use crate::preprocess::{preprocess, PixelFormat, CROP_ROWS, INPUT_HEIGHT};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random free poses in a world.
fn poses(w: &World, n: usize, seed: u64) -> Vec<Pose2D> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (lo, hi) = w.bounds;
    let mut out = Vec::new();
    while out.len() < n {
        let p = V2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
        if w.nearest(p).0 > ROBOT_RADIUS && !w.inside_shape(p) {
            out.push(Pose2D::new(p.x, p.y, rng.random_range(-3.2..3.2)));
        }
    }
    out
}

#[test]
fn grid_queries_equal_brute_force() {
    for name in BUILTIN_WORLDS {
        let w = World::builtin(name).unwrap();
        let lc = LaserConfig::default();
        let table = lc.beam_table();
        for pose in poses(&w, 60, 1) {
            let o = V2::new(pose.x, pose.y);
            // Laser against every primitive.
            let mut got = Vec::new();
            let beams = laser::Beams {
                origin: o,
                heading: pose.theta,
                angle_min: lc.angle_min,
                inc: lc.angle_increment(),
                table: &table,
                max_range: f64::INFINITY,
            };
            laser::cast(&w, &beams, &mut got);
            let (s, c) = pose.theta.sin_cos();
            for (i, d) in table.iter().enumerate() {
                let d = d.rotate(s, c);
                let mut best = f64::INFINITY;
                for sg in &w.segments {
                    if let Some(t) = geom::ray_segment(o, d, sg.a, sg.b) {
                        best = best.min(t);
                    }
                }
                for ci in &w.circles {
                    if let Some(t) = geom::ray_circle(o, d, ci.c, ci.r) {
                        best = best.min(t);
                    }
                }
                assert!(
                    (got[i] - best).abs() < 1e-9,
                    "{name} beam {i}: {} vs {best}",
                    got[i]
                );
            }
            // Nearest outline and disc sweeps.
            let brute_near = w
                .segments
                .iter()
                .map(|sg| geom::dist_point_segment(o, sg.a, sg.b))
                .chain(w.circles.iter().map(|ci| o.minus(ci.c).norm() - ci.r))
                .fold(f64::INFINITY, f64::min);
            assert!((w.nearest(o).0 - brute_near).abs() < 1e-12);
            let dir = V2::from_angle(pose.theta);
            let brute_sweep = w
                .segments
                .iter()
                .filter_map(|sg| geom::sweep_disc_segment(o, dir, 0.3, sg.a, sg.b))
                .chain(
                    w.circles
                        .iter()
                        .filter_map(|ci| geom::sweep_disc_circle(o, dir, 0.3, ci.c, ci.r)),
                )
                .fold(5.0, f64::min);
            assert!((w.sweep(o, dir, 0.3, 5.0) - brute_sweep).abs() < 1e-12);
            // Camera: stopping early changes no pixel.
            let cfg = CameraConfig::default();
            let view = camera::View {
                pos: o,
                heading: pose.theta,
                time: 0.0,
                noise_seed: 1,
            };
            let mut a = vec![0u8; 128 * 96 * 3];
            let mut b = a.clone();
            let canvas = |data| camera::Canvas {
                width: 128,
                height: 96,
                rows: 0..96,
                data,
            };
            camera::render(&w, &cfg, &view, canvas(&mut a), true);
            camera::render(&w, &cfg, &view, canvas(&mut b), false);
            assert_eq!(a, b, "{name} at {pose:?}");
        }
    }
}

#[test]
fn grey_matches_preprocess_on_every_grey_and_random_pixels() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for round in 0..40 {
        let mut frame = vec![0u8; 128 * 96 * 3];
        if round == 0 {
            // Every level on every channel somewhere in the kept rows.
            for (i, px) in frame.chunks_exact_mut(3).enumerate() {
                let v = (i % 256) as u8;
                px.copy_from_slice(&[v, (i / 256 % 256) as u8, v.wrapping_mul(7)]);
            }
        } else {
            rng.fill_bytes(&mut frame);
        }
        let want = preprocess(&frame, 128, 96, PixelFormat::Rgb8).unwrap();
        let rows = &frame[CROP_ROWS * 128 * 3..(CROP_ROWS + INPUT_HEIGHT) * 128 * 3];
        let got: Vec<u8> = rows.chunks_exact(3).map(grey).collect();
        assert_eq!(got, want.pixels());
    }
}
