//! Guidance in the loop: the occupancy memory fed by every reading, the route field toward the
//! aim, and the learning of an improved attempt through the memory (§2.3).
//!
//! Where it sits in DESIGN.md's flow: in `firmware::control`, around the plan set-up. With
//! `mode = Guided` (the default):
//!
//! - **Sensing**: the memory ([`crate::occupancy`]) is placed over start and goal at the
//!   first step, scrolls with the robot when a world is larger than it, holds the body's disk
//!   free wherever the robot stands, and takes every reading as it arrives.
//! - **Before each plan**: the route field ([`crate::route`]) is computed toward the aim over
//!   the memory as it is, within the cycle's budget (`budget.rs` spends it), unless the field
//!   of the last plan still describes it. The planner then places q_p by it
//!   (`planner/guided.rs`); a gap the robot cannot pass is closed and the field computed again.
//! - **Improved attempts**: the first plan of an attempt after one that reached computes the
//!   route from the start to the goal through cells seen free, string-pulls it with δ of
//!   clearance ([`crate::route::pull_string`]) and, if it is shorter than the best stored path,
//!   drives it leg by leg as extension corridors (§2.3 case 4); otherwise it improves the best
//!   stored path as the paper does ([`crate::improve`]). A learned leg found blocked (the
//!   world changed) is dropped: the robot plans by the route field to the goal from there.
//!   Where its planner then finds no way on to the goal, it does not give up but drives the
//!   best attempt's stored path again (`fallback.rs`).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; a wave runs within the work it is given, and every other
//! loop is bounded by the memory's size or the route's capacity.

use super::{ControlLoop, Mode};
use crate::config::PlannerMode;
use crate::geometry::{Pose, Vec2, distance};
use crate::improve::{self, MAX_WAYPOINTS, Route, Waypoint};
use crate::occupancy::{Belief, MEMORY_SIDE, Occupancy};
use crate::route::{
    Ends, Passage, RouteField, RouteStatus, known_free_tapered, pull_string, round_corners,
};

/// What the loop keeps for guidance (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct Guidance {
    /// What the sonars sensed, across plans and attempts.
    pub(super) occupancy: Occupancy,
    /// The route field of the current or last plan.
    pub(super) route: RouteField,
    /// Whether the memory has been placed for this run.
    pub(super) anchored: bool,
    /// Whether the field's wave was begun for the plan about to be set up (used even if the
    /// memory changed while it ran).
    for_plan: bool,
    /// Whether this attempt's route through cells seen free is still to be computed (at its
    /// first plan).
    learn_pending: bool,
    /// Whether this attempt's regional goals are a route of the loop's own (learned through
    /// the memory, or the best attempt's): each leg then starts where the robot stands.
    pub(super) learned: bool,
    /// Whether this attempt has fallen back to the best attempt's stored path
    /// (`fallback.rs`): it does so once.
    pub(super) fell_back: bool,
    /// Whether this attempt drives the best attempt's route again (nothing learned through
    /// the memory was expected shorter): once it has had to leave that route, it falls back
    /// to the best attempt's stored path before it would end longer (`fallback.rs`).
    pub(super) replaying: bool,
    /// Whether this attempt has kept to its route so far: its regional goals reached in
    /// turn, none dropped (a leg planned by the route field instead of its corridor still
    /// keeps to them).
    pub(super) kept_route: bool,
    /// Whether this attempt found a leg of its route blocked where the memory had seen it
    /// free: the world changed.
    pub(super) world_changed: bool,
    /// Whether the current leg's narrow corridor was found cut: it is tried in a wider one.
    pub(super) widened: bool,
    /// The route's legs whose every cell the memory had seen free when it was set, one bit
    /// each (the first 64): only on those can the world be found changed.
    seen_free_legs: u64,
    /// Those of them found blocked in this attempt: the world changed if the memory comes
    /// to hold an obstacle on one (echoes from a few poses make it one).
    blocked_legs: u64,
    /// The best attempt so far: its length and the route that drives it again.
    best: Option<Best>,
    /// Driven length over route length of the last attempt that kept to its route (≥ 1):
    /// what a learned route is expected to cost beyond its own length.
    overhead: f32,
    /// Where the last too-close stop fired: no tight approach into it again.
    pub(super) last_stop: Option<Vec2>,
    /// Whether the plan being set up routes through walls seen only from afar (nothing
    /// believed led on).
    pub(super) relaxed: bool,
    /// Where the last plans were made from, and how many in a row from there.
    pub(super) place_plans: (Vec2, u32),
}

