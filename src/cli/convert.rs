//! `worldproj convert`: one world projection into another projection or cube layout.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use glam::{DMat3, DVec2};

use super::{
    check_output_folder, choice, finite_f32, finite_f64, nan_check, note_written, parse_below,
};
use worldproj::filter::{
    pyramid_edge, render_cube_with, render_flat_with, BuildOptions, Filter, FilterOptions,
    Footprint, Sampler,
};
use worldproj::io::image_file::{
    encode_image_tagged, write_image_tagged, Display, Format, Tonemap,
};
use worldproj::io::layout::{self, CubeLayout, FaceConvention};
use worldproj::io::spec::{load_world, NanPolicy, WorldSource};
use worldproj::math::geom::{mat, world_from_camera_ypr};
use worldproj::named::Named;
use worldproj::pipeline::plan::{
    cube_footprints, faces_read_strided, finest_level, finest_level_of, Probe, PLAN_STRIDE,
};
use worldproj::projection::kind::{Shape, PROJECTIONS};
use worldproj::projection::{LensModel, LensOption, LensOptions, ProjectionKind, View};
use worldproj::world::image::check_size;
use worldproj::world::World;

#[derive(Args)]
pub struct ConvertArgs {
    /// Input image (for six files: any one face, e.g. sky_px.exr, or sky_{face}.exr).
    input: PathBuf,
    /// Output image (for --layout six: base name, faces are written as NAME_px.EXT ...).
    output: PathBuf,
    /// Output projection.
    #[arg(long, value_parser = choice::<ProjectionKind>())]
    to: ProjectionKind,
    /// Output cube layout [default: c6x1 for cube, half-hcross for half-cube].
    #[arg(long, value_parser = choice::<CubeLayout>())]
    layout: Option<CubeLayout>,
    /// Output cube face convention.
    #[arg(long, value_parser = choice::<FaceConvention>(), default_value = FaceConvention::Natural.name())]
    faces: FaceConvention,
    /// Cube face edge in pixels (cube outputs) [default: matched to the input's resolution].
    #[arg(long)]
    size: Option<usize>,
    /// Output width in pixels (flat outputs).
    #[arg(long)]
    width: Option<usize>,
    /// Output height in pixels (flat outputs).
    #[arg(long)]
    height: Option<usize>,
    #[arg(long, value_parser = choice::<Filter>(), default_value = Filter::default().name())]
    filter: Filter,
    /// EWA: largest ratio of the footprint ellipse's axes.
    #[arg(long, value_parser = finite_f64, default_value_t = FilterOptions::default().max_anisotropy)]
    max_anisotropy: f64,
    /// Trilinear / EWA on a non-cube input: face edge of the cube it is baked into first
    /// [default: matched to the input].
    #[arg(long)]
    bake_size: Option<usize>,
    /// View yaw in degrees (positive turns left, towards -X).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw: f64,
    /// View pitch in degrees (positive looks up).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    pitch: f64,
    /// View roll in degrees (positive turns the picture clockwise).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    roll: f64,
    /// Output field of view in degrees (perspective: horizontal; fisheye: across the circle).
    #[arg(long, value_parser = finite_f64)]
    fov: Option<f64>,
    /// Output fisheye lens model.
    /// [default: equidistant]
    #[arg(long, value_parser = choice::<LensModel>())]
    lens: Option<LensModel>,
    /// Output Mercator cut-off latitude in degrees [default: 85.0511, a square map].
    #[arg(long, value_parser = finite_f64)]
    max_lat: Option<f64>,
    /// Perspective lens shift, fraction of the frame width (positive moves the frame right).
    #[arg(long, value_parser = finite_f64, allow_negative_numbers = true)]
    shift_x: Option<f64>,
    /// Perspective lens shift, fraction of the frame height (positive moves the frame up).
    #[arg(long, value_parser = finite_f64, allow_negative_numbers = true)]
    shift_y: Option<f64>,
    /// Omnimax dome tilt in degrees.
    #[arg(long, value_parser = finite_f64)]
    tilt: Option<f64>,
    /// Input projection [default: detected from the image shape].
    #[arg(long, value_parser = choice::<ProjectionKind>())]
    from: Option<ProjectionKind>,
    /// Input cube layout [default: detected].
    #[arg(long, value_parser = choice::<CubeLayout>())]
    from_layout: Option<CubeLayout>,
    /// Input cube face convention.
    #[arg(long, value_parser = choice::<FaceConvention>(), default_value = FaceConvention::Natural.name())]
    from_faces: FaceConvention,
    /// Input field of view in degrees (fisheye / perspective inputs).
    #[arg(long, value_parser = finite_f64)]
    from_fov: Option<f64>,
    /// Input fisheye lens model.
    #[arg(long, value_parser = choice::<LensModel>(), default_value = LensModel::Equidistant.name())]
    from_lens: LensModel,
    /// Yaw of a flat input's view in the world, degrees (e.g. where a fisheye photo looked).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    from_yaw: f64,
    /// Pitch of a flat input's view in the world, degrees (90: a fisheye pointed at the zenith).
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    from_pitch: f64,
    /// Roll of a flat input's view in the world, degrees.
    #[arg(long, value_parser = finite_f64, default_value_t = 0.0, allow_negative_numbers = true)]
    from_roll: f64,
    /// Below the horizon of a half-cube input: `error`, `extend`, or a linear colour `R,G,B`.
    #[arg(long, default_value = "error")]
    below_horizon: String,
    /// NaN / Inf in the input.
    #[arg(long, value_parser = choice::<NanPolicy>(), default_value = NanPolicy::Sanitise.name())]
    nan: NanPolicy,
    /// Tone curve for PNG / JPEG output.
    /// [default: clamp]
    #[arg(long, value_parser = choice::<Tonemap>())]
    tonemap: Option<Tonemap>,
    /// Exposure in stops for PNG / JPEG output.
    #[arg(long, value_parser = finite_f32, allow_negative_numbers = true)]
    exposure: Option<f32>,
}

