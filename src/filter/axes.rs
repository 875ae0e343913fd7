//! A pixel's footprint as an ellipse: in level-0 texels of a cube face (for the mip-mapped
//! filters) or in radians on the sphere (for whole-sphere filtering), and the rule that picks
//! the mip level each filter reads, shared by the sampler and by planning.

use super::kernel::level_semi2;
use super::{Filter, FilterOptions, Footprint};
use crate::math::geom::FaceUv;
use crate::math::numeric::sym2_eigen;

/// An ellipse by its squared axes, what the still EWA needs (no square root): the unit major
/// axis (c, s) as `cc` = c^2, `ss` = s^2, `cs` = c s, and the squared semi-axes
/// `major2 >= minor2 > 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Spread {
    pub cc: f64,
    pub ss: f64,
    pub cs: f64,
    pub major2: f64,
    pub minor2: f64,
}

impl Spread {
    /// The image of the unit disc under the 2x2 matrix [[a, b], [c, d]] (columns: the images of
    /// the screen x and y steps), widened to at most `max_aniso`. `None` for NaN or
    /// infinite input, or an ellipse too large for f64.
    #[cfg(test)]
    pub fn of_matrix(a: f64, b: f64, c: f64, d: f64, max_aniso: f64) -> Option<Spread> {
        Spread::of_scaled_matrix(a, b, c, d, 1.0, max_aniso)
    }

    /// [`Spread::of_matrix`] of the matrix times a factor whose square is `s2`: the axis
    /// directions of the matrix itself, the squared semi-axes times `s2`.
    #[inline]
    pub fn of_scaled_matrix(
        a: f64,
        b: f64,
        c: f64,
        d: f64,
        s2: f64,
        max_aniso: f64,
    ) -> Option<Spread> {
        // S = M M^T, symmetric: [[p, q], [q, r]], eigenvalues l1 >= l2. For the eigenvector
        // (l1 - r, q) of l1, |v|^2 = (l1 - r)(l1 - l2), which gives c^2, s^2 and c s without
        // normalising it.
        let (p, q, r) = (a * a + b * b, a * c + b * d, c * c + d * d);
        let mean = 0.5 * (p + r);
        let disc = (0.25 * (p - r) * (p - r) + q * q).sqrt();
        let (l1, l2) = (mean + disc, (mean - disc).max(0.0));
        let gap = l1 - l2;
        let (cc, ss, cs) = if gap > 1e-12 * l1 {
            ((l1 - r) / gap, (l1 - p) / gap, q / gap)
        } else {
            (1.0, 0.0, 0.0)
        };
        let (major2, minor2) = (l1 * s2, l2 * s2);
        // A NaN or infinity anywhere in the input reaches the major axis (l1 is the sum of
        // non-negative squares and roots of them): one test instead of one per input.
        if !major2.is_finite() {
            return None;
        }
        Some(Spread {
            cc,
            ss,
            cs,
            major2,
            minor2: minor2.max(major2 / (max_aniso * max_aniso)),
        })
    }

    /// The same ellipse by its axes.
    pub fn axes(&self) -> Axes {
        let c = self.cc.max(0.0).sqrt();
        let s = self.ss.max(0.0).sqrt().copysign(self.cs);
        Axes {
            c,
            s,
            major: self.major2.sqrt(),
            minor: self.minor2.sqrt(),
        }
    }

