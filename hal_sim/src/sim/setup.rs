//! What a [`super::Simulation`] is built from: the firmware's configuration and a simulated
//! robot that agrees with it, from the paper's constants or from a scenario.
//!
//! Where it sits: the first thing a run builds. [`SimSetup::paper`] is what the chip runs
//! (no_std, from [`crate::paper`]); [`SimSetup::from_scenario`] is the host's (`std`). Both
//! take the plant from [`plant_for`], and [`SimSetup::validate`] checks once that the firmware
//! and the plant describe the same robot.

use core::fmt;

use firmware::config::{Config, ConfigError};
use firmware::drivers::sonar::MAX_RANGING_TIME_US;
use firmware::geometry::{Pose, Vec2};

use crate::devices::SimCore;
use crate::paper;
use crate::robot::DiffDrive;
#[cfg(feature = "std")]
use crate::scenario::Scenario;
use crate::sonar::SonarModel;
use crate::validate::check;
use crate::world::World;

/// Wheel acceleration limit of the simulated plant, m/s²: at least the firmware's
/// `max_accel_mps2`, so every command it gives can be followed.
pub const PLANT_WHEEL_ACCEL_MPS2: f32 = 1.0;

/// Everything a [`Simulation`](super::Simulation) is built from: the firmware's configuration, the simulated
/// robot and sonar, start, goal and run limits. [`SimSetup::validate`] checks that the
/// firmware and the plant agree on the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SimSetup {
    /// The firmware's configuration.
    pub config: Config,
    /// The simulated robot's geometry and limits.
    pub drive: DiffDrive,
    /// The simulated sonar ring.
    pub sonar: SonarModel,
    /// Start pose of every attempt.
    pub start: Pose,
    /// The goal.
    pub goal: Vec2,
    /// First attempt plus improved attempts, ≥ 1.
    pub attempts: u32,
    /// Simulated time limit of one attempt, µs.
    pub max_time_us: u64,
    /// Seed of the sonar's noise and dropouts.
    pub seed: u64,
}

/// Why a [`SimSetup`] cannot run, naming the setting (a scenario key where there is one).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SetupError {
    /// The firmware refused its configuration.
    Config(ConfigError),
    /// The simulated robot is invalid (`robot.*`).
    Drive(crate::robot::DriveError),
    /// The simulated sonar is invalid (`sonar.*`).
    Sonar(crate::sonar::SonarError),
    /// The firmware and the plant disagree on this setting.
    Mismatch(&'static str),
    /// `run.rate_hz` is not a whole number of hertz in 1..=1000.
    Rate,
    /// The control period is shorter than the sonar's ranging time, so no reading would
    /// ever be ready (`run.rate_hz`).
    RateTooHighForSonar,
    /// `run.attempts` is 0.
    Attempts,
    /// `run.max_time` is not above zero.
    MaxTime,
}

impl SetupError {
    /// The scenario key (or firmware config field) at fault.
    pub fn field(&self) -> &'static str {
        match self {
            SetupError::Config(e) => e.field(),
            SetupError::Drive(_) => "robot",
            SetupError::Sonar(_) => "sonar",
            SetupError::Mismatch(f) => f,
            SetupError::Rate | SetupError::RateTooHighForSonar => "run.rate_hz",
            SetupError::Attempts => "run.attempts",
            SetupError::MaxTime => "run.max_time",
        }
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SetupError::Config(e) => write!(f, "{}: the firmware refuses it ({e})", e.field()),
            SetupError::Drive(e) => write!(f, "robot: {e}"),
            SetupError::Sonar(e) => write!(f, "sonar: {e}"),
            SetupError::Mismatch(field) => {
                write!(f, "{field}: the firmware's value differs from the simulated robot's")
            }
            SetupError::Rate => write!(f, "run.rate_hz: must be a whole number of Hz in 1..=1000"),
            SetupError::RateTooHighForSonar => write!(
                f,
                "run.rate_hz: the control period must be at least the sonar's ranging time \
                 ({} ms), so at most {} Hz",
                MAX_RANGING_TIME_US / 1000,
                1_000_000 / MAX_RANGING_TIME_US
            ),
            SetupError::Attempts => write!(f, "run.attempts: must be at least 1"),
            SetupError::MaxTime => write!(f, "run.max_time: must be above zero"),
        }
    }
}

