//! Cube and half-cube projections in memory, and seamless lookups on them.
//!
//! Faces are stored in the natural orientation of [`CubeFace`] (each face as seen from the
//! cube centre); file layouts and the mirrored OpenGL convention are converted at the edges
//! of the program, in [`crate::io::layout`].

use glam::{DVec2, DVec3, Vec3};

use super::image::{bilinear, Image};
use crate::math::geom::{CubeFace, FaceUv};
use crate::projection::cube::{dir_from_face_uv, face_uv_from_dir};

/// What a lookup below the horizon of a half-cube returns.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum BelowHorizon {
    /// The lookup fails; renders that reach below the horizon are refused.
    Error,
    /// A constant linear colour.
    Constant(Vec3),
    /// The colour at the horizon straight above (same azimuth).
    Extend,
}

/// Where a lookup in some direction reads, after a half-cube's below-horizon policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Lookup {
    /// At this point of the stored cube.
    At(FaceUv),
    /// A constant colour (the policy's, below the horizon).
    Constant(Vec3),
    /// Below the horizon of a half-cube whose policy is [`BelowHorizon::Error`].
    Refused,
}

/// The horizon point at the same azimuth as `d` (straight down or up reads -Z's horizon):
/// what [`BelowHorizon::Extend`] shows below a half-cube's horizon.
pub fn horizon_of(d: DVec3) -> DVec3 {
    DVec3::new(d.x, 0.0, d.z)
        .try_normalize()
        .unwrap_or(DVec3::NEG_Z)
}

/// A full cube (six N x N faces) or a half-cube (+Y at N x N; +X, -X, +Z, -Z upper halves at
/// N x ceil(N/2), rows with v in [0, 0.5]; -Y absent as a 0 x 0 image).
#[derive(Clone, Debug, PartialEq)]
pub struct CubeMap {
    pub size: usize,
    pub half: bool,
    /// Indexed by [`CubeFace::index`].
    pub faces: [Image; 6],
}

impl CubeMap {
    /// A cube of black faces.
    pub fn new(size: usize, half: bool) -> CubeMap {
        let faces = CubeFace::ALL.map(|f| {
            let (w, h) = face_dims(size, half, f);
            Image::new(w, h)
        });
        CubeMap { size, half, faces }
    }

    /// The half-cube of a full cube: its +Y face and the upper halves of the side faces.
    pub fn upper_half(&self) -> CubeMap {
        let mut half = CubeMap::new(self.size, true);
        for f in CubeFace::ALL {
            let (w, h) = face_dims(self.size, true, f);
            half.faces[f.index()] = self.face(f).crop(0, 0, w, h);
        }
        half
    }

    pub fn face(&self, f: CubeFace) -> &Image {
        &self.faces[f.index()]
    }

    /// Bytes of texel memory of all stored faces.
    pub fn bytes(&self) -> usize {
        self.faces.iter().map(Image::bytes).sum()
    }

    /// Number of stored texel rows of a face.
    pub fn rows(&self, f: CubeFace) -> usize {
        self.faces[f.index()].height
    }

    /// The stored texel nearest to `p` (which must lie on a stored part of the cube).
    pub fn nearest(&self, p: FaceUv) -> Vec3 {
        nearest_texel(self, p)
    }

    /// Bilinear interpolation of the four texels around `p`. Taps that fall off the face are
    /// read from the neighbouring face through the direction they stand for, so there are no
    /// seams; on a half-cube, taps below the horizon repeat the horizon row.
    pub fn bilinear(&self, p: FaceUv) -> Vec3 {
        let n = self.size as f64;
        bilinear(p.uv.x * n, p.uv.y * n, |x, y| self.texel(p.face, x, y))
    }

    /// Texel (x, y) of `face`, where x and y may lie one or more texels beyond the face (see
    /// [`seamless_texel`]).
    pub fn texel(&self, face: CubeFace, x: isize, y: isize) -> Vec3 {
        seamless_texel(self, face, x, y)
    }

    /// Where a lookup in direction `d` reads, after the half-cube policy.
    pub fn locate(&self, d: DVec3, below: BelowHorizon) -> Lookup {
        locate(self.half, d, below)
    }
}

