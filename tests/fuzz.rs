//! Property-based fuzzing of what reads user input: the shot parser, the frame-range parser,
//! the image readers (real files with bytes flipped, cut short or inserted) and cube-layout
//! detection. Each must answer with a value or an error that names its input, never panic,
//! and never allocate past the stated limits (a header that claims a huge image is refused
//! before its pixels are allocated). Bounded: `PROPTEST_CASES` (default per test below)
//! sets how many inputs each tries, so CI's time stays fixed.

mod common;

use std::path::Path;

use common::{courtyard, proptest_config};
use proptest::prelude::*;
use worldproj::io::image_file::{read_image, write_image, Display};
use worldproj::io::layout::{detect, Shape};
use worldproj::io::shot::Shot;
use worldproj::pipeline::frames::{parse_frames, MAX_FRAMES};
use worldproj::world::image::Image;

/// A valid shot that touches most fields (the world file is the shipped HDRI).
fn valid_shot() -> String {
    let world = courtyard().to_string_lossy().replace('\\', "/");
    format!(
        "(\n    name: \"fuzz\",\n    world: File(path: \"{world}\", projection: equirect),\n    \
         camera: (\n        lens: Fisheye(model: equisolid, fov: 180),\n        rotation: \
         slerp,\n        keys: [\n            (frame: 1, yaw: 0, pitch: 5, position: (0, 1, \
         0)),\n            (frame: 12, yaw: -90, roll: 10, fov: 150),\n        ],\n    ),\n    \
         resolution: (64, 64),\n    frames: (1, 12),\n    output: \"out/f_{{frame:04}}.exr\",\n    \
         preview: (output: \"out/f_{{frame:04}}.png\", tonemap: aces, exposure: -1),\n    \
         filter: ewa,\n    bake_size: 256,\n    shutter: (angle: 180, curve: triangle),\n)\n"
    )
}

/// Edits of a text: (position as a fraction, what to do, a replacement).
fn edits() -> impl Strategy<Value = Vec<(f64, u8, String)>> {
    let tokens = prop_oneof![
        Just(String::new()),
        "[-0-9.e]{1,12}".prop_map(|s| s),
        Just("1e308".to_string()),
        Just("-1e308".to_string()),
        Just("inf".to_string()),
        Just("NaN".to_string()),
        Just("99999999999999999999".to_string()),
        "[(),:\\[\\]\"a-z_ ]{1,6}".prop_map(|s| s),
        Just("\u{0}\u{feff}é".to_string()),
    ];
    prop::collection::vec((0.0f64..1.0, 0u8..3, tokens), 1..6)
}

fn apply(text: &str, edits: &[(f64, u8, String)]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for (at, op, token) in edits {
        let i = ((*at * chars.len() as f64) as usize).min(chars.len());
        let end = (i + token.chars().count().max(1)).min(chars.len());
        match op {
            0 => {
                chars.splice(i..i, token.chars());
            }
            1 => {
                chars.drain(i..end);
            }
            _ => {
                chars.splice(i..end, token.chars());
            }
        }
    }
    chars.into_iter().collect()
}

proptest! {
    #![proptest_config(proptest_config(1024))]

    /// A shot with characters inserted, deleted or replaced (numbers at the extremes of f64,
    /// NaN, huge integers, punctuation, non-ASCII): a shot or an error at line:column of this
    /// file, never a panic.
    #[test]
    fn mutated_shots_parse_or_fail_cleanly(e in edits()) {
        let path = Path::new("/fuzz/shot.ron");
        let text = apply(&valid_shot(), &e);
        let r = std::panic::catch_unwind(|| Shot::parse(path, &text));
        prop_assert!(r.is_ok(), "panicked on:\n{text}");
        if let Ok(Err(err)) = r {
            let msg = err.to_string();
            prop_assert!(msg.contains("/fuzz/shot.ron"), "{msg}");
        }
    }

    /// Frame ranges from their own alphabet: sorted unique frames, at most MAX_FRAMES, or an
    /// error that quotes the expression.
    #[test]
    fn frame_ranges_parse_or_fail_cleanly(s in "[-0-9,: ]{0,24}|[0-9]{1,20}-[0-9]{1,20}(:[0-9]{1,3})?") {
        match parse_frames(&s) {
            Ok(f) => {
                prop_assert!(f.len() <= MAX_FRAMES);
                prop_assert!(f.windows(2).all(|w| w[0] < w[1]), "{s:?}: {f:?}");
            }
            Err(e) => prop_assert!(e.to_string().contains(&format!("{s:?}")), "{e}"),
        }
    }

    /// Every shape either has no cube layout or one whose face size fits it.
    #[test]
    fn layout_detection_is_consistent(w in 0usize..100_000, h in 0usize..100_000) {
        match detect(w, h) {
            Shape::Cube(l) => prop_assert!(l.face_size(w, h).is_some_and(|n| n > 0)),
            Shape::Equirect => prop_assert_eq!(w, 2 * h),
            Shape::Square => prop_assert_eq!(w, h),
            Shape::Unknown => {}
        }
    }
}

/// Small real files of each format the readers take, written by the project's writers.
fn samples(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let img = Image::from_fn(48, 24, |x, y| {
        glam::Vec3::new(x as f32 / 48.0, y as f32 / 24.0, 4.0)
    });
    ["s.exr", "s.png", "s.hdr"]
        .iter()
        .map(|name| {
            let p = dir.join(name);
            write_image(&p, &img, &Display::default()).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

proptest! {
    #![proptest_config(proptest_config(512))]

    /// Real EXR, PNG and HDR files with bytes flipped, the file cut short, or bytes inserted
    /// (header fields included: sizes, channel counts, offsets): an image no larger than the
    /// limits, or an error naming the file; never a panic.
    #[test]
    fn mutated_images_read_or_fail_cleanly(
        which in 0usize..3,
        flips in prop::collection::vec((0.0f64..1.0, any::<u8>()), 0..8),
        cut in prop::option::of(0.0f64..1.0),
        insert in prop::option::of((0.0f64..1.0, prop::collection::vec(any::<u8>(), 1..16))),
    ) {
        let dir = tempfile::tempdir().unwrap();
        let (path, mut bytes) = samples(dir.path()).swap_remove(which);
        // The header is where mutations do most harm: half the flips land in the first 400
        // bytes.
        for (k, (at, v)) in flips.iter().enumerate() {
            let span = if k % 2 == 0 { bytes.len().min(400) } else { bytes.len() };
            let i = ((at * span as f64) as usize).min(bytes.len() - 1);
            bytes[i] ^= v | 1;
        }
        if let Some((at, ins)) = insert {
            let i = (at * bytes.len() as f64) as usize;
            bytes.splice(i..i, ins);
        }
        if let Some(c) = cut {
            bytes.truncate((c * bytes.len() as f64) as usize);
        }
        std::fs::write(&path, &bytes).unwrap();
        let r = std::panic::catch_unwind(|| read_image(&path));
        prop_assert!(r.is_ok(), "{} panicked", path.display());
        match r.unwrap() {
            Ok(img) => prop_assert!(
                img.width <= 65536 && img.height <= 65536 && img.pixels.len() <= 1 << 28
            ),
            Err(e) => prop_assert!(e.to_string().contains(&path.display().to_string()), "{e}"),
        }
    }
}
