//! Guided Step 3: q_p where the route field is shortest on the reachable part of Ω_s.
//!
//! Where it sits: one case of the planner's decision (`planner/mod.rs`), used when the plan
//! input carries a route field ([`crate::route`], `mode = Guided`). The route says how far the
//! goal is from each memory cell over everything the robot has sensed; the local grid says, at
//! its finer resolution and with the body's inflation, which cells the robot can actually reach
//! from q_s. In this order:
//!
//! - **Goal (Step 3, last segment)**: the aim lies in a reachable cell: q_p = the aim. A goal
//!   inside the clearance margin next to an obstacle is approached to the reachable point
//!   nearest it (within the goal tolerance), the grid drawn again with δ alone if the margin
//!   hides it ([`Decision::Tighten`]). Then Step 5.
//! - **Route (Step 3 guided)**: q_p = the reachable interior cell (pulled back from unknown
//!   space by δ + margin) with the shortest route — the farthest point along the best route
//!   the robot can reach inside Ω_s; among cells within [`TIE_UNITS`] of the shortest, the one
//!   nearest the aim in a straight line (an 8-connected route's length barely changes with
//!   direction, so that keeps a straight course in open space). If no interior cell makes
//!   route progress, any reachable cell (q_p on Γ'' itself).
//! - **Closed gap**: no reachable cell makes route progress — the route runs through a gap the
//!   local grid, with the body's inflation, shows closed, or into unknown space the robot
//!   cannot get into from here. The first memory cell along the route the robot cannot reach
//!   is closed to the route ([`Decision::Close`]) and the route is computed again; closures are
//!   finite, so this ends.
//! - **No route**: no reachable cell has a route to the aim. Looked at again from a slightly
//!   turned pose ([`MAX_ENCLOSED_PLANS`] views in all), this is the memory's proof that no way
//!   exists through anything not seen blocked: the goal is unreachable.
//!
//! Progress needs no visit counts or give-up heuristics here: every plan either shortens the
//! route from q_s or learns something (a cell turns occupied, a gap is closed), and both are
//! finite; `max_plans` × [`GUIDED_PLANS_FACTOR`] bounds the attempt all the same.
//!
//! [`MAX_ENCLOSED_PLANS`]: super::MAX_ENCLOSED_PLANS

use super::reach::Set;
use super::{Choice, Decision, Masks, PlanCase, PlanInput, Planner};
use crate::config::Config;
use crate::geometry::{Vec2, at_least_apart, closer_than, distance};
use crate::grid::{Cell, LocalGrid, bits_of};
use crate::route::{GridRoute, ORTH_COST, ROUTE_WINDOW, RouteField};

/// Route lengths this close to the shortest count as equally short, units.
pub const TIE_UNITS: u32 = 2;

/// Route progress a plan must make, units (one memory cell).
pub const PROGRESS_UNITS: u32 = ORTH_COST;

/// Route lengths from q_s this short mean the goal's own neighbourhood, units (three cells).
const NEAR_GOAL_UNITS: u32 = 3 * ORTH_COST;

/// A guided attempt may take this many times `max_plans` plans (each makes progress).
pub const GUIDED_PLANS_FACTOR: u32 = 4;

/// What the route field suggests.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Guided {
    /// q_p: this reachable cell (centre).
    Target(Vec2),
    /// No reachable cell gets nearer by the route; the route's way on (a memory cell centre)
    /// cannot be reached.
    Stalled(Option<Vec2>),
    /// No reachable cell has a route.
    NoRoute,
}

