//! The foreground level (Greene 1986, section 9): near objects rendered from models at each
//! frame, shaded by environment mapping, and composited over the background level.
//!
//! Primary rays leave the camera's position along the directions of the same [`View`] that
//! renders the background, so the two levels line up exactly for every lens. Objects are
//! culled per tile of pixels: the directions a tile's samples can take lie in a cone, and only
//! objects whose bounding spheres meet it are tested there.
//!
//! Pass 1 probes each pixel by one ray through its centre (at the shutter's open, middle and
//! close when something moves); in a still frame the probe's hit is shaded at once with the
//! pixel's whole footprint (the reflection filtered by EWA there). Pass 2 looks at each
//! pixel's 3x3 neighbourhood of probes:
//! - all see the same object with nearly the same normal, or nothing: the pass-1 value
//!   stands; with motion, a pixel that sees one object all through the shutter is followed
//!   from open to close and shaded over that path ([`Material::shade_swept`]: the
//!   reflection filtered over the region its footprint sweeps, as the background's swept
//!   EWA does);
//! - with motion, a pixel that sees one object all around but whose normal turns fast (a
//!   curved or creased surface) is followed so too, its footprint the whole pixel's; one
//!   covered all through the shutter where two objects meet is followed so at four points of
//!   its disc;
//! - anything else (a silhouette, a crease, something crossing the pixel) is supersampled
//!   over the pixel filter's disc ([`crate::filter::kernel`]) on a jittered `grid x grid`
//!   pattern weighted by the kernel, each sample at its own shutter time with its own poses
//!   and a footprint of the samples' spacing; where an edge may cross the disc, coverage
//!   comes from `cover_grid x cover_grid` cheaper probes (a distance each). Alpha is the
//!   kernel-weighted (and so time-averaged) coverage.

use std::time::Instant;

use glam::{DQuat, DVec2, DVec3, Vec3};

use super::camera::{CameraPath, Keyframe, RotationInterp};
use super::motion::Shutter;
use crate::error::Result;
use crate::filter::kernel::weight;
use crate::filter::LensFootprints;
use crate::math::Rng;
use crate::projection::View;
use crate::scene::{Placement, Shape};
use crate::shading::occlusion::WorldLight;
use crate::shading::{Environment, LightPaths, Material};
use crate::world::Image;

mod classify;
mod follow;
mod frame;
mod near;
mod occlusion;
mod rays;
mod supersample;
mod tiles;

use frame::ObjectFrame;

/// An object key, validated (radians, positive scale).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ObjectKey {
    pub frame: f64,
    pub position: DVec3,
    pub rotation: DQuat,
    pub scale: DVec3,
}

/// An object's keyed path: position by Catmull-Rom and rotation by squad, as the camera's;
/// scale linearly between keys (so it never crosses zero).
#[derive(Clone, Debug)]
pub struct ObjectPath {
    path: CameraPath,
    scales: Vec<(f64, DVec3)>,
}

impl ObjectPath {
    /// `keys` must be non-empty with increasing frames (as shot files guarantee).
    pub fn new(keys: &[ObjectKey]) -> ObjectPath {
        let path = CameraPath::new(
            keys.iter()
                .map(|k| Keyframe {
                    frame: k.frame,
                    position: k.position,
                    world_from_camera: k.rotation,
                    fov: None,
                })
                .collect(),
            RotationInterp::Squad,
        );
        ObjectPath {
            path,
            scales: keys.iter().map(|k| (k.frame, k.scale)).collect(),
        }
    }

    /// Where the object stands at frame time `t` (held before the first key and after the
    /// last).
    pub fn at(&self, t: f64) -> Placement {
        let pose = self.path.pose(t);
        let s = &self.scales;
        let scale = if t <= s[0].0 {
            s[0].1
        } else if t >= s[s.len() - 1].0 {
            s[s.len() - 1].1
        } else {
            let i = s.partition_point(|k| k.0 <= t) - 1;
            let f = (t - s[i].0) / (s[i + 1].0 - s[i].0);
            s[i].1.lerp(s[i + 1].1, f)
        };
        Placement {
            position: pose.position,
            rotation: pose.world_from_camera,
            scale,
        }
    }
}

