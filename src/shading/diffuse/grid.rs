//! The stored part of D: per face, on the face's texel grid with an exact border, read by
//! Catmull-Rom or bilinearly; and the grid of texel directions every sum walks.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use super::Reconstruction;
use crate::math::geom::CubeFace;
use crate::projection::cube::face_uv_from_dir;

/// Texels of border around each stored face, computed exactly (at the directions the face's
/// plane continues to) rather than resampled from the neighbouring face, so that the
/// bicubic read's 4 x 4 taps never leave the face's own grid.
pub(super) const STORED_BORDER: usize = 2;

/// D's smooth part stored per face on the face's texel grid, `size` texels and a border of
/// [`STORED_BORDER`] on each side, `f32` RGB.
#[derive(Clone, Debug)]
pub(super) struct Stored {
    pub(super) size: usize,
    pub(super) stride: usize,
    pub(super) reconstruction: Reconstruction,
    /// Face by face (in [`CubeFace::ALL`] order), row by row, border included.
    pub(super) texels: Vec<Vec3>,
}

impl Stored {
    /// The directions of the stored texels' centres, in storage order.
    pub(super) fn normals(size: usize) -> Vec<DVec3> {
        let stride = size + 2 * STORED_BORDER;
        let c = |i: usize| (2.0 * (i as f64 - STORED_BORDER as f64) + 1.0) / size as f64 - 1.0;
        let mut out = Vec::with_capacity(6 * stride * stride);
        for face in CubeFace::ALL {
            for y in 0..stride {
                for x in 0..stride {
                    out.push(
                        (face.normal() + face.right() * c(x) + face.down() * c(y)).normalize(),
                    );
                }
            }
        }
        out
    }

    /// Catmull-Rom interpolation of the 4 x 4 texels around `n`'s point on its face.
    #[inline]
    pub(super) fn bicubic(&self, n: DVec3) -> Vec3 {
        let p = face_uv_from_dir(n);
        let (x, y) = (
            p.uv.x * self.size as f64 - 0.5,
            p.uv.y * self.size as f64 - 0.5,
        );
        let (x0, y0) = (x.floor(), y.floor());
        let (wx, wy) = (catmull_rom((x - x0) as f32), catmull_rom((y - y0) as f32));
        // Tap (x0 - 1, y0 - 1) in the padded face; uv in [0, 1] keeps every tap in it.
        let max = (self.stride - 4) as isize;
        let ix = (x0 as isize - 1 + STORED_BORDER as isize).clamp(0, max) as usize;
        let iy = (y0 as isize - 1 + STORED_BORDER as isize).clamp(0, max) as usize;
        let base = p.face.index() * self.stride * self.stride + iy * self.stride + ix;
        let mut sum = Vec3::ZERO;
        for (j, wy) in wy.iter().enumerate() {
            let row = &self.texels[base + j * self.stride..base + j * self.stride + 4];
            let r = row[0] * wx[0] + row[1] * wx[1] + row[2] * wx[2] + row[3] * wx[3];
            sum += r * *wy;
        }
        sum
    }

    /// Bilinear interpolation of the 2 x 2 texels around `n`'s point.
    #[inline]
    pub(super) fn bilinear(&self, n: DVec3) -> Vec3 {
        let p = face_uv_from_dir(n);
        let (x, y) = (
            p.uv.x * self.size as f64 - 0.5,
            p.uv.y * self.size as f64 - 0.5,
        );
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let max = (self.stride - 2) as isize;
        let ix = (x0 as isize + STORED_BORDER as isize).clamp(0, max) as usize;
        let iy = (y0 as isize + STORED_BORDER as isize).clamp(0, max) as usize;
        let base = p.face.index() * self.stride * self.stride + iy * self.stride + ix;
        let t = &self.texels;
        let top = t[base] * (1.0 - fx) + t[base + 1] * fx;
        let bottom = t[base + self.stride] * (1.0 - fx) + t[base + self.stride + 1] * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// The four Catmull-Rom weights of taps -1, 0, 1, 2 at fraction `t` past tap 0.
#[inline]
pub(super) fn catmull_rom(t: f32) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// The geometry every face shares: face coordinates of texel centres, and each texel's exact
/// solid angle `dW` and `dW / r` (r = |(a, b, 1)|, so that `w dW = (dW / r) (a, b, 1)` in the
/// face's axes), stored for one quadrant (faces are symmetric under a -> -a, b -> -b).
pub(super) struct FaceGrid {
    pub(super) n: usize,
    /// Face coordinate (a or b, in [-1, 1]) of texel centre i: (2 i + 1) / n - 1.
    pub(super) coord: Vec<f64>,
    /// Quadrant edge: ceil(n / 2).
    pub(super) half: usize,
    /// Solid angle of quadrant texel (x, y), `half x half`.
    pub(super) omega: Vec<f64>,
    /// `omega / r` of the texel's centre.
    pub(super) weight: Vec<f64>,
}

impl FaceGrid {
    pub(super) fn new(n: usize) -> FaceGrid {
        let half = n.div_ceil(2);
        let corner = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
        let coord: Vec<f64> = (0..n)
            .map(|i| (2 * i + 1) as f64 / n as f64 - 1.0)
            .collect();
        // The solid-angle function at the quadrant's corners, as `world::mip::plane_solid_angle`
        // writes it; a texel's solid angle is its corners' second difference.
        let f = |a: f64, b: f64| (a * b / (1.0 + a * a + b * b).sqrt()).atan();
        let k = half + 1;
        // f is symmetric in a and b: each pair of corners (i, j), (j, i) is evaluated once.
        let lower: Vec<f64> = (0..k)
            .into_par_iter()
            .flat_map_iter(|j| (0..=j).map(move |i| f(corner(i), corner(j))))
            .collect();
        let corners: Vec<f64> = (0..k * k)
            .map(|t| {
                let (i, j) = (t % k, t / k);
                let (i, j) = (i.min(j), i.max(j));
                lower[j * (j + 1) / 2 + i]
            })
            .collect();
        let c = |i: usize, j: usize| corners[j * k + i];
        let omega: Vec<f64> = (0..half * half)
            .into_par_iter()
            .map(|i| {
                let (x, y) = (i % half, i / half);
                c(x + 1, y + 1) - c(x, y + 1) - c(x + 1, y) + c(x, y)
            })
            .collect();
        let weight: Vec<f64> = omega
            .par_iter()
            .enumerate()
            .map(|(i, o)| {
                let (a, b) = (coord[i % half], coord[i / half]);
                o / (1.0 + a * a + b * b).sqrt()
            })
            .collect();
        FaceGrid {
            n,
            coord,
            half,
            omega,
            weight,
        }
    }

    /// The quadrant index of texel column (or row) i.
    #[inline]
    pub(super) fn mirror(&self, i: usize) -> usize {
        i.min(self.n - 1 - i)
    }

    /// The quadrant rows of solid angles and weights that row y reads (index by
    /// [`FaceGrid::mirror`] of x).
    #[inline]
    pub(super) fn rows(&self, y: usize) -> (&[f64], &[f64]) {
        let r = self.mirror(y) * self.half;
        (
            &self.omega[r..r + self.half],
            &self.weight[r..r + self.half],
        )
    }

    /// Unit direction of texel centre (x, y) of `face`.
    pub(super) fn dir(&self, face: CubeFace, x: usize, y: usize) -> DVec3 {
        (face.normal() + face.right() * self.coord[x] + face.down() * self.coord[y]).normalize()
    }
}
