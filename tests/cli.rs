//! Bad input on the command line: every failure must exit non-zero, name the file or option
//! and the cause on stderr, never panic, and leave nothing behind in the output folder (no
//! output file and no `.NAME.partial-PID` temporary).

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::*;
use glam::Vec3;
use worldproj::io::image_file::{read_image, write_image, Display};
use worldproj::world::image::Image;

fn s(p: &Path) -> &str {
    p.to_str().expect("temporary paths are UTF-8")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a clean failure: non-zero exit, no panic, and every one of `needles` in stderr
/// (case-insensitive). Returns stderr.
fn assert_fails(what: &str, o: &Output, needles: &[&str]) -> String {
    let err = stderr(o);
    assert!(
        !o.status.success(),
        "{what}: expected failure, got success; stderr:\n{err}"
    );
    assert!(
        !err.contains("panicked"),
        "{what}: panicked instead of failing cleanly:\n{err}"
    );
    let lower = err.to_lowercase();
    for n in needles {
        assert!(
            lower.contains(&n.to_lowercase()),
            "{what}: stderr does not mention {n:?}:\n{err}"
        );
    }
    err
}

/// Every file under `dir` (recursively), as sorted paths relative to `dir`. Hidden files
/// (the `.NAME.partial-PID` temporaries) are included.
fn files_under(dir: &Path) -> Vec<String> {
    fn walk(root: &Path, dir: &Path, out: &mut Vec<String>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                let rel = p.strip_prefix(root).unwrap();
                out.push(rel.to_string_lossy().replace('\\', "/"));
            }
        }
    }
    let mut out = vec![];
    walk(dir, dir, &mut out);
    out.sort();
    out
}

/// Asserts that `dir` holds exactly the files `expected` (sorted or not).
fn assert_only(what: &str, dir: &Path, expected: &[&str]) {
    let mut want: Vec<String> = expected.iter().map(|e| e.to_string()).collect();
    want.sort();
    let got = files_under(dir);
    assert_eq!(
        got, want,
        "{what}: the folder should hold exactly {want:?} (an output or a partial file was left)"
    );
}

/// Writes an image with worldproj's own writer.
fn write(dir: &Path, name: &str, img: &Image) -> PathBuf {
    let p = dir.join(name);
    write_image(&p, img, &Display::default()).unwrap();
    p
}

/// The first ~half of courtyard.exr, a truncated but real EXR.
fn truncated(dir: &Path) -> PathBuf {
    let bytes = std::fs::read(courtyard()).unwrap();
    assert!(bytes.len() > 1000);
    let p = dir.join("truncated.exr");
    std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
    p
}

// ---------------------------------------------------------------------------------------
// 1. Missing files

#[test]
fn missing_input_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("nope.exr");
    let out = dir.path().join("out.exr");
    let o = worldproj(&["convert", s(&input), s(&out), "--to", "cube"]);
    assert_fails("convert nope.exr", &o, &[s(&input), "no such file"]);
    assert_only("convert nope.exr", dir.path(), &[]);

    let o = worldproj(&["info", s(&input)]);
    assert_fails("info nope.exr", &o, &[s(&input), "no such file"]);
    assert!(stdout(&o).is_empty(), "info printed for a missing file");
}

#[test]
fn missing_shot_file_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("nope.ron");
    let o = worldproj(&["render", s(&shot), "--out", s(&dir.path().join("out"))]);
    assert_fails("render nope.ron", &o, &[s(&shot), "no such file"]);
    assert_only("render nope.ron", dir.path(), &[]);
    assert!(
        !dir.path().join("out").exists(),
        "render made its --out folder"
    );
}

// ---------------------------------------------------------------------------------------
// 2. Truncated EXR

#[test]
fn truncated_exr_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let input = truncated(dir.path());
    let out = dir.path().join("out.exr");
    for to in ["cube", "equirect"] {
        let o = worldproj(&["convert", s(&input), s(&out), "--to", to]);
        assert_fails("convert truncated.exr", &o, &[s(&input), "OpenEXR"]);
        assert_only("convert truncated.exr", dir.path(), &["truncated.exr"]);
    }
    let o = worldproj(&["info", s(&input)]);
    assert_fails("info truncated.exr", &o, &[s(&input), "OpenEXR"]);
    assert!(
        stdout(&o).is_empty(),
        "info printed a description of a file it could not read:\n{}",
        stdout(&o)
    );
}

#[test]
fn truncated_exr_header_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(courtyard()).unwrap();
    let out = dir.path().join("out.exr");
    for n in [0, 3, 40, 300] {
        let input = dir.path().join(format!("head{n}.exr"));
        std::fs::write(&input, &bytes[..n]).unwrap();
        let o = worldproj(&["convert", s(&input), s(&out), "--to", "cube"]);
        assert_fails(&format!("convert {n} bytes"), &o, &[s(&input), "OpenEXR"]);
        let o = worldproj(&["info", s(&input)]);
        assert_fails(&format!("info {n} bytes"), &o, &[s(&input), "OpenEXR"]);
        std::fs::remove_file(&input).unwrap();
        assert_only("truncated header", dir.path(), &[]);
    }
}

