//! The diffuse illumination map D (Greene 1986, section 7, after Miller and Hoffman): the
//! world convolved with Lambert's cosine, indexed by the surface normal,
//!
//! ```text
//! D(n) = (1 / pi) * integral of L(w) max(0, n . w) dw
//! ```
//!
//! so that a world of constant radiance L gives D = L, and a Lambertian surface of albedo
//! `dc` reflects `dc * D(n)`.
//!
//! The world is a cube of any [`FaceTexels`] (a [`crate::world::CubeMap`], or the sampler's
//! pyramid base level, [`crate::filter::texels::Level`]); every sum here is over its stored
//! texels, each texel's radiance `L` at the direction `w` of its centre times its exact solid
//! angle `dW`, accumulated in `f64`. That sum, texel by texel, is the reference
//! ([`irradiance_brute`]).
//!
//! # The map
//!
//! A [`DiffuseMap`] holds three parts, and a lookup ([`DiffuseMap::eval`]) adds them:
//!
//! 1. **Sources**: the brightest blocks of [`LEAF`]^2 texels (a sun), taken out of the world
//!    and kept texel by texel, summed exactly at each lookup. A sun makes D kinked along its
//!    terminator, and no interpolated storage of a kink is within a fraction of a percent
//!    (on sunrise, storage alone errs by 12% without them). A block is a source if its
//!    energy is at least [`DiffuseOptions::source_fraction`] of the world's and its mean
//!    radiance [`DiffuseOptions::source_contrast`] times the world's mean, the brightest
//!    [`DiffuseOptions::max_sources`] at most. Blocks are grouped into clusters whose cones
//!    a lookup tests first: a cluster wholly on one side of the normal's horizon costs one
//!    3x3 product or nothing, and only near its terminator are blocks visited; a block across
//!    the horizon tests its four quarters the same way, and sums texel by texel only those
//!    across it too (a fifth less time a lookup on the studio, `diffuse_error --quick`).
//! 2. **Bands 0 and 1** of the rest of the world, exactly: `E / (4 pi) + M . n / (2 pi)` per
//!    channel, from its total `E = sum L dW` and first moment `M = sum L w dW`.
//! 3. **The smooth remainder**: D of the rest less bands 0 and 1, stored per face at
//!    [`DEFAULT_SIZE`]^2 normals (plus a border of two computed at the normals
//!    the face's plane continues to, not resampled from the neighbour) and read by
//!    Catmull-Rom ([`Reconstruction::Bicubic`]; bilinear's `h^2 D'' / 8` is 0.9% on the
//!    courtyard's dark floor at 32^2).
//!
//! # Methods
//!
//! [`DiffuseMethod`] chooses how the stored remainder is computed:
//!
//! - **Brute**: the reference sum at every stored normal (every texel for every normal).
//! - **Sh9**: nine spherical-harmonic coefficients convolved with the clamped cosine
//!   (Ramamoorthi and Hanrahan 2001): smooth, but band-limited, so it rings wherever D has
//!   detail, and errs most where irradiance is low.
//! - **Direct** (the default): exact first moments over a quadtree of texel blocks. For a
//!   block wholly above the horizon of `n`, `sum L max(0, n . w) dW = n . M_block` exactly;
//!   a block wholly below gives 0; only blocks straddling the horizon are refined, until the
//!   rigorous interval their sum lies in is narrower than their share of
//!   [`DiffuseOptions::tolerance`] times a lower bound of D(n) (from the first, coarse pass
//!   and the sources), or down to single texels. An accepted block's sum is estimated within
//!   its interval by taking it as a uniform disc.
//!
//! Half-cubes: only the stored texels are summed, so radiance below the horizon counts as
//! zero. TODO: follow the world's [`crate::world::BelowHorizon`] policy (a constant, or the
//! horizon extended) once shading reads it.
//!
//! # Measured
//!
//! `cargo run --release --example diffuse_error -- /work/shared/data/hdri/*.exr` (the six
//! 1024 x 512 HDRIs and the procedural sky, each baked bilinearly to 1024^2 faces, as the
//! sampler bakes its base level; lookups at the 64 x 32 lat-long grid of normals against
//! [`irradiance_brute_at`]; a shared 2-core machine): the default Direct map's largest
//! relative error of luminance is 0.05% to 0.08% on six of the seven worlds and 0.39% on the
//! studio (its dark floor, where the stored grid's interpolation error dominates: the
//! brute-force map with the same sources and storage errs by 0.375% there). Without sources
//! sunrise errs by 12.4% (its sun's kink); SH9 by 6.8% (sky) to 220% (sunrise), 6% to 42%
//! with the sources taken out. Direct's compute took 80 to 126 ms on two threads and 77 to
//! 113 ms on one (the least of five; the machine's load kept the second core busy), brute
//! force 60 to 80 s, SH9 0.26 to 0.39 s; a lookup 90 to 205 ns.

use std::f64::consts::{FRAC_1_PI, PI};
use std::ops::Range;
use std::time::Instant;

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

use crate::math::geom::CubeFace;
use crate::math::Rng;
use crate::projection::cube::face_uv_from_dir;
use crate::projection::equirect_dir;
use crate::world::cubemap::FaceTexels;
use crate::world::mip::plane_solid_angle;

/// Rec. 709 luminance weights of linear RGB, what the error figures and the refinement
/// budget are measured in.
pub const LUMINANCE: DVec3 = DVec3::new(0.2126, 0.7152, 0.0722);

/// Face edge of a stored map when nothing else is asked. Read by Catmull-Rom, 32^2 faces keep
/// the largest error on the measured worlds under 0.4% (studio, at its dark floor, where D
/// curves most for its value); `--size 24` reaches 0.80% there (courtyard 0.19%), `--size
/// 48` 0.17% (courtyard 0.075%) for about twice the compute (the example's options).
pub const DEFAULT_SIZE: usize = 32;

/// Edge, in texels, of the quadtree's leaf blocks (and of a source block): below it the
/// refinement sums texels one by one.
pub const LEAF: usize = 8;

/// How a [`DiffuseMap`]'s stored values are computed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize)]
pub enum DiffuseMethod {
    /// The reference sum over every texel, at every stored normal.
    Brute,
    /// Nine spherical-harmonic coefficients (bands 0 to 2) convolved with the clamped cosine.
    Sh9,
    /// Exact first moments over a quadtree, refined only across each normal's horizon.
    #[default]
    Direct,
}

impl DiffuseMethod {
    pub const ALL: [DiffuseMethod; 3] = [
        DiffuseMethod::Brute,
        DiffuseMethod::Sh9,
        DiffuseMethod::Direct,
    ];

    pub fn name(self) -> &'static str {
        match self {
            DiffuseMethod::Brute => "brute",
            DiffuseMethod::Sh9 => "sh9",
            DiffuseMethod::Direct => "direct",
        }
    }
}

/// How a lookup reconstructs D between the stored normals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Deserialize)]
pub enum Reconstruction {
    /// The 2 x 2 stored values around the normal.
    Bilinear,
    /// Catmull-Rom over the 4 x 4 stored values around the normal: exact for quadratics
    /// in face coordinates, so D's curvature near its minima costs far less than bilinear's
    /// `h^2 D'' / 8` (courtyard at 32^2: 0.12% against 0.89% max error).
    #[default]
    Bicubic,
}

