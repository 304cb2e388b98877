//! Path improvements between attempts (§2.3, cases 1–4): the stored path becomes a route of
//! regional goals q_r for the next attempt.
//!
//! Where it sits in DESIGN.md's flow: after an attempt has reached the goal,
//! [`crate::control::ControlLoop::begin_attempt`] hands the attempt's path from
//! [`crate::memory::PathMemory`] to [`improve`], which returns a [`Route`]. In the next attempt
//! the robot still senses, solves local problems toward the current q_r and keeps the
//! too-close stop — the route only changes *where it aims* — so an obstacle never seen before
//! is still avoided.
//!
//! # What is known free
//!
//! Each stored point carries the clearance the sonar showed around it: the radius of a disk
//! that was seen empty. A robot centre anywhere within `clearance − δ − margin` of that
//! point was safe. The union of those disks is the *known-free corridor* of the path, and a
//! straight segment is [`known_free`] when every point of it lies in that union. Every
//! shortcut below is taken only where it is known free, never through space the robot did
//! not see.
//!
//! # The cases, in the order applied
//!
//! - **Case 2, loops** (Eq. 5): a later point q_{s+i} within λ of an earlier q_s, after an
//!   excursion farther than 1.5 λ from it (a loop, not just the next few points), closes a
//!   loop: everything between is cut, if the join is known free. The farthest such point
//!   is taken, so nested loops go at once.
//! - **Case 1, sharp turns**, and **case 3, shorter paths**: from the first point, the route
//!   goes straight to the farthest following point whose segment is known free (a vertex
//!   whose turn exceeds `sharp_turn_rad` inside a shortcut is counted as smoothed: q_{s−1}
//!   joined straight to q_p). Each point so reached is a regional goal q_r; goals closer
//!   than 2 × `waypoint_tolerance_m` to the previous one are merged.
//! - **Case 4, extension corridor**: a route segment that is known free with room for a
//!   corridor of `corridor_half_width_m` on either side is marked as a corridor; the next
//!   attempt solves the HPF on that corridor as Ω_s with q_r as q_p, which gives a straight
//!   segment ([`crate::planner::apply_corridor`]).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; loops are bounded by [`MAX_PATH_POINTS`] (quadratic at
//! most, once per attempt, outside the control cycle), [`MAX_COVER_STEPS`] and
//! [`MAX_WAYPOINTS`].

use crate::config::Config;
use crate::geometry::{Vec2, angle_of, distance, wrap_angle};
use crate::memory::{MAX_PATH_POINTS, PathPoint};

/// Most regional goals in a route.
pub const MAX_WAYPOINTS: usize = 48;

/// Most steps [`known_free`] takes along one segment.
pub const MAX_COVER_STEPS: usize = 2048;

/// Smallest step [`known_free`] takes, metres.
pub const MIN_COVER_STEP_M: f32 = 0.005;

/// One regional goal q_r of a route.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// q_r, world metres.
    pub position: Vec2,
    /// Whether the segment from the previous waypoint (or the start) is an extension
    /// corridor (case 4).
    pub corridor: bool,
}

/// The regional goals of an improved attempt, from its start to the goal.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Route {
    /// Where the route starts (the stored path's first point).
    pub start: Vec2,
    /// The regional goals, the last one the goal itself.
    pub waypoints: heapless::Vec<Waypoint, MAX_WAYPOINTS>,
}

impl Route {
    /// An empty route.
    pub const fn new() -> Self {
        Self { start: Vec2::new(0.0, 0.0), waypoints: heapless::Vec::new() }
    }

    /// Forgets every waypoint.
    pub fn clear(&mut self) {
        self.waypoints.clear();
    }

    /// Whether the route has no waypoint.
    pub fn is_empty(&self) -> bool {
        self.waypoints.is_empty()
    }

    /// Length of start → waypoints, metres.
    pub fn length_m(&self) -> f32 {
        let mut at = self.start;
        let mut sum = 0.0;
        for w in &self.waypoints {
            sum += distance(at, w.position);
            at = w.position;
        }
        sum
    }
}

/// What [`improve`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ImproveReport {
    /// Points of the stored path.
    pub points_in: usize,
    /// Loops cut (case 2).
    pub loops_removed: usize,
    /// Sharp turns smoothed (case 1).
    pub sharp_turns_smoothed: usize,
    /// Shortcuts taken past at least one stored point (case 3).
    pub shortcuts: usize,
    /// Route segments marked as extension corridors (case 4).
    pub corridors: usize,
    /// Waypoints dropped because the route was full.
    pub dropped: usize,
}

