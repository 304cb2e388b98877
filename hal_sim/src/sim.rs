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
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::cell::RefCell;
use core::fmt;

use firmware::config::{Config, ConfigError, MAX_SONARS};
use firmware::control::{
    ControlLoop, Drive, Event, Hardware, MotorDrive, Phase, PoseSource, Profiler, Ranger, Status,
    StepReport,
};
use firmware::drivers::motor::{DiffDriveMotors, HBridge};
use firmware::drivers::sonar::{MAX_RANGING_TIME_US, Reading, SonarConfig, SonarRing};
use firmware::error::Error;
use firmware::geometry::{Pose, Vec2};

use crate::devices::{BridgePin, Side, SimCore, SimI2c, SimPin, SimPwm};
use crate::paper;
use crate::robot::DiffDrive;
use crate::sonar::SonarModel;
use crate::world::World;

/// Wheel acceleration limit of the simulated plant, m/s²: at least the firmware's
/// `max_accel_mps2`, so every command it gives can be followed.
pub const PLANT_WHEEL_ACCEL_MPS2: f32 = 1.0;

/// Everything a [`Simulation`] is built from: the firmware's configuration, the simulated
/// robot and sonar, start, goal and run limits. [`SimSetup::validate`] checks that the
/// firmware and the plant agree on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSetup {
    /// The firmware's configuration.
    pub config: Config,
    /// The simulated robot's geometry and limits.
    pub drive: DiffDrive,
    /// The simulated sonar ring.
    pub sonar: SonarModel,
    /// Start pose of every attempt.
    pub start: Pose,
    /// The goal.
    pub goal: Vec2,
    /// First attempt plus improved attempts, ≥ 1.
    pub attempts: u32,
    /// Simulated time limit of one attempt, µs.
    pub max_time_us: u64,
    /// Seed of the sonar's noise and dropouts.
    pub seed: u64,
}

/// Why a [`SimSetup`] cannot run, naming the setting (a scenario key where there is one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetupError {
    /// The firmware refused its configuration.
    Config(ConfigError),
    /// The simulated robot is invalid (`robot.*`).
    Drive(crate::robot::DriveError),
    /// The simulated sonar is invalid (`sonar.*`).
    Sonar(crate::sonar::SonarError),
    /// The firmware and the plant disagree on this setting.
    Mismatch(&'static str),
    /// `run.rate_hz` is not a whole number of hertz in 1..=1000.
    Rate,
    /// The control period is shorter than the sonar's ranging time, so no reading would
    /// ever be ready (`run.rate_hz`).
    RateTooHighForSonar,
    /// `run.attempts` is 0.
    Attempts,
    /// `run.max_time` is not above zero.
    MaxTime,
}

impl SetupError {
    /// The scenario key (or firmware config field) at fault.
    pub fn field(&self) -> &'static str {
        match self {
            SetupError::Config(e) => e.field(),
            SetupError::Drive(_) => "robot",
            SetupError::Sonar(_) => "sonar",
            SetupError::Mismatch(f) => f,
            SetupError::Rate | SetupError::RateTooHighForSonar => "run.rate_hz",
            SetupError::Attempts => "run.attempts",
            SetupError::MaxTime => "run.max_time",
        }
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupError::Config(e) => write!(f, "{}: the firmware refuses it ({e})", e.field()),
            SetupError::Drive(e) => write!(f, "robot: {e}"),
            SetupError::Sonar(e) => write!(f, "sonar: {e}"),
            SetupError::Mismatch(field) => {
                write!(f, "{field}: the firmware's value differs from the simulated robot's")
            }
            SetupError::Rate => write!(f, "run.rate_hz: must be a whole number of Hz in 1..=1000"),
            SetupError::RateTooHighForSonar => write!(
                f,
                "run.rate_hz: the control period must be at least the sonar's ranging time \
                 ({} ms), so at most {} Hz",
                MAX_RANGING_TIME_US / 1000,
                1_000_000 / MAX_RANGING_TIME_US
            ),
            SetupError::Attempts => write!(f, "run.attempts: must be at least 1"),
            SetupError::MaxTime => write!(f, "run.max_time: must be above zero"),
        }
    }
}

impl core::error::Error for SetupError {}

/// The paper's single-obstacle world (§III), [`crate::paper::world`]: a 12 m × 12 m room and
/// a 6 m × 0.5 m rectangle from (4, 7) at 0°. No allocation: the chip builds it from constants.
pub use crate::paper::world as paper_world;

