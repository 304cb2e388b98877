//! The robot-centred local grid: cell kinds, potentials and world↔cell transforms.
//!
//! Sits between sensing and solving in DESIGN.md's flow: [`crate::sensing`] and
//! [`crate::planner`] rasterise the sensed region Ω_s into a [`LocalGrid`] (paper Step 1: free
//! cells, obstacles inflated by the robot radius δ, unknown cells, the source q_s and the sink
//! q_p), [`crate::solver`] solves Eq. 3 on it and [`crate::field`] follows its gradient.
//!
//! Cell kinds and the boundary conditions they carry:
//! - [`CellKind::Free`]: the Laplace equation holds here (the interior of Ω_s).
//! - [`CellKind::Obstacle`] and [`CellKind::Unknown`]: walls with Neumann zero, ∂V/∂n = 0.
//!   The outer edge of the array is a wall too.
//! - [`CellKind::Fixed`]: a Dirichlet cell with its own potential (q_s = 1, q_p = 0; the
//!   classical field of Eq. 1 fixes obstacles at 1).
//!
//! Row 0 is the lowest y; column 0 the lowest x. Every loop here is bounded by `W`, `H` or a
//! named constant, nothing allocates, and no method can panic: a [`Cell`] is only made
//! range-checked, and a cell out of range (from a grid of another size) reads as a wall and
//! ignores writes.

use core::ops::Range;

use crate::geometry::{Vec2, fmax, fmin, unit, within, wrap_angle};
use crate::sector::Sector;

/// Default cell size, metres: a 64×64 grid then covers a 3 m sonar range in every direction.
pub const DEFAULT_CELL_M: f32 = 0.1;

/// Largest inflation radius [`LocalGrid::inflate_obstacles`] applies, in cells; larger radii
/// are clamped to it (configuration checks `delta / cell_m` against it).
pub const MAX_INFLATE_CELLS: usize = 8;

/// Most chords [`LocalGrid::mark_arc`] draws one arc with.
pub const MAX_ARC_CHORDS: usize = 256;

/// What a cell holds, and so which boundary condition it carries.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum CellKind {
    /// Not sensed: a Neumann wall (the edge of Ω_s).
    #[default]
    Unknown = 0,
    /// Sensed free space: the Laplace equation holds.
    Free = 1,
    /// An obstacle (inflated by δ): a Neumann wall.
    Obstacle = 2,
    /// A Dirichlet cell holding its own potential.
    Fixed = 3,
}

impl CellKind {
    /// Whether the cell is a Neumann wall (obstacle or unknown).
    #[inline]
    pub const fn is_wall(self) -> bool {
        matches!(self, CellKind::Unknown | CellKind::Obstacle)
    }
}

/// A cell index, only made range-checked by a grid, so reading and writing with it are total.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Cell {
    col: u16,
    row: u16,
}

impl Cell {
    /// Column, counted from the lowest x.
    #[inline]
    pub fn col(self) -> usize {
        usize::from(self.col)
    }

    /// Row, counted from the lowest y.
    #[inline]
    pub fn row(self) -> usize {
        usize::from(self.row)
    }
}

/// Why a grid operation was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GridError {
    /// The cell size is not a finite number of metres above zero.
    BadCellSize,
    /// A source or sink was placed on a wall (obstacle or unknown) cell.
    Blocked,
    /// A point lies outside the grid.
    OutOfGrid,
}

impl core::fmt::Display for GridError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            GridError::BadCellSize => "grid cell size must be finite and above zero",
            GridError::Blocked => "source or sink lies on an obstacle or unknown cell",
            GridError::OutOfGrid => "point lies outside the local grid",
        })
    }
}

impl core::error::Error for GridError {}

/// A `W`×`H` grid of cells `cell_m` metres wide, with a kind and a potential per cell.
///
/// ```
/// use firmware::grid::{CellKind, GridError, LocalGrid};
/// use firmware::Vec2;
///
/// let mut grid = LocalGrid::<8, 8>::new(0.1)?;
/// let centre = grid.centre_cell();
/// grid.set_kind(centre, CellKind::Free);
/// grid.place_source(centre)?;
/// assert_eq!(grid.potential(centre), 1.0);
///
/// // A sink on an obstacle is refused, and a bad cell size too.
/// let wall = grid.cell_at(Vec2::new(0.0, 0.2)).ok_or(GridError::OutOfGrid)?;
/// grid.set_kind(wall, CellKind::Obstacle);
/// assert_eq!(grid.place_sink(wall), Err(GridError::Blocked));
/// assert!(LocalGrid::<8, 8>::new(0.0).is_err());
/// # Ok::<(), GridError>(())
/// ```
#[derive(Clone, Debug)]
pub struct LocalGrid<const W: usize, const H: usize> {
    kinds: [[CellKind; W]; H],
    potentials: [[f32; W]; H],
    origin: Vec2,
    cell_m: f32,
}