impl ImproveReport {
    /// Nothing done yet.
    pub const fn new() -> Self {
        Self {
            points_in: 0,
            loops_removed: 0,
            sharp_turns_smoothed: 0,
            shortcuts: 0,
            corridors: 0,
            dropped: 0,
        }
    }
}

/// Whether every point of the segment `a`–`b` lies within `clearance − shrink_m` of some
/// stored point: inside the known-free corridor of `path`. Steps along the segment by the
/// depth of the deepest covering disk, so it is exact up to [`MIN_COVER_STEP_M`]; `false` if
/// it needs more than [`MAX_COVER_STEPS`] steps.
pub fn known_free(path: &[PathPoint], a: Vec2, b: Vec2, shrink_m: f32) -> bool {
    let len = distance(a, b);
    if !len.is_finite() {
        return false;
    }
    let u = if len > 0.0 { (b - a) / len } else { Vec2::zeros() };
    let mut t = 0.0f32;
    for _ in 0..MAX_COVER_STEPS {
        let x = a + u * t.min(len);
        let depth = path
            .iter()
            .map(|p| p.clearance_m - shrink_m - distance(x, p.position))
            .fold(f32::NEG_INFINITY, f32::max);
        if depth.is_nan() || depth < 0.0 {
            return false;
        }
        if t >= len {
            return true;
        }
        t += depth.max(MIN_COVER_STEP_M);
    }
    false
}

/// Turn at point `m` of `keep`, radians (0 at the ends).
fn turn_at(path: &[PathPoint], keep: &[u16], m: usize) -> f32 {
    let p = |i: usize| keep.get(i).and_then(|&k| path.get(usize::from(k))).map(|p| p.position);
    match (m.checked_sub(1).and_then(p), p(m), p(m + 1)) {
        (Some(a), Some(b), Some(c)) => wrap_angle(angle_of(c - b) - angle_of(b - a)).abs(),
        _ => 0.0,
    }
}

/// Case 2: the indices of `path` left after cutting loops.
fn remove_loops(
    path: &[PathPoint],
    cfg: &Config,
    report: &mut ImproveReport,
) -> heapless::Vec<u16, MAX_PATH_POINTS> {
    let mut keep = heapless::Vec::new();
    let n = path.len().min(MAX_PATH_POINTS);
    let safe = cfg.inflation_m();
    let lambda = cfg.loop_lambda_m;
    let mut i = 0;
    while i < n {
        let Some(pi) = path.get(i) else { break };
        let _ = keep.push(i as u16);
        let mut next = i + 1;
        // The farthest later point within λ, after an excursion, joined known-free.
        for j in (i + 2..n).rev() {
            let Some(pj) = path.get(j) else { continue };
            if distance(pi.position, pj.position) >= lambda {
                continue;
            }
            let excursion = path
                .get(i..j)
                .into_iter()
                .flatten()
                .map(|p| distance(p.position, pi.position))
                .fold(0.0f32, f32::max);
            if excursion > 1.5 * lambda && known_free(path, pi.position, pj.position, safe) {
                report.loops_removed += 1;
                next = j;
                break;
            }
            if excursion <= 1.5 * lambda {
                // Nearer candidates have even smaller excursions: no loop from here.
                break;
            }
        }
        i = next;
    }
    keep
}

