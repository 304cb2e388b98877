//! Following the traced segment: pure pursuit with a lookahead, turning in place, the speed
//! and turn-rate limits, each wheel's acceleration limit, and the wheel command.
//!
//! Where it sits in DESIGN.md's flow: the "wheel speeds (v, ω → left, right)" box, after the
//! streamline q_s → q_p is traced ([`crate::field`]) and before the motors. The robot follows
//! the segment to its end (Eq. 4: the path is the sum of the segments), then the next plan
//! begins; the goal within `goal_tolerance_m` is Step 5.
//!
//! # The follower
//!
//! Each cycle it finds the closest streamline point in a window ahead of the last one and
//! steers at the lookahead point on the line: turning in place while the heading error
//! exceeds `turn_in_place_rad`, else along the arc through it (curvature 2 sin e / L), at the
//! lowest of the top speed, the speed that can stop at q_p, a speed falling with the
//! clearance to the nearest echo and one falling with the heading error. (v, ω) become wheel
//! speeds v ∓ ω·b/2, scaled down together to the wheel limit, and each wheel's change is
//! limited to `max_accel_mps2 · dt`. A segment that stops getting nearer its end is given up.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; the closest-point search looks at most
//! [`FOLLOW_WINDOW`] points, and a turn in place takes at most [`ROTATE_MAX_CYCLES`] cycles.

use super::devices::Drive;
use super::report::{Event, StepReport};
use super::{ControlLoop, Mode, Status};
use crate::error::Error;
use crate::planner::PlanCase;
use core::f32::consts::{FRAC_PI_2, PI};

use super::guard::promise_m;
use crate::geometry::{
    Pose, Vec2, angle_of, distance, norm, polyline_length, unit, within, wrap_angle,
};

/// Streamline points searched ahead of the last closest one each cycle.
const FOLLOW_WINDOW: usize = 40;

/// How far inside `goal_tolerance_m` the believed position must be for Step 5 while a
/// segment still leads on to the goal, metres: the pose is odometry's, a few millimetres off
/// after a room, and a stop right on the tolerance's edge is then outside it in truth.
const ARRIVAL_MARGIN_M: f32 = 0.03;

/// How near the end of a segment to the goal the robot drives before planning again, metres.
const FINAL_ARRIVE_M: f32 = 0.02;

/// Cycles without getting [`PROGRESS_STEP_M`] nearer the end of the segment before it is
/// given up.
const STALE_CYCLES: u32 = 30;

/// How much nearer the end of the segment counts as getting on, metres.
const PROGRESS_STEP_M: f32 = 0.01;

/// Most cycles a turn in place (to look again) may take.
const ROTATE_MAX_CYCLES: u32 = 60;

/// Heading error at which a turn in place is done, radians.
const ROTATE_DONE_RAD: f32 = 0.05;

/// Gain of the turn-rate command on the heading error, 1/s.
const TURN_GAIN: f32 = 2.5;

/// Heading errors within this of ±π point nearly behind: a turn in place toward one keeps
/// the way it turned ([`ControlLoop::keep_turning_way`]), radians (about 34°).
const BEHIND_RAD: f32 = 0.6;

/// Slowest forward speed the follower commands while not turning in place, m/s.
const CREEP_MPS: f32 = 0.05;

/// Shortest lookahead, near obstacles, as a fraction of `lookahead_m` (the pursuit then cuts
/// no corner into them).
const MIN_LOOKAHEAD_FRACTION: f32 = 0.4;

/// Shortest distance to the lookahead point the curvature is taken over, metres (keeps it
/// finite right at the point).
const MIN_LOOKAHEAD_M: f32 = 0.05;

/// Slowest speed near obstacles, as a fraction of `max_speed_mps`.
const MIN_SPEED_FRACTION: f32 = 0.3;

/// Share of `max_accel_mps2` the follower plans to brake with before q_p: v = √(2·a·d) with
/// a = this × `max_accel_mps2`.
const BRAKE_ACCEL_FRACTION: f32 = 0.5;

