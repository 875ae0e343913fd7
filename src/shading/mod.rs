//! Shading near objects by environment mapping (Greene 1986, sections 5 and 7): the diffuse
//! illumination map D indexed by the normal, and specular illumination S filtered over each
//! pixel's reflection cone by the world's [`crate::filter::Sampler`].

pub mod chrome;
pub mod diffuse;
pub mod diffuse_keys;
pub mod env;
pub mod fresnel;
pub mod glass;
pub mod light;
pub mod material;
pub mod rays;

pub use glass::GlassMode;
pub use light::Light;
pub use material::{Environment, Material, MaterialSchema, RayCone};
