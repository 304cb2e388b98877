//! The robot's run: attempts started and stopped with B1, the control loop stepped at its
//! fixed rate in between.
//!
//! This is what `hal_sim::sim::Simulation` does on the host and on the QEMU board, with a
//! person in place of the simulated world: the same [`ControlLoop`] with the same drivers (the
//! SRF08 [`SonarRing`](firmware::drivers::sonar::SonarRing), two
//! [`HBridge`](firmware::drivers::motor::HBridge)es behind
//! [`MotorDrive`](firmware::control::MotorDrive), the [`Odometry`](firmware::control::Odometry)
//! over the wheel encoders), one [`ControlLoop::step`] per period.
//!
//! | state     | LD2         | B1 pressed                                                  |
//! |-----------|-------------|-------------------------------------------------------------|
//! | waiting   | on          | starts an attempt from [`robot::START`]: the first, or after one has ended the next, improved one ([`ControlLoop::begin_attempt`], §2.3) |
//! | running   | blinks (one toggle per cycle) | stops the robot: motors braked, STBY low, until reset |
//! | stopped   | off         | nothing (press the black reset button)                      |
//!
//! An attempt ends when the firmware says so (reached, unreachable, fault) or after
//! [`robot::MAX_ATTEMPT_US`]; the board then prints one report line (status, cycles, time,
//! path, the worst cycle's time, overruns, stack) and waits. Carry the robot back to its start
//! pose before pressing B1 again: the odometry is told it is there.
//!
//! # No-panic contract
//!
//! Nothing here panics: a step that fails is logged and ends the attempt as a fault; times
//! are wrapping tick counts; every loop is the main loop.

use cortex_m::peripheral::DWT;
use firmware::config::MAX_SONARS;
use firmware::control::{ControlLoop, Hardware, Status};
use log::{error, info, warn};
use rtt_target::rprintln;
use stm32f4xx_hal::gpio::{AnyPin, Input, Output, PushPull};
use stm32f4xx_hal::watchdog::IndependentWatchdog;

use crate::board::{Board, BoardDrive, Ring, SYSCLK_HZ, Standby};
use crate::tick::{self, SharedPose, TICK_HZ};
use crate::{robot, stack};

/// Grid side, cells (DESIGN's 64 × 64 local grid, as on the QEMU board).
pub const SIDE: usize = 64;

/// The control loop of this board.
pub type Control = ControlLoop<SIDE, SIDE>;

/// Ticks B1 must read pressed in a row to count (20 ms: longer than its contacts bounce).
const PRESS_TICKS: u8 = 2;

/// Where the run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// At the start, waiting for B1.
    Waiting,
    /// An attempt is running.
    Running,
    /// Stopped by B1 or the attempt's time limit; only a reset goes on.
    Stopped,
}

/// Why the run could not start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StartError {
    /// The control loop refused `robot::CONFIG` or `robot::GOAL`.
    Firmware(firmware::error::Error),
    /// `robot::CONFIG.rate_hz` does not divide the 100 Hz tick.
    Rate,
    /// `robot::CONFIG.sonar_count` is not the ring this board drives.
    RingSize,
}

impl core::fmt::Display for StartError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Firmware(e) => write!(f, "robot.rs: the firmware refuses it: {e}"),
            Self::Rate => write!(
                f,
                "robot.rs: CONFIG.rate_hz must divide the {TICK_HZ} Hz tick, with a period of \
                 at least 65 ms (an SRF08's longest ranging)"
            ),
            Self::RingSize => write!(
                f,
                "robot.rs: CONFIG.sonar_count must be {MAX_SONARS}, the ring `board::Ring` drives"
            ),
        }
    }
}

impl core::error::Error for StartError {}

/// The robot's run: the control loop, its devices and the board's controls.
pub struct Mission {
    control: &'static mut Control,
    hw: Hardware<Ring, BoardDrive, SharedPose>,
    standby: Standby,
    watchdog: IndependentWatchdog,
    led: AnyPin<Output<PushPull>>,
    button: AnyPin<Input>,
    state: State,
    /// Ticks per control period.
    period_ticks: u32,
    /// The tick the next step is due at.
    next_step: u32,
    /// The tick the attempt started at.
    attempt_start: u32,
    /// Attempts started.
    attempts: u32,
    /// Ticks B1 has read pressed in a row (saturating).
    pressed_for: u8,
    /// Control cycles in this attempt.
    cycles: u32,
    /// The attempt's slowest cycle, core clock cycles.
    worst_cycle: u32,
    /// The last tick handled.
    last_tick: u32,
}

impl Mission {
    /// Resets `control` in place for [`robot::CONFIG`] and [`robot::GOAL`] (first attempt
    /// ready), hands the odometry to the tick and starts it, and enables the H-bridges:
    /// the robot waits for B1.
    ///
    /// # Errors
    /// [`StartError`] if the configuration is refused; the H-bridges stay in standby.
    pub fn start(board: Board, control: &'static mut Control) -> Result<Self, StartError> {
        let cfg = robot::CONFIG;
        control.reset(cfg, robot::GOAL).map_err(StartError::Firmware)?;
        let ranging_us = u64::from(firmware::drivers::sonar::MAX_RANGING_TIME_US);
        if cfg.rate_hz == 0 || TICK_HZ % cfg.rate_hz != 0 || cfg.period_us() < ranging_us {
            return Err(StartError::Rate);
        }
        if cfg.sonar_count != MAX_SONARS {
            return Err(StartError::RingSize);
        }
        let Board { ring, drive, mut standby, odometry, syst, watchdog, led, button, .. } = board;
        tick::start(syst, SYSCLK_HZ, odometry);
        standby.enable();
        Ok(Self {
            control,
            hw: Hardware { ranger: ring, drive, pose: SharedPose::default() },
            standby,
            watchdog,
            led,
            button,
            state: State::Waiting,
            period_ticks: TICK_HZ / cfg.rate_hz,
            next_step: 0,
            attempt_start: 0,
            attempts: 0,
            pressed_for: 0,
            cycles: 0,
            worst_cycle: 0,
            last_tick: tick::ticks(),
        })
    }

