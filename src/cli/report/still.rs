//! The report's still part: every filter and plain supersampling on each case, against the
//! pixel filter integrated by stratified supersampling; the ablations that change one
//! default each; seams; the cost per pixel as the cube grows. Writes `filters.md`.

use std::fmt::Write as _;
use std::time::Instant;

use glam::{DMat3, DVec2, Vec3};

use super::cases::{cases, Case, Truth};
use super::{look, persp, timed, timed_together, ReportOptions, Row};
use worldproj::error::Result;
use worldproj::filter::kernel::BOX_CORRECTION;
use worldproj::filter::{
    default_bake_edge, pyramid_edge, render_cube_with, render_flat_cached, BuildOptions, Filter,
    FilterOptions, LensFootprints, Sampler,
};
use worldproj::io::image_file::Tonemap;
use worldproj::io::image_file::{read_image, write_image, Display};
use worldproj::io::layout::{pack, CubeLayout, FaceConvention};
use worldproj::math::geom::CubeFace;
use worldproj::named::Named;
use worldproj::pipeline::plan::{
    cube_footprints, faces_read, finest_level, finest_level_of, Probe,
};
use worldproj::projection::View;
use worldproj::projection::{Flat, Lens};
use worldproj::validation::metrics::compare;
use worldproj::validation::reference::render_supersampled;
use worldproj::validation::worlds;
use worldproj::world::bake::bake;
use worldproj::world::{BelowHorizon, Image, Interp, World};

/// Rounds of the filters' side-by-side timings per repetition of the slow methods: a frame or
/// a small conversion takes milliseconds, and the fastest of many rounds is what stays put
/// while the machine's speed drifts (on a shared 2-core machine, two runs of `report` with
/// nine rounds gave ratios further apart than the goals' margins).
const FRAME_ROUNDS: usize = 3;

/// One point of the resolution curve: face edge, then ns / pixel and relative RMSE of EWA,
/// then of bilinear.
pub(super) type CurvePoint = (usize, f64, f64, f64, f64);

/// Runs the still part: the markdown of `filters.md`, its rows and the resolution curve.
pub(super) fn section(
    opts: &ReportOptions,
    reps: usize,
) -> Result<(String, Vec<Row>, Vec<CurvePoint>)> {
    let ref_n = if opts.quick { 12 } else { 24 };
    let mut rows: Vec<Row> = vec![];
    let mut notes = String::new();
    let mut seam_line = String::new();
    let mut minified = vec![];
    let mut bake_rows = vec![];
    for case in cases(opts)? {
        if case.minified {
            minified.push(case.name.to_string());
        }
        let out = run_case(&case, ref_n, reps, &mut rows)?;
        notes.push_str(&out.note);
        if let Some(s) = out.seams {
            seam_line = s;
        }
        bake_rows.extend(out.bake_rows);
        note!("report: {} done", case.name);
    }
    let curve = resolution_curve(opts, reps)?;
    let conversion = conversion(opts, reps)?;
    let md = markdown(
        &rows,
        &Extras {
            notes: &notes,
            seam_line: &seam_line,
            curve: &curve,
            minified: &minified,
            bake_rows: &bake_rows,
            conversion: &conversion,
        },
        opts,
    );
    Ok((md, rows, curve))
}

