//! Resampling a world into a projection: the loops every `convert` and every still frame
//! run. For each output pixel centre, the output projection gives a world direction (and its
//! Jacobian, the pixel's footprint), and the sampler is asked there. Rows run in parallel.

use glam::{DMat3, DVec2, DVec3, Vec3};
use rayon::prelude::*;

use super::{Filter, FilterOptions, Footprint, Sampler};
use crate::error::{Error, Result};
use crate::math::geom::{CubeFace, FaceUv};
use crate::projection::cube::{dir_from_face_uv, dir_jacobian};
use crate::projection::{DirJacobian, Flat, View};
use crate::world::{CubeMap, Image, World};

/// Renders `world` through `view` into a `width x height` image with `filter`. Pixels the
/// projection does not cover (outside a fisheye circle) are black. A filter that needs a
/// pyramid builds one (from a copy of the world) for this call; to render many frames, make a
/// [`Sampler`] once and use [`render_flat_with`].
pub fn render_flat(
    world: &World,
    view: &View,
    width: usize,
    height: usize,
    filter: Filter,
) -> Result<Image> {
    let Some(interp) = filter.point_interp() else {
        let sampler = Sampler::new(world.clone(), filter, FilterOptions::default())?;
        return render_flat_with(&sampler, view, width, height);
    };
    let mut img = Image::new(width, height);
    let refused = fill_rows(&mut img, |x, y| {
        let uv = DVec2::new(
            (x as f64 + 0.5) / width as f64,
            (y as f64 + 0.5) / height as f64,
        );
        match view.dir_from_uv(uv) {
            None => Some(Vec3::ZERO),
            Some(d) => world.sample(d, interp),
        }
    });
    check_refused(refused)?;
    Ok(img)
}

/// Renders through `view` with a prepared sampler: each pixel's footprint comes from the exact
/// Jacobian of the projection ([`render_flat_cached`] gives the same image, to the bit, from
/// Jacobians made beforehand).
pub fn render_flat_with(
    sampler: &Sampler,
    view: &View,
    width: usize,
    height: usize,
) -> Result<Image> {
    let mut img = Image::new(width, height);
    let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
    let refused = fill_rows_sampled(&mut img, sampler, |x, y| {
        let uv = DVec2::new((x as f64 + 0.5) * sx, (y as f64 + 0.5) * sy);
        match view.dir_jacobian(uv) {
            None => Footprint::NOWHERE,
            Some(j) => Footprint::of_pixel(&j, sx, sy),
        }
    });
    check_refused(refused)?;
    Ok(img)
}

/// The Jacobian of every pixel of a lens image in the lens's own frame (view space), computed
/// once and turned with the camera for each frame: a shot whose lens does not change
/// differentiates its projection once, not once a frame. 72 bytes a pixel; the turned
/// Jacobians are those [`View::dir_jacobian`] gives, to the bit.
pub struct LensFootprints {
    flat: Flat,
    width: usize,
    height: usize,
    /// Per pixel; a NaN direction where the image shows nothing.
    table: Vec<DirJacobian>,
}

impl LensFootprints {
    /// Largest table kept (bytes); larger frames differentiate their projection each frame.
    pub const MAX_BYTES: usize = 256 << 20;

    /// The table of `flat` at `width x height`, or `None` when it would exceed
    /// [`LensFootprints::MAX_BYTES`].
    pub fn new(flat: Flat, width: usize, height: usize) -> Option<LensFootprints> {
        let bytes = std::mem::size_of::<DirJacobian>();
        if width.saturating_mul(height).saturating_mul(bytes) > Self::MAX_BYTES {
            return None;
        }
        let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
        let none = DirJacobian {
            dir: DVec3::NAN,
            d_du: DVec3::NAN,
            d_dv: DVec3::NAN,
        };
        let mut table = vec![none; width * height];
        table
            .par_chunks_mut(width)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, t) in row.iter_mut().enumerate() {
                    let uv = DVec2::new((x as f64 + 0.5) * sx, (y as f64 + 0.5) * sy);
                    if let Some(j) = flat.dir_jacobian(uv) {
                        *t = j;
                    }
                }
            });
        Some(LensFootprints {
            flat,
            width,
            height,
            table,
        })
    }

    /// Whether the table serves `flat` at `width x height`.
    pub fn serves(&self, flat: &Flat, width: usize, height: usize) -> bool {
        self.flat == *flat && self.width == width && self.height == height
    }

    /// The Jacobian of pixel (x, y) in the lens's frame; `None` where the image shows nothing.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> Option<&DirJacobian> {
        let j = &self.table[y * self.width + x];
        (!j.dir.x.is_nan()).then_some(j)
    }
}

