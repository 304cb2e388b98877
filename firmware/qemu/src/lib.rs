//! Board support for running the ehpf firmware on QEMU's `mps2-an386` (Cortex-M4F).
//!
//! The board binaries (`src/bin/`) share four small pieces:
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
