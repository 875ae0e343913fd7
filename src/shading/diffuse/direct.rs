//! The Direct method: exact first moments over a quadtree of texel blocks, refined only
//! across the normal's horizon until the interval each sum lies in is narrow enough.

use std::f64::consts::{FRAC_1_PI, PI};
use std::ops::Range;

use glam::{DMat3, DVec3};
use rayon::prelude::*;

use super::grid::FaceGrid;
use super::{LEAF, LUMINANCE};
use crate::math::geom::CubeFace;
use crate::world::cubemap::FaceTexels;

/// Sums of one block of texels: `e = sum L dW` per channel and the first moments as a matrix
/// `m` whose rows are the channels' `sum L w dW`, so that `m * n` is the block's
/// `sum L (n . w) dW` per channel; the same in luminance (`m_lum . n`, `e_lum`). A cone
/// (unit axis, sine and cosine of the half-angle) holds every texel of the block.
#[derive(Clone, Copy, Debug)]
pub(super) struct Node {
    pub(super) m: DMat3,
    pub(super) e: DVec3,
    pub(super) m_lum: DVec3,
    pub(super) e_lum: f64,
    pub(super) axis: DVec3,
    pub(super) sin: f64,
    pub(super) cos: f64,
}

/// Where a block lies against the horizon of a normal.
pub(super) enum Side {
    Above,
    Below,
    /// Straddling, with `n . axis`.
    Across(f64),
}

impl Node {
    /// No texels (glam's `DMat3::default()` is the identity, so this is written out).
    const EMPTY: Node = Node {
        m: DMat3::ZERO,
        e: DVec3::ZERO,
        m_lum: DVec3::ZERO,
        e_lum: 0.0,
        axis: DVec3::Y,
        sin: 0.0,
        cos: 1.0,
    };

    /// A block of sums `m`, `e` in the cone `(axis, sin, cos)`.
    pub(super) fn new(m: DMat3, e: DVec3, (axis, sin, cos): (DVec3, f64, f64)) -> Node {
        Node {
            m,
            e,
            m_lum: m.transpose() * LUMINANCE,
            e_lum: LUMINANCE.dot(e),
            axis,
            sin,
            cos,
        }
    }

    /// The same block with no radiance.
    pub(super) fn emptied(self) -> Node {
        Node {
            m: DMat3::ZERO,
            e: DVec3::ZERO,
            m_lum: DVec3::ZERO,
            e_lum: 0.0,
            ..self
        }
    }

    #[inline]
    pub(super) fn side(&self, n: DVec3) -> Side {
        let t = n.dot(self.axis);
        if t >= self.sin {
            Side::Above
        } else if t <= -self.sin {
            Side::Below
        } else {
            Side::Across(t)
        }
    }

    /// The range of `n . w` over the cone, for `t = n . axis`, and the sine of the angle
    /// between `n` and the axis.
    #[inline]
    pub(super) fn dot_range(&self, t: f64) -> (f64, f64, f64) {
        let s_alpha = (1.0 - t * t).max(0.0).sqrt();
        let lo = if t <= -self.cos {
            -1.0
        } else {
            t * self.cos - s_alpha * self.sin
        };
        let hi = if t >= self.cos {
            1.0
        } else {
            t * self.cos + s_alpha * self.sin
        };
        (lo, hi, s_alpha)
    }
}

/// Where a straddling block's `sum L max(0, n . w) dW` lies, given its linear part
/// `lin = n . M`, its `E` and the range `[lo, hi]` of `n . w` over its cone: in
/// `[max(0, lin), min(lin + E max(0, -lo), E max(0, hi))]`, rigorously.
#[inline]
pub(super) fn clip_interval(lin: f64, e: f64, lo: f64, hi: f64) -> (f64, f64) {
    let low = lin.max(0.0);
    (
        low,
        (lin + e * (-lo).max(0.0)).min(e * hi.max(0.0)).max(low),
    )
}

/// Radius of the uniform disc standing for a straddling block, as a fraction of its cone's
/// half-angle. A square's second moment would give sqrt(2/3) = 0.82 of its half-diagonal,
/// but blocks away from a face's centre are skewed quadrilaterals, narrower than the cone
/// through their farthest corner; on the measured worlds the estimates' bias changes sign
/// between 0.65 and 0.75 (Direct's error at the stored normals, tolerance 1e-2: studio
/// +0.11% at 0.82, +0.04% at 0.65; courtyard -0.05% at 0.65, +0.05% at 0.7), so 0.7.
pub(super) const DISC_RADIUS: f64 = 0.7;

