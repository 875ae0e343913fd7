//! `worldproj compare`: error figures of an image against a reference of the same size.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

use super::choice;
use worldproj::io::image_file::{read_image, Tonemap};
use worldproj::validation::metrics::compare;

#[derive(Args)]
pub struct CompareArgs {
    image: PathBuf,
    reference: PathBuf,
    /// Compare after this tone curve on both images (HDR images are otherwise dominated by
    /// their brightest pixels).
    #[arg(long, value_parser = choice::<Tonemap>())]
    tonemap: Option<Tonemap>,
}

pub fn run(a: CompareArgs) -> Result<()> {
    let img = read_image(&a.image)?;
    let reference = read_image(&a.reference)?;
    let e = compare(&img, &reference, a.tonemap)
        .with_context(|| format!("{} against {}", a.image.display(), a.reference.display()))?;
    say!(
        "rel_rmse: {:.6} psnr: {:.2} mean_abs: {:.6} max_abs: {:.6}",
        e.rel_rmse,
        e.psnr,
        e.mean_abs,
        e.max_abs
    )?;
    Ok(())
}