impl<const W: usize, const H: usize> LocalGrid<W, H> {
    /// An all-unknown grid of `cell_m`-metre cells centred on the world origin.
    ///
    /// # Errors
    /// [`GridError::BadCellSize`] if `cell_m` is not finite and above zero.
    ///
    /// A `const fn`, so a grid (or a whole control loop) can be built in a `static`.
    pub const fn new(cell_m: f32) -> Result<Self, GridError> {
        const {
            assert!(
                W >= 4 && H >= 4 && W <= 4096 && H <= 4096,
                "fix: a LocalGrid needs 4..=4096 cells in each direction"
            )
        };
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(GridError::BadCellSize);
        }
        // What `recentre(Vec2::zeros())` sets (it is not a `const fn`): centre − half = −half.
        let (half_x, half_y) = Self::half_extent(cell_m);
        Ok(Self {
            kinds: [[CellKind::Unknown; W]; H],
            potentials: [[0.0; W]; H],
            origin: Vec2::new(-half_x, -half_y),
            cell_m,
        })
    }

    /// Offset from the centre point of cell (W/2, H/2) back to the grid's lower-left corner,
    /// metres, for cells `cell_m` wide.
    #[inline]
    const fn half_extent(cell_m: f32) -> (f32, f32) {
        (((W / 2) as f32 + 0.5) * cell_m, ((H / 2) as f32 + 0.5) * cell_m)
    }

    /// Cell size, metres.
    #[inline]
    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// World position of the lower-left corner of cell (0, 0).
    #[inline]
    pub fn origin(&self) -> Vec2 {
        self.origin
    }

    /// Moves the grid so `centre` is the centre of cell (W/2, H/2); every cell becomes
    /// unknown with potential 0.
    pub fn recentre(&mut self, centre: Vec2) {
        let (half_x, half_y) = Self::half_extent(self.cell_m);
        self.origin = centre - Vec2::new(half_x, half_y);
        self.kinds = [[CellKind::Unknown; W]; H];
        self.potentials = [[0.0; W]; H];
    }

    /// Gives the grid `cell_m`-metre cells in place and recentres it on `centre`.
    ///
    /// The in-place twin of [`new`](Self::new): no grid-sized temporary on the stack, so a grid
    /// kept in a zero-initialised static can be made ready at start-up.
    ///
    /// # Errors
    /// [`GridError::BadCellSize`] if `cell_m` is not finite and above zero; the grid is left
    /// as it was.
    pub fn set_cell_m(&mut self, cell_m: f32, centre: Vec2) -> Result<(), GridError> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(GridError::BadCellSize);
        }
        self.cell_m = cell_m;
        self.recentre(centre);
        Ok(())
    }

    /// The cell at (W/2, H/2), where [`recentre`](Self::recentre) puts its centre point.
    #[inline]
    pub fn centre_cell(&self) -> Cell {
        Cell { col: (W / 2) as u16, row: (H / 2) as u16 }
    }

    /// The cell at `col`, `row`, if it lies in the grid.
    #[inline]
    pub fn cell(&self, col: usize, row: usize) -> Option<Cell> {
        if col < W && row < H { Some(Cell { col: col as u16, row: row as u16 }) } else { None }
    }

    /// The cell containing world point `p`, if any.
    pub fn cell_at(&self, p: Vec2) -> Option<Cell> {
        let (x, y) = self.to_cells(p);
        if !(x >= 0.0 && y >= 0.0 && x < W as f32 && y < H as f32) {
            return None;
        }
        // In range and non-negative, so the casts are exact truncations.
        self.cell(x as usize, y as usize)
    }

    /// World position of the centre of `c`.
    #[inline]
    pub fn centre(&self, c: Cell) -> Vec2 {
        self.origin + Vec2::new(c.col as f32 + 0.5, c.row as f32 + 0.5) * self.cell_m
    }

    /// The kind of `c` (a wall if `c` is out of this grid).
    #[inline]
    pub fn kind(&self, c: Cell) -> CellKind {
        self.kinds.get(c.row()).and_then(|r| r.get(c.col())).copied().unwrap_or(CellKind::Unknown)
    }

    /// Sets the kind of `c`, keeping its potential.
    #[inline]
    pub fn set_kind(&mut self, c: Cell, k: CellKind) {
        if let Some(slot) = self.kinds.get_mut(c.row()).and_then(|r| r.get_mut(c.col())) {
            *slot = k;
        }
    }

    /// The potential of `c` (0 if `c` is out of this grid).
    #[inline]
    pub fn potential(&self, c: Cell) -> f32 {
        self.potentials.get(c.row()).and_then(|r| r.get(c.col())).copied().unwrap_or(0.0)
    }

    /// Sets the potential of `c`: an initial guess or warm start (a fixed cell's value).
    #[inline]
    pub fn set_potential(&mut self, c: Cell, v: f32) {
        if let Some(slot) = self.potentials.get_mut(c.row()).and_then(|r| r.get_mut(c.col())) {
            *slot = v;
        }
    }

    /// Makes `c` a Dirichlet cell holding `value`, whatever it was before.
    pub fn set_fixed(&mut self, c: Cell, value: f32) {
        self.set_kind(c, CellKind::Fixed);
        self.set_potential(c, value);
    }

    /// Places the source q_s (V = 1) on `c`.
    ///
    /// # Errors
    /// [`GridError::Blocked`] if `c` is an obstacle or unknown cell.
    pub fn place_source(&mut self, c: Cell) -> Result<(), GridError> {
        self.place_fixed_open(c, 1.0)
    }

    /// Places the sink q_p (V = 0) on `c`.
    ///
    /// # Errors
    /// [`GridError::Blocked`] if `c` is an obstacle or unknown cell.
    pub fn place_sink(&mut self, c: Cell) -> Result<(), GridError> {
        self.place_fixed_open(c, 0.0)
    }

    fn place_fixed_open(&mut self, c: Cell, value: f32) -> Result<(), GridError> {
        if self.kind(c).is_wall() {
            return Err(GridError::Blocked);
        }
        self.set_fixed(c, value);
        Ok(())
    }

    /// Sets every cell the segment `a`–`b` crosses to `k` (clipped to the grid) and returns
    /// how many cells that was; at most W + H.
    pub fn mark_segment(&mut self, a: Vec2, b: Vec2, k: CellKind) -> usize {
        self.mark_segment_from(a, b, k, false)
    }

    /// Sets every cell the arc of `radius_m` around `centre` crosses to `k`, going
    /// counter-clockwise from `from_rad` to `to_rad` (a span of 2π or more is the whole
    /// circle), and returns how many cells it visited. The arc is drawn as at most
    /// [`MAX_ARC_CHORDS`] chords, each under half a cell long where that bound allows.
    pub fn mark_arc(
        &mut self,
        centre: Vec2,
        radius_m: f32,
        from_rad: f32,
        to_rad: f32,
        k: CellKind,
    ) -> usize {
        let Some(span) = arc_span(from_rad, to_rad) else { return 0 };
        if !(radius_m.is_finite()
            && radius_m >= 0.0
            && centre.x.is_finite()
            && centre.y.is_finite())
        {
            return 0;
        }
        let chord_target = 0.5 * self.cell_m;
        let wanted = libm::ceilf(radius_m * span / chord_target);
        let chords =
            if wanted >= MAX_ARC_CHORDS as f32 { MAX_ARC_CHORDS } else { (wanted as usize).max(1) };
        let point = |i: usize| {
            let a = from_rad + span * (i as f32 / chords as f32);
            centre + unit(a) * radius_m
        };
        let mut count = 0;
        let mut previous = point(0);
        for i in 1..=chords {
            let next = point(i);
            // Each chord after the first starts in the cell the previous one ended in.
            count += self.mark_segment_from(previous, next, k, i > 1);
            previous = next;
        }
        count
    }

    /// Sets to `k` every cell whose centre lies in the circular sector at `apex` of
    /// `radius_m`, counter-clockwise from `from_rad` to `to_rad` (as in
    /// [`mark_arc`](Self::mark_arc)); with `only = Some(kind)` just the cells that are
    /// `kind` now. Returns how many cells it set; it visits at most W·H cells. A sector
    /// narrower than a half turn (a sonar cone) is convex, so each row's cells are the run
    /// between the first and the last that pass the test, looked for from the row's ends.
    pub fn mark_sector(
        &mut self,
        apex: Vec2,
        radius_m: f32,
        from_rad: f32,
        to_rad: f32,
        k: CellKind,
        only: Option<CellKind>,
    ) -> usize {
        let Some(span) = arc_span(from_rad, to_rad) else { return 0 };
        if !(radius_m.is_finite() && radius_m >= 0.0 && apex.x.is_finite() && apex.y.is_finite()) {
            return 0;
        }
        let (cols, rows) = self.box_around(apex, radius_m);
        let from_dir = unit(from_rad);
        let to_dir = unit(from_rad + span);
        let full = span >= core::f32::consts::TAU;
        let r2 = radius_m * radius_m;
        // A cone narrower than a half turn (every sonar's): each row's cells are looked at
        // only around its chord, not across the whole box.
        let cone = (span < core::f32::consts::PI)
            .then(|| Sector::new(apex, radius_m, from_rad + 0.5 * span, 0.5 * span))
            .flatten();
        let inside = |g: &Self, col: usize, row: usize| {
            g.cell(col, row).is_some_and(|c| {
                let d = g.centre(c) - apex;
                d.x * d.x + d.y * d.y <= r2 && (full || in_sector(d, from_dir, to_dir, span))
            })
        };
        let mut count = 0;
        for row in rows {
            let y = self.origin.y + (row as f32 + 0.5) * self.cell_m;
            if let Some(s) = &cone {
                // A cone is convex: its cells in a row are one run, found from both ends.
                let cols = s.row_candidates(cols.clone(), |x| (x - self.origin.x) / self.cell_m, y);
                let lo = cols.clone().find(|&col| inside(self, col, row));
                let hi = cols.rev().find(|&col| inside(self, col, row));
                if let Some((lo, hi)) = lo.zip(hi) {
                    count += self.fill_run(row, lo..hi + 1, k, only);
                }
                continue;
            }
            for col in cols.clone() {
                let Some(c) = self.cell(col, row) else { continue };
                if !inside(self, col, row) || only.is_some_and(|o| o != self.kind(c)) {
                    continue;
                }
                self.set_kind(c, k);
                count += 1;
            }
        }
        count
    }

    /// Sets the cells of `row` in `cols` to `k` (with `only = Some(kind)` just those that are
    /// `kind` now); returns how many it set. Nothing outside the grid.
    pub fn fill_run(
        &mut self,
        row: usize,
        cols: Range<usize>,
        k: CellKind,
        only: Option<CellKind>,
    ) -> usize {
        let Some(cells) = self.kinds.get_mut(row).and_then(|r| r.get_mut(cols)) else { return 0 };
        match only {
            None => {
                cells.fill(k);
                cells.len()
            }
            Some(o) => cells.iter_mut().filter(|c| **c == o).map(|c| *c = k).count(),
        }
    }

    /// Grows obstacles by `radius_m` (configuration space for a robot of radius δ): every
    /// free cell whose centre lies within `radius_m` of an obstacle cell's centre becomes an
    /// obstacle. Only free cells change — unknown cells stay unknown (the planner needs the
    /// edge of the sensed region) and fixed cells stay fixed. The radius is clamped to
    /// [`MAX_INFLATE_CELLS`] cells. Returns how many cells it converted.
    ///
    /// Grids up to 64 columns wide (the control loop's) grow whole rows as bit masks
    /// ([`inflate_rows`](Self::inflate_rows)), wider ones cell by cell
    /// ([`inflate_cells`](Self::inflate_cells)); the two convert the same cells.
    ///
    /// Out of line: its row masks (512 bytes for a 64-row grid) would otherwise sit in its
    /// caller's frame, under the reachability fill that a plan's set-up runs next — the
    /// deepest stack of a cycle.
    #[inline(never)]
    pub fn inflate_obstacles(&mut self, radius_m: f32) -> usize {
        let Some((reach, reach2)) = self.inflation_reach(radius_m) else { return 0 };
        if W <= 64 { self.inflate_rows(reach, reach2) } else { self.inflate_cells(reach, reach2) }
    }

    /// An inflation radius in cells: whole cells of reach (at most [`MAX_INFLATE_CELLS`]) and
    /// the squared radius a cell offset is held to; none for a radius that is not above 0.
    fn inflation_reach(&self, radius_m: f32) -> Option<(usize, f32)> {
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return None;
        }
        let reach_cells = radius_m / self.cell_m;
        Some(if reach_cells >= MAX_INFLATE_CELLS as f32 {
            (MAX_INFLATE_CELLS, (MAX_INFLATE_CELLS * MAX_INFLATE_CELLS) as f32)
        } else {
            (crate::geometry::floor(reach_cells) as usize, reach_cells * reach_cells)
        })
    }

    /// [`inflate_obstacles`](Self::inflate_obstacles) on rows as bit masks (W ≤ 64): the
    /// disc of squared radius `reach2` cells is a half-width per row offset, so a row's
    /// growth is the OR over the rows within `reach` of their obstacle masks widened by that
    /// half-width. A few word operations per row and offset instead of a disc stamped per
    /// obstacle cell.
    fn inflate_rows(&mut self, reach: usize, reach2: f32) -> usize {
        let full = full_row::<W>();
        // Half-width of the disc `dr` rows off its centre (None: the row lies outside it).
        let mut half = [None; MAX_INFLATE_CELLS + 1];
        for (dr, h) in half.iter_mut().enumerate().take(reach + 1) {
            let dr2 = (dr * dr) as f32;
            *h = (0..=reach).rev().find(|&dc| dr2 + (dc * dc) as f32 <= reach2);
        }
        // The obstacles before any growth: converted cells never seed further growth.
        let mut obstacles = [0u64; H];
        for (m, row) in obstacles.iter_mut().zip(self.kinds.iter()) {
            *m = RowPlanes::of(row).mask(CellKind::Obstacle, full);
        }
        let mut converted = 0;
        for (r, kinds) in self.kinds.iter_mut().enumerate() {
            let mut grown = 0u64;
            for (dr, h) in half.iter().enumerate().take(reach + 1) {
                let Some(h) = *h else { continue };
                let near =
                    |q: Option<usize>| q.and_then(|q| obstacles.get(q)).copied().unwrap_or(0);
                let rows = near(r.checked_sub(dr)) | if dr > 0 { near(Some(r + dr)) } else { 0 };
                grown |= widen(rows, h);
            }
            let hits = grown & RowPlanes::of(kinds).mask(CellKind::Free, full);
            converted += hits.count_ones() as usize;
            for col in bits_of(hits) {
                if let Some(k) = kinds.get_mut(col) {
                    *k = CellKind::Obstacle;
                }
            }
        }
        converted
    }

    /// [`inflate_obstacles`](Self::inflate_obstacles) cell by cell, for grids wider than a
    /// row mask: stamps of original obstacles go to a ring of pending rows, so cells
    /// converted here never seed further growth: row q is final once rows up to q + reach
    /// are stamped.
    fn inflate_cells(&mut self, reach: usize, reach2: f32) -> usize {
        const RING: usize = 2 * MAX_INFLATE_CELLS + 1;
        let mut pending = [[false; W]; RING];
        let mut converted = 0;
        for row in 0..H + reach {
            if row < H {
                for col in 0..W {
                    if self.kinds.get(row).and_then(|r| r.get(col)) != Some(&CellKind::Obstacle) {
                        continue;
                    }
                    stamp_disc::<W, H, RING>(&mut pending, row, col, reach, reach2);
                }
            }
            // Row `row - reach` has every stamp it will get: apply it and clear its slot.
            if let Some(done) = row.checked_sub(reach) {
                if let Some(flags) = pending.get_mut(done % RING) {
                    if let Some(kinds) = self.kinds.get_mut(done) {
                        for (kind, flag) in kinds.iter_mut().zip(flags.iter()) {
                            if *flag && *kind == CellKind::Free {
                                *kind = CellKind::Obstacle;
                                converted += 1;
                            }
                        }
                    }
                    *flags = [false; W];
                }
            }
        }
        converted
    }

    /// The kinds of `row` as bit planes (the first 64 columns); a row outside the grid reads
    /// all unknown.
    #[inline]
    pub fn row_planes(&self, row: usize) -> RowPlanes {
        self.kinds.get(row).map_or(RowPlanes::default(), RowPlanes::of)
    }

    /// How many cells are `k`.
    pub fn count(&self, k: CellKind) -> usize {
        self.kinds.iter().flatten().filter(|&&x| x == k).count()
    }

    /// Every cell's kind, row 0 first (lowest y).
    #[inline]
    pub fn kinds(&self) -> &[[CellKind; W]; H] {
        &self.kinds
    }

    /// Every cell's potential, row 0 first (lowest y).
    #[inline]
    pub fn potentials(&self) -> &[[f32; W]; H] {
        &self.potentials
    }

    /// Kinds and potentials together, the potentials writable: the solver's view.
    #[inline]
    pub(crate) fn split_mut(&mut self) -> (&[[CellKind; W]; H], &mut [[f32; W]; H]) {
        (&self.kinds, &mut self.potentials)
    }

    /// `p` in cell units from the origin (not range-checked).
    #[inline]
    pub(crate) fn to_cells(&self, p: Vec2) -> (f32, f32) {
        ((p.x - self.origin.x) / self.cell_m, (p.y - self.origin.y) / self.cell_m)
    }

    /// Column and row ranges of the cells a disc of `radius_m` at `p` can touch.
    fn box_around(&self, p: Vec2, radius_m: f32) -> (Range<usize>, Range<usize>) {
        let (x, y) = self.to_cells(p);
        let r = radius_m / self.cell_m;
        (cell_span(x - r, x + r, W), cell_span(y - r, y + r, H))
    }

    /// Column and row ranges of the cells the world box from `lo` to `hi` touches, clipped
    /// to the grid (empty where the box misses it).
    pub fn box_cells(&self, lo: Vec2, hi: Vec2) -> (Range<usize>, Range<usize>) {
        let ((lx, ly), (hx, hy)) = (self.to_cells(lo), self.to_cells(hi));
        (cell_span(lx, hx, W), cell_span(ly, hy, H))
    }

    /// Marks the cells a segment crosses (Amanatides–Woo traversal after clipping to the
    /// grid); with `skip_first` the first crossed cell is left alone and not counted.
    fn mark_segment_from(&mut self, a: Vec2, b: Vec2, k: CellKind, skip_first: bool) -> usize {
        let (ax, ay) = self.to_cells(a);
        let (bx, by) = self.to_cells(b);
        let Some((t0, t1)) = clip_to_box(ax, ay, bx, by, W as f32, H as f32) else { return 0 };
        let (dx, dy) = (bx - ax, by - ay);
        let (sx, sy) = (ax + t0 * dx, ay + t0 * dy);
        let (ex, ey) = (ax + t1 * dx, ay + t1 * dy);
        let clampc =
            |v: f32, n: usize| crate::geometry::floor(v).clamp(0.0, (n - 1) as f32) as usize;
        let (mut col, mut row) = (clampc(sx, W), clampc(sy, H));
        let (end_col, end_row) = (clampc(ex, W), clampc(ey, H));
        let (step_c, step_r): (isize, isize) =
            (if dx > 0.0 { 1 } else { -1 }, if dy > 0.0 { 1 } else { -1 });
        // Parameter (along the clipped segment, in cell units) of the next column/row border.
        let next_border = |pos: f32, cell: usize, d: f32| {
            if d > 0.0 {
                ((cell + 1) as f32 - pos) / d
            } else if d < 0.0 {
                (cell as f32 - pos) / d
            } else {
                f32::INFINITY
            }
        };
        let mut t_col = next_border(sx, col, dx);
        let mut t_row = next_border(sy, row, dy);
        let dt_col = if dx != 0.0 { 1.0 / libm::fabsf(dx) } else { f32::INFINITY };
        let dt_row = if dy != 0.0 { 1.0 / libm::fabsf(dy) } else { f32::INFINITY };
        let mut count = 0;
        for i in 0..W + H {
            if let Some(c) = self.cell(col, row) {
                if !(skip_first && i == 0) {
                    self.set_kind(c, k);
                    count += 1;
                }
            }
            if col == end_col && row == end_row {
                break;
            }
            let next_col = col.checked_add_signed(step_c).filter(|&c| c < W);
            let next_row = row.checked_add_signed(step_r).filter(|&r| r < H);
            if t_col <= t_row {
                match next_col {
                    Some(c) if col != end_col => col = c,
                    _ => match next_row {
                        Some(r) if row != end_row => row = r,
                        _ => break,
                    },
                }
                t_col += dt_col;
            } else {
                match next_row {
                    Some(r) if row != end_row => row = r,
                    _ => match next_col {
                        Some(c) if col != end_col => col = c,
                        _ => break,
                    },
                }
                t_row += dt_row;
            }
        }
        count
    }
}

