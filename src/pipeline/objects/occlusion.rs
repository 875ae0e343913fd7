//! The light the other objects hide from a diffuse sphere, kept by the sphere's normal for
//! a frame ([`SphereOcclusion`]).

use std::sync::OnceLock;

use glam::DVec3;

use crate::math::geom::FaceUv;
use crate::projection::cube::{dir_from_face_uv, face_uv_from_dir};
use crate::scene::Instance;
use crate::shading::occlusion::{WorldLight, LIGHT_EDGE};

/// A diffuse sphere's hidden light by its normal: at the vertices of a grid of
/// [`SPHERE_GRID`] cells a side on each face of the cube of normals, each made on first use
/// (at the point of the sphere with that normal, the objects placed at mid-shutter), read
/// bilinearly within a face. The light the others hide from a sphere changes smoothly over
/// it, at the scale of the world's light's texels (as many a face), so a frame asks for a few
/// thousand points rather than one per sample.
pub(super) struct SphereOcclusion {
    id: usize,
    centre: DVec3,
    radius: f64,
    vertices: Vec<OnceLock<DVec3>>,
}

/// The grid's cells a face side: the world's light's own ([`LIGHT_EDGE`]).
pub const SPHERE_GRID: usize = LIGHT_EDGE;

impl SphereOcclusion {
    /// The cache of object `id`, a sphere of `radius` about `centre` at mid-shutter.
    pub(super) fn new(id: usize, centre: DVec3, radius: f64) -> SphereOcclusion {
        let m = SPHERE_GRID + 1;
        SphereOcclusion {
            id,
            centre,
            radius,
            vertices: (0..6 * m * m).map(|_| OnceLock::new()).collect(),
        }
    }

    /// The light the objects of `placed` other than this one hide at normal `n`.
    pub(super) fn at(&self, n: DVec3, light: &WorldLight, placed: &[Instance]) -> DVec3 {
        let (g, m) = (SPHERE_GRID, SPHERE_GRID + 1);
        let p = face_uv_from_dir(n);
        let (x, y) = (
            (p.uv.x * g as f64).clamp(0.0, g as f64),
            (p.uv.y * g as f64).clamp(0.0, g as f64),
        );
        let (i, j) = ((x as usize).min(g - 1), (y as usize).min(g - 1));
        let (fx, fy) = (x - i as f64, y - j as f64);
        let face = p.face;
        let v = |i: usize, j: usize| {
            *self.vertices[(face.index() * m + j) * m + i].get_or_init(|| {
                let uv = glam::DVec2::new(i as f64, j as f64) / g as f64;
                let nv = dir_from_face_uv(FaceUv { face, uv });
                let others = placed.iter().filter(|o| o.id != self.id);
                light.hidden_by(self.centre + nv * self.radius, nv, others)
            })
        };
        let top = v(i, j) * (1.0 - fx) + v(i + 1, j) * fx;
        let bottom = v(i, j + 1) * (1.0 - fx) + v(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}
