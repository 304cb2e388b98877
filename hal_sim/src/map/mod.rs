//! Occupancy maps: the no_std grid the world queries, and (with `std`) ROS map_server and MovingAI loaders.
//!
//! Where it sits: a scenario's `world.map` becomes an [`OccupancyMap`] that
//! [`crate::world::World::from_map`] ray casts against; the firmware never sees it. The grid
//! borrows its cells (`&[u8]`, nonzero = obstacle), row-major with row 0 at the bottom, and
//! `origin` is the world position of cell (0, 0)'s lower-left corner, as in ROS map_server.
//! Everything outside the grid counts as obstacle.
//!
//! No-panic contract: [`OccupancyMap::new`] checks sizes once; after it no accessor panics.
//! The loaders ([`load_ros_yaml`], [`load_movingai`]) return a [`MapLoadError`] for any
//! bytes, and refuse grids over [`MAX_MAP_CELLS`] before allocating them.
//!
//! The grid is this file (`no_std`); with `std`, `load.rs` holds what both loaders share (the
//! owned [`LoadedMap`], its errors, capped reads), `movingai.rs` and `ros.rs` one format each.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use firmware::geometry::Vec2;

/// A borrowed occupancy grid placed in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyMap<'a> {
    cells: &'a [u8],
    grid: Grid,
}

/// Where a grid lies: its size in cells, the side of a cell, and the world position of cell
/// (0, 0)'s lower-left corner.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Grid {
    width: usize,
    height: usize,
    resolution_m: f32,
    origin: Vec2,
}

/// Why an [`OccupancyMap`] could not be made from its parts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapError {
    /// Width or height is zero.
    Empty,
    /// `cells.len()` is not `width × height` (or that product overflows).
    SizeMismatch {
        /// `width × height`, saturated.
        expected: usize,
        /// `cells.len()`.
        actual: usize,
    },
    /// The resolution is not a finite number above zero.
    BadResolution,
    /// The origin, or the far corner origin + size × resolution, is not finite.
    NonFiniteExtent,
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "map has zero width or height"),
            Self::SizeMismatch { expected, actual } => {
                write!(f, "map has {actual} cells, expected width x height = {expected}")
            }
            Self::BadResolution => write!(f, "map resolution must be a finite number above zero"),
            Self::NonFiniteExtent => write!(f, "map origin or extent is not finite"),
        }
    }
}

impl core::error::Error for MapError {}

impl<'a> OccupancyMap<'a> {
    /// A `width × height` grid over `cells` (row 0 = bottom, nonzero = occupied) whose cell
    /// (0, 0) has its lower-left corner at `origin`, each cell `resolution_m` on a side.
    ///
    /// # Errors
    /// [`MapError`] when the sizes disagree, the resolution is not positive or the extent is
    /// not finite.
    ///
    /// ```
    /// use firmware::geometry::Vec2;
    /// use hal_sim::map::{MapError, OccupancyMap};
    /// let cells = [0, 1, 0, 0]; // row 0 (bottom): free, occupied
    /// let m = OccupancyMap::new(&cells, 2, 2, 0.5, Vec2::new(1.0, 1.0)).unwrap();
    /// assert!(m.is_occupied_at(Vec2::new(1.75, 1.25)));
    /// assert!(m.is_occupied_cell(2, 0)); // outside the grid
    /// assert_eq!(
    ///     OccupancyMap::new(&cells, 3, 2, 0.5, Vec2::zeros()),
    ///     Err(MapError::SizeMismatch { expected: 6, actual: 4 })
    /// );
    /// ```
    pub fn new(
        cells: &'a [u8],
        width: usize,
        height: usize,
        resolution_m: f32,
        origin: Vec2,
    ) -> Result<Self, MapError> {
        Self::checked(cells, Grid { width, height, resolution_m, origin })
    }

    /// `cells` laid on `grid`, once the sizes agree and the extent is finite.
    fn checked(cells: &'a [u8], grid: Grid) -> Result<Self, MapError> {
        let Grid { width, height, resolution_m, origin } = grid;
        if width == 0 || height == 0 {
            return Err(MapError::Empty);
        }
        let expected = width.saturating_mul(height);
        if cells.len() != expected {
            return Err(MapError::SizeMismatch { expected, actual: cells.len() });
        }
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(MapError::BadResolution);
        }
        let far = origin + Vec2::new(width as f32, height as f32) * resolution_m;
        if !(origin.x.is_finite() && origin.y.is_finite() && far.x.is_finite() && far.y.is_finite())
        {
            return Err(MapError::NonFiniteExtent);
        }
        Ok(Self { cells, grid })
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.grid.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.grid.height
    }

    /// Side of one cell, metres.
    pub fn resolution_m(&self) -> f32 {
        self.grid.resolution_m
    }

    /// World position of cell (0, 0)'s lower-left corner.
    pub fn origin(&self) -> Vec2 {
        self.grid.origin
    }

    /// World position of the far (upper-right) corner of the grid.
    pub fn far_corner(&self) -> Vec2 {
        self.grid.origin
            + Vec2::new(self.grid.width as f32, self.grid.height as f32) * self.grid.resolution_m
    }

    /// The cells, row-major, row 0 = bottom.
    pub fn cells(&self) -> &'a [u8] {
        self.cells
    }

    /// Whether cell (`col`, `row`) is an obstacle; cells outside the grid are.
    pub fn is_occupied_cell(&self, col: usize, row: usize) -> bool {
        if col >= self.grid.width || row >= self.grid.height {
            return true;
        }
        // row < height and col < width, so row·width + col < cells.len(): no overflow.
        self.cells.get(row * self.grid.width + col).is_none_or(|&c| c != 0)
    }

    /// Like [`OccupancyMap::is_occupied_cell`] for signed indices (negative = outside).
    pub fn is_occupied_signed(&self, col: i64, row: i64) -> bool {
        match (usize::try_from(col), usize::try_from(row)) {
            (Ok(c), Ok(r)) => self.is_occupied_cell(c, r),
            _ => true,
        }
    }

    /// The (column, row) of the cell holding world point `p`, as signed indices (may lie
    /// outside the grid).
    pub fn cell_of(&self, p: Vec2) -> (i64, i64) {
        let local = (p - self.grid.origin) / self.grid.resolution_m;
        (libm::floorf(local.x) as i64, libm::floorf(local.y) as i64)
    }

    /// Whether world point `p` lies in an occupied cell or outside the grid.
    pub fn is_occupied_at(&self, p: Vec2) -> bool {
        let (c, r) = self.cell_of(p);
        self.is_occupied_signed(c, r)
    }

    /// Share of cells that are free, in [0, 1].
    pub fn free_fraction(&self) -> f32 {
        let free = self.cells.iter().filter(|&&c| c == 0).count();
        free as f32 / self.cells.len().max(1) as f32
    }
}

#[cfg(feature = "std")]
mod load;
#[cfg(feature = "std")]
mod movingai;
#[cfg(feature = "std")]
mod ros;

#[cfg(feature = "std")]
pub(crate) use load::printable;
#[cfg(feature = "std")]
pub use load::{LoadedMap, MAX_MAP_CELLS, MapLoadError};
#[cfg(feature = "std")]
pub use movingai::{load_movingai, parse_movingai};
#[cfg(feature = "std")]
pub use ros::{RosMapMode, RosMapYaml, load_ros_yaml, parse_ros_yaml, ros_map_from_image_bytes};
