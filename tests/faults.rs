//! Faults a long unattended render meets, and mistakes that used to render without a word
//! (step 5): a closed or full standard error, a closed standard output, frames outside the
//! shot, and keys whose written angles a rotation between two keys cannot follow.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::*;

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

/// A small shot over the procedural sky: frames 1-4, `keys` as written, frames into `out`.
fn shot(dir: &Path, keys: &str) -> PathBuf {
    let out = dir.join("out").to_string_lossy().replace('\\', "/");
    let text = format!(
        "(\n    name: \"faults\",\n    world: Sky(()),\n    camera: (\n        lens: \
         Perspective(fov: 60),\n        keys: [\n{keys}\n        ],\n    ),\n    resolution: \
         (24, 16),\n    frames: (1, 4),\n    output: \"{out}/f_{{frame:04}}.exr\",\n)\n"
    );
    let path = dir.join("shot.ron");
    std::fs::write(&path, text).unwrap();
    path
}

const PAN: &str = "            (frame: 1, yaw: 0),\n            (frame: 4, yaw: -90),";

const ALL: [&str; 4] = ["f_0001.exr", "f_0002.exr", "f_0003.exr", "f_0004.exr"];

/// Progress lines to a pipe whose reader has gone (`2>&1 | head -n 1`) must not stop the
/// render: every frame is written and the exit is clean.
#[test]
fn closed_stderr_does_not_stop_a_render() {
    let dir = tempfile::tempdir().unwrap();
    let shot = shot(dir.path(), PAN);
    let mut child = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["render", s(&shot), "--no-progress-bar"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the only reader before anything is written: every progress line meets EPIPE.
    drop(child.stderr.take());
    let status = child.wait().unwrap();
    assert!(status.success(), "render with a closed stderr: {status}");
    assert_eq!(files_in(&dir.path().join("out")), ALL);
}

/// A full standard error (`2>/dev/full`) is ignored as well.
#[test]
fn full_stderr_does_not_stop_a_render() {
    let full = Path::new("/dev/full");
    if !full.exists() {
        skip(
            "full_stderr_does_not_stop_a_render",
            "no /dev/full here",
            "a Linux system has it",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shot = shot(dir.path(), PAN);
    let status = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["render", s(&shot), "--no-progress-bar"])
        .stdout(Stdio::null())
        .stderr(std::fs::OpenOptions::new().write(true).open(full).unwrap())
        .status()
        .unwrap();
    assert!(status.success(), "render with a full stderr: {status}");
    assert_eq!(files_in(&dir.path().join("out")), ALL);
}

/// `info FILE | head`: the result's reader went away, so the command stops quietly with the
/// shells' broken-pipe code (141), not a panic.
#[test]
fn closed_stdout_ends_info_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["info", s(&courtyard())])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "info panicked:\n{err}");
    assert_eq!(out.status.code(), Some(141), "stderr:\n{err}");
    assert!(
        err.is_empty(),
        "a broken pipe is not an error to report:\n{err}"
    );
}

/// Frames outside the shot's range are refused with the range, and nothing is written;
/// `--hold` renders them with the camera held.
#[test]
fn frames_outside_the_shot_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let shot = shot(dir.path(), PAN);
    for frames in ["0", "100", "3-5", "99999999999"] {
        let o = worldproj(&["render", s(&shot), "--frames", frames]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "--frames {frames} rendered");
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.contains("outside the shot's frames 1-4") && err.contains(s(&shot)),
            "--frames {frames}: {err}"
        );
        assert!(files_in(&dir.path().join("out")).is_empty(), "{frames}");
    }
    worldproj_ok(&["render", s(&shot), "--frames", "5", "--hold"]);
    let held = worldproj::io::image_file::read_image(&dir.path().join("out/f_0005.exr"));
    worldproj_ok(&["render", s(&shot), "--frames", "4"]);
    let last = worldproj::io::image_file::read_image(&dir.path().join("out/f_0004.exr"));
    assert_eq!(
        held.unwrap(),
        last.unwrap(),
        "a held frame is the last key's"
    );
}

