//! The sampler's pyramid: every mip level's faces stored with a border of their
//! neighbours' texels (as seamless GPU cube maps are), so that the filters' inner loops read
//! across a cube edge as they read inside a face, by index, and leave a face only for taps
//! beyond the border.
//!
//! A border texel holds exactly what [`seamless_texel`] reads there (the neighbouring face at
//! the direction of the texel's centre), so padding changes no value, only the cost.

use glam::{Vec3, Vec4};

use crate::math::geom::{CubeFace, FaceSet, FaceUv};
use crate::world::cubemap::{face_dims, nearest_texel, seamless_texel, FaceTexels};
use crate::world::image::bilinear;
use crate::world::{BelowHorizon, CubeMap, Lookup, MipCube};

/// Texels of border stored around every face of every level. EWA footprints at their level
/// reach about three texels from their centre (a minor semi-axis of 1.4 to 2.8 texels, round
/// ones); longer ones read the rest through [`seamless_texel`].
pub const BORDER: usize = 4;

/// One face with its border: `(width + 2 BORDER) x (rows + 2 BORDER)` texels, row-major;
/// no texels at all for a face that was not built (it reads as black, as in [`CubeMap`]).
/// A texel is stored as (r, g, b, 1), a vector register's four lanes, so that a filter's
/// weighted sum `sum += texel * weight` is one vector multiply and add and carries the sum of
/// the weights in its fourth lane (lane by lane the same sums as four scalar ones).
#[derive(Clone, Debug, Default)]
struct Padded {
    rows: usize,
    stride: usize,
    pixels: Vec<Vec4>,
}

/// One mip level of a cube or half-cube, its faces padded.
#[derive(Clone, Debug)]
pub struct Level {
    pub size: usize,
    /// `size` as a float, what the filters scale face coordinates by.
    pub edge: f64,
    pub half: bool,
    faces: [Padded; 6],
}

impl FaceTexels for Level {
    fn size(&self) -> usize {
        self.size
    }
    fn half(&self) -> bool {
        self.half
    }
    fn rows(&self, f: CubeFace) -> usize {
        self.faces[f.index()].rows
    }
    #[inline]
    fn stored(&self, f: CubeFace, x: usize, y: usize) -> Vec3 {
        let p = &self.faces[f.index()];
        p.pixels
            .get((y + BORDER) * p.stride + x + BORDER)
            .map_or(Vec3::ZERO, |t| t.truncate())
    }
}

impl Level {
    /// The level of `cube`, its faces in `faces` padded (others left empty, read as black).
    pub fn pad(cube: &CubeMap, faces: FaceSet) -> Level {
        let b = BORDER as isize;
        let pad = |f: CubeFace| {
            let (w, h) = face_dims(cube.size, cube.half, f);
            if w == 0 || !faces.contains(f) {
                return Padded {
                    rows: h,
                    stride: w + 2 * BORDER,
                    pixels: vec![],
                };
            }
            let stride = w + 2 * BORDER;
            let mut pixels = Vec::with_capacity(stride * (h + 2 * BORDER));
            for y in -b..h as isize + b {
                for x in -b..w as isize + b {
                    pixels.push(seamless_texel(cube, f, x, y).extend(1.0));
                }
            }
            Padded {
                rows: h,
                stride,
                pixels,
            }
        };
        Level {
            size: cube.size,
            edge: cube.size as f64,
            half: cube.half,
            faces: CubeFace::ALL.map(pad),
        }
    }

    /// Texel (x, y) of `face`, where x and y may lie beyond the face: from the border where
    /// it reaches, else through [`seamless_texel`].
    #[inline]
    pub fn texel(&self, face: CubeFace, x: isize, y: isize) -> Vec3 {
        let p = &self.faces[face.index()];
        let (px, py) = (x + BORDER as isize, y + BORDER as isize);
        if px >= 0 && py >= 0 && (px as usize) < p.stride && (py as usize) < p.rows + 2 * BORDER {
            p.pixels
                .get(py as usize * p.stride + px as usize)
                .map_or(Vec3::ZERO, |t| t.truncate())
        } else {
            seamless_texel(self, face, x, y)
        }
    }

    /// Whether every texel of the box `x0..=x1, y0..=y1` of `face` is stored (in the face or
    /// its border), so that [`Level::row`] can read it.
    #[inline]
    pub fn holds(&self, face: CubeFace, x0: i64, x1: i64, y0: i64, y1: i64) -> bool {
        let p = &self.faces[face.index()];
        let b = BORDER as i64;
        !p.pixels.is_empty()
            && x0 >= -b
            && y0 >= -b
            && x1 + b < p.stride as i64
            && y1 + b < (p.rows + 2 * BORDER) as i64
    }

