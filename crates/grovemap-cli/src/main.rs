//! The `grovemap` command-line tool: a thin shell over the `grovemap` libraries.

mod cli;
mod commands;
mod console;
mod flags;
mod parse;

use std::io::Write as _;
use std::process::ExitCode;

fn main() -> ExitCode {
    quiet_on_closed_stdout();
    console::report_to_stderr_if_an_output_is_stdout(std::env::args_os().skip(1));
    let result = commands::run(cli::Cli::parse_args());
    // The commands print through `console::outln!`, which never panics: a failed write to
    // standard output is remembered and reported here, after the command's files are written.
    let stdout = console::finish();
    match result {
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            let _ = writeln!(std::io::stderr(), "error: {err:#}");
            ExitCode::FAILURE
        }
        Ok(code) => match stdout {
            // The reader went away (`| head -1`): its choice, not a failure.
            Some(e) if e.kind() == std::io::ErrorKind::BrokenPipe => code,
            Some(e) => {
                let _ = writeln!(
                    std::io::stderr(),
                    "error: writing to standard output: {e} (the command ran to the end and wrote its files; only its console report is lost)"
                );
                ExitCode::FAILURE
            }
            None => code,
        },
    }
}

fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// `println!` panics when standard output cannot be written. The commands that print through
/// [`console::outln!`] never get here; for any `println!` left, a closed pipe
/// (`grovemap info m | head`) ends the process quietly with success (the reader's choice), and
/// any other write error ends it with a one-line error and status 1 instead of a panic report.
/// Every other panic goes to the default hook.
fn quiet_on_closed_stdout() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if let Some(rest) = message.strip_prefix("failed printing to stdout: ") {
            if rest.contains("Broken pipe") {
                std::process::exit(0);
            }
            let _ = writeln!(
                std::io::stderr(),
                "error: writing to standard output: {rest}"
            );
            std::process::exit(1);
        }
        default(info);
    }));
}
