//! The frame scheduler: validate the whole shot, load the world once, render frames in
//! parallel, write each frame atomically, report progress to a [`Progress`] and return a
//! [`Summary`]. The top of the library: it drives the pipeline and does the I/O.

mod cache;
mod execute;
pub mod graph;
mod job;
pub mod keys;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use rayon::prelude::*;

pub use cache::{Cache, CacheKey, CACHE_FOLDER};
pub use job::{
    bake_scene_cube, below_horizon_pixel, load_objects, reads_diffuse, FarLevel, Frame,
    FrameLayers, FrameWorld, Job, KeyWorld, Level,
};

use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::io::atomic::remove_stale_temporaries;
use crate::io::image_file::{
    read_dimensions, read_exr_header, read_image, write_image_tagged, write_layered_exr, Display,
    ExrCompression, Format, Stamp, Tags,
};
use crate::io::shot::Shot;
use crate::pipeline::frames::{frame_number_error, parse_frames};
use crate::world::Image;
use execute::run_waves;
use graph::{Graph, TaskKind};

/// A request to stop a render early, made from outside it (the command line makes it on
/// SIGINT or SIGTERM): frames not yet started are not started, frames in flight are finished
/// and written, and [`run`] returns a [`Summary`] that says so. It carries a non-zero reason
/// (the command line's is the signal's number).
#[derive(Clone, Debug, Default)]
pub struct Stop(Arc<AtomicUsize>);

impl Stop {
    pub fn new() -> Stop {
        Stop::default()
    }

    /// Asks the render to stop, for `reason` (non-zero).
    pub fn request(&self, reason: usize) {
        self.0.store(reason, Ordering::SeqCst);
    }

    /// The reason given, once a stop was asked.
    pub fn requested(&self) -> Option<usize> {
        Some(self.0.load(Ordering::SeqCst)).filter(|&r| r != 0)
    }

    /// The shared cell, for a signal handler to store a reason into.
    pub fn cell(&self) -> Arc<AtomicUsize> {
        self.0.clone()
    }
}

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
    /// Replace the shot's EXR compression and half-float choice.
    pub compression: Option<ExrCompression>,
    pub half: Option<bool>,
    /// Builds every cube face instead of only those the frames read.
    pub no_plan: bool,
    /// Renders still frames even when the shot has a shutter.
    pub no_motion_blur: bool,
    /// Stops the render early when requested.
    pub stop: Stop,
    /// Makes the worlds the frames read into the cache and renders no frame.
    pub keys_only: bool,
    /// Neither reads nor writes the cache of worlds rendered from models
    /// ([`CACHE_FOLDER`] under the output folder).
    pub no_cache: bool,
    /// Validates everything a render would (shot, frames, outputs, the world loaded and
    /// checked), then stops: no folder is made, no frame computed.
    pub check_only: bool,
}

/// What a render did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Frames asked for (rendered, skipped or left by a stop).
    pub requested: usize,
    pub rendered: usize,
    pub skipped: usize,
    pub seconds: f64,
    pub megapixels_per_second: f64,
    /// Texel memory of the world as prepared for the filter (image or cube, plus pyramid);
    /// of a world that changes, the largest key world made (0 when none was: a check).
    pub world_mib: f64,
    /// When the world changes over the shot: the number of key frames it is made at.
    pub world_keys: Option<usize>,
    /// Of a prepared world: tiles read, and tiles in the faces read.
    pub tiles: Option<(usize, usize)>,
    /// The frames written, sorted.
    pub frames_done: Vec<i64>,
    /// Frames asked for and neither skipped nor written: a stop was requested (its reason).
    pub stopped: Option<(usize, usize)>,
    /// Temporaries of killed renders of these outputs that were removed first.
    pub stale_removed: usize,
    /// With `skip_existing`: frames whose existing file was not a complete frame of this
    /// shot, rendered again, and why.
    pub redone: Vec<(i64, String)>,
    /// With `skip_existing`: valid frames whose preview alone was written.
    pub previews_only: usize,
    /// The tasks run.
    pub tasks: TaskCounts,
}

