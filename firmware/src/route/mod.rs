//! The route field: how far the goal is from each cell of the occupancy memory, over what the
//! robot knows — the guidance that makes the local planner complete.
//!
//! Where it sits in DESIGN.md's flow: over the occupancy memory ([`crate::occupancy`]), before
//! the local problem. Step 3 places q_p at the point of ∂Ω_s where the route is shortest
//! ([`crate::planner`]) instead of on the straight line of sight; the local Eq. 3 solve and its
//! streamline still shape the path between q_s and q_p.
//!
//! # The field
//!
//! A wavefront (Dijkstra's algorithm) from the goal over the memory's cells, 8-connected,
//! without cutting corners, costing [`ORTH_COST`] per straight step and [`DIAG_COST`] per
//! diagonal one (2 : 3 ≈ 1 : √2; a unit is half a cell). What counts as passable is the
//! [`Passage`]:
//!
//! - [`Passage::Believed`] (first attempts): every cell not believed occupied — unknown space
//!   is passable, as D* Lite and frontier exploration assume; walls seen from afar block.
//! - [`Passage::Optimistic`] (when nothing believed leads on): only walls confirmed by near
//!   echoes block, so a door hidden in the smear of far arcs is tried. Following the field
//!   either reaches the goal or turns unknown and unconfirmed cells into known ones, of which
//!   there are finitely many; when no cell the robot can reach has a route even so, no way
//!   exists through anything the robot has not seen blocked from close by, and the goal is
//!   unreachable.
//! - [`Passage::KnownFree`] (improved attempts): only cells believed free — a route the robot
//!   has seen.
//!
//! Cells the planner has found impassable for the robot's body although the memory does not
//! hold them occupied (a gap narrower than the robot) can be [closed](RouteField::close).
//! Known obstacles are not inflated here: the local grid inflates by δ + margin at its finer
//! resolution, so the route stays optimistic about gaps that only the local view can judge.
//!
//! A goal outside the memory is reached through its edge: every edge cell starts the wave at
//! its straight-line distance to the goal (the world beyond is unknown, so optimistically
//! free).
//!
//! # Bounded work, small memory
//!
//! The wave runs a few cells at a time ([`RouteField::step`] takes a work budget), so it fits
//! a control cycle. It keeps a 4-bit state per cell: unreached, or open or settled with its
//! key modulo 7 — the keys of open cells always lie within one step's cost above the wave, and
//! neighbouring settled cells within one step of each other, so seven classes tell them apart
//! and the route can be walked back from any settled cell to the goal
//! ([`RouteField::walk_from`]). The absolute route length is kept only for a
//! [`ROUTE_WINDOW`]² window of cells around where the next plan will be made: enough to
//! choose q_p, and 6 KB less than a 16-bit field. The wave stops once it has passed the window
//! by [`STOP_SPAN_UNITS`] (or, asked for a whole path, once it has settled its start).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; [`RouteField::step`] does at most its budget of work,
//! every other loop is bounded by [`MEMORY_SIDE`], [`ROUTE_WINDOW`] or [`MAX_CLOSED`].

use crate::geometry::Vec2;
use crate::grid::{Cell, LocalGrid};
use crate::occupancy::{
    Belief, CONFIRMED_EVIDENCE, MEMORY_SIDE, MemCell, Occupancy, ROW_BYTES, belief_of,
};

mod learned;
mod seeds;
pub use learned::{
    CHAMFERS_M, Ends, MAX_ROUNDED, MIN_CHAMFER_M, ROUND_PASSES, TAPER, known_free_line,
    known_free_tapered, pull_string, round_corners,
};
use seeds::EdgeSeeds;

/// Cost of a step to an edge neighbour, units (a unit is half a cell).
pub const ORTH_COST: u32 = 2;

/// Cost of a diagonal step, units (2 : 3 ≈ 1 : √2, 6 % long).
pub const DIAG_COST: u32 = 3;

/// Keys are stored modulo this: neighbouring settled cells differ by at most [`DIAG_COST`] and
/// open cells lie within [`DIAG_COST`] above the wave, so 7 > 2 · 3 tells them apart.
const MODULUS: u32 = 7;

/// Cells per side of the window whose route lengths are kept.
pub const ROUTE_WINDOW: usize = 28;

/// How far past the cells at the window's centre (where the plan is made) the wave goes
/// before it stops, units: further than any way round inside the window.
pub const STOP_SPAN_UNITS: u32 = 4 * ROUTE_WINDOW as u32 * ORTH_COST;

/// Cells (Chebyshev) around a [`Passage::KnownFree`] wave's goal and start within which a
/// route needs no ring of free cells.
pub const END_SLACK_CELLS: usize = 2;

/// Work a [`Passage::KnownFree`] wave counts per settled cell beyond the usual one: its
/// passability tests read a cell's eight neighbours too.
const KNOWN_FREE_SETTLE_WORK: u32 = 2;

/// Most cells that can be [closed](RouteField::close).
pub const MAX_CLOSED: usize = 16;

/// A window cell without a route.
const NO_ROUTE: u16 = u16::MAX;

/// Cell states (a nibble each): unreached, open with its key modulo 7 (1..=7), settled with
/// its key modulo 7 (8..=14).
const UNREACHED: u8 = 0;
const OPEN: u8 = 1;
const SETTLED: u8 = 8;

/// The eight neighbours: (column step, row step, cost).
const NEIGHBOURS: [(i32, i32, u32); 8] = [
    (1, 0, ORTH_COST),
    (-1, 0, ORTH_COST),
    (0, 1, ORTH_COST),
    (0, -1, ORTH_COST),
    (1, 1, DIAG_COST),
    (-1, 1, DIAG_COST),
    (1, -1, DIAG_COST),
    (-1, -1, DIAG_COST),
];

/// For each diagonal of [`NEIGHBOURS`] (from index 4 on), the indices of the two edge
/// neighbours it passes between.
const CORNER_SIDES: [(usize, usize); 4] = [(0, 2), (1, 2), (0, 3), (1, 3)];

/// Which memory cells a route may cross.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Passage {
    /// Every cell not believed occupied (unknown space too): what the robot believes.
    Believed,
    /// Every cell not confirmed occupied by near echoes ([`CONFIRMED_EVIDENCE`]): walls seen
    /// only from afar, where a door may hide in the smear of the arcs, may be tried — the
    /// fallback when nothing believed leads on.
    Optimistic,
    /// Only cells believed free.
    KnownFree,
}

