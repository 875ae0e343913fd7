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

/// What [`frame_to_frame`] finds: the largest change of the shadow from one frame to the
/// next, over how many ground points, how many of them in shadow (below 0.95 in the first).
#[derive(Clone, Copy, Debug)]
pub struct Flicker {
    pub worst: f32,
    pub points: usize,
    pub shaded: usize,
}

/// The shadow at fixed points of the ground y = `ground` (a 41 x 41 lattice 10 cm apart
/// about the origin) frame by frame: each frame is the view and eye that saw it and its
/// `width x height` shadow layer (one channel), read bilinearly where that frame sees the
/// point. Points near the frame's edge, and points where the shadow changes by more than
/// `slope` to a neighbouring pixel in any frame (its edges), are left out.
pub fn frame_to_frame(
    frames: &[(&crate::projection::View, DVec3, &[f32])],
    width: usize,
    height: usize,
    ground: f64,
    slope: f32,
) -> Flicker {
    let (w, h) = (width, height);
    let read = |layer: &[f32], uv: DVec2| -> Option<f32> {
        let (fx, fy) = (uv.x * w as f64 - 0.5, uv.y * h as f64 - 0.5);
        if !(fx >= 1.0 && fy >= 1.0 && fx < w as f64 - 2.0 && fy < h as f64 - 2.0) {
            return None;
        }
        let (x0, y0) = (fx as usize, fy as usize);
        let (tx, ty) = ((fx - x0 as f64) as f32, (fy - y0 as f64) as f32);
        let v = |x: usize, y: usize| layer[y * w + x];
        let top = v(x0, y0) * (1.0 - tx) + v(x0 + 1, y0) * tx;
        let bottom = v(x0, y0 + 1) * (1.0 - tx) + v(x0 + 1, y0 + 1) * tx;
        Some(top * (1.0 - ty) + bottom * ty)
    };
    let mut out = Flicker {
        worst: 0.0,
        points: 0,
        shaded: 0,
    };
    for i in 0..41 {
        for j in 0..41 {
            let p = DVec3::new(-2.0 + 0.1 * i as f64, ground, -2.0 + 0.1 * j as f64);
            let seen: Option<Vec<(f32, f32)>> = frames
                .iter()
                .map(|(view, eye, layer)| {
                    let uv = view.uv_from_dir(p - *eye)?;
                    let at = read(layer, uv)?;
                    // How fast the shadow changes there: the largest step to a neighbour.
                    let step = DVec2::new(1.0 / w as f64, 1.0 / h as f64);
                    let change = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                        .iter()
                        .filter_map(|&(a, b)| read(layer, uv + step * DVec2::new(a, b)))
                        .map(|v| (v - at).abs())
                        .fold(0.0f32, f32::max);
                    Some((at, change))
                })
                .collect();
            let Some(seen) = seen else { continue };
            if seen.iter().any(|&(_, change)| change > slope) {
                continue;
            }
            out.points += 1;
            out.shaded += usize::from(seen[0].0 < 0.95);
            for pair in seen.windows(2) {
                out.worst = out.worst.max((pair[1].0 - pair[0].0).abs());
            }
        }
    }
    out
}