/// Everything that decides a [`DiffuseMap`]; the defaults are the measured choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffuseOptions {
    pub method: DiffuseMethod,
    /// Face edge of the stored cube.
    pub size: usize,
    pub reconstruction: Reconstruction,
    /// Most [`LEAF`]^2 blocks taken out as exact sources (0: none; the stored cube holds all
    /// of D).
    pub max_sources: usize,
    /// A block is a source only if its luminance energy `sum L dW` is at least this fraction
    /// of the whole world's ...
    pub source_fraction: f64,
    /// ... and its mean radiance at least this many times the world's mean, so that a world
    /// without a compact bright spot (or a small cube, whose blocks are large) keeps none.
    pub source_contrast: f64,
    /// Direct only: the budget of the refinement, relative to a lower bound of D's
    /// luminance at each stored normal: a straddling block is accepted when the interval its
    /// sum lies in is at most `2 tolerance D_low(n) sin(radius) / pi` wide, so that the
    /// blocks across a horizon (their radii summing to about pi) stay within
    /// `tolerance D_low(n)` even if every estimate sat at an end of its interval. They do
    /// not: at the stored normals Direct errs by about a tenth of `tolerance`. Through the
    /// lookups (the example's `--tolerance`): 1e-2 gives studio 0.39% and courtyard 0.080%,
    /// 3e-3 0.38% and 0.068% (storage dominates), 3e-2 0.63% and 0.26%.
    pub tolerance: f64,
}

impl Default for DiffuseOptions {
    fn default() -> Self {
        DiffuseOptions {
            method: DiffuseMethod::Direct,
            size: DEFAULT_SIZE,
            reconstruction: Reconstruction::Bicubic,
            max_sources: 64,
            source_fraction: 1e-3,
            source_contrast: 20.0,
            tolerance: 1e-2,
        }
    }
}

/// D of one world: a small cube of its smooth remainder, that remainder's exact bands 0 and
/// 1, and exact sources (see the module docs).
#[derive(Clone, Debug)]
pub struct DiffuseMap {
    method: DiffuseMethod,
    /// D of the world less its sources, less that remainder's bands 0 and 1 (`linear`), per
    /// face `size x size` and a border.
    smooth: Stored,
    /// The remainder's bands 0 and 1, exact: `D01(n) = E / (4 pi) + M n / (2 pi)`, stored as
    /// `(E / (4 pi), M / (2 pi))`.
    linear: (DVec3, DMat3),
    sources: Sources,
}

impl DiffuseMap {
    /// The map of `world` by `method` with `size`^2 faces and the default sources and
    /// tolerance (see [`DiffuseOptions`]).
    pub fn compute<T: FaceTexels + Sync>(
        world: &T,
        method: DiffuseMethod,
        size: usize,
    ) -> DiffuseMap {
        DiffuseMap::compute_with(
            world,
            &DiffuseOptions {
                method,
                size,
                ..DiffuseOptions::default()
            },
        )
    }

    /// The map of `world` under `opts`.
    pub fn compute_with<T: FaceTexels + Sync>(world: &T, opts: &DiffuseOptions) -> DiffuseMap {
        let size = opts.size.max(1);
        let grid = FaceGrid::new(world.size());
        let mut leaves = build_leaves(world, &grid);
        let total = leaves.total_luminance();
        let sources = take_sources(world, &grid, &mut leaves, opts, total);
        let linear = leaves.linear();
        let normals = Stored::normals(size);
        let sums: Vec<DVec3> = match opts.method {
            DiffuseMethod::Brute => brute_sums(world, &grid, &normals, Some(&leaves.is_source)),
            DiffuseMethod::Sh9 => {
                let sh = Sh9::project(world, &grid, &leaves.is_source);
                normals.par_iter().map(|&n| sh.irradiance(n)).collect()
            }
            DiffuseMethod::Direct => {
                let tree = Tree::build(leaves, &grid);
                let direct = Direct {
                    world,
                    grid: &grid,
                    tree: &tree,
                    tolerance: opts.tolerance,
                    floor: FLOOR * total,
                    clip: ClipTable::new(),
                };
                normals
                    .par_iter()
                    .map(|&n| direct.sum(n, sources.sum(n)))
                    .collect()
            }
        };
        // Stored: the remainder's D less its exact bands 0 and 1, which the lookup adds back.
        let texels = sums
            .iter()
            .zip(&normals)
            .map(|(t, n)| (*t * FRAC_1_PI - (linear.0 + linear.1 * *n)).as_vec3())
            .collect();
        DiffuseMap {
            method: opts.method,
            smooth: Stored {
                size,
                stride: size + 2 * STORED_BORDER,
                reconstruction: opts.reconstruction,
                texels,
            },
            linear,
            sources,
        }
    }

    /// D at normal `n`: the stored remainder read on `n`'s face (its border holds the
    /// neighbouring faces' D, so faces meet within the interpolation's error), plus the exact
    /// bands 0 and 1, plus the sources summed exactly; never negative. `n` need not be unit;
    /// a zero or non-finite `n` reads D(+Y), so the answer is finite for every input.
    pub fn eval(&self, n: DVec3) -> Vec3 {
        let n = unit_or_up(n);
        let smooth = match self.smooth.reconstruction {
            Reconstruction::Bicubic => self.smooth.bicubic(n),
            Reconstruction::Bilinear => self.smooth.bilinear(n),
        };
        let mut d = self.linear.0 + self.linear.1 * n;
        if !self.sources.clusters.is_empty() {
            d += self.sources.sum(n) * FRAC_1_PI;
        }
        (smooth + d.as_vec3()).max(Vec3::ZERO)
    }

    pub fn method(&self) -> DiffuseMethod {
        self.method
    }

    /// Face edge of the stored cube.
    pub fn size(&self) -> usize {
        self.smooth.size
    }

    /// How many sources were taken out of the world.
    pub fn sources(&self) -> SourceCounts {
        SourceCounts {
            clusters: self.sources.clusters.len(),
            blocks: self.sources.blocks.len(),
            texels: self.sources.texels.len(),
        }
    }

    /// Bytes held: the padded cube and the sources.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(self.smooth.texels.as_slice())
            + self.sources.texels.bytes()
            + std::mem::size_of_val(self.sources.blocks.as_slice())
            + std::mem::size_of_val(self.sources.clusters.as_slice())
    }
}

/// The sources a map holds: clusters (what a lookup tests first), blocks and texels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SourceCounts {
    pub clusters: usize,
    pub blocks: usize,
    pub texels: usize,
}

/// The reference: `(1 / pi) sum L max(0, n . w) dW` over every stored texel of `world`
/// (texel centres' directions, exact solid angles). `n` is normalised; a zero or non-finite
/// `n` reads +Y.
pub fn irradiance_brute<T: FaceTexels + Sync>(world: &T, n: DVec3) -> Vec3 {
    irradiance_brute_at(world, &[n])[0]
}

/// [`irradiance_brute`] at many normals, sharing each texel row between them.
pub fn irradiance_brute_at<T: FaceTexels + Sync>(world: &T, normals: &[DVec3]) -> Vec<Vec3> {
    let grid = FaceGrid::new(world.size());
    let normals: Vec<DVec3> = normals.iter().map(|&n| unit_or_up(n)).collect();
    brute_sums(world, &grid, &normals, None)
        .into_iter()
        .map(|t| (t * FRAC_1_PI).as_vec3())
        .collect()
}

/// Irradiance luminance below which relative error is not asked for, as a fraction of the
/// world's whole energy: Direct's budget never falls below `tolerance * FLOOR * sum L dW`,
/// so a normal facing a black hemisphere does not refine every block to its texels.
const FLOOR: f64 = 1e-6;

/// `n` made unit; zero or non-finite normals become +Y. The largest component is divided
/// out first, so huge and tiny finite vectors normalise too.
fn unit_or_up(n: DVec3) -> DVec3 {
    let s = n.abs().max_element();
    if !(s.is_finite() && s > 0.0) {
        return DVec3::Y;
    }
    (n / s).try_normalize().unwrap_or(DVec3::Y)
}

/// Texels of border around each stored face, computed exactly (at the directions the face's
/// plane continues to) rather than resampled from the neighbouring face, so that the
/// bicubic read's 4 x 4 taps never leave the face's own grid.
const STORED_BORDER: usize = 2;

/// D's smooth part stored per face on the face's texel grid, `size` texels and a border of
/// [`STORED_BORDER`] on each side, `f32` RGB.
#[derive(Clone, Debug)]
struct Stored {
    size: usize,
    stride: usize,
    reconstruction: Reconstruction,
    /// Face by face (in [`CubeFace::ALL`] order), row by row, border included.
    texels: Vec<Vec3>,
}