/// Follower state for the current segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Follow {
    /// The streamline point last found closest.
    index: usize,
    /// Cycles spent on this segment.
    cycles: u32,
    /// Least path left to the end so far, metres.
    best_remaining_m: f32,
    /// Cycles since `best_remaining_m` last improved by [`PROGRESS_STEP_M`].
    stale: u32,
    /// Heading error to the lookahead point last cycle, radians (the too-close stop turns by
    /// it when the way ahead is shut).
    pub(super) heading_error_rad: f32,
}

impl Follow {
    /// A segment not yet followed.
    pub(super) const fn new() -> Self {
        Self {
            index: 0,
            cycles: 0,
            best_remaining_m: f32::INFINITY,
            stale: 0,
            heading_error_rad: 0.0,
        }
    }
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// One cycle on the segment: Step 5 at the goal, the end of the segment, giving it up,
    /// or the pursuit command. Returns the wheel speed targets and any event.
    pub(super) fn follow(&mut self, pose: Pose) -> ((f32, f32), Event) {
        let p = pose.position;
        // Step 5 once the goal is within tolerance, with a margin for the odometry while the
        // segment still leads on toward the goal (at its end, within tolerance is enough).
        let to_goal = distance(p, self.goal);
        let leads_on = self.view.as_ref().is_some_and(|v| distance(v.target, self.goal) < to_goal);
        let margin = if leads_on { ARRIVAL_MARGIN_M } else { 0.0 };
        if to_goal <= self.cfg.goal_tolerance_m - margin && self.aim().is_goal {
            log::info!("goal reached at ({:.2}, {:.2}) (Step 5)", p.x, p.y);
            self.finish(Status::Reached);
            return ((0.0, 0.0), Event::Reached);
        }
        let Some(view) = self.view.as_ref() else {
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        };
        let pts = view.points.as_slice();
        let last = pts.len().saturating_sub(1);
        // Closest point, searching a window ahead.
        let from = self.follow.index.min(last);
        let mut best = (from, f32::INFINITY);
        for (i, q) in pts.iter().enumerate().skip(from).take(FOLLOW_WINDOW) {
            let d = distance(*q, p);
            if d < best.1 {
                best = (i, d);
            }
        }
        self.follow.index = best.0;
        self.follow.cycles += 1;
        let end = pts.get(last).copied().unwrap_or(view.target);
        let remaining: f32 = distance(p, pts.get(best.0).copied().unwrap_or(end))
            + polyline_length(pts.get(best.0..).unwrap_or(&[]));
        // Arrived within the tracer's tolerance, and at least half a cell; the last piece to
        // the goal is driven to its end (Step 5 ends it on the way).
        let arrive = if view.case == PlanCase::Goal { FINAL_ARRIVE_M } else { self.arrive_m() };
        if distance(p, end) <= arrive {
            log::info!("segment {} done at ({:.2}, {:.2})", view.index, p.x, p.y);
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        }
        if remaining < self.follow.best_remaining_m - PROGRESS_STEP_M {
            self.follow.best_remaining_m = remaining;
            self.follow.stale = 0;
        } else {
            self.follow.stale += 1;
        }
        if self.follow.stale >= STALE_CYCLES || self.follow.cycles >= self.cfg.max_follow_cycles {
            let short_mm = crate::geometry::millimetres(remaining);
            log::warn!("segment {} given up ({short_mm} mm short)", view.index);
            let target = view.target;
            self.planner.penalise(target, &self.cfg);
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        }
        let (target, e) = self.pursue(pose, pts, best.0, end, remaining);
        self.follow.heading_error_rad = e;
        (target, Event::None)
    }

    /// How near the end of its segment the robot has arrived: the tracer's tolerance, and at
    /// least half a cell, metres.
    pub(super) fn arrive_m(&self) -> f32 {
        self.cfg.trace.arrive_m.max(0.5 * self.cfg.cell_m)
    }

