//! All of Step 4, the wall across the way: the all-flagged test, the wall ends O_1 and O_2,
//! the α/β rule, the 2δ offset and wall following.
//!
//! Where it sits in DESIGN.md's flow: part of `firmware::planner` (Steps 2–4). Step 2a sends
//! the planner here when the line of sight meets a sensed obstacle ([`super::sight`]) and
//! [`is_wall`] holds; [`Planner::wall_choice`] then places q_p beyond an end of the wall.
//!
//! # How Step 4 is read
//!
//! Step 2a's "S_k = 1 for k = 1..n" is read as: *every transducer whose axis lies within
//! ±`wall_half_angle_rad` of the line of sight* has S_k = 1 (Invalid readings are not
//! counted either way). Not literally every transducer (one open sensor behind the robot says
//! nothing about the way ahead), and not ±90° either (a straight wall across the way is never
//! seen by the two transducers parallel to it — the 90° cone's edge at 77.5° meets a wall at
//! distance d only within 4.6·d — so a ±90° test would call a wall a wall only from 0.65 m).
//!
//! O_1 and O_2 are the echo points of the last flagged transducers walking from the line of
//! sight to the left and to the right (the ends of the wall as sensed, [`wall_ends`]); α and
//! β their angles from the line of sight. If α > β, q_p goes 2δ (`wall_offset_factor` · δ)
//! beyond O_2 (else beyond O_1), along the wall (the direction from the previous echo to the
//! end), pushed on along it until at least `wall_step_m` from q_s (along a wall the sensed
//! "end" is where the beams graze it, often just ahead); q_p is the reachable interior cell
//! nearest that point. If that end has no such cell, the other end is tried.
//!
//! The note "the agent moves along a line parallel to the wall until a different scenario is
//! found" is kept by remembering the side chosen until the way toward
//! the goal opens (a Goal or Line of sight plan): later Step 4 plans take the same end, and
//! detours prefer that side. Every Step 4 plan also records its q_s as a dead end
//! ([`super::progress`]).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; loops are bounded by the ring size.
#![allow(clippy::doc_markdown)]

use super::reach::Set;
use super::{Choice, Ctx, PlanCase, Planner};
use crate::config::Config;
use crate::drivers::sonar::Reading;
use crate::geometry::{Vec2, angle_of, distance, norm, wrap_angle};
use crate::sensing::Scan;

/// An end of a wall, as seen from q_s facing the goal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// O_1: counter-clockwise from the line of sight.
    Left,
    /// O_2: clockwise from the line of sight.
    Right,
}

impl Side {
    /// The other end.
    pub fn flip(self) -> Self {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// Step 2a: every goal-side transducer (axis within ±`wall_half_angle_rad` of the line of
/// sight) that has a valid reading has S_k = 1, and there is at least one.
pub fn is_wall<const N: usize>(scan: &Scan<N>, q_s: Vec2, aim: Vec2, cfg: &Config) -> bool {
    let los = angle_of(aim - q_s);
    let mut flagged = 0;
    for k in 0..scan.len() {
        let (Some(s), Some(axis)) = (scan.sample(k), scan.axis_rad(k)) else { continue };
        if wrap_angle(axis - los).abs() > cfg.wall_half_angle_rad {
            continue;
        }
        match s.reading {
            Reading::Invalid => {}
            _ if scan.flag(k) => flagged += 1,
            _ => return false,
        }
    }
    flagged > 0
}

/// The two ends of a wall (Step 4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallEnds {
    /// O_1, the last flagged echo counter-clockwise from the line of sight.
    pub o1: Vec2,
    /// O_2, the last flagged echo clockwise from the line of sight.
    pub o2: Vec2,
    /// The echo before O_1 (toward the line of sight), for the wall's direction there.
    pub before_o1: Vec2,
    /// The echo before O_2.
    pub before_o2: Vec2,
    /// α: angle between the line of sight and q_s → O_1, radians.
    pub alpha: f32,
    /// β: angle between the line of sight and q_s → O_2, radians.
    pub beta: f32,
}

impl WallEnds {
    /// The point `offset_m` beyond the end on `side`, along the wall (the direction from the
    /// previous echo to the end), or across the ray to the end if that is degenerate — and
    /// further along that direction if needed to lie at least `min_step_m` from `q_s` (a
    /// wall along the way ends, as sensed, where the beams graze it, often just ahead).
    pub fn beyond_at_least(&self, side: Side, q_s: Vec2, offset_m: f32, min_step_m: f32) -> Vec2 {
        let t = self.beyond(side, q_s, offset_m);
        let end = match side {
            Side::Left => self.o1,
            Side::Right => self.o2,
        };
        let along = t - end;
        let n = norm(along);
        if n < 1e-6 || distance(t, q_s) >= min_step_m {
            return t;
        }
        let dir = along / n;
        let rel = end - q_s;
        let b = rel.dot(&dir);
        let c = rel.dot(&rel) - min_step_m * min_step_m;
        let disc = b * b - c;
        let extra = if disc > 0.0 { -b + libm::sqrtf(disc) } else { offset_m };
        end + dir * extra.max(offset_m)
    }

