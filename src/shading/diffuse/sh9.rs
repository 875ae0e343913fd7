//! Nine spherical-harmonic coefficients convolved with the clamped cosine (Ramamoorthi and
//! Hanrahan 2001).

use std::f64::consts::PI;

use glam::DVec3;
use rayon::prelude::*;

use super::grid::FaceGrid;
use super::LEAF;
use crate::math::geom::CubeFace;
use crate::world::cubemap::FaceTexels;

/// Real spherical harmonics of bands 0 to 2 at unit `d`.
pub(super) fn sh_basis(d: DVec3) -> [f64; 9] {
    let (x, y, z) = (d.x, d.y, d.z);
    [
        0.282_094_791_773_878,
        0.488_602_511_902_920 * y,
        0.488_602_511_902_920 * z,
        0.488_602_511_902_920 * x,
        1.092_548_430_592_079 * x * y,
        1.092_548_430_592_079 * y * z,
        0.315_391_565_252_520 * (3.0 * z * z - 1.0),
        1.092_548_430_592_079 * x * z,
        0.546_274_215_296_040 * (x * x - y * y),
    ]
}

/// The clamped cosine's band factors (pi, 2 pi / 3, pi / 4) for each of the nine
/// coefficients.
pub(super) const SH_COSINE: [f64; 9] = [
    PI,
    2.0 * PI / 3.0,
    2.0 * PI / 3.0,
    2.0 * PI / 3.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
    PI / 4.0,
];

/// The world's projection on nine spherical harmonics, per channel.
pub(super) struct Sh9(pub(super) [DVec3; 9]);

impl Sh9 {
    /// `sum L Y(w) dW` over every stored texel but the sources'.
    pub(super) fn project<T: FaceTexels + Sync>(world: &T, grid: &FaceGrid, skip: &[bool]) -> Sh9 {
        let n = grid.n;
        let g = n.div_ceil(LEAF);
        let rows: Vec<(CubeFace, usize)> = CubeFace::ALL
            .iter()
            .flat_map(|&f| (0..world.rows(f)).map(move |y| (f, y)))
            .collect();
        let c = rows
            .par_iter()
            .map(|&(face, y)| {
                let (omega, _) = grid.rows(y);
                let mut c = [DVec3::ZERO; 9];
                for x in 0..n {
                    if skip[face.index() * g * g + (y / LEAF) * g + x / LEAF] {
                        continue;
                    }
                    let l = world.stored(face, x, y).as_dvec3() * omega[grid.mirror(x)];
                    for (ck, yk) in c.iter_mut().zip(sh_basis(grid.dir(face, x, y))) {
                        *ck += l * yk;
                    }
                }
                c
            })
            .reduce(
                || [DVec3::ZERO; 9],
                |mut a, b| {
                    for (x, y) in a.iter_mut().zip(b) {
                        *x += y;
                    }
                    a
                },
            );
        Sh9(c)
    }

    /// `sum L max(0, n . w) dW` per channel as the nine coefficients give it.
    pub(super) fn irradiance(&self, n: DVec3) -> DVec3 {
        sh_basis(n)
            .iter()
            .zip(&self.0)
            .zip(SH_COSINE)
            .map(|((y, c), a)| *c * (a * y))
            .sum()
    }
}
