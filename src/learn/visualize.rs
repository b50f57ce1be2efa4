//! Feature visualisation by activation maximisation (section 5, the filter figure;
//! Erhan et al. 2009): for a unit i of hidden layer l, the input x of fixed norm that
//! maximises h_{l,i}(x), found by projected gradient ascent. The results are written as
//! one PNG grid per layer (128 x 58 tiles, each contrast-stretched to [0, 255]).
//!
//! For the bottom layer the maximiser on a sphere is W_1's row itself (the unit's
//! incoming weights); for deeper layers it is a non-linear composite of the layers below.

use super::network::Network;
use crate::preprocess::{INPUT_HEIGHT, INPUT_WIDTH};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Settings of the activation maximisation.
#[derive(Debug, Clone)]
pub struct FilterOptions {
    /// Units shown per layer (the paper's figure shows 18), spread evenly over the layer.
    pub per_layer: usize,
    /// Gradient-ascent iterations per unit.
    pub iterations: usize,
    /// Step size, relative to the input norm.
    pub step: f32,
    /// Norm of the input (the centred images' typical norm: 0.2 per pixel).
    pub norm_per_pixel: f32,
    /// Tiles per row of the grid.
    pub columns: usize,
    /// Seed of the random starting points.
    pub seed: u64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            per_layer: 18,
            iterations: 60,
            step: 0.2,
            norm_per_pixel: 0.2,
            columns: 6,
            seed: 0,
        }
    }
}

/// Why the filters could not be written.
#[derive(Debug, Error)]
pub enum VisualizeError {
    /// The file could not be created or written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The PNG encoder failed.
    #[error("encoding {path}: {source}")]
    Png {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: png::EncodingError,
    },
}

/// The pre-activation z_{l,i}(x) of unit i of layer l and its gradient with respect to
/// the (centred) input x. The sigmoid is monotone, so maximising z maximises h_{l,i}, and
/// z's gradient does not vanish when the unit saturates (at the inputs' norm it does).
pub fn unit_gradient(net: &Network, l: usize, i: usize, x: &DVector<f32>) -> (f32, DVector<f32>) {
    let xm = DMatrix::from_column_slice(x.len(), 1, x.as_slice());
    let acts = net.activations(&xm);
    let below = if l == 0 {
        xm.column(0).into_owned()
    } else {
        acts[l - 1].column(0).into_owned()
    };
    let layer = &net.layers()[l];
    let a = layer.w.row(i).transpose().dot(&below) + layer.b[i];
    let mut delta = DVector::zeros(layer.size());
    delta[i] = 1.0;
    let mut k = l;
    loop {
        let grad_in = net.layers()[k].w.tr_mul(&delta);
        if k == 0 {
            return (a, grad_in);
        }
        let below = acts[k - 1].column(0);
        delta = grad_in.zip_map(&below, |g, h| g * h * (1.0 - h));
        k -= 1;
    }
}

/// The input of norm `sqrt(d) * norm_per_pixel` maximising unit `i` of layer `l`
/// (projected gradient ascent on its pre-activation).
pub fn maximise_unit(
    net: &Network,
    l: usize,
    i: usize,
    opts: &FilterOptions,
    rng: &mut impl Rng,
) -> DVector<f32> {
    let d = net.input_dim();
    let r = (d as f32).sqrt() * opts.norm_per_pixel;
    let mut x = DVector::from_fn(d, |_, _| rng.random_range(-1.0..1.0f32));
    x *= r / x.norm().max(1e-12);
    for _ in 0..opts.iterations {
        let (_, g) = unit_gradient(net, l, i, &x);
        let gn = g.norm();
        if gn < 1e-12 {
            break;
        }
        x += g * (opts.step * r / gn);
        x *= r / x.norm().max(1e-12);
    }
    x
}

/// The filters of layer `l`: `per_layer` units spread evenly over the layer.
pub fn layer_filters(net: &Network, l: usize, opts: &FilterOptions) -> Vec<DVector<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ (l as u64) << 32);
    let h = net.layers()[l].size();
    let n = opts.per_layer.min(h);
    (0..n)
        .map(|k| maximise_unit(net, l, k * h / n.max(1), opts, &mut rng))
        .collect()
}

