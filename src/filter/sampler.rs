//! [`Sampler`]: a world prepared for one filter, answering "what does this pixel's footprint
//! see?".

use glam::Vec3;

use super::axes::{angular_axes, lod, magnified, texel_spread, Axes};
use super::ewa::ewa_on_level;
use super::sphere::{SphereTables, SPHERE_RADIUS};
use super::texels::{Level, Pyramid};
use super::{BuildOptions, Filter, FilterOptions, Footprint};
use crate::error::Result;
use crate::math::geom::{CubeFace, FaceUv};
use crate::world::bake::pyramid;
use crate::world::image::check_size;
use crate::world::mip::texel_solid_angle;
use crate::world::{BelowHorizon, Interp, Lookup, MipCube, World};

/// Face edge of the cube a function of direction (the procedural sky, an analytic world) is
/// baked into when nothing else is asked: it has no resolution of its own.
pub const FUNCTION_BAKE_EDGE: usize = 1024;

/// Largest face edge [`default_bake_edge`] gives (a 16k lat-long map bakes to 4096^2 faces,
/// 1.1 GiB with its pyramid for all six; `bake_size` asks for more).
pub const MAX_DEFAULT_BAKE_EDGE: usize = 4096;

/// The face edge a flat or function world is baked into when nothing else is asked: for an
/// image, twice its own face edge ([`World::native_face_edge`]: a lat-long map of width W
/// bakes to W / 2). A cube face is least dense at its centre: at the native edge W / 4 it
/// holds pi / 4 texels per source pixel of a lat-long map's equator there, at twice that
/// 1.57, so the bilinear bake keeps the source's detail (the report's bake-size rows on the
/// shipped courtyard measure the choice). Capped at [`MAX_DEFAULT_BAKE_EDGE`].
pub fn default_bake_edge(world: &World) -> usize {
    match world.native_face_edge() {
        Some(n) => (2 * n).min(MAX_DEFAULT_BAKE_EDGE),
        None => FUNCTION_BAKE_EDGE,
    }
}

/// The face edge of level 0 of the pyramid a pyramid filter builds for `world` with
/// `bake_size`: the cube's own, or the bake's. Planning asks it which levels exist, so it is
/// `None` where levels are not planned: a loaded pyramid (it has its own) and a half-cube
/// (lookups below its horizon move to the horizon, where planning does not look).
pub fn pyramid_edge(world: &World, bake_size: Option<usize>) -> Option<usize> {
    if world.half_cube_policy().is_some() {
        return None;
    }
    match world {
        World::Cube { cube, .. } => Some(cube.size),
        World::Flat { .. } | World::Function(_) => {
            Some(bake_size.unwrap_or_else(|| default_bake_edge(world)))
        }
        World::Pyramid { .. } => None,
    }
}

/// A world prepared for one filter.
pub struct Sampler {
    pub(super) filter: Filter,
    pub(super) opts: FilterOptions,
    source: Source,
}

/// What a sampler reads.
enum Source {
    /// The world itself, for the point filters (nearest, bilinear).
    World(World),
    /// A padded mip pyramid, for trilinear and EWA.
    Pyramid {
        pyramid: Pyramid,
        below: BelowHorizon,
        /// Texel tables of the levels small enough for whole-sphere filtering.
        sphere: SphereTables,
        /// [`Sampler::radiance_range`].
        range: (f32, f32),
    },
}

impl Sampler {
    /// Prepares `world` for `filter` with every face built (see [`Sampler::with_build`]).
    pub fn new(world: World, filter: Filter, opts: FilterOptions) -> Result<Sampler> {
        Self::with_build(world, filter, opts, &BuildOptions::default())
    }

    /// Prepares `world` for `filter`: trilinear and EWA turn it into a mip pyramid (a cube
    /// moves into the pyramid's level 0; a flat or function world is baked into a cube first,
    /// at [`BuildOptions::bake_size`] or the world's own resolution; a loaded pyramid is used
    /// as it is), of the faces `build.faces` only.
    pub fn with_build(
        world: World,
        filter: Filter,
        opts: FilterOptions,
        build: &BuildOptions,
    ) -> Result<Sampler> {
        if !filter.needs_pyramid() {
            return Ok(Sampler {
                filter,
                opts,
                source: Source::World(world),
            });
        }
        let (mip, below) = match world {
            World::Pyramid { mip, below } => (*mip, below),
            World::Cube { cube, below } => (
                MipCube::build_faces(cube, build.faces).keep_from(build.first_level),
                below,
            ),
            World::Flat { .. } | World::Function(_) => {
                let n = build.bake_size.unwrap_or_else(|| default_bake_edge(&world));
                check_size("baked cube", 6 * n as u64, n as u64)?;
                let mip = pyramid(&world, n, build.faces, build.first_level);
                (mip, BelowHorizon::Error)
            }
        };
        let pyramid = Pyramid::from_mip(mip);
        let sphere = SphereTables::new(&pyramid);
        let range = radiance_range(&pyramid);
        Ok(Sampler {
            filter,
            opts,
            source: Source::Pyramid {
                pyramid,
                below,
                sphere,
                range,
            },
        })
    }

