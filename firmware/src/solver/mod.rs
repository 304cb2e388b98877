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
//! correction-scheme multigrid: each cycle measures the residual and restricts it to the
//! first coarse grid in one pass, runs a V-cycle over the coarse levels, adds the correction
//! to the fine grid and takes two red-black sweeps. The multigrid smooths with ω capped at
//! [`MULTIGRID_MAX_OMEGA`], and should its residual ever grow the call finishes with plain
//! SOR at the configured ω. Grids whose coarse hierarchy does not fit the scratch are solved
//! by plain red-black SOR.
//!
//! **Bounds.** Every call's work is at most [`SolverConfig::max_sweeps`] fine-grid sweep
//! equivalents, coarse work counted by its share of the fine cells and every residual pass
//! as a sweep; a cycle starts only if it and the check after it fit. Free potentials are
//! clamped into the range of the fixed values before every residual pass, so the maximum
//! principle holds for whatever field a call returns. Inside the solver wall cells hold
//! potential 0, so a neighbour sum needs no mask.
//!
//! **Where things are.** This file: the settings, the report, the errors and the solve loop
//! ([`Solver::solve`], [`Solver::smooth`]). Beside it:
//! - `sor.rs`: the red-black SOR update of the fine grid — the formula, its one row kernel
//!   and the pipelined sweep schedule;
//! - `multigrid.rs`: the coarse levels, their operator, restriction, prolongation and the
//!   V-cycle;
//! - `residual.rs`: the residual of the discrete equation, the one stopping test
//!   ([`max_residual`]), with the restriction to the first coarse grid fused in;
//! - `reference.rs`: plain Gauss–Seidel ([`gauss_seidel`]), the benchmark reference;
//! - [`problems`]: the standard benchmark problem every bench and test solves.

use crate::grid::{CellKind, LocalGrid};

mod multigrid;
pub mod problems;
mod reference;
mod residual;
mod sor;

pub use multigrid::{COARSEST_SIDE, MAX_COARSE_CELLS, MAX_COARSE_LEVELS, MULTIGRID_MAX_OMEGA};
pub use reference::gauss_seidel;
pub use residual::max_residual;

use multigrid::{FINE_SWEEPS, Level};

/// Plain red-black SOR sweeps between residual checks when there are no coarse levels.
const SOR_SWEEPS_PER_CHECK: usize = 4;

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
            clamp_free(kinds, pots, lo, hi);
            let b = if multigrid { self.first_rhs_mut() } else { None };
            report.residual = residual::residual::<W, H, false>(kinds, pots, b);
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
                report.max_update =
                    sor::red_black_sweeps(kinds, pots, mg_omega, FINE_SWEEPS, &mut self.coarse);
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
                sor::red_black_sweeps(kinds, pots, cfg.omega, sweeps, &mut self.coarse);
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
        let max_update = sor::red_black_sweeps(kinds, pots, cfg.omega, sweeps, &mut self.coarse);
        clamp_free(kinds, pots, lo, hi);
        let residual = residual::residual::<W, H, false>(kinds, pots, None);
        Ok(SolveReport {
            sweeps: cfg.max_sweeps,
            max_update,
            residual,
            converged: residual <= cfg.tolerance,
        })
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

/// Clamps every free potential into [lo, hi], NaN kept (the maximum principle, before each
/// residual pass; a no-op on the exact solution).
fn clamp_free<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    lo: f32,
    hi: f32,
) {
    // Row by row: zipped `flatten`s cost a row-end test per cell on the chip.
    for (kind_row, pot_row) in kinds.iter().zip(pots.iter_mut()) {
        for (kind, pot) in kind_row.iter().zip(pot_row.iter_mut()) {
            if *kind as u8 == CellKind::Free as u8 {
                *pot = clamp_into(*pot, lo, hi);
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

#[cfg(test)]
mod tests;
