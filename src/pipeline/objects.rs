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

use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};
use rayon::prelude::*;

use super::camera::{CameraPath, Keyframe, RotationInterp};
use super::motion::Shutter;
use crate::error::Result;
use crate::filter::kernel::{edge_coverage, weight};
use crate::filter::LensFootprints;
use crate::math::Rng;
use crate::projection::{DirJacobian, Flat, RayView, View};
use crate::scene::{Instance, Placement, Shape, SurfaceHit};
use crate::shading::material::reflection_footprint;
use crate::shading::{Environment, Material, RayCone};
use crate::world::Image;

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
    /// Where the time went: placing the objects and culling them per tile, the first pass
    /// (probes, and shading every pixel once), the second (supersampling complex pixels).
    pub times: [std::time::Duration; 3],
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

/// The rays of a supersampled pixel at one time. Within the pixel filter's disc (one pixel
/// around the centre) a sample's ray is the centre's exact ray moved along the lens's exact
/// Jacobian there: first order, so its error is second order in the offset. That holds the
/// samples to 1/100 of a pixel wherever it is used: checked against the exact rays at eight
/// points round the disc's square; where they differ by more (or the lens shows nothing at
/// one of them, near a fisheye's rim) every sample is traced exactly.
#[derive(Clone, Copy, Debug)]
struct PixelRays {
    /// The centre's ray and its change per pixel (not per unit of uv).
    j: DirJacobian,
    uv: DVec2,
    step: DVec2,
    linear: bool,
}

impl PixelRays {
    fn new(rays: &RayView, j: DirJacobian, uv: DVec2, sx: f64, sy: f64) -> PixelRays {
        let mut p = PixelRays::unchecked(j, uv, sx, sy, true);
        let tol = 0.01 * p.j.d_du.length().min(p.j.d_dv.length());
        p.linear = [
            (-1.0, -1.0),
            (0.0, -1.0),
            (1.0, -1.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (-1.0, 1.0),
            (-1.0, 0.0),
        ]
        .into_iter()
        .all(|(ox, oy)| {
            let o = DVec2::new(ox, oy);
            rays.dir_from_uv(uv + o * p.step)
                .is_some_and(|d| (p.first_order(o) - d).length() <= tol)
        });
        p
    }

    /// The pixel's rays from `j` (per unit of uv) with `linear` given: the check of
    /// [`PixelRays::new`] depends only on the lens and the pixel, not on how the view is
    /// turned, so the times of a shutter that share a lens share its answer.
    fn unchecked(j: DirJacobian, uv: DVec2, sx: f64, sy: f64, linear: bool) -> PixelRays {
        PixelRays {
            j: DirJacobian {
                dir: j.dir,
                d_du: j.d_du * sx,
                d_dv: j.d_dv * sy,
            },
            uv,
            step: DVec2::new(sx, sy),
            linear,
        }
    }

    fn first_order(&self, o: DVec2) -> DVec3 {
        (self.j.dir + self.j.d_du * o.x + self.j.d_dv * o.y).normalize()
    }

    /// The direction of the sample at offset `o` (pixels) from the centre.
    #[inline]
    fn dir(&self, rays: &RayView, o: DVec2) -> Option<DVec3> {
        if self.linear {
            Some(self.first_order(o))
        } else {
            rays.dir_from_uv(self.uv + o * self.step)
        }
    }

    /// The sample's ray at offset `o`, with a footprint of `spread` pixels.
    #[inline]
    fn ray(&self, rays: &RayView, o: DVec2, spread: f64) -> Option<RayCone> {
        let j = if self.linear {
            DirJacobian {
                dir: self.first_order(o),
                ..self.j
            }
        } else {
            let j = rays.dir_jacobian(self.uv + o * self.step)?;
            DirJacobian {
                dir: j.dir,
                d_du: j.d_du * self.step.x,
                d_dv: j.d_dv * self.step.y,
            }
        };
        Some(RayCone {
            dir: j.dir,
            dx: j.d_du * spread,
            dy: j.d_dv * spread,
        })
    }
}

/// The smallest radius (pixels) of a sphere's silhouette whose coverage of a pixel is taken
/// from the edge as a straight line: it bows over the filter's disc by 1 / (2 R) pixel at
/// most, which moves the coverage by under 0.01 here.
const MIN_EDGE_RADIUS: f64 = 32.0;

/// Steps of the exposure the swept shading of a moving pixel can split its path into.
const PATH_STEPS: usize = 16;

/// The camera and the objects at one time of the exposure.
struct Pose<'a> {
    cam: FrameCamera,
    rays: RayView,
    /// The lens's pixel-centre Jacobians, when they are this view's.
    centres: Option<&'a LensFootprints>,
    inst: Vec<Instance>,
}

