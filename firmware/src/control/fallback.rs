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
//! An attempt that drives the best attempt's route again (nothing learned was expected
//! shorter) and has had to leave it — a leg blocked, a regional goal out of reach — explores by
//! the route field as any attempt does, which may find a way shorter still; but it falls back
//! to the stored path as soon as its length so far, the way onto the stored path and the
//! stored path's rest come to the best attempt's length ([`ControlLoop::replay_over_budget`]):
//! later, the attempt could only end longer than the best.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; every loop is bounded by the stored path's points (laying
//! its regional goals looks back over the points since the last one: at most its points squared).

use super::{ControlLoop, Mode};
use crate::geometry::{Vec2, distance, point_segment_distance, steps_along};
use crate::improve::{MAX_WAYPOINTS, Waypoint};
use crate::memory::{PathMemory, PathPoint};

/// Distance along the stored path between two regional goals laid on it, metres (a path
/// longer than the route holds at this spacing spreads them evenly over its capacity).
pub const SPACING_M: f32 = 1.0;

/// How far the stored path may stray from a leg's chord between two regional goals laid on it,
/// as a fraction of the corridor's half width (`corridor_half_width_m`).
pub const BEND_FRACTION: f32 = 0.5;

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// From `q_s`, an attempt that cannot go on by its route follows the best attempt's
    /// stored path instead (see the module docs); true if it does. False in the paper's mode,
    /// before any attempt has reached, and once this attempt has fallen back.
    pub(super) fn fall_back_to_stored(&mut self, q_s: Vec2) -> bool {
        if !self.guided() || self.guidance.fell_back {
            return false;
        }
        let Some((best, rest)) = Self::stored_from(&self.memory, q_s) else { return false };
        let rest_m = length_m(rest);
        let spacing = SPACING_M.max(rest_m / (MAX_WAYPOINTS - 1) as f32);
        // A leg is a corridor round its chord: where the path bends, its regional goal comes
        // sooner, so that the path the robot drove stays well inside the corridor.
        let bend_m = BEND_FRACTION * self.cfg.corridor_half_width_m;
        // What the route being left found blocked is judged before it is replaced.
        if !self.guidance.world_changed && self.guide_world_changed() {
            log::info!("a leg of the route is blocked where it was seen free: the world changed");
            self.guidance.world_changed = true;
        }
        self.route.clear();
        self.route.start = q_s;
        let (mut anchor, mut from) = (q_s, 0);
        let (mut run, mut along) = (0.0, 0.0);
        for (i, w) in rest.windows(2).enumerate() {
            let [a, b] = w else { continue };
            let d = distance(a.position, b.position);
            // The points between the last regional goal and `b`, off the chord to `b` — while
            // the route has room left to lay the rest at the spacing after one more goal.
            let left = steps_along(rest_m - along, spacing, MAX_WAYPOINTS);
            let room = self.route.waypoints.len() + 2 + left < MAX_WAYPOINTS;
            let between = rest.get(from + 1..=i).unwrap_or(&[]);
            let bends = room
                && between
                    .iter()
                    .any(|q| point_segment_distance(q.position, anchor, b.position) > bend_m);
            let (goal, next) = if bends { (a, i) } else { (b, i + 1) };
            if !bends {
                run += d;
            }
            along += d;
            // No short last leg: the goal itself ends it.
            if (bends || run >= spacing) && rest_m - along >= 0.5 * spacing {
                if self.route.waypoints.len() + 1 >= MAX_WAYPOINTS {
                    break;
                }
                let _ =
                    self.route.waypoints.push(Waypoint { position: goal.position, corridor: true });
                (anchor, from) = (goal.position, next);
                run = if bends { d } else { 0.0 };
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

    /// The best attempt that reached and its stored path from the point nearest `q_s` (the
    /// later of equals: further on).
    fn stored_from(memory: &PathMemory, q_s: Vec2) -> Option<(usize, &[PathPoint])> {
        let best = memory.best_attempt()?;
        let path = memory.attempt(best)?;
        let mut from = None::<(usize, f32)>;
        for (i, p) in path.iter().enumerate() {
            let d = distance(p.position, q_s);
            if from.is_none_or(|(_, best_d)| d <= best_d) {
                from = Some((i, d));
            }
        }
        Some((best, path.get(from?.0..)?))
    }

    /// Whether an attempt that drives the best attempt's route again, and has had to leave
    /// it, is to fall back to the stored path from `q_s` now: its length so far, the way from
    /// `q_s` onto the stored path and the stored path's rest come to the best attempt's
    /// length (see the module docs). False for any other attempt, once it has fallen back,
    /// and where the world changed on its route.
    pub(super) fn replay_over_budget(&self, q_s: Vec2) -> bool {
        let g = &self.guidance;
        if !self.guided() || !g.replaying || g.fell_back || !g.left_route() {
            return false;
        }
        let Some((best, rest)) = Self::stored_from(&self.memory, q_s) else { return false };
        let Some(onto) = rest.first() else { return false };
        let so_far =
            self.memory.attempts().checked_sub(1).map_or(0.0, |i| self.memory.path_length_m(i));
        let projected = so_far + distance(q_s, onto.position) + length_m(rest);
        // Where the world changed on the route, the stored path may be blocked as well.
        let over = projected >= self.memory.path_length_m(best) && !self.guide_world_changed();
        if over {
            log::info!(
                "off the best attempt's route with {so_far:.2} m driven: by its stored path {projected:.2} m, its length {:.2} m",
                self.memory.path_length_m(best)
            );
        }
        over
    }
}

/// Length of a stored path, metres.
fn length_m(path: &[PathPoint]) -> f32 {
    path.windows(2)
        .map(|w| match w {
            [a, b] => distance(a.position, b.position),
            _ => 0.0,
        })
        .sum()
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec::Vec;

    use super::{BEND_FRACTION, SPACING_M};
    use crate::config::Config;
    use crate::control::Status;
    use crate::geometry::{Vec2, distance, point_segment_distance};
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
        // Each leg's chord keeps the stored path it stands for within the bend allowed.
        let bend_m = BEND_FRACTION * lp.config().corridor_half_width_m + 1e-4;
        let mut at = stored.iter().position(|p| *p == on_path[0]).unwrap();
        for w in on_path.windows(2) {
            let to = at + stored[at..].iter().position(|p| *p == w[1]).unwrap();
            let off = stored[at..=to]
                .iter()
                .map(|&p| point_segment_distance(p, w[0], w[1]))
                .fold(0.0f32, f32::max);
            assert!(off <= bend_m, "{off} m off the leg {:?}", w);
            at = to;
        }
        let second = run(&mut lp, &world, t, 6000);
        assert_eq!(second.status, Status::Reached, "cases {:?}", second.cases);
        assert_eq!(second.collisions, 0);
        let driven = second.path_m + distance(here, PAPER_START.position);
        assert!(driven <= 1.1 * first.path_m, "{driven} m vs the stored {} m", first.path_m);
    }

    #[test]
    fn a_replay_that_left_its_route_falls_back_before_it_would_end_longer() {
        let (mut lp, world) = in_paper_world(Config::default());
        let first = run(&mut lp, &world, 0, 6000);
        assert_eq!(first.status, Status::Reached);
        lp.begin_attempt(1_000_000_000).unwrap();
        let start = PAPER_START.position;
        // Off the stored path by 2 m, nothing driven yet: by the stored path from here the
        // attempt would come to more than the best attempt's length.
        let off = start + Vec2::new(0.0, 2.0);
        assert!(!lp.replay_over_budget(off), "not replaying: an attempt of its own");
        lp.guidance.replaying = true;
        lp.guidance.kept_route = true;
        assert!(!lp.replay_over_budget(off), "still on its route");
        lp.drop_learned_route(off);
        assert!(lp.replay_over_budget(off));
        // From the start the stored path is the best attempt itself: no longer, and taken
        // (exploring could only come out longer or as long).
        assert!(lp.replay_over_budget(start));
        assert!(lp.fall_back_to_stored(off));
        assert!(!lp.replay_over_budget(off), "once fallen back, it stays so");
    }
}
