//! The local planner: the paper's Steps 2–4, choosing the projected point q_p of each local
//! problem.
//!
//! Where it sits in DESIGN.md's flow: after sensing has rasterised the scan into the local
//! grid Ω_s (Step 1), the planner picks q_p on ∂Ω_s; [`crate::control`] then places the source
//! q_s (V = 1) and the sink q_p (V = 0), solves Eq. 3 ([`crate::solver`]) over as many cycles
//! as it takes, traces the segment q_s → q_p ([`crate::field`]) and drives it; at q_p the
//! robot senses again (Eq. 4: the path is the sum of these segments).
//!
//! # What the planner knows
//!
//! Reachability first: a flood fill from q_s over free cells ([`Masks`]) gives the part of
//! Ω_s the robot can actually reach. Targets are pulled back from unknown space by δ + margin
//! (the *interior*), since something may stand just beyond the sensed edge; the reachable
//! cells right at that pulled-back edge are the *band*, the reachable part of Γ'' (unknown
//! space grows into it only through free cells, so the unknown behind a wall never makes a
//! frontier on its near side). The grid of every plan sits on one world lattice, and
//! [`Masks`] carries what earlier scans saw from grid to grid ([`Masks::remember`]; every
//! reading also goes in as it arrives, [`Masks::note_reading`]): cells once seen free stay
//! free (a cone's free claim is certain, an arc only says "somewhere on here"), cells seen
//! as obstacles and never free stay obstacles. That memory lives in the 64×64 window and
//! scrolls away with it.
//!
//! # How the Steps are read
//!
//! In this order ([`PlanCase`]):
//!
//! - **Goal (Step 3, last segment)**: the goal (or the current regional goal q_r) lies in a
//!   reachable cell: q_p = the goal. After that segment comes Step 5.
//! - **Line of sight (Step 3)**: walking the line of sight from q_s to the goal, it leaves the
//!   reachable region into unknown space (Γ'') at least `min_segment_m` away: q_p = the last
//!   interior cell on it — the projected point q_p of §2.1. Also when the line of sight runs
//!   at least `los_to_obstacle_m` through reachable space before it meets an obstacle: q_p
//!   is then the last interior cell before it (q_p on Γ' along the line of sight; a far echo
//!   across a corridor is as likely its walls converging in a 25° cone as a wall across it,
//!   and nearer readings tell). A line of sight into space the robot has already been
//!   through, or ending near a dead end, gives way to the cases below.
//! - **Squeeze (Step 3, a passage too tight to trust)**: the line of sight is closed only by
//!   a thin layer of obstacle cells with cells seen free beyond it, or a free edge is
//!   reachable only without the inflation (the *probe* cells, a flood fill over cells seen
//!   free and not next to a sensed obstacle) and lies much nearer the goal than any other
//!   choice: q_p is the reachable cell nearest the passage. A 0.8 m door seen from afar is
//!   only ever seen through one 25° cone at a time; close up, or after turning in place by
//!   half the transducer spacing ([`Decision::Rotate`], at most twice per place), the union
//!   of the cones that saw through it opens it — or shows it is closed.
//! - **Wall (Step 4)**: the line of sight hits a sensed obstacle nearer than
//!   `los_to_obstacle_m` and *every transducer whose axis lies within
//!   ±`wall_half_angle_rad` of it* has S_k = 1 (Invalid readings are not counted either
//!   way). That is our reading of "S_k = 1 for k = 1..n": not literally every transducer (one
//!   open sensor behind the robot says nothing about the way ahead), and not ±90° either (a
//!   straight wall across the way is never seen by the two transducers parallel to it — the
//!   90° cone's edge at 77.5° meets a wall at distance d only within 4.6·d — so a ±90° test
//!   would call a wall a wall only from 0.65 m). O_1 and O_2 are the echo points of the last
//!   flagged transducers walking from the line of sight to the left and to the right (the
//!   ends of the wall as sensed); α and β their angles from the line of sight. If α > β, q_p
//!   goes 2δ beyond O_2 (else beyond O_1), along the wall (the direction from the previous
//!   echo to the end), pushed on along it until at least `wall_step_m` from q_s (along a wall
//!   the sensed "end" is where the beams graze it, often just ahead); q_p is the reachable
//!   interior cell nearest that point. The note "the agent moves along a line parallel to
//!   the wall until a different scenario is found" is kept by remembering the side chosen
//!   until the way toward the goal opens (a Goal or Line of sight plan): later Step 4 plans
//!   take the same end, and detours prefer that side.
//! - **Detour (Step 3, blocked line of sight)**: q_p = the band cell nearest the point ε
//!   along the line of sight (the projection of §2.1 onto the reachable Γ''), plus the
//!   penalties below.
//! - **Corridor (§2.3 case 4)**: in an improved attempt, on a known-free corridor from the
//!   stored path, Ω_s is that corridor and q_p its far end ([`apply_corridor`]).
//!
//! # Progress, oscillation and giving up
//!
//! Potential-field planners oscillate. The robot's coarse cells (`visit_cell_m`) are
//! counted in a small visited set ([`MAX_VISITED`], least recently visited forgotten first)
//! as it drives — a pass counts once, each return again; a candidate q_p pays
//! `visit_penalty_m` per visit. Every Step 4 plan also records its q_s as a *dead end*
//! ([`MAX_DEAD_ENDS`]): targets within `dead_end_radius_m` of one pay twice the visit
//! penalty — the world memory that lets the robot leave a U-shaped trap whose base it can no
//! longer see from the mouth. Stuck means `no_progress_plans` plans without getting
//! `progress_m` nearer the goal than ever before while starting where it has been before;
//! then the penalties weigh three times as much (explore rather than return) and the wall
//! side is switched (at most every `no_progress_plans` plans). The goal is declared
//! unreachable after `give_up_plans` plans without progress, after `no_progress_plans`
//! plans in a row toward places already driven through without progress (every exit
//! explored), after `max_plans` plans in all, or when no reachable exit exists
//! ([`MAX_ENCLOSED_PLANS`] plans in a row, turning a little between them for a different
//! sonar view). So an attempt always ends.
//!
//! # No-panic contract
//!
//! No function here panics or allocates. Loops are bounded by W, H, [`MAX_FILL_PASSES`],
//! [`MAX_RAY_STEPS`], the ring size, [`MAX_VISITED`] and [`MAX_DEAD_ENDS`]. The row masks
//! hold one `u64` per grid row, so the planner needs W ≤ 64 (checked at compile time).
#![allow(clippy::doc_markdown)]

use core::f32::consts::PI;

use crate::config::Config;
use crate::geometry::{
    Vec2, angle_of, distance, norm, point_segment_distance, steps_along, unit, within, wrap_angle,
};
use crate::grid::{Cell, CellKind, LocalGrid};
use crate::sensing::{RasterReport, Scan, draw, finish};

/// Most passes (one up, one down the rows each) of the reachability flood fill; a region
/// that needs more is under-approximated (safe: fewer targets, never a wrong one).
pub const MAX_FILL_PASSES: usize = 32;

/// Most samples along a line of sight (half-cell steps).
pub const MAX_RAY_STEPS: usize = 512;

/// Entries of the visited set of coarse cells.
pub const MAX_VISITED: usize = 96;

/// Points one traced segment can hold.
pub const STREAMLINE_POINTS: usize = 160;

/// Dead ends remembered (places where Step 4 found a wall across the way).
pub const MAX_DEAD_ENDS: usize = 24;

/// Plans in a row that find no reachable exit before the goal is unreachable.
pub const MAX_ENCLOSED_PLANS: u32 = 3;

/// Fewest reachable cells for a usable Ω_s; with fewer, the scan is drawn again with half
/// the inflation (the robot stands too close to something).
const MIN_REACH_CELLS: u32 = 9;

/// Which of the paper's cases placed q_p.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanCase {
    /// Step 3, last segment: the goal (or regional goal) itself is reachable.
    Goal,
    /// Step 3: q_p on the line of sight where it leaves the reachable region.
    LineOfSight,
    /// Step 3 with the line of sight blocked: q_p on the reachable free edge nearest it.
    Detour,
    /// Step 4: q_p 2δ beyond an end of the wall.
    Wall,
    /// Step 3 toward a passage too tight to trust from here (closed only by the inflation):
    /// q_p where the robot can see it from close by.
    Squeeze,
    /// §2.3 case 4: q_p at the end of a known-free extension corridor.
    Corridor,
}

/// An end of a wall, as seen from q_s facing the goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// O_1: counter-clockwise from the line of sight.
    Left,
    /// O_2: clockwise from the line of sight.
    Right,
}

impl Side {
    /// The other end.
    pub fn flip(self) -> Self {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// A chosen projected point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// q_p, world metres.
    pub target: Vec2,
    /// The grid cell of q_p.
    pub cell: Cell,
    /// Which case chose it.
    pub case: PlanCase,
    /// The wall end taken (Step 4 only).
    pub side: Option<Side>,
}

/// What the planner decided for this plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// The aim is within tolerance already (Step 5 for the goal).
    Arrived,
    /// Solve Eq. 3 toward this q_p.
    Plan(Choice),
    /// No reachable exit in this view: turn in place by this much and sense again.
    Rotate(f32),
    /// The goal cannot be reached (enclosed, every exit explored, or too many plans).
    Unreachable,
}

/// One local problem as planned, for pictures and reports.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanView {
    /// Plan number within the attempt, from 1.
    pub index: u32,
    /// q_s, world metres.
    pub start: Vec2,
    /// q_p, world metres.
    pub target: Vec2,
    /// The goal this plan works toward (the goal or a regional goal q_r).
    pub aim: Vec2,
    /// Which case placed q_p.
    pub case: PlanCase,
    /// The wall end taken (Step 4 only).
    pub side: Option<Side>,
    /// Whether this plan followed a too-close stop (Step 3's note).
    pub after_too_close: bool,
    /// The traced segment q_s → q_p (empty until traced).
    pub points: heapless::Vec<Vec2, STREAMLINE_POINTS>,
    /// How the trace ended (`None` until traced).
    pub outcome: Option<crate::field::TraceOutcome>,
    /// SOR sweeps spent on this plan.
    pub sweeps: u32,
    /// Whether the solve reached its tolerance.
    pub converged: bool,
    /// Residual at the end of the solve.
    pub residual: f32,
    /// Cells drawn from the scan.
    pub raster: RasterReport,
}