impl SimSetup {
    /// The paper's scenario (§III) from constants: start, goal, δ and top speed of
    /// [`crate::paper`]; the firmware's default sonar ring (16 sonars of ε = 3 m and 25°, no
    /// noise) and rate (10 Hz); 3 attempts of at most 600 s, seed 1 — the same run as
    /// `scenarios/paper-single-obstacle.toml` and `ehpf-sim run` without a file.
    pub fn paper() -> Self {
        let config = Config::default();
        let (radius, speed) = (paper::ROBOT_RADIUS_M, paper::MAX_SPEED_MPS);
        Self {
            config: Config {
                robot_radius_m: radius,
                sonar_mount_radius_m: radius,
                max_speed_mps: speed,
                max_wheel_speed_mps: speed,
                ..config
            },
            drive: DiffDrive {
                wheel_base_m: config.wheel_base_m,
                radius_m: radius,
                max_wheel_speed_mps: speed,
                max_wheel_accel_mps2: PLANT_WHEEL_ACCEL_MPS2,
            },
            sonar: SonarModel {
                count: config.sonar_count,
                range_m: config.sonar_range_m,
                beam_rad: config.sonar_beam_rad,
                mount_radius_m: radius,
                ..SonarModel::default()
            },
            start: paper::START,
            goal: paper::GOAL,
            attempts: 3,
            max_time_us: 600_000_000,
            seed: 1,
        }
    }

    /// Checks the firmware's configuration, the plant, and that both describe the same robot
    /// (radius, sonar ring, wheel base and speed; the plant's acceleration at least the
    /// firmware's); the error names the first setting at fault.
    ///
    /// # Errors
    /// The first [`SetupError`] found.
    pub fn validate(&self) -> Result<(), SetupError> {
        let (c, d, s) = (&self.config, &self.drive, &self.sonar);
        c.validate().map_err(SetupError::Config)?;
        d.validate().map_err(SetupError::Drive)?;
        s.validate().map_err(SetupError::Sonar)?;
        let same = |a: f32, b: f32| (a - b).abs() <= 1e-6 * a.abs().max(1.0);
        let checks = [
            (same(c.robot_radius_m, d.radius_m), "robot.radius"),
            (c.sonar_count == s.count, "sonar.count"),
            (same(c.sonar_range_m, s.range_m), "sonar.range"),
            (same(c.sonar_beam_rad, s.beam_rad), "sonar.beam"),
            (same(c.sonar_mount_radius_m, s.mount_radius_m), "sonar mount radius"),
            (same(c.wheel_base_m, d.wheel_base_m), "wheel base"),
            (same(c.max_wheel_speed_mps, d.max_wheel_speed_mps), "robot.max_speed"),
            (c.max_accel_mps2 <= d.max_wheel_accel_mps2, "wheel acceleration"),
        ];
        if let Some((_, field)) = checks.iter().find(|(ok, _)| !ok) {
            return Err(SetupError::Mismatch(field));
        }
        if c.period_us() < u64::from(s.ranging_time_us.max(MAX_RANGING_TIME_US)) {
            return Err(SetupError::RateTooHighForSonar);
        }
        if self.attempts == 0 {
            return Err(SetupError::Attempts);
        }
        if self.max_time_us == 0 {
            return Err(SetupError::MaxTime);
        }
        Ok(())
    }

    /// The simulation core for this setup in `world`: the robot at the start, time 0.
    pub fn core<'w, 'm>(&self, world: &'w World<'m>) -> SimCore<'w, 'm> {
        SimCore::new(world, self.drive, self.sonar, self.start, self.seed)
    }
}

/// The true pose from the simulator, as the firmware's [`PoseSource`] (perfect localisation).
#[derive(Debug)]
pub struct TruePose<'a, 'w, 'm> {
    core: &'a RefCell<SimCore<'w, 'm>>,
    last: Pose,
}

impl<'a, 'w, 'm> TruePose<'a, 'w, 'm> {
    /// The pose of the robot in `core`.
    pub fn new(core: &'a RefCell<SimCore<'w, 'm>>) -> Self {
        let last = core.try_borrow().map(|c| c.pose()).unwrap_or(Pose::new(0.0, 0.0, 0.0));
        Self { core, last }
    }
}

impl PoseSource for TruePose<'_, '_, '_> {
    fn pose(&mut self) -> Pose {
        if let Ok(c) = self.core.try_borrow() {
            self.last = c.pose();
        }
        self.last
    }
}

/// The SRF08 driver for the simulated bus, sized for the largest ring.
pub type SimRing<'a, 'w, 'm> = SonarRing<SimI2c<'a, 'w, 'm>, MAX_SONARS>;

/// The ring as the firmware's [`Ranger`]. A full ring of [`MAX_SONARS`] goes through the
/// firmware's own adapter; a smaller ring (the driver's size is a const generic) is fired and
/// polled transducer by transducer through the same driver, with the same groups
/// (`k % groups`) and the same rule: a fault or a reading not ready is `Invalid`.
#[derive(Debug)]
pub struct SimRanger<'a, 'w, 'm> {
    ring: SimRing<'a, 'w, 'm>,
    count: usize,
    groups: usize,
}

impl<'a, 'w, 'm> SimRanger<'a, 'w, 'm> {
    fn members(&self, group: usize) -> impl Iterator<Item = usize> + use<> {
        let start = if group < self.groups { group } else { self.count };
        (start..self.count).step_by(self.groups.max(1))
    }

    fn is_full(&self) -> bool {
        self.count == MAX_SONARS && self.ring.groups() == self.groups
    }

    /// The driver (fault counts, configuration).
    pub fn ring(&self) -> &SimRing<'a, 'w, 'm> {
        &self.ring
    }
}

