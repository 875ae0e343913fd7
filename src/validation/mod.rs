//! The honest references every method is judged against: the pixel filter integrated by
//! supersampling through the exact projection ([`reference`]), analytic worlds whose truth is
//! known ([`worlds`]), and error figures ([`metrics`]). Used by the tests, the benches, the
//! report and `worldproj compare`; nothing in the rendering path depends on it.

pub mod metrics;
pub mod objects;
pub mod reference;
pub mod scenes;
pub mod worlds;
