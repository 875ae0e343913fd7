//! The paper's environment-mapped material as a shot names it, `Env(diffuse: (r, g, b),
//! specular: (r, g, b), roughness: r, ior: n)`: its schema and its checks. Its shading is
//! [`super::Material::Env`]'s, in `material.rs`.

use serde::Deserialize;

use super::fresnel::{MAX_IOR, MIN_IOR};
use super::material::Invalid;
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
