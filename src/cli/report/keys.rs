//! Diffuse keys (report/keys.md, keys.png): a shot whose world changes, rendered with its
//! world and its diffuse maps made every N frames (N = 1, 2, 5, 10, 20), linear and cubic:
//! the error of the interpolated diffuse maps against the map made from each frame's own
//! world, the whole shot's time, and its frames against the N = 1 frames.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;

use super::ReportOptions;
use worldproj::io::image_file::read_image;
use worldproj::io::shot::{DiffuseKeys, Shot, WorldSpec};
use worldproj::named::Named;
use worldproj::scheduler::{run_loaded, Job, RenderOptions, Silent};
use worldproj::shading::diffuse::{equirect_normals, DiffuseMap};
use worldproj::shading::diffuse_keys::{key_frames, DiffuseBlend, KeyInterp};
use worldproj::validation::metrics::compare;

/// One setting's figures.
pub(super) struct KeyRow {
    pub every: usize,
    pub interp: KeyInterp,
    /// Mean and largest relative error of D over the shot's frames and 2048 normals.
    pub mean_rel: f64,
    pub max_rel: f64,
    /// Worlds made for the whole shot.
    pub worlds: usize,
    /// The whole shot's render, no cache.
    pub seconds: f64,
    /// The frames against the N = 1 frames: mean PSNR (the N = 1 row: infinite).
    pub frame_psnr: f64,
}

/// The N the section measures.
pub(super) const EVERY: [usize; 5] = [1, 2, 5, 10, 20];

/// `shot` with its world and diffuse maps made every `every` frames, interpolated by
/// `interp`.
fn with_keys(shot: &Shot, every: usize, interp: KeyInterp) -> Shot {
    let mut s = shot.clone();
    if let WorldSpec::Scene(scene) = &mut s.world {
        scene.every = every;
    }
    s.diffuse = Some(DiffuseKeys {
        every,
        interpolate: interp,
    });
    s
}

/// Relative error of `got` against `want` (RGB sums), over `normals`: mean and largest.
fn rel_errors(got: &DiffuseBlend, want: &DiffuseMap, normals: &[glam::DVec3]) -> (f64, f64) {
    let (mut sum, mut max) = (0.0, 0.0f64);
    for &n in normals {
        let (g, w) = (got.eval(n), want.eval(n));
        let e = ((g - w).abs().element_sum() / w.element_sum().max(1e-12)) as f64;
        sum += e;
        max = max.max(e);
    }
    (sum / normals.len() as f64, max)
}

pub(super) fn section(opts: &ReportOptions, shot_path: &Path) -> Result<(String, Vec<KeyRow>)> {
    let shot = Shot::load(shot_path)?;
    let changes = matches!(&shot.world, WorldSpec::Scene(s) if s.changes(&shot));
    if !changes {
        refuse!(
            "{}: its world does not change (a Scene whose objects or centre move), so its \
             diffuse maps are made once and there is nothing to interpolate",
            shot_path.display()
        );
    }
    let frames: Vec<i64> = (shot.first..=shot.last).collect();
    let scratch = opts.out.join("keys-scratch");
    let _ = std::fs::remove_dir_all(&scratch);

    // The reference: a diffuse map from each frame's own world.
    let t0 = Instant::now();
    let every_frame = Job::new(with_keys(&shot, 1, KeyInterp::Linear), &frames, false)?;
    let reference: Vec<DiffuseMap> = frames
        .iter()
        .map(|&f| {
            Ok(Job::diffuse_of(
                &every_frame.make_world(f, worldproj::scheduler::Level::Whole)?,
            ))
        })
        .collect::<worldproj::error::Result<_>>()?;
    let reference_s = t0.elapsed().as_secs_f64();
    let normals = equirect_normals(64, 32);

    let mut rows = vec![];
    for every in EVERY {
        for interp in [KeyInterp::Linear, KeyInterp::Cubic] {
            // The keys' maps are the reference maps at the key frames (a key's world is the
            // frame's world).
            let keys = key_frames(shot.first, shot.last, every);
            let key_maps: Vec<&DiffuseMap> = keys
                .iter()
                .map(|&k| &reference[(k - shot.first) as usize])
                .collect();
            let (mut mean, mut max) = (0.0, 0.0f64);
            for (i, &f) in frames.iter().enumerate() {
                let blend = DiffuseBlend::of_keys(&key_maps, &keys, f as f64, interp);
                let (m, x) = rel_errors(&blend, &reference[i], &normals);
                mean += m;
                max = max.max(x);
            }
            mean /= frames.len() as f64;
            let out = scratch.join(format!("n{every}-{}", interp.name()));
            let render = RenderOptions {
                out: Some(out.clone()),
                no_cache: true,
                ..RenderOptions::default()
            };
            let keyed = with_keys(&shot, every, interp);
            let t0 = Instant::now();
            let summary = run_loaded(keyed.clone(), &render, &Silent)?;
            let seconds = t0.elapsed().as_secs_f64();
            let frame_psnr = if every == 1 {
                f64::INFINITY
            } else {
                let base = scratch.join(format!("n1-{}", interp.name()));
                let mut sum = 0.0;
                for &f in &frames {
                    let name = keyed
                        .frame_path(&keyed.output, f)
                        .file_name()
                        .expect("a frame file")
                        .to_owned();
                    let a = read_image(&out.join(&name))?;
                    let b = read_image(&base.join(&name))?;
                    sum += compare(&a, &b, None)?.psnr.min(100.0);
                }
                sum / frames.len() as f64
            };
            if every != 1 {
                let _ = std::fs::remove_dir_all(&out);
            }
            rows.push(KeyRow {
                every,
                interp,
                mean_rel: mean,
                max_rel: max,
                worlds: summary.tasks.worlds_made,
                seconds,
                frame_psnr,
            });
        }
    }
    let _ = std::fs::remove_dir_all(&scratch);

    let md = markdown(&rows, &shot, shot_path, frames.len(), reference_s)?;
    Ok((md, rows))
}

