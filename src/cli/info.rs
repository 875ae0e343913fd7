//! `worldproj info`: what an image file is and holds.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use worldproj::io::image_file::{
    channel_names, read_exr_header, read_image, ExrBlocks, ExrHeader, ExrLevels, Format,
};
use worldproj::io::layout::{six_paths, CubeLayout};
use worldproj::io::spec::detect_world;
use worldproj::named::Named;

#[derive(Args)]
pub struct InfoArgs {
    /// Image to describe (six files: any one face).
    file: PathBuf,
}

pub fn run(a: InfoArgs) -> Result<()> {
    let path = &a.file;
    let det = detect_world(path, None, None);
    let paths: Vec<PathBuf> = match det {
        Ok(d) if d.layout == Some(CubeLayout::Six) => six_paths(path)
            .into_iter()
            .map(|(_, p)| p)
            .filter(|p| p.exists())
            .collect(),
        _ => vec![path.clone()],
    };
    let mut images = vec![];
    let mut channels = vec![];
    let mut headers = vec![];
    for p in &paths {
        channels.push(channel_names(p)?);
        headers.push(match Format::of_path(p)? {
            Format::Exr => Some(read_exr_header(p)?),
            _ => None,
        });
        images.push(read_image(p)?);
    }
    let layout = match &det {
        Ok(d) => d.layout.map(|l| format!(" (layout {})", l.name())),
        Err(_) => None,
    };
    match (
        headers
            .first()
            .and_then(|h| h.as_ref()?.projection.as_ref()),
        &det,
    ) {
        // The file says what it is: trust it over the image shape.
        (Some(named), det) => {
            // A layout detected from the shape applies only if the shape agrees.
            let layout = match det {
                Ok(d) if d.projection.name() == named => layout.unwrap_or_default(),
                _ => String::new(),
            };
            say!("projection: {named}{layout} (from the file's worldproj:projection attribute)")?
        }
        (None, Ok(d)) => say!(
            "projection: {}{}",
            d.projection.name(),
            layout.unwrap_or_default()
        )?,
        (None, Err(e)) => say!("projection: unknown ({e})")?,
    }
    for (i, p) in paths.iter().enumerate() {
        let (img, ch) = (&images[i], &channels[i]);
        let s = img.stats();
        say!("file: {}", p.display())?;
        say!("  size: {}x{}", img.width, img.height)?;
        say!("  channels: {}", ch.join(","))?;
        if let Some(h) = &headers[i] {
            print_exr(h)?;
        }
        say!("  min: {}  max: {}  mean: {:.6}", s.min, s.max, s.mean)?;
        say!("  nan: {}  inf: {}  negative: {}", s.nan, s.inf, s.negative)?;
    }
    Ok(())
}

/// The OpenEXR header lines of one file.
fn print_exr(h: &ExrHeader) -> std::io::Result<()> {
    if h.parts > 1 {
        say!("  parts: {} (the lines below describe the first)", h.parts)?;
    }
    match h.compression_level {
        Some(level) => say!("  compression: {} (level {level})", h.compression)?,
        None => say!("  compression: {}", h.compression)?,
    }
    let (x0, y0, x1, y1) = h.data_window;
    say!("  data window: ({x0}, {y0}) - ({x1}, {y1})")?;
    match h.blocks {
        ExrBlocks::ScanLines => say!("  tiles: none (scan lines)")?,
        ExrBlocks::Tiles {
            width,
            height,
            levels,
            round_up,
        } => {
            let round = if round_up { "up" } else { "down" };
            match levels {
                ExrLevels::One => say!("  tiles: {width}x{height}, one level")?,
                ExrLevels::Mip(n) => {
                    say!("  tiles: {width}x{height}, mip levels {n} (level sizes rounded {round})")?
                }
                ExrLevels::Rip(nx, ny) => say!(
                    "  tiles: {width}x{height}, rip levels {nx}x{ny} (level sizes rounded {round})"
                )?,
            }
        }
    }
    let types: Vec<String> = h.channels.iter().map(|(n, t)| format!("{n} {t}")).collect();
    say!("  channel types: {}", types.join(", "))?;
    if let Some(e) = h.envmap {
        say!("  envmap: {}", e.name())?;
    }
    if let Some(st) = &h.stamp {
        say!(
            "  rendered: frame {} of shot {:?} (settings {})",
            st.frame,
            st.shot,
            st.settings
        )?;
    }
    Ok(())
}
