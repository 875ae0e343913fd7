//! Light paths between near objects (`light_paths:` in a shot): what a ray leaving a near
//! surface meets before the world, and the world's light the other objects hide.
//!
//! Greene's environment map is the world seen from one point; a near object reflecting it
//! sees neither itself nor its neighbours (sections 1-3). The way out the paper points at is
//! the one taken here: trace the near objects, and keep the world projection as the backdrop
//! of every path. The model, stated once:
//! - the world is at infinity: every path that meets no near object reads the world, filtered
//!   over the path's footprint (its ray differentials, carried through every surface);
//! - a reflected or refracted ray may meet near objects `bounces` times (another object, or the
//!   same concave mesh) before it reads the world; `0` is the paper's approximation;
//! - with `occlusion`, the diffuse light D(n) of a point is the world's light that reaches it
//!   past the other near objects, direction by direction ([`super::occlusion`]): visibility
//!   only, no light reflected from one object onto another's diffuse part.
//!
//! The renderer (which knows the objects placed at a shutter time) answers through [`Near`];
//! materials ask through [`Paths`], which holds the bounces left.

use glam::{DVec3, Vec3};

pub use super::rays::Ray;
use super::Material;
use crate::filter::Footprint;
use crate::scene::SurfaceHit;

/// How far light paths go between near objects (`light_paths: (bounces: 2, occlusion: true)`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct LightPaths {
    /// How many times a reflected or refracted ray may meet a near object before it reads
    /// the world.
    pub bounces: u32,
    /// Whether near objects block the world's light to each other (and to catchers).
    pub occlusion: bool,
}

impl Default for LightPaths {
    fn default() -> Self {
        LightPaths {
            bounces: 2,
            occlusion: true,
        }
    }
}

impl LightPaths {
    /// The paper's approximation: every reflection reads the world, nothing is hidden.
    pub const NONE: LightPaths = LightPaths {
        bounces: 0,
        occlusion: false,
    };

    /// The most bounces a shot may ask for: each one multiplies the rays a mirror-to-mirror
    /// pixel traces by up to four (a reflected edge is split), so more is no longer a
    /// compositing tool.
    pub const MAX_BOUNCES: u32 = 8;

    /// Whether objects of `materials` hide light from each other: with occlusion on, two or
    /// more of them, one with a diffuse part.
    pub fn needs_light<'m>(&self, materials: impl Iterator<Item = &'m Material>) -> bool {
        let (mut count, mut diffuse) = (0, false);
        for m in materials {
            count += 1;
            diffuse |= m.reads_diffuse();
        }
        self.occlusion && count > 1 && diffuse
    }
}

/// How many times a footprint that a reflected object's edge crosses is split into quarters:
/// twice, sixteen parts at most.
pub const SPLITS: u32 = 2;

/// The near objects at one time of the shutter, as the renderer answers for them.
pub trait Near: Sync {
    /// Whether any object may meet `ray` or a ray of its footprint (a bound: `false` only
    /// where none can).
    fn may_meet(&self, ray: &Ray) -> bool;
    /// The object a ray from `o` along unit `d` meets first, if any.
    fn first(&self, o: DVec3, d: DVec3) -> Option<usize>;
    /// Whether a ray from `o` along unit `d` meets any object: [`Near::first`]'s question
    /// where only a miss matters, answered without finding the nearest.
    fn meets(&self, o: DVec3, d: DVec3) -> bool;
    /// The nearest object's hit along `ray`, if any.
    fn hit(&self, ray: &Ray) -> Option<SurfaceHit>;
    /// The colour of `hit` (what `ray` meets first, [`Near::hit`]), shaded with `paths`
    /// (the bounces left after this one).
    fn shade(&self, ray: &Ray, hit: &SurfaceHit, paths: &Paths) -> Vec3;
    /// The world's irradiance (`sum L max(0, n . w) dW`, per channel) that the other near
    /// objects hide from the point `hit` (of object `hit.id`) with unit normal `n`.
    fn hidden(&self, hit: &SurfaceHit, n: DVec3) -> DVec3;
}

/// What a material's rays may meet: the near objects and the bounces left, or the world
/// alone ([`Paths::WORLD`]).
#[derive(Clone, Copy)]
pub struct Paths<'a> {
    near: Option<&'a dyn Near>,
    left: u32,
    occlusion: bool,
    /// How many times a footprint that an object's edge crosses may be split: on a path's
    /// first bounce only (later ones are small in the frame, and splitting each would
    /// multiply), [`SPLITS`] unless the caller's own samples resolve finer
    /// ([`Paths::splitting`]).
    splits: u32,
}