impl Planner {
    /// The guided decision (see the module docs) on a prepared grid with `route`.
    pub(super) fn decide_guided<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        input: &PlanInput<'_, N>,
        route: &RouteField,
    ) -> Decision {
        let (cfg, q_s, aim) = (input.cfg, input.start, input.aim);
        let d_aim = distance(q_s, aim);
        if d_aim <= input.aim_tolerance_m {
            return Decision::Arrived;
        }
        self.plans = self.plans.saturating_add(1);
        if self.plans > cfg.max_plans.saturating_mul(GUIDED_PLANS_FACTOR) {
            log::warn!("planner: {} plans without reaching the aim: unreachable", self.plans);
            return Decision::Unreachable;
        }
        self.visited.visit(q_s, cfg.visit_cell_m);
        if let Some(c) = grid.cell_at(aim).filter(|&c| masks.is_reachable(c)) {
            self.enclosed = 0;
            return Decision::Plan(Choice {
                target: aim,
                cell: c,
                case: PlanCase::Goal,
                side: None,
            });
        }
        let near = route.length_units(q_s).is_some_and(|r| r <= NEAR_GOAL_UNITS);
        if near || d_aim <= cfg.inflation_m() + input.aim_tolerance_m + cfg.cell_m {
            if let Some(c) = approach(grid, masks, q_s, aim, input.aim_tolerance_m) {
                self.enclosed = 0;
                return Decision::Plan(c);
            }
            if near && !input.tight {
                return Decision::Tighten;
            }
        }
        match choose(grid, masks, route, cfg, q_s, aim) {
            Guided::Target(p) => match grid.cell_at(p) {
                Some(cell) => {
                    self.enclosed = 0;
                    Decision::Plan(Choice { target: p, cell, case: PlanCase::Route, side: None })
                }
                None => self.no_exit(input.scan.len()),
            },
            Guided::Stalled(Some(gap)) => Decision::Close(gap),
            Guided::Stalled(None) | Guided::NoRoute
                if route.passage() == crate::route::Passage::Believed =>
            {
                Decision::Relax
            }
            Guided::Stalled(None) | Guided::NoRoute => {
                log::info!(
                    "planner: no reachable cell nearer by the route from ({:.2}, {:.2})",
                    q_s.x,
                    q_s.y
                );
                self.no_exit(input.scan.len())
            }
        }
    }
}

/// The last piece to a goal `aim` that lies off the reachable cells (in the clearance margin
/// next to an obstacle): the goal clamped into the nearest reachable cell, if that is within
/// `tolerance_m` of it and not where the robot stands.
fn approach<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    masks: &Masks<H>,
    q_s: Vec2,
    aim: Vec2,
    tolerance_m: f32,
) -> Option<Choice> {
    let h = APPROACH_INSET * grid.cell_m();
    let clamp_into = |c: Cell| {
        let m = grid.centre(c);
        Vec2::new(aim.x.max(m.x - h).min(m.x + h), aim.y.max(m.y - h).min(m.y + h))
    };
    // Not the robot's own cell either: q_s and q_p need cells of their own.
    let own = grid.cell_at(q_s);
    let (d, cell) = masks
        .reach_cells(grid)
        .filter(|c| Some(*c) != own)
        .map(|c| (distance(clamp_into(c), aim), c))
        .min_by(|a, b| a.0.total_cmp(&b.0))?;
    let target = clamp_into(cell);
    (d <= tolerance_m && distance(target, q_s) > FINAL_STEP_M).then_some(Choice {
        target,
        cell,
        case: PlanCase::Goal,
        side: None,
    })
}

/// How far inside its cell a clamped approach point stays, in cells.
const APPROACH_INSET: f32 = 0.49;

/// Shorter final steps than this are not worth driving, metres.
const FINAL_STEP_M: f32 = 0.02;

/// The route's choice of q_p (see the module docs): among the interior cells first, then, if
/// none of them makes route progress, among every reachable cell.
fn choose<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    masks: &Masks<H>,
    route: &RouteField,
    cfg: &Config,
    q_s: Vec2,
    aim: Vec2,
) -> Guided {
    let lookup = route.on_grid(grid);
    let here = route.length_units(q_s).or_else(|| {
        masks
            .reach_cells(grid)
            .filter(|&c| closer_than(grid.centre(c), q_s, cfg.min_segment_m))
            .filter_map(|c| lookup.length_units(c))
            .min()
    });
    let on =
        Candidates { masks, grid, lookup: &lookup, q_s, aim, min_segment_m: cfg.min_segment_m };
    let pick = best_of(&on, Set::Interior, here).or_else(|| best_of(&on, Set::Reach, here));
    if let Some(p) = pick {
        return Guided::Target(p);
    }
    let any_route = masks.reach_cells(grid).any(|c| lookup.length_units(c).is_some());
    if any_route { stalled(grid, masks, route, q_s) } else { Guided::NoRoute }
}

