//! The robot this image drives, compiled in: its body and limits, its wheels and encoders,
//! where it starts and where it goes.
//!
//! On the host, `ehpf-sim` reads all of this from a scenario file (`hal_sim::sim::SimSetup`);
//! a robot has no file to read, so here it is a set of constants. Measure your robot, change
//! them here and rebuild. Nothing is trusted blindly: [`crate::run::Mission::start`] checks
//! them at boot (`Config::validate`, `OdometryConfig::validate`, the period against the SRF08's
//! ranging time, the ring's size against the driver's) and a bad value stops the robot before
//! its motors are enabled, with the field's name in the log.
//!
//! **Frame.** Everything is in the odometry frame: its origin is where the robot stands when
//! B1 is pressed, x straight ahead, y to its left (metres), heading 0 along x (radians,
//! counter-clockwise). The goal is given in that frame, so [`GOAL`] = (4, 2) is 4 m ahead
//! and 2 m to the left of the start. There is no map: the robot finds its way with its
//! sonars alone, exactly as in the simulator.

use core::f32::consts::PI;
use firmware::config::{Config, PlannerMode};
use firmware::control::OdometryConfig;
use firmware::geometry::{Pose, Vec2};

/// Where the robot starts each attempt: the origin of the odometry frame, facing +x.
pub const START: Pose = Pose::new(0.0, 0.0, 0.0);

/// Where it goes, metres in the odometry frame: 4 m ahead, 2 m to the left of the start.
pub const GOAL: Vec2 = Vec2::new(4.0, 2.0);

/// The firmware's configuration: [`Config::DEFAULT`] (the paper's robot: δ = 0.2 m, 16
/// SRF08s of ε = 3 m and a 25° cone, 4 firing groups, 10 Hz, 0.5 m/s) with this robot's body
/// and wheels spelled out. As written it is the configuration of the simulator's paper run
/// (`SimSetup::paper`), the one the QEMU board measures, so the time and memory measured there
/// are this loop's. Every field is documented in `firmware/src/config.rs`.
pub const CONFIG: Config = Config {
    // δ: radius of the round body, and of the ring the transducers sit on.
    robot_radius_m: 0.2,
    sonar_mount_radius_m: 0.2,
    // The wheels: distance between their contact points, and the ground speed at full PWM
    // duty (measure it: run both wheels at full duty on a stand and count the encoder).
    wheel_base_m: 0.3,
    max_wheel_speed_mps: 0.5,
    // Top body speed, turn rate and wheel acceleration the loop may command.
    max_speed_mps: 0.5,
    max_turn_rate_rps: 1.5,
    max_accel_mps2: 0.8,
    mode: PlannerMode::Guided,
    ..Config::DEFAULT
};

/// Encoder counts per wheel revolution in quadrature (×4) mode: a 12-line (CPR) motor encoder
/// (48 edges per motor turn) behind a 30:1 gearbox.
pub const ENCODER_COUNTS_PER_REV: f32 = 48.0 * 30.0;

/// Wheel diameter, metres.
pub const WHEEL_DIAMETER_M: f32 = 0.065;

/// The odometry's view of the wheels: ticks per metre of travel (counts per revolution over
/// the wheel's circumference, ≈ 7052 here) and the wheel base of [`CONFIG`].
pub const ODOMETRY: OdometryConfig = OdometryConfig {
    ticks_per_m: ENCODER_COUNTS_PER_REV / (PI * WHEEL_DIAMETER_M),
    wheel_base_m: CONFIG.wheel_base_m,
};

/// Which way each encoder counts. The firmware wants a count that rises as the wheel rolls
/// forward; on a robot the two motors are mirror images, so one of them usually counts the
/// other way. Set `true` for a wheel whose count falls when the robot drives forward (or swap
/// that encoder's A and B wires).
pub const LEFT_ENCODER_REVERSED: bool = false;
/// See [`LEFT_ENCODER_REVERSED`].
pub const RIGHT_ENCODER_REVERSED: bool = true;

/// Longest an attempt may run before the board stops the robot, microseconds (600 s, the
/// simulator's `max_time`). The firmware gives up by itself when the goal is unreachable;
/// this is the board's last resort against a robot that wanders.
pub const MAX_ATTEMPT_US: u64 = 600_000_000;

/// H-bridge PWM frequency, Hz (20 kHz: above hearing; a TB6612FNG takes up to 100 kHz).
pub const PWM_HZ: u32 = 20_000;

/// I2C clock of the sonar ring, Hz (standard mode, the SRF08's).
pub const I2C_HZ: u32 = 100_000;
