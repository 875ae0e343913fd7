//! Shot files (RON), in two stages: [`raw`] structs that mirror the file exactly (serde, unknown
//! fields refused), then [`Shot::parse`] resolves them into the validated types of this module.
//! Every error names the file and the line and column it is about.
//!
//! - `ranges`: numbers with a range ([`Finite`], [`FovDeg`], [`ShutterDeg`]), refused while the
//!   file is parsed, so RON reports the exact place;
//! - [`raw`]: the file's schema, field by field;
//! - `resolve`: the raw shot into a validated [`Shot`], section by section; checks that span
//!   fields (key order, files that do not exist) point at the place of the value in the text,
//!   which `place` finds;
//! - `patterns`: output, preview and world-sequence file-name patterns.

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};

use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::io::image_file::{Display, ExrEncoding};
use crate::io::spec::WorldSource;
use crate::pipeline::camera::{Keyframe, RotationInterp};
use crate::pipeline::motion::Shutter;
use crate::pipeline::objects::ObjectKey;
use crate::projection::{LensOptions, ProjectionKind};
use crate::shading::diffuse_keys::KeyInterp;
use crate::shading::{Light, LightPaths, Material};
use crate::world::sky::Sky;

mod patterns;
mod place;
mod ranges;
pub mod raw;
mod resolve;

use patterns::check_pattern;
pub use patterns::expand_pattern;
use place::{field_offsets, line_col, place_of, scene_objects_field};
pub use ranges::{Finite, FovDeg, ShutterDeg};
use resolve::Resolver;

pub use crate::shading::fresnel::{MAX_IOR, MIN_IOR};
pub use crate::shading::light::MAX_RADIANCE;

/// The lens of a shot, validated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ShotLens {
    pub kind: ProjectionKind,
    pub options: LensOptions,
}

/// What a shot's object is, before its model file (if any) is read.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum ShapeSpec {
    Sphere {
        radius: f64,
    },
    Plane {
        size: DVec2,
    },
    /// A model file (resolved against the shot's folder) and the place of its path in the
    /// shot file, for errors found when it is read.
    Mesh {
        path: PathBuf,
        #[serde(skip)]
        place: (usize, usize),
    },
}

/// A validated near object of a shot.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ObjectSpec {
    pub name: String,
    pub shape: ShapeSpec,
    pub material: Material,
    pub keys: Vec<ObjectKey>,
}

/// Where the world comes from.
#[derive(Clone, Debug, serde::Serialize)]
pub enum WorldSpec {
    File(WorldSource),
    Sky(Sky),
    /// A world rendered from models (`Scene(...)`).
    Scene(Box<SceneSpec>),
    /// A world per frame from files (`File(path: "plate.{frame:04}.exr")`): the source's
    /// path is the pattern; [`WorldSpec::frame_source`] gives a frame's.
    Sequence(WorldSource),
}

impl WorldSpec {
    /// The source of frame `frame` of a world sequence.
    pub fn frame_source(src: &WorldSource, frame: i64) -> WorldSource {
        WorldSource {
            path: PathBuf::from(expand_pattern(&src.path.to_string_lossy(), "", frame)),
            ..src.clone()
        }
    }
}

/// A validated `Scene` world: its objects, its sky, where it is seen from, the cube's face
/// edge, and how often it is rendered again when it changes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SceneSpec {
    pub objects: Vec<ObjectSpec>,
    pub sky: WorldSpec,
    /// The place (line, column) of `sky` in the shot file, for errors found when it is read.
    #[serde(skip)]
    pub sky_place: (usize, usize),
    /// Where the scene is seen from.
    pub centre: SceneCentre,
    pub size: usize,
    /// When the scene changes (an object moves, or the centre follows one), it is rendered
    /// again at key frames this many frames apart.
    pub every: usize,
    /// The near/far split (`far_beyond:`): objects that come nearer the centre than this
    /// are rendered each frame with the camera (the near level), the others are seen in a
    /// world baked without the near ones (the far level, the frame's background).
    pub far_beyond: Option<f64>,
}

/// Where a Scene world is seen from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum SceneCentre {
    /// A fixed point (`centre: (x, y, z)`).
    Fixed(DVec3),
    /// The position of the shot's object of this name (`follow: "name"`), frame by frame.
    Follow(String),
}

impl SceneSpec {
    /// Whether the world changes over the shot: an object of the scene moves, or the centre
    /// follows an object that moves (`shot` holds it).
    pub fn changes(&self, shot: &Shot) -> bool {
        let follower_moves = match &self.centre {
            SceneCentre::Fixed(_) => false,
            SceneCentre::Follow(name) => shot
                .objects
                .iter()
                .any(|o| &o.name == name && o.keys.len() > 1),
        };
        follower_moves || self.objects.iter().any(|o| o.keys.len() > 1)
    }
}