/// Row bit masks over the grid (bit `col` of word `row`): what the planner knows of Ω_s.
#[derive(Clone, Debug)]
pub struct Masks<const H: usize> {
    /// Reachable from q_s over free cells.
    reach: [u64; H],
    /// Reachable and at least δ + margin from unknown space.
    interior: [u64; H],
    /// Interior cells on its edge toward unknown space: the reachable, pulled-back Γ''.
    band: [u64; H],
    /// Free-edge cells reachable only without the inflation (see [`Masks::is_probe`]).
    probe: [u64; H],
    /// Cells seen free by earlier scans, carried from grid to grid.
    seen: [u64; H],
    /// Cells seen as obstacles by earlier scans and never seen free.
    blocked: [u64; H],
    /// World-lattice index of cell (0, 0) of `seen`.
    seen_origin: Option<(i32, i32)>,
}

impl<const H: usize> Default for Masks<H> {
    fn default() -> Self {
        Self::new()
    }
}

/// Bit of `col` in row word `m[row]`.
fn bit<const H: usize>(m: &[u64; H], c: Cell) -> bool {
    c.col() < 64 && m.get(c.row()).is_some_and(|w| w >> c.col() & 1 == 1)
}

/// Word `row` of `m` (0 outside).
fn word<const H: usize>(m: &[u64; H], row: usize) -> u64 {
    m.get(row).copied().unwrap_or(0)
}

/// Mask of the `W` columns of a row.
const fn full_row<const W: usize>() -> u64 {
    if W >= 64 { u64::MAX } else { (1u64 << W) - 1 }
}

/// Cells of `row` whose kind is `k`.
fn kind_word<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    row: usize,
    k: CellKind,
) -> u64 {
    grid.kinds().get(row).map_or(0, |r| {
        r.iter()
            .take(64)
            .enumerate()
            .fold(0u64, |m, (i, &x)| if x == k { m | 1u64 << i } else { m })
    })
}

/// Every bit of `free` connected to `seed` within the word (occluded fill both ways).
fn spread(seed: u64, free: u64) -> u64 {
    let (mut up, mut p) = (seed & free, free);
    for shift in [1u32, 2, 4, 8, 16, 32] {
        up |= p & (up << shift);
        p &= p << shift;
    }
    let (mut dn, mut p) = (seed & free, free);
    for shift in [1u32, 2, 4, 8, 16, 32] {
        dn |= p & (dn >> shift);
        p &= p >> shift;
    }
    up | dn
}

impl<const H: usize> Masks<H> {
    /// Empty masks.
    pub const fn new() -> Self {
        Self {
            reach: [0; H],
            interior: [0; H],
            band: [0; H],
            probe: [0; H],
            seen: [0; H],
            blocked: [0; H],
            seen_origin: None,
        }
    }

    /// Forgets what earlier scans saw.
    pub fn forget(&mut self) {
        self.seen = [0; H];
        self.blocked = [0; H];
        self.seen_origin = None;
    }

    /// Carries what earlier scans saw onto a freshly drawn `grid` (moving it to the grid's
    /// lattice position): cells seen free before that now read obstacle (another cone's
    /// smeared arc) or unknown become free; cells seen as obstacles before that now read
    /// unknown (out of view, or in the blind zone next to the body) become obstacles. Free
    /// wins: a cone's free claim is certain, an arc only says "somewhere on here". Then adds
    /// this scan's free and obstacle cells. Returns the cells changed. A grid on another
    /// lattice (not drawn by [`draw`]) forgets everything first.
    pub fn remember<const W: usize>(&mut self, grid: &mut LocalGrid<W, H>) -> usize {
        const { assert!(W <= 64, "fix: the planner's row masks hold at most 64 grid columns") };
        let cell = grid.cell_m();
        let to_index = |x: f32| {
            let v = libm::roundf(x / cell);
            if v.is_finite() && v.abs() < 1e8 { Some(v as i32) } else { None }
        };
        let (Some(ox), Some(oy)) = (to_index(grid.origin().x), to_index(grid.origin().y)) else {
            self.forget();
            return 0;
        };
        let full = full_row::<W>();
        if let Some((px, py)) = self.seen_origin {
            let (dx, dy) = (ox - px, oy - py);
            shift::<H>(&mut self.seen, dx, dy, full);
            shift::<H>(&mut self.blocked, dx, dy, full);
        } else {
            self.seen = [0; H];
            self.blocked = [0; H];
        }
        self.seen_origin = Some((ox, oy));
        let mut changed = 0;
        for row in 0..H {
            let (free, blocked) =
                (word(&self.seen, row), word(&self.blocked, row) & !word(&self.seen, row));
            for (bits, kind) in [(free, CellKind::Free), (blocked, CellKind::Obstacle)] {
                let mut bits = bits;
                while bits != 0 {
                    let col = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    let Some(c) = grid.cell(col, row) else { continue };
                    let now = grid.kind(c);
                    let change = match kind {
                        CellKind::Free => matches!(now, CellKind::Obstacle | CellKind::Unknown),
                        _ => now == CellKind::Unknown,
                    };
                    if change {
                        grid.set_kind(c, kind);
                        changed += 1;
                    }
                }
            }
            let free_now = kind_word(grid, row, CellKind::Free);
            let blocked_now = kind_word(grid, row, CellKind::Obstacle);
            if let (Some(f), Some(b)) = (self.seen.get_mut(row), self.blocked.get_mut(row)) {
                *f |= free_now;
                *b = (*b | blocked_now) & !*f;
            }
        }
        changed
    }

    /// Adds transducer `k`'s latest reading straight into the memory of what was seen, on
    /// the lattice of the last drawn `grid` (between plans, so a glimpse through a door
    /// while driving past is kept even after the transducer reads the jamb again): its free
    /// sector as seen free, its echo arc as an obstacle. Does nothing before the first plan.
    /// Visits at most the cells of the sector's bounding box.
    pub fn note_reading<const W: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        scan: &Scan<N>,
        k: usize,
    ) {
        const { assert!(W <= 64, "fix: the planner's row masks hold at most 64 grid columns") };
        if self.seen_origin.is_none() {
            return;
        }
        let (Some(s), Some(axis), Some(o)) = (scan.sample(k), scan.axis_rad(k), scan.origin(k))
        else {
            return;
        };
        let cell = grid.cell_m();
        let half = scan.half_beam_rad();
        let shy = 0.75 * cell;
        let (free_r, echo) = match s.reading {
            crate::drivers::sonar::Reading::Range(r) => {
                (r - shy, (r <= scan.range_m()).then_some(r))
            }
            crate::drivers::sonar::Reading::NoEcho => (scan.range_m(), None),
            crate::drivers::sonar::Reading::Invalid => return,
        };
        let apex = s.pose.position;
        let radius = free_r + scan.mount_radius_m();
        // Bounding box of the sector: apex, both edge ends and the axis end.
        let mut lo = apex;
        let mut hi = apex;
        for a in [axis - half, axis, axis + half] {
            let p = apex + unit(a) * radius.max(0.0);
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
        let (cols, rows) = grid.box_cells(lo, hi);
        let cos_half = libm::cosf(half);
        let u = unit(axis);
        if radius > 0.0 {
            for row in rows {
                let mut bits = 0u64;
                for col in cols.clone() {
                    let Some(c) = grid.cell(col, row) else { continue };
                    let d = grid.centre(c) - apex;
                    let d2 = d.dot(&d);
                    if d2 <= radius * radius && d.dot(&u) >= cos_half * libm::sqrtf(d2) {
                        bits |= 1u64 << (col % 64);
                    }
                }
                if let (Some(f), Some(b)) = (self.seen.get_mut(row), self.blocked.get_mut(row)) {
                    *f |= bits;
                    *b &= !bits;
                }
            }
        }
        // The echo arc, sampled every half cell, where not seen free.
        if let Some(r) = echo {
            let steps = steps_along(2.0 * half * r, 0.5 * cell, MAX_RAY_STEPS).max(1);
            for i in 0..=steps {
                let a = axis - half + 2.0 * half * (i as f32 / steps as f32);
                let Some(c) = grid.cell_at(o + unit(a) * r) else { continue };
                if bit(&self.seen, c) {
                    continue;
                }
                if let Some(b) = self.blocked.get_mut(c.row()) {
                    *b |= 1u64 << (c.col() % 64);
                }
            }
        }
    }

    /// Whether `c` is reachable from q_s.
    pub fn is_reachable(&self, c: Cell) -> bool {
        bit(&self.reach, c)
    }

    /// Whether `c` is reachable and clear of unknown space by δ + margin.
    pub fn is_interior(&self, c: Cell) -> bool {
        bit(&self.interior, c)
    }

    /// Whether `c` is on the reachable, pulled-back free edge.
    pub fn is_band(&self, c: Cell) -> bool {
        bit(&self.band, c)
    }

    /// Whether some beam saw `c` free, now or earlier (before inflation).
    pub fn is_sensed(&self, c: Cell) -> bool {
        bit(&self.seen, c)
    }

    /// Reachable cells.
    pub fn reach_count(&self) -> u32 {
        self.reach.iter().map(|w| w.count_ones()).sum()
    }

    /// Band cells.
    pub fn band_count(&self) -> u32 {
        self.band.iter().map(|w| w.count_ones()).sum()
    }

    /// Flood-fills the free cells of `grid` from `seed` into the reach mask, then derives the
    /// interior (reach less cells within `pull_cells` of unknown space or the grid edge) and
    /// the band (interior cells within `pull_cells + 1`).
    pub fn build<const W: usize>(&mut self, grid: &LocalGrid<W, H>, seed: Cell, pull_cells: usize) {
        const { assert!(W <= 64, "fix: the planner's row masks hold at most 64 grid columns") };
        let full = full_row::<W>();
        // Free (and fixed) cells, borrowed into `interior` as scratch.
        for (row, w) in self.interior.iter_mut().enumerate() {
            *w = kind_word(grid, row, CellKind::Free) | kind_word(grid, row, CellKind::Fixed);
        }
        flood::<H>(&self.interior, &mut self.reach, seed);
        // Optimistic reach: cells seen free and not next to a sensed obstacle, i.e. without
        // the inflation — where a passage too tight to trust might still lead.
        let mut opt_free = self.blocked;
        grow8::<H>(&mut opt_free, full);
        for (o, s) in opt_free.iter_mut().zip(self.seen.iter()) {
            *o = *s & !*o;
        }
        if let Some(w) = opt_free.get_mut(seed.row()) {
            *w |= 1u64 << (seed.col() % 64);
        }
        flood::<H>(&opt_free, &mut self.probe, seed);
        // Unknown space, grown by `pull_cells` through free cells (band: one more).
        for (row, w) in self.band.iter_mut().enumerate() {
            *w = kind_word(grid, row, CellKind::Unknown);
        }
        for _ in 0..pull_cells {
            dilate::<W, H>(&mut self.band, &self.interior, full);
        }
        // `interior` still holds the free cells; keep them to grow the band once more.
        let mut grown = self.band;
        dilate::<W, H>(&mut grown, &self.interior, full);
        for ((i, b), (r, g)) in self
            .interior
            .iter_mut()
            .zip(self.band.iter_mut())
            .zip(self.reach.iter().zip(grown.iter()))
        {
            *i = *r & !*b;
            *b = *i & *g;
        }
        // Probe cells: optimistically reachable, not really, on the free edge.
        for (row, p) in self.probe.iter_mut().enumerate() {
            *p &=
                !word(&self.reach, row) & word(&grown, row) & kind_word(grid, row, CellKind::Free);
        }
    }

    /// Whether `c` is a probe cell: on the free edge beyond a passage too tight to trust.
    pub fn is_probe(&self, c: Cell) -> bool {
        bit(&self.probe, c)
    }

    /// Interior cells, as (cell) in row order.
    fn cells_of<'a, const W: usize>(
        m: &'a [u64; H],
        grid: &'a LocalGrid<W, H>,
    ) -> impl Iterator<Item = Cell> + 'a {
        m.iter().enumerate().flat_map(move |(row, &w)| {
            let mut bits = w;
            core::iter::from_fn(move || {
                if bits == 0 {
                    return None;
                }
                let col = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                Some((col, row))
            })
            .filter_map(|(col, row)| grid.cell(col, row))
        })
    }
}

