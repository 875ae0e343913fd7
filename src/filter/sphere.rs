//! Whole-sphere filtering: a footprint wider than [`SPHERE_RADIUS`] (a pixel that sees a large
//! part of the world) is no plane ellipse at all, so it is filtered over the sphere at a
//! coarse level, each texel weighted by its solid angle and by the kernel of its angular
//! offset from the footprint's centre.

use glam::{DVec2, DVec3, Vec3};

use super::axes::Axes;
use super::kernel::weight;
use super::texels::{Level, Pyramid};
use super::Footprint;
use crate::math::geom::{CubeFace, FaceUv};
use crate::projection::cube::dir_from_face_uv;
use crate::world::mip::plane_solid_angle;
use crate::world::{BelowHorizon, Lookup};

/// Beyond this angular semi-axis (radians) a footprint is filtered over the whole sphere.
pub const SPHERE_RADIUS: f64 = 0.35;

/// Largest face edge of the levels used for whole-sphere footprints.
const SPHERE_MAX_EDGE: usize = 16;

/// A texel of a coarse level, for whole-sphere filtering.
#[derive(Clone, Copy, Debug)]
struct SphereTexel {
    dir: DVec3,
    omega: f64,
    face: CubeFace,
    x: usize,
    y: usize,
}

/// The texels of every level small enough for whole-sphere filtering: directions and solid
/// angles, computed once per pyramid.
pub(crate) struct SphereTables {
    levels: Vec<(usize, Vec<SphereTexel>, Vec<TexelBlock>)>,
}

/// A run of a level's texels (a square block of a face) and a cone holding their directions,
/// so that a footprint skips the blocks it cannot reach.
#[derive(Clone, Copy, Debug)]
struct TexelBlock {
    start: u32,
    end: u32,
    axis: DVec3,
    /// The cone's half-angle (radians), to the texels' centres, and its cosine and sine.
    half: f64,
    cos_half: f64,
    sin_half: f64,
}

/// Texels per side of a [`TexelBlock`].
const BLOCK: usize = 4;

impl SphereTables {
    pub fn new(mip: &Pyramid) -> SphereTables {
        SphereTables {
            levels: mip
                .levels
                .iter()
                .enumerate()
                .filter(|(_, l)| l.size <= SPHERE_MAX_EDGE)
                .map(|(k, l)| {
                    let (texels, blocks) = sphere_texels(l);
                    (k, texels, blocks)
                })
                .collect(),
        }
    }

