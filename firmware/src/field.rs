//! Gradient of the potential and the streamline tracer from q_s to q_p.
//!
//! Sits after the solver in DESIGN.md's flow: once [`crate::solver`] has solved Eq. 3 on the
//! [`LocalGrid`], the path segment P_i of Eq. 4 is the streamline that descends −∇V from the
//! source q_s (V = 1) to the projected point q_p (V = 0). [`trace`] follows it in fixed steps,
//! never enters a wall cell, and ends with a [`TraceOutcome`] — arrival, a stall, the step
//! bound or a full buffer — so it can never loop.

use crate::geometry::{Vec2, distance, norm};
use crate::grid::{CellKind, LocalGrid};

/// Most times a blocked step is halved before the tracer tries sliding along the wall.
const MAX_STEP_HALVINGS: usize = 3;

/// Steps without a lower potential after which the tracer reports a stall.
const STALL_STEPS: u16 = 16;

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
    /// Half-cell steps of 0.05 m, 400 steps (20 m), a floor of 1e-4 /m (well above what
    /// f32 potentials in [0, 1] resolve over a 0.1 m cell, and the solver's tolerance), and
    /// arrival within one 0.1 m cell.
    fn default() -> Self {
        Self { step_m: 0.05, max_steps: 400, min_gradient: 1e-4, arrive_m: 0.1 }
    }
}

impl TraceConfig {
    /// Checks every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`TraceError::BadStep`], [`TraceError::BadMaxSteps`], [`TraceError::BadMinGradient`]
    /// or [`TraceError::BadArrive`] for a value that is not finite and above zero.
    pub fn validate(&self) -> Result<(), TraceError> {
        if !(self.step_m.is_finite() && self.step_m > 0.0) {
            return Err(TraceError::BadStep);
        }
        if self.max_steps == 0 {
            return Err(TraceError::BadMaxSteps);
        }
        if !(self.min_gradient.is_finite() && self.min_gradient > 0.0) {
            return Err(TraceError::BadMinGradient);
        }
        if !(self.arrive_m.is_finite() && self.arrive_m > 0.0) {
            return Err(TraceError::BadArrive);
        }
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

/// ∇V at world point `p`: central differences at the cell centres (a wall or the grid edge
/// mirrors the cell's own value, so ∂V/∂n = 0 there), bilinearly interpolated between the
/// open centres around `p`. `None` outside the grid or with no open cell around `p`.
pub fn gradient_at<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    p: Vec2,
) -> Option<Vec2> {
    sample(grid, p).map(|(_, g)| g)
}

/// Follows −∇V from `from` (q_s) toward `to` (q_p) in steps of `cfg.step_m`.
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
    let mut best = sample(grid, p).map_or(f32::INFINITY, |(v, _)| v);
    let mut since_lower = 0u16;
    for _ in 0..cfg.max_steps {
        if distance(p, to) <= cfg.arrive_m {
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
        let Some(next) = open_step(grid, p, -g / g_norm, cfg.step_m) else {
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
    if distance(p, to) <= cfg.arrive_m {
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

/// Bilinearly interpolated potential and gradient at `p` over the open cell centres around
/// it (weights renormalised over the open ones).
fn sample<const W: usize, const H: usize>(grid: &LocalGrid<W, H>, p: Vec2) -> Option<(f32, Vec2)> {
    grid.cell_at(p)?;
    let (x, y) = grid.to_cells(p);
    let (fx, fy) = (x - 0.5, y - 0.5);
    let (x0, y0) = (libm::floorf(fx), libm::floorf(fy));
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
