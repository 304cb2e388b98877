//! SOR solver for the local Laplace problem of Eq. 3.
//!
//! Sits after the planner in DESIGN.md's flow: the planner has rasterised Ω_s into a
//! [`LocalGrid`] with the source q_s (V = 1) and the sink q_p (V = 0) fixed; this module
//! solves ∇²V = 0 on it with ∂V/∂n = 0 on every wall (obstacle, unknown, the outer edge) and
//! hands the field to [`crate::field`].
//!
//! The discrete equation at a free cell c is the masked five-point stencil
//! `V_c = (1/n_c) Σ_{open k} V_k`, the mean over its n_c non-wall neighbours (a wall
//! neighbour mirrors V_c, which is ∂V/∂n = 0 on the face between them). Fixed cells keep
//! their value. [`max_residual`] is the one stopping test every solver here uses.

use crate::grid::{CellKind, LocalGrid};

/// Solver settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverConfig {
    /// Relaxation factor ω of the red-black SOR sweeps, in (0, 2).
    pub omega: f32,
    /// Hard bound on the work of one call, in fine-grid sweep equivalents.
    pub max_sweeps: u32,
    /// Stop once [`max_residual`] is at or below this (potential units, V in [0, 1]).
    pub tolerance: f32,
}

impl Default for SolverConfig {
    /// ω = 1.9, 400 sweeps, tolerance 1e-5.
    fn default() -> Self {
        Self { omega: 1.9, max_sweeps: 400, tolerance: 1e-5 }
    }
}

impl SolverConfig {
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
    /// From scratch: free potentials are initialised from a coarse-grid solve.
    Cold,
    /// From the grid's current potentials (a plan may span control cycles).
    Warm,
}

/// What one call did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    /// Work done, in fine-grid sweep equivalents; never above `max_sweeps`.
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
    /// No fixed (Dirichlet) cell: the problem has no unique solution.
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
    /// Per cell: its open-neighbour count if it is free, else 0.
    open_count: [[u8; W]; H],
}

impl<const W: usize, const H: usize> Default for Solver<W, H> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const W: usize, const H: usize> Solver<W, H> {
    /// A solver with zeroed scratch.
    pub fn new() -> Self {
        Self { open_count: [[0; W]; H] }
    }

    /// Solves Eq. 3 on `grid` in place, doing at most `cfg.max_sweeps` sweeps' work.
    ///
    /// Wall cells' potentials are set to 0 (they carry no value). A warm start clamps free
    /// potentials into the range of the fixed values first (which also clears NaNs).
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
        self.prepare(grid, start, lo, hi);
        let mut report = SolveReport {
            sweeps: 0,
            max_update: 0.0,
            residual: max_residual(grid),
            converged: false,
        };
        for _ in 0..cfg.max_sweeps {
            if report.residual <= cfg.tolerance {
                break;
            }
            report.max_update = self.red_black_sweep(grid, cfg.omega);
            report.sweeps += 1;
            report.residual = max_residual(grid);
        }
        report.converged = report.residual <= cfg.tolerance;
        Ok(report)
    }

    /// Fills the open-count scratch and puts the potentials into the solver's invariant:
    /// walls at 0, free cells within [lo, hi] (0 on a cold start).
    fn prepare(&mut self, grid: &mut LocalGrid<W, H>, start: Start, lo: f32, hi: f32) {
        let (kinds, pots) = grid.split_mut();
        for (row, (counts, (kind_row, pot_row))) in
            self.open_count.iter_mut().zip(kinds.iter().zip(pots.iter_mut())).enumerate()
        {
            for (col, (count, (kind, pot))) in
                counts.iter_mut().zip(kind_row.iter().zip(pot_row.iter_mut())).enumerate()
            {
                *count = 0;
                match kind {
                    CellKind::Unknown | CellKind::Obstacle => *pot = 0.0,
                    CellKind::Fixed => {}
                    CellKind::Free => {
                        *count = open_neighbours(kinds, col, row);
                        *pot = match start {
                            Start::Cold => lo,
                            Start::Warm if pot.is_nan() => lo,
                            Start::Warm => pot.clamp(lo, hi),
                        };
                    }
                }
            }
        }
    }

    /// One red-black SOR sweep (red cells, col + row even, first); returns the largest change.
    fn red_black_sweep(&mut self, grid: &mut LocalGrid<W, H>, omega: f32) -> f32 {
        let (_, pots) = grid.split_mut();
        let mut max_update = 0.0f32;
        for colour in 0..2 {
            for row in 0..H {
                for col in 0..W {
                    if (row + col) % 2 != colour {
                        continue;
                    }
                    let n = self.open_count.get(row).and_then(|r| r.get(col)).copied().unwrap_or(0);
                    if n == 0 {
                        continue;
                    }
                    let sum = neighbour_sum(pots, col, row);
                    if let Some(v) = pots.get_mut(row).and_then(|r| r.get_mut(col)) {
                        let delta = omega * (sum / f32::from(n) - *v);
                        *v += delta;
                        max_update = max_update.max(delta.abs());
                    }
                }
            }
        }
        max_update
    }
}

