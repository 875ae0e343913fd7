//! A shot's output files: the frames requested and where each is written, collisions
//! refused, the folders made and found writable, and what `--skip-existing` finds there.

use std::path::{Path, PathBuf};

use super::RenderOptions;
use crate::error::{Error, Result};
use crate::io::image_file::{read_dimensions, read_exr_header, read_image, Format};
use crate::io::shot::Shot;
use crate::pipeline::frames::{frame_number_error, parse_frames};
use crate::world::Image;

/// Applies `--out`: the folder part of the pattern is replaced.
pub(super) fn relocate(p: PathBuf, out: &Option<PathBuf>) -> PathBuf {
    match out {
        Some(dir) => dir.join(p.file_name().unwrap_or_default()),
        None => p,
    }
}

/// The folder the first of `outputs` is written into (the cache lies under it).
pub(super) fn output_folder(outputs: &[Output]) -> PathBuf {
    outputs
        .first()
        .and_then(|o| o.main.parent())
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

/// A frame to render and its files.
pub(super) struct Output {
    pub(super) frame: i64,
    pub(super) main: PathBuf,
    pub(super) preview: Option<PathBuf>,
}

/// Refuses outputs that would overwrite each other: a frame and its preview, or two frames,
/// named the same file (the same pattern for both, or `--out` flattening two folders into
/// one).
pub(super) fn check_collisions(shot_path: &Path, outputs: &[Output]) -> Result<()> {
    let mut seen: std::collections::HashMap<&Path, String> = Default::default();
    for o in outputs {
        let files =
            std::iter::once((&o.main, "frame")).chain(o.preview.iter().map(|p| (p, "preview")));
        for (path, what) in files {
            let this = format!("frame {}'s {what}", o.frame);
            if let Some(before) = seen.insert(path, this.clone()) {
                return Err(Error::invalid(format!(
                    "{}: {before} and {this} are both {}: give the frames and the previews \
                     different names (or folders that --out does not merge)",
                    shot_path.display(),
                    path.display()
                )));
            }
        }
    }
    Ok(())
}

/// Makes the folders `paths` are written into, and checks that each takes a file (a
/// read-only folder is found before the first frame is computed, not after). `prepare`
/// makes its output's folder with it too.
pub fn prepare_folders<'a>(paths: impl Iterator<Item = &'a PathBuf>) -> Result<()> {
    let folders: std::collections::BTreeSet<&Path> = paths
        .map(|p| {
            p.parent()
                .filter(|d| !d.as_os_str().is_empty())
                .unwrap_or(Path::new("."))
        })
        .collect();
    for dir in folders {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let probe = dir.join(format!(".worldproj-write-check-{}", std::process::id()));
        std::fs::write(&probe, b"").map_err(|e| {
            Error::io(
                dir,
                std::io::Error::new(e.kind(), format!("output folder is not writable ({e})")),
            )
        })?;
        let _ = std::fs::remove_file(&probe);
    }
    Ok(())
}

/// What `--skip-existing` finds at a frame's outputs.
pub(super) enum Existing {
    /// A complete frame of this shot, and its preview: nothing to do.
    Done,
    /// A complete frame of this shot whose preview is missing or unreadable: its pixels.
    PreviewMissing(Image),
    /// Nothing (`None`), or a file that is not a complete frame of this shot (why).
    Redo(Option<String>),
}