impl Stored {
    /// The directions of the stored texels' centres, in storage order.
    fn normals(size: usize) -> Vec<DVec3> {
        let stride = size + 2 * STORED_BORDER;
        let c = |i: usize| (2.0 * (i as f64 - STORED_BORDER as f64) + 1.0) / size as f64 - 1.0;
        let mut out = Vec::with_capacity(6 * stride * stride);
        for face in CubeFace::ALL {
            for y in 0..stride {
                for x in 0..stride {
                    out.push(
                        (face.normal() + face.right() * c(x) + face.down() * c(y)).normalize(),
                    );
                }
            }
        }
        out
    }

    /// Catmull-Rom interpolation of the 4 x 4 texels around `n`'s point on its face.
    #[inline]
    fn bicubic(&self, n: DVec3) -> Vec3 {
        let p = face_uv_from_dir(n);
        let (x, y) = (
            p.uv.x * self.size as f64 - 0.5,
            p.uv.y * self.size as f64 - 0.5,
        );
        let (x0, y0) = (x.floor(), y.floor());
        let (wx, wy) = (catmull_rom((x - x0) as f32), catmull_rom((y - y0) as f32));
        // Tap (x0 - 1, y0 - 1) in the padded face; uv in [0, 1] keeps every tap in it.
        let max = (self.stride - 4) as isize;
        let ix = (x0 as isize - 1 + STORED_BORDER as isize).clamp(0, max) as usize;
        let iy = (y0 as isize - 1 + STORED_BORDER as isize).clamp(0, max) as usize;
        let base = p.face.index() * self.stride * self.stride + iy * self.stride + ix;
        let mut sum = Vec3::ZERO;
        for (j, wy) in wy.iter().enumerate() {
            let row = &self.texels[base + j * self.stride..base + j * self.stride + 4];
            let r = row[0] * wx[0] + row[1] * wx[1] + row[2] * wx[2] + row[3] * wx[3];
            sum += r * *wy;
        }
        sum
    }

