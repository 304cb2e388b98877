//! The too-close stop of Step 3's note and the clearance it promises: every wheel command is
//! checked against the echoes near the body before it is sent, the stop fires when the way
//! is shut, and a robot standing inside the padding backs out before it plans.
//!
//! Where it sits in DESIGN.md's flow: in `firmware::control`, between the follower's wheel
//! command (`follow.rs`) and the motors, every cycle, whatever the mode. The paper: "When
//! the movement in the mobile is generated and the sensors detect a very close obstacle
//! (< 1.5δ), stop the mobile, saving the current position as the q_p value and turns to
//! step 1."
//!
//! # What the stop promises
//!
//! Write δ for the body's radius and c* = (`too_close_factor` − 1)·δ for the clearance the stop
//! keeps (0.1 m = 0.5δ with the defaults): an obstacle nearer than 1.5δ to the centre is nearer
//! than c* to the body. Clearance is always the body's: distance from the centre less δ. Against
//! every obstacle the ring has echoed ([`NearEchoes`]: the echo arcs near the body, kept until a
//! later cone sees through them or the robot is [`KEEP_M`](near::KEEP_M) away), the loop sends no
//! wheel command after which it could not stop with
//!
//! 1. **in the way** — anything the command's arc runs into or passes nearer than its floor
//!    below — at least c* from it (the paper's stop at 1.5δ, taken *before* the motion:
//!    the robot brakes at `max_accel_mps2` and stands still at c*, then the stop fires);
//! 2. **beside the path** at least c* from it, unless the path runs between obstacles on both
//!    sides (a passage less than 2(δ + c*) = 3δ wide): there at least half the spare width
//!    less [`PASSAGE_PLAY_M`] (τ = 3 cm, the follower's play), and never less than
//!    [`MIN_CLEARANCE_M`] (2 cm). A corridor 2δ + 0.15 m wide is passed with at least
//!    0.075 − 0.03 = 0.045 m on either side; one narrower than 2δ + 2·(τ + 2 cm) = 0.5 m is
//!    not entered;
//! 3. **already nearer** than that (a start inside the padding, something that moved close):
//!    no closer than it is — the command may only turn, or move away;
//! 4. **turning in place** never changes the clearance (the body is round), so it is always
//!    allowed; the follower turns in place when the way ahead is shut and the path bends
//!    away from it, reversing is checked exactly as driving forward (the ring is all round).
//!
//! The robot's clearance along any path is therefore at least the least of c*, the passage floor
//! and its clearance at the start — to within what the ring can sense: the position of an echo on
//! its arc (the arc is taken whole, sampled every [`ARC_SAMPLES`](near::ARC_SAMPLES)), and the
//! thin unseen wedges between neighbouring cones right at the body (7.8 cm wide for 16 transducers
//! on a 0.2 m ring, closing 1.8 m out), where an obstacle is known only from earlier readings. The
//! check assumes the motors follow a command and brake at least as hard as `max_accel_mps2` (the
//! simulator's plant does).
//!
//! Known weakness: rule 3's floor is taken afresh each cycle from where the robot stands, so
//! against an obstacle the ring places a little too far (a corner), the clearance could
//! ratchet down a few millimetres a cycle. Leaving a 0.6 m corridor round its exit corner once
//! came to 0.056 m against the 0.07 m passage floor; `tests/tests/safety.rs` checks it now
//! keeps the floor.
//!
//! # How it is read
//!
//! Each cycle the wheel target of the mode (`follow.rs`, a turn, a back-out, a stop) becomes
//! the wheel speeds of the next period (the acceleration limit), and the centre's path is
//! integrated for that period and then braking to a stop (`floors.rs`). Each echo gets a
//! floor by rules 1–3, read off the command's arc carried on for a body length beyond the stop
//! (`floors.rs`); the command is kept if the path keeps every floor, else scaled down (same
//! curvature) by bisection to the fastest that does. When even a crawl is refused while
//! following a segment, the robot turns in place toward its path if it bends away, and after
//! [`BLOCKED_CYCLES`] or if it does not, the stop fires: brake, q_p = here, plan again from
//! Step 1 with the stopped segment's q_p penalised and obstacles inflated up to the
//! too-close distance ([`ControlLoop::extra_inflation_m`]).
//!
//! # Backing out
//!
//! A plan is made only outside the padding: a robot whose clearance is below `clearance_margin_m`
//! (inside the δ + margin the planner inflates by) with its near echoes on one side first backs
//! out ([`ControlLoop::escape`], `escape.rs`) — it turns so that its front or its back faces away
//! from them (whichever is nearer) and moves off at [`ESCAPE_MPS`](escape::ESCAPE_MPS), every
//! command checked as above, until its clearance is margin + half a cell, for at most
//! [`ESCAPE_MAX_CYCLES`](escape::ESCAPE_MAX_CYCLES) or until it stops gaining. Between echoes on
//! both sides (a passage) there is nowhere better to go, and it plans from where it stands.
//!
//! # Files
//!
//! - `mod.rs` (this file): the promise, the check of a command ([`ControlLoop::guard`]) and
//!   the too-close stop;
//! - `near.rs`: the echo arcs near the body ([`NearEchoes`]);
//! - `floors.rs`: one command's stop path and the floor each echo sets on it (rules 1–3);
//! - `escape.rs`: backing out of the padding.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. The near echoes are at most
//! [`NEAR_CAPACITY`](near::NEAR_CAPACITY) points; a check integrates at most
//! [`MAX_STOP_STEPS`](floors::MAX_STOP_STEPS) steps, samples at most
//! [`MAX_ARC_STEPS`](floors::MAX_ARC_STEPS) arc points and bisects [`SPEED_BISECTIONS`] times.
#![allow(clippy::doc_markdown)]

