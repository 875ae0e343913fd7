//! Shadows by brute force: the world's irradiance at a point summed over every texel of a
//! cube, each texel tested for visibility by a closest-hit ray through its centre against
//! every object, with no hierarchy, culling or any-hit query: what
//! [`crate::shading::occlusion::WorldLight`] is judged by. Texel directions come from the
//! cube's projection and solid angles from the gnomonic rectangle's closed form, written here.

use glam::{DVec2, DVec3};

use crate::math::geom::{CubeFace, FaceUv};
use crate::projection::cube::dir_from_face_uv;
use crate::scene::{closest_hit, Instance};
use crate::world::cubemap::FaceTexels;

/// The solid angle of the face-plane rectangle `[a0, a1] x [b0, b1]` (face coordinates in
/// [-1, 1]) seen from the cube's centre.
fn rectangle_solid_angle(a0: f64, a1: f64, b0: f64, b1: f64) -> f64 {
    let f = |a: f64, b: f64| (a * b).atan2((1.0 + a * a + b * b).sqrt());
    f(a1, b1) - f(a0, b1) - f(a1, b0) + f(a0, b0)
}

/// `sum L max(0, n . w) dW` over the texels of `world` whose centre direction `w` no object
/// meets from `p` (all of them with `objects` empty), per channel.
pub fn unhidden_irradiance<T: FaceTexels>(
    world: &T,
    p: DVec3,
    n: DVec3,
    objects: &[Instance],
) -> DVec3 {
    let size = world.size();
    let at = |i: usize| 2.0 * i as f64 / size as f64 - 1.0;
    let mut sum = DVec3::ZERO;
    for face in CubeFace::ALL {
        for y in 0..world.rows(face) {
            for x in 0..size {
                let uv = DVec2::new(
                    (x as f64 + 0.5) / size as f64,
                    (y as f64 + 0.5) / size as f64,
                );
                let w = dir_from_face_uv(FaceUv { face, uv });
                let cos = n.dot(w);
                if cos <= 0.0 || closest_hit(objects, p, w).is_some() {
                    continue;
                }
                let omega = rectangle_solid_angle(at(x), at(x + 1), at(y), at(y + 1));
                sum += world.stored(face, x, y).as_dvec3() * (omega * cos);
            }
        }
    }
    sum
}
