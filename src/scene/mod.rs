//! Near objects: shapes (spheres, planes, triangle meshes) placed in the world by a
//! [`Placement`], and ray intersection against them, with what shading needs of a hit: the
//! point, the geometric and shading normals, and how the shading normal changes as the hit
//! point moves (for ray differentials). Nothing here reads files or knows about materials;
//! [`crate::io`] loads meshes, [`crate::shading`] colours what a ray hits.
//!
//! Rays are in world space, from the camera's position, with unit directions, so a hit's `t`
//! is its distance from the camera in metres. An object is intersected in its own space (the
//! ray taken through the inverse placement, its direction not renormalised, so `t` is the
//! same in both spaces).

pub mod bvh;
pub mod mesh;

use std::sync::Arc;

use glam::{DMat3, DQuat, DVec2, DVec3};

use bvh::Bvh;
use mesh::TriMesh;

/// A triangle mesh with its BVH, built once and shared by every object that shows it.
pub struct MeshShape {
    pub mesh: TriMesh,
    pub bvh: Bvh,
}

impl MeshShape {
    pub fn new(mesh: TriMesh) -> MeshShape {
        let bvh = Bvh::new(&mesh);
        MeshShape { mesh, bvh }
    }
}

impl std::fmt::Debug for MeshShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "MeshShape({} vertices, {} triangles)",
            self.mesh.positions.len(),
            self.mesh.triangles.len()
        )
    }
}

/// What an object is, in its own space (metres, +Y up).
#[derive(Clone, Debug)]
pub enum Shape {
    /// Centred at the origin.
    Sphere {
        radius: f64,
    },
    /// Centred at the origin in the XZ plane, facing +Y; `size` is its extent along X and Z.
    Plane {
        size: DVec2,
    },
    Mesh(Arc<MeshShape>),
}

impl Shape {
    /// Centre and radius of a sphere holding the shape, in its own space.
    pub fn bounding_sphere(&self) -> (DVec3, f64) {
        match self {
            Shape::Sphere { radius } => (DVec3::ZERO, *radius),
            Shape::Plane { size } => (DVec3::ZERO, 0.5 * size.length()),
            Shape::Mesh(m) => {
                let (lo, hi) = m.bvh.bounds();
                let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
                ((lo + hi) * 0.5, (hi - lo).length() * 0.5)
            }
        }
    }
}

/// Where an object stands at one time: world_from_object = translate(position) *
/// rotate(rotation) * scale(scale).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Placement {
    pub position: DVec3,
    pub rotation: DQuat,
    /// Positive on every axis (shot files refuse zero and negative scales).
    pub scale: DVec3,
}

impl Placement {
    pub const IDENTITY: Placement = Placement {
        position: DVec3::ZERO,
        rotation: DQuat::IDENTITY,
        scale: DVec3::ONE,
    };
}

/// An object placed for one time, ready to intersect.
#[derive(Clone, Debug)]
pub struct Instance {
    pub shape: Shape,
    /// Which object of the scene this is (an index the caller keeps, e.g. into materials).
    pub id: usize,
    /// Object-space vector from world-space vector: S^-1 R^T.
    object_from_world: DMat3,
    /// World-space normal from object-space normal: the inverse transpose, R S^-1.
    normal_to_world: DMat3,
    position: DVec3,
    /// The bounding sphere in world space.
    pub centre: DVec3,
    pub radius: f64,
    /// A sphere under a uniform scale: the bounding sphere is the sphere itself, intersected
    /// in world space; holds the scale.
    round: Option<f64>,
}

/// Why a hit's normal is what it is, kept to differentiate it.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Local {
    /// Unscaled object-space normal = point / radius.
    Sphere {
        radius: f64,
    },
    Plane,
    /// Edges of the hit triangle and its vertex normals' differences, in object space; the
    /// triangle and the hit's barycentric coordinates (of its second and third vertices).
    Mesh {
        triangle: u32,
        u: f64,
        v: f64,
        e1: DVec3,
        e2: DVec3,
        dn1: DVec3,
        dn2: DVec3,
    },
}

/// A ray's closest hit on an instance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Distance from the ray's origin along its (unit) direction.
    pub t: f64,
    pub point: DVec3,
    /// Unit geometric normal (of the true surface or the triangle), world space, on the side
    /// the ray came from.
    pub geometric: DVec3,
    /// Unit shading normal (interpolated for meshes), world space, turned to the geometric
    /// normal's side.
    pub normal: DVec3,
    /// Which instance (its `id`).
    pub id: usize,
    local: Local,
    /// Length of the world-space shading normal before normalisation, and whether it was
    /// flipped to face the ray.
    normal_len: f64,
    flipped: bool,
    normal_to_world: DMat3,
    object_from_world: DMat3,
}

