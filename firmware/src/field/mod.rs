//! Gradient of the potential and the streamline tracer from q_s to q_p.
//!
//! Sits after the solver in DESIGN.md's flow: once [`crate::solver`] has solved Eq. 3 on the
//! [`LocalGrid`], the path segment P_i of Eq. 4 is the streamline that descends −∇V from the
//! source q_s (V = 1) to the projected point q_p (V = 0). [`trace`] follows it in fixed steps,
//! never enters a wall cell, and ends with a [`TraceOutcome`] — arrival, a stall, the step
//! bound or a full buffer — so it can never loop. [`streamline_exit`] picks where the trace
//! leaves q_s: the start of the direct streamline rather than the source cell itself;
//! [`cut_detours`] (`detour.rs`) cuts the loops a streamline can swing out in.

use crate::geometry::{Vec2, distance, norm};
use crate::grid::{CellKind, LocalGrid};
use crate::validate::{positive, require};

pub mod detour;

pub use detour::cut_detours;

/// Most times a blocked step is halved before the tracer tries sliding along the wall.
pub const MAX_STEP_HALVINGS: usize = 3;

/// Steps without a lower potential after which the tracer reports a stall.
pub const STALL_STEPS: u16 = 16;

/// Streamline tracer settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TraceConfig {
    /// Length of one step, metres.
    pub step_m: f32,
    /// Most steps one trace takes.
    pub max_steps: u16,
    /// Gradient magnitude below which the field counts as flat, potential per metre.
    pub min_gradient: f32,
    /// Distance to q_p that counts as arrived, metres.
    pub arrive_m: f32,
}

impl Default for TraceConfig {
    /// [`TraceConfig::DEFAULT`].
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl TraceConfig {
    /// The defaults, as a constant: half-cell steps of 0.05 m, 400 steps (20 m), a floor of
    /// 1e-4 /m (well above what f32 potentials in [0, 1] resolve over a 0.1 m cell, and the
    /// solver's tolerance), and arrival within one 0.1 m cell.
    pub const DEFAULT: Self =
        Self { step_m: 0.05, max_steps: 400, min_gradient: 1e-4, arrive_m: 0.1 };

    /// Checks every field, in declaration order; the error names the first bad one.
    ///
    /// # Errors
    /// [`TraceError::BadStep`], [`TraceError::BadMaxSteps`], [`TraceError::BadMinGradient`]
    /// or [`TraceError::BadArrive`] for a value that is not finite and above zero.
    pub fn validate(&self) -> Result<(), TraceError> {
        use TraceError as E;
        require(positive(self.step_m), E::BadStep)?;
        require(self.max_steps >= 1, E::BadMaxSteps)?;
        require(positive(self.min_gradient), E::BadMinGradient)?;
        require(positive(self.arrive_m), E::BadArrive)?;
        Ok(())
    }
}

/// How a trace ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraceOutcome {
    /// Within `arrive_m` of q_p; the last point is q_p itself.
    Arrived,
    /// The field is flat, points into a wall, or stopped getting lower.
    Stalled,
    /// `max_steps` steps taken without arriving.
    StepLimit,
    /// The output buffer is full.
    Full,
}

/// Why a trace was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TraceError {
    /// `step_m` is not finite and above zero.
    BadStep,
    /// `max_steps` is 0.
    BadMaxSteps,
    /// `min_gradient` is not finite and above zero.
    BadMinGradient,
    /// `arrive_m` is not finite and above zero.
    BadArrive,
    /// The start point is outside the grid.
    StartOutside,
    /// The start point lies in a wall (obstacle or unknown) cell.
    StartBlocked,
    /// The end point is outside the grid.
    GoalOutside,
}

impl core::fmt::Display for TraceError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            TraceError::BadStep => "trace step_m must be finite and above zero",
            TraceError::BadMaxSteps => "trace max_steps must be at least 1",
            TraceError::BadMinGradient => "trace min_gradient must be finite and above zero",
            TraceError::BadArrive => "trace arrive_m must be finite and above zero",
            TraceError::StartOutside => "trace start lies outside the grid",
            TraceError::StartBlocked => "trace start lies in an obstacle or unknown cell",
            TraceError::GoalOutside => "trace goal lies outside the grid",
        })
    }
}

