//! [`Bvh`]: a bounding volume hierarchy over a [`TriMesh`], built once per mesh, and the closest
//! (and any) ray hit against it.
//!
//! Layout. The hierarchy is binary. A node is 32 bytes: its box (six floats) and a [`Link`]
//! (an index and a count). The two children of an interior node share one 64-byte
//! [`NodePair`], one cache line, with their boxes stored by axis, so that one 4-wide slab test
//! (`Vec4`, SSE on x86_64) decides both children. Pairs are stored in depth-first order (a
//! node's left subtree follows it); pair 0 holds the root. A leaf holds one to four triangles,
//! stored in leaf order as one [`Packet`]: the vertices of four triangles in structure-of-arrays
//! lanes, so a leaf is one 4-wide triangle test; lanes a leaf does not fill repeat its last
//! triangle. The original triangle index of every lane is kept beside the packets, read for the
//! final hit only.
//!
//! Build. Binned SAH over triangle centroids (16 bins on each axis, one per triangle for
//! smaller ranges), with an explicit task stack (no recursion). A range of more than four
//! triangles is always split; four or fewer become a leaf unless SAH says two leaves are
//! cheaper. Where SAH finds no split (all centroids in one bin, or all equal) or the tree is
//! already [`SAH_LEVELS`] deep, the range is split at its median along the longest centroid
//! axis, which halves it, so no path is longer than [`MAX_LEVELS`] and building is O(n log n)
//! whatever the input (identical, zero-area or coplanar triangles included). Triangles with an
//! index out of range or a non-finite vertex are left out: no ray can hit them. Every node box
//! is padded outwards by a millionth of its coordinates' size plus a millionth of the mesh's
//! size (why: see "Zero direction components" below).
//!
//! Ray-triangle test. Watertight (Woop, Benthin and Wald 2013, "Watertight Ray/Triangle
//! Intersection", JCGT 2(1)), four triangles at once: the triangles are translated to the ray
//! origin, their axes permuted so the ray runs along the largest component of its direction,
//! and sheared onto that axis; three 2-D edge functions then decide inside/outside with the
//! same products for both triangles sharing an edge, so a ray through a shared edge or vertex
//! hits at least one of them. Where an edge function rounds to exactly zero it is recomputed in
//! `f64` (exact products), as the paper does. Triangles are two-sided (a hit from behind
//! counts; the shader decides). Hits are at `t` in the open interval `(0, t_max)`, `t` in
//! units of `dir` (`p = origin + t dir`; `dir` need not be unit length).
//!
//! Ray-box test. Slabs with a per-ray inverse direction; the far distance is multiplied by
//! `1 + 4 ulp`, which covers the rounding of the two operations that give each slab distance
//! (Ize 2013, "Robust BVH Ray Traversal"), so boxes are never missed through rounding.
//! Traversal is ordered (the nearer child first; the farther one is pushed with its entry
//! distance and skipped when popped beyond the closest hit so far) and its stack is an array on
//! the machine stack: no allocation per ray. That array is left uninitialised (the one
//! `unsafe` here, two reads of entries known to be written), since clearing it on every ray
//! cost about a tenth of the primary-ray rate.
//!
//! Zero direction components. `1 / 0 = inf` would give `0 * inf = NaN` in the slab test for a
//! ray whose origin lies on a box's plane. So a component smaller than `2^-50` times the largest
//! one (zero in particular) is replaced, for the box test only, by `±2^-50` times the largest
//! (the sign of the zero is kept): the inverse is then finite, a product is never NaN, and the
//! box test sees a ray that leaves the true one by less than `1e-15` of the distance travelled.
//! A ray lying exactly in a box's face plane would still leave that (unpadded) box at `t = 0`;
//! the padding puts such an origin strictly inside, and the replaced component is so small that
//! the ray stays inside for `10^9` mesh sizes. The triangle test uses the true direction.

use std::mem::MaybeUninit;

