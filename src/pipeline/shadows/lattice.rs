//! The shadow on a flat catcher as a function of the point on it, fixed to the ground: the
//! share of light left is computed at the vertices of a lattice laid on the catcher (its own
//! axes, its own origin) and interpolated between them, so a point of the ground reads the
//! same shadow whichever camera looks at it, from frame to frame ([`Lattice::share`]).
//!
//! The lattice is a quadtree: root cells of [`ROOT_CELL`] times the smallest blocker's
//! radius, halved [`LEVELS`] times. A cell is interpolated bilinearly where its four corners
//! agree within [`SMOOTH`] or its exact centre is within it of their bilinear value (a
//! penumbra that changes evenly); elsewhere (a shadow's edge, a contact shadow) the child
//! holding the point is taken, down to the finest level or to cells a [`PER_FOOTPRINT`]th of
//! the pixel's footprint on the catcher, below which nothing would show (read between the
//! two levels nearest that size, so that nothing jumps as the camera comes closer). Where a
//! pixel's footprint exceeds a root cell (far off) the roots are read. Vertices are computed on first
//! use and kept for the frame, each a pure function of its place on the lattice, so the
//! layer does not depend on the order they are made in.

use std::collections::HashMap;
use std::sync::Mutex;

use glam::{DVec3, Vec3};

use crate::scene::{Instance, Shape};
use crate::shading::occlusion::{ratio, WorldLight};

/// A root cell's side, in units of the smallest blocker's bounding radius.
pub const ROOT_CELL: f64 = 4.0;

/// How many times a root cell may be halved: the finest cells are a 64th of a root's side, a
/// 16th of the smallest blocker's radius. Against the brute force a 32nd is no better in
/// `tests/shadows.rs` (mean error 1.3e-3 either way, the same flicker) at three times the
/// vertices; an 8th loses a fifth of the accuracy.
pub const LEVELS: u32 = 6;

/// The largest difference a cell is interpolated across (see the module notes).
pub const SMOOTH: f32 = 1e-3;

/// How many of the finest cells a point reads span a pixel's footprint on the catcher: with 4,
/// a point of the ground keeps its shadow from frame to frame within the step's goal as the
/// camera moves (`tests/shadows.rs`), where cells as large as the footprint let it change by
/// about three times as much.
pub const PER_FOOTPRINT: f64 = 2.0;

/// Shards of the vertex cache, so that threads rarely wait on each other.
const SHARDS: usize = 64;

/// A flat catcher's shadow lattice for one frame (see the module notes).
pub struct Lattice<'a> {
    /// Which catcher (its instance `id`).
    pub id: usize,
    origin: DVec3,
    /// The catcher's unit axes in its plane, and its unit normal (the side the blockers
    /// stand on is the side the light comes from; both sides are kept apart by the sign).
    axes: [DVec3; 2],
    normal: DVec3,
    /// The finest cell's side (metres).
    h: f64,
    /// The world's irradiance on the catcher with nothing in the way, per side.
    open: [DVec3; 2],
    light: &'a WorldLight,
    blockers: &'a [Instance],
    vertices: Vec<Mutex<HashMap<VertexKey, Vec3>>>,
}

/// A lattice vertex: its place in finest cells along the catcher's axes, and the side.
type VertexKey = (i64, i64, bool);

/// The leaf a point was last read from: reused for the next point in the same cell.
#[derive(Clone, Copy, Debug, Default)]
pub struct Memo {
    leaf: Option<Leaf>,
}

#[derive(Clone, Copy, Debug)]
struct Leaf {
    /// The catcher's id.
    id: usize,
    /// The level the descent started from, and the finer of the two it may end at.
    start: u32,
    cap: u32,
    up: bool,
    /// The cell the descent ended in, and its corners.
    level: u32,
    cell: (i64, i64),
    corners: [Vec3; 4],
    /// Ended at `cap` on the way down: the corners of the cell above it (where `cap + 1`
    /// would have ended), and that cell.
    upper: Option<[Vec3; 4]>,
    upper_cell: (i64, i64),
}

