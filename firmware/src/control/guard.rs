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
//! Write δ for the body's radius and c* = (`too_close_factor` − 1)·δ for the clearance the
//! stop keeps (0.1 m = 0.5δ with the defaults): an obstacle nearer than 1.5δ to the centre is
//! nearer than c* to the body. Clearance is always the body's: distance from the centre less
//! δ. Against every obstacle the ring has echoed ([`NearEchoes`]: the echo arcs near the
//! body, kept until a later cone sees through them or the robot is [`KEEP_M`] away), the loop
//! sends no wheel command after which it could not stop with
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
//! The robot's clearance along any path is therefore at least the least of c*, the passage
//! floor and its clearance at the start — to within what the ring can sense: the position of
//! an echo on its arc (the arc is taken whole, sampled every [`ARC_SAMPLES`]), and the thin
//! unseen wedges between neighbouring cones right at the body (7.8 cm wide for 16 transducers
//! on a 0.2 m ring, closing 1.8 m out), where an obstacle is known only from earlier
//! readings. The check assumes the motors follow a command and brake at least as hard as
//! `max_accel_mps2` (the simulator's plant does).
//!
//! # How it is read
//!
//! Each cycle the wheel target of the mode (`follow.rs`, a turn, a back-out, a stop) becomes
//! the wheel speeds of the next period (the acceleration limit), and the centre's path is
//! integrated for that period and then braking to a stop ([`stop_path`]). Each echo gets a
//! floor by rules 1–3, read off the command's arc carried on for a body length beyond the stop
//! ([`Floors`]); the command is kept if the path keeps every floor, else scaled down (same
//! curvature) by bisection to the fastest that does. When even a crawl is refused while
//! following a segment, the robot turns in place toward its path if it bends away, and after
//! [`BLOCKED_CYCLES`] or if it does not, the stop fires: brake, q_p = here, plan again from
//! Step 1 with the stopped segment's q_p penalised and obstacles inflated up to the
//! too-close distance ([`ControlLoop::extra_inflation_m`]).
//!
//! # Backing out
//!
//! A plan is made only outside the padding: a robot whose clearance is below
//! `clearance_margin_m` (inside the δ + margin the planner inflates by) with its near echoes
//! on one side first backs out ([`ControlLoop::escape`]) — it turns so that its front or its
//! back faces away from them (whichever is nearer) and moves off at [`ESCAPE_MPS`], every
//! command checked as above, until its clearance is margin + half a cell, for at most
//! [`ESCAPE_MAX_CYCLES`] or until it stops gaining. Between echoes on both sides (a passage)
//! there is nowhere better to go, and it plans from where it stands.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. The near echoes are at most [`NEAR_CAPACITY`] points; a
//! check integrates at most [`MAX_STOP_STEPS`] steps, samples at most [`MAX_ARC_STEPS`] arc
//! points and bisects [`SPEED_BISECTIONS`] times.
#![allow(clippy::doc_markdown)]

use core::f32::consts::PI;

use super::devices::{Drive, Hardware, Ranger};
use super::report::{Event, StepReport};
use super::{ControlLoop, Mode};
use crate::config::Config;
use crate::drivers::sonar::Reading;
use crate::error::Error;
use crate::geometry::{Pose, Vec2, angle_of, distance, norm, unit, within, wrap_angle};
use crate::sensing::Scan;

/// Most echo points kept near the body.
pub const NEAR_CAPACITY: usize = 96;

/// Points each echo arc is sampled at, edges included.
pub const ARC_SAMPLES: usize = 5;

/// Echo points farther than this from the robot are forgotten, metres.
pub const KEEP_M: f32 = 1.0;

/// A new echo point this near a kept one is not kept again, metres.
const DEDUPE_M: f32 = 0.02;

/// A kept point this much nearer than a later reading of a cone it lies in is seen through
/// (forgotten), metres: a reading of the same wall again does not clear it.
const CLEAR_TOL_M: f32 = 0.03;

