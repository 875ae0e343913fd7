//! Motion blur by filtering the region each pixel traverses during the shutter (Greene 1986,
//! section 9): the world is two-dimensional, so a pixel's motion is a path on the sphere, and
//! the region it sweeps is filtered with the same elliptical machinery as a still pixel.
//!
//! For each output pixel the shutter interval is split adaptively on a dyadic grid of times:
//! a segment is kept whole where, in the plane of the cube face its middle lies on (where
//! great circles are straight lines), the path follows the swept kernel's model (the chord,
//! bowed by a parabola through the middle: see `one_segment`), is not too long, and keeps
//! its footprint's size; otherwise it is halved. Each kept segment is one lookup of
//! [`Sampler::sample_swept`]: the still EWA kernel at the segment's middle, integrated in
//! closed form along the modelled path, and weighted by the shutter curve's integral over the
//! segment. Segments of a chain meet without seams, since the kernels add up to the integral
//! along the chain. The other filters (nearest, bilinear, trilinear) instead split until
//! each segment moves less than a pixel, which is temporal supersampling.
//!
//! A camera that only turns (the same lens all through the shutter, the usual case) has each
//! pixel's footprint computed once and turned with the camera.

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::filter::swept::{SWEPT_MAX_SLOPE, SWEPT_MIN_FACE_COS};
use crate::filter::{Filter, Footprint, LensFootprints, Sampler};
use crate::math::geom::CubeFace;
use crate::projection::{DirJacobian, View};
use crate::world::Image;

/// How the shutter's transmission varies while it is open.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ShutterCurve {
    /// Fully open for the whole interval.
    #[default]
    Box,
    /// Opening and closing linearly, fully open at the middle.
    Triangle,
}

/// The shutter: open from `open` to `close`, in frames relative to the frame's time.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Shutter {
    pub open: f64,
    pub close: f64,
    pub curve: ShutterCurve,
}

impl Shutter {
    /// A shutter of `angle` degrees (360 = the whole frame interval), centred on the frame.
    pub fn centred(angle: f64, curve: ShutterCurve) -> Shutter {
        let half = angle / 720.0;
        Shutter {
            open: -half,
            close: half,
            curve,
        }
    }

    pub fn length(&self) -> f64 {
        self.close - self.open
    }

    /// The time (in frames, relative to the frame) by which fraction `u` (0 to 1) of the
    /// exposure has passed: the inverse of the shutter curve's integral, so that times at
    /// evenly spaced `u` carry equal shares of the exposure.
    pub fn time_at(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        let s = match self.curve {
            ShutterCurve::Box => u,
            ShutterCurve::Triangle => {
                if u <= 0.5 {
                    (u / 2.0).sqrt()
                } else {
                    1.0 - ((1.0 - u) / 2.0).sqrt()
                }
            }
        };
        self.open + self.length() * s
    }

    /// The share of the exposure between fractions `a` and `b` of the interval (0..1).
    fn weight(&self, a: f64, b: f64) -> f64 {
        match self.curve {
            ShutterCurve::Box => b - a,
            ShutterCurve::Triangle => {
                // Density 4s on [0, 1/2], 4(1 - s) on [1/2, 1]; its integral F.
                let f = |s: f64| {
                    if s <= 0.5 {
                        2.0 * s * s
                    } else {
                        1.0 - 2.0 * (1.0 - s) * (1.0 - s)
                    }
                };
                f(b) - f(a)
            }
        }
    }
}

/// Tuning of the adaptive split.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionOptions {
    /// Halvings of the shutter at most: 2^depth segments (at most 16 halvings are used).
    pub max_depth: u32,
    /// A segment is kept when the path's quarter points lie within this many pixels of the
    /// swept kernel's model of it (see [`Sampler::sample_swept`]).
    pub straightness: f64,
    /// Largest ratio of the footprint's size (the pixel's own, and the cube face's stretch)
    /// between a segment's ends and its middle.
    pub size_ratio: f64,
    /// Fewest segments a moving pixel's shutter is split into (rounded up to a power of two,
    /// at most 2^depth).
    pub min_segments: usize,
}

impl Default for MotionOptions {
    fn default() -> Self {
        MotionOptions {
            max_depth: 6,
            straightness: 0.5,
            size_ratio: 1.5,
            min_segments: 1,
        }
    }
}

/// Renders one motion-blurred frame: `view_at(t)` gives the view at frame time `t`; the shutter
/// is open over `frame + shutter.open ..= frame + shutter.close`.
pub fn render_motion(
    sampler: &Sampler,
    view_at: &(dyn Fn(f64) -> Result<View> + Sync),
    frame: f64,
    shutter: &Shutter,
    width: usize,
    height: usize,
    opts: &MotionOptions,
) -> Result<Image> {
    render_motion_cached(sampler, None, view_at, frame, shutter, width, height, opts)
}

