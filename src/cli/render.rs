//! `worldproj render`: a shot's frames, with a progress bar on a terminal (one line per frame
//! otherwise) and a summary.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use clap::Args;
use signal_hook::consts::{SIGINT, SIGTERM};
use signal_hook::flag;

use super::{choice, Exit};
use worldproj::filter::Filter;
use worldproj::io::image_file::ExrCompression;
use worldproj::io::sequence::Sequence;
use worldproj::pipeline::frames::format_frames;
use worldproj::scheduler::graph::TaskKind;
use worldproj::scheduler::{self, FrameDone, Progress, RenderOptions, Stop};

#[derive(Args)]
pub struct RenderArgs {
    /// Shot file (RON).
    shot: PathBuf,
    /// Frames to render, e.g. `1-100`, `1-100:5`, `1-10,20-30` [default: the shot's range].
    #[arg(long)]
    frames: Option<String>,
    /// Output folder, replacing the folder part of the shot's output pattern.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Skip frames already rendered: files that are complete frames of this shot (its name,
    /// frame and settings in the EXR header, the right size); others are rendered again.
    #[arg(long)]
    skip_existing: bool,
    /// Render frames outside the shot's range too, holding the camera's first or last key.
    #[arg(long)]
    hold: bool,
    /// EXR compression, replacing the shot's `exr: (compression: ...)` [default: zip].
    #[arg(long, value_parser = choice::<ExrCompression>())]
    compression: Option<ExrCompression>,
    /// Half-float EXR channels (`--half false`: 32-bit float), replacing the shot's
    /// `exr: (half: ...)` [default: true].
    #[arg(long, value_name = "BOOL")]
    half: Option<bool>,
    /// Plain one-line-per-frame progress even on a terminal.
    #[arg(long)]
    no_progress_bar: bool,
    /// Filter for every lookup, replacing the shot's.
    #[arg(long, value_parser = choice::<Filter>())]
    filter: Option<Filter>,
    /// Build every cube face, not only those the frames read (for checking the planner).
    #[arg(long)]
    no_plan: bool,
    /// Render still frames even when the shot has a shutter.
    #[arg(long)]
    no_motion_blur: bool,
    /// Neither read nor write the cache of worlds rendered from models
    /// (`.worldproj-cache/` in the output folder).
    #[arg(long)]
    no_cache: bool,
    /// Make the worlds the frames read (a scene rendered from models at key frames) into the
    /// cache, and render no frame: the stage a farm runs before the frame chunks.
    #[arg(long)]
    keys_only: bool,
    /// Report progress as Open Job Description lines on stdout (`openjd_progress: N`,
    /// `openjd_status: ...`), for a farm's monitor.
    #[arg(long)]
    openjd: bool,
}

#[derive(Args)]
pub struct CheckArgs {
    /// Shot or sequence file (RON).
    shot: PathBuf,
    /// Frames to check, as `render --frames` [default: the shot's range].
    #[arg(long)]
    frames: Option<String>,
    /// Allow frames outside the shot's range, as `render --hold`.
    #[arg(long)]
    hold: bool,
    /// Output folder, as `render --out`.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Filter, as `render --filter`.
    #[arg(long, value_parser = choice::<Filter>())]
    filter: Option<Filter>,
}

/// `worldproj check`: everything `render` validates, and nothing rendered or written; of a
/// sequence, every shot (stopping at the first error, as a render does before rendering).
pub fn check(a: CheckArgs) -> Result<()> {
    let sequence = super::sequence_without_frames(&a.shot, &a.frames)?;
    let opts = RenderOptions {
        frames: a.frames,
        out: a.out,
        hold: a.hold,
        filter: a.filter,
        check_only: true,
        ..RenderOptions::default()
    };
    if sequence {
        let seq = Sequence::load(&a.shot)?;
        let mut lines = vec![];
        scheduler::run_sequence(&seq, &opts, &scheduler::Silent, |s, summary| {
            lines.push(check_line(&s.shot.path, summary));
        })?;
        for l in lines {
            say!("{l}")?;
        }
        say!(
            "{}: ok: sequence {:?}, {}",
            a.shot.display(),
            seq.name,
            count(seq.shots.len(), "shot")
        )?;
        return Ok(());
    }
    let summary = scheduler::run(&a.shot, &opts, &scheduler::Silent)?;
    say!("{}", check_line(&a.shot, &summary))?;
    Ok(())
}

