//! Link-time proof that the firmware's control cycle contains no reachable panic.
//!
//! Built as `cargo build --release --bin no_panic --features panic-never` (run by
//! `cargo xtask no-panic`). `panic-never`'s panic handler calls a symbol that does not exist,
//! so the link fails if any panic path is still reachable after optimisation. With only
//! `--features no-log` it links with a plain panic handler instead, so the panic call sites
//! that survive can be found in the ELF.
//!
//! What it links: `ControlLoop::new`, `step_profiled` (sensing, planning, the solver, the
//! tracer, path memory and improvement, the follower) and `begin_attempt`, with the real
//! drivers — the SRF08 `SonarRing` and two `HBridge`s in `DiffDriveMotors` behind
//! `MotorDrive` — over an I2C bus, PWM channels and pins whose every answer (data, errors) is
//! a volatile read, as is the pose and the time. The optimiser can neither fold any of it into
//! constants nor drop it, since the results go to volatile writes. Logging is compiled out
//! (`log/max_level_off`) so that `core::fmt`'s own internals are not what is tested.
//!
//! Built with its default features instead (`quiet-log`), it is the **firmware image**
//! `cargo xtask size` budgets flash on: all of the firmware and its drivers, warnings and
//! errors formatted to a byte sink the way a board's UART logger would, and none of the
//! simulator that the `closed_loop` image carries.
//!
//! Debug builds keep every overflow and bounds check, so this is meaningful in release only.
#![no_std]
#![no_main]

use core::ptr::{read_volatile, write_volatile};
use cortex_m_rt::entry;
use embedded_hal::digital::{self, OutputPin};
use embedded_hal::i2c::{self, I2c, Operation};
use embedded_hal::pwm::{self, SetDutyCycle};
use firmware::config::{Config, MAX_SONARS};
use firmware::control::{ControlLoop, Hardware, MotorDrive, PoseSource, Status};
use firmware::drivers::motor::{DiffDriveMotors, HBridge};
use firmware::drivers::sonar::{SonarConfig, SonarRing};
use firmware::geometry::{Pose, Vec2};

#[cfg(feature = "panic-never")]
use panic_never as _;

/// The diagnostic build's handler: it only has to exist, so the panic call sites survive.
#[cfg(not(feature = "panic-never"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    cortex_m::asm::udf()
}

/// Inputs the optimiser cannot know.
const INPUTS: usize = 16;

static mut INPUT: [u32; INPUTS] = [0; INPUTS];
static mut OUTPUT: [u32; 4] = [0; 4];

/// The `i`-th input (taken modulo [`INPUTS`]).
fn input(i: usize) -> u32 {
    // SAFETY: a volatile read of a static only this single-threaded program touches; the index
    // is reduced into range first.
    unsafe { read_volatile((&raw const INPUT).cast::<u32>().wrapping_add(i % INPUTS)) }
}

/// The `i`-th input as an f32 (any bits: NaN and infinities included).
fn input_f32(i: usize) -> f32 {
    f32::from_bits(input(i))
}

fn output(i: usize, value: u32) {
    // SAFETY: as in `input`.
    unsafe { write_volatile((&raw mut OUTPUT).cast::<u32>().wrapping_add(i % 4), value) }
}

/// An I2C bus whose reads return unknown bytes and whose every transaction may fail.
struct Bus;

impl i2c::ErrorType for Bus {
    type Error = i2c::ErrorKind;
}

impl I2c for Bus {
    fn transaction(&mut self, address: u8, ops: &mut [Operation<'_>]) -> Result<(), Self::Error> {
        output(0, u32::from(address));
        for (k, op) in ops.iter_mut().enumerate() {
            match op {
                Operation::Read(buf) => {
                    for (j, b) in buf.iter_mut().enumerate() {
                        *b = input(k + j) as u8;
                    }
                }
                Operation::Write(bytes) => output(1, bytes.iter().map(|b| u32::from(*b)).sum()),
            }
        }
        if input(2) & 1 == 0 { Ok(()) } else { Err(i2c::ErrorKind::Other) }
    }
}

/// A PWM channel with an unknown maximum duty that may refuse.
struct Pwm;

impl pwm::ErrorType for Pwm {
    type Error = pwm::ErrorKind;
}

impl SetDutyCycle for Pwm {
    fn max_duty_cycle(&self) -> u16 {
        input(3) as u16
    }

    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        output(2, u32::from(duty));
        if input(4) & 1 == 0 { Ok(()) } else { Err(pwm::ErrorKind::Other) }
    }
}

/// A direction pin that may refuse.
struct Pin;

impl digital::ErrorType for Pin {
    type Error = digital::ErrorKind;
}

impl OutputPin for Pin {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        if input(5) & 1 == 0 { Ok(()) } else { Err(digital::ErrorKind::Other) }
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        if input(6) & 1 == 0 { Ok(()) } else { Err(digital::ErrorKind::Other) }
    }
}

/// A pose source of unknown poses.
struct Odometry;

impl PoseSource for Odometry {
    fn pose(&mut self) -> Pose {
        Pose::new(input_f32(7), input_f32(8), input_f32(9))
    }
}

/// Log records, formatted to a byte sink (a board's UART): the firmware image's logging.
#[cfg(not(feature = "no-log"))]
mod sink {
    use core::fmt::{self, Write};

    /// The logger.
    pub struct Sink;

    /// A byte at a time to a volatile output, as a UART's data register takes them.
    struct Uart;

    impl Write for Uart {
        fn write_str(&mut self, s: &str) -> fmt::Result {
            for b in s.bytes() {
                super::output(1, u32::from(b));
            }
            Ok(())
        }
    }

    impl log::Log for Sink {
        fn enabled(&self, _: &log::Metadata<'_>) -> bool {
            true
        }

        fn log(&self, record: &log::Record<'_>) {
            let _ = writeln!(Uart, "{} {}", record.level(), record.args());
        }

        fn flush(&self) {}
    }

    /// The one logger.
    pub static SINK: Sink = Sink;
}

/// Stops here: nothing to run when a driver cannot start.
fn halt() -> ! {
    loop {
        cortex_m::asm::wfi();
    }
}

#[entry]
fn main() -> ! {
    #[cfg(not(feature = "no-log"))]
    if log::set_logger(&sink::SINK).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
    let cfg = Config::default();
    let goal = Vec2::new(input_f32(10), input_f32(11));
    let Ok(mut control) = ControlLoop::<64, 64>::new(cfg, goal) else { halt() };
    let ring_cfg = SonarConfig {
        max_range_m: cfg.sonar_range_m,
        groups: cfg.sonar_groups,
        ..SonarConfig::default()
    };
    let Ok(ring) = SonarRing::<Bus, MAX_SONARS>::new(Bus, ring_cfg) else { halt() };
    let (Ok(left), Ok(right)) = (HBridge::new(Pwm, Pin, Pin), HBridge::new(Pwm, Pin, Pin)) else {
        halt()
    };
    let drive = MotorDrive::new(DiffDriveMotors::new(left, right), cfg.max_wheel_speed_mps);
    let mut hw = Hardware { ranger: ring, drive, pose: Odometry };
    loop {
        let now_us = u64::from(input(12)) << 32 | u64::from(input(13));
        match control.step_profiled(now_us, &mut hw, &mut ()) {
            Ok(report) => {
                output(3, report.sweeps ^ report.left_mps.to_bits() ^ report.right_mps.to_bits());
                if report.status == Status::Reached && input(14) & 1 == 0 {
                    let _ = control.begin_attempt(now_us);
                }
            }
            Err(_) => output(3, 0),
        }
    }
}
