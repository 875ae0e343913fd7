//! Worlds that change every frame from files (`File(path: "sky.{frame:04}.exr")`): each frame
//! reads its own file, diffuse maps are made from the key frames' files and interpolated,
//! and a missing or mismatched file is refused before anything renders, by name.

mod common;

use std::path::Path;

use common::{files_in, worldproj};
use glam::Vec3;
use worldproj::io::image_file::{read_image, write_image};
use worldproj::scheduler::{run, RenderOptions, Silent};
use worldproj::world::Image;

/// Frame `f`'s constant colour.
fn colour(f: i64) -> Vec3 {
    Vec3::new(0.2 + 0.1 * f as f32, 0.5, 1.0 - 0.05 * f as f32)
}

/// A sequence of constant lat-long worlds, frames 1..=n, `w x w/2`.
fn write_sequence(dir: &Path, n: i64, w: usize) {
    for f in 1..=n {
        let mut img = Image::new(w, w / 2);
        img.pixels.fill(colour(f));
        write_image(
            &dir.join(format!("sky.{f:04}.exr")),
            &img,
            &Default::default(),
        )
        .unwrap();
    }
}

/// A shot over the sequence: a matte white ball (albedo 1) in front of the camera, diffuse
/// keys every 3 (1, 3, 6), linear, frames 1-6, a shutter.
fn shot(dir: &Path) -> std::path::PathBuf {
    let text = r#"Shot(
    name: "seq",
    world: File(path: "sky.{frame:04}.exr", projection: equirect),
    diffuse: (every: 3, interpolate: linear),
    camera: (lens: Perspective(fov: 40), keys: [(frame: 1, yaw: 0), (frame: 6, yaw: 10)]),
    resolution: (48, 32),
    frames: (1, 6),
    output: "out/f_{frame:04}.exr",
    shutter: (angle: 180),
    objects: [(name: "ball", shape: Sphere(radius: 1.0),
               material: Env(diffuse: (1.0, 1.0, 1.0)),
               keys: [(frame: 1, position: (0.0, 0.0, -4.0))])],
)"#;
    let path = dir.join("shot.ron");
    std::fs::write(&path, text).unwrap();
    path
}

/// Each frame's background is its own file's colour (motion blur reads the frame's world);
/// the ball shows the diffuse map of constant worlds, which is their colour, at the keys,
/// and in between the linear blend of the two keys around the frame: frame 2 reads keys 1
/// and 3 at 1/2 each, frame 4 keys 3 and 6 at 2/3 and 1/3.
#[test]
fn each_frame_reads_its_own_world_and_diffuse_keys_blend_between() {
    let dir = tempfile::tempdir().unwrap();
    write_sequence(dir.path(), 6, 64);
    let path = shot(dir.path());
    let out = dir.path().join("out");
    let opts = RenderOptions {
        out: Some(out.clone()),
        ..RenderOptions::default()
    };
    let s = run(&path, &opts, &Silent).unwrap();
    assert_eq!(
        (s.tasks.worlds_made, s.tasks.diffuse_made, s.rendered),
        (6, 3, 6)
    );
    let want_d = |f: i64| match f {
        1 | 3 | 6 => colour(f),
        2 => (colour(1) + colour(3)) * 0.5,
        4 => colour(3) * (2.0 / 3.0) + colour(6) * (1.0 / 3.0),
        5 => colour(3) * (1.0 / 3.0) + colour(6) * (2.0 / 3.0),
        _ => unreachable!(),
    };
    for f in 1..=6 {
        let img = read_image(&out.join(format!("f_{f:04}.exr"))).unwrap();
        let corner = img.pixels[0];
        let centre = img.pixels[16 * 48 + 24];
        let close = |a: Vec3, b: Vec3| ((a - b).abs() / b).max_element() < 2e-3;
        assert!(
            close(corner, colour(f)),
            "frame {f}: sky {corner} want {}",
            colour(f)
        );
        assert!(
            close(centre, want_d(f)),
            "frame {f}: ball {centre} want {}",
            want_d(f)
        );
    }
}

