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
pub use loaders::{
    LoadedMap, MAX_MAP_CELLS, MapLoadError, RosMapMode, RosMapYaml, load_movingai, load_ros_yaml,
    parse_movingai, parse_ros_yaml, ros_map_from_image_bytes,
};

/// Map files from disk (ROS map_server YAML + PGM/PNG, MovingAI `.map`).
#[cfg(feature = "std")]
mod loaders {
    use std::fmt;
    use std::io::Read;
    use std::path::{Path, PathBuf};

    use firmware::geometry::Vec2;

    use super::OccupancyMap;

    /// Largest grid the loaders accept, in cells (16 Mi: e.g. 4096 × 4096).
    pub const MAX_MAP_CELLS: usize = 16 * 1024 * 1024;
    /// Largest YAML file read, bytes.
    const MAX_YAML_BYTES: u64 = 64 * 1024;
    /// Largest image or `.map` file read, bytes (a PGM of MAX_MAP_CELLS 16-bit pixels fits).
    const MAX_GRID_FILE_BYTES: u64 = 2 * MAX_MAP_CELLS as u64 + 1024 * 1024;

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
        /// Checks the parts once (as [`OccupancyMap::new`]) so [`LoadedMap::as_map`] cannot fail.
        fn new(
            cells: Vec<u8>,
            width: usize,
            height: usize,
            resolution_m: f32,
            origin: Vec2,
            origin_yaw_rad: f32,
        ) -> Result<Self, MapLoadError> {
            OccupancyMap::new(&cells, width, height, resolution_m, origin)
                .map_err(|e| MapLoadError::Corrupt(e.to_string()))?;
            Ok(Self { cells, width, height, resolution_m, origin, origin_yaw_rad })
        }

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

    fn corrupt(why: impl Into<String>) -> MapLoadError {
        MapLoadError::Corrupt(why.into())
    }

    fn check_cells(width: usize, height: usize) -> Result<(), MapLoadError> {
        match width.checked_mul(height) {
            Some(n) if n <= MAX_MAP_CELLS => Ok(()),
            _ => Err(MapLoadError::TooLarge { width, height }),
        }
    }

    /// Reads a whole file of at most `limit` bytes.
    fn read_capped(path: &Path, limit: u64) -> Result<Vec<u8>, MapLoadError> {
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

    // ---------------------------------------------------------------- MovingAI

    /// Loads a MovingAI `.map` grid with `resolution_m` metres per cell.
    ///
    /// Frame (DESIGN.md): cell (x, y), column x and row y counted from the top, has its centre
    /// at ((x + 0.5)·r, (H − y − 0.5)·r); the grid's origin is (0, 0).
    ///
    /// # Errors
    /// [`MapLoadError`] for a missing, unreadable, corrupt or oversized file or a bad
    /// resolution.
    pub fn load_movingai(path: &Path, resolution_m: f32) -> Result<LoadedMap, MapLoadError> {
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(MapLoadError::BadResolution);
        }
        let bytes = read_capped(path, MAX_GRID_FILE_BYTES)?;
        parse_movingai(&bytes, resolution_m)
    }

