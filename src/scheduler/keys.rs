//! Keys that mean what they say: the settings fingerprint a frame is stamped with and the
//! names of the cache's entries, each the SHA-256 of a *key struct*'s canonical form.
//!
//! A key struct lists exactly the inputs a result depends on, as data: the validated shot's
//! values (never the text of the file, so the order of its fields, its comments and its
//! spelling of numbers do not count), files by what they are (the fingerprint) or by their
//! bytes (the cache), never by how a path is spelled, and nothing that does not change
//! pixels (frame range, output names, the shot file's place, where a value stood in it).
//! Its canonical form is its JSON as serde_json writes it: fields in declaration order,
//! numbers in their shortest round-trip form, so equal values give equal bytes on every
//! machine. Each key starts with a tag naming what it keys and the form's version, so two
//! kinds of key never collide and a change to a key struct is a new version, not a silent
//! change of every key.

use std::io::Write;
use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Serialize;
use sha2::{Digest, Sha256};

use super::cache::CacheKey;
use crate::error::{Error, Result};
use crate::filter::{Filter, FilterOptions};
use crate::io::image_file::{Display, ExrCompression, ExrEncoding};
use crate::io::shot::{DiffuseKeys, ObjectSpec, ShapeSpec, Shot, ShotLens, WorldSpec};
use crate::io::spec::WorldSource;
use crate::math::geom::FaceSet;
use crate::pipeline::camera::{Keyframe, RotationInterp};
use crate::pipeline::motion::Shutter;
use crate::scene::Placement;
use crate::shading::{Light, LightPaths, Material};

