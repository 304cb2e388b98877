//! §2.3 case 4, the extension corridor: a known-free stretch of the stored route solved as
//! one local problem whose Ω_s is the corridor itself.
//!
//! Where it sits in DESIGN.md's flow: part of `firmware::planner`, used in improved attempts
//! only. [`crate::improve`] marks a route leg as a corridor where the stored path proves it
//! free with room on both sides; when the robot plans on such a leg,
//! [`Planner::decide_corridor`] makes the corridor the whole of Ω_s ([`apply_corridor`]) and
//! takes its far end ([`corridor_target`]) as q_p, so the solve gives a straight segment
//! (Fig. 7). A newly sensed obstacle stays an obstacle in the corridor; if it blocks the way
//! the caller plans normally instead.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; loops are bounded by W·H and [`MAX_RAY_STEPS`].
#![allow(clippy::doc_markdown)]

use super::reach::Masks;
use super::{Choice, Decision, MAX_RAY_STEPS, PlanCase, PlanInput, Planner};
use crate::geometry::{
    Vec2, distance, fmax, fmin, point_segment_distance, steps_along, within, within_segment,
};
use crate::grid::{CellKind, LocalGrid};
use crate::occupancy::{Belief, NEAR_ECHO_M, Occupancy};

/// A leg of an improved attempt's route, from the previous regional goal (or the start) to
/// the next regional goal q_r.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Leg {
    /// Where the leg starts, world metres.
    pub from: Vec2,
    /// q_r, where it ends, world metres.
    pub to: Vec2,
    /// Half the corridor's width, metres (`corridor_half_width_m`, or more for a leg whose
    /// narrow corridor a sensed obstacle cuts).
    pub half_width_m: f32,
}

impl Planner {
    /// §2.3 case 4: on a grid already [`prepare`](Planner::prepare)d, makes the corridor
    /// along `leg` the whole of Ω_s and plans from q_s (`input.start`) to its far end,
    /// arrived within `input.aim_tolerance_m` of `leg.to`. `None` (nothing counted) if q_s
    /// is off the corridor or its end is not reachable in it (say, a newly sensed obstacle
    /// blocks it): the caller then prepares again and [`decide`](Planner::decide)s.
    pub fn decide_corridor<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &mut LocalGrid<W, H>,
        masks: &mut Masks<H>,
        input: &PlanInput<'_, N>,
        leg: Leg,
    ) -> Option<Decision> {
        let (cfg, q_s, Leg { from, to, half_width_m: half }) = (input.cfg, input.start, leg);
        let d_aim = distance(q_s, to);
        if d_aim <= input.aim_tolerance_m {
            return Some(Decision::Arrived);
        }
        if point_segment_distance(q_s, from, to) > half {
            return None;
        }
        apply_corridor(grid, from, to, half);
        if let Some(memory) = input.memory {
            trust_memory_far(grid, memory, q_s, from, to, half);
        }
        let seed = grid.cell_at(q_s)?;
        grid.set_kind(seed, CellKind::Free);
        masks.build(grid, seed, 0);
        let target = even_piece(q_s, from, to, corridor_target(grid, from, to)?);
        let cell = grid.cell_at(target)?;
        if !masks.is_reachable(cell) || distance(target, q_s) < cfg.min_segment_m.min(d_aim) {
            log::debug!(
                "corridor ({:.2}, {:.2}) -> ({:.2}, {:.2}) refused: its end ({:.2}, {:.2}) {}",
                from.x,
                from.y,
                to.x,
                to.y,
                target.x,
                target.y,
                if masks.is_reachable(cell) { "too near" } else { "not reachable in it" }
            );
            return None;
        }
        if let Err(verdict) = self.account(cfg, d_aim, q_s) {
            return Some(verdict);
        }
        self.visited.visit(q_s, cfg.visit_cell_m);
        self.enclosed = 0;
        self.wall_side = None;
        let case = PlanCase::Corridor;
        Some(Decision::Plan(Choice { target, cell, case, side: None }))
    }
}

/// §2.3 case 4: makes the corridor of `half_width_m` around segment `from`–`to` the whole of
/// Ω_s: its cells free unless sensed as obstacles, every other cell unknown. Returns the free
/// cells.
pub fn apply_corridor<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    from: Vec2,
    to: Vec2,
    half_width_m: f32,
) -> usize {
    let mut free = 0;
    for row in 0..H {
        // Only the row's cells near the corridor need the distance test; the rest are out.
        let near = row_near_corridor(grid, row, from, to, half_width_m);
        for col in 0..W {
            let Some(c) = grid.cell(col, row) else { continue };
            let inside =
                near.contains(&col) && within_segment(grid.centre(c), from, to, half_width_m);
            let k = grid.kind(c);
            if inside && k != CellKind::Obstacle {
                grid.set_kind(c, CellKind::Free);
                free += 1;
            } else if !inside {
                grid.set_kind(c, CellKind::Unknown);
            }
        }
    }
    free
}