/// A later arc this near a kept point passes through it (confirms it), metres.
pub const CONFIRM_TOL_M: f32 = 0.03;

/// The least clearance ever allowed beside the path, metres (the passage floor's floor).
pub const MIN_CLEARANCE_M: f32 = 0.02;

/// What is kept at c* is kept with this to spare, metres: the sonar places a corner up to
/// about a centimetre too far (its rays straddle it).
pub const SENSE_MARGIN_M: f32 = 0.01;

/// τ: how far off the middle of a passage the follower may be, metres.
pub const PASSAGE_PLAY_M: f32 = 0.03;

/// Echoes on opposite sides of the path make a passage if their nearest approaches are this
/// near each other along it, metres.
const PASSAGE_WINDOW_M: f32 = 0.2;

/// Time step of the stop path, seconds.
const STOP_STEP_S: f32 = 0.025;

/// Most steps of one stop path (the period and the braking after it).
pub const MAX_STOP_STEPS: usize = 48;

/// Spacing of the points of the command's arc the floors are read from, metres.
const ARC_STEP_M: f32 = 0.025;

/// Most points of that arc.
pub const MAX_ARC_STEPS: usize = 40;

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

/// Echoes this far behind the robot count for the middle of a passage, metres.
pub const CENTRE_BEHIND_M: f32 = 0.1;

/// Echoes this far ahead of the robot count for the middle of a passage, metres.
pub const CENTRE_AHEAD_M: f32 = 0.3;

/// Most the follower steers off its streamline toward the middle of a passage, metres.
pub const CENTRE_MAX_M: f32 = 0.1;

/// Speed of backing out, m/s.
pub const ESCAPE_MPS: f32 = 0.08;

/// Heading error beyond which backing out turns in place first, radians.
const ESCAPE_TURN_RAD: f32 = 0.6;

/// Gain of the turn rate on the heading error while backing out, 1/s.
const ESCAPE_TURN_GAIN: f32 = 2.0;

/// Near echoes are on one side when their pushes (each away from its echo, weighted by how
/// deep it is in the reach) add up to at least this share of their weights.
const ESCAPE_BALANCE: f32 = 0.4;

/// Echoes that push the robot out lie within this of the clearance backing out aims at,
/// metres.
const ESCAPE_REACH_M: f32 = 0.1;

/// Most cycles of one back-out.
pub const ESCAPE_MAX_CYCLES: u32 = 120;

/// Cycles of driving without gaining [`ESCAPE_PROGRESS_M`] after which backing out stops.
const ESCAPE_STALE_CYCLES: u32 = 20;

/// Clearance gained that counts as getting out, metres.
const ESCAPE_PROGRESS_M: f32 = 0.005;

/// The echo arcs near the body: what the clearance check and backing out read.
///
/// Every reading of the ring comes in ([`NearEchoes::note`]), and sees through the kept points
/// it shows free; then its arc is sampled into points. An arc says only "something somewhere
/// on here", and most of a wide arc is nothing (beside a door jamb, it lies across the door),
/// so a point is *tentative* until a later arc from another transducer or another place passes
/// through it (within [`CONFIRM_TOL_M`]): a tentative point is seen through by a cone as the
/// planner draws it (from the robot's centre, [`crate::sensing`]), a confirmed one only by a
/// cone that really covers it (from its transducer). So an obstacle that slips into the unseen
/// wedge between two cones right at the body is still known, while the empty parts of arcs
/// fade as soon as another view sees past them. Points stay while the robot is within
/// [`KEEP_M`] of them.
#[derive(Clone, Debug)]
pub struct NearEchoes {
    points: heapless::Vec<Vec2, NEAR_CAPACITY>,
    marks: heapless::Vec<Mark, NEAR_CAPACITY>,
}

