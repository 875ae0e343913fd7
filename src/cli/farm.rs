//! `worldproj farm export`: a shot or a sequence as an Open Job Description job template
//! (`jobtemplate-2023-09`), which `openjd run` runs on a workstation and a farm that runs
//! OpenJD (AWS Deadline Cloud, for one) runs on its hosts.
//!
//! One step per shot; a shot whose world is rendered from models at key frames gets a step
//! before it that makes those worlds into the cache (`render --keys-only`), so the frame
//! chunks read them instead of each making its own. Frames are a `CHUNK[INT]` task
//! parameter (the `TASK_CHUNKING` extension), contiguous chunks of `--chunk` frames. Job
//! parameters name the worldproj executable, the folder the shot files are read from and the
//! output root, so one template serves every host. Each task runs
//! `worldproj render SHOT --frames CHUNK --out ROOT/SHOT --skip-existing --openjd`: a retry
//! or a second host on the same chunk finds the frames already written, and the farm's
//! monitor reads `openjd_progress` and `openjd_status` lines.
//!
//! The template is built as typed structs ([`JobTemplate`]) and written through serde_json:
//! as JSON (`--out JOB.json`) or, that same JSON re-written in block style, as YAML
//! (`.yaml`, `.yml`; [`yaml`]), so no user string is ever pasted into the document's syntax.
//! OpenJD itself reads the job's name, the command and its arguments as *format strings*, in
//! which `{{ ... }}` is an expression and which have no escape for `{{`; so every user string
//! that lands there (the shot and sequence names, the shot files' paths) is checked first
//! ([`safe_text`]), and one with `{`, `}` or a control character is refused, as are names
//! over OpenJD's length limits, names that would make two steps alike and names that are not
//! a folder of their own (`.`, `..`): a refusal at export (exit 2) rather than a template
//! that `openjd check` refuses or that sends frames elsewhere. Quotes, backslashes, spaces
//! and any other letters are written as they are.

mod yaml;

use std::path::{Component, Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};
use serde::Serialize;

use worldproj::error::Error;
use worldproj::io::atomic::write_text;
use worldproj::io::sequence::{is_sequence_file, Sequence};
use worldproj::io::shot::{Shot, WorldSpec};
use worldproj::pipeline::frames::format_frames;

#[derive(Subcommand)]
pub enum FarmCommand {
    /// Write an OpenJD job template for a shot or a sequence.
    Export(ExportArgs),
}

#[derive(Args)]
pub struct ExportArgs {
    /// A shot file or a sequence file (RON).
    input: PathBuf,
    /// The job template to write: JSON for `.json`, YAML for `.yaml` or `.yml`.
    #[arg(long)]
    out: PathBuf,
    /// Frames per task.
    #[arg(long, default_value_t = 10)]
    chunk: usize,
}

pub fn run(c: FarmCommand) -> Result<()> {
    match c {
        FarmCommand::Export(a) => export(a),
    }
}

/// The longest job name and step name OpenJD allows (Template Schemas 2023-09, without the
/// `FEATURE_BUNDLE_1` extension, which raises them but which not every farm supports).
const MAX_JOB_NAME: usize = 128;
const MAX_STEP_NAME: usize = 64;

/// What a shot's worlds stage is called: its name and this.
const WORLDS_SUFFIX: &str = " worlds";

/// One shot of the job: its file, name and frames (a range expression, which OpenJD's
/// integer ranges read alike: `1-12,14`).
struct JobShot {
    path: PathBuf,
    name: String,
    frames: String,
    /// Its world is rendered from models at key frames (a stage shared by its chunks).
    keyed: bool,
}

/// The template's two forms, told by the output's extension as openjd-cli tells them.
#[derive(Clone, Copy)]
enum Format {
    Json,
    Yaml,
}

impl Format {
    fn of(out: &Path) -> Result<Format> {
        let ext = out.extension().map(|e| e.to_string_lossy().to_lowercase());
        match ext.as_deref() {
            Some("json") => Ok(Format::Json),
            Some("yaml" | "yml") => Ok(Format::Yaml),
            other => Err(Error::invalid(format!(
                "--out {}: {}; a job template is written as JSON (.json) or YAML (.yaml, .yml), \
                 chosen by the extension",
                out.display(),
                match other {
                    Some(e) => format!("the extension .{e} names neither format"),
                    None => "the file has no extension".into(),
                }
            ))
            .into()),
        }
    }
}

