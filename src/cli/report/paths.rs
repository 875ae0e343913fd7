//! Step 12's figures: objects that see and shadow each other (`light_paths:`) and shadows on
//! catchers, each against a brute force, and what they cost in a frame (paths.md).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use glam::DVec2;

use super::{timed, timed_together, ReportOptions, REPO};
use worldproj::filter::{BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::shot::Shot;
use worldproj::io::spec::{load_world, WorldSource};
use worldproj::pipeline::shadows::shadow_layer;
use worldproj::scene::{closest_hit, Instance};
use worldproj::scheduler::Job;
use worldproj::shading::diffuse::{DiffuseMap, DiffuseMethod};
use worldproj::shading::occlusion::{ratio, WorldLight, LIGHT_EDGE};
use worldproj::shading::{Environment, LightPaths, Material};
use worldproj::validation::paths::{glass_under_a_sun, mirror_beside_matte, sun_world};
use worldproj::validation::shadows::{frame_to_frame, unhidden_irradiance, Flicker};
use worldproj::world::World;

pub fn section(opts: &ReportOptions, reps: usize) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# Light paths and shadows\n")?;
    writeln!(
        md,
        "Written by `worldproj report --only paths`{}. Near objects see each other in their \
         reflections and refractions (`bounces`), hide the world's light from each other \
         (`occlusion`) and from catchers (the shadow layer); the model is visibility only, \
         the world at infinity ([shots.md](../docs/shots.md#light_paths)). Every figure is \
         against a brute force that shares no shading code with the renderer.\n",
        if opts.quick { " --quick" } else { "" }
    )?;
    catcher(opts, &mut md)?;
    flicker(&mut md)?;
    cases(opts, &mut md)?;
    cost(opts, reps, &mut md)?;
    Ok(md)
}

/// The shadow layer of `plate_shadows` against the brute force at every pixel.
fn catcher(opts: &ReportOptions, md: &mut String) -> Result<()> {
    let frame = 12;
    let mut shot = Shot::load(&Path::new(REPO).join("shots/plate_shadows.ron"))?;
    (shot.width, shot.height) = if opts.quick { (96, 54) } else { (240, 135) };
    let job = Job::new(shot, &[frame], true)?;
    let env = job.environment().expect("the shot has objects");
    let light = WorldLight::of(env.sampler);
    let place = |objects: &[worldproj::pipeline::objects::SceneObject]| -> Vec<Instance> {
        objects
            .iter()
            .enumerate()
            .map(|(i, o)| Instance::new(o.shape.clone(), i, &o.path.at(frame as f64)))
            .collect()
    };
    let (catchers, blockers) = (place(&job.catchers), place(&job.objects));
    let cam = job.frame_camera(frame as f64)?;
    let (w, h) = (job.shot.width, job.shot.height);
    let (ms, layer) = timed(1, || {
        Ok(shadow_layer(
            &catchers, &blockers, &light, &cam.view, cam.eye, w, h,
        ))
    })?;
    // The brute force over the same level's texels, a visibility ray each: the pyramid's
    // level of LIGHT_EDGE texels a face.
    let pyramid = env.sampler.pyramid().expect("EWA keeps a pyramid");
    let level = pyramid
        .levels
        .iter()
        .find(|l| l.size == LIGHT_EDGE)
        .expect("the courtyard's pyramid has a level of 32");
    let mut errors = vec![];
    let mut shadowed = 0;
    for y in 0..h {
        for x in 0..w {
            let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
            let Some(d) = cam.view.dir_from_uv(uv) else {
                continue;
            };
            let Some(hit) = closest_hit(&catchers, cam.eye, d.normalize()) else {
                continue;
            };
            let total = unhidden_irradiance(level, hit.point, hit.normal, &[]);
            let open = unhidden_irradiance(level, hit.point, hit.normal, &blockers);
            let truth = ratio(total, total - open);
            let e = (layer[y * w + x] - truth).abs().max_element() as f64;
            shadowed += (truth.min_element() < 0.99) as usize;
            errors.push(e);
        }
    }
    errors.sort_by(f64::total_cmp);
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let p99 = errors[(errors.len() * 99 / 100).min(errors.len() - 1)];
    writeln!(md, "## Shadows on a catcher\n")?;
    writeln!(
        md,
        "`plate_shadows` frame {frame} at {w}x{h}: the shadow layer (per pixel, the share of \
         the world's light on the catcher that the objects leave) against the brute force at \
         every pixel's centre: the sum over every texel of the world's {LIGHT_EDGE}-texel \
         level, a closest-hit visibility ray each (`validation::shadows`). Goal: mean absolute \
         error at most 0.01, 99th percentile at most 0.05.\n"
    )?;
    writeln!(
        md,
        "| catcher pixels | of them in shadow | mean abs. error | 99th percentile | max | layer time |"
    )?;
    writeln!(md, "| --- | --- | --- | --- | --- | --- |")?;
    writeln!(
        md,
        "| {} | {shadowed} | {mean:.5} | {p99:.4} | {:.4} | {ms:.0} ms |\n",
        errors.len(),
        errors.last().copied().unwrap_or(0.0)
    )?;
    Ok(())
}