    pub fn filter(&self) -> Filter {
        self.filter
    }

    pub fn options(&self) -> &FilterOptions {
        &self.opts
    }

    /// The world itself, when the filter reads it directly (no pyramid).
    pub fn world(&self) -> Option<&World> {
        match &self.source {
            Source::World(w) => Some(w),
            Source::Pyramid { .. } => None,
        }
    }

    /// The mip pyramid, when the filter uses one.
    pub fn pyramid(&self) -> Option<&Pyramid> {
        self.pyramid_and_policy().map(|(p, _)| p)
    }

    /// The pyramid and its below-horizon policy, when the filter uses one.
    pub(super) fn pyramid_and_policy(&self) -> Option<(&Pyramid, BelowHorizon)> {
        match &self.source {
            Source::Pyramid { pyramid, below, .. } => Some((pyramid, *below)),
            Source::World(_) => None,
        }
    }

    /// The below-horizon policy of a half-cube world (`None` for other worlds).
    pub fn half_cube_policy(&self) -> Option<BelowHorizon> {
        match &self.source {
            Source::Pyramid { pyramid, below, .. } if pyramid.base().half => Some(*below),
            Source::Pyramid { .. } => None,
            Source::World(w) => w.half_cube_policy(),
        }
    }

    /// The world's mean radiance (over directions) and its largest radiance, each the
    /// largest of the three channels, from the pyramid's base level: what a path that may
    /// still look anywhere can carry at most (`None` for a sampler without a pyramid).
    pub fn radiance_range(&self) -> Option<(f32, f32)> {
        let Source::Pyramid { range, .. } = &self.source else {
            return None;
        };
        Some(*range)
    }

    /// Bytes of texel memory the sampler holds (the pyramid, borders included, or the world).
    pub fn bytes(&self) -> usize {
        match &self.source {
            Source::Pyramid { pyramid, .. } => pyramid.bytes(),
            Source::World(w) => w.bytes(),
        }
    }

    /// The filtered value seen by a pixel with footprint `fp`; `None` only where a half-cube's
    /// policy refuses a look below its horizon. A direction that is no direction (zero, NaN or
    /// infinite) reads black, as [`World::sample`] does.
    pub fn sample(&self, fp: &Footprint) -> Option<Vec3> {
        self.sample_with(fp, &self.opts)
    }

    /// [`Sampler::sample`] with the kernels tuned by `opts` instead of the sampler's own.
    pub fn sample_with(&self, fp: &Footprint, opts: &FilterOptions) -> Option<Vec3> {
        if !fp.dir.is_finite() || fp.dir == glam::DVec3::ZERO {
            return Some(Vec3::ZERO);
        }
        let (mip, below, sphere) = match &self.source {
            Source::World(world) => {
                let interp = self.filter.point_interp().unwrap_or(Interp::Bilinear);
                return world.sample(fp.dir, interp);
            }
            Source::Pyramid {
                pyramid,
                below,
                sphere,
                ..
            } => (pyramid, *below, sphere),
        };
        let p = match mip.base().locate(fp.dir, below) {
            Lookup::Refused => return None,
            Lookup::Constant(c) => return Some(c),
            Lookup::At(p) => p,
        };
        Some(match self.filter {
            Filter::Trilinear => trilinear(mip, p, fp, opts, 1.0),
            _ => ewa(mip, sphere, p, fp, opts),
        })
    }
}

impl Sampler {
    /// A cheap filtered lookup whatever the sampler's filter: bilinear on the pyramid's level
    /// the footprint's larger axis picks (blended with the next near the octave's end, as
    /// EWA blends), so it blurs isotropically; for lookups
    /// whose weight in a sum is small (glass's minor paths); as [`Sampler::sample_with`]
    /// without a pyramid.
    pub fn sample_cheap(&self, fp: &Footprint, opts: &FilterOptions) -> Option<Vec3> {
        if !fp.dir.is_finite() || fp.dir == glam::DVec3::ZERO {
            return Some(Vec3::ZERO);
        }
        let Source::Pyramid { pyramid, below, .. } = &self.source else {
            return self.sample_with(fp, opts);
        };
        match pyramid.base().locate(fp.dir, *below) {
            Lookup::Refused => None,
            Lookup::Constant(c) => Some(c),
            Lookup::At(p) => Some(trilinear(pyramid, p, fp, opts, opts.level_blend)),
        }
    }
}

