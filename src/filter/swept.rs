//! The swept kernel: what a pixel sees while its footprint moves during the shutter (Greene
//! 1986, section 9, "the region of texture traversed by the projection of an output pixel").
//! The still EWA kernel is integrated along the pixel's path in closed form, on one mip level.
//!
//! In coordinates where the still ellipse is the unit disc (after the texel box correction of
//! [`super::kernel::level_semi2`]), a texel at distance `e` across the path and `a` along it
//! from its middle, the path of length `L` with time density `1 + gamma p` at path point `p`,
//! gets `integral over u in [a - L/2, a + L/2], |u| < h of (1 + gamma (a - u)) k(e, u) du`,
//! with `k = exp(-2 (e^2 + u^2)) - exp(-2)` and `h = sqrt(1 - e^2)`; without the density that
//! is `exp(-2 e^2) (G(u1) - G(u0)) - exp(-2) (u1 - u0)` (see [`end_weight`] for the rest). That
//! is exact for a straight path at constant speed, the case of a pan, where great circles are
//! straight lines in the plane of a cube face; for a bowed path `e` is the distance normal to
//! the arc, which holds while the arc turns little over the kernel's width (the split in
//! [`crate::pipeline::motion`] bounds its turn in the face's plane; an ellipse much thinner
//! across the motion than along it makes the turn larger here, and the model rougher).

use std::sync::OnceLock;

use glam::{DVec2, DVec3, Vec3, Vec4};

use super::axes::{texel_axes, Axes};
use super::ewa::{ewa_on_level, MAX_TAPS};
use super::kernel::{level_semi2, KERNEL_FLOOR, KERNEL_VARIANCE};
use super::sphere::SPHERE_RADIUS;
use super::texels::{Level, BORDER};
use super::{Filter, FilterOptions, Footprint, Sampler};
use crate::math::geom::{CubeFace, FaceUv};
use crate::math::numeric::{ceil_i, floor_i, floor_log2, sym2_eigen};
use crate::world::Lookup;

/// How far from its face's axis a swept path may reach: every point of a path the kernel
/// models lies within about 55 degrees of the axis of the face holding its middle (0.44 of a
/// face's half-width beyond its edge), where the face's plane still maps the sphere with
/// little stretch. The motion split keeps segments within it; the kernel falls back to one
/// Gaussian for paths beyond it.
pub const SWEPT_MIN_FACE_COS: f64 = 0.57;

/// Largest turn of a swept kernel's arc: the slope of its parabola at the ends
/// (4 bow / chord; 0.3 is about 17 degrees). Within it the kernel matches the mean of still
/// kernels along the path within 0.8% of the texture's range (the bound `tests` asserts).
pub const SWEPT_MAX_SLOPE: f64 = 0.3;

impl Sampler {
    /// What a pixel sees while its footprint `fp` moves along the path through `from`, `fp.dir`
    /// and `to` (directions at the start, middle and end of a stretch of the shutter, open
    /// as a box over it): the still EWA kernel integrated along the path, modelled in the
    /// plane of the face holding `fp.dir` as the chord from `from` to `to` plus the middle's
    /// offset from the chord's middle times `4 t (1 - t)` at time `t` (a parabolic arc
    /// across, uneven speed along). The integral along the path is closed-form (see the
    /// module docs), and exact for a pixel moving at constant speed along a line in the face.
    /// Chains of such paths meet without seams, since their sum is the integral along the
    /// chain.
    ///
    /// Only EWA has a swept kernel: the other filters answer the still lookup of `fp` (the
    /// motion renderer gives them sub-frames instead). Wide footprints (the whole-sphere path)
    /// and paths that leave reach of the face ([`SWEPT_MIN_FACE_COS`]) fall back to one
    /// Gaussian with the segment's variance ([`swept_footprint`]); a footprint and motion
    /// within a texel, to the still lookup.
    pub fn sample_swept(&self, fp: &Footprint, from: DVec3, to: DVec3) -> Option<Vec3> {
        self.sample_swept_with(fp, from, to, &self.opts)
    }