// ---------------------------------------------------------------------------------------
// 3. Unknown layout

#[test]
fn unknown_layout_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let o = worldproj(&[
        "convert",
        s(&courtyard()),
        s(&out),
        "--to",
        "cube",
        "--layout",
        "c7x1",
    ]);
    let err = assert_fails("--layout c7x1", &o, &["c7x1", "--layout", "c6x1"]);
    assert_eq!(o.status.code(), Some(2), "clap usage errors exit 2:\n{err}");
    assert_only("--layout c7x1", dir.path(), &[]);

    let o = worldproj(&[
        "convert",
        s(&courtyard()),
        s(&out),
        "--to",
        "cube",
        "--from-layout",
        "c7x1",
    ]);
    assert_fails("--from-layout c7x1", &o, &["c7x1", "--from-layout"]);
    assert_eq!(o.status.code(), Some(2));
    assert_only("--from-layout c7x1", dir.path(), &[]);
}

// ---------------------------------------------------------------------------------------
// 4. Ambiguous aspect

#[test]
fn ambiguous_shapes_ask_for_from() {
    let dir = tempfile::tempdir().unwrap();
    let square = write(dir.path(), "square.exr", &Image::new(64, 64));
    let wide = write(dir.path(), "wide.exr", &Image::new(96, 32));
    let out = dir.path().join("out.exr");

    let o = worldproj(&["convert", s(&square), s(&out), "--to", "equirect"]);
    assert_fails("square input", &o, &[s(&square), "ambiguous", "--from"]);
    assert_only("square input", dir.path(), &["square.exr", "wide.exr"]);

    let o = worldproj(&["convert", s(&wide), s(&out), "--to", "cube"]);
    assert_fails(
        "3:1 input",
        &o,
        &[s(&wide), "cannot tell", "96x32", "--from"],
    );
    assert_only("3:1 input", dir.path(), &["square.exr", "wide.exr"]);

    let o = worldproj_ok(&[
        "convert",
        s(&square),
        s(&out),
        "--to",
        "equirect",
        "--width",
        "64",
        "--from",
        "fisheye",
    ]);
    assert!(!stderr(&o).contains("panicked"));
    let img = read_image(&out).unwrap();
    assert_eq!((img.width, img.height), (64, 32));
    assert_only(
        "square input with --from",
        dir.path(),
        &["out.exr", "square.exr", "wide.exr"],
    );
}

// ---------------------------------------------------------------------------------------
// 5. Zero and absurd sizes

#[test]
fn zero_and_absurd_sizes_are_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let cases: [(&[&str], &[&str]); 7] = [
        (&["--to", "cube", "--size", "0"], &["--size 0", "no pixels"]),
        (
            &["--to", "cube", "--size", "100000000"],
            &["--size 100000000", "too large"],
        ),
        (
            &["--to", "cube", "--size", "65537"],
            &["--size 65537", "too large"],
        ),
        (
            &["--to", "equirect", "--width", "0"],
            &["--width 0", "no pixels"],
        ),
        (
            &["--to", "perspective", "--height", "0"],
            &["--height 0", "no pixels"],
        ),
        (
            &[
                "--to", "equirect", "--width", "200000", "--height", "200000",
            ],
            &["--width", "200000x200000", "too large"],
        ),
        (
            &["--to", "equirect", "--width", "200000"],
            &["--width", "200000", "too large"],
        ),
    ];
    // The real input, and a missing one: the size is refused before the input is read.
    let missing = dir.path().join("missing.exr");
    for input in [courtyard(), missing] {
        for (args, needles) in &cases {
            let mut full = vec!["convert", s(&input), s(&out)];
            full.extend_from_slice(args);
            let t0 = std::time::Instant::now();
            let o = worldproj(&full);
            let what = format!("{args:?} on {}", input.display());
            assert_fails(&what, &o, needles);
            eprintln!("{what}: refused in {:.3} s", t0.elapsed().as_secs_f64());
            assert_only(&what, dir.path(), &[]);
        }
    }
}

// ---------------------------------------------------------------------------------------
// 6. Shot files