    /// Runs for ever: once per tick, feeds the watchdog, reads B1 and does what the state
    /// asks; sleeps in between.
    pub fn run(mut self) -> ! {
        info!("waiting at the start for B1; goal ({:.2}, {:.2}) m", robot::GOAL.x, robot::GOAL.y);
        loop {
            self.watchdog.feed();
            cortex_m::asm::wfi();
            let now = tick::ticks();
            if now == self.last_tick {
                continue;
            }
            self.last_tick = now;
            let pressed = self.pressed();
            match self.state {
                State::Waiting => {
                    self.led.set_high();
                    if pressed {
                        self.begin_attempt(now);
                    }
                }
                State::Running if pressed => self.stop("stopped by B1"),
                State::Running => {
                    if due(now, self.next_step) {
                        self.step(now);
                    }
                }
                State::Stopped => {
                    self.led.set_low();
                }
            }
        }
    }

    /// B1 newly pressed: held for [`PRESS_TICKS`] ticks, counted once per press.
    fn pressed(&mut self) -> bool {
        if self.button.is_low() {
            self.pressed_for = self.pressed_for.saturating_add(1);
        } else {
            self.pressed_for = 0;
        }
        self.pressed_for == PRESS_TICKS
    }

    /// Starts an attempt at tick `now`, the robot at its start.
    fn begin_attempt(&mut self, now: u32) {
        tick::reset_pose(robot::START);
        if self.attempts > 0 {
            if let Err(e) = self.control.begin_attempt(tick::tick_us(now)) {
                error!("cannot start another attempt: {e}");
                self.stop("no attempt left");
                return;
            }
        }
        self.attempts = self.attempts.saturating_add(1);
        info!("attempt {} started", self.attempts);
        self.state = State::Running;
        self.next_step = now;
        self.attempt_start = now;
        self.cycles = 0;
        self.worst_cycle = 0;
    }

    /// One control cycle at tick `now`, timed; ends the attempt when the firmware does or its
    /// time is up.
    fn step(&mut self, now: u32) {
        let start = DWT::cycle_count();
        let result = self.control.step(tick::tick_us(now), &mut self.hw);
        let took = DWT::cycle_count().wrapping_sub(start);
        self.cycles = self.cycles.saturating_add(1);
        self.worst_cycle = self.worst_cycle.max(took);
        self.led.toggle();
        if let Err(e) = result {
            warn!("step failed: {e}");
        }
        // The next step one period on; after an overrun, one period from now (no burst: the
        // control loop counts the late call and re-anchors its own schedule).
        self.next_step = self.next_step.wrapping_add(self.period_ticks);
        let after = tick::ticks();
        if due(after, self.next_step) {
            self.next_step = after.wrapping_add(self.period_ticks);
        }
        let status = self.control.status();
        if status != Status::Running {
            self.report(status_name(status));
            self.state = State::Waiting;
        } else if tick::tick_us(now.wrapping_sub(self.attempt_start)) >= robot::MAX_ATTEMPT_US {
            self.stop("timeout");
        }
    }

    /// Brakes both wheels, drops STBY and stays stopped until reset.
    fn stop(&mut self, why: &str) {
        if let Err(e) = firmware::control::Drive::stop(&mut self.hw.drive) {
            error!("motors did not stop: {e}");
        }
        self.standby.disable();
        self.report(why);
        self.state = State::Stopped;
    }

    /// The attempt's report line, printed whatever the log level.
    fn report(&self, end: &str) {
        let memory = self.control.memory();
        let path_m = memory.path_length_m(memory.attempts().saturating_sub(1));
        let secs = tick::tick_us(self.last_tick.wrapping_sub(self.attempt_start)) / 1_000_000;
        let stats = self.control.stats();
        let stack = stack::high_water();
        rprintln!(
            "attempt {} {}: {} cycles, {} s, path {} mm, worst cycle {} us, {} overruns, \
             {} odometry faults; stack {} of {} B",
            self.attempts,
            end,
            self.cycles,
            secs,
            (path_m * 1000.0) as u32,
            self.worst_cycle / (SYSCLK_HZ / 1_000_000),
            stats.overruns,
            tick::read_faults(),
            stack.used_bytes,
            stack.size_bytes
        );
    }
}

/// Whether tick `now` is at or past tick `at`, across the counter's wrap.
fn due(now: u32, at: u32) -> bool {
    (now.wrapping_sub(at) as i32) >= 0
}

/// How an attempt ended, in the simulator's words.
fn status_name(status: Status) -> &'static str {
    match status {
        Status::Running => "running",
        Status::Reached => "reached",
        Status::Unreachable => "unreachable",
        Status::Fault => "fault",
    }
}
