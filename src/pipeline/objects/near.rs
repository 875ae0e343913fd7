//! The near objects at one shutter time as the materials' paths meet them
//! ([`crate::shading::Near`]): a reflected or refracted ray's nearest object shaded by its
//! own material, and the world's light the other objects hide from a point.

use glam::{DVec3, Vec3};

use super::frame::ObjectFrame;
use super::occlusion::Occlusion;
use super::tiles::closest_of;
use crate::scene::{Instance, SurfaceHit};
use crate::shading::occlusion::WorldLight;
use crate::shading::{Near, Paths, Ray, RayCone, Sight};

/// The frame's objects placed at one time of the shutter.
pub(super) struct NearAt<'f, 'a, 'e> {
    pub(super) frame: &'f ObjectFrame<'a, 'e>,
    pub(super) inst: &'f [Instance],
}

impl Near for NearAt<'_, '_, '_> {
    fn may_meet(&self, ray: &Ray) -> bool {
        // The footprint's reach: its corners lie within this angle of the centre, and its
        // origins within this distance of the ray's.
        let spread = 2.0 * (ray.d_d[0].length() + ray.d_d[1].length());
        let shift = ray.d_o[0].length() + ray.d_o[1].length();
        self.inst.iter().any(|inst| {
            let to = inst.centre - ray.o;
            let dist = to.length();
            let r = inst.radius + shift;
            if dist <= r {
                return true;
            }
            // The angle from the ray to the sphere's centre, less the sphere's angular radius.
            let cos = (to.dot(ray.d) / dist).clamp(-1.0, 1.0);
            cos.acos() - (r / dist).asin() <= spread
        })
    }

    fn first(&self, o: DVec3, d: DVec3) -> Option<usize> {
        let mut best: Option<(f64, usize)> = None;
        for inst in self.inst {
            let t_max = best.map_or(f64::INFINITY, |b| b.0);
            if let Some(t) = inst.distance(o, d, t_max) {
                best = Some((t, inst.id));
            }
        }
        best.map(|b| b.1)
    }

    fn meets(&self, o: DVec3, d: DVec3) -> bool {
        self.inst
            .iter()
            .any(|inst| inst.blocks(o, d, f64::INFINITY))
    }

    fn hit(&self, ray: &Ray) -> Option<SurfaceHit> {
        closest_of(self.inst, &self.frame.all_ids, ray.o, ray.d)
    }

    fn shade(&self, ray: &Ray, hit: &SurfaceHit, paths: &Paths) -> Vec3 {
        let cone = ray.cone();
        let id = hit.id;
        self.frame.objects[id].material.shade(
            self.frame.env_of(id),
            Sight::Instant((hit, &cone, &self.inst[id])),
            paths,
        )
    }

    fn hidden(&self, hit: &SurfaceHit, n: DVec3) -> DVec3 {
        let Some(light) = self.frame.light() else {
            return DVec3::ZERO;
        };
        let mid = &self.frame.states[self.frame.k_mid].inst;
        let kept = match &self.frame.occlusion[hit.id] {
            Some(Occlusion::Sphere(sphere)) => Some(sphere.at(n, light, mid)),
            Some(Occlusion::Mesh(mesh)) => mesh.at(hit, light, mid),
            None => None,
        };
        kept.unwrap_or_else(|| {
            light.hidden_by(hit.point, n, self.inst.iter().filter(|i| i.id != hit.id))
        })
    }
}

impl<'a, 'e> ObjectFrame<'a, 'e> {
    /// The world's light for occlusion between objects, when the shot asks for it.
    pub(super) fn light(&self) -> Option<&WorldLight> {
        self.shading.light
    }

    /// A hit shaded by its object's material, seen along `ray`, among the objects `inst`
    /// (placed at the hit's time), its first bounce's footprint split at most `splits`
    /// times ([`Paths::splitting`]).
    pub(super) fn shade(
        &self,
        hit: &SurfaceHit,
        ray: &RayCone,
        inst: &[Instance],
        splits: u32,
    ) -> Vec3 {
        let near = NearAt { frame: self, inst };
        self.objects[hit.id].material.shade(
            self.env_of(hit.id),
            Sight::Instant((hit, ray, &inst[hit.id])),
            &self.paths_through(&near).splitting(splits),
        )
    }

    /// The objects at time `inst` as paths meet them, with the shot's light paths.
    pub(super) fn paths_through<'f>(&'f self, near: &'f NearAt<'f, 'a, 'e>) -> Paths<'f> {
        Paths::new(near, self.opts.light_paths)
    }
}