/// [`render_motion`] with the lens's Jacobians known beforehand (a shot's [`LensFootprints`]),
/// used when the lens is the same all through the shutter.
#[allow(clippy::too_many_arguments)]
pub fn render_motion_cached(
    sampler: &Sampler,
    lens: Option<&LensFootprints>,
    view_at: &(dyn Fn(f64) -> Result<View> + Sync),
    frame: f64,
    shutter: &Shutter,
    width: usize,
    height: usize,
    opts: &MotionOptions,
) -> Result<Image> {
    let mut exposure = Exposure::new(sampler, view_at, frame, shutter, width, height, opts)?;
    exposure.lens =
        lens.filter(|l| exposure.rigid && l.serves(&exposure.views[0].flat, width, height));
    let mut img = Image::new(width, height);
    let refused: usize = img
        .pixels
        .par_chunks_mut(width)
        .enumerate()
        .map(|(y, row)| {
            let mut work = PixelWork::new(exposure.n);
            let mut refused = 0;
            for (x, px) in row.iter_mut().enumerate() {
                let (v, r) = exposure.pixel(&mut work, x, y);
                *px = v;
                refused += r;
            }
            refused
        })
        .sum();
    if refused > 0 {
        return Err(Error::invalid(
            "the shutter's motion looks below the horizon of a half-cube world whose policy is 'error'",
        ));
    }
    Ok(img)
}

/// One frame's exposure: the shutter's dyadic grid of `n + 1` times and the view at each.
struct Exposure<'a> {
    sampler: &'a Sampler,
    shutter: &'a Shutter,
    opts: &'a MotionOptions,
    n: usize,
    views: Vec<View>,
    /// The same lens all through the shutter (a camera that only turns): each pixel's
    /// footprint is computed once, in the camera's frame, and turned with it.
    rigid: bool,
    /// That lens's Jacobians, when they are known beforehand.
    lens: Option<&'a LensFootprints>,
    /// The swept kernel is EWA's; the other filters take sub-frames less than a pixel apart.
    point: bool,
    /// One pixel in image coordinates.
    sx: f64,
    sy: f64,
}

/// A pixel's footprints at the grid times, and the split's stack: kept for a whole row.
struct PixelWork {
    /// Footprints stamped with the column of the pixel they belong to (resetting the whole
    /// cache per pixel would cost more than the few entries a pixel uses).
    cache: Vec<(usize, Option<Footprint>)>,
    stack: Vec<(usize, usize)>,
}

impl PixelWork {
    fn new(n: usize) -> PixelWork {
        PixelWork {
            cache: vec![(usize::MAX, None); n + 1],
            stack: Vec::with_capacity(34),
        }
    }
}