/// The section's text: what was measured, the table and the goal.
fn markdown(
    rows: &[KeyRow],
    shot: &Shot,
    shot_path: &Path,
    frames: usize,
    reference_s: f64,
) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# Diffuse keys\n")?;
    writeln!(
        md,
        "Written by `worldproj report --only keys` on {} threads, for `{}` ({} frames of \
         {}x{}). Its world is rendered from models at key frames, and its diffuse maps are \
         made from the key frames' worlds and interpolated between (Greene 1986, section 7). \
         Each row renders the whole shot with the world and the diffuse maps made every N \
         frames (and at the shot's ends), without the cache.\n",
        rayon::current_num_threads(),
        shot_path
            .strip_prefix(super::REPO)
            .unwrap_or(shot_path)
            .display(),
        frames,
        shot.width,
        shot.height
    )?;
    writeln!(
        md,
        "- **error of D**: the interpolated diffuse map of every frame against the map made \
         from that frame's own world (rendered at that frame), relative error of the RGB sum \
         at 2048 normals (a 64x32 lat-long grid), mean and largest over all frames and \
         normals; at a key frame the two are the same map.\n\
         - **shot time**: the whole shot rendered and written, wall clock, in one run per \
         row, one after another.\n\
         - **frames**: mean PSNR of the frames against the N = 1 frames (which also makes \
         the background and the reflections from the world of the nearest key, so this \
         includes more than D).\n\
         - The reference maps (one world per frame) took {reference_s:.1} s.\n"
    )?;
    writeln!(
        md,
        "| N | interpolation | worlds made | mean error of D | largest | shot time | against N = 1 | frames PSNR |\n\
         | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |"
    )?;
    let base = |interp| {
        rows.iter()
            .find(|r: &&KeyRow| r.every == 1 && r.interp == interp)
            .map_or(f64::NAN, |r| r.seconds)
    };
    for r in rows {
        writeln!(
            md,
            "| {} | {} | {} | {:.3}% | {:.2}% | {:.1} s | {:.2}x faster | {} |",
            r.every,
            r.interp.name(),
            r.worlds,
            r.mean_rel * 100.0,
            r.max_rel * 100.0,
            r.seconds,
            base(r.interp) / r.seconds,
            if r.frame_psnr.is_finite() {
                format!("{:.1} dB", r.frame_psnr)
            } else {
                "-".into()
            }
        )?;
    }
    writeln!(md)?;
    let goal = rows
        .iter()
        .find(|r| r.every == 10 && r.interp == KeyInterp::Linear);
    if let Some(r) = goal {
        let speed = base(KeyInterp::Linear) / r.seconds;
        writeln!(
            md,
            "Goal (N = 10, linear): D within 1% mean relative error of the per-frame maps: \
             {:.3}%, {}; the shot at least 3x faster than with N = 1: {speed:.2}x, {}.\n",
            r.mean_rel * 100.0,
            if r.mean_rel <= 0.01 { "met" } else { "not met" },
            if speed >= 3.0 { "met" } else { "not met" }
        )?;
    }
    writeln!(
        md,
        "![error of D against shot time](keys.png)\n\nRun it for another shot with \
         `python3 tools/diffuse_keys.py SHOT.ron` (or `worldproj report --only keys --shot \
         SHOT.ron --out DIR`)."
    )?;
    Ok(md)
}