impl Ranger for SimRanger<'_, '_, '_> {
    fn groups(&self) -> usize {
        self.groups
    }

    fn fire(&mut self, group: usize) {
        if self.is_full() {
            Ranger::fire(&mut self.ring, group);
            return;
        }
        for k in self.members(group) {
            let _ = self.ring.start_ranging(k);
        }
    }

    fn collect(&mut self, group: usize, out: &mut [Reading]) {
        if self.is_full() {
            Ranger::collect(&mut self.ring, group, out);
            return;
        }
        out.fill(Reading::Invalid);
        for (slot, k) in out.iter_mut().zip(self.members(group)) {
            *slot = match self.ring.poll(k) {
                Ok(Some(r)) => r,
                _ => Reading::Invalid,
            };
        }
    }
}

/// One simulated H-bridge channel.
pub type SimBridge<'a, 'w, 'm> =
    HBridge<SimPwm<'a, 'w, 'm>, SimPin<'a, 'w, 'm>, SimPin<'a, 'w, 'm>>;

/// The simulated wheels as the firmware's [`Drive`].
pub type SimDrive<'a, 'w, 'm> = MotorDrive<SimBridge<'a, 'w, 'm>, SimBridge<'a, 'w, 'm>>;

/// The firmware's view of the simulated robot.
pub type SimHardware<'a, 'w, 'm> =
    Hardware<SimRanger<'a, 'w, 'm>, SimDrive<'a, 'w, 'm>, TruePose<'a, 'w, 'm>>;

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

impl core::error::Error for SimError {}

impl From<SetupError> for SimError {
    fn from(e: SetupError) -> Self {
        SimError::Setup(e)
    }
}

/// How one attempt ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttemptEnd {
    /// The firmware reached the goal (Step 5).
    Reached,
    /// The firmware decided the goal cannot be reached.
    Unreachable,
    /// The attempt used up its simulated time.
    Timeout,
    /// The firmware faulted (a motor error).
    Fault,
}

impl AttemptEnd {
    /// The DESIGN.md status name: `reached`, `unreachable`, `timeout` or `fault`.
    pub fn as_str(self) -> &'static str {
        match self {
            AttemptEnd::Reached => "reached",
            AttemptEnd::Unreachable => "unreachable",
            AttemptEnd::Timeout => "timeout",
            AttemptEnd::Fault => "fault",
        }
    }
}

/// One control cycle as the simulation saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRecord {
    /// Attempt, from 1.
    pub attempt: u32,
    /// Cycle within the attempt, from 1.
    pub cycle: u32,
    /// Simulated time of the step since the run began, µs.
    pub time_us: u64,
    /// The robot's true pose when the step began.
    pub pose: Pose,
    /// What the firmware reported (phase, sweeps, status, event, wheel commands).
    pub report: StepReport,
    /// Collisions in this attempt so far.
    pub collisions: u32,
}

/// One attempt's totals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttemptSummary {
    /// Attempt, from 1.
    pub attempt: u32,
    /// How it ended (`None` while it runs).
    pub end: Option<AttemptEnd>,
    /// Simulated time it began, µs since the run began.
    pub start_us: u64,
    /// Simulated time of its last step, µs since the run began.
    pub end_us: u64,
    /// Control cycles.
    pub cycles: u32,
    /// Collisions the simulator stopped.
    pub collisions: u32,
    /// Most SOR sweeps in one cycle.
    pub max_sweeps: u32,
    /// SOR sweeps in all.
    pub total_sweeps: u64,
    /// Steps the firmware counted as late.
    pub overruns: u32,
    /// Too-close stops (Step 3's note).
    pub too_close_stops: u32,
    /// Plans set up.
    pub plans: u32,
}

impl AttemptSummary {
    const fn new(attempt: u32, start_us: u64) -> Self {
        Self {
            attempt,
            end: None,
            start_us,
            end_us: start_us,
            cycles: 0,
            collisions: 0,
            max_sweeps: 0,
            total_sweeps: 0,
            overruns: 0,
            too_close_stops: 0,
            plans: 0,
        }
    }

    /// Simulated duration, seconds.
    pub fn sim_time_s(&self) -> f64 {
        self.end_us.saturating_sub(self.start_us) as f64 * 1e-6
    }
}

/// How the whole run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    /// How the last attempt ended.
    pub end: AttemptEnd,
    /// Attempts run.
    pub attempts: u32,
    /// Control cycles over all attempts.
    pub cycles: u64,
    /// Simulated time at the end, µs.
    pub time_us: u64,
    /// Collisions over all attempts.
    pub collisions: u32,
    /// Most SOR sweeps in one cycle over all attempts.
    pub max_sweeps: u32,
}

/// Told everything a [`Simulation`] does; the chip keeps little, the host everything.
pub trait Observer<const W: usize, const H: usize> {
    /// After each control cycle; `control` shows the firmware's grid, scan and last plan.
    fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
        let _ = (record, control);
    }

    /// When an attempt ends (before the next one starts).
    fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<W, H>) {
        let _ = (summary, control);
    }
}

