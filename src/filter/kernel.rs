//! The one pixel filter every method approximates and every reference integrates: a Gaussian
//! over a disc of one output pixel radius, `w(r) = exp(-2 r^2) - exp(-2)` (r in output
//! pixels), which falls to zero at the rim. EWA maps this disc through the pixel's Jacobian
//! into an ellipse on the texture; [`crate::validation::reference`] integrates it exactly by
//! supersampling through the projection.

use glam::Vec4;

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

/// Steps of [`edge_coverage`]'s table over s in [-1, 1].
const EDGE_STEPS: usize = 256;

/// The share of the pixel filter's weight on one side of a straight line at signed distance
/// `s` (in units of the disc's radius) from its centre, `s > 0` when the centre is on that
/// side: 0 at -1, 1/2 at 0, 1 at 1. A half-plane's coverage of a pixel, exactly; an edge
/// that curves over the disc by d (its radius of curvature R gives d = 1 / (2 R)) moves it by
/// at most the kernel's marginal density (0.64 at the centre) times d. From a table of the
/// kernel's marginal integrated by Simpson's rule (made once), linear between steps of
/// 1/128 (within 1e-5).
pub fn edge_coverage(s: f64) -> f64 {
    static TABLE: std::sync::OnceLock<Vec<f64>> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(|| {
        // The marginal m(x) = integral over y of the kernel, by Simpson's rule on its chord;
        // its running integral by the trapezoid rule on 16 sub-steps a step.
        let simpson = |f: &dyn Fn(f64) -> f64, a: f64, b: f64, n: usize| {
            let h = (b - a) / n as f64;
            (0..=n)
                .map(|i| {
                    let c = if i == 0 || i == n {
                        1.0
                    } else if i % 2 == 1 {
                        4.0
                    } else {
                        2.0
                    };
                    c * f(a + h * i as f64)
                })
                .sum::<f64>()
                * h
                / 3.0
        };
        let marginal = |x: f64| {
            let half = (1.0 - x * x).max(0.0).sqrt();
            simpson(&|y: f64| pixel_weight(x * x + y * y), -half, half, 64)
        };
        let sub = 16;
        let h = 2.0 / (EDGE_STEPS * sub) as f64;
        let mut cdf = vec![0.0; EDGE_STEPS + 1];
        let mut sum = 0.0;
        let mut prev = marginal(-1.0);
        for k in 1..=EDGE_STEPS * sub {
            let m = marginal(-1.0 + h * k as f64);
            sum += 0.5 * (prev + m) * h;
            prev = m;
            if k % sub == 0 {
                cdf[k / sub] = sum;
            }
        }
        cdf.iter().map(|c| c / sum).collect()
    });
    if s.is_nan() {
        return 0.5;
    }
    let f = (s.clamp(-1.0, 1.0) + 1.0) * 0.5 * EDGE_STEPS as f64;
    let i = (f as usize).min(EDGE_STEPS - 1);
    let t = f - i as f64;
    table[i] * (1.0 - t) + table[i + 1] * t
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

/// [`pixel_weight`] as EWA weighs texels: a polynomial of degree 6 in r^2, fitted on [0, 1]
/// (least squares at Chebyshev nodes), within 1.5e-6 of the kernel there in f32 (its peak is 0.86;
/// `tests` checks the bound), held at zero at and beyond the rim. Four at a time in vector
/// lanes ([`weights`]) or one ([`weight`]), by the same operations, so both give the same
/// bits.
const WEIGHT_POLY: [f32; 7] = [
    0.864_663_5,
    -1.999_874_6,
    1.997_939_1,
    -1.320_488_9,
    0.627_797_9,
    -0.203_922_54,
    0.033_886_684,
];

/// [`WEIGHT_POLY`] at four squared distances.
#[inline]
pub fn weights(r2: Vec4) -> Vec4 {
    // Estrin's scheme: pairs of terms at once, so that the chain of dependent operations is
    // four deep rather than Horner's twelve.
    let c = WEIGHT_POLY.map(Vec4::splat);
    let (x, x2) = (r2, r2 * r2);
    let x4 = x2 * x2;
    let low = (c[0] + c[1] * x) + (c[2] + c[3] * x) * x2;
    let high = (c[4] + c[5] * x) + c[6] * x2;
    let p = low + high * x4;
    Vec4::select(r2.cmplt(Vec4::ONE), p.max(Vec4::ZERO), Vec4::ZERO)
}

/// [`WEIGHT_POLY`] at one squared distance.
#[inline]
pub fn weight(r2: f32) -> f32 {
    weights(Vec4::splat(r2)).x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The edge's coverage against the kernel summed over a fine grid of the disc on one side
    /// of the line, and its symmetries.
    #[test]
    fn edge_coverage_is_the_kernel_on_one_side() {
        let n = 1000;
        let cell = |i: usize| 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
        let total: f64 = (0..n * n)
            .map(|k| pixel_weight(cell(k % n).powi(2) + cell(k / n).powi(2)))
            .sum();
        for s in [-0.9, -0.5, -0.13, 0.0, 0.21, 0.6, 0.95] {
            let side: f64 = (0..n * n)
                .filter(|k| cell(k % n) < s)
                .map(|k| pixel_weight(cell(k % n).powi(2) + cell(k / n).powi(2)))
                .sum();
            let (got, want) = (edge_coverage(s), side / total);
            assert!((got - want).abs() < 2e-4, "s = {s}: {got} vs {want}");
            assert!((got + edge_coverage(-s) - 1.0).abs() < 1e-9, "s = {s}");
        }
        assert_eq!((edge_coverage(-1.0), edge_coverage(1.0)), (0.0, 1.0));
        assert_eq!((edge_coverage(-7.0), edge_coverage(7.0)), (0.0, 1.0));
        assert!((edge_coverage(0.0) - 0.5).abs() < 1e-12);
    }

    /// KERNEL_VARIANCE is the kernel's marginal variance over the unit disc, by quadrature.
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
        assert_eq!(pixel_weight(1.0), 0.0);
        assert!((pixel_weight(0.0) - (1.0 - (-2.0f64).exp())).abs() < 1e-15);
    }

    /// EWA's polynomial weights follow the kernel within 1.5e-6 on a fine grid of r^2 in
    /// [0, 1), never go negative, are zero at and beyond the rim (and for NaN), and agree
    /// lane for lane with the one-at-a-time form.
    #[test]
    fn polynomial_weights_follow_the_kernel() {
        let n = 100_000;
        let mut worst = 0.0f64;
        for i in 0..n {
            let r2 = i as f64 / n as f64;
            let w = weight(r2 as f32) as f64;
            assert!(w >= 0.0, "{r2}: {w}");
            worst = worst.max((w - pixel_weight(r2)).abs());
        }
        assert!(worst < 1.5e-6, "worst {worst}");
        for r2 in [1.0f32, 1.0 + f32::EPSILON, 7.5, f32::INFINITY, f32::NAN] {
            assert_eq!(weight(r2), 0.0, "{r2}");
        }
        let r2 = Vec4::new(0.0, 0.31, 0.999, 2.0);
        let w = weights(r2);
        for k in 0..4 {
            assert_eq!(w[k], weight(r2[k]), "lane {k}");
        }
    }
}