    /// [`Sampler::sample_swept`] with the kernels tuned by `opts` instead of the sampler's own.
    pub fn sample_swept_with(
        &self,
        fp: &Footprint,
        from: DVec3,
        to: DVec3,
        opts: &FilterOptions,
    ) -> Option<Vec3> {
        let (Some((mip, below)), Filter::Ewa) = (self.pyramid_and_policy(), self.filter) else {
            return self.sample_with(fp, opts);
        };
        let gaussian = || self.sample_with(&swept_footprint(fp, to - from), opts);
        let bound = (fp.dx.length_squared() + fp.dy.length_squared()).sqrt();
        if bound.is_nan() || bound > SPHERE_RADIUS || !(from - to).is_finite() {
            return gaussian();
        }
        let base = mip.base();
        let p = match base.locate(fp.dir, below) {
            Lookup::Refused => return None,
            Lookup::Constant(c) => return Some(c),
            Lookup::At(p) => p,
        };
        let (face, n0) = (p.face, mip.n0 as f64);
        // The three points (unit directions) in the face's plane, in level-0 texels.
        let plane = |d: DVec3| -> Option<DVec2> {
            let m = d.dot(face.normal());
            (m > SWEPT_MIN_FACE_COS).then(|| {
                DVec2::new(
                    (d.dot(face.right()) / m + 1.0) * 0.5 * n0,
                    (d.dot(face.down()) / m + 1.0) * 0.5 * n0,
                )
            })
        };
        let (Some(a), Some(b), Some(c)) = (plane(from), plane(to), plane(fp.dir)) else {
            return gaussian();
        };
        let Some(still) = texel_axes(p, fp, mip.n0, opts.max_anisotropy) else {
            return self.sample_with(fp, opts);
        };
        let motion = b - a;
        let centre = (a + b) * 0.5;
        let bow = c - centre;
        // The level: where the still ellipse's minor axis is about a texel, or coarser, so that
        // the swept region is at most `max_swept_anisotropy` times longer than wide and the
        // cost stays bounded however far the pixel moves.
        let length = 0.5 * motion.length() + bow.length() + still.major;
        if !length.is_finite() || length < 1.0 || motion.length() < 0.01 {
            // Within a texel, motion included, or hardly moving: the still lookup is as good.
            return self.sample_with(fp, opts);
        }
        let lod =
            floor_log2(still.minor.max(length / opts.max_swept_anisotropy) * opts.lod_bias.exp2())
                .max(0) as usize;
        let centre_uv = FaceUv {
            face,
            uv: centre / n0,
        };
        // One level, the finer of the two around `lod`, where the kernel is at least as wide as
        // wanted and not clamped to a texel: its discrete weights change smoothly with the
        // footprint, and the texel box correction keeps the change at the switch to the next
        // level small; blending two levels, as the still lookup does, would read both.
        // A level where the region would take more than `MAX_TAPS` (a long path across a
        // wide ellipse) passes to the next coarser one.
        let last = mip.last();
        let correction = opts.box_correction;
        Some(
            (lod.clamp(mip.first, last)..=last)
                .find_map(|k| {
                    let l = mip.level(k);
                    let scale = l.edge / n0;
                    capsule_on_level(l, centre_uv, &still, motion, bow, scale, correction)
                })
                .unwrap_or_else(|| mip.level(last).bilinear(centre_uv)),
        )
    }
}

/// A footprint swept along `motion` (the chord of the path, a direction difference) as one
/// ellipse with a box's time spread, `|m|^2 / 12`: the still footprint's covariance plus the
/// motion's, refactored into two columns so that the still filters take it unchanged. The
/// kernel's variance is `KERNEL_VARIANCE` times its squared semi-axis, which converts. The
/// swept kernel's fallback where it has no face plane to work in.
pub fn swept_footprint(fp: &Footprint, motion: DVec3) -> Footprint {
    let (ea, eb) = fp.dir.any_orthonormal_pair();
    let cols = [
        DVec2::new(ea.dot(fp.dx), eb.dot(fp.dx)),
        DVec2::new(ea.dot(fp.dy), eb.dot(fp.dy)),
        DVec2::new(ea.dot(motion), eb.dot(motion)) * (1.0 / (12.0 * KERNEL_VARIANCE)).sqrt(),
    ];
    let (mut p, mut q, mut r) = (0.0, 0.0, 0.0);
    for c in cols {
        p += c.x * c.x;
        q += c.x * c.y;
        r += c.y * c.y;
    }
    let (l1, l2, c, s) = sym2_eigen(p, q, r);
    let u1 = ea * c + eb * s;
    let u2 = eb * c - ea * s;
    Footprint {
        dir: fp.dir,
        dx: u1 * l1.sqrt(),
        dy: u2 * l2.sqrt(),
    }
}

