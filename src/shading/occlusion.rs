//! The world's light that near objects hide: visibility only, the world at infinity.
//!
//! Greene's environment map lights every point of an object as if nothing stood between it
//! and the world (sections 1-3). With near objects that is wrong where they hide part of the
//! world from a point: a ball's shadow on the ground, a ball darkening its neighbour's side.
//! [`WorldLight`] answers, for a point `p` with normal `n` and a set of blockers, how much of
//! the world's irradiance `E(n) = sum L max(0, n . w) dW` over the world's texels the
//! blockers hide from `p`, per channel, with one visibility test per texel where a blocker's
//! silhouette crosses it, as a brute-force sum over every texel would, but looking only where
//! the blockers are.
//!
//! The texels are held in a quadtree per cube face (level 0 the texels, each level above
//! merging 2 x 2): each node keeps `sum L dW`, the first moments `sum L w dW` per channel
//! (so a node wholly above the horizon of `n` gives `n . m` at once) and a cone holding its
//! texels. A query descends only into nodes whose cone meets a blocker's bounding cone as
//! seen from `p`; a node wholly inside an exact sphere's disc and above the horizon is hidden
//! whole, without rays; a texel the blockers' cones cross is tested by one shadow ray through
//! its centre ([`Instance::blocks`]).

use glam::{DVec3, Vec3};

use crate::filter::Sampler;
use crate::math::geom::{CubeFace, FaceSet};
use crate::scene::Instance;
use crate::world::bake::bake;
use crate::world::cubemap::FaceTexels;
use crate::world::mip::texel_solid_angle;

/// One block of texels.
#[derive(Clone, Copy, Debug)]
struct Node {
    /// `sum L dW` per channel.
    e: DVec3,
    /// Per channel `c`, `sum L_c w dW` (`w` each texel's centre direction).
    m: [DVec3; 3],
    /// A cone holding every direction of the block: its unit axis and half-angle.
    axis: DVec3,
    half: Arc,
}

impl Node {
    /// `sum L (n . w) dW` per channel: the block's irradiance on `n` when it is wholly above
    /// the horizon.
    fn on(&self, n: DVec3) -> DVec3 {
        DVec3::new(self.m[0].dot(n), self.m[1].dot(n), self.m[2].dot(n))
    }
}

/// The face edge of the world's light that shadows and occlusion are computed from
/// ([`WorldLight::of`]).
pub const LIGHT_EDGE: usize = 32;

/// The level of detail of the world's light in renders ([`WorldLight::with_detail`]): a
/// block is decided whole once its angle is at most this share of a blocker's angular
/// radius. Against the brute force over every texel, the shadow layer of `plate_shadows`
/// keeps within the step's goals (`worldproj report --only paths`).
pub const LIGHT_DETAIL: f64 = 0.15;

/// The world's texels as a quadtree of light for visibility queries (see the module notes).
pub struct WorldLight {
    /// The face edge of level 0.
    n: usize,
    /// Level `k` has `g_k` blocks a face side; nodes are indexed `face * g * g + y * g + x`.
    levels: Vec<(usize, Vec<Node>)>,
    /// With a level of detail ([`WorldLight::with_detail`]): a block whose angle is at most
    /// this share of a blocker's angular radius is decided whole, by one shadow ray through
    /// its axis.
    detail: Option<f64>,
}

/// A near object as it may hide the world from a point: its bounding cone from there.
struct Cone<'a> {
    inst: &'a Instance,
    axis: DVec3,
    /// The bounding sphere's angular radius from the point (the whole sphere of directions
    /// when the point is inside it).
    half: Arc,
    /// An exact sphere's angular radius (the object is its bounding sphere), if it is one.
    exact: Option<Arc>,
}

/// A cone's half-angle (from 0 to pi), by its cosine and sine,
/// so that the tests a traversal makes are dot products against precomputed values.
#[derive(Clone, Copy, Debug)]
struct Arc {
    cos: f64,
    sin: f64,
    /// The angle itself (radians).
    rad: f64,
}

