//! What happens to a shot between its file and its frames: the camera path, frame ranges,
//! planning (which faces, levels and tiles the frames read) and motion blur over the shutter.
//! Pure computation; the scheduler ([`crate::scheduler`]) drives it and does the I/O.

pub mod camera;
pub mod frames;
pub mod layers;
pub mod motion;
pub mod objects;
pub mod plan;
pub mod scene_bake;
pub mod shadows;