impl core::error::Error for TraceError {}

/// The points of one traced segment, start first, and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Streamline<const N: usize> {
    /// World points, metres; the first is the start.
    pub points: heapless::Vec<Vec2, N>,
    /// How the trace ended.
    pub outcome: TraceOutcome,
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

/// Follows −∇V from `from` (q_s) toward `to` (q_p) in steps of `cfg.step_m` (at most one
/// cell), and ends on `to` once within `cfg.arrive_m` of it with an open move there.
///
/// A step that would enter a wall cell (or cut a wall's corner) is halved up to
/// [`MAX_STEP_HALVINGS`] times, then tried along each axis alone; if nothing is open the
/// trace stalls. It also stalls when |∇V| < `cfg.min_gradient` or the potential has not
/// dropped for [`STALL_STEPS`] steps. At most `cfg.max_steps` steps.
///
/// ```
/// use firmware::field::{trace, TraceConfig, TraceError};
/// use firmware::grid::LocalGrid;
/// use firmware::Vec2;
///
/// let grid = LocalGrid::<8, 8>::new(0.1).map_err(|_| TraceError::StartOutside)?;
/// // Every cell of a new grid is unknown, so a trace cannot start anywhere in it.
/// let r = trace::<8, 8, 16>(&grid, Vec2::zeros(), Vec2::new(0.2, 0.0), &TraceConfig::default());
/// assert_eq!(r, Err(TraceError::StartBlocked));
/// # Ok::<(), TraceError>(())
/// ```
///
/// # Errors
/// A bad `cfg` (see [`TraceConfig::validate`]); [`TraceError::StartOutside`],
/// [`TraceError::StartBlocked`] or [`TraceError::GoalOutside`] for bad end points.
pub fn trace<const W: usize, const H: usize, const N: usize>(
    grid: &LocalGrid<W, H>,
    from: Vec2,
    to: Vec2,
    cfg: &TraceConfig,
) -> Result<Streamline<N>, TraceError> {
    const { assert!(N >= 2, "fix: a streamline needs room for at least 2 points") };
    cfg.validate()?;
    let start = grid.cell_at(from).ok_or(TraceError::StartOutside)?;
    if grid.kind(start).is_wall() {
        return Err(TraceError::StartBlocked);
    }
    grid.cell_at(to).ok_or(TraceError::GoalOutside)?;

    let mut line = Streamline { points: heapless::Vec::new(), outcome: TraceOutcome::StepLimit };
    let mut p = from;
    if line.points.push(p).is_err() {
        line.outcome = TraceOutcome::Full;
        return Ok(line);
    }
    // Moves are checked cell by cell, so a step is at most one cell.
    let step_m = cfg.step_m.min(grid.cell_m());
    let arrived = |p: Vec2| distance(p, to) <= cfg.arrive_m && move_is_open(grid, p, to);
    let mut best = sample(grid, p).map_or(f32::INFINITY, |(v, _)| v);
    let mut since_lower = 0u16;
    for _ in 0..cfg.max_steps {
        if arrived(p) {
            line.outcome = finish(&mut line.points, p, to);
            return Ok(line);
        }
        let Some((_, g)) = sample(grid, p) else {
            line.outcome = TraceOutcome::Stalled;
            return Ok(line);
        };
        let g_norm = norm(g);
        if g_norm.is_nan() || g_norm < cfg.min_gradient {
            line.outcome = TraceOutcome::Stalled;
            return Ok(line);
        }
        let Some(next) = open_step(grid, p, -g / g_norm, step_m) else {
            line.outcome = TraceOutcome::Stalled;
            return Ok(line);
        };
        p = next;
        if line.points.push(p).is_err() {
            line.outcome = TraceOutcome::Full;
            return Ok(line);
        }
        let v = sample(grid, p).map_or(f32::INFINITY, |(v, _)| v);
        if v < best {
            best = v;
            since_lower = 0;
        } else {
            since_lower += 1;
            if since_lower >= STALL_STEPS {
                line.outcome = TraceOutcome::Stalled;
                return Ok(line);
            }
        }
    }
    if arrived(p) {
        line.outcome = finish(&mut line.points, p, to);
    }
    Ok(line)
}

