//! A `log` logger that prints over semihosting to the host's stdout.
//!
//! Each record is one line starting `log`, so `cargo xtask qemu`'s parser skips it.

use cortex_m_semihosting::hprintln;
use log::{LevelFilter, Metadata, Record};

/// Prints every enabled record as `log LEVEL target: message`.
#[derive(Debug)]
struct Semihosting;

impl log::Log for Semihosting {
    fn enabled(&self, _: &Metadata) -> bool {
        true
    }

    fn log(&self, record: &Record) {
        hprintln!("log {} {}: {}", record.level(), record.target(), record.args());
    }

    fn flush(&self) {}
}

static LOGGER: Semihosting = Semihosting;

/// Installs the logger with `level` as the most verbose level printed. A second call keeps
/// the first logger.
pub fn init(level: LevelFilter) {
    // Only `SetLoggerError` (already set) can come back; the first logger stays.
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(level);
}
