//! The memory a command may count on, so that work too large for it is refused before any of
//! it is allocated. An allocation that fails aborts the process (SIGABRT under `ulimit -v`,
//! SIGKILL from a cgroup's OOM killer), and only after the minutes of work that came before
//! it; a refusal up front says how much is needed and how much there is, and exits 2 (bad
//! input: running it again cannot help).
//!
//! What is available is the least of what each limit on this process leaves (Linux):
//!
//! - the system's `MemAvailable` (`/proc/meminfo`);
//! - each cgroup the process is in, and its ancestors: the limit less the memory charged to
//!   it that cannot be reclaimed (cgroup v2 `memory.max` less `memory.current` less
//!   `inactive_file`; v1 `memory.limit_in_bytes` and `memory.usage_in_bytes`);
//! - the address-space limit (`RLIMIT_AS`, `ulimit -v`, `prlimit --as`) less the process's
//!   address space (`VmSize`) and what each worker thread will map (its stack and glibc's
//!   malloc arena), and the data limit (`RLIMIT_DATA`, `ulimit -d`) less `VmData`.
//!
//! `WORLDPROJ_MEMORY_LIMIT` (bytes, or with a unit: `3G`, `512M`, `1.5GiB`) replaces all of
//! them: for a machine whose limits the process cannot see, and for tests. Where no figure can
//! be read at all, nothing is refused.

use std::path::{Path, PathBuf};

use worldproj::error::Error;

/// The environment variable that sets the memory available, replacing what the system says.
pub const LIMIT_VAR: &str = "WORLDPROJ_MEMORY_LIMIT";

/// Address space each worker thread maps besides what the work allocates: its stack (2 MiB,
/// Rust's default) and the 64 MiB heap glibc reserves for a thread's own malloc arena.
const PER_THREAD_ADDRESS_SPACE: u64 = 66 << 20;

/// Memory the process may count on, and the limit that gives the figure, in words.
#[derive(Clone, Debug, PartialEq)]
pub struct Available {
    pub bytes: u64,
    pub from: String,
}

/// The memory available to this process now (see the module's rules), or `None` where no
/// limit can be read. A `WORLDPROJ_MEMORY_LIMIT` that is not a size is bad input.
pub fn available() -> Result<Option<Available>, Error> {
    if let Some(value) = std::env::var_os(LIMIT_VAR) {
        let text = value.to_string_lossy();
        let bytes = parse_bytes(&text).ok_or_else(|| {
            Error::invalid(format!(
                "{LIMIT_VAR}={text:?} is not a size (bytes, or a number with K, M, G or T)"
            ))
        })?;
        return Ok(Some(Available {
            bytes,
            from: LIMIT_VAR.to_string(),
        }));
    }
    let mut found: Vec<Available> = Vec::new();
    if let Some(kb) = proc_field("/proc/meminfo", "MemAvailable:") {
        found.push(Available {
            bytes: kb.saturating_mul(1024),
            from: "MemAvailable in /proc/meminfo".to_string(),
        });
    }
    found.extend(cgroup_limits());
    found.extend(rlimits());
    Ok(found.into_iter().min_by_key(|a| a.bytes))
}

/// Refuses work that needs `need` bytes when less is available: a [`Error::TooLarge`] for
/// `what` of `width x height`, saying both figures and which limit gives the second.
pub fn check_fits(what: &str, width: u64, height: u64, need: u64) -> Result<(), Error> {
    let Some(avail) = available()? else {
        return Ok(());
    };
    if need <= avail.bytes {
        return Ok(());
    }
    Err(Error::TooLarge {
        what: what.to_string(),
        width,
        height,
        limit: format!(
            "it needs about {} of memory, and {} is available ({})",
            format_bytes(need),
            format_bytes(avail.bytes),
            if avail.from == LIMIT_VAR {
                format!("set by {LIMIT_VAR}")
            } else {
                format!("{}; {LIMIT_VAR} overrides it", avail.from)
            }
        ),
    })
}

/// A size in bytes: a number, optionally with a unit K, M, G or T (powers of 1024; `KB`,
/// `KiB`, `k` read the same), e.g. `3G`, `1.5GiB`, `4096`.
pub fn parse_bytes(s: &str) -> Option<u64> {
    let s = s.trim();
    let split = s
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(s.len());
    let (number, unit) = s.split_at(split);
    let number: f64 = number.parse().ok()?;
    let unit = unit.trim().to_ascii_lowercase();
    let unit = unit.trim_end_matches("ib").trim_end_matches('b');
    let scale = match unit {
        "" => 1u64,
        "k" => 1 << 10,
        "m" => 1 << 20,
        "g" => 1 << 30,
        "t" => 1 << 40,
        _ => return None,
    };
    let bytes = number * scale as f64;
    (bytes.is_finite() && bytes >= 0.0 && bytes < u64::MAX as f64).then_some(bytes as u64)
}

/// `bytes` for people: `4.06 GiB`, `512.0 MiB`, `12 KiB`.
pub fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.2} GiB", b / (1u64 << 30) as f64)
    } else if b >= (1u64 << 20) as f64 {
        format!("{:.1} MiB", b / (1u64 << 20) as f64)
    } else {
        format!("{} KiB", bytes.div_ceil(1024))
    }
}

/// The number after `key` on its line of a `/proc` file (kB for the memory fields).
fn proc_field(path: &str, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().find(|l| l.starts_with(key))?;
    line[key.len()..].split_whitespace().next()?.parse().ok()
}

