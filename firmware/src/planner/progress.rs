//! Progress, oscillation and giving up: the visited set, the dead ends, the cost of a
//! candidate q_p and the verdicts that end an attempt as unreachable.
//!
//! Where it sits in DESIGN.md's flow: part of `firmware::planner` (Steps 2–4), around the
//! choice of q_p: [`Planner::account`] counts each plan before the choice,
//! [`Planner::cost`] weighs each candidate during it and [`Planner::conclude`] gives the
//! verdict after it. The paper has none of this; a potential-field planner without it
//! oscillates.
//!
//! # How progress is watched
//!
//! The robot's coarse cells (`visit_cell_m`) are counted in a small [`Visited`] set
//! ([`MAX_VISITED`], least recently visited forgotten first) as it drives — a pass counts
//! once, each return again; a candidate q_p pays `visit_penalty_m` per visit. Every Step 4
//! plan also records its q_s as a *dead end* ([`MAX_DEAD_ENDS`]): targets within
//! `dead_end_radius_m` of one pay twice the visit penalty — the world memory that lets the
//! robot leave a U-shaped trap whose base it can no longer see from the mouth. Stuck means
//! `no_progress_plans` plans without getting `progress_m` nearer the goal than ever before
//! while starting where it has been before; then the penalties weigh [`STUCK_PENALTY_GAIN`]
//! times as much (explore rather than return) and the wall side is switched (at most every
//! `no_progress_plans` plans).
//!
//! # The give-up verdicts
//!
//! The goal is declared unreachable after `give_up_plans` plans without progress, after
//! `no_progress_plans` plans in a row toward places already driven through without progress
//! (every exit explored), after `max_plans` plans in all, or when no reachable exit exists
//! ([`MAX_ENCLOSED_PLANS`] plans in a row, turning a little between them for a different
//! sonar view). So an attempt always ends.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; loops are bounded by [`MAX_VISITED`],
//! [`MAX_DEAD_ENDS`] and [`MAX_RAY_STEPS`].
#![allow(clippy::doc_markdown)]

use super::wall::Side;
use super::{Choice, Decision, MAX_RAY_STEPS, Planner};
use crate::config::Config;
use crate::geometry::{Vec2, distance, steps_along, within};

/// Entries of the visited set of coarse cells.
pub const MAX_VISITED: usize = 48;

/// Dead ends remembered (places where Step 4 found a wall across the way).
pub const MAX_DEAD_ENDS: usize = 24;

/// Plans in a row that find no reachable exit before the goal is unreachable.
pub const MAX_ENCLOSED_PLANS: u32 = 3;

/// How much more the visit and dead-end penalties weigh once the planner is stuck.
const STUCK_PENALTY_GAIN: f32 = 3.0;

/// A small set of coarse world cells with visit counts, to penalise explored places.
///
/// A visit is counted when the robot enters a coarse cell (driving through counts once;
/// coming back later counts again). When full, the least recently visited entry makes way.
#[derive(Clone, Debug, Default)]
pub struct Visited {
    cells: heapless::Vec<VisitEntry, MAX_VISITED>,
    last: Option<(i16, i16)>,
    clock: u16,
}

/// One coarse cell of [`Visited`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct VisitEntry {
    key: (i16, i16),
    count: u8,
    stamp: u16,
}

impl Visited {
    /// An empty set.
    pub const fn new() -> Self {
        Self { cells: heapless::Vec::new(), last: None, clock: 0 }
    }

    fn key(p: Vec2, size_m: f32) -> (i16, i16) {
        let q = |x: f32| {
            let v = crate::geometry::floor(x / size_m);
            if v.is_finite() { within(v, i16::MIN as f32, i16::MAX as f32) as i16 } else { 0 }
        };
        (q(p.x), q(p.y))
    }

    /// The robot is at `p`: counts a visit if that is a different coarse cell than the last.
    pub fn visit(&mut self, p: Vec2, size_m: f32) {
        let key = Self::key(p, size_m);
        if self.last != Some(key) {
            self.last = Some(key);
            self.record(p, size_m);
        }
    }

