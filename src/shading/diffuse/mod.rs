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

use std::f64::consts::FRAC_1_PI;

use glam::{DMat3, DVec3, Vec3};
use rayon::prelude::*;

use crate::projection::equirect_dir;
use crate::world::cubemap::FaceTexels;

mod brute;
mod direct;
mod grid;
mod sh9;
mod sources;

use brute::brute_sums;
use direct::{build_leaves, ClipTable, Direct, Tree};
use grid::{FaceGrid, Stored, STORED_BORDER};
use sh9::Sh9;
use sources::{take_sources, Sources};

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

#[cfg(test)]
mod tests {
    use glam::DVec2;

    use std::f64::consts::PI;

    use super::direct::clip_mean;
    use super::*;
    use crate::math::geom::CubeFace;
    use crate::math::geom::FaceUv;
    use crate::math::Rng;
    use crate::projection::cube::dir_from_face_uv;
    use crate::projection::cube::face_uv_from_dir;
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
