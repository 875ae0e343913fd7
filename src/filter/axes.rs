//! A pixel's footprint as an ellipse: in level-0 texels of a cube face (for the mip-mapped
//! filters) or in radians on the sphere (for whole-sphere filtering), and the rule that picks
//! the mip level each filter reads, shared by the sampler and by planning.

use glam::DVec3;

use super::kernel::level_semi2;
use super::{Filter, FilterOptions, Footprint};
use crate::math::geom::FaceUv;
use crate::math::numeric::sym2_eigen;

/// An ellipse by its axes: `(c, s)` is the unit major axis, `major >= minor > 0` the semi-axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Axes {
    pub c: f64,
    pub s: f64,
    pub major: f64,
    pub minor: f64,
}

impl Axes {
    /// The image of the unit disc under the 2x2 matrix [[a, b], [c, d]] (columns: the images of
    /// the screen x and y steps), widened to at most `max_aniso`. `None` for NaN input.
    pub fn of_matrix(a: f64, b: f64, c: f64, d: f64, max_aniso: f64) -> Option<Axes> {
        if !(a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite()) {
            return None;
        }
        // S = M M^T, symmetric: [[p, q], [q, r]].
        let (l1, l2, c, s) = sym2_eigen(a * a + b * b, a * c + b * d, c * c + d * d);
        let major = l1.sqrt();
        let minor = l2.sqrt().max(major / max_aniso);
        Some(Axes { c, s, major, minor })
    }

    /// An ellipse covering everything: an infinite footprint.
    pub fn infinite() -> Axes {
        Axes {
            c: 1.0,
            s: 0.0,
            major: f64::INFINITY,
            minor: f64::INFINITY,
        }
    }

    /// The kernel to run on a mip level whose texels are `scale` level-0 texels wide, with the
    /// semi-axes shrunk by the texel box `correction` ([`level_semi2`]): the coefficients of
    /// r^2 = A x^2 + B x y + C y^2 and the half-widths of the ellipse's bounding box.
    pub fn quadratic(&self, scale: f64, correction: f64) -> Quadratic {
        let m2 = level_semi2(self.major, scale, correction);
        let n2 = level_semi2(self.minor, scale, correction);
        let (im, inn) = (1.0 / m2, 1.0 / n2);
        let (cc, ss, cs) = (self.c * self.c, self.s * self.s, self.c * self.s);
        Quadratic {
            a: cc * im + ss * inn,
            b: 2.0 * cs * (im - inn),
            c: ss * im + cc * inn,
            // The inverse form, R diag(m2, n2) R^T, holds the box's squared half-widths.
            hx: (m2 * cc + n2 * ss).sqrt(),
            hy: (m2 * ss + n2 * cc).sqrt(),
        }
    }
}

/// An EWA kernel's ellipse on one level: r^2 = a x^2 + b x y + c y^2 (texels from its centre),
/// and the half-widths of its bounding box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Quadratic {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub hx: f64,
    pub hy: f64,
}

/// The footprint's ellipse in texels of a cube of face edge `n`, on the face holding `p`.
pub(crate) fn texel_axes(p: FaceUv, fp: &Footprint, n: usize, max_aniso: f64) -> Option<Axes> {
    let n = n as f64;
    let (gu, gv) = face_uv_gradient(p, fp.dir)?;
    let (ux, uy) = (gu.dot(fp.dx) * n, gu.dot(fp.dy) * n);
    let (vx, vy) = (gv.dot(fp.dx) * n, gv.dot(fp.dy) * n);
    Axes::of_matrix(ux, uy, vx, vy, max_aniso)
}

/// Gradients of face coordinates (u, v) with respect to the direction `d` (any length, in the
/// face's half-space): u = (a + 1) / 2 with a = (d . right) / (d . normal), so
/// grad u = (right - a normal) / (2 d . normal); likewise v with `down`. The same derivative
/// as [`crate::projection::cube::uv_gradient_on`] (which the tests compare), written out for
/// the per-pixel path.
pub(crate) fn face_uv_gradient(p: FaceUv, d: DVec3) -> Option<(DVec3, DVec3)> {
    let (n, r, dn) = (p.face.normal(), p.face.right(), p.face.down());
    let m = d.dot(n);
    if m <= 0.0 || !m.is_finite() {
        return None;
    }
    let (a, b) = (d.dot(r) / m, d.dot(dn) / m);
    let k = 0.5 / m;
    Some(((r - n * a) * k, (dn - n * b) * k))
}

/// The footprint's ellipse in radians, in the tangent plane at its centre (basis from
/// `any_orthonormal_pair`). `None` for non-finite input.
pub(crate) fn angular_axes(fp: &Footprint, max_aniso: f64) -> Option<Axes> {
    let (ea, eb) = fp.dir.any_orthonormal_pair();
    Axes::of_matrix(
        ea.dot(fp.dx),
        ea.dot(fp.dy),
        eb.dot(fp.dx),
        eb.dot(fp.dy),
        max_aniso,
    )
}

/// The mip level (fractional, 0 the finest) that `filter` centres its lookup on for a
/// footprint of `ax` (level-0 texels): trilinear where the major axis is a texel, EWA where
/// the minor axis is, shifted by `lod_bias`. The sampler reads this level and the next
/// coarser one; planning asks the same rule ([`footprint_lod`]).
pub(crate) fn lod(filter: Filter, ax: &Axes, opts: &FilterOptions) -> f64 {
    match filter {
        Filter::Nearest | Filter::Bilinear => 0.0,
        Filter::Trilinear => ax.major.max(1e-12).log2().max(0.0),
        Filter::Ewa => (ax.minor.max(1e-12).log2() + opts.lod_bias).max(0.0),
    }
}

/// The finest mip level (fractional) that `filter` reads for footprint `fp` on a cube of face
/// edge `n`: what planning needs to know which levels to build or load. `None` when it cannot
/// say (a degenerate footprint), which planning must treat as level 0.
pub fn footprint_lod(
    fp: &Footprint,
    n: usize,
    filter: Filter,
    opts: &FilterOptions,
) -> Option<f64> {
    let p = crate::projection::cube::face_uv_from_dir(fp.dir);
    let ax = texel_axes(p, fp, n, opts.max_anisotropy)?;
    Some(match filter {
        // A magnified footprint is handed over to level 0's bilinear lookup.
        Filter::Ewa if magnified(&ax) => 0.0,
        _ => lod(filter, &ax, opts),
    })
}

/// Whether EWA hands a footprint of `ax` over to bilinear interpolation of level 0, at least
/// in part: the whole footprint lies within a texel, where reconstruction, not the pixel
/// filter, decides the value.
pub(crate) fn magnified(ax: &Axes) -> bool {
    ax.major < 1.0
}
