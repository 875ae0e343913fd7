//! Interop with ffmpeg's v360 filter (Debian's ffmpeg, installed by .ci/run).
//!
//! v360 resamples in 16-bit integers, so the input is first tone-mapped into [0, 1]. Its sample
//! positions wander by up to ~0.8 source pixel, so agreement is judged with a tolerance on
//! the mean and 99th-percentile difference, and against a control: the same comparison with
//! a deliberately wrong face order must be far worse. The view angles are checked the same
//! way, against v360's views with the signs docs/conventions.md gives them and with every
//! other sign.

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

/// The signs docs/conventions.md gives v360's angles against worldproj's: the line
/// "**v360's angles**" says worldproj's `--yaw Y --pitch P --roll R` is v360's
/// `yaw=-Y:pitch=P:roll=-R` (or with other signs); returns them as [yaw, pitch, roll].
fn documented_v360_signs() -> [f64; 3] {
    let conventions = std::fs::read_to_string(repo().join("docs/conventions.md")).unwrap();
    let at = conventions
        .find("**v360's angles**")
        .expect("docs/conventions.md has a line on v360's angles");
    let line = &conventions[at..];
    let line = &line[..line.find("\n- ").unwrap_or(line.len())];
    let start = line
        .find("`yaw=")
        .expect("v360's `yaw=...` in docs/conventions.md")
        + 1;
    let mapping = &line[start..start + line[start..].find('`').unwrap()];
    let mut signs = [0.0; 3];
    for (k, (key, letter)) in [("yaw", "Y"), ("pitch", "P"), ("roll", "R")]
        .into_iter()
        .enumerate()
    {
        let value = mapping
            .split(':')
            .find_map(|kv| kv.strip_prefix(&format!("{key}=")))
            .unwrap_or_else(|| panic!("the documented v360 mapping {mapping:?} has no {key}"));
        signs[k] = match value.strip_prefix('-') {
            Some(v) if v == letter => -1.0,
            None if value == letter => 1.0,
            _ => panic!("the documented v360 mapping {mapping:?}: {key}={value}?"),
        };
    }
    signs
}

/// v360's view angles against worldproj's, with the signs docs/conventions.md gives (above;
/// found by rendering: v360's `yaw=-45` is worldproj's `--yaw 45`). Each angle alone and all
/// three together are rendered as a 90-degree perspective view by worldproj and by v360 (its
/// default rotation order `ypr`), and must agree within v360's sampling; every other choice
/// of signs must not.
#[test]
fn view_angles_match_v360_with_its_signs() {
    if !have_ffmpeg("view_angles_match_v360_with_its_signs") {
        return;
    }
    let signs = documented_v360_signs();
    let dir = tempfile::tempdir().unwrap();
    let eq = prepared_equirect(dir.path());
    let (w, h) = (320usize, 240usize);
    // v360 takes both fields of view; worldproj's --fov is the horizontal one.
    let v_fov = 2.0
        * (45f64.to_radians().tan() * h as f64 / w as f64)
            .atan()
            .to_degrees();
    let cases: [(&str, [f64; 3]); 4] = [
        ("yaw", [45.0, 0.0, 0.0]),
        ("pitch", [0.0, 30.0, 0.0]),
        ("roll", [0.0, 0.0, 30.0]),
        ("all three", [40.0, 25.0, 20.0]),
    ];
    for (k, (name, ours)) in cases.into_iter().enumerate() {
        let p = |n: &str| dir.path().join(format!("{k}_{n}.exr"));
        let angles = ours.map(|a| a.to_string());
        worldproj_ok(&[
            "convert",
            eq.to_str().unwrap(),
            p("ours").to_str().unwrap(),
            "--to",
            "perspective",
            "--fov",
            "90",
            "--width",
            &w.to_string(),
            "--height",
            &h.to_string(),
            "--yaw",
            &angles[0],
            "--pitch",
            &angles[1],
            "--roll",
            &angles[2],
            "--filter",
            "bilinear",
        ]);
        let a = read_image(&p("ours")).unwrap();
        let v360 = |s: [f64; 3], out: &str| {
            let [yaw, pitch, roll] = [0, 1, 2].map(|i| s[i] * ours[i]);
            let out = p(out);
            ffmpeg(
                &eq,
                &format!(
                    "v360=e:flat:h_fov=90:v_fov={v_fov}:w={w}:h={h}:yaw={yaw}:pitch={pitch}:\
                     roll={roll}:interp=linear"
                ),
                &out,
            );
            diff(&a, &read_image(&out).unwrap())
        };
        let d = v360(signs, "same");
        eprintln!("{name}: worldproj {ours:?}, v360 with signs {signs:?}: {d:?}");
        assert!(d.mean_abs < 0.006, "{name}: mean abs diff {}", d.mean_abs);
        assert!(d.p99 < 0.08, "{name}: p99 diff {}", d.p99);
        // Every other choice of signs for the angles this case turns.
        for other in 1..8 {
            let flip = [0, 1, 2].map(|i| if other >> i & 1 == 1 { -1.0 } else { 1.0 });
            if (0..3).any(|i| flip[i] < 0.0 && ours[i] == 0.0) {
                continue;
            }
            let wrong = [0, 1, 2].map(|i| signs[i] * flip[i]);
            let control = v360(wrong, &format!("wrong{other}"));
            eprintln!("  v360 with signs {wrong:?}: {control:?}");
            assert!(
                control.mean_abs > 8.0 * d.mean_abs,
                "{name}: v360 with signs {wrong:?} is as close as with {signs:?}: {control:?} \
                 against {d:?}"
            );
        }
    }
}
