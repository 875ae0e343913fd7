//! The light the other objects hide from a diffuse object, kept for a frame: a sphere's by
//! its normal ([`SphereOcclusion`]), a mesh's at its vertices ([`MeshOcclusion`]).

use std::sync::OnceLock;

use glam::DVec3;

use crate::math::geom::FaceUv;
use crate::projection::cube::{dir_from_face_uv, face_uv_from_dir};
use crate::scene::{Instance, Shape, SurfaceHit};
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

/// A diffuse mesh's hidden light at its vertices (each at its position and with its normal
/// at mid-shutter, made on first use), interpolated over a triangle by the hit's barycentric
/// weights: the light the other objects hide changes smoothly over a surface, at the scale of
/// the world's light's texels, far more slowly than from sample to sample. Each vertex keeps
/// both sides: the front of its normal and, for hits seen from the back (inner faces,
/// concave folds), the reversed normal.
pub(super) struct MeshOcclusion {
    id: usize,
    vertices: Vec<[OnceLock<DVec3>; 2]>,
}

impl MeshOcclusion {
    /// The cache of object `id`, a mesh with `vertices` vertices.
    pub(super) fn new(id: usize, vertices: usize) -> MeshOcclusion {
        MeshOcclusion {
            id,
            vertices: (0..vertices)
                .map(|_| [OnceLock::new(), OnceLock::new()])
                .collect(),
        }
    }

    /// The light the objects of `placed` (at mid-shutter) other than this one hide at `hit`
    /// (on this mesh, at the hit's own time), or `None` where the hit is not on a mesh.
    pub(super) fn at(
        &self,
        hit: &SurfaceHit,
        light: &WorldLight,
        placed: &[Instance],
    ) -> Option<DVec3> {
        let (triangle, weights, back) = hit.mesh_corners()?;
        let me = &placed[self.id];
        let Shape::Mesh(m) = &me.shape else {
            return None;
        };
        let corners = m.mesh.triangles.get(triangle)?;
        let mut sum = DVec3::ZERO;
        for (&v, w) in corners.iter().zip(weights) {
            let v = v as usize;
            let h = self.vertices.get(v)?[usize::from(back)].get_or_init(|| {
                let p = me.world_point(m.mesh.positions[v].as_dvec3());
                let nv = me.world_normal(m.mesh.normals[v].as_dvec3());
                let nv = if back { -nv } else { nv };
                let others = placed.iter().filter(|o| o.id != self.id);
                light.hidden_by(p, nv, others)
            });
            sum += *h * w;
        }
        Some(sum)
    }
}

/// A diffuse object's hidden light for a frame, kept by what its shape allows.
pub(super) enum Occlusion {
    Sphere(SphereOcclusion),
    Mesh(MeshOcclusion),
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use glam::{DQuat, Vec3};

    use super::*;
    use crate::scene::mesh::TriMesh;
    use crate::scene::{MeshShape, Placement};
    use crate::world::CubeMap;

    /// A UV sphere of `n` rings (2n segments), unit radius, smooth normals.
    fn uv_sphere(n: usize) -> TriMesh {
        let (mut positions, mut triangles) = (vec![], vec![]);
        for i in 0..=n {
            let theta = std::f32::consts::PI * i as f32 / n as f32;
            for j in 0..2 * n {
                let phi = std::f32::consts::PI * j as f32 / n as f32;
                positions.push(Vec3::new(
                    theta.sin() * phi.cos(),
                    theta.cos(),
                    theta.sin() * phi.sin(),
                ));
            }
        }
        let at = |i: usize, j: usize| (i * 2 * n + j % (2 * n)) as u32;
        for i in 0..n {
            for j in 0..2 * n {
                triangles.push([at(i, j), at(i + 1, j + 1), at(i + 1, j)]);
                triangles.push([at(i, j), at(i, j + 1), at(i + 1, j + 1)]);
            }
        }
        TriMesh {
            normals: positions.clone(),
            positions,
            triangles,
        }
    }

    /// The hidden light a mesh keeps at its vertices, read at hits all over it, against the
    /// light computed where each hit lies: a turned, moved and scaled mesh beside a blocking
    /// ball under a sky with a bright patch. The two agree to within what interpolation
    /// between vertices loses where the shadow is smooth; a mistaken vertex, transform or
    /// side would be off by the hidden light itself.
    #[test]
    fn a_mesh_keeps_its_hidden_light_at_its_vertices() {
        let mut world = CubeMap::new(16, false);
        for (k, face) in world.faces.iter_mut().enumerate() {
            for (i, px) in face.pixels.iter_mut().enumerate() {
                *px = Vec3::splat(0.2 + (k * 7 + i) as f32 % 5.0 * 0.05);
            }
        }
        let light = WorldLight::new(&world);
        let mesh = Shape::Mesh(Arc::new(MeshShape::new(uv_sphere(48))));
        let me = Instance::new(
            mesh,
            0,
            &Placement {
                position: DVec3::new(0.3, 0.1, -0.2),
                rotation: DQuat::from_rotation_y(0.7) * DQuat::from_rotation_x(0.3),
                scale: DVec3::splat(0.5),
            },
        );
        let ball = Instance::new(
            Shape::Sphere { radius: 0.4 },
            1,
            &Placement {
                position: DVec3::new(1.4, 0.3, -0.2),
                ..Placement::IDENTITY
            },
        );
        let placed = [me.clone(), ball];
        let cache = MeshOcclusion::new(0, 49 * 96);
        let (mut worst, mut hidden_most, mut hits) = (0.0f64, 0.0f64, 0);
        for k in 0..400 {
            // Rays from all round at the mesh's centre.
            let z = 1.0 - 2.0 * (k as f64 + 0.5) / 400.0;
            let a = k as f64 * 2.399963;
            let r = (1.0 - z * z).sqrt();
            let from = DVec3::new(0.3, 0.1, -0.2) + DVec3::new(r * a.cos(), z, r * a.sin()) * 3.0;
            let Some(hit) = me.intersect(
                from,
                (DVec3::new(0.3, 0.1, -0.2) - from).normalize(),
                f64::INFINITY,
            ) else {
                continue;
            };
            hits += 1;
            let kept = cache.at(&hit, &light, &placed).expect("a mesh hit");
            let exact = light.hidden_by(hit.point, hit.normal, placed[1..].iter());
            hidden_most = hidden_most.max(exact.max_element());
            worst = worst.max((kept - exact).abs().max_element());
        }
        let open = light.irradiance(DVec3::X).max_element();
        assert!(hits > 350, "{hits} hits");
        assert!(
            hidden_most > 0.05 * open,
            "the ball hides {hidden_most} of {open}"
        );
        assert!(
            worst < 0.1 * hidden_most,
            "kept against exact: off by {worst}, the most hidden {hidden_most}"
        );
    }
}
