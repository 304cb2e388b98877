//! The occupancy memory: what the sonars sensed, on one world lattice, kept across plans and
//! attempts.
//!
//! Where it sits in DESIGN.md's flow: between sensing and the planner. Every reading goes in as
//! it arrives ([`Occupancy::note_reading`]); each plan's local grid Ω_s is seeded from it
//! ([`Occupancy::seed`]), so what was sensed earlier — beyond the 6.4 m window too — still
//! bounds the local problem; and the route field ([`crate::route`]) runs over it toward the
//! goal.
//!
//! # Evidence
//!
//! A sonar reading says two things (Moravec & Elfes 1985): the cone up to the range is free,
//! and something stands somewhere on the arc at the range. Each cell holds a small signed
//! log-odds counter, [`EVIDENCE_MIN`]..=[`EVIDENCE_MAX`] (4 bits; 0 is unknown): every cone
//! whose free sector holds the cell's centre takes [`FREE_STEP`] off, and every echo arc adds
//! [`ARC_EVIDENCE`] shared among the cells it crosses (only one of them really holds the
//! echo) — a far one ([`NEAR_ECHO_M`]) less, [`FAR_ARC_EVIDENCE`], and never past
//! [`CONFIRMED_EVIDENCE`] — except cells another cone of the same scan sees through; an echo
//! counts again only from another pose ([`ARC_POSE_STEP_M`], [`ARC_TURN_STEP_RAD`]). A cell is [`Belief::Occupied`] at
//! [`OCCUPIED_EVIDENCE`] or more, [`Belief::Free`] at [`FREE_EVIDENCE`] or less. So one ghost
//! echo only dents a door seen free many times, walls seen again and again saturate, and a door
//! that closes (or a person who walks away) turns the cell over after a few readings. A cone
//! with no echo is weaker evidence (specular surfaces return none at grazing angles): it never
//! lowers a cell that is occupied. The body disk is free wherever the robot stands
//! ([`Occupancy::note_body`]).
//!
//! # Extent
//!
//! [`MEMORY_SIDE`]² cells of `cell_m` (0.3 m by default: 33.6 m × 33.6 m), two cells a byte.
//! [`Occupancy::anchor`] places it over start and goal when both fit; otherwise it is centred
//! on the robot, and it *scrolls*: when the robot comes within [`SCROLL_MARGIN_CELLS`] of an
//! edge, the memory moves by half its side, and what falls off the far edge is forgotten
//! ([`Occupancy::forgotten`] counts those cells, and the log says so). A goal outside the
//! memory is not lost: the route field leaves the memory toward it (see [`crate::route`]).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; every loop is bounded by [`MEMORY_SIDE`], a reading's
//! bounding box (at most the memory) or [`MAX_ARC_SAMPLES`].

use crate::config::MAX_SONARS;
use crate::drivers::sonar::Reading;
use crate::geometry::{Pose, Vec2, distance, fmax, fmin, within, wrap_angle};
use crate::grid::{CellKind, LocalGrid};
use crate::sector::{Sector, arc_points};
use crate::sensing::Scan;
use core::ops::Range;

/// Cells per side of the memory (an even number: two cells share a byte).
pub const MEMORY_SIDE: usize = 112;

/// Bytes per memory row.
pub(crate) const ROW_BYTES: usize = MEMORY_SIDE / 2;

const _: () = assert!(
    MEMORY_SIDE % 2 == 0 && MEMORY_SIDE <= 256,
    "fix: MEMORY_SIDE must be even (two cells a byte) and at most 256 (u8 cell indices)"
);

pub use crate::config::DEFAULT_MEMORY_CELL_M;

/// Least evidence a cell can hold (certainly free).
pub const EVIDENCE_MIN: i8 = -8;

/// Most evidence a cell can hold (certainly occupied).
pub const EVIDENCE_MAX: i8 = 7;

/// Evidence at or above which a cell is occupied.
pub const OCCUPIED_EVIDENCE: i8 = 2;

/// Evidence at or above which a cell counts as confirmed occupied: far arcs alone never get it
/// there (they stop below), near echoes do.
pub const CONFIRMED_EVIDENCE: i8 = 4;

/// Evidence one far echo's arc adds in all, shared among its cells (never past
/// [`CONFIRMED_EVIDENCE`]).
pub const FAR_ARC_EVIDENCE: u32 = 2;

/// Evidence at or below which a cell is free.
pub const FREE_EVIDENCE: i8 = -2;

/// Evidence one free cone takes off each cell whose centre it holds.
pub const FREE_STEP: i8 = 1;

/// Evidence one echo arc adds in all, shared among the cells it crosses (Moravec & Elfes: the
/// echo lies on one of them).
pub const ARC_EVIDENCE: u32 = 4;

/// Echoes farther than this are far, metres: a far arc is wide (a 25° cone at 3 m spans
/// 1.3 m), so it smears over doors it cannot see through; only a near one says where the
/// obstacle is. Far arcs add less ([`FAR_ARC_EVIDENCE`]) and never confirm a wall
/// ([`CONFIRMED_EVIDENCE`]): the route may still try a far wall when nothing else leads on.
pub const NEAR_ECHO_M: f32 = 1.5;

/// A grid column or row whose centres lie outside the memory ([`Occupancy::seed`]).
const NOT_IN_MEMORY: u8 = u8::MAX;

const _: () =
    assert!(MEMORY_SIDE < NOT_IN_MEMORY as usize, "fix: memory indices must fit below u8::MAX");

/// Most cells one echo arc is shared among.
pub const MAX_ARC_CELLS: usize = 48;

const _: () = assert!(MAX_ARC_CELLS <= 64, "fix: an arc's seen-through cells are one u64's bits");

