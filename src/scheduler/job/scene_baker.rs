//! A `Scene(...)` world rendered from its models at a frame time: the sky prepared once,
//! the objects read once, each bake keyed by what it depends on ([`crate::scheduler::keys::BakeKey`]).

use glam::DVec3;

use super::load::{load_objects, load_objects_of, load_world};
use super::{reads_diffuse, DIFFUSE_EDGE};
use crate::error::{Error, Result};
use crate::filter::{BuildOptions, FilterOptions, Sampler};
use crate::io::shot::{SceneCentre, SceneSpec, Shot};
use crate::math::geom::FaceSet;
use crate::pipeline::objects::{ObjectPath, SceneObject};
use crate::pipeline::scene_bake::bake_scene_faces;
use crate::scheduler::cache::CacheKey;
use crate::scheduler::keys::{self, BakeKey, BakeObject, SceneInputs, ShapeInput, SkyInput};
use crate::shading::diffuse::{DiffuseMap, DiffuseMethod};
use crate::shading::{Environment, LightPaths};
use crate::world::cubemap::CubeMap;
use crate::world::BelowHorizon;

/// A Scene world ready to be rendered at any frame: its sky prepared for EWA (with its
/// diffuse map when the scene's materials read one), its objects read, and the part of the
/// cache key every bake of it shares.
pub(super) struct SceneBaker {
    pub(super) spec: SceneSpec,
    pub(super) sky: Sampler,
    pub(super) sky_diffuse: Option<DiffuseMap>,
    pub(super) objects: Vec<SceneObject>,
    /// The path of the object the centre follows.
    pub(super) follower: Option<ObjectPath>,
    /// The inputs every bake shares (sky, size, lights, the objects' shapes), files by their
    /// bytes, never by their paths' spelling: the shared part of each bake's key.
    pub(super) inputs: SceneInputs,
    /// With a near/far split, which of `objects` are near (rendered each frame instead).
    pub(super) near: Option<Vec<bool>>,
    /// The faces baked: all, unless only the camera reads the world and planning found
    /// faces no frame of the shot sees.
    pub(super) faces: FaceSet,
}

/// Which of `objects` come within `distance` of `centre_at(t)` at some time of frames
/// `first..=last` (sampled every half frame), by their bounding spheres: an object that
/// straddles the distance is near.
pub(super) fn near_objects(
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
        &crate::scheduler::Stop::new(),
    )
}

impl SceneBaker {
    pub(super) fn new(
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
            light_paths: bake_paths(shot.light_paths),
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
    pub(super) fn near_objects(&self) -> Vec<SceneObject> {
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
    pub(super) fn far_changes(&self, shot: &Shot) -> bool {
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
    pub(super) fn centre_at(&self, t: f64) -> DVec3 {
        match (&self.spec.centre, &self.follower) {
            (SceneCentre::Fixed(c), _) => *c,
            (SceneCentre::Follow(_), Some(path)) => path.at(t).position,
            (SceneCentre::Follow(_), None) => DVec3::ZERO,
        }
    }

    /// The cache key of the bake at frame time `t`: the shared inputs, the centre, and each
    /// object as it stands then.
    pub(super) fn key(&self, t: f64, level: Level) -> CacheKey {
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
    pub(super) fn in_level(&self, i: usize, level: Level) -> bool {
        match (level, &self.near) {
            (Level::Whole, _) | (Level::Far, None) => true,
            (Level::Far, Some(near)) => !near[i],
        }
    }

    pub(super) fn bake(
        &self,
        shot: &Shot,
        t: f64,
        level: Level,
        stop: &crate::scheduler::Stop,
    ) -> Result<CubeMap> {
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
            bake_paths(shot.light_paths),
            &|| stop.requested().is_none(),
        )
    }
}

/// The light paths of a scene's bake: the shot's bounces, without occlusion. The scene's
/// objects see each other in the bake, but do not yet shadow each other there: a texel of
/// the ground asked point by point costs a bake minutes at 1024 a face (the near objects'
/// shadows fall on a scene's ground through a catcher).
fn bake_paths(shot: LightPaths) -> LightPaths {
    LightPaths {
        occlusion: false,
        ..shot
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
