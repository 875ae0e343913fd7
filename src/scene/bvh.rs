//! TEMPORARY brute-force stand-in with the BVH's interface (replaced by the real BVH).

use glam::Vec3;

use super::mesh::TriMesh;

/// A closest hit: distance along the ray and barycentrics of vertices 1 and 2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    pub t: f32,
    pub triangle: u32,
    pub u: f32,
    pub v: f32,
}

pub struct Bvh {
    tris: Vec<[Vec3; 3]>,
    lo: Vec3,
    hi: Vec3,
}

impl Bvh {
    pub fn new(mesh: &TriMesh) -> Bvh {
        let tris = mesh
            .triangles
            .iter()
            .map(|t| t.map(|i| mesh.positions[i as usize]))
            .collect();
        let (lo, hi) = mesh.bounds().unwrap_or((Vec3::ZERO, Vec3::ZERO));
        Bvh { tris, lo, hi }
    }

    pub fn bounds(&self) -> (Vec3, Vec3) {
        (self.lo, self.hi)
    }

    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<TriHit> {
        let mut best: Option<TriHit> = None;
        let mut tmax = t_max;
        for (i, [p0, p1, p2]) in self.tris.iter().enumerate() {
            let e1 = *p1 - *p0;
            let e2 = *p2 - *p0;
            let p = dir.cross(e2);
            let det = e1.dot(p);
            if det.abs() < 1e-12 {
                continue;
            }
            let inv = 1.0 / det;
            let s = origin - *p0;
            let u = s.dot(p) * inv;
            if !(0.0..=1.0).contains(&u) {
                continue;
            }
            let q = s.cross(e1);
            let v = dir.dot(q) * inv;
            if v < 0.0 || u + v > 1.0 {
                continue;
            }
            let t = e2.dot(q) * inv;
            if t > 0.0 && t < tmax {
                tmax = t;
                best = Some(TriHit {
                    t,
                    triangle: i as u32,
                    u,
                    v,
                });
            }
        }
        best
    }
}
