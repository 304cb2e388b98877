//! Baseline planners for comparison: the classical whole-map potential fields of the paper's
//! Figs. 11 and 14, Khatib's attractive/repulsive field (Fig. 1), and an optimal-length
//! reference.
//!
//! Where it sits: beside the closed loop, on the host only. Every baseline here is given the
//! WHOLE world — what EHPF never has — and returns a path; `ehpf-sim compare` measures it with
//! [`crate::report`] exactly as it measures the EHPF run.
//!
//! - [`shortest_path`]: the optimal-length reference. Theta* (any-angle A*) on the world
//!   rasterised at [`BaselineConfig::raster_m`], a cell blocked when a disk of radius δ at its
//!   centre touches an obstacle (configuration space), 8-connected without corner cutting,
//!   line of sight checked over the blocked cells.
//! - [`harmonic_dirichlet`]: the classical harmonic field, paper Eq. 1: ∇²V = 0 in the free
//!   space, V = 1 on every obstacle (inflated by δ) and the outer wall, V = 0 at the goal,
//!   solved with the firmware's own SOR solver ([`firmware::solver`]) on one big
//!   [`LocalGrid`] covering the map, then steepest descent from the start over the 8
//!   neighbours (Figs. 11 and 14). In f32 this field flattens away from the goal: along a
//!   corridor of width w it approaches 1 like `exp(−π x / w)`, so a few widths from the goal
//!   every potential rounds to exactly 1.0 and the descent stops on a plateau. The run
//!   reports that honestly (status `stuck`, and the plateau share in its note) rather than
//!   hiding it.
//! - [`harmonic_neumann`]: the Neumann variant of Eq. 2 (C = 0): obstacles are walls with
//!   ∂V/∂n = 0, V = 1 at the start and 0 at the goal — the paper's local problem of Eq. 3 posed
//!   on the whole map. Its field does not vanish, so the descent reaches the goal wherever a
//!   path exists.
//! - [`attractive_repulsive`]: Khatib (1985), the field of Fig. 1:
//!   `U = U_att + U_rep`, `U_att = ½ζd²` (conic, `ζ d* d − ½ζd*²`, beyond `d*`) with d the
//!   distance to the goal, `U_rep = ½η(1/ρ − 1/ρ₀)²` for ρ ≤ ρ₀ with ρ the gap between the
//!   robot's disk and the nearest obstacle; fixed-length steps down `−∇U` (numerical
//!   gradient). It stops at local minima — the trap of a U-shaped obstacle — which it detects
//!   as no net progress over a window of steps (status `stuck`).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use firmware::Vec2;
use firmware::grid::{CellKind, LocalGrid};
use firmware::solver::{Solver, SolverConfig, Start};

use crate::report::{self, AttemptReport, Outcome};
use crate::world::World;

/// Cells per side of the grid the whole-map harmonic fields are solved on.
pub const HARMONIC_CELLS: usize = 256;

/// Parameters of every baseline, with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaselineConfig {
    /// Robot radius δ, metres (obstacles are inflated by it).
    pub radius_m: f32,
    /// Raster cell size of the shortest-path reference, metres.
    pub raster_m: f32,
    /// Smallest cell size of the whole-map harmonic grid, metres (coarser when the map does not
    /// fit [`HARMONIC_CELLS`] cells).
    pub harmonic_cell_m: f32,
    /// SOR sweeps the whole-map solve may use.
    pub harmonic_max_sweeps: u32,
    /// Residual the whole-map solve stops at.
    pub harmonic_tolerance: f32,
    /// Distance to the goal that counts as reached, metres.
    pub goal_tolerance_m: f32,
    /// Khatib: attractive gain ζ.
    pub zeta: f32,
    /// Khatib: distance at which the attraction turns from quadratic to conic, metres.
    pub d_star_m: f32,
    /// Khatib: repulsive gain η.
    pub eta: f32,
    /// Khatib: range of influence of obstacles ρ₀, metres.
    pub rho0_m: f32,
    /// Khatib: step length of the descent, metres.
    pub step_m: f32,
    /// Khatib: most descent steps.
    pub max_steps: u32,
    /// Khatib: steps over which less net progress than [`Self::stuck_progress_m`] means stuck.
    pub stuck_window: u32,
    /// Khatib: net displacement over the window below which the descent is stuck, metres.
    pub stuck_progress_m: f32,
}

