//! H-bridge motor driver over SetDutyCycle and direction pins, and a differential-drive pair.
//!
//! Where it sits (DESIGN.md, "Data through one control cycle"): the last box. `control` turns
//! (v, ω) into left and right speed fractions and hands them to [`DiffDriveMotors`], whose
//! two [`HBridge`] channels drive the wheels.
//!
//! # Protocol (TB6612-style channel)
//!
//! | mode        | IN1 | IN2 | PWM duty                      |
//! |-------------|-----|-----|-------------------------------|
//! | forward     | H   | L   | round(fraction × max)         |
//! | reverse     | L   | H   | round(\|fraction\| × max)     |
//! | short brake | H   | H   | 0                             |
//! | coast       | L   | L   | 0                             |
//!
//! Call order, which the simulator and the tests rely on:
//! - [`HBridge::set_speed`]: the pin going low first, then the one going high (a direction
//!   change passes through coast, never brake), then `max_duty_cycle()` and
//!   `set_duty_cycle(duty)`. A speed of 0.0 is forward at duty 0.
//! - [`HBridge::brake`] / [`HBridge::coast`] / [`HBridge::new`]: duty 0 first (stop driving),
//!   then IN1, then IN2.
//!
//! # No-panic contract
//!
//! Nothing here panics: a speed outside [-1, 1] (or NaN) is [`MotorError::InvalidSpeed`] and
//! changes nothing; a pin or PWM fault is returned as the error of that part. After a part
//! faulted mid-command the channel may be half-way between modes: call `brake()` or
//! `coast()` to put it in a known state.

use core::fmt;

use embedded_hal::digital::{self, OutputPin};
use embedded_hal::pwm::{self, SetDutyCycle};

/// An H-bridge channel's error: which part failed (with its HAL error), or a bad speed.
///
/// ```
/// use firmware::drivers::motor::MotorError;
///
/// let err: MotorError<(), (), ()> = MotorError::InvalidSpeed;
/// assert_eq!(err.to_string(), "motor speed fraction not in [-1, 1]");
/// assert_eq!(MotorError::<(), (), ()>::In2(()).to_string(), "motor IN2 pin error");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorError<PwmE, In1E, In2E> {
    /// The PWM output failed.
    Pwm(PwmE),
    /// The IN1 direction pin failed.
    In1(In1E),
    /// The IN2 direction pin failed.
    In2(In2E),
    /// The speed fraction was NaN or outside [-1, 1]; nothing was changed.
    InvalidSpeed,
}

impl<PwmE, In1E, In2E> fmt::Display for MotorError<PwmE, In1E, In2E> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MotorError::Pwm(_) => "motor PWM error",
            MotorError::In1(_) => "motor IN1 pin error",
            MotorError::In2(_) => "motor IN2 pin error",
            MotorError::InvalidSpeed => "motor speed fraction not in [-1, 1]",
        })
    }
}

impl<PwmE, In1E, In2E> core::error::Error for MotorError<PwmE, In1E, In2E>
where
    PwmE: core::error::Error + 'static,
    In1E: core::error::Error + 'static,
    In2E: core::error::Error + 'static,
{
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            MotorError::Pwm(e) => Some(e),
            MotorError::In1(e) => Some(e),
            MotorError::In2(e) => Some(e),
            MotorError::InvalidSpeed => None,
        }
    }
}

/// The [`MotorError`] of an [`HBridge`] built from these parts.
pub type HBridgeError<PWM, IN1, IN2> = MotorError<
    <PWM as embedded_hal::pwm::ErrorType>::Error,
    <IN1 as embedded_hal::digital::ErrorType>::Error,
    <IN2 as embedded_hal::digital::ErrorType>::Error,
>;

