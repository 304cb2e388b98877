//! SOR solver for the local Laplace problem of Eq. 3.
//!
//! Sits after the planner in DESIGN.md's flow: the planner has rasterised Ω_s into a
//! [`LocalGrid`] with the source q_s (V = 1) and the sink q_p (V = 0) fixed; this module
//! solves ∇²V = 0 on it with ∂V/∂n = 0 on every wall (obstacle, unknown, the outer edge) and
//! hands the field to [`crate::field`].
//!
//! **The discrete equation.** At a free cell c with n_c open (free or fixed) neighbours the
//! masked five-point stencil reads `V_c = (1/n_c) Σ_{open k} V_k`: a wall neighbour mirrors
//! V_c, which is ∂V/∂n = 0 on the face between them. Fixed cells keep their value.
//! [`max_residual`] — `max_c |mean of open neighbours − V_c|` — is the one stopping test.
//!
//! **The method.** Red-black SOR, `V_c ← V_c + ω (mean_c − V_c)`, accelerated by a
//! correction-scheme multigrid. Each cycle: one pass measures the residual (the stopping
//! test) and sums it over 2×2 blocks onto the first coarse grid; the coarse levels (down to
//! [`COARSEST_SIDE`] cells a side, packed into [`MAX_COARSE_CELLS`] cells of scratch) pass
//! their right-hand sides down, the coarsest is relaxed to convergence, and on the way up
//! each level adds its coarser correction to its blocks and takes two red-black sweeps;
//! the fine grid then gets the first level's correction on every free cell of each block
//! and two red-black sweeps. A coarse face between two blocks is open if any fine face
//! across it joins two free cells, so walls one cell thick survive coarsening; a block's
//! coupling to fixed cells is the count of fine edges to them (the Galerkin term), so a
//! single-cell source or sink stays a weak Dirichlet condition instead of swelling into a
//! fixed block. The multigrid smooths with ω capped at [`MULTIGRID_MAX_OMEGA`], and should
//! its residual ever grow the call finishes with plain SOR at the configured ω. Grids whose
//! coarse hierarchy does not fit the scratch are solved by plain red-black SOR.
//!
//! **Bounds.** Every call's work is at most [`SolverConfig::max_sweeps`] fine-grid sweep
//! equivalents, coarse work counted by its share of the fine cells and every residual pass
//! as a sweep; a cycle starts only if it and the check after it fit. Free potentials are
//! clamped into the range of the fixed values in every residual pass, so the maximum
//! principle holds for whatever field a call returns.
//!
//! **Speed.** Inside the solver wall cells hold potential 0, so a neighbour sum needs no
//! mask. A fine sweep goes down the rows relaxing the red cells of row r together with the
//! black cells of row r − 1 (whose neighbours are then all new), only the cells of each
//! colour, two to a pair of columns, in a loop the compiler vectorises; several sweeps share
//! one pass, each a few rows behind the last, so each row's weights are worked out once.

use crate::grid::{CellKind, LocalGrid};

/// Most coarse levels below the fine grid.
pub const MAX_COARSE_LEVELS: usize = 8;

/// Cells of coarse-level scratch: the whole 64×64 hierarchy (32² + 16² + 8² + 4²).
pub const MAX_COARSE_CELLS: usize = 1360;

/// Coarsening stops at a level with at most this many cells on its longer side.
pub const COARSEST_SIDE: usize = 4;

/// Red-black sweeps on the coarsest level per cycle, per cell of its longer side.
const COARSEST_SWEEPS_PER_SIDE: usize = 4;

/// Fine-grid smoothing sweeps after each coarse correction.
const FINE_SWEEPS: usize = 2;

/// Smoothing sweeps on each intermediate coarse level before its correction from below:
/// none measured best (the level then passes its right-hand side straight down).
const COARSE_PRE_SWEEPS: usize = 0;
/// Smoothing sweeps on each intermediate coarse level after its correction from below.
const COARSE_POST_SWEEPS: usize = 2;

/// Largest Dirichlet-edge count a coarse code holds (6 bits).
const MAX_DIRICHLET_EDGES: u8 = 63;

/// Plain red-black SOR sweeps between residual checks when there are no coarse levels.
const SOR_SWEEPS_PER_CHECK: usize = 4;

/// Largest ω the multigrid smooths with: above about 1.6 red-black SOR stops damping the
/// rough error the coarse grids cannot see and the cycle diverges (measured on 64×64).
pub const MULTIGRID_MAX_OMEGA: f32 = 1.5;

/// The residual may wobble from cycle to cycle, but once it exceeds this multiple of the
/// best one seen the multigrid is diverging and the call finishes with plain SOR.
const MULTIGRID_MAX_GROWTH: f32 = 2.0;

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverConfig {
    /// Relaxation factor ω of the red-black sweeps, in (0, 2); the multigrid smooths with
    /// at most [`MULTIGRID_MAX_OMEGA`] of it, plain SOR (no coarse levels) with all of it.
    pub omega: f32,
    /// Hard bound on the work of one call, in fine-grid sweep equivalents.
    pub max_sweeps: u32,
    /// Stop once [`max_residual`] is at or below this (potential units, V in [0, 1]).
    pub tolerance: f32,
}

