//! The wide-angle monocular camera: a column ray caster with a per-column depth list.
//!
//! Projection: a pinhole with square pixels, horizontal field of view `hfov_deg`, and the
//! principal point shifted up so that the horizon sits at `horizon` x height (a shifted
//! lens: it shows more floor, as a camera pitched down would, while vertical edges stay
//! vertical, which is what lets one ray per column render the image exactly).
//!
//! Each primitive is projected onto the columns it covers (as the laser does with its
//! beams) and intersected with each column's ray, giving an exact depth. Primitives come
//! from the world's grid nearest ring first, and rendering stops visiting them once every
//! column is closed by a tall hit nearer than what is left (or `far` is passed). Each column keeps
//! its nearest hits, up to the first shape as tall as the tallest in the world (nothing
//! behind it can show above it), so the camera sees over low obstacles to what stands
//! behind them. The tops of low obstacles are not drawn: the face of a shape spans from
//! the floor to its height, and above it the next hit (or floor, ceiling, sky) shows.

use super::geom::V2;
use super::grid::Visit;
use super::spec::Texture;
use super::world::World;

/// Camera model parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraConfig {
    /// Horizontal field of view, degrees; default 105 (a wide-angle lens like the
    /// paper's Firefly MV with a 2.8 mm lens).
    pub hfov_deg: f64,
    /// Mounting point ahead of the robot centre, metres; default 0.15.
    pub mount_x: f64,
    /// Height of the optical centre, metres; default 0.45.
    pub height: f64,
    /// Row of the horizon as a fraction of the image height; default 0.42.
    pub horizon: f64,
    /// Sensor noise: each channel gets a triangular-distributed offset in
    /// [-noise, +noise] grey levels (std = noise / sqrt 6); default 6 (0 = none).
    pub noise: f32,
    /// Nearest depth drawn, metres.
    pub near: f64,
    /// Farthest distance drawn, metres (beyond it: floor up to the horizon, then ceiling
    /// or sky); bounds the cost in large open maps.
    pub far: f64,
    /// Frame rate, Hz (30 for the paper's camera; used by the caller's timing).
    pub rate_hz: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            hfov_deg: 105.0,
            mount_x: 0.15,
            height: 0.45,
            horizon: 0.42,
            noise: 6.0,
            near: 0.02,
            far: 60.0,
            rate_hz: 30.0,
        }
    }
}

/// Nearest hits kept per column.
const MAX_HITS: usize = 6;

#[derive(Debug, Clone, Copy, Default)]
struct Hit {
    z: f64,
    shape: u32,
    u: f64,
    /// World-frame unit normal facing the camera.
    n: V2,
}

#[derive(Debug, Clone, Copy, Default)]
struct Column {
    len: usize,
    hits: [Hit; MAX_HITS],
    /// Depth of the nearest shape as tall as the tallest: hits beyond it are hidden.
    cutoff: f64,
}

impl Column {
    fn insert(&mut self, h: Hit, tall: bool) {
        if h.z >= self.cutoff {
            return;
        }
        let mut i = self.len;
        while i > 0 && self.hits[i - 1].z > h.z {
            i -= 1;
        }
        if i >= MAX_HITS {
            return;
        }
        let end = self.len.min(MAX_HITS - 1);
        let mut k = end;
        while k > i {
            self.hits[k] = self.hits[k - 1];
            k -= 1;
        }
        self.hits[i] = h;
        self.len = end + 1;
        if tall {
            self.cutoff = h.z;
            self.len = i + 1;
        }
    }
}

/// Lighting at one instant.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Light {
    pub exposure: f64,
    /// Unit vector towards the light.
    pub dir: V2,
}

/// The light at sim time `t` (seconds).
pub(crate) fn light_at(world: &World, t: f64) -> Light {
    let l = &world.spec().lighting;
    let mut exposure = l.exposure;
    let mut az = l.azimuth_deg;
    if let Some(v) = &l.variation {
        let tau = std::f64::consts::TAU;
        let mut k = 1.0 + v.amplitude * (tau * t / v.period_s).sin();
        if v.flicker_amplitude != 0.0 {
            k += v.flicker_amplitude * (tau * t / v.flicker_period_s + 1.3).sin();
        }
        exposure *= k;
        az += v.azimuth_rate_deg_s * t;
    }
    Light {
        exposure,
        dir: V2::from_angle(az.to_radians()),
    }
}

