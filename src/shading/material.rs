//! Materials: how a hit on a near object is coloured from the world projection.
//!
//! [`Material::Env`] is the paper's rule (section 5), per RGB channel:
//! `reflected = dc * D(n) + sc * S`, where D is the diffuse illumination map indexed by the
//! shading normal ([`super::diffuse`]) and S the world filtered over the pixel's reflection
//! cone (section 7, Figure 1). The cone comes from ray differentials (Igehy 1999): the
//! camera ray's change across the pixel, carried to the surface, and the normal's change
//! there, give the reflected direction's Jacobian, which is a [`Footprint`] for the world's
//! [`Sampler`]: the reflection is filtered by EWA like any background pixel, with the
//! anisotropy bounded by [`REFLECTION_MAX_ANISOTROPY`] ([`Environment::reflection`]).
//!
//! Roughness `r` widens the cone: the reflection is the world filtered by the pixel filter's
//! kernel over a cone of radius `r * 90` degrees around the mirror direction, combined with
//! the pixel's own cone by adding the two ellipses' second moments (the covariance of two
//! Gaussians convolved). `r = 0` adds nothing: exactly the mirror.
//!
//! An `ior` weights S by the dielectric Fresnel reflectance at the pixel's view angle
//! ([`super::fresnel`]), times `sc`.

use glam::{DVec3, Vec3};

use std::sync::Arc;

use super::chrome::ChromeTable;
use super::diffuse::DiffuseMap;
use super::diffuse_keys::DiffuseBlend;
use super::fresnel::fresnel_dielectric;
use super::glass::{glass_lookups, GlassMode, Lookup, Lookups};
use super::light::{self, Light};
use super::rays::facing_normal;
pub use super::rays::{reflection_footprint, RayCone};
use crate::filter::{FilterOptions, Footprint, Sampler};
use crate::scene::{Instance, SurfaceHit};

/// How a near object's surface is coloured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum Material {
    /// The paper's environment-mapped reflector: `diffuse * D(n) + specular * S`.
    Env {
        diffuse: Vec3,
        specular: Vec3,
        /// 0 (a mirror) to 1 (a cone of 90 degrees' radius).
        roughness: f64,
        /// With a refractive index, the specular part is weighted by the dielectric Fresnel
        /// reflectance at the view's angle to the normal ([`fresnel_dielectric`], from air
        /// into the surface) times `specular`: a coated surface that reflects little face on
        /// and everything at grazing. Without one, `specular` alone, as the paper.
        ior: Option<f64>,
    },
    /// Cheap chrome (section 8): the colour of a 1-D table by the elevation of the reflected
    /// direction, filtered over the pixel's reflection cone in 1-D ([`ChromeTable::filtered`]).
    /// `highlights` adds the shot's lights' highlights ([`super::light`]).
    Chrome {
        table: Arc<ChromeTable>,
        highlights: bool,
    },
    /// Glass of refractive index `ior` (section 1): the Fresnel split into a reflection and
    /// a refraction, bent once or traced through the object ([`super::glass`]); `tint`
    /// colours the light that passes through.
    Glass {
        ior: f64,
        tint: Vec3,
        mode: GlassMode,
    },
}

/// What is wrong with a material as a shot gives it: the field (the shot's reader places it
/// in the text) and why.
pub type Invalid = (&'static str, String);

/// Every material a shot may name, registered here once: each arm is the material's schema
/// (its module's), read from the shot file's `Name(field: value, ...)`.
#[derive(Debug)]
pub enum MaterialSchema {
    Env(super::env::EnvSchema),
    Chrome(super::chrome::ChromeSchema),
    Glass(super::glass::GlassSchema),
}

/// The materials' names in shot files, in [`MaterialSchema`]'s order.
pub const MATERIAL_NAMES: &[&str] = &["Env", "Chrome", "Glass"];

impl MaterialSchema {
    /// The material, checked by its own module.
    pub fn check(self) -> Result<Material, Invalid> {
        match self {
            MaterialSchema::Env(m) => m.check(),
            MaterialSchema::Chrome(m) => m.check(),
            MaterialSchema::Glass(m) => m.check(),
        }
    }
}

impl<'de> serde::Deserialize<'de> for MaterialSchema {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::{self, EnumAccess, Visitor};
        struct Materials;
        impl<'de> Visitor<'de> for Materials {
            type Value = MaterialSchema;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a material")
            }
            fn visit_enum<A: EnumAccess<'de>>(self, data: A) -> Result<MaterialSchema, A::Error> {
                let (Name(name), fields) = data.variant::<Name>()?;
                let fields = StructVariant(fields);
                Ok(match name.as_str() {
                    "Env" => MaterialSchema::Env(serde::Deserialize::deserialize(fields)?),
                    "Chrome" => MaterialSchema::Chrome(serde::Deserialize::deserialize(fields)?),
                    "Glass" => MaterialSchema::Glass(serde::Deserialize::deserialize(fields)?),
                    other => return Err(de::Error::unknown_variant(other, MATERIAL_NAMES)),
                })
            }
        }
        d.deserialize_enum("Material", MATERIAL_NAMES, Materials)
    }
}