    /// Parses the bytes of a MovingAI `.map` file (header `type`, `height`, `width`, `map`,
    /// then H rows of W characters, LF or CRLF). `.`, `G`, `S` are free; `@`, `O`, `T` and
    /// `W` (water, not passable from ground) are obstacles; any other character is an error.
    ///
    /// # Errors
    /// [`MapLoadError::Corrupt`] naming the line, [`MapLoadError::TooLarge`] over
    /// [`MAX_MAP_CELLS`], [`MapLoadError::BadResolution`].
    pub fn parse_movingai(bytes: &[u8], resolution_m: f32) -> Result<LoadedMap, MapLoadError> {
        if !(resolution_m.is_finite() && resolution_m > 0.0) {
            return Err(MapLoadError::BadResolution);
        }
        let mut lines = bytes
            .split(|&b| b == b'\n')
            .map(|l| l.strip_suffix(b"\r").unwrap_or(l))
            .enumerate()
            .map(|(i, l)| (i + 1, l));
        let mut width = None;
        let mut height = None;
        let mut seen_type = false;
        loop {
            let Some((n, line)) = lines.next() else {
                return Err(corrupt("header ends before the `map` line"));
            };
            let text = std::str::from_utf8(line)
                .map_err(|_| corrupt(format!("line {n}: header is not text")))?
                .trim();
            if text.is_empty() {
                continue;
            }
            let mut words = text.split_whitespace();
            let key = words.next().unwrap_or_default();
            let value = words.next();
            if words.next().is_some() {
                return Err(corrupt(format!("line {n}: unexpected header `{text}`")));
            }
            let number = |v: Option<&str>| -> Result<usize, MapLoadError> {
                v.and_then(|v| v.parse::<usize>().ok()).filter(|&x| x > 0).ok_or_else(|| {
                    corrupt(format!("line {n}: `{key}` needs a whole number above zero"))
                })
            };
            match (key, value) {
                ("type", Some(_)) if !seen_type => seen_type = true,
                ("height", v) if height.is_none() => height = Some(number(v)?),
                ("width", v) if width.is_none() => width = Some(number(v)?),
                ("map", None) => break,
                _ => return Err(corrupt(format!("line {n}: unexpected header `{text}`"))),
            }
        }
        let (Some(width), Some(height)) = (width, height) else {
            return Err(corrupt("header lacks `height` or `width`"));
        };
        check_cells(width, height)?;
        let mut cells = vec![0_u8; width * height];
        // File row y (from the top) is grid row H − 1 − y (from the bottom).
        for (out_row, chunk) in cells.chunks_exact_mut(width).rev().enumerate() {
            let Some((n, line)) = lines.next().filter(|(_, l)| !l.is_empty()) else {
                return Err(corrupt(format!("expected {height} rows, found {out_row}")));
            };
            if line.len() != width {
                return Err(corrupt(format!(
                    "line {n}: row has {} characters, expected {width}",
                    line.len()
                )));
            }
            for (cell, &ch) in chunk.iter_mut().zip(line) {
                *cell = match ch {
                    b'.' | b'G' | b'S' => 0,
                    b'@' | b'O' | b'T' | b'W' => 1,
                    other => {
                        return Err(corrupt(format!(
                            "line {n}: unexpected character {:?}",
                            char::from(other)
                        )));
                    }
                };
            }
        }
        if let Some((n, _)) = lines.find(|(_, l)| !l.iter().all(u8::is_ascii_whitespace)) {
            return Err(corrupt(format!("line {n}: data after the last row")));
        }
        LoadedMap::new(cells, width, height, resolution_m, Vec2::zeros(), 0.0)
    }

    // ---------------------------------------------------------------- ROS map_server

    /// How a ROS map image's pixels become occupancy (`mode` in the YAML).
    #[derive(Clone, Copy, Debug, PartialEq, Eq)]
    pub enum RosMapMode {
        /// Occupied above `occupied_thresh`, free below `free_thresh`, else unknown.
        Trinary,
        /// Like trinary with intermediate costs in between; a translucent pixel is unknown.
        Scale,
        /// The gray value is the cost itself (0 = free).
        Raw,
    }

    /// The keys of a ROS map_server YAML file.
    #[derive(Clone, Debug, PartialEq)]
    pub struct RosMapYaml {
        /// `image`: the image file, relative to the YAML's folder unless absolute.
        pub image: PathBuf,
        /// `resolution`: metres per pixel.
        pub resolution_m: f32,
        /// `origin`: world x, y of the lower-left pixel's lower-left corner, and yaw.
        pub origin: [f32; 3],
        /// `negate`: whether white is occupied.
        pub negate: bool,
        /// `occupied_thresh` (default 0.65).
        pub occupied_thresh: f64,
        /// `free_thresh` (default 0.196).
        pub free_thresh: f64,
        /// `mode` (default trinary).
        pub mode: RosMapMode,
    }

    /// Loads a ROS map_server map: its YAML and the PGM or PNG image it names.
    ///
    /// Cells are obstacles unless free by the YAML's rule: in trinary and scale modes a
    /// pixel is free when its occupancy p ≤ `free_thresh` (p = (255 − v)/255, or v/255 with
    /// `negate`), so unknown cells are obstacles; in raw mode when its value is 0. Colour
    /// pixels use the mean of their channels. Row 0 of the grid is the image's bottom row.
    /// The origin's yaw is kept ([`LoadedMap::origin_yaw_rad`]) but not applied.
    ///
    /// # Errors
    /// [`MapLoadError`] for a missing, unreadable, corrupt or oversized YAML or image.
    pub fn load_ros_yaml(path: &Path) -> Result<LoadedMap, MapLoadError> {
        let yaml = read_capped(path, MAX_YAML_BYTES)?;
        let meta = parse_ros_yaml(&yaml)?;
        let image_path = match path.parent() {
            Some(dir) if meta.image.is_relative() => dir.join(&meta.image),
            _ => meta.image.clone(),
        };
        let bytes = read_capped(&image_path, MAX_GRID_FILE_BYTES)?;
        ros_map_from_image_bytes(&meta, &bytes).map_err(|e| match e {
            MapLoadError::Corrupt(why) => {
                MapLoadError::Corrupt(format!("image {}: {why}", image_path.display()))
            }
            other => other,
        })
    }