    /// Counts a visit of the coarse cell holding `p` (always).
    pub fn record(&mut self, p: Vec2, size_m: f32) {
        let key = Self::key(p, size_m);
        self.clock = self.clock.wrapping_add(1);
        let stamp = self.clock;
        if let Some(e) = self.cells.iter_mut().find(|e| e.key == key) {
            e.count = e.count.saturating_add(1);
            e.stamp = stamp;
            return;
        }
        let entry = VisitEntry { key, count: 1, stamp };
        if self.cells.is_full() {
            // The least recently visited entry makes way (overwritten in place).
            let age = |e: &VisitEntry| stamp.wrapping_sub(e.stamp);
            let oldest = self.cells.iter().enumerate().max_by_key(|(_, e)| age(e)).map(|(i, _)| i);
            if let Some(slot) = oldest.and_then(|i| self.cells.get_mut(i)) {
                *slot = entry;
            }
            return;
        }
        let _ = self.cells.push(entry);
    }

    /// Visits of the coarse cell holding `p`.
    pub fn visits(&self, p: Vec2, size_m: f32) -> u8 {
        let key = Self::key(p, size_m);
        self.cells.iter().find(|e| e.key == key).map_or(0, |e| e.count)
    }

    /// Whether the segment `from`–`to`, past the coarse cells around `from`, crosses a
    /// visited coarse cell: the robot has already been that way.
    pub fn crossed(&self, from: Vec2, to: Vec2, size_m: f32) -> bool {
        let len = distance(from, to);
        let step = 0.5 * size_m;
        let steps = steps_along(len, step, MAX_RAY_STEPS);
        let home = Self::key(from, size_m);
        let near_home = |k: (i16, i16)| {
            (i32::from(k.0) - i32::from(home.0)).abs() <= 1
                && (i32::from(k.1) - i32::from(home.1)).abs() <= 1
        };
        (1..=steps).any(|i| {
            let p = from + (to - from) * ((i as f32 * step).min(len) / len.max(1e-6));
            !near_home(Self::key(p, size_m)) && self.visits(p, size_m) > 0
        })
    }

    /// Whether `a` and `b` lie in the same coarse cell.
    pub fn same_cell(a: Vec2, b: Vec2, size_m: f32) -> bool {
        Self::key(a, size_m) == Self::key(b, size_m)
    }
}

impl Planner {
    /// Starts the progress watch afresh (a new regional goal).
    pub fn reset_progress(&mut self) {
        self.best_m = f32::INFINITY;
        self.since_progress = 0;
        self.exhausted = 0;
        self.wall_side = None;
    }

    /// Plans made in this attempt.
    pub fn plans(&self) -> u32 {
        self.plans
    }

    /// Whether the planner has gone `no_progress_plans` plans without progress.
    pub fn is_stuck(&self, cfg: &Config) -> bool {
        self.since_progress >= cfg.no_progress_plans
    }

    /// The robot is at `p` (the control loop calls this as it records the path).
    pub fn visit(&mut self, p: Vec2, cfg: &Config) {
        self.visited.visit(p, cfg.visit_cell_m);
    }

    /// Counts a visit at `p` (e.g. a target that could not be driven to).
    pub fn penalise(&mut self, p: Vec2, cfg: &Config) {
        self.visited.record(p, cfg.visit_cell_m);
    }

    /// Tells the next plan that its q_s lies where the robot has been before on an earlier
    /// pass (the control loop checks its stored path; coarse cells alone miss a return
    /// half a cell over).
    pub fn note_return(&mut self) {
        self.returned = true;
    }

    /// Remembers `p` as a dead end: Step 4 found a wall across the way there (or the
    /// too-close stop fired there).
    pub fn note_dead_end(&mut self, p: Vec2) {
        if self.dead_ends.is_full() {
            let _ = self.dead_ends.pop_front();
        }
        let _ = self.dead_ends.push_back(p);
    }

    /// Whether `p` lies within `dead_end_radius_m` of a remembered dead end that `q_s` is not
    /// at itself (the robot standing at a dead end may still leave along it).
    pub(super) fn near_dead_end(&self, p: Vec2, q_s: Vec2, cfg: &Config) -> bool {
        let r = cfg.dead_end_radius_m;
        self.dead_ends.iter().any(|&d| distance(d, p) < r && distance(d, q_s) >= r)
    }

    /// Cost of a candidate q_p at `p` aiming at `toward`: the distance plus the visit and
    /// dead-end penalties. Once stuck the penalties weigh [`STUCK_PENALTY_GAIN`] times more:
    /// explore.
    pub(super) fn cost(&self, p: Vec2, toward: Vec2, q_s: Vec2, cfg: &Config) -> f32 {
        let gain = if self.stuck_now { STUCK_PENALTY_GAIN } else { 1.0 };
        distance(p, toward)
            + gain
                * (cfg.visit_penalty_m * f32::from(self.visited.visits(p, cfg.visit_cell_m))
                    + if self.near_dead_end(p, q_s, cfg) { 2.0 * cfg.visit_penalty_m } else { 0.0 })
    }