/// A frame with no file, or a file of another size, is refused before anything renders:
/// the message names the frame and the file; nothing is written.
#[test]
fn a_missing_or_mismatched_frame_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    write_sequence(dir.path(), 6, 64);
    let path = shot(dir.path());
    let gone = dir.path().join("sky.0004.exr");
    std::fs::remove_file(&gone).unwrap();
    let out = dir.path().join("out");
    let render = || {
        worldproj(&[
            "render",
            path.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = render();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("shot.ron:3:")
            && err.contains("frame 4's file")
            && err.contains("sky.0004.exr"),
        "{err}"
    );
    // Another size.
    let mut img = Image::new(32, 16);
    img.pixels.fill(Vec3::ONE);
    write_image(&gone, &img, &Default::default()).unwrap();
    let o = render();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("frame 4") && err.contains("sky.0004.exr") && err.contains("32x16"),
        "{err}"
    );
    assert!(
        !out.exists() || files_in(&out).is_empty(),
        "nothing is written"
    );
    // A pattern with another placeholder, and a sequence as a scene's sky.
    let text = std::fs::read_to_string(&path)
        .unwrap()
        .replace("sky.{frame:04}.exr", "sky.{frame:04}.{shot}.exr");
    std::fs::write(&path, text).unwrap();
    let o = render();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("unknown placeholder {shot}"), "{err}");
}

/// Each frame of a sequence builds only what it reads of its own file (the faces and levels
/// its views reach), and the frames are those of building every face and level, bit for bit.
#[test]
fn a_sequence_frame_builds_only_what_it_reads_and_frames_are_unchanged() {
    let dir = tempfile::tempdir().unwrap();
    // A world with detail: each frame a gradient, so filtering and levels matter.
    for f in 1..=3i64 {
        let (w, h) = (128, 64);
        let mut img = Image::new(w, h);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            let (x, y) = ((i % w) as f32, (i / w) as f32);
            *p = Vec3::new(
                x / w as f32,
                y / h as f32,
                ((x + y + f as f32 * 7.0) % 9.0) / 9.0,
            );
        }
        write_image(
            &dir.path().join(format!("g.{f}.exr")),
            &img,
            &Default::default(),
        )
        .unwrap();
    }
    let text = r#"Shot(
    name: "g",
    world: File(path: "g.{frame}.exr", projection: equirect),
    camera: (lens: Perspective(fov: 50), keys: [(frame: 1, yaw: 0), (frame: 3, yaw: 30)]),
    resolution: (64, 36),
    frames: (1, 3),
    output: "f_{frame}.exr",
    shutter: (angle: 90),
)"#;
    let path = dir.path().join("g.ron");
    std::fs::write(&path, text).unwrap();
    let mut outs = vec![];
    for no_plan in [false, true] {
        let out = dir.path().join(if no_plan { "all" } else { "planned" });
        let opts = RenderOptions {
            out: Some(out.clone()),
            no_plan,
            ..RenderOptions::default()
        };
        run(&path, &opts, &Silent).unwrap();
        outs.push(out);
    }
    for f in 1..=3 {
        let name = format!("f_{f}.exr");
        let (a, b) = (
            read_image(&outs[0].join(&name)).unwrap(),
            read_image(&outs[1].join(&name)).unwrap(),
        );
        assert!(
            a.pixels == b.pixels,
            "frame {f}: planned and unplanned differ"
        );
    }
}

/// The smallest sample of every channel of a layered EXR frame, by name (read by the exr
/// crate, not by worldproj's reader, which reads R, G, B alone).
fn channel_minima(path: &Path) -> Vec<(String, f32)> {
    use exr::prelude::{read_all_flat_layers_from_file, FlatSamples};
    let img = read_all_flat_layers_from_file(path).unwrap();
    let mut out = vec![];
    for layer in &img.layer_data {
        for c in &layer.channel_data.list {
            let min = match &c.sample_data {
                FlatSamples::F16(v) => v.iter().map(|x| x.to_f32()).fold(f32::INFINITY, f32::min),
                FlatSamples::F32(v) => v.iter().copied().fold(f32::INFINITY, f32::min),
                FlatSamples::U32(v) => v.iter().map(|&x| x as f32).fold(f32::INFINITY, f32::min),
            };
            out.push((c.name.to_string(), min));
        }
    }
    out
}

