//! `worldproj bake`: a shot's Scene world rendered from its models into a cube, written in
//! any full-cube layout.

use std::path::PathBuf;

use std::time::Instant;

use anyhow::Result;
use clap::Args;

use super::{choice, note_written};
use worldproj::error::Error;
use worldproj::filter::FilterOptions;
use worldproj::io::image_file::{encode_image_tagged, write_image_tagged, Display, Format};
use worldproj::io::layout::{self, CubeLayout, FaceConvention};
use worldproj::io::shot::{Shot, WorldSpec};
use worldproj::named::Named;
use worldproj::projection::ProjectionKind;
use worldproj::scheduler::bake_scene_cube;

#[derive(Args)]
pub struct BakeArgs {
    /// A shot file whose world is a `Scene(...)`.
    shot: PathBuf,
    /// Output image (for --layout six: base name, faces are written as NAME_px.EXT ...).
    output: PathBuf,
    /// Output cube layout (a full cube's).
    #[arg(long, value_parser = choice::<CubeLayout>(), default_value = CubeLayout::C6x1.name())]
    layout: CubeLayout,
    /// Output cube face convention.
    #[arg(long, value_parser = choice::<FaceConvention>(), default_value = FaceConvention::Natural.name())]
    faces: FaceConvention,
    /// The frame whose scene is baked [default: the shot's first].
    #[arg(long)]
    frame: Option<i64>,
}

pub fn run(a: BakeArgs) -> Result<()> {
    let start = Instant::now();
    // Both refusals are bad input (exit 2): baking again cannot help.
    if a.layout != CubeLayout::Six && a.layout.is_half() {
        return Err(Error::invalid(format!(
            "--layout {} holds a half-cube; a scene is baked into a full cube",
            a.layout.name()
        ))
        .into());
    }
    let shot = Shot::load(&a.shot)?;
    let WorldSpec::Scene(scene) = &shot.world else {
        return Err(Error::invalid(format!(
            "{}: its world is {}, not a Scene(...) rendered from models: nothing to bake \
             (worldproj convert turns a file world into a cube)",
            a.shot.display(),
            describe(&shot.world)
        ))
        .into());
    };
    let frame = a.frame.unwrap_or(shot.first);
    let cube = bake_scene_cube(&shot, scene, &FilterOptions::default(), frame as f64)?;
    let display = Display::default();
    let tags = ProjectionKind::Cube.tags();
    let n = cube.size;
    if a.layout == CubeLayout::Six {
        let written = layout::write_six(&cube, &a.output, a.faces, |to, dest, img| {
            let format = Format::of_path(dest)?;
            encode_image_tagged(to, dest, format, img, &display, &tags)
        })?;
        let what = format!("{} faces of {n}x{n} pixels, frame {frame}", written.len());
        note_written(&written, &what, start);
    } else {
        let img = layout::pack(&cube, a.layout, a.faces)?;
        write_image_tagged(&a.output, &img, &display, &tags)?;
        let what = format!(
            "a cube of {n}x{n} faces in {} ({}x{} pixels), frame {frame}",
            a.layout.name(),
            img.width,
            img.height
        );
        note_written(std::slice::from_ref(&a.output), &what, start);
    }
    Ok(())
}

/// A shot's world in the words of its file, for the refusal above.
fn describe(world: &WorldSpec) -> String {
    match world {
        WorldSpec::File(src) => format!("File(path: {:?})", src.path.display().to_string()),
        WorldSpec::Sequence(src) => format!(
            "a world sequence File(path: {:?})",
            src.path.display().to_string()
        ),
        WorldSpec::Sky(_) => "Sky(...), the procedural sky".to_string(),
        WorldSpec::Scene(_) => "Scene(...)".to_string(),
    }
}
