//! Cube layouts on disk: six files, crosses, ffmpeg v360's strips, and the OpenGL/KTX
//! mirrored-face convention.
//!
//! In memory a [`CubeMap`] always holds faces in worldproj's natural orientation. This module
//! is the only place that knows how faces are arranged, turned or mirrored in files.

use std::path::{Path, PathBuf};

use super::atomic::FileSet;
use crate::error::{Error, Result};
use crate::math::geom::CubeFace;
use crate::world::cubemap::{face_dims, CubeMap};
use crate::world::image::{check_size, Image};

/// How the faces of a cube are arranged in one image (or in six files).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CubeLayout {
    /// Six files `NAME_px.EXT` ... `NAME_nz.EXT` (five for a half-cube, without `_ny`).
    Six,
    /// 4 x 3 cross: -X -Z +X +Z in the middle row, +Y above -Z, -Y below it.
    Hcross,
    /// 3 x 4 cross: +Y, -Z, -Y, +Z (turned 180 degrees) down the middle; -X, +X beside -Z.
    Vcross,
    /// ffmpeg v360 `c6x1`: faces in v360's default order `rludfb` = +X -X +Y -Y -Z +Z.
    C6x1,
    /// ffmpeg v360 `c3x2`: `rlu` over `dfb`.
    C3x2,
    /// ffmpeg v360 `c1x6`: `rludfb` top to bottom.
    C1x6,
    /// Half-cube as the top 1.5 rows of the horizontal cross (8:3): +Y above the upper halves
    /// of -X -Z +X +Z.
    HalfHcross,
}

crate::named!(CubeLayout {
    Six => "six": "six files NAME_px.EXT ... NAME_nz.EXT (five for a half-cube)",
    Hcross => "hcross": "4:3 horizontal cross",
    Vcross => "vcross": "3:4 vertical cross",
    C6x1 => "c6x1": "ffmpeg v360 c6x1 strip (rludfb)",
    C3x2 => "c3x2": "ffmpeg v360 c3x2",
    C1x6 => "c1x6": "ffmpeg v360 c1x6",
    HalfHcross => "half-hcross": "8:3 half-cube: the top 1.5 rows of hcross",
});

/// The orientation of the face images in a file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FaceConvention {
    /// Each face as seen from the cube centre (ffmpeg v360, Greene's unfolded cube).
    #[default]
    Natural,
    /// OpenGL / KTX / DDS cube maps: side faces mirrored left-right, +Y and -Y mirrored
    /// top-bottom, strips and files in the order +X -X +Y -Y +Z -Z.
    Gl,
}

crate::named!(FaceConvention {
    Natural => "natural": "each face as seen from the cube centre (ffmpeg v360)",
    Gl => "gl": "OpenGL / KTX / DDS cube maps (mirrored faces, +X -X +Y -Y +Z -Z)",
});

/// Where one face goes in a layout image.
#[derive(Clone, Copy, Debug)]
struct Placement {
    face: CubeFace,
    x: usize,
    y: usize,
    rot180: bool,
}

const V360_ORDER: [CubeFace; 6] = [
    CubeFace::PosX,
    CubeFace::NegX,
    CubeFace::PosY,
    CubeFace::NegY,
    CubeFace::NegZ,
    CubeFace::PosZ,
];

impl CubeLayout {
    /// Whether the layout holds a half-cube.
    pub fn is_half(self) -> bool {
        matches!(self, CubeLayout::HalfHcross)
    }

    /// Image size in face edges (columns, rows), rows in halves for half layouts.
    fn grid(self) -> (usize, usize) {
        match self {
            CubeLayout::Six => (1, 1),
            CubeLayout::Hcross => (4, 3),
            CubeLayout::Vcross => (3, 4),
            CubeLayout::C6x1 => (6, 1),
            CubeLayout::C3x2 => (3, 2),
            CubeLayout::C1x6 => (1, 6),
            CubeLayout::HalfHcross => (8, 3),
        }
    }

    /// Canvas width and height for face edge `n`.
    pub fn canvas(self, n: usize) -> (usize, usize) {
        match self {
            CubeLayout::HalfHcross => (4 * n, 3 * n / 2),
            _ => {
                let (c, r) = self.grid();
                (c * n, r * n)
            }
        }
    }

    /// The face edge for a canvas of this layout, if the shape fits it exactly.
    pub fn face_size(self, w: usize, h: usize) -> Option<usize> {
        let n = match self {
            CubeLayout::Six => return None,
            CubeLayout::HalfHcross => w / 4,
            _ => w / self.grid().0,
        };
        // Half layouts store half-height faces, so their edge must be even.
        (n > 0 && (n % 2 == 0 || !self.is_half()))
            .then_some(n)
            .filter(|&n| self.canvas(n) == (w, h))
    }

