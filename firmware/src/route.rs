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
//! - [`Passage::Optimistic`] (first attempts): every cell not believed occupied — unknown space
//!   is passable, as D* Lite and frontier exploration assume. Following the field either
//!   reaches the goal or turns unknown cells into known ones, of which there are finitely
//!   many; when no cell the robot can reach has a route, no way exists through anything the
//!   robot has not seen blocked, and the goal is unreachable.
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
//! ([`RouteField::path_from`]). The absolute route length is kept only for a
//! [`ROUTE_WINDOW`]² window of cells around where the next plan will be made: enough to
//! choose q_p, and 6 KB less than a 16-bit field. The wave stops once it has passed the window
//! by [`STOP_SPAN_UNITS`] (or, asked for a whole path, once it has settled its start).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; [`RouteField::step`] does at most its budget of work,
//! every other loop is bounded by [`MEMORY_SIDE`], [`ROUTE_WINDOW`] or [`MAX_CLOSED`].

use crate::geometry::{Vec2, distance};
use crate::occupancy::{Belief, MEMORY_SIDE, MemCell, Occupancy, ROW_BYTES};

/// Cost of a step to an edge neighbour, units (a unit is half a cell).
pub const ORTH_COST: u32 = 2;

/// Cost of a diagonal step, units (2 : 3 ≈ 1 : √2, 6 % long).
pub const DIAG_COST: u32 = 3;

/// Keys are stored modulo this: neighbouring settled cells differ by at most [`DIAG_COST`] and
/// open cells lie within [`DIAG_COST`] above the wave, so 7 > 2 · 3 tells them apart.
const MODULUS: u32 = 7;

/// Cells per side of the window whose route lengths are kept.
pub const ROUTE_WINDOW: usize = 28;

const _: () = assert!(ROUTE_WINDOW <= 32, "fix: a window row of local bits is one u32");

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
pub const MAX_CLOSED: usize = 32;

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

