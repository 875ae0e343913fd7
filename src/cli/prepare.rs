//! `worldproj prepare`: a world written as six tiled, mip-mapped EXR files that `render`
//! reads only in part.
//!
//! A prepared cube is large (a face edge of 6000 holds 2.4 GiB of texels before its mip
//! levels), so the memory the command will need is estimated from the sizes alone (the
//! input's header, the face edge) and checked against what is available ([`super::memory`])
//! before the input is decoded or anything is allocated ([`estimate`]).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use glam::{Vec3, Vec4};

use super::memory::{check_fits, format_bytes};
use super::{choice, nan_check, note_written};
use worldproj::filter::texels::BORDER;
use worldproj::filter::{render_cube_with, Filter, FilterOptions, Sampler, MAX_DEFAULT_BAKE_EDGE};
use worldproj::io::image_file::read_dimensions;
use worldproj::io::layout::{self, six_paths, CubeLayout};
use worldproj::io::prepared::{prepared_face, write_prepared};
use worldproj::io::spec::{detect_world, load_world, NanPolicy, WorldSource};
use worldproj::math::geom::CubeFace;
use worldproj::named::Named;
use worldproj::projection::ProjectionKind;
use worldproj::scheduler::prepare_folders;
use worldproj::world::bake::SPLAT_SUM_BYTES;
use worldproj::world::cubemap::face_dims;
use worldproj::world::mip::level_sizes;
use worldproj::world::{BelowHorizon, MipCube, World};

#[derive(Args)]
pub struct PrepareArgs {
    /// Input world (any projection `convert` reads).
    input: PathBuf,
    /// Output base name: faces are written as NAME_px.exr ... (five for --half). Its folder
    /// is made if it does not exist.
    output: PathBuf,
    /// Cube face edge [default: a cube input's own, else matched to the input].
    #[arg(long)]
    size: Option<usize>,
    /// Prepare a half-cube (sky) instead of a full cube.
    #[arg(long)]
    half: bool,
    /// Input projection [default: detected].
    #[arg(long, value_parser = choice::<ProjectionKind>())]
    from: Option<ProjectionKind>,
    /// Input cube layout [default: detected].
    #[arg(long, value_parser = choice::<CubeLayout>())]
    from_layout: Option<CubeLayout>,
    /// NaN / Inf in the input.
    #[arg(long, value_parser = choice::<NanPolicy>(), default_value = NanPolicy::Sanitise.name())]
    nan: NanPolicy,
}

