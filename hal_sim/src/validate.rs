//! The one shape of every `validate()` in hal_sim, and the predicates they use.
//!
//! Where it sits: under the checked types ([`crate::robot::DiffDrive`],
//! [`crate::sonar::SonarModel`], [`crate::sim::SimSetup`]), `no_std`. Each `validate` checks its
//! fields in declaration order as a list of `check(condition, Error::Field)?` and returns the
//! first failure; each error enum names its field with `field()`, as the firmware's
//! `Config::validate` does. The scenario file is checked once at the edge, table by table, by
//! `crate::scenario` (whose errors also name the file).

/// `Err(error)` unless `ok`.
pub(crate) fn check<E>(ok: bool, error: E) -> Result<(), E> {
    if ok { Ok(()) } else { Err(error) }
}

/// Finite and above zero.
pub(crate) fn positive(x: f32) -> bool {
    x.is_finite() && x > 0.0
}

/// Finite and at least zero.
pub(crate) fn non_negative(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}
