//! The cube projection: six 90-degree perspective faces (see [`CubeFace`] for their axes), and
//! the half-cube for skies (the +Y face and the upper halves of the four side faces).

use glam::{DVec2, DVec3};

use super::{dir_jacobian_of, DirJacobian, UvGradient};
use crate::math::dual::{Dual3, Real, V3};
use crate::math::geom::{CubeFace, FaceUv};

/// The face and face coordinates showing direction `d` (any non-zero length): the gnomonic
/// coordinates of [`CubeFace::ab_from_dir`] from the face's components of `d` (`tests` checks
/// the two agree), as every lookup and every splatted quarter pixel needs them.
#[inline]
pub fn face_uv_from_dir(d: DVec3) -> FaceUv {
    let (face, m, r, dn) = face_components(d);
    let (a, b) = (r / m, dn / m);
    FaceUv {
        face,
        uv: DVec2::new((a + 1.0) * 0.5, (b + 1.0) * 0.5),
    }
}

/// The face showing `d`, and `d`'s components along that face's normal, right and down
/// ([`CubeFace::components`]): the face coordinates are `(right / normal, down / normal)`.
#[inline]
pub fn face_components(d: DVec3) -> (CubeFace, f64, f64, f64) {
    let face = CubeFace::of_dir(d);
    let (m, r, dn) = face.components(d);
    (face, m, r, dn)
}

/// The unit direction through a point of a face. `uv` outside [0, 1] continues the face's
/// plane beyond its edges, which is what seamless filtering needs.
pub fn dir_from_face_uv(p: FaceUv) -> DVec3 {
    p.face
        .dir_from_ab(p.uv.x * 2.0 - 1.0, p.uv.y * 2.0 - 1.0)
        .normalize()
        .val()
}

/// [`dir_from_face_uv`] with its derivatives with respect to the face's u and v.
pub fn dir_jacobian(p: FaceUv) -> DirJacobian {
    let a = Dual3::var(p.uv.x, 0).scale(2.0) - Dual3::cst(1.0);
    let b = Dual3::var(p.uv.y, 1).scale(2.0) - Dual3::cst(1.0);
    dir_jacobian_of(p.face.dir_from_ab(a, b).normalize())
}

/// Face coordinates of `d` on a given face's plane, with their gradients. The face need not be
/// the one `d` lands on (EWA footprints reach over edges), but `d` must point into the face's
/// half-space.
pub fn uv_gradient_on(face: CubeFace, d: DVec3) -> Option<UvGradient> {
    if d.dot(face.normal()) <= 0.0 {
        return None;
    }
    let dd = V3::new(Dual3::var(d.x, 0), Dual3::var(d.y, 1), Dual3::var(d.z, 2));
    let (a, b) = face.ab_from_dir(dd);
    let (u, v) = (
        (a + Dual3::cst(1.0)).scale(0.5),
        (b + Dual3::cst(1.0)).scale(0.5),
    );
    Some(UvGradient {
        uv: DVec2::new(u.v, v.v),
        grad_u: DVec3::from_array(u.d),
        grad_v: DVec3::from_array(v.d),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Rng;

    /// The written-out face coordinates are the gnomonic ones of `CubeFace::ab_from_dir` from
    /// the face's axes, to the bit, on random directions of every length and on the axes,
    /// edges and corners, where the face changes.
    #[test]
    fn face_coordinates_follow_the_face_axes() {
        let mut rng = Rng(11);
        let mut dirs: Vec<DVec3> = (0..100_000)
            .map(|_| {
                DVec3::new(rng.normal(), rng.normal(), rng.normal()) * rng.log_range(1e-3, 1e3)
            })
            .collect();
        for x in [-1.0, 0.0, 1.0] {
            for y in [-1.0, 0.0, 1.0] {
                for z in [-1.0, 0.0, 1.0] {
                    if (x, y, z) != (0.0, 0.0, 0.0) {
                        dirs.push(DVec3::new(x, y, z));
                    }
                }
            }
        }
        for d in dirs {
            let p = face_uv_from_dir(d);
            let (a, b): (f64, f64) = p.face.ab_from_dir(V3::from_dvec(d));
            assert_eq!(p.face, CubeFace::of_dir(d));
            assert_eq!(p.uv, DVec2::new((a + 1.0) * 0.5, (b + 1.0) * 0.5), "{d}");
        }
    }
}
