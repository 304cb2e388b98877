//! The classical whole-map harmonic fields (paper Eq. 1 and Eq. 2 with C = 0) on the
//! firmware's own solver, and the steepest descent that turns one into a path.
//!
//! Where it sits: inside [`crate::baseline`]. The world is laid on one [`HARMONIC_CELLS`]²
//! [`LocalGrid`] (cells at least [`BaselineConfig::harmonic_cell_m`], coarser when the map does
//! not fit, with a ring of cells outside the world so its outer wall is on the grid), solved
//! by [`firmware::solver::Solver`] with a near-optimal SOR factor ω = 2 / (1 + sin(π / n)) for
//! an open span of n cells, then copied into a [`Field`] that the descent walks on. The
//! Dirichlet fields are also re-solved in f64 from the f32 field (red-black SOR on the same
//! masked five-point mean): the reference that shows how much of the f32 field is rounding.

use firmware::Vec2;
use firmware::grid::{CellKind, LocalGrid};
use firmware::solver::{SolveReport, Solver, SolverConfig, Start};

use super::{Baseline, BaselineConfig, BaselineRun, NEIGHBOURS8};
use crate::report::Outcome;
use crate::world::World;

/// Cells per side of the grid the whole-map harmonic fields are solved on.
pub const HARMONIC_CELLS: usize = 256;

/// Which boundary problem [`whole_map_harmonic`] poses (each is one baseline of
/// [`super::ALL`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HarmonicProblem {
    /// Eq. 1: obstacles and the outer wall at V = 1, the goal at 0.
    Dirichlet,
    /// Eq. 2 with C = 0: obstacles Neumann walls, the start at 1, the goal at 0.
    Neumann,
    /// Eq. 1 solved in f32, then refined in f64 (the reference that shows f32's flattening).
    DirichletF64,
}

/// A whole-map harmonic field solved by [`firmware::solver::Solver`] on one
/// [`HARMONIC_CELLS`]² [`LocalGrid`], followed by steepest descent from the start over the 8
/// neighbours (a diagonal step only when both side cells are open) until the goal cell;
/// `stuck` when no neighbour is strictly lower (a plateau where f32 rounds V to a constant).
pub fn whole_map_harmonic(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
    problem: HarmonicProblem,
) -> BaselineRun {
    let name = Baseline::Harmonic(problem).name();
    let fault = |note: String| BaselineRun::stopped(name, Outcome::Fault, start, 0, note);
    // The grid is ~330 KB: build and solve it on a thread with room for it on its stack.
    let task = Task { world: world.clone(), start, goal, cfg: *cfg, problem };
    match std::thread::scope(|scope| {
        let job = move || task.run();
        std::thread::Builder::new().stack_size(64 << 20).spawn_scoped(scope, job).map(|h| h.join())
    }) {
        Ok(Ok(Ok(run))) => run,
        Ok(Ok(Err(note))) => fault(note),
        _ => fault("could not run the whole-map solve".to_string()),
    }
}

type BigGrid = LocalGrid<HARMONIC_CELLS, HARMONIC_CELLS>;

/// Residual the f64 reference solve stops at.
const F64_TOLERANCE: f64 = 1e-13;
/// Most sweeps of the f64 reference solve.
const F64_MAX_SWEEPS: u32 = 200_000;

/// One whole-map field to solve and descend: what [`whole_map_harmonic`] was given.
struct Task<'w> {
    world: World<'w>,
    start: Vec2,
    goal: Vec2,
    cfg: BaselineConfig,
    problem: HarmonicProblem,
}

/// The boundary problem laid on the grid, before the solve.
struct Posed {
    grid: Box<BigGrid>,
    cell_m: f32,
    /// The world's larger side, metres.
    extent_m: f32,
    /// Cells outside every obstacle's inflation.
    open_cells: usize,
    /// Row-major index of the start cell.
    start_index: usize,
}