/// The swept kernel's tables, built once.
struct SweptTables {
    /// `G(u) = integral of exp(-2 t^2) over [0, u]` on [-1, 1] at 513 points, for linear
    /// interpolation.
    gauss: [f32; 513],
    /// `exp(-2 x)` over x in [0, 1) at 1024 points.
    exp: [f32; 1024],
    /// The kernel where the path covers the whole chord across the disc at squared distance
    /// `e2` from its line, `2 exp(-2 e2) G(h) - 2 exp(-2) h` with `h = sqrt(1 - e2)`, over e2
    /// in [0, 1) at 1024 points.
    interior: [f32; 1024],
}

impl SweptTables {
    fn get() -> &'static SweptTables {
        static T: OnceLock<SweptTables> = OnceLock::new();
        T.get_or_init(|| {
            let g = |t: f64| (-2.0 * t * t).exp();
            // Simpson's rule on `k` intervals of [0, x].
            let integral = |x: f64, k: usize| -> f64 {
                let dt = x / k as f64;
                (0..k)
                    .map(|j| {
                        let t0 = j as f64 * dt;
                        dt / 6.0 * (g(t0) + 4.0 * g(t0 + 0.5 * dt) + g(t0 + dt))
                    })
                    .sum()
            };
            SweptTables {
                gauss: std::array::from_fn(|i| integral(i as f64 / 256.0 - 1.0, 256) as f32),
                exp: std::array::from_fn(|i| (-2.0 * (i as f64 + 0.5) / 1024.0).exp() as f32),
                interior: std::array::from_fn(|i| {
                    let e2 = (i as f64 + 0.5) / 1024.0;
                    let h = (1.0 - e2).sqrt();
                    (2.0 * (-2.0 * e2).exp() * integral(h, 64) - 2.0 * (-2.0f64).exp() * h) as f32
                }),
            }
        })
    }

    /// `G(u)`, interpolated; `u` clamped to [-1, 1].
    #[inline]
    fn gauss(&self, u: f64) -> f64 {
        let x = (u.clamp(-1.0, 1.0) + 1.0) * 256.0;
        let i = (x as usize).min(511);
        let t = x - i as f64;
        self.gauss[i] as f64 * (1.0 - t) + self.gauss[i + 1] as f64 * t
    }

    /// `exp(-2 x)` for x in [0, 1).
    #[inline]
    fn exp(&self, x: f64) -> f64 {
        self.exp[((x * 1024.0) as usize).min(1023)] as f64
    }
}

/// The interior of one row of a swept kernel: the chord coordinates `e` (across) and `a`
/// (along) at the first texel and their steps, and the path's shape.
struct Run {
    e: f32,
    de: f32,
    a: f32,
    da: f32,
    sag: f32,
    sag_k: f32,
    gamma: f32,
    /// The arc's slope reaches `STEEP_SLOPE` somewhere.
    steep: bool,
}

impl Run {
    /// [`Run::sum`] of a straight path over texels in memory.
    #[inline]
    fn sum_straight(&self, interior: &[f32; 1024], texels: &[Vec4]) -> (Vec3, f32) {
        let (mut e, mut a) = (self.e, self.a);
        // Texels are (r, g, b, 1): the fourth lane sums the weights.
        let mut sum = Vec4::ZERO;
        for t in texels {
            let w = interior[((e * e * 1024.0) as u32).min(1023) as usize] * (1.0 + self.gamma * a);
            sum += *t * w;
            e += self.de;
            a += self.da;
        }
        (sum.truncate(), sum.w)
    }

    /// The weighted sum and the weight of texels `lo..=hi`, read through `fetch`.
    #[inline]
    fn sum(
        &self,
        interior: &[f32; 1024],
        curved: bool,
        lo: i64,
        hi: i64,
        fetch: impl Fn(i64) -> Vec3,
    ) -> (Vec3, f32) {
        match (curved, self.steep) {
            (false, _) => self.sum_along::<false, false>(interior, lo, hi, fetch),
            (true, false) => self.sum_along::<true, false>(interior, lo, hi, fetch),
            (true, true) => self.sum_along::<true, true>(interior, lo, hi, fetch),
        }
    }