    /// Counts a plan from `q_s` and watches progress toward an aim `d_aim` away:
    /// `Ok(stuck)`, or the verdict [`Decision::Unreachable`] when a bound is hit. Stuck is
    /// `no_progress_plans` plans without progress *and* starting where plans started before.
    pub(super) fn account(
        &mut self,
        cfg: &Config,
        d_aim: f32,
        q_s: Vec2,
    ) -> Result<bool, Decision> {
        // Driving through counts one visit; a second means the robot came back (or the
        // caller knows it from the stored path, `note_return`).
        let revisiting = self.returned || self.visited.visits(q_s, cfg.visit_cell_m) >= 2;
        self.returned = false;
        self.plans = self.plans.saturating_add(1);
        if self.plans > cfg.max_plans {
            log::warn!("planner: {} plans without reaching the goal: unreachable", cfg.max_plans);
            return Err(Decision::Unreachable);
        }
        if d_aim < self.best_m - cfg.progress_m {
            self.best_m = d_aim;
            self.since_progress = 0;
        } else {
            self.since_progress = self.since_progress.saturating_add(1);
        }
        if self.since_progress >= cfg.give_up_plans {
            log::warn!(
                "planner: {} plans without getting nearer than {} mm: unreachable",
                self.since_progress,
                crate::geometry::millimetres(self.best_m)
            );
            return Err(Decision::Unreachable);
        }
        let stuck = self.is_stuck(cfg) && revisiting;
        self.stuck_now = stuck;
        if stuck && self.since_flip >= cfg.no_progress_plans {
            self.since_flip = 0;
            self.wall_side = self.wall_side.map(Side::flip);
            log::warn!(
                "planner: no progress for {} plans; wall side now {:?}",
                self.since_progress,
                self.wall_side
            );
        } else {
            self.since_flip = self.since_flip.saturating_add(1);
        }
        Ok(stuck)
    }

    /// The verdicts after the choice of Steps 2–4 (`choice`, `None` for no reachable exit)
    /// from `q_s`: unreachable once every exit is explored or none was found in
    /// [`MAX_ENCLOSED_PLANS`] views, else the plan, or a turn in place by `look_turn_rad` for
    /// another view. Called after `q_s` is counted as visited.
    /// One more view without a way on: turn by `look_turn_rad` to look again, or, after
    /// [`MAX_ENCLOSED_PLANS`] in a row, the goal is unreachable.
    pub fn no_exit(&mut self, transducers: usize) -> Decision {
        self.enclosed = self.enclosed.saturating_add(1);
        if self.enclosed >= MAX_ENCLOSED_PLANS {
            log::warn!("planner: no way on from {} views: unreachable", self.enclosed);
            Decision::Unreachable
        } else {
            // Half the transducer spacing: the next view's beams fall between these.
            Decision::Rotate(core::f32::consts::PI / transducers.max(1) as f32)
        }
    }

