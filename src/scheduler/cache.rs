//! The on-disk cache of worlds rendered from models, under the output folder
//! (`.worldproj-cache/`), so that a re-run, a `--skip-existing` resume, or a second process
//! rendering another frame range reads a key frame's world instead of rendering it again.
//!
//! An entry is named by a hash of everything its texels depend on ([`CacheKey`], made by
//! [`super::keys`]): the
//! program's version, the sky (its file's bytes), the cube's size, the lights, and each of
//! the scene's objects as it stands at that frame (its model file's bytes, its material, its
//! placement), and where the world is seen from. Changing an input changes the key of
//! exactly the entries it reaches: moving an object's key changes the entries of the frames
//! where it stands elsewhere. Entries are written whole under a temporary name and renamed
//! ([`crate::io::atomic`]), carry their key in their stamp, and are read back only when the
//! stamp and the size agree, so a half-written or foreign file is never served: it is made
//! again and replaced. Stored as 32-bit float EXR, a world read back is the world made,
//! bit for bit.

use std::path::{Path, PathBuf};

use crate::error::Result;
use crate::io::image_file::{
    read_exr_header, read_image, write_image_tagged, Display, ExrCompression, ExrEncoding, Stamp,
    Tags,
};
use crate::io::layout::{pack, unpack, CubeLayout, FaceConvention};
use crate::world::cubemap::CubeMap;

/// The cache folder's name under the output folder.
pub const CACHE_FOLDER: &str = ".worldproj-cache";

/// The stamp's shot name on every entry.
const ENTRY_SHOT: &str = "worldproj-cache";

/// The name of an entry: a hash of its inputs, 32 hex digits
/// ([`super::keys::BakeKey::key`]).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey(pub String);

/// The cache under one output folder.
#[derive(Clone, Debug)]
pub struct Cache {
    dir: PathBuf,
}

impl Cache {
    /// The cache of frames written into `output_folder`.
    pub fn under(output_folder: &Path) -> Cache {
        Cache {
            dir: output_folder.join(CACHE_FOLDER),
        }
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The entry's file.
    pub fn path(&self, key: &CacheKey) -> PathBuf {
        self.dir.join(format!("world-{}.exr", key.0))
    }

    /// The world stored under `key`, if an entry is there, whole, with `key` in its stamp
    /// and `size` texels a face edge.
    pub fn get(&self, key: &CacheKey, size: usize) -> Option<CubeMap> {
        let path = self.path(key);
        if !path.is_file() {
            return None;
        }
        let header = read_exr_header(&path).ok()?;
        let stamp = header.stamp?;
        if stamp.shot != ENTRY_SHOT || stamp.settings != key.0 {
            return None;
        }
        let img = read_image(&path).ok()?;
        let cube = unpack(&img, CubeLayout::C6x1, FaceConvention::Natural).ok()?;
        (cube.size == size && !cube.half).then_some(cube)
    }

    /// Stores `cube` under `key` (atomically: readers see the whole entry or none).
    pub fn put(&self, key: &CacheKey, cube: &CubeMap) -> Result<()> {
        std::fs::create_dir_all(&self.dir).map_err(|e| crate::error::Error::io(&self.dir, e))?;
        let img = pack(cube, CubeLayout::C6x1, FaceConvention::Natural)?;
        let tags = Tags {
            stamp: Some(Stamp {
                shot: ENTRY_SHOT.into(),
                frame: 0,
                settings: key.0.clone(),
            }),
            // 32-bit float: a world read back is the world made, bit for bit.
            encoding: ExrEncoding {
                compression: ExrCompression::Zip,
                half: false,
            },
            ..Tags::default()
        };
        write_image_tagged(&self.path(key), &img, &Display::default(), &tags)
    }

    /// The entries there are (file names).
    pub fn entries(&self) -> Vec<String> {
        let mut out: Vec<String> = std::fs::read_dir(&self.dir)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with("world-") && n.ends_with(".exr"))
            .collect();
        out.sort();
        out
    }
}