mod escape;
mod floors;
mod near;

pub use near::NearEchoes;

use super::devices::{Drive, Hardware, Ranger};
use super::report::{Event, StepReport};
use super::{ControlLoop, Mode};
use crate::config::Config;
use crate::error::Error;
use crate::geometry::{Pose, Vec2, millimetres};
use floors::{Floors, twist};

/// The least clearance ever allowed beside the path, metres (the passage floor's floor).
pub const MIN_CLEARANCE_M: f32 = 0.02;

/// What is kept at c* is kept with this to spare, metres: the sonar places a corner up to
/// about a centimetre too far (its rays straddle it).
pub const SENSE_MARGIN_M: f32 = 0.01;

/// τ: how far off the middle of a passage the follower may be, metres.
pub const PASSAGE_PLAY_M: f32 = 0.03;

/// Bisections of the speed scale of a refused command.
pub const SPEED_BISECTIONS: u32 = 7;

/// A command slower than this is no way on, m/s.
const BLOCKED_MPS: f32 = 0.02;

/// A command the check slows below this share of its speed is tried on other arcs.
const SWERVE_BELOW: f32 = 0.5;

/// Step of curvature between the arcs tried, 1/m.
pub const SWERVE_STEP_PER_M: f32 = 0.8;

/// Arcs tried each way.
pub const SWERVES: u32 = 3;

/// Cycles the follower may turn toward its path with the way ahead shut before the stop
/// fires.
pub const BLOCKED_CYCLES: u32 = 15;

/// A heading error to the lookahead point below this is not turned away in place when the way
/// ahead is shut: the stop fires, radians.
const BLOCKED_TURN_DONE_RAD: f32 = 0.05;

/// Slack of the check for rounding, metres.
const EPS_M: f32 = 1e-3;

/// c*: the body clearance the too-close stop keeps, metres: (`too_close_factor` − 1)·δ, at
/// least [`MIN_CLEARANCE_M`].
pub fn promise_m(cfg: &Config) -> f32 {
    ((cfg.too_close_factor - 1.0) * cfg.robot_radius_m).max(MIN_CLEARANCE_M)
}

/// The guard's state: the near echoes and what the stop and backing out remember.
#[derive(Clone, Debug)]
pub(super) struct Guard {
    /// The echo arcs near the body.
    pub(super) near: NearEchoes,
    /// Cycles in a row the way ahead has been shut while following.
    blocked: u32,
    /// Where the last back-out ended (not again from there).
    escaped_at: Option<Vec2>,
}

impl Guard {
    /// Nothing sensed, nothing blocked.
    pub(super) const fn new() -> Self {
        Self { near: NearEchoes::new(), blocked: 0, escaped_at: None }
    }

    /// Back to "just started" (a new attempt from the start).
    pub(super) fn restart(&mut self) {
        *self = Self::new();
    }
}