use glam::{BVec4A, Vec3, Vec3A, Vec4};

use super::mesh::TriMesh;

/// Centroid bins per axis for the SAH.
const BINS: usize = 16;
/// Triangles per leaf at most: one packet.
const MAX_LEAF: usize = 4;
/// Levels (node pairs from the top) split by SAH; deeper ones halve their range (median).
const SAH_LEVELS: usize = 40;
/// The most pairs a ray steps through from the top to a leaf: [`SAH_LEVELS`], then median
/// levels, each halving the range, down from fewer than 2^32 triangles to a leaf of at most
/// four (at most 30 halvings), and the leaf's own pair. A step pushes at most one node on the
/// traversal stack, and the top pair none, so this bounds the stack too.
const MAX_LEVELS: usize = SAH_LEVELS + 31;
/// SAH costs, relative to one 4-wide triangle test: a step down (one 4-wide box test).
const COST_STEP: f32 = 0.6;
/// Scale on the far slab distance: `1 + 2 gamma_3` of Ize (2013), rounded up to 4 ulp.
const ROBUST_FAR: f32 = 1.0 + 4.0 * f32::EPSILON;
/// Relative floor on a direction component for the box test (see the module notes).
const MIN_DIR_FRACTION: f32 = 1.0 / (1u64 << 50) as f32;
/// Node boxes are padded by this fraction of their coordinates' size and of the mesh's size.
const PAD: f32 = 1e-6;

/// What a node holds: its children (`count == 0`; `index` of their [`NodePair`]) or its
/// triangles (`count` of them, 1 to 4, in [`Packet`] `index`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Link {
    index: u32,
    count: u32,
}

/// The two children of an interior node: two 32-byte nodes (a box of six floats and a
/// [`Link`] each) in one 64-byte cache line, the boxes stored by axis so that one 4-wide slab
/// test covers both: `x` is `[lo.x of child 0, lo.x of child 1, hi.x of child 0, hi.x of
/// child 1]`, and so on.
#[derive(Clone, Copy, Debug, Default)]
#[repr(C, align(64))]
struct NodePair {
    x: Vec4,
    y: Vec4,
    z: Vec4,
    link: [Link; 2],
}

impl NodePair {
    fn set(&mut self, side: usize, lo: Vec3A, hi: Vec3A, link: Link) {
        for (axis, v) in [&mut self.x, &mut self.y, &mut self.z]
            .into_iter()
            .enumerate()
        {
            v[side] = lo[axis];
            v[side + 2] = hi[axis];
        }
        self.link[side] = link;
    }

    #[cfg(test)]
    fn bounds(&self, side: usize) -> (Vec3, Vec3) {
        let at = |l: usize| Vec3::new(self.x[l], self.y[l], self.z[l]);
        (at(side), at(side + 2))
    }
}

/// Four triangles for one 4-wide test: `v[vertex][axis]` holds that coordinate of the four
/// triangles in its lanes.
#[derive(Clone, Copy, Debug)]
struct Packet {
    v: [[Vec4; 3]; 3],
}

/// The closest hit of a ray: distance, triangle, and barycentrics of vertices 1 and 2 (the hit
/// point is `(1 - u - v) p0 + u p1 + v p2`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriHit {
    /// Distance along the ray in units of its direction: `origin + t dir`.
    pub t: f32,
    /// Index into the mesh's `triangles`.
    pub triangle: u32,
    pub u: f32,
    pub v: f32,
}

/// A bounding volume hierarchy over one mesh's triangles (see the module notes).
///
/// Pair 0 is the top: the root at side 0 and, at side 1, a box that no ray enters (a point at
/// `+inf`: on every axis its slab distances are both `+inf` or both `-inf`, so either the entry
/// distance is `+inf` or the exit is `-inf`). So traversal starts with the top pair like any
/// other step, and the root's own box test is part of it.
#[derive(Clone, Debug)]
pub struct Bvh {
    /// Depth-first: a pair's left child's subtree follows it. Empty for a mesh without
    /// triangles.
    pairs: Vec<NodePair>,
    /// In leaf order.
    packets: Vec<Packet>,
    /// The mesh's triangle index of each packet lane.
    ids: Vec<[u32; 4]>,
    /// The most pairs on a path from the top to a leaf.
    levels: usize,
    /// Exact (unpadded) bounds of the triangles.
    lo: Vec3,
    hi: Vec3,
}