/// Cubic diffuse keys never write negative radiance (step 10: a world of 10 for three
/// frames and then 0, keys every 4, gave a Catmull-Rom dip to -0.64 on frames 5-7). The
/// monotone cubic keeps each frame between the two keys around it: a matte ball is black
/// where both keys are black, and dims monotonically across the step.
#[test]
fn cubic_diffuse_keys_never_write_negative_radiance() {
    let dir = tempfile::tempdir().unwrap();
    let level = |f: i64| if f <= 3 { 10.0 } else { 0.0 };
    for f in 1..=9 {
        let mut img = Image::new(64, 32);
        img.pixels.fill(Vec3::splat(level(f)));
        write_image(
            &dir.path().join(format!("sky.{f:04}.exr")),
            &img,
            &Default::default(),
        )
        .unwrap();
    }
    let text = std::fs::read_to_string(shot(dir.path()))
        .unwrap()
        .replace(
            "(every: 3, interpolate: linear)",
            "(every: 4, interpolate: cubic)",
        )
        .replace("frames: (1, 6)", "frames: (1, 9)")
        .replace("(frame: 6, yaw: 10)", "(frame: 9, yaw: 10)");
    let path = dir.path().join("cubic.ron");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let opts = RenderOptions {
        out: Some(out.clone()),
        ..RenderOptions::default()
    };
    run(&path, &opts, &Silent).unwrap();
    let mut last = f32::INFINITY;
    for f in 1..=9 {
        let file = out.join(format!("f_{f:04}.exr"));
        let colours = channel_minima(&file);
        assert!(colours.iter().any(|(n, _)| n == "objects.R"), "{colours:?}");
        // Colour and alpha (normals are signed).
        for (name, min) in colours.iter().filter(|(n, _)| !n.starts_with("N.")) {
            assert!(*min >= 0.0, "frame {f}: {name} down to {min}");
        }
        // The ball's centre: D of a constant world is the world, here between the keys.
        let ball = read_image(&file).unwrap().pixels[16 * 48 + 24].x;
        assert!(
            (0.0..=10.0 * 1.001).contains(&ball),
            "frame {f}: ball {ball}"
        );
        assert!(
            ball <= last * 1.001,
            "frame {f}: {ball} after {last}: not dimming"
        );
        if (4..=9).contains(&f) {
            assert_eq!(ball, 0.0, "frame {f}: both keys around it are black");
        }
        last = ball;
    }
}

/// `check` decodes every frame a render would read, and `render` refuses a bad one before
/// the first frame is written (step 10: a truncated frame 2 passed `check`, and `render`
/// wrote frame 1 before failing with a message naming only the image). The message names
/// the shot's file and the place of its world, the frame and the file; the exit is 2 (bad
/// input), and nothing is written. A frame holding NaN is refused the same way.
#[test]
fn check_and_render_refuse_a_bad_sequence_frame_before_any_frame() {
    let dir = tempfile::tempdir().unwrap();
    write_sequence(dir.path(), 6, 64);
    let path = shot(dir.path());
    let out = dir.path().join("out");
    let bad = dir.path().join("sky.0002.exr");
    let whole = std::fs::read(&bad).unwrap();
    let mut nan = Image::new(64, 32);
    nan.pixels.fill(Vec3::ONE);
    nan.pixels[100] = Vec3::new(f32::NAN, 0.0, 0.0);
    for what in ["truncated", "NaN"] {
        match what {
            "truncated" => std::fs::write(&bad, &whole[..whole.len() / 2]).unwrap(),
            _ => write_image(&bad, &nan, &Default::default()).unwrap(),
        }
        for command in ["check", "render"] {
            let o = worldproj(&[
                command,
                path.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{what} {command}: {err}");
            assert!(
                err.contains("shot.ron:3:")
                    && err.contains("world sequence frame 2")
                    && err.contains("sky.0002.exr"),
                "{what} {command}: {err}"
            );
            assert!(
                !out.exists() || files_in(&out).is_empty(),
                "{what} {command}: nothing written"
            );
        }
    }
    // Frames that read neither frame 2 nor a diffuse key made from it render.
    std::fs::write(&bad, &whole).unwrap();
    let o = worldproj(&["check", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// A scene's sky given as a sequence is refused for what it is first (step 10: with a frame
/// missing, the missing frame was reported, and the structural error only once it was
/// there): whatever frames exist, the message is that a scene's sky is one file.
#[test]
fn a_scene_sky_sequence_is_refused_as_such_first() {
    let dir = tempfile::tempdir().unwrap();
    write_sequence(dir.path(), 3, 64);
    let text = r#"Shot(
    name: "scene_seq",
    world: Scene(
        objects: [(name: "ball", shape: Sphere(radius: 1.0), material: Env(),
                   keys: [(frame: 1, position: (0.0, 0.0, -4.0))])],
        sky: File(path: "sky.{frame:04}.exr", projection: equirect),
        centre: (0.0, 0.0, 0.0),
        size: 16,
    ),
    camera: (lens: Perspective(fov: 40), keys: [(frame: 1, yaw: 0)]),
    resolution: (16, 8),
    frames: (1, 6),
    output: "out/f_{frame:04}.exr",
)"#;
    let path = dir.path().join("scene.ron");
    std::fs::write(&path, text).unwrap();
    for missing in [true, false] {
        if !missing {
            write_sequence(dir.path(), 6, 64);
        }
        let o = worldproj(&["check", path.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(
            err.contains("scene.ron:6:")
                && err.contains("a scene's sky is one file, not a sequence"),
            "frames missing: {missing}: {err}"
        );
        assert!(!err.contains("does not exist"), "{err}");
    }
}