/// What the check made of a command.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Verdict {
    /// These wheel targets are safe (the command, or it scaled down).
    Go((f32, f32)),
    /// No way on: even a crawl along the command's arc is refused.
    Shut,
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// The echo points kept near the body, world metres (what the too-close stop keeps
    /// clear of).
    pub fn near_echoes(&self) -> &[Vec2] {
        self.safety.near.points()
    }

    /// Those of [`near_echoes`](Self::near_echoes) another view has confirmed (the planner
    /// marks them in Ω_s).
    pub fn near_confirmed(&self) -> &[Vec2] {
        self.safety.near.confirmed()
    }

    /// The fastest of `target` scaled down (same curvature) whose stop path keeps every
    /// floor, from the robot at `pose` with its wheels as last commanded: the scaled target
    /// and the forward speed it gives next period (`target` itself if it is safe).
    fn fastest(&self, floors: &mut Floors, pose: Pose, target: (f32, f32)) -> ((f32, f32), f32) {
        let cfg = &self.cfg;
        let dt = cfg.period_s();
        let w0 = self.wheels;
        let full = self.limit(target, dt);
        floors.fill(cfg, &self.safety.near, pose, w0, full);
        if floors.admit(cfg, pose, w0, full) {
            return (target, twist(cfg, full).0.abs());
        }
        let (mut lo, mut hi) = (0.0f32, 1.0f32);
        for _ in 0..SPEED_BISECTIONS {
            let mid = 0.5 * (lo + hi);
            let w1 = self.limit((target.0 * mid, target.1 * mid), dt);
            if floors.admit(cfg, pose, w0, w1) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let scaled = (target.0 * lo, target.1 * lo);
        (scaled, twist(cfg, self.limit(scaled, dt)).0.abs())
    }

    /// `target` made safe: [`fastest`](Self::fastest), or, if that cuts the speed below
    /// [`SWERVE_BELOW`] of the wanted, the arc of nearest curvature (steps of
    /// [`SWERVE_STEP_PER_M`], at most [`SWERVES`] each way) that goes faster — the robot
    /// swerves from an echo its path passes too close; [`Verdict::Shut`] if nothing goes
    /// faster than a crawl.
    fn check(&self, pose: Pose, target: (f32, f32)) -> Verdict {
        let cfg = &self.cfg;
        let (want, om) = twist(cfg, target);
        // One list of floors for every command tried: a cycle's stack holds it once.
        let mut floors = Floors::new();
        let (mut best, mut speed) = self.fastest(&mut floors, pose, target);
        if want.abs() > BLOCKED_MPS && speed < SWERVE_BELOW * want.abs() {
            let kappa = om / want;
            'swerve: for j in 1..=SWERVES {
                let mut found = false;
                for sign in [1.0, -1.0] {
                    let k = kappa + sign * j as f32 * SWERVE_STEP_PER_M;
                    let (t, sp) =
                        self.fastest(&mut floors, pose, self.wheel_speeds(want, want * k));
                    if sp > speed + BLOCKED_MPS {
                        (best, speed) = (t, sp);
                        found = true;
                    }
                }
                if found && speed >= SWERVE_BELOW * want.abs() {
                    break 'swerve;
                }
            }
        }
        if want.abs() > BLOCKED_MPS && speed < BLOCKED_MPS {
            let w1 = self.limit(target, cfg.period_s());
            floors.fill(cfg, &self.safety.near, pose, self.wheels, w1);
            if let Some(e) = floors.binding(cfg, pose, self.wheels, w1) {
                log::debug!(
                    "way shut by the echo at ({:.3}, {:.3}): {:.3} m clear now, {:.3} m on the \
                     arc {:.2} m on, kept at {:.3} m",
                    e.at.x,
                    e.at.y,
                    e.now_m,
                    e.pass_m,
                    e.along_m,
                    e.floor_m
                );
            }
            Verdict::Shut
        } else {
            Verdict::Go(best)
        }
    }

    /// Every cycle, after the mode has chosen its wheel `target`: the target made safe (see
    /// the module docs), the turn toward the path while the way ahead is shut, and Step 3's
    /// note — the too-close stop — when it stays shut. Returns the wheel targets to drive.
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault while stopping.
    pub(super) fn guard<R: Ranger, D: Drive, P>(
        &mut self,
        pose: Pose,
        target: (f32, f32),
        hw: &mut Hardware<R, D, P>,
        report: &mut StepReport,
    ) -> Result<(f32, f32), Error> {
        let verdict = self.check(pose, target);
        let following = self.mode == Mode::Follow;
        match verdict {
            Verdict::Go(t) => {
                if following && twist(&self.cfg, t).0.abs() > BLOCKED_MPS {
                    self.safety.blocked = 0;
                }
                return Ok(t);
            }
            Verdict::Shut if following => {}
            Verdict::Shut => {
                if let Mode::Escape { cycles, best_m, stale } = self.mode {
                    self.mode = Mode::Escape { cycles, best_m, stale: stale + 1 };
                }
                return Ok((0.0, 0.0));
            }
        }
        // The way ahead is shut: turn in place toward the lookahead point while that is
        // more than a little off (the path bends away, or the robot stands askew in a
        // passage), for a while.
        let e = self.follow.heading_error_rad;
        if e.abs() > BLOCKED_TURN_DONE_RAD && self.safety.blocked < BLOCKED_CYCLES {
            self.safety.blocked += 1;
            if let Verdict::Go(t) = self.check(pose, self.turn_in_place(e)) {
                return Ok(t);
            }
        }
        self.too_close_stop(pose, hw, report)?;
        Ok((0.0, 0.0))
    }

    /// Step 3's note: stop at once, q_p = here, plan again from Step 1.
    fn too_close_stop<R: Ranger, D: Drive, P>(
        &mut self,
        pose: Pose,
        hw: &mut Hardware<R, D, P>,
        report: &mut StepReport,
    ) -> Result<(), Error> {
        log::warn!(
            "too close at ({}, {}) mm ({} mm clear): stop, q_p = here, sense again",
            millimetres(pose.position.x),
            millimetres(pose.position.y),
            millimetres(self.safety.near.clearance_m(pose.position, self.cfg.robot_radius_m))
        );
        self.safety.blocked = 0;
        // From the stop the robot may back out again (it stands at c*, on the padding's edge).
        self.safety.escaped_at = None;
        self.wheels = (0.0, 0.0);
        self.drive_result(hw.drive.stop())?;
        self.stats.too_close_stops = self.stats.too_close_stops.saturating_add(1);
        // That segment led into something: its q_p is not to be tried again soon.
        if let Some(v) = self.view.as_ref() {
            self.planner.penalise(v.target, &self.cfg);
        }
        self.after_too_close = true;
        self.guidance.last_stop = Some(pose.position);
        self.mode = Mode::Plan;
        report.note(Event::TooClose);
        Ok(())
    }

    /// Inflation the plan after a stop adds on top of δ + margin, metres: up to the
    /// too-close distance, and half a cell; 0 for any other plan.
    pub(super) fn extra_inflation_m(&self) -> f32 {
        if !self.after_too_close {
            return 0.0;
        }
        (self.cfg.too_close_factor * self.cfg.robot_radius_m - self.cfg.inflation_m()).max(0.0)
            + 0.5 * self.cfg.cell_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use crate::testkit::{Seg, hardware, in_room, seg_distance};
    use near::near_of;

    /// Shut, or no faster than a crawl (rule 3 lets a robot already nearer than c* edge on
    /// without coming nearer; the check's rounding slack allows a millimetre a period).
    fn at_most_a_crawl(cfg: &Config, v: Verdict) -> bool {
        match v {
            Verdict::Shut => true,
            Verdict::Go(t) => twist(cfg, t).0.abs() < 0.05,
        }
    }

    #[test]
    fn too_close_stop_fires_below_1_5_delta() {
        // Drive straight at a wall the plan does not know about: appear it after planning.
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (10.0, 10.0), Pose::new(1.0, 5.0, 0.0), Vec2::new(8.0, 5.0));
        let period = cfg.period_us();
        let mut hw = hardware(&world);
        let mut fired = false;
        for i in 0..600u64 {
            if lp.mode == Mode::Follow && world.borrow().walls.len() == 4 {
                // A wall just ahead of the robot, now that it is moving.
                let p = world.borrow().pose.position;
                world
                    .borrow_mut()
                    .walls
                    .push(Seg(p + Vec2::new(0.6, -1.0), p + Vec2::new(0.6, 1.0)));
            }
            let r = lp.step(i * period, &mut hw).unwrap();
            if r.event == Event::TooClose {
                fired = true;
                let w = world.borrow();
                let wall = w.walls.last().unwrap();
                let d = seg_distance(w.pose.position, wall);
                assert!(d < 1.5 * cfg.robot_radius_m + 0.05, "fired at {d} m");
                assert!(d >= 1.5 * cfg.robot_radius_m - 0.01, "fired too late, at {d} m");
                assert_eq!(w.wheels, (0.0, 0.0), "motors stopped at once");
                break;
            }
            world.borrow_mut().advance(cfg.period_s());
        }
        assert!(fired);
        assert_eq!(world.borrow().collisions, 0);
        assert!(world.borrow().min_clearance >= promise_m(&cfg) - 0.01);
        // The next plan (set up in the same cycle, or still to come) keeps the distance.
        assert!(lp.after_too_close || lp.last_plan().is_some_and(|v| v.after_too_close));
    }

    #[test]
    fn the_plan_after_a_stop_keeps_the_too_close_distance() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 5.0)).unwrap();
        assert_eq!(lp.extra_inflation_m(), 0.0);
        lp.after_too_close = true;
        let extra = lp.extra_inflation_m();
        let kept = cfg.inflation_m() + extra;
        assert!(kept >= cfg.too_close_factor * cfg.robot_radius_m, "{kept}");
    }

    #[test]
    fn the_promise_is_half_delta_by_default() {
        assert!((promise_m(&Config::default()) - 0.1).abs() < 1e-6);
    }

    #[test]
    fn a_wall_ahead_is_kept_at_the_promise_and_one_beside_at_the_promise() {
        let cfg = Config::default();
        let lp = ControlLoop::<16, 16>::new(cfg, Vec2::new(5.0, 0.0)).unwrap();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let ahead = [Seg(Vec2::new(0.35, -2.0), Vec2::new(0.35, 2.0))];
        let near = near_of(&cfg, pose, &ahead);
        let v = cfg.max_speed_mps;
        // 0.15 m clear ahead, standing: a start is allowed (one period's acceleration and
        // the braking after it stay within the 0.04 m to spare) ...
        let mut lp = lp;
        lp.safety.near = near;
        assert!(matches!(lp.check(pose, (v, v)), Verdict::Go(_)), "room for a start");
        // ... but at full speed, which could not brake before c*, it brakes.
        lp.wheels = (v, v);
        assert_eq!(lp.check(pose, (v, v)), Verdict::Go((0.0, 0.0)));
        lp.wheels = (0.0, 0.0);
        // At the promise: shut.
        let at = Pose::new(0.05, 0.0, 0.0);
        assert_eq!(lp.check(at, (v, v)), Verdict::Shut);
        // Backing away and turning in place are always fine.
        assert_eq!(lp.check(at, (-0.1, -0.1)), Verdict::Go((-0.1, -0.1)));
        assert_eq!(lp.check(at, (-0.2, 0.2)), Verdict::Go((-0.2, 0.2)));
        // Along a wall 0.3 m to the side (0.1 m clear): on; 0.25 m (0.05 m clear): only away.
        let beside = [Seg(Vec2::new(-3.0, 0.3), Vec2::new(3.0, 0.3))];
        lp.safety.near = near_of(&cfg, pose, &beside);
        assert!(matches!(lp.check(pose, (0.1, 0.1)), Verdict::Go(t) if t.0 > 0.05));
        let close = [Seg(Vec2::new(-3.0, 0.25), Vec2::new(3.0, 0.25))];
        lp.safety.near = near_of(&cfg, pose, &close);
        assert!(at_most_a_crawl(&cfg, lp.check(pose, (0.1, 0.1))), "along it, 0.05 m clear");
        assert!(matches!(lp.check(pose, (0.1, 0.0)), Verdict::Go(_)), "curving away");
    }

    #[test]
    fn a_passage_just_wider_than_the_robot_may_be_driven_down_its_middle() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<16, 16>::new(cfg, Vec2::new(5.0, 0.0)).unwrap();
        // 2δ + 0.15 m wide, the robot in its middle.
        let half = cfg.robot_radius_m + 0.075;
        let walls = [
            Seg(Vec2::new(-3.0, half), Vec2::new(3.0, half)),
            Seg(Vec2::new(-3.0, -half), Vec2::new(3.0, -half)),
        ];
        let pose = Pose::new(0.0, 0.0, 0.0);
        lp.safety.near = near_of(&cfg, pose, &walls);
        assert!(matches!(lp.check(pose, (0.2, 0.2)), Verdict::Go(t) if t.0 > 0.1));
        // 4 cm off the middle (0.035 m from the near wall, the far one beyond c*: no
        // passage), heading on along it: no nearer than it is, so at most a crawl.
        let off = Pose::new(0.0, 0.04, 0.0);
        lp.safety.near = near_of(&cfg, off, &walls);
        assert!(at_most_a_crawl(&cfg, lp.check(off, (0.2, 0.2))));
        // One wall alone at that distance is no passage: in the middle too, no nearer than it
        // is (0.075 m), so at most a crawl.
        lp.safety.near = near_of(&cfg, pose, &walls[..1]);
        assert!(at_most_a_crawl(&cfg, lp.check(pose, (0.2, 0.2))));
    }
}
