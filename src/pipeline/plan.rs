//! Planning: which cube faces a set of views can read, so that only those are built.
//!
//! Conservative by construction: every output pixel's centre and points four pixels away
//! (along the pixel's own Jacobian) are mapped to the cube, and the faces they land on are kept; a pixel whose
//! footprint is wide (a fisheye rim, a pixel that sees much of the world) keeps every face.

use std::collections::HashSet;

use glam::DVec2;

use crate::filter::{footprint_lod, Filter, FilterOptions, Footprint, SPHERE_RADIUS};
use crate::math::geom::{CubeFace, FaceSet};
use crate::projection::cube::face_uv_from_dir;
use crate::projection::View;
use crate::world::mip::level_sizes;

/// Offsets (in output pixels) probed around each pixel: an EWA lookup reads at most about
/// three pixels from the centre (the footprint, one texel of reconstruction at the coarser of
/// the two blended levels), so four is conservative.
const MARGIN: [(f64, f64); 9] = [
    (0.0, 0.0),
    (4.0, 0.0),
    (-4.0, 0.0),
    (0.0, 4.0),
    (0.0, -4.0),
    (4.0, 4.0),
    (-4.0, 4.0),
    (4.0, -4.0),
    (-4.0, -4.0),
];

/// The stride at which shots (and flat conversions) probe their frames: every 8th pixel, in
/// a few milliseconds, with margins widened to match.
pub const PLAN_STRIDE: usize = 8;

/// The faces that rendering `views` at `width x height` can read.
pub fn faces_read(views: &[View], width: usize, height: usize) -> FaceSet {
    faces_read_strided(views, width, height, 1)
}

/// Like [`faces_read`], probing every `stride`-th pixel (and the last row and column) with the
/// margin widened by the stride, so that long shots plan in a few milliseconds.
pub fn faces_read_strided(views: &[View], width: usize, height: usize, stride: usize) -> FaceSet {
    let probe = Probe {
        views,
        width,
        height,
        stride,
    };
    let widen = (stride.max(1) - 1) as f64;
    let mut faces = FaceSet::NONE;
    for fp in probe.footprints() {
        let reach = fp.dx.length().max(fp.dy.length());
        if !reach.is_finite() || reach * 2.0 > SPHERE_RADIUS {
            return FaceSet::ALL;
        }
        for (ox, oy) in MARGIN {
            // Push the probes out by the stride (f64::signum(0.0) is 1, so test).
            let push = |o: f64| {
                if o == 0.0 {
                    0.0
                } else {
                    o + widen * o.signum()
                }
            };
            let d = fp.dir + fp.dx * push(ox) + fp.dy * push(oy);
            if d.is_finite() && d != glam::DVec3::ZERO {
                faces.insert(CubeFace::of_dir(d));
            }
        }
    }
    faces
}

/// The frames a plan is for: their views and size, probed every `stride`-th pixel.
#[derive(Clone, Copy, Debug)]
pub struct Probe<'a> {
    pub views: &'a [View],
    pub width: usize,
    pub height: usize,
    pub stride: usize,
}

impl Probe<'_> {
    /// The footprints of the probed pixels: every `stride`-th pixel of every view, and the
    /// last row and column; pixels a view does not cover are left out.
    pub fn footprints(&self) -> impl Iterator<Item = Footprint> + '_ {
        let stride = self.stride.max(1);
        let (w, h) = (self.width, self.height);
        let (sx, sy) = (1.0 / w as f64, 1.0 / h as f64);
        let coords = move |k: usize| (0..k).step_by(stride).chain(std::iter::once(k - 1));
        self.views.iter().flat_map(move |view| {
            coords(h).flat_map(move |y| {
                coords(w).filter_map(move |x| {
                    let c = DVec2::new((x as f64 + 0.5) * sx, (y as f64 + 0.5) * sy);
                    Some(Footprint::of_pixel(&view.dir_jacobian(c)?, sx, sy))
                })
            })
        })
    }
}

/// The finest mip level that rendering the probed frames with `filter` reads from a cube of
/// face edge `n`: exact when every pixel is probed, one level finer (for safety) when every
/// `stride`-th is.
pub fn finest_level(probe: Probe, n: usize, filter: Filter, opts: &FilterOptions) -> usize {
    let margin = usize::from(probe.stride > 1);
    finest_level_of(probe.footprints(), n, filter, opts).saturating_sub(margin)
}