/// The ablations: each changes one default of EWA.
fn ablations() -> Vec<(String, FilterOptions)> {
    let d = FilterOptions::default();
    let mut out: Vec<(String, FilterOptions)> = [4.0, 8.0, 32.0]
        .into_iter()
        .map(|a| {
            (
                format!("ewa, max anisotropy {a}"),
                FilterOptions {
                    max_anisotropy: a,
                    ..d
                },
            )
        })
        .collect();
    out.push((
        "ewa, lod bias 0 (minor axis ~1 texel)".into(),
        FilterOptions { lod_bias: 0.0, ..d },
    ));
    out.push((
        "ewa, lod bias -1".into(),
        FilterOptions {
            lod_bias: -1.0,
            ..d
        },
    ));
    let exact = 1.0 / (12.0 * worldproj::filter::kernel::KERNEL_VARIANCE);
    out.push((
        format!("ewa, texel box {exact:.2} (exact variance match)"),
        FilterOptions {
            box_correction: exact,
            ..d
        },
    ));
    out.push((
        "ewa, two levels blended over each octave (pbrt)".into(),
        FilterOptions {
            level_blend: 1.0,
            ..d
        },
    ));
    out.push((
        "ewa, one level (hard switch)".into(),
        FilterOptions {
            level_blend: 0.0,
            ..d
        },
    ));
    out.push((
        "ewa, pbrt's +1 texel (no variance match)".into(),
        FilterOptions {
            box_correction: -1.0,
            ..d
        },
    ));
    debug_assert_eq!(d.box_correction, BOX_CORRECTION);
    out
}

/// What a case adds besides its rows.
struct CaseOut {
    /// Its line of notes.
    note: String,
    /// For the cube-corner view, the seam figures.
    seams: Option<String>,
    /// For the lat-long world, the bake-size table's rows.
    bake_rows: Vec<String>,
}

