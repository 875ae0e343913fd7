//! The manual against the program: `docs/shots.md` names exactly the fields and choices the
//! shot and sequence parser accepts, `docs/commands.md` exactly the options each command's
//! `--help` lists, and every link in the docs resolves.
//!
//! Nothing here holds a list of fields or options: the parser's own words say what it
//! accepts (a shot with an unknown field is refused with "the fields here are ...", a bad
//! choice with "is not one of the choices: ..."), `worldproj COMMAND --help` says what a
//! command takes, and the docs say the rest. What the test knows is where each section of
//! the reference sits in a shot file (a probe per section, below), so that it can write a
//! field there.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(repo().join(rel)).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

/// The text between backticks, in order (`a` and `b` in "x `a` y `b`").
fn code_spans(s: &str) -> Vec<String> {
    s.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, t)| t.to_string())
        .collect()
}

/// The text with its fenced code blocks removed.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if !fenced {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// The contents of the fenced code blocks of `text`.
fn code_blocks(text: &str) -> String {
    let mut out = String::new();
    let mut fenced = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            continue;
        }
        if fenced {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

// ---------------------------------------------------------------------------------------
// docs/shots.md

/// A row of a reference table: `| field | type | default | what it does |`.
#[derive(Clone, Debug)]
struct Row {
    field: String,
    ty: String,
    default: String,
    what: String,
}

/// The reference's tables by section: the first code span of the heading above each table
/// whose header is `| field | type | default | what it does |`.
fn reference() -> BTreeMap<String, Vec<Row>> {
    let text = prose(&read("docs/shots.md"));
    let mut sections: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    let mut heading: Option<String> = None;
    let mut in_table: Option<String> = None;
    for line in text.lines() {
        if line.starts_with('#') {
            heading = Some(line.to_string());
            in_table = None;
            continue;
        }
        let cells: Vec<&str> = match line
            .trim()
            .strip_prefix('|')
            .and_then(|l| l.strip_suffix('|'))
        {
            Some(inner) => inner.split('|').map(str::trim).collect(),
            None => {
                in_table = None;
                continue;
            }
        };
        if cells == ["field", "type", "default", "what it does"] {
            let h = heading
                .as_deref()
                .expect("a reference table under a heading");
            let key = code_spans(h)
                .into_iter()
                .next()
                .unwrap_or_else(|| panic!("docs/shots.md: the heading {h:?} names no section"));
            assert!(
                !sections.contains_key(&key),
                "docs/shots.md: two tables for {key}"
            );
            sections.insert(key.clone(), vec![]);
            in_table = Some(key);
            continue;
        }
        let Some(key) = &in_table else { continue };
        if cells
            .iter()
            .all(|c| c.chars().all(|ch| ch == '-' || ch == ':'))
        {
            continue;
        }
        assert_eq!(
            cells.len(),
            4,
            "docs/shots.md, {key}: a row of 4 cells: {line}"
        );
        let field = code_spans(cells[0]);
        assert_eq!(
            field.len(),
            1,
            "docs/shots.md, {key}: the first cell names one field: {line}"
        );
        sections.get_mut(key).unwrap().push(Row {
            field: field[0].clone(),
            ty: cells[1].to_string(),
            default: cells[2].to_string(),
            what: cells[3].to_string(),
        });
    }
    sections
}

/// What the test knows of the shot format: where each section of the reference sits. Each
/// probe is a valid file with one `@` at the start of that section's group, where a field
/// (`name: value, `) is written.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Shot,
    Sequence,
}

struct Parts<'a> {
    top: &'a str,
    world: &'a str,
    camera: &'a str,
    lens: &'a str,
    key: &'a str,
    extra: &'a str,
}

const PARTS: Parts<'static> = Parts {
    top: "",
    world: "File(path: \"w.exr\")",
    camera: "",
    lens: "Perspective(fov: 60)",
    key: "",
    extra: "",
};

