//! The `worldproj` command: `convert`, `info`, `compare`, `render`, `prepare` and `report`.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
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
            ExitCode::FAILURE
        }
    }
}
