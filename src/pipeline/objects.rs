//! The foreground level (Greene 1986, section 9): near objects rendered from models at each
//! frame, shaded by environment mapping, and composited over the background level.
//!
//! Primary rays leave the camera's position along the directions of the same [`View`] that
//! renders the background, so the two levels line up exactly for every lens. Each pixel is
//! first probed by one ray through its centre (at the shutter's open, middle and close when
//! there is one). A pixel whose probes and whose eight neighbours' probes all hit the same
//! object with nearly the same normal (or all miss) is shaded once, at its centre, with the
//! pixel's whole footprint (the reflection is filtered by EWA there). Any other pixel (a
//! silhouette, a crease, something moving across it) is supersampled over the pixel filter's
//! disc ([`crate::filter::kernel`]) on a jittered `grid x grid` pattern, weighted by the
//! kernel, each sample at its own shutter time with its own poses and a footprint of the
//! samples' spacing. Alpha is the kernel-weighted (and so time-averaged) coverage.

use glam::{DQuat, DVec2, DVec3, Vec3};
use rayon::prelude::*;

use super::camera::{CameraPath, Keyframe, RotationInterp};
use super::motion::Shutter;
use crate::error::Result;
use crate::filter::kernel::pixel_weight;
use crate::math::Rng;
use crate::projection::View;
use crate::scene::{closest_hit, Instance, Placement, Shape, SurfaceHit};
use crate::shading::{Environment, Material, RayCone};
use crate::world::Image;

/// An object key, validated (radians, positive scale).
#[derive(Clone, Copy, Debug, PartialEq)]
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
    /// Neighbouring probes whose normals' cosine is below this make a pixel supersampled.
    pub normal_cos: f64,
    /// Shutter times per frame (stratified over the exposure) when something moves.
    pub times: usize,
    /// Seeds the jitter (with the pixel and frame), so a frame renders the same every time.
    pub seed: u64,
}

