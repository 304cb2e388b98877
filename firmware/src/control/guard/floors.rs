//! The guard's check of one wheel command (rules 1–3 of `guard/mod.rs`): the centre's stop
//! path for the next period and braking after it, and the clearance floor each near echo
//! sets on it.
//!
//! Where it sits in DESIGN.md's flow: called by the guard (`guard/mod.rs`) every cycle, on
//! the command of whatever mode chose it. Step 3's note of the paper, taken before the motion.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates: a stop path has at most [`MAX_STOP_STEPS`] steps, an
//! arc at most [`MAX_ARC_STEPS`] points.
#![allow(clippy::doc_markdown)]

use super::near::{NEAR_CAPACITY, NearEchoes};
use super::{EPS_M, PASSAGE_PLAY_M, SENSE_MARGIN_M, promise_m};
use crate::config::Config;
use crate::geometry::{Pose, Vec2, distance, unit, within};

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

/// (v, ω) of wheel speeds `w`.
pub(super) fn twist(cfg: &Config, w: (f32, f32)) -> (f32, f32) {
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
pub(super) struct Floors {
    passes: heapless::Vec<Pass, NEAR_CAPACITY>,
}

/// One echo as the command's arc passes it.
#[derive(Clone, Copy)]
pub(super) struct Pass {
    /// The echo.
    pub(super) at: Vec2,
    /// Its clearance from here, metres.
    pub(super) now_m: f32,
    /// Its clearance from the arc, metres.
    pub(super) pass_m: f32,
    /// How far along the arc it is nearest, metres.
    pub(super) along_m: f32,
    /// Which side of the arc it lies on (+1 left, −1 right, 0 on it).
    pub(super) side: f32,
    /// The clearance the stop path must keep from it, metres.
    pub(super) floor_m: f32,
}

impl Floors {
    /// No floors yet: the scratch [`fill`](Self::fill) writes into (one per check, so a
    /// cycle's stack holds a single list).
    pub(super) const fn new() -> Self {
        Self { passes: heapless::Vec::new() }
    }

    /// The floors of `near`'s echoes for the command `w1` (from `w0`) at `pose`, read off
    /// the arc of `w1` (of `w0` if `w1` hardly moves), in place of what was there.
    pub(super) fn fill(
        &mut self,
        cfg: &Config,
        near: &NearEchoes,
        pose: Pose,
        w0: (f32, f32),
        w1: (f32, f32),
    ) {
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
        let passes = &mut self.passes;
        passes.clear();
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
        for i in 0..passes.len() {
            let Some(&e) = passes.get(i) else { break };
            let kept = kept_m(passes, &e, promise, guarded);
            // Rule 3: never nearer than it is now. Rule 2 reads the others' passes, not
            // their floors, so each is set in place.
            if let Some(e) = passes.get_mut(i) {
                e.floor_m = kept.min(e.now_m);
            }
        }
    }

    /// The first echo whose floor the stop path of `w1` from `w0` breaks, if any (for the
    /// log).
    pub(super) fn binding(
        &self,
        cfg: &Config,
        pose: Pose,
        w0: (f32, f32),
        w1: (f32, f32),
    ) -> Option<Pass> {
        let body = cfg.robot_radius_m;
        let mut found = None;
        stop_path(cfg, pose, w0, w1, |x| {
            found = self.passes.iter().find(|e| distance(e.at, x) - body < e.floor_m - EPS_M);
            found.is_none()
        });
        found.copied()
    }

    /// Whether the stop path of `w1` from `w0` keeps every floor.
    pub(super) fn admit(&self, cfg: &Config, pose: Pose, w0: (f32, f32), w1: (f32, f32)) -> bool {
        if self.passes.is_empty() {
            return true;
        }
        let body = cfg.robot_radius_m;
        stop_path(cfg, pose, w0, w1, |x| {
            self.passes.iter().all(|e| distance(e.at, x) - body >= e.floor_m - EPS_M)
        })
    }
}

/// The clearance echo `e` among `passes` is kept at on the stop path (before rule 3): a
/// passage floor between echoes on both sides (rule 2), else c* with the sensing margin
/// (`guarded`), and that also for what the arc runs into (rule 1).
fn kept_m(passes: &[Pass], e: &Pass, promise: f32, guarded: f32) -> f32 {
    // Rule 1: what the arc runs into is in the way, kept at c* even in a passage (what it
    // passes nearer than c* outside one is kept at c* by rule 2).
    if e.pass_m < 0.0 || e.pass_m >= promise {
        return guarded;
    }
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
        within(half_gap - PASSAGE_PLAY_M, 0.0, promise)
    } else {
        guarded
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