pub fn run(a: ConvertArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let below = parse_below(&a.below_horizon)?;
    let src = WorldSource {
        projection: a.from,
        layout: a.from_layout,
        faces: a.from_faces,
        lens: LensOptions {
            model: a.from_lens,
            fov: a.from_fov,
            ..LensOptions::default()
        },
        below,
        world_from_input: mat(world_from_camera_ypr(
            a.from_yaw.to_radians(),
            a.from_pitch.to_radians(),
            a.from_roll.to_radians(),
        )),
        ..WorldSource::new(&a.input)
    };
    // Validate the output side before reading anything big.
    check_output(&a)?;
    let world = load_world(&src, &nan_check(a.nan))?;
    let rot = mat(world_from_camera_ypr(
        a.yaw.to_radians(),
        a.pitch.to_radians(),
        a.roll.to_radians(),
    ));
    let display = Display {
        tonemap: a.tonemap.unwrap_or_default(),
        exposure: a.exposure.unwrap_or(0.0),
    };
    // A file's world always has a resolution of its own.
    let native_width = world.native_equirect_width().unwrap_or(2048);
    let default_cube = (native_width / 4).max(2) & !1;
    let filter_opts = FilterOptions {
        max_anisotropy: a.max_anisotropy,
        ..FilterOptions::default()
    };
    let out = Out {
        world,
        rot,
        display,
        filter_opts,
        start,
    };
    if a.to.is_cube() {
        return to_cube(&a, out, default_cube);
    }
    let opts = LensOptions {
        model: a.lens.unwrap_or(LensModel::Equidistant),
        fov: a.fov,
        max_lat: a.max_lat.unwrap_or(LensOptions::default().max_lat),
        shift: DVec2::new(a.shift_x.unwrap_or(0.0), a.shift_y.unwrap_or(0.0)),
        tilt: a.tilt.unwrap_or(LensOptions::default().tilt),
    };
    to_flat(&a, out, &opts, native_width)
}

/// What the two outputs share: the world, the output's turn, how it is displayed, the
/// filter's tuning, and when the command started.
struct Out {
    world: World,
    rot: DMat3,
    display: Display,
    filter_opts: FilterOptions,
    start: std::time::Instant,
}

