//! EWA on one mip level: the texels inside the footprint's ellipse, weighted by the pixel
//! kernel (Greene and Heckbert 1986; pbrt's `MIPMap::EWA`).

use glam::{DVec3, Vec3};

use super::axes::Spread;
use super::kernel::table;
use super::texels::Level;
use crate::math::geom::FaceUv;
use crate::math::numeric::{ceil_i, floor_i};

/// Largest number of texels one elliptical lookup may visit.
pub(crate) const MAX_TAPS: i64 = 1 << 12;

/// Boxes narrower than this many texels are scanned whole rather than row span by row span.
const NARROW_BOX: i64 = 8;

/// EWA on one level. `ax` is in level-0 texels; `scale` converts to this level's texels;
/// `correction` is the texel box taken off the kernel ([`super::kernel::level_semi2`]).
pub(crate) fn ewa_on_level(
    level: &Level,
    p: FaceUv,
    ax: &Spread,
    scale: f64,
    correction: f64,
) -> Vec3 {
    let n = level.size as f64;
    let (xc, yc) = (p.uv.x * n, p.uv.y * n);
    // The ellipse's quadratic form and its bounding box.
    let q = ax.quadratic(scale, correction);
    let (a, b, c) = (q.a, q.b, q.c);
    let (x0, x1) = (ceil_i(xc - 0.5 - q.hx), floor_i(xc - 0.5 + q.hx));
    let (y0, y1) = (ceil_i(yc - 0.5 - q.hy), floor_i(yc - 0.5 + q.hy));
    if !(q.hx.is_finite() && q.hy.is_finite())
        || (x1 - x0 + 1).saturating_mul(y1 - y0 + 1) > MAX_TAPS
    {
        return level.bilinear(p);
    }
    let e = Ellipse {
        a,
        b,
        c,
        xc,
        yc,
        x0,
        x1,
        y0,
        y1,
    };
    // Within the face and its border the texels are read by index; beyond, through `texel`.
    let (sum, wsum) = if level.holds(p.face, x0, x1, y0, y1) {
        e.sum(|y, lo, hi| {
            let (row, off) = level.row(p.face, y);
            row[(lo + off) as usize..=(hi + off) as usize]
                .iter()
                .copied()
        })
    } else {
        e.sum(|y, lo, hi| (lo..=hi).map(move |x| level.texel(p.face, x as isize, y as isize)))
    };
    if wsum > 0.0 {
        (sum / wsum).as_vec3()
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
    /// The kernel-weighted sum and the weight of the texels inside, `row(y, lo, hi)` giving
    /// the texels `lo..=hi` of row `y`. Rows are summed in f32 (a few dozen taps), rows into
    /// f64, so that thousands of taps of an HDR texture do not drift. Kept out of line so
    /// that the sums stay in registers.
    #[inline(never)]
    fn sum<I: Iterator<Item = Vec3>>(&self, row: impl Fn(i64, i64, i64) -> I) -> (DVec3, f64) {
        let Ellipse {
            a,
            b,
            c,
            xc,
            yc,
            x0,
            x1,
            y0,
            y1,
        } = *self;
        let table = table();
        let half_over_a = 0.5 / a;
        // A narrow box is scanned whole (the weights are zero outside the ellipse); a wide
        // one row by row over the ellipse's span, which costs a square root a row.
        let narrow = x1 - x0 < NARROW_BOX;
        let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
        for y in y0..=y1 {
            let py = y as f64 + 0.5 - yc;
            let bb = b * py;
            let (lo, hi) = if narrow {
                (x0, x1)
            } else {
                // The row's span inside the ellipse: a px^2 + (b py) px + (c py^2 - 1) < 0.
                let cc = c * py * py - 1.0;
                let disc = bb * bb - 4.0 * a * cc;
                if disc <= 0.0 {
                    continue;
                }
                let root = disc.sqrt();
                let lo = (ceil_i(xc - 0.5 + (-bb - root) * half_over_a)).max(x0);
                let hi = (floor_i(xc - 0.5 + (-bb + root) * half_over_a)).min(x1);
                (lo, hi)
            };
            if hi < lo {
                continue;
            }
            // r^2 at the row's first texel, and its forward differences along the row:
            // r^2(x + 1) - r^2(x) = a (2 px + 1) + b py, which grows by 2 a a texel.
            let px = lo as f64 + 0.5 - xc;
            let mut r2 = a * px * px + bb * px + c * py * py;
            let mut dr = a * (2.0 * px + 1.0) + bb;
            let (mut sr, mut sg, mut sb, mut sw) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
            for t in row(y, lo, hi) {
                // `as u8` saturates: r^2 in [0, 1) indexes the 256 entries; outside the
                // ellipse the weight is zero (without a branch).
                let k = if r2 < 1.0 {
                    table[(r2 * 256.0) as u8 as usize]
                } else {
                    0.0
                };
                sr += t.x * k;
                sg += t.y * k;
                sb += t.z * k;
                sw += k;
                r2 += dr;
                dr += 2.0 * a;
            }
            sum += DVec3::new(sr as f64, sg as f64, sb as f64);
            wsum += sw as f64;
        }
        (sum, wsum)
    }
}