impl Arc {
    /// The angle whose sine is `sin` (in [0, 1]), at most a right angle.
    fn new(sin: f64) -> Arc {
        let sin = sin.clamp(0.0, 1.0);
        Arc {
            cos: (1.0 - sin * sin).sqrt(),
            sin,
            rad: sin.asin(),
        }
    }

    /// The angle `a` (radians, in [0, pi]).
    fn of(a: f64) -> Arc {
        let rad = a.clamp(0.0, std::f64::consts::PI);
        let (sin, cos) = rad.sin_cos();
        Arc { cos, sin, rad }
    }

    /// Half-angle pi: every direction.
    fn whole() -> Arc {
        Arc {
            cos: -1.0,
            sin: 0.0,
            rad: std::f64::consts::PI,
        }
    }

    /// Whether a cone of this half-angle whose axis makes cosine `t` with a normal lies
    /// wholly above the normal's horizon (angle to the normal plus half-angle at most a
    /// right angle).
    fn above(self, t: f64) -> bool {
        self.cos >= 0.0 && t >= self.sin
    }

    /// Whether it lies wholly below the horizon.
    fn below(self, t: f64) -> bool {
        self.cos >= 0.0 && t <= -self.sin
    }

    /// Whether two cones of half-angles `self` and `other` whose axes make cosine `d` meet:
    /// the angle between the axes below the sum of the half-angles.
    fn plus_holds(self, other: Arc, d: f64) -> bool {
        // When a + b reaches pi (its sine is negative, or zero with a negative cosine) the
        // cones always meet; below, the axes' cosine must exceed cos(a + b).
        let sum_sin = self.sin * other.cos + self.cos * other.sin;
        let sum_cos = self.cos * other.cos - self.sin * other.sin;
        sum_sin < 0.0 || (sum_sin <= 0.0 && sum_cos < 0.0) || d > sum_cos
    }

    /// Whether a cone of half-angle `inner` whose axis makes cosine `d` with this cone's
    /// lies wholly inside it: the angle between the axes plus `inner` below this angle.
    fn minus_holds(self, inner: Arc, d: f64) -> bool {
        // The difference self - inner must be positive, and d above its cosine.
        let diff_sin = self.sin * inner.cos - self.cos * inner.sin;
        let diff_cos = self.cos * inner.cos + self.sin * inner.sin;
        diff_sin > 0.0 && d > diff_cos
    }
}

impl WorldLight {
    /// The quadtree of `world`'s texels (rows a half-cube does not store give no light).
    pub fn new<T: FaceTexels>(world: &T) -> WorldLight {
        WorldLight::with_edge(world, usize::MAX)
    }

