//! The rays of a pixel: a pose's exact centre rays (from the lens's table where it serves)
//! and, for supersampling, the rays over the pixel filter's disc to first order.

use glam::{DVec2, DVec3};

use super::FrameCamera;
use crate::filter::LensFootprints;
use crate::projection::{DirJacobian, RayView};
use crate::scene::Instance;
use crate::shading::RayCone;

/// The rays of a supersampled pixel at one time. Within the pixel filter's disc (one pixel
/// around the centre) a sample's ray is the centre's exact ray moved along the lens's exact
/// Jacobian there: first order, so its error is second order in the offset. That holds the
/// samples to 1/100 of a pixel wherever it is used: checked against the exact rays at eight
/// points round the disc's square; where they differ by more (or the lens shows nothing at
/// one of them, near a fisheye's rim) every sample is traced exactly.
#[derive(Clone, Copy, Debug)]
pub(super) struct PixelRays {
    /// The centre's ray and its change per pixel (not per unit of uv).
    pub(super) j: DirJacobian,
    pub(super) uv: DVec2,
    pub(super) step: DVec2,
    pub(super) linear: bool,
}

impl PixelRays {
    pub(super) fn new(rays: &RayView, j: DirJacobian, uv: DVec2, sx: f64, sy: f64) -> PixelRays {
        let mut p = PixelRays::unchecked(j, uv, sx, sy, true);
        let tol = 0.01 * p.j.d_du.length().min(p.j.d_dv.length());
        p.linear = [
            (-1.0, -1.0),
            (0.0, -1.0),
            (1.0, -1.0),
            (1.0, 0.0),
            (1.0, 1.0),
            (0.0, 1.0),
            (-1.0, 1.0),
            (-1.0, 0.0),
        ]
        .into_iter()
        .all(|(ox, oy)| {
            let o = DVec2::new(ox, oy);
            rays.dir_from_uv(uv + o * p.step)
                .is_some_and(|d| (p.first_order(o) - d).length() <= tol)
        });
        p
    }

    /// The pixel's rays from `j` (per unit of uv) with `linear` given: the check of
    /// [`PixelRays::new`] depends only on the lens and the pixel, not on how the view is
    /// turned, so the times of a shutter that share a lens share its answer.
    pub(super) fn unchecked(
        j: DirJacobian,
        uv: DVec2,
        sx: f64,
        sy: f64,
        linear: bool,
    ) -> PixelRays {
        PixelRays {
            j: DirJacobian {
                dir: j.dir,
                d_du: j.d_du * sx,
                d_dv: j.d_dv * sy,
            },
            uv,
            step: DVec2::new(sx, sy),
            linear,
        }
    }

    pub(super) fn first_order(&self, o: DVec2) -> DVec3 {
        (self.j.dir + self.j.d_du * o.x + self.j.d_dv * o.y).normalize()
    }

    /// The direction of the sample at offset `o` (pixels) from the centre.
    #[inline]
    pub(super) fn dir(&self, rays: &RayView, o: DVec2) -> Option<DVec3> {
        if self.linear {
            Some(self.first_order(o))
        } else {
            rays.dir_from_uv(self.uv + o * self.step)
        }
    }

    /// The sample's ray at offset `o`, with a footprint of `spread` pixels.
    #[inline]
    pub(super) fn ray(&self, rays: &RayView, o: DVec2, spread: f64) -> Option<RayCone> {
        let j = if self.linear {
            DirJacobian {
                dir: self.first_order(o),
                ..self.j
            }
        } else {
            let j = rays.dir_jacobian(self.uv + o * self.step)?;
            DirJacobian {
                dir: j.dir,
                d_du: j.d_du * self.step.x,
                d_dv: j.d_dv * self.step.y,
            }
        };
        Some(RayCone::pinhole(j.dir, j.d_du * spread, j.d_dv * spread))
    }
}

/// The camera and the objects at one time of the exposure.
pub(super) struct Pose<'a> {
    pub(super) cam: FrameCamera,
    pub(super) rays: RayView,
    /// The lens's pixel-centre Jacobians, when they are this view's.
    pub(super) centres: Option<&'a LensFootprints>,
    pub(super) inst: Vec<Instance>,
}

impl<'a> Pose<'a> {
    pub(super) fn new(
        cam: FrameCamera,
        inst: Vec<Instance>,
        centres: Option<&'a LensFootprints>,
        width: usize,
        height: usize,
    ) -> Pose<'a> {
        Pose {
            cam,
            rays: RayView::new(cam.view),
            centres: centres.filter(|c| c.serves(&cam.view.flat, width, height)),
            inst,
        }
    }

    /// The ray through pixel (x, y)'s centre `uv` and its change per unit of uv: from the
    /// lens's table where it serves, else differentiated.
    #[inline]
    pub(super) fn centre_jacobian(&self, x: usize, y: usize, uv: DVec2) -> Option<DirJacobian> {
        match self.centres {
            Some(c) => Some(c.at(x, y)?.rotated(self.cam.view.world_from_view)),
            None => self.rays.dir_jacobian(uv),
        }
    }

    /// The direction of [`Pose::centre_jacobian`] alone.
    #[inline]
    pub(super) fn centre_dir(&self, x: usize, y: usize, uv: DVec2) -> Option<DVec3> {
        match self.centres {
            Some(c) => Some(self.cam.view.world_from_view * c.at(x, y)?.dir),
            None => self.rays.dir_from_uv(uv),
        }
    }
}
