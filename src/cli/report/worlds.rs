//! Worlds rendered from models (report/worlds.md): a baked cube of spheres on the cube's
//! edges and corners against their analytic silhouettes, a baked scene seen lat-long against
//! the scene rendered lat-long, and the cost of a bake.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};

use super::{timed, ReportOptions, REPO};
use worldproj::filter::{render_flat_with, BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::shot::{Shot, WorldSpec};
use worldproj::math::geom::{CubeFace, FaceUv};
use worldproj::pipeline::objects::{
    composite, render_objects, FrameCamera, ObjectKey, ObjectOptions, ObjectPath, SceneObject,
};
use worldproj::pipeline::scene_bake::bake_scene;
use worldproj::projection::cube::dir_from_face_uv;
use worldproj::projection::{Flat, View};
use worldproj::scene::Shape;
use worldproj::scheduler::bake_scene_cube;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, Material};
use worldproj::world::{BelowHorizon, World};

fn sampler_of(world: World, bake: usize) -> worldproj::error::Result<Sampler> {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build)
}

fn object(name: &str, shape: Shape, material: Material, position: DVec3) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape,
        material,
        path: ObjectPath::new(&[ObjectKey {
            frame: 1.0,
            position,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        }]),
    }
}

fn lambert(albedo: f32) -> Material {
    Material::Env {
        diffuse: Vec3::splat(albedo),
        specular: Vec3::ZERO,
        roughness: 0.0,
        ior: None,
    }
}

pub(super) fn section(opts: &ReportOptions, reps: usize) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# Worlds rendered from models\n")?;
    writeln!(
        md,
        "Written by `worldproj report --only worlds` on {} threads. A scene is rendered into \
         the six 90-degree faces of a cube from its centre (`pipeline::scene_bake`), each face \
         the objects renderer composited over the sky.\n",
        rayon::current_num_threads()
    )?;
    edges(&mut md)?;
    lat_long(opts, &mut md)?;
    cost(reps, &mut md)?;
    Ok(md)
}

