//! Prepared worlds: a cube's mip pyramid stored as six tiled, mip-mapped OpenEXR files
//! (`NAME_px.exr` ...), written by `worldproj prepare` and read back face by face and level by
//! level. A shot then loads only the faces its camera path can see and only the levels its
//! footprints can use: the chunks of other levels are never decompressed.

use std::path::{Path, PathBuf};

use glam::Vec3;

use super::atomic::FileSet;
use super::layout::six_paths;
use crate::error::{Error, Result};
use crate::math::geom::{CubeFace, FaceSet};
use crate::pipeline::plan::TileKey;
use crate::world::cubemap::{face_dims, CubeMap};
use crate::world::image::{check_size, Image};
use crate::world::mip::{level_sizes, MipCube};

/// Tile edge of prepared files.
pub const TILE: usize = 64;

/// Writes the pyramid as tiled, mip-mapped EXR files, one per built face; all or nothing.
pub fn write_prepared(mip: &MipCube, base: &Path) -> Result<Vec<PathBuf>> {
    use exr::image::{AnyChannel, AnyChannels, Encoding, FlatSamples, Layer, Levels};
    use exr::math::{RoundingMode, Vec2};
    use exr::meta::attribute::LineOrder;
    use exr::meta::header::LayerAttributes;
    use exr::prelude::{Blocks, Compression, SmallVec, WritableImage};
    let paths: Vec<(CubeFace, PathBuf)> = six_paths(base)
        .into_iter()
        .filter(|(f, _)| mip.faces.contains(*f) && mip.base().face(*f).width > 0)
        .collect();
    let mut set = FileSet::new();
    for (face, path) in &paths {
        let levels: Vec<&Image> = mip.levels.iter().map(|l| l.face(*face)).collect();
        let channel = |name: &str, c: usize| {
            let data = levels
                .iter()
                .map(|img| FlatSamples::F32(img.pixels.iter().map(|p| p[c]).collect()))
                .collect();
            AnyChannel::new(
                name,
                Levels::Mip {
                    rounding_mode: RoundingMode::Up,
                    level_data: data,
                },
            )
        };
        let channels = AnyChannels::sort(SmallVec::from_vec(vec![
            channel("R", 0),
            channel("G", 1),
            channel("B", 2),
        ]));
        let encoding = Encoding {
            compression: Compression::ZIP16,
            blocks: Blocks::Tiles(Vec2(TILE, TILE)),
            line_order: LineOrder::Unspecified,
        };
        let size = (levels[0].width, levels[0].height);
        let layer = Layer::new(size, LayerAttributes::default(), encoding, channels);
        let tmp = set.temp_for(path);
        exr::image::Image::from_layer(layer)
            .write()
            .to_file(&tmp)
            .map_err(|e| Error::encode(path, format!("cannot write prepared EXR: {e}")))?;
    }
    set.commit()
}

/// The first face file of a prepared six-file cube at `base` (one with mip levels), or `None`
/// when the cube is not prepared.
pub fn prepared_face(base: &Path) -> Option<PathBuf> {
    let (_, px) = six_paths(base).into_iter().find(|(_, p)| p.exists())?;
    let mipmapped = exr::meta::MetaData::read_from_file(&px, false).is_ok_and(|m| {
        m.headers.first().is_some_and(|h| {
            matches!(h.blocks, exr::meta::BlockDescription::Tiles(t) if t.level_mode == exr::meta::attribute::LevelMode::MipMap)
        })
    });
    mipmapped.then_some(px)
}

/// What was read from a prepared world.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadStats {
    /// Chunks (tiles of one level) decompressed, and those skipped.
    pub chunks_read: usize,
    pub chunks_skipped: usize,
    /// Texels decompressed (over all levels read).
    pub texels_read: usize,
}

/// Reads the faces in `faces` and the levels from `first_level` down to 1 x 1. The returned
/// pyramid's level 0 is file level `first_level`. Faces not read stay black.
pub fn read_prepared(
    base: &Path,
    faces: FaceSet,
    first_level: usize,
) -> Result<(MipCube, ReadStats)> {
    read_prepared_tiles(base, faces, first_level, &|_| true)
}

