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
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; a wave runs within the work it is given, and every other
//! loop is bounded by the memory's size or the route's capacity.

use super::{ControlLoop, Mode};
use crate::config::PlannerMode;
use crate::geometry::{Pose, Vec2, distance};
use crate::improve::{self, MAX_WAYPOINTS, Waypoint};
use crate::occupancy::Occupancy;
use crate::route::{Passage, RouteField, RouteStatus, pull_string};

/// What the loop keeps for guidance (see the module docs).
#[derive(Clone, Debug)]
pub(super) struct Guidance {
    /// What the sonars sensed, across plans and attempts.
    pub(super) occupancy: Occupancy,
    /// The route field of the current or last plan.
    pub(super) route: RouteField,
    /// Whether the memory has been placed for this run.
    anchored: bool,
    /// Whether the field's wave was begun for the plan about to be set up (used even if the
    /// memory changed while it ran).
    for_plan: bool,
    /// Length of the best earlier attempt that reached, while this attempt's route through
    /// cells seen free is still to be computed.
    learn_from_m: Option<f32>,
    /// Whether this attempt's regional goals were learned through the memory (each leg then
    /// starts where the robot stands).
    pub(super) learned: bool,
    /// Where the last too-close stop fired: no tight approach into it again.
    pub(super) last_stop: Option<Vec2>,
    /// Whether the plan being set up routes through walls seen only from afar (nothing
    /// believed led on).
    pub(super) relaxed: bool,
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
            learn_from_m: None,
            learned: false,
            last_stop: None,
            relaxed: false,
        }
    }

    /// Forgets the whole run (a reset): the memory is placed again at the next step.
    pub(super) fn reset(&mut self) {
        self.anchored = false;
        self.restart();
    }

    /// Forgets the attempt's route state; the memory stays.
    pub(super) fn restart(&mut self) {
        self.route.clear();
        self.for_plan = false;
        self.learn_from_m = None;
        self.learned = false;
        self.last_stop = None;
        self.relaxed = false;
    }
}

/// Cells a learned route may walk through the memory before it is cut short.
const MAX_LEARN_STEPS: usize = 4096;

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

    /// After an attempt that reached: the next attempt learns from the best one.
    pub(super) fn guide_learn_from(&mut self, best_m: Option<f32>) {
        if self.guided() {
            self.guidance.learn_from_m = best_m;
        }
    }

    /// The wave the next plan from `pose` waits for, if any.
    pub(super) fn wave_needed(&self, pose: Pose) -> Option<WaveNeed> {
        if !self.guided() {
            return None;
        }
        let g = &self.guidance;
        if g.learn_from_m.is_some() {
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
        if let Some(best_m) = self.guidance.learn_from_m.take() {
            self.learn_route(pose.position, best_m);
            self.guidance.route.clear();
        }
    }

    /// The plan set up has used the wave begun for it.
    pub(super) fn wave_used(&mut self) {
        self.guidance.for_plan = false;
    }

    /// §2.3 through the memory (see the module docs): the regional goals from `q_s` along the
    /// string-pulled route through cells seen free, or the improvement of the best stored path
    /// (`best_m` long) when that route is no shorter or cannot be walked.
    fn learn_route(&mut self, q_s: Vec2, best_m: f32) {
        self.route.clear();
        self.route.start = q_s;
        let learned = self.pull_learned_route(q_s);
        match learned.filter(|&(l, _)| l < best_m) {
            Some((length, legs)) => {
                self.guidance.learned = true;
                log::info!(
                    "attempt learns a route through cells seen free: {legs} legs, {length:.2} m (best so far {best_m:.2} m)"
                );
            }
            None => {
                self.route.clear();
                self.guidance.learned = false;
                if let Some(i) = self.memory.best_attempt() {
                    let stored = self.memory.attempt(i).unwrap_or(&[]);
                    self.improve_report =
                        improve::improve(stored, self.goal, &self.cfg, &mut self.route);
                }
                log::info!(
                    "no shorter route through cells seen free ({:?}): improving the best stored path ({best_m:.2} m)",
                    learned.map(|l| l.0)
                );
            }
        }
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
        let length = pull_string(&g.occupancy, q_s, self.goal, cells, clearance, &mut kept)?;
        self.route.waypoints.clear();
        for p in &kept {
            self.route.waypoints.push(Waypoint { position: *p, corridor: true }).ok()?;
        }
        Some((length, kept.len()))
    }

    /// A regional goal found out of reach: the world changed, so the rest of the route is
    /// dropped and the robot plans by the route field to the goal from here.
    pub(super) fn drop_learned_route(&mut self) {
        log::info!(
            "regional goal out of reach: the world changed; planning by the route to the goal"
        );
        self.route.clear();
        self.route_index = 0;
        self.guidance.learned = false;
        self.guidance.route.clear();
        self.mode = Mode::Plan;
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