/// Distance from an edge, in cells, at which the memory scrolls toward the robot.
pub const SCROLL_MARGIN_CELLS: i32 = 12;

/// How far the robot must move before a transducer's echo adds occupied evidence again,
/// metres.
pub const ARC_POSE_STEP_M: f32 = 0.15;

/// How far the robot must turn before a transducer's echo adds occupied evidence again,
/// radians (10°).
pub const ARC_TURN_STEP_RAD: f32 = 10.0 * core::f32::consts::PI / 180.0;

/// Most samples along one echo arc.
pub const MAX_ARC_SAMPLES: usize = 128;

/// What the memory believes of a cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Belief {
    /// Not enough evidence either way.
    Unknown,
    /// Seen free.
    Free,
    /// Seen occupied.
    Occupied,
}

/// A cell of the memory, by column and row (both below [`MEMORY_SIDE`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct MemCell {
    col: u8,
    row: u8,
}

impl MemCell {
    /// Column, from the west edge.
    #[inline]
    pub fn col(self) -> usize {
        usize::from(self.col)
    }

    /// Row, from the south edge.
    #[inline]
    pub fn row(self) -> usize {
        usize::from(self.row)
    }
}

/// Cells a scroll moved and forgot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Scroll {
    /// Columns the memory moved east (negative: west).
    pub cols: i32,
    /// Rows the memory moved north (negative: south).
    pub rows: i32,
    /// Cells with evidence that fell off the far edge.
    pub forgotten: u32,
}

/// The occupancy memory (see the module docs): 4-bit evidence per cell on a world lattice.
///
/// ```
/// use firmware::occupancy::{Belief, Occupancy};
/// use firmware::Vec2;
///
/// let mut mem = Occupancy::new();
/// mem.reset(0.3, Vec2::new(5.0, 5.0))?;
/// assert_eq!(mem.belief_at(Vec2::new(5.0, 5.0)), Some(Belief::Unknown));
/// mem.note_body(Vec2::new(5.0, 5.0), 0.2);
/// assert_eq!(mem.belief_at(Vec2::new(5.0, 5.0)), Some(Belief::Free));
/// // Far outside the 33.6 m memory there is nothing to believe:
/// assert_eq!(mem.belief_at(Vec2::new(500.0, 5.0)), None);
/// // A bad cell size is refused:
/// assert!(mem.reset(0.0, Vec2::zeros()).is_err());
/// # Ok::<(), firmware::grid::GridError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Occupancy {
    cells: [[u8; ROW_BYTES]; MEMORY_SIDE],
    /// World-lattice index (x, y) of cell (0, 0).
    origin: (i32, i32),
    cell_m: f32,
    changes: u32,
    forgotten: u32,
    /// Where each transducer's echo last added occupied evidence: an echo counts again only
    /// from another pose, so a robot standing still does not turn a smeared arc into a wall.
    arc_poses: [Option<Pose>; MAX_SONARS],
}

impl Default for Occupancy {
    fn default() -> Self {
        Self::new()
    }
}

/// World-lattice index of the cell of size `cell_m` holding coordinate `x`, if representable.
fn lattice(x: f32, cell_m: f32) -> Option<i32> {
    let v = crate::geometry::floor(x / cell_m);
    (v.is_finite() && v.abs() < 1e8).then_some(v as i32)
}

/// Evidence stored in a nibble (4-bit two's complement).
#[inline]
pub(crate) fn decode(n: u8) -> i8 {
    let n = (n & 0x0f) as i8;
    if n >= 8 { n - 16 } else { n }
}

/// The nibble holding evidence `e`.
#[inline]
fn encode(e: i8) -> u8 {
    (e as u8) & 0x0f
}

/// Which belief evidence `e` makes.
#[inline]
pub fn belief_of(e: i8) -> Belief {
    if e >= OCCUPIED_EVIDENCE {
        Belief::Occupied
    } else if e <= FREE_EVIDENCE {
        Belief::Free
    } else {
        Belief::Unknown
    }
}

impl Occupancy {
    /// An all-unknown memory of [`DEFAULT_MEMORY_CELL_M`] cells with cell (0, 0) at the world
    /// origin; a `const fn`, for a loop built in a `static` (its bytes are all zero).
    pub const fn new() -> Self {
        Self {
            cells: [[0; ROW_BYTES]; MEMORY_SIDE],
            origin: (0, 0),
            cell_m: DEFAULT_MEMORY_CELL_M,
            changes: 0,
            forgotten: 0,
            arc_poses: [None; MAX_SONARS],
        }
    }