/// `E[max(0, -(u + x))]` for x distributed as the projection of a uniform unit disc onto a
/// line (the semicircle law): the part of a disc's linear function that clipping at zero
/// removes, per unit of spread. 0 for u >= 1, -u for u <= -1.
pub(super) fn clip_mean(u: f64) -> f64 {
    if u >= 1.0 {
        return 0.0;
    }
    if u <= -1.0 {
        return -u;
    }
    // By symmetry the integral over x > u of (x - u) (2 / pi) sqrt(1 - x^2).
    let s = (1.0 - u * u).sqrt();
    (2.0 / PI) * (s * s * s / 3.0 - u * (u.acos() - u * s) / 2.0)
}

/// [`clip_mean`] tabulated over [-1, 1] and read linearly (the traversal reads it for
/// every accepted block and channel; the table is within 2e-5 of it, far inside what the
/// disc model itself is off by).
pub(super) struct ClipTable(pub(super) Vec<f64>);

impl ClipTable {
    const STEPS: usize = 256;

    pub(super) fn new() -> ClipTable {
        ClipTable(
            (0..=Self::STEPS)
                .map(|i| clip_mean(-1.0 + 2.0 * i as f64 / Self::STEPS as f64))
                .collect(),
        )
    }

    #[inline]
    pub(super) fn get(&self, u: f64) -> f64 {
        if u >= 1.0 {
            return 0.0;
        }
        if u <= -1.0 {
            return -u;
        }
        let x = (u + 1.0) * 0.5 * Self::STEPS as f64;
        let i = (x as usize).min(Self::STEPS - 1);
        let f = x - i as f64;
        self.0[i] + (self.0[i + 1] - self.0[i]) * f
    }

    /// A straddling block's estimated `sum L max(0, n . w) dW` per channel, given `n . w`'s
    /// range `[lo, hi]` over its cone and `lum`, the luminance of its linear part: the block
    /// taken as a uniform disc of the cone's spread across the horizon, the clipped fraction
    /// found from luminance and applied to each channel, and each kept inside its rigorous
    /// interval ([`clip_interval`]).
    #[inline]
    pub(super) fn estimate(
        &self,
        node: &Node,
        n: DVec3,
        (lo, hi, s_alpha): (f64, f64, f64),
        lum: f64,
    ) -> DVec3 {
        let lin = node.m * n;
        let spread = DISC_RADIUS * node.sin * s_alpha;
        let clipped = if node.e_lum > 0.0 && spread > 0.0 {
            spread * self.get(lum / (node.e_lum * spread))
        } else {
            (-lo).max(0.0)
        };
        let low = lin.max(DVec3::ZERO);
        let high = (lin + node.e * (-lo).max(0.0))
            .min(node.e * hi.max(0.0))
            .max(low);
        (lin + node.e * clipped).clamp(low, high)
    }
}

/// The quadtree's leaves (blocks of [`LEAF`]^2 texels, fewer at the edges of faces whose
/// edge is no multiple of it), and which of them were taken out as sources.
pub(super) struct Leaves {
    /// Blocks per face side.
    pub(super) g: usize,
    /// Indexed face * g * g + by * g + bx.
    pub(super) nodes: Vec<Node>,
    pub(super) is_source: Vec<bool>,
}

impl Leaves {
    pub(super) fn total_luminance(&self) -> f64 {
        self.nodes.iter().map(|l| l.e_lum).sum()
    }

    /// Bands 0 and 1 of D of what the leaves hold, exactly: with `E = sum L dW` and
    /// `M = sum L w dW`, the world's projection on them is `L(w) = E / (4 pi) + (3 / (4 pi))
    /// M . w`, whose D is `E / (4 pi) + (2 / 3) (3 / (4 pi)) M . n`; returned as
    /// `(E / (4 pi), M / (2 pi))`.
    pub(super) fn linear(&self) -> (DVec3, DMat3) {
        let e: DVec3 = self.nodes.iter().map(|l| l.e).sum();
        let m = self.nodes.iter().fold(DMat3::ZERO, |a, l| a + l.m);
        (e / (4.0 * PI), m * (0.5 * FRAC_1_PI))
    }
}