/// Where a kept point came from, and whether another view has heard it since.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Mark {
    /// Where the robot stood when the reading that made it was fired, world metres.
    from: Vec2,
    /// The transducer that heard it (u8 keeps the list small; rings have far fewer).
    k: u8,
    /// Whether an arc from another transducer or another place has passed through it.
    confirmed: bool,
}

impl Default for NearEchoes {
    fn default() -> Self {
        Self::new()
    }
}

impl NearEchoes {
    /// No echo kept.
    pub const fn new() -> Self {
        Self { points: heapless::Vec::new(), marks: heapless::Vec::new() }
    }

    /// The points kept, world metres.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// The kept points another view has confirmed, world metres: the ones the planner marks
    /// in Ω_s whatever its free sectors drew over them.
    pub fn confirmed(&self) -> &[Vec2] {
        let n = self.marks.iter().take_while(|m| m.confirmed).count();
        self.points.get(..n).unwrap_or(&[])
    }

    /// Puts the confirmed points first (both lists in step).
    fn partition(&mut self) {
        let mut front = 0;
        for i in 0..self.marks.len() {
            if self.marks.get(i).is_some_and(|m| m.confirmed) {
                self.marks.swap(front, i);
                self.points.swap(front, i);
                front += 1;
            }
        }
    }

    /// Takes transducer `k`'s latest reading of `scan`: it confirms the kept points its arc
    /// passes through and sees through those its cone shows free (see the type's docs), its
    /// arc is added, and points beyond [`KEEP_M`] are dropped.
    pub fn note<const N: usize>(&mut self, scan: &Scan<N>, k: usize) {
        let (Some(s), Some(o), Some(axis)) = (scan.sample(k), scan.origin(k), scan.axis_rad(k))
        else {
            return;
        };
        let free_m = match s.reading {
            Reading::Range(r) => r,
            Reading::NoEcho => scan.range_m(),
            Reading::Invalid => return,
        };
        let echo = s.reading.range_m();
        let at = s.pose.position;
        let half = scan.half_beam_rad();
        let cos_half = libm::cosf(half);
        let u = unit(axis);
        let mount = scan.mount_radius_m();
        let mut kept = 0;
        for i in 0..self.points.len() {
            let (Some(&q), Some(&m)) = (self.points.get(i), self.marks.get(i)) else { break };
            // In the transducer's own cone (from its face), and in the cone as drawn from the
            // robot's centre.
            let v = q - o;
            let d = norm(v);
            let in_cone = v.dot(&u) >= cos_half * d;
            let c = q - at;
            let dc = norm(c);
            let in_drawn = c.dot(&u) >= cos_half * dc;
            let mut m = m;
            let other_view = usize::from(m.k) != k || distance(m.from, at) >= DEDUPE_M;
            if echo.is_some_and(|r| in_cone && (d - r).abs() <= CONFIRM_TOL_M) && other_view {
                m.confirmed = true;
            }
            let seen_through = (in_cone && d < free_m - CLEAR_TOL_M)
                || (!m.confirmed && in_drawn && dc < free_m + mount - CLEAR_TOL_M);
            if distance(q, at) > KEEP_M || seen_through {
                continue;
            }
            if let (Some(pq), Some(pm)) = (self.points.get_mut(kept), self.marks.get_mut(kept)) {
                *pq = q;
                *pm = m;
            }
            kept += 1;
        }
        self.points.truncate(kept);
        self.marks.truncate(kept);
        self.partition();
        let Some(r) = echo else { return };
        let mark = Mark { from: at, k: u8::try_from(k).unwrap_or(u8::MAX), confirmed: false };
        for i in 0..ARC_SAMPLES {
            let a = axis - half + 2.0 * half * (i as f32 / (ARC_SAMPLES - 1) as f32);
            let e = o + unit(a) * r;
            let d = distance(e, at);
            if d.is_nan() || d > KEEP_M || self.points.iter().any(|q| distance(*q, e) < DEDUPE_M) {
                continue;
            }
            if self.points.len() < NEAR_CAPACITY {
                let _ = self.points.push(e);
                let _ = self.marks.push(mark);
                continue;
            }
            // Full: the new point replaces the farthest, if that is farther.
            let mut far = (0, d);
            for (j, q) in self.points.iter().enumerate() {
                let dq = distance(*q, at);
                if dq > far.1 {
                    far = (j, dq);
                }
            }
            if far.1 > d {
                if let (Some(pq), Some(pm)) =
                    (self.points.get_mut(far.0), self.marks.get_mut(far.0))
                {
                    *pq = e;
                    *pm = mark;
                }
                self.partition();
            }
        }
    }