impl<const W: usize, const H: usize> Observer<W, H> for () {}

/// A fingerprint of the driven path: FNV-1a over the f32 bits of every cycle's pose and the
/// end of every attempt. Equal digests on host and chip mean the same path bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathDigest {
    hash: u64,
    cycles: u64,
}

impl Default for PathDigest {
    fn default() -> Self {
        Self::new()
    }
}

impl PathDigest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// An empty digest.
    pub const fn new() -> Self {
        Self { hash: Self::OFFSET, cycles: 0 }
    }

    fn eat(&mut self, word: u32) {
        for b in word.to_le_bytes() {
            self.hash ^= u64::from(b);
            self.hash = self.hash.wrapping_mul(Self::PRIME);
        }
    }

    /// Adds one pose.
    pub fn add_pose(&mut self, pose: Pose) {
        self.eat(pose.position.x.to_bits());
        self.eat(pose.position.y.to_bits());
        self.eat(pose.heading_rad.to_bits());
        self.cycles += 1;
    }

    /// The hash so far.
    pub fn value(&self) -> u64 {
        self.hash
    }

    /// Poses added.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
}

impl<const W: usize, const H: usize> Observer<W, H> for PathDigest {
    fn on_cycle(&mut self, record: &CycleRecord, _: &ControlLoop<W, H>) {
        self.add_pose(record.pose);
    }

    fn on_attempt_end(&mut self, summary: &AttemptSummary, _: &ControlLoop<W, H>) {
        self.eat(summary.attempt);
        self.eat(summary.end.map_or(0, |e| e as u32 + 1));
    }
}

/// Forwards to two observers in turn.
impl<const W: usize, const H: usize, A: Observer<W, H>, B: Observer<W, H>> Observer<W, H>
    for (A, B)
{
    fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
        self.0.on_cycle(record, control);
        self.1.on_cycle(record, control);
    }

    fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<W, H>) {
        self.0.on_attempt_end(summary, control);
        self.1.on_attempt_end(summary, control);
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
        let ring_cfg = SonarConfig {
            max_range_m: cfg.sonar_range_m,
            groups: cfg.sonar_groups,
            ..SonarConfig::default()
        };
        let ring = SimRing::new(SimI2c::new(core), ring_cfg).map_err(|_| SimError::Sonar)?;
        let bridge = |side| {
            HBridge::new(
                SimPwm::new(core, side),
                SimPin::new(core, side, BridgePin::In1),
                SimPin::new(core, side, BridgePin::In2),
            )
            .map_err(|_| SimError::Motor)
        };
        let motors = DiffDriveMotors::new(bridge(Side::Left)?, bridge(Side::Right)?);
        let hw = Hardware {
            ranger: SimRanger { ring, count: cfg.sonar_count, groups: cfg.sonar_groups },
            drive: MotorDrive::new(motors, cfg.max_wheel_speed_mps),
            pose: TruePose::new(core),
        };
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
        let report = match self.control.step_profiled(now, &mut self.hw, profiler) {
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
        };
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
        let record = CycleRecord {
            attempt: c.attempt,
            cycle: c.cycles,
            time_us: now,
            pose,
            report,
            collisions,
        };
        observer.on_cycle(&record, self.control);

        let ended = match report.status {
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
            }
            Some(end) => {
                self.finish(end, observer);
                return false;
            }
            None if timed_out => {
                let _ = self.hw.drive.stop();
                self.finish(AttemptEnd::Timeout, observer);
                return false;
            }
            None => {}
        }
        if let Ok(mut core) = self.core.try_borrow_mut() {
            let dt = self.next_due_us.saturating_sub(core.time_us());
            core.advance(dt);
        }
        true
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

#[cfg(feature = "std")]
pub use host::*;

/// The host side: scenarios, recording everything, and the run report.
#[cfg(feature = "std")]
mod host {
    use super::*;
    use crate::report::{self, AttemptReport, Outcome, RunReport};
    use crate::scenario::Scenario;
    use crate::svg;
    use firmware::grid::CellKind;
    use firmware::planner::PlanCase;