fn export(a: ExportArgs) -> Result<()> {
    // Bad options are bad input (exit 2), refused before anything is read.
    if a.chunk == 0 {
        return Err(Error::invalid("--chunk 0: a task needs at least 1 frame").into());
    }
    let format = Format::of(&a.out)?;
    let (job_file, job_what, name, shots) = if is_sequence_file(&a.input) {
        let seq = Sequence::load(&a.input)?;
        let shots = seq
            .shots
            .iter()
            .map(|s| JobShot {
                path: s.shot.path.clone(),
                name: s.shot.name.clone(),
                frames: format_frames(&s.frames),
                keyed: keyed(&s.shot),
            })
            .collect();
        (seq.path, "sequence name", seq.name, shots)
    } else {
        let shot = Shot::load(&a.input)?;
        let frames: Vec<i64> = (shot.first..=shot.last).collect();
        let one = JobShot {
            path: shot.path.clone(),
            name: shot.name.clone(),
            frames: format_frames(&frames),
            keyed: keyed(&shot),
        };
        (shot.path, "shot name", shot.name, vec![one])
    };
    check_names(&job_file, job_what, &name, &shots)?;
    // Paths in the template: the shot files relative to a folder holding them all (a job
    // parameter), that folder relative to the template (OpenJD joins a relative default to
    // the template's folder).
    let abs = |p: &Path| -> Result<PathBuf> {
        std::fs::canonicalize(p).with_context(|| format!("{}", p.display()))
    };
    let files: Vec<PathBuf> = shots.iter().map(|s| abs(&s.path)).collect::<Result<_>>()?;
    let scene_dir = common_folder(&files);
    // A missing folder for the template is not bad input but a file that cannot be written
    // (exit 1), as for any other output: make it, and the same export succeeds.
    let out_dir = match a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) if !d.is_dir() => bail!(
            "--out {}: the folder {} does not exist",
            a.out.display(),
            d.display()
        ),
        Some(d) => abs(d)?,
        None => std::env::current_dir()?,
    };
    // Parameter defaults are plain strings to OpenJD (not format strings): the folder's path
    // needs only to be text.
    let scene_default = relative(&scene_dir, &out_dir);
    let scene_default = scene_default
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
        .then(|| path_text(&scene_default).ok_or_else(|| not_text(&scene_dir)))
        .transpose()?;
    let mut shot_args = vec![];
    for (s, file) in shots.iter().zip(&files) {
        let rel = relative(file, &scene_dir);
        let text = path_text(&rel).ok_or_else(|| not_text(&s.path))?;
        safe_text(&s.path, "its path relative to SceneDir", &text)?;
        shot_args.push(format!("{{{{Param.SceneDir}}}}/{text}"));
    }
    let template = JobTemplate::new(&name, &shots, &shot_args, scene_default, a.chunk);
    let json = serde_json::to_string_pretty(&template)?;
    let text = match format {
        Format::Json => json + "\n",
        Format::Yaml => yaml::from_json(&json)?,
    };
    write_text(&a.out, &text)?;
    if !super::quiet() {
        eprintln!(
            "wrote {}: {} step(s) for {} shot(s), chunks of {} frames",
            a.out.display(),
            template.steps.len(),
            shots.len(),
            a.chunk
        );
    }
    Ok(())
}

/// Refuses a job whose names OpenJD would not take as written: the job's (`what`: the
/// sequence's or the shot's name, read from `file`) and each step's (a shot's name, and its
/// worlds stage's), which must also be distinct.
fn check_names(file: &Path, what: &str, job: &str, shots: &[JobShot]) -> Result<()> {
    safe_text(file, what, job)?;
    let long = job.chars().count();
    if long > MAX_JOB_NAME {
        return Err(Error::invalid(format!(
            "{}: {what} {job:?} is {long} characters; OpenJD allows at most {MAX_JOB_NAME} \
             in a job name",
            file.display()
        ))
        .into());
    }
    let mut steps: Vec<(String, &Path)> = vec![];
    for s in shots {
        safe_text(&s.path, "shot name", &s.name)?;
        let mut names = vec![s.name.clone()];
        if s.keyed {
            names.push(format!("{}{WORLDS_SUFFIX}", s.name));
        }
        for step in names {
            let long = step.chars().count();
            if long > MAX_STEP_NAME {
                let stage = if step == s.name {
                    String::new()
                } else {
                    format!(" (its worlds stage, step {step:?})")
                };
                return Err(Error::invalid(format!(
                    "{}: shot name {:?}{stage} makes a step name of {long} characters; OpenJD \
                     allows at most {MAX_STEP_NAME} in a step name",
                    s.path.display(),
                    s.name,
                ))
                .into());
            }
            if let Some((_, other)) = steps.iter().find(|(n, _)| *n == step) {
                return Err(Error::invalid(format!(
                    "{}: the step name {step:?} is taken by both this shot and {}; OpenJD's \
                     step names must differ (a keyed shot's worlds stage is `NAME{WORLDS_SUFFIX}`)",
                    s.path.display(),
                    other.display()
                ))
                .into());
            }
            steps.push((step, &s.path));
        }
    }
    Ok(())
}

