//! Sources: the world's brightest blocks (a sun) taken out and summed texel by texel at
//! each lookup, grouped into clusters whose cones a lookup tests first.

use std::f64::consts::PI;

use glam::{DMat3, DVec3};

use super::direct::{block_cone, Leaves, Node, Side};
use super::grid::FaceGrid;
use super::{DiffuseOptions, LEAF};
use crate::math::geom::CubeFace;
use crate::world::cubemap::FaceTexels;
use crate::world::mip::plane_solid_angle;

/// The sources' texels, a block's run padded with empty texels to a multiple of [`LANES`]:
/// directions and energies (radiance times solid angle) in single precision, laid out by
/// component so that a block's clamped-cosine sum runs [`LANES`] texels at a time.
#[derive(Clone, Debug, Default)]
pub(super) struct SourceTexels {
    pub(super) x: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) z: Vec<f32>,
    pub(super) r: Vec<f32>,
    pub(super) g: Vec<f32>,
    pub(super) b: Vec<f32>,
}

/// Texels a source sum takes at once.
pub(super) const LANES: usize = 8;

impl SourceTexels {
    pub(super) fn len(&self) -> usize {
        self.x.len()
    }

    pub(super) fn bytes(&self) -> usize {
        6 * std::mem::size_of_val(self.x.as_slice())
    }

    pub(super) fn push(&mut self, dir: DVec3, e: DVec3) {
        let (d, e) = (dir.as_vec3(), e.as_vec3());
        self.x.push(d.x);
        self.y.push(d.y);
        self.z.push(d.z);
        self.r.push(e.x);
        self.g.push(e.y);
        self.b.push(e.z);
    }

    /// Ends a block's run: empty texels up to a multiple of [`LANES`].
    pub(super) fn pad(&mut self) {
        while !self.len().is_multiple_of(LANES) {
            self.push(DVec3::ZERO, DVec3::ZERO);
        }
    }

    /// `sum e max(0, n . dir)` over texels `range` (a padded run), per channel.
    #[inline]
    pub(super) fn sum(&self, range: (u32, u32), n: DVec3) -> DVec3 {
        let (lo, hi) = (range.0 as usize, range.1 as usize);
        let n = n.as_vec3();
        let (mut ar, mut ag, mut ab) = ([0.0f32; LANES], [0.0f32; LANES], [0.0f32; LANES]);
        fn run(v: &[f32], lo: usize, hi: usize) -> std::slice::ChunksExact<'_, f32> {
            v[lo..hi].chunks_exact(LANES)
        }
        let dirs = run(&self.x, lo, hi)
            .zip(run(&self.y, lo, hi))
            .zip(run(&self.z, lo, hi));
        let energy = run(&self.r, lo, hi)
            .zip(run(&self.g, lo, hi))
            .zip(run(&self.b, lo, hi));
        for (((x, y), z), ((r, g), b)) in dirs.zip(energy) {
            for l in 0..LANES {
                let c = (n.x * x[l] + n.y * y[l] + n.z * z[l]).max(0.0);
                ar[l] += c * r[l];
                ag[l] += c * g[l];
                ab[l] += c * b[l];
            }
        }
        let total = |a: [f32; LANES]| a.iter().map(|&v| v as f64).sum::<f64>();
        DVec3::new(total(ar), total(ag), total(ab))
    }
}

/// A source block: its sums and cone, and its quarters ([`Sources::quarters`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct SourceBlock {
    pub(super) node: Node,
    pub(super) quarters: (u32, u32),
}

/// A quarter of a source block ([`LEAF`] / 2 texels a side): its first moment `m` (so that
/// `m n` is its texels' `sum e (n . w)`), its cone, and its texels. A block across a normal's
/// horizon tests its quarters, and sums texel by texel only those across it too.
#[derive(Clone, Copy, Debug)]
pub(super) struct Quarter {
    pub(super) m: DMat3,
    pub(super) axis: DVec3,
    pub(super) sin: f64,
    pub(super) texels: (u32, u32),
}

/// Source blocks near each other, tested as one against a normal's horizon.
#[derive(Clone, Copy, Debug)]
pub(super) struct Cluster {
    pub(super) m: DMat3,
    pub(super) axis: DVec3,
    pub(super) sin: f64,
    pub(super) blocks: (u32, u32),
}

/// The exact sources: bright blocks, stored texel by texel.
#[derive(Clone, Debug, Default)]
pub(super) struct Sources {
    pub(super) clusters: Vec<Cluster>,
    pub(super) blocks: Vec<SourceBlock>,
    pub(super) quarters: Vec<Quarter>,
    pub(super) texels: SourceTexels,
}

/// Source blocks whose axes lie within this angle (radians) of a cluster's first block join
/// that cluster.
pub(super) const CLUSTER_RADIUS: f64 = 0.05;