/// The columns of `row` that may hold a cell centre within `half_width_m` of the segment
/// `from`–`to`; every column if the sums are not finite. A centre (x, y) that near has a
/// nearest segment point s with |s.y − y| ≤ h and |s.x − x| ≤ h: s is on the piece of the
/// segment within h of the row's height, whose x extent, widened by h, holds x. Both bounds
/// get a cell to spare, far beyond the rounding of the sums (and of the test the caller makes
/// of each column), so no centre within h is left out.
fn row_near_corridor<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    row: usize,
    from: Vec2,
    to: Vec2,
    half_width_m: f32,
) -> core::ops::Range<usize> {
    let Some(c) = grid.cell(0, row) else { return 0..0 };
    let y = grid.centre(c).y;
    let (d, reach) = (to - from, half_width_m + grid.cell_m());
    // The parameters t ∈ [0, 1] of the segment's points within h and a cell of height y (a
    // segment this flat: all of it, or none, by its start, with its rise added).
    let (t0, t1) = if d.y.abs() > 1e-6 {
        let (a, b) = ((y - reach - from.y) / d.y, (y + reach - from.y) / d.y);
        (fmax(fmin(a, b), 0.0), fmin(fmax(a, b), 1.0))
    } else if (from.y - y).abs() <= reach + d.y.abs() {
        (0.0, 1.0)
    } else {
        (1.0, 0.0)
    };
    if !(t0.is_finite() && t1.is_finite() && reach.is_finite()) {
        return 0..W;
    }
    if t0 > t1 {
        return 0..0;
    }
    let (x0, x1) = (from.x + d.x * t0, from.x + d.x * t1);
    let (lo, hi) = (Vec2::new(fmin(x0, x1) - reach, y), Vec2::new(fmax(x0, x1) + reach, y));
    grid.box_cells(lo, hi).0
}

/// In the corridor of `half_width_m` around `from`–`to`, frees the obstacle cells farther
/// than [`NEAR_ECHO_M`] from `q_s` that the occupancy memory believes free: a far sonar arc
/// is wide and says only that something lies somewhere on it, while the leg was seen free
/// with room, again and again; an obstacle that is really new is drawn again, and kept, once
/// the robot comes near it (and the too-close stop watches the way meanwhile). Returns the
/// cells freed.
fn trust_memory_far<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    memory: &Occupancy,
    q_s: Vec2,
    from: Vec2,
    to: Vec2,
    half_width_m: f32,
) -> usize {
    let mut freed = 0;
    for row in 0..H {
        for col in 0..W {
            let Some(c) = grid.cell(col, row) else { continue };
            if grid.kind(c) != CellKind::Obstacle {
                continue;
            }
            let p = grid.centre(c);
            if distance(p, q_s) <= NEAR_ECHO_M
                || !within_segment(p, from, to, half_width_m)
                || memory.belief_at(p) != Some(Belief::Free)
            {
                continue;
            }
            grid.set_kind(c, CellKind::Free);
            freed += 1;
        }
    }
    freed
}

/// A leg longer than the grid is driven in pieces: with `seen` the farthest point of the leg
/// `from`–`to` in the grid, the end of the first of the equal pieces the rest of the leg from
/// (the projection of) `q_s` takes, so that no piece is a short remnant (a corridor of a few
/// cells gives a poor field). `seen` itself if it is the leg's end.
fn even_piece(q_s: Vec2, from: Vec2, to: Vec2, seen: Vec2) -> Vec2 {
    let len = distance(from, to);
    if seen == to || len <= 0.0 {
        return seen;
    }
    let u = (to - from) / len;
    let at = within((q_s - from).dot(&u), 0.0, len);
    let reach = (seen - from).dot(&u) - at;
    let pieces = libm::ceilf((len - at) / reach);
    if !(pieces.is_finite() && pieces >= 1.0) {
        return seen;
    }
    from + u * (at + (len - at) / pieces)
}

