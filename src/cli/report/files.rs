//! The report's frame-file section: what each EXR encoding costs in bytes and write time,
//! and what it changes in the pixels, on real rendered frames.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};

use worldproj::io::image_file::{
    read_image, write_image_tagged, Display, ExrCompression, ExrEncoding, Tags,
};
use worldproj::named::Named;
use worldproj::scheduler::{self, RenderOptions, Silent};

use super::{ReportOptions, REPO};

/// Frame 1 of `shot` rendered with `encoding` into `dir`; its path.
fn render_frame(shot: &Path, dir: &Path, encoding: ExrEncoding) -> Result<PathBuf> {
    let opts = RenderOptions {
        frames: Some("1".into()),
        out: Some(dir.to_path_buf()),
        compression: Some(encoding.compression),
        half: Some(encoding.half),
        ..RenderOptions::default()
    };
    scheduler::run(shot, &opts, &Silent)?;
    let name = std::fs::read_dir(dir)
        .with_context(|| dir.display().to_string())?
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|e| e == "exr"))
        .with_context(|| format!("{}: no frame was written", dir.display()))?;
    Ok(name)
}

fn bytes(p: &Path) -> Result<u64> {
    Ok(std::fs::metadata(p)
        .with_context(|| p.display().to_string())?
        .len())
}

/// The section's markdown.
pub fn section(o: &ReportOptions, reps: usize) -> Result<String> {
    let scratch =
        std::env::temp_dir().join(format!("worldproj-report-files-{}", std::process::id()));
    let result = run(o, reps, &scratch);
    let _ = std::fs::remove_dir_all(&scratch);
    result
}

fn run(_o: &ReportOptions, reps: usize, scratch: &Path) -> Result<String> {
    let mut md = String::new();
    writeln!(md, "# Frame files: size against write time\n")?;
    writeln!(
        md,
        "Measured by `worldproj report` (section `files`). Frame 1 of each shipped shot, \
         rendered as `render` writes it: 32-bit float with RLE (the frames' encoding before \
         step 5, and still `convert`'s) against half float with ZIP (their default now).\n"
    )?;
    writeln!(
        md,
        "| shot | float RLE bytes | half ZIP bytes | smaller by |"
    )?;
    writeln!(md, "| --- | ---: | ---: | ---: |")?;
    let shots = ["courtyard_pan", "dome_sunset", "omnimax_sky", "whip_pan"];
    for name in shots {
        let shot = Path::new(REPO).join("shots").join(format!("{name}.ron"));
        let old = render_frame(
            &shot,
            &scratch.join(format!("{name}_old")),
            ExrEncoding::FLOAT_RLE,
        )?;
        let new = render_frame(
            &shot,
            &scratch.join(format!("{name}_new")),
            ExrEncoding::HALF_ZIP,
        )?;
        let (a, b) = (bytes(&old)?, bytes(&new)?);
        writeln!(md, "| {name} | {a} | {b} | {:.1}x |", a as f64 / b as f64)?;
    }
    // Every encoding of one frame: bytes, write time, and the largest change to a pixel.
    let shot = Path::new(REPO).join("shots/courtyard_pan.ron");
    let frame = render_frame(&shot, &scratch.join("frame"), ExrEncoding::FLOAT_RLE)?;
    let img = read_image(&frame)?;
    writeln!(
        md,
        "\nEvery encoding of courtyard_pan's frame 1 ({}x{}): bytes, the write's time (fastest \
         of {} runs, the atomic write included), and the largest change to a value, relative \
         to it (half keeps 11 significant bits: at most 2^-11 = 0.00049).\n",
        img.width,
        img.height,
        reps.max(1)
    )?;
    writeln!(
        md,
        "| compression | channels | bytes | write ms | max rel. change |"
    )?;
    writeln!(md, "| --- | --- | ---: | ---: | ---: |")?;
    for half in [false, true] {
        for c in ExrCompression::CHOICES {
            let encoding = ExrEncoding {
                compression: c.value,
                half,
            };
            let path = scratch.join(format!("enc_{}_{half}.exr", c.name));
            let tags = Tags {
                encoding,
                ..Tags::default()
            };
            let mut best = f64::INFINITY;
            for _ in 0..reps.max(1) + 1 {
                let t0 = Instant::now();
                write_image_tagged(&path, &img, &Display::default(), &tags)?;
                best = best.min(t0.elapsed().as_secs_f64() * 1e3);
            }
            let back = read_image(&path)?;
            let change = img
                .pixels
                .iter()
                .zip(&back.pixels)
                .map(|(p, q)| {
                    ((*p - *q).abs() / p.abs().max(glam::Vec3::splat(1e-4))).max_element()
                })
                .fold(0.0f32, f32::max);
            writeln!(
                md,
                "| {} | {} | {} | {best:.1} | {change:.5} |",
                c.name,
                if half { "half" } else { "f32" },
                bytes(&path)?
            )?;
        }
    }
    Ok(md)
}
