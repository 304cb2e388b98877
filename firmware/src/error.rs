//! The firmware's error values.
