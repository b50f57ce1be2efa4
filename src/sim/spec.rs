//! The map file as written: the JSON types of a world (walls, obstacles, materials,
//! lighting, starts) and [`WorldError`], the error that names the offending field. The
//! schema is documented in the [module doc of `sim`](super). [`super::compile`] checks and
//! compiles a [`WorldSpec`]; [`super::World`] holds the result.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use thiserror::Error;

/// Why a world could not be loaded. Messages name the offending field, with the index of
/// the wall, obstacle or start it belongs to.
#[derive(Debug, Error, PartialEq)]
pub enum WorldError {
    /// The text is not JSON, or a field has the wrong type or name.
    #[error("map file: {0}")]
    Json(String),
    /// A field has a value the simulator cannot use.
    #[error("map file: {path}: {reason}")]
    Invalid {
        /// Where, e.g. `obstacles[3].radius`.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The file could not be read.
    #[error("cannot read map file {path}: {reason}")]
    Io {
        /// The path given.
        path: String,
        /// The operating system's message.
        reason: String,
    },
    /// No built-in world has this name.
    #[error("unknown world {0:?}: built-in worlds are indoor, office, outdoor (or give a map file path)")]
    UnknownBuiltin(String),
}

/// A [`WorldError::Invalid`] at `path`.
pub(super) fn invalid(path: impl Into<String>, reason: impl Into<String>) -> WorldError {
    WorldError::Invalid {
        path: path.into(),
        reason: reason.into(),
    }
}

/// A surface texture, modulating a material's colour (`u` along the surface, `v` up, in
/// metres; `scale` is the period).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Texture {
    /// Plain colour.
    #[default]
    Solid,
    /// Vertical stripes (along `u`); on the floor, stripes along x.
    Stripes,
    /// Horizontal bands (along `v`); on the floor, stripes along y.
    Bands,
    /// Checkerboard.
    Checker,
    /// Blocky value noise (a fixed pattern per shape, like stone or foliage).
    Noise,
}

fn default_scale() -> f64 {
    0.25
}
fn default_contrast() -> f64 {
    0.35
}

/// Colour and texture of a surface.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// sRGB colour, 0-255 per channel.
    pub color: [u8; 3],
    /// Texture id (`solid`, `stripes`, `bands`, `checker`, `noise`); default `solid`.
    #[serde(default)]
    pub texture: Texture,
    /// Texture period, metres; default 0.25.
    #[serde(default = "default_scale")]
    pub texture_scale: f64,
    /// Texture contrast in [0, 1]: the darker texels are `1 - contrast` times the colour;
    /// default 0.35.
    #[serde(default = "default_contrast")]
    pub texture_contrast: f64,
}

/// A ceiling at a fixed height (indoor worlds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ceiling {
    /// Height above the floor, metres.
    pub height: f64,
    /// Colour.
    pub color: [u8; 3],
}

/// An open sky (outdoor worlds): a vertical gradient.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sky {
    /// Colour at the horizon.
    pub horizon: [u8; 3],
    /// Colour at the top of the image.
    pub zenith: [u8; 3],
}

/// Time variation of the lighting (outdoor worlds: clouds and a moving sun).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightVariation {
    /// Period of the slow exposure swing (clouds), seconds of sim time.
    pub period_s: f64,
    /// Relative amplitude of the slow swing (0.4: exposure between 0.6x and 1.4x).
    pub amplitude: f64,
    /// Period of a faster flicker added on top, seconds (0: none).
    #[serde(default)]
    pub flicker_period_s: f64,
    /// Relative amplitude of the flicker.
    #[serde(default)]
    pub flicker_amplitude: f64,
    /// Rotation rate of the light's azimuth, degrees per second.
    #[serde(default)]
    pub azimuth_rate_deg_s: f64,
}

/// The lighting model: `shade = (ambient + diffuse * max(0, n.l)) / (1 + attenuation * depth)`,
/// then multiplied by the exposure and clipped at 255 (over-exposure).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Lighting {
    /// Ambient term, >= 0.
    pub ambient: f64,
    /// Directional term, >= 0 (the light is horizontal, at `azimuth_deg`).
    pub diffuse: f64,
    /// Direction the light comes from, degrees counter-clockwise from +x.
    #[serde(default)]
    pub azimuth_deg: f64,
    /// Camera exposure gain, > 0 (1: nominal).
    #[serde(default = "one")]
    pub exposure: f64,
    /// Darkening with depth, per metre, >= 0 (indoor lamps; 0 outdoors).
    #[serde(default)]
    pub attenuation: f64,
    /// Optional variation with sim time.
    #[serde(default)]
    pub variation: Option<LightVariation>,
}

fn one() -> f64 {
    1.0
}

/// A start pose (Table 1's start locations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// x, metres.
    pub x: f64,
    /// y, metres.
    pub y: f64,
    /// Heading, degrees counter-clockwise from +x.
    pub theta_deg: f64,
}

/// A wall: a polyline of thin segments, seen from both sides.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// At least two points `[x, y]`, metres.
    pub points: Vec<[f64; 2]>,
    /// Join the last point back to the first.
    #[serde(default)]
    pub closed: bool,
    /// Height, metres.
    pub height: f64,
    /// Surface.
    pub material: Material,
}

/// An obstacle, tagged by `shape`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
pub enum ObstacleSpec {
    /// A rectangle, possibly rotated.
    Box {
        /// Centre `[x, y]`.
        center: [f64; 2],
        /// Extent `[length along its x, width along its y]`, metres.
        size: [f64; 2],
        /// Rotation, degrees counter-clockwise; default 0.
        #[serde(default)]
        angle_deg: f64,
        /// Height, metres.
        height: f64,
        /// Surface.
        material: Material,
    },
    /// A vertical cylinder.
    Cylinder {
        /// Centre `[x, y]`.
        center: [f64; 2],
        /// Radius, metres.
        radius: f64,
        /// Height, metres.
        height: f64,
        /// Surface.
        material: Material,
    },
    /// A simple polygon (any winding; not self-intersecting).
    Polygon {
        /// At least three points `[x, y]`.
        points: Vec<[f64; 2]>,
        /// Height, metres.
        height: f64,
        /// Surface.
        material: Material,
    },
}

/// The map file, as written (see the schema in the [`sim`](super) module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// Name of the world.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// The floor's surface (textures use world x, y).
    pub floor: Material,
    /// A ceiling, or none for an open sky.
    #[serde(default)]
    pub ceiling: Option<Ceiling>,
    /// The sky when there is no ceiling (default: a pale blue gradient).
    #[serde(default)]
    pub sky: Option<Sky>,
    /// Lighting.
    pub lighting: Lighting,
    /// Start poses, at least one.
    pub starts: Vec<StartSpec>,
    /// Walls (kept as raw JSON so that errors can name the index).
    #[serde(default)]
    pub walls: Vec<Value>,
    /// Obstacles (raw JSON, as for walls).
    #[serde(default)]
    pub obstacles: Vec<Value>,
}
