//! Simulated faults: seeded middleware around the robot's devices, off unless a scenario's `[faults]` asks.
//!
//! Where it sits: between the world and the firmware's drivers, never in the firmware (STYLE
//! habit 15, after smoltcp's `FaultInjector`). Each fault lives where it would on a robot:
//!
//! | fault | where | model |
//! | --- | --- | --- |
//! | `crosstalk` | the echo ([`Faults::resolve_echo`]) | with this probability a ranging hears a ring neighbour's ping instead: the neighbour's own echo distance (from its face and cone), when that is shorter than its own |
//! | `specular` | the echo ([`crate::sonar::SonarModel::resolve_with`]) | a ray meeting a surface at an incidence above the limit is reflected away and gives no echo; the cone's echo is the nearest of the rays that do come back |
//! | `ghost` | the echo ([`Faults::resolve_echo`]) | with this probability a false echo, uniform between [`GHOST_MIN_M`] and the true echo (or the reach when there is none) |
//! | `stuck` | the bus ([`FaultyI2c`]) | the transducer's echo registers repeat the first echo read from it, forever (it still goes busy while ranging) |
//! | `dead` | the bus ([`FaultyI2c`]) | the transducer never answers: every transfer to its address is a NACK on the address |
//! | `bus_timeout` | the bus ([`FaultyI2c`]) | with this probability a transfer fails with [`BusFault::Timeout`] (its kind is `Other`: embedded-hal has no timeout kind) and does not reach the device |
//! | `wheel_slip` | the ground (`devices::SimCore`) | every control period each wheel loses a fraction of its travel drawn uniformly in [0, `wheel_slip`]: the body moves less, the encoder still counts the whole turn |
//! | `odometry_drift` | the encoders ([`DriftingEncoder`]) | the right encoder counts `+D·b/2` and the left `−D·b/2` extra ticks per tick of travel (unequal wheels): the odometry's heading drifts by `D` per metre of wheel travel |
//! | `motor_fault` | the H-bridge ([`FaultyPwm`], [`FaultyPin`]) | from that time on, one channel (chosen from the seed) refuses every write and drops its output (duty 0, pin low), so its wheel stops |
//!
//! Each random fault draws from its own stream ([`Stream`]), seeded from the scenario's seed,
//! and always the same number of times per event whatever the outcome, so a run repeats bit
//! for bit and turning one fault on leaves every other fault's draws (and the sonar's noise)
//! as they were. `no_std`, no allocation, no panics.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use embedded_hal::digital::{self, OutputPin, StatefulOutputPin};
use embedded_hal::i2c::{self, I2c, NoAcknowledgeSource, Operation, SevenBitAddress};
use embedded_hal::pwm::{self, SetDutyCycle};
use firmware::config::MAX_SONARS;
use firmware::drivers::encoder::{self, Encoder, ticks_since};

use crate::rng::Rng;
use crate::robot::Side;
use crate::sonar::{Measurement, Ping, SRF08_BASE_ADDRESS, SonarModel};
use crate::validate::check;

const _: () = assert!(MAX_SONARS <= 16, "fix: transducer sets are u16 masks");

/// Shortest false echo a ghost gives, metres (about the SRF08's shortest range).
pub const GHOST_MIN_M: f32 = 0.03;
/// Largest `odometry_drift_rad_per_m` accepted: 90° per metre.
pub const MAX_DRIFT_RAD_PER_M: f32 = core::f32::consts::FRAC_PI_2;
/// Largest `wheel_slip` accepted: nine tenths of the travel lost.
pub const MAX_WHEEL_SLIP: f32 = 0.9;

/// Which fault a random stream feeds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stream {
    /// Crosstalk and ghosts.
    Echo,
    /// Bus timeouts.
    Bus,
    /// Wheel slip.
    Slip,
    /// Which motor channel fails.
    Motor,
}

impl Stream {
    /// The generator of this stream for a run of `seed`: unrelated to the sonar noise's
    /// (which is `Rng::new(seed)`) and to every other stream's.
    pub fn rng(self, seed: u64) -> Rng {
        let salt: u64 = match self {
            Stream::Echo => 0xEC40_F00D_0000_0001,
            Stream::Bus => 0xB005_F00D_0000_0002,
            Stream::Slip => 0x511F_F00D_0000_0003,
            Stream::Motor => 0x3070_F00D_0000_0004,
        };
        Rng::new(seed ^ salt)
    }
}