impl<'a> Exposure<'a> {
    fn new(
        sampler: &'a Sampler,
        view_at: &(dyn Fn(f64) -> Result<View> + Sync),
        frame: f64,
        shutter: &'a Shutter,
        width: usize,
        height: usize,
        opts: &'a MotionOptions,
    ) -> Result<Exposure<'a>> {
        let n = 1usize << opts.max_depth.min(16);
        let views = (0..=n)
            .map(|i| view_at(frame + shutter.open + shutter.length() * i as f64 / n as f64))
            .collect::<Result<Vec<_>>>()?;
        let rigid = views.iter().all(|v| v.flat == views[0].flat);
        Ok(Exposure {
            sampler,
            shutter,
            opts,
            n,
            rigid,
            lens: None,
            views,
            point: sampler.filter() != Filter::Ewa,
            sx: 1.0 / width as f64,
            sy: 1.0 / height as f64,
        })
    }

    /// The blurred value of pixel (x, y), and how many of its segments a half-cube's policy
    /// refused.
    fn pixel(&self, work: &mut PixelWork, x: usize, y: usize) -> (Vec3, usize) {
        let uv = DVec2::new((x as f64 + 0.5) * self.sx, (y as f64 + 0.5) * self.sy);
        let local = if self.rigid {
            let j = match self.lens {
                Some(lens) => lens.at(x, y).copied(),
                None => self.views[0].flat.dir_jacobian(uv),
            };
            match j {
                // Outside the lens's image (a fisheye's corners) at every time.
                None => return (Vec3::ZERO, 0),
                j => j,
            }
        } else {
            None
        };
        let PixelWork { cache, stack } = work;
        let mut at = |i: usize| -> Option<Footprint> {
            let (stamp, fp) = &mut cache[i];
            if *stamp != x {
                *stamp = x;
                *fp = self.footprint(local.as_ref(), uv, i);
            }
            *fp
        };
        let n = self.n;
        let (mut sum, mut wsum, mut refused) = (DVec3::ZERO, 0.0f64, 0);
        // Split [0, n] of the grid until each segment is one the kernel models well.
        stack.clear();
        stack.push((0usize, n));
        while let Some((i, j)) = stack.pop() {
            let k = (i + j) / 2;
            let (Some(a), Some(b)) = (at(i), at(j)) else {
                if j - i > 1 {
                    stack.push((k, j));
                    stack.push((i, k));
                }
                continue;
            };
            let mid = if j - i >= 2 {
                match at(k) {
                    Some(m) => m,
                    None => {
                        stack.push((k, j));
                        stack.push((i, k));
                        continue;
                    }
                }
            } else {
                Footprint {
                    dir: (a.dir + b.dir).normalize(),
                    dx: (a.dx + b.dx) * 0.5,
                    dy: (a.dy + b.dy) * 0.5,
                }
            };
            let quarters = || {
                if j - i >= 4 {
                    match (at((i + k) / 2), at((k + j) / 2)) {
                        (Some(q1), Some(q3)) => Some((q1, q3)),
                        _ => None,
                    }
                } else {
                    None
                }
            };
            if !self.keeps(i, j, &a, &mid, &b, quarters) {
                stack.push((k, j));
                stack.push((i, k));
                continue;
            }
            let w = self
                .shutter
                .weight(i as f64 / n as f64, j as f64 / n as f64);
            if w <= 0.0 {
                continue;
            }
            let v = if self.point {
                self.sampler.sample(&mid)
            } else {
                self.sampler.sample_swept(&mid, a.dir, b.dir)
            };
            match v {
                Some(v) => {
                    sum += v.as_dvec3() * w;
                    wsum += w;
                }
                None => refused += 1,
            }
        }
        let v = if wsum > 0.0 {
            (sum / wsum).as_vec3()
        } else {
            Vec3::ZERO
        };
        (v, refused)
    }

    /// The footprint at grid time `i` of the pixel at `uv` (`local`: its Jacobian in the
    /// camera's frame, for a rigid camera).
    fn footprint(&self, local: Option<&DirJacobian>, uv: DVec2, i: usize) -> Option<Footprint> {
        let j = match local {
            Some(j) => j.rotated(self.views[i].world_from_view),
            None => self.views[i].dir_jacobian(uv)?,
        };
        Some(Footprint::of_pixel(&j, self.sx, self.sy))
    }

    /// Whether the segment of grid times `i..j` (footprints `a`, `mid`, `b` at its start,
    /// middle and end) is filtered whole rather than halved.
    fn keeps(
        &self,
        i: usize,
        j: usize,
        a: &Footprint,
        mid: &Footprint,
        b: &Footprint,
        quarters: impl FnOnce() -> Option<(Footprint, Footprint)>,
    ) -> bool {
        let n = self.n;
        // A triangle shutter's density varies along a segment; eight or more segments make
        // each close to a box.
        let coarse = j - i > 1
            && ((self.shutter.curve == ShutterCurve::Triangle && j - i > n / 8)
                || (j - i).saturating_mul(self.opts.min_segments) > n);
        if coarse {
            return false;
        }
        if j - i == 1 {
            return true;
        }
        if self.point {
            (b.dir - a.dir).length() <= pixel_size(a).max(pixel_size(b))
        } else {
            one_segment(a, mid, b, quarters(), self.opts)
        }
    }
}

/// The larger axis of a footprint (direction change per pixel).
fn pixel_size(f: &Footprint) -> f64 {
    f.dx.length().max(f.dy.length())
}

