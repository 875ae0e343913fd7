//! [`Job`]: one shot ready to render: validated, planned, its world loaded once and prepared
//! for the shot's filter, its camera path built.

use glam::{DMat3, DVec2, DVec3};

use super::cache::CacheKey;
use super::graph::Keys;
use crate::error::{Error, Result};
use crate::filter::{FilterOptions, LensFootprints, Sampler};
use crate::io::prepared::ReadStats;
use crate::io::shot::{Shot, WorldSpec};
use crate::math::geom::FaceSet;
use crate::pipeline::camera::CameraPath;
use crate::pipeline::objects::{ObjectLayers, SceneObject};
use crate::pipeline::plan::{faces_read_strided, PLAN_STRIDE};
use crate::projection::LensOptions;
use crate::projection::{Flat, View};
use crate::shading::diffuse::{DiffuseMap, DiffuseMethod};
use crate::shading::diffuse_keys::DiffuseBlend;
use crate::shading::Material;
use crate::world::cubemap::CubeMap;
use crate::world::{BelowHorizon, Image};

mod load;
mod render;
mod scene_baker;

pub use load::load_objects;
use load::{check_sequence, prepare_cube, Loader};
use scene_baker::SceneBaker;
pub use scene_baker::{bake_scene_cube, Level};

/// A shot ready to render: validated, its models read, its camera path built, and its world
/// loaded once and prepared, or, when the world changes over the shot, ready to be made at
/// each key frame ([`Job::make_world`]).
pub struct Job {
    pub shot: Shot,
    /// What was read of a prepared world (chunks = tiles of one level).
    pub loaded: Option<ReadStats>,
    pub camera: CameraPath,
    /// The lens's footprints, when the lens is the same in every frame (no key changes its
    /// field of view): still frames turn them instead of differentiating the projection.
    lens: Option<LensFootprints>,
    /// The frame's projection, made and checked once when it is the same in every frame (no
    /// key changes its field of view); else made at each frame time from the keys.
    flat: Option<Flat>,
    /// The shot's near objects, their models read once each (catchers not among them).
    pub objects: Vec<SceneObject>,
    /// The shot's catchers: traced by no ray, receiving the objects' shadows.
    pub catchers: Vec<SceneObject>,
    /// When the world and its diffuse maps are made.
    pub keys: Keys,
    /// Where the frames' worlds come from.
    worlds: Worlds,
    /// The far level of a near/far split, when it never changes (made once).
    far: Option<FarLevel>,
    /// Whether what a world's frames read is planned (`render --no-plan` turns it off).
    plan: bool,
    /// Where the scene's near objects begin in `objects` (after the shot's own).
    near_from: usize,
    /// The faces of a Scene world that never changes, as baked.
    baked_faces_fixed: FaceSet,
    opts: FilterOptions,
    /// Asked between the faces of a bake: a stop ends it ([`Error::Stopped`]).
    stop: super::Stop,
}

/// Where a job's worlds come from: one of three kinds (one a job, so its size is no matter).
#[allow(clippy::large_enum_variant)]
enum Worlds {
    /// A world that never changes (a file, a sky, or a scene whose objects stand still),
    /// made once by [`Job::new`]: prepared for the shot's filter (a mip pyramid for EWA),
    /// with its diffuse map when a material reads one. Its frames are one wave.
    Fixed(KeyWorld),
    /// A scene rendered from its models at key frames.
    Scene(Box<SceneBaker>),
    /// A world per frame from files: the source's path is the pattern.
    Sequence(crate::io::spec::WorldSource),
}

/// The world at one key frame, prepared for lookups, and its diffuse map when one is read.
pub struct KeyWorld {
    pub sampler: Sampler,
    pub diffuse: Option<DiffuseMap>,
}

/// Whether any of `objects` reads a diffuse map (an environment-mapped material with a
/// diffuse colour); chrome and glass do not.
pub fn reads_diffuse(objects: &[SceneObject]) -> bool {
    super::graph::materials_read_diffuse(objects.iter().map(|o| &o.material))
}

