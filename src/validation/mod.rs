//! The honest references every method is judged against: the pixel filter integrated by
//! supersampling through the exact projection ([`reference`](mod@reference)), analytic
//! worlds whose truth is known ([`worlds`]), near objects by brute force ([`objects`])
//! shaded by the materials' definitions ([`materials`]), scenes that judge worlds baked from
//! models ([`scenes`]), and error figures ([`metrics`]). Used by the tests, the benches, the
//! report and `worldproj compare`; nothing in the rendering path depends on it. It stands
//! beside the layers and uses math to pipeline, never io or scheduler, and its references
//! call none of the renderer's shading functions: of shading it names only types and
//! constants (`tests/layers.rs` checks both).

pub mod materials;
pub mod metrics;
pub mod objects;
pub mod paths;
pub mod reference;
pub mod scenes;
pub mod shadows;
pub mod worlds;