/// Every simulated fault, each off by default ([`Faults::NONE`]).
///
/// ```
/// use hal_sim::faults::{Faults, FaultsError};
/// assert_eq!(Faults::NONE.validate(16), Ok(()));
/// let bad = Faults { ghost: 1.5, ..Faults::NONE };
/// assert_eq!(bad.validate(16), Err(FaultsError::Ghost));
/// assert_eq!(FaultsError::Ghost.field(), "ghost");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Faults {
    /// Probability in [0, 1] that a ranging hears a ring neighbour's ping.
    pub crosstalk: f32,
    /// Incidence beyond which a surface gives no echo, radians in [0, π/2]; 0 = off.
    pub specular_rad: f32,
    /// Probability in [0, 1] of a false short echo.
    pub ghost: f32,
    /// Transducers (bit i = transducer i) repeating their first reading.
    pub stuck: u16,
    /// Transducers (bit i = transducer i) that never answer.
    pub dead: u16,
    /// Probability in [0, 1] that an I2C transfer times out.
    pub bus_timeout: f32,
    /// Largest fraction of a wheel's travel lost to slip per control period, in
    /// [0, [`MAX_WHEEL_SLIP`]].
    pub wheel_slip: f32,
    /// Heading drift of the odometry, radians per metre of wheel travel, within
    /// ±[`MAX_DRIFT_RAD_PER_M`] (positive: counter-clockwise).
    pub odometry_drift_rad_per_m: f32,
    /// Simulated time since the run began at which one motor channel starts failing, µs;
    /// `None` = never.
    pub motor_fault_us: Option<u64>,
}

impl Default for Faults {
    fn default() -> Self {
        Self::NONE
    }
}

/// A [`Faults`] field out of its range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultsError {
    /// `crosstalk` is not in [0, 1].
    Crosstalk,
    /// `specular_rad` is not in [0, π/2].
    Specular,
    /// `ghost` is not in [0, 1].
    Ghost,
    /// `stuck` names a transducer the ring does not have.
    Stuck,
    /// `dead` names a transducer the ring does not have.
    Dead,
    /// `bus_timeout` is not in [0, 1].
    BusTimeout,
    /// `wheel_slip` is not in [0, `MAX_WHEEL_SLIP`].
    WheelSlip,
    /// `odometry_drift_rad_per_m` is not finite within ±`MAX_DRIFT_RAD_PER_M`.
    OdometryDrift,
}

impl FaultsError {
    /// Name of the bad field, as the scenario's `[faults]` spells it.
    pub fn field(&self) -> &'static str {
        match self {
            Self::Crosstalk => "crosstalk",
            Self::Specular => "specular_deg",
            Self::Ghost => "ghost",
            Self::Stuck => "stuck",
            Self::Dead => "dead",
            Self::BusTimeout => "bus_timeout",
            Self::WheelSlip => "wheel_slip",
            Self::OdometryDrift => "odometry_drift_deg_per_m",
        }
    }
}

impl fmt::Display for FaultsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let field = self.field();
        match self {
            Self::Crosstalk | Self::Ghost | Self::BusTimeout => {
                write!(f, "faults.{field} must be a probability in [0, 1]")
            }
            Self::Specular => write!(f, "faults.{field} must be in [0, 90] degrees"),
            Self::Stuck | Self::Dead => {
                write!(f, "faults.{field} names a transducer the ring does not have")
            }
            // Written out, not formatted: float formatting costs the board ~17 KiB of flash
            // (a test holds the text to the constant).
            Self::WheelSlip => write!(f, "faults.{field} must be in [0, 0.9]"),
            Self::OdometryDrift => write!(f, "faults.{field} must be within ±90 degrees per metre"),
        }
    }
}

impl core::error::Error for FaultsError {}

fn probability(p: f32) -> bool {
    (0.0..=1.0).contains(&p)
}

