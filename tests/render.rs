//! End-to-end rendering of shots: the shipped shots run, frames agree with `convert` of the
//! same view, parallel and serial runs agree, and half-world shots are refused up front when
//! they would look below the horizon.

mod common;

use std::path::Path;

use common::*;
use worldproj::io::image_file::read_image;

fn write_shot(dir: &Path, body: &str) -> std::path::PathBuf {
    let p = dir.join("shot.ron");
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn a_frame_equals_convert_of_the_same_view() {
    let dir = tempfile::tempdir().unwrap();
    let hdri = courtyard();
    let shot = write_shot(
        dir.path(),
        &format!(
            r#"Shot(
    name: "one",
    world: File(path: "{}"),
    camera: (lens: Perspective(fov: 70), keys: [(frame: 1, yaw: 30, pitch: 10, roll: -5)]),
    resolution: (64, 36),
    frames: (1, 1),
    output: "{}/frame.{{frame:04}}.exr",
    exr: (half: false),
)"#,
            hdri.display(),
            dir.path().display()
        ),
    );
    worldproj_ok(&["render", shot.to_str().unwrap()]);
    let conv = dir.path().join("conv.exr");
    worldproj_ok(&[
        "convert",
        hdri.to_str().unwrap(),
        conv.to_str().unwrap(),
        "--to",
        "perspective",
        "--fov",
        "70",
        "--yaw",
        "30",
        "--pitch",
        "10",
        "--roll",
        "-5",
        "--width",
        "64",
        "--height",
        "36",
    ]);
    let a = read_image(&dir.path().join("frame.0001.exr")).unwrap();
    let b = read_image(&conv).unwrap();
    assert_eq!(a, b);
}

#[test]
fn parallel_and_one_at_a_time_renders_agree() {
    let dir = tempfile::tempdir().unwrap();
    let shot = write_shot(
        dir.path(),
        &format!(
            r#"Shot(
    name: "par",
    world: Sky(()),
    camera: (lens: Fisheye(model: equisolid, fov: 200), keys: [(frame: 1, yaw: 0), (frame: 4, yaw: 90, roll: 20)]),
    resolution: (48, 48),
    frames: (1, 4),
    output: "{}/all/f.{{frame}}.exr",
)"#,
            dir.path().display()
        ),
    );
    let out = worldproj_ok(&["render", shot.to_str().unwrap(), "--no-progress-bar"]);
    let log = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        log.matches("frame ").count(),
        4,
        "one progress line per frame: {log}"
    );
    assert!(log.contains("rendered 4 frames (0 skipped)"), "{log}");
    for f in 1..=4 {
        let one = dir.path().join(format!("one{f}"));
        worldproj_ok(&[
            "render",
            shot.to_str().unwrap(),
            "--frames",
            &f.to_string(),
            "--out",
            one.to_str().unwrap(),
        ]);
        let a = read_image(&dir.path().join(format!("all/f.{f}.exr"))).unwrap();
        let b = read_image(&one.join(format!("f.{f}.exr"))).unwrap();
        assert_eq!(a, b, "frame {f}");
    }
    // Frames differ from each other (the camera moves).
    let f1 = read_image(&dir.path().join("all/f.1.exr")).unwrap();
    let f4 = read_image(&dir.path().join("all/f.4.exr")).unwrap();
    assert_ne!(f1, f4);
}

