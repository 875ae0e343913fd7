//! `worldproj report`: speed against error. The still part renders a fixed set of views
//! ([`cases`]) with every filter and with plain supersampling, each timed and compared with an
//! honest reference ([`still`]); the motion part compares the swept kernel with temporal
//! supersampling ([`motion`]); [`charts`] draws the plots. Every number is measured when the
//! command runs; the committed `report/` is rewritten only with `--update`.

mod cases;
mod charts;
mod files;
mod keys;
mod materials;
mod motion;
mod objects;
mod paths;
mod still;
mod worlds;

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::{Args, ValueEnum};
use glam::{DMat3, DVec2};

use worldproj::error::Error;
use worldproj::io::atomic::write_text;
use worldproj::math::geom::{mat, world_from_camera_ypr};
use worldproj::projection::{Flat, Lens};

/// The repository this binary was built from: the report's default inputs and `--update`'s
/// folder are found there, whatever the current folder.
const REPO: &str = env!("CARGO_MANIFEST_DIR");

#[derive(Args)]
pub struct ReportArgs {
    /// Output folder [default: out/report].
    #[arg(long, conflicts_with = "update")]
    out: Option<PathBuf>,
    /// Rewrite the repository's committed report (its `report/` folder).
    #[arg(long)]
    update: bool,
    /// Smaller sizes, one repetition: a quick look, not the figures to quote.
    #[arg(long)]
    quick: bool,
    /// The real HDRI of the real-world cases [default: the repository's courtyard.exr].
    #[arg(long)]
    hdri: Option<PathBuf>,
    /// Run one part only [default: every part but keys, which takes minutes].
    // The parts are `Section`'s variants, and their help is the variants' docs: clap lists
    // them all, so the help cannot leave one out.
    #[arg(long, value_enum)]
    only: Option<Section>,
    /// The shot of the diffuse keys section [default: shots/plate1_flyby.ron].
    #[arg(long)]
    shot: Option<PathBuf>,
}

/// Options of one report run.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub out: PathBuf,
    /// Smaller sizes and fewer repetitions, for a quick look (and the tests).
    pub quick: bool,
    /// The real HDRI used by the real-world cases.
    pub hdri: PathBuf,
    /// Which sections to run.
    pub only: Option<Section>,
    /// The shot of the diffuse keys section.
    pub keys_shot: PathBuf,
}

/// The report's parts, which `--only` picks from; each variant's doc is its `--help` line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Section {
    /// Still filters' speed against error (filters.md, filters.png, resolution.png).
    Still,
    /// Motion blur: the swept kernel against temporal supersampling (motion.md, motion.png).
    Motion,
    /// EXR frame encodings: size, write time, change to the pixels (files.md).
    Files,
    /// Near objects: the diffuse map, spheres, glass and chrome against brute force, and
    /// their cost in a frame (objects.md).
    Objects,
    /// Worlds rendered from models (worlds.md).
    Worlds,
    /// Objects that see and shadow each other, and shadows on catchers (paths.md).
    Paths,
    /// Diffuse keys every N frames against a map per frame (keys.md, keys.png).
    Keys,
}

/// One method's figures on one case.
#[derive(Clone, Debug)]
pub struct Row {
    pub case: String,
    pub method: String,
    pub ms: f64,
    pub rel_rmse: f64,
    pub psnr: f64,
    pub max_abs: f64,
}

