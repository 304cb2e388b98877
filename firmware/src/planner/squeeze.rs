//! The Squeeze case of Step 3: a passage too tight to trust from here, driven up to and
//! looked at again from close by.
//!
//! Where it sits in DESIGN.md's flow: part of `firmware::planner` (Steps 2–4), beside the
//! line of sight ([`super::sight`]) and the detour. The planner comes here when the line of
//! sight is closed only by a thin layer of obstacle cells with cells seen free beyond it
//! ([`super::sight::Exit::Squeeze`]), or when a free edge is reachable only without the
//! inflation (the *probe* cells of [`super::reach`]) and lies much nearer the goal than any
//! other choice: q_p is then the reachable cell nearest the passage.
//!
//! # Why
//!
//! The paper's robot senses a door it can pass through as free space. With 25° cones a
//! 0.8 m door seen from afar is only ever seen through one cone at a time, and the arc of the
//! cone beside it closes it in configuration space. Close up, or after turning in place by
//! half the transducer spacing ([`look_turn_rad`], at most [`MAX_LOOKS`] times per place), the
//! union of the cones that saw through it opens it — or shows it is closed.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates.
#![allow(clippy::doc_markdown)]

use core::f32::consts::PI;

use super::reach::Set;
use super::{Choice, Ctx, Pick, PlanCase, Planner};
use crate::config::Config;
use crate::geometry::{Vec2, distance};
use crate::grid::Cell;
use crate::sensing::Scan;

/// Turns in place to look again at one place, at most.
const MAX_LOOKS: u8 = 2;

/// A free edge beyond a passage too tight to trust, and where to see it from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Probe {
    /// The probe cell nearest the projection of the aim, world metres.
    edge: Vec2,
    /// The reachable interior cell nearest that edge.
    near: Cell,
}

/// Half the transducer spacing of `scan`'s ring, radians: a turn in place by this puts the
/// next view's beams between this view's.
pub(super) fn look_turn_rad<const N: usize>(scan: &Scan<N>) -> f32 {
    PI / scan.len().max(1) as f32
}

impl Planner {
    /// The probe cell nearest `projected` and the reachable cell nearest it, if both exist.
    pub(super) fn probe<const W: usize, const H: usize, const N: usize>(
        &self,
        at: &Ctx<'_, W, H, N>,
        projected: Vec2,
    ) -> Option<Probe> {
        let edge = at.grid.centre(self.best_cell(at, projected, Set::Probe, None)?);
        let near = self.best_cell(at, edge, Set::Interior, None)?;
        Some(Probe { edge, near })
    }

    /// Drive up to a passage too tight to trust (or, standing at it already, look again
    /// with the beams shifted) when its far side `probe` is much nearer the projection than
    /// the `alternative` q_p; `None` to keep the alternative.
    pub(super) fn squeeze_pick<const W: usize, const H: usize, const N: usize>(
        &mut self,
        at: &Ctx<'_, W, H, N>,
        projected: Vec2,
        probe: Option<Probe>,
        alternative: Option<Vec2>,
        stuck: bool,
    ) -> Option<Pick> {
        let (cfg, q_s) = (at.cfg, at.q_s);
        let Probe { edge, near: c } = probe?;
        let cost = |p: Vec2| self.cost(p, projected, q_s, cfg);
        if alternative.is_some_and(|a| cost(edge) + 2.0 * cfg.min_segment_m >= cost(a)) {
            return None;
        }
        let near = at.grid.centre(c);
        if distance(q_s, edge) <= distance(near, edge) + cfg.cell_m {
            return self.may_look(q_s, cfg).then_some(Pick::Look);
        }
        if stuck && self.near_dead_end(near, q_s, cfg) {
            return None;
        }
        Some(Pick::Go(Choice { target: near, cell: c, case: PlanCase::Squeeze, side: None }))
    }

    /// Whether the robot may turn in place to look again from `q_s` ([`MAX_LOOKS`] times per
    /// place).
    pub(super) fn may_look(&mut self, q_s: Vec2, cfg: &Config) -> bool {
        match self.looked_at {
            Some(p) if distance(p, q_s) < cfg.min_segment_m => {
                if self.looks >= MAX_LOOKS {
                    return false;
                }
                self.looks += 1;
            }
            _ => {
                self.looked_at = Some(q_s);
                self.looks = 1;
            }
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::testkit::{Seg, decide, open_room, plan, prepared};

    #[test]
    fn at_a_squeeze_the_planner_looks_again_at_most_twice() {
        let cfg = Config::default();
        let mut p = Planner::new();
        assert!(p.may_look(Vec2::zeros(), &cfg));
        assert!(p.may_look(Vec2::new(0.05, 0.0), &cfg));
        assert!(!p.may_look(Vec2::new(0.1, 0.0), &cfg), "a third look at the same place");
        assert!(p.may_look(Vec2::new(2.0, 0.0), &cfg), "a new place");
    }

    #[test]
    fn passage_just_wider_than_the_robot_stays_open() {
        // A wall across the way with a 0.8 m gap (2δ + 0.4) straight ahead, seen from 0.6 m.
        let mut world = open_room();
        world.push(Seg(Vec2::new(0.6, -6.0), Vec2::new(0.6, -0.4)));
        world.push(Seg(Vec2::new(0.6, 0.4), Vec2::new(0.6, 6.0)));
        let at = prepared(&world, Pose::new(0.0, 0.0, 0.0));
        let beyond = at.grid.cell_at(Vec2::new(1.5, 0.0)).unwrap();
        assert!(at.masks.is_reachable(beyond), "the passage is closed in C-space");
        // And from 1.4 m, where it looks like a squeeze, the planner drives up to it.
        let mut p = Planner::new();
        let far = Pose::new(-0.8, 0.0, 0.0);
        let c = plan(decide(&mut p, &world, far, Vec2::new(5.0, 0.0)).0);
        assert!(matches!(c.case, PlanCase::LineOfSight | PlanCase::Squeeze), "{c:?}");
        assert!(c.target.x > -0.3 && c.target.y.abs() < 0.15, "{c:?}");
    }

    #[test]
    fn a_look_turns_by_half_the_transducer_spacing() {
        let scan: Scan = Scan::new(&Config::default());
        assert!((look_turn_rad(&scan) - PI / 16.0).abs() < 1e-7);
    }
}
