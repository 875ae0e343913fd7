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
mod tests {
    use super::*;
    use crate::math::Rng;

    // ---- meshes ------------------------------------------------------------------------------

    fn mesh_of(tris: &[[Vec3; 3]]) -> TriMesh {
        TriMesh {
            positions: tris.iter().flatten().copied().collect(),
            normals: vec![Vec3::Z; tris.len() * 3],
            triangles: (0..tris.len() as u32)
                .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
                .collect(),
        }
    }

    fn rand_vec(rng: &mut Rng, lo: f32, hi: f32) -> Vec3 {
        let mut c = || rng.range(lo as f64, hi as f64) as f32;
        Vec3::new(c(), c(), c())
    }

    fn rand_dir(rng: &mut Rng) -> Vec3 {
        rng.unit_dir().as_vec3()
    }

    /// `n` random triangles of size about 0.05 to 0.4 in the cube [-1, 1]^3.
    fn soup(n: usize, seed: u64) -> TriMesh {
        let mut rng = Rng(seed);
        let tris: Vec<[Vec3; 3]> = (0..n)
            .map(|_| {
                let c = rand_vec(&mut rng, -1.0, 1.0);
                let s = rng.range(0.05, 0.4) as f32;
                [
                    c + rand_vec(&mut rng, -s, s),
                    c + rand_vec(&mut rng, -s, s),
                    c + rand_vec(&mut rng, -s, s),
                ]
            })
            .collect();
        mesh_of(&tris)
    }

    /// A unit icosphere: the icosahedron with each face split into 4^level, shared vertices.
    fn icosphere(level: u32) -> TriMesh {
        let p = (1.0 + 5f32.sqrt()) / 2.0;
        let mut positions: Vec<Vec3> = [
            (-1.0, p, 0.0),
            (1.0, p, 0.0),
            (-1.0, -p, 0.0),
            (1.0, -p, 0.0),
            (0.0, -1.0, p),
            (0.0, 1.0, p),
            (0.0, -1.0, -p),
            (0.0, 1.0, -p),
            (p, 0.0, -1.0),
            (p, 0.0, 1.0),
            (-p, 0.0, -1.0),
            (-p, 0.0, 1.0),
        ]
        .iter()
        .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
        .collect();
        let mut tris: Vec<[u32; 3]> = vec![
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ];
        for _ in 0..level {
            let mut mids = std::collections::HashMap::new();
            let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
                *mids.entry((a.min(b), a.max(b))).or_insert_with(|| {
                    let m = (positions[a as usize] + positions[b as usize]).normalize();
                    positions.push(m);
                    positions.len() as u32 - 1
                })
            };
            tris = tris
                .iter()
                .flat_map(|&[a, b, c]| {
                    let ab = mid(a, b, &mut positions);
                    let bc = mid(b, c, &mut positions);
                    let ca = mid(c, a, &mut positions);
                    [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
                })
                .collect();
        }
        TriMesh {
            normals: positions.clone(),
            positions,
            triangles: tris,
        }
    }