/// What a ray brings to box tests, computed once per ray: origin and finite inverse direction
/// (see the module notes), each coordinate in all four lanes.
struct BoxRay {
    origin: [Vec4; 3],
    inv_dir: [Vec4; 3],
}

impl BoxRay {
    /// `None` for a non-finite origin or direction, or a zero direction.
    #[inline(always)]
    fn new(origin: Vec3, dir: Vec3) -> Option<BoxRay> {
        let largest = dir.abs().max_element();
        if !(origin.is_finite() && largest.is_finite() && largest > 0.0) {
            return None;
        }
        let (dir, floor) = (Vec3A::from(dir), Vec3A::splat(largest * MIN_DIR_FRACTION));
        let safe = Vec3A::select(dir.abs().cmplt(floor), floor.copysign(dir), dir);
        Some(BoxRay {
            origin: origin.to_array().map(Vec4::splat),
            inv_dir: safe.recip().to_array().map(Vec4::splat),
        })
    }

    /// Which children of `pair` the ray enters before `best` (bit 0 for child 0, bit 1 for
    /// child 1), and the entry distances (lanes 0 and 1).
    #[inline(always)]
    fn enter(&self, pair: &NodePair, best: f32) -> (u32, Vec4) {
        use glam::Vec4Swizzles;
        let [ox, oy, oz] = self.origin;
        let [ix, iy, iz] = self.inv_dir;
        // Slab distances, [lo0, lo1, hi0, hi1] per axis; each against its other half gives
        // the near (min) and far (max) distances of both children in lanes 0 and 1.
        let tx = (pair.x - ox) * ix;
        let ty = (pair.y - oy) * iy;
        let tz = (pair.z - oz) * iz;
        let (sx, sy, sz) = (tx.zwxy(), ty.zwxy(), tz.zwxy());
        let near = tx.min(sx).max(ty.min(sy)).max(tz.min(sz)).max(Vec4::ZERO);
        let far = tx.max(sx).min(ty.max(sy)).min(tz.max(sz)) * ROBUST_FAR;
        let hit = near.cmple(far) & near.cmplt(Vec4::splat(best));
        (hit.bitmask() & 3, near)
    }
}

/// What a ray brings to the watertight triangle test, computed once per ray at its first
/// leaf.
struct TriRay {
    /// Axis permutation: the ray runs along `k[2]`.
    k: [usize; 3],
    /// Origin coordinates along `k[0]`, `k[1]`, `k[2]`, in all lanes.
    origin_k: [Vec4; 3],
    /// Shear: `d[kx] / d[kz]`, `d[ky] / d[kz]`, `1 / d[kz]`, in all lanes.
    shear: [Vec4; 3],
}