/// Checks `o`'s files for `--skip-existing`: an EXR frame must carry this shot's stamp
/// (name, frame, settings fingerprint) and RGB channels, and any frame must decode whole at
/// the shot's size; a preview must be an image of that size.
pub(super) fn existing(o: &Output, shot: &Shot, fingerprint: &str) -> Existing {
    if !o.main.exists() {
        return Existing::Redo(None);
    }
    let check = || -> std::result::Result<Image, String> {
        let shown = o.main.display();
        if Format::of_path(&o.main).ok() == Some(Format::Exr) {
            let h = read_exr_header(&o.main).map_err(|e| e.to_string())?;
            match &h.stamp {
                None => return Err(format!("{shown} has no worldproj:shot stamp")),
                Some(st) if st.shot != shot.name => {
                    return Err(format!("{shown} is a frame of shot {:?}", st.shot))
                }
                Some(st) if st.frame != o.frame => {
                    return Err(format!("{shown} is frame {}", st.frame))
                }
                Some(st) if st.settings != fingerprint => {
                    return Err(format!("{shown} was rendered with other settings"))
                }
                Some(_) => {}
            }
            if !["R", "G", "B"]
                .iter()
                .all(|c| h.channels.iter().any(|(n, _)| n == c))
            {
                return Err(format!("{shown} lacks an R, G or B channel"));
            }
        }
        let img = read_image(&o.main).map_err(|e| e.to_string())?;
        if (img.width, img.height) != (shot.width, shot.height) {
            return Err(format!(
                "{shown} is {}x{}, not the shot's {}x{}",
                img.width, img.height, shot.width, shot.height
            ));
        }
        Ok(img)
    };
    match check() {
        Err(why) => Existing::Redo(Some(why)),
        Ok(img) => match &o.preview {
            Some(p) if read_dimensions(p).ok() != Some((shot.width, shot.height)) => {
                Existing::PreviewMissing(img)
            }
            _ => Existing::Done,
        },
    }
}

/// The frames `opts` asks of `shot` and their outputs (with `--out` applied), refused
/// before anything is read when they are not the shot's (without `--hold`), cannot be
/// numbered, or would overwrite each other.
pub(super) fn requested(shot: &Shot, opts: &RenderOptions) -> Result<(Vec<i64>, Vec<Output>)> {
    let frames = match &opts.frames {
        Some(s) => parse_frames(s)?,
        None => (shot.first..=shot.last).collect(),
    };
    if opts.keys_only && opts.no_cache {
        return Err(Error::invalid(
            "--keys-only makes the key worlds into the cache and --no-cache keeps no cache: \
             together they would make every world and keep none (give one of them)",
        ));
    }
    if !opts.hold {
        if let Some(f) = frames
            .iter()
            .find(|f| !(shot.first..=shot.last).contains(*f))
        {
            return Err(Error::invalid(format!(
                "{}: frame {f} is outside the shot's frames {}-{}; give --hold to render \
                 frames outside the range (the camera holds its first or last key there)",
                shot.path.display(),
                shot.first,
                shot.last
            )));
        }
    }
    // Held frames beyond the shot's: numbered as output files can be.
    if let Some(why) = frames.iter().find_map(|&f| frame_number_error(f)) {
        return Err(Error::invalid(format!("{}: {why}", shot.path.display())));
    }
    if frames.len() > 1 && !shot.output.contains("{frame") {
        return Err(Error::invalid(format!(
            "{}: several frames requested but the output pattern has no {{frame}}",
            shot.path.display()
        )));
    }
    let outputs: Vec<Output> = frames
        .iter()
        .map(|&frame| Output {
            frame,
            main: relocate(shot.frame_path(&shot.output, frame), &opts.out),
            preview: shot
                .preview
                .as_ref()
                .map(|(p, _)| relocate(shot.frame_path(p, frame), &opts.out)),
        })
        .collect();
    if let Some(out) = opts.out.as_ref().filter(|d| d.exists() && !d.is_dir()) {
        return Err(Error::invalid(format!(
            "--out {}: is a file, not a folder",
            out.display()
        )));
    }
    check_collisions(&shot.path, &outputs)?;
    Ok((frames, outputs))
}

/// Frames still to render, frames whose preview alone is missing (with their pixels), and
/// why frames found at their outputs are rendered again: with `--skip-existing`, a frame is
/// skipped only when its file is a complete frame of this shot (and its preview is there).
#[allow(clippy::type_complexity)]
pub(super) fn sort_existing(
    outputs: Vec<Output>,
    shot: &Shot,
    opts: &RenderOptions,
    fingerprint: &str,
) -> (Vec<Output>, Vec<(Output, Image)>, Vec<(i64, String)>) {
    let (mut todo, mut previews_only, mut redone) = (vec![], vec![], vec![]);
    for o in outputs {
        if !opts.skip_existing {
            todo.push(o);
            continue;
        }
        match existing(&o, shot, fingerprint) {
            Existing::Done => {}
            Existing::PreviewMissing(img) => previews_only.push((o, img)),
            Existing::Redo(why) => {
                redone.extend(why.map(|w| (o.frame, w)));
                todo.push(o);
            }
        }
    }
    (todo, previews_only, redone)
}