/// One motor channel that takes a signed speed fraction, brakes and coasts.
///
/// [`DiffDriveMotors`] pairs two of them; [`HBridge`] is the hardware one.
///
/// ```
/// use firmware::drivers::motor::MotorChannel;
///
/// /// A channel that only remembers the last command, refusing bad speeds.
/// struct Last(f32);
/// impl MotorChannel for Last {
///     type Error = ();
///     fn set_speed(&mut self, fraction: f32) -> Result<(), ()> {
///         if !(-1.0..=1.0).contains(&fraction) {
///             return Err(());
///         }
///         self.0 = fraction;
///         Ok(())
///     }
///     fn brake(&mut self) -> Result<(), ()> { self.0 = 0.0; Ok(()) }
///     fn coast(&mut self) -> Result<(), ()> { self.0 = 0.0; Ok(()) }
/// }
/// let mut m = Last(0.0);
/// assert_eq!(m.set_speed(2.0), Err(()));
/// assert_eq!(m.0, 0.0);
/// ```
pub trait MotorChannel {
    /// Error of one command.
    type Error;

    /// Drives at `fraction` of full speed, in [-1, 1]; negative is reverse.
    ///
    /// # Errors
    ///
    /// An implementation-defined error; out-of-range speeds must be refused unchanged.
    fn set_speed(&mut self, fraction: f32) -> Result<(), Self::Error>;

    /// Stops by shorting the motor (active braking).
    ///
    /// # Errors
    ///
    /// An implementation-defined error if the hardware fails.
    fn brake(&mut self) -> Result<(), Self::Error>;

    /// Stops driving and lets the motor run free.
    ///
    /// # Errors
    ///
    /// An implementation-defined error if the hardware fails.
    fn coast(&mut self) -> Result<(), Self::Error>;
}

/// One TB6612-style H-bridge channel: a PWM output and direction pins IN1, IN2, owned.
///
/// ```
/// use embedded_hal_mock::eh1::digital::{Mock as Pin, State, Transaction as P};
/// use embedded_hal_mock::eh1::pwm::{Mock as Pwm, Transaction as D};
/// use firmware::drivers::motor::{HBridge, MotorError};
///
/// // new(): duty 0, then IN1 low, IN2 low (coast).
/// let mut pwm = Pwm::new(&[D::set_duty_cycle(0)]);
/// let mut in1 = Pin::new(&[P::set(State::Low)]);
/// let mut in2 = Pin::new(&[P::set(State::Low)]);
/// let mut motor = HBridge::new(pwm.clone(), in1.clone(), in2.clone()).unwrap();
/// // A speed outside [-1, 1] is refused and touches nothing.
/// assert_eq!(motor.set_speed(1.5), Err(MotorError::InvalidSpeed));
/// assert_eq!(motor.set_speed(f32::NAN), Err(MotorError::InvalidSpeed));
/// pwm.done();
/// in1.done();
/// in2.done();
/// ```
#[derive(Debug)]
pub struct HBridge<PWM, IN1, IN2> {
    /// Speed: duty = |fraction| × max.
    pwm: PWM,
    /// Direction pin IN1 (high for forward).
    in1: IN1,
    /// Direction pin IN2 (high for reverse).
    in2: IN2,
}