impl Default for SolverConfig {
    /// [`SolverConfig::DEFAULT`].
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl SolverConfig {
    /// The defaults, as a constant: ω = 1.2 (the best red-black smoother measured for the
    /// 64×64 multigrid: 34–71 sweep equivalents on a wall problem and sensed discs with
    /// obstacles, against 39–82 at ω = 1), 200 sweep equivalents (three times what those
    /// needed), tolerance 1e-5.
    pub const DEFAULT: Self = Self { omega: 1.2, max_sweeps: 200, tolerance: 1e-5 };

    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SolverError::BadOmega`] unless 0 < ω < 2, [`SolverError::ZeroSweeps`] if
    /// `max_sweeps` is 0, [`SolverError::BadTolerance`] unless the tolerance is finite and
    /// above zero.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.omega > 0.0 && self.omega < 2.0) {
            return Err(SolverError::BadOmega);
        }
        if self.max_sweeps == 0 {
            return Err(SolverError::ZeroSweeps);
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(SolverError::BadTolerance);
        }
        Ok(())
    }
}

/// Where a solve starts from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// From scratch: free cells start at the lowest fixed value and the first step is a
    /// coarse-grid correction, so the coarse grids set the initial field.
    Cold,
    /// From the grid's current potentials (a plan may span control cycles).
    Warm,
}

/// What one call did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Work done, in fine-grid sweep equivalents (rounded up); never above `max_sweeps`.
    pub sweeps: u32,
    /// Largest change of a potential in the last fine sweep.
    pub max_update: f32,
    /// [`max_residual`] at the end.
    pub residual: f32,
    /// Whether the residual reached the tolerance.
    pub converged: bool,
}

/// Why a solve was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverError {
    /// ω is not in (0, 2).
    BadOmega,
    /// The tolerance is not finite and above zero.
    BadTolerance,
    /// `max_sweeps` is 0.
    ZeroSweeps,
    /// No fixed (Dirichlet) cell: no source and no sink.
    NoFixedCell,
    /// Every fixed cell holds the same value (a source without a sink): the field is flat.
    NoSink,
    /// A fixed cell holds a value that is not finite.
    NonFiniteFixed,
}

impl core::fmt::Display for SolverError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            SolverError::BadOmega => "solver omega must lie in (0, 2)",
            SolverError::BadTolerance => "solver tolerance must be finite and above zero",
            SolverError::ZeroSweeps => "solver max_sweeps must be at least 1",
            SolverError::NoFixedCell => "grid has no fixed cell (no source or sink)",
            SolverError::NoSink => "every fixed cell has the same value (no sink)",
            SolverError::NonFiniteFixed => "a fixed cell's potential is not finite",
        })
    }
}

impl core::error::Error for SolverError {}

/// One coarse level: its size and where its cells start in the packed scratch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Level {
    w: usize,
    h: usize,
    offset: usize,
}

impl Level {
    fn cells(&self) -> usize {
        self.w * self.h
    }
    fn range(&self) -> core::ops::Range<usize> {
        self.offset..self.offset + self.cells()
    }
}

/// The solver and its scratch memory, owned by the caller and sized for a `W`×`H` grid.
///
/// ```
/// use firmware::grid::{CellKind, LocalGrid};
/// use firmware::solver::{Solver, SolverConfig, SolverError, Start};
///
/// let mut grid = LocalGrid::<16, 16>::new(0.1).map_err(|_| SolverError::NoFixedCell)?;
/// let mut solver = Solver::<16, 16>::new();
/// let cfg = SolverConfig::default();
/// // An all-unknown grid has no fixed cell: an error, not a flat field.
/// assert_eq!(solver.solve(&mut grid, &cfg, Start::Cold), Err(SolverError::NoFixedCell));
/// # Ok::<(), SolverError>(())
/// ```
#[derive(Clone, Debug)]
pub struct Solver<const W: usize, const H: usize> {
    levels: [Level; MAX_COARSE_LEVELS],
    depth: usize,
    /// Coarse corrections of all levels packed, then their right-hand sides (restricted
    /// residuals); between coarse corrections, the fine sweeps' rows of weights.
    coarse: [f32; 2 * MAX_COARSE_CELLS],
    /// Per coarse cell: bit 0 east face open, bit 1 north face open, bits 2..8 the count of
    /// fine edges from its free cells to fixed cells (saturating).
    coarse_code: [u8; MAX_COARSE_CELLS],
}

impl<const W: usize, const H: usize> Default for Solver<W, H> {
    fn default() -> Self {
        Self::new()
    }
}

/// Fine-grid sweep equivalents of work, kept in cell visits.
#[derive(Clone, Copy, Debug)]
struct Budget {
    used: usize,
    limit: usize,
    fine: usize,
}

impl Budget {
    fn affords(&self, cells: usize) -> bool {
        self.used + cells <= self.limit
    }
    fn spend(&mut self, cells: usize) {
        self.used += cells;
    }
    fn sweeps(&self) -> u32 {
        let s = self.used.div_ceil(self.fine.max(1));
        u32::try_from(s).unwrap_or(u32::MAX)
    }
}

impl<const W: usize, const H: usize> Solver<W, H> {
    /// A solver with zeroed scratch and the coarse hierarchy that fits it.
    ///
    /// A `const fn`, so a solver (or a whole control loop) can be built in a `static`.
    pub const fn new() -> Self {
        let (levels, depth) = Self::hierarchy();
        Self {
            levels,
            depth,
            coarse: [0.0; 2 * MAX_COARSE_CELLS],
            coarse_code: [0; MAX_COARSE_CELLS],
        }
    }

    /// Makes the solver ready in place: the coarse hierarchy of [`new`](Self::new), without a
    /// solver-sized temporary on the stack (the scratch is rebuilt by every solve), so a solver
    /// kept in a zero-initialised static can be made ready at start-up.
    pub fn reset(&mut self) {
        (self.levels, self.depth) = Self::hierarchy();
    }

    /// The coarse levels below a W×H grid that fit the scratch, and how many there are.
    const fn hierarchy() -> ([Level; MAX_COARSE_LEVELS], usize) {
        let mut levels = [Level { w: 0, h: 0, offset: 0 }; MAX_COARSE_LEVELS];
        let mut depth = 0;
        let (mut w, mut h, mut offset) = (W, H, 0);
        // One turn per level slot (`for` and `get_mut` are not allowed in a const fn).
        let mut free: &mut [Level] = &mut levels;
        while let [slot, rest @ ..] = free {
            if w <= COARSEST_SIDE && h <= COARSEST_SIDE {
                break;
            }
            (w, h) = (w.div_ceil(2), h.div_ceil(2));
            // Saturating: a huge grid simply does not fit, and const evaluation never
            // overflows.
            if offset + w.saturating_mul(h) > MAX_COARSE_CELLS {
                // The rest does not fit: no multigrid at all rather than a deep coarsest level.
                depth = 0;
                break;
            }
            *slot = Level { w, h, offset };
            offset += w * h;
            depth += 1;
            free = rest;
        }
        (levels, depth)
    }

    /// How many coarse levels this solver uses below the fine grid (0: plain SOR).
    pub fn coarse_levels(&self) -> usize {
        self.depth
    }

    /// Solves Eq. 3 on `grid` in place, doing at most `cfg.max_sweeps` sweeps' work.
    ///
    /// Wall cells' potentials are set to 0 (they carry no value). A warm start clamps free
    /// potentials into the range of the fixed values first (which also clears NaNs), so the
    /// maximum principle holds from the first sweep.
    ///
    /// # Errors
    /// A bad `cfg` (see [`SolverConfig::validate`]); [`SolverError::NoFixedCell`],
    /// [`SolverError::NoSink`] or [`SolverError::NonFiniteFixed`] for an ill-posed grid.
    pub fn solve(
        &mut self,
        grid: &mut LocalGrid<W, H>,
        cfg: &SolverConfig,
        start: Start,
    ) -> Result<SolveReport, SolverError> {
        cfg.validate()?;
        let (lo, hi) = fixed_range(grid)?;
        let fine = W * H;
        let mut budget = Budget {
            used: 0,
            limit: usize::try_from(cfg.max_sweeps).unwrap_or(usize::MAX).saturating_mul(fine),
            fine,
        };
        let (kinds, pots) = grid.split_mut();
        prepare(kinds, pots, start, lo, hi);
        if self.depth > 0 {
            self.build_codes(kinds);
        }
        let cycle = self.cycle_cost();
        let mg_omega = cfg.omega.min(MULTIGRID_MAX_OMEGA);
        let mut multigrid_ok = self.depth > 0;
        let mut best_residual = f32::INFINITY;
        let mut report =
            SolveReport { sweeps: 0, max_update: 0.0, residual: 0.0, converged: false };
        // Bounded by the budget: every turn spends at least one sweep's work.
        loop {
            // The residual of the current field (clamped into [lo, hi] first), which a
            // multigrid cycle that the budget still affords, with the check after it, gets
            // restricted in the same pass.
            let multigrid = multigrid_ok && budget.affords(cycle + 2 * fine);
            let restrict = self.levels.first().filter(|_| multigrid).copied();
            let b = restrict.and_then(|l| Some((self.rhs_mut().get_mut(l.range())?, l.w)));
            report.residual = residual_pass(kinds, pots, Some((lo, hi)), b);
            budget.spend(fine);
            if report.residual <= cfg.tolerance {
                break;
            }
            if !report.residual.is_finite() {
                // Cannot happen from finite inputs; start over with plain SOR if it does.
                prepare(kinds, pots, Start::Cold, lo, hi);
                multigrid_ok = false;
                continue;
            }
            if multigrid && report.residual <= MULTIGRID_MAX_GROWTH * best_residual {
                best_residual = best_residual.min(report.residual);
                self.coarse_correction(kinds, pots, mg_omega, &mut budget);
                report.max_update = red_black_sweeps::<W, H, true>(
                    kinds,
                    pots,
                    mg_omega,
                    FINE_SWEEPS,
                    &mut self.coarse,
                );
                budget.spend(FINE_SWEEPS * fine);
                continue;
            }
            // Cycles that made the residual grow (or none affordable): plain SOR from here on.
            multigrid_ok = false;
            let room = budget.limit.saturating_sub(budget.used + fine) / fine;
            let sweeps = room.min(SOR_SWEEPS_PER_CHECK);
            if sweeps == 0 {
                break;
            }
            report.max_update =
                red_black_sweeps::<W, H, true>(kinds, pots, cfg.omega, sweeps, &mut self.coarse);
            budget.spend(sweeps * fine);
        }
        report.sweeps = budget.sweeps();
        report.converged = report.residual <= cfg.tolerance;
        Ok(report)
    }

    /// Exactly `cfg.max_sweeps` plain red-black SOR sweeps with `cfg.omega` from the grid's
    /// potentials (clamped as for a warm start), no coarse grids and no stopping test until
    /// the end: the smoother on its own, to polish a field within a tight budget or to time
    /// one sweep. The report's residual is measured once, after the last sweep.
    ///
    /// # Errors
    /// As [`solve`](Self::solve).
    pub fn smooth(
        &mut self,
        grid: &mut LocalGrid<W, H>,
        cfg: &SolverConfig,
    ) -> Result<SolveReport, SolverError> {
        cfg.validate()?;
        let (lo, hi) = fixed_range(grid)?;
        let (kinds, pots) = grid.split_mut();
        prepare(kinds, pots, Start::Warm, lo, hi);
        let sweeps = usize::try_from(cfg.max_sweeps).unwrap_or(usize::MAX);
        let max_update =
            red_black_sweeps::<W, H, true>(kinds, pots, cfg.omega, sweeps, &mut self.coarse);
        let residual = residual_pass(kinds, pots, Some((lo, hi)), None);
        Ok(SolveReport {
            sweeps: cfg.max_sweeps,
            max_update,
            residual,
            converged: residual <= cfg.tolerance,
        })
    }

    /// Work of one multigrid cycle after its residual pass, in cell visits.
    fn cycle_cost(&self) -> usize {
        let fine = W * H;
        // Prolongation and smoothing on the fine grid.
        let mut cost = fine * (1 + FINE_SWEEPS);
        for (i, level) in self.levels.iter().take(self.depth).enumerate() {
            let passes = if i + 1 == self.depth {
                COARSEST_SWEEPS_PER_SIDE * level.w.max(level.h)
            } else {
                COARSE_PRE_SWEEPS + COARSE_POST_SWEEPS + 2
            };
            cost += passes * level.cells();
        }
        cost
    }

    /// Fills the coarse codes of every level from the fine kinds.
    fn build_codes(&mut self, kinds: &[[CellKind; W]; H]) {
        let Some(first) = self.levels.first().copied() else { return };
        let Some(codes) = self.coarse_code.get_mut(first.range()) else { return };
        if first.w == 0 {
            // Never: a level is at least one cell wide. Seen here, `chunks_exact_mut` cannot
            // panic.
            return;
        }
        let free = |col: usize, row: usize| {
            kinds.get(row).and_then(|r| r.get(col)) == Some(&CellKind::Free)
        };
        let fixed = |col: Option<usize>, row: Option<usize>| match (col, row) {
            (Some(c), Some(r)) => kinds.get(r).and_then(|k| k.get(c)) == Some(&CellKind::Fixed),
            _ => false,
        };
        for (y, code_row) in codes.chunks_exact_mut(first.w).enumerate() {
            for (x, code) in code_row.iter_mut().enumerate() {
                let mut dirichlet = 0u8;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    let (c, r) = (2 * x + dx, 2 * y + dy);
                    if !free(c, r) {
                        continue;
                    }
                    let (sc, sr) = (Some(c), Some(r));
                    dirichlet += u8::from(fixed(c.checked_add(1), sr))
                        + u8::from(fixed(c.checked_sub(1), sr))
                        + u8::from(fixed(sc, r.checked_add(1)))
                        + u8::from(fixed(sc, r.checked_sub(1)));
                }
                let east =
                    (0..2).any(|dy| free(2 * x + 1, 2 * y + dy) && free(2 * x + 2, 2 * y + dy));
                let north =
                    (0..2).any(|dx| free(2 * x + dx, 2 * y + 1) && free(2 * x + dx, 2 * y + 2));
                *code = pack(east, north, dirichlet);
            }
        }
        for i in 1..self.depth {
            let (Some(fine), Some(coarse)) = (self.levels.get(i - 1), self.levels.get(i)) else {
                break;
            };
            let Some((head, tail)) = self.coarse_code.split_at_mut_checked(coarse.offset) else {
                break;
            };
            let (Some(src), Some(dst)) = (head.get(fine.range()), tail.get_mut(..coarse.cells()))
            else {
                break;
            };
            if coarse.w == 0 {
                break;
            }
            let at = |x: usize, y: usize| {
                if x < fine.w && y < fine.h { src.get(y * fine.w + x).copied() } else { None }
            };
            for (y, code_row) in dst.chunks_exact_mut(coarse.w).enumerate() {
                for (x, code) in code_row.iter_mut().enumerate() {
                    let mut dirichlet = 0u8;
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        if let Some(child) = at(2 * x + dx, 2 * y + dy) {
                            dirichlet = dirichlet.saturating_add(child >> 2);
                        }
                    }
                    let east =
                        (0..2).any(|dy| at(2 * x + 1, 2 * y + dy).is_some_and(|c| c & 1 != 0));
                    let north =
                        (0..2).any(|dx| at(2 * x + dx, 2 * y + 1).is_some_and(|c| c & 2 != 0));
                    *code = pack(east, north, dirichlet);
                }
            }
        }
    }

