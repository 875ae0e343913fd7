//! [`Job`]: one shot ready to render: validated, planned, its world loaded once and prepared
//! for the shot's filter, its camera path built.

use glam::{DMat3, DVec2, DVec3};
use rayon::prelude::*;

use super::cache::CacheKey;
use super::graph::Keys;
use super::keys::{self, BakeKey, BakeObject, SceneInputs, ShapeInput, SkyInput};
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
    composite, render_objects_in, FrameCamera, ObjectLayers, ObjectOptions, ObjectPath,
    SceneObject, Shading,
};
use crate::pipeline::plan::{faces_read_strided, finest_level, tiles_read, Probe, PLAN_STRIDE};
use crate::pipeline::scene_bake::bake_scene_faces;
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
    /// The far level of a near/far split, when it never changes (made once).
    far: Option<FarLevel>,
    /// Whether what a world's frames read is planned (`render --no-plan` turns it off).
    plan: bool,
    /// A world per frame from files: the pattern.
    sequence: Option<crate::io::spec::WorldSource>,
    /// Where the scene's near objects begin in `objects` (after the shot's own).
    near_from: usize,
    /// The faces of a Scene world that never changes, as baked.
    baked_faces_fixed: FaceSet,
    opts: FilterOptions,
    /// Asked between the faces of a bake: a stop ends it ([`Error::Stopped`]).
    stop: super::Stop,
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
    /// The inputs every bake shares (sky, size, lights, the objects' shapes), files by their
    /// bytes, never by their paths' spelling: the shared part of each bake's key.
    inputs: SceneInputs,
    /// With a near/far split, which of `objects` are near (rendered each frame instead).
    near: Option<Vec<bool>>,
    /// The faces baked: all, unless only the camera reads the world and planning found
    /// faces no frame of the shot sees.
    faces: FaceSet,
}

/// Which of `objects` come within `distance` of `centre_at(t)` at some time of frames
/// `first..=last` (sampled every half frame), by their bounding spheres: an object that
/// straddles the distance is near.
fn near_objects(
    objects: &[SceneObject],
    centre_at: impl Fn(f64) -> DVec3,
    first: i64,
    last: i64,
    distance: f64,
) -> Vec<bool> {
    let times: Vec<f64> = (0..=2 * (last - first))
        .map(|i| first as f64 + 0.5 * i as f64)
        .collect();
    objects
        .iter()
        .map(|o| {
            let (c, r) = o.shape.bounding_sphere();
            times.iter().any(|&t| {
                let at = o.path.at(t);
                let centre = at.position + at.rotation * (c * at.scale);
                (centre - centre_at(t)).length() - r * at.scale.max_element() <= distance
            })
        })
        .collect()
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
        WorldSpec::Sequence(src) => {
            return Err(Error::invalid(format!(
                "{}: a world sequence is loaded frame by frame",
                src.path.display()
            )))
        }
    })
}

/// Before anything renders: every file of a world sequence is as large as the first (read
/// from their headers), so a frame that does not belong is found by name; and the files of
/// the frames in `reads` (those a render reads: its frames and their diffuse keys) decode
/// whole and hold no NaN or infinity, so a bad file is refused before the first frame is
/// written, not after. Errors name the shot (file and place of its world), the frame and
/// the file.
fn check_sequence(
    shot: &Shot,
    src: &crate::io::spec::WorldSource,
    reads: &std::collections::BTreeSet<i64>,
) -> Result<()> {
    let frame_error = |f: i64, e: Error| e.context(sequence_frame(shot, f));
    let mut first: Option<(i64, (usize, usize))> = None;
    for f in shot.first..=shot.last {
        let path = WorldSpec::frame_source(src, f).path;
        let dims = crate::io::image_file::read_dimensions(&path).map_err(|e| frame_error(f, e))?;
        match first {
            None => first = Some((f, dims)),
            Some((f0, d0)) if d0 != dims => {
                return Err(frame_error(
                    f,
                    Error::invalid(format!(
                        "{} is {}x{}, but frame {f0} is {}x{}: every frame of a sequence has \
                         one size",
                        path.display(),
                        dims.0,
                        dims.1,
                        d0.0,
                        d0.1
                    )),
                ))
            }
            Some(_) => {}
        }
    }
    // Decoded in parallel, one file a thread at a time; the first bad frame is reported.
    let reads: Vec<i64> = reads.iter().copied().collect();
    let decoded: Vec<Result<()>> = reads
        .par_iter()
        .map(|&f| {
            let spec = WorldSpec::File(WorldSpec::frame_source(src, f));
            load_world(&spec, None)
                .map(drop)
                .map_err(|e| frame_error(f, e))
        })
        .collect();
    decoded.into_iter().collect()
}