pub fn run(a: PrepareArgs) -> Result<()> {
    let start = Instant::now();
    if a.output.extension().and_then(|e| e.to_str()) != Some("exr") {
        refuse!(
            "{}: prepared worlds are EXR files (NAME.exr -> NAME_px.exr ...)",
            a.output.display()
        );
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
    // From the header alone: what the input is, the cube made of it, what that needs.
    let input = Input::of(&src)?;
    let same_cube = matches!(input, Input::Cube { edge, half, .. }
        if half == a.half && a.size.is_none_or(|n| n == edge));
    let n = if same_cube {
        input.face_edge()
    } else {
        a.size.unwrap_or(input.face_edge() & !1)
    };
    layout::check_face_size(n, a.half)?;
    let need = estimate(&input, n, a.half, same_cube);
    check_fits(
        &format!("{}: a prepared cube with faces", a.output.display()),
        n as u64,
        n as u64,
        need,
    )?;

    let world = load_world(&src, &nan_check(a.nan))?;
    // As `render` does: the output's folder is made, and found writable, once the input is
    // read and the work is known to fit (a refusal leaves nothing behind), and before the
    // work (a read-only folder is found in seconds, not after the cube is made).
    let faces: Vec<PathBuf> = six_paths(&a.output).into_iter().map(|(_, p)| p).collect();
    prepare_folders(faces.iter())?;
    let cube = match world {
        World::Cube { cube, .. } if same_cube => cube,
        other => {
            let sampler = Sampler::new(other, Filter::Ewa, FilterOptions::default())?;
            render_cube_with(&sampler, n, a.half, glam::DMat3::IDENTITY)?
        }
    };
    let mip = MipCube::build(cube);
    let written = write_prepared(&mip, &a.output)?;
    note_written(
        &written,
        &format!(
            "{} faces of {n}x{n} pixels with {} mip levels (memory estimated at {})",
            written.len(),
            mip.levels.len(),
            format_bytes(need)
        ),
        start,
    );
    Ok(())
}

/// The input world as its header describes it: enough to know what reading it and
/// resampling it will allocate.
#[derive(Clone, Copy, Debug)]
enum Input {
    /// A flat image (lat-long, fisheye, ...) of `width x height`.
    Flat {
        width: usize,
        height: usize,
        equirect: bool,
    },
    /// A cube of face edge `edge`, in one image of `packed` pixels (`None`: six files).
    Cube {
        edge: usize,
        half: bool,
        packed: Option<usize>,
    },
    /// A prepared cube (a pyramid in six tiled files), read whole.
    Prepared { edge: usize, half: bool },
}

impl Input {
    /// Reads the input's header (or its first face's), as `load_world` will read it.
    fn of(src: &WorldSource) -> Result<Input> {
        let det = detect_world(&src.path, src.projection, src.layout)?;
        if det.layout == Some(CubeLayout::Six) {
            let (w, h) = read_dimensions(&six_paths(&src.path)[0].1)?;
            let half = h * 2 == w;
            return Ok(match prepared_face(&src.path) {
                Some(_) => Input::Prepared { edge: w, half },
                None => Input::Cube {
                    edge: w,
                    half,
                    packed: None,
                },
            });
        }
        let (w, h) = read_dimensions(&src.path)?;
        if let Some(l) = det.layout {
            let edge = l.face_size(w, h).with_context(|| {
                format!("{}: a {w}x{h} image does not fit {l:?}", src.path.display())
            })?;
            return Ok(Input::Cube {
                edge,
                half: l.is_half(),
                packed: Some(w * h),
            });
        }
        Ok(Input::Flat {
            width: w,
            height: h,
            equirect: det.projection == ProjectionKind::Equirect,
        })
    }

    /// The face edge of the world's own resolution, as [`World::native_face_edge`] gives it
    /// once loaded: a quarter of a lat-long width (`max(w, 2 h)` for other flat images), or a
    /// cube's own.
    fn face_edge(&self) -> usize {
        match *self {
            Input::Flat { width, height, .. } => (width.max(2 * height) / 4).max(2),
            Input::Cube { edge, .. } | Input::Prepared { edge, .. } => edge,
        }
    }
}

/// Bytes of a pixel of [`worldproj::world::Image`] (RGB f32), and of a texel of the sampler's
/// padded pyramid ((r, g, b, 1) f32, `filter::texels`).
const PIXEL: u64 = std::mem::size_of::<Vec3>() as u64;
const TEXEL: u64 = std::mem::size_of::<Vec4>() as u64;

/// What the program holds besides the images (its code, thread stacks, small buffers), as
/// measured on an empty run.
const BASE: u64 = 32 << 20;

/// Texels of a cube (or half-cube) of face edge `n`, over its faces; padded: with a border of
/// [`BORDER`] texels around every face, as the sampler stores them.
fn cube_texels(n: usize, half: bool, padded: bool) -> u64 {
    let pad = if padded { 2 * BORDER } else { 0 };
    CubeFace::ALL
        .iter()
        .map(|&f| face_dims(n, half, f))
        .filter(|&(w, _)| w > 0)
        .map(|(w, h)| ((w + pad) * (h + pad)) as u64)
        .sum()
}

/// Texels of every mip level of a cube of face edge `n`.
fn pyramid_texels(n: usize, half: bool, padded: bool) -> u64 {
    level_sizes(n)
        .into_iter()
        .map(|k| cube_texels(k, half, padded))
        .sum()
}

/// The most memory `prepare` will hold at once, in bytes, for `input` made into a cube of
/// face edge `n` (`same`: the input is that cube already, and is not resampled).
///
/// The work runs in steps, each freeing what the next does not read, so the peak is the
/// largest step:
///
/// 1. reading the input: its pixels, and as much again while they are decoded (the decoder's
///    own buffers; a packed cube is cut into faces);
/// 2. the sampler (unless `same`): the input, its mip pyramid (a flat input baked first, at
///    twice its face edge up to [`MAX_DEFAULT_BAKE_EDGE`]; a lat-long one's coarse levels
///    splatted through at most [`SPLAT_SUM_BYTES`] of sums, or one set of them where a set
///    is larger) and the pyramid padded;
/// 3. rendering the cube of edge `n`, beside the padded pyramid;
/// 4. its mip levels, beside it;
/// 5. writing one face at a time: the pyramid, and that face's levels copied into the
///    planes OpenEXR writes.
fn estimate(input: &Input, n: usize, half: bool, same: bool) -> u64 {
    let (resident, decoding) = match *input {
        Input::Flat { width, height, .. } => {
            let b = (width * height) as u64 * PIXEL;
            (b, b)
        }
        Input::Cube {
            edge,
            half: in_half,
            packed,
        } => {
            let cube = cube_texels(edge, in_half, false) * PIXEL;
            let image = packed.map_or(edge * edge, |p| p) as u64 * PIXEL;
            (cube, image)
        }
        Input::Prepared {
            edge,
            half: in_half,
        } => (pyramid_texels(edge, in_half, false) * PIXEL, 0),
    };
    let read = resident + decoding;
    let (sampler, padded) = if same {
        (0, 0)
    } else {
        // The sampler's pyramid: a flat input baked into a whole cube, a cube's own.
        let (edge, in_half) = match *input {
            Input::Flat { .. } => ((2 * input.face_edge()).min(MAX_DEFAULT_BAKE_EDGE), false),
            Input::Cube { edge, half, .. } | Input::Prepared { edge, half } => (edge, half),
        };
        let mip = pyramid_texels(edge, in_half, false) * PIXEL;
        let padded = pyramid_texels(edge, in_half, true) * TEXEL;
        let splat = match *input {
            Input::Flat {
                width,
                equirect: true,
                ..
            } => splat_sum_bytes(width, edge),
            _ => 0,
        };
        // A cube input moves into its pyramid; a flat one stays until the pyramid is made.
        let source = match input {
            Input::Flat { .. } => resident,
            _ => 0,
        };
        (source + mip + splat + padded, padded)
    };
    let cube = cube_texels(n, half, false) * PIXEL;
    let render = padded + cube;
    let levels = pyramid_texels(n, half, false) * PIXEL;
    let one_face: u64 = level_sizes(n)
        .into_iter()
        .map(|k| (k * k) as u64 * PIXEL)
        .sum();
    let write = levels + one_face;
    BASE + [read, sampler, render, levels, write]
        .into_iter()
        .max()
        .unwrap_or(0)
}

/// The sums a lat-long image `width` pixels wide is splatted through when its pyramid of edge
/// `edge` is made (`world::bake::splat`): per texel of the first level whose texels span two
/// source pixels at a face's centre, one (r, g, b, weight) set per band of rows, up to four
/// bands within [`SPLAT_SUM_BYTES`] (one where a set alone is larger).
fn splat_sum_bytes(width: usize, edge: usize) -> u64 {
    let pixel = std::f64::consts::TAU / width as f64;
    let Some(m) = level_sizes(edge)
        .into_iter()
        .find(|&m| 2.0 / m as f64 >= 2.0 * pixel)
    else {
        return 0;
    };
    let set = 6 * (m * m) as u64 * TEXEL;
    let bands = (SPLAT_SUM_BYTES as u64 / set.max(1)).clamp(1, 4);
    bands * set
}
