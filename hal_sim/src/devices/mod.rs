//! Simulated devices behind embedded-hal 1.0: SRF08 rangers on an I2C bus, H-bridge motor channels, wheel encoders, clock and delay.
//!
//! Where it sits: this is the whole of the robot the firmware can see. Its `drivers` talk to
//! these devices exactly as to hardware: the sonar ring over [`SimI2c`], the wheels through
//! [`SimPwm`] duty cycles and [`SimPin`] direction inputs, the wheel travel through
//! [`SimEncoder`] counters, time through [`SimClock`] and [`SimDelay`]. Behind them one
//! [`SimCore`] — owned by the caller in a `core::cell::RefCell`, shared by reference, no
//! allocation — integrates the kinematics ([`crate::robot`]), checks collisions against the
//! [`World`] as it stands at that moment of the attempt ([`SimCore::when`]), and answers
//! rangings by ray casting ([`crate::sonar`]) with seeded noise and dropouts, and with the
//! echo and wheel faults of [`crate::faults`] that belong to the world (crosstalk, specular
//! misses, ghosts, wheel slip); the bus, motor and encoder faults are middleware around these
//! devices, in [`crate::faults`].
//!
//! The simulator's work happens while simulated time passes ([`SimCore::advance`]), never
//! inside a bus transaction: a ranging command only records the pose, the time and the
//! ranging's random draws, and the ray casting for that pose runs in the next `advance`. So
//! the firmware's own time on the bus — what the emulated chip counts as its sense phase —
//! is the cost of copying bytes, as with a real ranger.
//!
//! # Usage
//! ```
//! use core::cell::RefCell;
//! use embedded_hal::i2c::I2c;
//! use firmware::geometry::{Pose, Vec2};
//! use hal_sim::devices::{Devices, SimCore};
//! use hal_sim::{robot::DiffDrive, sonar::SonarModel, world::World};
//!
//! let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
//! let core = RefCell::new(SimCore::new(
//!     &world, DiffDrive::default(), SonarModel::default(), Pose::new(6.0, 6.0, 0.0), 1,
//! ));
//! let mut dev = Devices::new(&core);
//! dev.i2c.write(0x70, &[0x00, 0x51]).unwrap(); // transducer 0: range in cm
//! let mut b = [0u8; 2];
//! dev.i2c.write_read(0x70, &[0x02], &mut b).unwrap();
//! assert_eq!(b, [0xFF, 0xFF]); // still ranging
//! core.borrow_mut().advance(65_000);
//! dev.i2c.write_read(0x70, &[0x02], &mut b).unwrap();
//! assert_eq!(u16::from_be_bytes(b), 0); // nothing within 3 m of the room's centre
//! assert!(dev.i2c.write(0x6F, &[0x00, 0x51]).is_err()); // no ranger there: NACK
//! ```
//!
//! # SRF08 protocol (7-bit address 0x70 + transducer index)
//! - Write `[0x00, cmd]`: `0x51` ranges in centimetres (`0x50` inches, `0x52` µs); the echo
//!   is taken at the pose when the command arrives and is ready `ranging_time_us` later
//!   (measured during the next [`SimCore::advance`]).
//!   Writes `[0x01, gain]` and `[0x02, range]` set the gain (stored, no effect) and the
//!   reach (range + 1) × 43 mm (power-on 255; the model's ε caps it). Writes while ranging
//!   are ignored, as the real ranger does not listen then.
//! - A read returns registers from the pointer set by the last write's first byte,
//!   auto-incrementing. While ranging every byte reads 0xFF. After it: register 0 = software
//!   revision ([`SRF08_SOFTWARE_REVISION`]), 1 = light sensor ([`SRF08_LIGHT`]), 2–3 = first
//!   echo high/low byte, 0 = no echo; 4–35 (further echoes) read 0.
//! - An address with no ranger NACKs: `ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address)`.
//! - A lost measurement (probability `dropout`, seeded) makes every read of that ranger NACK
//!   on data (`NoAcknowledge(Data)`) until its next ranging, as a faulty transducer would.
//! - Bus transfers take no simulated time.
//!
//! # Encoders
//! Each wheel's [`SimEncoder`] is a 16-bit quadrature counter of [`ENCODER_TICKS_PER_M`]
//! ticks per metre the wheel turns (up forward, down back, wrapping): the floor of the
//! wheel's whole turned travel since power-on. A slipping wheel turns more than the ground
//! moves, and the encoder counts the turn.
//!
//! # Motors (TB6612-style, per channel)
//! IN1 = H, IN2 = L: forward; L, H: reverse; H, H: short brake (target 0 at the full
//! acceleration limit); L, L: coast (target 0, decelerating at [`COAST_DECEL_FRACTION`] of
//! it). Wheel speed target = duty / [`MAX_DUTY`] × `max_wheel_speed_mps` in that direction,
//! reached under `max_wheel_accel_mps2`. Both channels count "forward" as driving the robot
//! forward. At power-on both pins are low and duty 0 (coasting, stopped).
//!
//! No-panic contract: device calls never panic; a `RefCell` already borrowed elsewhere makes
//! the call fail with the trait's `Other` error (the delay and clock then do nothing / read 0).
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use embedded_hal::i2c::{self, NoAcknowledgeSource, SevenBitAddress};
use firmware::config::MAX_SONARS;
use firmware::geometry::Pose;

