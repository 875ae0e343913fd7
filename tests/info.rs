//! `worldproj info` reports what an OpenEXR header says (compression, data window, tiling and
//! mip levels, channel types), and the project's own EXR outputs name their projection in a
//! `worldproj:projection` attribute (plus OpenEXR's `envmap` for lat-long maps). Attributes
//! are read back here with the exr crate directly, not through worldproj.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use exr::meta::attribute::{AttributeValue, EnvironmentMap, LevelMode};
use exr::meta::{BlockDescription, MetaData};
use worldproj::io::image_file::{
    read_image, write_image, write_image_tagged, Display, Envmap, Tags, PROJECTION_ATTRIBUTE,
};
use worldproj::world::image::Image;
use worldproj::world::mip::level_sizes;

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// `worldproj info FILE`'s standard output.
fn info(p: &Path) -> String {
    String::from_utf8_lossy(&worldproj_ok(&["info", s(p)]).stdout).into_owned()
}

/// Asserts that `text` has a line equal to `line` (ignoring surrounding spaces and case).
fn assert_line(text: &str, line: &str) {
    assert!(
        text.lines()
            .any(|l| l.trim().eq_ignore_ascii_case(line.trim())),
        "no line {line:?} in:\n{text}"
    );
}

/// The first header of an EXR file, read with the exr crate.
fn header(p: &Path) -> exr::meta::header::Header {
    let meta = MetaData::read_from_file(p, false).unwrap_or_else(|e| panic!("{p:?}: {e}"));
    meta.headers.into_iter().next().expect("a header")
}

/// The `worldproj:projection` string attribute, read with the exr crate.
fn projection_attr(p: &Path) -> Option<String> {
    let h = header(p);
    match h.own_attributes.other.get(PROJECTION_ATTRIBUTE.as_bytes()) {
        Some(AttributeValue::Text(t)) => Some(t.to_string()),
        Some(other) => panic!("{p:?}: {PROJECTION_ATTRIBUTE} is not a string: {other:?}"),
        None => None,
    }
}

fn envmap_attr(p: &Path) -> Option<EnvironmentMap> {
    header(p).own_attributes.environment_map
}

/// Converts the shipped courtyard into `out` with extra arguments.
fn convert(out: &Path, args: &[&str]) {
    let c = courtyard();
    let mut all = vec!["convert", s(&c), s(out)];
    all.extend_from_slice(args);
    worldproj_ok(&all);
}

/// The shipped HDRI is DWAB-compressed (checked with the exr crate), and `info` says so, with
/// its data window, its blocks and its channel types.
#[test]
fn info_describes_the_shipped_dwab_file() {
    let c = courtyard();
    let h = header(&c);
    assert!(
        matches!(h.compression, exr::compression::Compression::DWAB(_)),
        "courtyard.exr is {:?}",
        h.compression
    );
    assert!(matches!(h.blocks, BlockDescription::ScanLines));
    let (w, ht) = (h.layer_size.width(), h.layer_size.height());
    let pos = h.own_attributes.layer_position;
    let types: Vec<String> = h
        .channels
        .list
        .iter()
        .map(|ch| {
            let t = match ch.sample_type {
                exr::meta::attribute::SampleType::F16 => "half",
                exr::meta::attribute::SampleType::F32 => "f32",
                exr::meta::attribute::SampleType::U32 => "u32",
            };
            format!("{} {t}", ch.name)
        })
        .collect();

    let text = info(&c);
    // What `info` printed before stays.
    assert_line(&text, "projection: equirect");
    assert_line(&text, &format!("size: {w}x{ht}"));
    assert!(text.contains("channels: "), "{text}");
    assert!(text.contains("nan: 0"), "{text}");
    let compression = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("compression: "))
        .unwrap_or_else(|| panic!("no compression line in:\n{text}"));
    assert!(
        compression.to_lowercase().starts_with("dwab"),
        "compression {compression:?}"
    );
    assert_line(
        &text,
        &format!(
            "data window: ({}, {}) - ({}, {})",
            pos.x(),
            pos.y(),
            pos.x() + w as i32 - 1,
            pos.y() + ht as i32 - 1
        ),
    );
    assert_line(&text, "data window: (0, 0) - (1023, 511)");
    assert_line(&text, "tiles: none (scan lines)");
    assert_line(&text, &format!("channel types: {}", types.join(", ")));
    // A file not written by worldproj has no projection attribute and no envmap.
    assert!(!text.contains("worldproj:projection"), "{text}");
    assert!(!text.contains("envmap"), "{text}");
}

