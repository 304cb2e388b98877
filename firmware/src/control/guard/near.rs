//! The echo arcs near the body that the too-close stop and backing out read
//! ([`NearEchoes`]): every reading of the ring comes in, sees through what it shows free and
//! leaves its arc; a second view confirms a point.
//!
//! Where it sits in DESIGN.md's flow: fed in `firmware::control`'s sensing step with each
//! reading as it arrives; read by the guard's check (`guard/floors.rs`), by backing out
//! (`guard/escape.rs`), by the follower (the middle of a passage) and by the planner (the
//! confirmed points are obstacles in Ω_s, Step 1).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates: at most [`NEAR_CAPACITY`] points, each arc sampled at
//! [`ARC_SAMPLES`] points.
#![allow(clippy::doc_markdown)]

use crate::drivers::sonar::Reading;
use crate::geometry::{
    Pose, Vec2, at_least_apart, centimetres, closer_than, distance, farther_than, fmin, norm,
    sincos, unit, within, within_distance,
};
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

/// Echoes this far behind the robot count for the middle of a passage, metres.
pub const CENTRE_BEHIND_M: f32 = 0.1;

/// Echoes this far ahead of the robot count for the middle of a passage, metres.
pub const CENTRE_AHEAD_M: f32 = 0.3;

/// Most the follower steers off its streamline toward the middle of a passage, metres.
pub const CENTRE_MAX_M: f32 = 0.1;

/// Near echoes are on one side when their pushes (each away from its echo, weighted by how
/// deep it is in the reach) add up to at least this share of their weights.
const ESCAPE_BALANCE: f32 = 0.4;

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
    /// Where the robot stood when the reading that made it was fired, world centimetres
    /// (6 bytes a mark instead of 12: the list holds more echoes; beyond ±327 m the "another
    /// place" test only weakens).
    from_cm: [i16; 2],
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
                swap_forward(&mut self.marks, front, i);
                swap_forward(&mut self.points, front, i);
                front += 1;
            }
        }
    }

    /// Takes transducer `k`'s latest reading of `scan`: it confirms the kept points its arc
    /// passes through and sees through those its cone shows free (see the type's docs), its
    /// arc is added, and points beyond [`KEEP_M`] are dropped.
    pub fn note<const N: usize>(&mut self, scan: &Scan<N>, k: usize) {
        let (Some(s), Some(o), Some(axis), Some(u)) =
            (scan.sample(k), scan.origin(k), scan.axis_rad(k), scan.axis_dir(k))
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
        let cos_half = scan.half_angle().map_or_else(|| sincos(half).1, |h| h.cos());
        let mount = scan.mount_radius_m();
        let mut kept = 0;
        for i in 0..self.points.len() {
            let (Some(&q), Some(&m)) = (self.points.get(i), self.marks.get(i)) else { break };
            // In the transducer's own cone (from its face), and in the cone as drawn from the
            // robot's centre.
            // Behind a face a point is in neither cone, and its distances are not wanted: no
            // square roots for it (with cos(half) ≥ 0, t < 0 is never ≥ cos(half)·|v|).
            let cone_test = |v: Vec2| {
                let t = v.dot(&u);
                if t >= 0.0 || cos_half < 0.0 || cos_half.is_nan() {
                    let d = norm(v);
                    (t >= cos_half * d, d)
                } else {
                    (false, f32::NAN)
                }
            };
            let (in_cone, d) = cone_test(q - o);
            let (in_drawn, dc) = cone_test(q - at);
            let mut m = m;
            let from = Vec2::new(f32::from(m.from_cm[0]), f32::from(m.from_cm[1])) * 0.01;
            let other_view = usize::from(m.k) != k || at_least_apart(from, at, DEDUPE_M);
            if echo.is_some_and(|r| in_cone && (d - r).abs() <= CONFIRM_TOL_M) && other_view {
                m.confirmed = true;
            }
            let seen_through = (in_cone && d < free_m - CLEAR_TOL_M)
                || (!m.confirmed && in_drawn && dc < free_m + mount - CLEAR_TOL_M);
            if farther_than(q, at, KEEP_M) || seen_through {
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
        let from_cm = [centimetres(at.x), centimetres(at.y)];
        let mark = Mark { from_cm, k: u8::try_from(k).unwrap_or(u8::MAX), confirmed: false };
        for i in 0..ARC_SAMPLES {
            let a = axis - half + 2.0 * half * (i as f32 / (ARC_SAMPLES - 1) as f32);
            let e = o + unit(a) * r;
            if !within_distance(e, at, KEEP_M)
                || self.points.iter().any(|q| closer_than(*q, e, DEDUPE_M))
            {
                continue;
            }
            if self.points.len() < NEAR_CAPACITY {
                let _ = self.points.push(e);
                let _ = self.marks.push(mark);
                continue;
            }
            // Full: the new point replaces the farthest, if that is farther.
            let d = distance(e, at);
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
                left = fmin(left, y);
            } else {
                right = fmin(right, -y);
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

/// The near echoes of a full scan of `walls` from `pose` (for tests).
/// Swaps `v[a]` and `v[b]` for `a < b`, both in range; otherwise nothing (no index can panic).
fn swap_forward<T>(v: &mut [T], a: usize, b: usize) {
    if let Some((lo, hi)) = v.split_at_mut_checked(b) {
        if let (Some(x), Some(y)) = (lo.get_mut(a), hi.first_mut()) {
            core::mem::swap(x, y);
        }
    }
}

#[cfg(test)]
pub(super) fn near_of(
    cfg: &crate::config::Config,
    pose: Pose,
    walls: &[crate::testkit::Seg],
) -> NearEchoes {
    let scan = crate::testkit::scan_of(cfg, pose, walls);
    let mut near = NearEchoes::new();
    for k in 0..scan.len() {
        near.note(&scan, k);
    }
    near
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::testkit::{Seg, scan_of};
    use core::f32::consts::PI;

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
