//! What the planner knows of Ω_s: reachability, the band, the probe cells and the memory of
//! earlier scans, as row bit masks.
//!
//! Where it sits in DESIGN.md's flow: the first part of `firmware::planner`, between the
//! sensing of Step 1 ([`crate::sensing`] draws the scan into the local grid) and the choice of
//! q_p (Steps 2–4, [`super`]). [`Planner::prepare`] draws the scan, carries the memory over
//! it and builds the [`Masks`] the Steps read.
//!
//! # The masks
//!
//! Reachability first: a flood fill from q_s over free cells gives the part of Ω_s the robot
//! can actually reach. Targets are pulled back from unknown space by δ + margin (the
//! *interior*), since something may stand just beyond the sensed edge; the reachable cells
//! right at that pulled-back edge are the *band*, the reachable part of Γ'' (unknown space
//! grows into it only through free cells, so the unknown behind a wall never makes a frontier
//! on its near side). The *probe* cells are the free edge reachable only without the
//! inflation (a flood fill over cells seen free and not next to a sensed obstacle): where a
//! passage too tight to trust might still lead.
//!
//! The grid of every plan sits on one world lattice, and [`Masks`] carries what earlier scans
//! saw from grid to grid ([`Masks::remember`]; every reading also goes in as it arrives,
//! [`Masks::note_reading`]): cells once seen free stay free (a cone's free claim is certain,
//! an arc only says "somewhere on here"), cells seen as obstacles and never free stay
//! obstacles. That memory lives in the grid's window and scrolls away with it.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. Loops are bounded by W, H, [`MAX_FILL_PASSES`] and
//! [`MAX_RAY_STEPS`]; the row masks hold one `u64` per grid row, so W ≤ 64 (checked at
//! compile time).
#![allow(clippy::doc_markdown)]

use super::{MAX_RAY_STEPS, PlanInput, Planner};
use crate::config::Config;
use crate::geometry::{Vec2, steps_along, within};
use crate::grid::{Cell, CellKind, LocalGrid, bits_of, full_row};
use crate::sector::{Sector, arc_points};
use crate::sensing::{RasterReport, Scan, draw, finish};

/// Most passes (one up, one down the rows each) of the reachability flood fill; a region
/// that needs more is under-approximated (safe: fewer targets, never a wrong one).
pub const MAX_FILL_PASSES: usize = 32;

/// Which cells a candidate q_p may be taken from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Set {
    /// Every reachable cell.
    Reach,
    /// The reachable, pulled-back free edge.
    Band,
    /// Any reachable interior cell.
    Interior,
    /// Free-edge cells beyond a passage too tight to trust.
    Probe,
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
    /// Free-edge cells reachable only without the inflation (beyond a passage too tight to
    /// trust).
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

/// The bits of the columns in `run` (below 64) of a row word.
fn run_bits(run: core::ops::Range<usize>) -> u64 {
    let ones = |n: usize| if n >= 64 { u64::MAX } else { (1u64 << n) - 1 };
    ones(run.end) & !ones(run.start)
}

/// Bit of `col` in row word `m[row]`.
fn bit<const H: usize>(m: &[u64; H], c: Cell) -> bool {
    c.col() < 64 && m.get(c.row()).is_some_and(|w| w >> c.col() & 1 == 1)
}

/// Word `row` of `m` (0 outside).
fn word<const H: usize>(m: &[u64; H], row: usize) -> u64 {
    m.get(row).copied().unwrap_or(0)
}

/// Cells of `row` whose kind is `k`.
fn kind_word<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    row: usize,
    k: CellKind,
) -> u64 {
    grid.row_planes(row).mask(k, full_row::<W>())
}

