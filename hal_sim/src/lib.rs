//! hal_sim: the world the ehpf firmware lives in on the host.
//!
//! It answers the sonar's bus transactions by ray casting, turns motor duty cycles into
//! differential-drive motion, checks collisions, and (with the `std` feature) reads scenario
//! files and maps, runs the `ehpf-sim` CLI, measures runs and draws them. The firmware never
//! sees the world, only its devices — exactly as on a robot.
//!
//! The core is `no_std` with fixed capacities, so the QEMU board runs the same world:
//! [`world`] (obstacles, ray casts, clearance) over an optional [`map`] grid, [`paper`] (the
//! paper's world as constants), [`robot`] (kinematics), [`sonar`] (the cone model), [`rng`],
//! [`devices`] (the embedded-hal buses, pins and encoders the firmware's drivers talk to),
//! [`faults`] (seeded middleware around those devices: crosstalk, specular misses, ghosts,
//! stuck and dead transducers, bus timeouts, wheel slip, odometry drift, a failing motor) and
//! [`sim`] (the firmware's control loop closed over those devices, with the observers of a
//! run).
//!
//! The default `std` feature adds, layer by layer: `scenario` (the TOML file, checked once at
//! the edge) and the map loaders; in [`sim`], whole runs and their recording; `report`
//! (metrics and the JSON reports); `baseline` (the whole-map planners, listed once in
//! `baseline::ALL`); `compare` and `bench` (EHPF against the baselines, in the same run);
//! `svg` (pictures); `outfile` (output files checked before any work and written
//! atomically); `fuzzing` (the fuzz targets' bodies); and `testkit`, the fixtures the tests
//! and benches share.
#![cfg_attr(not(feature = "std"), no_std)]
#![forbid(unsafe_code)]

pub mod devices;
pub mod faults;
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
pub mod bench_maps;
#[cfg(feature = "std")]
pub mod compare;
#[cfg(feature = "std")]
pub mod dstar;
#[cfg(feature = "std")]
pub mod fuzzing;
#[cfg(feature = "std")]
pub mod infile;
#[cfg(feature = "std")]
pub mod learned;
#[cfg(feature = "std")]
pub mod outfile;
#[cfg(feature = "std")]
pub mod pairs;
#[cfg(feature = "std")]
pub mod report;
#[cfg(feature = "std")]
pub mod scenario;
#[cfg(feature = "std")]
pub mod svg;
#[cfg(feature = "std")]
pub mod testkit;