impl Faults {
    /// No fault at all.
    pub const NONE: Self = Self {
        crosstalk: 0.0,
        specular_rad: 0.0,
        ghost: 0.0,
        stuck: 0,
        dead: 0,
        bus_timeout: 0.0,
        wheel_slip: 0.0,
        odometry_drift_rad_per_m: 0.0,
        motor_fault_us: None,
    };

    /// Checks every field for a ring of `sonar_count` transducers, in declaration order.
    ///
    /// # Errors
    /// The [`FaultsError`] of the first bad field.
    pub fn validate(&self, sonar_count: usize) -> Result<(), FaultsError> {
        use FaultsError as E;
        let ring = if sonar_count >= 16 { u16::MAX } else { (1u16 << sonar_count) - 1 };
        check(probability(self.crosstalk), E::Crosstalk)?;
        let right_angle = core::f32::consts::FRAC_PI_2;
        check((0.0..=right_angle).contains(&self.specular_rad), E::Specular)?;
        check(probability(self.ghost), E::Ghost)?;
        check(self.stuck & !ring == 0, E::Stuck)?;
        check(self.dead & !ring == 0, E::Dead)?;
        check(probability(self.bus_timeout), E::BusTimeout)?;
        check((0.0..=MAX_WHEEL_SLIP).contains(&self.wheel_slip), E::WheelSlip)?;
        let drift = self.odometry_drift_rad_per_m;
        check(drift.is_finite() && drift.abs() <= MAX_DRIFT_RAD_PER_M, E::OdometryDrift)?;
        Ok(())
    }

    /// Whether transducer `index` is in the set `mask`.
    pub fn has(mask: u16, index: usize) -> bool {
        u32::try_from(index).ok().and_then(|i| mask.checked_shr(i)).is_some_and(|m| m & 1 == 1)
    }

    /// The cosine below which a ray's incidence gives no echo (`None`: specular misses off).
    pub fn specular_cos(&self) -> Option<f32> {
        (self.specular_rad > 0.0).then(|| libm::cosf(self.specular_rad))
    }

    /// The random part of one ranging's echo faults, drawn when the ranging starts: always
    /// four uniforms from `rng` (the [`Stream::Echo`] stream).
    pub fn draw_echo(&self, rng: &mut Rng) -> EchoDraw {
        let crosstalk = rng.chance(self.crosstalk);
        let right_neighbour = rng.uniform() < 0.5;
        let ghost = rng.chance(self.ghost);
        let ghost_at = rng.uniform();
        EchoDraw {
            crosstalk: crosstalk.then_some(right_neighbour),
            ghost: ghost.then_some(ghost_at),
        }
    }

    /// The echo of `ping` of `sonar`, after its crosstalk and ghost as `draw` decided: `own`
    /// is what the transducer measured itself. No draws here.
    pub fn resolve_echo(
        &self,
        sonar: &SonarModel,
        ping: &Ping<'_, '_>,
        reach_m: f32,
        draw: EchoDraw,
        own: Measurement,
    ) -> Measurement {
        let Ping { world, when, robot, index } = *ping;
        let mut echo = own;
        if matches!(echo, Measurement::Dropped) {
            return echo;
        }
        if let Some(right) = draw.crosstalk {
            let count = sonar.count.max(1);
            let neighbour = if right { (index + 1) % count } else { (index + count - 1) % count };
            let heard = sonar.echo_m(world, when, robot, neighbour, reach_m, self.specular_cos());
            if let Some(d) = heard {
                let shorter = match echo {
                    Measurement::Echo(e) => d < e,
                    _ => true,
                };
                if shorter && neighbour != index {
                    echo = Measurement::Echo(d);
                }
            }
        }
        if let Some(at) = draw.ghost {
            let upper = match echo {
                Measurement::Echo(e) => e,
                _ => reach_m,
            };
            if upper > GHOST_MIN_M {
                echo = Measurement::Echo(GHOST_MIN_M + at * (upper - GHOST_MIN_M));
            }
        }
        echo
    }
}

/// The random part of one ranging's echo faults ([`Faults::draw_echo`]), kept until it is
/// resolved.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EchoDraw {
    /// Hears a neighbour's ping: the right-hand one (index + 1) if `true`.
    pub crosstalk: Option<bool>,
    /// A ghost echo at this fraction of the way from [`GHOST_MIN_M`] to the true echo.
    pub ghost: Option<f32>,
}

