//! TEMPORARY stand-in for the diffuse illumination map (replaced by the real one).

use glam::{DVec2, DVec3, Vec3};

use crate::math::geom::{CubeFace, FaceUv};
use crate::projection::cube::dir_from_face_uv;
use crate::world::cubemap::FaceTexels;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum DiffuseMethod {
    Brute,
    Sh9,
    #[default]
    Direct,
}

pub struct DiffuseMap {
    texels: Vec<(DVec3, Vec3)>,
}

impl DiffuseMap {
    pub fn compute<T: FaceTexels + Sync>(
        world: &T,
        _method: DiffuseMethod,
        _size: usize,
    ) -> DiffuseMap {
        let n = world.size();
        let step = (n / 16).max(1);
        let mut texels = vec![];
        for face in CubeFace::ALL {
            for y in (0..world.rows(face)).step_by(step) {
                for x in (0..n).step_by(step) {
                    let uv = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                    let d = dir_from_face_uv(FaceUv { face, uv });
                    let c = |i: usize| 2.0 * (i.min(n)) as f64 / n as f64 - 1.0;
                    let w =
                        crate::world::mip::plane_solid_angle(c(x), c(y), c(x + step), c(y + step))
                            / std::f64::consts::PI;
                    texels.push((d * w, world.stored(face, x, y)));
                }
            }
        }
        DiffuseMap { texels }
    }

    pub fn eval(&self, n: DVec3) -> Vec3 {
        let mut s = Vec3::ZERO;
        for (d, l) in &self.texels {
            let c = n.dot(*d);
            if c > 0.0 {
                s += *l * c as f32;
            }
        }
        s
    }
}
