//! The shadow layer: where the camera sees a catcher (the real ground the world already
//! holds, standing in for it), the share of the world's irradiance on it that the near
//! objects leave ([`WorldLight::hidden`]); 1 where no catcher is seen or nothing is hidden.
//! The compositor multiplies the background by it.
//!
//! On a flat catcher the shadow is a function of the point of the ground, kept on a lattice
//! fixed to the catcher ([`lattice`]): each pixel reads it where its centre ray meets the
//! catcher, so the shadow at a point of the ground is the same from every camera and does not
//! crawl as the camera moves. On a mesh catcher the layer is computed exactly on every
//! [`STEP`]th pixel and, in each block between four such pixels, interpolated when the four
//! see the same catcher and either agree within [`SMOOTH`] or predict the exact value at the
//! block's centre within it (a penumbra that changes evenly); every other block is computed
//! pixel by pixel: the shadow's edges, contact shadows and the catcher's own edges.

pub mod lattice;

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::filter::kernel::pixel_weight;
use crate::projection::View;
use crate::scene::{closest_hit, Instance};
use crate::shading::occlusion::{ratio, WorldLight};
use lattice::Lattice;

/// The spacing of the pixels computed first.
pub const STEP: usize = 4;

/// The largest difference between a block's four corners that it is interpolated across.
pub const SMOOTH: f32 = 2e-3;

/// What a pixel's centre ray sees of the catchers: which one and the share of light there.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Seen {
    catcher: Option<usize>,
    share: Vec3,
}