/// A grid of 128 x 58 tiles (2-pixel gaps, black), each tile contrast-stretched to
/// [0, 255]. Returns (width, height, grey pixels row-major).
pub fn grid(filters: &[DVector<f32>], columns: usize) -> (u32, u32, Vec<u8>) {
    let cols = columns.max(1).min(filters.len().max(1));
    let rows = filters.len().div_ceil(cols).max(1);
    let gap = 2;
    let (w, h) = (
        cols * (INPUT_WIDTH + gap) + gap,
        rows * (INPUT_HEIGHT + gap) + gap,
    );
    let mut px = vec![0u8; w * h];
    for (t, f) in filters.iter().enumerate() {
        let (lo, hi) = f
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let scale = if hi > lo { 255.0 / (hi - lo) } else { 0.0 };
        let (x0, y0) = (
            gap + (t % cols) * (INPUT_WIDTH + gap),
            gap + (t / cols) * (INPUT_HEIGHT + gap),
        );
        for y in 0..INPUT_HEIGHT {
            for x in 0..INPUT_WIDTH {
                let v = f.get(y * INPUT_WIDTH + x).copied().unwrap_or(lo);
                px[(y0 + y) * w + x0 + x] = ((v - lo) * scale).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    (w as u32, h as u32, px)
}

/// Writes an 8-bit grey PNG.
pub fn write_png(path: &Path, width: u32, height: u32, px: &[u8]) -> Result<(), VisualizeError> {
    let f = File::create(path).map_err(|source| VisualizeError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut enc = png::Encoder::new(BufWriter::new(f), width, height);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let png_err = |source| VisualizeError::Png {
        path: path.to_path_buf(),
        source,
    };
    let mut w = enc.write_header().map_err(png_err)?;
    w.write_image_data(px).map_err(png_err)?;
    w.finish().map_err(png_err)
}

/// The file of hidden layer `l` (0-based) in `dir`: `filters_layer{l+1}.png`. The prefix
/// keeps the grids apart from the experiment's other figures in the same directory.
pub fn filter_path(dir: &Path, l: usize) -> PathBuf {
    dir.join(format!("filters_layer{}.png", l + 1))
}

/// Writes `filters_layer1.png` ... `filters_layerJ.png` into `dir` (created if missing),
/// one grid of filters per hidden layer (the paper's filter figure). Returns the paths;
/// none for a network without hidden layers (logistic regression).
///
/// ```
/// use radae_nav::learn::{model::Model, visualize};
/// let dir = tempfile::tempdir().unwrap();
/// let opts = visualize::FilterOptions { per_layer: 2, iterations: 3, ..Default::default() };
/// let paths = visualize::write_filters(Model::radae(1, 0).unwrap().network(), dir.path(), &opts).unwrap();
/// assert_eq!(paths, [dir.path().join("filters_layer1.png")]);
/// ```
pub fn write_filters(
    net: &Network,
    dir: &Path,
    opts: &FilterOptions,
) -> Result<Vec<PathBuf>, VisualizeError> {
    let mut out = Vec::new();
    if !net.layers().is_empty() {
        std::fs::create_dir_all(dir).map_err(|source| VisualizeError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    for l in 0..net.layers().len() {
        let filters = layer_filters(net, l, opts);
        let (w, h, px) = grid(&filters, opts.columns);
        let path = filter_path(dir, l);
        write_png(&path, w, h, &px)?;
        out.push(path);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preprocess::INPUT_DIM;

    /// Bottom layer: the maximiser on the sphere is the unit's weight vector.
    #[test]
    fn first_layer_filter_is_the_weight_vector() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let net = Network::new(INPUT_DIM, &[8, 4], &mut rng);
        let opts = FilterOptions::default();
        let x = maximise_unit(&net, 0, 3, &opts, &mut rng);
        let w = net.layers()[0].w.row(3).transpose();
        let cos = x.dot(&w) / (x.norm() * w.norm());
        assert!(cos > 0.99, "cosine {cos}");
        // A deeper unit's maximiser activates it more than random inputs of that norm.
        let x2 = maximise_unit(&net, 1, 2, &opts, &mut rng);
        let (best, _) = unit_gradient(&net, 1, 2, &x2);
        let mut r = DVector::from_fn(INPUT_DIM, |_, _| rng.random_range(-1.0..1.0f32));
        r *= x2.norm() / r.norm();
        let (random, _) = unit_gradient(&net, 1, 2, &r);
        assert!(best > random, "{best} <= {random}");
    }

    #[test]
    fn unit_gradient_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let net = Network::new(12, &[6, 5], &mut rng);
        let x = DVector::from_fn(12, |_, _| rng.random_range(-1.0..1.0f32));
        let (_, g) = unit_gradient(&net, 1, 3, &x);
        for k in [0, 5, 11] {
            let mut xp = x.clone();
            xp[k] += 1e-2;
            let mut xm = x.clone();
            xm[k] -= 1e-2;
            let num = (unit_gradient(&net, 1, 3, &xp).0 - unit_gradient(&net, 1, 3, &xm).0) / 2e-2;
            assert!(
                (num - g[k]).abs() < 1e-3 + 1e-2 * g[k].abs(),
                "{k}: {num} vs {}",
                g[k]
            );
        }
    }

    #[test]
    fn writes_one_decodable_png_grid_per_layer() {
        let dir = tempfile::tempdir().unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let net = Network::new(INPUT_DIM, &[10, 7, 4], &mut rng);
        let opts = FilterOptions {
            per_layer: 5,
            iterations: 5,
            columns: 3,
            ..Default::default()
        };
        let paths = write_filters(&net, dir.path(), &opts).unwrap();
        assert_eq!(paths.len(), 3);
        let dec = png::Decoder::new(std::io::BufReader::new(File::open(&paths[2]).unwrap()));
        let reader = dec.read_info().unwrap();
        let info = reader.info();
        // Layer 3 has 4 units: 3 columns x 2 rows of tiles.
        assert_eq!((info.width, info.height), (3 * 130 + 2, 2 * 60 + 2));
        assert_eq!(info.color_type, png::ColorType::Grayscale);
    }
}