/// The indices of the cells from cell coordinate `lo` to `hi`, clipped to 0..`n`.
fn cell_span(lo: f32, hi: f32, n: usize) -> Range<usize> {
    let lo = within(crate::geometry::floor(lo), 0.0, n as f32) as usize;
    let hi = within(crate::geometry::floor(hi) + 1.0, 0.0, n as f32) as usize;
    lo..hi.max(lo)
}

/// Counter-clockwise span from `from_rad` to `to_rad` in [0, 2π] (2π or more stays the whole
/// circle); `None` if either is not finite.
fn arc_span(from_rad: f32, to_rad: f32) -> Option<f32> {
    use core::f32::consts::TAU;
    if !(from_rad.is_finite() && to_rad.is_finite()) {
        return None;
    }
    let raw = to_rad - from_rad;
    if raw >= TAU {
        return Some(TAU);
    }
    let wrapped = wrap_angle(raw);
    Some(if wrapped < 0.0 { wrapped + TAU } else { wrapped })
}

/// Whether offset `d` lies between `from_dir` and `to_dir` going counter-clockwise through
/// `span` radians (the apex itself is inside).
fn in_sector(d: Vec2, from_dir: Vec2, to_dir: Vec2, span: f32) -> bool {
    if d.x == 0.0 && d.y == 0.0 {
        return true;
    }
    let after_from = from_dir.x * d.y - from_dir.y * d.x >= 0.0;
    let before_to = d.x * to_dir.y - d.y * to_dir.x >= 0.0;
    if span <= core::f32::consts::PI { after_from && before_to } else { after_from || before_to }
}