    /// [`Run::sum`] for a path that is straight or bowed (`CURVED`), and, when bowed, steep
    /// enough somewhere (`STEEP`) for the slope to matter.
    #[inline]
    fn sum_along<const CURVED: bool, const STEEP: bool>(
        &self,
        interior: &[f32; 1024],
        lo: i64,
        hi: i64,
        fetch: impl Fn(i64) -> Vec3,
    ) -> (Vec3, f32) {
        let (mut e, mut a) = (self.e, self.a);
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f32);
        for x in lo..=hi {
            let (d, stretch) = if CURVED {
                // The offset from the arc, over sqrt(1 + slope^2): the distance normal to it.
                // Where the arc is steep the pixel moves faster along it (time is even along
                // the chord), so it spends 1 / sqrt(1 + slope^2) as long near each texel.
                let stretch = if STEEP {
                    let slope = 2.0 * self.sag_k * a;
                    1.0 / (1.0 + slope * slope).sqrt()
                } else {
                    1.0
                };
                ((e - self.sag + self.sag_k * a * a) * stretch, stretch)
            } else {
                (e, 1.0)
            };
            let d2 = d * d;
            // A straight run lies within the band; a bowed one spans the band the arc sweeps,
            // wider than the kernel, so some of its texels have no weight.
            if !CURVED || d2 < 1.0 {
                let w = interior[((d2 * 1024.0) as u32).min(1023) as usize]
                    * (1.0 + self.gamma * a)
                    * stretch;
                sum += fetch(x) * w;
                wsum += w;
            }
            e += self.de;
            a += self.da;
        }
        (sum, wsum)
    }
}

/// The swept kernel's weight (see [`capsule_on_level`]) at a texel near one end of a path at
/// least as long as the disc is wide (`half >= 1`): squared distance `e2 < 1` across,
/// `a` along from the middle, time density `1 + gamma a`. Only the near end cuts the
/// integral over the disc's chord, at `u = a - half` (or `-(a + half)` at the start), so with
/// `h = sqrt(1 - e2)`, the integral over `[u, h]` of the kernel is
/// `W0 = interior(e2) / 2 - (exp(-2 e2) G(u) - exp(-2) u)` and of `u` times it
/// `W1 = (exp(-2 e2) exp(-2 u^2) - exp(-2)) / 4 - exp(-2) (h^2 - u^2) / 2`
/// (as `exp(-2 e2) exp(-2 h^2) = exp(-2)`); no square root is taken.
#[inline]
fn end_weight(t: &SweptTables, e2: f64, a: f64, half: f64, gamma: f64) -> f32 {
    let h2 = 1.0 - e2;
    // Mirrored at the start, so that the cut is always at the lower limit.
    let (u, sign) = if a > 0.0 {
        (a - half, 1.0)
    } else {
        (-(a + half), -1.0)
    };
    if u >= 0.0 && u * u >= h2 {
        return 0.0;
    }
    let k = ((e2 * 1024.0) as usize).min(1023);
    let full = t.interior[k] as f64;
    if u < 0.0 && u * u >= h2 {
        return (full * (1.0 + gamma * a)) as f32;
    }
    let ex = t.exp[k] as f64;
    let w0 = 0.5 * full - (ex * t.gauss(u) - KERNEL_FLOOR * u);
    let w1 = 0.25 * (ex * t.exp(u * u) - KERNEL_FLOOR) - 0.5 * KERNEL_FLOOR * (h2 - u * u);
    ((1.0 + gamma * a) * w0 - gamma * sign * w1) as f32
}

/// [`end_weight`] for a path shorter than the disc is wide, where both ends may cut the
/// integral: over `[max(a - half, -h), min(a + half, h)]`.
fn short_weight(t: &SweptTables, e2: f64, a: f64, half: f64, gamma: f64) -> f32 {
    let h = (1.0 - e2).sqrt();
    let (u0, u1) = ((a - half).max(-h), (a + half).min(h));
    if u1 <= u0 {
        return 0.0;
    }
    let ex = t.exp(e2);
    let w0 = ex * (t.gauss(u1) - t.gauss(u0)) - KERNEL_FLOOR * (u1 - u0);
    let w1 =
        ex * 0.25 * (t.exp(u0 * u0) - t.exp(u1 * u1)) - KERNEL_FLOOR * 0.5 * (u1 * u1 - u0 * u0);
    ((1.0 + gamma * a) * w0 - gamma * w1) as f32
}

/// Below this slope of a bowed path, `1 / sqrt(1 + slope^2)` is taken as 1 (within 0.13%).
const STEEP_SLOPE: f64 = 0.05;

/// Below this sag (across the chord, in units of the kernel's radius), a swept path is
/// filtered as straight.
const SLIGHT_SAG: f64 = 0.2;

