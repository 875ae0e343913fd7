//! Baking: a flat or function world resampled into a cube projection, so that mip-mapped
//! filters can read it.

use glam::{DVec2, Vec3};
use rayon::prelude::*;

use super::{CubeMap, Interp, World};
use crate::math::geom::{FaceSet, FaceUv};
use crate::projection::cube::dir_from_face_uv;

/// Bakes `world` into a cube of face edge `n` (only the faces in `faces`; the others stay
/// black), each texel the mean of a 2x2 grid of lookups (bilinear for images, exact for
/// functions).
pub fn bake(world: &World, n: usize, faces: FaceSet) -> CubeMap {
    let mut cube = CubeMap::new(n, false);
    for face in faces.iter() {
        let img = &mut cube.faces[face.index()];
        img.pixels
            .par_chunks_mut(n)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, px) in row.iter_mut().enumerate() {
                    let mut sum = Vec3::ZERO;
                    for (sx, sy) in [(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.75, 0.75)] {
                        let uv = DVec2::new((x as f64 + sx) / n as f64, (y as f64 + sy) / n as f64);
                        let d = dir_from_face_uv(FaceUv { face, uv });
                        sum += world.sample(d, Interp::Bilinear).unwrap_or(Vec3::ZERO);
                    }
                    *px = sum * 0.25;
                }
            });
    }
    cube
}
