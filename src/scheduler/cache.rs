//! The on-disk cache of worlds rendered from models, under the output folder
//! (`.worldproj-cache/`), so that a re-run, a `--skip-existing` resume, or a second process
//! rendering another frame range reads a key frame's world instead of rendering it again.
//!
//! An entry is named by a hash of everything its texels depend on ([`CacheKey`]): the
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

/// A hash of an entry's inputs, written as they are hashed (text), 32 hex digits.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct CacheKey(pub String);

impl CacheKey {
    /// The key of `text`, the entry's inputs written out: two FNV-1a hashes of 64 bits with
    /// different offsets.
    pub fn of(text: &str) -> CacheKey {
        let b = text.as_bytes();
        CacheKey(format!(
            "{:016x}{:016x}",
            fnv1a(FNV_OFFSET, b),
            fnv1a(0x6c62_272e_07bb_0142, b)
        ))
    }
}

/// FNV-1a's 64-bit offset basis.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// 64-bit FNV-1a of `bytes`, continuing from `h`.
fn fnv1a(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A hash of a file's bytes (16 hex digits), or of the files of a folder, for cache keys.
pub fn file_hash(path: &Path) -> Result<String> {
    let mut h = FNV_OFFSET;
    let mut add = |bytes: &[u8]| h = fnv1a(h, bytes);
    if path.is_dir() {
        let mut names: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|e| crate::error::Error::io(path, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        names.sort();
        for p in names {
            add(p.file_name().unwrap_or_default().as_encoded_bytes());
            add(&std::fs::read(&p).map_err(|e| crate::error::Error::io(&p, e))?);
        }
    } else {
        add(&std::fs::read(path).map_err(|e| crate::error::Error::io(path, e))?);
    }
    Ok(format!("{h:016x}"))
}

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
