//! `lianpu-player`: the kiosk player. This file parses the command line
//! and hands each command to the library module it belongs to; logging
//! and exit codes are set here.

use anyhow::Result;
use clap::{Parser, Subcommand};

use lianpu_player::bench::BenchArgs;
use lianpu_player::config::CheckConfigArgs;
use lianpu_player::exhibit::PlayArgs;
use lianpu_player::installed::{ImportArgs, LibraryCommandArgs};
use lianpu_player::offscreen::RenderArgs;
use lianpu_player::sheet::SheetArgs;

#[derive(Parser)]
#[command(name = "lianpu-player", version, about = "The Lianpu kiosk player")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Draw one character into a PNG through the GPU pipeline.
    Render(RenderArgs),
    /// Every character by scheme and pose on one labelled sheet, to approve a pack.
    ContactSheet(SheetArgs),
    /// Run the exhibit: fullscreen, Fifo, the attract loop until a visitor
    /// presses. Without --pack it plays the library's current pack (else
    /// the previous, else the built-in one) and imports packs that appear
    /// in the config's import directory.
    Play(PlayArgs),
    /// Install a pack into the library, as a stick in the import directory
    /// would: its signature first, then every member streamed and hashed
    /// into staging, the whole checked, then switched in atomically.
    Import(ImportArgs),
    /// The installed packs: which is current and previous, their versions and signers.
    Packs(LibraryCommandArgs),
    /// Play the previous pack again (the current one becomes the previous).
    Rollback(LibraryCommandArgs),
    /// Check a kiosk config: every mistake with its file and line, and
    /// with --pack, buttons naming characters the pack does not have.
    CheckConfig(CheckConfigArgs),
    /// Frame-time figures of the GPU, CPU-reference and draw-everything paths.
    Bench(BenchArgs),
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Render(args) => args.run(),
        Command::ContactSheet(args) => args.run(),
        Command::Play(args) => args.run(),
        Command::Import(args) => args.run(),
        Command::Packs(args) => args.list(),
        Command::Rollback(args) => args.rollback(),
        Command::CheckConfig(args) => args.run(),
        Command::Bench(args) => args.run(),
    }
}

fn main() -> std::process::ExitCode {
    // Before any allocation worth keeping: see `memory` on the soak.
    let tuned = lianpu_player::memory::tune_allocator();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_env("LIANPU_LOG")
                .unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        // Colour codes only for a person at a terminal, not in the journal.
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    if !tuned {
        tracing::debug!("the allocator's thresholds are its own (not glibc)");
    }
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Play(_)) {
        quiet_on_a_closed_pipe();
    }
    match run(cli) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// A command whose output is piped into `head` ends quietly when the pipe
/// closes, as other Unix tools do: SIGPIPE's default action, which Rust's
/// runtime replaces (println! would panic on the error). Not for `play`,
/// whose metrics server writes to sockets a client may close.
fn quiet_on_a_closed_pipe() {
    // SAFETY: sets one signal's disposition, before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
