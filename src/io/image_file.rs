//! Reading and writing images: OpenEXR (linear), Radiance .hdr (linear), PNG and JPEG (sRGB).
//!
//! Every read checks the size in the file's header against [`check_size`] before decoding the
//! pixels, and every write goes through [`super::atomic`], so a failed or interrupted write
//! never leaves a partial output.

use std::path::Path;

use glam::Vec3;

use super::atomic::write_atomic;
use crate::error::{Error, Result};
use crate::world::image::{check_size, Image};

/// File formats, chosen from the file extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Exr,
    Hdr,
    Png,
    Jpeg,
}

impl Format {
    pub fn of_path(path: &Path) -> Result<Format> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("exr") => Ok(Format::Exr),
            Some("hdr") => Ok(Format::Hdr),
            Some("png") => Ok(Format::Png),
            Some("jpg") | Some("jpeg") => Ok(Format::Jpeg),
            _ => Err(Error::decode(
                path,
                "unknown image type: expected .exr, .hdr, .png, .jpg or .jpeg",
            )),
        }
    }
}

/// The tone curves of 8-bit output, defined with the images (the error figures of
/// `validation::metrics` use them too, and validation uses no io).
pub use crate::world::image::Tonemap;

/// How an image is turned into 8-bit display values.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Display {
    pub tonemap: Tonemap,
    /// Exposure in stops, applied before the tone curve.
    pub exposure: f32,
}

impl Default for Display {
    fn default() -> Self {
        Display {
            tonemap: Tonemap::Clamp,
            exposure: 0.0,
        }
    }
}

impl Display {
    /// Linear value to an 8-bit sRGB code.
    pub fn encode(&self, x: f32) -> u8 {
        let t = self.tonemap.apply(x * self.exposure.exp2());
        encode_srgb8(t)
    }
}

/// The linear values at which the 8-bit sRGB code steps up: code k starts at
/// `SRGB8_STEPS[k - 1]`. Built once; encoding is then an exact 8-step search, not a `powf`.
fn srgb8_steps() -> &'static [f32; 255] {
    static STEPS: std::sync::OnceLock<[f32; 255]> = std::sync::OnceLock::new();
    STEPS.get_or_init(|| {
        std::array::from_fn(|k| {
            // Code k + 1 begins where srgb * 255 + 0.5 reaches k + 1; bisect for that value.
            let target = (k as f32 + 0.5) / 255.0;
            let (mut lo, mut hi) = (0.0f32, 1.0f32);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if srgb_from_linear(mid) < target {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            hi
        })
    })
}

/// A linear value in [0, 1] to its 8-bit sRGB code (rounded to nearest).
pub fn encode_srgb8(t: f32) -> u8 {
    let steps = srgb8_steps();
    steps.partition_point(|&s| s <= t) as u8
}

/// The sRGB transfer function (IEC 61966-2-1), both ways, on [0, 1].
pub fn srgb_from_linear(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

pub fn linear_from_srgb(x: f32) -> f32 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Image width and height from the file's header, without decoding the pixels.
pub fn read_dimensions(path: &Path) -> Result<(usize, usize)> {
    if !path.exists() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        ));
    }
    if path.is_dir() {
        return Err(Error::decode(path, "is a folder, not an image file"));
    }
    match Format::of_path(path)? {
        Format::Exr => {
            let meta = exr::meta::MetaData::read_from_file(path, false)
                .map_err(|e| Error::decode(path, format!("not a readable OpenEXR file: {e}")))?;
            let header = meta
                .headers
                .first()
                .ok_or_else(|| Error::decode(path, "OpenEXR file has no layers"))?;
            Ok((header.layer_size.width(), header.layer_size.height()))
        }
        _ => {
            let reader = ::image::ImageReader::open(path)
                .map_err(|e| Error::io(path, e))?
                .with_guessed_format()
                .map_err(|e| Error::io(path, e))?;
            let (w, h) = reader
                .into_dimensions()
                .map_err(|e| Error::decode(path, format!("not a readable image: {e}")))?;
            Ok((w as usize, h as usize))
        }
    }
}

