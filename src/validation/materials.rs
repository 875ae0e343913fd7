//! The materials of near objects by their definitions, for the references that judge the
//! renderer's shading ([`super::objects::objects_reference`]). Nothing here calls the
//! renderer's shading: each material is computed afresh from what its documentation says it
//! is, at one point of one ray, with no footprint; the references filter it by taking many
//! such samples a pixel.
//!
//! - [`Material::Env`]: `dc * D(n) + sc * F * S`. D is the world's irradiance over pi,
//!   `D(n) = (1 / pi) sum L max(0, n . w) dW`, summed here over the stored texels of a level
//!   of the world's own pyramid (at most [`IRRADIANCE_SOURCE_EDGE`] a face) at a grid of
//!   normals on each cube face ([`IRRADIANCE_GRID`] cells a side) and read bilinearly. S is
//!   the world in the mirror direction, or, with roughness `r`, in a direction drawn from the
//!   lobe of radius `r * 90` degrees around it with the pixel filter's kernel of the angle as
//!   its density over solid angle; F is the dielectric Fresnel reflectance of `ior` at the
//!   view's angle (1 without one).
//! - [`Material::Chrome`]: the table's colour at the elevation of the mirror direction, plus
//!   each light's highlight: a Gaussian lobe of standard deviation [`HIGHLIGHT_WIDTH`] in the
//!   angle between the reflected direction and the light, in Blinn's half-vector form (twice
//!   the angle between the normal and the half-vector), of peak `colour * intensity` (over
//!   the squared distance for a point light).
//! - [`Material::Glass`]: Snell's law and the exact Fresnel reflectance at every surface:
//!   the outer reflection, and the rest refracted (bent: looked up there; traced: followed
//!   through the object, each inner hit sending `1 - R` out and `R` on, until the light left
//!   inside is under [`GLASS_FLOOR`] or after [`GLASS_BOUNCES`] inner reflections), `tint`
//!   once on the light that passed through.
//!
//! The world is read where the ray goes: bilinearly from the finest level of the sampler's
//! pyramid (the texels every filter of the renderer reads), or by the sampler's own point
//! lookup when its filter keeps no pyramid; black below a half-cube's horizon under the
//! `error` policy, as the renderer's reflections.
//!
//! What is shared with the renderer: the geometry (`scene`), the world's texels, the pixel
//! filter's kernel (`filter::kernel`, for the rough lobe) and the materials' parameters (the
//! chrome table's entries, read by [`chrome_colour`]), never a shading function.

use std::f64::consts::{FRAC_1_PI, FRAC_PI_2, TAU};
use std::sync::OnceLock;

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::filter::kernel::pixel_weight;
use crate::filter::texels::Level;
use crate::filter::{Footprint, Sampler};
use crate::math::geom::{CubeFace, FaceUv};
use crate::math::Rng;
use crate::projection::cube::{dir_from_face_uv, face_uv_from_dir};
use crate::scene::{closest_hit, Instance, SurfaceHit};
use crate::shading::chrome::ChromeTable;
use crate::shading::light::HIGHLIGHT_WIDTH;
use crate::shading::{GlassMode, Light, LightPaths, Material};
use crate::world::cubemap::{BelowHorizon, FaceTexels, Lookup};
use crate::world::mip::texel_solid_angle;

/// The largest face edge of the level D is summed over: the first level of the pyramid at
/// most this size (D is the world convolved with a cosine, so a coarse level's box-filtered
/// texels change it by a small fraction of a percent).
pub const IRRADIANCE_SOURCE_EDGE: usize = 64;

/// Cells a side of the grid of normals D is summed at on each face.
pub const IRRADIANCE_GRID: usize = 32;

/// The most inner reflections a traced glass ray is followed through.
pub const GLASS_BOUNCES: usize = 32;

/// The share of the light left inside a glass object under which it is dropped.
pub const GLASS_FLOOR: f64 = 1e-6;

