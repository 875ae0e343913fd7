//! EWA on one mip level: the texels inside the footprint's ellipse, weighted by the pixel
//! kernel (Greene and Heckbert 1986; pbrt's `MIPMap::EWA`).
//!
//! The texels of a row are weighed four at a time in vector lanes: r^2 of four neighbours,
//! their kernel weights ([`weights`]), and four multiply-adds of (r, g, b, 1) texels, which
//! sum the weights in their fourth lane. Lanes outside the ellipse or past the row weigh
//! nothing. Most boxes are three to six texels a side (a minor semi-axis of 1.4 to 2.8 texels
//! of the level), so this is one or two groups a row, without a branch per texel.

use glam::{DVec4, Vec3, Vec4};

use super::axes::Spread;
use super::kernel::weights;
use super::texels::Level;
use crate::math::geom::FaceUv;
use crate::math::numeric::{ceil_i, floor_i};

/// Largest number of texels one elliptical lookup may visit.
pub(crate) const MAX_TAPS: i64 = 1 << 12;

/// Boxes narrower than this many texels are scanned whole rather than row span by row span.
const NARROW_BOX: i64 = 8;

/// Rows summed in f32 before their sums are added into f64 (at most a few hundred taps), so
/// that thousands of taps of an HDR texture do not drift.
const ROWS_PER_FLUSH: i64 = 16;

/// EWA on one level. `ax` is in level-0 texels; `scale` converts to this level's texels;
/// `correction` is the texel box taken off the kernel ([`super::kernel::level_semi2`]).
pub(crate) fn ewa_on_level(
    level: &Level,
    p: FaceUv,
    ax: &Spread,
    scale: f64,
    correction: f64,
) -> Vec3 {
    let n = level.edge;
    let (xc, yc) = (p.uv.x * n, p.uv.y * n);
    // The ellipse's quadratic form and its bounding box.
    let q = ax.quadratic(scale, correction);
    let (x0, x1) = (ceil_i(xc - 0.5 - q.hx), floor_i(xc - 0.5 + q.hx));
    let (y0, y1) = (ceil_i(yc - 0.5 - q.hy), floor_i(yc - 0.5 + q.hy));
    if !(q.hx.is_finite() && q.hy.is_finite())
        || (x1 - x0 + 1).saturating_mul(y1 - y0 + 1) > MAX_TAPS
    {
        return level.bilinear(p);
    }
    let e = Ellipse {
        a: q.a,
        b: q.b,
        c: q.c,
        xc,
        yc,
        x0,
        x1,
        y0,
        y1,
    };
    // Within the face and its border (up to three texels past the box, the last group's
    // spare lanes) the texels are read by index; beyond, through `texel`. Both read the same
    // texels, so both give the same sums.
    let total = if level.holds(p.face, x0, x1 + 3, y0, y1) {
        e.sum(|y, x| {
            let (row, off) = level.row(p.face, y);
            let at = (x + off) as usize;
            let t = &row[at..at + 4];
            [t[0], t[1], t[2], t[3]]
        })
    } else {
        e.sum(|y, x| {
            std::array::from_fn(|k| {
                let x = (x + k as i64) as isize;
                level.texel(p.face, x, y as isize).extend(1.0)
            })
        })
    };
    if total.w > 0.0 {
        (total.truncate() / total.w).as_vec3()
    } else {
        level.bilinear(p)
    }
}

/// An EWA ellipse on one level: `r^2 = a px^2 + b px py + c py^2` at offset (px, py) from
/// its centre (xc, yc), in texels, and its bounding box.
struct Ellipse {
    a: f64,
    b: f64,
    c: f64,
    xc: f64,
    yc: f64,
    x0: i64,
    x1: i64,
    y0: i64,
    y1: i64,
}

impl Ellipse {
    /// Columns `lo..=hi` of row `y` to visit, and py: the whole box for a narrow one (the
    /// weights are zero outside the ellipse), else the row's span inside the ellipse, which
    /// costs a square root a row.
    #[inline]
    fn span(&self, y: i64) -> Option<(i64, i64, f64)> {
        let py = y as f64 + 0.5 - self.yc;
        if self.x1 - self.x0 < NARROW_BOX {
            return Some((self.x0, self.x1, py));
        }
        // a px^2 + (b py) px + (c py^2 - 1) < 0.
        let (a, bb) = (self.a, self.b * py);
        let disc = bb * bb - 4.0 * a * (self.c * py * py - 1.0);
        if disc <= 0.0 {
            return None;
        }
        let (root, half_over_a) = (disc.sqrt(), 0.5 / a);
        let lo = ceil_i(self.xc - 0.5 + (-bb - root) * half_over_a).max(self.x0);
        let hi = floor_i(self.xc - 0.5 + (-bb + root) * half_over_a).min(self.x1);
        (lo <= hi).then_some((lo, hi, py))
    }