/// Flood-fills `free` from `seed` into `out` (row-wise occluded fills, up then down, for at
/// most [`MAX_FILL_PASSES`] passes; a region needing more is under-approximated).
fn flood<const H: usize>(free: &[u64; H], out: &mut [u64; H], seed: Cell) {
    *out = [0; H];
    if let Some(r) = out.get_mut(seed.row()) {
        *r = spread(1u64 << (seed.col() % 64), word(free, seed.row()));
    }
    for _ in 0..MAX_FILL_PASSES {
        let mut changed = false;
        for row in 1..H {
            let below = word(out, row - 1);
            let f = word(free, row);
            let old = word(out, row);
            let new = spread(old | (below & f), f);
            if new != old {
                changed = true;
                if let Some(r) = out.get_mut(row) {
                    *r = new;
                }
            }
        }
        for row in (0..H.saturating_sub(1)).rev() {
            let above = word(out, row + 1);
            let f = word(free, row);
            let old = word(out, row);
            let new = spread(old | (above & f), f);
            if new != old {
                changed = true;
                if let Some(r) = out.get_mut(row) {
                    *r = new;
                }
            }
        }
        if !changed {
            break;
        }
    }
}

/// Grows the set bits of `m` by one cell in all eight directions (nothing from outside).
fn grow8<const H: usize>(m: &mut [u64; H], full: u64) {
    let h = |x: u64| (x | x << 1 | x >> 1) & full;
    let mut prev = 0u64;
    for row in 0..H {
        let cur = word(m, row);
        let next = if row + 1 < H { word(m, row + 1) } else { 0 };
        if let Some(w) = m.get_mut(row) {
            *w = h(prev) | h(cur) | h(next);
        }
        prev = cur;
    }
}

/// Moves row masks by (`dx`, `dy`) cells: what was at (col, row) goes to
/// (col − dx, row − dy); what leaves the grid is dropped.
fn shift<const H: usize>(m: &mut [u64; H], dx: i32, dy: i32, full: u64) {
    let old = *m;
    for (row, w) in m.iter_mut().enumerate() {
        let src = i64::from(dy) + row as i64;
        let word = if (0..H as i64).contains(&src) {
            old.get(src as usize).copied().unwrap_or(0)
        } else {
            0
        };
        *w = match dx {
            d if !(-63..=63).contains(&d) => 0,
            d if d >= 0 => word >> d,
            d => word << (-d),
        } & full;
    }
}

/// Grows the set bits of `m` by one cell in all eight directions, into cells of `open` only
/// (so unknown space behind a wall does not leak through it); outside the grid counts as
/// set (the grid edge is unknown space).
fn dilate<const W: usize, const H: usize>(m: &mut [u64; H], open: &[u64; H], full: u64) {
    let edge = 1u64 | 1u64 << (W.clamp(1, 64) - 1);
    let h = |x: u64| (x | x << 1 | x >> 1 | edge) & full;
    let mut prev = full;
    for row in 0..H {
        let cur = word(m, row);
        let next = if row + 1 < H { word(m, row + 1) } else { full };
        if let Some(w) = m.get_mut(row) {
            *w = cur | ((h(prev) | h(cur) | h(next)) & word(open, row));
        }
        prev = cur;
    }
}

/// A small set of coarse world cells with visit counts, to penalise explored places.
///
/// A visit is counted when the robot enters a coarse cell (driving through counts once;
/// coming back later counts again). When full, the least recently visited entry makes way.
#[derive(Clone, Debug, Default)]
pub struct Visited {
    cells: heapless::Vec<VisitEntry, MAX_VISITED>,
    last: Option<(i16, i16)>,
    clock: u16,
}

/// One coarse cell of [`Visited`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct VisitEntry {
    key: (i16, i16),
    count: u8,
    stamp: u16,
}

impl Visited {
    /// An empty set.
    pub const fn new() -> Self {
        Self { cells: heapless::Vec::new(), last: None, clock: 0 }
    }

    /// Forgets every visit.
    pub fn clear(&mut self) {
        *self = Self::new();
    }

    fn key(p: Vec2, size_m: f32) -> (i16, i16) {
        let q = |x: f32| {
            let v = libm::floorf(x / size_m);
            if v.is_finite() { within(v, i16::MIN as f32, i16::MAX as f32) as i16 } else { 0 }
        };
        (q(p.x), q(p.y))
    }

    /// The robot is at `p`: counts a visit if that is a different coarse cell than the last.
    pub fn visit(&mut self, p: Vec2, size_m: f32) {
        let key = Self::key(p, size_m);
        if self.last != Some(key) {
            self.last = Some(key);
            self.record(p, size_m);
        }
    }

    /// Counts a visit of the coarse cell holding `p` (always).
    pub fn record(&mut self, p: Vec2, size_m: f32) {
        let key = Self::key(p, size_m);
        self.clock = self.clock.wrapping_add(1);
        let stamp = self.clock;
        if let Some(e) = self.cells.iter_mut().find(|e| e.key == key) {
            e.count = e.count.saturating_add(1);
            e.stamp = stamp;
            return;
        }
        let entry = VisitEntry { key, count: 1, stamp };
        if self.cells.is_full() {
            // The least recently visited entry makes way (overwritten in place).
            let age = |e: &VisitEntry| stamp.wrapping_sub(e.stamp);
            let oldest = self.cells.iter().enumerate().max_by_key(|(_, e)| age(e)).map(|(i, _)| i);
            if let Some(slot) = oldest.and_then(|i| self.cells.get_mut(i)) {
                *slot = entry;
            }
            return;
        }
        let _ = self.cells.push(entry);
    }

    /// Visits of the coarse cell holding `p`.
    pub fn visits(&self, p: Vec2, size_m: f32) -> u8 {
        let key = Self::key(p, size_m);
        self.cells.iter().find(|e| e.key == key).map_or(0, |e| e.count)
    }

    /// Whether the segment `from`–`to`, past the coarse cells around `from`, crosses a
    /// visited coarse cell: the robot has already been that way.
    pub fn crossed(&self, from: Vec2, to: Vec2, size_m: f32) -> bool {
        let len = distance(from, to);
        let step = 0.5 * size_m;
        let steps = steps_along(len, step, MAX_RAY_STEPS);
        let home = Self::key(from, size_m);
        let near_home = |k: (i16, i16)| {
            (i32::from(k.0) - i32::from(home.0)).abs() <= 1
                && (i32::from(k.1) - i32::from(home.1)).abs() <= 1
        };
        (1..=steps).any(|i| {
            let p = from + (to - from) * ((i as f32 * step).min(len) / len.max(1e-6));
            !near_home(Self::key(p, size_m)) && self.visits(p, size_m) > 0
        })
    }

    /// Whether `a` and `b` lie in the same coarse cell.
    pub fn same_cell(a: Vec2, b: Vec2, size_m: f32) -> bool {
        Self::key(a, size_m) == Self::key(b, size_m)
    }

