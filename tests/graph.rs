//! The shot as a task graph: a world rendered from models that changes (an object moves,
//! the centre follows one) is made at its key frames, each once; a frame range makes only
//! the keys it reads; frames are the same bit for bit however the shot is split, run in
//! parallel processes or killed and resumed; the on-disk cache serves a world only while
//! its inputs are unchanged.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{files_in, send_signal, worldproj_ok};
use glam::Vec3;
use worldproj::io::image_file::write_image;
use worldproj::scheduler::{run, RenderOptions, Silent, Summary, TaskCounts, CACHE_FOLDER};
use worldproj::world::Image;

/// A small equirect sky with a bright band (its value set by `sun`), written as EXR.
fn write_sky(path: &Path, sun: f32) {
    let (w, h) = (64, 32);
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let v = 1.0 - y as f32 / h as f32;
            let band = if (10..14).contains(&x) && y < 10 {
                sun
            } else {
                0.0
            };
            img.pixels[y * w + x] = Vec3::new(0.3 + v + band, 0.4 + v, 0.6 + v * 0.5);
        }
    }
    write_image(path, &img, &Default::default()).unwrap();
}

/// A tiny shot whose world is a scene with a moving ball and a ground, seen from a flying
/// diffuse ball the camera watches: frames 1-12, world and diffuse keys every 4 (1, 4, 8,
/// 12). `ball_end` is where the scene's ball is at frame 12; `size` the cube's face.
fn shot_text(ball_end: f32, size: usize) -> String {
    format!(
        r#"Shot(
    name: "tiny_graph",
    world: Scene(
        objects: [
            (name: "ground", shape: Plane(size: (20.0, 20.0)),
             material: Env(diffuse: (0.5, 0.45, 0.4)),
             keys: [(frame: 1, position: (0.0, -1.0, 0.0))]),
            (name: "ball", shape: Sphere(radius: 0.6),
             material: Env(diffuse: (0.8, 0.1, 0.1), specular: (0.1, 0.1, 0.1)),
             keys: [(frame: 1, position: (-2.0, 0.0, -3.0)),
                    (frame: 6, position: (0.0, 0.5, -3.0)),
                    (frame: 12, position: ({ball_end}, 0.0, -3.0))]),
        ],
        sky: File(path: "sky.exr", projection: equirect),
        follow: "flyer",
        size: {size},
        every: 4,
    ),
    diffuse: (every: 4, interpolate: linear),
    camera: (
        lens: Perspective(fov: 60),
        keys: [(frame: 1, position: (0.0, 0.3, 2.0), look_at: (0.0, 0.0, 0.0)),
               (frame: 12, position: (0.5, 0.3, 2.0), look_at: (0.5, 0.0, 0.0))],
    ),
    resolution: (64, 36),
    frames: (1, 12),
    output: "out/f_{{frame:04}}.exr",
    shutter: (angle: 180),
    objects: [
        (name: "flyer", shape: Sphere(radius: 0.4),
         material: Env(diffuse: (0.6, 0.6, 0.6), specular: (0.3, 0.3, 0.3)),
         keys: [(frame: 1, position: (0.0, 0.0, 0.0)), (frame: 12, position: (0.5, 0.1, 0.0))]),
    ],
)"#
    )
}

/// A folder holding the sky and the shot.
fn setup(ball_end: f32, size: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    write_sky(&dir.path().join("sky.exr"), 20.0);
    let shot = dir.path().join("shot.ron");
    std::fs::write(&shot, shot_text(ball_end, size)).unwrap();
    (dir, shot)
}

fn render(shot: &Path, frames: Option<&str>, out: &Path) -> Summary {
    let opts = RenderOptions {
        frames: frames.map(str::to_string),
        out: Some(out.to_path_buf()),
        ..RenderOptions::default()
    };
    run(shot, &opts, &Silent).unwrap()
}

/// Every channel of every layer of an EXR frame, by name, as the bits of its samples.
fn frame_bits(path: &Path) -> Vec<(String, Vec<u32>)> {
    use exr::prelude::{read_all_flat_layers_from_file, FlatSamples};
    let image = read_all_flat_layers_from_file(path).unwrap();
    let mut out = vec![];
    for layer in &image.layer_data {
        let layer_name = layer
            .attributes
            .layer_name
            .as_ref()
            .map_or(String::new(), |n| n.to_string());
        for ch in &layer.channel_data.list {
            let bits: Vec<u32> = match &ch.sample_data {
                FlatSamples::F16(v) => v.iter().map(|x| x.to_bits() as u32).collect(),
                FlatSamples::F32(v) => v.iter().map(|x| x.to_bits()).collect(),
                FlatSamples::U32(v) => v.clone(),
            };
            out.push((format!("{layer_name}.{}", ch.name), bits));
        }
    }
    out
}