impl TriRay {
    fn new(origin: Vec3, dir: Vec3) -> TriRay {
        // kz the largest component, kx and ky the next in cyclic order, swapped when d[kz] is
        // negative so the winding is kept.
        let a = dir.abs();
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if dir[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = dir[kz];
        TriRay {
            k: [kx, ky, kz],
            origin_k: [origin[kx], origin[ky], origin[kz]].map(Vec4::splat),
            shear: [dir[kx] / dz, dir[ky] / dz, 1.0 / dz].map(Vec4::splat),
        }
    }

    /// The edge functions `U`, `V`, `W` (weights of vertices 0, 1, 2, times the determinant)
    /// and the scaled distance `T` (`t = T / det`, `det = U + V + W`) of the four triangles of
    /// `p`.
    #[inline(always)]
    fn edge_functions(&self, p: &Packet) -> [Vec4; 4] {
        let [kx, ky, kz] = self.k;
        let [ox, oy, oz] = self.origin_k;
        let [sx, sy, sz] = self.shear;
        // Vertices relative to the origin, permuted, and sheared onto the ray's axis.
        let sheared = |v: &[Vec4; 3]| {
            let z = v[kz] - oz;
            (v[kx] - ox - sx * z, v[ky] - oy - sy * z, sz * z)
        };
        let (ax, ay, az) = sheared(&p.v[0]);
        let (bx, by, bz) = sheared(&p.v[1]);
        let (cx, cy, cz) = sheared(&p.v[2]);
        let mut u = cx * by - cy * bx;
        let mut v = ax * cy - ay * cx;
        let mut w = bx * ay - by * ax;
        // An edge function that rounds to zero is decided exactly: f32 products are exact in
        // f64. Rare (rays through edges and vertices).
        let zero = Vec4::ZERO;
        if (u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero)).any() {
            [u, v, w] = exact_edge_functions([ax, ay, bx, by, cx, cy]);
        }
        let t = u * az + v * bz + w * cz;
        [u, v, w, t]
    }

    /// The distance to each of the four triangles of `p` hit in `(0, best)`; infinity in the
    /// other lanes.
    #[inline(always)]
    fn hit(&self, p: &Packet, best: f32) -> Vec4 {
        let [u, v, w, t] = self.edge_functions(p);
        let zero = Vec4::ZERO;
        let negative = u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero);
        let positive = u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero);
        let det = u + v + w;
        // Lanes with det == 0 divide by zero here; they are masked out below.
        let t = t / det;
        let hit: BVec4A =
            !(negative & positive) & det.cmpne(zero) & t.cmpgt(zero) & t.cmplt(Vec4::splat(best));
        Vec4::select(hit, t, Vec4::INFINITY)
    }

    /// Barycentrics `(u, v)` of vertices 1 and 2 in `lane` of `p`.
    fn barycentrics(&self, p: &Packet, lane: usize) -> (f32, f32) {
        let [u, v, w, _] = self.edge_functions(p).map(|e| e.to_array()[lane]);
        let det = u + v + w;
        (v / det, w / det)
    }
}

/// The edge functions of [`TriRay::edge_functions`] in `f64`, for all four lanes.
#[cold]
#[inline(never)]
fn exact_edge_functions(c: [Vec4; 6]) -> [Vec4; 3] {
    let [ax, ay, bx, by, cx, cy] = c.map(|v| v.to_array().map(f64::from));
    let f = |px: [f64; 4], py: [f64; 4], qx: [f64; 4], qy: [f64; 4]| {
        Vec4::from_array(std::array::from_fn(|i| {
            (px[i] * qy[i] - py[i] * qx[i]) as f32
        }))
    };
    [f(cx, cy, bx, by), f(ax, ay, cx, cy), f(bx, by, ax, ay)]
}

/// A node of the tree being built: where it goes (`pair * 2 + side`), its triangles
/// `order[start..end]`, and how many pairs are above it.
struct Task {
    slot: u32,
    start: usize,
    end: usize,
    levels: usize,
}

/// An axis-aligned box under construction.
#[derive(Clone, Copy)]
struct Aabb {
    lo: Vec3A,
    hi: Vec3A,
}

impl Aabb {
    const EMPTY: Aabb = Aabb {
        lo: Vec3A::INFINITY,
        hi: Vec3A::NEG_INFINITY,
    };

    #[inline(always)]
    fn grow(&mut self, lo: Vec3A, hi: Vec3A) {
        self.lo = self.lo.min(lo);
        self.hi = self.hi.max(hi);
    }

    /// Half the surface area (zero for an empty box).
    fn half_area(&self) -> f32 {
        let d = (self.hi - self.lo).max(Vec3A::ZERO);
        d.x * d.y + d.y * d.z + d.z * d.x
    }
}

