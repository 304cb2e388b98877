//! A learned route (issue 9 item 4): an improved attempt's route through the cells the memory
//! has seen free, string-pulled from the route field's walk ([`pull_string`]) with δ clearance
//! on every leg ([`known_free_line`], tapered toward a start or goal by a wall, [`Ends`]), and
//! its sharp corners shared between two gentler turns ([`round_corners`]). The follower drives
//! its legs as corridor solves (§2.3 case 4).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates: every loop is bounded by its walk, by [`MEMORY_SIDE`]
//! samples a leg, or by [`ROUND_PASSES`] × [`MAX_ROUNDED`] corners; points are written through
//! `get_mut`.

use crate::geometry::{Vec2, distance};
use crate::occupancy::{Belief, MEMORY_SIDE, Occupancy};

#[cfg(doc)]
use super::{Passage, RouteField};

/// Whether the straight segment `a`–`b` keeps `clearance_m` from every memory cell a
/// [`Passage::KnownFree`] route may not cross: sampled every half cell, at the point and
/// `clearance_m` to either side across the segment and along it.
pub fn known_free_line(mem: &Occupancy, a: Vec2, b: Vec2, clearance_m: f32) -> bool {
    known_free_tapered(mem, a, b, clearance_m, Ends::NONE)
}

/// Which ends of a segment may stand by a wall, as a start or a goal may: there the clearance
/// asked for shrinks to nothing, by [`TAPER`] metres per metre nearer the end (so the leg must
/// head away from the wall), and the end's own cell need not have been seen free.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Ends {
    /// The segment's first point may stand by a wall.
    pub from: bool,
    /// The segment's last point may stand by a wall.
    pub to: bool,
}

impl Ends {
    /// Both ends are held to the full clearance.
    pub const NONE: Self = Self { from: false, to: false };
}

/// Clearance a leg from or to a start or goal by a wall is asked for per metre from it
/// ([`Ends`]).
pub const TAPER: f32 = 0.5;

/// [`known_free_line`], with the clearance tapered toward the `ends` that may stand by a wall.
pub fn known_free_tapered(mem: &Occupancy, a: Vec2, b: Vec2, clearance_m: f32, ends: Ends) -> bool {
    let len = distance(a, b);
    let step = 0.5 * mem.cell_m();
    let n = libm::ceilf(len / step);
    let n = if n.is_finite() { (n as usize).min(4 * MEMORY_SIDE) } else { return false };
    let u = if len > 0.0 { (b - a) / len } else { Vec2::new(1.0, 0.0) };
    let side = Vec2::new(-u.y, u.x);
    (0..=n).all(|i| {
        let p = a + (b - a) * (i as f32 / n.max(1) as f32);
        let mut r = clearance_m;
        for (tapered, end) in [(ends.from, a), (ends.to, b)] {
            if tapered {
                let d = distance(p, end);
                if d < step {
                    return true;
                }
                r = r.min(TAPER * d);
            }
        }
        let (across, along) = (side * r, u * r);
        [p, p + across, p - across, p + along, p - along]
            .iter()
            .all(|&q| mem.belief_at(q) == Some(Belief::Free))
    })
}

