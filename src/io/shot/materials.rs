//! A shot's materials validated: each value in its range, defaults filled in. Errors name the
//! field they are about, which the resolver places in the text.

use super::ranges::Finite;
use super::raw;
use super::{MAX_IOR, MAX_RADIANCE, MIN_IOR};
use crate::shading::chrome::ChromeTable;
use crate::shading::Material;

/// What is wrong with a material: the field (placed by the caller) and why.
pub(super) type Invalid = (&'static str, String);

/// The validated material of a raw one.
pub(super) fn material(m: raw::Material) -> Result<Material, Invalid> {
    Ok(match m {
        raw::Material::Env {
            diffuse,
            specular,
            roughness,
            ior,
        } => {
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
            Material::Env {
                diffuse: rgb(diffuse, "diffuse")?,
                specular: rgb(specular, "specular")?,
                roughness: roughness.0,
                ior: ior.map(|n| n.0),
            }
        }
        raw::Material::Chrome { table, highlights } => {
            let table = match table {
                None => ChromeTable::preset(),
                Some(t) => {
                    if let Some((i, (_, c))) = t.iter().enumerate().find(|(_, (_, c))| {
                        [c.0 .0, c.1 .0, c.2 .0].iter().any(|&x| x > MAX_RADIANCE)
                    }) {
                        return Err((
                            "table",
                            format!(
                                "chrome table: entry {i}: colour ({}, {}, {}) is over \
                                 {MAX_RADIANCE:e}, the brightest radiance a shot may give",
                                c.0 .0, c.1 .0, c.2 .0
                            ),
                        ));
                    }
                    let entries: Vec<(f64, glam::Vec3)> = t
                        .iter()
                        .map(|(e, c)| (e.0, glam::DVec3::new(c.0 .0, c.1 .0, c.2 .0).as_vec3()))
                        .collect();
                    ChromeTable::new(&entries)
                        .map_err(|why| ("table", format!("chrome table: {why}")))?
                }
            };
            Material::Chrome {
                table: std::sync::Arc::new(table),
                highlights,
            }
        }
        raw::Material::Glass { ior, tint, mode } => {
            if !(MIN_IOR..=MAX_IOR).contains(&ior.0) {
                return Err((
                    "ior",
                    format!(
                        "ior (a refractive index) must be from {MIN_IOR} to {MAX_IOR}, got {}",
                        ior.0
                    ),
                ));
            }
            let tint = match tint {
                None => glam::Vec3::ONE,
                Some((r, g, b)) => {
                    let v = [r.0, g.0, b.0];
                    if v.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                        return Err((
                            "tint",
                            format!(
                                "tint ({}, {}, {}) must be from 0 to 1 per channel (the share of light glass lets through)",
                                v[0], v[1], v[2]
                            ),
                        ));
                    }
                    glam::DVec3::from_array(v).as_vec3()
                }
            };
            Material::Glass {
                ior: ior.0,
                tint,
                mode,
            }
        }
    })
}
