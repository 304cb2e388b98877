//! The closed loop: the firmware's ControlLoop driving the simulated robot through its devices.
//!
//! Where it sits: on top of everything else. A [`Simulation`] borrows the firmware's
//! [`ControlLoop`] (which may live in a `static`, built by the `const fn`
//! [`ControlLoop::empty`]) and owns the real drivers — the SRF08 [`SonarRing`] over [`SimI2c`], two
//! [`HBridge`]es over [`SimPwm`] + [`SimPin`] paired in [`DiffDriveMotors`] behind the
//! firmware's [`MotorDrive`] — and a [`TruePose`] source. Every control period it calls
//! [`ControlLoop::step_profiled`] at the simulated time, tells an [`Observer`] what happened,
//! then advances the caller's [`SimCore`] to the next period. The firmware never sees the
//! world, only the devices.
//!
//! Attempts (§2.3): when the firmware reports `Reached` and attempts remain, the robot is put
//! back at the start ([`SimCore::reset_pose`]) and [`ControlLoop::begin_attempt`] starts the
//! next, improved attempt. The run ends after the last attempt reaches the goal, or when an
//! attempt ends `Unreachable`, `Fault`, or runs out of its simulated time (`Timeout`).
//!
//! This module is `no_std`, allocation-free and deterministic for a seed: all state is sized
//! at compile time, time is simulated (no wall clock), and the maths are the firmware's and
//! the simulator's own (`libm`), so the emulated Cortex-M4F computes the same path bit for bit
//! — compare [`PathDigest`]s. The chip builds the paper's scenario from constants with
//! [`paper_world`] and [`SimSetup::paper`]; the host builds any [`Scenario`] with
//! [`SimSetup::from_scenario`] and keeps every cycle with [`Recorder`] (`std` only).
//!
//! One concern per file: `setup.rs` (what a run is built from), `hardware.rs` (the
//! firmware's drivers over the simulated devices), `observe.rs` (cycle records, attempt and
//! run totals, observers, the path digest), this file (the loop itself), and on the host
//! `record.rs` (the [`Recorder`]) and `output.rs` (whole runs and their report, summary and
//! picture).
//!
//! ```
//! use core::cell::RefCell;
//! use firmware::control::ControlLoop;
//! use hal_sim::sim::{paper_world, AttemptEnd, PathDigest, SimSetup, Simulation};
//!
//! let world = paper_world().unwrap();
//! let setup = SimSetup { attempts: 1, max_time_us: 2_000_000, ..SimSetup::paper() };
//! let core = RefCell::new(setup.core(&world));
//! let mut control = Box::new(ControlLoop::<64, 64>::empty());
//! let mut sim = Simulation::new(&core, &mut control, &setup).unwrap();
//! let mut digest = PathDigest::new();
//! let summary = sim.run(&mut digest);
//! // Two simulated seconds are not enough to cross the room.
//! assert_eq!(summary.end, AttemptEnd::Timeout);
//! assert_eq!(digest.cycles(), 20);
//! ```
//!
//! [`Scenario`]: crate::scenario::Scenario
//! [`SonarRing`]: firmware::drivers::sonar::SonarRing
//! [`SimI2c`]: crate::devices::SimI2c
//! [`HBridge`]: firmware::drivers::motor::HBridge
//! [`SimPwm`]: crate::devices::SimPwm
//! [`SimPin`]: crate::devices::SimPin
//! [`DiffDriveMotors`]: firmware::drivers::motor::DiffDriveMotors
//! [`MotorDrive`]: firmware::control::MotorDrive
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod hardware;
mod observe;
#[cfg(feature = "std")]
mod output;
#[cfg(feature = "std")]
mod record;
mod setup;

pub use hardware::{SimBridge, SimDrive, SimHardware, SimRanger, SimRing, TruePose, hardware};
pub use observe::{AttemptEnd, AttemptSummary, CycleRecord, Observer, PathDigest, RunSummary};
#[cfg(feature = "std")]
pub use output::{
    RunOutput, StepTimer, run_digest, run_observed, run_recorded, run_recorded_with, run_timed,
};
#[cfg(feature = "std")]
pub use record::{AttemptLog, MemorySnapshot, PlanRecord, Recorder, Snapshot};
pub use setup::{PLANT_WHEEL_ACCEL_MPS2, SetupError, SimSetup, plant_for};

