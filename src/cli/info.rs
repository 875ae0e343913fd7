//! `worldproj info`: what an image file is and holds.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use worldproj::io::image_file::{channel_names, read_image};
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
    for p in &paths {
        channels.push(channel_names(p)?);
        images.push(read_image(p)?);
    }
    match &det {
        Ok(d) => match d.layout {
            Some(l) => println!("projection: {} (layout {})", d.projection.name(), l.name()),
            None => println!("projection: {}", d.projection.name()),
        },
        Err(e) => println!("projection: unknown ({e})"),
    }
    for (p, (img, ch)) in paths.iter().zip(images.iter().zip(&channels)) {
        let s = img.stats();
        println!("file: {}", p.display());
        println!("  size: {}x{}", img.width, img.height);
        println!("  channels: {}", ch.join(","));
        println!("  min: {}  max: {}  mean: {:.6}", s.min, s.max, s.mean);
        println!("  nan: {}  inf: {}  negative: {}", s.nan, s.inf, s.negative);
    }
    Ok(())
}
