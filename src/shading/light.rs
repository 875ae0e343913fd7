//! Lights for highlights (Greene 1986, section 8: on cheap chrome, "highlights from light
//! sources" are added independently of the environment map).
//!
//! A light adds a highlight to the materials that ask for one: a Gaussian lobe of angular
//! standard deviation [`HIGHLIGHT_WIDTH`] around the light's direction, seen in the reflected
//! direction (in Blinn's half-vector form, [`highlights`]), of peak radiance `colour * intensity` (divided by the squared distance for a
//! point light). Lights cast no shadows and light nothing else: the world projection lights
//! the scene.
//!
//! A highlight is filtered over the pixel like every lookup: the value is the lobe integrated
//! over the pixel's reflection cone with the pixel filter's weights
//! ([`crate::filter::kernel`]), so a highlight smaller than a pixel keeps its energy and
//! never flickers. The integral is a quadrature over whichever of the two is narrower: the
//! lobe (Gauss-Hermite nodes, the kernel evaluated back in the pixel) or the pixel (a grid
//! over the filter's disc, the lobe evaluated in the world), so it is accurate both where a
//! highlight is a speck and where it covers many pixels.

use glam::{DVec2, DVec3, Vec3};

use crate::filter::kernel::pixel_weight;
use crate::filter::Footprint;

/// The brightest radiance (and light intensity) a shot may give: a billion, far above any
/// real scene in scene-linear units (a sun of 1e5 in a world of 1), and far enough below
/// f32's 3.4e38 that the products shading forms stay finite, so a frame never holds
/// infinity however its values are written.
pub const MAX_RADIANCE: f64 = 1e9;

/// A light of a shot (`lights:`).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Light {
    /// At a point; its highlight falls off with the squared distance.
    Point {
        position: DVec3,
        colour: Vec3,
        intensity: f64,
    },
    /// From infinitely far; `direction` (unit) is the way its light travels, as a sun's rays.
    Directional {
        direction: DVec3,
        colour: Vec3,
        intensity: f64,
    },
}

/// The standard deviation of a highlight's lobe, in radians (about 1.7 degrees): a crisp
/// highlight, as on polished metal.
pub const HIGHLIGHT_WIDTH: f64 = 0.03;

/// Lobes further than this many standard deviations from every direction the pixel reflects
/// add nothing (under 4e-6 of the peak).
const CUTOFF: f64 = 5.0;

/// Gauss-Hermite nodes and weights (for `exp(-x^2)`, 4 points).
const GH: [(f64, f64); 4] = [
    (-1.650_680_123_885_785, 0.081_312_835_447_245),
    (-0.524_647_623_275_290, 0.804_914_090_005_513),
    (0.524_647_623_275_290, 0.804_914_090_005_513),
    (1.650_680_123_885_785, 0.081_312_835_447_245),
];

/// The pixel filter's weight integrated over its unit disc, `pi (1 - 3 exp(-2)) / 2`.
const KERNEL_INTEGRAL: f64 = 0.933_043_829_413_442;

impl Light {
    /// The unit direction from `p` towards the light, and the scale of its peak radiance.
    fn seen_from(&self, p: DVec3) -> Option<(DVec3, Vec3)> {
        match *self {
            Light::Point {
                position,
                colour,
                intensity,
            } => {
                let to = position - p;
                let d2 = to.length_squared();
                (d2 > 0.0).then(|| (to / d2.sqrt(), colour * (intensity / d2) as f32))
            }
            Light::Directional {
                direction,
                colour,
                intensity,
            } => Some((-direction, colour * intensity as f32)),
        }
    }
}

/// The highlights of `lights` on a surface at `p` with unit normal `n` (facing the viewer),
/// seen along unit `d`: `dn` and `dd` are the normal's and the view ray's change per output
/// pixel along x and y.
///
/// The lobe is Blinn's: the angle between the reflected direction and the light is taken as
/// twice the angle between the normal and the half-vector `h` (between the light and the
/// viewer), which it is exactly when the two turn in the plane of incidence. In that form
/// the pixel's footprint is the normal's change relative to `h`'s, which stays first order
/// over a pixel where the reflected direction's does not (a small curved object), and a
/// flat mirror's highlight is filtered by the view's change alone.
pub fn highlights(
    lights: &[Light],
    p: DVec3,
    n: DVec3,
    d: DVec3,
    dn: [DVec3; 2],
    dd: [DVec3; 2],
) -> Vec3 {
    let mut sum = Vec3::ZERO;
    for light in lights {
        let Some((l, peak)) = light.seen_from(p) else {
            continue;
        };
        let sum_lv = l - d;
        let len = sum_lv.length();
        if len < 1e-9 {
            continue;
        }
        let h = sum_lv / len;
        // The half-vector's change as the view ray turns: that of (l - d) / |l - d|.
        let dh = |ddk: DVec3| {
            let v = -ddk / len;
            v - h * h.dot(v)
        };
        let fp = Footprint {
            dir: n,
            dx: dn[0] - dh(dd[0]),
            dy: dn[1] - dh(dd[1]),
        };
        let v = filtered_lobe(h, &fp, 0.5 * HIGHLIGHT_WIDTH);
        if v > 0.0 {
            sum += peak * v as f32;
        }
    }
    sum
}