    /// The quadtree of `world` with at most `edge` blocks a face side at its finest level:
    /// each finest block sums its texels' light and first moments exactly (their own
    /// directions and solid angles), and a shadow ray through the block's centre stands for
    /// all of them.
    pub fn with_edge<T: FaceTexels>(world: &T, edge: usize) -> WorldLight {
        let fine = world.size();
        // Texels a finest block side, and finest blocks a face side.
        let k = fine.div_ceil(edge.clamp(1, fine.max(1)));
        let n = fine.div_ceil(k.max(1));
        let fine_corner = |i: usize| 2.0 * i as f64 / fine as f64 - 1.0;
        let corner = |i: usize| fine_corner((i * k).min(fine));
        let mut texels = Vec::with_capacity(6 * n * n);
        for face in CubeFace::ALL {
            for y in 0..n {
                for x in 0..n {
                    let (mut e, mut m) = (DVec3::ZERO, [DVec3::ZERO; 3]);
                    for fy in y * k..((y + 1) * k).min(world.rows(face)) {
                        for fx in x * k..((x + 1) * k).min(fine) {
                            let l = world.stored(face, fx, fy).as_dvec3();
                            let de = l * texel_solid_angle(fine, fx, fy);
                            let w = face_dir(
                                face,
                                0.5 * (fine_corner(fx) + fine_corner(fx + 1)),
                                0.5 * (fine_corner(fy) + fine_corner(fy + 1)),
                            );
                            e += de;
                            m[0] += w * de.x;
                            m[1] += w * de.y;
                            m[2] += w * de.z;
                        }
                    }
                    let a = [corner(x), corner(x + 1)];
                    let b = [corner(y), corner(y + 1)];
                    let axis = face_dir(face, 0.5 * (a[0] + a[1]), 0.5 * (b[0] + b[1]));
                    texels.push(Node {
                        e,
                        m,
                        axis,
                        half: Arc::of(block_half_angle(face, axis, a, b)),
                    });
                }
            }
        }
        let mut levels = vec![(n, texels)];
        // Texels a block side at the level being built.
        let mut span = 1;
        while let Some((g, below)) = levels.last().filter(|(g, _)| *g > 1) {
            let (g0, g) = (*g, g.div_ceil(2));
            span *= 2;
            let mut nodes = Vec::with_capacity(6 * g * g);
            for face in CubeFace::ALL {
                for y in 0..g {
                    for x in 0..g {
                        let (mut e, mut m) = (DVec3::ZERO, [DVec3::ZERO; 3]);
                        for (cx, cy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                            let (bx, by) = (2 * x + cx, 2 * y + cy);
                            if bx < g0 && by < g0 {
                                let c = &below[face.index() * g0 * g0 + by * g0 + bx];
                                e += c.e;
                                for (m, cm) in m.iter_mut().zip(c.m) {
                                    *m += cm;
                                }
                            }
                        }
                        let a = [corner(x * span), corner(((x + 1) * span).min(n))];
                        let b = [corner(y * span), corner(((y + 1) * span).min(n))];
                        let axis = face_dir(face, 0.5 * (a[0] + a[1]), 0.5 * (b[0] + b[1]));
                        nodes.push(Node {
                            e,
                            m,
                            axis,
                            half: Arc::of(block_half_angle(face, axis, a, b)),
                        });
                    }
                }
            }
            levels.push((g, nodes));
        }
        WorldLight {
            n,
            levels,
            detail: None,
        }
    }

    /// This tree deciding a block whole, by one shadow ray through its axis, once its angle
    /// is at most `share` of the angular radius of the blockers it meets: a large, near
    /// blocker's wide penumbra takes as many rays as a small one's, and the texels of a
    /// block split by a silhouette count all or nothing (the report's figures give the
    /// error).
    pub fn with_detail(self, share: f64) -> WorldLight {
        WorldLight {
            detail: Some(share),
            ..self
        }
    }

    /// The world `sampler` reads as light, [`LIGHT_EDGE`] texels a face edge (its pyramid's
    /// base level reduced, or its world baked), at the renders' [`LIGHT_DETAIL`].
    pub fn of(sampler: &Sampler) -> WorldLight {
        match sampler.pyramid() {
            Some(p) => WorldLight::with_edge(p.base(), LIGHT_EDGE),
            None => {
                let world = sampler
                    .world()
                    .expect("a sampler without a pyramid keeps its world");
                WorldLight::new(&bake(world, LIGHT_EDGE, FaceSet::ALL))
            }
        }
        .with_detail(LIGHT_DETAIL)
    }

    /// The face edge of the texels.
    pub fn size(&self) -> usize {
        self.n
    }

    /// The world's irradiance on a surface of unit normal `n` with nothing in the way:
    /// `sum L max(0, n . w) dW` over every texel, per channel.
    pub fn irradiance(&self, n: DVec3) -> DVec3 {
        let mut sum = DVec3::ZERO;
        let top = self.levels.len() - 1;
        let mut stack: Vec<(usize, usize)> = (0..6).map(|f| (top, f)).collect();
        while let Some((level, i)) = stack.pop() {
            let node = &self.levels[level].1[i];
            let t = n.dot(node.axis);
            if node.half.below(t) {
                continue;
            }
            if node.half.above(t) {
                sum += node.on(n);
            } else if level == 0 {
                sum += node.e * t.max(0.0);
            } else {
                stack.extend(self.children(level, i).map(|c| (level - 1, c)));
            }
        }
        sum
    }

