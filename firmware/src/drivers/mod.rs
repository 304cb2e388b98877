//! Drivers for the robot's hardware over embedded-hal 1.0 traits.
//!
//! Where they sit (DESIGN.md, "Data through one control cycle"): the two ends of the loop.
//! [`sonar::SonarRing`] turns I2C transactions with SRF08-class rangers into per-transducer
//! [`sonar::Reading`]s for `sensing` (paper Step 1); [`motor::DiffDriveMotors`] turns the
//! wheel fractions from `control` into PWM duty and H-bridge direction pins. Both own their
//! bus or pins (`new` → `release`), put the device in a documented safe state in `new`, never
//! block, never panic, and turn hardware faults into values (an `Invalid` reading, an error
//! naming the failed part). [`encoder::Encoder`] is the wheel counter a quadrature timer
//! gives, read by the odometry ([`crate::control::Odometry`]).
pub mod encoder;
pub mod motor;
pub mod sonar;
