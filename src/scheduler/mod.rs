//! The frame scheduler: validate the whole shot, load the world once, render frames in
//! parallel, write each frame atomically, report progress to a [`Progress`] and return a
//! [`Summary`]. The top of the library: it drives the pipeline and does the I/O.

mod cache;
mod execute;
pub mod graph;
mod job;
pub mod keys;
mod outputs;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

pub use cache::{Cache, CacheKey, CACHE_FOLDER};
pub use job::{
    bake_scene_cube, below_horizon_pixel, load_objects, reads_diffuse, FarLevel, Frame,
    FrameLayers, FrameWorld, Job, KeyWorld, Level,
};

use crate::error::{Error, Result};
use crate::filter::Filter;
use crate::io::atomic::remove_stale_temporaries;
use crate::io::exr_layers::write_layered_exr;
use crate::io::image_file::{write_image_tagged, Display, ExrCompression, Format, Stamp, Tags};
use crate::io::shot::Shot;
use execute::run_waves;
use graph::{Graph, TaskKind};
pub use outputs::prepare_folders;
use outputs::{output_folder, requested, sort_existing, Output};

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
    if let Some(f) = opts.filter {
        shot.filter = f;
    }
    if let Some(c) = opts.compression {
        shot.exr.compression = c;
    }
    if let Some(h) = opts.half {
        shot.exr.half = h;
    }
    let (frames, outputs) = requested(&shot, opts)?;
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
    let (todo, previews_only, redone) = sort_existing(outputs, &shot, opts, &fingerprint);
    let todo_frames: Vec<i64> = todo.iter().map(|o| o.frame).collect();
    let base = Summary {
        requested: frames.len(),
        skipped: frames.len() - todo.len(),
        stale_removed,
        redone,
        previews_only: previews_only.len(),
        ..Summary::default()
    };
    let seconds = || start.elapsed().as_secs_f64();
    // Nothing to render: the world is not loaded (unless only checking).
    let job = if todo.is_empty() && !opts.check_only {
        None
    } else {
        let job = match Job::stoppable(shot.clone(), &todo_frames, !opts.no_plan, &opts.stop) {
            // Stopped while the world was being made: nothing was written.
            Err(Error::Stopped) => {
                return Ok(Summary {
                    stopped: opts.stop.requested().map(|r| (r, todo.len())),
                    seconds: seconds(),
                    previews_only: 0,
                    ..base
                })
            }
            job => job?,
        };
        job.check_horizon(&todo_frames)?;
        Some(job)
    };
    if opts.check_only {
        return Ok(Summary {
            seconds: seconds(),
            world_mib: job.as_ref().map_or(0.0, Job::world_mib),
            world_keys: job
                .as_ref()
                .and_then(|j| j.keys.changes.then_some(j.keys.world.len())),
            previews_only: 0,
            ..base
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
            seconds: seconds(),
            ..base
        });
    };
    let graph = Graph::new(job.keys.clone(), &todo_frames);
    let cache = (!opts.no_cache).then(|| Cache::under(&output_folder(&todo)));
    if opts.keys_only {
        // What the worlds' stage says: the keys made, nothing of the frames'.
        let keys = make_keys_only(&job, &graph, cache.as_ref(), todo.len(), opts, progress)?;
        return Ok(Summary {
            seconds: seconds(),
            redone: vec![],
            previews_only: 0,
            ..keys.after(base)
        });
    }
    let frames = Frames {
        job: &job,
        todo: &todo,
        fingerprint: &fingerprint,
        progress,
        done: AtomicUsize::new(0),
        written: Mutex::new(vec![]),
    };
    let summary = frames.render(&graph, cache.as_ref(), opts)?;
    Ok(Summary {
        seconds: seconds(),
        ..summary.after(base)
    })
}