    /// The body's clearance at `p` for a body of radius `body_m`: the distance to the
    /// nearest kept echo less `body_m` (∞ with none).
    pub fn clearance_m(&self, p: Vec2, body_m: f32) -> f32 {
        self.points.iter().map(|q| distance(*q, p)).fold(f32::INFINITY, f32::min) - body_m
    }

    /// How far left (negative: right) of `pose` the middle of a passage it stands in lies,
    /// metres: from the echoes beside it (from [`CENTRE_BEHIND_M`] behind to
    /// [`CENTRE_AHEAD_M`] ahead), if those on its left and right are less than `width_m`
    /// apart; at most [`CENTRE_MAX_M`] either way.
    pub fn passage_offset_m(&self, pose: Pose, width_m: f32) -> Option<f32> {
        let fwd = unit(pose.heading_rad);
        let (mut left, mut right) = (f32::INFINITY, f32::INFINITY);
        for q in &self.points {
            let d = *q - pose.position;
            let x = d.dot(&fwd);
            if !(-CENTRE_BEHIND_M..=CENTRE_AHEAD_M).contains(&x) {
                continue;
            }
            let y = fwd.x * d.y - fwd.y * d.x;
            if y > 0.0 {
                left = left.min(y);
            } else {
                right = right.min(-y);
            }
        }
        (left + right < width_m).then(|| within(0.5 * (left - right), -CENTRE_MAX_M, CENTRE_MAX_M))
    }

    /// Which way out of the echoes within `reach_m` of `p`: the sum of pushes away from each,
    /// weighted by how deep it lies in the reach, as a unit vector — `None` with no echo in
    /// reach or when they push about as much one way as the other (a passage).
    pub fn way_out(&self, p: Vec2, reach_m: f32) -> Option<Vec2> {
        let mut push = Vec2::zeros();
        let mut weight = 0.0;
        for q in &self.points {
            let d = distance(*q, p);
            if d >= reach_m || d <= 1e-6 {
                continue;
            }
            let w = reach_m - d;
            push += (p - *q) * (w / d);
            weight += w;
        }
        let n = norm(push);
        (weight > 0.0 && n >= ESCAPE_BALANCE * weight).then(|| push / n)
    }
}

/// c*: the body clearance the too-close stop keeps, metres: (`too_close_factor` − 1)·δ, at
/// least [`MIN_CLEARANCE_M`].
pub fn promise_m(cfg: &Config) -> f32 {
    ((cfg.too_close_factor - 1.0) * cfg.robot_radius_m).max(MIN_CLEARANCE_M)
}

/// The clearance backing out aims at: `clearance_margin_m` and half a cell, metres (the
/// planner's inflation then leaves the robot's cell free).
fn escape_clear_m(cfg: &Config) -> f32 {
    cfg.clearance_margin_m + 0.5 * cfg.cell_m
}

/// (v, ω) of wheel speeds `w`.
fn twist(cfg: &Config, w: (f32, f32)) -> (f32, f32) {
    (0.5 * (w.0 + w.1), (w.1 - w.0) / cfg.wheel_base_m)
}