    impl SimSetup {
        /// The setup of `scenario`: the firmware's configuration from its robot, sonar and
        /// rate (every other firmware setting at its default), and a plant that agrees with
        /// it — δ for the body and the sonar mount, `robot.max_speed` as the wheel speed
        /// limit, the firmware's wheel base, [`PLANT_WHEEL_ACCEL_MPS2`].
        ///
        /// # Errors
        /// A [`SetupError`] naming the scenario key at fault (`run.rate_hz` not a whole
        /// number or faster than the sonar, a robot the firmware cannot plan for).
        pub fn from_scenario(scenario: &Scenario) -> Result<Self, SetupError> {
            let (r, s, run) = (&scenario.robot, &scenario.sonar, &scenario.run);
            let rate = run.rate_hz;
            if !((1.0..=1000.0).contains(&rate) && rate.fract() == 0.0) {
                return Err(SetupError::Rate);
            }
            let base = Config::default();
            let config = Config {
                robot_radius_m: r.radius_m,
                sonar_count: s.count,
                sonar_mount_radius_m: r.radius_m,
                sonar_beam_rad: s.beam_rad,
                sonar_range_m: s.range_m,
                rate_hz: rate as u32,
                max_speed_mps: r.max_speed_m_s,
                max_wheel_speed_mps: r.max_speed_m_s,
                ..base
            };
            let setup = Self {
                config,
                drive: DiffDrive {
                    wheel_base_m: config.wheel_base_m,
                    radius_m: r.radius_m,
                    max_wheel_speed_mps: r.max_speed_m_s,
                    max_wheel_accel_mps2: PLANT_WHEEL_ACCEL_MPS2.max(config.max_accel_mps2),
                },
                sonar: SonarModel {
                    count: s.count,
                    range_m: s.range_m,
                    beam_rad: s.beam_rad,
                    noise_m: s.noise_m,
                    dropout: s.dropout,
                    mount_radius_m: r.radius_m,
                    ..SonarModel::default()
                },
                start: r.start,
                goal: r.goal,
                attempts: run.attempts,
                max_time_us: (f64::from(run.max_time_s) * 1e6).round() as u64,
                seed: run.seed,
            };
            setup.validate()?;
            Ok(setup)
        }
    }

    /// A plan as the recorder keeps it (for pictures and the loop tests), as the firmware's
    /// plan view shows it at the end of a cycle.
    #[derive(Clone, Debug, PartialEq)]
    pub struct PlanRecord {
        /// Cycle of the attempt in which it was set up.
        pub cycle: u32,
        /// Plan number within the attempt, from 1.
        pub index: u32,
        /// q_s.
        pub start: Vec2,
        /// q_p.
        pub target: Vec2,
        /// The goal or regional goal it aimed at.
        pub aim: Vec2,
        /// Which case placed q_p.
        pub case: PlanCase,
        /// Whether it followed a too-close stop.
        pub after_too_close: bool,
        /// SOR sweeps it has taken so far.
        pub sweeps: u32,
        /// Cycle of the attempt in which its segment was traced (`None` until then).
        pub traced_cycle: Option<u32>,
    }

    /// What the firmware saw and solved at one planning step, for a picture.
    #[derive(Clone, Debug, PartialEq)]
    pub struct Snapshot {
        /// Attempt, from 1.
        pub attempt: u32,
        /// The plan.
        pub plan: PlanRecord,
        /// Pose when the segment was traced.
        pub pose: Pose,
        /// Sonar rays, angle relative to `pose`'s heading and range from the centre
        /// (`None` = no echo), as [`svg::Picture::sonar_rays`] takes them.
        pub rays: Vec<(f32, Option<f32>)>,
        /// Lower-left corner of grid cell (0, 0).
        pub origin: Vec2,
        /// Cell size, metres.
        pub cell_m: f32,
        /// Columns.
        pub width: usize,
        /// Rows.
        pub height: usize,
        /// Cell kinds, row 0 at the bottom.
        pub kinds: Vec<svg::CellKind>,
        /// Potentials of the solved field; NaN on walls.
        pub potentials: Vec<f32>,
        /// The streamline q_s → q_p.
        pub streamline: Vec<Vec2>,
    }

    /// Everything recorded of one attempt.
    #[derive(Clone, Debug, Default, PartialEq)]
    pub struct AttemptLog {
        /// Totals, once the attempt has ended.
        pub summary: Option<AttemptSummary>,
        /// Every cycle.
        pub cycles: Vec<CycleRecord>,
        /// Every plan.
        pub plans: Vec<PlanRecord>,
        /// Snapshots of the chosen planning steps.
        pub snapshots: Vec<Snapshot>,
        /// What §2.3 changed in the stored path to make this attempt's route (attempts after
        /// the first).
        pub improve: Option<firmware::improve::ImproveReport>,
    }

    impl AttemptLog {
        /// The driven path: the pose's position at every cycle.
        pub fn path(&self) -> Vec<Vec2> {
            self.cycles.iter().map(|c| c.pose.position).collect()
        }
    }

    /// An [`Observer`] that keeps every cycle, every plan, and full snapshots (grid, field,
    /// rays, streamline) of the chosen planning steps.
    #[derive(Clone, Debug, Default)]
    pub struct Recorder {
        /// One log per attempt, in order.
        pub attempts: Vec<AttemptLog>,
        /// Plan numbers (within an attempt) to snapshot, in attempt 1 only.
        pub snapshot_plans: Vec<u32>,
        /// Also snapshot the first wall-case (Step 4) plan of attempt 1.
        pub snapshot_first_wall: bool,
    }

    impl Recorder {
        /// A recorder that snapshots plans 1 and 3 and the first wall-case plan of attempt 1.
        pub fn new() -> Self {
            Self { attempts: Vec::new(), snapshot_plans: vec![1, 3], snapshot_first_wall: true }
        }

        /// Index of `attempt`'s log, creating logs up to it.
        fn ensure(&mut self, attempt: u32) -> usize {
            let i = attempt.saturating_sub(1) as usize;
            if self.attempts.len() <= i {
                self.attempts.resize_with(i + 1, AttemptLog::default);
            }
            i
        }
    }