/// Largest |residual| of the discrete equation, `|mean of open neighbours − V_c|`, over the
/// free cells that have an open neighbour: the one stopping test of every solver here.
pub fn max_residual<const W: usize, const H: usize>(grid: &LocalGrid<W, H>) -> f32 {
    residual_of(grid.kinds(), grid.potentials())
}

/// Plain lexicographic Gauss–Seidel (ω = 1, row 0 first) with the same stencil and stopping
/// test as [`Solver::solve`], starting from the grid's potentials: the benchmark reference.
/// Does not check the grid; walls keep whatever potential they hold.
pub fn gauss_seidel<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    max_sweeps: u32,
    tolerance: f32,
) -> SolveReport {
    let mut report =
        SolveReport { sweeps: 0, max_update: 0.0, residual: max_residual(grid), converged: false };
    let (kinds, pots) = grid.split_mut();
    for _ in 0..max_sweeps {
        if report.residual <= tolerance {
            break;
        }
        let mut max_update = 0.0f32;
        for row in 0..H {
            for col in 0..W {
                if kinds.get(row).and_then(|r| r.get(col)) != Some(&CellKind::Free) {
                    continue;
                }
                let Some(v) = pots.get(row).and_then(|r| r.get(col)).copied() else { continue };
                let Some(mean) = open_mean(kinds, pots, col, row) else { continue };
                if let Some(slot) = pots.get_mut(row).and_then(|r| r.get_mut(col)) {
                    max_update = max_update.max((mean - v).abs());
                    *slot = mean;
                }
            }
        }
        report.sweeps += 1;
        report.max_update = max_update;
        report.residual = residual_of(kinds, pots);
    }
    report.converged = report.residual <= tolerance;
    report
}

/// [`max_residual`] on split borrows.
fn residual_of<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &[[f32; W]; H],
) -> f32 {
    let mut worst = 0.0f32;
    for (row, (kind_row, pot_row)) in kinds.iter().zip(pots.iter()).enumerate() {
        for (col, (kind, v)) in kind_row.iter().zip(pot_row.iter()).enumerate() {
            if *kind != CellKind::Free {
                continue;
            }
            if let Some(mean) = open_mean(kinds, pots, col, row) {
                let r = (mean - *v).abs();
                if r.is_nan() {
                    return f32::INFINITY;
                }
                worst = worst.max(r);
            }
        }
    }
    worst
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

/// Whether the cell at (col, row) exists and is not a wall.
#[inline]
fn is_open<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    col: Option<usize>,
    row: Option<usize>,
) -> bool {
    match (col, row) {
        (Some(c), Some(r)) => kinds.get(r).and_then(|k| k.get(c)).is_some_and(|k| !k.is_wall()),
        _ => false,
    }
}

/// How many of the four neighbours of (col, row) are open.
fn open_neighbours<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    col: usize,
    row: usize,
) -> u8 {
    let (c, r) = (Some(col), Some(row));
    u8::from(is_open(kinds, col.checked_add(1), r))
        + u8::from(is_open(kinds, col.checked_sub(1), r))
        + u8::from(is_open(kinds, c, row.checked_add(1)))
        + u8::from(is_open(kinds, c, row.checked_sub(1)))
}

/// Mean of the open neighbours of (col, row); `None` if it has none.
#[inline]
fn open_mean<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &[[f32; W]; H],
    col: usize,
    row: usize,
) -> Option<f32> {
    let mut sum = 0.0f32;
    let mut n = 0u8;
    let neighbours = [
        (col.checked_add(1), Some(row)),
        (col.checked_sub(1), Some(row)),
        (Some(col), row.checked_add(1)),
        (Some(col), row.checked_sub(1)),
    ];
    for (c, r) in neighbours {
        if is_open(kinds, c, r) {
            if let (Some(c), Some(r)) = (c, r) {
                sum += pots.get(r).and_then(|p| p.get(c)).copied().unwrap_or(0.0);
                n += 1;
            }
        }
    }
    if n == 0 { None } else { Some(sum / f32::from(n)) }
}

/// Sum of the four neighbours' potentials (walls hold 0 inside the solver; the edge is 0).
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