    /// The footprint `fp` of angular axes `ax` filtered over the sphere (an infinite
    /// footprint reads the world's mean).
    pub fn sample(&self, mip: &Pyramid, fp: &Footprint, ax: Axes) -> Vec3 {
        // The level whose texels are about as wide as the minor semi-axis, among the small ones.
        let want = (std::f64::consts::FRAC_PI_2 / ax.minor.max(1e-9)).ceil() as usize;
        let (k, texels, blocks) = self
            .levels
            .iter()
            .find(|(k, _, _)| mip.levels[*k].size <= want.max(1))
            .or(self.levels.last())
            .expect("a pyramid always reaches 1x1 faces");
        let level = &mip.levels[*k];
        let texel_angle = std::f64::consts::FRAC_PI_2 / level.size as f64;
        if !ax.major.is_finite() {
            let (mut sum, mut wsum) = (Vec3::ZERO, 0.0);
            for t in texels {
                sum += level.get(t.face, t.x, t.y) * t.omega as f32;
                wsum += t.omega;
            }
            return sum / wsum as f32;
        }
        let (ea, eb) = fp.dir.any_orthonormal_pair();
        let e1 = ea * ax.c + eb * ax.s;
        let e2 = eb * ax.c - ea * ax.s;
        let m2 = ax.major * ax.major + texel_angle * texel_angle;
        let n2 = ax.minor * ax.minor + texel_angle * texel_angle;
        let (inv_m2, inv_n2) = (1.0 / m2, 1.0 / n2);
        // A texel further than the major semi-axis from the centre lies outside the ellipse
        // (its offset's quadratic form is at least angle^2 / m2): skip its block when the whole
        // block is that far, and it before any trigonometry.
        let reach = m2.sqrt();
        let cos_reach = if reach < std::f64::consts::PI {
            reach.cos()
        } else {
            -2.0
        };
        let (cos_r, sin_r) = (reach.cos(), reach.sin());
        let (mut sum, mut wsum) = (Vec3::ZERO, 0.0f64);
        for b in blocks {
            // cos(reach + half), by the angle sum.
            if reach + b.half < std::f64::consts::PI
                && fp.dir.dot(b.axis) < cos_r * b.cos_half - sin_r * b.sin_half
            {
                continue;
            }
            for t in &texels[b.start as usize..b.end as usize] {
                // Azimuthal-equidistant offset of the texel from the footprint's centre.
                let cosang = fp.dir.dot(t.dir).clamp(-1.0, 1.0);
                if cosang < cos_reach {
                    continue;
                }
                let tangent = t.dir - fp.dir * cosang;
                // The offset is the tangent lengthened by angle / sin(angle) >= 1: where the
                // tangent alone is outside the ellipse, so is the offset (most texels of a
                // long, thin footprint's reach), and no arc cosine is needed.
                let r2_tangent =
                    tangent.dot(e1).powi(2) * inv_m2 + tangent.dot(e2).powi(2) * inv_n2;
                if r2_tangent >= 1.0 {
                    continue;
                }
                let sinang = tangent.length();
                let stretch = if sinang > 1e-12 {
                    cosang.acos() / sinang
                } else {
                    1.0
                };
                let r2 = r2_tangent * stretch * stretch;
                if r2 < 1.0 {
                    let w = weight(r2 as f32) as f64 * t.omega;
                    sum += level.get(t.face, t.x, t.y) * w as f32;
                    wsum += w;
                }
            }
        }
        if wsum > 0.0 {
            sum / wsum as f32
        } else {
            // No stored texel under the footprint: it lies below a half-cube's horizon (the
            // policy is `Extend`, or the sampler would have answered), where the -Y face has no
            // rows; read at the horizon point the policy maps the centre to.
            match level.locate(fp.dir, BelowHorizon::Extend) {
                Lookup::At(p) => level.nearest(p),
                Lookup::Constant(c) => c,
                Lookup::Refused => Vec3::ZERO,
            }
        }
    }
}