/// `world` prepared for EWA, baked at `bake` texels a face where it is flat, with its
/// diffuse map.
fn prepared(world: World, bake: usize) -> Result<(Sampler, DiffuseMap)> {
    let build = BuildOptions {
        bake_size: Some(bake),
        ..BuildOptions::default()
    };
    let sampler = Sampler::with_build(world, Filter::Ewa, FilterOptions::default(), &build)?;
    let base = sampler.pyramid().expect("EWA keeps a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    Ok((sampler, diffuse))
}

/// The two cases of `validation::paths`.
fn cases(opts: &ReportOptions, md: &mut String) -> Result<()> {
    let world = load_world(&WorldSource::new(opts.hdri.clone()), &|_, _| Ok(()))?;
    let (sampler, diffuse) = prepared(world, 128)?;
    let env = Environment::new(&sampler, &diffuse);
    let n = if opts.quick { 4 } else { 8 };
    let (w, h) = if opts.quick { (64, 32) } else { (96, 48) };
    let c = mirror_beside_matte(&env, w, h, n)?;
    writeln!(md, "## A Lambertian ball beside a mirror ball\n")?;
    writeln!(
        md,
        "Two balls of radius 0.5, 0.3 m apart, in the report's HDRI, at {w}x{h} \
         (`validation::paths::mirror_beside_matte`), against `objects_reference` with {n}x{n} \
         samples a pixel ({:.1} s). Goals: the Lambertian ball's side facing the mirror \
         ({} pixels) at most 2% mean relative error; the mirror's pixels that see the \
         Lambertian ball ({} pixels) at least 30 dB.\n",
        c.reference_ms / 1e3,
        c.counts.0,
        c.counts.1
    )?;
    writeln!(md, "| light_paths | facing side: mean relative error | mirror seeing the ball: PSNR | objects level |")?;
    writeln!(md, "| --- | --- | --- | --- |")?;
    for (name, j) in [
        ("(bounces: 2, occlusion: true), the default", c.ours),
        (
            "(bounces: 0, occlusion: false), the paper's approximation",
            c.paper,
        ),
    ] {
        writeln!(
            md,
            "| {name} | {:.2}% | {:.1} dB | {:.0} ms |",
            j.relative * 100.0,
            j.second,
            j.ms
        )?;
    }
    let (w, h) = if opts.quick { (64, 64) } else { (96, 96) };
    let (sun_sampler, sun_diffuse) = prepared(sun_world(), 256)?;
    let g = glass_under_a_sun(&Environment::new(&sun_sampler, &sun_diffuse), w, h, n)?;
    writeln!(md, "\n## A glass ball under a sun\n")?;
    writeln!(
        md,
        "A glass ball (ior 1.5) under a sun 6 degrees across, 500 times the sky, 57 degrees \
         off the view axis, where its rays look after two inner reflections \
         (`validation::paths::glass_under_a_sun`), at {w}x{h}, against `objects_reference` \
         ({n}x{n} samples, every exit summed until the light inside is under 1e-6), over the \
         {} 3x3 blocks of pixels inside the ball. Paths end by what they may still carry \
         (`shading::glass::path_floor`).\n",
        g.counts.0
    )?;
    writeln!(
        md,
        "| blocks more than 15% dark | darkest block | mean relative error |"
    )?;
    writeln!(md, "| --- | --- | --- |")?;
    writeln!(
        md,
        "| {} | {:.1}% | {:.2}% |\n",
        g.ours.dark,
        g.ours.second * 100.0,
        g.ours.relative * 100.0
    )?;
    Ok(())
}

/// Flicker: a ball standing still on a catcher while the camera walks past it, five frames
/// at 192x108 with no shutter; at the points of a 41 x 41 lattice of the ground 10 cm apart,
/// read from each frame's shadow layer where that frame's camera sees them (bilinearly), the
/// largest change from one frame to the next. Points where the shadow changes by more than
/// 0.02 a pixel (its edges) are left out, as in `tests/shadows.rs`, which asserts the goal.
fn flicker(md: &mut String) -> Result<()> {
    const SLOPE: f32 = 0.02;
    let (w, h) = (192usize, 108usize);
    let hdri = Path::new(REPO).join("assets/hdri/courtyard.exr");
    let text = format!(
        "Shot(name: \"walk\", world: File(path: {:?}, projection: equirect),
          camera: (lens: Perspective(fov: 60), keys: [
            (frame: 1, position: (-0.3, 1.2, 3.0), pitch: -20),
            (frame: 2, position: (-0.15, 1.2, 3.0), pitch: -20),
            (frame: 3, position: (0.0, 1.2, 3.0), pitch: -20),
            (frame: 4, position: (0.15, 1.2, 3.0), pitch: -20),
            (frame: 5, position: (0.3, 1.2, 3.0), pitch: -20)]),
          resolution: ({w}, {h}), frames: (1, 5), output: \"walk.{{frame}}.exr\",
          objects: [
            (name: \"ground\", shape: Plane(size: (40.0, 40.0)), material: Catcher,
             keys: [(frame: 1, position: (0.0, -0.5, 0.0))]),
            (name: \"ball\", shape: Sphere(radius: 0.5), material: Env(diffuse: (0.7, 0.7, 0.7)),
             keys: [(frame: 1, position: (0.0, 0.0, 0.0))]),
          ])",
        hdri.to_string_lossy()
    );
    let shot = Shot::parse(&Path::new(REPO).join("walk.ron"), &text)?;
    let frames: Vec<i64> = (1..=5).collect();
    let job = Job::new(shot, &frames, true)?;
    let mut seen_by = vec![];
    for &f in &frames {
        let frame = job.render_frame(f, true)?;
        let shadow = frame
            .layers
            .and_then(|l| l.objects.shadow)
            .ok_or_else(|| anyhow::anyhow!("frame {f} has no shadow layer"))?;
        let red: Vec<f32> = shadow.iter().map(|v| v.x).collect();
        seen_by.push((job.frame_camera(f as f64)?, red));
    }
    let frames: Vec<_> = seen_by
        .iter()
        .map(|(cam, red)| (&cam.view, cam.eye, red.as_slice()))
        .collect();
    let Flicker {
        worst,
        points,
        shaded,
    } = frame_to_frame(&frames, w, h, -0.5, SLOPE);
    writeln!(md, "## No flicker\n")?;
    writeln!(
        md,
        "A ball (radius 0.5) standing still on a catcher while the camera walks past it, \
         0.15 m a frame, five frames at {w}x{h} without a shutter. At the points of a \
         41 x 41 lattice of the ground 10 cm apart, read from each frame's `shadow` layer \
         where that frame's camera sees them, the largest change from one frame to the next; \
         points where the shadow changes by more than {SLOPE} a pixel (its edges) are left \
         out, as in `tests/shadows.rs`. Goal: under 0.002.\n"
    )?;
    writeln!(
        md,
        "| points | of them in shadow | largest change frame to frame |"
    )?;
    writeln!(md, "| --- | --- | --- |")?;
    writeln!(md, "| {points} | {shaded} | {worst:.5} |\n")?;
    Ok(())
}