/// Reads an image as linear RGB. Alpha, if any, is dropped; 8-bit and 16-bit PNG and JPEG are
/// sRGB-decoded.
pub fn read_image(path: &Path) -> Result<Image> {
    let (w, h) = read_dimensions(path)?;
    check_size(&format!("{}", path.display()), w as u64, h as u64)?;
    match Format::of_path(path)? {
        Format::Exr => read_exr(path),
        Format::Hdr | Format::Png | Format::Jpeg => read_with_image_crate(path),
    }
}

/// Which channels of an OpenEXR file make the image: plain R, G, B (the first part that has
/// them), else the one channel group (a layer's `NAME.R`, `NAME.G`, `NAME.B`, in any part)
/// that has them, else one luminance group (`Y`, read as grey).
enum ExrPick {
    Rgb,
    /// Part index and the full names of the three channels (the same name three times for Y).
    Group(usize, [String; 3]),
}

/// Chooses [`ExrPick`] from the header, or says which channels the file has and which it
/// wanted.
fn pick_exr_channels(path: &Path) -> Result<ExrPick> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| Error::decode(path, format!("not a readable OpenEXR file: {e}")))?;
    let names: Vec<Vec<String>> = meta
        .headers
        .iter()
        .map(|h| h.channels.list.iter().map(|c| c.name.to_string()).collect())
        .collect();
    let has = |part: &[String], n: &str| part.iter().any(|c| c == n);
    if names
        .iter()
        .any(|p| ["R", "G", "B"].iter().all(|c| has(p, c)))
    {
        return Ok(ExrPick::Rgb);
    }
    // Channel groups: the text before the last '.' ("" for plain names), per part.
    let mut rgb = vec![];
    let mut grey = vec![];
    for (i, part) in names.iter().enumerate() {
        let mut prefixes: Vec<&str> = part
            .iter()
            .map(|c| c.rsplit_once('.').map_or("", |(p, _)| p))
            .collect();
        prefixes.sort_unstable();
        prefixes.dedup();
        for p in prefixes {
            let full = |c: &str| {
                if p.is_empty() {
                    c.to_string()
                } else {
                    format!("{p}.{c}")
                }
            };
            if ["R", "G", "B"].iter().all(|c| has(part, &full(c))) {
                rgb.push((i, p.to_string(), [full("R"), full("G"), full("B")]));
            } else if has(part, &full("Y")) {
                grey.push((i, p.to_string(), [full("Y"), full("Y"), full("Y")]));
            }
        }
    }
    let all: Vec<String> = names.concat();
    let listed = all.join(", ");
    for (found, what) in [(&rgb, "colour layers"), (&grey, "luminance layers")] {
        match found.as_slice() {
            [] => {}
            [(i, _, ch)] => return Ok(ExrPick::Group(*i, ch.clone())),
            many => {
                let layers: Vec<&str> = many.iter().map(|(_, p, _)| p.as_str()).collect();
                return Err(Error::decode(
                    path,
                    format!(
                        "holds several {what} ({}) and no plain R, G, B: which one is the \
                         world is ambiguous; write the one wanted to a file of its own",
                        layers.join(", ")
                    ),
                ));
            }
        }
    }
    Err(Error::decode(
        path,
        format!(
            "has channels {listed}; wanted R, G, B (or a layer's NAME.R, NAME.G, NAME.B, or Y)"
        ),
    ))
}

fn read_exr(path: &Path) -> Result<Image> {
    if let ExrPick::Group(part, channels) = pick_exr_channels(path)? {
        return read_exr_group(path, part, &channels);
    }
    let img = exr::prelude::read_first_rgba_layer_from_file(
        path,
        |size, _| Image::new(size.width(), size.height()),
        |img: &mut Image, pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            img.set(pos.x(), pos.y(), Vec3::new(r, g, b))
        },
    )
    .map_err(|e| Error::decode(path, format!("cannot decode OpenEXR: {e}")))?;
    Ok(img.layer_data.channel_data.pixels)
}

/// Reads three channels (by full name) of part `part` as R, G, B.
fn read_exr_group(path: &Path, part: usize, channels: &[String; 3]) -> Result<Image> {
    let (w, h, [r, g, b]) = exr_channels(path, part, channels)
        .map_err(|e| Error::decode(path, format!("cannot decode OpenEXR: {e}")))?;
    check_size(&path.display().to_string(), w as u64, h as u64)?;
    let mut img = Image::new(w, h);
    for (i, p) in img.pixels.iter_mut().enumerate() {
        *p = Vec3::new(r[i], g[i], b[i]);
    }
    Ok(img)
}