/// What a [`FaultyI2c`] transfer fails with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BusFault<E> {
    /// The device's own error.
    Device(E),
    /// A dead transducer: nothing answered its address.
    NoAnswer,
    /// The transfer timed out (kind `Other`: embedded-hal has no timeout kind).
    Timeout,
}

impl<E: i2c::Error> i2c::Error for BusFault<E> {
    fn kind(&self) -> i2c::ErrorKind {
        match self {
            Self::Device(e) => e.kind(),
            Self::NoAnswer => i2c::ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address),
            Self::Timeout => i2c::ErrorKind::Other,
        }
    }
}

impl<E: fmt::Debug> fmt::Display for BusFault<E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Device(e) => write!(f, "{e:?}"),
            Self::NoAnswer => f.write_str("no acknowledge on the address (dead transducer)"),
            Self::Timeout => f.write_str("transfer timed out"),
        }
    }
}

impl<E: fmt::Debug> core::error::Error for BusFault<E> {}

/// An I2C bus with dead and stuck rangers and timeouts, around the bus `B` (see the module
/// docs). Addresses [`SRF08_BASE_ADDRESS`] + i are transducer i.
///
/// ```
/// use embedded_hal::i2c::{Error as _, ErrorKind, I2c, NoAcknowledgeSource};
/// use hal_sim::faults::{BusFault, Faults, FaultyI2c};
/// # use core::cell::RefCell;
/// # use firmware::geometry::{Pose, Vec2};
/// # use hal_sim::{devices::{SimCore, SimI2c}, robot::DiffDrive, sonar::SonarModel, world::World};
/// # let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
/// # let core = RefCell::new(SimCore::new(&world, DiffDrive::default(), SonarModel::default(), Pose::new(6.0, 6.0, 0.0), 1));
/// let faults = Faults { dead: 1 << 1, ..Faults::NONE };
/// let mut bus = FaultyI2c::new(SimI2c::new(&core), &faults, 1);
/// assert!(bus.write(0x70, &[0x00, 0x51]).is_ok());
/// let dead = bus.write(0x71, &[0x00, 0x51]).unwrap_err();
/// assert_eq!(dead, BusFault::NoAnswer);
/// assert_eq!(dead.kind(), ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address));
/// ```
#[derive(Debug)]
pub struct FaultyI2c<B> {
    inner: B,
    dead: u16,
    stuck: u16,
    timeout: f32,
    rng: Rng,
    /// Each transducer's register pointer, as its device keeps it across transfers.
    pointer: [u8; MAX_SONARS],
    /// A stuck transducer's first echo (registers 2 and 3).
    first_echo: [Option<[u8; 2]>; MAX_SONARS],
}

/// The SRF08's first echo register (high byte; the low byte follows).
const ECHO_REGISTER: usize = 2;

impl<B> FaultyI2c<B> {
    /// The bus `inner` with the bus faults of `faults`, timeouts drawn from `seed`'s
    /// [`Stream::Bus`].
    pub fn new(inner: B, faults: &Faults, seed: u64) -> Self {
        Self {
            inner,
            dead: faults.dead,
            stuck: faults.stuck,
            timeout: faults.bus_timeout,
            rng: Stream::Bus.rng(seed),
            pointer: [0; MAX_SONARS],
            first_echo: [None; MAX_SONARS],
        }
    }

    /// Gives the bus back.
    pub fn release(self) -> B {
        self.inner
    }