    /// Strips a `#` comment (outside quotes) and surrounding blanks from a YAML line.
    fn strip_comment(line: &str) -> &str {
        let mut quote = None;
        let mut prev_blank = true;
        for (i, c) in line.char_indices() {
            match (quote, c) {
                (None, '"' | '\'') => quote = Some(c),
                (Some(q), c) if c == q => quote = None,
                (None, '#') if prev_blank => return line.get(..i).unwrap_or(line).trim_end(),
                _ => {}
            }
            prev_blank = c.is_whitespace();
        }
        line.trim_end()
    }

    fn unquote(v: &str) -> &str {
        let v = v.trim();
        for q in ['"', '\''] {
            if let Some(inner) = v.strip_prefix(q).and_then(|s| s.strip_suffix(q)) {
                return inner;
            }
        }
        v
    }

    /// Parses the flat YAML of a ROS map (scalars, quoted strings, a flow or block list for
    /// `origin`; other keys ignored).
    ///
    /// # Errors
    /// [`MapLoadError::Corrupt`] naming the line or key.
    pub fn parse_ros_yaml(bytes: &[u8]) -> Result<RosMapYaml, MapLoadError> {
        let text = std::str::from_utf8(bytes).map_err(|_| corrupt("YAML is not UTF-8 text"))?;
        let mut entries: Vec<(String, String, usize)> = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let n = i + 1;
            let line = strip_comment(raw);
            if line.trim().is_empty() || line.trim() == "---" || line.trim() == "..." {
                continue;
            }
            let indented = line.starts_with([' ', '\t']);
            let item = line.trim_start().strip_prefix('-').map(str::trim);
            match (indented || line.starts_with('-'), item, entries.last_mut()) {
                // A block-list item continues the previous key's value.
                (true, Some(v), Some((_, value, _)))
                    if value.is_empty() || (value.starts_with('[') && !value.ends_with(']')) =>
                {
                    value.push_str(if value.is_empty() { "[" } else { "," });
                    value.push_str(v);
                }
                (false, _, _) => {
                    let Some((key, value)) = line.split_once(':') else {
                        return Err(corrupt(format!("YAML line {n}: expected `key: value`")));
                    };
                    let key = unquote(key).to_string();
                    if entries.iter().any(|(k, _, _)| *k == key) {
                        return Err(corrupt(format!("YAML line {n}: duplicate key `{key}`")));
                    }
                    entries.push((key, value.trim().to_string(), n));
                }
                _ => return Err(corrupt(format!("YAML line {n}: unexpected indentation"))),
            }
        }
        // Close block lists opened above.
        for (_, value, _) in &mut entries {
            if value.starts_with('[') && !value.ends_with(']') {
                value.push(']');
            }
        }
        let get = |key: &str| entries.iter().find(|(k, _, _)| k == key);
        let bad = |key: &str, line: usize, what: &str| {
            corrupt(format!("YAML line {line}: `{key}` {what}"))
        };
        let number = |key: &'static str| -> Result<Option<f64>, MapLoadError> {
            match get(key) {
                None => Ok(None),
                Some((_, v, line)) => unquote(v)
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .map(Some)
                    .ok_or_else(|| bad(key, *line, "must be a finite number")),
            }
        };

        let image = match get("image") {
            Some((_, v, line)) => {
                let v = unquote(v);
                if v.is_empty() {
                    return Err(bad("image", *line, "is empty"));
                }
                PathBuf::from(v)
            }
            None => return Err(corrupt("YAML lacks `image`")),
        };
        let resolution = number("resolution")?.ok_or_else(|| corrupt("YAML lacks `resolution`"))?;
        if !(resolution > 0.0 && (resolution as f32).is_finite() && resolution as f32 > 0.0) {
            let line = get("resolution").map_or(0, |e| e.2);
            return Err(bad("resolution", line, "must be above zero"));
        }
        let origin = match get("origin") {
            None => return Err(corrupt("YAML lacks `origin`")),
            Some((_, v, line)) => {
                let inner = v
                    .trim()
                    .strip_prefix('[')
                    .and_then(|s| s.strip_suffix(']'))
                    .ok_or_else(|| bad("origin", *line, "must be a list [x, y, yaw]"))?;
                let parts: Vec<f32> = inner
                    .split(',')
                    .map(|p| unquote(p).parse::<f32>().ok().filter(|x| x.is_finite()))
                    .collect::<Option<_>>()
                    .ok_or_else(|| bad("origin", *line, "must hold finite numbers"))?;
                match parts.as_slice() {
                    [x, y] => [*x, *y, 0.0],
                    [x, y, yaw] => [*x, *y, *yaw],
                    _ => return Err(bad("origin", *line, "must be a list [x, y, yaw]")),
                }
            }
        };
        let negate = match get("negate") {
            None => false,
            Some((_, v, line)) => match unquote(v) {
                "0" | "false" | "False" | "FALSE" => false,
                "1" | "true" | "True" | "TRUE" => true,
                _ => return Err(bad("negate", *line, "must be 0, 1, true or false")),
            },
        };
        let thresh = |key: &'static str, default: f64| -> Result<f64, MapLoadError> {
            let v = number(key)?.unwrap_or(default);
            if (0.0..=1.0).contains(&v) {
                Ok(v)
            } else {
                Err(bad(key, get(key).map_or(0, |e| e.2), "must be in [0, 1]"))
            }
        };
        let occupied_thresh = thresh("occupied_thresh", 0.65)?;
        let free_thresh = thresh("free_thresh", 0.196)?;
        let mode = match get("mode") {
            None => RosMapMode::Trinary,
            Some((_, v, line)) => match unquote(v) {
                "trinary" => RosMapMode::Trinary,
                "scale" => RosMapMode::Scale,
                "raw" => RosMapMode::Raw,
                _ => return Err(bad("mode", *line, "must be trinary, scale or raw")),
            },
        };
        Ok(RosMapYaml {
            image,
            resolution_m: resolution as f32,
            origin,
            negate,
            occupied_thresh,
            free_thresh,
            mode,
        })
    }

    /// Builds the grid of a ROS map from its image file's bytes (PGM or PNG, by content).
    ///
    /// # Errors
    /// [`MapLoadError::Corrupt`] for an undecodable image, [`MapLoadError::TooLarge`] over
    /// [`MAX_MAP_CELLS`].
    pub fn ros_map_from_image_bytes(
        meta: &RosMapYaml,
        bytes: &[u8],
    ) -> Result<LoadedMap, MapLoadError> {
        let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
            .with_guessed_format()
            .map_err(|e| corrupt(e.to_string()))?;
        if reader.format().is_none() {
            if let Ok(f) = image::ImageFormat::from_path(&meta.image) {
                reader.set_format(f);
            }
        }
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(8 * MAX_MAP_CELLS as u64);
        reader.limits(limits);
        let decoder = reader.into_decoder().map_err(|e| corrupt(e.to_string()))?;
        let (w, h) = image::ImageDecoder::dimensions(&decoder);
        let (width, height) = (w as usize, h as usize);
        check_cells(width, height)?;
        if width == 0 || height == 0 {
            return Err(corrupt("image has no pixels"));
        }
        let img = image::DynamicImage::from_decoder(decoder).map_err(|e| corrupt(e.to_string()))?;
        let colour = img.color().has_color();
        let rgba = img.into_rgba8();
        let mut cells = vec![1_u8; width * height];
        // Image row 0 is the top; grid row 0 is the bottom.
        for (out, px_row) in cells.chunks_exact_mut(width).rev().zip(rgba.rows()) {
            for (cell, px) in out.iter_mut().zip(px_row) {
                let [r, g, b, a] = px.0;
                let v = if colour {
                    (u32::from(r) + u32::from(g) + u32::from(b)) as f64 / 3.0
                } else {
                    f64::from(r)
                };
                let p = if meta.negate { v / 255.0 } else { (255.0 - v) / 255.0 };
                // map_server's order: occupied first, then free, else unknown.
                let trinary_free = p < meta.occupied_thresh && p <= meta.free_thresh;
                let free = match meta.mode {
                    RosMapMode::Trinary => trinary_free,
                    RosMapMode::Scale => a == 255 && trinary_free,
                    RosMapMode::Raw => v == 0.0,
                };
                *cell = u8::from(!free);
            }
        }
        let [x, y, yaw] = meta.origin;
        LoadedMap::new(cells, width, height, meta.resolution_m, Vec2::new(x, y), yaw)
    }
}