/// Where a wave stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RouteStatus {
    /// Never begun (or forgotten).
    Idle,
    /// Still spreading.
    Running,
    /// Finished: the window's route lengths are final.
    Done,
}

/// The route field's lengths by cell of a local grid: each grid column's and row's window
/// index worked out once, so a cell's length is two table reads and no float arithmetic —
/// [`RouteField::length_units`] of the cell's centre, exactly.
#[derive(Clone, Debug)]
pub struct GridRoute<'a, const W: usize, const H: usize> {
    route: &'a RouteField,
    cols: [Option<u8>; W],
    rows: [Option<u8>; H],
}

impl<const W: usize, const H: usize> GridRoute<'_, W, H> {
    /// Route length from the memory cell holding `c`'s centre to the goal, units, if it lies
    /// in the window and a route exists.
    pub fn length_units(&self, c: Cell) -> Option<u32> {
        let wc = (*self.cols.get(c.col())?)?;
        let wr = (*self.rows.get(c.row())?)?;
        let v = *self.route.window.get(usize::from(wr))?.get(usize::from(wc))?;
        (v != NO_ROUTE).then_some(u32::from(v))
    }
}

/// The route field (see the module docs).
///
/// ```
/// use firmware::occupancy::Occupancy;
/// use firmware::route::{Passage, RouteField, RouteStatus};
/// use firmware::Vec2;
///
/// let mut mem = Occupancy::new();
/// mem.reset(0.3, Vec2::new(5.0, 5.0))?;
/// let mut route = RouteField::new();
/// route.begin(&mem, Vec2::new(9.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
/// while route.step(&mem, 10_000) == RouteStatus::Running {}
/// // Open, unknown space: the route is the straight line, 4 m (to within a cell).
/// let d = route.length_m(Vec2::new(5.0, 5.0)).unwrap();
/// assert!((d - 4.0).abs() < 0.31);
/// // Outside the window nothing is kept:
/// assert_eq!(route.length_m(Vec2::new(25.0, 5.0)), None);
/// # Ok::<(), firmware::grid::GridError>(())
/// ```
#[derive(Clone, Debug)]
pub struct RouteField {
    state: [[u8; ROW_BYTES]; MEMORY_SIDE],
    /// Open cells per row (any key class).
    open_in_row: [u8; MEMORY_SIDE],
    /// Per row, bit k set if the row may hold an open cell of key class k (cleared once a
    /// key of that class has settled the row).
    classes_in_row: [u8; MEMORY_SIDE],
    window: [[u16; ROUTE_WINDOW]; ROUTE_WINDOW],
    /// World-lattice index of window cell (0, 0).
    window_origin: (i32, i32),
    /// The memory's origin when the wave began (a scroll makes the wave stale).
    memory_origin: (i32, i32),
    /// The memory's change count when the wave began.
    memory_changes: u32,
    cell_m: f32,
    goal: Vec2,
    goal_inside: bool,
    passage: Passage,
    /// Bit n set if a cell whose evidence nibble is n may be crossed under the passage (all
    /// a [`Passage::KnownFree`] route needs of the cell itself; its ring is tested apart).
    evidence_passes: u16,
    key: u32,
    open: u32,
    next_seed: u32,
    /// The edge cells still to seed, in key order.
    seeds: EdgeSeeds,
    /// The goal's cell, if it lies in the memory.
    goal_cell: Option<MemCell>,
    /// With the goal inside: the first edge cell the wave settled (centre, key), where a route
    /// may leave the memory and come back in elsewhere through the unknown world beyond.
    exit: Option<(Vec2, u32)>,
    stop_at: u32,
    /// Stop as soon as the window's centre is settled (a whole path is wanted from there).
    to_centre: bool,
    status: RouteStatus,
    work: u32,
    closed: heapless::Vec<(i32, i32), MAX_CLOSED>,
}

impl Default for RouteField {
    fn default() -> Self {
        Self::new()
    }
}

impl RouteField {
    /// A field that has never begun; a `const fn` (all-zero bytes but for the window).
    pub const fn new() -> Self {
        Self {
            state: [[0; ROW_BYTES]; MEMORY_SIDE],
            open_in_row: [0; MEMORY_SIDE],
            classes_in_row: [0; MEMORY_SIDE],
            window: [[NO_ROUTE; ROUTE_WINDOW]; ROUTE_WINDOW],
            window_origin: (0, 0),
            memory_origin: (0, 0),
            memory_changes: 0,
            cell_m: crate::occupancy::DEFAULT_MEMORY_CELL_M,
            goal: Vec2::new(0.0, 0.0),
            goal_inside: false,
            passage: Passage::Believed,
            evidence_passes: 0,
            key: 0,
            open: 0,
            next_seed: u32::MAX,
            seeds: EdgeSeeds::none(),
            goal_cell: None,
            exit: None,
            stop_at: u32::MAX,
            to_centre: false,
            status: RouteStatus::Idle,
            work: 0,
            closed: heapless::Vec::new(),
        }
    }

    /// Forgets the wave and every closed cell.
    pub fn clear(&mut self) {
        self.status = RouteStatus::Idle;
        self.closed.clear();
    }

    /// Starts a new wave toward `goal` over `mem` with `passage`, keeping route lengths for the
    /// window centred on `centre` (where the next plan will be made).
    pub fn begin(&mut self, mem: &Occupancy, goal: Vec2, centre: Vec2, passage: Passage) {
        self.state = [[UNREACHED; ROW_BYTES]; MEMORY_SIDE];
        self.open_in_row = [0; MEMORY_SIDE];
        self.classes_in_row = [0; MEMORY_SIDE];
        self.window = [[NO_ROUTE; ROUTE_WINDOW]; ROUTE_WINDOW];
        self.cell_m = mem.cell_m();
        self.memory_origin = mem.origin_index();
        self.memory_changes = mem.changes();
        let half = (ROUTE_WINDOW / 2) as i32;
        let (o, cell) = (mem.origin_index(), mem.cell_at(centre));
        self.window_origin = match cell {
            Some(c) => (o.0 + c.col() as i32 - half, o.1 + c.row() as i32 - half),
            None => (i32::MIN / 2, i32::MIN / 2),
        };
        self.goal = goal;
        self.passage = passage;
        self.evidence_passes = evidence_passes(passage);
        self.open = 0;
        self.stop_at = u32::MAX;
        self.to_centre = false;
        self.exit = None;
        self.work = 0;
        self.status = RouteStatus::Running;
        self.goal_cell = mem.cell_at(goal);
        match self.goal_cell {
            Some(g) => {
                self.goal_inside = true;
                self.key = 0;
                self.seeds = EdgeSeeds::none();
                self.next_seed = u32::MAX;
                self.open_cell(g, 0);
            }
            None => {
                self.goal_inside = false;
                self.seeds = EdgeSeeds::new(mem, goal, 0, self.unit_m());
                self.next_seed = self.seeds.next_key(mem);
                self.key = self.next_seed;
            }
        }
    }

