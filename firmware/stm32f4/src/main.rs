//! The ehpf firmware on a real board: an STM32F446RE (NUCLEO-F446RE) driving a 16-transducer
//! SRF08 ring on I2C1, two TB6612FNG-style H-bridge channels on TIM1 PWM and GPIO direction
//! pins, and two quadrature wheel encoders on TIM3/TIM4 in encoder mode.
//!
//! It runs the same control loop as the QEMU board (`firmware/qemu`) and the simulator:
//! `firmware::control::ControlLoop` with the firmware's own SRF08, H-bridge and odometry
//! drivers, here over the HAL's devices (`stm32f4xx-hal`, embedded-hal 1.0) instead of the
//! simulated ones. The pieces:
//!
//! - [`board`]: clocks, the pin map, the drivers built in their safe state;
//! - [`encoder`]: a timer in encoder mode as the firmware's `Encoder`;
//! - [`tick`]: SysTick at 100 Hz, the odometry integrated in its handler, the loop's clock;
//! - [`run`]: attempts started and stopped with B1, one step per control period;
//! - [`robot`]: the compiled-in configuration, start and goal;
//! - [`logger`], [`stack`]: RTT logging and the stack's high-water mark for the reports.
//!
//! `unsafe` appears in two places, each with its reason: the control loop's zeroed static
//! below (so that 40-odd KB of state is neither built on the stack nor copied from flash) and
//! the stack scan in [`stack`]. Everything else (the HAL's register access, RTT's control
//! block, `cortex-m-rt`'s start-up) is those crates' own.
#![no_std]
#![no_main]
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod board;
pub mod encoder;
pub mod logger;
pub mod robot;
pub mod run;
pub mod stack;
pub mod tick;

use cortex_m_rt::entry;
use log::{LevelFilter, error, info};
use static_cell::ConstStaticCell;

use crate::board::Board;
use crate::run::{Control, Mission};

/// The firmware's loop, all zero bytes: in `.bss`, so it has neither an image in flash (a
/// `ControlLoop::empty()` here would put ~43 KB in `.data`) nor a temporary on the stack.
/// [`Mission::start`] resets it in place, every field, before the first step.
// SAFETY: const evaluation checks a static's value, so this builds only if all-zero bytes are
// a valid `ControlLoop` (no references, every enum with a zero discriminant); the QEMU board
// relies on the same check.
#[allow(unsafe_code)]
static CONTROL: ConstStaticCell<Control> = ConstStaticCell::new(unsafe { core::mem::zeroed() });

#[entry]
fn main() -> ! {
    logger::init(LevelFilter::Info);
    info!(
        "ehpf on STM32F446RE: {} sonars, {} Hz",
        robot::CONFIG.sonar_count,
        robot::CONFIG.rate_hz
    );
    let board = match Board::take() {
        Ok(board) => board,
        Err(e) => halt(&e),
    };
    if board.watchdog_reset {
        error!(
            "the last reset was the watchdog's: a hang (an I2C bus held low?), a panic or a failed start"
        );
    }
    let Some(control) = CONTROL.try_take() else { halt(&"the control loop was taken twice") };
    match Mission::start(board, control) {
        Ok(mission) => mission.run(),
        Err(e) => halt(&e),
    }
}

/// Logs why the robot cannot run and stops here. The H-bridges are still in standby; the
/// watchdog, no longer fed, resets the chip, which tries again (and says so).
fn halt(why: &dyn core::fmt::Display) -> ! {
    error!("cannot start: {why}");
    loop {
        cortex_m::asm::wfi();
    }
}

/// A panic (none is reachable in the firmware's control cycle: `cargo xtask no-panic`) is
/// printed over RTT; the watchdog, no longer fed, then resets the chip with the motors off.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    rtt_target::rprintln!("panic: {}", info);
    loop {
        cortex_m::asm::wfi();
    }
}
