//! [`TriMesh`]: an indexed triangle mesh in its own (object) space, as a model file gives it
//! with its node transforms applied, and the checks every mesh passes before it is used.

use glam::Vec3;

/// An indexed triangle mesh: positions in metres (+Y up), one unit normal per vertex, and
/// triangles as vertex indices (counter-clockwise seen from the front, as OBJ and glTF
/// write them).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    pub positions: Vec<Vec3>,
    /// One per position, unit length (smooth normals computed from the faces when the file
    /// has none).
    pub normals: Vec<Vec3>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriMesh {
    /// The axis-aligned bounds of the positions (`None` for a mesh without vertices).
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let first = *self.positions.first()?;
        Some(
            self.positions
                .iter()
                .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
        )
    }
}
