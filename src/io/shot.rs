//! Shot files (RON), in two stages: `raw` structs that mirror the file exactly (serde, unknown
//! fields refused), then [`Shot::load`] resolves them into validated types. Every error names
//! the file and the line and column it is about.
//!
//! Range checks on single values happen while parsing (the field types below refuse bad
//! values), so ron reports the exact place. Checks that span fields (key order, files that do
//! not exist) point at the place of the value in the text.

use std::path::{Path, PathBuf};

use glam::{DVec2, DVec3};
use serde::Deserialize;

use super::image_file::{Display, ExrCompression, ExrEncoding, Format, Tonemap};
use super::layout::{looks_like_six, six_paths, CubeLayout, FaceConvention};
use super::spec::{LensOptions, ProjectionKind, WorldSource};
use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::math::geom::{world_from_camera_ypr, yaw_pitch_towards};
use crate::named::Named;
use crate::pipeline::camera::{Keyframe, RotationInterp};
use crate::pipeline::frames::{frame_number_error, MAX_FRAMES};
use crate::pipeline::motion::{Shutter, ShutterCurve};
use crate::pipeline::objects::ObjectKey;
use crate::projection::LensModel;
use crate::shading::chrome::ChromeTable;
use crate::shading::diffuse_keys::KeyInterp;
use crate::shading::{Light, Material};
use crate::world::image::check_size;
use crate::world::sky::Sky;
use crate::world::BelowHorizon;

/// The refractive indices a material's `ior` may take: from air's own (1: no reflection)
/// to beyond diamond's 2.42 and the densest optical glasses.
pub const MIN_IOR: f64 = 1.0;
pub const MAX_IOR: f64 = 4.0;

/// A finite number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct Finite(pub f64);

impl TryFrom<f64> for Finite {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if v.is_finite() {
            Ok(Finite(v))
        } else {
            Err(format!("expected a finite number, got {v}"))
        }
    }
}

/// A field of view in degrees, in (0, 360].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct FovDeg(pub f64);

impl TryFrom<f64> for FovDeg {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if v > 0.0 && v <= 360.0 {
            Ok(FovDeg(v))
        } else {
            Err(format!(
                "expected a field of view in (0, 360] degrees, got {v}"
            ))
        }
    }
}

/// A shutter angle in degrees, in [0, 360].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct ShutterDeg(pub f64);

impl TryFrom<f64> for ShutterDeg {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if (0.0..=360.0).contains(&v) {
            Ok(ShutterDeg(v))
        } else {
            Err(format!(
                "expected a shutter angle in [0, 360] degrees, got {v}"
            ))
        }
    }
}