    /// Bilinear interpolation of the 2 x 2 texels around `n`'s point.
    #[inline]
    fn bilinear(&self, n: DVec3) -> Vec3 {
        let p = face_uv_from_dir(n);
        let (x, y) = (
            p.uv.x * self.size as f64 - 0.5,
            p.uv.y * self.size as f64 - 0.5,
        );
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let max = (self.stride - 2) as isize;
        let ix = (x0 as isize + STORED_BORDER as isize).clamp(0, max) as usize;
        let iy = (y0 as isize + STORED_BORDER as isize).clamp(0, max) as usize;
        let base = p.face.index() * self.stride * self.stride + iy * self.stride + ix;
        let t = &self.texels;
        let top = t[base] * (1.0 - fx) + t[base + 1] * fx;
        let bottom = t[base + self.stride] * (1.0 - fx) + t[base + self.stride + 1] * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// The four Catmull-Rom weights of taps -1, 0, 1, 2 at fraction `t` past tap 0.
#[inline]
fn catmull_rom(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The geometry every face shares: face coordinates of texel centres, and each texel's exact
/// solid angle `dW` and `dW / r` (r = |(a, b, 1)|, so that `w dW = (dW / r) (a, b, 1)` in the
/// face's axes), stored for one quadrant (faces are symmetric under a -> -a, b -> -b).
struct FaceGrid {
    n: usize,
    /// Face coordinate (a or b, in [-1, 1]) of texel centre i: (2 i + 1) / n - 1.
    coord: Vec<f64>,
    /// Quadrant edge: ceil(n / 2).
    half: usize,
    /// Solid angle of quadrant texel (x, y), `half x half`.
    omega: Vec<f64>,
    /// `omega / r` of the texel's centre.
    weight: Vec<f64>,
}

impl FaceGrid {
    fn new(n: usize) -> FaceGrid {
        let half = n.div_ceil(2);
        let corner = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
        let coord: Vec<f64> = (0..n)
            .map(|i| (2 * i + 1) as f64 / n as f64 - 1.0)
            .collect();
        // The solid-angle function at the quadrant's corners, as `world::mip::plane_solid_angle`
        // writes it; a texel's solid angle is its corners' second difference.
        let f = |a: f64, b: f64| (a * b / (1.0 + a * a + b * b).sqrt()).atan();
        let k = half + 1;
        // f is symmetric in a and b: each pair of corners (i, j), (j, i) is evaluated once.
        let lower: Vec<f64> = (0..k)
            .into_par_iter()
            .flat_map_iter(|j| (0..=j).map(move |i| f(corner(i), corner(j))))
            .collect();
        let corners: Vec<f64> = (0..k * k)
            .map(|t| {
                let (i, j) = (t % k, t / k);
                let (i, j) = (i.min(j), i.max(j));
                lower[j * (j + 1) / 2 + i]
            })
            .collect();
        let c = |i: usize, j: usize| corners[j * k + i];
        let omega: Vec<f64> = (0..half * half)
            .into_par_iter()
            .map(|i| {
                let (x, y) = (i % half, i / half);
                c(x + 1, y + 1) - c(x, y + 1) - c(x + 1, y) + c(x, y)
            })
            .collect();
        let weight: Vec<f64> = omega
            .par_iter()
            .enumerate()
            .map(|(i, o)| {
                let (a, b) = (coord[i % half], coord[i / half]);
                o / (1.0 + a * a + b * b).sqrt()
            })
            .collect();
        FaceGrid {
            n,
            coord,
            half,
            omega,
            weight,
        }
    }

    /// The quadrant index of texel column (or row) i.
    #[inline]
    fn mirror(&self, i: usize) -> usize {
        i.min(self.n - 1 - i)
    }

    /// The quadrant rows of solid angles and weights that row y reads (index by
    /// [`FaceGrid::mirror`] of x).
    #[inline]
    fn rows(&self, y: usize) -> (&[f64], &[f64]) {
        let r = self.mirror(y) * self.half;
        (
            &self.omega[r..r + self.half],
            &self.weight[r..r + self.half],
        )
    }

    /// Unit direction of texel centre (x, y) of `face`.
    fn dir(&self, face: CubeFace, x: usize, y: usize) -> DVec3 {
        (face.normal() + face.right() * self.coord[x] + face.down() * self.coord[y]).normalize()
    }
}

/// Sums of one block of texels: `e = sum L dW` per channel and the first moments as a matrix
/// `m` whose rows are the channels' `sum L w dW`, so that `m * n` is the block's
/// `sum L (n . w) dW` per channel; the same in luminance (`m_lum . n`, `e_lum`). A cone
/// (unit axis, sine and cosine of the half-angle) holds every texel of the block.
#[derive(Clone, Copy, Debug)]
struct Node {
    m: DMat3,
    e: DVec3,
    m_lum: DVec3,
    e_lum: f64,
    axis: DVec3,
    sin: f64,
    cos: f64,
}

/// Where a block lies against the horizon of a normal.
enum Side {
    Above,
    Below,
    /// Straddling, with `n . axis`.
    Across(f64),
}

impl Node {
    /// No texels (glam's `DMat3::default()` is the identity, so this is written out).
    const EMPTY: Node = Node {
        m: DMat3::ZERO,
        e: DVec3::ZERO,
        m_lum: DVec3::ZERO,
        e_lum: 0.0,
        axis: DVec3::Y,
        sin: 0.0,
        cos: 1.0,
    };

    /// A block of sums `m`, `e` in the cone `(axis, sin, cos)`.
    fn new(m: DMat3, e: DVec3, (axis, sin, cos): (DVec3, f64, f64)) -> Node {
        Node {
            m,
            e,
            m_lum: m.transpose() * LUMINANCE,
            e_lum: LUMINANCE.dot(e),
            axis,
            sin,
            cos,
        }
    }

    /// The same block with no radiance.
    fn emptied(self) -> Node {
        Node {
            m: DMat3::ZERO,
            e: DVec3::ZERO,
            m_lum: DVec3::ZERO,
            e_lum: 0.0,
            ..self
        }
    }

    #[inline]
    fn side(&self, n: DVec3) -> Side {
        let t = n.dot(self.axis);
        if t >= self.sin {
            Side::Above
        } else if t <= -self.sin {
            Side::Below
        } else {
            Side::Across(t)
        }
    }

    /// The range of `n . w` over the cone, for `t = n . axis`, and the sine of the angle
    /// between `n` and the axis.
    #[inline]
    fn dot_range(&self, t: f64) -> (f64, f64, f64) {
        let s_alpha = (1.0 - t * t).max(0.0).sqrt();
        let lo = if t <= -self.cos {
            -1.0
        } else {
            t * self.cos - s_alpha * self.sin
        };
        let hi = if t >= self.cos {
            1.0
        } else {
            t * self.cos + s_alpha * self.sin
        };
        (lo, hi, s_alpha)
    }
}

/// Where a straddling block's `sum L max(0, n . w) dW` lies, given its linear part
/// `lin = n . M`, its `E` and the range `[lo, hi]` of `n . w` over its cone: in
/// `[max(0, lin), min(lin + E max(0, -lo), E max(0, hi))]`, rigorously.
#[inline]
fn clip_interval(lin: f64, e: f64, lo: f64, hi: f64) -> (f64, f64) {
    let low = lin.max(0.0);
    (
        low,
        (lin + e * (-lo).max(0.0)).min(e * hi.max(0.0)).max(low),
    )
}

/// Radius of the uniform disc standing for a straddling block, as a fraction of its cone's
/// half-angle. A square's second moment would give sqrt(2/3) = 0.82 of its half-diagonal,
/// but blocks away from a face's centre are skewed quadrilaterals, narrower than the cone
/// through their farthest corner; on the measured worlds the estimates' bias changes sign
/// between 0.65 and 0.75 (Direct's error at the stored normals, tolerance 1e-2: studio
/// +0.11% at 0.82, +0.04% at 0.65; courtyard -0.05% at 0.65, +0.05% at 0.7), so 0.7.
const DISC_RADIUS: f64 = 0.7;

/// `E[max(0, -(u + x))]` for x distributed as the projection of a uniform unit disc onto a
/// line (the semicircle law): the part of a disc's linear function that clipping at zero
/// removes, per unit of spread. 0 for u >= 1, -u for u <= -1.
fn clip_mean(u: f64) -> f64 {
    if u >= 1.0 {
        return 0.0;
    }
    if u <= -1.0 {
        return -u;
    }
    // By symmetry the integral over x > u of (x - u) (2 / pi) sqrt(1 - x^2).
    let s = (1.0 - u * u).sqrt();
    (2.0 / PI) * (s * s * s / 3.0 - u * (u.acos() - u * s) / 2.0)
}

/// [`clip_mean`] tabulated over [-1, 1] and read linearly (the traversal reads it for
/// every accepted block and channel; the table is within 2e-5 of it, far inside what the
/// disc model itself is off by).
struct ClipTable(Vec<f64>);

impl ClipTable {
    const STEPS: usize = 256;

    fn new() -> ClipTable {
        ClipTable(
            (0..=Self::STEPS)
                .map(|i| clip_mean(-1.0 + 2.0 * i as f64 / Self::STEPS as f64))
                .collect(),
        )
    }

    #[inline]
    fn get(&self, u: f64) -> f64 {
        if u >= 1.0 {
            return 0.0;
        }
        if u <= -1.0 {
            return -u;
        }
        let x = (u + 1.0) * 0.5 * Self::STEPS as f64;
        let i = (x as usize).min(Self::STEPS - 1);
        let f = x - i as f64;
        self.0[i] + (self.0[i + 1] - self.0[i]) * f
    }

    /// A straddling block's estimated `sum L max(0, n . w) dW` per channel, given `n . w`'s
    /// range `[lo, hi]` over its cone and `lum`, the luminance of its linear part: the block
    /// taken as a uniform disc of the cone's spread across the horizon, the clipped fraction
    /// found from luminance and applied to each channel, and each kept inside its rigorous
    /// interval ([`clip_interval`]).
    #[inline]
    fn estimate(
        &self,
        node: &Node,
        n: DVec3,
        (lo, hi, s_alpha): (f64, f64, f64),
        lum: f64,
    ) -> DVec3 {
        let lin = node.m * n;
        let spread = DISC_RADIUS * node.sin * s_alpha;
        let clipped = if node.e_lum > 0.0 && spread > 0.0 {
            spread * self.get(lum / (node.e_lum * spread))
        } else {
            (-lo).max(0.0)
        };
        let low = lin.max(DVec3::ZERO);
        let high = (lin + node.e * (-lo).max(0.0))
            .min(node.e * hi.max(0.0))
            .max(low);
        (lin + node.e * clipped).clamp(low, high)
    }
}

/// The quadtree's leaves (blocks of [`LEAF`]^2 texels, fewer at the edges of faces whose
/// edge is no multiple of it), and which of them were taken out as sources.
struct Leaves {
    /// Blocks per face side.
    g: usize,
    /// Indexed face * g * g + by * g + bx.
    nodes: Vec<Node>,
    is_source: Vec<bool>,
}

impl Leaves {
    fn total_luminance(&self) -> f64 {
        self.nodes.iter().map(|l| l.e_lum).sum()
    }

    /// Bands 0 and 1 of D of what the leaves hold, exactly: with `E = sum L dW` and
    /// `M = sum L w dW`, the world's projection on them is `L(w) = E / (4 pi) + (3 / (4 pi))
    /// M . w`, whose D is `E / (4 pi) + (2 / 3) (3 / (4 pi)) M . n`; returned as
    /// `(E / (4 pi), M / (2 pi))`.
    fn linear(&self) -> (DVec3, DMat3) {
        let e: DVec3 = self.nodes.iter().map(|l| l.e).sum();
        let m = self.nodes.iter().fold(DMat3::ZERO, |a, l| a + l.m);
        (e / (4.0 * PI), m * (0.5 * FRAC_1_PI))
    }
}

/// The cone of the block of texels `[x0, x1) x [y0, y1)` of `face` of a cube of edge `n`:
/// centred on the block's middle, through its farthest corner. The block is a convex
/// spherical quadrilateral (a gnomonic image of a rectangle), so a cap of under 90 degrees
/// through its corners holds all of it.
fn block_cone(face: CubeFace, n: usize, x: Range<usize>, y: Range<usize>) -> (DVec3, f64, f64) {
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let (a0, a1, b0, b1) = (c(x.start), c(x.end), c(y.start), c(y.end));
    let dir = |a: f64, b: f64| (face.normal() + face.right() * a + face.down() * b).normalize();
    let axis = dir(0.5 * (a0 + a1), 0.5 * (b0 + b1));
    let cos = [dir(a0, b0), dir(a1, b0), dir(a0, b1), dir(a1, b1)]
        .iter()
        .map(|d| axis.dot(*d))
        .fold(1.0f64, f64::min);
    // A hair wider than the corners, against rounding.
    let cos = (cos - 1e-12).clamp(-1.0, 1.0);
    (axis, (1.0 - cos * cos).sqrt(), cos)
}

/// The leaf blocks' sums, from every stored texel (in parallel over rows of blocks).
fn build_leaves<T: FaceTexels + Sync>(world: &T, grid: &FaceGrid) -> Leaves {
    let n = grid.n;
    let g = n.div_ceil(LEAF);
    let mut nodes = vec![Node::EMPTY; 6 * g * g];
    nodes
        .par_chunks_mut(g.max(1))
        .enumerate()
        .for_each(|(row, out)| {
            let face = CubeFace::from_index(row / g);
            let by = row % g;
            let ys = by * LEAF..((by + 1) * LEAF).min(n);
            // Per block: sum L dW, and in the face's axes sum L (dW / r) times a, b and 1.
            let mut acc = vec![[DVec3::ZERO; 4]; g];
            // Row y's dW, dW / r and a dW / r, column by column.
            let mut weights = vec![[0.0f64; 3]; n];
            for y in ys.start..ys.end.min(world.rows(face)) {
                let (omega, weight) = grid.rows(y);
                for (x, w) in weights.iter_mut().enumerate() {
                    let q = grid.mirror(x);
                    *w = [omega[q], weight[q], weight[q] * grid.coord[x]];
                }
                for (bx, (a, ws)) in acc.iter_mut().zip(weights.chunks(LEAF)).enumerate() {
                    let (mut e, mut s, mut sa) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
                    for (x, w) in (bx * LEAF..).zip(ws) {
                        let l = world.stored(face, x, y).as_dvec3();
                        e += l * w[0];
                        s += l * w[1];
                        sa += l * w[2];
                    }
                    a[0] += e;
                    a[1] += sa;
                    a[2] += s * grid.coord[y];
                    a[3] += s;
                }
            }
            for (bx, (node, a)) in out.iter_mut().zip(&acc).enumerate() {
                let cone = block_cone(face, n, bx * LEAF..((bx + 1) * LEAF).min(n), ys.clone());
                *node = Node::new(moments(face, a[1], a[2], a[3]), a[0], cone);
            }
        });
    Leaves {
        g,
        is_source: vec![false; nodes.len()],
        nodes,
    }
}

/// The moment matrix of per-channel sums along a face's right (`a`), down (`b`) and normal
/// (`c`) axes: row k is channel k's moment in world axes.
fn moments(face: CubeFace, a: DVec3, b: DVec3, c: DVec3) -> DMat3 {
    let (r, d, nrm) = (face.right(), face.down(), face.normal());
    DMat3::from_cols(
        a * r.x + b * d.x + c * nrm.x,
        a * r.y + b * d.y + c * nrm.y,
        a * r.z + b * d.z + c * nrm.z,
    )
}

/// The sources' texels, a block's run padded with empty texels to a multiple of [`LANES`]:
/// directions and energies (radiance times solid angle) in single precision, laid out by
/// component so that a block's clamped-cosine sum runs [`LANES`] texels at a time.
#[derive(Clone, Debug, Default)]
struct SourceTexels {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    r: Vec<f32>,
    g: Vec<f32>,
    b: Vec<f32>,
}

/// Texels a source sum takes at once.
const LANES: usize = 8;

impl SourceTexels {
    fn len(&self) -> usize {
        self.x.len()
    }

    fn bytes(&self) -> usize {
        6 * std::mem::size_of_val(self.x.as_slice())
    }

    fn push(&mut self, dir: DVec3, e: DVec3) {
        let (d, e) = (dir.as_vec3(), e.as_vec3());
        self.x.push(d.x);
        self.y.push(d.y);
        self.z.push(d.z);
        self.r.push(e.x);
        self.g.push(e.y);
        self.b.push(e.z);
    }

    /// Ends a block's run: empty texels up to a multiple of [`LANES`].
    fn pad(&mut self) {
        while !self.len().is_multiple_of(LANES) {
            self.push(DVec3::ZERO, DVec3::ZERO);
        }
    }

    /// `sum e max(0, n . dir)` over texels `range` (a padded run), per channel.
    #[inline]
    fn sum(&self, range: (u32, u32), n: DVec3) -> DVec3 {
        let (lo, hi) = (range.0 as usize, range.1 as usize);
        let n = n.as_vec3();
        let (mut ar, mut ag, mut ab) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        fn run(v: &[f32], lo: usize, hi: usize) -> std::slice::ChunksExact<'_, f32> {
            v[lo..hi].chunks_exact(LANES)
        }
        let dirs = run(&self.x, lo, hi)
            .zip(run(&self.y, lo, hi))
            .zip(run(&self.z, lo, hi));
        let energy = run(&self.r, lo, hi)
            .zip(run(&self.g, lo, hi))
            .zip(run(&self.b, lo, hi));
        for (((x, y), z), ((r, g), b)) in dirs.zip(energy) {
            for l in 0..LANES {
                let c = (n.x * x[l] + n.y * y[l] + n.z * z[l]).max(0.0);
                ar[l] += c * r[l];
                ag[l] += c * g[l];
                ab[l] += c * b[l];
            }
        }
        let total = |a: [f32; LANES]| a.iter().map(|&v| v as f64).sum::<f64>();
        DVec3::new(total(ar), total(ag), total(ab))
    }
}

/// A source block: its sums and cone, and its quarters ([`Sources::quarters`]).
#[derive(Clone, Copy, Debug)]
struct SourceBlock {
    node: Node,
    quarters: (u32, u32),
}

/// A quarter of a source block ([`LEAF`] / 2 texels a side): its first moment `m` (so that
/// `m n` is its texels' `sum e (n . w)`), its cone, and its texels. A block across a normal's
/// horizon tests its quarters, and sums texel by texel only those across it too.
#[derive(Clone, Copy, Debug)]
struct Quarter {
    m: DMat3,
    axis: DVec3,
    sin: f64,
    texels: (u32, u32),
}

/// Source blocks near each other, tested as one against a normal's horizon.
#[derive(Clone, Copy, Debug)]
struct Cluster {
    m: DMat3,
    axis: DVec3,
    sin: f64,
    blocks: (u32, u32),
}

/// The exact sources: bright blocks, stored texel by texel.
#[derive(Clone, Debug, Default)]
struct Sources {
    clusters: Vec<Cluster>,
    blocks: Vec<SourceBlock>,
    quarters: Vec<Quarter>,
    texels: SourceTexels,
}

/// Source blocks whose axes lie within this angle (radians) of a cluster's first block join
/// that cluster.
const CLUSTER_RADIUS: f64 = 0.05;

impl Sources {
    /// `sum L max(0, n . w) dW` over the sources, per channel (exactly what the reference
    /// sums over their texels).
    fn sum(&self, n: DVec3) -> DVec3 {
        let mut t = DVec3::ZERO;
        for c in &self.clusters {
            let d = n.dot(c.axis);
            if d >= c.sin {
                t += c.m * n;
            } else if d > -c.sin {
                for b in &self.blocks[c.blocks.0 as usize..c.blocks.1 as usize] {
                    match b.node.side(n) {
                        Side::Above => t += b.node.m * n,
                        Side::Below => {}
                        Side::Across(_) => {
                            let (lo, hi) = (b.quarters.0 as usize, b.quarters.1 as usize);
                            for q in &self.quarters[lo..hi] {
                                let d = n.dot(q.axis);
                                if d >= q.sin {
                                    t += q.m * n;
                                } else if d > -q.sin {
                                    t += self.texels.sum(q.texels, n);
                                }
                            }
                        }
                    }
                }
            }
        }
        t
    }
}

/// Takes the sources out of `leaves` (their sums become zero there and `is_source` marks
/// them) and stores them.
fn take_sources<T: FaceTexels>(
    world: &T,
    grid: &FaceGrid,
    leaves: &mut Leaves,
    opts: &DiffuseOptions,
    total: f64,
) -> Sources {
    let threshold = opts.source_fraction * total;
    let mean = total / (4.0 * PI);
    let (n, g) = (grid.n, leaves.g);
    let solid_angle = |i: usize| {
        let (by, bx) = ((i % (g * g)) / g, i % g);
        let c = |k: usize| 2.0 * (k * LEAF).min(n) as f64 / n as f64 - 1.0;
        plane_solid_angle(c(bx), c(by), c(bx + 1), c(by + 1))
    };
    let mut picked: Vec<(usize, f64)> = leaves
        .nodes
        .iter()
        .enumerate()
        .map(|(i, l)| (i, l.e_lum))
        .filter(|&(i, e)| {
            e > 0.0 && e >= threshold && e >= opts.source_contrast * mean * solid_angle(i)
        })
        .collect();
    picked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    picked.truncate(opts.max_sources);

    // Cluster greedily, brightest first; then store the blocks cluster by cluster.
    let mut groups: Vec<(DVec3, Vec<usize>)> = Vec::new();
    for &(i, _) in &picked {
        let axis = leaves.nodes[i].axis;
        match groups
            .iter_mut()
            .find(|(a, _)| a.dot(axis) >= CLUSTER_RADIUS.cos())
        {
            Some((_, members)) => members.push(i),
            None => groups.push((axis, vec![i])),
        }
    }
    let mut sources = Sources::default();
    for (axis, members) in groups {
        let first = sources.blocks.len() as u32;
        let mut m = DMat3::ZERO;
        let mut reach = 0.0f64;
        for i in members {
            let node = leaves.nodes[i];
            let face = CubeFace::from_index(i / (g * g));
            let (by, bx) = ((i % (g * g)) / g, i % g);
            let q0 = sources.quarters.len() as u32;
            let half = LEAF / 2;
            for (qy, qx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                let ys = by * LEAF + qy * half
                    ..(by * LEAF + (qy + 1) * half).min(n).min(world.rows(face));
                let xs = bx * LEAF + qx * half..(bx * LEAF + (qx + 1) * half).min(n);
                if ys.is_empty() || xs.is_empty() {
                    continue;
                }
                let t0 = sources.texels.len() as u32;
                let mut cols = [DVec3::ZERO; 3];
                for y in ys.clone() {
                    let (omega, _) = grid.rows(y);
                    for x in xs.clone() {
                        let e = world.stored(face, x, y).as_dvec3() * omega[grid.mirror(x)];
                        let w = grid.dir(face, x, y);
                        sources.texels.push(w, e);
                        cols[0] += e * w.x;
                        cols[1] += e * w.y;
                        cols[2] += e * w.z;
                    }
                }
                sources.texels.pad();
                let (axis, sin, _) = block_cone(face, n, xs, ys);
                sources.quarters.push(Quarter {
                    m: DMat3::from_cols(cols[0], cols[1], cols[2]),
                    axis,
                    sin,
                    texels: (t0, sources.texels.len() as u32),
                });
            }
            sources.blocks.push(SourceBlock {
                node,
                quarters: (q0, sources.quarters.len() as u32),
            });
            m += node.m;
            reach = reach.max(axis.dot(node.axis).clamp(-1.0, 1.0).acos() + node.cos.acos());
            leaves.nodes[i] = node.emptied();
            leaves.is_source[i] = true;
        }
        sources.clusters.push(Cluster {
            m,
            axis,
            // A cluster reaching past 90 degrees is never wholly on one side.
            sin: if reach < std::f64::consts::FRAC_PI_2 {
                reach.sin()
            } else {
                2.0
            },
            blocks: (first, sources.blocks.len() as u32),
        });
    }
    sources
}

/// One level of the quadtree.
struct TreeLevel {
    /// Blocks per face side.
    g: usize,
    /// Indexed face * g * g + by * g + bx.
    nodes: Vec<Node>,
}

/// The quadtree of block sums: level 0 the leaves, each level above merging 2 x 2 blocks,
/// up to whole faces.
struct Tree {
    levels: Vec<TreeLevel>,
    /// The level a traversal starts from: the coarsest with at least 4 x 4 blocks a face
    /// (blocks of under 45 degrees, whose sums give a useful first lower bound of D).
    start: usize,
}

impl Tree {
    fn build(leaves: Leaves, grid: &FaceGrid) -> Tree {
        let n = grid.n;
        let mut levels = vec![TreeLevel {
            g: leaves.g,
            nodes: leaves.nodes,
        }];
        let mut span = LEAF;
        while levels.last().is_some_and(|l| l.g > 1) {
            let below = levels.last().expect("non-empty");
            let g = below.g.div_ceil(2);
            span *= 2;
            let nodes: Vec<Node> = (0..6 * g * g)
                .into_par_iter()
                .map(|i| {
                    let face = CubeFace::from_index(i / (g * g));
                    let (by, bx) = ((i % (g * g)) / g, i % g);
                    let (mut m, mut e) = (DMat3::ZERO, DVec3::ZERO);
                    for (cx, cy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (x, y) = (2 * bx + cx, 2 * by + cy);
                        if x < below.g && y < below.g {
                            let c =
                                &below.nodes[face.index() * below.g * below.g + y * below.g + x];
                            m += c.m;
                            e += c.e;
                        }
                    }
                    let xs = bx * span..((bx + 1) * span).min(n);
                    let ys = by * span..((by + 1) * span).min(n);
                    Node::new(m, e, block_cone(face, n, xs, ys))
                })
                .collect();
            levels.push(TreeLevel { g, nodes });
        }
        let start = levels.iter().rposition(|l| l.g >= 4).unwrap_or(0);
        Tree { levels, start }
    }
}

/// Direct's traversal for one world.
struct Direct<'a, T> {
    world: &'a T,
    grid: &'a FaceGrid,
    tree: &'a Tree,
    tolerance: f64,
    /// Luminance below which the budget stops shrinking.
    floor: f64,
    clip: ClipTable,
}

impl<T: FaceTexels> Direct<'_, T> {
    /// `sum L max(0, n . w) dW` per channel over the world less its sources, for unit `n`;
    /// `sources` is the sources' part, which counts towards D's lower bound.
    fn sum(&self, n: DVec3, sources: DVec3) -> DVec3 {
        let start = &self.tree.levels[self.tree.start];
        let mut exact = DVec3::ZERO;
        let mut low = LUMINANCE.dot(sources);
        let mut stack: Vec<(usize, usize)> = Vec::with_capacity(256);
        // First pass: what lies wholly above, and a lower bound of D from the rest.
        for (i, node) in start.nodes.iter().enumerate() {
            match node.side(n) {
                Side::Above => exact += node.m * n,
                Side::Below => {}
                Side::Across(_) => {
                    low += node.m_lum.dot(n).max(0.0);
                    stack.push((self.tree.start, i));
                }
            }
        }
        low += LUMINANCE.dot(exact);
        // Each straddling block may err by the budget times its angular radius over pi:
        // the blocks across a horizon have radii summing to about pi.
        let share = self.tolerance * low.max(self.floor) * FRAC_1_PI;
        let mut approx = DVec3::ZERO;
        while let Some((k, i)) = stack.pop() {
            let level = &self.tree.levels[k];
            let node = &level.nodes[i];
            let t = match node.side(n) {
                Side::Above => {
                    exact += node.m * n;
                    continue;
                }
                Side::Below => continue,
                Side::Across(t) => t,
            };
            let range = node.dot_range(t);
            let lum = node.m_lum.dot(n);
            let (low, high) = clip_interval(lum, node.e_lum, range.0, range.1);
            if high - low <= 2.0 * share * node.sin {
                approx += self.clip.estimate(node, n, range, lum);
                continue;
            }
            let g = level.g;
            let (face, by, bx) = (i / (g * g), (i % (g * g)) / g, i % g);
            if k == 0 {
                exact += self.leaf_exact(n, CubeFace::from_index(face), bx, by);
                continue;
            }
            let below = &self.tree.levels[k - 1];
            for (cx, cy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (x, y) = (2 * bx + cx, 2 * by + cy);
                if x < below.g && y < below.g {
                    stack.push((k - 1, face * below.g * below.g + y * below.g + x));
                }
            }
        }
        exact + approx
    }