/// Lat-long, cube (strip, half-cube cross, six files) and lens outputs carry
/// `worldproj:projection`; only the lat-long map carries OpenEXR's `envmap`.
#[test]
fn outputs_name_their_projection() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();

    let e = d.join("latlong.exr");
    convert(&e, &["--to", "equirect", "--width", "128"]);
    assert_eq!(projection_attr(&e).as_deref(), Some("equirect"));
    assert_eq!(envmap_attr(&e), Some(EnvironmentMap::LatitudeLongitude));

    let m = d.join("mercator.exr");
    convert(&m, &["--to", "mercator", "--width", "64"]);
    assert_eq!(projection_attr(&m).as_deref(), Some("mercator"));
    assert_eq!(envmap_attr(&m), None);

    let c = d.join("strip.exr");
    convert(&c, &["--to", "cube", "--layout", "c6x1", "--size", "16"]);
    assert_eq!(projection_attr(&c).as_deref(), Some("cube"));
    // No layout here is OpenEXR's own cube map (see `ProjectionKind::tags`).
    assert_eq!(envmap_attr(&c), None);

    let gl = d.join("strip_gl.exr");
    convert(
        &gl,
        &[
            "--to", "cube", "--layout", "c1x6", "--faces", "gl", "--size", "16",
        ],
    );
    assert_eq!(projection_attr(&gl).as_deref(), Some("cube"));
    assert_eq!(envmap_attr(&gl), None);

    let half = d.join("sky.exr");
    convert(&half, &["--to", "half-cube", "--size", "16"]);
    assert_eq!(projection_attr(&half).as_deref(), Some("half-cube"));

    let six = d.join("six.exr");
    convert(&six, &["--to", "cube", "--layout", "six", "--size", "8"]);
    for f in ["px", "nx", "py", "ny", "pz", "nz"] {
        let p = d.join(format!("six_{f}.exr"));
        assert_eq!(projection_attr(&p).as_deref(), Some("cube"), "{p:?}");
        assert_eq!(envmap_attr(&p), None, "{p:?}");
    }

    for (kind, args) in [
        ("perspective", &["--width", "64"][..]),
        ("fisheye", &["--width", "32"][..]),
        ("dome", &["--width", "32"][..]),
        ("omnimax", &["--width", "32"][..]),
    ] {
        let p = d.join(format!("{kind}.exr"));
        let mut a = vec!["--to", kind];
        a.extend_from_slice(args);
        convert(&p, &a);
        assert_eq!(projection_attr(&p).as_deref(), Some(kind), "{kind}");
        assert_eq!(envmap_attr(&p), None, "{kind}");
    }

    // `info` shows both, and names where the projection came from.
    let text = info(&e);
    assert_line(
        &text,
        "projection: equirect (from the file's worldproj:projection attribute)",
    );
    assert_line(&text, "envmap: latlong");
    assert_line(&text, "compression: rle");
    assert_line(&text, "channel types: B f32, G f32, R f32");
    let text = info(&c);
    assert_line(
        &text,
        "projection: cube (layout c6x1) (from the file's worldproj:projection attribute)",
    );
    assert!(!text.contains("envmap"), "{text}");

    // A PNG has no header attributes; it is written as before.
    let png = d.join("latlong.png");
    convert(&png, &["--to", "equirect", "--width", "64"]);
    assert!(png.is_file());
    assert!(!info(&png).contains("compression"));
}

/// The attribute beats the image shape: a 2:1 perspective frame looks like a lat-long map.
#[test]
fn info_prefers_the_attribute_over_the_shape() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("wide.exr");
    convert(
        &p,
        &[
            "--to",
            "perspective",
            "--width",
            "64",
            "--height",
            "32",
            "--fov",
            "120",
        ],
    );
    assert_eq!(projection_attr(&p).as_deref(), Some("perspective"));
    assert_eq!(envmap_attr(&p), None);
    let text = info(&p);
    assert_line(
        &text,
        "projection: perspective (from the file's worldproj:projection attribute)",
    );
    // Without the attribute, the same pixels are taken for a lat-long map.
    let plain = dir.path().join("plain.exr");
    write_image(&plain, &read_image(&p).unwrap(), &Display::default()).unwrap();
    assert_eq!(projection_attr(&plain), None);
    assert_line(&info(&plain), "projection: equirect");
}