/// The finest mip level (rounded down) that `filter` reads for any of `footprints` from a
/// cube of face edge `n`; 0 when one of them cannot say (a degenerate footprint).
pub fn finest_level_of(
    footprints: impl Iterator<Item = Footprint>,
    n: usize,
    filter: Filter,
    opts: &FilterOptions,
) -> usize {
    let mut finest = f64::INFINITY;
    for fp in footprints {
        match footprint_lod(&fp, n, filter, opts) {
            Some(l) => finest = finest.min(l),
            None => return 0,
        }
    }
    if finest.is_finite() {
        finest.floor() as usize
    } else {
        0
    }
}

/// The footprints of every texel of a cube (or half-cube) output of face edge `size` turned by
/// `world_from_cube`, as [`crate::filter::render_cube_with`] renders them.
pub fn cube_footprints(
    size: usize,
    half: bool,
    world_from_cube: glam::DMat3,
) -> impl Iterator<Item = Footprint> {
    CubeFace::ALL.into_iter().flat_map(move |face| {
        let rows = crate::world::cubemap::face_dims(size, half, face).1;
        (0..rows).flat_map(move |y| {
            (0..size).map(move |x| {
                crate::filter::resample::cube_texel_footprint(face, x, y, size, world_from_cube)
            })
        })
    })
}

/// One tile of a prepared world: a face, a level of its file (0 the finest) and the tile's
/// column and row.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct TileKey {
    pub face: CubeFace,
    pub level: usize,
    pub x: usize,
    pub y: usize,
}

/// The tiles of a prepared world (see [`crate::io::prepared`]) that rendering can read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TilePlan {
    pub tiles: HashSet<TileKey>,
    /// Every level at or coarser than this is read whole (one tile per face at most).
    pub whole_from: usize,
    /// No finer level is read.
    pub first_level: usize,
}

impl TilePlan {
    pub fn keeps(&self, t: TileKey) -> bool {
        t.level >= self.first_level && (t.level >= self.whole_from || self.tiles.contains(&t))
    }
}

/// Plans the tiles of a prepared cube of face edge `n` (tiles of `tile` texels) that rendering
/// `views` with `filter` reads, probing every `stride`-th pixel. Conservative: around each
/// probed pixel, points `4 + stride` pixels away along its Jacobian bound what its neighbours'
/// footprints can reach; the box they span on each face, widened by two texels, is marked at
/// the pixel's two blended levels and the one finer.
pub fn tiles_read(
    probe: Probe,
    n: usize,
    tile: usize,
    filter: Filter,
    opts: &FilterOptions,
) -> TilePlan {
    let sizes = level_sizes(n);
    let whole_from = sizes
        .iter()
        .position(|&k| k <= tile)
        .unwrap_or(sizes.len() - 1);
    let mut plan = TilePlan {
        whole_from,
        first_level: finest_level(probe, n, filter, opts),
        ..Default::default()
    };
    let reach = 4.0 + probe.stride.max(1) as f64;
    for fp in probe.footprints() {
        let lod = footprint_lod(&fp, n, filter, opts).unwrap_or(0.0);
        let l0 = (lod.floor() as usize).min(sizes.len() - 1);
        let levels = l0.saturating_sub(1)..=(l0 + 1).min(sizes.len() - 1);
        // The box of probe points on each face they land on.
        let mut boxes: [Option<(f64, f64, f64, f64)>; 6] = [None; 6];
        for (ox, oy) in MARGIN {
            let (ox, oy) = (ox / 4.0 * reach, oy / 4.0 * reach);
            let d = fp.dir + fp.dx * ox + fp.dy * oy;
            if !d.is_finite() || d == glam::DVec3::ZERO {
                continue;
            }
            let p = face_uv_from_dir(d);
            let b = &mut boxes[p.face.index()];
            *b = Some(match *b {
                None => (p.uv.x, p.uv.y, p.uv.x, p.uv.y),
                Some((a, b0, c0, d0)) => (
                    a.min(p.uv.x),
                    b0.min(p.uv.y),
                    c0.max(p.uv.x),
                    d0.max(p.uv.y),
                ),
            });
        }
        for (face, b) in boxes.iter().enumerate() {
            let Some((u0, v0, u1, v1)) = *b else {
                continue;
            };
            for level in levels.clone() {
                if level >= whole_from {
                    continue;
                }
                let k = sizes[level] as f64;
                let span = |a: f64, b: f64| {
                    let lo = (a * k - 2.0).clamp(0.0, k - 1.0) as usize / tile;
                    let hi = (b * k + 2.0).clamp(0.0, k - 1.0) as usize / tile;
                    lo..=hi
                };
                for y in span(v0, v1) {
                    for x in span(u0, u1) {
                        plan.tiles.insert(TileKey {
                            face: CubeFace::from_index(face),
                            level,
                            x,
                            y,
                        });
                    }
                }
            }
        }
    }
    plan
}