impl Summary {
    /// What a run of tasks did (`self`), after what the run found before (`base`: frames
    /// requested, skipped, temporaries removed, frames redone, previews written alone).
    fn after(self, base: Summary) -> Summary {
        Summary {
            requested: base.requested,
            skipped: base.skipped,
            stale_removed: base.stale_removed,
            redone: base.redone,
            previews_only: base.previews_only,
            ..self
        }
    }
}

/// `--keys-only`: only the worlds the frames read, into the cache (a farm's stage before
/// the frames).
fn make_keys_only(
    job: &Job,
    graph: &Graph,
    cache: Option<&Cache>,
    frames: usize,
    opts: &RenderOptions,
    progress: &dyn Progress,
) -> Result<Summary> {
    progress.start_tasks(graph.count(TaskKind::World));
    let tasks = execute::make_keys(job, graph, cache, progress, &opts.stop)?;
    progress.finish();
    let planned = graph.count(TaskKind::World);
    let made = tasks.worlds_made + tasks.worlds_cached;
    Ok(Summary {
        tasks,
        // Stopped before every key was made: the frames' step must not start.
        stopped: opts
            .stop
            .requested()
            .filter(|_| made < planned * if job.far_per_key() { 2 } else { 1 })
            .map(|reason| (reason, frames)),
        ..Summary::default()
    })
}

/// The frames of one run: what they are rendered from, where they go, and which are
/// written so far.
struct Frames<'a> {
    job: &'a Job,
    todo: &'a [Output],
    fingerprint: &'a str,
    progress: &'a dyn Progress,
    done: AtomicUsize,
    written: Mutex<Vec<i64>>,
}

impl Frames<'_> {
    /// Runs the graph's tasks for every frame to do, each frame written as it is made; a
    /// failure after frames were written says which, so the user knows what is there.
    fn render(self, graph: &Graph, cache: Option<&Cache>, opts: &RenderOptions) -> Result<Summary> {
        let (job, todo) = (self.job, self.todo);
        self.progress.start(todo.len());
        // A world that never changes was made by Job::new: only a changing one's keys are
        // tasks still to run.
        if job.fixed().is_none() {
            self.progress.start_tasks(graph.tasks.len() - todo.len());
        }
        let render_start = Instant::now();
        let write = |o: &Output, frame: Frame, seconds: f64| self.write(o, frame, seconds);
        let rendered = run_waves(job, graph, todo, opts, cache, self.progress, &write);
        let (mut tasks, world_bytes) = rendered.map_err(|e| {
            let written = self.written();
            let done = match written.as_slice() {
                [] => "no frame was written".to_string(),
                f => format!(
                    "frames {} are written (--skip-existing keeps them)",
                    crate::pipeline::frames::format_frames(f)
                ),
            };
            e.context(format!(
                "{}: shot {:?} stopped, {done}",
                job.shot.path.display(),
                job.shot.name
            ))
        })?;
        self.progress.finish();
        let render_seconds = render_start.elapsed().as_secs_f64();
        let frames_done = self.written();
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
            rendered,
            frames_done,
            stopped,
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
            ..Summary::default()
        })
    }

    /// The frames written so far, in order.
    fn written(&self) -> Vec<i64> {
        let mut written = self
            .written
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone();
        written.sort_unstable();
        written
    }

    /// Writes one rendered frame (tagged with the shot's stamp) and its preview.
    fn write(&self, o: &Output, frame: Frame, seconds: f64) -> Result<()> {
        let job = self.job;
        let img = &frame.image;
        let tags = Tags {
            stamp: Some(Stamp {
                shot: job.shot.name.clone(),
                frame: o.frame,
                settings: self.fingerprint.to_string(),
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
        self.written
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(o.frame);
        self.progress.frame_done(&FrameDone {
            frame: o.frame,
            done: self.done.fetch_add(1, Ordering::SeqCst) + 1,
            total: self.todo.len(),
            path: &o.main,
            seconds,
        });
        Ok(())
    }
}