/// Diffuse maps at key frames (`diffuse: (every: N, interpolate: linear)`): made at every
/// N-th frame and the shot's ends, interpolated between
/// ([`crate::shading::diffuse_keys`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct DiffuseKeys {
    pub every: usize,
    pub interpolate: KeyInterp,
}

/// A validated shot.
#[derive(Clone, Debug)]
pub struct Shot {
    pub name: String,
    pub path: PathBuf,
    pub world: WorldSpec,
    /// The place (line, column) of the world's path (else of `world:`) in the shot file, for
    /// errors found when the world is read.
    pub world_place: (usize, usize),
    pub lens: ShotLens,
    pub keys: Vec<Keyframe>,
    pub rotation: RotationInterp,
    pub width: usize,
    pub height: usize,
    pub first: i64,
    pub last: i64,
    pub output: String,
    pub preview: Option<(String, Display)>,
    pub filter: Filter,
    /// Face edge of the cube a flat world is baked into, when given.
    pub bake_size: Option<usize>,
    /// The shutter, when the shot has one: frames are motion-blurred over it.
    pub shutter: Option<Shutter>,
    /// The shutter's `max_anisotropy`, when given (see
    /// [`crate::filter::FilterOptions::max_swept_anisotropy`]).
    pub swept_anisotropy: Option<f64>,
    /// How EXR frames are stored (`exr:`; half float and ZIP unless it says otherwise).
    pub exr: ExrEncoding,
    /// Near objects (`objects:`), in the file's order.
    pub objects: Vec<ObjectSpec>,
    /// Lights (`lights:`), for highlights.
    pub lights: Vec<Light>,
    /// Diffuse keys (`diffuse:`), when given.
    pub diffuse: Option<DiffuseKeys>,
    /// How far light paths go between near objects (`light_paths:`; the defaults without).
    pub light_paths: LightPaths,
}

impl Shot {
    /// Replaces every file the shot names by its identity ([`file_identity`]) and forgets
    /// the places of paths in the shot file: the shot as keys see it
    /// ([`crate::scheduler::keys`]).
    pub fn resolve_file_identities(&mut self) {
        fn world(w: &mut WorldSpec) {
            match w {
                WorldSpec::File(src) | WorldSpec::Sequence(src) => {
                    src.path = file_identity(&src.path)
                }
                WorldSpec::Scene(scene) => {
                    world(&mut scene.sky);
                    scene.sky_place = (0, 0);
                    scene.objects.iter_mut().for_each(object);
                }
                WorldSpec::Sky(_) => {}
            }
        }
        fn object(o: &mut ObjectSpec) {
            if let ShapeSpec::Mesh { path, place } = &mut o.shape {
                *path = file_identity(path);
                *place = (0, 0);
            }
        }
        world(&mut self.world);
        self.world_place = (0, 0);
        self.objects.iter_mut().for_each(object);
    }
}

/// What a path names, whatever the current folder and however it is spelled: the canonical
/// path (absolute, symbolic links and `.` / `..` resolved) of the file, or, for a pattern
/// that names several files (`sky.{frame:04}.exr`, a six-file cube's `sky_{face}.exr`), of
/// its folder joined with the pattern's file name. A path whose folder does not exist is
/// made absolute against the current folder.
pub fn file_identity(path: &Path) -> PathBuf {
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let folder = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    match (std::fs::canonicalize(folder), path.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf()),
    }
}

/// The text of a shot or sequence file: UTF-8, a byte-order mark at its start skipped (as
/// editors on Windows write it). Bytes that are not UTF-8 are refused at their line and
/// column, as bad input.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let bytes = bytes.strip_prefix("\u{feff}".as_bytes()).unwrap_or(&bytes);
    match std::str::from_utf8(bytes) {
        Ok(text) => Ok(text.to_string()),
        Err(e) => {
            let good = std::str::from_utf8(&bytes[..e.valid_up_to()]).unwrap_or_default();
            let (line, col) = line_col(good, good.len());
            Err(Error::Shot {
                path: path.to_path_buf(),
                line,
                col,
                msg: format!(
                    "byte 0x{:02x} is not UTF-8 text (shot and sequence files are UTF-8; save \
                     the file as UTF-8)",
                    bytes[e.valid_up_to()]
                ),
            })
        }
    }
}

impl Shot {
    /// Reads, parses and validates a shot file. Touches no image files except to check that
    /// the world file exists.
    pub fn load(path: &Path) -> Result<Shot> {
        let text = read_text(path)?;
        Self::parse(path, &text)
    }