    /// Pure pursuit from `pose` on the streamline `pts` from its point `closest` on, which
    /// ends at `end` `remaining_m` along it: the wheel speed targets and the heading error to
    /// the lookahead point.
    fn pursue(
        &self,
        pose: Pose,
        pts: &[Vec2],
        closest: usize,
        end: Vec2,
        remaining_m: f32,
    ) -> ((f32, f32), f32) {
        let p = pose.position;
        // Lookahead point along the streamline, nearer when obstacles are near — except in a
        // passage narrower than 2(δ + c*), where the follower steers for its middle: the
        // streamline runs on the grid's cells, up to half a cell off it, the too-close stop
        // allows only the follower's play there (`guard/`), and a short lookahead would
        // swing it from wall to wall.
        let clearance = self.scan.nearest_echo_m(p) - self.cfg.robot_radius_m;
        let width = 2.0 * (self.cfg.robot_radius_m + promise_m(&self.cfg));
        let passage = self.safety.near.passage_offset_m(pose, width);
        let near = if passage.is_some() { 1.0 } else { clearance / self.cfg.slow_clearance_m };
        let lookahead = self.cfg.lookahead_m * within(near, MIN_LOOKAHEAD_FRACTION, 1.0);
        let mut look = pts
            .iter()
            .skip(closest)
            .find(|q| distance(**q, p) >= lookahead)
            .copied()
            .unwrap_or(end);
        if let Some(off) = passage {
            look += unit(pose.heading_rad + FRAC_PI_2) * off;
        }
        let to_look = look - p;
        let e = wrap_angle(angle_of(to_look) - pose.heading_rad);
        let max_w = self.cfg.max_turn_rate_rps;
        if e.abs() > self.cfg.turn_in_place_rad {
            let e = self.keep_turning_way(e);
            return (self.turn_in_place(e), e);
        }
        let ld = norm(to_look).max(MIN_LOOKAHEAD_M);
        let (sin_e, cos_e) = crate::geometry::sincos(e);
        let curvature = 2.0 * sin_e / ld;
        // Slow down to stop at q_p, near obstacles, and with a heading error.
        let v_end = libm::sqrtf(2.0 * BRAKE_ACCEL_FRACTION * self.cfg.max_accel_mps2 * remaining_m);
        let v_obstacle = self.cfg.max_speed_mps
            * within(clearance / self.cfg.slow_clearance_m, MIN_SPEED_FRACTION, 1.0);
        let v_heading = self.cfg.max_speed_mps * cos_e.max(0.0);
        let mut v = self.cfg.max_speed_mps.min(v_end).min(v_obstacle).min(v_heading).max(CREEP_MPS);
        let mut w = v * curvature;
        if w.abs() > max_w {
            w = within(w, -max_w, max_w);
            v = (w / curvature).abs().min(v);
        }
        (self.wheel_speeds(v, w), e)
    }

    /// One cycle of a turn in place to `heading_rad` (to look again), `cycles` into it: the
    /// wheel speed targets; once within [`ROTATE_DONE_RAD`] (or after
    /// [`ROTATE_MAX_CYCLES`]) a new sweep begins at `now_us`.
    pub(super) fn rotate(
        &mut self,
        now_us: u64,
        pose: Pose,
        heading_rad: f32,
        cycles: u32,
    ) -> (f32, f32) {
        let e = wrap_angle(heading_rad - pose.heading_rad);
        if e.abs() < ROTATE_DONE_RAD || cycles >= ROTATE_MAX_CYCLES {
            self.mode = Mode::Sweep { since_us: now_us };
            return (0.0, 0.0);
        }
        let target = self.turn_in_place(e);
        self.mode = Mode::Rotate { heading_rad, cycles: cycles + 1 };
        target
    }

    /// A heading error `e_rad` to turn in place by, turned the same way as the last cycle's
    /// if both point nearly behind ([`BEHIND_RAD`] of ±π): where the lookahead point is, the
    /// error crosses ±π with it (its distance changes as a passage comes and goes in view),
    /// and a turn that reverses each time it does never ends (a room's corner on
    /// room-64-64-8: ±3 rad every other cycle, 377 plans in place).
    fn keep_turning_way(&self, e_rad: f32) -> f32 {
        let last = self.follow.heading_error_rad;
        let behind = |e: f32| e.abs() > PI - BEHIND_RAD;
        if behind(e_rad) && behind(last) && e_rad * last < 0.0 {
            e_rad - libm::copysignf(2.0 * PI, e_rad)
        } else {
            e_rad
        }
    }

    /// Wheel speeds turning in place toward a heading error of `e_rad`, within the turn-rate
    /// limit.
    pub(super) fn turn_in_place(&self, e_rad: f32) -> (f32, f32) {
        let max_w = self.cfg.max_turn_rate_rps;
        let w = within(TURN_GAIN * e_rad, -max_w, max_w);
        self.wheel_speeds(0.0, w)
    }

