//! Atomic output: every file is written to a temporary name beside its destination and
//! renamed over it only once complete, so a failed or interrupted write never leaves a
//! partial output. The one writer of temporaries for images, six-file cubes, prepared worlds
//! and the report.
//!
//! Temporaries are named `.NAME.partial-PID` (hidden, and saying which process made them).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The temporary name for `dest`: `.NAME.partial-PID` in the same folder.
pub fn temp_path(dest: &Path) -> PathBuf {
    let name = dest
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    dest.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Files written all or nothing: each goes to its temporary name, and [`FileSet::commit`]
/// renames them all once every one is written. Dropping the set uncommitted (an error, a
/// panic) removes the temporaries.
#[derive(Debug, Default)]
pub struct FileSet {
    /// (temporary, destination) pairs.
    files: Vec<(PathBuf, PathBuf)>,
    done: bool,
}

impl FileSet {
    pub fn new() -> FileSet {
        FileSet::default()
    }

    /// Registers `dest` and returns the temporary path to write it to.
    pub fn temp_for(&mut self, dest: &Path) -> PathBuf {
        let tmp = temp_path(dest);
        self.files.push((tmp.clone(), dest.to_path_buf()));
        tmp
    }

    /// Renames every temporary over its destination; returns the destinations. A rename that
    /// fails (the folder became unwritable) stops there, with the files renamed so far in
    /// place and the rest removed.
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let mut out = vec![];
        for (tmp, dest) in &self.files {
            std::fs::rename(tmp, dest).map_err(|e| Error::io(dest, e))?;
            out.push(dest.clone());
        }
        self.done = true;
        Ok(out)
    }
}

impl Drop for FileSet {
    fn drop(&mut self) {
        if !self.done {
            for (tmp, _) in &self.files {
                let _ = std::fs::remove_file(tmp);
            }
        }
    }
}

/// Writes `dest` atomically: `write` fills the temporary path, which is renamed over `dest`
/// when `write` succeeds and removed when it fails.
pub fn write_atomic(dest: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let mut set = FileSet::new();
    let tmp = set.temp_for(dest);
    write(&tmp)?;
    set.commit().map(drop)
}

/// Writes a text file atomically.
pub fn write_text(dest: &Path, text: &str) -> Result<()> {
    write_atomic(dest, |tmp| {
        std::fs::write(tmp, text).map_err(|e| Error::io(dest, e))
    })
}

/// How long a temporary must have gone unwritten before [`remove_stale_temporaries`] may
/// take it for a killed process's: a live writer writes its temporary in one go, so even a
/// writer on another host sharing the folder (whose PID means nothing here) is past this.
pub const STALE_AFTER: std::time::Duration = std::time::Duration::from_secs(10);

/// Removes the temporaries of `dests` that killed processes left (`.NAME.partial-PID` of one
/// of their names, a PID that is not this process and not alive here, unwritten for
/// [`STALE_AFTER`]); returns how many it removed. Only where the system says which processes
/// are alive (Linux's /proc); elsewhere nothing is removed. Unreadable folders are skipped:
/// the render that follows reports them.
pub fn remove_stale_temporaries(dests: &[PathBuf]) -> usize {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return 0;
    }
    let mut by_folder: std::collections::BTreeMap<PathBuf, std::collections::BTreeSet<String>> =
        Default::default();
    for d in dests {
        if let Some(name) = d.file_name() {
            let dir = d.parent().map(Path::to_path_buf).unwrap_or_default();
            by_folder
                .entry(dir)
                .or_default()
                .insert(name.to_string_lossy().into_owned());
        }
    }
    let mut removed = 0;
    for (dir, names) in by_folder {
        let folder = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            &dir
        };
        let Ok(entries) = std::fs::read_dir(folder) else {
            continue;
        };
        for e in entries.flatten() {
            let file = e.file_name().to_string_lossy().into_owned();
            let Some((name, pid)) = file
                .strip_prefix('.')
                .and_then(|f| f.rsplit_once(".partial-"))
            else {
                continue;
            };
            let Ok(pid) = pid.parse::<u32>() else {
                continue;
            };
            let unwritten = e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= STALE_AFTER);
            if names.contains(name)
                && pid != std::process::id()
                && !proc.join(pid.to_string()).exists()
                && unwritten
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leftovers(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_failed_write_leaves_nothing_and_a_good_one_replaces() {
        let dir = std::env::temp_dir().join(format!("wp-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let dest = dir.join("a.txt");
        write_text(&dest, "one").unwrap();
        // The writer fails after writing half: the old file stays, no temporary is left.
        let r = write_atomic(&dest, |tmp| {
            std::fs::write(tmp, "half").unwrap();
            Err(Error::invalid("disk full (simulated)"))
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&dest).unwrap(), "one");
        assert_eq!(leftovers(&dir), ["a.txt"]);
        // A set where the third file fails: none of the three appears.
        let mut set = FileSet::new();
        for (i, name) in ["x", "y", "z"].iter().enumerate() {
            let tmp = set.temp_for(&dir.join(name));
            std::fs::write(&tmp, "data").unwrap();
            if i == 2 {
                drop(set);
                break;
            }
        }
        assert_eq!(leftovers(&dir), ["a.txt"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
