//! The built-in procedural sky, so a shot can run with no file: a zenith-to-horizon gradient,
//! a darker ground, and a sun disc with a soft glow. All colours are linear radiance.

use glam::{DVec3, Vec3};

/// Parameters of the procedural sky (angles in degrees, as in shot files).
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sky {
    pub zenith: [f32; 3],
    pub horizon: [f32; 3],
    pub ground: [f32; 3],
    /// Sun azimuth, degrees from -Z towards +X.
    pub sun_azimuth: f64,
    /// Sun elevation above the horizon, degrees.
    pub sun_elevation: f64,
    /// Angular radius of the sun disc, degrees.
    pub sun_radius: f64,
    pub sun_radiance: f32,
}

impl Default for Sky {
    fn default() -> Self {
        Sky {
            zenith: [0.15, 0.3, 0.8],
            horizon: [0.8, 0.85, 0.95],
            ground: [0.15, 0.12, 0.1],
            sun_azimuth: 30.0,
            sun_elevation: 25.0,
            sun_radius: 0.27,
            sun_radiance: 2000.0,
        }
    }
}

impl Sky {
    pub fn sun_dir(&self) -> DVec3 {
        let (az, el) = (
            self.sun_azimuth.to_radians(),
            self.sun_elevation.to_radians(),
        );
        DVec3::new(el.cos() * az.sin(), el.sin(), -el.cos() * az.cos())
    }

    /// Radiance seen in unit direction `d`.
    pub fn radiance(&self, d: DVec3) -> Vec3 {
        let zen = Vec3::from(self.zenith);
        let hor = Vec3::from(self.horizon);
        let base = if d.y >= 0.0 {
            let t = (d.y as f32).powf(0.5);
            hor.lerp(zen, t)
        } else {
            let t = ((-d.y) as f32 * 8.0).min(1.0);
            hor.lerp(Vec3::from(self.ground), t)
        };
        let cos_sun = d.dot(self.sun_dir()).clamp(-1.0, 1.0);
        let ang = cos_sun.acos().to_degrees();
        let glow = 0.5 * (-(ang / 6.0).powi(2)).exp() as f32;
        let disc = if ang <= self.sun_radius {
            self.sun_radiance
        } else {
            0.0
        };
        base * (1.0 + glow) + Vec3::splat(disc)
    }
}