/// What an error in frame `f` of `shot`'s world sequence is said of: the shot's file and
/// the place of its world, and the frame.
fn sequence_frame(shot: &Shot, f: i64) -> String {
    let (line, col) = shot.world_place;
    format!(
        "{}:{line}:{col}: world sequence frame {f}",
        shot.path.display()
    )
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
    SceneBaker::new(shot, scene, opts, &objects)?.bake(
        shot,
        frame,
        Level::Whole,
        &super::Stop::new(),
    )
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
        let inputs = SceneInputs {
            size: scene.size,
            bake_size: shot.bake_size,
            lights: shot.lights.clone(),
            filter: *opts,
            sky: SkyInput::of(&scene.sky)?,
            shapes: scene
                .objects
                .iter()
                .map(|o| ShapeInput::of(&o.shape))
                .collect::<Result<_>>()?,
        };
        let mut baker = SceneBaker {
            spec: scene.clone(),
            sky,
            sky_diffuse,
            objects,
            follower,
            inputs,
            near: None,
            faces: FaceSet::ALL,
        };
        if let Some(d) = scene.far_beyond {
            baker.near = Some(near_objects(
                &baker.objects,
                |t| baker.centre_at(t),
                shot.first,
                shot.last,
                d,
            ));
        }
        Ok(baker)
    }

    /// The scene's near objects (none without a split), to be rendered each frame.
    fn near_objects(&self) -> Vec<SceneObject> {
        match &self.near {
            Some(near) => self
                .objects
                .iter()
                .zip(near)
                .filter(|(_, &n)| n)
                .map(|(o, _)| o.clone())
                .collect(),
            None => vec![],
        }
    }

    /// Whether the far level changes over the shot: its centre follows an object, or a far
    /// object moves.
    fn far_changes(&self, shot: &Shot) -> bool {
        let Some(near) = &self.near else {
            return false;
        };
        // With no far object the far level is the sky alone, the same from anywhere.
        if near.iter().all(|&n| n) {
            return false;
        }
        matches!(self.spec.centre, SceneCentre::Follow(_)) && self.spec.changes(shot)
            || self
                .spec
                .objects
                .iter()
                .zip(near)
                .any(|(o, &n)| !n && o.keys.len() > 1)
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
    fn key(&self, t: f64, level: Level) -> CacheKey {
        BakeKey {
            program: keys::PROGRAM,
            scene: &self.inputs,
            level: level.name(),
            faces: self.faces,
            centre: self.centre_at(t),
            objects: (self.inputs.shapes.iter().zip(&self.objects))
                .enumerate()
                .filter(|&(i, _)| self.in_level(i, level))
                .map(|(_, (shape, o))| BakeObject {
                    shape,
                    material: &o.material,
                    placement: o.path.at(t),
                })
                .collect(),
        }
        .key()
    }

    /// Whether object `i` is in the world of `level`.
    fn in_level(&self, i: usize, level: Level) -> bool {
        match (level, &self.near) {
            (Level::Whole, _) | (Level::Far, None) => true,
            (Level::Far, Some(near)) => !near[i],
        }
    }

    fn bake(&self, shot: &Shot, t: f64, level: Level, stop: &super::Stop) -> Result<CubeMap> {
        let env = match &self.sky_diffuse {
            Some(d) => Environment::new(&self.sky, d),
            None => Environment::without_diffuse(&self.sky),
        }
        .with_lights(&shot.lights);
        let objects: Vec<SceneObject> = (0..self.objects.len())
            .filter(|&i| self.in_level(i, level))
            .map(|i| self.objects[i].clone())
            .collect();
        bake_scene_faces(
            &objects,
            &env,
            self.centre_at(t),
            t,
            self.spec.size,
            self.faces,
            &|| stop.requested().is_none(),
        )
    }
}