/// The frames in `dir` (EXR files), by name.
fn frame_names(dir: &Path) -> Vec<String> {
    files_in(dir)
        .into_iter()
        .filter(|f| f.ends_with(".exr"))
        .collect()
}

/// The frames of `a` and `b` are the same files, byte for byte (every channel of every
/// layer, and the header).
fn same_frames(a: &Path, b: &Path, what: &str) {
    let names = frame_names(a);
    assert_eq!(names, frame_names(b), "{what}: the same frames");
    for name in &names {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(!frame_bits(&a.join(name)).is_empty(), "{name} has channels");
        assert!(x == y, "{what}: {name} differs");
    }
}

fn counts(
    worlds_made: usize,
    worlds_cached: usize,
    diffuse_made: usize,
    frames: usize,
) -> TaskCounts {
    TaskCounts {
        worlds_made,
        worlds_cached,
        diffuse_made,
        frames,
        stale_removed: 0,
    }
}

/// The keys every 4 of frames 1-12 are 1, 4, 8 and 12. A frame reads the world of the
/// nearest (the earlier of two as near) and the diffuse maps of the keys around it.
/// The whole shot makes each key once; frames 5-6 read world 4 and diffuse keys 4 and 8,
/// so worlds 4 and 8 are made (8 for its diffuse map alone); frame 12 reads key 12 alone.
#[test]
fn each_task_runs_once_and_a_range_makes_only_what_it_reads() {
    let (dir, shot) = setup(2.0, 24);
    let all = render(&shot, None, &dir.path().join("all"));
    assert_eq!(all.tasks, counts(4, 0, 4, 12));
    let some = render(&shot, Some("5-6"), &dir.path().join("some"));
    assert_eq!(some.tasks, counts(2, 0, 2, 2));
    let last = render(&shot, Some("12"), &dir.path().join("last"));
    assert_eq!(last.tasks, counts(1, 0, 1, 1));
    // Run again into the same folder: every world comes from the cache.
    let again = render(&shot, None, &dir.path().join("all"));
    assert_eq!(again.tasks, counts(0, 4, 4, 12));
    // With --no-cache nothing is read or written there.
    let opts = RenderOptions {
        out: Some(dir.path().join("nocache")),
        no_cache: true,
        ..RenderOptions::default()
    };
    let plain = run(&shot, &opts, &Silent).unwrap();
    assert_eq!(plain.tasks, counts(4, 0, 4, 12));
    assert!(!dir.path().join("nocache").join(CACHE_FOLDER).exists());
    // The same frames, cache or none.
    same_frames(
        &dir.path().join("all"),
        &dir.path().join("nocache"),
        "cache or none",
    );
}

/// A world that never changes is made once, and its diffuse map once, whatever the frames.
#[test]
fn a_static_world_is_made_once() {
    let (dir, shot) = setup(2.0, 24);
    let text = shot_text(2.0, 24)
        .replace("follow: \"flyer\",", "centre: (0.0, 0.0, 0.0),")
        .replace("(frame: 6, position: (0.0, 0.5, -3.0)),", "")
        .replace(
            &format!("(frame: 12, position: ({}, 0.0, -3.0))", 2.0f32),
            "",
        );
    assert!(
        !text.contains("frame: 6, position"),
        "the ball stands still"
    );
    std::fs::write(&shot, text).unwrap();
    let s = render(&shot, None, &dir.path().join("out"));
    assert_eq!(s.tasks, counts(1, 0, 1, 12));
}

/// Frames are the same files, byte for byte, rendered in one go, in chunks in any order
/// (each chunk its own run, sharing the cache), and with no cache at all.
#[test]
fn frames_are_identical_in_one_go_and_in_chunks() {
    let (dir, shot) = setup(2.0, 24);
    let one = dir.path().join("one");
    render(&shot, None, &one);
    let chunks = dir.path().join("chunks");
    for range in ["9-12", "1-3", "7,5", "4,6,8"] {
        render(&shot, Some(range), &chunks);
    }
    assert_eq!(frame_names(&one).len(), 12);
    same_frames(&one, &chunks, "in chunks");
}