    /// [`begin`](Self::begin), for a whole path from `start`: the wave runs until it settles
    /// the start's cell (or cannot), then [`walk_from`](Self::walk_from) walks it back.
    pub fn begin_path(&mut self, mem: &Occupancy, goal: Vec2, start: Vec2, passage: Passage) {
        self.begin(mem, goal, start, passage);
        self.to_centre = true;
    }

    /// Walks the route back from the memory cell holding `p` toward the goal (or, with the
    /// goal outside, to the edge cell where it leaves the memory): the centres of the cells on
    /// the way, `p`'s own first, at most `max_steps` of them. Empty if `p`'s cell is not
    /// settled.
    pub fn walk_from<'a>(&'a self, mem: &'a Occupancy, p: Vec2, max_steps: usize) -> Walk<'a> {
        let cell = mem.cell_at(p).filter(|&c| self.settled_class(c).is_some());
        Walk { field: self, mem, cell, left: max_steps }
    }

    /// The settled neighbour of `c` one step nearer the goal (its key is `c`'s less the step's
    /// cost), if any.
    fn predecessor(&self, mem: &Occupancy, c: MemCell) -> Option<MemCell> {
        let class = self.settled_class(c)?;
        let (col, row) = (c.col() as i32, c.row() as i32);
        NEIGHBOURS.iter().find_map(|&(dc, dr, cost)| {
            let n = self.at(mem, col + dc, row + dr)?;
            let want = (class + MODULUS - cost % MODULUS) % MODULUS;
            if self.settled_class(n) != Some(want) {
                return None;
            }
            let corner_ok = dc == 0
                || dr == 0
                || self.passage == Passage::KnownFree
                || (self.at(mem, col + dc, row).is_some_and(|a| self.passable(mem, a))
                    && self.at(mem, col, row + dr).is_some_and(|b| self.passable(mem, b)));
            corner_ok.then_some(n)
        })
    }

    /// The key class of `c` if it is settled.
    fn settled_class(&self, c: MemCell) -> Option<u32> {
        let s = self.state_of(c);
        (s >= SETTLED && s < SETTLED + MODULUS as u8).then(|| u32::from(s - SETTLED))
    }

    /// Spreads the wave by at most `budget` units of work (a cell settled or a row searched
    /// each); returns where it stands.
    pub fn step(&mut self, mem: &Occupancy, budget: u32) -> RouteStatus {
        if self.status != RouteStatus::Running {
            return self.status;
        }
        if mem.origin_index() != self.memory_origin {
            // The memory scrolled under the wave: its cells mean other places now.
            self.status = RouteStatus::Idle;
            return self.status;
        }
        let mut spent = 0u32;
        while spent < budget {
            if self.key == self.next_seed {
                spent = spent.saturating_add(self.seed_edges(mem));
            }
            if self.open == 0 {
                if self.next_seed == u32::MAX {
                    self.status = RouteStatus::Done;
                    break;
                }
                self.key = self.next_seed;
                continue;
            }
            if self.key > self.stop_at {
                self.status = RouteStatus::Done;
                break;
            }
            spent = spent.saturating_add(self.settle_key(mem));
            self.key = self.key.saturating_add(1);
        }
        self.work = self.work.saturating_add(spent);
        self.status
    }

    /// Settles every open cell whose key is the current one; returns the work done (one unit
    /// per row searched and per cell settled).
    ///
    /// Only rows that may hold a cell of the key's class are read ([`classes_in_row`]), and
    /// of those only the words that do; the work counts every row with an open cell all the
    /// same, as the budget was measured.
    ///
    /// [`classes_in_row`]: Self::classes_in_row
    fn settle_key(&mut self, mem: &Occupancy) -> u32 {
        let class = (self.key % MODULUS) as u8;
        let bit = 1u8 << class;
        let wanted = u32::from(OPEN + class) * 0x1111_1111;
        let mut work = 1;
        for row in 0..MEMORY_SIDE {
            if self.open_in_row.get(row).copied().unwrap_or(0) == 0 {
                continue;
            }
            work += 1;
            let Some(classes) = self.classes_in_row.get_mut(row) else { continue };
            if *classes & bit == 0 {
                continue;
            }
            // Settling opens no cell of this class (its neighbours' keys are 2 or 3 higher),
            // so after this row holds none.
            *classes &= !bit;
            for word in 0..ROW_BYTES / 4 {
                let mut hits = zero_nibbles(self.word(row, word) ^ wanted);
                // Bounded by the word's eight nibbles.
                while hits != 0 {
                    let col = 8 * word + (hits.trailing_zeros() / 4) as usize;
                    hits &= hits - 1;
                    let Some(c) = mem.cell(col, row) else { continue };
                    self.settle(mem, c, class);
                    work += 1;
                    if self.passage == Passage::KnownFree {
                        work += KNOWN_FREE_SETTLE_WORK;
                    }
                }
            }
        }
        work
    }

    /// Word `word` of row `row`'s states (eight nibbles, the lowest the westmost cell).
    fn word(&self, row: usize, word: usize) -> u32 {
        let bytes = self.state.get(row).and_then(|r| r.get(4 * word..4 * word + 4));
        bytes.and_then(|b| <[u8; 4]>::try_from(b).ok()).map_or(0, u32::from_le_bytes)
    }