pub fn run(a: ReportArgs) -> Result<()> {
    let out = match (a.out, a.update) {
        (Some(o), _) => o,
        (None, true) => PathBuf::from(REPO).join("report"),
        (None, false) => PathBuf::from("out/report"),
    };
    let hdri = a
        .hdri
        .unwrap_or_else(|| PathBuf::from(REPO).join("assets/hdri/courtyard.exr"));
    if !hdri.exists() {
        refuse!("{}: no such HDRI (give --hdri)", hdri.display());
    }
    let opts = ReportOptions {
        out,
        quick: a.quick,
        hdri,
        only: a.only,
        keys_shot: a
            .shot
            .unwrap_or_else(|| PathBuf::from(REPO).join("shots/plate1_flyby.ron")),
    };
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    // Frames take milliseconds on a machine whose speed wanders by tens of percent from one
    // moment to the next: the fastest of many runs.
    let reps = if opts.quick { 1 } else { 9 };
    let mut written = vec![];
    if matches!(opts.only, None | Some(Section::Still)) {
        let (md, rows, curve) = still::section(&opts, reps)?;
        write_text(&opts.out.join("filters.md"), &md)?;
        charts::plot_filters(&opts.out.join("filters.png"), &rows)?;
        charts::plot_curve(&opts.out.join("resolution.png"), &curve)?;
        say!("{md}")?;
        written.extend(["filters.md", "filters.png", "resolution.png"]);
    }
    if matches!(opts.only, None | Some(Section::Motion)) {
        let (md, rows) = motion::section(&opts, reps)?;
        write_text(&opts.out.join("motion.md"), &md)?;
        charts::plot_motion(&opts.out.join("motion.png"), &rows)?;
        say!("{md}")?;
        written.extend(["motion.md", "motion.png"]);
    }
    if matches!(opts.only, None | Some(Section::Files)) {
        let md = files::section(&opts, reps)?;
        write_text(&opts.out.join("files.md"), &md)?;
        say!("{md}")?;
        written.push("files.md");
    }
    if matches!(opts.only, None | Some(Section::Objects)) {
        let md = objects::section(&opts, reps)?;
        write_text(&opts.out.join("objects.md"), &md)?;
        say!("{md}")?;
        written.push("objects.md");
    }
    if matches!(opts.only, None | Some(Section::Worlds)) {
        let md = worlds::section(&opts, reps)?;
        write_text(&opts.out.join("worlds.md"), &md)?;
        say!("{md}")?;
        written.push("worlds.md");
    }
    if matches!(opts.only, None | Some(Section::Paths)) {
        let md = paths::section(&opts, reps)?;
        write_text(&opts.out.join("paths.md"), &md)?;
        say!("{md}")?;
        written.push("paths.md");
    }
    // Long (minutes): the whole shot ten times; only when asked for.
    if opts.only == Some(Section::Keys) {
        let (md, rows) = keys::section(&opts, &opts.keys_shot)?;
        write_text(&opts.out.join("keys.md"), &md)?;
        charts::plot_keys(&opts.out.join("keys.png"), &rows)?;
        say!("{md}")?;
        written.extend(["keys.md", "keys.png"]);
    }
    note!(
        "wrote the report under {}: {}",
        opts.out.display(),
        written.join(", ")
    );
    Ok(())
}

/// Wall time in ms of `f`: the fastest of `reps` runs, after one run that is not timed (it
/// touches the memory the others reuse); the last result is returned. The fastest, not the
/// median: on a shared machine other work only ever adds time, by up to 2x here.
fn timed<T>(
    reps: usize,
    mut f: impl FnMut() -> worldproj::error::Result<T>,
) -> worldproj::error::Result<(f64, T)> {
    let mut times = vec![];
    let mut last = Some(f()?);
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        last = Some(f()?);
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    let fastest = times.iter().cloned().fold(f64::INFINITY, f64::min);
    Ok((fastest, last.expect("f ran")))
}

/// [`timed`] for `n` methods at once, `f(k)` running method `k`. Each round runs every
/// method in turn, so that what slows the machine for a while slows all of them alike; and
/// each method runs twice in a row, only the second run timed, so that it finds the caches
/// as a shot's frame finds them after the frame before (timing each method straight after
/// another one's run charged the cheapest filters with the others' cache misses).
/// The fastest timed run of each, and that run's result (so that the times a result
/// carries, such as an objects level's passes, are the fastest run's too).
fn timed_together<T>(
    reps: usize,
    n: usize,
    f: impl Fn(usize) -> worldproj::error::Result<T>,
) -> worldproj::error::Result<(Vec<f64>, Vec<T>)> {
    let mut fastest = vec![f64::INFINITY; n];
    let mut kept: Vec<T> = (0..n).map(&f).collect::<worldproj::error::Result<_>>()?;
    for _ in 0..reps.max(1) {
        for (k, out) in kept.iter_mut().enumerate() {
            f(k)?;
            let t0 = Instant::now();
            let result = f(k)?;
            let ms = t0.elapsed().as_secs_f64() * 1e3;
            if ms < fastest[k] {
                fastest[k] = ms;
                *out = result;
            }
        }
    }
    Ok((fastest, kept))
}

/// `world_from_camera` for a yaw and pitch in degrees.
fn look(yaw: f64, pitch: f64) -> DMat3 {
    mat(world_from_camera_ypr(
        yaw.to_radians(),
        pitch.to_radians(),
        0.0,
    ))
}

/// A perspective lens of horizontal field of view `fov_deg` for a `w x h` frame.
fn persp(fov_deg: f64, w: usize, h: usize) -> Flat {
    Flat::Lens(Lens::perspective(
        fov_deg.to_radians(),
        w as f64 / h as f64,
        DVec2::ZERO,
    ))
}