/// Refuses `text` (`what`, read from `file`) if OpenJD would not read it as written in a
/// format string: `{` and `}` (`{{ ... }}` is an expression, and there is no escape for it)
/// and control characters (which OpenJD refuses in names and commands).
fn safe_text(file: &Path, what: &str, text: &str) -> Result<()> {
    let Some(c) = text
        .chars()
        .find(|&c| c == '{' || c == '}' || c.is_control())
    else {
        return Ok(());
    };
    let why = if c.is_control() {
        format!("a control character ({c:?}), which OpenJD refuses in names and arguments")
    } else {
        format!(
            "'{c}': OpenJD reads {{{{...}}}} in a job's name and arguments as an expression and \
             has no escape for it, so shot and sequence names and shot paths in a farm job may \
             not hold {{ or }}"
        )
    };
    Err(Error::invalid(format!(
        "{}: {what} {text:?} contains {why}",
        file.display()
    ))
    .into())
}

/// The error for a path that is not Unicode text (a template is).
fn not_text(path: &Path) -> anyhow::Error {
    Error::invalid(format!(
        "{}: the path is not valid Unicode, which a job template cannot hold",
        path.display()
    ))
    .into()
}

/// The job template (`jobtemplate-2023-09`), field for field as OpenJD names them and in the
/// order its documents write them; serde_json writes it, and [`yaml`] re-writes that as YAML.
#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct JobTemplate {
    specification_version: &'static str,
    extensions: Vec<&'static str>,
    /// A format string.
    name: String,
    description: String,
    parameter_definitions: Vec<ParameterDefinition>,
    steps: Vec<Step>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterDefinition {
    name: &'static str,
    #[serde(rename = "type")]
    kind: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    object_type: Option<&'static str>,
    #[serde(skip_serializing_if = "Option::is_none")]
    data_flow: Option<&'static str>,
    description: &'static str,
    #[serde(skip_serializing_if = "Option::is_none")]
    default: Option<String>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Step {
    name: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    description: Option<&'static str>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    dependencies: Vec<Dependency>,
    #[serde(skip_serializing_if = "Option::is_none")]
    parameter_space: Option<ParameterSpace>,
    script: Script,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Dependency {
    depends_on: String,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct ParameterSpace {
    task_parameter_definitions: Vec<TaskParameter>,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct TaskParameter {
    name: &'static str,
    #[serde(rename = "type")]
    kind: &'static str,
    range: String,
    chunks: Chunks,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Chunks {
    default_task_count: usize,
    range_constraint: &'static str,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Script {
    actions: Actions,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Actions {
    on_run: Action,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Action {
    /// Format strings, as are the args.
    command: &'static str,
    args: Vec<String>,
    cancelation: Cancelation,
}

#[derive(Serialize)]
#[serde(rename_all = "camelCase")]
struct Cancelation {
    mode: &'static str,
    notify_period_in_seconds: u32,
}

impl JobTemplate {
    /// The job `name` of `shots` (their names checked by [`check_names`]), each read as
    /// `shot_args` (format strings, checked), chunks of `chunk` frames; `scene_default` the
    /// SceneDir default when the template lies at or above the shots.
    fn new(
        name: &str,
        shots: &[JobShot],
        shot_args: &[String],
        scene_default: Option<String>,
        chunk: usize,
    ) -> JobTemplate {
        let parameters = vec![
            ParameterDefinition {
                name: "Worldproj",
                kind: "STRING",
                object_type: None,
                data_flow: None,
                description: "The worldproj executable on the host (a path, or a name on PATH).",
                default: Some("worldproj".into()),
            },
            ParameterDefinition {
                name: "SceneDir",
                kind: "PATH",
                object_type: Some("DIRECTORY"),
                data_flow: Some("IN"),
                description:
                    "The folder the shot files are read from (their assets relative to them).",
                // OpenJD joins a relative default to the template's folder and refuses one
                // that walks up from it: a template beside or above the shots has a default,
                // others ask for it.
                default: scene_default,
            },
            ParameterDefinition {
                name: "OutputRoot",
                kind: "PATH",
                object_type: Some("DIRECTORY"),
                data_flow: Some("OUT"),
                description: "Each shot's frames go to OutputRoot/SHOT.",
                default: Some(format!("out/{name}")),
            },
        ];
        let mut steps = vec![];
        for (s, shot_arg) in shots.iter().zip(shot_args) {
            let out_arg = format!("{{{{Param.OutputRoot}}}}/{}", s.name);
            let worlds = format!("{}{WORLDS_SUFFIX}", s.name);
            if s.keyed {
                steps.push(Step {
                    name: worlds.clone(),
                    description: Some(
                        "The shot's worlds rendered from models at its key frames, into the \
                         cache its frame chunks read.",
                    ),
                    dependencies: vec![],
                    parameter_space: None,
                    script: script(&[
                        "render",
                        shot_arg,
                        "--frames",
                        &s.frames,
                        "--out",
                        &out_arg,
                        "--keys-only",
                        "--openjd",
                    ]),
                });
            }
            steps.push(Step {
                name: s.name.clone(),
                description: None,
                dependencies: if s.keyed {
                    vec![Dependency { depends_on: worlds }]
                } else {
                    vec![]
                },
                parameter_space: Some(ParameterSpace {
                    task_parameter_definitions: vec![TaskParameter {
                        name: "Frames",
                        kind: "CHUNK[INT]",
                        range: s.frames.clone(),
                        chunks: Chunks {
                            default_task_count: chunk,
                            range_constraint: "CONTIGUOUS",
                        },
                    }],
                }),
                script: script(&[
                    "render",
                    shot_arg,
                    "--frames",
                    "{{Task.Param.Frames}}",
                    "--out",
                    &out_arg,
                    "--skip-existing",
                    "--openjd",
                ]),
            });
        }
        JobTemplate {
            specification_version: "jobtemplate-2023-09",
            extensions: vec!["TASK_CHUNKING"],
            name: name.to_string(),
            description: format!(
                "worldproj {}: {} shot(s), chunks of {} frames. Written by `worldproj farm \
                 export`.",
                env!("CARGO_PKG_VERSION"),
                shots.len(),
                chunk
            ),
            parameter_definitions: parameters,
            steps,
        }
    }
}

/// A step's script: `{{Param.Worldproj}} ARGS`, told to stop (SIGTERM) on cancelation and
/// given 30 s before it is killed.
fn script(args: &[&str]) -> Script {
    Script {
        actions: Actions {
            on_run: Action {
                command: "{{Param.Worldproj}}",
                args: args.iter().map(|a| a.to_string()).collect(),
                cancelation: Cancelation {
                    mode: "NOTIFY_THEN_TERMINATE",
                    notify_period_in_seconds: 30,
                },
            },
        },
    }
}

/// Whether `shot`'s world is rendered from models at key frames.
fn keyed(shot: &Shot) -> bool {
    matches!(&shot.world, WorldSpec::Scene(s) if s.changes(shot))
}

/// A relative path as the template writes it: its parts joined by `/` (a backslash in a
/// Unix file name stays a character of it), `.` when empty; `None` when it is not Unicode.
fn path_text(p: &Path) -> Option<String> {
    let parts: Option<Vec<&str>> = p.components().map(|c| c.as_os_str().to_str()).collect();
    let s = parts?.join("/");
    Some(if s.is_empty() { ".".into() } else { s })
}

/// The deepest folder holding every one of `files` (absolute paths).
fn common_folder(files: &[PathBuf]) -> PathBuf {
    let mut common: PathBuf = files[0].parent().unwrap_or(Path::new("/")).to_path_buf();
    for f in &files[1..] {
        while !f.starts_with(&common) {
            if !common.pop() {
                break;
            }
        }
    }
    common
}

/// `target` relative to the folder `base` (both absolute), with `..` where needed.
fn relative(target: &Path, base: &Path) -> PathBuf {
    let t: Vec<Component> = target.components().collect();
    let b: Vec<Component> = base.components().collect();
    let same = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in same..b.len() {
        out.push("..");
    }
    for c in &t[same..] {
        out.push(c.as_os_str());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths_and_their_common_folder() {
        assert_eq!(
            relative(Path::new("/a/b/c/x.ron"), Path::new("/a/d")),
            PathBuf::from("../b/c/x.ron")
        );
        assert_eq!(
            common_folder(&[PathBuf::from("/a/b/x.ron"), PathBuf::from("/a/c/y.ron")]),
            PathBuf::from("/a")
        );
    }
}