#[test]
fn half_world_shot_looking_down_is_refused_before_any_frame() {
    let dir = tempfile::tempdir().unwrap();
    let sky = dir.path().join("sky.exr");
    worldproj_ok(&[
        "convert",
        courtyard().to_str().unwrap(),
        sky.to_str().unwrap(),
        "--to",
        "half-cube",
        "--size",
        "64",
    ]);
    let shot_text = |below: &str| {
        format!(
            r#"Shot(
    name: "sky",
    world: File(path: "{}"{below}),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1, pitch: 40), (frame: 3, pitch: -10)]),
    resolution: (32, 18),
    frames: (1, 3),
    output: "{}/out/f.{{frame}}.exr",
)"#,
            sky.display(),
            dir.path().display()
        )
    };
    let shot = write_shot(dir.path(), &shot_text(""));
    let out = worldproj(&["render", shot.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("below the horizon") && err.contains("frame"),
        "{err}"
    );
    assert!(
        files_in(&dir.path().join("out")).is_empty(),
        "no frame is written"
    );

    let shot = write_shot(dir.path(), &shot_text(", below_horizon: extend"));
    worldproj_ok(&["render", shot.to_str().unwrap()]);
    assert_eq!(
        files_in(&dir.path().join("out")),
        ["f.1.exr", "f.2.exr", "f.3.exr"]
    );
}