impl Default for BaselineConfig {
    /// δ = 0.2 m, 0.05 m raster, harmonic cells ≥ 0.1 m (the firmware's own cell) with up to
    /// 20 000 sweeps to a residual of 1e-5, goal
    /// within 0.2 m; Khatib ζ = 1, d* = 2 m, η = 0.2, ρ₀ = 1 m, 0.05 m steps, 20 000 steps,
    /// stuck when under 0.25 m of progress in 100 steps.
    fn default() -> Self {
        Self {
            radius_m: 0.2,
            raster_m: 0.05,
            harmonic_cell_m: 0.1,
            harmonic_max_sweeps: 20_000,
            harmonic_tolerance: 1e-5,
            goal_tolerance_m: 0.2,
            zeta: 1.0,
            d_star_m: 2.0,
            eta: 0.2,
            rho0_m: 1.0,
            step_m: 0.05,
            max_steps: 20_000,
            stuck_window: 100,
            stuck_progress_m: 0.25,
        }
    }
}

/// What a baseline did.
#[derive(Clone, Debug, PartialEq)]
pub struct BaselineRun {
    /// Short name, used as the key in the compare report.
    pub name: &'static str,
    /// How it ended (`reached`, `stuck`, `unreachable`, `timeout`).
    pub outcome: Outcome,
    /// The path from the start, metres.
    pub path: Vec<Vec2>,
    /// Work: nodes expanded (search) or descent steps.
    pub steps: u64,
    /// SOR sweeps of its whole-map solve (0 if none).
    pub sweeps: u32,
    /// One line on what happened (plateau share, residual, why it stopped).
    pub note: String,
}

