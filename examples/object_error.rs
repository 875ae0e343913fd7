//! Judges one frame of a shot's objects level against a brute-force reference
//! ([`worldproj::validation::objects::objects_reference`]: `N x N` samples a pixel, each at
//! its own time and shaded at its point by the materials' definitions,
//! `validation::materials`), and prints the error and both times.
//!
//! `cargo run --release --example object_error --features cli -- SHOT.ron FRAME [N]`
//!
//! `STILL=1` renders and judges the frame without its shutter; `DUMP=DIR` writes both levels
//! and their difference (tone-mapped, x3) to DIR as PPM images.

use std::path::Path;
use std::time::Instant;

use worldproj::error::Result;
use worldproj::io::shot::Shot;
use worldproj::pipeline::objects::{render_objects, ObjectOptions};
use worldproj::scheduler::Job;
use worldproj::validation::objects::{level_error, objects_reference};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (Some(path), Some(frame)) = (args.first(), args.get(1).and_then(|s| s.parse().ok())) else {
        return eprintln!("usage: object_error SHOT.ron FRAME [N]");
    };
    let n = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(24usize);
    if let Err(e) = run(Path::new(path), frame, n) {
        eprintln!("{e}");
        std::process::exit(1);
    }
}

fn run(path: &Path, frame: i64, n: usize) -> Result<()> {
    let shot = Shot::load(path)?;
    let job = Job::new(shot, &[frame], true)?;
    let env = job.environment().expect("a shot with objects");
    let camera_at = |t: f64| job.frame_camera(t);
    let (w, h) = (job.shot.width, job.shot.height);
    let shutter = job
        .shot
        .shutter
        .as_ref()
        .filter(|_| std::env::var_os("STILL").is_none());
    let mut best = f64::INFINITY;
    let mut ours = None;
    for _ in 0..3 {
        let t0 = Instant::now();
        let l = render_objects(
            &job.objects,
            &env,
            &camera_at,
            frame as f64,
            shutter,
            w,
            h,
            None,
            &ObjectOptions {
                light_paths: job.shot.light_paths,
                ..ObjectOptions::default()
            },
        )?;
        best = best.min(t0.elapsed().as_secs_f64());
        ours = Some(l);
    }
    let ours = ours.expect("rendered");
    let t0 = Instant::now();
    let r = objects_reference(
        &job.objects,
        &env,
        &camera_at,
        frame as f64,
        shutter,
        w,
        h,
        n,
        job.shot.light_paths,
    )?;
    let tref = t0.elapsed().as_secs_f64();
    let tone = |c: f32| c / (1.0 + c);
    if let Some(dir) = std::env::var_os("DUMP") {
        let write = |name: &str, c: &[glam::Vec3]| {
            let mut b = format!("P6 {w} {h} 255\n").into_bytes();
            for p in c {
                for k in 0..3 {
                    b.push(
                        (tone(p[k]).powf(1.0 / 2.2) * 255.0)
                            .round()
                            .clamp(0.0, 255.0) as u8,
                    );
                }
            }
            std::fs::write(Path::new(&dir).join(name), b).unwrap();
        };
        write("ours.ppm", &ours.colour);
        write("ref.ppm", &r.colour);
        let diff: Vec<glam::Vec3> = (0..w * h)
            .map(|i| {
                let d: f32 = (0..3)
                    .map(|c| (tone(ours.colour[i][c]) - tone(r.colour[i][c])).abs())
                    .sum();
                glam::Vec3::splat(d * 3.0)
            })
            .collect();
        write("diff.ppm", &diff);
    }
    let e = level_error(&ours.colour, &ours.alpha, &r);
    println!(
        "objects level {:.1} ms (fastest of 3), reference {:.1} s ({n}x{n} samples a pixel)",
        best * 1e3,
        tref
    );
    println!(
        "PSNR (Reinhard) {:.2} dB over {} pixels, {:.2} dB over {} interior; alpha MAE {:.4} over {} edge pixels",
        e.psnr, e.pixels, e.interior_psnr, e.interior, e.alpha_mae, e.edges
    );
    Ok(())
}
