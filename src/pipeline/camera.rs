//! Camera paths: positions by Catmull-Rom, rotations by slerp or squad, evaluated at any
//! (fractional) frame time so a shutter can sample inside a frame.
//!
//! Keys may be unevenly spaced in time: the Catmull-Rom tangents are divided by the time
//! between the neighbouring keys, so speed is continuous through a key. Rotation keys are
//! quaternions; between two keys a rotation takes the shorter way, so keys must be less than
//! 180 degrees apart (the shot file refuses keys whose written angles turn further; a full pan
//! needs at least four keys).

use glam::{DQuat, DVec3};

/// A camera keyframe, validated and in radians.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Keyframe {
    pub frame: f64,
    pub position: DVec3,
    pub world_from_camera: DQuat,
    /// Degrees.
    pub fov: Option<f64>,
}

/// How rotations are interpolated between keys.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RotationInterp {
    /// Spherical linear interpolation between neighbouring keys.
    Slerp,
    /// Spherical cubic (Shoemake's squad): smooth through the keys.
    #[default]
    Squad,
}

/// A camera pose at one time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub position: DVec3,
    pub world_from_camera: DQuat,
    /// Degrees, if any key sets a field of view.
    pub fov: Option<f64>,
}

/// An evaluable camera path.
#[derive(Clone, Debug)]
pub struct CameraPath {
    keys: Vec<Keyframe>,
    rotation: RotationInterp,
}

impl CameraPath {
    /// `keys` must be non-empty with increasing frames (as [`crate::io::shot::Shot`]
    /// guarantees).
    pub fn new(mut keys: Vec<Keyframe>, rotation: RotationInterp) -> CameraPath {
        assert!(!keys.is_empty(), "a camera path needs a key");
        // Put consecutive quaternions in the same hemisphere so interpolation takes the short
        // way.
        for i in 1..keys.len() {
            if keys[i].world_from_camera.dot(keys[i - 1].world_from_camera) < 0.0 {
                keys[i].world_from_camera = -keys[i].world_from_camera;
            }
        }
        CameraPath { keys, rotation }
    }

    /// The pose at frame time `t`; before the first key or after the last the path holds.
    pub fn pose(&self, t: f64) -> Pose {
        let k = &self.keys;
        let n = k.len();
        if n == 1 || t <= k[0].frame {
            return pose_of(&k[0], self.fov_at(t));
        }
        if t >= k[n - 1].frame {
            return pose_of(&k[n - 1], self.fov_at(t));
        }
        let i = k.partition_point(|key| key.frame <= t) - 1;
        let (t0, t1) = (k[i].frame, k[i + 1].frame);
        let s = (t - t0) / (t1 - t0);
        let position = hermite(
            k[i].position,
            k[i + 1].position,
            self.tangent(i) * (t1 - t0),
            self.tangent(i + 1) * (t1 - t0),
            s,
        );
        let (q0, q1) = (k[i].world_from_camera, k[i + 1].world_from_camera);
        let rot = match self.rotation {
            RotationInterp::Slerp => q0.slerp(q1, s),
            RotationInterp::Squad => {
                let (a0, a1) = (self.squad_control(i), self.squad_control(i + 1));
                q0.slerp(q1, s).slerp(a0.slerp(a1, s), 2.0 * s * (1.0 - s))
            }
        };
        Pose {
            position,
            world_from_camera: rot.normalize(),
            fov: self.fov_at(t),
        }
    }

    /// Catmull-Rom velocity at key `i` (per frame).
    fn tangent(&self, i: usize) -> DVec3 {
        let k = &self.keys;
        let (a, b) = (i.saturating_sub(1), (i + 1).min(k.len() - 1));
        if a == b {
            return DVec3::ZERO;
        }
        (k[b].position - k[a].position) / (k[b].frame - k[a].frame)
    }

    /// Squad's inner control quaternion at key `i`.
    fn squad_control(&self, i: usize) -> DQuat {
        let k = &self.keys;
        if i == 0 || i + 1 >= k.len() {
            return k[i].world_from_camera;
        }
        let q = k[i].world_from_camera;
        let inv = q.inverse();
        let l1 = quat_log(inv * k[i + 1].world_from_camera);
        let l0 = quat_log(inv * k[i - 1].world_from_camera);
        (q * quat_exp(-(l0 + l1) / 4.0)).normalize()
    }

