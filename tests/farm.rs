//! Farm jobs: `worldproj farm export` writes Open Job Description templates, JSON or YAML by
//! the extension, that `openjd check` accepts and `openjd run` runs (locally, offline) to the
//! same frames as a plain render; names OpenJD would read otherwise than as written are
//! refused; sequences render locally; chunks are safe to run twice at once and end cleanly on
//! SIGTERM. The OpenJD tests need `openjd` (openjd-cli from PyPI; `.ci/run` installs it in
//! target/openjd-venv): without it they say `SKIPPED` on standard output, except under CI,
//! where they fail.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{files_in, send_signal, worldproj, worldproj_ok};

/// How to install openjd where these tests look first.
const INSTALL_OPENJD: &str =
    "python3 -m venv target/openjd-venv && target/openjd-venv/bin/pip install openjd-cli; \
     .ci/run does it";

/// The `openjd` command: $OPENJD when set (only it: a wrong one must not quietly fall back),
/// else target/openjd-venv/bin/openjd, else `openjd` on PATH. `None`, with a loud skip
/// ([`common::skip`]), when none runs; under CI that fails the test.
fn openjd(test: &str) -> Option<PathBuf> {
    let candidates = match std::env::var_os("OPENJD").filter(|v| !v.is_empty()) {
        Some(p) => vec![PathBuf::from(p)],
        None => vec![
            common::repo().join("target/openjd-venv/bin/openjd"),
            PathBuf::from("openjd"),
        ],
    };
    let found = candidates.into_iter().find(|c| {
        Command::new(c)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    if found.is_none() {
        common::skip(test, "openjd is not installed", INSTALL_OPENJD);
    }
    found
}

/// A Python that reads both JSON and YAML: the one beside `openjd` (openjd-cli needs PyYAML,
/// so its venv has it), else `python3`. `None`, with a loud skip, when neither has PyYAML.
fn python_with_yaml(test: &str, openjd: &Path) -> Option<PathBuf> {
    let candidates = [openjd.with_file_name("python3"), PathBuf::from("python3")];
    let found = candidates.into_iter().find(|p| {
        Command::new(p)
            .args(["-c", "import json, yaml"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    if found.is_none() {
        common::skip(test, "no python3 with PyYAML", "pip install pyyaml");
    }
    found
}

/// `name` as a RON string literal.
fn ron_string(name: &str) -> String {
    let mut out = String::from("\"");
    for c in name.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\t' => out.push_str("\\t"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out + "\""
}

/// A small shot over the procedural sky, panning, with a shutter; `frames` its range.
fn write_shot(dir: &Path, name: &str, frames: (i64, i64), yaw: f64) -> PathBuf {
    write_shot_at(&dir.join(format!("{name}.ron")), name, frames, yaw)
}

/// [`write_shot`] to the file `path`.
fn write_shot_at(path: &Path, name: &str, frames: (i64, i64), yaw: f64) -> PathBuf {
    let text = format!(
        r#"Shot(
    name: {name},
    world: Sky(()),
    camera: (lens: Perspective(fov: 60),
             keys: [(frame: {a}, yaw: {yaw}, pitch: 10), (frame: {b}, yaw: {y2}, pitch: 10)]),
    resolution: (64, 36),
    frames: ({a}, {b}),
    output: "out/{{shot}}.{{frame:04}}.exr",
    shutter: (angle: 180),
)"#,
        name = ron_string(name),
        a = frames.0,
        b = frames.1,
        y2 = yaw + 40.0,
    );
    std::fs::write(path, text).unwrap();
    path.to_path_buf()
}

/// A shot whose world is a scene rendered from models at key frames (a ball moving past a
/// centre), frames 1-8, keys every 4: `keyed.ron`, named `keyed`.
fn write_keyed_shot(dir: &Path) -> PathBuf {
    write_keyed_shot_named(dir, "keyed")
}

/// [`write_keyed_shot`] named `name`, in `NAME.ron`.
fn write_keyed_shot_named(dir: &Path, name: &str) -> PathBuf {
    let text = r#"Shot(
    name: NAME,
    world: Scene(
        objects: [(name: "ball", shape: Sphere(radius: 0.7), material: Env(diffuse: (0.8, 0.2, 0.1)),
                   keys: [(frame: 1, position: (-2.0, 0.0, -4.0)), (frame: 8, position: (2.0, 0.0, -4.0))])],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 32,
        every: 4,
    ),
    camera: (lens: Perspective(fov: 70), keys: [(frame: 1, yaw: 0)]),
    resolution: (48, 27),
    frames: (1, 8),
    output: "out/{shot}.{frame:04}.exr",
)"#
    .replace("NAME", &ron_string(name));
    let path = dir.join(format!("{name}.ron"));
    std::fs::write(&path, text).unwrap();
    path
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The frames in `a` and `b` (EXR, by name) are the same files, byte for byte: the same
/// pixels and the same header, its `worldproj:settings` stamp included (step 10: a local
/// render and an `openjd run` of the same frames stamped different settings, the shot's
/// path being spelled differently).
fn same_frames(a: &Path, b: &Path, what: &str) {
    let exr = |d: &Path| {
        files_in(d)
            .into_iter()
            .filter(|f| f.ends_with(".exr"))
            .collect::<Vec<_>>()
    };
    let names = exr(a);
    assert!(!names.is_empty(), "{what}: no frames in {}", a.display());
    assert_eq!(names, exr(b), "{what}: the same frames");
    for n in &names {
        let (x, y) = (
            std::fs::read(a.join(n)).unwrap(),
            std::fs::read(b.join(n)).unwrap(),
        );
        assert!(x == y, "{what}: {n} differs");
    }
}

/// `openjd check` accepts `template`.
fn openjd_check(openjd: &Path, template: &Path) {
    let o = Command::new(openjd)
        .args(["check", s(template)])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs every step of `template` in order with `openjd run`, the worldproj under test and
/// `out` as the output root; each task's output must show OpenJD's progress lines.
fn run_steps(openjd: &Path, template: &Path, steps: &[&str], out: &Path) {
    for step in steps {
        let o = Command::new(openjd)
            .args(["run", s(template), "--step", step])
            .args([
                "-p",
                &format!("Worldproj={}", env!("CARGO_BIN_EXE_worldproj")),
            ])
            .args(["-p", &format!("OutputRoot={}", out.display())])
            .output()
            .unwrap();
        let text =
            String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "openjd run --step {step}:\n{text}");
        assert!(
            text.contains("openjd_progress: 100") && text.contains("openjd_status: "),
            "step {step} reports progress:\n{text}"
        );
    }
}

/// A shot and a two-shot sequence exported with chunks: `openjd check` accepts the
/// templates, and `openjd run` of every step gives the frames of a plain render.
#[test]
fn exported_templates_check_and_run_to_the_plain_frames() {
    let Some(openjd) = openjd("exported_templates_check_and_run_to_the_plain_frames") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let a = write_shot(d, "alpha", (1, 5), 0.0);
    let b = write_shot(d, "beta", (3, 9), 90.0);
    std::fs::create_dir(d.join("more")).unwrap();
    let c = write_shot(&d.join("more"), "gamma", (1, 4), 200.0);
    let seq = d.join("reel.ron");
    std::fs::write(
        &seq,
        r#"Sequence(name: "reel", output: "out/reel",
            shots: [(path: "alpha.ron"), (path: "beta.ron", frames: "4-8"),
                    (path: "more/gamma.ron")])"#,
    )
    .unwrap();
    // The plain renders.
    let plain = d.join("plain");
    worldproj_ok(&["render", s(&a), "--out", s(&plain.join("alpha"))]);
    worldproj_ok(&[
        "render",
        s(&b),
        "--frames",
        "4-8",
        "--out",
        s(&plain.join("beta")),
    ]);
    worldproj_ok(&["render", s(&c), "--out", s(&plain.join("gamma"))]);
    // A shot alone, chunks of 2.
    let template = d.join("alpha.yaml");
    worldproj_ok(&[
        "farm",
        "export",
        s(&a),
        "--out",
        s(&template),
        "--chunk",
        "2",
    ]);
    let text = std::fs::read_to_string(&template).unwrap();
    assert!(text.contains("specificationVersion: \"jobtemplate-2023-09\""));
    assert!(text.contains("type: \"CHUNK[INT]\"") && text.contains("defaultTaskCount: 2"));
    openjd_check(&openjd, &template);
    let farm = d.join("farm-alpha");
    run_steps(&openjd, &template, &["alpha"], &farm);
    same_frames(&farm.join("alpha"), &plain.join("alpha"), "the shot's job");
    // The sequence of three: a step per shot, the sequence's own frame range.
    let template = d.join("reel.yaml");
    worldproj_ok(&[
        "farm",
        "export",
        s(&seq),
        "--out",
        s(&template),
        "--chunk",
        "3",
    ]);
    openjd_check(&openjd, &template);
    let text = std::fs::read_to_string(&template).unwrap();
    assert!(text.contains("range: \"4-8\""), "{text}");
    assert!(text.contains("{{Param.SceneDir}}/more/gamma.ron"), "{text}");
    let farm = d.join("farm-reel");
    run_steps(&openjd, &template, &["alpha", "beta", "gamma"], &farm);
    for shot in ["alpha", "beta", "gamma"] {
        same_frames(&farm.join(shot), &plain.join(shot), shot);
    }
    // The shipped reel validates and exports to a template openjd accepts.
    let reel = d.join("shipped.yaml");
    let shipped = common::repo().join("shots/reel.ron");
    worldproj_ok(&["farm", "export", s(&shipped), "--out", s(&reel)]);
    openjd_check(&openjd, &reel);
}

/// A shot whose world is rendered from models at key frames gets a stage before its frames:
/// a step that makes the worlds into the cache, on which the frames' step depends; the frame
/// chunks then read every world from the cache and give a plain render's frames.
#[test]
fn a_keyed_world_is_a_stage_the_frame_chunks_depend_on() {
    let Some(openjd) = openjd("a_keyed_world_is_a_stage_the_frame_chunks_depend_on") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let shot = write_keyed_shot(d);
    let template = d.join("keyed.yaml");
    worldproj_ok(&[
        "farm",
        "export",
        s(&shot),
        "--out",
        s(&template),
        "--chunk",
        "3",
    ]);
    let text = std::fs::read_to_string(&template).unwrap();
    assert!(
        text.contains("- name: \"keyed worlds\"") && text.contains("dependsOn: \"keyed worlds\""),
        "{text}"
    );
    openjd_check(&openjd, &template);
    let farm = d.join("farm");
    run_steps(&openjd, &template, &["keyed worlds"], &farm);
    // Keys 1, 4 and 8, made before any frame.
    let cache = farm.join("keyed").join(worldproj::scheduler::CACHE_FOLDER);
    assert_eq!(files_in(&cache).len(), 3, "{:?}", files_in(&cache));
    assert!(!files_in(&farm.join("keyed"))
        .iter()
        .any(|f| f.ends_with(".exr")));
    run_steps(&openjd, &template, &["keyed"], &farm);
    let plain = d.join("plain");
    worldproj_ok(&["render", s(&shot), "--out", s(&plain), "--no-cache"]);
    same_frames(&farm.join("keyed"), &plain, "the keyed shot's job");
}

/// A sequence renders locally, shot by shot, into OUTPUT/SHOT; an error in any shot is
/// reported before anything renders, and --frames is refused (exit 2: bad input).
#[test]
fn sequences_render_locally_and_are_checked_whole_first() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_shot(d, "alpha", (1, 3), 0.0);
    write_shot(d, "beta", (1, 4), 90.0);
    let seq = d.join("reel.ron");
    let text = r#"Sequence(name: "reel", output: "OUT",
    shots: [(path: "alpha.ron"), (path: "beta.ron", frames: "2-3")])"#;
    std::fs::write(&seq, text).unwrap();
    let out = d.join("out");
    worldproj_ok(&["render", s(&seq), "--out", s(&out)]);
    assert_eq!(files_in(&out.join("alpha")).len(), 3);
    assert_eq!(
        files_in(&out.join("beta")),
        ["beta.0002.exr", "beta.0003.exr"]
    );
    // A bad frame range in the second shot: nothing of the first is rendered either.
    std::fs::write(&seq, text.replace("2-3", "2-30")).unwrap();
    let fresh = d.join("fresh");
    let o = worldproj(&["render", s(&seq), "--out", s(&fresh)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("reel.ron:2:") && err.contains("frame 5 is outside"),
        "{err}"
    );
    assert!(!fresh.exists(), "nothing rendered");
    // An error inside a shot file names that file and place.
    std::fs::write(d.join("beta.ron"), "Shot(name: \"beta\")").unwrap();
    let o = worldproj(&["render", s(&seq), "--out", s(&fresh)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("beta.ron:1:") && !fresh.exists(), "{err}");
    let o = worldproj(&["render", s(&seq), "--frames", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

/// Two renders of the same chunk at once into one folder both succeed and leave the frames
/// of one render; a chunk stopped by SIGTERM ends within 5 s with no partial file, and its
/// retry (`--skip-existing`, as the exported tasks run) completes it.
#[test]
fn a_chunk_twice_at_once_and_a_chunk_stopped_then_retried() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let shot = write_shot(d, "gamma", (1, 40), 0.0);
    let plain = d.join("plain");
    worldproj_ok(&["render", s(&shot), "--frames", "1-40", "--out", s(&plain)]);
    let spawn = |out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .args(["render", s(&shot), "--frames", "1-40", "--out", s(out)])
            .args(["--skip-existing", "--openjd", "--threads", "1"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let twice = d.join("twice");
    let (x, y) = (spawn(&twice), spawn(&twice));
    for c in [x, y] {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    same_frames(&twice, &plain, "the same chunk twice at once");
    // SIGTERM mid-chunk.
    let stopped = d.join("stopped");
    let child = spawn(&stopped);
    let t0 = std::time::Instant::now();
    while !files_in(&stopped).iter().any(|f| f.ends_with(".exr")) {
        assert!(t0.elapsed().as_secs() < 60, "no frame was written");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let signalled = std::time::Instant::now();
    send_signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    let took = signalled.elapsed().as_secs_f64();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(took < 5.0, "SIGTERM took {took:.1} s");
    assert_eq!(o.status.code(), Some(143), "{err}");
    assert!(err.contains("stopped by SIGTERM"), "{err}");
    assert!(
        files_in(&stopped).iter().all(|f| !f.contains(".partial")),
        "no partial file"
    );
    let done = files_in(&stopped)
        .iter()
        .filter(|f| f.ends_with(".exr"))
        .count();
    assert!(
        done < 40,
        "the chunk was stopped before its end ({done} frames)"
    );
    let retry = spawn(&stopped).wait_with_output().unwrap();
    assert!(retry.status.success());
    same_frames(&stopped, &plain, "stopped and retried");
}

/// `worldproj farm export INPUT --out OUT` and its flags.
fn export(input: &Path, out: &Path, flags: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["farm", "export"])
        .arg(input)
        .arg("--out")
        .arg(out)
        .args(flags)
        .output()
        .unwrap()
}

/// A JSON file, parsed.
fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap();
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}\n{text}", path.display()))
}

/// `openjd check` refuses `template`, saying `why`.
fn openjd_refuses(openjd: &Path, template: &Path, why: &str) {
    let o = Command::new(openjd)
        .args(["check", s(template)])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string() + &String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "openjd check accepted it:\n{text}");
    assert!(text.contains(why), "openjd check says {why:?}:\n{text}");
}

/// The JSON template `json` and each YAML template in `yamls` hold the same data, read by
/// Python's json and PyYAML (independent readers of both formats).
fn same_data(python: &Path, json: &Path, yamls: &[&Path]) {
    let script = "import json, sys, yaml\n\
                  j = json.load(open(sys.argv[1], encoding='utf-8'))\n\
                  for y in sys.argv[2:]:\n    \
                      d = yaml.safe_load(open(y, encoding='utf-8'))\n    \
                      assert d == j, (y, d, j)\n\
                  print('same', len(j['steps']))\n";
    let o = Command::new(python)
        .args(["-c", script, s(json)])
        .args(yamls.iter().map(|p| s(p)))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// OpenJD's format strings read `{{ ... }}` in the job's name, the command and its arguments
/// as an expression and have no escape for it: a shot or sequence name or a shot path with a
/// brace (or a control character, which OpenJD refuses) would send frames elsewhere, or make
/// a template openjd refuses. Export refuses them (exit 2, naming the file and the name or
/// path) and writes nothing.
#[test]
fn names_and_paths_openjd_would_read_as_expressions_are_refused_at_export() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let refused = |input: &Path, needles: &[&str]| {
        for ext in ["yaml", "json"] {
            let out = d.join(format!("job.{ext}"));
            let o = export(input, &out, &[]);
            let err = String::from_utf8_lossy(&o.stderr);
            assert_eq!(o.status.code(), Some(2), "{}: {err}", input.display());
            for n in needles {
                assert!(err.contains(n), "{n:?} in: {err}");
            }
            assert!(!out.exists(), "no template is written: {err}");
        }
    };
    // Shot names, which land in the job's name and each task's `--out OutputRoot/NAME`.
    let names = [
        ("a{{Param.X}}b", "'{'"),
        ("a\"b{{Param.Worldproj}}", "'{'"),
        ("a}b", "'}'"),
        ("a\tb", "a control character"),
    ];
    for (i, (name, why)) in names.into_iter().enumerate() {
        let shot = write_shot_at(&d.join(format!("shot{i}.ron")), name, (1, 2), 0.0);
        refused(&shot, &[s(&shot), &format!("{name:?}"), why]);
    }
    // A name that is no folder of its own under OutputRoot: the shot itself is refused.
    let dots = write_shot_at(&d.join("dots.ron"), "..", (1, 2), 0.0);
    refused(&dots, &[s(&dots), "not be . or .."]);
    // A sequence's name.
    write_shot(d, "alpha", (1, 2), 0.0);
    let seq = d.join("reel.ron");
    std::fs::write(
        &seq,
        r#"Sequence(name: "reel{{Param.OutputRoot}}", output: "out",
            shots: [(path: "alpha.ron")])"#,
    )
    .unwrap();
    refused(&seq, &[s(&seq), "\"reel{{Param.OutputRoot}}\""]);
    // A shot's path as the template writes it (relative to SceneDir): a folder, a file name.
    std::fs::create_dir(d.join("{{Param.Worldproj}}")).unwrap();
    let beta = write_shot(&d.join("{{Param.Worldproj}}"), "beta", (1, 2), 0.0);
    std::fs::write(
        &seq,
        r#"Sequence(name: "reel", output: "out",
            shots: [(path: "alpha.ron"), (path: "{{Param.Worldproj}}/beta.ron")])"#,
    )
    .unwrap();
    refused(&seq, &[s(&beta), "\"{{Param.Worldproj}}/beta.ron\""]);
    let gamma = write_shot_at(&d.join("x}.ron"), "gamma", (1, 2), 0.0);
    refused(&gamma, &[s(&gamma), "\"x}.ron\"", "'}'"]);
    // A path that is not Unicode cannot be written in a template at all.
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt as _;
        let name = std::ffi::OsStr::from_bytes(b"bad\xff.ron");
        let bad = write_shot_at(&d.join(name), "delta", (1, 2), 0.0);
        refused(&bad, &["not valid Unicode"]);
    }
}

/// Names over OpenJD's limits (a step's name 64 characters, the job's 128, without the
/// FEATURE_BUNDLE_1 extension) and names that would make two steps alike are refused at
/// export; names at the limits export to templates `openjd check` accepts, and the same
/// templates with one character more are refused by `openjd check` itself.
#[test]
fn names_over_openjds_limits_are_refused_at_export() {
    let test = "names_over_openjds_limits_are_refused_at_export";
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let refused = |input: &Path, needles: &[&str]| {
        let o = export(input, &d.join("refused.json"), &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n:?} in: {err}");
        }
    };
    // A shot's step: its name.
    let at = write_shot_at(&d.join("at.ron"), &"s".repeat(64), (1, 2), 0.0);
    let over = write_shot_at(&d.join("over.ron"), &"s".repeat(65), (1, 2), 0.0);
    refused(&over, &[s(&over), "65 characters", "at most 64"]);
    // A keyed shot's worlds stage: `NAME worlds`.
    let keyed_at = write_keyed_shot_named(d, &"k".repeat(57));
    let keyed_over = write_keyed_shot_named(d, &"k".repeat(58));
    refused(&keyed_over, &[s(&keyed_over), "worlds", "at most 64"]);
    // The job: a sequence's name.
    let seq = |file: &str, name: &str, shots: &str| {
        let path = d.join(file);
        let text = format!(
            "Sequence(name: {}, output: \"out\", shots: [{shots}])",
            ron_string(name)
        );
        std::fs::write(&path, text).unwrap();
        path
    };
    let seq_at = seq("seq_at.ron", &"q".repeat(128), "(path: \"at.ron\")");
    let seq_over = seq("seq_over.ron", &"q".repeat(129), "(path: \"at.ron\")");
    refused(&seq_over, &[s(&seq_over), "129 characters", "at most 128"]);
    // Two steps alike: a keyed shot's worlds stage and a shot named as it.
    write_keyed_shot_named(d, "dup");
    write_shot(d, "dup worlds", (1, 2), 0.0);
    let dup = seq(
        "dup_seq.ron",
        "dup",
        "(path: \"dup.ron\"), (path: \"dup worlds.ron\")",
    );
    refused(&dup, &["\"dup worlds\"", "both"]);
    let Some(openjd) = openjd(test) else {
        return;
    };
    // At the limits: accepted by openjd; one more character: refused by openjd too.
    let longer = |template: &Path, pointers: &[&str]| {
        let mut v = read_json(template);
        for p in pointers {
            let x = v.pointer_mut(p).unwrap();
            *x = serde_json::Value::String(format!("{}x", x.as_str().unwrap()));
        }
        let path = d.join("longer.json");
        std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
        path
    };
    for (input, pointers, why) in [
        (&at, &["/steps/0/name"][..], "at most 64"),
        (
            &keyed_at,
            &["/steps/0/name", "/steps/1/dependencies/0/dependsOn"][..],
            "at most 64",
        ),
        (&seq_at, &["/name"][..], "at most 128"),
    ] {
        let template = d.join("at.json");
        worldproj_ok(&["farm", "export", s(input), "--out", s(&template)]);
        openjd_check(&openjd, &template);
        openjd_refuses(&openjd, &longer(&template, pointers), why);
    }
}

/// Quotes, backslashes, spaces and letters beyond ASCII in shot names, a sequence's name and
/// the shot files' paths are written as they are: both formats pass `openjd check`, name
/// the steps and folders as written, and `openjd run` puts each shot's frames, a plain
/// render's, in OutputRoot/NAME.
#[test]
fn names_and_paths_with_quotes_and_accents_run_as_written() {
    let test = "names_and_paths_with_quotes_and_accents_run_as_written";
    let Some(openjd) = openjd(test) else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let folder = "my \"shots\" é";
    // A backslash is a character of a Unix file name (on Windows it would part the path).
    let file = if cfg!(unix) {
        "take\\1 ü.ron"
    } else {
        "take 1 ü.ron"
    };
    let name = "it's \"über\" 1";
    std::fs::create_dir(d.join(folder)).unwrap();
    let odd = write_shot_at(&d.join(folder).join(file), name, (1, 3), 30.0);
    let alpha = write_shot(d, "alpha", (1, 2), 0.0);
    // (Names hold no slash or backslash: shot and sequence files refuse them.)
    let seq_name = "reel \"α\" ü";
    let seq = d.join("reel.ron");
    std::fs::write(
        &seq,
        format!(
            "Sequence(name: {}, output: \"out\", shots: [(path: {}), (path: \"alpha.ron\")])",
            ron_string(seq_name),
            ron_string(&format!("{folder}/{file}"))
        ),
    )
    .unwrap();
    let plain = d.join("plain");
    worldproj_ok(&["render", s(&odd), "--out", s(&plain.join(name))]);
    worldproj_ok(&["render", s(&alpha), "--out", s(&plain.join("alpha"))]);
    let (json, yaml) = (d.join("reel.json"), d.join("reel.yaml"));
    for t in [&json, &yaml] {
        worldproj_ok(&["farm", "export", s(&seq), "--out", s(t), "--chunk", "2"]);
        openjd_check(&openjd, t);
    }
    let v = read_json(&json);
    assert_eq!(v["name"], seq_name);
    assert_eq!(v["steps"][0]["name"], name);
    let args = &v["steps"][0]["script"]["actions"]["onRun"]["args"];
    assert_eq!(args[1], format!("{{{{Param.SceneDir}}}}/{folder}/{file}"));
    assert_eq!(args[5], format!("{{{{Param.OutputRoot}}}}/{name}"));
    if let Some(python) = python_with_yaml(test, &openjd) {
        same_data(&python, &json, &[&yaml]);
    }
    let farm = d.join("farm json");
    run_steps(&openjd, &json, &[name, "alpha"], &farm);
    same_frames(
        &farm.join(name),
        &plain.join(name),
        "the JSON job's odd shot",
    );
    same_frames(
        &farm.join("alpha"),
        &plain.join("alpha"),
        "the JSON job's alpha",
    );
    let farm = d.join("farm yaml");
    run_steps(&openjd, &yaml, &[name], &farm);
    same_frames(
        &farm.join(name),
        &plain.join(name),
        "the YAML job's odd shot",
    );
    assert_eq!(files_in(&farm), [name], "nothing but the shot's folder");
}

/// `--out JOB.json` writes JSON and `.yaml` / `.yml` YAML (any case, as openjd-cli reads
/// them), the same data in each; both pass `openjd check`. Another extension, or none, is
/// refused (exit 2) and nothing is written.
#[test]
fn templates_are_json_or_yaml_by_the_extension() {
    let test = "templates_are_json_or_yaml_by_the_extension";
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_keyed_shot(d);
    write_shot(d, "alpha", (1, 5), 0.0);
    let seq = d.join("reel.ron");
    std::fs::write(
        &seq,
        r#"Sequence(name: "reel", output: "out",
            shots: [(path: "keyed.ron"), (path: "alpha.ron", frames: "2-4")])"#,
    )
    .unwrap();
    let outs = ["job.json", "job.yaml", "job.yml", "JOB.JSON", "JOB.YAML"].map(|f| d.join(f));
    for out in &outs {
        worldproj_ok(&["farm", "export", s(&seq), "--out", s(out), "--chunk", "3"]);
    }
    // The JSON ones are JSON, and say what the YAML ones say.
    let v = read_json(&outs[0]);
    assert_eq!(v, read_json(&outs[3]));
    let steps: Vec<&str> = v["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(steps, ["keyed worlds", "keyed", "alpha"]);
    assert_eq!(
        v["steps"][1]["dependencies"][0]["dependsOn"],
        "keyed worlds"
    );
    let frames = &v["steps"][2]["parameterSpace"]["taskParameterDefinitions"][0];
    assert_eq!(frames["type"], "CHUNK[INT]");
    assert_eq!(frames["range"], "2-4");
    assert_eq!(frames["chunks"]["defaultTaskCount"], 3);
    let yaml = std::fs::read_to_string(&outs[1]).unwrap();
    assert!(
        yaml.starts_with("specificationVersion: \"jobtemplate-2023-09\"\n"),
        "{yaml}"
    );
    // Other extensions.
    for bad in ["job.txt", "job", "job.yaml.bak"] {
        let out = d.join(bad);
        let o = export(&seq, &out, &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{bad}: {err}");
        assert!(
            err.contains(bad) && err.contains(".json") && err.contains(".yaml, .yml"),
            "{err}"
        );
        assert!(!out.exists());
    }
    let Some(openjd) = openjd(test) else {
        return;
    };
    for out in &outs {
        openjd_check(&openjd, out);
    }
    if let Some(python) = python_with_yaml(test, &openjd) {
        same_data(&python, &outs[0], &[&outs[1], &outs[2], &outs[4]]);
    }
}

/// Bad options to `farm export` are bad input (exit 2: a farm should not retry); a template
/// that cannot be written, as in a folder that does not exist, is a failed run (exit 1).
#[test]
fn export_refusals_exit_2_and_unwritable_templates_exit_1() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let shot = write_shot(d, "alpha", (1, 3), 0.0);
    let o = export(&shot, &d.join("job.yaml"), &["--chunk", "0"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--chunk 0"), "{err}");
    assert!(!d.join("job.yaml").exists());
    let o = export(&shot, &d.join("missing/job.yaml"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("missing") && err.contains("does not exist"),
        "{err}"
    );
    // A shot that does not validate is bad input too.
    std::fs::write(d.join("broken.ron"), "Shot(name: \"broken\")").unwrap();
    let o = export(&d.join("broken.ron"), &d.join("job.yaml"), &[]);
    assert_eq!(o.status.code(), Some(2));
}

/// Without openjd the OpenJD tests skip loudly: `SKIPPED TEST: ...` and the install command on
/// standard output, which `cargo test` shows for a passing test; under CI they fail instead.
/// (This test runs one of them in a child process with an $OPENJD that does not exist, with
/// `CI` unset and set to each kind of value, expecting what `common::ci_means` says of it.)
#[test]
fn a_missing_openjd_is_a_loud_skip_outside_ci_and_a_failure_under_ci() {
    let me = std::env::current_exe().unwrap();
    let victim = "a_keyed_world_is_a_stage_the_frame_chunks_depend_on";
    let run = |ci: Option<&str>| {
        let mut c = Command::new(&me);
        c.args([victim, "--exact", "--test-threads=1"])
            .env("OPENJD", "/nonexistent/openjd");
        match ci {
            Some(v) => c.env("CI", v),
            None => c.env_remove("CI"),
        };
        let o = c.output().unwrap();
        let out = String::from_utf8_lossy(&o.stdout).to_string();
        (
            o.status.success(),
            out + &String::from_utf8_lossy(&o.stderr),
        )
    };
    for ci in [None, Some(""), Some("false"), Some("true"), Some("1")] {
        let (ok, text) = run(ci);
        if common::ci_means(ci) {
            assert!(!ok, "CI={ci:?}: {text}");
            assert!(
                text.contains("openjd is not installed, and under CI it must be installed"),
                "CI={ci:?}: {text}"
            );
        } else {
            assert!(ok, "CI={ci:?}: {text}");
            assert!(
                text.contains(&format!("SKIPPED {victim}: openjd is not installed"))
                    && text.contains("pip install openjd-cli")
                    && text.contains("1 passed"),
                "CI={ci:?}: {text}"
            );
        }
    }
    // Both kinds are among the values tried.
    assert!(common::ci_means(Some("true")) && !common::ci_means(Some("false")));
}