impl core::error::Error for SetupError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            SetupError::Config(e) => Some(e),
            SetupError::Drive(e) => Some(e),
            SetupError::Sonar(e) => Some(e),
            _ => None,
        }
    }
}

impl SimSetup {
    /// The paper's scenario (§III) from constants: start, goal, δ and top speed of
    /// [`crate::paper`]; the firmware's default sonar ring (16 sonars of ε = 3 m and 25°, no
    /// noise) and rate (10 Hz); 3 attempts of at most 600 s, seed 1 — the same run as
    /// `scenarios/paper-single-obstacle.toml` and `ehpf-sim run` without a file.
    pub fn paper() -> Self {
        let config = robot_config(paper::ROBOT_RADIUS_M, paper::MAX_SPEED_MPS);
        let (drive, sonar) = plant_for(&config);
        Self {
            config,
            drive,
            sonar,
            start: paper::START,
            goal: paper::GOAL,
            attempts: 3,
            max_time_us: 600_000_000,
            seed: 1,
        }
    }

    /// Checks the firmware's configuration, the plant, and that both describe the same robot
    /// (radius, sonar ring, wheel base and speed; the plant's acceleration at least the
    /// firmware's), then the run's limits, in that order; the error names the first setting at
    /// fault ([`SetupError::field`]).
    ///
    /// # Errors
    /// The first [`SetupError`] found.
    pub fn validate(&self) -> Result<(), SetupError> {
        use SetupError as E;
        let (c, d, s) = (&self.config, &self.drive, &self.sonar);
        c.validate().map_err(E::Config)?;
        d.validate().map_err(E::Drive)?;
        s.validate().map_err(E::Sonar)?;
        let same = |a: f32, b: f32| (a - b).abs() <= 1e-6 * a.abs().max(1.0);
        check(same(c.robot_radius_m, d.radius_m), E::Mismatch("robot.radius"))?;
        check(c.sonar_count == s.count, E::Mismatch("sonar.count"))?;
        check(same(c.sonar_range_m, s.range_m), E::Mismatch("sonar.range"))?;
        check(same(c.sonar_beam_rad, s.beam_rad), E::Mismatch("sonar.beam"))?;
        check(same(c.sonar_mount_radius_m, s.mount_radius_m), E::Mismatch("sonar mount radius"))?;
        check(same(c.wheel_base_m, d.wheel_base_m), E::Mismatch("wheel base"))?;
        check(same(c.max_wheel_speed_mps, d.max_wheel_speed_mps), E::Mismatch("robot.max_speed"))?;
        check(c.max_accel_mps2 <= d.max_wheel_accel_mps2, E::Mismatch("wheel acceleration"))?;
        let ranging_us = u64::from(s.ranging_time_us.max(MAX_RANGING_TIME_US));
        check(c.period_us() >= ranging_us, E::RateTooHighForSonar)?;
        check(self.attempts >= 1, E::Attempts)?;
        check(self.max_time_us > 0, E::MaxTime)?;
        Ok(())
    }

    /// The simulation core for this setup in `world`: the robot at the start, time 0.
    pub fn core<'w, 'm>(&self, world: &'w World<'m>) -> SimCore<'w, 'm> {
        SimCore::new(world, self.drive, self.sonar, self.start, self.seed)
    }
}