/// A near object of a shot.
#[derive(Clone, Debug)]
pub struct SceneObject {
    pub name: String,
    pub shape: Shape,
    pub material: Material,
    pub path: ObjectPath,
}

impl SceneObject {
    /// An object standing still at `position`, unturned and unscaled.
    pub fn still(name: &str, shape: Shape, material: Material, position: DVec3) -> SceneObject {
        SceneObject {
            name: name.into(),
            shape,
            material,
            path: ObjectPath::new(&[ObjectKey {
                frame: 1.0,
                position,
                rotation: DQuat::IDENTITY,
                scale: DVec3::ONE,
            }]),
        }
    }
}

/// The camera at one time: its view (lens and turn) and its position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCamera {
    pub view: View,
    pub eye: DVec3,
}

/// Tuning of the object renderer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectOptions {
    /// A supersampled pixel takes `grid x grid` jittered samples over the filter's square
    /// (those inside its disc count).
    pub grid: usize,
    /// A supersampled pixel's coverage, depth and normal come from `cover_grid x cover_grid`
    /// jittered probes (a ray each, unshaded).
    pub cover_grid: usize,
    /// `grid` and `cover_grid` for a pixel that something crosses during the shutter: its
    /// samples spread over the exposure as well as the pixel, and its edge is blurred by the
    /// motion, so fewer serve.
    pub moving_grid: usize,
    pub moving_cover_grid: usize,
    /// Neighbouring probes whose normals' cosine is below this make a pixel supersampled.
    pub normal_cos: f64,
    /// Shutter times per frame (stratified over the exposure) when something moves.
    pub times: usize,
    /// Seeds the jitter (with the pixel and frame), so a frame renders the same every time.
    pub seed: u64,
    /// How far reflections and refractions go between the objects, and whether they hide
    /// the world's light from each other (the shot's `light_paths:`).
    pub light_paths: LightPaths,
}

impl Default for ObjectOptions {
    fn default() -> Self {
        ObjectOptions {
            grid: 4,
            cover_grid: 12,
            moving_grid: 3,
            moving_cover_grid: 8,
            normal_cos: 0.95,
            times: 32,
            seed: 0x0b1e_c7a1,
            light_paths: LightPaths::default(),
        }
    }
}

/// The foreground level of one frame, per pixel: premultiplied colour, coverage alpha,
/// distance from the camera along the ray to the nearest hit (+inf where no object is), and
/// the unit world-space normal there (zero where no object is).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectLayers {
    pub width: usize,
    pub height: usize,
    pub colour: Vec<Vec3>,
    pub alpha: Vec<f32>,
    pub depth: Vec<f32>,
    pub normal: Vec<Vec3>,
    /// With catchers in the shot, the shadow layer ([`crate::pipeline::shadows`]): per
    /// pixel, the share of the world's light the catcher seen there keeps past the objects
    /// (1 where none is seen); the background is multiplied by it under the objects.
    pub shadow: Option<Vec<Vec3>>,
    /// Pixels that were supersampled.
    pub supersampled: usize,
    /// Where the time went: placing the objects and culling them per tile, the first pass
    /// (probes, and shading every pixel once), the second (supersampling complex pixels).
    pub times: [std::time::Duration; 3],
}

/// One pixel's foreground values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Px {
    colour: Vec3,
    alpha: f32,
    depth: f32,
    normal: Vec3,
}

impl ObjectLayers {
    /// A frame with no object in it yet.
    fn empty(width: usize, height: usize) -> ObjectLayers {
        let n = width * height;
        ObjectLayers {
            width,
            height,
            colour: vec![Vec3::ZERO; n],
            alpha: vec![0.0; n],
            depth: vec![f32::INFINITY; n],
            normal: vec![Vec3::ZERO; n],
            shadow: None,
            supersampled: 0,
            times: [std::time::Duration::ZERO; 3],
        }
    }
}

