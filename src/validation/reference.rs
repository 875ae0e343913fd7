//! The reference integrators every method is judged against.
//!
//! Every method claims to approximate one pixel filter ([`crate::filter::kernel`]): a
//! Gaussian over a disc of one output pixel radius around the pixel centre,
//! `w(x) = exp(-2 |x|^2) - exp(-2)` (x in output pixels; EWA evaluates these weights as a
//! polynomial).
//! [`render_supersampled`] integrates exactly that, by stratified jittered sampling of the
//! output pixel through the *exact* projection (no linearised footprint); with many samples it
//! is the reference, with 4, 16 or 64 it is the brute-force alternative the report compares
//! with. [`render_motion_reference`] does the same over many shutter times.

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::error::Result;
use crate::filter::kernel;
use crate::math::Rng;
use crate::projection::View;
use crate::world::Image;

/// The pixel filter, at offset `x` from the pixel centre in output pixels.
pub fn pixel_weight(x: DVec2) -> f64 {
    kernel::pixel_weight(x.length_squared())
}

/// Renders through `view` with `n x n` stratified, jittered samples per pixel over the pixel
/// filter's support, each looked up by `lookup` at its exact direction. As with the filters, a
/// pixel whose centre the view does not cover (outside a fisheye circle) is black, and samples
/// beyond the rim of a covered pixel are left out of its average.
pub fn render_supersampled(
    view: &View,
    width: usize,
    height: usize,
    n: usize,
    seed: u64,
    lookup: &(dyn Fn(DVec3) -> Option<Vec3> + Sync),
) -> Result<Image> {
    let mut img = Image::new(width, height);
    let refused = std::sync::atomic::AtomicUsize::new(0);
    img.pixels
        .par_chunks_mut(width)
        .enumerate()
        .for_each(|(y, row)| {
            let mut rng = Rng(seed ^ (y as u64).wrapping_mul(0x2545_F491_4F6C_DD1D));
            for (x, px) in row.iter_mut().enumerate() {
                let centre = DVec2::new(
                    (x as f64 + 0.5) / width as f64,
                    (y as f64 + 0.5) / height as f64,
                );
                if view.dir_from_uv(centre).is_none() {
                    *px = Vec3::ZERO;
                    continue;
                }
                let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f64);
                for j in 0..n {
                    for i in 0..n {
                        let o = DVec2::new(
                            2.0 * (i as f64 + rng.next_f64()) / n as f64 - 1.0,
                            2.0 * (j as f64 + rng.next_f64()) / n as f64 - 1.0,
                        );
                        let w = pixel_weight(o);
                        if w == 0.0 {
                            continue;
                        }
                        let uv = DVec2::new(
                            (x as f64 + 0.5 + o.x) / width as f64,
                            (y as f64 + 0.5 + o.y) / height as f64,
                        );
                        let Some(d) = view.dir_from_uv(uv) else {
                            continue;
                        };
                        let v = lookup(d).unwrap_or_else(|| {
                            refused.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                            Vec3::ZERO
                        });
                        sum += v * w as f32;
                        wsum += w;
                    }
                }
                *px = if wsum > 0.0 {
                    sum / wsum as f32
                } else {
                    Vec3::ZERO
                };
            }
        });
    if refused.into_inner() > 0 {
        return Err(crate::error::Error::invalid(
            "the reference looked below a half-cube's horizon",
        ));
    }
    Ok(img)
}

/// The motion-blur reference: `times` stratified shutter times (box shutter over
/// `open..close`), and at each, `n x n` stratified samples of the pixel filter through the
/// exact view, of `lookup`.
#[allow(clippy::too_many_arguments)]
pub fn render_motion_reference(
    view_at: &(dyn Fn(f64) -> Result<View> + Sync),
    open: f64,
    close: f64,
    width: usize,
    height: usize,
    times: usize,
    n: usize,
    lookup: &(dyn Fn(DVec3) -> Option<Vec3> + Sync),
) -> Result<Image> {
    let mut rng = Rng(99);
    let views = (0..times)
        .map(|k| view_at(open + (close - open) * (k as f64 + rng.next_f64()) / times as f64))
        .collect::<Result<Vec<_>>>()?;
    let mut acc = vec![DVec3::ZERO; width * height];
    for (k, view) in views.iter().enumerate() {
        let img = render_supersampled(view, width, height, n, 1000 + k as u64, lookup)?;
        for (a, p) in acc.iter_mut().zip(&img.pixels) {
            *a += p.as_dvec3();
        }
    }
    Ok(Image {
        width,
        height,
        pixels: acc.iter().map(|a| (*a / times as f64).as_vec3()).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_filter_is_the_ewa_gaussian() {
        assert_eq!(pixel_weight(DVec2::new(1.0, 0.0)), 0.0);
        assert!((pixel_weight(DVec2::ZERO) - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
        assert!(pixel_weight(DVec2::new(0.3, 0.4)) > pixel_weight(DVec2::new(0.4, 0.4)));
    }
}
