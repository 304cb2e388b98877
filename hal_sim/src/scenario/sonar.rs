//! `[sonar]`: the ring's count, range ε, beam, noise and dropouts.
//!
//! Where it sits: under [`super`]; [`RawSonar`] is the table as written (degrees, f64, every
//! key defaulted) and its `check` turns it into a [`SonarSpec`].

use firmware::config::MAX_SONARS;
use serde::Deserialize;

use super::check::Checker;
use super::{
    DEFAULT_SONAR_BEAM_DEG, DEFAULT_SONAR_COUNT, DEFAULT_SONAR_RANGE_M, MAX_SONAR_RANGE_M,
    ScenarioError,
};

/// The sonar ring of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarSpec {
    /// Number of transducers, evenly spaced, 1..=`MAX_SONARS`.
    pub count: usize,
    /// Maximum range ε, metres.
    pub range_m: f32,
    /// Full cone angle of one transducer, radians.
    pub beam_rad: f32,
    /// Standard deviation of the range noise, metres.
    pub noise_m: f32,
    /// Probability that a reading is lost, 0..=1.
    pub dropout: f32,
}

impl Default for SonarSpec {
    fn default() -> Self {
        Self {
            count: DEFAULT_SONAR_COUNT,
            range_m: DEFAULT_SONAR_RANGE_M,
            beam_rad: DEFAULT_SONAR_BEAM_DEG.to_radians(),
            noise_m: 0.0,
            dropout: 0.0,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawSonar {
    pub(super) count: u32,
    pub(super) range: f64,
    pub(super) beam: f64,
    pub(super) noise: f64,
    pub(super) dropout: f64,
}

impl Default for RawSonar {
    fn default() -> Self {
        Self {
            count: DEFAULT_SONAR_COUNT as u32,
            range: f64::from(DEFAULT_SONAR_RANGE_M),
            beam: f64::from(DEFAULT_SONAR_BEAM_DEG),
            noise: 0.0,
            dropout: 0.0,
        }
    }
}

impl RawSonar {
    /// `[sonar]` in SI units and radians: 1..=[`MAX_SONARS`] transducers, a range beyond the
    /// robot's `radius_m` and at most [`MAX_SONAR_RANGE_M`] (an SRF08's), a beam in
    /// (0°, 180°), noise within [0, range], a dropout probability.
    pub(super) fn check(&self, c: &Checker<'_>, radius_m: f32) -> Result<SonarSpec, ScenarioError> {
        let count = usize::try_from(self.count).unwrap_or(usize::MAX);
        if count == 0 || count > MAX_SONARS {
            return Err(c.err(
                "sonar.count",
                format_args!(
                    "must be 1..={MAX_SONARS} (the firmware's largest ring), got {}",
                    self.count
                ),
            ));
        }
        let range_m = c.positive_at_most("sonar.range", self.range, MAX_SONAR_RANGE_M)?;
        if range_m <= radius_m {
            return Err(c.err(
                "sonar.range",
                format_args!("must be beyond the robot radius {radius_m} m, got {range_m}"),
            ));
        }
        let beam_deg = c.positive_at_most("sonar.beam", self.beam, 180.0)?;
        if beam_deg >= 180.0 {
            return Err(c.err("sonar.beam", format_args!("must be below 180, got {beam_deg}")));
        }
        let noise_m = c.within("sonar.noise", self.noise, 0.0, self.range)?;
        let dropout = c.within("sonar.dropout", self.dropout, 0.0, 1.0)?;
        Ok(SonarSpec { count, range_m, beam_rad: beam_deg.to_radians(), noise_m, dropout })
    }
}
