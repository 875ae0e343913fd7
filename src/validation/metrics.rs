//! Error figures between an image and a reference, for `worldproj compare`, the benchmark
//! tools and the reports. HDR images are judged after a tone curve so that a few very bright
//! pixels (a sun) do not decide the figure alone; the linear figures are reported too. The
//! tone curves are `world::image`'s (validation uses no io).

use glam::Vec3;

use crate::error::{Error, Result};
use crate::world::image::Tonemap;
use crate::world::Image;

/// How `a` differs from `reference`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorFigures {
    /// Root-mean-square difference over the RMS of the reference.
    pub rel_rmse: f64,
    /// Peak signal-to-noise ratio in dB, peak 1 (meaningful on tone-mapped values).
    pub psnr: f64,
    /// Mean absolute difference per channel.
    pub mean_abs: f64,
    /// Largest absolute difference in any channel.
    pub max_abs: f64,
}

/// Compares two images of the same size, optionally after a tone curve on both.
pub fn compare(a: &Image, reference: &Image, tonemap: Option<Tonemap>) -> Result<ErrorFigures> {
    if (a.width, a.height) != (reference.width, reference.height) {
        return Err(Error::invalid(format!(
            "images differ in size: {}x{} vs {}x{}",
            a.width, a.height, reference.width, reference.height
        )));
    }
    let map = |p: Vec3| match tonemap {
        Some(t) => Vec3::new(t.apply(p.x), t.apply(p.y), t.apply(p.z)),
        None => p,
    };
    let (mut sq, mut ref_sq, mut abs, mut max) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (&p, &q) in a.pixels.iter().zip(&reference.pixels) {
        let (p, q) = (map(p), map(q));
        let d = (p - q).abs();
        sq += d.length_squared() as f64;
        ref_sq += q.length_squared() as f64;
        abs += (d.x + d.y + d.z) as f64;
        max = max.max(d.max_element() as f64);
    }
    let n = 3.0 * a.pixels.len().max(1) as f64;
    let mse = sq / n;
    Ok(ErrorFigures {
        rel_rmse: if ref_sq > 0.0 {
            (sq / ref_sq).sqrt()
        } else {
            mse.sqrt()
        },
        psnr: if mse > 0.0 {
            -10.0 * mse.log10()
        } else if mse == 0.0 {
            f64::INFINITY
        } else {
            // A NaN in either image: no figure, not a perfect one.
            f64::NAN
        },
        mean_abs: abs / n,
        max_abs: max,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_differences() {
        let r = Image::from_fn(4, 2, |_, _| Vec3::splat(0.5));
        let mut a = r.clone();
        a.set(1, 1, Vec3::new(0.5, 0.5, 0.9));
        let e = compare(&a, &r, None).unwrap();
        // One channel of 24 differs by 0.4.
        assert!((e.mean_abs - 0.4 / 24.0).abs() < 1e-9);
        assert!((e.max_abs - 0.4).abs() < 1e-6);
        let mse: f64 = 0.16 / 24.0;
        assert!((e.psnr + 10.0 * mse.log10()).abs() < 1e-4);
        assert!((e.rel_rmse - (0.16f64 / (24.0 * 0.25)).sqrt()).abs() < 1e-6);
        assert_eq!(compare(&r, &r, None).unwrap().psnr, f64::INFINITY);
        assert!(compare(&r, &Image::new(2, 2), None).is_err());
    }
}
