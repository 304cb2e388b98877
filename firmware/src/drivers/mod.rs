//! Drivers for the robot's hardware over embedded-hal 1.0 traits.
pub mod motor;
pub mod sonar;
