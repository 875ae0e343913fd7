//! Command-line parsing (clap) and the three commands. Arguments are parsed into plain data
//! here, validated into library types, and handed to the library; nothing here computes.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::{DVec2, Vec3};

use worldproj::convert::{render_cube_with, render_flat_with};
use worldproj::cubemap::BelowHorizon;
use worldproj::filter::{FilterOptions, Sampler};
use worldproj::geom::{mat, world_from_camera_ypr};
use worldproj::image::{check_size, Image};
use worldproj::imageio::{write_image, Display, Format, Tonemap};
use worldproj::layout::{self, CubeLayout, FaceConvention};
use worldproj::projection::{LensModel, View};
use worldproj::spec::{flat_projection, load_world, LensOptions, ProjectionKind, WorldSource};
use worldproj::world::{Filter, World};

#[derive(Parser)]
#[command(
    name = "worldproj",
    version,
    about = "World projections and shot rendering (after Greene 1986)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Convert a world projection into another projection or cube layout.
    Convert(Box<ConvertArgs>),
    /// Describe an image: detected projection and layout, size, value statistics.
    Info(InfoArgs),
    /// Render the frames of a shot file.
    Render(RenderArgs),
    /// Error figures of an image against a reference of the same size.
    Compare(CompareArgs),
    /// The speed-against-error report of every filter: writes filters.md and PNG plots.
    Report(ReportArgs),
    /// Write a world as a prepared cube: six tiled, mip-mapped EXR files that `render` reads
    /// only in part (the faces and mip levels a shot uses).
    Prepare(PrepareArgs),
}

#[derive(Args)]
struct PrepareArgs {
    /// Input world (any projection `convert` reads).
    input: PathBuf,
    /// Output base name: faces are written as NAME_px.exr ... (five for --half).
    output: PathBuf,
    /// Cube face edge [default: a cube input's own, else matched to the input].
    #[arg(long)]
    size: Option<usize>,
    /// Prepare a half-cube (sky) instead of a full cube.
    #[arg(long)]
    half: bool,
    /// Input projection [default: detected].
    #[arg(long, value_enum)]
    from: Option<ProjectionKind>,
    /// Input cube layout [default: detected].
    #[arg(long, value_enum)]
    from_layout: Option<CubeLayout>,
    /// NaN / Inf in the input.
    #[arg(long, value_enum, default_value_t = NanPolicy::Sanitise)]
    nan: NanPolicy,
}

#[derive(Args)]
struct ReportArgs {
    /// Output folder.
    #[arg(long, default_value = "report")]
    out: PathBuf,
    /// Smaller sizes, one repetition: a quick look, not the figures to quote.
    #[arg(long)]
    quick: bool,
    /// The real HDRI of the real-world case.
    #[arg(long, default_value = "assets/hdri/courtyard.exr")]
    hdri: PathBuf,
    /// Run one part only: still filters (filters.md) or motion blur (motion.md).
    #[arg(long, value_enum)]
    only: Option<worldproj::report::Section>,
}

#[derive(Args)]
struct CompareArgs {
    image: PathBuf,
    reference: PathBuf,
    /// Compare after this tone curve on both images (HDR images are otherwise dominated by
    /// their brightest pixels).
    #[arg(long, value_enum)]
    tonemap: Option<Tonemap>,
}

/// What to do with NaN and infinite values in an input image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum NanPolicy {
    /// Replace NaN by 0 and +-Inf by +-65504, with a warning that gives the count.
    Sanitise,
    /// Refuse the input.
    Refuse,
}