/// Spheres centred on cube edges and corners under a constant sky, against their analytic
/// silhouettes, texel by texel.
fn edges(md: &mut String) -> Result<()> {
    writeln!(
        md,
        "## Spheres on the cube's edges and corners\n\nSeven Lambertian spheres (radius 0.5 \
         at 4 m) centred on the directions of three cube edges and four corners, under a \
         constant sky, so each shows its albedo exactly. A texel is covered in the bake when \
         its colour is nearer the sphere's than the sky's, and analytically when its centre's \
         direction is within the sphere's angular radius. For the texels where the two \
         disagree: how far their direction is from the silhouette, in texels (the texel's \
         own angular size).\n"
    )?;
    writeln!(
        md,
        "| face edge | texels inside | disagreeing | farthest from the silhouette | goal |\n\
         | ---: | ---: | ---: | ---: | --- |"
    )?;
    let sky = sampler_of(World::Function(Arc::new(|_| Vec3::ONE)), 64)?;
    let base = sky.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let env = Environment::new(&sky, &diffuse);
    let dirs = [
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::new(0.0, -1.0, 1.0),
        DVec3::new(-1.0, 0.0, -1.0),
        DVec3::new(1.0, 1.0, 1.0),
        DVec3::new(-1.0, -1.0, 1.0),
        DVec3::new(1.0, -1.0, -1.0),
        DVec3::new(-1.0, 1.0, -1.0),
    ];
    let (dist, radius) = (4.0, 0.5);
    let albedo = |k: usize| 0.1 + 0.12 * k as f32;
    let objects: Vec<SceneObject> = dirs
        .iter()
        .enumerate()
        .map(|(k, d)| {
            object(
                &format!("s{k}"),
                Shape::Sphere { radius },
                lambert(albedo(k)),
                d.normalize() * dist,
            )
        })
        .collect();
    let alpha = (radius / dist).asin();
    for size in [64usize, 256] {
        let cube = bake_scene(&objects, &env, DVec3::ZERO, 1.0, size)?;
        let (mut inside, mut wrong, mut farthest) = (0usize, 0usize, 0.0f64);
        for face in CubeFace::ALL {
            let img = &cube.faces[face.index()];
            for j in 0..size {
                for i in 0..size {
                    let uv = DVec2::new(
                        (i as f64 + 0.5) / size as f64,
                        (j as f64 + 0.5) / size as f64,
                    );
                    let d = dir_from_face_uv(FaceUv { face, uv });
                    let next = dir_from_face_uv(FaceUv {
                        face,
                        uv: uv + DVec2::new(1.0 / size as f64, 0.0),
                    });
                    let texel = d.angle_between(next);
                    let c = img.pixels[j * size + i];
                    for (k, s) in dirs.iter().enumerate() {
                        let angle = d.angle_between(s.normalize());
                        let want = angle < alpha;
                        let got =
                            (c.x - albedo(k)).abs() < (c.x - 1.0).abs() && angle < alpha + 0.2;
                        inside += want as usize;
                        if want != got {
                            wrong += 1;
                            farthest = farthest.max((angle - alpha).abs() / texel);
                        }
                    }
                }
            }
        }
        writeln!(
            md,
            "| {size} | {inside} | {wrong} | {farthest:.2} texel | within one |"
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// A scene baked and seen lat-long, against the scene rendered lat-long.
fn lat_long(opts: &ReportOptions, md: &mut String) -> Result<()> {
    let sky = World::Function(Arc::new(|d: DVec3| {
        let sun = (d.dot(DVec3::new(0.4, 0.6, -0.7).normalize()) - 0.9).max(0.0) * 40.0;
        Vec3::new(
            (0.4 + 0.3 * d.y + sun) as f32,
            (0.5 + 0.3 * d.y + sun) as f32,
            (0.8 + 0.2 * d.y + sun) as f32,
        )
    }));
    let sky = sampler_of(sky, 256)?;
    let base = sky.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let env = Environment::new(&sky, &diffuse);
    let objects = vec![
        object(
            "ground",
            Shape::Plane {
                size: DVec2::new(12.0, 12.0),
            },
            lambert(0.6),
            DVec3::new(0.0, -1.0, 0.0),
        ),
        object(
            "mirror",
            Shape::Sphere { radius: 0.7 },
            Material::Env {
                diffuse: Vec3::ZERO,
                specular: Vec3::splat(0.9),
                roughness: 0.0,
                ior: None,
            },
            DVec3::new(2.5, 0.0, -0.5),
        ),
        object(
            "matte",
            Shape::Sphere { radius: 0.6 },
            lambert(0.8),
            DVec3::new(-1.5, 0.4, -2.0),
        ),
        object(
            "glass",
            Shape::Sphere { radius: 0.5 },
            Material::Glass {
                ior: 1.5,
                tint: Vec3::ONE,
                mode: worldproj::shading::GlassMode::Traced,
            },
            DVec3::new(0.0, 0.2, 2.5),
        ),
    ];
    let centre = DVec3::new(0.0, 0.3, 0.0);
    let (w, h) = if opts.quick { (256, 128) } else { (512, 256) };
    let lat = View::new(Flat::Equirect, DMat3::IDENTITY);
    let bg = render_flat_with(&sky, &lat, w, h)?;
    let camera_at = move |_t: f64| {
        Ok(FrameCamera {
            view: lat,
            eye: centre,
        })
    };
    let o = ObjectOptions::default();
    let near = render_objects(&objects, &env, &camera_at, 1.0, None, w, h, None, &o)?;
    let direct = composite(&bg, &near);
    writeln!(
        md,
        "## A baked scene seen lat-long ({w}x{h})\n\nA ground, a mirror, a matte and a glass \
         ball around the centre under a sky with a sun. The reference renders the scene \
         directly through a lat-long camera at the centre; the bake renders it into a cube, \
         which the lat-long view then reads by EWA (two resamplings where the reference has \
         one). PSNR after Reinhard over the whole frame, and the largest channel difference; \
         the last row bakes from 20 cm off the centre, for scale.\n"
    )?;
    writeln!(
        md,
        "| cube face edge | PSNR | largest difference |\n| ---: | ---: | ---: |"
    )?;
    let tone = |c: Vec3| c / (Vec3::ONE + c);
    for (size, off) in [(128usize, 0.0), (256, 0.0), (512, 0.0), (256, 0.2)] {
        let cube = bake_scene(&objects, &env, centre + DVec3::X * off, 1.0, size)?;
        let baked = sampler_of(
            World::Cube {
                cube,
                below: BelowHorizon::Error,
            },
            size,
        )?;
        let img = render_flat_with(&baked, &lat, w, h)?;
        let (mut se, mut worst) = (0.0f64, 0.0f32);
        for (a, b) in img.pixels.iter().zip(&direct.pixels) {
            let d = (tone(*a) - tone(*b)).abs();
            se += d.length_squared() as f64 / 3.0;
            worst = worst.max(d.max_element());
        }
        let psnr = 10.0 * ((w * h) as f64 / se).log10();
        let label = if off > 0.0 {
            format!("{size}, baked 20 cm off the centre")
        } else {
            size.to_string()
        };
        writeln!(md, "| {label} | {psnr:.1} dB | {worst:.4} |")?;
    }
    writeln!(md)?;
    Ok(())
}

/// The bake of shots/scene_world.ron: its sky's preparation, its objects and six faces.
fn cost(reps: usize, md: &mut String) -> Result<()> {
    let path = Path::new(REPO).join("shots/scene_world.ron");
    let shot = Shot::load(&path)?;
    let WorldSpec::Scene(scene) = &shot.world else {
        anyhow::bail!("{}: not a Scene world", path.display());
    };
    let (ms, _) = timed(reps.min(3), || {
        bake_scene_cube(&shot, scene, &FilterOptions::default(), 1.0)
    })?;
    writeln!(
        md,
        "## The cost of a bake\n\n`worldproj bake shots/scene_world.ron` (four objects, the \
         sunset HDRI as sky, faces of {0}x{0}): {ms:.0} ms, the fastest of {1}, for the sky's \
         pyramid and diffuse map and the six faces.\n",
        scene.size,
        reps.min(3)
    )?;
    Ok(())
}