    fn snapshot<const W: usize, const H: usize>(
        attempt: u32,
        plan: PlanRecord,
        pose: Pose,
        control: &ControlLoop<W, H>,
    ) -> Snapshot {
        let grid = control.grid();
        let mut kinds = Vec::with_capacity(W * H);
        let mut potentials = Vec::with_capacity(W * H);
        for (krow, prow) in grid.kinds().iter().zip(grid.potentials().iter()) {
            for (k, v) in krow.iter().zip(prow.iter()) {
                kinds.push(match k {
                    CellKind::Unknown => svg::CellKind::Unknown,
                    CellKind::Free => svg::CellKind::Free,
                    CellKind::Obstacle => svg::CellKind::Obstacle,
                    CellKind::Fixed if *v >= 0.5 => svg::CellKind::Source,
                    CellKind::Fixed => svg::CellKind::Sink,
                });
                potentials.push(if k.is_wall() { f32::NAN } else { *v });
            }
        }
        let scan = control.scan();
        let rays = (0..scan.len())
            .filter_map(|k| {
                let s = scan.sample(k)?;
                let rel = firmware::geometry::wrap_angle(scan.axis_rad(k)? - pose.heading_rad);
                match s.reading {
                    Reading::Range(r) => Some((rel, Some(r + scan.mount_radius_m()))),
                    Reading::NoEcho => Some((rel, None)),
                    Reading::Invalid => None,
                }
            })
            .collect();
        let streamline = control.last_plan().map(|v| v.points.to_vec()).unwrap_or_default();
        Snapshot {
            attempt,
            plan,
            pose,
            rays,
            origin: grid.origin(),
            cell_m: grid.cell_m(),
            width: W,
            height: H,
            kinds,
            potentials,
            streamline,
        }
    }

    impl<const W: usize, const H: usize> Observer<W, H> for Recorder {
        fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
            let attempt = record.attempt;
            let i = self.ensure(attempt);
            let (snapshot_plans, first_wall) = (&self.snapshot_plans, self.snapshot_first_wall);
            let Some(log) = self.attempts.get_mut(i) else { return };
            if record.cycle == 1 && attempt > 1 {
                log.improve = Some(*control.improve_report());
            }
            log.cycles.push(*record);
            // Plans are read from the firmware's plan view at the end of each cycle (a step
            // can set a plan up and trace it at once, and reports one event of the two).
            let Some(view) = control.last_plan() else { return };
            if log.plans.last().is_none_or(|p| p.index != view.index) {
                log.plans.push(PlanRecord {
                    cycle: record.cycle,
                    index: view.index,
                    start: view.start,
                    target: view.target,
                    aim: view.aim,
                    case: view.case,
                    after_too_close: view.after_too_close,
                    sweeps: 0,
                    traced_cycle: None,
                });
            }
            let had_wall = log.snapshots.iter().any(|s| s.plan.case == PlanCase::Wall);
            let Some(plan) = log.plans.last_mut() else { return };
            plan.sweeps = view.sweeps;
            if view.points.is_empty() || plan.traced_cycle.is_some() {
                return;
            }
            plan.traced_cycle = Some(record.cycle);
            let wanted = attempt == 1
                && (snapshot_plans.contains(&plan.index)
                    || (first_wall && plan.case == PlanCase::Wall && !had_wall));
            if wanted {
                let snap = snapshot(attempt, plan.clone(), record.pose, control);
                log.snapshots.push(snap);
            }
        }