/// Face edge of the diffuse illumination map.
pub const DIFFUSE_EDGE: usize = 32;

/// A rendered frame: the image written as the frame's RGB (the composite, when the shot has
/// objects) and, with objects, the levels it was composited from.
pub struct Frame {
    pub image: Image,
    pub layers: Option<FrameLayers>,
}

/// The two levels of a frame with objects (Greene's foreground and background).
pub struct FrameLayers {
    pub background: Image,
    pub objects: ObjectLayers,
}

impl Job {
    /// Loads the world of a validated shot and prepares it for the shot's filter. Unless
    /// `plan` is false, only the cube faces that `frames` can read are baked and mip-mapped,
    /// and of a prepared world only the tiles they can read are decompressed. A world that
    /// changes over the shot is not made here but at its key frames ([`Job::make_world`]).
    pub fn new(shot: Shot, frames: &[i64], plan: bool) -> Result<Job> {
        Job::stoppable(shot, frames, plan, &super::Stop::new())
    }

    /// [`Job::new`], whose bakes (here, and at key frames later) end when `stop` is asked
    /// ([`Error::Stopped`]).
    pub fn stoppable(shot: Shot, frames: &[i64], plan: bool, stop: &super::Stop) -> Result<Job> {
        let camera = CameraPath::new(shot.keys.clone(), shot.rotation);
        let defaults = FilterOptions::default();
        let opts = FilterOptions {
            max_swept_anisotropy: shot
                .swept_anisotropy
                .unwrap_or(defaults.max_swept_anisotropy),
            ..defaults
        };
        // Models are read (and checked) before the world.
        let (catchers, mut objects): (Vec<SceneObject>, Vec<SceneObject>) = load_objects(&shot)?
            .into_iter()
            .partition(|o| o.material == Material::Catcher);
        let mut keys = Keys::of(&shot, reads_diffuse(&objects));
        let flat = match (shot.keys.iter().all(|k| k.fov.is_none()), frames.first()) {
            (true, Some(&f)) => Some(view_at(&shot, &camera, f as f64)?.flat),
            _ => None,
        };
        let lens = flat.and_then(|flat| LensFootprints::new(flat, shot.width, shot.height));
        let (mut loaded, mut far, mut near_from) = (None, None, 0);
        let mut baked_faces_fixed = FaceSet::ALL;
        let worlds = match &shot.world {
            WorldSpec::Scene(scene) => {
                let mut baker = SceneBaker::new(&shot, scene, &opts, &objects)?;
                // Seen by the camera alone (no object reflects it, nothing near is shaded by
                // it): only the faces some frame of the shot sees are baked (all frames, so
                // that a key's world does not depend on the frames asked for).
                let near = baker.near_objects();
                if plan && objects.is_empty() && near.is_empty() {
                    let all: Vec<i64> = (shot.first..=shot.last).collect();
                    let views = sample_times(&shot, &all)
                        .into_iter()
                        .map(|t| view_at(&shot, &camera, t))
                        .collect::<Result<Vec<_>>>()?;
                    baker.faces = faces_read_strided(&views, shot.width, shot.height, PLAN_STRIDE);
                }
                // The near level: the scene's near objects are rendered each frame with the
                // shot's own (and read diffuse maps like them).
                near_from = objects.len();
                let near_diffuse = reads_diffuse(&near);
                objects.extend(near);
                keys = Keys::of(&shot, reads_diffuse(&objects[..near_from]));
                let first = shot.first as f64;
                // The far level, once, when it never changes.
                if baker.near.is_some() && !baker.far_changes(&shot) {
                    let cube = baker.bake(&shot, first, Level::Far, stop)?;
                    let world = prepare_cube(&shot, opts, FaceSet::ALL, cube, near_diffuse)?;
                    far = Some(FarLevel {
                        sampler: world.sampler,
                        diffuse: world.diffuse,
                    });
                }
                if keys.changes {
                    Worlds::Scene(Box::new(baker))
                } else {
                    baked_faces_fixed = baker.faces;
                    let cube = baker.bake(&shot, first, Level::Whole, stop)?;
                    let diffuse = !keys.diffuse.is_empty();
                    Worlds::Fixed(prepare_cube(&shot, opts, baker.faces, cube, diffuse)?)
                }
            }
            WorldSpec::Sequence(src) => {
                let reads = frames
                    .iter()
                    .flat_map(|&f| std::iter::once(f).chain(keys.diffuse_of(f)))
                    .collect();
                check_sequence(&shot, src, &reads)?;
                Worlds::Sequence(src.clone())
            }
            // A file or a sky: only what `frames` read of it when `plan` is on.
            world => {
                let loader = Loader {
                    shot: &shot,
                    opts,
                    camera: &camera,
                    reflected: !objects.is_empty(),
                };
                let (line, col) = shot.world_place;
                let (fixed, read) = loader
                    .load_planned(world, frames, plan, !keys.diffuse.is_empty())
                    .map_err(|e| {
                        e.context(format!("{}:{line}:{col}: world", shot.path.display()))
                    })?;
                loaded = read;
                Worlds::Fixed(fixed)
            }
        };
        Ok(Job {
            shot,
            loaded,
            camera,
            lens,
            flat,
            objects,
            catchers,
            keys,
            worlds,
            far,
            plan,
            near_from,
            baked_faces_fixed,
            opts,
            stop: stop.clone(),
        })
    }

