//! Lenses: perspective, the fisheye family, the dome master and the Omnimax film frame.
//!
//! All of them are radial: a view-space direction at angle `theta` from the optical axis and
//! azimuth `phi` lands at radius `r(theta)` from the optical centre of the image. Image-plane
//! coordinates are measured in *half-heights* of the frame: y runs from -1 (bottom) to +1 (top)
//! and x from -aspect to +aspect.

use std::f64::consts::{FRAC_PI_2, PI};

use glam::{DMat3, DVec2};

use crate::math::dual::{Real, V3};

/// The radial mapping of a lens.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LensModel {
    /// r = tan(theta): a pinhole camera. Field of view below 180 degrees.
    Rectilinear,
    /// r = theta: the usual fisheye; fov up to 360 degrees.
    Equidistant,
    /// r = 2 sin(theta / 2): equal-area; fov up to 360 degrees.
    Equisolid,
    /// r = 2 tan(theta / 2): conformal; fov below 360 degrees.
    Stereographic,
    /// r = sin(theta): fov up to 180 degrees.
    Orthographic,
}

crate::named!(LensModel {
    Rectilinear => "rectilinear": "r = tan(theta): a pinhole camera; fov below 180 degrees",
    Equidistant => "equidistant": "r = theta: the usual fisheye; fov up to 360 degrees",
    Equisolid => "equisolid": "r = 2 sin(theta / 2): equal-area; fov up to 360 degrees",
    Stereographic => "stereographic": "r = 2 tan(theta / 2): conformal; fov below 360 degrees",
    Orthographic => "orthographic": "r = sin(theta): fov up to 180 degrees",
});

impl LensModel {
    /// The largest full field of view (radians) the model can show.
    pub fn max_fov(self) -> f64 {
        match self {
            LensModel::Rectilinear => PI,
            LensModel::Equidistant | LensModel::Equisolid => 2.0 * PI,
            LensModel::Stereographic => 2.0 * PI,
            LensModel::Orthographic => PI,
        }
    }

    /// Whether `fov` (radians) may be used; the open bounds are excluded.
    pub fn accepts_fov(self, fov: f64) -> bool {
        let max = self.max_fov();
        let inclusive = matches!(
            self,
            LensModel::Equidistant | LensModel::Equisolid | LensModel::Orthographic
        );
        fov > 0.0 && (fov < max || (inclusive && fov <= max))
    }

    fn r<T: Real>(self, theta: T) -> T {
        match self {
            LensModel::Rectilinear => theta.tan(),
            LensModel::Equidistant => theta,
            LensModel::Equisolid => theta.scale(0.5).sin().scale(2.0),
            LensModel::Stereographic => theta.scale(0.5).tan().scale(2.0),
            LensModel::Orthographic => theta.sin(),
        }
    }

    fn theta<T: Real>(self, r: T) -> T {
        match self {
            LensModel::Rectilinear => r.atan(),
            LensModel::Equidistant => r,
            LensModel::Equisolid => r.scale(0.5).asin().scale(2.0),
            LensModel::Stereographic => r.scale(0.5).atan().scale(2.0),
            LensModel::Orthographic => r.asin(),
        }
    }
}

/// The defaults of the Omnimax film frame. See [`Lens::omnimax`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OmnimaxParams {
    /// Frame width / height: the 15/70 camera aperture, 70.41 mm x 52.63 mm.
    pub aspect: f64,
    /// Full field of view of the fisheye circle (radians); 180 degrees.
    pub fov: f64,
    /// Upward tilt of the optical axis from the camera's forward (radians); 20 degrees.
    pub tilt: f64,
    /// Height of the circle centre below the frame centre, in frame half-heights. The default,
    /// aspect - 1, puts the top of the circle on the top edge of the frame.
    pub centre_drop: f64,
}

impl Default for OmnimaxParams {
    fn default() -> Self {
        let aspect = 70.41 / 52.63;
        OmnimaxParams {
            aspect,
            fov: PI,
            tilt: 20f64.to_radians(),
            centre_drop: aspect - 1.0,
        }
    }
}

/// A radial lens with an optical axis, a frame and an optional circular mask.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lens {
    pub model: LensModel,
    /// Full field of view (radians) across `2 * radius` of the image plane.
    pub fov: f64,
    /// Frame width / height.
    pub aspect: f64,
    /// Image-plane radius (half-heights) at which the angle from the axis is `fov / 2`.
    pub radius: f64,
    /// Where the optical axis meets the frame, in half-heights (x right, y up).
    pub centre: DVec2,
    /// Rotation from the lens frame (axis along -Z) to the camera frame.
    pub camera_from_lens: DMat3,
    /// Whether points outside the fisheye circle show nothing.
    pub circular: bool,
}

impl Lens {
    /// A pinhole camera with horizontal field of view `hfov` and lens shift in fractions of the
    /// frame (positive x moves the frame right, positive y moves it up).
    pub fn perspective(hfov: f64, aspect: f64, shift: DVec2) -> Lens {
        Lens {
            model: LensModel::Rectilinear,
            fov: hfov,
            aspect,
            radius: aspect,
            centre: DVec2::new(-2.0 * aspect * shift.x, -2.0 * shift.y),
            camera_from_lens: DMat3::IDENTITY,
            circular: false,
        }
    }