/// The still kernel swept along a path, on one level: the EWA kernel of `ax` (level-0
/// texels; `scale` converts, `correction` is the texel box) integrated along a parabolic arc
/// from `p - motion / 2` to `p + motion / 2` that passes `bow` off `p` at its middle (all in
/// level-0 texels); see the module docs. `None` when the region would take more than
/// [`MAX_TAPS`] texels on this level.
fn capsule_on_level(
    level: &Level,
    p: FaceUv,
    ax: &Axes,
    motion: DVec2,
    bow: DVec2,
    scale: f64,
    correction: f64,
) -> Option<Vec3> {
    let sweep = match Sweep::setup(level, p, ax, motion, bow, scale, correction) {
        Setup::Still => return Some(ewa_on_level(level, p, &ax.spread(), scale, correction)),
        Setup::TooLarge => return None,
        Setup::Path(s) => s,
    };
    let tables = SweptTables::get();
    // Lines are summed in f32 (a few dozen taps), lines into f64.
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
    for o in sweep.o0..=sweep.o1 {
        let (s, w) = sweep.line(o, tables);
        sum += s.as_dvec3();
        wsum += w as f64;
    }
    Some(if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        level.bilinear(p)
    })
}

/// What [`Sweep::setup`] found.
enum Setup<'a> {
    /// The motion is too short to whiten: the still kernel is the answer.
    Still,
    /// The region would take more than [`MAX_TAPS`] texels on this level.
    TooLarge,
    Path(Sweep<'a>),
}

/// A swept path on one level, ready to scan: the path's model in whitened coordinates (where
/// the still ellipse is the unit disc) and the texel box it covers, with scan lines along the
/// motion's main axis (rows, or columns when it is mostly vertical) so that each line crosses
/// the band the kernel sweeps lengthwise: few lines, long runs. `i` counts texels along a
/// line, `o` lines.
struct Sweep<'a> {
    level: &'a Level,
    face: CubeFace,
    /// The box lies within the face and its border: rows are read by index.
    inside: bool,
    cols: bool,
    /// The path's centre, along the lines and across them.
    ic: f64,
    oc: f64,
    i0: i64,
    i1: i64,
    o0: i64,
    o1: i64,
    /// Row vectors of the whitened coordinates along and across the chord, in (i, o) order.
    g_along: DVec2,
    g_across: DVec2,
    /// Half the chord's whitened length.
    half: f64,
    /// The arc's offset from the chord at its middle (0: straight), and `sag / half^2`.
    sag: f64,
    sag_k: f64,
    /// The arc's slope reaches `STEEP_SLOPE` somewhere.
    steep: bool,
    /// Time density `1 + gamma a` along the path (uneven speed).
    gamma: f64,
    /// The band the arc sweeps across the chord: centred `band_c` off it, half-width `band_r`.
    band_c: f64,
    band_r: f64,
}

