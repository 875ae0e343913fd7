//! Axes, cube faces and orientations: the conventions every other module relies on.
//!
//! World space is right-handed with +Y up. A camera with identity orientation looks along -Z with
//! +X to its right and +Y up. Orientations are `world_from_camera` rotations built from yaw
//! (about +Y; positive turns the view from -Z towards -X, i.e. to the left), pitch (about the
//! camera's +X; positive looks up) and roll (about the view axis; positive turns the camera's
//! +X towards +Y, so the picture turns clockwise). Angles are radians here.

use glam::{DMat3, DQuat, DVec2, DVec3};

use crate::math::dual::{Real, V3};

/// One face of a cube projection, named by the axis it looks down.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum CubeFace {
    PosX = 0,
    NegX = 1,
    PosY = 2,
    NegY = 3,
    PosZ = 4,
    NegZ = 5,
}

impl CubeFace {
    /// All faces in the canonical order +X, -X, +Y, -Y, +Z, -Z.
    pub const ALL: [CubeFace; 6] = [
        CubeFace::PosX,
        CubeFace::NegX,
        CubeFace::PosY,
        CubeFace::NegY,
        CubeFace::PosZ,
        CubeFace::NegZ,
    ];

    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> CubeFace {
        Self::ALL[i]
    }

    /// File-name suffix: `px`, `nx`, `py`, `ny`, `pz`, `nz`.
    pub fn suffix(self) -> &'static str {
        ["px", "nx", "py", "ny", "pz", "nz"][self.index()]
    }

    /// The outward axis the face looks down.
    pub fn normal(self) -> DVec3 {
        match self {
            CubeFace::PosX => DVec3::X,
            CubeFace::NegX => DVec3::NEG_X,
            CubeFace::PosY => DVec3::Y,
            CubeFace::NegY => DVec3::NEG_Y,
            CubeFace::PosZ => DVec3::Z,
            CubeFace::NegZ => DVec3::NEG_Z,
        }
    }

    /// World direction of increasing image column (the face image's "right").
    pub fn right(self) -> DVec3 {
        match self {
            CubeFace::PosX => DVec3::Z,
            CubeFace::NegX => DVec3::NEG_Z,
            CubeFace::PosY | CubeFace::NegY | CubeFace::NegZ => DVec3::X,
            CubeFace::PosZ => DVec3::NEG_X,
        }
    }

    /// World direction of increasing image row (the face image's "down").
    pub fn down(self) -> DVec3 {
        match self {
            CubeFace::PosY => DVec3::NEG_Z,
            CubeFace::NegY => DVec3::Z,
            _ => DVec3::NEG_Y,
        }
    }

    /// `v`'s components along the face's normal, right and down: the dot products with them,
    /// which are signed axes, so each is a signed component of `v` (`tests` checks them
    /// against the dot products).
    #[inline]
    pub fn components(self, v: DVec3) -> (f64, f64, f64) {
        self.components_of([v])[0]
    }

    /// [`CubeFace::components`] of several vectors, choosing the face's axes once.
    #[inline]
    pub fn components_of<const N: usize>(self, vs: [DVec3; N]) -> [(f64, f64, f64); N] {
        match self {
            CubeFace::PosX => vs.map(|v| (v.x, v.z, -v.y)),
            CubeFace::NegX => vs.map(|v| (-v.x, -v.z, -v.y)),
            CubeFace::PosY => vs.map(|v| (v.y, v.x, -v.z)),
            CubeFace::NegY => vs.map(|v| (-v.y, v.x, v.z)),
            CubeFace::PosZ => vs.map(|v| (v.z, -v.x, -v.y)),
            CubeFace::NegZ => vs.map(|v| (-v.z, v.x, -v.y)),
        }
    }

    /// Unnormalised direction through face coordinates `a, b` in [-1, 1] (a right, b down).
    pub fn dir_from_ab<T: Real>(self, a: T, b: T) -> V3<T> {
        let (n, r, d) = (self.normal(), self.right(), self.down());
        let c = |n: f64, r: f64, d: f64| T::cst(n) + a.scale(r) + b.scale(d);
        V3::new(c(n.x, r.x, d.x), c(n.y, r.y, d.y), c(n.z, r.z, d.z))
    }

    /// The face a direction lands on: the axis of largest magnitude; ties go to X, then Y.
    pub fn of_dir(d: DVec3) -> CubeFace {
        let a = d.abs();
        if a.x >= a.y && a.x >= a.z {
            if d.x.is_sign_negative() {
                CubeFace::NegX
            } else {
                CubeFace::PosX
            }
        } else if a.y >= a.z {
            if d.y.is_sign_negative() {
                CubeFace::NegY
            } else {
                CubeFace::PosY
            }
        } else if d.z.is_sign_negative() {
            CubeFace::NegZ
        } else {
            CubeFace::PosZ
        }
    }

    /// Face coordinates `(a, b)` of a direction on this face's plane (gnomonic projection).
    /// Meaningful when the direction points into the face's half-space.
    pub fn ab_from_dir<T: Real>(self, d: V3<T>) -> (T, T) {
        let (n, r, dn) = (self.normal(), self.right(), self.down());
        let dot = |w: DVec3| d.x.scale(w.x) + d.y.scale(w.y) + d.z.scale(w.z);
        let m = dot(n);
        (dot(r) / m, dot(dn) / m)
    }
}

