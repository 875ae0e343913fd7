//! The frame scheduler: validate the whole shot, load the world once, render frames in
//! parallel, write each frame atomically, report progress to a [`Progress`] and return a
//! [`Summary`]. The top of the library: it drives the pipeline and does the I/O.

mod job;

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

pub use job::{below_horizon_pixel, Job};

use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::io::image_file::{write_image_tagged, Display};
use crate::io::shot::Shot;
use crate::pipeline::frames::parse_frames;

/// Options from the command line.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    /// Frame range expression; `None` renders the shot's own range.
    pub frames: Option<String>,
    /// Replaces the folder part of the output patterns.
    pub out: Option<PathBuf>,
    pub skip_existing: bool,
    /// Renders frames outside the shot's range too (the camera holds its first or last key
    /// there); without it they are refused.
    pub hold: bool,
    /// Replaces the shot's filter.
    pub filter: Option<Filter>,
    /// Builds every cube face instead of only those the frames read.
    pub no_plan: bool,
    /// Renders still frames even when the shot has a shutter.
    pub no_motion_blur: bool,
}

/// What a render did.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub rendered: usize,
    pub skipped: usize,
    pub seconds: f64,
    pub megapixels_per_second: f64,
    /// Texel memory of the world as prepared for the filter (image or cube, plus pyramid).
    pub world_mib: f64,
    /// Of a prepared world: tiles read, and tiles in the faces read.
    pub tiles: Option<(usize, usize)>,
}

/// One frame written.
#[derive(Clone, Copy, Debug)]
pub struct FrameDone<'a> {
    pub frame: i64,
    /// How many frames are done, this one included, of `total`.
    pub done: usize,
    pub total: usize,
    pub path: &'a Path,
    pub seconds: f64,
}

/// Where the scheduler reports progress; the command line draws it (a bar on a terminal, a
/// line per frame otherwise). Called from the rendering threads.
pub trait Progress: Sync {
    /// Rendering starts: `frames` frames to render.
    fn start(&self, _frames: usize) {}
    fn frame_done(&self, _done: &FrameDone) {}
    /// Every frame is done.
    fn finish(&self) {}
}

/// Reports nothing.
pub struct Silent;

impl Progress for Silent {}

/// Applies `--out`: the folder part of the pattern is replaced.
fn relocate(p: PathBuf, out: &Option<PathBuf>) -> PathBuf {
    match out {
        Some(dir) => dir.join(p.file_name().unwrap_or_default()),
        None => p,
    }
}

/// A frame to render and its files.
struct Output {
    frame: i64,
    main: PathBuf,
    preview: Option<PathBuf>,
}

/// Validates, then renders. Nothing is written unless the shot, the frame range and the world
/// are all valid.
pub fn run(shot_path: &Path, opts: &RenderOptions, progress: &dyn Progress) -> Result<Summary> {
    let start = Instant::now();
    let mut shot = Shot::load(shot_path)?;
    if let Some(f) = opts.filter {
        shot.filter = f;
    }
    let frames = match &opts.frames {
        Some(s) => parse_frames(s)?,
        None => (shot.first..=shot.last).collect(),
    };
    if !opts.hold {
        if let Some(f) = frames
            .iter()
            .find(|f| !(shot.first..=shot.last).contains(*f))
        {
            return Err(Error::invalid(format!(
                "{}: frame {f} is outside the shot's frames {}-{}; give --hold to render \
                 frames outside the range (the camera holds its first or last key there)",
                shot_path.display(),
                shot.first,
                shot.last
            )));
        }
    }
    if frames.len() > 1 && !shot.output.contains("{frame") {
        return Err(Error::invalid(format!(
            "{}: several frames requested but the output pattern has no {{frame}}",
            shot_path.display()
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
    for o in &outputs {
        for p in std::iter::once(&o.main).chain(&o.preview) {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
        }
    }
    let todo: Vec<Output> = outputs
        .into_iter()
        .filter(|o| {
            !(opts.skip_existing
                && o.main.exists()
                && o.preview.as_ref().is_none_or(|p| p.exists()))
        })
        .collect();
    let skipped = frames.len() - todo.len();
    let todo_frames: Vec<i64> = todo.iter().map(|o| o.frame).collect();
    let job = Job::new(shot, &todo_frames, !opts.no_plan)?;
    job.check_horizon(&todo_frames)?;

    progress.start(todo.len());
    let render_start = Instant::now();
    let done = std::sync::atomic::AtomicUsize::new(0);
    todo.par_iter().try_for_each(|o| -> Result<()> {
        let t0 = Instant::now();
        let img = job.render_frame(o.frame, !opts.no_motion_blur)?;
        let tags = job.shot.lens.kind.tags();
        write_image_tagged(&o.main, &img, &Display::default(), &tags)?;
        if let (Some(p), Some((_, display))) = (&o.preview, &job.shot.preview) {
            write_image_tagged(p, &img, display, &tags)?;
        }
        progress.frame_done(&FrameDone {
            frame: o.frame,
            done: done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1,
            total: todo.len(),
            path: &o.main,
            seconds: t0.elapsed().as_secs_f64(),
        });
        Ok(())
    })?;
    progress.finish();
    let render_seconds = render_start.elapsed().as_secs_f64();
    let pixels = (todo.len() * job.shot.width * job.shot.height) as f64;
    Ok(Summary {
        rendered: todo.len(),
        skipped,
        seconds: start.elapsed().as_secs_f64(),
        world_mib: job.world_bytes() as f64 / (1 << 20) as f64,
        tiles: job
            .loaded
            .as_ref()
            .map(|s| (s.chunks_read, s.chunks_read + s.chunks_skipped)),
        megapixels_per_second: if render_seconds > 0.0 {
            pixels / 1e6 / render_seconds
        } else {
            0.0
        },
    })
}
