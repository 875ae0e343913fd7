//! EWA on one mip level: the texels inside the footprint's ellipse, weighted by the pixel
//! kernel (Greene and Heckbert 1986; pbrt's `MIPMap::EWA`).

use glam::{DVec3, Vec3};

use super::axes::Axes;
use super::kernel::table;
use super::texels::Level;
use crate::math::geom::FaceUv;
use crate::math::numeric::{ceil_i, floor_i};

/// Largest number of texels one elliptical lookup may visit.
pub(crate) const MAX_TAPS: i64 = 1 << 12;

/// EWA on one level. `ax` is in level-0 texels; `scale` converts to this level's texels;
/// `correction` is the texel box taken off the kernel ([`super::kernel::level_semi2`]).
pub(crate) fn ewa_on_level(
    level: &Level,
    p: FaceUv,
    ax: &Axes,
    scale: f64,
    correction: f64,
) -> Vec3 {
    let n = level.size as f64;
    let (xc, yc) = (p.uv.x * n, p.uv.y * n);
    // The ellipse's quadratic form and its bounding box.
    let (a, b, c) = ax.quadratic(scale, correction);
    let det = a * c - 0.25 * b * b;
    let (hx, hy) = ((c / det).sqrt(), (a / det).sqrt());
    let (x0, x1) = (ceil_i(xc - 0.5 - hx), floor_i(xc - 0.5 + hx));
    let (y0, y1) = (ceil_i(yc - 0.5 - hy), floor_i(yc - 0.5 + hy));
    if (x1 - x0 + 1).saturating_mul(y1 - y0 + 1) > MAX_TAPS || !det.is_finite() || det <= 0.0 {
        return level.bilinear(p);
    }
    // Within the face and its border the texels are read by index; beyond, through `texel`.
    let inside = level.holds(p.face, x0, x1, y0, y1);
    let table = table();
    // Rows are summed in f32 (a few dozen taps), rows into f64, so that thousands of taps of
    // an HDR texture do not drift.
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
    for y in y0..=y1 {
        let py = y as f64 + 0.5 - yc;
        // The row's span inside the ellipse: a px^2 + (b py) px + (c py^2 - 1) < 0.
        let (bb, cc) = (b * py, c * py * py - 1.0);
        let disc = bb * bb - 4.0 * a * cc;
        if disc <= 0.0 {
            continue;
        }
        let root = disc.sqrt();
        let lo = (ceil_i(xc - 0.5 + (-bb - root) / (2.0 * a))).max(x0);
        let hi = (floor_i(xc - 0.5 + (-bb + root) / (2.0 * a))).min(x1);
        if hi < lo {
            continue;
        }
        // r^2 at the row's first texel, and its forward differences along the row:
        // r^2(x + 1) - r^2(x) = a (2 px + 1) + b py, which grows by 2 a a texel.
        let px = lo as f64 + 0.5 - xc;
        let mut r2 = a * px * px + bb * px + c * py * py;
        let mut dr = a * (2.0 * px + 1.0) + bb;
        let (mut rsum, mut rw) = (Vec3::ZERO, 0.0f32);
        let mut tap = |t: Vec3, r2: f64| {
            if r2 < 1.0 {
                let w = table[((r2 * 256.0) as usize).min(255)];
                rsum += t * w;
                rw += w;
            }
        };
        if inside {
            let (row, off) = level.row(p.face, y);
            for t in &row[(lo + off) as usize..=(hi + off) as usize] {
                tap(*t, r2);
                r2 += dr;
                dr += 2.0 * a;
            }
        } else {
            for x in lo..=hi {
                tap(level.texel(p.face, x as isize, y as isize), r2);
                r2 += dr;
                dr += 2.0 * a;
            }
        }
        sum += rsum.as_dvec3();
        wsum += rw as f64;
    }
    if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        level.bilinear(p)
    }
}
