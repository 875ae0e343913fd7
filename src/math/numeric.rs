//! Small numerics for per-pixel paths: a 2x2 symmetric eigen-solver without trigonometry,
//! and floor, ceil and log2 without libm calls.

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
}