/// The pose after moving `v_mps`, `w_rps` for `dt_s` (midpoint heading).
fn advance(p: Pose, v_mps: f32, w_rps: f32, dt_s: f32) -> Pose {
    let mid = p.heading_rad + 0.5 * w_rps * dt_s;
    Pose {
        position: p.position + unit(mid) * (v_mps * dt_s),
        heading_rad: p.heading_rad + w_rps * dt_s,
    }
}

/// The centre's path if the wheels, now at `w0`, are commanded `w1` for one period and then
/// braked to a stop at `max_accel_mps2`: `visit` sees each point (the start first) and may
/// end the walk by returning false; returns whether it never did.
fn stop_path(
    cfg: &Config,
    pose: Pose,
    w0: (f32, f32),
    w1: (f32, f32),
    mut visit: impl FnMut(Vec2) -> bool,
) -> bool {
    if !visit(pose.position) {
        return false;
    }
    let period = cfg.period_s();
    let per = libm::ceilf(period / STOP_STEP_S).max(1.0);
    let h = period / per;
    let first = if per.is_finite() { per as usize } else { 1 };
    let brake = cfg.max_accel_mps2 * h;
    let mut at = pose;
    let mut w = w0;
    for i in 0..MAX_STOP_STEPS {
        let next = if i < first {
            // The period: the speeds ramp from w0 to w1.
            let f = (i + 1) as f32 / first as f32;
            (w0.0 + (w1.0 - w0.0) * f, w0.1 + (w1.1 - w0.1) * f)
        } else {
            (w.0 - within(w.0, -brake, brake), w.1 - within(w.1, -brake, brake))
        };
        let (v, om) = twist(cfg, (0.5 * (w.0 + next.0), 0.5 * (w.1 + next.1)));
        at = advance(at, v, om, h);
        w = next;
        if !visit(at.position) {
            return false;
        }
        if i + 1 >= first && w.0 == 0.0 && w.1 == 0.0 {
            break;
        }
    }
    true
}

/// Longest stop path of a command `w1` from `w0`, metres (an upper bound).
fn stop_reach_m(cfg: &Config, w0: (f32, f32), w1: (f32, f32)) -> f32 {
    let top = w0.0.abs().max(w0.1.abs()).max(w1.0.abs()).max(w1.1.abs());
    let end = w1.0.abs().max(w1.1.abs());
    top * cfg.period_s() + end * end / (2.0 * cfg.max_accel_mps2) + EPS_M
}

/// The floor of every echo near the robot for one command (rules 1–3 of the module docs):
/// the echoes the command could come within c* of, each with the clearance its stop path
/// must keep.
struct Floors {
    passes: heapless::Vec<Pass, NEAR_CAPACITY>,
}

/// One echo as the command's arc passes it.
#[derive(Clone, Copy)]
struct Pass {
    /// The echo.
    at: Vec2,
    /// Its clearance from here, metres.
    now_m: f32,
    /// Its clearance from the arc, metres.
    pass_m: f32,
    /// How far along the arc it is nearest, metres.
    along_m: f32,
    /// Which side of the arc it lies on (+1 left, −1 right, 0 on it).
    side: f32,
    /// The clearance the stop path must keep from it, metres.
    floor_m: f32,
}