/// The size of part `part` and its channels `names`, as f32.
fn exr_channels(
    path: &Path,
    part: usize,
    names: &[String; 3],
) -> std::result::Result<(usize, usize, [Vec<f32>; 3]), String> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_file(path)
        .map_err(|e| e.to_string())?;
    let layer = image
        .layer_data
        .get(part)
        .ok_or("the part vanished while reading")?;
    let (w, h) = (layer.size.width(), layer.size.height());
    let samples = |name: &str| -> std::result::Result<Vec<f32>, String> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .ok_or_else(|| format!("channel {name} vanished while reading"))?;
        Ok((0..w * h)
            .map(|i| c.sample_data.value_by_flat_index(i).to_f32())
            .collect())
    };
    Ok((
        w,
        h,
        [
            samples(&names[0])?,
            samples(&names[1])?,
            samples(&names[2])?,
        ],
    ))
}

fn read_with_image_crate(path: &Path) -> Result<Image> {
    let dynimg = ::image::ImageReader::open(path)
        .map_err(|e| Error::io(path, e))?
        .with_guessed_format()
        .map_err(|e| Error::io(path, e))?
        .decode()
        .map_err(|e| Error::decode(path, format!("cannot decode image: {e}")))?;
    let linear = matches!(
        dynimg,
        ::image::DynamicImage::ImageRgb32F(_) | ::image::DynamicImage::ImageRgba32F(_)
    );
    let rgb = dynimg.to_rgb32f();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let decode = |c: f32| if linear { c } else { linear_from_srgb(c) };
    let pixels = rgb
        .pixels()
        .map(|p| Vec3::new(decode(p.0[0]), decode(p.0[1]), decode(p.0[2])))
        .collect();
    Ok(Image {
        width: w,
        height: h,
        pixels,
    })
}

/// The name of the string attribute in which the project's OpenEXR outputs name their
/// projection (the names users write: `equirect`, `cube`, `perspective` ...).
pub const PROJECTION_ATTRIBUTE: &str = "worldproj:projection";

/// Values of OpenEXR's standard `envmap` attribute (`ImfEnvmap.h`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Envmap {
    /// `ENVMAP_LATLONG` (0): a latitude-longitude map.
    LatLong,
    /// `ENVMAP_CUBE` (1): six faces stacked vertically, +X -X +Y -Y +Z -Z, each as seen from
    /// the cube centre.
    Cube,
}

impl Envmap {
    /// The name OpenEXR's tools print for the value.
    pub fn name(self) -> &'static str {
        match self {
            Envmap::LatLong => "latlong",
            Envmap::Cube => "cube",
        }
    }
}

/// How an OpenEXR output stores its pixels: the compression, and half or 32-bit float
/// channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ExrEncoding {
    pub compression: ExrCompression,
    /// 16-bit float channels: values beyond the largest half, 65504, are clamped to it.
    pub half: bool,
}

impl ExrEncoding {
    /// 32-bit float with RLE: what `convert` and `prepare` write (worlds keep full precision).
    pub const FLOAT_RLE: ExrEncoding = ExrEncoding {
        compression: ExrCompression::Rle,
        half: false,
    };
    /// Half float with ZIP: what compositing pipelines write for beauty, the frames' default.
    pub const HALF_ZIP: ExrEncoding = ExrEncoding {
        compression: ExrCompression::Zip,
        half: true,
    };
}

impl Default for ExrEncoding {
    fn default() -> Self {
        ExrEncoding::FLOAT_RLE
    }
}

/// An OpenEXR compression an output can be written with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ExrCompression {
    None,
    Rle,
    Zip,
    Piz,
    Dwaa,
}

crate::named!(ExrCompression {
    None => "none": "uncompressed",
    Rle => "rle": "run-length (lossless, fast; little gain on float noise)",
    Zip => "zip": "zlib over 16 scan lines (lossless)",
    Piz => "piz": "wavelet and Huffman (lossless; best on grainy images)",
    Dwaa => "dwaa": "DCT over 32 scan lines (lossy, smallest)",
});