    fn placements(self, n: usize, conv: FaceConvention) -> Vec<Placement> {
        let p = |face, x, y| Placement {
            face,
            x,
            y,
            rot180: false,
        };
        let strip_order = match conv {
            FaceConvention::Natural => V360_ORDER,
            FaceConvention::Gl => CubeFace::ALL,
        };
        match self {
            CubeLayout::Six => vec![],
            CubeLayout::Hcross => vec![
                p(CubeFace::PosY, n, 0),
                p(CubeFace::NegX, 0, n),
                p(CubeFace::NegZ, n, n),
                p(CubeFace::PosX, 2 * n, n),
                p(CubeFace::PosZ, 3 * n, n),
                p(CubeFace::NegY, n, 2 * n),
            ],
            CubeLayout::Vcross => vec![
                p(CubeFace::PosY, n, 0),
                p(CubeFace::NegX, 0, n),
                p(CubeFace::NegZ, n, n),
                p(CubeFace::PosX, 2 * n, n),
                p(CubeFace::NegY, n, 2 * n),
                Placement {
                    rot180: true,
                    ..p(CubeFace::PosZ, n, 3 * n)
                },
            ],
            CubeLayout::C6x1 => (0..6).map(|k| p(strip_order[k], k * n, 0)).collect(),
            CubeLayout::C3x2 => (0..6)
                .map(|k| p(strip_order[k], (k % 3) * n, (k / 3) * n))
                .collect(),
            CubeLayout::C1x6 => (0..6).map(|k| p(strip_order[k], 0, k * n)).collect(),
            CubeLayout::HalfHcross => vec![
                p(CubeFace::PosY, n, 0),
                p(CubeFace::NegX, 0, n),
                p(CubeFace::NegZ, n, n),
                p(CubeFace::PosX, 2 * n, n),
                p(CubeFace::PosZ, 3 * n, n),
            ],
        }
    }

    fn check_convention(self, conv: FaceConvention) -> Result<()> {
        let ok = conv == FaceConvention::Natural
            || matches!(
                self,
                CubeLayout::Six | CubeLayout::C6x1 | CubeLayout::C1x6 | CubeLayout::C3x2
            );
        if ok {
            Ok(())
        } else {
            Err(Error::invalid(format!(
                "the OpenGL face convention applies to six, c6x1, c3x2 and c1x6 layouts, not {self:?}"
            )))
        }
    }
}

/// Converts a face between the natural and a file convention (the operation is its own
/// inverse).
fn to_convention(face: CubeFace, img: &Image, conv: FaceConvention) -> Image {
    match (conv, face) {
        (FaceConvention::Natural, _) => img.clone(),
        (FaceConvention::Gl, CubeFace::PosY | CubeFace::NegY) => img.flipped_v(),
        (FaceConvention::Gl, _) => img.flipped_h(),
    }
}

/// Lays a cube out into one image. Parts of the canvas no face covers are black.
pub fn pack(cube: &CubeMap, layout: CubeLayout, conv: FaceConvention) -> Result<Image> {
    layout.check_convention(conv)?;
    if layout == CubeLayout::Six {
        return Err(Error::invalid(
            "the six-file layout is written with write_six",
        ));
    }
    if cube.half != layout.is_half() {
        return Err(Error::invalid(format!(
            "layout {layout:?} holds a {}, but the cube is a {}",
            if layout.is_half() {
                "half-cube"
            } else {
                "full cube"
            },
            if cube.half { "half-cube" } else { "full cube" },
        )));
    }
    let (w, h) = layout.canvas(cube.size);
    let mut canvas = Image::new(w, h);
    for pl in layout.placements(cube.size, conv) {
        let mut f = to_convention(pl.face, cube.face(pl.face), conv);
        if pl.rot180 {
            f = f.rotated_180();
        }
        canvas.paste(&f, pl.x, pl.y);
    }
    Ok(canvas)
}

/// Reads a cube out of one layout image.
pub fn unpack(img: &Image, layout: CubeLayout, conv: FaceConvention) -> Result<CubeMap> {
    layout.check_convention(conv)?;
    let n = layout.face_size(img.width, img.height).ok_or_else(|| {
        Error::invalid(format!(
            "a {}x{} image is not a {layout:?} cube layout",
            img.width, img.height
        ))
    })?;
    let mut cube = CubeMap::new(n, layout.is_half());
    for pl in layout.placements(n, conv) {
        let (fw, fh) = face_dims(n, cube.half, pl.face);
        let mut f = img.crop(pl.x, pl.y, fw, fh);
        if pl.rot180 {
            f = f.rotated_180();
        }
        cube.faces[pl.face.index()] = to_convention(pl.face, &f, conv);
    }
    Ok(cube)
}