    /// Entries in use.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether no visit is recorded.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }
}

/// How much more the visit and dead-end penalties weigh once the planner is stuck.
const STUCK_PENALTY_GAIN: f32 = 3.0;

/// Turns in place to look again at one place, at most.
const MAX_LOOKS: u8 = 2;

/// What [`Planner::choose`] picked.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pick {
    /// Plan toward this q_p.
    Go(Choice),
    /// Turn in place and sense again (a passage to look at more closely).
    Look,
}

/// Which candidate cells [`Planner::best_cell`] looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Set {
    /// The reachable, pulled-back free edge.
    Band,
    /// Any reachable interior cell.
    Interior,
    /// Free-edge cells beyond a passage too tight to trust.
    Probe,
}

/// Where the line of sight leaves the reachable region.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ray {
    /// The farthest interior cell on the reachable stretch from q_s.
    last_interior: Option<Cell>,
    /// How the reachable stretch ended.
    exit: Exit,
}

/// What ends the reachable stretch of the line of sight.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Exit {
    /// Unknown space or the grid edge (Γ'').
    Open,
    /// Inflation only: the ray runs on through sensed-free cells to open space or the aim.
    Squeeze,
    /// A sensed obstacle.
    Obstacle,
    /// The aim itself, reached inside the reachable region.
    Aim,
}

/// The planner's state across plans of one attempt (Steps 2–4 and the progress watch).
#[derive(Clone, Debug)]
pub struct Planner {
    wall_side: Option<Side>,
    visited: Visited,
    plans: u32,
    best_m: f32,
    since_progress: u32,
    since_flip: u32,
    revisiting: bool,
    exhausted: u32,
    enclosed: u32,
    dead_ends: heapless::Deque<Vec2, MAX_DEAD_ENDS>,
    looked_at: Option<Vec2>,
    looks: u8,
    stuck_now: bool,
    returned: bool,
}

impl Default for Planner {
    fn default() -> Self {
        Self::new()
    }
}

impl Planner {
    /// A planner with no history.
    pub const fn new() -> Self {
        Self {
            wall_side: None,
            visited: Visited::new(),
            plans: 0,
            best_m: f32::INFINITY,
            since_progress: 0,
            since_flip: 0,
            revisiting: false,
            exhausted: 0,
            enclosed: 0,
            dead_ends: heapless::Deque::new(),
            looked_at: None,
            looks: 0,
            stuck_now: false,
            returned: false,
        }
    }

    /// Forgets everything (a new attempt).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Starts the progress watch afresh (a new regional goal).
    pub fn reset_progress(&mut self) {
        self.best_m = f32::INFINITY;
        self.since_progress = 0;
        self.exhausted = 0;
        self.wall_side = None;
    }

    /// Plans made in this attempt.
    pub fn plans(&self) -> u32 {
        self.plans
    }

    /// Plans since the distance to the aim last improved.
    pub fn plans_without_progress(&self) -> u32 {
        self.since_progress
    }

    /// The wall end kept (Step 4 note), if any.
    pub fn wall_side(&self) -> Option<Side> {
        self.wall_side
    }

    /// The visited set.
    pub fn visited(&self) -> &Visited {
        &self.visited
    }

    /// Cost of a candidate q_p at `p` aiming at `toward`: the distance plus the visit and
    /// dead-end penalties.
    /// Once stuck the penalties weigh `STUCK_PENALTY_GAIN` times more: explore.
    fn cost(&self, p: Vec2, toward: Vec2, q_s: Vec2, cfg: &Config) -> f32 {
        let gain = if self.stuck_now { STUCK_PENALTY_GAIN } else { 1.0 };
        distance(p, toward)
            + gain
                * (cfg.visit_penalty_m * f32::from(self.visited.visits(p, cfg.visit_cell_m))
                    + if self.near_dead_end(p, q_s, cfg) { 2.0 * cfg.visit_penalty_m } else { 0.0 })
    }

    /// Remembers `p` as a dead end: Step 4 found a wall across the way there (or the
    /// too-close stop fired there).
    pub fn note_dead_end(&mut self, p: Vec2) {
        if self.dead_ends.is_full() {
            let _ = self.dead_ends.pop_front();
        }
        let _ = self.dead_ends.push_back(p);
    }

    /// Whether `p` lies within `dead_end_radius_m` of a remembered dead end that `q_s` is not
    /// at itself (the robot standing at a dead end may still leave along it).
    fn near_dead_end(&self, p: Vec2, q_s: Vec2, cfg: &Config) -> bool {
        let r = cfg.dead_end_radius_m;
        self.dead_ends.iter().any(|&d| distance(d, p) < r && distance(d, q_s) >= r)
    }