/// The triangles as the builder sees them.
struct Prims {
    lo: Vec<Vec3A>,
    hi: Vec<Vec3A>,
    centroid: Vec<Vec3A>,
}

/// The best SAH split of a range: along `axis`, bins below `plane` to the left.
struct Split {
    axis: usize,
    plane: usize,
    /// `sum(half area * count)` of the two sides.
    cost: f32,
    /// Half areas of the two sides' boxes.
    areas: [f32; 2],
}

/// The centroid bins of a range: `count` of them on each axis, bin `floor((c - offset) *
/// scale)`.
struct Binning {
    offset: Vec3A,
    scale: Vec3A,
    count: usize,
}

impl Binning {
    /// [`BINS`] bins, or one per triangle for fewer (the sweep over them is most of the cost
    /// of a small node).
    fn new(cbounds: &Aabb, n: usize) -> Binning {
        let count = n.clamp(2, BINS);
        let extent = cbounds.hi - cbounds.lo;
        // Zero on an axis without extent: all centroids in bin 0.
        let scale = Vec3A::select(
            extent.cmpgt(Vec3A::ZERO),
            count as f32 / extent,
            Vec3A::ZERO,
        );
        Binning {
            offset: cbounds.lo,
            scale,
            count,
        }
    }

    /// The bins of centroid `c` on the three axes.
    #[inline(always)]
    fn bins(&self, c: Vec3A) -> [usize; 3] {
        // Rounding `x - 1/2` to the nearest integer floors `x` (but for exact integers, which
        // may go either way). It is done by adding 2^23, whose ulp is 1, and reading the low
        // mantissa bits: cheaper than three saturating `as` casts, and monotonic in `c`, which
        // is all the SAH and the partition (both use this) need.
        let last = (self.count - 1) as f32;
        let x = ((c - self.offset) * self.scale - Vec3A::splat(0.5))
            .clamp(Vec3A::ZERO, Vec3A::splat(last));
        (x + Vec3A::splat(8_388_608.0))
            .to_array()
            .map(|f| ((f.to_bits() & 0xFF) as usize).min(self.count - 1))
    }
}

