//! The near objects' section: the diffuse map's three methods against brute force, mirror,
//! Lambertian and rough spheres and their silhouettes against supersampled references, and
//! the cost of objects in a frame, with where the time goes.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Result;
use glam::{DMat3, DQuat, DVec2, DVec3, Vec3};

use super::{timed, timed_together, ReportOptions, REPO};
use worldproj::filter::{render_flat_with, FilterOptions, Sampler};
use worldproj::io::image_file::{read_image, Tonemap};
use worldproj::io::shot::Shot;
use worldproj::math::geom::FaceSet;
use worldproj::math::Rng;
use worldproj::pipeline::objects::{
    render_objects, FrameCamera, ObjectKey, ObjectLayers, ObjectOptions, ObjectPath, SceneObject,
};
use worldproj::projection::{equirect_dir, Flat, View};
use worldproj::projection::{LensOptions, ProjectionKind};
use worldproj::scene::bvh::Bvh;
use worldproj::scene::{MeshShape, Shape};
use worldproj::scheduler::Job;
use worldproj::shading::diffuse::{irradiance_brute, DiffuseMap, DiffuseMethod};
use worldproj::shading::{Environment, Material};
use worldproj::validation::metrics::compare;
use worldproj::validation::objects::{
    level_error, lobe_integral, objects_reference, reflect, sphere_reference, RefSphere,
};
use worldproj::validation::reference::render_supersampled;
use worldproj::world::bake::pyramid;
use worldproj::world::sky::Sky;
use worldproj::world::{Interp, World};

fn luminance(c: Vec3) -> f64 {
    (0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z) as f64
}

/// PSNR (peak 1) after Reinhard of `a` against `b` over the pixels `mask` keeps.
pub(super) fn psnr_masked(a: &[Vec3], b: &[Vec3], mask: &[bool]) -> (f64, usize) {
    let t = |c: Vec3| {
        Vec3::new(
            Tonemap::Reinhard.apply(c.x),
            Tonemap::Reinhard.apply(c.y),
            Tonemap::Reinhard.apply(c.z),
        )
    };
    let (mut sq, mut n) = (0.0f64, 0usize);
    for i in 0..a.len() {
        if mask[i] {
            sq += (t(a[i]) - t(b[i])).length_squared() as f64;
            n += 3;
        }
    }
    (-10.0 * (sq / n.max(1) as f64).log10(), n / 3)
}

pub(super) fn sphere_object(radius: f64, centre: DVec3, material: Material) -> SceneObject {
    SceneObject {
        name: "sphere".into(),
        shape: Shape::Sphere { radius },
        material,
        path: ObjectPath::new(&[ObjectKey {
            frame: 1.0,
            position: centre,
            rotation: DQuat::IDENTITY,
            scale: DVec3::ONE,
        }]),
    }
}

fn env(dc: f32, sc: f32, roughness: f64) -> Material {
    Material::Env {
        diffuse: Vec3::splat(dc),
        specular: Vec3::splat(sc),
        roughness,
        ior: None,
    }
}

pub(super) fn render_one(
    obj: &SceneObject,
    env: &Environment,
    view: View,
    w: usize,
    h: usize,
) -> worldproj::error::Result<ObjectLayers> {
    let cam = move |_t: f64| {
        Ok(FrameCamera {
            view,
            eye: DVec3::ZERO,
        })
    };
    render_objects(
        std::slice::from_ref(obj),
        env,
        &cam,
        1.0,
        None,
        w,
        h,
        None,
        &ObjectOptions::default(),
    )
}

/// The 64 x 32 grid of normals (equirect pixel centres) the diffuse map is judged at.
fn normal_grid() -> Vec<DVec3> {
    let (w, h) = (64, 32);
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            equirect_dir((x + 0.5) / w as f64, (y + 0.5) / h as f64)
                .normalize()
                .val()
        })
        .collect()
}

