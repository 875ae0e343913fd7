//! Worlds as users give them (a file, its projection by name, lens options in degrees),
//! shared by the command line and shot files: what a file is, and loading it into a
//! [`World`]. The projections themselves are described in [`crate::projection::kind`].

use std::path::{Path, PathBuf};

use glam::DMat3;

use super::image_file::{read_dimensions, read_image, Envmap, ExrEncoding, Tags};
use super::layout::{self, CubeLayout, FaceConvention, Shape};
use super::prepared::{prepared_face, read_prepared, read_prepared_tiles, ReadStats};
use crate::error::{Error, Result};
use crate::math::geom::FaceSet;
use crate::named::Named;
use crate::pipeline::plan::TilePlan;
use crate::projection::{LensOptions, ProjectionKind, View};
use crate::world::{BelowHorizon, Image, World};

/// A projection's EXR header tags: written here, beside the writer, not in `projection`.
impl ProjectionKind {
    /// The header tags of an EXR image in this projection (a cube in any layout: `cube` or
    /// `half-cube`).
    ///
    /// `envmap` is written only for lat-long maps. OpenEXR's cube map (`ENVMAP_CUBE`) is a
    /// 1:6 strip in the order +X -X +Y -Y +Z -Z with every face as seen from the cube centre;
    /// no layout here is that (`c1x6` with natural faces ends -Z +Z, with `gl` faces the order
    /// matches but the faces are mirrored), so cube outputs carry only the projection name.
    /// OpenEXR's own lat-long directions put +Z at the centre column, where this project
    /// (and ffmpeg's v360) puts -Z: docs/conventions.md says so.
    pub fn tags(self) -> Tags {
        Tags {
            projection: Some(self.name()),
            envmap: (self == ProjectionKind::Equirect).then_some(Envmap::LatLong),
            stamp: None,
            encoding: ExrEncoding::FLOAT_RLE,
        }
    }
}

/// Everything needed to load a world from files.
#[derive(Clone, Debug, serde::Serialize)]
pub struct WorldSource {
    pub path: PathBuf,
    /// The input projection; `None` detects it from the image shape.
    pub projection: Option<ProjectionKind>,
    /// The input cube layout; `None` detects it.
    pub layout: Option<CubeLayout>,
    pub faces: FaceConvention,
    pub lens: LensOptions,
    pub below: BelowHorizon,
    /// Rotation of the input's axes into the world.
    pub world_from_input: DMat3,
}

impl WorldSource {
    pub fn new(path: impl Into<PathBuf>) -> Self {
        WorldSource {
            path: path.into(),
            projection: None,
            layout: None,
            faces: FaceConvention::Natural,
            lens: LensOptions::default(),
            below: BelowHorizon::Error,
            world_from_input: DMat3::IDENTITY,
        }
    }
}

/// What a world file is: its projection and, for cubes, its layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Detected {
    pub projection: ProjectionKind,
    pub layout: Option<CubeLayout>,
}

/// Decides the projection and layout of a world file from what the user said and the image
/// shape; asks for `--from` / `--from-layout` where the shape is ambiguous.
pub fn detect_world(
    path: &Path,
    projection: Option<ProjectionKind>,
    layout: Option<CubeLayout>,
) -> Result<Detected> {
    if layout == Some(CubeLayout::Six) || (layout.is_none() && layout::looks_like_six(path)) {
        let paths = layout::six_paths(path);
        let (w, h) = read_dimensions(&paths[0].1)?;
        let half = h * 2 == w;
        return Ok(Detected {
            projection: if half {
                ProjectionKind::HalfCube
            } else {
                ProjectionKind::Cube
            },
            layout: Some(CubeLayout::Six),
        });
    }
    let (w, h) = read_dimensions(path)?;
    let shape = layout::detect(w, h);
    if let Some(l) = layout {
        if l.face_size(w, h).is_none() {
            return Err(Error::decode(
                path,
                format!("a {w}x{h} image does not fit the {l:?} layout"),
            ));
        }
        let projection = if l.is_half() {
            ProjectionKind::HalfCube
        } else {
            ProjectionKind::Cube
        };
        return Ok(Detected {
            projection,
            layout: Some(l),
        });
    }
    match (projection, shape) {
        (Some(p), Shape::Cube(l)) if p.is_cube() => Ok(Detected {
            projection: if l.is_half() {
                ProjectionKind::HalfCube
            } else {
                ProjectionKind::Cube
            },
            layout: Some(l),
        }),
        (Some(p), _) if p.is_cube() => Err(Error::decode(
            path,
            format!(
                "a {w}x{h} image matches no cube layout; name it (convert's --from-layout, a \
                 shot world's layout:)"
            ),
        )),
        // Every row of a lat-long map spans 360 degrees and its columns 180: any other shape
        // is not one (a 16:9 frame read as one is stretched without a word).
        (Some(ProjectionKind::Equirect), _) if w.abs_diff(2 * h) > 1 => Err(Error::decode(
            path,
            format!(
                "a {w}x{h} image is not an equirect (lat-long) map, which is twice as wide as \
                 it is high, within a pixel ({}x{h} or {w}x{})",
                2 * h,
                w / 2
            ),
        )),
        (Some(p), _) => Ok(Detected {
            projection: p,
            layout: None,
        }),
        (None, Shape::Equirect) => Ok(Detected {
            projection: ProjectionKind::Equirect,
            layout: None,
        }),
        (None, Shape::Cube(l)) => Ok(Detected {
            projection: if l.is_half() {
                ProjectionKind::HalfCube
            } else {
                ProjectionKind::Cube
            },
            layout: Some(l),
        }),
        (None, Shape::Square) => Err(Error::decode(
            path,
            format!(
                "a square {w}x{h} image is ambiguous (mercator, fisheye or dome); name its \
                 projection (convert's --from, a shot world's projection:)"
            ),
        )),
        (None, Shape::Unknown) => Err(Error::decode(
            path,
            format!(
                "cannot tell the projection of a {w}x{h} image from its shape; name it \
                 (convert's --from and --from-layout, a shot world's projection: and layout:)"
            ),
        )),
    }
}