    /// The kernel to run on a mip level whose texels are `scale` level-0 texels wide, with the
    /// semi-axes shrunk by the texel box `correction` ([`level_semi2`]): the coefficients of
    /// r^2 = A x^2 + B x y + C y^2 and the half-widths of the ellipse's bounding box.
    pub fn quadratic(&self, scale: f64, correction: f64) -> Quadratic {
        let m2 = level_semi2(self.major2, scale, correction);
        let n2 = level_semi2(self.minor2, scale, correction);
        let (im, inn) = (1.0 / m2, 1.0 / n2);
        let (cc, ss, cs) = (self.cc, self.ss, self.cs);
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

    /// The same ellipse by its squared axes.
    pub fn spread(&self) -> Spread {
        Spread {
            cc: self.c * self.c,
            ss: self.s * self.s,
            cs: self.c * self.s,
            major2: self.major * self.major,
            minor2: self.minor * self.minor,
        }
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
///
/// With (m, r, d) the face's components of the direction (normal, right, down) and u =
/// (r / m + 1) / 2, a step `dx` moves u by (r' m - r m') / (2 m^2), primes the step's
/// components; likewise v with d. The four numerators make the Jacobian up to the one factor
/// n / (2 m^2), which scales the ellipse's squared axes by its square and leaves its axis
/// directions alone, so the division that makes it runs beside the eigen-decomposition rather
/// than before it (the chain of dependent divisions and roots is a pixel's slowest part).
#[inline]
pub(crate) fn texel_spread(p: FaceUv, fp: &Footprint, n: usize, max_aniso: f64) -> Option<Spread> {
    let [(m, r, d), (mx, rx, dx), (my, ry, dy)] = p.face.components_of([fp.dir, fp.dx, fp.dy]);
    if !(m > 0.0 && m < f64::INFINITY) {
        return None;
    }
    let scale = 0.5 * n as f64 / (m * m);
    Spread::of_scaled_matrix(
        rx * m - r * mx,
        ry * m - r * my,
        dx * m - d * mx,
        dy * m - d * my,
        scale * scale,
        max_aniso,
    )
}

/// [`texel_spread`] by its axes.
pub(crate) fn texel_axes(p: FaceUv, fp: &Footprint, n: usize, max_aniso: f64) -> Option<Axes> {
    Some(texel_spread(p, fp, n, max_aniso)?.axes())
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
pub(crate) fn lod(filter: Filter, ax: &Spread, opts: &FilterOptions) -> f64 {
    match filter {
        Filter::Nearest | Filter::Bilinear => 0.0,
        Filter::Trilinear => (0.5 * ax.major2.max(1e-24).log2()).max(0.0),
        Filter::Ewa => (0.5 * ax.minor2.max(1e-24).log2() + opts.lod_bias).max(0.0),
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
    let ax = texel_spread(p, fp, n, opts.max_anisotropy)?;
    Some(match filter {
        // A magnified footprint is handed over to level 0's bilinear lookup.
        Filter::Ewa if magnified(&ax) => 0.0,
        _ => lod(filter, &ax, opts),
    })
}

/// Whether EWA hands a footprint of `ax` over to bilinear interpolation of level 0, at least
/// in part: the whole footprint lies within a texel, where reconstruction, not the pixel
/// filter, decides the value.
pub(crate) fn magnified(ax: &Spread) -> bool {
    ax.major2 < 1.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    /// The square-root-free spread is the ellipse of the eigen-decomposition: the same
    /// squared axes, and the same quadratic form (as a matrix, the inverse of R diag(m2, n2)
    /// R^T), on random matrices from round to 1e6:1, and on a circle.
    #[test]
    fn spread_is_the_ellipse_of_the_axes() {
        let mut rng = Rng(17);
        for k in 0..2000 {
            let m: [f64; 4] = std::array::from_fn(|_| rng.normal() * rng.log_range(1e-3, 1e3));
            let m = if k == 0 { [2.0, 0.0, 0.0, 2.0] } else { m };
            let aniso = [4.0, 16.0, 1e6][k % 3];
            let (Some(sp), Some(ax)) = (
                Spread::of_matrix(m[0], m[1], m[2], m[3], aniso),
                Axes::of_matrix(m[0], m[1], m[2], m[3], aniso),
            ) else {
                panic!("finite input");
            };
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-12);
            assert!(close(sp.major2, ax.major * ax.major), "{k}: {sp:?} {ax:?}");
            assert!(close(sp.minor2, ax.minor * ax.minor), "{k}: {sp:?} {ax:?}");
            let (q1, q2) = (
                sp.quadratic(0.5, 1.0 / 3.0),
                ax.spread().quadratic(0.5, 1.0 / 3.0),
            );
            for (a, b) in [
                (q1.a, q2.a),
                (q1.b, q2.b),
                (q1.c, q2.c),
                (q1.hx, q2.hx),
                (q1.hy, q2.hy),
            ] {
                assert!(
                    (a - b).abs() <= 1e-6 * q2.a.abs().max(q2.c.abs()).max(q2.hx),
                    "{k}: {q1:?} {q2:?}"
                );
            }
        }
        assert_eq!(Spread::of_matrix(f64::NAN, 0.0, 0.0, 1.0, 4.0), None);
    }

    /// The texel-space ellipse is the one of the Jacobian that dual numbers give through the
    /// face's gnomonic projection (`uv_gradient_on`), on random footprints of every face, of
    /// round to 100:1 shape and a millionth to a tenth of a radian.
    #[test]
    fn texel_spread_is_the_ellipse_of_the_face_jacobian() {
        use crate::projection::cube::{face_uv_from_dir, uv_gradient_on};
        use glam::DVec3;
        let mut rng = Rng(41);
        let n = 512;
        for k in 0..20_000 {
            let dir = DVec3::new(rng.normal(), rng.normal(), rng.normal());
            let (ea, eb) = dir.normalize().any_orthonormal_pair();
            let size = rng.log_range(1e-6, 0.1);
            let fp = Footprint {
                dir,
                dx: (ea * rng.normal() + eb * rng.normal() * rng.log_range(0.01, 1.0)) * size,
                dy: (ea * rng.normal() + eb * rng.normal()) * size,
            };
            let p = face_uv_from_dir(dir);
            let Some(g) = uv_gradient_on(p.face, dir) else {
                panic!("{k}: the face holding a direction faces it");
            };
            let nf = n as f64;
            let want = Spread::of_matrix(
                g.grad_u.dot(fp.dx) * nf,
                g.grad_u.dot(fp.dy) * nf,
                g.grad_v.dot(fp.dx) * nf,
                g.grad_v.dot(fp.dy) * nf,
                16.0,
            );
            let (Some(got), Some(want)) = (texel_spread(p, &fp, n, 16.0), want) else {
                panic!("{k}: finite footprints have ellipses");
            };
            let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-300;
            assert!(close(got.major2, want.major2), "{k}: {got:?} {want:?}");
            assert!(close(got.minor2, want.minor2), "{k}: {got:?} {want:?}");
            // The axis: the same up to rounding where the ellipse is not round.
            if want.major2 > want.minor2 * 1.01 {
                for (a, b) in [(got.cc, want.cc), (got.ss, want.ss), (got.cs, want.cs)] {
                    assert!((a - b).abs() < 1e-6, "{k}: {got:?} {want:?}");
                }
            }
        }
        let behind = Footprint {
            dir: DVec3::new(0.0, 0.0, -1.0),
            dx: DVec3::X,
            dy: DVec3::Y,
        };
        let on_pos_z = FaceUv {
            face: crate::math::geom::CubeFace::PosZ,
            uv: glam::DVec2::splat(0.5),
        };
        assert_eq!(texel_spread(on_pos_z, &behind, n, 16.0), None);
    }
}