    /// Field of view at `t`: linear between the keys that set one.
    fn fov_at(&self, t: f64) -> Option<f64> {
        let with: Vec<(f64, f64)> = self
            .keys
            .iter()
            .filter_map(|k| k.fov.map(|f| (k.frame, f)))
            .collect();
        let (first, last) = (with.first()?, with.last()?);
        if t <= first.0 {
            return Some(first.1);
        }
        if t >= last.0 {
            return Some(last.1);
        }
        let i = with.partition_point(|&(f, _)| f <= t) - 1;
        let s = (t - with[i].0) / (with[i + 1].0 - with[i].0);
        Some(with[i].1 + (with[i + 1].1 - with[i].1) * s)
    }
}

fn pose_of(k: &Keyframe, fov: Option<f64>) -> Pose {
    Pose {
        position: k.position,
        world_from_camera: k.world_from_camera,
        fov,
    }
}

/// Cubic Hermite interpolation on [0, 1].
fn hermite(p0: DVec3, p1: DVec3, m0: DVec3, m1: DVec3, s: f64) -> DVec3 {
    let s2 = s * s;
    let s3 = s2 * s;
    p0 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m0 * (s3 - 2.0 * s2 + s)
        + p1 * (-2.0 * s3 + 3.0 * s2)
        + m1 * (s3 - s2)
}

/// Logarithm of a unit quaternion, as a pure-vector 3-vector (half the rotation vector).
fn quat_log(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v;
    }
    v * (s.atan2(q.w) / s)
}

fn quat_exp(v: DVec3) -> DQuat {
    let a = v.length();
    if a < 1e-12 {
        return DQuat::from_xyzw(v.x, v.y, v.z, 1.0).normalize();
    }
    let s = a.sin() / a;
    DQuat::from_xyzw(v.x * s, v.y * s, v.z * s, a.cos())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::geom::world_from_camera_ypr;

    fn key(frame: f64, x: f64, yaw_deg: f64) -> Keyframe {
        Keyframe {
            frame,
            position: DVec3::new(x, 0.0, 0.0),
            world_from_camera: world_from_camera_ypr(yaw_deg.to_radians(), 0.0, 0.0),
            fov: None,
        }
    }

    #[test]
    fn passes_through_keys_and_holds_outside() {
        for interp in [RotationInterp::Slerp, RotationInterp::Squad] {
            let p = CameraPath::new(
                vec![
                    key(1.0, 0.0, 0.0),
                    key(11.0, 5.0, 90.0),
                    key(21.0, 7.0, 170.0),
                ],
                interp,
            );
            for (t, x, yaw) in [
                (1.0, 0.0, 0.0),
                (11.0, 5.0, 90.0),
                (21.0, 7.0, 170.0),
                (-5.0, 0.0, 0.0),
                (40.0, 7.0, 170.0),
            ] {
                let pose = p.pose(t);
                assert!((pose.position.x - x).abs() < 1e-9, "{interp:?} t={t}");
                let want = world_from_camera_ypr(f64::to_radians(yaw), 0.0, 0.0);
                assert!(
                    pose.world_from_camera.dot(want).abs() > 1.0 - 1e-9,
                    "{interp:?} t={t}"
                );
            }
        }
    }

    #[test]
    fn evenly_keyed_pan_turns_at_constant_rate() {
        // Squad through evenly spaced keys about one axis is a uniform rotation.
        let keys: Vec<_> = (0..5)
            .map(|i| key(i as f64 * 10.0, 0.0, i as f64 * 60.0))
            .collect();
        let p = CameraPath::new(keys, RotationInterp::Squad);
        for t in [3.0, 17.5, 26.0, 38.0] {
            let want = world_from_camera_ypr((t * 6.0f64).to_radians(), 0.0, 0.0);
            let got = p.pose(t).world_from_camera;
            assert!(got.dot(want).abs() > 1.0 - 1e-9, "t={t}");
        }
    }

    #[test]
    fn catmull_rom_reproduces_straight_uniform_motion() {
        let keys: Vec<_> = (0..4)
            .map(|i| key(i as f64 * 4.0, i as f64 * 2.0, 0.0))
            .collect();
        let p = CameraPath::new(keys, RotationInterp::Slerp);
        for t in [1.0, 5.5, 9.9] {
            assert!((p.pose(t).position.x - t * 0.5).abs() < 1e-9);
        }
    }
}