use crate::faults::{EchoDraw, Faults, Stream};
use crate::rng::Rng;
pub use crate::robot::Side;
use crate::robot::{DiffDrive, RobotState};
pub use crate::sonar::SRF08_BASE_ADDRESS;
use crate::sonar::{Draw, Measurement, Ping, SonarModel};
use crate::world::{When, World};

mod handles;
pub use handles::{Devices, SimClock, SimDelay, SimEncoder, SimI2c, SimPin, SimPwm};

/// Kinematic sub-step of [`SimCore::advance`], µs (collisions are checked after each).
pub const SUBSTEP_US: u32 = 2_000;
/// `max_duty_cycle()` of every [`SimPwm`].
pub const MAX_DUTY: u16 = 1000;
/// What register 0 reads once a ranging is done.
pub const SRF08_SOFTWARE_REVISION: u8 = 6;
/// What register 1 (light sensor) reads once a ranging is done.
pub const SRF08_LIGHT: u8 = 0x80;
/// Power-on value of the range register (reach (255 + 1) × 43 mm ≈ 11 m).
pub const SRF08_DEFAULT_RANGE_REG: u8 = 255;
/// Share of the acceleration limit a coasting wheel decelerates at.
pub const COAST_DECEL_FRACTION: f32 = 0.25;
/// How far the robot must back away from a contact before a new collision counts, metres.
pub const CONTACT_RELEASE_M: f32 = 0.005;
/// Speed of sound used for µs results (command 0x52), m/s.
pub const SPEED_OF_SOUND_MPS: f32 = 343.0;
/// Ticks of a [`SimEncoder`] per metre of wheel travel: a 1000-line quadrature encoder
/// (4000 counts per revolution) on a wheel of 0.4 m circumference.
pub const ENCODER_TICKS_PER_M: f32 = 10_000.0;
/// How often wheel slip is drawn anew when the setup does not say, µs (a 10 Hz cycle).
pub const DEFAULT_SLIP_PERIOD_US: u64 = 100_000;

/// Bisection steps used to stop the robot at the point of contact.
const CONTACT_BISECTIONS: usize = 12;
/// Number of SRF08 registers.
const SRF08_REGISTERS: u8 = 36;

/// Which direction input of an H-bridge channel a [`SimPin`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BridgePin {
    /// IN1 (high with IN2 low = forward).
    In1,
    /// IN2 (high with IN1 low = reverse).
    In2,
}

/// Units of an SRF08 ranging command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Unit {
    Inches,
    Centimetres,
    Microseconds,
}

/// A finished ranging as the registers hold it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Result16 {
    /// First echo in the command's unit, 0 = none.
    Value(u16),
    /// Lost: reads NACK on data.
    Dropped,
}

/// A ranging as started on the bus, not measured yet: what the measurement needs.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Pending {
    /// The robot's pose when the command arrived (the echo is taken there).
    pose: Pose,
    /// The moment the command arrived (the world as it stood then).
    when: When,
    /// Reach from the range register, metres.
    reach_m: f32,
    /// The command's unit.
    unit: Unit,
    /// Dropout and noise, drawn when the command arrived (keeps the random stream's order).
    draw: Draw,
    /// Crosstalk and ghost, drawn then too (from their own stream).
    echo: EchoDraw,
}

/// What a ranging is measured against: the sonar, its faults and the world.
#[derive(Clone, Copy)]
struct Acoustics<'a, 'w, 'm> {
    sonar: &'a SonarModel,
    faults: &'a Faults,
    world: &'w World<'m>,
}