        fn on_attempt_end(&mut self, summary: &AttemptSummary, _: &ControlLoop<W, H>) {
            let i = self.ensure(summary.attempt);
            if let Some(log) = self.attempts.get_mut(i) {
                log.summary = Some(*summary);
            }
        }
    }

    /// A finished run: its summary and everything recorded.
    #[derive(Debug)]
    pub struct RunOutput {
        /// The run's totals.
        pub summary: RunSummary,
        /// Every attempt's log.
        pub recorder: Recorder,
        /// The setup it ran.
        pub setup: SimSetup,
        /// The path digest (bit-for-bit identity of the driven path).
        pub digest: PathDigest,
        /// The firmware's per-plan sweep bound.
        pub max_sweeps_per_plan: u32,
    }

    impl RunOutput {
        /// The JSON run report (DESIGN.md's keys), measured in `world`.
        pub fn report(&self, world: &World<'_>) -> RunReport {
            let radius = f64::from(self.setup.config.robot_radius_m);
            let attempts: Vec<AttemptReport> = self
                .recorder
                .attempts
                .iter()
                .map(|log| {
                    let path = log.path();
                    let m = report::measure_path(&path, radius, |p| f64::from(world.clearance(p)));
                    let s = log.summary.unwrap_or(AttemptSummary::new(0, 0));
                    let status = match s.end {
                        Some(AttemptEnd::Reached) => Outcome::Reached,
                        Some(AttemptEnd::Unreachable) => Outcome::Unreachable,
                        Some(AttemptEnd::Fault) => Outcome::Fault,
                        Some(AttemptEnd::Timeout) | None => Outcome::Timeout,
                    };
                    AttemptReport::new(
                        status,
                        path,
                        m,
                        s.collisions,
                        s.sim_time_s(),
                        u64::from(s.cycles),
                        s.max_sweeps,
                    )
                })
                .collect();
            RunReport::from_attempts(attempts).unwrap_or_else(|| {
                let empty = report::measure_path(&[], radius, |_| 0.0);
                RunReport {
                    status: Outcome::Fault,
                    reached: false,
                    path_length_m: 0.0,
                    collisions: 0,
                    min_clearance_m: empty.min_clearance_m,
                    max_heading_change_deg: 0.0,
                    sharp_turns: 0,
                    sim_time_s: 0.0,
                    cycles: 0,
                    max_sor_sweeps_per_cycle: 0,
                    attempts: Vec::new(),
                    path: Vec::new(),
                }
            })
        }
    }

    impl RunOutput {
        /// The picture of the run, like the paper's Figs. 8–10: the world with start and goal; the
        /// local potential field of the first recorded planning step as a heat map with its
        /// streamline and q_s, q_p (Fig. 8); the sensed region Ω_s and the sonar rays at the other
        /// recorded planning steps; and every attempt's driven path in its own colour with a legend
        /// (Figs. 9–10).
        pub fn picture<'a>(
            &self,
            world: &'a World<'a>,
            scenario: &Scenario,
            report: &RunReport,
        ) -> svg::Picture<'a> {
            let run = self;
            let attempts = run.recorder.attempts.len();
            let mut pic = svg::Picture::for_scenario(world, scenario).title(&format!(
                "{}: EHPF, {} attempt{}, {}",
                scenario.name,
                attempts,
                if attempts == 1 { "" } else { "s" },
                report.status
            ));
            let snapshots: Vec<_> =
                run.recorder.attempts.iter().flat_map(|a| a.snapshots.iter()).collect();
            let range = run.setup.config.sonar_range_m + run.setup.config.sonar_mount_radius_m;
            for (i, snap) in snapshots.iter().enumerate() {
                if i == 0 {
                    pic = pic
                        .heat_map(
                            snap.origin,
                            snap.cell_m,
                            snap.width,
                            snap.height,
                            &snap.potentials,
                        )
                        .streamline(&snap.streamline);
                } else {
                    pic = pic.grid_kinds(
                        snap.origin,
                        snap.cell_m,
                        snap.width,
                        snap.height,
                        &snap.kinds,
                    );
                }
                pic = pic.sonar_rays(snap.pose, &snap.rays, range).marker(
                    snap.plan.target,
                    &format!("q_p{} ({:?})", snap.plan.index, snap.plan.case).to_lowercase(),
                );
                if i == 0 {
                    pic = pic.marker(snap.plan.start, &format!("q_s{}", snap.plan.index));
                }
            }
            for (i, a) in report.attempts.iter().enumerate() {
                pic = pic.path(
                    &format!("attempt {}: {}, {:.1} m", i + 1, a.status, a.path_length_m),
                    &a.path,
                );
            }
            pic
        }

        /// The human summary of the run for `ehpf-sim run`: the totals, then one line per attempt.
        pub fn summary(&self, name: &str, report: &RunReport) -> String {
            let run = self;
            use std::fmt::Write as _;
            let mut s = String::new();
            let _ = writeln!(
                s,
                "{name}: {} after {} attempt(s); final path {:.2} m, {} collision(s), min clearance \
                 {:.3} m, {} sharp turn(s), max turn {:.0} deg; {:.1} s simulated, {} cycles, at most \
                 {} SOR sweeps in a cycle",
                report.status,
                report.attempts.len(),
                report.path_length_m,
                report.collisions,
                report.min_clearance_m,
                report.sharp_turns,
                report.max_heading_change_deg,
                report.sim_time_s,
                report.cycles,
                report.max_sor_sweeps_per_cycle
            );
            for (i, (a, log)) in report.attempts.iter().zip(&run.recorder.attempts).enumerate() {
                let summary = log.summary;
                let mean =
                    summary.map_or(0.0, |s| s.total_sweeps as f64 / f64::from(s.cycles.max(1)));
                let plans = summary.map_or(0, |s| s.plans);
                let stops = summary.map_or(0, |s| s.too_close_stops);
                let _ = writeln!(
                    s,
                    "  attempt {}: {:<11} {:6.2} m {:7.1} s {:5} cycles  sweeps max {:3} mean {:5.2}  \
                     collisions {}  clearance {:.3} m  sharp turns {}  plans {}  too-close stops {}",
                    i + 1,
                    a.status.as_str(),
                    a.path_length_m,
                    a.sim_time_s,
                    a.cycles,
                    a.max_sor_sweeps_per_cycle,
                    mean,
                    a.collisions,
                    a.min_clearance_m,
                    a.sharp_turns,
                    plans,
                    stops
                );
            }
            s
        }
    }

    /// Wall time of every firmware step (from entering `Sense` to `Idle`), for the benchmark.
    #[derive(Debug, Default)]
    pub struct StepTimer {
        started: Option<std::time::Instant>,
        /// Nanoseconds of each step, in order.
        pub steps_ns: Vec<u64>,
    }

    impl Profiler for StepTimer {
        fn enter(&mut self, phase: Phase) {
            match phase {
                Phase::Sense => self.started = Some(std::time::Instant::now()),
                Phase::Idle => {
                    if let Some(t) = self.started.take() {
                        let ns = u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX);
                        self.steps_ns.push(ns);
                    }
                }
                Phase::Solve | Phase::Trace | Phase::Follow => {}
            }
        }
    }

    /// Runs `setup` in `world` keeping only the path digest: the cheapest whole run (what
    /// the wall-time benchmark measures) and the bit-for-bit fingerprint.
    ///
    /// # Errors
    /// A [`SimError`] if the simulation cannot be built.
    pub fn run_digest(
        world: &World<'_>,
        setup: &SimSetup,
    ) -> Result<(RunSummary, PathDigest), SimError> {
        let core = RefCell::new(setup.core(world));
        let mut control = Box::new(ControlLoop::<64, 64>::empty());
        let mut sim = Simulation::new(&core, &mut control, setup)?;
        let mut digest = PathDigest::new();
        let summary = sim.run(&mut digest);
        Ok((summary, digest))
    }

    /// Runs `setup` in `world` timing every firmware step.
    ///
    /// # Errors
    /// A [`SimError`] if the simulation cannot be built.
    pub fn run_timed(
        world: &World<'_>,
        setup: &SimSetup,
    ) -> Result<(RunSummary, StepTimer), SimError> {
        let core = RefCell::new(setup.core(world));
        let mut control = Box::new(ControlLoop::<64, 64>::empty());
        let mut sim = Simulation::new(&core, &mut control, setup)?;
        let mut timer = StepTimer::default();
        let summary = sim.run_profiled(&mut (), &mut timer);
        Ok((summary, timer))
    }

    /// Runs `setup` in `world` on the firmware's default 64×64 grid, recording everything.
    ///
    /// # Errors
    /// A [`SimError`] if the simulation cannot be built.
    pub fn run_recorded(world: &World<'_>, setup: &SimSetup) -> Result<RunOutput, SimError> {
        run_recorded_with(world, setup, Recorder::new())
    }

    /// [`run_recorded`] with a recorder of the caller's (e.g. other snapshot choices).
    ///
    /// # Errors
    /// A [`SimError`] if the simulation cannot be built.
    pub fn run_recorded_with(
        world: &World<'_>,
        setup: &SimSetup,
        recorder: Recorder,
    ) -> Result<RunOutput, SimError> {
        let core = RefCell::new(setup.core(world));
        // The loop and its grids are ~43 KB: keep them off a small test-thread stack.
        let mut control = Box::new(ControlLoop::<64, 64>::empty());
        let mut sim = Simulation::new(&core, &mut control, setup)?;
        let mut observers = (recorder, PathDigest::new());
        let summary = sim.run(&mut observers);
        let (recorder, digest) = observers;
        Ok(RunOutput {
            summary,
            recorder,
            setup: *setup,
            digest,
            max_sweeps_per_plan: setup.config.max_sweeps_per_plan,
        })
    }
}

