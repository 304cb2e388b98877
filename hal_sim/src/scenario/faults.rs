//! `[faults]`: the simulated faults of a run, every one off unless given.
//!
//! Where it sits: under [`super`]; [`RawFaults`] is the table as written (degrees, seconds,
//! f64, transducer indices) and its `check` turns it into the [`Faults`] that
//! [`crate::faults`] models, bounded by what the simulation can honour: probabilities in
//! [0, 1], a specular limit in [0°, 90°], slip up to 0.9, a drift within
//! ±90°/m, transducer indices on the ring (each once, none both stuck and dead), a motor fault
//! within [`MAX_TIME_S`] of simulated time.

use serde::Deserialize;

use super::check::Checker;
use super::{MAX_TIME_S, ScenarioError};
use crate::faults::Faults;

/// [`crate::faults::MAX_WHEEL_SLIP`] as the file writes it.
const MAX_WHEEL_SLIP: f64 = 0.9;

#[derive(Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub(super) struct RawFaults {
    pub(super) crosstalk: f64,
    pub(super) specular_deg: f64,
    pub(super) ghost: f64,
    pub(super) stuck: Vec<i64>,
    pub(super) dead: Vec<i64>,
    pub(super) bus_timeout: f64,
    pub(super) wheel_slip: f64,
    pub(super) odometry_drift_deg_per_m: f64,
    pub(super) motor_fault_s: f64,
}

impl RawFaults {
    /// `[faults]` in SI units and radians for a ring of `sonar_count` transducers.
    pub(super) fn check(
        &self,
        c: &Checker<'_>,
        sonar_count: usize,
    ) -> Result<Faults, ScenarioError> {
        let crosstalk = c.within("faults.crosstalk", self.crosstalk, 0.0, 1.0)?;
        let specular_deg = c.within("faults.specular_deg", self.specular_deg, 0.0, 90.0)?;
        let ghost = c.within("faults.ghost", self.ghost, 0.0, 1.0)?;
        let stuck = transducers(c, "faults.stuck", &self.stuck, sonar_count)?;
        let dead = transducers(c, "faults.dead", &self.dead, sonar_count)?;
        if let Some(both) = (0..sonar_count).find(|&i| Faults::has(stuck & dead, i)) {
            return Err(c.err(
                "faults.dead",
                format_args!(
                    "transducer {both} is listed as stuck too; a transducer is one or the other"
                ),
            ));
        }
        let bus_timeout = c.within("faults.bus_timeout", self.bus_timeout, 0.0, 1.0)?;
        let wheel_slip = c.within("faults.wheel_slip", self.wheel_slip, 0.0, MAX_WHEEL_SLIP)?;
        let drift_deg = c.within(
            "faults.odometry_drift_deg_per_m",
            self.odometry_drift_deg_per_m,
            -90.0,
            90.0,
        )?;
        let motor_fault_s =
            c.within("faults.motor_fault_s", self.motor_fault_s, 0.0, MAX_TIME_S)?;
        let motor_fault_us =
            (motor_fault_s > 0.0).then(|| (f64::from(motor_fault_s) * 1e6).round() as u64);
        Ok(Faults {
            crosstalk,
            specular_rad: specular_deg.to_radians(),
            ghost,
            stuck,
            dead,
            bus_timeout,
            wheel_slip,
            odometry_drift_rad_per_m: drift_deg.to_radians(),
            motor_fault_us,
        })
    }
}

/// Transducer indices as a set: each on the ring (`0..count`) and listed once.
fn transducers(
    c: &Checker<'_>,
    field: &str,
    indices: &[i64],
    count: usize,
) -> Result<u16, ScenarioError> {
    let mut set = 0u16;
    for (k, &i) in indices.iter().enumerate() {
        let index = usize::try_from(i).ok().filter(|&i| i < count).ok_or_else(|| {
            c.err(
                format!("{field}[{k}]"),
                format_args!(
                    "transducer {i} is not on the ring of {count} (0..={})",
                    count.saturating_sub(1)
                ),
            )
        })?;
        if Faults::has(set, index) {
            return Err(
                c.err(format!("{field}[{k}]"), format_args!("transducer {i} is listed twice"))
            );
        }
        set |= 1 << index;
    }
    Ok(set)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_slip_bound_is_the_simulations() {
        assert_eq!(super::MAX_WHEEL_SLIP as f32, crate::faults::MAX_WHEEL_SLIP);
    }
}
