//! References for near objects: a sphere seen through a view, supersampled over the pixel
//! filter with its own textbook ray-sphere hits (not the renderer's), each sample coloured by
//! a caller's function of the ray and the normal (a reflected-direction lookup, an
//! irradiance, a lobe integral); and a whole frame's objects by brute force, each sample
//! shaded by the materials' definitions ([`super::materials`], no shading code of the
//! renderer's). Used by the report and the tests to judge the object renderer.

use glam::{DVec2, DVec3, Vec3};
use rayon::prelude::*;

use crate::error::Result;
use crate::filter::kernel;
use crate::math::Rng;
use crate::pipeline::motion::Shutter;
use crate::pipeline::objects::{FrameCamera, SceneObject};
use crate::projection::View;
use crate::scene::{closest_hit, Instance};
use crate::shading::{Environment, LightPaths, Material};

use super::materials::{RefScene, RefWorld};

/// A sphere in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefSphere {
    pub centre: DVec3,
    pub radius: f64,
}

impl RefSphere {
    /// The unit normal where a ray from `eye` along unit `d` first meets the sphere.
    pub fn hit_normal(&self, eye: DVec3, d: DVec3) -> Option<DVec3> {
        let c = self.centre - eye;
        let b = d.dot(c);
        let disc = b * b - (c.length_squared() - self.radius * self.radius);
        if disc < 0.0 {
            return None;
        }
        let t = b - disc.sqrt();
        (t > 0.0).then(|| (eye + d * t - self.centre) / self.radius)
    }
}

/// Per pixel: premultiplied colour and coverage.
pub struct RefLayers {
    pub colour: Vec<Vec3>,
    pub alpha: Vec<f32>,
    /// Whether every sample of the pixel hit the sphere.
    pub interior: Vec<bool>,
}

/// The sphere through `view` from `eye`, at `w x h`, with `n x n` stratified jittered samples
/// per pixel over the pixel filter's disc (weighted by the kernel), each hit coloured by
/// `shade(dir, normal)`.
pub fn sphere_reference(
    view: &View,
    eye: DVec3,
    w: usize,
    h: usize,
    n: usize,
    sphere: RefSphere,
    shade: &(dyn Fn(DVec3, DVec3) -> Vec3 + Sync),
) -> RefLayers {
    let seen = supersample(
        w,
        h,
        n,
        0x5eed,
        |_| (),
        |_, _, uv, _| -> std::result::Result<Seen, std::convert::Infallible> {
            let Some(d) = view.dir_from_uv(uv) else {
                return Ok(Seen::Outside);
            };
            Ok(match sphere.hit_normal(eye, d) {
                Some(nrm) => Seen::Hit(shade(d, nrm)),
                None => Seen::Miss,
            })
        },
    );
    match seen {
        Ok(layers) => layers,
        Err(never) => match never {},
    }
}

/// What one sample of a reference pixel sees.
enum Seen {
    /// The lens shows nothing there: the sample does not count.
    Outside,
    Miss,
    Hit(Vec3),
}

