//! Interop with ffmpeg's v360 filter (Debian's ffmpeg, installed by .ci/run).
//!
//! v360 resamples in 16-bit integers, so the input is first tone-mapped into [0, 1]. Its sample
//! positions wander by up to ~0.8 source pixel, so agreement is judged with a tolerance on
//! the mean and 99th-percentile difference, and against a control: the same comparison with
//! a deliberately wrong face order must be far worse.

mod common;

use common::*;
use worldproj::io::image_file::{read_image, write_image, Display};
use worldproj::io::layout::{pack, unpack, CubeLayout, FaceConvention};

fn prepared_equirect(dir: &std::path::Path) -> std::path::PathBuf {
    let img = to_unit_range(&read_image(&courtyard()).unwrap());
    let p = dir.join("equirect01.exr");
    write_image(&p, &img, &Display::default()).unwrap();
    p
}

fn check_same_cube(layout: CubeLayout, v360_name: &str, w: usize, h: usize) {
    let dir = tempfile::tempdir().unwrap();
    let eq = prepared_equirect(dir.path());
    let ours = dir.path().join("ours.exr");
    let theirs = dir.path().join("theirs.exr");
    worldproj_ok(&[
        "convert",
        eq.to_str().unwrap(),
        ours.to_str().unwrap(),
        "--to",
        "cube",
        "--size",
        "256",
        "--layout",
        v360_name,
        "--filter",
        "bilinear",
    ]);
    ffmpeg(&eq, &format!("v360=e:{v360_name}:w={w}:h={h}"), &theirs);
    let a = read_image(&ours).unwrap();
    let b = read_image(&theirs).unwrap();
    let d = diff(&a, &b);

    // Control: the same cube with its faces in the wrong slots must disagree clearly.
    let mut wrong = unpack(&a, layout, FaceConvention::Natural).unwrap();
    wrong.faces.swap(4, 5);
    wrong.faces.swap(0, 1);
    let control = diff(&pack(&wrong, layout, FaceConvention::Natural).unwrap(), &b);
    eprintln!("{v360_name}: ours vs ffmpeg {d:?}; wrong faces vs ffmpeg {control:?}");
    assert!(
        d.mean_abs < 0.006,
        "{v360_name}: mean abs diff {}",
        d.mean_abs
    );
    assert!(d.p99 < 0.08, "{v360_name}: p99 diff {}", d.p99);
    assert!(
        control.mean_abs > 8.0 * d.mean_abs,
        "control not separated: {control:?}"
    );
}

#[test]
fn equirect_to_c6x1_matches_ffmpeg() {
    if !have_ffmpeg("equirect_to_c6x1_matches_ffmpeg") {
        return;
    }
    check_same_cube(CubeLayout::C6x1, "c6x1", 1536, 256);
}

#[test]
fn equirect_to_c3x2_matches_ffmpeg() {
    if !have_ffmpeg("equirect_to_c3x2_matches_ffmpeg") {
        return;
    }
    check_same_cube(CubeLayout::C3x2, "c3x2", 768, 512);
}

#[test]
fn equirect_to_c1x6_matches_ffmpeg() {
    if !have_ffmpeg("equirect_to_c1x6_matches_ffmpeg") {
        return;
    }
    check_same_cube(CubeLayout::C1x6, "c1x6", 256, 1536);
}

/// ffmpeg's cube, read by worldproj, is the same world: converting it back to lat-long gives
/// the original equirect; and ffmpeg reads worldproj's cube back to the same world too.
#[test]
fn cubes_cross_read_to_the_same_world() {
    if !have_ffmpeg("cubes_cross_read_to_the_same_world") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let eq = prepared_equirect(dir.path());
    let original = read_image(&eq).unwrap();
    let p = |n: &str| dir.path().join(n);

    ffmpeg(&eq, "v360=e:c6x1:w=1536:h=256", &p("ff_cube.exr"));
    worldproj_ok(&[
        "convert",
        p("ff_cube.exr").to_str().unwrap(),
        p("back_ours.exr").to_str().unwrap(),
        "--to",
        "equirect",
        "--width",
        "1024",
        "--height",
        "512",
        "--filter",
        "bilinear",
    ]);
    let back_ours = read_image(&p("back_ours.exr")).unwrap();

    worldproj_ok(&[
        "convert",
        eq.to_str().unwrap(),
        p("our_cube.exr").to_str().unwrap(),
        "--to",
        "cube",
        "--size",
        "256",
    ]);
    ffmpeg(
        &p("our_cube.exr"),
        "v360=c6x1:e:w=1024:h=512",
        &p("back_ff.exr"),
    );
    let back_ff = read_image(&p("back_ff.exr")).unwrap();

    // The yardstick: worldproj's own round trip through the same cube size.
    worldproj_ok(&[
        "convert",
        p("our_cube.exr").to_str().unwrap(),
        p("back_self.exr").to_str().unwrap(),
        "--to",
        "equirect",
        "--width",
        "1024",
        "--height",
        "512",
        "--filter",
        "bilinear",
    ]);
    let own = diff(&read_image(&p("back_self.exr")).unwrap(), &original);
    eprintln!("worldproj round trip: {own:?}");
    for (name, img) in [
        ("worldproj reading ffmpeg's cube", &back_ours),
        ("ffmpeg reading worldproj's cube", &back_ff),
    ] {
        let d = diff(img, &original);
        eprintln!("{name}: {d:?}");
        assert!(
            d.mean_abs < 1.5 * own.mean_abs,
            "{name}: mean abs {} vs own {}",
            d.mean_abs,
            own.mean_abs
        );
        assert!(
            d.p99 < 1.5 * own.p99,
            "{name}: p99 {} vs own {}",
            d.p99,
            own.p99
        );
    }
}