/// Liang–Barsky: the parameter range of segment (ax, ay)–(bx, by) inside [0, w]×[0, h].
fn clip_to_box(ax: f32, ay: f32, bx: f32, by: f32, w: f32, h: f32) -> Option<(f32, f32)> {
    if !(ax.is_finite() && ay.is_finite() && bx.is_finite() && by.is_finite()) {
        return None;
    }
    let (dx, dy) = (bx - ax, by - ay);
    let (mut t0, mut t1) = (0.0f32, 1.0f32);
    for (p, q) in [(-dx, ax), (dx, w - ax), (-dy, ay), (dy, h - ay)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = fmax(t0, t);
            } else {
                t1 = fmin(t1, t);
            }
        }
    }
    if t0 <= t1 { Some((t0, t1)) } else { None }
}

/// The set bits of a row mask, lowest first: the columns it holds (at most 64).
#[inline]
pub(crate) fn bits_of(word: u64) -> impl Iterator<Item = usize> + Clone {
    let mut bits = word;
    core::iter::from_fn(move || {
        if bits == 0 {
            return None;
        }
        let col = bits.trailing_zeros() as usize;
        bits &= bits - 1;
        Some(col)
    })
}

/// Mask of the `W` columns of a row mask (every bit for 64 columns or more).
pub(crate) const fn full_row<const W: usize>() -> u64 {
    if W >= 64 { u64::MAX } else { (1u64 << W) - 1 }
}