    /// The texels of leaf (bx, by) of `face`, summed one by one.
    fn leaf_exact(&self, n: DVec3, face: CubeFace, bx: usize, by: usize) -> DVec3 {
        let g = self.grid;
        let (nn, nr, nd) = face.components(n);
        let mut t = DVec3::ZERO;
        for y in by * LEAF..((by + 1) * LEAF).min(g.n).min(self.world.rows(face)) {
            let (_, weight) = g.rows(y);
            let c = nn + nd * g.coord[y];
            for x in bx * LEAF..((bx + 1) * LEAF).min(g.n) {
                let lin = c + nr * g.coord[x];
                if lin > 0.0 {
                    t += self.world.stored(face, x, y).as_dvec3() * (weight[g.mirror(x)] * lin);
                }
            }
        }
        t
    }
}

/// Normals a brute-force task sums together, sharing each texel row it reads.
const BRUTE_BATCH: usize = 32;

/// `sum L max(0, n . w) dW` per channel at each unit normal, over every stored texel but
/// those of the leaves `skip` marks. The only shortcut: a face wholly below a normal's
/// horizon (all four corners) is passed over, which changes no sum.
fn brute_sums<T: FaceTexels + Sync>(
    world: &T,
    grid: &FaceGrid,
    normals: &[DVec3],
    skip: Option<&[bool]>,
) -> Vec<DVec3> {
    let n = grid.n;
    let g = n.div_ceil(LEAF);
    let skipped = |face: CubeFace, x: usize, y: usize| {
        skip.is_some_and(|s| s[face.index() * g * g + (y / LEAF) * g + x / LEAF])
    };
    normals
        .par_chunks(BRUTE_BATCH)
        .flat_map_iter(|batch| {
            let mut sums = vec![DVec3::ZERO; batch.len()];
            // One row's L dW / r, channel by channel, read by every normal of the batch.
            let mut row = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            for face in CubeFace::ALL {
                let corners = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
                    .map(|(a, b)| face.normal() + face.right() * a + face.down() * b);
                let seen: Vec<usize> = (0..batch.len())
                    .filter(|&k| corners.iter().any(|c| batch[k].dot(*c) > 0.0))
                    .collect();
                if seen.is_empty() {
                    continue;
                }
                let axes: Vec<(f64, f64, f64)> =
                    seen.iter().map(|&k| face.components(batch[k])).collect();
                for y in 0..world.rows(face) {
                    let (_, weight) = grid.rows(y);
                    for x in 0..n {
                        let lw = if skipped(face, x, y) {
                            DVec3::ZERO
                        } else {
                            world.stored(face, x, y).as_dvec3() * weight[grid.mirror(x)]
                        };
                        (row[0][x], row[1][x], row[2][x]) = (lw.x, lw.y, lw.z);
                    }
                    let b = grid.coord[y];
                    for (&k, &(nn, nr, nd)) in seen.iter().zip(&axes) {
                        sums[k] += row_sum(&row, &grid.coord, nn + nd * b, nr);
                    }
                }
            }
            sums
        })
        .collect()
}

