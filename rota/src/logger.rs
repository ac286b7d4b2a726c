//! Log lines on stderr, `rota: ` first, filtered by level (`--quiet` = warnings and errors,
//! default = info, `--verbose` = debug).
//!
//! Hand-written because it is twenty lines: one process, one stream, no configuration.

use log::{Level, LevelFilter, Log, Metadata, Record};

struct Stderr;

static LOGGER: Stderr = Stderr;

impl Log for Stderr {
    fn enabled(&self, metadata: &Metadata<'_>) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &Record<'_>) {
        if !self.enabled(record.metadata()) {
            return;
        }
        match record.level() {
            Level::Error | Level::Warn => {
                eprintln!(
                    "rota: {}: {}",
                    record.level().as_str().to_lowercase(),
                    record.args()
                )
            }
            _ => eprintln!("rota: {}", record.args()),
        }
    }

    fn flush(&self) {}
}

/// Installs the logger with `level`; a second call only changes the level.
pub fn init(level: LevelFilter) {
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(level);
}
