//! `rota-sim generate`: a seeded world.

use super::CliError;
use clap::Args;
use rota_host_sim::world::generate::{generate, Kind};
use std::path::PathBuf;
use std::process::ExitCode;

pub const AFTER_HELP: &str = "\
Solvable worlds are checked for the 0.58 x 0.38 m footprint + 2 cm and re-drawn until they pass;
--walled-in encloses the goal in a closed wall ring (no route). The same kind and seed always
give the same bytes.";

/// `rota-sim generate`'s flags.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// What to draw: scatter, forest, maze, longwall, corridor, office, trap or empty.
    #[arg(long, value_name = "KIND", value_parser = parse_kind)]
    kind: Kind,
    /// The seed.
    #[arg(long, value_name = "N", allow_hyphen_values = true)]
    seed: u64,
    /// Enclose the goal in a closed wall ring.
    #[arg(long)]
    walled_in: bool,
    /// Write the world here (folders are created) instead of stdout.
    #[arg(long, value_name = "PATH")]
    out: Option<PathBuf>,
}

fn parse_kind(s: &str) -> Result<Kind, String> {
    Kind::from_name(s).ok_or_else(|| {
        let names: Vec<&str> = Kind::ALL.iter().map(|k| k.name()).collect();
        format!("unknown kind `{s}` ({})", names.join(", "))
    })
}

/// Generates and writes the world.
pub fn run(a: GenerateArgs) -> Result<ExitCode, CliError> {
    let g = generate(a.kind, a.seed, a.walled_in).map_err(|e| CliError(e.to_string()))?;
    match &a.out {
        Some(path) => {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| CliError::file(dir, e))?;
            }
            std::fs::write(path, &g.text).map_err(|e| CliError::file(path, e))?;
        }
        None => print!("{}", g.text),
    }
    Ok(ExitCode::SUCCESS)
}
