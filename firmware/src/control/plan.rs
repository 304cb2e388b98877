//! Setting up one local problem and tracing its segment: the aim (goal or regional goal),
//! the planner's decision, q_s and q_p on the grid, and the streamline q_s → q_p.
//!
//! Where it sits in DESIGN.md's flow: inside `firmware::control`, the part that hands the
//! sensed scan to [`crate::planner`] (Steps 1–4) and, once [`crate::solver`] has solved
//! Eq. 3, traces the segment with [`crate::field`]. In an improved attempt the aim walks the
//! route of regional goals q_r ([`crate::improve`], §2.3): passed goals are skipped, a later
//! one already reachable in view is taken at once, and a corridor leg is planned as §2.3
//! case 4. The budget these cost is spent in [`super::budget`].
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; loops are bounded by the route's capacity and the
//! streamline's.

use super::follow::Follow;
use super::guide::Guidance;
use super::report::{Event, PlanView, STREAMLINE_POINTS};
use super::{ControlLoop, Mode, Status};
use crate::config::{Config, PlannerMode};
use crate::field::{self, TraceOutcome};
use crate::geometry::{Pose, Vec2, distance, polyline_length, wrap_angle};
use crate::grid::{GridError, LocalGrid};
use crate::planner::{Choice, Decision, Leg, Masks, PlanCase, PlanInput, Planner};
use crate::route::RouteStatus;
use crate::sensing::{RasterReport, Scan};
use crate::solver::Start;

/// How much wider than `corridor_half_width_m` a corridor leg is tried once an obstacle
/// sensed in its narrow corridor cuts it (guided), before it is planned by the route field.
const WIDE_CORRIDOR_FACTOR: f32 = 2.0;

/// Travel behind the robot that does not count as an earlier pass, metres.
const RECENT_PATH_M: f32 = 2.0;

/// Route plans in a row from one place (within [`IN_PLACE_M`]) before the cell the route
/// leads on through is closed: a segment given up before the robot gets away, planned again
/// the same, is a livelock, and closures are finite. A backstop: the one measured (a room's
/// corner on room-64-64-8, 377 plans and 20 minutes in place) was the follower's turn
/// reversing at ±π, mended in `follow.rs`.
pub const MAX_PLANS_IN_PLACE: u32 = 6;

/// Plans made within this of each other are made from one place, metres.
pub const IN_PLACE_M: f32 = 0.1;

/// A plan whose grid is drawn, waiting for its decision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Prepared {
    /// q_s, where the plan starts, world metres.
    pub(super) q_s: Vec2,
    /// What the scan drew.
    pub(super) raster: RasterReport,
    /// What happened while preparing (regional goals passed).
    pub(super) event: Event,
}

/// What the next plan works toward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Aim {
    /// The goal or the current regional goal q_r, world metres.
    pub(super) position: Vec2,
    /// How near counts as arrived (passed, for a regional goal), metres.
    pub(super) tolerance_m: f32,
    /// Whether it is the goal itself (Step 5 on arrival).
    pub(super) is_goal: bool,
}

/// The planner's input for a plan from `q_s` toward `aim` with `extra_m` more inflation,
/// guided by `guide` (the memory and the route field toward `aim`, if it is done).
fn plan_input<'a>(
    scan: &'a Scan,
    cfg: &'a Config,
    q_s: Vec2,
    aim: Aim,
    extra_m: f32,
    guide: Option<&'a Guidance>,
    near: &'a [Vec2],
) -> PlanInput<'a> {
    let route = guide
        .map(|g| &g.route)
        .filter(|r| r.goal() == aim.position && r.status() == RouteStatus::Done);
    PlanInput {
        extra_inflation_m: extra_m,
        memory: guide.map(|g| &g.occupancy),
        route,
        near,
        ..PlanInput::new(scan, cfg, q_s, aim.position, aim.tolerance_m)
    }
}

