//! The `worldproj` command and its ten subcommands: `convert`, `info`, `render`, `check`,
//! `compare`, `report`, `prepare`, `bake`, `plan` and `farm` (`farm export`); docs/commands.md
//! describes each.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    keep_freed_memory();
    match cli::run() {
        Ok(()) => ExitCode::SUCCESS,
        // The reader of the output went away (`| head`): stop quietly, with the exit code
        // shells give a program that SIGPIPE ends (128 + 13), as coreutils' tools end.
        Err(e) if cli::is_broken_pipe(&e) => ExitCode::from(141),
        Err(e) if e.downcast_ref::<cli::Exit>().is_some() => {
            use std::io::Write as _;
            let code = e.downcast_ref::<cli::Exit>().map_or(1, |x| x.code);
            let _ = writeln!(std::io::stderr(), "{e}");
            ExitCode::from(code)
        }
        Err(e) => {
            use std::io::Write as _;
            // Standard error may be closed too; there is no one left to tell.
            let _ = writeln!(std::io::stderr(), "error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

/// The exit code of a failed command: 2 for bad input (a shot, sequence or option that does
/// not validate, an input that does not decode, a size over the limits: running it again
/// cannot help, so a farm should not retry it), 1 for a run that failed otherwise (a file
/// that could not be read or written: a retry may succeed). Signals give 128 + their number
/// ([`cli::Exit`]).
fn exit_code(e: &anyhow::Error) -> u8 {
    use worldproj::error::Error;
    match e.chain().find_map(|c| c.downcast_ref::<Error>()) {
        Some(e) if e.is_bad_input() => 2,
        _ => 1,
    }
}

/// A frame's buffers (the background, the object layers and their probes: tens of MB at
/// 1280x720) are freed when it is written, and the next frame asks for as much again. glibc
/// hands allocations that large back to the system on free and gets fresh pages for the
/// next, each zeroed on first touch; on a 2-core VM that cost a plate4_spheres frame about
/// 40 ms of its ~450 (`cargo run --release --example object_frames -- shots/plate4_spheres.ron
/// 5`, with and without `MALLOC_MMAP_THRESHOLD_`). Keep large blocks on the heap and the
/// heap's top unreturned, so freed frames are reused in place.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 1 << 30);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
    }
}