/// The largest face edge of the level whose texels are tested for visibility by the
/// references' occlusion (a shadow ray each, per sample): coarser than D's own level, as the
/// renderer's (`occlusion::WorldLight`, 32 a face).
pub const HIDDEN_SOURCE_EDGE: usize = 32;

/// The world as the references read it, with D made on first use.
pub struct RefWorld<'a> {
    sampler: &'a Sampler,
    lights: &'a [Light],
    below: BelowHorizon,
    irradiance: OnceLock<Irradiance>,
    /// Each texel of a level of at most [`HIDDEN_SOURCE_EDGE`] a face: its direction and
    /// `L dW`, made on first use.
    visibility: OnceLock<Vec<(DVec3, DVec3)>>,
}

/// The near objects a reference ray may meet, each placed at the sample's time (`placed[id]`
/// with `materials[id]`), and how far paths go between them (`light_paths:`): a reflected or
/// refracted ray meets the nearest object while bounces are left, else the world; with
/// occlusion, D at a point is less the light the other objects hide from it, texel by texel.
pub struct RefScene<'a> {
    pub placed: &'a [Instance],
    pub materials: &'a [&'a Material],
    pub paths: LightPaths,
}

impl<'a> RefWorld<'a> {
    /// The world of `sampler`, lit for highlights by `lights`.
    pub fn new(sampler: &'a Sampler, lights: &'a [Light]) -> RefWorld<'a> {
        RefWorld {
            sampler,
            lights,
            below: sampler.half_cube_policy().unwrap_or(BelowHorizon::Error),
            irradiance: OnceLock::new(),
            visibility: OnceLock::new(),
        }
    }

    /// What a ray from `o` along unit `d` sees: the nearest near object of `scene` while
    /// `left` bounces are left, shaded with one fewer; else the world.
    fn along(&self, scene: &RefScene, left: u32, o: DVec3, d: DVec3, rng: &mut Rng) -> Vec3 {
        if left > 0 {
            if let Some(h) = closest_hit(scene.placed, o, d) {
                return self.shade(scene, left - 1, &h, d, rng);
            }
        }
        self.radiance(d)
    }

    /// `sum L max(0, n . w) dW` over the texels whose direction `w` from `p` meets another
    /// object of `scene` than `id`, per channel: the light they hide.
    fn hidden(&self, scene: &RefScene, id: usize, p: DVec3, n: DVec3) -> DVec3 {
        let others: Vec<Instance> = scene
            .placed
            .iter()
            .filter(|i| i.id != id)
            .cloned()
            .collect();
        if others.is_empty() {
            return DVec3::ZERO;
        }
        let texels = self
            .visibility
            .get_or_init(|| self.texels(HIDDEN_SOURCE_EDGE));
        texels
            .iter()
            .filter(|(w, _)| n.dot(*w) > 0.0 && closest_hit(&others, p, *w).is_some())
            .map(|&(w, ldw)| ldw * n.dot(w))
            .sum()
    }

    /// Each texel of the first level of the world's pyramid at most `edge` a face (of the
    /// world itself at `edge` without one): its centre direction and `L dW`.
    fn texels(&self, edge: usize) -> Vec<(DVec3, DVec3)> {
        let mut texels = Vec::new();
        let mut add = |n: usize,
                       rows: &dyn Fn(CubeFace) -> usize,
                       l: &dyn Fn(DVec3, CubeFace, usize, usize) -> Vec3| {
            for face in CubeFace::ALL {
                for y in 0..rows(face) {
                    for x in 0..n {
                        let uv =
                            DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                        let w = dir_from_face_uv(FaceUv { face, uv });
                        let ldw = l(w, face, x, y).as_dvec3() * texel_solid_angle(n, x, y);
                        texels.push((w, ldw));
                    }
                }
            }
        };
        match self.sampler.pyramid() {
            Some(p) => {
                let level: &Level = p
                    .levels
                    .iter()
                    .find(|l| l.size <= edge)
                    .unwrap_or_else(|| p.levels.last().expect("a pyramid has a level"));
                add(level.size, &|f| level.rows(f), &|_, f, x, y| {
                    level.stored(f, x, y)
                });
            }
            None => {
                add(edge, &|_| edge, &|w, _, _, _| self.radiance(w));
            }
        }
        texels
    }

    /// The world's radiance along unit `d`.
    pub fn radiance(&self, d: DVec3) -> Vec3 {
        match self.sampler.pyramid() {
            Some(p) => match p.base().locate(d, self.below) {
                Lookup::At(at) => p.base().bilinear(at),
                Lookup::Constant(c) => c,
                Lookup::Refused => Vec3::ZERO,
            },
            None => {
                let point = Footprint {
                    dir: d,
                    dx: DVec3::ZERO,
                    dy: DVec3::ZERO,
                };
                self.sampler.sample(&point).unwrap_or(Vec3::ZERO)
            }
        }
    }

    /// D at unit normal `n`.
    pub fn irradiance(&self, n: DVec3) -> Vec3 {
        self.irradiance.get_or_init(|| Irradiance::of(self)).at(n)
    }

    /// The colour of `hit` (on `scene.placed[hit.id]`, of `scene.materials[hit.id]`) seen
    /// along unit `d`, its reflections and refractions meeting near objects while `left`
    /// bounces are left; `rng` draws a rough reflection's direction.
    pub fn shade(
        &self,
        scene: &RefScene,
        left: u32,
        hit: &SurfaceHit,
        d: DVec3,
        rng: &mut Rng,
    ) -> Vec3 {
        let (material, inst) = (scene.materials[hit.id], &scene.placed[hit.id]);
        let n = facing(hit.normal, -d);
        // A ray leaving the surface starts off it by a hair, on the side it goes to.
        let hair = 1e-5 * inst.radius;
        match material {
            Material::Env {
                diffuse,
                specular,
                roughness,
                ior,
            } => {
                let mut c = Vec3::ZERO;
                if *diffuse != Vec3::ZERO {
                    let mut e = self.irradiance(n);
                    if scene.paths.occlusion {
                        let hidden = self.hidden(scene, hit.id, hit.point, n) * FRAC_1_PI;
                        e = (e - hidden.as_vec3()).max(Vec3::ZERO);
                    }
                    c += *diffuse * e;
                }
                let f = ior.map_or(1.0, |eta| fresnel(-d.dot(n), eta).0);
                let specular = *specular * f as f32;
                if specular != Vec3::ZERO {
                    let mut r = mirror(d, n);
                    if *roughness > 0.0 {
                        r = in_lobe(r, roughness * FRAC_PI_2, rng);
                    }
                    c += specular
                        * self.along(scene, left, hit.point + hit.geometric * hair, r, rng);
                }
                c
            }
            Material::Chrome { table, highlights } => {
                let r = mirror(d, n);
                let o = hit.point + hit.geometric * hair;
                let met = (left > 0)
                    .then(|| closest_hit(scene.placed, o, r))
                    .flatten();
                let mut c = match met {
                    Some(h) => self.shade(scene, left - 1, &h, r, rng),
                    None => chrome_colour(table, r.y.clamp(-1.0, 1.0).asin().to_degrees()),
                };
                if *highlights {
                    c += self.highlights(hit.point, n, d);
                }
                c
            }
            Material::Glass { ior, tint, mode } => {
                let seen = |o: DVec3, w: DVec3, rng: &mut Rng| self.along(scene, left, o, w, rng);
                self.glass(inst, hit, d, *ior, *tint, *mode, &mut |o, w| {
                    seen(o, w, rng)
                })
            }
            // A catcher is no surface a ray meets: nothing of it is seen.
            Material::Catcher => Vec3::ZERO,
        }
    }

    /// The lights' highlights at `p` (unit normal `n` facing the viewer) seen along `d`.
    fn highlights(&self, p: DVec3, n: DVec3, d: DVec3) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for light in self.lights {
            let (l, peak) = match *light {
                Light::Point {
                    position,
                    colour,
                    intensity,
                } => {
                    let to = position - p;
                    let d2 = to.length_squared();
                    if d2 == 0.0 {
                        continue;
                    }
                    (to / d2.sqrt(), colour * (intensity / d2) as f32)
                }
                Light::Directional {
                    direction,
                    colour,
                    intensity,
                } => (-direction.normalize(), colour * intensity as f32),
            };
            // The half-vector between the way to the light and the way to the viewer.
            let Some(h) = (l - d).try_normalize() else {
                continue;
            };
            let angle = 2.0 * n.cross(h).length().atan2(n.dot(h));
            let lobe = (-angle * angle / (2.0 * HIGHLIGHT_WIDTH * HIGHLIGHT_WIDTH)).exp();
            sum += peak * lobe as f32;
        }
        sum
    }

    /// Glass of index `ior` hit at `hit` on `inst` along unit `d`, each ray that leaves it
    /// coloured by `seen(origin, direction)`.
    #[allow(clippy::too_many_arguments)]
    fn glass(
        &self,
        inst: &Instance,
        hit: &SurfaceHit,
        d: DVec3,
        ior: f64,
        tint: Vec3,
        mode: GlassMode,
        seen: &mut dyn FnMut(DVec3, DVec3) -> Vec3,
    ) -> Vec3 {
        // Off the surface by a hair, into the side the ray goes to.
        let hair = 1e-5 * inst.radius;
        let n = facing(hit.normal, -d);
        let (r, through) = fresnel(-d.dot(n), ior);
        let mut c = seen(hit.point + hit.geometric * hair, mirror(d, n)) * r as f32;
        let Some(mut t) = through.map(|cos_t| refract(d, n, ior, cos_t)) else {
            return c;
        };
        let mut w = 1.0 - r;
        if mode == GlassMode::Bent {
            return c + tint * seen(hit.point - hit.geometric * hair, t) * w as f32;
        }
        let (mut o, mut inside) = (hit.point, -hit.geometric);
        for _ in 0..=GLASS_BOUNCES {
            let Some(h) = inst.intersect(o + inside * hair, t, f64::INFINITY) else {
                // Rounding at a grazing entry: the ray leaves as it is.
                return c + tint * seen(o + inside * hair, t) * w as f32;
            };
            let n = facing(h.normal, -t);
            let (r, through) = fresnel(-t.dot(n), 1.0 / ior);
            if let Some(cos_t) = through {
                let out = refract(t, n, 1.0 / ior, cos_t);
                c += tint * seen(h.point - h.geometric * hair, out) * (w * (1.0 - r)) as f32;
            }
            w *= r;
            if w < GLASS_FLOOR {
                break;
            }
            t = mirror(t, n);
            (o, inside) = (h.point, h.geometric);
        }
        c
    }
}