fn shot(p: Parts) -> String {
    format!(
        "Shot(\n    {top}name: \"t\",\n    world: {world},\n    camera: ({camera}lens: {lens}, \
         keys: [({key}frame: 1)]),\n    resolution: (16, 16),\n    frames: (1, 12),\n    \
         output: \"out/{{shot}}.{{frame:04}}.exr\",\n    {extra}\n)\n",
        top = p.top,
        world = p.world,
        camera = p.camera,
        lens = p.lens,
        key = p.key,
        extra = p.extra,
    )
}

/// An object of the shot (at the origin: `check` renders nothing), with `@` where the probe
/// wants it.
fn object(whole: &str, shape: &str, material: &str, key: &str) -> String {
    format!(
        "objects: [({whole}name: \"s\", shape: {shape}, material: {material}, \
         keys: [({key}frame: 1)])],"
    )
}

fn probes() -> BTreeMap<&'static str, (Kind, String)> {
    let sphere = "Sphere(radius: 1)";
    let env = "Env(diffuse: (0.5, 0.5, 0.5))";
    let with = |extra: &str| shot(Parts { extra, ..PARTS });
    let mut p = BTreeMap::new();
    let mut put = |key: &'static str, kind: Kind, text: String| {
        assert_eq!(text.matches('@').count(), 1, "{key}: one marker");
        p.insert(key, (kind, text));
    };
    put("Shot(...)", Kind::Shot, shot(Parts { top: "@", ..PARTS }));
    put(
        "camera",
        Kind::Shot,
        shot(Parts {
            camera: "@",
            ..PARTS
        }),
    );
    put(
        "camera.lens: Perspective(...)",
        Kind::Shot,
        shot(Parts {
            lens: "Perspective(@fov: 60)",
            ..PARTS
        }),
    );
    put(
        "camera.lens: Fisheye(...)",
        Kind::Shot,
        shot(Parts {
            lens: "Fisheye(@fov: 180)",
            ..PARTS
        }),
    );
    put(
        "camera.lens: Omnimax(...)",
        Kind::Shot,
        shot(Parts {
            lens: "Omnimax(@)",
            ..PARTS
        }),
    );
    put("camera.keys", Kind::Shot, shot(Parts { key: "@", ..PARTS }));
    put(
        "world: File(...)",
        Kind::Shot,
        shot(Parts {
            world: "File(@path: \"w.exr\")",
            ..PARTS
        }),
    );
    put(
        "world: Sky((...))",
        Kind::Shot,
        shot(Parts {
            world: "Sky((@))",
            extra: "bake_size: 16,",
            ..PARTS
        }),
    );
    put(
        "world: Scene(...)",
        Kind::Shot,
        shot(Parts {
            world: "Scene(@objects: [], sky: File(path: \"w.exr\"), centre: (0, 0, 0), size: 16)",
            ..PARTS
        }),
    );
    put(
        "preview",
        Kind::Shot,
        with("preview: (@output: \"p.{frame:04}.png\"),"),
    );
    put("shutter", Kind::Shot, with("shutter: (@),"));
    put("exr", Kind::Shot, with("exr: (@),"));
    put("diffuse", Kind::Shot, with("diffuse: (@every: 1),"));
    put("light_paths", Kind::Shot, with("light_paths: (@),"));
    put("objects", Kind::Shot, with(&object("@", sphere, env, "")));
    put(
        "objects.shape: Sphere(...)",
        Kind::Shot,
        with(&object("", "Sphere(@radius: 1)", env, "")),
    );
    put(
        "objects.shape: Mesh(...)",
        Kind::Shot,
        with(&object("", "Mesh(@path: \"m.glb\")", env, "")),
    );
    put(
        "objects.shape: Plane(...)",
        Kind::Shot,
        with(&object("", "Plane(@size: (1, 1))", env, "")),
    );
    put(
        "objects.material: Env(...)",
        Kind::Shot,
        with(&object("", sphere, "Env(@)", "")),
    );
    put(
        "objects.material: Chrome(...)",
        Kind::Shot,
        with(&object("", sphere, "Chrome(@)", "")),
    );
    put(
        "objects.material: Glass(...)",
        Kind::Shot,
        with(&object("", sphere, "Glass(@)", "")),
    );
    put(
        "objects.keys",
        Kind::Shot,
        with(&object("", sphere, env, "@")),
    );
    put(
        "lights: Point(...)",
        Kind::Shot,
        with("lights: [Point(@position: (0, 2, 0), intensity: 1)],"),
    );
    put(
        "lights: Directional(...)",
        Kind::Shot,
        with("lights: [Directional(@direction: (0, -1, 0), intensity: 1)],"),
    );
    put(
        "Sequence(...)",
        Kind::Sequence,
        "Sequence(@name: \"r\", output: \"out/r\", shots: [(path: \"shot.ron\")])\n".into(),
    );
    put(
        "shots",
        Kind::Sequence,
        "Sequence(name: \"r\", output: \"out/r\", shots: [(@path: \"shot.ron\")])\n".into(),
    );
    p
}