/// One case: its rows, and what else it adds.
fn run_case(case: &Case, ref_n: usize, reps: usize, rows: &mut Vec<Row>) -> Result<CaseOut> {
    let (w, h) = (case.width, case.height);
    let faces = faces_read(&[case.view], w, h);
    // The world the methods read: a cube baked here, or the lat-long image itself.
    let t0 = Instant::now();
    let world = match &case.truth {
        Truth::Analytic(f) => World::Cube {
            cube: bake(&World::Function(f.clone()), case.cube, faces),
            below: BelowHorizon::Error,
        },
        Truth::FullResolution(wld) => World::Cube {
            cube: bake(wld, case.cube, faces),
            below: BelowHorizon::Error,
        },
        Truth::LatLong(wld) => (**wld).clone(),
    };
    let bake_ms = t0.elapsed().as_secs_f64() * 1e3;
    // The reference: the analytic function itself, or the image the methods read.
    let reference = match &case.truth {
        Truth::Analytic(f) => {
            let f = f.clone();
            render_supersampled(&case.view, w, h, ref_n, 1, &move |d| Some(f(d)))?
        }
        Truth::FullResolution(_) | Truth::LatLong(_) => {
            render_supersampled(&case.view, w, h, ref_n, 1, &|d| {
                world.sample(d, Interp::Bilinear)
            })?
        }
    };
    let mut add = |method: String, ms: f64, img: &Image| -> Result<()> {
        let e = compare(img, &reference, Some(Tonemap::Reinhard))?;
        rows.push(Row {
            case: case.name.to_string(),
            method,
            ms,
            rel_rmse: e.rel_rmse,
            psnr: e.psnr,
            max_abs: e.max_abs,
        });
        Ok(())
    };
    // Planned as a shot is: the faces the view reads and, for the pyramid, the finest level.
    let build = |filter: Filter, o: &FilterOptions, bake_size: Option<usize>| {
        let probe = Probe {
            views: std::slice::from_ref(&case.view),
            width: w,
            height: h,
            stride: 1,
        };
        let first_level = match pyramid_edge(&world, bake_size) {
            Some(n) if filter.needs_pyramid() => finest_level(probe, n, filter, o),
            _ => 0,
        };
        BuildOptions {
            faces,
            bake_size,
            first_level,
        }
    };
    // Each method renders as a shot's frame does: its sampler and the lens's Jacobians made
    // once beforehand, then timed per frame.
    let lens = LensFootprints::new(case.view.flat, w, h).expect("report frames are small");
    let frame = |s: &Sampler| render_flat_cached(s, &lens, case.view.world_from_view);
    let (mut pyramid_ms, mut pyramid_mb) = (0.0, 0.0);
    let mut ewa_img = None;
    let filters = [
        Filter::Nearest,
        Filter::Bilinear,
        Filter::Trilinear,
        Filter::Ewa,
    ];
    let mut samplers = vec![];
    for filter in filters {
        let o = FilterOptions::default();
        let t0 = Instant::now();
        let sampler = Sampler::with_build(world.clone(), filter, o, &build(filter, &o, None))?;
        if let Some(p) = sampler.pyramid() {
            pyramid_ms = t0.elapsed().as_secs_f64() * 1e3;
            pyramid_mb = p.bytes() as f64 / (1 << 20) as f64;
        }
        samplers.push(sampler);
    }
    // The four filters' frames interleaved, so that the machine's moods fall on all of them,
    // each timed after a warm-up frame of its own; frames take milliseconds, so they get
    // [`FRAME_ROUNDS`] times the rounds.
    let timings = timed_together(reps * FRAME_ROUNDS, samplers.len(), |k| frame(&samplers[k]))?;
    for ((filter, ms), img) in filters.iter().zip(timings.0).zip(timings.1) {
        add(filter.name().to_string(), ms, &img)?;
        if *filter == Filter::Ewa {
            ewa_img = Some(img);
        }
    }
    for n in [2usize, 4, 8] {
        let (ms, img) = timed(reps, || {
            render_supersampled(&case.view, w, h, n, 7, &|d| {
                world.sample(d, Interp::Bilinear)
            })
        })?;
        add(format!("supersample {}", n * n), ms, &img)?;
    }
    if case.name.starts_with("lat-long") || case.name.starts_with("minified") {
        for (label, o) in ablations() {
            let sampler =
                Sampler::with_build(world.clone(), Filter::Ewa, o, &build(Filter::Ewa, &o, None))?;
            let (ms, img) = timed(reps, || frame(&sampler))?;
            add(label, ms, &img)?;
        }
    }
    let bake_rows = match &case.truth {
        // The bake size of a lat-long world: error, time and memory of each choice.
        Truth::LatLong(wld) => bake_size_rows(wld, &world, &reference, reps, &build, &frame)?,
        _ => vec![],
    };
    let seams = (case.name == "cube corner").then(|| {
        let (edge, interior) = seam_errors(case, ewa_img.as_ref().expect("ewa ran"), &reference);
        format!(
            "Seams (cube corner view, EWA): RMSE of pixels whose footprint crosses a cube edge or corner \
             {edge:.4}, of the other pixels {interior:.4}: ratio {:.2} (goal: at most 1.2).",
            edge / interior
        )
    });
    let note = match &case.truth {
        Truth::LatLong(_) => format!(
            "- {}: the {}x{} lat-long image read through the sampler's defaults (bake and planning: {} of 6 faces, {pyramid_ms:.0} ms to build EWA's pyramid, {pyramid_mb:.1} MiB); reference {ref_n}x{ref_n} stratified samples per pixel of the image itself (bilinear).\n",
            case.name,
            wld_size(&world).0,
            wld_size(&world).1,
            faces.len(),
        ),
        _ => format!(
            "- {}: cube {}^2, {} of 6 faces built (planning), bake {bake_ms:.0} ms, pyramid {pyramid_ms:.0} ms and {pyramid_mb:.1} MiB; reference {ref_n}x{ref_n} stratified samples per pixel of the {}.\n",
            case.name,
            case.cube,
            faces.len(),
            match case.truth {
                Truth::Analytic(_) => "analytic world",
                _ => "full-resolution cube",
            }
        ),
    };
    Ok(CaseOut {
        note,
        seams,
        bake_rows,
    })
}