/// `sum_x row[x] max(0, c + slope a[x])` per channel, in four interleaved partial sums (so
/// that the loop vectorises; f64 throughout).
#[inline]
fn row_sum(row: &[Vec<f64>; 3], a: &[f64], c: f64, slope: f64) -> DVec3 {
    const K: usize = 4;
    let mut acc = [[0.0f64; K]; 3];
    let chunks = a.len() / K;
    for i in 0..chunks {
        let base = i * K;
        let mut w = [0.0f64; K];
        for j in 0..K {
            w[j] = (c + slope * a[base + j]).max(0.0);
        }
        for (ch, sums) in acc.iter_mut().enumerate() {
            let r = &row[ch][base..base + K];
            for j in 0..K {
                sums[j] += r[j] * w[j];
            }
        }
    }
    let mut t = [0.0f64; 3];
    for (ch, sums) in acc.iter().enumerate() {
        t[ch] = sums.iter().sum();
        for x in chunks * K..a.len() {
            t[ch] += row[ch][x] * (c + slope * a[x]).max(0.0);
        }
    }
    DVec3::from_array(t)
}

/// Real spherical harmonics of bands 0 to 2 at unit `d`.
fn sh_basis(d: DVec3) -> [f64; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        0.282_094_791_773_878,
        0.488_602_511_902_920 * y,
        0.488_602_511_902_920 * z,
        0.488_602_511_902_920 * x,
        1.092_548_430_592_079 * x * y,
        1.092_548_430_592_079 * y * z,
        0.315_391_565_252_520 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079 * x * z,
        0.546_274_215_296_040 * (x * x - y * y),
    ]
}