#[cfg(feature = "std")]
impl SimSetup {
    /// The setup of `scenario`: the firmware's configuration from its robot, sonar and rate
    /// (every other firmware setting at its default), and the plant that agrees with it
    /// ([`plant_for`]) with the scenario's sonar noise and dropouts.
    ///
    /// # Errors
    /// A [`SetupError`] naming the scenario key at fault (`run.rate_hz` not a whole number or
    /// faster than the sonar, a robot the firmware cannot plan for).
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, SetupError> {
        let (r, s, run) = (&scenario.robot, &scenario.sonar, &scenario.run);
        let rate = run.rate_hz;
        if !((1.0..=1000.0).contains(&rate) && rate.fract() == 0.0) {
            return Err(SetupError::Rate);
        }
        let config = Config {
            sonar_count: s.count,
            sonar_beam_rad: s.beam_rad,
            sonar_range_m: s.range_m,
            rate_hz: rate as u32,
            mode: scenario.planner.mode,
            ..robot_config(r.radius_m, r.max_speed_m_s)
        };
        let (drive, sonar) = plant_for(&config);
        let setup = Self {
            config,
            drive,
            sonar: SonarModel { noise_m: s.noise_m, dropout: s.dropout, ..sonar },
            start: r.start,
            goal: r.goal,
            attempts: run.attempts,
            max_time_us: (f64::from(run.max_time_s) * 1e6).round() as u64,
            seed: run.seed,
        };
        setup.validate()?;
        Ok(setup)
    }
}

/// The firmware's default configuration for a robot of radius δ = `radius_m` (body and sonar
/// mount) and top speed `speed_mps` (body and wheels).
fn robot_config(radius_m: f32, speed_mps: f32) -> Config {
    Config {
        robot_radius_m: radius_m,
        sonar_mount_radius_m: radius_m,
        max_speed_mps: speed_mps,
        max_wheel_speed_mps: speed_mps,
        ..Config::default()
    }
}

/// The simulated robot that agrees with `config`: its radius, wheel base and wheel speed
/// limit, an acceleration limit of at least [`PLANT_WHEEL_ACCEL_MPS2`], and its sonar ring
/// (count, range, beam, mount radius) without noise or dropouts.
pub fn plant_for(config: &Config) -> (DiffDrive, SonarModel) {
    let drive = DiffDrive {
        wheel_base_m: config.wheel_base_m,
        radius_m: config.robot_radius_m,
        max_wheel_speed_mps: config.max_wheel_speed_mps,
        max_wheel_accel_mps2: PLANT_WHEEL_ACCEL_MPS2.max(config.max_accel_mps2),
    };
    let sonar = SonarModel {
        count: config.sonar_count,
        range_m: config.sonar_range_m,
        beam_rad: config.sonar_beam_rad,
        mount_radius_m: config.sonar_mount_radius_m,
        ..SonarModel::default()
    };
    (drive, sonar)
}

#[cfg(test)]
#[allow(clippy::panic)]
mod tests {
    use super::*;

    #[test]
    fn paper_setup_is_consistent_and_starts_clear_of_the_paper_obstacle() {
        let s = SimSetup::paper();
        assert_eq!(s.validate(), Ok(()));
        let w = paper::world().unwrap_or_else(|e| panic!("{e}"));
        assert!(!w.disk_collides(s.start.position, s.drive.radius_m));
    }

    #[test]
    fn a_plant_that_disagrees_with_the_firmware_is_refused_by_name() {
        let mut s = SimSetup::paper();
        s.drive.radius_m = 0.25;
        assert_eq!(s.validate(), Err(SetupError::Mismatch("robot.radius")));
        let mut s = SimSetup::paper();
        s.sonar.count = 8;
        assert_eq!(s.validate(), Err(SetupError::Mismatch("sonar.count")));
        let mut s = SimSetup::paper();
        s.config.rate_hz = 20;
        assert_eq!(s.validate(), Err(SetupError::RateTooHighForSonar));
        assert_eq!(SetupError::RateTooHighForSonar.field(), "run.rate_hz");
        let s = SimSetup { attempts: 0, ..SimSetup::paper() };
        assert_eq!(s.validate(), Err(SetupError::Attempts));
    }

    #[test]
    fn a_bad_plant_is_named_and_kept_as_the_source() {
        let paper = SimSetup::paper();
        let s = SimSetup { drive: DiffDrive { radius_m: 0.0, ..paper.drive }, ..paper };
        let e = SetupError::Drive(crate::robot::DriveError::Radius);
        assert_eq!(s.validate(), Err(e));
        assert_eq!(e.to_string(), "robot: radius_m must be a finite number above zero");
        let source = core::error::Error::source(&e).map(|s| s.to_string());
        assert_eq!(source.as_deref(), Some("radius_m must be a finite number above zero"));
    }
}