/// Every shipped shot renders its first frame, and the frame is what its parts make it, each
/// checked from the files alone: read by the `exr` crate (not the renderer's reader), a frame
/// with objects is its objects layer over its background layer, premultiplied
/// (`objects + (1 - A) background`), and bit for bit its background where nothing covers it;
/// a frame without has no layers; and the preview is the frame through the shot's display
/// transform (exposure, the ACES curve of Narkowicz 2015, the sRGB curve), computed here,
/// within one code.
#[test]
fn shipped_shots_validate_and_render_a_frame() {
    let dir = tempfile::tempdir().unwrap();
    for (shot, exposure, objects) in [
        ("courtyard_objects", 0, true),
        ("courtyard_pan", 0, false),
        ("dome_sunset", -1, false),
        ("omnimax_sky", -2, false),
        ("whip_pan", 0, false),
        ("plate4_spheres", 0, true),
        ("chrome_suzanne", 0, true),
        ("chrome_robot", 0, true),
        ("glass", 0, true),
        ("scene_world", 0, true),
        ("plate1_flyby", 0, true),
        ("timelapse_sky", 0, true),
        ("plate_shadows", 0, true),
    ] {
        let path = repo().join("shots").join(format!("{shot}.ron"));
        let out = dir.path().join(shot);
        worldproj_ok(&[
            "render",
            path.to_str().unwrap(),
            "--frames",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        let files = files_in(&out);
        assert!(
            files.iter().any(|f| f.ends_with(".exr")) && files.iter().any(|f| f.ends_with(".png")),
            "{shot}: {files:?}"
        );
        let frame = out.join(format!("{shot}.0001.exr"));
        let img = read_image(&frame).unwrap();
        let s = img.stats();
        assert!(s.non_finite() == 0 && s.mean > 0.01, "{shot}: {s:?}");
        let channels = common::exr_channels(&frame);
        let (w, h) = (img.width, img.height);
        let rgb = |prefix: &str| -> [&Vec<f32>; 3] {
            ["R", "G", "B"].map(|c| {
                channels
                    .get(&format!("{prefix}{c}"))
                    .unwrap_or_else(|| panic!("{shot}: no channel {prefix}{c}"))
            })
        };
        let frame_rgb = rgb("");
        assert!(frame_rgb.iter().all(|c| c.len() == w * h), "{shot}");
        if objects {
            let (bg, fg, alpha) = (rgb("background."), rgb("objects."), &channels["objects.A"]);
            // With a catcher, the background under the objects is shadowed.
            let shadow = channels.contains_key("shadow.R").then(|| rgb("shadow."));
            // A shadow layer exactly in the shots with a catcher.
            let catcher = std::fs::read_to_string(&path)
                .unwrap()
                .contains("material: Catcher");
            assert_eq!(shadow.is_some(), catcher, "{shot}");
            assert_eq!(&channels["A"], alpha, "{shot}");
            let mut covered = 0;
            for i in 0..w * h {
                let a = alpha[i];
                covered += (a > 0.0) as usize;
                for c in 0..3 {
                    let (got, f) = (frame_rgb[c][i], fg[c][i]);
                    let b = shadow.map_or(bg[c][i], |s| bg[c][i] * s[c][i]);
                    if a == 0.0 && f == 0.0 && shadow.is_none() {
                        assert_eq!(got.to_bits(), b.to_bits(), "{shot}: pixel {i}");
                    }
                    // Each of the three was rounded to half float: 2^-11 of each.
                    let want = f + (1.0 - a) * b;
                    let slack = 1e-3 * (got.abs() + f.abs() + b.abs()) + 1e-6;
                    assert!(
                        (got - want).abs() <= slack,
                        "{shot}: pixel {i} channel {c}: {got} is not {f} over {b} at alpha {a}"
                    );
                }
            }
            assert!(covered > 0, "{shot}: no pixel covered by an object");
        } else {
            assert!(
                channels.keys().all(|k| !k.contains('.')),
                "{shot}: layers in a frame without objects: {:?}",
                channels.keys()
            );
        }
        let preview = find_png(&out).unwrap_or_else(|| panic!("{shot}: no preview"));
        let png = ::image::open(&preview).unwrap().to_rgb8();
        assert_eq!((png.width() as usize, png.height() as usize), (w, h));
        let scale = 2f32.powi(exposure);
        let mut worst = 0;
        for (i, p) in png.pixels().enumerate() {
            for (channel, code) in frame_rgb.iter().zip(p.0) {
                let want = display_code(channel[i] * scale);
                worst = worst.max((code as i32 - want as i32).abs());
            }
        }
        assert!(
            worst <= 1,
            "{shot}: a preview code {worst} away from the frame's"
        );
    }
}

/// The first PNG under `dir`, at any depth.
fn find_png(dir: &Path) -> Option<std::path::PathBuf> {
    for e in std::fs::read_dir(dir).ok()? {
        let p = e.ok()?.path();
        if p.is_dir() {
            if let Some(f) = find_png(&p) {
                return Some(f);
            }
        } else if p.extension().is_some_and(|x| x == "png") {
            return Some(p);
        }
    }
    None
}

/// The 8-bit sRGB code of linear `x` after the ACES curve as fitted by Narkowicz (2015),
/// `x (2.51 x + 0.03) / (x (2.43 x + 0.59) + 0.14)` clamped to [0, 1] (negative and NaN
/// values as 0), and the sRGB transfer function (IEC 61966-2-1).
fn display_code(x: f32) -> u8 {
    let x = if x.is_nan() { 0.0 } else { x.max(0.0) } as f64;
    let t = (x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0);
    let s = if t <= 0.003_130_8 {
        12.92 * t
    } else {
        1.055 * t.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

/// A shot with a shutter is blurred unless asked not to be; its swept anisotropy changes the
/// frame; a bad shutter interval or anisotropy is an error at its place in the file.
#[test]
fn shutter_blurs_and_bad_values_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let text = |shutter: &str| {
        format!(
            r#"Shot(
    name: "m",
    world: Sky(()),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1, yaw: 0), (frame: 3, yaw: -60)]),
    resolution: (48, 27),
    frames: (2, 2),
    output: "{}/f.exr",
    {shutter}
)"#,
            dir.path().join("OUT").display()
        )
    };
    let shot = write_shot(dir.path(), &text("shutter: (angle: 270),"));
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    worldproj_ok(&[
        "render",
        shot.to_str().unwrap(),
        "--out",
        a.to_str().unwrap(),
    ]);
    worldproj_ok(&[
        "render",
        shot.to_str().unwrap(),
        "--out",
        b.to_str().unwrap(),
        "--no-motion-blur",
    ]);
    let (x, y) = (
        read_image(&a.join("f.exr")).unwrap(),
        read_image(&b.join("f.exr")).unwrap(),
    );
    assert_eq!(x.stats().non_finite(), 0);
    assert_ne!(x, y, "the shutter blurs");
    let shot = write_shot(dir.path(), &text("shutter: (interval: (0.5, 0.2)),"));
    let out = worldproj(&["render", shot.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("shot.ron:8:"), "{err}");
    // The swept region's anisotropy: a lower limit filters on coarser levels (a different,
    // blurrier frame); below 1 is an error at its place.
    let shot = write_shot(
        dir.path(),
        &text("shutter: (angle: 270, max_anisotropy: 2),"),
    );
    let c = dir.path().join("c");
    worldproj_ok(&[
        "render",
        shot.to_str().unwrap(),
        "--out",
        c.to_str().unwrap(),
    ]);
    let z = read_image(&c.join("f.exr")).unwrap();
    assert_ne!(x, z, "max_anisotropy 2 changes the frame");
    let shot = write_shot(
        dir.path(),
        &text("shutter: (angle: 270, max_anisotropy: 0.5),"),
    );
    let out = worldproj(&["render", shot.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("shot.ron:8:") && err.contains("max_anisotropy"),
        "{err}"
    );
}

/// The horizon check reads only a frame's border, a circular lens's rim and the nadir; it must
/// find every frame that a scan of all pixel centres finds looking below the horizon, on
/// random views through every kind of lens (a miss would let a half-cube render garbage).
/// Where it refuses and the scan does not, the lowest pixel lies within a pixel of the
/// horizon (the rim is checked just inside the circle, between pixel centres).
#[test]
fn horizon_check_from_the_boundary_finds_what_a_full_scan_finds() {
    use glam::DVec2;
    use worldproj::math::geom::{mat, world_from_camera_ypr};
    use worldproj::math::Rng;
    use worldproj::projection::{Flat, Lens, LensModel, OmnimaxParams, View};
    use worldproj::scheduler::below_horizon_pixel;
    let (w, h) = (48, 30);
    let lenses = [
        Flat::Lens(Lens::perspective(1.2, w as f64 / h as f64, DVec2::ZERO)),
        Flat::Lens(Lens::perspective(
            2.6,
            w as f64 / h as f64,
            DVec2::new(0.1, -0.2),
        )),
        Flat::Lens(Lens::fisheye(
            LensModel::Equidistant,
            2.8,
            w as f64 / h as f64,
        )),
        Flat::Lens(Lens::fisheye(
            LensModel::Equisolid,
            6.0,
            w as f64 / h as f64,
        )),
        Flat::Lens(Lens::dome()),
        Flat::Lens(Lens::omnimax(OmnimaxParams::default())),
        Flat::Equirect,
    ];
    let mut rng = Rng(31);
    let (mut refused, mut near_misses) = (0, 0);
    for k in 0..700 {
        let flat = lenses[k % lenses.len()];
        let view = View::new(
            flat,
            // Mostly looking up, so that many frames stay above the horizon.
            mat(world_from_camera_ypr(
                rng.range(-3.2, 3.2),
                rng.range(0.3, 1.57),
                rng.range(-0.5, 0.5),
            )),
        );
        let mut lowest = f64::INFINITY;
        let mut pixel = None;
        for y in 0..h {
            for x in 0..w {
                let uv = DVec2::new((x as f64 + 0.5) / w as f64, (y as f64 + 0.5) / h as f64);
                if let Some(d) = view.dir_from_uv(uv) {
                    if d.y < lowest {
                        lowest = d.y;
                        pixel = Some((x, y));
                    }
                }
            }
        }
        let check = below_horizon_pixel(&view, w, h);
        if lowest < 0.0 {
            assert!(
                check.is_some(),
                "view {k}: pixel {pixel:?} looks down {lowest} unseen"
            );
            refused += 1;
        } else if check.is_some() {
            // A pixel of these lenses spans at most 0.2 rad.
            assert!(lowest < 0.2, "view {k}: refused, lowest pixel {lowest}");
            near_misses += 1;
        }
    }
    eprintln!("{refused} views look below the horizon, {near_misses} refused within a pixel of it");
    // Both answers are exercised.
    assert!(refused > 100 && refused < 600, "{refused}");
}