    /// Row `y` of `face` with its border, and the offset of column 0 in it: texel (x, y) is
    /// `row[x + offset]` for x within the border, as (r, g, b, 1).
    #[inline]
    pub fn row(&self, face: CubeFace, y: i64) -> (&[Vec4], i64) {
        let p = &self.faces[face.index()];
        let start = (y + BORDER as i64) as usize * p.stride;
        (&p.pixels[start..start + p.stride], BORDER as i64)
    }

    /// Stored texel (x, y) of a face (not beyond it).
    #[inline]
    pub fn get(&self, face: CubeFace, x: usize, y: usize) -> Vec3 {
        self.stored(face, x, y)
    }

    /// Stored rows of a face.
    pub fn rows(&self, face: CubeFace) -> usize {
        self.faces[face.index()].rows
    }

    /// Bilinear interpolation of the four texels around `p`, across edges as [`Level::texel`].
    pub fn bilinear(&self, p: FaceUv) -> Vec3 {
        let n = self.edge;
        bilinear(p.uv.x * n, p.uv.y * n, |x, y| self.texel(p.face, x, y))
    }

    /// The stored texel containing `p`.
    pub fn nearest(&self, p: FaceUv) -> Vec3 {
        nearest_texel(self, p)
    }

    /// Where a lookup in direction `d` reads, after the half-cube policy.
    pub fn locate(&self, d: glam::DVec3, below: BelowHorizon) -> Lookup {
        crate::world::cubemap::locate(self.half, d, below)
    }

    /// Bytes of texel memory, borders included.
    pub fn bytes(&self) -> usize {
        self.faces
            .iter()
            .map(|p| std::mem::size_of_val(p.pixels.as_slice()))
            .sum()
    }
}

/// A mip pyramid of padded levels: `levels[k]` is level `first + k` of a pyramid whose
/// level 0 has face edge `n0` (see [`MipCube`]).
pub struct Pyramid {
    pub levels: Vec<Level>,
    /// The faces that were built (planning may leave some out).
    pub faces: FaceSet,
    pub first: usize,
    pub n0: usize,
}

impl Pyramid {
    /// Pads every level of `mip`, dropping each unpadded level once its padded copy is made.
    pub fn from_mip(mip: MipCube) -> Pyramid {
        let faces = mip.faces;
        let levels = mip
            .levels
            .into_iter()
            .map(|l| Level::pad(&l, faces))
            .collect();
        Pyramid {
            levels,
            faces,
            first: mip.first,
            n0: mip.n0,
        }
    }

    /// The finest level held.
    pub fn base(&self) -> &Level {
        &self.levels[0]
    }

    /// Level `k` of the whole pyramid (0 the finest), clamped to the levels held.
    #[inline]
    pub fn level(&self, k: usize) -> &Level {
        &self.levels[k.saturating_sub(self.first).min(self.levels.len() - 1)]
    }

    /// The index (in the whole pyramid) of the coarsest level.
    pub fn last(&self) -> usize {
        self.first + self.levels.len() - 1
    }

    /// Bytes of texel memory over all levels (borders included) of the faces built.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Level::bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    /// Every texel a filter can ask for, within the border and beyond it, on full cubes and
    /// half-cubes of even and odd sizes, is the seamless fetch of the unpadded cube.
    #[test]
    fn padded_texels_are_the_seamless_fetch() {
        for (n, half) in [
            (8usize, false),
            (7, false),
            (8, true),
            (5, true),
            (1, false),
        ] {
            let mut cube = CubeMap::new(n, half);
            for f in CubeFace::ALL {
                let img = &mut cube.faces[f.index()];
                for y in 0..img.height {
                    for x in 0..img.width {
                        img.set(x, y, Vec3::new(x as f32, y as f32, f.index() as f32));
                    }
                }
            }
            let level = Level::pad(&cube, FaceSet::ALL);
            let reach = BORDER as isize + 3;
            for f in CubeFace::ALL {
                if cube.face(f).width == 0 {
                    continue;
                }
                for y in -reach..n as isize + reach {
                    for x in -reach..n as isize + reach {
                        assert_eq!(
                            level.texel(f, x, y),
                            cube.texel(f, x, y),
                            "n {n} half {half} {f:?} ({x}, {y})"
                        );
                    }
                }
                let p = FaceUv {
                    face: f,
                    uv: DVec2::new(0.01, 0.3),
                };
                assert_eq!(level.bilinear(p), cube.bilinear(p));
                assert_eq!(level.nearest(p), cube.nearest(p));
            }
        }
    }
}
