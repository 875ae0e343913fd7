//! EWA on one mip level: the texels inside the footprint's ellipse, weighted by the pixel
//! kernel (Greene and Heckbert 1986; pbrt's `MIPMap::EWA`).

use glam::{DVec3, Vec3};

use super::axes::Axes;
use super::kernel::tabulated;
use crate::math::geom::FaceUv;
use crate::math::numeric::{ceil_i, floor_i};
use crate::world::CubeMap;

/// Largest number of texels one elliptical lookup may visit.
pub(crate) const MAX_TAPS: i64 = 1 << 12;

/// EWA on one level. `ax` is in level-0 texels; `scale` converts to this level's texels;
/// `correction` is the texel box taken off the kernel ([`super::kernel::level_semi2`]).
pub(crate) fn ewa_on_level(
    level: &CubeMap,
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
    // Inside the face the texels are read directly; near an edge, through `texel`.
    let img = level.face(p.face);
    let inside = x0 >= 0 && y0 >= 0 && x1 < img.width as i64 && y1 < img.height as i64;
    // Sums in f64: thousands of taps of an HDR texture would drift in f32.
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
        for x in lo..=hi {
            let px = x as f64 + 0.5 - xc;
            let r2 = a * px * px + bb * px + c * py * py;
            if r2 < 1.0 {
                let w = tabulated(r2) as f64;
                let t = if inside {
                    img.get(x as usize, y as usize)
                } else {
                    level.texel(p.face, x as isize, y as isize)
                };
                sum += t.as_dvec3() * w;
                wsum += w;
            }
        }
    }
    if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        level.bilinear(p)
    }
}
