//! `lianpu-content`: build, inspect, verify and sign Lianpu content packs.
//! The commands are `lianpu_content::cli`; this file sets up logging and
//! the exit code.

use std::process::ExitCode;

use clap::Parser;
use lianpu_content::cli::{self, Cli};

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("LIANPU_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in logs or CI.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    // A command piped into `head` ends quietly when the pipe closes, as
    // other Unix tools do: SIGPIPE's default action, which Rust's runtime
    // replaces (println! would panic on the error). The compiler serves
    // no sockets for this to end early.
    // SAFETY: sets one signal's disposition, before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match cli::run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