/// SHA-256 of `tag` and `value`'s canonical form.
fn digest<T: Serialize>(tag: &str, value: &T) -> [u8; 32] {
    /// Feeds what serde_json writes straight into the hash.
    struct Hashing(Sha256);
    impl Write for Hashing {
        fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
            self.0.update(bytes);
            Ok(bytes.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let mut h = Hashing(Sha256::new());
    h.0.update(tag.as_bytes());
    h.0.update([0]);
    serde_json::to_writer(&mut h, value).expect("key structs hold no maps with non-string keys");
    h.0.finalize().into()
}

/// The first `digits` hex digits of `bytes`.
fn hex(bytes: &[u8], digits: usize) -> String {
    bytes
        .iter()
        .flat_map(|b| [b >> 4, b & 15])
        .take(digits)
        .map(|d| char::from_digit(d as u32, 16).expect("a nibble"))
        .collect()
}

/// What decides a frame's pixels: the shot's settings as keys see them (files by their
/// identity, see [`Shot::resolve_file_identities`]) and whether motion blur is on.
#[derive(Serialize)]
struct Settings<'a> {
    world: &'a WorldSpec,
    lens: &'a ShotLens,
    keys: &'a [Keyframe],
    rotation: RotationInterp,
    width: usize,
    height: usize,
    /// How a preview is tone-mapped (its file name does not count).
    preview: Option<Display>,
    filter: Filter,
    bake_size: Option<usize>,
    shutter: Option<Shutter>,
    swept_anisotropy: Option<f64>,
    exr: ExrEncoding,
    objects: &'a [ObjectSpec],
    lights: &'a [Light],
    diffuse: Option<DiffuseKeys>,
    light_paths: LightPaths,
    motion_blur: bool,
}

/// The settings fingerprint (16 hex digits) of every frame of `shot`: a function of
/// everything that decides a frame's pixels (the world, lens, camera, resolution, filter,
/// bake, shutter, objects, lights, diffuse keys, light paths, preview tone map, and whether motion blur
/// is on), not of the shot's name, where its file lies, its frame range or its output
/// names. Written into every EXR frame, so that `--skip-existing` knows a frame of this shot
/// from one of another. Files count by what they are: the same shot run from another
/// folder, through a relative or an absolute path, or by a farm's worker, has the same
/// fingerprint; a world file edited in place keeps it (the shot names the file, not its
/// contents).
pub fn settings_fingerprint(shot: &Shot, motion_blur: bool) -> String {
    let mut s = shot.clone();
    s.resolve_file_identities();
    // The compression changes the file, not its pixels (DWAA aside, which is lossy).
    if s.exr.compression != ExrCompression::Dwaa {
        s.exr.compression = ExrCompression::Zip;
    }
    let settings = Settings {
        world: &s.world,
        lens: &s.lens,
        keys: &s.keys,
        rotation: s.rotation,
        width: s.width,
        height: s.height,
        preview: s.preview.as_ref().map(|(_, display)| *display),
        filter: s.filter,
        bake_size: s.bake_size,
        shutter: s.shutter,
        swept_anisotropy: s.swept_anisotropy,
        exr: s.exr,
        objects: &s.objects,
        lights: &s.lights,
        diffuse: s.diffuse,
        light_paths: s.light_paths,
        motion_blur,
    };
    // v3: light paths between objects (step 12) change the pixels of every frame before.
    hex(&digest("worldproj settings v3", &settings), 16)
}

/// A file by its bytes (32 hex digits of SHA-256), or a folder by the names and bytes of
/// its files (in order of their names).
pub fn file_hash(path: &Path) -> Result<String> {
    let mut h = Sha256::new();
    if path.is_dir() {
        let mut names: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|e| Error::io(path, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            let name = p.file_name().unwrap_or_default().as_encoded_bytes();
            h.update((name.len() as u64).to_le_bytes());
            h.update(name);
            let bytes = std::fs::read(&p).map_err(|e| Error::io(&p, e))?;
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(bytes);
        }
    } else {
        h.update(std::fs::read(path).map_err(|e| Error::io(path, e))?);
    }
    Ok(hex(&h.finalize(), 32))
}

/// A world file by its bytes, or a six-file cube by each of its faces' files.
pub fn source_hash(path: &Path) -> Result<String> {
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

/// What a scene world's sky is, for its bakes' keys.
#[derive(Clone, Debug, Serialize)]
pub enum SkyInput {
    /// A file: how it is read (projection, layout, rotation...; its path cleared) and its
    /// bytes.
    File { how: WorldSource, bytes: String },
    /// Anything else (a procedural sky), by its values.
    Other(WorldSpec),
}

impl SkyInput {
    pub fn of(sky: &WorldSpec) -> Result<SkyInput> {
        Ok(match sky {
            WorldSpec::File(src) => SkyInput::File {
                how: WorldSource {
                    path: PathBuf::new(),
                    ..src.clone()
                },
                bytes: source_hash(&src.path)?,
            },
            other => SkyInput::Other(other.clone()),
        })
    }
}

/// What a scene object's shape is, for its bakes' keys: a model by its file's bytes, any
/// other shape by its values.
#[derive(Clone, Debug, Serialize)]
pub enum ShapeInput {
    Model { bytes: String },
    Shape(ShapeSpec),
}

impl ShapeInput {
    pub fn of(shape: &ShapeSpec) -> Result<ShapeInput> {
        Ok(match shape {
            ShapeSpec::Mesh { path, .. } => ShapeInput::Model {
                bytes: file_hash(path)?,
            },
            shape => ShapeInput::Shape(shape.clone()),
        })
    }
}

/// What every bake of one scene shares.
#[derive(Clone, Debug, Serialize)]
pub struct SceneInputs {
    pub size: usize,
    pub bake_size: Option<usize>,
    pub lights: Vec<Light>,
    /// How the scene's objects see and shadow each other.
    pub light_paths: LightPaths,
    pub filter: FilterOptions,
    pub sky: SkyInput,
    /// The scene's objects' shapes, in the scene's order.
    pub shapes: Vec<ShapeInput>,
}

/// One object of a bake as it stands at the bake's time.
#[derive(Serialize)]
pub struct BakeObject<'a> {
    pub shape: &'a ShapeInput,
    pub material: &'a Material,
    pub placement: Placement,
}

/// A bake of a scene world: the scene's shared inputs, which level, which faces, where it is
/// seen from, and its objects as they stand (an object's name does not count).
#[derive(Serialize)]
pub struct BakeKey<'a> {
    pub program: &'static str,
    pub scene: &'a SceneInputs,
    pub level: &'static str,
    pub faces: FaceSet,
    pub centre: DVec3,
    pub objects: Vec<BakeObject<'a>>,
}

impl BakeKey<'_> {
    /// The cache key (32 hex digits).
    pub fn key(&self) -> CacheKey {
        CacheKey(hex(&digest("worldproj scene bake v3", self), 32))
    }
}

/// The program's version, which every bake key carries (a new version may bake otherwise).
pub const PROGRAM: &str = concat!("worldproj ", env!("CARGO_PKG_VERSION"));

#[cfg(test)]
mod tests {
    use super::*;

    /// A shot in `folder` (next to the repository's `shots/`, so its relative paths reach the
    /// shipped assets), its text given.
    fn shot(text: &str) -> Shot {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("shots/key_test.ron");
        Shot::parse(&path, text).unwrap_or_else(|e| panic!("{e}\n{text}"))
    }

