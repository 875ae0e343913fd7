//! `worldproj compare`: error figures of an image against a reference of the same size.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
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
    /// Fail (exit 1) when the relative RMSE exceeds this, for scripts and CI.
    #[arg(long, value_parser = super::finite_f64)]
    max_rel_rmse: Option<f64>,
}

pub fn run(a: CompareArgs) -> Result<()> {
    let img = read_image(&a.image)?;
    let reference = read_image(&a.reference)?;
    for (path, im) in [(&a.image, &img), (&a.reference, &reference)] {
        let st = im.stats();
        if st.non_finite() > 0 {
            refuse!(
                "{}: holds {} NaN and {} infinite values, which no error figure measures \
                 (`convert` replaces them)",
                path.display(),
                st.nan,
                st.inf
            );
        }
    }
    let e = compare(&img, &reference, a.tonemap)
        .with_context(|| format!("{} against {}", a.image.display(), a.reference.display()))?;
    say!(
        "rel_rmse: {:.6} psnr: {:.2} mean_abs: {:.6} max_abs: {:.6}",
        e.rel_rmse,
        e.psnr,
        e.mean_abs,
        e.max_abs
    )?;
    if let Some(limit) = a.max_rel_rmse {
        if e.rel_rmse > limit {
            bail!(
                "{} against {}: relative RMSE {:.6} is over --max-rel-rmse {limit}",
                a.image.display(),
                a.reference.display(),
                e.rel_rmse
            );
        }
    }
    Ok(())
}
