//! Numbers with a range, refused while the file is parsed (so RON reports the exact place).

use serde::Deserialize;

pub use crate::math::numeric::Finite;

/// A field of view in degrees, in (0, 360].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct FovDeg(pub f64);

impl TryFrom<f64> for FovDeg {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if v > 0.0 && v <= 360.0 {
            Ok(FovDeg(v))
        } else {
            Err(format!(
                "expected a field of view in (0, 360] degrees, got {v}"
            ))
        }
    }
}

/// A shutter angle in degrees, in [0, 360].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(try_from = "f64")]
pub struct ShutterDeg(pub f64);

impl TryFrom<f64> for ShutterDeg {
    type Error = String;
    fn try_from(v: f64) -> std::result::Result<Self, String> {
        if (0.0..=360.0).contains(&v) {
            Ok(ShutterDeg(v))
        } else {
            Err(format!(
                "expected a shutter angle in [0, 360] degrees, got {v}"
            ))
        }
    }
}