impl Bvh {
    /// Builds the hierarchy over `mesh`'s triangles (see the module notes).
    pub fn new(mesh: &TriMesh) -> Bvh {
        let mut verts: Vec<[Vec3; 3]> = Vec::with_capacity(mesh.triangles.len());
        let mut tri_ids: Vec<u32> = Vec::with_capacity(mesh.triangles.len());
        for (i, tri) in mesh.triangles.iter().enumerate() {
            let get = |k: usize| mesh.positions.get(tri[k] as usize).copied();
            if let (Some(a), Some(b), Some(c)) = (get(0), get(1), get(2)) {
                if a.is_finite() && b.is_finite() && c.is_finite() {
                    verts.push([a, b, c]);
                    tri_ids.push(i as u32);
                }
            }
        }
        let prims = Prims {
            lo: verts
                .iter()
                .map(|v| v[0].min(v[1]).min(v[2]).into())
                .collect(),
            hi: verts
                .iter()
                .map(|v| v[0].max(v[1]).max(v[2]).into())
                .collect(),
            centroid: verts
                .iter()
                .map(|v| ((v[0] + v[1] + v[2]) * (1.0 / 3.0)).into())
                .collect(),
        };
        let mut all = Aabb::EMPTY;
        for (lo, hi) in prims.lo.iter().zip(&prims.hi) {
            all.grow(*lo, *hi);
        }
        let mut bvh = Bvh {
            pairs: Vec::with_capacity(verts.len() / 2 + 1),
            packets: Vec::with_capacity(verts.len() / 2 + 1),
            ids: Vec::with_capacity(verts.len() / 2 + 1),
            levels: 0,
            lo: all.lo.into(),
            hi: all.hi.into(),
        };
        if verts.is_empty() {
            return bvh;
        }
        let mut top = NodePair::default();
        top.set(1, Vec3A::INFINITY, Vec3A::INFINITY, Link::default());
        bvh.pairs.push(top);
        let mesh_pad = PAD * all.lo.abs().max(all.hi.abs()).max_element();
        let mut order: Vec<u32> = (0..verts.len() as u32).collect();
        let mut tasks = vec![Task {
            slot: 0,
            start: 0,
            end: verts.len(),
            levels: 1,
        }];
        while let Some(task) = tasks.pop() {
            bvh.levels = bvh.levels.max(task.levels);
            let range = &mut order[task.start..task.end];
            let mut bounds = Aabb::EMPTY;
            let mut cbounds = Aabb::EMPTY;
            for &i in range.iter() {
                let i = i as usize;
                bounds.grow(prims.lo[i], prims.hi[i]);
                cbounds.grow(prims.centroid[i], prims.centroid[i]);
            }
            let n = range.len();
            let binning = Binning::new(&cbounds, n);
            let split = if task.levels <= SAH_LEVELS && n > 1 {
                best_split(&prims, range, &binning)
            } else {
                None
            };
            // A leaf when small enough and SAH does not prefer two leaves; otherwise split by
            // SAH where it found a split, else at the median.
            let area = bounds.half_area();
            let leaf = n <= 1
                || (n <= MAX_LEAF
                    && split.as_ref().is_none_or(|s| {
                        area <= 0.0 || 1.0 <= COST_STEP + (s.areas[0] + s.areas[1]) / area
                    }));
            let link = if leaf {
                bvh.push_leaf(range, &verts, &tri_ids);
                Link {
                    index: bvh.packets.len() as u32 - 1,
                    count: n as u32,
                }
            } else {
                let mid = match split {
                    Some(s) => partition(range, |i| {
                        binning.bins(prims.centroid[i as usize])[s.axis] < s.plane
                    }),
                    None => 0,
                };
                // SAH splits put triangles on both sides; anything else halves the range.
                let mid = if mid == 0 || mid == n {
                    median_split(range, &prims, &cbounds)
                } else {
                    mid
                };
                let pair = bvh.pairs.len() as u32;
                bvh.pairs.push(NodePair::default());
                let (start, end, levels) = (task.start, task.end, task.levels + 1);
                // The right child is pushed first so the left one is built next: depth-first
                // order of pairs and leaves.
                tasks.push(Task {
                    slot: pair * 2 + 1,
                    start: start + mid,
                    end,
                    levels,
                });
                tasks.push(Task {
                    slot: pair * 2,
                    start,
                    end: start + mid,
                    levels,
                });
                Link {
                    index: pair,
                    count: 0,
                }
            };
            let (lo, hi) = (
                pad(bounds.lo, mesh_pad, -1.0),
                pad(bounds.hi, mesh_pad, 1.0),
            );
            bvh.pairs[(task.slot / 2) as usize].set((task.slot % 2) as usize, lo, hi, link);
        }
        bvh
    }

    fn push_leaf(&mut self, range: &[u32], verts: &[[Vec3; 3]], tri_ids: &[u32]) {
        let lane = |l: usize| range[l.min(range.len() - 1)] as usize;
        let v = std::array::from_fn(|vertex| {
            std::array::from_fn(|axis| {
                Vec4::from_array(std::array::from_fn(|l| verts[lane(l)][vertex][axis]))
            })
        });
        self.packets.push(Packet { v });
        self.ids.push(std::array::from_fn(|l| tri_ids[lane(l)]));
    }