/// The rows of the bake-size table of a lat-long world: each choice of the cube's edge, its
/// error, build time, memory and frame time.
fn bake_size_rows(
    wld: &World,
    world: &World,
    reference: &Image,
    reps: usize,
    build: &dyn Fn(Filter, &FilterOptions, Option<usize>) -> BuildOptions,
    frame: &dyn Fn(&Sampler) -> Result<Image>,
) -> Result<Vec<String>> {
    let mut bake_rows = vec![];
    let width = wld.native_equirect_width().unwrap_or(0);
    let default = default_bake_edge(wld);
    for (label, n) in [
        ("W/4", width / 4),
        (
            "W/pi",
            (width as f64 / std::f64::consts::PI).round() as usize & !1,
        ),
        ("3W/8", width * 3 / 8),
        ("W/2", width / 2),
        ("3W/4", width * 3 / 4),
        ("W", width),
    ] {
        let o = FilterOptions::default();
        let t0 = Instant::now();
        let sampler = Sampler::with_build(
            world.clone(),
            Filter::Ewa,
            o,
            &build(Filter::Ewa, &o, Some(n)),
        )?;
        let build_ms = t0.elapsed().as_secs_f64() * 1e3;
        let mib = sampler.bytes() as f64 / (1 << 20) as f64;
        let (ms, img) = timed(reps, || frame(&sampler))?;
        let e = compare(&img, reference, Some(Tonemap::Reinhard))?;
        bake_rows.push(format!(
            "| {n} ({label}){} | {:.1} | {:.4} | {build_ms:.0} | {mib:.1} | {ms:.1} |",
            if n == default { ", the default" } else { "" },
            e.psnr,
            e.rel_rmse
        ));
    }
    Ok(bake_rows)
}

/// Width and height of a flat world's image.
fn wld_size(w: &World) -> (usize, usize) {
    match w {
        World::Flat { image, .. } => (image.width, image.height),
        _ => (0, 0),
    }
}

/// RMSE (tone-mapped) of pixels whose footprint crosses a face edge, and of the others.
fn seam_errors(case: &Case, img: &Image, reference: &Image) -> (f64, f64) {
    let (w, h) = (case.width, case.height);
    let (mut e, mut ne, mut i, mut ni) = (0.0, 0usize, 0.0, 0usize);
    let t = |v: Vec3| {
        Vec3::new(
            Tonemap::Reinhard.apply(v.x),
            Tonemap::Reinhard.apply(v.y),
            Tonemap::Reinhard.apply(v.z),
        )
    };
    for y in 0..h {
        for x in 0..w {
            let uv = |dx: f64, dy: f64| {
                DVec2::new(
                    (x as f64 + 0.5 + dx) / w as f64,
                    (y as f64 + 0.5 + dy) / h as f64,
                )
            };
            let faces: Vec<CubeFace> =
                [(0.0, 0.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)]
                    .iter()
                    .filter_map(|&(dx, dy)| case.view.dir_from_uv(uv(dx, dy)).map(CubeFace::of_dir))
                    .collect();
            let err = (t(img.get(x, y)) - t(reference.get(x, y))).length_squared() as f64 / 3.0;
            if faces.iter().any(|f| *f != faces[0]) {
                e += err;
                ne += 1;
            } else {
                i += err;
                ni += 1;
            }
        }
    }
    ((e / ne.max(1) as f64).sqrt(), (i / ni.max(1) as f64).sqrt())
}