/// The best attempt that reached so far (see the module docs).
#[derive(Clone, Debug)]
struct Best {
    /// Its stored path's length, metres.
    length_m: f32,
    /// Where its route starts.
    start: Vec2,
    /// The regional goals of the route that drives it again (every leg a corridor): the
    /// route it kept to, or the improvement of its stored path (§2.3).
    goals: heapless::Vec<Vec2, MAX_WAYPOINTS>,
    /// Whether the route was cut short (full): its last leg, to the goal, is then no
    /// corridor but planned by the route field.
    cut_short: bool,
}

impl Best {
    /// The route's length, metres.
    fn route_m(&self) -> f32 {
        let mut at = self.start;
        let mut sum = 0.0;
        for &p in &self.goals {
            sum += distance(at, p);
            at = p;
        }
        sum
    }

    /// Keeps `route` as the best attempt's route; `cut_short` if it was full.
    fn keep(&mut self, route: &Route, cut_short: bool) {
        self.start = route.start;
        self.cut_short = cut_short;
        self.goals.clear();
        for w in &route.waypoints {
            if self.goals.push(w.position).is_err() {
                break;
            }
        }
    }

    /// Writes the best attempt's route into `route`, every leg a corridor (but a last leg cut
    /// short).
    fn write(&self, route: &mut Route) {
        route.start = self.start;
        route.waypoints.clear();
        let n = self.goals.len();
        for (i, &position) in self.goals.iter().enumerate() {
            let corridor = !(self.cut_short && i + 1 == n);
            if route.waypoints.push(Waypoint { position, corridor }).is_err() {
                break;
            }
        }
    }
}

impl Guidance {
    /// What the next wave lets through.
    fn passage(&self) -> Passage {
        if self.relaxed { Passage::Optimistic } else { Passage::Believed }
    }

    /// Nothing sensed, nothing planned; a `const fn` for a loop in a `static`.
    pub(super) const fn new() -> Self {
        Self {
            occupancy: Occupancy::new(),
            route: RouteField::new(),
            anchored: false,
            for_plan: false,
            learn_pending: false,
            learned: false,
            fell_back: false,
            replaying: false,
            kept_route: false,
            world_changed: false,
            widened: false,
            seen_free_legs: 0,
            blocked_legs: 0,
            best: None,
            overhead: 1.0,
            last_stop: None,
            relaxed: false,
            place_plans: (Vec2::new(f32::NAN, f32::NAN), 0),
        }
    }

    /// Forgets the whole run (a reset): the memory is placed again at the next step, and no
    /// attempt is best.
    pub(super) fn reset(&mut self) {
        self.anchored = false;
        self.best = None;
        self.overhead = 1.0;
        self.restart();
    }

    /// Forgets the attempt's route state; the memory and the best attempt stay.
    pub(super) fn restart(&mut self) {
        self.route.clear();
        self.for_plan = false;
        self.learn_pending = false;
        self.learned = false;
        self.fell_back = false;
        self.replaying = false;
        self.kept_route = false;
        self.world_changed = false;
        self.widened = false;
        self.seen_free_legs = 0;
        self.blocked_legs = 0;
        self.last_stop = None;
        self.relaxed = false;
        self.place_plans = (Vec2::new(f32::NAN, f32::NAN), 0);
    }

    /// The attempt now drives a route of its own along the best attempt's stored path
    /// (`fallback.rs`): the route state starts again as at the attempt's start, but what it
    /// found (the world changed, where the last stop fired) stays, and it falls back no more.
    pub(super) fn begin_fallback(&mut self) {
        let (world_changed, last_stop) = (self.world_changed, self.last_stop);
        self.restart();
        self.world_changed = world_changed;
        self.last_stop = last_stop;
        self.fell_back = true;
        self.learned = true;
    }