/// The raw file structures, exactly as written in RON.
pub mod raw {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Shot {
        pub name: String,
        pub world: World,
        pub camera: Camera,
        /// Output width and height in pixels.
        pub resolution: (u32, u32),
        /// First and last frame, inclusive.
        pub frames: (i64, i64),
        /// Output file pattern with `{shot}` and `{frame}` / `{frame:04}`.
        pub output: String,
        #[serde(default)]
        pub preview: Option<Preview>,
        #[serde(default)]
        pub filter: Filter,
        /// Face edge of the cube a flat world is baked into for trilinear and EWA.
        #[serde(default)]
        pub bake_size: Option<u32>,
        /// Motion blur: frames are filtered over the shutter.
        #[serde(default)]
        pub shutter: Option<Shutter>,
        /// How EXR frames are stored.
        #[serde(default)]
        pub exr: Option<Exr>,
        /// Near objects, rendered each frame and composited over the world.
        #[serde(default)]
        pub objects: Vec<Object>,
        /// Lights, for the highlights of the materials that show them.
        #[serde(default)]
        pub lights: Vec<Light>,
        /// Diffuse maps at key frames every N frames, interpolated between.
        #[serde(default)]
        pub diffuse: Option<Diffuse>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Diffuse {
        pub every: u32,
        #[serde(default)]
        pub interpolate: KeyInterp,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Object {
        pub name: String,
        pub shape: Shape,
        pub material: Material,
        pub keys: Vec<ObjectKey>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum Shape {
        Sphere {
            radius: Finite,
        },
        /// A model file (OBJ, glTF, GLB), relative to the shot file.
        Mesh {
            path: String,
        },
        /// Extent along the object's X and Z.
        Plane {
            size: (Finite, Finite),
        },
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum Material {
        Env {
            #[serde(default)]
            diffuse: (Finite, Finite, Finite),
            #[serde(default)]
            specular: Option<(Finite, Finite, Finite)>,
            #[serde(default)]
            roughness: Finite,
            #[serde(default)]
            ior: Option<Finite>,
        },
        Chrome {
            #[serde(default)]
            table: Option<Vec<ChromeEntry>>,
            #[serde(default = "yes")]
            highlights: bool,
        },
        Glass {
            #[serde(default = "glass_ior")]
            ior: Finite,
            #[serde(default)]
            tint: Option<(Finite, Finite, Finite)>,
            #[serde(default)]
            mode: crate::shading::GlassMode,
        },
    }

    fn yes() -> bool {
        true
    }

    fn glass_ior() -> Finite {
        Finite(1.5)
    }

    /// A light for highlights.
    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum Light {
        Point {
            position: (Finite, Finite, Finite),
            #[serde(default)]
            colour: Option<(Finite, Finite, Finite)>,
            intensity: Finite,
        },
        Directional {
            direction: (Finite, Finite, Finite),
            #[serde(default)]
            colour: Option<(Finite, Finite, Finite)>,
            intensity: Finite,
        },
    }

    /// A chrome table's entry: elevation in degrees, colour.
    pub type ChromeEntry = (Finite, (Finite, Finite, Finite));

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct ObjectKey {
        pub frame: Finite,
        #[serde(default)]
        pub position: Option<(Finite, Finite, Finite)>,
        #[serde(default)]
        pub yaw: Option<Finite>,
        #[serde(default)]
        pub pitch: Option<Finite>,
        #[serde(default)]
        pub roll: Option<Finite>,
        #[serde(default)]
        pub scale: Option<Scale>,
    }

    /// A uniform scale or one per axis.
    #[derive(Debug, Deserialize)]
    #[serde(untagged)]
    pub enum Scale {
        Uniform(Finite),
        Axes((Finite, Finite, Finite)),
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum World {
        /// A world-projection file; the path is relative to the shot file.
        File {
            path: String,
            #[serde(default)]
            projection: Option<ProjectionKind>,
            #[serde(default)]
            layout: Option<CubeLayout>,
            #[serde(default)]
            faces: FaceConvention,
            #[serde(default)]
            below_horizon: Option<BelowHorizonRaw>,
        },
        /// The built-in procedural sky.
        Sky(#[serde(default)] Sky),
        /// A world rendered from models into a cube from a centre point.
        Scene {
            objects: Vec<Object>,
            /// What the scene's rays see past its objects: a `File` or a `Sky`.
            sky: Box<World>,
            #[serde(default)]
            centre: Option<(Finite, Finite, Finite)>,
            #[serde(default)]
            follow: Option<String>,
            /// Face edge of the cube.
            size: u32,
            /// Re-render the world every N frames when it changes.
            #[serde(default)]
            every: Option<u32>,
            /// Objects nearer the centre than this are rendered each frame from their models
            /// instead of being seen in the world behind the frame.
            #[serde(default)]
            far_beyond: Option<Finite>,
        },
    }

    #[derive(Debug, Deserialize)]
    pub enum BelowHorizonRaw {
        #[serde(rename = "error")]
        Error,
        #[serde(rename = "extend")]
        Extend,
        Constant(f32, f32, f32),
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Camera {
        pub lens: Lens,
        pub keys: Vec<Key>,
        #[serde(default)]
        pub rotation: RotationInterp,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub enum Lens {
        /// `fov` is horizontal, degrees.
        Perspective {
            fov: FovDeg,
            #[serde(default)]
            shift: (f64, f64),
        },
        Fisheye {
            #[serde(default = "equidistant")]
            model: LensModel,
            fov: FovDeg,
        },
        Dome,
        Omnimax {
            #[serde(default = "omnimax_tilt")]
            tilt: Finite,
        },
    }

    fn equidistant() -> LensModel {
        LensModel::Equidistant
    }

    fn omnimax_tilt() -> Finite {
        Finite(20.0)
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Key {
        pub frame: Finite,
        #[serde(default)]
        pub position: Option<(Finite, Finite, Finite)>,
        #[serde(default)]
        pub yaw: Option<Finite>,
        #[serde(default)]
        pub pitch: Option<Finite>,
        #[serde(default)]
        pub roll: Option<Finite>,
        /// A point to look at (overrides yaw and pitch; roll still applies).
        #[serde(default)]
        pub look_at: Option<(Finite, Finite, Finite)>,
        #[serde(default)]
        pub fov: Option<FovDeg>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Exr {
        #[serde(default)]
        pub compression: Option<ExrCompression>,
        #[serde(default)]
        pub half: Option<bool>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Preview {
        /// PNG pattern, like `output`.
        pub output: String,
        #[serde(default)]
        pub tonemap: Tonemap,
        #[serde(default)]
        pub exposure: Finite,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Shutter {
        /// Shutter angle in degrees (180 = open for half the frame interval), centred on the
        /// frame's time.
        #[serde(default = "half_open")]
        pub angle: ShutterDeg,
        /// Or the open and close times, in frames relative to the frame (e.g. (0, 0.5)).
        #[serde(default)]
        pub interval: Option<(Finite, Finite)>,
        #[serde(default)]
        pub curve: ShutterCurve,
        /// Largest ratio of length to width of a pixel's swept region (EWA); longer ones are
        /// filtered on a coarser level: lower is faster and blurrier across the motion.
        #[serde(default)]
        pub max_anisotropy: Option<Finite>,
    }

    fn half_open() -> ShutterDeg {
        ShutterDeg(180.0)
    }
}

/// The lens of a shot, validated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShotLens {
    pub kind: ProjectionKind,
    pub options: LensOptions,
}

/// What a shot's object is, before its model file (if any) is read.
#[derive(Clone, Debug, PartialEq)]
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
        place: (usize, usize),
    },
}

/// A validated near object of a shot.
#[derive(Clone, Debug)]
pub struct ObjectSpec {
    pub name: String,
    pub shape: ShapeSpec,
    pub material: Material,
    pub keys: Vec<ObjectKey>,
}

/// Where the world comes from.
#[derive(Clone, Debug)]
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
#[derive(Clone, Debug)]
pub struct SceneSpec {
    pub objects: Vec<ObjectSpec>,
    pub sky: WorldSpec,
    /// The place (line, column) of `sky` in the shot file, for errors found when it is read.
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
#[derive(Clone, Debug, PartialEq)]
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
#[derive(Clone, Copy, Debug, PartialEq)]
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
}

impl Shot {
    /// A fingerprint of everything that decides a frame's pixels (the world, lens, camera,
    /// resolution, filter, bake, shutter and preview settings, and whether motion blur is
    /// on), not of where the shot file lies, its frame range or its output names: 16 hex
    /// digits of FNV-1a over the validated settings. Written into every EXR frame, so that
    /// `--skip-existing` knows a frame of this shot from one of another. Files are named by
    /// what they are, not by how the shot was reached: each path is resolved to the file it
    /// names ([`file_identity`]), so the same shot run from another folder, through a
    /// relative or an absolute path, or by a farm's worker, has the same fingerprint. A
    /// world file edited in place keeps its fingerprint (the shot names the file, not its
    /// contents).
    pub fn fingerprint(&self, motion_blur: bool) -> String {
        let mut s = self.clone();
        s.path = PathBuf::new();
        s.resolve_file_identities();
        (s.first, s.last) = (0, 0);
        s.output = String::new();
        // The compression changes the file, not its pixels (DWAA aside, which is lossy).
        if s.exr.compression != ExrCompression::Dwaa {
            s.exr.compression = ExrCompression::Zip;
        }
        if let Some((pattern, _)) = &mut s.preview {
            pattern.clear();
        }
        let text = format!("{s:?} motion_blur={motion_blur}");
        let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
        });
        format!("{hash:016x}")
    }
}

impl Shot {
    /// Replaces every file the shot names by its identity ([`file_identity`]) and forgets
    /// the places of paths in the shot file, for [`Shot::fingerprint`].
    fn resolve_file_identities(&mut self) {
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

/// Checks a world sequence's file pattern: `{frame}` or `{frame:NN}` and nothing else in
/// braces.
fn check_sequence_pattern(p: &str) -> std::result::Result<(), String> {
    if !p.contains("{frame") {
        return Err(format!(
            "world path {p:?} has braces but no {{frame}} or {{frame:04}}"
        ));
    }
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        let end = rest[i..]
            .find('}')
            .ok_or_else(|| format!("world path {p:?} has an unclosed '{{'"))?;
        let tok = &rest[i + 1..i + end];
        let ok = tok == "frame"
            || tok.strip_prefix("frame:").is_some_and(|w| {
                !w.is_empty() && w.len() <= 2 && w.chars().all(|c| c.is_ascii_digit())
            });
        if !ok {
            return Err(format!(
                "world path {p:?}: unknown placeholder {{{tok}}} (expected {{frame}} or {{frame:04}})"
            ));
        }
        rest = &rest[i + end + 1..];
    }
    Ok(())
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

/// The brightest radiance (and light intensity) a shot may give: a billion, far above any
/// real scene in scene-linear units (a sun of 1e5 in a world of 1), and far enough below
/// f32's 3.4e38 that the products shading forms stay finite, so a frame never holds
/// infinity however its values are written.
pub const MAX_RADIANCE: f64 = 1e9;

/// The 1-based line and column of byte `offset` in `text`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    // Columns count characters, as RON's own errors do.
    let col = before[before.rfind('\n').map_or(0, |i| i + 1)..]
        .chars()
        .count()
        + 1;
    (line, col)
}

/// Byte offsets where `field` is used as a field or variant name: a whole word followed by
/// `:` or `(`, outside strings and `//` comments, so the same word in a name, a pattern or a
/// comment does not count.
fn field_offsets<'a>(text: &'a str, field: &'a str) -> impl Iterator<Item = usize> + 'a {
    let is_word = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(field).map(|(i, _)| i).filter(move |&i| {
        let line = &text[text[..i].rfind('\n').map_or(0, |j| j + 1)..i];
        let before = text[..i].chars().next_back();
        let after = text[i + field.len()..].trim_start().chars().next();
        !before.is_some_and(is_word)
            && !line.contains("//")
            && line.matches('"').count().is_multiple_of(2)
            && matches!(after, Some(':' | '('))
    })
}

/// The place of the first occurrence of `needle` after the field name `field`, or of the
/// field itself; (1, 1) if neither is found.
fn place_of(text: &str, field: &str, needle: &str) -> (usize, usize) {
    let start = field_offsets(text, field).next().unwrap_or(0);
    match text[start..].find(needle) {
        Some(i) => line_col(text, start + i),
        None => line_col(text, start),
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
            .map_err(|e| super::ron_error::ron_error(path, text, &e))?;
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
                super::layout::check_face_size(n as usize, false)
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
        Ok(Shot {
            objects,
            lights,
            diffuse,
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

/// Resolves the raw parts of one shot file, with errors at their place in its text.
struct Resolver<'a> {
    path: &'a Path,
    text: &'a str,
    /// The shot's first and last frame (a world sequence must have a file for each).
    frames: (i64, i64),
}

impl Resolver<'_> {
    /// An error at the first `needle` after the field `field`.
    fn err(&self, field: &str, needle: &str, msg: String) -> Error {
        let (line, col) = place_of(self.text, field, needle);
        self.at(line, col, msg)
    }

    fn at(&self, line: usize, col: usize, msg: String) -> Error {
        Error::Shot {
            path: self.path.to_path_buf(),
            line,
            col,
            msg,
        }
    }

    /// The name, the resolution and the frame range, checked.
    fn resolution(&self, raw: &raw::Shot) -> Result<(usize, usize)> {
        // The name becomes a folder (a sequence's OUTPUT/NAME) and part of file names.
        if raw.name.is_empty()
            || raw.name.contains(['/', '\\'])
            || matches!(raw.name.as_str(), "." | "..")
        {
            return Err(self.err(
                "name",
                "\"",
                "name must be non-empty, contain no slashes and not be . or .. (it names the \
                 shot's folder in a sequence's output and its files)"
                    .into(),
            ));
        }
        let (w, h) = raw.resolution;
        check_size("resolution", w as u64, h as u64)
            .map_err(|e| self.err("resolution", "(", e.to_string()))?;
        if raw.frames.0 > raw.frames.1 {
            return Err(self.err(
                "frames",
                "(",
                format!(
                    "first frame {} is after last frame {}",
                    raw.frames.0, raw.frames.1
                ),
            ));
        }
        if let Some(why) = [raw.frames.0, raw.frames.1]
            .into_iter()
            .find_map(frame_number_error)
        {
            return Err(self.err("frames", "(", why));
        }
        let count = raw.frames.1 as i128 - raw.frames.0 as i128 + 1;
        if count > MAX_FRAMES as i128 {
            return Err(self.err(
                "frames",
                "(",
                format!("{count} frames is too many (at most {MAX_FRAMES})"),
            ));
        }
        Ok((w as usize, h as usize))
    }

    /// Where the world comes from; a file must exist (relative to the shot file).
    fn world(&self, world: raw::World) -> Result<WorldSpec> {
        let (p, projection, layout, faces, below_horizon) = match world {
            raw::World::Sky(sky) => {
                let radiances = [sky.zenith, sky.horizon, sky.ground, [sky.sun_radiance; 3]];
                let angles = [sky.sun_azimuth, sky.sun_elevation, sky.sun_radius];
                if radiances
                    .iter()
                    .flatten()
                    .any(|&x| !(0.0..=MAX_RADIANCE).contains(&(x as f64)))
                    || angles.iter().any(|x| !x.is_finite())
                {
                    return Err(self.err(
                        "world",
                        "Sky",
                        format!(
                            "Sky: zenith, horizon, ground and sun_radiance must be from 0 to \
                             {MAX_RADIANCE:e} and the sun's angles finite"
                        ),
                    ));
                }
                return Ok(WorldSpec::Sky(sky));
            }
            raw::World::Scene {
                objects,
                sky,
                centre,
                follow,
                size,
                every,
                far_beyond,
            } => return self.scene(objects, *sky, (centre, follow), size, every, far_beyond),
            raw::World::File {
                path,
                projection,
                layout,
                faces,
                below_horizon,
            } => (path, projection, layout, faces, below_horizon),
        };
        let full = self.path.parent().unwrap_or(Path::new(".")).join(&p);
        let below = match below_horizon {
            None | Some(raw::BelowHorizonRaw::Error) => BelowHorizon::Error,
            Some(raw::BelowHorizonRaw::Extend) => BelowHorizon::Extend,
            Some(raw::BelowHorizonRaw::Constant(r, g, b)) => {
                BelowHorizon::Constant(glam::Vec3::new(r, g, b))
            }
        };
        let source = |path: PathBuf| WorldSource {
            projection,
            layout,
            faces,
            below,
            ..WorldSource::new(path)
        };
        // A world per frame: `{frame}` or `{frame:04}` in the name, a file for every frame.
        if p.contains('{') {
            check_sequence_pattern(&p).map_err(|m| self.err("world", &format!("\"{p}\""), m))?;
            if layout == Some(CubeLayout::Six) || looks_like_six(&full) {
                return Err(self.err(
                    "world",
                    &format!("\"{p}\""),
                    "a world sequence is one image file per frame, not six".into(),
                ));
            }
            let pattern = full.to_string_lossy().into_owned();
            for f in self.frames.0..=self.frames.1 {
                let file = PathBuf::from(expand_pattern(&pattern, "", f));
                if !file.is_file() {
                    return Err(self.err(
                        "world",
                        &format!("\"{p}\""),
                        format!(
                            "world sequence: frame {f}'s file {} does not exist (the sequence \
                             needs a file for every frame of the shot, {} to {})",
                            file.display(),
                            self.frames.0,
                            self.frames.1
                        ),
                    ));
                }
            }
            return Ok(WorldSpec::Sequence(source(full)));
        }
        if looks_like_six(&full) {
            // Every face a cube reads: all six, or five for a half-cube (no -Y).
            let missing: Vec<PathBuf> = six_paths(&full)
                .into_iter()
                .filter(|(face, p)| *face != crate::math::geom::CubeFace::NegY && !p.is_file())
                .map(|(_, p)| p)
                .collect();
            if let Some(first) = missing.first() {
                return Err(self.err(
                    "world",
                    &format!("\"{p}\""),
                    format!(
                        "six-file cube: {} does not exist{} (a cube needs the files _px, _nx, \
                         _py, _pz and _nz, and _ny unless it is a half-cube)",
                        first.display(),
                        match missing.len() {
                            1 => String::new(),
                            n => format!(", nor {} other face file(s)", n - 1),
                        }
                    ),
                ));
            }
        } else if !full.exists() {
            return Err(self.err(
                "world",
                &format!("\"{p}\""),
                format!("world file {} does not exist", full.display()),
            ));
        }
        Ok(WorldSpec::File(source(full)))
    }

    fn lens(&self, lens: raw::Lens) -> Result<ShotLens> {
        Ok(match lens {
            raw::Lens::Perspective { fov, shift } => {
                if fov.0 >= 180.0 {
                    return Err(self.err(
                        "Perspective",
                        "fov",
                        format!("a perspective fov must be below 180 degrees, got {}", fov.0),
                    ));
                }
                ShotLens {
                    kind: ProjectionKind::Perspective,
                    options: LensOptions {
                        fov: Some(fov.0),
                        shift: DVec2::new(shift.0, shift.1),
                        ..LensOptions::default()
                    },
                }
            }
            raw::Lens::Fisheye { model, fov } => {
                if !model.accepts_fov(fov.0.to_radians()) {
                    return Err(self.err(
                        "Fisheye",
                        "fov",
                        format!(
                            "a {model:?} fisheye accepts fov up to {} degrees, got {}",
                            model.max_fov().to_degrees(),
                            fov.0
                        ),
                    ));
                }
                ShotLens {
                    kind: ProjectionKind::Fisheye,
                    options: LensOptions {
                        model,
                        fov: Some(fov.0),
                        ..LensOptions::default()
                    },
                }
            }
            raw::Lens::Dome => ShotLens {
                kind: ProjectionKind::Dome,
                options: LensOptions::default(),
            },
            raw::Lens::Omnimax { tilt } => ShotLens {
                kind: ProjectionKind::Omnimax,
                options: LensOptions {
                    tilt: tilt.0,
                    ..LensOptions::default()
                },
            },
        })
    }

    /// The camera keys: at least one, frames increasing, a field of view the lens takes.
    fn keys(&self, raw_keys: &[raw::Key], lens: &ShotLens) -> Result<Vec<Keyframe>> {
        if raw_keys.is_empty() {
            return Err(self.err("keys", "[", "a camera needs at least one key".into()));
        }
        let mut keys: Vec<Keyframe> = Vec::with_capacity(raw_keys.len());
        // The previous key's written angles (yaw and pitch only without look_at).
        let mut written: Option<[Option<f64>; 3]> = None;
        for (i, k) in raw_keys.iter().enumerate() {
            let key_err = |msg: String| {
                let (line, col) = nth_key_place(self.text, i);
                self.at(line, col, format!("key {}: {msg}", i + 1))
            };
            let position = k
                .position
                .map_or(DVec3::ZERO, |(x, y, z)| DVec3::new(x.0, y.0, z.0));
            let roll = k.roll.map_or(0.0, |r| r.0).to_radians();
            let world_from_camera = if let Some((x, y, z)) = k.look_at {
                if k.yaw.is_some() || k.pitch.is_some() {
                    return Err(key_err("give look_at or yaw/pitch, not both".into()));
                }
                let (yaw, pitch) = yaw_pitch_towards(position, DVec3::new(x.0, y.0, z.0))
                    .ok_or_else(|| key_err("look_at equals the position".into()))?;
                world_from_camera_ypr(yaw, pitch, roll)
            } else {
                world_from_camera_ypr(
                    k.yaw.map_or(0.0, |v| v.0).to_radians(),
                    k.pitch.map_or(0.0, |v| v.0).to_radians(),
                    roll,
                )
            };
            if let Some(f) = k.fov {
                let ok = match lens.kind {
                    ProjectionKind::Perspective => f.0 < 180.0,
                    ProjectionKind::Fisheye => lens.options.model.accepts_fov(f.0.to_radians()),
                    _ => false,
                };
                if !ok {
                    return Err(key_err(format!(
                        "fov {} does not suit the {} lens",
                        f.0,
                        lens.kind.name()
                    )));
                }
            }
            let angles = [
                k.look_at.is_none().then(|| k.yaw.map_or(0.0, |v| v.0)),
                k.look_at.is_none().then(|| k.pitch.map_or(0.0, |v| v.0)),
                Some(k.roll.map_or(0.0, |v| v.0)),
            ];
            if let Some(prev) = written {
                if let Some(msg) = short_way_turn(prev, angles) {
                    return Err(key_err(msg));
                }
            }
            written = Some(angles);
            if let Some(prev) = keys.last() {
                if k.frame.0 <= prev.frame {
                    return Err(key_err(format!(
                        "frame {} is not after the previous key's frame {}",
                        k.frame.0, prev.frame
                    )));
                }
            }
            keys.push(Keyframe {
                frame: k.frame.0,
                position,
                world_from_camera,
                fov: k.fov.map(|f| f.0),
            });
        }
        Ok(keys)
    }

    /// The shutter and its swept-region anisotropy, when the shot has one.
    fn shutter(&self, raw: Option<raw::Shutter>) -> Result<(Option<Shutter>, Option<f64>)> {
        let Some(sh) = raw else {
            return Ok((None, None));
        };
        let anisotropy = match sh.max_anisotropy {
            Some(a) if !(1.0..=1e6).contains(&a.0) => {
                return Err(self.err(
                    "max_anisotropy",
                    ":",
                    format!(
                        "shutter max_anisotropy {}: expected a number from 1 to 1e6",
                        a.0
                    ),
                ));
            }
            a => a.map(|a| a.0),
        };
        let shutter = match sh.interval {
            None => Shutter::centred(sh.angle.0, sh.curve),
            Some((o, c)) => {
                if !(c.0 >= o.0 && c.0 - o.0 <= 1.0) {
                    return Err(self.err(
                        "interval",
                        "(",
                        format!(
                            "shutter interval ({}, {}) must open before it closes and last at most one frame",
                            o.0, c.0
                        ),
                    ));
                }
                Shutter {
                    open: o.0,
                    close: c.0,
                    curve: sh.curve,
                }
            }
        };
        Ok((Some(shutter), anisotropy))
    }

    /// The near objects: unique names, shapes of positive size, materials in range, keys
    /// like the camera's (at least one, frames increasing, turns under 180 degrees), positive
    /// scales, model files that exist.
    /// A `Scene` world.
    fn scene(
        &self,
        objects: Vec<raw::Object>,
        sky: raw::World,
        (centre, follow): (Option<(Finite, Finite, Finite)>, Option<String>),
        size: u32,
        every: Option<u32>,
        far_beyond: Option<Finite>,
    ) -> Result<WorldSpec> {
        let at = |field: &str, msg: String| self.err("world", &format!("{field}:"), msg);
        let sky =
            match sky {
                raw::World::Scene { .. } => {
                    return Err(at(
                        "sky",
                        "a scene's sky is a File or a Sky, not a Scene".into(),
                    ))
                }
                raw::World::File { path, .. } if path.contains('{') => {
                    return Err(at(
                        "sky",
                        "a scene's sky is one file, not a sequence (a scene is rendered at its \
                         key frames, not every frame)"
                            .into(),
                    ))
                }
                other => match self.world(other)? {
                    WorldSpec::Sequence(_) => return Err(at(
                        "sky",
                        "a scene's sky is one file, not a sequence (a scene is rendered at its \
                         key frames, not every frame)"
                            .into(),
                    )),
                    sky => sky,
                },
            };
        let centre = match (centre, follow) {
            (Some(c), None) => SceneCentre::Fixed(DVec3::new(c.0 .0, c.1 .0, c.2 .0)),
            (None, Some(name)) => SceneCentre::Follow(name),
            (Some(_), Some(_)) => {
                return Err(at(
                    "follow",
                    "give centre: (x, y, z) or follow: \"object\", not both".into(),
                ))
            }
            (None, None) => {
                return Err(at(
                    "Scene",
                    "a Scene world needs centre: (x, y, z) or follow: \"object\"".into(),
                ))
            }
        };
        super::layout::check_face_size(size as usize, false)
            .map_err(|e| at("size", format!("size {size}: {e}")))?;
        let every = every.unwrap_or(1);
        if every == 0 {
            return Err(at("every", "every must be at least 1".into()));
        }
        let far_beyond = match far_beyond {
            Some(Finite(d)) if d <= 0.0 => {
                return Err(at(
                    "far_beyond",
                    format!("far_beyond must be a positive distance, got {d}"),
                ))
            }
            other => other.map(|d| d.0),
        };
        let start = scene_objects_field(self.text).unwrap_or(0);
        let objects = self.objects_from(objects, start)?;
        Ok(WorldSpec::Scene(Box::new(SceneSpec {
            objects,
            sky,
            sky_place: place_of(self.text, "sky", ":"),
            centre,
            size: size as usize,
            every: every as usize,
            far_beyond,
        })))
    }

    /// The shot's near objects (`objects:` at the top level; `scene` is the byte offset of a
    /// Scene world's own `objects` field).
    fn objects(&self, raw: Vec<raw::Object>, scene: Option<usize>) -> Result<Vec<ObjectSpec>> {
        let start = field_offsets(self.text, "objects")
            .find(|&at| Some(at) != scene)
            .unwrap_or(0);
        self.objects_from(raw, start)
    }

    /// Objects listed after the `objects` field at byte `field`.
    fn objects_from(&self, raw: Vec<raw::Object>, field: usize) -> Result<Vec<ObjectSpec>> {
        let mut out: Vec<ObjectSpec> = Vec::with_capacity(raw.len());
        for (i, o) in raw.into_iter().enumerate() {
            let start = object_start(self.text, field, i);
            let here = |field: &str, msg: String| {
                let (line, col) = place_after(self.text, start, field);
                self.at(line, col, format!("object {:?}: {msg}", o.name))
            };
            if o.name.is_empty() {
                return Err(here("name", "an object needs a non-empty name".into()));
            }
            if out.iter().any(|p| p.name == o.name) {
                return Err(here("name", "another object has this name".into()));
            }
            let shape = match o.shape {
                raw::Shape::Sphere { radius } => {
                    if radius.0 <= 0.0 {
                        return Err(here(
                            "radius",
                            format!("a sphere's radius must be positive, got {}", radius.0),
                        ));
                    }
                    ShapeSpec::Sphere { radius: radius.0 }
                }
                raw::Shape::Plane { size } => {
                    if !(size.0 .0 > 0.0 && size.1 .0 > 0.0) {
                        return Err(here(
                            "size",
                            format!(
                                "a plane's size must be positive, got ({}, {})",
                                size.0 .0, size.1 .0
                            ),
                        ));
                    }
                    ShapeSpec::Plane {
                        size: DVec2::new(size.0 .0, size.1 .0),
                    }
                }
                raw::Shape::Mesh { path } => {
                    let full = self.path.parent().unwrap_or(Path::new(".")).join(&path);
                    let place = place_after(self.text, start, "path");
                    if !full.is_file() {
                        let (line, col) = place;
                        return Err(self.at(
                            line,
                            col,
                            format!(
                                "object {:?}: model file {} does not exist",
                                o.name,
                                full.display()
                            ),
                        ));
                    }
                    ShapeSpec::Mesh { path: full, place }
                }
            };
            let material = match o.material {
                raw::Material::Env {
                    diffuse,
                    specular,
                    roughness,
                    ior,
                } => {
                    // Reflectances: the share of light reflected, so 0 to 1 (beyond, a
                    // bright world times a huge colour is infinity in a float frame).
                    let rgb = |c: (Finite, Finite, Finite), what: &str| {
                        let v = [c.0 .0, c.1 .0, c.2 .0];
                        if v.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                            return Err(here(
                                what,
                                format!(
                                    "{what} ({}, {}, {}) must be from 0 to 1 per channel (a \
                                     reflectance: the share of the light reflected)",
                                    v[0], v[1], v[2]
                                ),
                            ));
                        }
                        Ok(glam::Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32))
                    };
                    if !(0.0..=1.0).contains(&roughness.0) {
                        return Err(here(
                            "roughness",
                            format!("roughness must be from 0 to 1, got {}", roughness.0),
                        ));
                    }
                    if let Some(n) = ior {
                        if !(MIN_IOR..=MAX_IOR).contains(&n.0) {
                            return Err(here(
                                "ior",
                                format!(
                                    "ior (a refractive index) must be from {MIN_IOR} to {MAX_IOR}, got {}",
                                    n.0
                                ),
                            ));
                        }
                    }
                    // With an ior the Fresnel term weights the reflection; `specular` tints it
                    // and is white unless given.
                    let one = (Finite(1.0), Finite(1.0), Finite(1.0));
                    let zero = (Finite(0.0), Finite(0.0), Finite(0.0));
                    let specular = specular.unwrap_or(if ior.is_some() { one } else { zero });
                    Material::Env {
                        diffuse: rgb(diffuse, "diffuse")?,
                        specular: rgb(specular, "specular")?,
                        roughness: roughness.0,
                        ior: ior.map(|n| n.0),
                    }
                }
                raw::Material::Chrome { table, highlights } => {
                    let table = match table {
                        None => ChromeTable::preset(),
                        Some(t) => {
                            if let Some((i, (_, c))) = t.iter().enumerate().find(|(_, (_, c))| {
                                [c.0 .0, c.1 .0, c.2 .0].iter().any(|&x| x > MAX_RADIANCE)
                            }) {
                                return Err(here(
                                    "table",
                                    format!(
                                        "chrome table: entry {i}: colour ({}, {}, {}) is over \
                                         {MAX_RADIANCE:e}, the brightest radiance a shot may give",
                                        c.0 .0, c.1 .0, c.2 .0
                                    ),
                                ));
                            }
                            let entries: Vec<(f64, glam::Vec3)> = t
                                .iter()
                                .map(|(e, c)| {
                                    (e.0, glam::DVec3::new(c.0 .0, c.1 .0, c.2 .0).as_vec3())
                                })
                                .collect();
                            ChromeTable::new(&entries)
                                .map_err(|why| here("table", format!("chrome table: {why}")))?
                        }
                    };
                    Material::Chrome {
                        table: std::sync::Arc::new(table),
                        highlights,
                    }
                }
                raw::Material::Glass { ior, tint, mode } => {
                    if !(MIN_IOR..=MAX_IOR).contains(&ior.0) {
                        return Err(here(
                            "ior",
                            format!(
                                "ior (a refractive index) must be from {MIN_IOR} to {MAX_IOR}, got {}",
                                ior.0
                            ),
                        ));
                    }
                    let tint = match tint {
                        None => glam::Vec3::ONE,
                        Some((r, g, b)) => {
                            let v = [r.0, g.0, b.0];
                            if v.iter().any(|&x| !(0.0..=1.0).contains(&x)) {
                                return Err(here(
                                    "tint",
                                    format!(
                                        "tint ({}, {}, {}) must be from 0 to 1 per channel (the share of light glass lets through)",
                                        v[0], v[1], v[2]
                                    ),
                                ));
                            }
                            glam::DVec3::from_array(v).as_vec3()
                        }
                    };
                    Material::Glass {
                        ior: ior.0,
                        tint,
                        mode,
                    }
                }
            };
            let keys = self.object_keys(&o.name, start, &o.keys)?;
            out.push(ObjectSpec {
                name: o.name,
                shape,
                material,
                keys,
            });
        }
        Ok(out)
    }

    fn lights(&self, raw: Vec<raw::Light>) -> Result<Vec<Light>> {
        let mut out = Vec::with_capacity(raw.len());
        for (i, l) in raw.into_iter().enumerate() {
            let start = nth_light_start(self.text, i);
            let here = |field: &str, msg: String| {
                let (line, col) = place_after(self.text, start, field);
                self.at(line, col, format!("light {}: {msg}", i + 1))
            };
            let colour = |c: Option<(Finite, Finite, Finite)>| match c {
                None => Ok(glam::Vec3::ONE),
                Some((r, g, b)) => {
                    let v = [r.0, g.0, b.0];
                    if v.iter().any(|&x| !(0.0..=MAX_RADIANCE).contains(&x)) {
                        return Err(here(
                            "colour",
                            format!(
                                "colour ({}, {}, {}) must be from 0 to {MAX_RADIANCE:e} per channel",
                                v[0], v[1], v[2]
                            ),
                        ));
                    }
                    Ok(glam::DVec3::from_array(v).as_vec3())
                }
            };
            let intensity = |w: Finite| {
                if !(0.0..=MAX_RADIANCE).contains(&w.0) {
                    return Err(here(
                        "intensity",
                        format!("intensity must be from 0 to {MAX_RADIANCE:e}, got {}", w.0),
                    ));
                }
                Ok(w.0)
            };
            out.push(match l {
                raw::Light::Point {
                    position,
                    colour: c,
                    intensity: w,
                } => Light::Point {
                    position: DVec3::new(position.0 .0, position.1 .0, position.2 .0),
                    colour: colour(c)?,
                    intensity: intensity(w)?,
                },
                raw::Light::Directional {
                    direction,
                    colour: c,
                    intensity: w,
                } => {
                    let d = DVec3::new(direction.0 .0, direction.1 .0, direction.2 .0);
                    let unit = d.normalize_or_zero();
                    if unit == DVec3::ZERO || !unit.is_finite() {
                        return Err(here(
                            "direction",
                            "a directional light's direction must not be zero".into(),
                        ));
                    }
                    Light::Directional {
                        direction: unit,
                        colour: colour(c)?,
                        intensity: intensity(w)?,
                    }
                }
            });
        }
        Ok(out)
    }

    fn object_keys(
        &self,
        name: &str,
        start: usize,
        raw: &[raw::ObjectKey],
    ) -> Result<Vec<ObjectKey>> {
        let keys_at = field_offsets(self.text, "keys")
            .find(|&k| k > start)
            .unwrap_or(start);
        if raw.is_empty() {
            let (line, col) = line_col(self.text, keys_at);
            return Err(self.at(line, col, format!("object {name:?} needs at least one key")));
        }
        let mut keys: Vec<ObjectKey> = Vec::with_capacity(raw.len());
        let mut written: Option<[Option<f64>; 3]> = None;
        for (i, k) in raw.iter().enumerate() {
            let key_err = |msg: String| {
                let at = field_offsets(self.text, "frame")
                    .filter(|&f| f > keys_at)
                    .nth(i)
                    .unwrap_or(keys_at);
                let (line, col) = line_col(self.text, at);
                self.at(line, col, format!("object {name:?}, key {}: {msg}", i + 1))
            };
            let deg = |v: Option<Finite>| v.map_or(0.0, |v| v.0);
            let angles = [Some(deg(k.yaw)), Some(deg(k.pitch)), Some(deg(k.roll))];
            if let Some(prev) = written {
                if let Some(msg) = short_way_turn(prev, angles) {
                    return Err(key_err(msg));
                }
            }
            written = Some(angles);
            if let Some(prev) = keys.last() {
                if k.frame.0 <= prev.frame {
                    return Err(key_err(format!(
                        "frame {} is not after the previous key's frame {}",
                        k.frame.0, prev.frame
                    )));
                }
            }
            let scale = match &k.scale {
                None => DVec3::ONE,
                Some(raw::Scale::Uniform(s)) => DVec3::splat(s.0),
                Some(raw::Scale::Axes((x, y, z))) => DVec3::new(x.0, y.0, z.0),
            };
            if scale.min_element() <= 0.0 {
                return Err(key_err(format!(
                    "scale must be positive on every axis, got ({}, {}, {})",
                    scale.x, scale.y, scale.z
                )));
            }
            keys.push(ObjectKey {
                frame: k.frame.0,
                position: k
                    .position
                    .map_or(DVec3::ZERO, |(x, y, z)| DVec3::new(x.0, y.0, z.0)),
                rotation: world_from_camera_ypr(
                    deg(k.yaw).to_radians(),
                    deg(k.pitch).to_radians(),
                    deg(k.roll).to_radians(),
                ),
                scale,
            });
        }
        Ok(keys)
    }

    fn preview(&self, raw: Option<raw::Preview>, many: bool) -> Result<Option<(String, Display)>> {
        let Some(p) = raw else {
            return Ok(None);
        };
        check_pattern(&p.output, many, true).map_err(|m| self.err("preview", "\"", m))?;
        Ok(Some((
            p.output,
            Display {
                tonemap: p.tonemap,
                exposure: p.exposure.0 as f32,
            },
        )))
    }
}

/// Byte offset of the `i`-th object's `name` field (each object has exactly one), or of the
/// `objects` field when it cannot be found.
fn object_start(text: &str, start: usize, i: usize) -> usize {
    field_offsets(text, "name")
        .filter(|&at| at > start)
        .nth(i)
        .unwrap_or(start)
}

/// The byte offset of a `Scene` world's `objects` field: the first after the `Scene(` that
/// follows the `world` field.
fn scene_objects_field(text: &str) -> Option<usize> {
    let world = field_offsets(text, "world").next()?;
    let scene = world + text[world..].find("Scene")?;
    field_offsets(text, "objects").find(|&at| at > scene)
}

/// The place of the first `field` after byte `start`, or of `start` itself.
/// The byte offset of the `i`-th light's variant name after the `lights` field (the field
/// itself when it is not found).
fn nth_light_start(text: &str, i: usize) -> usize {
    let start = field_offsets(text, "lights").next().unwrap_or(0);
    let rest = &text[start..];
    let mut found = (0..rest.len())
        .filter(|&k| {
            let r = &rest[k..];
            let boundary = k == 0 || !rest.as_bytes()[k - 1].is_ascii_alphanumeric();
            boundary && (r.starts_with("Point") || r.starts_with("Directional"))
        })
        .map(|k| start + k);
    found.nth(i).unwrap_or(start)
}

fn place_after(text: &str, start: usize, field: &str) -> (usize, usize) {
    let at = field_offsets(text, field)
        .find(|&at| at >= start)
        .unwrap_or(start);
    line_col(text, at)
}

/// Place of the `i`-th `frame:` field in the text, for key errors.
fn nth_key_place(text: &str, i: usize) -> (usize, usize) {
    let camera = field_offsets(text, "camera").next().unwrap_or(0);
    let start = field_offsets(text, "keys")
        .find(|&k| k > camera)
        .unwrap_or(0);
    match field_offsets(text, "frame").filter(|&at| at > start).nth(i) {
        Some(at) => line_col(text, at),
        None => line_col(text, start),
    }
}

/// Checks an output pattern: a known image extension (PNG only for previews) and a frame
/// placeholder when there is more than one frame.
fn check_pattern(p: &str, many: bool, preview: bool) -> std::result::Result<(), String> {
    let fmt = Format::of_path(Path::new(p))
        .map_err(|_| format!("output pattern {p:?} must end in .exr, .hdr or .png"))?;
    if preview && !matches!(fmt, Format::Png | Format::Jpeg) {
        return Err(format!("preview pattern {p:?} must end in .png or .jpg"));
    }
    if fmt == Format::Jpeg && !preview {
        return Err(format!(
            "output pattern {p:?}: JPEG is for previews; use .exr"
        ));
    }
    if many && !p.contains("{frame") {
        return Err(format!(
            "output pattern {p:?} has no {{frame}} or {{frame:04}}, so frames would overwrite each other"
        ));
    }
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        let end = rest[i..]
            .find('}')
            .ok_or_else(|| format!("output pattern {p:?} has an unclosed '{{'"))?;
        let tok = &rest[i + 1..i + end];
        let ok = tok == "shot"
            || tok == "frame"
            || tok.strip_prefix("frame:").is_some_and(|w| {
                !w.is_empty() && w.len() <= 2 && w.chars().all(|c| c.is_ascii_digit())
            });
        if !ok {
            return Err(format!(
                "output pattern {p:?}: unknown placeholder {{{tok}}} (expected {{shot}}, {{frame}} or {{frame:04}})"
            ));
        }
        rest = &rest[i + end + 1..];
    }
    Ok(())
}

/// Expands `{shot}`, `{frame}` and `{frame:0N}` in a checked pattern.
pub fn expand_pattern(p: &str, shot: &str, frame: i64) -> String {
    let mut out = String::new();
    let mut rest = p;
    while let Some(i) = rest.find('{') {
        out.push_str(&rest[..i]);
        let end = rest[i..].find('}').map_or(rest.len() - i, |e| e);
        let tok = &rest[i + 1..i + end];
        if tok == "shot" {
            out.push_str(shot);
        } else if tok == "frame" {
            out.push_str(&frame.to_string());
        } else if let Some(w) = tok.strip_prefix("frame:") {
            let width: usize = w.parse().unwrap_or(0);
            out.push_str(&format!("{frame:0width$}"));
        }
        rest = &rest[(i + end + 1).min(rest.len())..];
    }
    out.push_str(rest);
    out
}
/// Why a turn between two keys' written angles (yaw, pitch, roll in degrees; `None` where a
/// key looks at a point) cannot be rendered as written: rotations between keys take the
/// shorter way, so a change of 180 degrees or more in one angle would turn the other way
/// (yaw 0 to -200 would pan +160). `None` when every change is less than 180 degrees.
fn short_way_turn(prev: [Option<f64>; 3], next: [Option<f64>; 3]) -> Option<String> {
    for (name, (a, b)) in ["yaw", "pitch", "roll"]
        .iter()
        .zip(prev.into_iter().zip(next))
    {
        let (Some(a), Some(b)) = (a, b) else {
            continue;
        };
        let change = b - a;
        if change.abs() >= 180.0 {
            let short = (change + 180.0).rem_euclid(360.0) - 180.0;
            return Some(format!(
                "{name} goes from {a} to {b} degrees since the previous key, a turn of {} \
                 degrees; a rotation between two keys takes the shorter way ({short:+} \
                 degrees), so keys must be less than 180 degrees apart: add a key between \
                 them (at {name} {})",
                change.abs(),
                a + change / 2.0
            ));
        }
    }
    None
}
