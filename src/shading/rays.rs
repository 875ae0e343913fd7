//! A pixel's ray cone on a surface: the camera ray's change across the pixel, the shading
//! normal turned to face the viewer, and the mirror direction's footprint (Igehy 1999), which
//! every material that reflects reads ([`super::material`], [`super::glass`]).

use glam::DVec3;

use crate::filter::Footprint;
use crate::scene::SurfaceHit;

/// A camera ray and its change per output pixel along x and y (origin fixed: a pinhole).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayCone {
    pub dir: DVec3,
    pub dx: DVec3,
    pub dy: DVec3,
}

/// The smallest cosine between the shading normal and the direction to the viewer: an
/// interpolated normal that turns further away is bent back to it, so that no reflection
/// goes into the surface.
const MIN_VIEW_COS: f64 = 1e-3;

/// `n` bent towards `view` (unit, towards the viewer) until their cosine is at least
/// [`MIN_VIEW_COS`].
pub fn facing_normal(n: DVec3, view: DVec3) -> DVec3 {
    let c = n.dot(view);
    if c >= MIN_VIEW_COS {
        return n;
    }
    // Remove the part along `view` that is too small and renormalise in the plane of n and
    // view: the result has cosine MIN_VIEW_COS with view.
    let tangent = (n - view * c).normalize_or_zero();
    if tangent == DVec3::ZERO {
        return view;
    }
    let s = (1.0 - MIN_VIEW_COS * MIN_VIEW_COS).sqrt();
    tangent * s + view * MIN_VIEW_COS
}

/// The mirror direction of `ray` about unit normal `n`, and its change per output pixel.
pub fn reflection_footprint(hit: &SurfaceHit, n: DVec3, ray: &RayCone) -> Footprint {
    let d = ray.dir;
    let change = |dd: DVec3| (dd, hit.normal_change(hit.point_change(d, dd)));
    let (dir, [dx, dy]) = reflection(d, n, [change(ray.dx), change(ray.dy)]);
    Footprint { dir, dx, dy }
}

/// The mirror direction of unit `d` about unit `n`, and its change for each pair of changes
/// (of `d`, of `n`).
pub fn reflection(d: DVec3, n: DVec3, changes: [(DVec3, DVec3); 2]) -> (DVec3, [DVec3; 2]) {
    let dn = d.dot(n);
    let change = |(dd, dnn): (DVec3, DVec3)| dd - (n * (dd.dot(n) + d.dot(dnn)) + dnn * dn) * 2.0;
    (
        (d - n * (2.0 * dn)).normalize(),
        [change(changes[0]), change(changes[1])],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bent_normals_face_the_viewer() {
        let view = DVec3::Z;
        for n in [
            DVec3::NEG_Z,
            DVec3::X,
            DVec3::new(0.5, 0.0, -0.1).normalize(),
        ] {
            let b = facing_normal(n, view);
            assert!((b.length() - 1.0).abs() < 1e-12);
            assert!(b.dot(view) >= MIN_VIEW_COS - 1e-12, "{n} -> {b}");
        }
        let n = DVec3::new(0.0, 0.6, 0.8);
        assert_eq!(facing_normal(n, view), n);
    }
}
