//! Worlds rendered from models (report/worlds.md): a baked cube of spheres on the cube's
//! edges and corners against their analytic silhouettes, a baked scene seen lat-long against
//! the scene rendered lat-long, and the cost of a bake.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use anyhow::Result;
use glam::{DVec3, Vec3};

use super::{timed, ReportOptions, REPO};
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::shot::{Shot, WorldSpec};
use worldproj::pipeline::scene_bake::bake_scene;
use worldproj::scheduler::bake_scene_cube;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, LightPaths};
use worldproj::validation::scenes::{baked_against_direct, ball_scene, EdgeSpheres};
use worldproj::world::World;

fn sampler_of(world: World, bake: usize) -> worldproj::error::Result<Sampler> {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build)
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
/// silhouettes, texel by texel ([`EdgeSpheres::agreement`]).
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
    let spheres = EdgeSpheres::new();
    for size in [64usize, 256] {
        let cube = bake_scene(
            &spheres.objects,
            &env,
            DVec3::ZERO,
            1.0,
            size,
            LightPaths::NONE,
        )?;
        let a = spheres.agreement(&cube);
        writeln!(
            md,
            "| {size} | {} | {} | {:.2} texel | within one |",
            a.inside, a.wrong, a.farthest
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// A scene baked and seen lat-long, against the scene rendered lat-long
/// ([`baked_against_direct`]).
fn lat_long(opts: &ReportOptions, md: &mut String) -> Result<()> {
    let (sky, objects) = ball_scene();
    let sky = sampler_of(World::Function(sky), 256)?;
    let base = sky.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let env = Environment::new(&sky, &diffuse);
    let centre = DVec3::new(0.0, 0.3, 0.0);
    let (w, h) = if opts.quick { (256, 128) } else { (512, 256) };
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
    let bakes = [(128usize, 0.0), (256, 0.0), (512, 0.0), (256, 0.2)];
    let from: Vec<(DVec3, usize)> = bakes
        .iter()
        .map(|&(size, off)| (centre + DVec3::X * off, size))
        .collect();
    let (_, figures) = baked_against_direct(&objects, &env, centre, (w, h), &from)?;
    for (&(size, off), (psnr, worst)) in bakes.iter().zip(figures) {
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
        refuse!("{}: not a Scene world", path.display());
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
