//! `[robot]`: start, goal, radius δ and top speed.
//!
//! Where it sits: under [`super`]; [`RawRobot`] is the table as written (degrees, f64,
//! defaults filled in by serde) and its `check` turns it into a [`RobotSpec`].

use firmware::geometry::{Pose, Vec2, wrap_angle};
use serde::Deserialize;

use super::check::Checker;
use super::{
    DEFAULT_MAX_SPEED_M_S, DEFAULT_RADIUS_M, MAX_ROBOT_RADIUS_M, MAX_SPEED_M_S, ScenarioError,
};

/// The robot of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSpec {
    /// Start pose (position in metres, heading in radians).
    pub start: Pose,
    /// Goal position, metres.
    pub goal: Vec2,
    /// Radius δ of the robot's disk, metres.
    pub radius_m: f32,
    /// Top speed, m/s.
    pub max_speed_m_s: f32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRobot {
    pub(super) start: Vec<f64>,
    pub(super) goal: Vec<f64>,
    #[serde(default = "default_radius")]
    pub(super) radius: f64,
    #[serde(default = "default_max_speed")]
    pub(super) max_speed: f64,
}

fn default_radius() -> f64 {
    f64::from(DEFAULT_RADIUS_M)
}

fn default_max_speed() -> f64 {
    f64::from(DEFAULT_MAX_SPEED_M_S)
}

impl RawRobot {
    /// `[robot]` in SI units and radians: radius in (0, [`MAX_ROBOT_RADIUS_M`]], top speed in
    /// (0, [`MAX_SPEED_M_S`]], a start of two or three finite numbers (the heading in degrees,
    /// wrapped), a goal of two.
    pub(super) fn check(&self, c: &Checker<'_>) -> Result<RobotSpec, ScenarioError> {
        let radius_m = c.positive_at_most("robot.radius", self.radius, MAX_ROBOT_RADIUS_M)?;
        let max_speed_m_s = c.positive_at_most("robot.max_speed", self.max_speed, MAX_SPEED_M_S)?;
        let start = match self.start.as_slice() {
            [x, y] | [x, y, _] => {
                let heading_deg = self.start.get(2).copied().unwrap_or(0.0);
                Pose::new(
                    c.coordinate("robot.start[0]", *x)?,
                    c.coordinate("robot.start[1]", *y)?,
                    wrap_angle(
                        c.within("robot.start[2]", heading_deg, -3600.0, 3600.0)?.to_radians(),
                    ),
                )
            }
            other => {
                return Err(c.err(
                    "robot.start",
                    format_args!(
                        "expected [x, y] or [x, y, heading_deg], got {} number(s)",
                        other.len()
                    ),
                ));
            }
        };
        let goal = match self.goal.as_slice() {
            [x, y] => {
                Vec2::new(c.coordinate("robot.goal[0]", *x)?, c.coordinate("robot.goal[1]", *y)?)
            }
            other => {
                return Err(c.err(
                    "robot.goal",
                    format_args!("expected [x, y], got {} number(s)", other.len()),
                ));
            }
        };
        Ok(RobotSpec { start, goal, radius_m, max_speed_m_s })
    }
}
