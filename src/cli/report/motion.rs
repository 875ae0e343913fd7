//! The report's motion part: the swept kernel against temporal supersampling (bilinear and
//! EWA per sub-frame) on five motions, against a reference of many more sub-frames of the
//! exact pixel filter. Writes `motion.md`.

use std::fmt::Write as _;

use glam::{DMat3, DVec2, DVec3};

use super::{persp, timed, ReportOptions, Row};
use worldproj::error::Result;
use worldproj::filter::{render_flat_cached, Filter, FilterOptions, LensFootprints, Sampler};
use worldproj::io::image_file::Tonemap;
use worldproj::math::geom::{mat, world_from_camera_ypr, FaceSet};
use worldproj::pipeline::motion::{render_motion_cached, MotionOptions, Shutter, ShutterCurve};
use worldproj::projection::{Flat, Lens, OmnimaxParams, View};
use worldproj::validation::metrics::compare;
use worldproj::validation::reference::render_motion_reference;
use worldproj::validation::worlds;
use worldproj::world::bake::bake;
use worldproj::world::cubemap::horizon_of;
use worldproj::world::{BelowHorizon, DirFn, Image, World};

/// The motion cases: the swept kernel against temporal supersampling (bilinear or EWA per
/// sub-frame), all against a reference of at least 256 sub-frames (two per pixel the fastest
/// pixel moves) x 2x2 stratified samples of the pixel filter of the analytic world per pixel.
/// Box shutter of 180 degrees centred on frame 0.
pub(super) fn section(opts: &ReportOptions, reps: usize) -> Result<(String, Vec<Row>)> {
    // Motion-blurred frames take tens to hundreds of milliseconds: fewer runs suffice.
    let reps = reps.min(5);
    let (w, h) = if opts.quick { (128, 72) } else { (256, 144) };
    let n = if opts.quick { 256 } else { 512 };
    let shutter = Shutter::centred(180.0, ShutterCurve::Box);
    let checker = worlds::checker(if opts.quick { 128 } else { 256 });
    let sky = worlds::sun_over_dim_sky(DVec3::new(0.2, 0.9, -0.3));
    let cases = cases(w, h, &checker, &sky);
    let mut md = String::from("\n## Motion blur\n\n");
    let _ = writeln!(
        md,
        "Box shutter of 180 degrees. `swept ewa` is this step's filter: per pixel, the still EWA kernel \
         integrated in closed form along the pixel's path (a chain of arcs where the path bends), \
         with the defaults; the `swept ewa, ...` rows change one default each. `N sub-frames` average N \
         still frames across the shutter. Errors are relative RMSE of Reinhard tone-mapped values against \
         at least 256 sub-frames (more for fast motion, listed below the table) x 2x2 samples of the exact pixel filter per pixel and sub-frame, of the analytic world; times are \
         the fastest of {reps} runs on this machine. Frames {w}x{h}, cube {n}^2.\n"
    );
    let _ = writeln!(md, "| motion | method | ms / frame | rel. RMSE | PSNR dB |");
    let _ = writeln!(md, "| --- | --- | ---: | ---: | ---: |");
    let mut goals = String::new();
    let mut rows = vec![];
    let mut ref_notes = vec![];
    let mut pan_err = 0.0;
    for (name, f, half, flat, rot) in &cases {
        let view_at = |t: f64| -> Result<View> { Ok(View::new(*flat, rot(t))) };
        let cube = bake(&World::Function(f.clone()), n, FaceSet::ALL);
        let cube = if *half { cube.upper_half() } else { cube };
        let world = World::Cube {
            cube,
            below: BelowHorizon::Extend,
        };
        // The half-world's reference sees what the half-cube shows below the horizon (extend).
        let f_ref = f.clone();
        let lookup =
            move |d: DVec3| Some(f_ref(if *half && d.y < 0.0 { horizon_of(d) } else { d }));
        // At least two sub-frames per pixel the fastest pixel moves, and four times the most
        // any compared method uses, so that the reference's own steps stay out of the figures.
        let moved = most_pixels_moved(&view_at, shutter.open, shutter.close, w, h)?;
        let ref_times = (2.0 * moved).max(256.0).div_euclid(64.0) as usize * 64 + 64;
        let reference = render_motion_reference(
            &view_at,
            shutter.open,
            shutter.close,
            w,
            h,
            ref_times,
            2,
            &lookup,
        )?;
        ref_notes.push(format!("{name}: {moved:.0} px, {ref_times} sub-frames"));
        let ewa = Sampler::new(world.clone(), Filter::Ewa, FilterOptions::default())?;
        // Every method renders as a shot's frames do: the lens's Jacobians made once.
        let lens = LensFootprints::new(*flat, w, h).expect("report frames are small");
        let bil = Sampler::new(world.clone(), Filter::Bilinear, FilterOptions::default())?;
        let mut row = |method: String, ms: f64, img: &Image| -> Result<f64> {
            let e = compare(img, &reference, Some(Tonemap::Reinhard))?;
            let _ = writeln!(
                md,
                "| {name} | {method} | {ms:.1} | {:.4} | {:.1} |",
                e.rel_rmse, e.psnr
            );
            rows.push(Row {
                case: name.to_string(),
                method,
                ms,
                rel_rmse: e.rel_rmse,
                psnr: e.psnr,
                max_abs: e.max_abs,
            });
            Ok(e.rel_rmse)
        };
        let (ms_swept, img) = timed(reps, || {
            render_motion_cached(
                &ewa,
                Some(&lens),
                &view_at,
                0.0,
                &shutter,
                w,
                h,
                &MotionOptions::default(),
            )
        })?;
        let err_swept = row("swept ewa".into(), ms_swept, &img)?;
        // Ablations: each changes one default.
        let fopts = FilterOptions::default();
        for (label, mopts, fo) in ablations() {
            let sampler = if fo == fopts {
                None
            } else {
                Some(Sampler::new(world.clone(), Filter::Ewa, fo)?)
            };
            let s = sampler.as_ref().unwrap_or(&ewa);
            let (ms, img) = timed(reps, || {
                render_motion_cached(s, Some(&lens), &view_at, 0.0, &shutter, w, h, &mopts)
            })?;
            row(label, ms, &img)?;
        }
        let (ms_still, img) = timed(reps, || {
            render_flat_cached(&ewa, &lens, view_at(0.0)?.world_from_view)
        })?;
        row("still ewa (no blur)".into(), ms_still, &img)?;
        for k in [4usize, 8, 16, 32, 64] {
            for (label, s) in [("bilinear", &bil), ("ewa", &ewa)] {
                let (ms, img) = timed(if k < 64 { reps } else { 1 }, || {
                    sub_frames(s, &lens, &view_at, &shutter, k, (w, h))
                })?;
                row(format!("{k} sub-frames, {label}"), ms, &img)?;
            }
        }
        if name.starts_with("fast pan") {
            pan_err = err_swept;
            let _ = writeln!(
                goals,
                "- fast pan: swept EWA frame time is {:.2}x the still EWA frame's (goal: at most 3x).",
                ms_swept / ms_still
            );
        }
        if name.starts_with("roll") {
            let _ = writeln!(
                goals,
                "- roll: error {:.4}, {:.2}x the pan's {:.4} (goal: within 2x).",
                err_swept,
                err_swept / pan_err,
                pan_err
            );
        }
        let _ = writeln!(goals, "{}", against_supersampling(name, &rows));
        note!("report: motion {name} done");
    }
    let _ = writeln!(
        md,
        "\nThe fastest pixel's path across the shutter, and the reference's sub-frames: {}.",
        ref_notes.join("; ")
    );
    let _ = writeln!(md, "\n### Motion goals, as measured\n\n{goals}");
    Ok((md, rows))
}