impl<PWM, IN1, IN2> HBridge<PWM, IN1, IN2>
where
    PWM: SetDutyCycle,
    IN1: OutputPin,
    IN2: OutputPin,
{
    /// Takes the parts and puts the channel in its safe state: coast (IN1 = IN2 = low) at
    /// duty 0, duty first.
    ///
    /// # Errors
    ///
    /// The error of the first part that failed ([`MotorError::Pwm`], [`MotorError::In1`],
    /// [`MotorError::In2`]); the parts are dropped with the driver then.
    pub fn new(pwm: PWM, in1: IN1, in2: IN2) -> Result<Self, HBridgeError<PWM, IN1, IN2>> {
        let mut bridge = Self { pwm, in1, in2 };
        bridge.coast()?;
        Ok(bridge)
    }

    /// Gives the parts back, in the state the last command left them.
    pub fn release(self) -> (PWM, IN1, IN2) {
        (self.pwm, self.in1, self.in2)
    }

    /// Drives at `fraction` of full speed in [-1, 1]: sign picks the direction, duty =
    /// round(|fraction| × max_duty_cycle).
    ///
    /// # Errors
    ///
    /// [`MotorError::InvalidSpeed`] for NaN or a value outside [-1, 1], with nothing
    /// changed; otherwise the error of the first part that failed (the later parts are not
    /// commanded).
    pub fn set_speed(&mut self, fraction: f32) -> Result<(), HBridgeError<PWM, IN1, IN2>> {
        if !(-1.0..=1.0).contains(&fraction) {
            return Err(MotorError::InvalidSpeed);
        }
        if fraction < 0.0 {
            self.in1.set_low().map_err(MotorError::In1)?;
            self.in2.set_high().map_err(MotorError::In2)?;
        } else {
            self.in2.set_low().map_err(MotorError::In2)?;
            self.in1.set_high().map_err(MotorError::In1)?;
        }
        let duty = duty_for(fraction, self.pwm.max_duty_cycle());
        self.pwm.set_duty_cycle(duty).map_err(MotorError::Pwm)
    }

    /// Short brake: duty 0, then IN1 high, IN2 high.
    ///
    /// # Errors
    ///
    /// The error of the first part that failed; the later parts are not commanded.
    pub fn brake(&mut self) -> Result<(), HBridgeError<PWM, IN1, IN2>> {
        self.pwm.set_duty_cycle_fully_off().map_err(MotorError::Pwm)?;
        self.in1.set_high().map_err(MotorError::In1)?;
        self.in2.set_high().map_err(MotorError::In2)
    }

    /// Coast (free-running): duty 0, then IN1 low, IN2 low.
    ///
    /// # Errors
    ///
    /// The error of the first part that failed; the later parts are not commanded.
    pub fn coast(&mut self) -> Result<(), HBridgeError<PWM, IN1, IN2>> {
        self.pwm.set_duty_cycle_fully_off().map_err(MotorError::Pwm)?;
        self.in1.set_low().map_err(MotorError::In1)?;
        self.in2.set_low().map_err(MotorError::In2)
    }
}

impl<PWM, IN1, IN2> MotorChannel for HBridge<PWM, IN1, IN2>
where
    PWM: SetDutyCycle,
    IN1: OutputPin,
    IN2: OutputPin,
{
    type Error = HBridgeError<PWM, IN1, IN2>;

    fn set_speed(&mut self, fraction: f32) -> Result<(), Self::Error> {
        HBridge::set_speed(self, fraction)
    }

    fn brake(&mut self) -> Result<(), Self::Error> {
        HBridge::brake(self)
    }

    fn coast(&mut self) -> Result<(), Self::Error> {
        HBridge::coast(self)
    }
}

/// Duty for a speed fraction in [-1, 1]: round(|fraction| × max), never above `max`.
fn duty_for(fraction: f32, max: u16) -> u16 {
    let duty = libm::roundf(libm::fabsf(fraction) * f32::from(max));
    // |fraction| ≤ 1, so duty ≤ max; `as` saturates and `min` keeps it exact regardless.
    (duty as u16).min(max)
}

/// A differential-drive pair's error: which wheel failed, or a bad speed.
///
/// ```
/// use firmware::drivers::motor::DiffDriveError;
///
/// let err: DiffDriveError<(), ()> = DiffDriveError::InvalidSpeed;
/// assert_eq!(err.to_string(), "wheel speed fraction not in [-1, 1]");
/// assert_eq!(DiffDriveError::<(), ()>::Right(()).to_string(), "right motor error");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiffDriveError<LE, RE> {
    /// The left channel failed.
    Left(LE),
    /// The right channel failed.
    Right(RE),
    /// A wheel fraction was NaN or outside [-1, 1]; neither wheel was changed.
    InvalidSpeed,
}

impl<LE, RE> fmt::Display for DiffDriveError<LE, RE> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            DiffDriveError::Left(_) => "left motor error",
            DiffDriveError::Right(_) => "right motor error",
            DiffDriveError::InvalidSpeed => "wheel speed fraction not in [-1, 1]",
        })
    }
}

impl<LE, RE> core::error::Error for DiffDriveError<LE, RE>
where
    LE: core::error::Error + 'static,
    RE: core::error::Error + 'static,
{
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            DiffDriveError::Left(e) => Some(e),
            DiffDriveError::Right(e) => Some(e),
            DiffDriveError::InvalidSpeed => None,
        }
    }
}