    /// Dead ends remembered, oldest first.
    pub fn dead_ends(&self) -> impl Iterator<Item = Vec2> + '_ {
        self.dead_ends.iter().copied()
    }

    /// Counts a visit at `p` (e.g. a target that could not be driven to).
    pub fn penalise(&mut self, p: Vec2, cfg: &Config) {
        self.visited.record(p, cfg.visit_cell_m);
    }

    /// Tells the next plan that its q_s lies where the robot has been before on an earlier
    /// pass (the control loop checks its stored path; coarse cells alone miss a return
    /// half a cell over).
    pub fn note_return(&mut self) {
        self.returned = true;
    }

    /// The robot is at `p` (the control loop calls this as it records the path).
    pub fn visit(&mut self, p: Vec2, cfg: &Config) {
        self.visited.visit(p, cfg.visit_cell_m);
    }

    /// Whether the planner has gone `no_progress_plans` plans without progress.
    pub fn is_stuck(&self, cfg: &Config) -> bool {
        self.since_progress >= cfg.no_progress_plans
    }

    /// Whether the last plan started where plans had started before (oscillating).
    pub fn is_revisiting(&self) -> bool {
        self.revisiting
    }

    /// Draws `scan` into `grid` around `q_s` and builds `masks`; returns the raster report.
    /// If the robot's reachable region is tiny (it stands within δ + margin of something),
    /// the scan is drawn again with half, then no, margin and half the δ.
    pub fn prepare<const W: usize, const H: usize, const N: usize>(
        grid: &mut LocalGrid<W, H>,
        masks: &mut Masks<H>,
        scan: &Scan<N>,
        cfg: &Config,
        q_s: Vec2,
    ) -> RasterReport {
        Self::prepare_with(grid, masks, scan, cfg, q_s, 0.0)
    }

    /// [`prepare`](Self::prepare) with `extra_m` more inflation (after a too-close stop the
    /// next segment keeps the too-close distance, so it does not stop again at once).
    pub fn prepare_with<const W: usize, const H: usize, const N: usize>(
        grid: &mut LocalGrid<W, H>,
        masks: &mut Masks<H>,
        scan: &Scan<N>,
        cfg: &Config,
        q_s: Vec2,
        extra_m: f32,
    ) -> RasterReport {
        let normal = cfg.inflation_m();
        let wide = normal + extra_m.max(0.0);
        let mut report = RasterReport::default();
        for inflation in
            [wide, normal, 0.5 * (normal + cfg.robot_radius_m), 0.5 * cfg.robot_radius_m]
        {
            report = draw(scan, q_s, cfg.robot_radius_m, grid);
            masks.remember(grid);
            finish(grid, q_s, inflation, &mut report);
            let Some(seed) = grid.cell_at(q_s) else { break };
            masks.build(grid, seed, pull_cells(cfg));
            if masks.reach_count() >= MIN_REACH_CELLS {
                break;
            }
        }
        report
    }

    /// Steps 2–4: decides the next local problem from q_s toward `aim` on a grid already
    /// [`prepare`](Self::prepare)d. `aim_tolerance_m` is how near counts as arrived.
    #[allow(clippy::too_many_arguments)]
    pub fn decide<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        scan: &Scan<N>,
        cfg: &Config,
        q_s: Vec2,
        aim: Vec2,
        aim_tolerance_m: f32,
    ) -> Decision {
        let d_aim = distance(q_s, aim);
        if d_aim <= aim_tolerance_m {
            return Decision::Arrived;
        }
        let stuck = match self.account(cfg, d_aim, q_s) {
            Ok(stuck) => stuck,
            Err(verdict) => return verdict,
        };
        let choice = match self.choose(grid, masks, scan, cfg, q_s, aim, stuck) {
            Some(Pick::Look) => {
                log::info!("planner: a passage too tight to trust from here; looking again");
                return Decision::Rotate(PI / scan.len().max(1) as f32);
            }
            Some(Pick::Go(c)) => Some(c),
            None => None,
        };
        self.visited.visit(q_s, cfg.visit_cell_m);
        // Every exit explored: plan after plan without progress toward places already
        // driven through.
        let known = choice.is_some_and(|c| {
            self.visited.visits(c.target, cfg.visit_cell_m) > 0
                && !Visited::same_cell(c.target, q_s, cfg.visit_cell_m)
        });
        if known && self.since_progress > 0 {
            self.exhausted = self.exhausted.saturating_add(1);
        } else {
            self.exhausted = 0;
        }
        if self.exhausted >= cfg.no_progress_plans {
            log::warn!(
                "planner: {} plans in a row back to explored places without progress: unreachable",
                self.exhausted
            );
            return Decision::Unreachable;
        }
        match choice {
            Some(c) => {
                self.enclosed = 0;
                // The wall note: keep the side until the way toward the goal opens.
                if matches!(c.case, PlanCase::Goal | PlanCase::LineOfSight) {
                    self.wall_side = None;
                }
                Decision::Plan(c)
            }
            None => {
                self.enclosed = self.enclosed.saturating_add(1);
                if self.enclosed >= MAX_ENCLOSED_PLANS {
                    log::warn!(
                        "planner: no reachable exit in {} views: unreachable",
                        self.enclosed
                    );
                    Decision::Unreachable
                } else {
                    // Half the transducer spacing: the next view's beams fall between these.
                    Decision::Rotate(PI / scan.len().max(1) as f32)
                }
            }
        }
    }

    /// Counts a plan from `q_s` and watches progress toward an aim `d_aim` away:
    /// `Ok(stuck)`, or the verdict [`Decision::Unreachable`] when a bound is hit. Stuck is
    /// `no_progress_plans` plans without progress *and* starting where plans started before.
    fn account(&mut self, cfg: &Config, d_aim: f32, q_s: Vec2) -> Result<bool, Decision> {
        // Driving through counts one visit; a second means the robot came back (or the
        // caller knows it from the stored path, `note_return`).
        self.revisiting = self.returned || self.visited.visits(q_s, cfg.visit_cell_m) >= 2;
        self.returned = false;
        self.plans = self.plans.saturating_add(1);
        if self.plans > cfg.max_plans {
            log::warn!("planner: {} plans without reaching the goal: unreachable", cfg.max_plans);
            return Err(Decision::Unreachable);
        }
        if d_aim < self.best_m - cfg.progress_m {
            self.best_m = d_aim;
            self.since_progress = 0;
        } else {
            self.since_progress = self.since_progress.saturating_add(1);
        }
        if self.since_progress >= cfg.give_up_plans {
            log::warn!(
                "planner: {} plans without getting nearer than {:.2} m: unreachable",
                self.since_progress,
                self.best_m
            );
            return Err(Decision::Unreachable);
        }
        let stuck = self.is_stuck(cfg) && self.revisiting;
        self.stuck_now = stuck;
        if stuck && self.since_flip >= cfg.no_progress_plans {
            self.since_flip = 0;
            self.wall_side = self.wall_side.map(Side::flip);
            log::warn!(
                "planner: no progress for {} plans; wall side now {:?}",
                self.since_progress,
                self.wall_side
            );
        } else {
            self.since_flip = self.since_flip.saturating_add(1);
        }
        Ok(stuck)
    }

    /// §2.3 case 4: on a grid already [`prepare`](Self::prepare)d, makes the corridor
    /// `from`–`to` the whole of Ω_s and plans to its far end. `None` (nothing counted) if
    /// q_s is off the corridor or its end is not reachable in it (say, a newly sensed
    /// obstacle blocks it): the caller then prepares again and [`decide`](Self::decide)s.
    #[allow(clippy::too_many_arguments)]
    pub fn decide_corridor<const W: usize, const H: usize>(
        &mut self,
        grid: &mut LocalGrid<W, H>,
        masks: &mut Masks<H>,
        cfg: &Config,
        q_s: Vec2,
        from: Vec2,
        to: Vec2,
        aim_tolerance_m: f32,
    ) -> Option<Decision> {
        let d_aim = distance(q_s, to);
        if d_aim <= aim_tolerance_m {
            return Some(Decision::Arrived);
        }
        let half = cfg.corridor_half_width_m;
        if point_segment_distance(q_s, from, to) > half {
            return None;
        }
        apply_corridor(grid, from, to, half);
        let seed = grid.cell_at(q_s)?;
        grid.set_kind(seed, CellKind::Free);
        masks.build(grid, seed, 0);
        let target = corridor_target(grid, from, to)?;
        let cell = grid.cell_at(target)?;
        if !masks.is_reachable(cell) || distance(target, q_s) < cfg.min_segment_m.min(d_aim) {
            return None;
        }
        if let Err(verdict) = self.account(cfg, d_aim, q_s) {
            return Some(verdict);
        }
        self.visited.visit(q_s, cfg.visit_cell_m);
        self.enclosed = 0;
        self.wall_side = None;
        let case = PlanCase::Corridor;
        Some(Decision::Plan(Choice { target, cell, case, side: None }))
    }

    /// The case analysis of Steps 2–4 (see the module docs).
    #[allow(clippy::too_many_arguments)]
    fn choose<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        scan: &Scan<N>,
        cfg: &Config,
        q_s: Vec2,
        aim: Vec2,
        stuck: bool,
    ) -> Option<Pick> {
        let go = |c: Choice| Some(Pick::Go(c));
        // Step 3, last segment: the aim is reachable.
        if let Some(c) = grid.cell_at(aim) {
            if masks.is_reachable(c) {
                return go(Choice { target: aim, cell: c, case: PlanCase::Goal, side: None });
            }
        }
        let squeeze_m = 2.0 * cfg.inflation_m() + 2.0 * cfg.cell_m;
        let ray = line_of_sight(grid, masks, q_s, aim, squeeze_m);
        // Step 3: along the line of sight to Γ'' (or up to a squeeze). A line of sight into
        // open space the robot has already been in (it looked open from here before, and led
        // back) gives way to the detour search; a squeeze only once the planner is stuck.
        let far_obstacle = ray.exit == Exit::Obstacle
            && ray
                .last_interior
                .is_some_and(|c| distance(grid.centre(c), q_s) >= cfg.los_to_obstacle_m);
        if far_obstacle || matches!(ray.exit, Exit::Open | Exit::Squeeze | Exit::Aim) {
            if let Some(c) = ray.last_interior {
                let p = grid.centre(c);
                let been = self.visited.crossed(q_s, p, cfg.visit_cell_m)
                    || self.near_dead_end(p, q_s, cfg);
                let refuse = match ray.exit {
                    Exit::Squeeze => stuck && been,
                    _ => been,
                };
                if distance(p, q_s) >= cfg.min_segment_m && !refuse {
                    let case = if ray.exit == Exit::Squeeze {
                        PlanCase::Squeeze
                    } else {
                        PlanCase::LineOfSight
                    };
                    return go(Choice { target: p, cell: c, case, side: None });
                }
                // At the squeeze already: look again with the beams shifted.
                if ray.exit == Exit::Squeeze && !refuse && self.may_look(q_s, cfg) {
                    return Some(Pick::Look);
                }
            }
        }
        let u = unit(angle_of(aim - q_s));
        let projected = q_s + u * distance(q_s, aim).min(scan.range_m());
        // A free edge beyond a passage too tight to trust (reachable only without the
        // inflation), and the reachable cell nearest it: where to look from close by.
        let probe =
            self.best_cell(grid, masks, cfg, q_s, projected, Set::Probe, None).and_then(|p| {
                let gate = grid.centre(p);
                self.best_cell(grid, masks, cfg, q_s, gate, Set::Interior, None)
                    .map(|c| (grid.centre(p), gate, c))
            });
        let squeeze = |this: &mut Self, alternative: Option<Vec2>| {
            this.squeeze_pick(grid, cfg, q_s, projected, probe, alternative, stuck)
        };
        // Step 2a → Step 4: a wall across the way.
        if ray.exit == Exit::Obstacle && is_wall(scan, q_s, aim, cfg) {
            let side_before = self.wall_side;
            if let Some(c) = self.wall_choice(grid, masks, scan, cfg, q_s, aim) {
                if let Some(pick) = squeeze(self, Some(c.target)) {
                    self.wall_side = side_before;
                    return Some(pick);
                }
                return go(c);
            }
        }
        // Step 3 with the line of sight blocked: the reachable free edge nearest it.
        let side = self.wall_side.map(|s| (s, u));
        let normal = self.best_cell(grid, masks, cfg, q_s, projected, Set::Band, side);
        if let Some(pick) = squeeze(self, normal.map(|c| grid.centre(c))) {
            return Some(pick);
        }
        normal.map(|c| {
            Pick::Go(Choice { target: grid.centre(c), cell: c, case: PlanCase::Detour, side: None })
        })
    }

    /// Drive up to a passage too tight to trust (or, standing at it already, look again
    /// with the beams shifted) when its far side `probe` is much nearer the projection than
    /// the `alternative` q_p.
    #[allow(clippy::too_many_arguments)]
    fn squeeze_pick<const W: usize, const H: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        cfg: &Config,
        q_s: Vec2,
        projected: Vec2,
        probe: Option<(Vec2, Vec2, Cell)>,
        alternative: Option<Vec2>,
        stuck: bool,
    ) -> Option<Pick> {
        let (far, gate, c) = probe?;
        let cost = |p: Vec2| self.cost(p, projected, q_s, cfg);
        if alternative.is_some_and(|a| cost(far) + 2.0 * cfg.min_segment_m >= cost(a)) {
            return None;
        }
        let near = grid.centre(c);
        if distance(q_s, gate) <= distance(near, gate) + cfg.cell_m {
            return self.may_look(q_s, cfg).then_some(Pick::Look);
        }
        if stuck && self.near_dead_end(near, q_s, cfg) {
            return None;
        }
        Some(Pick::Go(Choice { target: near, cell: c, case: PlanCase::Squeeze, side: None }))
    }

    /// Whether the robot may turn in place to look again from `q_s` (twice per place).
    fn may_look(&mut self, q_s: Vec2, cfg: &Config) -> bool {
        match self.looked_at {
            Some(p) if distance(p, q_s) < cfg.min_segment_m => {
                if self.looks >= MAX_LOOKS {
                    return false;
                }
                self.looks += 1;
            }
            _ => {
                self.looked_at = Some(q_s);
                self.looks = 1;
            }
        }
        true
    }

    /// Step 4: the α/β rule, keeping the side along a wall.
    fn wall_choice<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        scan: &Scan<N>,
        cfg: &Config,
        q_s: Vec2,
        aim: Vec2,
    ) -> Option<Choice> {
        let ends = wall_ends(scan, q_s, aim)?;
        let side =
            self.wall_side.unwrap_or(if ends.alpha > ends.beta { Side::Right } else { Side::Left });
        for s in [side, side.flip()] {
            let offset = cfg.wall_offset_factor * cfg.robot_radius_m;
            let t = ends.beyond_at_least(s, q_s, offset, cfg.wall_step_m);
            if let Some(c) = self.best_cell(grid, masks, cfg, q_s, t, Set::Interior, None) {
                self.wall_side = Some(s);
                self.note_dead_end(q_s);
                return Some(Choice {
                    target: grid.centre(c),
                    cell: c,
                    case: PlanCase::Wall,
                    side: Some(s),
                });
            }
        }
        None
    }

    /// The reachable cell (band cells only with `band`, else any interior cell) at least
    /// `min_segment_m` from q_s that minimises distance to `toward` plus the visit penalty;
    /// with `side = Some((s, u))` cells off side `s` of direction `u` from q_s pay one visit
    /// penalty more.
    #[allow(clippy::too_many_arguments)]
    fn best_cell<const W: usize, const H: usize>(
        &self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        cfg: &Config,
        q_s: Vec2,
        toward: Vec2,
        set: Set,
        side: Option<(Side, Vec2)>,
    ) -> Option<Cell> {
        let set = match set {
            Set::Band => &masks.band,
            Set::Interior => &masks.interior,
            Set::Probe => &masks.probe,
        };
        let mut best: Option<(f32, Cell)> = None;
        for c in Masks::<H>::cells_of(set, grid) {
            let p = grid.centre(c);
            if distance(p, q_s) < cfg.min_segment_m {
                continue;
            }
            // The wall side kept is a preference, not a fence: the other side costs extra.
            let off_side = side.is_some_and(|(s, u)| {
                let d = p - q_s;
                (s == Side::Left) != (u.x * d.y - u.y * d.x > 0.0)
            });
            let base = distance(p, toward);
            if best.is_some_and(|(b, _)| base >= b) {
                continue;
            }
            let cost =
                self.cost(p, toward, q_s, cfg) + if off_side { cfg.visit_penalty_m } else { 0.0 };
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((cost, c));
            }
        }
        best.map(|(_, c)| c)
    }
}