/// The valid minimal shot, one field per line so errors have known lines:
///
/// ```text
///  1 (
///  2     name: "cli",
///  3     world: Sky(()),
///  4     camera: (
///  5         lens: Perspective(fov: 60),
///  6         keys: [
///  7             (frame: 1),
///  8         ],
///  9     ),
/// 10     resolution: (32, 18),
/// 11     frames: (1, 2),
/// 12     output: "OUT/f_{frame:04}.exr",
/// 13 )
/// ```
///
/// `changes` replace whole lines (1-based); a replacement may span several lines.
fn shot_text(out_dir: &Path, changes: &[(usize, &str)]) -> String {
    let out = out_dir.to_string_lossy().replace('\\', "/");
    let pattern = format!("    output: \"{out}/f_{{frame:04}}.exr\",");
    let mut lines: Vec<String> = [
        "(",
        "    name: \"cli\",",
        "    world: Sky(()),",
        "    camera: (",
        "        lens: Perspective(fov: 60),",
        "        keys: [",
        "            (frame: 1),",
        "        ],",
        "    ),",
        "    resolution: (32, 18),",
        "    frames: (1, 2),",
        &pattern,
        ")",
    ]
    .iter()
    .map(|l| l.to_string())
    .collect();
    for &(n, text) in changes {
        lines[n - 1] = text.to_string();
    }
    lines.join("\n") + "\n"
}

/// Asserts that stderr holds `PATH:LINE:COL:` for the given line (any column from 1).
fn assert_place(what: &str, err: &str, path: &Path, line: usize) {
    let prefix = format!("{}:{line}:", path.display());
    let at = err
        .find(&prefix)
        .unwrap_or_else(|| panic!("{what}: stderr has no {prefix}COL:\n{err}"));
    let rest = &err[at + prefix.len()..];
    let digits: String = rest.chars().take_while(|c| c.is_ascii_digit()).collect();
    let col: usize = digits
        .parse()
        .unwrap_or_else(|_| panic!("{what}: no column after {prefix}:\n{err}"));
    assert!(col >= 1, "{what}: column {col}");
    assert!(
        rest[digits.len()..].starts_with(':'),
        "{what}: expected {prefix}{col}: in\n{err}"
    );
}

/// A broken shot: what is wrong, the line changes, the line the error must name, and what
/// stderr must say.
type ShotCase<'a> = (&'a str, &'a [(usize, &'a str)], usize, &'a [&'a str]);

#[test]
fn malformed_shots_point_at_the_line() {
    let cases: &[ShotCase] = &[
        (
            "syntax error",
            &[(10, "    resolution: (32 18),")],
            10,
            &["comma"],
        ),
        (
            "unknown key field",
            &[(7, "            (frame: 1, zoom: 3),")],
            7,
            &["zoom"],
        ),
        (
            "unknown shot field",
            &[(2, "    name: \"cli\", colour: 3,")],
            2,
            &["colour"],
        ),
        (
            "negative fov",
            &[(5, "        lens: Perspective(fov: -5),")],
            5,
            &["field of view", "-5"],
        ),
        (
            "perspective fov of 180 or more",
            &[(5, "        lens: Perspective(fov: 200),")],
            5,
            &["(0, 180)", "200"],
        ),
        (
            "backwards frames",
            &[(11, "    frames: (10, 1),")],
            11,
            &["first frame 10 is after last frame 1"],
        ),
        (
            // The field name also appears in a string earlier in the file.
            "backwards frames, name \"frames\"",
            &[(2, "    name: \"frames\","), (11, "    frames: (10, 1),")],
            11,
            &["first frame 10 is after last frame 1"],
        ),
        (
            "too many frames",
            &[(11, "    frames: (1, 2000000),")],
            11,
            &["too many"],
        ),
        (
            "zero resolution",
            &[(10, "    resolution: (0, 18),")],
            10,
            &["no pixels"],
        ),
        (
            "absurd resolution",
            &[(10, "    resolution: (100000, 100000),")],
            10,
            &["too large"],
        ),
        (
            "keys out of order",
            &[(
                7,
                "            (frame: 1),\n            // frame: 9\n            (frame: 1),",
            )],
            9,
            &["key 2", "not after"],
        ),
        (
            "missing world file",
            &[(3, "    world: File(path: \"missing.exr\"),")],
            3,
            &["missing.exr", "does not exist"],
        ),
    ];
    for (what, changes, line, needles) in cases {
        let dir = tempfile::tempdir().unwrap();
        let out_dir = dir.path().join("out");
        let shot = dir.path().join("shot.ron");
        std::fs::write(&shot, shot_text(&out_dir, changes)).unwrap();
        let o = worldproj(&["render", s(&shot)]);
        let err = assert_fails(what, &o, needles);
        assert_place(what, &err, &shot, *line);
        assert_only(what, dir.path(), &["shot.ron"]);
    }
}