    /// Whether the world is a sequence of files, one per frame.
    pub fn is_sequence(&self) -> bool {
        matches!(self.worlds, Worlds::Sequence(_))
    }

    /// The world, when it never changes.
    pub fn fixed(&self) -> Option<&KeyWorld> {
        match &self.worlds {
            Worlds::Fixed(world) => Some(world),
            _ => None,
        }
    }

    /// The sampler of a world that never changes.
    pub fn sampler(&self) -> Option<&Sampler> {
        self.fixed().map(|w| &w.sampler)
    }

    /// The cache key of the changing world at key frame `k` (`None` for a world that never
    /// changes, which is not cached).
    pub fn world_key(&self, k: i64, level: Level) -> Option<CacheKey> {
        self.scene().map(|s| s.key(k as f64, level))
    }

    /// Whether each key makes a far level of its own (a near/far split whose far level
    /// changes); a far level that never changes is made once ([`Job::far`]).
    pub fn far_per_key(&self) -> bool {
        self.scene()
            .is_some_and(|s| s.near.is_some() && s.far_changes(&self.shot))
    }

    /// The far level made once, when the shot splits its scene and the far part never
    /// changes: the frames' background.
    pub fn far(&self) -> Option<&FarLevel> {
        self.far.as_ref()
    }

    /// A far level made from `cube`, with its diffuse map when the near objects read one.
    pub fn far_level(&self, cube: CubeMap, diffuse: bool) -> Result<FarLevel> {
        let world = self.prepare(cube, diffuse)?;
        Ok(FarLevel {
            sampler: world.sampler,
            diffuse: world.diffuse,
        })
    }

    /// Whether the scene's near objects read a diffuse map (of the far level).
    pub fn near_reads_diffuse(&self) -> bool {
        reads_diffuse(&self.objects[self.near_from..])
    }

    /// The faces a scene world is baked with (all but those no frame of the shot sees, when
    /// only the camera reads it); all for other worlds.
    pub fn baked_faces(&self) -> FaceSet {
        self.scene().map_or(self.baked_faces_fixed, |s| s.faces)
    }

    /// Face edge of a changing world's cubes (0 for a world that never changes).
    pub fn world_size(&self) -> usize {
        self.scene().map_or(0, |s| s.spec.size)
    }

