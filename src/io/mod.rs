//! The edges of the program, where files are read and written: images, cube layouts,
//! prepared worlds, world specifications, shot files and models (OBJ, glTF). Every write is
//! atomic ([`atomic`]); every read checks sizes before allocating.

pub mod atomic;
pub mod exr_layers;
pub mod exr_order;
pub mod image_file;
pub mod layout;
pub mod model;
pub mod prepared;
pub mod ron_error;
pub mod sequence;
pub mod shot;
pub mod spec;