/// The clamped cosine's band factors (pi, 2 pi / 3, pi / 4) for each of the nine
/// coefficients.
const SH_COSINE: [f64; 9] = [
    PI,
    2.0 * PI / 3.0,
    2.0 * PI / 3.0,
    2.0 * PI / 3.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
];

/// The world's projection on nine spherical harmonics, per channel.
struct Sh9([DVec3; 9]);

impl Sh9 {
    /// `sum L Y(w) dW` over every stored texel but the sources'.
    fn project<T: FaceTexels + Sync>(world: &T, grid: &FaceGrid, skip: &[bool]) -> Sh9 {
        let n = grid.n;
        let g = n.div_ceil(LEAF);
        let rows: Vec<(CubeFace, usize)> = CubeFace::ALL
            .iter()
            .flat_map(|&f| (0..world.rows(f)).map(move |y| (f, y)))
            .collect();
        let c = rows
            .par_iter()
            .map(|&(face, y)| {
                let (omega, _) = grid.rows(y);
                let mut c = [DVec3::ZERO; 9];
                for x in 0..n {
                    if skip[face.index() * g * g + (y / LEAF) * g + x / LEAF] {
                        continue;
                    }
                    let l = world.stored(face, x, y).as_dvec3() * omega[grid.mirror(x)];
                    for (ck, yk) in c.iter_mut().zip(sh_basis(grid.dir(face, x, y))) {
                        *ck += l * yk;
                    }
                }
                c
            })
            .reduce(
                || [DVec3::ZERO; 9],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            );
        Sh9(c)
    }

    /// `sum L max(0, n . w) dW` per channel as the nine coefficients give it.
    fn irradiance(&self, n: DVec3) -> DVec3 {
        sh_basis(n)
            .iter()
            .zip(&self.0)
            .zip(SH_COSINE)
            .map(|((y, c), a)| *c * (a * y))
            .sum()
    }
}

/// How well one map does against the reference, and what it costs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement {
    /// Largest and mean relative error of luminance over the normals measured.
    pub max_rel: f64,
    pub mean_rel: f64,
    /// Wall time of [`DiffuseMap::compute_with`], milliseconds, on rayon's threads and on
    /// one thread: the least of the repetitions (on a shared machine the least is the time
    /// the work itself takes).
    pub compute_ms: f64,
    pub compute_ms_one_thread: f64,
    /// Time of one [`DiffuseMap::eval`], nanoseconds, over uniformly random normals (one
    /// thread; the least of five passes).
    pub eval_ns: f64,
}

/// The directions of the pixel centres of a `w x h` lat-long grid: the normals the error
/// figures are measured at.
pub fn equirect_normals(w: usize, h: usize) -> Vec<DVec3> {
    (0..w * h)
        .map(|k| {
            let (u, v) = (
                ((k % w) as f64 + 0.5) / w as f64,
                ((k / w) as f64 + 0.5) / h as f64,
            );
            equirect_dir(u, v).val()
        })
        .collect()
}

/// How [`measure`] times a map's computation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// Computations timed on rayon's threads (at least one); the least is kept.
    pub reps: usize,
    /// Whether to time `reps` more on one thread (else that figure is NaN).
    pub one_thread: bool,
}