/// Ends an arrived trace on `to` itself (unless already there or out of room).
fn finish<const N: usize>(points: &mut heapless::Vec<Vec2, N>, p: Vec2, to: Vec2) -> TraceOutcome {
    if p == to {
        return TraceOutcome::Arrived;
    }
    match points.push(to) {
        Ok(()) => TraceOutcome::Arrived,
        Err(_) => TraceOutcome::Full,
    }
}

/// The first open point among: `p + dir·step`, the same with the step halved, and the
/// moves along each axis alone. `None` if every candidate is blocked.
fn open_step<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    p: Vec2,
    dir: Vec2,
    step_m: f32,
) -> Option<Vec2> {
    let mut len = step_m;
    for _ in 0..=MAX_STEP_HALVINGS {
        let q = p + dir * len;
        if move_is_open(grid, p, q) {
            return Some(q);
        }
        len *= 0.5;
    }
    // Slide along the wall: the component of the step that is still open.
    let along = [Vec2::new(dir.x, 0.0), Vec2::new(0.0, dir.y)];
    let (first, second) = if libm::fabsf(dir.x) >= libm::fabsf(dir.y) {
        (along[0], along[1])
    } else {
        (along[1], along[0])
    };
    for axis in [first, second] {
        let n = norm(axis);
        if n < 1e-3 {
            continue;
        }
        let q = p + axis * (step_m * 0.5 / n);
        if move_is_open(grid, p, q) {
            return Some(q);
        }
    }
    None
}

/// Whether the straight move `p`→`q` (at most about one cell) stays in open cells, including
/// the cell it passes through when it changes column and row at once.
fn move_is_open<const W: usize, const H: usize>(grid: &LocalGrid<W, H>, p: Vec2, q: Vec2) -> bool {
    let open = |c: Option<crate::grid::Cell>| c.is_some_and(|c| !grid.kind(c).is_wall());
    let (Some(a), Some(b)) = (grid.cell_at(p), grid.cell_at(q)) else { return false };
    if grid.kind(b).is_wall() {
        return false;
    }
    if a.col() == b.col() || a.row() == b.row() {
        return a.col().abs_diff(b.col()) <= 1 && a.row().abs_diff(b.row()) <= 1;
    }
    if a.col().abs_diff(b.col()) > 1 || a.row().abs_diff(b.row()) > 1 {
        return false;
    }
    // Diagonal move: find which border the segment crosses first.
    let (px, py) = grid.to_cells(p);
    let (qx, qy) = grid.to_cells(q);
    let border_x = a.col().max(b.col()) as f32;
    let border_y = a.row().max(b.row()) as f32;
    let tx = (border_x - px) / (qx - px);
    let ty = (border_y - py) / (qy - py);
    let via_col = grid.cell(b.col(), a.row());
    let via_row = grid.cell(a.col(), b.row());
    if tx < ty {
        open(via_col)
    } else if ty < tx {
        open(via_row)
    } else {
        open(via_col) && open(via_row)
    }
}