/// The default shot's frame with its catcher, occlusion and two bounces against the same
/// frame with neither, side by side.
fn cost(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let frame = 12;
    let (w, h) = if opts.quick { (320, 180) } else { (1280, 720) };
    let mut full = Shot::load(&Path::new(REPO).join("shots/courtyard_objects.ron"))?;
    (full.width, full.height) = (w, h);
    let mut plain = full.clone();
    plain.light_paths = LightPaths::NONE;
    plain.objects.retain(|o| o.material != Material::Catcher);
    let jobs = [
        Job::new(full, &[frame], true)?,
        Job::new(plain, &[frame], true)?,
    ];
    let (ms, frames) = timed_together(reps.min(2), 2, |k| jobs[k].render_frame(frame, true))?;
    let changed = frames[0]
        .image
        .pixels
        .iter()
        .zip(&frames[1].image.pixels)
        .filter(|(a, b)| (**a - **b).abs().max_element() > 1e-3 * b.max_element().max(1e-3))
        .count();
    writeln!(md, "## Cost\n")?;
    writeln!(
        md,
        "The default shot (`courtyard_objects`) frame {frame} at {w}x{h} with its shutter, \
         rendered whole (background, objects, shadow layer, composite), the fastest of {} \
         runs each, the two alternating. Goal: at most 3x.\n",
        reps.clamp(1, 2)
    )?;
    writeln!(md, "| frame | time | against the plain frame |")?;
    writeln!(md, "| --- | --- | --- |")?;
    writeln!(
        md,
        "| a catcher, `light_paths: (bounces: 2, occlusion: true)` | {:.0} ms | {:.2}x |",
        ms[0],
        ms[0] / ms[1]
    )?;
    writeln!(
        md,
        "| no catcher, `light_paths: (bounces: 0, occlusion: false)` | {:.0} ms | 1x |",
        ms[1]
    )?;
    writeln!(
        md,
        "\n{changed} of {} pixels differ by more than 0.1% between the two.\n",
        w * h
    )?;
    Ok(())
}