/// Every bit of `free` connected to `seed` within the word: the runs of `free` that hold a
/// seed bit, by carries. Adding the seeds to `free` carries from each seed up through its
/// run and clears it (a second seed in the run stays set, hence the OR); bit-reversed, the
/// same fills down. A few word operations, where doubling shifts take a dozen each way.
fn spread(seed: u64, free: u64) -> u64 {
    let up = |s: u64, x: u64| (x.wrapping_add(s) ^ x | s) & x;
    let s = seed & free;
    up(s, free) | up(s.reverse_bits(), free.reverse_bits()).reverse_bits()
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

    /// Empties every mask in place ([`new`](Self::new) without a temporary of the masks'
    /// size on the stack).
    pub fn clear(&mut self) {
        self.reach = [0; H];
        self.interior = [0; H];
        self.band = [0; H];
        self.probe = [0; H];
        self.forget();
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
                for col in bits_of(bits) {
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
            let planes = grid.row_planes(row);
            let free_now = planes.mask(CellKind::Free, full);
            let blocked_now = planes.mask(CellKind::Obstacle, full);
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
        let cone = scan.axis_dir(k).zip(scan.half_angle());
        let cone = cone.and_then(|(dir, half)| Sector::with_dir(apex, radius, dir, half));
        if let Some(sector) = cone.filter(|_| radius > 0.0) {
            let (y_lo, y_hi) = sector.y_extent();
            let (lo, hi) = (Vec2::new(apex.x - radius, y_lo), Vec2::new(apex.x + radius, y_hi));
            let (cols, rows) = grid.box_cells(lo, hi);
            let column_at = |x: f32| grid.to_cells(Vec2::new(x, apex.y)).0;
            for row in rows {
                let centre = |col: usize| {
                    grid.cell(col, row).map_or(Vec2::new(f32::NAN, f32::NAN), |c| grid.centre(c))
                };
                let run = sector.row_run(cols.clone(), column_at, centre);
                let bits = run_bits(run);
                if let (Some(f), Some(b)) = (self.seen.get_mut(row), self.blocked.get_mut(row)) {
                    *f |= bits;
                    *b &= !bits;
                }
            }
        }
        // The echo arc, sampled every half cell, where not seen free.
        if let Some(r) = echo {
            let steps = steps_along(2.0 * half * r, 0.5 * cell, MAX_RAY_STEPS).max(1);
            for p in arc_points(o, r, axis - half, 2.0 * half, steps) {
                let Some(c) = grid.cell_at(p) else { continue };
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

    /// Reachable cells.
    pub fn reach_count(&self) -> u32 {
        self.reach.iter().map(|w| w.count_ones()).sum()
    }

    /// Cells of the band: the reachable, pulled-back free edge toward unknown space.
    pub fn band_count(&self) -> u32 {
        self.band.iter().map(|w| w.count_ones()).sum()
    }

    /// Flood-fills the free cells of `grid` from `seed` into the reach mask, then derives the
    /// interior (reach less cells within `pull_cells` of unknown space or the grid edge) and
    /// the band (interior cells within `pull_cells + 1`).
    pub fn build<const W: usize>(&mut self, grid: &LocalGrid<W, H>, seed: Cell, pull_cells: usize) {
        const { assert!(W <= 64, "fix: the planner's row masks hold at most 64 grid columns") };
        let full = full_row::<W>();
        // Free (and fixed) cells, borrowed into `interior` as scratch; unknown space in `band`
        // (grown below), from one read of each row.
        for (row, (i, b)) in self.interior.iter_mut().zip(self.band.iter_mut()).enumerate() {
            let planes = grid.row_planes(row);
            *i = planes.mask(CellKind::Free, full) | planes.mask(CellKind::Fixed, full);
            *b = planes.mask(CellKind::Unknown, full);
        }
        flood::<H>(&self.interior, &mut self.reach, seed);
        // Optimistic reach: cells seen free and not next to a sensed obstacle, i.e. without
        // the inflation — where a passage too tight to trust might still lead.
        // One scratch mask for the whole build (on the deepest stack of a cycle): first the
        // optimistic free cells, then the band grown once more.
        let mut scratch = self.blocked;
        grow8::<H>(&mut scratch, full);
        for (o, s) in scratch.iter_mut().zip(self.seen.iter()) {
            *o = *s & !*o;
        }
        if let Some(w) = scratch.get_mut(seed.row()) {
            *w |= 1u64 << (seed.col() % 64);
        }
        flood::<H>(&scratch, &mut self.probe, seed);
        // Unknown space, grown by `pull_cells` through free cells (band: one more).
        for _ in 0..pull_cells {
            dilate::<W, H>(&mut self.band, &self.interior, full);
        }
        // `interior` still holds the free cells; keep them to grow the band once more.
        scratch = self.band;
        let grown = &mut scratch;
        dilate::<W, H>(grown, &self.interior, full);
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
            *p &= !word(&self.reach, row) & word(grown, row) & kind_word(grid, row, CellKind::Free);
        }
    }

    /// The row words of `set` (bit `col` of word `row`).
    pub(super) fn words(&self, set: Set) -> &[u64; H] {
        match set {
            Set::Reach => &self.reach,
            Set::Band => &self.band,
            Set::Interior => &self.interior,
            Set::Probe => &self.probe,
        }
    }

    /// The reachable cells, in row order.
    pub(super) fn reach_cells<'a, const W: usize>(
        &'a self,
        grid: &'a LocalGrid<W, H>,
    ) -> impl Iterator<Item = Cell> + Clone + 'a {
        self.cells(Set::Reach, grid)
    }

    pub(super) fn cells<'a, const W: usize>(
        &'a self,
        set: Set,
        grid: &'a LocalGrid<W, H>,
    ) -> impl Iterator<Item = Cell> + Clone + 'a {
        let m = self.words(set);
        m.iter()
            .enumerate()
            .flat_map(move |(row, &w)| bits_of(w).filter_map(move |col| grid.cell(col, row)))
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
        let up = fill_pass(free, out, 1..H, |row| row - 1);
        let down = fill_pass(free, out, (0..H.saturating_sub(1)).rev(), |row| row + 1);
        if !(up || down) {
            break;
        }
    }
}