/// Directions and solid angles of every stored texel of a level, block by block, and the
/// blocks.
fn sphere_texels(level: &Level) -> (Vec<SphereTexel>, Vec<TexelBlock>) {
    let n = level.size;
    let corner = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let (mut out, mut blocks) = (vec![], vec![]);
    for face in CubeFace::ALL {
        let width = if level.rows(face) > 0 { n } else { 0 };
        for by in (0..level.rows(face)).step_by(BLOCK) {
            for bx in (0..width).step_by(BLOCK) {
                let start = out.len();
                for y in by..(by + BLOCK).min(level.rows(face)) {
                    for x in bx..(bx + BLOCK).min(width) {
                        // A half-cube's straddling row only counts above the horizon.
                        let y1 = if level.half && face != CubeFace::PosY {
                            (corner(y + 1)).min(0.0)
                        } else {
                            corner(y + 1)
                        };
                        let omega = plane_solid_angle(
                            corner(x),
                            corner(y),
                            corner(x + 1),
                            y1.max(corner(y)),
                        );
                        let uv =
                            DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                        out.push(SphereTexel {
                            dir: dir_from_face_uv(FaceUv { face, uv }),
                            omega,
                            face,
                            x,
                            y,
                        });
                    }
                }
                let run = &out[start..];
                let axis = run.iter().map(|t| t.dir).sum::<DVec3>().normalize_or_zero();
                let half = run
                    .iter()
                    .map(|t| axis.dot(t.dir).clamp(-1.0, 1.0).acos())
                    .fold(0.0, f64::max);
                // Rounding of the directions aside, nothing of the block is further.
                let half = half + 1e-9;
                blocks.push(TexelBlock {
                    start: start as u32,
                    end: out.len() as u32,
                    axis,
                    half,
                    cos_half: half.cos(),
                    sin_half: half.sin(),
                });
            }
        }
    }
    (out, blocks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{CubeMap, MipCube};

    /// Whole-sphere filtering, with its block and texel rejections, equals the plain sum over
    /// every texel of the level it reads (the azimuthal-equidistant offset by its arc cosine,
    /// nothing skipped), for round and thin footprints up to 16:1 in every direction,
    /// centred anywhere (cube edges and corners among them).
    #[test]
    fn culled_sum_is_the_sum_over_every_texel() {
        let n = 64;
        let mut rng = crate::math::Rng(5);
        let mut cube = CubeMap::new(n, false);
        for f in cube.faces.iter_mut() {
            for y in 0..n {
                for x in 0..n {
                    let v = rng.next_f64() as f32;
                    f.set(x, y, Vec3::new(v, 1.0 - v, 0.25 + v * v));
                }
            }
        }
        let mip = Pyramid::from_mip(MipCube::build(cube));
        let tables = SphereTables::new(&mip);
        let mut dirs: Vec<DVec3> = vec![DVec3::X, DVec3::new(1.0, 1.0, 1.0).normalize()];
        dirs.extend([DVec3::new(1.0, 1.0, 0.0).normalize(), DVec3::NEG_Y]);
        for _ in 0..40 {
            let d = DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * 2.0 - 1.0;
            dirs.push(d.normalize());
        }
        for (i, &dir) in dirs.iter().enumerate() {
            let theta = rng.next_f64() * std::f64::consts::TAU;
            let major = 0.36 + 1.6 * rng.next_f64();
            let aniso = [1.0, 3.0, 16.0][i % 3];
            let ax = Axes {
                c: theta.cos(),
                s: theta.sin(),
                major,
                minor: major / aniso,
            };
            let fp = Footprint {
                dir,
                dx: DVec3::ZERO,
                dy: DVec3::ZERO,
            };
            let got = tables.sample(&mip, &fp, ax);
            // The same level, every texel, the offset's quadratic form straight from its angle.
            let want = (std::f64::consts::FRAC_PI_2 / ax.minor).ceil() as usize;
            let (k, texels, _) = tables
                .levels
                .iter()
                .find(|(k, _, _)| mip.levels[*k].size <= want)
                .or(tables.levels.last())
                .unwrap();
            let level = &mip.levels[*k];
            let texel_angle = std::f64::consts::FRAC_PI_2 / level.size as f64;
            let (ea, eb) = dir.any_orthonormal_pair();
            let (e1, e2) = (ea * ax.c + eb * ax.s, eb * ax.c - ea * ax.s);
            let m2 = ax.major * ax.major + texel_angle * texel_angle;
            let n2 = ax.minor * ax.minor + texel_angle * texel_angle;
            let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
            for t in texels {
                let c = dir.dot(t.dir).clamp(-1.0, 1.0);
                let tangent = t.dir - dir * c;
                let s = tangent.length();
                let off = if s > 1e-12 {
                    tangent * (c.acos() / s)
                } else {
                    DVec3::ZERO
                };
                let r2 = off.dot(e1).powi(2) / m2 + off.dot(e2).powi(2) / n2;
                if r2 < 1.0 {
                    let w = weight(r2 as f32) as f64 * t.omega;
                    sum += level.get(t.face, t.x, t.y).as_dvec3() * w;
                    wsum += w;
                }
            }
            assert!(wsum > 0.0, "case {i}: nothing under the footprint");
            let want = sum / wsum;
            let err = (got.as_dvec3() - want).abs().max_element();
            assert!(err < 1e-4, "case {i} at {dir}: {got} against {want}");
        }
    }
}
