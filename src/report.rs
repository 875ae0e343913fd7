//! The speed-against-error report (`worldproj report`): a fixed set of views, every filter
//! and plain supersampling, each timed and compared with an honest reference; a markdown
//! table and PNG plots. Every number is measured when the command runs.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::{DMat3, DVec2, DVec3, Vec3};

use crate::convert::render_flat_with;
use crate::cubemap::{BelowHorizon, CubeMap};
use crate::error::{Error, Result};
use crate::filter::{bake, Filter, FilterOptions, Sampler};
use crate::geom::{mat, world_from_camera_ypr, CubeFace};
use crate::image::Image;
use crate::imageio::{read_image, Tonemap};
use crate::metrics::compare;
use crate::plan::faces_read;
use crate::projection::{Flat, Lens, LensModel, OmnimaxParams, View};
use crate::reference::{self, render_supersampled};
use crate::world::{DirFn, World};

/// Options of one report run.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub out: PathBuf,
    /// Smaller sizes and fewer repetitions, for a quick look (and the tests).
    pub quick: bool,
    /// The real HDRI used by the real-world case.
    pub hdri: PathBuf,
    /// Which sections to run.
    pub only: Option<Section>,
}

/// The report's two parts: still filters (filters.md and its plots) and motion blur
/// (motion.md, motion.png).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Section {
    Still,
    Motion,
}

/// One method's figures on one case.
#[derive(Clone, Debug)]
pub struct Row {
    pub case: String,
    pub method: String,
    pub ms: f64,
    pub rel_rmse: f64,
    pub psnr: f64,
    pub max_abs: f64,
}

enum Content {
    Function(DirFn),
    Image(Box<World>),
}

struct Case {
    name: &'static str,
    content: Content,
    cube: usize,
    view: View,
    width: usize,
    height: usize,
    minified: bool,
}

fn look(yaw: f64, pitch: f64) -> DMat3 {
    mat(world_from_camera_ypr(
        yaw.to_radians(),
        pitch.to_radians(),
        0.0,
    ))
}

fn persp(fov_deg: f64, w: usize, h: usize) -> Flat {
    Flat::Lens(Lens::perspective(
        fov_deg.to_radians(),
        w as f64 / h as f64,
        DVec2::ZERO,
    ))
}