    /// Keeps (the first time) or replaces (after) a stuck transducer's echo bytes in what
    /// `operations` read, tracking the register pointer as the device does.
    fn stick(&mut self, index: usize, operations: &mut [Operation<'_>]) {
        let (Some(pointer), Some(first)) =
            (self.pointer.get_mut(index), self.first_echo.get_mut(index))
        else {
            return;
        };
        for op in operations {
            match op {
                Operation::Write(bytes) => {
                    if let Some(&reg) = bytes.first() {
                        *pointer = reg;
                    }
                }
                Operation::Read(buf) => {
                    let start = usize::from(*pointer);
                    let at = ECHO_REGISTER.checked_sub(start);
                    if let Some(echo) = at.and_then(|k| buf.get_mut(k..k + 2)) {
                        let busy = echo.iter().all(|&b| b == 0xFF);
                        if !busy {
                            match first {
                                Some(v) => echo.copy_from_slice(v),
                                None => *first = echo.try_into().ok(),
                            }
                        }
                    }
                    let len = u8::try_from(buf.len()).unwrap_or(u8::MAX);
                    *pointer = pointer.wrapping_add(len);
                }
            }
        }
    }
}

impl<B: i2c::ErrorType> i2c::ErrorType for FaultyI2c<B> {
    type Error = BusFault<B::Error>;
}

impl<B: I2c> I2c<SevenBitAddress> for FaultyI2c<B> {
    fn transaction(
        &mut self,
        address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        let index = address.checked_sub(SRF08_BASE_ADDRESS).map(usize::from);
        if index.is_some_and(|i| Faults::has(self.dead, i)) {
            return Err(BusFault::NoAnswer);
        }
        // One draw per transfer, whatever happens next.
        if self.rng.chance(self.timeout) {
            return Err(BusFault::Timeout);
        }
        self.inner.transaction(address, operations).map_err(BusFault::Device)?;
        if let Some(i) = index.filter(|&i| Faults::has(self.stuck, i)) {
            self.stick(i, operations);
        }
        Ok(())
    }
}

/// Something that tells the simulated time, for the motor fault's schedule.
pub trait Clock {
    /// Simulated time since the run began, µs.
    fn now_us(&self) -> u64;
}

/// When a motor channel fails: from `at_us` on, if it is the chosen `side`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MotorFault {
    /// The channel that fails.
    pub side: Side,
    /// From when, µs since the run began.
    pub at_us: u64,
}

impl MotorFault {
    /// The motor fault of `faults` for a run of `seed`: the failing channel drawn from the
    /// [`Stream::Motor`] stream; `None` without a motor fault.
    pub fn of(faults: &Faults, seed: u64) -> Option<Self> {
        let at_us = faults.motor_fault_us?;
        let side = if Stream::Motor.rng(seed).uniform() < 0.5 { Side::Left } else { Side::Right };
        Some(Self { side, at_us })
    }

    /// The schedule for the `side` channel: its fault time if it is the one that fails.
    pub fn for_side(fault: Option<Self>, side: Side) -> Option<u64> {
        fault.filter(|f| f.side == side).map(|f| f.at_us)
    }
}

/// A PWM output that fails from a time on, around the PWM `P`: every write is refused with
/// `ErrorKind::Other` and sets the inner duty to 0 (the channel's driver stage is off).
#[derive(Debug)]
pub struct FaultyPwm<P, C> {
    inner: P,
    clock: C,
    fails_from_us: Option<u64>,
}

impl<P, C: Clock> FaultyPwm<P, C> {
    /// `inner`, failing from `fails_from_us` on the time of `clock` (`None`: never).
    pub fn new(inner: P, clock: C, fails_from_us: Option<u64>) -> Self {
        Self { inner, clock, fails_from_us }
    }

    fn failed(&self) -> bool {
        self.fails_from_us.is_some_and(|t| self.clock.now_us() >= t)
    }
}

impl<P: SetDutyCycle, C> pwm::ErrorType for FaultyPwm<P, C> {
    type Error = pwm::ErrorKind;
}

impl<P: SetDutyCycle, C: Clock> SetDutyCycle for FaultyPwm<P, C> {
    fn max_duty_cycle(&self) -> u16 {
        self.inner.max_duty_cycle()
    }

    fn set_duty_cycle(&mut self, duty: u16) -> Result<(), Self::Error> {
        use pwm::Error as _;
        if self.failed() {
            let _ = self.inner.set_duty_cycle(0);
            return Err(pwm::ErrorKind::Other);
        }
        self.inner.set_duty_cycle(duty).map_err(|e| e.kind())
    }
}

/// A direction pin that fails from a time on, around the pin `P`: every write is refused
/// with `ErrorKind::Other` and drives the inner pin low.
#[derive(Debug)]
pub struct FaultyPin<P, C> {
    inner: P,
    clock: C,
    fails_from_us: Option<u64>,
}