/// Bilinear on the levels the footprint's larger axis picks, blended over `zone` of each
/// octave (1: trilinear, always two levels).
fn trilinear(mip: &Pyramid, p: FaceUv, fp: &Footprint, opts: &FilterOptions, zone: f64) -> Vec3 {
    let Some(ax) = texel_spread(p, fp, mip.n0, opts.max_anisotropy) else {
        return mip.base().bilinear(p);
    };
    blend_levels(mip, lod(Filter::Trilinear, &ax, opts), zone, |l| {
        l.bilinear(p)
    })
}

fn ewa(
    mip: &Pyramid,
    sphere: &SphereTables,
    p: FaceUv,
    fp: &Footprint,
    opts: &FilterOptions,
) -> Vec3 {
    // The major semi-axis is at most the Frobenius norm: most footprints skip the test.
    let bound = (fp.dx.length_squared() + fp.dy.length_squared()).sqrt();
    if bound.is_nan() || fp.dir.is_nan() {
        return mip.base().bilinear(p);
    }
    if bound > SPHERE_RADIUS {
        match angular_axes(fp, opts.max_anisotropy) {
            Some(a) if a.major > SPHERE_RADIUS => return sphere.sample(mip, fp, a),
            Some(_) => {}
            // An infinite footprint sees everything: the world's mean.
            None => return sphere.sample(mip, fp, Axes::infinite()),
        }
    }
    let Some(ax) = texel_spread(p, fp, mip.n0, opts.max_anisotropy) else {
        return mip.base().bilinear(p);
    };
    let n0 = mip.n0 as f64;
    let correction = opts.box_correction;
    let ewa = || {
        let zone = opts.level_blend;
        blend_levels(mip, lod(Filter::Ewa, &ax, opts), zone, |l| {
            ewa_on_level(l, p, &ax, l.edge / n0, correction)
        })
    };
    if !magnified(&ax) {
        return ewa();
    }
    // Magnified (the whole footprint within a texel): reconstruction, not the pixel filter,
    // decides the value, and a one-texel Gaussian is no interpolator; hand over to
    // bilinear smoothly as the footprint shrinks below a texel.
    let t = ax.major2 as f32;
    if t >= 1.0 {
        ewa()
    } else if t <= 1e-4 {
        mip.base().bilinear(p)
    } else {
        mip.base().bilinear(p) * (1.0 - t) + ewa() * t
    }
}

/// Evaluates `f` on the level `lod` falls in, and, over the last `zone` of that octave (0 to 1),
/// blends it with the next coarser level, so that the answer changes continuously as a
/// footprint grows into the next level (`zone` 1 blends over the whole octave, as pbrt's
/// trilinear lookup does).
fn blend_levels(mip: &Pyramid, lod: f64, zone: f64, f: impl Fn(&Level) -> Vec3) -> Vec3 {
    let last = mip.last();
    // `lod` is at least 0 (the rule's `max`), where truncation is the floor.
    let l0 = (lod as usize).min(last);
    if l0 >= last {
        return f(mip.level(last));
    }
    let frac = lod - l0 as f64;
    let t = if zone <= 0.0 {
        0.0
    } else {
        ((frac - (1.0 - zone)) / zone).max(0.0) as f32
    };
    let a = f(mip.level(l0));
    if t <= 0.0 {
        return a;
    }
    a * (1.0 - t) + f(mip.level(l0 + 1)) * t
}
/// The mean radiance over directions (texels weighted by their solid angle) and the largest
/// radiance of `pyramid`'s base level, each the largest of its three channels; faces not
/// built count as black.
fn radiance_range(pyramid: &Pyramid) -> (f32, f32) {
    let base = pyramid.base();
    let n = base.size;
    let (mut sum, mut weight, mut max) = (0.0f64, 0.0f64, 0.0f32);
    for face in CubeFace::ALL {
        for y in 0..base.rows(face) {
            for x in 0..n {
                let c = base.get(face, x, y).max_element();
                let w = texel_solid_angle(n, x, y);
                if c.is_finite() {
                    sum += c as f64 * w;
                    max = max.max(c);
                }
                weight += w;
            }
        }
    }
    let mean = if weight > 0.0 { sum / weight } else { 0.0 };
    (mean as f32, max)
}