/// Builds the next attempt's route from a stored `path` that reached `goal` (see the module
/// docs): cases 2, 1 and 3, then 4.
///
/// ```
/// use firmware::config::Config;
/// use firmware::improve::{improve, Route};
/// use firmware::memory::PathPoint;
/// use firmware::Vec2;
///
/// // An L-shaped path through wide open space: the corner is cut.
/// let mut path = Vec::new();
/// for i in 0..=30 { path.push(PathPoint { position: Vec2::new(i as f32 * 0.1, 0.0), clearance_m: 3.0 }); }
/// for i in 1..=30 { path.push(PathPoint { position: Vec2::new(3.0, i as f32 * 0.1), clearance_m: 3.0 }); }
/// let mut route = Route::new();
/// let report = improve(&path, Vec2::new(3.0, 3.0), &Config::default(), &mut route);
/// assert_eq!(route.waypoints.len(), 1);
/// assert_eq!(report.sharp_turns_smoothed, 1);
/// assert!(route.length_m() < 4.3);
/// ```
pub fn improve(path: &[PathPoint], goal: Vec2, cfg: &Config, route: &mut Route) -> ImproveReport {
    let mut report = ImproveReport { points_in: path.len(), ..ImproveReport::default() };
    route.clear();
    let Some(first) = path.first() else {
        let _ = route.waypoints.push(Waypoint { position: goal, corridor: false });
        return report;
    };
    route.start = first.position;
    let keep = remove_loops(path, cfg, &mut report);
    let at = |i: usize| keep.get(i).and_then(|&k| path.get(usize::from(k))).map(|p| p.position);
    let safe = cfg.inflation_m();
    let corridor_shrink = safe + cfg.corridor_half_width_m;
    let min_gap = 2.0 * cfg.waypoint_tolerance_m;
    let n = keep.len();
    let mut last_emitted = first.position;
    let mut a = 0;
    while a + 1 < n {
        let Some(pa) = at(a) else { break };
        // Cases 1 and 3: the farthest following point straight from q_s, known free.
        let mut j = a + 1;
        while j + 1 < n {
            match at(j + 1) {
                Some(pj) if known_free(path, pa, pj, safe) => j += 1,
                _ => break,
            }
        }
        if j > a + 1 {
            report.shortcuts += 1;
            report.sharp_turns_smoothed +=
                (a + 1..j).filter(|&m| turn_at(path, &keep, m) > cfg.sharp_turn_rad).count();
        }
        let Some(pj) = at(j) else { break };
        let is_last = j + 1 >= n;
        if is_last || distance(last_emitted, pj) >= min_gap {
            let target = if is_last { goal } else { pj };
            // Case 4: a corridor where the whole segment has room on both sides.
            let corridor = known_free(path, last_emitted, target, corridor_shrink);
            report.corridors += usize::from(corridor);
            if route.waypoints.push(Waypoint { position: target, corridor }).is_err() {
                report.dropped += 1;
            }
            last_emitted = target;
        }
        a = j;
    }
    if route.waypoints.is_empty() {
        let corridor = known_free(path, first.position, goal, corridor_shrink);
        let _ = route.waypoints.push(Waypoint { position: goal, corridor });
    } else if report.dropped > 0 {
        // A full route still ends at the goal.
        if let Some(last) = route.waypoints.last_mut() {
            *last = Waypoint { position: goal, corridor: false };
        }
    }
    log::info!(
        "improve: {} points -> {} waypoints ({} loops, {} sharp turns, {} shortcuts, {} corridors)",
        report.points_in,
        route.waypoints.len(),
        report.loops_removed,
        report.sharp_turns_smoothed,
        report.shortcuts,
        report.corridors
    );
    report
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use core::f32::consts::PI;
    use std::vec::Vec;

    fn line(path: &mut Vec<PathPoint>, from: Vec2, to: Vec2, clearance: f32) {
        let n = (distance(from, to) / 0.1).ceil() as usize;
        for i in 1..=n {
            let p = from + (to - from) * (i as f32 / n as f32);
            path.push(PathPoint { position: p, clearance_m: clearance });
        }
    }

    fn start(p: Vec2, clearance: f32) -> Vec<PathPoint> {
        std::vec![PathPoint { position: p, clearance_m: clearance }]
    }

    /// Whether the route passes within `r` of `p`.
    fn passes_near(route: &Route, p: Vec2, r: f32) -> bool {
        let mut at = route.start;
        route.waypoints.iter().any(|w| {
            let d = crate::geometry::point_segment_distance(p, at, w.position);
            at = w.position;
            d < r
        })
    }

    #[test]
    fn known_free_is_the_union_of_safe_disks() {
        let path = [
            PathPoint { position: Vec2::new(0.0, 0.0), clearance_m: 1.0 },
            PathPoint { position: Vec2::new(1.0, 0.0), clearance_m: 1.0 },
        ];
        assert!(known_free(&path, Vec2::new(-0.5, 0.0), Vec2::new(1.5, 0.0), 0.25));
        // Off the side of both disks.
        assert!(!known_free(&path, Vec2::new(0.0, 0.8), Vec2::new(1.0, 0.8), 0.25));
        // Between disks that do not overlap: a gap is not known free.
        let apart = [
            PathPoint { position: Vec2::new(0.0, 0.0), clearance_m: 0.5 },
            PathPoint { position: Vec2::new(1.0, 0.0), clearance_m: 0.5 },
        ];
        assert!(!known_free(&apart, Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), 0.25));
    }

    #[test]
    fn removes_a_loop() {
        let cfg = Config::default();
        // East 2 m, a loop of radius 1 m to the north and back, then east 2 m more.
        let mut path = start(Vec2::zeros(), 0.8);
        line(&mut path, Vec2::zeros(), Vec2::new(2.0, 0.0), 0.8);
        for i in 1..=60 {
            let a = -PI / 2.0 + 2.0 * PI * i as f32 / 60.0;
            let p = Vec2::new(2.0, 1.0) + Vec2::new(libm::cosf(a), libm::sinf(a));
            path.push(PathPoint { position: p, clearance_m: 0.8 });
        }
        line(&mut path, Vec2::new(2.0, 0.0), Vec2::new(4.0, 0.0), 0.8);
        let mut route = Route::new();
        let r = improve(&path, Vec2::new(4.0, 0.0), &cfg, &mut route);
        assert_eq!(r.loops_removed, 1, "{r:?}");
        assert!(!passes_near(&route, Vec2::new(2.0, 2.0), 0.8), "{route:?}");
        assert!(route.length_m() < 4.2, "{}", route.length_m());
    }

    #[test]
    fn smooths_a_sharp_turn_only_where_known_free() {
        let cfg = Config::default();
        let corner = Vec2::new(3.0, 0.0);
        let goal = Vec2::new(3.0, 3.0);
        // Wide open: the corner is cut.
        let mut open = start(Vec2::zeros(), 2.0);
        line(&mut open, Vec2::zeros(), corner, 2.0);
        line(&mut open, corner, goal, 2.0);
        let mut route = Route::new();
        let r = improve(&open, goal, &cfg, &mut route);
        assert!(r.sharp_turns_smoothed >= 1);
        assert!(!passes_near(&route, corner, 0.5));
        // A narrow L-shaped corridor (clearance 0.5 m): the inside of the corner was never
        // seen free, so the corner stays.
        let mut narrow = start(Vec2::zeros(), 0.5);
        line(&mut narrow, Vec2::zeros(), corner, 0.5);
        line(&mut narrow, corner, goal, 0.5);
        let r = improve(&narrow, goal, &cfg, &mut route);
        assert!(passes_near(&route, corner, 0.3), "{route:?} {r:?}");
        let mut at = route.start;
        for w in &route.waypoints {
            assert!(known_free(&narrow, at, w.position, cfg.inflation_m()));
            at = w.position;
        }
    }

    #[test]
    fn shortcuts_inside_the_corridor_and_never_through_unknown_space() {
        let cfg = Config::default();
        // A detour around an unseen block: up 2 m, east 4 m, down 2 m, with clearance 0.6 m
        // (the block's inside was never seen).
        let (a, b, c, d) =
            (Vec2::zeros(), Vec2::new(0.0, 2.0), Vec2::new(4.0, 2.0), Vec2::new(4.0, 0.0));
        let mut path = start(a, 0.6);
        line(&mut path, a, b, 0.6);
        line(&mut path, b, c, 0.6);
        line(&mut path, c, d, 0.6);
        let mut route = Route::new();
        improve(&path, d, &cfg, &mut route);
        assert!(!passes_near(&route, Vec2::new(2.0, 0.5), 0.6), "cut through unknown: {route:?}");
        let mut at = route.start;
        for w in &route.waypoints {
            assert!(known_free(&path, at, w.position, cfg.inflation_m()), "{route:?}");
            at = w.position;
        }
        // The same detour with the straight line seen free (large clearances): a shortcut,
        // and one long corridor.
        let mut seen = start(a, 3.0);
        line(&mut seen, a, b, 3.0);
        line(&mut seen, b, c, 3.0);
        line(&mut seen, c, d, 3.0);
        let r = improve(&seen, d, &cfg, &mut route);
        assert_eq!(route.waypoints.len(), 1);
        assert!(route.waypoints.first().is_some_and(|w| w.corridor));
        assert_eq!(r.corridors, 1);
        assert!((route.length_m() - 4.0).abs() < 1e-3);
    }

    #[test]
    fn empty_path_goes_straight_to_the_goal() {
        let mut route = Route::new();
        improve(&[], Vec2::new(1.0, 1.0), &Config::default(), &mut route);
        assert_eq!(route.waypoints.len(), 1);
        assert!(!route.waypoints.first().unwrap().corridor);
    }
}