/// A folder the probes run in: the world (a small cube), a model and the sequence's shot.
struct Bench {
    dir: tempfile::TempDir,
    n: std::cell::Cell<usize>,
}

impl Bench {
    fn new() -> Bench {
        let dir = tempfile::tempdir().unwrap();
        let world = dir.path().join("w.exr");
        let o = Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .arg("convert")
            .arg(repo().join("assets/hdri/courtyard.exr"))
            .arg(&world)
            .args(["--to", "cube", "--size", "16", "--layout", "c6x1"])
            .args(["--filter", "bilinear", "--quiet"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::copy(
            repo().join("assets/models/suzanne.glb"),
            dir.path().join("m.glb"),
        )
        .unwrap();
        std::fs::write(dir.path().join("shot.ron"), shot(PARTS)).unwrap();
        Bench {
            dir,
            n: std::cell::Cell::new(0),
        }
    }

    /// `worldproj check` of `text`: whether it passed, and its standard error.
    fn check(&self, kind: Kind, text: &str) -> (bool, String) {
        self.n.set(self.n.get() + 1);
        let name = match kind {
            Kind::Shot => format!("probe{}.ron", self.n.get()),
            Kind::Sequence => format!("sequence{}.ron", self.n.get()),
        };
        let path = self.dir.path().join(&name);
        std::fs::write(&path, text).unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_worldproj"))
            .args(["check", &name])
            .current_dir(self.dir.path())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).into_owned();
        assert!(!err.contains("panicked"), "{name} panicked:\n{text}\n{err}");
        (o.status.success(), err)
    }

    /// The probe of `key` with `field` written at its marker.
    fn with_field(&self, key: &str, field: &str) -> (Kind, String) {
        let (kind, text) = &probes()[key];
        (*kind, text.replace('@', field))
    }
}

/// The names in backticks after `after` in `err`, up to the end of its line (`a`, `b` or `c`).
fn listed_after(err: &str, after: &str) -> Option<BTreeSet<String>> {
    let at = err.find(after)? + after.len();
    let line = err[at..].lines().next().unwrap_or("");
    Some(code_spans(line).into_iter().collect())
}

/// A choice as a file writes it (`r#half-cube`, `File(...)`) as the parser names it.
fn choice_name(written: &str) -> String {
    let name = written.split('(').next().unwrap().trim();
    name.strip_prefix("r#").unwrap_or(name).to_string()
}

/// The choices a type cell lists: the code spans after "one of".
fn choices(ty: &str) -> Option<Vec<String>> {
    let at = ty.find("one of ")?;
    Some(code_spans(&ty[at..]))
}

#[test]
fn every_section_of_the_reference_is_probed_and_every_probe_is_a_valid_file() {
    let documented: BTreeSet<String> = reference().keys().cloned().collect();
    let probed: BTreeSet<String> = probes().keys().map(|k| k.to_string()).collect();
    assert_eq!(
        documented, probed,
        "docs/shots.md's sections (the headings over its tables) against this test's probes"
    );
    let bench = Bench::new();
    for (key, (kind, text)) in probes() {
        let (ok, err) = bench.check(kind, &text.replace('@', ""));
        assert!(ok, "the probe of {key} does not check:\n{text}\n{err}");
    }
}

/// For each section, a field no section has: the parser's refusal lists the fields it
/// accepts there, which must be the fields the section's table names.
#[test]
fn the_reference_names_exactly_the_fields_the_parser_accepts() {
    let bench = Bench::new();
    let mut wrong = vec![];
    for (key, rows) in reference() {
        let (kind, text) = bench.with_field(&key, "zz_no_such_field: 1, ");
        let (ok, err) = bench.check(kind, &text);
        assert!(
            !ok,
            "{key}: a shot with an unknown field was accepted:\n{text}"
        );
        let accepted = listed_after(&err, "the fields here are ")
            .unwrap_or_else(|| panic!("{key}: the refusal lists no fields:\n{err}"));
        assert!(
            err.contains("unknown field `zz_no_such_field`"),
            "{key}: {err}"
        );
        let documented: BTreeSet<String> = rows.iter().map(|r| r.field.clone()).collect();
        if accepted != documented {
            wrong.push(format!(
                "{key}: the parser accepts {:?} that docs/shots.md does not name, and refuses {:?} that it names",
                accepted.difference(&documented).collect::<Vec<_>>(),
                documented.difference(&accepted).collect::<Vec<_>>()
            ));
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// Every field the reference names is accepted where it says: written with its default (a
/// default in backticks) or with the example its description gives (`` `field: value` ``),
/// the shot passes `check`; a required field (which the probe already holds) is at least
/// known there.
#[test]
fn every_field_the_reference_names_is_accepted_with_its_default_or_example() {
    let bench = Bench::new();
    let mut wrong = vec![];
    for (key, rows) in reference() {
        for row in &rows {
            let f = &row.field;
            if row.default.starts_with("required") {
                let (kind, text) = bench.with_field(&key, &format!("{f}: (), "));
                let (ok, err) = bench.check(kind, &text);
                if ok || err.contains(&format!("unknown field `{f}`")) || !err.contains(f.as_str())
                {
                    wrong.push(format!(
                        "{key}: required field {f} is not known there: {err}"
                    ));
                }
                continue;
            }
            let default = code_spans(&row.default);
            let mut values: Vec<String> = vec![];
            if default.len() == 1 && row.default == format!("`{}`", default[0]) {
                values.push(default[0].clone());
            }
            let example = format!("{f}: ");
            values.extend(
                code_spans(&row.what)
                    .into_iter()
                    .filter_map(|s| s.strip_prefix(&example).map(str::to_string)),
            );
            if values.is_empty() {
                wrong.push(format!(
                    "{key}: {f} has neither a default in backticks nor an example `{f}: ...`"
                ));
            }
            for v in values {
                let (kind, text) = bench.with_field(&key, &format!("{f}: {v}, "));
                let (ok, err) = bench.check(kind, &text);
                if !ok {
                    wrong.push(format!("{key}: `{f}: {v}` is refused: {err}"));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// Every field whose type is "one of" a list: a choice no field has is refused with the
/// choices the parser accepts, which must be the listed ones, and each listed choice that is
/// a plain name is taken as written (`r#half-cube`, not `half-cube`).
#[test]
fn every_list_of_choices_is_the_parsers() {
    let bench = Bench::new();
    let mut wrong = vec![];
    let mut lists = 0;
    for (key, rows) in reference() {
        for row in &rows {
            let Some(written) = choices(&row.ty) else {
                continue;
            };
            lists += 1;
            let f = &row.field;
            let in_list = row.ty.starts_with("a list");
            let value = |v: &str| {
                if in_list {
                    format!("{f}: [{v}], ")
                } else {
                    format!("{f}: {v}, ")
                }
            };
            let (kind, text) = bench.with_field(&key, &value("zz_no_such_choice"));
            let (ok, err) = bench.check(kind, &text);
            assert!(!ok, "{key}: {f}: an unknown choice was accepted:\n{text}");
            let accepted = listed_after(&err, "is not one of the choices: ")
                .unwrap_or_else(|| panic!("{key}: {f}: the refusal lists no choices:\n{err}"));
            let documented: BTreeSet<String> = written.iter().map(|w| choice_name(w)).collect();
            if accepted != documented {
                wrong.push(format!(
                    "{key}: {f}: the parser takes {accepted:?}, docs/shots.md lists {documented:?}"
                ));
            }
            for w in written.iter().filter(|w| !w.contains('(')) {
                let (kind, text) = bench.with_field(&key, &value(w));
                let (_, err) = bench.check(kind, &text);
                if err.contains("is not one of the choices")
                    || err.contains("not a name this field")
                {
                    wrong.push(format!("{key}: {f}: `{w}` as written is refused: {err}"));
                }
            }
        }
    }
    assert!(
        lists >= 10,
        "docs/shots.md lists only {lists} sets of choices"
    );
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

// ---------------------------------------------------------------------------------------
// docs/commands.md

fn help(path: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_worldproj"))
        .args(path)
        .arg("--help")
        .output()
        .unwrap();
    assert!(o.status.success(), "{path:?} --help failed");
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The subcommands a help text lists under "Commands:", without `help`.
fn subcommands(help: &str) -> Vec<String> {
    let Some(at) = help.find("\nCommands:\n") else {
        return vec![];
    };
    help[at + "\nCommands:\n".len()..]
        .lines()
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// The long options a help text lists, each with its possible values (empty when it has
/// none), `--help` and `--version` left out.
fn options(help: &str) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut current: Option<String> = None;
    let mut listing = false;
    for line in help.lines() {
        let t = line.trim_start();
        // An option's line: `--name <VALUE>  ...` or `-n, --name ...`.
        let long = if let Some(rest) = t.strip_prefix("--") {
            Some(rest)
        } else if t.starts_with('-') && !t.starts_with("- ") {
            t.split_once(", --").map(|(_, r)| r)
        } else {
            None
        };
        if let Some(rest) = long {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            listing = false;
            current = (name != "help" && name != "version").then(|| name.clone());
            if let Some(n) = &current {
                out.entry(n.clone()).or_default();
            }
            if let Some(v) = t.split("[possible values: ").nth(1) {
                let v = v.split(']').next().unwrap();
                if let Some(n) = &current {
                    out.get_mut(n)
                        .unwrap()
                        .extend(v.split(", ").map(str::to_string));
                }
            }
            continue;
        }
        let Some(n) = &current else { continue };
        if t.starts_with("Possible values:") {
            listing = true;
        } else if listing && t.starts_with("- ") {
            let v = t[2..].split(':').next().unwrap().trim();
            out.get_mut(n).unwrap().insert(v.to_string());
        } else if let Some(v) = t.split("[possible values: ").nth(1) {
            let v = v.split(']').next().unwrap();
            out.get_mut(n)
                .unwrap()
                .extend(v.split(", ").map(str::to_string));
        }
    }
    out
}

/// docs/commands.md's sections by command (`## `worldproj farm export``: "farm export").
fn documented_commands() -> BTreeMap<String, String> {
    let text = read("docs/commands.md");
    let mut out = BTreeMap::new();
    let mut current: Option<(String, String)> = None;
    for line in text.lines() {
        if line.starts_with("## ") {
            if let Some((k, v)) = current.take() {
                out.insert(k, v);
            }
            if let Some(cmd) = code_spans(line)
                .first()
                .and_then(|s| s.strip_prefix("worldproj "))
            {
                current = Some((cmd.to_string(), String::new()));
            }
            continue;
        }
        if let Some((_, v)) = &mut current {
            v.push_str(line);
            v.push('\n');
        }
    }
    if let Some((k, v)) = current {
        out.insert(k, v);
    }
    out
}

/// Each `--option` in `code` with the word after it, brackets trimmed (`--filter`,
/// `nearest|bilinear`).
fn written_options(code: &str) -> Vec<(String, String)> {
    let words: Vec<&str> = code.split_whitespace().collect();
    let mut out = vec![];
    for (i, w) in words.iter().enumerate() {
        let w = w.trim_start_matches('[').trim_end_matches(']');
        if let Some(name) = w.strip_prefix("--") {
            if name.is_empty() || !name.chars().next().unwrap().is_ascii_lowercase() {
                continue;
            }
            let next = words
                .get(i + 1)
                .map(|n| n.trim_start_matches('[').trim_end_matches(']'))
                .unwrap_or("");
            out.push((name.to_string(), next.to_string()));
        }
    }
    out
}

#[test]
fn commands_md_gives_every_option_and_choice_each_command_takes() {
    let top = help(&[]);
    let global: BTreeSet<String> = options(&top).into_keys().collect();
    assert!(
        global.contains("threads") && global.contains("quiet"),
        "{top}"
    );
    let mut commands: Vec<Vec<String>> = vec![];
    for c in subcommands(&top) {
        let inner = subcommands(&help(&[&c]));
        if inner.is_empty() {
            commands.push(vec![c]);
        } else {
            commands.extend(inner.into_iter().map(|i| vec![c.clone(), i]));
        }
    }
    assert!(commands.len() >= 10, "worldproj --help lists {commands:?}");
    let docs = documented_commands();
    let names: BTreeSet<String> = commands.iter().map(|c| c.join(" ")).collect();
    let documented: BTreeSet<String> = docs.keys().cloned().collect();
    assert_eq!(
        names, documented,
        "the commands `worldproj --help` lists against docs/commands.md's sections"
    );
    let whole = code_blocks(&read("docs/commands.md"));
    for g in &global {
        assert!(
            whole.contains(&format!("--{g}")),
            "docs/commands.md does not show the option every command takes, --{g}"
        );
    }
    let mut wrong = vec![];
    for c in &commands {
        let name = c.join(" ");
        let path: Vec<&str> = c.iter().map(String::as_str).collect();
        let taken = options(&help(&path));
        let code = code_blocks(&docs[&name]);
        let written = written_options(&code);
        let shown: BTreeSet<String> = written
            .iter()
            .map(|(o, _)| o.clone())
            .filter(|o| !global.contains(o))
            .collect();
        let takes: BTreeSet<String> = taken
            .keys()
            .filter(|o| !global.contains(*o))
            .cloned()
            .collect();
        if shown != takes {
            wrong.push(format!(
                "worldproj {name}: --help has {:?} that docs/commands.md does not show, and it shows {:?} that --help does not have",
                takes.difference(&shown).collect::<Vec<_>>(),
                shown.difference(&takes).collect::<Vec<_>>()
            ));
        }
        for (o, values) in taken.iter().filter(|(_, v)| !v.is_empty()) {
            let mut listed = false;
            for (_, next) in written.iter().filter(|(w, _)| w == o) {
                if next.contains('|') {
                    listed = true;
                    let doc: BTreeSet<String> = next.split('|').map(str::to_string).collect();
                    if &doc != values {
                        wrong.push(format!(
                            "worldproj {name} --{o}: docs/commands.md lists {doc:?}, --help {values:?}"
                        ));
                    }
                } else if next
                    .chars()
                    .all(|ch| ch.is_ascii_lowercase() || ch.is_ascii_digit() || ch == '-')
                    && !next.is_empty()
                    && !next.starts_with("--")
                    && !values.contains(next)
                {
                    wrong.push(format!(
                        "worldproj {name} --{o} {next}: not one of {values:?}"
                    ));
                }
            }
            if !listed {
                wrong.push(format!(
                    "worldproj {name} --{o}: docs/commands.md does not list its choices {values:?} (write --{o} a|b|...)"
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

// ---------------------------------------------------------------------------------------
// Links

/// GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens.
fn slug(heading: &str) -> String {
    heading
        .trim_start_matches('#')
        .trim()
        .to_lowercase()
        .chars()
        .filter(|c| c.is_alphanumeric() || matches!(c, ' ' | '-' | '_'))
        .map(|c| if c == ' ' { '-' } else { c })
        .collect()
}

/// The anchors of a Markdown file's headings (a repeated one gets `-1`, `-2`, ...).
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for line in prose(text).lines().filter(|l| l.starts_with('#')) {
        let s = slug(line);
        let n = seen.entry(s.clone()).or_default();
        out.insert(if *n == 0 {
            s.clone()
        } else {
            format!("{s}-{n}")
        });
        *n += 1;
    }
    out
}

/// The targets of a Markdown text's links and images, outside code.
fn links(text: &str) -> Vec<String> {
    let mut out = vec![];
    for line in prose(text).lines() {
        // Code spans out (a link's text may be one).
        let plain: String = line
            .split('`')
            .enumerate()
            .filter(|(i, _)| i % 2 == 0)
            .map(|(_, t)| t)
            .collect::<Vec<_>>()
            .join("");
        let mut rest = plain.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let end = after.find(')').unwrap_or(after.len());
            out.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    out
}

fn pages() -> Vec<PathBuf> {
    let mut files = vec![repo().join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(repo().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// `target` (a link in the file at `from`) as a path, and its anchor.
fn resolve(from: &Path, target: &str) -> (PathBuf, Option<String>) {
    let (path, anchor) = match target.split_once('#') {
        Some((p, a)) => (p, Some(a.to_string())),
        None => (target, None),
    };
    let file = if path.is_empty() {
        from.to_path_buf()
    } else {
        from.parent().unwrap().join(path)
    };
    (file, anchor)
}

#[test]
fn every_link_in_the_readme_and_the_docs_resolves() {
    let mut wrong = vec![];
    let mut count = 0;
    for page in pages() {
        let text = std::fs::read_to_string(&page).unwrap();
        for target in links(&text) {
            if target.starts_with("http://") || target.starts_with("https://") {
                continue;
            }
            count += 1;
            let (file, anchor) = resolve(&page, &target);
            let name = page.strip_prefix(repo()).unwrap().display().to_string();
            if !file.exists() {
                wrong.push(format!("{name}: {target}: no such file"));
                continue;
            }
            if let Some(a) = anchor {
                let t = std::fs::read_to_string(&file).unwrap_or_default();
                if !anchors(&t).contains(&a) {
                    wrong.push(format!("{name}: {target}: no heading with that anchor"));
                }
            }
        }
    }
    assert!(count >= 50, "only {count} links found");
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

/// The figures are linked from report/, not copied: every committed report file is linked
/// from docs/methods.md.
#[test]
fn methods_md_links_every_report_file() {
    let methods = repo().join("docs/methods.md");
    let text = std::fs::read_to_string(&methods).unwrap();
    let linked: BTreeSet<PathBuf> = links(&text)
        .iter()
        .map(|t| resolve(&methods, t).0)
        .filter_map(|p| p.canonicalize().ok())
        .collect();
    let mut missing = vec![];
    for e in std::fs::read_dir(repo().join("report")).unwrap() {
        let p = e.unwrap().path().canonicalize().unwrap();
        if !linked.contains(&p) {
            missing.push(p.display().to_string());
        }
    }
    assert!(missing.is_empty(), "docs/methods.md links no {missing:?}");
}

/// README is the front door: what it is, the two commands, a tour, links; the manual is
/// docs/.
#[test]
fn readme_stays_a_front_door() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(
        lines <= 250,
        "README.md has {lines} lines (the manual lives in docs/)"
    );
    for must in [
        "cargo run --release -- render shots/courtyard_objects.ron",
        "cargo test --release --all-targets",
        "docs/guide.md",
        "docs/shots.md",
        "docs/commands.md",
    ] {
        assert!(readme.contains(must), "README.md does not show {must}");
    }
}

/// docs/SUMMARY.md (mdBook's table of contents) lists every page of docs/.
#[test]
fn summary_lists_every_page_of_the_docs() {
    let summary = repo().join("docs/SUMMARY.md");
    let text = std::fs::read_to_string(&summary).unwrap();
    let listed: BTreeSet<PathBuf> = links(&text)
        .iter()
        .map(|t| resolve(&summary, t).0)
        .collect();
    for page in pages()
        .into_iter()
        .filter(|p| p.starts_with(repo().join("docs")))
    {
        if page != summary {
            assert!(
                listed.contains(&page),
                "docs/SUMMARY.md does not list {}",
                page.display()
            );
        }
    }
}
