//! Wheel encoders: the trait a quadrature timer gives, beside the embedded-hal ones.
//!
//! Where it sits (DESIGN.md, "Data through one control cycle"): under the pose source. A
//! wheel's quadrature encoder feeds a hardware timer in encoder mode, whose counter register
//! counts up as the wheel turns forward and down as it turns back, wrapping at 2¹⁶. That
//! register is all an [`Encoder`] is: [`Encoder::count`] reads it. The odometry
//! ([`crate::control::Odometry`]) reads both wheels' counters once per cycle and integrates
//! the wrapping differences ([`ticks_since`]) into the pose.
//!
//! embedded-hal 1.0 has no encoder trait, so this one is shaped like its others: an
//! [`ErrorType`] whose [`Error`] maps to a small `#[non_exhaustive]` [`ErrorKind`] (a register
//! read over a bus, e.g. an SPI counter chip, can fail; a timer register read never does),
//! and a blanket impl for `&mut T`.
//!
//! # No-panic contract
//!
//! Nothing here panics: [`ticks_since`] is wrapping arithmetic.

use core::fmt;

/// What kind of fault an encoder read had, for code generic over the encoder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The counter could not be read (a bus error, a timer not running).
    Other,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Other => f.write_str("the encoder counter could not be read"),
        }
    }
}

impl core::error::Error for ErrorKind {}

/// An encoder error: anything that says which [`ErrorKind`] it is.
pub trait Error: fmt::Debug {
    /// The kind of fault.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// The error type of an [`Encoder`].
pub trait ErrorType {
    /// What a failed read returns.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

/// One wheel's quadrature counter.
///
/// The count rises by one per tick of forward wheel travel and falls when the wheel turns
/// back, wrapping from 65535 to 0 (and back), exactly as a 16-bit timer in encoder mode.
/// Read it at least once per 32767 ticks of travel, or the wrap is ambiguous.
///
/// ```
/// use firmware::drivers::encoder::{Encoder, ErrorKind, ErrorType, ticks_since};
///
/// /// A timer whose register reads 65530, then 4 (10 ticks forward across the wrap).
/// struct Timer(&'static [u16]);
/// impl ErrorType for Timer {
///     type Error = ErrorKind;
/// }
/// impl Encoder for Timer {
///     fn count(&mut self) -> Result<u16, ErrorKind> {
///         let (first, rest) = self.0.split_first().ok_or(ErrorKind::Other)?;
///         self.0 = rest;
///         Ok(*first)
///     }
/// }
/// let mut t = Timer(&[65_530, 4]);
/// let before = t.count()?;
/// assert_eq!(ticks_since(before, t.count()?), 10);
/// // A read that fails is an error value, never a panic:
/// assert_eq!(t.count(), Err(ErrorKind::Other));
/// # Ok::<(), ErrorKind>(())
/// ```
pub trait Encoder: ErrorType {
    /// The counter now.
    ///
    /// # Errors
    /// The encoder's error when the counter cannot be read.
    fn count(&mut self) -> Result<u16, Self::Error>;
}

impl<T: Encoder + ?Sized> Encoder for &mut T {
    fn count(&mut self) -> Result<u16, Self::Error> {
        T::count(self)
    }
}

/// Ticks from `before` to `now` on a 16-bit counter: the wrapping difference, read as the
/// shorter way round (−32768..=32767).
#[inline]
pub fn ticks_since(before: u16, now: u16) -> i16 {
    now.wrapping_sub(before) as i16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_since_is_wrap_safe_both_ways() {
        assert_eq!(ticks_since(10, 25), 15);
        assert_eq!(ticks_since(25, 10), -15);
        assert_eq!(ticks_since(65_535, 0), 1);
        assert_eq!(ticks_since(0, 65_535), -1);
        assert_eq!(ticks_since(65_000, 200), 736);
        assert_eq!(ticks_since(200, 65_000), -736);
        assert_eq!(ticks_since(0, 32_767), 32_767);
        assert_eq!(ticks_since(0, 32_768), -32_768, "half way round reads backwards");
    }

    #[test]
    fn an_error_kind_is_its_own_kind_and_says_what_failed() {
        assert_eq!(ErrorKind::Other.kind(), ErrorKind::Other);
        extern crate std;
        use std::string::ToString;
        assert_eq!(ErrorKind::Other.to_string(), "the encoder counter could not be read");
    }
}
