//! The command line of `rota-sim` (clap, derive style as in the `rota` program): one file per
//! subcommand, the shared flags and their parsers in `args.rs`.

mod args;
mod generate;
mod map;
mod replay;
mod run;
mod serve;
mod sizes;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

const EXIT_CODES: &str = "\
EXIT STATUS:
  0 the command did its work (for `run`: the simulation ran to an outcome, whichever);
  1 `replay`: the firmware sent a byte other than the recorded one;
  2 bad arguments, an unreadable or damaged file, or a mission that makes no sense in its world
    (start or goal outside it, the footprint in an obstacle at the start, the goal inside one).
  Errors are one line on stderr, `rota-sim: ...`.";

/// Rota's simulator: the youBot's URG-04LX, GP9 and wheel controllers emulated byte for byte,
/// a simulated youBot in a world, missions in lockstep, real-time serving, capture and replay.
#[derive(Debug, Parser)]
#[command(
    name = "rota-sim",
    version,
    after_help = EXIT_CODES,
    propagate_version = true,
    subcommand_required = true,
    arg_required_else_help = true
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// One simulated mission, in lockstep, as fast as the CPU allows.
    #[command(after_help = run::AFTER_HELP)]
    Run(Box<run::RunArgs>),
    /// The emulated devices in real time for outside programs, until SIGINT/SIGTERM or
    /// --duration.
    #[command(after_help = serve::AFTER_HELP)]
    Serve(Box<serve::ServeArgs>),
    /// Feed a capture's device bytes into the firmware and compare every byte it sends.
    #[command(after_help = replay::AFTER_HELP)]
    Replay(replay::ReplayArgs),
    /// Map a real URG-04LX log (data/urg-logs/*.dat) the robot's way.
    #[command(after_help = map::AFTER_HELP)]
    Map(map::MapArgs),
    /// Write a seeded 10 x 10 m .toml world.
    #[command(after_help = generate::AFTER_HELP)]
    Generate(generate::GenerateArgs),
    /// Print the firmware's fixed memory (bytes).
    Sizes,
}

/// A one-line error for the user; exit status 2.
#[derive(Debug)]
pub struct CliError(pub String);

impl CliError {
    /// An error about a file: `PATH: what`.
    pub fn file(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        CliError(format!("{}: {e}", path.display()))
    }
}

/// Parses the command line and runs the command; errors are one line on stderr, exit 2.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => return clap_error(&e),
    };
    let result = match cli.command {
        Command::Run(a) => run::run(*a),
        Command::Serve(a) => serve::run(*a),
        Command::Replay(a) => replay::run(a),
        Command::Map(a) => map::run(a),
        Command::Generate(a) => generate::run(a),
        Command::Sizes => {
            sizes::print();
            Ok(ExitCode::SUCCESS)
        }
    };
    match result {
        Ok(code) => code,
        Err(CliError(msg)) => {
            eprintln!("rota-sim: {msg}");
            ExitCode::from(2)
        }
    }
}

/// Help and version go to stdout, exit 0 (a bare `rota-sim` prints the help to stderr, exit 2);
/// every other clap error becomes one line, as the contract wants of bad arguments.
fn clap_error(e: &clap::Error) -> ExitCode {
    use clap::error::ErrorKind;
    match e.kind() {
        ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => {
            let _ = e.print();
            ExitCode::SUCCESS
        }
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = e.print();
            ExitCode::from(2)
        }
        _ => {
            eprintln!(
                "rota-sim: {} (try --help)",
                one_line(&e.render().to_string())
            );
            ExitCode::from(2)
        }
    }
}

/// clap's message up to its first blank line (the usage and tips follow it), as one line.
fn one_line(rendered: &str) -> String {
    let text: Vec<&str> = rendered
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    let text = text.join(" ");
    text.strip_prefix("error: ").unwrap_or(&text).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn a_missing_argument_is_named_on_one_line() {
        let e = Cli::try_parse_from(["rota-sim", "run"]).unwrap_err();
        let line = one_line(&e.render().to_string());
        assert!(!line.contains('\n'), "{line}");
        assert!(line.contains("--world"), "{line}");
    }
}