/// The six (or five) file names of a cube. `base` may contain `{face}`, may already end in
/// one of the face suffixes (`sky_px.exr`), or be a plain name (`sky.exr` -> `sky_px.exr`).
pub fn six_paths(base: &Path) -> Vec<(CubeFace, PathBuf)> {
    let s = base.to_string_lossy();
    let ext = base
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let stem = &s[..s.len() - ext.len()];
    let stem = CubeFace::ALL
        .iter()
        .find_map(|f| stem.strip_suffix(&format!("_{}", f.suffix())))
        .unwrap_or(stem);
    CubeFace::ALL
        .iter()
        .map(|&f| {
            let p = if s.contains("{face}") {
                s.replace("{face}", f.suffix())
            } else {
                format!("{stem}_{}{ext}", f.suffix())
            };
            (f, PathBuf::from(p))
        })
        .collect()
}

/// Whether `path` names one face of a six-file cube.
pub fn looks_like_six(path: &Path) -> bool {
    let s = path.to_string_lossy();
    if s.contains("{face}") {
        return true;
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy())
        .unwrap_or_default();
    CubeFace::ALL
        .iter()
        .any(|f| stem.ends_with(&format!("_{}", f.suffix())))
}

/// Reads a six-file cube; a missing `_ny` file with half-height side faces is a half-cube.
pub fn read_six(
    base: &Path,
    conv: FaceConvention,
    read: impl Fn(&Path) -> Result<Image>,
) -> Result<CubeMap> {
    let paths = six_paths(base);
    let ny = &paths[CubeFace::NegY.index()].1;
    let px = read(&paths[0].1)?;
    let n = px.width;
    let half = !ny.exists() && px.height * 2 == n;
    let mut cube = CubeMap::new(n, half);
    for (face, path) in &paths {
        let (w, h) = face_dims(n, half, *face);
        if w == 0 {
            continue;
        }
        let img = if *face == CubeFace::PosX {
            px.clone()
        } else {
            read(path)?
        };
        if (img.width, img.height) != (w, h) {
            return Err(Error::decode(
                path,
                format!(
                    "face is {}x{}, expected {w}x{h} to match {}",
                    img.width,
                    img.height,
                    paths[0].1.display()
                ),
            ));
        }
        cube.faces[face.index()] = to_convention(*face, &img, conv);
    }
    Ok(cube)
}

/// Writes a cube as six (or five) files; returns the paths written. All or nothing: each face
/// is encoded by `encode(to, dest, face image)` into a temporary file `to` (see
/// [`super::atomic`]), and the set is renamed into place only once every face is written.
pub fn write_six(
    cube: &CubeMap,
    base: &Path,
    conv: FaceConvention,
    encode: impl Fn(&Path, &Path, &Image) -> Result<()>,
) -> Result<Vec<PathBuf>> {
    let mut set = FileSet::new();
    for (face, path) in six_paths(base) {
        if cube.face(face).width == 0 {
            continue;
        }
        let tmp = set.temp_for(&path);
        encode(&tmp, &path, &to_convention(face, cube.face(face), conv))?;
    }
    set.commit()
}

/// What an image's shape says about its projection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Shape {
    Equirect,
    Cube(CubeLayout),
    /// Square: Mercator (square cut-off), fisheye or dome; the user must say which.
    Square,
    Unknown,
}

/// Detects the projection from the image shape where that is unambiguous.
pub fn detect(w: usize, h: usize) -> Shape {
    if w == 2 * h {
        return Shape::Equirect;
    }
    if w == h {
        return Shape::Square;
    }
    for l in [
        CubeLayout::C6x1,
        CubeLayout::C1x6,
        CubeLayout::C3x2,
        CubeLayout::Hcross,
        CubeLayout::Vcross,
        CubeLayout::HalfHcross,
    ] {
        if l.face_size(w, h).is_some() {
            return Shape::Cube(l);
        }
    }
    Shape::Unknown
}

/// Checks a face edge requested by a user.
pub fn check_face_size(n: usize, half: bool) -> Result<()> {
    if half && !n.is_multiple_of(2) {
        return Err(Error::invalid(format!(
            "a half-cube needs an even face size, got {n}"
        )));
    }
    check_size("cube face", n as u64, n as u64)?;
    check_size("cube", 6 * n as u64, n as u64)
}
