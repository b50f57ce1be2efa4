//! classifications.png, the paper's "classifications" figure: camera frames with the move
//! the robot chose for them and the three heads' probabilities under each.
//!
//! From the last [`LAST_EPISODES`] episodes of a run, [`PER_ROW`] decisions of each move
//! L, S, R that completed, and [`PER_ROW`] decisions whose move bumped: what the network
//! calls free, next to where it was wrong. Each frame is the learning input of the
//! decision (the 128 x 58 grey crop of the 128 x 96 camera frame, section 5), the newest of
//! the images the heads judged.
//!
//! Memory stays bounded whatever the run's length: [`Classifications`] keeps at most
//! [`PER_ROW`] frames per row, a uniform sample of that row's decisions (reservoir
//! sampling, seeded from the run's seed, so the figure repeats with the run and draws
//! nothing from the run's own random streams).

use super::plots::register_font;
use crate::action::{Action, NUM_ACTIONS};
use crate::fsutil::write_atomic_with;
use crate::preprocess::{Observation, INPUT_HEIGHT, INPUT_WIDTH};
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io;
use std::path::Path;

/// Episodes at the end of a run the figure samples from.
pub const LAST_EPISODES: usize = 100;
/// Frames per row of the figure.
pub const PER_ROW: usize = 6;
/// Rows: L, S, R (completed), then the bumped moves.
const ROWS: usize = NUM_ACTIONS + 1;
/// The file name in the experiment's output directory.
pub const FILE_NAME: &str = "classifications.png";

/// One decision kept for the figure.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Episode index in the run.
    pub episode: usize,
    /// The move taken.
    pub action: Action,
    /// p_L, p_S, p_R at the decision.
    pub probs: [f32; NUM_ACTIONS],
    /// Whether the move bumped.
    pub bumped: bool,
    /// The newest image of the decision (the learning input).
    pub image: Observation,
}

impl Frame {
    /// The figure's row: the move taken if it completed, the last row if it bumped.
    fn row(&self) -> usize {
        if self.bumped {
            NUM_ACTIONS
        } else {
            self.action.index()
        }
    }
}

/// The frames of classifications.png, sampled as a run goes.
#[derive(Debug, Clone)]
pub struct Classifications {
    /// First episode sampled.
    from: usize,
    rng: ChaCha8Rng,
    /// Decisions offered per row.
    seen: [usize; ROWS],
    /// Frames kept per row (at most [`PER_ROW`]).
    kept: [Vec<Frame>; ROWS],
}

impl Classifications {
    /// A sampler for the last [`LAST_EPISODES`] of `episodes`, seeded by `seed`.
    pub fn new(episodes: usize, seed: u64) -> Self {
        Classifications {
            from: episodes.saturating_sub(LAST_EPISODES),
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0xC1A5_5E5F),
            seen: [0; ROWS],
            kept: Default::default(),
        }
    }

    /// Whether episode `episode` is sampled (the caller keeps its image only then).
    pub fn wants(&self, episode: usize) -> bool {
        episode >= self.from
    }

    /// Offers one decision: kept with probability PER_ROW / (decisions of its row so far),
    /// replacing a kept one at random (reservoir sampling), so every decision of a row in
    /// the sampled episodes is equally likely to be drawn.
    /// A decision without probabilities (Algorithm 1's first move, S) classifies nothing
    /// and is not offered.
    pub fn offer(&mut self, frame: Frame) {
        if !self.wants(frame.episode) || frame.probs.iter().any(|p| !p.is_finite()) {
            return;
        }
        let row = frame.row();
        self.seen[row] += 1;
        if self.kept[row].len() < PER_ROW {
            self.kept[row].push(frame);
        } else {
            let j = self.rng.random_range(0..self.seen[row]);
            if j < PER_ROW {
                self.kept[row][j] = frame;
            }
        }
    }

    /// The kept frames of each row (L, S, R, bumped), in episode order.
    pub fn rows(&self) -> Vec<Vec<&Frame>> {
        self.kept
            .iter()
            .map(|v| {
                let mut v: Vec<&Frame> = v.iter().collect();
                v.sort_by_key(|f| f.episode);
                v
            })
            .collect()
    }

    /// Decisions offered per row (L, S, R, bumped).
    pub fn seen(&self) -> [usize; ROWS] {
        self.seen
    }

    /// Draws the figure into `path` (written atomically). `title` names the run.
    pub fn write(&self, path: &Path, title: &str) -> io::Result<()> {
        draw(path, title, &self.rows(), &self.seen, self.from)
    }
}

/// Each frame is drawn this many times its size.
const SCALE: usize = 2;
const TILE_W: usize = INPUT_WIDTH * SCALE;
const TILE_H: usize = INPUT_HEIGHT * SCALE;
const LEFT: usize = 150;
const GAP: usize = 14;
const TOP: usize = 56;
const TEXT_H: usize = 40;
const ROW_H: usize = TILE_H + TEXT_H + GAP;

/// Figure width and height in pixels.
pub const SIZE: (u32, u32) = (
    (LEFT + PER_ROW * (TILE_W + GAP)) as u32,
    (TOP + ROWS * ROW_H) as u32,
);

fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(e.to_string())
}

fn prob(p: f32) -> String {
    if p.is_finite() {
        format!("{p:.2}")
    } else {
        "-".into()
    }
}