impl Floors {
    /// The floors of `near`'s echoes for the command `w1` (from `w0`) at `pose`, read off
    /// the arc of `w1` (of `w0` if `w1` hardly moves).
    fn of(cfg: &Config, near: &NearEchoes, pose: Pose, w0: (f32, f32), w1: (f32, f32)) -> Self {
        let body = cfg.robot_radius_m;
        let promise = promise_m(cfg);
        // What the rules keep at c*, they keep with the sonar's error at corners to spare.
        let guarded = promise + SENSE_MARGIN_M;
        let reach = stop_reach_m(cfg, w0, w1);
        let p = pose.position;
        // The arc: the command's (v, ω) as far as the longest stop, then straight on for the
        // passage window (the follower straightens out; a tight turn carried on would run into
        // the wall of any passage), for rules 1 and 2.
        let (mut v, mut om) = twist(cfg, w1);
        if v.abs() < 1e-3 {
            (v, om) = twist(cfg, w0);
        }
        let steps = if v.abs() < 1e-3 {
            0
        } else {
            crate::geometry::steps_along(reach + PASSAGE_WINDOW_M, ARC_STEP_M, MAX_ARC_STEPS)
        };
        let (dir, per_m) = (if v < 0.0 { -1.0 } else { 1.0 }, om / v.abs().max(1e-3));
        let mut passes: heapless::Vec<Pass, NEAR_CAPACITY> = heapless::Vec::new();
        for &e in near.points() {
            let now_m = distance(e, p) - body;
            // Out of reach of any stop path at c*: no floor to keep.
            if now_m - reach > guarded {
                continue;
            }
            let side = side_of(unit(pose.heading_rad) * dir, e - p);
            let _ = passes.push(Pass {
                at: e,
                now_m,
                pass_m: now_m,
                along_m: 0.0,
                side,
                floor_m: guarded,
            });
        }
        // Walk the arc once, each echo keeping its nearest approach.
        let mut at = pose;
        for i in 1..=steps {
            let turning = (i as f32 - 0.5) * ARC_STEP_M < reach;
            at = advance(at, dir, if turning { per_m } else { 0.0 }, ARC_STEP_M);
            let t = unit(at.heading_rad) * dir;
            for e in passes.iter_mut() {
                let d = distance(e.at, at.position) - body;
                if d < e.pass_m {
                    e.pass_m = d;
                    e.along_m = i as f32 * ARC_STEP_M;
                    e.side = side_of(t, e.at - at.position);
                }
            }
        }
        let mut floors = [guarded; NEAR_CAPACITY];
        for (e, floor) in passes.iter().zip(floors.iter_mut()) {
            // Rule 2: a passage floor between echoes on both sides, else c*.
            let mut kept = guarded;
            if e.pass_m < promise {
                let other = passes
                    .iter()
                    .filter(|o| {
                        o.side * e.side < 0.0
                            && o.pass_m >= 0.0
                            && (o.along_m - e.along_m).abs() <= PASSAGE_WINDOW_M
                    })
                    .map(|o| o.pass_m)
                    .fold(f32::INFINITY, f32::min);
                if other < promise {
                    let half_gap = 0.5 * (e.pass_m + other);
                    kept = within(half_gap - PASSAGE_PLAY_M, 0.0, promise);
                }
            }
            // Rule 1: what the arc runs into is in the way, kept at c* even in a passage (what
            // it passes nearer than c* outside one is kept at c* by rule 2); rule 3: never
            // nearer than it is now.
            if e.pass_m < 0.0 {
                kept = guarded;
            }
            *floor = kept.min(e.now_m);
        }
        for (e, floor) in passes.iter_mut().zip(floors.iter()) {
            e.floor_m = *floor;
        }
        Self { passes }
    }

    /// The first echo whose floor the stop path of `w1` from `w0` breaks, if any (for the
    /// log).
    fn binding(&self, cfg: &Config, pose: Pose, w0: (f32, f32), w1: (f32, f32)) -> Option<Pass> {
        let body = cfg.robot_radius_m;
        let mut found = None;
        stop_path(cfg, pose, w0, w1, |x| {
            found = self.passes.iter().find(|e| distance(e.at, x) - body < e.floor_m - EPS_M);
            found.is_none()
        });
        found.copied()
    }

    /// Whether the stop path of `w1` from `w0` keeps every floor.
    fn admit(&self, cfg: &Config, pose: Pose, w0: (f32, f32), w1: (f32, f32)) -> bool {
        if self.passes.is_empty() {
            return true;
        }
        let body = cfg.robot_radius_m;
        stop_path(cfg, pose, w0, w1, |x| {
            self.passes.iter().all(|e| distance(e.at, x) - body >= e.floor_m - EPS_M)
        })
    }
}