/// `check`'s line for one shot.
fn check_line(shot: &std::path::Path, summary: &scheduler::Summary) -> String {
    let world = match summary.world_keys {
        // Nothing is made by a check: its size is the render's to tell.
        Some(keys) => format!(
            "the world changes: it is made at {} as frames need it",
            count(keys, "key frame")
        ),
        None => format!(
            "the world takes {:.1} MiB as the filter reads it",
            summary.world_mib
        ),
    };
    format!(
        "{}: ok: {} to render; {world}",
        shot.display(),
        count(summary.requested, "frame"),
    )
}

pub fn run(a: RenderArgs) -> Result<()> {
    let opts = RenderOptions {
        frames: a.frames,
        out: a.out,
        skip_existing: a.skip_existing,
        hold: a.hold,
        filter: a.filter,
        compression: a.compression,
        half: a.half,
        no_plan: a.no_plan,
        no_motion_blur: a.no_motion_blur,
        no_cache: a.no_cache,
        keys_only: a.keys_only,
        stop: Stop::new(),
        check_only: false,
    };
    // SIGINT and SIGTERM ask the scheduler to stop (it finishes the frames in flight); a
    // second one ends the process at once, as a user pressing Ctrl-C twice expects.
    // (The shutdown is registered first, so the first signal only arms it.)
    let armed = Arc::new(AtomicBool::new(false));
    for signal in [SIGINT, SIGTERM] {
        flag::register_conditional_shutdown(signal, 128 + signal, armed.clone())
            .and_then(|_| flag::register(signal, armed.clone()))
            .and_then(|_| flag::register_usize(signal, opts.stop.cell(), signal as usize))
            .context("installing the signal handlers")?;
    }
    // The first signal is answered at once, though the frames and worlds in flight take a
    // while to finish.
    let _answer = Answer::spawn(opts.stop.clone());
    let bar = !a.no_progress_bar && std::io::stderr().is_terminal();
    let (bar_progress, lines, openjd) = (Bar::default(), Lines::default(), OpenJd::default());
    let progress: &dyn Progress = match (a.openjd, bar) {
        (true, _) => &openjd,
        (false, true) => &bar_progress,
        (false, false) => &lines,
    };
    if super::sequence_without_frames(&a.shot, &opts.frames)? {
        // Every shot is validated here, before anything renders.
        let seq = Sequence::load(&a.shot)?;
        note!(
            "sequence {:?}: {} ({} frames)",
            seq.name,
            count(seq.shots.len(), "shot"),
            seq.shots.iter().map(|s| s.frames.len()).sum::<usize>()
        );
        let summaries = scheduler::run_sequence(&seq, &opts, progress, |s, summary| {
            note!("shot {:?} ({}):", s.shot.name, s.shot.path.display());
            report(summary);
        })?;
        // Stopped in a shot or between two: what every shot has written.
        if let Some(signal) = opts.stop.requested() {
            let unfinished =
                summaries.len() < seq.shots.len() || summaries.iter().any(|s| s.stopped.is_some());
            if unfinished {
                let shots: Vec<String> = seq
                    .shots
                    .iter()
                    .enumerate()
                    .map(|(i, s)| {
                        let done = match summaries.get(i) {
                            None => "not started".to_string(),
                            Some(summary) => written(summary),
                        };
                        format!("{}: {done}", s.shot.name)
                    })
                    .collect();
                return Err(stopped_by(signal, &shots.join("; ")));
            }
        }
        let rendered: usize = summaries.iter().map(|s| s.rendered).sum();
        let skipped: usize = summaries.iter().map(|s| s.skipped).sum();
        note!(
            "sequence {:?}: rendered {} ({skipped} skipped) of {}",
            seq.name,
            count(rendered, "frame"),
            count(summaries.len(), "shot")
        );
        return Ok(());
    }
    let summary = scheduler::run(&a.shot, &opts, progress)?;
    report(&summary);
    match summary.stopped {
        Some((signal, _)) => Err(stopped_by(signal, &written(&summary))),
        None => Ok(()),
    }
}

/// A thread that says, as soon as a stop is asked, that the render is stopping; it ends
/// when dropped (the render is over).
struct Answer(Arc<AtomicBool>);

