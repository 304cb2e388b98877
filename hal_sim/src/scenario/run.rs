//! `[run]`: attempts, control rate, time limit per attempt and seed.
//!
//! Where it sits: under [`super`]; [`RawRun`] is the table as written (every key defaulted)
//! and its `check` turns it into a [`RunSpec`].

use serde::Deserialize;

use super::check::Checker;
use super::{
    DEFAULT_ATTEMPTS, DEFAULT_MAX_TIME_S, DEFAULT_RATE_HZ, DEFAULT_SEED, MAX_ATTEMPTS, MAX_RATE_HZ,
    MAX_TIME_S, ScenarioError,
};

/// The run limits of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSpec {
    /// First attempt plus improved attempts.
    pub attempts: u32,
    /// Control rate, Hz.
    pub rate_hz: f32,
    /// Simulated time limit per attempt, seconds.
    pub max_time_s: f32,
    /// Seed of every random generator in the run.
    pub seed: u64,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            attempts: DEFAULT_ATTEMPTS,
            rate_hz: DEFAULT_RATE_HZ,
            max_time_s: DEFAULT_MAX_TIME_S,
            seed: DEFAULT_SEED,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawRun {
    pub(super) attempts: u32,
    pub(super) rate_hz: f64,
    pub(super) max_time: f64,
    pub(super) seed: u64,
}

impl Default for RawRun {
    fn default() -> Self {
        Self {
            attempts: DEFAULT_ATTEMPTS,
            rate_hz: f64::from(DEFAULT_RATE_HZ),
            max_time: f64::from(DEFAULT_MAX_TIME_S),
            seed: DEFAULT_SEED,
        }
    }
}

impl RawRun {
    /// `[run]`: 1..=[`MAX_ATTEMPTS`] attempts, a rate in (0, [`MAX_RATE_HZ`]], a time limit
    /// in (0, [`MAX_TIME_S`]], any seed.
    pub(super) fn check(&self, c: &Checker<'_>) -> Result<RunSpec, ScenarioError> {
        if self.attempts == 0 || self.attempts > MAX_ATTEMPTS {
            return Err(c.err(
                "run.attempts",
                format_args!("must be 1..={MAX_ATTEMPTS}, got {}", self.attempts),
            ));
        }
        let rate_hz = c.positive_at_most("run.rate_hz", self.rate_hz, MAX_RATE_HZ)?;
        let max_time_s = c.positive_at_most("run.max_time", self.max_time, MAX_TIME_S)?;
        Ok(RunSpec { attempts: self.attempts, rate_hz, max_time_s, seed: self.seed })
    }
}