/// How many tasks of each kind a render ran.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TaskCounts {
    /// Worlds made (loaded, or rendered from models).
    pub worlds_made: usize,
    /// Worlds read from the cache instead.
    pub worlds_cached: usize,
    pub diffuse_made: usize,
    pub frames: usize,
    /// Temporaries of cache entries that killed renders left, removed.
    pub stale_removed: usize,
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
    /// Besides the frames, `tasks` tasks that make what frames read (worlds, diffuse maps).
    fn start_tasks(&self, _tasks: usize) {}
    /// A task other than a frame starts: what it makes, at which key frame (a world
    /// rendered from models can take seconds).
    fn task_started(&self, _kind: TaskKind, _frame: i64) {}
    /// A task other than a frame is done: what it made, at which key frame, in how long.
    fn task_done(&self, _kind: TaskKind, _frame: i64, _seconds: f64) {}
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

/// The folder the first of `outputs` is written into (the cache lies under it).
fn output_folder(outputs: &[Output]) -> PathBuf {
    outputs
        .first()
        .and_then(|o| o.main.parent())
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .to_path_buf()
}

/// A frame to render and its files.
struct Output {
    frame: i64,
    main: PathBuf,
    preview: Option<PathBuf>,
}

/// Refuses outputs that would overwrite each other: a frame and its preview, or two frames,
/// named the same file (the same pattern for both, or `--out` flattening two folders into
/// one).
fn check_collisions(shot_path: &Path, outputs: &[Output]) -> Result<()> {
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
enum Existing {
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
fn existing(o: &Output, shot: &Shot, fingerprint: &str) -> Existing {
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

/// Validates, then renders. Nothing is written unless the shot, the frame range and the world
/// are all valid.
pub fn run(shot_path: &Path, opts: &RenderOptions, progress: &dyn Progress) -> Result<Summary> {
    run_loaded(Shot::load(shot_path)?, opts, progress)
}

/// Renders every shot of a sequence in turn, each into its folder under the sequence's
/// output (or `opts.out`, which replaces it), with `opts` otherwise; a stop ends it after the
/// frames in flight. The shots were all validated when the sequence was loaded.
pub fn run_sequence(
    seq: &crate::io::sequence::Sequence,
    opts: &RenderOptions,
    progress: &dyn Progress,
    mut each: impl FnMut(&crate::io::sequence::SequenceShot, &Summary),
) -> Result<Vec<Summary>> {
    let mut out = vec![];
    for s in &seq.shots {
        if opts.stop.requested().is_some() {
            break;
        }
        let shot_opts = RenderOptions {
            frames: s.frames_text.clone(),
            out: Some(match &opts.out {
                Some(root) => root.join(&s.shot.name),
                None => s.out.clone(),
            }),
            stop: opts.stop.clone(),
            ..opts.clone()
        };
        let summary = run_loaded(s.shot.clone(), &shot_opts, progress)?;
        each(s, &summary);
        let stopped = summary.stopped.is_some();
        out.push(summary);
        if stopped {
            break;
        }
    }
    Ok(out)
}

/// [`run`] of a shot already loaded (and perhaps changed: the report renders one shot with
/// several settings).
pub fn run_loaded(
    mut shot: Shot,
    opts: &RenderOptions,
    progress: &dyn Progress,
) -> Result<Summary> {
    let start = Instant::now();
    let shot_path = shot.path.clone();
    let shot_path = shot_path.as_path();
    if let Some(f) = opts.filter {
        shot.filter = f;
    }
    if let Some(c) = opts.compression {
        shot.exr.compression = c;
    }
    if let Some(h) = opts.half {
        shot.exr.half = h;
    }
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
                shot_path.display(),
                shot.first,
                shot.last
            )));
        }
    }
    // Held frames beyond the shot's: numbered as output files can be.
    if let Some(why) = frames.iter().find_map(|&f| frame_number_error(f)) {
        return Err(Error::invalid(format!("{}: {why}", shot_path.display())));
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
    if let Some(out) = opts.out.as_ref().filter(|d| d.exists() && !d.is_dir()) {
        return Err(Error::invalid(format!(
            "--out {}: is a file, not a folder",
            out.display()
        )));
    }
    check_collisions(shot_path, &outputs)?;
    // Temporaries that killed renders of these outputs left behind (skipped ones included);
    // a check touches nothing.
    let stale_removed = if opts.check_only {
        0
    } else {
        remove_stale_temporaries(
            &outputs
                .iter()
                .flat_map(|o| std::iter::once(o.main.clone()).chain(o.preview.clone()))
                .collect::<Vec<_>>(),
        )
    };
    // With --skip-existing, a frame is skipped only when its file is a complete frame of
    // this shot (and its preview is there); a valid frame missing its preview gets the
    // preview alone, from the frame's pixels.
    let fingerprint = keys::settings_fingerprint(&shot, !opts.no_motion_blur);
    let (mut todo, mut previews_only, mut redone) = (vec![], vec![], vec![]);
    for o in outputs {
        if !opts.skip_existing {
            todo.push(o);
            continue;
        }
        match existing(&o, &shot, &fingerprint) {
            Existing::Done => {}
            Existing::PreviewMissing(img) => previews_only.push((o, img)),
            Existing::Redo(why) => {
                redone.extend(why.map(|w| (o.frame, w)));
                todo.push(o);
            }
        }
    }
    let skipped = frames.len() - todo.len();
    let todo_frames: Vec<i64> = todo.iter().map(|o| o.frame).collect();
    // Nothing to render: the world is not loaded (unless only checking).
    let job = if todo.is_empty() && !opts.check_only {
        None
    } else {
        let job = match Job::stoppable(shot.clone(), &todo_frames, !opts.no_plan, &opts.stop) {
            // Stopped while the world was being made: nothing was written.
            Err(Error::Stopped) => {
                return Ok(Summary {
                    requested: frames.len(),
                    skipped,
                    stale_removed,
                    redone,
                    stopped: opts.stop.requested().map(|r| (r, todo.len())),
                    seconds: start.elapsed().as_secs_f64(),
                    ..Summary::default()
                })
            }
            job => job?,
        };
        job.check_horizon(&todo_frames)?;
        Some(job)
    };
    if opts.check_only {
        return Ok(Summary {
            requested: frames.len(),
            skipped,
            stale_removed,
            redone,
            seconds: start.elapsed().as_secs_f64(),
            world_mib: job.as_ref().map_or(0.0, Job::world_mib),
            world_keys: job
                .as_ref()
                .and_then(|j| j.keys.changes.then_some(j.keys.world.len())),
            ..Summary::default()
        });
    }
    // Everything is valid: the folders are made (and found writable) before any frame is
    // computed.
    prepare_folders(
        todo.iter()
            .chain(previews_only.iter().map(|(o, _)| o))
            .flat_map(|o| std::iter::once(&o.main).chain(&o.preview)),
    )?;
    if let Some((_, display)) = &shot.preview {
        for (o, img) in &previews_only {
            if let Some(p) = &o.preview {
                write_image_tagged(p, img, display, &Tags::default())?;
            }
        }
    }
    let Some(job) = job else {
        return Ok(Summary {
            requested: frames.len(),
            skipped,
            stale_removed,
            redone,
            previews_only: previews_only.len(),
            seconds: start.elapsed().as_secs_f64(),
            ..Summary::default()
        });
    };

    let graph = Graph::new(job.keys.clone(), &todo_frames);
    // Only the worlds the frames read, into the cache (a farm's stage before the frames).
    if opts.keys_only {
        let cache = (!opts.no_cache).then(|| Cache::under(&output_folder(&todo)));
        progress.start_tasks(graph.count(TaskKind::World));
        let tasks = execute::make_keys(&job, &graph, cache.as_ref(), progress, &opts.stop)?;
        progress.finish();
        let planned = graph.count(TaskKind::World);
        let made = tasks.worlds_made + tasks.worlds_cached;
        return Ok(Summary {
            requested: frames.len(),
            skipped,
            stale_removed,
            tasks,
            // Stopped before every key was made: the frames' step must not start.
            stopped: opts
                .stop
                .requested()
                .filter(|_| made < planned * if job.far_per_key() { 2 } else { 1 })
                .map(|reason| (reason, todo.len())),
            seconds: start.elapsed().as_secs_f64(),
            ..Summary::default()
        });
    }
    progress.start(todo.len());
    // A world that never changes was made by Job::new: only a changing one's keys are tasks
    // still to run.
    if job.fixed().is_none() {
        progress.start_tasks(graph.tasks.len() - todo.len());
    }
    let render_start = Instant::now();
    let done = AtomicUsize::new(0);
    let frames_done = Mutex::new(vec![]);
    let write_frame = |o: &Output, frame: Frame, seconds: f64| -> Result<()> {
        let img = &frame.image;
        let tags = Tags {
            stamp: Some(Stamp {
                shot: job.shot.name.clone(),
                frame: o.frame,
                settings: fingerprint.clone(),
            }),
            encoding: job.shot.exr,
            ..job.shot.lens.kind.tags()
        };
        match (&frame.layers, Format::of_path(&o.main)?) {
            (Some(l), Format::Exr) => {
                write_layered_exr(&o.main, img, &l.background, &l.objects, &tags)?
            }
            _ => write_image_tagged(&o.main, img, &Display::default(), &tags)?,
        }
        if let (Some(p), Some((_, display))) = (&o.preview, &job.shot.preview) {
            write_image_tagged(p, img, display, &tags)?;
        }
        frames_done
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(o.frame);
        progress.frame_done(&FrameDone {
            frame: o.frame,
            done: done.fetch_add(1, Ordering::SeqCst) + 1,
            total: todo.len(),
            path: &o.main,
            seconds,
        });
        Ok(())
    };
    let rendered = if let Some(world) = job.fixed_frame_world() {
        // The world was made once, by Job::new.
        let tasks = TaskCounts {
            worlds_made: 1,
            diffuse_made: usize::from(job.fixed().is_some_and(|f| f.diffuse.is_some())),
            ..TaskCounts::default()
        };
        todo.par_iter()
            .try_for_each(|o| -> Result<()> {
                if opts.stop.requested().is_some() {
                    return Ok(());
                }
                let t0 = Instant::now();
                let frame = job
                    .render_frame_in(o.frame, !opts.no_motion_blur, &world)
                    .map_err(|e| e.context(format!("frame {}", o.frame)))?;
                write_frame(o, frame, t0.elapsed().as_secs_f64())
            })
            .map(|()| (tasks, job.world_bytes()))
    } else {
        let cache = (!opts.no_cache).then(|| Cache::under(&output_folder(&todo)));
        run_waves(
            &job,
            &graph,
            &todo,
            opts,
            cache.as_ref(),
            progress,
            &write_frame,
        )
    };
    // A failure after frames were written says which, so the user knows what is there.
    let (mut tasks, world_bytes) = rendered.map_err(|e| {
        let mut written = frames_done
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        written.sort_unstable();
        let done = match written.as_slice() {
            [] => "no frame was written".to_string(),
            f => format!(
                "frames {} are written (--skip-existing keeps them)",
                crate::pipeline::frames::format_frames(f)
            ),
        };
        e.context(format!(
            "{}: shot {:?} stopped, {done}",
            shot_path.display(),
            job.shot.name
        ))
    })?;
    progress.finish();
    let render_seconds = render_start.elapsed().as_secs_f64();
    let mut frames_done = frames_done.into_inner().unwrap_or_else(|e| e.into_inner());
    frames_done.sort_unstable();
    let rendered = frames_done.len();
    let stopped = opts
        .stop
        .requested()
        .filter(|_| rendered < todo.len())
        .map(|reason| (reason, todo.len() - rendered));
    let pixels = (rendered * job.shot.width * job.shot.height) as f64;
    tasks.frames = rendered;
    Ok(Summary {
        tasks,
        requested: frames.len(),
        rendered,
        frames_done,
        stopped,
        stale_removed,
        redone,
        previews_only: previews_only.len(),
        skipped,
        seconds: start.elapsed().as_secs_f64(),
        world_mib: world_bytes as f64 / (1 << 20) as f64,
        world_keys: job.keys.changes.then_some(job.keys.world.len()),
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