#[test]
fn valid_shot_renders_and_skips_existing() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let shot = dir.path().join("shot.ron");
    std::fs::write(&shot, shot_text(&out_dir, &[])).unwrap();

    let o = worldproj_ok(&["render", s(&shot), "--no-progress-bar"]);
    let err = stderr(&o);
    assert!(
        err.contains("rendered 2 frames (0 skipped)"),
        "summary:\n{err}"
    );
    assert_only("render", &out_dir, &["f_0001.exr", "f_0002.exr"]);
    for f in ["f_0001.exr", "f_0002.exr"] {
        let img = read_image(&out_dir.join(f)).unwrap();
        assert_eq!((img.width, img.height), (32, 18), "{f}");
        assert_eq!(img.stats().non_finite(), 0, "{f}");
        assert!(img.stats().max > 0.0, "{f} is black");
    }

    // A skipped frame is not touched: a complete frame of this shot keeps its bytes and its
    // modification time (tests/faults.rs checks the files it renders again).
    let kept = out_dir.join("f_0001.exr");
    let (bytes, time) = (
        std::fs::read(&kept).unwrap(),
        std::fs::metadata(&kept).unwrap().modified().unwrap(),
    );
    let o = worldproj_ok(&["render", s(&shot), "--skip-existing", "--no-progress-bar"]);
    let err = stderr(&o);
    assert!(
        err.contains("rendered 0 frames (2 skipped)"),
        "summary:\n{err}"
    );
    assert_eq!(std::fs::read(&kept).unwrap(), bytes);
    assert_eq!(std::fs::metadata(&kept).unwrap().modified().unwrap(), time);
    assert_only(
        "render --skip-existing",
        &out_dir,
        &["f_0001.exr", "f_0002.exr"],
    );
}

// ---------------------------------------------------------------------------------------
// 7. NaN and Inf in an input

/// A 64x32 lat-long map with 15 NaN values (5 pixels) and 3 +Inf values (2 pixels).
fn non_finite_image(dir: &Path) -> PathBuf {
    let mut img = Image::from_fn(64, 32, |x, y| Vec3::splat(0.25 + 0.01 * (x + y) as f32));
    for i in 0..5 {
        img.set(3 + 7 * i, 10, Vec3::splat(f32::NAN));
    }
    img.set(40, 20, Vec3::new(f32::INFINITY, 0.5, f32::INFINITY));
    img.set(41, 20, Vec3::new(1.0, f32::INFINITY, 1.0));
    write(dir, "bad.exr", &img)
}

/// The number after `key` on stdout (`nan:` / `inf:`).
fn count_after(text: &str, key: &str) -> usize {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no {key} in:\n{text}"));
    text[at + key.len()..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count after {key} in:\n{text}"))
}

#[test]
fn info_counts_nan_and_inf() {
    let dir = tempfile::tempdir().unwrap();
    let bad = non_finite_image(dir.path());
    let o = worldproj_ok(&["info", s(&bad)]);
    let text = stdout(&o);
    assert_eq!(count_after(&text, "nan:"), 15, "{text}");
    assert_eq!(count_after(&text, "inf:"), 3, "{text}");
    assert!(text.contains("64x32"), "{text}");
    assert_only("info", dir.path(), &["bad.exr"]);
}

#[test]
fn convert_sanitises_nan_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let bad = non_finite_image(dir.path());
    let out = dir.path().join("out.exr");
    // Nearest at the same size copies pixels, so the replaced values reach the output as is.
    let o = worldproj_ok(&[
        "convert",
        s(&bad),
        s(&out),
        "--to",
        "equirect",
        "--filter",
        "nearest",
    ]);
    let err = stderr(&o);
    for n in [
        "warning",
        s(&bad),
        "replaced 18 non-finite values",
        "15 NaN",
        "3 Inf",
    ] {
        assert!(err.contains(n), "warning does not say {n:?}:\n{err}");
    }
    let img = read_image(&out).unwrap();
    assert_eq!((img.width, img.height), (64, 32));
    let st = img.stats();
    assert_eq!(st.non_finite(), 0, "NaN or Inf reached the output");
    assert_eq!(st.max, 65504.0, "+Inf should become 65504");
    assert_only(
        "convert --nan sanitise",
        dir.path(),
        &["bad.exr", "out.exr"],
    );
}

#[test]
fn convert_nan_refuse_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let bad = non_finite_image(dir.path());
    let out = dir.path().join("out.exr");
    for to in ["equirect", "cube"] {
        let o = worldproj(&["convert", s(&bad), s(&out), "--to", to, "--nan", "refuse"]);
        assert_fails(
            "convert --nan refuse",
            &o,
            &[s(&bad), "15 NaN and 3 infinite", "--nan sanitise"],
        );
        assert_only("convert --nan refuse", dir.path(), &["bad.exr"]);
    }
}

#[test]
fn render_refuses_a_world_with_nan() {
    let dir = tempfile::tempdir().unwrap();
    let bad = non_finite_image(dir.path());
    let out_dir = dir.path().join("out");
    let shot = dir.path().join("shot.ron");
    std::fs::write(
        &shot,
        shot_text(&out_dir, &[(3, "    world: File(path: \"bad.exr\"),")]),
    )
    .unwrap();
    let o = worldproj(&["render", s(&shot)]);
    assert_fails("render NaN world", &o, &[s(&bad), "15 NaN and 3 infinite"]);
    assert!(files_under(&out_dir).is_empty(), "render wrote frames");
    assert_only("render NaN world", dir.path(), &["bad.exr", "shot.ron"]);
}