#[derive(Args)]
struct ConvertArgs {
    /// Input image (for six files: any one face, e.g. sky_px.exr, or sky_{face}.exr).
    input: PathBuf,
    /// Output image (for --layout six: base name, faces are written as NAME_px.EXT ...).
    output: PathBuf,
    /// Output projection.
    #[arg(long, value_enum)]
    to: ProjectionKind,
    /// Output cube layout [default: c6x1 for cube, half-hcross for half-cube].
    #[arg(long, value_enum)]
    layout: Option<CubeLayout>,
    /// Output cube face convention.
    #[arg(long, value_enum, default_value_t = FaceConvention::Natural)]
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
    #[arg(long, value_enum, default_value_t = Filter::Ewa)]
    filter: Filter,
    /// EWA: largest ratio of the footprint ellipse's axes.
    #[arg(long, default_value_t = FilterOptions::default().max_anisotropy)]
    max_anisotropy: f64,
    /// Trilinear / EWA on a non-cube input: face edge of the cube it is baked into first
    /// [default: matched to the input].
    #[arg(long)]
    bake_size: Option<usize>,
    /// View yaw in degrees (positive turns left, towards -X).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    yaw: f64,
    /// View pitch in degrees (positive looks up).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pitch: f64,
    /// View roll in degrees (positive turns the picture clockwise).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    roll: f64,
    /// Output field of view in degrees (perspective: horizontal; fisheye: across the circle).
    #[arg(long)]
    fov: Option<f64>,
    /// Output fisheye lens model.
    #[arg(long, value_enum, default_value_t = LensModel::Equidistant)]
    lens: LensModel,
    /// Output Mercator cut-off latitude in degrees [default: 85.0511, a square map].
    #[arg(long)]
    max_lat: Option<f64>,
    /// Perspective lens shift, fraction of the frame width (positive moves the frame right).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    shift_x: f64,
    /// Perspective lens shift, fraction of the frame height (positive moves the frame up).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    shift_y: f64,
    /// Omnimax dome tilt in degrees.
    #[arg(long)]
    tilt: Option<f64>,
    /// Input projection [default: detected from the image shape].
    #[arg(long, value_enum)]
    from: Option<ProjectionKind>,
    /// Input cube layout [default: detected].
    #[arg(long, value_enum)]
    from_layout: Option<CubeLayout>,
    /// Input cube face convention.
    #[arg(long, value_enum, default_value_t = FaceConvention::Natural)]
    from_faces: FaceConvention,
    /// Input field of view in degrees (fisheye / perspective inputs).
    #[arg(long)]
    from_fov: Option<f64>,
    /// Input fisheye lens model.
    #[arg(long, value_enum, default_value_t = LensModel::Equidistant)]
    from_lens: LensModel,
    /// Yaw of a flat input's view in the world, degrees (e.g. where a fisheye photo looked).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    from_yaw: f64,
    /// Pitch of a flat input's view in the world, degrees (90: a fisheye pointed at the zenith).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    from_pitch: f64,
    /// Roll of a flat input's view in the world, degrees.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    from_roll: f64,
    /// Below the horizon of a half-cube input: `error`, `extend`, or a linear colour `R,G,B`.
    #[arg(long, default_value = "error")]
    below_horizon: String,
    /// NaN / Inf in the input.
    #[arg(long, value_enum, default_value_t = NanPolicy::Sanitise)]
    nan: NanPolicy,
    /// Tone curve for PNG / JPEG output.
    #[arg(long, value_enum, default_value_t = Tonemap::Clamp)]
    tonemap: Tonemap,
    /// Exposure in stops for PNG / JPEG output.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    exposure: f32,
}

#[derive(Args)]
struct InfoArgs {
    /// Image to describe (six files: any one face).
    file: PathBuf,
}

