//! The planner's error: one small `Copy` enum wrapping every stage's error.
//!
//! Where it sits: every fallible call of DESIGN.md's flow — configuration, grid, solver,
//! tracer, path memory, sonar and motors — returns its own small error; [`Error`] wraps them
//! through `From` so [`crate::control::ControlLoop::step`] has one `Result` type (STYLE
//! habit 6). A bad sensor reading is never an error: it is a `Reading::Invalid` value.

use core::fmt;

use crate::config::ConfigError;
use crate::field::TraceError;
use crate::grid::GridError;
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
    /// The path memory is full.
    PathFull,
    /// The sonar ring faulted as a whole (single readings fault as `Reading::Invalid`).
    Sonar,
    /// The motors refused a command or faulted.
    Drive,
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

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Config(e) => e.fmt(f),
            Error::Grid(e) => write!(f, "grid: {e}"),
            Error::Solver(e) => write!(f, "solver: {e}"),
            Error::Trace(e) => write!(f, "trace: {e}"),
            Error::PathFull => f.write_str("path memory is full"),
            Error::Sonar => f.write_str("sonar ring fault"),
            Error::Drive => f.write_str("motor drive fault"),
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
            Error::PathFull | Error::Sonar | Error::Drive | Error::Busy => None,
        }
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use core::error::Error as _;
    use std::string::ToString;

    #[test]
    fn wraps_stage_errors_with_their_source() {
        let e = Error::from(SolverError::NoSink);
        assert_eq!(e, Error::Solver(SolverError::NoSink));
        assert!(e.source().is_some());
        assert!(e.to_string().starts_with("solver: "));
        assert_eq!(Error::from(GridError::Blocked), Error::Grid(GridError::Blocked));
        assert_eq!(Error::from(TraceError::StartBlocked), Error::Trace(TraceError::StartBlocked));
        assert!(Error::Drive.source().is_none());
    }
}