/// A variant's name, read as an identifier.
struct Name(String);

impl<'de> serde::Deserialize<'de> for Name {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Id;
        impl serde::de::Visitor<'_> for Id {
            type Value = Name;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a material's name")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Name, E> {
                Ok(Name(v.to_string()))
            }
        }
        d.deserialize_identifier(Id)
    }
}

/// A struct variant's fields, read as a struct: how each material's schema (a struct of
/// its own) reads its variant's `(field: value, ...)`, with the errors a struct variant has.
struct StructVariant<A>(A);

impl<'de, A: serde::de::VariantAccess<'de>> serde::Deserializer<'de> for StructVariant<A> {
    type Error = A::Error;

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, A::Error> {
        self.0.struct_variant(fields, visitor)
    }

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, visitor: V) -> Result<V::Value, A::Error> {
        self.0.struct_variant(&[], visitor)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

impl Material {
    /// Whether the material reads the diffuse map D (an environment-mapped surface with a
    /// diffuse colour); chrome and glass do not.
    pub fn reads_diffuse(&self) -> bool {
        matches!(self, Material::Env { diffuse, .. } if *diffuse != Vec3::ZERO)
    }
}

/// What materials read: the world prepared for filtered lookups, its diffuse map, and the
/// kernels' tuning for reflections ([`Environment::new`]).
pub struct Environment<'a> {
    pub sampler: &'a Sampler,
    /// D: one map, or the key frames' maps weighted for the frame.
    pub diffuse: DiffuseBlend<'a>,
    pub reflection: FilterOptions,
    /// The shot's lights, for the materials that show highlights.
    pub lights: &'a [Light],
}

/// The largest ratio of a reflection's EWA ellipse, and of its swept region, before it is
/// widened (the background's are 16 and 32). A curved mirror's footprints are minified and
/// stretch towards its rim (by 1 / cos^2 of the angle of incidence on a sphere), and a
/// motion-blurred reflection sweeps far across the world in a small sphere, so the
/// background's bounds make its lookups long and costly. 8 is pbrt's default; the mirror
/// sphere stays more accurate than the background against its reference (the report's mirror
/// row, `worldproj report --only objects`), and the report's speed table has the cost.
pub const REFLECTION_MAX_ANISOTROPY: f64 = 8.0;

/// A glass lookup that carries less than this share of the pixel's light (a weak outer
/// reflection face on, the light leaving after an inner reflection) is filtered trilinearly
/// ([`Sampler::sample_cheap`]): isotropic, so blurrier where the footprint is long, by an
/// amount the weight makes small; it keeps a glass frame within twice a mirror frame (the
/// report's "cost of glass" table).
pub const MINOR_WEIGHT: f32 = 0.1;