    /// A circular fisheye: the image circle (diameter = frame height) spans `fov`.
    pub fn fisheye(model: LensModel, fov: f64, aspect: f64) -> Lens {
        Lens {
            model,
            fov,
            aspect,
            radius: 1.0,
            centre: DVec2::ZERO,
            camera_from_lens: DMat3::IDENTITY,
            circular: true,
        }
    }

    /// A dome master: a square 180-degree equidistant fisheye whose centre is the zenith (the
    /// camera's +Y) and whose bottom edge is the camera's forward direction.
    pub fn dome() -> Lens {
        Lens {
            camera_from_lens: DMat3::from_rotation_x(FRAC_PI_2),
            ..Lens::fisheye(LensModel::Equidistant, PI, 1.0)
        }
    }

    /// An Omnimax film frame: an equidistant fisheye whose circle is as wide as the frame, with
    /// its centre below the frame centre (so the frame cuts off the lower part of the circle)
    /// and its axis tilted up to match the dome.
    ///
    /// With the defaults the frame covers 180 degrees across, about 110 degrees above and 24
    /// below the horizon, close to the 180 / 100 / 22 degrees published for a viewer at the
    /// centre of an Omnimax dome.
    pub fn omnimax(p: OmnimaxParams) -> Lens {
        Lens {
            model: LensModel::Equidistant,
            fov: p.fov,
            aspect: p.aspect,
            radius: p.aspect,
            centre: DVec2::new(0.0, -p.centre_drop),
            camera_from_lens: DMat3::from_rotation_x(p.tilt),
            circular: true,
        }
    }

    /// Image-plane half-heights per unit of the model's r(theta).
    pub(super) fn r_scale(&self) -> f64 {
        self.radius / self.model.r(self.fov / 2.0)
    }

    /// The ray through image point (u, v); `rs` is [`Lens::r_scale`], passed in by callers
    /// that trace many rays.
    pub(super) fn dir_generic<T: Real>(&self, rs: f64, u: T, v: T) -> Option<V3<T>> {
        let x = (u - T::cst(0.5)).scale(2.0 * self.aspect) - T::cst(self.centre.x);
        let y = (T::cst(0.5) - v).scale(2.0) - T::cst(self.centre.y);
        let rr = (x * x + y * y).sqrt();
        let r = rr.val() / rs;
        if self.circular && rr.val() > self.radius * (1.0 + 1e-12) {
            return None;
        }
        // The same rounding allowance as the circle: a rim point of a 180-degree orthographic
        // or 360-degree equisolid lens may land a hair beyond r = 1 or 2 (asin clamps it).
        if self.model == LensModel::Orthographic && r > 1.0 + 1e-12 {
            return None;
        }
        if self.model == LensModel::Equisolid && r > 2.0 * (1.0 + 1e-12) {
            return None;
        }
        let lens = if self.model == LensModel::Rectilinear {
            // tan(theta) = rr / r_scale: the unnormalised ray needs no trigonometry.
            V3::new(x, y, -T::cst(rs))
        } else if rr.val() < 1e-300 {
            V3::new(T::cst(0.0), T::cst(0.0), T::cst(-1.0))
                .plus(V3::new(x, y, T::cst(0.0)).scale(T::cst(1.0 / rs)))
        } else {
            let theta = self.model.theta(rr.scale(1.0 / rs));
            let s = theta.sin() / rr;
            V3::new(x * s, y * s, -theta.cos())
        };
        Some(lens.rotate(&self.camera_from_lens))
    }

    pub(super) fn uv_generic<T: Real>(&self, d: V3<T>) -> Option<(T, T)> {
        let d = d.rotate(&self.camera_from_lens.transpose());
        let rs = self.r_scale();
        let (x, y) = if self.model == LensModel::Rectilinear {
            // r(theta) / rho = tan(theta) / rho = 1 / -d.z; nothing at or behind 90 degrees.
            if d.z.val() >= 0.0 {
                return None;
            }
            if self.circular {
                let rho = (d.x.val() * d.x.val() + d.y.val() * d.y.val()).sqrt();
                if rho.atan2(-d.z.val()) > self.fov / 2.0 * (1.0 + 1e-12) {
                    return None;
                }
            }
            let k = T::cst(rs) / -d.z;
            (d.x * k, d.y * k)
        } else {
            let rho = (d.x * d.x + d.y * d.y).sqrt();
            let theta = rho.atan2(-d.z);
            if self.circular && theta.val() > self.fov / 2.0 * (1.0 + 1e-12) {
                return None;
            }
            if rho.val() < 1e-300 && d.z.val() > 0.0 {
                // Straight backwards: only a 360-degree lens shows it, on the rim of its circle.
                (T::cst(self.radius), T::cst(0.0))
            } else if rho.val() < 1e-300 {
                // On the axis r(theta) / sin(theta) -> r'(0) = 1 for every model.
                let k = T::cst(rs);
                (d.x * k, d.y * k)
            } else {
                let k = self.model.r(theta).scale(rs) / rho;
                (d.x * k, d.y * k)
            }
        };
        let x = x + T::cst(self.centre.x);
        let y = y + T::cst(self.centre.y);
        Some((
            x.scale(0.5 / self.aspect) + T::cst(0.5),
            T::cst(0.5) - y.scale(0.5),
        ))
    }
}
