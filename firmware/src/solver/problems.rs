//! The standard problems the solver is measured and tested on.
//!
//! One constructor per problem, so the criterion benches (`cargo bench -p firmware`), the
//! suite behind `ehpf-sim bench solver` (`hal_sim::bench`) and the unit tests all solve the
//! same grid.

use crate::grid::{CellKind, DEFAULT_CELL_M, GridError, LocalGrid};

/// The benchmark wall problem: every cell free but a wall two cells thick (columns W/2 − 1
/// and W/2) across the middle three quarters of the height (rows H/8 to H − H/8 − 1), the
/// source q_s (V = 1) at (W/4, H/2) and the sink q_p (V = 0) at (3W/4, H/2); cells
/// [`DEFAULT_CELL_M`] wide. The field must find its way round either end of the wall, which
/// is slow for plain relaxation and the case the multigrid is built for.
///
/// ```
/// use firmware::grid::GridError;
/// use firmware::solver::problems::wall_problem;
/// use firmware::solver::{Solver, SolverConfig, Start};
///
/// let mut grid = wall_problem::<64, 64>()?;
/// let report = Solver::<64, 64>::new().solve(&mut grid, &SolverConfig::DEFAULT, Start::Cold);
/// assert!(report.is_ok_and(|r| r.converged));
/// // Narrower than 6 cells, the wall covers the source.
/// assert_eq!(wall_problem::<5, 8>().err(), Some(GridError::Blocked));
/// # Ok::<(), GridError>(())
/// ```
///
/// # Errors
/// [`GridError::Blocked`] for a grid narrower than 6 cells, where the wall covers the source.
pub fn wall_problem<const W: usize, const H: usize>() -> Result<LocalGrid<W, H>, GridError> {
    let mut g = LocalGrid::<W, H>::new(DEFAULT_CELL_M)?;
    for row in 0..H {
        for col in 0..W {
            let wall = (col == W / 2 || col == W / 2 - 1) && row >= H / 8 && row < H - H / 8;
            if let Some(c) = g.cell(col, row) {
                g.set_kind(c, if wall { CellKind::Obstacle } else { CellKind::Free });
            }
        }
    }
    g.place_source(g.cell(W / 4, H / 2).ok_or(GridError::OutOfGrid)?)?;
    g.place_sink(g.cell(3 * W / 4, H / 2).ok_or(GridError::OutOfGrid)?)?;
    Ok(g)
}