/// A `Copy` summary of a [`MotorError`] whose parts are embedded-hal devices: which part
/// failed, with the HAL's kind of error. What the control loop's
/// [`Error::Drive`](crate::error::Error::Drive) keeps of a motor fault.
///
/// ```
/// use embedded_hal::{digital, pwm};
/// use firmware::drivers::motor::{MotorError, MotorErrorKind};
///
/// let e: MotorError<pwm::ErrorKind, digital::ErrorKind, digital::ErrorKind> =
///     MotorError::In2(digital::ErrorKind::Other);
/// assert_eq!(MotorErrorKind::from(e), MotorErrorKind::In2(digital::ErrorKind::Other));
/// assert_eq!(MotorErrorKind::InvalidSpeed.to_string(), "motor speed fraction not in [-1, 1]");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MotorErrorKind {
    /// The PWM output failed.
    Pwm(pwm::ErrorKind),
    /// The IN1 direction pin failed.
    In1(digital::ErrorKind),
    /// The IN2 direction pin failed.
    In2(digital::ErrorKind),
    /// The speed fraction was NaN or outside [-1, 1].
    InvalidSpeed,
}

impl<PwmE, In1E, In2E> From<MotorError<PwmE, In1E, In2E>> for MotorErrorKind
where
    PwmE: pwm::Error,
    In1E: digital::Error,
    In2E: digital::Error,
{
    fn from(e: MotorError<PwmE, In1E, In2E>) -> Self {
        match e {
            MotorError::Pwm(e) => Self::Pwm(e.kind()),
            MotorError::In1(e) => Self::In1(e.kind()),
            MotorError::In2(e) => Self::In2(e.kind()),
            MotorError::InvalidSpeed => Self::InvalidSpeed,
        }
    }
}

impl fmt::Display for MotorErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Pwm(k) => write!(f, "motor PWM error: {k}"),
            Self::In1(k) => write!(f, "motor IN1 pin error: {k}"),
            Self::In2(k) => write!(f, "motor IN2 pin error: {k}"),
            Self::InvalidSpeed => f.write_str("motor speed fraction not in [-1, 1]"),
        }
    }
}

impl core::error::Error for MotorErrorKind {}

/// A `Copy` summary of a [`DiffDriveError`]: which wheel failed and how, or a bad speed.
///
/// ```
/// use core::error::Error as _;
/// use embedded_hal::pwm;
/// use firmware::drivers::motor::{DiffDriveErrorKind, MotorErrorKind};
///
/// let e = DiffDriveErrorKind::Left(MotorErrorKind::Pwm(pwm::ErrorKind::Other));
/// assert_eq!(e.to_string(), "left motor error");
/// assert!(e.source().is_some(), "the channel's error is kept");
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiffDriveErrorKind {
    /// The left channel failed.
    Left(MotorErrorKind),
    /// The right channel failed.
    Right(MotorErrorKind),
    /// A wheel fraction was NaN or outside [-1, 1]; neither wheel was changed.
    InvalidSpeed,
}

impl<LE, RE> From<DiffDriveError<LE, RE>> for DiffDriveErrorKind
where
    MotorErrorKind: From<LE> + From<RE>,
{
    fn from(e: DiffDriveError<LE, RE>) -> Self {
        match e {
            DiffDriveError::Left(e) => Self::Left(e.into()),
            DiffDriveError::Right(e) => Self::Right(e.into()),
            DiffDriveError::InvalidSpeed => Self::InvalidSpeed,
        }
    }
}

impl fmt::Display for DiffDriveErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Left(_) => "left motor error",
            Self::Right(_) => "right motor error",
            Self::InvalidSpeed => "wheel speed fraction not in [-1, 1]",
        })
    }
}

impl core::error::Error for DiffDriveErrorKind {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Left(k) | Self::Right(k) => Some(k),
            Self::InvalidSpeed => None,
        }
    }
}

