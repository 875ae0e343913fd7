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

    /// Smooth vertex normals from the faces: at each vertex, the unit normals of the
    /// triangles around it weighted by the triangle's angle at that vertex, normalised.
    ///
    /// Angle weights (rather than area weights) make the result independent of how a polygon
    /// was cut into triangles: a box corner gets (±1, ±1, ±1)/√3 whichever diagonal split each
    /// quad. A vertex with no usable weight (it lies only in zero-area triangles, or its
    /// triangles cancel) takes the normal of a non-degenerate triangle around it, and one with
    /// none of those takes +Y, so every normal is a finite unit vector. Indices past the
    /// vertices are skipped ([`TriMesh::check`] reports them).
    pub fn smooth_normals(&self) -> Vec<Vec3> {
        let n = self.positions.len();
        let mut sum = vec![Vec3::ZERO; n];
        let mut fallback = vec![Vec3::ZERO; n];
        for tri in &self.triangles {
            let [a, b, c] = tri.map(|i| i as usize);
            if a >= n || b >= n || c >= n {
                continue;
            }
            let p = [self.positions[a], self.positions[b], self.positions[c]];
            let Some(face) = (p[1] - p[0]).cross(p[2] - p[0]).try_normalize() else {
                continue;
            };
            for (k, &v) in [a, b, c].iter().enumerate() {
                let e1 = p[(k + 1) % 3] - p[k];
                let e2 = p[(k + 2) % 3] - p[k];
                let angle = e1.angle_between(e2);
                if angle.is_finite() {
                    sum[v] += angle * face;
                }
                if fallback[v] == Vec3::ZERO {
                    fallback[v] = face;
                }
            }
        }
        sum.iter()
            .zip(&fallback)
            .map(|(s, f)| {
                s.try_normalize()
                    .or_else(|| f.try_normalize())
                    .unwrap_or(Vec3::Y)
            })
            .collect()
    }

    /// Gives every vertex a unit normal: normals that are missing (the list is shorter than
    /// the positions) or zero are replaced by [`TriMesh::smooth_normals`]; the others are kept
    /// as they are.
    pub fn complete_normals(&mut self) {
        let n = self.positions.len();
        self.normals.resize(n, Vec3::ZERO);
        if self.normals.iter().all(|m| *m != Vec3::ZERO) {
            return;
        }
        let smooth = self.smooth_normals();
        for (m, s) in self.normals.iter_mut().zip(smooth) {
            if *m == Vec3::ZERO {
                *m = s;
            }
        }
    }

    /// Checks what every mesh must be before it is used: at least one triangle, every index
    /// a vertex, every position finite, one finite unit normal per vertex. The error is the
    /// first fault in words, for the caller to put beside the name of the mesh's file.
    pub fn check(&self) -> Result<(), String> {
        let n = self.positions.len();
        if self.triangles.is_empty() {
            return Err("has no triangles".to_string());
        }
        if self.normals.len() != n {
            return Err(format!(
                "has {} normals for {n} vertices (one per vertex is needed)",
                self.normals.len()
            ));
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            if let Some(&i) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(format!(
                    "triangle {t} refers to vertex {i}, but there are only {n} vertices"
                ));
            }
        }
        if let Some((v, p)) = self
            .positions
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_finite())
        {
            return Err(format!("vertex {v} has a non-finite position {p}"));
        }
        let unit = |m: &Vec3| m.is_finite() && (m.length() - 1.0).abs() <= 1e-3;
        if let Some((v, m)) = self.normals.iter().enumerate().find(|(_, m)| !unit(m)) {
            return Err(format!(
                "vertex {v} has a normal {m} that is not a unit vector"
            ));
        }
        Ok(())
    }

    /// The number of edges not shared by exactly two triangles: 0 for a closed surface.
    /// Vertices at the same position are one (files split them where normals or texture
    /// coordinates change), and degenerate triangles' collapsed edges are left out.
    pub fn open_edges(&self) -> usize {
        use std::collections::HashMap;
        // Vertex -> first vertex at its exact position.
        let mut first: HashMap<[u32; 3], u32> = HashMap::new();
        let weld: Vec<u32> = self
            .positions
            .iter()
            .enumerate()
            .map(|(i, p)| {
                *first
                    .entry(p.to_array().map(f32::to_bits))
                    .or_insert(i as u32)
            })
            .collect();
        let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
        for tri in &self.triangles {
            let v = tri.map(|i| weld.get(i as usize).copied().unwrap_or(i));
            for k in 0..3 {
                let (a, b) = (v[k], v[(k + 1) % 3]);
                if a != b {
                    *edges.entry((a.min(b), a.max(b))).or_insert(0) += 1;
                }
            }
        }
        edges.values().filter(|&&n| n != 2).count()
    }
}