    /// An `n` x `n` grid of unit squares, two triangles each (diagonal from (i, j) to (i + 1,
    /// j + 1)), in the plane z = 0, its vertices moved by `f`.
    fn grid(n: u32, f: impl Fn(Vec3) -> Vec3) -> TriMesh {
        let positions: Vec<Vec3> = (0..=n)
            .flat_map(|j| (0..=n).map(move |i| Vec3::new(i as f32, j as f32, 0.0)))
            .map(f)
            .collect();
        let at = |i: u32, j: u32| j * (n + 1) + i;
        let triangles = (0..n)
            .flat_map(|j| {
                (0..n).flat_map(move |i| {
                    [
                        [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                        [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
                    ]
                })
            })
            .collect();
        TriMesh {
            normals: vec![Vec3::Z; positions.len()],
            positions,
            triangles,
        }
    }

    // ---- the reference -----------------------------------------------------------------------

    /// Möller–Trumbore (1997), two-sided, on its own and in `f64` (so that it is the more
    /// precise of the two): the closest `(t, triangle)` in `(0, t_max)` over all triangles.
    fn brute_force(mesh: &TriMesh, o: Vec3, d: Vec3, t_max: f32) -> Option<(f32, u32)> {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let mut best: Option<(f64, u32)> = None;
        for (i, tri) in mesh.triangles.iter().enumerate() {
            let [p0, p1, p2] = tri.map(|k| mesh.positions[k as usize].as_dvec3());
            let (e1, e2) = (p1 - p0, p2 - p0);
            let pv = d.cross(e2);
            let det = e1.dot(pv);
            if det == 0.0 {
                continue;
            }
            let inv = 1.0 / det;
            let tv = o - p0;
            let u = tv.dot(pv) * inv;
            let qv = tv.cross(e1);
            let v = d.dot(qv) * inv;
            let t = e2.dot(qv) * inv;
            let limit = best.map_or(t_max as f64, |b| b.0);
            if u >= 0.0 && v >= 0.0 && u + v <= 1.0 && t > 0.0 && t < limit {
                best = Some((t, i as u32));
            }
        }
        best.map(|(t, i)| (t as f32, i))
    }

    /// How close the ray passes to the boundary of triangle `tri`, in `f64`: the smallest
    /// barycentric coordinate of its crossing of the triangle's plane (negative outside).
    fn edge_margin(mesh: &TriMesh, tri: u32, o: Vec3, d: Vec3) -> f64 {
        let [p0, p1, p2] =
            mesh.triangles[tri as usize].map(|k| mesh.positions[k as usize].as_dvec3());
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let (e1, e2) = (p1 - p0, p2 - p0);
        let pv = d.cross(e2);
        let det = e1.dot(pv);
        let tv = o - p0;
        let u = tv.dot(pv) / det;
        let v = d.dot(tv.cross(e1)) / det;
        u.min(v).min(1.0 - u - v)
    }

    /// Compares `bvh.intersect` with the brute force on every ray; returns how many differed
    /// in a way the reference's rounding near an edge explains (the ray within `1e-5` in
    /// barycentrics of the boundary of the triangle one of them hit and the other did not).
    /// Any other difference fails.
    fn compare(mesh: &TriMesh, bvh: &Bvh, rays: &[(Vec3, Vec3, f32)]) -> usize {
        let mut ambiguous = 0;
        for (n, &(o, d, t_max)) in rays.iter().enumerate() {
            let ours = bvh.intersect(o, d, t_max);
            let reference = brute_force(mesh, o, d, t_max);
            if let Some(h) = ours {
                // The hit lies on the triangle it names, at the barycentrics it gives.
                let [p0, p1, p2] =
                    mesh.triangles[h.triangle as usize].map(|k| mesh.positions[k as usize]);
                let p = (1.0 - h.u - h.v) * p0 + h.u * p1 + h.v * p2;
                let q = o + h.t * d;
                let scale = 1.0 + q.abs().max_element();
                assert!(
                    (p - q).length() < 1e-4 * scale,
                    "ray {n}: hit {h:?} at {q} but barycentrics give {p}"
                );
                assert!(
                    h.u >= -1e-6 && h.v >= -1e-6 && h.u + h.v <= 1.0 + 1e-6,
                    "ray {n}: {h:?}"
                );
                assert!(
                    h.t > 0.0 && h.t < t_max,
                    "ray {n}: {h:?} outside (0, {t_max})"
                );
            }
            let agree = match (ours, reference) {
                (None, None) => true,
                // 1e-5 relative, and a few f32 steps of the coordinates for hits very near
                // the origin.
                (Some(h), Some((t, _))) => {
                    (h.t - t).abs() <= 1e-5 * t + 1e-6 * (1.0 + o.length()) / d.length()
                }
                _ => false,
            };
            if agree {
                continue;
            }
            // The closer of the two hits must be one the other test could round away.
            let closer = match (ours, reference) {
                (Some(h), Some((t, i))) if t < h.t => i,
                (Some(h), _) => h.triangle,
                (None, Some((_, i))) => i,
                (None, None) => unreachable!(),
            };
            let margin = edge_margin(mesh, closer, o, d);
            assert!(
                margin.abs() < 1e-5,
                "ray {n} ({o}, {d}, t_max {t_max}): ours {ours:?}, brute force {reference:?}, \
                 margin {margin:e}"
            );
            ambiguous += 1;
        }
        ambiguous
    }

    /// The most pairs on a path from the top to a leaf, counted.
    fn max_depth(bvh: &Bvh) -> usize {
        let Some(top) = bvh.pairs.first() else {
            return 0;
        };
        let mut deepest = 0;
        let mut stack = vec![(top.link[0], 1)];
        while let Some((link, levels)) = stack.pop() {
            deepest = deepest.max(levels);
            if link.count == 0 {
                for child in bvh.pairs[link.index as usize].link {
                    stack.push((child, levels + 1));
                }
            }
        }
        deepest
    }

    /// Every triangle is in exactly one leaf, each leaf holds 1 to 4, every box contains its
    /// triangles and children, pairs and leaves are in depth-first order, and the tree is no
    /// deeper than the traversal stack allows.
    fn check_structure(mesh: &TriMesh, bvh: &Bvh) {
        let mut seen = vec![0u32; mesh.triangles.len()];
        let contains =
            |(lo, hi): (Vec3, Vec3), (a, b): (Vec3, Vec3)| lo.cmple(a).all() && hi.cmpge(b).all();
        let top = &bvh.pairs[0];
        assert_eq!(top.bounds(1), (Vec3::INFINITY, Vec3::INFINITY));
        let mut stack = vec![(top.link[0], top.bounds(0))];
        let (mut next_pair, mut next_packet) = (1, 0);
        while let Some((link, bounds)) = stack.pop() {
            if link.count > 0 {
                assert!((1..=4).contains(&link.count));
                assert_eq!(link.index, next_packet, "leaves in depth-first order");
                next_packet += 1;
                for l in 0..link.count as usize {
                    let id = bvh.ids[link.index as usize][l];
                    seen[id as usize] += 1;
                    let [a, b, c] = mesh.triangles[id as usize].map(|k| mesh.positions[k as usize]);
                    assert!(contains(bounds, (a.min(b).min(c), a.max(b).max(c))));
                }
            } else {
                assert_eq!(link.index, next_pair, "pairs in depth-first order");
                next_pair += 1;
                let pair = &bvh.pairs[link.index as usize];
                for side in [1, 0] {
                    assert!(contains(bounds, pair.bounds(side)));
                    stack.push((pair.link[side], pair.bounds(side)));
                }
            }
        }
        assert_eq!(next_pair as usize, bvh.pairs.len());
        assert_eq!(next_packet as usize, bvh.packets.len());
        assert!(seen.iter().all(|&s| s == 1), "each triangle in one leaf");
        assert_eq!(max_depth(bvh), bvh.levels);
        assert!(bvh.levels <= MAX_LEVELS);
    }

    // ---- tests -------------------------------------------------------------------------------

    #[test]
    fn matches_brute_force_on_a_triangle_soup() {
        let mesh = soup(3000, 1);
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        let mut rng = Rng(2);
        let rays: Vec<(Vec3, Vec3, f32)> = (0..5000)
            .map(|k| {
                let o = rand_vec(&mut rng, -2.0, 2.0);
                // Half the rays aimed into the cube, a quarter with a finite t_max.
                let d = if k % 2 == 0 {
                    rand_vec(&mut rng, -0.8, 0.8) - o
                } else {
                    rand_dir(&mut rng)
                };
                let t_max = if k % 4 == 1 {
                    rng.range(0.1, 1.0) as f32
                } else {
                    f32::INFINITY
                };
                (o, d, t_max)
            })
            .collect();
        let ambiguous = compare(&mesh, &bvh, &rays);
        let hits = rays
            .iter()
            .filter(|r| bvh.intersect(r.0, r.1, r.2).is_some())
            .count();
        assert!(
            hits > 2000,
            "the rays hit often enough to test something: {hits}"
        );
        assert!(ambiguous <= 5, "{ambiguous} near-edge disagreements");
    }

    #[test]
    fn the_hit_triangle_and_barycentrics_match_the_reference() {
        let mesh = soup(500, 3);
        let bvh = Bvh::new(&mesh);
        let mut rng = Rng(4);
        let mut checked = 0;
        for _ in 0..2000 {
            let o = rand_vec(&mut rng, -2.0, 2.0);
            let d = rand_vec(&mut rng, -0.5, 0.5) - o;
            if let (Some(h), Some((t, i))) = (
                bvh.intersect(o, d, f32::INFINITY),
                brute_force(&mesh, o, d, f32::INFINITY),
            ) {
                if edge_margin(&mesh, i, o, d) > 1e-4 {
                    assert_eq!(h.triangle, i);
                    assert!((h.t - t).abs() <= 1e-5 * t);
                    checked += 1;
                }
            }
        }
        assert!(checked > 500);
    }

    #[test]
    fn hits_on_a_tessellated_sphere_lie_on_it() {
        let mesh = icosphere(5);
        assert_eq!(mesh.triangles.len(), 20480);
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        // The nearest any point of the mesh comes to the centre: its faces' plane distances.
        let inner = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|k| mesh.positions[k as usize]);
                (b - a).cross(c - a).normalize().dot(a).abs()
            })
            .fold(1.0f32, f32::min);
        assert!(inner > 0.999);
        let mut rng = Rng(5);
        let mut rays = Vec::new();
        for k in 0..4000 {
            let (o, target) = if k % 2 == 0 {
                // From outside, aimed inside the sphere: must hit its near side.
                (
                    rand_dir(&mut rng) * rng.range(1.5, 4.0) as f32,
                    rand_dir(&mut rng) * 0.9 * rng.next_f64() as f32,
                )
            } else {
                // From inside: must hit (the mesh is closed), from behind.
                (
                    rand_dir(&mut rng) * 0.8 * rng.next_f64() as f32,
                    rand_dir(&mut rng),
                )
            };
            rays.push((o, target - o, f32::INFINITY));
        }
        let ambiguous = compare(&mesh, &bvh, &rays);
        assert!(ambiguous <= 5, "{ambiguous} near-edge disagreements");
        for &(o, d, _) in &rays {
            let Some(h) = bvh.intersect(o, d, f32::INFINITY) else {
                panic!("ray ({o}, {d}) missed a closed sphere");
            };
            let r = (o + h.t * d).length();
            assert!(r > inner - 1e-4 && r < 1.0 + 1e-4, "hit at radius {r}");
            // From outside, the analytic sphere's near hit is a little before the mesh's.
            if o.length() > 1.0 {
                let (b, c) = (
                    o.dot(d) / d.length_squared(),
                    (o.length_squared() - 1.0) / d.length_squared(),
                );
                let t_sphere = -b - (b * b - c).sqrt();
                assert!(
                    h.t >= t_sphere * (1.0 - 1e-5),
                    "{} before the sphere at {t_sphere}",
                    h.t
                );
            }
        }
    }

    #[test]
    fn rays_through_the_vertices_and_edges_of_a_closed_mesh_all_hit() {
        let mesh = icosphere(3);
        let bvh = Bvh::new(&mesh);
        let mut misses = 0;
        let mut rays = 0;
        for (k, &origin) in [Vec3::ZERO, Vec3::new(0.1, -0.2, 0.05)].iter().enumerate() {
            for t in &mesh.triangles {
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                for target in [a, (a + b) * 0.5, b + (c - b) * 0.75] {
                    rays += 1;
                    if bvh
                        .intersect(origin, target - origin, f32::INFINITY)
                        .is_none()
                    {
                        misses += 1;
                        eprintln!("origin {k}: missed towards {target}");
                    }
                }
            }
        }
        assert!(rays > 5000);
        assert_eq!(misses, 0);
    }

    /// Rays through the shared edges and vertices of a flat grid of triangles: exactly
    /// vertical ones (direction components zero, origins on node box planes) and tilted ones,
    /// on an axis-aligned and on a rotated, jittered grid. A watertight test misses none.
    #[test]
    fn rays_through_shared_edges_of_a_grid_never_miss() {
        let n = 32;
        let flat = grid(n, |p| p);
        let rotation = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 0.2);
        let mut jitter = Rng(9);
        let jittered: Vec<Vec3> = (0..(n + 1) * (n + 1))
            .map(|_| {
                Vec3::new(
                    jitter.range(-0.3, 0.3) as f32,
                    jitter.range(-0.3, 0.3) as f32,
                    0.0,
                )
            })
            .collect();
        let tilted = {
            let mut m = grid(n, |p| p);
            for (p, j) in m.positions.iter_mut().zip(&jittered) {
                *p = rotation * (*p + *j) + Vec3::new(0.25, -3.0, 7.0);
            }
            m
        };
        for (name, mesh) in [("flat", &flat), ("rotated, jittered", &tilted)] {
            let bvh = Bvh::new(mesh);
            check_structure(mesh, &bvh);
            let mut misses = 0;
            let mut reference_misses = 0;
            let mut rays = 0;
            // Points on every interior edge and vertex: vertices, edge midpoints, points a
            // third along each edge.
            for tri in &mesh.triangles {
                let [a, b, c] = tri.map(|k| mesh.positions[k as usize]);
                let interior = |p: Vec3| {
                    let q = if name == "flat" {
                        p
                    } else {
                        rotation.inverse() * (p - Vec3::new(0.25, -3.0, 7.0))
                    };
                    q.x > 0.5 && q.y > 0.5 && q.x < n as f32 - 0.5 && q.y < n as f32 - 0.5
                };
                for target in [
                    a,
                    (a + b) * 0.5,
                    a + (c - a) / 3.0,
                    b + (c - b) * (2.0 / 3.0),
                ] {
                    if !interior(target) {
                        continue;
                    }
                    let normal = (b - a).cross(c - a).normalize();
                    for d in [
                        -normal,
                        -normal + 0.3 * (b - a).normalize(),
                        normal + Vec3::new(0.1, 0.7, -0.2),
                    ] {
                        let o = target - 2.0 * d;
                        rays += 1;
                        if bvh.intersect(o, d, f32::INFINITY).is_none() {
                            misses += 1;
                        }
                        if brute_force(mesh, o, d, f32::INFINITY).is_none() {
                            reference_misses += 1;
                        }
                    }
                }
            }
            eprintln!(
                "{name}: {rays} rays, {misses} misses (Möller-Trumbore misses {reference_misses})"
            );
            assert!(rays > 10_000);
            assert_eq!(
                misses, 0,
                "{name}: {misses} of {rays} rays through shared edges missed"
            );
        }
    }

    #[test]
    fn axis_parallel_rays_match_brute_force() {
        let mesh = soup(1000, 11);
        let bvh = Bvh::new(&mesh);
        let mut rng = Rng(12);
        let mut rays = Vec::new();
        for k in 0..3000 {
            let mut d = Vec3::ZERO;
            d[k % 3] = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut o = rand_vec(&mut rng, -1.2, 1.2);
            o[k % 3] = -2.0 * d[k % 3];
            rays.push((o, d, f32::INFINITY));
            // Two zero components, one of them negative zero.
            let mut d2 = d;
            d2[(k + 1) % 3] = -0.0;
            rays.push((o, d2, f32::INFINITY));
        }
        let ambiguous = compare(&mesh, &bvh, &rays);
        assert!(ambiguous <= 5);
        // Axis-parallel rays lying exactly in the face planes of node boxes: the slab test's
        // corner case for zero direction components (`0 * inf` without the floor).
        let mut on_planes = Vec::new();
        for (p, pair) in bvh.pairs.iter().enumerate() {
            for side in 0..2 - usize::from(p == 0) {
                let (lo, hi) = pair.bounds(side);
                for axis in 0..3 {
                    let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
                    for (on_b, on_c) in [
                        (lo[b], lo[c]),
                        (hi[b], hi[c]),
                        (lo[b], (lo[c] + hi[c]) * 0.5),
                        ((lo[b] + hi[b]) * 0.5, hi[c]),
                    ] {
                        let (mut o, mut d) = (Vec3::ZERO, Vec3::ZERO);
                        o[axis] = -3.0;
                        o[b] = on_b;
                        o[c] = on_c;
                        d[axis] = 1.0;
                        on_planes.push((o, d, f32::INFINITY));
                    }
                }
            }
        }
        let hits = on_planes
            .iter()
            .filter(|r| brute_force(&mesh, r.0, r.1, r.2).is_some())
            .count();
        assert!(
            hits > 1000,
            "{hits} of {} rays on box planes hit",
            on_planes.len()
        );
        assert!(compare(&mesh, &bvh, &on_planes) <= 5);
    }

    #[test]
    fn a_ray_on_an_axis_aligned_face_plane_hits_a_crossing_triangle() {
        // Triangle 1 lies in z = 0 and makes the mesh's bounds end at x = 1 exactly; triangle 2
        // crosses the plane x = 1 at its edge. A ray running in the plane x = 1 (dx = 0) from
        // an origin on the root box's face must still hit triangle 2's edge region.
        let mesh = mesh_of(&[
            [
                Vec3::new(0.0, 0.0, 0.0),
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(0.0, 1.0, 0.0),
            ],
            [
                Vec3::new(1.0, -1.0, 2.0),
                Vec3::new(1.0, 1.0, 2.0),
                Vec3::new(0.0, 0.0, 2.0),
            ],
        ]);
        let bvh = Bvh::new(&mesh);
        let h = bvh.intersect(
            Vec3::new(1.0, 0.0, 5.0),
            Vec3::new(0.0, 0.0, -1.0),
            f32::INFINITY,
        );
        assert_eq!(h.map(|h| (h.triangle, h.t)), Some((1, 3.0)));
        // Beyond the edge, it misses.
        assert_eq!(
            bvh.intersect(
                Vec3::new(1.0 + 1e-5, 0.0, 5.0),
                Vec3::new(0.0, 0.0, -1.0),
                f32::INFINITY
            ),
            None
        );
    }

    #[test]
    fn one_triangle_two_sided() {
        let mesh = mesh_of(&[[Vec3::ZERO, Vec3::X, Vec3::Y]]);
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        assert_eq!(bvh.bounds(), (Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0)));
        let front = bvh.intersect(
            Vec3::new(0.25, 0.5, 2.0),
            Vec3::new(0.0, 0.0, -2.0),
            f32::INFINITY,
        );
        let Some(h) = front else {
            panic!("missed from the front")
        };
        assert_eq!((h.t, h.triangle), (1.0, 0));
        assert!(
            (h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6,
            "{h:?}"
        );
        let back = bvh.intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, f32::INFINITY);
        assert_eq!(back.map(|h| h.t), Some(1.0));
        // t_max is exclusive, t_min is 0 exclusive.
        assert_eq!(
            bvh.intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, 1.0),
            None
        );
        assert!(bvh
            .intersect(Vec3::new(0.25, 0.5, -1.0), Vec3::Z, 1.0001)
            .is_some());
        assert_eq!(
            bvh.intersect(Vec3::new(0.25, 0.5, 0.5), Vec3::Z, f32::INFINITY),
            None
        );
        // Outside, parallel, in the plane along an edge, degenerate directions: no hit.
        assert_eq!(
            bvh.intersect(Vec3::new(0.8, 0.8, 1.0), -Vec3::Z, f32::INFINITY),
            None
        );
        assert_eq!(
            bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::X, f32::INFINITY),
            None
        );
        assert_eq!(
            bvh.intersect(Vec3::new(-1.0, 0.0, 0.0), Vec3::X, f32::INFINITY),
            None
        );
        assert_eq!(
            bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::ZERO, f32::INFINITY),
            None
        );
        assert_eq!(
            bvh.intersect(Vec3::new(0.2, 0.2, 1.0), Vec3::NAN, f32::INFINITY),
            None
        );
        assert_eq!(bvh.intersect(Vec3::INFINITY, -Vec3::Z, f32::INFINITY), None);
        // Through a vertex and along an edge's line from above: hits.
        for p in [
            Vec3::ZERO,
            Vec3::X,
            Vec3::Y,
            Vec3::new(0.5, 0.5, 0.0),
            Vec3::new(0.5, 0.0, 0.0),
        ] {
            assert!(
                bvh.intersect(p + Vec3::Z, -Vec3::Z, f32::INFINITY)
                    .is_some(),
                "through {p}"
            );
        }
        // Tiny and huge directions give the same hit, t scaled.
        let small = bvh.intersect(
            Vec3::new(0.25, 0.5, 2.0),
            Vec3::new(1e-21, 0.0, -1e-20),
            f32::INFINITY,
        );
        assert!(
            small.is_some_and(|h| (h.t / 2e20 - 1.0).abs() < 1e-5),
            "{small:?}"
        );
    }

    #[test]
    fn empty_and_unusable_meshes() {
        for mesh in [
            TriMesh::default(),
            TriMesh {
                positions: vec![Vec3::ZERO, Vec3::X, Vec3::NAN],
                normals: vec![Vec3::Z; 3],
                triangles: vec![[0, 1, 2], [0, 1, 7]],
            },
        ] {
            let bvh = Bvh::new(&mesh);
            assert_eq!(bvh.triangle_count(), 0);
            assert_eq!(bvh.intersect(Vec3::Z, -Vec3::Z, f32::INFINITY), None);
            let (lo, hi) = bvh.bounds();
            assert!(lo.x > hi.x);
        }
        // The usable triangles of a mesh with broken ones are kept, with their own indices.
        let mesh = TriMesh {
            positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::NAN],
            normals: vec![Vec3::Z; 4],
            triangles: vec![[0, 1, 3], [0, 1, 9], [0, 1, 2]],
        };
        let bvh = Bvh::new(&mesh);
        assert_eq!(bvh.triangle_count(), 1);
        let h = bvh.intersect(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z, f32::INFINITY);
        assert_eq!(h.map(|h| h.triangle), Some(2));
    }

    #[test]
    fn identical_triangles_build_a_shallow_tree() {
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::new(0.0, 1.0, 0.5),
        ];
        let mesh = mesh_of(&vec![tri; 20_000]);
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        assert!(max_depth(&bvh) <= 14, "depth {}", max_depth(&bvh));
        let h = bvh.intersect(Vec3::new(0.2, 0.2, 2.0), -Vec3::Z, f32::INFINITY);
        let Some(h) = h else { panic!("missed") };
        assert!((h.t - 1.8).abs() < 1e-5 && h.triangle < 20_000, "{h:?}");
    }

    #[test]
    fn zero_area_triangles_are_harmless() {
        let mut mesh = soup(800, 21);
        let mut rng = Rng(22);
        for k in 0..400u32 {
            let a = rand_vec(&mut rng, -1.0, 1.0);
            let b = rand_vec(&mut rng, -1.0, 1.0);
            let first = mesh.positions.len() as u32;
            // A point, a doubled vertex, a segment (collinear), and a copy of a real triangle.
            mesh.positions.extend([a, a, a, b, (a + b) * 0.5]);
            mesh.normals.extend([Vec3::Z; 5]);
            mesh.triangles.push([first, first + 1, first + 2]);
            mesh.triangles.push([first, first + 3, first + 3]);
            mesh.triangles.push([first, first + 4, first + 3]);
            mesh.triangles.push(mesh.triangles[(k % 800) as usize]);
        }
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        let mut rays = Vec::new();
        for _ in 0..3000 {
            let o = rand_vec(&mut rng, -2.0, 2.0);
            rays.push((o, rand_vec(&mut rng, -0.8, 0.8) - o, f32::INFINITY));
        }
        let ambiguous = compare(&mesh, &bvh, &rays);
        assert!(ambiguous <= 5);
        for &(o, d, t) in &rays {
            if let Some(h) = bvh.intersect(o, d, t) {
                let [a, b, c] =
                    mesh.triangles[h.triangle as usize].map(|k| mesh.positions[k as usize]);
                assert!(
                    a != b && b != c && a != c,
                    "a triangle with a repeated vertex was hit"
                );
            }
        }
    }

    #[test]
    fn a_huge_coplanar_grid_builds_and_is_found() {
        let mesh = grid(400, |p| p * 0.01); // 320 000 triangles in z = 0
        let start = std::time::Instant::now();
        let bvh = Bvh::new(&mesh);
        let built = start.elapsed();
        check_structure(&mesh, &bvh);
        assert!(max_depth(&bvh) <= 30, "depth {}", max_depth(&bvh));
        eprintln!(
            "320k coplanar triangles: built in {built:?}, depth {}",
            max_depth(&bvh)
        );
        let mut rng = Rng(31);
        for _ in 0..2000 {
            let p = Vec3::new(rng.range(0.0, 4.0) as f32, rng.range(0.0, 4.0) as f32, 0.0);
            let o = p + Vec3::new(0.3, -0.2, 1.0);
            let h = bvh.intersect(o, p - o, f32::INFINITY);
            assert!(h.is_some_and(|h| (h.t - 1.0).abs() < 1e-5), "{h:?}");
        }
    }

    #[test]
    fn unbalanced_geometry_stays_within_the_stack() {
        // Triangles at x = 2^-k: SAH peels one off per level; the depth limit takes over.
        let tris: Vec<[Vec3; 3]> = (0..3000)
            .map(|k| {
                let x = 2f32.powi(-(k % 120)) * (1.0 + (k / 120) as f32 * 1e-3);
                [
                    Vec3::new(x, 0.0, 0.0),
                    Vec3::new(x, 1.0, 0.0),
                    Vec3::new(x, 0.0, 1.0),
                ]
            })
            .collect();
        let mesh = mesh_of(&tris);
        let bvh = Bvh::new(&mesh);
        check_structure(&mesh, &bvh);
        // The SAH level limit is reached and median splits finish the tree.
        assert!(bvh.levels > SAH_LEVELS, "{} levels", bvh.levels);
        let mut rng = Rng(41);
        let rays: Vec<_> = (0..500)
            .map(|_| {
                let o = Vec3::new(
                    -1.0,
                    rng.next_f64() as f32 * 0.5,
                    rng.next_f64() as f32 * 0.5,
                );
                (
                    o,
                    Vec3::new(1.0, rng.range(-0.01, 0.01) as f32, 0.0),
                    f32::INFINITY,
                )
            })
            .collect();
        assert!(compare(&mesh, &bvh, &rays) <= 5);
    }
}