/// The stored texels of a cube's faces, however they are laid out in memory: what the
/// seamless fetch needs to read across edges.
pub trait FaceTexels {
    /// The face edge.
    fn size(&self) -> usize;
    fn half(&self) -> bool;
    /// Stored rows of a face (a half-cube's side faces keep the rows above the horizon).
    fn rows(&self, f: CubeFace) -> usize;
    /// Stored texel (x, y) of a face: x below the edge, y below [`FaceTexels::rows`].
    fn stored(&self, f: CubeFace, x: usize, y: usize) -> Vec3;
}

impl FaceTexels for CubeMap {
    fn size(&self) -> usize {
        self.size
    }
    fn half(&self) -> bool {
        self.half
    }
    fn rows(&self, f: CubeFace) -> usize {
        self.faces[f.index()].height
    }
    #[inline]
    fn stored(&self, f: CubeFace, x: usize, y: usize) -> Vec3 {
        self.faces[f.index()].get(x, y)
    }
}

/// Texel (x, y) of `face`, where x and y may lie one or more texels beyond the face: a texel
/// off the face is read through the neighbouring face, at the direction its centre stands
/// for, so that filters see no seam; on a half-cube, texels below the horizon repeat the
/// horizon row.
pub fn seamless_texel<T: FaceTexels + ?Sized>(t: &T, face: CubeFace, x: isize, y: isize) -> Vec3 {
    let n = t.size() as isize;
    let rows = t.rows(face) as isize;
    if (0..n).contains(&x) && (0..rows).contains(&y) {
        return t.stored(face, x as usize, y as usize);
    }
    if t.half() && face != CubeFace::PosY && y >= rows && (0..n).contains(&x) {
        return t.stored(face, x as usize, rows as usize - 1);
    }
    // Off the face: follow the texel centre's direction onto the face that holds it, and
    // interpolate there (within that face), so the tap stands exactly where it should.
    let uv = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
    let mut d = dir_from_face_uv(FaceUv { face, uv });
    if t.half() && d.y < 0.0 {
        d.y = 0.0;
    }
    bilinear_within(t, face_uv_from_dir(d))
}

/// Bilinear interpolation with the taps clamped to the face of `p` (no crossing).
fn bilinear_within<T: FaceTexels + ?Sized>(t: &T, p: FaceUv) -> Vec3 {
    let (w, h) = (t.size() as isize, t.rows(p.face) as isize);
    let n = t.size() as f64;
    bilinear(p.uv.x * n, p.uv.y * n, |x, y| {
        t.stored(
            p.face,
            x.clamp(0, w - 1) as usize,
            y.clamp(0, h - 1) as usize,
        )
    })
}

/// The stored texel containing `p` (clamped to the stored part of its face).
pub fn nearest_texel<T: FaceTexels + ?Sized>(t: &T, p: FaceUv) -> Vec3 {
    let n = t.size() as f64;
    let x = ((p.uv.x * n) as isize).clamp(0, t.size() as isize - 1);
    let y = ((p.uv.y * n) as isize).clamp(0, t.rows(p.face) as isize - 1);
    t.stored(p.face, x as usize, y as usize)
}

/// Where a lookup in direction `d` reads on a cube (or, if `half`, a half-cube) under the
/// below-horizon policy `below`.
pub fn locate(half: bool, d: DVec3, below: BelowHorizon) -> Lookup {
    if half && d.y < 0.0 {
        return match below {
            BelowHorizon::Error => Lookup::Refused,
            BelowHorizon::Constant(c) => Lookup::Constant(c),
            BelowHorizon::Extend => Lookup::At(face_uv_from_dir(horizon_of(d))),
        };
    }
    Lookup::At(face_uv_from_dir(d))
}

/// Width and height of a stored face.
pub fn face_dims(size: usize, half: bool, f: CubeFace) -> (usize, usize) {
    match (half, f) {
        (false, _) | (true, CubeFace::PosY) => (size, size),
        (true, CubeFace::NegY) => (0, 0),
        // Rows that reach above the horizon; an odd size (only coarse mip levels have one)
        // keeps the row that straddles it.
        (true, _) => (size, size.div_ceil(2)),
    }
}