impl Answer {
    fn spawn(stop: Stop) -> Answer {
        let running = Arc::new(AtomicBool::new(true));
        let r = running.clone();
        std::thread::spawn(move || {
            while r.load(std::sync::atomic::Ordering::Relaxed) {
                if let Some(signal) = stop.requested() {
                    warn!(
                        "{}: stopping (the frames in flight are finished and written, a world \
                         being made is left unmade; a second signal ends at once)",
                        signal_name(signal)
                    );
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(50));
            }
        });
        Answer(running)
    }
}

impl Drop for Answer {
    fn drop(&mut self) {
        self.0.store(false, std::sync::atomic::Ordering::Relaxed);
    }
}

fn signal_name(signal: usize) -> &'static str {
    if signal == SIGTERM as usize {
        "SIGTERM"
    } else {
        "SIGINT"
    }
}

/// The frames a render wrote (and those it did not, when stopped), in words.
fn written(summary: &scheduler::Summary) -> String {
    let done = match summary.frames_done.as_slice() {
        [] if summary.rendered == 0 && summary.skipped > 0 => {
            format!("{} already there", count(summary.skipped, "frame"))
        }
        [] => "no frame was written".to_string(),
        f => format!("frames {} are written", format_frames(f)),
    };
    match summary.stopped {
        Some((_, left)) => format!("{done}, {left} not rendered"),
        None => done,
    }
}

/// A render stopped by signal `signal`: an error with the exit code 128 + its number,
/// saying what was written.
fn stopped_by(signal: usize, written: &str) -> anyhow::Error {
    let name = signal_name(signal);
    Exit {
        code: 128 + signal as u8,
        message: format!(
            "stopped by {name}: {written} (no partial file is left; render again with \
             --skip-existing to go on)"
        ),
    }
    .into()
}

/// Says what a render did.
fn report(summary: &scheduler::Summary) {
    for (frame, why) in &summary.redone {
        note!("frame {frame} rendered again: {why}");
    }
    if summary.previews_only > 0 {
        note!(
            "wrote {} from existing frames",
            count(summary.previews_only, "missing preview")
        );
    }
    if summary.stale_removed > 0 {
        note!(
            "removed {} that killed renders of these frames left behind",
            count(summary.stale_removed, "temporary file")
        );
    }
    let world = match summary.world_keys {
        _ if summary.rendered == 0 && summary.world_mib == 0.0 => "no world loaded".to_string(),
        Some(_) => format!("worlds up to {:.1} MiB each", summary.world_mib),
        None => format!("world {:.1} MiB", summary.world_mib),
    };
    note!(
        "rendered {} ({} skipped) in {:.2} s on {}, {:.1} megapixels/s; {world}{}",
        count(summary.rendered, "frame"),
        summary.skipped,
        summary.seconds,
        count(rayon::current_num_threads(), "thread"),
        summary.megapixels_per_second,
        match summary.tiles {
            Some((r, t)) => format!(" (prepared world: {r} of {t} tiles of the faces read)"),
            None => String::new(),
        }
    );
    let t = summary.tasks;
    if t.worlds_made + t.worlds_cached > 1 || t.worlds_cached > 0 {
        note!(
            "tasks: {} made, {} read from the cache, {}",
            count(t.worlds_made, "world"),
            t.worlds_cached,
            count(t.diffuse_made, "diffuse map")
        );
    }
}