/// Refuses output options that cannot hold, before anything is read.
fn check_output(a: &ConvertArgs) -> Result<()> {
    let format = Format::of_path(&a.output)?;
    check_options_apply(a, format)?;
    check_output_folder(&a.output)?;
    if let Some(n) = a.size {
        layout::check_face_size(n, a.to == ProjectionKind::HalfCube)
            .with_context(|| format!("--size {n}"))?;
    }
    for (name, v) in [("--width", a.width), ("--height", a.height)] {
        if v == Some(0) {
            refuse!("{name} 0: the output would have no pixels");
        }
    }
    check_size(
        "output",
        a.width.unwrap_or(1) as u64,
        a.height.unwrap_or(1) as u64,
    )
    .context("--width / --height")?;
    if !(a.max_anisotropy >= 1.0 && a.max_anisotropy.is_finite()) {
        refuse!(
            "--max-anisotropy {}: expected a finite number of at least 1",
            a.max_anisotropy
        );
    }
    if let Some(n) = a.bake_size {
        layout::check_face_size(n, false).with_context(|| format!("--bake-size {n}"))?;
    }
    Ok(())
}

/// A cube output of `n` (given or `default_cube`) texels a face edge.
fn to_cube(a: &ConvertArgs, out: Out, default_cube: usize) -> Result<()> {
    let Out {
        world,
        rot,
        display,
        filter_opts,
        start,
    } = out;
    // Only the levels the output reads are built (a minified output never bakes level 0). A
    // cube output plans every texel's footprint (exact); a flat one every 8th pixel, as shots
    // do (a level finer for safety).
    let plan = |footprints: &mut dyn Iterator<Item = Footprint>| -> BuildOptions {
        let first_level = match pyramid_edge(&world, a.bake_size) {
            Some(n) if a.filter.needs_pyramid() => {
                finest_level_of(footprints, n, a.filter, &filter_opts)
            }
            _ => 0,
        };
        BuildOptions {
            bake_size: a.bake_size,
            first_level,
            ..BuildOptions::default()
        }
    };
    let half = a.to == ProjectionKind::HalfCube;
    let n = a.size.unwrap_or(default_cube);
    layout::check_face_size(n, half)?;
    let out_layout = a.layout.unwrap_or(if half {
        CubeLayout::HalfHcross
    } else {
        CubeLayout::C6x1
    });
    if out_layout != CubeLayout::Six && out_layout.is_half() != half {
        refuse!(
            "--layout {} does not hold a {}",
            out_layout.name(),
            a.to.name()
        );
    }
    let build = plan(&mut cube_footprints(n, half, rot));
    let sampler = Sampler::with_build(world, a.filter, filter_opts, &build)?;
    let cube =
        render_cube_with(&sampler, n, half, rot).with_context(|| a.input.display().to_string())?;
    if out_layout == CubeLayout::Six {
        let written = layout::write_six(&cube, &a.output, a.faces, |to, dest, img| {
            let format = Format::of_path(dest)?;
            encode_image_tagged(to, dest, format, img, &display, &a.to.tags())
        })?;
        let what = format!("{} {} faces of {n}x{n} pixels", written.len(), a.to.name());
        note_written(&written, &what, start);
    } else {
        let img = layout::pack(&cube, out_layout, a.faces)?;
        write_image_tagged(&a.output, &img, &display, &a.to.tags())?;
        let what = format!(
            "a {} of {n}x{n} faces in {} ({}x{} pixels)",
            a.to.name(),
            out_layout.name(),
            img.width,
            img.height
        );
        note_written(std::slice::from_ref(&a.output), &what, start);
    }
    Ok(())
}