    /// The coarse corrections of every level.
    fn corrections(&self) -> &[f32] {
        self.coarse.get(..MAX_COARSE_CELLS).unwrap_or(&[])
    }

    /// The coarse corrections of every level, writable.
    fn corrections_mut(&mut self) -> &mut [f32] {
        self.coarse.get_mut(..MAX_COARSE_CELLS).unwrap_or(&mut [])
    }

    /// The coarse right-hand sides of every level, writable.
    fn rhs_mut(&mut self) -> &mut [f32] {
        self.coarse.get_mut(MAX_COARSE_CELLS..).unwrap_or(&mut [])
    }

    /// One coarse-grid correction of the fine potentials, from the residual already
    /// restricted to the first coarse level: a V-cycle over the coarse levels, then the
    /// correction added to every free fine cell.
    fn coarse_correction(
        &mut self,
        kinds: &[[CellKind; W]; H],
        pots: &mut [[f32; W]; H],
        omega: f32,
        budget: &mut Budget,
    ) {
        let Some(first) = self.levels.first().copied() else { return };
        let fine = W * H;
        // Down: smooth, then restrict to the next level.
        for i in 0..self.depth {
            let Some(level) = self.levels.get(i).copied() else { break };
            if let Some(u) = self.corrections_mut().get_mut(level.range()) {
                u.fill(0.0);
            }
            let last = i + 1 == self.depth;
            if !last && COARSE_PRE_SWEEPS == 0 {
                // Nothing to smooth yet: pass the right-hand side straight down.
                if let Some(next) = self.levels.get(i + 1).copied() {
                    self.restrict_coarse(level, next);
                    budget.spend(level.cells());
                }
                continue;
            }
            let sweeps = if last {
                COARSEST_SWEEPS_PER_SIDE * level.w.max(level.h)
            } else {
                COARSE_PRE_SWEEPS
            };
            self.smooth_level(level, sweeps, omega);
            budget.spend(sweeps * level.cells());
            if last {
                break;
            }
            let Some(next) = self.levels.get(i + 1).copied() else { break };
            self.restrict_coarse(level, next);
            budget.spend(level.cells());
        }
        // Up: prolong the correction, then smooth.
        for i in (0..self.depth.saturating_sub(1)).rev() {
            let (Some(level), Some(next)) =
                (self.levels.get(i).copied(), self.levels.get(i + 1).copied())
            else {
                break;
            };
            self.prolong_coarse(level, next);
            budget.spend(level.cells());
            self.smooth_level(level, COARSE_POST_SWEEPS, omega);
            budget.spend(COARSE_POST_SWEEPS * level.cells());
        }
        if let Some(u) = self.corrections().get(first.range()) {
            prolong_fine(kinds, pots, u, first.w);
        }
        budget.spend(fine);
    }

    /// `sweeps` red-black SOR sweeps of the correction equation on one coarse level.
    fn smooth_level(&mut self, level: Level, sweeps: usize, omega: f32) {
        let r = level.range();
        let Some((u_all, b_all)) = self.coarse.split_at_mut_checked(MAX_COARSE_CELLS) else {
            return;
        };
        let (Some(u), Some(b), Some(code)) =
            (u_all.get_mut(r.clone()), b_all.get(r.clone()), self.coarse_code.get(r))
        else {
            return;
        };
        for _ in 0..sweeps {
            for colour in 0..2 {
                coarse_half_sweep(u, b, code, level.w, colour, omega);
            }
        }
    }

    /// Sums the residual of `level` over 2×2 blocks into the right-hand side of `next`.
    fn restrict_coarse(&mut self, level: Level, next: Level) {
        let r = level.range();
        let Some((u_all, b_all)) = self.coarse.split_at_mut_checked(MAX_COARSE_CELLS) else {
            return;
        };
        let (Some(u), Some(code)) = (u_all.get(r.clone()), self.coarse_code.get(r.clone())) else {
            return;
        };
        let Some((head, tail)) = b_all.split_at_mut_checked(next.offset) else { return };
        let (Some(b), Some(b_next)) = (head.get(r), tail.get_mut(..next.cells())) else { return };
        if level.w == 0 {
            return;
        }
        b_next.fill(0.0);
        if COARSE_PRE_SWEEPS == 0 {
            // The level's correction is still 0, so its residual is its right-hand side.
            for (y, b_row) in b.chunks_exact(level.w).enumerate() {
                let Some(dst) = b_next.get_mut((y / 2) * next.w..(y / 2 + 1) * next.w) else {
                    break;
                };
                for (x, bx) in b_row.iter().enumerate() {
                    if let Some(slot) = dst.get_mut(x / 2) {
                        *slot += bx;
                    }
                }
            }
            return;
        }
        for (y, ((u_row, b_row), code_row)) in u
            .chunks_exact(level.w)
            .zip(b.chunks_exact(level.w))
            .zip(code.chunks_exact(level.w))
            .enumerate()
        {
            let up = u.get((y + 1) * level.w..(y + 2) * level.w);
            let down = y.checked_sub(1).and_then(|d| u.get(d * level.w..(d + 1) * level.w));
            let code_down = y.checked_sub(1).and_then(|d| code.get(d * level.w..(d + 1) * level.w));
            let Some(dst) = b_next.get_mut((y / 2) * next.w..(y / 2 + 1) * next.w) else { break };
            for x in 0..level.w {
                let res = coarse_residual(u_row, b_row, code_row, up, down, code_down, x);
                if let Some(slot) = dst.get_mut(x / 2) {
                    *slot += res;
                }
            }
        }
    }

    /// Adds each cell of `next` to the active cells of its block on `level`.
    fn prolong_coarse(&mut self, level: Level, next: Level) {
        let Some(u_all) = self.coarse.get_mut(..MAX_COARSE_CELLS) else { return };
        let Some((head, tail)) = u_all.split_at_mut_checked(next.offset) else { return };
        let (Some(u), Some(u_next), Some(code)) = (
            head.get_mut(level.range()),
            tail.get(..next.cells()),
            self.coarse_code.get(level.range()),
        ) else {
            return;
        };
        if level.w == 0 {
            return;
        }
        for (y, (u_row, code_row)) in
            u.chunks_exact_mut(level.w).zip(code.chunks_exact(level.w)).enumerate()
        {
            let Some(src) = u_next.get((y / 2) * next.w..(y / 2 + 1) * next.w) else { break };
            let code_down = y.checked_sub(1).and_then(|d| code.get(d * level.w..(d + 1) * level.w));
            for (x, v) in u_row.iter_mut().enumerate() {
                if coarse_diag(code_row, code_down, x) > 0 {
                    *v += src.get(x / 2).copied().unwrap_or(0.0);
                }
            }
        }
    }
}

/// Puts the potentials into the solver's invariant: walls at 0, free cells within [lo, hi]
/// (at lo on a cold start).
fn prepare<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    start: Start,
    lo: f32,
    hi: f32,
) {
    for (kind, pot) in kinds.iter().flatten().zip(pots.iter_mut().flatten()) {
        match kind {
            CellKind::Unknown | CellKind::Obstacle => *pot = 0.0,
            CellKind::Fixed => {}
            CellKind::Free => {
                *pot = match start {
                    Start::Cold => lo,
                    Start::Warm if pot.is_nan() => lo,
                    Start::Warm => clamp_into(*pot, lo, hi),
                };
            }
        }
    }
}

/// `v` clamped into [lo, hi], NaN kept (as `f32::clamp`, but with no panic path: bounds
/// that are NaN or inverted just give one of them).
#[inline]
fn clamp_into(v: f32, lo: f32, hi: f32) -> f32 {
    if v < lo {
        lo
    } else if v > hi {
        hi
    } else {
        v
    }
}

/// Packs a coarse code.
fn pack(east: bool, north: bool, dirichlet: u8) -> u8 {
    u8::from(east) | (u8::from(north) << 1) | (dirichlet.min(MAX_DIRICHLET_EDGES) << 2)
}

/// Diagonal of the coarse correction operator at `x` of a row: open faces plus Dirichlet
/// edges (west and south faces are the neighbours' east and north bits).
#[inline]
fn coarse_diag(code_row: &[u8], code_down: Option<&[u8]>, x: usize) -> u32 {
    let here = code_row.get(x).copied().unwrap_or(0);
    let west = x.checked_sub(1).and_then(|w| code_row.get(w)).is_some_and(|c| c & 1 != 0);
    let south = code_down.and_then(|d| d.get(x)).is_some_and(|c| c & 2 != 0);
    u32::from(here & 1)
        + u32::from((here >> 1) & 1)
        + u32::from(west)
        + u32::from(south)
        + u32::from(here >> 2)
}

/// Residual `b + Σ_open u_J − diag·u` of the coarse correction equation at `x`.
#[inline]
fn coarse_residual(
    u_row: &[f32],
    b_row: &[f32],
    code_row: &[u8],
    up: Option<&[f32]>,
    down: Option<&[f32]>,
    code_down: Option<&[u8]>,
    x: usize,
) -> f32 {
    let diag = coarse_diag(code_row, code_down, x);
    let b = b_row.get(x).copied().unwrap_or(0.0);
    if diag == 0 {
        return b;
    }
    let (sum, _) = coarse_open_sum(u_row, code_row, up, down, code_down, x);
    let u = u_row.get(x).copied().unwrap_or(0.0);
    b + sum - diag as f32 * u
}

