//! Worlds: what can be looked up by direction. A world is a cube or half-cube projection, a
//! flat projection image (lat-long, Mercator, fisheye, dome, Omnimax), or a function of
//! direction (the procedural sky and the analytic test worlds).
//!
//! This layer holds the world's storage and point lookups ([`World::sample`]); filtering over
//! a pixel's footprint is the next layer up, [`crate::filter`].

pub mod bake;
pub mod cubemap;
pub mod image;
pub mod mip;
pub mod sky;

use std::sync::Arc;

use glam::{DVec2, DVec3, Vec3};

pub use cubemap::{BelowHorizon, CubeMap, Lookup};
pub use image::Image;
pub use mip::MipCube;

use crate::projection::{Flat, View};
use image::bilinear;

/// How a point lookup reconstructs a value between texels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interp {
    /// The texel containing the point.
    Nearest,
    /// The four texels around the point, weighted by distance.
    Bilinear,
}

/// A function of direction, for analytic and procedural worlds.
pub type DirFn = Arc<dyn Fn(DVec3) -> Vec3 + Send + Sync>;

/// Something to look up by world direction.
#[derive(Clone)]
pub enum World {
    Cube {
        cube: CubeMap,
        below: BelowHorizon,
    },
    /// A cube with its mip pyramid (read from a prepared file); point lookups read its
    /// level 0.
    Pyramid {
        mip: Box<MipCube>,
        below: BelowHorizon,
    },
    /// A flat image seen through `view` (the view's rotation places it in the world).
    Flat {
        image: Image,
        view: View,
    },
    Function(DirFn),
}

impl std::fmt::Debug for World {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            World::Cube { cube, below } => write!(
                f,
                "{} {}^2 ({below:?})",
                if cube.half { "half-cube" } else { "cube" },
                cube.size
            ),
            World::Pyramid { mip, below } => write!(
                f,
                "pyramid of {} levels from {}^2 ({below:?})",
                mip.levels.len(),
                mip.base().size
            ),
            World::Flat { image, view } => {
                write!(f, "{:?} {}x{}", view.flat, image.width, image.height)
            }
            World::Function(_) => write!(f, "function of direction"),
        }
    }
}

impl World {
    /// The value seen in world direction `d` (any non-zero length), by a point lookup (a
    /// pixel's footprint is filtered by [`crate::filter::Sampler`]). `None` only where a
    /// half-cube's policy is [`BelowHorizon::Error`] and `d` is below the horizon; directions a
    /// flat image does not cover (outside a fisheye circle) read as black, and so do
    /// directions that are no direction at all (zero, NaN or infinite).
    pub fn sample(&self, d: DVec3, interp: Interp) -> Option<Vec3> {
        if !d.is_finite() || d == DVec3::ZERO {
            return Some(Vec3::ZERO);
        }
        match self {
            World::Cube { cube, below } => cube_lookup(cube, *below, d, interp),
            World::Pyramid { mip, below } => cube_lookup(mip.base(), *below, d, interp),
            World::Flat { image, view } => Some(match view.uv_from_dir(d) {
                // Lenses show nothing outside their frame; maps cover all longitudes.
                Some(uv) if covers(&view.flat, uv) => flat_lookup(image, &view.flat, uv, interp),
                _ => Vec3::ZERO,
            }),
            World::Function(f) => Some(f(d.normalize())),
        }
    }

    /// The world's angular resolution as the width of a lat-long map with as many texels
    /// around the equator: four face edges of a cube, the width (or twice the height) of a
    /// flat image; `None` for a function, which has no resolution of its own.
    pub fn native_equirect_width(&self) -> Option<usize> {
        match self {
            World::Cube { cube, .. } => Some(4 * cube.size),
            World::Pyramid { mip, .. } => Some(4 * mip.base().size),
            World::Flat { image, .. } => Some(image.width.max(2 * image.height)),
            World::Function(_) => None,
        }
    }

    /// The face edge of a cube with the world's own angular resolution (a quarter of
    /// [`World::native_equirect_width`], at least 2).
    pub fn native_face_edge(&self) -> Option<usize> {
        Some((self.native_equirect_width()? / 4).max(2))
    }

    /// The world's half-cube below-horizon policy, for a half-cube world.
    pub fn half_cube_policy(&self) -> Option<BelowHorizon> {
        match self {
            World::Cube { cube, below } if cube.half => Some(*below),
            World::Pyramid { mip, below } if mip.base().half => Some(*below),
            _ => None,
        }
    }