    /// Exact bounds of the triangles (`lo > hi` for a mesh without any).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        (self.lo, self.hi)
    }

    /// Number of triangles the hierarchy holds (those with indices in range and finite
    /// vertices).
    pub fn triangle_count(&self) -> usize {
        let mut n = 0;
        let mut stack: Vec<Link> = self.pairs.first().map(|p| p.link[0]).into_iter().collect();
        while let Some(link) = stack.pop() {
            if link.count > 0 {
                n += link.count as usize;
            } else {
                stack.extend(self.pairs[link.index as usize].link);
            }
        }
        n
    }

    /// The closest hit of the ray `origin + t dir` with `t` in `(0, t_max)`, `None` if there is
    /// none (or if `dir` is zero or either is not finite).
    pub fn intersect(&self, origin: Vec3, dir: Vec3, t_max: f32) -> Option<TriHit> {
        let ray = BoxRay::new(origin, dir)?;
        if self.pairs.is_empty() {
            return None;
        }
        let mut tri_ray: Option<TriRay> = None;
        let mut best = t_max;
        let mut best_lane = u32::MAX;
        // Farther children still to visit, with the distance at which the ray enters them.
        // Left uninitialised: clearing its 852 bytes on every ray slowed primary rays by about
        // a tenth.
        let mut stack = [MaybeUninit::<(Link, f32)>::uninit(); MAX_LEVELS];
        let mut depth = 0;
        // The top pair's children are the root and a box no ray enters.
        let mut link = Link::default();
        'visit: loop {
            if link.count > 0 {
                let tri = tri_ray.get_or_insert_with(|| TriRay::new(origin, dir));
                let t = tri.hit(&self.packets[link.index as usize], best);
                let nearest = t.min_element();
                if nearest < best {
                    best = nearest;
                    let lane = t.cmpeq(Vec4::splat(nearest)).bitmask().trailing_zeros();
                    best_lane = link.index * 4 + lane;
                }
            } else {
                let pair = &self.pairs[link.index as usize];
                let (hits, near) = ray.enter(pair, best);
                match hits {
                    1 | 2 => {
                        link = pair.link[(hits >> 1) as usize];
                        continue 'visit;
                    }
                    3 => {
                        let (near0, near1) = (near.x, near.y);
                        let (first, (second, entry)) = if near0 <= near1 {
                            (0, (1, near1))
                        } else {
                            (1, (0, near0))
                        };
                        stack[depth].write((pair.link[second], entry));
                        depth += 1;
                        link = pair.link[first];
                        continue 'visit;
                    }
                    _ => {}
                }
            }
            while depth > 0 {
                depth -= 1;
                // SAFETY: every push writes `stack[depth]` before incrementing `depth`, so the
                // entries below `depth` are initialised.
                let (next, entry) = unsafe { stack[depth].assume_init() };
                if entry < best {
                    link = next;
                    continue 'visit;
                }
            }
            break;
        }
        let tri = tri_ray.filter(|_| best_lane != u32::MAX)?;
        let (packet, lane) = ((best_lane / 4) as usize, (best_lane % 4) as usize);
        let (u, v) = tri.barycentrics(&self.packets[packet], lane);
        Some(TriHit {
            t: best,
            triangle: self.ids[packet][lane],
            u,
            v,
        })
    }

    /// Whether any triangle meets the ray `origin + t dir` with `t` in `(0, t_max)` (the
    /// any-hit query of shadow rays): the traversal stops at the first triangle found and
    /// visits children in stored order, nearest first being worth nothing without a closest
    /// hit to keep. `false` for a zero or non-finite ray, as [`Bvh::intersect`] gives none.
    pub fn occluded(&self, origin: Vec3, dir: Vec3, t_max: f32) -> bool {
        let Some(ray) = BoxRay::new(origin, dir) else {
            return false;
        };
        if self.pairs.is_empty() {
            return false;
        }
        let mut tri_ray: Option<TriRay> = None;
        // The second children still to visit.
        let mut stack = [Link::default(); MAX_LEVELS];
        let mut depth = 0;
        let mut link = Link::default();
        loop {
            if link.count > 0 {
                let tri = tri_ray.get_or_insert_with(|| TriRay::new(origin, dir));
                if tri
                    .hit(&self.packets[link.index as usize], t_max)
                    .min_element()
                    < t_max
                {
                    return true;
                }
            } else {
                let pair = &self.pairs[link.index as usize];
                match ray.enter(pair, t_max).0 {
                    hits @ (1 | 2) => {
                        link = pair.link[(hits >> 1) as usize];
                        continue;
                    }
                    3 => {
                        stack[depth] = pair.link[1];
                        depth += 1;
                        link = pair.link[0];
                        continue;
                    }
                    _ => {}
                }
            }
            if depth == 0 {
                return false;
            }
            depth -= 1;
            link = stack[depth];
        }
    }
}

