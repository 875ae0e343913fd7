//! Flat image projections and their exact derivatives.
//!
//! A projection maps normalised image coordinates `uv` in [0, 1]^2 (u right, v down; pixel
//! (i, j) of a W x H image has its centre at ((i + 0.5) / W, (j + 0.5) / H)) to unit directions
//! in *view space*, and back. [`View`] adds the `world_from_view` rotation. Each mapping is
//! written once, generic over [`Real`]; the Jacobians come from evaluating the same formula
//! with [`Dual3`], so they are exact derivatives of the closed form, not finite differences.
//!
//! Cube and half-cube projections have several faces and live in [`cube`]. Every projection
//! users name is described once in [`kind`]: its name, options, shot form and image shape.

pub mod cube;
pub mod kind;
mod lens;

pub use kind::{LensOption, LensOptions, ProjectionKind};
pub use lens::{Lens, LensModel, OmnimaxParams};

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

use glam::{DMat3, DVec2, DVec3};

use crate::math::dual::{Dual3, Real, V3};

/// A direction with its derivatives with respect to image u and v.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirJacobian {
    pub dir: DVec3,
    pub d_du: DVec3,
    pub d_dv: DVec3,
}

impl DirJacobian {
    /// The same Jacobian seen through the rotation `m` (for example `world_from_view`).
    pub fn rotated(&self, m: DMat3) -> DirJacobian {
        DirJacobian {
            dir: m * self.dir,
            d_du: m * self.d_du,
            d_dv: m * self.d_dv,
        }
    }
}

/// Image coordinates with their gradients with respect to the direction. The gradients are
/// those of the scale-invariant extension `uv(d / |d|)`, so at a unit direction they are
/// tangent to the sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvGradient {
    pub uv: DVec2,
    pub grad_u: DVec3,
    pub grad_v: DVec3,
}

/// The true conformal Mercator projection, cut off at `max_lat` (radians).
///
/// Note: the "Mercator" of Greene's paper (after Blinn-Newell and Miller-Hoffman) is the
/// latitude-longitude map, which is [`Flat::Equirect`] here.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mercator {
    pub max_lat: f64,
}

impl Mercator {
    /// The cut-off that makes the map square: atan(sinh(pi)), about 85.0511 degrees.
    pub fn square() -> Self {
        Mercator {
            max_lat: PI.sinh().atan(),
        }
    }

    fn y_max(&self) -> f64 {
        (FRAC_PI_4 + self.max_lat / 2.0).tan().ln()
    }
}

/// A projection of the sphere (or part of it) onto one rectangular image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Flat {
    /// Latitude-longitude (ffmpeg v360 `e`): centre column -Z, u = 0.75 is +X, top row +Y.
    Equirect,
    Mercator(Mercator),
    /// Perspective, fisheye, dome and Omnimax: lenses with an optical axis.
    Lens(Lens),
}

impl Flat {
    /// The width / height ratio the projection is naturally drawn at.
    pub fn natural_aspect(&self) -> f64 {
        match self {
            Flat::Equirect => 2.0,
            Flat::Mercator(m) => PI / m.y_max(),
            Flat::Lens(l) => l.aspect,
        }
    }

    /// The constant the inverse mapping uses that costs trigonometry: a lens's
    /// [`Lens::r_scale`], Mercator's y range; computed once per view by [`RayView`].
    fn scale(&self) -> f64 {
        match self {
            Flat::Equirect => 1.0,
            Flat::Mercator(m) => m.y_max(),
            Flat::Lens(l) => l.r_scale(),
        }
    }

    /// The (unnormalised) ray through image point (u, v); `scale` is [`Flat::scale`].
    fn dir_generic<T: Real>(&self, scale: f64, u: T, v: T) -> Option<V3<T>> {
        match self {
            Flat::Equirect => Some(equirect_dir(u, v)),
            Flat::Mercator(_) => {
                let vv = v.val();
                if !(0.0..=1.0).contains(&vv) {
                    return None;
                }
                let y = (T::cst(0.5) - v).scale(2.0 * scale);
                let lat = y.exp().atan().scale(2.0) - T::cst(FRAC_PI_2);
                Some(lat_lon_dir(lat, (u - T::cst(0.5)).scale(TAU)))
            }
            Flat::Lens(l) => l.dir_generic(scale, u, v),
        }
    }

    fn uv_generic<T: Real>(&self, d: V3<T>) -> Option<(T, T)> {
        let d = d.normalize();
        match self {
            Flat::Equirect => Some(equirect_uv(d)),
            Flat::Mercator(m) => {
                let lat = d.y.atan2((d.x * d.x + d.z * d.z).sqrt());
                if lat.val().abs() > m.max_lat {
                    return None;
                }
                let y = (T::cst(FRAC_PI_4) + lat.scale(0.5)).tan().ln();
                let (u, _) = equirect_uv(d);
                Some((u, T::cst(0.5) - y.scale(0.5 / m.y_max())))
            }
            Flat::Lens(l) => l.uv_generic(d),
        }
    }

