//! File round trips with a tolerance per format: EXR in every compression the exr crate can
//! write (scan lines and tiles, f32 and f16), the shipped DWAB-compressed HDRIs, Radiance .hdr,
//! and 8-bit PNG's sRGB decode checked against the IEC 61966-2-1 formula.

mod common;

use common::*;
use exr::prelude::*;
use glam::Vec3;
use worldproj::io::image_file::{read_image, write_image, Display, Tonemap};
use worldproj::world::image::Image;

fn test_image() -> Image {
    Image::from_fn(67, 33, |x, y| {
        let t = (x as f32 * 0.37 + y as f32 * 1.3).sin();
        Vec3::new(
            0.5 + 0.5 * t,
            (x * y) as f32 / 200.0,
            if (x + y) % 7 == 0 { 800.0 } else { 0.01 },
        )
    })
}

fn write_exr_with(
    path: &std::path::Path,
    img: &Image,
    compression: Compression,
    tiles: bool,
    half: bool,
) {
    let blocks = if tiles {
        Blocks::Tiles(Vec2(16, 16))
    } else {
        Blocks::ScanLines
    };
    let enc = Encoding {
        compression,
        blocks,
        line_order: LineOrder::Increasing,
    };
    let size = (img.width, img.height);
    if half {
        let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
            let c = img.get(p.x(), p.y());
            (f16::from_f32(c.x), f16::from_f32(c.y), f16::from_f32(c.z))
        });
        exr::image::Image::from_layer(Layer::new(size, LayerAttributes::default(), enc, ch))
            .write()
            .to_file(path)
            .unwrap();
    } else {
        let ch = SpecificChannels::rgb(|p: Vec2<usize>| {
            let c = img.get(p.x(), p.y());
            (c.x, c.y, c.z)
        });
        exr::image::Image::from_layer(Layer::new(size, LayerAttributes::default(), enc, ch))
            .write()
            .to_file(path)
            .unwrap();
    }
}

fn max_rel(a: &Image, b: &Image) -> f32 {
    a.pixels
        .iter()
        .zip(&b.pixels)
        .map(|(p, q)| ((*p - *q).abs() / (q.abs() + Vec3::splat(1e-3))).max_element())
        .fold(0.0, f32::max)
}

#[test]
fn exr_every_writable_compression_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let img = test_image();
    let cases = [
        (Compression::Uncompressed, 0.0),
        (Compression::RLE, 0.0),
        (Compression::ZIP1, 0.0),
        (Compression::ZIP16, 0.0),
        (Compression::PIZ, 0.0),
        (Compression::PXR24, 2e-5), // f32 stored in 24 bits
    ];
    for (compression, tol) in cases {
        for tiles in [false, true] {
            let p = dir.path().join(format!("{compression:?}_{tiles}.exr"));
            write_exr_with(&p, &img, compression, tiles, false);
            let back = read_image(&p).unwrap();
            let e = max_rel(&back, &img);
            assert!(e <= tol, "{compression:?} tiles={tiles}: {e}");
        }
    }
    // Half floats, including the lossy B44 (its 4x4 blocks smear the 800 : 0.01 spikes).
    for (compression, tol) in [
        (Compression::ZIP16, 1e-3),
        (Compression::PIZ, 1e-3),
        (Compression::B44, 0.25),
    ] {
        let p = dir.path().join(format!("half_{compression:?}.exr"));
        write_exr_with(&p, &img, compression, false, true);
        let e = max_rel(&read_image(&p).unwrap(), &img);
        assert!(e <= tol, "half {compression:?}: {e}");
    }
}

#[test]
fn our_exr_output_round_trips_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let img = test_image();
    let p = dir.path().join("ours.exr");
    write_image(&p, &img, &Display::default()).unwrap();
    assert_eq!(read_image(&p).unwrap(), img);
}

#[test]
fn shipped_dwab_hdri_decodes_to_plausible_radiance() {
    let img = read_image(&courtyard()).unwrap();
    assert_eq!((img.width, img.height), (1024, 512));
    let s = img.stats();
    assert_eq!(s.non_finite(), 0);
    assert!(s.max > 10.0, "an outdoor HDRI has a bright sky: {s:?}");
    assert!(s.mean > 0.05 && s.mean < 5.0, "{s:?}");
}

#[test]
fn radiance_hdr_round_trip_within_rgbe_precision() {
    let dir = tempfile::tempdir().unwrap();
    let img = test_image();
    let p = dir.path().join("x.hdr");
    write_image(&p, &img, &Display::default()).unwrap();
    let back = read_image(&p).unwrap();
    // RGBE shares one exponent: each channel is good to 1/256 of the pixel's largest.
    for (a, b) in back.pixels.iter().zip(&img.pixels) {
        let m = b.max_element();
        assert!(
            (*a - *b).abs().max_element() <= m / 128.0 + 1e-6,
            "{a} vs {b}"
        );
    }
}

#[test]
fn png_is_srgb_encoded_on_write_and_decoded_on_read() {
    let dir = tempfile::tempdir().unwrap();
    // Linear 0.214041 is sRGB 0.5 (code 128 after rounding 127.5 up is 128).
    let img = Image::from_fn(8, 2, |x, _| Vec3::splat(x as f32 / 7.0));
    let p = dir.path().join("ramp.png");
    write_image(
        &p,
        &img,
        &Display {
            tonemap: Tonemap::Clamp,
            exposure: 0.0,
        },
    )
    .unwrap();
    let raw = ::image::open(&p).unwrap().to_rgb8();
    for x in 0..8u32 {
        let lin = x as f32 / 7.0;
        let srgb = if lin <= 0.0031308 {
            12.92 * lin
        } else {
            1.055 * lin.powf(1.0 / 2.4) - 0.055
        };
        assert_eq!(
            raw.get_pixel(x, 0).0[0],
            (srgb * 255.0 + 0.5) as u8,
            "x={x}"
        );
    }
    let back = read_image(&p).unwrap();
    for (a, b) in back.pixels.iter().zip(&img.pixels) {
        // One 8-bit step of sRGB, in linear terms, is at most ~0.0089 near white.
        assert!((*a - *b).abs().max_element() < 0.01, "{a} vs {b}");
    }
    // Exposure scales before the curve: -1 stop halves the linear value. Linear 0.4 is sRGB
    // 0.6651, code 170.
    let q = dir.path().join("dim.png");
    write_image(
        &q,
        &Image::from_fn(1, 1, |_, _| Vec3::splat(0.8)),
        &Display {
            tonemap: Tonemap::Clamp,
            exposure: -1.0,
        },
    )
    .unwrap();
    assert_eq!(
        ::image::open(&q).unwrap().to_rgb8().get_pixel(0, 0).0[0],
        170
    );
}
