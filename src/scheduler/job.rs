//! [`Job`]: one shot ready to render: validated, planned, its world loaded once and prepared
//! for the shot's filter, its camera path built.

use glam::{DMat3, DVec2, DVec3};

use super::cache::{file_hash, CacheKey};
use super::graph::Keys;
use crate::error::{Error, Result};
use crate::filter::{
    pyramid_edge, render_flat_cached, render_flat_with, BuildOptions, FilterOptions,
    LensFootprints, Sampler,
};
use crate::io::prepared::{prepared_face, ReadStats, TILE};
use crate::io::shot::{ObjectSpec, SceneCentre, SceneSpec, ShapeSpec, Shot, WorldSpec};
use crate::io::spec::{flat_projection, load_world_part, LensOptions, NanPolicy, Part};
use crate::math::geom::FaceSet;
use crate::pipeline::camera::CameraPath;
use crate::pipeline::motion::{render_motion_cached, MotionOptions};
use crate::pipeline::objects::{
    composite, render_objects, FrameCamera, ObjectLayers, ObjectOptions, ObjectPath, SceneObject,
};
use crate::pipeline::plan::{faces_read_strided, finest_level, tiles_read, Probe, PLAN_STRIDE};
use crate::pipeline::scene_bake::bake_scene;
use crate::projection::{Flat, View};
use crate::scene::{MeshShape, Shape};
use crate::shading::diffuse::{DiffuseMap, DiffuseMethod};
use crate::shading::diffuse_keys::DiffuseBlend;
use crate::shading::{Environment, GlassMode, Material};
use crate::world::cubemap::CubeMap;
use crate::world::{BelowHorizon, Image, World};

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
    /// The shot's near objects, their models read once each.
    pub objects: Vec<SceneObject>,
    /// When the world and its diffuse maps are made.
    pub keys: Keys,
    /// The world, when it never changes: prepared once for the shot's filter (a mip pyramid
    /// for EWA), with its diffuse map when a material reads one.
    fixed: Option<KeyWorld>,
    /// What a changing world is rendered from.
    scene: Option<SceneBaker>,
    opts: FilterOptions,
}

/// The world at one key frame, prepared for lookups, and its diffuse map when one is read.
pub struct KeyWorld {
    pub sampler: Sampler,
    pub diffuse: Option<DiffuseMap>,
}