/// Like [`read_prepared`], decompressing only the tiles `keep` accepts (file levels, tile
/// indices); texels of tiles left out stay black.
pub fn read_prepared_tiles(
    base: &Path,
    faces: FaceSet,
    first_level: usize,
    keep: &dyn Fn(TileKey) -> bool,
) -> Result<(MipCube, ReadStats)> {
    use exr::block::reader::ChunksReader;
    let paths = six_paths(base);
    let ny_missing = !paths[CubeFace::NegY.index()].1.exists();
    let first_path = paths
        .iter()
        .find(|(_, p)| p.exists())
        .map(|(_, p)| p.clone())
        .ok_or_else(|| {
            Error::io(
                base,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no face files"),
            )
        })?;
    let meta = exr::meta::MetaData::read_from_file(&first_path, false)
        .map_err(|e| Error::decode(&first_path, format!("not a readable OpenEXR file: {e}")))?;
    let size0 = meta.headers[0].layer_size;
    let n0 = size0.width();
    check_size(&first_path.display().to_string(), n0 as u64, n0 as u64)?;
    let half = ny_missing && size0.height() * 2 == n0 + n0 % 2;
    let sizes = level_sizes(n0);
    let level_count = sizes.len();
    if first_level >= level_count {
        return Err(Error::invalid(format!(
            "{}: level {first_level} requested of a {level_count}-level pyramid",
            base.display()
        )));
    }
    let mut levels: Vec<CubeMap> = sizes[first_level..]
        .iter()
        .map(|&n| CubeMap::new(n, half))
        .collect();
    let mut stats = ReadStats {
        chunks_read: 0,
        chunks_skipped: 0,
        texels_read: 0,
    };
    for (face, path) in &paths {
        if !faces.contains(*face) || (half && *face == CubeFace::NegY) {
            continue;
        }
        let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
        let reader = exr::block::read(std::io::BufReader::new(file), false)
            .map_err(|e| Error::decode(path, format!("not a readable OpenEXR file: {e}")))?;
        let header = &reader.headers()[0];
        let want = face_dims(n0, half, *face);
        if (header.layer_size.width(), header.layer_size.height()) != want {
            return Err(Error::decode(
                path,
                format!(
                    "face is {}x{}, expected {}x{}",
                    header.layer_size.width(),
                    header.layer_size.height(),
                    want.0,
                    want.1
                ),
            ));
        }
        let channel_of: Vec<Option<usize>> = header
            .channels
            .list
            .iter()
            .map(|c| match c.name.to_string().as_str() {
                "R" => Some(0),
                "G" => Some(1),
                "B" => Some(2),
                _ => None,
            })
            .collect();
        let total = header.chunk_count;
        let filtered = reader
            .filter_chunks(false, |_, tile, _| {
                let level = tile.level_index.x();
                level >= first_level
                    && keep(TileKey {
                        face: *face,
                        level,
                        x: tile.tile_index.x(),
                        y: tile.tile_index.y(),
                    })
            })
            .map_err(|e| Error::decode(path, format!("cannot read prepared EXR: {e}")))?;
        let mut read = 0;
        let mut texels = 0;
        filtered
            .decompress_sequential(false, |meta, block| {
                read += 1;
                let channels = &meta.headers[block.index.layer].channels;
                for line in block.lines(channels) {
                    let k = line.location.level.x() - first_level;
                    let Some(c) = channel_of[line.location.channel] else {
                        continue;
                    };
                    if c == 0 {
                        texels += line.location.sample_count;
                    }
                    let img = &mut levels[k].faces[face.index()];
                    let (x0, y) = (line.location.position.x(), line.location.position.y());
                    if y >= img.height {
                        continue;
                    }
                    let samples: Vec<f32> = line
                        .read_samples::<f32>()
                        .collect::<exr::error::Result<_>>()?;
                    for (i, v) in samples.into_iter().enumerate() {
                        if x0 + i < img.width {
                            let mut p: Vec3 = img.get(x0 + i, y);
                            p[c] = v;
                            img.set(x0 + i, y, p);
                        }
                    }
                }
                Ok(())
            })
            .map_err(|e| Error::decode(path, format!("cannot decode prepared EXR: {e}")))?;
        stats.chunks_read += read;
        stats.texels_read += texels;
        stats.chunks_skipped += total - read;
    }
    Ok((
        MipCube {
            levels,
            faces,
            first: first_level,
            n0,
        },
        stats,
    ))
}
