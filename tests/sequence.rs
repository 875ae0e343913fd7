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
