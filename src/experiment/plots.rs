//! The experiment's figures as PNG files: collision rate, network growth and time per
//! episode (the paper's collision/growth and training-time figures), and the robot's
//! trajectories on the world's map (the paper's trajectory figure).

use crate::fsutil::write_atomic_with;
use plotters::prelude::*;
use std::io;
use std::path::Path;
use std::sync::Once;

/// One line of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points, x increasing.
    pub points: Vec<(f64, f64)>,
    /// Colour index into the palette; series sharing an index share a colour.
    pub color: usize,
    /// Drawn dashed (e.g. network size, as the paper's dashed growth lines).
    pub dashed: bool,
}

/// Labels of a chart.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// x axis label.
    pub x_label: &'a str,
    /// y axis label.
    pub y_label: &'a str,
}

static FONT: Once = Once::new();

/// plotters' ab_glyph backend needs a font registered once; DejaVu Sans ships in a crate,
/// so no system font library is needed.
pub(crate) fn register_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

fn palette(i: usize) -> RGBColor {
    const P: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    P[i % P.len()]
}

/// The name of palette colour `i`, for titles that explain a figure without a legend.
pub fn color_name(i: usize) -> &'static str {
    const N: [&str; 8] = [
        "blue", "red", "green", "orange", "purple", "brown", "pink", "grey",
    ];
    N[i % N.len()]
}

fn to_io<E: std::fmt::Display>(e: E) -> io::Error {
    io::Error::other(e.to_string())
}

/// Draws `series` as a line chart into a PNG at `path` (written atomically), 1000x600.
pub fn line_chart(path: &Path, chart: &Chart<'_>, series: &[Series]) -> io::Result<()> {
    register_font();
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y1 = y1.max(y);
            }
        }
    }
    if !x0.is_finite() {
        (x0, x1) = (0.0, 1.0);
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let y1 = if y1 > 0.0 { y1 * 1.08 } else { 1.0 };
    write_atomic_with(path, |tmp| {
        let root = BitMapBackend::new(tmp, (1000, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(to_io)?;
        let mut c = ChartBuilder::on(&root)
            .caption(chart.title, ("sans-serif", 24))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(to_io)?;
        c.configure_mesh()
            .x_desc(chart.x_label)
            .y_desc(chart.y_label)
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(to_io)?;
        for s in series {
            let col = palette(s.color);
            let pts = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite());
            let style = col.stroke_width(2);
            let anno = if s.dashed {
                c.draw_series(DashedLineSeries::new(pts, 6, 4, style))
                    .map_err(to_io)?
            } else {
                c.draw_series(LineSeries::new(pts, style)).map_err(to_io)?
            };
            anno.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
            });
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(to_io)?;
        root.present().map_err(to_io)
    })
}

/// A world's outline for [`map_panels`]: wall and polygon edges, and round obstacles, in
/// metres.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapOutline {
    /// Edges: (start, end).
    pub segments: Vec<((f64, f64), (f64, f64))>,
    /// Round obstacles: (centre, radius).
    pub circles: Vec<((f64, f64), f64)>,
}

/// One trajectory of a panel: the robot's poses in order, and where it bumped.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Poses in order (x, y), metres.
    pub points: Vec<(f64, f64)>,
    /// Poses a move bumped from, drawn as crosses.
    pub bumps: Vec<(f64, f64)>,
    /// Colour index into the palette.
    pub color: usize,
}

/// One panel of [`map_panels`]: a title and its tracks over the map.
#[derive(Debug, Clone, PartialEq)]
pub struct MapPanel {
    /// Title above the panel.
    pub title: String,
    /// The trajectories drawn on it.
    pub tracks: Vec<Track>,
}

/// Panels side by side in rows of at most 3, each the whole map with its tracks.
const PANELS_PER_ROW: usize = 3;
/// Width of one panel in pixels; the height follows the map's aspect.
const PANEL_WIDTH: u32 = 560;