/// Keys whose written yaw, pitch or roll differ by 180 degrees or more would turn the short
/// way (yaw 0 to -200 rendered as 0 to +160): refused at the key, with the short way named;
/// the same pan with a key between renders.
#[test]
fn turns_of_half_a_circle_between_keys_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (angle, keys) in [
        (
            "yaw",
            "            (frame: 1, yaw: 0),\n            (frame: 4, yaw: -200),",
        ),
        (
            "pitch",
            "            (frame: 1, pitch: -90),\n            (frame: 4, pitch: 90),",
        ),
        (
            "roll",
            "            (frame: 1),\n            (frame: 4, roll: 270),",
        ),
    ] {
        let shot = shot(dir.path(), keys);
        let o = worldproj(&["render", s(&shot)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{angle}: rendered");
        assert!(!err.contains("panicked"), "{err}");
        // The second key is on line 8 of the shot.
        assert!(err.contains(&format!("{}:8:", s(&shot))), "{angle}: {err}");
        assert!(
            err.contains(&format!("key 2: {angle} goes from")) && err.contains("shorter way"),
            "{angle}: {err}"
        );
        assert!(files_in(&dir.path().join("out")).is_empty());
    }
    let o = worldproj(&[
        "render",
        s(&shot(
            dir.path(),
            "            (frame: 1, yaw: 0),\n            (frame: 4, yaw: -200),",
        )),
    ]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("(+160 degrees)"));
    let three = "            (frame: 1, yaw: 0),\n            (frame: 3, yaw: -100),\n            \
                 (frame: 4, yaw: -200),";
    worldproj_ok(&["render", s(&shot(dir.path(), three))]);
    assert_eq!(files_in(&dir.path().join("out")), ALL);
}

/// Non-finite numbers on the command line are refused by name before anything is read (they
/// used to write NaN or black frames with exit 0); so is a shot's preview exposure of inf.
#[test]
fn non_finite_numbers_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let input = courtyard();
    for (opt, v) in [
        ("--yaw", "nan"),
        ("--pitch", "inf"),
        ("--exposure", "nan"),
        ("--exposure=-inf", ""),
        ("--fov", "NaN"),
        ("--from-yaw", "inf"),
    ] {
        let mut args = vec!["convert", s(&input), s(&out), "--to", "equirect", opt];
        if !v.is_empty() {
            args.push(v);
        }
        let o = worldproj(&args);
        let opt = opt.split('=').next().unwrap_or(opt);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{opt} {v}: accepted");
        assert!(
            err.contains(opt) && err.contains("expected a finite number"),
            "{opt} {v}: {err}"
        );
        assert!(!out.exists(), "{opt} {v}: wrote an output");
    }
    let shot = shot(dir.path(), PAN);
    let text = std::fs::read_to_string(&shot).unwrap().replace(
        "    frames: (1, 4),",
        "    frames: (1, 4),\n    preview: (output: \"p_{frame:04}.png\", exposure: inf),",
    );
    std::fs::write(&shot, text).unwrap();
    let o = worldproj(&["render", s(&shot)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "exposure: inf rendered");
    assert!(
        err.contains(&format!("{}:13:", s(&shot))) && err.contains("expected a finite number"),
        "{err}"
    );
    assert!(files_in(&dir.path().join("out")).is_empty());
}

/// A long render of the shipped HDRI (frames 1-400 at 640x360), frames into `dir/out`.
fn long_shot(dir: &Path) -> PathBuf {
    let out = dir.join("out").to_string_lossy().replace('\\', "/");
    let world = courtyard().to_string_lossy().replace('\\', "/");
    let text = format!(
        "(\n    name: \"long\",\n    world: File(path: \"{world}\"),\n    camera: (\n        \
         lens: Perspective(fov: 60),\n        keys: [(frame: 1, yaw: 0), (frame: 400, yaw: \
         -90)],\n    ),\n    resolution: (640, 360),\n    frames: (1, 400),\n    output: \
         \"{out}/f_{{frame:04}}.exr\",\n)\n"
    );
    let path = dir.join("long.ron");
    std::fs::write(&path, text).unwrap();
    path
}

/// Waits (up to a minute) until `dir` holds a finished frame.
fn wait_for_a_frame(dir: &Path) {
    for _ in 0..600 {
        if files_in(dir).iter().any(|f| f.starts_with("f_")) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    panic!("no frame was written within a minute");
}

/// SIGINT and SIGTERM stop a render: no new frame starts, those in flight are written, no
/// temporary is left, the message names the frames written (which are complete images), and
/// the exit code is 128 + the signal's number.
#[test]
fn interrupted_renders_leave_complete_frames_and_no_temporary() {
    use worldproj::pipeline::frames::parse_frames;
    for (signal, code) in [("INT", 130), ("TERM", 143)] {
        let dir = tempfile::tempdir().unwrap();
        let shot = long_shot(dir.path());
        let child = Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .args(["render", s(&shot), "--no-progress-bar"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = dir.path().join("out");
        wait_for_a_frame(&out);
        send_signal(&child, signal);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "SIG{signal}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        let prefix = format!("stopped by SIG{signal}: frames ");
        let range = err
            .lines()
            .find_map(|l| l.strip_prefix(&prefix))
            .and_then(|rest| rest.split(' ').next())
            .unwrap_or_else(|| panic!("SIG{signal}: no stop message:\n{err}"));
        let listed = parse_frames(range).unwrap();
        let files = files_in(&out);
        assert!(
            files
                .iter()
                .all(|f| f.starts_with("f_") && f.ends_with(".exr")),
            "SIG{signal}: a temporary or stray file was left: {files:?}"
        );
        let want: Vec<String> = listed.iter().map(|f| format!("f_{f:04}.exr")).collect();
        assert_eq!(
            files, want,
            "SIG{signal}: the message lists the frames written"
        );
        assert!(
            listed.len() < 400,
            "SIG{signal}: the render was not stopped"
        );
        for f in &files {
            let img = worldproj::io::image_file::read_image(&out.join(f)).unwrap();
            assert_eq!((img.width, img.height), (640, 360), "{f}");
        }
    }
}

/// A sequence stopped by SIGTERM in its second shot says what every shot wrote (step 10:
/// it said "no frame was written" of a reel whose first shot had written all its frames).
#[test]
fn a_stopped_sequence_says_what_each_shot_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let first = shot(dir.path(), PAN);
    long_shot(dir.path());
    let third = std::fs::read_to_string(&first)
        .unwrap()
        .replace("name: \"faults\"", "name: \"third\"");
    std::fs::write(dir.path().join("third.ron"), third).unwrap();
    let seq = dir.path().join("reel.ron");
    std::fs::write(
        &seq,
        format!(
            "Sequence(name: \"reel\", output: \"{}\", shots: [(path: \"shot.ron\"), \
             (path: \"long.ron\"), (path: \"third.ron\", frames: \"2\")])\n",
            s(&dir.path().join("reel")).replace('\\', "/")
        ),
    )
    .unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["render", s(&seq), "--no-progress-bar"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for_a_frame(&dir.path().join("reel/long"));
    send_signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(143), "{err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("stopped by SIGTERM: "))
        .unwrap_or_else(|| panic!("no stop message:\n{err}"));
    assert!(
        line.contains("faults: frames 1-4 are written; long: frames "),
        "{line}"
    );
    assert!(line.contains("not rendered; third: not started"), "{line}");
    assert_eq!(files_in(&dir.path().join("reel/faults")), ALL);
}

/// A signal while a key world is being rendered from models is answered at once, and the
/// bake ends at its next face (step 10: Ctrl-C gave no word for seconds, the bake ran to
/// its end and was stored). Nothing is written: no frame, no cache entry.
#[test]
fn a_signal_during_a_world_bake_is_answered_and_ends_it() {
    use std::io::{BufRead, BufReader};
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["render"])
        .arg(repo().join("shots/plate1_flyby.ron"))
        .args(["--frames", "1", "--no-progress-bar", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stderr.take().unwrap()).lines();
    let mut seen = vec![];
    // The progress says when the bake of frame 1's world (seconds of work) starts.
    for l in lines.by_ref() {
        let l = l.unwrap();
        seen.push(l.clone());
        if l == "world at key frame 1: making" {
            break;
        }
    }
    assert!(
        seen.last().is_some_and(|l| l.ends_with("making")),
        "{seen:?}"
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    let t0 = std::time::Instant::now();
    send_signal(&child, "INT");
    let rest: Vec<String> = lines.map(|l| l.unwrap()).collect();
    let status = child.wait().unwrap();
    let seconds = t0.elapsed().as_secs_f64();
    assert_eq!(status.code(), Some(130), "{rest:?}");
    assert!(
        rest.first()
            .is_some_and(|l| l.starts_with("SIGINT: stopping")),
        "the signal is answered first: {rest:?}"
    );
    assert!(
        rest.iter()
            .any(|l| l.starts_with("stopped by SIGINT: no frame was written")),
        "{rest:?}"
    );
    assert!(
        !rest
            .iter()
            .any(|l| l.contains("world at key frame 1:") && !l.ends_with("making")),
        "the bake did not finish: {rest:?}"
    );
    let cache: Vec<String> = files_in(&out.join(".worldproj-cache"));
    assert!(cache.is_empty(), "no world stored: {cache:?}");
    assert!(
        files_in(&out).iter().all(|f| f == ".worldproj-cache"),
        "{:?}",
        files_in(&out)
    );
    // A face of plate1_flyby's 1024^2 cube takes about a second here; the whole cube 6.
    assert!(seconds < 30.0, "{seconds} s");
}

/// After a SIGKILL, the next render of the same outputs removes the temporaries the dead
/// process left (its PID is not alive and it has not been written for a while), and only
/// those: a live process's, a fresh one's and another file's stay.
#[test]
fn temporaries_of_killed_renders_are_removed() {
    if !Path::new("/proc/self").exists() {
        skip(
            "temporaries_of_killed_renders_are_removed",
            "no /proc here, so no process can be known dead",
            "mount /proc",
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let shot = shot(dir.path(), PAN);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    // A PID above Linux's largest (2^22) belongs to no process.
    let dead = 4_194_400;
    let old = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
    let make = |name: &str, aged: bool| {
        let p = out.join(name);
        let f = std::fs::File::create(&p).unwrap();
        std::io::Write::write_all(&mut &f, b"half a frame").unwrap();
        if aged {
            f.set_modified(old).unwrap();
        }
        p
    };
    let stale = make(&format!(".f_0002.exr.partial-{dead}"), true);
    let fresh = make(&format!(".f_0003.exr.partial-{dead}"), false);
    let live = make(&format!(".f_0003.exr.partial-{}", std::process::id()), true);
    let other = make(&format!(".notes.txt.partial-{dead}"), true);
    let o = worldproj_ok(&["render", s(&shot), "--no-progress-bar"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !stale.exists(),
        "the dead render's temporary is still there"
    );
    assert!(fresh.exists() && live.exists() && other.exists());
    assert!(
        err.contains("removed 1 temporary file that killed renders"),
        "{err}"
    );
    assert!(err.contains("rendered 4 frames (0 skipped)"), "{err}");
}

/// `--skip-existing` skips only complete frames of this shot: a zero-byte file, a truncated
/// one, another shot's frame, a frame rendered with other settings and a foreign EXR are
/// rendered again (each named with why), and a valid frame whose PNG preview is missing
/// gets the preview alone, its EXR untouched.
#[test]
fn skip_existing_trusts_only_this_shots_complete_frames() {
    use worldproj::io::image_file::{read_exr_header, read_image, write_image, Display};
    let dir = tempfile::tempdir().unwrap();
    let keys = PAN;
    let path = shot(dir.path(), keys);
    let with_preview = std::fs::read_to_string(&path).unwrap().replace(
        "    frames: (1, 4),",
        "    frames: (1, 4),\n    preview: (output: \"OUT/p_{frame:04}.png\"),",
    );
    let out = dir.path().join("out");
    let with_preview = with_preview.replace("OUT", &out.to_string_lossy().replace('\\', "/"));
    std::fs::write(&path, &with_preview).unwrap();
    worldproj_ok(&["render", s(&path), "--no-progress-bar"]);
    let stamp = read_exr_header(&out.join("f_0004.exr"))
        .unwrap()
        .stamp
        .unwrap();
    assert_eq!((stamp.shot.as_str(), stamp.frame), ("faults", 4));
    let info = worldproj_ok(&["info", s(&out.join("f_0004.exr"))]);
    assert!(
        String::from_utf8_lossy(&info.stdout).contains("rendered: frame 4 of shot \"faults\""),
        "info names the frame's shot"
    );

    // Frame 1: zero bytes; 2: truncated; 3: frame 3 of another shot; 4 stays valid but its
    // preview goes.
    std::fs::write(out.join("f_0001.exr"), b"").unwrap();
    let whole = std::fs::read(out.join("f_0002.exr")).unwrap();
    std::fs::write(out.join("f_0002.exr"), &whole[..whole.len() / 2]).unwrap();
    let other_dir = tempfile::tempdir().unwrap();
    let other = with_preview.replace("name: \"faults\"", "name: \"other\"");
    let other_path = other_dir.path().join("other.ron");
    std::fs::write(&other_path, other).unwrap();
    worldproj_ok(&[
        "render",
        s(&other_path),
        "--frames",
        "3",
        "--no-progress-bar",
    ]);
    assert_eq!(
        read_exr_header(&out.join("f_0003.exr"))
            .unwrap()
            .stamp
            .unwrap()
            .shot,
        "other"
    );
    std::fs::remove_file(out.join("p_0004.png")).unwrap();
    let kept = std::fs::read(out.join("f_0004.exr")).unwrap();

    let o = worldproj_ok(&["render", s(&path), "--skip-existing", "--no-progress-bar"]);
    let err = String::from_utf8_lossy(&o.stderr);
    for (frame, why) in [
        (1, "f_0001.exr"),
        (2, "f_0002.exr"),
        (3, "is a frame of shot \"other\""),
    ] {
        assert!(
            err.lines().any(
                |l| l.starts_with(&format!("frame {frame} rendered again: ")) && l.contains(why)
            ),
            "frame {frame}: {err}"
        );
    }
    assert!(
        err.contains("wrote 1 missing preview from existing frames"),
        "{err}"
    );
    assert!(err.contains("rendered 3 frames (1 skipped)"), "{err}");
    assert_eq!(std::fs::read(out.join("f_0004.exr")).unwrap(), kept);
    for f in 1..=4 {
        let stamp = read_exr_header(&out.join(format!("f_{f:04}.exr")))
            .unwrap()
            .stamp
            .unwrap();
        assert_eq!((stamp.shot.as_str(), stamp.frame), ("faults", f));
        let png = read_image(&out.join(format!("p_{f:04}.png"))).unwrap();
        assert_eq!((png.width, png.height), (24, 16));
    }

    // Other settings (a wider lens), and an EXR with no stamp: rendered again.
    let wider = with_preview.replace("fov: 60", "fov: 70");
    std::fs::write(&path, wider).unwrap();
    let foreign = read_image(&out.join("f_0002.exr")).unwrap();
    write_image(&out.join("f_0002.exr"), &foreign, &Display::default()).unwrap();
    let o = worldproj_ok(&["render", s(&path), "--skip-existing", "--no-progress-bar"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("rendered 4 frames (0 skipped)"), "{err}");
    assert!(
        err.contains("f_0001.exr was rendered with other settings"),
        "{err}"
    );
    assert!(
        err.contains("f_0002.exr has no worldproj:shot stamp"),
        "{err}"
    );
}

/// `--skip-existing` knows this shot's frames however the shot was reached (step 10): the
/// fingerprint names files by what they are, so a render from the shot's folder, through
/// `..`, through a symbolic link, or by an absolute path from elsewhere skips the frames
/// another spelling wrote, and every frame carries the same settings stamp.
#[test]
fn skip_existing_does_not_depend_on_how_the_shot_path_is_spelled() {
    use worldproj::io::image_file::{read_exr_header, write_image, Display};
    use worldproj::world::Image;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    std::fs::create_dir_all(root.join("world")).unwrap();
    std::fs::create_dir_all(root.join("shots/sub")).unwrap();
    let mut sky = Image::new(32, 16);
    for (i, p) in sky.pixels.iter_mut().enumerate() {
        *p = glam::Vec3::new(
            0.2 + (i % 32) as f32 / 32.0,
            0.5,
            1.0 - (i / 32) as f32 / 16.0,
        );
    }
    write_image(&root.join("world/w.exr"), &sky, &Display::default()).unwrap();
    let out = root.join("out");
    let text = format!(
        "Shot(name: \"spelled\", world: File(path: \"../world/w.exr\", projection: equirect),\n\
         camera: (lens: Perspective(fov: 60), keys: [(frame: 1, yaw: 0), (frame: 3, yaw: -40)]),\n\
         resolution: (24, 16), frames: (1, 3), output: \"{}/f_{{frame:04}}.exr\")\n",
        s(&out).replace('\\', "/")
    );
    std::fs::write(root.join("shots/s.ron"), text).unwrap();
    let render = |cwd: &Path, shot: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .current_dir(cwd)
            .args(["render", shot, "--skip-existing", "--no-progress-bar"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(o.status.success(), "{shot} from {}: {err}", cwd.display());
        err
    };
    let abs = root.join("shots/s.ron");
    let err = render(Path::new("/"), s(&abs));
    assert!(err.contains("rendered 3 frames (0 skipped)"), "{err}");
    let stamp = |f: i64| {
        read_exr_header(&out.join(format!("f_{f:04}.exr")))
            .unwrap()
            .stamp
            .unwrap()
            .settings
    };
    let settings = stamp(1);
    let mut spellings = vec![
        (root.join("shots"), "s.ron".to_string()),
        (root.join("shots/sub"), "../s.ron".to_string()),
        (root.to_path_buf(), "shots/sub/../s.ron".to_string()),
    ];
    #[cfg(unix)]
    let _link = {
        let link = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(root.join("shots"), link.path().join("to")).unwrap();
        spellings.push((link.path().to_path_buf(), "to/s.ron".to_string()));
        link
    };
    for (cwd, shot) in &spellings {
        let err = render(cwd, shot);
        assert!(
            err.contains("rendered 0 frames (3 skipped)"),
            "{shot} from {}: {err}",
            cwd.display()
        );
    }
    // A frame rendered through another spelling carries the same stamp.
    std::fs::remove_file(out.join("f_0002.exr")).unwrap();
    let err = render(&spellings[1].0, &spellings[1].1);
    assert!(err.contains("rendered 1 frame (2 skipped)"), "{err}");
    assert_eq!(stamp(2), settings);
}

/// A shot whose frames and previews would name the same file is refused before anything is
/// computed: the same pattern for both, or `--out` merging their two folders into one.
#[test]
fn colliding_outputs_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out").to_string_lossy().replace('\\', "/");
    let base = std::fs::read_to_string(shot(dir.path(), PAN)).unwrap();
    let same = base
        .replace("f_{frame:04}.exr", "f_{frame:04}.png")
        .replace(
            "    frames: (1, 4),",
            &format!("    frames: (1, 4),\n    preview: (output: \"{out}/f_{{frame:04}}.png\"),"),
        );
    let path = dir.path().join("same.ron");
    std::fs::write(&path, same).unwrap();
    let o = worldproj(&["render", s(&path)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "same pattern rendered");
    assert!(
        err.contains("frame 1's frame and frame 1's preview are both") && err.contains(s(&path)),
        "{err}"
    );
    // Two folders, one file name: fine as written, refused when --out merges them.
    let split = base
        .replace("/out/f_{frame:04}.exr", "/out/frames/f_{frame:04}.png")
        .replace(
            "    frames: (1, 4),",
            &format!("    frames: (1, 4),\n    preview: (output: \"{out}/previews/f_{{frame:04}}.png\"),"),
        );
    std::fs::write(&path, split).unwrap();
    let merged = dir.path().join("merged");
    let o = worldproj(&["render", s(&path), "--out", s(&merged)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "--out merging rendered");
    assert!(err.contains("are both"), "{err}");
    assert!(!merged.exists(), "a folder was made for a refused render");
    worldproj_ok(&["render", s(&path)]);
    assert_eq!(files_in(&dir.path().join("out/frames")).len(), 4);
    assert_eq!(files_in(&dir.path().join("out/previews")).len(), 4);
}

/// Checks come before work: a world that fails to load leaves no output folder; a render
/// whose frames are all done does not load the world at all (here it is broken); a read-only
/// output folder is reported before a frame is computed (as root, here and in CI, the
/// render runs as nobody: [`unprivileged_worldproj`]).
#[test]
fn checks_come_before_work() {
    let dir = tempfile::tempdir().unwrap();
    // A world file that is not an image.
    let bad = dir.path().join("bad.exr");
    std::fs::write(&bad, b"not an image").unwrap();
    let text = std::fs::read_to_string(shot(dir.path(), PAN))
        .unwrap()
        .replace(
            "world: Sky(())",
            &format!(
                "world: File(path: \"{}\")",
                bad.to_string_lossy().replace('\\', "/")
            ),
        );
    let path = dir.path().join("bad.ron");
    std::fs::write(&path, &text).unwrap();
    let o = worldproj(&["render", s(&path)]);
    assert!(!o.status.success());
    assert!(
        !dir.path().join("out").exists(),
        "an output folder was made before the world loaded"
    );

    // All frames done: the world is not read, so its being broken does not matter.
    let world = dir.path().join("world.exr");
    std::fs::copy(courtyard(), &world).unwrap();
    std::fs::write(&path, text.replace(s(&bad), s(&world))).unwrap();
    worldproj_ok(&["render", s(&path)]);
    std::fs::write(&world, b"broken since").unwrap();
    let o = worldproj_ok(&["render", s(&path), "--skip-existing", "--no-progress-bar"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("rendered 0 frames (4 skipped)"));

    // A read-only folder: 0555, owned by the user that renders. Root is not stopped by
    // permissions, so as root (here and in CI) the render runs as nobody.
    use std::os::unix::fs::PermissionsExt;
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::copy(courtyard(), &world).unwrap();
    let Some(mut render) =
        unprivileged_worldproj(dir.path(), &[path.as_path(), world.as_path()], &ro)
    else {
        return;
    };
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    let o = render
        .args(["render", s(&path), "--out", s(&ro), "--no-progress-bar"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("not writable") && !err.contains("frame 1 ("),
        "{err}"
    );
    assert!(files_in(&ro).is_empty());
}

/// The worldproj binary as a user whom permissions stop, to run with `dir`'s `inputs`
/// readable and `owned` (a folder) its own: this user when it is not root; as root, a copy
/// of the binary in `dir` run by `setpriv` as nobody (uid and gid 65534, no other groups),
/// with `dir` and `inputs` readable by all and `owned` given to nobody. `None` after a
/// loud skip (a failure under CI) when root cannot become nobody.
fn unprivileged_worldproj(dir: &Path, inputs: &[&Path], owned: &Path) -> Option<Command> {
    use std::os::unix::fs::PermissionsExt;
    // SAFETY: geteuid has no preconditions and cannot fail.
    if unsafe { libc::geteuid() } != 0 {
        return Some(Command::new(env!("CARGO_BIN_EXE_worldproj")));
    }
    let mode = |p: &Path, m: u32| std::fs::set_permissions(p, std::fs::Permissions::from_mode(m));
    let bin = dir.join("worldproj");
    std::fs::copy(env!("CARGO_BIN_EXE_worldproj"), &bin).unwrap();
    mode(&bin, 0o755).unwrap();
    mode(dir, 0o755).unwrap();
    for p in inputs {
        mode(p, 0o644).unwrap();
    }
    std::os::unix::fs::chown(owned, Some(65534), Some(65534)).unwrap();
    let as_nobody = ["--reuid=65534", "--regid=65534", "--clear-groups"];
    let works = Command::new("setpriv")
        .args(as_nobody)
        .arg(&bin)
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success());
    if !works {
        skip(
            "checks_come_before_work",
            "root cannot run worldproj as nobody by setpriv, so no folder is read-only to it",
            "apt-get install util-linux",
        );
        return None;
    }
    let mut c = Command::new("setpriv");
    c.args(as_nobody).arg(bin);
    Some(c)
}

/// An image that is not 2:1 is refused as an equirect world, by `convert --from equirect` and
/// by a shot that names the projection; a 2:1 image within a pixel is taken.
#[test]
fn equirect_worlds_must_be_two_to_one() {
    use worldproj::io::image_file::{write_image, Display};
    use worldproj::world::image::Image;
    let dir = tempfile::tempdir().unwrap();
    for (w, h, ok) in [
        (640, 360, false),
        (300, 200, false),
        (201, 100, true),
        (64, 32, true),
    ] {
        let img = Image::from_fn(w, h, |x, y| glam::Vec3::new(x as f32, y as f32, 1.0));
        let input = dir.path().join(format!("in_{w}x{h}.exr"));
        write_image(&input, &img, &Display::default()).unwrap();
        let out = dir.path().join(format!("cube_{w}x{h}.exr"));
        let o = worldproj(&[
            "convert",
            s(&input),
            s(&out),
            "--from",
            "equirect",
            "--to",
            "cube",
            "--size",
            "8",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.success(), ok, "{w}x{h}: {err}");
        if !ok {
            assert!(
                err.contains(s(&input))
                    && err.contains(&format!("a {w}x{h} image is not an equirect")),
                "{w}x{h}: {err}"
            );
            assert!(!out.exists());
            let text = std::fs::read_to_string(shot(dir.path(), PAN))
                .unwrap()
                .replace(
                    "world: Sky(())",
                    &format!("world: File(path: \"{}\", projection: equirect)", s(&input)),
                );
            let path = dir.path().join("wide.ron");
            std::fs::write(&path, text).unwrap();
            let o = worldproj(&["render", s(&path)]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(
                !o.status.success() && err.contains("is not an equirect"),
                "{err}"
            );
        }
    }
}

/// `convert` refuses output options that the output would ignore, before reading the input,
/// and names the option; the same options where they apply are taken.
#[test]
fn convert_refuses_options_that_do_not_apply() {
    let dir = tempfile::tempdir().unwrap();
    let input = courtyard();
    let cases: &[(&str, &[&str], &str)] = &[
        (
            "pano.exr",
            &["--to", "equirect", "--fov", "90"],
            "--fov applies to perspective and fisheye outputs",
        ),
        (
            "cube.exr",
            &["--to", "cube", "--width", "64"],
            "--width applies to flat outputs",
        ),
        (
            "pano.png",
            &["--to", "equirect", "--size", "64"],
            "--size applies to cube outputs",
        ),
        (
            "pano.exr",
            &["--to", "equirect", "--tonemap", "aces"],
            "--tonemap applies to PNG and JPEG",
        ),
        (
            "pano.hdr",
            &["--to", "equirect", "--exposure", "1"],
            "--exposure applies to PNG and JPEG",
        ),
        (
            "dome.png",
            &["--to", "dome", "--lens", "equisolid"],
            "--lens applies to fisheye outputs",
        ),
        (
            "view.png",
            &["--to", "fisheye", "--shift-x", "0.1"],
            "--shift-x applies to perspective",
        ),
        (
            "view.png",
            &["--to", "perspective", "--tilt", "10"],
            "--tilt applies to omnimax",
        ),
        (
            "map.png",
            &["--to", "equirect", "--max-lat", "80"],
            "--max-lat applies to mercator",
        ),
    ];
    for (name, opts, want) in cases {
        let out = dir.path().join(name);
        let mut args = vec!["convert", s(&input), s(&out)];
        args.extend_from_slice(opts);
        let o = worldproj(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{opts:?} accepted");
        assert!(err.contains(want), "{opts:?}: {err}");
        assert!(!out.exists());
    }
    let view = dir.path().join("view.png");
    worldproj_ok(&[
        "convert",
        s(&input),
        s(&view),
        "--to",
        "perspective",
        "--fov",
        "70",
        "--width",
        "32",
        "--shift-x",
        "0.1",
        "--tonemap",
        "aces",
        "--exposure",
        "-1",
    ]);
    assert!(view.exists());
}

/// Messages name the file and the cause: a folder given as an image, a side over the
/// per-side limit, `--out` naming a file, a half-cube's below-horizon refusal, a lens that
/// takes no fov (with the article right).
#[test]
fn messages_name_the_file_and_the_cause() {
    use worldproj::io::image_file::{write_image, Display};
    use worldproj::world::image::Image;
    let dir = tempfile::tempdir().unwrap();
    let folder = dir.path().join("folder.exr");
    std::fs::create_dir(&folder).unwrap();
    let o = worldproj(&["info", s(&folder)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains(&format!("{}: is a folder, not an image file", s(&folder))),
        "{err}"
    );

    let wide = dir.path().join("wide.exr");
    write_image(&wide, &Image::new(70000, 10), &Display::default()).unwrap();
    let o = worldproj(&[
        "convert",
        s(&wide),
        s(&dir.path().join("o.exr")),
        "--from",
        "perspective",
        "--to",
        "cube",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("at most 65536 pixels a side"),
        "{err}"
    );

    let shot = shot(dir.path(), PAN);
    let file = dir.path().join("a_file");
    std::fs::write(&file, b"").unwrap();
    let o = worldproj(&["render", s(&shot), "--out", s(&file)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains(&format!("--out {}: is a file, not a folder", s(&file))),
        "{err}"
    );

    let sky = dir.path().join("sky.exr");
    worldproj_ok(&[
        "convert",
        s(&courtyard()),
        s(&sky),
        "--to",
        "half-cube",
        "--size",
        "16",
    ]);
    let o = worldproj(&[
        "convert",
        s(&sky),
        s(&dir.path().join("back.exr")),
        "--to",
        "equirect",
        "--width",
        "64",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains(&format!("{}: ", s(&sky))) && err.contains("below the horizon"),
        "{err}"
    );

    let fps = dir.path().join("fps.ron");
    let text = std::fs::read_to_string(&shot).unwrap();
    std::fs::write(
        &fps,
        text.replace("    frames: (1, 4),", "    frames: (1, 4),\n    fps: 24,"),
    )
    .unwrap();
    let o = worldproj(&["render", s(&fps)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("unknown field `fps` in the Shot(...): the fields here are `name`"),
        "{err}"
    );

    let text = std::fs::read_to_string(&shot)
        .unwrap()
        .replace("lens: Perspective(fov: 60)", "lens: Dome")
        .replace("(frame: 1, yaw: 0)", "(frame: 1, yaw: 0, fov: 50)");
    std::fs::write(&shot, text).unwrap();
    let o = worldproj(&["render", s(&shot)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("does not suit the dome lens"),
        "{err}"
    );
}

/// What a batch user expects: `--threads N` (over RAYON_NUM_THREADS, which is honoured
/// otherwise), `--quiet` (errors and warnings only), `check` (validates, renders and writes
/// nothing, fails on the first error), `compare --max-rel-rmse` (a failing exit) and NaN
/// inputs to `compare` named as such.
#[test]
fn batch_options() {
    use worldproj::io::image_file::{write_image, Display};
    use worldproj::world::image::Image;
    let dir = tempfile::tempdir().unwrap();
    let shot = shot(dir.path(), PAN);
    let run = |env: Option<&str>, args: &[&str]| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_worldproj"));
        c.args(args);
        if let Some(n) = env {
            c.env("RAYON_NUM_THREADS", n);
        }
        let o = c.output().unwrap();
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let frames = ["render", s(&shot), "--frames", "1", "--no-progress-bar"];
    assert!(run(Some("3"), &frames).contains("on 3 threads"));
    let one: Vec<&str> = frames.iter().copied().chain(["--threads", "1"]).collect();
    let log = run(Some("3"), &one);
    assert!(log.contains("on 1 thread,"), "{log}");
    assert!(log.contains("rendered 1 frame (0 skipped)"), "{log}");
    let quiet: Vec<&str> = frames.iter().copied().chain(["--quiet"]).collect();
    assert_eq!(run(None, &quiet), "", "--quiet prints nothing on success");

    // check: ok on a good shot (and writes nothing), the shot's error on a bad one.
    std::fs::remove_dir_all(dir.path().join("out")).unwrap();
    let o = worldproj_ok(&["check", s(&shot)]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok: 4 frames to render"));
    assert!(
        !dir.path().join("out").exists(),
        "check made the output folder"
    );
    let o = worldproj(&["check", s(&shot), "--frames", "9"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("outside the shot's frames 1-4"));

    // compare: a limit that holds, one that does not, and a NaN input.
    let a = dir.path().join("a.exr");
    let b = dir.path().join("b.exr");
    write_image(
        &a,
        &Image::from_fn(8, 8, |_, _| glam::Vec3::ONE),
        &Display::default(),
    )
    .unwrap();
    write_image(
        &b,
        &Image::from_fn(8, 8, |x, _| glam::Vec3::splat(1.0 + 0.01 * (x % 2) as f32)),
        &Display::default(),
    )
    .unwrap();
    worldproj_ok(&["compare", s(&a), s(&b), "--max-rel-rmse", "0.01"]);
    let o = worldproj(&["compare", s(&a), s(&b), "--max-rel-rmse", "0.001"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is over --max-rel-rmse 0.001"));
    let nan = dir.path().join("nan.exr");
    write_image(
        &nan,
        &Image::from_fn(8, 8, |x, _| {
            glam::Vec3::splat(if x == 3 { f32::NAN } else { 1.0 })
        }),
        &Display::default(),
    )
    .unwrap();
    let o = worldproj(&["compare", s(&nan), s(&b)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains(&format!("{}: holds 24 NaN", s(&nan))),
        "{err}"
    );
    assert!(!String::from_utf8_lossy(&o.stdout).contains("psnr: inf"));
}

/// Writes an OpenEXR file of 8x4 pixels whose channels are `channels` (name, value).
fn exr_with_channels(path: &Path, channels: &[(&str, f32)]) {
    use exr::prelude::*;
    let list: Vec<AnyChannel<FlatSamples>> = channels
        .iter()
        .map(|(n, v)| AnyChannel::new(*n, FlatSamples::F32(vec![*v; 32])))
        .collect();
    let layer = Layer::new(
        (8, 4),
        LayerAttributes::default(),
        Encoding::FAST_LOSSLESS,
        AnyChannels::sort(list.into()),
    );
    exr::prelude::Image::from_layer(layer)
        .write()
        .to_file(path)
        .unwrap();
}

/// EXR files without plain R, G, B: a luminance-only file reads as grey, a file with one
/// named colour layer reads that layer; several layers, or channels that are neither, are
/// refused with the channels the file has and those wanted.
#[test]
fn exr_channels_are_read_or_named() {
    use worldproj::io::image_file::read_image;
    let dir = tempfile::tempdir().unwrap();
    let y = dir.path().join("y.exr");
    exr_with_channels(&y, &[("Y", 0.25)]);
    let img = read_image(&y).unwrap();
    assert!(img.pixels.iter().all(|p| *p == glam::Vec3::splat(0.25)));
    let layered = dir.path().join("layered.exr");
    exr_with_channels(
        &layered,
        &[
            ("diffuse.R", 1.0),
            ("diffuse.G", 2.0),
            ("diffuse.B", 3.0),
            ("depth.Z", 9.0),
        ],
    );
    let img = read_image(&layered).unwrap();
    assert!(img
        .pixels
        .iter()
        .all(|p| *p == glam::Vec3::new(1.0, 2.0, 3.0)));
    let two = dir.path().join("two.exr");
    exr_with_channels(
        &two,
        &[
            ("diffuse.R", 1.0),
            ("diffuse.G", 1.0),
            ("diffuse.B", 1.0),
            ("specular.R", 2.0),
            ("specular.G", 2.0),
            ("specular.B", 2.0),
        ],
    );
    let e = read_image(&two).unwrap_err().to_string();
    assert!(
        e.contains(s(&two)) && e.contains("diffuse, specular") && e.contains("ambiguous"),
        "{e}"
    );
    let xz = dir.path().join("xz.exr");
    exr_with_channels(&xz, &[("X", 1.0), ("Z", 1.0)]);
    let e = read_image(&xz).unwrap_err().to_string();
    assert!(
        e.contains(s(&xz)) && e.contains("has channels X, Z; wanted R, G, B"),
        "{e}"
    );
    // The command line says the same.
    let o = worldproj(&["info", s(&xz)]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("has channels X, Z"));
}

/// EXR frames are half float with ZIP unless the shot (`exr:`) or the command line
/// (`--compression`, `--half`) says otherwise; the default is at least 2x smaller than the
/// old 32-bit RLE on the shipped shots, within half's rounding of the float frame, and
/// values beyond half's range are clamped to its largest, not written as infinity.
#[test]
fn exr_frames_are_half_zip_by_default() {
    use worldproj::io::image_file::{
        read_exr_header, read_image, write_image_tagged, Display, ExrEncoding, Tags,
    };
    let dir = tempfile::tempdir().unwrap();
    for name in ["courtyard_pan", "whip_pan"] {
        let path = repo().join("shots").join(format!("{name}.ron"));
        let (new, old) = (
            dir.path().join(format!("new_{name}")),
            dir.path().join(format!("old_{name}")),
        );
        worldproj_ok(&[
            "render",
            s(&path),
            "--frames",
            "1",
            "--out",
            s(&new),
            "--quiet",
        ]);
        worldproj_ok(&[
            "render",
            s(&path),
            "--frames",
            "1",
            "--out",
            s(&old),
            "--quiet",
            "--compression",
            "rle",
            "--half",
            "false",
        ]);
        let file = format!("{name}.0001.exr");
        let (a, b) = (new.join(&file), old.join(&file));
        let h = read_exr_header(&a).unwrap();
        assert_eq!(h.compression, "zip");
        assert!(
            h.channels.iter().all(|(_, t)| *t == "half"),
            "{:?}",
            h.channels
        );
        let hb = read_exr_header(&b).unwrap();
        assert_eq!((hb.compression, hb.channels[0].1), ("rle", "f32"));
        let (sa, sb) = (
            std::fs::metadata(&a).unwrap().len(),
            std::fs::metadata(&b).unwrap().len(),
        );
        assert!(
            sb >= 2 * sa,
            "{name}: half ZIP {sa} bytes against float RLE {sb}"
        );
        let (ia, ib) = (read_image(&a).unwrap(), read_image(&b).unwrap());
        for (p, q) in ia.pixels.iter().zip(&ib.pixels) {
            let tol = q.abs() * (1.0 / 2048.0) + glam::Vec3::splat(6e-8);
            assert!((*p - *q).abs().cmple(tol).all(), "{name}: {p} against {q}");
        }
    }
    // The shot's own choice.
    let text = std::fs::read_to_string(shot(dir.path(), PAN))
        .unwrap()
        .replace(
            "    frames: (1, 4),",
            "    frames: (1, 4),\n    exr: (compression: piz, half: false),",
        );
    let path = dir.path().join("piz.ron");
    std::fs::write(&path, text).unwrap();
    worldproj_ok(&["render", s(&path), "--frames", "1", "--quiet"]);
    let h = read_exr_header(&dir.path().join("out/f_0001.exr")).unwrap();
    assert_eq!((h.compression, h.channels[0].1), ("piz", "f32"));
    // Beyond half's range: clamped.
    let hot = worldproj::world::image::Image::from_fn(4, 2, |x, _| {
        glam::Vec3::splat(if x == 0 { 1e6 } else { 1.0 })
    });
    let p = dir.path().join("hot.exr");
    let tags = Tags {
        encoding: ExrEncoding::HALF_ZIP,
        ..Tags::default()
    };
    write_image_tagged(&p, &hot, &Display::default(), &tags).unwrap();
    let back = read_image(&p).unwrap();
    assert_eq!(back.pixels[0], glam::Vec3::splat(65504.0));
    assert_eq!(back.pixels[1], glam::Vec3::ONE);
}

/// The attribute names of an OpenEXR file's (first) header, in the order the file holds
/// them: read here from the bytes (a name, a type, a 4-byte size, the value), sharing no
/// code with the writer.
fn exr_attribute_names(bytes: &[u8]) -> Vec<String> {
    let mut names = vec![];
    let mut at = 8;
    loop {
        let end = at + bytes[at..].iter().position(|&c| c == 0).unwrap();
        if end == at {
            return names;
        }
        names.push(String::from_utf8(bytes[at..end].to_vec()).unwrap());
        let ty_end = end + 1 + bytes[end + 1..].iter().position(|&c| c == 0).unwrap();
        let size = u32::from_le_bytes(bytes[ty_end + 1..ty_end + 5].try_into().unwrap());
        at = ty_end + 5 + size as usize;
    }
}

/// The same frame rendered by separate processes is the same bytes (step 10: the EXR
/// library wrote header attributes in a hash map's order, which changes from process to
/// process): attributes are in order of their names, as OpenEXR's own library writes
/// them, for a plain frame, a layered frame with objects and a converted world.
#[test]
fn identical_renders_write_identical_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let pan = repo().join("shots/courtyard_pan.ron");
    let objects = repo().join("shots/courtyard_objects.ron");
    let mut files: Vec<Vec<Vec<u8>>> = vec![vec![]; 3];
    for (run, files) in files.iter_mut().enumerate() {
        let out = dir.path().join(format!("run{run}"));
        for (shot, frame) in [
            (&pan, "courtyard_pan.0001.exr"),
            (&objects, "courtyard_objects.0001.exr"),
        ] {
            worldproj_ok(&[
                "render",
                s(shot),
                "--frames",
                "1",
                "--out",
                s(&out),
                "--quiet",
            ]);
            files.push(std::fs::read(out.join(frame)).unwrap());
        }
        let cube = out.join("cube.exr");
        worldproj_ok(&[
            "convert",
            s(&courtyard()),
            s(&cube),
            "--to",
            "equirect",
            "--width",
            "64",
            "--quiet",
        ]);
        files.push(std::fs::read(&cube).unwrap());
    }
    for (i, bytes) in files[0].iter().enumerate() {
        let names = exr_attribute_names(bytes);
        assert!(
            names.iter().any(|n| n.starts_with("worldproj:")),
            "{names:?}"
        );
        let mut sorted = names.clone();
        sorted.sort();
        assert_eq!(
            names, sorted,
            "file {i}: attributes in order of their names"
        );
        for (run, other) in files.iter().enumerate().skip(1) {
            assert!(
                bytes == &other[i],
                "file {i} differs between runs 0 and {run}"
            );
        }
    }
    if have_tool(
        "exrheader",
        "identical_renders_write_identical_bytes",
        "openexr",
    ) {
        let path = dir.path().join("run0/courtyard_objects.0001.exr");
        let o = Command::new("exrheader").arg(&path).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "exrheader reads the reordered header: {text}"
        );
        assert!(text.contains("worldproj:shot"), "{text}");
    }
}

/// A shot's name may be any text (step 10: a non-ASCII name passed `check` and failed at
/// the first EXR write): string attributes are written as UTF-8, which OpenEXR's own tools
/// read back as written, and `--skip-existing` knows the frames by it.
#[test]
fn non_ascii_shot_names_are_written_as_utf8() {
    use worldproj::io::image_file::read_exr_header;
    let dir = tempfile::tempdir().unwrap();
    let name = "Café «ночь» 日本 ü";
    let text = std::fs::read_to_string(shot(dir.path(), PAN))
        .unwrap()
        .replace("name: \"faults\"", &format!("name: \"{name}\""))
        .replace("f_{frame:04}", "{shot}_{frame:04}");
    let path = dir.path().join("unicode.ron");
    std::fs::write(&path, text).unwrap();
    worldproj_ok(&["check", s(&path)]);
    worldproj_ok(&["render", s(&path), "--frames", "1-2", "--quiet"]);
    let frame = dir.path().join(format!("out/{name}_0001.exr"));
    let stamp = read_exr_header(&frame).unwrap().stamp.unwrap();
    assert_eq!(stamp.shot, name);
    let bytes = std::fs::read(&frame).unwrap();
    let utf8 = name.as_bytes();
    assert!(
        bytes.windows(utf8.len()).any(|w| w == utf8),
        "the name's UTF-8 bytes are in the header"
    );
    let o = worldproj_ok(&["render", s(&path), "--frames", "1-2", "--skip-existing"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("rendered 0 frames (2 skipped)"), "{err}");
    let info = worldproj_ok(&["info", s(&frame)]);
    assert!(
        String::from_utf8_lossy(&info.stdout).contains(&format!("of shot \"{name}\"")),
        "info prints the name as written"
    );
    if have_tool(
        "exrheader",
        "non_ascii_shot_names_are_written_as_utf8",
        "openexr",
    ) {
        let o = Command::new("exrheader").arg(&frame).output().unwrap();
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains(name),
            "exrheader reads the name back as written: {text}"
        );
    }
}

/// Bad input exits 2 and names its place (step 10: each of these exited 1, or read a
/// byte-order mark as an error, or rendered a frame named base.-001.exr).
#[test]
fn bad_input_exits_2_at_its_place() {
    use worldproj::io::image_file::{write_image, Display};
    let dir = tempfile::tempdir().unwrap();
    let path = shot(dir.path(), PAN);
    let text = std::fs::read_to_string(&path).unwrap();
    let exit2 = |args: &[&str], want: &[&str]| {
        let o = worldproj(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for w in want {
            assert!(err.contains(w), "{args:?}: wants {w:?} in {err}");
        }
    };
    // A shot that is not UTF-8 (a Latin-1 byte in a comment on line 2); one with a BOM reads.
    let latin1 = dir.path().join("latin1.ron");
    let mut bytes = text.clone().into_bytes();
    let at = bytes.iter().position(|&b| b == b'\n').unwrap() + 1;
    bytes.splice(at..at, b"    // caf\xe9\n".iter().copied());
    std::fs::write(&latin1, &bytes).unwrap();
    exit2(
        &["check", s(&latin1)],
        &["latin1.ron:2:11: byte 0xe9 is not UTF-8"],
    );
    let bom = dir.path().join("bom.ron");
    std::fs::write(&bom, format!("\u{feff}{text}")).unwrap();
    worldproj_ok(&["check", s(&bom)]);
    // A six-file world missing a face: named, at the world's place in the shot.
    let face = worldproj::world::Image::from_fn(8, 8, |_, _| glam::Vec3::ONE);
    for f in ["px", "py", "ny", "pz", "nz"] {
        write_image(
            &dir.path().join(format!("sky_{f}.exr")),
            &face,
            &Display::default(),
        )
        .unwrap();
    }
    let six = dir.path().join("six.ron");
    let six_text = text.replace("world: Sky(()),", "world: File(path: \"sky_px.exr\"),");
    std::fs::write(&six, &six_text).unwrap();
    let (line, col) = six_text
        .lines()
        .enumerate()
        .find_map(|(i, l)| l.find("\"sky_px.exr\"").map(|c| (i + 1, c + 1)))
        .unwrap();
    let place = format!("six.ron:{line}:{col}:");
    exit2(&["check", s(&six)], &[&place, "sky_nx.exr does not exist"]);
    // A procedural sky brighter than any radiance a frame can hold finitely.
    let hot = dir.path().join("hot.ron");
    std::fs::write(&hot, text.replace("Sky(())", "Sky((sun_radiance: 1e39))")).unwrap();
    exit2(
        &["check", s(&hot)],
        &["hot.ron:3:", "sun_radiance must be from 0 to 1e9"],
    );
    // A name that would walk out of a sequence's output folder.
    let dots = dir.path().join("dots.ron");
    std::fs::write(&dots, text.replace("name: \"faults\"", "name: \"..\"")).unwrap();
    exit2(&["check", s(&dots)], &["dots.ron:2:", "not be . or .."]);
    // Frames below 0, even held; the pair --keys-only --no-cache.
    exit2(
        &["render", s(&path), "--frames=-1", "--hold"],
        &["frame -1 is not from 0"],
    );
    assert!(!dir.path().join("out").exists(), "nothing written");
    exit2(
        &["render", s(&path), "--keys-only", "--no-cache"],
        &["--keys-only", "--no-cache"],
    );
    // An option convert's output would ignore.
    let out = dir.path().join("e.exr");
    exit2(
        &[
            "convert",
            s(&courtyard()),
            s(&out),
            "--to",
            "equirect",
            "--layout",
            "hcross",
        ],
        &["--layout hcross applies to cube outputs"],
    );
}

/// RON's and serde's words for Rust types do not reach the user (step 10: "Integer is out
/// of bounds", "Expected float", "in enum `KeyInterp`", "in `Entry`"): a message names the
/// field (its path in the file) and what it takes.
#[test]
fn shot_errors_name_the_field_and_what_it_takes() {
    use worldproj::io::shot::Shot;
    let text = std::fs::read_to_string(repo().join("shots/courtyard_pan.ron")).unwrap();
    let path = repo().join("shots/t.ron");
    for (from, to, want) in [
        (
            "resolution: (640, 360)",
            "resolution: (640.5, 360)",
            "resolution: expected a whole number",
        ),
        (
            "resolution: (640, 360)",
            "resolution: (99999999999, 360)",
            "resolution: 99999999999 is out of range",
        ),
        (
            "resolution: (640, 360)",
            "resolution: (-640, 360)",
            "resolution: -640 is out of range",
        ),
        (
            "rotation: squad",
            "rotation: squid",
            "camera.rotation: `squid` is not one of the choices: `slerp` or `squad`",
        ),
        (
            "fov: 65",
            "fov: \"wide\"",
            "camera.lens.fov: expected a number, found `\"wide\"`",
        ),
        (
            "frames: (1, 48),",
            "frames: (1, 48), diffuse: (every: 4, interpolate: cubik),",
            "diffuse.interpolate: `cubik` is not one of the choices: `linear` or `cubic`",
        ),
        (
            "(frame: 1, yaw: 0, pitch: 0)",
            "(frame: 1, yaw: 0, pitch: 0, yaww: 3)",
            "unknown field `yaww` in camera.keys: the fields here are `frame`",
        ),
        (
            "name: \"courtyard_pan\",",
            "",
            "missing field `name` in the Shot(...)",
        ),
        (
            "projection: equirect",
            "projection: equirectt",
            "`half-cube`",
        ),
        (
            "tonemap: aces",
            "tonemap: 3",
            "preview.tonemap: `3` is not a name this field takes",
        ),
    ] {
        assert!(text.contains(from), "{from}");
        let bad = text.replacen(from, to, 1);
        let msg = match Shot::parse(&path, &bad) {
            Ok(_) => panic!("accepted {to}"),
            Err(e) => e.to_string(),
        };
        assert!(msg.contains(want), "{to}: {msg}");
        for leak in [
            "Expected float",
            "out of bounds",
            "enum",
            "Interp",
            "Kind",
            "r#",
            "Unexpected",
        ] {
            assert!(!msg.contains(leak), "{to}: {leak:?} in {msg}");
        }
    }
    // A sequence's entries: the field they are in, not the type's name.
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("reel.ron");
    std::fs::write(
        &seq,
        "Sequence(name: \"r\", output: \"out\", shots: [(pathh: \"a.ron\")])\n",
    )
    .unwrap();
    let o = worldproj(&["check", s(&seq)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(
            "reel.ron:1:45: unknown field `pathh` in shots: the fields here are `path` or `frames`"
        ),
        "{err}"
    );
    assert!(!err.contains("Entry"), "{err}");
}