/// Header of an OpenEXR output: its attributes and encoding; other formats ignore it.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Tags {
    /// How the pixels are stored.
    pub encoding: ExrEncoding,
    /// Written as the [`PROJECTION_ATTRIBUTE`] string attribute.
    pub projection: Option<&'static str>,
    /// Written as OpenEXR's `envmap` attribute.
    pub envmap: Option<Envmap>,
    /// Which shot's frame this is, for a render's frames.
    pub stamp: Option<Stamp>,
}

/// A rendered frame's identity, written as the string attributes `worldproj:shot` and
/// `worldproj:settings` and the integer attribute `worldproj:frame`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Stamp {
    /// The shot's name.
    pub shot: String,
    pub frame: i64,
    /// The shot's settings fingerprint (`scheduler::keys::settings_fingerprint`).
    pub settings: String,
}

const SHOT_ATTRIBUTE: &str = "worldproj:shot";
const FRAME_ATTRIBUTE: &str = "worldproj:frame";
const SETTINGS_ATTRIBUTE: &str = "worldproj:settings";

/// Writes an image atomically; the format comes from the extension. EXR is written as 32-bit
/// float RGB with RLE compression; PNG and JPEG go through `display`.
pub fn write_image(path: &Path, img: &Image, display: &Display) -> Result<()> {
    write_image_tagged(path, img, display, &Tags::default())
}

/// An error naming `path`'s folder when it does not exist (outputs never make folders).
pub(super) fn check_output_folder(path: &Path) -> Result<()> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) if !dir.is_dir() => Err(Error::io(
            dir,
            std::io::Error::new(std::io::ErrorKind::NotFound, "output folder does not exist"),
        )),
        _ => Ok(()),
    }
}

/// [`write_image`], with `tags` in the header of an EXR output.
pub fn write_image_tagged(path: &Path, img: &Image, display: &Display, tags: &Tags) -> Result<()> {
    let format = Format::of_path(path)?;
    check_output_folder(path)?;
    write_atomic(path, |tmp| {
        encode_image_tagged(tmp, path, format, img, display, tags)
    })
}

/// Encodes `img` as `format` into the file `to`, which is written in place (callers manage
/// temporaries: see [`super::atomic`]); errors name `dest`, the file the user asked for.
pub fn encode_image(
    to: &Path,
    dest: &Path,
    format: Format,
    img: &Image,
    display: &Display,
) -> Result<()> {
    encode_image_tagged(to, dest, format, img, display, &Tags::default())
}

/// [`encode_image`], with `tags` in the header of an EXR output.
pub fn encode_image_tagged(
    to: &Path,
    dest: &Path,
    format: Format,
    img: &Image,
    display: &Display,
    tags: &Tags,
) -> Result<()> {
    let create = || std::fs::File::create(to).map_err(|e| Error::io(dest, e));
    match format {
        Format::Exr => write_exr(to, img, tags).map_err(|e| Error::encode(dest, e)),
        Format::Hdr => {
            let data: Vec<::image::Rgb<f32>> = img
                .pixels
                .iter()
                .map(|p| ::image::Rgb(p.to_array()))
                .collect();
            ::image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(create()?))
                .encode(&data, img.width, img.height)
                .map_err(|e| Error::encode(dest, format!("cannot write .hdr: {e}")))
        }
        Format::Png | Format::Jpeg => {
            let bytes: Vec<u8> = img
                .pixels
                .iter()
                .flat_map(|p| p.to_array().map(|c| display.encode(c)))
                .collect();
            let buf = ::image::RgbImage::from_raw(img.width as u32, img.height as u32, bytes)
                .ok_or_else(|| Error::invalid("image buffer size mismatch"))?;
            let w = std::io::BufWriter::new(create()?);
            let encoded = if format == Format::Png {
                use ::image::codecs::png::{CompressionType, FilterType, PngEncoder};
                buf.write_with_encoder(PngEncoder::new_with_quality(
                    w,
                    CompressionType::Fast,
                    FilterType::Adaptive,
                ))
            } else {
                buf.write_with_encoder(::image::codecs::jpeg::JpegEncoder::new_with_quality(w, 92))
            };
            encoded.map_err(|e| Error::encode(dest, format!("cannot write image: {e}")))
        }
    }
}