/// EWA and bilinear time per pixel as the cube grows, on one minified view.
fn resolution_curve(opts: &ReportOptions, reps: usize) -> Result<Vec<CurvePoint>> {
    let sizes: &[usize] = if opts.quick {
        &[256, 512, 1024]
    } else {
        &[512, 1024, 2048, 4096, 8192]
    };
    let (w, h) = if opts.quick { (160, 90) } else { (320, 180) };
    let view = View::new(persp(50.0, w, h), look(0.0, 0.0));
    let faces = faces_read(&[view], w, h);
    let world_fn = worlds::checker(if opts.quick { 512 } else { 2048 });
    let reference = {
        let f = world_fn.clone();
        render_supersampled(&view, w, h, if opts.quick { 8 } else { 16 }, 3, &move |d| {
            Some(f(d))
        })?
    };
    let build = BuildOptions {
        faces,
        ..BuildOptions::default()
    };
    let lens = LensFootprints::new(view.flat, w, h).expect("report frames are small");
    let mut out = vec![];
    for &n in sizes {
        let world = World::Cube {
            cube: bake(&World::Function(world_fn.clone()), n, faces),
            below: BelowHorizon::Error,
        };
        let samplers = [Filter::Ewa, Filter::Bilinear]
            .map(|f| Sampler::with_build(world.clone(), f, FilterOptions::default(), &build));
        let samplers = samplers.into_iter().collect::<Result<Vec<_>>>()?;
        let (times, imgs) = timed_together(reps * FRAME_ROUNDS, 2, |k| {
            render_flat_cached(&samplers[k], &lens, view.world_from_view)
        })?;
        let mut figures = vec![];
        for (ms, img) in times.iter().zip(&imgs) {
            let e = compare(img, &reference, Some(Tonemap::Reinhard))?;
            figures.push((ms * 1e6 / (w * h) as f64, e.rel_rmse));
        }
        out.push((n, figures[0].0, figures[0].1, figures[1].0, figures[1].1));
        note!("report: resolution {n} done");
    }
    Ok(out)
}

fn find<'a>(rows: &'a [Row], case: &str, method: &str) -> Option<&'a Row> {
    rows.iter().find(|r| r.case == case && r.method == method)
}

/// What the markdown holds besides the rows.
struct Extras<'a> {
    notes: &'a str,
    seam_line: &'a str,
    curve: &'a [CurvePoint],
    minified: &'a [String],
    bake_rows: &'a [String],
    conversion: &'a [Row],
}

