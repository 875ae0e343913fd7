//! Small numerics for per-pixel paths: a 2x2 symmetric eigen-solver without trigonometry,
//! floor, ceil and log2 without libm calls, and an arc tangent for bulk resampling.

/// Eigen-decomposition of the symmetric 2x2 matrix [[p, q], [q, r]]: the eigenvalues
/// `l1 >= l2 >= 0` and the unit eigenvector `(c, s)` of `l1`, taken as (l1 - r, q) or
/// (q, l1 - p), whichever is the better conditioned (no trigonometry in per-pixel paths).
pub fn sym2_eigen(p: f64, q: f64, r: f64) -> (f64, f64, f64, f64) {
    let mean = 0.5 * (p + r);
    let disc = (0.25 * (p - r) * (p - r) + q * q).sqrt();
    let (l1, l2) = (mean + disc, (mean - disc).max(0.0));
    let (vx, vy) = if p >= r { (l1 - r, q) } else { (q, l1 - p) };
    let len = (vx * vx + vy * vy).sqrt();
    let (c, s) = if len > 1e-300 {
        (vx / len, vy / len)
    } else {
        (1.0, 0.0)
    };
    (l1, l2, c, s)
}

/// `log2(x).floor()` for a positive finite `x`, from its exponent bits (subnormals give
/// -1023, which no caller gets near).
#[inline]
pub fn floor_log2(x: f64) -> i64 {
    ((x.to_bits() >> 52) & 0x7ff) as i64 - 1023
}

/// `x.floor() as i64` without a libm call (x86-64 before SSE4.1 has no rounding
/// instruction); `x` finite and well within the i64 range, as texel coordinates are.
#[inline]
pub fn floor_i(x: f64) -> i64 {
    let t = x as i64;
    t - ((t as f64) > x) as i64
}

/// `x.ceil() as i64`, as [`floor_i`].
#[inline]
pub fn ceil_i(x: f64) -> i64 {
    let t = x as i64;
    t + ((t as f64) < x) as i64
}

/// `y.atan2(x)` to within 1e-14 radians, about twice as fast as libm's: the angle of
/// min/max(|x|, |y|) is reduced to within pi/32 of a multiple k pi/16, by atan(t) =
/// atan(c) + atan((t - c) / (1 + t c)) with c = tan(k pi / 16), where six terms of the
/// series suffice (the next is below 1e-14); octant and signs as atan2's. Zero and
/// non-finite arguments go to libm.
#[inline]
pub fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    /// tan(k pi / 16), k = 0..4.
    const TAN: [f64; 5] = [
        0.0,
        0.198_912_367_379_658_02,
        0.414_213_562_373_095_03,
        0.668_178_637_919_298_9,
        1.0,
    ];
    /// tan((2k + 1) pi / 32), the bounds between them.
    const BOUND: [f64; 4] = [
        0.098_491_403_357_164_25,
        0.303_346_683_607_342_4,
        0.534_511_135_950_791_6,
        0.820_678_790_828_660_3,
    ];
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = if ay > ax { (ax, ay) } else { (ay, ax) };
    if hi == 0.0 || !hi.is_finite() || !lo.is_finite() {
        return y.atan2(x);
    }
    let t = lo / hi;
    let k = BOUND.iter().filter(|&&b| t >= b).count();
    let c = TAN[k];
    let r = (t - c) / (1.0 + t * c);
    let r2 = r * r;
    let series = r
        * (1.0
            + r2 * (-1.0 / 3.0
                + r2 * (1.0 / 5.0 + r2 * (-1.0 / 7.0 + r2 * (1.0 / 9.0 + r2 * (-1.0 / 11.0))))));
    let mut a = k as f64 * (PI / 16.0) + series;
    if ay > ax {
        a = FRAC_PI_2 - a;
    }
    if x.is_sign_negative() {
        a = PI - a;
    }
    a.copysign(y)
}

/// A finite number, as shot files give one (refused while the file is parsed otherwise).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Deserialize)]
#[serde(try_from = "f64")]
pub struct Finite(pub f64);

impl TryFrom<f64> for Finite {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if v.is_finite() {
            Ok(Finite(v))
        } else {
            Err(format!("expected a finite number, got {v}"))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_of_known_matrices() {
        // diag(4, 1): eigenvector x; [[2, 1], [1, 2]]: eigenvalues 3 and 1 along (1, 1).
        assert_eq!(sym2_eigen(4.0, 0.0, 1.0), (4.0, 1.0, 1.0, 0.0));
        let (l1, l2, c, s) = sym2_eigen(2.0, 1.0, 2.0);
        assert!((l1 - 3.0).abs() < 1e-12 && (l2 - 1.0).abs() < 1e-12);
        assert!((c - s).abs() < 1e-12 && (c * c + s * s - 1.0).abs() < 1e-12);
        // A zero matrix still gives a unit vector.
        assert_eq!(sym2_eigen(0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0));
    }

    #[test]
    fn rounding_matches_libm() {
        for x in [-3.5, -3.0, -0.25, 0.0, 0.25, 2.0, 2.999, 1e9 + 0.5] {
            assert_eq!(floor_i(x), x.floor() as i64, "floor {x}");
            assert_eq!(ceil_i(x), x.ceil() as i64, "ceil {x}");
        }
        for x in [0.3, 1.0, 1.5, 2.0, 1023.9, 1e-300] {
            assert_eq!(floor_log2(x), x.log2().floor() as i64, "log2 {x}");
        }
    }

    #[test]
    fn fast_atan2_is_libms_to_within_1e_14() {
        let mut rng = crate::math::Rng(3);
        let mut worst = 0.0f64;
        for i in 0..400_000 {
            // Both signs, every octant, magnitudes far apart, and points near the reduction's
            // bounds and the diagonal.
            let (y, x) = match i % 4 {
                0 => (rng.next_f64() * 2.0 - 1.0, rng.next_f64() * 2.0 - 1.0),
                1 => ((rng.next_f64() - 0.5) * 1e-9, rng.next_f64() - 0.5),
                2 => {
                    let a = rng.next_f64() * std::f64::consts::TAU;
                    (a.sin() * 3e5, a.cos() * 3e5)
                }
                _ => {
                    let k = (i / 4) % 9;
                    let a = k as f64 * std::f64::consts::PI / 32.0 + (rng.next_f64() - 0.5) * 1e-9;
                    (a.sin(), -a.cos())
                }
            };
            worst = worst.max((fast_atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst <= 1e-14, "{worst:e}");
        for (y, x) in [
            (0.0, 0.0),
            (-0.0, 0.0),
            (0.0, -0.0),
            (-0.0, -0.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, -0.0),
            (1.0, f64::INFINITY),
            (f64::NAN, 1.0),
        ] {
            let (a, b) = (fast_atan2(y, x), y.atan2(x));
            assert!(
                a == b || (a.is_nan() && b.is_nan()),
                "atan2({y}, {x}): {a} vs {b}"
            );
            assert_eq!(
                a.is_sign_negative(),
                b.is_sign_negative(),
                "atan2({y}, {x})"
            );
        }
    }
}