// ---------------------------------------------------------------------------------------
// 8. --help

#[test]
fn help_works_for_every_subcommand() {
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--help"],
            &["convert", "info", "render", "check", "--threads", "--quiet"],
        ),
        (
            &["convert", "--help"],
            &[
                "--to", "--layout", "--size", "--width", "--height", "--from", "--nan",
            ],
        ),
        (&["info", "--help"], &["<FILE>"]),
        (
            &["render", "--help"],
            &["<SHOT>", "--frames", "--out", "--skip-existing", "--hold"],
        ),
        (&["check", "--help"], &["<SHOT>", "--frames", "--out"]),
    ];
    for (args, needles) in cases {
        let o = worldproj(args);
        let text = stdout(&o);
        assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
        for n in needles {
            assert!(text.contains(n), "{args:?} does not mention {n}:\n{text}");
        }
    }
    // No subcommand is a usage error, not a crash.
    let o = worldproj(&[]);
    assert_fails("no subcommand", &o, &["Usage"]);
    assert_eq!(o.status.code(), Some(2));
}

/// The parts of `report --only` that docs/commands.md's synopsis of `worldproj report` lists
/// (`[--only a|b|...]`).
fn documented_report_parts() -> Vec<String> {
    let commands = std::fs::read_to_string(repo().join("docs/commands.md")).unwrap();
    let line = commands
        .lines()
        .find(|l| l.starts_with("worldproj report"))
        .expect("docs/commands.md shows worldproj report");
    let at = line
        .find("[--only ")
        .expect("docs/commands.md's report line has --only")
        + "[--only ".len();
    let list = &line[at..at + line[at..].find(']').unwrap()];
    list.split('|').map(|p| p.trim().to_string()).collect()
}

#[test]
fn report_help_lists_every_part_the_docs_name() {
    let parts = documented_report_parts();
    assert!(parts.len() >= 6, "docs/commands.md lists {parts:?}");
    let o = worldproj(&["report", "--help"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let help = stdout(&o);
    // clap's long help: `--only <ONLY>`, its text, then "Possible values:" and one
    // "- name: help" line per value, up to a blank line.
    let only = &help[help
        .find("--only <ONLY>")
        .expect("report --help shows --only")..];
    let values = &only[only
        .find("Possible values:")
        .expect("--only lists its values")..];
    let listed: Vec<(String, String)> = values
        .lines()
        .skip(1)
        .map(str::trim)
        .take_while(|l| l.starts_with("- "))
        .map(|l| {
            let (name, text) = l[2..].split_once(':').unwrap_or((&l[2..], ""));
            (name.trim().to_string(), text.trim().to_string())
        })
        .collect();
    let names: Vec<&String> = listed.iter().map(|(n, _)| n).collect();
    assert_eq!(
        names,
        parts.iter().collect::<Vec<_>>(),
        "report --help:\n{help}"
    );
    for (name, text) in &listed {
        assert!(
            text.contains(".md"),
            "--only {name} does not say what it is and writes: {text:?}\n{help}"
        );
    }
    // The short help's one line names them all too.
    let short = stdout(&worldproj(&["report", "-h"]));
    let line = short.lines().find(|l| l.contains("--only")).unwrap();
    assert!(
        line.contains(&format!("[possible values: {}]", parts.join(", "))),
        "{line}"
    );
}

// ---------------------------------------------------------------------------------------
// 9. Bad output names

#[test]
fn bad_output_extension_fails_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.xyz");
    let court = courtyard();
    for args in [
        &["--to", "cube"][..],
        &["--to", "cube", "--layout", "six"],
        &["--to", "equirect"],
    ] {
        let mut full = vec!["convert", s(&court), s(&out)];
        full.extend_from_slice(args);
        let o = worldproj(&full);
        assert_fails(&format!("{args:?}"), &o, &[s(&out), "unknown image type"]);
        assert_only(&format!("{args:?}"), dir.path(), &[]);
    }
    // The output name is checked before the input is even read: an unreadable input still
    // gets the complaint about the output.
    let input = truncated(dir.path());
    let o = worldproj(&["convert", s(&input), s(&out), "--to", "cube"]);
    let err = assert_fails(
        "out.xyz from a truncated input",
        &o,
        &[s(&out), "unknown image type"],
    );
    assert!(!err.contains("OpenEXR"), "the input was read first:\n{err}");
    assert_only(
        "out.xyz from a truncated input",
        dir.path(),
        &["truncated.exr"],
    );
}

#[test]
fn missing_output_folder_fails_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let input = truncated(dir.path());
    let out = dir.path().join("no-such-folder").join("out.exr");
    for input in [courtyard(), input] {
        let o = worldproj(&["convert", s(&input), s(&out), "--to", "cube"]);
        let err = assert_fails(
            "missing output folder",
            &o,
            &["no-such-folder", "does not exist"],
        );
        assert!(!err.contains("OpenEXR"), "the input was read first:\n{err}");
        assert_only("missing output folder", dir.path(), &["truncated.exr"]);
    }
}

