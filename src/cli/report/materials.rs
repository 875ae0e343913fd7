//! The step-7 materials in the objects report: a glass sphere, traced and bent, against the
//! sphere's exact optics; the cost of a glass frame against a mirror frame; cheap chrome with
//! highlights on a curved mesh against brute force.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use glam::{DMat3, DVec3, Vec3};

use super::objects::{psnr_masked, render_one, sphere_object};
use super::{timed, timed_together, ReportOptions, REPO};
use worldproj::filter::{render_flat_with, Filter, FilterOptions, Sampler};
use worldproj::io::image_file::read_image;
use worldproj::io::shot::Shot;
use worldproj::pipeline::objects::composite;
use worldproj::projection::{Flat, View};
use worldproj::projection::{LensOptions, ProjectionKind};
use worldproj::scheduler::Job;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::glass::MAX_INTERNAL_BOUNCES;
use worldproj::shading::{Environment, GlassMode, Material};
use worldproj::validation::objects::{
    glass_sphere_radiance, level_error, objects_reference, sphere_reference, RefSphere,
};
use worldproj::world::{Interp, World};

const IOR: f64 = 1.5;

fn glass(mode: GlassMode) -> Material {
    Material::Glass {
        ior: IOR,
        tint: Vec3::ONE,
        mode,
    }
}

fn mirror() -> Material {
    Material::Env {
        diffuse: Vec3::ZERO,
        specular: Vec3::ONE,
        roughness: 0.0,
        ior: None,
    }
}

fn perspective(fov: f64, w: usize, h: usize) -> worldproj::error::Result<View> {
    let lens = LensOptions {
        fov: Some(fov),
        ..LensOptions::default()
    };
    Ok(View::new(
        ProjectionKind::Perspective.flat(&lens, w as f64 / h as f64)?,
        DMat3::IDENTITY,
    ))
}

pub(super) fn section(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    glass_sphere(opts, reps, md)?;
    glass_cost(reps, md)?;
    chrome(opts, reps, md)?;
    Ok(())
}

