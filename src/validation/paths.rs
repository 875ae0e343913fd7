//! The cases of light paths between near objects (`light_paths:`), each rendered and judged
//! against the brute force of [`super::objects::objects_reference`] (every sample shaded at
//! its point by the materials' definitions, reflections traced to the nearest object, D less
//! the light the other objects hide texel by texel): what the tests assert and the report
//! (`worldproj report --only paths`) prints.
//!
//! - [`mirror_beside_matte`]: a Lambertian ball 0.3 m from a mirror ball. Its side facing the
//!   mirror is judged by its mean relative error (the mirror hides part of the world from it),
//!   and the mirror's pixels whose reflection meets the Lambertian ball by their PSNR; the
//!   masks come from the spheres' own quadratics at each pixel's centre.
//! - [`glass_under_a_sun`]: a glass ball under a small sun 57 degrees off the view axis, which
//!   its rays see after two inner reflections (about 0.15% of the light, most of their
//!   pixel): judged by 3 x 3 blocks of pixels inside the ball (the renderer filters the sun
//!   over each lookup's footprint and spreads it a little; a block holds what spreads).

use std::sync::Arc;
use std::time::Instant;

use glam::{DMat3, DVec2, DVec3, Vec3};

use super::objects::{objects_reference, RefLayers};
use crate::error::Result;
use crate::pipeline::objects::{
    render_objects, FrameCamera, ObjectLayers, ObjectOptions, SceneObject,
};
use crate::projection::{LensOptions, ProjectionKind, View};
use crate::scene::Shape;
use crate::shading::{Environment, GlassMode, LightPaths, Material};
use crate::world::World;

fn still(name: &str, radius: f64, material: Material, position: DVec3) -> SceneObject {
    SceneObject::still(name, Shape::Sphere { radius }, material, position)
}

/// A pinhole at the origin looking down -Z.
fn camera(fov: f64, w: usize, h: usize) -> Result<impl Fn(f64) -> Result<FrameCamera> + Sync> {
    let o = LensOptions {
        fov: Some(fov),
        ..LensOptions::default()
    };
    let view = View::new(
        ProjectionKind::Perspective.flat(&o, w as f64 / h as f64)?,
        DMat3::IDENTITY,
    );
    Ok(move |_t: f64| {
        Ok(FrameCamera {
            view,
            eye: DVec3::ZERO,
        })
    })
}

/// The renderer's objects level and the wall time it took.
fn timed_render(
    objects: &[SceneObject],
    env: &Environment,
    camera_at: &(dyn Fn(f64) -> Result<FrameCamera> + Sync),
    w: usize,
    h: usize,
    paths: LightPaths,
) -> Result<(ObjectLayers, f64)> {
    let opts = ObjectOptions {
        light_paths: paths,
        ..ObjectOptions::default()
    };
    let t0 = Instant::now();
    let l = render_objects(objects, env, camera_at, 1.0, None, w, h, None, &opts)?;
    Ok((l, t0.elapsed().as_secs_f64() * 1e3))
}

/// Where a ray from `o` along unit `d` first meets the sphere (`c`, `r`): the quadratic.
fn sphere_hit(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<DVec3> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t > 1e-9).then(|| o + d * t)
}

/// Reinhard-toned PSNR of `ours` against `reference` over the pixels `mask` keeps.
fn psnr(ours: &[Vec3], reference: &RefLayers, mask: &[bool]) -> f64 {
    let tone = |c: f32| (c / (1.0 + c)) as f64;
    let (mut se, mut n) = (0.0, 0);
    for i in (0..ours.len()).filter(|&i| mask[i]) {
        se += (0..3)
            .map(|k| (tone(ours[i][k]) - tone(reference.colour[i][k])).powi(2))
            .sum::<f64>()
            / 3.0;
        n += 1;
    }
    10.0 * (n as f64 / se).log10()
}

/// One way of rendering a case, judged.
#[derive(Clone, Copy, Debug)]
pub struct Judged {
    /// The objects level's wall time, ms.
    pub ms: f64,
    /// [`mirror_beside_matte`]: the facing side's mean relative error; [`glass_under_a_sun`]:
    /// the blocks' mean relative error.
    pub relative: f64,
    /// [`mirror_beside_matte`]: the mirror pixels' PSNR seeing the other ball, dB;
    /// [`glass_under_a_sun`]: the darkest block's relative error.
    pub second: f64,
    /// [`glass_under_a_sun`]: blocks more than 15% dark.
    pub dark: usize,
}

/// A case: with the step's light paths, with the paper's approximation, and the brute
/// force's size and time.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub ours: Judged,
    pub paper: Judged,
    /// The pixels (or blocks) each figure is over: the first and the second.
    pub counts: (usize, usize),
    pub reference_ms: f64,
}

/// The mirror ball's and the Lambertian ball's radius.
const R: f64 = 0.5;

