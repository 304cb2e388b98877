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

use crate::geometry::{Vec2, wrap_angle};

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
    pub fn new(cell_m: f32) -> Result<Self, GridError> {
        const {
            assert!(
                W >= 4 && H >= 4 && W <= 4096 && H <= 4096,
                "fix: a LocalGrid needs 4..=4096 cells in each direction"
            )
        };
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(GridError::BadCellSize);
        }
        let mut grid = Self {
            kinds: [[CellKind::Unknown; W]; H],
            potentials: [[0.0; W]; H],
            origin: Vec2::zeros(),
            cell_m,
        };
        grid.recentre(Vec2::zeros());
        Ok(grid)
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
        let half = Vec2::new((W / 2) as f32 + 0.5, (H / 2) as f32 + 0.5) * self.cell_m;
        self.origin = centre - half;
        self.kinds = [[CellKind::Unknown; W]; H];
        self.potentials = [[0.0; W]; H];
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

    /// The up-to-four edge neighbours of `c` inside the grid (east, west, north, south).
    pub fn neighbours4(&self, c: Cell) -> impl Iterator<Item = Cell> + use<W, H> {
        let (col, row) = (c.col(), c.row());
        let east = self.cell(col + 1, row);
        let west = col.checked_sub(1).and_then(|w| self.cell(w, row));
        let north = self.cell(col, row + 1);
        let south = row.checked_sub(1).and_then(|s| self.cell(col, s));
        [east, west, north, south].into_iter().flatten()
    }

    /// Sets the cell containing `p` to `k`; false if `p` is outside the grid.
    pub fn mark_point(&mut self, p: Vec2, k: CellKind) -> bool {
        match self.cell_at(p) {
            Some(c) => {
                self.set_kind(c, k);
                true
            }
            None => false,
        }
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
            centre + Vec2::new(libm::cosf(a), libm::sinf(a)) * radius_m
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
    /// `kind` now. Returns how many cells it set; it visits at most W·H cells.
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
        let from_dir = Vec2::new(libm::cosf(from_rad), libm::sinf(from_rad));
        let to_dir = Vec2::new(libm::cosf(from_rad + span), libm::sinf(from_rad + span));
        let full = span >= core::f32::consts::TAU;
        let r2 = radius_m * radius_m;
        let mut count = 0;
        for row in rows {
            for col in cols.clone() {
                let Some(c) = self.cell(col, row) else { continue };
                let d = self.centre(c) - apex;
                if d.x * d.x + d.y * d.y > r2 {
                    continue;
                }
                if !(full || in_sector(d, from_dir, to_dir, span)) {
                    continue;
                }
                if only.is_some_and(|o| o != self.kind(c)) {
                    continue;
                }
                self.set_kind(c, k);
                count += 1;
            }
        }
        count
    }

    /// Grows obstacles by `radius_m` (configuration space for a robot of radius δ): every
    /// free cell whose centre lies within `radius_m` of an obstacle cell's centre becomes an
    /// obstacle. Only free cells change — unknown cells stay unknown (the planner needs the
    /// edge of the sensed region) and fixed cells stay fixed. The radius is clamped to
    /// [`MAX_INFLATE_CELLS`] cells. Returns how many cells it converted.
    pub fn inflate_obstacles(&mut self, radius_m: f32) -> usize {
        if !(radius_m.is_finite() && radius_m > 0.0) {
            return 0;
        }
        let reach_cells = radius_m / self.cell_m;
        let (reach, reach2) = if reach_cells >= MAX_INFLATE_CELLS as f32 {
            (MAX_INFLATE_CELLS, (MAX_INFLATE_CELLS * MAX_INFLATE_CELLS) as f32)
        } else {
            (libm::floorf(reach_cells) as usize, reach_cells * reach_cells)
        };
        // Stamps of original obstacles go to a ring of pending rows, so cells converted here
        // never seed further growth: row q is final once rows up to q + reach are stamped.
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
    fn box_around(
        &self,
        p: Vec2,
        radius_m: f32,
    ) -> (core::ops::Range<usize>, core::ops::Range<usize>) {
        let (x, y) = self.to_cells(p);
        let r = radius_m / self.cell_m;
        let span = |lo: f32, hi: f32, n: usize| {
            let lo = libm::floorf(lo).clamp(0.0, n as f32) as usize;
            let hi = (libm::floorf(hi) + 1.0).clamp(0.0, n as f32) as usize;
            lo..hi.max(lo)
        };
        (span(x - r, x + r, W), span(y - r, y + r, H))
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
        let clampc = |v: f32, n: usize| libm::floorf(v).clamp(0.0, (n - 1) as f32) as usize;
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
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 <= t1 { Some((t0, t1)) } else { None }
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
