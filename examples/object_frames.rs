//! Renders one frame of a shot with objects many times, for counting what the objects level
//! costs under a profiler: the job (world, pyramid, diffuse map) is made once, then the frame
//! is rendered FRAMES times, background and objects, and each level's time is printed.
//!
//! `cargo run --release --example object_frames -- SHOT.ron FRAMES [FRAME]`
//!
//! It sets the allocator as the `worldproj` command does; `WORLDPROJ_FRESH_PAGES=1` leaves it
//! alone, to see what fresh pages cost.

use std::path::Path;
use std::time::Instant;

use worldproj::error::Result;
use worldproj::io::shot::Shot;
use worldproj::scheduler::Job;

fn main() {
    // As the `worldproj` command does (src/main.rs): freed frames are reused in place.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    if std::env::var_os("WORLDPROJ_FRESH_PAGES").is_none() {
        // SAFETY: mallopt only sets allocator parameters; no other thread runs yet.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
            libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
        }
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: object_frames SHOT.ron FRAMES [FRAME]";
    let (Some(path), Some(n)) = (
        args.first(),
        args.get(1).and_then(|s| s.parse::<usize>().ok()),
    ) else {
        return eprintln!("{usage}");
    };
    let frame = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1i64);
    let run = || -> Result<()> {
        let shot = Shot::load(Path::new(path))?;
        let job = Job::new(shot, &[frame], true)?;
        let (mut bg, mut all) = (0.0, 0.0);
        let (mut bg_min, mut all_min, mut p1_min, mut p2_min) =
            (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
        for _ in 0..n {
            let t0 = Instant::now();
            job.render_background(frame, true)?;
            let t1 = Instant::now();
            let f = job.render_frame(frame, true)?;
            let t2 = Instant::now();
            bg += (t1 - t0).as_secs_f64();
            all += (t2 - t1).as_secs_f64();
            bg_min = bg_min.min((t1 - t0).as_secs_f64() * 1e3);
            all_min = all_min.min((t2 - t1).as_secs_f64() * 1e3);
            if let Some(l) = f.layers {
                let ms = l.objects.times.map(|t| t.as_secs_f64() * 1e3);
                p1_min = p1_min.min(ms[1]);
                p2_min = p2_min.min(ms[2]);
                eprintln!(
                    "objects: {} px supersampled; setup {:.1} ms, pass 1 {:.1} ms, pass 2 {:.1} ms",
                    l.objects.supersampled, ms[0], ms[1], ms[2]
                );
            }
        }
        let k = 1e3 / n as f64;
        println!(
            "background {:.1} ms, frame with objects {:.1} ms, ratio {:.2}",
            bg * k,
            all * k,
            all / bg
        );
        println!(
            "fastest: background {bg_min:.1} ms, frame with objects {all_min:.1} ms, ratio {:.2}; pass 1 {p1_min:.1} ms, pass 2 {p2_min:.1} ms",
            all_min / bg_min
        );
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("{e}");
        std::process::exit(1);
    }
}