/// The layers of `w x h` pixels, each from `n x n` stratified jittered samples over the pixel
/// filter's disc weighted by the kernel: `sample(state, rng, uv, slot)` says what the sample
/// at image point `uv` (stratum `slot`) sees, `state` made once a pixel by `start` from the
/// pixel's generator (seeded by `seed` and the pixel) before any sample draws from it.
fn supersample<S, E: Send>(
    w: usize,
    h: usize,
    n: usize,
    seed: u64,
    start: impl Fn(&mut Rng) -> S + Sync,
    sample: impl Fn(&mut S, &mut Rng, DVec2, usize) -> std::result::Result<Seen, E> + Sync,
) -> std::result::Result<RefLayers, E> {
    let px = (0..w * h)
        .into_par_iter()
        .map(|i| -> std::result::Result<(Vec3, f32, bool), E> {
            let (x, y) = (i % w, i / w);
            let mut rng = Rng(seed ^ (i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
            let mut state = start(&mut rng);
            let (mut wsum, mut cover, mut colour) = (0.0f64, 0.0f64, DVec3::ZERO);
            let mut all = true;
            for j in 0..n {
                for k in 0..n {
                    let o = DVec2::new(
                        2.0 * (k as f64 + rng.next_f64()) / n as f64 - 1.0,
                        2.0 * (j as f64 + rng.next_f64()) / n as f64 - 1.0,
                    );
                    let wt = kernel::pixel_weight(o.length_squared());
                    if wt <= 0.0 {
                        continue;
                    }
                    let uv = DVec2::new(
                        (x as f64 + 0.5 + o.x) / w as f64,
                        (y as f64 + 0.5 + o.y) / h as f64,
                    );
                    match sample(&mut state, &mut rng, uv, j * n + k)? {
                        Seen::Outside => continue,
                        Seen::Miss => all = false,
                        Seen::Hit(c) => {
                            cover += wt;
                            colour += c.as_dvec3() * wt;
                        }
                    }
                    wsum += wt;
                }
            }
            if wsum == 0.0 {
                return Ok((Vec3::ZERO, 0.0, false));
            }
            Ok((
                (colour / wsum).as_vec3(),
                (cover / wsum) as f32,
                all && cover > 0.0,
            ))
        })
        .collect::<std::result::Result<Vec<_>, E>>()?;
    Ok(RefLayers {
        colour: px.iter().map(|p| p.0).collect(),
        alpha: px.iter().map(|p| p.1).collect(),
        interior: px.iter().map(|p| p.2).collect(),
    })
}

/// The mirror direction of unit `d` about unit `n`.
pub fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d - n * (2.0 * d.dot(n))
}

/// What a ray along unit `d` sees of a glass sphere of index `ior` at the sphere's unit
/// outward normal `n` where it enters, by the sphere's symmetry rather than by tracing: in
/// the plane of `d` and `n`, every inner chord meets the surface at the refraction angle
/// `theta_t` (Snell: `sin theta_i = ior sin theta_t`), each refraction turns the ray by
/// `theta_i - theta_t` and each inner reflection by `pi - 2 theta_t`, all the same way, so
/// the ray that leaves after `k` inner reflections is `d` turned by
/// `2 (theta_i - theta_t) + k (pi - 2 theta_t)` (Descartes' rainbow geometry). Its weight is
/// `(1 - R)^2 R^k tint`, with R Fresnel's reflectance in its sine and tangent form (the same
/// at entry and at every inner hit, by reciprocity); the outer reflection weighs R. Exits
/// after `0..=bounces` inner reflections are summed; each direction is coloured by `world`.
pub fn glass_sphere_radiance(
    d: DVec3,
    n: DVec3,
    ior: f64,
    tint: Vec3,
    bounces: usize,
    world: &dyn Fn(DVec3) -> Vec3,
) -> Vec3 {
    let cos_i = (-d.dot(n)).clamp(0.0, 1.0);
    let theta_i = cos_i.acos();
    let theta_t = (theta_i.sin() / ior).asin();
    let r = if theta_i < 1e-6 {
        ((ior - 1.0) / (ior + 1.0)).powi(2)
    } else {
        let (a, b) = (theta_i - theta_t, theta_i + theta_t);
        let rs = (a.sin() / b.sin()).powi(2);
        let rp = (a.tan() / b.tan()).powi(2);
        0.5 * (rs + rp)
    };
    let mut c = world(reflect(d, n)) * r as f32;
    // The plane's second axis: the normal's part across d (towards the outside of the
    // chord); a head-on ray has none and turns in no plane (any axis serves).
    let across = n - d * n.dot(d);
    let e2 = if across.length() > 1e-12 {
        across.normalize()
    } else {
        d.any_orthonormal_vector()
    };
    let mut w = (1.0 - r) * (1.0 - r);
    for k in 0..=bounces {
        let turn = 2.0 * (theta_i - theta_t) + k as f64 * (std::f64::consts::PI - 2.0 * theta_t);
        let out = d * turn.cos() - e2 * turn.sin();
        c += tint * world(out) * w as f32;
        w *= r;
    }
    c
}

/// The world filtered over a lobe of radius `theta` radians around unit `r` with the pixel
/// filter's kernel of the angle (`kernel(angle / theta)`, weighted by solid angle), by
/// `m x m` stratified samples in polar coordinates of the cone: the "same lobe" rough
/// reflections are judged against.
pub fn lobe_integral(
    r: DVec3,
    theta: f64,
    m: usize,
    rng: &mut Rng,
    world: &dyn Fn(DVec3) -> Vec3,
) -> Vec3 {
    let helper = if r.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t1 = r.cross(helper).normalize();
    let t2 = r.cross(t1);
    let (mut sum, mut wsum) = (DVec3::ZERO, 0.0f64);
    for i in 0..m {
        for j in 0..m {
            let rho = theta * (i as f64 + rng.next_f64()) / m as f64;
            let phi = std::f64::consts::TAU * (j as f64 + rng.next_f64()) / m as f64;
            // Polar strata: the area element sin(rho) d rho d phi.
            let wt = kernel::pixel_weight((rho / theta).powi(2)) * rho.sin();
            if wt <= 0.0 {
                continue;
            }
            let d = r * rho.cos() + (t1 * phi.cos() + t2 * phi.sin()) * rho.sin();
            sum += world(d).as_dvec3() * wt;
            wsum += wt;
        }
    }
    if wsum > 0.0 {
        (sum / wsum).as_vec3()
    } else {
        world(r)
    }
}

/// The foreground level of a frame by brute force: per pixel `n x n` stratified jittered
/// samples over the pixel filter's disc (weighted by the kernel), each at its own time of the
/// exposure (`shutter`, stratified over the pixel's samples in a shuffled order) with the
/// camera and every object placed at that time, and each hit shaded at that one point by the
/// object's material as [`super::materials`] defines it: the world in the exact mirror
/// direction (a rough lobe's drawn direction), D summed from the world's texels, highlights
/// and glass by their formulas. No footprints, no path following, no swept lookups, no
/// adaptive sampling, and none of the renderer's shading code: what the renderer's
/// filtering, motion blur and antialiasing estimate, judged with many samples. The world and
/// the lights are `env`'s sampler and lights; D is that world's own (`env`'s diffuse map, a
/// single map or key frames' blend, is the renderer's, and is not read). Reflections and
/// refractions meet the other objects (and the same one) as `paths` says, and with its
/// occlusion D is less the light the other objects hide, texel by texel
/// ([`super::materials::RefScene`]). Colour is premultiplied; `interior` marks pixels every
/// sample of which hit.
#[allow(clippy::too_many_arguments)]
pub fn objects_reference(
    objects: &[SceneObject],
    env: &Environment,
    camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
    frame: f64,
    shutter: Option<&Shutter>,
    w: usize,
    h: usize,
    n: usize,
    paths: LightPaths,
) -> Result<RefLayers> {
    let materials: Vec<&Material> = objects.iter().map(|o| &o.material).collect();
    let samples = n * n;
    // A time per sample slot: `samples` strata of the exposure.
    let time_of = |u: f64| match shutter {
        Some(s) => frame + s.time_at(u),
        None => frame,
    };
    let world = RefWorld::new(env.sampler, env.lights);
    supersample(
        w,
        h,
        n,
        0x0b1e_5eed,
        // Which time stratum each spatial stratum takes: a random permutation.
        |rng| {
            let mut order: Vec<usize> = (0..samples).collect();
            for k in (1..samples).rev() {
                order.swap(k, (rng.next_f64() * (k + 1) as f64) as usize % (k + 1));
            }
            order
        },
        |order, rng, uv, slot| {
            let t = time_of((order[slot] as f64 + rng.next_f64()) / samples as f64);
            let cam = camera_at(t)?;
            let Some(d) = cam.view.dir_from_uv(uv) else {
                return Ok(Seen::Outside);
            };
            let d = d.normalize();
            let placed: Vec<Instance> = objects
                .iter()
                .enumerate()
                .map(|(id, o)| Instance::new(o.shape.clone(), id, &o.path.at(t)))
                .collect();
            let scene = RefScene {
                placed: &placed,
                materials: &materials,
                paths,
            };
            Ok(match closest_hit(&placed, cam.eye, d) {
                Some(hit) => Seen::Hit(world.shade(&scene, paths.bounces, &hit, d, rng)),
                None => Seen::Miss,
            })
        },
    )
}

/// How a rendered objects level compares with a reference: PSNR of the premultiplied colour
/// after Reinhard's `c / (1 + c)` per channel, over the pixels either covers and over the
/// reference's interior ones, and the coverage's mean absolute error over the rest (the
/// silhouettes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LevelError {
    pub psnr: f64,
    pub pixels: usize,
    pub interior_psnr: f64,
    pub interior: usize,
    pub alpha_mae: f64,
    pub edges: usize,
}