    /// Wheel speeds for (v, ω), scaled down together to the wheel limit.
    pub(super) fn wheel_speeds(&self, v_mps: f32, w_rps: f32) -> (f32, f32) {
        let half = 0.5 * w_rps * self.cfg.wheel_base_m;
        let (l, r) = (v_mps - half, v_mps + half);
        let top = l.abs().max(r.abs());
        let max = self.cfg.max_wheel_speed_mps;
        if top > max && top > 0.0 { (l * max / top, r * max / top) } else { (l, r) }
    }

    /// Limits each wheel's change to `max_accel_mps2 · dt`.
    pub(super) fn limit(&self, target: (f32, f32), dt_s: f32) -> (f32, f32) {
        let step = self.cfg.max_accel_mps2 * dt_s;
        let approach = |from: f32, to: f32| {
            let to = if to.is_finite() { to } else { 0.0 };
            from + within(to - from, -step, step)
        };
        (approach(self.wheels.0, target.0), approach(self.wheels.1, target.1))
    }

    /// Commands the wheels: a stop at the end of the attempt, else `target` within the
    /// acceleration limit over `dt_s`; the speeds commanded go into `report`.
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault (the status is then [`Status::Fault`]).
    pub(super) fn drive<D: Drive>(
        &mut self,
        target: (f32, f32),
        dt_s: f32,
        drive: &mut D,
        report: &mut StepReport,
    ) -> Result<(), Error> {
        if matches!(report.event, Event::Reached | Event::Unreachable) {
            self.wheels = (0.0, 0.0);
            self.drive_result(drive.stop())?;
        } else {
            let limited = self.limit(target, dt_s);
            self.wheels = limited;
            self.drive_result(drive.set_wheel_speeds(limited.0, limited.1))?;
        }
        report.left_mps = self.wheels.0;
        report.right_mps = self.wheels.1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;
    use crate::control::ControlLoop;
    use crate::geometry::Vec2;

    #[test]
    fn wheel_speeds_scale_down_together_and_ramp() {
        let cfg = Config::default();
        let lp = ControlLoop::<16, 16>::new(cfg, Vec2::new(2.0, 0.0)).unwrap();
        // Full speed while turning would overdrive the outer wheel: both scale down.
        let half = 0.5 * 1.0 * cfg.wheel_base_m;
        let (l, r) = lp.wheel_speeds(cfg.max_speed_mps, 1.0);
        assert!((r - cfg.max_wheel_speed_mps).abs() < 1e-6, "{r}");
        let ratio = (cfg.max_speed_mps - half) / (cfg.max_speed_mps + half);
        assert!((l / r - ratio).abs() < 1e-6, "the turn keeps its shape: {l} {r}");
        // From standstill, one period moves each wheel by at most max_accel · dt.
        let (l, r) = lp.limit((0.5, -0.5), cfg.period_s());
        let step = cfg.max_accel_mps2 * cfg.period_s();
        assert!((l - step).abs() < 1e-6 && (r + step).abs() < 1e-6, "{l} {r}");
        assert_eq!(lp.limit((f32::NAN, 0.0), cfg.period_s()), (0.0, 0.0));
    }

    #[test]
    fn a_turn_toward_a_point_behind_keeps_its_way_across_pi() {
        use core::f32::consts::PI;
        let cfg = Config::default();
        let mut lp = ControlLoop::<16, 16>::new(cfg, Vec2::new(2.0, 0.0)).unwrap();
        // Turning left toward a point just left of behind; the point, a little farther along
        // the streamline next cycle, is now just right of behind: the turn goes on left.
        lp.follow.heading_error_rad = 3.08;
        let e = lp.keep_turning_way(-2.9);
        assert!((e - (-2.9 + 2.0 * PI)).abs() < 1e-5, "{e}");
        assert!(lp.turn_in_place(e).1 > 0.0, "still turning left");
        // Once the point is off to the side, the turn takes the short way again.
        assert_eq!(lp.keep_turning_way(-1.5), -1.5);
        // Nothing is kept from a cycle that did not point behind.
        lp.follow.heading_error_rad = 1.0;
        assert_eq!(lp.keep_turning_way(-3.0), -3.0);
    }
}
