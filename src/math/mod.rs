//! The bottom layer: the scalar and vector types projections are written over, the axes and
//! cube faces every other module relies on, and small numerics. Nothing here knows about
//! images, worlds or files.

pub mod dual;
pub mod geom;
pub mod numeric;
pub mod rng;

pub use geom::{mat, world_from_camera_ypr, yaw_pitch_towards, CubeFace, FaceSet, FaceUv};
pub use rng::Rng;