/// A set of cube faces: the faces a render can read (planning's answer), or the faces a
/// pyramid holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize)]
pub struct FaceSet(u8);

impl FaceSet {
    pub const ALL: FaceSet = FaceSet(0b11_1111);
    pub const NONE: FaceSet = FaceSet(0);

    pub fn contains(self, f: CubeFace) -> bool {
        self.0 & (1 << f.index()) != 0
    }

    pub fn insert(&mut self, f: CubeFace) {
        self.0 |= 1 << f.index();
    }

    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The faces in the set, in canonical order.
    pub fn iter(self) -> impl Iterator<Item = CubeFace> {
        CubeFace::ALL.into_iter().filter(move |f| self.contains(*f))
    }
}

impl FromIterator<CubeFace> for FaceSet {
    fn from_iter<I: IntoIterator<Item = CubeFace>>(iter: I) -> Self {
        let mut s = FaceSet::NONE;
        for f in iter {
            s.insert(f);
        }
        s
    }
}

/// A point on a cube face: `uv` in [0, 1]^2, u to the right, v down; texel (i, j) of an
/// N x N face has its centre at ((i + 0.5) / N, (j + 0.5) / N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceUv {
    pub face: CubeFace,
    pub uv: DVec2,
}

/// `world_from_camera` for yaw, pitch, roll in radians (see the module docs for signs).
pub fn world_from_camera_ypr(yaw: f64, pitch: f64, roll: f64) -> DQuat {
    DQuat::from_rotation_y(yaw) * DQuat::from_rotation_x(pitch) * DQuat::from_rotation_z(roll)
}

/// Yaw and pitch that make a camera at `eye` look at `target` (radians); `None` when they
/// coincide.
pub fn yaw_pitch_towards(eye: DVec3, target: DVec3) -> Option<(f64, f64)> {
    let f = (target - eye).try_normalize()?;
    let yaw = (-f.x).atan2(-f.z);
    let pitch = f.y.clamp(-1.0, 1.0).asin();
    Some((yaw, pitch))
}

/// Matrix form of a rotation, for the projection code.
pub fn mat(q: DQuat) -> DMat3 {
    DMat3::from_quat(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A face's components of a vector are its dot products with the face's normal, right
    /// and down, on every face and on vectors of every sign and size.
    #[test]
    fn components_are_the_dot_products_with_the_face_axes() {
        let mut rng = crate::math::Rng(29);
        for _ in 0..10_000 {
            let v = DVec3::new(rng.normal(), rng.normal(), rng.normal()) * rng.log_range(1e-6, 1e6);
            for f in CubeFace::ALL {
                let (m, r, d) = f.components(v);
                assert_eq!(
                    (m, r, d),
                    (v.dot(f.normal()), v.dot(f.right()), v.dot(f.down())),
                    "{f:?} {v}"
                );
            }
        }
    }

    /// The conventions table of docs/conventions.md, as a test: each face's right and down axes.
    #[test]
    fn face_axes_match_the_readme_table() {
        let table = [
            (CubeFace::PosX, DVec3::Z, DVec3::NEG_Y),
            (CubeFace::NegX, DVec3::NEG_Z, DVec3::NEG_Y),
            (CubeFace::PosY, DVec3::X, DVec3::NEG_Z),
            (CubeFace::NegY, DVec3::X, DVec3::Z),
            (CubeFace::PosZ, DVec3::NEG_X, DVec3::NEG_Y),
            (CubeFace::NegZ, DVec3::X, DVec3::NEG_Y),
        ];
        for (face, right, down) in table {
            assert_eq!(face.right(), right, "{face:?} right");
            assert_eq!(face.down(), down, "{face:?} down");
            // Seen from the cube centre each face is an ordinary (unmirrored) view.
            assert_eq!(right.cross(down), face.normal(), "{face:?} handedness");
        }
    }

    #[test]
    fn face_sets_hold_what_was_put_in() {
        let mut s = FaceSet::NONE;
        assert!(s.is_empty());
        s.insert(CubeFace::NegY);
        s.insert(CubeFace::PosX);
        s.insert(CubeFace::NegY);
        assert_eq!(s.len(), 2);
        assert_eq!(
            s.iter().collect::<Vec<_>>(),
            [CubeFace::PosX, CubeFace::NegY]
        );
        assert!(!s.contains(CubeFace::PosZ));
        assert_eq!(CubeFace::ALL.into_iter().collect::<FaceSet>(), FaceSet::ALL);
    }

    #[test]
    fn yaw_pitch_roll_signs() {
        let fwd = DVec3::NEG_Z;
        let left = world_from_camera_ypr(std::f64::consts::FRAC_PI_2, 0.0, 0.0) * fwd;
        assert!((left - DVec3::NEG_X).length() < 1e-12);
        let up = world_from_camera_ypr(0.0, std::f64::consts::FRAC_PI_2, 0.0) * fwd;
        assert!((up - DVec3::Y).length() < 1e-12);
        let right_up = world_from_camera_ypr(0.0, 0.0, std::f64::consts::FRAC_PI_2) * DVec3::X;
        assert!((right_up - DVec3::Y).length() < 1e-12);
        let (y, p) = yaw_pitch_towards(DVec3::ZERO, DVec3::new(-1.0, 0.0, 0.0)).unwrap();
        assert!((y - std::f64::consts::FRAC_PI_2).abs() < 1e-12 && p.abs() < 1e-12);
    }
}
