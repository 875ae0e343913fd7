//! Frames with near objects as layered OpenEXR: every channel of every layer
//! [`crate::pipeline::layers::LAYERS`] declares, in one part, tagged as any frame is.

use std::path::Path;

use super::atomic::write_atomic;
use super::image_file::{check_output_folder, exr_header, Tags};
use crate::error::{Error, Result};
use crate::world::Image;

/// A frame with near objects, its channels those of every layer
/// [`crate::pipeline::layers::LAYERS`] declares: `R, G, B, A` (the composite; A is the
/// objects' coverage), `background.R/G/B`, `shadow.R/G/B` (with catchers), `objects.R/G/B/A`
/// (premultiplied), `Z` and `N.X/Y/Z`. Colour and alpha are half float when `tags.encoding.half` says so (values
/// beyond 65504 clamp); `Z` and `N` are always 32-bit float.
pub fn write_layered_exr(
    path: &Path,
    composite: &Image,
    background: &Image,
    objects: &crate::pipeline::objects::ObjectLayers,
    tags: &Tags,
) -> Result<()> {
    check_output_folder(path)?;
    write_atomic(path, |tmp| {
        write_layered(tmp, composite, background, objects, tags).map_err(|e| Error::encode(path, e))
    })
}

fn write_layered(
    tmp: &Path,
    composite: &Image,
    background: &Image,
    objects: &crate::pipeline::objects::ObjectLayers,
    tags: &Tags,
) -> std::result::Result<(), String> {
    use exr::prelude::*;
    let (attributes, encoding) = exr_header(tags)?;
    let half = tags.encoding.half;
    let colour = |v: Vec<f32>| {
        if half {
            FlatSamples::F16(
                v.into_iter()
                    .map(|x| f16::from_f32(x.clamp(-65504.0, 65504.0)))
                    .collect(),
            )
        } else {
            FlatSamples::F32(v)
        }
    };
    use crate::pipeline::layers::{FrameLevels, Samples, LAYERS};
    let levels = FrameLevels {
        composite,
        background,
        objects,
    };
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for layer in LAYERS.iter().filter(|l| (l.present)(&levels)) {
        for (i, &(c, samples)) in layer.channels.iter().enumerate() {
            let values = (layer.fill)(&levels, i);
            let mut channel = AnyChannel::new(
                layer.channel_name(c).as_str(),
                match samples {
                    Samples::Colour | Samples::Coverage => colour(values),
                    Samples::Float => FlatSamples::F32(values),
                },
            );
            channel.quantize_linearly = samples != Samples::Colour;
            list.push(channel);
        }
    }
    let size = (composite.width, composite.height);
    exr::image::Image::from_layer(Layer::new(
        size,
        attributes,
        encoding,
        AnyChannels::sort(list),
    ))
    .write()
    .to_file(tmp)
    .map_err(|e| format!("cannot write OpenEXR: {e}"))?;
    super::exr_order::sort_exr_attributes(tmp)
}