fn cases(o: &ReportOptions) -> Result<Vec<Case>> {
    let q = o.quick;
    let s = |full: usize, quick: usize| if q { quick } else { full };
    let hdri = World::Flat {
        image: read_image(&o.hdri)?,
        view: View::new(Flat::Equirect, DMat3::IDENTITY),
    };
    // The corner (1, 1, 1) / sqrt 3 seen head on: yaw 135 degrees turns -Z towards +X +Z.
    let corner_yaw = 135.0f64;
    let corner_pitch = (1.0f64 / 3.0f64.sqrt()).asin().to_degrees();
    Ok(vec![
        Case {
            name: "forward",
            content: Content::Function(reference::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(persp(60.0, 320, 180), look(10.0, 5.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            name: "cube corner",
            content: Content::Function(reference::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(persp(60.0, 320, 180), look(corner_yaw, corner_pitch)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            name: "grazing, near the pole",
            content: Content::Function(reference::checker(s(512, 256))),
            cube: s(1024, 512),
            // Wide angle, so footprints at the frame's sides are long and thin (eccentricity
            // over 10), with the pole and the checker's converging cells in view.
            view: View::new(persp(140.0, 320, 180), look(20.0, 60.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: false,
        },
        Case {
            // Every row of a lat-long frame spans 360 degrees: near the poles its pixels are
            // long and thin (eccentricity up to 1 / cos(latitude)), the anisotropic case.
            name: "lat-long output, poles",
            content: Content::Function(reference::checker(s(512, 256))),
            cube: s(1024, 512),
            view: View::new(Flat::Equirect, look(0.0, 0.0)),
            width: s(320, 160),
            height: s(160, 80),
            minified: false,
        },
        Case {
            name: "minified 4096^2 -> 320x180",
            content: Content::Function(reference::star_field(720, 0.0015, 11)),
            cube: s(4096, 1024),
            view: View::new(persp(60.0, 320, 180), look(-8.0, 3.0)),
            width: s(320, 160),
            height: s(180, 90),
            minified: true,
        },
        Case {
            name: "fisheye 180",
            content: Content::Function(reference::sharp_horizon(0.3)),
            cube: s(1024, 512),
            view: View::new(
                Flat::Lens(Lens::fisheye(
                    LensModel::Equidistant,
                    std::f64::consts::PI,
                    1.0,
                )),
                look(0.0, 10.0),
            ),
            width: s(256, 128),
            height: s(256, 128),
            minified: false,
        },
        Case {
            name: "Omnimax frame",
            content: Content::Function(reference::sun_over_dim_sky(DVec3::new(0.3, 0.5, -1.0))),
            cube: s(1024, 512),
            view: View::new(
                Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
                look(0.0, 0.0),
            ),
            width: s(334, 167),
            height: s(250, 125),
            minified: false,
        },
        Case {
            name: "real HDRI, minified",
            content: Content::Image(Box::new(hdri)),
            cube: 256,
            view: View::new(persp(120.0, 192, 108), look(-30.0, -10.0)),
            width: s(192, 96),
            height: s(108, 54),
            minified: true,
        },
    ])
}

/// Median wall time of `reps` runs of `f` (the last result is returned).
fn timed<T>(reps: usize, mut f: impl FnMut() -> Result<T>) -> Result<(f64, T)> {
    let mut times = vec![];
    let mut last = None;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        last = Some(f()?);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    Ok((times[times.len() / 2], last.expect("reps >= 1")))
}

fn cube_world(content: &Content, n: usize, faces: [bool; 6]) -> Result<CubeMap> {
    match content {
        Content::Function(f) => bake(&World::Function(f.clone()), n, faces),
        Content::Image(w) => bake(w, n, faces),
    }
}

/// Runs the report, writes `filters.md`, `filters.png` and `resolution.png` under
/// `opts.out`, and returns the markdown.
pub fn run(opts: &ReportOptions) -> Result<String> {
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let reps = if opts.quick { 1 } else { 3 };
    let mut md = String::new();
    if opts.only != Some(Section::Motion) {
        md.push_str(&still_section(opts, reps)?);
    }
    if opts.only != Some(Section::Still) {
        let (motion, rows) = motion_section(opts, reps)?;
        write_text(&opts.out.join("motion.md"), &motion)?;
        plot_motion(&opts.out.join("motion.png"), &rows)?;
        md.push_str(&motion);
    }
    Ok(md)
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| Error::io(path, e))
}

/// The still filters against the reference: writes filters.md, filters.png, resolution.png.
fn still_section(opts: &ReportOptions, reps: usize) -> Result<String> {
    let ref_n = if opts.quick { 12 } else { 24 };
    let mut rows: Vec<Row> = vec![];
    let mut notes = String::new();
    let mut seam_line = String::new();
    let mut minified = vec![];
    for case in cases(opts)? {
        if case.minified {
            minified.push(case.name.to_string());
        }
        let faces = faces_read(&[case.view], case.width, case.height);
        let t0 = Instant::now();
        let cube = cube_world(&case.content, case.cube, faces)?;
        let bake_ms = t0.elapsed().as_secs_f64() * 1e3;
        let world = World::Cube {
            cube,
            below: BelowHorizon::Error,
        };
        // The reference: the analytic function itself, or the full-resolution cube.
        let reference = match &case.content {
            Content::Function(f) => {
                let f = f.clone();
                render_supersampled(&case.view, case.width, case.height, ref_n, 1, &move |d| {
                    Some(f(d))
                })?
            }
            Content::Image(_) => {
                render_supersampled(&case.view, case.width, case.height, ref_n, 1, &|d| {
                    world.sample(d, Filter::Bilinear)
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
        let mut pyramid_ms = 0.0;
        let mut pyramid_mb = 0.0;
        let mut ewa_img = None;
        for filter in [
            Filter::Nearest,
            Filter::Bilinear,
            Filter::Trilinear,
            Filter::Ewa,
        ] {
            let t0 = Instant::now();
            let sampler = Sampler::new(
                world.clone(),
                filter,
                FilterOptions {
                    faces,
                    ..FilterOptions::default()
                },
            )?;
            if let Some(p) = sampler.pyramid() {
                pyramid_ms = t0.elapsed().as_secs_f64() * 1e3;
                pyramid_mb = p.bytes() as f64 / (1 << 20) as f64;
            }
            let (ms, img) = timed(reps, || {
                render_flat_with(&sampler, &case.view, case.width, case.height)
            })?;
            add(format!("{filter:?}").to_lowercase(), ms, &img)?;
            if filter == Filter::Ewa {
                ewa_img = Some(img);
            }
        }
        for n in [2usize, 4, 8] {
            let (ms, img) = timed(reps, || {
                render_supersampled(&case.view, case.width, case.height, n, 7, &|d| {
                    world.sample(d, Filter::Bilinear)
                })
            })?;
            add(format!("supersample {}", n * n), ms, &img)?;
        }
        if case.name.starts_with("lat-long") {
            let d = FilterOptions::default();
            let ablations = [
                (
                    "ewa, max anisotropy 4",
                    FilterOptions {
                        max_anisotropy: 4.0,
                        ..d
                    },
                ),
                (
                    "ewa, max anisotropy 8",
                    FilterOptions {
                        max_anisotropy: 8.0,
                        ..d
                    },
                ),
                (
                    "ewa, max anisotropy 32",
                    FilterOptions {
                        max_anisotropy: 32.0,
                        ..d
                    },
                ),
                (
                    "ewa, lod bias 0 (minor axis ~1 texel)",
                    FilterOptions { lod_bias: 0.0, ..d },
                ),
                (
                    "ewa, lod bias -1",
                    FilterOptions {
                        lod_bias: -1.0,
                        ..d
                    },
                ),
            ];
            for (label, o) in ablations {
                let sampler =
                    Sampler::new(world.clone(), Filter::Ewa, FilterOptions { faces, ..o })?;
                let (ms, img) = timed(reps, || {
                    render_flat_with(&sampler, &case.view, case.width, case.height)
                })?;
                add(label.to_string(), ms, &img)?;
            }
        }
        if case.name == "cube corner" {
            let (edge, interior) =
                seam_errors(&case, ewa_img.as_ref().expect("ewa ran"), &reference);
            seam_line = format!(
                "Seams (cube corner view, EWA): RMSE of pixels whose footprint crosses a cube edge or corner \
                 {edge:.4}, of the other pixels {interior:.4}: ratio {:.2} (goal: at most 1.2).",
                edge / interior
            );
        }
        let nfaces = faces.iter().filter(|&&f| f).count();
        let _ = writeln!(
            notes,
            "- {}: cube {}^2, {nfaces} of 6 faces built (planning), bake {bake_ms:.0} ms, pyramid {pyramid_ms:.0} ms and {pyramid_mb:.1} MiB; reference {}x{} stratified samples per pixel of the {}.",
            case.name,
            case.cube,
            ref_n,
            ref_n,
            match case.content {
                Content::Function(_) => "analytic world",
                Content::Image(_) => "full-resolution cube",
            }
        );
        eprintln!("report: {} done", case.name);
    }
    let curve = resolution_curve(opts, reps)?;
    let md = markdown(&rows, &notes, &seam_line, &curve, &minified, opts);
    write_text(&opts.out.join("filters.md"), &md)?;
    plot_filters(&opts.out.join("filters.png"), &rows)?;
    plot_curve(&opts.out.join("resolution.png"), &curve)?;
    Ok(md)
}

/// The motion cases: swept EWA ellipses against temporal supersampling (bilinear or EWA per
/// sub-frame), all against a reference of 64 sub-frames x 16 samples of the pixel filter of
/// the analytic world per pixel. Box shutter of 180 degrees centred on frame 0.
fn motion_section(opts: &ReportOptions, reps: usize) -> Result<(String, Vec<Row>)> {
    use crate::motion::{render_motion, MotionOptions, Shutter, ShutterCurve};
    let (w, h) = if opts.quick { (128, 72) } else { (256, 144) };
    let n = if opts.quick { 256 } else { 512 };
    let shutter = Shutter::centred(180.0, ShutterCurve::Box);
    let checker = reference::checker(if opts.quick { 128 } else { 256 });
    let sky = reference::sun_over_dim_sky(DVec3::new(0.2, 0.9, -0.3));
    type Rot = Box<dyn Fn(f64) -> DMat3 + Sync>;
    let ypr = |y: f64, p: f64, r: f64| {
        mat(world_from_camera_ypr(
            y.to_radians(),
            p.to_radians(),
            r.to_radians(),
        ))
    };
    let cases: Vec<(&str, DirFn, bool, Flat, Rot)> = vec![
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
    ];
    let mut md = String::from("\n## Motion blur\n\n");
    let _ = writeln!(
        md,
        "Box shutter of 180 degrees. `swept ewa` is this step's filter: per pixel, the still EWA kernel \
         integrated in closed form along the pixel's path (a chain of arcs where the path bends), \
         with the defaults; the `swept ewa, ...` rows change one default each. `N sub-frames` average N \
         still frames across the shutter. Errors are relative RMSE of Reinhard tone-mapped values against \
         at least 256 sub-frames (more for fast motion, listed below the table) x 2x2 samples of the exact pixel filter per pixel and sub-frame, of the analytic world; times are \
         medians of {reps} runs on this machine. Frames {w}x{h}, cube {n}^2.\n"
    );
    let _ = writeln!(md, "| motion | method | ms / frame | rel. RMSE | PSNR dB |");
    let _ = writeln!(md, "| --- | --- | ---: | ---: | ---: |");
    let mut goals = String::new();
    let mut rows = vec![];
    let mut ref_notes = vec![];
    let mut pan_err = 0.0;
    for (name, f, half, flat, rot) in &cases {
        let view_at = |t: f64| -> Result<View> { Ok(View::new(*flat, rot(t))) };
        let cube = bake(&World::Function(f.clone()), n, [true; 6])?;
        let cube = if *half { cube.upper_half() } else { cube };
        let world = World::Cube {
            cube,
            below: BelowHorizon::Extend,
        };
        // The half-world's reference sees what the half-cube shows below the horizon (extend).
        let f_ref = f.clone();
        let lookup = move |d: DVec3| {
            let d = if *half && d.y < 0.0 {
                DVec3::new(d.x, 0.0, d.z)
                    .try_normalize()
                    .unwrap_or(DVec3::NEG_Z)
            } else {
                d
            };
            Some(f_ref(d))
        };
        // At least two sub-frames per pixel the fastest pixel moves, and four times the most
        // any compared method uses, so that the reference's own steps stay out of the figures.
        let moved = most_pixels_moved(&view_at, shutter.open, shutter.close, w, h)?;
        let ref_times = (2.0 * moved).max(256.0).div_euclid(64.0) as usize * 64 + 64;
        let reference = reference::render_motion_reference(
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
            render_motion(
                &ewa,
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
        let defaults = MotionOptions::default();
        let fopts = FilterOptions::default();
        let variants: Vec<(String, MotionOptions, FilterOptions)> = vec![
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
        .collect();
        for (label, mopts, fo) in variants {
            let sampler = if fo == fopts {
                None
            } else {
                Some(Sampler::new(world.clone(), Filter::Ewa, fo)?)
            };
            let s = sampler.as_ref().unwrap_or(&ewa);
            let (ms, img) = timed(reps, || {
                render_motion(s, &view_at, 0.0, &shutter, w, h, &mopts)
            })?;
            row(label, ms, &img)?;
        }
        let (ms_still, img) = timed(reps, || render_flat_with(&ewa, &view_at(0.0)?, w, h))?;
        row("still ewa (no blur)".into(), ms_still, &img)?;
        for k in [4usize, 8, 16, 32, 64] {
            for (label, s) in [("bilinear", &bil), ("ewa", &ewa)] {
                let (ms, img) = timed(if k < 64 { reps } else { 1 }, || {
                    let mut acc = vec![DVec3::ZERO; w * h];
                    for i in 0..k {
                        let t = shutter.open + shutter.length() * (i as f64 + 0.5) / k as f64;
                        let frame = render_flat_with(s, &view_at(t)?, w, h)?;
                        for (a, p) in acc.iter_mut().zip(&frame.pixels) {
                            *a += p.as_dvec3();
                        }
                    }
                    Ok(Image {
                        width: w,
                        height: h,
                        pixels: acc.iter().map(|a| (*a / k as f64).as_vec3()).collect(),
                    })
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
        eprintln!("report: motion {name} done");
    }
    let _ = writeln!(
        md,
        "\nThe fastest pixel's path across the shutter, and the reference's sub-frames: {}.",
        ref_notes.join("; ")
    );
    let _ = writeln!(md, "\n### Motion goals, as measured\n\n{goals}");
    Ok((md, rows))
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

/// One point of the resolution curve: face edge, then ns / pixel and relative RMSE of EWA,
/// then of bilinear.
type CurvePoint = (usize, f64, f64, f64, f64);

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
    let world_fn = reference::checker(if opts.quick { 512 } else { 2048 });
    let reference = {
        let f = world_fn.clone();
        render_supersampled(&view, w, h, if opts.quick { 8 } else { 16 }, 3, &move |d| {
            Some(f(d))
        })?
    };
    let mut out = vec![];
    for &n in sizes {
        let cube = bake(&World::Function(world_fn.clone()), n, faces)?;
        let world = World::Cube {
            cube,
            below: BelowHorizon::Error,
        };
        let mut figures = vec![];
        for filter in [Filter::Ewa, Filter::Bilinear] {
            let sampler = Sampler::new(
                world.clone(),
                filter,
                FilterOptions {
                    faces,
                    ..FilterOptions::default()
                },
            )?;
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

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            include_bytes!("../assets/fonts/DejaVuSans.ttf"),
        );
    });
}

fn save_rgb(path: &Path, buf: Vec<u8>, w: u32, h: u32) -> Result<()> {
    let img =
        ::image::RgbImage::from_raw(w, h, buf).ok_or_else(|| Error::invalid("plot buffer"))?;
    img.save_with_format(path, ::image::ImageFormat::Png)
        .map_err(|e| Error::decode(path, format!("cannot write plot: {e}")))
}

/// A tick label with two significant digits and no float noise.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("plot: {e}"))
}

/// A log-log chart on a bitmap panel.
type LogLogChart<'a, 'b> = plotters::chart::ChartContext<
    'a,
    plotters::prelude::BitMapBackend<'b>,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::combinators::LogCoord<f64>,
    >,
>;

/// A panel of time per frame against error, both logarithmic, spanning `pts`.
fn speed_error_chart<'a, 'b>(
    panel: &'a plotters::drawing::DrawingArea<
        plotters::prelude::BitMapBackend<'b>,
        plotters::coord::Shift,
    >,
    caption: &str,
    caption_size: u32,
    pts: &[&Row],
) -> Result<LogLogChart<'a, 'b>> {
    use plotters::prelude::*;
    let (tmin, tmax) = pts
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), r| (a.min(r.ms), b.max(r.ms)));
    let (emin, emax) = pts.iter().fold((f64::MAX, 0.0f64), |(a, b), r| {
        (a.min(r.rel_rmse), b.max(r.rel_rmse))
    });
    let mut chart = ChartBuilder::on(panel)
        .caption(caption, ("sans-serif", caption_size))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(48)
        .build_cartesian_2d(
            (tmin.max(1e-3) / 1.5..tmax * 1.5).log_scale(),
            (emin.max(1e-6) / 1.5..emax * 1.5).log_scale(),
        )
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("ms / frame")
        .y_desc("rel. RMSE")
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| short(*v))
        .y_label_formatter(&|v| short(*v))
        .light_line_style(WHITE)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

fn plot_filters(path: &Path, rows: &[Row]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (1600u32, 800u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut cases: Vec<&str> = vec![];
        for r in rows {
            if !cases.contains(&r.case.as_str()) {
                cases.push(&r.case);
            }
        }
        let panels = root.split_evenly((2, 4));
        let methods = [
            "nearest",
            "bilinear",
            "trilinear",
            "ewa",
            "supersample 4",
            "supersample 16",
            "supersample 64",
        ];
        let colours = [
            RED,
            MAGENTA,
            CYAN,
            BLUE,
            RGBColor(120, 120, 120),
            RGBColor(60, 60, 60),
            BLACK,
        ];
        for (panel, case) in panels.iter().zip(&cases) {
            let pts: Vec<&Row> = rows
                .iter()
                .filter(|r| r.case == *case && methods.contains(&r.method.as_str()))
                .collect();
            let mut chart = speed_error_chart(panel, case, 18, &pts)?;
            for (m, c) in methods.iter().zip(colours.iter()) {
                if let Some(r) = pts.iter().find(|r| r.method == *m) {
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            (r.ms, r.rel_rmse),
                            5,
                            c.filled(),
                        )))
                        .map_err(plot_err)?
                        .label(*m)
                        .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
                }
            }
            let ss: Vec<(f64, f64)> = ["supersample 4", "supersample 16", "supersample 64"]
                .iter()
                .filter_map(|m| {
                    pts.iter()
                        .find(|r| r.method == *m)
                        .map(|r| (r.ms, r.rel_rmse))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(ss, &BLACK))
                .map_err(plot_err)?;
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 10))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}

/// Speed against error for each motion case: the two temporal-supersampling curves (bilinear
/// and EWA per sub-frame, 4 to 64 sub-frames) and the swept-EWA points.
fn plot_motion(path: &Path, rows: &[Row]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (1500u32, 900u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut cases: Vec<&str> = vec![];
        for r in rows {
            if !cases.contains(&r.case.as_str()) {
                cases.push(&r.case);
            }
        }
        for (panel, case) in root.split_evenly((2, 3)).iter().zip(&cases) {
            let pts: Vec<&Row> = rows.iter().filter(|r| r.case == *case).collect();
            let mut chart = speed_error_chart(panel, case, 17, &pts)?;
            for (label, colour) in [("bilinear", MAGENTA), ("ewa", BLUE)] {
                let suffix = format!("sub-frames, {label}");
                let line: Vec<(f64, f64)> = pts
                    .iter()
                    .filter(|r| r.method.ends_with(&suffix))
                    .map(|r| (r.ms, r.rel_rmse))
                    .collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(format!("4..64 {suffix}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
                chart
                    .draw_series(line.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                    .map_err(plot_err)?;
            }
            let variants: Vec<(f64, f64)> = pts
                .iter()
                .filter(|r| r.method.starts_with("swept ewa,"))
                .map(|r| (r.ms, r.rel_rmse))
                .collect();
            let light = RGBColor(240, 150, 150);
            chart
                .draw_series(
                    variants
                        .into_iter()
                        .map(|p| TriangleMarker::new(p, 5, light.stroke_width(1))),
                )
                .map_err(plot_err)?
                .label("swept ewa, one default changed")
                .legend(move |(x, y)| TriangleMarker::new((x, y), 4, light.stroke_width(1)));
            for (label, colour) in [
                ("swept ewa", RED),
                ("still ewa (no blur)", RGBColor(120, 120, 120)),
            ] {
                if let Some(r) = pts.iter().find(|r| r.method == label) {
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(
                            (r.ms, r.rel_rmse),
                            7,
                            colour.filled(),
                        )))
                        .map_err(plot_err)?
                        .label(label)
                        .legend(move |(x, y)| TriangleMarker::new((x, y), 5, colour.filled()));
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 10))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}

fn plot_curve(path: &Path, curve: &[CurvePoint]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (800u32, 450u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let nmax = curve.iter().map(|c| c.0).max().unwrap_or(1) as f64;
        let nmin = curve.iter().map(|c| c.0).min().unwrap_or(1) as f64;
        let tmax = curve.iter().map(|c| c.1.max(c.3)).fold(0.0, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .caption("Cost per pixel as the cube face grows", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d((nmin / 1.3..nmax * 1.3).log_scale(), 0.0..tmax * 1.2)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_labels(6)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .light_line_style(WHITE)
            .x_desc("face edge (texels)")
            .y_desc("ns / pixel")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_err)?;
        for (label, colour, sel) in [("ewa", BLUE, 1usize), ("bilinear", MAGENTA, 3)] {
            let pts: Vec<(f64, f64)> = curve
                .iter()
                .map(|c| (c.0 as f64, if sel == 1 { c.1 } else { c.3 }))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(plot_err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
                .map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}