impl Task<'_> {
    /// Poses the problem on the grid, solves it in f32 (and in f64 for the Dirichlet fields)
    /// and descends it; an error is the note of a run that could not be made.
    fn run(&self) -> Result<BaselineRun, String> {
        let mut posed = self.pose()?;
        let (omega, solved) = solve(&mut posed, &self.cfg)?;
        Ok(self.descend_solved(&posed, omega, &solved))
    }

    /// Lays the world on the grid: obstacles inflated by δ at V = 1 (Dirichlet) or as Neumann
    /// walls, every other cell free, the goal at V = 0 and, for Neumann, the start at 1.
    fn pose(&self) -> Result<Posed, String> {
        let (world, problem) = (&self.world, self.problem);
        let n = HARMONIC_CELLS;
        let (min, max) = (world.min(), world.max());
        let extent_m = (max.x - min.x).max(max.y - min.y);
        // Leave a ring of cells outside the world so its outer wall is on the grid.
        let cell_m = self.cfg.harmonic_cell_m.max(extent_m / (n - 4) as f32);
        let mut grid = Box::new(BigGrid::new(cell_m).map_err(|e| format!("grid: {e}"))?);
        grid.recentre((min + max) * 0.5);
        let mut open_cells = 0usize;
        for row in 0..n {
            for col in 0..n {
                let Some(c) = grid.cell(col, row) else { continue };
                let p = grid.centre(c);
                if world.disk_collides(p, self.cfg.radius_m) {
                    match problem {
                        HarmonicProblem::Dirichlet | HarmonicProblem::DirichletF64 => {
                            grid.set_fixed(c, 1.0)
                        }
                        HarmonicProblem::Neumann => grid.set_kind(c, CellKind::Obstacle),
                    }
                } else {
                    grid.set_kind(c, CellKind::Free);
                    open_cells += 1;
                }
            }
        }
        let (Some(s_cell), Some(g_cell)) = (grid.cell_at(self.start), grid.cell_at(self.goal))
        else {
            return Err("start or goal outside the grid".to_string());
        };
        grid.set_fixed(g_cell, 0.0);
        if problem == HarmonicProblem::Neumann {
            grid.set_fixed(s_cell, 1.0);
        } else if grid.kind(s_cell) != CellKind::Free {
            grid.set_kind(s_cell, CellKind::Free);
        }
        let start_index = s_cell.row() * n + s_cell.col();
        Ok(Posed { grid, cell_m, extent_m, open_cells, start_index })
    }

    /// The descent on the solved field (for Dirichlet, with the f64 reference in the note;
    /// for its f64 variant, on the reference itself).
    fn descend_solved(&self, posed: &Posed, omega: f32, solved: &SolveReport) -> BaselineRun {
        let problem = self.problem;
        let mut field = Field::from_grid(&posed.grid);
        let (n, cell_m) = (HARMONIC_CELLS, posed.cell_m);
        let solve_note = format!(
            "{n}x{n} grid at {cell_m:.3} m, omega {omega:.3}, {} sweeps, residual {:.1e}{}",
            solved.sweeps,
            solved.residual,
            if solved.converged { "" } else { " (not converged)" },
        );
        let mut sweeps = solved.sweeps;
        let mut note = match problem {
            HarmonicProblem::Neumann => solve_note,
            HarmonicProblem::Dirichlet | HarmonicProblem::DirichletF64 => {
                let (reference, extra) = f64_reference(posed, &field, omega);
                let note = format!(
                    "{solve_note}; {}",
                    flattening_note(posed, &field.v, &reference.v, posed.start_index)
                );
                if problem == HarmonicProblem::DirichletF64 {
                    sweeps += extra;
                    field = reference;
                    format!("{note}; then {extra} f64 sweeps to 1e-13")
                } else {
                    note
                }
            }
        };
        let (outcome, path, steps, why) = field.descend(self.start, self.goal);
        note.push_str("; ");
        note.push_str(&why);
        let name = Baseline::Harmonic(problem).name();
        BaselineRun { name, outcome, path, steps, sweeps, note }
    }
}