/// A turn of the camera over the shutter: its rotation at frame time `t`.
type Rot = Box<dyn Fn(f64) -> DMat3 + Sync>;

/// The motion cases: name, world, whether it is a half-world, lens, and turn.
fn cases(
    w: usize,
    h: usize,
    checker: &DirFn,
    sky: &DirFn,
) -> Vec<(&'static str, DirFn, bool, Flat, Rot)> {
    let ypr = |y: f64, p: f64, r: f64| {
        mat(world_from_camera_ypr(
            y.to_radians(),
            p.to_radians(),
            r.to_radians(),
        ))
    };
    vec![
        (
            "fast pan (20 deg/frame)",
            checker.clone(),
            false,
            persp(60.0, w, h),
            Box::new(move |t| ypr(-20.0 * t, 5.0, 0.0)),
        ),
        (
            "tilt through the zenith, half-world",
            sky.clone(),
            true,
            persp(70.0, w, h),
            Box::new(move |t| ypr(10.0, 90.0 + 40.0 * t, 0.0)),
        ),
        (
            "roll (60 deg/frame)",
            checker.clone(),
            false,
            persp(60.0, w, h),
            Box::new(move |t| ypr(30.0, 10.0, 60.0 * t)),
        ),
        (
            "whip pan across faces (150 deg/frame)",
            checker.clone(),
            false,
            persp(60.0, w, h),
            Box::new(move |t| ypr(45.0 - 150.0 * t, 0.0, 0.0)),
        ),
        (
            "Omnimax frame, turning (15 deg/frame)",
            sky.clone(),
            false,
            Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
            Box::new(move |t| ypr(-15.0 * t, 0.0, 0.0)),
        ),
    ]
}

