//! ehpf firmware: sensor-based robot navigation by evolutionary harmonic potential fields.
//!
//! The robot never knows the whole map. Each planning step it sweeps its sonar ring
//! ([`sensing`], paper Step 1), rasterises what it sensed into a small robot-centred
//! [`grid::LocalGrid`], places a projected point q_p on the edge of the sensed region toward
//! the goal ([`planner`], Steps 2–4), solves the local Laplace problem of Eq. 3 ([`solver`]),
//! follows the field's gradient from q_s to q_p ([`field`]) and repeats; the segments
//! concatenate into the whole path (Eq. 4, [`memory`]) and later attempts improve it
//! ([`improve`], §2.3). [`control`] runs that loop at a fixed rate against the
//! `embedded-hal` [`drivers`].
//!
//! The planner and the control loop are each split by concern, one file per part of the
//! method: `planner/{reach, sight, squeeze, wall, progress, corridor}` beside the decision in
//! `planner/mod.rs`, and `control/{devices, budget, guard, plan, follow, report}` beside the
//! loop in `control/mod.rs`. What the robot has sensed is kept in the [`occupancy`] memory,
//! and the [`route`] field over it guides Step 3 toward the goal (`planner/guided`; the
//! paper's own line of sight stays as `mode = Paper`). Shared pieces sit below them all: [`geometry`], [`config`] (with
//! its checks in the one shape of [`validate`]) and [`error`].
//!
//! The crate is `no_std` and allocation-free: every buffer is sized at compile time (const
//! generics, `heapless`), every loop in a control cycle has a named bound, and nothing in it
//! can panic — fallible things return `Result`, and a faulty sensor reading is a value.
#![no_std]
#![forbid(missing_docs, unsafe_code)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing,
        clippy::unreachable
    )
)]

pub mod config;
pub mod control;
pub mod drivers;
pub mod error;
pub mod field;
pub mod geometry;
pub mod grid;
pub mod improve;
pub mod memory;
pub mod occupancy;
pub mod planner;
pub mod route;
pub mod sector;
pub mod sensing;
pub mod solver;
#[cfg(test)]
mod testkit;
pub mod validate;

pub use geometry::{Pose, Vec2};