/// String-pulls a route from `start` through `cells` (a walk toward the goal,
/// [`RouteField::walk_from`]) to `goal` over cells seen free: the farthest point of the walk
/// still in a straight line with `clearance_m` from the last kept one ([`known_free_line`])
/// is kept, and so on; the goal is kept last. Toward the start and the goal, which may stand
/// by a wall, the clearance tapers ([`Ends`]). Every kept leg is in such a line, except where
/// no line has the clearance: there the walk's own points are kept, one step each (any walk
/// the robot can pass will do: a wave's cells, or a path it drove). Writes the kept points
/// into `out` and returns the pulled length, metres; `None` if the walk is empty or `out` is
/// too short.
pub fn pull_string<const N: usize>(
    mem: &Occupancy,
    start: Vec2,
    goal: Vec2,
    cells: impl Iterator<Item = Vec2>,
    clearance_m: f32,
    out: &mut heapless::Vec<Vec2, N>,
) -> Option<f32> {
    out.clear();
    // Start and goal may stand by a wall: legs from or to them taper the clearance.
    let in_view = |a: Vec2, b: Vec2| {
        let ends = Ends { from: a == start, to: b == goal };
        known_free_tapered(mem, a, b, clearance_m, ends)
    };
    let mut anchor = start;
    // The farthest point of the walk so far in view from the anchor.
    let mut last: Option<Vec2> = None;
    let mut length = 0.0;
    let mut walked = false;
    for p in cells {
        // The walk's first point is the centre of the start's own cell: no goal to aim at.
        if !walked && distance(p, start) < mem.cell_m() {
            walked = true;
            continue;
        }
        walked = true;
        if in_view(anchor, p) {
            last = Some(p);
            continue;
        }
        // `p` is hidden from the anchor: the last point in view becomes a regional goal (with
        // none in view, `p` itself: a step of the walk).
        let kept = last.unwrap_or(p);
        out.push(kept).ok()?;
        length += distance(anchor, kept);
        anchor = kept;
        last = None;
        if kept != p {
            if in_view(anchor, p) {
                last = Some(p);
            } else {
                // Next to the kept point but without the clearance: a step of the walk.
                out.push(p).ok()?;
                length += distance(anchor, p);
                anchor = p;
            }
        }
    }
    if !walked {
        return None;
    }
    // The walk ends in the goal's cell: its last leg ends at the goal itself.
    if let Some(p) = last.filter(|_| !in_view(anchor, goal)) {
        if distance(p, goal) > 0.5 * mem.cell_m() {
            out.push(p).ok()?;
            length += distance(anchor, p);
            anchor = p;
        }
    }
    out.push(goal).ok()?;
    Some(length + distance(anchor, goal))
}

/// Chamfers tried at a corner, metres along each leg, largest first (each leaves at least
/// [`MIN_CHAMFER_M`] of either leg uncut, even if the leg's other end is cut too).
pub const CHAMFERS_M: [f32; 3] = [0.4, 0.25, 0.15];

/// Shortest chamfer taken, metres: a shorter cut would leave points closer than the follower
/// can tell apart.
pub const MIN_CHAMFER_M: f32 = 0.1;

/// Passes [`round_corners`] makes over a route.
pub const ROUND_PASSES: usize = 3;

/// Rounds the corners of a string-pulled route from `start` through `points` (its regional
/// goals, the goal last) where it turns by more than `max_turn_rad`: the corner is replaced by
/// two points on its legs, the largest chamfer of [`CHAMFERS_M`] whose cut stays in a straight
/// line with `clearance_m` over cells seen free ([`known_free_line`]), so the turn is shared
/// between them (a follower drives two gentle turns better than one sharp one). At most
/// [`ROUND_PASSES`] passes, while `points` has room, over its first [`MAX_ROUNDED`] points;
/// in place (no second buffer on the stack). Returns the route's length, metres.
pub fn round_corners<const N: usize>(
    mem: &Occupancy,
    start: Vec2,
    points: &mut heapless::Vec<Vec2, N>,
    clearance_m: f32,
    max_turn_rad: f32,
) -> f32 {
    let cut = |prev: Vec2, v: Vec2, next: Option<Vec2>| {
        next.and_then(|next| chamfer(mem, prev, v, next, clearance_m, max_turn_rad))
    };
    for _ in 0..ROUND_PASSES {
        // Which corners are cut (each cut is decided on the legs as they are: two cuts on one
        // leg leave MIN_CHAMFER_M of it between them, so they never cross).
        let n = points.len();
        let (mut corners, mut cuts) = (0u64, 0);
        let mut prev = start;
        for (i, &v) in points.iter().enumerate().take(MAX_ROUNDED) {
            if n + cuts < N && cut(prev, v, points.get(i + 1).copied()).is_some() {
                corners |= 1 << i;
                cuts += 1;
            }
            prev = v;
        }
        if cuts == 0 {
            break;
        }
        // Grown in place from the back: every write lands at or after the point it replaces,
        // so the points before it are still as they were; the one after is carried along.
        for _ in 0..cuts {
            let _ = points.push(Vec2::zeros());
        }
        let mut write = n + cuts;
        let mut next: Option<Vec2> = None;
        for i in (0..n).rev() {
            let Some(&v) = points.get(i) else { break };
            let prev = i.checked_sub(1).and_then(|k| points.get(k)).copied().unwrap_or(start);
            let chamfered = if corners & (1u64 << i.min(63)) != 0 && i < MAX_ROUNDED {
                cut(prev, v, next)
            } else {
                None
            };
            match chamfered {
                Some((a, b)) => {
                    write = write.saturating_sub(2);
                    set(points, write, a);
                    set(points, write + 1, b);
                }
                None => {
                    write = write.saturating_sub(1);
                    set(points, write, v);
                }
            }
            next = Some(v);
        }
    }
    let mut at = start;
    let mut length = 0.0;
    for &p in points.iter() {
        length += distance(at, p);
        at = p;
    }
    length
}