/// Renders through the lens of `table`, turned by `world_from_view`, with a prepared sampler:
/// [`render_flat_with`] for a lens whose footprints are already known.
pub fn render_flat_cached(
    sampler: &Sampler,
    table: &LensFootprints,
    world_from_view: DMat3,
) -> Result<Image> {
    let (w, h) = (table.width, table.height);
    let (sx, sy) = (1.0 / w as f64, 1.0 / h as f64);
    let mut img = Image::new(w, h);
    // The point filters read only the direction.
    let point = !sampler.filter().needs_pyramid();
    let refused = fill_rows_sampled(&mut img, sampler, |x, y| {
        let j = &table.table[y * w + x];
        if j.dir.x.is_nan() {
            Footprint::NOWHERE
        } else if point {
            Footprint {
                dir: world_from_view * j.dir,
                dx: DVec3::ZERO,
                dy: DVec3::ZERO,
            }
        } else {
            Footprint::of_pixel(&j.rotated(world_from_view), sx, sy)
        }
    });
    check_refused(refused)?;
    Ok(img)
}

/// Renders a cube (or half-cube) of face edge `size`, whose axes are turned by
/// `world_from_cube`, with a prepared sampler.
pub fn render_cube_with(
    sampler: &Sampler,
    size: usize,
    half: bool,
    world_from_cube: DMat3,
) -> Result<CubeMap> {
    let mut cube = CubeMap::new(size, half);
    let mut refused = 0;
    for face in CubeFace::ALL {
        let img = &mut cube.faces[face.index()];
        refused += fill_rows_sampled(img, sampler, |x, y| {
            cube_texel_footprint(face, x, y, size, world_from_cube)
        });
    }
    check_refused(refused)?;
    Ok(cube)
}

/// The footprint of texel (x, y) of `face` of a cube of edge `size` turned by
/// `world_from_cube`: what [`render_cube_with`] asks the sampler for.
pub fn cube_texel_footprint(
    face: CubeFace,
    x: usize,
    y: usize,
    size: usize,
    world_from_cube: DMat3,
) -> Footprint {
    let s = 1.0 / size as f64;
    let uv = DVec2::new((x as f64 + 0.5) * s, (y as f64 + 0.5) * s);
    let j = dir_jacobian(FaceUv { face, uv }).rotated(world_from_cube);
    Footprint::of_pixel(&j, s, s)
}

/// Renders `world` into a cube (or half-cube) whose axes are turned by `world_from_cube`,
/// with `filter`; like [`render_flat`], a pyramid filter builds its pyramid per call.
pub fn render_cube(
    world: &World,
    size: usize,
    half: bool,
    world_from_cube: DMat3,
    filter: Filter,
) -> Result<CubeMap> {
    let Some(interp) = filter.point_interp() else {
        let sampler = Sampler::new(world.clone(), filter, FilterOptions::default())?;
        return render_cube_with(&sampler, size, half, world_from_cube);
    };
    let mut cube = CubeMap::new(size, half);
    let mut refused = 0;
    for face in CubeFace::ALL {
        let img = &mut cube.faces[face.index()];
        refused += fill_rows(img, |x, y| {
            let uv = DVec2::new(
                (x as f64 + 0.5) / size as f64,
                (y as f64 + 0.5) / size as f64,
            );
            world.sample(
                world_from_cube * dir_from_face_uv(FaceUv { face, uv }),
                interp,
            )
        });
    }
    check_refused(refused)?;
    Ok(cube)
}

/// Fills an image row by row in parallel; returns how many pixels `f` refused.
fn fill_rows(img: &mut Image, f: impl Fn(usize, usize) -> Option<Vec3> + Sync) -> usize {
    par_rows(img, |y, row| {
        let w = row.len();
        store(row, (0..w).map(|x| f(x, y)))
    })
}

/// Fills an image row by row in parallel with `sampler`'s values at the footprints `fp(x, y)`
/// (a row's footprints made first, then looked up); returns how many it refused.
fn fill_rows_sampled(
    img: &mut Image,
    sampler: &Sampler,
    fp: impl Fn(usize, usize) -> Footprint + Sync,
) -> usize {
    par_rows(img, |y, row| {
        let fps: Vec<Footprint> = (0..row.len()).map(|x| fp(x, y)).collect();
        store(row, fps.iter().map(|fp| sampler.sample(fp)))
    })
}

/// Runs `fill(y, row)` on every row of `img` in parallel; the sum of what it returns.
fn par_rows(img: &mut Image, fill: impl Fn(usize, &mut [Vec3]) -> usize + Sync) -> usize {
    let w = img.width;
    if w == 0 {
        return 0;
    }
    img.pixels
        .par_chunks_mut(w)
        .enumerate()
        .map(|(y, row)| fill(y, row))
        .sum()
}

/// Writes `values` into `row`, leaving refused pixels (`None`) as they are; how many it
/// refused.
fn store(row: &mut [Vec3], values: impl Iterator<Item = Option<Vec3>>) -> usize {
    let mut refused = 0;
    for (px, v) in row.iter_mut().zip(values) {
        match v {
            Some(c) => *px = c,
            None => refused += 1,
        }
    }
    refused
}

fn check_refused(n: usize) -> Result<()> {
    if n > 0 {
        return Err(Error::invalid(format!(
            "{n} output pixels look below the horizon of a half-cube world whose policy is \
             'error'; choose a below-horizon policy (constant colour or extend)"
        )));
    }
    Ok(())
}