/// The header attributes and encoding `tags` ask for.
pub(super) fn exr_header(
    tags: &Tags,
) -> std::result::Result<(exr::prelude::LayerAttributes, exr::prelude::Encoding), String> {
    use exr::meta::attribute::EnvironmentMap;
    use exr::prelude::*;
    let mut attributes = LayerAttributes::default();
    if let Some(name) = tags.projection {
        attributes.other.insert(
            Text::from(PROJECTION_ATTRIBUTE),
            AttributeValue::Text(utf8_text(name)),
        );
    }
    if let Some(st) = &tags.stamp {
        let frame = i32::try_from(st.frame)
            .map_err(|_| format!("frame {} does not fit OpenEXR's integer", st.frame))?;
        for (name, value) in [
            (SHOT_ATTRIBUTE, AttributeValue::Text(utf8_text(&st.shot))),
            (FRAME_ATTRIBUTE, AttributeValue::I32(frame)),
            (
                SETTINGS_ATTRIBUTE,
                AttributeValue::Text(utf8_text(&st.settings)),
            ),
        ] {
            attributes.other.insert(Text::from(name), value);
        }
    }
    attributes.environment_map = tags.envmap.map(|e| match e {
        Envmap::LatLong => EnvironmentMap::LatitudeLongitude,
        Envmap::Cube => EnvironmentMap::Cube,
    });
    let encoding = Encoding {
        compression: match tags.encoding.compression {
            ExrCompression::None => Compression::Uncompressed,
            ExrCompression::Rle => Compression::RLE,
            ExrCompression::Zip => Compression::ZIP16,
            ExrCompression::Piz => Compression::PIZ,
            ExrCompression::Dwaa => Compression::DWAA(None),
        },
        blocks: Blocks::ScanLines,
        line_order: LineOrder::Increasing,
    };
    Ok((attributes, encoding))
}

/// A string attribute's value as its UTF-8 bytes. OpenEXR's strings are bytes, and UTF-8 is
/// what OpenEXR's own tools write and read; the `exr` crate's `Text::new_or_none` would
/// write Latin-1 instead, and refuse anything beyond it.
fn utf8_text(s: &str) -> exr::prelude::Text {
    exr::prelude::Text::from_slice_unchecked(s.as_bytes())
}

/// A string attribute read back: UTF-8 (as written by [`utf8_text`] and OpenEXR's tools),
/// or, for bytes that are not, Latin-1 (what older writers meant by a byte string).
fn text_of(t: &exr::prelude::Text) -> String {
    match std::str::from_utf8(t.bytes()) {
        Ok(s) => s.to_string(),
        Err(_) => t.bytes().iter().map(|&b| b as char).collect(),
    }
}

fn write_exr(tmp: &Path, img: &Image, tags: &Tags) -> std::result::Result<(), String> {
    use exr::prelude::*;
    let (attributes, encoding) = exr_header(tags)?;
    let size = (img.width, img.height);
    let written = if tags.encoding.half {
        let half = |v: f32| f16::from_f32(v.clamp(-65504.0, 65504.0));
        let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = img.get(pos.x(), pos.y());
            (half(p.x), half(p.y), half(p.z))
        });
        exr::image::Image::from_layer(Layer::new(size, attributes, encoding, channels))
            .write()
            .to_file(tmp)
    } else {
        let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = img.get(pos.x(), pos.y());
            (p.x, p.y, p.z)
        });
        exr::image::Image::from_layer(Layer::new(size, attributes, encoding, channels))
            .write()
            .to_file(tmp)
    };
    written.map_err(|e| format!("cannot write OpenEXR: {e}"))?;
    super::exr_order::sort_exr_attributes(tmp)
}

/// How an OpenEXR file stores its pixels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExrBlocks {
    ScanLines,
    Tiles {
        width: usize,
        height: usize,
        levels: ExrLevels,
        /// Whether level sizes round up (else down) when halved.
        round_up: bool,
    },
}

/// The resolution levels of a tiled OpenEXR file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExrLevels {
    One,
    /// A mip-map with this many levels.
    Mip(usize),
    /// A rip-map with this many levels across and down.
    Rip(usize, usize),
}