impl Pending {
    /// Ray casts the ranging of transducer `index` and converts it to register contents.
    fn resolve(&self, a: Acoustics<'_, '_, '_>, index: usize) -> Result16 {
        let (sonar, world, when, pose) = (a.sonar, a.world, self.when, self.pose);
        let reach = sonar.reach_m(self.reach_m);
        let ping = Ping { world, when, robot: pose, index };
        let own = sonar.resolve_with(&ping, self.reach_m, self.draw, a.faults.specular_cos());
        let heard = a.faults.resolve_echo(sonar, &ping, reach, self.echo, own);
        match heard {
            Measurement::Dropped => Result16::Dropped,
            Measurement::NoEcho => Result16::Value(0),
            Measurement::Echo(d) => {
                let v = match self.unit {
                    Unit::Centimetres => d * 100.0,
                    Unit::Inches => d / 0.0254,
                    Unit::Microseconds => 2.0 * d / SPEED_OF_SOUND_MPS * 1e6,
                };
                // An echo is never 0, which means "none": contact reads as 1.
                Result16::Value(libm::roundf(v).clamp(1.0, 65_535.0) as u16)
            }
        }
    }
}

/// The echo of a ranging in flight.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Echo {
    /// Started, to be measured when simulated time next passes.
    Pending(Pending),
    /// Measured, waiting for its ranging time to pass.
    Measured(Result16),
}