    /// The point `offset_m` beyond the end on `side`, along the wall (the direction from the
    /// previous echo to the end), or across the ray to the end if that is degenerate.
    pub fn beyond(&self, side: Side, q_s: Vec2, offset_m: f32) -> Vec2 {
        let (end, before, turn) = match side {
            Side::Left => (self.o1, self.before_o1, 1.0),
            Side::Right => (self.o2, self.before_o2, -1.0),
        };
        let ray = end - q_s;
        let tangent = Vec2::new(-ray.y, ray.x) * turn;
        let tn = norm(tangent);
        let tangent = if tn > 1e-6 { tangent / tn } else { Vec2::zeros() };
        let along = end - before;
        let an = norm(along);
        let dir = if an > 1e-3 && along.dot(&tangent) > 0.0 { along / an } else { tangent };
        end + dir * offset_m
    }
}

/// O_1, O_2, α and β: walking from the transducer nearest the line of sight, left and right
/// while S_k = 1. `None` if that transducer has no echo.
pub fn wall_ends<const N: usize>(scan: &Scan<N>, q_s: Vec2, aim: Vec2) -> Option<WallEnds> {
    let n = scan.len();
    let los = angle_of(aim - q_s);
    let k0 = (0..n)
        .filter_map(|k| scan.axis_rad(k).map(|a| (k, wrap_angle(a - los).abs())))
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    if !scan.flag(k0) {
        return None;
    }
    let walk = |dir: usize| {
        let (mut end, mut before) = (k0, k0);
        for step in 1..n {
            let k = (k0 + step * dir) % n;
            if !scan.flag(k) {
                break;
            }
            before = end;
            end = k;
        }
        (end, before)
    };
    let (l, lb) = walk(1);
    let (r, rb) = walk(n - 1);
    let (o1, o2) = (scan.echo_point(l)?, scan.echo_point(r)?);
    let (before_o1, before_o2) = (scan.echo_point(lb)?, scan.echo_point(rb)?);
    let alpha = wrap_angle(angle_of(o1 - q_s) - los).abs();
    let beta = wrap_angle(angle_of(o2 - q_s) - los).abs();
    Some(WallEnds { o1, o2, before_o1, before_o2, alpha, beta })
}

impl Planner {
    /// Step 4: the α/β rule, keeping the side along a wall (the wall note).
    pub(super) fn wall_choice<const W: usize, const H: usize, const N: usize>(
        &mut self,
        at: &Ctx<'_, W, H, N>,
    ) -> Option<Choice> {
        let (cfg, q_s) = (at.cfg, at.q_s);
        let ends = wall_ends(at.scan, q_s, at.aim)?;
        let side =
            self.wall_side.unwrap_or(if ends.alpha > ends.beta { Side::Right } else { Side::Left });
        for s in [side, side.flip()] {
            let offset = cfg.wall_offset_factor * cfg.robot_radius_m;
            let t = ends.beyond_at_least(s, q_s, offset, cfg.wall_step_m);
            if let Some(c) = self.best_cell(at, t, Set::Interior, None) {
                self.wall_side = Some(s);
                self.note_dead_end(q_s);
                return Some(Choice {
                    target: at.grid.centre(c),
                    cell: c,
                    case: PlanCase::Wall,
                    side: Some(s),
                });
            }
        }
        None
    }