/// Sum of the corrections across open faces at `x`, and how many faces that was.
#[inline]
fn coarse_open_sum(
    u_row: &[f32],
    code_row: &[u8],
    up: Option<&[f32]>,
    down: Option<&[f32]>,
    code_down: Option<&[u8]>,
    x: usize,
) -> (f32, u32) {
    let here = code_row.get(x).copied().unwrap_or(0);
    let mut sum = 0.0;
    let mut faces = 0;
    if here & 1 != 0 {
        sum += u_row.get(x + 1).copied().unwrap_or(0.0);
        faces += 1;
    }
    if let Some(w) = x.checked_sub(1) {
        if code_row.get(w).is_some_and(|c| c & 1 != 0) {
            sum += u_row.get(w).copied().unwrap_or(0.0);
            faces += 1;
        }
    }
    if here & 2 != 0 {
        sum += up.and_then(|u| u.get(x)).copied().unwrap_or(0.0);
        faces += 1;
    }
    if code_down.and_then(|d| d.get(x)).is_some_and(|c| c & 2 != 0) {
        sum += down.and_then(|d| d.get(x)).copied().unwrap_or(0.0);
        faces += 1;
    }
    (sum, faces)
}

/// One colour of a red-black SOR sweep of a coarse correction equation.
fn coarse_half_sweep(u: &mut [f32], b: &[f32], code: &[u8], w: usize, colour: usize, omega: f32) {
    if w == 0 {
        return;
    }
    let rows = u.len() / w;
    for y in 0..rows {
        let Some((lower, rest)) = u.split_at_mut_checked(y * w) else { break };
        let Some((mid, upper)) = rest.split_at_mut_checked(w) else { break };
        let down = lower.len().checked_sub(w).and_then(|s| lower.get(s..));
        let up = upper.get(..w);
        let (Some(b_row), Some(code_row)) =
            (b.get(y * w..(y + 1) * w), code.get(y * w..(y + 1) * w))
        else {
            break;
        };
        let code_down = y.checked_sub(1).and_then(|d| code.get(d * w..(d + 1) * w));
        let mut x = (colour + y) & 1;
        while x < w {
            let diag = coarse_diag(code_row, code_down, x);
            if diag > 0 {
                let (sum, _) = coarse_open_sum(mid, code_row, up, down, code_down, x);
                let bx = b_row.get(x).copied().unwrap_or(0.0);
                if let Some(v) = mid.get_mut(x) {
                    *v += omega * ((bx + sum) / diag as f32 - *v);
                }
            }
            x += 2;
        }
    }
}

/// The one residual computation of the solvers (walls at 0): returns the largest
/// |residual| `|(Σ_k V_k − n_c V_c) / n_c|` over the free cells with an open neighbour
/// (the mean of the open neighbours minus V_c), and with `restrict = Some((b, w))` also sums
/// each 2×2 block's `Σ_k V_k − n_c V_c` into `b`, a coarse grid `w` cells wide. With
/// `clamp = Some((lo, hi))` free potentials are first clamped into [lo, hi] (the maximum
/// principle; a no-op on the exact solution). A NaN anywhere gives infinity.
/// [`max_residual`] computes the same numbers on any grid.
fn residual_pass<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    clamp: Option<(f32, f32)>,
    mut restrict: Option<(&mut [f32], usize)>,
) -> f32 {
    if let Some((lo, hi)) = clamp {
        // Row by row: zipped `flatten`s cost a row-end test per cell on the chip.
        for (kind_row, pot_row) in kinds.iter().zip(pots.iter_mut()) {
            for (kind, pot) in kind_row.iter().zip(pot_row.iter_mut()) {
                if *kind as u8 == CellKind::Free as u8 {
                    *pot = clamp_into(*pot, lo, hi);
                }
            }
        }
    }
    let pots = &*pots;
    if let Some((b, _)) = restrict.as_mut() {
        b.fill(0.0);
    }
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let mut worst_bits = 0i32;
    for row in 0..H {
        let (Some(mid), Some(km)) = (pots.get(row), kinds.get(row)) else { break };
        let down = row.checked_sub(1).and_then(|r| pots.get(r)).unwrap_or(&zero);
        let up = pots.get(row + 1).unwrap_or(&zero);
        let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
        let ku = kinds.get(row + 1).unwrap_or(&walls);
        let mut counts = [0u8; W];
        let mut res = [0.0f32; W];
        row_counts(km, ku, kd, &mut counts);
        row_sums(mid, up, down, &mut res);
        worst_bits = worst_bits.max(row_residuals(&mut res, mid, km, &counts));
        if let Some((b, coarse_w)) = restrict.as_mut() {
            let Some(dst) = b.get_mut((row / 2) * *coarse_w..(row / 2 + 1) * *coarse_w) else {
                break;
            };
            for (j, slot) in dst.iter_mut().enumerate().take(W.div_ceil(2)) {
                let pair = res.get(2 * j).copied().unwrap_or(0.0)
                    + res.get(2 * j + 1).copied().unwrap_or(0.0);
                *slot += pair;
            }
        }
    }
    let worst = f32::from_bits(worst_bits as u32);
    if worst.is_nan() { f32::INFINITY } else { worst }
}

/// Turns a row's neighbour sums into residuals `Σ_k V_k − n V` (0 unless free with an open
/// neighbour) in place; returns the row's largest |residual / n| as [`abs_bits`].
#[inline]
fn row_residuals<const W: usize>(
    res: &mut [f32; W],
    mid: &[f32; W],
    km: &[CellKind; W],
    counts: &[u8; W],
) -> i32 {
    let mut worst = 0i32;
    for ((r, v), (c, k)) in res.iter_mut().zip(mid).zip(counts.iter().zip(km)) {
        let live = (*k as u8 == CellKind::Free as u8) & (*c > 0);
        let n = f32::from(*c);
        let x = *r - n * v;
        *r = if live { x } else { 0.0 };
        worst = worst.max(if live { abs_bits(x / n) } else { 0 });
    }
    worst
}

/// Adds each coarse correction to the free cells of its 2×2 block.
fn prolong_fine<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    u: &[f32],
    coarse_w: usize,
) {
    for (row, (pot_row, kind_row)) in pots.iter_mut().zip(kinds.iter()).enumerate() {
        let Some(src) = u.get((row / 2) * coarse_w..(row / 2 + 1) * coarse_w) else { break };
        // Whole pairs of columns unrolled (no inner loop per block on the chip), then the odd
        // last column, if any; `chunks_exact` of a constant 2 cannot panic.
        let pairs = pot_row.chunks_exact_mut(2).zip(kind_row.chunks_exact(2)).zip(src);
        for ((pair, kinds), e) in pairs {
            if let ([v0, v1], [k0, k1]) = (pair, kinds) {
                *v0 += if *k0 == CellKind::Free { *e } else { 0.0 };
                *v1 += if *k1 == CellKind::Free { *e } else { 0.0 };
            }
        }
        if W % 2 == 1 {
            if let (Some(v), Some(k), Some(e)) =
                (pot_row.last_mut(), kind_row.last(), src.get(W / 2))
            {
                *v += if *k == CellKind::Free { *e } else { 0.0 };
            }
        }
    }
}

/// Open-neighbour count (free or fixed) of every cell of a row, with the rows above and
/// below (walls beyond the grid edge).
#[inline]
fn row_counts<const W: usize>(
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    counts: &mut [u8; W],
) {
    // CellKind's discriminant has bit 0 set exactly for the open kinds (Free, Fixed).
    let open = |k: Option<&CellKind>| k.map_or(0, |k| *k as u8 & 1);
    // One pass, the interior columns first (both horizontal neighbours in the row), so
    // each count is stored once rather than read and written back by three loops.
    for c in 1..W - 1 {
        if let Some(n) = counts.get_mut(c) {
            *n = open(ku.get(c)) + open(kd.get(c)) + open(km.get(c + 1)) + open(km.get(c - 1));
        }
    }
    if let Some(n) = counts.first_mut() {
        *n = open(ku.first()) + open(kd.first()) + open(km.get(1));
    }
    if let Some(n) = counts.last_mut() {
        *n = open(ku.last()) + open(kd.last()) + open(km.get(W - 2));
    }
}

/// Sum of the four neighbours' potentials of every cell of a row (walls hold 0; 0 beyond
/// the edge).
#[inline]
fn row_sums<const W: usize>(mid: &[f32; W], up: &[f32; W], down: &[f32; W], sums: &mut [f32; W]) {
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    // Summed as ((up + down) + east) + west in every column; the edge holds 0.
    for c in 1..W - 1 {
        if let Some(s) = sums.get_mut(c) {
            *s = at(up, c) + at(down, c) + at(mid, c + 1) + at(mid, c - 1);
        }
    }
    if let Some(s) = sums.first_mut() {
        *s = at(up, 0) + at(down, 0) + at(mid, 1) + 0.0;
    }
    if let Some(s) = sums.last_mut() {
        *s = at(up, W - 1) + at(down, W - 1) + 0.0 + at(mid, W - 2);
    }
}

/// The stencil update every sweep here uses: `V ← V + w (Σ_k V_k − n V)`, so with
/// w = ω/n it is SOR toward the open-neighbour mean, and w = 0 leaves V alone.
#[inline(always)]
fn relax(v: f32, sum: f32, n: f32, w: f32) -> f32 {
    v + w * (sum - n * v)
}

/// Fills one row's stencil weights from the kinds: each cell's open-neighbour count `n` and
/// SOR weight `w` = ω/n (0 unless free with an open neighbour), even columns first (slot j
/// is column 2j) and odd columns from slot ⌈W/2⌉ (column 2j + 1), so the cells one colour
/// updates in a row sit next to each other.
#[inline]
fn fill_weights<const W: usize>(
    n_out: &mut [f32; W],
    w_out: &mut [f32; W],
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    omega: f32,
) {
    let mut counts = [0u8; W];
    row_counts(km, ku, kd, &mut counts);
    // n and ω/n by table (counts are 0..=4): the same bits as converting and dividing per
    // cell, without a conversion and a division per cell on the chip.
    let n_of = [0.0f32, 1.0, 2.0, 3.0, 4.0];
    let w_of = n_of.map(|n| if n > 0.0 { omega / n } else { 0.0 });
    let weights = |col: usize| -> (f32, f32) {
        let c = counts.get(col).copied().unwrap_or(0);
        let live = km.get(col).is_some_and(|k| *k as u8 == CellKind::Free as u8);
        let n = n_of.get(usize::from(c)).copied().unwrap_or(0.0);
        let w = if live { w_of.get(usize::from(c)).copied().unwrap_or(0.0) } else { 0.0 };
        (n, w)
    };
    // Even columns to slots 0.., odd ones to slots ⌈W/2⌉.., in one pass.
    let odd = W.div_ceil(2);
    for j in 0..W / 2 {
        let ((even_n, even_w), (odd_n, odd_w)) = (weights(2 * j), weights(2 * j + 1));
        if let (Some(n), Some(w)) = (n_out.get_mut(j), w_out.get_mut(j)) {
            (*n, *w) = (even_n, even_w);
        }
        if let (Some(n), Some(w)) = (n_out.get_mut(odd + j), w_out.get_mut(odd + j)) {
            (*n, *w) = (odd_n, odd_w);
        }
    }
    if W % 2 == 1 {
        let (last_n, last_w) = weights(W - 1);
        if let (Some(n), Some(w)) = (n_out.get_mut(W / 2), w_out.get_mut(W / 2)) {
            (*n, *w) = (last_n, last_w);
        }
    }
}