impl<'a> Pose<'a> {
    fn new(
        cam: FrameCamera,
        inst: Vec<Instance>,
        centres: Option<&'a LensFootprints>,
        width: usize,
        height: usize,
    ) -> Pose<'a> {
        Pose {
            cam,
            rays: RayView::new(cam.view),
            centres: centres.filter(|c| c.serves(&cam.view.flat, width, height)),
            inst,
        }
    }

    /// The ray through pixel (x, y)'s centre `uv` and its change per unit of uv: from the
    /// lens's table where it serves, else differentiated.
    #[inline]
    fn centre_jacobian(&self, x: usize, y: usize, uv: DVec2) -> Option<DirJacobian> {
        match self.centres {
            Some(c) => Some(c.at(x, y)?.rotated(self.cam.view.world_from_view)),
            None => self.rays.dir_jacobian(uv),
        }
    }

    /// The direction of [`Pose::centre_jacobian`] alone.
    #[inline]
    fn centre_dir(&self, x: usize, y: usize, uv: DVec2) -> Option<DVec3> {
        match self.centres {
            Some(c) => Some(self.cam.view.world_from_view * c.at(x, y)?.dir),
            None => self.rays.dir_from_uv(uv),
        }
    }
}

/// Whether a stretch of a pixel's path (its hits and rays at the stretch's start, middle and
/// end) turns little enough for one swept lookup, as the background's motion blur asks of
/// its stretches: the reflected directions' chord under 0.35 radians, and the middle off the
/// chord by at most 0.075 of it (the swept kernel's slope bound) or, for a short stretch,
/// half the reflection's footprint.
fn gentle(a: &(SurfaceHit, RayCone), m: &(SurfaceHit, RayCone), b: &(SurfaceHit, RayCone)) -> bool {
    let mirror = |(h, r): &(SurfaceHit, RayCone)| r.dir - h.normal * (2.0 * r.dir.dot(h.normal));
    let (ra, rm, rb) = (mirror(a), mirror(m), mirror(b));
    let chord = (rb - ra).length();
    let fp = reflection_footprint(&m.0, m.0.normal, &m.1);
    let pixel = 0.5 * (fp.dx.length() + fp.dy.length());
    let bow = (rm - (ra + rb).normalize_or_zero()).length();
    chord < 0.35 && (bow <= 0.075 * chord || bow <= pixel)
}

/// How pass 2 treats a pixel (see `classify` in [`render_objects`]).
enum Kind {
    Empty,
    Simple(u32),
    /// Not simple, but every probe around sees this one object at every probe time: only
    /// the normal turns fast (a curved surface, or a crease within a mesh).
    Curved(u32),
    Complex {
        miss: bool,
    },
}

/// What the centre probe of a pixel saw: the object and its normal.
type Probe = Option<(u32, Vec3)>;

/// Pixels per side of the tiles objects are culled by.
const TILE: usize = 16;

/// The frame at one shutter time: its pose, with the objects each tile of pixels can see.
struct State<'a> {
    pose: Pose<'a>,
    tiles: Tiles,
}

impl<'a> std::ops::Deref for State<'a> {
    type Target = Pose<'a>;

    fn deref(&self) -> &Pose<'a> {
        &self.pose
    }
}

/// Per tile of [`TILE`] x [`TILE`] pixels, the instances whose bounding spheres meet the cone
/// of directions the tile's samples can take (its pixels' filter discs).
struct Tiles {
    across: usize,
    start: Vec<u32>,
    ids: Vec<u32>,
}

/// Per tile, the cone (unit axis in the view's frame, half-angle) of the directions its
/// samples can take, or `None` where the lens shows nothing somewhere in it: the same for
/// every turn of the view, so made once per lens.
struct TileCones {
    flat: Flat,
    across: usize,
    cones: Vec<Option<(DVec3, f64)>>,
}