/// One grid row's kinds as two bit planes: bit i of `lo` and `hi` are bits 0 and 1 of
/// column i's [`CellKind`] (the first 64 columns; beyond them the row reads unknown). One pass
/// over the row gives every kind's mask, where a mask per kind would read it once each.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RowPlanes {
    lo: u64,
    hi: u64,
}

impl RowPlanes {
    /// The planes of `row`.
    ///
    /// Four cells a step: their kinds' low (high) bits, one a byte, are gathered into four
    /// bits by one multiplication — a few instructions per cell on a 32-bit core.
    #[inline]
    pub fn of<const W: usize>(row: &[CellKind; W]) -> Self {
        // Bit 8j of a word times this lands in bit 24 + j, and no two products collide there.
        const GATHER: u32 = 1 << 24 | 1 << 17 | 1 << 10 | 1 << 3;
        let gather = |x: u32| u64::from((x & 0x0101_0101).wrapping_mul(GATHER) >> 24);
        let cols = row.get(..W.min(64)).unwrap_or(&[]);
        let chunks = cols.chunks_exact(4);
        // The last columns first, so each chunk shifts in below those after it.
        let (mut lo, mut hi) = (0u64, 0u64);
        for &k in chunks.remainder().iter().rev() {
            lo = lo << 1 | u64::from(k as u8 & 1);
            hi = hi << 1 | u64::from(k as u8 >> 1);
        }
        for c in chunks.rev() {
            let Ok(four) = <[CellKind; 4]>::try_from(c) else { continue };
            let x = u32::from_le_bytes(four.map(|k| k as u8));
            lo = lo << 4 | gather(x);
            hi = hi << 4 | gather(x >> 1);
        }
        Self { lo, hi }
    }

    /// The columns of kind `k`, within `full` (the row's columns).
    #[inline]
    pub fn mask(self, k: CellKind, full: u64) -> u64 {
        let (lo, hi) = (self.lo, self.hi);
        full & match k {
            CellKind::Unknown => !(lo | hi),
            CellKind::Free => lo & !hi,
            CellKind::Obstacle => !lo & hi,
            CellKind::Fixed => lo & hi,
        }
    }
}

/// `m` grown by `h` columns each way (bits shifted past either end are dropped).
#[inline]
fn widen(m: u64, h: usize) -> u64 {
    let mut out = m;
    for k in 1..=h.min(63) {
        out |= m << k | m >> k;
    }
    out
}

