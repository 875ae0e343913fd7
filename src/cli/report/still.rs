//! The report's still part: every filter and plain supersampling on each case, against the
//! pixel filter integrated by stratified supersampling; the ablations that change one
//! default each; seams; the cost per pixel as the cube grows. Writes `filters.md`.

use std::fmt::Write as _;
use std::time::Instant;

use glam::{DVec2, Vec3};

use super::cases::{cases, Case, Truth};
use super::{look, persp, timed, ReportOptions, Row};
use worldproj::error::Result;
use worldproj::filter::kernel::BOX_CORRECTION;
use worldproj::filter::{render_flat_with, BuildOptions, Filter, FilterOptions, Sampler};
use worldproj::io::image_file::Tonemap;
use worldproj::math::geom::CubeFace;
use worldproj::named::Named;
use worldproj::pipeline::plan::faces_read;
use worldproj::projection::View;
use worldproj::validation::metrics::compare;
use worldproj::validation::reference::render_supersampled;
use worldproj::validation::worlds;
use worldproj::world::bake::bake;
use worldproj::world::{BelowHorizon, Image, Interp, World};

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
    for case in cases(opts)? {
        if case.minified {
            minified.push(case.name.to_string());
        }
        let (note, seams) = run_case(&case, ref_n, reps, &mut rows)?;
        notes.push_str(&note);
        if let Some(s) = seams {
            seam_line = s;
        }
        eprintln!("report: {} done", case.name);
    }
    let curve = resolution_curve(opts, reps)?;
    let md = markdown(&rows, &notes, &seam_line, &curve, &minified, opts);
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

/// One case: its rows, its line of notes and, for the cube-corner view, the seam figures.
fn run_case(
    case: &Case,
    ref_n: usize,
    reps: usize,
    rows: &mut Vec<Row>,
) -> Result<(String, Option<String>)> {
    let faces = faces_read(&[case.view], case.width, case.height);
    let t0 = Instant::now();
    let cube = match &case.truth {
        Truth::Analytic(f) => bake(&World::Function(f.clone()), case.cube, faces),
        Truth::FullResolution(w) => bake(w, case.cube, faces),
    };
    let bake_ms = t0.elapsed().as_secs_f64() * 1e3;
    let world = World::Cube {
        cube,
        below: BelowHorizon::Error,
    };
    // The reference: the analytic function itself, or the full-resolution cube.
    let (w, h) = (case.width, case.height);
    let reference = match &case.truth {
        Truth::Analytic(f) => {
            let f = f.clone();
            render_supersampled(&case.view, w, h, ref_n, 1, &move |d| Some(f(d)))?
        }
        Truth::FullResolution(_) => render_supersampled(&case.view, w, h, ref_n, 1, &|d| {
            world.sample(d, Interp::Bilinear)
        })?,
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
    let build = BuildOptions {
        faces,
        ..BuildOptions::default()
    };
    let (mut pyramid_ms, mut pyramid_mb) = (0.0, 0.0);
    let mut ewa_img = None;
    for filter in [
        Filter::Nearest,
        Filter::Bilinear,
        Filter::Trilinear,
        Filter::Ewa,
    ] {
        let t0 = Instant::now();
        let sampler = Sampler::with_build(world.clone(), filter, FilterOptions::default(), &build)?;
        if let Some(p) = sampler.pyramid() {
            pyramid_ms = t0.elapsed().as_secs_f64() * 1e3;
            pyramid_mb = p.bytes() as f64 / (1 << 20) as f64;
        }
        let (ms, img) = timed(reps, || render_flat_with(&sampler, &case.view, w, h))?;
        add(filter.name().to_string(), ms, &img)?;
        if filter == Filter::Ewa {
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
            let sampler = Sampler::with_build(world.clone(), Filter::Ewa, o, &build)?;
            let (ms, img) = timed(reps, || render_flat_with(&sampler, &case.view, w, h))?;
            add(label, ms, &img)?;
        }
    }
    let seams = (case.name == "cube corner").then(|| {
        let (edge, interior) = seam_errors(case, ewa_img.as_ref().expect("ewa ran"), &reference);
        format!(
            "Seams (cube corner view, EWA): RMSE of pixels whose footprint crosses a cube edge or corner \
             {edge:.4}, of the other pixels {interior:.4}: ratio {:.2} (goal: at most 1.2).",
            edge / interior
        )
    });
    let note = format!(
        "- {}: cube {}^2, {} of 6 faces built (planning), bake {bake_ms:.0} ms, pyramid {pyramid_ms:.0} ms and {pyramid_mb:.1} MiB; reference {ref_n}x{ref_n} stratified samples per pixel of the {}.\n",
        case.name,
        case.cube,
        faces.len(),
        match case.truth {
            Truth::Analytic(_) => "analytic world",
            Truth::FullResolution(_) => "full-resolution cube",
        }
    );
    Ok((note, seams))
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
    let mut out = vec![];
    for &n in sizes {
        let world = World::Cube {
            cube: bake(&World::Function(world_fn.clone()), n, faces),
            below: BelowHorizon::Error,
        };
        let mut figures = vec![];
        for filter in [Filter::Ewa, Filter::Bilinear] {
            let sampler =
                Sampler::with_build(world.clone(), filter, FilterOptions::default(), &build)?;
            let (ms, img) = timed(reps, || render_flat_with(&sampler, &view, w, h))?;
            let e = compare(&img, &reference, Some(Tonemap::Reinhard))?;
            figures.push((ms * 1e6 / (w * h) as f64, e.rel_rmse));
        }
        out.push((n, figures[0].0, figures[0].1, figures[1].0, figures[1].1));
        eprintln!("report: resolution {n} done");
    }
    Ok(out)
}

fn find<'a>(rows: &'a [Row], case: &str, method: &str) -> Option<&'a Row> {
    rows.iter().find(|r| r.case == case && r.method == method)
}

fn markdown(
    rows: &[Row],
    notes: &str,
    seam_line: &str,
    curve: &[CurvePoint],
    minified: &[String],
    opts: &ReportOptions,
) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Filters: speed against error\n");
    let _ = writeln!(
        md,
        "Measured by `worldproj report{}` on {} threads. Errors are against the reference (the \
         pixel filter integrated exactly by stratified supersampling), on Reinhard tone-mapped values; \
         time is the median wall time per frame (pyramid built beforehand).\n",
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
        let verdict = if minified.contains(&r.case) {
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
    let _ = writeln!(md, "- {seam_line}");
    let _ = writeln!(md, "\n## Cost per pixel as the cube grows\n");
    let _ = writeln!(
        md,
        "| face edge | EWA ns / pixel | EWA rel. RMSE | bilinear ns / pixel | bilinear rel. RMSE |"
    );
    let _ = writeln!(md, "| ---: | ---: | ---: | ---: | ---: |");
    for (n, e_ns, e_err, b_ns, b_err) in curve {
        let _ = writeln!(
            md,
            "| {n} | {e_ns:.0} | {e_err:.4} | {b_ns:.0} | {b_err:.4} |"
        );
    }
    let _ = writeln!(md, "\n## Cases\n\n{notes}");
    md
}