impl TileCones {
    fn new(flat: Flat, width: usize, height: usize) -> TileCones {
        let rays = RayView::new(View::new(flat, DMat3::IDENTITY));
        let across = width.div_ceil(TILE);
        let down = height.div_ceil(TILE);
        let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
        let mut cones = Vec::with_capacity(across * down);
        for ty in 0..down {
            for tx in 0..across {
                // The tile's samples reach one pixel beyond its pixels' centres.
                let (x0, x1) = (
                    (tx * TILE) as f64 - 0.5,
                    ((tx + 1) * TILE).min(width) as f64 + 0.5,
                );
                let (y0, y1) = (
                    (ty * TILE) as f64 - 0.5,
                    ((ty + 1) * TILE).min(height) as f64 + 0.5,
                );
                cones.push(tile_cone(|fx: f64, fy: f64| {
                    rays.dir_from_uv(DVec2::new(
                        (x0 + (x1 - x0) * fx) * sx,
                        (y0 + (y1 - y0) * fy) * sy,
                    ))
                }));
            }
        }
        TileCones {
            flat,
            across,
            cones,
        }
    }
}

impl Tiles {
    fn new(cones: &TileCones, world_from_view: DMat3, eye: DVec3, inst: &[Instance]) -> Tiles {
        let mut start = Vec::with_capacity(cones.cones.len() + 1);
        let mut ids = vec![];
        for cone in &cones.cones {
            start.push(ids.len() as u32);
            match cone {
                Some((axis, half)) => {
                    let axis = world_from_view * *axis;
                    ids.extend(
                        inst.iter()
                            .enumerate()
                            .filter(|(_, i)| cone_meets_sphere(axis, *half, eye, i))
                            .map(|(k, _)| k as u32),
                    )
                }
                None => ids.extend(0..inst.len() as u32),
            }
        }
        start.push(ids.len() as u32);
        Tiles {
            across: cones.across,
            start,
            ids,
        }
    }

    /// The instances pixel (x, y) can see.
    #[inline]
    fn of(&self, x: usize, y: usize) -> &[u32] {
        let t = (y / TILE) * self.across + x / TILE;
        &self.ids[self.start[t] as usize..self.start[t + 1] as usize]
    }
}

/// A cone (unit axis, half-angle) holding the directions of a tile, from its centre and 16
/// points around its border, `at(fx, fy)` with fx, fy in [0, 1]; `None` when the lens shows
/// nothing at one of them (a circle's rim crosses the tile: no culling there). A distance
/// on the sphere from a point has no maximum short of the antipode, so over the tile it is
/// largest on the border; the margin covers the border's curvature between the points.
fn tile_cone(at: impl Fn(f64, f64) -> Option<DVec3>) -> Option<(DVec3, f64)> {
    let axis = at(0.5, 0.5)?;
    let mut cos_min = 1.0f64;
    for k in 0..16 {
        let f = (k % 4) as f64 / 4.0;
        let (fx, fy) = match k / 4 {
            0 => (f, 0.0),
            1 => (1.0, f),
            2 => (1.0 - f, 1.0),
            _ => (0.0, 1.0 - f),
        };
        cos_min = cos_min.min(axis.dot(at(fx, fy)?));
    }
    Some((axis, cos_min.clamp(-1.0, 1.0).acos() * 1.05 + 1e-3))
}

/// Whether the cone (unit `axis`, `half`-angle) from `eye` meets the instance's bounding
/// sphere.
fn cone_meets_sphere(axis: DVec3, half: f64, eye: DVec3, inst: &Instance) -> bool {
    let oc = inst.centre - eye;
    let dist = oc.length();
    if dist <= inst.radius * (1.0 + 1e-9) {
        return true;
    }
    let alpha = (inst.radius / dist).min(1.0).asin();
    let angle = (axis.dot(oc) / dist).clamp(-1.0, 1.0).acos();
    angle <= half + alpha + 1e-9
}