/// Flags, in the pending ring, every cell of the disc of `reach` cells around (row, col).
fn stamp_disc<const W: usize, const H: usize, const RING: usize>(
    pending: &mut [[bool; W]; RING],
    row: usize,
    col: usize,
    reach: usize,
    reach2: f32,
) {
    for r in row.saturating_sub(reach)..(row + reach + 1).min(H) {
        let dr = r.abs_diff(row) as f32;
        let Some(flags) = pending.get_mut(r % RING) else { continue };
        for c in col.saturating_sub(reach)..(col + reach + 1).min(W) {
            let dc = c.abs_diff(col) as f32;
            if dr * dr + dc * dc <= reach2 {
                if let Some(f) = flags.get_mut(c) {
                    *f = true;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_cell_m_matches_new_and_rejects_bad_sizes() {
        let mut grid = LocalGrid::<8, 8>::new(0.1).unwrap();
        grid.set_cell_m(0.25, Vec2::new(1.0, 2.0)).unwrap();
        let mut fresh = LocalGrid::<8, 8>::new(0.25).unwrap();
        fresh.recentre(Vec2::new(1.0, 2.0));
        assert_eq!(grid.cell_m(), fresh.cell_m());
        assert_eq!(grid.origin(), fresh.origin());
        assert_eq!(grid.set_cell_m(0.0, Vec2::zeros()), Err(GridError::BadCellSize));
        assert_eq!(grid.set_cell_m(f32::NAN, Vec2::zeros()), Err(GridError::BadCellSize));
        assert_eq!(grid.cell_m(), 0.25, "a refused size leaves the grid as it was");
    }
    extern crate std;
    use proptest::prelude::*;
    use std::vec::Vec;

    /// Built at compile time, as a `static` control loop builds it.
    static CONST_GRID: Result<LocalGrid<8, 6>, GridError> = LocalGrid::new(0.25);

    #[test]
    fn const_new_matches_recentre_at_origin() {
        let built = CONST_GRID.as_ref().unwrap();
        let mut g = LocalGrid::<8, 6>::new(0.25).unwrap();
        g.recentre(Vec2::new(1.0, 2.0));
        g.recentre(Vec2::zeros());
        assert_eq!(built.origin(), g.origin());
        assert_eq!(built.centre(built.centre_cell()), Vec2::zeros());
        const BAD: Result<LocalGrid<8, 6>, GridError> = LocalGrid::new(f32::NAN);
        assert!(matches!(BAD, Err(GridError::BadCellSize)));
    }

    fn free<const W: usize, const H: usize>() -> LocalGrid<W, H> {
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        for row in 0..H {
            for col in 0..W {
                g.set_kind(g.cell(col, row).unwrap(), CellKind::Free);
            }
        }
        g
    }

    fn marked<const W: usize, const H: usize>(
        g: &LocalGrid<W, H>,
        k: CellKind,
    ) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for row in 0..H {
            for col in 0..W {
                if g.kind(g.cell(col, row).unwrap()) == k {
                    out.push((col, row));
                }
            }
        }
        out
    }

    #[test]
    fn a_bad_cell_size_is_refused() {
        for cell_m in [0.0, -0.1, f32::NAN, f32::INFINITY] {
            assert_eq!(LocalGrid::<8, 8>::new(cell_m).err(), Some(GridError::BadCellSize));
        }
        assert!(std::format!("{}", GridError::BadCellSize).contains("cell size"));
    }

    #[test]
    fn recentring_puts_the_point_at_the_centre_cell_and_clears_everything() {
        let mut g = free::<64, 64>();
        g.set_fixed(g.cell(3, 3).unwrap(), 1.0);
        let p = Vec2::new(12.34, -5.6);
        g.recentre(p);
        let c = g.centre_cell();
        assert_eq!((c.col(), c.row()), (32, 32));
        assert!((g.centre(c) - p).norm() < 1e-5);
        assert_eq!(g.cell_at(p), Some(c));
        assert_eq!(g.count(CellKind::Unknown), 64 * 64);
        assert!(g.potentials().iter().flatten().all(|v| *v == 0.0));
        assert!((g.origin() - (p - Vec2::new(3.25, 3.25))).norm() < 1e-5);
        // The grid covers 3 m from the centre in every direction at the default cell size.
        assert!(g.cell_at(p + Vec2::new(3.0, -3.0)).is_some());
        assert!(g.cell_at(p + Vec2::new(-3.0, 3.0)).is_some());
    }

    #[test]
    fn cell_centres_and_points_round_trip_and_outside_is_none() {
        let g = LocalGrid::<10, 7>::new(0.25).unwrap();
        for row in 0..7 {
            for col in 0..10 {
                let c = g.cell(col, row).unwrap();
                assert_eq!(g.cell_at(g.centre(c)), Some(c));
            }
        }
        assert_eq!(g.cell(10, 0), None);
        assert_eq!(g.cell(0, 7), None);
        let o = g.origin();
        assert_eq!(g.cell_at(o - Vec2::new(0.01, 0.0)), None);
        assert_eq!(g.cell_at(o + Vec2::new(2.5, 0.1)), None);
        assert_eq!(g.cell_at(Vec2::new(f32::NAN, 0.0)), None);
        assert_eq!(g.cell_at(o), g.cell(0, 0));
    }

    #[test]
    fn sources_and_sinks_go_only_on_open_cells() {
        let mut g = free::<8, 8>();
        let c = g.cell(2, 5).unwrap();
        g.place_sink(c).unwrap();
        assert_eq!((g.kind(c), g.potential(c)), (CellKind::Fixed, 0.0));
        g.place_source(c).unwrap();
        assert_eq!(g.potential(c), 1.0);
        let wall = g.cell(4, 4).unwrap();
        g.set_kind(wall, CellKind::Obstacle);
        assert_eq!(g.place_source(wall), Err(GridError::Blocked));
        // The classical field fixes obstacles at 1 through set_fixed.
        g.set_fixed(wall, 1.0);
        assert_eq!(g.kind(wall), CellKind::Fixed);
    }

    #[test]
    fn a_cell_of_a_bigger_grid_reads_as_a_wall_and_writes_nowhere() {
        let big = LocalGrid::<64, 64>::new(0.1).unwrap();
        let far = big.cell(60, 60).unwrap();
        let mut small = free::<8, 8>();
        assert_eq!(small.kind(far), CellKind::Unknown);
        small.set_kind(far, CellKind::Obstacle);
        small.set_potential(far, 3.0);
        assert_eq!(small.place_source(far), Err(GridError::Blocked));
        assert_eq!(small.count(CellKind::Free), 64);
    }

    #[test]
    fn a_segment_marks_a_connected_run_of_cells_between_its_ends() {
        let mut g = free::<32, 32>();
        let o = g.origin();
        let (a, b) = (o + Vec2::new(0.35, 0.42), o + Vec2::new(2.71, 1.93));
        let n = g.mark_segment(a, b, CellKind::Obstacle);
        let cells = marked(&g, CellKind::Obstacle);
        assert_eq!(n, cells.len());
        // |Δcol| + |Δrow| + 1 cells, every one 4-adjacent to another.
        assert_eq!(n, (27 - 3) + (19 - 4) + 1);
        assert!(cells.contains(&(3, 4)) && cells.contains(&(27, 19)));
        for &(c, r) in &cells {
            let touching =
                cells.iter().filter(|&&(c2, r2)| c.abs_diff(c2) + r.abs_diff(r2) == 1).count();
            assert!(touching >= 1);
        }
        // Horizontal, vertical and degenerate segments.
        let mut h = free::<16, 16>();
        let o = h.origin();
        assert_eq!(
            h.mark_segment(
                o + Vec2::new(0.05, 0.55),
                o + Vec2::new(1.55, 0.55),
                CellKind::Obstacle
            ),
            16
        );
        assert_eq!(
            h.mark_segment(o + Vec2::new(0.75, 0.05), o + Vec2::new(0.75, 1.55), CellKind::Unknown),
            16
        );
        assert_eq!(
            h.mark_segment(o + Vec2::new(0.75, 0.75), o + Vec2::new(0.75, 0.75), CellKind::Fixed),
            1
        );
    }

    #[test]
    fn a_segment_is_clipped_to_the_grid() {
        let mut g = free::<16, 16>();
        let o = g.origin();
        let n =
            g.mark_segment(o + Vec2::new(-5.0, 0.85), o + Vec2::new(5.0, 0.85), CellKind::Obstacle);
        assert_eq!(n, 16);
        assert_eq!(
            g.mark_segment(
                o + Vec2::new(-5.0, -1.0),
                o + Vec2::new(-1.0, -5.0),
                CellKind::Obstacle
            ),
            0
        );
        assert_eq!(g.mark_segment(Vec2::new(f32::NAN, 0.0), o, CellKind::Obstacle), 0);
        let n = g.mark_segment(
            o + Vec2::new(-50.0, -50.0),
            o + Vec2::new(50.0, 50.0),
            CellKind::Unknown,
        );
        assert!((16..=32).contains(&n), "{n}");
    }

    #[test]
    fn a_full_circle_closes_its_inside_off() {
        let mut g = free::<48, 48>();
        let centre = g.centre(g.centre_cell());
        g.mark_arc(centre, 1.5, 0.0, core::f32::consts::TAU, CellKind::Obstacle);
        // Flood from the centre over non-obstacle cells (4-connected): the edge is unreachable.
        let mut seen = std::vec![false; 48 * 48];
        let mut stack = std::vec![(24usize, 24usize)];
        while let Some((c, r)) = stack.pop() {
            if seen[r * 48 + c] || g.kind(g.cell(c, r).unwrap()) == CellKind::Obstacle {
                continue;
            }
            seen[r * 48 + c] = true;
            assert!(c > 0 && r > 0 && c < 47 && r < 47, "escaped at ({c}, {r})");
            stack.extend([(c + 1, r), (c - 1, r), (c, r + 1), (c, r - 1)]);
        }
        // And it marks only cells near the circle.
        for (c, r) in marked(&g, CellKind::Obstacle) {
            let d = (g.centre(g.cell(c, r).unwrap()) - centre).norm();
            assert!((d - 1.5).abs() < 0.08, "({c}, {r}) at {d}");
        }
    }

    #[test]
    fn an_arc_covers_only_its_span() {
        let mut g = free::<48, 48>();
        let centre = g.centre(g.centre_cell());
        let n = g.mark_arc(centre, 1.0, 0.0, core::f32::consts::FRAC_PI_2, CellKind::Obstacle);
        assert!(n > 0);
        for (c, r) in marked(&g, CellKind::Obstacle) {
            let d = g.centre(g.cell(c, r).unwrap()) - centre;
            assert!(d.x > -0.1 && d.y > -0.1, "({c}, {r}) {d:?}");
        }
        // From 3π/2 counter-clockwise to π/2 wraps through 0: the right half only.
        let mut h = free::<48, 48>();
        h.mark_arc(
            centre,
            1.0,
            1.5 * core::f32::consts::PI,
            0.5 * core::f32::consts::PI,
            CellKind::Obstacle,
        );
        for (c, r) in marked(&h, CellKind::Obstacle) {
            assert!((h.centre(h.cell(c, r).unwrap()) - centre).x > -0.1);
        }
        assert_eq!(h.mark_arc(centre, f32::NAN, 0.0, 1.0, CellKind::Obstacle), 0);
    }

    #[test]
    fn a_sector_marks_the_cells_whose_centres_it_holds() {
        let mut g = free::<64, 64>();
        let apex = g.centre(g.centre_cell());
        let (from, to) = (0.3, 0.9);
        let n = g.mark_sector(apex, 2.0, from, to, CellKind::Unknown, None);
        let mut expected = 0;
        for row in 0..64 {
            for col in 0..64 {
                let c = g.cell(col, row).unwrap();
                let d = g.centre(c) - apex;
                let a = libm::atan2f(d.y, d.x);
                let inside = d.norm() <= 2.0 && ((from..=to).contains(&a) || d.norm() == 0.0);
                // Cells right on an edge may go either way in f32.
                let near_edge = (a - from).abs() < 1e-4
                    || (a - to).abs() < 1e-4
                    || (d.norm() - 2.0).abs() < 1e-4;
                if !near_edge {
                    assert_eq!(g.kind(c) == CellKind::Unknown, inside, "({col}, {row})");
                }
                expected += usize::from(inside);
            }
        }
        assert!(n.abs_diff(expected) <= 2, "{n} vs {expected}");
        // `only`: an overwrite of unknown cells leaves the rest alone.
        g.set_kind(g.centre_cell(), CellKind::Fixed);
        let m = g.mark_sector(apex, 2.0, from, to, CellKind::Free, Some(CellKind::Unknown));
        assert_eq!(m, n - 1);
        assert_eq!(g.kind(g.centre_cell()), CellKind::Fixed);
        assert_eq!(g.count(CellKind::Unknown), 0);
    }

    #[test]
    fn a_wide_sector_and_a_full_disc() {
        let mut g = free::<32, 32>();
        let apex = g.centre(g.centre_cell());
        // 3π/2 wide, missing only the quadrant below and to the right.
        let n =
            g.mark_sector(apex, 1.0, 0.0, 1.5 * core::f32::consts::PI, CellKind::Obstacle, None);
        for (c, r) in marked(&g, CellKind::Obstacle) {
            let d = g.centre(g.cell(c, r).unwrap()) - apex;
            assert!(!(d.x > 0.01 && d.y < -0.01), "({c}, {r})");
        }
        let mut h = free::<32, 32>();
        let full = h.mark_sector(apex, 1.0, 0.0, core::f32::consts::TAU, CellKind::Obstacle, None);
        assert!(full > n && (full as f32 - core::f32::consts::PI * 100.0).abs() < 20.0, "{full}");
    }

    #[test]
    fn inflation_grows_obstacles_by_the_radius_without_cascading() {
        let mut g = free::<16, 16>();
        g.set_kind(g.cell(8, 8).unwrap(), CellKind::Obstacle);
        let mut once = g.clone();
        // 0.1 m at 0.1 m cells: the four edge neighbours only, not their neighbours.
        assert_eq!(once.inflate_obstacles(0.1), 4);
        assert_eq!(once.count(CellKind::Obstacle), 5);
        // 0.25 m: every cell centre within 2.5 cells, 21 in all.
        assert_eq!(g.inflate_obstacles(0.25), 20);
        for (c, r) in marked(&g, CellKind::Obstacle) {
            assert!(c.abs_diff(8).pow(2) + r.abs_diff(8).pow(2) <= 6, "({c}, {r})");
        }
    }

    #[test]
    fn inflation_converts_only_free_cells() {
        let mut g = free::<12, 12>();
        g.set_kind(g.cell(5, 5).unwrap(), CellKind::Obstacle);
        g.set_kind(g.cell(6, 5).unwrap(), CellKind::Unknown);
        g.set_fixed(g.cell(4, 5).unwrap(), 1.0);
        g.inflate_obstacles(0.3);
        assert_eq!(g.kind(g.cell(6, 5).unwrap()), CellKind::Unknown);
        assert_eq!(g.kind(g.cell(4, 5).unwrap()), CellKind::Fixed);
        assert_eq!(g.kind(g.cell(5, 7).unwrap()), CellKind::Obstacle);
        assert_eq!(g.inflate_obstacles(f32::NAN), 0);
        assert_eq!(g.inflate_obstacles(-1.0), 0);
        // A huge radius is clamped to MAX_INFLATE_CELLS.
        let mut h = free::<40, 40>();
        h.set_kind(h.cell(20, 20).unwrap(), CellKind::Obstacle);
        h.inflate_obstacles(100.0);
        assert_eq!(h.kind(h.cell(20 + MAX_INFLATE_CELLS, 20).unwrap()), CellKind::Obstacle);
        assert_eq!(h.kind(h.cell(21 + MAX_INFLATE_CELLS, 20).unwrap()), CellKind::Free);
    }

    #[test]
    fn inflation_at_the_grid_edge_stays_inside() {
        let mut g = free::<8, 8>();
        g.set_kind(g.cell(0, 0).unwrap(), CellKind::Obstacle);
        g.set_kind(g.cell(7, 7).unwrap(), CellKind::Obstacle);
        assert_eq!(g.inflate_obstacles(0.2), 2 * 5);
    }

    proptest! {
        #[test]
        fn marking_never_panics_and_stays_bounded(
            ax in -20.0f32..20.0, ay in -20.0f32..20.0, bx in -20.0f32..20.0, by in -20.0f32..20.0,
            radius in -1.0f32..10.0, from in -10.0f32..10.0, to in -10.0f32..10.0,
            inflate in -1.0f32..3.0,
        ) {
            let mut g = free::<24, 20>();
            let (a, b) = (Vec2::new(ax, ay), Vec2::new(bx, by));
            prop_assert!(g.mark_segment(a, b, CellKind::Obstacle) <= 24 + 20);
            let arc = g.mark_arc(a, radius, from, to, CellKind::Unknown);
            prop_assert!(arc <= MAX_ARC_CHORDS * (24 + 20));
            prop_assert!(g.mark_sector(b, radius, from, to, CellKind::Obstacle, Some(CellKind::Free)) <= 24 * 20);
            let before = g.count(CellKind::Free);
            let grown = g.inflate_obstacles(inflate);
            prop_assert_eq!(g.count(CellKind::Free), before - grown);
        }

        /// A row's planes give every kind's columns, at any width up to a word.
        #[test]
        fn row_planes_give_each_kinds_columns(kinds in proptest::collection::vec(0u8..4, 64)) {
            let kind = |k: u8| [CellKind::Unknown, CellKind::Free, CellKind::Obstacle, CellKind::Fixed][usize::from(k)];
            let row: [CellKind; 64] = core::array::from_fn(|i| kind(kinds[i]));
            let narrow: [CellKind; 39] = core::array::from_fn(|i| kind(kinds[i]));
            for k in [CellKind::Unknown, CellKind::Free, CellKind::Obstacle, CellKind::Fixed] {
                let want = |n: usize| (0..n).filter(|&i| row[i] == k).fold(0u64, |m, i| m | 1 << i);
                prop_assert_eq!(RowPlanes::of(&row).mask(k, u64::MAX), want(64));
                prop_assert_eq!(RowPlanes::of(&narrow).mask(k, (1 << 39) - 1), want(39));
            }
        }

        /// Rows grown as bit masks convert exactly the cells that discs stamped cell by cell
        /// do, whatever the kinds around them and the radius.
        #[test]
        fn row_inflation_converts_the_cells_stamping_does(
            kinds in proptest::collection::vec(0u8..4, 40 * 30),
            radius in 0.0f32..1.2,
        ) {
            let mut rows = LocalGrid::<40, 30>::new(0.1).unwrap();
            for (i, &k) in kinds.iter().enumerate() {
                let kind = [CellKind::Unknown, CellKind::Free, CellKind::Obstacle, CellKind::Fixed];
                rows.set_kind(rows.cell(i % 40, i / 40).unwrap(), kind[usize::from(k)]);
            }
            let mut cells = rows.clone();
            let grown = rows.inflate_obstacles(radius);
            let stamped = cells.inflation_reach(radius).map_or(0, |(n, r2)| cells.inflate_cells(n, r2));
            prop_assert_eq!(grown, stamped);
            prop_assert_eq!(rows.kinds(), cells.kinds());
        }

        /// A sector marks exactly the cells the plain test over the whole grid picks, cones
        /// (looked at row by row around their chords) and wider sectors alike.
        #[test]
        fn a_sector_marks_the_cells_the_plain_test_picks(
            ax in -1.0f32..4.0, ay in -1.0f32..3.0, radius in 0.0f32..3.0,
            from in -7.0f32..7.0, span in 0.0f32..7.0,
        ) {
            let apex = Vec2::new(ax, ay);
            let mut g = free::<24, 20>();
            let n = g.mark_sector(apex, radius, from, from + span, CellKind::Obstacle, None);
            let span = arc_span(from, from + span).unwrap();
            // The edges' directions as `mark_sector` works them out.
            let (from_dir, to_dir) = (unit(from), unit(from + span));
            let mut plain = 0;
            for row in 0..20 {
                for col in 0..24 {
                    let c = g.cell(col, row).unwrap();
                    let d = g.centre(c) - apex;
                    let inside = d.x * d.x + d.y * d.y <= radius * radius
                        && (span >= core::f32::consts::TAU || in_sector(d, from_dir, to_dir, span));
                    plain += usize::from(inside);
                    prop_assert_eq!(g.kind(c) == CellKind::Obstacle, inside, "cell {:?}", c);
                }
            }
            prop_assert_eq!(n, plain);
        }
    }
}
