//! Differential-drive robot kinematics integrated at a fixed simulation step.
//!
//! Where it sits: [`crate::devices::SimCore`] turns the motor channels' duty cycles into
//! wheel speed targets and calls [`DiffDrive::step`] once per simulation sub-step; the world
//! then checks the disk of radius δ ([`DiffDrive::radius_m`]) for collisions. Wheel speeds
//! approach their targets under an acceleration limit; within a step they are taken as their
//! average, and the pose moves along the exact circular arc for that (v, ω). All maths via
//! `libm`; nothing panics (non-finite inputs are treated as zero).
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use firmware::geometry::{Pose, within, wrap_angle};

use crate::validate::{check, positive};

/// Which wheel a motor channel drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The left wheel.
    Left,
    /// The right wheel.
    Right,
}

/// Geometry and limits of a differential-drive robot with a round body.
///
/// Defaults: wheel base 0.3 m, body radius δ = 0.2 m, wheel speed limit 0.5 m/s, wheel
/// acceleration limit 1.0 m/s².
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffDrive {
    /// Distance between the two wheels' contact points, metres.
    pub wheel_base_m: f32,
    /// Radius δ of the round body used for collisions, metres.
    pub radius_m: f32,
    /// Largest wheel ground speed either way, m/s.
    pub max_wheel_speed_mps: f32,
    /// Largest change of a wheel's ground speed, m/s².
    pub max_wheel_accel_mps2: f32,
}

impl Default for DiffDrive {
    fn default() -> Self {
        Self {
            wheel_base_m: 0.3,
            radius_m: 0.2,
            max_wheel_speed_mps: 0.5,
            max_wheel_accel_mps2: 1.0,
        }
    }
}

/// A [`DiffDrive`] field that is not a finite positive number.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DriveError {
    /// `wheel_base_m` is not finite and positive.
    WheelBase,
    /// `radius_m` is not finite and positive.
    Radius,
    /// `max_wheel_speed_mps` is not finite and positive.
    MaxWheelSpeed,
    /// `max_wheel_accel_mps2` is not finite and positive.
    MaxWheelAccel,
}

impl DriveError {
    /// Name of the bad field, as spelled in [`DiffDrive`].
    pub fn field(&self) -> &'static str {
        match self {
            Self::WheelBase => "wheel_base_m",
            Self::Radius => "radius_m",
            Self::MaxWheelSpeed => "max_wheel_speed_mps",
            Self::MaxWheelAccel => "max_wheel_accel_mps2",
        }
    }
}

impl fmt::Display for DriveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} must be a finite number above zero", self.field())
    }
}

impl core::error::Error for DriveError {}

/// Pose and wheel ground speeds of the robot at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotState {
    /// Position and heading in the world frame.
    pub pose: Pose,
    /// Left wheel ground speed, m/s (positive = forward).
    pub left_mps: f32,
    /// Right wheel ground speed, m/s (positive = forward).
    pub right_mps: f32,
}

impl RobotState {
    /// The robot standing still at `pose`.
    pub const fn at(pose: Pose) -> Self {
        Self { pose, left_mps: 0.0, right_mps: 0.0 }
    }

    /// Forward speed of the body centre, m/s.
    pub fn linear_mps(&self) -> f32 {
        0.5 * (self.left_mps + self.right_mps)
    }

    /// Turn rate, rad/s counter-clockwise.
    pub fn angular_radps(&self, drive: &DiffDrive) -> f32 {
        (self.right_mps - self.left_mps) / drive.wheel_base_m
    }
}

fn finite_or_zero(x: f32) -> f32 {
    if x.is_finite() { x } else { 0.0 }
}

/// Moves `current` toward `target` by at most `max_change` (≥ 0).
fn approach(current: f32, target: f32, max_change: f32) -> f32 {
    let delta = within(target - current, -max_change, max_change);
    current + delta
}

impl DiffDrive {
    /// Checks every field, in declaration order (each finite and positive); the error names
    /// the first bad one.
    ///
    /// # Errors
    /// The [`DriveError`] of the first bad field.
    ///
    /// ```
    /// use hal_sim::robot::{DiffDrive, DriveError};
    /// let d = DiffDrive { radius_m: 0.0, ..DiffDrive::default() };
    /// assert_eq!(d.validate(), Err(DriveError::Radius));
    /// assert_eq!(DriveError::Radius.field(), "radius_m");
    /// ```
    pub fn validate(&self) -> Result<(), DriveError> {
        use DriveError as E;
        check(positive(self.wheel_base_m), E::WheelBase)?;
        check(positive(self.radius_m), E::Radius)?;
        check(positive(self.max_wheel_speed_mps), E::MaxWheelSpeed)?;
        check(positive(self.max_wheel_accel_mps2), E::MaxWheelAccel)?;
        Ok(())
    }

