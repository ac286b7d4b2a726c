//! `rota-sim`: run simulated missions, serve the emulated devices, replay captures.
//! The command line is Rota's contract (`docs/interfaces.md`, README "rota-sim"); `rota-sim --help`
//! and `rota-sim COMMAND --help` list every flag.

// The run summary is one large `json!` object.
#![recursion_limit = "256"]

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