/// The ablations of the swept filter, each changing one default: label, motion options,
/// filter options.
fn ablations() -> Vec<(String, MotionOptions, FilterOptions)> {
    let defaults = MotionOptions::default();
    let fopts = FilterOptions::default();
    vec![
        (
            format!("swept ewa, straightness {} px", defaults.straightness * 4.0),
            MotionOptions {
                straightness: defaults.straightness * 4.0,
                ..defaults
            },
            fopts,
        ),
        (
            "swept ewa, at least 4 segments".into(),
            MotionOptions {
                min_segments: 4,
                ..defaults
            },
            fopts,
        ),
    ]
    .into_iter()
    .chain([2.0, 0.5, 0.25].map(|k| {
        let a = fopts.max_swept_anisotropy * k;
        (
            format!("swept ewa, swept anisotropy {a}"),
            defaults,
            FilterOptions {
                max_swept_anisotropy: a,
                ..fopts
            },
        )
    }))
    .collect()
}

/// The mean of `k` still frames spread evenly over the shutter.
fn sub_frames(
    s: &Sampler,
    lens: &LensFootprints,
    view_at: &dyn Fn(f64) -> Result<View>,
    shutter: &Shutter,
    k: usize,
    (w, h): (usize, usize),
) -> Result<Image> {
    let mut acc = vec![DVec3::ZERO; w * h];
    for i in 0..k {
        let t = shutter.open + shutter.length() * (i as f64 + 0.5) / k as f64;
        let frame = render_flat_cached(s, lens, view_at(t)?.world_from_view)?;
        for (a, p) in acc.iter_mut().zip(&frame.pixels) {
            *a += p.as_dvec3();
        }
    }
    Ok(Image {
        width: w,
        height: h,
        pixels: acc.iter().map(|a| (*a / k as f64).as_vec3()).collect(),
    })
}

/// One case's line of the 10x goal: the swept filter against 32 sub-frames, the default and
/// the cheapest setting of the table that is at least as accurate as the better of the two
/// 32-sub-frame rows.
fn against_supersampling(case: &str, rows: &[Row]) -> String {
    let get = |m: &str| rows.iter().find(|r| r.case == case && r.method == m);
    let (Some(swept), Some(se), Some(sb)) = (
        get("swept ewa"),
        get("32 sub-frames, ewa"),
        get("32 sub-frames, bilinear"),
    ) else {
        return format!("- {case}: rows missing");
    };
    let target = if se.rel_rmse <= sb.rel_rmse { se } else { sb };
    // A changed setting counts as cheaper only by more than run-to-run noise (10%).
    let cheapest = rows
        .iter()
        .filter(|r| r.case == case && r.method.starts_with("swept ewa"))
        .filter(|r| r.rel_rmse <= target.rel_rmse)
        .filter(|r| r.method == "swept ewa" || r.ms < 0.9 * swept.ms)
        .min_by(|a, b| a.ms.total_cmp(&b.ms));
    let mut line = format!(
        "- {case}: swept EWA error {:.4} in {:.1} ms; 32 sub-frames {:.4} in {:.1} ms (EWA), \
         {:.4} in {:.1} ms (bilinear). Against the more accurate of the two ({}): error ratio \
         {:.2}, {:.1}x less time",
        swept.rel_rmse,
        swept.ms,
        se.rel_rmse,
        se.ms,
        sb.rel_rmse,
        sb.ms,
        target.method,
        swept.rel_rmse / target.rel_rmse,
        target.ms / swept.ms
    );
    match cheapest {
        Some(c) if c.method != "swept ewa" => {
            let _ = write!(
                line,
                "; its error is reached in {:.1}x less time by `{}`",
                target.ms / c.ms,
                c.method
            );
        }
        Some(_) => {}
        None => line.push_str("; no swept setting in the table reaches its error"),
    }
    line.push_str(" (goal: the same error in 10x less time).");
    line
}

/// The longest angular path of a pixel centre over the shutter, in pixels at that pixel (on
/// a 17 x 17 grid of the frame, each path summed over 16 steps).
fn most_pixels_moved(
    view_at: &dyn Fn(f64) -> Result<View>,
    open: f64,
    close: f64,
    w: usize,
    h: usize,
) -> Result<f64> {
    let steps = 16;
    let views = (0..=steps)
        .map(|i| view_at(open + (close - open) * i as f64 / steps as f64))
        .collect::<Result<Vec<_>>>()?;
    let mut most = 0.0f64;
    for gy in 0..17 {
        for gx in 0..17 {
            let uv = DVec2::new((gx as f64 + 0.5) / 17.0, (gy as f64 + 0.5) / 17.0);
            let Some(j) = views[0].dir_jacobian(uv) else {
                continue;
            };
            let pixel = (j.d_du.length() / w as f64).max(j.d_dv.length() / h as f64);
            let mut path = 0.0;
            for pair in views.windows(2) {
                if let (Some(a), Some(b)) = (pair[0].dir_from_uv(uv), pair[1].dir_from_uv(uv)) {
                    path += a.dot(b).clamp(-1.0, 1.0).acos();
                }
            }
            if pixel > 0.0 {
                most = most.max(path / pixel);
            }
        }
    }
    Ok(most)
}
