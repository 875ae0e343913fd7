//! The frame scheduler: validate the whole shot, load the world once, render frames in
//! parallel, write each frame atomically, report progress and a summary.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use glam::DMat3;
use rayon::prelude::*;

use crate::camera::CameraPath;
use crate::convert::render_flat_with;
use crate::cubemap::BelowHorizon;
use crate::error::{Error, Result};
use crate::filter::{Filter, FilterOptions, Sampler};
use crate::frames::parse_frames;
use crate::image::Image;
use crate::imageio::{write_image, Display};
use crate::motion::{render_motion, MotionOptions};
use crate::plan::{faces_read_strided, tiles_read, Probe};
use crate::prepared::ReadStats;
use crate::projection::View;
use crate::shot::{Shot, WorldSpec};
use crate::spec::{flat_projection, load_world_part, LensOptions, Part};
use crate::world::World;

/// Options from the command line.
#[derive(Clone, Debug, Default)]
pub struct RenderOptions {
    /// Frame range expression; `None` renders the shot's own range.
    pub frames: Option<String>,
    /// Replaces the folder part of the output patterns.
    pub out: Option<PathBuf>,
    pub skip_existing: bool,
    /// One line per frame even on a terminal.
    pub plain_progress: bool,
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

/// A shot ready to render: validated, world loaded, camera path built.
pub struct Job {
    pub shot: Shot,
    /// What was read of a prepared world (chunks = tiles of one level).
    pub loaded: Option<ReadStats>,
    /// The world, prepared once for the shot's filter (a mip pyramid for EWA).
    pub sampler: Sampler,
    pub path: CameraPath,
}

impl Job {
    /// Loads the world of a validated shot and prepares it for the shot's filter. Unless
    /// `plan` is false, only the cube faces that `frames` can read are baked and mip-mapped.
    pub fn new(shot: Shot, frames: &[i64], plan: bool) -> Result<Job> {
        let path = CameraPath::new(shot.keys.clone(), shot.rotation);
        let defaults = FilterOptions::default();
        let opts0 = FilterOptions {
            max_swept_anisotropy: shot
                .swept_anisotropy
                .unwrap_or(defaults.max_swept_anisotropy),
            ..defaults
        };
        let mut faces = [true; 6];
        let mut part = None;
        if plan && shot.filter.needs_pyramid() {
            let views = sample_times(&shot, frames)
                .into_iter()
                .map(|t| view_at(&shot, &path, t))
                .collect::<Result<Vec<_>>>()?;
            faces = faces_read_strided(&views, shot.width, shot.height, 8);
            // A prepared world is read only in part: the faces and levels the frames use.
            if let WorldSpec::File(src) = &shot.world {
                if crate::layout::looks_like_six(&src.path)
                    && crate::prepared::is_prepared(&src.path)
                {
                    let (_, first) = crate::layout::six_paths(&src.path)
                        .into_iter()
                        .find(|(_, p)| p.exists())
                        .expect("is_prepared found a face");
                    let (n, _) = crate::imageio::read_dimensions(&first)?;
                    let tiles = tiles_read(
                        Probe {
                            views: &views,
                            width: shot.width,
                            height: shot.height,
                            stride: 8,
                        },
                        n,
                        crate::prepared::TILE,
                        shot.filter,
                        &opts0,
                    );
                    part = Some(Part { faces, tiles });
                }
            }
        }
        let (world, loaded) = match &shot.world {
            WorldSpec::Sky(sky) => {
                let sky = *sky;
                (
                    World::Function(std::sync::Arc::new(move |d| sky.radiance(d))),
                    None,
                )
            }
            WorldSpec::File(src) => load_world_part(
                src,
                &|p, img| {
                    let s = img.stats();
                    if s.non_finite() > 0 {
                        return Err(Error::decode(
                            p,
                            format!(
                                "{} NaN and {} infinite values; fix the world file (worldproj convert --nan sanitise)",
                                s.nan, s.inf
                            ),
                        ));
                    }
                    Ok(())
                },
                part,
            )?,
        };
        let opts = FilterOptions { faces, ..opts0 };
        let sampler = Sampler::new(world, shot.filter, opts)?;
        Ok(Job {
            shot,
            loaded,
            sampler,
            path,
        })
    }