impl<P, C: Clock> FaultyPin<P, C> {
    /// `inner`, failing from `fails_from_us` on the time of `clock` (`None`: never).
    pub fn new(inner: P, clock: C, fails_from_us: Option<u64>) -> Self {
        Self { inner, clock, fails_from_us }
    }

    fn failed(&self) -> bool {
        self.fails_from_us.is_some_and(|t| self.clock.now_us() >= t)
    }
}

impl<P: OutputPin, C> digital::ErrorType for FaultyPin<P, C> {
    type Error = digital::ErrorKind;
}

impl<P: OutputPin, C: Clock> FaultyPin<P, C> {
    fn set(&mut self, high: bool) -> Result<(), digital::ErrorKind> {
        use digital::Error as _;
        if self.failed() {
            let _ = self.inner.set_low();
            return Err(digital::ErrorKind::Other);
        }
        let r = if high { self.inner.set_high() } else { self.inner.set_low() };
        r.map_err(|e| e.kind())
    }
}

impl<P: OutputPin, C: Clock> OutputPin for FaultyPin<P, C> {
    fn set_low(&mut self) -> Result<(), Self::Error> {
        self.set(false)
    }

    fn set_high(&mut self) -> Result<(), Self::Error> {
        self.set(true)
    }
}

impl<P: StatefulOutputPin, C: Clock> StatefulOutputPin for FaultyPin<P, C> {
    fn is_set_high(&mut self) -> Result<bool, Self::Error> {
        use digital::Error as _;
        self.inner.is_set_high().map_err(|e| e.kind())
    }

    fn is_set_low(&mut self) -> Result<bool, Self::Error> {
        use digital::Error as _;
        self.inner.is_set_low().map_err(|e| e.kind())
    }
}

/// A wheel encoder with a drift, around the encoder `E`: for every tick the wheel turns
/// (either way), `bias_per_tick` extra ticks are counted (negative: fewer), accumulated
/// exactly and added to the inner count. With `+D·b/2` on the right wheel and `−D·b/2` on
/// the left, the odometry's heading drifts by `D` radians per metre of wheel travel.
#[derive(Debug)]
pub struct DriftingEncoder<E> {
    inner: E,
    bias_per_tick: f64,
    last: Option<u16>,
    bias_ticks: f64,
}

impl<E> DriftingEncoder<E> {
    /// `inner` counting `bias_per_tick` extra ticks per tick of travel.
    pub fn new(inner: E, bias_per_tick: f64) -> Self {
        Self { inner, bias_per_tick, last: None, bias_ticks: 0.0 }
    }

    /// The encoder inside, to inspect or adjust (tests).
    pub fn inner_mut(&mut self) -> &mut E {
        &mut self.inner
    }

    /// Gives the encoder inside back.
    pub fn release(self) -> E {
        self.inner
    }

    /// The drifting encoders of a drive of wheel base `wheel_base_m` for `faults`' drift:
    /// (left, right).
    pub fn pair(left: E, right: E, faults: &Faults, wheel_base_m: f32) -> (Self, Self) {
        let half = f64::from(faults.odometry_drift_rad_per_m) * f64::from(wheel_base_m) * 0.5;
        (Self::new(left, -half), Self::new(right, half))
    }
}

impl<E: encoder::ErrorType> encoder::ErrorType for DriftingEncoder<E> {
    type Error = E::Error;
}

impl<E: Encoder> Encoder for DriftingEncoder<E> {
    fn count(&mut self) -> Result<u16, Self::Error> {
        let now = self.inner.count()?;
        if let Some(before) = self.last.replace(now) {
            let travel = f64::from(ticks_since(before, now)).abs();
            self.bias_ticks += self.bias_per_tick * travel;
        }
        // The bias as a whole number of ticks, wrapping like the counter.
        let bias = libm::floor(self.bias_ticks);
        let bias = if bias.is_finite() { (bias % 65_536.0) as i64 } else { 0 };
        Ok(now.wrapping_add(bias as u16))
    }
}

#[cfg(all(test, feature = "std"))]
mod tests {
    use super::*;

    #[test]
    fn the_wheel_slip_message_says_the_bound_it_checks() {
        let text = std::format!("{}", FaultsError::WheelSlip);
        assert!(text.ends_with(&std::format!("[0, {MAX_WHEEL_SLIP}]")), "{text}");
    }
}