/// A glass sphere in front of the HDRI, traced and bent, against the exact optics of a
/// sphere supersampled over the pixel.
fn glass_sphere(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let (w, h) = if opts.quick { (240, 136) } else { (480, 270) };
    let world = World::Flat {
        image: read_image(&opts.hdri)?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let sampler = Sampler::new(world.clone(), Filter::Ewa, FilterOptions::default())?;
    let base = sampler.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let env = Environment::new(&sampler, &diffuse);
    let view = perspective(30.0, w, h)?;
    let sphere = RefSphere {
        centre: DVec3::new(0.0, 0.0, -5.0),
        radius: 1.0,
    };
    let n_ref = if opts.quick { 6 } else { 12 };
    let lookup = |d: DVec3| world.sample(d, Interp::Bilinear).unwrap_or(Vec3::ZERO);
    let t0 = Instant::now();
    let reference = sphere_reference(&view, DVec3::ZERO, w, h, n_ref, sphere, &|d, n| {
        glass_sphere_radiance(d, n, IOR, Vec3::ONE, MAX_INTERNAL_BOUNCES, &lookup)
    });
    let ref_s = t0.elapsed().as_secs_f64();
    writeln!(
        md,
        "## Glass against the sphere's exact optics ({w}x{h}, perspective 30 degrees, a \
         sphere of radius 1 at 5 m, ior {IOR})\n"
    )?;
    writeln!(
        md,
        "The reference (`validation::objects::glass_sphere_radiance`) does not trace: by the \
         sphere's symmetry every inner chord meets the surface at the refraction angle, so \
         the ray that leaves after k inner reflections is the view ray turned by \
         2(theta_i - theta_t) + k(pi - 2 theta_t) in the plane of incidence, weighted \
         (1 - R)^2 R^k with R from Fresnel's sine and tangent form, plus R of the outer \
         reflection (k up to {MAX_INTERNAL_BOUNCES}). {n_ref}x{n_ref} jittered samples a \
         pixel over the pixel filter, each a bilinear lookup of the lat-long source per \
         direction ({ref_s:.1} s). `traced` follows the ray through the sphere with ray \
         differentials, each exit an EWA lookup; `bent` refracts once and looks the world up \
         (the paper's impression of refraction). PSNR after Reinhard over interior pixels; \
         times side by side in one run.\n"
    )?;
    let variants = [
        ("mirror (for the cost)", mirror()),
        ("glass, traced", glass(GlassMode::Traced)),
        ("glass, bent", glass(GlassMode::Bent)),
    ];
    let (times, layers) = timed_together(reps, variants.len(), |k| {
        render_one(
            &sphere_object(1.0, sphere.centre, variants[k].1.clone()),
            &env,
            view,
            w,
            h,
        )
    })?;
    writeln!(
        md,
        "| material | PSNR against the exact sphere | goal | objects level |"
    )?;
    writeln!(md, "| --- | ---: | --- | ---: |")?;
    for (k, (name, _)) in variants.iter().enumerate() {
        let (psnr, count) = psnr_masked(&layers[k].colour, &reference.colour, &reference.interior);
        let (figure, goal) = match k {
            0 => ("(not glass)".to_string(), ""),
            1 => (format!("{psnr:.1} dB ({count} px)"), "at least 40 dB"),
            _ => (format!("{psnr:.1} dB ({count} px)"), "(an approximation)"),
        };
        writeln!(md, "| {name} | {figure} | {goal} | {:.1} ms |", times[k])?;
    }
    writeln!(md)?;
    Ok(())
}

/// A whole frame at 1280x720 with a glass sphere against the same frame with a mirror
/// sphere: background, objects level and composite.
fn glass_cost(reps: usize, md: &mut String) -> Result<()> {
    let (w, h) = (1280, 720);
    let world = World::Flat {
        image: read_image(&Path::new(REPO).join("assets/hdri/courtyard.exr"))?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let sampler = Sampler::new(world, Filter::Ewa, FilterOptions::default())?;
    let base = sampler.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let env = Environment::new(&sampler, &diffuse);
    let view = perspective(50.0, w, h)?;
    let centre = DVec3::new(0.0, 0.0, -4.0);
    let variants = [
        ("mirror sphere", mirror()),
        ("glass sphere, traced", glass(GlassMode::Traced)),
        ("glass sphere, bent", glass(GlassMode::Bent)),
    ];
    let (times, _) = timed_together(reps, variants.len(), |k| {
        let bg = render_flat_with(&sampler, &view, w, h)?;
        let obj = sphere_object(1.0, centre, variants[k].1.clone());
        let fg = render_one(&obj, &env, view, w, h)?;
        let covered = fg.alpha.iter().filter(|&&a| a > 0.0).count();
        Ok((composite(&bg, &fg), covered))
    })?;
    let (bg_ms, _) = timed(reps, || render_flat_with(&sampler, &view, w, h))?;
    writeln!(
        md,
        "## The cost of glass ({w}x{h}, perspective 50 degrees, a sphere of radius 1 at 4 m \
         in the courtyard)\n\nA whole frame: the background, the objects level and the \
         composite, the variants side by side in one run; the background alone takes \
         {bg_ms:.1} ms.\n"
    )?;
    writeln!(md, "| frame | time | against the mirror frame | goal |")?;
    writeln!(md, "| --- | ---: | ---: | --- |")?;
    for (k, (name, _)) in variants.iter().enumerate() {
        let goal = if k == 1 { "at most 2x" } else { "" };
        writeln!(
            md,
            "| {name} | {:.1} ms | {:.2}x | {goal} |",
            times[k],
            times[k] / times[0]
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// Cheap chrome with highlights on Suzanne (shots/chrome_robot.ron, a still frame) against
/// brute force.
fn chrome(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let frame = 12;
    let path = Path::new(REPO).join("shots/chrome_robot.ron");
    let job = Job::new(Shot::load(&path)?, &[frame], true)?;
    let (w, h) = (job.shot.width, job.shot.height);
    let env = job.environment().expect("the shot has objects");
    let camera_at = |t: f64| job.frame_camera(t);
    let f = frame as f64;
    let o = worldproj::pipeline::objects::ObjectOptions {
        light_paths: job.shot.light_paths,
        ..worldproj::pipeline::objects::ObjectOptions::default()
    };
    let (ms, ours) = timed(reps.min(3), || {
        worldproj::pipeline::objects::render_objects(
            &job.objects,
            &env,
            &camera_at,
            f,
            None,
            w,
            h,
            None,
            &o,
        )
    })?;
    let n = if opts.quick { 4 } else { 8 };
    let t0 = Instant::now();
    let reference = objects_reference(
        &job.objects,
        &env,
        &camera_at,
        f,
        None,
        w,
        h,
        n,
        job.shot.light_paths,
    )?;
    let ref_s = t0.elapsed().as_secs_f64();
    let e = level_error(&ours.colour, &ours.alpha, &reference);
    writeln!(
        md,
        "## Cheap chrome against brute force\n\nshots/chrome_robot.ron, frame {frame} without \
         its shutter, {w}x{h}: a chrome Suzanne and a chrome ball, the preset table, \
         highlights from a sun and a point light. The renderer filters the table over each \
         pixel's reflection cone in 1-D and each highlight over the pixel; the reference \
         takes {n}x{n} jittered samples a pixel, each shaded at its point by the materials' \
         definitions (`validation::materials`) ({ref_s:.1} s). PSNR after Reinhard of the premultiplied objects level.\n"
    )?;
    writeln!(
        md,
        "| objects level | PSNR | interior PSNR | goal | alpha mean abs. error | time |\n\
         | --- | ---: | ---: | --- | ---: | ---: |"
    )?;
    writeln!(
        md,
        "| chrome, filtered | {:.1} dB ({} px) | {:.1} dB ({} px) | at least 40 dB | {:.4} ({} px) | {ms:.1} ms |\n",
        e.psnr, e.pixels, e.interior_psnr, e.interior, e.alpha_mae, e.edges
    )?;
    Ok(())
}
