//! A pixel's ray cone on a surface: the camera ray's change across the pixel, the shading
//! normal turned to face the viewer, and the mirror direction's footprint (Igehy 1999), which
//! every material that reflects reads ([`super::material`], [`super::glass`]).

use glam::DVec3;

use crate::filter::Footprint;
use crate::scene::SurfaceHit;

/// A ray arriving at a surface: its direction and that direction's change per output pixel
/// along x and y, and its origin's change (zero for a camera ray: a pinhole; a ray that left
/// another surface carries that surface's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayCone {
    pub dir: DVec3,
    pub dx: DVec3,
    pub dy: DVec3,
    pub ox: DVec3,
    pub oy: DVec3,
}

impl RayCone {
    /// A ray from a pinhole: direction `dir` changing by `dx` and `dy` per pixel.
    pub fn pinhole(dir: DVec3, dx: DVec3, dy: DVec3) -> RayCone {
        RayCone {
            dir,
            dx,
            dy,
            ox: DVec3::ZERO,
            oy: DVec3::ZERO,
        }
    }

    /// How the point where the ray meets `hit` moves per pixel along x and y
    /// ([`SurfaceHit::transfer`]).
    pub fn point_changes(&self, hit: &SurfaceHit) -> [DVec3; 2] {
        [
            hit.transfer(self.dir, self.ox, self.dx),
            hit.transfer(self.dir, self.oy, self.dy),
        ]
    }

    /// How the shading normal at `hit` changes per pixel along x and y.
    pub fn normal_changes(&self, hit: &SurfaceHit) -> [DVec3; 2] {
        self.point_changes(hit).map(|dp| hit.normal_change(dp))
    }
}

/// A ray leaving a surface: its origin and direction, each with its change per output pixel
/// along x and y (Igehy's ray differentials).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub o: DVec3,
    pub d: DVec3,
    pub d_o: [DVec3; 2],
    pub d_d: [DVec3; 2],
}

impl Ray {
    /// The world footprint of the ray's direction.
    pub fn footprint(&self) -> Footprint {
        Footprint {
            dir: self.d,
            dx: self.d_d[0],
            dy: self.d_d[1],
        }
    }

    /// The ray as the next surface sees it arrive.
    pub fn cone(&self) -> RayCone {
        RayCone {
            dir: self.d,
            dx: self.d_d[0],
            dy: self.d_d[1],
            ox: self.d_o[0],
            oy: self.d_o[1],
        }
    }

    /// The ray through point `(a, b)` of its footprint (in units of its differentials), with
    /// differentials of half the size: one quarter of it.
    pub(super) fn quarter(&self, a: f64, b: f64) -> Ray {
        let d = (self.d + self.d_d[0] * a + self.d_d[1] * b).normalize_or_zero();
        Ray {
            o: self.o + self.d_o[0] * a + self.d_o[1] * b,
            d: if d == DVec3::ZERO { self.d } else { d },
            d_o: self.d_o.map(|v| v * 0.5),
            d_d: self.d_d.map(|v| v * 0.5),
        }
    }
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
    reflected_ray(hit, n, ray, 0.0).footprint()
}

/// The mirror ray of `ray` about unit normal `n` at `hit`, leaving from `hit`'s point moved
/// `offset` off the surface (on the side the ray came from), with its origin's and
/// direction's change per output pixel.
pub fn reflected_ray(hit: &SurfaceHit, n: DVec3, ray: &RayCone, offset: f64) -> Ray {
    let d_p = ray.point_changes(hit);
    let d_n = d_p.map(|dp| hit.normal_change(dp));
    let (d, d_d) = reflection(ray.dir, n, [(ray.dx, d_n[0]), (ray.dy, d_n[1])]);
    Ray {
        o: hit.point + hit.geometric * offset,
        d,
        d_o: d_p,
        d_d,
    }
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