/// A Scene world ready to be rendered at any frame: its sky prepared for EWA (with its
/// diffuse map when the scene's materials read one), its objects read, and the part of the
/// cache key every bake of it shares.
struct SceneBaker {
    spec: SceneSpec,
    sky: Sampler,
    sky_diffuse: Option<DiffuseMap>,
    objects: Vec<SceneObject>,
    /// The path of the object the centre follows.
    follower: Option<ObjectPath>,
    /// The inputs every bake shares, written out (version, sky file, size, lights, models).
    inputs: String,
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

/// Reads each distinct model file of `shot` once and places its objects; errors point at
/// the model's path in the shot file.
pub fn load_objects(shot: &Shot) -> Result<Vec<SceneObject>> {
    load_objects_of(shot, &shot.objects)
}

/// [`load_objects`] of a list of `shot`'s objects (its own, or a Scene world's).
fn load_objects_of(shot: &Shot, specs: &[ObjectSpec]) -> Result<Vec<SceneObject>> {
    let mut meshes: Vec<(std::path::PathBuf, std::sync::Arc<MeshShape>)> = vec![];
    let mut out = Vec::with_capacity(specs.len());
    for o in specs {
        let shape = match &o.shape {
            ShapeSpec::Sphere { radius } => Shape::Sphere { radius: *radius },
            ShapeSpec::Plane { size } => Shape::Plane { size: *size },
            ShapeSpec::Mesh { path, place } => {
                let known = meshes
                    .iter()
                    .find(|(p, _)| p == path)
                    .map(|(_, m)| m.clone());
                let mesh = match known {
                    Some(m) => m,
                    None => {
                        let mesh = crate::io::model::load_model(path).map_err(|e| Error::Shot {
                            path: shot.path.clone(),
                            line: place.0,
                            col: place.1,
                            msg: format!("object {:?}: {e}", o.name),
                        })?;
                        let m = std::sync::Arc::new(MeshShape::new(mesh));
                        meshes.push((path.clone(), m.clone()));
                        m
                    }
                };
                // Traced glass follows rays out through the far side: an open mesh has none
                // there, so it is refused rather than drawn wrong.
                if let Material::Glass {
                    mode: GlassMode::Traced,
                    ..
                } = o.material
                {
                    let open = mesh.mesh.open_edges();
                    if open > 0 {
                        return Err(Error::Shot {
                            path: shot.path.clone(),
                            line: place.0,
                            col: place.1,
                            msg: format!(
                                "object {:?}: traced glass needs a closed mesh, and this one has \
                                 {open} open edges (edges not shared by exactly two triangles); \
                                 close it, or use mode: bent",
                                o.name
                            ),
                        });
                    }
                }
                Shape::Mesh(mesh)
            }
        };
        out.push(SceneObject {
            name: o.name.clone(),
            shape,
            material: o.material.clone(),
            path: ObjectPath::new(&o.keys),
        });
    }
    Ok(out)
}

/// A file or sky world, loaded (a prepared world only in `part` when given).
fn load_world(spec: &WorldSpec, part: Option<Part>) -> Result<(World, Option<ReadStats>)> {
    Ok(match spec {
        WorldSpec::Sky(sky) => {
            let sky = *sky;
            (
                World::Function(std::sync::Arc::new(move |d| sky.radiance(d))),
                None,
            )
        }
        WorldSpec::File(src) => load_world_part(
            src,
            &|p, img| NanPolicy::Refuse.apply(p, img).map(drop),
            part,
        )?,
        WorldSpec::Scene(_) => {
            return Err(Error::invalid(
                "a scene's sky is a File or a Sky, not a Scene".to_string(),
            ))
        }
    })
}

/// `scene` (`shot`'s world) rendered from its models into a cube at frame time `frame`: its
/// sky loaded and prepared for EWA (it lights the scene's objects, with the shot's lights),
/// its objects read, the six faces rendered from its centre (a followed object is one of
/// `shot`'s, read too).
pub fn bake_scene_cube(
    shot: &Shot,
    scene: &SceneSpec,
    opts: &FilterOptions,
    frame: f64,
) -> Result<CubeMap> {
    let objects = load_objects(shot)?;
    SceneBaker::new(shot, scene, opts, &objects)?.bake(shot, frame)
}

impl SceneBaker {
    fn new(
        shot: &Shot,
        scene: &SceneSpec,
        opts: &FilterOptions,
        shot_objects: &[SceneObject],
    ) -> Result<SceneBaker> {
        let (sky, _) = load_world(&scene.sky, None)?;
        let build = BuildOptions {
            bake_size: shot.bake_size,
            ..BuildOptions::default()
        };
        let sky = Sampler::with_build(sky, crate::filter::Filter::Ewa, *opts, &build)?;
        if sky.half_cube_policy() == Some(BelowHorizon::Error) {
            let (line, col) = scene.sky_place;
            return Err(Error::Shot {
                path: shot.path.clone(),
                line,
                col,
                msg: "the scene's sky is a half-cube whose below_horizon policy is error, but a \
                      scene is baked into a whole cube, which looks below it: give the sky \
                      below_horizon: extend or Constant(r, g, b)"
                    .into(),
            });
        }
        let objects = load_objects_of(shot, &scene.objects)?;
        let sky_diffuse = reads_diffuse(&objects).then(|| {
            let base = sky.pyramid().expect("EWA builds a pyramid").base();
            DiffuseMap::compute(base, DiffuseMethod::default(), DIFFUSE_EDGE)
        });
        let follower = match &scene.centre {
            SceneCentre::Fixed(_) => None,
            SceneCentre::Follow(name) => shot_objects
                .iter()
                .find(|o| &o.name == name)
                .map(|o| o.path.clone()),
        };
        // Everything every bake shares, for the cache key: the files by their bytes.
        let mut inputs = format!(
            "worldproj {} scene bake v1\nsize {}\nbake_size {:?}\nlights {:?}\nopts {opts:?}\n",
            env!("CARGO_PKG_VERSION"),
            scene.size,
            shot.bake_size,
            shot.lights
        );
        match &scene.sky {
            WorldSpec::File(src) => {
                inputs += &format!("sky {src:?} {}\n", source_hash(&src.path)?);
            }
            other => inputs += &format!("sky {other:?}\n"),
        }
        for o in &scene.objects {
            if let ShapeSpec::Mesh { path, .. } = &o.shape {
                inputs += &format!("model {} {}\n", path.display(), file_hash(path)?);
            }
        }
        Ok(SceneBaker {
            spec: scene.clone(),
            sky,
            sky_diffuse,
            objects,
            follower,
            inputs,
        })
    }

