//! `worldproj prepare`: a world written as six tiled, mip-mapped EXR files that `render`
//! reads only in part.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::Args;

use super::{choice, nan_check, note_written};
use worldproj::filter::{render_cube_with, Filter, FilterOptions, Sampler};
use worldproj::io::layout::{self, six_paths, CubeLayout};
use worldproj::io::prepared::write_prepared;
use worldproj::io::spec::{load_world, NanPolicy, ProjectionKind, WorldSource};
use worldproj::named::Named;
use worldproj::scheduler::prepare_folders;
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
        bail!(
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
                .unwrap_or_else(|| other.native_face_edge().unwrap_or(2) & !1);
            layout::check_face_size(n, a.half)?;
            let sampler = Sampler::new(other, Filter::Ewa, FilterOptions::default())?;
            render_cube_with(&sampler, n, a.half, glam::DMat3::IDENTITY)?
        }
    };
    let mip = MipCube::build(cube);
    // As `render` does, the output's folder is made once the input has been read, so a
    // refusal leaves nothing behind.
    let written = write_prepared_into_folder(&mip, &a.output)?;
    note_written(
        &written,
        &format!(
            "{} faces of {n}x{n} pixels with {} mip levels",
            written.len(),
            mip.levels.len(),
            n = mip.base().size
        ),
        start,
    );
    Ok(())
}

/// [`write_prepared`] after making the folder the faces go into.
fn write_prepared_into_folder(mip: &MipCube, base: &std::path::Path) -> Result<Vec<PathBuf>> {
    let paths: Vec<PathBuf> = six_paths(base).into_iter().map(|(_, p)| p).collect();
    prepare_folders(paths.iter())?;
    Ok(write_prepared(mip, base)?)
}