/// Draws `panels`, each the map `outline` with its tracks, into a PNG at `path` (written
/// atomically). Bumps are red crosses and a track starts at a dot. There is no legend,
/// which would hide part of the map: say in `title` what the colours are
/// ([`color_name`]).
pub fn map_panels(
    path: &Path,
    title: &str,
    outline: &MapOutline,
    panels: &[MapPanel],
) -> io::Result<()> {
    register_font();
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    let mut grow = |x: f64, y: f64| {
        if x.is_finite() && y.is_finite() {
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
    };
    for &(a, b) in &outline.segments {
        grow(a.0, a.1);
        grow(b.0, b.1);
    }
    for &(c, r) in &outline.circles {
        grow(c.0 - r, c.1 - r);
        grow(c.0 + r, c.1 + r);
    }
    for t in panels.iter().flat_map(|p| &p.tracks) {
        for &(x, y) in &t.points {
            grow(x, y);
        }
    }
    if !x0.is_finite() {
        (x0, y0, x1, y1) = (0.0, 0.0, 1.0, 1.0);
    }
    let pad = 0.03 * (x1 - x0).max(y1 - y0).max(1.0);
    let (x0, y0, x1, y1) = (x0 - pad, y0 - pad, x1 + pad, y1 + pad);
    let cols = panels.len().clamp(1, PANELS_PER_ROW);
    let rows = panels.len().div_ceil(PANELS_PER_ROW).max(1);
    // Plot area of the map's aspect, plus room for the panel's title and axis labels.
    let plot_w = PANEL_WIDTH - 60;
    let plot_h = ((plot_w as f64) * (y1 - y0) / (x1 - x0)).clamp(150.0, 1200.0) as u32;
    let panel_h = plot_h + 95;
    let metres_per_px = (x1 - x0) / plot_w as f64;
    let size = (PANEL_WIDTH * cols as u32, 40 + panel_h * rows as u32);
    write_atomic_with(path, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE).map_err(to_io)?;
        let root = root.titled(title, ("sans-serif", 22)).map_err(to_io)?;
        let areas = root.split_evenly((rows, cols));
        for (panel, area) in panels.iter().zip(areas) {
            let mut c = ChartBuilder::on(&area)
                .caption(&panel.title, ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(35)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(to_io)?;
            c.configure_mesh()
                .disable_mesh()
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(to_io)?;
            let grey = RGBColor(110, 110, 110).stroke_width(2);
            c.draw_series(
                outline
                    .segments
                    .iter()
                    .map(|&(a, b)| PathElement::new(vec![a, b], grey)),
            )
            .map_err(to_io)?;
            c.draw_series(outline.circles.iter().map(|&((cx, cy), r)| {
                let ring = (0..=24)
                    .map(|k| {
                        let t = k as f64 * std::f64::consts::TAU / 24.0;
                        (cx + r * t.cos(), cy + r * t.sin())
                    })
                    .collect::<Vec<_>>();
                PathElement::new(ring, grey)
            }))
            .map_err(to_io)?;
            for t in &panel.tracks {
                let col = palette(t.color);
                // A robot that bumps stays where it was, and one that turns around goes
                // back the way it came. plotters joins a wide polyline with miters, which
                // shoot off at such reversals: each move is drawn as its own segment, and
                // repeated poses once.
                let mut pts: Vec<(f64, f64)> = Vec::with_capacity(t.points.len());
                for &(x, y) in &t.points {
                    let far = pts
                        .last()
                        .is_none_or(|&(px, py)| (x - px).hypot(y - py) >= metres_per_px);
                    if x.is_finite() && y.is_finite() && far {
                        pts.push((x, y));
                    }
                }
                c.draw_series(
                    pts.windows(2)
                        .map(|w| PathElement::new(vec![w[0], w[1]], col.stroke_width(2))),
                )
                .map_err(to_io)?;
                c.draw_series(pts.first().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(to_io)?;
                c.draw_series(
                    t.bumps
                        .iter()
                        .map(|&p| Cross::new(p, 4, RGBColor(220, 0, 0).stroke_width(2))),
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

    #[test]
    fn writes_a_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.png");
        let s = vec![
            Series {
                label: "a".into(),
                points: (0..20).map(|i| (i as f64, (i * i) as f64)).collect(),
                color: 0,
                dashed: false,
            },
            Series {
                label: "b".into(),
                points: vec![(0.0, 5.0), (19.0, f64::NAN), (10.0, 50.0)],
                color: 1,
                dashed: true,
            },
        ];
        let chart = Chart {
            title: "t",
            x_label: "x",
            y_label: "y",
        };
        line_chart(&p, &chart, &s).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        assert!(bytes.len() > 5_000, "a real picture, not an empty file");
    }

    /// The RGB pixels of a PNG written by plotters, and its size.
    fn pixels(path: &Path) -> (Vec<u8>, u32, u32) {
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (buf, info.width, info.height)
    }

    #[test]
    fn map_panels_draw_tracks_bumps_and_keep_the_aspect() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        // A 10 x 5 m room with a round obstacle.
        let outline = MapOutline {
            segments: vec![
                ((0.0, 0.0), (10.0, 0.0)),
                ((10.0, 0.0), (10.0, 5.0)),
                ((10.0, 5.0), (0.0, 5.0)),
                ((0.0, 5.0), (0.0, 0.0)),
            ],
            circles: vec![((5.0, 2.5), 0.5)],
        };
        let track = |color, bumps: Vec<(f64, f64)>| Track {
            points: vec![(1.0, 1.0), (2.0, 1.0), (3.0, 2.0), (f64::NAN, 1.0)],
            bumps,
            color,
        };
        let panels = vec![
            MapPanel {
                title: "a".into(),
                tracks: vec![track(0, vec![(2.0, 1.0)])],
            },
            MapPanel {
                title: "b".into(),
                tracks: vec![track(2, vec![])],
            },
        ];
        map_panels(&p, "map", &outline, &panels).unwrap();
        let (px, w, h) = pixels(&p);
        assert_eq!(w, 2 * PANEL_WIDTH, "two panels in one row");
        // The plot area keeps the padded room's aspect (10.6 x 5.6 m): 500 px wide, 264 px
        // high, plus the title and the axis labels.
        assert_eq!(h, 40 + (500.0 * 5.6 / 10.6) as u32 + 95);
        let count = |c: RGBColor| {
            px.chunks(3)
                .filter(|q| (q[0], q[1], q[2]) == (c.0, c.1, c.2))
                .count()
        };
        assert!(count(palette(0)) > 50, "panel a's track is drawn");
        assert!(count(palette(2)) > 50, "panel b's track is drawn");
        assert!(count(RGBColor(220, 0, 0)) > 5, "the bump's cross is drawn");
        assert!(count(RGBColor(110, 110, 110)) > 500, "the walls are drawn");
        // Panel b has no bump: no red in its half.
        let red_in_b = px
            .chunks(3)
            .enumerate()
            .filter(|(i, q)| (*i as u32 % w) >= PANEL_WIDTH && (q[0], q[1], q[2]) == (220, 0, 0))
            .count();
        assert_eq!(red_in_b, 0);
    }
}