impl BaselineRun {
    /// The run measured in `world` as a report object; `sim_time_s` is the time to drive the
    /// path at `max_speed_mps`.
    pub fn report(&self, world: &World<'_>, radius_m: f32, max_speed_mps: f32) -> AttemptReport {
        let m = report::measure_path(&self.path, f64::from(radius_m), |p| {
            f64::from(world.clearance(p))
        });
        let time = m.path_length_m / f64::from(max_speed_mps.max(1e-6));
        AttemptReport::new(
            self.outcome,
            self.path.clone(),
            m,
            m.contacts,
            time,
            self.steps,
            self.sweeps,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The world rasterised into configuration space.

/// The world on a square raster: a cell is blocked when a disk of radius δ at its centre
/// touches an obstacle or the outer wall.
#[derive(Clone, Debug)]
pub struct Raster {
    origin: [f64; 2],
    cell_m: f64,
    width: usize,
    height: usize,
    blocked: Vec<bool>,
}

impl Raster {
    /// `world` rasterised at `cell_m` with obstacles inflated by `radius_m`.
    pub fn of_world(world: &World<'_>, radius_m: f32, cell_m: f32) -> Self {
        let (min, max) = (world.min(), world.max());
        let cell = f64::from(cell_m.max(1e-3));
        let width = ((f64::from(max.x - min.x) / cell).ceil() as usize).max(1);
        let height = ((f64::from(max.y - min.y) / cell).ceil() as usize).max(1);
        let mut r = Self {
            origin: [f64::from(min.x), f64::from(min.y)],
            cell_m: cell,
            width,
            height,
            blocked: vec![false; width * height],
        };
        for row in 0..height {
            for col in 0..width {
                let c = r.centre(col, row);
                r.blocked[row * width + col] = world.disk_collides(c, radius_m);
            }
        }
        r
    }

    /// Columns and rows.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Cell size, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Whether (col, row) is blocked (outside counts as blocked).
    pub fn is_blocked(&self, col: i64, row: i64) -> bool {
        if col < 0 || row < 0 || col >= self.width as i64 || row >= self.height as i64 {
            return true;
        }
        self.blocked[row as usize * self.width + col as usize]
    }

    /// Share of cells that are free.
    pub fn free_fraction(&self) -> f64 {
        self.blocked.iter().filter(|b| !**b).count() as f64 / self.blocked.len().max(1) as f64
    }

    /// Centre of (col, row) in the world.
    pub fn centre(&self, col: usize, row: usize) -> Vec2 {
        Vec2::new(
            (self.origin[0] + (col as f64 + 0.5) * self.cell_m) as f32,
            (self.origin[1] + (row as f64 + 0.5) * self.cell_m) as f32,
        )
    }

    /// The cell containing `p` (may lie outside the raster).
    pub fn cell_of(&self, p: Vec2) -> (i64, i64) {
        (
            ((f64::from(p.x) - self.origin[0]) / self.cell_m).floor() as i64,
            ((f64::from(p.y) - self.origin[1]) / self.cell_m).floor() as i64,
        )
    }

    /// Whether every cell the segment `a`–`b` passes through is free, apart from the cells
    /// listed in `allow` (the start and goal cells, which may touch the inflation).
    /// Amanatides–Woo traversal; a step through a grid vertex checks both side cells.
    pub fn line_of_sight(&self, a: Vec2, b: Vec2, allow: &[(i64, i64)]) -> bool {
        let free = |c: (i64, i64)| allow.contains(&c) || !self.is_blocked(c.0, c.1);
        let to = |p: Vec2| {
            [
                (f64::from(p.x) - self.origin[0]) / self.cell_m,
                (f64::from(p.y) - self.origin[1]) / self.cell_m,
            ]
        };
        let (pa, pb) = (to(a), to(b));
        let (mut cx, mut cy) = (pa[0].floor() as i64, pa[1].floor() as i64);
        let (ex, ey) = (pb[0].floor() as i64, pb[1].floor() as i64);
        let d = [pb[0] - pa[0], pb[1] - pa[1]];
        let step = |v: f64| if v > 0.0 { 1 } else { -1 };
        let (sx, sy) = (step(d[0]), step(d[1]));
        let next = |p: f64, c: i64, dv: f64| {
            if dv == 0.0 {
                f64::INFINITY
            } else {
                let edge = if dv > 0.0 { (c + 1) as f64 } else { c as f64 };
                (edge - p) / dv
            }
        };
        let mut tx = next(pa[0], cx, d[0]);
        let mut ty = next(pa[1], cy, d[1]);
        let dtx = if d[0] == 0.0 { f64::INFINITY } else { 1.0 / d[0].abs() };
        let dty = if d[1] == 0.0 { f64::INFINITY } else { 1.0 / d[1].abs() };
        if !free((cx, cy)) {
            return false;
        }
        let limit = (ex - cx).abs() + (ey - cy).abs() + 2;
        for _ in 0..limit {
            if (cx, cy) == (ex, ey) {
                return true;
            }
            if (tx - ty).abs() < 1e-12 {
                // Through a vertex: both side cells must be free (no squeezing between corners).
                if !free((cx + sx, cy)) || !free((cx, cy + sy)) {
                    return false;
                }
                cx += sx;
                cy += sy;
                tx += dtx;
                ty += dty;
            } else if tx < ty {
                cx += sx;
                tx += dtx;
            } else {
                cy += sy;
                ty += dty;
            }
            if !free((cx, cy)) {
                return false;
            }
        }
        (cx, cy) == (ex, ey)
    }
}

/// A min-heap entry: (priority, node).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Open(f64, usize);

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then_with(|| other.1.cmp(&self.1))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

const NEIGHBOURS8: [(i64, i64); 8] =
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

/// The optimal-length reference: Theta* from `start` to `goal` on the world rasterised at
/// `cfg.raster_m` with obstacles inflated by δ (see the module doc). `unreachable` when the
/// goal is not connected to the start.
pub fn shortest_path(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    let raster = Raster::of_world(world, cfg.radius_m, cfg.raster_m);
    theta_star(&raster, start, goal)
}

/// Theta* on `raster`; the start and goal cells count as free even if they touch the
/// inflation (a valid start may lie closer than half a cell to it).
pub fn theta_star(raster: &Raster, start: Vec2, goal: Vec2) -> BaselineRun {
    let (w, h) = raster.size();
    let s_cell = raster.cell_of(start);
    let g_cell = raster.cell_of(goal);
    let inside = |c: (i64, i64)| c.0 >= 0 && c.1 >= 0 && c.0 < w as i64 && c.1 < h as i64;
    let fail = |note: &str, steps: u64| BaselineRun {
        name: "optimal",
        outcome: Outcome::Unreachable,
        path: vec![start],
        steps,
        sweeps: 0,
        note: note.to_string(),
    };
    if !inside(s_cell) || !inside(g_cell) {
        return fail("start or goal outside the world", 0);
    }
    let allow = [s_cell, g_cell];
    let idx = |c: (i64, i64)| c.1 as usize * w + c.0 as usize;
    let (s, g) = (idx(s_cell), idx(g_cell));
    let pos = |i: usize| -> Vec2 {
        if i == s {
            start
        } else if i == g {
            goal
        } else {
            raster.centre(i % w, i / w)
        }
    };
    let free = |c: (i64, i64)| allow.contains(&c) || !raster.is_blocked(c.0, c.1);
    let d = |a: Vec2, b: Vec2| f64::from(a.x - b.x).hypot(f64::from(a.y - b.y));
    let mut gcost = vec![f64::INFINITY; w * h];
    let mut parent = vec![usize::MAX; w * h];
    let mut closed = vec![false; w * h];
    let mut open = BinaryHeap::new();
    gcost[s] = 0.0;
    parent[s] = s;
    open.push(Open(d(start, goal), s));
    let mut expanded = 0u64;
    while let Some(Open(_, u)) = open.pop() {
        if closed[u] {
            continue;
        }
        closed[u] = true;
        expanded += 1;
        if u == g {
            break;
        }
        let (uc, ur) = ((u % w) as i64, (u / w) as i64);
        for (dx, dy) in NEIGHBOURS8 {
            let n = (uc + dx, ur + dy);
            if !inside(n) || !free(n) {
                continue;
            }
            if dx != 0 && dy != 0 && (!free((uc + dx, ur)) || !free((uc, ur + dy))) {
                continue;
            }
            let v = idx(n);
            if closed[v] {
                continue;
            }
            let pv = pos(v);
            // Theta* path 2: straight from u's parent when it can see v.
            let pu = parent[u];
            let (cand_parent, cand_g) = if pu != u && raster.line_of_sight(pos(pu), pv, &allow) {
                (pu, gcost[pu] + d(pos(pu), pv))
            } else {
                (u, gcost[u] + d(pos(u), pv))
            };
            if cand_g < gcost[v] {
                gcost[v] = cand_g;
                parent[v] = cand_parent;
                open.push(Open(cand_g + d(pv, goal), v));
            }
        }
    }
    if !closed[g] {
        return fail("no collision-free path on the inflated raster", expanded);
    }
    let mut chain = vec![g];
    let mut at = g;
    while at != s && chain.len() <= w * h {
        at = parent[at];
        chain.push(at);
    }
    chain.reverse();
    let path: Vec<Vec2> = chain.into_iter().map(pos).collect();
    BaselineRun {
        name: "optimal",
        outcome: Outcome::Reached,
        note: format!(
            "Theta* on a {w}x{h} raster at {:.3} m, {:.0}% free after inflation",
            raster.cell_m(),
            100.0 * raster.free_fraction()
        ),
        path,
        steps: expanded,
        sweeps: 0,
    }
}

// ---------------------------------------------------------------------------------------------
// Whole-map harmonic fields on the firmware's solver.

/// Which boundary problem [`whole_map_harmonic`] poses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum HarmonicProblem {
    /// Eq. 1: obstacles and the outer wall at V = 1, the goal at 0.
    Dirichlet,
    /// Eq. 2 with C = 0: obstacles Neumann walls, the start at 1, the goal at 0.
    Neumann,
    /// Eq. 1 solved in f32, then refined in f64 (the reference that shows f32's flattening).
    DirichletF64,
}

/// The classical harmonic field of Eq. 1 with the whole map known, and its descent path.
pub fn harmonic_dirichlet(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    whole_map_harmonic(world, start, goal, cfg, HarmonicProblem::Dirichlet)
}

/// Eq. 1 as [`harmonic_dirichlet`], refined in f64 before the descent: what the classical
/// field would give with enough precision (a diagnostic, not something the chip could run).
pub fn harmonic_dirichlet_f64(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    whole_map_harmonic(world, start, goal, cfg, HarmonicProblem::DirichletF64)
}

/// The Neumann variant (Eq. 2, C = 0) with the whole map known, and its descent path.
pub fn harmonic_neumann(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    whole_map_harmonic(world, start, goal, cfg, HarmonicProblem::Neumann)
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
    // The grid is ~330 KB: build and solve it on a thread with room for it on its stack.
    let world = world.clone();
    let cfg = *cfg;
    let job = move || harmonic_on_grid(&world, start, goal, &cfg, problem);
    match std::thread::scope(|scope| {
        std::thread::Builder::new().stack_size(64 << 20).spawn_scoped(scope, job).map(|h| h.join())
    }) {
        Ok(Ok(run)) => run,
        _ => BaselineRun {
            name: harmonic_name(problem),
            outcome: Outcome::Fault,
            path: vec![start],
            steps: 0,
            sweeps: 0,
            note: "could not run the whole-map solve".to_string(),
        },
    }
}

fn harmonic_name(problem: HarmonicProblem) -> &'static str {
    match problem {
        HarmonicProblem::Dirichlet => "harmonic_eq1",
        HarmonicProblem::Neumann => "harmonic_neumann",
        HarmonicProblem::DirichletF64 => "harmonic_eq1_f64",
    }
}

type BigGrid = LocalGrid<HARMONIC_CELLS, HARMONIC_CELLS>;

fn harmonic_on_grid(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
    problem: HarmonicProblem,
) -> BaselineRun {
    const N: usize = HARMONIC_CELLS;
    let name = harmonic_name(problem);
    let fault = |note: String| BaselineRun {
        name,
        outcome: Outcome::Fault,
        path: vec![start],
        steps: 0,
        sweeps: 0,
        note,
    };
    let (min, max) = (world.min(), world.max());
    let extent = (max.x - min.x).max(max.y - min.y);
    // Leave a ring of cells outside the world so its outer wall is on the grid.
    let cell_m = cfg.harmonic_cell_m.max(extent / (N - 4) as f32);
    let mut grid = match BigGrid::new(cell_m) {
        Ok(g) => Box::new(g),
        Err(e) => return fault(format!("grid: {e}")),
    };
    grid.recentre((min + max) * 0.5);
    let mut open_cells = 0usize;
    for row in 0..N {
        for col in 0..N {
            let Some(c) = grid.cell(col, row) else { continue };
            let p = grid.centre(c);
            if world.disk_collides(p, cfg.radius_m) {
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
    let (Some(s_cell), Some(g_cell)) = (grid.cell_at(start), grid.cell_at(goal)) else {
        return fault("start or goal outside the grid".to_string());
    };
    grid.set_fixed(g_cell, 0.0);
    if problem == HarmonicProblem::Neumann {
        grid.set_fixed(s_cell, 1.0);
    } else if grid.kind(s_cell) != CellKind::Free {
        grid.set_kind(s_cell, CellKind::Free);
    }
    // Near-optimal SOR factor for an N-cell side: 2 / (1 + sin(π / n)) with n the open span.
    let span = (extent / cell_m).max(4.0);
    let omega = (2.0 / (1.0 + libm::sinf(core::f32::consts::PI / span))).min(1.99);
    let solver_cfg = SolverConfig {
        omega,
        max_sweeps: cfg.harmonic_max_sweeps,
        tolerance: cfg.harmonic_tolerance,
    };
    let mut solver = Box::new(Solver::<N, N>::new());
    let solved = match solver.solve(&mut grid, &solver_cfg, Start::Cold) {
        Ok(r) => r,
        Err(e) => return fault(format!("solver: {e}")),
    };
    // How much of the free space f32 has flattened to the obstacle value.
    let flat = grid
        .kinds()
        .iter()
        .flatten()
        .zip(grid.potentials().iter().flatten())
        .filter(|(k, v)| **k == CellKind::Free && **v >= 1.0)
        .count();
    let mut field = Field::from_grid(&grid);
    let solve_note = format!(
        "{N}x{N} grid at {cell_m:.3} m, omega {omega:.3}, {} sweeps, residual {:.1e}{}",
        solved.sweeps,
        solved.residual,
        if solved.converged { "" } else { " (not converged)" },
    );
    let s_index = s_cell.row() * N + s_cell.col();
    let f32_gap = 1.0 - field.v[s_index];
    let mut sweeps = solved.sweeps;
    let mut note = match problem {
        HarmonicProblem::Neumann => solve_note,
        HarmonicProblem::Dirichlet | HarmonicProblem::DirichletF64 => {
            // The same problem in f64, warm-started from the f32 field.
            let fixed: Vec<Option<f64>> = grid
                .kinds()
                .iter()
                .flatten()
                .zip(grid.potentials().iter().flatten())
                .map(|(k, v)| (*k == CellKind::Fixed).then_some(f64::from(*v)))
                .collect();
            let mut reference = field.clone();
            let extra = reference.resolve_f64(&fixed, f64::from(omega), 1e-13, 200_000);
            let f64_gap = 1.0 - reference.v[s_index];
            let note = format!(
                "{solve_note}; {:.1}% of free cells at V = 1.0 in f32; 1 - V at the start: \
                 {f32_gap:.2e} in f32, {f64_gap:.2e} in f64 (f32 spacing below 1: 6.0e-8)",
                100.0 * flat as f64 / open_cells.max(1) as f64,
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
    let (outcome, path, steps, why) = field.descend(start, goal);
    note.push_str("; ");
    note.push_str(&why);
    BaselineRun { name, outcome, path, steps, sweeps, note }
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

// ---------------------------------------------------------------------------------------------
// Khatib's attractive/repulsive field.

/// Khatib's attractive/repulsive potential at `p` (see the module doc).
pub fn khatib_potential(world: &World<'_>, goal: Vec2, p: Vec2, cfg: &BaselineConfig) -> f64 {
    let d = f64::from((p - goal).norm());
    let (zeta, d_star) = (f64::from(cfg.zeta), f64::from(cfg.d_star_m));
    let att = if d <= d_star {
        0.5 * zeta * d * d
    } else {
        zeta * d_star * d - 0.5 * zeta * d_star * d_star
    };
    let rho = f64::from(world.clearance(p) - cfg.radius_m).max(1e-3);
    let rho0 = f64::from(cfg.rho0_m);
    let rep =
        if rho <= rho0 { 0.5 * f64::from(cfg.eta) * (1.0 / rho - 1.0 / rho0).powi(2) } else { 0.0 };
    att + rep
}

/// Khatib's field with fixed-step gradient descent from `start`: `reached` within the goal
/// tolerance, `stuck` at a local minimum (no net progress over the window), `timeout` after
/// `max_steps`.
pub fn attractive_repulsive(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    let h = 0.01f32;
    let mut p = start;
    let mut path = vec![p];
    let window = cfg.stuck_window.max(1) as usize;
    let mut outcome = Outcome::Timeout;
    let mut steps = 0u64;
    let mut note = format!("no goal after {} steps", cfg.max_steps);
    for _ in 0..cfg.max_steps {
        if (p - goal).norm() <= cfg.goal_tolerance_m {
            outcome = Outcome::Reached;
            note = "descent reached the goal".to_string();
            break;
        }
        let u = |q: Vec2| khatib_potential(world, goal, q, cfg);
        let gx = (u(p + Vec2::new(h, 0.0)) - u(p - Vec2::new(h, 0.0))) / f64::from(2.0 * h);
        let gy = (u(p + Vec2::new(0.0, h)) - u(p - Vec2::new(0.0, h))) / f64::from(2.0 * h);
        let g = gx.hypot(gy);
        if g < 1e-12 {
            outcome = Outcome::Stuck;
            note = format!("zero gradient at ({:.2}, {:.2})", p.x, p.y);
            break;
        }
        let dir = Vec2::new((-gx / g) as f32, (-gy / g) as f32);
        let to_goal = (goal - p).norm();
        p += dir * cfg.step_m.min(to_goal);
        steps += 1;
        path.push(p);
        if path.len() > window {
            let back = path[path.len() - 1 - window];
            if (p - back).norm() < cfg.stuck_progress_m {
                outcome = Outcome::Stuck;
                note = format!(
                    "local minimum near ({:.2}, {:.2}), {:.2} m from the goal",
                    p.x,
                    p.y,
                    (p - goal).norm()
                );
                break;
            }
        }
    }
    BaselineRun { name: "attractive_repulsive", outcome, path, steps, sweeps: 0, note }
}

/// Every baseline on one world, in the order the compare table shows them.
pub fn all(world: &World<'_>, start: Vec2, goal: Vec2, cfg: &BaselineConfig) -> Vec<BaselineRun> {
    vec![
        shortest_path(world, start, goal, cfg),
        harmonic_dirichlet(world, start, goal, cfg),
        harmonic_dirichlet_f64(world, start, goal, cfg),
        harmonic_neumann(world, start, goal, cfg),
        attractive_repulsive(world, start, goal, cfg),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Rect;

    fn room() -> World<'static> {
        World::new(Vec2::new(12.0, 12.0)).unwrap_or_else(|e| panic!("{e}"))
    }

    fn paper() -> World<'static> {
        crate::paper::world().unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn shortest_path_in_an_empty_room_is_the_straight_line() {
        let (s, g) = (Vec2::new(1.0, 1.0), Vec2::new(9.0, 7.0));
        let run = shortest_path(&room(), s, g, &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Reached);
        let len = report::path_length_m(&run.path);
        assert!((len - 10.0).abs() < 1e-3, "{len}");
    }

    #[test]
    fn shortest_path_goes_round_the_paper_obstacle_near_its_end() {
        let (s, g) = (crate::paper::START.position, crate::paper::GOAL);
        let run = shortest_path(&paper(), s, g, &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        // Round the west end (4, 7..7.5) inflated by 0.2: via about (3.8, 7.7) and (3.8, 6.8).
        let via = |a: Vec2, b: Vec2, c: Vec2| (a - b).norm() + (b - c).norm();
        let lower = via(s, Vec2::new(3.8, 7.7), g) - 0.05;
        let len = report::path_length_m(&run.path) as f32;
        assert!(len > lower && len < lower + 0.4, "{len} vs {lower}");
    }

    #[test]
    fn enclosed_goal_is_unreachable_for_the_search() {
        let mut w = room();
        for (corner, length, heading) in [
            (Vec2::new(1.0, 1.0), 3.0, 0.0),
            (Vec2::new(4.0, 1.0), 3.0, core::f32::consts::FRAC_PI_2),
            (Vec2::new(4.0, 4.0), 3.0, core::f32::consts::PI),
            (Vec2::new(1.0, 4.0), 3.0, -core::f32::consts::FRAC_PI_2),
        ] {
            w.add_rect(Rect { corner, length_m: length, width_m: 0.2, heading_rad: heading })
                .unwrap_or_else(|e| panic!("{e}"));
        }
        let run =
            shortest_path(&w, Vec2::new(8.0, 8.0), Vec2::new(2.5, 2.5), &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Unreachable);
    }

    #[test]
    fn line_of_sight_is_blocked_by_a_blocked_cell_and_by_a_corner_squeeze() {
        let mut r = Raster {
            origin: [0.0, 0.0],
            cell_m: 1.0,
            width: 4,
            height: 4,
            blocked: vec![false; 16],
        };
        assert!(r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 3.5), &[]));
        r.blocked[4 + 2] = true; // (2, 1)
        r.blocked[2 * 4 + 1] = true; // (1, 2)
        // The diagonal passes exactly through the vertex (2, 2) between the two blocked cells.
        assert!(!r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 3.5), &[]));
        assert!(r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 0.5), &[]));
    }

    #[test]
    fn khatib_is_trapped_in_a_u_facing_the_goal() {
        // A U open to the west, the goal east of its base: the descent runs into the pocket.
        let mut w = room();
        for r in [
            Rect { corner: Vec2::new(4.0, 4.0), length_m: 4.0, width_m: 0.3, heading_rad: 0.0 },
            Rect { corner: Vec2::new(4.0, 7.7), length_m: 4.0, width_m: 0.3, heading_rad: 0.0 },
            Rect {
                corner: Vec2::new(7.7, 4.0),
                length_m: 4.0,
                width_m: 0.3,
                heading_rad: core::f32::consts::FRAC_PI_2,
            },
        ] {
            w.add_rect(r).unwrap_or_else(|e| panic!("{e}"));
        }
        let cfg = BaselineConfig::default();
        let run = attractive_repulsive(&w, Vec2::new(2.0, 6.0), Vec2::new(10.5, 6.0), &cfg);
        assert_eq!(run.outcome, Outcome::Stuck, "{}", run.note);
        let free = attractive_repulsive(&room(), Vec2::new(2.0, 6.0), Vec2::new(10.5, 6.0), &cfg);
        assert_eq!(free.outcome, Outcome::Reached, "{}", free.note);
    }

    #[test]
    fn neumann_field_reaches_the_goal_of_the_paper_scenario() {
        let (s, g) = (crate::paper::START.position, crate::paper::GOAL);
        let cfg = BaselineConfig { harmonic_cell_m: 0.1, ..BaselineConfig::default() };
        let run = harmonic_neumann(&paper(), s, g, &cfg);
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        let m = report::measure_path(&run.path, 0.2, |p| f64::from(paper().clearance(p)));
        assert_eq!(m.contacts, 0);
    }
}
