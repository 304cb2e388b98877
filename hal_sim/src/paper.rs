//! The paper's single-obstacle case (§III), as constants: the one place its world is written.
//!
//! Where it sits: beside [`crate::world`], `no_std` and allocation-free, so the chip builds
//! the same world from these constants that the host does. [`world`] is what
//! [`crate::sim::paper_world`] and [`crate::sim::SimSetup::paper`] run (the QEMU board
//! included), what `Scenario::paper_single_obstacle` (the built-in scenario of `ehpf-sim run`)
//! describes, and what every test of the paper's world builds;
//! `scenarios/paper-single-obstacle.toml` writes the same numbers down as a file (a test checks
//! that they agree).
//!
//! ```
//! use firmware::geometry::Vec2;
//! use hal_sim::paper;
//!
//! let world = paper::world().unwrap();
//! assert_eq!(world.max(), paper::ROOM_SIZE_M);
//! assert!(world.is_occupied(Vec2::new(7.0, 7.25)), "inside the 6 m × 0.5 m rectangle");
//! assert!(!world.disk_collides(paper::START.position, paper::ROBOT_RADIUS_M));
//! ```

use firmware::geometry::{Pose, Vec2};

use crate::world::{Rect, World, WorldError};

/// The room: 12 m × 12 m with its origin at (0, 0); its edge is a wall.
pub const ROOM_SIZE_M: Vec2 = Vec2::new(12.0, 12.0);

/// The one obstacle: a 6 m × 0.5 m rectangle from (4, 7) at 0° (x ∈ [4, 10], y ∈ [7, 7.5]).
pub const OBSTACLE: Rect =
    Rect { corner: Vec2::new(4.0, 7.0), length_m: 6.0, width_m: 0.5, heading_rad: 0.0 };

/// Where every attempt starts: (10, 11), heading 0°.
pub const START: Pose = Pose::new(10.0, 11.0, 0.0);

/// The goal: (2, 2).
pub const GOAL: Vec2 = Vec2::new(2.0, 2.0);

/// The robot's radius δ, metres.
pub const ROBOT_RADIUS_M: f32 = 0.2;

/// The robot's top speed, m/s.
pub const MAX_SPEED_MPS: f32 = 0.5;

/// The paper's world: [`ROOM_SIZE_M`] with [`OBSTACLE`] in it.
///
/// # Errors
/// Never for these constants; the `Result` is the world builder's.
pub fn world() -> Result<World<'static>, WorldError> {
    let mut world = World::new(ROOM_SIZE_M)?;
    world.add_rect(OBSTACLE)?;
    Ok(world)
}