#[inline]
fn mix64(mut z: u64) -> u64 {
    // splitmix64 finaliser: a fast, well-mixed hash, so that noise is a pure function of
    // (frame seed, pixel) and any window of rows renders the same pixels.
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

#[inline]
fn hash01(seed: u64, i: i64, j: i64) -> f32 {
    // One mixing round over a linear combination: plenty for a texture pattern.
    let h = mix64(
        seed.wrapping_mul(0xd6e8_feb8_6659_fd93)
            ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ (j as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f),
    );
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// floor() without a libm call (baseline x86-64 has no rounding instruction).
#[inline(always)]
fn ifloor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// Texture factor in [1 - contrast, 1] at texture coordinates (`u`, `v`), already divided
/// by the texture's period.
#[inline(always)]
fn texture(t: Texture, u: f64, v: f64, contrast: f32, seed: u64) -> f32 {
    let dark = 1.0 - contrast;
    match t {
        Texture::Solid => 1.0,
        Texture::Stripes => {
            if ifloor(u) & 1 == 1 {
                dark
            } else {
                1.0
            }
        }
        Texture::Bands => {
            if ifloor(v) & 1 == 1 {
                dark
            } else {
                1.0
            }
        }
        Texture::Checker => {
            if (ifloor(u) + ifloor(v)) & 1 == 1 {
                dark
            } else {
                1.0
            }
        }
        Texture::Noise => 1.0 - contrast * hash01(seed, ifloor(u), ifloor(v)),
    }
}

/// Everything a render needs besides the world.
pub(crate) struct View {
    /// Camera position, world frame.
    pub pos: V2,
    /// Camera heading, radians.
    pub heading: f64,
    /// Sim time, seconds (lighting).
    pub time: f64,
    /// Seed of this frame's sensor noise.
    pub noise_seed: u64,
}

/// The image a render fills: a `width` x `height` RGB buffer (`width * height * 3` bytes)
/// of which only rows `rows` are drawn; the others are left untouched.
pub(crate) struct Canvas<'a> {
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Rows to draw.
    pub rows: std::ops::Range<usize>,
    /// The whole image buffer.
    pub data: &'a mut [u8],
}

/// Renders `canvas`'s rows of the view. `early_stop: false` visits every primitive (tests
/// check it changes nothing).
pub(crate) fn render(
    world: &World,
    cfg: &CameraConfig,
    view: &View,
    canvas: Canvas<'_>,
    early_stop: bool,
) {
    let (width, height) = (canvas.width, canvas.height);
    assert_eq!(canvas.data.len(), width * height * 3, "render buffer size");
    let lens = Lens::new(cfg, view, width, height);
    let cols = lens.cast(world, cfg.far, early_stop);
    let shading = Shading::new(world, cfg, view, &lens, height, canvas.rows.clone());
    let mut px = Pixels {
        out: canvas.data,
        stride: width * 3,
        width,
        noise: cfg.noise / 255.0,
        seed: view.noise_seed,
    };
    for (c, col) in cols.iter().enumerate() {
        shading.column(world, view, &lens, c, col, &mut px);
    }
}

/// The pinhole and the camera's pose: one ray per column, in the camera frame x forward,
/// y to the left.
struct Lens {
    /// Focal length, pixels.
    f: f64,
    /// Principal point: column, and row (the horizon).
    cx: f64,
    cy: f64,
    /// Optical centre height, metres.
    cam_h: f64,
    near: f64,
    pos: V2,
    fwd: V2,
    left: V2,
    /// Lateral slope of each column's ray: direction (1, k) in the camera frame.
    ks: Vec<f64>,
}

impl Lens {
    fn new(cfg: &CameraConfig, view: &View, width: usize, height: usize) -> Lens {
        let f = (width as f64 / 2.0) / (cfg.hfov_deg.to_radians() / 2.0).tan();
        let cx = width as f64 / 2.0;
        let fwd = V2::from_angle(view.heading);
        Lens {
            f,
            cx,
            cy: cfg.horizon * height as f64,
            cam_h: cfg.height,
            near: cfg.near,
            pos: view.pos,
            fwd,
            left: V2::new(-fwd.y, fwd.x),
            ks: (0..width).map(|c| (cx - (c as f64 + 0.5)) / f).collect(),
        }
    }

    /// A world point in the camera frame.
    fn to_cam(&self, p: V2) -> V2 {
        let r = p.minus(self.pos);
        V2::new(r.dot(self.fwd), r.dot(self.left))
    }

    /// A camera-frame direction in the world frame.
    fn to_world(&self, v: V2) -> V2 {
        self.fwd.scale(v.x).plus(self.left.scale(v.y))
    }

    /// Continuous column coordinate of slope `k`.
    fn col_of(&self, k: f64) -> f64 {
        self.cx - self.f * k
    }

    /// Every column's nearest hits. Primitives arrive nearest ring first; each ring's batch
    /// is projected, then the query stops once every column is closed by a tall hit nearer
    /// than what is left (or `far` is passed).
    fn cast(&self, world: &World, far: f64, early_stop: bool) -> Vec<Column> {
        let mut cols = vec![
            Column {
                cutoff: f64::INFINITY,
                ..Default::default()
            };
            self.ks.len()
        ];
        let tall_h = world.max_height - 1e-9;
        let ray_len: Vec<f64> = self.ks.iter().map(|k| (1.0 + k * k).sqrt()).collect();
        let mut pending_segs: Vec<usize> = Vec::new();
        let mut pending_circs: Vec<usize> = Vec::new();
        world.grid.visit(self.pos, |v| {
            match v {
                Visit::Seg(k) => pending_segs.push(k),
                Visit::Circle(k) => pending_circs.push(k),
                Visit::Ring(d) => {
                    for &k in &pending_segs {
                        self.project_segment(world, k, tall_h, &mut cols);
                    }
                    for &k in &pending_circs {
                        self.project_circle(world, k, tall_h, &mut cols);
                    }
                    pending_segs.clear();
                    pending_circs.clear();
                    return d >= far
                        || early_stop && cols.iter().zip(&ray_len).all(|(c, l)| c.cutoff * l <= d);
                }
            }
            false
        });
        cols
    }

    /// Intersects segment `k` with the rays of the columns it covers.
    fn project_segment(&self, world: &World, k: usize, tall_h: f64, cols: &mut [Column]) {
        let (near, width) = (self.near, cols.len());
        let seg = &world.segments[k];
        let a = self.to_cam(seg.a);
        let b = self.to_cam(seg.b);
        let e = b.minus(a);
        // Closed shapes run counter-clockwise, so their outside is on the right of a->b:
        // seen from outside, the camera (the origin here) is to the right.
        let facing = e.cross(a);
        if !seg.two_sided && facing <= 0.0 {
            return;
        }
        if a.x < near && b.x < near {
            return;
        }
        let clip = |p: V2, q: V2| {
            if p.x >= near {
                p
            } else {
                p.plus(q.minus(p).scale((near - p.x) / (q.x - p.x)))
            }
        };
        let (pa, pb) = (clip(a, b), clip(b, a));
        let ua = self.col_of(pa.y / pa.x);
        let ub = self.col_of(pb.y / pb.x);
        let c0 = (ua.min(ub) - 1.5).floor().max(0.0) as usize;
        let c1 = ((ua.max(ub) + 0.5).ceil().max(0.0) as usize).min(width);
        if c0 >= c1 {
            return;
        }
        let len = e.norm();
        let mut nrm = V2::new(e.y, -e.x).scale(1.0 / len);
        if facing < 0.0 {
            nrm = nrm.scale(-1.0);
        }
        let nw = self.to_world(nrm);
        let num = a.cross(e);
        let tall = world.shapes[seg.shape as usize].height >= tall_h;
        for (c, col) in cols.iter_mut().enumerate().take(c1).skip(c0) {
            let d = V2::new(1.0, self.ks[c]);
            let den = d.cross(e);
            if den == 0.0 {
                continue;
            }
            let t = num / den;
            let s = a.cross(d) / den;
            if t >= near && (-1e-9..=1.0 + 1e-9).contains(&s) {
                col.insert(
                    Hit {
                        z: t,
                        shape: seg.shape,
                        u: seg.u0 + s.clamp(0.0, 1.0) * len,
                        n: nw,
                    },
                    tall,
                );
            }
        }
    }

    /// Intersects circle `k` with the rays of the columns it covers.
    fn project_circle(&self, world: &World, k: usize, tall_h: f64, cols: &mut [Column]) {
        let (near, width) = (self.near, cols.len());
        let circ = &world.circles[k];
        let cc = self.to_cam(circ.c);
        if cc.x + circ.r < near {
            return;
        }
        let d2 = cc.norm2();
        let r2 = circ.r * circ.r;
        if d2 <= r2 {
            return;
        }
        let phi = cc.y.atan2(cc.x);
        let half = (circ.r / d2.sqrt()).min(1.0).asin();
        let lim = 89.0f64.to_radians();
        let (p0, p1) = ((phi - half).max(-lim), (phi + half).min(lim));
        if p0 >= p1 {
            return;
        }
        let ua = self.col_of(p1.tan());
        let ub = self.col_of(p0.tan());
        let c0 = (ua - 1.5).floor().max(0.0) as usize;
        let c1 = ((ub + 0.5).ceil().max(0.0) as usize).min(width);
        let tall = world.shapes[circ.shape as usize].height >= tall_h;
        for (c, col) in cols.iter_mut().enumerate().take(c1).skip(c0) {
            let k = self.ks[c];
            let qa = 1.0 + k * k;
            let qb = cc.x + k * cc.y;
            let disc = qb * qb - qa * (d2 - r2);
            if disc < 0.0 || qb <= 0.0 {
                continue;
            }
            let t = (qb - disc.sqrt()) / qa;
            if t < near {
                continue;
            }
            let p = V2::new(t, t * k);
            let nc = p.minus(cc).scale(1.0 / circ.r);
            let nw = self.to_world(nc);
            col.insert(
                Hit {
                    z: t,
                    shape: circ.shape,
                    u: circ.r * (nw.y.atan2(nw.x) + std::f64::consts::PI),
                    n: nw,
                },
                tall,
            );
        }
    }
}

/// The frame's lighting and the per-row tables that do not depend on the column:
/// floor/ceiling depth and its attenuation, the sky colour, the height slope of face pixels.
struct Shading {
    light: Light,
    lit: super::spec::Lighting,
    floor_m: super::spec::Material,
    floor_contrast: f32,
    floor_inv: f64,
    /// Exposure scales the scene; the sensor's noise is added after it and the sum is
    /// clipped, so over-exposed areas saturate to flat white.
    expo: f32,
    floor_col: [f32; 3],
    ceil_h: f64,
    height: usize,
    horizon_row: usize,
    /// Rows drawn: `r0..r1`.
    r0: usize,
    r1: usize,
    row_z: Vec<f64>,
    row_att: Vec<f32>,
    row_sky: Vec<[f32; 3]>,
    row_v: Vec<f64>,
}

impl Shading {
    fn new(
        world: &World,
        cfg: &CameraConfig,
        view: &View,
        lens: &Lens,
        height: usize,
        rows: std::ops::Range<usize>,
    ) -> Shading {
        let spec = world.spec();
        let light = light_at(world, view.time);
        let lit = spec.lighting;
        let ceiling = spec.ceiling;
        let sky = spec.sky.unwrap_or(super::spec::Sky {
            horizon: [200, 215, 230],
            zenith: [120, 160, 215],
        });
        let floor_m = spec.floor;
        let expo = light.exposure as f32;
        // The light is horizontal, so it grazes the floor: the floor gets half the diffuse term.
        let floor_shade = (lit.ambient + 0.5 * lit.diffuse) as f32 * expo;
        let (f, cy, cam_h) = (lens.f, lens.cy, cfg.height);
        let (r0, r1) = (rows.start.min(height), rows.end.min(height));
        let mut row_z = vec![0f64; height];
        let mut row_att = vec![1f32; height];
        let mut row_sky = vec![[0f32; 3]; height];
        let mut row_v = vec![0f64; height];
        for r in r0..r1 {
            let yc = r as f64 + 0.5 - cy;
            row_v[r] = -yc / f;
            if yc > 0.0 {
                row_z[r] = f * cam_h / yc;
            } else if let Some(cl) = ceiling {
                row_z[r] = f * (cl.height - cam_h) / -yc;
            }
            row_att[r] = (1.0 / (1.0 + lit.attenuation * row_z[r])) as f32;
            if yc <= 0.0 {
                row_sky[r] = match ceiling {
                    Some(cl) => cl.color.map(|v| v as f32 * floor_shade * row_att[r]),
                    None => {
                        let w = (-yc / cy).clamp(0.0, 1.0) as f32;
                        let mut rgb = [0f32; 3];
                        for (ch, x) in rgb.iter_mut().enumerate() {
                            *x = (sky.horizon[ch] as f32 * (1.0 - w) + sky.zenith[ch] as f32 * w)
                                * expo;
                        }
                        rgb
                    }
                };
            }
        }
        Shading {
            light,
            lit,
            floor_m,
            floor_contrast: floor_m.texture_contrast as f32,
            floor_inv: 1.0 / floor_m.texture_scale,
            expo,
            floor_col: floor_m.color.map(|v| v as f32 * floor_shade),
            ceil_h: ceiling.map(|c| c.height).unwrap_or(f64::INFINITY),
            height,
            horizon_row: row_of(cy, height),
            r0,
            r1,
            row_z,
            row_att,
            row_sky,
            row_v,
        }
    }

    /// Draws floor rows `lo..hi` of column `c` (within the rows drawn).
    fn floor_rows(&self, view: &View, dir: V2, c: usize, lo: usize, hi: usize, px: &mut Pixels) {
        let m = &self.floor_m;
        for r in lo.max(self.r0)..hi.min(self.r1) {
            let z = self.row_z[r];
            let tx = if m.texture == Texture::Solid {
                1.0
            } else {
                let p = view.pos.plus(dir.scale(z));
                texture(
                    m.texture,
                    p.x * self.floor_inv,
                    p.y * self.floor_inv,
                    self.floor_contrast,
                    0x5eed,
                )
            };
            let s = tx * self.row_att[r];
            let fc = self.floor_col;
            px.put(c, r, [fc[0] * s, fc[1] * s, fc[2] * s]);
        }
    }

    /// Draws column `c` from its hits: each face from the floor up to its height, the floor
    /// in front of it, then the floor to the horizon and the sky or ceiling above.
    fn column(
        &self,
        world: &World,
        view: &View,
        lens: &Lens,
        c: usize,
        col: &Column,
        px: &mut Pixels,
    ) {
        let (f, cy, cam_h, lit) = (lens.f, lens.cy, lens.cam_h, &self.lit);
        let (r0, r1) = (self.r0, self.r1);
        let dir = lens.fwd.plus(lens.left.scale(lens.ks[c]));
        let mut covered = self.height; // rows >= covered are drawn
        for h in &col.hits[..col.len] {
            if covered <= r0 {
                break;
            }
            let shape = &world.shapes[h.shape as usize];
            let top_h = shape.height.min(self.ceil_h);
            let bottom = row_of(cy + f * cam_h / h.z, self.height);
            let top = row_of(cy - f * (top_h - cam_h) / h.z, self.height);
            if bottom < covered {
                self.floor_rows(view, dir, c, bottom, covered, px);
            }
            let face_end = bottom.min(covered);
            if top < face_end {
                let m = &shape.material;
                let diffuse = lit.diffuse * h.n.dot(self.light.dir).max(0.0);
                let s =
                    ((lit.ambient + diffuse) / (1.0 + lit.attenuation * h.z)) as f32 * self.expo;
                let base = m.color.map(|v| v as f32 * s);
                let contrast = m.texture_contrast as f32;
                let inv = 1.0 / m.texture_scale;
                let u = h.u * inv;
                let (v0, dv) = (cam_h * inv, h.z * inv);
                let (ra, rb) = (top.max(r0), face_end.min(r1));
                for (r, rv) in self.row_v.iter().enumerate().take(rb).skip(ra) {
                    let tx = if m.texture == Texture::Solid {
                        1.0
                    } else {
                        texture(m.texture, u, v0 + rv * dv, contrast, shape.texture_seed)
                    };
                    px.put(c, r, [base[0] * tx, base[1] * tx, base[2] * tx]);
                }
            }
            covered = covered.min(top);
        }
        if self.horizon_row < covered {
            self.floor_rows(view, dir, c, self.horizon_row, covered, px);
        }
        for (r, rgb) in self
            .row_sky
            .iter()
            .enumerate()
            .take(self.horizon_row.min(covered).min(r1))
            .skip(r0)
        {
            px.put(c, r, *rgb);
        }
    }
}

/// The first image row whose centre is below image height `y` (clamped to the image).
fn row_of(y: f64, height: usize) -> usize {
    ((y - 0.5).ceil().max(0.0) as usize).min(height)
}

/// The output buffer with the sensor-noise model.
struct Pixels<'a> {
    out: &'a mut [u8],
    stride: usize,
    width: usize,
    /// Noise amplitude / 255.
    noise: f32,
    seed: u64,
}

impl Pixels<'_> {
    /// Writes one pixel: adds noise, clips to [0, 255], rounds.
    #[inline(always)]
    fn put(&mut self, c: usize, r: usize, rgb: [f32; 3]) {
        let i = r * self.stride + c * 3;
        let mut v = rgb;
        if self.noise > 0.0 {
            let h = mix64(
                self.seed ^ ((r * self.width + c) as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            for (ch, x) in v.iter_mut().enumerate() {
                let a = ((h >> (16 * ch)) & 0xff) as f32;
                let b = ((h >> (16 * ch + 8)) & 0xff) as f32;
                *x += (a + b - 255.0) * self.noise;
            }
        }
        // Clamp, then round half up: the cast truncates, which is floor for x >= 0 (no
        // libm call on baseline x86-64).
        self.out[i] = (v[0].clamp(0.0, 255.0) + 0.5) as u8;
        self.out[i + 1] = (v[1].clamp(0.0, 255.0) + 0.5) as u8;
        self.out[i + 2] = (v[2].clamp(0.0, 255.0) + 0.5) as u8;
    }
}