    /// Texel memory held for the world: the tiles read of a prepared world, the pyramid when
    /// the filter uses one (its level 0 is the cube), else the world's own image or cube.
    pub fn world_bytes(&self) -> usize {
        // A prepared world read in part holds only the tiles it read; the rest of its level
        // images are zero pages never written.
        if let Some(s) = &self.loaded {
            return s.texels_read * std::mem::size_of::<glam::Vec3>();
        }
        if let Some(p) = self.sampler.pyramid() {
            return p.bytes();
        }
        match self.sampler.world() {
            World::Cube { cube, .. } => crate::mip::cube_bytes(cube),
            World::Pyramid { mip, .. } => mip.bytes(),
            World::Flat { image, .. } => image.pixels.len() * std::mem::size_of::<glam::Vec3>(),
            World::Function(_) => 0,
        }
    }

    /// The view at frame time `t`.
    pub fn view_at(&self, t: f64) -> Result<View> {
        view_at(&self.shot, &self.path, t)
    }

    /// Before any frame is rendered: a half-cube world whose policy is `error` must not be
    /// seen below its horizon. Scans each frame's border and a grid inside it (the lowest
    /// direction of a perspective frame lies on its border; the grid covers the rest).
    pub fn check_horizon(&self, frames: &[i64]) -> Result<()> {
        let (cube, below) = match self.sampler.world() {
            World::Cube { cube, below } => (cube, below),
            World::Pyramid { mip, below } => (mip.base(), below),
            _ => return Ok(()),
        };
        if !cube.half || *below != BelowHorizon::Error {
            return Ok(());
        }
        let (w, h) = (self.shot.width, self.shot.height);
        for t in sample_times(&self.shot, frames) {
            let view = self.view_at(t)?;
            let below_at = |x: usize, y: usize| {
                let uv = glam::DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
                view.dir_from_uv(uv).is_some_and(|d| d.y < 0.0)
            };
            let border = (0..w)
                .flat_map(|x| [(x, 0), (x, h - 1)])
                .chain((0..h).flat_map(|y| [(0, y), (w - 1, y)]));
            let grid = (0..h)
                .step_by(4)
                .flat_map(|y| (0..w).step_by(4).map(move |x| (x, y)));
            if let Some((x, y)) = border.chain(grid).find(|&(x, y)| below_at(x, y)) {
                return Err(Error::invalid(format!(
                    "{}: frame time {t} looks below the horizon of the half-cube world (pixel {x},{y}); \
                     set below_horizon: extend or Constant(r, g, b) in the world",
                    self.shot.path.display()
                )));
            }
        }
        Ok(())
    }