/// The shadow layer of a `width x height` frame seen through `view` from `eye`: per pixel,
/// at its centre, the share of the world's irradiance reaching the nearest catcher past
/// `blockers` (the frame's near objects), per channel.
pub fn shadow_layer(
    catchers: &[Instance],
    blockers: &[Instance],
    light: &WorldLight,
    view: &View,
    eye: DVec3,
    width: usize,
    height: usize,
) -> Vec<Vec3> {
    // The flat catchers' lattices, by catcher id.
    let lattices: Vec<Option<Lattice>> = catchers
        .iter()
        .map(|c| Lattice::of(c, blockers, light))
        .collect();
    let flat = |id: Option<usize>| id.and_then(|i| lattices.get(i)?.as_ref());
    let dir_at = |x: f64, y: f64| view.dir_from_uv(DVec2::new(x / width as f64, y / height as f64));
    let at = |x: usize, y: usize, memo: &mut Memo| -> Seen {
        let open = Seen {
            catcher: None,
            share: Vec3::ONE,
        };
        let uv = DVec2::new(
            (x as f64 + 0.5) / width as f64,
            (y as f64 + 0.5) / height as f64,
        );
        let Some(dir) = view.dir_from_uv(uv) else {
            return open;
        };
        let Some(hit) = closest_hit(catchers, eye, dir) else {
            return open;
        };
        if let Some(lattice) = flat(Some(hit.id)) {
            // The pixel's footprint on the plane: where its neighbours' centre rays meet it.
            let (x, y) = (x as f64 + 0.5, y as f64 + 0.5);
            let off = hit.point - eye;
            let reach = |d: Option<DVec3>| {
                d.map(|d| {
                    let along = hit.geometric.dot(d);
                    let t = hit.geometric.dot(off) / along;
                    if along.abs() > 1e-12 && t > 0.0 {
                        (eye + d * t - hit.point).length()
                    } else {
                        f64::INFINITY
                    }
                })
                .unwrap_or(0.0)
            };
            let footprint = reach(dir_at(x + 1.0, y)).max(reach(dir_at(x, y + 1.0)));
            return Seen {
                catcher: Some(hit.id),
                share: lattice.share(hit.point, hit.normal, footprint, &mut memo.lattice),
            };
        }
        let total = match memo.irradiance {
            Some((n, e)) if n == hit.normal => e,
            _ => {
                let e = light.irradiance(hit.normal);
                memo.irradiance = Some((hit.normal, e));
                e
            }
        };
        Seen {
            catcher: Some(hit.id),
            share: ratio(total, light.hidden(hit.point, hit.normal, blockers)),
        }
    };
    if width == 0 || height == 0 {
        return vec![];
    }
    let mut out = vec![Vec3::ONE; width * height];
    // Only flat catchers: every pixel reads its lattice.
    if lattices.iter().all(Option::is_some) {
        out.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
            let mut memo = Memo::default();
            for (x, px) in row.iter_mut().enumerate() {
                *px = at(x, y, &mut memo).share;
            }
        });
        return out;
    }
    // The coarse grid: every STEP-th pixel, and the last row and column.
    let xs: Vec<usize> = grid_coords(width);
    let ys: Vec<usize> = grid_coords(height);
    let gw = xs.len();
    let coarse: Vec<Seen> = (0..gw * ys.len())
        .into_par_iter()
        .map_init(Memo::default, |memo, k| at(xs[k % gw], ys[k / gw], memo))
        .collect();
    // A block is interpolated when its four corners see the same catcher (or none) and,
    // agreeing within SMOOTH or not, the exact value at its centre is within SMOOTH of the
    // bilinear one there: a penumbra that changes evenly is interpolated, a curved one
    // (contact shadows, a shadow's edge) is computed pixel by pixel.
    let gh = ys.len();
    let smooth: Vec<bool> = (0..gw * gh)
        .into_par_iter()
        .map_init(Memo::default, |memo, k| {
            let (i, j) = (k % gw, k / gw);
            let (i1, j1) = ((i + 1).min(gw - 1), (j + 1).min(gh - 1));
            let c = [
                coarse[j * gw + i],
                coarse[j * gw + i1],
                coarse[j1 * gw + i],
                coarse[j1 * gw + i1],
            ];
            // A flat catcher is read pixel by pixel from its lattice.
            if !c.iter().all(|s| s.catcher == c[0].catcher) || flat(c[0].catcher).is_some() {
                return false;
            }
            let (lo, hi) = c
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), s| {
                    (lo.min(s.share), hi.max(s.share))
                });
            if (hi - lo).max_element() <= SMOOTH {
                return true;
            }
            // The centre, exactly, against the corners' mean (bilinear there).
            let (cx, cy) = ((xs[i] + xs[i1]) / 2, (ys[j] + ys[j1]) / 2);
            let fx = span_fraction(xs[i], xs[i1], cx);
            let fy = span_fraction(ys[j], ys[j1], cy);
            let guess = c[0]
                .share
                .lerp(c[1].share, fx)
                .lerp(c[2].share.lerp(c[3].share, fx), fy);
            let exact = at(cx, cy, memo);
            exact.catcher == c[0].catcher && (exact.share - guess).abs().max_element() <= SMOOTH
        })
        .collect();
    out.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        let mut memo = Memo::default();
        // The coarse rows around y.
        let j = ys
            .partition_point(|&c| c <= y)
            .saturating_sub(1)
            .min(ys.len() - 1);
        let j1 = (j + 1).min(ys.len() - 1);
        for (x, px) in row.iter_mut().enumerate() {
            let i = xs
                .partition_point(|&c| c <= x)
                .saturating_sub(1)
                .min(xs.len() - 1);
            let i1 = (i + 1).min(xs.len() - 1);
            let corners = [
                coarse[j * gw + i],
                coarse[j * gw + i1],
                coarse[j1 * gw + i],
                coarse[j1 * gw + i1],
            ];
            let block = j * gw + i;
            *px = if smooth[block] {
                let fx = span_fraction(xs[i], xs[i1], x);
                let fy = span_fraction(ys[j], ys[j1], y);
                let top = corners[0].share.lerp(corners[1].share, fx);
                let bottom = corners[2].share.lerp(corners[3].share, fx);
                top.lerp(bottom, fy)
            } else {
                at(x, y, &mut memo).share
            };
        }
    });
    out
}

/// What [`shadow_layer`] keeps from one pixel to the next: the world's unblocked
/// irradiance of the last normal asked for (a plane's every pixel asks for the same one), and
/// the lattice cell last read.
#[derive(Default)]
struct Memo {
    irradiance: Option<(DVec3, DVec3)>,
    lattice: lattice::Memo,
}