impl Instance {
    pub fn new(shape: Shape, id: usize, at: &Placement) -> Instance {
        let r = DMat3::from_quat(at.rotation);
        let inv_s = DMat3::from_diagonal(at.scale.recip());
        let (c, rad) = shape.bounding_sphere();
        let centre = at.position + r * (c * at.scale);
        let radius = rad * at.scale.max_element();
        let uniform = at.scale.x == at.scale.y && at.scale.y == at.scale.z;
        let round = (matches!(shape, Shape::Sphere { .. }) && uniform).then_some(at.scale.x);
        Instance {
            round,
            shape,
            id,
            object_from_world: inv_s * r.transpose(),
            normal_to_world: r * inv_s,
            position: at.position,
            centre,
            radius,
        }
    }

    /// The sphere itself (world-space centre and radius) when this is a sphere under a
    /// uniform scale.
    pub fn round_sphere(&self) -> Option<(DVec3, f64)> {
        self.round.map(|_| (self.centre, self.radius))
    }

    /// The world-space point of object-space point `p`.
    pub fn world_point(&self, p: DVec3) -> DVec3 {
        self.position + self.object_from_world.inverse() * p
    }

    /// The unit world-space normal of object-space normal `n` (zero stays zero).
    pub fn world_normal(&self, n: DVec3) -> DVec3 {
        (self.normal_to_world * n).normalize_or_zero()
    }

    /// Whether `other` stands exactly where this one does.
    pub fn same_placement(&self, other: &Instance) -> bool {
        self.position == other.position && self.object_from_world == other.object_from_world
    }

    /// Whether a ray could hit the bounding sphere at a distance below `t_max`.
    #[inline]
    pub fn may_hit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool {
        let oc = self.centre - origin;
        let along = oc.dot(dir);
        let d2 = oc.length_squared() - along * along;
        let r2 = self.radius * self.radius;
        if d2 > r2 {
            return false;
        }
        let half = (r2 - d2).max(0.0).sqrt();
        along + half > 0.0 && along - half < t_max
    }