pub(super) fn section(opts: &ReportOptions, reps: usize) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# Near objects\n")?;
    writeln!(
        md,
        "Written by `worldproj report --only objects` on {} threads ({}). Timings are the \
         fastest of the repetitions, measured side by side in one run.\n",
        rayon::current_num_threads(),
        if opts.quick {
            "quick sizes"
        } else {
            "full sizes"
        }
    )?;
    diffuse_table(opts, reps, &mut md)?;
    spheres(opts, reps, &mut md)?;
    moving(opts, reps, &mut md)?;
    super::materials::section(opts, reps, &mut md)?;
    speed(opts, reps, &mut md)?;
    Ok(md)
}

/// D by each method against brute force over the full-resolution cube.
fn diffuse_table(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let edge = if opts.quick { 256 } else { 1024 };
    writeln!(
        md,
        "## The diffuse illumination map D\n\nEach world is baked into a cube of {edge}^2 faces \
         (as the renderer bakes it); D(n) = (1/pi) sum L max(0, n.w) dw over every texel of that \
         cube is the reference, at the 64 x 32 grid of normals of an equirect map's pixel \
         centres. Errors are of luminance, through each method's lookup (`DiffuseMap::eval`). \
         Time is one map's computation from the cube.\n"
    )?;
    writeln!(
        md,
        "| world | method | max rel. error | mean rel. error | time |"
    )?;
    writeln!(md, "| --- | --- | ---: | ---: | ---: |")?;
    let mut worlds: Vec<(String, World)> = vec![];
    for name in ["courtyard.exr", "sunset.exr"] {
        let path = Path::new(REPO).join("assets/hdri").join(name);
        worlds.push((
            name.into(),
            World::Flat {
                image: read_image(&path)?,
                view: View::new(Flat::Equirect, DMat3::IDENTITY),
            },
        ));
    }
    let sky = Sky::default();
    worlds.push((
        "procedural sky with sun".into(),
        World::Function(Arc::new(move |d| sky.radiance(d))),
    ));
    let normals = normal_grid();
    for (name, world) in &worlds {
        let cube = pyramid(world, edge, FaceSet::ALL, 0);
        let base = cube.base();
        let t0 = Instant::now();
        let reference: Vec<f64> = {
            use rayon::prelude::*;
            normals
                .par_iter()
                .map(|&n| luminance(irradiance_brute(base, n)))
                .collect()
        };
        let ref_ms = t0.elapsed().as_secs_f64() * 1e3;
        // Brute force of a whole 32^2 map costs its 6 x 32^2 normals at the reference's rate.
        let brute_ms = ref_ms * (6.0 * 32.0 * 32.0) / normals.len() as f64;
        writeln!(
            md,
            "| {name} | brute force (the reference) | 0 | 0 | {:.0} ms (from the reference's rate) |",
            brute_ms
        )?;
        for (label, method) in [
            ("SH9", DiffuseMethod::Sh9),
            ("direct (default)", DiffuseMethod::Direct),
        ] {
            let (ms, map) = timed(reps.min(3), || Ok(DiffuseMap::compute(base, method, 32)))?;
            let (mut max, mut sum) = (0.0f64, 0.0f64);
            for (n, r) in normals.iter().zip(&reference) {
                let e = (luminance(map.eval(*n)) - r).abs() / r.abs().max(1e-12);
                max = max.max(e);
                sum += e;
            }
            writeln!(
                md,
                "| {name} | {label} | {:.3}% | {:.4}% | {ms:.1} ms |",
                100.0 * max,
                100.0 * sum / normals.len() as f64
            )?;
        }
    }
    writeln!(md)?;
    Ok(())
}

