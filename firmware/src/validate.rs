//! One shape for every configuration check: each field in declaration order, as
//! `require(condition, Error::Field)?`, so the error names the first bad field.
//!
//! Where it sits: at the edge of DESIGN.md's flow (STYLE habit 8). [`Config::validate`],
//! [`TraceConfig::validate`] and [`SonarConfig::validate`] are written with these helpers and
//! run once, before anything is built from the configuration; inner code relies on that
//! check.
//!
//! ```
//! use firmware::validate::{positive, require};
//!
//! #[derive(Debug, PartialEq)]
//! enum BadField { Step }
//! let step_m = f32::NAN;
//! assert_eq!(require(positive(step_m), BadField::Step), Err(BadField::Step));
//! ```
//!
//! [`Config::validate`]: crate::config::Config::validate
//! [`TraceConfig::validate`]: crate::field::TraceConfig::validate
//! [`SonarConfig::validate`]: crate::drivers::sonar::SonarConfig::validate

/// `Ok(())` if `ok`, else `Err(error)`.
///
/// # Errors
/// `error` when `ok` is false.
pub fn require<E>(ok: bool, error: E) -> Result<(), E> {
    if ok { Ok(()) } else { Err(error) }
}

/// Whether `x` is finite and above zero.
pub fn positive(x: f32) -> bool {
    x.is_finite() && x > 0.0
}

/// Whether `x` is finite and at least zero.
pub fn non_negative(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}
