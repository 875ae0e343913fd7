//! The diffuse illumination map's error and cost, method by method, on real worlds.
//!
//! ```text
//! cargo run --release --example diffuse_error -- [options] <equirect.exr ...>
//! ```
//!
//! Each lat-long file (and the procedural sky) is baked bilinearly into a 1024^2-face cube,
//! as the sampler bakes its pyramid's base level (`world::bake::bake`, then padded as
//! `filter::texels::Level`); the reference D is summed over every texel
//! (`irradiance_brute_at`) at the pixel centres of a 64 x 32 lat-long grid; each method's map
//! is computed and read through `DiffuseMap::eval` there (`measure`, below). One
//! markdown table is printed: max and mean relative error of luminance, compute time (the
//! least of five, on rayon's threads and on one thread; brute force once, on rayon's
//! threads) and the time of one lookup (the least of five passes over random normals).
//!
//! Options: `--quick` leaves out the brute-force maps (each sums the whole cube at every
//! stored normal, tens of seconds); `--size N`, `--tolerance T`, `--max-sources K`,
//! `--fraction F` change the default Direct row's options; `--sweep` adds Direct rows over a
//! range of options; `--edge N` bakes N^2 faces instead of 1024^2; `--no-sky` leaves out the
//! sky.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use glam::{DMat3, DVec3, Vec3};
use worldproj::filter::texels::Level;
use worldproj::io::image_file::read_image;
use worldproj::math::geom::FaceSet;
use worldproj::math::Rng;
use worldproj::projection::{Flat, View};
use worldproj::shading::diffuse::{
    equirect_normals, irradiance_brute_at, DiffuseMap, DiffuseMethod, DiffuseOptions,
    Reconstruction, LUMINANCE,
};
use worldproj::world::bake::bake;
use worldproj::world::cubemap::FaceTexels;
use worldproj::world::sky::Sky;
use worldproj::world::World;

struct Args {
    files: Vec<PathBuf>,
    quick: bool,
    sweep: bool,
    sky: bool,
    edge: usize,
    direct: DiffuseOptions,
}

