//! Logging over RTT (SEGGER's Real-Time Transfer): the firmware's `log` records and the board's
//! own reports reach `probe-rs run` through the debug probe, with no UART and no wiring.
//!
//! RTT is a ring buffer in RAM ([`BUFFER_BYTES`]) that the probe reads while the core runs.
//! The channel is non-blocking and drops what does not fit (`NoBlockSkip`): with no probe
//! attached, or one that reads slowly, a control cycle never waits for its log. The release
//! build keeps warnings and errors only (feature `quiet-log`, as on the QEMU board), so the
//! cost in a cycle is a few formatted lines when something goes wrong.

use log::{LevelFilter, Metadata, Record};
use rtt_target::{ChannelMode, rprintln};

/// Bytes of the RTT up buffer (in `.bss`): a few report lines. Small on purpose: the budget
/// counts every byte of RAM, and the control loop has left half a KiB of it.
pub const BUFFER_BYTES: usize = 512;

/// Prints every enabled record as `LEVEL target: message`.
struct Rtt;

impl log::Log for Rtt {
    fn enabled(&self, _: &Metadata) -> bool {
        true
    }

    fn log(&self, record: &Record) {
        rprintln!("{} {}: {}", record.level(), record.target(), record.args());
    }

    fn flush(&self) {}
}

static LOGGER: Rtt = Rtt;

/// Sets up the RTT channel and installs the logger with `level` as the most verbose level
/// printed (the `quiet-log` feature caps it at `Warn` at compile time). A second call keeps
/// the first logger.
pub fn init(level: LevelFilter) {
    // The RTT control block is a static the probe finds by its signature; the macro defines
    // it and the buffer (rtt-target's own `unsafe`, run once here at boot).
    rtt_target::rtt_init_print!(ChannelMode::NoBlockSkip, BUFFER_BYTES);
    // Only `SetLoggerError` (already set) can come back; the first logger stays.
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(level);
}
