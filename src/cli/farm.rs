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

use std::fmt::Write as _;
use std::path::{Component, Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::{Args, Subcommand};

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
    /// The job template to write (YAML).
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

/// One shot of the job: its file, name and frames (a range expression, which OpenJD's
/// integer ranges read alike: `1-12,14`).
struct JobShot {
    path: PathBuf,
    name: String,
    frames: String,
    /// Its world is rendered from models at key frames (a stage shared by its chunks).
    keyed: bool,
}

fn export(a: ExportArgs) -> Result<()> {
    // Bad options are bad input (exit 2), refused before anything is read.
    if a.chunk == 0 {
        return Err(Error::invalid("--chunk 0: a task needs at least 1 frame").into());
    }
    let (name, shots) = if is_sequence_file(&a.input) {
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
        (seq.name, shots)
    } else {
        let shot = Shot::load(&a.input)?;
        let frames: Vec<i64> = (shot.first..=shot.last).collect();
        let one = JobShot {
            path: shot.path.clone(),
            name: shot.name.clone(),
            frames: format_frames(&frames),
            keyed: keyed(&shot),
        };
        (shot.name, vec![one])
    };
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
    let scene_default = relative(&scene_dir, &out_dir);
    let mut y = String::new();
    writeln!(y, "specificationVersion: 'jobtemplate-2023-09'")?;
    writeln!(y, "extensions:\n  - TASK_CHUNKING")?;
    writeln!(y, "name: {}", quote(&name))?;
    writeln!(
        y,
        "description: {}",
        quote(&format!(
            "worldproj {}: {} shot(s), chunks of {} frames. Written by `worldproj farm export`.",
            env!("CARGO_PKG_VERSION"),
            shots.len(),
            a.chunk
        ))
    )?;
    writeln!(y, "parameterDefinitions:")?;
    writeln!(y, "  - name: Worldproj")?;
    writeln!(y, "    type: STRING")?;
    writeln!(
        y,
        "    description: The worldproj executable on the host (a path, or a name on PATH)."
    )?;
    writeln!(y, "    default: worldproj")?;
    writeln!(y, "  - name: SceneDir")?;
    writeln!(y, "    type: PATH")?;
    writeln!(y, "    objectType: DIRECTORY")?;
    writeln!(y, "    dataFlow: IN")?;
    writeln!(
        y,
        "    description: The folder the shot files are read from (their assets relative to them)."
    )?;
    // OpenJD joins a relative default to the template's folder and refuses one that walks
    // up from it: a template beside or above the shots has a default, others ask for it.
    if scene_default
        .components()
        .all(|c| matches!(c, Component::Normal(_) | Component::CurDir))
    {
        writeln!(y, "    default: {}", quote(&path_text(&scene_default)))?;
    }
    writeln!(y, "  - name: OutputRoot")?;
    writeln!(y, "    type: PATH")?;
    writeln!(y, "    objectType: DIRECTORY")?;
    writeln!(y, "    dataFlow: OUT")?;
    writeln!(
        y,
        "    description: Each shot's frames go to OutputRoot/SHOT."
    )?;
    writeln!(y, "    default: {}", quote(&format!("out/{name}")))?;
    writeln!(y, "steps:")?;
    for (s, file) in shots.iter().zip(&files) {
        let shot_arg = format!(
            "{{{{Param.SceneDir}}}}/{}",
            path_text(&relative(file, &scene_dir))
        );
        let out_arg = format!("{{{{Param.OutputRoot}}}}/{}", s.name);
        if s.keyed {
            writeln!(y, "  - name: {}", quote(&format!("{} worlds", s.name)))?;
            writeln!(
                y,
                "    description: The shot's worlds rendered from models at its key frames, into the cache its frame chunks read."
            )?;
            action(
                &mut y,
                &[
                    "render",
                    &shot_arg,
                    "--frames",
                    &s.frames,
                    "--out",
                    &out_arg,
                    "--keys-only",
                    "--openjd",
                ],
            )?;
        }
        writeln!(y, "  - name: {}", quote(&s.name))?;
        if s.keyed {
            writeln!(y, "    dependencies:")?;
            writeln!(
                y,
                "      - dependsOn: {}",
                quote(&format!("{} worlds", s.name))
            )?;
        }
        writeln!(y, "    parameterSpace:")?;
        writeln!(y, "      taskParameterDefinitions:")?;
        writeln!(y, "        - name: Frames")?;
        writeln!(y, "          type: CHUNK[INT]")?;
        writeln!(y, "          range: {}", quote(&s.frames))?;
        writeln!(y, "          chunks:")?;
        writeln!(y, "            defaultTaskCount: {}", a.chunk)?;
        writeln!(y, "            rangeConstraint: CONTIGUOUS")?;
        action(
            &mut y,
            &[
                "render",
                &shot_arg,
                "--frames",
                "{{Task.Param.Frames}}",
                "--out",
                &out_arg,
                "--skip-existing",
                "--openjd",
            ],
        )?;
    }
    write_text(&a.out, &y)?;
    if !super::quiet() {
        eprintln!(
            "wrote {}: {} step(s) for {} shot(s), chunks of {} frames",
            a.out.display(),
            shots.len() + shots.iter().filter(|s| s.keyed).count(),
            shots.len(),
            a.chunk
        );
    }
    Ok(())
}

/// A step's script: `{{Param.Worldproj}} ARGS`, told to stop (SIGTERM) on cancelation and
/// given 30 s before it is killed.
fn action(y: &mut String, args: &[&str]) -> Result<()> {
    writeln!(y, "    script:")?;
    writeln!(y, "      actions:")?;
    writeln!(y, "        onRun:")?;
    writeln!(y, "          command: {}", quote("{{Param.Worldproj}}"))?;
    let args: Vec<String> = args.iter().map(|a| quote(a)).collect();
    writeln!(y, "          args: [{}]", args.join(", "))?;
    writeln!(y, "          cancelation:")?;
    writeln!(y, "            mode: NOTIFY_THEN_TERMINATE")?;
    writeln!(y, "            notifyPeriodInSeconds: 30")?;
    Ok(())
}

/// Whether `shot`'s world is rendered from models at key frames.
fn keyed(shot: &Shot) -> bool {
    matches!(&shot.world, WorldSpec::Scene(s) if s.changes(shot))
}

/// A YAML double-quoted string.
fn quote(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// A path with forward slashes.
fn path_text(p: &Path) -> String {
    let s = p.to_string_lossy().replace('\\', "/");
    if s.is_empty() {
        ".".into()
    } else {
        s
    }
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