    /// Settles open cell `c` at the current key (of key class `class`) and relaxes its
    /// neighbours.
    fn settle(&mut self, mem: &Occupancy, c: MemCell, class: u8) {
        let key = self.key;
        self.set_state(c, SETTLED + class);
        self.open = self.open.saturating_sub(1);
        if let Some(n) = self.open_in_row.get_mut(c.row()) {
            *n = n.saturating_sub(1);
        }
        let last = MEMORY_SIDE - 1;
        let on_edge = c.col() == 0 || c.row() == 0 || c.col() == last || c.row() == last;
        if on_edge && self.goal_inside && self.exit.is_none() {
            // Beyond the edge lies unknown world: the route may come back in anywhere.
            self.exit = Some((mem.centre(c), key));
            self.seeds = EdgeSeeds::new(mem, mem.centre(c), key, self.unit_m());
            // Cells as near as the exit itself are the wave's already.
            while self.seeds.take_at_most(mem, key).is_some() {}
            self.next_seed = self.seeds.next_key(mem);
        }
        if let Some(slot) = self.window_slot(mem, c) {
            *slot = key.min(u32::from(NO_ROUTE - 1)) as u16;
            // Once the wave has come where the plan is made, everything the robot can reach
            // from there lies within the span.
            let half = (ROUTE_WINDOW / 2) as i32;
            let o = mem.origin_index();
            let (dx, dy) = (
                o.0 + c.col() as i32 - self.window_origin.0 - half,
                o.1 + c.row() as i32 - self.window_origin.1 - half,
            );
            if self.to_centre && dx == 0 && dy == 0 {
                self.stop_at = key;
            } else if self.stop_at == u32::MAX && !self.to_centre && dx.abs() <= 1 && dy.abs() <= 1
            {
                self.stop_at = key.saturating_add(STOP_SPAN_UNITS);
            }
        }
        let (col, row) = (c.col() as i32, c.row() as i32);
        // Each neighbour's state and passability once: the edge ones also decide the
        // diagonals. A settled diagonal takes no offer, so its passability is not wanted;
        // offers change only the state of the cell they are made to.
        let mut open = [None; 8];
        for (i, (slot, &(dc, dr, _))) in open.iter_mut().zip(NEIGHBOURS.iter()).enumerate() {
            let Some(n) = self.at(mem, col + dc, row + dr) else { continue };
            let s = self.state_of(n);
            if (i < 4 || s < SETTLED) && self.passable(mem, n) {
                *slot = Some((n, s));
            }
        }
        let cuts_corners = self.passage == Passage::KnownFree;
        for (i, (n, &(_, _, cost))) in open.iter().zip(NEIGHBOURS.iter()).enumerate() {
            let Some((n, s)) = *n else { continue };
            if s >= SETTLED {
                continue;
            }
            if let Some(&(a, b)) = i.checked_sub(4).and_then(|d| CORNER_SIDES.get(d)) {
                // No cutting corners: both edge neighbours on the way must be open too. (A
                // route through cells seen free may: the robot drove there.)
                let sides_open = open.get(a).is_some_and(Option::is_some)
                    && open.get(b).is_some_and(Option::is_some);
                if !(cuts_corners || sides_open) {
                    continue;
                }
            }
            self.offer(n, s, key.saturating_add(cost), class);
        }
    }

    /// Offers `c`, in state `s`, the tentative key `t`: opens it, or lowers its key (`class`
    /// is the current key's class).
    fn offer(&mut self, c: MemCell, s: u8, t: u32, class: u8) {
        match s {
            UNREACHED => self.open_cell(c, t),
            s if s >= SETTLED => {}
            _ => {
                let ahead = (s - OPEN + MODULUS as u8 - class) % MODULUS as u8;
                let now = self.key + u32::from(ahead);
                if t < now {
                    if let Some(n) = self.open_in_row.get_mut(c.row()) {
                        *n = n.saturating_sub(1);
                    }
                    self.open = self.open.saturating_sub(1);
                    self.open_cell(c, t);
                }
            }
        }
    }

    fn open_cell(&mut self, c: MemCell, key: u32) {
        let class = (key % MODULUS) as u8;
        self.set_state(c, OPEN + class);
        self.open = self.open.saturating_add(1);
        if let Some(n) = self.open_in_row.get_mut(c.row()) {
            *n = n.saturating_add(1);
        }
        if let Some(classes) = self.classes_in_row.get_mut(c.row()) {
            *classes |= 1 << class;
        }
    }

    /// Opens the passable, unreached edge cells whose seed key is the current one, and finds
    /// the next seed key; returns the work done (a cell looked at each).
    fn seed_edges(&mut self, mem: &Occupancy) -> u32 {
        let key = self.key;
        let mut work = 1u32;
        while let Some((c, _)) = self.seeds.take_at_most(mem, key) {
            work = work.saturating_add(1);
            let s = self.state_of(c);
            if s < SETTLED && self.passable(mem, c) {
                self.offer(c, s, key, (key % MODULUS) as u8);
            }
        }
        self.next_seed = self.seeds.next_key(mem);
        work
    }

    /// Whether a route may cross `c`.
    #[inline]
    fn passable(&self, mem: &Occupancy, c: MemCell) -> bool {
        if !self.closed.is_empty() {
            let (o, (col, row)) = (mem.origin_index(), (c.col() as i32, c.row() as i32));
            if self.closed.contains(&(o.0 + col, o.1 + row)) {
                return false;
            }
        }
        if self.goal_cell == Some(c) {
            return true;
        }
        if self.evidence_passes & (1 << mem.evidence_nibble(c)) == 0 {
            return false;
        }
        self.passage != Passage::KnownFree || self.near_ends(mem, c) || free_ring(mem, c)
    }

    /// Whether `c` lies within [`END_SLACK_CELLS`] of the wave's goal or of the cell its
    /// whole path is wanted from (the window's centre), where a [`Passage::KnownFree`] route
    /// may pass without a ring of free cells: start and goal may stand by a wall.
    fn near_ends(&self, mem: &Occupancy, c: MemCell) -> bool {
        let near = |a: MemCell| {
            c.col().abs_diff(a.col()) <= END_SLACK_CELLS
                && c.row().abs_diff(a.row()) <= END_SLACK_CELLS
        };
        let half = (ROUTE_WINDOW / 2) as i32;
        let centre = mem.cell_of_index(self.window_origin.0 + half, self.window_origin.1 + half);
        let goal = if self.goal_inside { mem.cell_at(self.goal) } else { None };
        centre.is_some_and(near) || goal.is_some_and(near)
    }