/// §2.3 case 4 on the grid drawn again with δ alone ([`PlanInput::tight`]).
fn corridor_tight<const W: usize, const H: usize>(
    planner: &mut Planner,
    grid: &mut LocalGrid<W, H>,
    masks: &mut Masks<H>,
    input: PlanInput<'_>,
    leg: Leg,
) -> Option<Decision> {
    let tight = PlanInput { tight: true, ..input };
    Planner::prepare(grid, masks, &tight);
    planner.decide_corridor(grid, masks, &tight, leg)
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// The aim of the next plan: the current regional goal, or the goal.
    pub(super) fn aim(&self) -> Aim {
        match self.route.waypoints.get(self.route_index) {
            Some(w) if self.route_index + 1 < self.route.waypoints.len() => Aim {
                position: w.position,
                tolerance_m: self.cfg.waypoint_tolerance_m,
                is_goal: false,
            },
            _ => Aim { position: self.goal, tolerance_m: self.cfg.goal_tolerance_m, is_goal: true },
        }
    }

    /// Step 1 into Ω_s for the next local problem from `pose`: the scan (and the memory)
    /// drawn into the grid, its reachability known, regional goals already passed or in view
    /// skipped. The decision follows ([`decide_plan`](Self::decide_plan)), once the route
    /// field it is made by is ready.
    pub(super) fn prepare_plan(&mut self, pose: Pose) -> Prepared {
        let q_s = pose.position;
        if self.replay_over_budget(q_s) {
            self.fall_back_to_stored(q_s);
        }
        self.stats.plans = self.stats.plans.saturating_add(1);
        let mut event = self.pass_reached_waypoints(q_s);
        // After a too-close stop the next segment keeps its distance.
        let extra = self.extra_inflation_m();
        let aim = self.aim();
        let guide = self.guided().then_some(&self.guidance);
        let input =
            plan_input(&self.scan, &self.cfg, q_s, aim, extra, guide, self.safety.near.confirmed());
        let raster = Planner::prepare(&mut self.grid, &mut self.masks, &input);
        // A route of the loop's own is string-pulled already: the goal after next is never
        // in a straight line from here, only reachable round something.
        if !self.guidance.learned && self.skip_waypoints_in_view() {
            event = Event::WaypointPassed;
        }
        Prepared { q_s, raster, event }
    }

    /// Steps 2–4 on the prepared grid (or §2.3 case 4 on a corridor leg): the decision and
    /// what it starts; returns what happened.
    pub(super) fn decide_plan(&mut self, prepared: Prepared, pose: Pose) -> Event {
        let Prepared { q_s, raster, event } = prepared;
        let extra = self.extra_inflation_m();
        let aim = self.aim();
        if self.returned_to(q_s) {
            self.planner.note_return();
        }
        let leg = self.corridor_leg(q_s);
        let guide = self.guided().then_some(&self.guidance);
        let input =
            plan_input(&self.scan, &self.cfg, q_s, aim, extra, guide, self.safety.near.confirmed());
        let mut decision = None;
        if let Some(leg) = leg {
            decision = self.planner.decide_corridor(&mut self.grid, &mut self.masks, &input, leg);
            if decision.is_none() && self.may_leave_tight(q_s) {
                let (planner, grid, masks) = (&mut self.planner, &mut self.grid, &mut self.masks);
                decision = corridor_tight(planner, grid, masks, input, leg);
            }
            if decision.is_none() {
                if self.guided() {
                    if self.guidance.widened {
                        // A stored leg no longer clear: plan to its end by the route field.
                        self.note_blocked_leg(q_s);
                        self.distrust_leg();
                    } else {
                        // A sensed obstacle cuts the narrow corridor: let the field bend
                        // round it in a wider one first.
                        self.guidance.widened = true;
                    }
                    self.mode = Mode::Plan;
                    return event;
                }
                Planner::prepare(&mut self.grid, &mut self.masks, &input);
            }
        }
        let mut decision = match decision {
            Some(d) => d,
            None => self.planner.decide(&self.grid, &self.masks, &input),
        };
        self.wave_used();
        if decision == Decision::Tighten {
            decision = self.decide_tight(q_s, aim, extra);
        }
        if let Decision::Plan(c) = decision {
            let plans = self.count_plan_from(q_s);
            let routed = self.guided() && c.case == PlanCase::Route;
            if routed && plans > MAX_PLANS_IN_PLACE && self.close_gap(c.target) {
                log::info!(
                    "{MAX_PLANS_IN_PLACE} plans from ({:.2}, {:.2}) without getting away: the route's way on closed",
                    q_s.x,
                    q_s.y
                );
                self.guidance.place_plans.1 = 0;
                self.mode = Mode::Plan;
                return event;
            }
        }
        self.act_on(decision, Prepared { q_s, raster, event }, aim, pose)
    }

    /// Counts a plan from `q_s`; returns how many in a row were made from within
    /// [`IN_PLACE_M`] of where the first of them was.
    fn count_plan_from(&mut self, q_s: Vec2) -> u32 {
        let (first, n) = &mut self.guidance.place_plans;
        if distance(*first, q_s) <= IN_PLACE_M {
            *n = n.saturating_add(1);
        } else {
            (*first, *n) = (q_s, 1);
        }
        *n
    }

    /// What `decision` (for the plan `prepared` at `pose`, toward `aim`) starts: Step 5, a
    /// regional goal passed, giving up, a turn to look again, the next segment, a gap closed,
    /// or walls seen only from afar trusted; returns what happened.
    fn act_on(&mut self, decision: Decision, prepared: Prepared, aim: Aim, pose: Pose) -> Event {
        let Prepared { q_s, raster, event } = prepared;
        match decision {
            Decision::Arrived if aim.is_goal => {
                log::info!("goal reached at ({:.2}, {:.2}) (Step 5)", q_s.x, q_s.y);
                self.finish(Status::Reached);
                Event::Reached
            }
            Decision::Arrived => {
                self.pass_waypoint();
                Event::WaypointPassed
            }
            Decision::Unreachable if !aim.is_goal && self.guided() => {
                // A regional goal out of reach: on to the goal itself.
                self.drop_learned_route(q_s);
                event
            }
            Decision::Unreachable => {
                if let Some(e) = self.approach_goal(q_s, raster) {
                    return e;
                }
                // An improved attempt knows a way: the best attempt's path.
                if self.fall_back_to_stored(q_s) {
                    return event;
                }
                log::info!("goal ({:.2}, {:.2}) unreachable", self.goal.x, self.goal.y);
                self.finish(Status::Unreachable);
                Event::Unreachable
            }
            Decision::Rotate(a) => {
                log::info!("no exit in view: turning {:.2} rad to look again", a);
                self.mode =
                    Mode::Rotate { heading_rad: wrap_angle(pose.heading_rad + a), cycles: 0 };
                Event::Rotating
            }
            // A regional goal whose nearest reachable point is where the robot stands (it lies
            // in the clearance the too-close stop keeps): passed.
            Decision::Plan(c) if !aim.is_goal && distance(c.target, q_s) <= self.arrive_m() => {
                self.pass_waypoint();
                Event::WaypointPassed
            }
            Decision::Plan(c) => self.start_plan(c, q_s, aim.position, raster).unwrap_or(event),
            Decision::Close(gap) if self.drove_through(gap) => {
                // The robot has stood in the gap: it fits. Drawn again with half the margin
                // (and none of the extra after a too-close stop) before it is closed; a gap
                // still shut then is closed (no second retry).
                log::info!(
                    "route crosses ({:.2}, {:.2}), where the robot has driven: half the margin",
                    gap.x,
                    gap.y
                );
                match self.decide_narrow(q_s, aim) {
                    Decision::Close(gap) => self.close_or_conclude(gap, pose, event),
                    decision => self.act_on(decision, prepared, aim, pose),
                }
            }
            Decision::Close(gap) => self.close_or_conclude(gap, pose, event),
            Decision::Tighten => {
                let again = self.planner.no_exit(self.scan.len());
                self.conclude_no_way(again, pose)
            }
            Decision::Relax => {
                log::info!("nothing believed leads on: trying walls seen only from afar");
                self.guidance.relaxed = true;
                self.mode = Mode::Plan;
                event
            }
        }
    }

    /// Closes `gap` to the route and plans again, or, if it was closed already, concludes
    /// that this view has no way on; `event` is what happened while preparing.
    fn close_or_conclude(&mut self, gap: Vec2, pose: Pose, event: Event) -> Event {
        if self.close_gap(gap) {
            self.mode = Mode::Plan;
            event
        } else {
            let again = self.planner.no_exit(self.scan.len());
            self.conclude_no_way(again, pose)
        }
    }

    /// Whether a refused corridor leg from `q_s` is tried again on the grid drawn with δ
    /// alone ([`corridor_tight`]): the first leg of a learned route, which may leave a start
    /// by a wall (its clearance tapers there, closer than the grid's margin), and every leg
    /// of the best attempt's stored path fallen back to (the robot stood on each of its
    /// ends) — unless the too-close stop fired near here.
    fn may_leave_tight(&self, q_s: Vec2) -> bool {
        let leaving = self.route_index == 0 || self.guidance.fell_back;
        self.guided() && self.guidance.learned && leaving && !self.stopped_near(q_s)
    }

    /// The last metres to a goal in the clearance margin: the grid drawn again with δ alone
    /// and decided again — unless the too-close stop fired near here (no creeping in).
    fn decide_tight(&mut self, q_s: Vec2, aim: Aim, extra: f32) -> Decision {
        if self.stopped_near(q_s) {
            return Decision::Tighten;
        }
        let guide = self.guided().then_some(&self.guidance);
        let input = PlanInput {
            tight: true,
            ..plan_input(
                &self.scan,
                &self.cfg,
                q_s,
                aim,
                extra,
                guide,
                self.safety.near.confirmed(),
            )
        };
        Planner::prepare(&mut self.grid, &mut self.masks, &input);
        self.planner.decide(&self.grid, &self.masks, &input)
    }

    /// The plan toward `aim` decided again on the grid drawn with δ and half the margin
    /// ([`PlanInput::narrow`]).
    fn decide_narrow(&mut self, q_s: Vec2, aim: Aim) -> Decision {
        let guide = self.guided().then_some(&self.guidance);
        let near = self.safety.near.confirmed();
        let input = PlanInput {
            narrow: true,
            ..plan_input(&self.scan, &self.cfg, q_s, aim, 0.0, guide, near)
        };
        Planner::prepare(&mut self.grid, &mut self.masks, &input);
        self.planner.decide(&self.grid, &self.masks, &input)
    }

    /// Whether the robot's centre has passed within a memory cell of `gap` (a memory cell's
    /// centre), on any stored attempt's path, this one's included.
    pub(super) fn drove_through(&self, gap: Vec2) -> bool {
        let cell = self.cfg.memory_cell_m;
        (0..self.memory.attempts())
            .filter_map(|i| self.memory.attempt(i))
            .flatten()
            .any(|p| distance(p.position, gap) <= cell)
    }

    /// A view without a way on: turn to look again, or end the attempt unreachable.
    fn conclude_no_way(&mut self, decision: Decision, pose: Pose) -> Event {
        match decision {
            Decision::Rotate(a) => {
                log::info!("no way on in view: turning {:.2} rad to look again", a);
                self.mode =
                    Mode::Rotate { heading_rad: wrap_angle(pose.heading_rad + a), cycles: 0 };
                Event::Rotating
            }
            _ if !self.aim().is_goal => {
                self.drop_learned_route(pose.position);
                Event::None
            }
            _ => {
                if let Some(e) = self.approach_goal(pose.position, RasterReport::default()) {
                    return e;
                }
                if self.fall_back_to_stored(pose.position) {
                    return Event::None;
                }
                log::info!("goal ({:.2}, {:.2}) unreachable", self.goal.x, self.goal.y);
                self.finish(Status::Unreachable);
                Event::Unreachable
            }
        }
    }

    /// The last stretch to a goal the planner finds no way to — it lies in the padding by a
    /// wall, nearer than a plan may end — from within `min_segment_m` of it: the robot drives
    /// straight at it, as Step 3 drives to a goal that near ([`start_plan`](Self::start_plan)),
    /// every command checked by the guard (`guard/`), which stops it where going on would
    /// break the clearance it promises; Step 5 if it comes within the goal's tolerance first.
    /// Once an attempt — even where the too-close stop fired: the guard keeps its promise
    /// whatever the command, and one straight try cannot creep in. `None` if not tried.
    fn approach_goal(&mut self, q_s: Vec2, raster: RasterReport) -> Option<Event> {
        let goal = self.goal;
        if self.approached || distance(q_s, goal) >= self.cfg.min_segment_m {
            return None;
        }
        let cell = self.grid.cell_at(goal)?;
        self.approached = true;
        log::info!(
            "no way on to the goal {:.2} m off: driving straight at it, guarded",
            distance(q_s, goal)
        );
        let c = Choice { target: goal, cell, case: PlanCase::Goal, side: None };
        self.start_plan(c, q_s, goal, raster)
    }

    /// The current stored leg is not to be planned as a corridor any more.
    fn distrust_leg(&mut self) {
        if let Some(w) = self.route.waypoints.get_mut(self.route_index) {
            w.corridor = false;
        }
    }

    /// Passes the regional goals already within their tolerance of `q_s` (bounded by the
    /// route's length); returns [`Event::WaypointPassed`] if any.
    fn pass_reached_waypoints(&mut self, q_s: Vec2) -> Event {
        let mut event = Event::None;
        for _ in 0..self.route.waypoints.len() {
            let aim = self.aim();
            if aim.is_goal || distance(q_s, aim.position) > aim.tolerance_m {
                break;
            }
            self.pass_waypoint();
            event = Event::WaypointPassed;
        }
        event
    }

    /// On a prepared grid: a later regional goal already reachable in this view is aimed at
    /// instead (the ones before it are passed). True if any was passed.
    fn skip_waypoints_in_view(&mut self) -> bool {
        let mut passed = false;
        for _ in 0..self.route.waypoints.len() {
            if self.route_index + 1 >= self.route.waypoints.len() {
                break;
            }
            let next = self.route.waypoints.get(self.route_index + 1).map(|w| w.position);
            match next.and_then(|p| self.grid.cell_at(p)) {
                Some(c) if self.masks.is_reachable(c) => {
                    self.pass_waypoint();
                    passed = true;
                }
                _ => break,
            }
        }
        passed
    }

    /// The current route leg, if it is an extension corridor (§2.3 case 4); a learned leg
    /// starts where the robot stands (`start`), a stored one at the previous regional goal.
    pub(super) fn corridor_leg(&self, start: Vec2) -> Option<Leg> {
        let w = self.route.waypoints.get(self.route_index).filter(|w| w.corridor)?;
        let half = self.cfg.corridor_half_width_m;
        let half_width_m = if self.guidance.widened { WIDE_CORRIDOR_FACTOR * half } else { half };
        if self.guidance.learned {
            return Some(Leg { from: start, to: w.position, half_width_m });
        }
        let from = self
            .route_index
            .checked_sub(1)
            .and_then(|i| self.route.waypoints.get(i))
            .map_or(self.route.start, |p| p.position);
        Some(Leg { from, to: w.position, half_width_m })
    }

    /// Places q_s and q_p of choice `c` on the grid and opens the plan's view toward `aim`;
    /// `None` (q_p penalised, plan again) if they cannot be placed.
    ///
    /// Out of line, as [`trace`](Self::trace): the plan's view is built here (1 KB).
    #[inline(never)]
    fn start_plan(
        &mut self,
        c: Choice,
        q_s: Vec2,
        aim: Vec2,
        raster: RasterReport,
    ) -> Option<Event> {
        // Step 3's last piece: a goal nearer than a segment is worth solving for is driven to
        // straight (both ends reachable, the way between them open): no field to solve.
        let direct = c.case == PlanCase::Goal && distance(q_s, c.target) < self.cfg.min_segment_m;
        let placed = if direct {
            Ok(())
        } else {
            self.grid.cell_at(q_s).ok_or(GridError::OutOfGrid).and_then(|s| {
                if s == c.cell {
                    return Err(GridError::Blocked);
                }
                self.grid.place_source(s)?;
                self.grid.place_sink(c.cell)
            })
        };
        if let Err(e) = placed {
            log::warn!("cannot place q_s/q_p ({e}); planning again");
            self.planner.penalise(c.target, &self.cfg);
            self.mode = Mode::Plan;
            return None;
        }
        log::info!(
            "plan {}: {:?} from ({:.2}, {:.2}) to q_p ({:.2}, {:.2}), side {:?}",
            self.planner.plans(),
            c.case,
            q_s.x,
            q_s.y,
            c.target.x,
            c.target.y,
            c.side
        );
        self.view = Some(PlanView {
            index: self.planner.plans(),
            start: q_s,
            target: c.target,
            aim,
            case: c.case,
            side: c.side,
            after_too_close: self.after_too_close,
            points: heapless::Vec::new(),
            outcome: None,
            sweeps: 0,
            converged: false,
            residual: f32::INFINITY,
            raster,
        });
        self.after_too_close = false;
        self.guidance.relaxed = false;
        self.mode = Mode::Solve { start: Start::Cold };
        if direct {
            if let Some(v) = self.view.as_mut() {
                let _ = v.points.push(q_s);
                let _ = v.points.push(c.target);
                v.outcome = Some(TraceOutcome::Arrived);
                v.converged = true;
            }
            self.stats.segments = self.stats.segments.saturating_add(1);
            self.follow = Follow::new();
            self.mode = Mode::Follow;
        }
        Some(Event::PlanStarted(c.case))
    }

    /// Whether `p` lies within `visit_cell_m` of a point stored earlier in this attempt than
    /// the last [`RECENT_PATH_M`] of travel: the robot came back here.
    pub(super) fn returned_to(&self, p: Vec2) -> bool {
        let path = self.memory.current();
        let recent = libm::ceilf(RECENT_PATH_M / self.cfg.path_spacing_m);
        let recent = if recent.is_finite() { recent as usize } else { path.len() };
        let older = path.len().saturating_sub(recent);
        path.iter().take(older).any(|q| distance(q.position, p) < self.cfg.visit_cell_m)
    }

    /// Moves on to the next regional goal.
    fn pass_waypoint(&mut self) {
        self.guidance.widened = false;
        if self.route_index < self.route.waypoints.len() {
            self.route_index += 1;
            self.planner.reset_progress();
            log::info!("regional goal {} passed", self.route_index);
        }
        self.mode = Mode::Plan;
    }

    /// A plan that cannot be driven: penalise its q_p and plan again.
    pub(super) fn fail_plan(&mut self) {
        if let Some(v) = self.view.as_ref() {
            self.planner.penalise(v.target, &self.cfg);
        }
        self.mode = Mode::Plan;
    }

    /// Traces the solved field; true if a segment is ready to follow.
    ///
    /// Out of line: the streamline it reads (0.9 KB) would otherwise sit in the frame of
    /// `work`, under a plan's set-up — the deepest stack of a cycle.
    #[inline(never)]
    pub(super) fn trace(&mut self) -> bool {
        let Some(view) = self.view.as_mut() else {
            self.mode = Mode::Plan;
            return false;
        };
        // Start on the direct streamline (see `streamline_exit`), unless the sink is nearer.
        let exit = field::streamline_exit(&self.grid, view.start)
            .filter(|p| distance(*p, view.target) < distance(view.start, view.target));
        let from = exit.unwrap_or(view.start);
        // Read in place (a streamline is a large value; no copy of it on the stack).
        let traced =
            field::trace::<W, H, STREAMLINE_POINTS>(&self.grid, from, view.target, &self.cfg.trace);
        let line = match &traced {
            Ok(line) => line,
            Err(e) => {
                log::warn!("trace refused ({e}); planning again");
                self.fail_plan();
                return false;
            }
        };
        view.points.clear();
        if exit.is_some() {
            let _ = view.points.push(view.start);
        }
        for p in &line.points {
            if view.points.push(*p).is_err() {
                break;
            }
        }
        view.outcome = Some(line.outcome);
        if self.cfg.mode == PlannerMode::Guided {
            let cut = field::cut_detours(&self.grid, &mut view.points);
            if cut > 0.0 {
                log::info!("plan {}: a detour of {cut:.2} m cut out of the streamline", view.index);
            }
        }
        let length = polyline_length(&view.points);
        let wanted = 0.5 * self.cfg.min_segment_m.min(distance(view.start, view.target));
        if view.points.len() < 2 || length < wanted {
            log::warn!(
                "plan {}: streamline {:?} after {} mm; planning again",
                view.index,
                line.outcome,
                crate::geometry::millimetres(length)
            );
            self.fail_plan();
            return false;
        }
        if line.outcome != TraceOutcome::Arrived {
            log::info!(
                "plan {}: streamline {:?}, following its {:.2} m",
                view.index,
                line.outcome,
                length
            );
        }
        self.stats.segments = self.stats.segments.saturating_add(1);
        self.follow = Follow::new();
        self.mode = Mode::Follow;
        true
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;
    use crate::control::ControlLoop;
    use crate::geometry::Vec2;
    use crate::memory::PathPoint;

    #[test]
    fn a_return_to_an_earlier_place_is_recognised_from_the_stored_path() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 0.0)).unwrap();
        for i in 0..40 {
            let p = PathPoint { position: Vec2::new(0.15 * i as f32, 0.0), clearance_m: 1.0 };
            lp.memory.push(p).unwrap();
        }
        // Near the start, 6 m of path ago: a return. Near the last point: just the trail.
        assert!(lp.returned_to(Vec2::new(0.3, 0.2)));
        assert!(!lp.returned_to(Vec2::new(5.8, 0.2)));
        assert!(!lp.returned_to(Vec2::new(3.0, 3.0)));
    }

    #[test]
    fn plans_are_counted_in_place() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 0.0)).unwrap();
        let here = Vec2::new(1.0, 1.0);
        assert_eq!(lp.count_plan_from(here), 1);
        assert_eq!(lp.count_plan_from(here + Vec2::new(0.05, 0.0)), 2);
        assert_eq!(lp.count_plan_from(here + Vec2::new(0.3, 0.0)), 1, "moved away: anew");
    }

    #[test]
    fn a_gap_is_driven_through_if_the_centre_passed_within_a_memory_cell() {
        let cfg = Config::default();
        let cell = cfg.memory_cell_m;
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 0.0)).unwrap();
        for i in 0..20 {
            let p = PathPoint { position: Vec2::new(0.15 * i as f32, 0.0), clearance_m: 1.0 };
            lp.memory.push(p).unwrap();
        }
        assert!(lp.drove_through(Vec2::new(1.5, 0.9 * cell)));
        assert!(!lp.drove_through(Vec2::new(1.5, 1.1 * cell)));
        // An earlier attempt's path counts too.
        lp.memory.begin_attempt().unwrap();
        assert!(lp.memory.current().is_empty());
        assert!(lp.drove_through(Vec2::new(2.0, 0.0)));
        assert!(!lp.drove_through(Vec2::new(5.0, 0.0)));
    }
}
