//! Shading near objects by environment mapping (Greene 1986, sections 5 and 7): the diffuse
//! illumination map D indexed by the normal, and specular illumination S filtered over each
//! pixel's reflection cone by the world's [`crate::filter::Sampler`].
//!
//! A material is one module holding its schema (the shot file's form), its checks and its
//! shading, still and swept: [`env`] (the paper's `dc * D + sc * S`), [`chrome`] (cheap
//! chrome), [`glass`]. [`Material`] has one arm per material, and [`MaterialSchema`] with
//! [`MATERIAL_NAMES`] registers each once; both are here.
//!

pub mod chrome;
pub mod diffuse;
pub mod diffuse_keys;
pub mod env;
pub mod environment;
pub mod fresnel;
pub mod glass;
pub mod light;
pub mod occlusion;
pub mod paths;
pub mod rays;

pub use environment::{Environment, Sight};
pub use glass::GlassMode;
pub use light::Light;
pub use paths::{LightPaths, Near, Paths, Ray};
pub use rays::RayCone;

use std::sync::Arc;

use glam::Vec3;

use crate::named::Ident;
use chrome::ChromeTable;
use environment::Invalid;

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
    /// A shadow catcher: the real ground the world already holds, standing in for it. No
    /// ray meets it (the renderer keeps it out of the objects it traces); it receives the
    /// near objects' shadows, the frame's shadow layer ([`crate::pipeline::shadows`]).
    Catcher,
}

/// Every material a shot may name, registered here once: each arm is the material's schema
/// (its module's), read from the shot file's `Name(field: value, ...)`.
#[derive(Debug)]
pub enum MaterialSchema {
    Env(env::EnvSchema),
    Chrome(chrome::ChromeSchema),
    Glass(glass::GlassSchema),
    /// `Catcher`: no fields.
    Catcher,
}

/// The materials' names in shot files, in [`MaterialSchema`]'s order.
pub const MATERIAL_NAMES: &[&str] = &["Env", "Chrome", "Glass", "Catcher"];

impl MaterialSchema {
    /// The material, checked by its own module.
    pub fn check(self) -> Result<Material, Invalid> {
        match self {
            MaterialSchema::Env(m) => m.check(),
            MaterialSchema::Chrome(m) => m.check(),
            MaterialSchema::Glass(m) => m.check(),
            MaterialSchema::Catcher => Ok(Material::Catcher),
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
                use serde::de::VariantAccess;
                let (Ident(name), fields) = data.variant::<Ident>()?;
                if name == "Catcher" {
                    fields.unit_variant()?;
                    return Ok(MaterialSchema::Catcher);
                }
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

impl Material {
    /// The colour of the surface `seen`, at an instant or over a stretch of the shutter
    /// (its start, middle and end, each with the object hit then: the caller splits a
    /// longer path into stretches that turn little), its reflections and refractions
    /// meeting what `paths` lets them ([`Paths::WORLD`]: the world alone). Each material's
    /// `shade` is written once over [`Sight`].
    pub fn shade(&self, env: &Environment, seen: Sight, paths: &Paths) -> Vec3 {
        match *self {
            Material::Env {
                diffuse,
                specular,
                roughness,
                ior,
            } => env::shade(env, &seen, paths, diffuse, specular, roughness, ior),
            Material::Chrome {
                ref table,
                highlights,
            } => chrome::shade(env, &seen, paths, table, highlights),
            Material::Glass { ior, tint, mode } => glass::shade(env, &seen, paths, ior, tint, mode),
            // Never met by a ray: the renderer keeps catchers out of the objects it traces.
            Material::Catcher => Vec3::ZERO,
        }
    }
}