/// The minified conversion of a lat-long HDRI (`hdri`, 1024x512 for the shipped one) into a
/// cube of 64^2 faces, by bilinear and EWA, each timed whole as `convert` runs it (reading the
/// EXR, the sampler's bake and pyramid planned as `convert` plans them, the render, writing
/// the EXR), against the pixel filter integrated over each cube texel of the image itself.
fn conversion(opts: &ReportOptions, reps: usize) -> Result<Vec<Row>> {
    let world = World::Flat {
        image: read_image(&opts.hdri)?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    let n = 64;
    let ref_n = if opts.quick { 8 } else { 16 };
    // The reference, face by face: a face is a 90-degree perspective view down its axis.
    let face_view = |f: CubeFace| {
        View::new(
            Flat::Lens(Lens::perspective(
                std::f64::consts::FRAC_PI_2,
                1.0,
                DVec2::ZERO,
            )),
            DMat3::from_cols(f.right(), -f.down(), -f.normal()),
        )
    };
    let mut reference = vec![];
    for f in CubeFace::ALL {
        reference.push(render_supersampled(&face_view(f), n, n, ref_n, 5, &|d| {
            world.sample(d, Interp::Bilinear)
        })?);
    }
    let out = std::env::temp_dir().join(format!("worldproj-report-{}.exr", std::process::id()));
    let filters = [Filter::Bilinear, Filter::Ewa];
    let o = FilterOptions::default();
    let (times, cubes) = timed_together(reps * FRAME_ROUNDS, 2, |k| {
        let filter = filters[k];
        let world = World::Flat {
            image: read_image(&opts.hdri)?,
            view: View::new(Flat::Equirect, DMat3::IDENTITY),
        };
        let first_level = match pyramid_edge(&world, None) {
            Some(e) if filter.needs_pyramid() => {
                finest_level_of(cube_footprints(n, false, DMat3::IDENTITY), e, filter, &o)
            }
            _ => 0,
        };
        let build = BuildOptions {
            first_level,
            ..BuildOptions::default()
        };
        let sampler = Sampler::with_build(world, filter, o, &build)?;
        let cube = render_cube_with(&sampler, n, false, DMat3::IDENTITY)?;
        write_image(
            &out,
            &pack(&cube, CubeLayout::C6x1, FaceConvention::Natural)?,
            &Display::default(),
        )?;
        Ok(cube)
    })?;
    let mut rows = vec![];
    for ((filter, ms), cube) in filters.iter().zip(times).zip(cubes) {
        // The six faces side by side against the reference's.
        let strip = |faces: &[&Image]| {
            let mut out = Image::new(n * 6, n);
            for (k, f) in faces.iter().enumerate() {
                out.paste(f, k * n, 0);
            }
            out
        };
        let got = strip(&CubeFace::ALL.map(|f| cube.face(f)));
        let want = strip(&reference.iter().collect::<Vec<_>>());
        let e = compare(&got, &want, Some(Tonemap::Reinhard))?;
        rows.push(Row {
            case: "lat-long 1024x512 -> cube 64^2".into(),
            method: filter.name().to_string(),
            ms,
            rel_rmse: e.rel_rmse,
            psnr: e.psnr,
            max_abs: e.max_abs,
        });
    }
    let _ = std::fs::remove_file(&out);
    note!("report: conversion done");
    Ok(rows)
}

fn markdown(rows: &[Row], x: &Extras, opts: &ReportOptions) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Filters: speed against error\n");
    let _ = writeln!(
        md,
        "Measured by `worldproj report{}` on {} threads. Errors are against the reference (the \
         pixel filter integrated exactly by stratified supersampling), on Reinhard tone-mapped values; \
         time is the fastest of repeated runs per frame, rendered as a shot's frames are (the pyramid and \
         the lens's Jacobians made once beforehand), the filters' runs interleaved and each timed run \
         straight after an untimed one of the same filter (as a shot's frame follows the frame before).\n",
        if opts.quick { " --quick" } else { "" },
        rayon::current_num_threads()
    );
    let _ = writeln!(
        md,
        "| view | method | ms / frame | rel. RMSE | PSNR dB | max abs |"
    );
    let _ = writeln!(md, "| --- | --- | ---: | ---: | ---: | ---: |");
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.4} | {:.1} | {:.3} |",
            r.case, r.method, r.ms, r.rel_rmse, r.psnr, r.max_abs
        );
    }
    let _ = writeln!(md, "\n## Goals\n");
    for r in rows.iter().filter(|r| r.method == "ewa") {
        let (Some(b), Some(t), Some(ss)) = (
            find(rows, &r.case, "bilinear"),
            find(rows, &r.case, "trilinear"),
            find(rows, &r.case, "supersample 64"),
        ) else {
            continue;
        };
        let verdict = if x.minified.contains(&r.case) {
            let met = b.rel_rmse / r.rel_rmse >= 4.0
                && t.rel_rmse / r.rel_rmse >= 1.5
                && r.ms / b.ms <= 3.0;
            if met {
                " (minified: goal met)"
            } else {
                " (minified: goal 4x / 1.5x / 3x missed)"
            }
        } else {
            ""
        };
        let _ = writeln!(
            md,
            "- {}{verdict}: EWA error is {:.2}x lower than bilinear and {:.2}x lower than trilinear, at {:.2}x bilinear's time; \
             against 64-sample supersampling: error ratio {:.2} (EWA / SS64), {:.1}x less time.",
            r.case,
            b.rel_rmse / r.rel_rmse,
            t.rel_rmse / r.rel_rmse,
            r.ms / b.ms,
            r.rel_rmse / ss.rel_rmse,
            ss.ms / r.ms
        );
    }
    let _ = writeln!(md, "- {}", x.seam_line);
    // Step 4's goals: EWA at most 2.5x bilinear's time, a lat-long world kept sharp.
    let mut worst: Option<(f64, &str)> = None;
    for r in rows.iter().filter(|r| r.method == "ewa") {
        if let Some(b) = find(rows, &r.case, "bilinear") {
            let ratio = r.ms / b.ms;
            if worst.is_none_or(|(w, _)| ratio > w) {
                worst = Some((ratio, &r.case));
            }
        }
    }
    if let Some((ratio, case)) = worst {
        let _ = writeln!(
            md,
            "- EWA's time per frame against bilinear's, both as a shot's frames are rendered (lens Jacobians and pyramid made once): at most {ratio:.2}x, on {case} (goal: at most 2.5x; {}).",
            if ratio <= 2.5 { "met" } else { "missed" }
        );
    }
    if let Some(r) = rows
        .iter()
        .find(|r| r.method == "ewa" && r.case.starts_with("real HDRI 1:1"))
    {
        let _ = writeln!(
            md,
            "- {}: EWA {:.1} dB with the default bake (goal: at least 48 dB; {}).",
            r.case,
            r.psnr,
            if r.psnr >= 48.0 { "met" } else { "missed" }
        );
    }
    if let (Some(b), Some(e)) = (
        x.conversion.iter().find(|r| r.method == "bilinear"),
        x.conversion.iter().find(|r| r.method == "ewa"),
    ) {
        let _ = writeln!(
            md,
            "- {}, whole (read, bake, render, write): EWA {:.1} ms at {:.1} dB, bilinear {:.1} ms at {:.1} dB: {:.2}x the time (goal: at most 2.5x; {}).",
            e.case,
            e.ms,
            e.psnr,
            b.ms,
            b.psnr,
            e.ms / b.ms,
            if e.ms / b.ms <= 2.5 { "met" } else { "missed" }
        );
    }
    if !x.bake_rows.is_empty() {
        let _ = writeln!(md, "\n## Bake size of a lat-long world\n");
        let _ = writeln!(
            md,
            "EWA on the real HDRI 1:1 view with the lat-long image baked at each face edge (W the image's width); build time and memory are the sampler's (the faces and levels the view reads, borders included).\n"
        );
        let _ = writeln!(
            md,
            "| face edge | PSNR dB | rel. RMSE | build ms | MiB | ms / frame |"
        );
        let _ = writeln!(md, "| --- | ---: | ---: | ---: | ---: | ---: |");
        for r in x.bake_rows {
            let _ = writeln!(md, "{r}");
        }
    }
    if !x.conversion.is_empty() {
        let _ = writeln!(md, "\n## Minified conversion, whole\n");
        let _ = writeln!(
            md,
            "The shipped lat-long HDRI converted into a cube of 64^2 faces (c6x1 EXR) as `convert` does it, timed whole in the process: reading the EXR, the bake and pyramid (planned: only the levels the cube reads), the render, writing the EXR. Errors against the pixel filter integrated over each cube texel of the image. `tools/measure.py` times the same as whole processes.\n"
        );
        let _ = writeln!(md, "| method | ms | rel. RMSE | PSNR dB |");
        let _ = writeln!(md, "| --- | ---: | ---: | ---: |");
        for r in x.conversion {
            let _ = writeln!(
                md,
                "| {} | {:.1} | {:.4} | {:.1} |",
                r.method, r.ms, r.rel_rmse, r.psnr
            );
        }
    }
    let _ = writeln!(md, "\n## Cost per pixel as the cube grows\n");
    let _ = writeln!(
        md,
        "| face edge | EWA ns / pixel | EWA rel. RMSE | bilinear ns / pixel | bilinear rel. RMSE |"
    );
    let _ = writeln!(md, "| ---: | ---: | ---: | ---: | ---: |");
    for (n, e_ns, e_err, b_ns, b_err) in x.curve {
        let _ = writeln!(
            md,
            "| {n} | {e_ns:.0} | {e_err:.4} | {b_ns:.0} | {b_err:.4} |"
        );
    }
    let _ = writeln!(md, "\n## Cases\n\n{}", x.notes);
    md
}