    fn at(&self, mem: &Occupancy, col: i32, row: i32) -> Option<MemCell> {
        mem.cell(usize::try_from(col).ok()?, usize::try_from(row).ok()?)
    }

    fn state_of(&self, c: MemCell) -> u8 {
        let byte = self.state.get(c.row()).and_then(|r| r.get(c.col() / 2)).copied().unwrap_or(0);
        if c.col() % 2 == 0 { byte & 0x0f } else { byte >> 4 }
    }

    fn set_state(&mut self, c: MemCell, s: u8) {
        if let Some(byte) = self.state.get_mut(c.row()).and_then(|r| r.get_mut(c.col() / 2)) {
            *byte = if c.col() % 2 == 0 { (*byte & 0xf0) | s } else { (*byte & 0x0f) | (s << 4) };
        }
    }

    /// The window slot of memory cell `c`, if it lies in the window.
    fn window_slot(&mut self, mem: &Occupancy, c: MemCell) -> Option<&mut u16> {
        let o = mem.origin_index();
        let wc = o.0 + c.col() as i32 - self.window_origin.0;
        let wr = o.1 + c.row() as i32 - self.window_origin.1;
        let (wc, wr) = (usize::try_from(wc).ok()?, usize::try_from(wr).ok()?);
        self.window.get_mut(wr)?.get_mut(wc)
    }

    /// Length of one unit, metres.
    pub fn unit_m(&self) -> f32 {
        self.cell_m / ORTH_COST as f32
    }

    /// Where the wave stands.
    pub fn status(&self) -> RouteStatus {
        self.status
    }

    /// Whether the wave is done and still describes `mem` as it is now.
    pub fn is_current(&self, mem: &Occupancy) -> bool {
        self.status == RouteStatus::Done
            && mem.origin_index() == self.memory_origin
            && mem.changes() == self.memory_changes
    }

    /// Whether the window's centre is within one cell of `p` (its route lengths are around
    /// there).
    pub fn centred_near(&self, p: Vec2) -> bool {
        let half = (ROUTE_WINDOW / 2) as f32 + 0.5;
        let centre = self.window_origin_m() + Vec2::new(half, half) * self.cell_m;
        (p.x - centre.x).abs() <= 1.5 * self.cell_m && (p.y - centre.y).abs() <= 1.5 * self.cell_m
    }

    /// Whether the wave began on `mem` as it is now (no change since), done or not.
    pub fn began_on(&self, mem: &Occupancy) -> bool {
        self.status != RouteStatus::Idle
            && mem.origin_index() == self.memory_origin
            && mem.changes() == self.memory_changes
    }

    /// What the wave lets through.
    pub fn passage(&self) -> Passage {
        self.passage
    }

    /// The goal of the wave.
    pub fn goal(&self) -> Vec2 {
        self.goal
    }

    /// Whether the goal lay inside the memory when the wave began.
    pub fn goal_inside(&self) -> bool {
        self.goal_inside
    }

    /// Work spent on this wave so far.
    pub fn work(&self) -> u32 {
        self.work
    }

    /// Route length from the memory cell holding `p` to the goal, units, if `p` lies in the
    /// window and a route exists.
    pub fn length_units(&self, p: Vec2) -> Option<u32> {
        let cell = self.cell_m;
        let to = |x: f32| {
            let v = crate::geometry::floor(x / cell);
            (v.is_finite() && v.abs() < 1e8).then_some(v as i32)
        };
        let (x, y) = (to(p.x)?, to(p.y)?);
        let wc = usize::try_from(x - self.window_origin.0).ok()?;
        let wr = usize::try_from(y - self.window_origin.1).ok()?;
        let v = *self.window.get(wr)?.get(wc)?;
        (v != NO_ROUTE).then_some(u32::from(v))
    }

    /// The window's route lengths looked up by cell of `grid` ([`GridRoute`]).
    pub fn on_grid<const W: usize, const H: usize>(
        &self,
        grid: &LocalGrid<W, H>,
    ) -> GridRoute<'_, W, H> {
        let cell = self.cell_m;
        // The window index of a centre's coordinate, as `length_units` works it out.
        let index = |x: f32, origin: i32| {
            let v = crate::geometry::floor(x / cell);
            let v = (v.is_finite() && v.abs() < 1e8).then_some(v as i32);
            v.and_then(|v| u8::try_from(v - origin).ok()).filter(|&i| usize::from(i) < ROUTE_WINDOW)
        };
        let centre = |col: usize, row: usize| grid.cell(col, row).map(|c| grid.centre(c));
        let mut cols = [None; W];
        for (col, slot) in cols.iter_mut().enumerate() {
            *slot = centre(col, 0).and_then(|p| index(p.x, self.window_origin.0));
        }
        let mut rows = [None; H];
        for (row, slot) in rows.iter_mut().enumerate() {
            *slot = centre(0, row).and_then(|p| index(p.y, self.window_origin.1));
        }
        GridRoute { route: self, cols, rows }
    }

    /// Route length from the memory cell holding `p` to the goal, metres (see
    /// [`length_units`](Self::length_units)).
    pub fn length_m(&self, p: Vec2) -> Option<f32> {
        self.length_units(p).map(|u| u as f32 * self.unit_m())
    }

    /// Lower-left corner of the window of kept route lengths, world metres (its side is
    /// [`ROUTE_WINDOW`] cells of [`cell_m`](Self::cell_m)).
    pub fn window_origin_m(&self) -> Vec2 {
        Vec2::new(self.window_origin.0 as f32, self.window_origin.1 as f32) * self.cell_m
    }

    /// Size of a memory cell, metres.
    pub fn cell_m(&self) -> f32 {
        self.cell_m
    }

    /// The route's next cell down from the memory cell holding `p`: the window neighbour with
    /// the shortest route (its centre and length, units), if any neighbour has one.
    pub fn downhill(&self, p: Vec2) -> Option<(Vec2, u32)> {
        let cell = self.cell_m;
        let to = |x: f32| {
            let v = crate::geometry::floor(x / cell);
            (v.is_finite() && v.abs() < 1e8).then_some(v as i32)
        };
        let (x, y) = (to(p.x)?, to(p.y)?);
        let mut best: Option<(u16, i32, i32)> = None;
        for (dc, dr, _) in NEIGHBOURS {
            let (nx, ny) = (x + dc, y + dr);
            let wc = usize::try_from(nx - self.window_origin.0).ok();
            let wr = usize::try_from(ny - self.window_origin.1).ok();
            let v = wr.zip(wc).and_then(|(r, c)| self.window.get(r)?.get(c).copied());
            let Some(v) = v.filter(|&v| v != NO_ROUTE) else { continue };
            if best.is_none_or(|(b, _, _)| v < b) {
                best = Some((v, nx, ny));
            }
        }
        best.map(|(v, nx, ny)| (Vec2::new(nx as f32 + 0.5, ny as f32 + 0.5) * cell, u32::from(v)))
    }

    /// Whether any window cell has a route.
    pub fn window_has_route(&self) -> bool {
        self.window.iter().flatten().any(|&v| v != NO_ROUTE)
    }

    /// Closes the memory cell holding `p` to routes (the robot cannot pass there although the
    /// memory does not hold it occupied); false if it is already closed, outside the memory or
    /// the list is full. Closed cells last until [`clear`](Self::clear).
    pub fn close(&mut self, mem: &Occupancy, p: Vec2) -> bool {
        let Some(c) = mem.cell_at(p) else { return false };
        let o = mem.origin_index();
        let key = (o.0 + c.col() as i32, o.1 + c.row() as i32);
        if self.closed.contains(&key) {
            return false;
        }
        // The wave no longer describes what may be crossed.
        self.status = RouteStatus::Idle;
        self.closed.push(key).is_ok()
    }

    /// Cells closed so far.
    pub fn closed(&self) -> usize {
        self.closed.len()
    }
}

