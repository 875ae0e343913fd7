//! Objects culled per tile of pixels: the directions a tile's samples can take lie in a
//! cone, and only objects whose bounding spheres meet it are tested there.

use glam::{DMat3, DVec2, DVec3};

use crate::projection::{Flat, RayView, View};
use crate::scene::{Instance, SurfaceHit};

/// Pixels per side of the tiles objects are culled by.
pub(super) const TILE: usize = 16;

/// Per tile of [`TILE`] x [`TILE`] pixels, the instances whose bounding spheres meet the cone
/// of directions the tile's samples can take (its pixels' filter discs).
pub(super) struct Tiles {
    pub(super) across: usize,
    pub(super) start: Vec<u32>,
    pub(super) ids: Vec<u32>,
}

/// Per tile, the cone (unit axis in the view's frame, half-angle) of the directions its
/// samples can take, or `None` where the lens shows nothing somewhere in it: the same for
/// every turn of the view, so made once per lens.
pub(super) struct TileCones {
    pub(super) flat: Flat,
    pub(super) across: usize,
    pub(super) cones: Vec<Option<(DVec3, f64)>>,
}

impl TileCones {
    pub(super) fn new(flat: Flat, width: usize, height: usize) -> TileCones {
        let rays = RayView::new(View::new(flat, DMat3::IDENTITY));
        let across = width.div_ceil(TILE);
        let down = height.div_ceil(TILE);
        let (sx, sy) = (1.0 / width as f64, 1.0 / height as f64);
        let mut cones = Vec::with_capacity(across * down);
        for ty in 0..down {
            for tx in 0..across {
                // The tile's samples reach one pixel beyond its pixels' centres.
                let (x0, x1) = (
                    (tx * TILE) as f64 - 0.5,
                    ((tx + 1) * TILE).min(width) as f64 + 0.5,
                );
                let (y0, y1) = (
                    (ty * TILE) as f64 - 0.5,
                    ((ty + 1) * TILE).min(height) as f64 + 0.5,
                );
                cones.push(tile_cone(|fx: f64, fy: f64| {
                    rays.dir_from_uv(DVec2::new(
                        (x0 + (x1 - x0) * fx) * sx,
                        (y0 + (y1 - y0) * fy) * sy,
                    ))
                }));
            }
        }
        TileCones {
            flat,
            across,
            cones,
        }
    }
}

impl Tiles {
    pub(super) fn new(
        cones: &TileCones,
        world_from_view: DMat3,
        eye: DVec3,
        inst: &[Instance],
    ) -> Tiles {
        let mut start = Vec::with_capacity(cones.cones.len() + 1);
        let mut ids = vec![];
        for cone in &cones.cones {
            start.push(ids.len() as u32);
            match cone {
                Some((axis, half)) => {
                    let axis = world_from_view * *axis;
                    ids.extend(
                        inst.iter()
                            .enumerate()
                            .filter(|(_, i)| cone_meets_sphere(axis, *half, eye, i))
                            .map(|(k, _)| k as u32),
                    )
                }
                None => ids.extend(0..inst.len() as u32),
            }
        }
        start.push(ids.len() as u32);
        Tiles {
            across: cones.across,
            start,
            ids,
        }
    }

    /// The instances pixel (x, y) can see.
    #[inline]
    pub(super) fn of(&self, x: usize, y: usize) -> &[u32] {
        let t = (y / TILE) * self.across + x / TILE;
        &self.ids[self.start[t] as usize..self.start[t + 1] as usize]
    }
}

/// A cone (unit axis, half-angle) holding the directions of a tile, from its centre and 16
/// points around its border, `at(fx, fy)` with fx, fy in [0, 1]; `None` when the lens shows
/// nothing at one of them (a circle's rim crosses the tile: no culling there). A distance
/// on the sphere from a point has no maximum short of the antipode, so over the tile it is
/// largest on the border; the margin covers the border's curvature between the points.
pub(super) fn tile_cone(at: impl Fn(f64, f64) -> Option<DVec3>) -> Option<(DVec3, f64)> {
    let axis = at(0.5, 0.5)?;
    let mut cos_min = 1.0f64;
    for k in 0..16 {
        let f = (k % 4) as f64 / 4.0;
        let (fx, fy) = match k / 4 {
            0 => (f, 0.0),
            1 => (1.0, f),
            2 => (1.0 - f, 1.0),
            _ => (0.0, 1.0 - f),
        };
        cos_min = cos_min.min(axis.dot(at(fx, fy)?));
    }
    Some((axis, cos_min.clamp(-1.0, 1.0).acos() * 1.05 + 1e-3))
}

/// Whether the cone (unit `axis`, `half`-angle) from `eye` meets the instance's bounding
/// sphere.
pub(super) fn cone_meets_sphere(axis: DVec3, half: f64, eye: DVec3, inst: &Instance) -> bool {
    let oc = inst.centre - eye;
    let dist = oc.length();
    if dist <= inst.radius * (1.0 + 1e-9) {
        return true;
    }
    let alpha = (inst.radius / dist).min(1.0).asin();
    let angle = (axis.dot(oc) / dist).clamp(-1.0, 1.0).acos();
    angle <= half + alpha + 1e-9
}

/// The nearest hit among `inst[ids]`.
#[inline]
pub(super) fn closest_of(
    inst: &[Instance],
    ids: &[u32],
    eye: DVec3,
    dir: DVec3,
) -> Option<SurfaceHit> {
    let mut best: Option<SurfaceHit> = None;
    for &i in ids {
        let t_max = best.map_or(f64::INFINITY, |h| h.t);
        if let Some(h) = inst[i as usize].intersect(eye, dir, t_max) {
            best = Some(h);
        }
    }
    best
}