impl Echo {
    /// The register contents, ray casting now if still pending.
    fn settle(self, a: Acoustics<'_, '_, '_>, index: usize) -> Result16 {
        match self {
            Self::Pending(p) => p.resolve(a, index),
            Self::Measured(r) => r,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Idle,
    Ranging { done_us: u64, echo: Echo },
    Ready(Result16),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Ranger {
    phase: Phase,
    pointer: u8,
    gain: u8,
    range_reg: u8,
    present: bool,
}

impl Ranger {
    const POWER_ON: Self = Self {
        phase: Phase::Idle,
        pointer: 0,
        gain: 31,
        range_reg: SRF08_DEFAULT_RANGE_REG,
        present: true,
    };
}

/// State of one H-bridge channel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct MotorChannel {
    /// Duty cycle, 0..=[`MAX_DUTY`].
    pub duty: u16,
    /// IN1 level.
    pub in1: bool,
    /// IN2 level.
    pub in2: bool,
}

impl MotorChannel {
    /// (wheel speed target m/s, acceleration limit m/s²) for this channel.
    fn target(&self, drive: &DiffDrive) -> (f32, f32) {
        let a = drive.max_wheel_accel_mps2;
        let v =
            f32::from(self.duty.min(MAX_DUTY)) / f32::from(MAX_DUTY) * drive.max_wheel_speed_mps;
        match (self.in1, self.in2) {
            (true, false) => (v, a),
            (false, true) => (-v, a),
            (true, true) => (0.0, a),
            (false, false) => (0.0, a * COAST_DECEL_FRACTION),
        }
    }
}

/// The shared simulation behind every device: world, robot, sonar, motors, encoders and time.
#[derive(Debug)]
pub struct SimCore<'w, 'm> {
    world: &'w World<'m>,
    drive: DiffDrive,
    state: RobotState,
    sonar: SonarModel,
    rangers: [Ranger; MAX_SONARS],
    motors: [MotorChannel; 2],
    time_us: u64,
    pending_ns: u64,
    rng: Rng,
    collisions: u32,
    in_contact: bool,
    /// The attempt (from 1) and when it began, µs.
    attempt: u32,
    attempt_start_us: u64,
    /// The faults that belong to the world (echoes, slip); the others wrap the devices.
    faults: Faults,
    echo_rng: Rng,
    slip_rng: Rng,
    /// Fraction of each wheel's travel (left, right) lost until `next_slip_us`.
    slip: [f32; 2],
    next_slip_us: u64,
    slip_period_us: u64,
    /// Travel each wheel (left, right) has turned since power-on, metres.
    turned_m: [f64; 2],
}

impl<'w, 'm> SimCore<'w, 'm> {
    /// The robot standing at `start` in `world` at time 0 of attempt 1, motors coasting,
    /// rangers idle, encoders at 0, noise and dropouts drawn from `seed`, no faults (see
    /// [`SimCore::with_faults`]). Transducers past [`MAX_SONARS`] do not exist.
    pub fn new(
        world: &'w World<'m>,
        drive: DiffDrive,
        sonar: SonarModel,
        start: Pose,
        seed: u64,
    ) -> Self {
        Self {
            world,
            drive,
            state: RobotState::at(start),
            sonar,
            rangers: [Ranger::POWER_ON; MAX_SONARS],
            motors: [MotorChannel::default(); 2],
            time_us: 0,
            pending_ns: 0,
            rng: Rng::new(seed),
            collisions: 0,
            in_contact: false,
            attempt: 1,
            attempt_start_us: 0,
            faults: Faults::NONE,
            echo_rng: Stream::Echo.rng(seed),
            slip_rng: Stream::Slip.rng(seed),
            slip: [0.0; 2],
            next_slip_us: 0,
            slip_period_us: DEFAULT_SLIP_PERIOD_US,
            turned_m: [0.0; 2],
        }
    }

    /// The same core with the world's faults of `faults` (crosstalk, specular misses, ghosts,
    /// wheel slip drawn anew every `slip_period_us`), their streams seeded from `seed`. The
    /// bus, motor and encoder faults are middleware around the devices
    /// ([`crate::faults::FaultyI2c`], [`crate::faults::FaultyPwm`],
    /// [`crate::faults::DriftingEncoder`]).
    pub fn with_faults(mut self, faults: &Faults, slip_period_us: u64, seed: u64) -> Self {
        self.faults = *faults;
        self.echo_rng = Stream::Echo.rng(seed);
        self.slip_rng = Stream::Slip.rng(seed);
        self.slip_period_us = slip_period_us.max(1);
        self
    }

    /// The moment of the run the world is at now: the attempt and its seconds.
    pub fn when(&self) -> When {
        let since_us = self.time_us.saturating_sub(self.attempt_start_us);
        When { attempt: self.attempt, time_s: since_us as f32 * 1e-6 }
    }

    /// The attempt, from 1.
    pub fn attempt(&self) -> u32 {
        self.attempt
    }

    /// The travel the `side` wheel has turned since power-on, metres (what its encoder
    /// counts; more than the ground moved when it slips).
    pub fn turned_m(&self, side: Side) -> f64 {
        self.turned_m.get(side as usize).copied().unwrap_or(0.0)
    }

    /// The faults of the world in use.
    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// The world the robot lives in.
    pub fn world(&self) -> &'w World<'m> {
        self.world
    }

    /// The robot's drive geometry and limits.
    pub fn drive(&self) -> &DiffDrive {
        &self.drive
    }

    /// The sonar ring model.
    pub fn sonar(&self) -> &SonarModel {
        &self.sonar
    }

    /// The robot's true pose (the firmware never sees it).
    pub fn pose(&self) -> Pose {
        self.state.pose
    }

    /// The robot's true pose and wheel speeds.
    pub fn state(&self) -> RobotState {
        self.state
    }

    /// Simulated time since start, µs.
    pub fn time_us(&self) -> u64 {
        self.time_us
    }

    /// Collision events so far (each contact counts once, however long it lasts).
    pub fn collisions(&self) -> u32 {
        self.collisions
    }

    /// Whether the robot is touching an obstacle it ran into.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Current state of the `side` motor channel.
    pub fn motor(&self, side: Side) -> MotorChannel {
        self.motors.get(side as usize).copied().unwrap_or_default()
    }

    /// Starts the next attempt now with the robot at `pose` ([`SimCore::reset_pose`]): the
    /// world's timed shapes and movers start over at second 0 of it.
    pub fn begin_attempt(&mut self, pose: Pose) {
        self.reset_pose(pose);
        self.attempt = self.attempt.saturating_add(1);
        self.attempt_start_us = self.time_us;
    }

    /// Puts the robot at `pose`, standing still (carried there): rangings in flight are
    /// cancelled; time, the attempt, motor inputs, encoders, the collision count and the
    /// random streams go on.
    pub fn reset_pose(&mut self, pose: Pose) {
        self.state = RobotState::at(pose);
        self.in_contact = false;
        for r in &mut self.rangers {
            r.phase = Phase::Idle;
        }
    }

    /// Sets the collision count back to zero (e.g. per attempt).
    pub fn clear_collisions(&mut self) {
        self.collisions = 0;
    }

    /// Connects or disconnects transducer `index` from the bus (a missing ranger NACKs its
    /// address). Out-of-range indices are ignored.
    pub fn set_ranger_present(&mut self, index: usize, present: bool) {
        if let Some(r) = self.rangers.get_mut(index) {
            r.present = present;
        }
    }

    /// Moves simulated time on by `dt_us`: measures the rangings started since the last
    /// call (ray casting at the pose each started at), integrates the wheels and pose in
    /// sub-steps of [`SUBSTEP_US`], stopping the robot at contact with an obstacle (counted
    /// once per event), and completes rangings whose time has come. Work is dt_us /
    /// SUBSTEP_US steps plus one cone per ranging started.
    pub fn advance(&mut self, dt_us: u64) {
        self.measure_pending();
        let mut left = dt_us;
        while left > 0 {
            let h = left.min(u64::from(SUBSTEP_US));
            self.substep(h);
            left -= h;
        }
    }

    /// Like [`SimCore::advance`] in nanoseconds; sub-µs remainders accumulate.
    pub fn advance_ns(&mut self, dt_ns: u64) {
        let total = self.pending_ns.saturating_add(dt_ns);
        self.pending_ns = total % 1000;
        self.advance(total / 1000);
    }

    /// Ray casts every ranging started on the bus and not measured yet.
    fn measure_pending(&mut self) {
        let (sonar, faults, world) = (&self.sonar, &self.faults, self.world);
        let a = Acoustics { sonar, faults, world };
        for (index, rg) in self.rangers.iter_mut().enumerate() {
            if let Phase::Ranging { done_us, echo: Echo::Pending(p) } = rg.phase {
                let echo = Echo::Measured(p.resolve(a, index));
                rg.phase = Phase::Ranging { done_us, echo };
            }
        }
    }

    /// Draws each wheel's slip anew once per slip period (nothing drawn without slip).
    fn draw_slip(&mut self) {
        if self.faults.wheel_slip <= 0.0 || self.time_us < self.next_slip_us {
            return;
        }
        let most = self.faults.wheel_slip;
        self.slip = [self.slip_rng.uniform() * most, self.slip_rng.uniform() * most];
        while self.next_slip_us <= self.time_us {
            self.next_slip_us = self.next_slip_us.saturating_add(self.slip_period_us);
        }
    }

    /// Adds the travel the wheels turned going from `from` to `to` in `dt` seconds.
    fn count_turns(&mut self, from: &RobotState, to: &RobotState, dt: f32) {
        let left = 0.5 * (from.left_mps + to.left_mps) * dt;
        let right = 0.5 * (from.right_mps + to.right_mps) * dt;
        let [l, r] = &mut self.turned_m;
        *l += f64::from(left);
        *r += f64::from(right);
    }

    fn substep(&mut self, h_us: u64) {
        self.draw_slip();
        self.time_us = self.time_us.saturating_add(h_us);
        let when = self.when();
        let dt = h_us as f32 * 1e-6;
        let (lt, la) = self.motor(Side::Left).target(&self.drive);
        let (rt, ra) = self.motor(Side::Right).target(&self.drive);
        let keep = [1.0 - self.slip[0], 1.0 - self.slip[1]];
        let step = |drive: &DiffDrive, s: &RobotState, dt: f32| {
            drive.step_slipping(s, [lt, rt], [la, ra], dt, keep)
        };
        let next = step(&self.drive, &self.state, dt);
        let r = self.drive.radius_m;
        let world = self.world;
        let moved = next.pose.position != self.state.pose.position;
        if !moved || !world.disk_collides_at(next.pose.position, r, when) {
            let before = self.state;
            self.state = next;
            self.count_turns(&before, &next, dt);
            if self.in_contact
                && !world.disk_collides_at(self.state.pose.position, r + CONTACT_RELEASE_M, when)
            {
                self.in_contact = false;
            }
        } else if world.disk_collides_at(self.state.pose.position, r, when)
            && world.clearance_at(next.pose.position, when)
                > world.clearance_at(self.state.pose.position, when)
        {
            // Starting in contact (placed there, or a mover walked into the robot): moving
            // out is allowed.
            let before = self.state;
            self.state = next;
            self.count_turns(&before, &next, dt);
        } else {
            if !self.in_contact {
                self.collisions = self.collisions.saturating_add(1);
                self.in_contact = true;
                log::warn!(
                    "collision at ({}, {}) mm, t = {} us",
                    firmware::geometry::millimetres(next.pose.position.x),
                    firmware::geometry::millimetres(next.pose.position.y),
                    self.time_us
                );
            }
            // Stop at the last free point of this step, found by bisection.
            let (mut lo, mut hi) = (0.0_f32, 1.0_f32);
            let mut best = self.state;
            for _ in 0..CONTACT_BISECTIONS {
                let mid = 0.5 * (lo + hi);
                let cand = step(&self.drive, &self.state, dt * mid);
                if world.disk_collides_at(cand.pose.position, r, when) {
                    hi = mid;
                } else {
                    lo = mid;
                    best = cand;
                }
            }
            let before = self.state;
            self.count_turns(&before, &best, dt * lo);
            self.state = RobotState { pose: best.pose, left_mps: 0.0, right_mps: 0.0 };
        }
        let now = self.time_us;
        let (sonar, faults) = (&self.sonar, &self.faults);
        let a = Acoustics { sonar, faults, world };
        for (index, rg) in self.rangers.iter_mut().enumerate() {
            if let Phase::Ranging { done_us, echo } = rg.phase {
                if now >= done_us {
                    rg.phase = Phase::Ready(echo.settle(a, index));
                }
            }
        }
    }

    fn ranger_index(&self, address: SevenBitAddress) -> Option<usize> {
        let index = usize::from(address.checked_sub(SRF08_BASE_ADDRESS)?);
        let present = self.rangers.get(index)?.present;
        (index < self.sonar.count && present).then_some(index)
    }

    /// Starts a ranging on transducer `index` at the current pose: draws its randomness
    /// now (the stream's order is the order of the commands) and leaves the ray casting to
    /// the next [`SimCore::advance`].
    fn start_ranging(&mut self, index: usize, unit: Unit) {
        let Some(range_reg) = self.rangers.get(index).map(|r| r.range_reg) else {
            return;
        };
        let reach_m = (f32::from(range_reg) + 1.0) * 0.043;
        let draw = self.sonar.draw(&mut self.rng);
        let echo = self.faults.draw_echo(&mut self.echo_rng);
        let when = self.when();
        let pending = Pending { pose: self.state.pose, when, reach_m, unit, draw, echo };
        let done_us = self.time_us.saturating_add(u64::from(self.sonar.ranging_time_us));
        if let Some(r) = self.rangers.get_mut(index) {
            r.phase = Phase::Ranging { done_us, echo: Echo::Pending(pending) };
        }
    }

    fn i2c_write(&mut self, index: usize, bytes: &[u8]) {
        let Some((&reg, data)) = bytes.split_first() else {
            return; // an address-only probe
        };
        let Some(r) = self.rangers.get_mut(index) else {
            return;
        };
        if matches!(r.phase, Phase::Ranging { .. }) {
            return;
        }
        r.pointer = reg;
        let mut command = None;
        for (k, &b) in data.iter().enumerate() {
            match reg.wrapping_add(k as u8) {
                0 => {
                    command = match b {
                        0x50 => Some(Unit::Inches),
                        0x51 => Some(Unit::Centimetres),
                        0x52 => Some(Unit::Microseconds),
                        _ => command,
                    }
                }
                1 => r.gain = b,
                2 => r.range_reg = b,
                _ => {}
            }
        }
        if let Some(unit) = command {
            self.start_ranging(index, unit);
        }
    }

    fn i2c_read(&mut self, index: usize, buf: &mut [u8]) -> Result<(), i2c::ErrorKind> {
        let now = self.time_us;
        let (sonar, faults, world) = (&self.sonar, &self.faults, self.world);
        let a = Acoustics { sonar, faults, world };
        let Some(r) = self.rangers.get_mut(index) else {
            return Err(i2c::ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
        };
        if let Phase::Ranging { done_us, echo } = r.phase {
            if now >= done_us {
                // Measured already unless no time passed since the command.
                r.phase = Phase::Ready(echo.settle(a, index));
            }
        }
        let value = match r.phase {
            Phase::Ranging { .. } => {
                buf.fill(0xFF);
                return Ok(());
            }
            Phase::Ready(Result16::Dropped) => {
                return Err(i2c::ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data));
            }
            Phase::Ready(Result16::Value(v)) => v,
            Phase::Idle => 0,
        };
        let [hi, lo] = value.to_be_bytes();
        for b in buf.iter_mut() {
            *b = match r.pointer {
                0 => SRF08_SOFTWARE_REVISION,
                1 => SRF08_LIGHT,
                2 => hi,
                3 => lo,
                _ => 0,
            };
            r.pointer = if r.pointer + 1 >= SRF08_REGISTERS { 0 } else { r.pointer + 1 };
        }
        Ok(())
    }
}
