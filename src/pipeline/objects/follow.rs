//! Moving pixels that see one object all through the shutter: the surface under a point of
//! the pixel followed from the shutter's open to its close and shaded over that path (the
//! reflection filtered over the region its footprint sweeps, the paper's rule for the
//! background), split into stretches that turn little.

use glam::{DVec2, Vec3};

use super::frame::{ObjectFrame, PATH_STEPS};
use super::near::NearAt;
use super::tiles::closest_of;
use super::{Px, EMPTY};
use crate::scene::SurfaceHit;
use crate::shading::rays::reflection_footprint;
use crate::shading::{RayCone, Sight};

/// Whether a stretch of a pixel's path (its hits and rays at the stretch's start, middle and
/// end) turns little enough for one swept lookup, as the background's motion blur asks of
/// its stretches: the reflected directions' chord under 0.35 radians, and the middle off the
/// chord by at most 0.075 of it (the swept kernel's slope bound) or, for a short stretch,
/// half the reflection's footprint.
fn gentle(a: &(SurfaceHit, RayCone), m: &(SurfaceHit, RayCone), b: &(SurfaceHit, RayCone)) -> bool {
    let mirror = |(h, r): &(SurfaceHit, RayCone)| r.dir - h.normal * (2.0 * r.dir.dot(h.normal));
    let (ra, rm, rb) = (mirror(a), mirror(m), mirror(b));
    let chord = (rb - ra).length();
    let fp = reflection_footprint(&m.0, m.0.normal, &m.1);
    let pixel = 0.5 * (fp.dx.length() + fp.dy.length());
    let bow = (rm - (ra + rb).normalize_or_zero()).length();
    chord < 0.35 && (bow <= 0.075 * chord || bow <= pixel)
}

impl ObjectFrame<'_, '_> {
    /// The pixel's centre followed on object `id` over the shutter, its footprint the whole
    /// pixel's; `None` where the path leaves the object.
    pub(super) fn swept(&self, x: usize, y: usize, id: usize) -> Option<Px> {
        self.swept_at(x, y, DVec2::ZERO, 1.0, Some(id))
    }

    /// A moving pixel covered all through the shutter where two objects meet (no probe
    /// around misses): four points of it, each followed over the exposure, a quarter of the
    /// disc each.
    pub(super) fn swept_quad(&self, x: usize, y: usize) -> Option<Px> {
        let mut sum = EMPTY;
        (sum.alpha, sum.depth) = (1.0, f32::INFINITY);
        for (ox, oy) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
            let px = self.swept_at(x, y, DVec2::new(ox, oy), 1.0, None)?;
            sum.colour += px.colour * 0.25;
            sum.depth = sum.depth.min(px.depth);
            sum.normal += px.normal;
        }
        sum.normal = sum.normal.normalize_or_zero();
        Some(sum)
    }

    /// The surface under pixel (x, y)'s centre moved by `o` (pixels), with a footprint of
    /// `spread` pixels, followed over the shutter and shaded along the way; without an `id`
    /// the nearest object is followed, and the path fails (`None`) where that changes or
    /// nothing is hit.
    fn swept_at(&self, x: usize, y: usize, o: DVec2, spread: f64, id: Option<usize>) -> Option<Px> {
        let (sx, sy, poses) = (self.sx, self.sy, &self.poses);
        // A point off the centre is one of several that share the pixel: its stretches may
        // be longer (the shortest a quarter of the exposure).
        let min_steps = if o == DVec2::ZERO { 1 } else { PATH_STEPS / 4 };
        let mut cache = [None; PATH_STEPS + 1];
        let mut followed = id;
        let mut at = |i: usize| -> Option<(SurfaceHit, RayCone)> {
            if cache[i].is_none() {
                let p = &poses[i];
                let j = if o == DVec2::ZERO {
                    p.centre_jacobian(x, y, self.centre_uv(x, y))?
                } else {
                    p.rays
                        .dir_jacobian(self.centre_uv(x, y) + o * DVec2::new(sx, sy))?
                };
                let ray = RayCone::pinhole(j.dir, j.d_du * (sx * spread), j.d_dv * (sy * spread));
                let hit = match followed {
                    Some(id) => p.inst[id].intersect(p.cam.eye, ray.dir, f64::INFINITY)?,
                    None => {
                        let h = closest_of(&p.inst, &self.all_ids, p.cam.eye, ray.dir)?;
                        followed = Some(h.id);
                        h
                    }
                };
                if Some(hit.id) != followed {
                    return None;
                }
                cache[i] = Some((hit, ray));
            }
            cache[i]
        };
        let mut c = Vec3::ZERO;
        let mut stack = vec![(0, PATH_STEPS)];
        while let Some((i, j)) = stack.pop() {
            let k = (i + j) / 2;
            let (a, m, b) = (at(i)?, at(k)?, at(j)?);
            if j - i > min_steps && !gentle(&a, &m, &b) {
                stack.extend([(k, j), (i, k)]);
                continue;
            }
            let share = (j - i) as f32 / PATH_STEPS as f32;
            let material = &self.objects[a.0.id].material;
            let id = a.0.id;
            let stretch = Sight::Stretch([
                (&a.0, &a.1, &poses[i].inst[id]),
                (&m.0, &m.1, &poses[k].inst[id]),
                (&b.0, &b.1, &poses[j].inst[id]),
            ]);
            // Paths leave from the stretch's middle, among the objects placed then.
            let near = NearAt {
                frame: self,
                inst: &poses[k].inst,
            };
            c += material.shade(self.env_of(id), stretch, &self.paths_through(&near)) * share;
        }
        let mid = at(PATH_STEPS / 2)?.0;
        Some(Px {
            colour: c,
            alpha: 1.0,
            depth: mid.t as f32,
            normal: mid.normal.as_vec3(),
        })
    }
}
