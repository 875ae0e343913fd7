//! Analytic worlds whose truth is known at every direction: detail that aliases (a fine
//! checker, sub-pixel stars), a sharp horizon, and an HDR sun; the report's and the tests'
//! test scenes.

use std::f64::consts::{PI, TAU};
use std::sync::Arc;

use glam::{DVec3, Vec3};

use crate::math::Rng;
use crate::world::DirFn;

fn lat_lon(d: DVec3) -> (f64, f64) {
    (d.y.clamp(-1.0, 1.0).asin(), d.x.atan2(-d.z))
}

/// A lat-long checker of `cells` squares around the equator (`cells / 2` pole to pole),
/// values 1 and 0.05: detail that aliases under any point sampling once minified.
pub fn checker(cells: usize) -> DirFn {
    Arc::new(move |d: DVec3| {
        let (lat, lon) = lat_lon(d);
        let i = ((lon + PI) / TAU * cells as f64).floor() as i64;
        let j = ((lat + PI / 2.0) / PI * (cells / 2) as f64).floor() as i64;
        Vec3::splat(if (i + j) % 2 == 0 { 1.0 } else { 0.05 })
    })
}

/// A star field: one star of angular radius `radius` (radians) and radiance 50 in each cell of
/// a `cells x cells/2` lat-long grid, placed at a hashed point inside the cell, over a black
/// sky. Stars far smaller than an output pixel: point sampling misses or hits them.
pub fn star_field(cells: usize, radius: f64, seed: u64) -> DirFn {
    Arc::new(move |d: DVec3| {
        let (lat, lon) = lat_lon(d);
        let (w, h) = (cells as f64, (cells / 2) as f64);
        let i = ((lon + PI) / TAU * w).floor().clamp(0.0, w - 1.0);
        let j = ((lat + PI / 2.0) / PI * h).floor().clamp(0.0, h - 1.0);
        let mut rng = Rng(seed ^ ((i as u64) << 32 | j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        // Keep stars away from the cell's sides so the cell lookup alone is exact.
        let (fu, fv) = (0.2 + 0.6 * rng.next_f64(), 0.2 + 0.6 * rng.next_f64());
        let slon = (i + fu) / w * TAU - PI;
        let slat = (j + fv) / h * PI - PI / 2.0;
        let star = DVec3::new(
            slat.cos() * slon.sin(),
            slat.sin(),
            -slat.cos() * slon.cos(),
        );
        if d.dot(star) >= radius.cos() {
            Vec3::splat(50.0)
        } else {
            Vec3::ZERO
        }
    })
}

/// A sharp horizon: sky 1.0 above, ground 0.1 below, tilted by `tilt` radians about +X.
pub fn sharp_horizon(tilt: f64) -> DirFn {
    let up = DVec3::new(0.0, tilt.cos(), tilt.sin());
    Arc::new(move |d: DVec3| {
        if d.dot(up) >= 0.0 {
            Vec3::new(0.6, 0.8, 1.0)
        } else {
            Vec3::new(0.1, 0.08, 0.05)
        }
    })
}

/// A small sun of radiance 1e4 and angular radius 0.27 degrees over a dim sky (0.02 .. 0.2).
pub fn sun_over_dim_sky(sun: DVec3) -> DirFn {
    let sun = sun.normalize();
    let cos_r = 0.27f64.to_radians().cos();
    Arc::new(move |d: DVec3| {
        if d.dot(sun) >= cos_r {
            Vec3::splat(1e4)
        } else {
            let t = (0.5 + 0.5 * d.y) as f32;
            Vec3::new(0.02 + 0.1 * t, 0.03 + 0.12 * t, 0.05 + 0.15 * t)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn star_field_stars_have_the_stated_size() {
        let stars = star_field(90, 0.002, 7);
        // Scan a cell finely: the lit solid angle is one disc of radius 0.002 rad.
        let (w, h) = (90.0, 45.0);
        let (i, j) = (10.0, 20.0);
        let steps = 2000;
        let mut lit = 0.0;
        for a in 0..steps {
            for b in 0..steps {
                let lon = (i + (a as f64 + 0.5) / steps as f64) / w * TAU - PI;
                let lat = (j + (b as f64 + 0.5) / steps as f64) / h * PI - PI / 2.0;
                let d = DVec3::new(lat.cos() * lon.sin(), lat.sin(), -lat.cos() * lon.cos());
                if stars(d).x > 0.0 {
                    lit += lat.cos() * (TAU / w / steps as f64) * (PI / h / steps as f64);
                }
            }
        }
        let disc = PI * 0.002f64 * 0.002;
        assert!((lit / disc - 1.0).abs() < 0.1, "{lit} vs {disc}");
    }
}