#[derive(Args)]
pub struct RenderArgs {
    /// Shot file (RON).
    pub shot: PathBuf,
    /// Frames to render, e.g. `1-100`, `1-100:5`, `1-10,20-30` [default: the shot's range].
    #[arg(long)]
    pub frames: Option<String>,
    /// Output folder, replacing the folder part of the shot's output pattern.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Skip frames whose output files already exist.
    #[arg(long)]
    pub skip_existing: bool,
    /// Plain one-line-per-frame progress even on a terminal.
    #[arg(long)]
    pub no_progress_bar: bool,
    /// Filter for every lookup, replacing the shot's.
    #[arg(long, value_enum)]
    pub filter: Option<Filter>,
    /// Build every cube face, not only those the frames read (for checking the planner).
    #[arg(long)]
    pub no_plan: bool,
    /// Render still frames even when the shot has a shutter.
    #[arg(long)]
    pub no_motion_blur: bool,
}

pub fn run() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Convert(a) => convert(*a),
        Command::Info(a) => info(a),
        Command::Compare(a) => compare(a),
        Command::Prepare(a) => prepare(a),
        Command::Report(a) => {
            let md = worldproj::report::run(&worldproj::report::ReportOptions {
                out: a.out.clone(),
                quick: a.quick,
                hdri: a.hdri,
                only: a.only,
            })?;
            println!("{md}");
            eprintln!(
                "wrote the report under {} (filters.md, filters.png, resolution.png; motion.md, motion.png)",
                a.out.display()
            );
            Ok(())
        }
        Command::Render(a) => worldproj::render::run_cli(
            &a.shot,
            worldproj::render::RenderOptions {
                frames: a.frames,
                out: a.out,
                skip_existing: a.skip_existing,
                plain_progress: a.no_progress_bar,
                filter: a.filter,
                no_plan: a.no_plan,
                no_motion_blur: a.no_motion_blur,
            },
        )
        .map_err(Into::into),
    }
}