    pub(super) fn conclude(
        &mut self,
        choice: Option<Choice>,
        q_s: Vec2,
        cfg: &Config,
        look_turn_rad: f32,
    ) -> Decision {
        // Every exit explored: plan after plan without progress toward places already
        // driven through.
        let known = choice.is_some_and(|c| {
            self.visited.visits(c.target, cfg.visit_cell_m) > 0
                && !Visited::same_cell(c.target, q_s, cfg.visit_cell_m)
        });
        if known && self.since_progress > 0 {
            self.exhausted = self.exhausted.saturating_add(1);
        } else {
            self.exhausted = 0;
        }
        if self.exhausted >= cfg.no_progress_plans {
            log::warn!(
                "planner: {} plans in a row back to explored places without progress: unreachable",
                self.exhausted
            );
            return Decision::Unreachable;
        }
        match choice {
            Some(c) => {
                self.enclosed = 0;
                self.end_wall_following(c.case);
                Decision::Plan(c)
            }
            None => {
                self.enclosed = self.enclosed.saturating_add(1);
                if self.enclosed >= MAX_ENCLOSED_PLANS {
                    log::warn!(
                        "planner: no reachable exit in {} views: unreachable",
                        self.enclosed
                    );
                    Decision::Unreachable
                } else {
                    // Half the transducer spacing: the next view's beams fall between these.
                    Decision::Rotate(look_turn_rad)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::planner::PlanCase;
    use crate::testkit::{Prepared, boxed, decide, open_room, plan, post_ahead, prepared};

    #[test]
    fn unreachable_is_reached_in_bounded_plans_when_boxed_in() {
        // The robot in a closed 2 m box, the goal outside.
        let world = boxed(Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0));
        let goal = Vec2::new(5.0, 0.0);
        let cfg = Config::default();
        let mut p = Planner::new();
        let mut heading = 0.0;
        let mut plans = 0;
        let end = loop {
            plans += 1;
            assert!(plans <= 60, "no verdict in 60 plans");
            let pose = Pose::new(0.0, 0.0, heading);
            let (d, _) = decide(&mut p, &world, pose, goal);
            match d {
                Decision::Rotate(a) => heading += a,
                Decision::Plan(c) => assert!(distance(c.target, Vec2::zeros()) < 1.0),
                other => break other,
            }
        };
        assert_eq!(end, Decision::Unreachable);
        assert!(plans <= cfg.give_up_plans as usize + 1);
    }

    #[test]
    fn no_progress_ends_unreachable_within_give_up_plans() {
        // An enclosed goal: the robot keeps seeing the box and never gets nearer.
        let mut world = open_room();
        world.extend(boxed(Vec2::new(2.0, -1.0), Vec2::new(4.0, 1.0)));
        let goal = Vec2::new(3.0, 0.0);
        let cfg = Config::default();
        let mut p = Planner::new();
        let mut verdict = None;
        for i in 0..cfg.give_up_plans + 2 {
            let (d, _) = decide(&mut p, &world, Pose::new(0.5, 0.0, 0.0), goal);
            if d == Decision::Unreachable {
                verdict = Some(i);
                break;
            }
        }
        assert_eq!(verdict, Some(cfg.give_up_plans));
    }

    /// Behind the post, 8 m ahead: the grid and a fresh planner's first choice, a detour.
    const BEHIND_POST: Vec2 = Vec2::new(8.0, 0.0);

    fn first_detour() -> (Prepared, Planner, Choice) {
        let at = prepared(&post_ahead(), Pose::new(0.0, 0.0, 0.0));
        let mut p = Planner::new();
        let first = plan(at.decide(&mut p, Vec2::zeros(), BEHIND_POST));
        assert_eq!(first.case, PlanCase::Detour);
        (at, p, first)
    }

    #[test]
    fn visited_penalty_moves_detours_elsewhere() {
        let (at, mut p, first) = first_detour();
        for _ in 0..3 {
            p.penalise(first.target, &at.cfg);
        }
        let second = plan(at.decide(&mut p, Vec2::zeros(), BEHIND_POST));
        assert!(distance(first.target, second.target) > at.cfg.visit_cell_m * 0.5);
    }

    #[test]
    fn dead_ends_steer_detours_away() {
        let (at, _, first) = first_detour();
        // Something walled the way there before: the next detour goes elsewhere.
        let mut q = Planner::new();
        q.note_dead_end(first.target);
        let second = plan(at.decide(&mut q, Vec2::zeros(), BEHIND_POST));
        assert!(distance(second.target, first.target) > at.cfg.dead_end_radius_m, "{second:?}");
        assert_eq!(q.dead_ends.len(), 1);
    }

    #[test]
    fn visited_set_is_bounded() {
        let mut v = Visited::new();
        for i in 0..(MAX_VISITED as i32 + 10) {
            v.record(Vec2::new(i as f32, 0.0), 1.0);
        }
        assert_eq!(v.cells.len(), MAX_VISITED);
        // The oldest went first; the newest is kept.
        assert_eq!(v.visits(Vec2::new(0.5, 0.5), 1.0), 0);
        assert_eq!(v.visits(Vec2::new(MAX_VISITED as f32 + 9.5, 0.5), 1.0), 1);
        // Driving through a cell counts once; coming back counts again.
        let mut w = Visited::new();
        for x in [0.1, 0.2, 0.3, 1.5, 0.4] {
            w.visit(Vec2::new(x, 0.0), 1.0);
        }
        assert_eq!(w.visits(Vec2::new(0.0, 0.0), 1.0), 2);
    }
}
