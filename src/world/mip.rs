//! Mip pyramids of cube and half-cube projections, one pyramid per face.
//!
//! Each level is a [`CubeMap`] of half the face edge (rounded up), so the seamless cross-face
//! fetch of `CubeMap` serves every level: all faces of a level share one texel grid that meets
//! exactly at the cube edges, and a footprint that crosses an edge reads the neighbouring
//! face's texels of the same level. A coarse texel is the solid-angle-weighted mean of the
//! finer texels it covers (exact per-texel solid angles; odd sizes split a fine texel by area fraction),
//! so a level holds the true average radiance over each of its texels' solid angles.

use glam::Vec3;
use rayon::prelude::*;

use super::cubemap::CubeMap;
use super::image::Image;
use crate::math::geom::FaceSet;

/// A cube's mip levels, from level `first` of a pyramid whose level 0 has face edge `n0` down
/// to 1 x 1 faces: `levels[k]` is level `first + k` (all of them, `first` 0, unless planning
/// found that the frames read only coarser ones).
#[derive(Clone, Debug)]
pub struct MipCube {
    pub levels: Vec<CubeMap>,
    /// The faces that were built (planning may leave some out).
    pub faces: FaceSet,
    /// The level that `levels[0]` is.
    pub first: usize,
    /// The face edge of level 0 (which may not be held).
    pub n0: usize,
}

/// The face edges of a pyramid whose level 0 has edge `n`: each level halves the edge,
/// rounding up (OpenEXR's `RoundingMode::Up`), down to 1.
pub fn level_sizes(n: usize) -> Vec<usize> {
    let mut sizes = vec![n];
    while let Some(&k) = sizes.last().filter(|&&k| k > 1) {
        sizes.push(k.div_ceil(2));
    }
    sizes
}

impl MipCube {
    /// Builds every level down to 1 x 1 faces.
    pub fn build(base: CubeMap) -> MipCube {
        Self::build_faces(base, FaceSet::ALL)
    }

    /// Builds the levels of the faces in `faces` only (the others stay black at every level):
    /// what planning asks for when a shot reads part of the world.
    pub fn build_faces(base: CubeMap, faces: FaceSet) -> MipCube {
        let n0 = base.size;
        MipCube {
            levels: halvings(base, faces, usize::MAX),
            faces,
            first: 0,
            n0,
        }
    }

    /// Drops the levels finer than level `first` (a render that reads only coarser ones).
    pub fn keep_from(mut self, first: usize) -> MipCube {
        let drop = first
            .saturating_sub(self.first)
            .min(self.levels.len().saturating_sub(1));
        self.levels.drain(..drop);
        self.first += drop;
        self
    }

    pub fn base(&self) -> &CubeMap {
        &self.levels[0]
    }

    /// Bytes of texel memory over all levels, of the faces that were built (faces left out are
    /// never written, so their zeroed pages are never made resident).
    pub fn bytes(&self) -> usize {
        let per_face =
            |c: &CubeMap| -> usize { self.faces.iter().map(|f| c.face(f).bytes()).sum() };
        self.levels.iter().map(per_face).sum()
    }
}

/// `base` and the levels halved from it, `count` levels in all at most (down to 1 x 1 faces).
pub fn halvings(base: CubeMap, faces: FaceSet, count: usize) -> Vec<CubeMap> {
    let mut levels = vec![base];
    while levels.len() < count && levels.last().is_some_and(|l| l.size > 1) {
        let next = downsample(levels.last().expect("non-empty"), faces);
        levels.push(next);
    }
    levels
}

/// Solid angle of the part of a face plane between face coordinates (a0, b0) and (a1, b1):
/// the integral of (1 + a^2 + b^2)^(-3/2) over the rectangle.
pub fn plane_solid_angle(a0: f64, b0: f64, a1: f64, b1: f64) -> f64 {
    let f = |a: f64, b: f64| (a * b / (1.0 + a * a + b * b).sqrt()).atan();
    f(a1, b1) - f(a0, b1) - f(a1, b0) + f(a0, b0)
}

/// Solid angle of texel (x, y) of a face of edge `n` (the face plane's corner grid).
pub fn texel_solid_angle(n: usize, x: usize, y: usize) -> f64 {
    let corner = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    plane_solid_angle(corner(x), corner(y), corner(x + 1), corner(y + 1))
}