/// A flat output (lat-long, Mercator, a lens) of the size given or natural.
fn to_flat(a: &ConvertArgs, out: Out, opts: &LensOptions, native_width: usize) -> Result<()> {
    let Out {
        world,
        rot,
        display,
        filter_opts,
        start,
    } = out;
    if let Some(l) = a.layout {
        refuse!(
            "--layout {} applies to cube outputs, not {}",
            l.name(),
            a.to.name()
        );
    }
    // A frame given one side takes the shape the projection has at its own aspect.
    let (aspect, fixed) = match a.to.projection().shape {
        Shape::Frame { aspect, fixed } => (aspect, fixed),
        Shape::Map | Shape::Cube { .. } => (1.0, false),
    };
    let natural = a.to.flat(opts, aspect)?.natural_aspect();
    let (w, h) = match (a.width, a.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((w as f64 / natural).round() as usize).max(1)),
        (None, Some(h)) => (((h as f64 * natural).round() as usize).max(1), h),
        (None, None) => {
            let w = match a.to.projection().shape {
                Shape::Map => native_width,
                _ => 1024,
            };
            (w, ((w as f64 / natural).round() as usize).max(1))
        }
    };
    check_size("output", w as u64, h as u64)?;
    let flat = a.to.flat(opts, w as f64 / h as f64)?;
    let view = View::new(flat, rot);
    let build = if a.filter.needs_pyramid() {
        let probe = Probe {
            views: std::slice::from_ref(&view),
            width: w,
            height: h,
            stride: PLAN_STRIDE,
        };
        let first_level = match pyramid_edge(&world, a.bake_size) {
            Some(n) => finest_level(probe, n, a.filter, &filter_opts),
            None => 0,
        };
        BuildOptions {
            faces: faces_read_strided(&[view], w, h, PLAN_STRIDE),
            first_level,
            bake_size: a.bake_size,
        }
    } else {
        BuildOptions::default()
    };
    if fixed {
        let want = flat.natural_aspect();
        let got = w as f64 / h as f64;
        if (got / want - 1.0).abs() > 0.01 {
            refuse!(
                "{} frames are {want:.4}:1, but {w}x{h} is {got:.4}:1; give only --width or --height",
                a.to.name()
            );
        }
    }
    let sampler = Sampler::with_build(world, a.filter, filter_opts, &build)?;
    let img =
        render_flat_with(&sampler, &view, w, h).with_context(|| a.input.display().to_string())?;
    write_image_tagged(&a.output, &img, &display, &a.to.tags())?;
    let what = format!("{} of {w}x{h} pixels", a.to.name());
    note_written(std::slice::from_ref(&a.output), &what, start);
    Ok(())
}

/// Refuses output options that the output would ignore (`--fov` on an equirect, `--width` on a
/// cube, `--tonemap` on an EXR), so that a mistyped command does not quietly do something else.
fn check_options_apply(a: &ConvertArgs, format: Format) -> Result<()> {
    let to = a.to;
    let flat_only = [
        ("--width", a.width.is_some()),
        ("--height", a.height.is_some()),
    ];
    let lens_options = [
        ("--fov", a.fov.is_some(), LensOption::Fov),
        ("--lens", a.lens.is_some(), LensOption::Model),
        ("--max-lat", a.max_lat.is_some(), LensOption::MaxLat),
        ("--shift-x", a.shift_x.is_some(), LensOption::Shift),
        ("--shift-y", a.shift_y.is_some(), LensOption::Shift),
        ("--tilt", a.tilt.is_some(), LensOption::Tilt),
    ];
    for (name, given) in flat_only {
        if given && to.is_cube() {
            refuse!(
                "{name} applies to flat outputs, not to {} (give its face edge with --size)",
                to.name()
            );
        }
    }
    if a.size.is_some() && !to.is_cube() {
        refuse!(
            "--size applies to cube outputs, not to {} (give --width or --height)",
            to.name()
        );
    }
    for (name, given, option) in lens_options {
        if given && !to.reads(option) {
            let names: Vec<&str> = PROJECTIONS
                .iter()
                .filter(|p| p.options.contains(&option))
                .map(|p| p.name)
                .collect();
            refuse!(
                "{name} applies to {} outputs, not to {}",
                names.join(" and "),
                to.name()
            );
        }
    }
    let linear = matches!(format, Format::Exr | Format::Hdr);
    for (name, given) in [
        ("--tonemap", a.tonemap.is_some()),
        ("--exposure", a.exposure.is_some()),
    ] {
        if given && linear {
            refuse!(
                "{name} applies to PNG and JPEG outputs; {} stays linear",
                a.output.display()
            );
        }
    }
    Ok(())
}