/// The number in a one-number file (`max`, the word for no limit, reads as `None`).
fn read_number(path: &Path) -> Option<u64> {
    std::fs::read_to_string(path).ok()?.trim().parse().ok()
}

/// The value of `key` in a cgroup's `memory.stat`.
fn stat_field(dir: &Path, key: &str) -> Option<u64> {
    let text = std::fs::read_to_string(dir.join("memory.stat")).ok()?;
    text.lines().find_map(|l| {
        let (k, v) = l.split_once(' ')?;
        (k == key).then(|| v.trim().parse().ok())?
    })
}

/// A folder and its ancestors up to `root` (itself included), the deepest first.
fn with_ancestors(root: &Path, relative: &str) -> Vec<PathBuf> {
    let mut dirs = vec![];
    let mut dir = root.join(relative.trim_start_matches('/'));
    while dir.starts_with(root) {
        dirs.push(dir.clone());
        if !dir.pop() {
            break;
        }
    }
    dirs
}

/// What each cgroup limit on this process leaves: v2's `memory.max` and v1's
/// `memory.limit_in_bytes`, of the process's cgroup and every ancestor that has one.
fn cgroup_limits() -> Vec<Available> {
    let Ok(membership) = std::fs::read_to_string("/proc/self/cgroup") else {
        return vec![];
    };
    let mut found = vec![];
    let mut push = |dir: &Path, limit: u64, used: u64, file: &str| {
        found.push(Available {
            bytes: limit.saturating_sub(used),
            from: format!("the cgroup limit {}", dir.join(file).display()),
        });
    };
    for line in membership.lines() {
        // "ID:CONTROLLERS:PATH": v2 has ID 0 and no controllers; v1 names "memory".
        let mut parts = line.splitn(3, ':');
        let (Some(_), Some(controllers), Some(path)) = (parts.next(), parts.next(), parts.next())
        else {
            continue;
        };
        if controllers.is_empty() {
            let root = ["/sys/fs/cgroup", "/sys/fs/cgroup/unified"]
                .map(PathBuf::from)
                .into_iter()
                .find(|r| r.join("cgroup.controllers").exists());
            for dir in root.iter().flat_map(|r| with_ancestors(r, path)) {
                let Some(limit) = read_number(&dir.join("memory.max")) else {
                    continue;
                };
                // Page cache that is not in use can be reclaimed for the work.
                let used = read_number(&dir.join("memory.current")).unwrap_or(0);
                let cache = stat_field(&dir, "inactive_file").unwrap_or(0);
                push(&dir, limit, used.saturating_sub(cache), "memory.max");
            }
        } else if controllers.split(',').any(|c| c == "memory") {
            let root = Path::new("/sys/fs/cgroup/memory");
            for dir in with_ancestors(root, path) {
                // v1 writes no limit as a number near 2^63.
                let Some(limit) = read_number(&dir.join("memory.limit_in_bytes")) else {
                    continue;
                };
                if limit >= 1 << 60 {
                    continue;
                }
                let used = read_number(&dir.join("memory.usage_in_bytes")).unwrap_or(0);
                let cache = stat_field(&dir, "total_inactive_file").unwrap_or(0);
                push(
                    &dir,
                    limit,
                    used.saturating_sub(cache),
                    "memory.limit_in_bytes",
                );
            }
        }
    }
    found
}

/// What the address-space and data limits leave (`ulimit -v`, `ulimit -d`).
#[cfg(unix)]
fn rlimits() -> Vec<Available> {
    let limit = |resource| {
        let mut rl = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: getrlimit only writes the struct it is given.
        let ok = unsafe { libc::getrlimit(resource, &mut rl) } == 0;
        // rlim_t is u64 on Linux, not on every unix.
        #[allow(clippy::unnecessary_cast)]
        (ok && rl.rlim_cur != libc::RLIM_INFINITY).then_some(rl.rlim_cur as u64)
    };
    let kib = |key| proc_field("/proc/self/status", key).map_or(0, |kb| kb.saturating_mul(1024));
    let mut found = vec![];
    if let Some(rl) = limit(libc::RLIMIT_AS) {
        let threads = rayon::current_num_threads() as u64;
        let used = kib("VmSize:") + threads * PER_THREAD_ADDRESS_SPACE;
        found.push(Available {
            bytes: rl.saturating_sub(used),
            from: "the address-space limit, ulimit -v".to_string(),
        });
    }
    if let Some(rl) = limit(libc::RLIMIT_DATA) {
        found.push(Available {
            bytes: rl.saturating_sub(kib("VmData:")),
            from: "the data limit, ulimit -d".to_string(),
        });
    }
    found
}

#[cfg(not(unix))]
fn rlimits() -> Vec<Available> {
    vec![]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units() {
        assert_eq!(parse_bytes("4096"), Some(4096));
        assert_eq!(parse_bytes("3G"), Some(3 << 30));
        assert_eq!(parse_bytes("3 GiB"), Some(3 << 30));
        assert_eq!(parse_bytes("1.5g"), Some(3 << 29));
        assert_eq!(parse_bytes("512MB"), Some(512 << 20));
        assert_eq!(parse_bytes("7k"), Some(7 << 10));
        for bad in ["", "G", "3X", "-1G", "1e3", "lots"] {
            assert_eq!(parse_bytes(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn ancestors_stop_at_the_root() {
        let dirs = with_ancestors(Path::new("/sys/fs/cgroup"), "/a/b");
        let want = ["/sys/fs/cgroup/a/b", "/sys/fs/cgroup/a", "/sys/fs/cgroup"];
        assert_eq!(dirs, want.map(PathBuf::from));
    }
}