/// Corners [`round_corners`] looks at: one bit each.
pub const MAX_ROUNDED: usize = 64;

/// Writes `p` at `i` of `points` if `i` is in it.
fn set<const N: usize>(points: &mut heapless::Vec<Vec2, N>, i: usize, p: Vec2) {
    if let Some(slot) = points.get_mut(i) {
        *slot = p;
    }
}

/// The chamfer of the corner `v` between the legs from `prev` and to `next`, if it turns by
/// more than `max_turn_rad` and a cut of [`CHAMFERS_M`] keeps `clearance_m` over cells seen
/// free: the cut's ends on the two legs.
fn chamfer(
    mem: &Occupancy,
    prev: Vec2,
    v: Vec2,
    next: Vec2,
    clearance_m: f32,
    max_turn_rad: f32,
) -> Option<(Vec2, Vec2)> {
    let (d_in, d_out) = (distance(prev, v), distance(v, next));
    if d_in <= 0.0 || d_out <= 0.0 {
        return None;
    }
    let (u_in, u_out) = ((v - prev) / d_in, (next - v) / d_out);
    let turn = libm::acosf(u_in.dot(&u_out).clamp(-1.0, 1.0));
    if turn.is_nan() || turn <= max_turn_rad {
        return None;
    }
    CHAMFERS_M.iter().find_map(|&d| {
        let d = d.min(0.5 * (d_in - MIN_CHAMFER_M)).min(0.5 * (d_out - MIN_CHAMFER_M));
        if d < MIN_CHAMFER_M {
            return None;
        }
        let (a, b) = (v - u_in * d, v + u_out * d);
        known_free_line(mem, a, b, clearance_m).then_some((a, b))
    })
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::route::tests::{memory, wall};
    use crate::route::{Passage, RouteField, RouteStatus};

    /// Marks the box `lo`..`hi` seen free (evidence at its least).
    fn seen_free(mem: &mut Occupancy, lo: Vec2, hi: Vec2) {
        let mut y = lo.y;
        while y <= hi.y {
            let mut x = lo.x;
            while x <= hi.x {
                if let Some(c) = mem.cell_at(Vec2::new(x, y)) {
                    mem.add(c, crate::occupancy::EVIDENCE_MIN);
                }
                x += 0.1;
            }
            y += 0.1;
        }
    }

    /// The largest turn at a point of the route `start` → `points`, radians.
    fn max_turn(start: Vec2, points: &[Vec2]) -> f32 {
        let mut all = std::vec![start];
        all.extend_from_slice(points);
        all.windows(3)
            .map(|w| {
                let (a, b) = ((w[1] - w[0]).normalize(), (w[2] - w[1]).normalize());
                a.dot(&b).clamp(-1.0, 1.0).acos()
            })
            .fold(0.0, f32::max)
    }

    #[test]
    fn a_learned_route_through_a_room_seen_free_is_one_straight_leg_and_round_a_wall_two() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        let (start, goal) = (Vec2::new(2.0, 2.0), Vec2::new(8.0, 8.0));
        let mut r = RouteField::new();
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let mut out: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        let len = pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out);
        assert_eq!(out.as_slice(), &[goal], "one leg: {out:?}");
        assert!((len.unwrap() - distance(start, goal)).abs() < 1e-4);
        // A wall across the diagonal, with its ends open: round one end, every leg clear.
        wall(&mut mem, Vec2::new(3.0, 7.0), Vec2::new(7.0, 3.0));
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let len =
            pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out).unwrap();
        assert!(out.len() >= 2 && out.len() <= 4, "{out:?}");
        let mut at = start;
        for &p in &out {
            assert!(known_free_line(&mem, at, p, 0.3), "leg {at:?} -> {p:?} of {out:?}");
            at = p;
        }
        // Round the wall's end at (7, 3) or (3, 7): about 2 × √(5² + 1²) ≈ 10.2 m.
        assert!(len > 9.5 && len < 11.5, "{len}");
    }

    #[test]
    fn a_start_by_a_wall_still_gets_a_pulled_route() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        wall(&mut mem, Vec2::new(1.0, 1.95), Vec2::new(9.0, 1.95));
        // 0.25 m from the wall: no leg from here keeps 0.3 m all along, but a leg heading away
        // from the wall keeps it from 0.3 m on.
        let (start, goal) = (Vec2::new(2.0, 2.25), Vec2::new(8.0, 8.0));
        let mut r = RouteField::new();
        r.begin_path(&mem, goal, start, Passage::KnownFree);
        while r.step(&mem, 1_000) == RouteStatus::Running {}
        let mut out: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        pull_string(&mem, start, goal, r.walk_from(&mem, start, 1_000), 0.3, &mut out).unwrap();
        assert!(out.len() <= 2, "{out:?}");
        assert!(!known_free_line(&mem, start, goal, 0.3), "the untapered line is refused");
        assert!(known_free_tapered(&mem, start, goal, 0.3, Ends { from: true, to: false }));
    }

    #[test]
    fn round_corners_shares_a_sharp_turn_where_there_is_room_and_keeps_it_where_not() {
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        let (start, corner, goal) = (Vec2::new(2.0, 2.0), Vec2::new(8.0, 2.0), Vec2::new(8.0, 8.0));
        let mut points: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        points.extend([corner, goal]);
        let max = 20f32.to_radians();
        let len = round_corners(&mem, start, &mut points, 0.3, max);
        assert!(max_turn(start, &points) <= 46f32.to_radians(), "{points:?}");
        assert!(points.len() >= 3, "{points:?}");
        assert!(len < 12.0 && len > 11.5, "{len}");
        for w in points.windows(2) {
            // Two cuts on one leg leave exactly MIN_CHAMFER_M between them: allow rounding.
            assert!(distance(w[0], w[1]) >= MIN_CHAMFER_M - 1e-4, "{points:?}");
        }
        assert_eq!(points.last(), Some(&goal));
        let mut at = start;
        for &p in &points {
            assert!(known_free_line(&mem, at, p, 0.3), "{at:?} -> {p:?}");
            at = p;
        }
        // The same corner hard round a post inside it: no cut keeps the clearance, so it
        // stays.
        let mut mem = memory();
        seen_free(&mut mem, Vec2::new(1.0, 1.0), Vec2::new(9.0, 9.0));
        wall(&mut mem, Vec2::new(7.65, 2.25), Vec2::new(7.65, 2.25));
        let mut points: heapless::Vec<Vec2, 16> = heapless::Vec::new();
        points.extend([corner, goal]);
        let len = round_corners(&mem, start, &mut points, 0.3, max);
        assert_eq!(points.as_slice(), &[corner, goal]);
        assert!((len - 12.0).abs() < 1e-4);
        // Full: nothing is added.
        let mut full: heapless::Vec<Vec2, 2> = heapless::Vec::new();
        full.extend([corner, goal]);
        round_corners(&memory(), start, &mut full, 0.3, max);
        assert_eq!(full.as_slice(), &[corner, goal]);
    }
}
