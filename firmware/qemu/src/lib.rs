//! Board support for running the ehpf firmware on QEMU's `mps2-an386` (Cortex-M4F).
//!
//! The board binaries (`src/bin/`) share [`run_and_exit`] (the boot, calibration, measured run
//! and exit every binary does) and these small pieces:
//!
//! - [`meter`]: counts guest instructions with SysTick under `-icount shift=0` (QEMU does not
//!   model the DWT cycle counter), with a calibration loop that checks the ticks→instructions
//!   factor on every run;
//! - [`stack`]: the stack high-water mark, from `cortex-m-rt`'s `paint-stack`;
//! - [`logger`]: a `log` logger over semihosting, so the firmware's `info!`/`warn!` reach the
//!   host's stdout;
//! - [`report`]: the line format `cargo xtask qemu` parses (one record per line);
//! - [`static_cell`]: large state in statics; the simulator's in a `.sim` section apart.
//!
//! Nothing here is part of the product: the firmware crate never sees this board.
#![no_std]

pub mod logger;
pub mod meter;
pub mod report;
pub mod stack;
pub mod static_cell;

/// What every measuring binary does: logging on, SysTick counting and its calibration record,
/// `run`, the stack record, and QEMU's exit with status 0 when `run` returned `true`, else 1.
pub fn run_and_exit(name: &str, run: impl FnOnce(&meter::Meter) -> bool) -> ! {
    logger::init(log::LevelFilter::Info);
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        cortex_m_semihosting::hprintln!("{}: core peripherals already taken", name);
        exit(false)
    };
    let meter = meter::Meter::start(peripherals.SYST);
    report::calibration(&meter::calibrate(&meter));
    let ok = run(&meter);
    report::stack(&stack::report());
    exit(ok)
}

/// Ends the QEMU run through semihosting: exit status 0 when `ok`, 1 otherwise.
pub fn exit(ok: bool) -> ! {
    use cortex_m_semihosting::debug;
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}