/// +1 if `d` lies left of the direction `t`, −1 right, 0 on it.
fn side_of(t: Vec2, d: Vec2) -> f32 {
    let c = t.x * d.y - t.y * d.x;
    if c > 0.0 {
        1.0
    } else if c < 0.0 {
        -1.0
    } else {
        0.0
    }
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
    fn fastest(&self, pose: Pose, target: (f32, f32)) -> ((f32, f32), f32) {
        let cfg = &self.cfg;
        let dt = cfg.period_s();
        let w0 = self.wheels;
        let full = self.limit(target, dt);
        let floors = Floors::of(cfg, &self.safety.near, pose, w0, full);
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
        let (mut best, mut speed) = self.fastest(pose, target);
        if want.abs() > BLOCKED_MPS && speed < SWERVE_BELOW * want.abs() {
            let kappa = om / want;
            'swerve: for j in 1..=SWERVES {
                let mut found = false;
                for sign in [1.0, -1.0] {
                    let k = kappa + sign * j as f32 * SWERVE_STEP_PER_M;
                    let (t, sp) = self.fastest(pose, self.wheel_speeds(want, want * k));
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
            let floors = Floors::of(cfg, &self.safety.near, pose, self.wheels, w1);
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
            "too close at ({:.2}, {:.2}) ({:.3} m clear): stop, q_p = here, sense again",
            pose.position.x,
            pose.position.y,
            self.safety.near.clearance_m(pose.position, self.cfg.robot_radius_m)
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

    /// Before a plan: whether the robot at `pose` stands inside the padding with its near
    /// echoes on one side, and so backs out first (the mode becomes [`Mode::Escape`]).
    pub(super) fn begin_escape(&mut self, pose: Pose) -> bool {
        let (cfg, p) = (&self.cfg, pose.position);
        if self.safety.escaped_at.is_some_and(|q| distance(q, p) < cfg.min_segment_m) {
            return false;
        }
        let clear = self.safety.near.clearance_m(p, cfg.robot_radius_m);
        let reach = cfg.robot_radius_m + escape_clear_m(cfg) + ESCAPE_REACH_M;
        if clear.is_nan()
            || clear >= cfg.clearance_margin_m
            || self.safety.near.way_out(p, reach).is_none()
        {
            return false;
        }
        log::info!(
            "inside the padding at ({:.2}, {:.2}) ({:.3} m clear): backing out",
            p.x,
            p.y,
            clear
        );
        self.mode = Mode::Escape { cycles: 0, best_m: clear, stale: 0 };
        true
    }

    /// One cycle of backing out of the padding, `cycles` into it, the best clearance so far
    /// `best_m`, `stale` cycles of driving without gaining: the wheel targets. Ends (the mode
    /// becomes [`Mode::Plan`]) once clear, stalled, or after [`ESCAPE_MAX_CYCLES`].
    pub(super) fn escape(
        &mut self,
        pose: Pose,
        cycles: u32,
        best_m: f32,
        stale: u32,
    ) -> (f32, f32) {
        let cfg = self.cfg;
        let p = pose.position;
        let clear = self.safety.near.clearance_m(p, cfg.robot_radius_m);
        let aim = escape_clear_m(&cfg);
        let out = self.safety.near.way_out(p, cfg.robot_radius_m + aim + ESCAPE_REACH_M);
        let Some(u) = out
            .filter(|_| clear < aim && cycles < ESCAPE_MAX_CYCLES && stale < ESCAPE_STALE_CYCLES)
        else {
            log::info!(
                "backed out to ({:.2}, {:.2}) in {} cycles: {:.3} m clear",
                p.x,
                p.y,
                cycles,
                clear
            );
            self.safety.escaped_at = Some(p);
            self.mode = Mode::Plan;
            return (0.0, 0.0);
        };
        // Front or back, whichever faces the way out the better.
        let back = u.dot(&unit(pose.heading_rad)) < 0.0;
        let facing = if back { pose.heading_rad + PI } else { pose.heading_rad };
        let e = wrap_angle(angle_of(u) - facing);
        let driving = e.abs() <= ESCAPE_TURN_RAD;
        let target = if driving {
            let max_w = cfg.max_turn_rate_rps;
            let w = within(ESCAPE_TURN_GAIN * e, -max_w, max_w);
            let v = ESCAPE_MPS * libm::cosf(e);
            self.wheel_speeds(if back { -v } else { v }, w)
        } else {
            self.turn_in_place(e)
        };
        let (best_m, stale) = if clear > best_m + ESCAPE_PROGRESS_M {
            (clear, 0)
        } else {
            (best_m, stale + u32::from(driving))
        };
        self.mode = Mode::Escape { cycles: cycles + 1, best_m, stale };
        target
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
    use crate::testkit::{Seg, hardware, in_room, scan_of, seg_distance};

    /// The near echoes of a full scan of `walls` from `pose`.
    fn near_of(cfg: &Config, pose: Pose, walls: &[Seg]) -> NearEchoes {
        let scan = scan_of(cfg, pose, walls);
        let mut near = NearEchoes::new();
        for k in 0..scan.len() {
            near.note(&scan, k);
        }
        near
    }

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
    fn near_echoes_are_seen_through_and_kept_in_the_wedges() {
        let cfg = Config::default();
        // A post 0.5 m ahead.
        let post = crate::testkit::boxed(Vec2::new(0.5, -0.03), Vec2::new(0.56, 0.03));
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut near = near_of(&cfg, pose, &post);
        assert!((near.clearance_m(pose.position, 0.2) - 0.3).abs() < 0.01);
        // The post is taken away: the cone that saw it sees through it.
        let scan = scan_of(&cfg, pose, &[]);
        near.note(&scan, 0);
        assert!(near.points().is_empty(), "{:?}", near.points());
        // Seen from two places (so confirmed), then turned so it lies between two cones:
        // still known.
        let mut near = near_of(&cfg, pose, &post);
        let moved = Pose::new(0.03, 0.0, 0.0);
        let scan = scan_of(&cfg, moved, &post);
        for k in 0..scan.len() {
            near.note(&scan, k);
        }
        assert!(!near.confirmed().is_empty(), "a second view confirms the post");
        let turned = Pose::new(0.0, 0.0, PI / 16.0);
        let scan = scan_of(&cfg, turned, &post);
        for k in 0..scan.len() {
            near.note(&scan, k);
        }
        assert!(near.clearance_m(pose.position, 0.2) < 0.31);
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

    #[test]
    fn the_stop_path_brakes_within_the_acceleration_limit() {
        let cfg = Config::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut end = Vec2::zeros();
        let v = cfg.max_speed_mps;
        assert!(stop_path(&cfg, pose, (v, v), (v, v), |x| {
            end = x;
            true
        }));
        let expect = v * cfg.period_s() + v * v / (2.0 * cfg.max_accel_mps2);
        assert!((end.x - expect).abs() < 0.02, "{} vs {expect}", end.x);
        assert!(end.x <= stop_reach_m(&cfg, (v, v), (v, v)));
    }

    #[test]
    fn the_way_out_is_away_from_one_side_and_none_between_two() {
        let cfg = Config::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let wall = [Seg(Vec2::new(0.25, -2.0), Vec2::new(0.25, 2.0))];
        let near = near_of(&cfg, pose, &wall);
        let u = near.way_out(pose.position, 0.45).unwrap();
        assert!(u.x < -0.9, "{u:?}");
        let both = [wall[0], Seg(Vec2::new(-0.25, -2.0), Vec2::new(-0.25, 2.0))];
        let near = near_of(&cfg, pose, &both);
        assert_eq!(near.way_out(pose.position, 0.45), None);
    }
}