/// What the header of an OpenEXR file says (its first part, for multi-part files).
#[derive(Clone, Debug, PartialEq)]
pub struct ExrHeader {
    /// Number of parts (layers) in the file.
    pub parts: usize,
    /// The compression, named as OpenEXR names it (`none`, `rle`, `zips`, `zip`, `piz`,
    /// `pxr24`, `b44`, `b44a`, `dwaa`, `dwab`, `htj2k32`, `htj2k256`).
    pub compression: &'static str,
    /// The DWAA / DWAB compression level, where the file gives one.
    pub compression_level: Option<f32>,
    /// The data window, OpenEXR's inclusive (x min, y min, x max, y max).
    pub data_window: (i64, i64, i64, i64),
    pub blocks: ExrBlocks,
    /// Channel names and sample types (`half`, `f32`, `u32`).
    pub channels: Vec<(String, &'static str)>,
    /// The [`PROJECTION_ATTRIBUTE`] string, if the file has one.
    pub projection: Option<String>,
    /// OpenEXR's `envmap` attribute, if present.
    pub envmap: Option<Envmap>,
    /// A rendered frame's identity, if the file has all three of its attributes.
    pub stamp: Option<Stamp>,
}

/// OpenEXR's name for a compression method (as `exrheader` prints it).
fn compression_name(c: exr::compression::Compression) -> (&'static str, Option<f32>) {
    use exr::compression::Compression::*;
    match c {
        Uncompressed => ("none", None),
        RLE => ("rle", None),
        ZIP1 => ("zips", None),
        ZIP16 => ("zip", None),
        PIZ => ("piz", None),
        PXR24 => ("pxr24", None),
        B44 => ("b44", None),
        B44A => ("b44a", None),
        DWAA(level) => ("dwaa", level),
        DWAB(level) => ("dwab", level),
        HTJ2K32 => ("htj2k32", None),
        HTJ2K256 => ("htj2k256", None),
    }
}

/// Reads the header of an OpenEXR file (no pixels).
pub fn read_exr_header(path: &Path) -> Result<ExrHeader> {
    use exr::math::RoundingMode;
    use exr::meta::attribute::{AttributeValue, EnvironmentMap, LevelMode, SampleType};
    use exr::meta::{compute_level_count, BlockDescription};
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .map_err(|e| Error::decode(path, format!("not a readable OpenEXR file: {e}")))?;
    let h = meta
        .headers
        .first()
        .ok_or_else(|| Error::decode(path, "OpenEXR file has no layers"))?;
    let (compression, compression_level) = compression_name(h.compression);
    let pos = h.own_attributes.layer_position;
    let (w, ht) = (h.layer_size.width() as i64, h.layer_size.height() as i64);
    let (x0, y0) = (pos.x() as i64, pos.y() as i64);
    let blocks = match h.blocks {
        BlockDescription::ScanLines => ExrBlocks::ScanLines,
        BlockDescription::Tiles(t) => {
            let round = t.rounding_mode;
            let (lw, lh) = (h.layer_size.width(), h.layer_size.height());
            ExrBlocks::Tiles {
                width: t.tile_size.width(),
                height: t.tile_size.height(),
                levels: match t.level_mode {
                    LevelMode::Singular => ExrLevels::One,
                    LevelMode::MipMap => ExrLevels::Mip(compute_level_count(round, lw.max(lh))),
                    LevelMode::RipMap => ExrLevels::Rip(
                        compute_level_count(round, lw),
                        compute_level_count(round, lh),
                    ),
                },
                round_up: round == RoundingMode::Up,
            }
        }
    };
    let channels = h
        .channels
        .list
        .iter()
        .map(|c| {
            let ty = match c.sample_type {
                SampleType::F16 => "half",
                SampleType::F32 => "f32",
                SampleType::U32 => "u32",
            };
            (c.name.to_string(), ty)
        })
        .collect();
    let attr = |name: &str| {
        [&h.own_attributes.other, &h.shared_attributes.other]
            .into_iter()
            .find_map(|attrs| attrs.get(name.as_bytes()))
    };
    let text = |name: &str| match attr(name) {
        Some(AttributeValue::Text(t)) => Some(text_of(t)),
        _ => None,
    };
    let projection = text(PROJECTION_ATTRIBUTE);
    let stamp = match (
        text(SHOT_ATTRIBUTE),
        attr(FRAME_ATTRIBUTE),
        text(SETTINGS_ATTRIBUTE),
    ) {
        (Some(shot), Some(AttributeValue::I32(frame)), Some(settings)) => Some(Stamp {
            shot,
            frame: *frame as i64,
            settings,
        }),
        _ => None,
    };
    let envmap = h.own_attributes.environment_map.map(|e| match e {
        EnvironmentMap::LatitudeLongitude => Envmap::LatLong,
        EnvironmentMap::Cube => Envmap::Cube,
    });
    Ok(ExrHeader {
        parts: meta.headers.len(),
        compression,
        compression_level,
        data_window: (x0, y0, x0 + w - 1, y0 + ht - 1),
        blocks,
        channels,
        projection,
        envmap,
        stamp,
    })
}

/// Channel names of an image file (EXR channel names; R,G,B[,A] or Y[,A] for other formats).
pub fn channel_names(path: &Path) -> Result<Vec<String>> {
    read_dimensions(path)?;
    match Format::of_path(path)? {
        Format::Exr => {
            let meta = exr::meta::MetaData::read_from_file(path, false)
                .map_err(|e| Error::decode(path, format!("not a readable OpenEXR file: {e}")))?;
            Ok(meta.headers[0]
                .channels
                .list
                .iter()
                .map(|c| c.name.to_string())
                .collect())
        }
        Format::Hdr => Ok(vec!["R".into(), "G".into(), "B".into()]),
        _ => {
            let reader = ::image::ImageReader::open(path)
                .map_err(|e| Error::io(path, e))?
                .with_guessed_format()
                .map_err(|e| Error::io(path, e))?;
            let dec = reader
                .into_decoder()
                .map_err(|e| Error::decode(path, format!("not a readable image: {e}")))?;
            use ::image::ImageDecoder;
            let n = dec.color_type().channel_count();
            let names: &[&str] = match n {
                1 => &["Y"],
                2 => &["Y", "A"],
                3 => &["R", "G", "B"],
                _ => &["R", "G", "B", "A"],
            };
            Ok(names.iter().map(|s| s.to_string()).collect())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table-driven encoder gives the same codes as the formula, everywhere.
    #[test]
    fn srgb8_table_matches_the_formula() {
        let direct = |t: f32| (srgb_from_linear(t) * 255.0 + 0.5).clamp(0.0, 255.0) as u8;
        let mut mismatches = 0;
        for i in 0..=200_000 {
            let t = i as f32 / 200_000.0;
            if encode_srgb8(t) != direct(t) {
                // Only values within float rounding of a step boundary may differ.
                let k = encode_srgb8(t).max(direct(t)) as usize;
                let step = srgb8_steps()[k - 1];
                assert!(
                    (t - step).abs() < 1e-6,
                    "t={t} table {} formula {}",
                    encode_srgb8(t),
                    direct(t)
                );
                mismatches += 1;
            }
        }
        assert!(mismatches < 10, "{mismatches}");
        assert_eq!(encode_srgb8(0.0), 0);
        assert_eq!(encode_srgb8(1.0), 255);
        assert_eq!(encode_srgb8(0.5), direct(0.5));
    }

    #[test]
    fn srgb_round_trip_and_tone_curves() {
        for i in 0..=100 {
            let x = i as f32 / 100.0;
            assert!((linear_from_srgb(srgb_from_linear(x)) - x).abs() < 1e-5);
        }
        // Reference points: sRGB 0.5 is linear 0.21404; Reinhard maps 1 to 1/2.
        assert!((linear_from_srgb(0.5) - 0.214_04).abs() < 1e-4);
        assert_eq!(Tonemap::Reinhard.apply(1.0), 0.5);
        assert_eq!(Tonemap::Clamp.apply(7.0), 1.0);
        assert_eq!(Tonemap::Aces.apply(f32::NAN), 0.0);
        assert!(Tonemap::Aces.apply(1e6) <= 1.0 && Tonemap::Aces.apply(0.18) > 0.1);
    }
}