impl<'a> Sweep<'a> {
    /// The path's model and box on `level`, or why there is no path to sweep.
    fn setup(
        level: &'a Level,
        p: FaceUv,
        ax: &Axes,
        motion: DVec2,
        bow: DVec2,
        scale: f64,
        correction: f64,
    ) -> Setup<'a> {
        let n = level.edge;
        // The still ellipse on this level, corrected for the texel box as EWA's is.
        let semi_major = level_semi2(ax.major * ax.major, scale, correction).sqrt();
        let semi_minor = level_semi2(ax.minor * ax.minor, scale, correction).sqrt();
        let (u_major, u_minor) = (DVec2::new(ax.c, ax.s), DVec2::new(-ax.s, ax.c));
        // Whitening W: texel offsets to coordinates where the ellipse is the unit disc.
        let white = |d: DVec2| DVec2::new(u_major.dot(d) / semi_major, u_minor.dot(d) / semi_minor);
        let (mt, bt) = (motion * scale, bow * scale);
        let mw = white(mt);
        let len = mw.length();
        if !len.is_finite() || len <= 1e-6 || !bt.is_finite() {
            return Setup::Still;
        }
        let along = mw / len;
        let across = DVec2::new(-along.y, along.x);
        // Row vectors: W^T v, so that g . d is the whitened coordinate along v.
        let wt = |v: DVec2| u_major * (v.x / semi_major) + u_minor * (v.y / semi_minor);
        let (g_along, g_across) = (wt(along), wt(across));
        let half = 0.5 * len;
        // The path: at time t in [0, 1], the chord's point plus the bow times 4 t (1 - t).
        // Across the chord that is an arc, offset sag (1 - a^2 / half^2) at `a`; along it,
        // uneven speed, which to first order is a time density along the path of 1 + gamma a
        // (the middle `beta` ahead of the chord's middle: gamma = 8 beta / len^2).
        let mut sag = white(bt).dot(across);
        let mut centre = DVec2::new(p.uv.x * n, p.uv.y * n);
        if sag.abs() < SLIGHT_SAG {
            // Slightly bowed: the straight kernel on the chord moved two thirds of the way to
            // the arc (the least-squares line through a parabola), within 0.13 of the disc's
            // radius of it everywhere; cheaper than following the arc. The shift is the bow's
            // part across the chord in the whitened metric (its part along is `gamma`'s).
            let shift = bt - mt * (white(bt).dot(mw) / (len * len));
            centre += shift * (2.0 / 3.0);
            sag = 0.0;
        }
        let (xc, yc) = (centre.x, centre.y);
        let sag_k = sag / (half * half);
        // The arc's largest slope is at its ends, 2 sag / half.
        let steep = 2.0 * sag.abs() > STEEP_SLOPE * half;
        let gamma = (8.0 * white(bt).dot(along) / (len * len)).clamp(-0.9 / half, 0.9 / half);
        // Bounding box: the ellipse's box grown by half the motion each way, and by the bow.
        let (a2, b2) = (semi_major * semi_major, semi_minor * semi_minor);
        let hx = (a2 * ax.c * ax.c + b2 * ax.s * ax.s).sqrt() + 0.5 * mt.x.abs() + bt.x.abs();
        let hy = (a2 * ax.s * ax.s + b2 * ax.c * ax.c).sqrt() + 0.5 * mt.y.abs() + bt.y.abs();
        let (x0, x1) = (ceil_i(xc - 0.5 - hx), floor_i(xc - 0.5 + hx));
        let (y0, y1) = (ceil_i(yc - 0.5 - hy), floor_i(yc - 0.5 + hy));
        // Area: the ellipse plus the band it sweeps (half-width (1 + |sag| / 2) / |g_across|).
        let area = std::f64::consts::PI * semi_major * semi_minor
            + mt.length() * (2.0 + sag.abs()) / g_across.length();
        if area.is_nan() || area > MAX_TAPS as f64 {
            return Setup::TooLarge;
        }
        let inside = level.holds(p.face, x0, x1, y0, y1);
        let cols = mt.y.abs() > mt.x.abs();
        let sw = |v: DVec2| if cols { DVec2::new(v.y, v.x) } else { v };
        let (ic, oc) = if cols { (yc, xc) } else { (xc, yc) };
        let (i0, i1, o0, o1) = if cols {
            (y0, y1, x0, x1)
        } else {
            (x0, x1, y0, y1)
        };
        Setup::Path(Sweep {
            level,
            face: p.face,
            inside,
            cols,
            ic,
            oc,
            i0,
            i1,
            o0,
            o1,
            g_along: sw(g_along),
            g_across: sw(g_across),
            half,
            sag,
            sag_k,
            steep,
            gamma,
            band_c: 0.5 * sag,
            band_r: 1.0 + 0.5 * sag.abs(),
        })
    }

    /// The texel at `i` along line `o`.
    #[inline]
    fn fetch(&self, o: i64, i: i64) -> Vec3 {
        if self.cols {
            self.level.texel(self.face, o as isize, i as isize)
        } else {
            self.level.texel(self.face, i as isize, o as isize)
        }
    }

    /// The weighted sum and the weight of the texels of line `o`: the interior run, where the
    /// weight depends on the distance across alone, then the ends.
    fn line(&self, o: i64, tables: &SweptTables) -> (Vec3, f32) {
        let po = o as f64 + 0.5 - self.oc;
        let (Some(s1), Some(s2)) = (
            span(self.g_across, po, self.band_c, self.band_r),
            span(self.g_along, po, 0.0, self.half + 1.0),
        ) else {
            return (Vec3::ZERO, 0.0);
        };
        let lo = ceil_i(self.ic - 0.5 + s1.0.max(s2.0)).max(self.i0);
        let hi = floor_i(self.ic - 0.5 + s1.1.min(s2.1)).min(self.i1);
        if hi < lo {
            return (Vec3::ZERO, 0.0);
        }
        // A row of the face with its border (lines along rows only): texel i is at
        // `i + BORDER`.
        let row = (self.inside && !self.cols).then(|| self.level.row(self.face, o).0);
        // Both chord coordinates are linear along the line.
        let (e_line, a_line) = (self.g_across.y * po, self.g_along.y * po);
        let (mut rsum, mut rw) = (Vec3::ZERO, 0.0f32);
        // The interior: where the whole chord across the disc lies within the path, the
        // weight depends on the distance across alone (most of a long path's taps).
        let (i_lo, i_hi) = match span(self.g_along, po, 0.0, self.half - 1.0) {
            Some(s3) if self.half > 1.0 => (
                ceil_i(self.ic - 0.5 + s1.0.max(s3.0)).max(lo),
                floor_i(self.ic - 0.5 + s1.1.min(s3.1)).min(hi),
            ),
            _ => (hi + 1, hi),
        };
        let curved = self.sag != 0.0;
        if i_lo <= i_hi {
            // f32 from here, stepping along the line.
            let q = i_lo as f64 + 0.5 - self.ic;
            // There the density's odd part integrates to zero: the weight is the density at
            // the texel times the straight kernel's.
            let run = Run {
                e: (self.g_across.x * q + e_line) as f32,
                de: self.g_across.x as f32,
                a: (self.g_along.x * q + a_line) as f32,
                da: self.g_along.x as f32,
                sag: self.sag as f32,
                sag_k: self.sag_k as f32,
                gamma: self.gamma as f32,
                steep: self.steep,
            };
            let (s, w) = match row {
                Some(row) if !curved => run.sum_straight(
                    &tables.interior,
                    &row[(i_lo + BORDER as i64) as usize..=(i_hi + BORDER as i64) as usize],
                ),
                Some(row) => run.sum(&tables.interior, curved, i_lo, i_hi, |i| {
                    row[(i + BORDER as i64) as usize].truncate()
                }),
                None => run.sum(&tables.interior, curved, i_lo, i_hi, |i| self.fetch(o, i)),
            };
            rsum += s;
            rw += w;
        }
        // The ends, where the path starts or stops within the disc.
        let ends = (lo..i_lo.min(hi + 1)).chain((i_hi + 1).max(lo)..=hi);
        for i in ends {
            let q = i as f64 + 0.5 - self.ic;
            let w = self.end_weight(
                tables,
                self.g_along.x * q + a_line,
                self.g_across.x * q + e_line,
            );
            if w > 0.0 {
                let t = match row {
                    Some(row) => row[(i + BORDER as i64) as usize].truncate(),
                    None => self.fetch(o, i),
                };
                rsum += t * w;
                rw += w;
            }
        }
        (rsum, rw)
    }

    /// The weight of a texel near an end of the path, at chord coordinates `a` (along) and
    /// `e` (across).
    #[inline]
    fn end_weight(&self, tables: &SweptTables, a: f64, mut e: f64) -> f32 {
        // As in `Run::sum`: the distance normal to the arc, and the time spent near it.
        let mut stretch = 1.0;
        if self.sag != 0.0 && a.abs() < self.half {
            if self.steep {
                let slope = 2.0 * self.sag_k * a;
                stretch = 1.0 / (1.0 + slope * slope).sqrt();
            }
            e = (e - self.sag + self.sag_k * a * a) * stretch;
        }
        let e2 = e * e;
        if e2 >= 1.0 {
            return 0.0;
        }
        stretch as f32
            * if self.half >= 1.0 {
                end_weight(tables, e2, a, self.half, self.gamma)
            } else {
                short_weight(tables, e2, a, self.half, self.gamma)
            }
    }
}