    /// Where the scene is seen from at frame time `t`.
    fn centre_at(&self, t: f64) -> DVec3 {
        match (&self.spec.centre, &self.follower) {
            (SceneCentre::Fixed(c), _) => *c,
            (SceneCentre::Follow(_), Some(path)) => path.at(t).position,
            (SceneCentre::Follow(_), None) => DVec3::ZERO,
        }
    }

    /// The cache key of the bake at frame time `t`: the shared inputs, the centre, and each
    /// object as it stands then.
    fn key(&self, t: f64) -> CacheKey {
        let mut text = self.inputs.clone();
        text += &format!("centre {:?}\n", self.centre_at(t));
        for (spec, o) in self.spec.objects.iter().zip(&self.objects) {
            text += &format!(
                "object {:?} {:?} {:?} {:?}\n",
                o.name,
                spec.shape,
                o.material,
                o.path.at(t)
            );
        }
        CacheKey::of(&text)
    }

    fn bake(&self, shot: &Shot, t: f64) -> Result<CubeMap> {
        let env = match &self.sky_diffuse {
            Some(d) => Environment::new(&self.sky, d),
            None => Environment::without_diffuse(&self.sky),
        }
        .with_lights(&shot.lights);
        bake_scene(&self.objects, &env, self.centre_at(t), t, self.spec.size)
    }
}

/// A hash of a world file's bytes, or of each of its six face files.
fn source_hash(path: &std::path::Path) -> Result<String> {
    if path.exists() {
        return file_hash(path);
    }
    let mut out = String::new();
    for (_, p) in crate::io::layout::six_paths(path) {
        if p.exists() {
            out += &file_hash(&p)?;
        }
    }
    Ok(out)
}

impl Job {
    /// Loads the world of a validated shot and prepares it for the shot's filter. Unless
    /// `plan` is false, only the cube faces that `frames` can read are baked and mip-mapped,
    /// and of a prepared world only the tiles they can read are decompressed. A world that
    /// changes over the shot is not made here but at its key frames ([`Job::make_world`]).
    pub fn new(shot: Shot, frames: &[i64], plan: bool) -> Result<Job> {
        let camera = CameraPath::new(shot.keys.clone(), shot.rotation);
        let defaults = FilterOptions::default();
        let opts = FilterOptions {
            max_swept_anisotropy: shot
                .swept_anisotropy
                .unwrap_or(defaults.max_swept_anisotropy),
            ..defaults
        };
        // Models are read (and checked) before the world.
        let objects = load_objects(&shot)?;
        let keys = Keys::of(&shot, reads_diffuse(&objects));
        let lens = match (shot.keys.iter().all(|k| k.fov.is_none()), frames.first()) {
            (true, Some(&f)) => {
                let flat = view_at(&shot, &camera, f as f64)?.flat;
                LensFootprints::new(flat, shot.width, shot.height)
            }
            _ => None,
        };
        let mut job = Job {
            shot,
            loaded: None,
            camera,
            lens,
            objects,
            keys,
            fixed: None,
            scene: None,
            opts,
        };
        if let WorldSpec::Scene(scene) = &job.shot.world {
            let baker = SceneBaker::new(&job.shot, scene, &job.opts, &job.objects)?;
            if job.keys.changes {
                job.scene = Some(baker);
                return Ok(job);
            }
            let cube = baker.bake(&job.shot, job.shot.first as f64)?;
            job.fixed = Some(job.prepare(cube, !job.keys.diffuse.is_empty())?);
            return Ok(job);
        }
        job.load_fixed(frames, plan)?;
        Ok(job)
    }