impl Default for ObjectOptions {
    fn default() -> Self {
        ObjectOptions {
            grid: 4,
            cover_grid: 12,
            normal_cos: 0.95,
            times: 8,
            seed: 0x0b1e_c7a1,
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
    /// Pixels that were supersampled.
    pub supersampled: usize,
}

/// One pixel's foreground values.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Px {
    colour: Vec3,
    alpha: f32,
    depth: f32,
    normal: Vec3,
}

const EMPTY: Px = Px {
    colour: Vec3::ZERO,
    alpha: 0.0,
    depth: f32::INFINITY,
    normal: Vec3::ZERO,
};

/// What the centre probe of a pixel saw: the object and its normal.
type Probe = Option<(usize, DVec3)>;

/// Renders the objects of one frame (time `frame`, over `shutter` when given) as seen by
/// `camera_at(t)`, at `width x height`.
#[allow(clippy::too_many_arguments)]
pub fn render_objects(
    objects: &[SceneObject],
    env: &Environment,
    camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
    frame: f64,
    shutter: Option<&Shutter>,
    width: usize,
    height: usize,
    opts: &ObjectOptions,
) -> Result<ObjectLayers> {
    // The times the frame is sampled at, each with its camera and placed objects.
    let times: Vec<f64> = match shutter {
        Some(s) if s.length() > 0.0 => (0..opts.times.max(1))
            .map(|k| frame + s.time_at((k as f64 + 0.5) / opts.times.max(1) as f64))
            .collect(),
        _ => vec![frame],
    };
    let place = |t: f64| -> Result<(FrameCamera, Vec<Instance>)> {
        let cam = camera_at(t)?;
        let inst = objects
            .iter()
            .enumerate()
            .map(|(i, o)| Instance::new(o.shape.clone(), i, &o.path.at(t)))
            .collect();
        Ok((cam, inst))
    };
    let mut states = times
        .iter()
        .map(|&t| place(t))
        .collect::<Result<Vec<_>>>()?;
    // Nothing moves during the shutter: one time is enough.
    let still = states.windows(2).all(|w| {
        w[0].0 == w[1].0
            && w[0]
                .1
                .iter()
                .zip(&w[1].1)
                .all(|(a, b)| a.centre == b.centre && a.same_placement(b))
    });
    if still && states.len() > 1 {
        let mid = states.len() / 2;
        states = vec![states.swap_remove(mid)];
    }
    let k_mid = states.len() / 2;
    let probe_times: Vec<usize> = {
        let mut v = vec![0, k_mid, states.len() - 1];
        v.dedup();
        v
    };
    let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
    let centre_uv = |x: usize, y: usize| DVec2::new((x as f64 + 0.5) * sx, (y as f64 + 0.5) * sy);

    // Pass 1: the centre probes.
    let np = probe_times.len();
    let mut probes: Vec<Probe> = vec![None; width * height * np];
    probes
        .par_chunks_mut(width * np)
        .enumerate()
        .for_each(|(y, row)| {
            for x in 0..width {
                for (slot, &k) in probe_times.iter().enumerate() {
                    let (cam, inst) = &states[k];
                    row[x * np + slot] = cam
                        .view
                        .dir_from_uv(centre_uv(x, y))
                        .and_then(|d| closest_hit(inst, cam.eye, d))
                        .map(|h| (h.id, h.normal));
                }
            }
        });
    let probe = |x: usize, y: usize, slot: usize| probes[(y * width + x) * np + slot];
    let agrees = |a: Probe, b: Probe| match (a, b) {
        (None, None) => true,
        (Some((i, n)), Some((j, m))) => i == j && n.dot(m) >= opts.normal_cos,
        _ => false,
    };
    let simple = |x: usize, y: usize| {
        let c = probe(x, y, 0);
        for slot in 0..np {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                    if nx < 0 || ny < 0 || nx >= width as i64 || ny >= height as i64 {
                        continue;
                    }
                    if !agrees(c, probe(nx as usize, ny as usize, slot)) {
                        return false;
                    }
                }
            }
        }
        true
    };

    // Pass 2: shade.
    let shade = |hit: &SurfaceHit, ray: &RayCone| objects[hit.id].material.shade(env, hit, ray);
    let ray_at = |k: usize, uv: DVec2, spread: f64| -> Option<RayCone> {
        let j = states[k].0.view.dir_jacobian(uv)?;
        Some(RayCone {
            dir: j.dir,
            dx: j.d_du * (sx * spread),
            dy: j.d_dv * (sy * spread),
        })
    };
    let grid = opts.grid.max(1);
    let cover_grid = opts.cover_grid.max(1);
    let spacing = 2.0 / grid as f64;
    let mut pixels = vec![EMPTY; width * height];
    let supersampled: usize = pixels
        .par_chunks_mut(width)
        .enumerate()
        .map(|(y, row)| {
            let mut count = 0;
            for (x, px) in row.iter_mut().enumerate() {
                let uv = centre_uv(x, y);
                if simple(x, y) {
                    if probe(x, y, 0).is_none() {
                        continue;
                    }
                    let Some(ray) = ray_at(k_mid, uv, 1.0) else {
                        continue;
                    };
                    let (cam, inst) = &states[k_mid];
                    if let Some(h) = closest_hit(inst, cam.eye, ray.dir) {
                        *px = Px {
                            colour: shade(&h, &ray),
                            alpha: 1.0,
                            depth: h.t as f32,
                            normal: h.normal.as_vec3(),
                        };
                    }
                    continue;
                }
                // A pixel the lens does not cover at its centre stays empty, like the
                // background's.
                if states[k_mid].0.view.dir_from_uv(uv).is_none() {
                    continue;
                }
                count += 1;
                let mut rng = Rng(opts.seed
                    ^ (frame.to_bits()).wrapping_mul(0x9e37_79b9_7f4a_7c15)
                    ^ ((y * width + x) as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
                // Coverage, depth and normal from many cheap probes (a ray each, no shading).
                let (mut wsum, mut cover) = (0.0f64, 0.0f64);
                let mut normal = DVec3::ZERO;
                let mut depth = f64::INFINITY;
                let mut first_hit: Option<(usize, DVec2)> = None;
                let offset = rng.next_u64() as usize;
                jittered(&mut rng, cover_grid, |o, w, s| {
                    let k = (offset + s * 5) % states.len();
                    let suv = DVec2::new(uv.x + o.x * sx, uv.y + o.y * sy);
                    let (cam, inst) = &states[k];
                    let Some(d) = cam.view.dir_from_uv(suv) else {
                        return;
                    };
                    wsum += w;
                    if let Some(h) = closest_hit(inst, cam.eye, d) {
                        cover += w;
                        normal += h.normal * w;
                        depth = depth.min(h.t);
                        first_hit.get_or_insert((k, suv));
                    }
                });
                if !(wsum > 0.0 && cover > 0.0) {
                    continue;
                }
                // Colour from fewer shaded samples, each with a footprint of their spacing.
                let (mut colour, mut shaded) = (DVec3::ZERO, 0.0f64);
                jittered(&mut rng, grid, |o, w, s| {
                    let k = (offset + s * 5) % states.len();
                    let suv = DVec2::new(uv.x + o.x * sx, uv.y + o.y * sy);
                    let Some(ray) = ray_at(k, suv, spacing) else {
                        return;
                    };
                    let (cam, inst) = &states[k];
                    if let Some(h) = closest_hit(inst, cam.eye, ray.dir) {
                        colour += shade(&h, &ray).as_dvec3() * w;
                        shaded += w;
                    }
                });
                if shaded == 0.0 {
                    // Covered too thinly for the shaded samples to land: one where a probe did.
                    if let Some((k, suv)) = first_hit {
                        let (cam, inst) = &states[k];
                        if let Some(ray) = ray_at(k, suv, spacing) {
                            if let Some(h) = closest_hit(inst, cam.eye, ray.dir) {
                                colour = shade(&h, &ray).as_dvec3();
                                shaded = 1.0;
                            }
                        }
                    }
                }
                let alpha = cover / wsum;
                *px = Px {
                    colour: if shaded > 0.0 {
                        (colour * (alpha / shaded)).as_vec3()
                    } else {
                        Vec3::ZERO
                    },
                    alpha: alpha as f32,
                    depth: depth as f32,
                    normal: normal.normalize_or_zero().as_vec3(),
                };
            }
            count
        })
        .sum();
    Ok(ObjectLayers {
        width,
        height,
        colour: pixels.iter().map(|p| p.colour).collect(),
        alpha: pixels.iter().map(|p| p.alpha).collect(),
        depth: pixels.iter().map(|p| p.depth).collect(),
        normal: pixels.iter().map(|p| p.normal).collect(),
        supersampled,
    })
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
            let w = pixel_weight(o.length_squared());
            if w > 0.0 {
                f(o, w, j * n + i);
            }
        }
    }
}

/// The premultiplied "over" of `fg` onto `bg`: `fg + (1 - alpha) bg` per pixel. Where no
/// object is (alpha 0, colour 0) the background is copied, bit for bit.
pub fn composite(bg: &Image, fg: &ObjectLayers) -> Image {
    let mut out = bg.clone();
    for (i, px) in out.pixels.iter_mut().enumerate() {
        let a = fg.alpha[i];
        if a == 0.0 && fg.colour[i] == Vec3::ZERO {
            continue;
        }
        *px = fg.colour[i] + *px * (1.0 - a);
    }
    out
}