    /// The unit view-space direction through image point `uv`, or `None` where the image
    /// shows nothing (outside a fisheye circle, beyond a Mercator cut-off).
    pub fn dir_from_uv(&self, uv: DVec2) -> Option<DVec3> {
        self.dir_generic(self.scale(), uv.x, uv.y)
            .map(|d| d.normalize().val())
    }

    /// The image point showing view-space direction `d` (any length), or `None` where the
    /// direction is not in the image's domain.
    pub fn uv_from_dir(&self, d: DVec3) -> Option<DVec2> {
        let (u, v) = self.uv_generic(V3::from_dvec(d))?;
        Some(DVec2::new(u, v))
    }

    pub fn dir_jacobian(&self, uv: DVec2) -> Option<DirJacobian> {
        let d = self
            .dir_generic(self.scale(), Dual3::var(uv.x, 0), Dual3::var(uv.y, 1))?
            .normalize();
        Some(dir_jacobian_of(d))
    }

    pub fn uv_gradient(&self, d: DVec3) -> Option<UvGradient> {
        let dd = V3::new(Dual3::var(d.x, 0), Dual3::var(d.y, 1), Dual3::var(d.z, 2));
        let (u, v) = self.uv_generic(dd)?;
        Some(UvGradient {
            uv: DVec2::new(u.v, v.v),
            grad_u: DVec3::from_array(u.d),
            grad_v: DVec3::from_array(v.d),
        })
    }
}

pub(crate) fn dir_jacobian_of(d: V3<Dual3>) -> DirJacobian {
    let col = |i: usize| DVec3::new(d.x.d[i], d.y.d[i], d.z.d[i]);
    DirJacobian {
        dir: d.val(),
        d_du: col(0),
        d_dv: col(1),
    }
}

fn lat_lon_dir<T: Real>(lat: T, lon: T) -> V3<T> {
    let cl = lat.cos();
    V3::new(cl * lon.sin(), lat.sin(), -(cl * lon.cos()))
}

/// Equirect image point to direction: longitude (u - 0.5) 2 pi, latitude (0.5 - v) pi.
pub fn equirect_dir<T: Real>(u: T, v: T) -> V3<T> {
    lat_lon_dir((T::cst(0.5) - v).scale(PI), (u - T::cst(0.5)).scale(TAU))
}

/// Direction (unit) to equirect image point; u in [0, 1], wrapping at the +Z meridian.
pub(crate) fn equirect_uv<T: Real>(d: V3<T>) -> (T, T) {
    let lon = d.x.atan2(-d.z);
    let lat = d.y.atan2((d.x * d.x + d.z * d.z).sqrt());
    (
        lon.scale(1.0 / TAU) + T::cst(0.5),
        T::cst(0.5) - lat.scale(1.0 / PI),
    )
}

/// A flat projection seen through a rotated view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub flat: Flat,
    pub world_from_view: DMat3,
}

impl View {
    pub fn new(flat: Flat, world_from_view: DMat3) -> Self {
        View {
            flat,
            world_from_view,
        }
    }

    pub fn dir_from_uv(&self, uv: DVec2) -> Option<DVec3> {
        Some(self.world_from_view * self.flat.dir_from_uv(uv)?)
    }

    pub fn uv_from_dir(&self, dir_world: DVec3) -> Option<DVec2> {
        self.flat
            .uv_from_dir(self.world_from_view.transpose() * dir_world)
    }

    pub fn dir_jacobian(&self, uv: DVec2) -> Option<DirJacobian> {
        Some(self.flat.dir_jacobian(uv)?.rotated(self.world_from_view))
    }

    pub fn uv_gradient(&self, dir_world: DVec3) -> Option<UvGradient> {
        let m = self.world_from_view;
        let g = self.flat.uv_gradient(m.transpose() * dir_world)?;
        Some(UvGradient {
            uv: g.uv,
            grad_u: m * g.grad_u,
            grad_v: m * g.grad_v,
        })
    }
}

/// A [`View`] prepared for tracing many rays: the projection's trigonometric constant is
/// computed once instead of per ray. Its rays are the view's, bit for bit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayView {
    pub view: View,
    scale: f64,
}

impl RayView {
    pub fn new(view: View) -> RayView {
        RayView {
            view,
            scale: view.flat.scale(),
        }
    }

    /// [`View::dir_from_uv`].
    #[inline]
    pub fn dir_from_uv(&self, uv: DVec2) -> Option<DVec3> {
        let d = self.view.flat.dir_generic(self.scale, uv.x, uv.y)?;
        Some(self.view.world_from_view * d.normalize().val())
    }

    /// [`View::dir_jacobian`].
    #[inline]
    pub fn dir_jacobian(&self, uv: DVec2) -> Option<DirJacobian> {
        let d = self
            .view
            .flat
            .dir_generic(self.scale, Dual3::var(uv.x, 0), Dual3::var(uv.y, 1))?
            .normalize();
        Some(dir_jacobian_of(d).rotated(self.view.world_from_view))
    }
}