/// Solves the posed problem with the firmware's SOR at a near-optimal ω; returns ω and the
/// solver's report.
fn solve(posed: &mut Posed, cfg: &BaselineConfig) -> Result<(f32, SolveReport), String> {
    // Near-optimal SOR factor for an N-cell side: 2 / (1 + sin(π / n)) with n the open span.
    let span = (posed.extent_m / posed.cell_m).max(4.0);
    let omega = (2.0 / (1.0 + libm::sinf(core::f32::consts::PI / span))).min(1.99);
    let solver_cfg = SolverConfig {
        omega,
        max_sweeps: cfg.harmonic_max_sweeps,
        tolerance: cfg.harmonic_tolerance,
    };
    let mut solver = Box::new(Solver::<HARMONIC_CELLS, HARMONIC_CELLS>::new());
    let solved = solver
        .solve(&mut posed.grid, &solver_cfg, Start::Cold)
        .map_err(|e| format!("solver: {e}"))?;
    Ok((omega, solved))
}

/// The same problem in f64, warm-started from the f32 `field`; returns it and its sweeps.
fn f64_reference(posed: &Posed, field: &Field, omega: f32) -> (Field, u32) {
    let grid = &posed.grid;
    let fixed: Vec<Option<f64>> = grid
        .kinds()
        .iter()
        .flatten()
        .zip(grid.potentials().iter().flatten())
        .map(|(k, v)| (*k == CellKind::Fixed).then_some(f64::from(*v)))
        .collect();
    let mut reference = field.clone();
    let extra = reference.resolve_f64(&fixed, f64::from(omega), F64_TOLERANCE, F64_MAX_SWEEPS);
    (reference, extra)
}

/// How far f32 has flattened the Dirichlet field: the share of free cells rounded to the
/// obstacle value, and 1 − V at the start in f32 (`v32`) and in f64 (`v64`).
fn flattening_note(posed: &Posed, v32: &[f64], v64: &[f64], start_index: usize) -> String {
    let grid = &posed.grid;
    let flat = grid
        .kinds()
        .iter()
        .flatten()
        .zip(grid.potentials().iter().flatten())
        .filter(|(k, v)| **k == CellKind::Free && **v >= 1.0)
        .count();
    let f32_gap = 1.0 - v32[start_index];
    let f64_gap = 1.0 - v64[start_index];
    format!(
        "{:.1}% of free cells at V = 1.0 in f32; 1 - V at the start: {f32_gap:.2e} in f32, \
         {f64_gap:.2e} in f64 (f32 spacing below 1: 6.0e-8)",
        100.0 * flat as f64 / posed.open_cells.max(1) as f64,
    )
}

/// A solved whole-map field copied out of its grid: what the descent walks on.
#[derive(Clone, Debug)]
struct Field {
    n: usize,
    origin: Vec2,
    cell_m: f32,
    /// Cells the descent may enter: free cells and the goal (not walls, not obstacles at 1).
    open: Vec<bool>,
    /// Potentials (f32 fields are widened exactly, so plateaus stay plateaus).
    v: Vec<f64>,
}

impl Field {
    fn from_grid(grid: &BigGrid) -> Self {
        let n = HARMONIC_CELLS;
        let mut open = vec![false; n * n];
        let mut v = vec![0.0; n * n];
        for row in 0..n {
            for col in 0..n {
                let Some(c) = grid.cell(col, row) else { continue };
                let k = grid.kind(c);
                open[row * n + col] =
                    !k.is_wall() && (k != CellKind::Fixed || grid.potential(c) < 1.0);
                v[row * n + col] = f64::from(grid.potential(c));
            }
        }
        Self { n, origin: grid.origin(), cell_m: grid.cell_m(), open, v }
    }

    fn centre(&self, col: usize, row: usize) -> Vec2 {
        self.origin + Vec2::new(col as f32 + 0.5, row as f32 + 0.5) * self.cell_m
    }