/// The paper's single-obstacle world (§III), [`crate::paper::world`]: a 12 m × 12 m room and
/// a 6 m × 0.5 m rectangle from (4, 7) at 0°. No allocation: the chip builds it from constants.
pub use crate::paper::world as paper_world;

use core::cell::RefCell;
use core::fmt;

use firmware::control::{ControlLoop, Drive, Event, Phase, Profiler, Status, StepReport};
use firmware::error::Error;
use firmware::geometry::Pose;

use crate::devices::SimCore;

/// Why a [`Simulation`] could not be built.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SimError {
    /// The setup is inconsistent.
    Setup(SetupError),
    /// The firmware refused to start (its error).
    Firmware(Error),
    /// No transducer answered on the bus.
    Sonar,
    /// A motor channel refused its safe state.
    Motor,
    /// The [`SimCore`] was borrowed elsewhere.
    Busy,
}

impl fmt::Display for SimError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SimError::Setup(e) => write!(f, "{e}"),
            SimError::Firmware(e) => write!(f, "firmware: {e}"),
            SimError::Sonar => write!(f, "sonar: no transducer answered on the bus"),
            SimError::Motor => write!(f, "motors: a channel refused its safe state"),
            SimError::Busy => write!(f, "simulation core is borrowed elsewhere"),
        }
    }
}

impl core::error::Error for SimError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            SimError::Setup(e) => Some(e),
            SimError::Firmware(e) => Some(e),
            _ => None,
        }
    }
}

impl From<SetupError> for SimError {
    fn from(e: SetupError) -> Self {
        SimError::Setup(e)
    }
}

/// The firmware's [`ControlLoop`] on a `W`×`H` grid, closed over the simulated robot.
///
/// The caller owns the [`SimCore`] (in a `RefCell`, shared with the devices) and the world it
/// borrows, and the control loop (reset for the setup by [`Simulation::new`]); the simulation
/// owns the drivers.
#[derive(Debug)]
pub struct Simulation<'a, 'w, 'm, const W: usize = 64, const H: usize = 64> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    control: &'a mut ControlLoop<W, H>,
    hw: SimHardware<'a, 'w, 'm>,
    start: Pose,
    attempts: u32,
    max_time_us: u64,
    period_us: u64,
    next_due_us: u64,
    collisions_before: u32,
    current: AttemptSummary,
    last_plan: Option<u32>,
    total_cycles: u64,
    max_sweeps: u32,
    finished: Option<AttemptEnd>,
}

impl<'a, 'w, 'm, const W: usize, const H: usize> Simulation<'a, 'w, 'm, W, H> {
    /// Builds the drivers over `core`'s devices (the sonar ring configured, the motors in
    /// their safe state) and resets `control` in place for `setup` ([`ControlLoop::reset`]),
    /// first attempt starting now.
    ///
    /// # Errors
    /// [`SimError::Setup`] for an inconsistent setup, [`SimError::Firmware`] if the loop
    /// refuses to start, [`SimError::Sonar`] / [`SimError::Motor`] if a driver cannot start.
    pub fn new(
        core: &'a RefCell<SimCore<'w, 'm>>,
        control: &'a mut ControlLoop<W, H>,
        setup: &SimSetup,
    ) -> Result<Self, SimError> {
        setup.validate()?;
        let cfg = setup.config;
        control.reset(cfg, setup.goal).map_err(SimError::Firmware)?;
        let hw = hardware(core, &cfg)?;
        let (now, collisions) =
            core.try_borrow().map(|c| (c.time_us(), c.collisions())).map_err(|_| SimError::Busy)?;
        Ok(Self {
            core,
            control,
            hw,
            start: setup.start,
            attempts: setup.attempts,
            max_time_us: setup.max_time_us,
            period_us: cfg.period_us(),
            next_due_us: now,
            collisions_before: collisions,
            current: AttemptSummary::new(1, now),
            last_plan: None,
            total_cycles: 0,
            max_sweeps: 0,
            finished: None,
        })
    }

    /// The firmware's control loop (grid, scan, last plan, path memory, stats).
    pub fn control(&self) -> &ControlLoop<W, H> {
        self.control
    }