/// Which memory cells a route may cross.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Passage {
    /// Every cell not believed occupied (unknown space too).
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
    /// Open cells per row and key class.
    open_in_row: [[u8; MODULUS as usize]; MEMORY_SIDE],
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
    key: u32,
    open: u32,
    next_seed: u32,
    /// With the goal inside: the first edge cell the wave settled (centre, key), where a route
    /// may leave the memory and come back in elsewhere through the unknown world beyond.
    exit: Option<(Vec2, u32)>,
    stop_at: u32,
    /// Stop as soon as the window's centre is settled (a whole path is wanted from there).
    to_centre: bool,
    status: RouteStatus,
    work: u32,
    closed: heapless::Vec<(i32, i32), MAX_CLOSED>,
    /// What the plan's local grid says of the window's cells, one bit a cell per row: seen
    /// free there (passable, whatever the memory holds) ...
    local_open: [u32; ROUTE_WINDOW],
    /// ... or wholly obstacle, inflated by δ + margin (impassable).
    local_blocked: [u32; ROUTE_WINDOW],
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
            open_in_row: [[0; MODULUS as usize]; MEMORY_SIDE],
            window: [[NO_ROUTE; ROUTE_WINDOW]; ROUTE_WINDOW],
            window_origin: (0, 0),
            memory_origin: (0, 0),
            memory_changes: 0,
            cell_m: crate::occupancy::DEFAULT_MEMORY_CELL_M,
            goal: Vec2::new(0.0, 0.0),
            goal_inside: false,
            passage: Passage::Optimistic,
            key: 0,
            open: 0,
            next_seed: u32::MAX,
            exit: None,
            stop_at: u32::MAX,
            to_centre: false,
            status: RouteStatus::Idle,
            work: 0,
            closed: heapless::Vec::new(),
            local_open: [0; ROUTE_WINDOW],
            local_blocked: [0; ROUTE_WINDOW],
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
        self.open_in_row = [[0; MODULUS as usize]; MEMORY_SIDE];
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
        self.local_open = [0; ROUTE_WINDOW];
        self.local_blocked = [0; ROUTE_WINDOW];
        self.open = 0;
        self.stop_at = u32::MAX;
        self.to_centre = false;
        self.exit = None;
        self.work = 0;
        self.status = RouteStatus::Running;
        match mem.cell_at(goal) {
            Some(g) => {
                self.goal_inside = true;
                self.key = 0;
                self.next_seed = u32::MAX;
                self.open_cell(g, 0);
            }
            None => {
                self.goal_inside = false;
                self.next_seed = self.min_seed_above(mem, None);
                self.key = self.next_seed;
            }
        }
    }

    /// Lets the plan's local grid, drawn from the latest scan at its finer resolution, speak
    /// for the window's memory cells before the wave reaches them: a cell with a free grid
    /// cell is passable, one whose grid cells are all (inflated) obstacles is not, and the
    /// memory decides the rest. So the route agrees with what the robot sees right now — a
    /// far echo's wall, which the memory does not hold, is one the route goes round.
    pub fn see_local<const W: usize, const H: usize>(
        &mut self,
        mem: &Occupancy,
        grid: &crate::grid::LocalGrid<W, H>,
    ) {
        use crate::grid::CellKind;
        let cell = self.cell_m;
        let sub = libm::floorf(0.5 * cell / grid.cell_m());
        let sub = if sub.is_finite() { (sub as i32).clamp(0, 2) } else { 0 };
        for (wr, (open, blocked)) in
            self.local_open.iter_mut().zip(self.local_blocked.iter_mut()).enumerate()
        {
            for wc in 0..ROUTE_WINDOW {
                let centre = Vec2::new(
                    (self.window_origin.0 + wc as i32) as f32 + 0.5,
                    (self.window_origin.1 + wr as i32) as f32 + 0.5,
                ) * cell;
                if mem.cell_at(centre).is_none() {
                    continue;
                }
                let (mut free, mut walls, mut seen) = (false, 0, 0);
                for i in -sub..=sub {
                    for j in -sub..=sub {
                        let p = centre + Vec2::new(i as f32, j as f32) * grid.cell_m();
                        let Some(c) = grid.cell_at(p) else { continue };
                        seen += 1;
                        match grid.kind(c) {
                            CellKind::Free | CellKind::Fixed => free = true,
                            CellKind::Obstacle => walls += 1,
                            CellKind::Unknown => {}
                        }
                    }
                }
                if free {
                    *open |= 1 << wc;
                } else if seen > 0 && walls == seen {
                    *blocked |= 1 << wc;
                }
            }
        }
    }

    /// [`begin`](Self::begin), for a whole path from `start`: the wave runs until it settles
    /// the start's cell (or cannot), then [`path_from`](Self::path_from) walks it back.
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
                || self.passage != Passage::Optimistic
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
                self.seed_edges(mem);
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

    /// Settles every open cell whose key is the current one; returns the work done.
    fn settle_key(&mut self, mem: &Occupancy) -> u32 {
        let class = (self.key % MODULUS) as usize;
        let mut work = 1;
        for row in 0..MEMORY_SIDE {
            let waiting = self.open_in_row.get(row).and_then(|r| r.get(class)).copied();
            if waiting.unwrap_or(0) == 0 {
                continue;
            }
            work += 1;
            for col in 0..MEMORY_SIDE {
                let Some(c) = mem.cell(col, row) else { continue };
                if self.state_of(c) != OPEN + class as u8 {
                    continue;
                }
                self.settle(mem, c);
                work += 1;
                if self.passage == Passage::KnownFree {
                    work += KNOWN_FREE_SETTLE_WORK;
                }
            }
        }
        work
    }

    /// Settles open cell `c` at the current key and relaxes its neighbours.
    fn settle(&mut self, mem: &Occupancy, c: MemCell) {
        let key = self.key;
        self.set_state(c, SETTLED + (key % MODULUS) as u8);
        self.open = self.open.saturating_sub(1);
        if let Some(n) =
            self.open_in_row.get_mut(c.row()).and_then(|r| r.get_mut((key % MODULUS) as usize))
        {
            *n = n.saturating_sub(1);
        }
        let last = MEMORY_SIDE - 1;
        let on_edge = c.col() == 0 || c.row() == 0 || c.col() == last || c.row() == last;
        if on_edge && self.goal_inside && self.exit.is_none() {
            // Beyond the edge lies unknown world: the route may come back in anywhere.
            self.exit = Some((mem.centre(c), key));
            self.next_seed = self.min_seed_above(mem, Some(key));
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
        for (dc, dr, cost) in NEIGHBOURS {
            let Some(n) = self.at(mem, col + dc, row + dr) else { continue };
            if !self.passable(mem, n) {
                continue;
            }
            if dc != 0 && dr != 0 && self.passage == Passage::Optimistic {
                // No cutting corners: both edge neighbours on the way must be open too. (A
                // route through cells seen free may: the robot drove there.)
                let side_a = self.at(mem, col + dc, row).is_some_and(|a| self.passable(mem, a));
                let side_b = self.at(mem, col, row + dr).is_some_and(|b| self.passable(mem, b));
                if !(side_a && side_b) {
                    continue;
                }
            }
            self.offer(n, key.saturating_add(cost));
        }
    }

    /// Offers `c` the tentative key `t`: opens it, or lowers its key.
    fn offer(&mut self, c: MemCell, t: u32) {
        let s = self.state_of(c);
        match s {
            UNREACHED => self.open_cell(c, t),
            s if s >= SETTLED => {}
            _ => {
                let class = u32::from(s - OPEN);
                let now = self.key + (class + MODULUS - self.key % MODULUS) % MODULUS;
                if t < now {
                    if let Some(n) =
                        self.open_in_row.get_mut(c.row()).and_then(|r| r.get_mut(class as usize))
                    {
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
        if let Some(n) =
            self.open_in_row.get_mut(c.row()).and_then(|r| r.get_mut(usize::from(class)))
        {
            *n = n.saturating_add(1);
        }
    }

    /// Opens the passable, unreached edge cells whose seed key is the current one, and finds
    /// the next seed key.
    fn seed_edges(&mut self, mem: &Occupancy) {
        let key = self.key;
        for c in edge_cells(mem) {
            if self.state_of(c) < SETTLED
                && self.passable(mem, c)
                && self.seed_key(mem, c) == Some(key)
            {
                self.offer(c, key);
            }
        }
        self.next_seed = self.min_seed_above(mem, Some(key));
    }

    /// The smallest seed key of a passable edge cell above `after` (any with `None`).
    fn min_seed_above(&self, mem: &Occupancy, after: Option<u32>) -> u32 {
        edge_cells(mem)
            .filter(|&c| self.passable(mem, c))
            .filter_map(|c| self.seed_key(mem, c))
            .filter(|&k| after.is_none_or(|a| k > a))
            .min()
            .unwrap_or(u32::MAX)
    }

    /// The key an edge cell starts the wave at: its straight-line distance to the goal beyond
    /// the memory, or (goal inside) to where the wave first left the memory plus that key.
    fn seed_key(&self, mem: &Occupancy, c: MemCell) -> Option<u32> {
        let (from, base) = match (self.goal_inside, self.exit) {
            (false, _) => (self.goal, 0),
            (true, Some((p, k))) => (p, k),
            (true, None) => return None,
        };
        let units = libm::roundf(distance(mem.centre(c), from) / self.unit_m());
        (units.is_finite() && units < 1e9).then(|| base.saturating_add(units as u32))
    }

    /// Whether a route may cross `c`.
    fn passable(&self, mem: &Occupancy, c: MemCell) -> bool {
        if !self.closed.is_empty() {
            let (o, (col, row)) = (mem.origin_index(), (c.col() as i32, c.row() as i32));
            if self.closed.contains(&(o.0 + col, o.1 + row)) {
                return false;
            }
        }
        if self.goal_inside && mem.cell_at(self.goal) == Some(c) {
            return true;
        }
        if self.passage == Passage::Optimistic {
            let o = mem.origin_index();
            let wc = usize::try_from(o.0 + c.col() as i32 - self.window_origin.0).ok();
            let wr = usize::try_from(o.1 + c.row() as i32 - self.window_origin.1).ok();
            if let (Some(wc), Some(wr)) = (wc.filter(|&x| x < ROUTE_WINDOW), wr) {
                let bit = 1u32 << wc;
                if self.local_open.get(wr).is_some_and(|w| w & bit != 0) {
                    return true;
                }
                if self.local_blocked.get(wr).is_some_and(|w| w & bit != 0) {
                    return false;
                }
            }
        }
        match self.passage {
            Passage::Optimistic => mem.belief(c) != Belief::Occupied,
            Passage::KnownFree => {
                mem.belief(c) == Belief::Free && (self.near_ends(mem, c) || free_ring(mem, c))
            }
        }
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
            let v = libm::floorf(x / cell);
            (v.is_finite() && v.abs() < 1e8).then_some(v as i32)
        };
        let (x, y) = (to(p.x)?, to(p.y)?);
        let wc = usize::try_from(x - self.window_origin.0).ok()?;
        let wr = usize::try_from(y - self.window_origin.1).ok()?;
        let v = *self.window.get(wr)?.get(wc)?;
        (v != NO_ROUTE).then_some(u32::from(v))
    }

    /// Route length from the memory cell holding `p` to the goal, metres (see
    /// [`length_units`](Self::length_units)).
    pub fn length_m(&self, p: Vec2) -> Option<f32> {
        self.length_units(p).map(|u| u as f32 * self.unit_m())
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
            let v = libm::floorf(x / cell);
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

/// Whether the straight segment `a`–`b` keeps `clearance_m` from every memory cell a
/// [`Passage::KnownFree`] route may not cross: sampled every half cell, at the point and
/// `clearance_m` to either side across the segment and along it.
pub fn known_free_line(mem: &Occupancy, a: Vec2, b: Vec2, clearance_m: f32) -> bool {
    known_free_tapered(mem, a, b, clearance_m, Ends::NONE)
}

/// Which ends of a segment may stand by a wall, as a start or a goal may: there the clearance
/// asked for shrinks to nothing, by [`TAPER`] metres per metre nearer the end (so the leg must
/// head away from the wall), and the end's own cell need not have been seen free.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ends {
    /// The segment's first point may stand by a wall.
    pub from: bool,
    /// The segment's last point may stand by a wall.
    pub to: bool,
}

impl Ends {
    /// Both ends are held to the full clearance.
    pub const NONE: Self = Self { from: false, to: false };
}

/// Clearance a leg from or to a start or goal by a wall is asked for per metre from it
/// ([`Ends`]).
pub const TAPER: f32 = 0.5;

/// [`known_free_line`], with the clearance tapered toward the `ends` that may stand by a wall.
pub fn known_free_tapered(mem: &Occupancy, a: Vec2, b: Vec2, clearance_m: f32, ends: Ends) -> bool {
    let len = distance(a, b);
    let step = 0.5 * mem.cell_m();
    let n = libm::ceilf(len / step);
    let n = if n.is_finite() { (n as usize).min(4 * MEMORY_SIDE) } else { return false };
    let u = if len > 0.0 { (b - a) / len } else { Vec2::new(1.0, 0.0) };
    let side = Vec2::new(-u.y, u.x);
    (0..=n).all(|i| {
        let p = a + (b - a) * (i as f32 / n.max(1) as f32);
        let mut r = clearance_m;
        for (tapered, end) in [(ends.from, a), (ends.to, b)] {
            if tapered {
                let d = distance(p, end);
                if d < step {
                    return true;
                }
                r = r.min(TAPER * d);
            }
        }
        let (across, along) = (side * r, u * r);
        [p, p + across, p - across, p + along, p - along]
            .iter()
            .all(|&q| mem.belief_at(q) == Some(Belief::Free))
    })
}

/// String-pulls a route from `start` through `cells` (a walk toward the goal,
/// [`RouteField::walk_from`]) to `goal` over cells seen free: the farthest point of the walk
/// still in a straight line with `clearance_m` from the last kept one ([`known_free_line`])
/// is kept, and so on; the goal is kept last. Toward the start and the goal, which may stand
/// by a wall, the clearance tapers ([`Ends`]). Every kept leg is in such a line, except where
/// no line has the clearance: there the walk's own points are kept, one step each (any walk
/// the robot can pass will do: a wave's cells, or a path it drove). Writes the kept points
/// into `out` and returns the pulled length, metres; `None` if the walk is empty or `out` is
/// too short.
pub fn pull_string<const N: usize>(
    mem: &Occupancy,
    start: Vec2,
    goal: Vec2,
    cells: impl Iterator<Item = Vec2>,
    clearance_m: f32,
    out: &mut heapless::Vec<Vec2, N>,
) -> Option<f32> {
    out.clear();
    // Start and goal may stand by a wall: legs from or to them taper the clearance.
    let in_view = |a: Vec2, b: Vec2| {
        let ends = Ends { from: a == start, to: b == goal };
        known_free_tapered(mem, a, b, clearance_m, ends)
    };
    let mut anchor = start;
    // The farthest point of the walk so far in view from the anchor.
    let mut last: Option<Vec2> = None;
    let mut length = 0.0;
    let mut walked = false;
    for p in cells {
        // The walk's first point is the centre of the start's own cell: no goal to aim at.
        if !walked && distance(p, start) < mem.cell_m() {
            walked = true;
            continue;
        }
        walked = true;
        if in_view(anchor, p) {
            last = Some(p);
            continue;
        }
        // `p` is hidden from the anchor: the last point in view becomes a regional goal (with
        // none in view, `p` itself: a step of the walk).
        let kept = last.unwrap_or(p);
        out.push(kept).ok()?;
        length += distance(anchor, kept);
        anchor = kept;
        last = None;
        if kept != p {
            if in_view(anchor, p) {
                last = Some(p);
            } else {
                // Next to the kept point but without the clearance: a step of the walk.
                out.push(p).ok()?;
                length += distance(anchor, p);
                anchor = p;
            }
        }
    }
    if !walked {
        return None;
    }
    // The walk ends in the goal's cell: its last leg ends at the goal itself.
    if let Some(p) = last.filter(|_| !in_view(anchor, goal)) {
        if distance(p, goal) > 0.5 * mem.cell_m() {
            out.push(p).ok()?;
            length += distance(anchor, p);
            anchor = p;
        }
    }
    out.push(goal).ok()?;
    Some(length + distance(anchor, goal))
}

/// Chamfers tried at a corner, metres along each leg, largest first (each leaves at least
/// [`MIN_CHAMFER_M`] of either leg uncut, even if the leg's other end is cut too).
pub const CHAMFERS_M: [f32; 3] = [0.4, 0.25, 0.15];

/// Shortest chamfer taken, metres: a shorter cut would leave points closer than the follower
/// can tell apart.
pub const MIN_CHAMFER_M: f32 = 0.1;

/// Passes [`round_corners`] makes over a route.
pub const ROUND_PASSES: usize = 3;

/// Rounds the corners of a string-pulled route from `start` through `points` (its regional
/// goals, the goal last) where it turns by more than `max_turn_rad`: the corner is replaced by
/// two points on its legs, the largest chamfer of [`CHAMFERS_M`] whose cut stays in a straight
/// line with `clearance_m` over cells seen free ([`known_free_line`]), so the turn is shared
/// between them (a follower drives two gentle turns better than one sharp one). At most
/// [`ROUND_PASSES`] passes, while `points` has room, over its first [`MAX_ROUNDED`] points;
/// in place (no second buffer on the stack). Returns the route's length, metres.
pub fn round_corners<const N: usize>(
    mem: &Occupancy,
    start: Vec2,
    points: &mut heapless::Vec<Vec2, N>,
    clearance_m: f32,
    max_turn_rad: f32,
) -> f32 {
    let cut = |prev: Vec2, v: Vec2, next: Option<Vec2>| {
        next.and_then(|next| chamfer(mem, prev, v, next, clearance_m, max_turn_rad))
    };
    for _ in 0..ROUND_PASSES {
        // Which corners are cut (each cut is decided on the legs as they are: two cuts on one
        // leg leave MIN_CHAMFER_M of it between them, so they never cross).
        let n = points.len();
        let (mut corners, mut cuts) = (0u64, 0);
        let mut prev = start;
        for (i, &v) in points.iter().enumerate().take(MAX_ROUNDED) {
            if n + cuts < N && cut(prev, v, points.get(i + 1).copied()).is_some() {
                corners |= 1 << i;
                cuts += 1;
            }
            prev = v;
        }
        if cuts == 0 {
            break;
        }
        // Grown in place from the back: every write lands at or after the point it replaces,
        // so the points before it are still as they were; the one after is carried along.
        for _ in 0..cuts {
            let _ = points.push(Vec2::zeros());
        }
        let mut write = n + cuts;
        let mut next: Option<Vec2> = None;
        for i in (0..n).rev() {
            let Some(&v) = points.get(i) else { break };
            let prev = i.checked_sub(1).and_then(|k| points.get(k)).copied().unwrap_or(start);
            let chamfered = if corners & (1u64 << i.min(63)) != 0 && i < MAX_ROUNDED {
                cut(prev, v, next)
            } else {
                None
            };
            match chamfered {
                Some((a, b)) => {
                    write = write.saturating_sub(2);
                    set(points, write, a);
                    set(points, write + 1, b);
                }
                None => {
                    write = write.saturating_sub(1);
                    set(points, write, v);
                }
            }
            next = Some(v);
        }
    }
    let mut at = start;
    let mut length = 0.0;
    for &p in points.iter() {
        length += distance(at, p);
        at = p;
    }
    length
}

/// Corners [`round_corners`] looks at: one bit each.
pub const MAX_ROUNDED: usize = 64;

/// Writes `p` at `i` of `points` if `i` is in it.
fn set<const N: usize>(points: &mut heapless::Vec<Vec2, N>, i: usize, p: Vec2) {
    if let Some(slot) = points.get_mut(i) {
        *slot = p;
    }
}

/// The chamfer of the corner `v` between the legs from `prev` and to `next`, if it turns by
/// more than `max_turn_rad` and a cut of [`CHAMFERS_M`] keeps `clearance_m` over cells seen
/// free: the cut's ends on the two legs.
fn chamfer(
    mem: &Occupancy,
    prev: Vec2,
    v: Vec2,
    next: Vec2,
    clearance_m: f32,
    max_turn_rad: f32,
) -> Option<(Vec2, Vec2)> {
    let (d_in, d_out) = (distance(prev, v), distance(v, next));
    if d_in <= 0.0 || d_out <= 0.0 {
        return None;
    }
    let (u_in, u_out) = ((v - prev) / d_in, (next - v) / d_out);
    let turn = libm::acosf(u_in.dot(&u_out).clamp(-1.0, 1.0));
    if turn.is_nan() || turn <= max_turn_rad {
        return None;
    }
    CHAMFERS_M.iter().find_map(|&d| {
        let d = d.min(0.5 * (d_in - MIN_CHAMFER_M)).min(0.5 * (d_out - MIN_CHAMFER_M));
        if d < MIN_CHAMFER_M {
            return None;
        }
        let (a, b) = (v - u_in * d, v + u_out * d);
        known_free_line(mem, a, b, clearance_m).then_some((a, b))
    })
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

/// The memory's edge cells, each once.
fn edge_cells(mem: &Occupancy) -> impl Iterator<Item = MemCell> + '_ {
    let last = MEMORY_SIDE - 1;
    let south = (0..MEMORY_SIDE).filter_map(move |c| mem.cell(c, 0));
    let north = (0..MEMORY_SIDE).filter_map(move |c| mem.cell(c, last));
    let west = (1..last).filter_map(move |r| mem.cell(0, r));
    let east = (1..last).filter_map(move |r| mem.cell(last, r));
    south.chain(north).chain(west).chain(east)
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::occupancy::EVIDENCE_MAX;

    fn memory() -> Occupancy {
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

    fn wall(mem: &mut Occupancy, from: Vec2, to: Vec2) {
        let n = (distance(from, to) / 0.1) as usize + 1;
        for i in 0..=n {
            let p = from + (to - from) * (i as f32 / n as f32);
            if let Some(c) = mem.cell_at(p) {
                mem.add(c, EVIDENCE_MAX);
            }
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

    /// Marks the box `lo`..`hi` seen free (evidence at its least).
    fn seen_free(mem: &mut Occupancy, lo: Vec2, hi: Vec2) {
        let mut y = lo.y;
        while y <= hi.y {
            let mut x = lo.x;
            while x <= hi.x {
                if let Some(c) = mem.cell_at(Vec2::new(x, y)) {
                    mem.add(c, crate::occupancy::EVIDENCE_MIN);
                }
                x += 0.1;
            }
            y += 0.1;
        }
    }

    /// The largest turn at a point of the route `start` → `points`, radians.
    fn max_turn(start: Vec2, points: &[Vec2]) -> f32 {
        let mut all = std::vec![start];
        all.extend_from_slice(points);
        all.windows(3)
            .map(|w| {
                let (a, b) = ((w[1] - w[0]).normalize(), (w[2] - w[1]).normalize());
                a.dot(&b).clamp(-1.0, 1.0).acos()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_learned_route_through_a_room_seen_free_is_one_straight_leg_and_round_a_wall_two() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        let (start, goal) = (Vec2::new(2.0, 2.0), Vec2::new(8.0, 8.0));
        let mut r = RouteField::new();
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let mut out: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        let len = pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out);
        assert_eq!(out.as_slice(), &[goal], "one leg: {out:?}");
        assert!((len.unwrap() - distance(start, goal)).abs() < 1e-4);
        // A wall across the diagonal, with its ends open: round one end, every leg clear.
        wall(&mut mem, Vec2::new(3.0, 7.0), Vec2::new(7.0, 3.0));
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let len =
            pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out).unwrap();
        assert!(out.len() >= 2 && out.len() <= 4, "{out:?}");
        let mut at = start;
        for &p in &out {
            assert!(known_free_line(&mem, at, p, 0.3), "leg {at:?} -> {p:?} of {out:?}");
            at = p;
        }
        // Round the wall's end at (7, 3) or (3, 7): about 2 × √(5² + 1²) ≈ 10.2 m.
        assert!(len > 9.5 && len < 11.5, "{len}");
    }

    #[test]
    fn a_start_by_a_wall_still_gets_a_pulled_route() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        wall(&mut mem, Vec2::new(1.0, 1.95), Vec2::new(9.0, 1.95));
        // 0.25 m from the wall: no leg from here keeps 0.3 m all along, but a leg heading away
        // from the wall keeps it from 0.3 m on.
        let (start, goal) = (Vec2::new(2.0, 2.25), Vec2::new(8.0, 8.0));
        let mut r = RouteField::new();
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let mut out: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out).unwrap();
        assert!(out.len() <= 2, "{out:?}");
        assert!(!known_free_line(&mem, start, goal, 0.3), "the untapered line is refused");
        assert!(known_free_tapered(&mem, start, goal, 0.3, Ends { from: true, to: false }));
    }

    #[test]
    fn round_corners_shares_a_sharp_turn_where_there_is_room_and_keeps_it_where_not() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        let (start, corner, goal) = (Vec2::new(2.0, 2.0), Vec2::new(8.0, 2.0), Vec2::new(8.0, 8.0));
        let mut points: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        points.extend([corner, goal]);
        let max = 20f32.to_radians();
        let len = round_corners(&mem, start, &mut points, 0.3, max);
        assert!(max_turn(start, &points) <= 46f32.to_radians(), "{points:?}");
        assert!(points.len() >= 3, "{points:?}");
        assert!(len < 12.0 && len > 11.5, "{len}");
        for w in points.windows(2) {
            // Two cuts on one leg leave exactly MIN_CHAMFER_M between them: allow rounding.
            assert!(distance(w[0], w[1]) >= MIN_CHAMFER_M - 1e-4, "{points:?}");
        }
        assert_eq!(points.last(), Some(&goal));
        let mut at = start;
        for &p in &points {
            assert!(known_free_line(&mem, at, p, 0.3), "{at:?} -> {p:?}");
            at = p;
        }
        // The same corner hard round a post inside it: no cut keeps the clearance, so it
        // stays.
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        wall(&mut mem, Vec2::new(7.65, 2.25), Vec2::new(7.65, 2.25));
        let mut points: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        points.extend([corner, goal]);
        let len = round_corners(&mem, start, &mut points, 0.3, max);
        assert_eq!(points.as_slice(), &[corner, goal]);
        assert!((len - 12.0).abs() < 1e-4);
        // Full: nothing is added.
        let mut full: heapless::Vec<Vec2, 2> = heapless::Vec::new();
        full.extend([corner, goal]);
        round_corners(&memory(), start, &mut full, 0.3, max);
        assert_eq!(full.as_slice(), &[corner, goal]);
    }
}
