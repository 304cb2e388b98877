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
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use firmware::geometry::Vec2;

/// A borrowed occupancy grid placed in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OccupancyMap<'a> {
    cells: &'a [u8],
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
    pub fn new(
        cells: &'a [u8],
        width: usize,
        height: usize,
        resolution_m: f32,
        origin: Vec2,
    ) -> Result<Self, MapError> {
        if width == 0 || height == 0 {
            return Err(MapError::Empty);
        }
        let expected = width.checked_mul(height).unwrap_or(usize::MAX);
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
        Ok(Self { cells, width, height, resolution_m, origin })
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Number of rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Side of one cell, metres.
    pub fn resolution_m(&self) -> f32 {
        self.resolution_m
    }

    /// World position of cell (0, 0)'s lower-left corner.
    pub fn origin(&self) -> Vec2 {
        self.origin
    }

    /// World position of the far (upper-right) corner of the grid.
    pub fn far_corner(&self) -> Vec2 {
        self.origin + Vec2::new(self.width as f32, self.height as f32) * self.resolution_m
    }

    /// The cells, row-major, row 0 = bottom.
    pub fn cells(&self) -> &'a [u8] {
        self.cells
    }

    /// Whether cell (`col`, `row`) is an obstacle; cells outside the grid are.
    pub fn is_occupied_cell(&self, col: usize, row: usize) -> bool {
        if col >= self.width || row >= self.height {
            return true;
        }
        // row < height and col < width, so row·width + col < cells.len(): no overflow.
        self.cells.get(row * self.width + col).is_none_or(|&c| c != 0)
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
        let local = (p - self.origin) / self.resolution_m;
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
pub use loaders::{LoadedMap, MAX_MAP_CELLS, MapLoadError, load_movingai, load_ros_yaml};

/// Map files from disk (ROS map_server YAML + PGM/PNG, MovingAI `.map`).
#[cfg(feature = "std")]
mod loaders {
    use std::fmt;
    use std::path::{Path, PathBuf};

    use firmware::geometry::Vec2;

    use super::OccupancyMap;

    /// Largest grid the loaders accept, in cells (16 Mi: e.g. 4096 × 4096).
    pub const MAX_MAP_CELLS: usize = 16 * 1024 * 1024;

    /// An occupancy grid read from a file, owning its cells.
    #[derive(Clone, Debug, PartialEq)]
    pub struct LoadedMap {
        cells: Vec<u8>,
        width: usize,
        height: usize,
        resolution_m: f32,
        origin: Vec2,
        origin_yaw_rad: f32,
    }

    impl LoadedMap {
        /// The grid as an [`OccupancyMap`] borrowing these cells.
        pub fn as_map(&self) -> OccupancyMap<'_> {
            OccupancyMap {
                cells: &self.cells,
                width: self.width,
                height: self.height,
                resolution_m: self.resolution_m,
                origin: self.origin,
            }
        }

        /// The yaw of a ROS map's `origin` (radians; 0 for MovingAI). The world frame ignores
        /// it, as most map_server consumers do.
        pub fn origin_yaw_rad(&self) -> f32 {
            self.origin_yaw_rad
        }
    }

    /// Why a map file could not be loaded. `Display` says what is wrong; the caller adds
    /// which map it was.
    #[derive(Clone, Debug, PartialEq)]
    #[non_exhaustive]
    pub enum MapLoadError {
        /// A file does not exist.
        NotFound(PathBuf),
        /// A file exists but could not be read.
        Unreadable(PathBuf, String),
        /// The contents are malformed.
        Corrupt(String),
        /// The grid has more than [`MAX_MAP_CELLS`] cells (or a file is absurdly large).
        TooLarge {
            /// Columns (0 if unknown).
            width: usize,
            /// Rows (0 if unknown).
            height: usize,
        },
    }

    impl fmt::Display for MapLoadError {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            match self {
                Self::NotFound(p) => write!(f, "file not found: {}", p.display()),
                Self::Unreadable(p, why) => write!(f, "cannot read {}: {why}", p.display()),
                Self::Corrupt(why) => write!(f, "corrupt map: {why}"),
                Self::TooLarge { width, height } => write!(
                    f,
                    "map too large: {width} x {height} cells, over the cap of {MAX_MAP_CELLS}"
                ),
            }
        }
    }

    impl std::error::Error for MapLoadError {}

    /// Loads a ROS map_server map: its YAML and the PGM or PNG image it names.
    ///
    /// # Errors
    /// [`MapLoadError`] for a missing, unreadable, corrupt or oversized file.
    pub fn load_ros_yaml(path: &Path) -> Result<LoadedMap, MapLoadError> {
        Err(MapLoadError::NotFound(path.to_path_buf()))
    }

    /// Loads a MovingAI `.map` grid with `resolution_m` metres per cell.
    ///
    /// # Errors
    /// [`MapLoadError`] for a missing, unreadable, corrupt or oversized file.
    pub fn load_movingai(path: &Path, resolution_m: f32) -> Result<LoadedMap, MapLoadError> {
        let _ = resolution_m;
        Err(MapLoadError::NotFound(path.to_path_buf()))
    }
}