    const BASE: &str = r#"Shot(
        name: "keys",
        world: File(path: "../assets/hdri/courtyard.exr", projection: equirect),
        camera: (
            lens: Perspective(fov: 60),
            keys: [(frame: 1, position: (0, 0, 0), yaw: 10), (frame: 9, position: (1, 0, 0), yaw: -10)],
        ),
        resolution: (64, 36),
        frames: (1, 9),
        output: "out/{shot}.{frame:04}.exr",
        shutter: (angle: 180),
        objects: [(
            name: "ball",
            shape: Sphere(radius: 0.5),
            material: Env(diffuse: (0.5, 0.5, 0.5)),
            keys: [(frame: 1, position: (0, 0, -3))],
        )],
    )"#;

    /// Every input that changes a frame's pixels changes the fingerprint, each to a value of
    /// its own.
    #[test]
    fn every_input_that_changes_pixels_changes_the_fingerprint() {
        let base = settings_fingerprint(&shot(BASE), true);
        let changes = [
            ("fov: 60", "fov: 61"),
            ("resolution: (64, 36)", "resolution: (64, 37)"),
            ("yaw: 10", "yaw: 11"),
            ("position: (1, 0, 0)", "position: (1, 0, 0.001)"),
            ("angle: 180", "angle: 90"),
            ("radius: 0.5", "radius: 0.6"),
            ("diffuse: (0.5, 0.5, 0.5)", "diffuse: (0.5, 0.5, 0.4)"),
            ("position: (0, 0, -3)", "position: (0, 0, -4)"),
            ("courtyard.exr", "sunset.exr"),
            ("frames: (1, 9),", "frames: (1, 9), filter: bilinear,"),
            ("frames: (1, 9),", "frames: (1, 9), bake_size: 128,"),
            ("frames: (1, 9),", "frames: (1, 9), exr: (half: false),"),
            ("frames: (1, 9),", "frames: (1, 9), diffuse: (every: 4),"),
            (
                "frames: (1, 9),",
                "frames: (1, 9), lights: [Directional(direction: (0, -1, 0), intensity: 1)],",
            ),
        ];
        let mut seen = vec![base.clone()];
        for (from, to) in changes {
            assert!(BASE.contains(from), "{from}");
            let f = settings_fingerprint(&shot(&BASE.replacen(from, to, 1)), true);
            assert!(
                !seen.contains(&f),
                "{from} -> {to} left the fingerprint {f}"
            );
            seen.push(f);
        }
        assert_ne!(
            settings_fingerprint(&shot(BASE), false),
            base,
            "motion blur off"
        );
    }

    /// What does not change pixels does not change the fingerprint: the shot's name, its
    /// frame range, output names, the order of its fields, comments, how a number or a path
    /// is spelled, and the file's own place.
    #[test]
    fn nothing_else_changes_the_fingerprint() {
        let base = settings_fingerprint(&shot(BASE), true);
        let same = [
            ("name: \"keys\"", "name: \"other\""),
            ("frames: (1, 9)", "frames: (3, 7)"),
            ("out/{shot}.{frame:04}.exr", "elsewhere/{frame:06}.exr"),
            (
                "frames: (1, 9),",
                "frames: (1, 9), exr: (compression: piz),",
            ),
            ("Shot(", "// a comment\nShot(\n"),
            ("fov: 60", "fov: 60.0"),
            ("radius: 0.5", "radius: 5e-1"),
            (
                "../assets/hdri/courtyard.exr",
                "../shots/../assets/./hdri/courtyard.exr",
            ),
            // Fields in another order.
            (
                "resolution: (64, 36),\n        frames: (1, 9),",
                "frames: (1, 9),\n        resolution: (64, 36),",
            ),
        ];
        for (from, to) in same {
            assert!(BASE.contains(from), "{from}");
            let text = BASE.replacen(from, to, 1);
            assert_eq!(
                settings_fingerprint(&shot(&text), true),
                base,
                "{from} -> {to}"
            );
        }
        // The same shot file in another folder, its paths reaching the same files.
        let elsewhere = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/key_test.ron");
        let text = BASE.replace("../assets/", "");
        let moved = Shot::parse(&elsewhere, &text).unwrap();
        assert_eq!(settings_fingerprint(&moved, true), base, "another folder");
    }

    #[test]
    fn hex_digits_are_the_bytes_high_nibble_first() {
        assert_eq!(hex(&[0xab, 0x01, 0xff], 6), "ab01ff");
        assert_eq!(hex(&[0xab, 0x01, 0xff], 3), "ab0");
    }

    /// SHA-256 of "abc" (FIPS 180-2, appendix B.1): the hash is the standard one.
    #[test]
    fn sha256_is_the_standard_one() {
        let mut h = Sha256::new();
        h.update(b"abc");
        assert_eq!(
            hex(&h.finalize(), 64),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    /// The tag separates kinds of key: the same value under two tags gives two digests.
    #[test]
    fn tags_separate_kinds_of_key() {
        assert_ne!(digest("a", &1u32), digest("b", &1u32));
        assert_eq!(digest("a", &1u32), digest("a", &1u32));
    }
}