    /// Loads a world that never changes: only what `frames` read of it when `plan` is on.
    fn load_fixed(&mut self, frames: &[i64], plan: bool) -> Result<()> {
        let shot = &self.shot;
        let opts = self.opts;
        let mut faces = FaceSet::ALL;
        let mut part = None;
        // Objects reflect any direction at any scale: the whole world is kept.
        let plan = plan && shot.filter.needs_pyramid() && self.objects.is_empty();
        let views = if plan {
            sample_times(shot, frames)
                .into_iter()
                .map(|t| view_at(shot, &self.camera, t))
                .collect::<Result<Vec<_>>>()?
        } else {
            vec![]
        };
        let probe = Probe {
            views: &views,
            width: shot.width,
            height: shot.height,
            stride: PLAN_STRIDE,
        };
        if plan {
            faces = faces_read_strided(&views, shot.width, shot.height, PLAN_STRIDE);
            // A prepared world is read only in part: the faces and levels the frames use.
            if let WorldSpec::File(src) = &shot.world {
                let prepared = crate::io::layout::looks_like_six(&src.path)
                    .then(|| prepared_face(&src.path))
                    .flatten();
                if let Some(first) = prepared {
                    let (n, _) = crate::io::image_file::read_dimensions(&first)?;
                    let tiles = tiles_read(probe, n, TILE, shot.filter, &opts);
                    part = Some(Part { faces, tiles });
                }
            }
        }
        let (world, loaded) = load_world(&shot.world, part)?;
        // The finest level the frames read, of the cube the world is (or is baked into): finer
        // ones are not built (a prepared world was read from that level already).
        let first_level = match pyramid_edge(&world, shot.bake_size) {
            Some(n) if plan => finest_level(probe, n, shot.filter, &opts),
            _ => 0,
        };
        let build = BuildOptions {
            faces,
            bake_size: shot.bake_size,
            first_level,
        };
        // The diffuse map is made from the finest level the sampler holds, or, for the point
        // filters, from a cube baked for it.
        let needs_diffuse = !self.keys.diffuse.is_empty();
        let point_world = (needs_diffuse && !shot.filter.needs_pyramid()).then(|| world.clone());
        let sampler = Sampler::with_build(world, shot.filter, opts, &build)?;
        let diffuse = if !needs_diffuse {
            None
        } else {
            Some(match (sampler.pyramid(), point_world) {
                (Some(p), _) => {
                    DiffuseMap::compute(p.base(), DiffuseMethod::default(), DIFFUSE_EDGE)
                }
                (None, Some(w)) => {
                    let n = pyramid_edge(&w, shot.bake_size).unwrap_or(256).min(1024);
                    let mip = crate::world::bake::pyramid(&w, n, FaceSet::ALL, 0);
                    DiffuseMap::compute(mip.base(), DiffuseMethod::default(), DIFFUSE_EDGE)
                }
                (None, None) => unreachable!("a point filter keeps the world"),
            })
        };
        self.loaded = loaded;
        self.fixed = Some(KeyWorld { sampler, diffuse });
        Ok(())
    }

    /// The world, when it never changes.
    pub fn fixed(&self) -> Option<&KeyWorld> {
        self.fixed.as_ref()
    }

    /// The sampler of a world that never changes.
    pub fn sampler(&self) -> Option<&Sampler> {
        self.fixed.as_ref().map(|w| &w.sampler)
    }

    /// The cache key of the changing world at key frame `k` (`None` for a world that never
    /// changes, which is not cached).
    pub fn world_key(&self, k: i64) -> Option<CacheKey> {
        self.scene.as_ref().map(|s| s.key(k as f64))
    }

    /// Face edge of a changing world's cubes (0 for a world that never changes).
    pub fn world_size(&self) -> usize {
        self.scene.as_ref().map_or(0, |s| s.spec.size)
    }

    /// The changing world at key frame `k`, rendered from its models.
    pub fn make_world(&self, k: i64) -> Result<CubeMap> {
        match &self.scene {
            Some(s) => s.bake(&self.shot, k as f64),
            None => Err(Error::invalid(format!(
                "{}: the world does not change, so it has no key frames",
                self.shot.path.display()
            ))),
        }
    }

    /// A world made at a key, prepared for the shot's filter, with its diffuse map when
    /// `diffuse` (made from the cube itself, which is the pyramid's finest level).
    pub fn prepare(&self, cube: CubeMap, diffuse: bool) -> Result<KeyWorld> {
        let diffuse = diffuse.then(|| Self::diffuse_of(&cube));
        let build = BuildOptions {
            bake_size: self.shot.bake_size,
            ..BuildOptions::default()
        };
        let world = World::Cube {
            cube,
            below: BelowHorizon::Error,
        };
        let sampler = Sampler::with_build(world, self.shot.filter, self.opts, &build)?;
        Ok(KeyWorld { sampler, diffuse })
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
        view_at(&self.shot, &self.camera, t)
    }