/// What guided Step 3 picks q_p among: the prepared grid and its masks, the route's lengths
/// on the grid, q_s, the aim and the shortest segment worth a plan.
#[derive(Clone, Copy)]
struct Candidates<'a, const W: usize, const H: usize> {
    masks: &'a Masks<H>,
    grid: &'a LocalGrid<W, H>,
    lookup: &'a GridRoute<'a, W, H>,
    q_s: Vec2,
    aim: Vec2,
    min_segment_m: f32,
}

/// The cell of `set` at least `min_segment_m` from q_s with the shortest route, if that makes
/// route progress from `here`; among the nearly shortest, the one nearest the aim (the first
/// in row order of equally near ones).
///
/// Two passes over the set's row words: the shortest route, then the nearest tied cell.
fn best_of<const W: usize, const H: usize>(
    on: &Candidates<'_, W, H>,
    set: Set,
    here: Option<u32>,
) -> Option<Vec2> {
    let Candidates { masks, grid, lookup, q_s, aim, min_segment_m: m } = *on;
    // Only cells in the box around q_s can be nearer than a segment: the rest are far
    // without a test.
    let reach = Vec2::new(m, m) + Vec2::new(grid.cell_m(), grid.cell_m());
    let (cols, rows) = grid.box_cells(q_s - reach, q_s + reach);
    let far = |c: Cell| {
        !(cols.contains(&c.col()) && rows.contains(&c.row()))
            || at_least_apart(grid.centre(c), q_s, m)
    };
    let each = |f: &mut dyn FnMut(Cell)| {
        for (row, &word) in masks.words(set).iter().enumerate() {
            for col in bits_of(word) {
                if let Some(c) = grid.cell(col, row) {
                    f(c);
                }
            }
        }
    };
    let mut shortest: Option<u32> = None;
    each(&mut |c| {
        if let Some(r) = lookup.length_units(c).filter(|_| far(c)) {
            shortest = Some(shortest.map_or(r, |s| s.min(r)));
        }
    });
    let shortest = shortest?;
    if here.is_some_and(|h| shortest.saturating_add(PROGRESS_UNITS) > h) {
        return None;
    }
    let mut best: Option<(Vec2, f32)> = None;
    each(&mut |c| {
        let tied = lookup.length_units(c).is_some_and(|r| r <= shortest.saturating_add(TIE_UNITS));
        if tied && far(c) {
            let p = grid.centre(c);
            let d = distance(p, aim);
            if best.is_none_or(|(_, b)| d.total_cmp(&b) == core::cmp::Ordering::Less) {
                best = Some((p, d));
            }
        }
    });
    best.map(|(p, _)| p)
}

/// The route's way on from `q_s` that the robot cannot reach: walks the route downhill from
/// q_s's memory cell and returns the first cell none of whose grid cells is reachable (an
/// obstacle the memory missed, a gap narrower than the body, or unknown space the robot cannot
/// get into from here) — to be closed.
fn stalled<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    masks: &Masks<H>,
    route: &RouteField,
    q_s: Vec2,
) -> Guided {
    let mut at = q_s;
    let mut value = route.length_units(at).unwrap_or(u32::MAX);
    for _ in 0..ROUTE_WINDOW * ROUTE_WINDOW {
        let Some((next, v)) = route.downhill(at).filter(|&(_, v)| v < value) else { break };
        (at, value) = (next, v);
        let reachable = covered(route.cell_m(), grid.cell_m())
            .filter_map(|o| grid.cell_at(at + o))
            .any(|c| masks.is_reachable(c));
        if !reachable {
            return Guided::Stalled(Some(at));
        }
    }
    Guided::Stalled(None)
}

/// Offsets from a memory cell's centre to the centres of the grid cells it covers (at most
/// 5 × 5).
fn covered(mem_cell_m: f32, cell_m: f32) -> impl Iterator<Item = Vec2> {
    let n = crate::geometry::floor(0.5 * mem_cell_m / cell_m);
    let n = if n.is_finite() { (n as i32).clamp(0, 2) } else { 0 };
    (-n..=n).flat_map(move |i| (-n..=n).map(move |j| Vec2::new(i as f32, j as f32) * cell_m))
}