/// Potential and ∇V at world point `p`: central differences at the cell centres (a wall or
/// the grid edge mirrors the cell's own value, so ∂V/∂n = 0 there), bilinearly interpolated
/// over the open cell centres around `p` (weights renormalised over the open ones). `None`
/// outside the grid or with no open cell around `p`.
fn sample<const W: usize, const H: usize>(grid: &LocalGrid<W, H>, p: Vec2) -> Option<(f32, Vec2)> {
    grid.cell_at(p)?;
    let (x, y) = grid.to_cells(p);
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (x0, y0) = (crate::geometry::floor(fx), crate::geometry::floor(fy));
    let (tx, ty) = (fx - x0, fy - y0);
    let mut weight = 0.0f32;
    let mut value = 0.0f32;
    let mut grad = Vec2::zeros();
    for (dc, dr, w) in [
        (0.0, 0.0, (1.0 - tx) * (1.0 - ty)),
        (1.0, 0.0, tx * (1.0 - ty)),
        (0.0, 1.0, (1.0 - tx) * ty),
        (1.0, 1.0, tx * ty),
    ] {
        let (cx, cy) = (x0 + dc, y0 + dr);
        if cx < 0.0 || cy < 0.0 || w <= 0.0 {
            continue;
        }
        let Some(c) = grid.cell(cx as usize, cy as usize) else { continue };
        if grid.kind(c).is_wall() {
            continue;
        }
        weight += w;
        value += w * grid.potential(c);
        grad += cell_gradient(grid, c) * w;
    }
    if weight <= 1e-6 {
        // `p` sits right against walls: use its own cell if that is open.
        let c = grid.cell_at(p)?;
        if grid.kind(c).is_wall() {
            return None;
        }
        return Some((grid.potential(c), cell_gradient(grid, c)));
    }
    Some((value / weight, grad / weight))
}