    /// Before any frame is rendered: a half-cube world whose policy is `error` must not be
    /// seen below its horizon, at each frame's time and across its shutter (see
    /// [`below_horizon_pixel`]).
    pub fn check_horizon(&self, frames: &[i64]) -> Result<()> {
        let Some(sampler) = self.sampler() else {
            return Ok(());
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

    /// What the shot's objects are shaded from, for a world that never changes: the
    /// world's sampler, its diffuse map and the shot's lights (`None` without objects).
    pub fn environment(&self) -> Option<Environment<'_>> {
        let fixed = self.fixed.as_ref()?;
        (!self.objects.is_empty())
            .then(|| self.environment_in(&fixed.sampler, &fixed.diffuse_blend()))
    }

    fn environment_in<'a>(
        &'a self,
        sampler: &'a Sampler,
        diffuse: &DiffuseBlend<'a>,
    ) -> Environment<'a> {
        Environment::without_diffuse(sampler)
            .with_diffuse(diffuse.clone())
            .with_lights(&self.shot.lights)
    }

    /// Renders one frame of a world that never changes (see [`Job::render_frame_in`]); a
    /// changing world's keys are made for it.
    pub fn render_frame(&self, frame: i64, motion_blur: bool) -> Result<Frame> {
        if let Some(fixed) = &self.fixed {
            return self.render_frame_in(frame, motion_blur, &fixed.sampler, fixed.diffuse_blend());
        }
        let world = self.prepare(self.make_world(self.keys.world_of(frame))?, false)?;
        let maps = self
            .keys
            .diffuse_of(frame)
            .into_iter()
            .map(|(k, w)| Ok((Self::diffuse_of(&self.make_world(k)?), w)))
            .collect::<Result<Vec<_>>>()?;
        let blend = DiffuseBlend::weighted(maps.iter().map(|(m, w)| (m, *w)));
        self.render_frame_in(frame, motion_blur, &world.sampler, blend)
    }

    /// Renders one frame from `sampler` (the world at the frame's key) and `diffuse` (the
    /// diffuse keys weighted for the frame): the background, and, when the shot has objects,
    /// the objects composited over it (both motion-blurred over the shutter when the shot
    /// has one and `motion_blur` is on).
    pub fn render_frame_in(
        &self,
        frame: i64,
        motion_blur: bool,
        sampler: &Sampler,
        diffuse: DiffuseBlend<'_>,
    ) -> Result<Frame> {
        let background = self.render_background_in(sampler, frame, motion_blur)?;
        if self.objects.is_empty() {
            return Ok(Frame {
                image: background,
                layers: None,
            });
        }
        let env = self.environment_in(sampler, &diffuse);
        let camera_at = |t: f64| self.frame_camera(t);
        let shutter = self.shot.shutter.as_ref().filter(|_| motion_blur);
        let objects = render_objects(
            &self.objects,
            &env,
            &camera_at,
            frame as f64,
            shutter,
            self.shot.width,
            self.shot.height,
            self.lens.as_ref(),
            &ObjectOptions::default(),
        )?;
        Ok(Frame {
            image: composite(&background, &objects),
            layers: Some(FrameLayers {
                background,
                objects,
            }),
        })
    }

    /// The camera at frame time `t`: its view and its position, as the objects see it.
    pub fn frame_camera(&self, t: f64) -> Result<FrameCamera> {
        Ok(FrameCamera {
            view: self.view_at(t)?,
            eye: self.camera.pose(t).position,
        })
    }

    /// The background level of a frame of a world that never changes: the world through the
    /// camera.
    pub fn render_background(&self, frame: i64, motion_blur: bool) -> Result<Image> {
        match &self.fixed {
            Some(f) => self.render_background_in(&f.sampler, frame, motion_blur),
            None => {
                let world = self.prepare(self.make_world(self.keys.world_of(frame))?, false)?;
                self.render_background_in(&world.sampler, frame, motion_blur)
            }
        }
    }

    /// The background level of a frame: the world of `sampler` through the camera.
    pub fn render_background_in(
        &self,
        sampler: &Sampler,
        frame: i64,
        motion_blur: bool,
    ) -> Result<Image> {
        match (&self.shot.shutter, motion_blur) {
            (Some(shutter), true) => render_motion_cached(
                sampler,
                self.lens.as_ref(),
                &|t| self.view_at(t),
                frame as f64,
                shutter,
                self.shot.width,
                self.shot.height,
                &MotionOptions::default(),
            ),
            _ => {
                let view = self.view_at(frame as f64)?;
                let (w, h) = (self.shot.width, self.shot.height);
                match &self.lens {
                    Some(lens) if lens.serves(&view.flat, w, h) => {
                        render_flat_cached(sampler, lens, view.world_from_view)
                    }
                    _ => render_flat_with(sampler, &view, w, h),
                }
            }
        }
    }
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
    let flat = flat_projection(lens.kind, &options, aspect)?;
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