    /// The kernel-weighted sum of the texels inside, with the sum of the weights in the
    /// fourth lane; `group(y, x)` gives texels `x..x + 4` of row `y` as (r, g, b, 1). Each
    /// lane position keeps its own sum (no add waits on the one before it in the row); f32
    /// sums go into f64 every [`ROWS_PER_FLUSH`] rows. Kept out of line so that the sums
    /// stay in registers.
    #[inline(never)]
    fn sum(&self, group: impl Fn(i64, i64) -> [Vec4; 4]) -> DVec4 {
        if self.x1 - self.x0 < 4 {
            return self.sum_narrow(group);
        }
        let lanes = Vec4::new(0.0, 1.0, 2.0, 3.0);
        let a = Vec4::splat(self.a as f32);
        let mut total = DVec4::ZERO;
        for rows in self.row_chunks() {
            let mut acc = [Vec4::ZERO; 4];
            for y in rows.0..rows.1 {
                let Some((lo, hi, py)) = self.span(y) else {
                    continue;
                };
                // r^2 = (a px + b py) px + c py^2, px from the row's first texel (a few
                // texels from the centre, so f32 holds it well).
                let (bb, cc) = (
                    Vec4::splat((self.b * py) as f32),
                    Vec4::splat((self.c * py * py) as f32),
                );
                let px0 = Vec4::splat((lo as f64 + 0.5 - self.xc) as f32);
                let count = Vec4::splat((hi - lo + 1) as f32);
                let mut x = lo;
                while x <= hi {
                    let at = lanes + Vec4::splat((x - lo) as f32);
                    let px = px0 + at;
                    let r2 = (a * px + bb) * px + cc;
                    let k = Vec4::select(at.cmplt(count), weights(r2), Vec4::ZERO);
                    let t = group(y, x);
                    acc[0] += t[0] * k.x;
                    acc[1] += t[1] * k.y;
                    acc[2] += t[2] * k.z;
                    acc[3] += t[3] * k.w;
                    x += 4;
                }
            }
            total += ((acc[0] + acc[1]) + (acc[2] + acc[3])).as_dvec4();
        }
        total
    }

    /// [`Ellipse::sum`] of a box at most four texels wide: one group a row.
    #[inline]
    fn sum_narrow(&self, group: impl Fn(i64, i64) -> [Vec4; 4]) -> DVec4 {
        let lanes = Vec4::new(0.0, 1.0, 2.0, 3.0);
        let a = Vec4::splat(self.a as f32);
        let px = lanes + Vec4::splat((self.x0 as f64 + 0.5 - self.xc) as f32);
        let inside = lanes.cmplt(Vec4::splat((self.x1 - self.x0 + 1) as f32));
        let apx = a * px;
        let mut total = DVec4::ZERO;
        for rows in self.row_chunks() {
            let mut acc = [Vec4::ZERO; 4];
            for y in rows.0..rows.1 {
                let py = y as f64 + 0.5 - self.yc;
                let (bb, cc) = (
                    Vec4::splat((self.b * py) as f32),
                    Vec4::splat((self.c * py * py) as f32),
                );
                let r2 = (apx + bb) * px + cc;
                let k = Vec4::select(inside, weights(r2), Vec4::ZERO);
                let t = group(y, self.x0);
                acc[0] += t[0] * k.x;
                acc[1] += t[1] * k.y;
                acc[2] += t[2] * k.z;
                acc[3] += t[3] * k.w;
            }
            total += ((acc[0] + acc[1]) + (acc[2] + acc[3])).as_dvec4();
        }
        total
    }

    /// The box's rows in runs of [`ROWS_PER_FLUSH`] (`start..end`), each summed in f32 on its
    /// own.
    #[inline]
    fn row_chunks(&self) -> impl Iterator<Item = (i64, i64)> {
        let (mut y, end) = (self.y0, self.y1 + 1);
        std::iter::from_fn(move || {
            (y < end).then(|| {
                let start = y;
                y = (y + ROWS_PER_FLUSH).min(end);
                (start, y)
            })
        })
    }
}