/// Left and right wheel channels of a differential-drive robot, owned.
///
/// ```
/// use firmware::drivers::motor::{DiffDriveError, DiffDriveMotors, MotorChannel};
///
/// struct Wheel;
/// impl MotorChannel for Wheel {
///     type Error = ();
///     fn set_speed(&mut self, _: f32) -> Result<(), ()> { Ok(()) }
///     fn brake(&mut self) -> Result<(), ()> { Ok(()) }
///     fn coast(&mut self) -> Result<(), ()> { Ok(()) }
/// }
/// let mut drive = DiffDriveMotors::new(Wheel, Wheel);
/// assert_eq!(drive.set_wheels(0.5, 0.4), Ok(()));
/// // One bad wheel speed refuses the whole command.
/// assert_eq!(drive.set_wheels(0.5, -1.2), Err(DiffDriveError::InvalidSpeed));
/// ```
#[derive(Debug)]
pub struct DiffDriveMotors<L, R> {
    /// Left wheel channel.
    left: L,
    /// Right wheel channel.
    right: R,
}

impl<L: MotorChannel, R: MotorChannel> DiffDriveMotors<L, R> {
    /// Pairs two channels (each already in its own safe state, e.g. from [`HBridge::new`]).
    pub fn new(left: L, right: R) -> Self {
        Self { left, right }
    }

    /// Gives the channels back.
    pub fn release(self) -> (L, R) {
        (self.left, self.right)
    }

    /// Drives the left wheel at `left_fraction` and the right at `right_fraction`, each in
    /// [-1, 1], left first.
    ///
    /// If either channel fails, both are braked (best effort, errors from braking ignored)
    /// so one working wheel never drives on alone.
    ///
    /// # Errors
    ///
    /// [`DiffDriveError::InvalidSpeed`] if either fraction is NaN or outside [-1, 1], with
    /// neither wheel changed; [`DiffDriveError::Left`] / [`DiffDriveError::Right`] with the
    /// failing channel's error.
    pub fn set_wheels(
        &mut self,
        left_fraction: f32,
        right_fraction: f32,
    ) -> Result<(), DiffDriveError<L::Error, R::Error>> {
        let valid = |f: f32| (-1.0..=1.0).contains(&f);
        if !(valid(left_fraction) && valid(right_fraction)) {
            return Err(DiffDriveError::InvalidSpeed);
        }
        let result = match self.left.set_speed(left_fraction) {
            Err(e) => Err(DiffDriveError::Left(e)),
            Ok(()) => self.right.set_speed(right_fraction).map_err(DiffDriveError::Right),
        };
        if result.is_err() {
            // Safety first: the reported error is the original one, not the brakes'.
            let _ = self.left.brake();
            let _ = self.right.brake();
        }
        result
    }