/// The cells of a route walked back toward the goal ([`RouteField::walk_from`]).
#[derive(Clone, Debug)]
pub struct Walk<'a> {
    field: &'a RouteField,
    mem: &'a Occupancy,
    cell: Option<MemCell>,
    left: usize,
}

impl Iterator for Walk<'_> {
    type Item = Vec2;

    fn next(&mut self) -> Option<Vec2> {
        let c = self.cell?;
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        self.cell = self.field.predecessor(self.mem, c);
        Some(self.mem.centre(c))
    }
}

/// Which evidence nibbles `passage` lets a route cross ([`RouteField::passable`]), as a
/// bit set: bit n for the evidence whose nibble is n.
fn evidence_passes(passage: Passage) -> u16 {
    (0..16u8)
        .filter(|&n| {
            let e = crate::occupancy::decode(n);
            match passage {
                Passage::Believed => belief_of(e) != Belief::Occupied,
                Passage::Optimistic => e < CONFIRMED_EVIDENCE,
                Passage::KnownFree => belief_of(e) == Belief::Free,
            }
        })
        .fold(0, |set, n| set | 1 << n)
}

/// The high bit of each nibble of `x` that is zero, and no other bit (exact: a nibble's low
/// three bits plus 7 cannot carry into the next nibble).
fn zero_nibbles(x: u32) -> u32 {
    !(((x & 0x7777_7777).wrapping_add(0x7777_7777)) | x | 0x7777_7777)
}