/// Whether the path through footprints `a`, `m`, `b` (start, middle, end of a stretch of the
/// shutter; `quarters` at a quarter and three quarters of it, where the grid has them) is
/// filtered well enough by one swept kernel ([`Sampler::sample_swept`]): in the plane of the
/// middle's face, where great circles are straight lines, the path must follow the kernel's
/// model (the chord's point at each time, plus the middle's offset from the chord's middle
/// times 4 t (1 - t)) within `opts.straightness` pixels at its quarter points, turn by less
/// than [`SWEPT_MAX_SLOPE`], stay within reach of the face ([`SWEPT_MIN_FACE_COS`]), and keep
/// its footprint's size within
/// `opts.size_ratio`.
fn one_segment(
    a: &Footprint,
    m: &Footprint,
    b: &Footprint,
    quarters: Option<(Footprint, Footprint)>,
    opts: &MotionOptions,
) -> bool {
    if (b.dir - a.dir).length() > MAX_CHORD {
        return false;
    }
    // A path far shorter than a pixel (a camera at rest, moved only by rounding) is a
    // point: the tests below are relative to the chord, and would compare rounding noise
    // and split such a pixel to the grid's end.
    let pixel = pixel_size(a).max(pixel_size(b)).max(pixel_size(m));
    if (b.dir - a.dir).length() + 2.0 * (m.dir - (a.dir + b.dir) * 0.5).length()
        <= STILL_PATH * pixel
    {
        return true;
    }
    let face = CubeFace::of_dir(m.dir);
    let normal = face.normal();
    let (ca, cm, cb) = (a.dir.dot(normal), m.dir.dot(normal), b.dir.dot(normal));
    if ca.min(cb) < SWEPT_MIN_FACE_COS {
        return false;
    }
    // Size: the pixel's own (lens distortion, zoom) and the face's stretch (the gnomonic
    // scale goes as 1 / cos^2 of the angle from the face's axis).
    let size = |f: &Footprint| f.dx.length() + f.dy.length();
    let stretch = |c: f64| (cm / c).powi(2).max((c / cm).powi(2));
    let ratio = size(a).max(size(b)) / size(a).min(size(b)).max(1e-300);
    if ratio.max(stretch(ca)).max(stretch(cb)) > opts.size_ratio {
        return false;
    }
    // The model path in the face's plane.
    let plane = |d: DVec3| d / d.dot(normal);
    let (pa, pb, pm) = (plane(a.dir), plane(b.dir), plane(m.dir));
    let chord = pb - pa;
    let c2 = chord.length_squared();
    let bow = pm - (pa + pb) * 0.5;
    let bow_across = if c2 > 1e-300 {
        bow - chord * (bow.dot(chord) / c2)
    } else {
        bow
    };
    if 16.0 * bow_across.length_squared() > SWEPT_MAX_SLOPE * SWEPT_MAX_SLOPE * c2 {
        return false;
    }
    // Uneven speed: the kernel's time density along the path, 1 + gamma a, is a first-order
    // model; keep it within [0.75, 1.25] (the middle at most a sixteenth of the chord ahead).
    let bow_along = bow - bow_across;
    if 256.0 * bow_along.length_squared() > c2 {
        return false;
    }
    // The quarter points against the model: the chord's point plus the bow times 4 t (1 - t).
    let Some((q1, q3)) = quarters else {
        return true;
    };
    let model = |t: f64| pa + chord * t + bow * (4.0 * t * (1.0 - t));
    let worst = (plane(q1.dir) - model(0.25))
        .length()
        .max((plane(q3.dir) - model(0.75)).length());
    // A pixel in the plane, at the middle (the tangential scale, 1 / cos).
    worst <= opts.straightness * pixel_size(a).max(pixel_size(b)).max(pixel_size(m)) / cm
}

/// A path shorter than this many pixels (its chord and twice its bow) is kept whole as a
/// point, whatever its shape.
const STILL_PATH: f64 = 1e-3;

/// Longest chord (radians, about) one swept kernel may cover.
const MAX_CHORD: f64 = 0.7;

#[cfg(test)]
mod tests {
    use super::*;

    /// A pixel of a camera at rest sees the same footprint all through the shutter, up to
    /// the rounding of the camera's interpolation: one segment, not a split to the grid's
    /// end (up to 64 lookups a pixel where one is exact).
    #[test]
    fn a_path_moved_only_by_rounding_is_one_segment() {
        let opts = MotionOptions::default();
        let fp = |d: DVec3| Footprint {
            dir: d.normalize(),
            dx: DVec3::new(7.7e-4, 7.8e-5, -9.8e-4),
            dy: DVec3::new(-1.9e-4, -1.3e-3, -3.2e-5),
        };
        let d = DVec3::new(-0.7858542231454828, 0.12561897842830733, -0.605518795928779);
        let e = DVec3::new(1e-16, -2e-16, 1e-16);
        let (a, m, b) = (fp(d), fp(d + e), fp(d - e));
        assert!(one_segment(&a, &m, &b, Some((fp(d - e), fp(d + e))), &opts));
        // A real bend across the same tiny scale is still judged by its shape once it is a
        // pixel long.
        let side = a.dx.normalize() * 3e-3;
        let bent = fp(d + side);
        assert!(!one_segment(&a, &bent, &b, Some((bent, bent)), &opts));
    }

    #[test]
    fn time_at_inverts_the_exposure() {
        for curve in [ShutterCurve::Box, ShutterCurve::Triangle] {
            let s = Shutter::centred(180.0, curve);
            for k in 0..=10 {
                let u = k as f64 / 10.0;
                let frac = (s.time_at(u) - s.open) / s.length();
                assert!((s.weight(0.0, frac) - u).abs() < 1e-12, "{curve:?} {u}");
            }
        }
    }
}