/// Two processes rendering halves of the shot into one folder at once share the cache
/// (each may make a world the other is making; entries are written whole and renamed), and
/// a render killed with SIGKILL mid-way is resumed by --skip-existing: the frames equal a
/// plain render's, and no temporary or half-written entry is left or served.
#[test]
fn two_processes_and_a_killed_render_give_the_same_frames() {
    let (dir, shot) = setup(2.0, 48);
    let plain = dir.path().join("plain");
    let opts = RenderOptions {
        out: Some(plain.clone()),
        no_cache: true,
        ..RenderOptions::default()
    };
    run(&shot, &opts, &Silent).unwrap();

    let shared = dir.path().join("shared");
    let spawn = |frames: &str, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .args([
                "render",
                shot.to_str().unwrap(),
                "--frames",
                frames,
                "--out",
            ])
            .arg(out)
            .args(["--no-progress-bar", "--threads", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let (a, b) = (spawn("1-6", &shared), spawn("5-12", &shared));
    for child in [a, b] {
        let o = child.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    same_frames(&shared, &plain, "two processes at once");
    let entries = files_in(&shared.join(CACHE_FOLDER));
    assert!(
        entries
            .iter()
            .all(|f| f.starts_with("world-") && f.ends_with(".exr")),
        "only whole entries are left: {entries:?}"
    );

    // Killed as soon as it has written a cache entry or a frame, then resumed.
    let killed = dir.path().join("killed");
    let child = spawn("1-12", &killed);
    let t0 = std::time::Instant::now();
    while files_in(&killed).iter().all(|f| !f.ends_with(".exr"))
        && files_in(&killed.join(CACHE_FOLDER)).is_empty()
    {
        assert!(t0.elapsed().as_secs() < 120, "nothing was written");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    send_signal(&child, "KILL");
    let _ = child.wait_with_output();
    worldproj_ok(&[
        "render",
        shot.to_str().unwrap(),
        "--out",
        killed.to_str().unwrap(),
        "--skip-existing",
        "--no-progress-bar",
    ]);
    same_frames(&killed, &plain, "killed and resumed");
}

/// A half-written entry (a file cut short) or one of other inputs under an entry's name is
/// never served: the world is made again and the entry replaced.
#[test]
fn a_damaged_cache_entry_is_made_again() {
    let (dir, shot) = setup(2.0, 24);
    let out = dir.path().join("out");
    render(&shot, Some("1"), &out);
    let cache = out.join(CACHE_FOLDER);
    let entries = files_in(&cache);
    assert_eq!(entries.len(), 1);
    let entry = cache.join(&entries[0]);
    let bytes = std::fs::read(&entry).unwrap();
    let whole = frame_bits(&entry);
    std::fs::write(&entry, &bytes[..bytes.len() / 2]).unwrap();
    let s = render(&shot, Some("1"), &out);
    assert_eq!(s.tasks, counts(1, 0, 1, 1), "the cut entry is not served");
    assert!(frame_bits(&entry) == whole, "and is replaced whole");
    let s = render(&shot, Some("1"), &out);
    assert_eq!(s.tasks, counts(0, 1, 1, 1));
}

/// Changing an input invalidates exactly the entries that depend on it: moving the ball's
/// last key changes its path after frame 1 (Catmull-Rom: the key's neighbours' tangents
/// change too), so key 1's world is still served and keys 4, 8 and 12 are made again; a new
/// sky file or another cube size invalidates every entry.
#[test]
fn changed_inputs_invalidate_exactly_their_entries() {
    let (dir, shot) = setup(2.0, 24);
    let out = dir.path().join("out");
    assert_eq!(render(&shot, None, &out).tasks, counts(4, 0, 4, 12));
    std::fs::write(&shot, shot_text(3.0, 24)).unwrap();
    assert_eq!(render(&shot, None, &out).tasks, counts(3, 1, 4, 12));
    // Unchanged since: all served.
    assert_eq!(render(&shot, None, &out).tasks, counts(0, 4, 4, 12));
    // The sky file's bytes.
    write_sky(&dir.path().join("sky.exr"), 25.0);
    assert_eq!(render(&shot, None, &out).tasks, counts(4, 0, 4, 12));
    // The size.
    std::fs::write(&shot, shot_text(3.0, 16)).unwrap();
    assert_eq!(render(&shot, None, &out).tasks, counts(4, 0, 4, 12));
}

/// `worldproj plan` prints the graph without rendering: the keys and each task with what it
/// reads, and writes nothing.
#[test]
fn plan_prints_the_graph_and_renders_nothing() {
    let (dir, shot) = setup(2.0, 24);
    let out = worldproj_ok(&["plan", shot.to_str().unwrap(), "--frames", "5-6"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("world keys: 1, 4, 8, 12"), "{text}");
    assert!(
        text.contains("diffuse keys: 1, 4, 8, 12 (linear between)"),
        "{text}"
    );
    let line = |task: &str| {
        text.lines()
            .find(|l| l.starts_with(task))
            .unwrap_or_else(|| panic!("no {task} in\n{text}"))
            .to_string()
    };
    assert!(line("frame@5 ").contains("world@4, diffuse@4, diffuse@8"));
    assert!(line("diffuse@8 ").ends_with("world@8"));
    assert!(
        !text.contains("world@1 "),
        "key 1 is not read by frames 5-6:\n{text}"
    );
    assert!(text.contains("   2 world tasks"), "{text}");
    assert!(!dir.path().join("out").exists(), "plan renders nothing");
}

/// `far_beyond:` splits a scene by its objects' bounds: a sphere wholly nearer the centre
/// than the split and one that straddles it are rendered each frame (they are in the frame's
/// objects level, not in the world behind it); one wholly beyond is in the far world (the
/// background) and not in the objects level.
#[test]
fn far_beyond_puts_objects_in_the_near_or_far_level_by_their_bounds() {
    use worldproj::io::shot::Shot;
    use worldproj::scheduler::Job;
    let dir = tempfile::tempdir().unwrap();
    let red = "material: Env(diffuse: (0.9, 0.05, 0.05))";
    let text = format!(
        r#"Shot(
    name: "split",
    world: Scene(
        objects: [
            (name: "near", shape: Sphere(radius: 1.0), {red},
             keys: [(frame: 1, position: (-3.0, 0.0, -4.0))]),
            (name: "straddles", shape: Sphere(radius: 1.0), {red},
             keys: [(frame: 1, position: (0.0, 0.0, -10.5))]),
            (name: "far", shape: Sphere(radius: 1.0), {red},
             keys: [(frame: 1, position: (9.0, 0.0, -12.0))]),
        ],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 64,
        far_beyond: 10.0,
    ),
    camera: (lens: Perspective(fov: 90), keys: [(frame: 1, position: (0.0, 0.0, 0.0))]),
    resolution: (96, 48),
    frames: (1, 1),
    output: "out/f.exr",
)"#
    );
    let path = dir.path().join("split.ron");
    std::fs::write(&path, text).unwrap();
    let job = Job::new(Shot::load(&path).unwrap(), &[1], true).unwrap();
    let frame = job.render_frame(1, false).unwrap();
    let layers = frame.layers.expect("near objects make an objects level");
    let at = |x: usize| 24 * 96 + x;
    // Perspective, 90 degrees across: x / -z maps to the frame's [-1, 1].
    let (near, straddles, far) = (at(12), at(48), at(84));
    assert!(layers.objects.alpha[near] > 0.99);
    assert!(layers.objects.alpha[straddles] > 0.99);
    assert_eq!(layers.objects.alpha[far], 0.0);
    let redness = |c: Vec3| c.x / c.z.max(1e-6);
    assert!(
        redness(layers.background.pixels[far]) > 3.0,
        "the far sphere is behind"
    );
    for p in [near, straddles] {
        assert!(
            redness(layers.background.pixels[p]) < 1.5,
            "a near sphere is not in the far world"
        );
    }
    // Without the split all three are in the world and none is rendered per frame.
    let whole = std::fs::read_to_string(&path)
        .unwrap()
        .replace("far_beyond: 10.0,", "");
    std::fs::write(&path, whole).unwrap();
    let job = Job::new(Shot::load(&path).unwrap(), &[1], true).unwrap();
    let frame = job.render_frame(1, false).unwrap();
    assert!(frame.layers.is_none());
    for p in [near, straddles, far] {
        assert!(redness(frame.image.pixels[p]) > 3.0);
    }
}

/// `diffuse:` is checked where it is written.
#[test]
fn bad_diffuse_keys_are_placed() {
    let (dir, shot) = setup(2.0, 24);
    for (from, to, want) in [
        (
            "diffuse: (every: 4,",
            "diffuse: (every: 0,",
            "every must be at least 1",
        ),
        ("interpolate: linear", "interpolate: quadratic", "quadratic"),
    ] {
        std::fs::write(&shot, shot_text(2.0, 24).replace(from, to)).unwrap();
        let o = common::worldproj(&["render", shot.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{err}");
        assert!(
            err.contains("shot.ron:19:"),
            "placed on the diffuse line: {err}"
        );
    }
    assert!(!dir.path().join("out").exists());
}

/// A scene only the camera sees (no object reflects it) is baked only on the faces some
/// frame of the shot sees: a camera looking up never has the lower half made, and its frames
/// are those of a bake of every face, bit for bit.
#[test]
fn a_scene_seen_only_looking_up_has_no_lower_half_baked() {
    use worldproj::io::shot::Shot;
    use worldproj::math::geom::CubeFace;
    use worldproj::scheduler::Job;
    let dir = tempfile::tempdir().unwrap();
    let text = r#"Shot(
    name: "up",
    world: Scene(
        objects: [(name: "ball", shape: Sphere(radius: 1.0),
                   material: Env(diffuse: (0.9, 0.2, 0.1)),
                   keys: [(frame: 1, position: (0.0, 6.0, -3.0))])],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 32,
    ),
    camera: (lens: Perspective(fov: 50),
             keys: [(frame: 1, pitch: 55), (frame: 3, yaw: 40, pitch: 60)]),
    resolution: (64, 36),
    frames: (1, 3),
    output: "out/f_{frame}.exr",
)"#;
    let path = dir.path().join("up.ron");
    std::fs::write(&path, text).unwrap();
    let job = Job::new(Shot::load(&path).unwrap(), &[1, 2, 3], true).unwrap();
    let faces = job.baked_faces();
    assert!(faces.contains(CubeFace::PosY), "{faces:?}");
    assert!(
        !faces.contains(CubeFace::NegY),
        "the lower face is not baked: {faces:?}"
    );
    assert!(faces.len() < 6);
    let (planned, all) = (dir.path().join("planned"), dir.path().join("all"));
    for (out, no_plan) in [(&planned, false), (&all, true)] {
        let opts = RenderOptions {
            out: Some(out.clone()),
            no_plan,
            ..RenderOptions::default()
        };
        run(&path, &opts, &Silent).unwrap();
    }
    same_frames(&planned, &all, "planned faces against every face");
}

/// `--keys-only` makes every key's world into the cache and renders no frame; asked to stop,
/// it starts no key and says it was stopped (so a farm's frames step does not follow it as if
/// it had finished).
#[test]
fn keys_only_fills_the_cache_and_a_stop_is_reported() {
    let (dir, shot) = setup(2.0, 24);
    let out = dir.path().join("out");
    let opts = RenderOptions {
        out: Some(out.clone()),
        keys_only: true,
        ..RenderOptions::default()
    };
    let stopped = RenderOptions {
        stop: {
            let s = worldproj::scheduler::Stop::new();
            s.request(15);
            s
        },
        ..opts.clone()
    };
    let s = run(&shot, &stopped, &Silent).unwrap();
    assert_eq!(s.stopped.map(|x| x.0), Some(15));
    assert_eq!(s.tasks.worlds_made, 0);
    let s = run(&shot, &opts, &Silent).unwrap();
    assert_eq!((s.tasks.worlds_made, s.rendered, s.stopped), (4, 0, None));
    assert_eq!(files_in(&out.join(CACHE_FOLDER)).len(), 4);
    assert!(frame_names(&out).is_empty(), "no frame rendered");
    // The frames then read every world from the cache.
    let s = render(&shot, None, &out);
    assert_eq!(s.tasks, counts(0, 4, 4, 12));
}

/// The cache names an entry by what its inputs are, not by how the shot's path was spelled
/// (step 10): the same shot reached through `..`, through a symbolic link to its folder and
/// by a relative path from another folder reads the entries the first run made, and no
/// second copy of any entry is written. A model in the scene makes its path part of the
/// inputs too.
#[test]
fn cache_entries_do_not_depend_on_how_the_shot_path_is_spelled() {
    let (dir, shot) = setup(2.0, 24);
    std::fs::copy(
        common::repo().join("assets/models/box.obj"),
        dir.path().join("box.obj"),
    )
    .unwrap();
    let text = std::fs::read_to_string(&shot).unwrap().replacen(
        "        objects: [\n",
        "        objects: [\n            (name: \"crate\", shape: Mesh(path: \"box.obj\"), \
         material: Env(diffuse: (0.5, 0.4, 0.3)), keys: [(frame: 1, position: (1.5, -0.5, -3.0))]),\n",
        1,
    );
    std::fs::write(&shot, text).unwrap();
    let out = dir.path().join("out");
    let keys_only = RenderOptions {
        out: Some(out.clone()),
        keys_only: true,
        ..RenderOptions::default()
    };
    let first = run(&shot, &keys_only, &Silent).unwrap();
    assert_eq!(first.tasks.worlds_made, 4);
    let entries = files_in(&out.join(CACHE_FOLDER));
    assert_eq!(entries.len(), 4);

    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let dotted = dir.path().join("sub/../shot.ron");
    let s = run(&dotted, &keys_only, &Silent).unwrap();
    assert_eq!((s.tasks.worlds_made, s.tasks.worlds_cached), (0, 4));
    #[cfg(unix)]
    let link = {
        let link = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(dir.path(), link.path().join("to")).unwrap();
        link
    };
    // A relative path from another folder, through the binary (the current folder is the
    // process's): through the symbolic link, and from the shot's own folder.
    let mut runs = vec![(dir.path().join("sub"), PathBuf::from("../shot.ron"))];
    #[cfg(unix)]
    runs.push((link.path().to_path_buf(), PathBuf::from("to/shot.ron")));
    for (cwd, spelled) in runs {
        let o = Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .current_dir(&cwd)
            .arg("render")
            .arg(&spelled)
            .arg("--out")
            .arg(&out)
            .args(["--keys-only", "--no-progress-bar"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("0 worlds made, 4 read from the cache"),
            "{} from {}: {err}",
            spelled.display(),
            cwd.display()
        );
    }
    assert_eq!(files_in(&out.join(CACHE_FOLDER)), entries, "no second copy");
}

/// A world made at key frames tells its size truly (step 10: `check` and the summary said
/// "world 0.0 MiB" of Scene and sequence worlds): `check` says how many keys it is made at,
/// and the render's summary gives the largest key world's memory, which for a scene of 24^2
/// faces is at least its six faces of 32-bit RGB.
#[test]
fn a_changing_world_tells_its_size() {
    let (dir, shot) = setup(2.0, 24);
    let o = worldproj_ok(&["check", shot.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("the world changes: it is made at 4 key frames"),
        "{text}"
    );
    assert!(!text.contains("0.0 MiB"), "{text}");
    let out = dir.path().join("out");
    let o = worldproj_ok(&[
        "render",
        shot.to_str().unwrap(),
        "--frames",
        "1-2",
        "--out",
        out.to_str().unwrap(),
        "--no-progress-bar",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    let mib: f64 = err
        .split("worlds up to ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no world size in {err}"));
    let faces = 6.0 * 24.0 * 24.0 * 12.0 / (1 << 20) as f64;
    assert!(mib >= faces, "{mib} MiB against the faces' {faces} MiB");
    let s = render(&shot, Some("1-2"), &dir.path().join("lib"));
    assert!(s.world_mib >= faces && s.world_keys == Some(4), "{s:?}");
}

/// `check` and `plan` take a sequence file, as `render` does (step 10: they refused it as
/// "Expected struct `Shot`"): a line per shot, each shot's plan, and an error in any shot
/// named by its file.
#[test]
fn check_and_plan_take_a_sequence_file() {
    let (dir, shot) = setup(2.0, 24);
    let seq = dir.path().join("reel.ron");
    std::fs::write(
        &seq,
        "Sequence(name: \"reel\", output: \"out\", shots: [(path: \"shot.ron\", frames: \"1-4\")])\n",
    )
    .unwrap();
    let o = worldproj_ok(&["check", seq.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("shot.ron: ok: 4 frames to render")
            && text.contains("reel.ron: ok: sequence \"reel\", 1 shot"),
        "{text}"
    );
    let o = worldproj_ok(&["plan", seq.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("shot \"tiny_graph\"") && text.contains("world keys: 1, 4"),
        "{text}"
    );
    assert!(!dir.path().join("out").exists(), "nothing rendered");
    // A shot of the sequence that does not validate: named by its file.
    let bad = std::fs::read_to_string(&shot)
        .unwrap()
        .replace("size: 24", "size: 0");
    std::fs::write(&shot, bad).unwrap();
    for command in ["check", "plan"] {
        let o = common::worldproj(&[command, seq.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{command}: {err}");
        assert!(err.contains("shot.ron:"), "{command}: {err}");
    }
}
