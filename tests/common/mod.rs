//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::{DVec2, DVec3, Vec3};
use worldproj::math::geom::{CubeFace, FaceUv};
use worldproj::projection::cube::dir_from_face_uv;
use worldproj::world::cubemap::CubeMap;
use worldproj::world::image::Image;

/// The repository root (tests read only what the repository ships).
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The real CC0 HDRI shipped for tests and shots.
pub fn courtyard() -> PathBuf {
    repo().join("assets/hdri/courtyard.exr")
}

/// Runs the worldproj binary.
pub fn worldproj(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(args)
        .output()
        .expect("run worldproj")
}

/// Runs worldproj, panicking with its stderr if it fails.
pub fn worldproj_ok(args: &[&str]) -> Output {
    let out = worldproj(args);
    assert!(
        out.status.success(),
        "worldproj {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Whether the tests run under CI ([`ci_means`] of `CI`, as CI services and `.ci/run` set
/// it). There a tool a test needs must be installed, and a test that cannot run fails.
pub fn under_ci() -> bool {
    ci_means(std::env::var("CI").ok().as_deref())
}

/// What a value of `CI` means, the one definition every test uses: under CI when it is set
/// to anything but empty or `false` (`true`, `1`, a service's name); not when unset, empty
/// or `false`.
pub fn ci_means(value: Option<&str>) -> bool {
    value.is_some_and(|v| !v.is_empty() && v != "false")
}

/// Says that `test` skips what needs a missing tool: `why` (what is missing) and `install`
/// (how to install it). Under CI ([`under_ci`]) it fails the test instead. Outside CI it
/// writes `SKIPPED test: why (install)` to the process's standard output itself: the test
/// harness captures `println!` and `eprintln!` and shows them only for failed tests, so a
/// skip printed that way would pass unseen.
pub fn skip(test: &str, why: &str, install: &str) {
    assert!(
        !under_ci(),
        "{test}: {why}, and under CI it must be installed ({install})"
    );
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "SKIPPED {test}: {why} ({install})");
    let _ = out.flush();
}

/// Whether `tool` runs (`tool -h` exits, whatever its status); says why `test` is skipped
/// when it does not ([`skip`]; under CI a missing tool fails the test: `.ci/run` installs the
/// Debian package `package`).
pub fn have_tool(tool: &str, test: &str, package: &str) -> bool {
    let ok = Command::new(tool).arg("-h").output().is_ok();
    if !ok {
        skip(
            test,
            &format!("{tool} is not installed"),
            &format!("apt-get install {package}"),
        );
    }
    ok
}

/// Whether ffmpeg is on PATH; says why a test is skipped when it is not ([`skip`]: under CI
/// a missing ffmpeg fails the test instead, since there the interop tests must run).
pub fn have_ffmpeg(test: &str) -> bool {
    let ok = Command::new("ffmpeg")
        .arg("-version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !ok {
        skip(
            test,
            "ffmpeg is not installed",
            "apt-get install ffmpeg; .ci/run installs it",
        );
    }
    ok
}

/// Runs ffmpeg quietly on one input and one output.
pub fn ffmpeg(input: &Path, filter: &str, output: &Path) {
    let out = Command::new("ffmpeg")
        .args(["-hide_banner", "-loglevel", "error", "-y", "-i"])
        .arg(input)
        .args(["-vf", filter, "-pix_fmt", "gbrpf32le"])
        .arg(output)
        .output()
        .expect("run ffmpeg");
    assert!(
        out.status.success(),
        "ffmpeg {filter} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Error figures between two images of the same size.
#[derive(Debug, Clone, Copy)]
pub struct Diff {
    /// Mean absolute difference over all channels.
    pub mean_abs: f64,
    /// Root-mean-square difference divided by the RMS of `reference`.
    pub rel_rmse: f64,
    /// 99th percentile of the per-pixel max-channel absolute difference.
    pub p99: f64,
    pub max: f64,
}

pub fn diff(a: &Image, reference: &Image) -> Diff {
    assert_eq!(
        (a.width, a.height),
        (reference.width, reference.height),
        "image sizes differ"
    );
    let mut per_px: Vec<f64> = Vec::with_capacity(a.pixels.len());
    let (mut sum_abs, mut sum_sq, mut ref_sq) = (0.0, 0.0, 0.0);
    for (p, q) in a.pixels.iter().zip(&reference.pixels) {
        let d = (*p - *q).abs();
        sum_abs += (d.x + d.y + d.z) as f64;
        sum_sq += d.length_squared() as f64;
        ref_sq += q.length_squared() as f64;
        per_px.push(d.max_element() as f64);
    }
    per_px.sort_by(|x, y| x.partial_cmp(y).unwrap());
    let n = a.pixels.len() as f64;
    Diff {
        mean_abs: sum_abs / (3.0 * n),
        rel_rmse: (sum_sq / ref_sq.max(1e-30)).sqrt(),
        p99: per_px[((per_px.len() as f64 * 0.99) as usize).min(per_px.len() - 1)],
        max: *per_px.last().unwrap(),
    }
}

/// The image tone-mapped into [0, 1] by x / (1 + x), so tools that clamp (ffmpeg's v360 works
/// in 16-bit integers) see the same values.
pub fn to_unit_range(img: &Image) -> Image {
    Image {
        width: img.width,
        height: img.height,
        pixels: img.pixels.iter().map(|p| *p / (Vec3::ONE + *p)).collect(),
    }
}

/// A cube (or half-cube) whose texels hold `f` at their centres.
pub fn fill_cube(n: usize, half: bool, f: impl Fn(DVec3) -> Vec3) -> CubeMap {
    let mut cube = CubeMap::new(n, half);
    for face in CubeFace::ALL {
        let img = &mut cube.faces[face.index()];
        for y in 0..img.height {
            for x in 0..img.width {
                let uv = DVec2::new((x as f64 + 0.5) / n as f64, (y as f64 + 0.5) / n as f64);
                img.set(x, y, f(dir_from_face_uv(FaceUv { face, uv })));
            }
        }
    }
    cube
}

/// The sorted names of the entries of `dir` (none if it does not exist).
pub fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .map(|r| {
            r.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// `cases` random cases (or `PROPTEST_CASES`); failures are reported, not saved to files
/// next to the tests.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    let cases = std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(cases);
    proptest::test_runner::Config {
        cases,
        failure_persistence: None,
        ..proptest::test_runner::Config::default()
    }
}

/// Sends the signal `name` (`INT`, `TERM`, `KILL`) to `child`, by the system's `kill`.
pub fn send_signal(child: &std::process::Child, name: &str) {
    let sent = Command::new("kill")
        .args([&format!("-{name}"), &child.id().to_string()])
        .status()
        .expect("run kill");
    assert!(sent.success(), "kill -{name} {}", child.id());
}

/// A model file's triangle count and the bounds of its positions, read without the model
/// loader: an OBJ's `v` lines and its `f` lines fanned into triangles; a glTF binary's JSON
/// chunk, the index count of each triangle primitive over 3 and the POSITION accessors'
/// `min` and `max` (which glTF requires).
pub fn model_by_hand(path: &Path) -> (usize, Vec3, Vec3) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    let mut triangles = 0;
    if path.extension().is_some_and(|e| e == "obj") {
        for line in std::fs::read_to_string(path).unwrap().lines() {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("v") => {
                    let v: Vec<f32> = words.take(3).map(|w| w.parse().unwrap()).collect();
                    let v = Vec3::new(v[0], v[1], v[2]);
                    (lo, hi) = (lo.min(v), hi.max(v));
                }
                Some("f") => triangles += words.count() - 2,
                _ => {}
            }
        }
    } else {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(&bytes[..4], b"glTF");
        let word = |at: usize| u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
        assert_eq!(&bytes[16..20], b"JSON");
        let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + word(12)]).unwrap();
        let accessor = |i: &serde_json::Value| &json["accessors"][i.as_u64().unwrap() as usize];
        let v3 = |a: &serde_json::Value| {
            let f = |k: usize| a[k].as_f64().unwrap() as f32;
            Vec3::new(f(0), f(1), f(2))
        };
        for mesh in json["meshes"].as_array().unwrap() {
            for p in mesh["primitives"].as_array().unwrap() {
                // Mode 4 (triangles) is the default.
                assert_eq!(p["mode"].as_u64().unwrap_or(4), 4);
                triangles += accessor(&p["indices"])["count"].as_u64().unwrap() as usize / 3;
                let pos = accessor(&p["attributes"]["POSITION"]);
                (lo, hi) = (lo.min(v3(&pos["min"])), hi.max(v3(&pos["max"])));
            }
        }
    }
    (triangles, lo, hi)
}

/// Every channel of an OpenEXR file by its full name, as `f32`, read by the `exr` crate.
pub fn exr_channels(path: &Path) -> std::collections::BTreeMap<String, Vec<f32>> {
    let image = exr::prelude::read_all_flat_layers_from_file(path).unwrap();
    let mut out = std::collections::BTreeMap::new();
    for layer in &image.layer_data {
        let prefix = layer
            .attributes
            .layer_name
            .as_ref()
            .map_or(String::new(), |n| format!("{n}."));
        for c in &layer.channel_data.list {
            out.insert(
                format!("{prefix}{}", c.name),
                c.sample_data.values_as_f32().collect(),
            );
        }
    }
    out
}