    /// Parses the text of a shot file (the raw structs), then resolves it into a validated
    /// shot, each part by its own step.
    pub fn parse(path: &Path, text: &str) -> Result<Shot> {
        let opts = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME);
        let raw: raw::Shot = opts
            .from_str(text)
            .map_err(|e| crate::io::ron_error::ron_error(path, text, &e))?;
        let r = Resolver {
            path,
            text,
            frames: raw.frames,
        };
        // A Scene world lists objects too: their places are found after its own field.
        let scene_field = matches!(raw.world, raw::World::Scene { .. })
            .then(|| scene_objects_field(text))
            .flatten();
        let (width, height) = r.resolution(&raw)?;
        let many = raw.frames.0 != raw.frames.1;
        check_pattern(&raw.output, many, false).map_err(|m| r.err("output", "\"", m))?;
        let world_place = match &raw.world {
            raw::World::File { path, .. } => place_of(text, "world", &format!("\"{path}\"")),
            _ => place_of(text, "world", ":"),
        };
        let world = r.world(raw.world)?;
        let bake_size = match raw.bake_size {
            Some(n) => {
                crate::io::layout::check_face_size(n as usize, false)
                    .map_err(|e| r.err("bake_size", ":", format!("bake_size {n}: {e}")))?;
                Some(n as usize)
            }
            None => None,
        };
        let lens = r.lens(raw.camera.lens)?;
        let keys = r.keys(&raw.camera.keys, &lens)?;
        let (shutter, swept_anisotropy) = r.shutter(raw.shutter)?;
        let preview = r.preview(raw.preview, many)?;
        let objects = r.objects(raw.objects, scene_field)?;
        let lights = r.lights(raw.lights)?;
        if let WorldSpec::Scene(scene) = &world {
            if let SceneCentre::Follow(name) = &scene.centre {
                if !objects.iter().any(|o| &o.name == name) {
                    return Err(r.err(
                        "follow",
                        "\"",
                        format!(
                            "follow: {name:?} names no object of the shot (the scene is seen \
                             from one of the shot's own objects:{})",
                            objects
                                .iter()
                                .map(|o| format!(" {:?}", o.name))
                                .collect::<String>()
                        ),
                    ));
                }
            }
        }
        let diffuse = match raw.diffuse {
            Some(d) if d.every == 0 => {
                // The shot's own `diffuse: (every: ...)`, not a material's `diffuse:` colour.
                let at = field_offsets(text, "diffuse")
                    .find(|&i| {
                        let rest = text[i + "diffuse".len()..].trim_start();
                        let rest = rest.strip_prefix(':').unwrap_or(rest).trim_start();
                        rest.strip_prefix('(')
                            .is_some_and(|r| r.trim_start().starts_with("every"))
                    })
                    .unwrap_or(0);
                let (line, col) = line_col(text, at);
                return Err(r.at(line, col, "diffuse: every must be at least 1".into()));
            }
            Some(d) => Some(DiffuseKeys {
                every: d.every as usize,
                interpolate: d.interpolate,
            }),
            None => None,
        };
        let light_paths = match raw.light_paths {
            None => LightPaths::default(),
            Some(p) => {
                let default = LightPaths::default();
                let bounces = p.bounces.unwrap_or(default.bounces);
                if bounces > LightPaths::MAX_BOUNCES {
                    return Err(r.err(
                        "bounces",
                        ":",
                        format!(
                            "light_paths: bounces must be from 0 to {}, got {bounces}",
                            LightPaths::MAX_BOUNCES
                        ),
                    ));
                }
                LightPaths {
                    bounces,
                    occlusion: p.occlusion.unwrap_or(default.occlusion),
                }
            }
        };
        Ok(Shot {
            objects,
            lights,
            diffuse,
            light_paths,
            world,
            world_place,
            name: raw.name,
            path: path.to_path_buf(),
            lens,
            keys,
            rotation: raw.camera.rotation,
            width,
            height,
            first: raw.frames.0,
            last: raw.frames.1,
            output: raw.output,
            preview,
            filter: raw.filter,
            bake_size,
            shutter,
            swept_anisotropy,
            exr: raw.exr.map_or(ExrEncoding::HALF_ZIP, |e| ExrEncoding {
                compression: e.compression.unwrap_or(ExrEncoding::HALF_ZIP.compression),
                half: e.half.unwrap_or(ExrEncoding::HALF_ZIP.half),
            }),
        })
    }

    /// The output path of a frame (before `--out` is applied).
    pub fn frame_path(&self, pattern: &str, frame: i64) -> PathBuf {
        PathBuf::from(expand_pattern(pattern, &self.name, frame))
    }
}