/// Most sweeps one pass of [`red_black_sweeps`] pipelines.
const MAX_PIPELINE_SWEEPS: usize = 8;

/// `sweeps` red-black SOR sweeps of the fine grid (walls at 0), as few passes over the rows
/// as `scratch` allows. In a pass of S sweeps, sweep j relaxes the red cells (col + row
/// even) of row t − 2j and then the black cells of row t − 2j − 1 at step t: every cell sees
/// exactly the neighbour values of S sweeps done one after the other, and each row's
/// weights are computed once for all of them. A pass keeps 2S rows of weights (4·S·W
/// floats) in `scratch`; with too little, one sweep at a time on the stack. Returns
/// the largest change of the last sweep when `TRACK`, else 0.
fn red_black_sweeps<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
    scratch: &mut [f32],
) -> f32 {
    let fits = (scratch.len() / (4 * W)).min(MAX_PIPELINE_SWEEPS);
    if fits == 0 {
        return red_black_sweeps_on_stack::<W, H, TRACK>(kinds, pots, omega, sweeps);
    }
    let mut done = 0;
    let mut max_update = 0.0;
    // Bounded by `sweeps`: every pass does at least one.
    while done < sweeps {
        let s = fits.min(sweeps - done);
        done += s;
        max_update = if TRACK && done == sweeps {
            red_black_pass::<W, H, true>(kinds, pots, omega, s, scratch)
        } else {
            red_black_pass::<W, H, false>(kinds, pots, omega, s, scratch)
        };
    }
    max_update
}

/// [`red_black_sweeps`] one sweep per pass with its weight rows on the stack, for grids too
/// wide for the scratch; apart, so the usual path's stack frame does not carry the buffer.
#[inline(never)]
fn red_black_sweeps_on_stack<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
) -> f32 {
    let mut rows = [[0.0f32; W]; 4];
    let buf = rows.as_flattened_mut();
    let mut max_update = 0.0;
    for done in 1..=sweeps {
        max_update = if TRACK && done == sweeps {
            red_black_pass::<W, H, true>(kinds, pots, omega, 1, buf)
        } else {
            red_black_pass::<W, H, false>(kinds, pots, omega, 1, buf)
        };
    }
    max_update
}