    /// The part of [`WorldLight::irradiance`] at `p` (normal `n`) that `blockers` hide: the
    /// texels whose centre direction from `p` meets one of them, per channel.
    pub fn hidden(&self, p: DVec3, n: DVec3, blockers: &[Instance]) -> DVec3 {
        self.hidden_by(p, n, blockers.iter())
    }

    /// [`WorldLight::hidden`] by the blockers `blockers` yields.
    pub fn hidden_by<'i>(
        &self,
        p: DVec3,
        n: DVec3,
        blockers: impl Iterator<Item = &'i Instance>,
    ) -> DVec3 {
        let cones: Vec<Cone> = blockers
            .map(|inst| {
                let to = inst.centre - p;
                let d = to.length();
                let sin = (inst.radius / d).min(1.0);
                let half = if d > inst.radius {
                    Arc::new(sin)
                } else {
                    Arc::whole()
                };
                let exact = inst.round_sphere().and_then(|(c, r)| {
                    let d = (c - p).length();
                    (d > r).then(|| Arc::new(r / d))
                });
                Cone {
                    inst,
                    axis: if d > 0.0 { to / d } else { DVec3::Y },
                    half,
                    exact,
                }
            })
            .collect();
        if cones.is_empty() {
            return DVec3::ZERO;
        }
        let mut sum = DVec3::ZERO;
        let top = self.levels.len() - 1;
        let mut stack: Vec<(usize, usize)> = (0..6).map(|f| (top, f)).collect();
        while let Some((level, i)) = stack.pop() {
            let node = &self.levels[level].1[i];
            let t = n.dot(node.axis);
            if node.half.below(t) {
                continue;
            }
            let meets = |c: &Cone| node.half.plus_holds(c.half, node.axis.dot(c.axis));
            if !cones.iter().any(meets) {
                continue;
            }
            let inside = cones.iter().any(|c| {
                c.exact
                    .is_some_and(|r| r.minus_holds(node.half, node.axis.dot(c.axis)))
            });
            let coarse = level > 0
                && node.half.above(t)
                && self.detail.is_some_and(|share| {
                    cones
                        .iter()
                        .filter(|c| meets(c))
                        .all(|c| node.half.rad <= share * c.half.rad)
                });
            if inside && node.half.above(t) {
                sum += node.on(n);
            } else if coarse {
                let blocked = cones
                    .iter()
                    .any(|c| meets(c) && c.inst.blocks(p, node.axis, f64::INFINITY));
                if blocked {
                    sum += node.on(n);
                }
            } else if level == 0 {
                let blocked = || {
                    cones
                        .iter()
                        .any(|c| meets(c) && c.inst.blocks(p, node.axis, f64::INFINITY))
                };
                if t > 0.0 && blocked() {
                    sum += node.e * t;
                }
            } else {
                stack.extend(self.children(level, i).map(|c| (level - 1, c)));
            }
        }
        sum
    }

    /// The share of the world's irradiance at `p` (normal `n`) that reaches it past
    /// `blockers`, per channel: 1 where nothing is hidden (or the world gives no light).
    pub fn unhidden_ratio(&self, p: DVec3, n: DVec3, blockers: &[Instance]) -> Vec3 {
        ratio(self.irradiance(n), self.hidden(p, n, blockers))
    }

    /// The blocks of level `level - 1` that block `i` of `level` merges.
    fn children(&self, level: usize, i: usize) -> impl Iterator<Item = usize> {
        let (g0, g) = (self.levels[level - 1].0, self.levels[level].0);
        let face = i / (g * g);
        let (y, x) = ((i % (g * g)) / g, i % g);
        [(0, 0), (1, 0), (0, 1), (1, 1)]
            .into_iter()
            .map(move |(cx, cy)| (2 * x + cx, 2 * y + cy))
            .filter(move |&(bx, by)| bx < g0 && by < g0)
            .map(move |(bx, by)| face * g0 * g0 + by * g0 + bx)
    }
}