/// Cells targets keep from unknown space: ⌈(δ + margin) / cell⌉.
fn pull_cells(cfg: &Config) -> usize {
    let n = libm::ceilf(cfg.inflation_m() / cfg.cell_m);
    if n.is_finite() { within(n, 0.0, 16.0) as usize } else { 0 }
}

/// Walks the line of sight from `q_s` to `aim` in half-cell steps. Past the reachable
/// stretch, a layer of at most `squeeze_m` of obstacle cells followed by free cells (seen
/// free, beyond the inflation) is a squeeze; unknown space right after the layer, or a
/// thicker layer, is an obstacle.
fn line_of_sight<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    masks: &Masks<H>,
    q_s: Vec2,
    aim: Vec2,
    squeeze_m: f32,
) -> Ray {
    let len = distance(q_s, aim);
    let step = 0.5 * grid.cell_m();
    let u = if len > 0.0 { (aim - q_s) / len } else { Vec2::zeros() };
    let steps = steps_along(len, step, MAX_RAY_STEPS);
    let mut ray = Ray { last_interior: None, exit: Exit::Open };
    let mut left_at: Option<f32> = None;
    for i in 0..=steps {
        let t = (step * i as f32).min(len);
        let p = q_s + u * t;
        let Some(c) = grid.cell_at(p) else {
            // Off the grid: unknown space, or nothing seen free past an obstacle layer.
            ray.exit = if left_at.is_none() { Exit::Open } else { Exit::Obstacle };
            return ray;
        };
        match left_at {
            None => {
                if masks.is_reachable(c) {
                    if masks.is_interior(c) {
                        ray.last_interior = Some(c);
                    }
                    continue;
                }
                if grid.kind(c) == CellKind::Unknown {
                    ray.exit = Exit::Open;
                    return ray;
                }
                left_at = Some(t);
            }
            Some(t0) => {
                if masks.is_reachable(c) || grid.kind(c) == CellKind::Free {
                    ray.exit = Exit::Squeeze;
                    return ray;
                }
                if grid.kind(c) == CellKind::Unknown || t - t0 > squeeze_m {
                    ray.exit = Exit::Obstacle;
                    return ray;
                }
            }
        }
    }
    ray.exit = if left_at.is_none() { Exit::Aim } else { Exit::Squeeze };
    ray
}

/// Step 2a: every goal-side transducer (axis within ±`wall_half_angle_rad` of the line of
/// sight) that has a valid reading has S_k = 1, and there is at least one.
pub fn is_wall<const N: usize>(scan: &Scan<N>, q_s: Vec2, aim: Vec2, cfg: &Config) -> bool {
    let los = angle_of(aim - q_s);
    let mut flagged = 0;
    for k in 0..scan.len() {
        let (Some(s), Some(axis)) = (scan.sample(k), scan.axis_rad(k)) else { continue };
        if wrap_angle(axis - los).abs() > cfg.wall_half_angle_rad {
            continue;
        }
        match s.reading {
            crate::drivers::sonar::Reading::Invalid => {}
            _ if scan.flag(k) => flagged += 1,
            _ => return false,
        }
    }
    flagged > 0
}

/// The two ends of a wall (Step 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallEnds {
    /// O_1, the last flagged echo counter-clockwise from the line of sight.
    pub o1: Vec2,
    /// O_2, the last flagged echo clockwise from the line of sight.
    pub o2: Vec2,
    /// The echo before O_1 (toward the line of sight), for the wall's direction there.
    pub before_o1: Vec2,
    /// The echo before O_2.
    pub before_o2: Vec2,
    /// α: angle between the line of sight and q_s → O_1, radians.
    pub alpha: f32,
    /// β: angle between the line of sight and q_s → O_2, radians.
    pub beta: f32,
}

impl WallEnds {
    /// The point `offset_m` beyond the end on `side`, along the wall (the direction from the
    /// previous echo to the end), or across the ray to the end if that is degenerate — and
    /// further along that direction if needed to lie at least `min_step_m` from `q_s` (a
    /// wall along the way ends, as sensed, where the beams graze it, often just ahead).
    pub fn beyond_at_least(&self, side: Side, q_s: Vec2, offset_m: f32, min_step_m: f32) -> Vec2 {
        let t = self.beyond(side, q_s, offset_m);
        let end = match side {
            Side::Left => self.o1,
            Side::Right => self.o2,
        };
        let along = t - end;
        let n = norm(along);
        if n < 1e-6 || distance(t, q_s) >= min_step_m {
            return t;
        }
        let dir = along / n;
        let rel = end - q_s;
        let b = rel.dot(&dir);
        let c = rel.dot(&rel) - min_step_m * min_step_m;
        let disc = b * b - c;
        let extra = if disc > 0.0 { -b + libm::sqrtf(disc) } else { offset_m };
        end + dir * extra.max(offset_m)
    }

    /// The point `offset_m` beyond the end on `side`, along the wall (the direction from the
    /// previous echo to the end), or across the ray to the end if that is degenerate.
    pub fn beyond(&self, side: Side, q_s: Vec2, offset_m: f32) -> Vec2 {
        let (end, before, turn) = match side {
            Side::Left => (self.o1, self.before_o1, 1.0),
            Side::Right => (self.o2, self.before_o2, -1.0),
        };
        let ray = end - q_s;
        let tangent = Vec2::new(-ray.y, ray.x) * turn;
        let tn = norm(tangent);
        let tangent = if tn > 1e-6 { tangent / tn } else { Vec2::zeros() };
        let along = end - before;
        let an = norm(along);
        let dir = if an > 1e-3 && along.dot(&tangent) > 0.0 { along / an } else { tangent };
        end + dir * offset_m
    }
}

/// O_1, O_2, α and β: walking from the transducer nearest the line of sight, left and right
/// while S_k = 1. `None` if that transducer has no echo.
pub fn wall_ends<const N: usize>(scan: &Scan<N>, q_s: Vec2, aim: Vec2) -> Option<WallEnds> {
    let n = scan.len();
    let los = angle_of(aim - q_s);
    let k0 = (0..n)
        .filter_map(|k| scan.axis_rad(k).map(|a| (k, wrap_angle(a - los).abs())))
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    if !scan.flag(k0) {
        return None;
    }
    let walk = |dir: usize| {
        let (mut end, mut before) = (k0, k0);
        for step in 1..n {
            let k = (k0 + step * dir) % n;
            if !scan.flag(k) {
                break;
            }
            before = end;
            end = k;
        }
        (end, before)
    };
    let (l, lb) = walk(1);
    let (r, rb) = walk(n - 1);
    let (o1, o2) = (scan.echo_point(l)?, scan.echo_point(r)?);
    let (before_o1, before_o2) = (scan.echo_point(lb)?, scan.echo_point(rb)?);
    let alpha = wrap_angle(angle_of(o1 - q_s) - los).abs();
    let beta = wrap_angle(angle_of(o2 - q_s) - los).abs();
    Some(WallEnds { o1, o2, before_o1, before_o2, alpha, beta })
}

/// Where the main streamline leaves the source q_s: the open cell of lowest potential on
/// the ring two cells around the source cell, reachable in a straight open move from `q_s`.
///
/// Near a point source the field is nearly radial, so streamlines leave q_s in every
/// direction and the sink's pull is a small asymmetry; a trace started at q_s itself can
/// set off the wrong way and loop around Ω_s. The ring minimum is where the flux toward the
/// sink is densest: the start of the direct streamline. `None` if no ring cell qualifies.
pub fn streamline_exit<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    q_s: Vec2,
) -> Option<Vec2> {
    const RING: isize = 2;
    let s = grid.cell_at(q_s)?;
    let (c0, r0) = (s.col() as isize, s.row() as isize);
    let mut best: Option<(f32, Vec2)> = None;
    for dr in -RING..=RING {
        for dc in -RING..=RING {
            if dr.abs().max(dc.abs()) != RING {
                continue;
            }
            let (Ok(col), Ok(row)) = (usize::try_from(c0 + dc), usize::try_from(r0 + dr)) else {
                continue;
            };
            let Some(c) = grid.cell(col, row) else { continue };
            if grid.kind(c).is_wall() {
                continue;
            }
            let p = grid.centre(c);
            // The straight move there must stay in open cells.
            let open = (1..8).all(|i| {
                let q = q_s + (p - q_s) * (i as f32 / 8.0);
                grid.cell_at(q).is_some_and(|x| !grid.kind(x).is_wall())
            });
            let v = grid.potential(c);
            if open && best.is_none_or(|(b, _)| v < b) {
                best = Some((v, p));
            }
        }
    }
    best.map(|(_, p)| p)
}