/// The shading normal `n` as a reflector sees it from `view` (unit, towards the viewer): an
/// interpolated normal turned away from the viewer would reflect into the surface, so it is
/// taken at the limit, perpendicular to the view in the plane of the two.
fn facing(n: DVec3, view: DVec3) -> DVec3 {
    let c = n.dot(view);
    if c > 0.0 {
        return n;
    }
    (n - view * c).try_normalize().unwrap_or(view)
}

/// The mirror direction of unit `d` about unit `n`.
fn mirror(d: DVec3, n: DVec3) -> DVec3 {
    (d - n * (2.0 * d.dot(n))).normalize()
}

/// At a smooth boundary met at `cos_i` (to the normal on the ray's side) into a medium `eta`
/// times as dense: the unpolarised reflectance, and the cosine of the refracted ray's angle
/// (`None` past the critical angle, where all is reflected). Snell: `sin_t = sin_i / eta`;
/// Fresnel's amplitudes for s and p, `(cos_i - eta cos_t) / (cos_i + eta cos_t)` and
/// `(eta cos_i - cos_t) / (eta cos_i + cos_t)`, squared and averaged.
fn fresnel(cos_i: f64, eta: f64) -> (f64, Option<f64>) {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t.is_nan() || sin2_t >= 1.0 || cos_i == 0.0 {
        return (1.0, None);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let s = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let p = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (0.5 * (s * s + p * p), Some(cos_t))
}

/// The refracted direction of unit `d` at unit normal `n` (on `d`'s side) into a medium
/// `eta` times as dense, `cos_t` its angle's cosine: the tangential part of `d` shrinks by
/// `1 / eta`, and the normal part makes the result unit.
fn refract(d: DVec3, n: DVec3, eta: f64, cos_t: f64) -> DVec3 {
    let tangential = (d - n * d.dot(n)) / eta;
    (tangential - n * cos_t).normalize()
}

/// A direction within `theta` radians of unit `r`, drawn with density over solid angle the
/// pixel filter's kernel of the angle over `theta` (by rejection from the uniform cone).
fn in_lobe(r: DVec3, theta: f64, rng: &mut Rng) -> DVec3 {
    let theta = theta.min(std::f64::consts::PI);
    let cos_max = theta.cos();
    let peak = pixel_weight(0.0);
    let (t1, t2) = r.any_orthonormal_pair();
    loop {
        let cos_rho = 1.0 - rng.next_f64() * (1.0 - cos_max);
        let rho = cos_rho.clamp(-1.0, 1.0).acos();
        if rng.next_f64() * peak < pixel_weight((rho / theta).powi(2)) {
            let phi = TAU * rng.next_f64();
            let sin_rho = (1.0 - cos_rho * cos_rho).max(0.0).sqrt();
            return r * cos_rho + (t1 * phi.cos() + t2 * phi.sin()) * sin_rho;
        }
    }
}

/// D at the vertices of a grid of `IRRADIANCE_GRID` cells a side on each cube face (the
/// edges' vertices shared by the faces that meet there), read bilinearly within a face.
struct Irradiance {
    faces: Vec<Vec<Vec3>>,
}

impl Irradiance {
    fn of(world: &RefWorld) -> Irradiance {
        // Each source texel: its direction and L dW.
        let texels = world.texels(IRRADIANCE_SOURCE_EDGE);
        let m = IRRADIANCE_GRID;
        let faces = CubeFace::ALL
            .iter()
            .map(|&face| {
                (0..(m + 1) * (m + 1))
                    .into_par_iter()
                    .map(|k| {
                        let uv = DVec2::new((k % (m + 1)) as f64, (k / (m + 1)) as f64) / m as f64;
                        let n = dir_from_face_uv(FaceUv { face, uv });
                        let sum: DVec3 =
                            texels.iter().map(|&(w, ldw)| ldw * n.dot(w).max(0.0)).sum();
                        (sum * FRAC_1_PI).as_vec3()
                    })
                    .collect()
            })
            .collect();
        Irradiance { faces }
    }

    fn at(&self, n: DVec3) -> Vec3 {
        let m = IRRADIANCE_GRID;
        let p = face_uv_from_dir(n);
        let g = &self.faces[p.face.index()];
        let (x, y) = (
            (p.uv.x * m as f64).clamp(0.0, m as f64),
            (p.uv.y * m as f64).clamp(0.0, m as f64),
        );
        let (i, j) = ((x as usize).min(m - 1), (y as usize).min(m - 1));
        let (fx, fy) = ((x - i as f64) as f32, (y - j as f64) as f32);
        let v = |i: usize, j: usize| g[j * (m + 1) + i];
        let top = v(i, j) * (1.0 - fx) + v(i + 1, j) * fx;
        let bottom = v(i, j + 1) * (1.0 - fx) + v(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// A chrome table's colour at elevation `e` (degrees) by its definition: linear between its
/// entries, held beyond the first and the last.
pub fn chrome_colour(table: &ChromeTable, e: f64) -> Vec3 {
    let entries: Vec<(f64, DVec3)> = table.entries().collect();
    let (first, last) = (entries[0], entries[entries.len() - 1]);
    if e <= first.0 {
        return first.1.as_vec3();
    }
    if e >= last.0 {
        return last.1.as_vec3();
    }
    let i = entries.iter().rposition(|&(x, _)| x <= e).unwrap_or(0);
    let ((e0, c0), (e1, c1)) = (entries[i], entries[(i + 1).min(entries.len() - 1)]);
    let u = if e1 > e0 { (e - e0) / (e1 - e0) } else { 0.0 };
    c0.lerp(c1, u).as_vec3()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_and_snell_by_their_definitions() {
        // Face on: ((eta - 1) / (eta + 1))^2; Snell's law holds for the refracted ray; past
        // the critical angle from inside everything reflects.
        let (r, t) = fresnel(1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-12 && t == Some(1.0));
        let d = DVec3::new(0.6, -0.8, 0.0);
        let n = DVec3::Y;
        let (_, cos_t) = fresnel(-d.dot(n), 1.5);
        let t = refract(d, n, 1.5, cos_t.unwrap());
        assert!((t.length() - 1.0).abs() < 1e-12);
        assert!((d.x - 1.5 * t.x).abs() < 1e-12, "sin_i = eta sin_t");
        let critical = (1.0f64 / 1.5).asin();
        assert_eq!(fresnel((critical + 0.01).cos(), 1.0 / 1.5), (1.0, None));
        assert!(fresnel((critical - 0.01).cos(), 1.0 / 1.5).1.is_some());
        // Brewster's angle: p vanishes, R = s^2 / 2.
        let b = 1.5f64.atan();
        let (r, _) = fresnel(b.cos(), 1.5);
        let s = ((b - (b.sin() / 1.5).asin()).sin() / (b + (b.sin() / 1.5).asin()).sin()).powi(2);
        assert!((r - 0.5 * s).abs() < 1e-12);
    }

    #[test]
    fn the_lobe_is_the_kernel_over_solid_angle() {
        // The mean of the lobe's angle over its radius against the kernel's, by quadrature.
        let theta = 0.3;
        let r = DVec3::new(0.2, 0.9, -0.3).normalize();
        let mut rng = Rng(3);
        let samples = 200_000;
        let mean: f64 = (0..samples)
            .map(|_| {
                let d = in_lobe(r, theta, &mut rng);
                assert!((d.length() - 1.0).abs() < 1e-9);
                d.dot(r).clamp(-1.0, 1.0).acos() / theta
            })
            .sum::<f64>()
            / samples as f64;
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..10_000 {
            let rho = theta * (k as f64 + 0.5) / 10_000.0;
            let w = pixel_weight((rho / theta).powi(2)) * rho.sin();
            num += w * rho / theta;
            den += w;
        }
        assert!((mean - num / den).abs() < 3e-3, "{mean} vs {}", num / den);
    }
}

#[cfg(test)]
mod chrome_tests {
    use super::*;

    /// The table read by its definition agrees with the renderer's own lookup at and between
    /// entries and beyond both ends.
    #[test]
    fn chrome_colour_is_the_tables_own() {
        let table = ChromeTable::preset();
        for e in [
            -120.0, -90.0, -45.5, -3.0, 0.0, 0.25, 7.0, 33.3, 89.0, 90.0, 150.0,
        ] {
            let (a, b) = (chrome_colour(&table, e), table.at(e));
            assert!(
                (a - b).abs().max_element() <= 1e-5 * b.abs().max_element().max(1.0),
                "{e}: {a} {b}"
            );
        }
    }
}