/// `n` and a noun, plural unless `n` is 1: "1 frame", "2 frames".
fn count(n: usize, noun: &str) -> String {
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

/// An indicatif bar over the frames and the other tasks (worlds, diffuse maps) together,
/// so that a render whose first seconds go to baking worlds shows them moving; it names the
/// task in progress, and gives an ETA once something is done.
#[derive(Default)]
struct Bar(Mutex<BarState>);

#[derive(Default)]
struct BarState {
    bar: Option<indicatif::ProgressBar>,
    frames: usize,
    frames_done: usize,
    tasks: usize,
    tasks_done: usize,
    /// The task started last and not done, e.g. `world@10`.
    current: Option<String>,
}

impl BarState {
    /// The bar, made the first time anything is reported.
    fn bar(&mut self) -> &indicatif::ProgressBar {
        self.bar.get_or_insert_with(|| {
            let b = indicatif::ProgressBar::new(0);
            b.set_style(Self::style(false));
            b.enable_steady_tick(std::time::Duration::from_millis(250));
            b
        })
    }

    fn style(eta: bool) -> indicatif::ProgressStyle {
        let template = if eta {
            "{bar:40} {msg}  {elapsed_precise} elapsed, ETA {eta}"
        } else {
            "{bar:40} {msg}  {elapsed_precise} elapsed"
        };
        indicatif::ProgressStyle::with_template(template).expect("static template")
    }

    /// Shows the counts; `stepped` when a frame or task was just done.
    fn show(&mut self, stepped: bool) {
        let mut msg = String::new();
        if self.frames > 0 {
            msg += &format!("{}/{} frames", self.frames_done, self.frames);
        }
        if self.tasks > 0 {
            if !msg.is_empty() {
                msg += ", ";
            }
            msg += &format!("tasks {}/{}", self.tasks_done, self.tasks);
        }
        if let Some(c) = &self.current {
            msg += &format!(" (making {c})");
        }
        let total = (self.frames + self.tasks) as u64;
        let first_step = stepped && self.frames_done + self.tasks_done == 1;
        let b = self.bar();
        b.set_length(total);
        if stepped {
            b.inc(1);
        }
        if first_step {
            b.set_style(Self::style(true));
        }
        b.set_message(msg);
    }
}

impl Progress for Bar {
    fn start(&self, frames: usize) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.frames = frames;
        s.show(false);
    }

    fn start_tasks(&self, tasks: usize) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.tasks = tasks;
        s.show(false);
    }

    fn task_started(&self, kind: TaskKind, frame: i64) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.current = Some(format!("{}@{frame}", kind.name()));
        s.show(false);
    }

    fn task_done(&self, _: TaskKind, _: i64, _: f64) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.tasks_done += 1;
        s.current = None;
        s.show(true);
    }

    fn frame_done(&self, _: &FrameDone) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.frames_done += 1;
        s.show(true);
    }

    fn finish(&self) {
        if let Some(b) = &self.0.lock().unwrap_or_else(|e| e.into_inner()).bar {
            b.finish();
        }
    }
}

/// One line per frame, for logs and pipes.
#[derive(Default)]
struct Lines(Mutex<()>);

impl Progress for Lines {
    fn task_started(&self, kind: TaskKind, frame: i64) {
        let _guard = self.0.lock();
        note!("{} at key frame {frame}: making", kind.name());
    }

    fn task_done(&self, kind: TaskKind, frame: i64, seconds: f64) {
        let _guard = self.0.lock();
        note!("{} at key frame {frame}: {seconds:.2} s", kind.name());
    }

    fn frame_done(&self, d: &FrameDone) {
        let _guard = self.0.lock();
        note!(
            "frame {} ({}/{}) {:.2} s -> {}",
            d.frame,
            d.done,
            d.total,
            d.seconds,
            d.path.display()
        );
    }
}

/// Open Job Description's progress and status lines on stdout, one pair per frame or task.
#[derive(Default)]
struct OpenJd(Mutex<(usize, usize)>);

impl OpenJd {
    fn say(&self, status: &str, done: usize, total: usize) {
        use std::io::Write as _;
        let pct = if total > 0 {
            100.0 * done as f64 / total as f64
        } else {
            100.0
        };
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "openjd_progress: {pct:.1}");
        let _ = writeln!(out, "openjd_status: {status}");
        let _ = out.flush();
    }
}

impl Progress for OpenJd {
    fn start(&self, frames: usize) {
        let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
        s.1 += frames;
        drop(s);
        self.say(&format!("rendering {}", count(frames, "frame")), 0, frames);
    }

    fn start_tasks(&self, tasks: usize) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).1 += tasks;
    }

    fn task_done(&self, kind: TaskKind, frame: i64, seconds: f64) {
        let (done, total) = {
            let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
            s.0 += 1;
            *s
        };
        self.say(
            &format!(
                "{} at key frame {frame} done in {seconds:.1} s",
                kind.name()
            ),
            done,
            total.max(done),
        );
    }

    fn frame_done(&self, d: &FrameDone) {
        let (done, total) = {
            let mut s = self.0.lock().unwrap_or_else(|e| e.into_inner());
            s.0 += 1;
            *s
        };
        self.say(
            &format!(
                "frame {} done ({}/{}) -> {}",
                d.frame,
                d.done,
                d.total,
                d.path.display()
            ),
            done,
            total.max(done),
        );
    }
}