impl<'a> Lattice<'a> {
    /// The lattice of `catcher` when it is a plane (else `None`), for `blockers` hiding
    /// `light`.
    pub fn of(
        catcher: &Instance,
        blockers: &'a [Instance],
        light: &'a WorldLight,
    ) -> Option<Lattice<'a>> {
        if !matches!(catcher.shape, Shape::Plane { .. }) {
            return None;
        }
        let smallest = blockers
            .iter()
            .map(|b| b.radius)
            .filter(|r| *r > 0.0 && r.is_finite())
            .fold(f64::INFINITY, f64::min);
        if !smallest.is_finite() {
            return None;
        }
        let origin = catcher.world_point(DVec3::ZERO);
        let axis = |v: DVec3| (catcher.world_point(v) - origin).normalize_or_zero();
        let normal = catcher.world_normal(DVec3::Y);
        let axes = [axis(DVec3::X), axis(DVec3::Z)];
        if normal == DVec3::ZERO || axes.contains(&DVec3::ZERO) {
            return None;
        }
        Some(Lattice {
            id: catcher.id,
            origin,
            axes,
            normal,
            h: smallest * ROOT_CELL / (1u64 << LEVELS) as f64,
            open: [light.irradiance(normal), light.irradiance(-normal)],
            light,
            blockers,
            vertices: (0..SHARDS).map(|_| Mutex::new(HashMap::new())).collect(),
        })
    }

    /// The share of light left at point `p` of the catcher, seen from the side of normal
    /// `n`, by a pixel whose footprint there is `footprint` metres across.
    pub fn share(&self, p: DVec3, n: DVec3, footprint: f64, memo: &mut Memo) -> Vec3 {
        let up = n.dot(self.normal) >= 0.0;
        let d = p - self.origin;
        let (u, v) = (d.dot(self.axes[0]) / self.h, d.dot(self.axes[1]) / self.h);
        // The finest levels read: cells a PER_FOOTPRINT-th of the footprint (finer would not
        // show), between two levels `cap` and `cap + 1` by how far the footprint lies between
        // their sizes, so that a point's shadow changes smoothly as the camera comes closer
        // or moves away. The descent starts from the roots wherever the camera is.
        let level_of_footprint = (footprint / PER_FOOTPRINT / self.h).log2().clamp(0.0, 50.0);
        let cap = level_of_footprint.floor() as u32;
        let blend = (level_of_footprint - cap as f64) as f32;
        let start = LEVELS;
        let cell_at = |level: u32| {
            let s = (1u64 << level) as f64;
            ((u / s).floor() as i64, (v / s).floor() as i64)
        };
        let read = |leaf: &Leaf| {
            let fine = bilinear(&leaf.corners, u, v, leaf.level);
            match &leaf.upper {
                Some(c) => fine.lerp(bilinear(c, u, v, leaf.level + 1), blend),
                None => fine,
            }
        };
        if let Some(leaf) = &memo.leaf {
            // The same descent from the same level to the same caps ends in the same cells.
            let reusable = leaf.id == self.id
                && leaf.up == up
                && leaf.start == start
                && leaf.cap == cap
                && leaf.cell == cell_at(leaf.level)
                && (leaf.upper.is_none() || leaf.upper_cell == cell_at(leaf.level + 1));
            if reusable {
                return read(leaf);
            }
        }
        let mut level = start;
        let mut above: Option<([Vec3; 4], (i64, i64))> = None;
        loop {
            let cell = cell_at(level);
            let s = 1i64 << level;
            let (i, j) = (cell.0 * s, cell.1 * s);
            let corners = [
                self.vertex(i, j, up),
                self.vertex(i + s, j, up),
                self.vertex(i, j + s, up),
                self.vertex(i + s, j + s, up),
            ];
            let smooth = level == 0 || {
                let (lo, hi) = corners
                    .iter()
                    .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), c| {
                        (lo.min(*c), hi.max(*c))
                    });
                (hi - lo).max_element() <= SMOOTH || {
                    let mean = (corners[0] + corners[1] + corners[2] + corners[3]) * 0.25;
                    let centre = self.vertex(i + s / 2, j + s / 2, up);
                    (centre - mean).abs().max_element() <= SMOOTH
                }
            };
            if smooth || level <= cap {
                // Stopped at `cap` itself, the cell above it on the way is where `cap + 1`
                // would have stopped.
                let upper = above.filter(|_| level == cap);
                let leaf = Leaf {
                    id: self.id,
                    start,
                    cap,
                    level,
                    cell,
                    up,
                    corners,
                    upper: upper.map(|u| u.0),
                    upper_cell: upper.map_or((0, 0), |u| u.1),
                };
                let value = read(&leaf);
                memo.leaf = Some(leaf);
                return value;
            }
            above = Some((corners, cell));
            level -= 1;
        }
    }

    /// The share of light left at lattice vertex `(i, j)` (in finest cells), on the side
    /// `up` of the catcher.
    fn vertex(&self, i: i64, j: i64, up: bool) -> Vec3 {
        let key = (i, j, up);
        let shard = &self.vertices[shard_of(key)];
        if let Some(v) = shard.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return *v;
        }
        let p = self.origin + (self.axes[0] * i as f64 + self.axes[1] * j as f64) * self.h;
        let n = if up { self.normal } else { -self.normal };
        let share = ratio(
            self.open[usize::from(!up)],
            self.light.hidden(p, n, self.blockers),
        );
        shard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key, share);
        share
    }

    /// How many vertices were computed.
    pub fn vertices(&self) -> usize {
        self.vertices
            .iter()
            .map(|s| s.lock().unwrap_or_else(|e| e.into_inner()).len())
            .sum()
    }
}

/// The corners' bilinear value at `(u, v)` (finest cells) in the cell of `level` holding it.
fn bilinear(c: &[Vec3; 4], u: f64, v: f64, level: u32) -> Vec3 {
    let s = (1u64 << level) as f64;
    let (fx, fy) = ((u / s).fract_pos() as f32, (v / s).fract_pos() as f32);
    c[0].lerp(c[1], fx).lerp(c[2].lerp(c[3], fx), fy)
}

/// A shard for a vertex key: a mix of its coordinates.
fn shard_of((i, j, up): VertexKey) -> usize {
    let h = (i as u64)
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add((j as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F))
        ^ u64::from(up);
    (h >> 58) as usize % SHARDS
}

/// `x - floor(x)`, in [0, 1).
trait FractPos {
    fn fract_pos(self) -> f64;
}

impl FractPos for f64 {
    fn fract_pos(self) -> f64 {
        self - self.floor()
    }
}
