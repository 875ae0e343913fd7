//! Sequence files: a named list of shots (a reel, a dome show of several scenes) rendered
//! together.
//!
//! ```ron
//! Sequence(
//!     name: "reel",
//!     output: "out/reel",                   // each shot's frames go to OUTPUT/<shot name>/
//!     shots: [
//!         (path: "plate1_flyby.ron"),       // relative to this file
//!         (path: "glass.ron", frames: "1-12"),
//!     ],
//! )
//! ```
//!
//! Every shot is loaded and validated, and its frame range checked, when the sequence is
//! loaded: an error in any shot is reported before anything renders.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::shot::Shot;
use crate::error::{Error, Result};
use crate::pipeline::frames::parse_frames;

mod raw {
    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Sequence {
        pub name: String,
        pub output: String,
        pub shots: Vec<Entry>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    pub struct Entry {
        pub path: String,
        #[serde(default)]
        pub frames: Option<String>,
    }
}

/// One shot of a sequence, loaded.
#[derive(Clone, Debug)]
pub struct SequenceShot {
    pub shot: Shot,
    /// The frames to render (the shot's own range unless the sequence gives one).
    pub frames: Vec<i64>,
    /// The range as written, when the sequence gives one.
    pub frames_text: Option<String>,
    /// Where its frames go: the sequence's output folder, then the shot's name.
    pub out: PathBuf,
}

/// A validated sequence.
#[derive(Clone, Debug)]
pub struct Sequence {
    pub name: String,
    pub path: PathBuf,
    /// The output folder (relative paths as written: from where worldproj runs).
    pub output: PathBuf,
    pub shots: Vec<SequenceShot>,
}

/// Whether the RON text is a sequence (its first item is `Sequence(`), not a shot.
pub fn is_sequence_text(text: &str) -> bool {
    let code: String = text
        .lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n");
    code.trim_start().starts_with("Sequence")
}

/// Whether the file at `path` is a sequence (read errors say no: loading it as a shot
/// reports them).
pub fn is_sequence_file(path: &Path) -> bool {
    super::shot::read_text(path).is_ok_and(|t| is_sequence_text(&t))
}

impl Sequence {
    pub fn load(path: &Path) -> Result<Sequence> {
        let text = super::shot::read_text(path)?;
        let at = |line: usize, col: usize, msg: String| Error::Shot {
            path: path.to_path_buf(),
            line,
            col,
            msg,
        };
        let raw: raw::Sequence = ron::Options::default()
            .with_default_extension(ron::extensions::Extensions::IMPLICIT_SOME)
            .from_str(&text)
            .map_err(|e| super::ron_error::ron_error(path, &text, &e))?;
        // The place of the i-th shot entry: its `path:`.
        let place = |i: usize| {
            let offset = text
                .match_indices("path")
                .map(|(o, _)| o)
                .filter(|&o| text[o + 4..].trim_start().starts_with(':'))
                .nth(i)
                .unwrap_or(0);
            let before = &text[..offset];
            let line = before.matches('\n').count() + 1;
            let col = before.rfind('\n').map_or(offset, |n| offset - n - 1) + 1;
            (line, col)
        };
        if raw.name.is_empty()
            || raw.name.contains(['/', '\\'])
            || matches!(raw.name.as_str(), "." | "..")
        {
            return Err(at(
                1,
                1,
                "name must be non-empty, contain no slashes and not be . or ..".into(),
            ));
        }
        if raw.shots.is_empty() {
            return Err(at(1, 1, "a sequence needs at least one shot".into()));
        }
        let dir = path.parent().unwrap_or(Path::new("."));
        let output = PathBuf::from(&raw.output);
        let mut shots: Vec<SequenceShot> = vec![];
        for (i, e) in raw.shots.into_iter().enumerate() {
            let (line, col) = place(i);
            let shot_path = dir.join(&e.path);
            if !shot_path.is_file() {
                return Err(at(
                    line,
                    col,
                    format!("shot file {} does not exist", shot_path.display()),
                ));
            }
            // The shot's own errors name the shot file and their place in it.
            let shot = Shot::load(&shot_path)?;
            if let Some(other) = shots.iter().find(|s| s.shot.name == shot.name) {
                return Err(at(
                    line,
                    col,
                    format!(
                        "shot {:?} is in the sequence twice ({} and {}): each shot's frames go \
                         to a folder of its name",
                        shot.name,
                        other.shot.path.display(),
                        shot_path.display()
                    ),
                ));
            }
            let frames = match &e.frames {
                Some(r) => {
                    let frames = parse_frames(r).map_err(|err| at(line, col, err.to_string()))?;
                    if let Some(f) = frames
                        .iter()
                        .find(|f| !(shot.first..=shot.last).contains(*f))
                    {
                        return Err(at(
                            line,
                            col,
                            format!(
                                "frame {f} is outside shot {:?}'s frames {}-{}",
                                shot.name, shot.first, shot.last
                            ),
                        ));
                    }
                    frames
                }
                None => (shot.first..=shot.last).collect(),
            };
            if frames.len() > 1 && !shot.output.contains("{frame") {
                return Err(at(
                    line,
                    col,
                    format!("shot {:?}'s output pattern has no {{frame}}", shot.name),
                ));
            }
            shots.push(SequenceShot {
                out: output.join(&shot.name),
                shot,
                frames,
                frames_text: e.frames,
            });
        }
        Ok(Sequence {
            name: raw.name,
            path: path.to_path_buf(),
            output,
            shots,
        })
    }
}