/// §2.3 case 4: makes the corridor of `half_width_m` around segment `from`–`to` the whole of
/// Ω_s: its cells free unless sensed as obstacles, every other cell unknown. Returns the free
/// cells.
pub fn apply_corridor<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    from: Vec2,
    to: Vec2,
    half_width_m: f32,
) -> usize {
    let mut free = 0;
    for row in 0..H {
        for col in 0..W {
            let Some(c) = grid.cell(col, row) else { continue };
            let inside = point_segment_distance(grid.centre(c), from, to) <= half_width_m;
            let k = grid.kind(c);
            if inside && k != CellKind::Obstacle {
                grid.set_kind(c, CellKind::Free);
                free += 1;
            } else if !inside {
                grid.set_kind(c, CellKind::Unknown);
            }
        }
    }
    free
}

/// The far end of the corridor `from`–`to` as seen in `grid`: `to` if it lies two cells
/// inside the grid, else the last point of the segment that does.
pub fn corridor_target<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    from: Vec2,
    to: Vec2,
) -> Option<Vec2> {
    let margin = 2.0 * grid.cell_m();
    let lo = grid.origin() + Vec2::new(margin, margin);
    let hi =
        grid.origin() + Vec2::new(W as f32, H as f32) * grid.cell_m() - Vec2::new(margin, margin);
    let inside = |p: Vec2| p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y;
    let len = distance(from, to);
    let step = 0.5 * grid.cell_m();
    let steps = steps_along(len, step, MAX_RAY_STEPS);
    let u = if len > 0.0 { (to - from) / len } else { Vec2::zeros() };
    // From the far end back, the first point inside the grid.
    (0..=steps).map(|i| to - u * (step * i as f32).min(len)).find(|&p| inside(p))
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::drivers::sonar::Reading;
    use crate::geometry::Pose;
    use crate::sensing::Scan;
    use crate::sensing::tests::{Seg, boxed, scan_of};
    use std::vec::Vec;

    type Grid = LocalGrid<64, 64>;

    fn setup(world: &[Seg], pose: Pose) -> (Config, Scan, Grid, Masks<64>) {
        let cfg = Config::default();
        let scan = scan_of(&cfg, pose, world);
        let mut grid = Grid::new(cfg.cell_m).unwrap();
        let mut masks = Masks::new();
        Planner::prepare(&mut grid, &mut masks, &scan, &cfg, pose.position);
        (cfg, scan, grid, masks)
    }

    fn decide(
        p: &mut Planner,
        world: &[Seg],
        pose: Pose,
        goal: Vec2,
    ) -> (Decision, Grid, Masks<64>) {
        let (cfg, scan, grid, masks) = setup(world, pose);
        let d = p.decide(&grid, &masks, &scan, &cfg, pose.position, goal, cfg.goal_tolerance_m);
        (d, grid, masks)
    }

    fn plan(d: Decision) -> Choice {
        match d {
            Decision::Plan(c) => c,
            other => panic!("expected a plan, got {other:?}"),
        }
    }

    /// Bounds of a room large enough to leave the sonar range open.
    fn room() -> Vec<Seg> {
        boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0))
    }

    #[test]
    fn readings_between_plans_are_remembered() {
        // A corridor wall with a gap; the robot glimpses through the gap while driving past,
        // then plans from where the gap is out of view: the glimpse is still free.
        let mut world = room();
        world.push(Seg(Vec2::new(1.0, -5.0), Vec2::new(1.0, 0.5)));
        world.push(Seg(Vec2::new(1.0, 1.5), Vec2::new(1.0, 5.0)));
        let cfg = Config::default();
        let mut grid = Grid::new(cfg.cell_m).unwrap();
        let mut masks = Masks::new();
        let start = Pose::new(0.0, -1.0, core::f32::consts::FRAC_PI_2);
        let scan = scan_of(&cfg, start, &world);
        Planner::prepare(&mut grid, &mut masks, &scan, &cfg, start.position);
        let beyond = Vec2::new(2.0, 1.0);
        assert_ne!(grid.kind(grid.cell_at(beyond).unwrap()), CellKind::Free);
        // Driving past the gap: transducer 12 faces +x from heading +y.
        let passing = Pose::new(0.0, 1.0, core::f32::consts::FRAC_PI_2);
        let mut glimpse = scan.clone();
        glimpse.update(12, crate::sensing::tests::sonar(&cfg, passing, 12, &world), passing, 1);
        assert_eq!(glimpse.sample(12).unwrap().reading, Reading::NoEcho);
        masks.note_reading(&grid, &glimpse, 12);
        // Back below the gap, the latest readings see only the wall.
        let later = Pose::new(0.0, -0.5, core::f32::consts::FRAC_PI_2);
        let scan = scan_of(&cfg, later, &world);
        Planner::prepare(&mut grid, &mut masks, &scan, &cfg, later.position);
        assert_eq!(grid.kind(grid.cell_at(beyond).unwrap()), CellKind::Free);
    }

    #[test]
    fn spread_fills_runs_containing_the_seed() {
        let free = 0b0111_0110u64;
        assert_eq!(spread(0b0000_0100, free), 0b0000_0110);
        assert_eq!(spread(0b0010_0000, free), 0b0111_0000);
        assert_eq!(spread(0b1000_0000, free), 0);
        assert_eq!(spread(1, u64::MAX), u64::MAX);
    }

    #[test]
    fn flood_fill_follows_a_winding_free_path_only() {
        let mut grid = LocalGrid::<16, 16>::new(0.1).unwrap();
        // An S-shaped corridor: row 2 cols 1..14, col 14 rows 2..8, row 8 cols 1..14.
        for col in 1..15 {
            grid.set_kind(grid.cell(col, 2).unwrap(), CellKind::Free);
            grid.set_kind(grid.cell(col, 8).unwrap(), CellKind::Free);
        }
        for row in 2..9 {
            grid.set_kind(grid.cell(14, row).unwrap(), CellKind::Free);
        }
        grid.set_kind(grid.cell(5, 12).unwrap(), CellKind::Free); // an island
        let mut m = Masks::<16>::new();
        m.build(&grid, grid.cell(1, 2).unwrap(), 0);
        assert!(m.is_reachable(grid.cell(1, 8).unwrap()));
        assert!(!m.is_reachable(grid.cell(5, 12).unwrap()));
        assert_eq!(m.reach_count(), 14 + 14 + 5);
    }

    #[test]
    fn step3_places_target_on_the_line_of_sight() {
        let mut p = Planner::new();
        let pose = Pose::new(0.0, 0.0, 0.3);
        let goal = Vec2::new(10.0, 5.0);
        let (d, grid, masks) = decide(&mut p, &room(), pose, goal);
        let c = plan(d);
        assert_eq!(c.case, PlanCase::LineOfSight);
        let u = (goal - pose.position).normalize();
        let off = (c.target - pose.position).perp(&u).abs();
        assert!(off < 0.1, "q_p {:?} is {off} m off the line of sight", c.target);
        // On the pulled-back edge of the sensed region: about ε + mount − (δ + margin) away.
        let r = distance(c.target, pose.position);
        assert!(r > 2.6 && r < 3.2, "{r}");
        assert!(masks.is_interior(c.cell) && grid.kind(c.cell) == CellKind::Free);
    }

    #[test]
    fn goal_in_the_sensed_free_region_is_the_target() {
        let mut p = Planner::new();
        let goal = Vec2::new(1.5, 1.0);
        let c = plan(decide(&mut p, &room(), Pose::new(0.0, 0.0, 0.0), goal).0);
        assert_eq!(c.case, PlanCase::Goal);
        assert_eq!(c.target, goal);
        // Within tolerance: arrived (Step 5).
        let (d, ..) = decide(&mut p, &room(), Pose::new(1.45, 1.0, 0.0), goal);
        assert_eq!(d, Decision::Arrived);
    }

    #[test]
    fn step4_alpha_beta_picks_the_nearer_end_and_offsets_2_delta() {
        // A 4 m wall 1.2 m ahead, off-centre: its right (−y) end is nearer the line of sight.
        let mut world = room();
        let (a, b) = (Vec2::new(1.2, -0.9), Vec2::new(1.2, 3.1));
        world.push(Seg(a, b));
        let pose = Pose::new(0.0, 0.0, 0.0);
        let goal = Vec2::new(8.0, 0.0);
        let (cfg, scan, grid, masks) = setup(&world, pose);
        assert!(is_wall(&scan, pose.position, goal, &cfg));
        let ends = wall_ends(&scan, pose.position, goal).unwrap();
        assert!(ends.alpha > ends.beta, "α {} β {}", ends.alpha, ends.beta);
        let mut p = Planner::new();
        let c = plan(p.decide(&grid, &masks, &scan, &cfg, pose.position, goal, 0.15));
        assert_eq!(c.case, PlanCase::Wall);
        assert_eq!(c.side, Some(Side::Right));
        // 2δ beyond O_2 along the wall, then the nearest reachable interior cell.
        let t = ends.beyond(Side::Right, pose.position, 0.4);
        assert!(distance(t, ends.o2) > 0.39 && distance(t, ends.o2) < 0.41);
        assert!(t.y < ends.o2.y, "beyond O_2 means further clockwise");
        assert!(distance(c.target, t) < 0.6, "q_p {:?} far from {t:?}", c.target);
        assert!(c.target.y < 0.0);
    }

    #[test]
    fn wall_following_keeps_its_side() {
        // A wall longer than ε across the way, the goal straight behind it.
        let mut world = room();
        world.push(Seg(Vec2::new(1.5, -10.0), Vec2::new(1.5, 10.0)));
        let goal = Vec2::new(6.0, 0.0);
        let mut p = Planner::new();
        let first = plan(decide(&mut p, &world, Pose::new(0.0, 0.0, 0.0), goal).0);
        assert_eq!(first.case, PlanCase::Wall);
        let side = first.side.unwrap();
        // Step along; the next plans keep going the same way along the wall.
        let mut at = first.target;
        for _ in 0..3 {
            let c = plan(decide(&mut p, &world, Pose::new(at.x, at.y, 0.0), goal).0);
            if c.case != PlanCase::Wall {
                break;
            }
            assert_eq!(c.side, Some(side));
            let dy = c.target.y - at.y;
            match side {
                Side::Left => assert!(dy > 0.3, "moved {dy} along the wall"),
                Side::Right => assert!(dy < -0.3, "moved {dy} along the wall"),
            }
            at = c.target;
        }
    }

    #[test]
    fn a_post_in_the_way_is_a_detour_not_a_wall() {
        let mut world = room();
        world.extend(boxed(Vec2::new(1.2, -0.2), Vec2::new(1.6, 0.2)));
        let goal = Vec2::new(8.0, 0.0);
        let (cfg, scan, ..) = setup(&world, Pose::new(0.0, 0.0, 0.0));
        assert!(!is_wall(&scan, Vec2::zeros(), goal, &cfg));
        let mut p = Planner::new();
        let c = plan(decide(&mut p, &world, Pose::new(0.0, 0.0, 0.0), goal).0);
        assert_eq!(c.case, PlanCase::Detour);
        assert!(c.target.y.abs() > 0.3, "q_p {:?} must pass the post", c.target);
        assert!(c.target.x > 1.6);
    }

    #[test]
    fn passage_just_wider_than_the_robot_stays_open() {
        // A wall across the way with a 0.8 m gap (2δ + 0.4) straight ahead, seen from 0.6 m.
        let mut world = room();
        world.push(Seg(Vec2::new(0.6, -6.0), Vec2::new(0.6, -0.4)));
        world.push(Seg(Vec2::new(0.6, 0.4), Vec2::new(0.6, 6.0)));
        let pose = Pose::new(0.0, 0.0, 0.0);
        let (_, _, grid, masks) = setup(&world, pose);
        let beyond = grid.cell_at(Vec2::new(1.5, 0.0)).unwrap();
        assert!(masks.is_reachable(beyond), "the passage is closed in C-space");
        // And from 1.4 m, where it looks like a squeeze, the planner drives up to it.
        let mut p = Planner::new();
        let far = Pose::new(-0.8, 0.0, 0.0);
        let c = plan(decide(&mut p, &world, far, Vec2::new(5.0, 0.0)).0);
        assert!(matches!(c.case, PlanCase::LineOfSight | PlanCase::Squeeze), "{c:?}");
        assert!(c.target.x > -0.3 && c.target.y.abs() < 0.15, "{c:?}");
    }

    #[test]
    fn unreachable_is_reached_in_bounded_plans_when_boxed_in() {
        // The robot in a closed 2 m box, the goal outside.
        let world = boxed(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0));
        let goal = Vec2::new(5.0, 0.0);
        let cfg = Config::default();
        let mut p = Planner::new();
        let mut heading = 0.0;
        let mut plans = 0;
        let end = loop {
            plans += 1;
            assert!(plans <= 60, "no verdict in 60 plans");
            let pose = Pose::new(0.0, 0.0, heading);
            let (d, ..) = decide(&mut p, &world, pose, goal);
            match d {
                Decision::Rotate(a) => heading += a,
                Decision::Plan(c) => assert!(distance(c.target, Vec2::zeros()) < 1.0),
                other => break other,
            }
        };
        assert_eq!(end, Decision::Unreachable);
        assert!(plans <= cfg.give_up_plans as usize + 1);
    }

    #[test]
    fn no_progress_ends_unreachable_within_give_up_plans() {
        // An enclosed goal: the robot keeps seeing the box and never gets nearer.
        let mut world = room();
        world.extend(boxed(Vec2::new(2.0, -1.0), Vec2::new(4.0, 1.0)));
        let goal = Vec2::new(3.0, 0.0);
        let cfg = Config::default();
        let mut p = Planner::new();
        let mut verdict = None;
        for i in 0..cfg.give_up_plans + 2 {
            let (d, ..) = decide(&mut p, &world, Pose::new(0.5, 0.0, 0.0), goal);
            if d == Decision::Unreachable {
                verdict = Some(i);
                break;
            }
        }
        assert_eq!(verdict, Some(cfg.give_up_plans));
    }

    #[test]
    fn visited_penalty_moves_detours_elsewhere() {
        let mut world = room();
        world.extend(boxed(Vec2::new(1.2, -0.2), Vec2::new(1.6, 0.2)));
        let goal = Vec2::new(8.0, 0.0);
        let (cfg, scan, grid, masks) = setup(&world, Pose::new(0.0, 0.0, 0.0));
        let mut p = Planner::new();
        let first = plan(p.decide(&grid, &masks, &scan, &cfg, Vec2::zeros(), goal, 0.15));
        for _ in 0..3 {
            p.penalise(first.target, &cfg);
        }
        let second = plan(p.decide(&grid, &masks, &scan, &cfg, Vec2::zeros(), goal, 0.15));
        assert!(distance(first.target, second.target) > cfg.visit_cell_m * 0.5);
    }

    #[test]
    fn dead_ends_steer_detours_away() {
        let mut world = room();
        world.extend(boxed(Vec2::new(1.2, -0.2), Vec2::new(1.6, 0.2)));
        let goal = Vec2::new(8.0, 0.0);
        let (cfg, scan, grid, masks) = setup(&world, Pose::new(0.0, 0.0, 0.0));
        let mut p = Planner::new();
        let first = plan(p.decide(&grid, &masks, &scan, &cfg, Vec2::zeros(), goal, 0.15));
        assert_eq!(first.case, PlanCase::Detour);
        // Something walled the way there before: the next detour goes elsewhere.
        let mut q = Planner::new();
        q.note_dead_end(first.target);
        let second = plan(q.decide(&grid, &masks, &scan, &cfg, Vec2::zeros(), goal, 0.15));
        assert!(distance(second.target, first.target) > cfg.dead_end_radius_m, "{second:?}");
        assert_eq!(q.dead_ends().count(), 1);
    }

    #[test]
    fn at_a_squeeze_the_planner_looks_again_at_most_twice() {
        let cfg = Config::default();
        let mut p = Planner::new();
        assert!(p.may_look(Vec2::zeros(), &cfg));
        assert!(p.may_look(Vec2::new(0.05, 0.0), &cfg));
        assert!(!p.may_look(Vec2::new(0.1, 0.0), &cfg), "a third look at the same place");
        assert!(p.may_look(Vec2::new(2.0, 0.0), &cfg), "a new place");
    }

    #[test]
    fn visited_set_is_bounded() {
        let mut v = Visited::new();
        for i in 0..(MAX_VISITED as i32 + 10) {
            v.record(Vec2::new(i as f32, 0.0), 1.0);
        }
        assert_eq!(v.len(), MAX_VISITED);
        // The oldest went first; the newest is kept.
        assert_eq!(v.visits(Vec2::new(0.5, 0.5), 1.0), 0);
        assert_eq!(v.visits(Vec2::new(MAX_VISITED as f32 + 9.5, 0.5), 1.0), 1);
        // Driving through a cell counts once; coming back counts again.
        let mut w = Visited::new();
        for x in [0.1, 0.2, 0.3, 1.5, 0.4] {
            w.visit(Vec2::new(x, 0.0), 1.0);
        }
        assert_eq!(w.visits(Vec2::new(0.0, 0.0), 1.0), 2);
    }

    #[test]
    fn corridor_is_the_whole_domain() {
        let mut grid = Grid::new(0.1).unwrap();
        grid.recentre(Vec2::zeros());
        for row in 0..64 {
            for col in 0..64 {
                let c = grid.cell(col, row).unwrap();
                grid.set_kind(c, CellKind::Free);
            }
        }
        let obstacle = grid.cell_at(Vec2::new(1.0, 0.0)).unwrap();
        grid.set_kind(obstacle, CellKind::Obstacle);
        let free = apply_corridor(&mut grid, Vec2::zeros(), Vec2::new(2.0, 0.0), 0.15);
        assert!(free > 40 && free < 100, "{free}");
        assert_eq!(grid.kind(obstacle), CellKind::Obstacle, "sensed obstacles stay");
        assert_eq!(grid.kind(grid.cell_at(Vec2::new(1.0, 0.5)).unwrap()), CellKind::Unknown);
        assert_eq!(
            corridor_target(&grid, Vec2::zeros(), Vec2::new(2.0, 0.0)),
            Some(Vec2::new(2.0, 0.0))
        );
        let far = corridor_target(&grid, Vec2::zeros(), Vec2::new(9.0, 0.0)).unwrap();
        assert!(far.x < 3.2 && far.x > 2.8, "{far:?}");
    }

    #[test]
    fn invalid_readings_are_not_walls_or_openings() {
        let cfg = Config::default();
        let mut scan: Scan = Scan::new(&cfg);
        let pose = Pose::new(0.0, 0.0, 0.0);
        for k in 0..16 {
            scan.update(k, Reading::Invalid, pose, 0);
        }
        assert!(!is_wall(&scan, Vec2::zeros(), Vec2::new(5.0, 0.0), &cfg));
        scan.update(0, Reading::Range(1.0), pose, 0);
        assert!(is_wall(&scan, Vec2::zeros(), Vec2::new(5.0, 0.0), &cfg));
    }
}