fn parse() -> Args {
    let mut a = Args {
        files: vec![],
        quick: false,
        sweep: false,
        sky: true,
        edge: 1024,
        direct: DiffuseOptions::default(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(s) = it.next() {
        let mut value = || -> String { it.next().unwrap_or_else(|| panic!("{s} takes a value")) };
        match s.as_str() {
            "--quick" => a.quick = true,
            "--sweep" => a.sweep = true,
            "--no-sky" => a.sky = false,
            "--edge" => a.edge = value().parse().expect("--edge N"),
            "--size" => a.direct.size = value().parse().expect("--size N"),
            "--tolerance" => a.direct.tolerance = value().parse().expect("--tolerance T"),
            "--max-sources" => a.direct.max_sources = value().parse().expect("--max-sources K"),
            "--fraction" => a.direct.source_fraction = value().parse().expect("--fraction F"),
            _ => a.files.push(PathBuf::from(s)),
        }
    }
    a
}

fn main() {
    let args = parse();
    let mut worlds: Vec<(String, World)> = args
        .files
        .iter()
        .map(|p| {
            let image = read_image(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            let name = p
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            let view = View::new(Flat::Equirect, DMat3::IDENTITY);
            (name, World::Flat { image, view })
        })
        .collect();
    if args.sky {
        let sky = Sky::default();
        worlds.push((
            "sky".into(),
            World::Function(Arc::new(move |d| sky.radiance(d))),
        ));
    }
    let normals = equirect_normals(64, 32);
    let d = DiffuseOptions::default();
    let none = |method| DiffuseOptions {
        method,
        max_sources: 0,
        ..d
    };
    let with = |method| DiffuseOptions { method, ..d };
    let mut configs: Vec<(String, DiffuseOptions)> = vec![];
    if !args.quick {
        configs.push(("brute, no sources".into(), none(DiffuseMethod::Brute)));
        configs.push(("brute".into(), with(DiffuseMethod::Brute)));
    }
    configs.push(("sh9, no sources".into(), none(DiffuseMethod::Sh9)));
    configs.push(("sh9".into(), with(DiffuseMethod::Sh9)));
    configs.push(("direct, no sources".into(), none(DiffuseMethod::Direct)));
    configs.push((
        "direct, bilinear".into(),
        DiffuseOptions {
            reconstruction: Reconstruction::Bilinear,
            ..args.direct
        },
    ));
    configs.push(("**direct (default)**".into(), args.direct));
    if args.sweep {
        for size in [32, 48, 64] {
            for tolerance in [3e-4, 1e-3, 3e-3] {
                for max_sources in [16, 64, 256] {
                    configs.push((
                        format!("direct {size} tol {tolerance} src {max_sources}"),
                        DiffuseOptions {
                            size,
                            tolerance,
                            max_sources,
                            ..args.direct
                        },
                    ));
                }
            }
        }
    }
    println!(
        "threads: {}; cube faces {}^2; normals: 64 x 32 lat-long grid\n",
        rayon::current_num_threads(),
        args.edge
    );
    println!(
        "| world | method | size | sources (clusters / blocks / texels) | max rel. error | \
         mean rel. error | compute (ms), {} threads | compute (ms), 1 thread | eval (ns) |",
        rayon::current_num_threads()
    );
    println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
    for (name, world) in &worlds {
        let cube = bake(world, args.edge, FaceSet::ALL);
        let level = Level::pad(&cube, FaceSet::ALL);
        drop(cube);
        let t0 = Instant::now();
        let reference = irradiance_brute_at(&level, &normals);
        eprintln!(
            "{name}: reference at {} normals in {:.1} s",
            normals.len(),
            t0.elapsed().as_secs_f64()
        );
        for (label, opts) in &configs {
            // Brute force takes tens of seconds a map: timed once, on rayon's threads only.
            let timing = match opts.method {
                DiffuseMethod::Brute => Timing {
                    reps: 1,
                    one_thread: false,
                },
                _ => Timing {
                    reps: 5,
                    one_thread: true,
                },
            };
            let (map, m) = measure(&level, opts, &normals, &reference, timing);
            let c = map.sources();
            let one = if m.compute_ms_one_thread.is_nan() {
                "-".to_string()
            } else {
                format!("{:.0}", m.compute_ms_one_thread)
            };
            println!(
                "| {name} | {label} | {} | {} / {} / {} | {:.3}% | {:.4}% | {:.0} | {one} | {:.0} |",
                opts.size,
                c.clusters,
                c.blocks,
                c.texels,
                m.max_rel * 100.0,
                m.mean_rel * 100.0,
                m.compute_ms,
                m.eval_ns
            );
        }
    }
}

/// How well one map does against the reference, and what it costs.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Measurement {
    /// Largest and mean relative error of luminance over the normals measured.
    max_rel: f64,
    mean_rel: f64,
    /// Wall time of `DiffuseMap::compute_with`, milliseconds, on rayon's threads and on
    /// one thread: the least of the repetitions (on a shared machine the least is the time
    /// the work itself takes).
    compute_ms: f64,
    compute_ms_one_thread: f64,
    /// Time of one `DiffuseMap::eval`, nanoseconds, over uniformly random normals (one
    /// thread; the least of five passes).
    eval_ns: f64,
}

/// How [`measure`] times a map's computation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Timing {
    /// Computations timed on rayon's threads (at least one); the least is kept.
    reps: usize,
    /// Whether to time `reps` more on one thread (else that figure is NaN).
    one_thread: bool,
}

/// Computes `world`'s map under `opts`, timed as `timing` asks, and measures its lookups
/// against `reference` (the reference D at `normals`, as `irradiance_brute_at` gives it).
fn measure<T: FaceTexels + Sync>(
    world: &T,
    opts: &DiffuseOptions,
    normals: &[DVec3],
    reference: &[Vec3],
    timing: Timing,
) -> (DiffuseMap, Measurement) {
    let reps = timing.reps.max(1);
    let timed = || {
        let t0 = Instant::now();
        let map = DiffuseMap::compute_with(world, opts);
        (map, t0.elapsed().as_secs_f64() * 1e3)
    };
    let (map, mut compute_ms) = timed();
    for _ in 1..reps {
        compute_ms = compute_ms.min(timed().1);
    }
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build();
    let compute_ms_one_thread = match one {
        Ok(pool) if timing.one_thread => (0..reps)
            .map(|_| pool.install(|| timed().1))
            .fold(f64::INFINITY, f64::min),
        _ => f64::NAN,
    };
    let (mut max_rel, mut sum_rel) = (0.0f64, 0.0);
    for (&n, r) in normals.iter().zip(reference) {
        let want = LUMINANCE.dot(r.as_dvec3());
        let got = LUMINANCE.dot(map.eval(n).as_dvec3());
        let rel = (got - want).abs() / want.max(f64::MIN_POSITIVE);
        max_rel = max_rel.max(rel);
        sum_rel += rel;
    }
    let mut rng = Rng(0x5eed);
    let dirs: Vec<DVec3> = (0..1 << 15).map(|_| rng.unit_dir()).collect();
    let mut eval_ns = f64::INFINITY;
    for _ in 0..5 {
        let t0 = Instant::now();
        let mut acc = Vec3::ZERO;
        for &d in &dirs {
            acc += map.eval(std::hint::black_box(d));
        }
        std::hint::black_box(acc);
        eval_ns = eval_ns.min(t0.elapsed().as_secs_f64() * 1e9 / dirs.len() as f64);
    }
    let m = Measurement {
        max_rel,
        mean_rel: sum_rel / normals.len().max(1) as f64,
        compute_ms,
        compute_ms_one_thread,
        eval_ns,
    };
    (map, m)
}