    /// The distance to the closest hit of the ray (unit `dir`) closer than `t_max`, without
    /// the rest of the hit: what coverage needs.
    #[inline]
    pub fn distance(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<f64> {
        if self.round.is_some() {
            return ray_unit_sphere(origin - self.centre, dir, self.radius, t_max);
        }
        if !self.may_hit(origin, dir, t_max) {
            return None;
        }
        let o = self.object_from_world * (origin - self.position);
        let d = self.object_from_world * dir;
        match &self.shape {
            Shape::Mesh(m) => m
                .bvh
                .intersect(o.as_vec3(), d.as_vec3(), t_max as f32)
                .map(|h| h.t as f64),
            _ => self.object_hit(o, d, t_max).map(|h| h.0),
        }
    }

    /// Whether the object meets the ray (unit `dir`) closer than `t_max`: the shadow ray's
    /// question, which a mesh answers by [`bvh::Bvh::occluded`] without finding the closest
    /// triangle.
    #[inline]
    pub fn blocks(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool {
        if self.round.is_some() {
            return ray_unit_sphere(origin - self.centre, dir, self.radius, t_max).is_some();
        }
        if !self.may_hit(origin, dir, t_max) {
            return false;
        }
        let o = self.object_from_world * (origin - self.position);
        let d = self.object_from_world * dir;
        match &self.shape {
            Shape::Mesh(m) => m.bvh.occluded(o.as_vec3(), d.as_vec3(), t_max as f32),
            _ => self.object_hit(o, d, t_max).is_some(),
        }
    }

    /// The closest hit of the ray (unit `dir`) closer than `t_max`.
    pub fn intersect(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<SurfaceHit> {
        if let (Some(scale), Shape::Sphere { radius }) = (self.round, &self.shape) {
            let t = ray_unit_sphere(origin - self.centre, dir, self.radius, t_max)?;
            let point = origin + dir * t;
            let mut normal = ((point - self.centre) / self.radius).normalize_or_zero();
            if normal == DVec3::ZERO {
                normal = -dir;
            }
            let flipped = normal.dot(dir) > 0.0;
            if flipped {
                normal = -normal;
            }
            return Some(SurfaceHit {
                t,
                point,
                geometric: normal,
                normal,
                id: self.id,
                local: Local::Sphere { radius: *radius },
                normal_len: 1.0 / scale,
                flipped,
                normal_to_world: self.normal_to_world,
                object_from_world: self.object_from_world,
            });
        }
        if !self.may_hit(origin, dir, t_max) {
            return None;
        }
        let o = self.object_from_world * (origin - self.position);
        let d = self.object_from_world * dir;
        let (t, n_geo_obj, n_obj, local) = self.object_hit(o, d, t_max)?;
        let mut geometric = (self.normal_to_world * n_geo_obj).normalize_or_zero();
        if geometric == DVec3::ZERO {
            // A zero-area triangle: any normal facing the ray.
            geometric = -dir;
        }
        if geometric.dot(dir) > 0.0 {
            geometric = -geometric;
        }
        let m = self.normal_to_world * n_obj;
        let normal_len = m.length();
        let mut normal = if normal_len > 0.0 && normal_len.is_finite() {
            m / normal_len
        } else {
            geometric
        };
        let flipped = normal.dot(geometric) < 0.0;
        if flipped {
            normal = -normal;
        }
        Some(SurfaceHit {
            t,
            point: origin + dir * t,
            geometric,
            normal,
            id: self.id,
            local,
            normal_len,
            flipped,
            normal_to_world: self.normal_to_world,
            object_from_world: self.object_from_world,
        })
    }

    /// The hit of the object-space ray `o + t d`: its distance, the object-space geometric
    /// and (unnormalised) shading normals, and what differentiates the normal.
    fn object_hit(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<(f64, DVec3, DVec3, Local)> {
        Some(match &self.shape {
            Shape::Sphere { radius } => {
                let t = ray_sphere(o, d, *radius, t_max)?;
                let p = o + d * t;
                (t, p, p / *radius, Local::Sphere { radius: *radius })
            }
            Shape::Plane { size } => {
                if d.y == 0.0 {
                    return None;
                }
                let t = -o.y / d.y;
                if !(t > 0.0 && t < t_max) {
                    return None;
                }
                let p = o + d * t;
                if p.x.abs() > 0.5 * size.x || p.z.abs() > 0.5 * size.y {
                    return None;
                }
                (t, DVec3::Y, DVec3::Y, Local::Plane)
            }
            Shape::Mesh(m) => {
                let h = m.bvh.intersect(o.as_vec3(), d.as_vec3(), t_max as f32)?;
                let tri = m.mesh.triangles[h.triangle as usize];
                let [p0, p1, p2] = tri.map(|i| m.mesh.positions[i as usize].as_dvec3());
                let [n0, n1, n2] = tri.map(|i| m.mesh.normals[i as usize].as_dvec3());
                let (u, v) = (h.u as f64, h.v as f64);
                let (e1, e2) = (p1 - p0, p2 - p0);
                let p = p0 + e1 * u + e2 * v;
                // The distance again in f64 from the interpolated point.
                let t = (p - o).dot(d) / d.length_squared();
                let n = n0 * (1.0 - u - v) + n1 * u + n2 * v;
                let local = Local::Mesh {
                    triangle: h.triangle,
                    u,
                    v,
                    e1,
                    e2,
                    dn1: n1 - n0,
                    dn2: n2 - n0,
                };
                (t, e1.cross(e2), n, local)
            }
        })
    }
}

/// The nearer positive root of |o + t d| = r below `t_max`, for a unit `d`. The
/// discriminant is taken from the foot of the perpendicular, which keeps precision far from
/// the sphere, and the roots as q and c / q, which keeps it near.
#[inline]
fn ray_unit_sphere(o: DVec3, d: DVec3, r: f64, t_max: f64) -> Option<f64> {
    let b = o.dot(d);
    let foot = o - d * b;
    let disc = r * r - foot.length_squared();
    if disc < 0.0 {
        return None;
    }
    // q = -(b + sign(b) sqrt(disc)) has no cancellation; the roots are q and c / q.
    let q = -(b + b.signum() * disc.sqrt());
    let c = o.length_squared() - r * r;
    let (t0, t1) = if q == 0.0 {
        (0.0, 0.0)
    } else {
        let y = c / q;
        (q.min(y), q.max(y))
    };
    if t0 > 0.0 && t0 < t_max {
        Some(t0)
    } else if t1 > 0.0 && t1 < t_max {
        Some(t1)
    } else {
        None
    }
}

/// The nearer positive root of |o + t d| = r below `t_max` (`d` need not be unit): that of
/// the unit direction, rescaled.
fn ray_sphere(o: DVec3, d: DVec3, r: f64, t_max: f64) -> Option<f64> {
    let len = d.length();
    Some(ray_unit_sphere(o, d / len, r, t_max * len)? / len)
}

impl SurfaceHit {
    /// On a mesh, the hit triangle (an index into the mesh's triangles), the hit's
    /// barycentric weight of each of its vertices, and whether it is seen from the back of
    /// its vertex normals (the shading normal was flipped to face the ray).
    pub fn mesh_corners(&self) -> Option<(usize, [f64; 3], bool)> {
        match self.local {
            Local::Mesh { triangle, u, v, .. } => {
                Some((triangle as usize, [1.0 - u - v, u, v], self.flipped))
            }
            _ => None,
        }
    }

    /// How the unit shading normal changes when the hit point moves by `dp` (world space,
    /// in the tangent plane): exact for spheres (analytic) and planes (zero), from the
    /// interpolated vertex normals for meshes.
    pub fn normal_change(&self, dp: DVec3) -> DVec3 {
        let dp_obj = self.object_from_world * dp;
        let dm_obj = match self.local {
            Local::Sphere { radius } => dp_obj / radius,
            Local::Plane => return DVec3::ZERO,
            Local::Mesh {
                e1, e2, dn1, dn2, ..
            } => {
                // dp = du e1 + dv e2, solved in the triangle's plane (least squares).
                let (a, b, c) = (e1.dot(e1), e1.dot(e2), e2.dot(e2));
                let det = a * c - b * b;
                if det.is_nan() || det.abs() <= 1e-300 {
                    return DVec3::ZERO;
                }
                let (r1, r2) = (e1.dot(dp_obj), e2.dot(dp_obj));
                let du = (c * r1 - b * r2) / det;
                let dv = (a * r2 - b * r1) / det;
                dn1 * du + dn2 * dv
            }
        };
        if !(self.normal_len > 0.0 && self.normal_len.is_finite()) {
            return DVec3::ZERO;
        }
        let dm = self.normal_to_world * dm_obj;
        let n = if self.flipped {
            -self.normal
        } else {
            self.normal
        };
        let dn = (dm - n * n.dot(dm)) / self.normal_len;
        let dn = if self.flipped { -dn } else { dn };
        if dn.is_finite() {
            dn
        } else {
            DVec3::ZERO
        }
    }

    /// How the hit point moves along the surface when the ray's direction changes by `dd`
    /// (origin fixed): Igehy's transfer onto the tangent plane, `t (dd - d (dd.n) / (d.n))`.
    /// At grazing hits the denominator is held away from zero, so the change is large but
    /// finite.
    pub fn point_change(&self, dir: DVec3, dd: DVec3) -> DVec3 {
        self.transfer(dir, DVec3::ZERO, dd)
    }

    /// How the hit point moves along the surface when the ray's origin changes by `d_origin`
    /// and its direction by `dd`: Igehy's transfer of a ray differential, `q - d (q.n) /
    /// (d.n)` with `q = d_origin + t dd`. A ray that left a surface (refracted or reflected
    /// inside glass) carries both.
    pub fn transfer(&self, dir: DVec3, d_origin: DVec3, dd: DVec3) -> DVec3 {
        let n = self.geometric;
        let dn = dir.dot(n);
        let dn = if dn.abs() < 1e-6 { -1e-6 } else { dn };
        let q = d_origin + dd * self.t;
        q - dir * (q.dot(n) / dn)
    }
}

/// The nearest hit among `instances` of a ray from `origin` along unit `dir`.
pub fn closest_hit(instances: &[Instance], origin: DVec3, dir: DVec3) -> Option<SurfaceHit> {
    let mut best: Option<SurfaceHit> = None;
    for inst in instances {
        let t_max = best.map_or(f64::INFINITY, |h| h.t);
        if let Some(h) = inst.intersect(origin, dir, t_max) {
            best = Some(h);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_hit_is_on_the_sphere_with_analytic_normal() {
        let inst = Instance::new(
            Shape::Sphere { radius: 2.0 },
            0,
            &Placement {
                position: DVec3::new(0.0, 0.0, -10.0),
                ..Placement::IDENTITY
            },
        );
        let h = inst
            .intersect(DVec3::ZERO, DVec3::NEG_Z, f64::INFINITY)
            .unwrap();
        assert!((h.t - 8.0).abs() < 1e-12);
        assert!((h.normal - DVec3::Z).length() < 1e-12);
        // Off-centre ray: the hit lies on the sphere, normal radial.
        let d = DVec3::new(0.15, 0.05, -1.0).normalize();
        let h = inst.intersect(DVec3::ZERO, d, f64::INFINITY).unwrap();
        let c = DVec3::new(0.0, 0.0, -10.0);
        assert!(((h.point - c).length() - 2.0).abs() < 1e-12);
        assert!((h.normal - (h.point - c) / 2.0).length() < 1e-12);
        // A miss.
        let d = DVec3::new(0.3, 0.0, -1.0).normalize();
        assert!(inst.intersect(DVec3::ZERO, d, f64::INFINITY).is_none());
    }

    #[test]
    fn scaled_sphere_is_an_ellipsoid() {
        let inst = Instance::new(
            Shape::Sphere { radius: 1.0 },
            0,
            &Placement {
                position: DVec3::new(0.0, 0.0, -10.0),
                rotation: DQuat::IDENTITY,
                scale: DVec3::new(3.0, 1.0, 1.0),
            },
        );
        // Along x the ellipsoid reaches 3.
        let d = DVec3::new(2.9, 0.0, -10.0).normalize();
        assert!(inst.intersect(DVec3::ZERO, d, f64::INFINITY).is_some());
        let d = DVec3::new(0.0, 1.1, -10.0).normalize();
        assert!(inst.intersect(DVec3::ZERO, d, f64::INFINITY).is_none());
    }

    #[test]
    fn sphere_normal_change_matches_finite_differences() {
        let inst = Instance::new(
            Shape::Sphere { radius: 1.5 },
            0,
            &Placement {
                position: DVec3::new(0.2, -0.1, -6.0),
                rotation: DQuat::from_rotation_y(0.4),
                scale: DVec3::new(1.0, 2.0, 1.5),
            },
        );
        let d0 = DVec3::new(0.1, 0.2, -1.0).normalize();
        let dd = DVec3::new(1e-6, -0.5e-6, 0.0);
        let h0 = inst.intersect(DVec3::ZERO, d0, f64::INFINITY).unwrap();
        let d1 = (d0 + dd).normalize();
        let h1 = inst.intersect(DVec3::ZERO, d1, f64::INFINITY).unwrap();
        let dp = h0.point_change(d0, d1 - d0);
        assert!(
            (dp - (h1.point - h0.point)).length() < 1e-9,
            "{dp} vs {}",
            h1.point - h0.point
        );
        let dn = h0.normal_change(dp);
        let want = h1.normal - h0.normal;
        assert!(
            (dn - want).length() < 1e-3 * want.length() + 1e-12,
            "{dn} vs {want}"
        );
    }

    #[test]
    fn plane_faces_up_and_is_bounded() {
        let inst = Instance::new(
            Shape::Plane {
                size: DVec2::new(4.0, 2.0),
            },
            0,
            &Placement {
                position: DVec3::new(0.0, -1.0, 0.0),
                ..Placement::IDENTITY
            },
        );
        let d = DVec3::new(1.9, -1.0, 0.0).normalize();
        let h = inst.intersect(DVec3::ZERO, d, f64::INFINITY).unwrap();
        assert!((h.normal - DVec3::Y).length() < 1e-12);
        assert!((h.point - DVec3::new(1.9, -1.0, 0.0)).length() < 1e-12);
        let d = DVec3::new(2.1, -1.0, 0.0).normalize();
        assert!(inst.intersect(DVec3::ZERO, d, f64::INFINITY).is_none());
        // Seen from below, the normals face the viewer.
        let h = inst
            .intersect(DVec3::new(0.0, -3.0, 0.0), DVec3::Y, f64::INFINITY)
            .unwrap();
        assert!((h.normal - DVec3::NEG_Y).length() < 1e-12);
        assert!((h.t - 2.0).abs() < 1e-12);
    }

    /// A box [-1, 1]^3 as a closed mesh of 12 triangles.
    fn box_mesh() -> TriMesh {
        let positions: Vec<glam::Vec3> = (0..8)
            .map(|i| {
                let c = |b: usize| if i & b != 0 { 1.0 } else { -1.0 };
                glam::Vec3::new(c(1), c(2), c(4))
            })
            .collect();
        let quads = [
            [0, 2, 6, 4],
            [1, 5, 7, 3],
            [0, 4, 5, 1],
            [2, 3, 7, 6],
            [0, 1, 3, 2],
            [4, 6, 7, 5],
        ];
        let triangles = quads
            .iter()
            .flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
            .collect();
        TriMesh {
            normals: positions.iter().map(|p| p.normalize()).collect(),
            positions,
            triangles,
        }
    }

    /// Shadow rays against an ellipsoid (a turned, unevenly scaled sphere), a turned box mesh
    /// and a plane, judged by marching each segment through the shape's own inside test: a
    /// segment with a point inside by a margin is blocked, one whose every point stays outside
    /// by more than the march can miss is open.
    #[test]
    fn blocks_agrees_with_marching_through_the_inside() {
        let placement = Placement {
            position: DVec3::new(0.3, -0.2, 0.1),
            rotation: DQuat::from_euler(glam::EulerRot::YXZ, 0.7, -0.4, 0.2),
            scale: DVec3::new(1.6, 0.8, 1.2),
        };
        let ellipsoid = Instance::new(Shape::Sphere { radius: 1.0 }, 0, &placement);
        let cube = Instance::new(
            Shape::Mesh(std::sync::Arc::new(MeshShape::new(box_mesh()))),
            1,
            &Placement {
                scale: DVec3::splat(0.9),
                ..placement
            },
        );
        let to_object =
            |x: DVec3, s: DVec3| placement.rotation.inverse() * (x - placement.position) / s;
        // Signed "distances" in object units and their Lipschitz bound in world units.
        let inside_ellipsoid = |x: DVec3| to_object(x, placement.scale).length() - 1.0;
        let inside_cube = |x: DVec3| to_object(x, DVec3::splat(0.9)).abs().max_element() - 1.0;
        type Inside<'a> = &'a dyn Fn(DVec3) -> f64;
        let cases: [(&Instance, Inside, f64); 2] = [
            (&ellipsoid, &inside_ellipsoid, 1.0 / 0.8),
            (&cube, &inside_cube, 1.0 / 0.9 * 3f64.sqrt()),
        ];
        let mut rng = crate::math::Rng(9);
        for (inst, inside, lipschitz) in cases {
            let (mut blocked, mut open) = (0, 0);
            for n in 0..4000 {
                let o = DVec3::new(
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                    rng.range(-3.0, 3.0),
                );
                let aim = DVec3::new(
                    rng.range(-1.5, 1.5),
                    rng.range(-1.5, 1.5),
                    rng.range(-1.5, 1.5),
                );
                let d = (placement.position + aim - o).normalize();
                let t_max = [0.5, 2.0, 8.0][n % 3];
                if inside(o) < 0.05 {
                    continue;
                }
                let steps = 4000;
                let h = t_max / steps as f64;
                let f: Vec<f64> = (0..=steps)
                    .map(|i| inside(o + d * (h * i as f64)))
                    .collect();
                let min = f.iter().cloned().fold(f64::INFINITY, f64::min);
                let ours = inst.blocks(o, d, t_max);
                if min < -1e-3 {
                    assert!(ours, "ray {n}: ({o}, {d}, {t_max}) passes inside");
                    blocked += 1;
                } else if min - lipschitz * h > 1e-3 {
                    assert!(!ours, "ray {n}: ({o}, {d}, {t_max}) stays outside");
                    open += 1;
                }
            }
            assert!(
                blocked > 300 && open > 300,
                "{blocked} blocked, {open} open"
            );
        }
        // A plane blocks a ray that crosses it within its size and closer than t_max.
        let plane = Instance::new(
            Shape::Plane {
                size: glam::DVec2::new(4.0, 2.0),
            },
            2,
            &Placement {
                position: DVec3::new(0.0, -1.0, 0.0),
                ..Placement::IDENTITY
            },
        );
        let down = DVec3::NEG_Y;
        assert!(plane.blocks(DVec3::new(1.9, 0.0, 0.9), down, 1.01));
        assert!(!plane.blocks(DVec3::new(1.9, 0.0, 0.9), down, 0.99));
        assert!(!plane.blocks(DVec3::new(2.1, 0.0, 0.0), down, 5.0));
        assert!(!plane.blocks(DVec3::new(0.0, 0.0, 1.1), down, 5.0));
        assert!(!plane.blocks(DVec3::ZERO, DVec3::Y, 5.0));
    }
}
