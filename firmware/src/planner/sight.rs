//! The line of sight from q_s to the aim (paper Step 3): where it leaves the reachable
//! region, and the Line of sight case that places q_p on it.
//!
//! Where it sits in DESIGN.md's flow: part of `firmware::planner` (Steps 2–4), after the
//! masks of [`super::reach`] are built. [`line_of_sight`] walks the line in half-cell steps
//! and says how its reachable stretch ends ([`Exit`]); [`Planner::along_sight`] is the case
//! of Step 3 that takes q_p on it.
//!
//! # How the case is read
//!
//! Walking the line of sight from q_s to the goal, it leaves the reachable region into
//! unknown space (Γ'') at least `min_segment_m` away: q_p = the last interior cell on it —
//! the projected point q_p of §2.1. Also when the line of sight runs at least
//! `los_to_obstacle_m` through reachable space before it meets an obstacle: q_p is then the
//! last interior cell before it (q_p on Γ' along the line of sight; a far echo across a
//! corridor is as likely its walls converging in a 25° cone as a wall across it, and nearer
//! readings tell). A line of sight into space the robot has already been through, or ending
//! near a dead end, gives way to the other cases. A line of sight closed only by a thin layer
//! of obstacle cells with cells seen free beyond it is a *squeeze* ([`super::squeeze`]).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; the walk takes at most [`MAX_RAY_STEPS`] steps.
#![allow(clippy::doc_markdown)]

use super::reach::Masks;
use super::{Choice, Ctx, MAX_RAY_STEPS, Pick, PlanCase, Planner};
use crate::geometry::{Vec2, distance, steps_along};
use crate::grid::{Cell, CellKind, LocalGrid};

/// Where the line of sight leaves the reachable region.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Ray {
    /// The farthest interior cell on the reachable stretch from q_s.
    pub(super) last_interior: Option<Cell>,
    /// How the reachable stretch ended.
    pub(super) exit: Exit,
}

/// What ends the reachable stretch of the line of sight.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Exit {
    /// Unknown space or the grid edge (Γ'').
    Open,
    /// Inflation only: the ray runs on through sensed-free cells to open space or the aim.
    Squeeze,
    /// A sensed obstacle.
    Obstacle,
    /// The aim itself, reached inside the reachable region.
    Aim,
}

/// Walks the line of sight from `q_s` to `aim` in half-cell steps. Past the reachable
/// stretch, a layer of at most `squeeze_m` of obstacle cells followed by free cells (seen
/// free, beyond the inflation) is a squeeze; unknown space right after the layer, or a
/// thicker layer, is an obstacle.
pub(super) fn line_of_sight<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    masks: &Masks<H>,
    q_s: Vec2,
    aim: Vec2,
    squeeze_m: f32,
) -> Ray {
    let len = distance(q_s, aim);
    let step = 0.5 * grid.cell_m();
    let u = if len > 0.0 { (aim - q_s) / len } else { Vec2::zeros() };
    let steps = steps_along(len, step, MAX_RAY_STEPS);
    let mut ray = Ray { last_interior: None, exit: Exit::Open };
    let mut left_at: Option<f32> = None;
    for i in 0..=steps {
        let t = (step * i as f32).min(len);
        let p = q_s + u * t;
        let Some(c) = grid.cell_at(p) else {
            // Off the grid: unknown space, or nothing seen free past an obstacle layer.
            ray.exit = if left_at.is_none() { Exit::Open } else { Exit::Obstacle };
            return ray;
        };
        match left_at {
            None => {
                if masks.is_reachable(c) {
                    if masks.is_interior(c) {
                        ray.last_interior = Some(c);
                    }
                    continue;
                }
                if grid.kind(c) == CellKind::Unknown {
                    ray.exit = Exit::Open;
                    return ray;
                }
                left_at = Some(t);
            }
            Some(t0) => {
                if masks.is_reachable(c) || grid.kind(c) == CellKind::Free {
                    ray.exit = Exit::Squeeze;
                    return ray;
                }
                if grid.kind(c) == CellKind::Unknown || t - t0 > squeeze_m {
                    ray.exit = Exit::Obstacle;
                    return ray;
                }
            }
        }
    }
    ray.exit = if left_at.is_none() { Exit::Aim } else { Exit::Squeeze };
    ray
}

impl Planner {
    /// Step 3 along the line of sight (see the module docs): q_p on `ray`, a look again from
    /// a squeeze, or `None` to try the other cases. A line of sight into open space the robot
    /// has already been in (it looked open from here before, and led back) gives way to the
    /// detour search; a squeeze only once the planner is `stuck`.
    pub(super) fn along_sight<const W: usize, const H: usize, const N: usize>(
        &mut self,
        at: &Ctx<'_, W, H, N>,
        ray: Ray,
        stuck: bool,
    ) -> Option<Pick> {
        let (grid, cfg, q_s) = (at.grid, at.cfg, at.q_s);
        let far_obstacle = ray.exit == Exit::Obstacle
            && ray
                .last_interior
                .is_some_and(|c| distance(grid.centre(c), q_s) >= cfg.los_to_obstacle_m);
        if !(far_obstacle || matches!(ray.exit, Exit::Open | Exit::Squeeze | Exit::Aim)) {
            return None;
        }
        let c = ray.last_interior?;
        let p = grid.centre(c);
        let been =
            self.visited.crossed(q_s, p, cfg.visit_cell_m) || self.near_dead_end(p, q_s, cfg);
        let refuse = match ray.exit {
            Exit::Squeeze => stuck && been,
            _ => been,
        };
        if distance(p, q_s) >= cfg.min_segment_m && !refuse {
            let case =
                if ray.exit == Exit::Squeeze { PlanCase::Squeeze } else { PlanCase::LineOfSight };
            return Some(Pick::Go(Choice { target: p, cell: c, case, side: None }));
        }
        // At the squeeze already: look again with the beams shifted.
        if ray.exit == Exit::Squeeze && !refuse && self.may_look(q_s, cfg) {
            return Some(Pick::Look);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use crate::geometry::{Pose, Vec2, distance};
    use crate::grid::CellKind;
    use crate::planner::{PlanCase, Planner};
    use crate::testkit::{decide, open_room, plan};

    #[test]
    fn step3_places_target_on_the_line_of_sight() {
        let mut p = Planner::new();
        let pose = Pose::new(0.0, 0.0, 0.3);
        let goal = Vec2::new(10.0, 5.0);
        let (d, at) = decide(&mut p, &open_room(), pose, goal);
        let c = plan(d);
        assert_eq!(c.case, PlanCase::LineOfSight);
        let u = (goal - pose.position).normalize();
        let off = (c.target - pose.position).perp(&u).abs();
        assert!(off < 0.1, "q_p {:?} is {off} m off the line of sight", c.target);
        // On the pulled-back edge of the sensed region: about ε + mount − (δ + margin) away.
        let r = distance(c.target, pose.position);
        assert!(r > 2.6 && r < 3.2, "{r}");
        assert!(at.masks.is_interior(c.cell) && at.grid.kind(c.cell) == CellKind::Free);
    }
}
