//! Near objects: shapes (spheres, planes, triangle meshes) placed in the world by keyed
//! transforms, and ray intersection against them. Nothing here reads files or knows about
//! shading; [`crate::io`] loads meshes, [`crate::shading`] colours what a ray hits.

pub mod bvh;
pub mod mesh;