    /// Forgets everything and centres the memory on `centre` with `cell_m` cells.
    ///
    /// # Errors
    /// [`GridError::BadCellSize`](crate::grid::GridError::BadCellSize) if `cell_m` is not
    /// finite and above zero, or `centre` is not finite; the memory is left as it was.
    pub fn reset(&mut self, cell_m: f32, centre: Vec2) -> Result<(), crate::grid::GridError> {
        let bad = crate::grid::GridError::BadCellSize;
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return Err(bad);
        }
        let (Some(x), Some(y)) = (lattice(centre.x, cell_m), lattice(centre.y, cell_m)) else {
            return Err(bad);
        };
        let half = (MEMORY_SIDE / 2) as i32;
        self.cells = [[0; ROW_BYTES]; MEMORY_SIDE];
        self.origin = (x.saturating_sub(half), y.saturating_sub(half));
        self.cell_m = cell_m;
        self.changes = 0;
        self.forgotten = 0;
        self.arc_poses = [None; MAX_SONARS];
        Ok(())
    }

    /// Forgets everything and places the memory for a run from `start` to `goal`: centred
    /// between them when both fit with two cells to spare, else centred on the start.
    /// Returns whether the goal lies inside.
    ///
    /// # Errors
    /// As [`reset`](Self::reset).
    pub fn anchor(
        &mut self,
        cell_m: f32,
        start: Vec2,
        goal: Vec2,
    ) -> Result<bool, crate::grid::GridError> {
        let span = (MEMORY_SIDE - 4) as f32 * cell_m;
        let fits = (start.x - goal.x).abs() < span && (start.y - goal.y).abs() < span;
        let centre = if fits { (start + goal) * 0.5 } else { start };
        self.reset(cell_m, centre)?;
        Ok(self.contains(goal))
    }

    /// The cells' evidence as stored, row by row (two cells a byte, a nibble each): what a
    /// learned-state file keeps, with [`origin_index`](Self::origin_index) and
    /// [`cell_m`](Self::cell_m).
    pub fn as_bytes(&self) -> &[u8] {
        self.cells.as_flattened()
    }

    /// Bytes of [`as_bytes`](Self::as_bytes).
    pub const BYTES: usize = MEMORY_SIDE * ROW_BYTES;

    /// Puts back a memory kept by [`as_bytes`](Self::as_bytes): `cell_m` cells, cell (0, 0)
    /// at world-lattice index `origin`.
    ///
    /// # Errors
    /// [`GridError::BadCellSize`](crate::grid::GridError::BadCellSize) if `cell_m` is not
    /// finite and above zero or `bytes` is not [`Self::BYTES`] long; the memory is left as it
    /// was.
    pub fn restore(
        &mut self,
        cell_m: f32,
        origin: (i32, i32),
        bytes: &[u8],
    ) -> Result<(), crate::grid::GridError> {
        if !(cell_m.is_finite() && cell_m > 0.0) || bytes.len() != Self::BYTES {
            return Err(crate::grid::GridError::BadCellSize);
        }
        for (row, from) in self.cells.iter_mut().zip(bytes.chunks_exact(ROW_BYTES)) {
            row.copy_from_slice(from);
        }
        self.origin = origin;
        self.cell_m = cell_m;
        self.changes = self.changes.wrapping_add(1);
        self.arc_poses = [None; MAX_SONARS];
        Ok(())
    }

    /// Cell size, metres.
    #[inline]
    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// World position of the lower-left corner of cell (0, 0).
    pub fn origin_m(&self) -> Vec2 {
        Vec2::new(self.origin.0 as f32, self.origin.1 as f32) * self.cell_m
    }

    /// World-lattice index of cell (0, 0).
    pub fn origin_index(&self) -> (i32, i32) {
        self.origin
    }

    /// Classification changes so far (any cell turning free, occupied or unknown): the route
    /// field is out of date when this moved on.
    pub fn changes(&self) -> u32 {
        self.changes
    }

    /// Cells with evidence forgotten by scrolling so far.
    pub fn forgotten(&self) -> u32 {
        self.forgotten
    }

    /// The cell at `col`, `row`, if it lies in the memory.
    #[inline]
    pub fn cell(&self, col: usize, row: usize) -> Option<MemCell> {
        (col < MEMORY_SIDE && row < MEMORY_SIDE)
            .then_some(MemCell { col: col as u8, row: row as u8 })
    }

    /// The cell at world-lattice index (`x`, `y`), if it lies in the memory.
    pub fn cell_of_index(&self, x: i32, y: i32) -> Option<MemCell> {
        let (c, r) =
            (i64::from(x) - i64::from(self.origin.0), i64::from(y) - i64::from(self.origin.1));
        let (Ok(c), Ok(r)) = (usize::try_from(c), usize::try_from(r)) else { return None };
        self.cell(c, r)
    }

    /// The cell holding world point `p`, if any.
    pub fn cell_at(&self, p: Vec2) -> Option<MemCell> {
        let (x, y) = (lattice(p.x, self.cell_m)?, lattice(p.y, self.cell_m)?);
        self.cell_of_index(x, y)
    }

    /// Whether `p` lies in the memory.
    pub fn contains(&self, p: Vec2) -> bool {
        self.cell_at(p).is_some()
    }

    /// World position of the centre of `c`.
    #[inline]
    pub fn centre(&self, c: MemCell) -> Vec2 {
        // i32, not i64: the chip converts an i32 to f32 in one instruction, an i64 in a call,
        // and the sum cannot overflow (a lattice index stays within ±10⁸, `lattice`).
        let x = self.origin.0.saturating_add(i32::from(c.col)) as f32 + 0.5;
        let y = self.origin.1.saturating_add(i32::from(c.row)) as f32 + 0.5;
        Vec2::new(x, y) * self.cell_m
    }

    /// The nibble holding the evidence of `c` (see [`decode`]): a table index for callers
    /// that test many cells against one rule.
    #[inline]
    pub(crate) fn evidence_nibble(&self, c: MemCell) -> u8 {
        let byte = self.cells.get(c.row()).and_then(|r| r.get(c.col() / 2)).copied().unwrap_or(0);
        if c.col & 1 == 0 { byte & 0x0f } else { byte >> 4 }
    }

    /// The evidence of `c`.
    #[inline]
    pub fn evidence(&self, c: MemCell) -> i8 {
        decode(self.evidence_nibble(c))
    }

    /// What the memory believes of `c`.
    #[inline]
    pub fn belief(&self, c: MemCell) -> Belief {
        belief_of(self.evidence(c))
    }

    /// What the memory believes of the cell holding `p` (`None` outside it).
    pub fn belief_at(&self, p: Vec2) -> Option<Belief> {
        self.cell_at(p).map(|c| self.belief(c))
    }

    fn set_evidence(&mut self, c: MemCell, e: i8) {
        let before = self.evidence(c);
        if let Some(byte) = self.cells.get_mut(c.row()).and_then(|r| r.get_mut(c.col() / 2)) {
            *byte = if c.col & 1 == 0 {
                (*byte & 0xf0) | encode(e)
            } else {
                (*byte & 0x0f) | (encode(e) << 4)
            };
        }
        if belief_of(before) != belief_of(e) {
            self.changes = self.changes.wrapping_add(1);
        }
    }

    /// Adds `delta` to the evidence of `c`, within [`EVIDENCE_MIN`]..=[`EVIDENCE_MAX`].
    pub fn add(&mut self, c: MemCell, delta: i8) {
        let e = self.evidence(c).saturating_add(delta).clamp(EVIDENCE_MIN, EVIDENCE_MAX);
        self.set_evidence(c, e);
    }

    /// The robot stands at `p` with radius `radius_m`: the cell under it and every cell whose
    /// centre its body covers are certainly free.
    pub fn note_body(&mut self, p: Vec2, radius_m: f32) {
        let r = fmax(radius_m, 0.0);
        let own = self.cell_at(p);
        for c in self.box_cells(p - Vec2::new(r, r), p + Vec2::new(r, r)) {
            let d = self.centre(c) - p;
            if d.dot(&d) <= r * r || own == Some(c) {
                self.set_evidence(c, EVIDENCE_MIN);
            }
        }
    }

    /// Adds transducer `k`'s latest reading in `scan` (see the module docs): its free sector,
    /// drawn like the sensing model from the robot centre out to the range plus the mount
    /// radius less half a cell, and its echo arc within ε. Invalid readings add nothing.
    pub fn note_reading<const N: usize>(&mut self, scan: &Scan<N>, k: usize) {
        let (Some(s), Some(dir), Some(half)) =
            (scan.sample(k), scan.axis_dir(k), scan.half_angle())
        else {
            return;
        };
        let (free_r, echo) = match s.reading {
            Reading::Range(r) => (r, (r <= scan.range_m()).then_some(r)),
            Reading::NoEcho => (scan.range_m(), None),
            Reading::Invalid => return,
        };
        let apex = s.pose.position;
        let radius = free_r + scan.mount_radius_m() - 0.5 * self.cell_m;
        if radius > 0.0 {
            self.note_sector(Sector::with_dir(apex, radius, dir, half), echo.is_some());
        }
        let moved = self.arc_poses.get(k).copied().flatten().is_none_or(|q| {
            distance(q.position, s.pose.position) >= ARC_POSE_STEP_M
                || wrap_angle(q.heading_rad - s.pose.heading_rad).abs() >= ARC_TURN_STEP_RAD
        });
        if let Some(r) = echo.filter(|_| moved) {
            self.note_arc(scan, k, r);
            if let Some(slot) = self.arc_poses.get_mut(k) {
                *slot = Some(s.pose);
            }
        }
    }

    /// Free evidence over the cells whose centre lies in `sector`; with `strong` false (no
    /// echo) occupied cells keep their evidence.
    fn note_sector(&mut self, sector: Option<Sector>, strong: bool) {
        let Some(sector) = sector else { return };
        let (apex, radius) = (sector.apex(), sector.radius());
        let (y_lo, y_hi) = sector.y_extent();
        let (o, cell) = (self.origin_m(), self.cell_m);
        let (cols, rows) =
            self.box_spans(Vec2::new(apex.x - radius, y_lo), Vec2::new(apex.x + radius, y_hi));
        for row in rows {
            let centre = |col: usize| self.centre(MemCell { col: col as u8, row: row as u8 });
            let run = sector.row_run(cols.clone(), |x| (x - o.x) / cell, centre);
            for col in run {
                let c = MemCell { col: col as u8, row: row as u8 };
                if strong || self.belief(c) != Belief::Occupied {
                    self.add(c, -FREE_STEP);
                }
            }
        }
    }

    /// Occupied evidence on the cells the arc of radius `r` around `o` crosses, across the
    /// cone `axis` ± `half`, each cell once — except cells another transducer of the latest
    /// scan sees through (a cone's free claim is certain, an arc only says "somewhere on
    /// here": the sensing model's carving).
    fn note_arc<const N: usize>(&mut self, scan: &Scan<N>, k: usize, r: f32) {
        let (Some(o), Some(axis)) = (scan.origin(k), scan.axis_rad(k)) else { return };
        let half = scan.half_beam_rad();
        let near = r <= NEAR_ECHO_M;
        let arc_m = 2.0 * half * r;
        let steps = libm::ceilf(arc_m / (0.5 * self.cell_m));
        let steps = if steps.is_finite() { (steps as usize).clamp(1, MAX_ARC_SAMPLES) } else { 1 };
        let mut cells: heapless::Vec<MemCell, MAX_ARC_CELLS> = heapless::Vec::new();
        for p in arc_points(o, r, axis - half, 2.0 * half, steps) {
            let Some(c) = self.cell_at(p) else { continue };
            // Consecutive samples fall in the same cell; an arc never comes back to one.
            if cells.last() != Some(&c) && cells.push(c).is_err() {
                break;
            }
        }
        // The echo lies on one of the arc's cells: each gets its share of ARC_EVIDENCE, the
        // fraction dithered by a hash of the cell and the reading (so the same on every
        // machine), unless another cone of the scan sees through it.
        let n = cells.len().max(1) as u32;
        let (total, cap) = if near {
            (ARC_EVIDENCE, EVIDENCE_MAX)
        } else {
            (FAR_ARC_EVIDENCE, CONFIRMED_EVIDENCE - 1)
        };
        let time = scan.sample(k).map_or(0, |s| s.time_us);
        let o = self.origin;
        let through =
            seen_through(scan, k, cells.iter().map(|&c| self.centre(c)), 0.5 * self.cell_m);
        for (i, c) in cells.into_iter().enumerate() {
            if through & (1 << i) != 0 {
                continue;
            }
            let lx = o.0.wrapping_add(c.col() as i32) as u32;
            let ly = o.1.wrapping_add(c.row() as i32) as u32;
            let h = mix(lx, ly, time as u32 ^ (time >> 32) as u32, k as u32);
            let whole = total / n;
            let part = u32::from(h % n < total % n);
            let add = (whole + part).min(EVIDENCE_MAX as u32) as i8;
            let e = self.evidence(c);
            if add > 0 && e < cap {
                self.set_evidence(c, e.saturating_add(add).min(cap));
            }
        }
    }

    /// The cells whose centre may lie in the box `lo`..`hi` (world metres), row by row.
    fn box_cells(&self, lo: Vec2, hi: Vec2) -> impl Iterator<Item = MemCell> + use<> {
        let (cols, rows) = self.box_spans(lo, hi);
        rows.flat_map(move |row| {
            cols.clone().map(move |col| MemCell { col: col as u8, row: row as u8 })
        })
    }

    /// The column and row ranges of the cells of the box from `lo` to `hi` (clipped).
    fn box_spans(&self, lo: Vec2, hi: Vec2) -> (Range<usize>, Range<usize>) {
        let o = self.origin_m();
        let cell = self.cell_m;
        let span = |a: f32, b: f32| {
            let a = within(crate::geometry::floor(a / cell), 0.0, MEMORY_SIDE as f32) as usize;
            let b =
                within(crate::geometry::floor(b / cell) + 1.0, 0.0, MEMORY_SIDE as f32) as usize;
            a..b.max(a)
        };
        (span(lo.x - o.x, hi.x - o.x), span(lo.y - o.y, hi.y - o.y))
    }

    /// Scrolls with the robot at `p` heading for `goal`: when the robot comes within
    /// [`SCROLL_MARGIN_CELLS`] of an edge, the memory moves toward it by as much as it can
    /// while losing the fewest cells with evidence (the strip beyond a world's outer wall,
    /// never seen, costs nothing), keeping the goal inside where that is possible; what falls
    /// off the far edge is forgotten. Returns what moved, if anything.
    pub fn follow(&mut self, p: Vec2, goal: Vec2) -> Option<Scroll> {
        let (x, y) = (lattice(p.x, self.cell_m)?, lattice(p.y, self.cell_m)?);
        let goal_at = (lattice(goal.x, self.cell_m), lattice(goal.y, self.cell_m));
        let (rel_x, rel_y) = (x.saturating_sub(self.origin.0), y.saturating_sub(self.origin.1));
        let near = |rel: i32| {
            !(SCROLL_MARGIN_CELLS..MEMORY_SIDE as i32 - SCROLL_MARGIN_CELLS).contains(&rel)
        };
        if !near(rel_x) && !near(rel_y) {
            return None;
        }
        // Cells with evidence per column and per row, only when a scroll is due.
        let (mut cols, mut rows) = ([0u16; MEMORY_SIDE], [0u16; MEMORY_SIDE]);
        for (r, bytes) in self.cells.iter().enumerate() {
            for (b, &byte) in bytes.iter().enumerate() {
                for (half, n) in [(0, byte & 0x0f), (1, byte >> 4)] {
                    if n != 0 {
                        if let Some(c) = cols.get_mut(2 * b + half) {
                            *c += 1;
                        }
                        if let Some(r) = rows.get_mut(r) {
                            *r += 1;
                        }
                    }
                }
            }
        }
        let g = |v: Option<i32>, o: i32| v.map(|v| v.saturating_sub(o));
        let dx =
            if near(rel_x) { shift_for(rel_x, &cols, g(goal_at.0, self.origin.0), 2) } else { 0 };
        let dy =
            if near(rel_y) { shift_for(rel_y, &rows, g(goal_at.1, self.origin.1), 1) } else { 0 };
        if dx == 0 && dy == 0 {
            return None;
        }
        let forgotten = self.shift(dx, dy);
        log::info!(
            "occupancy memory scrolled by ({dx}, {dy}) cells: {forgotten} cells beyond the far edges forgotten"
        );
        Some(Scroll { cols: dx, rows: dy, forgotten })
    }

    /// Moves the memory `dx` (even) columns east and `dy` rows north, in place: new cell
    /// (c, r) holds what old cell (c + dx, r + dy) held. Returns the cells with evidence
    /// dropped.
    fn shift(&mut self, dx: i32, dy: i32) -> u32 {
        let side = MEMORY_SIDE as i64;
        let (dx, dy) = (i64::from(dx), i64::from(dy));
        let kept = |v: i64, d: i64| (0..side).contains(&(v - d));
        let mut dropped = 0u32;
        for (row, bytes) in self.cells.iter().enumerate() {
            for (b, &byte) in bytes.iter().enumerate() {
                let (c, r) = (2 * b as i64, row as i64);
                let lost = |col: i64| !(kept(r, dy) && kept(col, dx));
                dropped += u32::from(byte & 0x0f != 0 && lost(c))
                    + u32::from(byte & 0xf0 != 0 && lost(c + 1));
            }
        }
        // Rows first, in the order that reads each source before it is overwritten.
        let rows = MEMORY_SIDE;
        for i in 0..rows {
            let row = if dy >= 0 { i } else { rows - 1 - i };
            let src = usize::try_from(row as i64 + dy).ok();
            let moved = src.and_then(|s| self.cells.get(s)).copied().unwrap_or([0; ROW_BYTES]);
            if let Some(dst) = self.cells.get_mut(row) {
                *dst = moved;
            }
        }
        // Then the bytes of each row, the same way.
        let bytes_dx = dx / 2;
        for bytes in self.cells.iter_mut() {
            for i in 0..ROW_BYTES {
                let b = if bytes_dx >= 0 { i } else { ROW_BYTES - 1 - i };
                let src = usize::try_from(b as i64 + bytes_dx).ok();
                let moved = src.and_then(|s| bytes.get(s)).copied().unwrap_or(0);
                if let Some(dst) = bytes.get_mut(b) {
                    *dst = moved;
                }
            }
        }
        let (ox, oy) = self.origin;
        self.origin = (ox.saturating_add(dx as i32), oy.saturating_add(dy as i32));
        self.forgotten = self.forgotten.saturating_add(dropped);
        self.changes = self.changes.wrapping_add(1);
        dropped
    }

    /// Seeds the still-unknown cells of a freshly drawn `grid` from the memory: free where it
    /// believes free, an obstacle where it believes occupied. Returns the cells seeded.
    pub fn seed<const W: usize, const H: usize>(&self, grid: &mut LocalGrid<W, H>) -> usize {
        // The memory column of each grid column's centres (and below, the row of each grid
        // row's), worked out once, not once a cell: the same `cell_at` of the same centre.
        let mut mem_cols = [NOT_IN_MEMORY; W];
        for (col, slot) in mem_cols.iter_mut().enumerate() {
            let x = grid.cell(col, 0).map(|c| grid.centre(c).x);
            let index = x.and_then(|x| lattice(x, self.cell_m));
            let rel =
                index.and_then(|i| usize::try_from(i64::from(i) - i64::from(self.origin.0)).ok());
            if let Some(rel) = rel.filter(|&r| r < MEMORY_SIDE) {
                *slot = rel as u8;
            }
        }
        let mut seeded = 0;
        for row in 0..H {
            let y = grid.cell(0, row).map(|c| grid.centre(c).y);
            let index = y.and_then(|y| lattice(y, self.cell_m));
            let rel =
                index.and_then(|i| usize::try_from(i64::from(i) - i64::from(self.origin.1)).ok());
            let Some(mem_row) = rel.filter(|&r| r < MEMORY_SIDE) else { continue };
            for (col, &mem_col) in mem_cols.iter().enumerate() {
                let Some(c) = grid.cell(col, row) else { continue };
                if mem_col == NOT_IN_MEMORY || grid.kind(c) != CellKind::Unknown {
                    continue;
                }
                let at = MemCell { col: mem_col, row: mem_row as u8 };
                let kind = match self.belief(at) {
                    Belief::Free => CellKind::Free,
                    Belief::Occupied => CellKind::Obstacle,
                    Belief::Unknown => continue,
                };
                grid.set_kind(c, kind);
                seeded += 1;
            }
        }
        seeded
    }

    /// Cells of each belief: (unknown, free, occupied).
    pub fn census(&self) -> (usize, usize, usize) {
        let (mut u, mut f, mut o) = (0, 0, 0);
        for row in &self.cells {
            for &byte in row {
                for n in [byte, byte >> 4] {
                    match belief_of(decode(n)) {
                        Belief::Unknown => u += 1,
                        Belief::Free => f += 1,
                        Belief::Occupied => o += 1,
                    }
                }
            }
        }
        (u, f, o)
    }
}

