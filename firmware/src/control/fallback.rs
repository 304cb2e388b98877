//! Nothing lost (issue 9 item 4, issue 10 item 5): an improved attempt that cannot go on by
//! its route falls back to the stored path of the best attempt, which reached the goal.
//!
//! Where it sits in DESIGN.md's flow: in `firmware::control`, beside the learning of
//! `guide.rs`. An improved attempt drives a route of regional goals (learned through the
//! occupancy memory, or the best attempt's route, §2.3); a leg of it found out of reach is
//! dropped for the route field to the goal. When the planner then finds no way on to the goal
//! at all (its `unreachable`), the attempt does not give up: the best attempt drove from start
//! to goal, so its own stored path (Eq. 4) is laid out again as regional goals from the point
//! of it nearest the robot, about [`SPACING_M`] apart, and driven leg by leg as corridors
//! (§2.3 case 4), each from where the robot stands to a point it has stood on before (a leg
//! refused on the grid with δ + margin is tried on the grid with δ alone, `plan.rs`). The
//! planner's counts start again for it, and what the route field had closed is opened again:
//! the stored path proves a way. An attempt falls back once; if the stored path fails too,
//! the attempt ends as the planner says.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; every loop is bounded by the stored path's points.

use super::{ControlLoop, Mode};
use crate::geometry::{Vec2, distance};
use crate::improve::{MAX_WAYPOINTS, Waypoint};

/// Distance along the stored path between two regional goals laid on it, metres (a path
/// longer than the route holds at this spacing spreads them evenly over its capacity).
pub const SPACING_M: f32 = 1.0;

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// From `q_s`, an attempt that cannot go on by its route follows the best attempt's
    /// stored path instead (see the module docs); true if it does. False in the paper's mode,
    /// before any attempt has reached, and once this attempt has fallen back.
    pub(super) fn fall_back_to_stored(&mut self, q_s: Vec2) -> bool {
        if !self.guided() || self.guidance.fell_back {
            return false;
        }
        let Some(best) = self.memory.best_attempt() else { return false };
        let Some(path) = self.memory.attempt(best) else { return false };
        // The point of the path nearest the robot (the later of equals: further on).
        let mut from = None::<(usize, f32)>;
        for (i, p) in path.iter().enumerate() {
            let d = distance(p.position, q_s);
            if from.is_none_or(|(_, best_d)| d <= best_d) {
                from = Some((i, d));
            }
        }
        let Some((j, _)) = from else { return false };
        let rest = path.get(j..).unwrap_or(&[]);
        let step = |w: &[crate::memory::PathPoint]| match w {
            [a, b] => (distance(a.position, b.position), b.position),
            _ => (0.0, q_s),
        };
        let rest_m: f32 = rest.windows(2).map(|w| step(w).0).sum();
        let spacing = SPACING_M.max(rest_m / (MAX_WAYPOINTS - 1) as f32);
        self.route.clear();
        self.route.start = q_s;
        let (mut run, mut along) = (0.0, 0.0);
        for w in rest.windows(2) {
            let (d, p) = step(w);
            run += d;
            along += d;
            // No short last leg: the goal itself ends it.
            if run >= spacing && rest_m - along >= 0.5 * spacing {
                if self.route.waypoints.len() + 1 >= MAX_WAYPOINTS {
                    break;
                }
                let _ = self.route.waypoints.push(Waypoint { position: p, corridor: true });
                run = 0.0;
            }
        }
        let _ = self.route.waypoints.push(Waypoint { position: self.goal, corridor: true });
        log::info!(
            "falling back to the best attempt's stored path ({:.2} m): {} regional goals from ({:.2}, {:.2})",
            self.memory.path_length_m(best),
            self.route.waypoints.len(),
            q_s.x,
            q_s.y
        );
        self.route_index = 0;
        self.planner.reset();
        self.guidance.begin_fallback();
        self.mode = Mode::Plan;
        true
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::SPACING_M;
    use crate::config::Config;
    use crate::control::Status;
    use crate::geometry::{Vec2, distance};
    use crate::testkit::{PAPER_START, hardware, in_paper_world, run};

    #[test]
    fn an_attempt_that_cannot_go_on_drives_the_best_stored_path() {
        let (mut lp, world) = in_paper_world(Config::default());
        assert!(!lp.fall_back_to_stored(PAPER_START.position), "nothing has reached yet");
        let first = run(&mut lp, &world, 0, 6000);
        assert_eq!(first.status, Status::Reached);
        let stored: Vec<Vec2> =
            lp.memory().attempt(0).unwrap_or(&[]).iter().map(|p| p.position).collect();
        let t0 = 1_000_000_000;
        lp.begin_attempt(t0).unwrap();
        {
            let mut w = world.borrow_mut();
            w.pose = PAPER_START;
            w.wheels = (0.0, 0.0);
        }
        // Drive the improved attempt a little way, then fall back as a planner that finds no
        // way on would make it.
        let period = lp.config().period_us();
        let mut hw = hardware(&world);
        let mut t = t0;
        while distance(world.borrow().pose.position, PAPER_START.position) < 1.5 {
            assert_eq!(lp.step(t, &mut hw).unwrap().status, Status::Running);
            world.borrow_mut().advance(lp.config().period_s());
            t += period;
        }
        let here = world.borrow().pose.position;
        assert!(lp.fall_back_to_stored(here));
        assert!(!lp.fall_back_to_stored(here), "an attempt falls back once");
        // Regional goals on points the best attempt stood on, about the spacing apart (the
        // last leg up to half as long again); the goal last.
        let goals: Vec<Vec2> = lp.route().waypoints.iter().map(|w| w.position).collect();
        let (last, on_path) = goals.split_last().unwrap();
        assert_eq!(*last, lp.goal());
        assert!(on_path.len() >= 5, "{goals:?}");
        assert!(on_path.iter().all(|p| stored.contains(p)), "{goals:?}");
        assert!(
            goals.windows(2).all(|w| distance(w[0], w[1]) <= 1.5 * SPACING_M + 0.25),
            "{goals:?}"
        );
        let second = run(&mut lp, &world, t, 6000);
        assert_eq!(second.status, Status::Reached, "cases {:?}", second.cases);
        assert_eq!(second.collisions, 0);
        let driven = second.path_m + distance(here, PAPER_START.position);
        assert!(driven <= 1.1 * first.path_m, "{driven} m vs the stored {} m", first.path_m);
    }
}