    /// Bytes of texel memory the world holds.
    pub fn bytes(&self) -> usize {
        match self {
            World::Cube { cube, .. } => cube.bytes(),
            World::Pyramid { mip, .. } => mip.bytes(),
            World::Flat { image, .. } => image.bytes(),
            World::Function(_) => 0,
        }
    }
}

fn cube_lookup(cube: &CubeMap, below: BelowHorizon, d: DVec3, interp: Interp) -> Option<Vec3> {
    match cube.locate(d, below) {
        Lookup::Refused => None,
        Lookup::Constant(c) => Some(c),
        Lookup::At(p) => Some(match interp {
            Interp::Nearest => cube.nearest(p),
            Interp::Bilinear => cube.bilinear(p),
        }),
    }
}

/// Whether `uv` from a flat projection's `uv_from_dir` lies on its image.
fn covers(flat: &Flat, uv: DVec2) -> bool {
    match flat {
        Flat::Equirect | Flat::Mercator(_) => true,
        Flat::Lens(_) => (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y),
    }
}

/// A lookup in a flat image at `uv`. Lat-long images wrap in longitude and continue over
/// the poles (a row above the top is the top row half-way round); Mercator images wrap in
/// longitude and clamp at their cut-off; others clamp at the edge.
pub fn flat_lookup(img: &Image, flat: &Flat, uv: DVec2, interp: Interp) -> Vec3 {
    let (w, h) = (img.width as isize, img.height as isize);
    let wraps = matches!(flat, Flat::Equirect);
    let wraps_u = matches!(flat, Flat::Mercator(_));
    let texel = |x: isize, y: isize| -> Vec3 {
        if wraps_u {
            img.get(x.rem_euclid(w) as usize, y.clamp(0, h - 1) as usize)
        } else if wraps {
            let y_over = if y < 0 {
                Some(-1 - y)
            } else if y >= h {
                Some(2 * h - 1 - y)
            } else {
                None
            };
            match y_over {
                None => img.get(x.rem_euclid(w) as usize, y as usize),
                Some(y) => {
                    // Over the pole: the same latitude half-way round. With an odd width that
                    // point falls between two columns, so take both.
                    let y = y.clamp(0, h - 1) as usize;
                    let a = img.get((x + w / 2).rem_euclid(w) as usize, y);
                    if w % 2 == 0 {
                        a
                    } else {
                        (a + img.get((x + w / 2 + 1).rem_euclid(w) as usize, y)) * 0.5
                    }
                }
            }
        } else {
            img.get(x.clamp(0, w - 1) as usize, y.clamp(0, h - 1) as usize)
        }
    };
    let x = uv.x * w as f64;
    let y = uv.y * h as f64;
    match interp {
        Interp::Nearest => texel(x.floor() as isize, y.floor() as isize),
        Interp::Bilinear => bilinear(x, y, texel),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projection::Lens;

    /// Over the pole of an odd-width lat-long map, the point half-way round lies between two
    /// columns: its value is their mean (column x's centre plus W/2 = x + 2.5 for W = 5).
    #[test]
    fn odd_width_pole_reflection_is_centred() {
        let img = Image::from_fn(5, 2, |x, _| Vec3::splat(x as f32));
        let flat = Flat::Equirect;
        for x in 0..5usize {
            let uv = DVec2::new((x as f64 + 0.5) / 5.0, -0.25); // half a row above the top
            let got = flat_lookup(&img, &flat, uv, Interp::Nearest).x;
            let (a, b) = ((x + 2) % 5, (x + 3) % 5);
            assert_eq!(got, (a + b) as f32 / 2.0, "column {x}");
        }
    }

    /// A perspective image as a world shows black outside its frame, not its edge colour.
    #[test]
    fn lens_world_is_black_outside_its_frame() {
        let world = World::Flat {
            image: Image::from_fn(8, 8, |_, _| Vec3::ONE),
            view: View::new(
                Flat::Lens(Lens::perspective(1.0, 1.0, DVec2::ZERO)),
                glam::DMat3::IDENTITY,
            ),
        };
        assert_eq!(
            world.sample(DVec3::NEG_Z, Interp::Bilinear),
            Some(Vec3::ONE)
        );
        assert_eq!(
            world.sample(DVec3::new(1.0, 0.0, -1.0), Interp::Bilinear),
            Some(Vec3::ZERO)
        );
        assert_eq!(world.sample(DVec3::Z, Interp::Bilinear), Some(Vec3::ZERO));
    }
}
