//! What the robot senses: laser scans and camera frames rendered from the ground truth.

use super::geom::V2;
use super::{camera, laser, Simulator};
use crate::geometry::Pose2D;
use crate::preprocess::{Observation, CROP_ROWS, INPUT_HEIGHT, INPUT_WIDTH, RESIZED_HEIGHT};
use crate::sensors::{LaserScan, RgbFrame};
use rand::RngCore;
use rand_distr::{Distribution, Normal};

impl Simulator {
    /// The laser's beams from its current pose, cut at `max_range`.
    fn beams(&self, max_range: f64) -> laser::Beams<'_> {
        let lc = &self.cfg.laser;
        let lp = self.laser_pose();
        laser::Beams {
            origin: V2::new(lp.x, lp.y),
            heading: lp.theta,
            angle_min: lc.angle_min,
            inc: lc.angle_increment(),
            table: &self.beam_table,
            max_range,
        }
    }

    /// The laser's pose in the world frame.
    pub fn laser_pose(&self) -> Pose2D {
        let (x, y) = self.pose.transform_point(self.cfg.laser.mount_x, 0.0);
        Pose2D::new(x, y, self.pose.theta)
    }

    /// One laser scan at the current pose and sim time, with noise.
    pub fn laser_scan(&mut self) -> LaserScan {
        let lc = &self.cfg.laser;
        let mut ranges = std::mem::take(&mut self.ranges);
        laser::cast(&self.world, &self.beams(lc.range_max), &mut ranges);
        let normal =
            (lc.noise_sigma > 0.0).then(|| Normal::new(0.0, lc.noise_sigma).expect("sigma > 0"));
        let out: Vec<f32> = ranges
            .iter()
            .map(|&r| {
                if r > lc.range_max {
                    return f32::INFINITY;
                }
                let r = match &normal {
                    Some(n) => r + n.sample(&mut self.rng_laser),
                    None => r,
                };
                if r < lc.range_min {
                    f32::NEG_INFINITY
                } else if r > lc.range_max {
                    f32::INFINITY
                } else {
                    r as f32
                }
            })
            .collect();
        self.ranges = ranges;
        LaserScan {
            stamp: self.time,
            angle_min: lc.angle_min,
            angle_max: lc.angle_max,
            angle_increment: lc.angle_increment(),
            time_increment: 1.0 / (lc.rate_hz * lc.steps_per_revolution as f64),
            scan_time: 1.0 / lc.rate_hz,
            range_min: lc.range_min,
            range_max: lc.range_max,
            ranges: out,
            intensities: Vec::new(),
        }
    }

    /// Exact ranges (no noise, `inf` where nothing is hit, no range limits) of the
    /// laser's beams from the current pose: ground truth for tests and checks.
    pub fn laser_ranges_exact(&self) -> Vec<f64> {
        let mut ranges = Vec::new();
        laser::cast(&self.world, &self.beams(f64::INFINITY), &mut ranges);
        ranges
    }

    /// The camera's pose in the world frame.
    pub fn camera_pose(&self) -> Pose2D {
        let (x, y) = self.pose.transform_point(self.cfg.camera.mount_x, 0.0);
        Pose2D::new(x, y, self.pose.theta)
    }

    fn view(&self, noise_seed: u64) -> camera::View {
        let cp = self.camera_pose();
        camera::View {
            pos: V2::new(cp.x, cp.y),
            heading: cp.theta,
            time: self.time,
            noise_seed,
        }
    }

    /// Renders a `width` x `height` RGB camera frame (640x480 for the camera topic) at
    /// the current pose and sim time. Its noise comes from its own stream, so rendering
    /// these does not change the learning frames.
    pub fn render_rgb(&mut self, width: usize, height: usize) -> RgbFrame {
        let seed = self.rng_rgb.next_u64();
        self.render_rgb_seeded(width, height, seed)
    }

    /// A `width` x `height` RGB buffer with only `rows` drawn (the rest black), for the
    /// explicit noise seed.
    fn render_rows(
        &self,
        width: usize,
        height: usize,
        rows: std::ops::Range<usize>,
        noise_seed: u64,
    ) -> Vec<u8> {
        let mut data = vec![0u8; width * height * 3];
        let canvas = camera::Canvas {
            width,
            height,
            rows,
            data: &mut data,
        };
        camera::render(
            &self.world,
            &self.cfg.camera,
            &self.view(noise_seed),
            canvas,
            true,
        );
        data
    }

    /// Renders a frame with an explicit noise seed (pure: no state changes).
    pub fn render_rgb_seeded(&self, width: usize, height: usize, noise_seed: u64) -> RgbFrame {
        let data = self.render_rows(width, height, 0..height, noise_seed);
        RgbFrame {
            stamp: self.time,
            width,
            height,
            data,
        }
    }

    /// The 128x96 frame of the learning path with noise seed `noise_seed`.
    pub fn render_learning_rgb(&self, noise_seed: u64) -> RgbFrame {
        self.render_rgb_seeded(INPUT_WIDTH, RESIZED_HEIGHT, noise_seed)
    }

    /// The learning-resolution observation: what [`preprocess`](crate::preprocess::preprocess)
    /// gives for the 128x96 frame, rendering only the rows the crop keeps. Its noise comes
    /// from its own stream.
    pub fn render_observation(&mut self) -> Observation {
        let seed = self.next_observation_seed();
        self.render_observation_seeded(seed)
    }

    /// Draws the noise seed of the next learning frame from the stream
    /// [`Simulator::render_observation`] uses: with it, [`Simulator::render_learning_rgb`]
    /// gives the camera frame that preprocesses to exactly that observation (for a
    /// recording of what the learner saw).
    pub fn next_observation_seed(&mut self) -> u64 {
        self.rng_obs.next_u64()
    }

    /// [`Simulator::render_observation`] with an explicit noise seed (pure).
    pub fn render_observation_seeded(&self, noise_seed: u64) -> Observation {
        let (w, h) = (INPUT_WIDTH, RESIZED_HEIGHT);
        let data = self.render_rows(w, h, CROP_ROWS..CROP_ROWS + INPUT_HEIGHT, noise_seed);
        let rows = &data[CROP_ROWS * w * 3..(CROP_ROWS + INPUT_HEIGHT) * w * 3];
        Observation::from_pixels(rows.chunks_exact(3).map(grey).collect()).expect("128x58 pixels")
    }
}

/// The grey level `preprocess` gives a pixel of a 128x96 frame: there the area resize is
/// the identity (every weight is exactly 1), so its output is
/// `round(0.299 r + 0.587 g + 0.114 b)` in f32, evaluated in the same order. Rounding is
/// done without `f32::round` (a libm call on baseline x86-64) but gives the same result:
/// `g - trunc(g)` is exact for 0 <= g < 256, and halves round up, as `round` does for
/// positive values.
#[inline]
pub(super) fn grey(p: &[u8]) -> u8 {
    let g = 0.299f32 * p[0] as f32 + 0.587 * p[1] as f32 + 0.114 * p[2] as f32;
    let i = g as u32;
    let up = (g - i as f32 >= 0.5) as u32;
    (i + up).min(255) as u8
}