/// The move along one axis (a multiple of `multiple`) that gives a robot at `rel` its margin
/// again: among the moves that do, the one dropping the fewest cells with evidence (`known`
/// counts them per column or row), then the one keeping the goal at `goal` inside, then the
/// largest (most room ahead).
fn shift_for(rel: i32, known: &[u16; MEMORY_SIDE], goal: Option<i32>, multiple: i32) -> i32 {
    let side = MEMORY_SIDE as i32;
    // The robot ends at rel − d: inside [margin, side − margin).
    let (lo, hi) = (rel - (side - SCROLL_MARGIN_CELLS - 1), rel - SCROLL_MARGIN_CELLS);
    let toward_low = rel < SCROLL_MARGIN_CELLS;
    let lost = |d: i32| -> u32 {
        // d < 0 drops the high columns [side + d, side); d > 0 the low ones [0, d).
        known
            .iter()
            .enumerate()
            .filter(|&(i, _)| {
                let i = i as i32;
                if d < 0 { i >= side + d } else { i < d }
            })
            .map(|(_, &n)| u32::from(n))
            .sum()
    };
    let keeps_goal = |d: i32| goal.is_none_or(|g| (0..side).contains(&(g - d)));
    let mut best: Option<((u32, bool, i32), i32)> = None;
    for d in lo..=hi {
        if d == 0 || d % multiple != 0 || (d < 0) != toward_low {
            continue;
        }
        let key = (lost(d), !keeps_goal(d), -d.abs());
        if best.is_none_or(|(k, _)| key < k) {
            best = Some((key, d));
        }
    }
    best.map_or(0, |(_, d)| d)
}