/// Which world of a scene a bake makes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Every object of the scene: what the shot's objects reflect, and its background when
    /// there is no near/far split.
    Whole,
    /// The objects beyond `far_beyond` alone: the background behind the near level.
    Far,
}

impl Level {
    pub fn name(self) -> &'static str {
        match self {
            Level::Whole => "whole",
            Level::Far => "far",
        }
    }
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
            far: None,
            plan,
            sequence: None,
            near_from: 0,
            baked_faces_fixed: FaceSet::ALL,
            opts,
            stop: stop.clone(),
        };
        if let WorldSpec::Scene(scene) = &job.shot.world {
            let mut baker = SceneBaker::new(&job.shot, scene, &job.opts, &job.objects)?;
            // Seen by the camera alone (no object reflects it, nothing near is shaded by
            // it): only the faces some frame of the shot sees are baked (all frames, so that
            // a key's world does not depend on the frames asked for).
            let near = baker.near_objects();
            if plan && job.objects.is_empty() && near.is_empty() {
                let all: Vec<i64> = (job.shot.first..=job.shot.last).collect();
                let views = sample_times(&job.shot, &all)
                    .into_iter()
                    .map(|t| view_at(&job.shot, &job.camera, t))
                    .collect::<Result<Vec<_>>>()?;
                baker.faces =
                    faces_read_strided(&views, job.shot.width, job.shot.height, PLAN_STRIDE);
            }
            // The near level: the scene's near objects are rendered each frame with the
            // shot's own (and read diffuse maps like them).
            job.near_from = job.objects.len();
            let near_diffuse = reads_diffuse(&near);
            job.objects.extend(near);
            job.keys = Keys::of(&job.shot, reads_diffuse(&job.objects[..job.near_from]));
            let first = job.shot.first as f64;
            // The far level, once, when it never changes.
            if baker.near.is_some() && !baker.far_changes(&job.shot) {
                let cube = baker.bake(&job.shot, first, Level::Far, &job.stop)?;
                job.far = Some(job.far_level(cube, near_diffuse)?);
            }
            if job.keys.changes {
                job.scene = Some(baker);
                return Ok(job);
            }
            job.baked_faces_fixed = baker.faces;
            let cube = baker.bake(&job.shot, first, Level::Whole, &job.stop)?;
            job.fixed = Some(job.prepare(cube, !job.keys.diffuse.is_empty())?);
            return Ok(job);
        }
        if let WorldSpec::Sequence(src) = &job.shot.world {
            let reads = frames
                .iter()
                .flat_map(|&f| std::iter::once(f).chain(job.keys.diffuse_of(f)))
                .collect();
            check_sequence(&job.shot, src, &reads)?;
            job.sequence = Some(src.clone());
            return Ok(job);
        }
        job.load_fixed(frames, plan)?;
        Ok(job)
    }

    /// Loads a world that never changes: only what `frames` read of it when `plan` is on.
    fn load_fixed(&mut self, frames: &[i64], plan: bool) -> Result<()> {
        let world = self.shot.world.clone();
        let diffuse = !self.keys.diffuse.is_empty();
        let (line, col) = self.shot.world_place;
        let (fixed, loaded) = self
            .load_planned(&world, frames, plan, diffuse)
            .map_err(|e| e.context(format!("{}:{line}:{col}: world", self.shot.path.display())))?;
        self.loaded = loaded;
        self.fixed = Some(fixed);
        Ok(())
    }

    /// Loads a file or sky world for `frames`: with `plan`, only the faces and levels they
    /// read (of a prepared world only the tiles), unless objects reflect it.
    fn load_planned(
        &self,
        spec: &WorldSpec,
        frames: &[i64],
        plan: bool,
        diffuse: bool,
    ) -> Result<(KeyWorld, Option<ReadStats>)> {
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
            if let WorldSpec::File(src) = spec {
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
        let (world, loaded) = load_world(spec, part)?;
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
        Ok((self.key_world(world, &build, diffuse)?, loaded))
    }

    /// A loaded world prepared for the shot's filter by `build`, with its diffuse map when
    /// `diffuse`: made from the finest level the sampler holds, or, for the point filters,
    /// from a cube baked for it.
    fn key_world(&self, world: World, build: &BuildOptions, diffuse: bool) -> Result<KeyWorld> {
        let shot = &self.shot;
        let point_world = (diffuse && !shot.filter.needs_pyramid()).then(|| world.clone());
        let sampler = Sampler::with_build(world, shot.filter, self.opts, build)?;
        let diffuse = if !diffuse {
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
        Ok(KeyWorld { sampler, diffuse })
    }

    /// Whether the world is a sequence of files, one per frame.
    pub fn is_sequence(&self) -> bool {
        self.sequence.is_some()
    }

    /// Frame `k`'s world of a sequence, loaded and prepared, with its diffuse map when
    /// `diffuse`.
    pub fn load_key(&self, k: i64, diffuse: bool) -> Result<KeyWorld> {
        let Some(src) = &self.sequence else {
            return Err(Error::invalid(format!(
                "{}: the world is not a sequence of files",
                self.shot.path.display()
            )));
        };
        // Frame k alone reads world k: only what it reads is built (planning is off when
        // objects reflect it).
        let spec = WorldSpec::File(WorldSpec::frame_source(src, k));
        Ok(self
            .load_planned(&spec, &[k], self.plan, diffuse)
            .map_err(|e| e.context(sequence_frame(&self.shot, k)))?
            .0)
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
    pub fn world_key(&self, k: i64, level: Level) -> Option<CacheKey> {
        self.scene.as_ref().map(|s| s.key(k as f64, level))
    }

    /// Whether each key makes a far level of its own (a near/far split whose far level
    /// changes); a far level that never changes is made once ([`Job::far`]).
    pub fn far_per_key(&self) -> bool {
        self.scene
            .as_ref()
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
        self.scene
            .as_ref()
            .map_or(self.baked_faces_fixed, |s| s.faces)
    }

    /// Face edge of a changing world's cubes (0 for a world that never changes).
    pub fn world_size(&self) -> usize {
        self.scene.as_ref().map_or(0, |s| s.spec.size)
    }

    /// The changing world at key frame `k`, rendered from its models.
    pub fn make_world(&self, k: i64, level: Level) -> Result<CubeMap> {
        match &self.scene {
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
        let diffuse = diffuse.then(|| Self::diffuse_of(&cube));
        let build = BuildOptions {
            bake_size: self.shot.bake_size,
            faces: self.baked_faces(),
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

    /// What a frame of a world that never changes reads.
    pub fn fixed_frame_world(&self) -> Option<FrameWorld<'_>> {
        let fixed = self.fixed.as_ref()?;
        Some(FrameWorld {
            env: &fixed.sampler,
            diffuse: fixed.diffuse_blend(),
            far: self.far.as_ref(),
        })
    }

    /// Renders one frame of a world that never changes (see [`Job::render_frame_in`]); a
    /// changing world's keys are made for it.
    pub fn render_frame(&self, frame: i64, motion_blur: bool) -> Result<Frame> {
        if let Some(world) = self.fixed_frame_world() {
            return self.render_frame_in(frame, motion_blur, &world);
        }
        let k = self.keys.world_of(frame);
        if self.is_sequence() {
            let world = self.load_key(k, false)?;
            let maps = self
                .keys
                .diffuse_of(frame)
                .into_iter()
                .map(|k| Ok((self.load_key(k, true)?.diffuse, k)))
                .collect::<Result<Vec<_>>>()?;
            let frame_world = FrameWorld {
                env: &world.sampler,
                diffuse: DiffuseBlend::at(
                    maps.iter().filter_map(|(m, k)| m.as_ref().map(|m| (m, *k))),
                    frame as f64,
                    self.keys.interp,
                ),
                far: None,
            };
            return self.render_frame_in(frame, motion_blur, &frame_world);
        }
        let world = self.prepare(self.make_world(k, Level::Whole)?, false)?;
        let far = match self.far_per_key() {
            true => {
                Some(self.far_level(self.make_world(k, Level::Far)?, self.near_reads_diffuse())?)
            }
            false => None,
        };
        let maps = self
            .keys
            .diffuse_of(frame)
            .into_iter()
            .map(|k| Ok((Self::diffuse_of(&self.make_world(k, Level::Whole)?), k)))
            .collect::<Result<Vec<_>>>()?;
        let frame_world = FrameWorld {
            env: &world.sampler,
            diffuse: DiffuseBlend::at(
                maps.iter().map(|(m, k)| (m, *k)),
                frame as f64,
                self.keys.interp,
            ),
            far: far.as_ref().or(self.far.as_ref()),
        };
        self.render_frame_in(frame, motion_blur, &frame_world)
    }

    /// Renders one frame from `world`: the background (the far level, or the whole world
    /// without a near/far split), and, when the shot has objects, the objects (the shot's
    /// and a split scene's near ones) shaded by the world at the frame's key and the diffuse
    /// keys weighted for the frame, composited over it (both motion-blurred over the shutter
    /// when the shot has one and `motion_blur` is on).
    pub fn render_frame_in(
        &self,
        frame: i64,
        motion_blur: bool,
        world: &FrameWorld<'_>,
    ) -> Result<Frame> {
        let background = self.render_background_in(world.background(), frame, motion_blur)?;
        if self.objects.is_empty() {
            return Ok(Frame {
                image: background,
                layers: None,
            });
        }
        let env = self.environment_in(world.env, &world.diffuse);
        // A split scene's near objects are shaded by the far level (they are not in it).
        let far_env = world.far.map(|f| {
            let d = match &f.diffuse {
                Some(d) => DiffuseBlend::single(d),
                None => DiffuseBlend::none(),
            };
            self.environment_in(&f.sampler, &d)
        });
        let envs: Vec<&Environment> = std::iter::once(&env).chain(far_env.as_ref()).collect();
        let env_of: Vec<usize> = (0..self.objects.len())
            .map(|i| usize::from(i >= self.near_from && envs.len() > 1))
            .collect();
        let camera_at = |t: f64| self.frame_camera(t);
        let shutter = self.shot.shutter.as_ref().filter(|_| motion_blur);
        let objects = render_objects_in(
            &self.objects,
            &Shading {
                envs: &envs,
                env_of: &env_of,
            },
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
        if let Some(world) = self.fixed_frame_world() {
            return self.render_background_in(world.background(), frame, motion_blur);
        }
        if let Some(far) = self.far.as_ref() {
            return self.render_background_in(&far.sampler, frame, motion_blur);
        }
        if self.is_sequence() {
            let world = self.load_key(frame, false)?;
            return self.render_background_in(&world.sampler, frame, motion_blur);
        }
        let level = if self.far_per_key() {
            Level::Far
        } else {
            Level::Whole
        };
        let world = self.prepare(self.make_world(self.keys.world_of(frame), level)?, false)?;
        self.render_background_in(&world.sampler, frame, motion_blur)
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
