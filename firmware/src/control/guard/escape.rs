//! Backing out of the padding before a plan (issue 9, item 5): a robot whose clearance is
//! below `clearance_margin_m` with its near echoes on one side turns its front or its back
//! away from them and moves off slowly, every command checked by the guard, until it stands
//! where the planner's δ + margin inflation leaves its cell free.
//!
//! Where it sits in DESIGN.md's flow: in `firmware::control`, between Step 5's "turn to Step
//! 1" and Step 1 (`Mode::Plan` first asks [`ControlLoop::begin_escape`]); the paper plans
//! only from outside the padding, and says nothing of a start inside it.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; one back-out lasts at most [`ESCAPE_MAX_CYCLES`].
#![allow(clippy::doc_markdown)]

use core::f32::consts::PI;

use super::super::{ControlLoop, Mode};
use crate::config::Config;
use crate::geometry::{Pose, angle_of, distance, unit, within, wrap_angle};

/// Speed of backing out, m/s.
pub const ESCAPE_MPS: f32 = 0.08;

/// Heading error beyond which backing out turns in place first, radians.
const ESCAPE_TURN_RAD: f32 = 0.6;

/// Gain of the turn rate on the heading error while backing out, 1/s.
const ESCAPE_TURN_GAIN: f32 = 2.0;

/// Echoes that push the robot out lie within this of the clearance backing out aims at,
/// metres.
const ESCAPE_REACH_M: f32 = 0.1;

/// Most cycles of one back-out.
pub const ESCAPE_MAX_CYCLES: u32 = 120;

/// Cycles of driving without gaining [`ESCAPE_PROGRESS_M`] after which backing out stops.
const ESCAPE_STALE_CYCLES: u32 = 20;

/// Clearance gained that counts as getting out, metres.
const ESCAPE_PROGRESS_M: f32 = 0.005;

/// The clearance backing out aims at: `clearance_margin_m` and half a cell, metres (the
/// planner's inflation then leaves the robot's cell free).
fn escape_clear_m(cfg: &Config) -> f32 {
    cfg.clearance_margin_m + 0.5 * cfg.cell_m
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// Before a plan: whether the robot at `pose` stands inside the padding with its near
    /// echoes on one side, and so backs out first (the mode becomes [`Mode::Escape`]).
    pub(in crate::control) fn begin_escape(&mut self, pose: Pose) -> bool {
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
    pub(in crate::control) fn escape(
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
            let v = ESCAPE_MPS * crate::geometry::sincos(e).1;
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
}