/// Whether the eight neighbours of `c` are all believed free (a robot centre in `c` has at
/// least a cell of room on every side; a cell on the memory's edge has not).
fn free_ring(mem: &Occupancy, c: MemCell) -> bool {
    let (col, row) = (c.col(), c.row());
    NEIGHBOURS.iter().all(|&(dc, dr, _)| {
        let n = col
            .checked_add_signed(dc as isize)
            .zip(row.checked_add_signed(dr as isize))
            .and_then(|(x, y)| mem.cell(x, y));
        n.is_some_and(|n| mem.belief(n) == Belief::Free)
    })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::geometry::distance;
    use crate::occupancy::EVIDENCE_MAX;

    pub(super) fn memory() -> Occupancy {
        let mut m = Occupancy::new();
        m.reset(0.3, Vec2::new(5.0, 5.0)).unwrap();
        m
    }

    fn solve(route: &mut RouteField, mem: &Occupancy, goal: Vec2, at: Vec2, passage: Passage) {
        route.begin(mem, goal, at, passage);
        for _ in 0..100_000 {
            if route.step(mem, 1_000) != RouteStatus::Running {
                break;
            }
        }
        assert_eq!(route.status(), RouteStatus::Done);
    }

    pub(super) fn wall(mem: &mut Occupancy, from: Vec2, to: Vec2) {
        let n = (distance(from, to) / 0.1) as usize + 1;
        for i in 0..=n {
            let p = from + (to - from) * (i as f32 / n as f32);
            if let Some(c) = mem.cell_at(p) {
                mem.add(c, EVIDENCE_MAX);
            }
        }
    }

    #[test]
    fn lengths_on_a_grid_are_the_lengths_at_its_cell_centres() {
        // A wall, so that lengths differ and some window cells have none; grids off the
        // memory's lattice and partly outside the window.
        let mut mem = memory();
        wall(&mut mem, Vec2::new(6.0, 2.0), Vec2::new(6.0, 8.0));
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(8.0, 5.0), Vec2::new(5.0, 5.0), Passage::Believed);
        for centre in [Vec2::new(5.0, 5.0), Vec2::new(4.93, 6.71), Vec2::new(7.3, 2.05)] {
            let mut grid = crate::grid::LocalGrid::<64, 64>::new(0.1).unwrap();
            grid.recentre(centre);
            let on = r.on_grid(&grid);
            let mut with_length = 0;
            for row in 0..64 {
                for col in 0..64 {
                    let c = grid.cell(col, row).unwrap();
                    let want = r.length_units(grid.centre(c));
                    assert_eq!(on.length_units(c), want, "{centre:?} {c:?}");
                    with_length += usize::from(want.is_some());
                }
            }
            assert!(with_length > 1000, "{with_length}");
        }
    }

    #[test]
    fn a_whole_path_walks_back_round_a_wall_to_the_goal() {
        let mut mem = memory();
        wall(&mut mem, Vec2::new(6.0, 2.0), Vec2::new(6.0, 8.0));
        let (goal, start) = (Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0));
        let mut r = RouteField::new();
        r.begin_path(&mem, goal, start, Passage::Optimistic);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let path: std::vec::Vec<Vec2> = r.walk_from(&mem, start, 10_000).collect();
        let units: f32 = path.windows(2).map(|w| distance(w[0], w[1])).sum();
        let d = r.length_m(start).unwrap();
        assert!((units - d).abs() < 0.3 * 0.6, "{units} vs {d}");
        let last = *path.last().unwrap();
        assert!(distance(last, goal) < 0.3, "{last:?}");
        // Every step is to a neighbour, and none crosses the wall.
        for w in path.windows(2) {
            assert!(distance(w[0], w[1]) < 0.3 * 1.5);
            assert_ne!(mem.belief_at(w[1]), Some(crate::occupancy::Belief::Occupied));
        }
        assert!(path.iter().any(|p| p.y > 8.0 || p.y < 2.0), "round an end of the wall");
    }

    #[test]
    fn open_space_gives_the_octile_distance() {
        let mem = memory();
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
        let d = r.length_m(Vec2::new(5.0, 5.0)).unwrap();
        assert!((d - 2.1).abs() < 0.31, "{d}");
        let diag = r.length_m(Vec2::new(5.0, 3.0)).unwrap();
        assert!(diag > d && diag < 2.0 * 1.5 + 0.31, "{diag}");
    }

    #[test]
    fn a_wall_makes_the_route_go_round_it() {
        let mut mem = memory();
        wall(&mut mem, Vec2::new(6.0, 2.0), Vec2::new(6.0, 8.0));
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
        let d = r.length_m(Vec2::new(5.0, 5.0)).unwrap();
        // Round an end: at least 2 × √(1² + 3²) ≈ 6.3 m.
        assert!(d > 6.0 && d < 8.0, "{d}");
        assert_eq!(r.length_m(Vec2::new(6.0, 5.0)), None, "the wall itself has no route");
    }

    #[test]
    fn an_enclosed_goal_has_no_route_from_outside() {
        let mut mem = memory();
        for (a, b) in [
            ((6.0, 4.0), (8.0, 4.0)),
            ((8.0, 4.0), (8.0, 6.0)),
            ((8.0, 6.0), (6.0, 6.0)),
            ((6.0, 6.0), (6.0, 4.0)),
        ] {
            wall(&mut mem, Vec2::new(a.0, a.1), Vec2::new(b.0, b.1));
        }
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(4.0, 5.0), Passage::Optimistic);
        assert_eq!(r.length_m(Vec2::new(4.0, 5.0)), None);
        assert!(!r.window_has_route() || r.length_m(Vec2::new(7.0, 5.0)).is_some());
    }

    #[test]
    fn known_free_routes_only_cross_cells_seen_free() {
        let mut mem = memory();
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::KnownFree);
        assert_eq!(r.length_m(Vec2::new(5.0, 5.0)), None, "nothing seen yet");
        // A strip one cell wide seen free along y = 5: no room beside it, so no route far
        // from start and goal.
        for i in 0..=50 {
            mem.note_body(Vec2::new(3.0 + 0.1 * i as f32, 5.0), 0.2);
        }
        solve(&mut r, &mem, Vec2::new(8.0, 5.0), Vec2::new(3.0, 5.0), Passage::KnownFree);
        assert_eq!(r.length_m(Vec2::new(3.0, 5.0)), None, "a strip without a ring");
        // A corridor seen free three cells wide along y = 5.
        for i in 0..=50 {
            mem.note_body(Vec2::new(3.0 + 0.1 * i as f32, 5.0), 0.45);
        }
        solve(&mut r, &mem, Vec2::new(8.0, 5.0), Vec2::new(3.0, 5.0), Passage::KnownFree);
        let d = r.length_m(Vec2::new(3.0, 5.0)).unwrap();
        assert!((d - 5.1).abs() < 0.31, "{d}");
    }

    #[test]
    fn a_goal_outside_the_memory_is_reached_through_its_edge() {
        let mem = memory();
        let mut r = RouteField::new();
        let goal = Vec2::new(60.0, 5.0);
        solve(&mut r, &mem, goal, Vec2::new(5.0, 5.0), Passage::Optimistic);
        assert!(!r.goal_inside());
        let d = r.length_m(Vec2::new(5.0, 5.0)).unwrap();
        assert!((d - 55.0).abs() < 0.7, "{d}");
    }

    #[test]
    fn a_closed_cell_blocks_the_gap_it_stood_in() {
        let mut mem = memory();
        // A wall with a one-cell gap at y = 5.
        wall(&mut mem, Vec2::new(6.0, 0.0), Vec2::new(6.0, 4.75));
        wall(&mut mem, Vec2::new(6.0, 5.15), Vec2::new(6.0, 10.0));
        let mut r = RouteField::new();
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
        let through = r.length_m(Vec2::new(5.0, 5.0)).unwrap();
        assert!(through < 2.5, "{through}");
        assert!(r.close(&mem, Vec2::new(6.0, 5.0)));
        solve(&mut r, &mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
        assert!(r.length_m(Vec2::new(5.0, 5.0)).is_none_or(|d| d > 8.0));
    }

    #[test]
    fn the_work_budget_bounds_each_step_and_the_result_does_not_depend_on_it() {
        let mut mem = memory();
        wall(&mut mem, Vec2::new(6.0, 2.0), Vec2::new(6.0, 8.0));
        let (goal, at) = (Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0));
        let mut big = RouteField::new();
        solve(&mut big, &mem, goal, at, Passage::Optimistic);
        let mut small = RouteField::new();
        small.begin(&mem, goal, at, Passage::Optimistic);
        let mut steps = 0;
        while small.step(&mem, 50) == RouteStatus::Running {
            steps += 1;
            assert!(steps < 100_000);
        }
        assert!(steps > 10);
        assert_eq!(small.window, big.window);
    }

    #[test]
    fn a_scroll_under_the_wave_stops_it() {
        let mut mem = memory();
        let mut r = RouteField::new();
        r.begin(&mem, Vec2::new(7.0, 5.0), Vec2::new(5.0, 5.0), Passage::Optimistic);
        mem.follow(Vec2::new(20.0, 5.0), Vec2::new(90.0, 5.0)).unwrap();
        assert_eq!(r.step(&mem, 1_000), RouteStatus::Idle);
    }
    #[test]
    fn zero_nibbles_marks_exactly_the_zero_nibbles() {
        // Every value of each nibble, among neighbours that are zero, fifteen, or cycle.
        for pos in 0..8 {
            for v in 0..16u32 {
                for fill in [0u32, 0xffff_ffff, 0x1234_5678, 0x8888_8888, 0x7070_0707] {
                    let x = (fill & !(0xf << (4 * pos))) | v << (4 * pos);
                    let want = (0..8)
                        .filter(|k| (x >> (4 * k)) & 0xf == 0)
                        .fold(0u32, |m, k| m | 0x8 << (4 * k));
                    assert_eq!(zero_nibbles(x), want, "x = {x:#010x}");
                }
            }
        }
    }

    #[test]
    fn the_evidence_table_agrees_with_the_beliefs() {
        for e in -8i8..8 {
            let n = (e as u8) & 0xf;
            let has = |p| evidence_passes(p) & (1 << n) != 0;
            assert_eq!(has(Passage::Believed), belief_of(e) != Belief::Occupied, "e = {e}");
            assert_eq!(has(Passage::Optimistic), e < CONFIRMED_EVIDENCE, "e = {e}");
            assert_eq!(has(Passage::KnownFree), belief_of(e) == Belief::Free, "e = {e}");
        }
    }

    /// Shortest route lengths (units) from `goal` over every memory cell, by a textbook
    /// Dijkstra with a binary heap: the same steps, costs, passability and corner rule as
    /// the wave, none of its bookkeeping.
    fn reference(mem: &Occupancy, goal: MemCell, passage: Passage) -> std::vec::Vec<Option<u32>> {
        use std::cmp::Reverse;
        use std::collections::BinaryHeap;
        let n = MEMORY_SIDE;
        let pass = |col: i32, row: i32| -> bool {
            let (Ok(c), Ok(r)) = (usize::try_from(col), usize::try_from(row)) else {
                return false;
            };
            let Some(cell) = mem.cell(c, r) else { return false };
            cell == goal
                || match passage {
                    Passage::Believed => mem.belief(cell) != Belief::Occupied,
                    Passage::Optimistic => mem.evidence(cell) < CONFIRMED_EVIDENCE,
                    Passage::KnownFree => unreachable!("not compared"),
                }
        };
        let mut dist = std::vec![None; n * n];
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((0u32, goal.col() as i32, goal.row() as i32)));
        while let Some(Reverse((d, col, row))) = heap.pop() {
            let i = row as usize * n + col as usize;
            if dist[i].is_some() {
                continue;
            }
            dist[i] = Some(d);
            for &(dc, dr, cost) in &NEIGHBOURS {
                let (x, y) = (col + dc, row + dr);
                let corner_ok = dc == 0 || dr == 0 || (pass(col + dc, row) && pass(col, row + dr));
                if pass(x, y) && corner_ok && dist[y as usize * n + x as usize].is_none() {
                    heap.push(Reverse((d + cost, x, y)));
                }
            }
        }
        dist
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]

        /// The wave's kept route lengths are the shortest ones, on random walls and evidence
        /// (the memory's border walled, so no route leaves it), from any goal to any window.
        #[test]
        fn the_window_holds_the_shortest_route_lengths(
            cells in proptest::collection::vec((1usize..MEMORY_SIDE - 1, 1usize..MEMORY_SIDE - 1, -8i8..8), 0..1500),
            goal in (1usize..MEMORY_SIDE - 1, 1usize..MEMORY_SIDE - 1),
            centre in (1usize..MEMORY_SIDE - 1, 1usize..MEMORY_SIDE - 1),
            optimistic in proptest::bool::ANY,
            budget in 1u32..3000,
        ) {
            let mut mem = memory();
            for k in 0..MEMORY_SIDE {
                for (c, r) in [(k, 0), (k, MEMORY_SIDE - 1), (0, k), (MEMORY_SIDE - 1, k)] {
                    mem.add(mem.cell(c, r).unwrap(), EVIDENCE_MAX);
                }
            }
            for &(c, r, e) in &cells {
                mem.add(mem.cell(c, r).unwrap(), e);
            }
            let passage = if optimistic { Passage::Optimistic } else { Passage::Believed };
            let (g, at) = (mem.cell(goal.0, goal.1).unwrap(), mem.cell(centre.0, centre.1).unwrap());
            let mut route = RouteField::new();
            route.begin(&mem, mem.centre(g), mem.centre(at), passage);
            for _ in 0..1_000_000 {
                if route.step(&mem, budget) != RouteStatus::Running {
                    break;
                }
            }
            proptest::prop_assert_eq!(route.status(), RouteStatus::Done);
            let dist = reference(&mem, g, passage);
            let half = ROUTE_WINDOW as i32 / 2;
            let near_centre = (-1..=1)
                .flat_map(|dr| (-1..=1).map(move |dc| (dc, dr)))
                .filter_map(|(dc, dr)| {
                    let (c, r) = (centre.0 as i32 + dc, centre.1 as i32 + dr);
                    dist[r as usize * MEMORY_SIDE + c as usize]
                })
                .min();
            for wr in 0..ROUTE_WINDOW as i32 {
                for wc in 0..ROUTE_WINDOW as i32 {
                    let (c, r) = (centre.0 as i32 - half + wc, centre.1 as i32 - half + wr);
                    let Some(cell) = mem.cell_of_index(mem.origin_index().0 + c, mem.origin_index().1 + r) else {
                        continue;
                    };
                    let want = dist[cell.row() * MEMORY_SIDE + cell.col()];
                    let got = route.length_units(mem.centre(cell));
                    match (got, want) {
                        (Some(g), w) => proptest::prop_assert_eq!(Some(g), w, "cell {:?}", cell),
                        // Beyond the stop span the wave need not have gone.
                        (None, Some(w)) => proptest::prop_assert!(
                            near_centre.is_some_and(|n| w > n + STOP_SPAN_UNITS),
                            "cell {:?} has no route, the shortest is {}", cell, w
                        ),
                        (None, None) => {}
                    }
                }
            }
        }
    }
}