    /// Whether this attempt has had to leave its route: a leg found blocked, or the route
    /// dropped.
    pub(super) fn left_route(&self) -> bool {
        self.blocked_legs != 0 || !self.kept_route
    }

    /// Length of the best attempt so far that reached, metres.
    pub(super) fn best_m(&self) -> Option<f32> {
        self.best.as_ref().map(|b| b.length_m)
    }
}

/// Cells a learned route may walk through the memory before it is cut short.
const MAX_LEARN_STEPS: usize = 4096;

/// How much shorter than the best attempt a learned route must be expected to come out
/// (its length times the overhead) to be driven instead of the best attempt's route.
const LEARN_MARGIN: f32 = 0.01;

/// Corners of a learned route turning more than this are rounded (20°): the follower drives
/// two gentle turns more smoothly than one sharp one.
const CORNER_TURN_RAD: f32 = 20.0 * core::f32::consts::PI / 180.0;

/// Largest overhead a driven route is expected to cost (a bad attempt does not rule
/// learning out for ever).
const MAX_OVERHEAD: f32 = 1.5;

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// Whether Step 3 is guided by the route field.
    pub(super) fn guided(&self) -> bool {
        self.cfg.mode == PlannerMode::Guided
    }

    /// Sensing's share: places the memory at the first step, scrolls it with the robot, and
    /// holds the body's disk free.
    pub(super) fn guide_sense(&mut self, pose: Pose) {
        if !self.guided() {
            return;
        }
        let g = &mut self.guidance;
        if !g.anchored {
            g.anchored = true;
            let inside = g.occupancy.anchor(self.cfg.memory_cell_m, pose.position, self.goal);
            if inside == Ok(false) {
                log::warn!("goal outside the occupancy memory: routes lead off its edge toward it");
            }
        }
        g.occupancy.follow(pose.position, self.goal);
        g.occupancy.note_body(pose.position, self.cfg.robot_radius_m);
    }

    /// Transducer `k`'s new reading goes into the memory.
    pub(super) fn guide_note(&mut self, k: usize) {
        if self.guided() {
            self.guidance.occupancy.note_reading(&self.scan, k);
        }
    }

    /// At the end of an attempt (before the next is opened): if it reached and is the best
    /// so far, it becomes the best attempt, with the route it kept to or, if it did not keep
    /// to one, the improvement of its stored path (§2.3; every leg a corridor); an attempt
    /// that kept to its route measures the overhead of driving one.
    pub(super) fn guide_attempt_ended(&mut self) {
        if !self.guided() {
            return;
        }
        if self.guide_world_changed() {
            log::info!(
                "a leg of the route was blocked where it had been seen free: the world changed"
            );
        }
        let Some(i) = self.memory.attempts().checked_sub(1) else { return };
        if !self.memory.reached(i) {
            return;
        }
        let driven = self.memory.path_length_m(i);
        let g = &mut self.guidance;
        let route_m = self.route.length_m();
        if g.kept_route && route_m > 0.0 {
            g.overhead = (driven / route_m).clamp(1.0, MAX_OVERHEAD);
        }
        if g.best.as_ref().is_some_and(|b| b.length_m <= driven) {
            return;
        }
        let empty = Best {
            length_m: driven,
            start: Vec2::zeros(),
            goals: heapless::Vec::new(),
            cut_short: false,
        };
        let best = g.best.get_or_insert(empty);
        best.length_m = driven;
        // A route kept to is kept as it was: its legs are corridors but a cut-short last one.
        let mut cut_short = self.route.waypoints.last().is_some_and(|w| !w.corridor);
        if !g.kept_route {
            // The route the attempt did not keep to is of no use; what it drove is, improved
            // as the paper does (§2.3: loops cut, corners cut where the sonar saw room; built
            // in the loop's own route, which the next attempt sets anew).
            let path = self.memory.attempt(i).unwrap_or(&[]);
            self.improve_report = improve::improve(path, self.goal, &self.cfg, &mut self.route);
            cut_short = self.improve_report.dropped > 0;
        }
        best.keep(&self.route, cut_short);
        log::info!(
            "the attempt is the best so far: {driven:.2} m, route of {} regional goals, {:.2} m",
            best.goals.len(),
            best.route_m()
        );
    }

    /// At the start of an improved attempt: it learns at its first plan if an attempt has
    /// reached.
    pub(super) fn guide_learn_from(&mut self) {
        if self.guided() {
            self.guidance.learn_pending = self.guidance.best.is_some();
        }
    }

    /// Whether this attempt found its route blocked where the memory had seen it free: a leg
    /// once seen free in every cell, found blocked, on which the memory now holds an obstacle.
    pub(super) fn guide_world_changed(&self) -> bool {
        let g = &self.guidance;
        let legs = g.blocked_legs & g.seen_free_legs;
        if g.world_changed || legs == 0 {
            return g.world_changed;
        }
        let mut at = self.route.start;
        for (k, w) in self.route.waypoints.iter().enumerate().take(64) {
            if legs & (1 << k) != 0 && obstacle_on_line(&g.occupancy, at, w.position) {
                return true;
            }
            at = w.position;
        }
        false
    }

    /// The wave the next plan from `pose` waits for, if any.
    pub(super) fn wave_needed(&self, pose: Pose) -> Option<WaveNeed> {
        if !self.guided() {
            return None;
        }
        let g = &self.guidance;
        if g.learn_pending {
            return Some(WaveNeed::Learn);
        }
        // A corridor leg is planned on its corridor (§2.3 case 4): no field needed.
        if self.corridor_leg(pose.position).is_some() {
            return None;
        }
        let aim = self.aim().position;
        let current = g.route.goal() == aim && g.route.passage() == g.passage();
        match g.route.status() {
            RouteStatus::Running if current => Some(WaveNeed::Continue),
            RouteStatus::Done
                if current
                    && (g.for_plan
                        || (g.route.is_current(&g.occupancy)
                            && g.route.centred_near(pose.position))) =>
            {
                None
            }
            _ => Some(WaveNeed::Begin(aim)),
        }
    }

    /// Begins the wave `need` asks for from `pose`; spends nothing.
    pub(super) fn begin_wave(&mut self, need: WaveNeed, pose: Pose) {
        let g = &mut self.guidance;
        match need {
            WaveNeed::Begin(aim) => {
                let passage = g.passage();
                g.route.begin(&g.occupancy, aim, pose.position, passage);
                g.for_plan = true;
            }
            WaveNeed::Learn if g.route.status() != RouteStatus::Running => {
                g.route.begin_path(&g.occupancy, self.goal, pose.position, Passage::KnownFree);
            }
            WaveNeed::Learn | WaveNeed::Continue => {}
        }
    }

    /// After a wave is done: a learning wave becomes the attempt's route.
    pub(super) fn wave_done(&mut self, pose: Pose) {
        if core::mem::take(&mut self.guidance.learn_pending) {
            self.learn_route(pose.position);
            self.guidance.route.clear();
        }
    }

    /// The plan set up has used the wave begun for it.
    pub(super) fn wave_used(&mut self) {
        self.guidance.for_plan = false;
    }

    /// §2.3 through the memory (see the module docs): the regional goals from `q_s` along the
    /// string-pulled route through cells seen free if it is expected to come out shorter than
    /// the best attempt, else the best attempt's route.
    fn learn_route(&mut self, q_s: Vec2) {
        let Some((best_m, best_route_m)) =
            self.guidance.best.as_ref().map(|b| (b.length_m, b.route_m()))
        else {
            return;
        };
        self.route.clear();
        self.route.start = q_s;
        let overhead = self.guidance.overhead;
        let learned = self.pull_learned_route(q_s);
        let g = &mut self.guidance;
        g.learned = true;
        g.kept_route = true;
        match learned.filter(|&(l, _)| l * overhead < best_m * (1.0 - LEARN_MARGIN)) {
            Some((length, legs)) => {
                log::info!(
                    "attempt learns a route through cells seen free: {legs} legs, {length:.2} m, expected {:.2} m (best so far {best_m:.2} m)",
                    length * overhead
                );
            }
            None => {
                if let Some(b) = g.best.as_ref() {
                    b.write(&mut self.route);
                    g.replaying = true;
                }
                log::info!(
                    "no route through cells seen free expected shorter ({:?} m, overhead {overhead:.3}): the best attempt's route again ({} regional goals, {best_route_m:.2} m; {best_m:.2} m driven)",
                    learned.map(|l| l.0),
                    self.route.waypoints.len()
                );
            }
        }
        self.note_seen_free_legs();
    }

    /// Notes which legs of the route the memory has seen free, every cell (see
    /// `seen_free_legs`).
    fn note_seen_free_legs(&mut self) {
        let mem = &self.guidance.occupancy;
        let (mut at, n) = (self.route.start, self.route.waypoints.len());
        let mut seen = 0u64;
        for (k, w) in self.route.waypoints.iter().enumerate().take(64) {
            let ends = Ends { from: k == 0, to: k + 1 == n };
            if known_free_tapered(mem, at, w.position, 0.0, ends) {
                seen |= 1 << k;
            }
            at = w.position;
        }
        self.guidance.seen_free_legs = seen;
    }

    /// Walks the finished wave back from `q_s` to the goal, string-pulling as it goes, into the
    /// attempt's route (corridor legs); `Some((length, legs))` if it reached the goal inside
    /// the memory within the route's capacity.
    fn pull_learned_route(&mut self, q_s: Vec2) -> Option<(f32, usize)> {
        let g = &self.guidance;
        if !g.route.goal_inside() {
            return None;
        }
        let mut kept: heapless::Vec<Vec2, MAX_WAYPOINTS> = heapless::Vec::new();
        // The clearance the local grid inflates by, so a leg is a corridor there too.
        let clearance = self.cfg.inflation_m();
        let cells = g.route.walk_from(&g.occupancy, q_s, MAX_LEARN_STEPS);
        pull_string(&g.occupancy, q_s, self.goal, cells, clearance, &mut kept)?;
        let length = round_corners(&g.occupancy, q_s, &mut kept, clearance, CORNER_TURN_RAD);
        self.route.waypoints.clear();
        for p in &kept {
            log::debug!("learned waypoint ({:.2}, {:.2})", p.x, p.y);
            self.route.waypoints.push(Waypoint { position: *p, corridor: true }).ok()?;
        }
        Some((length, kept.len()))
    }

    /// A regional goal found out of reach: the rest of the route is dropped and the robot
    /// plans by the route field to the goal from here. The world changed if the memory now
    /// holds an obstacle on the leg to it.
    pub(super) fn drop_learned_route(&mut self, q_s: Vec2) {
        self.note_blocked_leg(q_s);
        if !self.guidance.world_changed && self.guide_world_changed() {
            log::info!("a leg of the route is blocked where it was seen free: the world changed");
            self.guidance.world_changed = true;
        }
        log::info!("regional goal out of reach: planning by the route to the goal");
        self.route.clear();
        self.route_index = 0;
        self.guidance.learned = false;
        self.guidance.kept_route = false;
        self.guidance.route.clear();
        self.mode = Mode::Plan;
    }

    /// The current leg of the route, from `q_s`, cannot be planned as its corridor (it is
    /// planned by the route field to its regional goal instead, so the attempt still keeps to
    /// its route's regional goals): noted, for [`guide_world_changed`](Self::guide_world_changed).
    pub(super) fn note_blocked_leg(&mut self, q_s: Vec2) {
        let k = self.route_index;
        if k < 64 {
            self.guidance.blocked_legs |= 1 << k;
        }
        if let Some(to) = self.route.waypoints.get(k) {
            log::info!(
                "the leg from ({:.2}, {:.2}) to ({:.2}, {:.2}) is blocked",
                q_s.x,
                q_s.y,
                to.position.x,
                to.position.y
            );
        }
    }

    /// Closes the memory cell at `gap` to the route; true if it was closed (the route is then
    /// computed again before the next plan).
    pub(super) fn close_gap(&mut self, gap: Vec2) -> bool {
        let g = &mut self.guidance;
        let closed = g.route.close(&g.occupancy, gap);
        if closed {
            log::info!(
                "route crosses ({:.2}, {:.2}), which the robot cannot pass: closed",
                gap.x,
                gap.y
            );
        }
        closed
    }

    /// Whether a tight approach from `q_s` would creep back into where the too-close stop
    /// fired.
    pub(super) fn stopped_near(&self, q_s: Vec2) -> bool {
        let r = self.cfg.too_close_factor * self.cfg.robot_radius_m + self.cfg.clearance_margin_m;
        self.guidance.last_stop.is_some_and(|p| distance(p, q_s) < 2.0 * r)
    }
}

