//! The robot's devices as the control loop sees them — [`Ranger`] (the sonar ring),
//! [`Drive`] (the wheels), [`PoseSource`] (odometry or localisation) — and the adapters over
//! the embedded-hal drivers.
//!
//! Where it sits in DESIGN.md's flow: the two ends of the loop. The first box (the SRF08 ring
//! of [`crate::drivers::sonar`]) is a [`Ranger`]; the last (the H-bridges of
//! [`crate::drivers::motor`]) a [`Drive`] through [`MotorDrive`]. The caller owns them in a
//! [`Hardware`] and lends it to each [`ControlLoop::step`](super::ControlLoop::step); the
//! simulator implements the same traits over its world.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. A sonar fault is a `Reading::Invalid`, never an error; a
//! motor fault is an [`Error::Drive`] that keeps the driver's error as its source.

use crate::drivers::motor::{DiffDriveMotors, MotorChannel, MotorErrorKind};
use crate::drivers::sonar::{Reading, SonarRing};
use crate::error::Error;
use crate::geometry::{Pose, within};

/// The sonar ring, as the control loop sees it.
///
/// Group `g` of `groups()` holds the transducers `k` with `k % groups() == g`, in increasing
/// `k` (the driver's schedule: never two ring neighbours together).
pub trait Ranger {
    /// Number of firing groups.
    fn groups(&self) -> usize;
    /// Starts ranging on every transducer of `group`; returns at once.
    fn fire(&mut self, group: usize);
    /// Collects `group`'s readings, member `j` into `out[j]` (at most `out.len()`). A
    /// transducer that faulted or is not ready reads `Reading::Invalid`; this never fails.
    fn collect(&mut self, group: usize, out: &mut [Reading]);
}

/// The wheels, as the control loop sees them.
pub trait Drive {
    /// Drives the wheels at these ground speeds, m/s (positive forward).
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors refuse or fault.
    fn set_wheel_speeds(&mut self, left_mps: f32, right_mps: f32) -> Result<(), Error>;
    /// Stops both wheels at once (brake).
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault.
    fn stop(&mut self) -> Result<(), Error>;
}

/// Where the robot is: odometry ([`Odometry`](super::Odometry)) or localisation.
pub trait PoseSource {
    /// The robot's pose now.
    fn pose(&mut self) -> Pose;
}

/// The robot's devices, owned by the caller and lent to each step.
#[derive(Debug)]
pub struct Hardware<R, D, P> {
    /// The sonar ring.
    pub ranger: R,
    /// The wheels.
    pub drive: D,
    /// The pose source.
    pub pose: P,
}

/// The SRF08 ring as a [`Ranger`]: bus faults and unready transducers read `Invalid`.
impl<I2C: embedded_hal::i2c::I2c, const N: usize> Ranger for SonarRing<I2C, N> {
    fn groups(&self) -> usize {
        SonarRing::groups(self)
    }

    fn fire(&mut self, group: usize) {
        if self.start_group(group).is_err() {
            log::warn!("sonar: cannot fire group {group}");
        }
    }

    fn collect(&mut self, group: usize, out: &mut [Reading]) {
        out.fill(Reading::Invalid);
        let Ok(readings) = self.collect_group(group) else { return };
        for (slot, k) in out.iter_mut().zip(self.group_members(group)) {
            *slot = readings.get(k).flatten().unwrap_or(Reading::Invalid);
        }
    }
}

/// Differential-drive motors as a [`Drive`]: wheel speeds in m/s become fractions of
/// `max_wheel_speed_mps`, clamped to [-1, 1].
#[derive(Debug)]
pub struct MotorDrive<L, R> {
    motors: DiffDriveMotors<L, R>,
    max_wheel_speed_mps: f32,
}

impl<L: MotorChannel, R: MotorChannel> MotorDrive<L, R> {
    /// Wraps `motors` whose full drive moves a wheel at `max_wheel_speed_mps`.
    pub fn new(motors: DiffDriveMotors<L, R>, max_wheel_speed_mps: f32) -> Self {
        Self { motors, max_wheel_speed_mps }
    }

    /// Gives the motors back.
    pub fn release(self) -> DiffDriveMotors<L, R> {
        self.motors
    }

    fn fraction(&self, mps: f32) -> f32 {
        let f = mps / self.max_wheel_speed_mps;
        if f.is_finite() { within(f, -1.0, 1.0) } else { 0.0 }
    }
}

/// A motor fault keeps which wheel and part failed, with the HAL's error kind.
impl<L: MotorChannel, R: MotorChannel> Drive for MotorDrive<L, R>
where
    MotorErrorKind: From<L::Error> + From<R::Error>,
{
    fn set_wheel_speeds(&mut self, left_mps: f32, right_mps: f32) -> Result<(), Error> {
        let (l, r) = (self.fraction(left_mps), self.fraction(right_mps));
        Ok(self.motors.set_wheels(l, r)?)
    }

    fn stop(&mut self) -> Result<(), Error> {
        Ok(self.motors.stop()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drivers::motor::{DiffDriveErrorKind, MotorError};
    use core::error::Error as _;
    use embedded_hal::{digital, pwm};

    /// A channel whose PWM always fails.
    struct Broken;
    impl MotorChannel for Broken {
        type Error = MotorError<pwm::ErrorKind, digital::ErrorKind, digital::ErrorKind>;
        fn set_speed(&mut self, _: f32) -> Result<(), Self::Error> {
            Err(MotorError::Pwm(pwm::ErrorKind::Other))
        }
        fn brake(&mut self) -> Result<(), Self::Error> {
            Err(MotorError::In1(digital::ErrorKind::Other))
        }
        fn coast(&mut self) -> Result<(), Self::Error> {
            Ok(())
        }
    }

    #[test]
    fn a_motor_fault_keeps_the_wheel_and_the_part_that_failed() {
        let mut drive = MotorDrive::new(DiffDriveMotors::new(Broken, Broken), 0.5);
        let kind = MotorErrorKind::Pwm(pwm::ErrorKind::Other);
        let e = drive.set_wheel_speeds(0.25, 0.25);
        assert_eq!(e, Err(Error::Drive(DiffDriveErrorKind::Left(kind))));
        assert!(e.is_err_and(|e| e.source().and_then(|s| s.source()).is_some()));
        let stop = MotorErrorKind::In1(digital::ErrorKind::Other);
        assert_eq!(drive.stop(), Err(Error::Drive(DiffDriveErrorKind::Left(stop))));
    }
}