    /// The wall note ends once the way toward the goal opens: a plan of `case` Goal or Line
    /// of sight forgets the side kept.
    pub(super) fn end_wall_following(&mut self, case: PlanCase) {
        if matches!(case, PlanCase::Goal | PlanCase::LineOfSight) {
            self.wall_side = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::testkit::{Seg, decide, open_room, plan, prepared};

    #[test]
    fn step4_alpha_beta_picks_the_nearer_end_and_offsets_2_delta() {
        // A 4 m wall 1.2 m ahead, off-centre: its right (−y) end is nearer the line of sight.
        let mut world = open_room();
        world.push(Seg(Vec2::new(1.2, -0.9), Vec2::new(1.2, 3.1)));
        let pose = Pose::new(0.0, 0.0, 0.0);
        let goal = Vec2::new(8.0, 0.0);
        let at = prepared(&world, pose);
        assert!(is_wall(&at.scan, pose.position, goal, &at.cfg));
        let ends = wall_ends(&at.scan, pose.position, goal).unwrap();
        assert!(ends.alpha > ends.beta, "α {} β {}", ends.alpha, ends.beta);
        let mut p = Planner::new();
        let c = plan(at.decide(&mut p, pose.position, goal));
        assert_eq!(c.case, PlanCase::Wall);
        assert_eq!(c.side, Some(Side::Right));
        // 2δ beyond O_2 along the wall, then the nearest reachable interior cell.
        let t = ends.beyond(Side::Right, pose.position, 0.4);
        assert!(distance(t, ends.o2) > 0.39 && distance(t, ends.o2) < 0.41);
        assert!(t.y < ends.o2.y, "beyond O_2 means further clockwise");
        assert!(distance(c.target, t) < 0.6, "q_p {:?} far from {t:?}", c.target);
        assert!(c.target.y < 0.0);
    }

    #[test]
    fn wall_following_keeps_its_side() {
        // A wall longer than ε across the way, the goal straight behind it.
        let mut world = open_room();
        world.push(Seg(Vec2::new(1.5, -10.0), Vec2::new(1.5, 10.0)));
        let goal = Vec2::new(6.0, 0.0);
        let mut p = Planner::new();
        let first = plan(decide(&mut p, &world, Pose::new(0.0, 0.0, 0.0), goal).0);
        assert_eq!(first.case, PlanCase::Wall);
        let side = first.side.unwrap();
        // Step along; the next plans keep going the same way along the wall.
        let mut at = first.target;
        for _ in 0..3 {
            let c = plan(decide(&mut p, &world, Pose::new(at.x, at.y, 0.0), goal).0);
            if c.case != PlanCase::Wall {
                break;
            }
            assert_eq!(c.side, Some(side));
            let dy = c.target.y - at.y;
            match side {
                Side::Left => assert!(dy > 0.3, "moved {dy} along the wall"),
                Side::Right => assert!(dy < -0.3, "moved {dy} along the wall"),
            }
            at = c.target;
        }
        // The way toward the goal opens: the side kept is forgotten.
        p.end_wall_following(PlanCase::LineOfSight);
        assert_eq!(p.wall_side, None);
    }

    #[test]
    fn invalid_readings_are_not_walls_or_openings() {
        let cfg = Config::default();
        let mut scan: Scan = Scan::new(&cfg);
        let pose = Pose::new(0.0, 0.0, 0.0);
        for k in 0..16 {
            scan.update(k, Reading::Invalid, pose, 0);
        }
        assert!(!is_wall(&scan, Vec2::zeros(), Vec2::new(5.0, 0.0), &cfg));
        scan.update(0, Reading::Range(1.0), pose, 0);
        assert!(is_wall(&scan, Vec2::zeros(), Vec2::new(5.0, 0.0), &cfg));
    }
}
