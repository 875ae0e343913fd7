//! The shadow layer: where the camera sees a catcher (the real ground the world already
//! holds, standing in for it), the share of the world's irradiance on it that the near
//! objects leave ([`WorldLight::hidden`]); 1 where no catcher is seen or nothing is hidden.
//! The compositor multiplies the background by it.
//!
//! Shadows are smooth where the occluder is far, so the layer is computed exactly on every
//! [`STEP`]th pixel and, in each block between four such pixels, interpolated when the four
//! see the same catcher (or none) and agree within [`SMOOTH`]; every other block is computed
//! pixel by pixel: the shadow's edges, contact shadows and the catcher's own edges.

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::projection::View;
use crate::scene::{closest_hit, Instance};
use crate::shading::occlusion::{ratio, WorldLight};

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
    // The world's unblocked irradiance of the last normal asked for: a plane's every pixel
    // asks for the same one.
    type Memo = Option<(DVec3, DVec3)>;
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
        let total = match *memo {
            Some((n, e)) if n == hit.normal => e,
            _ => {
                let e = light.irradiance(hit.normal);
                *memo = Some((hit.normal, e));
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
    // The coarse grid: every STEP-th pixel, and the last row and column.
    let xs: Vec<usize> = grid_coords(width);
    let ys: Vec<usize> = grid_coords(height);
    let gw = xs.len();
    let coarse: Vec<Seen> = (0..gw * ys.len())
        .into_par_iter()
        .map_init(|| None, |memo, k| at(xs[k % gw], ys[k / gw], memo))
        .collect();
    let mut out = vec![Vec3::ONE; width * height];
    out.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
        let mut memo = None;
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
            let same = corners.iter().all(|c| c.catcher == corners[0].catcher);
            let (lo, hi) = corners
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), c| {
                    (lo.min(c.share), hi.max(c.share))
                });
            *px = if same && (hi - lo).max_element() <= SMOOTH {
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