/// The camera and the catchers at one time of the shutter.
pub struct AtTime<'a> {
    pub view: &'a View,
    pub eye: DVec3,
    pub catchers: &'a [Instance],
}

/// `layer` (the shadow layer at the shutter's middle, `mid`, `width x height`) over the
/// shutter: each pixel the mean, over `times`, of the layer where `mid` sees the catcher
/// point that pixel's centre sees at that time (read bilinearly; 1 where it sees no catcher,
/// or the point leaves the frame). The shadow is taken to stand still on the catcher for
/// the shutter (the camera's motion is what moves it across the frame); the objects'
/// motion within the shutter moves their shadows only from frame to frame.
pub fn over_shutter(
    layer: &[Vec3],
    mid: &AtTime,
    times: &[AtTime],
    width: usize,
    height: usize,
) -> Vec<Vec3> {
    if times.is_empty() {
        return layer.to_vec();
    }
    let read = |uv: DVec2| -> Vec3 {
        let (fx, fy) = (uv.x * width as f64 - 0.5, uv.y * height as f64 - 0.5);
        if !(fx > -0.5 && fy > -0.5 && fx < width as f64 - 0.5 && fy < height as f64 - 0.5) {
            return Vec3::ONE;
        }
        let (x0, y0) = (fx.floor().max(0.0) as usize, fy.floor().max(0.0) as usize);
        let (x1, y1) = ((x0 + 1).min(width - 1), (y0 + 1).min(height - 1));
        let (tx, ty) = (
            (fx - x0 as f64).clamp(0.0, 1.0) as f32,
            (fy - y0 as f64).clamp(0.0, 1.0) as f32,
        );
        let v = |x: usize, y: usize| layer[y * width + x];
        v(x0, y0)
            .lerp(v(x1, y0), tx)
            .lerp(v(x0, y1).lerp(v(x1, y1), tx), ty)
    };
    let seen_at = |t: &AtTime, uv: DVec2| -> Option<DVec2> {
        let d = t.view.dir_from_uv(uv)?;
        let hit = closest_hit(t.catchers, t.eye, d.normalize())?;
        mid.view.uv_from_dir(hit.point - mid.eye)
    };
    // A pixel's path across the mid-shutter layer is smooth over a shutter: it is found
    // exactly at the first, middle and last times and read at every time on the parabola
    // through those three; where none of the three sees a catcher, none between is taken to;
    // where some do and some do not, or the three are far apart (more than PATH_SPAN
    // pixels), every time is found exactly.
    let n = times.len();
    let (k0, km, k1) = (0, n / 2, n - 1);
    let mut out = vec![Vec3::ONE; width * height];
    out.par_chunks_mut(width.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let uv = DVec2::new(
                    (x as f64 + 0.5) / width as f64,
                    (y as f64 + 0.5) / height as f64,
                );
                let three = (
                    seen_at(&times[k0], uv),
                    seen_at(&times[km], uv),
                    seen_at(&times[k1], uv),
                );
                let span = DVec2::new(PATH_SPAN / width as f64, PATH_SPAN / height as f64);
                let mut sum = Vec3::ZERO;
                match three {
                    (Some(a), Some(m), Some(b))
                        if n >= 3
                            && (a - m).abs().cmple(span).all()
                            && (b - m).abs().cmple(span).all() =>
                    {
                        // Lagrange's parabola through (k0, a), (km, m), (k1, b).
                        let (f0, fm, f1) = (k0 as f64, km as f64, k1 as f64);
                        for k in 0..n {
                            let t = k as f64;
                            let l0 = (t - fm) * (t - f1) / ((f0 - fm) * (f0 - f1));
                            let lm = (t - f0) * (t - f1) / ((fm - f0) * (fm - f1));
                            let l1 = (t - f0) * (t - fm) / ((f1 - f0) * (f1 - fm));
                            sum += read(a * l0 + m * lm + b * l1);
                        }
                    }
                    // No catcher seen at any of the three (the sky): none between.
                    (None, None, None) => sum = Vec3::splat(n as f32),
                    _ => {
                        for t in times {
                            sum += seen_at(t, uv).map_or(Vec3::ONE, read);
                        }
                    }
                }
                *px = sum / n as f32;
            }
        });
    out
}