    /// The changing world at key frame `k`, rendered from its models.
    pub fn make_world(&self, k: i64, level: Level) -> Result<CubeMap> {
        match self.scene() {
            Some(s) => s.bake(&self.shot, k as f64, level, &self.stop),
            None => Err(Error::invalid(format!(
                "{}: the world does not change, so it has no key frames",
                self.shot.path.display()
            ))),
        }
    }

    /// A world made at a key, prepared for the shot's filter, with its diffuse map when
    /// `diffuse` (made from the cube itself, which is the pyramid's finest level).
    pub fn prepare(&self, cube: CubeMap, diffuse: bool) -> Result<KeyWorld> {
        prepare_cube(&self.shot, self.opts, self.baked_faces(), cube, diffuse)
    }

    /// The scene a changing world is rendered from.
    fn scene(&self) -> Option<&SceneBaker> {
        match &self.worlds {
            Worlds::Scene(baker) => Some(baker),
            _ => None,
        }
    }

    /// The diffuse map of a world made at a key.
    pub fn diffuse_of(cube: &CubeMap) -> DiffuseMap {
        DiffuseMap::compute(cube, DiffuseMethod::default(), DIFFUSE_EDGE)
    }

    /// [`Job::world_bytes`] in MiB.
    pub fn world_mib(&self) -> f64 {
        self.world_bytes() as f64 / (1 << 20) as f64
    }

    /// Texel memory held for the world: the tiles read of a prepared world, else what the
    /// sampler holds (the pyramid when the filter uses one, else the world's own image or
    /// cube); a changing world's keys are made and let go as frames need them (0 here).
    pub fn world_bytes(&self) -> usize {
        // A prepared world read in part holds only the tiles it read; the rest of its level
        // images are zero pages never written.
        if let Some(s) = &self.loaded {
            return s.texels_read * std::mem::size_of::<glam::Vec3>();
        }
        self.sampler().map_or(0, Sampler::bytes)
    }

    /// The view at frame time `t`.
    pub fn view_at(&self, t: f64) -> Result<View> {
        match self.flat {
            Some(flat) => Ok(View::new(
                flat,
                DMat3::from_quat(self.camera.pose(t).world_from_camera),
            )),
            None => view_at(&self.shot, &self.camera, t),
        }
    }

    /// Before any frame is rendered: a half-cube world whose policy is `error` must not be
    /// seen below its horizon, at each frame's time and across its shutter (see
    /// [`below_horizon_pixel`]).
    pub fn check_horizon(&self, frames: &[i64]) -> Result<()> {
        // A sequence's files share one projection: the first frame's world tells.
        let loaded;
        let sampler = match (self.sampler(), frames.first()) {
            (Some(s), _) => s,
            (None, Some(&f)) if self.is_sequence() => {
                loaded = self.load_key(f, false)?;
                &loaded.sampler
            }
            _ => return Ok(()),
        };
        if sampler.half_cube_policy() != Some(BelowHorizon::Error) {
            return Ok(());
        }
        let (w, h) = (self.shot.width, self.shot.height);
        for t in sample_times(&self.shot, frames) {
            let view = self.view_at(t)?;
            if let Some((x, y)) = below_horizon_pixel(&view, w, h) {
                return Err(Error::invalid(format!(
                    "{}: frame time {t} looks below the horizon of the half-cube world (pixel {x},{y}); \
                     set below_horizon: extend or Constant(r, g, b) in the world",
                    self.shot.path.display()
                )));
            }
        }
        Ok(())
    }
}

/// What one frame reads of the world: the world that shades its objects, the world behind
/// them (the far level of a near/far split, else the same world), and its diffuse keys.
pub struct FrameWorld<'a> {
    /// The whole world at the frame's key, which the shot's objects reflect.
    pub env: &'a Sampler,
    pub diffuse: DiffuseBlend<'a>,
    /// With a near/far split, the far level: the background, and what the near objects
    /// reflect.
    pub far: Option<&'a FarLevel>,
}