/// The far end of the corridor `from`–`to` as seen in `grid`: `to` if it lies two cells
/// inside the grid, else the last point of the segment that does.
pub fn corridor_target<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    from: Vec2,
    to: Vec2,
) -> Option<Vec2> {
    let margin = 2.0 * grid.cell_m();
    let lo = grid.origin() + Vec2::new(margin, margin);
    let hi =
        grid.origin() + Vec2::new(W as f32, H as f32) * grid.cell_m() - Vec2::new(margin, margin);
    let inside = |p: Vec2| p.x >= lo.x && p.y >= lo.y && p.x <= hi.x && p.y <= hi.y;
    let len = distance(from, to);
    let step = 0.5 * grid.cell_m();
    let steps = steps_along(len, step, MAX_RAY_STEPS);
    let u = if len > 0.0 { (to - from) / len } else { Vec2::zeros() };
    // From the far end back, the first point inside the grid.
    (0..=steps).map(|i| to - u * (step * i as f32).min(len)).find(|&p| inside(p))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::testkit::{Grid, open_room, prepared};

    #[test]
    fn a_corridor_leg_is_planned_to_its_far_end() {
        let mut at = prepared(&open_room(), Pose::new(0.0, 0.0, 0.0));
        let leg = Leg { from: Vec2::new(-1.0, 0.0), to: Vec2::new(2.0, 0.0), half_width_m: 0.15 };
        let input = PlanInput {
            scan: &at.scan,
            cfg: &at.cfg,
            start: Vec2::zeros(),
            aim: leg.to,
            aim_tolerance_m: at.cfg.waypoint_tolerance_m,
            extra_inflation_m: 0.0,
            tight: false,
            narrow: false,
            memory: None,
            route: None,
            near: &[],
        };
        let mut p = Planner::new();
        // Off the corridor: nothing decided, nothing counted.
        let off = PlanInput { start: Vec2::new(0.0, 1.0), ..input };
        assert_eq!(p.decide_corridor(&mut at.grid, &mut at.masks, &off, leg), None);
        assert_eq!(p.plans(), 0);
        let Some(Decision::Plan(c)) = p.decide_corridor(&mut at.grid, &mut at.masks, &input, leg)
        else {
            panic!("no corridor plan");
        };
        assert_eq!((c.case, c.target), (PlanCase::Corridor, leg.to));
        assert_eq!(p.plans(), 1);
    }

    #[test]
    fn corridor_is_the_whole_domain() {
        let mut grid = Grid::new(0.1).unwrap();
        grid.recentre(Vec2::zeros());
        for row in 0..64 {
            for col in 0..64 {
                let c = grid.cell(col, row).unwrap();
                grid.set_kind(c, CellKind::Free);
            }
        }
        let obstacle = grid.cell_at(Vec2::new(1.0, 0.0)).unwrap();
        grid.set_kind(obstacle, CellKind::Obstacle);
        let free = apply_corridor(&mut grid, Vec2::zeros(), Vec2::new(2.0, 0.0), 0.15);
        assert!(free > 40 && free < 100, "{free}");
        assert_eq!(grid.kind(obstacle), CellKind::Obstacle, "sensed obstacles stay");
        assert_eq!(grid.kind(grid.cell_at(Vec2::new(1.0, 0.5)).unwrap()), CellKind::Unknown);
        assert_eq!(
            corridor_target(&grid, Vec2::zeros(), Vec2::new(2.0, 0.0)),
            Some(Vec2::new(2.0, 0.0))
        );
        let far = corridor_target(&grid, Vec2::zeros(), Vec2::new(9.0, 0.0)).unwrap();
        assert!(far.x < 3.2 && far.x > 2.8, "{far:?}");
    }

    proptest::proptest! {
        /// Only the cells near the corridor are tested, and the corridor is exactly the cells
        /// whose centres lie within the half width of its segment.
        #[test]
        fn the_corridor_is_the_cells_within_its_half_width(
            ax in -4.0f32..4.0, ay in -4.0f32..4.0, bx in -4.0f32..4.0, by in -4.0f32..4.0,
            half in 0.0f32..0.6, flat in proptest::bool::ANY,
        ) {
            let (from, to) = (Vec2::new(ax, ay), Vec2::new(bx, if flat { ay } else { by }));
            let mut grid = Grid::new(0.1).unwrap();
            grid.recentre(Vec2::new(0.03, -0.02));
            let free = apply_corridor(&mut grid, from, to, half);
            let mut want = 0;
            for row in 0..64 {
                for col in 0..64 {
                    let c = grid.cell(col, row).unwrap();
                    let inside = point_segment_distance(grid.centre(c), from, to) <= half;
                    want += usize::from(inside);
                    let kind = if inside { CellKind::Free } else { CellKind::Unknown };
                    proptest::prop_assert_eq!(grid.kind(c), kind, "cell {:?}", c);
                }
            }
            proptest::prop_assert_eq!(free, want);
        }
    }
}