    /// The simulation core the devices share.
    pub fn core(&self) -> &'a RefCell<SimCore<'w, 'm>> {
        self.core
    }

    /// The running (or last) attempt's totals.
    pub fn attempt(&self) -> &AttemptSummary {
        &self.current
    }

    /// How the run ended, once it has.
    pub fn finished(&self) -> Option<AttemptEnd> {
        self.finished
    }

    /// Most cycles a whole run can take: every attempt to its time limit, plus one.
    pub fn max_cycles(&self) -> u64 {
        let per_attempt = self.max_time_us / self.period_us.max(1) + 2;
        per_attempt.saturating_mul(u64::from(self.attempts))
    }

    /// Runs to the end; `observer` is told every cycle and every attempt's end.
    pub fn run<O: Observer<W, H>>(&mut self, observer: &mut O) -> RunSummary {
        self.run_profiled(observer, &mut ())
    }

    /// [`run`](Self::run), with `profiler` told each phase of every firmware step.
    pub fn run_profiled<O: Observer<W, H>, F: Profiler>(
        &mut self,
        observer: &mut O,
        profiler: &mut F,
    ) -> RunSummary {
        for _ in 0..self.max_cycles() {
            if !self.step(observer, profiler) {
                break;
            }
        }
        if self.finished.is_none() {
            // Unreachable by construction (every attempt times out first); stay total.
            self.end_attempt(AttemptEnd::Timeout, observer);
            self.finished = Some(AttemptEnd::Timeout);
        }
        self.summary()
    }

    /// The run's totals so far.
    pub fn summary(&self) -> RunSummary {
        let (time_us, collisions) =
            self.core.try_borrow().map(|c| (c.time_us(), c.collisions())).unwrap_or((0, 0));
        RunSummary {
            end: self.finished.unwrap_or(AttemptEnd::Timeout),
            attempts: self.current.attempt,
            cycles: self.total_cycles,
            time_us,
            collisions,
            max_sweeps: self.max_sweeps,
        }
    }

    /// One control cycle: the firmware's step at the simulated time, the observer told, the
    /// next attempt started or the run ended, and simulated time advanced to the next
    /// period. Returns whether the run goes on.
    pub fn step<O: Observer<W, H>, F: Profiler>(
        &mut self,
        observer: &mut O,
        profiler: &mut F,
    ) -> bool {
        if self.finished.is_some() {
            return false;
        }
        let Ok((now, pose)) = self.core.try_borrow().map(|c| (c.time_us(), c.pose())) else {
            self.finish(AttemptEnd::Fault, observer);
            return false;
        };
        self.current.cycles += 1;
        self.total_cycles += 1;
        let report = self.firmware_step(now, profiler);
        let record = self.count(now, pose, report);
        observer.on_cycle(&record, self.control);
        if !self.end_of_cycle(now, report.status, observer) {
            return false;
        }
        if let Ok(mut core) = self.core.try_borrow_mut() {
            let dt = self.next_due_us.saturating_sub(core.time_us());
            core.advance(dt);
        }
        true
    }

    /// The firmware's step at `now`; a step that fails is reported as a fault, at rest.
    fn firmware_step<F: Profiler>(&mut self, now: u64, profiler: &mut F) -> StepReport {
        match self.control.step_profiled(now, &mut self.hw, profiler) {
            Ok(r) => r,
            Err(e) => {
                log::warn!("firmware step failed: {e}");
                StepReport {
                    phase: Phase::Idle,
                    sweeps: 0,
                    status: Status::Fault,
                    overrun: false,
                    event: Event::None,
                    cycle: self.current.cycles,
                    left_mps: 0.0,
                    right_mps: 0.0,
                }
            }
        }
    }

    /// Adds the step's collisions, sweeps, overruns, too-close stops and plans to the
    /// attempt's totals; the cycle's record.
    fn count(&mut self, now: u64, pose: Pose, report: StepReport) -> CycleRecord {
        let collisions = self
            .core
            .try_borrow()
            .map(|c| c.collisions().saturating_sub(self.collisions_before))
            .unwrap_or(self.current.collisions);
        let c = &mut self.current;
        c.end_us = now;
        c.collisions = collisions;
        c.max_sweeps = c.max_sweeps.max(report.sweeps);
        c.total_sweeps += u64::from(report.sweeps);
        c.overruns += u32::from(report.overrun);
        c.too_close_stops += u32::from(report.event == Event::TooClose);
        // From the plan view, not the events: a step reports one event, and a plan set up
        // in the cycle of a too-close stop would go uncounted.
        let plan = self.control.last_plan().map(|v| v.index);
        if plan.is_some() && plan != self.last_plan {
            c.plans += 1;
        }
        self.last_plan = plan;
        self.max_sweeps = self.max_sweeps.max(report.sweeps);
        CycleRecord { attempt: c.attempt, cycle: c.cycles, time_us: now, pose, report, collisions }
    }

    /// Schedules the next period and ends the attempt if the firmware says so or its time is
    /// up: on to the next attempt after a reached goal with attempts left, else the run ends.
    /// Returns whether the run goes on.
    fn end_of_cycle<O: Observer<W, H>>(
        &mut self,
        now: u64,
        status: Status,
        observer: &mut O,
    ) -> bool {
        let ended = match status {
            Status::Running => None,
            Status::Reached => Some(AttemptEnd::Reached),
            Status::Unreachable => Some(AttemptEnd::Unreachable),
            Status::Fault => Some(AttemptEnd::Fault),
        };
        self.next_due_us = self.next_due_us.saturating_add(self.period_us);
        // An attempt of max_time T steps at t ∈ [0, T): T · rate cycles at most.
        let timed_out = self.next_due_us.saturating_sub(self.current.start_us) >= self.max_time_us;
        match ended {
            Some(AttemptEnd::Reached) if self.current.attempt < self.attempts => {
                self.end_attempt(AttemptEnd::Reached, observer);
                if !self.next_attempt(now) {
                    self.finished = Some(AttemptEnd::Fault);
                    return false;
                }
                true
            }
            Some(end) => {
                self.finish(end, observer);
                false
            }
            None if timed_out => {
                let _ = self.hw.drive.stop();
                self.finish(AttemptEnd::Timeout, observer);
                false
            }
            None => true,
        }
    }

    fn end_attempt<O: Observer<W, H>>(&mut self, end: AttemptEnd, observer: &mut O) {
        self.current.end = Some(end);
        observer.on_attempt_end(&self.current, self.control);
    }

    fn finish<O: Observer<W, H>>(&mut self, end: AttemptEnd, observer: &mut O) {
        self.end_attempt(end, observer);
        self.finished = Some(end);
    }

    /// Puts the robot back at the start and lets the firmware improve its path (§2.3).
    fn next_attempt(&mut self, now: u64) -> bool {
        let Ok(mut core) = self.core.try_borrow_mut() else { return false };
        core.reset_pose(self.start);
        self.collisions_before = core.collisions();
        drop(core);
        if let Err(e) = self.control.begin_attempt(now) {
            log::warn!("firmware refused a new attempt: {e}");
            return false;
        }
        let attempt = self.current.attempt + 1;
        self.last_plan = None;
        // The new attempt's first step is one period from now.
        self.current = AttemptSummary::new(attempt, self.next_due_us);
        true
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;
    use firmware::drivers::sonar::Reading;

    #[test]
    fn a_short_run_times_out_on_schedule_and_is_repeatable() {
        let w = paper_world().unwrap_or_else(|e| panic!("{e}"));
        let setup = SimSetup { attempts: 1, max_time_us: 3_000_000, ..SimSetup::paper() };
        let run = || run_digest(&w, &setup).unwrap_or_else(|e| panic!("{e}"));
        let (a, da) = run();
        let (b, db) = run();
        assert_eq!(a.end, AttemptEnd::Timeout);
        assert_eq!(a.cycles, 30);
        assert_eq!(a.time_us, 2_900_000);
        assert_eq!(da, db);
        assert_eq!(a, b);
    }

    #[test]
    fn a_smaller_ring_is_fired_through_the_same_driver() {
        let w = paper_world().unwrap_or_else(|e| panic!("{e}"));
        let mut setup = SimSetup { attempts: 1, max_time_us: 2_000_000, ..SimSetup::paper() };
        setup.config.sonar_count = 8;
        setup.config.sonar_groups = 2;
        setup.sonar.count = 8;
        let core = RefCell::new(setup.core(&w));
        let mut control = ControlLoop::<64, 64>::empty();
        let mut sim =
            Simulation::new(&core, &mut control, &setup).unwrap_or_else(|e| panic!("{e}"));
        sim.run(&mut ());
        let scan = sim.control().scan();
        assert_eq!(scan.len(), 8);
        assert!(scan.is_complete(), "every transducer of the ring reported");
        assert!((0..8).all(|k| scan.sample(k).is_some_and(|s| s.reading != Reading::Invalid)));
    }
}