/// The cone of the block of texels `[x0, x1) x [y0, y1)` of `face` of a cube of edge `n`:
/// centred on the block's middle, through its farthest corner. The block is a convex
/// spherical quadrilateral (a gnomonic image of a rectangle), so a cap of under 90 degrees
/// through its corners holds all of it.
pub(super) fn block_cone(
    face: CubeFace,
    n: usize,
    x: Range<usize>,
    y: Range<usize>,
) -> (DVec3, f64, f64) {
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let (a0, a1, b0, b1) = (c(x.start), c(x.end), c(y.start), c(y.end));
    let dir = |a: f64, b: f64| (face.normal() + face.right() * a + face.down() * b).normalize();
    let axis = dir(0.5 * (a0 + a1), 0.5 * (b0 + b1));
    let cos = [dir(a0, b0), dir(a1, b0), dir(a0, b1), dir(a1, b1)]
        .iter()
        .map(|d| axis.dot(*d))
        .fold(1.0f64, f64::min);
    // A hair wider than the corners, against rounding.
    let cos = (cos - 1e-12).clamp(-1.0, 1.0);
    (axis, (1.0 - cos * cos).sqrt(), cos)
}

/// The leaf blocks' sums, from every stored texel (in parallel over rows of blocks).
pub(super) fn build_leaves<T: FaceTexels + Sync>(world: &T, grid: &FaceGrid) -> Leaves {
    let n = grid.n;
    let g = n.div_ceil(LEAF);
    let mut nodes = vec![Node::EMPTY; 6 * g * g];
    nodes
        .par_chunks_mut(g.max(1))
        .enumerate()
        .for_each(|(row, out)| {
            let face = CubeFace::from_index(row / g);
            let by = row % g;
            let ys = by * LEAF..((by + 1) * LEAF).min(n);
            // Per block: sum L dW, and in the face's axes sum L (dW / r) times a, b and 1.
            let mut acc = vec![[DVec3::ZERO; 4]; g];
            // Row y's dW, dW / r and a dW / r, column by column.
            let mut weights = vec![[0.0f64; 3]; n];
            for y in ys.start..ys.end.min(world.rows(face)) {
                let (omega, weight) = grid.rows(y);
                for (x, w) in weights.iter_mut().enumerate() {
                    let q = grid.mirror(x);
                    *w = [omega[q], weight[q], weight[q] * grid.coord[x]];
                }
                for (bx, (a, ws)) in acc.iter_mut().zip(weights.chunks(LEAF)).enumerate() {
                    let (mut e, mut s, mut sa) = (DVec3::ZERO, DVec3::ZERO, DVec3::ZERO);
                    for (x, w) in (bx * LEAF..).zip(ws) {
                        let l = world.stored(face, x, y).as_dvec3();
                        e += l * w[0];
                        s += l * w[1];
                        sa += l * w[2];
                    }
                    a[0] += e;
                    a[1] += sa;
                    a[2] += s * grid.coord[y];
                    a[3] += s;
                }
            }
            for (bx, (node, a)) in out.iter_mut().zip(&acc).enumerate() {
                let cone = block_cone(face, n, bx * LEAF..((bx + 1) * LEAF).min(n), ys.clone());
                *node = Node::new(moments(face, a[1], a[2], a[3]), a[0], cone);
            }
        });
    Leaves {
        g,
        is_source: vec![false; nodes.len()],
        nodes,
    }
}

/// The moment matrix of per-channel sums along a face's right (`a`), down (`b`) and normal
/// (`c`) axes: row k is channel k's moment in world axes.
pub(super) fn moments(face: CubeFace, a: DVec3, b: DVec3, c: DVec3) -> DMat3 {
    let (r, d, nrm) = (face.right(), face.down(), face.normal());
    DMat3::from_cols(
        a * r.x + b * d.x + c * nrm.x,
        a * r.y + b * d.y + c * nrm.y,
        a * r.z + b * d.z + c * nrm.z,
    )
}

/// One level of the quadtree.
pub(super) struct TreeLevel {
    /// Blocks per face side.
    pub(super) g: usize,
    /// Indexed face * g * g + by * g + bx.
    pub(super) nodes: Vec<Node>,
}

/// The quadtree of block sums: level 0 the leaves, each level above merging 2 x 2 blocks,
/// up to whole faces.
pub(super) struct Tree {
    pub(super) levels: Vec<TreeLevel>,
    /// The level a traversal starts from: the coarsest with at least 4 x 4 blocks a face
    /// (blocks of under 45 degrees, whose sums give a useful first lower bound of D).
    pub(super) start: usize,
}