/// One pass of `s` pipelined sweeps (see [`red_black_sweeps`]); `buf` holds at least 4·s·W
/// floats.
fn red_black_pass<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    s: usize,
    buf: &mut [f32],
) -> f32 {
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let slots = 2 * s;
    let mut max_bits = 0i32;
    for step in 0..H + 2 * s {
        if let Some(km) = kinds.get(step) {
            let kd = step.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
            let ku = kinds.get(step + 1).unwrap_or(&walls);
            let k = step % slots;
            if let Some(pair) = buf.get_mut(2 * k * W..(2 * k + 2) * W) {
                if let Some((n, w)) = pair.split_at_mut_checked(W) {
                    if let (Ok(n), Ok(w)) = (n.try_into(), w.try_into()) {
                        fill_weights(n, w, km, ku, kd, omega);
                    }
                }
            }
        }
        for j in 0..s {
            let track = TRACK && j + 1 == s;
            // Red cells of row t − 2j, then black cells of the row below it, whose
            // neighbours are all red and up to date; both start at the column of parity
            // t − 2j. Inside the grid both go in one fused pass.
            let Some(red_row) = step.checked_sub(2 * j) else { continue };
            let first_odd = red_row & 1 == 1;
            let red = weight_slot::<W>(buf, red_row % slots).filter(|_| red_row < H);
            let black = red_row
                .checked_sub(1)
                .filter(|&b| b < H)
                .and_then(|b| weight_slot::<W>(buf, b % slots));
            let m = match (red, black) {
                (Some((rn, rw)), Some((bn, bw))) => match (track, first_odd) {
                    (false, false) => {
                        relax_row_pair::<W, H, 0, false>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (false, true) => {
                        relax_row_pair::<W, H, 1, false>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (true, false) => {
                        relax_row_pair::<W, H, 0, true>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (true, true) => {
                        relax_row_pair::<W, H, 1, true>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                },
                (Some((n, w)), None) | (None, Some((n, w))) => {
                    let row = if red.is_some() { red_row } else { red_row.saturating_sub(1) };
                    match (track, first_odd) {
                        (false, false) => relax_row::<W, H, 0, false>(pots, row, n, w, &zero),
                        (false, true) => relax_row::<W, H, 1, false>(pots, row, n, w, &zero),
                        (true, false) => relax_row::<W, H, 0, true>(pots, row, n, w, &zero),
                        (true, true) => relax_row::<W, H, 1, true>(pots, row, n, w, &zero),
                    }
                }
                (None, None) => 0,
            };
            max_bits = max_bits.max(m);
        }
    }
    f32::from_bits(max_bits as u32)
}

/// Slot `k` of a pass's weight rows: counts in `buf[2kW..(2k+1)W]`, weights after them.
#[inline(always)]
fn weight_slot<const W: usize>(buf: &[f32], k: usize) -> Option<(&[f32; W], &[f32; W])> {
    let n = buf.get(2 * k * W..(2 * k + 1) * W)?.try_into().ok()?;
    let w = buf.get((2 * k + 1) * W..(2 * k + 2) * W)?.try_into().ok()?;
    Some((n, w))
}

/// Relaxes the cells of row `row` in columns `FIRST`, `FIRST + 2`, … in place with the
/// deinterleaved weights of [`fill_weights`]; returns the largest change as [`abs_bits`]
/// when `TRACK`. In place is exact: an updated cell's horizontal neighbours are of the other
/// colour and not written here.
#[inline(always)]
fn relax_row<const W: usize, const H: usize, const FIRST: usize, const TRACK: bool>(
    pots: &mut [[f32; W]; H],
    row: usize,
    n: &[f32; W],
    w: &[f32; W],
    zero: &[f32; W],
) -> i32 {
    let Some((lower, rest)) = pots.split_at_mut_checked(row) else { return 0 };
    let Some((mid, upper)) = rest.split_first_mut() else { return 0 };
    let down = lower.last().unwrap_or(zero);
    let up = upper.first().unwrap_or(zero);
    let offset = if FIRST == 0 { 0 } else { W.div_ceil(2) };
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    let mut max_bits = 0i32;
    // Pairs (target, east neighbour) from column FIRST on; the west neighbour is the previous
    // pair's east one, carried in a register. Writing the east neighbour back unchanged makes
    // every store a whole pair. The grid edge is a wall holding 0.
    let mut west = if FIRST == 0 { 0.0 } else { at(mid, 0) };
    for j in 0..(W - FIRST) / 2 {
        let col = FIRST + 2 * j;
        let (v, east) = (at(mid, col), at(mid, col + 1));
        let sum = at(up, col) + at(down, col) + west + east;
        let new = relax(v, sum, at(n, offset + j), at(w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(new - v));
        }
        if let Some(slot) = mid.get_mut(col) {
            *slot = new;
        }
        if let Some(slot) = mid.get_mut(col + 1) {
            *slot = east;
        }
        west = east;
    }
    if (W - FIRST) % 2 == 1 {
        // The last column is a target with the edge to its east.
        let (col, j) = (W - 1, (W - 1 - FIRST) / 2);
        let v = at(mid, col);
        let sum = at(up, col) + at(down, col) + west;
        let new = relax(v, sum, at(n, offset + j), at(w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(new - v));
        }
        if let Some(slot) = mid.get_mut(col) {
            *slot = new;
        }
    }
    max_bits
}

/// The red cells of row `row` and then the black cells of row `row − 1` in one pass over
/// their common columns `FIRST`, `FIRST + 2`, …: the black cell's upper neighbour is the red
/// cell just relaxed, still in a register, and the red cell's lower neighbour is the black
/// cell's old value, loaded once for both. Sums and updates are exactly those of two
/// [`relax_row`] calls. Needs 1 ≤ `row` < H.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn relax_row_pair<const W: usize, const H: usize, const FIRST: usize, const TRACK: bool>(
    pots: &mut [[f32; W]; H],
    row: usize,
    red_n: &[f32; W],
    red_w: &[f32; W],
    black_n: &[f32; W],
    black_w: &[f32; W],
    zero: &[f32; W],
) -> i32 {
    let Some(below) = row.checked_sub(1) else { return 0 };
    let Some((lower, rest)) = pots.split_at_mut_checked(below) else { return 0 };
    let Some((black, rest)) = rest.split_first_mut() else { return 0 };
    let Some((red, upper)) = rest.split_first_mut() else { return 0 };
    let down = lower.last().unwrap_or(zero);
    let up = upper.first().unwrap_or(zero);
    let offset = if FIRST == 0 { 0 } else { W.div_ceil(2) };
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    let mut max_bits = 0i32;
    let mut relax_at = |red: &mut [f32; W], black: &mut [f32; W], j: usize, edge_west: bool| {
        let col = FIRST + 2 * j;
        let (red_v, black_v) = (at(red, col), at(black, col));
        let (red_west, black_west) =
            if edge_west { (0.0, 0.0) } else { (at(red, col - 1), at(black, col - 1)) };
        let (red_east, black_east) =
            if col + 1 < W { (at(red, col + 1), at(black, col + 1)) } else { (0.0, 0.0) };
        let red_sum = at(up, col) + black_v + red_west + red_east;
        let red_new = relax(red_v, red_sum, at(red_n, offset + j), at(red_w, offset + j));
        let black_sum = red_new + at(down, col) + black_west + black_east;
        let black_new = relax(black_v, black_sum, at(black_n, offset + j), at(black_w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(red_new - red_v)).max(abs_bits(black_new - black_v));
        }
        if let Some(slot) = red.get_mut(col) {
            *slot = red_new;
        }
        if let Some(slot) = black.get_mut(col) {
            *slot = black_new;
        }
    };
    // Columns with both horizontal neighbours in the grid, then the edge ones.
    for j in usize::from(FIRST == 0)..(W - FIRST) / 2 {
        relax_at(red, black, j, false);
    }
    if FIRST == 0 {
        relax_at(red, black, 0, true);
    }
    if (W - 1) % 2 == FIRST {
        relax_at(red, black, (W - 1 - FIRST) / 2, false);
    }
    max_bits
}

/// |x| as ordered integer bits: for non-negative floats the bit patterns sort like the
/// values (NaN above infinity), and an integer max reduction vectorises where a float one,
/// without reassociation, does not.
#[inline(always)]
fn abs_bits(x: f32) -> i32 {
    (x.to_bits() & 0x7fff_ffff) as i32
}

/// Largest |residual| of the discrete equation, `|mean of open neighbours − V_c|`, over the
/// free cells that have an open neighbour: the one stopping test of every solver here.
/// Wall potentials never enter (they are mirrors), whatever they hold; a NaN gives infinity.
pub fn max_residual<const W: usize, const H: usize>(grid: &LocalGrid<W, H>) -> f32 {
    let (kinds, pots) = (grid.kinds(), grid.potentials());
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let mut worst_bits = 0i32;
    for row in 0..H {
        let (Some(mid), Some(km)) = (pots.get(row), kinds.get(row)) else { break };
        let down = row.checked_sub(1).and_then(|r| pots.get(r)).unwrap_or(&zero);
        let up = pots.get(row + 1).unwrap_or(&zero);
        let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
        let ku = kinds.get(row + 1).unwrap_or(&walls);
        // The neighbours' values with walls read as 0, then the solvers' own formula.
        let open = |v: &[f32; W], k: &[CellKind; W]| -> [f32; W] {
            core::array::from_fn(|c| match (v.get(c), k.get(c)) {
                (Some(v), Some(k)) if !k.is_wall() => *v,
                _ => 0.0,
            })
        };
        let (mid_open, up_open, down_open) = (open(mid, km), open(up, ku), open(down, kd));
        let mut counts = [0u8; W];
        let mut res = [0.0f32; W];
        row_counts(km, ku, kd, &mut counts);
        row_sums(&mid_open, &up_open, &down_open, &mut res);
        worst_bits = worst_bits.max(row_residuals(&mut res, mid, km, &counts));
    }
    let worst = f32::from_bits(worst_bits as u32);
    if worst.is_nan() { f32::INFINITY } else { worst }
}

/// Plain lexicographic Gauss–Seidel (ω = 1, row 0 first, the same `relax` stencil and
/// [`max_residual`] stopping test as [`Solver::solve`]), from the grid's potentials: the
/// benchmark reference. Walls are set to 0 first. The residual, which after a lexicographic
/// sweep never exceeds that sweep's largest change, is checked after every sweep whose
/// largest change is within 8× the tolerance, and every 64th sweep.
pub fn gauss_seidel<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    max_sweeps: u32,
    tolerance: f32,
) -> SolveReport {
    let (kinds, pots) = grid.split_mut();
    for (kind, pot) in kinds.iter().flatten().zip(pots.iter_mut().flatten()) {
        if kind.is_wall() {
            *pot = 0.0;
        }
    }
    let walls = [CellKind::Unknown; W];
    let mut report = SolveReport {
        sweeps: 0,
        max_update: 0.0,
        residual: residual_pass(kinds, pots, None, None),
        converged: false,
    };
    for sweep in 0..max_sweeps {
        if report.residual <= tolerance {
            break;
        }
        let mut max_update = 0.0f32;
        for row in 0..H {
            let Some(km) = kinds.get(row) else { break };
            let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
            let ku = kinds.get(row + 1).unwrap_or(&walls);
            let mut counts = [0u8; W];
            row_counts(km, ku, kd, &mut counts);
            for (col, (k, c)) in km.iter().zip(&counts).enumerate() {
                if *k != CellKind::Free || *c == 0 {
                    continue;
                }
                let n = f32::from(*c);
                let sum = neighbour_sum(pots, col, row);
                if let Some(v) = pots.get_mut(row).and_then(|r| r.get_mut(col)) {
                    let new = relax(*v, sum, n, 1.0 / n);
                    max_update = max_update.max((new - *v).abs());
                    *v = new;
                }
            }
        }
        report.sweeps += 1;
        report.max_update = max_update;
        if max_update <= 8.0 * tolerance || sweep % 64 == 63 || sweep + 1 == max_sweeps {
            report.residual = residual_pass(kinds, pots, None, None);
        }
    }
    report.residual = residual_pass(kinds, pots, None, None);
    report.converged = report.residual <= tolerance;
    report
}

/// Lowest and highest fixed value.
fn fixed_range<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
) -> Result<(f32, f32), SolverError> {
    let mut range: Option<(f32, f32)> = None;
    for (kind, v) in grid.kinds().iter().flatten().zip(grid.potentials().iter().flatten()) {
        if *kind != CellKind::Fixed {
            continue;
        }
        if !v.is_finite() {
            return Err(SolverError::NonFiniteFixed);
        }
        range = Some(match range {
            None => (*v, *v),
            Some((lo, hi)) => (lo.min(*v), hi.max(*v)),
        });
    }
    match range {
        None => Err(SolverError::NoFixedCell),
        Some((lo, hi)) if lo == hi => Err(SolverError::NoSink),
        Some(r) => Ok(r),
    }
}

/// Sum of the four neighbours' potentials (walls hold 0 inside the solver; 0 beyond the edge).
#[inline]
fn neighbour_sum<const W: usize, const H: usize>(
    pots: &[[f32; W]; H],
    col: usize,
    row: usize,
) -> f32 {
    let at = |c: Option<usize>, r: Option<usize>| match (c, r) {
        (Some(c), Some(r)) => pots.get(r).and_then(|p| p.get(c)).copied().unwrap_or(0.0),
        _ => 0.0,
    };
    at(col.checked_add(1), Some(row))
        + at(col.checked_sub(1), Some(row))
        + at(Some(col), row.checked_add(1))
        + at(Some(col), row.checked_sub(1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reset_restores_the_hierarchy_of_new() {
        let mut solver = Solver::<64, 64>::new();
        let levels = solver.coarse_levels();
        assert!(levels > 0);
        solver.depth = 0;
        solver.levels = [Level { w: 0, h: 0, offset: 0 }; MAX_COARSE_LEVELS];
        solver.reset();
        assert_eq!(solver.coarse_levels(), levels);
        assert_eq!(solver.levels, Solver::<64, 64>::new().levels);
    }
    extern crate std;
    use proptest::prelude::*;
    use std::vec::Vec;

    /// Built at compile time, as a `static` control loop builds it.
    static CONST_SOLVER: Solver<64, 64> = Solver::new();
    const CONST_CONFIG: SolverConfig = SolverConfig::DEFAULT;

    #[test]
    fn const_new_builds_the_same_hierarchy() {
        let run = Solver::<64, 64>::new();
        assert_eq!(CONST_SOLVER.levels, run.levels);
        assert_eq!(CONST_SOLVER.coarse_levels(), 4);
        assert_eq!(CONST_CONFIG, SolverConfig::default());
        // Too big for the scratch: no coarse levels at all.
        assert_eq!(Solver::<200, 200>::new().coarse_levels(), 0);
    }

    /// A grid drawn as text, top row first: `.` free, `#` obstacle, `?` unknown, `S` the
    /// source (V = 1), `T` the sink (V = 0).
    fn drawn<const W: usize, const H: usize>(rows: &[&str]) -> LocalGrid<W, H> {
        assert_eq!(rows.len(), H);
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        for (i, line) in rows.iter().enumerate() {
            assert_eq!(line.len(), W, "row {i}");
            for (col, ch) in line.chars().enumerate() {
                let c = g.cell(col, H - 1 - i).unwrap();
                match ch {
                    '.' => g.set_kind(c, CellKind::Free),
                    '#' => g.set_kind(c, CellKind::Obstacle),
                    '?' => g.set_kind(c, CellKind::Unknown),
                    'S' => g.set_fixed(c, 1.0),
                    'T' => g.set_fixed(c, 0.0),
                    other => panic!("bad cell {other:?}"),
                }
            }
        }
        g
    }

    /// All free, a wall two cells thick across the middle three quarters of the height,
    /// source and sink on either side of it: the benchmark problem.
    fn wall_problem<const W: usize, const H: usize>() -> LocalGrid<W, H> {
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        for row in 0..H {
            for col in 0..W {
                let c = g.cell(col, row).unwrap();
                let wall = (col == W / 2 || col == W / 2 - 1) && row >= H / 8 && row < H - H / 8;
                g.set_kind(c, if wall { CellKind::Obstacle } else { CellKind::Free });
            }
        }
        g.place_source(g.cell(W / 4, H / 2).unwrap()).unwrap();
        g.place_sink(g.cell(3 * W / 4, H / 2).unwrap()).unwrap();
        g
    }

    /// A sensed disc (unknown outside), an inflated obstacle and a one-cell wall inside it,
    /// the source at the centre and the sink on the rim: a planner-shaped problem.
    fn disc_problem<const W: usize, const H: usize>() -> LocalGrid<W, H> {
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        let r = (W.min(H) / 2 - 2) as f32;
        for row in 0..H {
            for col in 0..W {
                let (dx, dy) = (col as f32 - (W / 2) as f32, row as f32 - (H / 2) as f32);
                let c = g.cell(col, row).unwrap();
                let inside = dx * dx + dy * dy <= r * r;
                let block = (dx - 6.0).abs() < 2.5 && dy.abs() < r * 0.6;
                let thin = col == W / 2 - 8 && row > H / 2 - 10 && row < H / 2 + 12;
                let kind = if !inside {
                    CellKind::Unknown
                } else if block || thin {
                    CellKind::Obstacle
                } else {
                    CellKind::Free
                };
                g.set_kind(c, kind);
            }
        }
        g.inflate_obstacles(0.2);
        g.place_source(g.centre_cell()).unwrap();
        g.place_sink(g.cell(W / 2 + r as usize - 1, H / 2).unwrap()).unwrap();
        g
    }

    fn free_values<const W: usize, const H: usize>(g: &LocalGrid<W, H>) -> Vec<f32> {
        g.kinds()
            .iter()
            .flatten()
            .zip(g.potentials().iter().flatten())
            .filter(|(k, _)| **k == CellKind::Free)
            .map(|(_, v)| *v)
            .collect()
    }

    fn tight() -> SolverConfig {
        // f32 rounding leaves a residual of about 1e-7.
        SolverConfig { max_sweeps: 2000, tolerance: 5e-7, ..SolverConfig::default() }
    }

    /// A grid whose edge ring is fixed at `f(col, row)` and whose inside is free.
    fn dirichlet_box<const W: usize, const H: usize>(
        f: impl Fn(f32, f32) -> f32,
    ) -> LocalGrid<W, H> {
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        for row in 0..H {
            for col in 0..W {
                let c = g.cell(col, row).unwrap();
                if col == 0 || row == 0 || col == W - 1 || row == H - 1 {
                    g.set_fixed(c, f(col as f32, row as f32));
                } else {
                    g.set_kind(c, CellKind::Free);
                }
            }
        }
        g
    }

    fn max_error<const W: usize, const H: usize>(
        g: &LocalGrid<W, H>,
        f: impl Fn(f32, f32) -> f32,
    ) -> f32 {
        let mut worst = 0.0f32;
        for row in 0..H {
            for col in 0..W {
                let c = g.cell(col, row).unwrap();
                worst = worst.max((g.potential(c) - f(col as f32, row as f32)).abs());
            }
        }
        worst
    }

    #[test]
    fn linear_and_saddle_fields_are_reproduced_to_f32_precision() {
        let linear = |x: f32, y: f32| 0.2 + 0.02 * x + 0.015 * y;
        let saddle =
            |x: f32, y: f32| 0.5 + ((x - 11.5) * (x - 11.5) - (y - 9.5) * (y - 9.5)) / 400.0;
        for f in [&linear as &dyn Fn(f32, f32) -> f32, &saddle] {
            let mut g = dirichlet_box::<24, 20>(f);
            // Run to the f32 floor: the stopping test cannot be met, the budget ends it.
            let cfg = SolverConfig { tolerance: 1e-9, max_sweeps: 400, ..tight() };
            let r = Solver::<24, 20>::new().solve(&mut g, &cfg, Start::Cold).unwrap();
            assert!(r.residual < 2e-7, "{r:?}");
            let err = max_error(&g, f);
            assert!(err < 5e-7, "error {err}");
        }
    }

    #[test]
    fn a_smooth_harmonic_field_converges_as_h_shrinks() {
        // u = e^{π x} sin(π y) / e^π on the unit square, sampled at cell centres.
        fn error<const N: usize>() -> f32 {
            use core::f32::consts::PI;
            let u = move |col: f32, row: f32| {
                let (x, y) = ((col + 0.5) / N as f32, (row + 0.5) / N as f32);
                libm::expf(PI * (x - 1.0)) * libm::sinf(PI * y)
            };
            let mut g = dirichlet_box::<N, N>(u);
            let cfg = SolverConfig { tolerance: 1e-8, max_sweeps: 4000, ..tight() };
            Solver::<N, N>::new().solve(&mut g, &cfg, Start::Cold).unwrap();
            max_error(&g, u)
        }
        let (e8, e16, e32) = (error::<8>(), error::<16>(), error::<32>());
        // Second order: each halving of h divides the error by about four.
        assert!(e16 < e8 / 3.0 && e32 < e16 / 3.0, "{e8} {e16} {e32}");
    }

    /// Solves the same masked five-point system in f64 with a dense LU.
    fn dense_solution<const W: usize, const H: usize>(g: &LocalGrid<W, H>) -> Vec<Option<f64>> {
        let kind = |c: usize, r: usize| g.kind(g.cell(c, r).unwrap());
        let mut index = std::vec![None; W * H];
        let mut n = 0;
        for r in 0..H {
            for c in 0..W {
                if kind(c, r) == CellKind::Free {
                    index[r * W + c] = Some(n);
                    n += 1;
                }
            }
        }
        let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
        let mut b = nalgebra::DVector::<f64>::zeros(n);
        for r in 0..H {
            for c in 0..W {
                let Some(i) = index[r * W + c] else { continue };
                let mut open = 0.0;
                for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                    let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                    if nc < 0 || nr < 0 || nc >= W as i64 || nr >= H as i64 {
                        continue;
                    }
                    let (nc, nr) = (nc as usize, nr as usize);
                    match kind(nc, nr) {
                        CellKind::Free => {
                            a[(i, index[nr * W + nc].unwrap())] -= 1.0;
                            open += 1.0;
                        }
                        CellKind::Fixed => {
                            b[i] += f64::from(g.potential(g.cell(nc, nr).unwrap()));
                            open += 1.0;
                        }
                        _ => {}
                    }
                }
                a[(i, i)] += if open > 0.0 { open } else { 1.0 };
            }
        }
        let x = a.lu().solve(&b).unwrap();
        index.iter().map(|i| i.map(|i| x[i])).collect()
    }

    const SMALL: [&str; 10] = [
        "????????????",
        "?..........?",
        "?..####....?",
        "?S.#..#..#.?",
        "?..#..#..#.?",
        "?.....#..#T?",
        "?..##.#....?",
        "?.........??",
        "?......?..??",
        "????????????",
    ];

    #[test]
    fn matches_a_dense_f64_solve_on_a_small_grid_with_obstacles() {
        let mut g = drawn::<12, 10>(&SMALL);
        let exact = dense_solution(&g);
        let r = Solver::<12, 10>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
        assert!(r.converged, "{r:?}");
        let mut gs = drawn::<12, 10>(&SMALL);
        assert!(gauss_seidel(&mut gs, 20_000, 1e-7).converged);
        for r in 0..10 {
            for c in 0..12 {
                let Some(x) = exact[r * 12 + c] else { continue };
                let cell = g.cell(c, r).unwrap();
                let (mg, gsv) = (g.potential(cell), gs.potential(cell));
                assert!((f64::from(mg) - x).abs() < 1e-4, "({c},{r}) {mg} vs {x}");
                assert!((f64::from(gsv) - x).abs() < 1e-4, "({c},{r}) GS {gsv} vs {x}");
            }
        }
    }

    #[test]
    fn every_value_obeys_the_maximum_principle() {
        for budget in [1, 2, 5, 9, 14, 30, 200] {
            let cfg = SolverConfig { max_sweeps: budget, ..SolverConfig::default() };
            let mut a = wall_problem::<64, 64>();
            let mut b = disc_problem::<64, 64>();
            Solver::<64, 64>::new().solve(&mut a, &cfg, Start::Cold).unwrap();
            Solver::<64, 64>::new().solve(&mut b, &cfg, Start::Cold).unwrap();
            for v in free_values(&a).into_iter().chain(free_values(&b)) {
                assert!((0.0..=1.0).contains(&v), "budget {budget}: {v}");
            }
        }
    }

    #[test]
    fn neumann_walls_carry_no_flux() {
        // A channel with a wall in it and a closed room off it through a one-cell door.
        let rows = [
            "####################",
            "#..................#",
            "#S.......#.........#",
            "#........#........T#",
            "#..................#",
            "######.#############",
            "#..................#",
            "#..................#",
            "####################",
        ];
        let mut g = drawn::<20, 9>(&rows);
        let r = Solver::<20, 9>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
        assert!(r.converged, "{r:?}");
        let v = |c: usize, row: usize| f64::from(g.potential(g.cell(c, 8 - row).unwrap()));
        let open = |c: usize, row: usize| !g.kind(g.cell(c, 8 - row).unwrap()).is_wall();
        // Flux between columns c and c+1 over the channel rows: the same at every section,
        // so none leaks into the walls.
        let flux = |c: usize| -> f64 {
            (1..5)
                .filter(|&row| open(c, row) && open(c + 1, row))
                .map(|row| v(c, row) - v(c + 1, row))
                .sum()
        };
        let first = flux(2);
        assert!(first > 0.0);
        for c in 2..17 {
            assert!((flux(c) - first).abs() < 1e-3 * first, "section {c}: {} vs {first}", flux(c));
        }
        // The room behind the door has no sink: its potential is flat.
        let room: Vec<f64> = (6..8)
            .flat_map(|row| (1..19).map(move |c| (c, row)))
            .map(|(c, row)| v(c, row))
            .collect();
        let spread = room.iter().cloned().fold(f64::MIN, f64::max)
            - room.iter().cloned().fold(f64::MAX, f64::min);
        assert!(spread < 1e-4, "room spread {spread}");
    }

    #[test]
    fn max_sweeps_is_never_exceeded() {
        for budget in 1..80 {
            let cfg = SolverConfig { max_sweeps: budget, ..SolverConfig::default() };
            for start in [Start::Cold, Start::Warm] {
                let mut g = disc_problem::<64, 64>();
                let r = Solver::<64, 64>::new().solve(&mut g, &cfg, start).unwrap();
                assert!(r.sweeps <= budget, "{budget}: {r:?}");
                assert_eq!(r.converged, r.residual <= cfg.tolerance);
                assert_eq!(r.residual, max_residual(&g));
            }
        }
        let mut g = wall_problem::<32, 32>();
        let r = Solver::<32, 32>::new()
            .smooth(&mut g, &SolverConfig { max_sweeps: 7, ..SolverConfig::default() });
        assert_eq!(r.map(|r| r.sweeps), Ok(7));
    }

    #[test]
    fn bad_settings_are_errors_naming_the_field() {
        let mut g = wall_problem::<16, 16>();
        let mut s = Solver::<16, 16>::new();
        for omega in [0.0, -1.0, 2.0, 2.5, f32::NAN] {
            let cfg = SolverConfig { omega, ..SolverConfig::default() };
            assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::BadOmega));
        }
        for tolerance in [0.0, -1e-5, f32::NAN, f32::INFINITY] {
            let cfg = SolverConfig { tolerance, ..SolverConfig::default() };
            assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::BadTolerance));
        }
        let cfg = SolverConfig { max_sweeps: 0, ..SolverConfig::default() };
        assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::ZeroSweeps));
        assert_eq!(s.smooth(&mut g, &cfg), Err(SolverError::ZeroSweeps));
        assert!(SolverConfig::default().validate().is_ok());
        assert!(std::format!("{}", SolverError::BadOmega).contains("omega"));
    }

    #[test]
    fn a_grid_without_a_sink_is_an_error() {
        let mut s = Solver::<16, 16>::new();
        let cfg = SolverConfig::default();
        let mut none = drawn::<16, 16>(&["................"; 16]);
        assert_eq!(s.solve(&mut none, &cfg, Start::Cold), Err(SolverError::NoFixedCell));
        let mut source_only = none.clone();
        source_only.place_source(source_only.centre_cell()).unwrap();
        assert_eq!(s.solve(&mut source_only, &cfg, Start::Cold), Err(SolverError::NoSink));
        let mut nan = source_only.clone();
        nan.set_fixed(nan.cell(1, 1).unwrap(), f32::NAN);
        assert_eq!(s.solve(&mut nan, &cfg, Start::Warm), Err(SolverError::NonFiniteFixed));
    }

    #[test]
    fn a_source_inside_an_obstacle_is_refused() {
        let mut g = drawn::<8, 8>(&["........"; 8]);
        let c = g.cell(3, 3).unwrap();
        g.set_kind(c, CellKind::Obstacle);
        assert_eq!(g.place_source(c), Err(crate::grid::GridError::Blocked));
        g.set_kind(c, CellKind::Unknown);
        assert_eq!(g.place_sink(c), Err(crate::grid::GridError::Blocked));
        assert_eq!(g.kind(c), CellKind::Unknown);
    }

    #[test]
    fn every_omega_converges_within_the_default_budget() {
        for omega in [0.3, 0.7, 1.0, 1.2, 1.5, 1.7, 1.9, 1.99] {
            let cfg = SolverConfig { omega, ..SolverConfig::default() };
            let mut a = wall_problem::<64, 64>();
            let mut b = disc_problem::<64, 64>();
            let ra = Solver::<64, 64>::new().solve(&mut a, &cfg, Start::Cold).unwrap();
            let rb = Solver::<64, 64>::new().solve(&mut b, &cfg, Start::Cold).unwrap();
            // Under-relaxed smoothing (ω < 1) is slower, but must stay bounded.
            if omega >= 1.0 {
                assert!(ra.converged && rb.converged, "omega {omega}: {ra:?} {rb:?}");
            }
            assert!(ra.residual.is_finite() && rb.residual.is_finite());
        }
    }

    #[test]
    fn multigrid_beats_gauss_seidel_by_far_in_work_and_error() {
        let mut mg = wall_problem::<32, 32>();
        let mut gs = mg.clone();
        let exact = dense_solution(&mg);
        let r =
            Solver::<32, 32>::new().solve(&mut mg, &SolverConfig::default(), Start::Cold).unwrap();
        let g = gauss_seidel(&mut gs, 100_000, 1e-5);
        assert!(r.converged && g.converged);
        assert!(r.sweeps * 20 < g.sweeps, "{r:?} vs {g:?}");
        // The same residual leaves Gauss–Seidel far from the solution along its slow modes.
        let error = |grid: &LocalGrid<32, 32>| {
            let values = exact.iter().enumerate().filter_map(|(i, x)| {
                let v = grid.potential(grid.cell(i % 32, i / 32).unwrap());
                x.map(|x| (f64::from(v) - x).abs())
            });
            values.fold(0.0, f64::max)
        };
        let (e_mg, e_gs) = (error(&mg), error(&gs));
        assert!(e_mg < 1e-3 && e_mg < e_gs, "multigrid {e_mg}, Gauss–Seidel {e_gs}");
    }

    #[test]
    fn a_warm_start_from_a_solution_needs_only_the_check() {
        let mut g = disc_problem::<64, 64>();
        let mut s = Solver::<64, 64>::new();
        let cfg = SolverConfig::default();
        assert!(s.solve(&mut g, &cfg, Start::Cold).unwrap().converged);
        let before = free_values(&g);
        let r = s.solve(&mut g, &cfg, Start::Warm).unwrap();
        assert_eq!((r.sweeps, r.converged), (1, true));
        assert_eq!(before, free_values(&g));
        // A warm start from garbage is clamped, and still converges.
        for (k, c) in [(0usize, f32::NAN), (1, 7.0), (2, -3.0)] {
            g.set_potential(g.cell(30 + k, 32).unwrap(), c);
        }
        let r = s.solve(&mut g, &cfg, Start::Warm).unwrap();
        assert!(r.converged, "{r:?}");
    }

    #[test]
    fn grids_too_big_for_the_coarse_scratch_fall_back_to_sor() {
        assert_eq!(Solver::<64, 64>::new().coarse_levels(), 4);
        assert_eq!(Solver::<32, 32>::new().coarse_levels(), 3);
        assert_eq!(Solver::<5, 4>::new().coarse_levels(), 1);
        assert_eq!(Solver::<4, 4>::new().coarse_levels(), 0);
        let mut s = Solver::<80, 80>::new();
        assert_eq!(s.coarse_levels(), 0);
        let mut g = wall_problem::<80, 80>();
        let cfg = SolverConfig { omega: 1.95, max_sweeps: 3000, tolerance: 1e-5 };
        let r = s.solve(&mut g, &cfg, Start::Cold).unwrap();
        assert!(r.converged, "{r:?}");
        // Wider than the scratch holds weight rows for: one sweep per pass on the stack.
        let mut strip = LocalGrid::<700, 6>::new(0.1).unwrap();
        for row in 0..6 {
            for col in 0..40 {
                strip.set_kind(strip.cell(col, row).unwrap(), CellKind::Free);
            }
        }
        strip.place_source(strip.cell(3, 2).unwrap()).unwrap();
        strip.place_sink(strip.cell(36, 3).unwrap()).unwrap();
        let exact = dense_solution(&strip);
        let cfg = SolverConfig { omega: 1.8, max_sweeps: 3000, tolerance: 5e-7 };
        let r = Solver::<700, 6>::new().solve(&mut strip, &cfg, Start::Cold).unwrap();
        assert!(r.converged, "{r:?}");
        for (i, x) in exact.iter().enumerate() {
            if let Some(x) = x {
                let v = strip.potential(strip.cell(i % 700, i / 700).unwrap());
                assert!((f64::from(v) - x).abs() < 1e-4, "{i}: {v} vs {x}");
            }
        }
    }

    #[test]
    fn odd_sizes_solve_like_even_ones() {
        let mut g = wall_problem::<37, 23>();
        let exact = dense_solution(&g);
        let r = Solver::<37, 23>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
        assert!(r.converged, "{r:?}");
        for (i, x) in exact.iter().enumerate() {
            let Some(x) = x else { continue };
            let v = g.potential(g.cell(i % 37, i / 37).unwrap());
            assert!((f64::from(v) - x).abs() < 1e-4);
        }
    }

    #[test]
    fn max_residual_ignores_what_walls_hold() {
        let mut g = disc_problem::<32, 32>();
        Solver::<32, 32>::new().solve(&mut g, &SolverConfig::default(), Start::Cold).unwrap();
        let clean = max_residual(&g);
        for row in 0..32 {
            for col in 0..32 {
                let c = g.cell(col, row).unwrap();
                if g.kind(c).is_wall() {
                    g.set_potential(c, 123.0);
                }
            }
        }
        assert_eq!(max_residual(&g), clean);
        let c = g.cell(16, 20).unwrap();
        g.set_kind(c, CellKind::Free);
        g.set_potential(c, f32::NAN);
        assert_eq!(max_residual(&g), f32::INFINITY);
    }

    #[test]
    fn grid_and_solver_fit_the_memory_budget() {
        let grid = core::mem::size_of::<LocalGrid<64, 64>>();
        let solver = core::mem::size_of::<Solver<64, 64>>();
        std::eprintln!("LocalGrid<64, 64>: {grid} B, Solver<64, 64>: {solver} B");
        assert!(grid <= 20 * 1024 + 64, "grid {grid} B");
        assert!(solver <= 12 * 1024 + 256, "solver {solver} B");
        assert!(grid + solver <= 33 * 1024, "{grid} + {solver} B");
    }

    fn kind_strategy() -> impl Strategy<Value = CellKind> {
        prop_oneof![
            6 => Just(CellKind::Free),
            2 => Just(CellKind::Obstacle),
            1 => Just(CellKind::Unknown),
            1 => Just(CellKind::Fixed),
        ]
    }

    proptest! {
        #[test]
        fn random_grids_give_bounded_finite_fields(
            kinds in proptest::collection::vec(kind_strategy(), 20 * 18),
            values in proptest::collection::vec(-2.0f32..3.0, 20 * 18),
            fixed in proptest::collection::vec(0.0f32..1.0, 20 * 18),
            omega in 0.05f32..1.99,
            max_sweeps in 1u32..120,
            warm in any::<bool>(),
        ) {
            let mut g = LocalGrid::<20, 18>::new(0.1).unwrap();
            for (i, ((k, v), f)) in kinds.iter().zip(&values).zip(&fixed).enumerate() {
                let c = g.cell(i % 20, i / 20).unwrap();
                g.set_kind(c, *k);
                g.set_potential(c, if *k == CellKind::Fixed { *f } else { *v });
            }
            let cfg = SolverConfig { omega, max_sweeps, tolerance: 1e-5 };
            let start = if warm { Start::Warm } else { Start::Cold };
            match Solver::<20, 18>::new().solve(&mut g, &cfg, start) {
                Ok(r) => {
                    prop_assert!(r.sweeps <= max_sweeps);
                    prop_assert!(r.residual.is_finite());
                    let (lo, hi) = fixed_range(&g).unwrap();
                    for v in free_values(&g) {
                        prop_assert!(v.is_finite() && lo <= v && v <= hi, "{} not in [{}, {}]", v, lo, hi);
                    }
                }
                Err(e) => prop_assert!(matches!(e, SolverError::NoFixedCell | SolverError::NoSink)),
            }
        }
    }
}