    fn cell_of(&self, p: Vec2) -> Option<(usize, usize)> {
        let x = ((p.x - self.origin.x) / self.cell_m).floor();
        let y = ((p.y - self.origin.y) / self.cell_m).floor();
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.n && (y as usize) < self.n)
            .then_some((x as usize, y as usize))
    }

    fn is_open(&self, col: i64, row: i64) -> bool {
        col >= 0
            && row >= 0
            && (col as usize) < self.n
            && (row as usize) < self.n
            && self.open[row as usize * self.n + col as usize]
    }

    /// Steepest descent over the 8 neighbours from `start` to the goal cell (a diagonal step
    /// only when both side cells are open).
    fn descend(&self, start: Vec2, goal: Vec2) -> (Outcome, Vec<Vec2>, u64, String) {
        let mut path = vec![start];
        let (Some(mut at), Some(g)) = (self.cell_of(start), self.cell_of(goal)) else {
            return (Outcome::Fault, path, 0, "start or goal outside the grid".to_string());
        };
        let mut steps = 0u64;
        let limit = (self.n * self.n) as u64;
        while at != g {
            if steps >= limit {
                return (Outcome::Timeout, path, steps, "descent step limit".to_string());
            }
            let (col, row) = (at.0 as i64, at.1 as i64);
            let v = self.v[at.1 * self.n + at.0];
            let mut best: Option<(f64, (usize, usize))> = None;
            for (dx, dy) in NEIGHBOURS8 {
                let (c, r) = (col + dx, row + dy);
                if !self.is_open(c, r) {
                    continue;
                }
                if dx != 0
                    && dy != 0
                    && !(self.is_open(col + dx, row) && self.is_open(col, row + dy))
                {
                    continue;
                }
                let dist = if dx != 0 && dy != 0 { core::f64::consts::SQRT_2 } else { 1.0 };
                let slope = (self.v[r as usize * self.n + c as usize] - v) / dist;
                if slope < 0.0 && best.is_none_or(|(b, _)| slope < b) {
                    best = Some((slope, (c as usize, r as usize)));
                }
            }
            let Some((_, next)) = best else {
                let p = self.centre(at.0, at.1);
                return (
                    Outcome::Stuck,
                    path,
                    steps,
                    format!(
                        "descent stopped at ({:.2}, {:.2}): no lower neighbour (V = {v})",
                        p.x, p.y
                    ),
                );
            };
            at = next;
            steps += 1;
            path.push(if at == g { goal } else { self.centre(at.0, at.1) });
        }
        (Outcome::Reached, path, steps, "descent reached the goal".to_string())
    }

    /// Eq. 1 re-solved in f64 on the same cells and stencil (red-black SOR, the firmware's
    /// masked five-point mean), from this field's values: the reference that shows how much of
    /// the f32 field is rounding. Returns sweeps used.
    fn resolve_f64(
        &mut self,
        fixed: &[Option<f64>],
        omega: f64,
        tolerance: f64,
        max_sweeps: u32,
    ) -> u32 {
        let n = self.n;
        let walls: Vec<bool> = (0..n * n).map(|i| !self.open[i] && fixed[i].is_none()).collect();
        for (i, f) in fixed.iter().enumerate() {
            if let Some(x) = f {
                self.v[i] = *x;
            }
        }
        let mut sweeps = 0;
        while sweeps < max_sweeps {
            let mut worst = 0.0f64;
            for colour in 0..2 {
                for row in 0..n {
                    for col in 0..n {
                        let i = row * n + col;
                        if (row + col) % 2 != colour || walls[i] || fixed[i].is_some() {
                            continue;
                        }
                        let mut sum = 0.0;
                        let mut k = 0u32;
                        for (dx, dy) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                            let (c, r) = (col as i64 + dx, row as i64 + dy);
                            if c < 0 || r < 0 || c >= n as i64 || r >= n as i64 {
                                continue;
                            }
                            let j = r as usize * n + c as usize;
                            if !walls[j] {
                                sum += self.v[j];
                                k += 1;
                            }
                        }
                        if k == 0 {
                            continue;
                        }
                        let delta = sum / f64::from(k) - self.v[i];
                        worst = worst.max(delta.abs());
                        self.v[i] += omega * delta;
                    }
                }
            }
            sweeps += 1;
            if worst <= tolerance {
                break;
            }
        }
        sweeps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report;

    #[test]
    fn neumann_field_reaches_the_goal_of_the_paper_scenario() {
        let (s, g) = (crate::paper::START.position, crate::paper::GOAL);
        let world = crate::paper::world().unwrap_or_else(|e| panic!("{e}"));
        let cfg = BaselineConfig { harmonic_cell_m: 0.1, ..BaselineConfig::default() };
        let run = whole_map_harmonic(&world, s, g, &cfg, HarmonicProblem::Neumann);
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        let m = report::measure_path(&run.path, 0.2, |p| f64::from(world.clearance(p)));
        assert_eq!(m.contacts, 0);
    }
}
