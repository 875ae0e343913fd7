//! The paper's environment-mapped material, `Env(diffuse: (r, g, b), specular: (r, g, b),
//! roughness: r, ior: n)`: its schema, its checks, and its shading, still and swept.
//!
//! `Env` is the paper's rule (section 5), per RGB channel:
//! `reflected = dc * D(n) + sc * S`, where D is the diffuse illumination map indexed by the
//! shading normal ([`super::diffuse`]) and S the world filtered over the pixel's reflection
//! cone (section 7, Figure 1). The cone comes from ray differentials (Igehy 1999): the
//! camera ray's change across the pixel, carried to the surface, and the normal's change
//! there, give the reflected direction's Jacobian, which is a [`crate::filter::Footprint`]
//! for the world's [`crate::filter::Sampler`]: the reflection is filtered by EWA like any
//! background pixel, with the anisotropy bounded by
//! [`super::environment::REFLECTION_MAX_ANISOTROPY`] (`Environment::reflection`).
//!
//! Roughness `r` widens the cone: the reflection is the world filtered by the pixel filter's
//! kernel over a cone of radius `r * 90` degrees around the mirror direction, combined with
//! the pixel's own cone by adding the two ellipses' second moments (the covariance of two
//! Gaussians convolved). `r = 0` adds nothing: exactly the mirror.
//!
//! An `ior` weights S by the dielectric Fresnel reflectance at the pixel's view angle
//! ([`super::fresnel`]), times `sc`.

use glam::{DVec3, Vec3};
use serde::Deserialize;

use super::environment::{fresnel_weight, widen, Invalid, Sample};
use super::fresnel::{MAX_IOR, MIN_IOR};
use super::rays::{facing_normal, reflection_footprint, RayCone};
use super::Environment;
use super::Material;
use crate::math::numeric::Finite;
use crate::scene::SurfaceHit;

/// `Env(...)` as written: every field may be left out.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EnvSchema {
    #[serde(default)]
    pub diffuse: (Finite, Finite, Finite),
    #[serde(default)]
    pub specular: Option<(Finite, Finite, Finite)>,
    #[serde(default)]
    pub roughness: Finite,
    #[serde(default)]
    pub ior: Option<Finite>,
}

impl EnvSchema {
    /// The material, each value in its range and the defaults filled in.
    pub fn check(self) -> Result<Material, Invalid> {
        let EnvSchema {
            diffuse,
            specular,
            roughness,
            ior,
        } = self;
        // Reflectances: the share of light reflected, so 0 to 1 (beyond, a
        // bright world times a huge colour is infinity in a float frame).
        let rgb = |c: (Finite, Finite, Finite), what: &'static str| {
            let v = [c.0 .0, c.1 .0, c.2 .0];
            if v.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                return Err((
                    what,
                    format!(
                        "{what} ({}, {}, {}) must be from 0 to 1 per channel (a \
                             reflectance: the share of the light reflected)",
                        v[0], v[1], v[2]
                    ),
                ));
            }
            Ok(glam::Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
        };
        if !(0.0..=1.0).contains(&roughness.0) {
            return Err((
                "roughness",
                format!("roughness must be from 0 to 1, got {}", roughness.0),
            ));
        }
        if let Some(n) = ior {
            if !(MIN_IOR..=MAX_IOR).contains(&n.0) {
                return Err((
                    "ior",
                    format!(
                        "ior (a refractive index) must be from {MIN_IOR} to {MAX_IOR}, got {}",
                        n.0
                    ),
                ));
            }
        }
        // With an ior the Fresnel term weights the reflection; `specular` tints it
        // and is white unless given.
        let one = (Finite(1.0), Finite(1.0), Finite(1.0));
        let zero = (Finite(0.0), Finite(0.0), Finite(0.0));
        let specular = specular.unwrap_or(if ior.is_some() { one } else { zero });
        Ok(Material::Env {
            diffuse: rgb(diffuse, "diffuse")?,
            specular: rgb(specular, "specular")?,
            roughness: roughness.0,
            ior: ior.map(|n| n.0),
        })
    }
}

/// The colour of `hit` seen along `ray`: `diffuse * D(n) + specular * S`, S the world over
/// the reflection's footprint widened by `roughness`, weighted by Fresnel with an `ior`.
pub(super) fn shade(
    env: &Environment,
    hit: &SurfaceHit,
    ray: &RayCone,
    diffuse: Vec3,
    specular: Vec3,
    roughness: f64,
    ior: Option<f64>,
) -> Vec3 {
    let n = facing_normal(hit.normal, -ray.dir);
    let mut c = Vec3::ZERO;
    if diffuse != Vec3::ZERO {
        c += diffuse * env.diffuse.eval(n);
    }
    let specular = specular * fresnel_weight(ior, n, ray.dir);
    if specular != Vec3::ZERO {
        let fp = widen(reflection_footprint(hit, n, ray), roughness);
        c += specular * env.lookup(&fp);
    }
    c
}

/// The same over a stretch of the shutter (`[a, m, b]`: its start, middle and end): D and
/// Fresnel by Simpson's rule over the three normals, S swept over the reflection's path
/// ([`crate::filter::Sampler::sample_swept_with`]).
pub(super) fn shade_swept(
    env: &Environment,
    [(h0, r0, _), (hm, rm, _), (h1, r1, _)]: [Sample; 3],
    diffuse: Vec3,
    specular: Vec3,
    roughness: f64,
    ior: Option<f64>,
) -> Vec3 {
    let n = |h: &SurfaceHit, r: &RayCone| facing_normal(h.normal, -r.dir);
    let (n0, nm, n1) = (n(h0, r0), n(hm, rm), n(h1, r1));
    let mut c = Vec3::ZERO;
    if diffuse != Vec3::ZERO {
        let d = env.diffuse.eval(n0) + env.diffuse.eval(nm) * 4.0 + env.diffuse.eval(n1);
        c += diffuse * d / 6.0;
    }
    // Fresnel by Simpson's rule over the stretch, as D.
    let specular = specular
        * ((fresnel_weight(ior, n0, r0.dir)
            + fresnel_weight(ior, nm, rm.dir) * 4.0
            + fresnel_weight(ior, n1, r1.dir))
            / 6.0);
    if specular != Vec3::ZERO {
        let fp = widen(reflection_footprint(hm, nm, rm), roughness);
        let mirror = |r: &RayCone, n: DVec3| (r.dir - n * (2.0 * r.dir.dot(n))).normalize();
        let s = env
            .sampler
            .sample_swept_with(&fp, mirror(r0, n0), mirror(r1, n1), &env.reflection);
        c += specular * s.unwrap_or(Vec3::ZERO);
    }
    c
}