/// The range of positions `x` along a line at `py` across it where `|g . (x, py) - c| < r`:
/// an interval (or all of the line, or none).
fn span(g: DVec2, py: f64, c: f64, r: f64) -> Option<(f64, f64)> {
    let k = g.y * py - c;
    if g.x.abs() < 1e-12 {
        return (k.abs() < r).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    let (u, v) = ((-r - k) / g.x, (r - k) / g.x);
    Some((u.min(v), u.max(v)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::kernel::BOX_CORRECTION;
    use crate::filter::texels::Pyramid;
    use crate::math::geom::CubeFace;
    use crate::world::{CubeMap, MipCube};

    /// The whole swept kernel on one level against the mean of still kernels (the same
    /// ellipse, the same level) at 1024 points of the modelled path: straight, slightly and
    /// strongly bowed paths, in every direction (row and column scans), across round and
    /// 4:1 ellipses, near a face's edge (reads through the neighbour) and inside.
    #[test]
    fn swept_kernel_is_the_mean_of_still_kernels_along_the_path() {
        let n = 96;
        let mut rng = crate::math::Rng(11);
        let mut cube = CubeMap::new(n, false);
        for f in cube.faces.iter_mut() {
            // Smooth-ish noise: texels of 0..1, then a 3x3 box, so no texel dominates.
            let raw: Vec<f32> = (0..n * n).map(|_| rng.next_f64() as f32).collect();
            for y in 0..n {
                for x in 0..n {
                    let mut acc = 0.0;
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        acc += raw[((y + dy) % n) * n + (x + dx) % n];
                    }
                    f.set(x, y, Vec3::new(acc / 4.0, 1.0 - acc / 4.0, 0.5));
                }
            }
        }
        let mip = Pyramid::from_mip(MipCube::build(cube));
        let mut worst: f64 = 0.0;
        for case in 0..240 {
            let level = &mip.levels[case % 2];
            let scale = level.size as f64 / n as f64;
            let theta = rng.next_f64() * std::f64::consts::TAU;
            let aniso = if case % 3 == 0 { 4.0 } else { 1.0 };
            let size = 1.0 + 3.0 * rng.next_f64();
            let ax = Axes {
                c: theta.cos(),
                s: theta.sin(),
                major: size * aniso,
                minor: size,
            };
            let phi = rng.next_f64() * std::f64::consts::TAU;
            let dir = DVec2::new(phi.cos(), phi.sin());
            let motion = dir * (4.0 + 40.0 * rng.next_f64());
            // Bows the split accepts: a turn (4 bow / chord) under 0.3, uneven speed under 1/16.
            let chord = motion.length();
            let bow_across = [0.0, 0.3, 0.07 * chord][(case / 3) % 3].min(0.07 * chord);
            let bow =
                DVec2::new(-dir.y, dir.x) * bow_across + dir * (0.06 * chord * rng.next_f64());
            // Inside the face, or a few texels from its edge.
            let centre = if case % 4 == 0 {
                DVec2::new(n as f64 - 6.0, 40.0 + 10.0 * rng.next_f64())
            } else {
                DVec2::new(30.0, 30.0) + DVec2::new(rng.next_f64(), rng.next_f64()) * 30.0
            };
            let face = CubeFace::ALL[case % 6];
            let p = FaceUv {
                face,
                uv: centre / n as f64,
            };
            let Some(got) = capsule_on_level(level, p, &ax, motion, bow, scale, BOX_CORRECTION)
            else {
                panic!("case {case}: too many taps");
            };
            let k = 1024;
            let mut want = DVec3::ZERO;
            for i in 0..k {
                let t = (i as f64 + 0.5) / k as f64;
                let at = centre + motion * (t - 0.5) + bow * (4.0 * t * (1.0 - t));
                let q = FaceUv {
                    face,
                    uv: at / n as f64,
                };
                want += ewa_on_level(level, q, &ax.spread(), scale, BOX_CORRECTION).as_dvec3()
                    / k as f64;
            }
            let err = (got.as_dvec3() - want).abs().max_element();
            worst = worst.max(err);
        }
        eprintln!("swept kernel vs mean of still kernels: worst {worst:.4}");
        assert!(worst < 0.008, "worst {worst}");
    }

    /// The swept kernel's closed forms (interior, ends, short paths) against quadrature of the
    /// still kernel along the path, with the time density `1 + gamma p` at path point `p`.
    #[test]
    fn swept_weights_match_quadrature() {
        let brute = |e2: f64, a: f64, half: f64, gamma: f64| {
            let n = 20000;
            let mut sum = 0.0;
            for i in 0..n {
                let p = -half + 2.0 * half * (i as f64 + 0.5) / n as f64;
                let u = a - p;
                if e2 + u * u < 1.0 {
                    let k = (-2.0 * (e2 + u * u)).exp() - (-2.0f64).exp();
                    sum += (1.0 + gamma * p) * k;
                }
            }
            sum * 2.0 * half / n as f64
        };
        let mut rng = crate::math::Rng(7);
        let mut worst = 0.0f64;
        for _ in 0..400 {
            let e2 = rng.next_f64() * 0.999;
            let half = 0.05 + 6.0 * rng.next_f64();
            let gamma = (rng.next_f64() - 0.5) * 1.8 / half;
            let a = (rng.next_f64() * 2.0 - 1.0) * (half + 1.2);
            let t = SweptTables::get();
            let got = if a.abs() <= half - 1.0 {
                t.interior[((e2 * 1024.0) as usize).min(1023)] as f64 * (1.0 + gamma * a)
            } else if half >= 1.0 {
                end_weight(t, e2, a, half, gamma) as f64
            } else {
                short_weight(t, e2, a, half, gamma) as f64
            };
            let want = brute(e2, a, half, gamma);
            // Relative to the kernel's peak integral across the disc (about 0.9).
            worst = worst.max((got - want).abs());
        }
        eprintln!("swept weights: worst {worst:.5}");
        assert!(worst < 0.01, "worst {worst}");
    }
}
