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

use glam::Vec3;
use serde::Deserialize;

use super::environment::{fresnel_weight, leave_offset, widen, Invalid, Sample, Sight};
use super::fresnel::{MAX_IOR, MIN_IOR};
use super::paths::Paths;
use super::rays::{facing_normal, reflected_ray};
use super::Environment;
use super::Material;
use crate::math::numeric::Finite;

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

/// The colour of the surface `seen`: `diffuse * D(n) + specular * S`, S the world over the
/// reflection's footprint widened by `roughness`, weighted by Fresnel with an `ior`. Over a
/// stretch of the shutter D and Fresnel are Simpson's rule over its three normals and S is
/// swept along the mirror direction's path ([`Sight`]).
pub(super) fn shade(
    env: &Environment,
    seen: &Sight,
    paths: &Paths,
    diffuse: Vec3,
    specular: Vec3,
    roughness: f64,
    ior: Option<f64>,
) -> Vec3 {
    let n = |(h, r, _): Sample| facing_normal(h.normal, -r.dir);
    let m = seen.middle();
    let mut c = Vec3::ZERO;
    if diffuse != Vec3::ZERO {
        let d = seen.sum(|s| env.diffuse.eval(n(s))) / seen.weight();
        // The light the other near objects hide, at the middle (D = E / pi).
        let hidden = paths.hidden(m.0, n(m)) / std::f64::consts::PI;
        c += diffuse * (d - hidden.as_vec3()).max(Vec3::ZERO);
    }
    let specular = specular * seen.mean(|s| fresnel_weight(ior, n(s), s.1.dir));
    if specular != Vec3::ZERO {
        let mut ray = reflected_ray(m.0, n(m), m.1, leave_offset(m.2));
        let fp = widen(ray.footprint(), roughness);
        ray.d_d = [fp.dx, fp.dy];
        let mirror = |s: Sample| {
            let (d, n) = (s.1.dir, n(s));
            (d - n * (2.0 * d.dot(n))).normalize()
        };
        c += specular
            * paths.leaving(m.0, &ray).seen(&ray, |part| match part {
                None => seen.world(env, &fp, mirror),
                Some(q) => env.lookup(q),
            });
    }
    c
}