/// `p` moved outwards (`side` -1 for a lower, +1 for an upper bound) by [`PAD`] of its size plus
/// `mesh_pad`.
fn pad(p: Vec3A, mesh_pad: f32, side: f32) -> Vec3A {
    p + side * (p.abs() * PAD + Vec3A::splat(mesh_pad))
}

/// The cheapest SAH split of `range` over the centroid bins of `binning` on each axis, `None`
/// when every axis has all centroids in one bin.
fn best_split(prims: &Prims, range: &[u32], binning: &Binning) -> Option<Split> {
    let bins = binning.count;
    let mut boxes = [[Aabb::EMPTY; BINS]; 3];
    let mut counts = [[0u32; BINS]; 3];
    for &i in range {
        let i = i as usize;
        let (lo, hi) = (prims.lo[i], prims.hi[i]);
        for (axis, b) in binning.bins(prims.centroid[i]).into_iter().enumerate() {
            boxes[axis][b].grow(lo, hi);
            counts[axis][b] += 1;
        }
    }
    let mut best: Option<Split> = None;
    for axis in 0..3 {
        let (boxes, counts) = (&boxes[axis], &counts[axis]);
        // Areas and counts on the right of each plane, then a sweep from the left.
        let mut right_area = [0f32; BINS];
        let mut right_count = [0u32; BINS];
        let (mut acc, mut count) = (Aabb::EMPTY, 0);
        for b in (1..bins).rev() {
            acc.grow(boxes[b].lo, boxes[b].hi);
            count += counts[b];
            right_area[b] = acc.half_area();
            right_count[b] = count;
        }
        let (mut acc, mut count) = (Aabb::EMPTY, 0);
        for plane in 1..bins {
            acc.grow(boxes[plane - 1].lo, boxes[plane - 1].hi);
            count += counts[plane - 1];
            if count == 0 || right_count[plane] == 0 {
                continue;
            }
            let areas = [acc.half_area(), right_area[plane]];
            let cost = areas[0] * count as f32 + areas[1] * right_count[plane] as f32;
            if best.as_ref().is_none_or(|b| cost < b.cost) {
                best = Some(Split {
                    axis,
                    plane,
                    cost,
                    areas,
                });
            }
        }
    }
    best
}

/// Reorders `range` so the elements where `left` holds come first; returns how many do.
fn partition(range: &mut [u32], left: impl Fn(u32) -> bool) -> usize {
    let mut mid = 0;
    for i in 0..range.len() {
        if left(range[i]) {
            range.swap(i, mid);
            mid += 1;
        }
    }
    mid
}

/// Splits `range` at its middle by centroid along the longest centroid axis; returns the middle.
fn median_split(range: &mut [u32], prims: &Prims, cbounds: &Aabb) -> usize {
    let extent = cbounds.hi - cbounds.lo;
    let axis = if extent.x >= extent.y && extent.x >= extent.z {
        0
    } else if extent.y >= extent.z {
        1
    } else {
        2
    };
    let mid = range.len() / 2;
    range.select_nth_unstable_by(mid, |&a, &b| {
        prims.centroid[a as usize][axis].total_cmp(&prims.centroid[b as usize][axis])
    });
    mid
}

#[cfg(test)]
mod tests;