#[test]
fn bad_output_pattern_in_a_shot_fails_before_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let shot = dir.path().join("shot.ron");
    let pattern = format!(
        "    output: \"{}/f_{{frame:04}}.xyz\",",
        out_dir.to_string_lossy().replace('\\', "/")
    );
    std::fs::write(&shot, shot_text(&out_dir, &[(12, &pattern)])).unwrap();
    let o = worldproj(&["render", s(&shot)]);
    let err = assert_fails("render .xyz", &o, &["f_{frame:04}.xyz", "must end in"]);
    assert_place("render .xyz", &err, &shot, 12);
    assert_only("render .xyz", dir.path(), &["shot.ron"]);
}

// ---------------------------------------------------------------------------------------
// 10. convert, bake and prepare: what they wrote, and prepare's folder and memory

/// A shot whose world is a small `Scene(...)`: a grey ball under the procedural sky, baked
/// into faces of 16^2.
fn small_scene_shot(dir: &Path) -> PathBuf {
    let path = dir.join("scene.ron");
    std::fs::write(
        &path,
        r#"Shot(
    name: "scene",
    world: Scene(
        objects: [
            (name: "ball", shape: Sphere(radius: 1.0), material: Env(diffuse: (0.5, 0.5, 0.5)),
             keys: [(frame: 1, position: (0.0, 0.0, -5.0))]),
        ],
        sky: Sky(()),
        centre: (0.0, 0.0, 0.0),
        size: 16,
    ),
    camera: (lens: Perspective(fov: 60), keys: [(frame: 1)]),
    resolution: (32, 16),
    frames: (1, 1),
    output: "out/f_{frame:04}.exr",
)"#,
    )
    .unwrap();
    path
}

/// The one line a command printed on success, `wrote PATHS: WHAT, N bytes on disk, in T s`,
/// checked against the files (each named, their sizes on disk summed) and the wall time the
/// test saw; returns WHAT.
fn check_wrote_line(what: &str, o: &Output, files: &[PathBuf], wall: f64) -> String {
    let err = stderr(o);
    assert!(o.status.success(), "{what} failed: {err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{what}: one line on stderr, got:\n{err}");
    let line = lines[0];
    let rest = line
        .strip_prefix("wrote ")
        .unwrap_or_else(|| panic!("{what}: {line}"));
    let (names, tail) = rest.split_once(": ").unwrap();
    let named: Vec<&str> = names.split(", ").collect();
    let want: Vec<&str> = files.iter().map(|p| s(p)).collect();
    assert_eq!(named, want, "{what}: {line}");
    let on_disk: u64 = files
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .sum();
    assert!(
        tail.contains(&format!(", {on_disk} bytes on disk, in ")),
        "{what}: the files take {on_disk} bytes: {line}"
    );
    let seconds: f64 = tail
        .rsplit_once(", in ")
        .and_then(|(_, t)| t.strip_suffix(" s"))
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{what}: no time in {line}"));
    assert!(
        (0.0..=wall + 0.01).contains(&seconds),
        "{what}: {seconds} s, but the process ran {wall} s"
    );
    tail.split_once(&format!(", {on_disk} bytes"))
        .unwrap()
        .0
        .to_string()
}

/// Runs worldproj with `args`, and the wall time it took.
fn timed_run(args: &[&str]) -> (Output, f64) {
    let t0 = std::time::Instant::now();
    let o = worldproj(args);
    (o, t0.elapsed().as_secs_f64())
}