/// A mirror ball and a Lambertian ball (diffuse 0.8), 0.3 m apart side by side 4 m before
/// the camera, in `env`'s world, at `w x h` through a 40-degree lens; the reference with
/// `n x n` samples a pixel.
pub fn mirror_beside_matte(env: &Environment, w: usize, h: usize, n: usize) -> Result<Case> {
    let (mirror_c, matte_c) = (DVec3::new(-0.65, 0.0, -4.0), DVec3::new(0.65, 0.0, -4.0));
    let env_of = |diffuse: f32, specular: f32| Material::Env {
        diffuse: Vec3::splat(diffuse),
        specular: Vec3::splat(specular),
        roughness: 0.0,
        ior: None,
    };
    let objects = vec![
        still("mirror", R, env_of(0.0, 1.0), mirror_c),
        still("matte", R, env_of(0.8, 0.0), matte_c),
    ];
    let cam = camera(40.0, w, h)?;
    let paths = LightPaths::default();
    let (ours, ours_ms) = timed_render(&objects, env, &cam, w, h, paths)?;
    let (paper, paper_ms) = timed_render(&objects, env, &cam, w, h, LightPaths::NONE)?;
    let t0 = Instant::now();
    let reference = objects_reference(&objects, env, &cam, 1.0, None, w, h, n, paths)?;
    let reference_ms = t0.elapsed().as_secs_f64() * 1e3;
    let view = cam(1.0)?.view;
    let (mut facing, mut seeing) = (vec![false; w * h], vec![false; w * h]);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let Some(d) = view.dir_from_uv(uv).filter(|_| reference.interior[i]) else {
                continue;
            };
            let d = d.normalize();
            if let Some(p) = sphere_hit(DVec3::ZERO, d, matte_c, R) {
                facing[i] = ((p - matte_c) / R).dot((mirror_c - matte_c).normalize()) > 0.3;
            }
            if let Some(p) = sphere_hit(DVec3::ZERO, d, mirror_c, R) {
                let nrm = (p - mirror_c) / R;
                let r = d - nrm * (2.0 * d.dot(nrm));
                seeing[i] = sphere_hit(p, r, matte_c, R).is_some();
            }
        }
    }
    let judge = |l: &ObjectLayers, ms: f64| {
        let (mut sum, mut k) = (0.0, 0);
        for i in (0..w * h).filter(|&i| facing[i]) {
            let (a, b) = (l.colour[i], reference.colour[i]);
            sum += ((a - b).abs() / b.max(Vec3::splat(1e-3))).element_sum() as f64 / 3.0;
            k += 1;
        }
        Judged {
            ms,
            relative: sum / k.max(1) as f64,
            second: psnr(&l.colour, &reference, &seeing),
            dark: 0,
        }
    };
    let count = |m: &[bool]| m.iter().filter(|&&s| s).count();
    Ok(Case {
        ours: judge(&ours, ours_ms),
        paper: judge(&paper, paper_ms),
        counts: (count(&facing), count(&seeing)),
        reference_ms,
    })
}

/// The world of [`glass_under_a_sun`]: a blue sky and a sun 6 degrees across, 500 times the
/// sky, 57 degrees above the view axis (-Z).
pub fn sun_world() -> World {
    let sun = DVec3::new(0.0, 57f64.to_radians().sin(), -57f64.to_radians().cos());
    let cos_sun = 3f64.to_radians().cos();
    World::Function(Arc::new(move |d: DVec3| {
        let sky = Vec3::new(0.6, 0.8, 1.0) * (1.0 + 0.3 * d.y as f32);
        if d.normalize().dot(sun) > cos_sun {
            sky + Vec3::splat(500.0)
        } else {
            sky
        }
    }))
}

/// A glass ball (ior 1.5, radius 1, 4 m away) in `env`, the world of [`sun_world`] prepared
/// for EWA (baked at 256 a face), at `w x h` through a 32-degree lens; the reference with
/// `n x n` samples a pixel. `paper` here is the same ball with `light_paths: (bounces: 0,
/// occlusion: false)`, which for one ball alone changes nothing: the case judges how paths
/// inside the glass end.
pub fn glass_under_a_sun(env: &Environment, w: usize, h: usize, n: usize) -> Result<Case> {
    let glass = Material::Glass {
        ior: 1.5,
        tint: Vec3::ONE,
        mode: GlassMode::Traced,
    };
    let ball = vec![still("glass", 1.0, glass, DVec3::new(0.0, 0.0, -4.0))];
    let cam = camera(32.0, w, h)?;
    let (ours, ours_ms) = timed_render(&ball, env, &cam, w, h, LightPaths::default())?;
    let (paper, paper_ms) = timed_render(&ball, env, &cam, w, h, LightPaths::NONE)?;
    let t0 = Instant::now();
    let reference = objects_reference(&ball, env, &cam, 1.0, None, w, h, n, LightPaths::NONE)?;
    let reference_ms = t0.elapsed().as_secs_f64() * 1e3;
    let judge = |l: &ObjectLayers, ms: f64| {
        let mut errors = vec![];
        for y in 1..h.saturating_sub(1) {
            for x in 1..w.saturating_sub(1) {
                let block = || (0..9).map(|k| (y + k / 3 - 1) * w + x + k % 3 - 1);
                if !block().all(|i| reference.interior[i]) {
                    continue;
                }
                let a: f32 = block().map(|i| l.colour[i].element_sum()).sum();
                let b: f32 = block().map(|i| reference.colour[i].element_sum()).sum();
                errors.push(((a - b) / b) as f64);
            }
        }
        Judged {
            ms,
            relative: errors.iter().sum::<f64>() / errors.len().max(1) as f64,
            second: errors.iter().cloned().fold(0.0, f64::min),
            dark: errors.iter().filter(|&&e| e < -0.15).count(),
        }
    };
    let ours = judge(&ours, ours_ms);
    let blocks = (1..h.saturating_sub(1))
        .flat_map(|y| (1..w.saturating_sub(1)).map(move |x| (x, y)))
        .filter(|&(x, y)| (0..9).all(|k| reference.interior[(y + k / 3 - 1) * w + x + k % 3 - 1]))
        .count();
    Ok(Case {
        ours,
        paper: judge(&paper, paper_ms),
        counts: (blocks, blocks),
        reference_ms,
    })
}