/// Mirror, Lambertian and rough spheres in front of the HDRI against supersampled references.
fn spheres(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let (w, h) = if opts.quick { (240, 136) } else { (480, 270) };
    let world = World::Flat {
        image: read_image(&opts.hdri)?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let sampler = Sampler::new(
        world.clone(),
        worldproj::filter::Filter::Ewa,
        FilterOptions::default(),
    )?;
    let base = sampler.pyramid().expect("EWA has a pyramid").base();
    let diffuse = DiffuseMap::compute(base, DiffuseMethod::default(), 32);
    let e = Environment::new(&sampler, &diffuse);
    let lens = LensOptions {
        fov: Some(30.0),
        ..LensOptions::default()
    };
    let view = View::new(
        ProjectionKind::Perspective.flat(&lens, w as f64 / h as f64)?,
        DMat3::IDENTITY,
    );
    let sphere = RefSphere {
        centre: DVec3::new(0.0, 0.0, -5.0),
        radius: 1.0,
    };
    let lookup = |d: DVec3| world.sample(d, Interp::Bilinear).unwrap_or(Vec3::ZERO);
    let n_ref = if opts.quick { 6 } else { 10 };
    writeln!(
        md,
        "## Spheres in front of {} ({w}x{h}, perspective 30 degrees, a sphere of radius 1 at 5 m)\n",
        opts.hdri.file_name().map_or("the HDRI".into(), |f| f.to_string_lossy())
    )?;
    writeln!(
        md,
        "References: {n_ref}x{n_ref} jittered samples per pixel over the pixel filter, each \
         with its own textbook ray-sphere hit, coloured by a bilinear lookup of the lat-long \
         source in the reflected direction (mirror), by brute-force irradiance over the baked \
         cube at the pixel centre's normal (Lambertian), or by a 12x12-sample integral of the \
         lobe around each reflected direction (rough). PSNR is after Reinhard, over interior \
         pixels (every reference sample on the sphere).\n"
    )?;
    // The background against its own reference, for scale.
    let (bg_ms, bg) = timed(reps, || render_flat_with(&sampler, &view, w, h))?;
    let bg_ref = render_supersampled(&view, w, h, n_ref, 3, &|d| {
        world.sample(d, Interp::Bilinear)
    })?;
    let bg_fig = compare(&bg, &bg_ref, Some(Tonemap::Reinhard))?;
    writeln!(md, "| case | figure | value | goal | time |")?;
    writeln!(md, "| --- | --- | ---: | --- | ---: |")?;
    writeln!(
        md,
        "| background (EWA) vs its reference | PSNR | {:.1} dB | (the bar) | {bg_ms:.1} ms |",
        bg_fig.psnr
    )?;
    // Mirror.
    let mirror = sphere_object(1.0, sphere.centre, env(0.0, 1.0, 0.0));
    let (ms, ours) = timed(reps, || render_one(&mirror, &e, view, w, h))?;
    let r = sphere_reference(&view, DVec3::ZERO, w, h, n_ref, sphere, &|d, n| {
        lookup(reflect(d, n))
    });
    let (psnr, count) = psnr_masked(&ours.colour, &r.colour, &r.interior);
    writeln!(
        md,
        "| mirror sphere, {count} interior pixels | PSNR | {psnr:.1} dB | at least 40 dB and the background's | {ms:.1} ms |"
    )?;
    // Silhouette alpha, against a coverage-only reference of 32x32 samples a pixel.
    let cover = sphere_reference(&view, DVec3::ZERO, w, h, 32, sphere, &|_, _| Vec3::ZERO);
    let r_alpha = cover.alpha;
    let (mut sum, mut edge) = (0.0f64, 0usize);
    for (&a, &want) in ours.alpha.iter().zip(&r_alpha) {
        if want > 0.0 && want < 1.0 {
            sum += (a - want).abs() as f64;
            edge += 1;
        }
    }
    writeln!(
        md,
        "| silhouette, {edge} partly covered pixels | alpha mean abs. error (32x32-sample reference) | {:.4} | at most 0.02 | |",
        sum / edge.max(1) as f64
    )?;
    // Lambertian: D at the normal, against brute force over the cube at the centre normal.
    let lambert = sphere_object(1.0, sphere.centre, env(1.0, 0.0, 0.0));
    let (ms, ours) = timed(reps, || render_one(&lambert, &e, view, w, h))?;
    let stride = if opts.quick { 7 } else { 3 };
    let picked: Vec<usize> = (0..w * h)
        .filter(|&i| r.interior[i] && ours.alpha[i] == 1.0 && i % stride == 0)
        .collect();
    let errors: Vec<f64> = {
        use rayon::prelude::*;
        picked
            .par_iter()
            .map(|&i| {
                let (x, y) = (i % w, i / w);
                let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
                let d = view.dir_from_uv(uv).expect("perspective covers the frame");
                let n = sphere
                    .hit_normal(DVec3::ZERO, d)
                    .expect("an interior pixel");
                let want = luminance(irradiance_brute(base, n));
                (luminance(ours.colour[i]) - want).abs() / want.max(1e-12)
            })
            .collect()
    };
    let mean = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let max = errors.iter().cloned().fold(0.0, f64::max);
    writeln!(
        md,
        "| Lambertian sphere, {} interior pixels | mean (max) rel. error of luminance | {:.3}% ({:.3}%) | mean within 1% | {ms:.1} ms |",
        errors.len(),
        100.0 * mean,
        100.0 * max
    )?;
    // Rough spheres against the same lobe.
    let m = 12;
    for rough in [0.05, 0.1, 0.2, 0.4] {
        let obj = sphere_object(1.0, sphere.centre, env(0.0, 1.0, rough));
        let (ms, ours) = timed(reps, || render_one(&obj, &e, view, w, h))?;
        let theta = rough * std::f64::consts::FRAC_PI_2;
        let rng = std::sync::Mutex::new(Rng(17));
        let r = sphere_reference(&view, DVec3::ZERO, w, h, 3, sphere, &|d, n| {
            let seed = rng.lock().map(|mut g| g.next_u64()).unwrap_or(1);
            let mut local = Rng(seed);
            lobe_integral(reflect(d, n), theta, m, &mut local, &lookup)
        });
        let (psnr, count) = psnr_masked(&ours.colour, &r.colour, &r.interior);
        writeln!(
            md,
            "| rough sphere, roughness {rough} ({:.0} degree lobe), {count} interior pixels | PSNR | {psnr:.1} dB | | {ms:.1} ms |",
            theta.to_degrees()
        )?;
    }
    writeln!(md)?;
    Ok(())
}

/// A frame of the default shot, moving, against brute force: what the objects' motion blur
/// and antialiasing (paths followed over the shutter, swept lookups, adaptive samples) get
/// wrong, and what they save.
fn moving(opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let frame = 9;
    let path = Path::new(REPO).join("shots/courtyard_objects.ron");
    let job = Job::new(Shot::load(&path)?, &[frame], true)?;
    let (w, h) = (job.shot.width, job.shot.height);
    let env = job.environment().expect("the shot has objects");
    let camera_at = |t: f64| job.frame_camera(t);
    let shutter = job.shot.shutter.as_ref();
    let f = frame as f64;
    let render = |shutter| {
        let o = ObjectOptions {
            light_paths: job.shot.light_paths,
            ..ObjectOptions::default()
        };
        render_objects(&job.objects, &env, &camera_at, f, shutter, w, h, None, &o)
    };
    let (ours_ms, ours) = timed(reps.min(3), || render(shutter))?;
    let (still_ms, still) = timed(reps.min(3), || render(None))?;
    let n = if opts.quick { 8 } else { 16 };
    let t0 = Instant::now();
    let reference = objects_reference(
        &job.objects,
        &env,
        &camera_at,
        f,
        shutter,
        w,
        h,
        n,
        job.shot.light_paths,
    )?;
    let ref_ms = t0.elapsed().as_secs_f64() * 1e3;
    writeln!(md, "## Moving objects against brute force\n")?;
    writeln!(
        md,
        "shots/courtyard_objects.ron (the default shot), frame {frame} at {w}x{h}: the camera \
         walks and pans, Suzanne turns, 180-degree shutter. The reference \
         (`validation::objects::objects_reference`) takes {n}x{n} jittered samples a pixel over \
         the pixel filter, each at its own time of the exposure with the camera and objects \
         placed then, each hit shaded at its point by the materials' definitions \
         (`validation::materials`, no code shared with the renderer's shading). PSNR is of the objects level's premultiplied colour after Reinhard, over the \
         pixels either covers, and over the reference's interior pixels (every sample on an \
         object); alpha over the other covered pixels.\n"
    )?;
    writeln!(
        md,
        "| objects level | PSNR | interior PSNR | alpha mean abs. error | time |\n\
         | --- | ---: | ---: | ---: | ---: |"
    )?;
    for (name, l, ms) in [
        ("the renderer", &ours, ours_ms),
        (
            "the same, without the shutter (not blurred)",
            &still,
            still_ms,
        ),
    ] {
        let e = level_error(&l.colour, &l.alpha, &reference);
        writeln!(
            md,
            "| {name} | {:.1} dB ({} px) | {:.1} dB ({} px) | {:.4} ({} px) | {ms:.1} ms |",
            e.psnr, e.pixels, e.interior_psnr, e.interior, e.alpha_mae, e.edges
        )?;
    }
    writeln!(md, "| the reference | | | | {:.1} s |\n", ref_ms / 1e3)?;
    Ok(())
}

/// The cost of objects in a frame: plate4_spheres at its 1280x720 with and without them, and
/// where the time goes; BVH primary rays per second on Suzanne.
fn speed(_opts: &ReportOptions, reps: usize, md: &mut String) -> Result<()> {
    let path = Path::new(REPO).join("shots/plate4_spheres.ron");
    let shot = Shot::load(&path)?;
    let (w, h) = (shot.width, shot.height);
    let t0 = Instant::now();
    let mut job = Job::new(shot, &[1], true)?;
    let setup_ms = t0.elapsed().as_secs_f64() * 1e3;
    let base = job
        .sampler()
        .expect("a fixed world")
        .pyramid()
        .expect("EWA")
        .base();
    let (d_ms, _) = timed(reps.min(3), || {
        Ok(DiffuseMap::compute(base, DiffuseMethod::default(), 32))
    })?;
    // The shot as it is, and with its materials cut down: what shading costs on top of
    // finding the surfaces.
    let shot_materials: Vec<Material> = job.objects.iter().map(|o| o.material.clone()).collect();
    let cut = |keep_diffuse: bool, keep_specular: bool| -> Vec<Material> {
        shot_materials
            .iter()
            .map(|m| match m.clone() {
                Material::Env {
                    diffuse,
                    specular,
                    roughness,
                    ior,
                } => Material::Env {
                    diffuse: if keep_diffuse { diffuse } else { Vec3::ZERO },
                    specular: if keep_specular { specular } else { Vec3::ZERO },
                    roughness,
                    ior,
                },
                // Reflections and refractions: kept with the specular parts, else black.
                c @ (Material::Chrome { .. } | Material::Glass { .. }) if keep_specular => c,
                Material::Chrome { .. } | Material::Glass { .. } => Material::Env {
                    diffuse: Vec3::ZERO,
                    specular: Vec3::ZERO,
                    roughness: 0.0,
                    ior: None,
                },
                Material::Catcher => Material::Catcher,
            })
            .collect()
    };
    let variants = [
        ("the shot's materials", cut(true, true)),
        ("diffuse only (every specular 0)", cut(true, false)),
        ("surfaces only (every material black)", cut(false, false)),
    ];
    // A frame takes a few tenths of a second: many interleaved runs, so that the fastest of
    // each is the machine's, not its neighbours' (runs of 5 drifted by 10% between reports).
    let runs = (3 * reps).clamp(1, 15);
    let mut rows = vec![];
    for (name, materials) in &variants {
        for (o, m) in job.objects.iter_mut().zip(materials) {
            o.material = m.clone();
        }
        let (times, layers) = timed_together(runs, 2, |k| {
            if k == 0 {
                job.render_background(1, true).map(|_| None)
            } else {
                job.render_frame(1, true)
                    .map(|f| f.layers.map(|l| l.objects))
            }
        })?;
        let l = layers[1].as_ref().expect("the shot has objects");
        rows.push((*name, times[0], times[1], l.times, l.supersampled));
    }
    writeln!(md, "## Cost of objects in a frame\n")?;
    writeln!(
        md,
        "shots/plate4_spheres.ron, frame 1 at {w}x{h} (EWA background, three spheres): the same \
         job rendering the background alone and the whole frame, interleaved, fastest of {} \
         runs each (the objects' two passes: from the fastest run); then the same with the \
         materials cut down, to show what shading costs:\n",
        runs
    )?;
    writeln!(
        md,
        "| materials | background alone | frame with objects | ratio (goal: at most 2) | \
         objects: pass 1 (probe, shade once) | pass 2 (supersample) |"
    )?;
    writeln!(md, "| --- | ---: | ---: | ---: | ---: | ---: |")?;
    for (name, bg, frame, t, _) in &rows {
        writeln!(
            md,
            "| {name} | {bg:.1} ms | {frame:.1} ms | {:.2} | {:.1} ms | {:.1} ms |",
            frame / bg,
            t[1].as_secs_f64() * 1e3,
            t[2].as_secs_f64() * 1e3
        )?;
    }
    let (_, bg, frame, t, supersampled) = rows[0];
    writeln!(
        md,
        "\nWhere the time goes, the shot's materials: the background {bg:.1} ms; the objects \
         level and compositing {:.1} ms, of which placing and culling the objects {:.1} ms, pass \
         1 {:.1} ms (a probe a pixel, each pixel shaded once with its footprint: EWA for the \
         reflections, D for the diffuse part) and pass 2 {:.1} ms ({supersampled} of {} pixels \
         supersampled: silhouettes); once per shot, the job's setup {setup_ms:.0} ms (the \
         world's bake and pyramid, and the diffuse map, {d_ms:.1} ms of it). The rows above \
         split pass 1: finding the surfaces, D, and the reflections' EWA lookups, which are \
         minified and anisotropic (the background at this size is magnified: about four \
         texels a lookup).\n",
        frame - bg,
        t[0].as_secs_f64() * 1e3,
        t[1].as_secs_f64() * 1e3,
        t[2].as_secs_f64() * 1e3,
        w * h
    )?;
    for (o, m) in job.objects.iter_mut().zip(&shot_materials) {
        o.material = m.clone();
    }
    // BVH primary rays, one thread.
    let mesh =
        worldproj::io::model::load_model(&Path::new(REPO).join("assets/models/suzanne.glb"))?;
    let shape = MeshShape::new(mesh);
    let t0 = Instant::now();
    let _ = Bvh::new(&shape.mesh);
    let build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let n = 512;
    let (ms, hits) = timed(reps.min(5), || {
        let mut hits = 0usize;
        let eye = glam::Vec3::new(0.0, 0.0, 3.0);
        for y in 0..n {
            for x in 0..n {
                let d = glam::Vec3::new(
                    (x as f32 + 0.5) / n as f32 - 0.5,
                    0.5 - (y as f32 + 0.5) / n as f32,
                    -1.6,
                )
                .normalize();
                hits += shape.bvh.intersect(eye, d, f32::INFINITY).is_some() as usize;
            }
        }
        Ok(hits)
    })?;
    writeln!(
        md,
        "BVH on Suzanne ({} triangles, built in {build_ms:.1} ms): {:.1} M primary rays/s on one \
         thread ({n}x{n} rays, {:.0}% hit); `cargo bench --bench bvh` compares it with obvhs.\n",
        shape.mesh.triangles.len(),
        (n * n) as f64 / ms / 1e3,
        100.0 * hits as f64 / (n * n) as f64
    )?;
    Ok(())
}
