//! The one pixel filter every method approximates and every reference integrates: a Gaussian
//! over a disc of one output pixel radius, `w(r) = exp(-2 r^2) - exp(-2)` (r in output
//! pixels), which falls to zero at the rim. EWA maps this disc through the pixel's Jacobian
//! into an ellipse on the texture; [`crate::validation::reference`] integrates it exactly by
//! supersampling through the projection.

use std::sync::OnceLock;

/// `exp(-2)`: the kernel's value at the disc's rim, which it subtracts.
pub const KERNEL_FLOOR: f64 = 0.135_335_283_236_612_7;

/// The variance along any axis of the kernel over the unit disc, per unit squared semi-axis
/// (`tests` checks it by quadrature). It converts between an ellipse's semi-axes and the
/// variance of the blur it applies.
pub const KERNEL_VARIANCE: f64 = 0.136_08;

/// The pixel filter at squared distance `r2` from the centre (in units of the disc's radius):
/// `exp(-2 r2) - exp(-2)` inside the disc, 0 outside.
pub fn pixel_weight(r2: f64) -> f64 {
    if r2 >= 1.0 {
        0.0
    } else {
        (-2.0 * r2).exp() - KERNEL_FLOOR
    }
}

/// The default squared semi-axis (in texels^2) by which a texel's box is taken off an
/// ellipse's ([`crate::filter::FilterOptions::box_correction`]): a mip level's texels are
/// already box averages (1/12 texel^2 of variance per axis), so the kernel run on them is
/// shrunk to keep the total blur close to the pixel filter's, instead of widened by pbrt's
/// "+1 texel". A third is the measured choice: the exact match for this kernel,
/// 1 / (12 KERNEL_VARIANCE) = 0.61, and pbrt's rule (-1) are ablation rows of the report's
/// still section (`worldproj report --only still`).
pub const BOX_CORRECTION: f64 = 1.0 / 3.0;

/// The squared semi-axis, in texels of a level `scale` times as fine as level 0, of the kernel
/// that stands for a squared semi-axis of `semi2` level-0 texels^2: shrunk by `correction`
/// texels^2 and held at no less than one texel, so that the discrete weights stay smooth.
#[inline]
pub fn level_semi2(semi2: f64, scale: f64, correction: f64) -> f64 {
    (semi2 * scale * scale - correction).max(1.0)
}

/// [`pixel_weight`] tabulated over r^2 in [0, 1) at 256 points (texel weights of EWA): entry
/// `i` holds the weight at the middle of `[i, i + 1) / 256`.
pub fn table() -> &'static [f32; 256] {
    static T: OnceLock<[f32; 256]> = OnceLock::new();
    T.get_or_init(|| std::array::from_fn(|i| pixel_weight((i as f64 + 0.5) / 256.0) as f32))
}

/// The tabulated kernel at `r2` (clamped to the last entry at and beyond the rim, where
/// callers do not ask).
#[inline]
pub fn tabulated(r2: f64) -> f32 {
    // `as u8` saturates, so r^2 beyond the rim reads the last entry.
    table()[(r2 * 256.0) as u8 as usize]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// KERNEL_VARIANCE is the kernel's marginal variance over the unit disc, by quadrature;
    /// and the table reproduces the kernel.
    #[test]
    fn kernel_variance_by_quadrature() {
        let n = 1500;
        let (mut num, mut den) = (0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let x = -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
                let y = -1.0 + 2.0 * (j as f64 + 0.5) / n as f64;
                let w = pixel_weight(x * x + y * y);
                num += x * x * w;
                den += w;
            }
        }
        assert!((num / den - KERNEL_VARIANCE).abs() < 2e-4, "{}", num / den);
        assert_eq!(KERNEL_FLOOR, (-2.0f64).exp());
        for r2 in [0.0f64, 0.3, 0.77, 0.999] {
            let exact = (-2.0 * r2).exp() - (-2.0f64).exp();
            assert!((tabulated(r2) as f64 - exact).abs() < 0.01, "{r2}");
        }
        assert_eq!(pixel_weight(1.0), 0.0);
        assert!((pixel_weight(0.0) - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
    }
}
