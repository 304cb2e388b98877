//! The checks every scenario field goes through, each naming the file and the field.
//!
//! Where it sits: under [`super`], used by each table's `check` (`robot.rs`, `sonar.rs`,
//! `run.rs`, `world.rs`): a value is finite and fits an `f32`, then within its bounds, and a
//! failure is one [`ScenarioError`] saying what the value was. [`Pair`] reads exactly two
//! numbers.

use std::fmt;

use firmware::geometry::Vec2;
use serde::Deserialize;

use super::{MAX_COORDINATE_M, ScenarioError};

/// Exactly two numbers, `[x, y]`; serde's `[f64; 2]` would let a third slip through.
#[derive(Clone, Copy, Debug)]
pub(super) struct Pair(pub(super) [f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct PairVisitor;
        impl<'de> serde::de::Visitor<'de> for PairVisitor {
            type Value = Pair;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("[x, y], two numbers")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Pair, A::Error> {
                use serde::de::{Error, IgnoredAny};
                let x: f64 = seq.next_element()?.ok_or_else(|| Error::invalid_length(0, &self))?;
                let y: f64 = seq.next_element()?.ok_or_else(|| Error::invalid_length(1, &self))?;
                let mut n = 2;
                while seq.next_element::<IgnoredAny>()?.is_some() {
                    n += 1;
                }
                if n > 2 {
                    return Err(Error::invalid_length(n, &self));
                }
                Ok(Pair([x, y]))
            }
        }
        deserializer.deserialize_seq(PairVisitor)
    }
}

/// Field checks that name the file and the field.
pub(super) struct Checker<'a> {
    /// The file, as messages name it.
    pub(super) file: &'a str,
}

impl Checker<'_> {
    pub(super) fn err(
        &self,
        field: impl Into<String>,
        message: impl fmt::Display,
    ) -> ScenarioError {
        ScenarioError::new(self.file, field, message)
    }

    /// A finite number that fits an `f32`.
    pub(super) fn finite(&self, field: &str, v: f64) -> Result<f32, ScenarioError> {
        if !v.is_finite() {
            return Err(self.err(field, format_args!("must be a finite number, got {}", num(v))));
        }
        #[allow(clippy::cast_possible_truncation)]
        let f = v as f32;
        if !f.is_finite() {
            return Err(self.err(field, format_args!("out of range, got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number > 0.
    pub(super) fn positive(&self, field: &str, v: f64) -> Result<f32, ScenarioError> {
        let f = self.finite(field, v)?;
        if v <= 0.0 {
            return Err(self.err(field, format_args!("must be > 0, got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number in `lo..=hi`.
    pub(super) fn within(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
    ) -> Result<f32, ScenarioError> {
        let f = self.finite(field, v)?;
        if v < lo || v > hi {
            return Err(self.err(field, format_args!("must be in [{lo}, {hi}], got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number > 0 and ≤ `hi`.
    pub(super) fn positive_at_most(
        &self,
        field: &str,
        v: f64,
        hi: f64,
    ) -> Result<f32, ScenarioError> {
        let f = self.positive(field, v)?;
        if v > hi {
            return Err(self.err(field, format_args!("must be ≤ {hi}, got {}", num(v))));
        }
        Ok(f)
    }

    /// At most `max` entries of `field` (`what` in the message, e.g. `rectangles`).
    pub(super) fn at_most(
        &self,
        field: &str,
        what: &str,
        n: usize,
        max: usize,
    ) -> Result<(), ScenarioError> {
        if n > max {
            return Err(self.err(field, format_args!("too many {what}: {n}, at most {max}")));
        }
        Ok(())
    }

    /// A coordinate: a finite number within ±[`MAX_COORDINATE_M`].
    pub(super) fn coordinate(&self, field: &str, v: f64) -> Result<f32, ScenarioError> {
        self.within(field, v, -MAX_COORDINATE_M, MAX_COORDINATE_M)
    }

    /// Two coordinates, `field[0]` and `field[1]`.
    pub(super) fn point(&self, field: &str, Pair(p): Pair) -> Result<Vec2, ScenarioError> {
        Ok(Vec2::new(
            self.coordinate(&format!("{field}[0]"), p[0])?,
            self.coordinate(&format!("{field}[1]"), p[1])?,
        ))
    }
}

/// `v` for a message: plain for ordinary magnitudes, scientific for extreme ones.
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