#[cfg(test)]
#[allow(clippy::panic, clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn paper_setup_is_consistent_and_matches_its_world() {
        let s = SimSetup::paper();
        assert_eq!(s.validate(), Ok(()));
        let w = paper_world().unwrap_or_else(|e| panic!("{e}"));
        assert!(w.is_occupied(Vec2::new(7.0, 7.25)));
        assert!(!w.disk_collides(s.start.position, s.drive.radius_m));
    }

    #[test]
    fn a_plant_that_disagrees_with_the_firmware_is_refused_by_name() {
        let mut s = SimSetup::paper();
        s.drive.radius_m = 0.25;
        assert_eq!(s.validate(), Err(SetupError::Mismatch("robot.radius")));
        let mut s = SimSetup::paper();
        s.sonar.count = 8;
        assert_eq!(s.validate(), Err(SetupError::Mismatch("sonar.count")));
        let mut s = SimSetup::paper();
        s.config.rate_hz = 20;
        assert_eq!(s.validate(), Err(SetupError::RateTooHighForSonar));
        assert_eq!(SetupError::RateTooHighForSonar.field(), "run.rate_hz");
        let s = SimSetup { attempts: 0, ..SimSetup::paper() };
        assert_eq!(s.validate(), Err(SetupError::Attempts));
    }

    #[test]
    fn a_short_run_times_out_on_schedule_and_is_repeatable() {
        let w = paper_world().unwrap_or_else(|e| panic!("{e}"));
        let setup = SimSetup { attempts: 1, max_time_us: 3_000_000, ..SimSetup::paper() };
        let run = || {
            let core = RefCell::new(setup.core(&w));
            let mut control = ControlLoop::<64, 64>::empty();
            let mut sim =
                Simulation::new(&core, &mut control, &setup).unwrap_or_else(|e| panic!("{e}"));
            let mut d = PathDigest::new();
            let s = sim.run(&mut d);
            (s, d)
        };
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