/// Whether the memory believes a cell occupied on the segment `a`–`b`, away from its ends
/// (sampled every half cell; the cells within one of either end do not count: a start or a
/// goal may stand by a wall).
fn obstacle_on_line(mem: &Occupancy, a: Vec2, b: Vec2) -> bool {
    let (len, cell) = (distance(a, b), mem.cell_m());
    let n = libm::ceilf(len / (0.5 * cell));
    let n = if n.is_finite() { (n as usize).min(4 * MEMORY_SIDE) } else { return false };
    (0..=n).any(|i| {
        let p = a + (b - a) * (i as f32 / n.max(1) as f32);
        distance(p, a) > cell && distance(p, b) > cell && mem.belief_at(p) == Some(Belief::Occupied)
    })
}

/// What the next plan needs from the route field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum WaveNeed {
    /// A new wave toward this aim.
    Begin(Vec2),
    /// The wave already running.
    Continue,
    /// The learning wave of an improved attempt (begun if not running).
    Learn,
}

#[cfg(test)]
mod tests {
    extern crate std;
    use core::cell::RefCell;

    use crate::config::Config;
    use crate::control::{ControlLoop, Status};
    use crate::geometry::Vec2;
    use crate::testkit::{PAPER_START, Run, World, boxed, in_paper_world, run};

