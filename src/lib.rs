//! worldproj: world projections and a shot renderer, after Ned Greene, "Environment Mapping
//! and Other Applications of World Projections" (1986).
//!
//! Conventions, stated once (docs/conventions.md has the table):
//! - World space is right-handed, +Y up; the default camera looks along -Z, +X to its right.
//! - Angles are radians in code, degrees in shot files and on the command line.
//! - Colour is linear, scene-referred `f32` RGB inside; sRGB only at 8-bit file boundaries.
//! - Image coordinates `uv` are in [0, 1]^2, u right, v down; pixel (i, j) of a W x H image
//!   has its centre at ((i + 0.5) / W, (j + 0.5) / H). These match ffmpeg's v360.
//!
//! Layers, each using only those before it: [`math`] -> [`projection`] -> [`world`] ->
//! [`filter`] -> [`scene`] -> [`shading`] -> [`pipeline`] -> [`io`] -> [`scheduler`];
//! [`validation`] holds the references the tests and the report judge against. The `worldproj` command (the `cli`
//! feature) sits on top.

pub mod error;
pub mod filter;
pub mod io;
pub mod math;
pub mod named;
pub mod pipeline;
pub mod projection;
pub mod scene;
pub mod scheduler;
pub mod shading;
pub mod validation;
pub mod world;