/// Computes `world`'s map under `opts`, timed as `timing` asks, and measures its lookups
/// against `reference` (the reference D at `normals`, as [`irradiance_brute_at`] gives it).
/// Kept in the library so that the project's report can call it as
/// `examples/diffuse_error.rs` does.
pub fn measure<T: FaceTexels + Sync>(
    world: &T,
    opts: &DiffuseOptions,
    normals: &[DVec3],
    reference: &[Vec3],
    timing: Timing,
) -> (DiffuseMap, Measurement) {
    let reps = timing.reps.max(1);
    let timed = || {
        let t0 = Instant::now();
        let map = DiffuseMap::compute_with(world, opts);
        (map, t0.elapsed().as_secs_f64() * 1e3)
    };
    let (map, mut compute_ms) = timed();
    for _ in 1..reps {
        compute_ms = compute_ms.min(timed().1);
    }
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build();
    let compute_ms_one_thread = match one {
        Ok(pool) if timing.one_thread => (0..reps)
            .map(|_| pool.install(|| timed().1))
            .fold(f64::INFINITY, f64::min),
        _ => f64::NAN,
    };
    let (mut max_rel, mut sum_rel) = (0.0f64, 0.0);
    for (&n, r) in normals.iter().zip(reference) {
        let want = LUMINANCE.dot(r.as_dvec3());
        let got = LUMINANCE.dot(map.eval(n).as_dvec3());
        let rel = (got - want).abs() / want.max(f64::MIN_POSITIVE);
        max_rel = max_rel.max(rel);
        sum_rel += rel;
    }
    let mut rng = Rng(0x5eed);
    let dirs: Vec<DVec3> = (0..1 << 15).map(|_| rng.unit_dir()).collect();
    let mut eval_ns = f64::INFINITY;
    for _ in 0..5 {
        let t0 = Instant::now();
        let mut acc = Vec3::ZERO;
        for &d in &dirs {
            acc += map.eval(std::hint::black_box(d));
        }
        std::hint::black_box(acc);
        eval_ns = eval_ns.min(t0.elapsed().as_secs_f64() * 1e9 / dirs.len() as f64);
    }
    let m = Measurement {
        max_rel,
        mean_rel: sum_rel / normals.len().max(1) as f64,
        compute_ms,
        compute_ms_one_thread,
        eval_ns,
    };
    (map, m)
}

#[cfg(test)]
mod tests {
    use glam::DVec2;

    use super::*;
    use crate::math::geom::FaceUv;
    use crate::projection::cube::dir_from_face_uv;
    use crate::world::mip::texel_solid_angle;
    use crate::world::CubeMap;

    /// The stored grid's normals are where the lookups read them: Catmull-Rom reproduces a
    /// quadratic of the face coordinates exactly, bilinear a linear one, at every point of
    /// every face, up to its edges and corners (where the taps reach into the border).
    #[test]
    fn stored_taps_reproduce_polynomials_of_face_coordinates() {
        let size = 5;
        let normals = Stored::normals(size);
        let quad =
            |a: f64, b: f64| 1.0 + 0.3 * a - 0.2 * b + 0.25 * a * a - 0.1 * a * b + 0.15 * b * b;
        let lin = |a: f64, b: f64| 1.0 + 0.3 * a - 0.2 * b;
        let fill = |f: &dyn Fn(f64, f64) -> f64, k: usize| {
            let d = normals[k];
            let face = k / (size + 2 * STORED_BORDER).pow(2);
            let (m, r, dn) = CubeFace::from_index(face).components(d);
            Vec3::splat((f(r / m, dn / m) + face as f64) as f32)
        };
        let store = |f: &dyn Fn(f64, f64) -> f64, reconstruction| Stored {
            size,
            stride: size + 2 * STORED_BORDER,
            reconstruction,
            texels: (0..normals.len()).map(|k| fill(f, k)).collect(),
        };
        let (cubic, linear) = (
            store(&quad, Reconstruction::Bicubic),
            store(&lin, Reconstruction::Bilinear),
        );
        let mut rng = Rng(9);
        let mut dirs: Vec<DVec3> = (0..20_000).map(|_| rng.unit_dir()).collect();
        dirs.extend([
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::X,
        ]);
        for d in dirs {
            let p = face_uv_from_dir(d);
            let (a, b) = (2.0 * p.uv.x - 1.0, 2.0 * p.uv.y - 1.0);
            let off = p.face.index() as f64;
            assert!(
                (cubic.bicubic(d).x as f64 - quad(a, b) - off).abs() < 2e-5,
                "{d}"
            );
            assert!(
                (linear.bilinear(d).x as f64 - lin(a, b) - off).abs() < 2e-5,
                "{d}"
            );
        }
    }

    /// The grid's solid angles are `texel_solid_angle`'s, and its directions
    /// `dir_from_face_uv`'s, at every texel of odd and even faces.
    #[test]
    fn face_grid_matches_the_cube_geometry() {
        for n in [1, 2, 7, 16, 33] {
            let grid = FaceGrid::new(n);
            for y in 0..n {
                let (omega, weight) = grid.rows(y);
                for x in 0..n {
                    let o = omega[grid.mirror(x)];
                    let want = texel_solid_angle(n, x, y);
                    assert!((o - want).abs() <= 1e-11 * want, "{n} {x} {y}: {o} {want}");
                    let uv = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                    for face in CubeFace::ALL {
                        let d = dir_from_face_uv(FaceUv { face, uv });
                        assert!((grid.dir(face, x, y) - d).length() < 1e-13);
                        // w dW = (dW / r) (normal + a right + b down)
                        let v = (face.normal()
                            + face.right() * grid.coord[x]
                            + face.down() * grid.coord[y])
                            * weight[grid.mirror(x)];
                        assert!((v - d * want).length() < 1e-12 * want);
                    }
                }
            }
        }
    }

    /// The clipped disc's closed form against a numerical integral.
    #[test]
    fn clip_mean_integrates_the_semicircle() {
        for u in [-1.5, -1.0, -0.7, -0.2, 0.0, 0.3, 0.9, 1.0, 2.0] {
            let k = 200_000;
            let mut s = 0.0;
            for i in 0..k {
                let x = -1.0 + 2.0 * (i as f64 + 0.5) / k as f64;
                s += (-(u + x)).max(0.0) * (2.0 / PI) * (1.0 - x * x).sqrt() * 2.0 / k as f64;
            }
            assert!((clip_mean(u) - s).abs() < 1e-6, "{u}: {} {s}", clip_mean(u));
        }
    }

    /// Leaf moments equal sums over their texels, and a parent's its children's.
    #[test]
    fn block_sums_are_texel_sums() {
        let n = 20;
        let mut cube = CubeMap::new(n, false);
        let mut rng = Rng(3);
        for f in cube.faces.iter_mut() {
            for p in f.pixels.iter_mut() {
                *p = Vec3::new(rng.next_f64() as f32, rng.next_f64() as f32, 2.0);
            }
        }
        let grid = FaceGrid::new(n);
        let leaves = build_leaves(&cube, &grid);
        let g = leaves.g;
        let face = CubeFace::NegZ;
        let (bx, by) = (2, 1);
        let node = leaves.nodes[face.index() * g * g + by * g + bx];
        let (mut m, mut e) = (DMat3::ZERO, DVec3::ZERO);
        for y in by * LEAF..((by + 1) * LEAF).min(n) {
            for x in bx * LEAF..((bx + 1) * LEAF).min(n) {
                let l = cube.face(face).get(x, y).as_dvec3();
                let w = grid.dir(face, x, y);
                let o = texel_solid_angle(n, x, y);
                e += l * o;
                m += DMat3::from_cols(l * w.x * o, l * w.y * o, l * w.z * o);
                assert!(node.axis.dot(w) >= node.cos);
            }
        }
        assert!((node.e - e).length() < 1e-12);
        assert!((node.m - m).to_cols_array().iter().all(|v| v.abs() < 1e-12));
        let tree = Tree::build(leaves, &grid);
        let top = tree.levels.last().unwrap();
        assert_eq!(top.g, 1);
        let all: DVec3 = top.nodes.iter().map(|t| t.e).sum();
        let want: f64 = (0..n * n)
            .map(|k| texel_solid_angle(n, k % n, k / n))
            .sum::<f64>()
            * 6.0
            * 2.0;
        assert!((all.z - want).abs() < 1e-12 * want);
    }
}