/// The lobe `exp(-theta^2 / (2 w^2))` around unit `l` (theta the angle from it), averaged
/// over the footprint's pixel filter.
pub fn filtered_lobe(l: DVec3, fp: &Footprint, w: f64) -> f64 {
    let r = fp.dir;
    // The pixel's reflected directions lie within |dx| + |dy| of its centre's.
    let reach = fp.dx.length() + fp.dy.length();
    let theta = r.cross(l).length().atan2(r.dot(l));
    // (A NaN direction or footprint reads nothing.)
    if theta.is_nan() || reach.is_nan() || theta > CUTOFF * w + reach {
        return 0.0;
    }
    // The tangent plane at r: the lobe's centre and the pixel's two axes there (the
    // directions' angular offsets from r, to first order).
    let helper = if r.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t1 = r.cross(helper).normalize();
    let t2 = r.cross(t1);
    let to_plane = |v: DVec3| DVec2::new(t1.dot(v), t2.dot(v));
    let off = to_plane(l).normalize_or_zero() * theta;
    let (a, b) = (to_plane(fp.dx), to_plane(fp.dy));
    let det = a.x * b.y - a.y * b.x;
    let lobe = |x: DVec2| (-(x - off).length_squared() / (2.0 * w * w)).exp();
    let minor = det.abs() / a.length().max(b.length()).max(1e-300);
    if minor > 2.0 * w && det.is_finite() {
        // The lobe is narrower than the pixel every way: over the lobe, by Gauss-Hermite
        // nodes, with the kernel at the pixel offset each maps back to.
        let inv = |x: DVec2| DVec2::new(b.y * x.x - b.x * x.y, a.x * x.y - a.y * x.x) / det;
        let s = std::f64::consts::SQRT_2 * w;
        let mut acc = 0.0;
        for (xi, wi) in GH {
            for (yj, wj) in GH {
                let o = inv(off + DVec2::new(xi, yj) * s);
                acc += wi * wj * pixel_weight(o.length_squared());
            }
        }
        // The lobe's integral is 2 pi w^2 = 2 w^2 (sum of the weights = pi).
        2.0 * w * w * acc / (det.abs() * KERNEL_INTEGRAL)
    } else {
        // Over the pixel's disc, on a grid fine enough for the lobe along each axis.
        let steps = |axis: DVec2| ((3.0 * axis.length() / w).ceil() as usize).clamp(3, 24);
        let (nx, ny) = (steps(a), steps(b));
        let (mut acc, mut wsum) = (0.0, 0.0);
        for j in 0..ny {
            for i in 0..nx {
                let o = DVec2::new(
                    2.0 * (i as f64 + 0.5) / nx as f64 - 1.0,
                    2.0 * (j as f64 + 0.5) / ny as f64 - 1.0,
                );
                let k = pixel_weight(o.length_squared());
                if k > 0.0 {
                    acc += k * lobe(a * o.x + b * o.y);
                    wsum += k;
                }
            }
        }
        if wsum > 0.0 {
            acc / wsum
        } else {
            lobe(DVec2::ZERO)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_integral_is_the_disc_sum() {
        let n = 2000;
        let mut s = 0.0;
        for j in 0..n {
            for i in 0..n {
                let x = 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
                let y = 2.0 * (j as f64 + 0.5) / n as f64 - 1.0;
                s += pixel_weight(x * x + y * y);
            }
        }
        s *= 4.0 / (n * n) as f64;
        assert!((s - KERNEL_INTEGRAL).abs() < 1e-5, "{s}");
    }

    /// Both quadratures against a fine sum over the pixel's disc, from a highlight a tenth of
    /// the pixel to one ten times it, centred and off centre, through an anisotropic pixel.
    #[test]
    fn filtered_lobe_is_the_pixel_average() {
        let r = DVec3::new(0.2, 0.3, -1.0).normalize();
        let helper = DVec3::X;
        let t1 = r.cross(helper).normalize();
        let t2 = r.cross(t1);
        for size in [0.003, 0.01, 0.03, 0.1, 0.3] {
            for (ox, oy) in [(0.0, 0.0), (0.4, 0.1), (-0.7, 0.5)] {
                let fp = Footprint {
                    dir: r,
                    dx: (t1 * 1.0 + t2 * 0.3) * size,
                    dy: (t2 * 0.5) * size,
                };
                // The light where the pixel's offset (ox, oy) reflects.
                let l = (r + fp.dx * ox + fp.dy * oy).normalize();
                let got = filtered_lobe(l, &fp, HIGHLIGHT_WIDTH);
                let n = 600;
                let (mut acc, mut wsum) = (0.0, 0.0);
                for j in 0..n {
                    for i in 0..n {
                        let x = 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
                        let y = 2.0 * (j as f64 + 0.5) / n as f64 - 1.0;
                        let k = pixel_weight(x * x + y * y);
                        if k > 0.0 {
                            let d = (r + fp.dx * x + fp.dy * y).normalize();
                            let th = d.cross(l).length().atan2(d.dot(l));
                            acc += k * (-th * th / (2.0 * HIGHLIGHT_WIDTH.powi(2))).exp();
                            wsum += k;
                        }
                    }
                }
                let want = acc / wsum;
                assert!(
                    (got - want).abs() <= 0.03 * want + 1e-4,
                    "size {size} at ({ox}, {oy}): {got} vs {want}"
                );
            }
        }
    }
}
