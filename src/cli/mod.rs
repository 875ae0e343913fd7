//! Command-line parsing (clap) and the commands, one file each. Arguments are parsed into
//! plain data here, validated into library types, and handed to the library; nothing here
//! computes. The only place with `anyhow`, clap and the progress bar.

/// Writes a line of a command's result to standard output. A failed write (a closed pipe, as
/// in `worldproj info FILE | head -n 1`) is returned to the caller, so the command ends there;
/// `main` ends a broken pipe quietly with the shells' exit code for it.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($arg)*)
    }};
}

/// Writes a line for the user to standard error: progress and summaries, which `--quiet`
/// silences. A closed or full standard error is ignored: a message must never stop a render.
macro_rules! note {
    ($($arg:tt)*) => {{
        if !$crate::cli::quiet() {
            use std::io::Write as _;
            let _ = writeln!(std::io::stderr(), $($arg)*);
        }
    }};
}

/// Refuses bad input (an option or input that does not validate): returns an
/// [`worldproj::error::Error::Invalid`], which exits 2 (a run that cannot succeed again).
/// Failures of the run itself use `bail!` and exit 1.
macro_rules! refuse {
    ($($arg:tt)*) => {
        return Err(worldproj::error::Error::invalid(format!($($arg)*)).into())
    };
}

/// [`note!`] for warnings, which `--quiet` does not silence.
macro_rules! warn {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($arg)*);
    }};
}

/// Whether `--quiet` was given.
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

mod bake;
mod compare;
mod convert;
mod farm;
mod info;
mod memory;
mod plan;
mod prepare;
mod render;
mod report;

use std::path::Path;

use anyhow::{bail, Context, Result};
use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Parser, Subcommand};
use glam::Vec3;

use worldproj::io::spec::NanPolicy;
use worldproj::named::Named;
use worldproj::world::{BelowHorizon, Image};

#[derive(Parser)]
#[command(
    name = "worldproj",
    version,
    about = "World projections and shot rendering (after Greene 1986)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Worker threads [default: RAYON_NUM_THREADS if set, else one per core].
    #[arg(long, global = true, value_parser = clap::value_parser!(u16).range(1..=1024))]
    threads: Option<u16>,
    /// Print only errors and warnings: no progress, no summary.
    #[arg(long, global = true)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Convert a world projection into another projection or cube layout.
    Convert(Box<convert::ConvertArgs>),
    /// Describe an image: detected projection and layout, size, format, value statistics.
    Info(info::InfoArgs),
    /// Render the frames of a shot file.
    Render(render::RenderArgs),
    /// Validate a shot as `render` would (shot, frames, outputs, world) and render nothing.
    Check(render::CheckArgs),
    /// Error figures of an image against a reference of the same size.
    Compare(compare::CompareArgs),
    /// The speed-against-error report of every filter and of motion blur: tables and plots.
    Report(report::ReportArgs),
    /// Write a world as a prepared cube: six tiled, mip-mapped EXR files that `render` reads
    /// only in part (the faces and mip levels a shot uses).
    Prepare(prepare::PrepareArgs),
    /// Render a shot's Scene world (a world made of models) into a cube, in any cube layout.
    Bake(bake::BakeArgs),
    /// Print a shot's task graph (worlds at key frames, diffuse maps, frames; what each
    /// reads and its estimated cost) without rendering anything.
    Plan(plan::PlanArgs),
    /// Render-farm jobs: `farm export` writes an Open Job Description job template for a shot
    /// or a sequence.
    #[command(subcommand)]
    Farm(farm::FarmCommand),
}

/// Runs the command line.
pub fn run() -> Result<()> {
    let cli = Cli::parse();
    QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n as usize)
            .build_global()
            .context("--threads")?;
    }
    match cli.command {
        Command::Bake(a) => bake::run(a),
        Command::Plan(a) => plan::run(a),
        Command::Farm(c) => farm::run(c),
        Command::Check(a) => render::check(a),
        Command::Convert(a) => convert::run(*a),
        Command::Info(a) => info::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Prepare(a) => prepare::run(a),
        Command::Report(a) => report::run(a),
        Command::Render(a) => render::run(a),
    }
}

/// A clap value parser for a closed choice of the library: its names, with their help.
fn choice<T: Named + Send + Sync>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(
        T::CHOICES
            .iter()
            .map(|c| PossibleValue::new(c.name).help(c.help)),
    )
    .map(|name| T::from_name(&name).expect("clap accepts only the listed names"))
}

/// A number option that must be finite (`--yaw nan` would render NaN frames).
fn finite_f64(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(v) => Err(format!("expected a finite number, got {v}")),
        Err(e) => Err(format!("{s:?} is not a number ({e})")),
    }
}

/// [`finite_f64`] for an f32 option.
fn finite_f32(s: &str) -> std::result::Result<f32, String> {
    let v = finite_f64(s)?;
    if (v as f32).is_finite() {
        Ok(v as f32)
    } else {
        Err(format!("{v} is too large"))
    }
}

/// `--below-horizon`: `error`, `extend` or a linear colour `R,G,B`.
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
                refuse!("--below-horizon {s:?}: expected three finite numbers R,G,B");
            }
            Ok(BelowHorizon::Constant(Vec3::new(v[0], v[1], v[2])))
        }
    }
}

/// The `--nan` policy as a loader's check, warning when it replaced values.
fn nan_check(policy: NanPolicy) -> impl Fn(&Path, &mut Image) -> worldproj::error::Result<()> {
    move |path, img| {
        let s = policy.apply(path, img)?;
        if s.nan + s.inf > 0 {
            warn!(
                "warning: {}: replaced {} non-finite values ({} NaN -> 0, {} Inf -> +-65504)",
                path.display(),
                s.nan + s.inf,
                s.nan,
                s.inf
            );
        }
        Ok(())
    }
}

/// Fails when `path`'s folder does not exist (checked before anything is read or computed).
fn check_output_folder(path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: output folder does not exist", dir.display());
        }
    }
    Ok(())
}

/// Tells what a command wrote, in one line on standard error (unless `--quiet`): each file,
/// `what` they hold (the image's size in pixels, a cube's faces), the bytes they take on disk
/// and the time since `start`, so a script's log says what came of each step.
fn note_written(paths: &[std::path::PathBuf], what: &str, start: std::time::Instant) {
    let bytes: u64 = paths
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum();
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    note!(
        "wrote {}: {what}, {bytes} bytes on disk, in {:.2} s",
        names.join(", "),
        start.elapsed().as_secs_f64()
    );
}

/// Whether `e` is a write to a closed pipe, somewhere in its chain of causes.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// An end with a given exit code and message (a render stopped by a signal exits 128 + its
/// number, as shells report a process the signal ended).
#[derive(Debug)]
pub struct Exit {
    pub code: u8,
    pub message: String,
}

impl std::fmt::Display for Exit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Exit {}

/// Whether `path` is a sequence file; refused with `--frames`, which is a shot's (a
/// sequence gives each shot's frames itself).
fn sequence_without_frames(path: &Path, frames: &Option<String>) -> Result<bool> {
    let sequence = worldproj::io::sequence::is_sequence_file(path);
    if sequence && frames.is_some() {
        refuse!(
            "{}: --frames is for a shot; a sequence gives each shot's frames itself",
            path.display()
        );
    }
    Ok(sequence)
}