fn draw(
    path: &Path,
    title: &str,
    rows: &[Vec<&Frame>],
    seen: &[usize; ROWS],
    from: usize,
) -> io::Result<()> {
    register_font();
    write_atomic_with(path, |tmp| {
        let root = BitMapBackend::new(tmp, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(to_io)?;
        let text = |size: u32| ("sans-serif", size).into_font().color(&BLACK);
        root.draw_text(
            &format!(
                "{title}: the move chosen for each frame and p_L, p_S, p_R (episodes {from} on)"
            ),
            &text(22),
            (12, 14),
        )
        .map_err(to_io)?;
        let names = ["L, no bump", "S, no bump", "R, no bump", "bumped"];
        for (r, frames) in rows.iter().enumerate() {
            let y0 = (TOP + r * ROW_H) as i32;
            let colour = if r == NUM_ACTIONS { RED } else { BLACK };
            root.draw_text(
                names[r],
                &("sans-serif", 20).into_font().color(&colour),
                (12, y0 + 36),
            )
            .map_err(to_io)?;
            root.draw_text(
                &format!("{} of {}", frames.len(), seen[r]),
                &text(15),
                (12, y0 + 64),
            )
            .map_err(to_io)?;
            if frames.is_empty() {
                root.draw_text("none", &text(18), (LEFT as i32, y0 + 36))
                    .map_err(to_io)?;
            }
            for (c, f) in frames.iter().enumerate() {
                let x0 = (LEFT + c * (TILE_W + GAP)) as i32;
                for (i, &v) in f.image.pixels().iter().enumerate() {
                    let (px, py) = ((i % INPUT_WIDTH) * SCALE, (i / INPUT_WIDTH) * SCALE);
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        root.draw_pixel(
                            (x0 + (px + dx) as i32, y0 + (py + dy) as i32),
                            &RGBColor(v, v, v),
                        )
                        .map_err(to_io)?;
                    }
                }
                if f.bumped {
                    root.draw(&Rectangle::new(
                        [
                            (x0 - 2, y0 - 2),
                            (x0 + TILE_W as i32 + 1, y0 + TILE_H as i32 + 1),
                        ],
                        RED.stroke_width(2),
                    ))
                    .map_err(to_io)?;
                }
                let ty = y0 + TILE_H as i32 + 4;
                root.draw_text(
                    &format!(
                        "episode {}: {}{}",
                        f.episode,
                        f.action.letter(),
                        if f.bumped { " bumped" } else { "" }
                    ),
                    &text(15),
                    (x0, ty),
                )
                .map_err(to_io)?;
                root.draw_text(
                    &format!(
                        "L {}  S {}  R {}",
                        prob(f.probs[0]),
                        prob(f.probs[1]),
                        prob(f.probs[2])
                    ),
                    &text(15),
                    (x0, ty + 18),
                )
                .map_err(to_io)?;
            }
        }
        root.present().map_err(to_io)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(episode: usize, action: Action, bumped: bool) -> Frame {
        Frame {
            episode,
            action,
            probs: [0.1, 0.8, 0.3],
            bumped,
            image: Observation::from_pixels(
                (0..crate::preprocess::INPUT_DIM)
                    .map(|i| (i % 251) as u8)
                    .collect(),
            )
            .unwrap(),
        }
    }

    #[test]
    fn keeps_a_bounded_uniform_sample_of_the_last_episodes() {
        let mut c = Classifications::new(500, 1);
        assert!(!c.wants(399) && c.wants(400));
        for e in 0..500 {
            let a = Action::ALL[e % 3];
            c.offer(frame(e, a, e % 10 == 0));
        }
        // 100 sampled episodes: 10 bumped, 90 completed, 30 per move.
        let seen = c.seen();
        assert_eq!(seen[3], 10);
        assert_eq!(seen.iter().sum::<usize>(), 100);
        let rows = c.rows();
        for (r, frames) in rows.iter().enumerate() {
            assert_eq!(frames.len(), PER_ROW, "row {r}");
            assert!(frames.windows(2).all(|w| w[0].episode < w[1].episode));
            for f in frames {
                assert!(f.episode >= 400);
                assert_eq!(f.bumped, r == 3);
                if r < 3 {
                    assert_eq!(f.action.index(), r);
                }
            }
        }
        // The sample reaches past the first PER_ROW decisions of a row.
        assert!(rows[1].iter().any(|f| f.episode >= 400 + 3 * PER_ROW));
        // Same seed, same figure frames.
        let mut d = Classifications::new(500, 1);
        for e in 0..500 {
            d.offer(frame(e, Action::ALL[e % 3], e % 10 == 0));
        }
        let ep = |c: &Classifications| -> Vec<usize> {
            c.rows().iter().flatten().map(|f| f.episode).collect()
        };
        assert_eq!(ep(&c), ep(&d));
    }

    #[test]
    fn draws_a_png_of_the_stated_size_even_with_empty_rows() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = Classifications::new(30, 2);
        c.offer(frame(10, Action::Left, false));
        // The first move has no probabilities: not a classification.
        c.offer(Frame {
            probs: [f32::NAN; 3],
            ..frame(0, Action::Straight, false)
        });
        assert_eq!(c.seen(), [1, 0, 0, 0]);
        c.offer(frame(11, Action::Right, true));
        let p = dir.path().join(FILE_NAME);
        c.write(&p, "radae seed 2").unwrap();
        let d = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
        let r = d.read_info().unwrap();
        assert_eq!((r.info().width, r.info().height), SIZE);
    }
}
