//! A minimal forward-mode automatic-differentiation scalar.
//!
//! Every projection in [`crate::projection`] is written once, generic over [`Real`]. Evaluated
//! with `f64` it gives values; evaluated with [`Dual3`] (a value plus three partial
//! derivatives) it gives the exact analytic Jacobian of the same closed form, so the mapping and
//! its derivative can never drift apart. Tests check the Jacobians against finite differences.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The scalar operations a projection formula may use.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn cst(v: f64) -> Self;
    /// The plain value, used for branches (face selection, clamping) and comparisons.
    fn val(self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tan(self) -> Self;
    fn asin(self) -> Self;
    fn acos(self) -> Self;
    fn atan(self) -> Self;
    fn atan2(self, x: Self) -> Self;
    fn sqrt(self) -> Self;
    fn ln(self) -> Self;
    fn exp(self) -> Self;
    fn abs(self) -> Self {
        if self.val() < 0.0 {
            -self
        } else {
            self
        }
    }
    fn scale(self, k: f64) -> Self {
        self * Self::cst(k)
    }
}

impl Real for f64 {
    fn cst(v: f64) -> Self {
        v
    }
    fn val(self) -> f64 {
        self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tan(self) -> Self {
        f64::tan(self)
    }
    fn asin(self) -> Self {
        f64::asin(self.clamp(-1.0, 1.0))
    }
    fn acos(self) -> Self {
        f64::acos(self.clamp(-1.0, 1.0))
    }
    fn atan(self) -> Self {
        f64::atan(self)
    }
    fn atan2(self, x: Self) -> Self {
        f64::atan2(self, x)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self.max(0.0))
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn abs(self) -> Self {
        f64::abs(self)
    }
}

/// A value with its partial derivatives with respect to (up to) three inputs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dual3 {
    pub v: f64,
    pub d: [f64; 3],
}

impl Dual3 {
    /// The `i`-th input variable with value `v` (derivative 1 along itself).
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; 3];
        d[i] = 1.0;
        Dual3 { v, d }
    }

    fn chain(self, v: f64, dv: f64) -> Self {
        Dual3 {
            v,
            d: [self.d[0] * dv, self.d[1] * dv, self.d[2] * dv],
        }
    }
}

impl Add for Dual3 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        Dual3 {
            v: self.v + o.v,
            d: [self.d[0] + o.d[0], self.d[1] + o.d[1], self.d[2] + o.d[2]],
        }
    }
}

impl Sub for Dual3 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        Dual3 {
            v: self.v - o.v,
            d: [self.d[0] - o.d[0], self.d[1] - o.d[1], self.d[2] - o.d[2]],
        }
    }
}

impl Mul for Dual3 {
    type Output = Self;
    // The product rule: (ab)' = a'b + ab'.
    #[allow(clippy::suspicious_arithmetic_impl)]
    fn mul(self, o: Self) -> Self {
        let d = |i: usize| self.d[i] * o.v + self.v * o.d[i];
        Dual3 {
            v: self.v * o.v,
            d: [d(0), d(1), d(2)],
        }
    }
}

impl Div for Dual3 {
    type Output = Self;
    fn div(self, o: Self) -> Self {
        let inv = 1.0 / o.v;
        let q = self.v * inv;
        let d = |i: usize| (self.d[i] - q * o.d[i]) * inv;
        Dual3 {
            v: q,
            d: [d(0), d(1), d(2)],
        }
    }
}

impl Neg for Dual3 {
    type Output = Self;
    fn neg(self) -> Self {
        Dual3 {
            v: -self.v,
            d: [-self.d[0], -self.d[1], -self.d[2]],
        }
    }
}

impl Real for Dual3 {
    fn cst(v: f64) -> Self {
        Dual3 { v, d: [0.0; 3] }
    }
    fn val(self) -> f64 {
        self.v
    }
    fn sin(self) -> Self {
        self.chain(self.v.sin(), self.v.cos())
    }
    fn cos(self) -> Self {
        self.chain(self.v.cos(), -self.v.sin())
    }
    fn tan(self) -> Self {
        let t = self.v.tan();
        self.chain(t, 1.0 + t * t)
    }
    fn asin(self) -> Self {
        let x = self.v.clamp(-1.0, 1.0);
        self.chain(x.asin(), 1.0 / (1.0 - x * x).sqrt())
    }
    fn acos(self) -> Self {
        let x = self.v.clamp(-1.0, 1.0);
        self.chain(x.acos(), -1.0 / (1.0 - x * x).sqrt())
    }
    fn atan(self) -> Self {
        self.chain(self.v.atan(), 1.0 / (1.0 + self.v * self.v))
    }
    fn atan2(self, x: Self) -> Self {
        let r2 = self.v * self.v + x.v * x.v;
        let v = self.v.atan2(x.v);
        if r2 == 0.0 {
            return Dual3::cst(v);
        }
        let d = |i: usize| (x.v * self.d[i] - self.v * x.d[i]) / r2;
        Dual3 {
            v,
            d: [d(0), d(1), d(2)],
        }
    }
    fn sqrt(self) -> Self {
        let s = self.v.max(0.0).sqrt();
        if s == 0.0 {
            return Dual3::cst(0.0);
        }
        self.chain(s, 0.5 / s)
    }
    fn ln(self) -> Self {
        self.chain(self.v.ln(), 1.0 / self.v)
    }
    fn exp(self) -> Self {
        let e = self.v.exp();
        self.chain(e, e)
    }
}

/// A small 3-vector over any [`Real`], for writing projection formulas once.
#[derive(Clone, Copy, Debug)]
pub struct V3<T> {
    pub x: T,
    pub y: T,
    pub z: T,
}

impl<T: Real> V3<T> {
    pub fn new(x: T, y: T, z: T) -> Self {
        V3 { x, y, z }
    }
    pub fn from_dvec(v: glam::DVec3) -> Self {
        V3::new(T::cst(v.x), T::cst(v.y), T::cst(v.z))
    }
    pub fn dot(self, o: V3<T>) -> T {
        self.x * o.x + self.y * o.y + self.z * o.z
    }
    pub fn length(self) -> T {
        self.dot(self).sqrt()
    }
    pub fn scale(self, k: T) -> Self {
        V3::new(self.x * k, self.y * k, self.z * k)
    }
    pub fn normalize(self) -> Self {
        let l = self.length();
        V3::new(self.x / l, self.y / l, self.z / l)
    }
    pub fn plus(self, o: V3<T>) -> Self {
        V3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
    /// `m * self` for a rotation matrix of plain values.
    pub fn rotate(self, m: &glam::DMat3) -> Self {
        let c = |r: usize| {
            let row = m.row(r);
            self.x.scale(row.x) + self.y.scale(row.y) + self.z.scale(row.z)
        };
        V3::new(c(0), c(1), c(2))
    }
    pub fn val(self) -> glam::DVec3 {
        glam::DVec3::new(self.x.val(), self.y.val(), self.z.val())
    }
}