impl FrameWorld<'_> {
    /// What the camera sees behind the objects.
    pub fn background(&self) -> &Sampler {
        self.far.map_or(self.env, |f| &f.sampler)
    }
}

/// The far level of a scene split into levels (`far_beyond:`): the sky and the far objects,
/// baked from the centre, and its diffuse map when the near objects read one.
pub struct FarLevel {
    pub sampler: Sampler,
    pub diffuse: Option<DiffuseMap>,
}

impl KeyWorld {
    /// Its diffuse map alone, weight 1 (none when no material reads one).
    pub fn diffuse_blend(&self) -> DiffuseBlend<'_> {
        match &self.diffuse {
            Some(d) => DiffuseBlend::single(d),
            None => DiffuseBlend::none(),
        }
    }
}

/// The times a plan or a check looks at: each frame's time and, with a shutter, 17 times
/// across it (the pose moves smoothly, and the planner's margin covers what lies between).
fn sample_times(shot: &Shot, frames: &[i64]) -> Vec<f64> {
    let mut out = vec![];
    for &f in frames {
        out.push(f as f64);
        if let Some(s) = &shot.shutter {
            out.extend((0..=16).map(|i| f as f64 + s.open + s.length() * i as f64 / 16.0));
        }
    }
    out
}

/// The camera's view at frame time `t` (fractional times lie inside a frame).
fn view_at(shot: &Shot, camera: &CameraPath, t: f64) -> Result<View> {
    let pose = camera.pose(t);
    let lens = &shot.lens;
    let options = LensOptions {
        fov: pose.fov.or(lens.options.fov),
        ..lens.options
    };
    let aspect = shot.width as f64 / shot.height as f64;
    let flat = lens.kind.flat(&options, aspect)?;
    Ok(View::new(flat, DMat3::from_quat(pose.world_from_camera)))
}

/// A pixel of a `w x h` frame through `view` that sees below the horizon, if any.
///
/// The lowest direction a frame sees lies on the boundary of the region it shows, unless the
/// region holds the nadir: height on the sphere has no other minimum. So it is enough to look
/// at the frame's outer pixels, the rim of a circular lens's image within the frame (just
/// inside it), and the nadir: a few thousand directions, not every pixel.
pub fn below_horizon_pixel(view: &View, w: usize, h: usize) -> Option<(usize, usize)> {
    let below = |uv: DVec2| view.dir_from_uv(uv).is_some_and(|d| d.y < 0.0);
    let pixel_of = |uv: DVec2| {
        (
            ((uv.x * w as f64) as usize).min(w - 1),
            ((uv.y * h as f64) as usize).min(h - 1),
        )
    };
    let centre =
        |x: usize, y: usize| DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
    let border = (0..w)
        .flat_map(|x| [(x, 0), (x, h - 1)])
        .chain((0..h).flat_map(|y| [(0, y), (w - 1, y)]));
    if let Some(p) = border.into_iter().find(|&(x, y)| below(centre(x, y))) {
        return Some(p);
    }
    if let Flat::Lens(lens) = &view.flat {
        if lens.circular {
            // The rim, a hair inside, at about a quarter pixel's spacing.
            let steps = 8 * (w + h);
            for k in 0..steps {
                let phi = std::f64::consts::TAU * k as f64 / steps as f64;
                let r = lens.radius * (1.0 - 1e-9);
                let x = lens.centre.x + r * phi.cos();
                let y = lens.centre.y + r * phi.sin();
                let uv = DVec2::new(x / (2.0 * lens.aspect) + 0.5, 0.5 - y / 2.0);
                if (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y) && below(uv) {
                    return Some(pixel_of(uv));
                }
            }
        }
    }
    let nadir = view.uv_from_dir(DVec3::NEG_Y)?;
    let shown = (0.0..=1.0).contains(&nadir.x)
        && (0.0..=1.0).contains(&nadir.y)
        && view.dir_from_uv(nadir).is_some();
    shown.then(|| pixel_of(nadir))
}