impl Tree {
    pub(super) fn build(leaves: Leaves, grid: &FaceGrid) -> Tree {
        let n = grid.n;
        let mut levels = vec![TreeLevel {
            g: leaves.g,
            nodes: leaves.nodes,
        }];
        let mut span = LEAF;
        while levels.last().is_some_and(|l| l.g > 1) {
            let below = levels.last().expect("non-empty");
            let g = below.g.div_ceil(2);
            span *= 2;
            let nodes: Vec<Node> = (0..6 * g * g)
                .into_par_iter()
                .map(|i| {
                    let face = CubeFace::from_index(i / (g * g));
                    let (by, bx) = ((i % (g * g)) / g, i % g);
                    let (mut m, mut e) = (DMat3::ZERO, DVec3::ZERO);
                    for (cx, cy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let (x, y) = (2 * bx + cx, 2 * by + cy);
                        if x < below.g && y < below.g {
                            let c =
                                &below.nodes[face.index() * below.g * below.g + y * below.g + x];
                            m += c.m;
                            e += c.e;
                        }
                    }
                    let xs = bx * span..((bx + 1) * span).min(n);
                    let ys = by * span..((by + 1) * span).min(n);
                    Node::new(m, e, block_cone(face, n, xs, ys))
                })
                .collect();
            levels.push(TreeLevel { g, nodes });
        }
        let start = levels.iter().rposition(|l| l.g >= 4).unwrap_or(0);
        Tree { levels, start }
    }
}

/// Direct's traversal for one world.
pub(super) struct Direct<'a, T> {
    pub(super) world: &'a T,
    pub(super) grid: &'a FaceGrid,
    pub(super) tree: &'a Tree,
    pub(super) tolerance: f64,
    /// Luminance below which the budget stops shrinking.
    pub(super) floor: f64,
    pub(super) clip: ClipTable,
}

impl<T: FaceTexels> Direct<'_, T> {
    /// `sum L max(0, n . w) dW` per channel over the world less its sources, for unit `n`;
    /// `sources` is the sources' part, which counts towards D's lower bound.
    pub(super) fn sum(&self, n: DVec3, sources: DVec3) -> DVec3 {
        let start = &self.tree.levels[self.tree.start];
        let mut exact = DVec3::ZERO;
        let mut low = LUMINANCE.dot(sources);
        let mut stack: Vec<(usize, usize)> = Vec::with_capacity(256);
        // First pass: what lies wholly above, and a lower bound of D from the rest.
        for (i, node) in start.nodes.iter().enumerate() {
            match node.side(n) {
                Side::Above => exact += node.m * n,
                Side::Below => {}
                Side::Across(_) => {
                    low += node.m_lum.dot(n).max(0.0);
                    stack.push((self.tree.start, i));
                }
            }
        }
        low += LUMINANCE.dot(exact);
        // Each straddling block may err by the budget times its angular radius over pi:
        // the blocks across a horizon have radii summing to about pi.
        let share = self.tolerance * low.max(self.floor) * FRAC_1_PI;
        let mut approx = DVec3::ZERO;
        while let Some((k, i)) = stack.pop() {
            let level = &self.tree.levels[k];
            let node = &level.nodes[i];
            let t = match node.side(n) {
                Side::Above => {
                    exact += node.m * n;
                    continue;
                }
                Side::Below => continue,
                Side::Across(t) => t,
            };
            let range = node.dot_range(t);
            let lum = node.m_lum.dot(n);
            let (low, high) = clip_interval(lum, node.e_lum, range.0, range.1);
            if high - low <= 2.0 * share * node.sin {
                approx += self.clip.estimate(node, n, range, lum);
                continue;
            }
            let g = level.g;
            let (face, by, bx) = (i / (g * g), (i % (g * g)) / g, i % g);
            if k == 0 {
                exact += self.leaf_exact(n, CubeFace::from_index(face), bx, by);
                continue;
            }
            let below = &self.tree.levels[k - 1];
            for (cx, cy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (x, y) = (2 * bx + cx, 2 * by + cy);
                if x < below.g && y < below.g {
                    stack.push((k - 1, face * below.g * below.g + y * below.g + x));
                }
            }
        }
        exact + approx
    }

    /// The texels of leaf (bx, by) of `face`, summed one by one.
    pub(super) fn leaf_exact(&self, n: DVec3, face: CubeFace, bx: usize, by: usize) -> DVec3 {
        let g = self.grid;
        let (nn, nr, nd) = face.components(n);
        let mut t = DVec3::ZERO;
        for y in by * LEAF..((by + 1) * LEAF).min(g.n).min(self.world.rows(face)) {
            let (_, weight) = g.rows(y);
            let c = nn + nd * g.coord[y];
            for x in bx * LEAF..((bx + 1) * LEAF).min(g.n) {
                let lin = c + nr * g.coord[x];
                if lin > 0.0 {
                    t += self.world.stored(face, x, y).as_dvec3() * (weight[g.mirror(x)] * lin);
                }
            }
        }
        t
    }
}