fn parse_below(s: &str) -> Result<BelowHorizon> {
    match s {
        "error" => Ok(BelowHorizon::Error),
        "extend" => Ok(BelowHorizon::Extend),
        _ => {
            let v: Vec<f32> = s
                .split(',')
                .map(|c| c.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .with_context(|| {
                    format!("--below-horizon {s:?}: expected error, extend or R,G,B")
                })?;
            if v.len() != 3 || v.iter().any(|c| !c.is_finite()) {
                bail!("--below-horizon {s:?}: expected three finite numbers R,G,B");
            }
            Ok(BelowHorizon::Constant(Vec3::new(v[0], v[1], v[2])))
        }
    }
}

fn nan_check(policy: NanPolicy) -> impl Fn(&Path, &mut Image) -> worldproj::error::Result<()> {
    move |path, img| {
        let s = img.stats();
        if s.non_finite() == 0 {
            return Ok(());
        }
        match policy {
            NanPolicy::Refuse => Err(worldproj::error::Error::decode(
                path,
                format!(
                    "{} NaN and {} infinite values (--nan sanitise replaces them)",
                    s.nan, s.inf
                ),
            )),
            NanPolicy::Sanitise => {
                let n = img.sanitise();
                eprintln!(
                    "warning: {}: replaced {n} non-finite values ({} NaN -> 0, {} Inf -> +-65504)",
                    path.display(),
                    s.nan,
                    s.inf
                );
                Ok(())
            }
        }
    }
}

/// The input's angular resolution as an equirect width: the width of a lat-long map with the
/// same pixels per radian at the input's centre.
fn matched_equirect_width(world: &World) -> usize {
    match world {
        World::Cube { cube, .. } => 4 * cube.size,
        World::Pyramid { mip, .. } => 4 * mip.base().size,
        World::Flat { image, .. } => image.width.max(2 * image.height),
        World::Function(_) => 2048,
    }
}

fn convert(a: ConvertArgs) -> Result<()> {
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
    Format::of_path(&a.output)?;
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: output folder does not exist", dir.display());
        }
    }
    if let Some(n) = a.size {
        layout::check_face_size(n, a.to == ProjectionKind::HalfCube)
            .with_context(|| format!("--size {n}"))?;
    }
    for (name, v) in [("--width", a.width), ("--height", a.height)] {
        if v == Some(0) {
            bail!("{name} 0: the output would have no pixels");
        }
    }
    check_size(
        "output",
        a.width.unwrap_or(1) as u64,
        a.height.unwrap_or(1) as u64,
    )
    .context("--width / --height")?;
    let world = load_world(&src, &nan_check(a.nan))?;
    let rot = mat(world_from_camera_ypr(
        a.yaw.to_radians(),
        a.pitch.to_radians(),
        a.roll.to_radians(),
    ));
    let display = Display {
        tonemap: a.tonemap,
        exposure: a.exposure,
    };
    if !(a.max_anisotropy >= 1.0 && a.max_anisotropy.is_finite()) {
        bail!(
            "--max-anisotropy {}: expected a finite number of at least 1",
            a.max_anisotropy
        );
    }
    if let Some(n) = a.bake_size {
        layout::check_face_size(n, false).with_context(|| format!("--bake-size {n}"))?;
    }
    let default_cube = (matched_equirect_width(&world) / 4).max(2) & !1;
    let sampler = Sampler::new(
        world,
        a.filter,
        FilterOptions {
            max_anisotropy: a.max_anisotropy,
            bake_size: a.bake_size,
            ..FilterOptions::default()
        },
    )?;
    let opts = LensOptions {
        model: a.lens,
        fov: a.fov,
        max_lat: a.max_lat.unwrap_or(LensOptions::default().max_lat),
        shift: DVec2::new(a.shift_x, a.shift_y),
        tilt: a.tilt.unwrap_or(LensOptions::default().tilt),
    };
    if a.to.is_cube() {
        let half = a.to == ProjectionKind::HalfCube;
        let n = a.size.unwrap_or(default_cube);
        layout::check_face_size(n, half)?;
        let out_layout = a.layout.unwrap_or(if half {
            CubeLayout::HalfHcross
        } else {
            CubeLayout::C6x1
        });
        if out_layout != CubeLayout::Six && out_layout.is_half() != half {
            bail!("--layout {out_layout:?} does not hold a {:?}", a.to);
        }
        let cube = render_cube_with(&sampler, n, half, rot)?;
        if out_layout == CubeLayout::Six {
            layout::write_six(&cube, &a.output, a.faces, |p, img| {
                write_image(p, img, &display)
            })?;
        } else {
            let img = layout::pack(&cube, out_layout, a.faces)?;
            write_image(&a.output, &img, &display)?;
        }
        return Ok(());
    }
    if a.layout.is_some() {
        bail!("--layout applies to cube outputs, not {:?}", a.to);
    }
    let natural = flat_projection(a.to, &opts, default_aspect(a.to))?.natural_aspect();
    let (w, h) = match (a.width, a.height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((w as f64 / natural).round() as usize).max(1)),
        (None, Some(h)) => (((h as f64 * natural).round() as usize).max(1), h),
        (None, None) => {
            let w = match a.to {
                ProjectionKind::Equirect | ProjectionKind::Mercator => {
                    matched_equirect_width(sampler.world())
                }
                _ => 1024,
            };
            (w, ((w as f64 / natural).round() as usize).max(1))
        }
    };
    check_size("output", w as u64, h as u64)?;
    let flat = flat_projection(a.to, &opts, w as f64 / h as f64)?;
    if matches!(a.to, ProjectionKind::Dome | ProjectionKind::Omnimax) {
        let want = flat.natural_aspect();
        let got = w as f64 / h as f64;
        if (got / want - 1.0).abs() > 0.01 {
            bail!(
                "{:?} frames are {want:.4}:1, but {w}x{h} is {got:.4}:1; give only --width or --height",
                a.to
            );
        }
    }
    let img = render_flat_with(&sampler, &View::new(flat, rot), w, h)?;
    write_image(&a.output, &img, &display)?;
    Ok(())
}