/// One pass of [`flood`] over `rows` in order, each row growing from the row `from(row)`
/// (the one just done) into its free cells; whether anything changed.
fn fill_pass<const H: usize>(
    free: &[u64; H],
    out: &mut [u64; H],
    rows: impl Iterator<Item = usize>,
    from: impl Fn(usize) -> usize,
) -> bool {
    let mut changed = false;
    for row in rows {
        let done = word(out, from(row));
        let f = word(free, row);
        let old = word(out, row);
        let new = spread(old | (done & f), f);
        if new != old {
            changed = true;
            if let Some(r) = out.get_mut(row) {
                *r = new;
            }
        }
    }
    changed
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

/// Fewest reachable cells for a usable Ω_s; with fewer, the scan is drawn again with less
/// inflation (the robot stands in a passage narrower than the padding).
const MIN_REACH_CELLS: u32 = 9;

impl Planner {
    /// Step 1 into Ω_s: draws `input.scan` into `grid` around q_s (`input.start`), carries
    /// what earlier scans saw over it and builds `masks`; returns the raster report.
    /// Obstacles are inflated by δ + margin + `input.extra_inflation_m` (δ and a hair with
    /// `input.tight`, δ and half the margin with `input.narrow`). If the robot's
    /// reachable region is tiny, or shut in — no free edge toward unknown space and not the
    /// aim (it stands in or before a passage narrower than the padding: two δ + margin do not
    /// fit in a gap of 2δ + 0.15 m) — the scan is drawn again with δ + margin, then half the
    /// margin, then δ less half a cell only: never less than the body to the grid's
    /// rounding, so no plan runs where the robot does not fit as sensed (half the δ, as
    /// before, let plans run into what the robot stood beside). A robot inside the padding
    /// backs out before it plans, and the too-close stop keeps the clearance a passage allows
    /// while it drives one (`control/guard/`).
    pub fn prepare<const W: usize, const H: usize, const N: usize>(
        grid: &mut LocalGrid<W, H>,
        masks: &mut Masks<H>,
        input: &PlanInput<'_, N>,
    ) -> RasterReport {
        let (scan, cfg, q_s) = (input.scan, input.cfg, input.start);
        let normal = cfg.inflation_m();
        let wide = normal + input.extra_inflation_m.max(0.0);
        let half_margin = 0.5 * (normal + cfg.robot_radius_m);
        // The last metres to a goal in the clearance margin: δ and a hair, no margin.
        let first = if input.tight {
            cfg.robot_radius_m + TIGHT_EXTRA_M
        } else if input.narrow {
            half_margin
        } else {
            wide
        };
        let mut report = RasterReport::default();
        // The body, to the grid's rounding: an obstacle cell's centre lies up to half a cell
        // inside the free space from what was sensed.
        let body = cfg.robot_radius_m - 0.5 * cfg.cell_m;
        for inflation in [first, normal, half_margin, body] {
            report = draw(scan, q_s, cfg.robot_radius_m, grid);
            masks.remember(grid);
            // What the scan left unknown, the memory may know (seen earlier, elsewhere).
            if let Some(memory) = input.memory {
                memory.seed(grid);
            }
            mark_near(grid, input.near);
            finish(grid, q_s, inflation, &mut report);
            let Some(seed) = grid.cell_at(q_s) else { break };
            masks.build(grid, seed, pull_cells(cfg));
            let at_aim = grid.cell_at(input.aim).is_some_and(|c| masks.is_reachable(c));
            let open = masks.band_count() > 0 || at_aim;
            if (masks.reach_count() >= MIN_REACH_CELLS && open) || inflation <= body {
                break;
            }
        }
        report
    }
}

/// Marks the cells of the echoes `near` the body obstacles (the free sectors are drawn from
/// the robot's centre over the unseen wedges between neighbouring cones, and the memory lets
/// free win: either can draw a thin post the ring heard as free; the too-close stop's near
/// echoes are seen through only by a cone that really covers them).
fn mark_near<const W: usize, const H: usize>(grid: &mut LocalGrid<W, H>, near: &[Vec2]) {
    for &e in near {
        if let Some(c) = grid.cell_at(e) {
            if matches!(grid.kind(c), CellKind::Free | CellKind::Unknown) {
                grid.set_kind(c, CellKind::Obstacle);
            }
        }
    }
}

/// Clearance beyond δ kept on the last metres to a goal in the margin
/// ([`PlanInput::tight`]), metres.
pub const TIGHT_EXTRA_M: f32 = 0.02;

/// Cells targets keep from unknown space: ⌈(δ + margin) / cell⌉.
fn pull_cells(cfg: &Config) -> usize {
    let n = libm::ceilf(cfg.inflation_m() / cfg.cell_m);
    if n.is_finite() { within(n, 0.0, 16.0) as usize } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drivers::sonar::Reading;
    use crate::geometry::Pose;
    use crate::testkit::{Grid, Seg, open_room, scan_of, sonar};
    use core::f32::consts::FRAC_PI_2;

    /// Prepares `grid` and `masks` from `scan` taken at `start`.
    fn prepare(grid: &mut Grid, masks: &mut Masks<64>, scan: &Scan, cfg: &Config, start: Vec2) {
        let input = PlanInput {
            scan,
            cfg,
            start,
            aim: start,
            aim_tolerance_m: cfg.goal_tolerance_m,
            extra_inflation_m: 0.0,
            tight: false,
            narrow: false,
            memory: None,
            route: None,
            near: &[],
        };
        Planner::prepare(grid, masks, &input);
    }

    proptest::proptest! {
        /// A row fill holds exactly the free bits joined to a seed by free bits.
        #[test]
        fn spread_fills_the_free_runs_that_hold_a_seed(seed: u64, free: u64) {
            let s = seed & free;
            let mut want = 0u64;
            // Each run of free bits, bottom to top: kept whole if it holds a seed bit.
            let mut col = 0;
            while col < 64 {
                if free >> col & 1 == 0 {
                    col += 1;
                    continue;
                }
                let start = col;
                while col < 64 && free >> col & 1 == 1 {
                    col += 1;
                }
                let run = run_bits(start..col);
                if s & run != 0 {
                    want |= run;
                }
            }
            proptest::prop_assert_eq!(spread(seed, free), want);
        }
    }

    #[test]
    fn readings_between_plans_are_remembered() {
        // A corridor wall with a gap; the robot glimpses through the gap while driving past,
        // then plans from where the gap is out of view: the glimpse is still free.
        let mut world = open_room();
        world.push(Seg(Vec2::new(1.0, -5.0), Vec2::new(1.0, 0.5)));
        world.push(Seg(Vec2::new(1.0, 1.5), Vec2::new(1.0, 5.0)));
        let cfg = Config::default();
        let mut grid = Grid::new(cfg.cell_m).unwrap();
        let mut masks = Masks::new();
        let start = Pose::new(0.0, -1.0, FRAC_PI_2);
        let scan = scan_of(&cfg, start, &world);
        prepare(&mut grid, &mut masks, &scan, &cfg, start.position);
        let beyond = Vec2::new(2.0, 1.0);
        assert_ne!(grid.kind(grid.cell_at(beyond).unwrap()), CellKind::Free);
        // Driving past the gap: transducer 12 faces +x from heading +y.
        let passing = Pose::new(0.0, 1.0, FRAC_PI_2);
        let mut glimpse = scan.clone();
        glimpse.update(12, sonar(&cfg, passing, 12, &world), passing, 1);
        assert_eq!(glimpse.sample(12).unwrap().reading, Reading::NoEcho);
        masks.note_reading(&grid, &glimpse, 12);
        // Back below the gap, the latest readings see only the wall.
        let later = Pose::new(0.0, -0.5, FRAC_PI_2);
        let scan = scan_of(&cfg, later, &world);
        prepare(&mut grid, &mut masks, &scan, &cfg, later.position);
        assert_eq!(grid.kind(grid.cell_at(beyond).unwrap()), CellKind::Free);
    }

    #[test]
    fn half_the_margin_opens_a_gap_the_full_margin_shuts() {
        // A wall across the room with a 0.7 m gap 0.5 m ahead: the full δ + margin leaves it
        // shut (the robot has room behind, so the ladder does not step down); δ and half the
        // margin (`narrow`, for a gap the robot has driven) open it.
        let mut world = open_room();
        world.push(Seg(Vec2::new(-5.0, 1.0), Vec2::new(-0.35, 1.0)));
        world.push(Seg(Vec2::new(0.35, 1.0), Vec2::new(5.0, 1.0)));
        let cfg = Config::default();
        let start = Pose::new(0.0, 0.5, FRAC_PI_2);
        let scan = scan_of(&cfg, start, &world);
        let beyond = Vec2::new(0.0, 1.6);
        let reachable = |narrow: bool| {
            let mut grid = Grid::new(cfg.cell_m).unwrap();
            let mut masks = Masks::new();
            let input = PlanInput {
                narrow,
                ..PlanInput::new(&scan, &cfg, start.position, beyond, cfg.goal_tolerance_m)
            };
            Planner::prepare(&mut grid, &mut masks, &input);
            grid.cell_at(beyond).is_some_and(|c| masks.is_reachable(c))
        };
        assert!(!reachable(false));
        assert!(reachable(true));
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
}