/// The nearest hit among `inst[ids]`.
#[inline]
fn closest_of(inst: &[Instance], ids: &[u32], eye: DVec3, dir: DVec3) -> Option<SurfaceHit> {
    let mut best: Option<SurfaceHit> = None;
    for &i in ids {
        let t_max = best.map_or(f64::INFINITY, |h| h.t);
        if let Some(h) = inst[i as usize].intersect(eye, dir, t_max) {
            best = Some(h);
        }
    }
    best
}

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
    let shading = Shading {
        envs: &[env],
        env_of: &vec![0; objects.len()],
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
    let env_of = |id: usize| shading.envs[shading.env_of[id]];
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
    let mut placed = times
        .iter()
        .map(|&t| place(t))
        .collect::<Result<Vec<_>>>()?;
    // Nothing moves during the shutter: one time is enough.
    let still = placed.windows(2).all(|w| {
        w[0].0 == w[1].0
            && w[0]
                .1
                .iter()
                .zip(&w[1].1)
                .all(|(a, b)| a.centre == b.centre && a.same_placement(b))
    });
    if still && placed.len() > 1 {
        let mid = placed.len() / 2;
        placed = vec![placed.swap_remove(mid)];
    }
    let clock = std::time::Instant::now();
    let mut cones: Vec<TileCones> = vec![];
    let mut states: Vec<State> = Vec::with_capacity(placed.len());
    for (cam, inst) in placed {
        if !cones.iter().any(|c| c.flat == cam.view.flat) {
            cones.push(TileCones::new(cam.view.flat, width, height));
        }
        let cone = cones
            .iter()
            .find(|c| c.flat == cam.view.flat)
            .expect("made above");
        states.push(State {
            tiles: Tiles::new(cone, cam.view.world_from_view, cam.eye, &inst),
            pose: Pose::new(cam, inst, centres, width, height),
        });
    }
    // With motion, the poses the swept shading follows a pixel through: evenly spread
    // shares of the exposure, open to close.
    let poses: Vec<Pose> = match shutter {
        Some(s) if states.len() > 1 => (0..=PATH_STEPS)
            .map(|i| {
                let (cam, inst) = place(frame + s.time_at(i as f64 / PATH_STEPS as f64))?;
                Ok(Pose::new(cam, inst, centres, width, height))
            })
            .collect::<Result<_>>()?,
        _ => vec![],
    };
    let k_mid = states.len() / 2;
    let probe_times: Vec<usize> = {
        let mut v = vec![0, k_mid, states.len() - 1];
        v.dedup();
        v
    };
    let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
    let centre_uv = |x: usize, y: usize| DVec2::new((x as f64 + 0.5) * sx, (y as f64 + 0.5) * sy);
    // The ray through pixel (x, y)'s centre at time k, with its change per pixel.
    let centre_ray = |k: usize, x: usize, y: usize| -> Option<RayCone> {
        let j = states[k].centre_jacobian(x, y, centre_uv(x, y))?;
        Some(RayCone {
            dir: j.dir,
            dx: j.d_du * sx,
            dy: j.d_dv * sy,
        })
    };
    let centre_dir = |k: usize, x: usize, y: usize| states[k].centre_dir(x, y, centre_uv(x, y));
    let shade = |hit: &SurfaceHit, ray: &RayCone, inst: &[Instance]| {
        objects[hit.id]
            .material
            .shade(env_of(hit.id), hit, ray, &inst[hit.id])
    };

    let mut times = [clock.elapsed(); 3];
    let clock = std::time::Instant::now();
    // Pass 1: the centre probes, against the objects each pixel's tile can see. In a still
    // frame the probe is shaded with the whole pixel's footprint, which is the pixel's value
    // unless pass 2 finds it complex; with motion pass 2 shades every pixel.
    let n = width * height;
    let np = probe_times.len();
    let mut probes: Vec<Probe> = vec![None; n * np];
    let (mut colour, mut alpha) = (vec![Vec3::ZERO; n], vec![0.0f32; n]);
    let (mut depth, mut normal) = (vec![f32::INFINITY; n], vec![Vec3::ZERO; n]);
    probes
        .par_chunks_mut(width * np)
        .zip(colour.par_chunks_mut(width))
        .zip(alpha.par_chunks_mut(width))
        .zip(depth.par_chunks_mut(width))
        .zip(normal.par_chunks_mut(width))
        .enumerate()
        .for_each(|(y, ((((row, colour), alpha), depth), normal))| {
            for x in 0..width {
                for (slot, &k) in probe_times.iter().enumerate() {
                    let st = &states[k];
                    let ids = st.tiles.of(x, y);
                    if ids.is_empty() {
                        continue;
                    }
                    let (eye, inst) = (st.cam.eye, &st.inst);
                    let hit = if np == 1 {
                        let Some(ray) = centre_ray(k, x, y) else {
                            continue;
                        };
                        let hit = closest_of(inst, ids, eye, ray.dir);
                        if let Some(h) = &hit {
                            colour[x] = shade(h, &ray, inst);
                            alpha[x] = 1.0;
                            depth[x] = h.t as f32;
                            normal[x] = h.normal.as_vec3();
                        }
                        hit
                    } else {
                        centre_dir(k, x, y).and_then(|d| closest_of(inst, ids, eye, d))
                    };
                    row[x * np + slot] = hit.map(|h| (h.id as u32, h.normal.as_vec3()));
                }
            }
        });
    times[1] = clock.elapsed();
    let clock = std::time::Instant::now();
    let probe = |x: usize, y: usize, slot: usize| probes[(y * width + x) * np + slot];
    let cos = opts.normal_cos as f32;
    let agrees = |a: Probe, b: Probe| match (a, b) {
        (None, None) => true,
        (Some((i, n)), Some((j, m))) => i == j && n.dot(m) >= cos,
        _ => false,
    };
    // What pass 2 does with a pixel: at every probe time its 3x3 neighbourhood agrees with
    // its centre then, and the centre sees the same object (or nothing) at every probe time,
    // with the same normal in a still frame: `Simple`. Anything else (an edge, a crease,
    // something crossing the pixel during the shutter) is supersampled, with `miss` when a
    // probe around missed (an edge may cross the pixel's disc).
    //
    // Each pair of neighbours is compared once: a pixel's byte holds whether it disagrees
    // with its neighbours right, down-left, down and down-right (at any probe time), and
    // whether its centre changes object between probe times.
    const RIGHT: u8 = 1;
    const DOWN_LEFT: u8 = 2;
    const DOWN: u8 = 4;
    const DOWN_RIGHT: u8 = 8;
    const CHANGES: u8 = 16;
    let mut edges = vec![0u8; n];
    edges
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, e) in row.iter_mut().enumerate() {
                let c0 = probe(x, y, 0);
                let mut bits = 0;
                for slot in 0..np {
                    let c = probe(x, y, slot);
                    let mut differs = |nx: usize, ny: usize, bit: u8| {
                        if !agrees(c, probe(nx, ny, slot)) {
                            bits |= bit;
                        }
                    };
                    if x + 1 < width {
                        differs(x + 1, y, RIGHT);
                    }
                    if y + 1 < height {
                        if x > 0 {
                            differs(x - 1, y + 1, DOWN_LEFT);
                        }
                        differs(x, y + 1, DOWN);
                        if x + 1 < width {
                            differs(x + 1, y + 1, DOWN_RIGHT);
                        }
                    }
                    let same = match (c0, c) {
                        (None, None) => true,
                        (Some((i, _)), Some((j, _))) => i == j,
                        _ => false,
                    };
                    if !same {
                        bits |= CHANGES;
                    }
                }
                *e = bits;
            }
        });
    let classify = |x: usize, y: usize| -> Kind {
        let at = |x: usize, y: usize| edges[y * width + x];
        let mut simple = at(x, y) == 0;
        if simple && x > 0 {
            simple = at(x - 1, y) & RIGHT == 0;
        }
        if simple && y > 0 {
            simple = at(x, y - 1) & DOWN == 0
                && (x + 1 >= width || at(x + 1, y - 1) & DOWN_LEFT == 0)
                && (x == 0 || at(x - 1, y - 1) & DOWN_RIGHT == 0);
        }
        match (simple, probe(x, y, 0)) {
            (true, None) => Kind::Empty,
            (true, Some((id, _))) => Kind::Simple(id),
            (false, centre) => {
                let (mut miss, mut one) = (false, centre.map(|(id, _)| id));
                for ny in y.saturating_sub(1)..(y + 2).min(height) {
                    for nx in x.saturating_sub(1)..(x + 2).min(width) {
                        for slot in 0..np {
                            match probe(nx, ny, slot) {
                                None => miss = true,
                                Some((id, _)) if Some(id) != one => one = None,
                                Some(_) => {}
                            }
                        }
                    }
                }
                match one {
                    Some(id) if !miss => Kind::Curved(id),
                    _ => Kind::Complex { miss },
                }
            }
        }
    };

    // Pass 2: the complex pixels, supersampled.
    let (grid, cover_grid) = match states.len() {
        1 => (opts.grid.max(1), opts.cover_grid.max(1)),
        _ => (opts.moving_grid.max(1), opts.moving_cover_grid.max(1)),
    };
    // A shaded sample's footprint: its share of the pixel's disc; with motion, the whole disc
    // (a sample stands for a share of the exposure as well, whose motion blurs it anyway, and
    // a wider footprint is a steadier estimate).
    let spacing = if states.len() > 1 {
        2.0
    } else {
        2.0 / grid as f64
    };
    // The pixel's rays at time k; `linear` is the mid-shutter answer of `PixelRays::new`,
    // which holds at every time with the same lens.
    let pixel_rays = |k: usize, x: usize, y: usize, linear: Option<bool>| -> Option<PixelRays> {
        let (st, uv) = (&states[k], centre_uv(x, y));
        let j = st.centre_jacobian(x, y, uv)?;
        Some(match linear {
            Some(l) if st.cam.view.flat == states[k_mid].cam.view.flat => {
                PixelRays::unchecked(j, uv, sx, sy, l)
            }
            _ => PixelRays::new(&st.rays, j, uv, sx, sy),
        })
    };
    // The pixel filter's coverage by a sphere whose silhouette crosses the pixel's disc with
    // no other object near it, at every time of the frame, averaged over them: the edge
    // taken straight across the disc ([`edge_coverage`]), so only for a silhouette of at
    // least `MIN_EDGE_RADIUS` pixels; `None` elsewhere.
    let sphere_edge = |x: usize, y: usize| -> Option<f64> {
        let mut sum = 0.0;
        for st in &states {
            let j = st.centre_jacobian(x, y, centre_uv(x, y))?;
            let (du, dv) = (j.d_du * sx, j.d_dv * sy);
            // The disc's directions lie within this cone (the margin covers the turn of the
            // directions over the disc).
            let half = 1.1 * (du.length() + dv.length());
            let mut near = st
                .tiles
                .of(x, y)
                .iter()
                .map(|&i| &st.inst[i as usize])
                .filter(|i| cone_meets_sphere(j.dir, half, st.cam.eye, i));
            let (Some(inst), None) = (near.next(), near.next()) else {
                return None;
            };
            let (c, r) = inst.round_sphere()?;
            let to = c - st.cam.eye;
            let dist = to.length();
            if dist <= r {
                return None;
            }
            let (axis, alpha) = (to / dist, (r / dist).asin());
            let cos = j.dir.dot(axis).clamp(-1.0, 1.0);
            let sin = (1.0 - cos * cos).sqrt();
            if sin < 1e-9 {
                return None;
            }
            // The angle from the sphere's centre, and its change per pixel.
            let theta = cos.acos();
            let grad = DVec2::new(-axis.dot(du), -axis.dot(dv)) / sin;
            let g = grad.length();
            if g.is_nan() || g <= 0.0 || alpha < MIN_EDGE_RADIUS * g {
                return None;
            }
            sum += edge_coverage((alpha - theta) / g);
        }
        Some(sum / states.len() as f64)
    };
    // A complex pixel: (whether the lens shows its centre, its values).
    let supersample = |x: usize, y: usize, miss: bool| -> (bool, Px) {
        let Some(mid) = pixel_rays(k_mid, x, y, None) else {
            // A pixel the lens does not show at its centre stays empty, like the background's.
            return (false, EMPTY);
        };
        let mut rays: Vec<Option<Option<PixelRays>>> = vec![None; states.len()];
        rays[k_mid] = Some(Some(mid));
        let mut rays_at =
            |k: usize| *rays[k].get_or_insert_with(|| pixel_rays(k, x, y, Some(mid.linear)));
        let mut rng = Rng(opts.seed
            ^ (frame.to_bits()).wrapping_mul(0x9e37_79b9_7f4a_7c15)
            ^ ((y * width + x) as u64).wrapping_mul(0x2545_f491_4f6c_dd1d));
        // Sample s's time: a golden-ratio sequence from a random start, so that the times of
        // any run of samples (and so of any part of the pixel) spread over the exposure.
        let start = rng.next_f64();
        let time_of = |s: usize| {
            let u = (start + s as f64 * 0.618_033_988_749_895).fract();
            ((u * states.len() as f64) as usize).min(states.len() - 1)
        };
        // Colour from the shaded samples, each with a footprint of their spacing; they give
        // the normal, and the coverage and depth too where nothing misses.
        let (mut c, mut shaded, mut wsum) = (DVec3::ZERO, 0.0f64, 0.0f64);
        let (mut nsum, mut dmin) = (DVec3::ZERO, f64::INFINITY);
        let mut landed = 0;
        jittered(&mut rng, grid, |o, w, s| {
            let k = time_of(s);
            let Some(ray) = rays_at(k).and_then(|r| r.ray(&states[k].rays, o, spacing)) else {
                return;
            };
            wsum += w;
            let st = &states[k];
            if let Some(h) = closest_of(&st.inst, st.tiles.of(x, y), st.cam.eye, ray.dir) {
                c += shade(&h, &ray, &st.inst).as_dvec3() * w;
                shaded += w;
                nsum += h.normal * w;
                dmin = dmin.min(h.t);
                landed += 1;
            }
        });
        let mut cover = if wsum > 0.0 { shaded / wsum } else { 0.0 };
        let edge = miss || shaded < wsum;
        // One large sphere's silhouette crossing the disc, alone: its coverage exactly (a
        // shaded sample landed, for the colour and depth).
        if let Some(c) = (edge && landed > 0).then(|| sphere_edge(x, y)).flatten() {
            cover = c;
        } else if edge {
            // An edge may cross the pixel: coverage and depth from many cheap probes (a
            // distance each, no shading).
            let (mut psum, mut hit) = (0.0f64, 0.0f64);
            let mut hits: Vec<(usize, DVec2, f64)> = Vec::with_capacity(cover_grid * cover_grid);
            jittered(&mut rng, cover_grid, |o, w, s| {
                let k = time_of(s);
                let st = &states[k];
                let Some(d) = rays_at(k).and_then(|r| r.dir(&st.rays, o)) else {
                    return;
                };
                psum += w;
                let t = st.tiles.of(x, y).iter().fold(f64::INFINITY, |t, &i| {
                    st.inst[i as usize].distance(st.cam.eye, d, t).unwrap_or(t)
                });
                if t < f64::INFINITY {
                    hit += w;
                    dmin = dmin.min(t);
                    hits.push((k, o, w));
                }
            });
            cover = if psum > 0.0 { hit / psum } else { 0.0 };
            // Covered for part of the shutter: few shaded samples landed, and their mean
            // would be noise. Shade probes that hit, spread evenly over them, up to a grid's
            // worth in all. (In a still frame the stratified samples serve; one probe's hit
            // is shaded when none landed.)
            let want = if states.len() > 1 { grid * grid } else { 1 };
            if cover > 0.0 && 2 * landed < want.max(2) && hits.len() > landed {
                let extra = (want - landed).min(hits.len());
                for e in 0..extra {
                    let (k, o, w) = hits[e * hits.len() / extra];
                    let st = &states[k];
                    let Some(ray) = rays_at(k).and_then(|r| r.ray(&st.rays, o, spacing)) else {
                        continue;
                    };
                    let ids = st.tiles.of(x, y);
                    if let Some(h) = closest_of(&st.inst, ids, st.cam.eye, ray.dir) {
                        c += shade(&h, &ray, &st.inst).as_dvec3() * w;
                        shaded += w;
                        nsum += h.normal * w;
                    }
                }
            }
        }
        if !(cover > 0.0 && shaded > 0.0) {
            return (true, EMPTY);
        }
        (
            true,
            Px {
                colour: (c * (cover / shaded)).as_vec3(),
                alpha: cover as f32,
                depth: dmin as f32,
                normal: nsum.normalize_or_zero().as_vec3(),
            },
        )
    };
    // A pixel that sees one object all through the shutter: the object's surface under the
    // pixel's centre, followed from the shutter's open to its close and shaded over that
    // path (the reflection filtered over the region its footprint sweeps, the paper's rule
    // for the background), split into stretches that turn little.
    //
    // `o` (pixels) moves the point followed off the pixel's centre, with a footprint of
    // `spread` pixels; without an `id` the nearest object is followed, and the path fails
    // (`None`) where that changes or nothing is hit.
    let all_ids: Vec<u32> = (0..objects.len() as u32).collect();
    let swept_at = |x: usize, y: usize, o: DVec2, spread: f64, id: Option<usize>| -> Option<Px> {
        // A point off the centre is one of several that share the pixel: its stretches may
        // be longer (the shortest a quarter of the exposure).
        let min_steps = if o == DVec2::ZERO { 1 } else { PATH_STEPS / 4 };
        let mut cache = [None; PATH_STEPS + 1];
        let mut followed = id;
        let mut at = |i: usize| -> Option<(SurfaceHit, RayCone)> {
            if cache[i].is_none() {
                let p = &poses[i];
                let j = if o == DVec2::ZERO {
                    p.centre_jacobian(x, y, centre_uv(x, y))?
                } else {
                    p.rays
                        .dir_jacobian(centre_uv(x, y) + o * DVec2::new(sx, sy))?
                };
                let ray = RayCone {
                    dir: j.dir,
                    dx: j.d_du * (sx * spread),
                    dy: j.d_dv * (sy * spread),
                };
                let hit = match followed {
                    Some(id) => p.inst[id].intersect(p.cam.eye, ray.dir, f64::INFINITY)?,
                    None => {
                        let h = closest_of(&p.inst, &all_ids, p.cam.eye, ray.dir)?;
                        followed = Some(h.id);
                        h
                    }
                };
                if Some(hit.id) != followed {
                    return None;
                }
                cache[i] = Some((hit, ray));
            }
            cache[i]
        };
        let mut c = Vec3::ZERO;
        let mut stack = vec![(0, PATH_STEPS)];
        while let Some((i, j)) = stack.pop() {
            let k = (i + j) / 2;
            let (a, m, b) = (at(i)?, at(k)?, at(j)?);
            if j - i > min_steps && !gentle(&a, &m, &b) {
                stack.extend([(k, j), (i, k)]);
                continue;
            }
            let share = (j - i) as f32 / PATH_STEPS as f32;
            let material = &objects[a.0.id].material;
            let id = a.0.id;
            c += material.shade_swept(
                env_of(id),
                (&a.0, &a.1, &poses[i].inst[id]),
                (&m.0, &m.1, &poses[k].inst[id]),
                (&b.0, &b.1, &poses[j].inst[id]),
            ) * share;
        }
        let mid = at(PATH_STEPS / 2)?.0;
        Some(Px {
            colour: c,
            alpha: 1.0,
            depth: mid.t as f32,
            normal: mid.normal.as_vec3(),
        })
    };
    let swept = |x: usize, y: usize, id: usize| swept_at(x, y, DVec2::ZERO, 1.0, Some(id));
    // A moving pixel covered all through the shutter where two objects meet (no probe around
    // misses): four points of it, each followed over the exposure, a quarter of the disc each.
    let swept_quad = |x: usize, y: usize| -> Option<Px> {
        let mut sum = EMPTY;
        (sum.alpha, sum.depth) = (1.0, f32::INFINITY);
        for (ox, oy) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
            let px = swept_at(x, y, DVec2::new(ox, oy), 1.0, None)?;
            sum.colour += px.colour * 0.25;
            sum.depth = sum.depth.min(px.depth);
            sum.normal += px.normal;
        }
        sum.normal = sum.normal.normalize_or_zero();
        Some(sum)
    };
    let supersampled: usize = colour
        .par_chunks_mut(width)
        .zip(alpha.par_chunks_mut(width))
        .zip(depth.par_chunks_mut(width))
        .zip(normal.par_chunks_mut(width))
        .enumerate()
        .map(|(y, (((colour, alpha), depth), normal))| {
            let mut count = 0;
            for x in 0..width {
                let miss = match classify(x, y) {
                    Kind::Empty => continue,
                    Kind::Simple(_) if np == 1 => continue,
                    // In a still frame a curved pixel is supersampled: its samples' footprints
                    // follow the turning normal better than one footprint of the whole pixel.
                    Kind::Curved(_) if np == 1 => false,
                    // With motion, one path from the pixel's centre, its footprint the whole
                    // pixel's: against `objects_reference` on the default shot it is both
                    // faster and closer than following four points of the disc.
                    Kind::Simple(id) | Kind::Curved(id) => {
                        if let Some(px) = swept(x, y, id as usize) {
                            (colour[x], alpha[x], depth[x], normal[x]) =
                                (px.colour, px.alpha, px.depth, px.normal);
                            continue;
                        }
                        false
                    }
                    Kind::Complex { miss: false } if np > 1 => {
                        if let Some(px) = swept_quad(x, y) {
                            (colour[x], alpha[x], depth[x], normal[x]) =
                                (px.colour, px.alpha, px.depth, px.normal);
                            continue;
                        }
                        false
                    }
                    Kind::Complex { miss } => miss,
                };
                let (shown, px) = supersample(x, y, miss);
                count += shown as usize;
                (colour[x], alpha[x], depth[x], normal[x]) =
                    (px.colour, px.alpha, px.depth, px.normal);
            }
            count
        })
        .sum();
    times[2] = clock.elapsed();
    Ok(ObjectLayers {
        width,
        height,
        colour,
        alpha,
        depth,
        normal,
        supersampled,
        times,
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
            let w = weight(o.length_squared() as f32) as f64;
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