/// The frame shape a lens gets when the user gives only one side.
fn default_aspect(kind: ProjectionKind) -> f64 {
    match kind {
        ProjectionKind::Perspective => 16.0 / 9.0,
        _ => 1.0,
    }
}

fn info(a: InfoArgs) -> Result<()> {
    let path = &a.file;
    let det = worldproj::spec::detect_world(path, None, None);
    let mut images = vec![];
    let mut channels = vec![];
    let paths: Vec<PathBuf> = match det {
        Ok(d) if d.layout == Some(CubeLayout::Six) => layout::six_paths(path)
            .into_iter()
            .map(|(_, p)| p)
            .filter(|p| p.exists())
            .collect(),
        _ => vec![path.clone()],
    };
    for p in &paths {
        channels.push(worldproj::imageio::channel_names(p)?);
        images.push(worldproj::imageio::read_image(p)?);
    }
    match &det {
        Ok(d) => match d.layout {
            Some(l) => println!("projection: {:?} (layout {l:?})", d.projection),
            None => println!("projection: {:?}", d.projection),
        },
        Err(e) => println!("projection: unknown ({e})"),
    }
    for (p, (img, ch)) in paths.iter().zip(images.iter().zip(&channels)) {
        let s = img.stats();
        println!("file: {}", p.display());
        println!("  size: {}x{}", img.width, img.height);
        println!("  channels: {}", ch.join(","));
        println!("  min: {}  max: {}  mean: {:.6}", s.min, s.max, s.mean);
        println!("  nan: {}  inf: {}  negative: {}", s.nan, s.inf, s.negative);
    }
    Ok(())
}

fn compare(a: CompareArgs) -> Result<()> {
    let img = worldproj::imageio::read_image(&a.image)?;
    let reference = worldproj::imageio::read_image(&a.reference)?;
    let e = worldproj::metrics::compare(&img, &reference, a.tonemap)
        .with_context(|| format!("{} against {}", a.image.display(), a.reference.display()))?;
    println!(
        "rel_rmse: {:.6} psnr: {:.2} mean_abs: {:.6} max_abs: {:.6}",
        e.rel_rmse, e.psnr, e.mean_abs, e.max_abs
    );
    Ok(())
}

fn prepare(a: PrepareArgs) -> Result<()> {
    if a.output.extension().and_then(|e| e.to_str()) != Some("exr") {
        bail!(
            "{}: prepared worlds are EXR files (NAME.exr -> NAME_px.exr ...)",
            a.output.display()
        );
    }
    if let Some(dir) = a.output.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: output folder does not exist", dir.display());
        }
    }
    if let Some(n) = a.size {
        layout::check_face_size(n, a.half).with_context(|| format!("--size {n}"))?;
    }
    let src = WorldSource {
        projection: a.from,
        layout: a.from_layout,
        below: BelowHorizon::Extend,
        ..WorldSource::new(&a.input)
    };
    let world = load_world(&src, &nan_check(a.nan))?;
    let same_cube = match &world {
        World::Cube { cube, .. } => cube.half == a.half && a.size.is_none_or(|n| n == cube.size),
        _ => false,
    };
    let cube = match world {
        World::Cube { cube, .. } if same_cube => cube,
        other => {
            let n = a
                .size
                .unwrap_or_else(|| (matched_equirect_width(&other) / 4).max(2) & !1);
            layout::check_face_size(n, a.half)?;
            let sampler = Sampler::new(other, Filter::Ewa, FilterOptions::default())?;
            render_cube_with(&sampler, n, a.half, glam::DMat3::IDENTITY)?
        }
    };
    let mip = worldproj::mip::MipCube::build(cube);
    let written = worldproj::prepared::write_prepared(&mip, &a.output)?;
    eprintln!(
        "prepared {} faces of {}^2, {} mip levels, {:.1} MiB: {}",
        written.len(),
        mip.base().size,
        mip.levels.len(),
        mip.bytes() as f64 / (1 << 20) as f64,
        written
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}