/// Tags change the header only: the pixels read back are identical.
#[test]
fn tags_leave_the_pixels_alone() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = Image::new(8, 4);
    for y in 0..4 {
        for x in 0..8 {
            img.set(
                x,
                y,
                glam::Vec3::new(x as f32 * 0.37, y as f32 - 1.5, 1e4 / (1.0 + x as f32)),
            );
        }
    }
    let plain = dir.path().join("plain.exr");
    let tagged = dir.path().join("tagged.exr");
    write_image(&plain, &img, &Display::default()).unwrap();
    let tags = Tags {
        projection: Some("equirect"),
        envmap: Some(Envmap::LatLong),
        ..Tags::default()
    };
    write_image_tagged(&tagged, &img, &Display::default(), &tags).unwrap();
    let (a, b) = (read_image(&plain).unwrap(), read_image(&tagged).unwrap());
    assert_eq!(a.pixels, img.pixels);
    assert_eq!(b.pixels, img.pixels);
    assert_eq!(projection_attr(&plain), None);
    assert_eq!(envmap_attr(&plain), None);
    assert_eq!(projection_attr(&tagged).as_deref(), Some("equirect"));
    assert_eq!(
        envmap_attr(&tagged),
        Some(EnvironmentMap::LatitudeLongitude)
    );
    // The header matches otherwise: same compression and blocks.
    let (ha, hb) = (header(&plain), header(&tagged));
    assert_eq!(ha.compression, hb.compression);
    assert_eq!(ha.blocks, hb.blocks);
}

/// A prepared world's faces are tiled mip-maps; `info` gives the tile size and the number of
/// levels (sizes halve, rounding up, down to 1).
#[test]
fn info_reports_tiles_and_mip_levels_of_a_prepared_world() {
    let dir = tempfile::tempdir().unwrap();
    let c = courtyard();
    // 64: 64 32 16 8 4 2 1; 40: 40 20 10 5 3 2 1 (rounding down would give six).
    for (n, levels) in [(64usize, 7usize), (40, 7)] {
        let out = dir.path().join(format!("world{n}.exr"));
        let size = n.to_string();
        worldproj_ok(&["prepare", s(&c), s(&out), "--size", &size]);
        let face: PathBuf = dir.path().join(format!("world{n}_px.exr"));
        assert_eq!(level_sizes(n).len(), levels, "sizes {:?}", level_sizes(n));
        // The exr crate agrees that the file is a mip-map.
        let h = header(&face);
        match h.blocks {
            BlockDescription::Tiles(t) => assert_eq!(t.level_mode, LevelMode::MipMap),
            b => panic!("{face:?} is not tiled: {b:?}"),
        }
        let text = info(&face);
        assert_line(&text, "projection: cube (layout six)");
        assert_line(&text, "compression: zip");
        assert_line(
            &text,
            &format!("data window: (0, 0) - ({}, {})", n - 1, n - 1),
        );
        assert_line(
            &text,
            &format!("tiles: 64x64, mip levels {levels} (level sizes rounded up)"),
        );
        assert_line(&text, "channel types: B f32, G f32, R f32");
        // Every face is described.
        assert_eq!(text.matches("mip levels").count(), 6, "{text}");
    }
}

/// A rendered frame names the shot's lens as its projection.
#[test]
fn rendered_frames_name_the_lens() {
    let dir = tempfile::tempdir().unwrap();
    let world = courtyard();
    for (name, lens, kind) in [
        ("pan", "Perspective(fov: 65)", "perspective"),
        ("fish", "Fisheye(fov: 180)", "fisheye"),
    ] {
        let shot = dir.path().join(format!("{name}.ron"));
        std::fs::write(
            &shot,
            format!(
                r#"Shot(
    name: "{name}",
    world: File(path: "{}", projection: equirect),
    camera: (
        lens: {lens},
        keys: [
            (frame: 1, yaw: 0, pitch: 0),
            (frame: 24, yaw: -60, pitch: 6),
        ],
        rotation: squad,
    ),
    resolution: (64, 36),
    frames: (1, 24),
    output: "out/{{shot}}/{{shot}}.{{frame:04}}.exr",
    preview: (output: "out/{{shot}}/preview/{{shot}}.{{frame:04}}.png", tonemap: aces, exposure: 0),
    filter: bilinear,
)
"#,
                world.display()
            ),
        )
        .unwrap();
        let out = dir.path().join(format!("frames_{name}"));
        worldproj_ok(&[
            "render",
            s(&shot),
            "--frames",
            "1",
            "--out",
            s(&out),
            "--no-progress-bar",
        ]);
        let frame = out.join(format!("{name}.0001.exr"));
        assert!(frame.is_file(), "no frame {frame:?}");
        assert_eq!(projection_attr(&frame).as_deref(), Some(kind), "{name}");
        assert_eq!(envmap_attr(&frame), None, "{name}");
        assert!(out.join(format!("{name}.0001.png")).is_file());
        assert_line(
            &info(&frame),
            &format!("projection: {kind} (from the file's worldproj:projection attribute)"),
        );
    }
}
