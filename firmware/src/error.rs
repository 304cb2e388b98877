//! The firmware's error: one small `Copy` enum wrapping every stage's and driver's error.
//!
//! Where it sits: every fallible call of DESIGN.md's flow — configuration, grid, solver,
//! tracer, path memory, sonar and motors — returns its own small error; [`Error`] wraps them
//! through `From`, keeping each as its [`source`](core::error::Error::source), so
//! [`crate::control::ControlLoop::step`] has one `Result` type (STYLE habit 6). The drivers'
//! errors are generic over their bus or pins; [`Error`] keeps their `Copy` summaries
//! ([`SonarErrorKind`], [`DiffDriveErrorKind`]) with the embedded-hal error kind. A bad
//! sensor reading is never an error: it is a `Reading::Invalid` value.

use core::fmt;

use crate::config::ConfigError;
use crate::drivers::motor::{DiffDriveError, DiffDriveErrorKind, MotorErrorKind};
use crate::drivers::sonar::{self, SonarErrorKind};
use crate::field::TraceError;
use crate::grid::GridError;
use crate::memory::AttemptsFull;
use crate::solver::SolverError;

/// Anything that can go wrong in the planner and control loop.
///
/// ```
/// use firmware::config::ConfigError;
/// use firmware::error::Error;
///
/// let e: Error = ConfigError::SonarRange.into();
/// assert_eq!(e, Error::Config(ConfigError::SonarRange));
/// assert_eq!(e.to_string(), "config field `sonar_range_m` is out of range");
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Error {
    /// The configuration was refused (names the field).
    Config(ConfigError),
    /// A local-grid operation was refused.
    Grid(GridError),
    /// The Eq. 3 solve was refused.
    Solver(SolverError),
    /// The streamline trace was refused.
    Trace(TraceError),
    /// The path memory cannot open another attempt.
    PathFull(AttemptsFull),
    /// The sonar ring faulted as a whole (single readings fault as `Reading::Invalid`).
    Sonar(SonarErrorKind),
    /// The motors refused a command or faulted.
    Drive(DiffDriveErrorKind),
    /// The call does not fit the loop's state (e.g. a new attempt while one is running).
    Busy,
}

impl From<ConfigError> for Error {
    fn from(e: ConfigError) -> Self {
        Error::Config(e)
    }
}

impl From<GridError> for Error {
    fn from(e: GridError) -> Self {
        Error::Grid(e)
    }
}

impl From<SolverError> for Error {
    fn from(e: SolverError) -> Self {
        Error::Solver(e)
    }
}

impl From<TraceError> for Error {
    fn from(e: TraceError) -> Self {
        Error::Trace(e)
    }
}

impl From<AttemptsFull> for Error {
    fn from(e: AttemptsFull) -> Self {
        Error::PathFull(e)
    }
}

impl From<SonarErrorKind> for Error {
    fn from(e: SonarErrorKind) -> Self {
        Error::Sonar(e)
    }
}

/// A sonar driver error over an embedded-hal bus, as its kind.
impl<E: embedded_hal::i2c::Error> From<sonar::Error<E>> for Error {
    fn from(e: sonar::Error<E>) -> Self {
        Error::Sonar(e.into())
    }
}

impl From<DiffDriveErrorKind> for Error {
    fn from(e: DiffDriveErrorKind) -> Self {
        Error::Drive(e)
    }
}

/// A motor driver error over embedded-hal parts, as its kind.
impl<LE, RE> From<DiffDriveError<LE, RE>> for Error
where
    MotorErrorKind: From<LE> + From<RE>,
{
    fn from(e: DiffDriveError<LE, RE>) -> Self {
        Error::Drive(e.into())
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config(e) => e.fmt(f),
            Error::Grid(e) => write!(f, "grid: {e}"),
            Error::Solver(e) => write!(f, "solver: {e}"),
            Error::Trace(e) => write!(f, "trace: {e}"),
            Error::PathFull(e) => write!(f, "path memory: {e}"),
            Error::Sonar(e) => write!(f, "sonar ring fault: {e}"),
            Error::Drive(e) => write!(f, "motor drive fault: {e}"),
            Error::Busy => f.write_str("not possible in the control loop's current state"),
        }
    }
}

impl core::error::Error for Error {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Error::Config(e) => Some(e),
            Error::Grid(e) => Some(e),
            Error::Solver(e) => Some(e),
            Error::Trace(e) => Some(e),
            Error::PathFull(e) => Some(e),
            Error::Sonar(e) => Some(e),
            Error::Drive(e) => Some(e),
            Error::Busy => None,
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::drivers::motor::MotorError;
    use core::error::Error as _;
    use embedded_hal::{digital, i2c, pwm};
    use std::string::ToString;

    #[test]
    fn wraps_stage_errors_with_their_source() {
        let e = Error::from(SolverError::NoSink);
        assert_eq!(e, Error::Solver(SolverError::NoSink));
        assert!(e.source().is_some());
        assert!(e.to_string().starts_with("solver: "));
        assert_eq!(Error::from(GridError::Blocked), Error::Grid(GridError::Blocked));
        assert_eq!(Error::from(TraceError::StartBlocked), Error::Trace(TraceError::StartBlocked));
        assert_eq!(Error::from(AttemptsFull), Error::PathFull(AttemptsFull));
        assert!(Error::Busy.source().is_none());
    }

    #[test]
    fn driver_errors_keep_which_part_failed_and_the_hal_kind() {
        type Channel = MotorError<pwm::ErrorKind, digital::ErrorKind, digital::ErrorKind>;
        let motor: DiffDriveError<Channel, Channel> =
            DiffDriveError::Right(MotorError::Pwm(pwm::ErrorKind::Other));
        let e = Error::from(motor);
        let kind = MotorErrorKind::Pwm(pwm::ErrorKind::Other);
        assert_eq!(e, Error::Drive(DiffDriveErrorKind::Right(kind)));
        assert_eq!(e.to_string(), "motor drive fault: right motor error");
        let wheel = e.source().and_then(|s| s.source()).map(|s| s.to_string());
        assert!(wheel.is_some_and(|w| w.starts_with("motor PWM error: ")), "the channel's error");
        let sonar = Error::from(sonar::Error::I2c(i2c::ErrorKind::Bus));
        assert_eq!(sonar, Error::Sonar(SonarErrorKind::I2c(i2c::ErrorKind::Bus)));
        assert!(sonar.source().is_some());
    }
}