/// What to do with NaN and infinite values in an input image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NanPolicy {
    /// Replace NaN by 0 and +-Inf by +-65504 (the largest half float).
    Sanitise,
    /// Refuse the input.
    Refuse,
}

crate::named!(NanPolicy {
    Sanitise => "sanitise": "replace NaN by 0 and +-Inf by +-65504, with a warning",
    Refuse => "refuse": "refuse the input",
});

/// What [`NanPolicy::apply`] replaced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Sanitised {
    pub nan: usize,
    pub inf: usize,
}

impl NanPolicy {
    /// Applies the policy to `img`, read from `path`: `Refuse` fails with the counts when it
    /// holds non-finite values, `Sanitise` replaces them and says how many (zero: untouched).
    pub fn apply(self, path: &Path, img: &mut Image) -> Result<Sanitised> {
        let s = img.stats();
        if s.non_finite() == 0 {
            return Ok(Sanitised::default());
        }
        match self {
            NanPolicy::Refuse => Err(Error::decode(
                path,
                format!(
                    "{} NaN and {} infinite values (worldproj convert --nan sanitise replaces them)",
                    s.nan, s.inf
                ),
            )),
            NanPolicy::Sanitise => {
                img.sanitise();
                Ok(Sanitised {
                    nan: s.nan,
                    inf: s.inf,
                })
            }
        }
    }
}

/// Loads a world, applying `prepare` (for example NaN handling) to every image read.
pub fn load_world(
    src: &WorldSource,
    prepare: &dyn Fn(&Path, &mut Image) -> Result<()>,
) -> Result<World> {
    Ok(load_world_part(src, prepare, None)?.0)
}

/// The part of a prepared world to read: these faces, and of them the tiles the plan keeps.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub faces: FaceSet,
    pub tiles: TilePlan,
}

/// Like [`load_world`]; a prepared world (see [`super::prepared`]) is read as a pyramid, and
/// only `part` of it when given; then what was read is returned too.
pub fn load_world_part(
    src: &WorldSource,
    prepare: &dyn Fn(&Path, &mut Image) -> Result<()>,
    part: Option<Part>,
) -> Result<(World, Option<ReadStats>)> {
    let det = detect_world(&src.path, src.projection, src.layout)?;
    if det.layout == Some(CubeLayout::Six) && prepared_face(&src.path).is_some() {
        if src.faces != FaceConvention::Natural {
            return Err(Error::invalid(
                "prepared worlds are always in the natural face convention",
            ));
        }
        let (mut mip, stats) = match &part {
            None => read_prepared(&src.path, FaceSet::ALL, 0)?,
            Some(part) => {
                read_prepared_tiles(&src.path, part.faces, part.tiles.first_level, &|t| {
                    part.tiles.keeps(t)
                })?
            }
        };
        for level in &mut mip.levels {
            for face in &mut level.faces {
                if face.width > 0 {
                    prepare(&src.path, face)?;
                }
            }
        }
        let world = World::Pyramid {
            mip: Box::new(mip),
            below: src.below,
        };
        return Ok((world, Some(stats)));
    }
    let read = |p: &Path| -> Result<Image> {
        let mut img = read_image(p)?;
        prepare(p, &mut img)?;
        Ok(img)
    };
    if det.projection.is_cube() {
        let layout = det.layout.expect("cube layouts are always detected");
        let cube = if layout == CubeLayout::Six {
            layout::read_six(&src.path, src.faces, read)?
        } else {
            layout::unpack(&read(&src.path)?, layout, src.faces)?
        };
        if src.world_from_input != DMat3::IDENTITY {
            // A turned cube is resampled once into world axes by the caller if needed; keep
            // the common case exact.
            return Err(Error::invalid(
                "rotating a cube input is not supported; rotate the output view instead",
            ));
        }
        let world = World::Cube {
            cube,
            below: src.below,
        };
        return Ok((world, None));
    }
    let image = read(&src.path)?;
    let aspect = image.width as f64 / image.height as f64;
    let flat = det.projection.flat(&src.lens, aspect)?;
    let world = World::Flat {
        image,
        view: View::new(flat, src.world_from_input),
    };
    Ok((world, None))
}
