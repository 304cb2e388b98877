//! hal_sim: the world the ehpf firmware lives in on the host.
//!
//! It answers the sonar's bus transactions by ray casting, turns motor duty cycles into
//! differential-drive motion, checks collisions, and (with the `std` feature) reads scenario
//! files and maps, runs the `ehpf-sim` CLI, measures runs and draws them. The firmware never
//! sees the world, only its devices — exactly as on a robot.
//!
//! The core (world, ray casting, kinematics, devices) is `no_std` with fixed capacities; the
//! default `std` feature adds files, CLI, baselines, metrics and pictures.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod devices;
pub mod map;
pub mod paper;
pub mod rng;
pub mod robot;
pub mod sim;
pub mod sonar;
mod validate;
pub mod world;

#[cfg(feature = "std")]
pub mod baseline;
#[cfg(feature = "std")]
pub mod bench;
#[cfg(feature = "std")]
pub mod compare;
#[cfg(feature = "std")]
pub mod report;
#[cfg(feature = "std")]
pub mod scenario;
#[cfg(feature = "std")]
pub mod svg;
#[cfg(feature = "std")]
pub mod testkit;