    /// Puts the robot back at the start and runs attempt `n` (from 2).
    fn attempt(lp: &mut ControlLoop, world: &RefCell<World>, n: u64) -> Run {
        let t0 = n * 1_000_000_000;
        lp.begin_attempt(t0).unwrap();
        {
            let mut w = world.borrow_mut();
            w.pose = PAPER_START;
            w.wheels = (0.0, 0.0);
        }
        run(lp, world, t0, 6000)
    }

    #[test]
    fn the_best_route_is_driven_again_when_nothing_learned_is_shorter() {
        let (mut lp, world) = in_paper_world(Config::default());
        let first = run(&mut lp, &world, 0, 6000);
        assert_eq!(first.status, Status::Reached);
        let second = attempt(&mut lp, &world, 2);
        assert_eq!(second.status, Status::Reached);
        let learned = lp.route().clone();
        assert!(learned.waypoints.len() >= 2, "{learned:?}");
        assert!(second.path_m < first.path_m, "{} vs {}", second.path_m, first.path_m);
        // The second attempt is the best; the third finds nothing shorter through the memory
        // and drives the second's route again, to within 2 %.
        let third = attempt(&mut lp, &world, 3);
        assert_eq!(third.status, Status::Reached);
        assert_eq!(lp.route().waypoints, learned.waypoints);
        assert!(third.path_m <= 1.02 * second.path_m, "{} vs {}", third.path_m, second.path_m);
        assert!(!lp.world_changed());
        let best = lp.best_length_m().unwrap_or(f32::INFINITY);
        assert!(best < first.path_m, "best {best} of {} and {}", first.path_m, second.path_m);
    }

    #[test]
    fn a_learned_route_found_blocked_is_left_and_the_goal_still_reached() {
        let (mut lp, world) = in_paper_world(Config::default());
        assert_eq!(run(&mut lp, &world, 0, 6000).status, Status::Reached);
        let second = attempt(&mut lp, &world, 2);
        assert_eq!(second.status, Status::Reached);
        assert!(!lp.world_changed());
        // A box appears on the route's first leg, from the start toward the bar's end (the
        // leg passes (7.0, 9.55)).
        world.borrow_mut().walls.extend(boxed(Vec2::new(6.7, 9.25), Vec2::new(7.3, 9.85)));
        let third = attempt(&mut lp, &world, 3);
        assert_eq!(third.status, Status::Reached, "cases {:?}", third.cases);
        assert_eq!(third.collisions, 0, "clearance {}", third.min_clearance);
        assert!(lp.world_changed(), "the blocked leg is reported");
        // Round the box, not lost: a detour of a few metres at most.
        assert!(third.path_m < second.path_m + 4.0, "{} vs {}", third.path_m, second.path_m);
    }
}