/// How far apart (pixels) a pixel's places at the shutter's first, middle and last times may
/// lie for the others to be read off the parabola through them: over a shutter the camera
/// turns and moves smoothly, and the parabola's error is of the path's third derivative.
const PATH_SPAN: f64 = 64.0;

/// `layer` (`width x height`, sampled at the pixels' centres) filtered over each pixel: the
/// pixel filter's kernel ([`pixel_weight`], radius one pixel) over the layer's bilinear
/// reconstruction, which is a 3 x 3 convolution whose weights are the kernel integrated
/// against each neighbour's tent (the frame's edges held).
pub fn filter_over_pixels(layer: &[Vec3], width: usize, height: usize) -> Vec<Vec3> {
    let w = pixel_filter_weights();
    let at = |x: isize, y: isize| {
        let x = x.clamp(0, width as isize - 1) as usize;
        let y = y.clamp(0, height as isize - 1) as usize;
        layer[y * width + x]
    };
    let mut out = vec![Vec3::ONE; width * height];
    out.par_chunks_mut(width.max(1))
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.iter_mut().enumerate() {
                let mut sum = Vec3::ZERO;
                for (k, wk) in w.iter().enumerate() {
                    let (dx, dy) = (k as isize % 3 - 1, k as isize / 3 - 1);
                    sum += at(x as isize + dx, y as isize + dy) * *wk;
                }
                *px = sum;
            }
        });
    out
}

/// The 3 x 3 weights of [`filter_over_pixels`], row by row, summing to 1: the kernel times
/// the tents `(1 - |u - dx|) (1 - |v - dy|)`, integrated by the midpoint rule on a 64 x 64
/// grid over the kernel's square.
fn pixel_filter_weights() -> [f32; 9] {
    const N: usize = 64;
    let mut w = [0.0f64; 9];
    for j in 0..N {
        for i in 0..N {
            let u = (i as f64 + 0.5) / N as f64 * 2.0 - 1.0;
            let v = (j as f64 + 0.5) / N as f64 * 2.0 - 1.0;
            let k = pixel_weight(u * u + v * v);
            if k <= 0.0 {
                continue;
            }
            for (n, wn) in w.iter_mut().enumerate() {
                let (dx, dy) = ((n % 3) as f64 - 1.0, (n / 3) as f64 - 1.0);
                let tent = (1.0 - (u - dx).abs()).max(0.0) * (1.0 - (v - dy).abs()).max(0.0);
                *wn += k * tent;
            }
        }
    }
    let total: f64 = w.iter().sum();
    w.map(|x| (x / total) as f32)
}

/// `0, STEP, 2 STEP, ...` below `n`, and `n - 1`.
fn grid_coords(n: usize) -> Vec<usize> {
    let mut c: Vec<usize> = (0..n).step_by(STEP).collect();
    if c.last() != Some(&(n - 1)) {
        c.push(n - 1);
    }
    c
}

/// Where `x` lies between grid coordinates `a` and `b` (0 at `a`).
fn span_fraction(a: usize, b: usize, x: usize) -> f32 {
    if b > a {
        (x - a) as f32 / (b - a) as f32
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weights are the kernel's own: symmetric, the centre the largest, summing to 1;
    /// a constant layer stays constant and a linear ramp stays the same ramp (the tents
    /// reconstruct it exactly, and the kernel is symmetric).
    #[test]
    fn the_pixel_filter_keeps_constants_and_ramps() {
        let w = pixel_filter_weights();
        assert!((w.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        assert!(w[4] > w[1] && w[1] > w[0] && w[0] > 0.0);
        assert_eq!((w[1], w[3]), (w[7], w[5]));
        let (width, height) = (7, 5);
        let ramp: Vec<Vec3> = (0..width * height)
            .map(|i| Vec3::splat(0.1 * (i % width) as f32 + 0.05 * (i / width) as f32))
            .collect();
        let out = filter_over_pixels(&ramp, width, height);
        for y in 1..height - 1 {
            for x in 1..width - 1 {
                let i = y * width + x;
                assert!((out[i] - ramp[i]).abs().max_element() < 1e-5, "({x}, {y})");
            }
        }
    }
}