pub(super) const EMPTY: Px = Px {
    colour: Vec3::ZERO,
    alpha: 0.0,
    depth: f32::INFINITY,
    normal: Vec3::ZERO,
};

/// Renders the objects of one frame (time `frame`, over `shutter` when given) as seen by
/// `camera_at(t)`, at `width x height`. `centres`, when given, holds the lens's pixel-centre
/// Jacobians (the background's table): used wherever a time's view has that lens.
#[allow(clippy::too_many_arguments)]
pub fn render_objects(
    objects: &[SceneObject],
    env: &Environment,
    camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
    frame: f64,
    shutter: Option<&Shutter>,
    width: usize,
    height: usize,
    centres: Option<&LensFootprints>,
    opts: &ObjectOptions,
) -> Result<ObjectLayers> {
    let light = opts
        .light_paths
        .needs_light(objects.iter().map(|o| &o.material))
        .then(|| WorldLight::of(env.sampler));
    let shading = Shading {
        envs: &[env],
        env_of: &vec![0; objects.len()],
        light: light.as_ref(),
    };
    render_objects_in(
        objects, &shading, camera_at, frame, shutter, width, height, centres, opts,
    )
}

/// What each object is shaded from: `envs[env_of[i]]` for object `i` (the near objects of a
/// scene split into levels are shaded by the far level, the shot's own by the whole scene).
pub struct Shading<'a, 'e> {
    pub envs: &'a [&'a Environment<'e>],
    pub env_of: &'a [usize],
    /// The world's light the objects hide from each other, with `occlusion` on
    /// ([`LightPaths::occlusion`]); `None` hides nothing.
    pub light: Option<&'a WorldLight>,
}

/// [`render_objects`] with each object shaded from its own environment.
#[allow(clippy::too_many_arguments)]
pub fn render_objects_in(
    objects: &[SceneObject],
    shading: &Shading,
    camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
    frame: f64,
    shutter: Option<&Shutter>,
    width: usize,
    height: usize,
    centres: Option<&LensFootprints>,
    opts: &ObjectOptions,
) -> Result<ObjectLayers> {
    let clock = Instant::now();
    let f = ObjectFrame::new(
        objects, shading, camera_at, frame, shutter, width, height, centres, opts,
    )?;
    let placing = clock.elapsed();
    let clock = Instant::now();
    let (mut layers, probes) = f.probe_pass();
    let pass1 = clock.elapsed();
    let clock = Instant::now();
    layers.supersampled = f.refine_pass(&probes, &mut layers);
    layers.times = [placing, pass1, clock.elapsed()];
    Ok(layers)
}

/// Calls `f(offset, weight, index)` for each sample of a jittered `n x n` grid over the
/// pixel filter's square [-1, 1]^2 (in pixels) that falls inside its disc, with the kernel's
/// weight there.
fn jittered(rng: &mut Rng, n: usize, mut f: impl FnMut(DVec2, f64, usize)) {
    let step = 2.0 / n as f64;
    for j in 0..n {
        for i in 0..n {
            let o = DVec2::new(
                (i as f64 + rng.next_f64()) * step - 1.0,
                (j as f64 + rng.next_f64()) * step - 1.0,
            );
            let w = weight(o.length_squared() as f32) as f64;
            if w > 0.0 {
                f(o, w, j * n + i);
            }
        }
    }
}

/// The premultiplied "over" of `fg` onto `bg`: `fg + (1 - alpha) bg` per pixel, the
/// background first multiplied by the shadow layer when there is one. Where no object is
/// (alpha 0, colour 0) and no shadow, the background is copied, bit for bit.
pub fn composite(bg: &Image, fg: &ObjectLayers) -> Image {
    let mut out = bg.clone();
    if let Some(shadow) = &fg.shadow {
        for (px, s) in out.pixels.iter_mut().zip(shadow) {
            *px *= *s;
        }
    }
    for (i, px) in out.pixels.iter_mut().enumerate() {
        let a = fg.alpha[i];
        if a == 0.0 && fg.colour[i] == Vec3::ZERO {
            continue;
        }
        *px = fg.colour[i] + *px * (1.0 - a);
    }
    out
}