#[test]
fn convert_bake_and_prepare_say_what_they_wrote_unless_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let court = courtyard();
    let shot = small_scene_shot(d);
    let six = |base: &str| -> Vec<PathBuf> {
        ["px", "nx", "py", "ny", "pz", "nz"]
            .iter()
            .map(|f| d.join(format!("{base}_{f}.exr")))
            .collect()
    };
    let png = d.join("view.png");
    let cube = d.join("cube.exr");
    let baked = d.join("baked.exr");
    let (six_base, prep_base, half_base) =
        (d.join("six.exr"), d.join("prep.exr"), d.join("half.exr"));
    // (what, the command, the files it writes, what its line must say of them)
    type Case<'a> = (&'a str, Vec<&'a str>, Vec<PathBuf>, &'a [&'a str]);
    let cases: Vec<Case> = vec![
        (
            "convert to a perspective PNG",
            vec![
                "convert",
                s(&court),
                s(&png),
                "--to",
                "perspective",
                "--width",
                "64",
                "--height",
                "32",
            ],
            vec![png.clone()],
            &["64x32 pixels", "perspective"],
        ),
        (
            "convert to a c6x1 cube",
            vec![
                "convert",
                s(&court),
                s(&cube),
                "--to",
                "cube",
                "--size",
                "16",
            ],
            vec![cube.clone()],
            &["16x16 faces", "c6x1", "96x16 pixels"],
        ),
        (
            "convert to six files",
            vec![
                "convert",
                s(&court),
                s(&six_base),
                "--to",
                "cube",
                "--size",
                "16",
                "--layout",
                "six",
            ],
            six("six"),
            &["6 cube faces of 16x16 pixels"],
        ),
        (
            "bake a scene",
            vec!["bake", s(&shot), s(&baked)],
            vec![baked.clone()],
            &["16x16 faces", "96x16 pixels", "frame 1"],
        ),
        (
            "prepare a cube",
            vec!["prepare", s(&court), s(&prep_base), "--size", "16"],
            six("prep"),
            &["6 faces of 16x16 pixels with 5 mip levels"],
        ),
        (
            "prepare a half-cube",
            vec![
                "prepare",
                s(&court),
                s(&half_base),
                "--size",
                "16",
                "--half",
            ],
            six("half")
                .into_iter()
                .filter(|p| !s(p).ends_with("_ny.exr"))
                .collect(),
            &["5 faces of 16x16 pixels"],
        ),
    ];
    for (what, args, files, needles) in cases {
        let (o, wall) = timed_run(&args);
        let said = check_wrote_line(what, &o, &files, wall);
        for n in needles {
            assert!(said.contains(n), "{what}: {said:?} does not say {n:?}");
        }
        // The same with --quiet: the same files, and not a word.
        for f in &files {
            std::fs::remove_file(f).unwrap();
        }
        let mut quiet = args.clone();
        quiet.push("--quiet");
        let o = worldproj(&quiet);
        assert!(o.status.success(), "{what} --quiet: {}", stderr(&o));
        assert_eq!(stderr(&o), "", "{what} --quiet printed");
        assert!(
            files.iter().all(|f| f.is_file()),
            "{what} --quiet wrote nothing"
        );
    }
}