    /// Renders one frame: motion-blurred over the shutter when the shot has one and
    /// `motion_blur` is on, else the still frame at the frame's time.
    pub fn render_frame(&self, frame: i64, motion_blur: bool) -> Result<Image> {
        match (&self.shot.shutter, motion_blur) {
            (Some(shutter), true) => render_motion(
                &self.sampler,
                &|t| self.view_at(t),
                frame as f64,
                shutter,
                self.shot.width,
                self.shot.height,
                &MotionOptions::default(),
            ),
            _ => {
                let view = self.view_at(frame as f64)?;
                render_flat_with(&self.sampler, &view, self.shot.width, self.shot.height)
            }
        }
    }
}

/// The times a plan or a check looks at: each frame's time and, with a shutter, 17 times
/// across it (the pose moves smoothly, and the planner's margin covers what lies between).
fn sample_times(shot: &Shot, frames: &[i64]) -> Vec<f64> {
    let mut out = vec![];
    for &f in frames {
        out.push(f as f64);
        if let Some(s) = &shot.shutter {
            out.extend((0..=16).map(|i| f as f64 + s.open + s.length() * i as f64 / 16.0));
        }
    }
    out
}

/// The camera's view at frame time `t` (fractional times lie inside a frame).
fn view_at(shot: &Shot, path: &CameraPath, t: f64) -> Result<View> {
    let pose = path.pose(t);
    let lens = &shot.lens;
    let options = LensOptions {
        fov: pose.fov.or(lens.options.fov),
        ..lens.options
    };
    let aspect = shot.width as f64 / shot.height as f64;
    let flat = flat_projection(lens.kind, &options, aspect)?;
    Ok(View::new(flat, DMat3::from_quat(pose.world_from_camera)))
}

/// Applies `--out`: the folder part of the pattern is replaced.
fn relocate(p: PathBuf, out: &Option<PathBuf>) -> PathBuf {
    match out {
        Some(dir) => dir.join(p.file_name().unwrap_or_default()),
        None => p,
    }
}

/// `worldproj render`: the whole scheduler.
pub fn run_cli(shot_path: &Path, opts: RenderOptions) -> Result<()> {
    let summary = run(shot_path, &opts)?;
    eprintln!(
        "rendered {} frames ({} skipped) in {:.2} s, {:.1} megapixels/s; world {:.1} MiB{}",
        summary.rendered,
        summary.skipped,
        summary.seconds,
        summary.megapixels_per_second,
        summary.world_mib,
        match summary.tiles {
            Some((r, t)) => format!(" (prepared world: {r} of {t} tiles of the faces read)"),
            None => String::new(),
        }
    );
    Ok(())
}

/// Validates, then renders. Nothing is written unless the shot, the frame range and the world
/// are all valid.
pub fn run(shot_path: &Path, opts: &RenderOptions) -> Result<Summary> {
    let start = Instant::now();
    let mut shot = Shot::load(shot_path)?;
    if let Some(f) = opts.filter {
        shot.filter = f;
    }
    let frames = match &opts.frames {
        Some(s) => parse_frames(s)?,
        None => (shot.first..=shot.last).collect(),
    };
    if frames.len() > 1 && !shot.output.contains("{frame") {
        return Err(Error::invalid(format!(
            "{}: several frames requested but the output pattern has no {{frame}}",
            shot_path.display()
        )));
    }
    let outputs: Vec<(i64, PathBuf, Option<PathBuf>)> = frames
        .iter()
        .map(|&f| {
            let main = relocate(shot.frame_path(&shot.output, f), &opts.out);
            let preview = shot
                .preview
                .as_ref()
                .map(|(p, _)| relocate(shot.frame_path(p, f), &opts.out));
            (f, main, preview)
        })
        .collect();
    for (_, main, preview) in &outputs {
        for p in std::iter::once(main).chain(preview) {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
        }
    }
    let todo: Vec<_> = outputs
        .into_iter()
        .filter(|(_, main, preview)| {
            !(opts.skip_existing && main.exists() && preview.as_ref().is_none_or(|p| p.exists()))
        })
        .collect();
    let skipped = frames.len() - todo.len();
    let todo_frames: Vec<i64> = todo.iter().map(|(f, _, _)| *f).collect();
    let job = Job::new(shot, &todo_frames, !opts.no_plan)?;
    job.check_horizon(&todo_frames)?;

    let progress = Progress::new(
        todo.len(),
        !opts.plain_progress && std::io::stderr().is_terminal(),
    );
    let render_start = Instant::now();
    todo.par_iter()
        .try_for_each(|(frame, main, preview)| -> Result<()> {
            let t0 = Instant::now();
            let img = job.render_frame(*frame, !opts.no_motion_blur)?;
            write_image(main, &img, &Display::default())?;
            if let (Some(p), Some((_, display))) = (preview, &job.shot.preview) {
                write_image(p, &img, display)?;
            }
            progress.frame_done(*frame, main, t0.elapsed().as_secs_f64());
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

/// An indicatif bar on a terminal, one line per frame otherwise.
struct Progress {
    bar: Option<indicatif::ProgressBar>,
    done: AtomicUsize,
    total: usize,
    lock: Mutex<()>,
}

impl Progress {
    fn new(total: usize, bar: bool) -> Progress {
        let bar = bar.then(|| {
            let b = indicatif::ProgressBar::new(total as u64);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} frames  {elapsed_precise} elapsed, ETA {eta}",
                )
                .expect("static template"),
            );
            b
        });
        Progress {
            bar,
            done: AtomicUsize::new(0),
            total,
            lock: Mutex::new(()),
        }
    }

    fn frame_done(&self, frame: i64, path: &Path, seconds: f64) {
        let n = self.done.fetch_add(1, Ordering::SeqCst) + 1;
        match &self.bar {
            Some(b) => b.inc(1),
            None => {
                let _guard = self.lock.lock();
                eprintln!(
                    "frame {frame} ({n}/{}) {:.2} s -> {}",
                    self.total,
                    seconds,
                    path.display()
                );
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish();
        }
    }
}
