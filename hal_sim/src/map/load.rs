//! What both map loaders share: the owned grid they return, their errors, and capped reads.
//!
//! Where it sits: under [`super`], `std` only. A [`LoadedMap`] is checked once when built, so
//! [`LoadedMap::as_map`] gives an [`OccupancyMap`] without failing; every read is capped
//! ([`MAX_MAP_CELLS`], the file-size limits) before anything is allocated.

use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};

use firmware::geometry::Vec2;

use super::{Grid, OccupancyMap};

/// Largest grid the loaders accept, in cells (16 Mi: e.g. 4096 × 4096).
pub const MAX_MAP_CELLS: usize = 16 * 1024 * 1024;
/// Largest YAML file read, bytes.
pub(super) const MAX_YAML_BYTES: u64 = 64 * 1024;
/// Largest image or `.map` file read, bytes (a PGM of MAX_MAP_CELLS 16-bit pixels fits).
pub(super) const MAX_GRID_FILE_BYTES: u64 = 2 * MAX_MAP_CELLS as u64 + 1024 * 1024;

/// An occupancy grid read from a file, owning its cells.
#[derive(Clone, Debug, PartialEq)]
pub struct LoadedMap {
    cells: Vec<u8>,
    grid: Grid,
    origin_yaw_rad: f32,
}

impl LoadedMap {
    /// `cells` (row-major, row 0 at the bottom) of a `width × height` grid of `resolution_m`
    /// cells from `origin`, checked once (as [`OccupancyMap::new`]) so that
    /// [`LoadedMap::as_map`] cannot fail.
    pub(super) fn new(
        cells: Vec<u8>,
        (width, height): (usize, usize),
        resolution_m: f32,
        origin: Vec2,
        origin_yaw_rad: f32,
    ) -> Result<Self, MapLoadError> {
        let grid = Grid { width, height, resolution_m, origin };
        OccupancyMap::checked(&cells, grid).map_err(|e| corrupt(e.to_string()))?;
        Ok(Self { cells, grid, origin_yaw_rad })
    }

    /// The grid as an [`OccupancyMap`] borrowing these cells.
    pub fn as_map(&self) -> OccupancyMap<'_> {
        OccupancyMap { cells: &self.cells, grid: self.grid }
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
    /// A file is larger than the loader reads.
    FileTooLarge(PathBuf, u64),
    /// The contents are malformed (what and where).
    Corrupt(String),
    /// The grid has more than [`MAX_MAP_CELLS`] cells.
    TooLarge {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// The resolution given for a `.map` file is not a finite number above zero.
    BadResolution,
}

impl fmt::Display for MapLoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFound(p) => write!(f, "file not found: {}", p.display()),
            Self::Unreadable(p, why) => write!(f, "cannot read {}: {why}", p.display()),
            Self::FileTooLarge(p, limit) => {
                write!(f, "file too large: {} (over {limit} bytes)", p.display())
            }
            Self::Corrupt(why) => write!(f, "corrupt map: {why}"),
            Self::TooLarge { width, height } => write!(
                f,
                "map too large: {width} x {height} cells, over the cap of {MAX_MAP_CELLS}"
            ),
            Self::BadResolution => {
                write!(f, "map resolution must be a finite number above zero")
            }
        }
    }
}

impl std::error::Error for MapLoadError {}

/// A [`MapLoadError::Corrupt`] saying `why` on one line: control characters a file's text
/// brought in (a carriage return, a NUL, an escape sequence) are written as escapes.
pub(super) fn corrupt(why: impl Into<String>) -> MapLoadError {
    MapLoadError::Corrupt(printable(&why.into()))
}

/// `text` with every control character written as its escape (`\r`, `\u{1b}`).
pub(crate) fn printable(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

pub(super) fn check_cells(width: usize, height: usize) -> Result<(), MapLoadError> {
    match width.checked_mul(height) {
        Some(n) if n <= MAX_MAP_CELLS => Ok(()),
        _ => Err(MapLoadError::TooLarge { width, height }),
    }
}

/// Reads a whole file of at most `limit` bytes.
pub(super) fn read_capped(path: &Path, limit: u64) -> Result<Vec<u8>, MapLoadError> {
    let file = std::fs::File::open(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => MapLoadError::NotFound(path.to_path_buf()),
        _ => MapLoadError::Unreadable(path.to_path_buf(), e.to_string()),
    })?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| MapLoadError::Unreadable(path.to_path_buf(), e.to_string()))?;
    if bytes.len() as u64 > limit {
        return Err(MapLoadError::FileTooLarge(path.to_path_buf(), limit));
    }
    Ok(bytes)
}