impl<'a> Paths<'a> {
    /// Every ray reads the world, no light is hidden: the paper's approximation.
    pub const WORLD: Paths<'static> = Paths {
        near: None,
        left: 0,
        occlusion: false,
        splits: 0,
    };

    /// Paths through `near` as `light` asks.
    pub fn new(near: &'a dyn Near, light: LightPaths) -> Paths<'a> {
        Paths {
            near: Some(near),
            left: light.bounces,
            occlusion: light.occlusion,
            splits: SPLITS,
        }
    }

    /// These paths with first-bounce footprints split at most `splits` times (at most
    /// [`SPLITS`]): where a pixel's samples lie closer than a footprint is wide, its parts
    /// need not be smaller than their spacing, which the samples resolve themselves.
    pub fn splitting(self, splits: u32) -> Paths<'a> {
        Paths {
            splits: splits.min(SPLITS),
            ..self
        }
    }

    /// These paths for `ray` reflected at `hit`: unchanged where it leaves the surface, with
    /// no bounces where its direction points into it (a shading normal bent from the
    /// geometric one, near a silhouette, mirrors some directions below the surface; traced,
    /// they would meet the object's own inside). Such a ray reads the world, as in the paper.
    pub fn leaving(&self, hit: &SurfaceHit, ray: &Ray) -> Paths<'a> {
        if ray.d.dot(hit.geometric) > 0.0 {
            *self
        } else {
            Paths { left: 0, ..*self }
        }
    }

    /// What `ray` sees: the near object it meets first (while bounces are left), else the
    /// world, `world(None)` over the whole footprint. Where the footprint's corners do not
    /// all meet what its centre meets (the edge of a reflected object crosses it), its four
    /// quarters are seen each on its own, and theirs in turn down to [`SPLITS`] times,
    /// `world(Some(fp))` over a part's footprint: a reflected edge is filtered, not aliased.
    pub fn seen(&self, ray: &Ray, world: impl Fn(Option<&Footprint>) -> Vec3) -> Vec3 {
        let Some(near) = self.near.filter(|_| self.left > 0) else {
            return world(None);
        };
        // Nothing near within the footprint's reach: the world, without a ray.
        if !near.may_meet(ray) {
            return world(None);
        }
        let next = Paths {
            left: self.left - 1,
            splits: 0,
            ..*self
        };
        self.part(near, &next, ray, (self.splits, true), &world)
    }

    /// [`Paths::seen`] of a part of a footprint that may be split `splits` more times;
    /// `whole` when it is the whole footprint.
    fn part(
        &self,
        near: &dyn Near,
        next: &Paths,
        ray: &Ray,
        (splits, whole): (u32, bool),
        world: &impl Fn(Option<&Footprint>) -> Vec3,
    ) -> Vec3 {
        const CORNERS: [(f64, f64); 4] = [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)];
        let hit = near.hit(ray);
        let centre = hit.as_ref().map(|h| h.id);
        // A corner agrees when it meets what the centre meets (nothing: any object at all
        // disagrees, which needs no nearest).
        let agree = splits == 0
            || CORNERS.iter().all(|&(a, b)| {
                let r = ray.quarter(2.0 * a, 2.0 * b);
                match centre {
                    None => !near.meets(r.o, r.d),
                    Some(_) => near.first(r.o, r.d) == centre,
                }
            });
        if agree {
            return match &hit {
                None if whole => world(None),
                None => world(Some(&ray.footprint())),
                Some(h) => near.shade(ray, h, next),
            };
        }
        CORNERS
            .iter()
            .map(|&(a, b)| self.part(near, next, &ray.quarter(a, b), (splits - 1, false), world))
            .sum::<Vec3>()
            * 0.25
    }

    /// The world's irradiance the other near objects hide from the point `hit` (unit normal
    /// `n`), with `occlusion` on; zero otherwise.
    pub fn hidden(&self, hit: &SurfaceHit, n: DVec3) -> DVec3 {
        match self.near {
            Some(near) if self.occlusion => near.hidden(hit, n),
            _ => DVec3::ZERO,
        }
    }
}