/// [`LevelError`] of `colour` and `alpha` (an objects level's) against `reference`.
pub fn level_error(colour: &[Vec3], alpha: &[f32], reference: &RefLayers) -> LevelError {
    let tone = |c: f32| (c / (1.0 + c)) as f64;
    let (mut se, mut pixels, mut se_in, mut interior) = (0.0f64, 0, 0.0f64, 0);
    let (mut ae, mut edges) = (0.0f64, 0);
    for i in 0..colour.len() {
        if reference.alpha[i] == 0.0 && alpha[i] == 0.0 {
            continue;
        }
        let (a, b) = (colour[i], reference.colour[i]);
        let e = (0..3)
            .map(|c| (tone(a[c]) - tone(b[c])).powi(2))
            .sum::<f64>()
            / 3.0;
        se += e;
        pixels += 1;
        if reference.interior[i] {
            se_in += e;
            interior += 1;
        } else {
            ae += (alpha[i] - reference.alpha[i]).abs() as f64;
            edges += 1;
        }
    }
    let psnr = |se: f64, n: usize| 10.0 * (n as f64 / se).log10();
    LevelError {
        psnr: psnr(se, pixels),
        pixels,
        interior_psnr: psnr(se_in, interior),
        interior,
        alpha_mae: ae / edges.max(1) as f64,
        edges,
    }
}
