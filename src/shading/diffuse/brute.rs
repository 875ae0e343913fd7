//! The reference sum, texel by texel: every stored texel for every normal.

use glam::DVec3;
use rayon::prelude::*;

use super::grid::FaceGrid;
use super::LEAF;
use crate::math::geom::CubeFace;
use crate::world::cubemap::FaceTexels;

/// Normals a brute-force task sums together, sharing each texel row it reads.
pub(super) const BRUTE_BATCH: usize = 32;

/// `sum L max(0, n . w) dW` per channel at each unit normal, over every stored texel but
/// those of the leaves `skip` marks. The only shortcut: a face wholly below a normal's
/// horizon (all four corners) is passed over, which changes no sum.
pub(super) fn brute_sums<T: FaceTexels + Sync>(
    world: &T,
    grid: &FaceGrid,
    normals: &[DVec3],
    skip: Option<&[bool]>,
) -> Vec<DVec3> {
    let n = grid.n;
    let g = n.div_ceil(LEAF);
    let skipped = |face: CubeFace, x: usize, y: usize| {
        skip.is_some_and(|s| s[face.index() * g * g + (y / LEAF) * g + x / LEAF])
    };
    normals
        .par_chunks(BRUTE_BATCH)
        .flat_map_iter(|batch| {
            let mut sums = vec![DVec3::ZERO; batch.len()];
            // One row's L dW / r, channel by channel, read by every normal of the batch.
            let mut row = [vec![0.0; n], vec![0.0; n], vec![0.0; n]];
            for face in CubeFace::ALL {
                let corners = [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)]
                    .map(|(a, b)| face.normal() + face.right() * a + face.down() * b);
                let seen: Vec<usize> = (0..batch.len())
                    .filter(|&k| corners.iter().any(|c| batch[k].dot(*c) > 0.0))
                    .collect();
                if seen.is_empty() {
                    continue;
                }
                let axes: Vec<(f64, f64, f64)> =
                    seen.iter().map(|&k| face.components(batch[k])).collect();
                for y in 0..world.rows(face) {
                    let (_, weight) = grid.rows(y);
                    for x in 0..n {
                        let lw = if skipped(face, x, y) {
                            DVec3::ZERO
                        } else {
                            world.stored(face, x, y).as_dvec3() * weight[grid.mirror(x)]
                        };
                        (row[0][x], row[1][x], row[2][x]) = (lw.x, lw.y, lw.z);
                    }
                    let b = grid.coord[y];
                    for (&k, &(nn, nr, nd)) in seen.iter().zip(&axes) {
                        sums[k] += row_sum(&row, &grid.coord, nn + nd * b, nr);
                    }
                }
            }
            sums
        })
        .collect()
}

/// `sum_x row[x] max(0, c + slope a[x])` per channel, in four interleaved partial sums (so
/// that the loop vectorises; f64 throughout).
#[inline]
pub(super) fn row_sum(row: &[Vec<f64>; 3], a: &[f64], c: f64, slope: f64) -> DVec3 {
    const K: usize = 4;
    let mut acc = [[0.0f64; K]; 3];
    let chunks = a.len() / K;
    for i in 0..chunks {
        let base = i * K;
        let mut w = [0.0f64; K];
        for j in 0..K {
            w[j] = (c + slope * a[base + j]).max(0.0);
        }
        for (ch, sums) in acc.iter_mut().enumerate() {
            let r = &row[ch][base..base + K];
            for j in 0..K {
                sums[j] += r[j] * w[j];
            }
        }
    }
    let mut t = [0.0f64; 3];
    for (ch, sums) in acc.iter().enumerate() {
        t[ch] = sums.iter().sum();
        for x in chunks * K..a.len() {
            t[ch] += row[ch][x] * (c + slope * a[x]).max(0.0);
        }
    }
    DVec3::from_array(t)
}