/// For each coarse cell of `m` cells over `n` fine cells: the fine cells it covers and the
/// fraction of each covered.
fn overlaps(n: usize, m: usize) -> Vec<Vec<(usize, f64)>> {
    (0..m)
        .map(|c| {
            let (lo, hi) = (
                c as f64 * n as f64 / m as f64,
                (c + 1) as f64 * n as f64 / m as f64,
            );
            (lo.floor() as usize..(hi.ceil() as usize).min(n))
                .filter_map(|i| {
                    let w = (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
                    (w > 0.0).then_some((i, w))
                })
                .collect()
        })
        .collect()
}

/// The next coarser level of a cube.
fn downsample(fine: &CubeMap, faces: FaceSet) -> CubeMap {
    let n = fine.size;
    let m = n.div_ceil(2);
    let mut coarse = CubeMap::new(m, fine.half);
    let ov = overlaps(n, m);
    // Exact solid angle of every fine texel, from the corner grid of the face plane.
    let omega: Vec<f64> = (0..n * n)
        .map(|k| texel_solid_angle(n, k % n, k / n))
        .collect();
    for face in faces.iter() {
        let src = fine.face(face);
        let dst: &mut Image = &mut coarse.faces[face.index()];
        let w = dst.width;
        if w == 0 {
            continue;
        }
        dst.pixels
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(cy, row)| {
                for (cx, px) in row.iter_mut().enumerate() {
                    let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f64);
                    for &(fy, oy) in &ov[cy] {
                        if fy >= src.height {
                            continue; // below a half-cube's horizon: no data
                        }
                        for &(fx, ox) in &ov[cx] {
                            let wt = ox * oy * omega[fy * n + fx];
                            sum += src.get(fx, fy) * wt as f32;
                            wsum += wt;
                        }
                    }
                    *px = if wsum > 0.0 {
                        sum / wsum as f32
                    } else {
                        Vec3::ZERO
                    };
                }
            });
    }
    coarse
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::geom::CubeFace;

    #[test]
    fn face_solid_angles_sum_to_the_sphere() {
        // A whole face is 4 pi / 6; a quarter face (one quadrant) is pi / 6.
        let face = plane_solid_angle(-1.0, -1.0, 1.0, 1.0);
        assert!((face - 4.0 * std::f64::consts::PI / 6.0).abs() < 1e-12);
        let q = plane_solid_angle(0.0, 0.0, 1.0, 1.0);
        assert!((q - std::f64::consts::PI / 6.0).abs() < 1e-12);
    }

    #[test]
    fn level_sizes_halve_rounding_up() {
        assert_eq!(level_sizes(8), [8, 4, 2, 1]);
        assert_eq!(level_sizes(13), [13, 7, 4, 2, 1]);
        assert_eq!(level_sizes(1), [1]);
    }

    #[test]
    fn overlaps_cover_each_fine_cell_once() {
        for (n, m) in [(8, 4), (7, 4), (5, 3), (1, 1), (3, 2)] {
            let ov = overlaps(n, m);
            let mut cover = vec![0.0; n];
            for cell in &ov {
                for &(i, w) in cell {
                    cover[i] += w;
                }
            }
            assert!(
                cover.iter().all(|c| (c - 1.0).abs() < 1e-12),
                "{n}->{m}: {cover:?}"
            );
        }
    }

    /// A level keeps the solid-angle-weighted mean of the world: the integral of radiance over
    /// the sphere is the same at every level.
    #[test]
    fn every_level_keeps_the_integral() {
        for n in [16usize, 13] {
            let mut cube = CubeMap::new(n, false);
            for f in CubeFace::ALL {
                cube.faces[f.index()] = Image::from_fn(n, n, |x, y| {
                    Vec3::splat(((x * 7 + y * 3 + f.index() * 5) % 11) as f32)
                });
            }
            let mip = MipCube::build(cube);
            let integral = |c: &CubeMap| {
                let k = c.size;
                let mut s = 0.0;
                for f in CubeFace::ALL {
                    for y in 0..k {
                        for x in 0..k {
                            let w = texel_solid_angle(k, x, y);
                            s += c.face(f).get(x, y).x as f64 * w;
                        }
                    }
                }
                s
            };
            let i0 = integral(mip.base());
            for (k, l) in mip.levels.iter().enumerate() {
                let ik = integral(l);
                // Exact for even sizes; odd sizes split a fine texel's solid angle by its area
                // fractions, which is right to first order.
                let tol = if n.is_power_of_two() { 1e-6 } else { 1e-4 };
                assert!((ik / i0 - 1.0).abs() < tol, "n={n} level {k}: {ik} vs {i0}");
            }
            assert_eq!(mip.levels.last().unwrap().size, 1);
        }
    }
}