#[test]
fn prepare_makes_its_output_folder() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("new").join("deeper").join("court.exr");
    let o = worldproj(&["prepare", s(&courtyard()), s(&base), "--size", "16"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let faces = files_under(dir.path());
    let want: Vec<String> = ["nx", "ny", "nz", "px", "py", "pz"]
        .iter()
        .map(|f| format!("new/deeper/court_{f}.exr"))
        .collect();
    assert_eq!(faces, want);
    // Each face is a 16^2 tiled, mip-mapped OpenEXR file (as its header says), which
    // `render` reads as a prepared world.
    for f in &faces {
        let meta = exr::meta::MetaData::read_from_file(dir.path().join(f), false).unwrap();
        let header = &meta.headers[0];
        assert_eq!(
            (header.layer_size.width(), header.layer_size.height()),
            (16, 16)
        );
        assert!(
            matches!(header.blocks, exr::meta::BlockDescription::Tiles(t)
                if t.level_mode == exr::meta::attribute::LevelMode::MipMap),
            "{f}"
        );
    }
    let prepared = worldproj::io::prepared::prepared_face(&base);
    assert!(prepared.is_some(), "not read back as a prepared world");
}

#[test]
fn bake_of_a_world_that_is_not_a_scene_is_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let sky_shot = dir.path().join("sky.ron");
    std::fs::write(&sky_shot, shot_text(dir.path(), &[])).unwrap();
    let file_shot = repo().join("shots/courtyard_pan.ron");
    let out = dir.path().join("baked.exr");
    for (shot, world) in [(&file_shot, "courtyard.exr"), (&sky_shot, "Sky(")] {
        let o = worldproj(&["bake", s(shot), s(&out)]);
        assert_fails("bake", &o, &[s(shot), world, "not a Scene"]);
        assert_eq!(
            o.status.code(),
            Some(2),
            "bad input exits 2: {}",
            stderr(&o)
        );
    }
    let o = worldproj(&[
        "bake",
        s(&small_scene_shot(dir.path())),
        s(&out),
        "--layout",
        "half-hcross",
    ]);
    assert_fails("bake --layout half-hcross", &o, &["half-cube", "full cube"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

/// The bytes a figure of prepare's messages (`3.79 GiB`, `144.0 MiB`) stands for.
fn figure_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no {key:?} in {text}"))
        + key.len();
    let mut words = text[at..].split_whitespace();
    let number: f64 = words.next().unwrap().parse().unwrap();
    let unit = match words.next().unwrap().trim_end_matches([',', ')']) {
        "GiB" => (1u64 << 30) as f64,
        "MiB" => (1u64 << 20) as f64,
        other => panic!("unit {other} in {text}"),
    };
    number * unit
}

/// Bytes the cube of face edge `n` and its mip levels take as RGB f32, at least: what
/// `prepare` must hold at once before it writes them.
fn cube_and_levels_bytes(n: f64) -> f64 {
    6.0 * n * n * 12.0 * 4.0 / 3.0
}

#[test]
fn prepare_refuses_a_cube_larger_than_the_memory_limit_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("folder").join("big.exr");
    let court = courtyard();
    let run = |size: &str, limit: &str| {
        let t0 = std::time::Instant::now();
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .args(["prepare", s(&court), s(&base), "--size", size])
            .env("WORLDPROJ_MEMORY_LIMIT", limit)
            .output()
            .unwrap();
        (o, t0.elapsed().as_secs_f64())
    };
    // Faces of 6000^2 and their levels are 3.22 GiB of RGB f32: over a 3 GiB limit.
    let (o, seconds) = run("6000", "3G");
    let err = assert_fails(
        "--size 6000 under 3G",
        &o,
        &[
            s(&base),
            "6000x6000",
            "too large",
            "3.00 GiB is available",
            "WORLDPROJ_MEMORY_LIMIT",
        ],
    );
    assert_eq!(o.status.code(), Some(2), "{err}");
    // Refused from the sizes, before the input is decoded (the unchecked run worked for
    // minutes before it aborted).
    assert!(seconds < 5.0, "refused after {seconds} s");
    let need = figure_after(&err, "needs about ");
    let floor = cube_and_levels_bytes(6000.0);
    assert!(
        need >= floor && need <= 1.5 * floor,
        "estimated {need} bytes; the cube and its levels alone are {floor}"
    );
    assert_only("refused", dir.path(), &[]);
    assert!(
        !base.parent().unwrap().exists(),
        "the output folder was made"
    );
    // A size that fits goes through under the same limit.
    let (o, _) = run("32", "3G");
    assert!(o.status.success(), "{}", stderr(&o));
    // A limit that is not a size is bad input too.
    let (o, _) = run("32", "lots");
    assert_fails(
        "a limit of lots",
        &o,
        &["WORLDPROJ_MEMORY_LIMIT", "\"lots\""],
    );
    assert_eq!(o.status.code(), Some(2));
}

/// `ulimit -v` (RLIMIT_AS) is a limit prepare reads too; under it the unchecked run aborted
/// (SIGABRT) when an allocation failed.
#[test]
fn prepare_refuses_under_an_address_space_limit_and_works_within_it() {
    let dir = tempfile::tempdir().unwrap();
    let court = courtyard();
    let run = |size: &str, name: &str| {
        let base = dir.path().join(name);
        let t0 = std::time::Instant::now();
        // 3 GiB of address space, in KiB as ulimit -v takes it.
        let o = std::process::Command::new("sh")
            .args(["-c", "ulimit -v 3145728 && exec \"$@\"", "sh"])
            .arg(env!("CARGO_BIN_EXE_worldproj"))
            .args(["prepare", s(&court), s(&base), "--size", size])
            .env_remove("WORLDPROJ_MEMORY_LIMIT")
            .output()
            .unwrap();
        (o, t0.elapsed().as_secs_f64())
    };
    let (o, seconds) = run("6000", "big.exr");
    let err = assert_fails(
        "--size 6000 under ulimit -v",
        &o,
        &["too large", "ulimit -v"],
    );
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(seconds < 5.0, "refused after {seconds} s");
    assert!(figure_after(&err, "and ") <= 3.0 * (1u64 << 30) as f64);
    let (o, _) = run("64", "small.exr");
    assert!(o.status.success(), "under ulimit -v: {}", stderr(&o));
}

/// The estimate against the peak memory the kernel saw (the child's maximum resident set,
/// from wait4), on a cube large enough for its texels to dominate.
#[cfg(target_os = "linux")]
#[test]
fn prepare_memory_estimate_is_near_its_measured_peak() {
    use std::io::Read as _;
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("mid.exr");
    // Reaped by wait4 below, which also gives its rusage (std's wait does not).
    #[allow(clippy::zombie_processes)]
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(["prepare", s(&courtyard()), s(&base), "--size", "1024"])
        .env_remove("WORLDPROJ_MEMORY_LIMIT")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    // SAFETY: plain system calls on structs they fill; the child is reaped here, not by std.
    let (status, rusage) = unsafe {
        let mut status = 0;
        let mut rusage: libc::rusage = std::mem::zeroed();
        let pid = libc::wait4(child.id() as libc::pid_t, &mut status, 0, &mut rusage);
        assert_eq!(pid, child.id() as libc::pid_t);
        (status, rusage)
    };
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "{err}"
    );
    let peak = rusage.ru_maxrss as f64 * 1024.0;
    let estimate = figure_after(&err, "memory estimated at ");
    eprintln!(
        "prepare --size 1024: estimated {:.1} MiB, peak resident {:.1} MiB",
        estimate / (1 << 20) as f64,
        peak / (1 << 20) as f64
    );
    assert!(
        estimate >= 0.9 * peak && estimate <= 1.5 * peak,
        "estimated {estimate} bytes, the peak was {peak}"
    );
}