/// Central-difference ∇V at the centre of `c`, mirroring `c`'s value across walls and the
/// grid edge (∂V/∂n = 0).
fn cell_gradient<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    c: crate::grid::Cell,
) -> Vec2 {
    let v = grid.potential(c);
    let at = |col: Option<usize>, row: Option<usize>| match (col, row) {
        (Some(col), Some(row)) => match grid.cell(col, row) {
            Some(n) if grid.kind(n) != CellKind::Unknown && grid.kind(n) != CellKind::Obstacle => {
                grid.potential(n)
            }
            _ => v,
        },
        _ => v,
    };
    let (col, row) = (c.col(), c.row());
    let east = at(col.checked_add(1), Some(row));
    let west = at(col.checked_sub(1), Some(row));
    let north = at(Some(col), row.checked_add(1));
    let south = at(Some(col), row.checked_sub(1));
    let two_h = 2.0 * grid.cell_m();
    Vec2::new((east - west) / two_h, (north - south) / two_h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;
    use crate::solver::{Solver, SolverConfig, Start};
    extern crate std;
    use proptest::prelude::*;

    /// The benchmark wall problem, solved.
    fn wall_problem<const W: usize, const H: usize>() -> LocalGrid<W, H> {
        let mut g = crate::solver::problems::wall_problem::<W, H>().unwrap();
        Solver::<W, H>::new().solve(&mut g, &SolverConfig::default(), Start::Cold).unwrap();
        g
    }

    fn free<const W: usize, const H: usize>(v: impl Fn(Vec2) -> f32) -> LocalGrid<W, H> {
        let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
        for row in 0..H {
            for col in 0..W {
                let c = g.cell(col, row).unwrap();
                g.set_kind(c, CellKind::Free);
                g.set_potential(c, v(g.centre(c)));
            }
        }
        g
    }

    /// Every point of the line and of the straight moves between them lies in an open cell.
    fn stays_open<const W: usize, const H: usize, const N: usize>(
        g: &LocalGrid<W, H>,
        line: &Streamline<N>,
    ) -> bool {
        let open = |p: Vec2| g.cell_at(p).is_some_and(|c| !g.kind(c).is_wall());
        line.points
            .windows(2)
            .all(|w| (0..=20).all(|i| open(w[0] + (w[1] - w[0]) * (i as f32 / 20.0))))
    }

    /// ∇V at `p` (the gradient half of [`sample`]).
    fn gradient<const W: usize, const H: usize>(g: &LocalGrid<W, H>, p: Vec2) -> Option<Vec2> {
        sample(g, p).map(|(_, grad)| grad)
    }

    #[test]
    fn the_gradient_of_a_linear_field_is_exact_and_walls_mirror_it() {
        let mut g = free::<16, 16>(|p| 0.5 + 0.3 * p.x - 0.2 * p.y);
        for p in [Vec2::new(0.0, 0.0), Vec2::new(0.13, -0.27), Vec2::new(-0.41, 0.38)] {
            let grad = gradient(&g, p).unwrap();
            assert!((grad - Vec2::new(0.3, -0.2)).norm() < 1e-4, "{p:?}: {grad:?}");
        }
        // A wall east of a cell: its centre's x-difference mirrors, so it halves.
        let c = g.cell(8, 8).unwrap();
        g.set_kind(g.cell(9, 8).unwrap(), CellKind::Obstacle);
        let grad = gradient(&g, g.centre(c)).unwrap();
        assert!((grad.x - 0.15).abs() < 1e-4 && (grad.y + 0.2).abs() < 1e-4, "{grad:?}");
    }

    #[test]
    fn the_gradient_is_none_outside_the_grid_or_inside_walls() {
        let mut g = free::<8, 8>(|_| 0.5);
        assert_eq!(gradient(&g, Vec2::new(5.0, 0.0)), None);
        assert_eq!(gradient(&g, Vec2::new(f32::NAN, 0.0)), None);
        for row in 0..8 {
            for col in 0..8 {
                g.set_kind(g.cell(col, row).unwrap(), CellKind::Obstacle);
            }
        }
        assert_eq!(gradient(&g, Vec2::zeros()), None);
    }

    #[test]
    fn a_streamline_goes_around_a_wall_without_touching_it() {
        let g = wall_problem::<64, 64>();
        let (from, to) = (g.centre(g.cell(16, 32).unwrap()), g.centre(g.cell(48, 32).unwrap()));
        let line = trace::<64, 64, 512>(&g, from, to, &TraceConfig::default()).unwrap();
        assert_eq!(line.outcome, TraceOutcome::Arrived);
        assert_eq!((line.points.first(), line.points.last()), (Some(&from), Some(&to)));
        assert!(stays_open(&g, &line));
        // The wall spans rows 8..56 at columns 31 and 32: the path must pass an end of it.
        let rows = line.points.iter().filter_map(|p| g.cell_at(*p)).map(Cell::row);
        assert!(rows.clone().any(|r| !(8..56).contains(&r)));
        // Downhill all the way.
        let v: std::vec::Vec<f32> = line.points.iter().map(|p| sample(&g, *p).unwrap().0).collect();
        assert!(v.windows(2).filter(|w| w[1] > w[0] + 1e-6).count() <= 2, "{v:?}");
    }

    #[test]
    fn a_streamline_threads_a_sensed_disc_with_inflated_obstacles() {
        let mut g = LocalGrid::<64, 64>::new(0.1).unwrap();
        for row in 0..64 {
            for col in 0..64 {
                let (dx, dy) = (col as f32 - 32.0, row as f32 - 32.0);
                let c = g.cell(col, row).unwrap();
                let kind = if dx * dx + dy * dy > 900.0 {
                    CellKind::Unknown
                } else if (dx - 8.0).abs() < 2.0 && dy.abs() < 15.0 {
                    CellKind::Obstacle
                } else {
                    CellKind::Free
                };
                g.set_kind(c, kind);
            }
        }
        g.inflate_obstacles(0.2);
        g.place_source(g.centre_cell()).unwrap();
        let sink = g.cell(60, 33).unwrap();
        g.place_sink(sink).unwrap();
        Solver::<64, 64>::new().solve(&mut g, &SolverConfig::default(), Start::Cold).unwrap();
        let (from, to) = (g.centre(g.centre_cell()), g.centre(sink));
        let line = trace::<64, 64, 512>(&g, from, to, &TraceConfig::default()).unwrap();
        assert_eq!(line.outcome, TraceOutcome::Arrived, "{} points", line.points.len());
        assert!(stays_open(&g, &line));
    }

    #[test]
    fn a_flat_field_stalls_at_once() {
        let g = free::<16, 16>(|_| 0.5);
        let line =
            trace::<16, 16, 32>(&g, Vec2::zeros(), Vec2::new(0.5, 0.5), &TraceConfig::default());
        let line = line.unwrap();
        assert_eq!((line.outcome, line.points.len()), (TraceOutcome::Stalled, 1));
    }

    #[test]
    fn the_step_bound_and_the_buffer_end_a_trace() {
        let g = wall_problem::<64, 64>();
        let (from, to) = (g.centre(g.cell(16, 32).unwrap()), g.centre(g.cell(48, 32).unwrap()));
        let cfg = TraceConfig { max_steps: 5, ..TraceConfig::default() };
        let line = trace::<64, 64, 512>(&g, from, to, &cfg).unwrap();
        assert_eq!((line.outcome, line.points.len()), (TraceOutcome::StepLimit, 6));
        let line = trace::<64, 64, 4>(&g, from, to, &TraceConfig::default()).unwrap();
        assert_eq!((line.outcome, line.points.len()), (TraceOutcome::Full, 4));
    }

    #[test]
    fn bad_settings_and_end_points_are_errors() {
        let g = free::<16, 16>(|p| p.x);
        let ok = TraceConfig::default();
        assert!(ok.validate().is_ok());
        let cases = [
            (TraceConfig { step_m: 0.0, ..ok }, TraceError::BadStep),
            (TraceConfig { step_m: f32::NAN, ..ok }, TraceError::BadStep),
            (TraceConfig { max_steps: 0, ..ok }, TraceError::BadMaxSteps),
            (TraceConfig { min_gradient: -1.0, ..ok }, TraceError::BadMinGradient),
            (TraceConfig { arrive_m: f32::INFINITY, ..ok }, TraceError::BadArrive),
        ];
        for (cfg, err) in cases {
            assert_eq!(trace::<16, 16, 8>(&g, Vec2::zeros(), Vec2::zeros(), &cfg), Err(err));
        }
        let far = Vec2::new(9.0, 0.0);
        assert_eq!(trace::<16, 16, 8>(&g, far, Vec2::zeros(), &ok), Err(TraceError::StartOutside));
        assert_eq!(trace::<16, 16, 8>(&g, Vec2::zeros(), far, &ok), Err(TraceError::GoalOutside));
        let mut walled = g.clone();
        walled.set_kind(walled.cell_at(Vec2::zeros()).unwrap(), CellKind::Obstacle);
        assert_eq!(
            trace::<16, 16, 8>(&walled, Vec2::zeros(), Vec2::new(0.3, 0.0), &ok),
            Err(TraceError::StartBlocked)
        );
        assert!(std::format!("{}", TraceError::BadStep).contains("step_m"));
    }

    proptest! {
        #[test]
        fn traces_on_random_solved_grids_stay_open_and_bounded(
            walls in proptest::collection::vec(0u8..10, 24 * 24),
            source in (0usize..24, 0usize..24),
            sink in (0usize..24, 0usize..24),
            max_steps in 1u16..300,
        ) {
            let mut g = LocalGrid::<24, 24>::new(0.1).unwrap();
            for (i, w) in walls.iter().enumerate() {
                let kind = if *w < 2 { CellKind::Obstacle } else { CellKind::Free };
                g.set_kind(g.cell(i % 24, i / 24).unwrap(), kind);
            }
            let (s, t) = (g.cell(source.0, source.1).unwrap(), g.cell(sink.0, sink.1).unwrap());
            prop_assume!(s != t);
            g.set_kind(s, CellKind::Free);
            g.set_kind(t, CellKind::Free);
            g.place_source(s).unwrap();
            g.place_sink(t).unwrap();
            Solver::<24, 24>::new().solve(&mut g, &SolverConfig::default(), Start::Cold).unwrap();
            let cfg = TraceConfig { max_steps, ..TraceConfig::default() };
            let line = trace::<24, 24, 256>(&g, g.centre(s), g.centre(t), &cfg).unwrap();
            prop_assert!(line.points.len() <= usize::from(max_steps) + 2);
            prop_assert!(stays_open(&g, &line));
        }
    }
}