impl Sources {
    /// `sum L max(0, n . w) dW` over the sources, per channel (exactly what the reference
    /// sums over their texels).
    pub(super) fn sum(&self, n: DVec3) -> DVec3 {
        let mut t = DVec3::ZERO;
        for c in &self.clusters {
            let d = n.dot(c.axis);
            if d >= c.sin {
                t += c.m * n;
            } else if d > -c.sin {
                for b in &self.blocks[c.blocks.0 as usize..c.blocks.1 as usize] {
                    match b.node.side(n) {
                        Side::Above => t += b.node.m * n,
                        Side::Below => {}
                        Side::Across(_) => {
                            let (lo, hi) = (b.quarters.0 as usize, b.quarters.1 as usize);
                            for q in &self.quarters[lo..hi] {
                                let d = n.dot(q.axis);
                                if d >= q.sin {
                                    t += q.m * n;
                                } else if d > -q.sin {
                                    t += self.texels.sum(q.texels, n);
                                }
                            }
                        }
                    }
                }
            }
        }
        t
    }
}

/// Takes the sources out of `leaves` (their sums become zero there and `is_source` marks
/// them) and stores them.
pub(super) fn take_sources<T: FaceTexels>(
    world: &T,
    grid: &FaceGrid,
    leaves: &mut Leaves,
    opts: &DiffuseOptions,
    total: f64,
) -> Sources {
    let threshold = opts.source_fraction * total;
    let mean = total / (4.0 * PI);
    let (n, g) = (grid.n, leaves.g);
    let solid_angle = |i: usize| {
        let (by, bx) = ((i % (g * g)) / g, i % g);
        let c = |k: usize| 2.0 * (k * LEAF).min(n) as f64 / n as f64 - 1.0;
        plane_solid_angle(c(bx), c(by), c(bx + 1), c(by + 1))
    };
    let mut picked: Vec<(usize, f64)> = leaves
        .nodes
        .iter()
        .enumerate()
        .map(|(i, l)| (i, l.e_lum))
        .filter(|&(i, e)| {
            e > 0.0 && e >= threshold && e >= opts.source_contrast * mean * solid_angle(i)
        })
        .collect();
    picked.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    picked.truncate(opts.max_sources);

    // Cluster greedily, brightest first; then store the blocks cluster by cluster.
    let mut groups: Vec<(DVec3, Vec<usize>)> = Vec::new();
    for &(i, _) in &picked {
        let axis = leaves.nodes[i].axis;
        match groups
            .iter_mut()
            .find(|(a, _)| a.dot(axis) >= CLUSTER_RADIUS.cos())
        {
            Some((_, members)) => members.push(i),
            None => groups.push((axis, vec![i])),
        }
    }
    let mut sources = Sources::default();
    for (axis, members) in groups {
        let first = sources.blocks.len() as u32;
        let mut m = DMat3::ZERO;
        let mut reach = 0.0f64;
        for i in members {
            let node = leaves.nodes[i];
            let face = CubeFace::from_index(i / (g * g));
            let (by, bx) = ((i % (g * g)) / g, i % g);
            let q0 = sources.quarters.len() as u32;
            let half = LEAF / 2;
            for (qy, qx) in [(0, 0), (0, 1), (1, 0), (1, 1)] {
                let ys = by * LEAF + qy * half
                    ..(by * LEAF + (qy + 1) * half).min(n).min(world.rows(face));
                let xs = bx * LEAF + qx * half..(bx * LEAF + (qx + 1) * half).min(n);
                if ys.is_empty() || xs.is_empty() {
                    continue;
                }
                let t0 = sources.texels.len() as u32;
                let mut cols = [DVec3::ZERO; 3];
                for y in ys.clone() {
                    let (omega, _) = grid.rows(y);
                    for x in xs.clone() {
                        let e = world.stored(face, x, y).as_dvec3() * omega[grid.mirror(x)];
                        let w = grid.dir(face, x, y);
                        sources.texels.push(w, e);
                        cols[0] += e * w.x;
                        cols[1] += e * w.y;
                        cols[2] += e * w.z;
                    }
                }
                sources.texels.pad();
                let (axis, sin, _) = block_cone(face, n, xs, ys);
                sources.quarters.push(Quarter {
                    m: DMat3::from_cols(cols[0], cols[1], cols[2]),
                    axis,
                    sin,
                    texels: (t0, sources.texels.len() as u32),
                });
            }
            sources.blocks.push(SourceBlock {
                node,
                quarters: (q0, sources.quarters.len() as u32),
            });
            m += node.m;
            reach = reach.max(axis.dot(node.axis).clamp(-1.0, 1.0).acos() + node.cos.acos());
            leaves.nodes[i] = node.emptied();
            leaves.is_source[i] = true;
        }
        sources.clusters.push(Cluster {
            m,
            axis,
            // A cluster reaching past 90 degrees is never wholly on one side.
            sin: if reach < std::f64::consts::FRAC_PI_2 {
                reach.sin()
            } else {
                2.0
            },
            blocks: (first, sources.blocks.len() as u32),
        });
    }
    sources
}