    /// Brakes both wheels, left then right; the right is braked even if the left fails.
    ///
    /// # Errors
    ///
    /// [`DiffDriveError::Left`] if the left channel failed (the right was still braked),
    /// else [`DiffDriveError::Right`] if the right failed.
    pub fn stop(&mut self) -> Result<(), DiffDriveError<L::Error, R::Error>> {
        let left = self.left.brake();
        let right = self.right.brake();
        left.map_err(DiffDriveError::Left)?;
        right.map_err(DiffDriveError::Right)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;

    use super::*;
    use embedded_hal_mock::eh1::MockError;
    use embedded_hal_mock::eh1::digital::{Mock as Pin, State, Transaction as P};
    use embedded_hal_mock::eh1::pwm::{Mock as Pwm, Transaction as D};
    use proptest::prelude::*;
    use std::io::ErrorKind;
    use std::string::ToString;
    use std::vec;

    fn fault() -> MockError {
        MockError::Io(ErrorKind::NotConnected)
    }

    /// Mocks for one channel, with `new()`'s coast (duty 0, IN1 low, IN2 low) expected first.
    struct Parts {
        pwm: Pwm,
        in1: Pin,
        in2: Pin,
    }

    impl Parts {
        fn new(pwm: &[D], in1: &[P], in2: &[P]) -> Self {
            let with = |first: P, rest: &[P]| {
                let mut v = vec![first];
                v.extend_from_slice(rest);
                v
            };
            let mut d = vec![D::set_duty_cycle(0)];
            d.extend_from_slice(pwm);
            Parts {
                pwm: Pwm::new(&d),
                in1: Pin::new(&with(P::set(State::Low), in1)),
                in2: Pin::new(&with(P::set(State::Low), in2)),
            }
        }

        fn bridge(&self) -> HBridge<Pwm, Pin, Pin> {
            HBridge::new(self.pwm.clone(), self.in1.clone(), self.in2.clone()).unwrap()
        }

        fn done(mut self) {
            self.pwm.done();
            self.in1.done();
            self.in2.done();
        }
    }

    #[test]
    fn new_coasts_at_zero_duty_duty_first() {
        let parts = Parts::new(&[], &[], &[]);
        let bridge = parts.bridge();
        let (_pwm, _in1, _in2) = bridge.release();
        parts.done();
    }

    #[test]
    fn new_reports_the_failing_part() {
        let cases = [
            (
                vec![D::set_duty_cycle(0).with_error(fault())],
                vec![],
                vec![],
                MotorError::Pwm(fault()),
            ),
            (
                vec![D::set_duty_cycle(0)],
                vec![P::set(State::Low).with_error(fault())],
                vec![],
                MotorError::In1(fault()),
            ),
            (
                vec![D::set_duty_cycle(0)],
                vec![P::set(State::Low)],
                vec![P::set(State::Low).with_error(fault())],
                MotorError::In2(fault()),
            ),
        ];
        for (pwm, in1, in2, expected) in cases {
            let (mut pwm, mut in1, mut in2) = (Pwm::new(&pwm), Pin::new(&in1), Pin::new(&in2));
            let err = HBridge::new(pwm.clone(), in1.clone(), in2.clone()).unwrap_err();
            assert_eq!(err, expected);
            pwm.done();
            in1.done();
            in2.done();
        }
    }

    #[test]
    fn forward_sets_in2_low_then_in1_high_then_the_duty() {
        let parts = Parts::new(
            &[D::max_duty_cycle(1000), D::set_duty_cycle(500)],
            &[P::set(State::High)],
            &[P::set(State::Low)],
        );
        parts.bridge().set_speed(0.5).unwrap();
        parts.done();
    }

    #[test]
    fn reverse_sets_in1_low_then_in2_high_then_the_magnitude_as_duty() {
        let parts = Parts::new(
            &[D::max_duty_cycle(1000), D::set_duty_cycle(250)],
            &[P::set(State::Low)],
            &[P::set(State::High)],
        );
        parts.bridge().set_speed(-0.25).unwrap();
        parts.done();
    }

    #[test]
    fn full_speed_either_way_is_the_maximum_duty() {
        let parts = Parts::new(
            &[
                D::max_duty_cycle(255),
                D::set_duty_cycle(255),
                D::max_duty_cycle(255),
                D::set_duty_cycle(255),
            ],
            &[P::set(State::High), P::set(State::Low)],
            &[P::set(State::Low), P::set(State::High)],
        );
        let mut bridge = parts.bridge();
        bridge.set_speed(1.0).unwrap();
        bridge.set_speed(-1.0).unwrap();
        parts.done();
    }

    #[test]
    fn zero_speed_is_forward_at_zero_duty_and_duty_rounds_to_nearest() {
        let parts = Parts::new(
            &[
                D::max_duty_cycle(100),
                D::set_duty_cycle(0),
                D::max_duty_cycle(100),
                D::set_duty_cycle(33),
                D::max_duty_cycle(100),
                D::set_duty_cycle(67),
            ],
            &[P::set(State::High), P::set(State::High), P::set(State::High)],
            &[P::set(State::Low), P::set(State::Low), P::set(State::Low)],
        );
        let mut bridge = parts.bridge();
        bridge.set_speed(0.0).unwrap();
        bridge.set_speed(0.333).unwrap();
        bridge.set_speed(0.666).unwrap();
        parts.done();
    }

    #[test]
    fn invalid_speed_is_refused_and_touches_nothing() {
        let parts = Parts::new(&[], &[], &[]);
        let mut bridge = parts.bridge();
        for bad in [f32::NAN, 1.0001, -1.5, f32::INFINITY, f32::NEG_INFINITY] {
            assert_eq!(bridge.set_speed(bad), Err(MotorError::InvalidSpeed), "{bad}");
        }
        parts.done();
    }

    #[test]
    fn brake_zeroes_the_duty_then_drives_both_pins_high() {
        let parts =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        parts.bridge().brake().unwrap();
        parts.done();
    }

    #[test]
    fn coast_zeroes_the_duty_then_drives_both_pins_low() {
        let parts = Parts::new(
            &[D::max_duty_cycle(100), D::set_duty_cycle(40), D::set_duty_cycle(0)],
            &[P::set(State::High), P::set(State::Low)],
            &[P::set(State::Low), P::set(State::Low)],
        );
        let mut bridge = parts.bridge();
        bridge.set_speed(0.4).unwrap();
        bridge.coast().unwrap();
        parts.done();
    }

    #[test]
    fn set_speed_reports_each_failing_part_and_stops_there() {
        // IN2 (first pin going forward) fails: IN1 and PWM are not touched.
        let parts = Parts::new(&[], &[], &[P::set(State::Low).with_error(fault())]);
        assert_eq!(parts.bridge().set_speed(0.5), Err(MotorError::In2(fault())));
        parts.done();
        // IN1 fails going forward.
        let parts =
            Parts::new(&[], &[P::set(State::High).with_error(fault())], &[P::set(State::Low)]);
        assert_eq!(parts.bridge().set_speed(0.5), Err(MotorError::In1(fault())));
        parts.done();
        // IN1 (first pin in reverse) fails.
        let parts = Parts::new(&[], &[P::set(State::Low).with_error(fault())], &[]);
        assert_eq!(parts.bridge().set_speed(-0.5), Err(MotorError::In1(fault())));
        parts.done();
        // IN2 fails in reverse.
        let parts =
            Parts::new(&[], &[P::set(State::Low)], &[P::set(State::High).with_error(fault())]);
        assert_eq!(parts.bridge().set_speed(-0.5), Err(MotorError::In2(fault())));
        parts.done();
        // PWM fails.
        let parts = Parts::new(
            &[D::max_duty_cycle(100), D::set_duty_cycle(50).with_error(fault())],
            &[P::set(State::High)],
            &[P::set(State::Low)],
        );
        assert_eq!(parts.bridge().set_speed(0.5), Err(MotorError::Pwm(fault())));
        parts.done();
    }

    #[test]
    fn brake_reports_each_failing_part_and_stops_there() {
        let parts = Parts::new(&[D::set_duty_cycle(0).with_error(fault())], &[], &[]);
        assert_eq!(parts.bridge().brake(), Err(MotorError::Pwm(fault())));
        parts.done();
        let parts =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High).with_error(fault())], &[]);
        assert_eq!(parts.bridge().brake(), Err(MotorError::In1(fault())));
        parts.done();
        let parts = Parts::new(
            &[D::set_duty_cycle(0)],
            &[P::set(State::High)],
            &[P::set(State::High).with_error(fault())],
        );
        assert_eq!(parts.bridge().brake(), Err(MotorError::In2(fault())));
        parts.done();
    }

    #[test]
    fn coast_reports_each_failing_part_and_stops_there() {
        let parts = Parts::new(&[D::set_duty_cycle(0).with_error(fault())], &[], &[]);
        assert_eq!(parts.bridge().coast(), Err(MotorError::Pwm(fault())));
        parts.done();
        let parts =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::Low).with_error(fault())], &[]);
        assert_eq!(parts.bridge().coast(), Err(MotorError::In1(fault())));
        parts.done();
        let parts = Parts::new(
            &[D::set_duty_cycle(0)],
            &[P::set(State::Low)],
            &[P::set(State::Low).with_error(fault())],
        );
        assert_eq!(parts.bridge().coast(), Err(MotorError::In2(fault())));
        parts.done();
    }

    #[test]
    fn motor_error_exposes_the_hal_error_as_source() {
        use core::error::Error as _;
        let e: MotorError<MockError, MockError, MockError> = MotorError::In1(fault());
        assert_eq!(e.to_string(), "motor IN1 pin error");
        assert_eq!(e.source().map(|s| s.to_string()), Some(fault().to_string()));
        let e: MotorError<MockError, MockError, MockError> = MotorError::InvalidSpeed;
        assert!(e.source().is_none());
        let d: DiffDriveError<MockError, MockError> = DiffDriveError::Right(fault());
        assert_eq!(d.source().map(|s| s.to_string()), Some(fault().to_string()));
    }

    #[test]
    fn set_wheels_drives_left_then_right() {
        let left = Parts::new(
            &[D::max_duty_cycle(100), D::set_duty_cycle(80)],
            &[P::set(State::High)],
            &[P::set(State::Low)],
        );
        let right = Parts::new(
            &[D::max_duty_cycle(100), D::set_duty_cycle(20)],
            &[P::set(State::Low)],
            &[P::set(State::High)],
        );
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        drive.set_wheels(0.8, -0.2).unwrap();
        let (_l, _r) = drive.release();
        left.done();
        right.done();
    }

    #[test]
    fn set_wheels_refuses_a_bad_fraction_for_either_wheel_unchanged() {
        let left = Parts::new(&[], &[], &[]);
        let right = Parts::new(&[], &[], &[]);
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        assert_eq!(drive.set_wheels(f32::NAN, 0.0), Err(DiffDriveError::InvalidSpeed));
        assert_eq!(drive.set_wheels(0.0, 2.0), Err(DiffDriveError::InvalidSpeed));
        left.done();
        right.done();
    }

    #[test]
    fn set_wheels_fault_on_one_wheel_brakes_both() {
        // Left fails on its PWM: right is never driven, both are braked.
        let left = Parts::new(
            &[
                D::max_duty_cycle(100),
                D::set_duty_cycle(50).with_error(fault()),
                D::set_duty_cycle(0),
            ],
            &[P::set(State::High), P::set(State::High)],
            &[P::set(State::Low), P::set(State::High)],
        );
        let right =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        assert_eq!(drive.set_wheels(0.5, 0.5), Err(DiffDriveError::Left(MotorError::Pwm(fault()))));
        left.done();
        right.done();

        // Right fails on IN2: the left, already driving, is braked too.
        let left = Parts::new(
            &[D::max_duty_cycle(100), D::set_duty_cycle(50), D::set_duty_cycle(0)],
            &[P::set(State::High), P::set(State::High)],
            &[P::set(State::Low), P::set(State::High)],
        );
        let right = Parts::new(
            &[D::set_duty_cycle(0)],
            &[P::set(State::High)],
            &[P::set(State::Low).with_error(fault()), P::set(State::High)],
        );
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        assert_eq!(
            drive.set_wheels(0.5, 0.5),
            Err(DiffDriveError::Right(MotorError::In2(fault())))
        );
        left.done();
        right.done();
    }

    #[test]
    fn stop_brakes_both_wheels() {
        let left =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        let right =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        drive.stop().unwrap();
        left.done();
        right.done();
    }

    #[test]
    fn stop_still_brakes_the_right_wheel_when_the_left_fails() {
        let left = Parts::new(&[D::set_duty_cycle(0).with_error(fault())], &[], &[]);
        let right =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        assert_eq!(drive.stop(), Err(DiffDriveError::Left(MotorError::Pwm(fault()))));
        left.done();
        right.done();

        let left =
            Parts::new(&[D::set_duty_cycle(0)], &[P::set(State::High)], &[P::set(State::High)]);
        let right = Parts::new(&[D::set_duty_cycle(0).with_error(fault())], &[], &[]);
        let mut drive = DiffDriveMotors::new(left.bridge(), right.bridge());
        assert_eq!(drive.stop(), Err(DiffDriveError::Right(MotorError::Pwm(fault()))));
        left.done();
        right.done();
    }

    proptest! {
        #[test]
        fn duty_is_the_rounded_magnitude_and_never_above_max(
            fraction in -1.0f32..=1.0,
            max in any::<u16>(),
        ) {
            let duty = duty_for(fraction, max);
            prop_assert!(duty <= max);
            let exact = f64::from(fraction).abs() * f64::from(max);
            prop_assert!((f64::from(duty) - exact).abs() <= 0.5 + exact * 1e-6);
            prop_assert_eq!(duty_for(-fraction, max), duty);
        }
    }
}