impl<'a> Environment<'a> {
    /// The environment of `sampler` and `diffuse`, reflections filtered with the sampler's
    /// options and anisotropy bounded by [`REFLECTION_MAX_ANISOTROPY`].
    pub fn new(sampler: &'a Sampler, diffuse: &'a DiffuseMap) -> Environment<'a> {
        Environment {
            diffuse: DiffuseBlend::single(diffuse),
            ..Environment::new_with(sampler)
        }
    }

    fn new_with(sampler: &'a Sampler) -> Environment<'a> {
        let own = sampler.options();
        let reflection = FilterOptions {
            max_anisotropy: own.max_anisotropy.min(REFLECTION_MAX_ANISOTROPY),
            max_swept_anisotropy: own.max_swept_anisotropy.min(REFLECTION_MAX_ANISOTROPY),
            ..*own
        };
        Environment {
            sampler,
            diffuse: DiffuseBlend::none(),
            reflection,
            lights: &[],
        }
    }

    /// The environment of `sampler` alone, for materials that read no diffuse map (D reads
    /// zero).
    pub fn without_diffuse(sampler: &'a Sampler) -> Environment<'a> {
        Environment {
            diffuse: DiffuseBlend::none(),
            ..Environment::new_with(sampler)
        }
    }

    /// This environment with D blended from key frames' maps.
    pub fn with_diffuse(self, diffuse: DiffuseBlend<'a>) -> Environment<'a> {
        Environment { diffuse, ..self }
    }

    /// This environment with `lights`.
    pub fn with_lights(self, lights: &'a [Light]) -> Environment<'a> {
        Environment { lights, ..self }
    }

    /// The world filtered over `fp` for a reflection or refraction (black below a half-cube's
    /// horizon under the `error` policy: the policy guards the camera's view, not what
    /// surfaces reflect).
    fn lookup(&self, fp: &Footprint) -> Vec3 {
        self.sampler
            .sample_with(fp, &self.reflection)
            .unwrap_or(Vec3::ZERO)
    }

    /// The sum of glass lookups: those of [`MINOR_WEIGHT`] or more by EWA, the rest by the
    /// cheap trilinear lookup.
    fn lookups(&self, lookups: &[Lookup]) -> Vec3 {
        lookups
            .iter()
            .map(|l| {
                let s = if l.weight.max_element() < MINOR_WEIGHT {
                    self.sampler.sample_cheap(&l.fp, &self.reflection)
                } else {
                    self.sampler.sample_with(&l.fp, &self.reflection)
                };
                l.weight * s.unwrap_or(Vec3::ZERO)
            })
            .sum()
    }
}

impl Material {
    /// The colour of `hit` (on `inst`, the object hit) seen along `ray`.
    pub fn shade(
        &self,
        env: &Environment,
        hit: &SurfaceHit,
        ray: &RayCone,
        inst: &Instance,
    ) -> Vec3 {
        match *self {
            Material::Chrome {
                ref table,
                highlights,
            } => {
                let n = facing_normal(hit.normal, -ray.dir);
                let fp = reflection_footprint(hit, n, ray);
                let (e, spread) = elevation_spread(&fp);
                let mut c = table.filtered(e, spread, 0.0);
                if highlights && !env.lights.is_empty() {
                    c += highlight(env.lights, hit, n, ray);
                }
                c
            }
            Material::Glass { ior, tint, mode } => {
                let mut out = Lookups::default();
                glass_lookups(hit, ray, inst, ior, tint, mode, &mut out);
                env.lookups(&out)
            }
            Material::Env {
                diffuse,
                specular,
                roughness,
                ior,
            } => {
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
        }
    }
}

impl Material {
    /// The colour of a surface followed over a stretch of the shutter: its hits and rays at
    /// the stretch's start `a`, middle `m` and end `b` (each with the object hit then). D is averaged by Simpson's rule over
    /// the three normals; S is the world filtered over the region the reflection's footprint
    /// sweeps from `a`'s reflected direction through `m`'s to `b`'s
    /// ([`Sampler::sample_swept`]), which models a stretch that turns little; the caller
    /// splits a longer path into such stretches.
    pub fn shade_swept(
        &self,
        env: &Environment,
        a: (&SurfaceHit, &RayCone, &Instance),
        m: (&SurfaceHit, &RayCone, &Instance),
        b: (&SurfaceHit, &RayCone, &Instance),
    ) -> Vec3 {
        let [(h0, r0, i0), (hm, rm, im), (h1, r1, i1)] = [a, m, b];
        match *self {
            Material::Chrome {
                ref table,
                highlights,
            } => {
                // The middle's cone, swept from the start's elevation to the end's (through
                // the middle's: a stretch turns little).
                let footprint = |h: &SurfaceHit, r: &RayCone| {
                    reflection_footprint(h, facing_normal(h.normal, -r.dir), r)
                };
                let (f0, fm, f1) = (footprint(h0, r0), footprint(hm, rm), footprint(h1, r1));
                let ((e0, _), (_, spread), (e1, _)) = (
                    elevation_spread(&f0),
                    elevation_spread(&fm),
                    elevation_spread(&f1),
                );
                let mut c = table.filtered(e0, spread, e1 - e0);
                if highlights && !env.lights.is_empty() {
                    c += swept_highlights(env.lights, (h0, r0), (hm, rm), (h1, r1));
                }
                c
            }
            Material::Glass { ior, tint, mode } => {
                // Each lookup swept from the start's direction to the end's, with the
                // middle's footprint, where the three see the same sequence of surfaces;
                // else (a ray crossing the critical angle) Simpson's rule over the three.
                let mut at = [Lookups::default(); 3];
                for (out, (h, r, i)) in
                    at.iter_mut()
                        .zip([(h0, r0, i0), (hm, rm, im), (h1, r1, i1)])
                {
                    glass_lookups(h, r, i, ior, tint, mode, out);
                }
                let [l0, lm, l1] = &at;
                if l0.len() == lm.len() && lm.len() == l1.len() {
                    lm.iter()
                        .zip(l0.iter().zip(l1.iter()))
                        .map(|(m, (a, b))| {
                            let w = (a.weight + m.weight * 4.0 + b.weight) / 6.0;
                            let s = env.sampler.sample_swept_with(
                                &m.fp,
                                a.fp.dir,
                                b.fp.dir,
                                &env.reflection,
                            );
                            w * s.unwrap_or(Vec3::ZERO)
                        })
                        .sum()
                } else {
                    (env.lookups(l0) + env.lookups(lm) * 4.0 + env.lookups(l1)) / 6.0
                }
            }
            Material::Env {
                diffuse,
                specular,
                roughness,
                ior,
            } => {
                let n = |h: &SurfaceHit, r: &RayCone| facing_normal(h.normal, -r.dir);
                let (n0, nm, n1) = (n(h0, r0), n(hm, rm), n(h1, r1));
                let mut c = Vec3::ZERO;
                if diffuse != Vec3::ZERO {
                    let d =
                        env.diffuse.eval(n0) + env.diffuse.eval(nm) * 4.0 + env.diffuse.eval(n1);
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
                    let mirror =
                        |r: &RayCone, n: DVec3| (r.dir - n * (2.0 * r.dir.dot(n))).normalize();
                    let s = env.sampler.sample_swept_with(
                        &fp,
                        mirror(r0, n0),
                        mirror(r1, n1),
                        &env.reflection,
                    );
                    c += specular * s.unwrap_or(Vec3::ZERO);
                }
                c
            }
        }
    }
}

/// The lights' highlights on `hit` (unit normal `n` facing the viewer) seen along `ray`.
fn highlight(lights: &[Light], hit: &SurfaceHit, n: DVec3, ray: &RayCone) -> Vec3 {
    let dd = [ray.dx, ray.dy];
    let dn = dd.map(|d| hit.normal_change(hit.point_change(ray.dir, d)));
    light::highlights(lights, hit.point, n, ray.dir, dn, dd)
}

/// Highlights over a stretch of the shutter: the lights' lobes averaged along the path the
/// normal and the view take from the stretch's start through its middle to its end (a
/// quadratic through the three), in steps of a fraction of the lobe's width, each filtered
/// over the middle's footprint.
fn swept_highlights(
    lights: &[Light],
    a: (&SurfaceHit, &RayCone),
    m: (&SurfaceHit, &RayCone),
    b: (&SurfaceHit, &RayCone),
) -> Vec3 {
    let n = |(h, r): (&SurfaceHit, &RayCone)| facing_normal(h.normal, -r.dir);
    let (n0, nm, n1) = (n(a), n(m), n(b));
    let (v0, vm, v1) = (a.1.dir, m.1.dir, b.1.dir);
    let path = (nm - n0).length() + (n1 - nm).length() + (vm - v0).length() + (v1 - vm).length();
    let steps = ((8.0 * path / light::HIGHLIGHT_WIDTH).ceil() as usize).clamp(1, 64);
    let dd = [m.1.dx, m.1.dy];
    let dn = dd.map(|d| m.0.normal_change(m.0.point_change(m.1.dir, d)));
    let quad = |x0: DVec3, xm: DVec3, x1: DVec3, s: f64| {
        (x0 * (2.0 * (1.0 - s) * (0.5 - s))
            + xm * (4.0 * s * (1.0 - s))
            + x1 * (2.0 * s * (s - 0.5)))
            .normalize()
    };
    let mut sum = Vec3::ZERO;
    for i in 0..steps {
        let s = (i as f64 + 0.5) / steps as f64;
        let p = a.0.point.lerp(b.0.point, s);
        sum += light::highlights(lights, p, quad(n0, nm, n1, s), quad(v0, vm, v1, s), dn, dd);
    }
    sum / steps as f32
}

/// The elevation (degrees) of a footprint's direction and its change per pixel-filter radius:
/// the length of the elevation's gradient over the pixel, from the footprint's two axes. At
/// the poles, where elevation turns a corner, the footprint's angular size.
fn elevation_spread(fp: &Footprint) -> (f64, f64) {
    let r = fp.dir;
    let e = r.y.clamp(-1.0, 1.0).asin();
    let cos = (1.0 - r.y * r.y).max(0.0).sqrt();
    let size = fp.dx.length() + fp.dy.length();
    // d(asin y) = dy / cos, of the unit direction's change (its part across r).
    let along = |d: DVec3| (d.y - r.y * r.dot(d)) / cos.max(1e-12);
    let spread = if cos > size {
        along(fp.dx).hypot(along(fp.dy))
    } else {
        size
    };
    (e.to_degrees(), spread.to_degrees())
}

/// The Fresnel weight of a surface of refractive index `ior` (1 without one) seen along unit
/// `dir` with unit normal `n` facing the viewer.
fn fresnel_weight(ior: Option<f64>, n: DVec3, dir: DVec3) -> f32 {
    match ior {
        Some(eta) => fresnel_dielectric(-n.dot(dir), eta).reflected as f32,
        None => 1.0,
    }
}

/// `fp` widened by a lobe of radius `roughness * pi / 2` radians: the quadratic form of the
/// footprint's ellipse plus that of the lobe's circle, factored back into two axes.
pub fn widen(fp: Footprint, roughness: f64) -> Footprint {
    if roughness.is_nan() || roughness <= 0.0 {
        return fp;
    }
    let theta = roughness * std::f64::consts::FRAC_PI_2;
    // A tangent basis at the direction.
    let d = fp.dir;
    let helper = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t1 = d.cross(helper).normalize();
    let t2 = d.cross(t1);
    // The footprint's 2x2 matrix in that basis, and its second moments A A^T + theta^2 I.
    let (a, b) = (t1.dot(fp.dx), t1.dot(fp.dy));
    let (c, e) = (t2.dot(fp.dx), t2.dot(fp.dy));
    let sxx = a * a + b * b + theta * theta;
    let syy = c * c + e * e + theta * theta;
    let sxy = a * c + b * e;
    // Eigen-decomposition of the symmetric 2x2 [[sxx, sxy], [sxy, syy]].
    let mean = 0.5 * (sxx + syy);
    let diff = 0.5 * (sxx - syy);
    let root = (diff * diff + sxy * sxy).sqrt();
    let (l1, l2) = (mean + root, (mean - root).max(0.0));
    let angle = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let (s, co) = angle.sin_cos();
    let e1 = t1 * co + t2 * s;
    let e2 = t2 * co - t1 * s;
    Footprint {
        dir: d,
        dx: e1 * l1.sqrt(),
        dy: e2 * l2.sqrt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad_form(fp: &Footprint, v: DVec3) -> f64 {
        // v^T (dx dx^T + dy dy^T) v
        fp.dx.dot(v).powi(2) + fp.dy.dot(v).powi(2)
    }

    #[test]
    fn widening_adds_the_lobe_to_the_second_moments() {
        let fp = Footprint {
            dir: DVec3::new(0.3, 0.4, -0.866).normalize(),
            dx: DVec3::new(0.01, 0.002, 0.0),
            dy: DVec3::new(0.0, 0.004, 0.003),
        };
        let r = 0.2;
        let w = widen(fp, r);
        let th2 = (r * std::f64::consts::FRAC_PI_2).powi(2);
        let d = fp.dir;
        for v in [DVec3::X, DVec3::Y, DVec3::new(1.0, -2.0, 0.5)] {
            let v = (v - d * d.dot(v)).normalize();
            let want = quad_form(&fp, v) + th2;
            assert!(
                (quad_form(&w, v) - want).abs() < 1e-12 * want.max(1.0),
                "{v}"
            );
        }
        assert_eq!(widen(fp, 0.0), fp);
    }
}