/// `(total - hidden) / total` per channel, 1 where the total is zero.
pub fn ratio(total: DVec3, hidden: DVec3) -> Vec3 {
    let r = |t: f64, h: f64| {
        if t > 0.0 {
            ((t - h) / t).clamp(0.0, 1.0) as f32
        } else {
            1.0
        }
    };
    Vec3::new(
        r(total.x, hidden.x),
        r(total.y, hidden.y),
        r(total.z, hidden.z),
    )
}

/// The angle between unit vectors, robust near 0 and pi.
fn angle(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// The unit direction through face coordinates `(a, b)` of `face`.
fn face_dir(face: CubeFace, a: f64, b: f64) -> DVec3 {
    (face.normal() + face.right() * a + face.down() * b).normalize()
}

/// A half-angle (radians) around `axis` that holds every direction of the face rectangle
/// `[a0, a1] x [b0, b1]`: the largest angle to its corners and edge midpoints, widened by
/// a twentieth (a gnomonic rectangle's farthest point from an off-centre axis may lie a
/// little inside an edge).
fn block_half_angle(face: CubeFace, axis: DVec3, a: [f64; 2], b: [f64; 2]) -> f64 {
    let am = 0.5 * (a[0] + a[1]);
    let bm = 0.5 * (b[0] + b[1]);
    let mut half: f64 = 0.0;
    for (x, y) in [
        (a[0], b[0]),
        (a[1], b[0]),
        (a[0], b[1]),
        (a[1], b[1]),
        (am, b[0]),
        (am, b[1]),
        (a[0], bm),
        (a[1], bm),
    ] {
        half = half.max(angle(axis, face_dir(face, x, y)));
    }
    half * 1.05 + 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cone tests by sines and cosines against the same tests on the angles themselves,
    /// over random half-angles from 0 to pi and axes at random angles.
    #[test]
    fn cone_tests_agree_with_the_angles() {
        let mut rng = crate::math::Rng(11);
        let pi = std::f64::consts::PI;
        for _ in 0..100_000 {
            let (a, b, g) = (rng.range(0.0, pi), rng.range(0.0, pi), rng.range(0.0, pi));
            let (ca, cb) = (Arc::of(a), Arc::of(b));
            let d = g.cos();
            // Far from the boundaries, where rounding cannot decide.
            if (g - (a + b)).abs() > 1e-9 {
                assert_eq!(ca.plus_holds(cb, d), g < a + b, "{a} + {b} against {g}");
            }
            if (g + b - a).abs() > 1e-9 && a <= pi / 2.0 {
                assert_eq!(ca.minus_holds(cb, d), g + b < a, "{a} - {b} against {g}");
            }
            let t = (rng.range(0.0, pi)).cos();
            let angle = t.acos();
            if (angle + a - pi / 2.0).abs() > 1e-9 {
                assert_eq!(ca.above(t), angle + a < pi / 2.0, "above: {a}, {angle}");
            }
            if (angle - a - pi / 2.0).abs() > 1e-9 {
                assert_eq!(ca.below(t), angle - a > pi / 2.0, "below: {a}, {angle}");
            }
        }
        assert!(Arc::whole().plus_holds(Arc::of(0.0), -1.0));
        assert!(Arc::new(1.0).cos.abs() < 1e-15);
    }

    /// Every texel's direction lies within its block's cone at every level.
    #[test]
    fn blocks_hold_their_texels() {
        let world = crate::world::CubeMap::new(12, false);
        let light = WorldLight::new(&world);
        for (level, (g, nodes)) in light.levels.iter().enumerate() {
            for (i, node) in nodes.iter().enumerate() {
                let mut leaves = vec![(level, i)];
                while let Some((l, j)) = leaves.pop() {
                    if l == 0 {
                        let w = light.levels[0].1[j].axis;
                        assert!(
                            angle(node.axis, w) <= node.half.sin.atan2(node.half.cos),
                            "level {level} ({g} a side) block {i}"
                        );
                    } else {
                        leaves.extend(light.children(l, j).map(|c| (l - 1, c)));
                    }
                }
            }
        }
    }
}