    /// Wheel speed targets (m/s) for body speed `linear_mps` and turn rate `angular_radps`,
    /// before any limit.
    pub fn wheel_speeds(&self, linear_mps: f32, angular_radps: f32) -> (f32, f32) {
        let half = 0.5 * angular_radps * self.wheel_base_m;
        (linear_mps - half, linear_mps + half)
    }

    /// The state `dt_s` seconds after `s` with wheel speed targets in m/s, each wheel
    /// accelerating at most `max_wheel_accel_mps2`.
    ///
    /// Targets are clamped to ±`max_wheel_speed_mps`; non-finite targets or `dt_s` count as 0.
    pub fn step(
        &self,
        s: &RobotState,
        left_target_mps: f32,
        right_target_mps: f32,
        dt_s: f32,
    ) -> RobotState {
        let a = self.max_wheel_accel_mps2;
        self.step_limited(s, left_target_mps, right_target_mps, a, a, dt_s)
    }

    /// Like [`DiffDrive::step`], with a separate acceleration limit (m/s², ≥ 0) per wheel,
    /// e.g. a slower deceleration for a coasting motor.
    pub fn step_limited(
        &self,
        s: &RobotState,
        left_target_mps: f32,
        right_target_mps: f32,
        left_accel_mps2: f32,
        right_accel_mps2: f32,
        dt_s: f32,
    ) -> RobotState {
        let (lt, rt, la, ra) =
            (left_target_mps, right_target_mps, left_accel_mps2, right_accel_mps2);
        self.step_slipping(s, [lt, rt], [la, ra], dt_s, [1.0, 1.0])
    }

    /// Like [`DiffDrive::step_limited`] (targets and accelerations left then right), with
    /// wheels that slip: each wheel's ground travel is `keep` (in [0, 1], left then right) of
    /// what it turns. The returned wheel speeds are how fast the wheels turn; the pose moves by
    /// what reached the ground.
    pub fn step_slipping(
        &self,
        s: &RobotState,
        [left_target_mps, right_target_mps]: [f32; 2],
        [left_accel_mps2, right_accel_mps2]: [f32; 2],
        dt_s: f32,
        [keep_left, keep_right]: [f32; 2],
    ) -> RobotState {
        let dt = finite_or_zero(dt_s).max(0.0);
        let vmax = finite_or_zero(self.max_wheel_speed_mps).abs();
        let lt = within(finite_or_zero(left_target_mps), -vmax, vmax);
        let rt = within(finite_or_zero(right_target_mps), -vmax, vmax);
        let la = finite_or_zero(left_accel_mps2).abs() * dt;
        let ra = finite_or_zero(right_accel_mps2).abs() * dt;
        let l0 = finite_or_zero(s.left_mps);
        let r0 = finite_or_zero(s.right_mps);
        let l1 = approach(l0, lt, la);
        let r1 = approach(r0, rt, ra);

        // Speeds change linearly within the step; their average, less the slip, drives the
        // arc.
        let kl = finite_or_zero(keep_left).clamp(0.0, 1.0);
        let kr = finite_or_zero(keep_right).clamp(0.0, 1.0);
        let (left, right) = (kl * (l0 + l1), kr * (r0 + r1));
        let v = 0.25 * (left + right);
        let base = self.wheel_base_m;
        let omega = if base.is_finite() && base > 0.0 { 0.5 * (right - left) / base } else { 0.0 };
        RobotState { pose: arc(s.pose, v, omega, dt), left_mps: l1, right_mps: r1 }
    }
}

/// The pose after moving at constant (v, ω) for `dt` seconds along the exact arc.
///
/// Chord form: the displacement is v·dt·sinc(ω·dt/2) along the mean heading θ + ω·dt/2,
/// which is exact for any ω and well-conditioned as ω → 0.
fn arc(p: Pose, v_mps: f32, omega_radps: f32, dt_s: f32) -> Pose {
    let dtheta = omega_radps * dt_s;
    let half = 0.5 * dtheta;
    let sinc = if half.abs() < 1e-4 { 1.0 - half * half / 6.0 } else { libm::sinf(half) / half };
    let chord = v_mps * dt_s * sinc;
    let mean = p.heading_rad + half;
    let mut out = p;
    out.position.x += chord * libm::cosf(mean);
    out.position.y += chord * libm::sinf(mean);
    out.heading_rad = wrap_angle(p.heading_rad + dtheta);
    out
}