/// A well-mixed hash of four words (a few multiply-xorshift rounds).
fn mix(a: u32, b: u32, c: u32, d: u32) -> u32 {
    let mut h = 0x9e37_79b9u32;
    for w in [a, b, c, d] {
        h ^= w;
        h = h.wrapping_mul(0x85eb_ca6b);
        h ^= h >> 13;
        h = h.wrapping_mul(0xc2b2_ae35);
        h ^= h >> 16;
    }
    h
}

/// Which of `points` (the first 64: bit i for the i-th) a transducer of `scan` other than `k`
/// has in its free sector (short of its range by `shy_m`). One sector per transducer, so a
/// transducer's sine and cosine are worked out once for the whole arc, not once a cell.
fn seen_through<const N: usize>(
    scan: &Scan<N>,
    k: usize,
    points: impl Iterator<Item = Vec2> + Clone,
    shy_m: f32,
) -> u64 {
    let Some(half) = scan.half_angle() else { return 0 };
    // A disc round the points (their box's centre, half its width plus half its height):
    // a cone clear of it sees through none of them.
    let (mut lo, mut hi) =
        (Vec2::new(f32::INFINITY, f32::INFINITY), -Vec2::new(f32::INFINITY, f32::INFINITY));
    for p in points.clone().take(64) {
        lo = Vec2::new(fmin(lo.x, p.x), fmin(lo.y, p.y));
        hi = Vec2::new(fmax(hi.x, p.x), fmax(hi.y, p.y));
    }
    let (centre, rho) = (0.5 * (lo + hi), 0.5 * ((hi.x - lo.x) + (hi.y - lo.y)));
    let mut through = 0u64;
    for j in (0..scan.len()).filter(|&j| j != k) {
        let (Some(s), Some(dir), Some(free)) =
            (scan.sample(j), scan.axis_dir(j), scan.free_range_m(j))
        else {
            continue;
        };
        let radius = free + scan.mount_radius_m() - shy_m;
        let cone = Sector::with_dir(s.pose.position, radius, dir, half);
        let Some(cone) = cone.filter(|_| radius > 0.0) else { continue };
        if !cone.may_meet_disc(centre, rho) {
            continue;
        }
        for (i, p) in points.clone().enumerate().take(64) {
            if cone.contains(p) {
                through |= 1 << i;
            }
        }
    }
    through
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::config::Config;
    use crate::geometry::Pose;
    use crate::testkit::{Seg, boxed, scan_of};
    use std::vec::Vec;

    fn memory_at(centre: Vec2) -> Occupancy {
        let mut m = Occupancy::new();
        m.reset(DEFAULT_MEMORY_CELL_M, centre).unwrap();
        m
    }

    fn note_all(m: &mut Occupancy, scan: &Scan) {
        for k in 0..scan.len() {
            m.note_reading(scan, k);
        }
    }

    #[test]
    fn nibbles_hold_every_evidence_value() {
        for e in EVIDENCE_MIN..=EVIDENCE_MAX {
            assert_eq!(decode(encode(e)), e);
        }
        assert_eq!(decode(0), 0, "a zeroed memory is all unknown");
    }

    #[test]
    fn neighbouring_cells_of_one_byte_keep_their_own_evidence() {
        let mut m = memory_at(Vec2::zeros());
        let (a, b) = (m.cell(10, 7).unwrap(), m.cell(11, 7).unwrap());
        m.add(a, 5);
        m.add(b, -6);
        assert_eq!((m.evidence(a), m.evidence(b)), (5, -6));
        m.add(a, 100);
        m.add(b, -100);
        assert_eq!((m.evidence(a), m.evidence(b)), (EVIDENCE_MAX, EVIDENCE_MIN));
    }

    #[test]
    fn cells_and_points_round_trip_and_outside_is_none() {
        let m = memory_at(Vec2::new(3.0, -2.0));
        let c = m.cell_at(Vec2::new(3.0, -2.0)).unwrap();
        assert_eq!(m.cell_at(m.centre(c)), Some(c));
        assert!((m.centre(c) - Vec2::new(3.0, -2.0)).norm() < m.cell_m());
        let side = MEMORY_SIDE as f32 * m.cell_m();
        assert!(m.cell_at(Vec2::new(3.0 + side, -2.0)).is_none());
        assert!(m.cell_at(Vec2::new(f32::NAN, 0.0)).is_none());
    }

    #[test]
    fn a_wall_seen_from_several_poses_is_occupied_and_the_room_before_it_free() {
        let cfg = Config::default();
        let mut world: Vec<Seg> = boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0));
        world.push(Seg(Vec2::new(2.0, -3.0), Vec2::new(2.0, 3.0)));
        let mut m = memory_at(Vec2::zeros());
        // Near enough for the echoes to count (NEAR_ECHO_M), from several poses.
        for y in [-0.6, -0.3, 0.0, 0.3, 0.6] {
            note_all(&mut m, &scan_of(&cfg, Pose::new(0.8, y, 0.0), &world));
        }
        assert_eq!(m.belief_at(Vec2::new(2.05, 0.0)), Some(Belief::Occupied));
        assert_eq!(m.belief_at(Vec2::new(1.3, 0.0)), Some(Belief::Free));
        assert_eq!(m.belief_at(Vec2::new(3.5, 0.0)), Some(Belief::Unknown), "behind the wall");
    }

    #[test]
    fn a_far_wall_adds_no_occupied_evidence_until_the_robot_comes_near() {
        let cfg = Config::default();
        let mut world: Vec<Seg> = boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0));
        world.push(Seg(Vec2::new(2.5, -3.0), Vec2::new(2.5, 3.0)));
        let mut m = memory_at(Vec2::zeros());
        for y in [-0.6, -0.3, 0.0, 0.3, 0.6] {
            note_all(&mut m, &scan_of(&cfg, Pose::new(0.0, y, 0.0), &world));
        }
        assert_eq!(m.belief_at(Vec2::new(2.55, 0.0)), Some(Belief::Unknown));
        assert_eq!(m.belief_at(Vec2::new(1.5, 0.0)), Some(Belief::Free), "its cones are free");
    }

    #[test]
    fn one_ghost_echo_does_not_wall_off_a_cell_seen_free_often() {
        let cfg = Config::default();
        let world = boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0));
        let mut m = memory_at(Vec2::zeros());
        let pose = Pose::new(0.0, 0.0, 0.0);
        let open = scan_of(&cfg, pose, &world);
        for _ in 0..4 {
            note_all(&mut m, &open);
        }
        let mut ghost = open.clone();
        ghost.update(0, Reading::Range(1.5), pose, 1);
        m.note_reading(&ghost, 0);
        assert_eq!(m.belief_at(Vec2::new(1.7, 0.0)), Some(Belief::Free));
    }

    #[test]
    fn a_door_that_closes_turns_occupied_after_a_few_readings_and_back() {
        let mut m = memory_at(Vec2::zeros());
        let c = m.cell_at(Vec2::new(1.0, 0.0)).unwrap();
        for _ in 0..10 {
            m.add(c, -FREE_STEP);
        }
        assert_eq!(m.belief(c), Belief::Free);
        // Each near echo from a new pose shares ARC_EVIDENCE among its arc's cells (two here).
        let share = (ARC_EVIDENCE / 2) as i8;
        let mut hits = 0;
        while m.belief(c) != Belief::Occupied {
            m.add(c, share);
            hits += 1;
        }
        assert!((4..=6).contains(&hits), "{hits} echoes to close a door");
        let mut frees = 0;
        while m.belief(c) != Belief::Free {
            m.add(c, -FREE_STEP);
            frees += 1;
        }
        assert!(frees <= 10, "{frees} cones to reopen it");
    }

    #[test]
    fn a_cone_without_echo_never_erases_a_wall() {
        let cfg = Config::default();
        let world = boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0));
        let mut m = memory_at(Vec2::zeros());
        let wall = m.cell_at(Vec2::new(1.5, 0.0)).unwrap();
        m.add(wall, EVIDENCE_MAX);
        let scan = scan_of(&cfg, Pose::new(0.0, 0.0, 0.0), &world);
        assert_eq!(scan.sample(0).unwrap().reading, Reading::NoEcho);
        for _ in 0..20 {
            m.note_reading(&scan, 0);
        }
        assert_eq!(m.belief(wall), Belief::Occupied);
    }

    #[test]
    fn anchor_covers_start_and_goal_when_they_fit() {
        let mut m = Occupancy::new();
        assert!(m.anchor(0.3, Vec2::new(1.0, 1.0), Vec2::new(32.0, 20.0)).unwrap());
        assert!(m.contains(Vec2::new(1.0, 1.0)));
        assert!(!m.anchor(0.3, Vec2::new(1.0, 1.0), Vec2::new(60.0, 1.0)).unwrap());
        assert!(m.contains(Vec2::new(1.0, 1.0)));
    }

    #[test]
    fn scrolling_keeps_the_world_where_it_was_and_forgets_the_far_side() {
        let mut m = memory_at(Vec2::zeros());
        let side = MEMORY_SIDE as f32 * m.cell_m();
        let near = Vec2::new(side * 0.3, 0.0);
        let far = Vec2::new(-side * 0.45, 0.0);
        m.add(m.cell_at(near).unwrap(), 5);
        m.add(m.cell_at(far).unwrap(), 5);
        assert!(m.follow(Vec2::zeros(), Vec2::new(side * 2.0, 0.0)).is_none());
        let goal = Vec2::new(side * 2.0, 0.0);
        let s = m.follow(Vec2::new(side * 0.45, 0.0), goal).unwrap();
        assert!(s.cols > 0 && s.rows == 0);
        assert_eq!(s.forgotten, 1);
        assert_eq!(m.forgotten(), 1);
        assert_eq!(m.evidence(m.cell_at(near).unwrap()), 5, "kept where it was in the world");
        assert!(m.cell_at(far).is_none_or(|c| m.evidence(c) == 0));
        assert!(m.contains(Vec2::new(side * 0.45, 0.0)));
    }

    #[test]
    fn seeding_fills_only_unknown_local_cells() {
        let mut m = memory_at(Vec2::zeros());
        let free = m.cell_at(Vec2::new(1.0, 1.0)).unwrap();
        let wall = m.cell_at(Vec2::new(-1.0, 1.0)).unwrap();
        m.add(free, -5);
        m.add(wall, 5);
        let mut grid = LocalGrid::<64, 64>::new(0.1).unwrap();
        grid.recentre(crate::sensing::lattice_centre(Vec2::zeros(), 0.1));
        let kept = grid.cell_at(Vec2::new(-1.0, 1.0)).unwrap();
        grid.set_kind(kept, CellKind::Free);
        let n = m.seed(&mut grid);
        assert_eq!(n, 17, "3 × 3 cells each, less the one drawn already");
        assert_eq!(grid.kind(grid.cell_at(Vec2::new(1.0, 1.0)).unwrap()), CellKind::Free);
        assert_eq!(grid.kind(grid.cell_at(Vec2::new(-1.05, 1.05)).unwrap()), CellKind::Obstacle);
        assert_eq!(grid.kind(kept), CellKind::Free);
    }

    #[test]
    fn the_body_disk_is_free() {
        let mut m = memory_at(Vec2::zeros());
        m.note_body(Vec2::new(0.1, 0.1), 0.2);
        assert_eq!(m.belief_at(Vec2::new(0.1, 0.1)), Some(Belief::Free));
        let (_, free, occupied) = m.census();
        assert!(free >= 1 && occupied == 0);
    }
}
